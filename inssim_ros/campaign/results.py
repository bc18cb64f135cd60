"""The campaign's rows as ``OUT/results.parquet`` (pyarrow), and ``OUT/campaign.json`` (what wrote them).

One row per run, columns in this order: ``run_key``, ``cell``, ``scenario``, ``seed``, ``stream_seed``, one
column per matrix key named exactly as the key, the chosen metrics (:data:`~inssim_ros.campaign.runner.
METRIC_NAMES`; null where undefined or the run failed), ``drift_time_s`` and ``drift_horizontal_m``
(lists), ``wall_time_s``, ``worker`` and ``error`` (null for a run that finished). A matrix column is
typed by its values (strings, integers, numbers or booleans); mappings and lists are stored as compact JSON
text, as the run key shows them. The file is replaced atomically (written beside it, then renamed), so a
reader never sees half a file and a stopped campaign leaves the last complete one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from inssim_ros.campaign.plan import Campaign, value_text

RESULTS_PARQUET = "results.parquet"
CAMPAIGN_JSON = "campaign.json"
SUMMARY_HTML = "summary.html"
RUNS_DIR = "runs"
INTEGER_METRICS = ("epochs", "epochs_outside_truth", "all.epochs", "with_gnss.epochs", "in_outages.epochs", "outages")
METADATA_KEY = b"inssim_campaign"


def _matrix_type(values: tuple[Any, ...]):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_(), False
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64(), False
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.float64(), False
    return pa.string(), True


def schema(campaign: Campaign):
    """The results' Arrow schema for this campaign, with the campaign's identity in the metadata."""
    import pyarrow as pa

    fields = [pa.field("run_key", pa.string(), nullable=False), pa.field("cell", pa.string(), nullable=False),
              pa.field("scenario", pa.string(), nullable=False), pa.field("seed", pa.int64(), nullable=False),
              pa.field("stream_seed", pa.int64(), nullable=False)]
    fields += [pa.field(key, _matrix_type(campaign.matrix_values(key))[0]) for key in campaign.matrix_keys]
    fields += [pa.field(name, pa.int64() if name in INTEGER_METRICS else pa.float64()) for name in campaign.metrics]
    fields += [pa.field("drift_time_s", pa.list_(pa.float64())), pa.field("drift_horizontal_m", pa.list_(pa.float64())),
               pa.field("wall_time_s", pa.float64()), pa.field("worker", pa.string()), pa.field("error", pa.string())]
    metadata = {METADATA_KEY: json.dumps({"name": campaign.name, "campaign": campaign.source,
                                          "digest": campaign.digest}).encode("utf-8")}
    return pa.schema(fields, metadata=metadata)


def table(campaign: Campaign, rows: list[dict[str, Any]]):
    """The rows (in the campaign's run order) as an Arrow table of :func:`schema`."""
    import pyarrow as pa

    target = schema(campaign)
    as_text = {key for key in campaign.matrix_keys if _matrix_type(campaign.matrix_values(key))[1]}
    columns = {}
    for field in target:
        column = [row.get(field.name) for row in rows]
        if field.name in as_text:
            column = [None if v is None else value_text(v) for v in column]
        columns[field.name] = pa.array(column, type=field.type)
    return pa.Table.from_pydict(columns, schema=target)


def ordered(campaign: Campaign, rows: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows held, in the campaign's run order (rows of keys the campaign does not have, last)."""
    order = {spec.key: index for index, spec in enumerate(campaign.runs)}
    return sorted(rows.values(), key=lambda row: order.get(row["run_key"], len(order)))


def write_results(folder: Path, campaign: Campaign, rows: dict[str, dict[str, Any]]) -> Path:
    """``folder/results.parquet`` holding ``rows``, replaced atomically."""
    import pyarrow.parquet as pq

    path = folder / RESULTS_PARQUET
    partial = folder / f".{RESULTS_PARQUET}.writing"
    pq.write_table(table(campaign, ordered(campaign, rows)), partial)
    os.replace(partial, path)
    return path


def read_results(folder: Path) -> list[dict[str, Any]]:
    """The rows of ``folder/results.parquet`` (none if there is no such file)."""
    import pyarrow.parquet as pq

    path = folder / RESULTS_PARQUET
    if not path.is_file():
        return []
    return pq.read_table(path).to_pylist()


def describe_campaign(campaign: Campaign) -> dict[str, Any]:
    """``campaign.json``: which campaign the folder holds (its digest decides whether ``--resume`` may add to it)."""
    return {"name": campaign.name, "campaign": campaign.source, "digest": campaign.digest,
            "campaign_seed": campaign.seed, "runs": len(campaign.runs), "matrix": list(campaign.matrix_keys),
            "filter": campaign.filter.describe(), "keep": sorted(k.value for k in campaign.keep),
            "metrics": list(campaign.metrics)}


def write_campaign_json(folder: Path, campaign: Campaign) -> None:
    """``folder/campaign.json``."""
    (folder / CAMPAIGN_JSON).write_text(json.dumps(describe_campaign(campaign), indent=1) + "\n", encoding="utf-8")


def read_campaign_digest(folder: Path) -> str | None:
    """The digest ``folder/campaign.json`` records (None if it has none)."""
    try:
        data = json.loads((folder / CAMPAIGN_JSON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data.get("digest") if isinstance(data, dict) else None

"""``OUT/summary.html``: per-cell statistics and plots of a campaign's rows (one self-contained page).

A cell is one scenario with one value of every matrix key; its runs differ only by seed. Per cell and per
figure (horizontal and vertical RMS in the GNSS outages, and over all epochs): the number of runs, the median,
the 95th percentile (linear interpolation between order statistics), the mean and the sample standard
deviation (n - 1), and the largest drift of any run; failed runs are counted, not used. Plots: box plots of
the horizontal RMS in outages per value of each matrix key (whiskers at 1.5 IQR, as matplotlib draws them),
and the drift curve (RMS over a run's outages of the horizontal error at each time into the outage), the median
over each cell's runs with the 5-95 % band.
"""

from __future__ import annotations

import base64
import html
import io
import math
import warnings
from typing import Any

import numpy as np

from inssim_ros.campaign.plan import Campaign, value_text
from inssim_ros.outputs.html import html_page, png_image

FIGURES = ("in_outages.horizontal_rms_m", "in_outages.vertical_rms_m", "all.horizontal_rms_m", "all.vertical_rms_m")
BOX_METRIC_CHOICES = ("in_outages.horizontal_rms_m", "all.horizontal_rms_m")
MAX_DRIFT_CELLS = 12


def statistics(values: list[float]) -> dict[str, float | None]:
    """Median, 95th percentile, mean and sample std of the finite values (None where undefined)."""
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=np.float64)
    if finite.size == 0:
        return {"median": None, "p95": None, "mean": None, "std": None}
    return {"median": float(np.median(finite)), "p95": float(np.percentile(finite, 95.0)),
            "mean": float(np.mean(finite)), "std": float(np.std(finite, ddof=1)) if finite.size > 1 else None}


def cell_statistics(campaign: Campaign, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per cell with runs: the cell, its matrix values, counts and :func:`statistics` per figure."""
    cells: dict[str, dict[str, Any]] = {}
    for spec in campaign.runs:
        cells.setdefault(spec.cell, {"cell": spec.cell, "scenario": spec.scenario_label,
                                     "values": dict(spec.overrides), "rows": []})
    for row in rows:
        if row["cell"] in cells:
            cells[row["cell"]]["rows"].append(row)
    out = []
    for cell in cells.values():
        finished = [row for row in cell["rows"] if row.get("error") is None]
        if not cell["rows"]:
            continue
        entry = {key: cell[key] for key in ("cell", "scenario", "values")}
        entry["runs"] = len(finished)
        entry["failed"] = len(cell["rows"]) - len(finished)
        for name in FIGURES:
            if name in campaign.metrics:
                entry[name] = statistics([row.get(name) for row in finished])
        drifts = [row.get("max_drift_m") for row in finished if row.get("max_drift_m") is not None]
        entry["max_drift_m"] = max(drifts) if drifts else None
        entry["drift"] = [(row.get("drift_time_s") or [], row.get("drift_horizontal_m") or []) for row in finished]
        out.append(entry)
    return out


def _png(figure) -> str:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _box_plots(campaign: Campaign, rows: list[dict[str, Any]]) -> list[tuple[str, str]]:
    """(title, PNG) per matrix key with more than one value (one box for all runs if there is none)."""
    from matplotlib.figure import Figure

    metric = next((m for m in BOX_METRIC_CHOICES if m in campaign.metrics
                   and any(r.get(m) is not None for r in rows)), None)
    if metric is None:
        return []
    finished = [r for r in rows if r.get("error") is None and r.get(metric) is not None]
    groups = []
    for key in campaign.matrix_keys:
        values = [value_text(v) for v in campaign.matrix_values(key)]
        if len(values) > 1:
            groups.append((key, values))
    if not groups:
        groups = [("all runs", ["all"])]
    plots = []
    for key, values in groups:
        data = [[r[metric] for r in finished if key == "all runs" or value_text(r.get(key)) == value]
                for value in values]
        figure = Figure(figsize=(max(4.0, 1.2 * len(values) + 2), 3.6))
        axes = figure.subplots()
        axes.boxplot([d if d else [np.nan] for d in data], tick_labels=values)
        axes.set_xlabel(key)
        axes.set_ylabel(f"{metric} (m)")
        axes.grid(True, axis="y", alpha=0.3)
        plots.append((f"{metric} by {key}", _png(figure)))
    return plots


def _drift_plot(cells: list[dict[str, Any]]) -> tuple[str, str] | None:
    from matplotlib.figure import Figure

    shown = [c for c in cells if any(len(t) for t, _ in c["drift"])][:MAX_DRIFT_CELLS]
    if not shown:
        return None
    figure = Figure(figsize=(7.5, 4.2))
    axes = figure.subplots()
    for cell in shown:
        curves = [(np.asarray(t, dtype=np.float64), np.asarray([np.nan if v is None else v for v in h]))
                  for t, h in cell["drift"] if len(t)]
        grid = max(curves, key=lambda c: c[0][-1])[0]
        stacked = np.vstack([np.interp(grid, t, h, right=np.nan) for t, h in curves])
        with warnings.catch_warnings():  # a time no run reaches: all-NaN, drawn as a gap
            warnings.simplefilter("ignore", RuntimeWarning)
            median = np.nanmedian(stacked, axis=0)
            low, high = np.nanpercentile(stacked, [5.0, 95.0], axis=0)
        label = ", ".join([cell["scenario"], *(f"{k}={value_text(v)}" for k, v in cell["values"].items())])
        line, = axes.plot(grid, median, label=label)
        if len(curves) > 1:
            axes.fill_between(grid, low, high, color=line.get_color(), alpha=0.15)
    axes.set_xlabel("time into the GNSS outage (s)")
    axes.set_ylabel("horizontal error (m), RMS over outages")
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=7)
    return "drift against time into the outage (median over runs, 5-95 % band)", _png(figure)


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.4g}"


def page(campaign: Campaign, rows: list[dict[str, Any]]) -> str:
    """The whole HTML page."""
    cells = cell_statistics(campaign, rows)
    figures = [name for name in FIGURES if name in campaign.metrics]
    head = ["scenario", *campaign.matrix_keys, "runs", "failed"]
    head += [f"{name} {stat}" for name in figures for stat in ("median", "p95", "mean", "std")]
    head.append("max drift (m)")
    body = []
    for cell in cells:
        values = [cell["scenario"], *(value_text(cell["values"][k]) for k in campaign.matrix_keys),
                  str(cell["runs"]), str(cell["failed"])]
        values += [_number(cell[name][stat]) for name in figures for stat in ("median", "p95", "mean", "std")]
        values.append(_number(cell["max_drift_m"]))
        body.append("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in values) + "</tr>")
    plots = _box_plots(campaign, rows)
    drift = _drift_plot(cells)
    if drift is not None:
        plots.append(drift)
    images = "".join(f"<h3>{html.escape(title)}</h3>{png_image(data, alt=title)}" for title, data in plots)
    failed = [row for row in rows if row.get("error") is not None]
    failures = "".join(f"<tr><td>{html.escape(r['run_key'])}</td><td>{html.escape(str(r['error']))}</td></tr>"
                       for r in failed)
    failure_table = (f"<h2>Failed runs ({len(failed)})</h2><table><tr><th>run</th><th>error</th></tr>{failures}"
                     "</table>") if failed else ""
    return html_page(
        f"inssim campaign {campaign.name}",
        f"<h1>Campaign {html.escape(campaign.name)}</h1><p>{html.escape(campaign.source)}: {len(rows)} of "
        f"{len(campaign.runs)} runs finished ({len(failed)} failed), {html.escape(campaign.filter.describe())}; "
        "statistics over each cell's seeds (median, 95th percentile, mean, sample std), RMS in metres over the "
        "epochs inside GNSS outages and over all epochs; max drift: the largest horizontal error in any "
        "outage of any run of the cell.</p><h2>Per cell</h2><table><tr>"
        + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>" + "".join(body) + "</table>"
        f"<h2>Plots</h2>{images}{failure_table}",
        style="td,th{font-size:13px}table{border-collapse:collapse}tr:nth-child(even){background:#f4f4f4}")

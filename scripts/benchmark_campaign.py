#!/usr/bin/env python3
"""Campaign scaling: N runs of the 10 min STIM300 drive at 200 Hz (config/campaigns/drive.yaml) through the
reference filter, serially in this process and on a local Dask cluster, and what the cluster costs per run.

    .venv/bin/python scripts/benchmark_campaign.py [--runs 24] [--workers 2]

Prints: serial and cluster throughput (runs/s) and the speed-up; the scheduler overhead per run,
``(cluster wall time x workers - sum of the runs' own wall times) / runs`` (what a run costs beyond its own
work: submission, transfer of its spec and row, idle workers at the end); each worker's resident memory after
one batch and after a second batch as large (bounded: it does not grow with the number of runs). Both sides
start warm (kernels loaded) so the figures are the campaign's, not the compiler's.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def campaign_file(folder: Path, runs: int) -> Path:
    """A campaign of ``runs`` seeds of the campaign drive."""
    (folder / "drive.yaml").write_text((ROOT / "config" / "campaigns" / "drive.yaml").read_text(), encoding="utf-8")
    path = folder / "benchmark.yaml"
    path.write_text(textwrap.dedent(f"""\
        scenario: drive.yaml
        matrix: {{imu.grade: [stim300]}}
        seeds: {runs}
        filter: reference
        """), encoding="utf-8")
    return path


def _rss_mb() -> float:
    import psutil

    return psutil.Process().memory_info().rss / 1e6


def main() -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=24)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    from inssim_ros.campaign import cluster as executors
    from inssim_ros.campaign.plan import load_campaign
    from inssim_ros.campaign.runner import execute_run

    with tempfile.TemporaryDirectory() as scratch:
        campaign = load_campaign(campaign_file(Path(scratch), 2 * args.runs))
    first, second = list(campaign.runs[:args.runs]), list(campaign.runs[args.runs:])
    executors.tune_allocator()  # as inssim_campaign --serial does
    execute_run(first[0])  # kernels loaded here
    rows: list[dict] = []
    started = time.perf_counter()
    executors.run_serially(first, rows.append, lambda: False)
    serial_s = time.perf_counter() - started
    assert all(row["error"] is None for row in rows), [row["error"] for row in rows]
    samples = rows[0]["all.epochs"]
    print(f"serial (inssim_campaign --serial: one process, truth prefetched in a second thread): {args.runs} runs of "
          f"{samples} epochs in {serial_s:.2f} s = {args.runs / serial_s:.3f} runs/s")
    rows = []
    started = time.perf_counter()
    for spec in first:
        rows.append(execute_run(spec, prefetch_truth=False))
    single_s = time.perf_counter() - started
    print(f"serial, single-threaded (as on a worker): {args.runs / single_s:.3f} runs/s")

    started = time.perf_counter()
    cluster = executors.connect(scheduler=None, workers=args.workers)
    print(f"local cluster of {args.workers} workers up in {time.perf_counter() - started:.2f} s")
    try:
        warm = [cluster.client.submit(execute_run, spec, prefetch_truth=False, pure=False)
                for spec in first[:args.workers]]
        cluster.client.gather(warm)  # every worker has its kernels loaded (one run each)
        baseline = cluster.client.run(_rss_mb)
        for label, batch in (("first", first), ("second", second)):
            rows = []
            started = time.perf_counter()
            executors.run_on_cluster(cluster, batch, rows.append, lambda: False)
            wall_s = time.perf_counter() - started
            assert len(rows) == len(batch) and all(row["error"] is None for row in rows)
            work_s = sum(row["wall_time_s"] for row in rows)
            overhead_ms = 1e3 * (wall_s * args.workers - work_s) / len(batch)
            memory = cluster.client.run(_rss_mb)
            print(f"cluster ({label} batch): {len(batch)} runs in {wall_s:.2f} s = {len(batch) / wall_s:.3f} runs/s, "
                  f"speed-up {serial_s / args.runs * len(batch) / wall_s:.2f}x over serial, "
                  f"{single_s / args.runs * len(batch) / wall_s:.2f}x over single-threaded serial; overhead "
                  f"{overhead_ms:.1f} ms per run; worker RSS MB "
                  + ", ".join(f"{baseline[w]:.0f} -> {memory[w]:.0f}" for w in sorted(memory)))
    finally:
        cluster.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``inssim_campaign``: a Monte-Carlo campaign (scenarios x matrix of overrides x seeds) on Dask.

    inssim_campaign CAMPAIGN.yaml -o OUT [--scheduler ADDRESS | --workers N | --serial] [--resume | --force]
                    [--only KEY ...] [--list] [--allow-large] [--quiet]

Each run is scenario -> sample stream -> filter -> evaluation in a worker (:mod:`inssim_ros.campaign`). OUT
gets ``results.parquet`` (one row per run), ``summary.html`` and ``campaign.json``, and ``runs/`` when the
campaign keeps files. Runs go to a local cluster of N worker processes (default: one per core), to the
scheduler at ADDRESS, or, with ``--serial``, through this process one after another; the rows are the
same. ``--resume`` continues OUT: runs already in results.parquet without an error are skipped, failed ones
run again. SIGINT/SIGTERM stop the campaign within seconds: finished rows are kept (results.parquet and
summary.html are written), running ones are cancelled and a local cluster's workers killed; exit 130/143. Exit
status 1 if a run failed (its row says why).

Refused before anything is written (exit 2, one line): a campaign of more than
:data:`~inssim_ros.campaign.plan.MAX_RUNS` runs or :data:`~inssim_ros.campaign.plan.MAX_CELLS` cells (also with
``--list``); a selected cell whose run is estimated over the export's budget (:mod:`inssim_ros.cli.budget`: 4 GB
held in memory and written, or 15 min; the cell named) unless ``--allow-large``; ``--workers`` beyond
:data:`~inssim_ros.campaign.cluster.WORKERS_PER_CORE` per core; a ``--scheduler`` that is not an address.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import time
from pathlib import Path

from inssim_ros.cli.budget import BUDGET_BYTES, BUDGET_S, Estimate, OutputKind, add_allow_large_argument, estimate
from inssim_ros.cli.common import ArgumentParser, ExitStatus, prepare_output, report
from inssim_ros.cli.progress import duration_text
from inssim_ros.process import received_signal, signal_name, signal_status, working

PROGRAM = "inssim_campaign"
WRITE_INTERVAL_S = 2.0  # results.parquet is rewritten at most this often while runs finish (and at the end)
# What one run holds in its worker's memory, per IMU epoch (the truth, the filter's estimate and its evaluation:
# peak RSS 324 MB at 102,001 epochs and 753 MB at 402,001, 100 Hz IMU and 10 Hz GNSS, reference filter), and how
# fast it runs (100,000 epochs/s on a slow minute of the 2-core development machine; 180,000 idle). Files a run
# writes (an external filter's gins files, kept exports and bags) add inssim_export's costs (cli/budget.py).
RUN_MEMORY_BYTES_PER_EPOCH = 1_500.0
RUN_EPOCHS_PER_S = 100_000.0


def build_parser() -> ArgumentParser:
    """The command line."""
    from inssim_ros.campaign.plan import MAX_CELLS, MAX_RUNS

    parser = ArgumentParser(prog=PROGRAM, description="Run a Monte-Carlo campaign of simulator runs through a "
                            "filter and its evaluation, on a Dask cluster; results.parquet and summary.html.",
                            epilog=f"Limits (docs/campaigns.md, with their reasons): at most {MAX_RUNS:,} runs and "
                            f"{MAX_CELLS:,} cells; each selected cell's run within inssim_export's budget "
                            f"({BUDGET_BYTES / 1e9:g} GB held and written, or {duration_text(BUDGET_S)}) unless "
                            "--allow-large; --workers at most 4 per core. SIGINT/SIGTERM stop within seconds, "
                            "keeping the finished rows (exit 130/143; --resume runs the rest).")
    parser.add_argument("campaign", type=Path, help="campaign YAML file")
    parser.add_argument("-o", "--output", type=Path, metavar="OUT", help="folder to write (required unless --list)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:8786)")
    where.add_argument("--workers", type=_worker_count, metavar="N", help="local cluster size (default: one worker "
                       "process per core; at most 4 per core)")
    where.add_argument("--serial", action="store_true", help="no cluster: every run in this process, in order")
    again = parser.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true", help="continue OUT: skip the runs it already holds")
    again.add_argument("--force", action="store_true", help="replace OUT if it is an earlier campaign's folder")
    parser.add_argument("--only", action="append", metavar="KEY", help="run only the run with this key (repeatable; "
                        "--list prints the keys)")
    parser.add_argument("--list", action="store_true", help="print the run keys and exit")
    add_allow_large_argument(parser, output="a cell's run (held in memory and written)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _worker_count(text: str) -> int:
    import argparse

    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of workers >= 1, got {text!r}")
    return value


class Progress:
    """Runs done / total, failures and the ETA on one redrawn stderr line (only on a terminal); log lines
    printed through it go above the bar."""

    def __init__(self, total: int, *, enabled: bool) -> None:
        self.total, self.enabled = total, enabled
        self.done = self.failed = 0
        self.started = time.monotonic()

    def _bar(self) -> None:
        if not self.enabled:
            return
        fraction = self.done / self.total if self.total else 1.0
        elapsed = time.monotonic() - self.started
        eta = "-" if not self.done else time.strftime("%H:%M:%S", time.gmtime(elapsed * (self.total - self.done)
                                                                               / self.done))
        filled = int(30 * fraction)
        print(f"\r{PROGRAM}: [{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} runs, {self.failed} "
              f"failed, ETA {eta} ", end="", file=sys.stderr, flush=True)

    def log(self, line: str) -> None:
        """A line on stdout (above the bar)."""
        if self.enabled:
            print("\r\033[K", end="", file=sys.stderr, flush=True)
        print(line, flush=True)
        self._bar()

    def finished(self, row: dict) -> None:
        """Count one row, and log it (every run off a terminal; only failures on one)."""
        self.done += 1
        failed = row.get("error") is not None
        self.failed += failed
        wall = row.get("wall_time_s")
        took = "" if wall is None else f" ({wall:.2f} s)"
        line = f"{PROGRAM}: run {self.done}/{self.total} {'FAILED' if failed else 'done'}: {row['run_key']}{took}"
        if failed:
            line += f": {row['error']}"
        if failed or not self.enabled:
            self.log(line)
        else:
            self._bar()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled:
            print(file=sys.stderr, flush=True)


def run_cost(spec) -> Estimate:
    """What one run of ``spec`` (a :class:`~inssim_ros.campaign.plan.RunSpec`) holds in memory and writes, and how long
    it takes, from its scenario alone: :data:`RUN_MEMORY_BYTES_PER_EPOCH` and :data:`RUN_EPOCHS_PER_S`, and the
    export's costs of the files it writes (:mod:`inssim_ros.cli.budget`)."""
    from inssim_ros.campaign.plan import FilterKind, Keep

    kinds = set()
    if spec.filter.kind is FilterKind.COMMAND:
        kinds.add(OutputKind.GINS)
    if Keep.EXPORT in spec.keep:
        kinds |= {OutputKind.GINS, OutputKind.CSV}
    if Keep.BAG in spec.keep:
        kinds.add(OutputKind.BAG)
    files = estimate(spec.scenario, kinds)
    return Estimate(epochs=files.epochs, bytes=files.bytes + RUN_MEMORY_BYTES_PER_EPOCH * files.epochs,
                    seconds=files.seconds + files.epochs / RUN_EPOCHS_PER_S)


def oversized_cell(campaign, selected) -> str | None:
    """Why the first selected cell whose run is over the budget (:data:`~inssim_ros.cli.budget.BUDGET_BYTES`,
    :data:`~inssim_ros.cli.budget.BUDGET_S`) may not run, naming the campaign file and the cell; None if none is."""
    from inssim_ros.campaign.plan import cell_description

    seen = set()
    for spec in selected:
        if spec.cell in seen:
            continue
        seen.add(spec.cell)
        cost = run_cost(spec)
        if cost.bytes > BUDGET_BYTES or cost.seconds > BUDGET_S:
            field = "matrix" if spec.overrides else "scenario"
            return (f"{campaign.source}: {field}: {cell_description(spec)}: a run would hold and write "
                    f"{cost.describe()}, over the budget of {BUDGET_BYTES / 1e9:g} GB or {duration_text(BUDGET_S)} "
                    "a run (inssim_export's); pass --allow-large to run it anyway")
    return None


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.output is None and not args.list:
        parser.error("the following arguments are required: -o/--output")
    from inssim_ros.campaign import cluster as executors

    if args.workers is not None and args.workers > executors.max_local_workers():
        parser.error(f"argument --workers: {args.workers:,} worker processes; at most "
                     f"{executors.max_local_workers()} here ({executors.WORKERS_LIMIT_REASON})")
    if args.scheduler is not None:
        problem = executors.scheduler_address_problem(args.scheduler)
        if problem is not None:
            parser.error(f"argument --scheduler: expected a Dask scheduler's address such as tcp://HOST:8786, got "
                         f"{args.scheduler!r}: {problem}")
    from inssim_ros.campaign.plan import load_campaign
    from inssim_ros.core.scenario.fields import ScenarioError
    from inssim_ros.scratch import OutputExistsError, check_target

    try:
        campaign = load_campaign(args.campaign)
    except ScenarioError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.BAD_INPUT
    if args.list:
        for spec in campaign.runs:
            print(spec.key)
        return ExitStatus.OK
    selected = list(campaign.runs)
    if args.only:
        known = {spec.key for spec in campaign.runs}
        unknown = [key for key in args.only if key not in known]
        if unknown:
            report(PROGRAM, "error", f"{args.campaign}: --only: no run has the key {unknown[0]!r} (inssim_campaign "
                   f"{args.campaign} --list prints the {len(known)} keys)")
            return ExitStatus.BAD_INPUT
        selected = [spec for spec in campaign.runs if spec.key in set(args.only)]
    if not args.allow_large:
        problem = oversized_cell(campaign, selected)
        if problem is not None:
            report(PROGRAM, "error", problem)
            return ExitStatus.BAD_INPUT

    from inssim_ros.campaign import results

    try:
        executors.check_extras()
    except executors.MissingExtrasError as exc:
        report(PROGRAM, "error", str(exc))
        return ExitStatus.RUNTIME_ERROR
    out = args.output
    previous: dict[str, dict] = {}
    try:
        if args.resume and out.is_dir() and (out / results.CAMPAIGN_JSON).is_file():
            recorded = results.read_campaign_digest(out)
            if recorded != campaign.digest:
                raise OutputExistsError(f"{out} holds another campaign (or this one before its campaign or scenario "
                                        "files changed); --resume continues only the same campaign (use a new OUT "
                                        "or --force)")
            previous = {row["run_key"]: row for row in results.read_results(out)}
        elif args.resume and out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise OutputExistsError(f"{out} is not an inssim_campaign folder (no {results.CAMPAIGN_JSON}); nothing to "
                                    "resume")
        else:
            check_target(out, force=args.force, kind="inssim_campaign folder", marker=results.CAMPAIGN_JSON)
    except OutputExistsError as exc:
        report(PROGRAM, "error", str(exc) + ("" if args.resume else "; --resume continues an earlier campaign"))
        return ExitStatus.BAD_INPUT
    except OSError as exc:
        report(PROGRAM, "error", f"cannot read {out}: {exc.strerror or exc}")
        return ExitStatus.RUNTIME_ERROR
    finished_keys = {key for key, row in previous.items() if row.get("error") is None}
    todo = [spec for spec in selected if spec.key not in finished_keys]
    rows = dict(previous)
    prepare_output(PROGRAM, out)
    with working():  # from here a signal is a stop (results are written for what finished), not an exit
        try:
            if args.force and out.is_dir() and not args.resume:
                shutil.rmtree(out)
            out.mkdir(parents=True, exist_ok=True)
            results.write_campaign_json(out, campaign)
        except OSError as exc:
            report(PROGRAM, "error", f"cannot write to {out}: {exc.strerror or exc}")
            return ExitStatus.RUNTIME_ERROR
        if campaign.keep:
            from dataclasses import replace

            runs_dir = (out / results.RUNS_DIR).resolve()
            todo = [replace(spec, keep_dir=str(runs_dir / spec.slug)) for spec in todo]
        skipped = len(selected) - len(todo)
        print(f"{PROGRAM}: {campaign.source}: {_runs(len(campaign.runs))} ({len(selected)} selected"
              + (f", {skipped} already in {out / results.RESULTS_PARQUET}" if skipped else "")
              + f"), {campaign.filter.describe()}", flush=True)
        return _run(args, campaign, todo, rows, executors, results)


def _runs(count: int) -> str:
    return f"{count} run" + ("" if count == 1 else "s")


def _run(args, campaign, todo, rows, executors, results) -> int:
    out = args.output
    progress = Progress(len(todo), enabled=sys.stderr.isatty() and not args.quiet)
    last_write = [time.monotonic()]

    def save() -> None:
        results.write_results(out, campaign, rows)
        last_write[0] = time.monotonic()

    def on_row(row: dict) -> None:
        rows[row["run_key"]] = row
        progress.finished(row)
        if time.monotonic() - last_write[0] >= WRITE_INTERVAL_S:
            save()

    def stop() -> bool:
        return received_signal() is not None

    cluster = None
    with working():
        try:
            if todo and not args.serial:
                workers = args.workers or executors.local_worker_count()
                where = args.scheduler or f"a local cluster of {workers} worker processes"
                progress.log(f"{PROGRAM}: starting {where}")
                cluster = executors.connect(scheduler=args.scheduler, workers=workers)
                dashboard = cluster.dashboard
                if dashboard:
                    progress.log(f"{PROGRAM}: Dask dashboard: {dashboard}" + executors.dashboard_note())
                if not stop():
                    executors.run_on_cluster(cluster, todo, on_row, stop)
            elif todo:
                executors.run_serially(todo, on_row, stop)
        except OSError as exc:  # the scheduler unreachable, a full disk, and the like
            progress.close()
            report(PROGRAM, "error", f"stopped: {exc.strerror or exc}; finished runs are kept in "
                   f"{out / results.RESULTS_PARQUET} (--resume runs the rest)")
            with contextlib.suppress(OSError):
                _finish(out, campaign, rows, results)
            return ExitStatus.RUNTIME_ERROR
        finally:
            if cluster is not None:
                cluster.close(at_once=stop())
        progress.close()
        written = _finish(out, campaign, rows, results)
    signum = received_signal()
    done = sum(1 for row in rows.values() if row.get("error") is None)
    failed = [row for row in rows.values() if row.get("error") is not None]
    if signum is not None:
        report(PROGRAM, f"interrupted by {signal_name(signum)}", f"{done} of {len(campaign.runs)} runs finished are "
               f"in {written}; --resume runs the rest")
        return signal_status(signum)
    print(f"{PROGRAM}: {done} of {len(campaign.runs)} runs finished, {len(failed)} failed; wrote {written} and "
          f"{out / results.SUMMARY_HTML}")
    return ExitStatus.RUNTIME_ERROR if failed else ExitStatus.OK


def _finish(out: Path, campaign, rows: dict, results) -> Path:
    """results.parquet and summary.html for the rows there are."""
    from inssim_ros.campaign.summary import page

    path = results.write_results(out, campaign, rows)
    (out / results.SUMMARY_HTML).write_text(page(campaign, results.ordered(campaign, rows)), encoding="utf-8")
    return path


if __name__ == "__main__":
    sys.exit(main())

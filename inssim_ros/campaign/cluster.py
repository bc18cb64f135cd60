"""Handing runs to Dask distributed (a local cluster, or a scheduler's address), or running them here.

Every executor calls the same :func:`~inssim_ros.campaign.runner.execute_run` on the same picklable
:class:`~inssim_ros.campaign.plan.RunSpec`, so a run's row does not depend on where it ran. At most
:data:`IN_FLIGHT_PER_THREAD` runs per worker thread are submitted at a time (the client's and the scheduler's
memory stay bounded whatever the number of runs), each single-threaded on its worker (its truth is not
prefetched in a second thread: the other cores run other runs, so a second thread would only contend).
``stop()`` is asked every :data:`POLL_S` while runs are in flight, and a stop cancels what has not finished; a
local cluster is then ended at once (:meth:`Cluster.close`: its worker processes and what they started are
killed, as their runs are cancelled anyway). A run whose worker died (``KilledWorker``, after Dask's own retries) is
a row with that error, like any other failing run.

The local cluster's worker processes never see a Ctrl-C or a SIGTERM (:func:`_children_block_signals`): only this
process decides what stops, and it ends them itself.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib.util
import os
import signal
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from inssim_ros.campaign.plan import RunSpec
from inssim_ros.campaign.runner import execute_run, identity
from inssim_ros.process import Interrupted

IN_FLIGHT_PER_THREAD = 4
POLL_S = 0.5  # how often a waiting client looks at stop()
KILL_WAIT_S = 2.0  # how long a stop waits for the killed worker processes to be gone
# Dask's own log lines (a task cancelled by a stop, a worker that died, a port taken) are not the user's business
# here: the program says what happened to each run.
QUIET_DASK = {"DASK_LOGGING__DISTRIBUTED": "critical"}
# glibc's malloc serves an allocation above its mmap threshold with fresh pages from the kernel, faulted in one by
# one and returned on free; a run allocates many arrays of 0.1-15 MB, so its processes serve allocations up to
# 32 MiB from the heap instead (mallopt M_MMAP_THRESHOLD; the environment variable for worker processes): 47k page
# faults per run become 1.5k, 8-10 % of a run's time on a worker (measured, scripts/benchmark_campaign.py).
MMAP_THRESHOLD_BYTES = 32 * 2**20
M_MMAP_THRESHOLD = -3  # glibc malloc.h
# Dask's statistical profiler samples every task thread's stack every 10 ms, holding the GIL: 20-30 % of a run's
# time (measured: 0.89 s per run in a worker thread with it, 0.77 s without, 0.71 s in a plain process).
LOCAL_WORKER_CONFIG = {"distributed.worker.profile.enabled": False,
                       "distributed.nanny.pre-spawn-environ": {"MALLOC_MMAP_THRESHOLD_": str(MMAP_THRESHOLD_BYTES)}}
Row = dict[str, Any]


class MissingExtrasError(RuntimeError):
    """Dask distributed or pyarrow is not installed."""


EXTRAS_HINT = "pip install 'dask[distributed]' pyarrow  (or: pip install 'inssim_ros[campaign]')"


def check_extras() -> None:
    """Import what a campaign needs beyond the package's own dependencies, or say how to install it (Dask's own log
    lines silenced first, :data:`QUIET_DASK`: Dask reads its configuration once, when imported)."""
    for name, value in QUIET_DASK.items():
        os.environ.setdefault(name, value)
    missing = []
    for module in ("distributed", "pyarrow"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise MissingExtrasError(f"a campaign needs {' and '.join(missing)}, which is not installed: {EXTRAS_HINT}")


def local_worker_count() -> int:
    """One worker per core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


# A local cluster's size: a run is single-threaded and busy computing, so workers beyond the cores only share them,
# and each worker process holds 300-400 MB; an external filter that waits on its files gains from a few per core.
WORKERS_PER_CORE = 4
WORKERS_LIMIT_REASON = (f"{WORKERS_PER_CORE} per core: a run keeps one core busy and each worker process holds "
                        "300-400 MB; for more, start a Dask cluster and pass --scheduler")


def max_local_workers() -> int:
    """The largest local cluster (:data:`WORKERS_PER_CORE` per core this process may run on)."""
    return WORKERS_PER_CORE * local_worker_count()


SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss")  # the comm backends distributed ships that another process can reach


def scheduler_address_problem(address: str) -> str | None:
    """None if ``address`` has the form of a Dask scheduler's address (``[SCHEME://]HOST:PORT``, the scheme one of
    :data:`SCHEDULER_SCHEMES`, tcp if none), else what is wrong with it (standard library only: the form is checked
    before Dask is imported; whether a scheduler answers there is learnt by connecting)."""
    scheme, separator, location = address.partition("://")
    if not separator:
        scheme, location = "tcp", address
    if scheme not in SCHEDULER_SCHEMES:
        return f"unknown scheme {scheme!r} (accepted: {', '.join(SCHEDULER_SCHEMES)})"
    if location.startswith("["):  # [IPv6]:port
        host, _, rest = location[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else None
    else:
        host, colon, port = location.rpartition(":")
        if not colon:
            host, port = location, None
    if port is None or not port:
        return "no port (HOST:PORT)"
    if not host or any(c.isspace() or c in "/@?#" for c in host):
        return f"{host!r} is not a host name or address"
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        return f"the port {port!r} is not a whole number 1 .. 65535"
    return None


def dashboard_note() -> str:
    """What the dashboard line adds when bokeh, which draws its pages, is not installed here."""
    if importlib.util.find_spec("bokeh") is None:
        return " (its pages need bokeh>=3.1 installed with the scheduler)"
    return ""


def tune_allocator() -> None:
    """This process's malloc as a worker's (:data:`MMAP_THRESHOLD_BYTES`); nothing where malloc is not glibc's."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)


def run_serially(specs: Iterable[RunSpec], on_row: Callable[[Row], None], stop: Callable[[], bool]) -> None:
    """Every run in this process, in order (with the workers' allocator setting, :func:`tune_allocator`); a signal
    received meanwhile stops the run it is in, which has no row then."""
    tune_allocator()
    for spec in specs:
        if stop():
            return
        try:
            row = execute_run(spec)
        except Interrupted:
            return
        on_row(row)


@dataclass
class Cluster:
    """A connected Dask client (and the local cluster it started, if any)."""

    client: Any
    local: Any = None

    @property
    def threads(self) -> int:
        """Worker threads the scheduler knows now."""
        workers = self.client.scheduler_info(n_workers=-1).get("workers", {})
        return max(1, sum(int(w.get("nthreads", 1)) for w in workers.values()))

    @property
    def dashboard(self) -> str | None:
        """The dashboard's address when the scheduler serves one."""
        services = self.client.scheduler_info().get("services", {})
        return self.client.dashboard_link if "dashboard" in services else None

    def close(self, *, at_once: bool = False) -> None:
        """Disconnect, and stop the local cluster. ``at_once`` (after a stop, with runs cancelled): its worker
        processes and every process they started (an external filter's command) are killed first, instead of
        waiting up to 4 s for a worker busy in a run to close itself."""
        if at_once and self.local is not None:
            with contextlib.suppress(Exception):
                self._kill_workers()
        with contextlib.suppress(Exception):
            self.client.close()
        if self.local is not None:
            with contextlib.suppress(Exception):
                self.local.close()

    def _kill_workers(self) -> None:
        """SIGKILL the local cluster's worker processes and their descendants (the nannies told first not to start
        new ones)."""
        import psutil  # a dependency of distributed

        nannies = list(self.local.workers.values())

        async def no_restarts() -> None:
            for nanny in nannies:
                nanny.close_gracefully(reason="inssim_campaign stopped")

        self.local.sync(no_restarts)
        processes = []
        for nanny in nannies:
            with contextlib.suppress(psutil.Error, TypeError, ValueError):
                worker = psutil.Process(nanny.pid)
                processes += [worker, *worker.children(recursive=True)]
        for process in processes:
            with contextlib.suppress(psutil.Error):
                process.kill()
        psutil.wait_procs(processes, timeout=KILL_WAIT_S)


@contextlib.contextmanager
def _children_block_signals() -> Iterator[None]:
    """Start the local cluster with SIGINT, SIGTERM and SIGHUP blocked in this thread: the threads the cluster starts
    meanwhile (its event loop, and the threads that spawn the worker processes) keep that signal mask for good, and
    a process inherits the mask of the thread that started it and keeps it across exec. So a Ctrl-C at the terminal,
    which reaches the whole process group, never reaches the workers (or the commands they run): only this process
    decides what stops, and it ends them itself. This process keeps its handlers: a signal that arrives meanwhile is
    taken by one of its threads that does not block it (numpy's BLAS threads, say), and Python runs the handler in
    the main thread as always, or it stays pending until the block ends. (Ignoring the signals while the workers
    start, which they would inherit too, loses a signal that such a thread takes meanwhile.)"""
    from multiprocessing import resource_tracker

    # Started here first: its start in another thread (Dask's event loop, spawning the workers) would end with
    # SIGINT and SIGTERM unblocked in that thread (CPython unblocks them instead of restoring the mask it found).
    resource_tracker.ensure_running()
    names = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, names)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def connect(*, scheduler: str | None, workers: int) -> Cluster:
    """A client of the scheduler at ``scheduler``, or of a new local cluster of ``workers`` single-threaded worker
    processes (numba and the filter are single-threaded; one process per core scales)."""
    for name, value in QUIET_DASK.items():
        os.environ.setdefault(name, value)
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return Cluster(client=Client(scheduler, timeout="30s"))
    with _children_block_signals(), dask.config.set(LOCAL_WORKER_CONFIG), warnings.catch_warnings():
        # Another cluster's dashboard on Dask's port: this one takes another port, which the dashboard line gives.
        warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
        local = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True)
    return Cluster(client=Client(local), local=local)


def _failed_row(spec: RunSpec, exc: BaseException) -> Row:
    name = type(exc).__name__
    reason = "the worker running it died" if name == "KilledWorker" else f"{name}: {exc}"
    return {**identity(spec), "error": reason, "wall_time_s": None, "worker": None}


def run_on_cluster(cluster: Cluster, specs: list[RunSpec], on_row: Callable[[Row], None],
                   stop: Callable[[], bool]) -> None:
    """Every run on the cluster, at most a few per worker thread in flight; rows as they finish."""
    from distributed import wait

    client = cluster.client
    pending = iter(specs)
    in_flight: dict[Any, RunSpec] = {}

    def submit_more() -> None:
        limit = IN_FLIGHT_PER_THREAD * cluster.threads
        while len(in_flight) < limit:
            spec = next(pending, None)
            if spec is None:
                return
            future = client.submit(execute_run, spec, prefetch_truth=False, pure=False, key=f"inssim-run-{spec.slug}")
            in_flight[future] = spec

    submit_more()
    try:
        while in_flight:
            if stop():
                return
            try:
                done, _ = wait(list(in_flight), timeout=POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:  # none finished within POLL_S: look at stop() and wait again
                continue
            for future in done:
                spec = in_flight.pop(future)
                try:
                    row = future.result()
                except Exception as exc:
                    row = _failed_row(spec, exc)
                on_row(row)
                future.release()
            if not stop():
                submit_more()
    finally:
        if in_flight:
            with contextlib.suppress(Exception):
                client.cancel(list(in_flight))

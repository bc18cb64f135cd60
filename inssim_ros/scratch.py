"""Outputs that appear complete or not at all, and scratch space that never outlives its run.

Every program writes an output (a folder or a file) ``OUT`` first as ``OUT.inssim-partial-<pid>`` beside
it, and renames it into place when it is complete (:class:`Scratch`). While it writes, it holds an
exclusive ``flock`` on that scratch entry; the kernel drops the lock when the process ends, however it
ends (SIGKILL, a crash, a power-off leaves no lock either). So a scratch entry that can be locked is
stale: :func:`sweep_stale`, called by every program before it writes into a folder, removes those and
says so. A running writer's entry is never touched.

Replacing an existing ``OUT`` (``--force``) first renames it to ``OUT.inssim-replaced-<pid>`` (removed
once the new one is in place, or by the next sweep), so ``OUT`` is at every moment the old output, the
new one, or absent; never a mix.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path
from types import TracebackType

try:
    import fcntl
except ImportError:  # not POSIX: locks are not available, stale entries are recognized by their pid alone
    fcntl = None

SCRATCH_MARK = ".inssim-partial-"
REPLACED_MARK = ".inssim-replaced-"
MARKS = (SCRATCH_MARK, REPLACED_MARK)


class OutputExistsError(Exception):
    """The target exists and may not be replaced; the message says why."""


def scratch_name(target: Path, mark: str = SCRATCH_MARK) -> Path:
    """``OUT.inssim-partial-<pid>`` beside ``OUT``."""
    return target.with_name(f"{target.name}{mark}{os.getpid()}")


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _lock(path: Path) -> int | None:
    """An fd holding an exclusive lock on ``path``, or None if another process holds one."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    if fcntl is None:
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def sweep_stale(folder: Path) -> list[str]:
    """Remove the scratch entries in ``folder`` whose writer has ended; one note per entry removed."""
    notes = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return notes
    for entry in entries:
        mark = next((m for m in MARKS if m in entry.name), None)
        if mark is None:
            continue
        pid_text = entry.name.rsplit(mark, 1)[1]
        if not pid_text.isdigit() or int(pid_text) == os.getpid():
            continue
        fd = _lock(entry)
        if fd is None:
            continue  # locked: its writer is running
        try:
            if fcntl is None and _pid_alive(int(pid_text)):
                continue
            size = _size(entry)
            _remove(entry)
            notes.append(f"removed {entry} ({size / 1e6:.1f} MB), left by an earlier run that was stopped "
                         "before it finished")
        finally:
            os.close(fd)
    return notes


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            with contextlib.suppress(OSError):
                total += os.stat(os.path.join(root, name)).st_size
    return total


def check_target(target: Path, *, force: bool, kind: str, marker: str | None) -> None:
    """Refuse a ``target`` that exists, unless it is an empty folder, or ``force`` and it is ``kind`` (a folder
    holding ``marker``: what this program writes), so ``--force`` never deletes anything else."""
    target = Path(target)
    if not target.exists() and not target.is_symlink():
        return
    if target.is_dir() and not target.is_symlink():
        if not any(target.iterdir()):
            return
        if force and (marker is None or (target / marker).exists()):
            return
        if force:
            raise OutputExistsError(f"{target} exists and is not an {kind} (no {marker} in it); not replacing it")
        raise OutputExistsError(f"{target} exists and is not empty (use --force to replace it)")
    if force and marker is None:
        return
    raise OutputExistsError(f"{target} exists and is not a folder; not replacing it")


class Scratch:
    """``with Scratch(target, directory=True) as scratch:`` write into ``scratch.path``, then
    ``scratch.commit()``; leaving the block without a commit removes the scratch entry.

    ``directory``: a folder (created empty) or a file (created by the caller at ``path``).
    """

    def __init__(self, target: str | Path, *, directory: bool) -> None:
        self.target = Path(target)
        self.path = scratch_name(self.target)
        self.directory = directory
        self.committed = False
        self._fd: int | None = None

    def __enter__(self) -> Scratch:
        self.target.parent.mkdir(parents=True, exist_ok=True)
        _remove(self.path)  # our own pid's leftover (pid reuse): not a running writer
        if self.directory:
            self.path.mkdir()
        else:
            self.path.touch()
        self._fd = _lock(self.path)
        return self

    def commit(self, source: Path | None = None) -> None:
        """Move the scratch entry (or ``source``, an entry inside the scratch folder) into place, replacing
        ``target`` if it exists."""
        replaced = None
        if self.target.exists() and not (self.target.is_dir() and not any(self.target.iterdir())):
            replaced = scratch_name(self.target, REPLACED_MARK)
            _remove(replaced)
            os.replace(self.target, replaced)
        os.replace(self.path if source is None else source, self.target)
        self.committed = True
        if source is not None:
            _remove(self.path)
        if replaced is not None:
            _remove(replaced)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if not self.committed:
            _remove(self.path)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

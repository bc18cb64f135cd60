"""The process environment a program needs, set before numpy or rclpy is imported (standard library only).

:func:`inssim_ros.process.run` calls :func:`prepare` first. Conventions: functions only, nothing happens at
import; :func:`ros_library_dirs`, :func:`library_path` and :func:`ros_home` take what they read as arguments
(tested on real folders); :func:`use_own_libraries` and :func:`provide_log_folder` apply them to this process.

- **Libraries.** The dynamic loader must find the ROS libraries of the installation this interpreter imports
  rclpy and the message packages from: the library folders of the site-packages folders on ``sys.path`` (their
  ``ros_*.libs``, and the prefix's ``lib`` when it holds ROS libraries). A parent in another virtualenv with the
  ROS wheels passes on its ``LD_LIBRARY_PATH`` and ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1``, so the wheels' bootstrap
  (``ros_wheels_bootstrapper.pth``) skips ours and the loader would take that venv's libraries, or none. When one
  of our folders is missing from ``LD_LIBRARY_PATH``, or a folder before it holds a library of the same name, the
  value becomes our folders followed by its other entries (in order, once each); otherwise it is left alone (an
  apt-installed ROS with its setup.bash sourced already serves). The loader reads ``LD_LIBRARY_PATH`` once, when
  the process starts, so a new value only takes effect in a new process image: the program re-executes its own
  command line (``sys.orig_argv``, unchanged) with it and ``_ROS_WHEELS_BOOTSTRAP_COMPLETE=1`` (so the bootstrap
  does not reorder it). :data:`REEXEC_MARKER` allows one re-execution and is not passed on. Only a process whose
  command line names the program re-executes; a host running the entry point in-process keeps its image.
- **Log folder.** rcl writes its log files to ``ROS_LOG_DIR``, else ``$ROS_HOME/log``, else ``$HOME/.ros/log``;
  with none of the three (cron, systemd, ``env -i``) ``rclpy.init`` fails. Then ``ROS_HOME`` is set to ``.ros``
  in the account's home from the password database (where ROS would write with ``HOME`` set), or when that
  cannot be had, ``<temp dir>/ros-<uid>`` (mode 700, owned by this user; a link there is refused). Nothing
  changes when ``HOME``, ``ROS_LOG_DIR`` or ``ROS_HOME`` is set (not empty).
"""

from __future__ import annotations

import contextlib
import glob
import os
import pwd
import stat
import sys
import tempfile
from collections.abc import Mapping, Sequence

LIBRARY_PATH_VARIABLE = "LD_LIBRARY_PATH"
BOOTSTRAP_VARIABLE = "_ROS_WHEELS_BOOTSTRAP_COMPLETE"  # ros_wheels_bootstrapper's guard
REEXEC_MARKER = "_INSSIM_ROS_REEXECUTED"  # present across our one re-execution
SITE_FOLDER_NAMES = ("site-packages", "dist-packages")
WHEEL_LIBRARY_FOLDERS = "ros_*.libs"  # auditwheel's folders of the libraries a ROS wheel bundles
ROS_LIBRARY_PATTERNS = ("librcl.so", "lib*__rosidl_typesupport_c.so")  # a prefix's lib with ROS in it
LIBRARY_MARK = ".so"  # in the name of every shared library (libx.so, libx.so.2.14)
LOG_VARIABLES = ("HOME", "ROS_LOG_DIR", "ROS_HOME")  # any of them set: rcl has its log folder
ROS_HOME_VARIABLE = "ROS_HOME"
ROS_HOME_FOLDER = ".ros"
TEMP_ROS_HOME = "ros-{uid}"
PRIVATE_MODE = 0o700


def _holds_ros_libraries(folder: str) -> bool:
    return any(glob.glob(os.path.join(glob.escape(folder), pattern)) for pattern in ROS_LIBRARY_PATTERNS)


def ros_library_dirs(path_entries: Sequence[str]) -> list[str]:
    """The library folders of the ROS installations whose site-packages are in ``path_entries`` (``sys.path``),
    in that order, once each."""
    found: dict[str, str] = {}  # real path -> the folder as found
    for entry in (entry.rstrip(os.sep) for entry in path_entries):
        if os.path.basename(entry) not in SITE_FOLDER_NAMES:
            continue
        prefix_lib = os.path.dirname(os.path.dirname(entry))
        candidates = [prefix_lib] if _holds_ros_libraries(prefix_lib) else []
        candidates += sorted(glob.glob(os.path.join(glob.escape(entry), WHEEL_LIBRARY_FOLDERS)))
        for folder in candidates:
            if os.path.isdir(folder):
                found.setdefault(os.path.realpath(folder), folder)
    return list(found.values())


def _libraries(folder: str) -> set[str]:
    with contextlib.suppress(OSError):
        return {name for name in os.listdir(folder) if LIBRARY_MARK in name}
    return set()


def _shadowed(entries: Sequence[str], real: Sequence[str], ours_real: set[str]) -> bool:
    """A folder not ours, before one of ours, holds a library of the same name (the loader would take it)."""
    others: set[str] = set()  # the library names in the other folders so far
    for entry, resolved in zip(entries, real, strict=True):
        if resolved not in ours_real:
            others |= _libraries(entry)
        elif others & _libraries(entry):
            return True
    return False


def library_path(current: str, ours: Sequence[str]) -> str | None:
    """The ``LD_LIBRARY_PATH`` that finds ``ours`` first, or None when ``current`` already does (each of ours on
    it, found first: module docstring). Folders compare by real path; empty entries are dropped."""
    entries = [entry for entry in current.split(os.pathsep) if entry]
    real = [os.path.realpath(entry) for entry in entries]
    ours_real = {os.path.realpath(folder) for folder in ours}
    if ours_real <= set(real) and not _shadowed(entries, real, ours_real):
        return None
    kept: list[str] = []
    seen = set(ours_real)
    for entry, resolved in zip(entries, real, strict=True):
        if resolved not in seen:
            seen.add(resolved)
            kept.append(entry)
    return os.pathsep.join([*ours, *kept])


def _own_folder(folder: str, uid: int) -> bool:
    """``folder`` exists or was made, is a directory (not a link), owned by ``uid`` and writable."""
    try:
        os.makedirs(folder, mode=PRIVATE_MODE, exist_ok=True)
        status = os.lstat(folder)
    except OSError:
        return False
    return stat.S_ISDIR(status.st_mode) and status.st_uid == uid and os.access(folder, os.W_OK | os.X_OK)


def ros_home(environ: Mapping[str, str], *, account_home: str | None, temp_dir: str, uid: int) -> str | None:
    """The ``ROS_HOME`` to give rcl (made if missing), or None when ``environ`` already gives it a log folder or
    no candidate can be had (module docstring)."""
    if any(environ.get(name) for name in LOG_VARIABLES):
        return None
    candidates = [os.path.join(account_home, ROS_HOME_FOLDER)] if account_home and os.path.isdir(account_home) else []
    candidates.append(os.path.join(temp_dir, TEMP_ROS_HOME.format(uid=uid)))
    return next((folder for folder in candidates if _own_folder(folder, uid)), None)


def _account_home(uid: int) -> str | None:
    try:
        return pwd.getpwuid(uid).pw_dir
    except KeyError:  # a uid without an entry (a container's arbitrary user)
        return None


def _warn(program: str, message: str) -> None:
    print(f"{program}: warning: {message}", file=sys.stderr, flush=True)


def provide_log_folder() -> None:
    """Set ``ROS_HOME`` in this process's environment when rcl would have no log folder (:func:`ros_home`)."""
    uid = os.getuid()
    home = ros_home(os.environ, account_home=_account_home(uid), temp_dir=tempfile.gettempdir(), uid=uid)
    if home is not None:
        os.environ[ROS_HOME_VARIABLE] = home


def use_own_libraries(program: str) -> None:
    """Re-execute this process when ``LD_LIBRARY_PATH`` does not find our ROS libraries first (module docstring);
    then it does not return. Not when the command line does not name ``program`` (an in-process host)."""
    reexecuted = os.environ.pop(REEXEC_MARKER, None) is not None
    if not any(os.path.basename(argument) == program for argument in sys.orig_argv[1:]):
        return
    new_path = library_path(os.environ.get(LIBRARY_PATH_VARIABLE, ""), ros_library_dirs(sys.path))
    if new_path is None:
        return
    if reexecuted:
        _warn(program, f"{LIBRARY_PATH_VARIABLE} still does not find this installation's ROS libraries first after "
                       "a restart; continuing")
        return
    environ = {**os.environ, LIBRARY_PATH_VARIABLE: new_path, BOOTSTRAP_VARIABLE: "1", REEXEC_MARKER: "1"}
    try:
        os.execve(sys.executable, sys.orig_argv, environ)
    except OSError as exc:
        _warn(program, f"cannot restart with {LIBRARY_PATH_VARIABLE} set ({exc}); continuing")


def prepare(program: str) -> None:
    """Both rules for the program ``program`` (module docstring); may re-execute the process."""
    provide_log_folder()
    use_own_libraries(program)

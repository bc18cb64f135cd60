"""How the core compiles its sequential kernels (numba, cached on disk).

The machine code is cached with numba's own ``cache=True``, so a new process loads the kernels instead of
compiling them again. numba keys each cache entry on the kernel's own source file only, but kernels here
inline kernels from other core modules: an edit to ``nav/mechanization.py`` would leave a stale
``truth/motion.py`` kernel in the cache. So every version of the core gets its own cache folder, named by a
digest of all core modules (:func:`cache_directory`), and numba is pointed at it through its documented
``config.CACHE_DIR`` (what ``NUMBA_CACHE_DIR`` sets; the environment itself is left alone, so child processes
choose their own folder). Only public numba API is used. ``config.CACHE_DIR`` is numba's setting for the
whole process: another library's ``cache=True`` kernels in the same process are cached in that folder too.

``error_model='numpy'`` turns division by zero into inf/nan instead of an
exception check in every division of the hot loops; the kernels never divide
by a value that can be zero for a valid scenario.

numba itself (a quarter of a second to import) is loaded only when the first
kernel is called: until then a decorated kernel is a placeholder. The first
call compiles nothing by itself; it loads numba, makes every placeholder's
dispatcher, and puts the dispatchers in place of the placeholders in the
package's modules, so kernels calling kernels see dispatchers (numba resolves
a kernel's globals when it compiles it). A program that refuses its input
therefore answers without loading numba.
"""

from __future__ import annotations

import functools
import hashlib
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable)

_CORE_DIR = Path(__file__).resolve().parent
_PACKAGE = __name__.split(".")[0]


@functools.cache
def core_source_digest() -> bytes:
    """sha256 over the paths (inside core) and contents of every module of the core and its subpackages
    (computed once per process)."""
    digest = hashlib.sha256()
    for path in sorted(_CORE_DIR.rglob("*.py")):
        digest.update(path.relative_to(_CORE_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.digest()


CACHE_FOLDER_PREFIX = "inssim_ros-"


def cache_directory() -> Path:
    """The cache folder of this version of the core: ``inssim_ros-<digest>`` under ``NUMBA_CACHE_DIR`` when it
    is set, else in ``core/__pycache__`` when that is writable (a source checkout), else under the user's cache
    directory (``$XDG_CACHE_HOME`` or ``~/.cache``, ``inssim_ros/``: an installation read-only to its user)."""
    name = CACHE_FOLDER_PREFIX + core_source_digest().hex()[:20]
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / name
    in_tree = _CORE_DIR / "__pycache__"
    if os.access(in_tree if in_tree.exists() else _CORE_DIR, os.W_OK):
        return in_tree / name
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return user_cache / "inssim_ros" / name


def _dispatcher(func: Callable, *, inline: bool) -> Any:
    import numba

    if inline:
        return numba.njit(nogil=True, error_model="numpy", inline="always")(func)
    return numba.njit(nogil=True, error_model="numpy", cache=True)(func)


class _Kernel:
    """A kernel before numba is loaded; calling it loads every kernel (:func:`_load_all`)."""

    def __init__(self, func: Callable, *, inline: bool) -> None:
        functools.update_wrapper(self, func)
        self.py_func = func
        self.inline = inline
        self.dispatcher: Any = None

    def __call__(self, *args: Any) -> Any:
        if self.dispatcher is None:
            _load_all()
        return self.dispatcher(*args)


_pending: list[_Kernel] = []
_loaded = False
_load_lock = threading.Lock()


def _load_all() -> None:
    """Make every pending kernel's dispatcher and put it in place of its placeholder in the package's modules."""
    global _loaded
    with _load_lock:
        if _loaded:
            return
        import numba

        numba.config.CACHE_DIR = str(cache_directory())  # read when each dispatcher's cache is made, just below
        for kernel in _pending:
            kernel.dispatcher = _dispatcher(kernel.py_func, inline=kernel.inline)
        for name, module in list(sys.modules.items()):
            if name == _PACKAGE or name.startswith(_PACKAGE + "."):
                for attribute, value in list(vars(module).items()):
                    if isinstance(value, _Kernel):
                        setattr(module, attribute, value.dispatcher)
        _pending.clear()
        _loaded = True


def _decorate(func: Callable, *, inline: bool) -> Any:
    with _load_lock:
        if not _loaded:
            kernel = _Kernel(func, inline=inline)
            _pending.append(kernel)
            return kernel
    return _dispatcher(func, inline=inline)


def jit(func: F) -> F:
    """Compile ``func`` lazily (on first call) with the project's numba options and cache."""
    return _decorate(func, inline=False)


def jit_inline(func: F) -> F:
    """:func:`jit` for small hot helpers: inlined into every caller at numba IR level (LLVM does not always
    inline a call that returns a large tuple, and the call then costs a third of the truth kernel)."""
    return _decorate(func, inline=True)

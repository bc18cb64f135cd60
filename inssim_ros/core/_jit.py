"""How the core compiles its sequential kernels (numba, cached on disk).

The machine code is cached (next to the modules, or in numba's user-wide cache
directory when the package is installed read-only, or in ``NUMBA_CACHE_DIR``),
so a new process loads the kernels instead of compiling them again.

numba keys each cache entry on the source of the kernel's own file only, but
kernels here inline kernels from other core modules: an edit to
``mechanization.py`` would leave a stale ``truth.py`` kernel in the cache. So
the kernels' caches are stamped with a digest of every core module instead.

``error_model='numpy'`` turns division by zero into inf/nan instead of an
exception check in every division of the hot loops; the kernels never divide
by a value that can be zero for a valid scenario.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar, TypeVar

import numba
from numba.core import caching

F = TypeVar("F", bound=Callable)

_CORE_DIR = Path(__file__).resolve().parent


@functools.cache
def core_source_digest() -> bytes:
    """sha256 over the names and contents of every module of the core (computed once per process)."""
    digest = hashlib.sha256()
    for path in sorted(_CORE_DIR.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.digest()


class _WholeCoreStamp:
    """Cache-locator mixin: entries are valid only for the exact core sources they were built from."""

    def get_source_stamp(self) -> bytes:
        return core_source_digest()


class _UserProvidedLocator(_WholeCoreStamp, caching.UserProvidedCacheLocator):
    pass


class _InTreeLocator(_WholeCoreStamp, caching.InTreeCacheLocator):
    pass


class _UserWideLocator(_WholeCoreStamp, caching.UserWideCacheLocator):
    pass


class _CoreCacheImpl(caching.CompileResultCacheImpl):
    _locator_classes: ClassVar[list[type]] = [_UserProvidedLocator, _InTreeLocator, _UserWideLocator]


class _CoreFunctionCache(caching.FunctionCache):
    _impl_class = _CoreCacheImpl


def jit(func: F) -> F:
    """Compile ``func`` lazily (on first call) with the project's numba options and cache."""
    dispatcher = numba.njit(nogil=True, error_model="numpy")(func)
    dispatcher._cache = _CoreFunctionCache(dispatcher.py_func)  # what enable_caching() does, with our stamp
    return dispatcher


def jit_inline(func: F) -> F:
    """:func:`jit` for small hot helpers: inlined into every caller at numba IR level (LLVM does not always
    inline a call that returns a large tuple, and the call then costs a third of the truth kernel)."""
    return numba.njit(nogil=True, error_model="numpy", inline="always")(func)

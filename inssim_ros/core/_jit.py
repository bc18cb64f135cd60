"""How the core compiles its sequential kernels (numba, cached on disk).

``cache=True`` stores the machine code next to the module (or in the user's
cache directory when the package is installed read-only), so a new process
loads the kernels instead of compiling them again. ``error_model='numpy'``
turns division by zero into inf/nan instead of an exception check in every
division of the hot loops; the kernels never divide by a value that can be
zero for a valid scenario.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import numba

F = TypeVar("F", bound=Callable)


def jit(func: F) -> F:
    """Compile ``func`` lazily (on first call) with the project's numba options."""
    return numba.njit(cache=True, nogil=True, error_model="numpy")(func)

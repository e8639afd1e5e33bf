"""The numba switch: the same kernels run compiled or as plain Python.

Every kernel of the simulation core is decorated with :func:`njit`.  With numba installed and
the environment variable ``FLEXARM_JIT`` unset (or ``1``), they are compiled in nopython mode
with an on-disk cache (``cache=True``: a second process loads them instead of compiling).
With ``FLEXARM_JIT=0`` the decorator returns the function unchanged, so the very same source
runs as plain Python: for debugging, coverage, and the test that compiled and uncompiled runs
agree.  There is no second copy of any equation.

numba is imported only when the first kernel module is imported, never by ``import flexarm``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

#: True when kernels are compiled (``FLEXARM_JIT`` not set to 0/false/no/off).
ENABLED: bool = os.environ.get("FLEXARM_JIT", "1").strip().lower() not in (
    "0",
    "false",
    "no",
    "off",
)

if ENABLED:
    import numba as _numba

    prange = _numba.prange

    def njit(fn: F | None = None, **options: Any) -> Any:
        """Compile ``fn`` with numba (nopython, cached); usable bare or with options."""
        options.setdefault("cache", True)
        options.setdefault("nogil", True)
        if fn is None:
            return lambda f: _numba.njit(**options)(f)
        return _numba.njit(**options)(fn)

    def set_threads(n: int) -> None:
        """Number of threads for ``prange`` loops (batch runs)."""
        _numba.set_num_threads(max(1, min(int(n), _numba.config.NUMBA_NUM_THREADS)))

    def get_threads() -> int:
        """Number of threads ``prange`` loops use."""
        return int(_numba.get_num_threads())

else:
    prange = range

    def njit(fn: F | None = None, **options: Any) -> Any:
        """Plain Python: return ``fn`` unchanged (``FLEXARM_JIT=0``)."""
        if fn is None:
            return lambda f: f
        return fn

    def set_threads(n: int) -> None:
        """No threads without numba."""

    def get_threads() -> int:
        """One thread without numba."""
        return 1


__all__ = ["ENABLED", "get_threads", "njit", "prange", "set_threads"]

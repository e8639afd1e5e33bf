"""The numba switch: the same kernels run compiled or as plain Python.

Every kernel of the simulation core is decorated with :func:`njit`.  With ``FLEXARM_JIT=1``
they are compiled in nopython mode with an on-disk cache (``cache=True``: a second process
loads them instead of compiling).  With ``FLEXARM_JIT=0`` the decorator returns the function
unchanged, so the very same source runs as plain Python: for debugging, coverage, the test
that compiled and uncompiled runs agree, and a first run that need not wait for the compile.
Unset (``auto``), a process compiles when the kernels are cached and otherwise runs them
uncompiled while a background process compiles them (:mod:`flexarm._cache`).  There is no
second copy of any equation.

numba is imported only when the first kernel module is imported, never by ``import flexarm``.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

from flexarm import _cache

F = TypeVar("F", bound=Callable[..., Any])


def env_on(name: str) -> bool:
    """A switch from the environment: on unless ``name`` is set to 0/false/no/off."""
    return os.environ.get(name, "1").strip().lower() not in _cache.OFF


#: True when kernels are compiled: ``FLEXARM_JIT=1``, or ``auto`` (unset) with the kernels
#: cached (:func:`flexarm._cache.decide`; a first run runs them uncompiled while a background
#: process compiles them).
ENABLED: bool = _cache.decide()

#: The cache's key and directory (:mod:`flexarm._cache`).
_source_key = _cache.source_key
cache_dir = _cache.cache_dir


if ENABLED:
    import numba as _numba

    _numba.config.CACHE_DIR = cache_dir()  # type: ignore[attr-defined]

    prange = _numba.prange

    def njit(fn: F | None = None, **options: Any) -> Any:
        """Compile ``fn`` with numba (nopython, cached); usable bare or with options.

        ``inline="always"`` (numba IR inlining) marks the kernels of the per-step path, the
        dynamics of eq. (4) included: a call that is not inlined passes every array of its
        tuple arguments (the arm model, the work arrays) and costs about 10 ns per array in
        reference counting, more than the arithmetic of a small kernel.
        """
        options.setdefault("cache", True)
        options.setdefault("nogil", True)
        if fn is None:
            return lambda f: _numba.njit(**options)(f)
        return _numba.njit(**options)(fn)

    def set_threads(n: int) -> None:
        """Number of threads for ``prange`` loops (batch runs)."""
        limit = int(_numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
        _numba.set_num_threads(max(1, min(int(n), limit)))

    def get_threads() -> int:
        """Number of threads ``prange`` loops use."""
        return int(_numba.get_num_threads())

else:
    prange = range  # type: ignore[misc]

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


__all__ = [
    "ENABLED",
    "borrow",
    "cache_dir",
    "get_threads",
    "keep_alive",
    "njit",
    "prange",
    "set_threads",
]


if ENABLED:
    from numba.core import cgutils as _cgutils
    from numba.core import types as _types
    from numba.extending import intrinsic as _intrinsic

    def _borrow_ir(context: Any, builder: Any, ty: Any, val: Any) -> Any:
        """The value with every array in it (recursively through tuples) not counted."""
        if isinstance(ty, _types.Array):
            src = context.make_array(ty)(context, builder, value=val)
            dst = context.make_array(ty)(context, builder)
            dst.meminfo = _cgutils.get_null_value(dst.meminfo.type)
            dst.parent = _cgutils.get_null_value(dst.parent.type)
            dst.nitems = src.nitems
            dst.itemsize = src.itemsize
            dst.data = src.data
            dst.shape = src.shape
            dst.strides = src.strides
            return dst._getvalue()
        if isinstance(ty, _types.BaseTuple):
            items = [
                _borrow_ir(context, builder, t, builder.extract_value(val, i))
                for i, t in enumerate(ty.types)  # type: ignore[attr-defined]
            ]
            return context.make_tuple(builder, ty, items)
        return val

    @_intrinsic
    def _borrow(typingctx: Any, value: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return _borrow_ir(context, builder, signature.args[0], args[0])

        return value(value), codegen

    borrow = njit(inline="always")(lambda a: _borrow(a))  # type: ignore[call-arg]

    @_intrinsic
    def _matrix_view(typingctx: Any, buf: Any, m: Any, n: Any) -> Any:
        if not (isinstance(buf, _types.Array) and buf.ndim == 1):
            return None
        out_ty = _types.Array(buf.dtype, 2, "C", readonly=not buf.mutable)

        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            src = context.make_array(signature.args[0])(context, builder, value=args[0])
            dst = context.make_array(out_ty)(context, builder)
            intp = context.get_value_type(_types.intp)
            mm = context.cast(builder, args[1], signature.args[1], _types.intp)
            nn = context.cast(builder, args[2], signature.args[2], _types.intp)
            item = context.get_constant(
                _types.intp, context.get_abi_sizeof(context.get_data_type(buf.dtype))
            )
            shape = _cgutils.pack_array(builder, [mm, nn], ty=intp)
            strides = _cgutils.pack_array(builder, [builder.mul(nn, item), item], ty=intp)
            context.populate_array(
                dst, data=src.data, shape=shape, strides=strides, itemsize=item, meminfo=None
            )
            return dst._getvalue()

        return out_ty(buf, m, n), codegen

    matrix_view = njit(inline="always")(
        lambda buf, m, n: _matrix_view(buf, m, n)  # type: ignore[call-arg]
    )

    @njit
    def keep_alive(*objects: Any) -> None:
        """Use ``objects`` here, so that numba keeps them alive until this point."""

else:

    def borrow(a: Any) -> Any:
        """Plain Python: the array itself."""
        return a

    def keep_alive(*objects: Any) -> None:
        """Plain Python: nothing to do."""

    def matrix_view(buf: Any, m: int, n: int) -> Any:
        """Plain Python: the first m * n entries of ``buf`` as an (m, n) array."""
        return buf[: m * n].reshape((m, n))


borrow.__doc__ = """A view of an array, or of every array in a tuple, that numba does not count.

numba increments and decrements an atomic reference count each time an array is passed,
sliced, or read out of a tuple; in the per-step loop these operations cost more than the
arithmetic (three quarters of a step, measured with perf).  A borrowed view carries no
memory-info pointer, so none of them happen.  The owner of the memory must outlive the view:
the loops borrow only arrays that their caller or a variable kept alive to the end holds.
"""

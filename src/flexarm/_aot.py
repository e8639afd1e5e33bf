"""Kernels compiled ahead of time, on request: a first run without numba's compile.

Nothing is compiled at install.  numba compiles the simulation core at the first call of a
process with an empty cache (docs/performance.md, "Where the cold compile goes"); later
processes load it from the on-disk cache in about a second.  ``flexarm compile`` (the build:
:mod:`flexarm._compile`, which nothing imports at run time) compiles the *entries* (the kernels
that Python calls: the schemes' time loops, the reachability check, the output kernels) once
more, ahead of time, into one extension module ``flexarm._aot_<key>``, with ``numba.pycc``:

1. the build runs a short paper example under each scheme with every entry recording the
   numba types of its arguments (the example's types are every arm's types: float64 arrays of
   fixed rank and layout, the model's arrays read-only); the time loops are not run meanwhile;
2. it exports each entry once per recorded signature, under a symbol that carries a hash of
   that signature, for the architecture's portable CPU (:func:`portable_cpu`), with the GIL
   released around each call (as the JIT kernels' ``nogil``), and records the architecture
   and CPU in ``_aot_<key>.json`` beside the module.

``<key>`` is the hash of the kernel sources (``_jit._source_key``; this file is not part of
it): after an edit of any kernel module the name no longer matches and the JIT path takes
over, so a stale compiled kernel is never called.  A module whose record does not fit this
machine (another architecture, a CPU other than the portable one or this machine's, no
record) is refused before it is loaded, with a warning: the JIT path takes over, never an
illegal instruction.  At run time :func:`entry` wraps a dispatcher.  A call whose argument
types have a compiled symbol goes to it (the types are looked up once per numba fingerprint
of the argument tuple, a C call of about a microsecond).  Any other call, and every call
without the module, goes to the dispatcher, which compiles as before.  Both give the same
results bit for bit (``tests/test_aot.py``).
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import json
import platform
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from flexarm import _jit

#: Set ``FLEXARM_AOT=0`` to ignore the compiled module (always the JIT path).
USE: bool = _jit.env_on("FLEXARM_AOT")

_MISSING = object()

#: While :func:`flexarm._compile.build` runs: entry name -> {signature: (kernel, arg types)}.
_RECORD: dict[str, dict[str, tuple[Any, tuple[Any, ...]]]] | None = None

#: The time loops: while recording they are not run (their JIT compile would be thrown away,
#: the module compiles them itself) but return "row 1 not finite", so the run goes on with its
#: initial row and the output kernels are still called.
_DRY = {"flexarm.schemes.paper.loop": (1, 1, -1, 0.0), "flexarm.schemes.rk4.loop": (1, 1, -1, 0.0)}


#: The CPU a module is compiled for, by architecture: the baseline every CPU of it runs.
PORTABLE_CPU = {"x86_64": "x86-64", "amd64": "x86-64", "aarch64": "generic", "arm64": "generic"}


def portable_cpu() -> str:
    """The LLVM CPU name of this architecture's baseline (``generic`` where none is known)."""
    return PORTABLE_CPU.get(platform.machine().lower(), "generic")


def _module_dir() -> Path:
    """Where the compiled module is looked for: the package's directory."""
    return Path(__file__).resolve().parent


def refusal(record: dict[str, Any] | None) -> str | None:
    """Why a module with this build record cannot run here (None: it can)."""
    if record is None:
        return "it has no build record (_aot_<key>.json) naming its CPU"
    machine = platform.machine().lower()
    if record.get("machine") != machine:
        return f"it was built for {record.get('machine')!r}, this machine is {machine!r}"
    if record.get("cpu") != portable_cpu():
        return (
            f"it was built for the CPU {record.get('cpu')!r}, not this architecture's portable "
            f"baseline {portable_cpu()!r}"
        )
    return None


def module_name() -> str:
    """The compiled module's name for this source: ``_aot_<hash of the kernel sources>``."""
    return f"_aot_{_jit._source_key()}"


@functools.cache
def compiled_module() -> Any | None:
    """The ahead-of-time module for this source, or None (not built, stale, unfit, disabled)."""
    if not (_jit.ENABLED and USE):
        return None
    name = module_name()
    folder = _module_dir()
    if not any(p.suffix != ".json" for p in folder.glob(f"{name}.*")):
        return None  # not built, or built for another source: the JIT path
    from flexarm.exceptions import FlexarmWarning

    record_path = folder / f"{name}.json"
    try:
        record = json.loads(record_path.read_text()) if record_path.exists() else None
    except (OSError, ValueError):
        record = None
    why = refusal(record)
    if why is not None:
        warnings.warn(
            f"flexarm: the kernels compiled ahead of time in {folder} are not loaded ({why}); "
            "they compile at first use instead (`flexarm compile` rebuilds them)",
            FlexarmWarning,
            stacklevel=2,
        )
        return None
    try:
        return importlib.import_module(f"flexarm.{name}")
    except Exception as exc:  # noqa: BLE001 - e.g. built against another NumPy's ABI
        warnings.warn(
            f"flexarm: the kernels compiled ahead of time do not load ({type(exc).__name__}: "
            f"{exc}); they compile at first use instead (`flexarm compile` rebuilds them)",
            FlexarmWarning,
            stacklevel=2,
        )
        return None


def available() -> bool:
    """True when the kernels of this source were compiled ahead of time (and fit here)."""
    return compiled_module() is not None


def _signature(args: tuple[Any, ...]) -> tuple[str, tuple[Any, ...]]:
    import numba

    types = tuple(numba.typeof(a, numba.core.typing.typeof.Purpose.argument) for a in args)
    return ", ".join(str(t) for t in types), types


def _symbol(name: str, signature: str) -> str:
    digest = hashlib.sha1(signature.encode()).hexdigest()[:12]
    return f"{name.removeprefix('flexarm.').replace('.', '_')}_{digest}"


class Entry:
    """A kernel as Python calls it: the compiled-at-install copy where there is one."""

    __slots__ = ("_seen", "kernel", "name")

    def __init__(self, kernel: Callable[..., Any]) -> None:
        self.kernel = kernel
        fn = getattr(kernel, "py_func", kernel)
        self.name = f"{fn.__module__}.{fn.__qualname__}"
        #: argument fingerprint -> the compiled function, or None (use the dispatcher)
        self._seen: dict[bytes, Any] = {}

    @property
    def used_compiled(self) -> bool:
        """True once a call of this process went to the compiled-at-install module."""
        return any(fn is not None for fn in self._seen.values())

    def compiled_for(self, *args: Any) -> Any | None:
        """The compiled-at-install function these arguments would call, or None."""
        mod = compiled_module()
        if mod is None:
            return None
        from numba._dispatcher import compute_fingerprint

        try:
            fp = compute_fingerprint(args)
        except (TypeError, ValueError, NotImplementedError):
            return None
        fn = self._seen.get(fp, _MISSING)
        if fn is _MISSING:
            fn = getattr(mod, _symbol(self.name, _signature(args)[0]), None)
            self._seen[fp] = fn
        return fn

    def __call__(self, *args: Any) -> Any:
        if _RECORD is not None:
            sig, types = _signature(args)
            _RECORD.setdefault(self.name, {})[sig] = (self.kernel, types)
            dry = _DRY.get(self.name)
            return self.kernel(*args) if dry is None else dry
        fn = self.compiled_for(*args)
        return (self.kernel if fn is None else fn)(*args)

    def __repr__(self) -> str:
        return f"Entry({self.name})"


_ENTRIES: dict[int, Entry] = {}


def entry(kernel: Callable[..., Any]) -> Callable[..., Any]:
    """What Python calls for ``kernel`` (a kernel decorated with ``_jit.njit``).

    With kernels not compiled (``FLEXARM_JIT=0``) it is ``kernel`` itself.
    """
    if not _jit.ENABLED:
        return kernel
    e = _ENTRIES.get(id(kernel))
    if e is None or e.kernel is not kernel:
        e = _ENTRIES[id(kernel)] = Entry(kernel)
    return e

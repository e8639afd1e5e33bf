"""The build of the kernels compiled ahead of time (:mod:`flexarm._aot`): a tool, not the runtime.

:func:`build` runs what a user runs first with every entry kernel recording the numba types of
its arguments, then exports each entry once per recorded signature into one extension module
``flexarm._aot_<key>`` with ``numba.pycc`` (see :mod:`flexarm._aot` for how a run finds it).
Nothing in the package imports this module at run time; ``flexarm compile`` and
``python -m flexarm._compile [DIR]`` do (an install compiles nothing).

The module is compiled for a portable CPU baseline of the machine's architecture
(:func:`flexarm._aot.portable_cpu`: x86-64 without AVX, for instance), never for the building
machine's own CPU, so that a module copied to another machine of the same architecture (a
Docker image, a shared home, a cluster's workers) runs there; beside it, ``_aot_<key>.json``
records the architecture and the CPU it was built for, which :mod:`flexarm._aot` checks before
it loads the module.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from flexarm import _aot, _jit


def _scenarios(say: Callable[[str], None]) -> None:
    """Run what a user runs first, so that every entry records its argument types."""
    import flexarm
    from flexarm.config import from_dict, packaged_config, to_dict

    cfg = flexarm.load(packaged_config("paper.toml"))
    base = to_dict(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for scheme in ("paper", "rk4", "adaptive"):
            d = dict(base)
            d["simulation"] = {**base["simulation"], "scheme": scheme, "t_end": 0.05}
            t0 = time.perf_counter()
            res = flexarm.run(from_dict(d))
            _ = res.ds
            say(f"  {scheme} scheme: {time.perf_counter() - t0:.1f} s")


@contextlib.contextmanager
def _gil_released_exports() -> Iterator[None]:
    """Within: numba.pycc's exports release the GIL around each call (as the JIT's ``nogil``)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending deprecation
        from numba.pycc import compiler

    original = compiler.Flags

    class Flags(original):  # type: ignore[misc, valid-type]
        def __init__(self, *a: Any, **k: Any) -> None:
            super().__init__(*a, **k)
            self.release_gil = True

    setattr(compiler, "Flags", Flags)  # noqa: B010 - a build-time patch of numba.pycc
    try:
        yield
    finally:
        setattr(compiler, "Flags", original)  # noqa: B010


def build(out_dir: str | os.PathLike[str], say: Callable[[str], None] = print) -> Path:
    """Compile every entry of a first run into ``out_dir/_aot_<key>.<ext>``; return its path.

    Takes a few minutes (the JIT compile of the kernels the example calls outside the loops,
    then the module's own).  Older ``_aot_*`` modules in ``out_dir`` are removed.
    """
    if not _jit.ENABLED:
        raise RuntimeError("FLEXARM_JIT=0: nothing to compile ahead of time")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _aot._RECORD = {}
    try:
        _scenarios(say)
        record = _aot._RECORD
    finally:
        _aot._RECORD = None
    say(f"flexarm: argument types recorded in {time.perf_counter() - t0:.0f} s")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending deprecation
        from numba.pycc import CC

    name = _aot.module_name()
    cc = CC(name)
    cc.output_dir = str(out)
    cpu = _aot.portable_cpu()
    cc.target_cpu = cpu
    cc.verbose = False
    n = 0
    for entry_name, sigs in sorted(record.items()):
        for sig, (kernel, types) in sorted(sigs.items()):
            fn = getattr(kernel, "py_func", None)
            if fn is None:  # a plain Python entry (no kernel to compile): it stays Python
                continue
            cc.export(_aot._symbol(entry_name, sig), types)(fn)
            n += 1
    t1 = time.perf_counter()
    with _gil_released_exports():
        cc.compile()
    for old in out.glob("_aot_*"):
        if not old.name.startswith(name + "."):
            old.unlink()
    path = next(p for p in out.glob(name + ".*") if p.suffix != ".json")
    meta = {"machine": platform.machine().lower(), "cpu": cpu, "numba": _numba_version()}
    (out / f"{name}.json").write_text(json.dumps(meta, indent=1) + "\n")
    say(f"flexarm: {n} kernels compiled ahead of time in {time.perf_counter() - t1:.0f} s: {path}")
    return path


def _numba_version() -> str:
    import numba

    return str(numba.__version__)


def main(argv: list[str] | None = None) -> None:
    """``python -m flexarm._compile [DIR]``."""
    args = sys.argv[1:] if argv is None else argv
    build(args[0] if args else Path(__file__).parent)


if __name__ == "__main__":
    main()

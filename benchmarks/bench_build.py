"""Cost of ``flexarm.build`` for the paper's arm with many modes on its one flexible link.

Run by hand (never in the unit suite)::

    python benchmarks/bench_build.py                       # 2, 8, 30 and 80 modes
    python benchmarks/bench_build.py --modes 30 --repeat 5

The arm is the packaged ``paper.toml`` (links 1 and 2 rigid, link 3 flexible) with
``arm.links[2].modes`` set to each count.  Every count is measured in a fresh child process so
that the memory figures do not carry over from a previous, larger case.  Columns:

* ``build [s]``: best wall time of ``flexarm.build(cfg.arm)`` over ``--repeat`` calls
  (``time.perf_counter``, tracemalloc off; the best, as ``timeit`` advises, because other
  processes on a small machine only ever add time);
* ``beam [s]``: best time of :func:`flexarm.beam.link_integrals` alone for the flexible link;
* ``beam peak [MB]``: peak of the Python/NumPy allocations (tracemalloc) during that one
  ``link_integrals`` call, its result included;
* ``build peak [MB]``: the same during one whole build (this counts the zero padding
  ``build`` allocates for the rigid links too, although the operating system never commits
  those untouched pages);
* ``max RSS [MB]``: the child process's peak resident set size (``resource``), which includes
  the interpreter and the imported modules (about the ``2 modes`` row);
* ``T4 [MB]``: the size of one link's ``T4`` array, ``modes^4 * 8`` bytes.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import json
import resource
import subprocess
import sys
import time
import tracemalloc
from importlib import resources

MB = 1024.0 * 1024.0


def _arm(modes: int):  # noqa: ANN202 - the Arm type is flexarm's, imported lazily
    import flexarm
    from flexarm.config import apply_overrides, from_dict, to_dict

    path = resources.files("flexarm") / "data" / "paper.toml"
    cfg = flexarm.load(str(path))
    d = apply_overrides(to_dict(cfg), [f"arm.links[2].modes={modes}"])
    return from_dict(d).arm


def child(modes: int, repeat: int) -> dict[str, float]:
    """Measure one mode count in this process and return the figures."""
    import flexarm
    from flexarm.beam import link_integrals

    arm = _arm(modes)
    build_times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        built = flexarm.build(arm)
        build_times.append(time.perf_counter() - t0)
        del built
    ms = next(m for m in flexarm.build(arm).modesets if m is not None)
    beam_times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        li = link_integrals(ms, ms.L, ms.rhoA, ms.EI)
        beam_times.append(time.perf_counter() - t0)
        del li
    tracemalloc.start()
    li = link_integrals(ms, ms.L, ms.rhoA, ms.EI)
    _, beam_peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del li
    tracemalloc.start()
    built = flexarm.build(arm)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del built
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    return {
        "modes": modes,
        "build_s": min(build_times),
        "beam_s": min(beam_times),
        "beam_mb": beam_peak / MB,
        "traced_mb": peak / MB,
        "rss_mb": rss_kb / 1024.0,
        "t4_mb": modes**4 * 8 / MB,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, nargs="+", default=[2, 8, 30, 80])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child, args.repeat)))
        return
    print(
        f"{'modes':>5} {'build [s]':>10} {'beam [s]':>9} {'beam peak [MB]':>15} "
        f"{'build peak [MB]':>16} {'max RSS [MB]':>13} {'T4 [MB]':>8}"
    )
    for n in args.modes:
        out = subprocess.run(
            [sys.executable, __file__, "--child", str(n), "--repeat", str(args.repeat)],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        r = json.loads(out.strip().splitlines()[-1])
        print(
            f"{n:>5} {r['build_s']:>10.3f} {r['beam_s']:>9.3f} {r['beam_mb']:>15.1f} "
            f"{r['traced_mb']:>16.1f} {r['rss_mb']:>13.1f} {r['t4_mb']:>8.1f}",
            flush=True,
        )


if __name__ == "__main__":
    main()

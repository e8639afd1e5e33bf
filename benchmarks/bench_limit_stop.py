"""A Python strategy's run that leaves a joint limit: stopped there, or run on to ``t_end``.

    python benchmarks/bench_limit_stop.py [--repeat 5]

The paper's arm under ``qp`` (a Python-driven strategy: about a millisecond a step) with joint
speed limits its task cannot keep to (``limits.on_exceed = "stop"``, the default).  The runner
steps such a run in chunks and checks each against the limits (``runner._LIMIT_CHUNKS``); with
``_LIMIT_CHUNKS = 0`` it runs every row and finds the hit after the loop, as before.  Both give
the same result (``tests/test_qp.py``); interleaved in one process after a warm-up, min /
median / max wall time of each.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import time
import warnings

import numpy as np

import flexarm
from flexarm import runner
from flexarm.config import from_dict, packaged_config, to_dict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    warnings.simplefilter("ignore", flexarm.FlexarmWarning)
    cases = {}
    for lim in (20.0, 10.0):
        d = to_dict(flexarm.load(packaged_config("paper.toml")))
        d["strategy"] = {"name": "qp"}
        d["limits"] = {"qd_deg_s": [lim] * 3}
        cases[f"qd limit {lim:g} deg/s"] = from_dict(d)
    modes = {"checked at the end": 0, "checked by chunk": runner._LIMIT_CHUNKS}
    times: dict[tuple[str, str], list[float]] = {}
    stops: dict[str, float] = {}
    for cfg in cases.values():
        flexarm.run(cfg, outputs=())  # warm-up: load every kernel
    for _ in range(args.repeat):
        for name, cfg in cases.items():
            for mode, chunks in modes.items():
                runner._LIMIT_CHUNKS = chunks
                t0 = time.perf_counter()
                r = flexarm.run(cfg, outputs=())
                times.setdefault((name, mode), []).append(time.perf_counter() - t0)
                stops[name] = float(r.attrs["stop_time"])
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"qp on the paper's arm, t_end = 4 s; {args.repeat} interleaved repeats, load {load:.2f}")
    for name in cases:
        med = {}
        for mode in modes:
            x = np.array(times[(name, mode)])
            med[mode] = float(np.median(x))
            print(
                f"  {name}, stops at {stops[name]:.3f} s, {mode:18s}: min {x.min():6.2f}  "
                f"median {np.median(x):6.2f}  max {x.max():6.2f} s"
            )
        ratio = med["checked at the end"] / med["checked by chunk"]
        print(f"  speed-up of the medians: {ratio:.1f}x")


if __name__ == "__main__":
    main()

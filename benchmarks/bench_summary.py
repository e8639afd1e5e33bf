"""What a summary costs beside the run: ``summarize(run(cfg))`` against ``run(cfg, outputs=())``.

    python benchmarks/bench_summary.py [--repeat 20]

On the paper's Case 1 (pseudoinverse, 4 s at dt = 1 ms), with the example's motor limits
(their torque check runs after every run) and without them, interleaved in one process after
a warm-up (so the kernels are compiled and cached): min / median / max of each and the ratio
of the medians, with the machine's load average beside them.  The issue's target is a ratio of
2 or less.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

import flexarm
from flexarm.spec import JointLimits
from flexarm.studies.common import strategy_config

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    paper = strategy_config(flexarm.load(PAPER), "pseudoinverse")
    free = dataclasses.replace(paper, limits=JointLimits())  # without the example's motors
    cases = {"with the motors' limits": paper, "without limits": free}
    for cfg in cases.values():
        flexarm.summarize(flexarm.run(cfg))  # warm-up: compile or load every kernel
    times: dict[str, tuple[list[float], list[float]]] = {k: ([], []) for k in cases}
    for _ in range(args.repeat):
        for name, cfg in cases.items():
            t0 = time.perf_counter()
            flexarm.run(cfg, outputs=())
            t1 = time.perf_counter()
            flexarm.summarize(flexarm.run(cfg))
            t2 = time.perf_counter()
            times[name][0].append(t1 - t0)
            times[name][1].append(t2 - t1)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f}; {args.repeat} interleaved repeats")
    for case, (bare, full) in times.items():
        b, f = np.array(bare) * 1e3, np.array(full) * 1e3
        print(f"Case 1, {case}:")
        for name, x in (("run(cfg, outputs=())", b), ("summarize(run(cfg))", f)):
            print(
                f"  {name:24s} min {x.min():7.2f}  median {np.median(x):7.2f}  "
                f"max {x.max():7.2f} ms"
            )
        print(f"  ratio of the medians: {np.median(f) / np.median(b):.2f} (target <= 2)")


if __name__ == "__main__":
    main()

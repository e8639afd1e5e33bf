"""What a summary costs beside the run: ``summarize(run(cfg))`` against ``run(cfg, outputs=())``.

    python benchmarks/bench_summary.py [--repeat 20]

On the paper's Case 1 (pseudoinverse, 4 s at dt = 1 ms), interleaved in one process after a
warm-up (so the kernels are compiled and cached), min / median / max of each and the ratio of
the medians, with the machine's load average beside them.  The issue's target is a ratio of
2 or less.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import flexarm
from flexarm.studies.common import strategy_config

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    cfg = strategy_config(flexarm.load(PAPER), "pseudoinverse")
    flexarm.summarize(flexarm.run(cfg))  # warm-up: compile or load every kernel
    bare, full = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        flexarm.run(cfg, outputs=())
        t1 = time.perf_counter()
        flexarm.summarize(flexarm.run(cfg))
        t2 = time.perf_counter()
        bare.append(t1 - t0)
        full.append(t2 - t1)
    b, f = np.array(bare) * 1e3, np.array(full) * 1e3
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"load average {load:.2f}; {args.repeat} interleaved repeats")
    for name, x in (("run(cfg, outputs=())", b), ("summarize(run(cfg))", f)):
        print(f"  {name:24s} min {x.min():7.2f}  median {np.median(x):7.2f}  max {x.max():7.2f} ms")
    print(f"  ratio of the medians: {np.median(f) / np.median(b):.2f} (target <= 2)")


if __name__ == "__main__":
    main()

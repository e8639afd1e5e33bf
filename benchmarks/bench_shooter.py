"""The optimiser's shooter: one gradient batch, whole runs against shared prefixes.

Run by hand (never in the unit suite):

    python benchmarks/bench_shooter.py [--knots 30] [--repeats 5]

On the paper's arm (the residual problem with ``--rest``: the runs stop after the motion),
times ``Shooter.gradient_batch`` (each perturbed run starts from the base run's state where
its coefficient's spline support begins) against ``Shooter.evaluate`` of the same K + 1
coefficient vectors (whole runs), on one and on two threads, in one process, interleaved.
Prints the wall and loop times of each repeat and the load average.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

import flexarm
from flexarm.studies.optimal import Shooter

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    warnings.simplefilter("ignore", flexarm.FlexarmWarning)
    cfg = flexarm.load(EXAMPLE)
    for threads in (1, 2):
        with Shooter(cfg, args.knots, threads) as sh:
            c = np.random.default_rng(1).normal(size=sh.n_c) * 0.3
            rows = sh.k_end + 2
            batch = [c] + [c + 1e-6 * e for e in np.eye(sh.n_c)]
            ways = {
                "shared prefixes": lambda sh=sh, c=c, rows=rows: sh.gradient_batch(c, 1e-6, rows),
                "whole runs": lambda sh=sh, b=batch, rows=rows: sh.evaluate(b, rows),
            }
            times: dict[str, list[tuple[float, float]]] = {k: [] for k in ways}
            for f in ways.values():
                f()  # warm
            for _ in range(args.repeats):
                for name, f in ways.items():
                    s0, t0 = sh.sim_time, time.perf_counter()
                    f()
                    times[name].append((time.perf_counter() - t0, sh.sim_time - s0))
            for name, ts in times.items():
                wall = ", ".join(f"{1e3 * w:.0f}" for w, _ in ts)
                loop = ", ".join(f"{1e3 * s:.0f}" for _, s in ts)
                print(f"{threads} thread(s), {name}: wall [ms] {wall}; loop [ms] {loop}")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

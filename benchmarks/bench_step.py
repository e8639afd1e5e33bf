"""Per-step cost of the kernels and of a whole paper run, side by side in one process.

Run by hand (never in the unit suite):  python benchmarks/bench_step.py [--repeat 2000]

Prints the median time per call of each kernel and the ratios to the dynamics kernel, and the
wall time of the paper's 3 s run (3000 steps) per case.  The numba fast path of a later issue
is measured against these numbers.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import statistics
import time
import warnings

import numpy as np

import flexarm
from flexarm.config import packaged_config
from flexarm.dynamics import dynamics
from flexarm.exceptions import FlexarmWarning
from flexarm.kinematics import chain
from flexarm.step import resolve, step_context
from flexarm.strategies import make
from flexarm.studies.reproduce import PAPER_CASES, run_case


def per_call(fn, repeat: int) -> float:
    """Median seconds per call over 5 batches."""
    batch = max(1, repeat // 5)
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - t0) / batch)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--no-runs", action="store_true", help="skip the whole-run timings")
    args = ap.parse_args()
    cfg = flexarm.load(packaged_config())
    m = flexarm.build(cfg.arm).model
    q = np.asarray(cfg.initial.q)
    psi = np.r_[q, 0.01, 0.001]
    psid = np.r_[0.3, -0.2, 0.4, 0.05, 0.01]
    ctx = step_context(
        m, 0.0, q, psid[:3], psi[3:], psid[3:], np.array([0.5, 0.5]), psid[:3], 1.5e-3
    )
    strat = make("vibration_mobility")
    rows = [
        ("chain kinematics", per_call(lambda: chain(m, psi, psid), args.repeat)),
        ("dynamics (M, h, g)", per_call(lambda: dynamics(m, psi, psid), args.repeat)),
        (
            "step context",
            per_call(
                lambda: step_context(
                    m, 0.0, q, psid[:3], psi[3:], psid[3:], np.array([0.5, 0.5]), psid[:3], 1.5e-3
                ),
                args.repeat,
            ),
        ),
        ("resolve (vibration_mobility)", per_call(lambda: resolve(strat, ctx), args.repeat)),
    ]
    ref = rows[1][1]
    print(f"{'kernel':32s} {'per call [us]':>14s} {'/ dynamics':>10s}")
    for name, t in rows:
        print(f"{name:32s} {1e6 * t:14.1f} {t / ref:10.2f}")
    if args.no_runs:
        return
    print()
    print(f"{'paper run (3 s, dt = 1 ms)':32s} {'wall [s]':>14s} {'steps':>10s}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        for case in PAPER_CASES:
            t0 = time.perf_counter()
            r = run_case(cfg, case, extra=["simulation.t_end=3.0"])
            print(f"{case.label:32s} {time.perf_counter() - t0:14.2f} {r.ds.sizes['time']:10d}")


if __name__ == "__main__":
    main()

"""``flexarm optimal`` on the paper's example: one optimisation and the Pareto front, timed.

Run by hand (never in the unit suite):

    python benchmarks/bench_optimal.py [--knots 30] [--threads 2] [--pareto] [--figure DIR]

1. One optimisation: residual objective, the peak joint speed bounded by the pseudo-inverse's,
   the joints at rest at the end (target: <= 30 s on 2 cores).
2. The default planner against the direct starts: ``rms`` at 58 deg/s with the joints at rest,
   with the continuation (the default) and without it (``continuation=False``), side by side
   in one process (target: <= 30 s; the continuation's RMS within 2 % of the best plan a
   longer continuation finds, the residual below 1 % of the pseudo-inverse's), and the
   default once more without the example's joint limits (what the limits cost).
3. With ``--pareto``: the front over 8 peak-speed bounds, every greedy strategy on the same
   axes (target: <= 3 min); ``--figure DIR`` writes ``optimal_pareto.png`` and
   ``optimal_pareto.csv`` there (docs/figures for docs/optimal.md).

Prints wall times, the number of simulations and their share of the time, the load average,
and the plan's residual, RMS, peak speed and torque beside ``pseudoinverse``'s and
``weighted``'s.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import dataclasses
import shutil
import time
from pathlib import Path

import flexarm
from flexarm.spec import JointLimits
from flexarm.studies.optimal import optimise, pareto, write_pareto

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"
COLS = ["residual_mm", "locked_residual_mm", "rms_ee_mm", "peak_qd_deg_s", "peak_tau_Nm",
        "qd_after_1s_deg_s", "max_err_nominal_mm"]  # fmt: skip


def show(plan, wall: float, title: str) -> None:
    print(f"{title}: {wall:.1f} s, {plan.runs} runs, loop time {plan.sim_time:.1f} s "
          f"({1e3 * plan.sim_time / max(plan.runs, 1):.2f} ms per run and thread), "
          f"{plan.status}, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    for s in plan.starts:
        print(f"  start {s.name}: objective {s.objective:.4g}, violation {s.violation:.2g}, "
              f"{s.iterations} iterations ({s.message})")  # fmt: skip
    print(plan.table[COLS].to_string(float_format=lambda v: f"{v:.4g}"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", type=int, default=30)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pareto", action="store_true")
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args()
    cfg = flexarm.load(EXAMPLE)
    optimise(cfg, "residual", None, True, 8, maxiter=2, threads=args.threads)  # warm caches

    t0 = time.perf_counter()
    plan = optimise(cfg, "residual", None, True, args.knots, threads=args.threads)
    show(plan, time.perf_counter() - t0, f"residual, K = {args.knots}, bound = pinv's peak, rest")

    free = dataclasses.replace(cfg, limits=JointLimits())  # the example without its motors
    for cont, c, what in ((True, cfg, ""), (False, cfg, ""), (True, free, ", no joint limits")):
        t0 = time.perf_counter()
        plan = optimise(c, "rms", 58.0, True, args.knots, threads=args.threads,
                        continuation=cont)  # fmt: skip
        title = f"\nrms at 58 deg/s, rest, continuation={cont}{what}"
        show(plan, time.perf_counter() - t0, title)

    if args.pareto:
        t0 = time.perf_counter()
        front = pareto(cfg, knots=args.knots, threads=args.threads)
        wall = time.perf_counter() - t0
        print(f"\nPareto front over {len(front.plans)} bounds: {wall:.1f} s")
        cols = ["bound_deg_s", "objective", "violation", *COLS]
        print(front.table[cols].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        g = front.greedy[front.greedy["completed"]]
        print(g[COLS].to_string(float_format=lambda v: f"{v:.4g}"))
        if args.figure is not None:
            tmp = Path("bench-optimal-pareto")
            files = write_pareto(front, tmp)
            args.figure.mkdir(parents=True, exist_ok=True)
            shutil.copy(files[2], args.figure / "optimal_pareto.png")
            shutil.copy(files[0], args.figure / "optimal_pareto.csv")
            shutil.rmtree(tmp)
            print(f"wrote {args.figure / 'optimal_pareto.png'}")


if __name__ == "__main__":
    main()

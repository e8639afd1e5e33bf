"""An exported trajectory on the plant, against the controller's rate.

    python benchmarks/trajectory_rates.py [--rates 1000,500,250,100] [--closed-loop]

Runs the paper's arm under a strategy (default ``weighted``) at its own dt = 1 ms, exports the
run at each rate (``flexarm.studies.trajectory.from_result``) and replays each export on the
full plant (``flexarm.studies.replay.replay(..., reference=...)``), beside the replay of the
run's own samples.  Prints the largest drift of the actual end-effector and of the joints from
the run, open loop (the feed-forward torques alone) and, with ``--closed-loop``, under the
default joint servo (20 Hz, damping ratio 1; LSODA, a few seconds per replay).  The numbers
are quoted in docs/trajectory.md.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import math
import time
import warnings
from pathlib import Path

import flexarm
from flexarm.exceptions import FlexarmWarning
from flexarm.studies import trajectory as tr
from flexarm.studies.common import strategy_config
from flexarm.studies.replay import replay

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", default="1000,500,250,100")
    ap.add_argument("--strategy", default="weighted")
    ap.add_argument("--closed-loop", action="store_true")
    args = ap.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        run = flexarm.run(strategy_config(flexarm.load(PAPER), args.strategy))
    loops = [False, True] if args.closed_loop else [False]
    print(f"paper arm, {args.strategy}, dt = 1 ms, {run.time[-1]:g} s, status {run.status}")
    print(f"{'commanded':>22s} {'loop':>6s} {'EE max [mm]':>12s} {'joint max [deg]':>16s} "
          f"{'export [s]':>10s} {'replay [s]':>10s}")  # fmt: skip
    for label, rate in [("the run's samples", math.nan), *((f"{r:g} Hz", r) for r in rates)]:
        t0 = time.perf_counter()
        ref = None if math.isnan(rate) else tr.from_result(run, rate).reference()
        t_export = time.perf_counter() - t0
        for loop in loops:
            t1 = time.perf_counter()
            m = replay(run, closed_loop=loop, reference=ref).metrics()
            t_replay = time.perf_counter() - t1
            print(
                f"{label:>22s} {'closed' if loop else 'open':>6s} "
                f"{m['max_ee_error_m'] * 1e3:12.4f} {math.degrees(m['max_joint_error_rad']):16.5f} "
                f"{t_export:10.3f} {t_replay:10.2f}"
            )


if __name__ == "__main__":
    main()

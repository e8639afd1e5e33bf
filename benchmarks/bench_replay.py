"""Cost of a plant replay (``flexarm.studies.replay.replay``), side by side with a commit.

Run by hand (never in the unit suite)::

    python benchmarks/bench_replay.py [--repeat 5]
    python benchmarks/bench_replay.py --vs HEAD~2        # and a commit, in one run

Times the replay of the first second of ``examples/paper.toml`` (``vibration_mobility``,
dt = 2 ms, the paper scheme), open loop (DOP853) and closed loop (LSODA, the 20 Hz servo),
in a child process per tree (the working tree's ``src``, or a ``git worktree`` of the commit
given to ``--vs``, removed afterwards).  Each child replays once untimed (the kernels compiled
or loaded from the cache; with ``--vs`` the commit's kernels compile into a cache of their
own, minutes), then ``--repeat`` times; min / median / max wall seconds, the right-hand-side
calls of one replay, and the drift each replay measures (equal trees give equal drifts) are
printed with the load average.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path

from _trees import ROOT, run_child
from _trees import trees as source_trees

CHILD = r"""
import json, sys, time, warnings
import flexarm
from flexarm.exceptions import FlexarmWarning
from flexarm.studies.compare import strategy_config
from flexarm.studies import replay as rp
warnings.simplefilter("ignore", FlexarmWarning)
cfg = strategy_config(flexarm.load(sys.argv[1]), "vibration_mobility",
                      ["simulation.t_end=1.0", "simulation.dt=2e-3"])
r = flexarm.run(cfg)
calls = [0]
import scipy.integrate
orig = scipy.integrate.solve_ivp
def counting(fun, *a, **k):
    def f(t, y):
        calls[0] += 1
        return fun(t, y)
    return orig(f, *a, **k)
out = {}
for loop in ("open", "closed"):
    closed = loop == "closed"
    rp.replay(r, closed_loop=closed)  # untimed: the kernels compiled or loaded
    times = []
    for _ in range(int(sys.argv[2])):
        t0 = time.perf_counter()
        m = rp.replay(r, closed_loop=closed).metrics()
        times.append(time.perf_counter() - t0)
    scipy.integrate.solve_ivp = counting
    calls[0] = 0
    rp.replay(r, closed_loop=closed)
    scipy.integrate.solve_ivp = orig
    out[loop] = {"times": times, "calls": calls[0], "drift_m": m["max_ee_error_m"]}
print(json.dumps(out))
"""


def child(src: Path, cache: str, repeat: int) -> dict:
    return run_child(src, cache, CHILD, str(ROOT / "examples" / "paper.toml"), str(repeat))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--vs", help="a commit to compare with (a temporary git worktree)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="flexarm-bench-replay-")
    results = {}
    with source_trees(tmp, args.vs) as trees:
        for name, src in trees.items():
            cache = "" if name == "working tree" else tempfile.mkdtemp(prefix="cache-", dir=tmp)
            results[name] = child(src, cache, args.repeat)
    print(
        "replay of examples/paper.toml's first second (vibration_mobility, dt = 2 ms), "
        f"{args.repeat} repeats, load {os.getloadavg()[0]:.2f}"
    )
    print(f"{'tree':>14} {'loop':>7} {'min':>7} {'median':>7} {'max':>7} [s] {'rhs calls':>10}"
          f" {'drift [m]':>12}")  # fmt: skip
    for name, res in results.items():
        for loop, r in res.items():
            t = r["times"]
            print(
                f"{name:>14} {loop:>7} {min(t):7.3f} {statistics.median(t):7.3f} {max(t):7.3f}"
                f"     {r['calls']:>10} {r['drift_m']:12.6e}"
            )
    if len(results) == 2:
        (a, ra), (b, rb) = results.items()
        for loop in ("open", "closed"):
            ratio = statistics.median(rb[loop]["times"]) / statistics.median(ra[loop]["times"])
            print(f"{loop} loop: {b} / {a} = {ratio:.2f}x (median)")


if __name__ == "__main__":
    main()

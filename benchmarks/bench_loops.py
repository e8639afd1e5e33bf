"""Per-step time of the compiled time loops, per strategy and scheme, side by side with a commit.

Run by hand (never in the unit suite)::

    python benchmarks/bench_loops.py [--rounds 3]
    python benchmarks/bench_loops.py --vs HEAD~2 --rounds 4    # and a commit, in turn

The paper's arm under ``pseudoinverse``, ``vibration`` and ``weighted``, each by the paper's
scheme (dt = 1 ms) and by RK4 (dt = 0.25 ms), 1 s of motion; ``flexarm.runner.advance`` of a
prepared run, so the time is the loop's alone.  A child process per tree and round (the
working tree's ``src``, or a ``git worktree`` of the commit given to ``--vs``, removed
afterwards; its kernels compile into a cache of their own first, minutes), the trees taking
turns so that a drift of the shared machine reaches both; each child prints the best of seven
runs per case.  Prints the min and median over the rounds, in microseconds a step, the ratio
of the two trees' minima (the commit's over the working tree's) and the load average.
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
import dataclasses, json, sys, time, warnings
import flexarm
from flexarm.runner import advance, prepare
from flexarm.studies.common import strategy_config
warnings.simplefilter("ignore")
paper = flexarm.load(sys.argv[1])
out = {}
for st in ("pseudoinverse", "vibration", "weighted"):
    for scheme, dt in (("paper", 1e-3), ("rk4", 2.5e-4)):
        c = strategy_config(paper, st)
        sim = dataclasses.replace(c.simulation, scheme=scheme, dt=dt, t_end=1.0)
        c = dataclasses.replace(c, simulation=sim)
        flexarm.run(c, outputs=())  # untimed: the kernels compiled or loaded
        best = float("inf")
        for _ in range(7):
            plan = prepare(c)
            t0 = time.perf_counter()
            advance(plan, 0, plan.rows)
            best = min(best, (time.perf_counter() - t0) / plan.rows)
        out[f"{st} / {scheme}"] = best * 1e6
print(json.dumps(out))
"""


def child(src: Path, cache: str) -> dict[str, float]:
    return run_child(src, cache, CHILD, str(ROOT / "examples" / "paper.toml"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--vs", help="a commit to compare with (a temporary git worktree)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="flexarm-bench-loops-")
    rounds: dict[str, list[dict[str, float]]] = {}
    with source_trees(tmp, args.vs) as trees:
        caches = {n: "" if n == "working tree" else tempfile.mkdtemp(dir=tmp) for n in trees}
        for _ in range(args.rounds):
            for name, src in trees.items():
                rounds.setdefault(name, []).append(child(src, caches[name]))
    print(f"us a step, {args.rounds} rounds (best of 7 runs each), load {os.getloadavg()[0]:.2f}")
    names = list(rounds)
    head = "".join(f" | {n}: min / median" for n in names)
    ratio_head = f" | {names[1]} / {names[0]} (minima) |" if len(names) == 2 else " |"
    print(f"| case{head}" + ratio_head)
    print("|---" * (len(names) + 1 + (len(names) == 2)) + "|")
    for case in rounds[names[0]][0]:
        cells, mins = [], []
        for n in names:
            v = [r[case] for r in rounds[n]]
            mins.append(min(v))
            cells.append(f"{min(v):.2f} / {statistics.median(v):.2f}")
        ratio = f" | {mins[1] / mins[0]:.3f}" if len(names) == 2 else ""
        print(f"| {case} | " + " | ".join(cells) + ratio + " |")


if __name__ == "__main__":
    main()

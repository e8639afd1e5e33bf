"""What the first run costs on an empty kernel cache: compile time, peak memory, the kernels.

Run by hand (never in the unit suite; each child compiles for one to three minutes)::

    python benchmarks/bench_compile.py                   # the working tree, one cold child
    python benchmarks/bench_compile.py --vs ec1c582      # and a commit, side by side
    python benchmarks/bench_compile.py --vs HEAD~2 --rounds 2 --parallel
    python benchmarks/bench_compile.py --jit auto        # the default of FLEXARM_JIT (unset)
    python benchmarks/bench_compile.py --cached 7 --vs HEAD~1   # the cached start, side by side

Each child process gets an empty ``NUMBA_CACHE_DIR`` and imports one source tree (the working
tree, or a ``git worktree`` of the commit given to ``--vs``, removed afterwards).  It times the
first ``flexarm.run(cfg, outputs=())`` of the paper's Case 1 (the time loop's compile), then
the first ``summarize`` of that run (the output kernels' compile), then a second cached run,
and reports its peak resident memory and the kernels that took longest to compile, by their
own time (numba's compile events; a kernel's callees compiled within it are not counted in
it).  With ``--parallel`` the trees' children of a round run at the same time (one core each
on a two-core machine, so that a noisy phase falls on both); otherwise one after the other,
the order alternating between rounds.

``--jit 1`` (the default here) measures the compile in the process (``FLEXARM_JIT=1``).
``--jit auto`` measures what a user gets with ``FLEXARM_JIT`` unset: the first process runs
the kernels uncompiled while a background process compiles them; the script then waits for
that compile (its duration and peak memory from ``warmup.done``) and starts one more child on
the same cache, the next process of the user.

``--cached N`` measures the cached start instead: each tree's cache is filled once by an
untimed child, then N rounds of fresh children (the trees alternating) time the import, the
first run and the first summary on it; min / median / max of each.  With ``--aot`` the
children load a module of kernels compiled ahead of time where the tree has one (``flexarm
compile`` builds it into the working tree's package; a ``--vs`` worktree has none)::

    flexarm compile && python benchmarks/bench_compile.py --cached 7 --aot --vs HEAD
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from _trees import trees as source_trees

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
t0 = time.perf_counter()
import flexarm
from flexarm import _aot, _jit
if _jit.ENABLED:
    from numba.core import event
from flexarm.config import from_dict, load, to_dict
d = to_dict(load(sys.argv[1]))
d["strategy"] = {"name": "pseudoinverse"}
d.pop("limits", None)
cfg = from_dict(d)
rec = event.RecordingListener() if _jit.ENABLED else None
if rec is not None:
    event.register("numba:compile", rec)
t1 = time.perf_counter()
res = flexarm.run(cfg, outputs=())
t2 = time.perf_counter()
flexarm.summarize(flexarm.run(cfg))
t3 = time.perf_counter()
flexarm.run(cfg, outputs=())
t4 = time.perf_counter()
stack, own = [], {}
for _, ev in (rec.buffer if rec is not None else []):
    disp = ev.data["dispatcher"].py_func
    name = disp.__module__ + "." + disp.__qualname__
    if ev.is_start:
        stack.append([name, _, 0.0])
    else:
        n, start, inner = stack.pop()
        dur = _ - start
        own[n] = own.get(n, 0.0) + dur - inner
        if stack:
            stack[-1][2] += dur
top = sorted(own.items(), key=lambda kv: -kv[1])[:10]
print(json.dumps({
    "import": t1 - t0, "first_run": t2 - t1, "first_summary": t3 - t2, "cached_run": t4 - t3,
    "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    "compiled_s": sum(own.values()), "kernels": len(own), "top": top,
    "compiled": _jit.ENABLED, "aot": _aot.available(),
}))
"""


def child(
    src: Path, cache: str, jit: str = "1", pyc: bool = False, aot: bool = False
) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(src), "NUMBA_CACHE_DIR": cache, "FLEXARM_AOT": "0"}
    env["FLEXARM_JIT"] = jit
    if aot:  # a module that `flexarm compile` built into the tree is loaded
        env["FLEXARM_AOT"] = "1"
    if pyc:  # bytecode written and read, as an installed package has it
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    paper = str(ROOT / "examples" / "paper.toml")
    return subprocess.Popen(
        [sys.executable, "-c", CHILD, paper], env=env, stdout=subprocess.PIPE, text=True
    )


def wait_warm(cache: str, timeout: float = 1800.0) -> dict:
    """The record of the background compile into ``cache`` once it is done ({} if none)."""
    import time

    stop = time.monotonic() + timeout
    while time.monotonic() < stop:
        done = list(Path(cache).glob("numba-*/warmup.done"))
        locks = list(Path(cache).glob("numba-*/warmup.lock"))
        if done:
            try:
                return json.loads(done[0].read_text())
            except ValueError:
                return {}
        if not locks:
            return {}
        time.sleep(1.0)
    return {}


def cached_starts(trees: dict[str, Path], tmp: str, n: int, aot: bool = False) -> None:
    """N fresh children per tree on a cache that one untimed child filled."""
    import statistics

    caches = {name: tempfile.mkdtemp(prefix="cache-", dir=tmp) for name in trees}
    for name, src in trees.items():
        child(src, caches[name], pyc=True, aot=aot).communicate()  # fills the cache (minutes)
    rows: dict[str, list[dict]] = {k: [] for k in trees}
    for r in range(n):
        for name in list(trees) if r % 2 == 0 else list(trees)[::-1]:
            out, _ = child(trees[name], caches[name], pyc=True, aot=aot).communicate()
            rows[name].append(json.loads(out.strip().splitlines()[-1]))
    load = os.getloadavg()[0]
    print(f"cached start of the paper's Case 1, {n} children a tree, alternating, load {load:.2f}")
    print(f"{'tree':>14} {'':>14} {'min':>7} {'median':>7} {'max':>7}   [s]")
    for name, xs in rows.items():
        if aot:
            print(f"{name:>14} kernels compiled ahead of time: {sorted({x['aot'] for x in xs})}")
        for key in ("import", "first_run", "first_summary"):
            v = [x[key] for x in xs]
            total = key == "import" and name or ""
            print(f"{total:>14} {key:>14} {min(v):7.3f} {statistics.median(v):7.3f} {max(v):7.3f}")
        tot = [x["import"] + x["first_run"] for x in xs]
        print(
            f"{'':>14} {'import + run':>14} {min(tot):7.3f} {statistics.median(tot):7.3f} "
            f"{max(tot):7.3f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--vs", help="a commit to compare with (a temporary git worktree)")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--parallel", action="store_true", help="run a round's children together")
    ap.add_argument("--jit", choices=("1", "auto"), default="1", help="FLEXARM_JIT of the children")
    ap.add_argument("--cached", type=int, default=0, metavar="N", help="time N cached starts")
    ap.add_argument(
        "--aot", action="store_true", help="with --cached: load a module `flexarm compile` built"
    )
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="flexarm-bench-compile-")
    with source_trees(tmp, args.vs) as trees:
        results: dict[str, list[dict]] = {k: [] for k in trees}
        caches: dict[str, list[str]] = {k: [] for k in trees}  # each child's empty cache
        if args.cached:
            cached_starts(trees, tmp, args.cached, args.aot)
            return
        for r in range(args.rounds):
            names = list(trees) if r % 2 == 0 else list(trees)[::-1]
            procs = {}
            for name in names:
                cache = tempfile.mkdtemp(prefix="cache-", dir=tmp)
                caches[name].append(cache)
                procs[name] = child(trees[name], cache, args.jit)
                if not args.parallel:
                    out, _ = procs[name].communicate()
                    results[name].append(json.loads(out.strip().splitlines()[-1]))
            if args.parallel:
                for name, p in procs.items():
                    out, _ = p.communicate()
                    results[name].append(json.loads(out.strip().splitlines()[-1]))
        if args.jit == "auto":  # the background compiles, then the user's next process
            for name in trees:
                for i, cache in enumerate(caches[name]):
                    results[name][i]["warmup"] = wait_warm(cache)
                    p = child(trees[name], cache, args.jit)
                    out, _ = p.communicate()
                    results[name][i]["next"] = json.loads(out.strip().splitlines()[-1])
    load = os.getloadavg()[0]
    mode = "in parallel" if args.parallel else "one after the other"
    print(
        f"cold first run of the paper's Case 1, {args.rounds} round(s), "
        f"children {mode}, load {load:.2f}"
    )
    print(
        f"{'tree':>14} {'first run [s]':>14} {'first summary [s]':>18} "
        f"{'cached run [s]':>15} {'peak [MB]':>10}"
    )
    for name, rows in results.items():
        for x in rows:
            print(
                f"{name:>14} {x['first_run']:14.1f} {x['first_summary']:18.1f} "
                f"{x['cached_run']:15.3f} {x['peak_mb']:10.0f}"
            )
    for name, rows in results.items():
        for x in rows:
            if "warmup" in x:
                w, n = x["warmup"], x["next"]
                first = "compiled" if x["compiled"] else "uncompiled"
                then = "compiled" if n["compiled"] else "uncompiled"
                print(
                    f"{name:>14} the first process {first}; "
                    f"background compile {w.get('seconds', float('nan')):.1f} s, peak "
                    f"{w.get('peak_mb', float('nan')):.0f} MB; the next process "
                    f"({then}): import {n['import']:.2f} s, "
                    f"first run {n['first_run']:.2f} s, first summary {n['first_summary']:.2f} s"
                )
    for name, rows in results.items():
        if not rows[-1]["top"]:
            continue
        print(f"\n{name}: the kernels that took longest to compile (own seconds, last round)")
        for k, v in rows[-1]["top"]:
            print(f"  {v:6.1f}  {k}")


if __name__ == "__main__":
    main()

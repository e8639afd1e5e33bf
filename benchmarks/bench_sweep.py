"""Throughput of `flexarm sweep` on the paper's arm (3 s of motion, 4 s runs), per executor.

    python benchmarks/bench_sweep.py [--runs 1000] [--workers 2]

Side by side, in one process: serial (in this process), local worker processes, a dask
LocalCluster with as many workers, and the compiled loop alone through ``flexarm.run_batch``
(the simulations without the metrics, for the cost the executors add).  Each sweep is a grid
of ``xi_c`` values for ``weighted`` (distinct configurations, so nothing is cached), written
into a fresh temporary directory.  Prints runs per second and the overhead per run against
the serial in-process cost.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import flexarm
from flexarm.runner import run_batch
from flexarm.studies.sweep import SweepSpec, point_config, sweep

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


def spec(n: int) -> SweepSpec:
    xi = [float(f"{x:.10g}") for x in np.linspace(0.3, 0.9, n)]
    return SweepSpec(grid={"strategy.xi_c": xi}, strategies=["weighted"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    n, w = args.runs, args.workers
    # warm the numba cache of this process (workers load it from disk)
    run_batch(
        [
            flexarm.from_dict(point_config(flexarm.to_dict(flexarm.load(PAPER)), p))
            for p in spec(2).points()
        ]
    )
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, kw in (
            ("serial (1 process)", {"workers": 1}),
            (f"local processes ({w})", {"workers": w}),
            (f"dask LocalCluster ({w} workers)", {"workers": w, "scheduler": "local"}),
        ):
            t0 = time.perf_counter()
            out = sweep(PAPER, spec(n), Path(tmp) / label.split()[0], **kw)
            dt = time.perf_counter() - t0
            assert len(out.table) == n and (out.table["status"] == "completed").all()
            rows.append((label, dt, float(out.table["wall_s"].median())))
        base = flexarm.to_dict(flexarm.load(PAPER))
        cfgs = [flexarm.from_dict(point_config(base, p)) for p in spec(n).points()]
        t0 = time.perf_counter()
        run_batch(cfgs, outputs=(), threads=w)
        rows.append(
            (f"run_batch, compiled loop only ({w} threads)", time.perf_counter() - t0, np.nan)
        )
    serial = rows[0][1] / n
    print(
        f"{n} runs of the paper's arm (weighted, 4001 steps each), {w} workers, "
        f"{os.cpu_count()} cores"
    )
    print()
    print(
        "| executor | wall [s] | runs/s | per run [ms] | median run in its worker [ms] "
        "| overhead per run vs serial [ms] |"
    )
    print("|---|---|---|---|---|---|")
    for label, dt, med in rows:
        per = dt / n
        over = (
            ""
            if label.startswith("serial") or label.startswith("run_batch")
            else f"{1e3 * (per * w - serial):.1f}"
        )
        print(f"| {label} | {dt:.1f} | {n / dt:.1f} | {1e3 * per:.2f} | {1e3 * med:.1f} | {over} |")


if __name__ == "__main__":
    main()

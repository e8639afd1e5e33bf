"""Per-step and per-run cost of a spatial run (``flexarm.spatial.run.simulate``).

Run by hand (never in the unit suite)::

    python benchmarks/bench_spatial.py [--repeat 5] [--steps 300] [--runs 3] [--cold] [--plan N]
        [--gradient N] [--scheme rk4|paper] [--dt S]

Two arms of ``examples/seven_dof.urdf`` (gravity off) on the 0.21 m line of
``tests/test_spatial_run.py`` from ``Q0`` with the ``vibration`` strategy:

* ``readme``: link3 flexible, one bending mode per plane (n_F = 2), dt = 1 ms, the 1.4 s run
  of the README (1.0 s motion, 0.4 s hold) and a 3 s run;
* ``target``: link3 and link5 flexible, two bending modes per plane and one torsion mode each
  (n_F = 10), the ``pseudoinverse`` strategy (Case 2 diverges on this arm), dt = 0.25 ms (its
  1.5 kHz modes need dt < 0.29 ms with RK4), per step only unless ``--runs`` is given.

``--scheme paper`` runs both with the paper's scheme (one evaluation a step, Newmark's rule for
the modes, stable at any step) instead of RK4, and ``--dt S`` gives both arms that step (the
ten-mode arm at ``--scheme paper --dt 1e-3``).

Per step is the run's own loop time (``SpatialResult.wall_time``) over its steps; per run is
the whole ``simulate`` call (set-up and the deflected tip of every row included).  Every figure
is printed as min / median / max over the repeats.  The first call of the process is timed on
its own (``first call``: compilation, or loading the on-disk cache); ``--cold`` also starts a
child with an empty numba cache and times its first call (every kernel compiled, the planar
strategy kernels included: minutes).  ``--plan N`` also plans the README's line N times
(``flexarm.spatial.optimal.optimise`` with its defaults on the ``readme`` arm from the
README's start, 0.8 s, held 0.4 s) N times each with the gradients from the base run's rows
and with every gradient run whole, in turn: the wall time of a plan, its runs and the wall time
per run, min / median / max.  ``--gradient N`` times N forward-difference gradients of that plan's
shooter at a random coefficient vector both ways, side by side: the perturbed runs from the
base run's rows at each coefficient's support (``SpatialShooter.gradient_batch``) and every
run whole (``SpatialShooter.evaluate``), and checks that they give the same evaluations.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import dataclasses
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"
Q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
STEP = np.array([0.15, 0.1, -0.1])
MOTION, HOLD = 1.0, 0.4

CASES = {
    "readme": ({"link3": 1}, "vibration", 1e-3),
    "target": ({"link3": (2, 1), "link5": (2, 1)}, "pseudoinverse", 2.5e-4),
}


def _arm(flexible):
    from flexarm.spatial.urdf import import_spatial_urdf

    return import_spatial_urdf(SEVEN, flexible=flexible, gravity=(0.0, 0.0, 0.0))


def _run(arm, strategy: str, dt: float, t_end: float, scheme: str = "rk4"):
    from flexarm.spatial.run import nominal, simulate
    from flexarm.spatial.tasks import SpatialLine

    x0 = nominal(arm, Q0, np.zeros(arm.n_q))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    t0 = time.perf_counter()
    res = simulate(arm, task, strategy, q0=Q0, dt=dt, t_end=t_end, scheme=scheme)
    return res, time.perf_counter() - t0


def _fmt(xs: list[float], unit: float, name: str) -> str:
    v = [x / unit for x in xs]
    return f"{min(v):10.3f} {statistics.median(v):10.3f} {max(v):10.3f}  {name}"


def _first_call() -> float:
    t0 = time.perf_counter()
    _run(_arm(CASES["readme"][0]), "vibration", 1e-3, 2e-3)
    return time.perf_counter() - t0


def _plan(repeats: int) -> None:
    """``--plan``: the README's spatial plan, timed (module docstring)."""
    from flexarm.spatial.optimal import optimise
    from flexarm.spatial.run import nominal
    from flexarm.spatial.tasks import SpatialLine

    arm = _arm(CASES["readme"][0])
    q0 = np.radians([0.0, 34.4, 0.0, -68.8, 0.0, 45.8, 0.0])
    task = SpatialLine(nominal(arm, q0, np.zeros(arm.n_q))[0] + STEP, 0.8, 0.4)
    from flexarm.spatial.optimal import SpatialShooter

    def whole(self: SpatialShooter, c: np.ndarray, h: float, rows: int | None = None) -> list:
        jobs = [c] + [c + h * np.eye(self.n_c)[i] for i in range(self.n_c)]
        return self.evaluate(jobs, rows)

    walls: dict[str, list[float]] = {"from the rows": [], "whole": []}
    per_run = []
    prefix = SpatialShooter.gradient_batch
    for _ in range(repeats):
        for way in walls:  # the two gradients in turn, the same plan (its numbers printed)
            SpatialShooter.gradient_batch = prefix if way == "from the rows" else whole  # type: ignore[method-assign]
            t0 = time.perf_counter()
            plan = optimise(arm, task, q0)
            walls[way].append(time.perf_counter() - t0)
            SpatialShooter.gradient_batch = prefix  # type: ignore[method-assign]
            if way == "from the rows":
                per_run.append(walls[way][-1] / plan.runs)
            s = plan.summary()
            print(f"  plan ({way}) {plan.status}: {plan.runs} runs, residual "
                  f"{s['residual_deflection']:.3g} m (pseudo-inverse "
                  f"{plan.reference.summary()['residual_deflection']:.3g} m), peak joint speed "
                  f"{np.degrees(s['peak_joint_speed']):.3g} deg/s")  # fmt: skip
    print(f"[plan] the README's line, {os.cpu_count()} threads")
    print(_fmt(walls["from the rows"], 1.0, "s per plan, gradients from the base run's rows"))
    print(_fmt(walls["whole"], 1.0, "s per plan, every gradient run whole"))
    print(_fmt(per_run, 1e-3, "ms of wall time per run (from the rows)"))


def _gradient(repeats: int) -> None:
    """``--gradient``: a gradient from the base run's rows against whole runs (docstring)."""
    from flexarm.spatial.optimal import SpatialShooter
    from flexarm.spatial.run import nominal
    from flexarm.spatial.tasks import SpatialLine

    arm = _arm(CASES["readme"][0])
    q0 = np.radians([0.0, 34.4, 0.0, -68.8, 0.0, 45.8, 0.0])
    task = SpatialLine(nominal(arm, q0, np.zeros(arm.n_q))[0] + STEP, 0.8, 0.4)
    with SpatialShooter(arm, task, q0) as sh:
        c = np.random.default_rng(1).normal(0.0, 0.2, sh.n_c)
        h = 1e-6
        jobs = [c] + [c + h * np.eye(sh.n_c)[i] for i in range(sh.n_c)]
        prefix, whole = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            a = sh.gradient_batch(c, h)
            prefix.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            b = sh.evaluate(jobs)
            whole.append(time.perf_counter() - t0)
            same = all(
                np.array_equal(getattr(x, f.name), getattr(y, f.name), equal_nan=True)
                for x, y in zip(a, b, strict=True) for f in dataclasses.fields(x)
            )  # fmt: skip
        print(f"[gradient] the README's plan: {sh.n_c + 1} runs, {sh.threads} threads; "
              f"the same evaluations: {same}")  # fmt: skip
        print(_fmt(prefix, 1.0, "s a gradient, from the base run's rows"))
        print(_fmt(whole, 1.0, "s a gradient, every run whole"))
        ratio = [w / p for p, w in zip(prefix, whole, strict=True)]
        print(_fmt(ratio, 1.0, "x faster (whole / from the rows)"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="repeats of the per-step runs")
    ap.add_argument("--steps", type=int, default=300, help="steps of a per-step run")
    ap.add_argument("--runs", type=int, default=3, help="repeats of the whole runs")
    ap.add_argument("--cases", nargs="*", default=list(CASES))
    ap.add_argument("--cold", action="store_true", help="also time a cold compile (child)")
    ap.add_argument("--plan", type=int, default=0, help="also time N plans of the README's line")
    ap.add_argument("--gradient", type=int, default=0, help="also time N gradients both ways")
    ap.add_argument("--scheme", default="rk4", help="rk4 (default) or paper (one evaluation)")
    ap.add_argument("--dt", type=float, default=None, help="every case's step [s]")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(f"{_first_call():.3f}")
        return
    import flexarm._jit as jit

    print(f"numba: {'on' if jit.ENABLED else 'off (FLEXARM_JIT=0)'}; cpu count {os.cpu_count()}")
    print(f"first call (compile or cache load): {_first_call():.2f} s")
    if args.cold:
        with tempfile.TemporaryDirectory() as tmp:
            env = dict(os.environ, NUMBA_CACHE_DIR=tmp)
            out = subprocess.run(
                [sys.executable, __file__, "--child"], env=env, capture_output=True, text=True,
                check=True,
            )  # fmt: skip
            print(f"cold compile (empty cache, child): {float(out.stdout.split()[-1]):.2f} s")
    print("                 min     median        max")
    for name in args.cases:
        flexible, strategy, dt = CASES[name]
        dt = dt if args.dt is None else args.dt
        arm = _arm(flexible)
        per_step = []
        for _ in range(args.repeat):
            res, _ = _run(arm, strategy, dt, args.steps * dt, args.scheme)
            per_step.append(res.wall_time / args.steps)
        print(f"[{name}] n = {arm.n} (n_F = {arm.n_f}), {strategy}, dt = {dt * 1e3:g} ms")
        label = "RK4" if args.scheme == "rk4" else args.scheme
        print(_fmt(per_step, 1e-6, f"us per {label} step ({args.steps} steps)"))
        lengths = (MOTION + HOLD, 3.0) if name == "readme" else (3.0,)
        if name != "readme" and "--runs" not in sys.argv:
            continue
        for t_end in lengths:
            walls = []
            status = ""
            for _ in range(args.runs):
                res, wall = _run(arm, strategy, dt, t_end, args.scheme)
                walls.append(wall)
                status = res.status
            steps = int(round(t_end / dt))
            print(_fmt(walls, 1e-3, f"ms per {t_end:g} s run ({steps} steps, {status})"))
    if args.gradient:
        _gradient(args.gradient)
    if args.plan:
        _plan(args.plan)


if __name__ == "__main__":
    main()

"""Energy drift of free, undamped motion of the paper's arm under forward_dynamics (DOP853).

The model derives from one Lagrangian (exact foreshortening), so with zero damping and zero
torque the total energy T + V is a constant of the motion; whatever drift is printed is the
integrator's error (plus rounding in the energy evaluation itself), with stiffening on and off.

Usage::

    python benchmarks/energy_drift.py                      # defaults below
    python benchmarks/energy_drift.py --t-end 3 --rtol 1e-9 1e-10 --samples 301
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

import flexarm
from flexarm.dynamics import total_energy
from flexarm.schemes.forward import forward_dynamics

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_CONFIG = ROOT / "examples" / "paper.toml"


def undamped_arm(config: Path, stiffening: bool) -> tuple[flexarm.BuiltArm, np.ndarray]:
    """The config's arm (damping_ratio 0 on every link, given stiffening) and its initial q."""
    cfg = flexarm.load(config)
    links = tuple(dataclasses.replace(lk, damping_ratio=0.0) for lk in cfg.arm.links)
    arm = dataclasses.replace(cfg.arm, links=links, stiffening=stiffening)
    return flexarm.build(arm), np.asarray(cfg.initial.q, dtype=float)


def initial_state(
    built: flexarm.BuiltArm, q0: np.ndarray, qd0: np.ndarray, delta_last: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """psi0 = [q0; delta], psid0 = [qd0; 0]; the last flexible link gets ``delta_last``."""
    m = built.model
    d = np.zeros(m.n_f)
    i = built.flexible_links[-1]
    o, k = int(m.off[i]), int(m.nmodes[i])
    n = min(k, delta_last.size)
    d[o : o + n] = delta_last[:n]
    return np.concatenate((q0, d)), np.concatenate((qd0, np.zeros(m.n_f)))


def drift(
    built: flexarm.BuiltArm,
    psi0: np.ndarray,
    psid0: np.ndarray,
    t_end: float,
    rtol: float,
    atol: float,
    samples: int,
) -> tuple[float, float, float]:
    """(E0 [J], max |E - E0| / |E0|, wall time [s]) of one free run."""
    t_eval = np.linspace(0.0, t_end, samples)
    t0 = time.perf_counter()
    _, psi, psid = forward_dynamics(built.model, psi0, psid0, t_eval, rtol=rtol, atol=atol)
    wall = time.perf_counter() - t0
    E = np.array([total_energy(built.model, p, v) for p, v in zip(psi, psid, strict=True)])
    return float(E[0]), float(np.max(np.abs(E - E[0])) / abs(E[0])), wall


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=DEFAULT_CONFIG)
    ap.add_argument("--t-end", type=float, default=3.0, help="simulated time [s]")
    ap.add_argument("--rtol", type=float, nargs="+", default=[1e-9, 1e-10])
    ap.add_argument("--atol", type=float, default=1e-12)
    ap.add_argument("--samples", type=int, default=301, help="energy samples over the run")
    ap.add_argument(
        "--qd", type=float, nargs=3, default=[0.5, -0.8, 1.2], help="initial joint rates [rad/s]"
    )
    ap.add_argument(
        "--delta",
        type=float,
        nargs="+",
        default=[0.01, 0.0005],
        help="initial flexural coordinates of the last flexible link [m]",
    )
    args = ap.parse_args(argv)

    qd0 = np.asarray(args.qd, dtype=float)
    delta = np.asarray(args.delta, dtype=float)
    print(
        f"free undamped motion of {args.config.name}: q' = {qd0.tolist()} rad/s, "
        f"delta = {delta.tolist()} m, {args.t_end:g} s, atol = {args.atol:g}"
    )
    header = f"{'stiffening':>10} {'rtol':>8} {'E0 [J]':>12} {'max |dE|/E0':>12} {'wall [s]':>9}"
    print(header)
    print("-" * len(header))
    for stiff in (True, False):
        built, q0 = undamped_arm(args.config, stiff)
        psi0, psid0 = initial_state(built, q0, qd0, delta)
        for rtol in args.rtol:
            E0, rel, wall = drift(built, psi0, psid0, args.t_end, rtol, args.atol, args.samples)
            flag = "" if math.isfinite(rel) else "  (non-finite)"
            print(
                f"{'on' if stiff else 'off':>10} {rtol:>8.0e} {E0:>12.6g} {rel:>12.3e} "
                f"{wall:>9.2f}{flag}"
            )


if __name__ == "__main__":
    main()

"""Which assumed modes converge fastest: clamped-free or clamped-loaded (``mode_shape``).

For an arm (default: ``examples/four_link.toml``, whose flexible link 2 carries links 3-4, and
``examples/paper.toml`` as the control, whose only flexible link is the last one and carries
nothing), this prints the relative error of the first locked-arm natural frequencies
(:func:`flexarm.modal.locked_joint_frequencies` at the file's initial configuration) with
1..10 modes per flexible link, for both mode families, against an independent reference.

The reference is a finite-element model of the same locked arm, built here from the link
data alone (lengths, EI, rhoA, hubs, payload; none of flexarm's modes, integrals or
dynamics): every flexible link is cut into Hermite-cubic Euler-Bernoulli elements with
consistent mass, kept inextensible by constraints (flexarm's links are inextensible: their
axial displacement is second order in the deflection), every rigid link is a rigid rod
(mass at its centre, ``m L^2 / 12`` about it), the joints are locked (the links are clamped to
one another in the configuration ``q0``) and link 1 is clamped to the ground.  Its
frequencies converge as ``h^4`` (and from above, like flexarm's Rayleigh-Ritz); the script
prints its own change from ``--elements / 2`` to ``--elements`` elements per link, which bounds
its error.  A many-mode flexarm run would be a reference only for flexarm with itself; the
finite elements also check that both mode families converge to the right limit.

With ``--tip`` it also runs a short prescribed joint motion (the quintic of
``tests/test_validate.py``: four_link to (90, -65, -25, 0) deg in 0.8 s, 1.5 s free; paper:
joint 3 by 60 deg in 0.5 s, 2 s free; RK4, undamped) and prints the relative error of each
flexible link's peak tip deflection and free amplitude (half peak-to-peak after the motion)
against the run with ``--ref-modes`` clamped-loaded modes (the clamped-free run with as many
modes is printed as the reference's own uncertainty).  The time step is 0.5 ms or
``1 / omega_max`` (RK4's stability with the highest locked-arm mode), whichever is smaller.

Usage::

    python benchmarks/mode_convergence.py                    # frequencies, both arms
    python benchmarks/mode_convergence.py --tip              # and the tip amplitudes
    python benchmarks/mode_convergence.py --arms four_link --modes 1 2 4 --elements 64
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
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg

import flexarm
from flexarm.config import apply_overrides, from_dict
from flexarm.modal import locked_joint_frequencies
from flexarm.spec import Arm

ROOT = Path(__file__).resolve().parents[1]
FAMILIES = ("clamped-free", "clamped-loaded")

#: The prescribed joint motions of tests/test_validate.py (undamped, RK4).
MOTIONS: dict[str, list[str]] = {
    "four_link": [
        "arm.links[1].damping_ratio=0.0",
        "arm.links[3].damping_ratio=0.0",
        'task={kind="joint", q_goal_deg=[90.0, -65.0, -25.0, 0.0], duration=0.8, hold=1.5}',
        'simulation.scheme="rk4"',
    ],
    "paper": [
        "arm.links[2].damping_ratio=0.0",
        'task={kind="joint", q_goal_deg=[75.0, -150.0, 120.0], duration=0.5, hold=2.0}',
        'strategy={name="pseudoinverse"}',
        'simulation.scheme="rk4"',
        "simulation.t_end=2.5",
    ],
}


# --------------------------------------------------------------------------------------------
# the independent reference: finite elements of the locked arm
# --------------------------------------------------------------------------------------------
def fe_frequencies(arm: Arm, q0: np.ndarray, elements: int) -> np.ndarray:
    """Natural frequencies [Hz] of the arm locked at ``q0``, by inextensible beam elements.

    The unknowns are, per node inside or at the end of a flexible link, its transverse
    displacement and rotation in the link's frame (an inextensible straight link translates
    along itself as its base does, so it has no axial unknown of its own).  Each node's global
    motion (u_x, u_y, rotation) is a linear map ``E`` of these unknowns, built link by link
    from the clamped base; the element matrices are assembled in the links' own frames, so no
    cos/sin rotation of a stiffness matrix mixes rounding into the lowest modes.
    """
    theta = np.cumsum(q0)
    n_flex = sum(1 for lk in arm.links if lk.flexible)
    nind = 2 * elements * n_flex
    K = np.zeros((nind, nind))
    M = np.zeros((nind, nind))
    E = np.zeros((3, nind))  # the current node's (u_x, u_y, rotation)
    col = 0

    def point_mass(E: np.ndarray, m: float, J: float) -> None:
        M[...] += m * (np.outer(E[0], E[0]) + np.outer(E[1], E[1])) + J * np.outer(E[2], E[2])

    for i, link in enumerate(arm.links):
        point_mass(E, link.hub_mass, link.hub_inertia)
        c, s = math.cos(theta[i]), math.sin(theta[i])
        L = link.length
        if not link.flexible:
            m = link.rhoA * L
            dx, dy = L * c, L * s
            rx, ry = 0.5 * dx, 0.5 * dy  # the rod's centre from its base
            Ic = m * L * L / 12.0
            mr = np.array(
                [[m, 0.0, -m * ry], [0.0, m, m * rx], [-m * ry, m * rx, Ic + m * (rx**2 + ry**2)]]
            )
            M[...] += E.T @ mr @ E
            E = np.array([[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]]) @ E
            continue
        axial = c * E[0] + s * E[1]  # the link's axial displacement (all its points)
        M[...] += link.rhoA * L * np.outer(axial, axial)
        h = L / elements
        kb = link.EI / h**3 * np.array(
            [[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
             [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]
        )  # fmt: skip
        mb = link.rhoA * h / 420.0 * np.array(
            [[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
             [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]
        )  # fmt: skip
        vr = np.array([-s * E[0] + c * E[1], E[2]])  # (transverse, rotation) of the base
        for _ in range(elements):
            nxt = np.zeros((2, nind))
            nxt[0, col] = 1.0
            nxt[1, col + 1] = 1.0
            col += 2
            B = np.vstack([vr, nxt])  # the element's (v_a, r_a, v_b, r_b)
            K[...] += B.T @ kb @ B
            M[...] += B.T @ mb @ B
            vr = nxt
        E = np.array([c * axial - s * vr[0], s * axial + c * vr[0], vr[1]])
    point_mass(E, arm.payload.mass, arm.payload.inertia)
    # the flexibility form M x = mu K x, mu = 1 / omega^2: the lowest modes are its largest
    # eigenvalues, which a symmetric solver finds to rounding relative to themselves (K x =
    # omega^2 M x would give them only to rounding times omega_max^2 / omega^2)
    mu = scipy.linalg.eigh(M, K, eigvals_only=True)[::-1]
    return 1.0 / np.sqrt(mu[mu > 0.0]) / (2.0 * math.pi)


# --------------------------------------------------------------------------------------------
# flexarm
# --------------------------------------------------------------------------------------------
def with_modes(arm: Arm, family: str, n: int) -> Arm:
    """The arm with ``n`` modes of ``family`` on every flexible link."""
    links = tuple(
        dataclasses.replace(lk, modes=n, mode_shape=family) if lk.flexible else lk
        for lk in arm.links
    )
    return dataclasses.replace(arm, links=links)


def flexarm_frequencies(arm: Arm, q0: np.ndarray) -> np.ndarray:
    """The locked-arm natural frequencies [Hz] flexarm computes at ``q0``."""
    w, _ = locked_joint_frequencies(flexarm.build(arm).model, q0)
    return np.asarray(w) / (2.0 * math.pi)


def tip_metrics(name: str, family: str, n: int) -> dict[str, tuple[float, float]]:
    """Per flexible link: (peak tip deflection, free amplitude) [m] of the joint motion."""
    from flexarm.runner import run_config
    from flexarm.studies.validate import signal_metrics

    d = tomllib.loads((ROOT / "examples" / f"{name}.toml").read_text())
    arm = from_dict(apply_overrides(d, MOTIONS[name])).arm
    flex = [i for i, lk in enumerate(arm.links) if lk.flexible]
    over = list(MOTIONS[name])
    for i in flex:
        over += [f"arm.links[{i}].modes={n}", f'arm.links[{i}].mode_shape="{family}"']
    cfg = from_dict(apply_overrides(d, over))
    w_max = 2.0 * math.pi * float(flexarm_frequencies(cfg.arm, np.asarray(cfg.initial.q))[-1])
    dt = min(5e-4, 1.0 / w_max)
    cfg = from_dict(apply_overrides(d, [*over, f"simulation.dt={dt!r}"]))
    res = run_config(cfg, outputs=("kinematics",))
    ds = res.ds
    t = np.asarray(ds.time.values, dtype=float)
    w = np.asarray(ds["tip_deflection"].values, dtype=float)
    motion_end = float(ds.attrs["motion_end"])
    out = {}
    for col, i in enumerate(flex):
        m = signal_metrics(t, w[:, col], motion_end)
        out[arm.links[i].name or f"link{i + 1}"] = (m["peak"], m["free_amplitude"])
    return out


def pct(x: float) -> str:
    return f"{100.0 * x:+.3g}" if math.isfinite(x) else "nan"


def frequency_table(name: str, modes: list[int], elements: int, n_freq: int) -> None:
    cfg = flexarm.load(ROOT / "examples" / f"{name}.toml")
    q0 = np.asarray(cfg.initial.q, dtype=float)
    ref = fe_frequencies(cfg.arm, q0, elements)[:n_freq]
    coarse = fe_frequencies(cfg.arm, q0, elements // 2)[:n_freq]
    print(f"\n## {name}: locked-arm frequencies at q0, relative error [%]\n")
    print(
        f"reference: finite elements, {elements} per flexible link: "
        + ", ".join(f"{f:.4f}" for f in ref)
        + f" Hz (change from {elements // 2}: "
        + ", ".join(f"{e:.1e}" for e in np.abs(coarse / ref - 1.0))
        + ")\n"
    )
    head = " | ".join(f"f{k + 1}" for k in range(n_freq))
    print(f"| modes | {' | '.join(f'{fam} {head}' for fam in FAMILIES)} |")
    print("|---|" + "---|" * (n_freq * len(FAMILIES)))
    for n in modes:
        cells = []
        for fam in FAMILIES:
            f = flexarm_frequencies(with_modes(cfg.arm, fam, n), q0)
            f = np.concatenate([f, np.full(max(0, n_freq - f.size), np.nan)])[:n_freq]
            cells += [pct(e) for e in f / ref - 1.0]
        print(f"| {n} | " + " | ".join(cells) + " |")


def tip_table(name: str, modes: list[int], ref_modes: int) -> None:
    ref = tip_metrics(name, "clamped-loaded", ref_modes)
    alt = tip_metrics(name, "clamped-free", ref_modes)
    links = list(ref)
    print(f"\n## {name}: tip deflection of the joint motion, relative error [%]\n")
    print(
        f"reference: {ref_modes} clamped-loaded modes: "
        + ", ".join(
            f"{lk} peak {1e3 * ref[lk][0]:.4f} mm, free {1e3 * ref[lk][1]:.4f} mm" for lk in links
        )
        + f"; {ref_modes} clamped-free modes differ by "
        + ", ".join(
            f"{lk} {pct(alt[lk][0] / ref[lk][0] - 1)}, {pct(alt[lk][1] / ref[lk][1] - 1)}"
            for lk in links
        )
        + "\n"
    )
    cols = [f"{fam} {lk} {q}" for fam in FAMILIES for lk in links for q in ("peak", "free")]
    print("| modes | " + " | ".join(cols) + " |")
    print("|---|" + "---|" * len(cols))
    for n in modes:
        cells = []
        for fam in FAMILIES:
            m = tip_metrics(name, fam, n)
            for lk in links:
                cells += [pct(m[lk][0] / ref[lk][0] - 1), pct(m[lk][1] / ref[lk][1] - 1)]
        print(f"| {n} | " + " | ".join(cells) + " |", flush=True)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="+", default=["four_link", "paper"])
    ap.add_argument("--modes", nargs="+", type=int, default=list(range(1, 11)))
    ap.add_argument("--freqs", type=int, default=4, help="frequencies in the table")
    ap.add_argument("--elements", type=int, default=128, help="finite elements per flexible link")
    ap.add_argument("--tip", action="store_true", help="also the tip amplitudes of a joint motion")
    ap.add_argument("--tip-modes", nargs="+", type=int, default=[1, 2, 3, 4, 6, 8])
    ap.add_argument("--ref-modes", type=int, default=12, help="modes of the tip reference")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    for name in args.arms:
        frequency_table(name, args.modes, args.elements, args.freqs)
        if args.tip:
            tip_table(name, args.tip_modes, args.ref_modes)
    print(f"\n({time.perf_counter() - t0:.0f} s)")
    return {}


if __name__ == "__main__":
    main()

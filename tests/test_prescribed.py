"""Prescribed joint motion of the paper's arm: time-step and mode-count convergence.

A quintic JointMotion from q0 = (75, -150, 60) deg to q0 + (30, -40, 50) deg in 1 s, then a
0.5 s hold; only the flexural equations (8) are integrated, q(t) is exact in every scheme.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import flexarm  # noqa: E402
from flexarm import kinematics as kin  # noqa: E402
from flexarm.runner import simulate  # noqa: E402
from flexarm.spec import JointMotion, SimulationSpec  # noqa: E402
from flexarm.tasks.compiled import compile_task  # noqa: E402

PAPER = os.path.join(os.path.dirname(__file__), os.pardir, "examples", "paper.toml")
DQ_DEG = (30.0, -40.0, 50.0)
MOTION = 1.0  # [s]
HOLD = 0.5  # [s]
#: output step of the adaptive reference; every compared history is sampled on it
DT_REF = 4e-3


def tip_history(scheme: str, dt: float, modes3: int | None = None) -> tuple[np.ndarray, ...]:
    """(t, tip deflection of link 3 [m]) of the prescribed motion, cached per run."""
    if modes3 == flexarm.load(PAPER).arm.links[2].modes:
        modes3 = None  # the file's own mode count: share the run
    return _tip_history(scheme, dt, modes3)


@functools.cache
def _tip_history(scheme: str, dt: float, modes3: int | None) -> tuple[np.ndarray, ...]:
    cfg = flexarm.load(PAPER)
    arm = cfg.arm
    if modes3 is not None:
        links = list(arm.links)
        links[2] = dataclasses.replace(links[2], modes=modes3)
        arm = dataclasses.replace(arm, links=tuple(links))
    built = flexarm.build(arm)
    q0 = np.asarray(cfg.initial.q, dtype=float)
    goal = q0 + np.radians(DQ_DEG)
    task = compile_task(
        JointMotion(tuple(goal), MOTION, HOLD), kin.forward(built.model, q0), np.zeros(2), q0
    )
    settings = SimulationSpec(dt=dt, scheme=scheme, rtol=1e-9, atol=1e-12)
    res = simulate(built, task, None, q0, np.zeros(3), settings)
    ds = res.ds
    assert ds.attrs["status"] == "completed", ds.attrs["stop_reason"]
    return ds.time.values, ds.tip_deflection.values[:, 0]


def on_reference_grid(dt: float, t: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Sub-sample a history with step dt onto the reference output times."""
    k = int(round(DT_REF / dt))
    t_ref, _ = tip_history("adaptive", DT_REF)
    assert np.allclose(t[::k], t_ref, atol=1e-12)
    return w[::k]


@pytest.mark.slow
def test_paper_scheme_converges_to_adaptive_at_a_consistent_order():
    """As dt halves, the paper scheme's tip deflection converges to DOP853 at a steady order."""
    # Measured errors (max over the run, relative to the 11.5 mm peak): 2.0e-2, 8.8e-3,
    # 4.2e-3, 2.1e-3 for dt = 4, 2, 1, 0.5 ms: ratios 2.25, 2.09, 2.03, observed order 1.
    # First order is what the scheme is: its Newmark step takes the forcing f - G q'' and the
    # mass matrix from the START of the step (simulate._newmark), i.e. a one-step lag of the
    # load that costs one order against average acceleration's 2 for consistent forcing.
    _, w_ref = tip_history("adaptive", DT_REF)
    peak = float(np.max(np.abs(w_ref)))
    errs = []
    for dt in (4e-3, 2e-3, 1e-3, 5e-4):
        t, w = tip_history("paper", dt)
        errs.append(float(np.max(np.abs(on_reference_grid(dt, t, w) - w_ref))))
    ratios = [a / b for a, b in zip(errs[:-1], errs[1:], strict=True)]
    orders = [math.log2(r) for r in ratios]
    print(
        f"\npeak {peak * 1e3:.3f} mm; paper-scheme errors / peak "
        f"{[f'{e / peak:.2e}' for e in errs]}; halving ratios {[f'{r:.3f}' for r in ratios]}; "
        f"observed orders {[f'{p:.2f}' for p in orders]}"
    )
    assert 8e-3 < peak < 2e-2  # a centimetre-size tip deflection: a meaningful signal
    assert all(r > 1.8 for r in ratios)  # at least first order, every halving
    assert max(ratios) / min(ratios) < 1.25  # the same order at every halving: asymptotic
    assert errs[-1] < 5e-3 * peak


@pytest.mark.slow
def test_tip_deflection_converges_with_modes_of_link3():
    """More assumed modes of link 3 change the tip deflection less and less (4 vs 6 < 0.1 %)."""
    # Measured (paper scheme, dt = 1 ms; max history difference / peak): 1->2 5.1e-3,
    # 2->3 3.0e-4, 3->4 5.0e-5, 4->6 8.5e-6 (DOP853 gives the same to 3 digits).
    dt = 1e-3
    hist = {k: tip_history("paper", dt, k)[1] for k in (1, 2, 3, 4, 6)}
    peak = float(np.max(np.abs(hist[6])))
    ks = sorted(hist)
    diffs = [
        float(np.max(np.abs(hist[b] - hist[a]))) / peak
        for a, b in zip(ks[:-1], ks[1:], strict=True)
    ]
    print(f"\nsuccessive mode-count differences / peak ({ks}): {[f'{d:.2e}' for d in diffs]}")
    assert all(b < 0.5 * a for a, b in zip(diffs[:-1], diffs[1:], strict=True))
    assert diffs[-1] < 1e-3  # 4 vs 6 modes: far below the 1 % asked for
    assert diffs[0] > 1e-3  # one mode is visibly not enough: the comparison has teeth


@pytest.mark.slow
def test_rk4_and_paper_schemes_agree_with_adaptive_at_half_millisecond():
    """At dt = 0.5 ms RK4 matches DOP853 to 1e-6 of the peak and the paper scheme to 0.5 %."""
    # Measured: RK4 5.6e-9 of the peak (4th order), paper scheme 2.1e-3 (1st order).
    dt = 5e-4
    _, w_ref = tip_history("adaptive", DT_REF)
    peak = float(np.max(np.abs(w_ref)))
    e = {}
    for scheme in ("rk4", "paper"):
        t, w = tip_history(scheme, dt)
        e[scheme] = float(np.max(np.abs(on_reference_grid(dt, t, w) - w_ref))) / peak
    print(f"\ndt = 0.5 ms, max error / peak: rk4 {e['rk4']:.2e}, paper {e['paper']:.2e}")
    assert e["rk4"] < 1e-6
    assert e["paper"] < 5e-3
    assert e["rk4"] < 1e-3 * e["paper"]

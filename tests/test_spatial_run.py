"""Spatial runs (``flexarm.spatial.run``): eq. (3) + (8) on a spatial arm following a 3-D task.

Checked: a planar arm mapped by ``from_planar`` with its line task lifted to z = 0 gives
flexarm's own planar ``rk4`` run (every spatial strategy); ``J' q'`` against a finite
difference of ``J``; the 7-DoF arm of examples/seven_dof.urdf tracks a 3-D line to rounding
with ``pseudoinverse`` and ``vibration``; its residual vibration after the motion
(``@pytest.mark.slow``); bad input.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import flexarm
from flexarm.exceptions import InvalidConfig
from flexarm.spatial import from_planar
from flexarm.spatial.run import (
    SPATIAL_STRATEGIES,
    modal_damping,
    nominal,
    simulate,
    spatial_trajectory,
)
from flexarm.spatial.tasks import SpatialLine, SpatialWaypoints, compile_spatial_task, reach

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"
#: The 7-DoF arm's flexible links with one bending mode per plane and no torsion: the modes
#: stay below 150 Hz, so RK4 runs at dt = 1 ms (all modes, 2 + 2 + 1 a link, reach 1.5 kHz and
#: need dt < 0.29 ms).
FLEX1 = {"link3": 1, "link5": 1}
Q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
STEP = np.array([0.15, 0.1, -0.1])  # the 3-D line, 0.206 m

GOAL = (1.35, -0.05)  # from the paper arm's start tip (1.484, -0.259): 0.25 m
PLANAR_STRATEGIES = ("pseudoinverse", "vibration", "vibration_mobility", "damped_vibration")


def _planar_config(strategy: str, t_end: float = 0.2) -> flexarm.Config:
    text = (ROOT / "examples" / "paper.toml").read_text()
    text = text.replace("stiffening = true", "stiffening = false")
    line = f'[task]\nkind = "line"\ngoal = [{GOAL[0]}, {GOAL[1]}]\nduration = 0.3\nhold = 0.2\n\n'
    text = re.sub(r"\[task\].*?\n\n", line, text, flags=re.S)
    text = re.sub(r"\[strategy\].*?\n\n", f'[strategy]\nname = "{strategy}"\n\n', text, flags=re.S)
    text = text.replace('scheme = "paper"', 'scheme = "rk4"')
    text = text.replace("t_end = 4.0", f"t_end = {t_end}")
    text = text[: text.index("# The motors")]  # no joint limits: not what is compared
    return flexarm.loads(text)


@pytest.fixture(scope="module")
def seven():
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    return import_spatial_urdf(SEVEN, flexible=FLEX1, gravity=(0.0, 0.0, 0.0))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


# --------------------------------------------------------------------------- (a) planar
@pytest.mark.filterwarnings("ignore:strategy 'vibration_mobility'")  # = vibration here
@pytest.mark.parametrize("strategy", PLANAR_STRATEGIES)
def test_a_planar_arm_runs_as_the_planar_model(strategy):
    """The paper arm (stiffening off, its structural damping kept) on a 0.25 m line in 0.3 s,
    0.2 s of rk4 at dt = 1 ms: the spatial run of ``from_planar`` gives flexarm's planar run.

    The two evaluate the same equations with different arithmetic (the spatial terms by
    Gauss quadrature, J^+ by an SVD instead of the closed 2 x n form): the states agree to
    1e-10 of their largest value (measured: a few 1e-15)."""
    cfg = _planar_config(strategy)
    planar = flexarm.run(cfg, outputs=())
    assert planar.status == "completed"
    arm = from_planar(cfg)
    damping = cfg.arm.links[2].damping_ratio
    sp = simulate(
        arm,
        SpatialLine((*GOAL, 0.0), 0.3, 0.2),
        strategy,
        q0=cfg.initial.q,
        dt=cfg.simulation.dt,
        t_end=0.2,
        damping_ratio=damping,
    )
    assert sp.status == "completed"
    assert sp.time.shape == planar.time.shape
    gaps = {
        name: _rel(getattr(sp, name), planar[key])
        for name, key in (("q", "q"), ("qd", "qd"), ("phi", "phi"), ("phid", "phid"))
    }
    print(strategy, {k: f"{v:.2e}" for k, v in gaps.items()})
    for name, gap in gaps.items():
        assert gap < 1e-10, (name, gap)
    assert np.max(np.abs(sp.x_nominal[:, 2])) == 0.0
    assert np.max(sp.err_nominal) < 1e-9


def test_the_modal_damping_is_the_planar_models():
    """``modal_damping`` gives the planar model's C (each link's own modes, its ratio)."""
    cfg = _planar_config("pseudoinverse")
    built = flexarm.build(cfg.arm)
    C = modal_damping(from_planar(built), cfg.arm.links[2].damping_ratio)
    assert _rel(C, np.asarray(built.model.C)) < 1e-10


# --------------------------------------------------------------------------- (b) J' q'
def test_jdot_qdot_is_the_derivative_of_the_jacobian(seven):
    """``J' q'`` of :func:`nominal` against the central difference of ``J(q + s q') q'``."""
    rng = np.random.default_rng(7)
    for _ in range(3):
        q = rng.uniform(-math.pi, math.pi, seven.n_q)
        qd = rng.normal(size=seven.n_q)
        _, J, jd = nominal(seven, q, qd)
        h = 1e-6
        Jp = nominal(seven, q + h * qd, qd)[1]
        Jm = nominal(seven, q - h * qd, qd)[1]
        fd = (Jp - Jm) / (2 * h) @ qd
        assert np.max(np.abs(jd - fd)) < 1e-7 * max(1.0, float(np.max(np.abs(jd))))
        # and J is the derivative of the nominal tip
        x_p = nominal(seven, q + h * qd, qd)[0]
        x_m = nominal(seven, q - h * qd, qd)[0]
        assert np.max(np.abs((x_p - x_m) / (2 * h) - J @ qd)) < 1e-7


# --------------------------------------------------------------------------- (c) 7-DoF
@pytest.mark.parametrize("strategy", ["pseudoinverse", "vibration"])
def test_the_seven_dof_arm_tracks_a_3d_line(seven, strategy):
    """The first 0.15 s of a 0.21 m line in 1 s: the nominal tip is on the path to 1e-6 m."""
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    r = simulate(seven, SpatialLine(x0 + STEP, 1.0, 0.5), strategy, q0=Q0, t_end=0.15)
    assert r.status == "completed", r.reason
    assert np.max(r.err_nominal) < 1e-6
    assert np.all(np.isfinite(r.x_actual))


@pytest.mark.slow
def test_the_seven_dof_arm_residual_vibration(seven, capsys):
    """The whole line (1 s, then 0.5 s at rest): both strategies run to the end on the path;
    the residual tip deflection after the motion is printed for both (``vibration`` with the
    null-space damping T = 0.5 s that stops its self-motion with the task)."""
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, 1.0, 0.5)
    runs = {
        "pseudoinverse": simulate(seven, task, "pseudoinverse", q0=Q0),
        "vibration": simulate(seven, task, "vibration", {"null_damping": 0.5}, q0=Q0),
    }
    for name, r in runs.items():
        assert r.status == "completed", (name, r.reason)
        assert np.max(r.err_nominal) < 1e-6, name
        with capsys.disabled():
            print(name, {k: v for k, v in r.summary().items()})
    pinv = runs["pseudoinverse"].summary()["residual_deflection"]
    vib = runs["vibration"].summary()["residual_deflection"]
    assert vib < pinv


# --------------------------------------------------------------------------- (d) bad input
def test_bad_input_is_refused_with_the_field_named(seven):
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, 1.0)
    cases = [
        (lambda: simulate(seven, task, q0=np.zeros(6)), "q0"),
        (lambda: simulate(seven, task, q0=[math.nan] * 7), "q0"),
        (lambda: simulate(seven, SpatialLine((5.0, 0.0, 1.0), 1.0), q0=Q0), "task.goal"),
        (lambda: simulate(seven, task, "weighted", q0=Q0), "strategy.name"),
        (lambda: simulate(seven, task, "manipulability_gradient", q0=Q0), "strategy.name"),
        (lambda: simulate(seven, task, "qp", q0=Q0), "strategy.name"),
        (lambda: simulate(seven, task, q0=Q0, dt=0.0), "dt"),
        (lambda: SpatialLine((1.0, 2.0), 1.0), "task.goal"),
        (lambda: SpatialLine((1.0, math.inf, 0.0), 1.0), "task.goal[1]"),
        (lambda: SpatialLine((1.0, 2.0, 0.0), -1.0), "task.duration"),
        (lambda: SpatialWaypoints([(0, 0, 1.0)], [1.0, 2.0]), "task.durations"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidConfig) as err:
            call()
        assert err.value.field == field, (field, str(err.value))
    with pytest.raises(InvalidConfig, match="planar only"):
        simulate(seven, task, "weighted", q0=Q0)
    with pytest.raises(InvalidConfig, match="unreachable"):
        simulate(seven, SpatialLine((5.0, 0.0, 1.0), 1.0), q0=Q0)


def test_the_spatial_strategies_are_the_compiled_ones_that_read_no_planar_chain():
    from flexarm.strategies import available

    for name in SPATIAL_STRATEGIES:
        assert available()[name].kernel is not None
    assert "weighted" not in SPATIAL_STRATEGIES and "planned" not in SPATIAL_STRATEGIES


# --------------------------------------------------------------------------- tasks, export
def test_waypoints_stop_at_each_point(seven):
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    pts = [x0 + (0.05, 0.0, 0.0), x0 + (0.05, 0.05, -0.05)]
    ct = compile_spatial_task(SpatialWaypoints(pts, [0.5, 0.7], hold=0.3), x0, seven)
    assert ct.motion_end == pytest.approx(1.2) and ct.duration == pytest.approx(1.5)
    for t, p in ((0.0, x0), (0.5, pts[0]), (1.2, pts[1]), (1.5, pts[1])):
        x, xd, _ = ct.at(t)
        assert np.allclose(x, p, atol=1e-15) and np.allclose(xd, 0.0, atol=1e-15)
    assert reach(seven) > np.linalg.norm(x0 - seven.p0[0])


def test_a_spatial_run_exports_a_joint_trajectory(seven, tmp_path):
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    r = simulate(seven, SpatialLine(x0 + STEP, 1.0), "pseudoinverse", q0=Q0, t_end=0.02)
    traj = spatial_trajectory(r, 500.0)
    assert traj.positions.shape == (11, 7) and traj.joint_names[0] == "joint1"
    assert np.array_equal(traj.effort, r.tau[::2])
    path = traj.save(tmp_path / "spatial.csv")
    from flexarm.studies.trajectory import read

    back = read(path)
    assert np.allclose(back.positions, traj.positions, rtol=1e-12, atol=1e-15)
    with pytest.raises(InvalidConfig):
        spatial_trajectory(r, 300.0)

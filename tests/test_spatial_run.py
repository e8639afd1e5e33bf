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
from flexarm.spatial.dynamics import mass_matrix
from flexarm.spatial.run import (
    SPATIAL_STRATEGIES,
    first_mode,
    modal_damping,
    nominal,
    simulate,
    spatial_trajectory,
    strategy_model,
)
from flexarm.spatial.tasks import (
    SpatialLine,
    SpatialPose,
    SpatialWaypoints,
    compile_spatial_task,
    reach,
)
from flexarm.spec import JointLimits

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"
#: The 7-DoF arm with its first tube (link3) flexible, one bending mode per plane, no torsion:
#: two modes (33 and 41 Hz at Q0) for 4 redundant joints.  RK4 runs it at dt = 1 ms.  All the
#: URDF's modes (2 + 2 bending and 1 torsion a tube) reach 1.5 kHz and need dt < 0.29 ms.
FLEX = {"link3": 1}
#: Both tubes flexible, one bending mode per plane: four modes (31 to 148 Hz) for 4 redundant
#: joints; A = P^T G N is then near-singular at Q0 (smallest singular value 3.7e-4).
FLEX2 = {"link3": 1, "link5": 1}
Q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
STEP = np.array([0.15, 0.1, -0.1])  # the 3-D line, 0.206 m
#: The line's timing: minimum-jerk motion, then rest [s] (as examples/spatial/seven_dof.py).
MOTION, HOLD = 1.0, 0.4

GOAL = (1.35, -0.05)  # from the paper arm's start tip (1.484, -0.259): 0.25 m
PLANAR_STRATEGIES = ("pseudoinverse", "vibration", "vibration_mobility", "damped_vibration",
                     "weighted", "manipulability_gradient", "switching", "zv_shaper",
                     "zvd_shaper", "qp")  # fmt: skip


def _planar_config(strategy: str, t_end: float = 0.2, stiffening: bool = False,
                   scheme: str = "rk4") -> flexarm.Config:  # fmt: skip
    text = (ROOT / "examples" / "paper.toml").read_text()
    assert "stiffening = true" in text
    if not stiffening:
        text = text.replace("stiffening = true", "stiffening = false")
    line = f'[task]\nkind = "line"\ngoal = [{GOAL[0]}, {GOAL[1]}]\nduration = 0.3\nhold = 0.2\n\n'
    text = re.sub(r"\[task\].*?\n\n", line, text, flags=re.S)
    text = re.sub(r"\[strategy\].*?\n\n", f'[strategy]\nname = "{strategy}"\n\n', text, flags=re.S)
    assert 'scheme = "paper"' in text
    text = text.replace('scheme = "paper"', f'scheme = "{scheme}"')
    text = text.replace("t_end = 4.0", f"t_end = {t_end}")
    text = text[: text.index("# The motors")]  # no joint limits: not what is compared
    return flexarm.loads(text)


def _as_spatial(cfg: flexarm.Config, strategy: str, params: dict | None = None,
                t_end: float = 0.2, scheme: str = "rk4"):  # fmt: skip
    """``cfg``'s run (from :func:`_planar_config`) as a spatial one: ``from_planar`` on the same
    line (to GOAL in 0.3 s, held 0.2 s), start, step and link 3's damping."""
    return simulate(
        from_planar(cfg), SpatialLine((*GOAL, 0.0), 0.3, 0.2), strategy, params,
        q0=cfg.initial.q, dt=cfg.simulation.dt, t_end=t_end,
        damping_ratio=cfg.arm.links[2].damping_ratio, scheme=scheme,
    )  # fmt: skip


@pytest.fixture(scope="module")
def seven():
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    return import_spatial_urdf(SEVEN, flexible=FLEX, gravity=(0.0, 0.0, 0.0))


@pytest.fixture(scope="module")
def seven2():
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    return import_spatial_urdf(SEVEN, flexible=FLEX2, gravity=(0.0, 0.0, 0.0))


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1e-300))


# --------------------------------------------------------------------------- (a) planar
@pytest.mark.filterwarnings("ignore:strategy 'vibration_mobility'")  # = vibration here
@pytest.mark.parametrize("stiffening", [False, True])
@pytest.mark.parametrize("strategy", PLANAR_STRATEGIES)
def test_a_planar_arm_runs_as_the_planar_model(strategy, stiffening):
    """The paper arm (stiffening off and on, its structural damping kept) on a 0.25 m line in
    0.3 s, 0.2 s of rk4 at dt = 1 ms: the spatial run of ``from_planar`` gives flexarm's planar
    run.

    The two evaluate the same equations with different arithmetic (the spatial terms by
    Gauss quadrature, J^+ by an SVD instead of the closed 2 x n form): the states agree to
    1e-10 of their largest value (measured: a few 1e-15)."""
    cfg = _planar_config(strategy, stiffening=stiffening)
    planar = flexarm.run(cfg, outputs=())
    assert planar.status == "completed"
    assert all(b is None or b.stiffening == stiffening for b in from_planar(cfg).beams)
    sp = _as_spatial(cfg, strategy)
    assert sp.status == "completed"
    assert sp.time.shape == planar.time.shape
    gaps = {
        name: _rel(getattr(sp, name), planar[key])
        for name, key in (("q", "q"), ("qd", "qd"), ("phi", "phi"), ("phid", "phid"))
    }
    print(strategy, stiffening, {k: f"{v:.2e}" for k, v in gaps.items()})
    for name, gap in gaps.items():
        assert gap < 1e-10, (name, gap)
    assert np.max(np.abs(sp.x_nominal[:, 2])) == 0.0
    # the nominal tip on the (shaped) path: the shapers' RK4 runs keep 1.7e-7 m at 0.2 s, as
    # the planar model's do (its err_nominal, measured: the same to 3e-18 m)
    assert np.max(sp.err_nominal) < (1e-9 if "shaper" not in strategy else 1e-6)


@pytest.mark.filterwarnings("ignore:strategy 'vibration_mobility'")  # = vibration here
@pytest.mark.parametrize(
    "strategy", ["pseudoinverse", "vibration", "vibration_mobility", "weighted", "zvd_shaper"]
)
def test_the_paper_scheme_runs_as_the_planar_models(strategy, monkeypatch):
    """``scheme="paper"``, eqs. (29)-(31) with Newmark's rule for eq. (8), one evaluation a
    step: the spatial run of ``from_planar`` gives the planar model's default scheme, states to
    1e-10 of their largest value (measured: 1e-16 to 2e-15; stiffening on: the planar
    example's model), and not RK4's; a Python strategy and an unknown scheme are refused.
    (``vibration_mobility`` is ``vibration`` on this 3-joint arm; the five-joint test below
    runs Case 3, which reads the scheme's velocity map.)"""
    cfg = _planar_config(strategy, stiffening=True, scheme="paper")
    planar = flexarm.run(cfg, outputs=())
    assert planar.status == "completed"
    sp = _as_spatial(cfg, strategy, scheme="paper")
    assert sp.status == "completed", sp.reason
    assert sp.scheme == "paper"
    gaps = {name: _rel(getattr(sp, name), planar[name]) for name in ("q", "qd", "phi", "phid")}
    print(strategy, {k: f"{v:.2e}" for k, v in gaps.items()})
    for name, gap in gaps.items():
        assert gap < 1e-10, (name, gap)
    rk4 = _as_spatial(cfg, strategy)  # a different integrator: not the same numbers
    assert rk4.scheme == "rk4" and _rel(rk4.phi, sp.phi) > 1e-6
    if strategy == "pseudoinverse":
        import flexarm.spatial.run as spatial_run

        # refused before any row runs (the Python strategies' loop is RK4's)
        monkeypatch.setattr(spatial_run, "_rk4_python", lambda *a, **k: pytest.fail("it ran"))
        with pytest.raises(InvalidConfig, match="scheme 'paper' runs the compiled") as e:
            _as_spatial(cfg, "qp", scheme="paper")
        assert e.value.field == "scheme"
        with pytest.raises(InvalidConfig, match="scheme must be one of rk4, paper") as e:
            _as_spatial(cfg, strategy, scheme="adaptive")
        assert e.value.field == "scheme"


@pytest.mark.parametrize("scheme", ["rk4", "paper"])
@pytest.mark.parametrize("strategy", ["vibration_mobility", "task_priority"])
def test_a_five_joint_planar_arm_runs_as_the_planar_model(strategy, scheme):
    """examples/five_joint.toml (3 redundant joints: Case 3's eps2 acts, rank Q = 2, and
    ``task_priority`` runs), stiffening off, rk4 or the paper's scheme (whose velocity map
    ``qd_base + 3 dt / 2 q''`` Case 3 reads), 0.2 s of its 0.4 m line: the spatial run gives
    the planar one, q and q' to 1e-10 relative (measured: 1.1e-15 to 4.0e-15); the one mode
    stays at rounding in both (phi to 1e-18 m absolute)."""
    import tomllib

    d = tomllib.loads((ROOT / "examples" / "five_joint.toml").read_text())
    d = flexarm.apply_overrides(
        d,
        [
            "arm.stiffening=false",
            f'simulation.scheme="{scheme}"',
            "simulation.t_end=0.2",
            f'strategy.name="{strategy}"',
        ],
    )
    if strategy == "task_priority":
        d["strategy"] = {"name": strategy}
    cfg = flexarm.from_dict(d)
    planar = flexarm.run(cfg, outputs=())
    assert planar.status == "completed"
    goal = cfg.task.goal
    sp = simulate(
        from_planar(cfg),
        SpatialLine((*goal, 0.0), cfg.task.motion_duration, cfg.task.hold),
        strategy,
        dict(cfg.strategy.params),
        q0=cfg.initial.q,
        dt=cfg.simulation.dt,
        t_end=0.2,
        damping_ratio=cfg.arm.links[4].damping_ratio,
        scheme=scheme,
    )
    assert sp.status == "completed"
    gaps = {k: _rel(getattr(sp, k), planar[k]) for k in ("q", "qd")}
    # one mode, 3 free directions: both runs keep the mode at rounding (|phi| ~ 3e-21 m,
    # |phi'| ~ 4e-19 m/s), so phi is compared absolutely
    worst = {k: float(np.max(np.abs(getattr(sp, k) - planar[k]))) for k in ("phi", "phid")}
    print(strategy, {k: f"{v:.2e}" for k, v in {**gaps, **worst}.items()})
    for name, gap in gaps.items():
        assert gap < 1e-10, (name, gap)
    assert worst["phi"] < 1e-18 and worst["phid"] < 1e-16, worst


def test_a_planned_self_motion_runs_as_the_planar_model():
    """``planned`` with a spline of six coefficients (up to 4 rad/s^2) over the 0.3 s motion
    and the planar arm's null direction at the start as its basis: the spatial run of
    ``from_planar`` gives the planar ``rk4`` run to 1e-10 (measured: a few 1e-15), and the
    self-motion is there (the joints differ from the pseudo-inverse's by more than 1e-3 rad)."""
    from flexarm.config import to_dict
    from flexarm.kinematics import jacobian
    from flexarm.strategies.planned import null_basis

    cfg0 = _planar_config("pseudoinverse")
    J = jacobian(flexarm.build(cfg0.arm).model, np.asarray(cfg0.initial.q, dtype=float))
    params = {"coefficients": [0.0, 2.0, -4.0, 3.0, 1.0, 0.0], "horizon": 0.3,
              "basis": [float(v) for v in null_basis(J).ravel()]}  # fmt: skip
    d = to_dict(cfg0)
    d["strategy"] = {"name": "planned", **params}
    cfg = flexarm.from_dict(d)
    planar = flexarm.run(cfg, outputs=())
    base = flexarm.run(cfg0, outputs=())
    assert planar.status == "completed"
    assert np.max(np.abs(planar["q"] - base["q"])) > 1e-3
    sp = _as_spatial(cfg, "planned", params)
    assert sp.status == "completed", sp.reason
    for name in ("q", "qd", "phi", "phid"):
        assert _rel(getattr(sp, name), planar[name]) < 1e-10, name
    assert np.max(sp.err_nominal) < 1e-9


def test_plan_feedback_runs_as_the_planar_model():
    """``plan_feedback`` (a Python strategy) with the ``planned`` test's plan and references
    that are not its own run (the pseudo-inverse's rates and deflections, a terminal manifold
    from 0.1 s), so that every term of its feedback acts, over the motion and 50 ms of its
    settling after it: the spatial run of ``from_planar`` gives the planar ``rk4`` run to
    1e-10, the feedback's share of eps1 included."""
    from flexarm.config import to_dict
    from flexarm.kinematics import jacobian
    from flexarm.strategies.planned import null_basis
    from flexarm.studies.optimal import terminal_reference

    cfg0 = _planar_config("pseudoinverse", t_end=0.35)
    base = flexarm.run(cfg0, outputs=())
    J = jacobian(flexarm.build(cfg0.arm).model, np.asarray(cfg0.initial.q, dtype=float))
    rows = {k: [float(v) for v in np.asarray(base[k]).ravel()] for k in ("qd", "phi", "phid")}
    params = {"coefficients": [0.0, 2.0, -4.0, 3.0, 1.0, 0.0], "horizon": 0.3,
              "basis": [float(v) for v in null_basis(J).ravel()], "xi_fb": 3.0, "k_fb": 1.0,
              "ref_dt": cfg0.simulation.dt, "ref_dd": rows["phid"], "ref_qd": rows["qd"],
              "ref_d": rows["phi"], "tm_lead": 0.2, "tm_ramp": 0.05, "settle": 0.5}  # fmt: skip
    d = to_dict(cfg0)
    d["strategy"] = {"name": "plan_feedback", **params}
    params["ref_tm"] = list(terminal_reference(flexarm.from_dict(d)))
    d["strategy"] = {"name": "plan_feedback", **params}
    cfg = flexarm.from_dict(d)
    planar = flexarm.run(cfg, outputs=())
    assert planar.status == "completed"
    assert np.max(planar["feedback_norm"]) > 1.0  # the feedback acts [rad/s^2]
    sp = _as_spatial(cfg, "plan_feedback", params, t_end=0.35)
    assert sp.status == "completed", sp.reason
    gaps = {name: _rel(getattr(sp, name), planar[name]) for name in ("q", "qd", "phi", "phid")}
    print({k: f"{v:.2e}" for k, v in gaps.items()}, f"{np.max(planar['feedback_norm']):.3g}")
    for name, gap in gaps.items():
        assert gap < 1e-10, (name, gap)
    assert _rel(sp.diagnostics["feedback_norm"], planar["feedback_norm"]) < 1e-8


def test_planned_takes_the_task_null_space_at_the_start(seven):
    """On the 7-DoF arm ``planned`` without a basis takes the null space of the task's
    Jacobian at ``q0``: four directions for a 3-D position task, one for a 6-D pose (the
    coefficients are counted against them); with no coefficients it is the pseudo-inverse,
    bit for bit; ``task_jacobian``'s ``J_w`` rows are the derivative of the tip frame's turn."""
    from flexarm.spatial.chain import log_rotation
    from flexarm.spatial.dynamics import tip_rotation
    from flexarm.spatial.run import check_strategy, task_jacobian

    x0 = nominal(seven, Q0, np.zeros(7))[0]
    line = SpatialLine(x0 + STEP, MOTION, HOLD)
    a = simulate(seven, line, "pseudoinverse", q0=Q0, t_end=0.1)
    b = simulate(seven, line, "planned", q0=Q0, t_end=0.1)
    for name in ("q", "qd", "phi", "phid", "tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    check_strategy(seven, "planned", {"coefficients": [0.1] * 20, "horizon": 1.0}, q0=Q0)
    with pytest.raises(InvalidConfig, match="the basis has 4 self-motion directions"):
        check_strategy(seven, "planned", {"coefficients": [0.1] * 6, "horizon": 1.0}, q0=Q0)
    check_strategy(seven, "planned", {"coefficients": [0.1] * 6, "horizon": 1.0}, True, Q0)
    J6 = task_jacobian(seven, Q0, pose=True)
    assert J6.shape == (6, 7)
    np.testing.assert_array_equal(J6[:3], nominal(seven, Q0, np.zeros(7))[1])
    R0 = tip_rotation(seven, np.concatenate([Q0, np.zeros(2)]))
    h = 1e-6
    for i in range(7):
        e = np.zeros(9)
        e[:7] = Q0
        e[i] += h
        w = log_rotation(tip_rotation(seven, e) @ R0.T) / h
        np.testing.assert_allclose(w, J6[3:, i], rtol=0, atol=1e-5)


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
    """The first 0.15 s of the 0.21 m line: the nominal tip is on the path to 1e-6 m, and
    ``vibration`` keeps the undeflected arm undeflected (its two modes are never excited)."""
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    r = simulate(seven, SpatialLine(x0 + STEP, MOTION, HOLD), strategy, q0=Q0, t_end=0.15)
    assert r.status == "completed", r.reason
    assert np.max(r.err_nominal) < 1e-6
    assert np.all(np.isfinite(r.x_actual))
    if strategy == "vibration":
        assert np.max(r.deflection) < 1e-9


def _runs(arm, cases):
    x0 = nominal(arm, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    return {name: simulate(arm, task, strat, params, q0=Q0) for name, (strat, params) in cases}


def _show(runs, capsys):
    with capsys.disabled():
        for name, r in runs.items():
            s = r.summary()
            print(f"\n{name:28s} {r.status:9s} max defl {s['max_deflection']:.3e} m, residual "
                  f"{s['residual_deflection']:.3e} m, peak |qd| {s['peak_joint_speed']:.3f}, "
                  f"final |qd| {s['final_joint_speed']:.3f} rad/s, max err "
                  f"{s['max_tracking_error']:.1e} m {r.reason}")  # fmt: skip


@pytest.mark.slow
def test_the_seven_dof_arm_residual_vibration(seven, capsys):
    """The whole line (1 s, then 0.4 s at rest), link3 flexible: every strategy runs to the
    end with the nominal tip on the path.  ``vibration`` (Case 2) cancels the modal force of
    the two modes at every step with 4 redundant joints, so the arm that starts undeflected
    stays so: its tip deflection stays at rounding (measured 0.0 m) against the
    pseudo-inverse's 2.7e-5 m peak and 2.2e-6 m residual (the margin asserted is 1000x); its
    price is the self-motion: peak joint speed 1.70 against 0.53 rad/s, and 0.09 rad/s still
    at the end.  ``vibration_mobility`` (Case 3: the same modal control, then the smallest
    next joint velocity in the 2 free directions) gives the same numbers to 1 %."""
    runs = _runs(
        seven,
        [
            ("pseudoinverse", ("pseudoinverse", {})),
            ("vibration", ("vibration", {})),
            ("vibration_mobility", ("vibration_mobility", {})),
        ],
    )
    _show(runs, capsys)
    for name, r in runs.items():
        assert r.status == "completed", (name, r.reason)
        assert np.max(r.err_nominal) < 1e-6, name
    pinv = runs["pseudoinverse"].summary()["residual_deflection"]
    assert pinv > 1e-7  # the pseudo-inverse leaves the links ringing
    for name in ("vibration", "vibration_mobility"):
        assert runs[name].summary()["residual_deflection"] < 1e-3 * pinv, name


@pytest.mark.slow
def test_the_seven_dof_arm_with_both_tubes_flexible(seven2, capsys):
    """Both tubes flexible (4 modes, 4 redundant joints): Case 2 must cancel all four modal
    forces with the four free directions through a near-singular A (smallest singular value
    3.7e-4 at Q0): its self-motion diverges (joint 7 beyond 3600 deg/s at 0.26 s).
    ``task_priority`` (damped first level) runs to the end on the path; measured: peak
    deflection 1.5e-5 m against the pseudo-inverse's 3.0e-5 m, about the same residual
    (2.30e-6 against 2.39e-6 m) and 0.75 rad/s of self-motion left at the end: not asserted."""
    runs = _runs(
        seven2,
        [
            ("pseudoinverse", ("pseudoinverse", {})),
            ("vibration", ("vibration", {})),
            ("task_priority", ("task_priority", {})),
        ],
    )
    _show(runs, capsys)
    assert runs["vibration"].status == "diverged"
    for name in ("pseudoinverse", "task_priority"):
        assert runs[name].status == "completed", (name, runs[name].reason)
        assert np.max(runs[name].err_nominal) < 1e-6, name


def test_the_recorded_accelerations_and_torques_satisfy_eq_4(seven):
    """At every row of a short run (the line, and waypoints), ``[tau; 0]`` is
    ``M psi'' + h - g + K psi`` (eq. (4)), the bias taken by ``flexarm.spatial.dynamics.bias``:
    eq. (8) is solved and eq. (10)'s torques hold the flexible arm on the motion."""
    from flexarm.spatial import dynamics as sd

    x0 = nominal(seven, Q0, np.zeros(7))[0]
    for task in (
        SpatialLine(x0 + STEP, MOTION, HOLD),
        SpatialWaypoints([x0 + (0.003, 0.0, 0.0), x0 + (0.003, 0.003, -0.003)], [0.025, 0.025]),
    ):
        r = simulate(seven, task, "vibration", q0=Q0, t_end=0.05)
        # open loop, RK4's truncation error drifts the nominal tip (the waypoints' 25 ms
        # segments accelerate at up to 28 m/s^2): measured 3.8e-14 m and 1.8e-8 m
        assert r.status == "completed" and np.max(r.err_nominal) < 1e-6
        for i in (0, 17, 33, 50):
            psi = np.concatenate((r.q[i], r.phi[i]))
            psid = np.concatenate((r.qd[i], r.phid[i]))
            psidd = np.concatenate((r.qdd[i], r.phidd[i]))
            lhs = sd.mass_matrix(seven, psi) @ psidd + sd.bias(seven, psi, psid)
            scale = max(1.0, float(np.max(np.abs(r.tau[i]))))
            assert np.max(np.abs(lhs[:7] - r.tau[i])) < 1e-10 * scale
            assert np.max(np.abs(lhs[7:])) < 1e-10 * scale
    # one evaluation at a recorded state gives the recorded accelerations
    from flexarm.spatial.run import evaluate

    i = 33
    qdd, ddd, xdd = evaluate(seven, task, r.q[i], r.qd[i], r.phi[i], r.phid[i], r.time[i],
                             "vibration", q0=Q0)  # fmt: skip
    assert np.allclose(qdd, r.qdd[i], rtol=1e-9, atol=1e-9)
    assert np.allclose(ddd, r.phidd[i], rtol=1e-9, atol=1e-12)
    assert np.allclose(xdd, r.xdd_c[i], rtol=1e-9, atol=1e-9)
    # the waypoints' nominal tip stops at the first point at t = 0.025 s
    assert np.allclose(r.x_nominal[25], x0 + (0.003, 0.0, 0.0), atol=1e-6)
    assert np.allclose(r.x_desired[25], x0 + (0.003, 0.0, 0.0), atol=1e-15)


@pytest.mark.slow
def test_the_seven_dof_arm_with_all_its_modes(capsys):
    """All the URDF's modes (2 + 2 bending and 1 torsion a tube: 28 Hz to 1.5 kHz) at
    dt = 0.25 ms, the first 0.1 s of the line: both strategies run on the path.  Measured:
    peak deflection 2.9e-5 m (pseudo-inverse) and 4.9e-6 m (vibration: 10 modes, 4 free
    directions, the least-squares A^+ b); printed, not asserted."""
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    arm = import_spatial_urdf(SEVEN, flexible={"link3": None, "link5": None}, gravity=(0, 0, 0))
    assert arm.n_f == 10
    x0 = nominal(arm, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    runs = {
        name: simulate(arm, task, name, q0=Q0, dt=2.5e-4, t_end=0.1)
        for name in ("pseudoinverse", "vibration")
    }
    _show(runs, capsys)
    for name, r in runs.items():
        assert r.status == "completed", (name, r.reason)
        assert np.max(r.err_nominal) < 1e-6, name


# --------------------------------------------------------------------------- (d) bad input
def test_bad_input_is_refused_with_the_field_named(seven):
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, 1.0)
    cases = [
        (lambda: simulate(seven, task, q0=np.zeros(6)), "q0"),
        (lambda: simulate(seven, task, q0=[math.nan] * 7), "q0[0]"),
        (lambda: simulate(seven, SpatialLine((5.0, 0.0, 1.0), 1.0), q0=Q0), "task.goal"),
        (
            lambda: simulate(seven, task, "qp", q0=Q0, limits=JointLimits(qd=(1.0,) * 6)),
            "limits.qd",
        ),
        (lambda: simulate(seven, task, "qp", q0=Q0, limits={"qd": 1.0}), "limits"),
        (lambda: simulate(seven, task, q0=Q0, dt=0.0), "dt"),
        (lambda: simulate(seven, task, q0=Q0, t_end=math.nan), "t_end"),
        (lambda: simulate(seven, task, q0=Q0, kp=-1.0), "kp"),
        (lambda: simulate(seven, task, q0=Q0, damping_ratio=-0.1), "damping_ratio"),
        (lambda: simulate(seven, task, q0=Q0, C=np.eye(3)), "C"),
        (lambda: simulate(seven, task, q0=Q0, qd0=np.ones(7)), "qd0"),
        (lambda: simulate(seven, task, "no_such", q0=Q0), "strategy.name"),
        (lambda: SpatialLine((1.0, 2.0), 1.0), "task.goal"),
        (lambda: SpatialLine((1.0, math.inf, 0.0), 1.0), "task.goal[1]"),
        (lambda: SpatialLine((1.0, 2.0, 0.0), -1.0), "task.duration"),
        (lambda: SpatialWaypoints([(0, 0, 1.0)], [1.0, 2.0]), "task.durations"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidConfig) as err:
            call()
        assert err.value.field == field, (field, str(err.value))
    with pytest.raises(InvalidConfig, match="unreachable"):
        simulate(seven, SpatialLine((5.0, 0.0, 1.0), 1.0), q0=Q0)


def test_every_registered_strategy_runs_on_a_spatial_arm_and_a_new_one_is_refused(
    seven, monkeypatch
):
    """Every strategy flexarm registers runs on a spatial arm, compiled but ``qp`` and
    ``plan_feedback`` (Python, between the compiled halves of the evaluation); a strategy
    registered later, which may read the planar chain, is refused by name with the field."""
    from dataclasses import dataclass

    from flexarm.strategies import available
    from flexarm.strategies import base as strategies_base
    from flexarm.strategies.base import SelfMotion, StepContext, Strategy

    assert set(available()) == set(SPATIAL_STRATEGIES)
    for name in SPATIAL_STRATEGIES:
        python = available()[name].kernel is None
        assert python == (name in ("qp", "plan_feedback")), name

    @dataclass(frozen=True)
    class Mine(Strategy):
        name = "mine"

        def self_motion(self, step: StepContext) -> SelfMotion:
            return SelfMotion(np.zeros_like(step.q), {})

    monkeypatch.setitem(strategies_base._REGISTRY, "mine", Mine)
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    with pytest.raises(InvalidConfig, match="strategy 'mine' is planar only") as err:
        simulate(seven, SpatialLine(x0 + STEP, MOTION), "mine", q0=Q0)
    assert err.value.field == "strategy.name"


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
    done: list[float] = []
    r = simulate(
        seven, SpatialLine(x0 + STEP, MOTION), "pseudoinverse", q0=Q0, t_end=0.02,
        progress=done.append,
    )  # fmt: skip
    assert done and done[-1] == 1.0 and done == sorted(done)
    traj = spatial_trajectory(r, 500.0)
    assert traj.positions.shape == (11, 7) and traj.joint_names[0] == "joint1"
    assert np.array_equal(traj.effort, r.tau[::2])
    path = traj.save(tmp_path / "spatial.csv")
    from flexarm.studies.trajectory import read

    back = read(path)
    assert np.allclose(back.positions, traj.positions, rtol=1e-12, atol=1e-15)
    with pytest.raises(InvalidConfig):
        spatial_trajectory(r, 300.0)


@pytest.mark.slow
def test_the_spatial_example_runs_from_another_directory(tmp_path):
    """examples/spatial/seven_dof.py prints both summaries and writes its CSV where told."""
    import os
    import subprocess
    import sys

    script = ROOT / "examples" / "spatial" / "seven_dof.py"
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "out")],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert out.returncode == 0, out.stderr
    assert "residual_deflection" in out.stdout
    assert (tmp_path / "out" / "seven_dof_vibration.csv").is_file()


# ------------------------------------------------------------------ the command line
def test_the_verdict_compares_each_residual_with_the_first_completed_run():
    """``flexarm.spatial.compare.verdict_lines``: a run that stopped is no reference and has no
    residual; each other run's residual is a ratio to the reference's (within 10 % of it, a
    percentage), or says none is left."""
    import math

    from flexarm.spatial.compare import reference, verdict_lines

    def sm(status, res, **extra):
        return {"status": status, "residual_deflection": res, "peak_joint_speed": math.radians(50),
                "peak_torque": 3.0, "max_tracking_error": 1e-12, **extra}  # fmt: skip

    summaries = {
        "vibration": sm("diverged", math.nan),
        "pseudoinverse": sm("completed", 2e-6),
        "weighted": sm("completed", 1e-6),
        "zvd_shaper": sm("completed", 4e-6),
        "damped_vibration": sm("completed", 2e-6),
        "task_priority": sm("completed", 0.0, max_orientation_error=math.radians(0.5)),
        "qp": sm("completed", 1.999e-6),  # within 10 %: a percentage, never "1x lower"
        "planned": sm("completed", 2.1e-6),
    }
    reasons = {"vibration": "joint 7 beyond 3600 deg/s at 0.26 s"}
    assert reference(summaries) == "pseudoinverse"
    lines = dict(zip(summaries, verdict_lines(summaries, reasons), strict=True))
    assert lines["vibration"].startswith(
        "vibration: diverged, joint 7 beyond 3600 deg/s at 0.26 s, no residual vibration, peak "
        "joint speed 50 deg/s"
    )
    assert "residual tip vibration 0.002 mm, peak" in lines["pseudoinverse"]
    assert "0.001 mm (2x lower than pseudoinverse)" in lines["weighted"]
    assert "0.004 mm (2x higher than pseudoinverse)" in lines["zvd_shaper"]
    assert "(as pseudoinverse)" in lines["damped_vibration"]
    assert "(0.05 % lower than pseudoinverse)" in lines["qp"]
    assert "(5 % higher than pseudoinverse)" in lines["planned"]
    assert "0 mm (none: pseudoinverse leaves 0.002 mm)" in lines["task_priority"]
    assert lines["task_priority"].endswith("orientation error 0.5 deg")
    everyone_stopped = {"a": sm("diverged", math.nan), "b": sm("limit", math.nan)}
    assert reference(everyone_stopped) == "a"


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ([], "strategy 'vibration' needs at least one flexible link"),  # the second default
        (["--flexible", "link3:1", "--rate", "333"], "rate_hz must divide the run's sample rate"),
        (["--flexible", "link3:1", "--strategy", "pseudoinverse", "--strategy", "weigthed"],
         "'weigthed' is not a strategy (did you mean 'weighted'?)"),
        (["--strategy", "optimal"], "strategy 'optimal' plans against the beams' vibration"),
        (["--flexible", "link3:1", "--strategy", "optimal", "--knots", "3"],
         "--knots must be"),
        (["--flexible", "link3:1", "--strategy", "optimal", "--peak-speed", "-5"],
         "--peak-speed must be"),
        (["--flexible", "link3:1", "--strategy", "optimal", "--max-residual", "0"],
         "--max-residual must be"),
        (["--flexible", "link3:1", "--scheme", "euler"], "--scheme must be"),
        (["--flexible", "link3:1", "--scheme", "paper", "--strategy", "qp"],
         "scheme 'paper' runs the compiled strategies; qp (Python) runs with scheme 'rk4'"),
        (["--flexible", "link3:1", "--scheme", "paper", "--strategy", "optimal"],
         "--scheme 'paper': the planner ('optimal') runs rk4"),
    ],
)  # fmt: skip
def test_spatial_run_checks_every_strategy_and_the_rate_before_the_first_run(
    tmp_path, monkeypatch, extra, needle
):
    """A strategy that cannot run on the arm, or a trajectory rate that does not divide the
    run's, is an input error before any run starts (nothing simulated, nothing written)."""
    from typer.testing import CliRunner

    import flexarm.spatial.run as spatial_run
    from flexarm.cli import app

    pytest.importorskip("yourdfpy")
    runs = []
    monkeypatch.setattr(spatial_run, "simulate", lambda *a, **k: runs.append(a))
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["spatial-run", str(SEVEN), *extra, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert needle in " ".join(res.output.split())
    assert runs == [] and not out.exists()


@pytest.mark.slow
def test_spatial_run_command_moves_the_urdf_arm_and_writes_its_trajectories(tmp_path):
    """`flexarm spatial-run`: URDF in, a 3-D line with Case 1, Case 2, ``qp`` (the URDF's
    limits) and ``zvd_shaper``, summaries, trajectories and figures out; the verdict line
    compares the residual vibration; bad input is an error."""
    import json

    from typer.testing import CliRunner

    from flexarm.cli import app
    from flexarm.studies.trajectory import read

    pytest.importorskip("yourdfpy")
    urdf = Path(__file__).resolve().parents[1] / "examples" / "seven_dof.urdf"
    out = tmp_path / "o"
    args = ["spatial-run", str(urdf), "--flexible", "link3:1", "--q0-deg",
            "0,34.4,0,-68.8,0,45.8,0", "--move", "0.05,0.03,-0.03", "--duration", "0.2",
            "--hold", "0.05", "--gravity", "0,0,0", "--rate", "200", "--strategy",
            "pseudoinverse", "--strategy", "vibration", "--strategy", "qp", "--strategy",
            "zvd_shaper", "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "pseudoinverse: completed" in res.output and "vibration: completed" in res.output
    assert "qp: completed" in res.output and "zvd_shaper: completed" in res.output
    qp = json.loads((out / "seven_dof-qp.json").read_text())
    assert qp["max_tracking_error"] < 1e-9 and qp["peak_joint_speed"] <= 1.71  # the URDF's
    zvd = read(out / "seven_dof-zvd_shaper-trajectory.csv")
    assert zvd.time[-1] > 0.25 + 0.02  # the shaper's delay: one period of the 33 Hz mode
    case1 = json.loads((out / "seven_dof-pseudoinverse.json").read_text())
    case2 = json.loads((out / "seven_dof-vibration.json").read_text())
    assert case1["max_tracking_error"] < 1e-9 and case2["max_tracking_error"] < 1e-9
    assert case2["residual_deflection"] < case1["residual_deflection"]
    traj = read(out / "seven_dof-vibration-trajectory.csv")
    assert traj.joint_names == tuple(f"joint{i}" for i in range(1, 8))  # the URDF's names
    assert traj.time.shape[0] == 51  # 0.25 s at 200 Hz
    assert (out / "figures" / "seven_dof-vibration-snapshots.png").stat().st_size > 10_000
    bad = CliRunner().invoke(app, [*args[:2], "--move", "0.1,0.1", "--out", str(out)])
    assert bad.exit_code == 2 and "--move needs three finite numbers" in bad.output


@pytest.mark.slow
def test_spatial_run_command_turns_the_tip_frame(tmp_path):
    """`flexarm spatial-run --turn-deg`: a pose task, its orientation error in the verdict
    line and the summary; a --turn-deg that is not three numbers is an input error."""
    import json

    from typer.testing import CliRunner

    from flexarm.cli import app

    pytest.importorskip("yourdfpy")
    out = tmp_path / "o"
    args = ["spatial-run", str(SEVEN), "--flexible", "link3:1", "--q0-deg",
            "0,34.4,0,-68.8,0,45.8,0", "--move", "0.05,0.03,-0.03", "--turn-deg", "0,10,20",
            "--duration", "0.2", "--hold", "0.05", "--gravity", "0,0,0", "--rate", "200",
            "--strategy", "pseudoinverse", "--no-figures", "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "orientation error" in res.output
    sm = json.loads((out / "seven_dof-pseudoinverse.json").read_text())
    assert sm["max_orientation_error"] < 1e-9 and sm["max_tracking_error"] < 1e-9
    bad = CliRunner().invoke(app, [*args[:-2], "--turn-deg", "0,10", "--out", str(out)])
    assert bad.exit_code == 2 and "--turn-deg needs three finite numbers" in bad.output


@pytest.mark.slow
def test_a_run_that_diverges_is_no_reference_for_the_verdict(tmp_path):
    """Under gravity with a 0.4 s line, Case 2 (`vibration`) runs away (joint 6 past 3600
    deg/s at 0.49 s): its line says so and gives no residual vibration, no trajectory is
    written for it, and the others are compared with the first run that completed."""
    from typer.testing import CliRunner

    from flexarm.cli import app

    pytest.importorskip("yourdfpy")
    urdf = Path(__file__).resolve().parents[1] / "examples" / "seven_dof.urdf"
    out = tmp_path / "o"
    args = ["spatial-run", str(urdf), "--flexible", "link3:1", "--q0-deg",
            "0,34.4,0,-68.8,0,45.8,0", "--move", "0.15,0.1,-0.1", "--duration", "0.4",
            "--hold", "0.4", "--rate", "500", "--strategy", "vibration", "--strategy",
            "pseudoinverse", "--strategy", "weighted", "--no-figures",
            "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "vibration: diverged, joint 6 speed" in text and "no residual vibration" in text
    assert "no trajectory written" in text
    assert "pseudoinverse: completed, residual tip vibration 0.146 mm, peak" in text
    assert "higher than pseudoinverse" in text or "lower than pseudoinverse" in text
    assert "than vibration" not in text
    assert not (out / "seven_dof-vibration-trajectory.csv").exists()
    assert (out / "seven_dof-vibration.nc").is_file()  # the run itself is kept


@pytest.mark.slow
def test_weighted_on_the_seven_dof_arm(seven, seven2, capsys):
    """``weighted`` with its defaults (tuned on the planar paper arm) completes on the path
    with one tube flexible and with both (where Case 2 diverges), and lowers the peak
    deflection by about 40 % against the pseudo-inverse; it does not lower the residual
    vibration here (measured 7.0e-6 and 7.7e-6 m against 2.2e-6 and 2.4e-6 m) and moves the
    joints 1.7x faster (docs/spatial-runs.md)."""
    for arm in (seven, seven2):
        runs = _runs(
            arm, [("pseudoinverse", ("pseudoinverse", {})), ("weighted", ("weighted", {}))]
        )
        _show(runs, capsys)
        pinv, wtd = (runs[k].summary() for k in ("pseudoinverse", "weighted"))
        assert runs["weighted"].status == "completed", runs["weighted"].reason
        assert wtd["max_tracking_error"] < 1e-6
        assert wtd["max_deflection"] < 0.7 * pinv["max_deflection"]


def test_an_arc_and_a_spline_in_3d(seven):
    """A quarter circle about a tilted axis and a spline through two points, each from the
    start tip: the nominal tip follows them (1e-6 m), the arc keeps its radius and its plane
    and ends where the rotation puts it, the spline passes its points at their times and ends
    at rest.  Bad input names its field."""
    from flexarm.spatial.chain import rotation
    from flexarm.spatial.tasks import SpatialArc, SpatialSpline

    x0 = nominal(seven, Q0, np.zeros(7))[0]
    axis = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    center = x0 + np.array([-0.08, 0.02, 0.0])
    r0 = x0 - center
    arc = SpatialArc(center, axis, math.pi / 2, 0.5, 0.1)
    r = simulate(seven, arc, "pseudoinverse", q0=Q0, dt=1e-3)
    assert r.status == "completed" and np.max(r.err_nominal) < 1e-6
    rel = r.x_desired - center
    along = rel @ axis
    radius = np.linalg.norm(rel - along[:, None] * axis, axis=1)
    r_axis = np.linalg.norm(r0 - (r0 @ axis) * axis)
    assert np.max(np.abs(radius - r_axis)) < 1e-9 and np.ptp(along) < 1e-9
    assert np.allclose(r.x_desired[-1], center + rotation(axis, math.pi / 2) @ r0, atol=1e-9)
    pts = np.array([x0 + [0.03, 0.02, 0.01], x0 + [0.05, -0.01, 0.03]])
    sp = simulate(seven, SpatialSpline(pts, [0.3, 0.6], 0.1), "pseudoinverse", q0=Q0, dt=1e-3)
    assert sp.status == "completed" and np.max(sp.err_nominal) < 1e-6
    for p, t in zip(pts, (0.3, 0.6), strict=True):
        k = int(round(t / 1e-3))
        assert np.allclose(sp.x_desired[k], p, atol=1e-9)
    assert np.max(np.abs(np.diff(sp.x_desired[-50:], axis=0))) < 1e-12  # held at rest
    cases = [
        (lambda: SpatialArc(center, (0, 0, 0), 1.0, 1.0), "task.axis"),
        (lambda: SpatialArc(center, axis, 0.0, 1.0), "task.angle"),
        (lambda: SpatialArc(center, axis, 1.0, -1.0), "task.duration"),
        (lambda: simulate(seven, SpatialArc(x0, axis, 1.0, 1.0), q0=Q0), "task.center"),
        (lambda: simulate(seven, SpatialArc(x0 + [5, 0, 0], axis, 1.0, 1.0), q0=Q0), "task.center"),
        (lambda: SpatialSpline(pts, [0.3, 0.2]), "task.times[1]"),
        (lambda: SpatialSpline(pts, [0.3]), "task.times"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidConfig) as err:
            call()
        assert err.value.field == field, (field, str(err.value))


def test_the_spatial_manipulability_gradient_is_the_derivative_of_w(seven):
    """Yoshikawa's w = sqrt(det(J J^T)) of the 7-DoF arm's 3 x 7 J and its analytic gradient
    (dJ_j / dq_k = u_min(j,k) x J_max(j,k)) against central differences of w, at random
    configurations; the planar rule is its special case (u = e_z)."""
    from flexarm.spatial.dynamics import forward_kinematics
    from flexarm.strategies.gradient import (
        manipulability_gradient_into,
        spatial_manipulability_gradient_into,
    )

    def w_of(q: np.ndarray) -> float:
        J = nominal(seven, q, np.zeros(7))[1]
        return math.sqrt(np.linalg.det(J @ J.T))

    rng = np.random.default_rng(7)
    for _ in range(5):
        q = Q0 + rng.uniform(-0.5, 0.5, 7)
        J = nominal(seven, q, np.zeros(7))[1]
        body = forward_kinematics(seven, np.concatenate((q, np.zeros(seven.n_f)))).body
        U = np.array([body[i, :3, :3] @ seven.axes[i] for i in range(7)]).T
        grad = np.zeros(7)
        w = spatial_manipulability_gradient_into(np.ascontiguousarray(J), U, grad)
        assert w == pytest.approx(w_of(q), rel=1e-12)
        h = 1e-6
        fd = np.array([(w_of(q + h * e) - w_of(q - h * e)) / (2 * h) for e in np.eye(7)])
        assert np.allclose(grad, fd, rtol=1e-6, atol=1e-8 * np.max(np.abs(fd)))
    # a planar chain's J (J[:, j] sums the links from j on) with a zero third row and the axes
    # e_z gives the planar rule's gradient
    Ez = np.tile([[0.0], [0.0], [1.0]], (1, 4))
    g2, g3 = np.zeros(4), np.zeros(4)
    L = np.array([1.0, 0.8, 0.6, 0.4])
    th = np.cumsum(rng.uniform(-1, 1, 4))
    Jc = np.array([[-np.sum(L[j:] * np.sin(th[j:])) for j in range(4)],
                   [np.sum(L[j:] * np.cos(th[j:])) for j in range(4)]])  # fmt: skip
    manipulability_gradient_into(Jc, g2)
    spatial_manipulability_gradient_into(np.vstack((Jc, np.zeros(4))), Ez, g3)
    assert np.allclose(g2, g3, rtol=1e-10, atol=1e-14)


@pytest.mark.slow
def test_the_input_shapers_on_the_seven_dof_arm(seven, capsys):
    """``zv_shaper`` and ``zvd_shaper`` on the 3-D line: the pseudo-inverse on the command
    shaped to the first mode of the arm locked at Q0 (33 Hz: the planar rule on the spatial
    model, :func:`flexarm.spatial.run.first_mode`).  The shaper's delay (half a period, and a
    whole one) moves the motion's end; the nominal tip follows the shaped path.  Measured: the
    residual tip deflection falls from the pseudo-inverse's 2.16e-6 m to 1.98e-7 m (ZV) and
    9.9e-8 m (ZVD), with the same peak joint speed (0.53 rad/s); asserted: below a fifth."""
    omega, zeta = first_mode(seven, Q0, strategy_model(seven).K, np.zeros((2, 2)))
    psi = np.concatenate([Q0, np.zeros(2)])
    Mff = mass_matrix(seven, psi)[7:, 7:]
    lam = np.linalg.eigvals(np.linalg.solve(Mff, strategy_model(seven).K))
    assert omega == pytest.approx(np.sqrt(np.min(lam.real)), rel=1e-12)
    assert zeta == 0.0
    runs = _runs(seven, [(n, (n, {})) for n in ("pseudoinverse", "zv_shaper", "zvd_shaper")])
    _show(runs, capsys)
    period = 2 * np.pi / omega
    for name, delay in (("pseudoinverse", 0.0), ("zv_shaper", period / 2), ("zvd_shaper", period)):
        r = runs[name]
        assert r.status == "completed", (name, r.reason)
        assert r.motion_end == pytest.approx(MOTION + delay, rel=1e-12), name
        assert abs(r.time[-1] - (MOTION + HOLD + delay)) <= 0.5e-3, name  # on the dt grid
        assert np.max(r.err_nominal) < 1e-6, name
    pinv = runs["pseudoinverse"].summary()["residual_deflection"]
    for name in ("zv_shaper", "zvd_shaper"):
        assert runs[name].summary()["residual_deflection"] < 0.2 * pinv, name
    from flexarm.spatial.urdf import import_spatial_urdf

    rigid = import_spatial_urdf(SEVEN, flexible={}, gravity=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidConfig, match="no flexible link"):
        first_mode(rigid, Q0, np.zeros((0, 0)), np.zeros((0, 0)))


def test_qp_is_weighted_where_no_limit_binds(seven):
    """At a moving, deflected state of the 7-DoF arm, ``qp`` (Python, its QP solved by
    qpsolvers) with the URDF's limits, none binding there, gives ``weighted``'s accelerations
    (the same objective, compiled, solved by its normal equations) to 1e-9."""
    from flexarm.spatial.run import evaluate
    from flexarm.spatial.urdf import joint_limits

    lim = joint_limits(SEVEN)
    assert lim.qd == (1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14)
    assert lim.tau[0] == 320.0 and lim.q_max[6] == 3.05
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    qd = np.array([0.1, -0.2, 0.3, 0.1, -0.1, 0.2, 0.05])
    d, dd = np.array([2e-5, -1e-5]), np.array([1e-3, 2e-3])
    ref = evaluate(seven, task, Q0, qd, d, dd, t=0.4, strategy="weighted", q0=Q0)
    got = evaluate(seven, task, Q0, qd, d, dd, t=0.4, strategy="qp", q0=Q0)
    assert np.max(np.abs(ref[0])) > 0.1
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(b))))


@pytest.mark.slow
def test_qp_keeps_a_joint_speed_bound_on_the_seven_dof_arm(seven, capsys):
    """The whole line with ``qp``: with the URDF's limits (none binds: its run is
    ``weighted``'s to 1e-8 rad) and with every joint's speed bound at 0.6 rad/s, where
    ``weighted`` peaks at 0.89 rad/s: the bound holds (0.6 less the margin), the tip stays on
    the path, no step is infeasible.  Measured: residual 7.0e-6 m unbounded, 7.7e-6 m bounded
    (the pseudo-inverse's 2.2e-6 m: weighted's planar defaults do not carry over, see
    ``test_weighted_on_the_seven_dof_arm``)."""
    from dataclasses import replace

    from flexarm.spatial.urdf import joint_limits

    lim = joint_limits(SEVEN)
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    w = simulate(seven, task, "weighted", q0=Q0)
    free = simulate(seven, task, "qp", q0=Q0, limits=lim)
    slow = simulate(seven, task, "qp", q0=Q0, limits=replace(lim, qd=(0.6,) * 7))
    _show({"weighted": w, "qp (URDF limits)": free, "qp (0.6 rad/s)": slow}, capsys)
    assert np.max(np.abs(free.q - w.q)) < 1e-8
    assert w.summary()["peak_joint_speed"] > 0.85
    for r in (free, slow):
        assert r.status == "completed", r.reason
        assert np.max(r.err_nominal) < 1e-9
        assert np.nanmax(r.diagnostics["qp_infeasible"]) == 0.0
    assert np.max(np.abs(slow.qd)) <= 0.6 * (1 + 1e-9)
    assert np.max(np.abs(slow.qd)) > 0.59  # the bound is what shapes the run


@pytest.mark.parametrize("rotation", [(0.0, 0.0, 0.0), (0.2, -0.3, 0.1)])
def test_the_seven_dof_arm_follows_a_pose(seven, rotation, tmp_path):
    """A ``SpatialPose`` (6 rows for 7 joints): the 0.21 m line while the tip frame holds its
    orientation or turns by 0.37 rad about a tilted axis.  The nominal tip follows the
    position to 1e-9 m and the orientation to 1e-9 rad (measured 1e-11: the recursion's J_w
    rows and J_w' q' integrate to the pose, an error in either would drift); the recorded
    nominal orientation is ``log(R(q) R(q0)^T)`` of the tip frame at the recorded joints
    (:func:`flexarm.spatial.dynamics.tip_rotation`, to 1e-12), and it ends at the rotation;
    the run saves and loads back with its orientation."""
    from flexarm.spatial.chain import log_rotation
    from flexarm.spatial.dynamics import tip_rotation
    from flexarm.spatial.replay import Source, load_run, save_run

    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialPose(x0 + STEP, rotation, MOTION, HOLD)
    for name in ("pseudoinverse", "weighted"):
        r = simulate(seven, task, name, q0=Q0)
        assert r.status == "completed", r.reason
        assert r.x_nominal.shape == (r.time.size, 3) and r.r_nominal.shape == (r.time.size, 3)
        assert np.max(r.err_nominal) < 1e-9
        assert np.max(r.err_orientation) < 1e-9
        np.testing.assert_allclose(r.r_desired[-1], rotation, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.r_nominal[-1], rotation, rtol=0, atol=1e-9)
        assert r.summary()["max_orientation_error"] == np.max(r.err_orientation)
    R0 = tip_rotation(seven, np.concatenate([Q0, np.zeros(2)]))
    for k in (0, 400, 1000, r.time.size - 1):
        R = tip_rotation(seven, np.concatenate([r.q[k], np.zeros(2)]))
        np.testing.assert_allclose(log_rotation(R @ R0.T), r.r_nominal[k], rtol=0, atol=1e-12)
    path = save_run(r, Source.read(SEVEN, FLEX, None, (0.0, 0.0, 0.0), 0.0), tmp_path / "p.nc")
    back = load_run(path)[1]
    for name in ("r_nominal", "r_desired", "alpha_c", "err_orientation"):
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))


def test_the_pose_feedback_is_the_orientation_error(seven):
    """``x''_c`` of a pose task with the feedback on, at a state off the task (t = 0.5 s):
    its angular rows gain ``kp log(R_d R(q)^T) + kd (omega_d - omega)`` with ``R_d =
    Rot(r_d) R(q0)`` and ``omega`` the tip frame's angular velocity, both computed here from
    :func:`~flexarm.spatial.dynamics.tip_rotation` (omega by a central difference along q'),
    to 1e-7 of the gain's term."""
    from flexarm.spatial.chain import log_rotation, rotation
    from flexarm.spatial.dynamics import tip_rotation
    from flexarm.spatial.run import evaluate
    from flexarm.tasks.compiled import min_jerk

    x0 = nominal(seven, Q0, np.zeros(7))[0]
    rot = np.array([0.0, 0.1, 0.4])
    task = SpatialPose(x0 + STEP, rot, MOTION, HOLD)
    q = Q0 + np.array([0.03, -0.02, 0.05, 0.01, -0.04, 0.02, 0.06])
    qd = np.array([0.1, -0.2, 0.3, 0.1, -0.1, 0.2, 0.05])
    base = evaluate(seven, task, q, qd, t=0.5, strategy="pseudoinverse", q0=Q0)[2]
    kp_ = evaluate(seven, task, q, qd, t=0.5, strategy="pseudoinverse", q0=Q0, kp=4.0)[2]
    kd_ = evaluate(seven, task, q, qd, t=0.5, strategy="pseudoinverse", q0=Q0, kd=2.0)[2]
    assert base.shape == (6,)

    def R_at(qq: np.ndarray) -> np.ndarray:
        return tip_rotation(seven, np.concatenate([qq, np.zeros(2)]))

    s, sd = min_jerk(0.5 / MOTION)[:2]
    r_d = s * rot
    ang = np.linalg.norm(r_d)
    Rd = rotation(r_d / ang, ang) @ R_at(Q0)
    e = log_rotation(Rd @ R_at(q).T)
    np.testing.assert_allclose(kp_[3:] - base[3:], 4.0 * e, rtol=1e-7, atol=1e-12)
    h = 1e-6
    omega = log_rotation(R_at(q + h * qd) @ R_at(q - h * qd).T) / (2 * h)
    omega_d = sd / MOTION * rot
    np.testing.assert_allclose(kd_[3:] - base[3:], 2.0 * (omega_d - omega), rtol=1e-7,
                               atol=1e-9)  # fmt: skip
    assert np.linalg.norm(e) > 0.01 and np.linalg.norm(omega) > 0.1  # the terms are there


def test_pose_tasks_refuse_what_they_cannot_run(seven):
    """The gradient strategies read the position Jacobian's manipulability; task_priority
    needs two redundant joints beyond the six rows; a turn of pi or more, or a rotation
    that is not three finite numbers, is refused naming the field."""
    x0 = nominal(seven, Q0, np.zeros(7))[0]
    task = SpatialPose(x0 + STEP, (0.0, 0.0, 0.3), MOTION)
    for name in ("manipulability_gradient", "switching"):
        with pytest.raises(InvalidConfig, match="position task only"):
            simulate(seven, task, name, q0=Q0)
    with pytest.raises(InvalidConfig, match="n_R - 6 >= 2 for the 6-D pose task"):
        simulate(seven, task, "task_priority", q0=Q0)
    for rot, field in (((0.0, 0.0, 3.2), "task.rotation"), ((0.0, math.nan, 0.0),
                                                            "task.rotation[1]")):  # fmt: skip
        with pytest.raises(InvalidConfig) as err:
            SpatialPose(x0 + STEP, rot, MOTION)
        assert err.value.field == field


def test_an_arm_with_a_prismatic_joint_runs(tmp_path):
    """The 7-DoF URDF with its fourth joint a slide (link3 flexible, one mode per plane) on
    the 0.21 m line from 5 cm out: the pseudo-inverse and the ZVD shaper complete on the path,
    the slide travelling 0.17 m; the shaper cuts the residual vibration (measured 6.7e-6 m to
    1.2e-6 m; Case 2 diverges on this arm at 0.6 s, docs/spatial-runs.md).  The gradient
    strategies, whose rule is for revolute joints, are refused."""
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    text = SEVEN.read_text().replace('<joint name="joint4" type="revolute">',
                                     '<joint name="joint4" type="prismatic">')  # fmt: skip
    path = tmp_path / "slide.urdf"
    path.write_text(text)
    arm = import_spatial_urdf(path, flexible=FLEX, gravity=(0.0, 0.0, 0.0))
    q0 = Q0.copy()
    q0[3] = 0.05  # 5 cm out on the slide
    x0 = nominal(arm, q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    runs = {name: simulate(arm, task, name, q0=q0) for name in ("pseudoinverse", "zvd_shaper")}
    for name, r in runs.items():
        assert r.status == "completed", (name, r.reason)
        assert np.max(r.err_nominal) < 1e-6, name
    assert np.ptp(runs["pseudoinverse"].q[:, 3]) > 0.1  # the slide moves
    pinv = runs["pseudoinverse"].summary()["residual_deflection"]
    assert runs["zvd_shaper"].summary()["residual_deflection"] < 0.5 * pinv
    # exported for a controller, the slide's columns are a length and a force
    traj = spatial_trajectory(runs["zvd_shaper"], 500, arm.joint_names, arm.prismatic)
    head = traj.save(tmp_path / "slide.csv").read_text().splitlines()[0]
    assert "joint4.position_m," in head and "joint4.effort_N" in head
    assert "joint3.position_rad," in head and "joint4.position_rad" not in head
    with pytest.raises(InvalidConfig, match="prismatic joint"):
        simulate(arm, task, "manipulability_gradient", q0=q0)


def test_switching_falls_back_to_the_gradient_where_case_2_diverges(seven, seven2, capsys):
    """With one tube flexible the coupling is high and ``switching`` is Case 2 (its tip stays
    undeflected, 0.0 m); with both, where Case 2 diverges at 0.26 s (A near-singular), it
    blends to the manipulability gradient and completes with the pseudo-inverse's residual
    (measured 2.67e-6 against 2.39e-6 m)."""
    one = _runs(seven, [("switching", ("switching", {}))])
    both = _runs(
        seven2, [("switching", ("switching", {})), ("gradient", ("manipulability_gradient", {}))]
    )
    _show({**one, **{f"{k} (both)": v for k, v in both.items()}}, capsys)
    assert one["switching"].status == "completed"
    assert one["switching"].summary()["max_deflection"] < 1e-12
    s = both["switching"]
    assert s.status == "completed" and np.max(s.err_nominal) < 1e-6
    assert np.nanmin(s.diagnostics["blend"]) == 0.0  # the gradient took over
    assert s.summary()["residual_deflection"] < 1.5 * 2.385e-6

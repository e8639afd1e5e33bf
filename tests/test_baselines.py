"""The baseline strategies: damped_vibration, task_priority, manipulability_gradient, switching.

Physics tests on the example arms (docs/strategies.md has the measured table).
"""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import flexarm
from flexarm.kinematics import jacobian, jacobian_dot_qd, manipulability
from flexarm.metrics import summarize
from flexarm.step import resolve, step_context
from flexarm.strategies import applicable_params, make
from flexarm.strategies.gradient import manipulability_gradient_into

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
BASELINES = ("damped_vibration", "task_priority", "manipulability_gradient", "switching")


def config_dict(name: str, strategy: str, params: dict[str, Any] | None = None, **sim: Any):
    """An example as a dict with its strategy swapped (applicable parameters kept)."""
    d = flexarm.to_dict(flexarm.load(EXAMPLES / name))
    old = {k: v for k, v in d["strategy"].items() if k != "name"}
    d["strategy"] = {"name": strategy, **applicable_params(strategy, old), **(params or {})}
    d["simulation"].update(sim)
    return copy.deepcopy(d)


def run(name: str, strategy: str, params: dict[str, Any] | None = None, **sim: Any):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        cfg = flexarm.from_dict(config_dict(name, strategy, params, **sim))
        return flexarm.run(cfg, outputs=("kinematics", "torques", "jacobian", "modal"))


def random_contexts(name: str, n: int = 5, seed: int = 3):
    """Step contexts at random states near the example's start (paper scheme's map, 1 ms)."""
    cfg = flexarm.load(EXAMPLES / name)
    model = flexarm.build(cfg).model
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.asarray(cfg.initial.q) + rng.normal(0.0, 0.2, model.n_q)
        qd = rng.normal(0.0, 0.5, model.n_q)
        phi = rng.normal(0.0, 1e-3, model.n_f)
        phid = rng.normal(0.0, 1e-2, model.n_f)
        xdd = rng.normal(0.0, 0.5, 2)
        yield model, step_context(model, 0.0, q, qd, phi, phid, xdd, qd - 0.01, 1.5e-3)


# --------------------------------------------------------------------------------------------
# every baseline: a real self-motion, invisible at the nominal end-effector
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("strategy", "arm"),
    [
        ("damped_vibration", "paper.toml"),
        ("damped_vibration", "four_link.toml"),
        ("task_priority", "five_joint.toml"),
        ("task_priority", "four_link.toml"),
        ("manipulability_gradient", "paper.toml"),
        ("manipulability_gradient", "five_joint.toml"),
        ("switching", "paper.toml"),
        ("switching", "four_link.toml"),
    ],
)
def test_self_motion_leaves_the_nominal_end_effector(strategy, arm):
    """J q'' + J' q' = x''_c to 1e-9 with the strategy's own eps1, and N eps1 is not zero."""
    st = make(strategy, {"null_damping": 0.0})
    for model, ctx in random_contexts(arm):
        cmd = resolve(st, ctx)
        eps1 = st.self_motion(ctx).eps1
        assert np.linalg.norm(ctx.N @ eps1) > 1e-3, strategy
        assert np.linalg.norm(cmd.qdd - ctx.qdd_p) > 1e-3  # the joint motion changes
        nominal = jacobian(model, ctx.q) @ cmd.qdd + jacobian_dot_qd(model, ctx.q, ctx.qd)
        xdd = ctx.J @ ctx.qdd_p + jacobian_dot_qd(model, ctx.q, ctx.qd)
        np.testing.assert_allclose(nominal, xdd, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------------------------
# manipulability_gradient
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("arm", ["paper.toml", "four_link.toml", "five_joint.toml"])
def test_manipulability_gradient_matches_central_differences(arm):
    """The analytic grad sqrt(det(J J^T)) equals central differences to 1e-6 relative."""
    cfg = flexarm.load(EXAMPLES / arm)
    model = flexarm.build(cfg).model
    rng = np.random.default_rng(7)
    h = 1e-6
    for _ in range(5):
        q = np.asarray(cfg.initial.q) + rng.normal(0.0, 0.5, model.n_q)
        grad = np.zeros(model.n_q)
        w = manipulability_gradient_into(jacobian(model, q), grad)
        assert w == pytest.approx(manipulability(jacobian(model, q)), rel=1e-12)
        fd = np.array(
            [
                manipulability(jacobian(model, q + h * e))
                - manipulability(jacobian(model, q - h * e))
                for e in np.eye(model.n_q)
            ]
        ) / (2 * h)
        assert np.max(np.abs(grad - fd)) <= 1e-6 * np.max(np.abs(fd))


def test_manipulability_gradient_raises_the_manipulability_on_the_paper_arm():
    """Over the paper's task the minimum and final manipulability exceed Case 1's."""
    g = run("paper.toml", "manipulability_gradient")
    p = run("paper.toml", "pseudoinverse")
    assert g.status == p.status == "completed"
    sg, sp = summarize(g)["mobility"], summarize(p)["mobility"]
    assert sg["min_manipulability_m2"] > sp["min_manipulability_m2"] + 0.05
    assert g.ds["manipulability"].values[-1] > p.ds["manipulability"].values[-1] + 0.05
    assert float(np.max(g.ds["grad_w_null"].values)) > 0.0


# --------------------------------------------------------------------------------------------
# damped_vibration
# --------------------------------------------------------------------------------------------
def test_damped_vibration_is_case_2_where_well_conditioned_and_bounded_where_not():
    """mu_max = 0: eps1 = A^+ b (Case 2); damped: |eps1| <= |b| / (2 mu) when mu > 0."""
    case2 = make("vibration", {"xi_c": 0.7})
    undamped = make("damped_vibration", {"mu_max": 0.0})
    big = make("damped_vibration", {"sigma0": 10.0, "mu_max": 0.05})  # always damped
    for _, ctx in random_contexts("paper.toml"):
        e2 = case2.self_motion(ctx).eps1
        np.testing.assert_allclose(undamped.self_motion(ctx).eps1, e2, rtol=1e-9, atol=1e-12)
        sm = big.self_motion(ctx)
        mu = sm.diagnostics["dls_mu"]
        assert 0.0 < mu <= 0.05
        # A eps1 = b's least-squares residual grows, |eps1| shrinks below Case 2's
        assert np.linalg.norm(sm.eps1) <= np.linalg.norm(e2) + 1e-12
        assert sm.diagnostics["residual"] >= case2.self_motion(ctx).diagnostics["residual"]


def test_damped_vibration_on_the_paper_arm_delays_the_blow_up_and_null_damping_stops_it():
    """What the baseline does where Case 2 diverges (documented in docs/strategies.md).

    Damping the gain does not stop Case 2's blow-up on the paper's task: the self-motion
    speed builds up while the coupling is still high; the run diverges later than Case 2.
    With null_damping = 0.5 s it completes, with less end-effector vibration than Case 1.
    """
    v = run("paper.toml", "vibration")
    d = run("paper.toml", "damped_vibration")
    assert v.status == d.status == "diverged"
    t_v, t_d = float(v.ds.attrs["stop_time"]), float(d.ds.attrs["stop_time"])
    assert t_d > t_v + 0.3
    assert float(np.nanmax(d.ds["dls_mu"].values)) > 0.0  # the damping did act
    dn = run("paper.toml", "damped_vibration", {"null_damping": 0.5})
    p = run("paper.toml", "pseudoinverse")
    assert dn.status == "completed"
    sdn, sp = summarize(dn)["vibration"], summarize(p)["vibration"]
    assert sdn["max_ee_deflection_m"] < 0.6 * sp["max_ee_deflection_m"]
    assert sdn["residual_vibration_m"] < 0.3 * sp["residual_vibration_m"]


# --------------------------------------------------------------------------------------------
# task_priority
# --------------------------------------------------------------------------------------------
def test_task_priority_undamped_is_case_3():
    """mu_max = 0 gives vibration_mobility's eps1 (the same two levels), rank Q = 2."""
    tp = make("task_priority", {"mu_max": 0.0, "xi_c": 0.5})
    c3 = make("vibration_mobility", {"xi_c": 0.5})
    for _, ctx in random_contexts("five_joint.toml"):
        a, b = tp.self_motion(ctx), c3.self_motion(ctx)
        np.testing.assert_allclose(a.eps1, b.eps1, rtol=1e-8, atol=1e-9)
        assert a.diagnostics["rank_Q"] == b.diagnostics["rank_Q"] == 2


def test_task_priority_on_the_five_joint_arm_meets_the_vibration_task_with_slower_joints():
    """As `vibration`: the task met (residual ~ 0, no end-effector vibration); joints slower."""
    tp = run("five_joint.toml", "task_priority")
    v = run("five_joint.toml", "vibration")
    p = run("five_joint.toml", "pseudoinverse")
    assert tp.status == v.status == "completed"
    assert float(np.nanmax(tp.ds["residual"].values)) < 1e-9
    assert float(np.nanmax(tp.ds["rank_Q"].values)) == 2
    stp, sv, sp = summarize(tp), summarize(v), summarize(p)
    ee_p = sp["vibration"]["max_ee_deflection_m"]
    assert stp["vibration"]["max_ee_deflection_m"] <= 1e-3 * ee_p
    assert sv["vibration"]["max_ee_deflection_m"] <= 1e-3 * ee_p
    assert stp["mobility"]["peak_qd_rad_s"] < 0.95 * sv["mobility"]["peak_qd_rad_s"]
    assert stp["mobility"]["rms_qd_norm_rad_s"] < 0.97 * sv["mobility"]["rms_qd_norm_rad_s"]


# --------------------------------------------------------------------------------------------
# switching
# --------------------------------------------------------------------------------------------
def test_switching_blend_is_one_away_from_the_singularity_and_drops_near_q2_zero():
    """On the paper's Case 2 path: blend 1 at first, < 1 only where the coupling falls (q2 ~ 0).

    The run itself still diverges (later than Case 2): like damped_vibration, the blend
    cannot undo the self-motion speed Case 2 has built up before it acts (documented).
    """
    s = run("paper.toml", "switching")
    v = run("paper.toml", "vibration")
    t = s.time
    blend = s.ds["blend"].values
    q2 = np.degrees(s.ds["q"].values[:, 1])
    early = t < 1.7
    assert np.all(blend[early] == 1.0)
    # Case 2's path until the blend first acts
    k0 = int(np.argmax(blend < 1.0))
    assert blend[k0] < 1.0
    np.testing.assert_allclose(s.ds["q"].values[:k0], v.ds["q"].values[:k0], rtol=0, atol=1e-12)
    assert abs(q2[k0]) < 30.0
    assert float(np.min(blend)) < 0.5
    assert abs(q2[int(np.argmin(blend))]) < 30.0
    assert s.status == v.status == "diverged"
    assert float(s.ds.attrs["stop_time"]) > float(v.ds.attrs["stop_time"]) + 0.3


def test_switching_blends_smoothly():
    """Pure Case 2 above sigma0, pure gradient below sigma0 (1 - band), in between a blend."""
    case2 = make("vibration", {"xi_c": 0.7})
    grad = make("manipulability_gradient")
    for _, ctx in random_contexts("paper.toml", n=3):
        s_c = float(np.linalg.svd(ctx.A, compute_uv=False)[0])  # rank 1
        hi = make("switching", {"sigma0": 0.5 * s_c})
        lo = make("switching", {"sigma0": 4.0 * s_c, "band": 0.5})
        mid = make("switching", {"sigma0": 1.25 * s_c, "band": 0.4})  # x = 0.5
        np.testing.assert_allclose(
            hi.self_motion(ctx).eps1, case2.self_motion(ctx).eps1, rtol=1e-9, atol=1e-12
        )
        assert hi.self_motion(ctx).diagnostics["blend"] == 1.0
        np.testing.assert_allclose(
            lo.self_motion(ctx).eps1, grad.self_motion(ctx).eps1, rtol=1e-12, atol=1e-12
        )
        assert lo.self_motion(ctx).diagnostics["blend"] == 0.0
        assert mid.self_motion(ctx).diagnostics["blend"] == pytest.approx(0.5, abs=1e-9)


# --------------------------------------------------------------------------------------------
# parameters and arms
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("strategy", "params", "fragment"),
    [
        ("damped_vibration", {"sigma0": 0.0}, "strategy.sigma0 must be a finite number > 0"),
        ("damped_vibration", {"mu_max": -1.0}, "strategy.mu_max must be a finite number >= 0"),
        ("task_priority", {"horizon": 0.0}, "strategy.horizon must be a finite number > 0"),
        ("task_priority", {"q_tol": math.nan}, "strategy.q_tol must be a finite number"),
        ("manipulability_gradient", {"gain": 0.0}, "strategy.gain must be a finite number > 0"),
        ("manipulability_gradient", {"damping": -1}, "strategy.damping must be a finite"),
        ("switching", {"band": 1.5}, "strategy.band must be in (0, 1]"),
        ("switching", {"xi_c": [0.5]}, "strategy.xi_c has 1 entries but the arm has 2 modes"),
    ],
)
def test_bad_parameters_name_the_field(strategy, params, fragment):
    with pytest.raises(flexarm.InvalidConfig) as err:
        flexarm.run(flexarm.from_dict(config_dict("paper.toml", strategy, params)), outputs=())
    assert fragment in str(err.value)


def test_task_priority_needs_two_redundant_joints():
    with pytest.raises(flexarm.InvalidConfig) as err:
        flexarm.run(flexarm.from_dict(config_dict("paper.toml", "task_priority")), outputs=())
    assert "'task_priority' needs at least 2 redundant joints" in str(err.value)
    assert err.value.field == "strategy.name"


def rigid(d: dict[str, Any]) -> dict[str, Any]:
    """The config dict with its last (only flexible) link made rigid."""
    link = d["arm"]["links"][-1]
    link["flexible"] = False
    for key in ("modes", "damping_ratio", "mode_shape"):
        link.pop(key, None)
    return d


@pytest.mark.parametrize("strategy", ["damped_vibration", "task_priority", "switching"])
def test_vibration_baselines_need_a_flexible_link(strategy):
    d = rigid(config_dict("five_joint.toml", strategy))
    with pytest.raises(flexarm.InvalidConfig, match=f"'{strategy}' needs at least one flexible"):
        flexarm.run(flexarm.from_dict(d), outputs=())


def test_manipulability_gradient_runs_on_a_rigid_arm():
    d = rigid(config_dict("five_joint.toml", "manipulability_gradient", t_end=0.5))
    r = flexarm.run(flexarm.from_dict(d), outputs=())
    assert r.status == "completed"
    assert float(np.max(r.ds["eps1_norm"].values)) > 0.0

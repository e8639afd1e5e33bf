"""``weighted``: vibration down and joints slow, on the paper's arm and on two other arms."""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import flexarm
from flexarm.kinematics import jacobian, jacobian_dot_qd
from flexarm.metrics import summarize
from flexarm.step import resolve, step_context
from flexarm.strategies import applicable_params, make

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def config(name: str, strategy: str, **sim: Any) -> flexarm.Config:
    """An example with its strategy swapped (applicable parameters kept, as ``--strategy``)."""
    d = flexarm.to_dict(flexarm.load(EXAMPLES / name))
    params = {k: v for k, v in d["strategy"].items() if k != "name"}
    d["strategy"] = {"name": strategy, **applicable_params(strategy, params)}
    d["simulation"].update(sim)
    return flexarm.from_dict(copy.deepcopy(d))


def metrics(cfg: flexarm.Config) -> dict[str, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        r = flexarm.run(cfg, outputs=("kinematics", "torques"))
    s = summarize(r)
    t = r.time
    after = t >= float(r.ds.attrs["motion_end"]) + 1.0
    qd = np.abs(r.ds["qd"].values)
    return {
        "status": r.status,
        "residual": s["vibration"]["residual_vibration_m"],
        "max_ee": s["vibration"]["max_ee_deflection_m"],
        "rms_ee": s["vibration"]["rms_ee_deflection_m"],
        "peak_qd": s["mobility"]["peak_qd_rad_s"],
        "nominal": s["tracking"]["max_err_nominal_m"],
        "qd_rest": float(qd[after].max()) if after.any() else math.nan,
    }


@pytest.mark.parametrize("dt", [pytest.param(1e-4, marks=pytest.mark.slow), 1e-3, 5e-3])
def test_weighted_on_the_paper_arm(dt):
    """No blow-up, peak speed <= 1.5x Case 1's, residual < half of it, tracking within 10 %."""
    w = metrics(config("paper.toml", "weighted", dt=dt))
    p = metrics(config("paper.toml", "pseudoinverse", dt=dt))
    v = metrics(config("paper.toml", "vibration", dt=dt))
    assert v["status"] == "diverged"  # the printed method blows up on this task ...
    assert w["status"] == p["status"] == "completed"  # ... weighted runs the whole motion
    assert w["peak_qd"] <= 1.5 * p["peak_qd"]
    assert w["residual"] < 0.5 * p["residual"]
    assert abs(w["nominal"] - p["nominal"]) <= 0.1 * p["nominal"]
    assert w["qd_rest"] < math.radians(1.0) < p["qd_rest"]  # Case 1 drifts, weighted stops


@pytest.mark.parametrize("arm", ["four_link.toml", "five_joint.toml"])
def test_weighted_ends_with_the_joints_at_rest(arm):
    """One second after the task ends every joint is slower than 1 deg/s."""
    w = metrics(config(arm, "weighted"))
    assert w["status"] == "completed"
    assert w["qd_rest"] < math.radians(1.0)


def test_weighted_lowers_the_vibration_of_the_four_link_arm():
    w = metrics(config("four_link.toml", "weighted"))
    p = metrics(config("four_link.toml", "pseudoinverse"))
    assert w["max_ee"] < p["max_ee"] and w["rms_ee"] < p["rms_ee"]
    assert w["peak_qd"] <= 1.5 * p["peak_qd"]


def test_weighted_lowers_the_vibration_of_the_five_joint_arm():
    """The light speed weight during the motion (w_task) lowers it (measured: -1.0 %, -1.1 %)."""
    w = metrics(config("five_joint.toml", "weighted"))
    p = metrics(config("five_joint.toml", "pseudoinverse"))
    assert w["max_ee"] < p["max_ee"] and w["rms_ee"] < p["rms_ee"]


def test_weighted_self_motion_leaves_the_nominal_end_effector():
    """J q'' + J' q' = x''_c with weighted's own eps1 (J N eps1 = 0), and eps1 is not zero."""
    cfg = config("four_link.toml", "weighted")
    built = flexarm.build(cfg)
    model = built.model
    rng = np.random.default_rng(3)
    strategy = make("weighted", {"null_damping": 0.0})
    for _ in range(5):
        q = np.asarray(cfg.initial.q) + rng.normal(0.0, 0.2, model.n_q)
        qd = rng.normal(0.0, 0.5, model.n_q)
        phi = rng.normal(0.0, 1e-3, model.n_f)
        phid = rng.normal(0.0, 1e-2, model.n_f)
        xdd = rng.normal(0.0, 0.5, 2)
        ctx = step_context(model, 0.0, q, qd, phi, phid, xdd, qd, math.nan)
        cmd = resolve(strategy, ctx)
        eps1 = strategy.self_motion(ctx).eps1
        assert np.linalg.norm(ctx.N @ eps1) > 1e-3
        nominal = jacobian(model, q) @ cmd.qdd + jacobian_dot_qd(model, q, qd)
        np.testing.assert_allclose(nominal, xdd, atol=1e-9)


def test_weighted_terms_each_change_the_motion():
    """The speed term, the regularisation and the null-space damping each change q(t)."""
    base = flexarm.run(config("four_link.toml", "weighted", t_end=1.5), outputs=()).ds["q"].values
    for key, value in (("w", 1.0), ("lam", 0.2), ("null_damping", 0.0)):
        d = flexarm.to_dict(config("four_link.toml", "weighted", t_end=1.5))
        d["strategy"][key] = value
        q = flexarm.run(flexarm.from_dict(d), outputs=()).ds["q"].values
        assert float(np.max(np.abs(q - base))) > 1e-4, key


def test_w_task_alone_sets_the_motion_during_the_task():
    """Before motion_end only w_task acts: changing w leaves q(t) as it is, changing w_task not."""
    cfg = config("four_link.toml", "weighted", t_end=0.9)  # the motion ends at 1 s

    def q_with(**params: float) -> np.ndarray:
        d = flexarm.to_dict(cfg)
        d["strategy"].update(params)
        return flexarm.run(flexarm.from_dict(d), outputs=()).ds["q"].values

    base = q_with()
    assert float(np.max(np.abs(q_with(w=1.0) - base))) == 0.0
    assert float(np.max(np.abs(q_with(w_task=0.1) - base))) > 1e-3


@pytest.mark.parametrize(
    ("params", "fragment"),
    [
        ({"w": -1.0}, "strategy.w must be a finite number >= 0"),
        ({"w_task": -0.01}, "strategy.w_task must be a finite number >= 0"),
        ({"lam": 0.0}, "strategy.lam must be a finite number > 0"),
        ({"tau": math.nan}, "strategy.tau must be a finite number"),
        ({"null_damping": -0.1}, "strategy.null_damping must be a finite number >= 0"),
        ({"xi_c": [0.5]}, "strategy.xi_c has 1 entries but the arm has 2 modes"),
    ],
)
def test_bad_weighted_parameters_name_the_field(params, fragment):
    d = flexarm.to_dict(config("paper.toml", "weighted"))
    d["strategy"].update(params)
    with pytest.raises(flexarm.InvalidConfig) as err:
        flexarm.run(flexarm.from_dict(d), outputs=())
    assert fragment in str(err.value)

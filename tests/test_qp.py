"""``qp``: weighted's objective as a QP per step that keeps to the model file's joint limits."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import flexarm
from flexarm.config import loads, packaged_config
from flexarm.kinematics import jacobian, jacobian_dot_qd
from flexarm.spec import JointLimits
from flexarm.step import resolve, step_context
from flexarm.strategies import make
from flexarm.strategies.qp import _brake_bound, infeasibility_message

PAPER = packaged_config().read_text(encoding="utf-8").split("\n[limits]")[0]  # its motors off
STRATEGY = 'name = "vibration_mobility"\nxi_c = 0.7'

#: Speed and torque limits below the pseudo-inverse's peaks (24.6 deg/s and 11.5 N m at joint
#: 1), an acceleration limit, and a position limit 0.5 deg above joint 3's start (60 deg).
LIMITS = (
    "qd_deg_s = [20, 90, 90]\ntau_Nm = [9, 10, 1]\nqdd_deg_s2 = [90, 120, 120]\n"
    "q_max_deg = [180, 180, 60.5]"
)


def _cfg(strategy: str, limits: str = "", t_end: float = 4.0, scheme: str = "paper"):
    text = PAPER.replace(STRATEGY, f'name = "{strategy}"').replace(
        "t_end = 4.0", f"t_end = {t_end}"
    )
    text = text.replace('scheme = "paper"', f'scheme = "{scheme}"')
    return loads(text + ("\n[limits]\n" + limits if limits else ""))


def _run(cfg, outputs=("torques",)):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        return flexarm.run(cfg, outputs=outputs)


def _within(r, limits: JointLimits, rtol: float = 1e-6) -> dict[str, float]:
    """The largest excess of each limited quantity over its bound, relative to the bound."""
    v = limits.vectors(3)
    ds = r.ds
    q = ds["q"].values
    with np.errstate(invalid="ignore"), warnings.catch_warnings():  # unlimited: inf / inf
        warnings.simplefilter("ignore", RuntimeWarning)
        out = {
            "q_max": float(np.nanmax((q - v["q_max"]) / np.maximum(1.0, np.abs(v["q_max"])))),
            "q_min": float(np.nanmax((v["q_min"] - q) / np.maximum(1.0, np.abs(v["q_min"])))),
        }
    for key in ("qd", "qdd", "tau"):
        out[key] = float(np.max(np.abs(ds[key].values) / v[key] - 1.0))
    assert all(x <= rtol for x in out.values() if math.isfinite(x)), out
    return out


@pytest.fixture(scope="module")
def limited():
    """qp and the pseudo-inverse on the paper's arm under :data:`LIMITS`."""
    qp = _run(_cfg("qp", LIMITS), outputs=("torques", "kinematics"))
    return qp, _run(_cfg("pseudoinverse", LIMITS)), _cfg("qp", LIMITS)


@pytest.mark.slow
@pytest.mark.parametrize(
    "limits",
    [
        "",
        # limits twice the peaks weighted reaches: never active
        "qd_deg_s = [50, 125, 55]\nqdd_deg_s2 = [85, 165, 215]\ntau_Nm = [43, 15, 0.55]\n"
        "q_min_deg = [0, -170, 0]\nq_max_deg = [120, 0, 80]",
    ],
    ids=["no limits", "inactive limits"],
)
def test_qp_without_active_limits_is_weighted(limits):
    """The QP's objective is weighted's: the same motion to 1e-8 rad over the whole task."""
    q = _run(_cfg("qp", limits), outputs=())
    w = _run(_cfg("weighted"), outputs=())
    assert q.status == w.status == "completed"
    assert float(np.nanmax(q.ds["qp_infeasible"].values)) == 0.0
    np.testing.assert_allclose(q.ds["q"].values, w.ds["q"].values, rtol=0, atol=1e-8)
    assert float(np.max(np.abs(q.ds["q"].values[-1] - q.ds["q"].values[0]))) > 0.5  # it moved


@pytest.mark.slow
def test_qp_keeps_to_every_limit_where_the_pseudoinverse_does_not(limited):
    qp, pinv, cfg = limited
    assert qp.status == "completed", qp.ds.attrs["stop_reason"]
    assert pinv.status == "limit exceeded"
    assert float(np.nanmax(qp.ds["qp_infeasible"].values)) == 0.0
    excess = _within(qp, cfg.limits)
    # the speed, torque and position limits are reached (within 1e-5), so they were active
    for key in ("qd", "tau", "q_max"):
        assert excess[key] > -1e-5, (key, excess)
    # the end-effector task is kept: the nominal tip follows it as the pseudo-inverse's does
    free = _run(_cfg("pseudoinverse"), outputs=("kinematics",))
    err = float(np.nanmax(qp.ds["err_nominal"].values))
    assert err == pytest.approx(float(np.nanmax(free.ds["err_nominal"].values)), rel=0.05)


@pytest.mark.slow
def test_qp_brakes_before_a_position_limit_near_the_start(limited):
    """Joint 3 starts 0.5 deg below its upper limit and is driven towards it: qp stops it."""
    qp, _, _ = limited
    w = _run(_cfg("weighted", "q_max_deg = [180, 180, 60.5]"), outputs=())
    assert w.status == "limit exceeded" and "joint 3 position" in w.ds.attrs["stop_reason"]
    q3 = qp.ds["q"].values[:, 2]
    bound = math.radians(60.5)
    assert q3.max() <= bound * (1 + 1e-6)
    k = int(np.argmax(q3))
    assert q3[k] > bound - math.radians(0.01)  # it went up to the limit ...
    assert abs(qp.ds["qd"].values[k, 2]) < math.radians(0.05)  # ... and stopped there
    # without the braking distance (a braking deceleration so high that only the next sample
    # counts) the joint arrives at speed and cannot stop within the torque limit
    d = flexarm.to_dict(_cfg("qp", LIMITS, t_end=1.0))
    d["strategy"]["brake"] = 1000.0
    late = _run(flexarm.from_dict(d), outputs=())
    assert late.status == "limit exceeded"
    assert float(np.nanmax(late.ds["qp_infeasible"].values)) == 1.0


@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_brake_bound_keeps_the_joint_able_to_stop(dt):
    """With a_max, then braking at B, the paper scheme's joint never passes q_max."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        q_max = 1.0
        q = q_max - rng.uniform(0.0, 0.3)
        u = rng.uniform(-1.0, 2.0)  # (q_n - q_{n-1}) / dt
        B = rng.uniform(0.2, 5.0)
        a = _brake_bound(q + dt * u, dt * dt, u, dt, q_max, B)
        top = -math.inf
        steps = 0
        while steps < 100000:  # the scheme: u_+ = u + dt a, q_+ = q + dt u_+
            steps += 1
            u = u + dt * a
            q = q + dt * u
            top = max(top, q)
            if u <= 0.0:
                break
            a = -B
        assert top <= q_max + 1e-12, (steps, top)
        assert u <= 0.0


@pytest.mark.slow
def test_qp_keeps_the_limits_under_rk4():
    """The continuous scheme uses the horizon rows (critically damped position approach)."""
    cfg = _cfg("qp", LIMITS, t_end=2.0, scheme="rk4")
    r = _run(cfg)
    assert r.status == "completed", r.ds.attrs["stop_reason"]
    _within(r, cfg.limits)


def test_an_infeasible_task_is_reported_not_clipped():
    """5 deg/s at every joint is far below what the task needs: qp says so and the run stops."""
    cfg = _cfg("qp", "qd_deg_s = 5", t_end=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = flexarm.run(cfg, outputs=("kinematics",))
    messages = [str(w.message) for w in caught if issubclass(w.category, flexarm.FlexarmWarning)]
    qp_msgs = [m for m in messages if m.startswith("qp: infeasible")]
    assert len(qp_msgs) == 1  # once per run
    assert r.status == "limit exceeded" and "speed" in r.ds.attrs["stop_reason"]
    bad = r.ds["qp_infeasible"].values
    assert np.nansum(bad) >= 1 and set(np.unique(bad[np.isfinite(bad)])) <= {0.0, 1.0}
    slack = r.ds["qp_slack"].values
    assert np.all(slack[bad == 0] == 0.0) and np.all(slack[bad == 1] > 0.0)
    first = float(r.time[np.flatnonzero(bad == 1)[0]])
    assert f"t = {first:.6g} s" in qp_msgs[0]
    # the excess shows in the stored state (not clipped), and the tip task was kept
    assert float(np.max(np.abs(r.ds["qd"].values[-1]))) > math.radians(5.0)
    assert float(np.nanmax(r.ds["err_nominal"].values)) < 1e-4
    assert infeasibility_message(r.time, bad) == (
        f"qp: {int(np.nansum(bad))} steps infeasible, first at t = {first:.6g} s"
    )
    assert infeasibility_message(r.time, np.zeros_like(bad)) is None


@pytest.mark.parametrize("case", ["active", "infeasible"])
def test_qp_self_motion_leaves_the_nominal_end_effector(case):
    """J q'' + J' q' = x''_c with qp's own eps1, whether its limit rows are met or relaxed.

    At random states of the four-link arm: "active" limits the largest acceleration of the
    unlimited step to 95 % of its value, the others and the torques to twice theirs (at
    random flexural states the torques hardly depend on the self-motion: ``K phi`` dominates);
    "infeasible" limits every acceleration to 0.01 rad/s^2 (the rows are relaxed).
    """
    from pathlib import Path

    cfg = flexarm.load(Path(__file__).resolve().parents[1] / "examples" / "four_link.toml")
    model = flexarm.build(cfg).model
    nq = model.n_q
    rng = np.random.default_rng(11)
    strategy = make("qp", {})
    strategy.bind(nq, model.n_f)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        for _ in range(8):
            q = np.asarray(cfg.initial.q) + rng.normal(0.0, 0.2, nq)
            qd = rng.normal(0.0, 0.5, nq)
            phi = rng.normal(0.0, 1e-3, model.n_f)
            phid = rng.normal(0.0, 1e-2, model.n_f)
            xdd = rng.normal(0.0, 0.5, 2)
            ctx = step_context(model, 0.0, q, qd, phi, phid, xdd, qd, 1.5e-3)
            strategy.bind_limits(JointLimits())  # type: ignore[attr-defined]
            free = resolve(strategy, ctx)
            assert free.diag["qp_infeasible"] == 0.0
            if case == "active":
                tau = 2.0 * np.abs(free.tau) + 1.0
                qdd = 2.0 * np.abs(free.qdd) + 1.0
                ja = int(np.argmax(np.abs(free.qdd)))
                qdd[ja] = 0.95 * abs(free.qdd[ja])
                limits = JointLimits(qdd=tuple(qdd), tau=tuple(tau))
            else:
                limits = JointLimits(qdd=(0.01,) * nq)
            strategy.bind_limits(limits)  # type: ignore[attr-defined]
            cmd = resolve(strategy, ctx)
            nominal = jacobian(model, q) @ cmd.qdd + jacobian_dot_qd(model, q, qd)
            np.testing.assert_allclose(nominal, xdd, atol=1e-9)
            if case == "active":
                assert cmd.diag["qp_infeasible"] == 0.0
                assert np.all(np.abs(cmd.qdd) <= np.asarray(limits.qdd) * (1 + 1e-9))
                assert np.all(np.abs(cmd.tau) <= np.asarray(limits.tau) * (1 + 1e-9))
                assert np.abs(cmd.qdd - free.qdd).max() > 1e-3  # the limits changed the step
            else:
                assert cmd.diag["qp_infeasible"] == 1.0 and cmd.diag["qp_slack"] > 1.0


@pytest.mark.parametrize(
    ("params", "fragment"),
    [
        ({"solver": "gurobi"}, "strategy.solver 'gurobi' is not a backend"),
        ({"margin": 0.7}, "strategy.margin must be < 0.5"),
        ({"horizon": -1.0}, "strategy.horizon must be a finite number >= 0"),
        ({"lam": 0.0}, "strategy.lam must be a finite number > 0"),
    ],
)
def test_bad_qp_parameters_name_the_field(params, fragment):
    with pytest.raises(flexarm.InvalidConfig) as err:
        make("qp", params)
    assert fragment in str(err.value)


@pytest.mark.slow
def test_a_python_strategy_stops_at_a_limit_without_running_on_to_the_end(monkeypatch):
    """With limits that stop it, qp's run is stepped in chunks checked against the limits, so
    it stops soon after a joint leaves one (0.74 s of 1.5 s here); the result is the run
    checked only at its end, bit for bit (states, torques, status and reason)."""
    from flexarm import runner
    from flexarm.config import from_dict, to_dict
    from flexarm.strategies.qp import QP

    d = to_dict(flexarm.load(packaged_config("paper.toml")))
    d["strategy"] = {"name": "qp"}
    d["limits"] = {"qd_deg_s": [20, 20, 20], "tau_Nm": [60, 30, 10]}
    d["simulation"]["t_end"] = 1.5  # the run checked at the end steps every row
    cfg = from_dict(d)
    steps = [0]
    real = QP.self_motion

    def counted(self, ctx):
        steps[0] += 1
        return real(self, ctx)

    monkeypatch.setattr(QP, "self_motion", counted)
    early = _run(cfg, outputs=("torques",))
    n_early, steps[0] = steps[0], 0
    monkeypatch.setattr(runner, "_LIMIT_CHUNKS", 0)  # one call: checked at the end only
    late = _run(cfg, outputs=("torques",))
    assert early.status == late.status == "limit exceeded"
    assert early.attrs["stop_reason"] == late.attrs["stop_reason"]
    assert early.attrs["stop_time"] == late.attrs["stop_time"] < 0.8
    for name in ("time", "q", "qd", "qdd", "phi", "phid", "tau"):
        np.testing.assert_array_equal(early.ds[name].values, late.ds[name].values, name)
    assert steps[0] == 1501 and n_early < 780  # stepped to 0.74 s and at most a chunk past it


def test_a_limit_the_task_itself_breaks_is_reported_as_the_tasks_need():
    """qp relaxes a limit only where no self-motion keeps to it: the stop reason says so."""
    from flexarm.config import from_dict, to_dict

    d = to_dict(flexarm.load(packaged_config("paper.toml")))
    d["strategy"] = {"name": "qp"}
    d["limits"] = {"qd_deg_s": [20, 20, 20]}  # the paper's task turns joint 2 faster
    d["simulation"]["t_end"] = 1.0  # it stops at 0.754 s
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = flexarm.run(from_dict(d), outputs=())
    assert r.status == "limit exceeded"
    reason = r.attrs["stop_reason"]
    assert "the QP could not keep to the limits from t =" in reason
    assert "the end-effector task itself needs more than the limits allow" in reason

import warnings

import numpy as np
import pytest

import flexarm
from flexarm import kinematics as kin
from flexarm.dynamics import accelerations
from flexarm.exceptions import FlexarmWarning, UnreachableTask
from flexarm.runner import simulate, start_task
from flexarm.spec import LinePath, SimulationSpec
from flexarm.strategies import make
from flexarm.tasks.compiled import compile_task
from helpers import built_arm, rod


@pytest.fixture(scope="module")
def paper():
    cfg = flexarm.load("examples/paper.toml")
    return cfg, flexarm.build(cfg.arm)


def rigid_paper_arm():
    """The paper's arm with link 3 rigid (same masses)."""
    return built_arm(
        [rod(1.0, 7850 * 0.05**2), rod(1.0, 7850 * 0.05**2), rod(1.0, 2710 * 0.05 * 0.005)]
    )


def run(b, cfg, name, dt, scheme, t_end, **kw):
    q0 = np.asarray(cfg.initial.q)
    task = compile_task(cfg.task, kin.forward(b.model, q0), np.zeros(2), q0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        return simulate(
            b,
            task,
            make(name, kw or None),
            q0,
            np.zeros(3),
            SimulationSpec(dt=dt, t_end=t_end, scheme=scheme),
        )


def test_case1_on_a_rigid_arm_is_resolved_acceleration_pseudoinverse(paper):
    """Case 1 with all links rigid: q'' = J^+ (x''_d - J' q') at every recorded step."""
    cfg, _ = paper
    b = rigid_paper_arm()
    ds = run(b, cfg, "pseudoinverse", 1e-3, "paper", 0.5).ds
    task = start_task(b, cfg)
    for k in range(0, ds.sizes["time"] - 1, 50):
        q, qd = ds.q.values[k], ds.qd.values[k]
        t = float(ds.time[k])
        xdd = task.at(t + 1e-9)[2]  # the acceleration commanded over the step after t
        J = kin.jacobian(b.model, q)
        ref = np.linalg.pinv(J) @ (xdd - kin.jacobian_dot_qd(b.model, q, qd))
        assert np.allclose(ds.qdd.values[k], ref, atol=1e-12)
    assert ds.phi.shape == (ds.sizes["time"], 0)  # a rigid arm has no flexural coordinates


@pytest.mark.slow
def test_nominal_tracking_error_shrinks_at_the_schemes_order(paper):
    """Case 1, rigid arm: the paper's scheme is first order in dt, RK4 fourth order."""
    cfg, _ = paper
    b = rigid_paper_arm()
    dts = {"paper": (4e-3, 2e-3, 1e-3), "rk4": (2e-2, 1e-2, 5e-3)}  # rk4 hits rounding at 1e-3
    err = {
        s: [float(run(b, cfg, "pseudoinverse", dt, s, 2.0).ds.err_nominal.max()) for dt in dts[s]]
        for s in ("paper", "rk4")
    }
    order = {s: np.log2(np.array(e[:-1]) / np.array(e[1:])) for s, e in err.items()}
    assert np.allclose(order["paper"], 1.0, atol=0.05)  # measured 1.000
    assert np.all(order["rk4"] > 3.7)  # measured 4.0
    assert err["paper"][-1] < 1e-3


def test_joint_update_is_consistent_with_eq30(paper):
    """Eq. (30)'s consistent update: the nominal tip's 2nd difference is x''_d, not 1.5 x''_d."""
    cfg, _ = paper
    b = rigid_paper_arm()
    dt = 1e-3
    ds = run(b, cfg, "pseudoinverse", dt, "paper", 0.3).ds
    x = ds.x_nominal.values
    acc = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2
    assert np.allclose(acc[5:], [0.5, 0.5], atol=5e-3)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["pseudoinverse", "vibration"])
def test_discrete_scheme_converges_to_the_continuous_reference(paper, name):
    """The paper's discrete scheme and the adaptive reference agree as dt -> 0 (flexible arm)."""
    cfg, b = paper
    ref = run(b, cfg, name, 1e-3, "adaptive", 0.6).ds
    errs = []
    for dt in (4e-3, 2e-3, 1e-3):
        ds = run(b, cfg, name, dt, "paper", 0.6).ds
        k = int(round(dt / 1e-3))  # reference samples per step
        tip_ref = ref.tip_deflection.values[::k, 0]
        n = min(ds.sizes["time"], tip_ref.size)
        tip, tip_ref = ds.tip_deflection.values[:n, 0], tip_ref[:n]
        errs.append(np.max(np.abs(tip - tip_ref)) / np.max(np.abs(tip_ref)))
    assert errs[2] < errs[1] < errs[0]
    assert errs[2] < 0.05
    rk = run(b, cfg, name, 1e-3, "rk4", 0.6).ds
    assert np.max(np.abs(rk.tip_deflection.values - ref.tip_deflection.values)) < 1e-6


def test_joint_torques_reproduce_the_motion(paper):
    """Eq. (10): the recorded torques, fed to the forward dynamics (4), give back q''."""
    cfg, b = paper
    ds = run(b, cfg, "vibration", 1e-3, "paper", 0.2).ds
    m = b.model
    for k in (10, 100, 150):
        psi = np.r_[ds.q.values[k], ds.phi.values[k]]
        psid = np.r_[ds.qd.values[k], ds.phid.values[k]]
        acc = accelerations(m, psi, psid, ds.tau.values[k])
        assert np.allclose(acc[:3], ds.qdd.values[k], rtol=1e-8, atol=1e-9)


def test_a_diverging_run_stops_cleanly_and_says_why(paper, tmp_path):
    """Case 2 with a low joint-speed bound stops at the first violation and is still saved."""
    cfg, b = paper
    q0 = np.asarray(cfg.initial.q)
    task = compile_task(cfg.task, kin.forward(b.model, q0), np.zeros(2), q0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        r = simulate(
            b,
            task,
            make("vibration"),
            q0,
            np.zeros(3),
            SimulationSpec(dt=1e-3, t_end=3.0, qd_max=np.radians(200.0)),
        )
    a = r.ds.attrs
    assert a["status"] == "diverged" and 0 < a["stop_time"] < 3.0
    assert "exceeds qd_max = 200 deg/s" in a["stop_reason"]
    assert np.all(np.abs(r.ds.qd.values) <= np.radians(200.0))
    assert np.all(np.isfinite(r.ds.q.values))
    files = r.save(tmp_path, "diverged")
    back = flexarm.Result.load(files["nc"])
    assert back.ds.attrs["status"] == "diverged" and back.ds.sizes["time"] == r.ds.sizes["time"]


def test_q_zero_is_reported_once_as_a_warning(paper):
    """With one redundant joint the mobility run warns (once) that eps2 has no effect."""
    cfg, b = paper
    q0 = np.asarray(cfg.initial.q)
    task = compile_task(cfg.task, kin.forward(b.model, q0), np.zeros(2), q0)
    with pytest.warns(FlexarmWarning, match="Q = 0") as rec:
        r = simulate(
            b,
            task,
            make("vibration_mobility"),
            q0,
            np.zeros(3),
            SimulationSpec(dt=1e-3, t_end=0.05),
        )
    assert len([w for w in rec if "Q = 0" in str(w.message)]) == 1
    assert r.ds.attrs["eps2_ineffective"] == 1


def test_unreachable_path_is_refused_before_running(paper):
    """A line beyond the arm's reach raises UnreachableTask naming the time and the position."""
    cfg, b = paper
    q0 = np.asarray(cfg.initial.q)
    task = compile_task(
        LinePath(goal=(3.5, 0.0), duration=1.0), kin.forward(b.model, q0), np.zeros(2), q0
    )
    with pytest.raises(UnreachableTask, match=r"outside the workspace \[0, 3\] m"):
        simulate(b, task, make("pseudoinverse"), q0, np.zeros(3), SimulationSpec())


def test_end_effector_feedback_removes_the_schemes_drift(paper):
    """Optional feedback x''_d + kd e' + kp e (simulation.feedback) shrinks the nominal error."""
    from flexarm.studies.reproduce import PAPER_CASES, run_case

    cfg, _ = paper
    err = {}
    for fb in ("[0.0, 0.0]", "[100.0, 20.0]"):
        r = run_case(
            cfg, PAPER_CASES[0], extra=["simulation.t_end=1.5", f"simulation.feedback={fb}"]
        )
        err[fb] = float(r.ds.err_nominal.max())
    assert err["[100.0, 20.0]"] < 0.1 * err["[0.0, 0.0]"]  # measured 26 um vs 530 um over 3 s

import math
import warnings

import numpy as np
import pytest

import flexarm
from flexarm import kinematics as kin
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.runner import simulate
from flexarm.spec import AccelerationProfile, SimulationSpec
from flexarm.step import resolve, step_context
from flexarm.strategies import available, make
from flexarm.tasks.compiled import compile_task
from helpers import built_arm, random_state, rod

STRATEGIES = ["pseudoinverse", "vibration", "vibration_mobility"]


@pytest.fixture(scope="module")
def paper():
    cfg = flexarm.load("examples/paper.toml")
    return cfg, flexarm.build(cfg.arm)


def five_joint():
    """Five joints (three redundant), the last link flexible with one mode."""
    return built_arm(
        [rod(0.5, 1.0) for _ in range(4)] + [rod(0.5, 0.68, True, 1, EI=37.0, damping=0.01)]
    )


def contexts(b, n=8, seed=0):
    m = b.model
    rng = np.random.default_rng(seed)
    for _ in range(n):
        psi, psid = random_state(rng, m.n_q, m.n_f, defl=0.01, rate=1.0)
        q, d = psi[: m.n_q], psi[m.n_q :]
        qd, dd = psid[: m.n_q], psid[m.n_q :]
        yield step_context(m, 0.0, q, qd, d, dd, rng.normal(size=2), qd, 1.5e-3)


@pytest.mark.parametrize("name", STRATEGIES)
@pytest.mark.parametrize("arm", ["paper", "five"])
def test_self_motion_is_invisible_at_the_end_effector(name, arm, paper):
    """Eq. (3): J (N eps1) = 0 to rounding, and J q'' + J' q' equals the commanded x''."""
    b = paper[1] if arm == "paper" else five_joint()
    strat = make(name)
    for ctx in contexts(b):
        sm = strat.self_motion(ctx)
        Ne = ctx.N @ sm.eps1
        assert np.linalg.norm(ctx.J @ Ne) <= 1e-12 * max(1.0, np.linalg.norm(sm.eps1))
        cmd = resolve(strat, ctx)
        xdd = ctx.J @ cmd.qdd + kin.jacobian_dot_qd(b.model, ctx.q, ctx.qd)
        xdd_cmd = ctx.J @ ctx.qdd_p + kin.jacobian_dot_qd(b.model, ctx.q, ctx.qd)
        assert np.allclose(xdd, xdd_cmd, atol=1e-10)


def test_one_redundant_joint_makes_Q_vanish(paper):
    """One redundant joint: A^+ A = N, so Q = (3 dt/2) N (I - A^+ A) = 0 (rank 0)."""
    strat = make("vibration_mobility")
    for ctx in contexts(paper[1]):
        sm = strat.self_motion(ctx)
        assert sm.diagnostics["rank_Q"] == 0
        assert sm.diagnostics["norm_Q"] < 1e-15
        # and so eps2 changes nothing: Case 3 equals Case 2 at every state
        e2 = make("vibration").self_motion(ctx).eps1
        assert np.allclose(ctx.N @ sm.eps1, ctx.N @ e2, atol=1e-12)


def test_more_redundancy_than_modes_gives_Q_rank_two():
    """Five joints, one mode: rank(A) = 1 < n_R - m = 3, so Q has rank 2 and eps2 acts."""
    strat = make("vibration_mobility")
    for ctx in contexts(five_joint()):
        sm = strat.self_motion(ctx)
        assert sm.diagnostics["rank_Q"] == 2
        # eps2 minimises the next joint velocity over the free directions (eq. (32))
        e_v = make("vibration").self_motion(ctx).eps1
        qd_v = ctx.qd_base + ctx.qd_gain * (ctx.qdd_p + ctx.N @ e_v)
        qd_m = ctx.qd_base + ctx.qd_gain * (ctx.qdd_p + ctx.N @ sm.eps1)
        assert np.linalg.norm(qd_m) <= np.linalg.norm(qd_v) + 1e-12
        # ... without changing the modal control: A eps1 is the same
        assert np.allclose(ctx.A @ sm.eps1, ctx.A @ e_v, atol=1e-9)


def test_relative_cutoff_inverts_noise_and_leaves_the_null_space(paper):
    """Absolute cut-offs: a MATLAB-style relative cut-off inverts Q's rounding noise (rank > 0)."""
    loose = make("vibration_mobility", {"atol": 0.0, "q_tol": 0.0, "rtol": 6.7e-16})
    strict = make("vibration_mobility")
    ranks, changes = [], []
    for ctx in contexts(paper[1]):
        sm = loose.self_motion(ctx)
        ranks.append(sm.diagnostics["rank_Q"])
        # inverting the noise changes the self-motion (where the floor leaves Q = 0) ...
        changes.append(float(np.linalg.norm(ctx.N @ (sm.eps1 - strict.self_motion(ctx).eps1))))
        # ... by inverting rounding noise (eps1 grows to ~1e18 rad/s^2), and the projected
        # self-motion still leaves the end-effector where it is, to rounding of its size
        scale = max(1.0, float(np.linalg.norm(sm.eps1)))
        assert np.linalg.norm(ctx.J @ (ctx.N @ sm.eps1)) <= 1e-12 * scale
    assert max(ranks) > 0  # the absolute floor (test above) reports 0 at the same states
    assert max(changes) > 1e-9


def test_registry_errors_name_the_field():
    """Unknown strategy names and parameters, and bad values, are InvalidConfig naming them."""
    assert set(STRATEGIES) <= set(available())
    with pytest.raises(InvalidConfig, match="vibraton.*did you mean 'vibration'"):
        make("vibraton")
    with pytest.raises(InvalidConfig, match="strategy.xi.*valid: xi_c"):
        make("vibration", {"xi": 0.5})
    for bad in (0.0, -1.0, math.nan, True):
        with pytest.raises(InvalidConfig, match="strategy.xi_c"):
            make("vibration", {"xi_c": bad})
    with pytest.raises(InvalidConfig, match="strategy.xi_c has 3 entries"):
        make("vibration", {"xi_c": [0.5, 0.5, 0.5]}).bind(3, 2)


def _hold_run(b, name, xi_c, t_end=1.0, dt=5e-4, phi0=0.004, scheme="rk4"):
    """Hold the end-effector still from an initially deflected link; resolve with `name`."""
    m = b.model
    q0 = np.array([0.6, -0.9, 0.7, -0.5])[: m.n_q]
    x0 = kin.forward(m, q0)
    task = compile_task(AccelerationProfile(segments=((t_end, (0.0, 0.0)),)), x0, np.zeros(2), q0)
    strat = make(name, {"xi_c": xi_c}) if name != "pseudoinverse" else make(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        return simulate(
            b,
            task,
            strat,
            q0,
            np.zeros(m.n_q),
            SimulationSpec(dt=dt, scheme=scheme),
            phi0=np.full(m.n_f, phi0),
        )


def exactly_solvable_arm():
    """Four joints (m = 2), one flexible link with one mode: A eps1 = b is exactly solvable."""
    return built_arm(
        [rod(0.6, 1.0), rod(0.5, 1.0), rod(0.4, 1.0), rod(0.5, 0.5, True, 1, EI=4.0, damping=0.0)]
    )


def _modal_error(ds, xi_c):
    t = ds.time.values
    eta = ds.eta.values[:, 0]
    w = float(ds.omega.values[0, 0])
    e0, v0 = eta[0], ds.etad.values[0, 0]
    wd = w * math.sqrt(1 - xi_c**2)
    ref = np.exp(-xi_c * w * t) * (e0 * np.cos(wd * t) + (v0 + xi_c * w * e0) / wd * np.sin(wd * t))
    return np.max(np.abs(eta - ref)) / abs(e0)


@pytest.mark.slow
def test_modal_response_follows_the_imposed_damping():
    """Eqs. (17)-(18): with A eps1 = b solvable, eta'' + 2 xi_c w eta' + w^2 eta = 0."""
    b = exactly_solvable_arm()
    xi_c = 0.15
    ds = _hold_run(b, "vibration", xi_c, dt=1e-3, scheme="rk4").ds
    assert float(np.nanmax(ds.residual.values)) < 1e-8  # solved exactly, not least squares
    assert _modal_error(ds, xi_c) < 2e-3  # measured 2.6e-4 (RK4, dt = 1 ms, w = 40 rad/s)
    assert _modal_error(ds, xi_c + 0.02) > 0.02  # and the check can tell xi_c apart
    # the frequency barely changes while the self-motion works
    assert np.ptp(ds.omega.values[:, 0]) < 0.01 * float(ds.omega.values[0, 0])
    # the paper's discrete scheme converges to the same response at first order
    e1 = _modal_error(_hold_run(b, "vibration", xi_c, dt=1e-3, scheme="paper").ds, xi_c)
    e2 = _modal_error(_hold_run(b, "vibration", xi_c, dt=5e-4, scheme="paper").ds, xi_c)
    assert e2 < 0.6 * e1 < 0.01


@pytest.mark.slow
def test_larger_selected_damping_damps_faster():
    """A larger xi_c gives a smaller modal amplitude after the same time, both below Case 1."""
    b = exactly_solvable_arm()
    amp = {}
    for xi_c in (0.1, 0.4):
        ds = _hold_run(b, "vibration", xi_c, t_end=0.8, dt=1e-3, scheme="paper").ds
        late = ds.time.values > 0.5
        amp[xi_c] = float(np.max(np.abs(ds.tip_deflection.values[late])))
    ds1 = _hold_run(b, "pseudoinverse", 0.1, t_end=0.8, dt=1e-3, scheme="paper").ds
    amp1 = float(np.max(np.abs(ds1.tip_deflection.values[ds1.time.values > 0.5])))
    assert amp[0.4] < 0.5 * amp[0.1] < 0.5 * amp1


@pytest.mark.slow
def test_mobility_lowers_joint_speeds_at_the_same_vibration():
    """Five joints, one mode: Q != 0 and vibration_mobility moves the joints slower than
    vibration, with the same (suppressed) vibration."""
    cfg = flexarm.load("examples/five_joint.toml")
    from flexarm.studies.reproduce import PAPER_CASES, run_case

    res = {c.strategy: run_case(cfg, c, extra=["simulation.t_end=2.0"]) for c in PAPER_CASES}
    ds_v, ds_m, ds_1 = (res[k].ds for k in ("vibration", "vibration_mobility", "pseudoinverse"))
    assert float(ds_m.rank_Q.max()) == 2
    speed = {k: np.linalg.norm(ds.qd.values, axis=1) for k, ds in (("v", ds_v), ("m", ds_m))}
    assert speed["m"].max() < speed["v"].max()
    assert np.sqrt(np.mean(speed["m"] ** 2)) < np.sqrt(np.mean(speed["v"] ** 2))
    vib = {
        k: float(np.abs(ds.tip_deflection.values).max())
        for k, ds in (("v", ds_v), ("m", ds_m), ("1", ds_1))
    }
    assert vib["v"] < 1e-3 * vib["1"] and vib["m"] < 1e-3 * vib["1"]

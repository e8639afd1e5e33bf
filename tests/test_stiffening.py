"""Geometric (centrifugal) stiffening of rotating flexible links.

(a) the spin-up benchmark of Kane, Ryan & Banerjee (1987), (b) the natural frequencies of a
beam spinning at constant rate against an independent Chebyshev solution of the rotating-beam
equation (Southwell), (c) the size of the effect on the paper's arm (docs/method.md, section 1).
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize

sys.path.insert(0, os.path.dirname(__file__))

import flexarm  # noqa: E402
from flexarm import kinematics as kin  # noqa: E402
from flexarm.dynamics import dynamics, flexural_accelerations  # noqa: E402
from flexarm.runner import simulate  # noqa: E402
from flexarm.spec import JointMotion, SimulationSpec  # noqa: E402
from flexarm.tasks.compiled import compile_task  # noqa: E402
from helpers import built_arm, rod  # noqa: E402

PAPER = os.path.join(os.path.dirname(__file__), os.pardir, "examples", "paper.toml")

# ------------------------------------------------------------------------------------------
# (a) Kane, Ryan & Banerjee (1987): uniform cantilever on a hub spun up to Omega_s
# ------------------------------------------------------------------------------------------
KRB_L = 10.0  # [m]
KRB_RHOA = 1.2  # 3000 kg/m^3 x 4e-4 m^2 [kg/m]
KRB_EI = 14000.0  # 7e10 Pa x 2e-7 m^4 [N m^2]
KRB_TS = 15.0  # spin-up time [s]
#: first cantilever root z1 = beta1 L
Z1 = 1.8751040687119611
#: first clamped-free bending frequency, z1^2 sqrt(EI / (rhoA L^4)) = 3.516 * 1.0801 [rad/s]
KRB_OMEGA1 = Z1**2 * math.sqrt(KRB_EI / (KRB_RHOA * KRB_L**4))


def spin_profile(t: float, omega_s: float, ts: float = KRB_TS) -> tuple[float, float, float]:
    """KRB hub angle [rad], rate [rad/s] and acceleration [rad/s^2] at time t [s]."""
    if t <= ts:
        a = 2.0 * math.pi / ts
        k = omega_s / ts
        return (
            k * (0.5 * t * t + (math.cos(a * t) - 1.0) / a**2),
            k * (t - math.sin(a * t) / a),
            k * (1.0 - math.cos(a * t)),
        )
    return omega_s * (t - 0.5 * ts), omega_s, 0.0


def spin_up(
    omega_s: float,
    n_modes: int,
    stiffening: bool,
    t_end: float = 25.0,
    blowup: float = KRB_L,
    rtol: float = 1e-7,
):
    """Integrate the flexural equations (8) under the prescribed KRB hub motion.

    Returns (t, tip deflection w(L, t) [m], stopped_by_blowup); the run stops when the tip
    deflection exceeds ``blowup`` [m] (a diverging model).
    """
    m = built_arm([rod(KRB_L, KRB_RHOA, True, n_modes, EI=KRB_EI)], stiffening=stiffening).model
    phiL = np.asarray(m.phiL[0, :n_modes])
    n = n_modes

    def rhs(t, y):
        th, thd, thdd = spin_profile(t, omega_s)
        acc = flexural_accelerations(
            m, np.array([th]), np.array([thd]), np.array([thdd]), y[:n], y[n:]
        )
        return np.concatenate((y[n:], acc))

    def runaway(t, y):
        return abs(phiL @ y[:n]) - blowup

    runaway.terminal = True
    t_eval = np.linspace(0.0, t_end, int(round(t_end / 0.01)) + 1)
    sol = scipy.integrate.solve_ivp(
        rhs,
        (0.0, t_end),
        np.zeros(2 * n),
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=1e-10,
        events=runaway,
    )
    assert sol.status in (0, 1), sol.message
    return sol.t, phiL @ sol.y[:n], sol.status == 1


def quasi_static_tip(omega_s: float) -> float:
    """Static tip deflection [m] of the non-rotating cantilever under the peak inertial load.

    The hub acceleration peaks at alpha = 2 Omega_s / T_s (t = T_s / 2); the beam then carries
    the distributed load rhoA alpha x, whose static tip deflection is 11 q_L L^4 / (120 EI)
    with q_L = rhoA alpha L.  The spin-up is slow (T_s = 15 s against a 1.65 s first period),
    so the response is quasi-static, and centrifugal stiffening can only reduce it.
    """
    alpha = 2.0 * omega_s / KRB_TS
    return 11.0 * KRB_RHOA * alpha * KRB_L**5 / (120.0 * KRB_EI)


def test_krb_first_frequency_is_below_both_spin_rates():
    """The KRB beam's first bending frequency is 3.516 sqrt(EI/(rhoA L^4)) = 3.80 rad/s < 4, 6."""
    b = built_arm([rod(KRB_L, KRB_RHOA, True, 3, EI=KRB_EI)])
    I = b.integrals[0]
    w = np.sqrt(scipy.linalg.eigh(np.asarray(I.Kpp), np.asarray(I.Mpp), eigvals_only=True))
    assert w[0] == pytest.approx(3.7977, abs=5e-5)
    assert w[0] == pytest.approx(KRB_OMEGA1, rel=1e-9)
    assert w[0] < 4.0 < 6.0


@pytest.mark.slow
@pytest.mark.parametrize("omega_s, modes", [(6.0, (3, 5)), (4.0, (3,))])
def test_spinup_with_stiffening_stays_bounded(omega_s, modes):
    """With stiffening the KRB spin-up tip lag stays bounded (decimetres), then dies to mm."""
    # Kane, Ryan & Banerjee (1987): the "correct" (stiffened) model keeps the tip deflection
    # bounded, a lag of the order of decimetres during spin-up that dies to a small oscillation
    # about zero after T_s.  Their plotted peak value was not available in the sources searched
    # for this test, so the peak is checked against the quasi-static estimate of
    # quasi_static_tip (0.629 m at 6 rad/s, 0.419 m at 4 rad/s) instead: it must lie between
    # 85 % and 100 % of it (measured: 0.5759 m = 92 % at 6 rad/s, 0.4008 m = 96 % at 4 rad/s;
    # the deficit is the stiffening by theta'^2 ~ 6 (rad/s)^2 at the time of the peak).
    # Measured mode convergence at 6 rad/s, 3 vs 5 modes: peak 1.1e-4, history 3.6e-4.
    runs = {n: spin_up(omega_s, n, True) for n in modes}
    t, w, blew = runs[modes[0]]
    assert not blew
    i = int(np.argmax(np.abs(w)))
    peak = w[i]
    qs = quasi_static_tip(omega_s)
    late = float(np.max(np.abs(w[t >= KRB_TS + 3.0])))
    print(
        f"\nOmega_s = {omega_s} rad/s, {modes[0]} modes: peak tip deflection {peak:.4f} m at "
        f"t = {t[i]:.2f} s (quasi-static {qs:.4f} m, ratio {abs(peak) / qs:.3f}); "
        f"max |w| after T_s + 3 s: {late * 1e3:.2f} mm"
    )
    assert peak < 0.0  # the beam lags behind the accelerating hub
    assert 0.85 * qs < abs(peak) < qs
    assert 0.4 * KRB_TS < t[i] < 0.6 * KRB_TS  # around the acceleration peak at T_s / 2
    assert late < 0.02 * abs(peak)  # settles to a mm-size oscillation about zero
    if len(modes) > 1:
        _, w_hi, _ = runs[modes[1]]
        d_hist = float(np.max(np.abs(w_hi - w))) / abs(peak)
        d_peak = abs(np.max(np.abs(w_hi)) - abs(peak)) / abs(peak)
        print(
            f"{modes[0]} vs {modes[1]} modes: peak differs by {d_peak:.2e}, history by "
            f"{d_hist:.2e} of the peak"
        )
        assert d_peak < 1e-3
        assert d_hist < 1e-2


@pytest.mark.slow
@pytest.mark.parametrize("omega_s", [6.0, 4.0])
def test_spinup_without_stiffening_diverges(omega_s):
    """Without stiffening the tip deflection runs away once theta' exceeds omega_1 = 3.80 rad/s."""
    # The conventional linear model keeps only the centrifugal softening K - theta'^2 M_pp,
    # which loses definiteness at theta' = omega_1: both KRB rates (4 and 6 rad/s) exceed it.
    # The run is stopped when the tip deflection reaches the beam length (10 m, 17 times the
    # stiffened peak); measured at t = 9.2 s (6 rad/s) and 13.4 s (4 rad/s).
    t_cross = scipy.optimize.brentq(lambda t: spin_profile(t, omega_s)[1] - KRB_OMEGA1, 0.0, KRB_TS)
    t, w, blew = spin_up(omega_s, 2, False, t_end=KRB_TS + 10.0)
    print(
        f"\nOmega_s = {omega_s}: theta' passes omega_1 at t = {t_cross:.2f} s; without "
        f"stiffening |w(L)| reaches {np.max(np.abs(w)):.2f} m at t = {t[-1]:.2f} s"
    )
    assert blew, f"no divergence: max |w| = {np.max(np.abs(w)):.3g} m"
    assert t[-1] > t_cross  # no runaway while the softened stiffness is still positive
    assert t[-1] < KRB_TS + 5.0
    assert np.max(np.abs(w)) > 0.95 * KRB_L > 10.0 * quasi_static_tip(omega_s)


@pytest.mark.slow
def test_spinup_without_stiffening_is_bounded_below_first_frequency():
    """Below omega_1 (Omega_s = 3 rad/s) the conventional model stays bounded, softer than KRB's."""
    _, w_off, blew = spin_up(3.0, 2, False, t_end=KRB_TS + 5.0)
    _, w_on, _ = spin_up(3.0, 2, True, t_end=KRB_TS + 5.0)
    p_off, p_on = float(np.max(np.abs(w_off))), float(np.max(np.abs(w_on)))
    print(f"\nOmega_s = 3 rad/s: peak |w| {p_off:.4f} m without, {p_on:.4f} m with stiffening")
    assert not blew
    assert p_off < 1.0
    assert p_off > 1.2 * p_on  # softening only: larger lag than the stiffened beam


# ------------------------------------------------------------------------------------------
# (b) Southwell: beam spinning at constant rate about its clamped end (in-plane bending)
# ------------------------------------------------------------------------------------------
def _cheb(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev differentiation matrix on the N + 1 Gauss-Lobatto points of [-1, 1]."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.hstack(([2.0], np.ones(N - 1), [2.0])) * (-1.0) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    D = np.outer(c, 1.0 / c) / (X - X.T + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return D, x


def rotating_beam_frequencies(lam: float, N: int = 28, k: int = 2) -> np.ndarray:
    """Lowest k dimensionless in-plane frequencies of a uniform beam spinning about its root.

    Solves, on xi = x / L in [0, 1], by Chebyshev collocation with boundary-row replacement,

        w'''' - (T w')' - lam w = mu w,     T(xi) = lam (1 - xi^2) / 2,
        w(0) = w'(0) = 0,   w''(1) = 0,   w'''(1) - T(1) w'(1) = 0,

    with lam = Omega^2 rhoA L^4 / EI and mu = omega^2 rhoA L^4 / EI; returns sqrt(mu).
    """
    D, s = _cheb(N)
    xi = 0.5 * (1.0 - s)  # s = 1 -> xi = 0
    D1 = -2.0 * D
    D2 = D1 @ D1
    D3 = D2 @ D1
    D4 = D3 @ D1
    T = lam * (1.0 - xi**2) / 2.0
    Tp = -lam * xi
    A = D4 - T[:, None] * D2 - Tp[:, None] * D1 - lam * np.eye(N + 1)
    B = np.eye(N + 1)
    i0, iL = int(np.argmin(xi)), int(np.argmax(xi))
    rows = (i0, i0 + 1 if i0 == 0 else i0 - 1, iL, iL - 1 if iL == N else iL + 1)
    bcs = (np.eye(N + 1)[i0], D1[i0], D2[iL], D3[iL] - T[iL] * D1[iL])
    for r, bc in zip(rows, bcs, strict=True):
        A[r] = bc
        B[r] = 0.0
    ev = scipy.linalg.eig(A, B, right=False)
    ev = ev[np.isfinite(ev)]
    ev = np.sort(ev[np.abs(ev.imag) <= 1e-8 * np.abs(ev)].real)
    return np.sqrt(ev[:k])


def model_spinning_frequencies(n_modes: int, Omega: float) -> tuple[np.ndarray, np.ndarray]:
    """Lowest two frequencies [rad/s] of the model linearised about delta = 0 at q' = Omega.

    The stiffness is K + dh_f/d delta, the Jacobian of the model's velocity terms at
    psi' = (Omega, 0) taken by central differences; also returns the Jacobian dh_f/d delta'.
    """
    m = built_arm([rod(KRB_L, KRB_RHOA, True, n_modes, EI=KRB_EI)]).model
    n = n_modes
    psi = np.zeros(1 + n)
    psid = np.zeros(1 + n)
    psid[0] = Omega
    eps = 1e-6  # [m] and [m/s]
    Jd = np.zeros((n, n))
    Jv = np.zeros((n, n))
    for j in range(n):
        for J, state in ((Jd, psi), (Jv, psid)):
            sp, sm = state.copy(), state.copy()
            sp[1 + j] += eps
            sm[1 + j] -= eps
            if state is psi:
                hp, hm = dynamics(m, sp, psid).h, dynamics(m, sm, psid).h
            else:
                hp, hm = dynamics(m, psi, sp).h, dynamics(m, psi, sm).h
            J[:, j] = (hp[1:] - hm[1:]) / (2.0 * eps)
    M = dynamics(m, psi, psid).M[1:, 1:]
    w2 = scipy.linalg.eigh(np.asarray(m.K) + 0.5 * (Jd + Jd.T), M, eigvals_only=True)
    return np.sqrt(w2[:2]), Jv


@pytest.mark.parametrize("ratio", [0.0, 2.0, 5.0])
def test_spinning_beam_frequencies_match_rotating_beam_equation(ratio):
    """Linearised about delta = 0 at rate Omega, the model has the rotating beam's frequencies."""
    # Rayleigh-Ritz with clamped-free modes converges only algebraically in the tension term,
    # so the 1e-4 agreement needs 16 modes at Omega = 5 omega_1.  Measured relative errors
    # (omega_1, omega_2): 6 modes 8e-8/7e-9, 1.3e-4/5.1e-5, 5.1e-3/7.2e-4 at 0, 2, 5 omega_1;
    # 16 modes 8e-8/7e-9, 1.4e-6/6e-7, 8.4e-5/1.3e-5.  They are upper bounds (Ritz) that
    # fall with the mode count.
    Omega = ratio * KRB_OMEGA1
    lam = Omega**2 * KRB_RHOA * KRB_L**4 / KRB_EI
    scale = math.sqrt(KRB_EI / (KRB_RHOA * KRB_L**4))
    ref = rotating_beam_frequencies(lam, N=28) * scale
    ref_coarse = rotating_beam_frequencies(lam, N=24) * scale
    assert np.allclose(ref, ref_coarse, rtol=1e-6)  # the reference itself is converged
    err = {}
    for n in (6, 16):
        om, Jv = model_spinning_frequencies(n, Omega)
        err[n] = (om - ref) / ref
        # no gyroscopic coupling of in-plane bending about the undeformed state
        assert np.max(np.abs(Jv)) <= 1e-6 * max(1.0, Omega) * KRB_RHOA * KRB_L
    print(
        f"\nOmega = {ratio:g} omega_1: reference {ref} rad/s; relative error 6 modes "
        f"{err[6]}, 16 modes {err[16]}"
    )
    assert np.all(np.abs(err[16]) < 1e-4)
    assert np.all(err[6] > -1e-6) and np.all(err[16] > -1e-6)  # Ritz upper bounds
    if ratio == 0.0:
        assert np.all(np.abs(err[6]) < 1e-6)  # clamped-free modes are the exact eigenmodes
    else:
        assert np.all(np.abs(err[16]) < np.abs(err[6]))
        assert np.all(np.abs(err[6]) < (2e-4 if ratio <= 2.0 else 1e-2))


def test_southwell_coefficient_of_lead_lag_bending():
    """At low speed omega_1^2 = omega_0^2 + (1.193 - 1) Omega^2: the Southwell coefficient 1.193."""
    Omega = 0.05 * KRB_OMEGA1
    lam = Omega**2 * KRB_RHOA * KRB_L**4 / KRB_EI
    ref = rotating_beam_frequencies(lam, N=28)[0] * math.sqrt(KRB_EI / (KRB_RHOA * KRB_L**4))
    om = model_spinning_frequencies(6, Omega)[0][0]
    s_ref = (ref**2 - KRB_OMEGA1**2) / Omega**2 + 1.0
    s_mod = (om**2 - KRB_OMEGA1**2) / Omega**2 + 1.0
    print(f"\nSouthwell coefficient: reference {s_ref:.4f}, model (6 modes) {s_mod:.4f}")
    assert s_ref == pytest.approx(1.193, abs=2e-3)
    assert s_mod == pytest.approx(1.193, abs=2e-3)


# ------------------------------------------------------------------------------------------
# (c) the paper's arm: does stiffening matter at its speeds? (docs/method.md, section 1)
# ------------------------------------------------------------------------------------------
def residual_amplitude(
    stiffening: bool, dq_deg: float, duration: float, hold: float = 1.0
) -> float:
    """Max |tip deflection| of link 3 [m] while holding after a quintic rotation of joint 3."""
    cfg = flexarm.load(PAPER)
    built = flexarm.build(dataclasses.replace(cfg.arm, stiffening=stiffening))
    q0 = np.asarray(cfg.initial.q, dtype=float)
    goal = q0 + np.radians([0.0, 0.0, dq_deg])
    task = compile_task(
        JointMotion(tuple(goal), duration, hold), kin.forward(built.model, q0), np.zeros(2), q0
    )
    res = simulate(built, task, None, q0, np.zeros(3), SimulationSpec(dt=1e-3, scheme="paper"))
    ds = res.ds
    assert ds.attrs["status"] == "completed"
    t = ds.time.values
    w = ds.tip_deflection.values[:, 0]
    return float(np.max(np.abs(w[t > duration + 1e-9])))


@pytest.mark.slow
@pytest.mark.parametrize("duration", [0.5, 1.05])
def test_stiffening_effect_on_residual_vibration_of_paper_arm_scales_with_the_rate_squared(
    duration,
):
    """The stiffening's effect on link 3's residual is second order in the joint rate.

    Joint 3 alone turns dq (quintic), then holds 1 s.  The only difference between the two
    models is the theta'^2 XS delta term (exactly, with the default truncation), so by
    first-order perturbation its relative effect on the residual scales as theta'^2 ~ dq^2:
    halving dq quarters it, whatever the timing (the sign and size do depend on where the
    duration falls on the residual-versus-duration lobes).  Measured: (without - with) / with
    = -8.5, -2.1, -0.53 % for 60, 30, 15 deg in 0.5 s (ratios 0.2498, 0.2497); -0.51, -0.12,
    -0.03 % in 1.05 s (0.243, 0.248).  The deviation from 1/4 is the next order, ~ the effect.
    """
    effect = {}
    for dq in (60.0, 30.0):
        on = residual_amplitude(True, dq, duration)
        off = residual_amplitude(False, dq, duration)
        effect[dq] = (off - on) / on
        print(f"\n{dq} deg in {duration} s: (without - with) / with = {effect[dq] * 100:+.3f} %")
    ratio = effect[30.0] / effect[60.0]
    assert ratio == pytest.approx(0.25, abs=max(0.01, 2 * abs(effect[60.0])))

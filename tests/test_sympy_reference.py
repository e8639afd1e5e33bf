"""Self-checks of the independent sympy/KanesMethod reference model."""

from __future__ import annotations

import numpy as np
import pytest

try:  # rootdir/tests on sys.path (no tests/__init__.py)
    from sympy_reference import RefLink, build_reference
except ImportError:  # pragma: no cover - tests is a package
    from tests.sympy_reference import RefLink, build_reference

#: Symbolic derivations take tens of seconds: outside the fast lane (``-m "not slow"``).
pytestmark = pytest.mark.slow


# --------------------------------------------------------------------------- #
# helpers
# --------------------------------------------------------------------------- #
def poly_modes(L: float, n_modes: int):
    """Admissible polynomial modes phi_a(x) = (x/L)^(a+1) and their slopes."""

    def phi(x):
        return np.array([(x / L) ** (a + 1) for a in range(n_modes)])

    def dphi(x):
        return np.array([(a + 1) * x**a / L ** (a + 1) for a in range(n_modes)])

    return phi, dphi


def flex_link(L, rhoA, n_modes, **kw) -> RefLink:
    phi, dphi = poly_modes(L, n_modes)
    return RefLink(L, rhoA, n_modes, phi, dphi, **kw)


def central_diff(f, x, k, eps=1e-6):
    e = np.zeros_like(x)
    e[k] = eps
    return (f(x + e) - f(x - e)) / (2 * eps)


def rigid_2link_closed_form(m1, m2, L1, L2, q, qd):
    """Textbook M and h of a 2R arm of uniform rods (relative joint angles)."""
    I1, I2 = m1 * L1**2 / 3, m2 * L2**2 / 3
    lc2 = L2 / 2
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    M = np.array(
        [
            [I1 + I2 + m2 * L1**2 + 2 * m2 * L1 * lc2 * c2, I2 + m2 * L1 * lc2 * c2],
            [I2 + m2 * L1 * lc2 * c2, I2],
        ]
    )
    hh = m2 * L1 * lc2 * s2
    h = np.array([-hh * (2 * qd[0] * qd[1] + qd[1] ** 2), hh * qd[0] ** 2])
    return M, h


RNG = np.random.default_rng(20240611)


def random_state(ref, rng, delta_scale=0.05):
    nj = ref.n_joints
    psi = np.concatenate([rng.uniform(-np.pi, np.pi, nj), rng.normal(0, delta_scale, ref.n - nj)])
    psid = rng.normal(0, 1.0, ref.n)
    return psi, psid


# --------------------------------------------------------------------------- #
# rigid arms
# --------------------------------------------------------------------------- #
L1, L2, RHO1, RHO2 = 0.9, 0.6, 2.5, 1.5


@pytest.fixture(scope="module")
def rigid2():
    return build_reference([RefLink(L1, RHO1), RefLink(L2, RHO2)])


def test_rigid_two_link_mass_matrix_textbook(rigid2):
    """All-rigid 2R arm: M equals the textbook closed form for two uniform rods."""
    for _ in range(5):
        q = RNG.uniform(-np.pi, np.pi, 2)
        M_ref, _ = rigid_2link_closed_form(RHO1 * L1, RHO2 * L2, L1, L2, q, np.zeros(2))
        np.testing.assert_allclose(rigid2.M(q), M_ref, rtol=1e-12, atol=1e-12)


def test_rigid_two_link_h_textbook(rigid2):
    """All-rigid 2R arm: h equals the closed-form Coriolis/centrifugal terms."""
    for _ in range(5):
        q, qd = RNG.uniform(-np.pi, np.pi, 2), RNG.normal(0, 2, 2)
        _, h_ref = rigid_2link_closed_form(RHO1 * L1, RHO2 * L2, L1, L2, q, qd)
        np.testing.assert_allclose(rigid2.h(q, qd), h_ref, rtol=1e-12, atol=1e-12)


def test_rigid_two_link_gravity_and_tip():
    """All-rigid 2R arm: Q_gravity and tip match the closed forms."""
    g = (0.3, -9.81)
    ref = build_reference([RefLink(L1, RHO1), RefLink(L2, RHO2)], gravity=g)
    m1, m2 = RHO1 * L1, RHO2 * L2
    q = RNG.uniform(-np.pi, np.pi, 2)
    t1, t2 = q[0], q[0] + q[1]
    tip = np.array([L1 * np.cos(t1) + L2 * np.cos(t2), L1 * np.sin(t1) + L2 * np.sin(t2)])
    np.testing.assert_allclose(ref.tip(q), tip, rtol=1e-13, atol=1e-13)
    # Q = J_c1^T m1 g + J_c2^T m2 g
    gv = np.array(g)
    J1 = np.array([[-L1 / 2 * np.sin(t1), 0.0], [L1 / 2 * np.cos(t1), 0.0]])
    J2 = np.array(
        [
            [-L1 * np.sin(t1) - L2 / 2 * np.sin(t2), -L2 / 2 * np.sin(t2)],
            [L1 * np.cos(t1) + L2 / 2 * np.cos(t2), L2 / 2 * np.cos(t2)],
        ]
    )
    Q = m1 * J1.T @ gv + m2 * J2.T @ gv
    np.testing.assert_allclose(ref.Q_gravity(q), Q, rtol=1e-12, atol=1e-12)


def test_rigid_three_link_spd():
    """All-rigid 3-link arm with hubs and payload: M is symmetric positive definite."""
    ref = build_reference(
        [RefLink(0.5, 1.0, hub_mass=0.3, hub_inertia=0.01), RefLink(0.4, 2.0), RefLink(0.3, 0.5)],
        payload_mass=0.2,
        payload_inertia=0.005,
    )
    assert ref.n == 3 and ref.n_joints == 3
    for _ in range(5):
        M = ref.M(RNG.uniform(-np.pi, np.pi, 3))
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 1e-6


# --------------------------------------------------------------------------- #
# arms with a flexible link (both orders), hubs and payload
# --------------------------------------------------------------------------- #
GRAV = (0.4, -9.81)


def _flex_arm(order, truncation="quadratic"):
    rigid = RefLink(0.8, 2.0, hub_mass=1.0, hub_inertia=0.1)
    flex = flex_link(1.2, 1.5, 2, hub_mass=0.5, hub_inertia=0.05)
    links = [rigid, flex] if order == "rigid-flex" else [flex, rigid]
    return build_reference(
        links, payload_mass=0.7, payload_inertia=0.02, gravity=GRAV, truncation=truncation
    )


@pytest.fixture(scope="module", params=["rigid-flex", "flex-rigid"])
def flex_arm(request):
    return _flex_arm(request.param)


def test_flex_mass_matrix_spd(flex_arm):
    """Flexible arm: M is symmetric positive definite at random small states."""
    assert flex_arm.n == 4 and flex_arm.n_joints == 2
    for _ in range(5):
        psi, _ = random_state(flex_arm, RNG)
        M = flex_arm.M(psi)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-13)
        assert np.linalg.eigvalsh(M).min() > 1e-6


@pytest.mark.parametrize("order", ["rigid-flex", "flex-rigid"])
def test_flex_kinetic_energy_matches_particles(order):
    """Flexible arm: 1/2 psid^T M psid equals the particle/rotary energy from finite differences.

    With the kinetic energy kept whole (``kinetic-quartic``): the particles' own energy.
    """
    ref, eps = _flex_arm(order, "kinetic-quartic"), 1e-6
    for _ in range(3):
        psi, psid = random_state(ref, RNG)
        v = (ref.positions(psi + eps * psid) - ref.positions(psi - eps * psid)) / (2 * eps)
        w = (ref.rotation_angles(psi + eps * psid) - ref.rotation_angles(psi - eps * psid)) / (
            2 * eps
        )
        T_fd = 0.5 * np.sum(ref.masses * np.sum(v**2, axis=1))
        T_fd += 0.5 * np.sum(ref.rot_inertias * w**2)
        T_M = 0.5 * psid @ ref.M(psi) @ psid
        assert T_M == pytest.approx(T_fd, rel=1e-8)
        assert ref.kinetic_energy(psi, psid) == pytest.approx(T_M, rel=1e-12)
    # payload is the last point mass and sits at the tip
    np.testing.assert_allclose(ref.positions(psi)[-1], ref.tip(psi), atol=1e-14)


@pytest.mark.parametrize("order", ["rigid-flex", "flex-rigid"])
def test_quadratic_truncation_drops_only_third_and_fourth_order_terms(order):
    """The default truncation's kinetic energy differs from the whole one by terms of third and
    fourth order in the flexible link's own (delta, delta') only (a cubic plus a quartic in
    their common scale), and the mass matrices agree at delta = 0."""
    quad, whole = _flex_arm(order), _flex_arm(order, "kinetic-quartic")
    nj = quad.n_joints

    def gap(psi, psid, scale):
        p, v = psi.copy(), psid.copy()
        p[nj:] *= scale
        v[nj:] *= scale
        return whole.kinetic_energy(p, v) - quad.kinetic_energy(p, v)

    for _ in range(3):
        psi, psid = random_state(quad, RNG)
        # gap(s) = a s^3 + b s^4: gap(s) / s^3 is linear in s (three scales, two unknowns)
        r = {sc: gap(psi, psid, sc) / sc**3 for sc in (1.0, 0.5, 0.25)}
        assert abs(r[1.0]) > 1e-9 * whole.kinetic_energy(psi, psid)
        b = (r[1.0] - r[0.5]) / 0.5
        assert r[0.25] == pytest.approx(r[0.5] - 0.25 * b, rel=1e-6, abs=1e-9 * abs(r[1.0]))
        rest = psi.copy()
        rest[nj:] = 0.0
        np.testing.assert_allclose(quad.M(rest), whole.M(rest), rtol=1e-13, atol=1e-14)


def test_flex_h_consistent_with_lagrange(flex_arm):
    """Flexible arm: h = Mdot psid - dT/dpsi with dM/dpsi by central differences."""
    ref = flex_arm
    for _ in range(3):
        psi, psid = random_state(ref, RNG)
        dM = [central_diff(ref.M, psi, k) for k in range(ref.n)]
        Mdot = sum(dM[k] * psid[k] for k in range(ref.n))
        dT = np.array([0.5 * psid @ dM[k] @ psid for k in range(ref.n)])
        h_lag = Mdot @ psid - dT
        h = ref.h(psi, psid)
        np.testing.assert_allclose(h, h_lag, rtol=1e-6, atol=1e-6 * np.abs(h).max())


def test_flex_gravity_is_minus_grad_potential(flex_arm):
    """Flexible arm: Q_gravity = -dV/dpsi with V = -sum m g.r (finite differences)."""
    ref, g = flex_arm, np.array(GRAV)

    def V(p):
        return -np.sum(ref.masses * (ref.positions(p) @ g))

    psi, _ = random_state(ref, RNG)
    Q_fd = np.array([-central_diff(V, psi, k) for k in range(ref.n)])
    np.testing.assert_allclose(ref.Q_gravity(psi), Q_fd, rtol=1e-7, atol=1e-7)


def test_single_flexible_link_mass_matrix_at_zero_deflection():
    """Single flexible link at delta = 0: M equals the exact beam integrals."""
    L, rho, nm = 1.3, 0.8, 2
    ref = build_reference([flex_link(L, rho, nm)])
    M = ref.M(np.array([0.7, 0.0, 0.0]))
    a = np.arange(nm)
    M_ex = np.zeros((nm + 1, nm + 1))
    M_ex[0, 0] = rho * L**3 / 3
    M_ex[0, 1:] = M_ex[1:, 0] = rho * L**2 / (a + 3)
    M_ex[1:, 1:] = rho * L / (a[:, None] + a[None, :] + 3)
    np.testing.assert_allclose(M, M_ex, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------- #
# geometric stiffening
# --------------------------------------------------------------------------- #
LS, RHOS, NMS = 1.1, 0.9, 2


@pytest.fixture(scope="module")
def spinning():
    link = flex_link(LS, RHOS, NMS)
    return build_reference([link], stiffening=True), build_reference([link], stiffening=False)


def _beam_integrals(n=40):
    """Independent integrals Mdd = int rho phi phi^T, XS = int rho x S, and S at the nodes."""
    phi, dphi = poly_modes(LS, NMS)
    xi, wi = np.polynomial.legendre.leggauss(n)
    x, w = LS / 2 * (xi + 1), LS / 2 * wi
    P = np.array([phi(v) for v in x])
    S = []
    for xk in x:
        s = xk / 2 * (xi + 1)
        D = np.array([dphi(v) for v in s])
        S.append((xk / 2 * wi * D.T) @ D)
    S = np.array(S)
    return x, w, P, S


def test_stiffening_changes_h_as_expected(spinning):
    """Spinning link: h_d = thd^2 (XS - Mdd + int rho u S) delta with the whole kinetic energy,
    thd^2 (XS - Mdd) delta with the default truncation; unstiffened -thd^2 Mdd delta."""
    _, soft = spinning
    stiff = build_reference([flex_link(LS, RHOS, NMS)], truncation="kinetic-quartic")
    quad = spinning[0]
    x, w, P, S = _beam_integrals()
    Mdd = RHOS * (w * P.T) @ P
    XS = RHOS * np.einsum("k,k,kab->ab", w, x, S)
    delta = np.array([0.03, -0.02])
    u = -0.5 * np.einsum("a,kab,b->k", delta, S, delta)
    uS = RHOS * np.einsum("k,k,kab->ab", w, u, S)
    for thd in (0.5, 2.0):
        psi, psid = np.r_[0.4, delta], np.r_[thd, 0.0, 0.0]
        h_st, h_soft = stiff.h(psi, psid)[1:], soft.h(psi, psid)[1:]
        np.testing.assert_allclose(h_soft, -(thd**2) * Mdd @ delta, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(
            h_st, thd**2 * ((XS - Mdd) @ delta + uS @ delta), rtol=1e-10, atol=1e-14
        )
        np.testing.assert_allclose(
            quad.h(psi, psid)[1:], thd**2 * (XS - Mdd) @ delta, rtol=1e-10, atol=1e-14
        )
        assert np.abs(h_st - h_soft).max() > 1e-3 * thd**2 * np.abs(delta).max()


def test_stiffening_h_delta_scales_like_thetadot_squared(spinning):
    """Spinning link, zero deflection rate: h_delta is quadratic in thetad, ~linear in delta."""
    for ref in spinning:
        delta = np.array([0.01, 0.005])
        h1 = ref.h(np.r_[0.2, delta], np.r_[1.0, 0, 0])[1:]
        h3 = ref.h(np.r_[0.2, delta], np.r_[3.0, 0, 0])[1:]
        np.testing.assert_allclose(h3, 9 * h1, rtol=1e-10, atol=1e-12 * np.abs(h1).max())
        h_half = ref.h(np.r_[0.2, delta / 2], np.r_[1.0, 0, 0])[1:]
        # (for phi_1 = (x/L)^2 the linear stiffening and softening cancel exactly,
        # so only compare against the overall size of h)
        np.testing.assert_allclose(h_half, h1 / 2, rtol=0, atol=1e-3 * np.abs(h1).max())
        np.testing.assert_allclose(ref.h(np.r_[0.2, 0, 0], np.r_[2.0, 0, 0]), 0.0, atol=1e-13)

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexarm
from flexarm.dynamics import (
    accelerations,
    blocks,
    dynamics,
    flexural_accelerations,
    kinetic_energy,
    potential_energy,
    total_energy,
)
from flexarm.schemes.forward import forward_dynamics
from helpers import built_arm, mixed_arm, random_state, rod

PAPER = "examples/paper.toml"


@pytest.fixture(scope="module")
def paper():
    cfg = flexarm.load(PAPER)
    return cfg, flexarm.build(cfg.arm)


@settings(max_examples=60, deadline=None)
@given(
    q=st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
    d=st.lists(st.floats(-0.05, 0.05), min_size=4, max_size=4),
)
def test_mass_matrix_is_symmetric_positive_definite(q, d):
    """M_s(psi) of eq. (4) is symmetric positive definite for tip deflections up to 5 cm."""
    m = mixed_arm().model
    psi = np.array(q + d)
    M = dynamics(m, psi, np.zeros_like(psi)).M
    assert np.allclose(M, M.T, atol=1e-14)
    assert np.linalg.eigvalsh(M).min() > 0


def closed_form_3link(q, m, L, hub_m=(0, 0, 0), hub_I=(0, 0, 0), pay_m=0.0, pay_I=0.0):
    """Textbook mass matrix of a planar 3R arm of uniform rods (relative joint angles)."""
    q2, q3 = q[1], q[2]
    a1, a2, a3 = L
    m1, m2, m3 = m
    r1, r2, r3 = a1 / 2, a2 / 2, a3 / 2
    I1, I2, I3 = (m1 * a1**2 / 12, m2 * a2**2 / 12, m3 * a3**2 / 12)
    # hubs at joints 2 and 3 and the payload: point masses at the link ends + rotors
    mh2, mh3 = hub_m[1], hub_m[2]
    # lump: link-3 "body" = rod + payload at a3; link-2 body = rod + hub3 at a2; link-1 = rod + hub2
    c2, c3, c23 = np.cos(q2), np.cos(q3), np.cos(q2 + q3)
    # link 3 body: mass M3, first moment s3 about joint 3, inertia J3 about joint 3
    M3 = m3 + pay_m
    s3 = m3 * r3 + pay_m * a3
    J3 = I3 + m3 * r3**2 + pay_m * a3**2 + pay_I + hub_I[2]
    M2 = m2 + mh3
    s2 = m2 * r2 + mh3 * a2
    J2 = I2 + m2 * r2**2 + mh3 * a2**2 + hub_I[1]
    J1 = I1 + m1 * r1**2 + mh2 * a1**2 + hub_I[0]
    s1 = m1 * r1 + mh2 * a1
    del s1
    M33 = J3
    M23 = J3 + s3 * a2 * c3
    M13 = M23 + s3 * a1 * c23
    M22 = J2 + J3 + M3 * a2**2 + 2 * s3 * a2 * c3
    M12 = M22 + s2 * a1 * c2 + M3 * a1 * a2 * c2 + s3 * a1 * c23
    M11 = (
        J1
        + J2
        + J3
        + (M2 + M3) * a1**2
        + M3 * a2**2
        + 2 * s2 * a1 * c2
        + 2 * M3 * a1 * a2 * c2
        + 2 * s3 * a1 * c23
        + 2 * s3 * a2 * c3
    )
    return np.array([[M11, M12, M13], [M12, M22, M23], [M13, M23, M33]])


def test_rigid_arm_mass_matrix_equals_closed_form():
    """With all links rigid, M_s equals the closed-form planar 3-link mass matrix."""
    L, rhoA = (0.9, 0.7, 0.5), (2.0, 1.5, 1.0)
    hub_m, hub_I = (0.0, 0.4, 0.3), (0.05, 0.02, 0.01)
    b = built_arm(
        [rod(L[i], rhoA[i], hub_mass=hub_m[i], hub_inertia=hub_I[i]) for i in range(3)],
        payload=(0.25, 0.003),
    )
    masses = [L[i] * rhoA[i] for i in range(3)]
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 3)
        M = dynamics(b.model, q, np.zeros(3)).M
        ref = closed_form_3link(q, masses, L, hub_m, hub_I, 0.25, 0.003)
        assert np.allclose(M, ref, rtol=1e-12, atol=1e-12)


def _reference_for(b, stiffening=True, n_particles=12):
    from sympy_reference import RefLink, build_reference

    links = []
    for _i, (link, ms) in enumerate(zip(b.spec.links, b.modesets, strict=False)):
        if ms is None:
            links.append(
                RefLink(
                    L=link.length,
                    rhoA=link.rhoA,
                    hub_mass=link.hub_mass,
                    hub_inertia=link.hub_inertia,
                )
            )
        else:
            links.append(
                RefLink(
                    L=link.length,
                    rhoA=link.rhoA,
                    n_modes=ms.n,
                    phi=lambda x, ms=ms: ms.shape(np.atleast_1d(x))[:, 0],
                    dphi=lambda x, ms=ms: ms.shape(np.atleast_1d(x), 1)[:, 0],
                    hub_mass=link.hub_mass,
                    hub_inertia=link.hub_inertia,
                )
            )
    return build_reference(
        links,
        b.spec.payload.mass,
        b.spec.payload.inertia,
        gravity=b.spec.gravity,
        stiffening=stiffening,
        n_particles=n_particles,
        truncation=b.spec.truncation,
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    ("order", "n_modes", "truncation"),
    [
        ("rigid-flexible", 1, "quadratic"),
        ("rigid-flexible", 2, "quadratic"),
        ("flexible-rigid", 2, "quadratic"),
        ("flexible-rigid", 2, "kinetic-quartic"),
    ],
)
def test_matches_independent_sympy_kane_derivation(order, n_modes, truncation):
    """M_s, velocity terms and gravity equal sympy's KanesMethod derivation to 1e-9.

    For the default truncation the reference subtracts the Lagrange equations of the
    particles' kinetic energy beyond second order in their own link's deflection; flexarm
    drops the T3 and T4 integrals.  Two derivations of one Lagrangian.
    """
    a = rod(0.7, 1.2, hub_inertia=0.02)
    f = rod(0.6, 0.8, True, n_modes, EI=30.0, hub_mass=0.3, hub_inertia=0.01)
    links = [a, f] if order == "rigid-flexible" else [f, a]
    b = built_arm(links, payload=(0.2, 0.002), gravity=(0.5, -9.81), truncation=truncation)
    ref = _reference_for(b)
    m = b.model
    rng = np.random.default_rng(11)
    for _ in range(5):
        psi, psid = random_state(rng, m.n_q, m.n_f, defl=0.03, rate=2.0)
        dyn = dynamics(m, psi, psid)
        Mr, hr, gr = ref.M(psi), ref.h(psi, psid), ref.Q_gravity(psi)
        assert np.abs(dyn.M - Mr).max() <= 1e-9 * np.abs(Mr).max()
        assert np.abs(dyn.h - hr).max() <= 1e-9 * max(np.abs(hr).max(), 1.0)
        assert np.abs(dyn.g - gr).max() <= 1e-9 * np.abs(gr).max()


def test_paper_blocks_are_consistent(paper):
    """Eqs. (5)-(8): G = U^T, D and M positive definite, K = diag(omega^2 rhoA L) for link 3."""
    cfg, b = paper
    psi = np.r_[np.array(cfg.initial.q), 0.01, -0.002]
    bl = blocks(b.model, psi, np.r_[0.3, -0.2, 0.1, 0.05, 0.0])
    assert np.allclose(bl.G, bl.U.T)
    assert np.linalg.eigvalsh(bl.D).min() > 0 and np.linalg.eigvalsh(bl.M).min() > 0
    ms = b.modesets[2]
    link = cfg.arm.links[2]
    assert np.allclose(np.diag(bl.K), ms.omega**2 * link.rhoA * link.length, rtol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
@pytest.mark.parametrize("stiffening", [True, False])
def test_free_motion_conserves_energy(gravity, stiffening):
    """No torque, no damping: T + V drifts less than 1e-6 (relative) over 3 s.

    Two flexible links (2 modes each, 1.7-78 Hz), hubs, a payload: every coupling term of the
    model is exercised; with stiffening on, the foreshortening terms too.  (The paper's arm,
    whose 26 Hz mode makes the integration 10x longer, is in benchmarks/energy_drift.py.)
    """
    b = built_arm(
        [
            rod(0.8, 1.5, True, 2, EI=4.0, hub_inertia=0.01),
            rod(0.6, 1.0, hub_mass=0.4, hub_inertia=0.02),
            rod(0.5, 0.7, True, 2, EI=2.0, hub_mass=0.3, hub_inertia=0.01),
        ],
        payload=(0.2, 0.002),
        gravity=gravity,
        stiffening=stiffening,
    )
    m = b.model
    psi0 = np.r_[0.3, -0.5, 0.8, 0.01, 0.001, 0.01, 0.0]
    psid0 = np.r_[0.5, -0.8, 1.2, 0.0, 0.0, 0.0, 0.0]
    t = np.linspace(0.0, 3.0, 31)
    _, psi, psid = forward_dynamics(m, psi0, psid0, t, rtol=1e-8, atol=1e-10)
    E = np.array([total_energy(m, p, v) for p, v in zip(psi, psid, strict=False)])
    scale = kinetic_energy(m, psi0, psid0) + abs(potential_energy(m, psi0))
    assert np.max(np.abs(E - E[0])) / scale < 1e-6
    # and the arm really moved and vibrated
    assert np.ptp(psi[:, 0]) > 0.3 and np.max(np.abs(psi[:, 3])) > 1e-2


def test_stiffening_switch_removes_only_the_foreshortening_terms():
    """One link spinning at delta' = 0: h_delta(stiff) - h_delta(soft) = w^2 int rhoA x S delta.

    Exactly so with the default (quadratic) truncation, the Kane-Ryan-Banerjee stiffening;
    the kinetic-quartic model adds cubic terms, of relative size ~ |delta|^2 / L^2.
    """
    off = built_arm([rod(1.0, 1.0, True, 3, EI=10.0)], stiffening=False)
    d = np.array([0.01, -0.003, 0.001])
    w = 2.5
    psi, psid = np.r_[0.3, d], np.r_[w, 0.0, 0.0, 0.0]
    h_off = dynamics(off.model, psi, psid).h[1:]
    I = off.integrals[0]
    assert np.allclose(h_off, -(w**2) * I.Mpp @ d, rtol=1e-12)
    lin = w**2 * I.XS @ d
    on = built_arm([rod(1.0, 1.0, True, 3, EI=10.0)], stiffening=True)
    h_on = dynamics(on.model, psi, psid).h[1:]
    assert np.allclose(h_on - h_off, lin, rtol=1e-12, atol=1e-12 * np.abs(lin).max())
    quartic = built_arm([rod(1.0, 1.0, True, 3, EI=10.0)], truncation="kinetic-quartic")
    h_q = dynamics(quartic.model, psi, psid).h[1:]
    cubic = h_q - h_on
    assert 0 < np.abs(cubic).max() < 2e-3 * np.abs(lin).max()


def test_deluca_siciliano_link_frequencies_from_the_model_file():
    """De Luca & Siciliano (1991): clamped-loaded modes give 0.48, 1.80 and 2.18, 15.91 Hz."""
    cfg = flexarm.load("examples/two_link_deluca.toml")
    b = flexarm.build(cfg.arm)
    f1, f2 = (np.round(ms.frequency_hz, 2) for ms in b.modesets)
    assert list(f1) == [0.48, 1.80]
    assert list(f2) == [2.18, 15.91]


def test_forward_dynamics_of_a_rigid_pendulum_matches_its_period():
    """A rigid rod pendulum, small swing: period 2 pi sqrt(2 L / (3 g))."""
    b = built_arm([rod(0.8, 1.0)], gravity=(0.0, -9.81))
    T = 2 * np.pi * np.sqrt(2 * 0.8 / (3 * 9.81))
    t = np.linspace(0, T, 201)
    _, psi, _ = forward_dynamics(b.model, np.array([-np.pi / 2 + 1e-3]), np.zeros(1), t)
    assert abs(psi[-1, 0] - psi[0, 0]) < 1e-8
    assert abs(psi[100, 0] - (-np.pi / 2 - 1e-3)) < 1e-8


def test_accelerations_solve_eq4(paper):
    """psi'' from forward dynamics satisfies M psi'' + h + C psi' + K psi = [tau; 0] + g."""
    cfg, b = paper
    m = b.model
    rng = np.random.default_rng(5)
    psi, psid = random_state(rng, 3, 2)
    tau = rng.normal(size=3)
    acc = accelerations(m, psi, psid, tau)
    dyn = dynamics(m, psi, psid)
    lhs = dyn.M @ acc + dyn.h
    lhs[3:] += m.K @ psi[3:] + m.C @ psid[3:]
    assert np.allclose(lhs, np.r_[tau, 0, 0] + dyn.g, atol=1e-9)
    # and prescribed-motion form (8) gives the same flexural acceleration
    ddd = flexural_accelerations(m, psi[:3], psid[:3], acc[:3], psi[3:], psid[3:])
    assert np.allclose(ddd, acc[3:], atol=1e-9)

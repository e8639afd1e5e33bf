import numpy as np
import pytest

import flexarm
from flexarm import kinematics as kin
from helpers import mixed_arm, random_state

PAPER = "examples/paper.toml"


@pytest.fixture(scope="module")
def paper():
    cfg = flexarm.load(PAPER)
    return cfg, flexarm.build(cfg.arm)


def test_forward_kinematics_of_the_paper_start_pose(paper):
    """Eq. (1) at q(0) = (75, -150, 60) deg equals the sum of the link vectors."""
    cfg, b = paper
    q = np.array(cfg.initial.q)
    th = np.cumsum(q)
    expect = np.array([np.sum(np.cos(th)), np.sum(np.sin(th))])
    assert np.allclose(kin.forward(b.model, q), expect, atol=1e-14)
    assert np.allclose(kin.joint_positions(b.model, q)[-1], expect, atol=1e-14)


def test_jacobian_matches_finite_differences(paper):
    """Eq. (2): J = d xi / d q, checked by central differences at random poses."""
    _, b = paper
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(-np.pi, np.pi, 3)
        J = kin.jacobian(b.model, q)
        h = 1e-6
        Jfd = np.column_stack(
            [
                (kin.forward(b.model, q + h * e) - kin.forward(b.model, q - h * e)) / (2 * h)
                for e in np.eye(3)
            ]
        )
        assert np.allclose(J, Jfd, atol=1e-9)


def test_jdot_qdot_matches_finite_differences(paper):
    """Eq. (2): J' q' equals d/dt (J(q(t))) q' along q(t) = q + t q'."""
    _, b = paper
    rng = np.random.default_rng(2)
    for _ in range(5):
        q, qd = rng.uniform(-np.pi, np.pi, 3), rng.uniform(-2, 2, 3)
        h = 1e-6
        fd = (kin.jacobian(b.model, q + h * qd) - kin.jacobian(b.model, q - h * qd)) @ qd / (2 * h)
        assert np.allclose(kin.jacobian_dot_qd(b.model, q, qd), fd, atol=1e-8)


def test_tip_jacobian_with_flexural_columns_matches_finite_differences():
    """The deformed tip's Jacobian w.r.t. [q; delta] splits a tip motion into rigid and elastic."""
    b = mixed_arm()
    m = b.model
    rng = np.random.default_rng(3)
    psi, _ = random_state(rng, m.n_q, m.n_f, defl=0.05)
    Jt = kin.tip_jacobian(m, psi)
    h = 1e-6
    n = psi.size
    fd = np.column_stack(
        [
            (kin.tip_position(m, psi + h * e) - kin.tip_position(m, psi - h * e)) / (2 * h)
            for e in np.eye(n)
        ]
    )
    assert np.allclose(Jt, fd, atol=1e-8)
    # with zero deflection, the joint columns are the rigid J of eq. (2)
    psi0 = psi.copy()
    psi0[m.n_q :] = 0
    assert np.allclose(
        kin.tip_jacobian(m, psi0)[:, : m.n_q], kin.jacobian(m, psi0[: m.n_q]), atol=1e-12
    )


def test_mvr_bounds_and_manipulability(paper):
    """Eq. (28): sigma_m <= |J q'| / |q'| <= sigma_1 for q' in the row space; w = prod sigma."""
    _, b = paper
    rng = np.random.default_rng(4)
    q = rng.uniform(-np.pi, np.pi, 3)
    J = kin.jacobian(b.model, q)
    s = kin.singular_values(J)
    assert np.isclose(kin.manipulability(J), np.prod(s), rtol=1e-12)
    assert np.isclose(kin.condition_number(J), s[0] / s[-1])
    Jp = np.linalg.pinv(J)
    for _ in range(20):
        xd = rng.normal(size=2)
        qd = Jp @ xd  # minimum-norm joint rate
        r = np.linalg.norm(xd) / np.linalg.norm(qd)
        assert s[-1] * (1 - 1e-12) <= r <= s[0] * (1 + 1e-12)


def test_global_conditioning_index_is_one_for_isotropic_and_small_near_singular(paper):
    """GCI is the mean of 1/cond(J): in (0, 1], and it drops near the stretched-out singularity."""
    _, b = paper
    good = kin.global_conditioning_index(b.model, np.array([[0.3, 1.9, 1.9]]))
    bad = kin.global_conditioning_index(b.model, np.array([[0.3, 0.01, 0.01]]))
    assert 0 < bad < 0.05 < good <= 1.0


def test_deformed_centreline_ends_at_the_deformed_tip():
    """The deformed link samples end at O_{n+1}; with delta = 0 they lie on the rigid links."""
    b = mixed_arm()
    m = b.model
    rng = np.random.default_rng(5)
    psi, _ = random_state(rng, m.n_q, m.n_f, defl=0.05)
    from flexarm.beam import S_at

    xs = [np.linspace(0, m.L[i], 7)[1:] for i in range(m.n_links)]
    pairs = list(zip(b.modesets, xs, strict=True))
    phis = [ms.shape(x) if ms else np.zeros((0, x.size)) for ms, x in pairs]
    Ss = [S_at(ms, x) if ms else np.zeros((0, 0, x.size)) for ms, x in pairs]
    pts = kin.link_points(m, psi, phis, Ss, xs)
    assert np.allclose(pts[-1], kin.tip_position(m, psi), atol=1e-12)
    psi0 = psi.copy()
    psi0[m.n_q :] = 0
    pts0 = kin.link_points(m, psi0, phis, Ss, xs)
    assert np.allclose(pts0[-1], kin.forward(m, psi[: m.n_q]), atol=1e-12)


def test_points_on_a_link_in_the_base_frame():
    """BuiltArm.points: x = 0 is the joint, x = L the next (deformed) one; rigid links straight."""
    b = mixed_arm()
    m = b.model
    rng = np.random.default_rng(8)
    psi, _ = random_state(rng, m.n_q, m.n_f, defl=0.05)
    for i in range(m.n_links):
        p = kin.points(b, psi, i, np.array([0.0, m.L[i]]))
        ch = kin.chain(m, psi, psi, rates=False)
        assert np.allclose(p[0], ch.O[i], atol=1e-12)
        assert np.allclose(p[1], ch.O[i + 1], atol=1e-12)
    mid = kin.points(b, psi, 1, np.linspace(0, m.L[1], 5))  # link 2 is rigid: collinear points
    d = mid - mid[0]
    assert np.allclose(d[:, 0] * d[-1, 1] - d[:, 1] * d[-1, 0], 0, atol=1e-12)
    with pytest.raises(flexarm.InvalidConfig, match="link must be in 0..2"):
        kin.points(b, psi, 3, [0.0])


def test_positions_without_rates_match_the_full_chain_and_the_rigid_closed_form():
    """positions_into's O and theta equal chain()'s; at delta = 0 the joints lie on eq. (1)."""
    b = mixed_arm()
    m = b.model
    rng = np.random.default_rng(6)
    pw = kin.positions_work(m)
    for _ in range(3):
        psi, psid = random_state(rng, m.n_q, m.n_f, defl=0.05)
        q, d = psi[: m.n_q], psi[m.n_q :]
        kin.positions_into(m, q, d, pw)
        full = kin.chain(m, psi, psid)
        assert np.array_equal(pw[1], full.O) and np.array_equal(pw[5], full.theta)
        kin.positions_into(m, q, np.zeros_like(d), pw)
        assert np.allclose(pw[1], kin.joint_positions(m, q), atol=1e-14)
        assert np.allclose(pw[5], np.cumsum(q), atol=1e-14)

"""The spatial core (``flexarm.spatial``): a 3-D chain of revolute joints with flexible beams.

Checked against Pinocchio (the rigid arm), the analytic cantilever and torsion frequencies, its
own energy (conserved in free motion; the work identity of the velocity terms), finite
differences of its kinematics, the planar model (``flexarm.dynamics``, with and without
``stiffening``) for planar arms, and a brute-force kinetic energy of the foreshortened beam.
The spatial recursion runs compiled here; the planar model it is compared with runs in a
subprocess with ``FLEXARM_JIT=0``.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from flexarm.beam import clamped_free_roots
from flexarm.exceptions import InvalidConfig
from flexarm.spatial import Beam, RigidBody, SpatialArm
from flexarm.spatial import dynamics as sd

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"
FLEX = {"link3": None, "link5": None}  # 2 bending modes per plane and 1 torsion mode each


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def _state(arm: SpatialArm, rng: np.random.Generator, scale: float = 0.01):
    psi = np.concatenate(
        [rng.uniform(-math.pi, math.pi, arm.n_q), scale * rng.normal(size=arm.n_f)]
    )
    psid = np.concatenate([rng.normal(size=arm.n_q), 10 * scale * rng.normal(size=arm.n_f)])
    return psi, psid


@pytest.fixture(scope="module")
def seven():
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    return import_spatial_urdf(SEVEN), import_spatial_urdf(SEVEN, flexible=FLEX)


def _soft_arm(gravity=(0.0, 0.0, -9.81), n_bend: int = 2, stiffening: bool = True) -> SpatialArm:
    """Three joints (z, y and a tilted axis), a soft flexible middle body (n_bend bending modes
    per plane, 1 torsion mode) carrying an off-axis rigid body, so that bending, twist and the
    joints couple.  (The third axis is tilted off the beam's: about the beam's own axis, the
    free twist of the beam would have only its sections' inertia, a 440 rad/s mode.)"""
    L, rhoA = 0.5, 0.4
    beam = Beam.clamped_free(L, rhoA, EIy=6.0, EIz=3.0, GJ=4.0, rhoIp=2e-4, n_bend=n_bend,
                             n_torsion=1, stiffening=stiffening)  # fmt: skip
    I1 = np.diag([0.01, 0.012, 0.008])
    return SpatialArm(
        axes=np.array([[0, 0, 1.0], [0, 1.0, 0], [0.6, 0, 0.8]]),
        R0=np.array([np.eye(3), np.eye(3), np.eye(3)]),
        p0=np.array([[0, 0, 0.1], [0.05, 0, 0.2], [0, 0, 0]]),
        bodies=(
            RigidBody(1.0, np.array([0.02, 0.0, 0.05]), I1),
            RigidBody(0.3, np.array([0.05, 0.01, 0.0]), 0.5 * I1),
            RigidBody(0.5, np.array([0.05, 0.06, 0.02]), np.diag([2e-3, 1.5e-3, 1e-3])),
        ),
        beams=(None, beam, None),
        payload=RigidBody(0.2, np.array([0.1, 0.0, 0.03]), np.diag([1e-4, 1e-4, 1e-4])),
        tip=np.array([0.12, 0.0, 0.03]),
        gravity=np.asarray(gravity, dtype=float),
    )


# --------------------------------------------------------------------------- (a) Pinocchio
def _pinocchio(q: np.ndarray, v: np.ndarray, path: Path = SEVEN):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q).copy()
    nle = pin.nonLinearEffects(model, data, q, v).copy()
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    fid = model.getFrameId("tool0")
    tip = data.oMf[fid].translation.copy()
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3].copy()
    # pin: M a + nle = tau, nle = C v + g_pin, g_pin = -(generalised gravity force)
    return M, nle - g, -g, tip, J


def test_the_rigid_seven_dof_is_pinocchios(seven):
    """M, h (Coriolis and centrifugal) and g at 20 random states, the tip and its Jacobian,
    against Pinocchio's CRBA, RNEA and frame kinematics on the same URDF: to 1e-10; the same
    for the joint block of the flexible arm at zero deflection (its body frames are turned
    along the tubes, its tip reached through the beams' tip frames)."""
    rigid, flex = seven
    assert rigid.n == 7 and rigid.n_f == 0
    rng = np.random.default_rng(11)
    worst = np.zeros(10)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 7)
        v = rng.normal(scale=2.0, size=7)
        M, h, g, tip, J = _pinocchio(q, v)
        t = sd.terms(rigid, q, v)
        # the flexible arm at zero deflection and modal rates has the same rigid dynamics:
        # its URDF inertials hold the whole bodies, beams included
        z = np.zeros(flex.n_f)
        tf = sd.terms(flex, np.concatenate([q, z]), np.concatenate([v, z]))
        errs = [
            _rel(t.M, M), _rel(t.h, h), _rel(t.g, g),
            _rel(tf.M[:7, :7], M), _rel(tf.h[:7], h), _rel(tf.g[:7], g),
            _rel(sd.forward_kinematics(rigid, q).tip, tip), _rel(sd.jacobian(rigid, q), J),
            _rel(sd.forward_kinematics(flex, np.concatenate([q, z])).tip, tip),
            _rel(sd.jacobian(flex, np.concatenate([q, z]))[:, :7], J),
        ]  # fmt: skip
        worst = np.maximum(worst, errs)
    assert np.all(worst < 1e-10), worst


def test_the_seven_dof_urdf_is_read(seven):
    """Two flexible tubes, each 2 + 2 bending and 1 torsion mode: 7 + 10 coordinates; every
    link's mass is the URDF's (the beams' own mass subtracted from their link's rigid part)."""
    rigid, flex = seven
    assert flex.n_q == 7 and flex.n_f == 10
    assert [b.n if b else 0 for b in flex.beams] == [0, 0, 5, 0, 5, 0, 0]
    total = sum(b.mass for b in rigid.bodies)
    total_f = sum(b.mass for b in flex.bodies) + sum(b.mass for b in flex.beams if b)
    assert total_f == pytest.approx(total, rel=1e-12)
    assert rigid.names[2] == "link3"
    beam = flex.beams[2]
    assert beam.L == pytest.approx(math.hypot(0.02, 0.40), rel=1e-12)
    # aluminium tube 60/52 mm
    A = math.pi / 4 * (0.06**2 - 0.052**2)
    assert beam.rhoA == pytest.approx(2700 * A, rel=1e-12)
    assert beam.EIy == pytest.approx(70e9 * math.pi / 64 * (0.06**4 - 0.052**4), rel=1e-12)


# --------------------------------------------------------------------------- (b) frequencies
def test_a_locked_cantilever_has_the_analytic_frequencies():
    """One beam clamped at a locked joint (the flexural block of M and K at q = 0): 4 bending
    modes per plane with E I_y != E I_z give the clamped-free (beta L)^2 sqrt(EI / (rhoA L^4))
    in each plane, 3 torsion modes (2k - 1) pi / (2 L) sqrt(G J / (rho I_p)): to 0.1 %."""
    E, G, rho = 70e9, 26e9, 2700.0
    b, h, L = 0.02, 0.008, 0.7  # width along y, height along z
    A, Iz, Iy = b * h, h * b**3 / 12, b * h**3 / 12
    J = 0.5 * (Iy + Iz)  # any torsion constant (the check is GJ against rho Ip)
    beam = Beam.clamped_free(L, rho * A, E * Iy, E * Iz, G * J, rho * (Iy + Iz), 4, 3)
    arm = SpatialArm(
        axes=np.array([[0.0, 0.0, 1.0]]), R0=np.eye(3)[None], p0=np.zeros((1, 3)),
        bodies=(RigidBody(),), beams=(beam,), gravity=np.zeros(3),
    )  # fmt: skip
    M = sd.mass_matrix(arm, np.zeros(arm.n))[1:, 1:]
    K = arm.stiffness()[1:, 1:]
    z = clamped_free_roots(4)
    expect = {
        "y": z**2 * math.sqrt(E * Iz / (rho * A * L**4)),
        "z": z**2 * math.sqrt(E * Iy / (rho * A * L**4)),
        "t": (2 * np.arange(1, 4) - 1) * math.pi / (2 * L) * math.sqrt(G * J / (rho * (Iy + Iz))),
    }
    blocks = {"y": slice(0, 4), "z": slice(4, 8), "t": slice(8, 11)}
    worst = 0.0
    for key, s in blocks.items():
        w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M[s, s], K[s, s])).real))
        worst = max(worst, _rel(w, expect[key]))
    assert worst < 1e-3, worst
    assert worst < 1e-9  # the shapes are the exact eigenfunctions: the error is rounding
    # the three families do not couple, and the whole block has their union
    w_all = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real))
    assert _rel(w_all, np.sort(np.concatenate(list(expect.values())))) < 1e-9
    assert expect["y"][0] != pytest.approx(expect["z"][0], rel=0.1)  # the planes differ


# --------------------------------------------------------------------------- (c) energy
def test_the_mass_matrix_is_symmetric_positive_definite(seven):
    _, flex = seven
    rng = np.random.default_rng(3)
    for arm in (flex, _soft_arm()):
        for _ in range(10):
            psi, _ = _state(arm, rng, 0.02)
            M = sd.mass_matrix(arm, psi)
            assert np.array_equal(M, M.T)
            assert np.linalg.eigvalsh(M)[0] > 0


def test_the_velocity_terms_do_the_work_identity(seven):
    """psi'^T dM/dt psi' = 2 psi'^T h (h the velocity-product terms of a Lagrangian system),
    dM/dt by central differences along psi': to 1e-7 relative."""
    _, flex = seven
    rng = np.random.default_rng(5)
    worst = 0.0
    for arm in (flex, _soft_arm()):
        for _ in range(5):
            psi, psid = _state(arm, rng, 0.02)
            eps = 1e-6
            Md = (sd.mass_matrix(arm, psi + eps * psid) - sd.mass_matrix(arm, psi - eps * psid)) / (
                2 * eps
            )
            lhs = float(psid @ Md @ psid)
            rhs = 2.0 * float(psid @ sd.terms(arm, psi, psid).h)
            worst = max(worst, abs(lhs - rhs) / abs(rhs))
    assert worst < 1e-7, worst


def test_the_gravity_forces_and_the_jacobian_are_derivatives(seven):
    """g = -dV_gravity/dpsi and the tip Jacobian = d tip / dpsi (modal columns included), by
    central differences: to 1e-7 relative."""
    _, flex = seven
    rng = np.random.default_rng(8)
    for arm in (flex, _soft_arm()):
        psi, psid = _state(arm, rng, 0.02)
        K = arm.stiffness()
        eps = 1e-6
        dV = np.zeros(arm.n)
        dtip = np.zeros((3, arm.n))
        for k in range(arm.n):
            e = np.zeros(arm.n)
            e[k] = eps
            dV[k] = (sd.potential_energy(arm, psi + e) - sd.potential_energy(arm, psi - e)) / (
                2 * eps
            )
            dtip[:, k] = (
                sd.forward_kinematics(arm, psi + e).tip - sd.forward_kinematics(arm, psi - e).tip
            ) / (2 * eps)
        t = sd.terms(arm, psi, psid)
        assert _rel(dV, K @ psi - t.g) < 1e-7
        assert _rel(dtip, sd.jacobian(arm, psi)) < 1e-7


@pytest.mark.parametrize(
    ("gravity", "stiffening", "n_bend", "scale"),
    [((0.0, 0.0, 0.0), False, 1, 0.01), ((0.0, 0.0, -9.81), False, 1, 0.01),
     ((0.0, 0.0, 0.0), True, 1, 0.01), ((0.0, 0.0, -9.81), True, 2, 0.03)],
)  # fmt: skip
def test_free_motion_conserves_energy(gravity, stiffening, n_bend, scale):
    """M psi'' = -bias integrated 0.5 s without and with gravity (DOP853, rtol 1e-9, atol
    1e-11) from a random state of the soft arm (one or two bending modes per plane, one torsion
    mode), without and with the foreshortening: the total energy drifts less than 1e-7 of the
    initial kinetic plus strain energy (the gravity potential's zero is arbitrary)."""
    t_end = 0.5
    arm = _soft_arm(gravity, n_bend=n_bend, stiffening=stiffening)
    rng = np.random.default_rng(2)
    psi0, psid0 = _state(arm, rng, scale)
    n = arm.n

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        psi, psid = y[:n], y[n:]
        t = sd.terms(arm, psi, psid)
        acc = np.linalg.solve(t.M, -(t.h - t.g + t.K @ psi))
        return np.concatenate([psid, acc])

    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([psi0, psid0]), method="DOP853",
                    rtol=1e-9, atol=1e-11)  # fmt: skip
    assert sol.success
    E0, E1 = (sd.total_energy(arm, y[:n], y[n:]) for y in sol.y.T[[0, -1]])
    scale = sd.kinetic_energy(arm, psi0, psid0) + 0.5 * psi0 @ arm.stiffness() @ psi0
    assert abs(E1 - E0) < 1e-7 * scale, (E0, E1, scale)
    # the joints turned and every mode moved
    assert np.all(np.ptp(sol.y[:n], axis=1) > 1e-3)


def test_a_prismatic_joint_conserves_energy():
    """The soft arm with its second joint sliding along its axis instead of turning (the
    flexible body on the slide), under gravity, with the foreshortening: free motion over
    0.5 s conserves the energy to 1e-7 as the revolute arm does.  The slide's Coriolis term
    ``2 omega x u q'`` and its column of ``J_v`` enter h and M; an error in either drifts."""
    from dataclasses import replace

    arm = replace(_soft_arm(n_bend=1), prismatic=(False, True, False))
    assert arm.prismatic == (False, True, False)
    rng = np.random.default_rng(5)
    psi0, psid0 = _state(arm, rng, 0.01)
    psi0[1] = 0.1  # 0.1 m along the slide
    n = arm.n

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        t = sd.terms(arm, y[:n], y[n:])
        return np.concatenate([y[n:], np.linalg.solve(t.M, -(t.h - t.g + t.K @ y[:n]))])

    sol = solve_ivp(rhs, (0.0, 0.5), np.concatenate([psi0, psid0]), method="DOP853",
                    rtol=1e-9, atol=1e-11)  # fmt: skip
    assert sol.success
    E0, E1 = (sd.total_energy(arm, y[:n], y[n:]) for y in sol.y.T[[0, -1]])
    scale = sd.kinetic_energy(arm, psi0, psid0) + 0.5 * psi0 @ arm.stiffness() @ psi0
    assert abs(E1 - E0) < 1e-7 * scale, (E0, E1, scale)
    assert np.ptp(sol.y[1]) > 1e-2  # the slide moved
    with pytest.raises(InvalidConfig, match="prismatic must be 3 flags"):
        replace(arm, prismatic=(True,))


def test_a_prismatic_urdf_joint_is_pinocchios(tmp_path):
    """The 7-DoF URDF with its fourth joint made prismatic (a slide along its y axis): M, h,
    g, the tip and its Jacobian at 10 random states against Pinocchio's to 1e-10; its
    position limits are read in metres."""
    pytest.importorskip("pinocchio")
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf, joint_limits

    text = SEVEN.read_text()
    head = '<joint name="joint4" type="revolute">'
    assert head in text
    text = text.replace(head, '<joint name="joint4" type="prismatic">')
    old = '<limit lower="-2.09" upper="2.09" velocity="2.27" effort="176"/>'
    text = text.replace(old, '<limit lower="-0.2" upper="0.3" velocity="0.5" effort="400"/>')
    path = tmp_path / "slide.urdf"
    path.write_text(text)
    arm = import_spatial_urdf(path, flexible={}, gravity=(0.0, 0.0, -9.81))
    assert arm.prismatic == (False, False, False, True, False, False, False)
    lim = joint_limits(path)
    assert lim.q_min[3] == -0.2 and lim.q_max[3] == 0.3
    rng = np.random.default_rng(3)
    worst = np.zeros(5)
    for _ in range(10):
        q = rng.uniform(-math.pi, math.pi, 7)
        q[3] = rng.uniform(-0.2, 0.3)
        v = rng.normal(scale=2.0, size=7)
        M, h, g, tip, J = _pinocchio(q, v, path)
        t = sd.terms(arm, q, v)
        fk = sd.forward_kinematics(arm, q).tip
        errs = [_rel(t.M, M), _rel(t.h, h), _rel(t.g, g), _rel(fk, tip),
                _rel(sd.jacobian(arm, q), J)]  # fmt: skip
        worst = np.maximum(worst, errs)
    assert np.all(worst < 1e-10), worst


def _brute_energies(arm: SpatialArm, psi: np.ndarray, psid: np.ndarray,
                    eps: float = 1e-5) -> tuple[float, float]:  # fmt: skip
    """``(T, V_gravity)`` of the arm from its mass elements by brute force, each beam's own
    kinetic energy to second order in its deflection (the consistent truncation).

    The frames are composed afresh (Rodrigues), every Gauss node a point mass at
    ``[x + lam u, mu v, mu w]`` (``u`` from :func:`flexarm.beam.S_at`, the tip exact), the
    velocities central differences in time.  A node's energy is quadratic in ``lam``, and its
    terms in ``lam`` alone, times 1 and ``x``, are those the truncation keeps: ``T(0, 1) +
    (T(1, 0) - T(-1, 0)) / 2``."""
    from flexarm.beam import S_at
    from flexarm.spatial.chain import rotation

    def elements(p: np.ndarray, lam: float, mu: float) -> list[tuple]:
        out: list[tuple] = []
        R, o, nq = np.eye(3), np.zeros(3), arm.n_q
        for i in range(nq):
            o = o + R @ arm.p0[i]
            R = R @ arm.R0[i] @ rotation(arm.axes[i], p[i])
            b = arm.bodies[i]
            out.append(("rigid", b.mass, o + R @ b.com, R, b.inertia))
            beam = arm.beams[i]
            if beam is None:
                continue
            d = p[nq + arm.off[i] : nq + arm.off[i] + beam.n]
            v, w, th = (c.T @ d for c in beam.shapes[0])
            u, uL = np.zeros(beam.x.size), 0.0
            for ms, lo in ((beam.modes_y, 0), (beam.modes_z, beam.n_y)):
                if ms is not None and beam.stiffening:
                    dc = d[lo : lo + ms.n]
                    u -= 0.5 * np.einsum("a,abq,b->q", dc, S_at(ms, beam.x), dc)
                    uL -= 0.5 * dc @ S_at(ms, beam.L)[:, :, 0] @ dc
            for q in range(beam.x.size):
                pq = np.array([beam.x[q] + lam * u[q], mu * v[q], mu * w[q]])
                out.append(("point", beam.rhoA * beam.w[q], o + R @ pq))
                out.append(("section", beam.rhoIp * beam.w[q], R, th[q]))
            T = beam.tip
            o = o + R @ np.array([beam.L + uL, T[0, 0] @ d, T[0, 1] @ d])
            R = (R @ rotation([0, 0, 1.0], T[1, 0] @ d) @ rotation([0, 1.0, 0], -(T[1, 1] @ d))
                 @ rotation([1.0, 0, 0], T[0, 2] @ d))  # fmt: skip
        b = arm.payload
        out.append(("rigid", b.mass, o + R @ b.com, R, b.inertia))
        return out

    def omega(Ra: np.ndarray, Rb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Rm = 0.5 * (Ra + Rb)
        W = (Ra - Rb) / (2 * eps) @ Rm.T
        return Rm, np.array([W[2, 1], W[0, 2], W[1, 0]])

    def kinetic(lam: float, mu: float) -> float:
        E = 0.0
        for x, y in zip(elements(psi + eps * psid, lam, mu), elements(psi - eps * psid, lam, mu),
                        strict=True):  # fmt: skip
            if x[0] == "section":
                Rm, om = omega(x[2], y[2])
                E += 0.5 * x[1] * (om @ Rm[:, 0] + (x[3] - y[3]) / (2 * eps)) ** 2
                continue
            r = (x[2] - y[2]) / (2 * eps)
            E += 0.5 * x[1] * r @ r
            if x[0] == "rigid":
                Rm, om = omega(x[3], y[3])
                E += 0.5 * om @ Rm @ x[4] @ Rm.T @ om
        return E

    V = -sum(e[1] * arm.gravity @ e[2] for e in elements(psi, 1.0, 1.0) if e[0] != "section")
    return kinetic(0.0, 1.0) + 0.5 * (kinetic(1.0, 0.0) - kinetic(-1.0, 0.0)), float(V)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4])
def test_the_foreshortened_beam_is_the_brute_force_one(seed):
    """The soft arm with stiffening (two bending modes per plane, one torsion mode; large
    deflections, so that the foreshortening changes M by tens of per cent): M by polarisation
    of the brute-force truncated kinetic energy (:func:`_brute_energies`) and its gravity
    potential, at a random state (one per seed), to 1e-7 (the central differences); h from M
    by Lagrange's equations (``h = M' psi' - 1/2 psi'^T dM/dpsi psi'``, central differences)
    to 1e-8; the tip's ``a_v = J' psi'`` likewise."""
    arm = _soft_arm(n_bend=2)
    off = _soft_arm(n_bend=2, stiffening=False)
    n = arm.n
    E = np.eye(n)
    rng = np.random.default_rng(seed)
    psi, psid = _state(arm, rng, 0.08)
    t = sd.terms(arm, psi, psid)
    Ti = [_brute_energies(arm, psi, E[i])[0] for i in range(n)]
    Mb = np.diag(2.0 * np.array(Ti))
    for i in range(n):
        for j in range(i):
            Mb[i, j] = Mb[j, i] = _brute_energies(arm, psi, E[i] + E[j])[0] - Ti[i] - Ti[j]
    assert _rel(t.M, Mb) < 1e-7
    assert _rel(sd.mass_matrix(off, psi), t.M) > 0.05  # the foreshortening is exercised
    V = _brute_energies(arm, psi, psid)[1]
    assert abs(sd.potential_energy(arm, psi) - 0.5 * psi @ t.K @ psi - V) < 1e-12 * abs(V)
    e = 1e-6
    Md = (sd.mass_matrix(arm, psi + e * psid) - sd.mass_matrix(arm, psi - e * psid)) / (2 * e)
    dT = [0.5 * psid @ (sd.mass_matrix(arm, psi + e * E[k])
                        - sd.mass_matrix(arm, psi - e * E[k])) @ psid / (2 * e)
          for k in range(n)]  # fmt: skip
    assert _rel(t.h, Md @ psid - np.array(dT)) < 1e-8
    assert _rel(sd.terms(off, psi, psid).h, t.h) > 0.05
    Jd = (sd.jacobian(arm, psi + e * psid) - sd.jacobian(arm, psi - e * psid)) / (2 * e)
    assert _rel(sd.tip_map(arm, psi, psid)[2], Jd @ psid) < 1e-8


# --------------------------------------------------------------------------- (d) planar
_PLANAR = textwrap.dedent(
    """
    import dataclasses, sys
    import numpy as np
    import flexarm.config as cfg
    from flexarm.model import build
    from flexarm import dynamics as pd
    out = {}
    for name, stiff in [(a, b) for a in ("paper", "four_link", "two_link_deluca")
                        for b in (False, True)]:
        c = cfg.load(f"{sys.argv[1]}/examples/{name}.toml")
        arm = dataclasses.replace(c.arm, stiffening=stiff, gravity=(0.3, -9.81))
        model = build(arm).model
        n = model.n_q + model.n_f
        rng = np.random.default_rng(4)
        rows = []
        for _ in range(10):
            psi = np.concatenate([rng.uniform(-3, 3, model.n_q), 0.05 * rng.normal(size=model.n_f)])
            psid = rng.normal(size=n)
            d = pd.dynamics(model, psi, psid)
            rows.append([psi.tolist(), psid.tolist(), d.M.tolist(), d.h.tolist(), d.g.tolist(),
                         pd.stiffness(model).tolist(),
                         pd.kinetic_energy(model, psi, psid), pd.potential_energy(model, psi)])
        out[f"{name}:{int(stiff)}"] = rows
    print(__import__("json").dumps(out))
    """
)


def test_a_planar_arm_gives_the_planar_models_dynamics():
    """examples/paper.toml, four_link.toml (a flexible link in the middle, clamped-loaded
    modes) and two_link_deluca.toml (two flexible links, hub masses and inertias, a payload)
    with stiffening = false and true (the foreshortening, the default truncation) and gravity
    in the plane, described as spatial arms (from_planar): M, h, g, K and the energies of the
    planar model at 10 random states each, to 1e-10 (the planar model in a subprocess with
    FLEXARM_JIT=0)."""
    import dataclasses

    import flexarm.config as cfg
    from flexarm.spatial import from_planar

    env = dict(os.environ, FLEXARM_JIT="0", PYTHONPATH=str(ROOT / "src"))
    res = subprocess.run([sys.executable, "-c", _PLANAR, str(ROOT)], capture_output=True,
                         text=True, env=env, check=True, timeout=300)  # fmt: skip
    planar = json.loads(res.stdout)
    worst = 0.0
    assert len(planar) == 6
    for key, rows in planar.items():
        name, stiff = key.split(":")
        c = cfg.load(ROOT / "examples" / f"{name}.toml")
        arm = from_planar(dataclasses.replace(c.arm, stiffening=stiff == "1",
                                              gravity=(0.3, -9.81)))  # fmt: skip
        assert all(b is None or b.stiffening == (stiff == "1") for b in arm.beams)
        for psi, psid, M, h, g, K, T, V in rows:
            t = sd.terms(arm, psi, psid)
            worst = max(
                worst,
                _rel(t.M, np.array(M)),
                _rel(t.h, np.array(h)),
                _rel(t.g, np.array(g)),
                _rel(t.K, np.array(K)),
                abs(sd.kinetic_energy(arm, psi, psid) - T) / abs(T),
                abs(sd.potential_energy(arm, psi) - V) / abs(V),
            )
    assert worst < 1e-10, worst


# --------------------------------------------------------------------------- bad input
def test_bad_input_is_refused_with_the_field_named(tmp_path):
    good = _soft_arm()
    with pytest.raises(InvalidConfig, match=r"axes\[0\] must be a unit vector") as err:
        SpatialArm(np.array([[0, 0, 2.0]]), np.eye(3)[None], np.zeros((1, 3)),
                   (RigidBody(),), (None,))  # fmt: skip
    assert err.value.field == "axes[0]"
    with pytest.raises(InvalidConfig, match="stiffening must be true or false") as err:
        Beam.clamped_free(1.0, 1.0, 1.0, 1.0, stiffening="yes")  # type: ignore[arg-type]
    assert err.value.field == "stiffening"
    import dataclasses

    import flexarm.config as cfg
    from flexarm.spatial import from_planar

    quartic = dataclasses.replace(cfg.load(ROOT / "examples" / "paper.toml").arm,
                                  stiffening=True, truncation="kinetic-quartic")  # fmt: skip
    with pytest.raises(InvalidConfig, match="consistent truncation only") as err:
        from_planar(quartic)
    assert err.value.field == "arm.truncation"
    with pytest.raises(InvalidConfig, match="triangle inequality"):
        RigidBody(1.0, np.zeros(3), np.diag([0.1, 0.1, 1.0]))
    with pytest.raises(InvalidConfig, match="positive semi-definite"):
        RigidBody(1.0, np.zeros(3), np.diag([-0.1, 0.1, 0.1]))
    with pytest.raises(InvalidConfig, match="mass must be a finite number >= 0"):
        RigidBody(-1.0)
    with pytest.raises(InvalidConfig, match=r"R0\[0\] must be a rotation"):
        SpatialArm(np.array([[0, 0, 1.0]]), 2 * np.eye(3)[None], np.zeros((1, 3)),
                   (RigidBody(),), (None,))  # fmt: skip
    with pytest.raises(InvalidConfig, match="EIz must be a finite number > 0"):
        Beam.clamped_free(1.0, 1.0, 1.0, -1.0)
    with pytest.raises(InvalidConfig, match="torsion modes need GJ > 0"):
        Beam.clamped_free(1.0, 1.0, 1.0, 1.0, n_torsion=1)
    with pytest.raises(InvalidConfig, match=r"psi must be 8 finite numbers") as err:
        sd.mass_matrix(good, np.zeros(3))
    assert err.value.field == "psi"


def test_bad_urdfs_are_refused_with_the_link_or_joint_named(tmp_path):
    pytest.importorskip("yourdfpy")
    from flexarm.spatial.urdf import import_spatial_urdf

    text = SEVEN.read_text()
    with pytest.raises(InvalidConfig, match="flexible names links"):
        import_spatial_urdf(SEVEN, flexible={"nope": 2})
    with pytest.raises(InvalidConfig, match="'link2' is flexible but has no <flexarm:beam>"):
        import_spatial_urdf(SEVEN, flexible={"link2": 2})
    p = tmp_path / "floating.urdf"
    p.write_text(text.replace('<joint name="joint4" type="revolute">',
                              '<joint name="joint4" type="floating">'))  # fmt: skip
    with pytest.raises(InvalidConfig, match="joint 'joint4' is floating"):
        import_spatial_urdf(p)
    p = tmp_path / "heavy.urdf"
    p.write_text(text.replace('inner_diameter="0.052"', 'inner_diameter="0.0"', 1))
    with pytest.raises(InvalidConfig, match="URDF mass .* is below its beam's"):
        import_spatial_urdf(p, flexible=FLEX)
    p = tmp_path / "shape.urdf"
    p.write_text(text.replace('shape="tube"', 'shape="ellipse"', 1))
    with pytest.raises(InvalidConfig, match="shape> must be tube, rectangle or direct"):
        import_spatial_urdf(p, flexible=FLEX)


@settings(max_examples=60, deadline=None)
@given(
    axis=st.tuples(*(st.floats(-1.0, 1.0) for _ in range(3))).filter(
        lambda a: sum(x * x for x in a) > 1e-4
    ),
    angle=st.one_of(st.floats(0.0, math.pi), st.sampled_from([0.0, 1e-9, 1e-5, math.pi])),
)
def test_log_rotation_inverts_rotation(axis, angle):
    """``log_rotation(rotation(a, theta)) = theta a`` for theta in [0, pi] (at pi up to the
    sign, both right), to 1e-9 at every angle."""
    from flexarm.spatial.chain import log_rotation, rotation

    a = np.asarray(axis) / np.linalg.norm(axis)
    R = rotation(a, angle)
    r = log_rotation(R)
    if angle > math.pi - 1e-6:
        assert min(np.abs(r - angle * a).max(), np.abs(r + angle * a).max()) < 1e-9
    else:
        np.testing.assert_allclose(r, angle * a, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rotation(r / max(np.linalg.norm(r), 1e-300), np.linalg.norm(r)),
                               R, rtol=0, atol=1e-9)  # fmt: skip

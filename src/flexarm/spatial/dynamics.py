"""Spatial rigid-flexible dynamics by Kane's method, the beams integrated by Gauss quadrature.

The equations of motion of a :class:`~flexarm.spatial.chain.SpatialArm` have the planar
model's form, eq. (4) of the paper (:mod:`flexarm.dynamics`)::

    M(psi) psi'' + h(psi, psi') + K psi = [tau; 0] + g(psi)

with ``psi = [q; delta]``.  :func:`bias` is ``h - g + K psi``, so that free motion is
``M psi'' = -bias``; :func:`terms` returns the parts ``(M, h, g, K)`` with the planar signs
(``g`` the generalised gravity force, on the right-hand side).

**Kane's method.**  Every mass element of the arm is either a rigid body (a body's rigid part,
the payload) or a slice of a beam: the Gauss-Legendre node ``x_q`` (weight ``w_q``) of the
beam stands for a point mass ``rhoA w_q`` at the deflected position ``[x_q, v, w]`` and a
section of rotary inertia ``rhoIp w_q`` about the beam axis turning with the twist rate
``theta'(x_q)``.  A forward recursion along the chain (:func:`_recursion`) carries, for each
frame, its orientation and origin, the partial velocities (``J_v = d v / d psi'``,
``J_w = d omega / d psi'``, both 3 x n) and the velocity-product accelerations
``a_v = J_v' psi'``, ``a_w = J_w' psi'`` (the accelerations with ``psi'' = 0``).  With those,
the generalised inertia forces (Kane's equations, eq. (4)) give::

    M = sum m J_v^T J_v + J_w^T I J_w
    h = sum m J_v^T a_v + J_w^T (I a_w + omega x I omega)
    g = sum m J_v^T g_vec

where ``I`` is the element's inertia tensor in the base frame.  The stiffness ``K`` is the
beams' strain energy ``1/2 int (EIz v''^2 + EIy w''^2 + GJ theta'^2)`` in the modes.

**Left out in this step** (docs/spatial.md): the axial foreshortening of the beams and with it
the geometric (centrifugal) stiffening, the bending rotary inertia and shear of the sections
(Euler-Bernoulli), damping, and a compiled kernel.  The model agrees with the planar one built
with ``stiffening = false``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.spatial.chain import Beam, RigidBody, SpatialArm, rotation

__all__ = [
    "Kinematics",
    "Terms",
    "bias",
    "forward_kinematics",
    "jacobian",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
    "terms",
    "total_energy",
]

_EX = np.array([1.0, 0.0, 0.0])
_EY = np.array([0.0, 1.0, 0.0])
_EZ = np.array([0.0, 0.0, 1.0])


class Terms(NamedTuple):
    """The terms of eq. (4) at one state (the planar :class:`flexarm.dynamics.Dynamics` signs).

    Attributes:
        M: mass matrix, (n, n).
        h: velocity-product terms (Coriolis, centrifugal), (n,).
        g: generalised gravity forces, (n,).
        K: stiffness, (n, n) (constant).
    """

    M: FloatArray
    h: FloatArray
    g: FloatArray
    K: FloatArray


class Kinematics(NamedTuple):
    """The frames of the chain at one configuration (4x4 homogeneous transforms, base frame).

    Attributes:
        body: body frame ``B_i`` of each body (after its joint), (n, 4, 4).
        distal: distal frame ``D_i`` of each body (the deflected beam tip, or ``B_i``), (n, 4, 4).
        tip: the end-effector point [m], (3,).
    """

    body: FloatArray
    distal: FloatArray
    tip: FloatArray


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` along the last axis, broadcasting (``np.cross`` costs 20 us a call)."""
    if a.ndim == 1 and b.ndim == 1:
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))
    x0, x1, x2 = a[..., 0], a[..., 1], a[..., 2]
    y0, y1, y2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0), axis=-1)


def _skew(r: FloatArray) -> FloatArray:
    """Cross-product matrices of the rows of ``r`` (..., 3) -> (..., 3, 3)."""
    S = np.zeros((*r.shape[:-1], 3, 3))
    S[..., 0, 1] = -r[..., 2]
    S[..., 0, 2] = r[..., 1]
    S[..., 1, 0] = r[..., 2]
    S[..., 1, 2] = -r[..., 0]
    S[..., 2, 0] = -r[..., 1]
    S[..., 2, 1] = r[..., 0]
    return S


class _Frame:
    """A moving frame: pose, partial velocities and velocity-product accelerations."""

    __slots__ = ("Jv", "Jw", "R", "av", "aw", "o", "w")

    def __init__(self, n: int) -> None:
        self.R = np.eye(3)
        self.o = np.zeros(3)
        self.Jv = np.zeros((3, n))
        self.Jw = np.zeros((3, n))
        self.w = np.zeros(3)  # angular velocity
        self.av = np.zeros(3)  # J_v' psi'
        self.aw = np.zeros(3)  # J_w' psi'

    def copy(self) -> _Frame:
        f = _Frame.__new__(_Frame)
        for s in _Frame.__slots__:
            setattr(f, s, getattr(self, s).copy())
        return f

    def translate(self, p: FloatArray, Phi: FloatArray | None, psid: FloatArray) -> _Frame:
        """The frame moved to its point ``p``, which moves at ``Phi psi'`` in it (or is fixed).

        ``v' = v + omega x r + R Phi psi'``;
        ``a' = a + alpha x r + omega x (omega x r) + 2 omega x R Phi psi'``.
        """
        f = self.copy()
        r = self.R @ p
        f.o = self.o + r
        f.Jv = self.Jv - _skew(r) @ self.Jw
        f.av = self.av + _cross(self.aw, r) + _cross(self.w, _cross(self.w, r))
        if Phi is not None:
            RPhi = self.R @ Phi
            f.Jv += RPhi
            f.av += 2.0 * _cross(self.w, RPhi @ psid)
        return f

    def rotate(self, axis: FloatArray, angle: float, c: FloatArray | None, psid: FloatArray,
               R_fixed: FloatArray | None = None) -> _Frame:  # fmt: skip
        """The frame turned by ``angle = c . psi`` about its ``axis`` (after a fixed ``R_fixed``).

        ``omega' = omega + u (c . psi')`` with ``u = R axis``;
        ``alpha' = alpha + (omega x u)(c . psi')``.
        """
        f = self.copy()
        R = self.R if R_fixed is None else self.R @ R_fixed
        u = R @ axis
        f.R = R @ rotation(axis, angle)
        if c is not None:
            rate = float(c @ psid)
            f.Jw = self.Jw + np.outer(u, c)
            f.w = self.w + u * rate
            f.aw = self.aw + _cross(self.w, u) * rate
        return f


class _Acc:
    """Accumulates M, h and g."""

    def __init__(self, n: int, gravity: FloatArray) -> None:
        self.M = np.zeros((n, n))
        self.h = np.zeros(n)
        self.g = np.zeros(n)
        self.V = 0.0  # gravity potential -sum m g . r
        self.gravity = gravity

    def rigid(self, frame: _Frame, body: RigidBody, psid: FloatArray) -> None:
        if body.mass == 0.0 and not np.any(body.inertia):
            return
        c = frame.translate(body.com, None, psid)
        m = body.mass
        self.M += m * (c.Jv.T @ c.Jv)
        self.h += m * (c.Jv.T @ c.av)
        self.g += m * (c.Jv.T @ self.gravity)
        self.V -= m * float(self.gravity @ c.o)
        if np.any(body.inertia):
            I = frame.R @ body.inertia @ frame.R.T
            Iw = I @ frame.w
            self.M += frame.Jw.T @ I @ frame.Jw
            self.h += frame.Jw.T @ (I @ frame.aw + _cross(frame.w, Iw))


def _recursion(arm: SpatialArm, psi: FloatArray, psid: FloatArray,
               acc: _Acc | None) -> tuple[list[_Frame], list[_Frame], _Frame]:  # fmt: skip
    """The forward recursion: body frames, distal frames, the tip; fills ``acc`` if given."""
    n, nq = arm.n, arm.n_q
    frame = _Frame(n)
    bodies: list[_Frame] = []
    distals: list[_Frame] = []
    for i in range(nq):
        c = np.zeros(n)
        c[i] = 1.0
        frame = frame.translate(arm.p0[i], None, psid)
        frame = frame.rotate(arm.axes[i], float(psi[i]), c, psid, R_fixed=arm.R0[i])
        bodies.append(frame)
        if acc is not None:
            acc.rigid(frame, arm.bodies[i], psid)
        beam = arm.beams[i]
        if beam is None:
            distals.append(frame)
            continue
        o = nq + arm.off[i]
        k = beam.n
        sl = slice(o, o + k)
        d = psi[sl]
        dd = psid[sl]
        if acc is not None:
            _beam_terms(acc, frame, beam, sl, d, dd)
        # the tip: deflected origin, then the slopes' and the twist's rotations
        T = beam.tip  # (deriv, component, coordinate)
        Phi = np.zeros((3, n))
        Phi[1, sl] = T[0, 0]
        Phi[2, sl] = T[0, 1]
        tipf = frame.translate(np.array([beam.L, T[0, 0] @ d, T[0, 1] @ d]), Phi, psid)
        for axis, row in ((_EZ, T[1, 0]), (_EY, -T[1, 1]), (_EX, T[0, 2])):
            if not np.any(row):
                continue
            cc = np.zeros(n)
            cc[sl] = row
            tipf = tipf.rotate(axis, float(row @ d), cc, psid)
        frame = tipf
        distals.append(frame)
    if acc is not None:
        acc.rigid(frame, arm.payload, psid)
    tip = frame.translate(arm.tip, None, psid)
    return bodies, distals, tip


def _beam_terms(acc: _Acc, f: _Frame, beam: Beam, sl: slice, d: FloatArray,
                dd: FloatArray) -> None:  # fmt: skip
    """A beam's quadrature points (point masses) and sections (torsional rotors) into ``acc``."""
    S = beam.shapes  # (deriv, component, coordinate, node)
    x, wq = beam.x, beam.w
    Q = x.size
    n = acc.h.size
    # local positions p_q = [x, v, w], local velocities Phi dd
    p = np.zeros((Q, 3))
    p[:, 0] = x
    p[:, 1] = d @ S[0, 0]
    p[:, 2] = d @ S[0, 1]
    r = p @ f.R.T  # (Q, 3) world offsets
    m = beam.rhoA * wq  # (Q,)
    # J_v of every node: J_v + [omega x r] part + R Phi on the beam's columns
    Jv = f.Jv[None, :, :] - _skew(r) @ f.Jw[None, :, :]  # (Q, 3, n)
    RPhi = np.einsum("ij,jcq->qic", f.R[:, 1:], S[0, :2])  # (Q, 3, k): R [0; phi_y; phi_z]
    Jv[:, :, sl] += RPhi
    vrel = RPhi @ dd  # (Q, 3)
    w = f.w
    av = (
        f.av[None, :]
        + _cross(f.aw[None, :], r)
        + _cross(w[None, :], _cross(w[None, :], r))
        + 2.0 * _cross(w[None, :], vrel)
    )
    acc.M += np.einsum("qik,q,qil->kl", Jv, m, Jv)
    acc.h += np.einsum("qik,q,qi->k", Jv, m, av)
    acc.g += np.einsum("qik,q,i->k", Jv, m, acc.gravity)
    acc.V -= float(m @ (r + f.o[None, :]) @ acc.gravity)
    if beam.rhoIp == 0.0:
        return
    # sections: inertia rhoIp w_q about the beam axis u = R e_x (invariant under the twist),
    # angular velocity omega + u theta'(x_q)
    u = f.R[:, 0]
    J = beam.rhoIp * wq  # (Q,)
    Ju = u @ f.Jw  # (n,): u . J_w
    tw = S[0, 2]  # (k, Q): twist shapes at the nodes
    Jw_u = np.broadcast_to(Ju, (Q, n)).copy()  # u . J_w of each section
    Jw_u[:, sl] += tw.T
    rate = tw.T @ dd  # (Q,): theta'
    ws = w[None, :] + rate[:, None] * u[None, :]  # (Q, 3) section angular velocities
    aw = f.aw[None, :] + rate[:, None] * _cross(w, u)[None, :]
    # I = J u u^T: M += J (u . J_w)^T (u . J_w); h += J_w^T (I a_w + omega x I omega)
    acc.M += np.einsum("qk,q,ql->kl", Jw_u, J, Jw_u)
    uw = ws @ u  # (Q,)
    ua = aw @ u
    # J_w^T (J (u . a) u) = J (u . a) (u . J_w) rows; omega x (J (u . omega) u) projected on
    # J_w columns: J (u . omega) J_w^T (omega x u)
    Jw_full = np.broadcast_to(f.Jw, (Q, 3, n)).copy()
    Jw_full[:, :, sl] += u[None, :, None] * tw.T[:, None, :]
    gyro = _cross(ws, u[None, :])  # (Q, 3)
    acc.h += np.einsum("qk,q->k", Jw_u, J * ua)
    acc.h += np.einsum("qik,q,qi->k", Jw_full, J * uw, gyro)


def _state(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike | None) -> tuple[FloatArray, ...]:
    n = arm.n
    out = []
    for name, v in (("psi", psi), ("psid", psid)):
        if v is None:
            out.append(np.zeros(n))
            continue
        a = np.asarray(v, dtype=np.float64)
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise InvalidConfig(
                f"{name} must be {n} finite numbers (n_q = {arm.n_q} joints and n_f = {arm.n_f} "
                f"modal coordinates), got shape {a.shape}",
                name,
                a.tolist(),
            )
        out.append(a)
    return tuple(out)


def terms(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike) -> Terms:
    """``M``, ``h``, ``g`` and ``K`` of eq. (4) at one state (see the module docstring).

    Args:
        arm: the arm.
        psi: ``[q; delta]``, (n,) [rad, m or rad].
        psid: ``[q'; delta']``, (n,).

    Returns:
        :class:`Terms`; ``M psi'' + h + K psi = [tau; 0] + g``.

    Raises:
        InvalidConfig: ``psi`` or ``psid`` has the wrong length or is not finite.
    """
    q, qd = _state(arm, psi, psid)
    acc = _Acc(arm.n, np.asarray(arm.gravity))
    _recursion(arm, q, qd, acc)
    M = 0.5 * (acc.M + acc.M.T)
    return Terms(M, acc.h, acc.g, arm.stiffness())


def mass_matrix(arm: SpatialArm, psi: ArrayLike) -> FloatArray:
    """The mass matrix ``M(psi)``, symmetric, (n, n)."""
    return terms(arm, psi, None).M  # type: ignore[arg-type]


def bias(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike) -> FloatArray:
    """The bias ``h - g + K psi``, (n,).

    Free, undamped motion is ``M psi'' = -bias``; with joint torques
    ``M psi'' = [tau; 0] - bias``.
    """
    t = terms(arm, psi, psid)
    return t.h - t.g + t.K @ np.asarray(psi, dtype=np.float64)


def kinetic_energy(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike) -> float:
    """``T = 1/2 psi'^T M psi'`` [J]."""
    v = np.asarray(psid, dtype=np.float64)
    return 0.5 * float(v @ mass_matrix(arm, psi) @ v)


def potential_energy(arm: SpatialArm, psi: ArrayLike) -> float:
    """``V = 1/2 delta^T K delta - sum m g . r`` (strain and gravity) [J]."""
    q, qd = _state(arm, psi, None)
    acc = _Acc(arm.n, np.asarray(arm.gravity))
    _recursion(arm, q, qd, acc)
    return 0.5 * float(q @ arm.stiffness() @ q) + acc.V


def total_energy(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike) -> float:
    """``T + V`` [J]; conserved in free, undamped motion."""
    return kinetic_energy(arm, psi, psid) + potential_energy(arm, psi)


def _pose(f: _Frame) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = f.R
    T[:3, 3] = f.o
    return T


def forward_kinematics(arm: SpatialArm, psi: ArrayLike) -> Kinematics:
    """Every body and distal frame and the tip point at ``psi`` (base frame)."""
    q, qd = _state(arm, psi, None)
    bodies, distals, tip = _recursion(arm, q, qd, None)
    return Kinematics(
        np.array([_pose(f) for f in bodies]), np.array([_pose(f) for f in distals]), tip.o.copy()
    )


def jacobian(arm: SpatialArm, psi: ArrayLike) -> FloatArray:
    """The tip's linear velocity Jacobian ``d r_tip' / d psi'``, (3, n)."""
    q, qd = _state(arm, psi, None)
    return _recursion(arm, q, qd, None)[2].Jv.copy()

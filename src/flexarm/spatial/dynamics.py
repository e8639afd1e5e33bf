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
(Euler-Bernoulli) and damping.  The model agrees with the planar one built with
``stiffening = false``.

**Compiled.**  The arm is packed once into the arrays of :class:`SpatialModel`
(:func:`spatial_model`), and one kernel, :func:`recursion_into`, runs the recursion with the
frame held in a few small arrays updated in place, visiting only the columns of ``J_v``,
``J_w`` that can be non-zero at a frame.  It fills ``M``, ``h``, ``g``, ``V``, the tip's
position, ``J_v`` and ``a_v``, and optionally every body and distal frame.  The public
functions below wrap it.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from flexarm._jit import njit
from flexarm._types import FloatArray, IntArray
from flexarm.exceptions import InvalidConfig
from flexarm.spatial.chain import SpatialArm, rotation_into

__all__ = [
    "Kinematics",
    "SpatialModel",
    "Terms",
    "bias",
    "forward_kinematics",
    "jacobian",
    "kinetic_energy",
    "mass_matrix",
    "potential_energy",
    "recursion_into",
    "spatial_model",
    "terms",
    "tip_map",
    "total_energy",
]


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


class SpatialModel(NamedTuple):
    """A :class:`~flexarm.spatial.chain.SpatialArm` as contiguous arrays (:func:`spatial_model`).

    Per joint ``i`` (leading axis ``n_q``), the beams' tables padded with zeros to the most
    modes ``k`` and Gauss nodes ``Q`` of any beam; the rigid parts' last row is the payload.

    Attributes:
        n_q, n: joints, generalised coordinates.
        p0, R0, axes: joint placements and axes, (n_q, 3), (n_q, 3, 3), (n_q, 3).
        mass, com, inertia: rigid parts, then the payload, (n_q + 1,), (n_q + 1, 3),
            (n_q + 1, 3, 3).
        beam: 1 for a flexible body, (n_q,) int; off: index of its first modal coordinate in
            ``psi``, (n_q,) int; nmodes, nnodes: its modes and Gauss nodes, (n_q,) int.
        L, rhoA, rhoIp: beam length, mass and rotary inertia per length, (n_q,).
        tip: the shapes at the beam tip ``[deriv, component, coordinate]``, (n_q, 3, 3, k).
        shapes: the shapes at the nodes ``[component, coordinate, node]``, (n_q, 3, k, Q).
        x, w: Gauss nodes and weights, (n_q, Q).
        tip_point: the end-effector point in the last distal frame, (3,).
        gravity: (3,).
    """

    n_q: int
    n: int
    p0: FloatArray
    R0: FloatArray
    axes: FloatArray
    mass: FloatArray
    com: FloatArray
    inertia: FloatArray
    beam: IntArray
    off: IntArray
    nmodes: IntArray
    nnodes: IntArray
    L: FloatArray
    rhoA: FloatArray
    rhoIp: FloatArray
    tip: FloatArray
    shapes: FloatArray
    x: FloatArray
    w: FloatArray
    tip_point: FloatArray
    gravity: FloatArray


_MODELS: weakref.WeakKeyDictionary[SpatialArm, SpatialModel] = weakref.WeakKeyDictionary()


def spatial_model(arm: SpatialArm) -> SpatialModel:
    """The arm's :class:`SpatialModel`, packed once per arm (the arm is immutable)."""
    P = _MODELS.get(arm)
    if P is not None:
        return P
    nq = arm.n_q
    beams = arm.beams
    kmax = max([1] + [b.n for b in beams if b is not None])
    Qmax = max([1] + [b.x.size for b in beams if b is not None])
    parts = (*arm.bodies, arm.payload)
    tip = np.zeros((nq, 3, 3, kmax))
    shapes = np.zeros((nq, 3, kmax, Qmax))
    x = np.zeros((nq, Qmax))
    w = np.zeros((nq, Qmax))
    L, rhoA, rhoIp = np.zeros(nq), np.zeros(nq), np.zeros(nq)
    flag, nmodes, nnodes = (np.zeros(nq, dtype=np.int64) for _ in range(3))
    for i, b in enumerate(beams):
        if b is None:
            continue
        k, Q = b.n, b.x.size
        flag[i], nmodes[i], nnodes[i] = 1, k, Q
        L[i], rhoA[i], rhoIp[i] = b.L, b.rhoA, b.rhoIp
        tip[i, :, :, :k] = b.tip
        shapes[i, :, :k, :Q] = b.shapes[0]
        x[i, :Q], w[i, :Q] = b.x, b.w
    P = SpatialModel(
        nq,
        arm.n,
        np.ascontiguousarray(arm.p0, dtype=np.float64),
        np.ascontiguousarray(arm.R0, dtype=np.float64),
        np.ascontiguousarray(arm.axes, dtype=np.float64),
        np.array([p.mass for p in parts], dtype=np.float64),
        np.array([p.com for p in parts], dtype=np.float64),
        np.array([p.inertia for p in parts], dtype=np.float64),
        flag,
        nq + np.array(arm.off, dtype=np.int64),
        nmodes,
        nnodes,
        L,
        rhoA,
        rhoIp,
        tip,
        shapes,
        x,
        w,
        np.array(arm.tip, dtype=np.float64),
        np.array(arm.gravity, dtype=np.float64),
    )
    _MODELS[arm] = P
    return P


@njit(inline="always")
def _cross_into(a0: float, a1: float, a2: float, b0: float, b1: float, b2: float,
                out: FloatArray) -> None:  # fmt: skip
    """``out = a x b``."""
    out[0] = a1 * b2 - a2 * b1
    out[1] = a2 * b0 - a0 * b2
    out[2] = a0 * b1 - a1 * b0


@njit(inline="always")
def _translate(R: FloatArray, o: FloatArray, Jv: FloatArray, Jw: FloatArray, w: FloatArray,
               av: FloatArray, aw: FloatArray, cols: IntArray, nc: int, p: FloatArray,
               r: FloatArray, c: FloatArray) -> None:  # fmt: skip
    """The frame moved to its fixed point ``p`` (in place).

    ``r = R p``; ``o += r``; ``J_v -= [r]x J_w`` (the columns ``cols[:nc]``);
    ``a_v += alpha x r + omega x (omega x r)``.  ``r`` holds ``R p`` afterwards.
    """
    for i in range(3):
        r[i] = R[i, 0] * p[0] + R[i, 1] * p[1] + R[i, 2] * p[2]
        o[i] += r[i]
    for a in range(nc):
        j = cols[a]
        _cross_into(r[0], r[1], r[2], Jw[0, j], Jw[1, j], Jw[2, j], c)
        for i in range(3):
            Jv[i, j] -= c[i]
    _cross_into(w[0], w[1], w[2], r[0], r[1], r[2], c)
    t0, t1, t2 = c[0], c[1], c[2]
    _cross_into(w[0], w[1], w[2], t0, t1, t2, c)
    g0, g1, g2 = c[0], c[1], c[2]
    _cross_into(aw[0], aw[1], aw[2], r[0], r[1], r[2], c)
    av[0] += c[0] + g0
    av[1] += c[1] + g1
    av[2] += c[2] + g2


@njit(inline="always")
def _turn(R: FloatArray, w: FloatArray, aw: FloatArray, axis: FloatArray, angle: float,
          rate: float, u: FloatArray, Rr: FloatArray, Rn: FloatArray,
          c: FloatArray) -> None:  # fmt: skip
    """The frame turned by ``angle`` about its ``axis`` at ``rate`` (in place; ``J_w`` aside).

    ``u = R axis``; ``R <- R Rot(axis, angle)``; ``alpha += (omega x u) rate``;
    ``omega += u rate``.  ``u`` holds the world axis afterwards.
    """
    for i in range(3):
        u[i] = R[i, 0] * axis[0] + R[i, 1] * axis[1] + R[i, 2] * axis[2]
    rotation_into(axis, angle, Rr)
    _matmul3(R, Rr, Rn)
    for i in range(3):
        for j in range(3):
            R[i, j] = Rn[i, j]
    _cross_into(w[0], w[1], w[2], u[0], u[1], u[2], c)
    for i in range(3):
        aw[i] += c[i] * rate
        w[i] += u[i] * rate


@njit(inline="always")
def _matmul3(A: FloatArray, B: FloatArray, out: FloatArray) -> None:
    """``out = A B`` for 3 x 3 matrices."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(inline="always")
def _point_into(M: FloatArray, h: FloatArray, g: FloatArray, Jp: FloatArray, cols: IntArray,
                nc: int, m: float, a: FloatArray, grav: FloatArray) -> None:  # fmt: skip
    """A point mass ``m`` with partial velocities ``Jp`` and ``J_p' psi' = a`` (Kane, eq. (4)).

    ``M += m Jp^T Jp`` (each pair of ``cols[:nc]`` once, in list order: :func:`_symmetrise`),
    ``h += m Jp^T a``, ``g += m Jp^T g_vec``.
    """
    for ia in range(nc):
        ca = cols[ia]
        x0, x1, x2 = Jp[0, ca], Jp[1, ca], Jp[2, ca]
        h[ca] += m * (x0 * a[0] + x1 * a[1] + x2 * a[2])
        g[ca] += m * (x0 * grav[0] + x1 * grav[1] + x2 * grav[2])
        mx0, mx1, mx2 = m * x0, m * x1, m * x2
        for ib in range(ia, nc):
            cb = cols[ib]
            M[ca, cb] += mx0 * Jp[0, cb] + mx1 * Jp[1, cb] + mx2 * Jp[2, cb]


@njit(inline="always")
def _symmetrise(M: FloatArray) -> None:
    """The mass matrix from its pairs stored once each (on either side of the diagonal)."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            s = M[i, j] + M[j, i]
            M[i, j] = s
            M[j, i] = s


@njit(inline="always")
def _rigid_into(P: SpatialModel, b: int, R: FloatArray, o: FloatArray, Jv: FloatArray,
                Jw: FloatArray, w: FloatArray, av: FloatArray, aw: FloatArray, cols: IntArray,
                nc: int, M: FloatArray, h: FloatArray, g: FloatArray, V: FloatArray,
                Jc: FloatArray, r: FloatArray, c: FloatArray, I: FloatArray,
                T: FloatArray) -> None:  # fmt: skip
    """Rigid part ``b`` (the payload for ``b = n_q``) in the frame, into M, h, g and V.

    The centre of mass as a point mass (:func:`_point_into`), then the rotary inertia
    ``I = R I_b R^T``: ``M += J_w^T I J_w``, ``h += J_w^T (I alpha + omega x I omega)``.
    """
    m = P.mass[b]
    Ib = P.inertia[b]
    rot = False
    for i in range(3):
        for j in range(3):
            if Ib[i, j] != 0.0:
                rot = True
    if m == 0.0 and not rot:
        return
    gv = P.gravity
    oc = np.empty(3)
    for i in range(3):
        oc[i] = o[i]
        c[i] = av[i]
    for a in range(nc):
        j = cols[a]
        for i in range(3):
            Jc[i, j] = Jv[i, j]
    _translate(R, oc, Jc, Jw, w, c, aw, cols, nc, P.com[b], r, I[0])
    _point_into(M, h, g, Jc, cols, nc, m, c, gv)
    V[0] -= m * (gv[0] * oc[0] + gv[1] * oc[1] + gv[2] * oc[2])
    if not rot:
        return
    _matmul3(R, Ib, T)
    for i in range(3):  # I = R I_b R^T
        for j in range(3):
            I[i, j] = T[i, 0] * R[j, 0] + T[i, 1] * R[j, 1] + T[i, 2] * R[j, 2]
    for i in range(3):
        r[i] = I[i, 0] * w[0] + I[i, 1] * w[1] + I[i, 2] * w[2]  # I omega
    _cross_into(w[0], w[1], w[2], r[0], r[1], r[2], c)
    for i in range(3):  # I alpha + omega x I omega
        c[i] += I[i, 0] * aw[0] + I[i, 1] * aw[1] + I[i, 2] * aw[2]
    for a in range(nc):  # J_c = I J_w
        j = cols[a]
        for i in range(3):
            Jc[i, j] = I[i, 0] * Jw[0, j] + I[i, 1] * Jw[1, j] + I[i, 2] * Jw[2, j]
    for ia in range(nc):
        ca = cols[ia]
        h[ca] += Jw[0, ca] * c[0] + Jw[1, ca] * c[1] + Jw[2, ca] * c[2]
        for ib in range(ia, nc):
            cb = cols[ib]
            M[ca, cb] += Jw[0, ca] * Jc[0, cb] + Jw[1, ca] * Jc[1, cb] + Jw[2, ca] * Jc[2, cb]


@njit(inline="always")
def _beam_into(P: SpatialModel, b: int, R: FloatArray, o: FloatArray, Jv: FloatArray,
               Jw: FloatArray, w: FloatArray, av: FloatArray, aw: FloatArray, cols: IntArray,
               nc: int, d: FloatArray, dd: FloatArray, M: FloatArray, h: FloatArray,
               g: FloatArray, V: FloatArray, Jq: FloatArray, Ju: FloatArray,
               sJt: FloatArray, sJtt: FloatArray) -> None:  # fmt: skip
    """Beam ``b``'s quadrature points (point masses) and sections (torsional rotors).

    Node ``x_q`` (weight ``w_q``) is a point mass ``rhoA w_q`` at ``p_q = [x_q, v, w]`` in the
    body frame, moving at ``Phi_q delta'`` in it: ``J_v,q = J_v - [r_q]x J_w + R Phi_q`` on the
    beam's coordinates and ``a_q = a_v + alpha x r_q + omega x (omega x r_q)
    + 2 omega x R Phi_q delta'``, with ``r_q = R p_q``.  Its section has the inertia
    ``rhoIp w_q u u^T`` about the beam axis ``u = R e_x`` and turns at ``omega + u theta'``.
    ``cols[:nc]`` holds the active columns, the beam's own last.
    """
    o0 = P.off[b]
    k = P.nmodes[b]
    S = P.shapes[b]
    gv = P.gravity
    rhoA = P.rhoA[b]
    rhoIp = P.rhoIp[b]
    nk = nc - k  # the columns before the beam's own
    p = np.empty(3)
    r = np.empty(3)
    a = np.empty(3)
    c = np.empty(3)
    vrel = np.empty(3)
    wr = np.empty(3)
    for q in range(P.nnodes[b]):
        p1 = 0.0
        p2 = 0.0
        for j in range(k):
            p1 += d[j] * S[0, j, q]
            p2 += d[j] * S[1, j, q]
        p[0], p[1], p[2] = P.x[b, q], p1, p2
        m = rhoA * P.w[b, q]
        for i in range(3):
            r[i] = p[0] * R[i, 0] + p[1] * R[i, 1] + p[2] * R[i, 2]
        for ia in range(nk):
            j = cols[ia]
            _cross_into(r[0], r[1], r[2], Jw[0, j], Jw[1, j], Jw[2, j], c)
            for i in range(3):
                Jq[i, j] = Jv[i, j] - c[i]
        vrel[0] = 0.0
        vrel[1] = 0.0
        vrel[2] = 0.0
        for j in range(k):
            s1, s2 = S[0, j, q], S[1, j, q]
            for i in range(3):
                e = R[i, 1] * s1 + R[i, 2] * s2
                Jq[i, o0 + j] = e
                vrel[i] += e * dd[j]
        _cross_into(aw[0], aw[1], aw[2], r[0], r[1], r[2], a)
        _cross_into(w[0], w[1], w[2], r[0], r[1], r[2], wr)
        _cross_into(w[0], w[1], w[2], wr[0], wr[1], wr[2], c)
        _cross_into(w[0], w[1], w[2], vrel[0], vrel[1], vrel[2], wr)
        for i in range(3):
            a[i] = av[i] + a[i] + c[i] + 2.0 * wr[i]
        _point_into(M, h, g, Jq, cols, nc, m, a, gv)
        V[0] -= m * ((r[0] + o[0]) * gv[0] + (r[1] + o[1]) * gv[1] + (r[2] + o[2]) * gv[2])
    if rhoIp == 0.0:
        return
    # sections: M += sum J (u . J_w,q)^T (u . J_w,q), u . J_w,q = u . J_w + theta_q on the
    # beam's columns, summed through sum J, sum J theta_q, sum J theta_q theta_q^T;
    # h += J (u . alpha_q) (u . J_w,q) + J (u . omega_q) J_w,q^T (omega_q x u)
    u0, u1, u2 = R[0, 0], R[1, 0], R[2, 0]
    for ia in range(nc):
        j = cols[ia]
        Ju[j] = u0 * Jw[0, j] + u1 * Jw[1, j] + u2 * Jw[2, j]
    _cross_into(w[0], w[1], w[2], u0, u1, u2, wr)  # omega x u
    sJ = 0.0
    for j in range(k):
        sJt[j] = 0.0
        for l in range(k):
            sJtt[j, l] = 0.0
    for q in range(P.nnodes[b]):
        J = rhoIp * P.w[b, q]
        rate = 0.0
        for j in range(k):
            rate += S[2, j, q] * dd[j]
        sJ += J
        for j in range(k):
            tj = J * S[2, j, q]
            sJt[j] += tj
            for l in range(j, k):
                sJtt[j, l] += tj * S[2, l, q]
        ws0, ws1, ws2 = w[0] + rate * u0, w[1] + rate * u1, w[2] + rate * u2
        ua = (
            (aw[0] + rate * wr[0]) * u0 + (aw[1] + rate * wr[1]) * u1
            + (aw[2] + rate * wr[2]) * u2
        )  # fmt: skip
        uw = ws0 * u0 + ws1 * u1 + ws2 * u2
        _cross_into(ws0, ws1, ws2, u0, u1, u2, c)  # gyro
        cu = c[0] * u0 + c[1] * u1 + c[2] * u2
        for ia in range(nk):
            j = cols[ia]
            h[j] += J * ua * Ju[j] + J * uw * (Jw[0, j] * c[0] + Jw[1, j] * c[1] + Jw[2, j] * c[2])
        for j in range(k):
            col = o0 + j
            tq = S[2, j, q]
            h[col] += J * ua * (Ju[col] + tq) + J * uw * (
                Jw[0, col] * c[0] + Jw[1, col] * c[1] + Jw[2, col] * c[2] + tq * cu
            )
    for ia in range(nc):
        ca = cols[ia]
        sa = sJ * Ju[ca]
        for ib in range(ia, nc):
            M[ca, cols[ib]] += sa * Ju[cols[ib]]
        for j in range(k):
            M[ca, o0 + j] += Ju[ca] * sJt[j]
    for j in range(k):
        for l in range(j, k):
            M[o0 + j, o0 + l] += sJtt[j, l]


@njit
def recursion_into(P: SpatialModel, psi: FloatArray, psid: FloatArray, with_terms: bool,
                   M: FloatArray, h: FloatArray, g: FloatArray, V: FloatArray, tip: FloatArray,
                   Jtip: FloatArray, atip: FloatArray, body: FloatArray,
                   distal: FloatArray) -> None:  # fmt: skip
    """The forward recursion of Kane's method along the chain, into preallocated outputs.

    Carries, frame by frame, the orientation ``R`` and origin ``o``, the partial velocities
    ``J_v``, ``J_w`` (3 x n) and ``a_v = J_v' psi'``, ``a_w = J_w' psi'`` (module docstring).
    Joint ``i``: ``o += R p0_i``, then ``R <- R R0_i Rot(a_i, q_i)``; a beam's tip: the
    deflected point ``[L, v(L), w(L)]``, then the slopes' and the twist's rotations.  With
    ``with_terms`` every mass element's contribution goes into ``M``, ``h``, ``g`` (eq. (4);
    ``M`` symmetric) and the gravity potential ``V[0] = -sum m g . r``.  Always: the tip point
    ``tip``, its ``J_v`` (``Jtip``, 3 x n) and ``a_v`` (``atip``); the body and distal frames
    as 4 x 4 transforms when ``body`` and ``distal`` have ``n_q`` rows (none when empty).

    Only the columns of ``J_v``, ``J_w`` that can be non-zero at a frame (the joints before
    it, the modes of the beams before it) are visited.
    """
    nq, n = P.n_q, P.n
    R = np.eye(3)
    E = np.eye(3)
    o = np.zeros(3)
    Jv = np.zeros((3, n))
    Jw = np.zeros((3, n))
    Jq = np.zeros((3, n))
    w = np.zeros(3)
    av = np.zeros(3)
    aw = np.zeros(3)
    u = np.empty(3)
    r = np.empty(3)
    c = np.empty(3)
    pt = np.empty(3)
    Rr = np.empty((3, 3))
    Rn = np.empty((3, 3))
    I = np.empty((3, 3))
    Ju = np.zeros(n)
    kmax = P.tip.shape[3]
    sJt = np.empty(kmax)
    sJtt = np.empty((kmax, kmax))
    cols = np.empty(n, dtype=np.int64)
    nc = 0
    frames = body.shape[0] > 0
    if with_terms:
        for i in range(n):
            h[i] = 0.0
            g[i] = 0.0
            for j in range(n):
                M[i, j] = 0.0
        V[0] = 0.0
    for i in range(nq):
        _translate(R, o, Jv, Jw, w, av, aw, cols, nc, P.p0[i], r, c)
        _matmul3(R, P.R0[i], Rn)
        for a in range(3):
            for b in range(3):
                R[a, b] = Rn[a, b]
        rate = psid[i]
        _turn(R, w, aw, P.axes[i], psi[i], rate, u, Rr, Rn, c)
        for a in range(3):
            Jw[a, i] += u[a]
        cols[nc] = i
        nc += 1
        if frames:
            _pose_into(R, o, body[i])
        if with_terms:
            _rigid_into(P, i, R, o, Jv, Jw, w, av, aw, cols, nc, M, h, g, V, Jq, r, c, I, Rn)
        if P.beam[i] == 0:
            if frames:
                _pose_into(R, o, distal[i])
            continue
        o0 = P.off[i]
        k = P.nmodes[i]
        d = psi[o0 : o0 + k]
        dd = psid[o0 : o0 + k]
        for j in range(k):
            cols[nc + j] = o0 + j
        if with_terms:
            _beam_into(P, i, R, o, Jv, Jw, w, av, aw, cols, nc + k, d, dd, M, h, g, V, Jq, Ju,
                       sJt, sJtt)  # fmt: skip
        # the tip: the deflected point [L, v(L), w(L)], moving at Phi(L) delta' in the frame
        T = P.tip[i]
        pt[0] = P.L[i]
        pt[1] = 0.0
        pt[2] = 0.0
        for j in range(k):
            pt[1] += T[0, 0, j] * d[j]
            pt[2] += T[0, 1, j] * d[j]
        _translate(R, o, Jv, Jw, w, av, aw, cols, nc, pt, r, c)
        for a in range(3):
            u[a] = 0.0
        for j in range(k):
            t1, t2 = T[0, 0, j], T[0, 1, j]
            for a in range(3):
                e = R[a, 1] * t1 + R[a, 2] * t2
                Jv[a, o0 + j] += e
                u[a] += e * dd[j]
        _cross_into(w[0], w[1], w[2], u[0], u[1], u[2], c)
        for a in range(3):
            av[a] += 2.0 * c[a]
        nc += k
        # the slopes' and the twist's rotations: Rot_z(v'(L)) Rot_y(-w'(L)) Rot_x(theta(L))
        for axis, deriv, comp, sign in ((2, 1, 0, 1.0), (1, 1, 1, -1.0), (0, 0, 2, 1.0)):
            nz = False
            for j in range(k):
                if T[deriv, comp, j] != 0.0:
                    nz = True
            if not nz:
                continue
            angle = 0.0
            rate = 0.0
            for j in range(k):
                cj = sign * T[deriv, comp, j]
                angle += cj * d[j]
                rate += cj * dd[j]
            _turn(R, w, aw, E[axis], angle, rate, u, Rr, Rn, c)
            for j in range(k):
                cj = sign * T[deriv, comp, j]
                for a in range(3):
                    Jw[a, o0 + j] += u[a] * cj
        if frames:
            _pose_into(R, o, distal[i])
    if with_terms:
        _rigid_into(P, nq, R, o, Jv, Jw, w, av, aw, cols, nc, M, h, g, V, Jq, r, c, I, Rn)
        _symmetrise(M)
    for a in range(3):
        tip[a] = o[a]
        atip[a] = av[a]
    for j in range(n):
        for a in range(3):
            Jtip[a, j] = Jv[a, j]
    _translate(R, tip, Jtip, Jw, w, atip, aw, cols, nc, P.tip_point, r, c)


@njit(inline="always")
def _pose_into(R: FloatArray, o: FloatArray, T: FloatArray) -> None:
    """``T = [[R, o], [0, 1]]`` (4 x 4)."""
    for i in range(3):
        for j in range(3):
            T[i, j] = R[i, j]
        T[i, 3] = o[i]
        T[3, i] = 0.0
    T[3, 3] = 1.0


def _run(arm: SpatialArm, psi: FloatArray, psid: FloatArray, with_terms: bool,
         frames: bool = False) -> tuple[FloatArray, ...]:  # fmt: skip
    """:func:`recursion_into` into fresh outputs ``(M, h, g, V, tip, Jtip, atip, body, distal)``."""
    P = spatial_model(arm)
    n, nq = P.n, P.n_q
    m = n if with_terms else 0
    out = (np.zeros((m, m)), np.zeros(m), np.zeros(m), np.zeros(1), np.zeros(3),
           np.zeros((3, n)), np.zeros(3), np.zeros((nq if frames else 0, 4, 4)),
           np.zeros((nq if frames else 0, 4, 4)))  # fmt: skip
    recursion_into(P, psi, psid, with_terms, *out)
    return out


def tip_map(arm: SpatialArm, psi: FloatArray, psid: FloatArray) -> tuple[FloatArray, ...]:
    """The tip point, its ``J_v`` (3, n) and ``a_v = J_v' psi'`` (3,) at ``(psi, psi')``."""
    out = _run(arm, np.ascontiguousarray(psi, dtype=np.float64),
               np.ascontiguousarray(psid, dtype=np.float64), False)  # fmt: skip
    return out[4], out[5], out[6]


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
    M, h, g = _run(arm, q, qd, True)[:3]
    return Terms(M, h, g, arm.stiffness())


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
    V = _run(arm, q, qd, True)[3]
    return 0.5 * float(q @ arm.stiffness() @ q) + float(V[0])


def total_energy(arm: SpatialArm, psi: ArrayLike, psid: ArrayLike) -> float:
    """``T + V`` [J]; conserved in free, undamped motion."""
    return kinetic_energy(arm, psi, psid) + potential_energy(arm, psi)


def forward_kinematics(arm: SpatialArm, psi: ArrayLike) -> Kinematics:
    """Every body and distal frame and the tip point at ``psi`` (base frame)."""
    q, qd = _state(arm, psi, None)
    out = _run(arm, q, qd, False, frames=True)
    return Kinematics(out[7], out[8], out[4])


def jacobian(arm: SpatialArm, psi: ArrayLike) -> FloatArray:
    """The tip's linear velocity Jacobian ``d r_tip' / d psi'``, (3, n)."""
    q, qd = _state(arm, psi, None)
    return _run(arm, q, qd, False)[5]

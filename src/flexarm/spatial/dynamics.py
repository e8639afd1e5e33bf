"""Spatial rigid-flexible dynamics by Kane's method, the beams integrated by Gauss quadrature.

The equations of motion of a :class:`~flexarm.spatial.chain.SpatialArm` have the planar
model's form, eq. (4) of the paper (:mod:`flexarm.dynamics`)::

    M(psi) psi'' + h(psi, psi') + K psi = [tau; 0] + g(psi)

with ``psi = [q; delta]``.  :func:`bias` is ``h - g + K psi``, so that free motion is
``M psi'' = -bias``; :func:`terms` returns the parts ``(M, h, g, K)`` with the planar signs
(``g`` the generalised gravity force, on the right-hand side).

**Kane's method.**  Every mass element of the arm is either a rigid body (a body's rigid part,
the payload) or a slice of a beam: the Gauss-Legendre node ``x_q`` (weight ``w_q``) of the
beam stands for a point mass ``rhoA w_q`` at the deflected position ``[x_q + u, v, w]`` and a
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

**Foreshortening.**  With ``Beam.stiffening`` (the default) a beam's points shorten by
``u = -1/2 delta^T S(x) delta`` (``S = S_y + S_z``, :mod:`flexarm.spatial.chain`), kept exactly
in the kinematics: the tip, and with it every later body, moves by ``u(L)``.  The beam's own
kinetic energy is kept to second order in its deflection, the planar model's consistent
truncation (``truncation = "quadratic"``, :mod:`flexarm.model`): of the products of ``u``
over the nodes only ``sum m u = -1/2 delta^T Sbar delta`` and ``sum m x u = -1/2 delta^T XS
delta`` (and their rates) enter, ``Sbar = int rhoA S``, ``XS = int rhoA x S``; the products
of ``u`` with ``v``, ``w`` or ``u`` (the planar ``T3``, ``T4``) are dropped.  So the equations
still derive from one Lagrangian (energy is conserved) and the centrifugal stiffening of eq.
(4)'s ``h`` appears as ``(|omega|^2 - omega_x^2) XS delta`` on the beam's modes, with
``omega_x`` the rate about the beam's axis.  The model agrees with the planar one with and
without ``stiffening``.

**Left out in this step** (docs/spatial.md): the bending rotary inertia and shear of the
sections (Euler-Bernoulli) and damping.

**Compiled.**  The arm is packed once into the arrays of :class:`SpatialModel`
(:func:`spatial_model`), and one kernel, :func:`recursion_with`, runs the recursion with the
frame held in a few small arrays updated in place (work arrays allocated once,
:func:`recursion_workspace`; :func:`recursion_into` allocates them per call), visiting only
the columns of ``J_v``, ``J_w`` that can be non-zero at a frame.  The sums over a beam's Gauss
nodes are taken once, at packing (its mass, first and second moments in ``x`` and the shapes,
:class:`SpatialModel`), and contracted with ``delta`` per call (:func:`_body_into`); the
columns that move the later bodies rigidly meet their composite (:func:`_composite_into`).  It
fills ``M``, ``h``, ``g``, ``V``, the tip's position, ``J_v`` and ``a_v``, and optionally every
body and distal frame.
The public functions below wrap it.
"""

from __future__ import annotations

import weakref
from typing import Any, NamedTuple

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
    "recursion_with",
    "recursion_workspace",
    "spatial_model",
    "tip_rotation",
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
    modes ``k`` of any beam; the rigid parts' last row is the payload.  A beam enters through
    its Gauss-node sums (``moments``, ``modal``, ``pairs``), packed once.

    Attributes:
        n_q, n: joints, generalised coordinates.
        p0, R0, axes: joint placements and axes, (n_q, 3), (n_q, 3, 3), (n_q, 3).
        mass, com, inertia: rigid parts, then the payload, (n_q + 1,), (n_q + 1, 3),
            (n_q + 1, 3, 3).
        beam: 1 for a flexible body, (n_q,) int; off: index of its first modal coordinate in
            ``psi``, (n_q,) int; nmodes: its modes, (n_q,) int.
        L: beam length, (n_q,).
        tip: the shapes at the beam tip ``[deriv, component, coordinate]``, (n_q, 3, 3, k).
        tip_point: the end-effector point in the last distal frame, (3,).
        gravity: (3,).
        moments: a beam's mass integrals over its Gauss nodes (``m_q = rhoA w_q``,
            ``J_q = rhoIp w_q``): ``[sum m_q, sum m_q x_q, sum m_q x_q^2, sum J_q]``, (n_q, 4).
        modal: ``[sum m_q S_v, sum m_q S_w, sum m_q x_q S_v, sum m_q x_q S_w, sum J_q S_theta]``
            with ``S_c`` the shapes of component ``c`` at the nodes, (n_q, 5, k).
        pairs: ``[sum m_q S_v S_v^T, sum m_q S_w S_w^T, sum m_q S_v S_w^T,`` the beam's own
            block ``sum m_q (S_v S_v^T + S_w S_w^T) + J_q S_theta S_theta^T]``, (n_q, 4, k, k).
        fore: the foreshortening integrals ``[S(L), int rhoA S, int rhoA x S]``
            (:attr:`~flexarm.spatial.chain.Beam.fore`; zero without stiffening),
            (n_q, 3, k, k).
        prismatic: 1 for a joint that slides along its axis, (n_q,) int.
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
    L: FloatArray
    tip: FloatArray
    tip_point: FloatArray
    gravity: FloatArray
    moments: FloatArray
    modal: FloatArray
    pairs: FloatArray
    fore: FloatArray
    prismatic: IntArray


_MODELS: weakref.WeakKeyDictionary[SpatialArm, SpatialModel] = weakref.WeakKeyDictionary()


def spatial_model(arm: SpatialArm) -> SpatialModel:
    """The arm's :class:`SpatialModel`, packed once per arm (the arm is immutable)."""
    P = _MODELS.get(arm)
    if P is not None:
        return P
    nq = arm.n_q
    beams = arm.beams
    kmax = max([1] + [b.n for b in beams if b is not None])
    parts = (*arm.bodies, arm.payload)
    tip = np.zeros((nq, 3, 3, kmax))
    L = np.zeros(nq)
    moments = np.zeros((nq, 4))
    modal = np.zeros((nq, 5, kmax))
    pairs = np.zeros((nq, 4, kmax, kmax))
    fore = np.zeros((nq, 3, kmax, kmax))
    flag, nmodes = np.zeros(nq, dtype=np.int64), np.zeros(nq, dtype=np.int64)
    for i, b in enumerate(beams):
        if b is None:
            continue
        k = b.n
        flag[i], nmodes[i], L[i] = 1, k, b.L
        tip[i, :, :, :k] = b.tip
        # the mass integrals of the beam (eq. (4)'s sums over its nodes, once per arm)
        S = b.shapes[0]
        mq, Jq = b.rhoA * b.w, b.rhoIp * b.w
        moments[i] = mq.sum(), mq @ b.x, mq @ b.x**2, Jq.sum()
        for c, (comp, weight) in enumerate(((0, mq), (1, mq), (0, mq * b.x), (1, mq * b.x),
                                            (2, Jq))):  # fmt: skip
            modal[i, c, :k] = S[comp] @ weight
        vv, ww = (S[0] * mq) @ S[0].T, (S[1] * mq) @ S[1].T
        pairs[i, 0, :k, :k] = vv
        pairs[i, 1, :k, :k] = ww
        pairs[i, 2, :k, :k] = (S[0] * mq) @ S[1].T
        pairs[i, 3, :k, :k] = vv + ww + (S[2] * Jq) @ S[2].T
        fore[i, :, :k, :k] = b.fore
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
        L,
        tip,
        np.array(arm.tip, dtype=np.float64),
        np.array(arm.gravity, dtype=np.float64),
        moments,
        modal,
        pairs,
        fore,
        np.array(arm.prismatic, dtype=np.int64),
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


@njit
def _slide(R: FloatArray, o: FloatArray, Jv: FloatArray, Jw: FloatArray, w: FloatArray,
           av: FloatArray, aw: FloatArray, cols: IntArray, nc: int, axis: FloatArray, q: float,
           rate: float, i: int, pt: FloatArray, r: FloatArray, c: FloatArray, u: FloatArray,
           xi: FloatArray) -> None:  # fmt: skip
    """Prismatic joint ``i``: the frame slides by ``q`` along its ``axis`` (in place).

    ``o += R a q`` (:func:`_translate`, the earlier columns with it), ``R`` stays; ``J_v``'s
    column ``i`` is ``u = R a``, ``a_v`` gains the Coriolis term ``2 omega x u q'``, and the
    joint's twist about the base origin is the pure translation ``[0; u]``.
    """
    for a in range(3):
        pt[a] = axis[a] * q
    _translate(R, o, Jv, Jw, w, av, aw, cols, nc, pt, r, c)
    for a in range(3):
        u[a] = R[a, 0] * axis[0] + R[a, 1] * axis[1] + R[a, 2] * axis[2]
        Jv[a, i] += u[a]
    _cross_into(w[0], w[1], w[2], u[0], u[1], u[2], c)
    for a in range(3):
        av[a] += 2.0 * rate * c[a]
        xi[i, a] = 0.0
        xi[i, 3 + a] = u[a]


@njit(inline="always")
def _matmul3(A: FloatArray, B: FloatArray, out: FloatArray) -> None:
    """``out = A B`` for 3 x 3 matrices."""
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(inline="always")
def _symmetrise(M: FloatArray) -> None:
    """The mass matrix from its pairs stored once each (on either side of the diagonal)."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            s = M[i, j] + M[j, i]
            M[i, j] = s
            M[j, i] = s


@njit(forceinline=True)
def _body_into(P: SpatialModel, b: int, R: FloatArray, o: FloatArray, Jv: FloatArray,
               Jw: FloatArray, w: FloatArray, av: FloatArray, aw: FloatArray, cols: IntArray,
               nk: int, d: FloatArray, dd: FloatArray, M: FloatArray, h: FloatArray,
               g: FloatArray, V: FloatArray, rec: FloatArray, v: FloatArray, Io: FloatArray,
               T: FloatArray, kv: FloatArray) -> None:  # fmt: skip
    """Body ``b`` (the payload for ``b = n_q``) in the frame, into M, h, g and V (eq. (4)).

    The body's mass elements (its rigid part and, for a flexible body, the beam's Gauss nodes
    as point masses ``rhoA w_q`` at ``p_q = [x_q + u_q, v, w]`` and sections ``rhoIp w_q e e^T``
    about the axis ``e = R e_x``) enter through their sums over the body, taken about the frame
    origin: the mass ``m``, the first moment ``s = sum m r_q`` and the inertia
    ``I_o = sum m (|r_q|^2 1 - r_q r_q^T) + J e e^T`` (rigid part by the parallel axes), the
    beam's as the packed integrals (:func:`spatial_model`) contracted with ``delta``.  With
    ``J_q = A - [r_q]x B`` on the columns ``cols[:nk]`` (``A = J_v``, ``B = J_w``) and
    ``R Phi_q`` on the beam's own, Kane's sums over the elements become::

        M_ab = A_a . (m A_b + B_b x s) + B_a . (s x A_b + I_o B_b)
        h_a = A_a . f + B_a . n,   g_a = A_a . m g_vec + B_a . (s x g_vec)
        f = m a_v + alpha x s + omega x (omega x s) + 2 omega x s'
        n = s x a_v + I_o alpha + omega x I_o omega + 2 (tr(N) omega - N omega)
            + (sum J theta') omega x u

    with ``s' = R sum m Phi_q delta'`` and ``N = sum m (R Phi_q delta') r_q^T``, ``Phi_q``'s
    axial row ``-(S(x_q) delta)^T``, and ``f`` gains the axial remainder ``sum m u''`` at
    ``delta'' = 0``, ``-delta'^T Sbar delta' R e_x``; the products of ``u`` with ``v``, ``w``
    or ``u`` are dropped (the consistent truncation, module docstring).  The beam's
    columns couple through ``R sum m Phi_q`` and ``R sum (m p_q x Phi_q + J theta_q e_x)`` and
    add ``sum m Phi_q^T Phi_q + J theta_q theta_q^T`` among themselves.  ``cols[:nk]`` holds
    the columns before the beam's own; ``M`` gets each pair once (:func:`_symmetrise`).
    Work arrays: ``v`` (8, 3), ``Io``, ``T`` (3, 3), ``kv`` (7, k).
    """
    m = P.mass[b]
    cb = P.com[b]
    Ib = P.inertia[b]
    beam = b < P.n_q and P.beam[b] == 1
    cc = cb[0] * cb[0] + cb[1] * cb[1] + cb[2] * cb[2]
    for i in range(3):  # rigid part about the frame origin (local)
        v[0, i] = m * cb[i]
        for j in range(3):
            Io[i, j] = Ib[i, j] - m * cb[i] * cb[j]
        Io[i, i] += m * cc
    k = 0
    if beam:
        k = P.nmodes[b]
        mom = P.moments[b]
        F = P.modal[b]
        C = P.pairs[b]
        Z = P.fore[b]
        # kv: C00 d, C11 d, C01 d, C01^T d, (C01^T - C01) delta', Sbar d, XS d
        for j in range(k):
            a0 = 0.0
            a1 = 0.0
            b0 = 0.0
            b1 = 0.0
            e = 0.0
            z1 = 0.0
            z2 = 0.0
            for l in range(k):
                a0 += C[0, j, l] * d[l]
                a1 += C[1, j, l] * d[l]
                b0 += C[2, j, l] * d[l]
                b1 += C[2, l, j] * d[l]
                e += (C[2, l, j] - C[2, j, l]) * dd[l]
                z1 += Z[1, j, l] * d[l]
                z2 += Z[2, j, l] * d[l]
            kv[0, j] = a0
            kv[1, j] = a1
            kv[2, j] = b0
            kv[3, j] = b1
            kv[4, j] = e
            kv[5, j] = z1
            kv[6, j] = z2
        sv = 0.0
        sw = 0.0
        pxv = 0.0
        pxw = 0.0
        pvv = 0.0
        pww = 0.0
        pvw = 0.0
        usum = 0.0  # sum m u = -1/2 d^T Sbar d
        uxs = 0.0  # 2 sum m x u = -d^T XS d
        for j in range(k):
            usum -= 0.5 * kv[5, j] * d[j]
            uxs -= kv[6, j] * d[j]
            sv += F[0, j] * d[j]
            sw += F[1, j] * d[j]
            pxv += F[2, j] * d[j]
            pxw += F[3, j] * d[j]
            pvv += kv[0, j] * d[j]
            pww += kv[1, j] * d[j]
            pvw += kv[2, j] * d[j]
        m += mom[0]
        v[0, 0] += mom[1] + usum
        v[0, 1] += sv
        v[0, 2] += sw
        # + tr(sum m p p^T) 1 - sum m p p^T, and the sections' J e_x e_x^T
        Io[0, 0] += pvv + pww + mom[3]
        Io[1, 1] += mom[2] + pww + uxs
        Io[2, 2] += mom[2] + pvv + uxs
        Io[0, 1] -= pxv
        Io[1, 0] -= pxv
        Io[0, 2] -= pxw
        Io[2, 0] -= pxw
        Io[1, 2] -= pvw
        Io[2, 1] -= pvw
    elif m == 0.0:
        rot = False
        for i in range(3):
            for j in range(3):
                if Ib[i, j] != 0.0:
                    rot = True
        if not rot:
            return
    # to the base frame: s = R s_l, I_o = R I_l R^T
    _matmul3(R, Io, T)
    for i in range(3):
        v[1, i] = R[i, 0] * v[0, 0] + R[i, 1] * v[0, 1] + R[i, 2] * v[0, 2]
        for j in range(3):
            Io[i, j] = T[i, 0] * R[j, 0] + T[i, 1] * R[j, 1] + T[i, 2] * R[j, 2]
    s0, s1, s2 = v[1, 0], v[1, 1], v[1, 2]
    w0, w1, w2 = w[0], w[1], w[2]
    _cross_into(w0, w1, w2, s0, s1, s2, v[4])
    _cross_into(w0, w1, w2, v[4, 0], v[4, 1], v[4, 2], v[5])
    _cross_into(aw[0], aw[1], aw[2], s0, s1, s2, v[4])
    for i in range(3):  # f
        v[2, i] = m * av[i] + v[4, i] + v[5, i]
        v[7, i] = Io[i, 0] * w0 + Io[i, 1] * w1 + Io[i, 2] * w2  # I_o omega
    _cross_into(w0, w1, w2, v[7, 0], v[7, 1], v[7, 2], v[5])
    _cross_into(s0, s1, s2, av[0], av[1], av[2], v[4])
    for i in range(3):  # n
        v[3, i] = v[4, i] + v[5, i] + Io[i, 0] * aw[0] + Io[i, 1] * aw[1] + Io[i, 2] * aw[2]
    if beam:
        F = P.modal[b]
        Z = P.fore[b]
        sdv = 0.0
        sdw = 0.0
        n1 = 0.0  # rows 1, 2 of N_l = sum m (Phi_q delta') p_q^T
        n11 = 0.0
        n12 = 0.0
        n2 = 0.0
        n21 = 0.0
        n22 = 0.0
        rel = 0.0
        sdu = 0.0  # sum m u' = -(Sbar d) . delta'
        n00 = 0.0  # N_l[0, 0] = sum m u' x = -(XS d) . delta'
        ddu = 0.0  # the axial remainder: sum m u'' at delta'' = 0, -delta'^T Sbar delta'
        for j in range(k):
            sdu -= kv[5, j] * dd[j]
            n00 -= kv[6, j] * dd[j]
            acc = 0.0
            for l in range(k):
                acc += Z[1, j, l] * dd[l]
            ddu -= dd[j] * acc
            sdv += F[0, j] * dd[j]
            sdw += F[1, j] * dd[j]
            n1 += F[2, j] * dd[j]
            n2 += F[3, j] * dd[j]
            n11 += kv[0, j] * dd[j]
            n12 += kv[2, j] * dd[j]
            n21 += kv[3, j] * dd[j]
            n22 += kv[1, j] * dd[j]
            rel += F[4, j] * dd[j]
        for i in range(3):
            v[6, i] = R[0, i] * w0 + R[1, i] * w1 + R[2, i] * w2  # omega in the body frame
            v[4, i] = R[i, 0] * sdu + R[i, 1] * sdv + R[i, 2] * sdw  # s'
        _cross_into(w0, w1, w2, v[4, 0], v[4, 1], v[4, 2], v[5])
        l0, l1, l2 = v[6, 0], v[6, 1], v[6, 2]
        t1 = n1 * l0 + n11 * l1 + n12 * l2  # N_l omega_l
        t2 = n2 * l0 + n21 * l1 + n22 * l2
        t0 = n00 * l0
        trN = n00 + n11 + n22
        for i in range(3):
            v[2, i] += 2.0 * v[5, i] + R[i, 0] * ddu
            v[3, i] += 2.0 * (trN * w[i] - R[i, 0] * t0 - R[i, 1] * t1 - R[i, 2] * t2)
        _cross_into(w0, w1, w2, R[0, 0], R[1, 0], R[2, 0], v[5])  # omega x u
        for i in range(3):
            v[3, i] += rel * v[5, i]
    gv = P.gravity
    V[0] -= gv[0] * (s0 + m * o[0]) + gv[1] * (s1 + m * o[1]) + gv[2] * (s2 + m * o[2])
    # the body's record about the base origin: m, s + m o, I_o shifted, f, n + o x f
    o0_, o1_, o2_ = o[0], o[1], o[2]
    so = s0 * o0_ + s1 * o1_ + s2 * o2_
    oo = o0_ * o0_ + o1_ * o1_ + o2_ * o2_
    rec[0] = m
    for i in range(3):
        rec[1 + i] = v[1, i] + m * o[i]
        rec[13 + i] = v[2, i]
        for j in range(3):
            rec[4 + 3 * i + j] = Io[i, j] - v[1, i] * o[j] - o[i] * v[1, j] - m * o[i] * o[j]
        rec[4 + 4 * i] += 2.0 * so + m * oo
    _cross_into(o0_, o1_, o2_, v[2, 0], v[2, 1], v[2, 2], v[5])
    for i in range(3):
        rec[16 + i] = v[3, i] + v[5, i]
    if not beam:
        return
    F = P.modal[b]
    C = P.pairs[b]
    o0 = P.off[b]
    l0, l1, l2 = v[6, 0], v[6, 1], v[6, 2]
    ww = l0 * l0 + l1 * l1 + l2 * l2
    for j in range(k):
        col = o0 + j
        e1, e2 = F[0, j], F[1, j]  # sum m Phi_j
        # sum m p x Phi_j + J theta_j e_x
        G0, G1, G2 = kv[3, j] - kv[2, j] + F[4, j], -F[3, j], F[2, j]
        e0 = -kv[5, j]  # sum m (du / d delta_j) = -(Sbar d)_j
        for i in range(3):
            v[4, i] = R[i, 0] * e0 + R[i, 1] * e1 + R[i, 2] * e2
            v[5, i] = R[i, 0] * G0 + R[i, 1] * G1 + R[i, 2] * G2
        rf0, rf1, rf2 = v[4, 0], v[4, 1], v[4, 2]
        rg0, rg1, rg2 = v[5, 0], v[5, 1], v[5, 2]
        for ia in range(nk):
            a = cols[ia]
            M[a, col] += (
                Jv[0, a] * rf0 + Jv[1, a] * rf1 + Jv[2, a] * rf2
                + Jw[0, a] * rg0 + Jw[1, a] * rg1 + Jw[2, a] * rg2
            )  # fmt: skip
        for l in range(j, k):
            M[col, o0 + l] += C[3, j, l]
        # omega_l^T (sum m p Phi_j^T) omega_l - |omega|^2 sum m p . Phi_j
        cen = (
            l1 * (l0 * F[2, j] + l1 * kv[0, j] + l2 * kv[2, j])
            + l2 * (l0 * F[3, j] + l1 * kv[3, j] + l2 * kv[1, j])
            - ww * (kv[0, j] + kv[1, j])
            + (ww - l0 * l0) * kv[6, j]
        )  # fmt: skip
        h[col] += (
            rf0 * av[0] + rf1 * av[1] + rf2 * av[2]
            + rg0 * aw[0] + rg1 * aw[1] + rg2 * aw[2]
            + cen + 2.0 * l0 * kv[4, j]
        )  # fmt: skip
        g[col] += rf0 * gv[0] + rf1 * gv[1] + rf2 * gv[2]


@njit(inline="always")
def _composite_into(P: SpatialModel, cols: IntArray, nc: int, xi: FloatArray, intro: IntArray,
                    rec: FloatArray, M: FloatArray, h: FloatArray, g: FloatArray, X: FloatArray,
                    Y: FloatArray, c: FloatArray) -> None:  # fmt: skip
    """Kane's sums of eq. (4) over the bodies moving rigidly with each column, by composites.

    A joint's column, and a beam's mode for the bodies after the beam, moves every later body
    rigidly: the twist ``xi = [J_w; J_v - J_w x o]`` about the base origin is the same for all
    of them.  Summing the bodies' records (:func:`_body_into`: mass, first moment and inertia
    about the origin, inertia force and moment) from the payload back gives the composite
    ``m_c, s_c, I_c, f_c, n_c`` of the bodies from the column's first one on, and with
    ``xi[b] = [B_b; A_b]`` (a row per column, (n, 6)): ``h_b += A_b . f_c + B_b . n_c``,
    ``g_b += A_b . m_c g_vec + B_b . (s_c x g_vec)`` and, for ``a`` before ``b`` in ``cols``,
    ``M_ab += A_a . (m_c A_b + B_b x s_c) + B_a . (s_c x A_b + I_c B_b)`` (each pair once,
    :func:`_symmetrise`).  ``X``, ``Y`` (3, n): work arrays; ``c`` (19,), zero: the composite
    record.
    """
    gv = P.gravity
    nb = rec.shape[0]
    ib = nc - 1
    for body in range(nb - 1, -1, -1):
        for e in range(19):
            c[e] += rec[body, e]
        m = c[0]
        s0, s1, s2 = c[1], c[2], c[3]
        sg0 = s1 * gv[2] - s2 * gv[1]
        sg1 = s2 * gv[0] - s0 * gv[2]
        sg2 = s0 * gv[1] - s1 * gv[0]
        while ib >= 0 and intro[cols[ib]] == body:
            col = cols[ib]
            B0, B1, B2 = xi[col, 0], xi[col, 1], xi[col, 2]
            A0, A1, A2 = xi[col, 3], xi[col, 4], xi[col, 5]
            h[col] += A0 * c[13] + A1 * c[14] + A2 * c[15] + B0 * c[16] + B1 * c[17] + B2 * c[18]
            g[col] += m * (A0 * gv[0] + A1 * gv[1] + A2 * gv[2]) + B0 * sg0 + B1 * sg1 + B2 * sg2
            X[0, col] = m * A0 + B1 * s2 - B2 * s1
            X[1, col] = m * A1 + B2 * s0 - B0 * s2
            X[2, col] = m * A2 + B0 * s1 - B1 * s0
            Y[0, col] = s1 * A2 - s2 * A1 + c[4] * B0 + c[5] * B1 + c[6] * B2
            Y[1, col] = s2 * A0 - s0 * A2 + c[7] * B0 + c[8] * B1 + c[9] * B2
            Y[2, col] = s0 * A1 - s1 * A0 + c[10] * B0 + c[11] * B1 + c[12] * B2
            ib -= 1
    for jb in range(nc):
        b = cols[jb]
        x0, x1, x2 = X[0, b], X[1, b], X[2, b]
        y0, y1, y2 = Y[0, b], Y[1, b], Y[2, b]
        for ja in range(jb + 1):
            a = cols[ja]
            M[a, b] += (
                xi[a, 3] * x0 + xi[a, 4] * x1 + xi[a, 5] * x2
                + xi[a, 0] * y0 + xi[a, 1] * y1 + xi[a, 2] * y2
            )  # fmt: skip


@njit
def recursion_workspace(P: SpatialModel) -> tuple[Any, ...]:
    """The work arrays of :func:`recursion_with` for the arm ``P`` (allocated once, reused)."""
    nq, n = P.n_q, P.n
    return (
        np.eye(3), np.eye(3), np.zeros(3), np.zeros((3, n)), np.zeros((3, n)), np.zeros((3, n)),
        np.zeros(3), np.zeros(3), np.zeros(3), np.empty(3), np.empty(3), np.empty(3),
        np.empty(3), np.empty((3, 3)), np.empty((3, 3)), np.zeros((3, n)), np.zeros((n, 6)),
        np.zeros(n, dtype=np.int64), np.zeros((nq + 1, 19)), np.empty((8, 3)), np.empty((3, 3)),
        np.empty((7, P.tip.shape[3])), np.empty(n, dtype=np.int64), np.zeros(19),
    )  # fmt: skip


@njit
def recursion_into(P: SpatialModel, psi: FloatArray, psid: FloatArray, with_terms: bool,
                   M: FloatArray, h: FloatArray, g: FloatArray, V: FloatArray, tip: FloatArray,
                   Jtip: FloatArray, atip: FloatArray, body: FloatArray,
                   distal: FloatArray) -> None:  # fmt: skip
    """:func:`recursion_with` in fresh work arrays (:func:`recursion_workspace`)."""
    recursion_with(P, recursion_workspace(P), psi, psid, with_terms, M, h, g, V, tip, Jtip,
                   atip, body, distal)  # fmt: skip


@njit(forceinline=True)
def recursion_with(P: SpatialModel, ws: tuple[Any, ...], psi: FloatArray, psid: FloatArray,
                   with_terms: bool, M: FloatArray, h: FloatArray, g: FloatArray, V: FloatArray,
                   tip: FloatArray, Jtip: FloatArray, atip: FloatArray, body: FloatArray,
                   distal: FloatArray) -> None:  # fmt: skip
    """The forward recursion of Kane's method along the chain, into preallocated outputs.

    Carries, frame by frame, the orientation ``R`` and origin ``o``, the partial velocities
    ``J_v``, ``J_w`` (3 x n) and ``a_v = J_v' psi'``, ``a_w = J_w' psi'`` (module docstring).
    Joint ``i``: ``o += R p0_i``, then ``R <- R R0_i Rot(a_i, q_i)`` (a prismatic one:
    ``R <- R R0_i``, ``o += R a_i q_i``, ``a_v += 2 omega x u q_i'``); a beam's tip: the
    deflected point ``[L + u(L), v(L), w(L)]``, then the slopes' and the twist's rotations.  With
    ``with_terms`` every mass element's contribution goes into ``M``, ``h``, ``g`` (eq. (4);
    ``M`` symmetric) and the gravity potential ``V[0] = -sum m g . r``.  Always: the tip point
    ``tip``, its ``J_v`` (``Jtip``, 3 x n) and ``a_v`` (``atip``); the body and distal frames
    as 4 x 4 transforms when ``body`` and ``distal`` have ``n_q`` rows (none when empty).
    ``ws``: the work arrays (:func:`recursion_workspace`), so that a call allocates nothing.

    Only the columns of ``J_v``, ``J_w`` that can be non-zero at a frame (the joints before
    it, the modes of the beams before it) are visited.

    Typed once and inlined into its callers by LLVM (``forceinline``), as
    :func:`_body_into` into it: inlining them in numba's IR instead made every caller type
    the whole recursion again (docs/performance.md, "Typed once, inlined by LLVM").
    """
    nq, n = P.n_q, P.n
    R, E, o, Jv, Jw, Jq, w, av, aw, u, r, c, pt, Rr, Rn, Y, xi, intro, rec, v, Io, kv, cols, c19 = (
        ws
    )
    for a in range(3):
        o[a] = 0.0
        w[a] = 0.0
        av[a] = 0.0
        aw[a] = 0.0
        for b in range(3):
            R[a, b] = 1.0 if a == b else 0.0
        for j in range(n):
            Jv[a, j] = 0.0
            Jw[a, j] = 0.0
    nc = 0
    frames = body.shape[0] > 0
    if with_terms:
        for i in range(n):
            h[i] = 0.0
            g[i] = 0.0
            for j in range(n):
                M[i, j] = 0.0
        V[0] = 0.0
        for i in range(nq + 1):
            for e in range(19):
                rec[i, e] = 0.0
        for e in range(19):
            c19[e] = 0.0
    for i in range(nq):
        _translate(R, o, Jv, Jw, w, av, aw, cols, nc, P.p0[i], r, c)
        _matmul3(R, P.R0[i], Rn)
        for a in range(3):
            for b in range(3):
                R[a, b] = Rn[a, b]
        rate = psid[i]
        if P.prismatic[i] == 1:  # out of line: the revolute chains' recursion keeps its size
            _slide(R, o, Jv, Jw, w, av, aw, cols, nc, P.axes[i], psi[i], rate, i, pt, r, c, u, xi)
        else:
            _turn(R, w, aw, P.axes[i], psi[i], rate, u, Rr, Rn, c)
            for a in range(3):
                Jw[a, i] += u[a]
            _cross_into(o[0], o[1], o[2], u[0], u[1], u[2], c)  # the twist about the origin
            for a in range(3):
                xi[i, a] = u[a]
                xi[i, 3 + a] = c[a]
        intro[i] = i
        cols[nc] = i
        nc += 1
        if frames:
            _pose_into(R, o, body[i])
        o0 = P.off[i]
        k = P.nmodes[i]
        d = psi[o0 : o0 + k]
        dd = psid[o0 : o0 + k]
        if with_terms:
            _body_into(P, i, R, o, Jv, Jw, w, av, aw, cols, nc, d, dd, M, h, g, V, rec[i], v, Io,
                       Rn, kv)  # fmt: skip
        if P.beam[i] == 0:
            if frames:
                _pose_into(R, o, distal[i])
            continue
        for j in range(k):
            cols[nc + j] = o0 + j
        # the tip: the deflected point [L + u(L), v(L), w(L)], moving at Phi(L) delta' in the
        # frame, u(L) = -1/2 d^T S(L) d (exact), with the axial remainder -delta'^T S(L) delta'
        T = P.tip[i]
        SL = P.fore[i, 0]
        pt[0] = P.L[i]
        pt[1] = 0.0
        pt[2] = 0.0
        ddu = 0.0
        for j in range(k):
            pt[1] += T[0, 0, j] * d[j]
            pt[2] += T[0, 1, j] * d[j]
            sd = 0.0
            sdd = 0.0
            for l in range(k):
                sd += SL[j, l] * d[l]
                sdd += SL[j, l] * dd[l]
            pt[0] -= 0.5 * d[j] * sd
            ddu -= dd[j] * sdd
            kv[0, j] = -sd  # du(L) / d delta_j
        _translate(R, o, Jv, Jw, w, av, aw, cols, nc, pt, r, c)
        for a in range(3):
            u[a] = 0.0
        for j in range(k):
            t0, t1, t2 = kv[0, j], T[0, 0, j], T[0, 1, j]
            for a in range(3):
                e = R[a, 0] * t0 + R[a, 1] * t1 + R[a, 2] * t2
                Jv[a, o0 + j] += e
                u[a] += e * dd[j]
        _cross_into(w[0], w[1], w[2], u[0], u[1], u[2], c)
        for a in range(3):
            av[a] += 2.0 * c[a] + R[a, 0] * ddu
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
            if angle == 0.0 and rate == 0.0:  # undeflected (the nominal map): R, omega stay
                for a in range(3):
                    u[a] = R[a, axis]
            else:
                _turn(R, w, aw, E[axis], angle, rate, u, Rr, Rn, c)
            for j in range(k):
                cj = sign * T[deriv, comp, j]
                for a in range(3):
                    Jw[a, o0 + j] += u[a] * cj
        for j in range(k):  # the modes' twists about the origin, rigid for the bodies after
            col = o0 + j
            _cross_into(Jw[0, col], Jw[1, col], Jw[2, col], o[0], o[1], o[2], c)
            for a in range(3):
                xi[col, a] = Jw[a, col]
                xi[col, 3 + a] = Jv[a, col] - c[a]
            intro[col] = i + 1
        if frames:
            _pose_into(R, o, distal[i])
    if with_terms:
        _body_into(P, nq, R, o, Jv, Jw, w, av, aw, cols, nc, psi[:0], psid[:0], M, h, g, V,
                   rec[nq], v, Io, Rn, kv)  # fmt: skip
        _composite_into(P, cols, nc, xi, intro, rec, M, h, g, Jq, Y, c19)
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


def tip_rotation(arm: SpatialArm, psi: ArrayLike) -> FloatArray:
    """The tip frame's orientation in the base frame at ``psi``, (3, 3).

    The frame the recursion ends in: the last body's, turned at its end by its beam's slopes
    and twist when it bends (the last distal frame, :func:`forward_kinematics`); the tip point
    sits in it.  A fixed rotation of the URDF's tip link is not applied: a rotation relative to
    the start, ``R(q) R(q0)^T``, does not depend on it.
    """
    psi_ = np.ascontiguousarray(psi, dtype=np.float64)
    distal = _run(arm, psi_, np.zeros_like(psi_), False, frames=True)[8]
    return np.ascontiguousarray(distal[-1, :3, :3])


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

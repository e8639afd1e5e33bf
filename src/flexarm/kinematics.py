"""Kinematics of the planar flexible chain: the nominal task map (1)-(2) and the deformed arm.

The kinematic model (the same one :mod:`flexarm.dynamics` differentiates):

* joint ``i`` sits at ``O_i`` (``O_1`` the base origin); link ``i``'s base frame has the absolute
  angle ``theta_i = sum_{k<=i} q_k + sum_{k<i} alpha_k`` where ``alpha_k = phi_k'(L_k)^T delta_k``
  is the tip slope of flexible link ``k`` (clamped-base links: a flexible link's tip slope turns
  every following link);
* a point at abscissa ``x`` of link ``i`` is ``r_i(x) = O_i + R(theta_i) p_i(x)`` with body-frame
  coordinates ``p_i(x) = [x + u_i(x), w_i(x)]``, the deflection ``w_i = phi_i(x)^T delta_i`` and
  the axial foreshortening ``u_i = -1/2 delta_i^T S_i(x) delta_i``,
  ``S_i(x) = int_0^x phi_i' phi_i'^T`` (geometric stiffening; ``u = 0`` when it is switched off);
* ``O_{i+1} = r_i(L_i)``.

The *nominal* end-effector ``x = xi(q)`` of eq. (1) is the tip with all deflections zero; its
Jacobian ``J`` and ``J' q'`` are eq. (2).

All functions are pure functions of arrays (the :class:`~flexarm.model.ArmModel` is a tuple of
arrays), so they can be compiled.
"""

from __future__ import annotations

import math
from typing import NamedTuple, cast

import numpy as np

from flexarm._jit import njit
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import ArmModel, BuiltArm

#: 90-degree rotation: d/dt R(theta) = theta' E R(theta).
E2 = np.array([[0.0, -1.0], [1.0, 0.0]])


def rot(theta: float) -> FloatArray:
    """Planar rotation matrix R(theta), shape (2, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


class Chain(NamedTuple):
    """Recursive kinematics of the chain at one state.

    Attributes:
        theta: absolute angle of each link's base frame, (nl,) [rad].
        theta_tip: absolute angle of the tip frame (theta_n + alpha_n) [rad].
        O: joint positions O_1..O_n and the tip O_{n+1}, (nl+1, 2) [m].
        A: partial velocities d O_i' / d psi', (nl+1, 2, n) [m, m/m].
        Th: partial angular velocities d theta_i' / d psi' of each link frame and, last, of the
            tip frame, (nl+1, n).
        arem: acceleration of each O_i with psi'' = 0 (velocity-product remainder),
            (nl+1, 2) [m/s^2].
        thd: absolute angular rate of each link frame, (nl,) [rad/s].
    """

    theta: FloatArray
    theta_tip: float
    O: FloatArray
    A: FloatArray
    Th: FloatArray
    arem: FloatArray
    thd: FloatArray


@njit(inline="always")
def chain_into(
    model: ArmModel,
    psi: FloatArray,
    psid: FloatArray,
    rates: bool,
    O: FloatArray,
    A: FloatArray,
    Th: FloatArray,
    arem: FloatArray,
    theta: FloatArray,
    thd: FloatArray,
    cth: FloatArray,
    sth: FloatArray,
) -> float:
    """The recursive chain kinematics into preallocated arrays (see :class:`Chain`).

    ``A``, ``Th``, ``arem`` and ``thd`` are written only with ``rates``; they must be zero on
    entry where the chain does not write them (``A`` and ``Th`` columns beyond the links
    already visited), i.e. freshly zeroed by the caller.

    Returns:
        ``theta_tip``, the absolute angle of the tip frame [rad]; ``cth``, ``sth`` receive
        cos and sin of each link's angle (for the dynamics, which would recompute them).
    """
    L_ = model.L
    nmodes_ = model.nmodes
    off_ = model.off
    phiL_ = model.phiL
    dphiL_ = model.dphiL
    SL_ = model.SL
    nl, nq = model.n_links, model.n_q
    n = nq + model.n_f
    O[0, 0] = 0.0
    O[0, 1] = 0.0
    th_prev = 0.0
    for i in range(nl):
        th_i = th_prev + psi[i]
        theta[i] = th_i
        c = math.cos(th_i)
        s = math.sin(th_i)
        cth[i] = c
        sth[i] = s
        k = nmodes_[i]
        o = nq + off_[i]
        # body-frame tip position p(L) = [L - 1/2 d^T S(L) d, phi(L)^T d]
        dSd = 0.0
        wL = 0.0
        aL = 0.0
        for a in range(k):
            da = psi[o + a]
            wL += phiL_[i, a] * da
            aL += dphiL_[i, a] * da
            for b in range(k):
                dSd += da * SL_[i, a, b] * psi[o + b]
        p0 = L_[i] - 0.5 * dSd
        p1 = wL
        Rp0 = c * p0 - s * p1
        Rp1 = s * p0 + c * p1
        O[i + 1, 0] = O[i, 0] + Rp0
        O[i + 1, 1] = O[i, 1] + Rp1
        th_next = th_i + aL
        if rates:
            # partial angular velocity of link i's frame: that of the previous tip frame + e_i
            if i > 0:
                for j in range(n):
                    Th[i, j] = Th[nl, j]
            Th[i, i] += 1.0
            w_i = 0.0
            for j in range(n):
                w_i += Th[i, j] * psid[j]
            thd[i] = w_i
            # tip body-frame rates: B(L) dd = [-(S(L) d)^T dd, phi(L)^T dd], dd^T S(L) dd
            BL0 = 0.0
            BL1 = 0.0
            ddSdd = 0.0
            for a in range(k):
                SLd_a = 0.0
                for b in range(k):
                    SLd_a += SL_[i, a, b] * psi[o + b]
                    ddSdd += psid[o + a] * SL_[i, a, b] * psid[o + b]
                BL0 -= SLd_a * psid[o + a]
                BL1 += phiL_[i, a] * psid[o + a]
                # elastic partial velocity of the tip: R [-(S(L) d)_a, phi_a(L)]
                A[i + 1, 0, o + a] += c * (-SLd_a) - s * phiL_[i, a]
                A[i + 1, 1, o + a] += s * (-SLd_a) + c * phiL_[i, a]
            for j in range(n):
                A[i + 1, 0, j] += A[i, 0, j] - Rp1 * Th[i, j]
                A[i + 1, 1, j] += A[i, 1, j] + Rp0 * Th[i, j]
            # body-frame remainder: -w^2 p + 2 w E B dd + [-dd^T S dd, 0]
            r0 = -(w_i * w_i) * p0 - 2.0 * w_i * BL1 - ddSdd
            r1 = -(w_i * w_i) * p1 + 2.0 * w_i * BL0
            arem[i + 1, 0] = arem[i, 0] + c * r0 - s * r1
            arem[i + 1, 1] = arem[i, 1] + s * r0 + c * r1
            # the tip frame of link i (the next link's base) turns with its tip slope
            for j in range(n):
                Th[nl, j] = Th[i, j]
            for a in range(k):
                Th[nl, o + a] += dphiL_[i, a]
        th_prev = th_next
    return th_prev


#: The arrays of :func:`positions_into`: ``(psi, O, theta)`` and the chain's rate arrays, unused.
PositionWork = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
    FloatArray, FloatArray,
]  # fmt: skip


@njit
def positions_work(model: ArmModel) -> PositionWork:
    """The arrays :func:`positions_into` writes: ``psi`` (n,), ``O`` (n_L + 1, 2), ``theta``."""
    nl = model.n_links
    return (
        np.zeros(model.n_q + model.n_f),
        np.zeros((nl + 1, 2)),
        np.zeros((1, 1, 1)),
        np.zeros((1, 1)),
        np.zeros((1, 2)),
        np.zeros(nl),
        np.zeros(1),
        np.zeros(nl),
        np.zeros(nl),
    )


@njit(inline="always")
def positions_into(model: ArmModel, q: FloatArray, d: FloatArray, pw: PositionWork) -> None:
    """The chain's joint positions ``pw[1]`` and link angles ``pw[5]`` at ``(q, delta)``.

    :func:`chain_into` without the rates (the arm's drawn and actual end-effector positions).
    """
    psi, O, A, Th, arem, theta, thd, cth, sth = pw
    nq = q.shape[0]
    for i in range(nq):
        psi[i] = q[i]
    for a in range(d.shape[0]):
        psi[nq + a] = d[a]
    chain_into(model, psi, psi, False, O, A, Th, arem, theta, thd, cth, sth)


def chain(model: ArmModel, psi: FloatArray, psid: FloatArray, rates: bool = True) -> Chain:
    """Positions, partial velocities and velocity-product accelerations along the chain.

    Args:
        model: the arm.
        psi: generalised coordinates [q; delta], (n,) [rad, m].
        psid: their rates, (n,) [rad/s, m/s].
        rates: compute ``A``, ``Th``, ``arem`` and ``thd``; with False only the angles and
            positions are filled (the rest stays zero), for drawing the arm.

    Returns:
        The :class:`Chain`.
    """
    nl = model.n_links
    n = model.n_q + model.n_f
    O = np.zeros((nl + 1, 2))
    A = np.zeros((nl + 1, 2, n))
    Th = np.zeros((nl + 1, n))
    arem = np.zeros((nl + 1, 2))
    theta = np.zeros(nl)
    thd = np.zeros(nl)
    psi = np.ascontiguousarray(psi, dtype=np.float64)
    psid = np.ascontiguousarray(psid, dtype=np.float64)
    tip = chain_into(
        model, psi, psid, rates, O, A, Th, arem, theta, thd, np.zeros(nl), np.zeros(nl)
    )
    return Chain(theta, float(tip), O, A, Th, arem, thd)


def tip_position(model: ArmModel, psi: FloatArray) -> FloatArray:
    """Actual (deformed) end-effector position O_{n+1}, (2,) [m]."""
    return chain(model, psi, psi, rates=False).O[-1]


def tip_jacobian(model: ArmModel, psi: FloatArray) -> FloatArray:
    """Jacobian of the actual end-effector w.r.t. ``psi = [q; delta]``, (2, n_q + n_f).

    Its first ``n_q`` columns are the (deformed-configuration) joint Jacobian, the rest the
    elastic part, so a tip velocity splits as ``J_q q' + J_delta delta'``.
    """
    return chain(model, psi, np.zeros_like(psi)).A[-1]


@njit(inline="always")
def forward_into(model: ArmModel, q: FloatArray, x: FloatArray) -> None:
    """Nominal end-effector position x = xi(q) of eq. (1) into ``x``, (2,) [m]."""
    L_ = model.L
    x[0] = 0.0
    x[1] = 0.0
    th = 0.0
    for i in range(model.n_links):
        th += q[i]
        x[0] += L_[i] * math.cos(th)
        x[1] += L_[i] * math.sin(th)


@njit
def forward(model: ArmModel, q: FloatArray) -> FloatArray:
    """Nominal end-effector position x = xi(q), eq. (1), (2,) [m]."""
    x = np.zeros(2)
    forward_into(model, q, x)
    return x


def joint_positions(model: ArmModel, q: FloatArray) -> FloatArray:
    """Nominal positions of the joints and the tip, (n+1, 2) [m]."""
    th = np.cumsum(q)
    pts = np.zeros((len(q) + 1, 2))
    pts[1:, 0] = np.cumsum(model.L * np.cos(th))
    pts[1:, 1] = np.cumsum(model.L * np.sin(th))
    return pts


@njit(inline="always")
def jacobian_into(model: ArmModel, q: FloatArray, J: FloatArray) -> None:
    """Rigid Jacobian J = d xi / d q of eq. (2) into ``J``, (2, n) [m/rad]."""
    L_ = model.L
    n = model.n_links
    sx = 0.0
    sy = 0.0
    th = 0.0
    for i in range(n):
        th += q[i]
    # column j: the sum over links i >= j, accumulated from the tip
    for j in range(n - 1, -1, -1):
        sx += L_[j] * math.cos(th)
        sy += L_[j] * math.sin(th)
        J[0, j] = -sy
        J[1, j] = sx
        th -= q[j]


@njit
def jacobian(model: ArmModel, q: FloatArray) -> FloatArray:
    """Rigid Jacobian J = d xi / d q of eq. (2), (2, n) [m/rad]."""
    J = np.zeros((2, model.n_links))
    jacobian_into(model, q, J)
    return J


@njit(inline="always")
def jacobian_and_jdot_into(
    model: ArmModel, q: FloatArray, qd: FloatArray, J: FloatArray, jd: FloatArray
) -> None:
    """J of eq. (2) into ``J`` and J' q' into ``jd``, from one cos/sin per link."""
    L_ = model.L
    n = model.n_links
    jd[0] = 0.0
    jd[1] = 0.0
    th = 0.0
    w = 0.0
    for i in range(n):
        th += q[i]
        w += qd[i]
        cx = L_[i] * math.cos(th)
        cy = L_[i] * math.sin(th)
        J[0, i] = cx  # the link terms; summed from the tip below
        J[1, i] = cy
        jd[0] -= w * w * cx
        jd[1] -= w * w * cy
    sx = 0.0
    sy = 0.0
    for j in range(n - 1, -1, -1):
        sx += J[0, j]
        sy += J[1, j]
        J[0, j] = -sy
        J[1, j] = sx


@njit(inline="always")
def jacobian_dot_qd_into(model: ArmModel, q: FloatArray, qd: FloatArray, out: FloatArray) -> None:
    """The velocity-product term J' q' of eq. (2) into ``out``, (2,) [m/s^2]."""
    L_ = model.L
    out[0] = 0.0
    out[1] = 0.0
    th = 0.0
    w = 0.0
    for i in range(model.n_links):
        th += q[i]
        w += qd[i]
        out[0] -= L_[i] * w * w * math.cos(th)
        out[1] -= L_[i] * w * w * math.sin(th)


@njit
def jacobian_dot_qd(model: ArmModel, q: FloatArray, qd: FloatArray) -> FloatArray:
    """The velocity-product term J' q' of eq. (2), (2,) [m/s^2]."""
    out = np.zeros(2)
    jacobian_dot_qd_into(model, q, qd, out)
    return out


def singular_values(J: FloatArray) -> FloatArray:
    """Singular values of J in descending order; sigma_m <= MVR <= sigma_1, eq. (28)."""
    return cast(FloatArray, np.linalg.svd(J, compute_uv=False))


def manipulability(J: FloatArray) -> float:
    """Yoshikawa's manipulability sqrt(det(J J^T)) [m^2 for a position task]."""
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def condition_number(J: FloatArray) -> float:
    """sigma_1 / sigma_m of J (inf at a singularity)."""
    s = singular_values(J)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def global_conditioning_index(model: ArmModel, poses: FloatArray) -> float:
    """Global conditioning index: the mean of 1/cond(J) over a set of poses (Gosselin & Angeles).

    Args:
        model: the arm.
        poses: joint configurations, (k, n) [rad].

    Returns:
        GCI in [0, 1]; 1 for an isotropic arm everywhere.
    """
    poses = np.atleast_2d(poses)
    inv = [1.0 / condition_number(jacobian(model, q)) for q in poses]
    return float(np.mean(inv))


def link_points(
    model: ArmModel,
    psi: FloatArray,
    phi_at: list[FloatArray],
    S_at: list[FloatArray],
    xs: list[FloatArray],
) -> FloatArray:
    """Deformed centreline points of every link at the given abscissae.

    Args:
        model: the arm.
        psi: [q; delta], (n,).
        phi_at: per link, mode shapes at its abscissae, (k_i, s_i).
        S_at: per link, foreshortening kernels at its abscissae, (k_i, k_i, s_i) (zeros
            without stiffening).
        xs: per link, the abscissae, (s_i,) [m].

    Returns:
        The stacked points, (sum s_i, 2) [m].
    """
    ch = chain(model, psi, psi, rates=False)
    out = []
    for i in range(model.n_links):
        k = int(model.nmodes[i])
        o = model.n_q + int(model.off[i])
        d = psi[o : o + k]
        R = rot(ch.theta[i])
        x = xs[i]
        if k:
            w = d @ phi_at[i]
            u = -0.5 * np.einsum("a,abs,b->s", d, S_at[i], d)
        else:
            w = np.zeros_like(x)
            u = np.zeros_like(x)
        p = np.vstack((x + u, w))
        out.append((ch.O[i][:, None] + R @ p).T)
    return np.vstack(out)


def points(built: BuiltArm, psi: FloatArray, link: int, x: FloatArray) -> FloatArray:
    """Positions of points of one link in the base frame, deformed by ``psi``.

    Args:
        built: the arm.
        psi: [q; delta], (n_q + n_f,) [rad, m]; zero deflections give the nominal arm.
        link: 0-based link index.
        x: abscissae along the undeformed link, in [0, L] [m].

    Returns:
        (len(x), 2) [m].
    """
    from flexarm.beam import S_at

    if not 0 <= link < built.model.n_links:
        raise InvalidConfig(
            f"link must be in 0..{built.model.n_links - 1}, got {link}", "link", link
        )
    psi = np.asarray(psi, dtype=float)
    n = built.model.n_q + built.model.n_f
    if psi.shape != (n,):
        raise InvalidConfig(
            f"psi must have {n} entries [q; delta], got shape {psi.shape}", "psi", psi.shape
        )
    x = np.atleast_1d(np.asarray(x, dtype=float))
    xs, phis, Ss = [], [], []
    for i, ms in enumerate(built.modesets):
        xi = x if i == link else np.zeros(0)
        xs.append(xi)
        k = 0 if ms is None else ms.n
        if ms is not None and xi.size:
            phis.append(ms.shape(xi))
            Ss.append(S_at(ms, xi) if built.spec.stiffening else np.zeros((k, k, xi.size)))
        else:
            phis.append(np.zeros((k, xi.size)))
            Ss.append(np.zeros((k, k, xi.size)))
    return link_points(built.model, psi, phis, Ss, xs)

"""Coupled rigid-flexible dynamics by Kane's method with assumed modes, eqs. (4)-(8).

For the kinematic model of :mod:`flexarm.kinematics`, the equations of motion are

    M_s(psi) psi'' + h(psi, psi') + C_s psi' + K_s psi = [tau; 0] + g_s(psi)        (4)

with ``psi = [q; delta]``.  Kane's method: with the partial velocities ``J_r(x) = d r'/d psi'``
of every mass element and its acceleration ``r'' = J_r psi'' + r''_rem``, the generalised
inertia force is ``sum int rho A J_r^T r''``, so ``M_s = sum int rho A J_r^T J_r`` and
``h = sum int rho A J_r^T r''_rem``.  Both are evaluated in closed form from the precomputed
modal integrals of each link (:class:`~flexarm.model.ArmModel`): a step costs a few small
matrix products per link and never integrates over a beam.

The foreshortening ``u = -1/2 delta^T S(x) delta`` is kept exactly in the kinematics, so the
equations derive from one Lagrangian: the total energy of a free, undamped arm is conserved,
and the centrifugal stiffening of rotating links (Kane, Ryan & Banerjee 1987) appears in
``h`` as ``theta'^2 (int rho A x S - int rho A phi phi^T) delta`` and its multi-link analogues.

The paper's blocks (5)-(8): ``D = M_s[q, q]``, ``U = M_s[q, f]``, ``G = M_s[f, q] = U^T``,
``M = M_s[f, f]``, ``C``, ``K`` (constant), ``tau_R = -h_q + g_q`` and ``f = -h_f + g_f``, so that
``D q'' + U phi'' = tau + tau_R`` (5) and ``G q'' + M phi'' + C phi' + K phi = f`` (6).
"""

from __future__ import annotations

from typing import NamedTuple, cast

import numpy as np

from flexarm._jit import njit
from flexarm._types import FloatArray, IntArray
from flexarm.kinematics import chain, chain_into, rot
from flexarm.model import ArmModel

#: The scratch arrays of :func:`dynamics_into` (see :func:`workspace`).
Workspace = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray,
    FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray,
    FloatArray, FloatArray,
]  # fmt: skip


class Dynamics(NamedTuple):
    """The terms of eq. (4) at one state.

    Attributes:
        M: system mass matrix M_s, (n, n) [kg, kg m, kg m^2].
        h: velocity-product terms (Coriolis, centrifugal, stiffening), (n,).
        g: generalised gravity forces, (n,).
    """

    M: FloatArray
    h: FloatArray
    g: FloatArray


class Blocks(NamedTuple):
    """The paper's blocks of eqs. (5)-(8).

    Attributes:
        D: (n_R, n_R); U: (n_R, n_F); G: (n_F, n_R); M: (n_F, n_F); C, K: (n_F, n_F);
        f: flexible component of the nonlinear force, (n_F,); tau_R: rigid component, (n_R,).
    """

    D: FloatArray
    U: FloatArray
    G: FloatArray
    M: FloatArray
    C: FloatArray
    K: FloatArray
    f: FloatArray
    tau_R: FloatArray


@njit(forceinline=True)
def dynamics_into(
    model: ArmModel,
    psi: FloatArray,
    psid: FloatArray,
    M: FloatArray,
    h: FloatArray,
    g: FloatArray,
    ws: Workspace,
) -> None:
    """Mass matrix, velocity terms and gravity forces of eq. (4) into ``M``, ``h``, ``g``.

    The closed forms of Kane's method per link (see the module docstring), written as loops so
    that they compile.  ``ws`` is the workspace from :func:`workspace` (overwritten): the
    chain's arrays and this kernel's scratch, so that a call allocates nothing.  The model's
    fields are bound to locals (trailing underscore) once per call: in numba, reading a
    NamedTuple field inside a loop costs an atomic reference-count pair per access.

    Compiled once and inlined into its callers by LLVM (``forceinline``: the function carries
    LLVM's ``alwaysinline``): a call boundary would bind the model's and the workspace's arrays
    afresh, about a hundred reference-count calls, a third of a paper step (docs/performance.md,
    "Inlined dynamics"), while inlining it in numba's IR (``inline="always"``) made every caller
    type-infer the whole kernel again (docs/performance.md, "Typed once, inlined by LLVM").
    """
    m_ = model.m
    s1_ = model.s1
    J0_ = model.J0
    nmodes_ = model.nmodes
    off_ = model.off
    sphi_ = model.sphi
    xphi_ = model.xphi
    Mpp_ = model.Mpp
    Sbar_ = model.Sbar
    XS_ = model.XS
    T3_ = model.T3
    T4_ = model.T4
    quartic_ = model.quartic
    hub_m_ = model.hub_m
    hub_I_ = model.hub_I
    gravity_ = model.gravity
    nl, nq = model.n_links, model.n_q
    n = nq + model.n_f
    O, A, Th, arem, theta, thd, Sbd, Sbdd, vpB, pB, T3ddd, T4dd, Ab, act, cth, sth = ws
    A[:] = 0.0
    Th[:] = 0.0
    chain_into(model, psi, psid, True, O, A, Th, arem, theta, thd, cth, sth)
    M[:] = 0.0
    h[:] = 0.0
    g[:] = 0.0
    gx = gravity_[0]
    gy = gravity_[1]
    for i in range(nl):
        w = thd[i]
        ax = arem[i, 0]
        ay = arem[i, 1]
        # hub at joint i: a point mass at O_i and a rotor turning with link i
        mh = hub_m_[i]
        if mh != 0.0:
            for r in range(n):
                h[r] += mh * (A[i, 0, r] * ax + A[i, 1, r] * ay)
                g[r] += mh * (A[i, 0, r] * gx + A[i, 1, r] * gy)
                for s in range(n):
                    M[r, s] += mh * (A[i, 0, r] * A[i, 0, s] + A[i, 1, r] * A[i, 1, s])
        hI = hub_I_[i]
        if hI != 0.0:
            for r in range(n):
                for s in range(n):
                    M[r, s] += hI * Th[i, r] * Th[i, s]
        # the link in its base frame: J_r = R (Ab + E p Th + B Delta)
        c = cth[i]
        s_ = sth[i]
        for r in range(n):
            Ab[0, r] = c * A[i, 0, r] + s_ * A[i, 1, r]
            Ab[1, r] = -s_ * A[i, 0, r] + c * A[i, 1, r]
        ab0 = c * ax + s_ * ay
        ab1 = -s_ * ax + c * ay
        gb0 = c * gx + s_ * gy
        gb1 = -s_ * gx + c * gy
        k = nmodes_[i]
        o = nq + off_[i]
        m = m_[i]
        kq = k if quartic_ else 0  # T3 and T4 are zero with the default truncation: skip them
        # contractions of the precomputed integrals with d and dd
        dSbd = 0.0
        sphid = 0.0
        sphidd = 0.0
        dXSd = 0.0
        dMd = 0.0
        for a in range(k):
            da = psi[o + a]
            sphid += sphi_[i, a] * da
            sphidd += sphi_[i, a] * psid[o + a]
            acc = 0.0
            acc2 = 0.0
            for b in range(k):
                acc += Sbar_[i, a, b] * psi[o + b]
                acc2 += Sbar_[i, a, b] * psid[o + b]
                dXSd += da * XS_[i, a, b] * psi[o + b]
                dMd += da * Mpp_[i, a, b] * psi[o + b]
            Sbd[a] = acc
            Sbdd[a] = acc2
            dSbd += da * acc
        for a in range(k):
            for b in range(k):
                acc = 0.0
                for c4 in range(kq):
                    for d4 in range(kq):
                        acc += T4_[i, a, b, c4, d4] * psi[o + c4] * psi[o + d4]
                T4dd[a, b] = acc  # int S_ab (d^T S d)
        dT4d = 0.0
        for a in range(kq):
            for b in range(kq):
                dT4d += psi[o + a] * T4dd[a, b] * psi[o + b]
        # int p = [s1 - 1/2 d^T Sbar d, sphi . d]
        P0 = s1_[i] - 0.5 * dSbd
        P1 = sphid
        # int p^T p
        pp = J0_[i] - dXSd + 0.25 * dT4d + dMd
        for cc in range(k):
            first = 0.0  # int phi_c (d^T S d)
            mid = 0.0  # int w (S d)_c
            t3 = 0.0  # int phi_c (dd^T S dd)
            for a in range(kq):
                for b in range(kq):
                    first += T3_[i, cc, a, b] * psi[o + a] * psi[o + b]
                    mid += T3_[i, a, cc, b] * psi[o + a] * psi[o + b]
                    t3 += T3_[i, cc, a, b] * psid[o + a] * psid[o + b]
            # int (E p)^T B = int (x + u) phi^T + w (S d)^T
            vpB[cc] = xphi_[i, cc] - 0.5 * first + mid
            T3ddd[cc] = t3
            # int p^T B
            acc = 0.0
            for a in range(k):
                acc += (-XS_[i, cc, a] + Mpp_[i, cc, a]) * psi[o + a]
                acc += 0.5 * T4dd[cc, a] * psi[o + a]
            pB[cc] = acc
        # ---- mass matrix: int (Ab + E p Th + B Dl)^T (Ab + E p Th + B Dl)
        # Ab and Th of link i are non-zero only on the joints 0..i and the flexural
        # coordinates of the links before it (its own enter through Bbar): the active set.
        na = 0
        for j in range(i + 1):
            act[na] = j
            na += 1
        for j in range(nq, nq + off_[i]):
            act[na] = j
            na += 1
        # E Pbar = [-P1, P0]; the link's term is symmetric in (r, s)
        for ia in range(na):
            r = act[ia]
            v1r = -Ab[0, r] * P1 + Ab[1, r] * P0  # (Ab^T E Pbar)_r
            for ib in range(ia, na):
                s = act[ib]
                v1s = -Ab[0, s] * P1 + Ab[1, s] * P0
                val = (
                    m * (Ab[0, r] * Ab[0, s] + Ab[1, r] * Ab[1, s])
                    + v1r * Th[i, s]
                    + Th[i, r] * v1s
                    + pp * Th[i, r] * Th[i, s]
                )
                M[r, s] += val
                if s != r:
                    M[s, r] += val
            for cc in range(k):
                # (Ab^T Bbar)_{r c}, Bbar = [-(Sbar d)^T; sphi^T]
                x = -Ab[0, r] * Sbd[cc] + Ab[1, r] * sphi_[i, cc] + Th[i, r] * vpB[cc]
                M[r, o + cc] += x
                M[o + cc, r] += x
        for a in range(k):
            for b in range(k):
                acc = 0.0
                for c4 in range(kq):
                    for d4 in range(kq):
                        acc += T4_[i, a, c4, b, d4] * psi[o + c4] * psi[o + d4]
                M[o + a, o + b] += Mpp_[i, a, b] + acc
        # ---- velocity terms: int (Ab + E p Th + B Dl)^T r_b,
        # r_b = ab - w^2 p + 2 w E B dd + [-dd^T S dd, 0]
        ddSbdd = 0.0
        Sbd_dd = 0.0
        for a in range(k):
            ddSbdd += psid[o + a] * Sbdd[a]
            Sbd_dd += Sbd[a] * psid[o + a]
        # Bbar dd = [-(Sbar d) . dd, sphi . dd];  E (Bbar dd) = [-sphi . dd, -(Sbar d) . dd]
        rb0 = m * ab0 - w * w * P0 + 2.0 * w * (-sphidd) - ddSbdd
        rb1 = m * ab1 - w * w * P1 + 2.0 * w * (-Sbd_dd)
        pBdd = 0.0
        dT3 = 0.0
        for a in range(k):
            pBdd += pB[a] * psid[o + a]
            dT3 += psi[o + a] * T3ddd[a]
        th_row = (-P1 * ab0 + P0 * ab1) + 2.0 * w * pBdd + dT3
        th_g = -P1 * gb0 + P0 * gb1
        for ia in range(na):
            r = act[ia]
            h[r] += Ab[0, r] * rb0 + Ab[1, r] * rb1 + Th[i, r] * th_row
            g[r] += m * (Ab[0, r] * gb0 + Ab[1, r] * gb1) + Th[i, r] * th_g
        for cc in range(k):
            # Delta rows: Bbar^T ab - w^2 int B^T p + 2 w int B^T E B dd + int (S d)(dd^T S dd)
            Ydd = 0.0
            quart = 0.0
            for dd_ in range(kq):
                ycd = 0.0
                for a in range(k):
                    ycd += (T3_[i, dd_, cc, a] - T3_[i, cc, dd_, a]) * psi[o + a]
                Ydd += ycd * psid[o + dd_]
                for a in range(k):
                    for b in range(k):
                        quart += T4_[i, cc, a, b, dd_] * psi[o + a] * psid[o + b] * psid[o + dd_]
            h[o + cc] += (
                -Sbd[cc] * ab0 + sphi_[i, cc] * ab1 - w * w * pB[cc] + 2.0 * w * Ydd + quart
            )
            g[o + cc] += -Sbd[cc] * gb0 + sphi_[i, cc] * gb1
    # payload at the tip: point mass and a rotor turning with the tip frame
    pm = model.pay_m
    if pm != 0.0:
        ax = arem[nl, 0]
        ay = arem[nl, 1]
        for r in range(n):
            h[r] += pm * (A[nl, 0, r] * ax + A[nl, 1, r] * ay)
            g[r] += pm * (A[nl, 0, r] * gx + A[nl, 1, r] * gy)
            for s in range(n):
                M[r, s] += pm * (A[nl, 0, r] * A[nl, 0, s] + A[nl, 1, r] * A[nl, 1, s])
    pI = model.pay_I
    if pI != 0.0:
        for r in range(n):
            for s in range(n):
                M[r, s] += pI * Th[nl, r] * Th[nl, s]
    for r in range(n):
        for s in range(r + 1, n):
            v = 0.5 * (M[r, s] + M[s, r])
            M[r, s] = v
            M[s, r] = v


@njit
def workspace(model: ArmModel) -> Workspace:
    """The arrays :func:`dynamics_into` reuses: the chain's and the kernel's scratch.

    The chain's ``(O, A, Th, arem, theta, thd)``, then the kernel's scratch vectors, the
    rotated partial velocities, the active-set indices, and cos and sin of the link angles.
    """
    nl = model.n_links
    n = model.n_q + model.n_f
    km = max(model.nmax, 1)
    return (
        np.zeros((nl + 1, 2)),
        np.zeros((nl + 1, 2, n)),
        np.zeros((nl + 1, n)),
        np.zeros((nl + 1, 2)),
        np.zeros(nl),
        np.zeros(nl),
        np.zeros(km),
        np.zeros(km),
        np.zeros(km),
        np.zeros(km),
        np.zeros(km),
        np.zeros((km, km)),
        np.zeros((2, n)),
        np.zeros(n, dtype=np.int64),
        np.zeros(nl),
        np.zeros(nl),
    )


def dynamics(model: ArmModel, psi: FloatArray, psid: FloatArray) -> Dynamics:
    """Mass matrix, velocity terms and gravity forces of eq. (4) at one state.

    Args:
        model: the arm.
        psi: [q; delta], (n,) [rad, m].
        psid: [q'; delta'], (n,) [rad/s, m/s].

    Returns:
        :class:`Dynamics` ``(M, h, g)``; ``M psi'' + h + C_s psi' + K_s psi = [tau; 0] + g``.
    """
    n = model.n_q + model.n_f
    M = np.zeros((n, n))
    h = np.zeros(n)
    g = np.zeros(n)
    dynamics_into(
        model,
        np.ascontiguousarray(psi, dtype=np.float64),
        np.ascontiguousarray(psid, dtype=np.float64),
        M,
        h,
        g,
        workspace(model),
    )
    return Dynamics(M, h, g)


def stiffness(model: ArmModel) -> FloatArray:
    """System stiffness K_s of eq. (4): zero on the joints, K on the flexural block, (n, n)."""
    n = model.n_q + model.n_f
    Ks = np.zeros((n, n))
    Ks[model.n_q :, model.n_q :] = model.K
    return Ks


def damping(model: ArmModel) -> FloatArray:
    """System damping C_s of eq. (4): zero on the joints, C on the flexural block, (n, n)."""
    n = model.n_q + model.n_f
    Cs = np.zeros((n, n))
    Cs[model.n_q :, model.n_q :] = model.C
    return Cs


def blocks(model: ArmModel, psi: FloatArray, psid: FloatArray) -> Blocks:
    """The paper's block form (5)-(8) at one state.

    Args:
        model: the arm.
        psi: [q; phi], (n,).
        psid: [q'; phi'], (n,).

    Returns:
        :class:`Blocks` with ``tau_R = -h_q + g_q`` and ``f = -h_f + g_f`` so that
        ``D q'' + U phi'' = tau + tau_R`` (5) and ``G q'' + M phi'' + C phi' + K phi = f`` (6).
    """
    nq = model.n_q
    dyn = dynamics(model, psi, psid)
    M = dyn.M
    return Blocks(
        D=M[:nq, :nq],
        U=M[:nq, nq:],
        G=M[nq:, :nq],
        M=M[nq:, nq:],
        C=model.C,
        K=model.K,
        f=-dyn.h[nq:] + dyn.g[nq:],
        tau_R=-dyn.h[:nq] + dyn.g[:nq],
    )


def kinetic_energy(model: ArmModel, psi: FloatArray, psid: FloatArray) -> float:
    """T = 1/2 psi'^T M_s(psi) psi' [J]."""
    M = dynamics(model, psi, np.zeros_like(psid)).M
    return 0.5 * float(psid @ M @ psid)


def potential_energy(model: ArmModel, psi: FloatArray) -> float:
    """V = 1/2 delta^T K delta - g . (sum of mass times position) [J]."""
    nq = model.n_q
    d = psi[nq:]
    V = 0.5 * float(d @ model.K @ d)
    grav = model.gravity
    if np.any(grav != 0.0):
        ch = chain(model, psi, psi, rates=False)
        first = 0.0
        for i in range(model.n_links):
            k = int(model.nmodes[i])
            o = nq + int(model.off[i])
            di = psi[o : o + k]
            Pbar = np.array(
                [
                    model.s1[i] - 0.5 * di @ model.Sbar[i, :k, :k] @ di,
                    model.sphi[i, :k] @ di,
                ]
            )
            first += grav @ (model.m[i] * ch.O[i] + rot(ch.theta[i]) @ Pbar)
            first += model.hub_m[i] * (grav @ ch.O[i])
        first += model.pay_m * (grav @ ch.O[-1])
        V -= first
    return V


def total_energy(model: ArmModel, psi: FloatArray, psid: FloatArray) -> float:
    """T + V [J]; conserved in free, undamped motion."""
    return kinetic_energy(model, psi, psid) + potential_energy(model, psi)


def accelerations(
    model: ArmModel, psi: FloatArray, psid: FloatArray, tau: FloatArray
) -> FloatArray:
    """Forward dynamics: psi'' from eq. (4) under joint torques ``tau`` [N m], (n,)."""
    nq = model.n_q
    dyn = dynamics(model, psi, psid)
    rhs = dyn.g - dyn.h
    rhs[:nq] += tau
    d = psi[nq:]
    dd = psid[nq:]
    rhs[nq:] -= model.K @ d + model.C @ dd
    return cast(FloatArray, np.linalg.solve(dyn.M, rhs))


def flexural_accelerations(
    model: ArmModel, q: FloatArray, qd: FloatArray, qdd: FloatArray, d: FloatArray, dd: FloatArray
) -> FloatArray:
    """Prescribed rigid motion: phi'' from eq. (8), M phi'' = f - G q'' - C phi' - K phi."""
    b = blocks(model, np.concatenate((q, d)), np.concatenate((qd, dd)))
    return solve_flexural(b.M, b.G, b.C, b.K, b.f, qdd, d, dd)


def solve_flexural(
    M: FloatArray,
    G: FloatArray,
    C: FloatArray,
    K: FloatArray,
    f: FloatArray,
    qdd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
) -> FloatArray:
    """Eq. (8) for phi'' given the blocks: M phi'' = f - G q'' - C phi' - K phi, (n_F,) [m/s^2]."""
    return cast(FloatArray, np.linalg.solve(M, f - G @ qdd - C @ dd - K @ d))

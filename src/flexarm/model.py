"""ArmModel: an arm description compiled once into arrays, and :func:`build`.

The kernels (:mod:`flexarm.kinematics`, :mod:`flexarm.dynamics`) read only the fields of
:class:`ArmModel`: numbers and arrays, no objects, so that they can be compiled (numba) and
called millions of times.  All beam integrals are computed here, once; a time step never
integrates over a beam.

Per-link modal arrays are padded to ``nmax`` (the largest number of modes of any link); a
rigid link has ``nmodes[i] == 0`` and zero-filled arrays.  Link ``i``'s flexural coordinates are
``delta[off[i] : off[i] + nmodes[i]]`` of the flexural vector.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from flexarm._types import FloatArray, IntArray
from flexarm.beam import LinkIntegrals, ModeSet, link_integrals
from flexarm.exceptions import InvalidConfig
from flexarm.spec import Arm, Config


class ArmModel(NamedTuple):
    """The arm as arrays (a NamedTuple, so that numba can take it as an argument).

    Attributes:
        n_links: number of links = number of joints n_R.
        n_q: number of joint coordinates n_R.
        n_f: number of flexural coordinates n_F.
        nmax: largest number of modes of one link (array padding).
        L: link lengths, shape (nl,) [m].
        m: link masses rhoA L, (nl,) [kg].
        s1: first moments rhoA L^2/2 about the link base, (nl,) [kg m].
        J0: second moments rhoA L^3/3 about the link base, (nl,) [kg m^2].
        nmodes: modes per link, (nl,) int.
        off: offset of each link's modes in the flexural vector, (nl,) int.
        sphi: int rhoA phi, (nl, nmax) [kg].
        xphi: int rhoA x phi, (nl, nmax) [kg m].
        Mpp: int rhoA phi phi^T, (nl, nmax, nmax) [kg].
        phiL: phi(L), (nl, nmax) [-].
        dphiL: phi'(L), (nl, nmax) [1/m].
        SL: S(L) = int_0^L phi' phi'^T, (nl, nmax, nmax) [1/m] (zero without stiffening).
        Sbar: int rhoA S, (nl, nmax, nmax) [kg/m] (zero without stiffening).
        XS: int rhoA x S, (nl, nmax, nmax) [kg] (zero without stiffening).
        T3: int rhoA phi_a S_bc, (nl, nmax, nmax, nmax) [kg/m] (zero without stiffening and
            with ``truncation = "quadratic"``, the default).
        T4: int rhoA S_ab S_cd, (nl, nmax, nmax, nmax, nmax) [kg/m^2] (zero without stiffening
            and with ``truncation = "quadratic"``).
        quartic: 1 if T3 and T4 may be non-zero (``truncation = "kinetic-quartic"``), else 0:
            the dynamics kernel then skips their contractions.
        hub_m: hub mass at each joint (at the link's base), (nl,) [kg].
        hub_I: hub rotary inertia, rotating with the link, (nl,) [kg m^2].
        pay_m: payload mass at the end-effector [kg].
        pay_I: payload rotary inertia about the tip [kg m^2].
        K: flexural stiffness matrix (block diagonal), (n_f, n_f) [N/m].
        C: flexural damping matrix (block diagonal), (n_f, n_f) [N s/m].
        gravity: gravity vector in the base frame, (2,) [m/s^2].
    """

    n_links: int
    n_q: int
    n_f: int
    nmax: int
    L: FloatArray
    m: FloatArray
    s1: FloatArray
    J0: FloatArray
    nmodes: IntArray
    off: IntArray
    sphi: FloatArray
    xphi: FloatArray
    Mpp: FloatArray
    phiL: FloatArray
    dphiL: FloatArray
    SL: FloatArray
    Sbar: FloatArray
    XS: FloatArray
    T3: FloatArray
    T4: FloatArray
    quartic: int
    hub_m: FloatArray
    hub_I: FloatArray
    pay_m: float
    pay_I: float
    K: FloatArray
    C: FloatArray
    gravity: FloatArray


@dataclass(frozen=True)
class BuiltArm:
    """An :class:`ArmModel` with the objects it was built from (for reports and plots).

    Attributes:
        spec: the arm description.
        model: the compiled arrays.
        modesets: per link, its :class:`~flexarm.beam.ModeSet` (None for rigid links).
        integrals: per link, its :class:`~flexarm.beam.LinkIntegrals`.
        flex_labels: a label per flexural coordinate, e.g. ``"link3.mode1"``.
    """

    spec: Arm
    model: ArmModel
    modesets: tuple[ModeSet | None, ...]
    integrals: tuple[LinkIntegrals, ...]
    flex_labels: tuple[str, ...]

    @property
    def n_q(self) -> int:
        """Number of joints n_R."""
        return self.model.n_q

    @property
    def n_f(self) -> int:
        """Number of flexural coordinates n_F."""
        return self.model.n_f

    @property
    def flexible_links(self) -> tuple[int, ...]:
        """0-based indices of the flexible links."""
        return tuple(i for i, ms in enumerate(self.modesets) if ms is not None)


def outboard_load(arm: Arm, i: int) -> tuple[float, float]:
    """Mass and rotary inertia about link ``i``'s tip of everything beyond it, arm extended.

    This is the tip load of De Luca & Siciliano's (1991) clamped-mass modes: the links beyond
    ``i`` as uniform rods along the extension of link ``i``, their hubs (mass and inertia) and
    the payload.

    Args:
        arm: the arm description.
        i: 0-based link index.

    Returns:
        ``(m_t, J_t)`` [kg], [kg m^2].
    """
    m_t = 0.0
    J_t = 0.0
    d = 0.0  # distance of the current joint from link i's tip [m]
    for link in arm.links[i + 1 :]:
        m_t += link.hub_mass + link.mass
        J_t += link.hub_inertia + link.hub_mass * d**2
        Lk = link.length
        J_t += link.mass * (d**2 + d * Lk + Lk**2 / 3.0)
        d += Lk
    m_t += arm.payload.mass
    J_t += arm.payload.inertia + arm.payload.mass * d**2
    return m_t, J_t


def _modeset(arm: Arm, i: int) -> ModeSet | None:
    """The assumed modes of link ``i`` (None for a rigid link), by its ``mode_shape``.

    ``"auto"`` is clamped-loaded (:func:`outboard_load`: everything beyond the link as its tip
    body) for every flexible link that carries something, links or a payload, and
    clamped-free for the last link without a payload (whose load is zero: the same modes).
    The loaded modes converge much faster for a link that carries an arm: on
    ``examples/four_link.toml`` two of them per link put the first two locked-arm
    frequencies 6e-4 % and 0.035 % high, two clamped-free ones 4.4 % and 28 %, and ten
    clamped-free ones still 0.75 % and 4.6 % (``benchmarks/mode_convergence.py``,
    docs/method.md).
    """
    link = arm.links[i]
    if not link.flexible:
        return None
    kind = link.mode_shape
    if kind == "auto":
        last = i == len(arm.links) - 1
        has_payload = arm.payload.mass > 0 or arm.payload.inertia > 0
        kind = "clamped-free" if last and not has_payload else "clamped-loaded"
    if kind == "clamped-free":
        return ModeSet.clamped_free(link.modes, link.length, link.rhoA, link.EI)
    if kind == "clamped-loaded":
        m_t, J_t = outboard_load(arm, i)
        return ModeSet.clamped_mass(link.modes, link.length, link.rhoA, link.EI, m_t, J_t)
    raise InvalidConfig(  # pragma: no cover - spec validates this
        f"links[{i}].mode_shape must be auto, clamped-free or clamped-loaded, got {kind!r}",
        f"links[{i}].mode_shape",
        kind,
    )


def _link_damping(ms: ModeSet, I: LinkIntegrals, zeta: float) -> FloatArray:
    """Damping matrix of one link giving modal damping ratio ``zeta`` to its own clamped modes.

    ``C = M_l Phi diag(2 zeta omega) Phi^T M_l`` with ``(K_l, M_l)`` the link's clamped
    eigenproblem (its mode family's tip load included) and ``Phi`` mass-normalised, so that
    ``Phi^T C Phi = diag(2 zeta omega)`` (the proportional damping assumed by eq. (12)).
    """
    n = ms.n
    M_l = np.array(I.Mpp, dtype=float)
    M_l = M_l + ms.tip_mass * np.outer(I.phiL, I.phiL) + ms.tip_inertia * np.outer(I.dphiL, I.dphiL)
    K_l = np.array(I.Kpp, dtype=float)
    # generalised symmetric eigenproblem via Cholesky
    Lc = np.linalg.cholesky(M_l)
    Li = np.linalg.inv(Lc)
    w2, V = np.linalg.eigh(Li @ K_l @ Li.T)
    Phi = Li.T @ V
    omega = np.sqrt(np.maximum(w2, 0.0))
    C = M_l @ Phi @ np.diag(2.0 * zeta * omega) @ Phi.T @ M_l
    return 0.5 * (C + C.T) if n else C


def build(arm: Arm | Config) -> BuiltArm:
    """Compile an arm description into the arrays the kernels use.

    Args:
        arm: validated arm description (:class:`flexarm.spec.Arm`), or a whole
            :class:`~flexarm.spec.Config` (what :func:`flexarm.load` returns; its ``arm``).

    Returns:
        A :class:`BuiltArm` whose ``.model`` is the :class:`ArmModel`.

    Raises:
        InvalidConfig: ``arm`` is neither an Arm nor a Config.
    """
    if isinstance(arm, Config):
        arm = arm.arm
    if not isinstance(arm, Arm):
        raise InvalidConfig(
            f"flexarm.build needs an Arm or a Config (from flexarm.load), got {type(arm).__name__}",
            "arm",
            type(arm).__name__,
        )
    nl = len(arm.links)
    modesets = tuple(_modeset(arm, i) for i in range(nl))
    integrals = tuple(
        link_integrals(ms, link.length, link.rhoA, link.EI)
        for ms, link in zip(modesets, arm.links, strict=True)
    )
    nmodes = np.array([0 if ms is None else ms.n for ms in modesets], dtype=np.int64)
    nmax = int(nmodes.max()) if nl else 0
    off = np.concatenate([[0], np.cumsum(nmodes)[:-1]]).astype(np.int64)
    n_f = int(nmodes.sum())

    def pad(shape: tuple[int, ...]) -> FloatArray:
        return np.zeros((nl, *shape), dtype=float)

    sphi, xphi, phiL, dphiL = pad((nmax,)), pad((nmax,)), pad((nmax,)), pad((nmax,))
    Mpp, SL, Sbar, XS = pad((nmax,) * 2), pad((nmax,) * 2), pad((nmax,) * 2), pad((nmax,) * 2)
    T3, T4 = pad((nmax,) * 3), pad((nmax,) * 4)
    K = np.zeros((n_f, n_f))
    C = np.zeros((n_f, n_f))
    labels: list[str] = []
    stiff = 1.0 if arm.stiffening else 0.0
    quartic = stiff if arm.truncation == "kinetic-quartic" else 0.0
    for i, (ms, I, link) in enumerate(zip(modesets, integrals, arm.links, strict=True)):
        k = int(nmodes[i])
        if ms is None or k == 0:
            continue
        s = slice(0, k)
        sphi[i, s] = I.sphi
        xphi[i, s] = I.xphi
        phiL[i, s] = I.phiL
        dphiL[i, s] = I.dphiL
        Mpp[i, s, s] = I.Mpp
        SL[i, s, s] = stiff * np.asarray(I.SL)
        Sbar[i, s, s] = stiff * np.asarray(I.Sbar)
        XS[i, s, s] = stiff * np.asarray(I.XS)
        # the link's own kinetic energy to second order in its deflection (the default,
        # consistent with the quadratic strain energy) drops exactly the terms of T3 and T4
        T3[i, s, s, s] = quartic * np.asarray(I.T3)
        T4[i, s, s, s, s] = quartic * np.asarray(I.T4)
        o = int(off[i])
        K[o : o + k, o : o + k] = I.Kpp
        C[o : o + k, o : o + k] = _link_damping(ms, I, link.damping_ratio)
        name = link.name or f"link{i + 1}"
        labels += [f"{name}.mode{a + 1}" for a in range(k)]

    model = ArmModel(
        n_links=nl,
        n_q=nl,
        n_f=n_f,
        nmax=nmax,
        L=np.array([lk.length for lk in arm.links], dtype=float),
        m=np.array([I.m for I in integrals], dtype=float),
        s1=np.array([I.s1 for I in integrals], dtype=float),
        J0=np.array([I.J0 for I in integrals], dtype=float),
        nmodes=nmodes,
        off=off,
        sphi=sphi,
        xphi=xphi,
        Mpp=Mpp,
        phiL=phiL,
        dphiL=dphiL,
        SL=SL,
        Sbar=Sbar,
        XS=XS,
        T3=T3,
        T4=T4,
        quartic=int(quartic != 0.0),
        hub_m=np.array([lk.hub_mass for lk in arm.links], dtype=float),
        hub_I=np.array([lk.hub_inertia for lk in arm.links], dtype=float),
        pay_m=float(arm.payload.mass),
        pay_I=float(arm.payload.inertia),
        K=K,
        C=C,
        gravity=np.array(arm.gravity, dtype=float),
    )
    for arr in model:
        if isinstance(arr, np.ndarray):
            arr.setflags(write=False)
    return BuiltArm(arm, model, modesets, integrals, tuple(labels))


@functools.lru_cache(maxsize=32)
def _build_hashable(arm: Arm) -> BuiltArm:
    return build(arm)


def build_cached(arm: Arm) -> BuiltArm:
    """:func:`build`, cached per (frozen, hashable) arm description.

    A sweep over task or strategy parameters builds its arm once; an unhashable arm
    description (one holding a list) is built afresh.
    """
    try:
        return _build_hashable(arm)
    except TypeError:
        return build(arm)


build_cached.cache_clear = _build_hashable.cache_clear  # type: ignore[attr-defined]

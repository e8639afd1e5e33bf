"""A spatial serial arm as arrays: joints about or along any axes, rigid bodies, flexible beams.

The chain (every vector in the frame named; SI units, radians):

* the **base frame** is the world frame;
* joint ``i`` sits in the *distal frame* ``D_{i-1}`` of body ``i - 1`` (the base frame for the
  first joint) at the fixed transform ``(R0_i, p0_i)``; turning it by ``q_i`` about its unit
  axis ``a_i`` (given in the joint's own frame) gives **body frame** ``B_i``:
  ``R_{B_i} = R_{D_{i-1}} R0_i Rot(a_i, q_i)``, origin ``o_{D_{i-1}} + R_{D_{i-1}} p0_i``;
  a **prismatic** joint slides by ``q_i`` [m] along its axis instead:
  ``R_{B_i} = R_{D_{i-1}} R0_i``, origin ``o_{D_{i-1}} + R_{D_{i-1}} (p0_i + R0_i a_i q_i)``;
* body ``i`` carries a **rigid part** (:class:`RigidBody`: mass, centre of mass and inertia
  about it, in ``B_i``) clamped at the joint, and optionally a **beam** (:class:`Beam`): a
  uniform Euler-Bernoulli beam along ``B_i``'s x axis from the joint, clamped there;
* the **distal frame** ``D_i`` is ``B_i`` for a rigid body; for a flexible body it is the
  deflected, rotated beam tip: origin ``[L, v(L), w(L)]`` in ``B_i`` and orientation
  ``R_{B_i} Rot_z(v'(L)) Rot_y(-w'(L)) Rot_x(theta(L))`` (a small-rotation tip frame from the
  two slopes and the twist, each rotation exact, so that a planar arm bending about z only has
  exactly the planar model's tip angle ``alpha = phi'(L)^T delta``, docs/method.md section 1);
* the **payload** (a :class:`RigidBody` in ``D_n``) and the **tip point** (in ``D_n``) close
  the chain.

A point of a beam at abscissa ``x`` is at ``[x + u(x), v(x), w(x)]`` in ``B_i`` with
``v = phi_y(x)^T delta_y`` (bending in the x-y plane, stiffness ``E I_z``) and
``w = phi_z(x)^T delta_z`` (x-z plane, ``E I_y``), and its section is twisted by
``theta(x) = psi_t(x)^T delta_t`` with ``psi_t,k = sin((2k - 1) pi x / (2 L))`` (clamped-free
torsion shapes; ``delta_t`` in radians).  The axial foreshortening of the inextensible beam,
``u(x) = -1/2 (delta_y^T S_y(x) delta_y + delta_z^T S_z(x) delta_z)`` with
``S_c(x) = int_0^x phi_c' phi_c'^T``, is the planar model's (:mod:`flexarm.kinematics`) in both
planes: it gives the geometric (centrifugal) stiffening of eq. (4)'s ``h``.  It is on by default
(``Beam.stiffening``); off, ``u = 0`` and the deflection is linear in ``delta``.  Bending shapes are
:class:`flexarm.beam.ModeSet` (clamped-free by default; any family may be given, e.g. the
clamped-mass modes of the planar model).  The section's rotary inertia about the beam axis
``rho I_p`` is kept (it is the torsional inertia); the rotary inertia of the section in
bending is not (Euler-Bernoulli).

Link ``i``'s modal coordinates are ``delta[off[i] : off[i] + n_modes[i]]``, ordered
``[delta_y, delta_z, delta_t]``; the generalised coordinates are ``psi = [q; delta]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._jit import njit
from flexarm._types import FloatArray
from flexarm._validate import check_int, check_real
from flexarm.beam import (
    ModeSet,
    S_nodes,
    default_n_quad,
    panels,
    quadrature,
    readonly,
    slope_products,
)
from flexarm.exceptions import InvalidConfig

if TYPE_CHECKING:
    from flexarm.model import BuiltArm
    from flexarm.spec import Arm, Config

__all__ = ["Beam", "RigidBody", "SpatialArm", "from_planar", "log_rotation", "rotation"]

#: Tolerance on unit axes and orthonormal rotations (relative).
_ORTHO_TOL = 1e-9
#: Tolerance of the inertia checks (symmetric, positive semi-definite, triangle inequality),
#: relative to the largest principal moment.
_INERTIA_TOL = 1e-9


def _vector(name: str, value: ArrayLike, shape: tuple[int, ...]) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidConfig(f"{name} must be an array of shape {shape}, got {value!r}", name,
                            value) from None  # fmt: skip
    if arr.shape != shape:
        raise InvalidConfig(f"{name} must have shape {shape}, got {arr.shape}", name, value)
    if not np.all(np.isfinite(arr)):
        raise InvalidConfig(f"{name} must be finite, got {arr.tolist()!r}", name, value)
    return readonly(arr)


def _inertia(name: str, value: ArrayLike) -> FloatArray:
    """A checked 3x3 inertia tensor.

    Symmetric, positive semi-definite, and its principal moments obey the triangle inequality
    (every physical body's do).
    """
    I = np.array(_vector(name, value, (3, 3)))
    scale = max(float(np.max(np.abs(I))), 1e-300)
    if np.max(np.abs(I - I.T)) > _INERTIA_TOL * scale:
        raise InvalidConfig(f"{name} must be symmetric, got {I.tolist()!r}", name, I.tolist())
    ev = np.linalg.eigvalsh(0.5 * (I + I.T))
    tol = _INERTIA_TOL * max(float(ev[-1]), 0.0)
    if ev[0] < -tol:
        raise InvalidConfig(
            f"{name} must be positive semi-definite, its principal moments are {ev.tolist()!r}",
            name,
            I.tolist(),
        )
    if ev[0] + ev[1] < ev[2] - tol:
        raise InvalidConfig(
            f"{name}: principal moments {ev.tolist()!r} break the triangle inequality "
            "(I1 + I2 >= I3): no body has them",
            name,
            I.tolist(),
        )
    return readonly(0.5 * (I + I.T))


@njit(inline="always")
def rotation_into(a: FloatArray, angle: float, out: FloatArray) -> None:
    """``out = I + sin(angle) K + (1 - cos(angle)) K^2``, ``K = [a]x`` (Rodrigues' formula).

    ``a`` a unit axis (3,), ``out`` (3, 3).
    """
    s = math.sin(angle)
    c1 = 1.0 - math.cos(angle)
    a0, a1, a2 = a[0], a[1], a[2]
    # K K = a a^T - |a|^2 I, written out as the product of the two skew matrices
    out[0, 0] = 1.0 + c1 * (-a2 * a2 - a1 * a1)
    out[0, 1] = -s * a2 + c1 * (a1 * a0)
    out[0, 2] = s * a1 + c1 * (a2 * a0)
    out[1, 0] = s * a2 + c1 * (a0 * a1)
    out[1, 1] = 1.0 + c1 * (-a2 * a2 - a0 * a0)
    out[1, 2] = -s * a0 + c1 * (a2 * a1)
    out[2, 0] = -s * a1 + c1 * (a0 * a2)
    out[2, 1] = s * a0 + c1 * (a1 * a2)
    out[2, 2] = 1.0 + c1 * (-a1 * a1 - a0 * a0)


@njit(inline="always")
def log_rotation_into(R: FloatArray, out: FloatArray) -> None:
    """``out``: the rotation vector ``r`` of ``R = Rot(r / |r|, |r|)``, ``|r|`` in [0, pi].

    The inverse of :func:`rotation_into` (the matrix logarithm): ``r = theta / (2 sin theta)
    vee(R - R^T)`` with ``theta = atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2)``; near pi the
    axis from ``(R + R^T) / 2 - cos(theta) I = (1 - cos(theta)) a a^T`` (the column of the
    largest diagonal), its sign from ``vee(R - R^T)``.
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    v0 = 0.5 * (R[2, 1] - R[1, 2])
    v1 = 0.5 * (R[0, 2] - R[2, 0])
    v2 = 0.5 * (R[1, 0] - R[0, 1])
    sv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)  # sin(theta)
    theta = math.atan2(sv, c)  # accurate at every angle (acos loses half the digits near pi)
    if theta < math.pi - 1e-6:
        k = theta / sv if sv > 0.0 else 1.0  # theta / sin(theta), 1 at theta = 0
        out[0], out[1], out[2] = k * v0, k * v1, k * v2
        return
    i = 0  # near pi: (R + R^T) / 2 - cos(theta) I = (1 - cos(theta)) a a^T, its largest column
    if R[1, 1] > R[i, i]:
        i = 1
    if R[2, 2] > R[i, i]:
        i = 2
    a0 = 0.5 * (R[0, i] + R[i, 0]) - (c if i == 0 else 0.0)
    a1 = 0.5 * (R[1, i] + R[i, 1]) - (c if i == 1 else 0.0)
    a2 = 0.5 * (R[2, i] + R[i, 2]) - (c if i == 2 else 0.0)
    na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    if a0 * v0 + a1 * v1 + a2 * v2 < 0.0:
        na = -na
    out[0], out[1], out[2] = theta * a0 / na, theta * a1 / na, theta * a2 / na


def log_rotation(R: ArrayLike) -> FloatArray:
    """The rotation vector of a rotation matrix (:func:`log_rotation_into`), (3,) [rad]."""
    out = np.empty(3)
    log_rotation_into(np.ascontiguousarray(R, dtype=np.float64), out)
    return out


def rotation(axis: ArrayLike, angle: float) -> FloatArray:
    """Rotation matrix about a unit ``axis`` by ``angle`` [rad] (Rodrigues' formula), (3, 3)."""
    out = np.empty((3, 3))
    rotation_into(np.asarray(axis, dtype=np.float64), float(angle), out)
    return out


@dataclass(frozen=True, eq=False)
class RigidBody:
    """A rigid body in a body frame.

    Attributes:
        mass: mass [kg], ``>= 0``.
        com: centre of mass in the frame [m], (3,).
        inertia: inertia tensor about the centre of mass, frame axes [kg m^2], (3, 3):
            symmetric, positive semi-definite, triangle inequality.
    """

    mass: float = 0.0
    com: FloatArray = field(default_factory=lambda: np.zeros(3))
    inertia: FloatArray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        """Check and store read-only copies."""
        object.__setattr__(self, "mass", check_real(self.mass, "mass", ge=0.0))
        object.__setattr__(self, "com", _vector("com", self.com, (3,)))
        object.__setattr__(self, "inertia", _inertia("inertia", self.inertia))

    @staticmethod
    def combine(parts: list[RigidBody]) -> RigidBody:
        """One rigid body with the mass, centre of mass and inertia of ``parts`` (same frame)."""
        m = sum(p.mass for p in parts)
        if m == 0.0:
            return RigidBody(0.0, np.zeros(3), sum((p.inertia for p in parts), np.zeros((3, 3))))
        c = sum((p.mass * p.com for p in parts), np.zeros(3)) / m
        I = np.zeros((3, 3))
        for p in parts:
            d = p.com - c
            I += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return RigidBody(m, c, I)


def _torsion_shape(k: FloatArray, x: FloatArray, deriv: int) -> FloatArray:
    """Derivative ``deriv`` (0-2) of ``sin(k x)`` for each wavenumber ``k``, (len(k), len(x))."""
    arg = k[:, None] * x[None, :]
    if deriv == 0:
        return np.sin(arg)
    if deriv == 1:
        return k[:, None] * np.cos(arg)
    return -(k[:, None] ** 2) * np.sin(arg)


def _foreshortening(ms: ModeSet, L: float, rhoA: float, n_quad: int) -> FloatArray:
    """``[S(L), int rhoA S dx, int rhoA x S dx]`` of one bending family, (3, n, n).

    ``S(x) = int_0^x phi' phi'^T`` on the composite rule of ``n_quad`` nodes, computed as
    :func:`flexarm.beam.link_integrals` computes the planar ``SL``, ``Sbar`` and ``XS``.
    """
    edges, xq, wq = panels(L, n_quad)
    F, C, ip = slope_products(ms, edges, xq.shape[1])
    S = S_nodes(F, C, edges)
    rw = rhoA * wq.ravel()
    return np.array([C[:, -1][ip], (S @ rw)[ip], (S @ (rw * xq.ravel()))[ip]])


@dataclass(frozen=True, eq=False)
class Beam:
    """A uniform Euler-Bernoulli beam along its body's x axis, clamped at the joint.

    Deflection ``v`` along the body's y axis (bending stiffness ``EIz``), ``w`` along z
    (``EIy``), twist ``theta`` about x (``GJ``), each in assumed modes (see the module
    docstring).  Build it with :meth:`clamped_free` or give the bending :class:`ModeSet` s.

    Attributes:
        L: length [m].
        rhoA: mass per unit length [kg/m].
        EIy: bending stiffness for deflection along z, ``E I_y`` [N m^2].
        EIz: bending stiffness for deflection along y, ``E I_z`` [N m^2].
        GJ: torsional stiffness ``G J`` [N m^2] (``J`` the torsion constant).
        rhoIp: rotary inertia of the section about the beam axis per length ``rho I_p`` [kg m].
        modes_y: the shapes of ``v`` (``None``: no bending in the x-y plane).
        modes_z: the shapes of ``w`` (``None``: no bending in the x-z plane).
        n_torsion: number of torsion modes [-].
        n_quad: Gauss-Legendre nodes along the beam (default: :func:`flexarm.beam.default_n_quad`
            of the richest family, at least enough for the torsion shapes).
        stiffening: keep the axial foreshortening ``u`` (module docstring), and with it the
            geometric (centrifugal) stiffening; ``False``: ``u = 0``.
        fore: the foreshortening integrals of both bending families on the beam's
            coordinates, ``[S(L), int rhoA S dx, int rhoA x S dx]`` with
            ``S = S_y + S_z`` (each on its own family's block), (3, n, n); zero without
            stiffening.
    """

    L: float
    rhoA: float
    EIy: float
    EIz: float
    GJ: float = 0.0
    rhoIp: float = 0.0
    modes_y: ModeSet | None = None
    modes_z: ModeSet | None = None
    n_torsion: int = 0
    n_quad: int | None = None
    stiffening: bool = True
    x: FloatArray = field(init=False, repr=False)
    w: FloatArray = field(init=False, repr=False)
    shapes: FloatArray = field(init=False, repr=False)
    tip: FloatArray = field(init=False, repr=False)
    K: FloatArray = field(init=False, repr=False)
    fore: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Check the fields; tabulate the shapes at the quadrature nodes and the stiffness."""
        L = check_real(self.L, "L", gt=0.0)
        rhoA = check_real(self.rhoA, "rhoA", gt=0.0)
        EIy = check_real(self.EIy, "EIy", gt=0.0)
        EIz = check_real(self.EIz, "EIz", gt=0.0)
        GJ = check_real(self.GJ, "GJ", ge=0.0)
        rhoIp = check_real(self.rhoIp, "rhoIp", ge=0.0)
        nt = check_int(self.n_torsion, "n_torsion", ge=0)
        if nt and (GJ == 0.0 or rhoIp == 0.0):
            raise InvalidConfig(
                f"torsion modes need GJ > 0 and rhoIp > 0, got GJ={self.GJ!r}, "
                f"rhoIp={self.rhoIp!r}",
                "GJ" if GJ == 0.0 else "rhoIp",
                self.GJ if GJ == 0.0 else self.rhoIp,
            )
        for name, ms in (("modes_y", self.modes_y), ("modes_z", self.modes_z)):
            if ms is None:
                continue
            if not isinstance(ms, ModeSet):
                raise InvalidConfig(f"{name} must be a ModeSet or None, got {ms!r}", name, ms)
            if abs(ms.L - L) > 1e-12 * L or abs(ms.rhoA - rhoA) > 1e-12 * rhoA:
                raise InvalidConfig(
                    f"{name} is for L={ms.L!r}, rhoA={ms.rhoA!r}, the beam has L={L!r}, "
                    f"rhoA={rhoA!r}",
                    name,
                    ms.L,
                )
        ny = 0 if self.modes_y is None else self.modes_y.n
        nz = 0 if self.modes_z is None else self.modes_z.n
        if self.n_quad is None:
            nq = max(default_n_quad(self.modes_y), default_n_quad(self.modes_z))
            # the torsion integrands oscillate with wavenumber up to (2 nt - 1) pi / L
            nq = max(nq, 20 * max(2, math.ceil((2 * nt - 1) / 1.5)))
        else:
            nq = int(self.n_quad)
            if nq < 1:
                raise InvalidConfig(f"n_quad must be >= 1, got {self.n_quad!r}", "n_quad", nq)
        x, w = quadrature(L, nq)
        n = ny + nz + nt
        # shapes[k, c, q]: derivative k (0..2) of the deflection of coordinate c at node q,
        # as a 3-vector row: rows of [v, w, theta] (see _tabulate)
        S = np.zeros((3, 3, n, x.size))  # (derivative, component v/w/theta, coordinate, node)
        T = np.zeros((3, 3, n))  # the same at the tip x = L
        ends = np.array([L])
        kt = (2.0 * np.arange(1, nt + 1) - 1.0) * math.pi / (2.0 * L)
        for d in range(3):
            if self.modes_y is not None:
                S[d, 0, :ny] = self.modes_y.shape(x, d)
                T[d, 0, :ny] = self.modes_y.shape(ends, d)[:, 0]
            if self.modes_z is not None:
                S[d, 1, ny : ny + nz] = self.modes_z.shape(x, d)
                T[d, 1, ny : ny + nz] = self.modes_z.shape(ends, d)[:, 0]
            if nt:
                S[d, 2, ny + nz :] = _torsion_shape(kt, x, d)
                T[d, 2, ny + nz :] = _torsion_shape(kt, ends, d)[:, 0]
        if not isinstance(self.stiffening, (bool, np.bool_)):
            raise InvalidConfig(f"stiffening must be true or false, got {self.stiffening!r}",
                                "stiffening", self.stiffening)  # fmt: skip
        fore = np.zeros((3, n, n))
        if self.stiffening:
            for ms, lo in ((self.modes_y, 0), (self.modes_z, ny)):
                if ms is not None and ms.n:
                    fore[:, lo : lo + ms.n, lo : lo + ms.n] = _foreshortening(ms, L, rhoA, nq)
        K = np.zeros((n, n))
        # strain energy 1/2 int (EIz v''^2 + EIy w''^2 + GJ theta'^2) dx
        for comp, stiff, deriv in ((0, EIz, 2), (1, EIy, 2), (2, GJ, 1)):
            F = S[deriv, comp]
            K += (F * (stiff * w)) @ F.T
        for name, value in (
            ("L", L),
            ("rhoA", rhoA),
            ("EIy", EIy),
            ("EIz", EIz),
            ("GJ", GJ),
            ("rhoIp", rhoIp),
            ("n_torsion", nt),
            ("n_quad", nq),
            ("x", readonly(x)),
            ("w", readonly(w)),
            ("shapes", readonly(S)),
            ("tip", readonly(T)),
            ("K", readonly(0.5 * (K + K.T))),
            ("stiffening", bool(self.stiffening)),
            ("fore", readonly(fore)),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def clamped_free(
        cls,
        L: float,
        rhoA: float,
        EIy: float,
        EIz: float,
        GJ: float = 0.0,
        rhoIp: float = 0.0,
        n_bend: int = 2,
        n_torsion: int = 0,
        stiffening: bool = True,
    ) -> Beam:
        """A beam with ``n_bend`` clamped-free modes in each plane and ``n_torsion`` twists.

        Args:
            L: length [m].
            rhoA: mass per unit length [kg/m].
            EIy: stiffness of bending along z [N m^2].
            EIz: stiffness of bending along y [N m^2].
            GJ: torsional stiffness [N m^2].
            rhoIp: section rotary inertia about the axis per length [kg m].
            n_bend: bending modes per plane [-] (0: no bending).
            n_torsion: torsion modes [-].
            stiffening: keep the foreshortening (the geometric stiffening).

        Returns:
            The beam.
        """
        nb = check_int(n_bend, "n_bend", ge=0)
        L = check_real(L, "L", gt=0.0)
        rhoA = check_real(rhoA, "rhoA", gt=0.0)
        my = ModeSet.clamped_free(nb, L, rhoA, check_real(EIz, "EIz", gt=0.0)) if nb else None
        mz = ModeSet.clamped_free(nb, L, rhoA, check_real(EIy, "EIy", gt=0.0)) if nb else None
        return cls(L, rhoA, EIy, EIz, GJ, rhoIp, my, mz, n_torsion, stiffening=stiffening)

    @property
    def n_y(self) -> int:
        """Bending modes along y [-]."""
        return 0 if self.modes_y is None else self.modes_y.n

    @property
    def n_z(self) -> int:
        """Bending modes along z [-]."""
        return 0 if self.modes_z is None else self.modes_z.n

    @property
    def n(self) -> int:
        """All the beam's modal coordinates [-]."""
        return self.n_y + self.n_z + self.n_torsion

    @property
    def mass(self) -> float:
        """``rhoA L`` [kg]."""
        return self.rhoA * self.L


@dataclass(frozen=True, eq=False)
class SpatialArm:
    """A spatial serial arm of ``n`` revolute or prismatic joints (see the module docstring).

    Attributes:
        axes: joint axes, unit vectors in the joint frames, (n, 3).
        R0: rotation of joint frame ``i`` in distal frame ``i - 1`` (base), (n, 3, 3).
        p0: origin of joint frame ``i`` in distal frame ``i - 1`` (base) [m], (n, 3).
        bodies: the rigid part of each body, in its body frame.
        beams: each body's beam, or ``None`` for a rigid body.
        payload: a rigid body in the last distal frame.
        tip: the end-effector point in the last distal frame [m], (3,).
        gravity: gravity in the base frame [m/s^2], (3,).
        names: a name per body (``link1`` ... by default).
        joint_names: a name per joint, as a controller counts them (``joint1`` ... by
            default; a URDF's joint names).
        prismatic: per joint, whether it slides along its axis (its coordinate a length
            [m]) instead of turning about it (an angle [rad]); default: all revolute.
        off: offset of each body's modal coordinates in ``delta``, (n,) int.
    """

    axes: FloatArray
    R0: FloatArray
    p0: FloatArray
    bodies: tuple[RigidBody, ...]
    beams: tuple[Beam | None, ...]
    payload: RigidBody = field(default_factory=RigidBody)
    tip: FloatArray = field(default_factory=lambda: np.zeros(3))
    gravity: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, -9.81]))
    names: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    prismatic: tuple[bool, ...] = ()
    off: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        """Check shapes, unit axes, rotations; fill the names and offsets."""
        axes = np.array(self.axes, dtype=np.float64)
        if axes.ndim != 2 or axes.shape[1] != 3 or axes.shape[0] < 1:
            raise InvalidConfig(f"axes must have shape (n, 3), got {axes.shape}", "axes", axes)
        n = axes.shape[0]
        axes = np.array(_vector("axes", axes, (n, 3)))
        for i, a in enumerate(axes):
            if abs(float(np.linalg.norm(a)) - 1.0) > _ORTHO_TOL:
                raise InvalidConfig(
                    f"axes[{i}] must be a unit vector, got {a.tolist()!r}", f"axes[{i}]",
                    a.tolist(),
                )  # fmt: skip
        R0 = np.array(_vector("R0", self.R0, (n, 3, 3)))
        for i, R in enumerate(R0):
            if np.max(np.abs(R.T @ R - np.eye(3))) > _ORTHO_TOL or np.linalg.det(R) < 0:
                raise InvalidConfig(
                    f"R0[{i}] must be a rotation matrix, got {R.tolist()!r}", f"R0[{i}]",
                    R.tolist(),
                )  # fmt: skip
        p0 = _vector("p0", self.p0, (n, 3))
        if len(self.bodies) != n or not all(isinstance(b, RigidBody) for b in self.bodies):
            raise InvalidConfig(f"bodies must be {n} RigidBody, got {self.bodies!r}", "bodies",
                                len(self.bodies))  # fmt: skip
        if len(self.beams) != n or not all(b is None or isinstance(b, Beam) for b in self.beams):
            raise InvalidConfig(f"beams must be {n} Beam or None, got {self.beams!r}", "beams",
                                len(self.beams))  # fmt: skip
        if not isinstance(self.payload, RigidBody):
            raise InvalidConfig(f"payload must be a RigidBody, got {self.payload!r}", "payload",
                                self.payload)  # fmt: skip
        names = tuple(self.names) or tuple(f"link{i + 1}" for i in range(n))
        if len(names) != n:
            raise InvalidConfig(f"names must be {n} names, got {names!r}", "names", names)
        joints = tuple(self.joint_names) or tuple(f"joint{i + 1}" for i in range(n))
        if len(joints) != n or len(set(joints)) != n:
            raise InvalidConfig(f"joint_names must be {n} distinct names, got {joints!r}",
                                "joint_names", joints)  # fmt: skip
        slides = tuple(bool(x) for x in self.prismatic) if len(self.prismatic) else (False,) * n
        if len(slides) != n:
            raise InvalidConfig(
                f"prismatic must be {n} flags (one per joint), got {self.prismatic!r}",
                "prismatic",
                list(self.prismatic),
            )
        off, o = [], 0
        for b in self.beams:
            off.append(o)
            o += 0 if b is None else b.n
        for name, value in (
            ("axes", readonly(axes)),
            ("R0", readonly(R0)),
            ("p0", p0),
            ("bodies", tuple(self.bodies)),
            ("beams", tuple(self.beams)),
            ("tip", _vector("tip", self.tip, (3,))),
            ("gravity", _vector("gravity", self.gravity, (3,))),
            ("names", names),
            ("joint_names", joints),
            ("prismatic", slides),
            ("off", tuple(off)),
        ):
            object.__setattr__(self, name, value)

    @property
    def n_q(self) -> int:
        """Number of joints [-]."""
        return int(self.axes.shape[0])

    @property
    def n_f(self) -> int:
        """Number of modal coordinates [-]."""
        return sum(0 if b is None else b.n for b in self.beams)

    @property
    def n(self) -> int:
        """Number of generalised coordinates ``n_q + n_f`` [-]."""
        return self.n_q + self.n_f

    def stiffness(self) -> FloatArray:
        """The system stiffness: zero on the joints, each beam's block on its modes, (n, n)."""
        K = np.zeros((self.n, self.n))
        for b, o in zip(self.beams, self.off, strict=True):
            if b is not None and b.n:
                s = slice(self.n_q + o, self.n_q + o + b.n)
                K[s, s] = b.K
        return K

    def rigid(self) -> SpatialArm:
        """The same chain with every beam removed (a rigid arm without the beams' mass)."""
        return SpatialArm(self.axes, self.R0, self.p0, self.bodies, (None,) * self.n_q,
                          self.payload, self.tip, self.gravity, self.names,
                          self.joint_names, self.prismatic)  # fmt: skip


def from_planar(arm: Arm | Config | BuiltArm) -> SpatialArm:
    """The spatial arm of a planar flexarm arm: every axis z, every beam bending in x-y only.

    The mapping makes the spatial model reproduce the planar one (:mod:`flexarm.dynamics`):
    link ``i``'s frame is the planar link frame (its x axis along the
    link); joint ``i + 1`` sits at the (deflected) tip with the tip slope's rotation, as in the
    planar kinematics.  A rigid link's rod (``rhoA L``, centre at ``L / 2``, ``m L^2 / 12``
    about y and z) and the hub at its joint (point mass; ``hub_inertia`` as a rotor about z,
    given the inertia ``diag(J/2, J/2, J)`` of a disc, which the planar motion does not see)
    form the body's rigid part; a flexible link is a :class:`Beam` with the planar model's
    own mode shapes (clamped-free or clamped-mass, as built) in the x-y plane, no z bending and
    no torsion, plus its hub.  The payload is a point mass and a rotor at the tip; gravity
    ``(g_x, g_y)`` becomes ``(g_x, g_y, 0)``.  Every beam carries the planar arm's
    ``stiffening`` flag: with it, the foreshortening ``u = -1/2 delta^T S(x) delta`` and the
    planar consistent truncation (``truncation = "quadratic"``, the only one the spatial
    model has).

    Args:
        arm: the planar arm (:class:`flexarm.spec.Arm`, a :class:`flexarm.spec.Config`, or a
            :class:`flexarm.model.BuiltArm`; the first two are built with
            :func:`flexarm.model.build`).

    Returns:
        The spatial arm; its ``psi = [q; delta]`` is the planar model's ``psi``.

    Raises:
        InvalidConfig: the planar arm keeps its links' kinetic energy to fourth order
            (``stiffening = true`` with ``truncation = "kinetic-quartic"``).
    """
    from flexarm.model import BuiltArm, build

    built = arm if isinstance(arm, BuiltArm) else build(arm)
    spec = built.spec
    if spec.stiffening and spec.truncation != "quadratic":
        raise InvalidConfig(
            f"the spatial model keeps the consistent truncation only (truncation = "
            f'"quadratic"), the planar arm has truncation = {spec.truncation!r}',
            "arm.truncation",
            spec.truncation,
        )
    stiff = bool(spec.stiffening)
    n = len(spec.links)
    bodies: list[RigidBody] = []
    beams: list[Beam | None] = []
    p0 = np.zeros((n, 3))
    end = np.zeros(3)  # joint i + 1 (the tip after the last link) in distal frame i
    for i, link in enumerate(spec.links):
        L = float(link.length)
        hub = RigidBody(
            float(link.hub_mass),
            np.zeros(3),
            float(link.hub_inertia) * np.diag([0.5, 0.5, 1.0]),
        )
        ms = built.modesets[i]
        if ms is None:
            m = float(built.integrals[i].m)
            rod = RigidBody(m, np.array([L / 2, 0.0, 0.0]), m * L**2 / 12 * np.diag([0, 1, 1]))
            bodies.append(RigidBody.combine([rod, hub]))
            beams.append(None)
            end = np.array([L, 0.0, 0.0])  # a rigid body's distal frame is its body frame
        else:
            bodies.append(hub)
            # EIy (bending out of the plane) is not used: no z modes; any positive value
            beams.append(Beam(L, float(link.rhoA), float(link.EI), float(link.EI), modes_y=ms,
                              stiffening=stiff))  # fmt: skip
            end = np.zeros(3)  # the beam's tip frame
        if i + 1 < n:
            p0[i + 1] = end
    pay = RigidBody(
        float(spec.payload.mass), end, float(spec.payload.inertia) * np.diag([0.5, 0.5, 1.0])
    )
    g = np.array([spec.gravity[0], spec.gravity[1], 0.0], dtype=float)
    return SpatialArm(
        axes=np.tile([0.0, 0.0, 1.0], (n, 1)),
        R0=np.tile(np.eye(3), (n, 1, 1)),
        p0=p0,
        bodies=tuple(bodies),
        beams=tuple(beams),
        payload=pay,
        tip=end,
        gravity=g,
        names=tuple(link.name or f"link{i + 1}" for i, link in enumerate(spec.links)),
        joint_names=spec.joint_names,
    )

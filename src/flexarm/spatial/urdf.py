"""A URDF serial chain of revolute and prismatic joints (any axes) as a :class:`SpatialArm`.

:func:`import_spatial_urdf` reads a URDF with yourdfpy (``pip install "flexarm[urdf]"``).

**The chain.**  The path from the root link to the tip (``tip``, default the leaf behind the
most moving joints); every moving joint must be revolute, continuous or prismatic.  Each
moving joint starts a body: its child link and every link fixed to it (fixed joints, on the
path or beside it) merged, their inertias added, as the planar importer (:mod:`flexarm.urdf`)
does.  A joint off the chain that is not fixed is refused with its name.  The root link and
the links fixed to it are the (immovable) base and do not enter.

**A rigid body** keeps the URDF link's frame as its body frame: the joint's ``<origin>`` is
the fixed transform from the previous body (through the fixed joints between), its ``<axis>``
the joint axis, the merged ``<inertial>`` s its mass, centre of mass and inertia.

**A flexible body** (``flexible``: link name -> ``(n_bend, n_torsion)``, or ``None`` for the
element's ``modes`` and ``torsion_modes``) carries a uniform beam from its joint to the next
moving joint (for the last body: to the tip link's origin): the beam's length is that
distance and its x axis that direction; the body frame is the URDF frame turned so that its
x axis runs along the beam (its y axis is the URDF frame's y axis made normal to the beam, or
its z axis if the beam runs along y).  The beam's section and material come from a
``<flexarm:beam>`` element in the ``<link>`` (namespace :data:`flexarm.urdf.NAMESPACE`)::

    <flexarm:beam shape="tube" outer_diameter="0.06" inner_diameter="0.052"
                  material="aluminium" poisson="0.33" modes="2" torsion_modes="1"/>

``shape`` is ``tube`` (``outer_diameter``, ``inner_diameter``), ``rectangle`` (``width``
along the beam frame's y axis, ``height`` along z; torsion constant by the series
approximation ``a b^3 (1/3 - 0.21 (b/a)(1 - b^4 / (12 a^4)))``) or ``direct`` (``rhoA``,
``EIy``, ``EIz``, ``GJ``, ``rhoIp``); the material is a registry ``material`` or ``E`` [Pa] and
``density`` [kg/m^3], with ``G`` [Pa] or ``poisson`` (default 0.3; ``G = E / (2 (1 + nu))``).
The bending shapes are clamped-free.

The URDF ``<inertial>`` of a flexible link is the whole body, beam included (so that a rigid
reader of the same file sees the right mass): the beam's own mass, first moment and inertia
as a rigid rod (``rhoA L``, centre at ``L / 2``, ``diag(rhoIp L, rhoA L^3 / 12, rhoA L^3 / 12)``)
are subtracted from it, and the rest is the body's rigid part, clamped at the joint.  A rest
that is no body (negative mass, an inertia not positive semi-definite) is refused with the
numbers.  So at zero deflection the flexible arm has exactly the rigid URDF's mass
distribution.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flexarm.beam import ModeSet
from flexarm.exceptions import InvalidConfig
from flexarm.spatial.chain import Beam, RigidBody, SpatialArm
from flexarm.spec import JointLimits, Material
from flexarm.urdf import _bad, _beams, _load, _tree, urdf_limits

__all__ = ["import_spatial_urdf", "joint_limits"]

_KEYS = ("shape", "outer_diameter", "inner_diameter", "width", "height", "rhoA", "EIy", "EIz",
         "GJ", "rhoIp", "material", "E", "density", "G", "poisson", "modes",
         "torsion_modes")  # fmt: skip
_DEFAULT_POISSON = 0.3
_LENGTH_TOL = 1e-9


def _num(path: Path, link: str, attrs: Mapping[str, str], key: str) -> float:
    if key not in attrs:
        raise _bad(path, f"link {link!r}: <flexarm:beam> needs {key!r}", None,
                   f"flexarm:beam.{key}")  # fmt: skip
    try:
        v = float(attrs[key])
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v < 0:
        raise _bad(path, f"link {link!r}: <flexarm:beam {key}> must be a finite number >= 0, "
                   f"got {attrs[key]!r}", attrs[key], f"flexarm:beam.{key}")  # fmt: skip
    return v


def _section(path: Path, link: str, attrs: Mapping[str, str]) -> dict[str, float]:
    """``rhoA, EIy, EIz, GJ, rhoIp`` of a ``<flexarm:beam>``."""
    shape = attrs.get("shape", "")
    if shape == "direct":
        return {k: _num(path, link, attrs, k) for k in ("rhoA", "EIy", "EIz", "GJ", "rhoIp")}
    if "material" in attrs:
        try:
            mat = Material.named(attrs["material"])
        except InvalidConfig as error:
            raise _bad(path, f"link {link!r} <flexarm:beam material>: {error}",
                       attrs["material"], "flexarm:beam.material") from None  # fmt: skip
        E, rho = mat.E, mat.density
    else:
        E, rho = _num(path, link, attrs, "E"), _num(path, link, attrs, "density")
    if "G" in attrs:
        G = _num(path, link, attrs, "G")
    else:
        nu = _num(path, link, attrs, "poisson") if "poisson" in attrs else _DEFAULT_POISSON
        G = E / (2.0 * (1.0 + nu))
    if shape == "tube":
        D = _num(path, link, attrs, "outer_diameter")
        d = _num(path, link, attrs, "inner_diameter")
        if not 0 <= d < D:
            raise _bad(path, f"link {link!r}: <flexarm:beam> inner_diameter {d!r} must be below "
                       f"outer_diameter {D!r}", d, "flexarm:beam.inner_diameter")  # fmt: skip
        A = math.pi / 4 * (D**2 - d**2)
        Iy = Iz = math.pi / 64 * (D**4 - d**4)
        J = Ip = Iy + Iz
    elif shape == "rectangle":
        b_y = _num(path, link, attrs, "width")
        h_z = _num(path, link, attrs, "height")
        A = b_y * h_z
        Iz = h_z * b_y**3 / 12
        Iy = b_y * h_z**3 / 12
        Ip = Iy + Iz
        a, b = max(b_y, h_z), min(b_y, h_z)
        J = a * b**3 * (1 / 3 - 0.21 * (b / a) * (1 - b**4 / (12 * a**4)))
    else:
        raise _bad(path, f"link {link!r}: <flexarm:beam shape> must be tube, rectangle or "
                   f"direct, got {shape!r}", shape, "flexarm:beam.shape")  # fmt: skip
    return {"rhoA": rho * A, "EIy": E * Iy, "EIz": E * Iz, "GJ": G * J, "rhoIp": rho * Ip}


def _frame_along(u: np.ndarray) -> np.ndarray:
    """A rotation whose x axis is the unit vector ``u`` (y: the frame's y made normal to u)."""
    y = np.array([0.0, 1.0, 0.0]) - u[1] * u
    if np.linalg.norm(y) < 1e-6:
        y = np.array([0.0, 0.0, 1.0]) - u[2] * u
    y /= np.linalg.norm(y)
    return np.column_stack([u, y, np.cross(u, y)])


class _Body:
    """Merged URDF links: mass, first moment, inertia about the frame origin (body frame)."""

    def __init__(self) -> None:
        self.m = 0.0
        self.first = np.zeros(3)
        self.I0 = np.zeros((3, 3))

    def add(self, mass: float, com: np.ndarray, inertia_com: np.ndarray) -> None:
        self.m += mass
        self.first += mass * com
        self.I0 += inertia_com + mass * (float(com @ com) * np.eye(3) - np.outer(com, com))

    def rigid(self, R: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Mass, centre of mass and inertia about it in the frame turned by ``R``."""
        c = self.first / self.m if self.m > 0 else np.zeros(3)
        Ic = self.I0 - self.m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        return self.m, R.T @ c, R.T @ Ic @ R


def _origin(T: Any) -> np.ndarray:
    return np.asarray(T if T is not None else np.eye(4), dtype=float)


def joint_limits(path: str | Path, tip: str | None = None) -> JointLimits:
    """The URDF's ``<limit>`` of the joints of :func:`import_spatial_urdf`'s chain.

    In the arm's joint coordinates (the URDF's, no offsets): ``lower``/``upper`` [rad] of
    revolute joints ([m] of prismatic ones), ``velocity`` [rad/s or m/s] and ``effort``
    [N m or N]; a quantity is kept only if every joint gives it
    (:func:`flexarm.urdf.urdf_limits`).  What the ``qp`` strategy keeps to
    (:func:`flexarm.spatial.run.simulate`'s ``limits``).
    """
    p = Path(path)
    chain = _tree(p, _load(p).robot, {}, tip)[5]
    moving = [j for j in chain if j.type != "fixed"]
    return urdf_limits(moving, [0.0] * len(moving))


def import_spatial_urdf(
    path: str | Path,
    flexible: Mapping[str, tuple[int, int] | int | None] | None = None,
    tip: str | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    stiffening: bool = True,
) -> SpatialArm:
    """The spatial arm a URDF describes (see the module docstring).

    Args:
        path: the URDF file.
        flexible: the links that bend, by URDF link name: ``(n_bend, n_torsion)`` (bending
            modes per plane, torsion modes), an int (bending modes, no torsion), or None (the
            element's ``modes``, default 2, and ``torsion_modes``, default 1).
        tip: the end-effector's link (default: the leaf behind the most moving joints).
        gravity: gravity in the root link's frame [m/s^2].
        stiffening: every beam's foreshortening and with it the geometric (centrifugal)
            stiffening (:class:`~flexarm.spatial.chain.Beam`).

    Returns:
        The arm; its joint coordinates are the URDF's joint angles.

    Raises:
        InvalidConfig: the file cannot be read, the chain is not a serial chain of revolute
            joints, a flexible link has no beam, no length or a rigid rest that is no body;
            the message names the joint or link and the value.
    """
    p = Path(path)
    robot = _load(p).robot
    beams = _beams(p, _KEYS)
    flexible = dict(flexible or {})
    links, child_joints, _, _, tip, chain = _tree(p, robot, flexible, tip)
    for j in chain:
        if j.type not in ("revolute", "continuous", "prismatic", "fixed"):
            raise _bad(p, f"joint {j.name!r} is {j.type}; spatial arms have revolute, "
                       "continuous and prismatic joints", j.type, f"joint {j.name}")  # fmt: skip
    moving = [j for j in chain if j.type != "fixed"]
    if not moving:
        raise _bad(p, f"no moving joint between the root and {tip!r}", tip, "tip")

    # each moving joint's origin (and the tip's) in the previous body's URDF frame, through
    # the fixed joints between; the first in the root frame
    T_in_prev: list[np.ndarray] = []
    T = np.eye(4)
    for j in chain:
        T = T @ _origin(j.origin)
        if j.type != "fixed":
            T_in_prev.append(T)
            T = np.eye(4)
    T_tip = T  # the tip link in the last body's URDF frame

    # the bodies: each moving joint's child with everything fixed to it (body frame)
    bodies: list[_Body] = []
    for k, j in enumerate(moving):
        body = _Body()
        stack: list[tuple[str, np.ndarray]] = [(j.child, np.eye(4))]
        while stack:
            ln, Tl = stack.pop()
            inertial = links[ln].inertial
            if inertial is not None and inertial.mass:
                Ti = Tl @ _origin(inertial.origin)
                R = Ti[:3, :3]
                body.add(float(inertial.mass), Ti[:3, 3], R @ np.asarray(inertial.inertia) @ R.T)
            for jj in child_joints.get(ln, []):
                if jj.type == "fixed":
                    stack.append((jj.child, Tl @ _origin(jj.origin)))
                elif not (k + 1 < len(moving) and jj is moving[k + 1]):
                    raise _bad(p, f"joint {jj.name!r} branches off the chain to {tip!r} "
                               "(spatial arms are serial chains)", jj.name,
                               f"joint {jj.name}")  # fmt: skip
        bodies.append(body)

    n = len(moving)
    nexts = [*T_in_prev[1:], T_tip]  # the next joint (the tip) in body k's URDF frame
    Rb: list[np.ndarray] = []  # body frame = URDF frame turned by Rb
    out_beams: list[Beam | None] = []
    out_bodies: list[RigidBody] = []
    for k, j in enumerate(moving):
        lname = j.child
        if lname not in flexible:
            Rb.append(np.eye(3))
            out_beams.append(None)
            m, c, I = bodies[k].rigid(np.eye(3))
            out_bodies.append(_rigid(p, lname, m, c, I))
            continue
        if lname not in beams:
            raise _bad(p, f"link {lname!r} is flexible but has no <flexarm:beam> element",
                       lname, f"link {lname}")  # fmt: skip
        attrs = beams[lname]
        spec = flexible[lname]
        if spec is None:
            nb = int(_num(p, lname, attrs, "modes")) if "modes" in attrs else 2
            nt = int(_num(p, lname, attrs, "torsion_modes")) if "torsion_modes" in attrs else 1
        elif isinstance(spec, tuple):
            nb, nt = spec
        else:
            nb, nt = int(spec), 0
        d = nexts[k][:3, 3]
        L = float(np.linalg.norm(d))
        if L <= _LENGTH_TOL:
            raise _bad(p, f"link {lname!r} is flexible but the next joint (or the tip) is at its "
                       "joint: the beam has no length", L, f"link {lname}")  # fmt: skip
        R = _frame_along(d / L)
        Rb.append(R)
        sec = _section(p, lname, attrs)
        beam = _beam(p, lname, L, sec, nb, nt, stiffening)
        out_beams.append(beam)
        # the rigid rest: the URDF body minus the beam as a rigid rod (in the beam frame)
        m, c, I = bodies[k].rigid(R)
        mb = beam.mass
        cb = np.array([L / 2, 0.0, 0.0])
        Ib = np.diag([beam.rhoIp * L, mb * L**2 / 12, mb * L**2 / 12])
        mr = m - mb
        if mr < -1e-9 * max(m, mb):
            raise _bad(p, f"link {lname!r}: its URDF mass {m:.6g} kg is below its beam's "
                       f"{mb:.6g} kg (the <inertial> holds the whole body, beam included)",
                       m, f"link {lname}")  # fmt: skip
        mr = max(mr, 0.0)
        first = m * c - mb * cb
        I0 = I + m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        I0 -= Ib + mb * (float(cb @ cb) * np.eye(3) - np.outer(cb, cb))
        cr = first / mr if mr > 0 else np.zeros(3)
        Ir = I0 - mr * (float(cr @ cr) * np.eye(3) - np.outer(cr, cr))
        out_bodies.append(_rigid(p, lname, mr, cr, Ir, rest=True))

    axes = np.zeros((n, 3))
    R0 = np.zeros((n, 3, 3))
    p0 = np.zeros((n, 3))
    for k, j in enumerate(moving):
        a = np.asarray(j.axis if j.axis is not None else [1.0, 0.0, 0.0], dtype=float)
        a = a / np.linalg.norm(a)
        axes[k] = Rb[k].T @ a
        # previous distal frame D = (prev URDF frame) * Rb_prev * Trans(L_prev e_x) at rest;
        # the joint's origin in it
        Tj = T_in_prev[k]
        if k == 0:
            R_prev, p_prev = np.eye(3), np.zeros(3)
        else:
            R_prev = Rb[k - 1]
            b = out_beams[k - 1]
            p_prev = R_prev @ np.array([b.L, 0.0, 0.0]) if b is not None else np.zeros(3)
        R0[k] = R_prev.T @ Tj[:3, :3] @ Rb[k]
        p0[k] = R_prev.T @ (Tj[:3, 3] - p_prev)
    R_last = Rb[-1]
    b_last = out_beams[-1]
    p_last = R_last @ np.array([b_last.L, 0.0, 0.0]) if b_last is not None else np.zeros(3)
    tip_point = R_last.T @ (T_tip[:3, 3] - p_last)
    return SpatialArm(
        axes=axes,
        R0=R0,
        p0=p0,
        bodies=tuple(out_bodies),
        beams=tuple(out_beams),
        tip=tip_point,
        gravity=np.asarray(gravity, dtype=float),
        names=tuple(j.child for j in moving),
        joint_names=tuple(j.name for j in moving),
        prismatic=tuple(j.type == "prismatic" for j in moving),
    )


def _beam(path: Path, link: str, L: float, sec: dict[str, float], nb: int, nt: int,
          stiffening: bool) -> Beam:  # fmt: skip
    try:
        my = ModeSet.clamped_free(nb, L, sec["rhoA"], sec["EIz"]) if nb else None
        mz = ModeSet.clamped_free(nb, L, sec["rhoA"], sec["EIy"]) if nb else None
        return Beam(L, sec["rhoA"], sec["EIy"], sec["EIz"], sec["GJ"], sec["rhoIp"], my, mz, nt,
                    stiffening=stiffening)  # fmt: skip
    except InvalidConfig as error:
        raise _bad(path, f"link {link!r} <flexarm:beam>: {error}", error.value,
                   f"flexarm:beam.{error.field}") from None  # fmt: skip


def _rigid(path: Path, link: str, m: float, c: np.ndarray, I: np.ndarray,
           rest: bool = False) -> RigidBody:  # fmt: skip
    try:
        return RigidBody(m, c, 0.5 * (I + I.T))
    except InvalidConfig as error:
        what = "its inertial minus its beam's" if rest else "its inertial"
        raise _bad(path, f"link {link!r}: {what} is no rigid body ({error})", error.value,
                   f"link {link}") from None  # fmt: skip

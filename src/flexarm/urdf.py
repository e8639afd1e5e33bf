"""A URDF robot as a flexarm model file: planar serial chains of revolute joints.

:func:`import_urdf` reads a URDF (with yourdfpy, ``pip install "flexarm[urdf]"``) and returns
the :class:`~flexarm.spec.Config` of its arm, which :func:`flexarm.config.dumps` writes as a
model file (``flexarm import-urdf robot.urdf --flexible LINK[:modes] > arm.toml``).  A model
file's arm is planar, so the chain must be one: every moving joint revolute (or continuous),
all their axes parallel and pointing the same way.  Anything else is refused with the joint
named, before any link's beam is read; a spatial chain runs as a spatial arm
(:func:`flexarm.spatial.urdf.import_spatial_urdf`, ``flexarm spatial-run``; docs/spatial.md).

**The chain.**  The path from the root link to the tip (``tip``, default the one leaf of the
tree): each revolute joint starts a flexarm link, and every link fixed to it (fixed joints,
on the path or beside it) is merged into it, its inertia added.  Link ``i`` runs from joint
``i`` to joint ``i + 1`` (the last to the tip frame), in the plane normal to the joints' axis;
its length is that distance in the plane (an offset along the axis does not enter planar
dynamics).  The plane's x axis is the base's x axis projected onto it (its y axis, if x is
the joints' axis); gravity is projected onto the plane.

**Joint angles.**  flexarm's angle of joint ``i`` is link ``i``'s direction relative to link
``i - 1`` (the first relative to the plane's x axis), so at the URDF's zero configuration it
is the angle between the two links there: that angle is the joint's ``joint_offset_deg``, and
``q_flexarm = q_urdf + offset``.  The initial state is the URDF's zero configuration; the
limits (``<limit lower upper velocity effort>``) are shifted by the offsets.  An exported
trajectory gives the controller ``q_urdf`` (:mod:`flexarm.studies.trajectory`).

**A rigid link's mass.**  flexarm's rigid link is a uniform rod (``rhoA``, a ``direct``
section) with a point mass at each end (the hub at its base, ``hub_mass``; the next link's hub
at its tip, or the payload) and a hub inertia about the joint.  The URDF body's mass ``m``,
centre of mass at ``c`` along the link and inertia ``I_c`` about the joint's axis through it
are matched exactly: mass and first moment by the rod and the two point masses (the rod as
heavy as the centre of mass allows: ``m_rod = 2 m c / L`` with the rest at the base for
``c <= L / 2``, ``m_rod = 2 m (1 - c / L)`` with the rest at the tip beyond), the second moment
about the joint, ``I_c + m c^2``, by the hub inertia.  A centre of mass off the line joint to
joint, or an ``I_c`` below the rod's own, cannot be represented and is refused with the numbers.

**A flexible link** (``flexible``: link name -> number of modes) is a beam whose section and
material are given by a ``<flexarm:beam>`` element inside the URDF ``<link>`` (namespace
:data:`NAMESPACE`; other URDF parsers ignore it)::

    <link name="forearm">
      <flexarm:beam shape="rectangle" height="0.05" width="0.005" material="aluminium"
                    modes="2" damping_ratio="0.01"/>
      ...

with the attributes of a model file's ``section`` (``shape`` and its dimensions [m], or ``EI``
[N m^2] and ``rhoA`` [kg/m] for ``shape="direct"``), ``material`` (a registry name) or ``E``
[Pa] and ``density`` [kg/m^3], and optionally ``modes``, ``damping_ratio`` and ``mode_shape``.
The beam's mass replaces the URDF body's (a warning gives both).
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.spec import (
    Arm,
    Config,
    InitialState,
    JointLimits,
    Link,
    Material,
    Payload,
    Section,
)

#: The XML namespace of flexarm's URDF extension elements (``xmlns:flexarm=...``).
NAMESPACE = "https://flexarm.readthedocs.io/urdf"

#: The stiffness written for a rigid link's ``direct`` section [N m^2] (unused while rigid).
RIGID_EI = 1e15

#: Tolerances: parallel axes (sine of the angle), a centre of mass on the link's line and a
#: non-negative hub inertia (relative to the link's length and to m L^2).
AXIS_TOL = 1e-9
LINE_TOL = 1e-9
INERTIA_TOL = 1e-12

_BEAM_SECTION = ("shape", "height", "width", "diameter", "outer_diameter", "inner_diameter")
_BEAM_KEYS = (*_BEAM_SECTION, "EI", "rhoA", "material", "E", "density", "modes",
              "damping_ratio", "mode_shape")  # fmt: skip


def _bad(path: Path, what: str, value: object = None, field: str = "urdf") -> InvalidConfig:
    return InvalidConfig(f"{path}: {what}", field, value)


def _load(path: Path) -> Any:
    try:
        import yourdfpy
    except ImportError:
        raise InvalidConfig(
            'import-urdf needs yourdfpy: pip install "flexarm[urdf]"', "urdf", str(path)
        ) from None
    if not path.is_file():
        raise _bad(path, "no such file", str(path))
    try:
        return yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as error:  # noqa: BLE001 - the parser's own message, with the file
        raise _bad(path, f"not a URDF yourdfpy can read ({error})", str(path)) from None


def _xml(path: Path) -> ET.Element:
    """The file's XML root (a file yourdfpy reads may still not be well-formed XML)."""
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as error:
        raise _bad(path, f"not well-formed XML ({error})", str(path)) from None


def _beams(path: Path, keys: tuple[str, ...] = _BEAM_KEYS) -> dict[str, dict[str, str]]:
    """The ``<flexarm:beam>`` attributes of each link that has one (``keys``: the valid ones)."""
    out: dict[str, dict[str, str]] = {}
    for link in _xml(path).iter("link"):
        for child in link:
            if child.tag == f"{{{NAMESPACE}}}beam":
                name = link.get("name", "")
                unknown = sorted(set(child.attrib) - set(keys))
                if unknown:
                    raise _bad(
                        path,
                        f"link {name!r}: <flexarm:beam> has unknown attributes {unknown}; "
                        f"valid: {', '.join(keys)}",
                        unknown,
                        "flexarm:beam",
                    )
                out[name] = dict(child.attrib)
    return out


def _number(path: Path, link: str, attrs: Mapping[str, str], key: str) -> float:
    try:
        value = float(attrs[key])
    except ValueError:
        raise _bad(
            path, f"link {link!r}: <flexarm:beam {key}> must be a number, got {attrs[key]!r}",
            attrs[key], f"flexarm:beam.{key}",
        ) from None  # fmt: skip
    return value


class _Tree(NamedTuple):
    """A URDF's links as a tree, and the chain of joints from its root to the tip."""

    links: dict[str, Any]
    child_joints: dict[str, list[Any]]
    parent_joint: dict[str, Any]
    roots: list[str]
    tip: str
    chain: list[Any]


def _tree(p: Path, robot: Any, flexible: Mapping[str, object], tip: str | None) -> _Tree:
    """The tree of ``robot`` and its chain of joints from the root to ``tip``.

    The default tip is the leaf behind the most moving joints (a motor or a camera fixed to a
    link beside the chain is a leaf too).
    """
    links = {link.name: link for link in robot.links}
    unknown = sorted(set(flexible) - set(links))
    if unknown:
        raise _bad(p, f"flexible names links {unknown} the URDF does not have", unknown,
                   "flexible")  # fmt: skip
    child_joints: dict[str, list[Any]] = {}
    parent_joint: dict[str, Any] = {}
    for j in robot.joints:
        child_joints.setdefault(j.parent, []).append(j)
        parent_joint[j.child] = j
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise _bad(p, f"the links do not form one tree (roots {roots})", roots)

    def moving_above(name: str) -> int:
        count = 0
        while name in parent_joint:
            count += parent_joint[name].type != "fixed"
            name = parent_joint[name].parent
        return count

    if tip is None:
        leaves = [name for name in links if name not in child_joints]
        most = max(moving_above(name) for name in leaves)
        ends = [name for name in leaves if moving_above(name) == most]
        if len(ends) != 1:
            raise _bad(p, f"the tree has several leaves {ends}: give the tip (--tip)", ends,
                       "tip")  # fmt: skip
        tip = ends[0]
    if tip not in links:
        raise _bad(p, f"tip {tip!r} is not a link of the URDF", tip, "tip")
    chain: list[Any] = []  # joints root -> tip
    name = tip
    while name in parent_joint:
        chain.append(parent_joint[name])
        name = parent_joint[name].parent
    chain.reverse()
    return _Tree(links, child_joints, parent_joint, roots, tip, chain)


def _flexible_link(
    path: Path, name: str, length: float, attrs: Mapping[str, str], modes: int | None,
    hub_mass: float, hub_inertia: float, joint: str, offset: float,
) -> Link:  # fmt: skip
    """A flexible link from its ``<flexarm:beam>`` attributes."""
    shape = attrs.get("shape", "")
    section_args = {
        k: _number(path, name, attrs, k) for k in (*_BEAM_SECTION[1:], "EI", "rhoA") if k in attrs
    }
    material: Material | None = None
    if "material" in attrs:
        try:
            material = Material.named(attrs["material"])
        except InvalidConfig as error:
            raise _bad(
                path, f"link {name!r} <flexarm:beam material>: {error}", attrs["material"],
                "flexarm:beam.material",
            ) from None  # fmt: skip
    elif "E" in attrs or "density" in attrs:
        material = Material(
            _number(path, name, attrs, "E") if "E" in attrs else math.nan,
            _number(path, name, attrs, "density") if "density" in attrs else math.nan,
        )
    if modes is None:
        modes = int(_number(path, name, attrs, "modes")) if "modes" in attrs else 2
    damping = _number(path, name, attrs, "damping_ratio") if "damping_ratio" in attrs else 0.0
    try:
        return Link(
            length,
            Section(shape, **section_args),
            material,
            flexible=True,
            modes=modes,
            damping_ratio=damping,
            mode_shape=attrs.get("mode_shape", "auto"),
            hub_mass=hub_mass,
            hub_inertia=hub_inertia,
            name=name,
            joint=joint,
            joint_offset=offset,
        )
    except InvalidConfig as error:
        raise _bad(
            path, f"link {name!r} <flexarm:beam>: {error}", error.value, "flexarm:beam"
        ) from None


def _tidy(x: float) -> float:
    """``x`` to 12 significant digits (a model file shows 0.6, not 0.6000000000000001)."""
    return float(f"{x:.12g}")


class _Body:
    """A rigid body: the mass, centre of mass and inertia tensor of merged URDF links (world)."""

    def __init__(self) -> None:
        self.m = 0.0
        self.first = np.zeros(3)  # sum m_k c_k
        self.I0 = np.zeros((3, 3))  # inertia about the world origin

    def add(self, mass: float, com: np.ndarray, inertia_com: np.ndarray) -> None:
        r = np.asarray(com, dtype=float)
        self.m += mass
        self.first += mass * r
        self.I0 += inertia_com + mass * (float(r @ r) * np.eye(3) - np.outer(r, r))

    def com(self) -> np.ndarray:
        return self.first / self.m if self.m > 0 else np.zeros(3)

    def inertia_com(self) -> np.ndarray:
        c = self.com()
        return self.I0 - self.m * (float(c @ c) * np.eye(3) - np.outer(c, c))


def import_urdf(
    path: str | Path,
    flexible: Mapping[str, int | None] | None = None,
    tip: str | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
) -> Config:
    """The planar arm a URDF describes, as a Config without a task (see the module docstring).

    Args:
        path: the URDF file.
        flexible: the links that bend, by URDF link name, each with its number of modes
            (None: the ``<flexarm:beam modes>`` attribute, else 2).
        tip: the end-effector's link (default: the one leaf of the tree).
        gravity: gravity in the URDF's world (root) frame [m/s^2], projected onto the plane.

    Raises:
        InvalidConfig: the file cannot be read, the chain is not planar or not serial, a
            link's mass cannot be represented, or a flexible link has no beam; the message
            names the joint or link and the value.
    """
    p = Path(path)
    robot = _load(p).robot
    _xml(p)
    flexible = dict(flexible or {})
    links, child_joints, _, roots, tip, chain = _tree(p, robot, flexible, tip)

    # world transforms at the zero configuration
    world: dict[str, np.ndarray] = {roots[0]: np.eye(4)}
    order = [roots[0]]
    for link_name in order:
        for j in child_joints.get(link_name, []):
            world[j.child] = world[link_name] @ np.asarray(j.origin if j.origin is not None
                                                           else np.eye(4), dtype=float)  # fmt: skip
            order.append(j.child)
    moving = [j for j in chain if j.type != "fixed"]
    if not moving:
        raise _bad(p, f"no moving joint between the root and {tip!r}", tip)
    for j in robot.joints:
        if j.type in ("revolute", "continuous", "fixed"):
            continue
        raise _bad(
            p,
            f"joint {j.name!r} is {j.type}; a model file's arms have revolute joints only"
            + (
                f" (a chain with prismatic joints runs as a spatial arm: flexarm spatial-run {p})"
                if j.type == "prismatic"
                else " (a spatial arm's are revolute or prismatic)"
            ),
            j.type,
            f"joint {j.name}",
        )
    axes = []
    for j in moving:
        a = world[j.child][:3, :3] @ np.asarray(j.axis if j.axis is not None else [1, 0, 0])
        axes.append(a / np.linalg.norm(a))
    n = axes[0]
    for j, a in zip(moving, axes, strict=True):
        if np.linalg.norm(np.cross(a, n)) > AXIS_TOL:
            raise _bad(
                p,
                f"joint {j.name!r} turns about {np.round(a, 6).tolist()}, not parallel to the "
                f"first joint's axis {np.round(n, 6).tolist()}: a spatial arm, which a planar "
                f"model file cannot hold (import it with --spatial, or run it with flexarm "
                f"spatial-run {p})",
                np.round(a, 6).tolist(),
                f"joint {j.name}",
            )
        if float(a @ n) < 0:
            raise _bad(
                p,
                f"joint {j.name!r} turns about {np.round(a, 6).tolist()}, opposite to the first "
                "joint's axis: flip its <axis> (and its limits) so that all joints turn the same "
                "way",
                np.round(a, 6).tolist(),
                f"joint {j.name}",
            )
    beams = _beams(p)  # after the chain's checks: a spatial beam's attributes are not an error
    ex = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(ex) < 1e-6:
        ex = np.array([0.0, 1.0, 0.0]) - n[1] * n
    ex /= np.linalg.norm(ex)
    ey = np.cross(n, ex)

    def plane(x: np.ndarray) -> np.ndarray:
        return np.array([float(x @ ex), float(x @ ey)])

    # the bodies: each moving joint's child with everything fixed to it
    bodies: list[_Body] = []
    body_links: list[list[str]] = []
    for k, j in enumerate(moving):
        body, members, stack = _Body(), [], [j.child]
        while stack:
            ln = stack.pop()
            members.append(ln)
            inertial = links[ln].inertial
            if inertial is not None and inertial.mass:
                T = world[ln] @ np.asarray(
                    inertial.origin if inertial.origin is not None else np.eye(4), dtype=float
                )
                R = T[:3, :3]
                body.add(float(inertial.mass), T[:3, 3], R @ np.asarray(inertial.inertia) @ R.T)
            for jj in child_joints.get(ln, []):
                if jj.type == "fixed":
                    stack.append(jj.child)
                elif not (k + 1 < len(moving) and jj is moving[k + 1]):
                    raise _bad(
                        p,
                        f"joint {jj.name!r} branches off the chain to {tip!r} (flexarm's arms "
                        "are serial chains)",
                        jj.name,
                        f"joint {jj.name}",
                    )
        bodies.append(body)
        body_links.append(members)

    points = [plane(world[j.child][:3, 3]) for j in moving] + [plane(world[tip][:3, 3])]
    nl = len(moving)
    lengths, angles = [], []
    for i in range(nl):
        d = points[i + 1] - points[i]
        L = float(np.hypot(*d))
        if L <= 1e-9:
            raise _bad(
                p,
                f"link {moving[i].child!r} has no length in the plane: "
                + (f"joints {moving[i].name!r} and {moving[i + 1].name!r} are at the same point"
                   if i + 1 < nl else f"the tip {tip!r} is at joint {moving[i].name!r}; give "
                   "another tip (--tip)"),
                L,
                f"link {moving[i].child}",
            )  # fmt: skip
        lengths.append(_tidy(L))
        angles.append(math.atan2(d[1], d[0]))
    offsets = [angles[0]] + [angles[i] - angles[i - 1] for i in range(1, nl)]
    offsets = [math.remainder(a, 2 * math.pi) for a in offsets]

    hub_mass = [0.0] * (nl + 1)  # [i]: at joint i (base of link i); [nl]: the payload
    hub_inertia = [0.0] * nl
    rods: list[float] = []
    for i, body in enumerate(bodies):
        name = moving[i].child
        L = lengths[i]
        if name in flexible:
            rods.append(math.nan)  # the beam's own mass replaces the URDF body's (below)
            continue
        m = body.m
        u = (points[i + 1] - points[i]) / L
        r = plane(body.com()) - points[i]
        c = float(r @ u)
        d = float(r[0] * u[1] - r[1] * u[0])
        if m <= 0 or c <= LINE_TOL * L:
            raise _bad(
                p,
                f"link {name!r} (with {body_links[i][1:] or 'no'} fixed to it) has "
                + ("no mass" if m <= 0 else f"its centre of mass at its joint (c = {c:.6g} m)")
                + "; flexarm's rigid links are rods with their mass along them",
                m,
                f"link {name}",
            )
        if abs(d) > LINE_TOL * L + 1e-12 or c > L * (1 + LINE_TOL):
            raise _bad(
                p,
                f"link {name!r} has its centre of mass {abs(d):.6g} m off the line from joint to "
                f"joint and {c:.6g} m along it (length {L:.6g} m); flexarm's rigid links carry "
                "their mass on that line",
                [c, d],
                f"link {name}",
            )
        Ic = float(n @ body.inertia_com() @ n)
        if c <= L / 2:
            m_rod, m_base, m_tip = 2 * m * c / L, m - 2 * m * c / L, 0.0
        else:
            m_rod, m_tip = 2 * m * (1 - c / L), m * (2 * c / L - 1)
            m_base = 0.0
        second = m_rod * L**2 / 3 + m_tip * L**2
        J = Ic + m * c**2 - second
        if J < -INERTIA_TOL * m * L**2:
            least = second - m * c**2
            raise _bad(
                p,
                f"link {name!r}: its inertia about the centre of mass, {Ic:.6g} kg m^2 about the "
                f"joints' axis, is below {least:.6g}, the least of a rod with end masses of its "
                f"mass {m:.6g} kg and centre of mass {c:.6g} m from its joint",
                Ic,
                f"link {name}",
            )
        if m_rod <= 0:
            raise _bad(p, f"link {name!r}: its mass sits at its tip", m, f"link {name}")
        rods.append(_tidy(m_rod / L))
        hub_mass[i] += m_base
        hub_mass[i + 1] += m_tip
        hub_inertia[i] += max(J, 0.0)
    hub_mass = [_tidy(v) for v in hub_mass]
    hub_inertia = [_tidy(v) for v in hub_inertia]

    out_links: list[Link] = []
    for i, j in enumerate(moving):
        name = j.child
        if name in flexible:
            if name not in beams:
                raise _bad(
                    p,
                    f"link {name!r} is flexible but has no <flexarm:beam> element (its section "
                    "and material)",
                    name,
                    f"link {name}",
                )
            link = _flexible_link(
                p, name, lengths[i], beams[name], flexible[name], hub_mass[i], hub_inertia[i],
                j.name, offsets[i],
            )  # fmt: skip
            if bodies[i].m > 0 and abs(link.mass - bodies[i].m) > 0.01 * bodies[i].m:
                warnings.warn(
                    f"{p}: link {name!r}: the beam's mass {link.mass:.6g} kg replaces the URDF's "
                    f"{bodies[i].m:.6g} kg",
                    FlexarmWarning,
                    stacklevel=2,
                )
        else:
            link = Link(
                lengths[i], Section.direct(RIGID_EI, rods[i]), hub_mass=hub_mass[i],
                hub_inertia=hub_inertia[i], name=name, joint=j.name, joint_offset=offsets[i],
            )  # fmt: skip
        out_links.append(link)
    g = np.asarray(gravity, dtype=float)
    arm = Arm(
        tuple(out_links),
        payload=Payload(hub_mass[nl], 0.0),
        gravity=(float(g @ ex), float(g @ ey)),
        name=str(robot.name or p.stem),
    )
    return Config(
        arm=arm,
        initial=InitialState(tuple(offsets)),
        limits=urdf_limits(moving, offsets),
        source=str(p),
    )


def urdf_limits(moving: list[Any], offsets: list[float]) -> JointLimits:
    """The URDF's ``<limit>`` of every joint (a quantity only if every joint gives it).

    ``moving``: the chain's moving joints (yourdfpy); ``offsets``: each joint's zero in the
    model's angles [rad] (the position bounds are shifted by them).
    """

    def every(attr: str) -> list[float] | None:
        values = []
        for j in moving:
            v = getattr(j.limit, attr, None) if j.limit is not None else None
            if v is None or (attr in ("velocity", "effort") and not v > 0):
                return None
            values.append(float(v))
        return values

    bounded = all(j.type in ("revolute", "prismatic") for j in moving)  # continuous: none
    lo, hi = (every("lower"), every("upper")) if bounded else (None, None)
    qd, tau = every("velocity"), every("effort")
    if lo is not None and hi is not None:
        lo = [a + o for a, o in zip(lo, offsets, strict=True)]
        hi = [a + o for a, o in zip(hi, offsets, strict=True)]
    else:
        lo = hi = None
    return JointLimits(
        q_min=None if lo is None else tuple(lo),
        q_max=None if hi is None else tuple(hi),
        qd=None if qd is None else tuple(qd),
        tau=None if tau is None else tuple(tau),
    )


__all__ = ["NAMESPACE", "import_urdf", "urdf_limits"]

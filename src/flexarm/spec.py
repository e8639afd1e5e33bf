"""What the user describes: the arm, its initial state, the task, the strategy and the run.

Every class here is a frozen dataclass validated in ``__post_init__``; an invalid value raises
:class:`~flexarm.exceptions.InvalidConfig` whose message starts with the offending field and
ends with the offending value (``length must be a finite number > 0 [m], got -1.0``).  When a
spec is built from a model file, :mod:`flexarm.config` prefixes the field with its path in the
file (``arm.links[2].length ...``).

Units are SI and angles are radians everywhere in this module; degrees exist only in the TOML
model file (keys ending in ``_deg`` / ``_deg_s``) and are converted by :mod:`flexarm.config`.

Bending-side convention for a rectangular section: ``height`` is the dimension perpendicular to
the plane of motion and ``width`` the in-plane dimension across the link; the link bends in the
plane of motion, so ``I = height * width**3 / 12``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, ClassVar, TypeAlias

from flexarm._validate import as_list as _as_list
from flexarm._validate import check_bool as _bool
from flexarm._validate import check_choice as _choice
from flexarm._validate import check_instance as _instance
from flexarm._validate import check_int as _int
from flexarm._validate import check_real as _real
from flexarm._validate import check_str as _str
from flexarm._validate import check_vector as _vector
from flexarm._validate import entries as _entries
from flexarm._validate import fail as _fail
from flexarm._validate import show as _show
from flexarm._validate import suggest as _suggest
from flexarm._validate import typed as _typed
from flexarm.exceptions import InvalidConfig

__all__ = [
    "MATERIALS",
    "MODE_SHAPES",
    "TRUNCATIONS",
    "SCHEMES",
    "SECTION_SHAPES",
    "TASK_KINDS",
    "AccelerationProfile",
    "Arm",
    "Config",
    "FrozenMap",
    "InitialState",
    "JointLimits",
    "JointMotion",
    "JointTable",
    "LinePath",
    "Link",
    "Material",
    "Payload",
    "Section",
    "SimulationSpec",
    "SpinUp",
    "StrategySpec",
    "Task",
    "WaypointPath",
]

#: Section shapes and the fields each one takes.
SECTION_SHAPES: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "rectangle": ("height", "width"),
        "circle": ("diameter",),
        "tube": ("outer_diameter", "inner_diameter"),
        "direct": ("EI", "rhoA"),
    }
)
#: Allowed values of :attr:`Link.mode_shape`.
MODE_SHAPES: tuple[str, ...] = ("auto", "clamped-free", "clamped-loaded")
#: Allowed values of :attr:`Arm.truncation` (docs/method.md, "Consistent truncation").
TRUNCATIONS: tuple[str, ...] = ("quadratic", "kinetic-quartic")
#: Largest modes per flexible link: the stiffening integrals hold 8 modes^4 bytes per link
#: (800 MB at 100 modes) and a build at 100 modes takes seconds.
MAX_MODES = 100
#: Largest number of time steps of one run (t_end / dt): 1e7 steps of a 5-link arm already
#: hold about 4 GB of states.
MAX_STEPS = 10_000_000
#: Plausibility bounds: no arm has a link longer than 1 km, a material stiffer than 10 TPa or
#: denser than 1e6 kg/m^3, a cross-section dimension above 100 m; beyond them the beam
#: integrals overflow.  Direct EI [N m^2] and rhoA [kg/m], masses [kg] and inertias [kg m^2]:
#: at most 1e15 and 1e9.
MAX_LENGTH = 1e3
MAX_MODULUS = 1e13
MAX_DENSITY = 1e6
MAX_SECTION = 100.0
MAX_DIRECT = 1e15
MAX_MASS = 1e9


def check_steps(t_end: float, dt: float) -> None:
    """Raise InvalidConfig naming ``t_end`` if ``t_end / dt`` exceeds :data:`MAX_STEPS`."""
    n = t_end / dt
    if not n <= MAX_STEPS:
        raise InvalidConfig(
            f"t_end / dt = {t_end:g} s / {dt:g} s = {n:.3g} steps exceeds the limit of "
            f"{MAX_STEPS:.0e} steps of one run (a larger dt, or a shorter t_end)",
            field="t_end",
            value=t_end,
        )


#: Model-file keys of the :class:`JointLimits` fields (angles in degrees in the file).
LIMIT_KEYS: Mapping[str, str] = MappingProxyType(
    {
        "q_min": "q_min_deg",
        "q_max": "q_max_deg",
        "qd": "qd_deg_s",
        "qdd": "qdd_deg_s2",
        "tau": "tau_Nm",
    }
)
#: Allowed values of :attr:`SimulationSpec.scheme`.
SCHEMES: tuple[str, ...] = ("paper", "rk4", "adaptive")


def _set(obj: object, name: str, value: object) -> None:
    """Assign a (normalised) field of a frozen dataclass in ``__post_init__``."""
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------------------------
# arm
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material.

    Attributes:
        E: Young's modulus [Pa].
        density: mass density [kg/m^3].
        name: a label; registry materials carry their registry name.
    """

    E: float
    density: float
    name: str = "custom"
    shown_as_table: ClassVar[bool] = True  # error messages show it as an inline table

    def __post_init__(self) -> None:
        _set(self, "E", _real(self.E, "E", gt=0, le=MAX_MODULUS, unit="Pa"))
        _set(self, "density", _real(self.density, "density", gt=0, le=MAX_DENSITY, unit="kg/m^3"))
        _set(self, "name", _str(self.name, "name", nonempty=True))

    @classmethod
    def named(cls, name: str) -> Material:
        """Return a material of the registry :data:`MATERIALS` (case-insensitive).

        Args:
            name: registry name, e.g. ``"steel"``, ``"aluminium"`` (alias ``"aluminum"``).

        Raises:
            InvalidConfig: (field ``material``) for an unknown name, listing the known ones.
        """
        known = ", ".join(sorted(MATERIALS))
        if not isinstance(name, str):
            raise InvalidConfig(
                f"material must be a registry name ({known}) or an inline table "
                f"{{ E = ..., density = ... }}, got {_typed(name)}",
                field="material",
                value=name,
            )
        key = name.strip().lower()
        if key not in MATERIALS:
            raise InvalidConfig(
                f"material must be one of the known materials ({known}) or an inline table "
                f"{{ E = ..., density = ... }}, got {_show(name)}{_suggest(key, MATERIALS)}",
                field="material",
                value=name,
            )
        return MATERIALS[key]


#: Registry of named materials: ``name -> Material`` (``aluminum`` is an alias of ``aluminium``).
MATERIALS: Mapping[str, Material] = MappingProxyType(
    {
        "steel": Material(210e9, 7850.0, "steel"),
        "aluminium": Material(70e9, 2700.0, "aluminium"),
        "aluminum": Material(70e9, 2700.0, "aluminium"),
        "titanium": Material(114e9, 4430.0, "titanium"),
        "carbon_fibre": Material(70e9, 1600.0, "carbon_fibre"),
        "brass": Material(100e9, 8500.0, "brass"),
    }
)


_SECTION_UNITS = {
    "height": "m",
    "width": "m",
    "diameter": "m",
    "outer_diameter": "m",
    "inner_diameter": "m",
    "EI": "N m^2",
    "rhoA": "kg/m",
}


@dataclass(frozen=True)
class Section:
    """Cross-section of a link.

    Only the fields of the chosen ``shape`` may be given:

    * ``"rectangle"``: ``height`` [m] perpendicular to the plane of motion and ``width`` [m]
      in the plane of motion (across the link).  The link bends in the plane, on the width
      side: ``I = height * width**3 / 12``, ``area = height * width``.
    * ``"circle"``: ``diameter`` [m]; ``I = pi d^4 / 64``.
    * ``"tube"``: ``outer_diameter`` and ``inner_diameter`` [m], ``0 <= inner < outer``;
      ``I = pi (do^4 - di^4) / 64``.
    * ``"direct"``: bending stiffness ``EI`` [N m^2] and mass per length ``rhoA`` [kg/m]
      given directly; the link then takes no material.

    Attributes:
        shape: one of :data:`SECTION_SHAPES`.
        height: rectangle dimension perpendicular to the plane of motion [m].
        width: rectangle dimension in the plane of motion (bending side) [m].
        diameter: circle diameter [m].
        outer_diameter: tube outer diameter [m].
        inner_diameter: tube inner diameter [m].
        EI: direct bending stiffness [N m^2].
        rhoA: direct mass per unit length [kg/m].
    """

    shape: str
    height: float | None = None
    width: float | None = None
    diameter: float | None = None
    outer_diameter: float | None = None
    inner_diameter: float | None = None
    EI: float | None = None
    rhoA: float | None = None

    def __post_init__(self) -> None:
        shape = _choice(self.shape, "shape", tuple(SECTION_SHAPES))
        wanted = SECTION_SHAPES[shape]
        for name in _SECTION_UNITS:
            value = getattr(self, name)
            if name not in wanted:
                if value is not None:
                    _fail(
                        name,
                        f"is not a field of a {shape} section (its fields: {', '.join(wanted)})",
                        value,
                    )
                continue
            if value is None:
                _fail(
                    name,
                    f"is required for a {shape} section [{_SECTION_UNITS[name]}]",
                    show_value=False,
                )
            top = MAX_SECTION if _SECTION_UNITS[name] == "m" else MAX_DIRECT
            if name == "inner_diameter":
                x = _real(value, name, ge=0, le=top, unit="m")
            else:
                x = _real(value, name, gt=0, le=top, unit=_SECTION_UNITS[name])
            _set(self, name, x)
        if shape == "tube":
            assert self.inner_diameter is not None and self.outer_diameter is not None
            if not self.inner_diameter < self.outer_diameter:
                _fail(
                    "inner_diameter",
                    f"must be < outer_diameter = {self.outer_diameter!r} [m]",
                    self.inner_diameter,
                )

    @classmethod
    def rectangle(cls, height: float, width: float) -> Section:
        """Rectangular section; ``height`` out of plane, ``width`` in plane (bends) [m]."""
        return cls("rectangle", height=height, width=width)

    @classmethod
    def circle(cls, diameter: float) -> Section:
        """Solid circular section of the given ``diameter`` [m]."""
        return cls("circle", diameter=diameter)

    @classmethod
    def tube(cls, outer_diameter: float, inner_diameter: float) -> Section:
        """Circular tube section [m]."""
        return cls("tube", outer_diameter=outer_diameter, inner_diameter=inner_diameter)

    @classmethod
    def direct(cls, EI: float, rhoA: float) -> Section:
        """Section given by its bending stiffness ``EI`` [N m^2] and ``rhoA`` [kg/m]."""
        return cls("direct", EI=EI, rhoA=rhoA)

    @property
    def dimensions(self) -> dict[str, float]:
        """The geometric fields of this shape, ``name -> value`` (SI units)."""
        return {name: getattr(self, name) for name in SECTION_SHAPES[self.shape]}

    def area(self) -> float:
        """Cross-section area [m^2].

        Raises:
            InvalidConfig: for a ``"direct"`` section, which has no geometry.
        """
        if self.shape == "rectangle":
            return self.height * self.width  # type: ignore[operator]
        if self.shape == "circle":
            return math.pi * self.diameter**2 / 4.0  # type: ignore[operator]
        if self.shape == "tube":
            do, di = self.outer_diameter, self.inner_diameter
            return math.pi * (do**2 - di**2) / 4.0  # type: ignore[operator]
        raise InvalidConfig(
            'shape "direct" has no area (EI and rhoA are given directly)',
            field="shape",
            value=self.shape,
        )

    def second_moment(self) -> float:
        """Second moment of area about the bending axis (normal to the plane) [m^4].

        Raises:
            InvalidConfig: for a ``"direct"`` section, which has no geometry.
        """
        if self.shape == "rectangle":
            return self.height * self.width**3 / 12.0  # type: ignore[operator]
        if self.shape == "circle":
            return math.pi * self.diameter**4 / 64.0  # type: ignore[operator]
        if self.shape == "tube":
            do, di = self.outer_diameter, self.inner_diameter
            return math.pi * (do**4 - di**4) / 64.0  # type: ignore[operator]
        raise InvalidConfig(
            'shape "direct" has no second moment of area (EI and rhoA are given directly)',
            field="shape",
            value=self.shape,
        )


@dataclass(frozen=True)
class Link:
    """One link of the arm and the joint actuator (hub) at its base.

    Attributes:
        length: link length, joint to joint [m].
        section: cross-section.
        material: material; required unless ``section.shape == "direct"`` and forbidden then.
            A registry name (``"steel"``) is accepted and converted with
            :meth:`Material.named`.
        flexible: whether the link bends (assumed modes) or is rigid.
        modes: number of assumed modes; ``>= 1`` for a flexible link, ``0`` for a rigid one.
        damping_ratio: modal structural damping ratio in ``[0, 1)``; ``0`` for a rigid link.
        mode_shape: ``"clamped-free"`` (cantilever), ``"clamped-loaded"`` (clamped with the
            tip mass and inertia of everything beyond the link, extended configuration) or
            ``"auto"`` (clamped-loaded for every link that carries links or a payload,
            clamped-free for the last link without a payload; docs/method.md, "Which modes
            converge").  Must be ``"auto"`` for a rigid link.
        hub_mass: mass of the actuator at this link's base, rotating with the link [kg].
        hub_inertia: rotor/hub inertia at this link's base about the joint axis [kg m^2].
        name: optional label.
    """

    length: float
    section: Section
    material: Material | None = None
    flexible: bool = False
    modes: int = 0
    damping_ratio: float = 0.0
    mode_shape: str = "auto"
    hub_mass: float = 0.0
    hub_inertia: float = 0.0
    name: str = ""

    def __post_init__(self) -> None:
        _set(self, "length", _real(self.length, "length", gt=0, le=MAX_LENGTH, unit="m"))
        _instance(self.section, "section", Section, "a Section")
        material = self.material
        if isinstance(material, str):
            material = Material.named(material)
            _set(self, "material", material)
        direct = self.section.shape == "direct"
        if material is None:
            if not direct:
                _fail(
                    "material",
                    f"is required for a {self.section.shape} section (a registry name such as "
                    f'"steel" or an inline table {{ E = ..., density = ... }})',
                    show_value=False,
                )
        else:
            _instance(material, "material", Material, "a Material or a registry name")
            if direct:
                _fail(
                    "material",
                    'must not be given with a "direct" section (EI and rhoA already fix the '
                    "stiffness and the mass)",
                    material,
                )
        flexible = _bool(self.flexible, "flexible")
        modes = _int(self.modes, "modes", ge=0)
        if modes > MAX_MODES:
            _fail("modes", f"must be <= {MAX_MODES} (the documented maximum per link)", modes)
        if flexible and modes < 1:
            _fail("modes", "must be >= 1 for a flexible link (flexible = true)", modes)
        if not flexible and modes != 0:
            _fail("modes", "must be 0 for a rigid link (flexible = false)", modes)
        _set(self, "modes", modes)
        zeta = _real(self.damping_ratio, "damping_ratio", ge=0, lt=1)
        if not flexible and zeta != 0.0:
            _fail("damping_ratio", "must be 0 for a rigid link (flexible = false)", zeta)
        _set(self, "damping_ratio", zeta)
        shape = _choice(self.mode_shape, "mode_shape", MODE_SHAPES)
        if not flexible and shape != "auto":
            _fail("mode_shape", 'must be "auto" for a rigid link (flexible = false)', shape)
        _set(self, "hub_mass", _real(self.hub_mass, "hub_mass", ge=0, le=MAX_MASS, unit="kg"))
        _set(
            self,
            "hub_inertia",
            _real(self.hub_inertia, "hub_inertia", ge=0, le=MAX_MASS, unit="kg m^2"),
        )
        _str(self.name, "name")

    @property
    def EI(self) -> float:
        """Bending stiffness [N m^2]: ``E * I`` or the direct value."""
        if self.section.shape == "direct":
            return self.section.EI  # type: ignore[return-value]
        assert self.material is not None
        return self.material.E * self.section.second_moment()

    @property
    def rhoA(self) -> float:
        """Mass per unit length [kg/m]: ``density * area`` or the direct value."""
        if self.section.shape == "direct":
            return self.section.rhoA  # type: ignore[return-value]
        assert self.material is not None
        return self.material.density * self.section.area()

    @property
    def mass(self) -> float:
        """Mass of the link body, without its hub [kg]."""
        return self.rhoA * self.length


@dataclass(frozen=True)
class Payload:
    """Rigid payload at the tip of the last link.

    Attributes:
        mass: payload mass [kg].
        inertia: payload moment of inertia about the tip point, normal to the plane [kg m^2].
    """

    mass: float = 0.0
    inertia: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "mass", _real(self.mass, "mass", ge=0, le=MAX_MASS, unit="kg"))
        _set(self, "inertia", _real(self.inertia, "inertia", ge=0, le=MAX_MASS, unit="kg m^2"))

    @property
    def is_zero(self) -> bool:
        """True when the payload has neither mass nor inertia."""
        return self.mass == 0.0 and self.inertia == 0.0


@dataclass(frozen=True)
class Arm:
    """A planar serial arm of revolute joints, one per link.

    Attributes:
        links: the links, base to tip (at least one).
        payload: payload at the tip.
        gravity: gravity vector in the base frame [m/s^2]; ``(0, 0)`` for a horizontal plane.
        stiffening: include the centrifugal (geometric) stiffening of flexible links.
        truncation: the order of each flexible link's own kinetic energy in its deflection.
            ``"quadratic"`` (default): to second order, as the strain energy
            ``1/2 int EI w''^2`` and the shortening ``-1/2 int w'^2`` are; one consistent
            Lagrangian.  ``"kinetic-quartic"``: the shortening kept to all orders in the
            kinetic energy (its cubic and quartic terms), the strain energy still quadratic:
            the model of flexarm 0.1, inconsistent at third order in the equations of motion
            and several per cent off a nonlinear beam spun up fast.
        name: a label.
    """

    links: tuple[Link, ...]
    payload: Payload = field(default_factory=Payload)
    gravity: tuple[float, float] = (0.0, 0.0)
    stiffening: bool = True
    truncation: str = "quadratic"
    name: str = "arm"

    def __post_init__(self) -> None:
        links = _as_list(self.links)
        if links is None:
            _fail("links", "must be a sequence of Link", self.links)
        assert links is not None
        if not links:
            _fail("links", "must contain at least one link", [])
        for i, link in enumerate(links):
            _instance(link, f"links[{i}]", Link, "a Link")
        _set(self, "links", tuple(links))
        _instance(self.payload, "payload", Payload, "a Payload")
        _set(self, "gravity", _vector(self.gravity, "gravity", 2, unit="m/s^2"))
        _bool(self.stiffening, "stiffening")
        _choice(self.truncation, "truncation", TRUNCATIONS)
        _str(self.name, "name")

    @property
    def n_joints(self) -> int:
        """Number of joints (= number of links)."""
        return len(self.links)

    @property
    def n_flex(self) -> int:
        """Total number of elastic coordinates (sum of the links' modes)."""
        return sum(link.modes for link in self.links)

    @property
    def flexible_links(self) -> tuple[int, ...]:
        """Indices of the flexible links."""
        return tuple(i for i, link in enumerate(self.links) if link.flexible)

    @property
    def reach(self) -> float:
        """Sum of the link lengths [m]."""
        return sum(link.length for link in self.links)


@dataclass(frozen=True)
class InitialState:
    """Initial joint positions and speeds, and how the links start.

    Attributes:
        q: joint angles [rad]; one per joint (checked by :class:`Config`).
        qd: joint speeds [rad/s]; defaults to zeros.
        deflection: ``"undeformed"`` (default: the links start straight, at rest) or
            ``"static"`` (in their static deflection under gravity at ``q``, at rest: no sag
            transient at the start).
    """

    q: tuple[float, ...]
    qd: tuple[float, ...] | None = None
    deflection: str = "undeformed"

    def __post_init__(self) -> None:
        q = _vector(self.q, "q", unit="rad")
        if not q:
            _fail("q", "must have at least one entry", [])
        _set(self, "q", q)
        if self.qd is None:
            _set(self, "qd", (0.0,) * len(q))
        else:
            qd = _vector(self.qd, "qd", len(q), unit="rad/s", what="one per entry of q")
            _set(self, "qd", qd)
        _choice(self.deflection, "deflection", ("undeformed", "static"))


# --------------------------------------------------------------------------------------------
# tasks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AccelerationProfile:
    """Piecewise-constant desired end-effector acceleration (the paper's task).

    Segment ``k`` applies for ``until[k-1] <= t < until[k]`` (``until[-1] = 0``).

    Attributes:
        segments: ``((until, (xdd, ydd)), ...)``: end time of each segment [s], strictly
            increasing and ``> 0``, and the acceleration during it [m/s^2].
    """

    segments: tuple[tuple[float, tuple[float, float]], ...]
    kind: ClassVar[str] = "acceleration"

    def __post_init__(self) -> None:
        segs = _as_list(self.segments)
        if segs is None or not segs:
            _fail(
                "segments",
                "must be a non-empty sequence of (until [s], xdd [m/s^2])",
                self.segments,
            )
        assert segs is not None
        out = []
        previous = 0.0
        for i, seg in enumerate(segs):
            pair = _as_list(seg)
            if pair is None or len(pair) != 2:
                _fail(f"segments[{i}]", "must be a pair (until [s], xdd [m/s^2])", seg)
            assert pair is not None
            t = _real(pair[0], f"segments[{i}].until", gt=0, unit="s")
            if i > 0 and not t > previous:
                _fail(
                    f"segments[{i}].until",
                    f"must be greater than the previous segment's until = {previous!r} [s] "
                    "(end times strictly increasing)",
                    t,
                )
            xdd = _vector(pair[1], f"segments[{i}].xdd", 2, unit="m/s^2")
            out.append((t, xdd))
            previous = t
        _set(self, "segments", tuple(out))

    @property
    def duration(self) -> float:
        """Total duration: the last segment's end time [s]."""
        return self.segments[-1][0]


def _motion_init(
    obj: object, duration: float | None, motion_duration: float | None, hold: float
) -> None:
    if duration is not None and motion_duration is not None and duration != motion_duration:
        raise InvalidConfig(
            "give either duration or motion_duration, not both", field="duration", value=duration
        )
    value = duration if duration is not None else motion_duration
    if value is None:
        _fail("duration", "is required [s]", show_value=False)
    _set(obj, "motion_duration", value)
    _set(obj, "hold", hold)


@dataclass(frozen=True, init=False)
class LinePath:
    """Straight line from the start position to ``goal`` with minimum-jerk timing, then hold.

    Constructed as ``LinePath(goal, duration, hold=0.0)`` where ``duration`` is the time of the
    motion; it is stored as :attr:`motion_duration`, and the :attr:`duration` property is the
    total time ``motion_duration + hold`` (like every task's ``duration``).

    Attributes:
        goal: end-effector goal position in the base frame [m].
        motion_duration: time of the motion [s] (the ``duration`` constructor argument).
        hold: time the goal is held after the motion [s].
    """

    goal: tuple[float, float]
    motion_duration: float
    hold: float = 0.0
    kind: ClassVar[str] = "line"

    def __init__(
        self,
        goal: tuple[float, float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "goal", goal)
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        _set(self, "goal", _vector(self.goal, "goal", 2, unit="m"))
        _set(self, "motion_duration", _real(self.motion_duration, "duration", gt=0, unit="s"))
        _set(self, "hold", _real(self.hold, "hold", ge=0, unit="s"))

    @property
    def duration(self) -> float:
        """Total duration: motion plus hold [s]."""
        return self.motion_duration + self.hold


@dataclass(frozen=True)
class WaypointPath:
    """Straight segments from the start position through each point, then hold.

    Each segment has minimum-jerk timing and stops at its point.

    Attributes:
        points: waypoints in the base frame [m]; segment ``k`` ends at ``points[k]``.
        durations: one duration per segment [s] (``len(durations) == len(points)``).
        hold: time the last point is held [s].
    """

    points: tuple[tuple[float, float], ...]
    durations: tuple[float, ...]
    hold: float = 0.0
    kind: ClassVar[str] = "waypoints"

    def __post_init__(self) -> None:
        points = _as_list(self.points)
        if points is None or not points:
            _fail("points", "must be a non-empty array of [x, y] points [m]", self.points)
        assert points is not None
        _set(
            self,
            "points",
            tuple(_vector(p, f"points[{i}]", 2, unit="m") for i, p in enumerate(points)),
        )
        durations = _vector(
            self.durations,
            "durations",
            len(points),
            unit="s",
            what=f"one per segment, len(points) = {len(points)}",
        )
        for i, d in enumerate(durations):
            _real(d, f"durations[{i}]", gt=0, unit="s")
        _set(self, "durations", durations)
        _set(self, "hold", _real(self.hold, "hold", ge=0, unit="s"))

    @property
    def duration(self) -> float:
        """Total duration: all segments plus hold [s]."""
        return sum(self.durations) + self.hold


@dataclass(frozen=True, init=False)
class JointMotion:
    """Quintic joint-space motion from the initial ``q`` to ``q_goal``, then hold (model checks).

    Constructed as ``JointMotion(q_goal, duration, hold=0.0)``; ``duration`` is the motion
    time, stored as :attr:`motion_duration`; the :attr:`duration` property is the total time.

    Attributes:
        q_goal: goal joint angles [rad], one per joint (checked by :class:`Config`).
        motion_duration: time of the motion [s] (the ``duration`` constructor argument).
        hold: time the goal is held after the motion [s].
    """

    q_goal: tuple[float, ...]
    motion_duration: float
    hold: float = 0.0
    kind: ClassVar[str] = "joint"

    def __init__(
        self,
        q_goal: Sequence[float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "q_goal", q_goal)
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        q_goal = _vector(self.q_goal, "q_goal", unit="rad")
        if not q_goal:
            _fail("q_goal", "must have at least one entry", [])
        _set(self, "q_goal", q_goal)
        _set(self, "motion_duration", _real(self.motion_duration, "duration", gt=0, unit="s"))
        _set(self, "hold", _real(self.hold, "hold", ge=0, unit="s"))

    @property
    def duration(self) -> float:
        """Total duration: motion plus hold [s]."""
        return self.motion_duration + self.hold


@dataclass(frozen=True, init=False)
class SpinUp(JointMotion):  # type: ignore[misc]  # own __init__: field order is free
    """Kane-Ryan-Banerjee spin-up of the joints from rest, then constant rate (model checks).

    Joint ``j`` turns from its initial angle by
    ``W_j / T (t^2 / 2 + (T / (2 pi))^2 (cos(2 pi t / T) - 1))`` for ``t <= T`` and at the
    constant rate ``W_j`` afterwards (``W_j (t - T / 2)``); its acceleration
    ``W_j / T (1 - cos(2 pi t / T))`` is continuous and zero at both ends of the spin-up.

    Constructed as ``SpinUp(rate, duration, hold=0.0)``.  A ``SpinUp`` is a
    :class:`JointMotion` (a prescribed joint motion: only the flexural equations (8) are
    integrated); its inherited ``q_goal`` is unused (empty).

    Attributes:
        rate: final rates ``W_j`` [rad/s], one per joint (checked by :class:`Config`).
        motion_duration: the spin-up time ``T`` [s] (the ``duration`` constructor argument).
        hold: time run at the constant rate after the spin-up [s].
    """

    q_goal: tuple[float, ...] = field(default=(), repr=False, compare=False)
    rate: tuple[float, ...] = ()
    kind: ClassVar[str] = "spinup"

    def __init__(
        self,
        rate: Sequence[float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "rate", rate)
        _set(self, "q_goal", ())
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        rate = _vector(self.rate, "rate", unit="rad/s")
        if not rate:
            _fail("rate", "must have at least one entry", [])
        _set(self, "rate", rate)
        _set(self, "motion_duration", _real(self.motion_duration, "duration", gt=0, unit="s"))
        _set(self, "hold", _real(self.hold, "hold", ge=0, unit="s"))


@dataclass(frozen=True, init=False)
class JointTable(JointMotion):  # type: ignore[misc]  # own __init__: field order is free
    """Tabulated joint motion, interpolated with continuous acceleration (model checks).

    The samples ``(times[k], q[k])`` are joined by a natural cubic spline per joint
    (``scipy.interpolate.CubicSpline``, ``bc_type="natural"``: q, q', q'' continuous, q'' = 0
    at both ends); after the last sample the joints go on at the spline's end rate (zero
    acceleration, so q'' stays continuous), for ``hold`` seconds.  A table that ends at rest
    holds its last angles.  ``times[0]`` must be 0 and ``q[0]`` the initial joint angles
    (checked when the task is compiled).

    Constructed as ``JointTable(times, q, hold=0.0)`` or from a Python function with
    :meth:`from_callable` (sampled, then interpolated).  A ``JointTable`` is a
    :class:`JointMotion` (a prescribed joint motion); its inherited ``q_goal`` is the last
    sample.

    Attributes:
        times: sample times [s], ``times[0] = 0``, strictly increasing, at least 2.
        q: joint angles [rad] at each sample, one row per time, one entry per joint.
        motion_duration: the last sample time [s].
        hold: time after the last sample [s].
    """

    q_goal: tuple[float, ...] = field(default=(), repr=False, compare=False)
    times: tuple[float, ...] = ()
    q: tuple[tuple[float, ...], ...] = ()
    kind: ClassVar[str] = "table"

    def __init__(
        self, times: Sequence[float], q: Sequence[Sequence[float]], hold: float = 0.0
    ) -> None:
        _set(self, "times", times)
        _set(self, "q", q)
        _set(self, "hold", hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        times = _vector(self.times, "times", unit="s")
        if len(times) < 2:
            _fail("times", "must have at least 2 samples", list(times))
        if times[0] != 0.0:
            _fail("times[0]", "must be 0 (the table starts the run)", times[0])
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                _fail(f"times[{k}]", f"must be greater than times[{k - 1}] [s]", times[k])
        rows = _as_list(self.q)
        if rows is None or len(rows) != len(times):
            _fail("q", f"must have one row per sample time ({len(times)} rows)", self.q)
        assert rows is not None
        first = _vector(rows[0], "q[0]", unit="rad")
        if not first:
            _fail("q[0]", "must have at least one entry (one per joint)", [])
        q = tuple(
            _vector(r, f"q[{k}]", len(first), unit="rad", what="one per joint")
            for k, r in enumerate(rows)
        )
        _set(self, "times", times)
        _set(self, "q", q)
        _set(self, "q_goal", q[-1])
        _set(self, "motion_duration", times[-1])
        _set(self, "hold", _real(self.hold, "hold", ge=0, unit="s"))

    @classmethod
    def from_callable(
        cls,
        fn: Callable[[float], Sequence[float]],
        duration: float,
        step: float,
        hold: float = 0.0,
    ) -> JointTable:
        """Sample ``q = fn(t)`` [rad] every ``step`` [s] over ``[0, duration]`` into a table.

        The motion is the table's spline through the samples, not ``fn`` itself: with a step
        well below the shortest period of interest the two differ by O(step^4 q'''').
        """
        step = _real(step, "step", gt=0, unit="s")
        duration = _real(duration, "duration", gt=0, unit="s")
        n = max(2, int(math.ceil(duration / step - 1e-9)) + 1)
        times = [duration * k / (n - 1) for k in range(n)]
        return cls(times, [tuple(float(v) for v in fn(t)) for t in times], hold)


#: Any task.
Task: TypeAlias = AccelerationProfile | LinePath | WaypointPath | JointMotion | SpinUp | JointTable
#: ``kind -> task class``.
TASK_KINDS: Mapping[str, type] = MappingProxyType(
    {
        cls.kind: cls
        for cls in (AccelerationProfile, LinePath, WaypointPath, JointMotion, SpinUp, JointTable)
    }
)


# --------------------------------------------------------------------------------------------
# strategy, simulation, config
# --------------------------------------------------------------------------------------------


class FrozenMap(Mapping[str, object]):
    """A read-only, hashable, picklable mapping (the type of :attr:`StrategySpec.params`).

    It behaves like the read-only ``types.MappingProxyType`` view it replaces (lookup,
    iteration, ``len``, ``get``, ``keys`` / ``values`` / ``items``, ``==`` with any mapping
    including a ``dict``, ``copy()`` and ``|`` giving a plain ``dict``; assignment raises
    ``TypeError``), but it owns a private copy of its items, so it can also be pickled (sent to
    worker processes), deep-copied and hashed (its values must then be hashable, which frozen
    parameters always are).
    """

    __slots__ = ("_data",)
    _data: dict[str, object]

    def __init__(self, items: Mapping[str, object] | Iterable[tuple[str, object]] = ()) -> None:
        object.__setattr__(self, "_data", dict(items))

    def __getitem__(self, key: str) -> object:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __contains__(self, key: object) -> bool:
        return key in self._data

    def __eq__(self, other: object) -> bool:
        if isinstance(other, FrozenMap):
            return self._data == other._data
        if isinstance(other, Mapping):
            return self._data == dict(other.items())
        return NotImplemented

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._data!r})"

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __reduce__(self) -> tuple[type[FrozenMap], tuple[dict[str, object]]]:
        return (type(self), (dict(self._data),))

    def __copy__(self) -> FrozenMap:
        return self

    def __deepcopy__(self, memo: dict[int, object]) -> FrozenMap:
        return self  # immutable, and so are its (frozen) values

    def __or__(self, other: Mapping[str, object]) -> dict[str, object]:
        if not isinstance(other, Mapping):
            return NotImplemented
        return {**self._data, **other}

    def __ror__(self, other: Mapping[str, object]) -> dict[str, object]:
        if not isinstance(other, Mapping):
            return NotImplemented
        return {**other, **self._data}

    def copy(self) -> dict[str, object]:
        """A shallow copy as a plain (mutable) ``dict``."""
        return dict(self._data)


def _freeze_param(value: object, field_: str) -> object:
    """Validate a plain TOML value and make it read-only (lists -> tuples, tables -> FrozenMap)."""
    if isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return _real(value, field_)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            _str(k, f"{field_} key")
            out[k] = _freeze_param(v, f"{field_}.{k}")
        return FrozenMap(out)
    items = _as_list(value)
    if items is not None:
        return tuple(_freeze_param(v, f"{field_}[{i}]") for i, v in enumerate(items))
    raise InvalidConfig(
        f"{field_} must be a plain value (number, string, boolean, array or table), "
        f"got {_typed(value)}",
        field=field_,
        value=value,
    )


@dataclass(frozen=True)
class StrategySpec:
    """Which redundancy-resolution strategy to use and its parameters.

    The name is checked against the strategy registry when the strategy is built, not here.

    Attributes:
        name: strategy name, e.g. ``"pseudoinverse"``, ``"vibration_mobility"``.
        params: read-only mapping (a :class:`FrozenMap`) of plain values (numbers, strings,
            booleans, tuples, read-only mappings); a parameter error names the parameter key
            (``xi_c ...``).
    """

    name: str = "pseudoinverse"
    params: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _str(self.name, "name", nonempty=True)
        if not isinstance(self.params, Mapping):
            _fail("params", "must be a mapping of parameter name to value", self.params)
        out: dict[str, object] = {}
        for key, value in self.params.items():
            _str(key, "params key")
            if key == "name":
                _fail("name", "is the strategy name, not a parameter", value)
            out[key] = _freeze_param(value, key)
        _set(self, "params", FrozenMap(out))


@dataclass(frozen=True)
class SimulationSpec:
    """How to integrate the motion.

    Attributes:
        dt: time step [s] (output step for ``"adaptive"``).
        t_end: end time [s]; ``None`` uses the task's duration.
        scheme: ``"paper"``, ``"rk4"`` or ``"adaptive"``.
        qd_max: divergence bound on every joint speed magnitude [rad/s].
        feedback: ``(kp [1/s^2], kd [1/s])`` end-effector feedback gains, both ``>= 0``;
            ``(0, 0)`` is the paper's open loop.
        rtol: relative tolerance of the ``"adaptive"`` scheme.
        atol: absolute tolerance of the ``"adaptive"`` scheme.
    """

    dt: float = 1e-3
    t_end: float | None = None
    scheme: str = "paper"
    qd_max: float = math.radians(3600.0)
    feedback: tuple[float, float] = (0.0, 0.0)
    rtol: float = 1e-8
    atol: float = 1e-10

    def __post_init__(self) -> None:
        dt = _real(self.dt, "dt", gt=0, unit="s")
        _set(self, "dt", dt)
        if self.t_end is not None:
            t_end = _real(self.t_end, "t_end", gt=0, unit="s")
            if t_end < dt:
                _fail("t_end", f"must be >= dt = {dt!r} [s]", t_end)
            check_steps(t_end, dt)
            _set(self, "t_end", t_end)
        _choice(self.scheme, "scheme", SCHEMES)
        _set(self, "qd_max", _real(self.qd_max, "qd_max", gt=0, unit="rad/s"))
        _set(
            self,
            "feedback",
            _vector(self.feedback, "feedback", 2, ge=0, what="kp [1/s^2], kd [1/s]"),
        )
        _set(self, "rtol", _real(self.rtol, "rtol", gt=0, lt=1))
        _set(self, "atol", _real(self.atol, "atol", gt=0))


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits (model file ``[limits]``); ``None``: that quantity is not limited.

    A run whose joint positions, speeds, accelerations or torques leave these bounds ends with
    status ``"limit exceeded"`` (which limit, which joint, when); the ``qp`` strategy keeps to
    them.  Each vector has one entry per joint.

    Attributes:
        q_min, q_max: joint position bounds [rad], ``q_min < q_max``.
        qd: joint speed bounds |q'| <= qd [rad/s], > 0.
        qdd: joint acceleration bounds |q''| <= qdd [rad/s^2], > 0.
        tau: joint torque bounds |tau| <= tau [N m], > 0.
    """

    q_min: tuple[float, ...] | None = None
    q_max: tuple[float, ...] | None = None
    qd: tuple[float, ...] | None = None
    qdd: tuple[float, ...] | None = None
    tau: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name, unit in (("q_min", "rad"), ("q_max", "rad")):
            v = getattr(self, name)
            if v is not None:
                _set(self, name, _vector(v, name, unit=unit))
        for name, unit in (("qd", "rad/s"), ("qdd", "rad/s^2"), ("tau", "N m")):
            v = getattr(self, name)
            if v is not None:
                v = _vector(v, name, unit=unit)
                for x in v:
                    if not x > 0:
                        _fail(name, f"entries must be > 0 [{unit}]", list(v))
                _set(self, name, v)
        if self.q_min is not None and self.q_max is not None:
            if len(self.q_min) != len(self.q_max):
                n_min = len(self.q_min)
                _fail("q_max", f"must have as many entries as q_min ({n_min})", self.q_max)
            for k, (lo, hi) in enumerate(zip(self.q_min, self.q_max, strict=True)):
                if not lo < hi:
                    _fail(
                        "q_max",
                        f"must exceed q_min at every joint; joint {k + 1} has "
                        f"q_min = {math.degrees(lo):.6g} deg >= q_max = {math.degrees(hi):.6g} deg",
                        _deg_list(self.q_max),
                    )

    @property
    def any(self) -> bool:
        """True if at least one quantity is limited."""
        return any(getattr(self, f.name) is not None for f in fields(self))

    def vectors(self, n: int) -> dict[str, Any]:
        """The limits as float arrays of n entries (inf where not limited; q_min -inf)."""
        import numpy as np

        out: dict[str, Any] = {}
        for name in ("q_min", "q_max", "qd", "qdd", "tau"):
            v = getattr(self, name)
            fill = -math.inf if name == "q_min" else math.inf
            out[name] = np.full(n, fill) if v is None else np.asarray(v, dtype=float)
        return out


def _deg_list(values: Sequence[float]) -> list[float]:
    """Radians -> degrees for display, shortest decimal form."""
    return [float(f"{math.degrees(v):.12g}") for v in values]


@dataclass(frozen=True)
class Config:
    """A complete run description: arm, initial state, task, strategy and simulation.

    ``source`` and ``text`` (the file path and its text, when loaded from a file) are not
    part of equality or hashing.

    Attributes:
        arm: the arm.
        initial: initial state; one entry per joint.
        task: the desired motion, or ``None`` (model-only files).
        strategy: redundancy-resolution strategy.
        simulation: integration settings.
        limits: joint position, speed, acceleration and torque limits (none by default).
        source: where the configuration came from (file path), or ``""``.
        text: the file text, or ``""``.
    """

    arm: Arm
    initial: InitialState
    task: Task | None = None
    strategy: StrategySpec = field(default_factory=StrategySpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    limits: JointLimits = field(default_factory=JointLimits)
    source: str = field(default="", compare=False)
    text: str = field(default="", compare=False, repr=False)

    def __post_init__(self) -> None:
        _instance(self.arm, "arm", Arm, "an Arm")
        _instance(self.initial, "initial", InitialState, "an InitialState")
        if self.task is not None:
            _instance(self.task, "task", tuple(TASK_KINDS.values()), "a task or None")
        _instance(self.strategy, "strategy", StrategySpec, "a StrategySpec")
        _instance(self.simulation, "simulation", SimulationSpec, "a SimulationSpec")
        _instance(self.limits, "limits", JointLimits, "a JointLimits")
        _str(self.source, "source")
        _str(self.text, "text")
        n = self.arm.n_joints
        what = f"one per joint of the {n}-joint arm"
        checks = [("initial.q_deg", self.initial.q), ("initial.qd_deg_s", self.initial.qd)]
        if isinstance(self.task, SpinUp):
            checks.append(("task.rate_deg_s", self.task.rate))
        elif isinstance(self.task, JointTable):
            checks.append(("task.q_deg[0]", self.task.q[0]))
        elif isinstance(self.task, JointMotion):
            checks.append(("task.q_goal_deg", self.task.q_goal))
        for lname, key in LIMIT_KEYS.items():
            lv = getattr(self.limits, lname)
            if lv is not None:
                checks.append((f"limits.{key}", lv))
        for name, values in checks:
            assert values is not None
            if len(values) != n:
                shown = _deg_list(values) if "_deg" in name else list(values)
                raise InvalidConfig(
                    f"{name} must have {_entries(n)} ({what}), got {_entries(len(values))}: "
                    f"{_show(shown)}",
                    field=name,
                    value=shown,
                )

    @property
    def t_end(self) -> float | None:
        """End time of the run [s]: ``simulation.t_end``, else the task's duration, else None."""
        if self.simulation.t_end is not None:
            return self.simulation.t_end
        return self.task.duration if self.task is not None else None

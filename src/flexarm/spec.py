"""What the user describes: the arm, its initial state, the task, the strategy and the run.

Every class here is a frozen dataclass validated in ``__post_init__``; an invalid value raises
:class:`~flexarm.exceptions.InvalidConfig` whose message starts with the offending field and
ends with the offending value (``length must be a finite number > 0 [m], got -1.0``).  When a
spec is built from a model file, :mod:`flexarm.config` prefixes the field with its path in the
file (``arm.links[2].length ...``).

Each field states once, in its :class:`Key` (the field's ``metadata["key"]``), its model-file
key, unit, check, whether the file requires it, and a line of documentation: the checks here,
:mod:`flexarm.config`'s reader and writer, the key tables of ``docs/model-file.md``
(``config.schema_markdown``) and the ``Attributes`` of the docstrings below all follow from it.

Units are SI and angles are radians everywhere in this module; degrees exist only in the TOML
model file (keys ending in ``_deg`` / ``_deg_s`` / ``_deg_s2``) and are converted by
:mod:`flexarm.config`.

Bending-side convention for a rectangular section: ``height`` is the dimension perpendicular to
the plane of motion and ``width`` the in-plane dimension across the link; the link bends in the
plane of motion, so ``I = height * width**3 / 12``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import MISSING, dataclass
from types import MappingProxyType
from typing import Any, ClassVar

from flexarm._schema import (
    _COUNT,
    _NAME,
    _POSITIVE,
    Key,
    _check,
    _choice,
    _document,
    _instance,
    _joints,
    _key,
    _real,
    _set,
    _vector,
    schema,
)
from flexarm._validate import (
    as_list,
    check_bool,
    check_choice,
    check_instance,
    check_real,
    check_str,
    check_vector,
    entries,
    fail,
    show,
    suggest,
    typed,
)
from flexarm.exceptions import InvalidConfig
from flexarm.schemes import CONFIG_SCHEMES
from flexarm.tasks.specs import (
    TASK_KINDS,
    AccelerationProfile,
    ArcPath,
    JointMotion,
    JointTable,
    LinePath,
    SpinUp,
    SplinePath,
    Task,
    WaypointPath,
)

__all__ = [
    "MATERIALS",
    "MODE_SHAPES",
    "TRUNCATIONS",
    "SCHEMES",
    "SECTION_SHAPES",
    "TASK_KINDS",
    "AccelerationProfile",
    "ArcPath",
    "Arm",
    "Config",
    "FrozenMap",
    "InitialState",
    "JointLimits",
    "JointMotion",
    "JointTable",
    "Key",
    "LinePath",
    "Link",
    "Material",
    "Payload",
    "Section",
    "SimulationSpec",
    "SpinUp",
    "SplinePath",
    "StrategySpec",
    "Task",
    "WaypointPath",
    "schema",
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
#: The schemes a model file can select (the registry, :mod:`flexarm.schemes`, states them).
SCHEMES: tuple[str, ...] = CONFIG_SCHEMES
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


_MASS = _real(ge=0, le=MAX_MASS)
_GAINS = _vector(n=2, ge=0, what="kp [1/s^2], kd [1/s]")


# --------------------------------------------------------------------------------------------
# arm
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """An isotropic linear-elastic material; registry materials carry their registry name."""

    E: float = _key(MISSING, "Pa", "Young's modulus", _real(gt=0, le=MAX_MODULUS))
    density: float = _key(MISSING, "kg/m^3", "mass density", _real(gt=0, le=MAX_DENSITY))
    name: str = _key("custom", "", "label", _NAME, sparse=True)
    shown_as_table: ClassVar[bool] = True  # error messages show it as an inline table

    def __post_init__(self) -> None:
        _check(self)

    @classmethod
    def named(cls, name: str) -> Material:
        """The material of the registry :data:`MATERIALS` named ``name`` (case-insensitive).

        Raises:
            InvalidConfig: (field ``material``) for an unknown name, listing the known ones.
        """
        known = ", ".join(sorted(MATERIALS))
        if not isinstance(name, str):
            raise InvalidConfig(
                f"material must be a registry name ({known}) or an inline table "
                f"{{ E = ..., density = ... }}, got {typed(name)}",
                field="material",
                value=name,
            )
        key = name.strip().lower()
        if key not in MATERIALS:
            raise InvalidConfig(
                f"material must be one of the known materials ({known}) or an inline table "
                f"{{ E = ..., density = ... }}, got {show(name)}{suggest(key, MATERIALS)}",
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

_SIDE = _real(gt=0, le=MAX_SECTION)
_DIRECT = _real(gt=0, le=MAX_DIRECT)


@dataclass(frozen=True)
class Section:
    """Cross-section of a link.

    Only the fields of the chosen ``shape`` (one of :data:`SECTION_SHAPES`) may be given:

    * ``"rectangle"``: ``height`` [m] perpendicular to the plane of motion and ``width`` [m]
      in the plane of motion (across the link).  The link bends in the plane, on the width
      side: ``I = height * width**3 / 12``, ``area = height * width``.
    * ``"circle"``: ``diameter`` [m]; ``I = pi d^4 / 64``.
    * ``"tube"``: ``outer_diameter`` and ``inner_diameter`` [m], ``0 <= inner < outer``;
      ``I = pi (do^4 - di^4) / 64``.
    * ``"direct"``: bending stiffness ``EI`` [N m^2] and mass per length ``rhoA`` [kg/m]
      given directly; the link then takes no material.
    """

    shape: str = _key(
        MISSING,
        "",
        '`"rectangle"`, `"circle"`, `"tube"` or `"direct"`: which keys follow',
        _choice(SECTION_SHAPES),
    )
    height: float | None = _key(None, "m", "rectangle: the side out of the plane of motion", _SIDE)
    width: float | None = _key(None, "m", "rectangle: the side in the plane of motion", _SIDE)
    diameter: float | None = _key(None, "m", "circle: diameter", _SIDE)
    outer_diameter: float | None = _key(None, "m", "tube: outer diameter", _SIDE)
    inner_diameter: float | None = _key(
        None, "m", "tube: inner diameter, `< outer_diameter`", _real(ge=0, le=MAX_SECTION)
    )
    EI: float | None = _key(None, "N m^2", "direct: bending stiffness", _DIRECT)
    rhoA: float | None = _key(None, "kg/m", "direct: mass per unit length", _DIRECT)

    def __post_init__(self) -> None:
        shape = check_choice(self.shape, "shape", tuple(SECTION_SHAPES))
        wanted = SECTION_SHAPES[shape]
        for k in schema(Section)[1:]:
            value = getattr(self, k.name)
            if k.name not in wanted:
                if value is not None:
                    its = f"(its fields: {', '.join(wanted)})"
                    fail(k.name, f"is not a field of a {shape} section {its}", value)
            elif value is None:
                fail(k.name, f"is required for a {shape} section [{k.unit}]", show_value=False)
            else:
                _set(self, k.name, k.check(value, k.name, unit=k.unit))  # type: ignore[misc]
        if shape == "tube":
            assert self.inner_diameter is not None and self.outer_diameter is not None
            if not self.inner_diameter < self.outer_diameter:
                fail(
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
        raise self._no_geometry("area")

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
        raise self._no_geometry("second moment of area")

    def _no_geometry(self, what: str) -> InvalidConfig:
        """The error for the ``what`` of a ``"direct"`` section, which has no geometry."""
        return InvalidConfig(
            f'shape "direct" has no {what} (EI and rhoA are given directly)',
            field="shape",
            value=self.shape,
        )


@dataclass(frozen=True)
class Link:
    """One link of the arm and the joint actuator (hub) at its base.

    ``material`` is required unless ``section.shape == "direct"`` and forbidden then; a
    registry name (``"steel"``) is converted with :meth:`Material.named`.  ``mode_shape``
    ``"clamped-loaded"`` clamps the link with the tip mass and inertia of everything beyond it
    (extended configuration); ``"auto"`` takes it for every link that carries links or a
    payload, ``"clamped-free"`` for the last link without a payload (docs/method.md, "Which
    modes converge").
    """

    length: float = _key(MISSING, "m", "link length, joint to joint", _real(gt=0, le=MAX_LENGTH))
    section: Section = _key(
        MISSING, "", "the cross-section `{ shape = ..., ... }`", table=Section, type="inline table"
    )
    material: Material | None = _key(
        None,
        "",
        "registry name or `{ E, density, name }`; forbidden with a `direct` section",
        type="string or table",
        shown='required unless `section.shape = "direct"`',
    )
    flexible: bool = _key(False, "", "the link bends (assumed modes)", check_bool)
    modes: int = _key(
        0, "", "assumed modes: `1` to `100` if flexible (missing: an error), `0` if rigid", _COUNT
    )
    damping_ratio: float = _key(
        0.0, "", "modal structural damping ratio (`0` on a rigid link)", _real(ge=0, lt=1)
    )
    mode_shape: str = _key(
        "auto",
        "",
        '`"auto"`, `"clamped-free"` or `"clamped-loaded"` (below; `"auto"` if rigid)',
        _choice(MODE_SHAPES),
    )
    hub_mass: float = _key(
        0.0, "kg", "mass of the actuator at this link's **base**, rotating with the link", _MASS
    )
    hub_inertia: float = _key(
        0.0, "kg m^2", "rotor/hub inertia at this link's base about the joint axis", _MASS
    )
    name: str = _key("", "", "label", check_str, sparse=True)
    joint: str = _key(
        "",
        "",
        "name of the joint at this link's base, as a controller knows it (exported "
        "trajectories; default `joint1`, `joint2`, ... from the base)",
        check_str,
        sparse=True,
    )
    joint_offset: float = _key(
        0.0,
        "rad",
        "the joint's zero as the controller counts it: the controller's angle is this joint's "
        "angle minus the offset (an imported URDF's; exported trajectories)",
        _real(),
        key="joint_offset_deg",
        sparse=True,
    )

    def __post_init__(self) -> None:
        _check(self)
        material = self.material
        if isinstance(material, str):
            material = Material.named(material)
            _set(self, "material", material)
        direct = self.section.shape == "direct"
        if material is None:
            if not direct:
                fail(
                    "material",
                    f"is required for a {self.section.shape} section (a registry name such as "
                    f'"steel" or an inline table {{ E = ..., density = ... }})',
                    show_value=False,
                )
        else:
            check_instance(material, "material", Material, "a Material or a registry name")
            if direct:
                fail(
                    "material",
                    'must not be given with a "direct" section (EI and rhoA already fix the '
                    "stiffness and the mass)",
                    material,
                )
        if self.modes > MAX_MODES:
            fail("modes", f"must be <= {MAX_MODES} (the documented maximum per link)", self.modes)
        rigid = "for a rigid link (flexible = false)"
        if self.flexible and self.modes < 1:
            fail("modes", "must be >= 1 for a flexible link (flexible = true)", self.modes)
        if not self.flexible and self.modes != 0:
            fail("modes", f"must be 0 {rigid}", self.modes)
        if not self.flexible and self.damping_ratio != 0.0:
            fail("damping_ratio", f"must be 0 {rigid}", self.damping_ratio)
        if not self.flexible and self.mode_shape != "auto":
            fail("mode_shape", f'must be "auto" {rigid}', self.mode_shape)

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
    """Rigid payload at the tip of the last link."""

    mass: float = _key(0.0, "kg", "payload mass at the tip of the last link", _MASS)
    inertia: float = _key(0.0, "kg m^2", "payload moment of inertia about the tip point", _MASS)

    def __post_init__(self) -> None:
        _check(self)

    @property
    def is_zero(self) -> bool:
        """True when the payload has neither mass nor inertia."""
        return self.mass == 0.0 and self.inertia == 0.0


@dataclass(frozen=True)
class Arm:
    """A planar serial arm of revolute joints, one per link.

    ``truncation`` is the order of each flexible link's own kinetic energy in its deflection:
    ``"quadratic"``, to second order like the strain energy ``1/2 int EI w''^2`` and the
    shortening ``-1/2 int w'^2``, is one consistent Lagrangian; ``"kinetic-quartic"`` keeps
    the shortening to all orders in the kinetic energy (the model of flexarm 0.1, inconsistent
    at third order and several per cent off a nonlinear beam spun up fast).
    """

    links: tuple[Link, ...] = _key(
        MISSING, "", "`[[arm.links]]` tables, base to tip, at least one", type="array of tables"
    )
    payload: Payload = _key(
        MISSING, "", "see `[arm.payload]`", factory=Payload, table=Payload, shown="no payload"
    )
    gravity: tuple[float, float] = _key(
        (0.0, 0.0),
        "m/s^2",
        "gravity in the base frame (`[0, -9.81]`: vertical plane)",
        _vector(n=2),
    )
    stiffening: bool = _key(
        True, "", "include the centrifugal (geometric) stiffening of flexible links", check_bool
    )
    truncation: str = _key(
        "quadratic",
        "",
        '`"quadratic"`: each flexible link\'s kinetic energy to second order in its '
        'deflection, consistent with the strain energy (method.md, "Consistent truncation"); '
        '`"kinetic-quartic"`: the earlier model (flexarm 0.1), kept for comparison',
        _choice(TRUNCATIONS),
    )
    name: str = _key("arm", "", "label", check_str)

    def __post_init__(self) -> None:
        links = as_list(self.links)
        if links is None:
            fail("links", "must be a sequence of Link", self.links)
        if not links:
            fail("links", "must contain at least one link", [])
        for i, link in enumerate(links):
            check_instance(link, f"links[{i}]", Link, "a Link")
        _set(self, "links", tuple(links))
        _check(self)
        seen: dict[str, int] = {}
        for i, name in enumerate(self.joint_names):
            if name in seen:
                fail(
                    f"links[{i}].joint",
                    f"names the same joint as links[{seen[name]}] (joint names must be unique)",
                    name,
                )
            seen[name] = i

    @property
    def n_joints(self) -> int:
        """Number of joints (= number of links)."""
        return len(self.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The joints' names, base to tip: each link's ``joint``, else ``joint1``, ``joint2``..."""
        return tuple(link.joint or f"joint{i + 1}" for i, link in enumerate(self.links))

    @property
    def joint_offsets(self) -> tuple[float, ...]:
        """Each joint's ``joint_offset`` [rad]: the controller's angle is ``q - offset``."""
        return tuple(link.joint_offset for link in self.links)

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
    """Initial joint positions and speeds (one entry per joint), and how the links start."""

    q: tuple[float, ...] = _joints("q_deg", "rad", "initial joint angles")
    qd: tuple[float, ...] | None = _joints(
        "qd_deg_s", "rad/s", "initial joint speeds", None, shown="zeros"
    )
    deflection: str = _key(
        "undeformed",
        "",
        'how the links start: `"undeformed"` (straight, at rest) or `"static"` (at rest in '
        "their static deflection under gravity at `q_deg`: `K delta = g_delta(q, delta)`, "
        "solved before the run; no sag transient)",
        _choice(("undeformed", "static")),
        sparse=True,
    )

    def __post_init__(self) -> None:
        qd = self.qd
        _set(self, "qd", None)  # checked against q, below
        _check(self)
        n = len(self.q)
        qd = (0.0,) * n if qd is None else qd
        _set(self, "qd", check_vector(qd, "qd", n, unit="rad/s", what="one per entry of q"))


_TASK = _instance(tuple(TASK_KINDS.values()), "a task or None")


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
        return check_real(value, field_)
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            check_str(k, f"{field_} key")
            out[k] = _freeze_param(v, f"{field_}.{k}")
        return FrozenMap(out)
    items = as_list(value)
    if items is not None:
        return tuple(_freeze_param(v, f"{field_}[{i}]") for i, v in enumerate(items))
    raise InvalidConfig(
        f"{field_} must be a plain value (number, string, boolean, array or table), "
        f"got {typed(value)}",
        field=field_,
        value=value,
    )


@dataclass(frozen=True)
class StrategySpec:
    """Which redundancy-resolution strategy to use and its parameters.

    ``params`` is a read-only mapping (a :class:`FrozenMap`) of plain values (numbers,
    strings, booleans, tuples, read-only mappings); a parameter error names the parameter key
    (``xi_c ...``).
    """

    name: str = _key(
        "pseudoinverse", "", "the strategy's registry name, checked when it is built", _NAME
    )
    params: Mapping[str, object] = _key(
        MISSING,
        "",
        "a parameter of the strategy (`xi_c = 0.7`), checked by the strategy",
        factory=dict,
        key="*",
        type="number, string, bool, array or table",
    )

    def __post_init__(self) -> None:
        _check(self)
        if not isinstance(self.params, Mapping):
            fail("params", "must be a mapping of parameter name to value", self.params)
        out: dict[str, object] = {}
        for key, value in self.params.items():
            check_str(key, "params key")
            if key == "name":
                fail("name", "is the strategy name, not a parameter", value)
            out[key] = _freeze_param(value, key)
        _set(self, "params", FrozenMap(out))


_SCHEME_DOC = ", ".join(f'`"{s}"`' for s in SCHEMES[:-1]) + f' or `"{SCHEMES[-1]}"`'


@dataclass(frozen=True)
class SimulationSpec:
    """How to integrate the motion (``t_end`` ``None``: the task's duration)."""

    dt: float = _key(1e-3, "s", "time step (output step for `adaptive`)", _POSITIVE)
    t_end: float | None = _key(
        None, "s", "end time (at least `dt`)", _POSITIVE, shown="the task's duration"
    )
    scheme: str = _key("paper", "", _SCHEME_DOC, _choice(SCHEMES))
    qd_max: float = _key(
        math.radians(3600.0),
        "rad/s",
        "divergence bound on joint speeds",
        _POSITIVE,
        key="qd_max_deg_s",
    )
    feedback: tuple[float, float] = _key(
        (0.0, 0.0), "", "feedback gains `[kp [1/s^2], kd [1/s]]` (zero: open loop)", _GAINS
    )
    rtol: float = _key(1e-8, "", "relative tolerance of `adaptive`", _real(gt=0, lt=1))
    atol: float = _key(1e-10, "", "absolute tolerance of `adaptive`", _POSITIVE)
    strict: bool = _key(
        False,
        "",
        "refuse, instead of warning about, a `dt` that does not resolve the arm's highest "
        'retained mode or the task (docs/method.md, "The time step")',
        check_bool,
    )

    def __post_init__(self) -> None:
        _check(self)
        if self.t_end is not None:
            if self.t_end < self.dt:
                fail("t_end", f"must be >= dt = {self.dt!r} [s]", self.t_end)
            check_steps(self.t_end, self.dt)


def _limit(key: str, unit: str, doc: str, **options: Any) -> Any:
    """A field of :class:`JointLimits`: one number (every joint) or one entry per joint."""
    check = _vector(**options)
    return _key(None, unit, doc, check, key=key, per_joint=True, scalar="every")


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits (model file ``[limits]``); ``None``: that quantity is not limited.

    A run whose joint positions, speeds, accelerations or torques leave these bounds ends with
    status ``"limit exceeded"`` (which limit, which joint, when), or with ``on_exceed =
    "warn"`` runs on and reports its first violation (a warning, the summary's
    ``limit_exceeded``); ``flexarm optimal``'s plans and the ``qp`` strategy keep to them.
    Each vector has one entry per joint.
    """

    q_min: tuple[float, ...] | None = _limit(
        "q_min_deg", "rad", "lower joint position bound (`q_min < q_max`)"
    )
    q_max: tuple[float, ...] | None = _limit("q_max_deg", "rad", "upper joint position bound")
    qd: tuple[float, ...] | None = _limit(
        "qd_deg_s", "rad/s", "joint speed bound, `|q'| <= qd`", all_gt=0
    )
    qdd: tuple[float, ...] | None = _limit(
        "qdd_deg_s2", "rad/s^2", "joint acceleration bound, `|q''| <= qdd`", all_gt=0
    )
    tau: tuple[float, ...] | None = _limit(
        "tau_Nm", "N m", "joint torque bound on the torques of eq. (10), `|tau| <= tau`", all_gt=0
    )
    on_exceed: str = _key(
        "stop",
        "",
        'what a run that leaves a limit does: `"stop"` (it ends at the first violating sample, '
        'status "limit exceeded") or `"warn"` (it runs on; the first violation is a warning '
        "and the summary's `limit_exceeded`)",
        _choice(("stop", "warn")),
        sparse=True,
    )

    #: The limited quantities (the fields other than :attr:`on_exceed`).
    QUANTITIES: ClassVar[tuple[str, ...]] = ("q_min", "q_max", "qd", "qdd", "tau")

    def __post_init__(self) -> None:
        _check(self)
        if self.q_min is not None and self.q_max is not None:
            if len(self.q_min) != len(self.q_max):
                n_min = len(self.q_min)
                fail("q_max", f"must have as many entries as q_min ({n_min})", self.q_max)
            for k, (lo, hi) in enumerate(zip(self.q_min, self.q_max, strict=True)):
                if not lo < hi:
                    fail(
                        "q_max",
                        f"must exceed q_min at every joint; joint {k + 1} has "
                        f"q_min = {math.degrees(lo):.6g} deg >= q_max = {math.degrees(hi):.6g} deg",
                        _deg_list(self.q_max),
                    )

    @property
    def any(self) -> bool:
        """True if at least one quantity is limited."""
        return any(getattr(self, name) is not None for name in self.QUANTITIES)

    def vectors(self, n: int) -> dict[str, Any]:
        """The limits as float arrays of n entries (inf where not limited; q_min -inf)."""
        import numpy as np

        out: dict[str, Any] = {}
        for name in self.QUANTITIES:
            v = getattr(self, name)
            fill = -math.inf if name == "q_min" else math.inf
            out[name] = np.full(n, fill) if v is None else np.asarray(v, dtype=float)
        return out


def _deg_list(values: Sequence[float]) -> list[float]:
    """Radians -> degrees for display, shortest decimal form."""
    return [float(f"{math.degrees(v):.12g}") for v in values]


def _table(cls: type, doc: str, default: Any = MISSING) -> Any:
    """A top-level table of the model file: the field of :class:`Config` holding its spec."""
    return _key(MISSING, "", doc, factory=default, table=cls)


@dataclass(frozen=True)
class Config:
    """A complete run description: arm, initial state, task, strategy and simulation.

    Each field but ``source`` and ``text`` is a top-level table of the model file; ``source``
    and ``text`` are not part of equality or hashing.
    """

    arm: Arm = _table(Arm, "the arm: links, payload, gravity")
    initial: InitialState = _table(InitialState, "initial joint angles and speeds")
    task: Task | None = _key(None, "", "desired motion; absent: no task (model-only files)", _TASK)
    strategy: StrategySpec = _table(
        StrategySpec, "redundancy-resolution strategy (default `pseudoinverse`)", StrategySpec
    )
    simulation: SimulationSpec = _table(
        SimulationSpec, "time step, integration scheme, divergence bound", SimulationSpec
    )
    limits: JointLimits = _table(
        JointLimits, "joint position, speed, acceleration, torque limits", JointLimits
    )
    source: str = _key(
        "", "", 'the model file\'s path, or `""`', check_str, compare=False, file=False
    )
    text: str = _key(
        "", "", 'the model file\'s text, or `""`', check_str, compare=False, repr_=False, file=False
    )

    def __post_init__(self) -> None:
        _check(self)
        n = self.arm.n_joints
        what = f"one per joint of the {n}-joint arm"
        for table in schema(Config)[1:]:
            spec = getattr(self, table.name)
            for k in schema(type(spec)) if table.file and spec is not None else ():
                values = getattr(spec, k.name)
                name = f"{table.key}.{k.key}"
                if not k.per_joint or values is None:
                    continue
                if values and isinstance(values[0], tuple):  # rows: the first one
                    values, name = values[0], name + "[0]"
                if len(values) != n:
                    shown = _deg_list(values) if k.degrees else list(values)
                    raise InvalidConfig(
                        f"{name} must have {entries(n)} ({what}), got {entries(len(values))}: "
                        f"{show(shown)}",
                        field=name,
                        value=shown,
                    )

    @property
    def t_end(self) -> float | None:
        """End time of the run [s]: ``simulation.t_end``, else the task's duration, else None."""
        if self.simulation.t_end is not None:
            return self.simulation.t_end
        return self.task.duration if self.task is not None else None


_ARM = (Material, Section, Link, Payload, Arm, InitialState)
for _spec in (*_ARM, *TASK_KINDS.values(), StrategySpec, SimulationSpec, JointLimits, Config):
    _document(_spec)

"""A spatial arm's model file: its URDF, start, task, strategies, plan and trajectory in TOML.

``flexarm spatial-run arm.toml`` runs one; ``flexarm import-urdf robot.urdf --spatial`` writes
one (docs/spatial-runs.md, "The spatial model file").  The tables:

* ``[arm]``: the URDF (a path relative to the model file), its flexible links (``LINK``,
  ``LINK:BEND`` or ``LINK:BEND,TORSION`` modes, as ``--flexible`` takes them), the tip link,
  gravity and the beams' damping ratio;
* ``[initial]``: the start joint angles (``q_deg``; absent: the URDF's zero);
* ``[task]``: the tip's motion, a ``kind`` of :data:`SPATIAL_TASK_KINDS`.  Every point of a
  task is an offset from the tip's start position, in the URDF's root frame [m];
* ``[run]``: the strategies, each run in turn (``optimal``: the planned self-motion), the
  time step and the scheme (``rk4`` or ``paper``);
* ``[optimal]``: the plan's settings (``flexarm spatial-run``'s ``--peak-speed``, ``--knots``,
  ``--maxiter``, ``--max-residual``, ``--robust-stiffness``);
* ``[trajectory]``: the controller's rate and the file format.

Each field is a :class:`flexarm._schema.Key` (its unit, check, default and line of
documentation, once), read and written by :mod:`flexarm.config`'s table reader and writer, so
that a spatial file's errors read as a planar file's: ``task.duration must be a finite number
> 0 [s], got -1.0``.  SI units and radians inside; degrees only in keys ending in ``_deg``
(``_deg_s``).  This module imports no compiled code: the command line reads a model file
before anything compiles.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, dataclass, replace
from pathlib import Path
from typing import Any, ClassVar

from flexarm._schema import _POSITIVE, _check, _choice, _document, _key, _real, _vector, schema
from flexarm._validate import (
    as_list,
    check_int,
    check_str,
    check_vector,
    fail,
    is_number,
    require,
    show,
    suggest,
    typed,
)
from flexarm.exceptions import InvalidConfig

__all__ = [
    "SPATIAL_SCHEMES",
    "SPATIAL_TASK_KINDS",
    "TABLES",
    "TRAJECTORY_FORMATS",
    "ArmTable",
    "ArcMove",
    "InitialTable",
    "LineMove",
    "OptimalTable",
    "PoseMove",
    "RunTable",
    "SpatialModel",
    "SplineMove",
    "TrajectoryTable",
    "WaypointsMove",
    "default",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "parse_flexible",
    "with_options",
]

#: A flexible link's modes as the spatial importer takes them: ``(bending per plane,
#: torsion)``, bending only (no torsion), or None (its ``<flexarm:beam>`` element's).
Modes = tuple[int, int] | int | None

#: The trajectory formats (:data:`flexarm.studies.trajectory.FORMATS`, which a test checks).
TRAJECTORY_FORMATS: tuple[str, ...] = ("csv", "yaml", "mcap")

#: The time integrators of a spatial run (:func:`flexarm.spatial.run.simulate`'s ``scheme``):
#: classical RK4 (the default) and the paper's scheme, eqs. (29)-(31), with Newmark's rule for
#: the modes (one evaluation a step; the planar default).
SPATIAL_SCHEMES: tuple[str, ...] = ("rk4", "paper")


def parse_flexible(items: Sequence[str], field: str = "--flexible") -> dict[str, Modes]:
    """``LINK``, ``LINK:BEND`` or ``LINK:BEND,TORSION`` items as the importer's mapping.

    Raises:
        InvalidConfig: an item is not of that form (``field`` names where it came from).
    """
    out: dict[str, Modes] = {}
    for item in items:
        name, _, modes = str(item).partition(":")
        parts = modes.split(",") if modes else []
        if not name or len(parts) > 2 or not all(p.isdigit() for p in parts):
            raise InvalidConfig(
                f"{field} {item}: expected LINK, LINK:BEND or LINK:BEND,TORSION "
                "(whole numbers of modes)",
                field.removeprefix("--"),
                item,
            )
        out[name] = None if not parts else int(parts[0]) if len(parts) == 1 else (
            int(parts[0]), int(parts[1]))  # fmt: skip
    return out


def _flexible(value: object, field: str) -> tuple[str, ...]:
    items = as_list(value)
    if items is None or not all(isinstance(x, str) for x in items):
        fail(field, 'must be an array of strings ("LINK", "LINK:BEND" or "LINK:BEND,TORSION")',
             value)  # fmt: skip
    parse_flexible(items, field)
    return tuple(items)


def _point(value: object, field: str, unit: str = "m") -> tuple[float, ...]:
    return check_vector(value, field, 3, unit=unit, what="x, y, z")


def _rows(value: object, field: str, unit: str = "m") -> tuple[tuple[float, ...], ...]:
    """An array of [x, y, z] points (at least one)."""
    items = as_list(value)
    if not items:
        fail(field, f"must be a non-empty array of [x, y, z] points [{unit}]", value)
    return tuple(_point(p, f"{field}[{i}]", unit) for i, p in enumerate(items))


def _bound(value: object, field: str, unit: str = "") -> float:
    """A bound > 0, or inf (none)."""
    if is_number(value) and float(value) == math.inf:  # type: ignore[arg-type]
        return math.inf
    return _POSITIVE(value, field, unit=unit)


def _cap(value: object, field: str) -> float:
    """A cap in (0, 10], or inf (none)."""
    if is_number(value) and float(value) == math.inf:  # type: ignore[arg-type]
        return math.inf
    return _real(gt=0, le=10)(value, field)


def _names(value: object, field: str) -> tuple[str, ...]:
    items = as_list(value)
    if not items or not all(isinstance(x, str) and x for x in items):
        fail(field, "must be a non-empty array of strategy names", value)
    return tuple(items)


def _knots(value: object, field: str) -> int:
    return check_int(value, field, ge=4)


def _iterations(value: object, field: str) -> int:
    return check_int(value, field, ge=1)


class _Checked:
    """A table whose fields are checked by their keys (``__post_init__``)."""

    def __post_init__(self) -> None:
        _check(self)


@dataclass(frozen=True)
class ArmTable(_Checked):
    """The arm (model file ``[arm]``): a URDF and the links of it that bend."""

    urdf: str = _key(MISSING, "", "the URDF file, relative to the model file", check_str)
    flexible: tuple[str, ...] = _key(
        (),
        "",
        'the links that bend: `"LINK"`, `"LINK:BEND"` or `"LINK:BEND,TORSION"` modes',
        _flexible,
        type="array of strings",
    )
    tip: str | None = _key(None, "", "the end-effector link", check_str, shown="the chain's end")
    gravity: tuple[float, ...] = _key(
        (0.0, 0.0, -9.81), "m/s^2", "gravity in the URDF's root frame", _point
    )
    damping_ratio: float = _key(
        0.0, "", "structural damping ratio of the beams' modes", _real(ge=0, lt=1)
    )

    @property
    def modes(self) -> dict[str, Modes]:
        """The flexible links and their modes, as the importer takes them."""
        return parse_flexible(self.flexible, "arm.flexible")


@dataclass(frozen=True)
class InitialTable(_Checked):
    """The start (model file ``[initial]``): the joint angles, at rest."""

    q: tuple[float, ...] | None = _key(
        None,
        "rad",
        "start joint angles, one per joint",
        _vector(nonempty=True),
        key="q_deg",
        shown="the URDF's zero",
    )


def _timing(doc: str = "time of the motion (minimum-jerk timing)") -> Any:
    return _key(MISSING, "s", doc, _POSITIVE)


def _hold() -> Any:
    return _key(0.0, "s", "time the end point is held afterwards", _real(ge=0))


@dataclass(frozen=True)
class LineMove(_Checked):
    """A straight line of the tip by ``move`` from its start, minimum-jerk, then a hold."""

    move: tuple[float, ...] = _key(MISSING, "m", "the line, from the tip's start", _point)
    duration: float = _timing()
    hold: float = _hold()
    kind: ClassVar[str] = "line"


@dataclass(frozen=True)
class PoseMove(_Checked):
    """A line of the tip by ``move`` while its frame turns by ``turn`` (a 6-D pose task)."""

    move: tuple[float, ...] = _key(MISSING, "m", "the line, from the tip's start", _point)
    duration: float = _timing()
    turn: tuple[float, ...] = _key(
        (0.0, 0.0, 0.0),
        "rad",
        "the tip frame's turn, a rotation vector in the root frame (0: hold the start orientation)",
        _point,
        key="turn_deg",
    )
    hold: float = _hold()
    kind: ClassVar[str] = "pose"


@dataclass(frozen=True)
class _PerPoint(_Checked):
    """A path through ``points`` with one entry of ``per`` (a time) per point."""

    points: tuple[tuple[float, ...], ...] = _key(
        MISSING, "m", "the points, offsets from the tip's start", _rows, type="array of [x, y, z]"
    )
    per: ClassVar[str]

    def __post_init__(self) -> None:
        _check(self)
        values, points = getattr(self, self.per), self.points
        if len(values) != len(points):
            fail(self.per, f"must have one entry per point ({len(points)})", list(values))


@dataclass(frozen=True)
class WaypointsMove(_PerPoint):
    """Straight segments through ``points``, each minimum-jerk and stopping there."""

    durations: tuple[float, ...] = _key(
        MISSING, "s", "the time of each segment, one per point", _vector(all_gt=0)
    )
    hold: float = _hold()
    kind: ClassVar[str] = "waypoints"
    per: ClassVar[str] = "durations"


@dataclass(frozen=True)
class ArcMove(_Checked):
    """An arc of the tip about the axis through ``center``, by ``angle``, minimum-jerk."""

    center: tuple[float, ...] = _key(
        MISSING, "m", "a point of the axis, an offset from the tip's start", _point
    )
    axis: tuple[float, ...] = _key(MISSING, "", "the axis's direction", _point)
    angle: float = _key(
        MISSING, "rad", "the angle turned, right-handed about the axis", _real(), key="angle_deg"
    )
    duration: float = _timing()
    hold: float = _hold()
    kind: ClassVar[str] = "arc"


@dataclass(frozen=True)
class SplineMove(_PerPoint):
    """A smooth path through ``points`` at ``times``, not stopping there (a quintic)."""

    times: tuple[float, ...] = _key(
        MISSING, "s", "when each point is passed, increasing", _vector(all_gt=0)
    )
    hold: float = _hold()
    kind: ClassVar[str] = "spline"
    per: ClassVar[str] = "times"


Move = LineMove | PoseMove | WaypointsMove | ArcMove | SplineMove

#: The spatial task kinds (``[task] kind``) and their tables.
SPATIAL_TASK_KINDS: Mapping[str, type] = {
    cls.kind: cls for cls in (LineMove, PoseMove, WaypointsMove, ArcMove, SplineMove)
}


@dataclass(frozen=True)
class RunTable(_Checked):
    """The runs (model file ``[run]``): the strategies in turn, the time step and scheme."""

    strategies: tuple[str, ...] = _key(
        ("pseudoinverse", "vibration"),
        "",
        'the strategies, each run in turn (`"optimal"`: the planned self-motion)',
        _names,
        type="array of strings",
    )
    dt: float = _key(1e-3, "s", "time step", _POSITIVE)
    scheme: str = _key(
        "rk4",
        "",
        "the time integrator: `rk4` (four evaluations a step) or `paper` (eqs. (29)-(31), "
        "Newmark's rule for the modes: one evaluation a step; compiled strategies only)",
        _choice(SPATIAL_SCHEMES),
    )


@dataclass(frozen=True)
class OptimalTable(_Checked):
    """The plan's settings (model file ``[optimal]``), for the strategy ``"optimal"``."""

    peak_speed: float | None = _key(
        None,
        "rad/s",
        "bound on every joint's speed (`inf`: none)",
        _bound,
        key="peak_speed_deg_s",
        shown="the pseudo-inverse's peak",
    )
    knots: int = _key(8, "", "spline coefficients per self-motion direction, `>= 4`", _knots)
    maxiter: int = _key(100, "", "SLSQP iterations per start, `>= 1`", _iterations)
    max_residual: float = _key(
        0.01,
        "",
        "cap on the locked residual vibration, a fraction of the pseudo-inverse's, in `(0, "
        "10]` (`inf`: none)",
        _cap,
    )
    robust_stiffness: float = _key(
        0.0,
        "",
        "plan for the flexible links' stiffness at `1 -+` this fraction as well as nominal "
        "(a robust plan; `0`: the nominal arm only), in `[0, 0.5]`",
        _real(ge=0, le=0.5),
    )


@dataclass(frozen=True)
class TrajectoryTable(_Checked):
    """The controller's trajectory (model file ``[trajectory]``) written for each run."""

    rate: float = _key(100.0, "Hz", "its rate (divides `1 / dt`)", _POSITIVE)
    format: str = _key("csv", "", "`csv`, `yaml` or `mcap`", _choice(TRAJECTORY_FORMATS))


@dataclass(frozen=True)
class SpatialModel(_Checked):
    """A spatial model file: the arm, its start, the task, the runs, the plan, the trajectory.

    ``source`` is the file's path (``""``: none); the URDF is found relative to it.
    """

    arm: ArmTable = _key(MISSING, "", "the URDF and its flexible links", table=ArmTable)
    initial: InitialTable = _key(
        MISSING, "", "the start joint angles", factory=InitialTable, table=InitialTable
    )
    task: Move | None = _key(None, "", "the tip's motion (a `kind` and its keys)")
    run: RunTable = _key(MISSING, "", "the strategies and the time step", factory=RunTable,
                         table=RunTable)  # fmt: skip
    optimal: OptimalTable = _key(
        MISSING, "", "the plan's settings", factory=OptimalTable, table=OptimalTable
    )
    trajectory: TrajectoryTable = _key(
        MISSING, "", "the trajectory's rate and format", factory=TrajectoryTable,
        table=TrajectoryTable,
    )  # fmt: skip
    source: str = _key("", "", "the model file's path", check_str, compare=False, file=False)

    @property
    def urdf(self) -> Path:
        """The URDF's path: ``arm.urdf`` relative to the model file's directory."""
        p = Path(self.arm.urdf)
        if p.is_absolute() or not self.source:
            return p
        return Path(self.source).parent / p


#: The top-level tables of a spatial model file.
TABLES: tuple[str, ...] = tuple(k.key for k in schema(SpatialModel) if k.file)

for _spec in (ArmTable, InitialTable, *SPATIAL_TASK_KINDS.values(), RunTable, OptimalTable,
              TrajectoryTable):  # fmt: skip
    _document(_spec)


def default(cls: type, name: str) -> Any:
    """The default of the field ``name`` of the table ``cls`` (the command line's defaults)."""
    return next(k.default for k in schema(cls) if k.name == name)


def from_dict(d: Mapping[str, Any], source: str = "") -> SpatialModel:
    """The spatial model of a parsed file's tables (errors name the key by its path)."""
    from flexarm.config import _read

    if not isinstance(d, Mapping):
        raise InvalidConfig(f"a spatial model must be a table, got {typed(d)}", value=d)
    for key, item in d.items():
        if key not in TABLES:
            valid = ", ".join(f"[{t}]" for t in TABLES)
            raise InvalidConfig(
                f"[{key}] is not a table of a spatial model file{suggest(key, TABLES, '[{}]')}; "
                f"valid tables: {valid} (got {key} = {show(item)})",
                field=key,
                value=item,
            )
    if "arm" not in d:
        raise InvalidConfig('arm is required: an [arm] table with urdf = "robot.urdf"', "arm")
    tables: dict[str, Any] = {}
    for k in schema(SpatialModel):
        if not k.file or k.key not in d:
            continue
        if k.table is not None:
            tables[k.name] = _read(k.table, d[k.key], k.key, 0)
            continue
        kinds = tuple(SPATIAL_TASK_KINDS)
        task = d[k.key]
        if not isinstance(task, Mapping):
            fail("task", "must be a table", task)
        kind = require(task, "kind", "task", "one of " + ", ".join(f'"{x}"' for x in kinds))
        if kind not in kinds:
            fail("task.kind", f"must be one of {', '.join(kinds)}{suggest(str(kind), kinds)}",
                 kind)  # fmt: skip
        cls = SPATIAL_TASK_KINDS[kind]
        tables[k.name] = _read(cls, task, "task", 0, head=("kind",), where=f'for kind = "{kind}"')
    return SpatialModel(**tables, source=source)


def loads(text: str | bytes, source: str = "<string>") -> SpatialModel:
    """A spatial model file's text (``source``: its path, prefixed to the errors).

    Read as the planar model file is (:func:`flexarm.config.parse_toml`).
    """
    from flexarm.config import named, parse_toml

    d, _ = parse_toml(text, source)
    return named(source, lambda: from_dict(d, "" if source.startswith("<") else source))


def load(path: str | os.PathLike[str]) -> SpatialModel:
    """Read a spatial model file (ConfigFileError: missing, unreadable or not TOML)."""
    from flexarm.config import read_model_file

    return loads(read_model_file(path), str(Path(path)))


def dumps(model: SpatialModel, header: str = "") -> str:
    """The model as TOML text, each key on one line with its doc and unit as a comment.

    ``loads(dumps(m)) == m``.  ``header``: comment lines written first (without their ``#``).
    """
    from flexarm.config import _dict, _toml

    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    for k in schema(SpatialModel):
        spec = getattr(model, k.name)
        table = _dict(spec) if k.file and spec is not None else {}
        if not table:
            continue
        docs = {key.key: key for key in schema(type(spec))}
        lines += ["", f"[{k.key}]"] if lines else [f"[{k.key}]"]
        for key, value in table.items():
            doc = docs.get(key)
            unit = f" [{doc.file_unit}]" if doc is not None and doc.file_unit else ""
            note = f"  # {doc.doc}{unit}".replace("`", "") if doc is not None else ""
            lines.append(f"{key} = {_toml(value)}{note}")
    return "\n".join(lines) + "\n"


def with_options(model: SpatialModel, **changes: Mapping[str, Any]) -> SpatialModel:
    """The model with some tables' fields replaced: ``with_options(m, run={"dt": 5e-4})``."""
    tables = {name: replace(getattr(model, name), **fields) for name, fields in changes.items()
              if fields}  # fmt: skip
    return replace(model, **tables)

"""Model files: TOML text <-> :class:`~flexarm.spec.Config`.

The file layout is documented in ``docs/model-file.md``; ``examples/paper.toml`` is the
source paper's arm.  Angles are degrees in the file (keys ending in ``_deg`` / ``_deg_s``) and
radians in the specs.  Every error is an :class:`~flexarm.exceptions.InvalidConfig` naming the
field by its full path in the file (``arm.links[2].section.width``) and the offending value;
unknown keys are errors listing the valid keys and suggesting the closest one.

Functions:
    load: read a model file.
    loads: parse model-file text.
    from_dict: build a Config from the dict of a parsed file.
    to_dict: the dict of a Config (file layout, degrees).
    dumps: write a Config (or such a dict) as TOML text.
    apply_overrides: apply ``dotted.path=value`` overrides to a file dict.
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import tomli_w

from flexarm._validate import at as _at
from flexarm._validate import check_choice as _choice
from flexarm._validate import check_real as _real
from flexarm._validate import check_table as _table
from flexarm._validate import check_vector as _vector
from flexarm._validate import fail as _fail
from flexarm._validate import is_number as _is_number
from flexarm._validate import join as _join
from flexarm._validate import require as _require
from flexarm._validate import show as _show
from flexarm._validate import typed as _typed
from flexarm.exceptions import ConfigFileError, InvalidConfig
from flexarm.spec import (
    LIMIT_KEYS,
    MATERIALS,
    SECTION_SHAPES,
    TASK_KINDS,
    AccelerationProfile,
    Arm,
    Config,
    InitialState,
    JointLimits,
    JointMotion,
    JointTable,
    LinePath,
    Link,
    Material,
    Payload,
    Section,
    SimulationSpec,
    SpinUp,
    StrategySpec,
    Task,
    WaypointPath,
)

__all__ = [
    "TOP_TABLES",
    "apply_overrides",
    "unset_keys",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "packaged_config",
    "to_dict",
]

#: Valid top-level tables of a model file.
TOP_TABLES: tuple[str, ...] = ("arm", "initial", "task", "strategy", "simulation", "limits")
_ARM_KEYS = ("name", "stiffening", "truncation", "gravity", "payload", "links")
_PAYLOAD_KEYS = ("mass", "inertia")
_LINK_KEYS = (
    "name",
    "length",
    "material",
    "section",
    "flexible",
    "modes",
    "damping_ratio",
    "mode_shape",
    "hub_mass",
    "hub_inertia",
)
_SECTION_KEYS = ("shape",) + tuple(k for keys in SECTION_SHAPES.values() for k in keys)
_MATERIAL_KEYS = ("E", "density", "name")
_INITIAL_KEYS = ("q_deg", "qd_deg_s", "deflection")
_TASK_KEYS: Mapping[str, tuple[str, ...]] = {
    "acceleration": ("kind", "segments"),
    "line": ("kind", "goal", "duration", "hold"),
    "waypoints": ("kind", "points", "durations", "hold"),
    "joint": ("kind", "q_goal_deg", "duration", "hold"),
    "spinup": ("kind", "rate_deg_s", "duration", "hold"),
    "table": ("kind", "file", "times", "q_deg", "hold"),
}
_SEGMENT_KEYS = ("until", "xdd")
_SIMULATION_KEYS = ("dt", "t_end", "scheme", "qd_max_deg_s", "feedback", "rtol", "atol")


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------


def _array(value: object, path: str, what: str) -> list:
    if not isinstance(value, (list, tuple)):
        raise InvalidConfig(f"{path} must be {what}, got {_typed(value)}", field=path, value=value)
    return list(value)


def _radians(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(math.radians(v) for v in values)


def _read_material(value: object, link_path: str) -> Material | None:
    path = f"{link_path}.material"
    if value is None:
        return None
    if isinstance(value, str):
        with _at(link_path):
            return Material.named(value)
    if isinstance(value, Mapping):
        table = _table(value, path, _MATERIAL_KEYS)
        _require(table, "E", path, "Young's modulus [Pa]")
        _require(table, "density", path, "mass density [kg/m^3]")
        with _at(path):
            return Material(**table)
    raise InvalidConfig(
        f"{path} must be a registry name ({', '.join(sorted(MATERIALS))}) or an inline table "
        f"{{ E = ..., density = ... }}, got {_typed(value)}",
        field=path,
        value=value,
    )


def _read_section(value: object, path: str) -> Section:
    table = _table(value, path, _SECTION_KEYS, "an inline table { shape = ..., ... }")
    shapes = ", ".join(f'"{s}"' for s in SECTION_SHAPES)
    _require(table, "shape", path, f"one of {shapes}")
    with _at(path):
        return Section(**table)


def _read_link(value: object, path: str) -> Link:
    table = _table(value, path, _LINK_KEYS)
    _require(table, "length", path, "link length [m]")
    _require(table, "section", path, 'cross-section, e.g. { shape = "rectangle", ... }')
    section = _read_section(table.pop("section"), f"{path}.section")
    material = _read_material(table.pop("material", None), path)
    with _at(path):
        return Link(section=section, material=material, **table)


def _read_arm(value: object) -> Arm:
    table = _table(value, "arm", _ARM_KEYS)
    links_value = _require(table, "links", "arm", "at least one [[arm.links]] table")
    items = _array(links_value, "arm.links", "an array of tables ([[arm.links]])")
    if not items:
        _fail("arm.links", "must contain at least one link ([[arm.links]] table)", items)
    links = tuple(_read_link(item, f"arm.links[{i}]") for i, item in enumerate(items))
    kwargs: dict[str, Any] = {
        k: table[k] for k in ("name", "stiffening", "truncation", "gravity") if k in table
    }
    if "payload" in table:
        payload_table = _table(table["payload"], "arm.payload", _PAYLOAD_KEYS)
        with _at("arm.payload"):
            kwargs["payload"] = Payload(**payload_table)
    with _at("arm"):
        return Arm(links=links, **kwargs)


def _joint_vector(value: object, path: str, n: int, unit: str) -> tuple[float, ...]:
    return _vector(value, path, n, unit=unit, what=f"one per joint of the {n}-joint arm")


def _read_initial(value: object, n: int) -> InitialState:
    table = _table(value, "initial", _INITIAL_KEYS)
    _require(table, "q_deg", "initial", f"initial joint angles [deg], {n} entries")
    q = _joint_vector(table["q_deg"], "initial.q_deg", n, "deg")
    qd = _joint_vector(table.get("qd_deg_s", [0.0] * n), "initial.qd_deg_s", n, "deg/s")
    with _at("initial"):
        return InitialState(
            q=_radians(q), qd=_radians(qd), deflection=table.get("deflection", "undeformed")
        )


def _read_table_csv(path: Path, n: int) -> tuple[list[float], list[list[float]]]:
    """The rows of a joint-motion CSV: a header, then ``t [s], q1 .. qn [deg]`` per line."""
    import csv

    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            rows = [r for r in csv.reader(handle) if r and any(c.strip() for c in r)]
    except OSError as error:
        reason = error.strerror or str(error)
        raise InvalidConfig(
            f"task.file: cannot read {path}: {reason}", field="task.file", value=str(path)
        ) from None
    times: list[float] = []
    q: list[list[float]] = []
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != n + 1:
            raise InvalidConfig(
                f"task.file: {path} line {k} must have {n + 1} columns (t [s], then one "
                f"angle [deg] per joint of the {n}-joint arm), got {len(row)}",
                field="task.file",
                value=str(path),
            )
        try:
            values = [float(c) for c in row]
        except ValueError:
            raise InvalidConfig(
                f"task.file: {path} line {k} has a value that is not a number: {row}",
                field="task.file",
                value=str(path),
            ) from None
        times.append(values[0])
        q.append(values[1:])
    return times, q


def _read_task(value: object, n: int, base: Path | None = None) -> Task:
    if not isinstance(value, Mapping):
        _fail("task", "must be a table", value)
    assert isinstance(value, Mapping)
    kinds = tuple(TASK_KINDS)
    kind = _choice(
        _require(value, "kind", "task", f"one of {', '.join(kinds)}"), "task.kind", kinds
    )
    table = _table(value, "task", _TASK_KEYS[kind], where=f'for kind = "{kind}"')
    hold = table.get("hold", 0.0)
    if kind == "acceleration":
        what = "an array of inline tables { until = [s], xdd = [ax, ay] [m/s^2] }"
        items = _array(_require(table, "segments", "task", what), "task.segments", what)
        segments = []
        for i, item in enumerate(items):
            path = f"task.segments[{i}]"
            seg = _table(item, path, _SEGMENT_KEYS, "an inline table { until = ..., xdd = ... }")
            until = _require(seg, "until", path, "end time of the segment [s]")
            xdd = _require(seg, "xdd", path, "acceleration [ax, ay] [m/s^2]")
            segments.append((until, xdd))
        with _at("task"):
            return AccelerationProfile(segments=tuple(segments))
    if kind == "line":
        goal = _require(table, "goal", "task", "goal position [x, y] [m]")
        duration = _require(table, "duration", "task", "motion time [s]")
        with _at("task"):
            return LinePath(goal=goal, duration=duration, hold=hold)
    if kind == "waypoints":
        points = _require(table, "points", "task", "waypoints [[x, y], ...] [m]")
        durations = _require(table, "durations", "task", "one duration per segment [s]")
        with _at("task"):
            return WaypointPath(points=points, durations=durations, hold=hold)
    if kind == "spinup":
        what = "final joint rate(s) [deg/s]: one number (joint 1) or one per joint"
        rate = _require(table, "rate_deg_s", "task", what)
        if _is_number(rate):
            rates = (_real(rate, "task.rate_deg_s", unit="deg/s"),) + (0.0,) * (n - 1)
        else:
            rates = _joint_vector(rate, "task.rate_deg_s", n, "deg/s")
        duration = _require(table, "duration", "task", "spin-up time [s]")
        with _at("task"):
            return SpinUp(rate=_radians(rates), duration=duration, hold=hold)
    if kind == "table":
        if "file" in table:
            if "times" in table or "q_deg" in table:
                raise InvalidConfig(
                    "task: give either file or times and q_deg, not both",
                    field="task.file",
                    value=table["file"],
                )
            name = table["file"]
            if not isinstance(name, str) or not name:
                _fail("task.file", "must be the path of a CSV file", name)
            csv_path = Path(name)
            if not csv_path.is_absolute() and base is not None:
                csv_path = base / csv_path
            times, rows = _read_table_csv(csv_path, n)
        else:
            times = _require(table, "times", "task", "sample times [s] (or a CSV file)")
            rows = _array(
                _require(table, "q_deg", "task", "joint angles [deg], one row per time"),
                "task.q_deg",
                "an array of rows of joint angles [deg]",
            )
        q_rows = []
        for k, row in enumerate(rows):
            q_rows.append(_radians(_joint_vector(row, f"task.q_deg[{k}]", n, "deg")))
        with _at("task"):
            return JointTable(times=times, q=q_rows, hold=hold)
    q_goal = _require(table, "q_goal_deg", "task", f"goal joint angles [deg], {n} entries")
    q_goal = _joint_vector(q_goal, "task.q_goal_deg", n, "deg")
    duration = _require(table, "duration", "task", "motion time [s]")
    with _at("task"):
        return JointMotion(q_goal=_radians(q_goal), duration=duration, hold=hold)


def _read_strategy(value: object) -> StrategySpec:
    if not isinstance(value, Mapping):
        _fail("strategy", "must be a table", value)
    assert isinstance(value, Mapping)
    params = dict(value)
    name = params.pop("name", "pseudoinverse")
    with _at("strategy"):
        return StrategySpec(name=name, params=params)


#: Unit of each ``[limits]`` key and the factor to SI.
_LIMIT_UNITS: Mapping[str, tuple[str, float]] = {
    "q_min_deg": ("deg", math.pi / 180.0),
    "q_max_deg": ("deg", math.pi / 180.0),
    "qd_deg_s": ("deg/s", math.pi / 180.0),
    "qdd_deg_s2": ("deg/s^2", math.pi / 180.0),
    "tau_Nm": ("N m", 1.0),
}


def _read_limits(value: object, n: int) -> JointLimits:
    """The ``[limits]`` table: each key one number (every joint) or one per joint."""
    keys = tuple(LIMIT_KEYS.values())
    table = _table(value, "limits", keys)
    kwargs: dict[str, tuple[float, ...]] = {}
    for name, key in LIMIT_KEYS.items():
        if key not in table:
            continue
        unit, factor = _LIMIT_UNITS[key]
        raw = table[key]
        path = f"limits.{key}"
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            raw = [raw] * n
        v = _joint_vector(raw, path, n, unit)
        if name in ("qd", "qdd", "tau") and not all(x > 0 for x in v):
            _fail(path, f"entries must be > 0 [{unit}]", list(v))
        kwargs[name] = tuple(x * factor for x in v)
    try:
        return JointLimits(**kwargs)
    except InvalidConfig as error:
        key = LIMIT_KEYS.get(error.field or "", error.field or "")
        message = str(error)
        if error.field and message.startswith(error.field):
            message = key + message[len(error.field) :]
        raise InvalidConfig(f"limits.{message}", field=f"limits.{key}", value=error.value) from None


def _read_simulation(value: object) -> SimulationSpec:
    table = _table(value, "simulation", _SIMULATION_KEYS)
    if "qd_max_deg_s" in table:
        qd_max = _real(table.pop("qd_max_deg_s"), "simulation.qd_max_deg_s", gt=0, unit="deg/s")
        table["qd_max"] = math.radians(qd_max)
    with _at("simulation"):
        return SimulationSpec(**table)


def from_dict(d: Mapping[str, Any], *, source: str = "", text: str = "") -> Config:
    """Build a :class:`Config` from the dict of a parsed model file.

    Args:
        d: the file's tables (as returned by :func:`tomllib.loads`).
        source: where the dict came from, stored in ``Config.source``.
        text: the file text, stored in ``Config.text``.

    Returns:
        The validated configuration (SI units, radians).

    Raises:
        InvalidConfig: naming the field by its path in the file and the offending value.
    """
    if not isinstance(d, Mapping):
        raise InvalidConfig(f"a model must be a table, got {_typed(d)}", value=d)
    valid = ", ".join(f"[{t}]" for t in TOP_TABLES)
    for key, item in d.items():
        if key not in TOP_TABLES:
            match = difflib.get_close_matches(key, TOP_TABLES, n=1)
            hint = f" (did you mean [{match[0]}]?)" if match else ""
            raise InvalidConfig(
                f"[{key}] is not a valid top-level table{hint}; valid tables: {valid} "
                f"(got {key} = {_show(item)})",
                field=key,
                value=item,
            )
    if "arm" not in d:
        raise InvalidConfig(
            "arm is required: a model file needs an [arm] table and at least one [[arm.links]]",
            field="arm",
        )
    arm = _read_arm(d["arm"])
    n = arm.n_joints
    if "initial" not in d:
        raise InvalidConfig(
            f"initial is required: an [initial] table with q_deg ({n} joint angles [deg])",
            field="initial",
        )
    initial = _read_initial(d["initial"], n)
    base = Path(source).parent if source and not source.startswith("<") else None
    task = _read_task(d["task"], n, base) if "task" in d else None
    strategy = _read_strategy(d.get("strategy", {}))
    simulation = _read_simulation(d.get("simulation", {}))
    limits = _read_limits(d["limits"], n) if "limits" in d else JointLimits()
    return Config(
        arm=arm,
        initial=initial,
        task=task,
        strategy=strategy,
        simulation=simulation,
        limits=limits,
        source=source,
        text=text,
    )


def loads(text: str, source: str = "<string>") -> Config:
    """Parse model-file text.

    Args:
        text: TOML text.
        source: name used in error messages and stored in ``Config.source``; a name other
            than ``"<string>"`` is prefixed to the messages of validation errors.

    Raises:
        ConfigFileError: the text is not valid TOML (message with line and column).
        InvalidConfig: the model is invalid.
    """
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8-sig")  # a byte-order mark is not an error
        except UnicodeDecodeError as error:
            raise ConfigFileError(f"{source}: not UTF-8 text ({error})", value=source) from None
    if not isinstance(text, str):
        raise ConfigFileError(f"{source}: model text must be a string, got {_typed(text)}")
    text = text.removeprefix("\ufeff")
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ConfigFileError(f"{source}: TOML syntax error: {error}", value=source) from None
    try:
        return from_dict(d, source=source, text=text)
    except InvalidConfig as error:
        if source == "<string>":
            raise
        raise type(error)(f"{source}: {error}", field=error.field, value=error.value) from None


def packaged_config(name: str = "paper.toml") -> Path:
    """Path of a model file shipped with flexarm (``paper.toml``, ``five_joint.toml``)."""
    from importlib import resources

    return Path(str(resources.files("flexarm") / "data" / name))


def load(path: str | os.PathLike[str]) -> Config:
    """Read a model file.

    Args:
        path: path of the TOML model file.

    Raises:
        ConfigFileError: the file is missing, unreadable or not valid TOML.
        InvalidConfig: the model is invalid (message prefixed with the path).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ConfigFileError(f"model file not found: {p}", value=str(p)) from None
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigFileError(f"cannot read model file {p}: {reason}", value=str(p)) from None
    return loads(data, source=str(p))  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------------------------


def _deg(rad: float) -> float:
    """Degrees for the file: the shortest decimal ``x`` with ``math.radians(x) == rad``."""
    x = math.degrees(rad)
    for digits in range(1, 18):
        candidate = float(f"{x:.{digits}g}")
        if math.radians(candidate) == rad:
            return candidate
    lo = hi = x
    for _ in range(8):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        for candidate in (lo, hi):
            if math.radians(candidate) == rad:
                return candidate
    return x


def _thaw(value: object) -> object:
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_thaw(v) for v in value]
    return value


def _material_dict(material: Material) -> object:
    if MATERIALS.get(material.name) == material:
        return material.name
    out: dict[str, object] = {"E": material.E, "density": material.density}
    if material.name != "custom":
        out["name"] = material.name
    return out


def _link_dict(link: Link) -> dict[str, object]:
    out: dict[str, object] = {}
    if link.name:
        out["name"] = link.name
    out["length"] = link.length
    if link.material is not None:
        out["material"] = _material_dict(link.material)
    out["section"] = {"shape": link.section.shape, **link.section.dimensions}
    out["flexible"] = link.flexible
    out["modes"] = link.modes
    out["damping_ratio"] = link.damping_ratio
    out["mode_shape"] = link.mode_shape
    out["hub_mass"] = link.hub_mass
    out["hub_inertia"] = link.hub_inertia
    return out


def _task_dict(task: Task) -> dict[str, object]:
    out: dict[str, object] = {"kind": task.kind}
    if isinstance(task, AccelerationProfile):
        out["segments"] = [{"until": t, "xdd": list(a)} for t, a in task.segments]
    elif isinstance(task, LinePath):
        out.update(goal=list(task.goal), duration=task.motion_duration, hold=task.hold)
    elif isinstance(task, WaypointPath):
        out.update(
            points=[list(p) for p in task.points], durations=list(task.durations), hold=task.hold
        )
    elif isinstance(task, SpinUp):
        out.update(
            rate_deg_s=[_deg(v) for v in task.rate],
            duration=task.motion_duration,
            hold=task.hold,
        )
    elif isinstance(task, JointTable):
        out.update(
            times=list(task.times), q_deg=[[_deg(v) for v in row] for row in task.q], hold=task.hold
        )
    elif isinstance(task, JointMotion):
        out.update(
            q_goal_deg=[_deg(v) for v in task.q_goal],
            duration=task.motion_duration,
            hold=task.hold,
        )
    return out


def to_dict(config: Config) -> dict[str, Any]:
    """The model-file dict of a configuration (degrees for angles, every field explicit).

    ``from_dict(to_dict(c)) == c``.  Keys whose value is ``None`` (``simulation.t_end``) are
    omitted.
    """
    return {"arm": _arm_dict(config.arm), **_body_dict(config)}


def _arm_dict(arm: Arm) -> dict[str, Any]:
    """The ``[arm]`` table of :func:`to_dict`."""
    return {
        "name": arm.name,
        "stiffening": arm.stiffening,
        "truncation": arm.truncation,
        "gravity": list(arm.gravity),
        "payload": {"mass": arm.payload.mass, "inertia": arm.payload.inertia},
        "links": [_link_dict(link) for link in arm.links],
    }


def _body_dict(config: Config) -> dict[str, Any]:
    """The tables of :func:`to_dict` after ``[arm]`` (initial, task, strategy, simulation...)."""
    sim = config.simulation
    out: dict[str, Any] = {
        "initial": {
            "q_deg": [_deg(v) for v in config.initial.q],
            "qd_deg_s": [_deg(v) for v in config.initial.qd or ()],
            **(
                {"deflection": config.initial.deflection}
                if config.initial.deflection != "undeformed"
                else {}
            ),
        },
    }
    if config.task is not None:
        out["task"] = _task_dict(config.task)
    params = _thaw(config.strategy.params)
    assert isinstance(params, dict)
    out["strategy"] = {"name": config.strategy.name, **params}
    simulation: dict[str, Any] = {"dt": sim.dt}
    if sim.t_end is not None:
        simulation["t_end"] = sim.t_end
    simulation.update(
        scheme=sim.scheme,
        qd_max_deg_s=_deg(sim.qd_max),
        feedback=list(sim.feedback),
        rtol=sim.rtol,
        atol=sim.atol,
    )
    out["simulation"] = simulation
    limits: dict[str, Any] = {}
    for name, key in LIMIT_KEYS.items():
        lv = getattr(config.limits, name)
        if lv is not None:
            factor = _LIMIT_UNITS[key][1]
            limits[key] = [float(f"{x / factor:.15g}") for x in lv]
    if limits:
        out["limits"] = limits
    return out


def _plain(value: object) -> object:
    """Tuples, read-only mappings and numpy values as the plain types tomli_w writes."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return _plain(value.tolist())
    return value


def dumps(config: Config | Mapping[str, Any]) -> str:
    """Write a configuration (or a model-file dict) as TOML text (with ``tomli_w``).

    ``loads(dumps(c)) == c``.

    Args:
        config: a :class:`Config`, or a dict as returned by :func:`to_dict` /
            :func:`apply_overrides`.

    Returns:
        TOML text.

    Raises:
        InvalidConfig: for a value TOML cannot hold (``None``, an object).
    """
    cached = isinstance(config, Config) and _hashable(config.arm)
    d = {} if cached else to_dict(config) if isinstance(config, Config) else config
    if not isinstance(d, Mapping):
        raise InvalidConfig(f"dumps needs a Config or a table, got {_typed(d)}", value=d)
    try:
        if cached:
            assert isinstance(config, Config)
            # the [arm] table, most of the text, is written once per arm: runs set up from
            # code (a sweep, a batch) store their model file without rewriting the same arm
            body = _arm_toml(config.arm) + "\n" + tomli_w.dumps(_plain(_body_dict(config)))  # type: ignore[arg-type]
        else:
            body = tomli_w.dumps(_plain(d))  # type: ignore[arg-type]
    except TypeError as exc:
        raise InvalidConfig(
            f"the model cannot be written to TOML: {exc}", value=config if cached else d
        ) from None
    return "# flexarm model file (written by flexarm.config.dumps)\n\n" + body


@functools.lru_cache(maxsize=32)
def _arm_toml(arm: Arm) -> str:
    """The ``[arm]`` table as TOML (what ``tomli_w`` writes first for :func:`to_dict`)."""
    return tomli_w.dumps(_plain({"arm": _arm_dict(arm)}))  # type: ignore[arg-type]


def _hashable(value: object) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


# --------------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------------

_PATH = re.compile(r"[A-Za-z0-9_-]+(\[\d+\])*(\.[A-Za-z0-9_-]+(\[\d+\])*)*")


def _parse_path(path: str, override: str) -> list[str | int]:
    if not _PATH.fullmatch(path):
        raise InvalidConfig(
            f"override {override!r}: {path!r} is not a dotted path such as "
            "simulation.dt or arm.links[2].modes",
            field=path,
            value=override,
        )
    steps: list[str | int] = []
    for part in path.split("."):
        name = re.match(r"[A-Za-z0-9_-]+", part).group()  # type: ignore[union-attr]
        steps.append(name)
        steps.extend(int(i) for i in re.findall(r"\[(\d+)\]", part[len(name) :]))
    return steps


def _show_path(steps: Sequence[str | int]) -> str:
    out = ""
    for step in steps:
        out = _join(out, f"[{step}]" if isinstance(step, int) else step)
    return out


def _parse_value(text: str) -> object:
    """A TOML value (``5e-4``, ``[70, -140]``, ``"x"``, ``true``), else the plain string."""
    try:
        parsed = tomllib.loads(f"v = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["v"] if list(parsed) == ["v"] else text


def unset_keys(d: Mapping[str, Any], keys: Sequence[str]) -> dict[str, Any]:
    """Remove keys (dotted paths) from a model-file dict.

    The file's defaults then apply, or a table can be replaced whole
    (``--unset task.segments --set task.kind=line --set task.goal=[1,1] ...``); e.g.
    ``task.segments``, ``arm.links[2].hub_mass``.

    Args:
        d: a model-file dict (not modified).
        keys: the paths to remove.

    Returns:
        A new dict (deep copy) without them.

    Raises:
        InvalidConfig: a path that does not exist (naming it and what is there).
    """
    out: dict[str, Any] = copy.deepcopy(dict(d))
    for key in [keys] if isinstance(keys, str) else keys:
        steps = _parse_path(key.strip(), key)
        node: Any = out
        for j, step in enumerate(steps[:-1]):
            here = _show_path(steps[: j + 1])
            ok = (isinstance(step, str) and isinstance(node, dict) and step in node) or (
                isinstance(step, int) and isinstance(node, list) and step < len(node)
            )
            if not ok:
                raise InvalidConfig(
                    f"--unset {key!r}: {here} does not exist", field=here, value=key
                )
            node = node[step]
        last = steps[-1]
        if not isinstance(last, str) or not isinstance(node, dict) or last not in node:
            valid = ", ".join(sorted(node)) if isinstance(node, dict) else "(not a table)"
            raise InvalidConfig(
                f"--unset {key!r}: no such key; the table holds: {valid}", field=key, value=key
            )
        del node[last]
    return out


def apply_overrides(d: Mapping[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Apply ``dotted.path=value`` overrides to a model-file dict.

    Examples: ``simulation.dt=5e-4``, ``strategy.xi_c=0.5``, ``arm.links[2].modes=3``,
    ``initial.q_deg=[70,-140,50]``, ``strategy.name=vibration``.  The value is parsed as a
    TOML value, falling back to the plain string.  Missing tables are created; whether a key
    is valid is checked when the dict is turned into a Config (:func:`from_dict`), which names
    the unknown path.

    Args:
        d: a model-file dict (not modified).
        overrides: the overrides, applied in order.

    Returns:
        A new dict (deep copy) with the overrides applied.

    Raises:
        InvalidConfig: malformed override, an index out of range, or a path through a value
            that is not a table/array.
    """
    out: dict[str, Any] = copy.deepcopy(dict(d))
    if isinstance(overrides, str):
        overrides = [overrides]
    for override in overrides:
        if not isinstance(override, str) or "=" not in override:
            raise InvalidConfig(
                f"override {override!r} must have the form dotted.path=value", value=override
            )
        path, raw = (part.strip() for part in override.split("=", 1))
        steps = _parse_path(path, override)
        value = _parse_value(raw)
        node: Any = out
        for j, step in enumerate(steps):
            here = _show_path(steps[: j + 1])
            last = j == len(steps) - 1
            if isinstance(step, str):
                if not isinstance(node, dict):
                    parent = _show_path(steps[:j])
                    raise InvalidConfig(
                        f"override {override!r}: {parent} is not a table, got {_show(node)}",
                        field=here,
                        value=override,
                    )
                if last:
                    node[step] = value
                elif step not in node:
                    if isinstance(steps[j + 1], int):
                        raise InvalidConfig(
                            f"override {override!r}: {here} does not exist, cannot index it",
                            field=here,
                            value=override,
                        )
                    node[step] = {}
                    node = node[step]
                else:
                    node = node[step]
            else:
                parent = _show_path(steps[:j])
                if not isinstance(node, list):
                    raise InvalidConfig(
                        f"override {override!r}: {parent} is not an array, got {_show(node)}",
                        field=here,
                        value=override,
                    )
                if step >= len(node):
                    raise InvalidConfig(
                        f"override {override!r}: {here} is out of range, {parent} has "
                        f"{len(node)} entries",
                        field=here,
                        value=override,
                    )
                if last:
                    node[step] = value
                else:
                    node = node[step]
    return out

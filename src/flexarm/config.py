"""Model files: TOML text <-> :class:`~flexarm.spec.Config`.

The file layout is documented in ``docs/model-file.md`` (its key tables written by
:func:`schema_markdown`); ``examples/paper.toml`` is the source paper's arm.  The reader and
the writer are generic over the specs' field metadata (:class:`flexarm.spec.Key`): a table's
keys, units, defaults, required keys and degree conversions are stated once, on its spec.
Angles are degrees in the file (keys ending in ``_deg`` / ``_deg_s`` / ``_deg_s2``) and
radians in the specs.  Every error is an :class:`~flexarm.exceptions.InvalidConfig` naming the
field by its full path in the file (``arm.links[2].section.width``) and the offending value;
unknown keys are errors listing the valid keys and suggesting the closest one.

The functions: :func:`load` (a file), :func:`loads` (text), :func:`from_dict` (a parsed file),
:func:`to_dict` and :func:`dumps` (a Config as a dict or TOML text), :func:`apply_overrides`
and :func:`unset_keys` (``--set`` and ``--unset``), :func:`schema_markdown` (the docs' tables).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import is_dataclass
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import tomli_w

from flexarm._validate import (
    at,
    check_bool,
    check_choice,
    check_int,
    check_real,
    check_str,
    check_table,
    check_vector,
    fail,
    is_number,
    join,
    require,
    show,
    suggest,
    typed,
)
from flexarm.exceptions import ConfigFileError, InvalidConfig
from flexarm.spec import (
    MATERIALS,
    TASK_KINDS,
    AccelerationProfile,
    Arm,
    Config,
    InitialState,
    JointLimits,
    JointTable,
    Key,
    Link,
    Material,
    Payload,
    Section,
    SimulationSpec,
    SplinePath,
    StrategySpec,
    Task,
    schema,
)

__all__ = [
    "TOP_TABLES",
    "apply_overrides",
    "unset_keys",
    "dumps",
    "from_dict",
    "load",
    "loads",
    "named",
    "packaged_config",
    "parse_toml",
    "read_model_file",
    "file_text",
    "schema_markdown",
    "to_dict",
]


_ORDER = {"name": 0, "duration": 2, "hold": 3}
_T = TypeVar("_T")


def _file_keys(cls: type) -> tuple[Key, ...]:
    """The keys of the file table of the spec class ``cls`` (``name`` first, ``hold`` last)."""
    return tuple(sorted((k for k in schema(cls) if k.file), key=lambda k: _ORDER.get(k.key, 1)))


#: Valid top-level tables of a model file.
TOP_TABLES: tuple[str, ...] = tuple(k.key for k in _file_keys(Config))


# --------------------------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------------------------


def _read(
    cls: type,
    value: object,
    path: str,
    n: int,
    *,
    head: tuple[str, ...] = (),
    where: str = "here",
    what: str = "a table",
    base: Path | None = None,
) -> Any:
    """The spec ``cls`` from its table at ``path`` (``n``: the arm's joints).

    ``head``: keys the caller reads (a task's ``kind``); a key ``"*"`` takes all other keys.
    """
    keys = _file_keys(cls)
    rest = next((k for k in keys if k.key == "*"), None)
    valid = None if rest else (*head, *(k.key for k in keys))
    table = check_table(value, path, valid, what, where)
    if cls is JointTable:
        table = _table_file(table, n, base)
    elif cls is SplinePath:
        table = _path_file(table, base)
    kwargs: dict[str, Any] = {}
    for k in keys:
        if k is rest:
            kwargs[k.name] = {x: v for x, v in table.items() if x not in {j.key for j in keys}}
        elif k.key in table:
            kwargs[k.name] = _read_value(cls, k, table[k.key], join(path, k.key), n)
        elif k.required:
            require(table, k.key, path, k.needs)
    if "start" in table and cls is SplinePath:  # a file's first row (not a key of the file)
        kwargs["start"] = tuple(table["start"])
    with at(path, {k.label: k.key for k in keys}):
        return cls(**kwargs)


def _read_value(cls: type, k: Key, raw: object, path: str, n: int) -> Any:
    """One key's value: a sub-table read, or a value in file units checked and converted."""
    hook = _READERS.get((cls, k.name))
    if hook is not None:
        return hook(k, raw, path, n)
    if k.table is not None:
        return _read(k.table, raw, path, n, what=f"an {k.type}" if k.type else "a table")
    if k.scalar and is_number(raw):
        raw = [raw] * n if k.scalar == "every" else [raw] + [0.0] * (n - 1)
    if not (k.degrees or k.per_joint):
        return raw  # checked by the spec, its errors prefixed with the path
    assert k.check is not None
    per_joint = {"n": n, "what": f"one per joint of the {n}-joint arm"} if k.per_joint else {}
    value = k.check(raw, path, unit=k.file_unit, **per_joint)
    return _radians(value) if k.degrees else value


def _radians(value: Any) -> Any:
    return tuple(map(_radians, value)) if isinstance(value, tuple) else math.radians(value)


def _array(value: object, path: str, what: str) -> list[Any]:
    if not isinstance(value, (list, tuple)):
        raise InvalidConfig(f"{path} must be {what}, got {typed(value)}", field=path, value=value)
    return list(value)


def _read_links(k: Key, raw: object, path: str, n: int) -> tuple[Link, ...]:
    items = _array(raw, path, "an array of tables ([[arm.links]])")
    if not items:
        fail(path, "must contain at least one link ([[arm.links]] table)", items)
    return tuple(_read(Link, item, f"{path}[{i}]", n) for i, item in enumerate(items))


def _read_material(k: Key, raw: object, path: str, n: int) -> Material | None:
    """A registry name or an inline table."""
    if raw is None or isinstance(raw, Mapping):
        return None if raw is None else _read(Material, raw, path, n)
    with at(path.removesuffix(".material")):
        return Material.named(raw)  # type: ignore[arg-type]  # it names what is expected


def _read_segments(k: Key, raw: object, path: str, n: int) -> tuple[tuple[Any, Any], ...]:
    """The ``{ until, xdd }`` inline tables of an acceleration task, as pairs."""
    segments = []
    for i, item in enumerate(_array(raw, path, k.need)):
        at_i = f"{path}[{i}]"
        seg = check_table(
            item, at_i, ("until", "xdd"), "an inline table { until = ..., xdd = ... }"
        )
        until = require(seg, "until", at_i, "end time of the segment [s]")
        segments.append((until, require(seg, "xdd", at_i, "acceleration [ax, ay] [m/s^2]")))
    return tuple(segments)


def _read_rows(k: Key, raw: object, path: str, n: int) -> list[tuple[float, ...]]:
    """The rows of joint angles of a ``table`` task, one entry per joint each."""
    rows = _array(raw, path, "an array of rows of joint angles [deg]")
    what = f"one per joint of the {n}-joint arm"
    return [
        _radians(check_vector(row, f"{path}[{i}]", n, unit=k.file_unit, what=what))
        for i, row in enumerate(rows)
    ]


#: The readers of the keys that are not a value or a sub-table: ``(spec, field) -> reader``.
_READERS: Mapping[tuple[type, str], Callable[[Key, Any, str, int], Any]] = {
    (Arm, "links"): _read_links,
    (Link, "material"): _read_material,
    (AccelerationProfile, "segments"): _read_segments,
    (JointTable, "q"): _read_rows,
}

#: The ``file`` key of a ``table`` task, read into ``times`` and ``q_deg`` (for the docs).
_FILE = Key(
    "file",
    doc="a CSV file (relative to the model file): a header line, then "
    "`t [s], q1 .. qn [deg]` per line",
    check=check_str,
    shown="-",
)


def _task_file(table: dict[str, Any], base: Path | None, keys: tuple[str, str]) -> Path | None:
    """The CSV path of a task's ``file`` key (popped), relative to the model file, or None.

    ``keys`` are the two keys the file stands for; giving them too is an error.
    """
    if "file" not in table:
        return None
    if keys[0] in table or keys[1] in table:
        raise InvalidConfig(
            f"task: give either file or {keys[0]} and {keys[1]}, not both",
            field="task.file",
            value=table["file"],
        )
    name = table.pop("file")
    if not isinstance(name, str) or not name:
        fail("task.file", "must be the path of a CSV file", name)
    csv_path = Path(name)
    if not csv_path.is_absolute() and base is not None:
        csv_path = base / csv_path
    return csv_path


def _table_file(table: dict[str, Any], n: int, base: Path | None) -> dict[str, Any]:
    """A ``table`` task's ``file`` read into its ``times`` and ``q_deg``."""
    csv_path = _task_file(table, base, ("times", "q_deg"))
    if csv_path is not None:
        table["times"], table["q_deg"] = _read_table_csv(csv_path, n)
    return table


#: The ``file`` key of a ``spline`` task, read into ``times`` and ``points`` (for the docs).
_PATH_FILE = Key(
    "file",
    doc="a CSV file (relative to the model file): a header line, then `t [s], x [m], y [m]` "
    "per line, the first at `t = 0` the start position",
    check=check_str,
    shown="-",
)


def _path_file(table: dict[str, Any], base: Path | None) -> dict[str, Any]:
    """A ``spline`` task's ``file`` read into its ``times``, ``points`` (and start)."""
    csv_path = _task_file(table, base, ("times", "points"))
    if csv_path is None:
        return table
    times, rows = _read_table_csv(csv_path, 2, "x [m], y [m]")
    if len(times) < 2 or times[0] != 0.0:
        fail("task.file", "must start at t = 0 (the start position) and have 2 rows or more",
             str(csv_path))  # fmt: skip
    table["times"], table["points"] = times[1:], rows[1:]
    return {**table, "start": rows[0]}


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _read_table_csv(path: Path, n: int, columns: str = "") -> tuple[list[float], list[list[float]]]:
    """The rows of a table CSV: a header, then ``t [s]`` and ``n`` values per line.

    ``columns`` names the values for the messages (default: one angle [deg] per joint).
    """
    import csv

    def refuse(reason: str) -> NoReturn:
        raise InvalidConfig(f"task.file: {reason}", field="task.file", value=str(path)) from None

    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            rows = [r for r in csv.reader(handle) if r and any(c.strip() for c in r)]
    except OSError as error:
        refuse(f"cannot read {path}: {error.strerror or str(error)}")
    times: list[float] = []
    q: list[list[float]] = []
    for k, row in enumerate(rows[1:], start=2):
        if len(row) != n + 1:
            refuse(
                f"{path} line {k} must have {n + 1} columns (t [s], then "
                + (columns or f"one angle [deg] per joint of the {n}-joint arm")
                + f"), got {len(row)}"
            )
        try:
            values = [float(c) for c in row]
        except ValueError:
            col = next(j for j, c in enumerate(row, start=1) if not _is_float(c))
            refuse(f"{path} line {k}, column {col}: not a number")
        times.append(values[0])
        q.append(values[1:])
    return times, q


def _read_task(value: object, n: int, base: Path | None = None) -> Task:
    if not isinstance(value, Mapping):
        fail("task", "must be a table", value)
    kinds = tuple(TASK_KINDS)
    kind = check_choice(
        require(value, "kind", "task", f"one of {', '.join(kinds)}"), "task.kind", kinds
    )
    cls = TASK_KINDS[kind]
    head = ("kind", "file") if cls in (JointTable, SplinePath) else ("kind",)
    task: Task = _read(cls, value, "task", n, head=head, where=f'for kind = "{kind}"', base=base)
    return task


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
        raise InvalidConfig(f"a model must be a table, got {typed(d)}", value=d)
    arm = d.get("arm")
    if isinstance(arm, Mapping) and "urdf" in arm and "links" not in arm:
        raise InvalidConfig(
            "a spatial model file (its [arm] names a URDF, "
            f"{show(arm['urdf'])}): run it with flexarm spatial-run FILE "
            "(flexarm.spatial.spec.load reads it)",
            field="arm.urdf",
            value=arm["urdf"],
        )
    valid = ", ".join(f"[{t}]" for t in TOP_TABLES)
    for key, item in d.items():
        if key not in TOP_TABLES:
            hint = suggest(key, TOP_TABLES, "[{}]")
            raise InvalidConfig(
                f"[{key}] is not a valid top-level table{hint}; valid tables: {valid} "
                f"(got {key} = {show(item)})",
                field=key,
                value=item,
            )
    if "arm" not in d:
        raise InvalidConfig(
            "arm is required: a model file needs an [arm] table and at least one [[arm.links]]",
            field="arm",
        )
    tables: dict[str, Any] = {"arm": _read(Arm, d["arm"], "arm", 0)}
    n = tables["arm"].n_joints
    if "initial" not in d:
        raise InvalidConfig(
            f"initial is required: an [initial] table with q_deg ({n} joint angles [deg])",
            field="initial",
        )
    base = Path(source).parent if source and not source.startswith("<") else None
    for k in _file_keys(Config)[1:]:
        if k.key in d:
            value = d[k.key]
            table = k.table
            tables[k.name] = _read(table, value, k.key, n) if table else _read_task(value, n, base)
    return Config(**tables, source=source, text=text)


def file_text(config: Config) -> str:
    """The model file's text if it still describes ``config``, else ``""``.

    ``Config.text`` is the file a config was loaded from; a config derived from it (a
    ``--set`` override, a swapped strategy, :func:`dataclasses.replace`) keeps that text, which
    then no longer describes it.  A result stores this text (or, when it is ``""``, the
    :func:`dumps` of the config), so that what it stores is the model that ran.
    """
    text = config.text
    if not text:
        return ""
    try:
        parsed = _parsed(text)
    except (InvalidConfig, ConfigFileError):
        return ""
    return text if parsed == config else ""


@functools.lru_cache(maxsize=16)
def _parsed(text: str) -> Config:
    return loads(text)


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
    d, text = parse_toml(text, source)
    return named(source, lambda: from_dict(d, source=source, text=text))


def parse_toml(text: str | bytes, source: str) -> tuple[dict[str, Any], str]:
    """A model file's tables and its text (decoded, without a byte-order mark).

    The planar and the spatial model files' reader (:func:`loads`,
    :func:`flexarm.spatial.spec.loads`).

    Raises:
        ConfigFileError: not UTF-8 text, or not valid TOML (message with line and column).
    """
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8-sig")  # a byte-order mark is not an error
        except UnicodeDecodeError as error:
            raise ConfigFileError(f"{source}: not UTF-8 text ({error})", value=source) from None
    if not isinstance(text, str):
        raise ConfigFileError(f"{source}: model text must be a string, got {typed(text)}")
    text = text.removeprefix("\ufeff")
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as error:
        raise ConfigFileError(f"{source}: TOML syntax error: {error}", value=source) from None


def named(source: str, build: Callable[[], _T]) -> _T:
    """``build()``, its :class:`InvalidConfig` prefixed with ``source`` (not ``"<string>"``)."""
    try:
        return build()
    except InvalidConfig as error:
        if source == "<string>":
            raise
        raise type(error)(f"{source}: {error}", field=error.field, value=error.value) from None


def read_model_file(path: str | os.PathLike[str]) -> bytes:
    """A model file's bytes (ConfigFileError: missing or unreadable), for :func:`loads`."""
    p = Path(path)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise ConfigFileError(f"model file not found: {p}", value=str(p)) from None
    except OSError as error:
        reason = error.strerror or str(error)
        raise ConfigFileError(f"cannot read model file {p}: {reason}", value=str(p)) from None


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
    return loads(read_model_file(path), source=str(Path(path)))  # type: ignore[arg-type]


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


def _dict(spec: object) -> dict[str, Any]:
    """A spec's table in file units (a task's ``kind`` first): None and sparse defaults left out."""
    out: dict[str, Any] = {"kind": spec.kind} if hasattr(type(spec), "kind") else {}  # type: ignore[attr-defined]
    for k in _file_keys(type(spec)):
        value = getattr(spec, k.name)
        if value is None or (k.sparse and value == k.default):
            continue
        writer = _WRITERS.get((type(spec), k.name))
        if writer is not None:
            out[k.key] = writer(value)
        elif k.key == "*":
            out.update(_plain(value))  # type: ignore[call-overload]
        else:
            out[k.key] = _file_value(value, k.degrees)
    return out


def _file_value(value: object, degrees: bool) -> Any:
    if is_dataclass(value):
        return _dict(value)
    if isinstance(value, (list, tuple)):
        return [_file_value(v, degrees) for v in value]
    return _deg(value) if degrees else value  # type: ignore[arg-type]


def _material_value(material: Material) -> object:
    """A registry material by its name, another one as its inline table."""
    return material.name if MATERIALS.get(material.name) == material else _dict(material)


#: The writers of the keys that are not a value or a sub-table: ``(spec, field) -> writer``.
_WRITERS: Mapping[tuple[type, str], Callable[[Any], object]] = {
    (Link, "material"): _material_value,
    (AccelerationProfile, "segments"): lambda s: [{"until": t, "xdd": list(a)} for t, a in s],
}


def to_dict(config: Config) -> dict[str, Any]:
    """The model-file dict of a configuration (degrees for angles, every field explicit).

    ``from_dict(to_dict(c)) == c``.  Left out: keys whose value is ``None``
    (``simulation.t_end``), empty tables (no ``[limits]``) and the ``sparse`` keys at their
    default (a link's empty name, ``initial.deflection = "undeformed"``).
    """
    return {"arm": _dict(config.arm), **_body_dict(config)}


def _body_dict(config: Config) -> dict[str, Any]:
    """The tables of :func:`to_dict` after ``[arm]`` (initial, task, strategy, simulation...)."""
    values = ((k.key, getattr(config, k.name)) for k in _file_keys(Config)[1:])
    return {key: table for key, value in values if value is not None and (table := _dict(value))}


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
        raise InvalidConfig(f"dumps needs a Config or a table, got {typed(d)}", value=d)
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
    return tomli_w.dumps(_plain({"arm": _dict(arm)}))  # type: ignore[arg-type]


def _hashable(value: object) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


#: The type of a value that each check accepts, for the docs (any other: a string).
_TYPES: Mapping[object, str] = {check_real: "number", check_int: "integer", check_bool: "bool"}


def _toml(value: object) -> str:
    """A value as TOML text, on one line."""
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return json.dumps(value) if isinstance(value, (bool, str)) else repr(value)


def _doc_row(k: Key) -> tuple[str, ...]:
    func = getattr(k.check, "func", k.check)
    if k.type or k.table:
        kind = k.type or "table"
    elif func is check_vector:
        pair = getattr(k.check, "keywords", {}).get("n") == 2
        kind = "[number, number]" if pair else "array of numbers"
        kind = "number or array of numbers" if k.scalar else kind
    else:
        kind = _TYPES.get(func, "string")
    if k.key == "*":
        return ("any other key", kind, "", "", k.doc)
    if k.shown or k.required:
        default = k.shown or "required"
    else:
        default = "-" if k.default is None else f"`{_toml(_file_value(k.default, k.degrees))}`"
    return (f"`{k.key}`", kind, k.file_unit, default, k.meaning)


def key_unit(path: str) -> str | None:
    """The file unit of a dotted model-file key (``simulation.dt`` -> ``s``), or None.

    The key's last name is looked up in the specs' schemas (a strategy parameter has none).
    """
    import re as _re

    name = _re.sub(r"\[\d+\]", "", path.rsplit(".", 1)[-1])
    specs = (Arm, Payload, Link, Material, Section, InitialState, *TASK_KINDS.values())
    for cls in (*specs, SimulationSpec, JointLimits):
        for k in _file_keys(cls):
            if k.key == name:
                return k.file_unit or None
    return None


def schema_markdown() -> str:
    """The key tables of docs/model-file.md, in its order, from the specs' keys (``Key``)."""
    top = ["| table | required | content |", "|---|---|---|"]
    top += [
        f"| `[{k.key}]` | {'yes' if k.required else 'no'} | {k.doc} |" for k in _file_keys(Config)
    ]
    out = ["\n".join(top)]
    specs = (Arm, Payload, Link, Material, Section, InitialState, *TASK_KINDS.values())
    for cls in (*specs, StrategySpec, SimulationSpec, JointLimits):
        rows = [_doc_row(k) for k in _file_keys(cls)]
        if cls is JointTable:
            rows.insert(0, _doc_row(_FILE))
        elif cls is SplinePath:
            rows.insert(0, _doc_row(_PATH_FILE))
        lines = ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
        lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
        out.append("\n".join(lines))
    return "\n\n".join(out) + "\n"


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
        out = join(out, f"[{step}]" if isinstance(step, int) else step)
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


def value_at(d: Mapping[str, Any], path: str) -> Any:
    """The value at a dotted path of a model-file dict (``arm.links[2].material.E``).

    Raises:
        InvalidConfig: a path that does not exist (naming the first missing step and what is
            there).
    """
    steps = _parse_path(path.strip(), path)
    node: Any = d
    for j, step in enumerate(steps):
        here = _show_path(steps[: j + 1])
        if isinstance(step, str) and isinstance(node, dict) and step in node:
            node = node[step]
        elif isinstance(step, int) and isinstance(node, list) and step < len(node):
            node = node[step]
        else:
            there = (
                f"the table holds: {', '.join(sorted(node))}"
                if isinstance(node, dict)
                else f"{_show_path(steps[:j]) or 'it'} is {show(node)}"
            )
            raise InvalidConfig(f"{path}: {here} does not exist; {there}", field=here, value=path)
    return node


def _refuse(override: str, here: str, reason: str) -> NoReturn:
    raise InvalidConfig(f"override {override!r}: {reason}", field=here, value=override)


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
            here, parent = _show_path(steps[: j + 1]), _show_path(steps[:j])
            if isinstance(step, str) and not isinstance(node, dict):
                _refuse(override, here, f"{parent} is not a table, got {show(node)}")
            if isinstance(step, int) and not isinstance(node, list):
                _refuse(override, here, f"{parent} is not an array, got {show(node)}")
            if isinstance(step, int) and step >= len(node):
                _refuse(override, here, f"{here} is out of range, {parent} has {len(node)} entries")
            if j == len(steps) - 1:
                node[step] = value
            elif isinstance(step, str) and step not in node:
                if isinstance(steps[j + 1], int):
                    _refuse(override, here, f"{here} does not exist, cannot index it")
                node = node.setdefault(step, {})
            else:
                node = node[step]
    return out

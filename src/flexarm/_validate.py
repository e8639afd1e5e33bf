"""The one validation toolkit: checks of plain values and their error messages.

Every message reads ``<field path> must be <what> [unit], got <value>``, and an unknown name or
key suggests the closest valid one (``did you mean "length"?``).  The checks (``check_real``,
``check_int``, ``check_bool``, ``check_str``, ``check_choice``, ``check_instance``,
``check_vector``, ``check_table``, ``require``, ``unknown_key``, ``check_positive``) return the
value normalised or raise :class:`~flexarm.exceptions.InvalidConfig` with ``field`` and
``value`` set; :func:`prefixed` and :func:`at` re-root an error's field (``length`` raised by a
link is ``arm.links[2].length`` in a model file).  Used by :mod:`flexarm.spec`,
:mod:`flexarm.config` and the strategies; imports nothing from flexarm but its exceptions.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import numbers
import re
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any, NoReturn

from flexarm.exceptions import ConfigFileError, InvalidConfig


def show(value: object) -> str:
    """A value for an error message, TOML-like (a ``shown_as_table`` dataclass as a table)."""
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, bool):
        return repr(value)
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, Mapping):
        inner = ", ".join(f"{k} = {show(v)}" for k, v in value.items())
        return "{ " + inner + " }" if inner else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if dataclasses.is_dataclass(value) and getattr(value, "shown_as_table", False):
        return show({f.name: getattr(value, f.name) for f in dataclasses.fields(value)})
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return show(value.tolist())
    return repr(value)


def typed(value: object) -> str:
    """:func:`show` plus the Python type name, for type errors."""
    return f"{show(value)} ({type(value).__name__})"


def fail(field: str, reason: str, value: object = None, *, show_value: bool = True) -> NoReturn:
    """Raise :class:`InvalidConfig` with the message ``"<field> <reason>, got <value>"``."""
    message = f"{field} {reason}"
    if show_value:
        message += f", got {show(value)}"
    raise InvalidConfig(message, field=field, value=value)


def _fail_typed(field: str, reason: str, value: object) -> NoReturn:
    raise InvalidConfig(f"{field} {reason}, got {typed(value)}", field=field, value=value)


def is_number(value: object) -> bool:
    """True for a real number; booleans are not numbers."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def bounds(
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> str:
    """The bounds of a number as text: ``" > 0"``, ``" in (0, 1000]"`` (``""``: none)."""
    lo = f"{gt:g}" if gt is not None else (f"{ge:g}" if ge is not None else None)
    hi = f"{lt:g}" if lt is not None else (f"{le:g}" if le is not None else None)
    if lo is not None and hi is not None:
        left = "(" if gt is not None else "["
        right = ")" if lt is not None else "]"
        return f" in {left}{lo}, {hi}{right}"
    if lo is not None:
        return f" {'>' if gt is not None else '>='} {lo}"
    if hi is not None:
        return f" {'<' if lt is not None else '<='} {hi}"
    return ""


def check_real(
    value: object,
    field: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    unit: str = "",
) -> float:
    """``float(value)`` if it is a finite number within the bounds, else InvalidConfig.

    ``gt`` / ``ge`` / ``lt`` / ``le`` are optional strict and inclusive bounds, ``unit`` the
    unit shown in the message (``"m"``).  Booleans are not numbers; integers are.
    """
    if is_number(value):
        x = float(value)  # type: ignore[arg-type]
        ok = math.isfinite(x)
        ok = ok and (gt is None or x > gt) and (ge is None or x >= ge)
        ok = ok and (lt is None or x < lt) and (le is None or x <= le)
        if ok:  # the common case: no message is formatted (a model file checks ~70 numbers)
            return x
    unit_text = f" [{unit}]" if unit else ""
    reason = f"must be a finite number{bounds(gt, ge, lt, le)}{unit_text}"
    if not is_number(value):
        _fail_typed(field, reason, value)
    fail(field, reason, float(value))  # type: ignore[arg-type]


def check_int(value: object, field: str, *, ge: int | None = None) -> int:
    """Check that ``value`` is an integer (not a bool, not a float) ``>= ge``; return it."""
    reason = "must be an integer" + (f" >= {ge}" if ge is not None else "")
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        _fail_typed(field, reason, value)
    n = int(value)
    if ge is not None and n < ge:
        fail(field, reason, n)
    return n


def check_bool(value: object, field: str) -> bool:
    """Check that ``value`` is a boolean (``true`` / ``false``); numbers are rejected."""
    if not isinstance(value, bool):
        _fail_typed(field, "must be a boolean (true or false)", value)
    return value


def check_str(value: object, field: str, *, nonempty: bool = False) -> str:
    """Check that ``value`` is a string (non-empty if asked); return it."""
    if not isinstance(value, str):
        _fail_typed(field, "must be a string", value)
    if nonempty and not value.strip():
        fail(field, "must be a non-empty string", value)
    return value


def suggest(word: str, choices: Iterable[str], form: str = '"{}"') -> str:
    """Return ``' (did you mean "x"?)'`` for the closest choice, or ``''``.

    ``form`` shows the choice: ``'"{}"'`` (the default), ``"{!r}"`` or ``"[{}]"`` (a table).
    """
    match = difflib.get_close_matches(word, list(choices), n=1)
    return f" (did you mean {form.format(match[0])}?)" if match else ""


def check_choice(value: object, field: str, choices: Sequence[str]) -> str:
    """Check that ``value`` is one of the strings ``choices``; suggest the closest one."""
    if not isinstance(value, str) or value not in choices:
        listed = ", ".join(f'"{c}"' for c in choices)
        hint = suggest(value, choices) if isinstance(value, str) else ""
        raise InvalidConfig(
            f"{field} must be one of {listed}, got {show(value)}{hint}", field=field, value=value
        )
    return value


def check_instance(value: object, field: str, cls: type | tuple[type, ...], what: str) -> Any:
    """Check that ``value`` is an instance of ``cls`` (described as ``what``); return it."""
    if not isinstance(value, cls):
        _fail_typed(field, f"must be {what}", value)
    return value


def as_list(value: object) -> list[Any] | None:
    """Return ``value`` as a list if it is an array-like (list, tuple, ndarray), else ``None``."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if hasattr(value, "tolist") and hasattr(value, "shape"):
        out = value.tolist()
        return out if isinstance(out, list) else None
    return None


def entries(n: int) -> str:
    """``"1 entry"``, ``"3 entries"``."""
    return f"{n} entry" if n == 1 else f"{n} entries"


def check_vector(
    value: object,
    field: str,
    n: int | None = None,
    *,
    unit: str = "",
    ge: float | None = None,
    gt: float | None = None,
    all_gt: float | None = None,
    nonempty: bool = False,
    what: str = "",
) -> tuple[float, ...]:
    """The entries of an array of finite numbers as a tuple of floats, else InvalidConfig.

    ``n`` is the required length (``what`` explains it: ``"one per joint"``), ``unit`` the
    entries' unit; ``ge`` / ``gt`` bound every entry (the message names the entry), ``all_gt``
    too (the message shows the array: ``entries must be > 0``); ``nonempty``: at least one.
    """
    unit_text = f" [{unit}]" if unit else ""
    items = as_list(value)
    if items is None:
        expected = f"an array of {n} numbers" if n is not None else "an array of numbers"
        _fail_typed(field, f"must be {expected}{unit_text}", value)
    if n is not None and len(items) != n:
        extra = f" ({what})" if what else ""
        raise InvalidConfig(
            f"{field} must have {entries(n)}{extra}{unit_text}, got {entries(len(items))}: "
            f"{show(items)}",
            field=field,
            value=value,
        )
    if nonempty and not items:
        fail(field, "must have at least one entry", [])
    out = tuple(
        check_real(x, f"{field}[{i}]", ge=ge, gt=gt, unit=unit) for i, x in enumerate(items)
    )
    if all_gt is not None and not all(x > all_gt for x in out):
        fail(field, f"entries must be > {all_gt:g}{unit_text}", list(out))
    return out


def check_positive(name: str, value: Any, allow_zero: bool = False) -> None:
    """Raise InvalidConfig naming ``strategy.<name>`` unless ``value`` is finite and > 0 (>= 0)."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        field, rel = f"strategy.{name}", ">= 0" if allow_zero else "> 0"
        raise InvalidConfig(f"{field} must be a finite number {rel}, got {value!r}", field, value)


#: Suffixes of the model-file keys of angles (and their rates) in degrees.
DEGREE_SUFFIXES = ("_deg", "_deg_s", "_deg_s2")


def join(prefix: str, field: str) -> str:
    """``arm.links`` + ``[2]`` -> ``arm.links[2]``; ``arm`` + ``name`` -> ``arm.name``."""
    if not prefix:
        return field
    if not field:
        return prefix
    return prefix + field if field.startswith("[") else f"{prefix}.{field}"


def unknown_key(
    path: str, key: str, value: object, valid: Sequence[str], where: str = "here"
) -> NoReturn:
    """Raise the error for an unknown key, listing the valid ones and the closest match."""
    field = join(path, key)
    degrees = [f"{key}{suffix}" for suffix in DEGREE_SUFFIXES if f"{key}{suffix}" in valid]
    if degrees:
        hint = f' (did you mean "{degrees[0]}"? angles are given in degrees in the file)'
    else:
        hint = suggest(key, valid)
    raise InvalidConfig(
        f"{field} is not a valid key{hint}; valid keys {where}: {', '.join(valid)} "
        f"(got {key} = {show(value)})",
        field=field,
        value=value,
    )


def check_table(
    value: object,
    path: str,
    valid: Sequence[str] | None,
    what: str = "a table",
    where: str = "here",
) -> dict[str, Any]:
    """Check that ``value`` is a table whose keys are all in ``valid`` (any: None); copy it."""
    if not isinstance(value, Mapping):
        _fail_typed(path, f"must be {what}", value)
    for key, item in value.items():
        if valid is not None and key not in valid:
            unknown_key(path, key, item, valid, where)
    return dict(value)


def require(table: Mapping[str, Any], key: str, path: str, what: str) -> Any:
    """``table[key]``, or the error ``<path>.<key> is required (<what>)``."""
    if key not in table:
        field = join(path, key)
        raise InvalidConfig(f"{field} is required ({what})", field=field, value=None)
    return table[key]


def prefixed(
    error: InvalidConfig, prefix: str, rename: Mapping[str, str] | None = None
) -> InvalidConfig:
    """The error with its field (and the message's start) under ``prefix`` (``arm.links[2]``).

    ``rename`` maps the first component of the field to its model-file key (``q`` -> ``q_deg``).
    """
    message = str(error)
    if not error.field:
        return type(error)(f"{prefix}: {message}", field=prefix, value=error.value)
    head = re.match(r"[^.\[]*", error.field).group()  # type: ignore[union-attr]
    field = join(prefix, (rename or {}).get(head, head) + error.field[len(head) :])
    if message.startswith(error.field):
        message = field + message[len(error.field) :]
    else:
        message = f"{field}: {message}"
    return type(error)(message, field=field, value=error.value)


@contextmanager
def at(prefix: str, rename: Mapping[str, str] | None = None) -> Iterator[None]:
    """:func:`prefixed` on any InvalidConfig (but a ConfigFileError) raised in the block."""
    try:
        yield
    except ConfigFileError:
        raise
    except InvalidConfig as error:
        raise prefixed(error, prefix, rename) from None

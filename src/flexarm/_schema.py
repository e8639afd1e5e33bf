"""The schema of the specs: each field states once how it is checked and how the file holds it.

A spec field is ``_key(default, unit, doc, check, **meta)``: a dataclass field whose metadata
holds its :class:`Key`.  :func:`schema` gives a spec class's keys; :func:`_check` runs their
checks in ``__post_init__``; :mod:`flexarm.config`'s reader and writer, the key tables of the
model-file reference and the ``Attributes`` sections of the specs' docstrings
(:func:`_document`) follow from them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import MISSING, dataclass, field, fields, replace
from functools import partial
from typing import Any

from flexarm._validate import (
    DEGREE_SUFFIXES,
    bounds,
    check_choice,
    check_instance,
    check_int,
    check_real,
    check_str,
    check_vector,
)


@dataclass(frozen=True)
class Key:
    """How a spec field is checked and appears in the model file (its ``metadata["key"]``).

    Attributes:
        key: the file key (default: the field name); a degree suffix (``_deg``, ``_deg_s``,
            ``_deg_s2``): the file holds degrees, the spec radians; ``"*"``: every other key.
        unit: SI unit of the field.
        doc: what it is, one line (the docs add the check's bounds: :attr:`meaning`).
        check: ``check(value, field[, unit=unit])`` checks and normalises a value (a check of
            :mod:`flexarm._validate` with its bounds); ``None``: checked by hand.
        need: what a required key holds, for its error (default: the doc and the unit); a
            field without a default is required.
        label: the name errors give the field in Python (default: the field name).
        per_joint: one entry per joint (checked against the arm).
        scalar: one number in the file is the value of ``"every"`` joint or of the ``"first"``.
        sparse: written only when it differs from its default.
        table: the spec class of the field's sub-table (the value is checked to be one).
        type, shown: the docs' type and default columns (default: from check and default).
        file: False for a field that is not a key of the file (derived, bookkeeping).
        name, default: the field's name and default (``MISSING``: none; set by :func:`schema`).
    """

    key: str = ""
    unit: str = ""
    doc: str = ""
    check: Callable[..., Any] | None = None
    need: str = ""
    label: str = ""
    per_joint: bool = False
    scalar: str = ""
    sparse: bool = False
    table: type | None = None
    type: str = ""
    shown: str = ""
    file: bool = True
    name: str = ""
    default: Any = None

    @property
    def degrees(self) -> bool:
        """True if the file gives this field in degrees (its key has a degree suffix)."""
        return self.key.endswith(DEGREE_SUFFIXES)

    @property
    def file_unit(self) -> str:
        """The unit in the model file: ``deg`` for ``rad`` where the key is in degrees."""
        return self.unit.replace("rad", "deg") if self.degrees else self.unit

    @property
    def required(self) -> bool:
        """True if the model file must give the key."""
        return self.default is MISSING

    @property
    def needs(self) -> str:
        """What a required key holds (for its error message)."""
        choices = getattr(self.check, "keywords", {}).get("choices")
        if choices and not self.need:
            return "one of " + ", ".join(f'"{c}"' for c in choices)
        unit = f" [{self.file_unit}]" if self.file_unit else ""
        return self.need or (self.doc + unit).replace("`", "").replace("**", "")

    @property
    def meaning(self) -> str:
        """The doc and the bounds of the check: ``joint to joint, in `(0, 1000]```."""
        kw = getattr(self.check, "keywords", {})
        func = getattr(self.check, "func", None)
        text = bounds(kw.get("gt", kw.get("all_gt")), kw.get("ge"), kw.get("lt"), kw.get("le"))
        if func not in (check_real, check_vector) or not text:
            return self.doc
        text = f"in `{text[4:]}`" if text.startswith(" in ") else f"`{text[1:]}`"
        return f"{self.doc}, {'each ' if func is check_vector else ''}{text}"


def _key(
    default: Any = MISSING,
    unit: str = "",
    doc: str = "",
    check: Callable[..., Any] | None = None,
    *,
    factory: Any = MISSING,
    compare: bool = True,
    repr_: bool = True,
    **meta: Any,
) -> Any:
    """A dataclass field: its default, and its :class:`Key` (unit, doc, check and ``meta``).

    A field with a ``table`` is checked to be an instance of that class.
    """
    table = meta.get("table")
    if check is None and table is not None:
        what = f"{'an' if table.__name__[0] in 'AEIOU' else 'a'} {table.__name__}"
        check = _instance(table, what)
    key = Key(unit=unit, doc=doc, check=check, **meta)
    return field(
        default=default, default_factory=factory, compare=compare, repr=repr_, metadata={"key": key}
    )


_SCHEMAS: dict[type, tuple[Key, ...]] = {}


def schema(cls: type) -> tuple[Key, ...]:
    """The :class:`Key` of every field of the spec class ``cls``, in field order."""
    if cls not in _SCHEMAS:
        keys = []
        for f in fields(cls):
            factory: Any = f.default_factory
            default = f.default if factory is MISSING else factory()
            k = f.metadata["key"]
            k = replace(k, key=k.key or f.name, label=k.label or f.name, name=f.name)
            keys.append(replace(k, default=default))
        _SCHEMAS[cls] = tuple(keys)
    return _SCHEMAS[cls]


def _check(spec: object) -> None:
    """Check and normalise every field of ``spec`` whose :class:`Key` has a check."""
    for k in schema(type(spec)):
        value = getattr(spec, k.name)
        if k.check is not None and not (value is None and k.default is None):
            _set(spec, k.name, k.check(value, k.label, **({"unit": k.unit} if k.unit else {})))


def _set(obj: object, name: str, value: object) -> None:
    """Assign a (normalised) field of a frozen dataclass in ``__post_init__``."""
    object.__setattr__(obj, name, value)


def _real(**bounds: Any) -> Callable[..., float]:
    return partial(check_real, **bounds)


def _vector(**options: Any) -> Callable[..., tuple[float, ...]]:
    return partial(check_vector, **options)


def _choice(choices: Iterable[str]) -> Callable[..., str]:
    return partial(check_choice, choices=tuple(choices))


def _instance(cls: type | tuple[type, ...], what: str) -> Callable[..., Any]:
    return partial(check_instance, cls=cls, what=what)


_NAME = partial(check_str, nonempty=True)
_COUNT = partial(check_int, ge=0)
_POSITIVE = _real(gt=0)


def _joints(key: str, unit: str, doc: str, default: Any = MISSING, **meta: Any) -> Any:
    """A vector with one entry per joint, in degrees in the file (``key``) if ``unit`` is rad."""
    check = _vector(nonempty=True)
    return _key(default, unit, f"{doc}, one per joint", check, key=key, per_joint=True, **meta)


def _document(cls: type) -> None:
    """Append the ``Attributes`` section of a spec's docstring, written from its keys."""
    lines = [
        f"        {k.name}: {k.meaning}{f' [{k.unit}]' if k.unit else ''}." for k in schema(cls)
    ]
    cls.__doc__ = f"{(cls.__doc__ or '').rstrip()}\n\n    Attributes:\n" + "\n".join(lines)

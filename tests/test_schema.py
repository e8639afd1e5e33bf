"""The schema stated once: every spec field's Key drives the reader, the writer and the docs.

Round trips (load -> dump -> load is the identity) for every example and for configs built in
code with a non-default value in every field; every field of every spec read and written; the
docs' key tables as the metadata writes them; the one validation toolkit (flexarm._validate).
"""

from __future__ import annotations

import ast
import dataclasses
import math
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from flexarm import _validate
from flexarm.config import dumps, from_dict, load, loads, schema_markdown, to_dict
from flexarm.exceptions import InvalidConfig
from flexarm.spec import (
    TASK_KINDS,
    AccelerationProfile,
    ArcPath,
    Arm,
    Config,
    InitialState,
    JointLimits,
    JointMotion,
    JointTable,
    Key,
    LinePath,
    Link,
    Material,
    Payload,
    Section,
    SimulationSpec,
    SpinUp,
    SplinePath,
    StrategySpec,
    WaypointPath,
    schema,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))
SPECS = (Config, Arm, Payload, Link, Material, Section, InitialState, *TASK_KINDS.values())
SPECS += (StrategySpec, SimulationSpec, JointLimits)


def _rad(*degrees: float) -> tuple[float, ...]:
    return tuple(math.radians(d) for d in degrees)


def _arm() -> Arm:
    """Four links: every section shape, a registry, a named and a custom material, hubs."""
    return Arm(
        links=(
            Link(
                0.7,
                Section.circle(0.04),
                "titanium",
                hub_inertia=0.02,
                name="a",
                joint="shoulder",
                joint_offset=-0.25,
            ),
            Link(
                0.6,
                Section.tube(0.05, 0.01),
                Material(69e9, 2699.5, 'my alloy "x"'),
                flexible=True,
                modes=3,
                damping_ratio=0.02,
                mode_shape="clamped-free",
                hub_mass=0.5,
            ),
            Link(
                0.5, Section.direct(12.5, 0.3), flexible=True, modes=1, mode_shape="clamped-loaded"
            ),
            Link(0.4, Section.rectangle(0.02, 0.01), Material(70e9, 2700.0), hub_mass=1 / 3),
        ),
        payload=Payload(0.25, 1.5e-3),
        gravity=(0.0, -9.81),
        stiffening=False,
        truncation="kinetic-quartic",
        name="everything",
    )


TASKS = [
    AccelerationProfile(((0.5, (1.0, 0.0)), (1.25, (0.0, -2.0)))),
    LinePath((0.3, 0.4), 1.5, hold=0.5),
    WaypointPath(((0.1, 0.2), (0.3, -0.1), (0.0, 0.0)), (1.0, 0.5, 2.0), hold=0.25),
    JointMotion(_rad(10, 20.5, -33.3, 1e-3), 2.0, hold=0.75),
    SpinUp(_rad(30, 0, -12.5, 1 / 3), 1.5, hold=0.5),
    JointTable(
        (0.0, 0.4, 1.0),
        (_rad(12.3, -45, 0.1, 89.99), _rad(13, -44, 0, 90), _rad(14, -43, 1, 91)),
        0.2,
    ),
    ArcPath((0.5, -0.25), -_rad(270.0)[0], 2.5, hold=0.75),
    SplinePath(((0.1, 0.2), (0.3, -0.1)), (1.0, 2.5), hold=0.25),
]


def _config(task: object) -> Config:
    """A config with a value other than the default in every field of every table."""
    return Config(
        arm=_arm(),
        initial=InitialState(_rad(12.3, -45.0, 0.1, 89.99), _rad(1.0, 0.0, -2.5, 1 / 3), "static"),
        task=task,  # type: ignore[arg-type]
        strategy=StrategySpec(
            "vibration",
            {"xi_c": [0.25, 0.5], "k": 5, "mode": "fast", "on": True, "nested": {"a": [1, 2]}},
        ),
        simulation=SimulationSpec(
            2.5e-4, 4.0, "adaptive", _rad(720.0)[0], (100.0, 20.0), 1e-6, 1e-9, True
        ),
        limits=JointLimits(
            q_min=_rad(-170, -160, -150.5, -1 / 3),
            q_max=_rad(170, 160, 150, 1 / 7),
            qd=_rad(90, 80, 70, 1 / 3),
            qdd=_rad(900, 800, 700, 600),
            tau=(40.0, 20.0, 10.0, 1 / 3),
            on_exceed="warn",
        ),
    )


CONFIGS = [_config(task) for task in TASKS]
IDS = [task.kind for task in TASKS]


def _assert_round_trips(c: Config) -> None:
    d = to_dict(c)
    assert from_dict(d) == c
    assert to_dict(from_dict(d)) == d  # load -> dump -> load is the identity
    text = dumps(c)
    assert loads(text) == c
    assert text == dumps(d)  # the cached [arm] table is the one to_dict gives
    assert dumps(loads(text)) == text


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_every_example_round_trips(path: Path) -> None:
    """Each example: loads(dumps(c)) == c and to_dict(from_dict(to_dict(c))) == to_dict(c)."""
    _assert_round_trips(load(path))


@pytest.mark.parametrize("config", CONFIGS, ids=IDS)
def test_configs_built_in_code_round_trip(config: Config) -> None:
    """A payload, hubs, limits, every task kind, list params: written and read back unchanged."""
    _assert_round_trips(config)


def test_a_model_without_task_and_limits_round_trips() -> None:
    c = dataclasses.replace(CONFIGS[0], task=None, limits=JointLimits())
    _assert_round_trips(c)
    assert "task" not in to_dict(c) and "limits" not in to_dict(c)


def _specs(value: object, table: dict | None) -> Iterator[tuple[object, dict]]:
    """Every spec inside ``value`` (a dataclass) with the file table it was written to."""
    if not isinstance(table, dict):  # a registry material, written by its name
        return
    yield value, table
    for k in schema(type(value)):
        sub = getattr(value, k.name)
        if not k.file or k.key not in table:
            continue
        if dataclasses.is_dataclass(sub):
            yield from _specs(sub, table[k.key])
        elif isinstance(sub, tuple) and sub and dataclasses.is_dataclass(sub[0]):
            for item, item_table in zip(sub, table[k.key], strict=True):
                yield from _specs(item, item_table)


def test_every_field_of_every_spec_is_read_and_written() -> None:
    """Each file field of each spec, set to a value other than its default, is written under its
    key and read back (the round trip would give the default otherwise): a field the reader or
    the writer forgets fails here.  The configs above must set every field."""
    seen: set[tuple[type, str]] = set()
    for c in CONFIGS:
        for spec, table in _specs(c, to_dict(c)):
            for k in schema(type(spec)):
                value = getattr(spec, k.name)
                if not k.file or value is None or value == k.default:
                    continue
                if k.key == "*":
                    assert all(table[p] is not None for p in value)  # type: ignore[attr-defined]
                else:
                    assert k.key in table, (type(spec).__name__, k.key)
                seen.add((type(spec), k.name))
        assert from_dict(to_dict(c)) == c
    wanted = {(cls, k.name) for cls in SPECS for k in schema(cls) if k.file}
    missing = {(c.__name__, n) for c, n in wanted - seen}
    assert not missing, f"no config here sets these fields: {sorted(missing)}"


def test_every_spec_field_states_its_key() -> None:
    """Every field of every spec has a Key; required keys, units and degree keys agree."""
    for cls in SPECS:
        assert [f.name for f in dataclasses.fields(cls)] == [k.name for k in schema(cls)]
        for f in dataclasses.fields(cls):
            assert isinstance(f.metadata.get("key"), Key), (cls.__name__, f.name)
        for k in schema(cls):
            if k.file:
                assert k.doc and (k.check or k.type), (cls.__name__, k.name)
                assert k.degrees == k.unit.startswith("rad"), (cls.__name__, k.name)


def test_the_reader_takes_exactly_the_keys_of_the_schema() -> None:
    """An unknown key lists the valid ones: the spec's file keys, in the order they are written."""
    d = to_dict(CONFIGS[0])
    for path, cls in (
        ("simulation", SimulationSpec),
        ("limits", JointLimits),
        ("initial", InitialState),
    ):
        bad = {**d, path: {**d[path], "bogus": 1}}
        with pytest.raises(InvalidConfig) as err:
            from_dict(bad)
        listed = str(err.value).split("valid keys here: ")[1].split(" (got")[0].split(", ")
        assert listed == list(d[path])
        assert set(listed) == {k.key for k in schema(cls)}


def test_degrees_are_converted_once_and_back() -> None:
    """Keys with a degree suffix hold degrees; the writer gives back the degrees read."""
    c = CONFIGS[4]
    d = to_dict(c)
    assert d["initial"]["q_deg"] == [12.3, -45.0, 0.1, 89.99]
    assert d["limits"]["qdd_deg_s2"] == [900.0, 800.0, 700.0, 600.0]
    assert d["simulation"]["qd_max_deg_s"] == 720.0
    assert d["limits"]["tau_Nm"][3] == 1 / 3  # not a degree key: written as it is
    assert d["task"]["rate_deg_s"][:3] == [30.0, 0.0, -12.5]


def test_required_keys_and_their_messages() -> None:
    """A missing required key names its path and what it holds."""
    d = to_dict(CONFIGS[1])
    del d["task"]["goal"]
    with pytest.raises(InvalidConfig, match=r"^task\.goal is required \(goal position .*\[m\]\)"):
        from_dict(d)
    d = to_dict(CONFIGS[1])
    del d["arm"]["links"][1]["material"]["E"]
    with pytest.raises(InvalidConfig, match=r"^arm\.links\[1\]\.material\.E is required"):
        from_dict(d)


# --------------------------------------------------------------------------------------------
# the docs
# --------------------------------------------------------------------------------------------


def test_docs_key_tables_are_generated_from_the_schema() -> None:
    """docs/model-file.md holds every key table exactly as schema_markdown() writes it."""
    text = (ROOT / "docs" / "model-file.md").read_text(encoding="utf-8")
    tables = schema_markdown().strip().split("\n\n")
    assert len(tables) == 1 + len(SPECS) - 1  # the top-level tables, then one per spec
    for table in tables:
        assert table in text, table.splitlines()[2]
    for cls in SPECS[1:]:
        for k in schema(cls):
            assert not k.file or k.key == "*" or f"| `{k.key}` |" in text, k.key


def test_python_docstrings_list_every_field() -> None:
    """The specs' Attributes sections are written from the keys too."""
    for cls in SPECS:
        doc = cls.__doc__ or ""
        assert "Attributes:" in doc
        for k in schema(cls):
            assert f"        {k.name}: " in doc, (cls.__name__, k.name)


# --------------------------------------------------------------------------------------------
# the validation toolkit
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value", [1.0, 0, 0.0, -1, 2, True, "x", None, math.nan, math.inf, -0.0, [1.0], 1e-300]
)
@pytest.mark.parametrize("allow_zero", [False, True])
def test_check_positive_is_the_strategies_one(value: object, allow_zero: bool) -> None:
    """_validate.check_positive passes and fails as strategies.base.check_positive, same message."""
    from flexarm.strategies.base import check_positive

    outcomes = []
    for check in (check_positive, _validate.check_positive):
        try:
            outcomes.append(check("xi_c", value, allow_zero))
        except InvalidConfig as err:
            outcomes.append((str(err), err.field, repr(err.value)))
    assert outcomes[0] == outcomes[1]


def test_the_message_style() -> None:
    """<field path> must be <what> [unit], got <value>; did-you-mean; paths re-rooted."""
    with pytest.raises(
        InvalidConfig, match=r"^length must be a finite number > 0 \[m\], got -1.0$"
    ):
        _validate.check_real(-1, "length", gt=0, unit="m")
    with pytest.raises(InvalidConfig, match=r"got True \(bool\)"):
        _validate.check_real(True, "x")
    with pytest.raises(InvalidConfig, match=r'did you mean "paper"\?'):
        _validate.check_choice("papr", "scheme", ("paper", "rk4"))
    with pytest.raises(InvalidConfig, match=r"^q must have 2 entries \(one per joint\)"):
        _validate.check_vector([1.0], "q", 2, what="one per joint")
    with pytest.raises(InvalidConfig) as err:
        _validate.unknown_key("initial", "q", [1], ["q_deg", "qd_deg_s"])
    assert 'did you mean "q_deg"? angles are given in degrees' in str(err.value)
    with pytest.raises(InvalidConfig) as err:
        _validate.unknown_key("limits", "qdd", [1], ["qd_deg_s", "qdd_deg_s2"])
    assert 'did you mean "qdd_deg_s2"?' in str(err.value)
    inner = InvalidConfig("q_max must exceed q_min, got [1.0]", field="q_max", value=[1.0])
    outer = _validate.prefixed(inner, "limits", {"q_max": "q_max_deg"})
    assert str(outer) == "limits.q_max_deg must exceed q_min, got [1.0]"
    assert (outer.field, outer.value) == ("limits.q_max_deg", [1.0])
    with pytest.raises(InvalidConfig, match=r"^arm\.links\[2\]\.length "):
        with _validate.at("arm.links[2]"):
            _validate.check_real(0, "length", gt=0)


def test_validate_is_light_and_imports_only_the_exceptions() -> None:
    """flexarm._validate imports nothing heavy and nothing of flexarm but flexarm.exceptions."""
    source = (ROOT / "src" / "flexarm" / "_validate.py").read_text(encoding="utf-8")
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
    assert {m for m in imported if m.startswith("flexarm")} == {"flexarm.exceptions"}
    assert not imported & {"numpy", "scipy", "xarray", "pandas", "numba", "tomli_w"}
    code = "import sys, flexarm; print('numpy' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"  # import flexarm (specs, config) loads no numpy


def test_joint_names_default_and_must_be_unique() -> None:
    """Joint names come from ``links[i].joint``, else ``joint1``...; a repeated one is an error
    naming the link."""
    arm = _arm()
    assert arm.joint_names == ("shoulder", "joint2", "joint3", "joint4")
    links = list(arm.links)
    links[2] = dataclasses.replace(links[2], joint="shoulder")
    with pytest.raises(InvalidConfig, match=r'links\[2\]\.joint .*links\[0\].*"shoulder"'):
        dataclasses.replace(arm, links=tuple(links))

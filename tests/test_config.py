"""Tests of flexarm.spec and flexarm.config: model files, validation messages, round trips."""

from __future__ import annotations

import copy
import math
import pickle
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from flexarm import config as cfgmod
from flexarm.config import apply_overrides, dumps, from_dict, load, loads, to_dict
from flexarm.exceptions import ConfigFileError, InvalidConfig
from flexarm.spec import (
    MATERIALS,
    AccelerationProfile,
    Arm,
    Config,
    FrozenMap,
    InitialState,
    JointMotion,
    LinePath,
    Link,
    Material,
    Payload,
    Section,
    SimulationSpec,
    StrategySpec,
    WaypointPath,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXAMPLE_FILES = ["paper.toml", "two_link_deluca.toml", "five_joint.toml"]
PAPER_TEXT = (EXAMPLES / "paper.toml").read_text(encoding="utf-8")


@pytest.fixture
def paper() -> Config:
    return load(EXAMPLES / "paper.toml")


# --------------------------------------------------------------------------------------------
# the paper's arm
# --------------------------------------------------------------------------------------------


def test_paper_has_three_links_last_one_flexible(paper: Config) -> None:
    """paper.toml describes 3 links; only link 3 is flexible, with 2 modes."""
    arm = paper.arm
    assert arm.name == "paper-3link"
    assert arm.n_joints == 3
    assert arm.flexible_links == (2,)
    assert arm.n_flex == 2
    assert arm.stiffening is True
    assert arm.gravity == (0.0, 0.0)
    assert arm.payload == Payload()


def test_paper_link3_bends_on_its_width_side(paper: Config) -> None:
    """Link 3's EI is E * height * width**3 / 12 and rhoA is density * height * width."""
    link = paper.arm.links[2]
    assert link.EI == pytest.approx(71e9 * 0.05 * 0.005**3 / 12, rel=1e-12)
    assert link.rhoA == pytest.approx(2710.0 * 0.05 * 0.005, rel=1e-12)
    assert link.mass == pytest.approx(2710.0 * 0.05 * 0.005 * 1.0, rel=1e-12)
    assert link.damping_ratio == 0.005
    assert link.mode_shape == "auto"


def test_paper_links_1_2_are_rigid_steel(paper: Config) -> None:
    """Links 1 and 2 are rigid steel (210 GPa, 7850 kg/m^3) with no modes."""
    for link in paper.arm.links[:2]:
        assert link.flexible is False and link.modes == 0
        assert link.material == Material(210e9, 7850.0, "steel")
        assert link.rhoA == pytest.approx(7850.0 * 0.05 * 0.05, rel=1e-12)


def test_paper_initial_state_is_in_radians(paper: Config) -> None:
    """q_deg = [75, -150, 60] is stored as radians; qd is zero."""
    assert paper.initial.q == tuple(math.radians(d) for d in (75.0, -150.0, 60.0))
    assert paper.initial.qd == (0.0, 0.0, 0.0)


def test_paper_task_segments_as_given(paper: Config) -> None:
    """The acceleration task has the two segments of the file and lasts 3 s; the run 4 s."""
    task = paper.task
    assert isinstance(task, AccelerationProfile)
    assert task.kind == "acceleration"
    assert task.segments == ((1.5, (0.5, 0.5)), (3.0, (-0.5, -0.5)))
    assert task.duration == 3.0
    assert paper.t_end == 4.0  # 1 s at rest after the motion shows the residual vibration


def test_paper_strategy_and_simulation(paper: Config) -> None:
    """Strategy vibration_mobility with params {xi_c: 0.7}; dt 1 ms, paper scheme."""
    assert paper.strategy.name == "vibration_mobility"
    assert dict(paper.strategy.params) == {"xi_c": 0.7}
    sim = paper.simulation
    assert (sim.dt, sim.scheme, sim.t_end) == (1e-3, "paper", 4.0)
    assert sim.qd_max == pytest.approx(math.radians(3600.0), rel=1e-15)
    assert sim.feedback == (0.0, 0.0)


def test_config_records_source_and_text(paper: Config) -> None:
    """load() stores the path and the file text; they do not take part in equality."""
    assert paper.source.endswith("paper.toml")
    assert paper.text == PAPER_TEXT
    assert loads(PAPER_TEXT) == paper


def test_strategy_params_are_read_only(paper: Config) -> None:
    """StrategySpec.params cannot be modified."""
    with pytest.raises(TypeError):
        paper.strategy.params["xi_c"] = 1.0  # type: ignore[index]


def test_specs_are_frozen_and_hashable(paper: Config) -> None:
    """Specs are immutable and a Config can be hashed (strategy params included)."""
    with pytest.raises(AttributeError):
        paper.arm.links[0].length = 2.0  # type: ignore[misc]
    assert hash(paper) == hash(loads(PAPER_TEXT))


# --------------------------------------------------------------------------------------------
# other examples
# --------------------------------------------------------------------------------------------


def test_deluca_example() -> None:
    """two_link_deluca.toml: direct sections, clamped-loaded modes, hubs, payload, joint task."""
    c = load(EXAMPLES / "two_link_deluca.toml")
    l1, l2 = c.arm.links
    for link in (l1, l2):
        assert link.section.shape == "direct" and link.material is None
        assert (link.EI, link.rhoA, link.length, link.modes) == (1.0, 0.2, 0.5, 2)
        assert link.mode_shape == "clamped-loaded"
    assert (l1.hub_mass, l1.hub_inertia) == (0.0, 0.1)
    assert (l2.hub_mass, l2.hub_inertia) == (1.0, 0.1)
    assert c.arm.payload == Payload(0.1, 5e-4)
    assert isinstance(c.task, JointMotion)
    assert c.task.q_goal == (math.radians(45.0), math.radians(45.0))
    assert (c.task.motion_duration, c.task.hold, c.task.duration) == (1.0, 1.0, 2.0)
    assert c.strategy.name == "pseudoinverse"


def test_five_joint_example_goal_is_reachable_and_near() -> None:
    """five_joint.toml: 4 aluminium tubes and the paper's flexible strip; goal 0.3-0.5 m away."""
    c = load(EXAMPLES / "five_joint.toml")
    assert c.arm.n_joints == 5 and c.arm.flexible_links == (4,) and c.arm.n_flex == 1
    link = c.arm.links[4]
    assert link.EI == pytest.approx(71e9 * 0.05 * 0.005**3 / 12, rel=1e-12)
    tube = c.arm.links[0]
    assert tube.EI == pytest.approx(70e9 * math.pi * (0.03**4 - 0.026**4) / 64, rel=1e-12)
    assert link.damping_ratio == 0.01
    angle = x = y = 0.0
    for q, lk in zip(c.initial.q, c.arm.links, strict=True):
        angle += q
        x += lk.length * math.cos(angle)
        y += lk.length * math.sin(angle)
    assert isinstance(c.task, LinePath)
    gx, gy = c.task.goal
    assert 0.3 <= math.hypot(gx - x, gy - y) <= 0.5
    assert math.hypot(gx, gy) < c.arm.reach
    assert c.strategy.name == "vibration_mobility" and dict(c.strategy.params) == {"xi_c": 0.5}


# --------------------------------------------------------------------------------------------
# round trips
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_round_trip_examples(name: str) -> None:
    """loads(dumps(c)) == c and from_dict(to_dict(c)) == c for each example."""
    c = load(EXAMPLES / name)
    assert loads(dumps(c)) == c
    assert from_dict(to_dict(c)) == c
    assert dumps(loads(dumps(c))) == dumps(c)


def _all_features_arm() -> Arm:
    return Arm(
        links=(
            Link(0.7, Section.circle(0.04), Material.named("titanium"), hub_inertia=0.02, name="a"),
            Link(
                0.6,
                Section.tube(0.05, 0.0),
                "brass",
                flexible=True,
                modes=3,
                damping_ratio=0.02,
                mode_shape="clamped-free",
                hub_mass=0.5,
            ),
            Link(
                0.5, Section.direct(12.5, 0.3), flexible=True, modes=1, mode_shape="clamped-loaded"
            ),
            Link(0.4, Section.rectangle(0.02, 0.01), Material(69e9, 2699.5, 'my alloy "x"')),
        ),
        payload=Payload(0.25, 1.5e-3),
        gravity=(0.0, -9.81),
        stiffening=False,
        name="everything",
    )


@pytest.mark.parametrize(
    "task",
    [
        AccelerationProfile(((0.5, (1.0, 0.0)), (1.25, (0.0, -2.0)))),
        LinePath((0.3, 0.4), 1.5, hold=0.5),
        WaypointPath(((0.1, 0.2), (0.3, -0.1), (0.0, 0.0)), (1.0, 0.5, 2.0), hold=0.25),
        JointMotion(tuple(math.radians(a) for a in (10, 20.5, -33.3, 1e-3)), 2.0),
        None,
    ],
    ids=["acceleration", "line", "waypoints", "joint", "none"],
)
def test_round_trip_every_feature(task: object) -> None:
    """A config using every field and each task kind survives dumps/loads unchanged."""
    c = Config(
        arm=_all_features_arm(),
        initial=InitialState(
            tuple(math.radians(a) for a in (12.3, -45.0, 0.1, 89.99)),
            tuple(math.radians(a) for a in (1.0, 0.0, -2.5, 0.0)),
        ),
        task=task,  # type: ignore[arg-type]
        strategy=StrategySpec(
            "vibration",
            {
                "k_v": 5,
                "xi_c": 0.25,
                "mode": "fast",
                "on": True,
                "gains": [1.0, 2.0],
                "nested": {"a": 1, "b key": "x"},
            },
        ),
        simulation=SimulationSpec(
            dt=2.5e-4,
            t_end=4.0,
            scheme="adaptive",
            qd_max=math.radians(720.0),
            feedback=(100.0, 20.0),
            rtol=1e-6,
            atol=1e-9,
        ),
    )
    text = dumps(c)
    tomllib.loads(text)  # valid TOML
    assert loads(text) == c


# --------------------------------------------------------------------------------------------
# pickling and copying (configs are sent to worker processes)
# --------------------------------------------------------------------------------------------


def _third_link_length(cfg: Config) -> float:
    return cfg.arm.links[2].length


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_every_example_pickles_and_copies_exactly(name: str) -> None:
    """Every example survives pickle and deepcopy: equal, same hash, same source and text."""
    c = load(EXAMPLES / name)
    for protocol in range(pickle.HIGHEST_PROTOCOL + 1):
        back = pickle.loads(pickle.dumps(c, protocol=protocol))
        assert back == c and hash(back) == hash(c)
        assert (back.source, back.text) == (c.source, c.text)
        assert dumps(back) == dumps(c)
    dup = copy.deepcopy(c)
    assert dup == c and hash(dup) == hash(c) and dup.text == c.text
    assert copy.copy(c) == c


def test_config_goes_to_a_worker_process(paper: Config) -> None:
    """A Config can be passed to a ProcessPoolExecutor worker (pickled both ways)."""
    with ProcessPoolExecutor(max_workers=1) as pool:
        assert pool.submit(_third_link_length, paper).result() == paper.arm.links[2].length
        assert pool.submit(copy.copy, paper).result() == paper


@pytest.mark.parametrize(
    "task",
    [
        AccelerationProfile(((0.5, (1.0, 0.0)), (1.25, (0.0, -2.0)))),
        LinePath((0.3, 0.4), 1.5, hold=0.5),
        WaypointPath(((0.1, 0.2), (0.3, -0.1), (0.0, 0.0)), (1.0, 0.5, 2.0), hold=0.25),
        JointMotion(tuple(math.radians(a) for a in (10, 20.5, -33.3, 1e-3)), 2.0),
        None,
    ],
    ids=["acceleration", "line", "waypoints", "joint", "none"],
)
def test_every_feature_pickles_and_copies(task: object) -> None:
    """Every task kind, nested strategy params and the whole arm survive pickle and deepcopy."""
    c = Config(
        arm=_all_features_arm(),
        initial=InitialState((0.1, -0.2, 0.3, 0.4)),
        task=task,  # type: ignore[arg-type]
        strategy=StrategySpec(
            "vibration",
            {"xi_c": 0.25, "gains": [1.0, {"k": 2}], "nested": {"a": 1, "b": {"c": "x"}}},
        ),
    )
    for back in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
        assert back == c and hash(back) == hash(c)
        assert isinstance(back.strategy.params, FrozenMap)
        assert isinstance(back.strategy.params["nested"], FrozenMap)
        assert back.strategy.params["gains"] == (1.0, {"k": 2})


def test_strategy_params_mapping_behaviour() -> None:
    """params reads like the read-only mapping it always was; tables nest as FrozenMaps."""
    params = StrategySpec("x", {"xi_c": 0.5, "t": {"a": [1, 2]}}).params
    plain = {"xi_c": 0.5, "t": {"a": (1, 2)}}
    assert params == plain and plain == params
    assert params != {"xi_c": 0.5}
    assert params["xi_c"] == 0.5 and params.get("nope", 3) == 3 and "t" in params
    assert list(params) == ["xi_c", "t"] and len(params) == 2
    assert dict(params.items())["t"] == {"a": (1, 2)}
    assert params.copy() == dict(params) and isinstance(params.copy(), dict)
    assert params | {"k": 1} == {"xi_c": 0.5, "t": {"a": (1, 2)}, "k": 1}
    assert hash(params) == hash(FrozenMap({"t": FrozenMap({"a": (1, 2)}), "xi_c": 0.5}))
    with pytest.raises(TypeError):
        params["t"]["a"] = 1  # type: ignore[index]
    with pytest.raises(TypeError):
        del params["xi_c"]  # type: ignore[attr-defined]
    with pytest.raises(AttributeError):
        params._data = {}  # type: ignore[misc]
    assert StrategySpec("x", {"a": 1}) != StrategySpec("x", {"a": 2})


@given(st.floats(min_value=-1e4, max_value=1e4, allow_nan=False))
def test_degrees_written_round_trip_to_the_same_radians(deg: float) -> None:
    """The degrees written for an angle loaded from degrees convert back to the same radians."""
    rad = math.radians(deg)
    assert math.radians(cfgmod._deg(rad)) == rad


# --------------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------------


def test_overrides_are_typed_and_applied() -> None:
    """Overrides parse TOML values (int, float, list, quoted or bare string) and set them."""
    d = tomllib.loads(PAPER_TEXT)
    out = apply_overrides(
        d,
        [
            "strategy.xi_c=0.5",
            "simulation.dt=5e-4",
            "arm.links[2].modes=3",
            "initial.q_deg=[70,-140,50]",
            'strategy.name="vibration"',
            "simulation.scheme=rk4",
            "strategy.label = hello world",
            "arm.payload.mass=0.2",
            "task.segments[1].xdd[0]=-1",
        ],
    )
    assert out["strategy"]["xi_c"] == 0.5 and isinstance(out["strategy"]["xi_c"], float)
    assert out["simulation"]["dt"] == 5e-4
    assert out["arm"]["links"][2]["modes"] == 3 and isinstance(out["arm"]["links"][2]["modes"], int)
    assert out["initial"]["q_deg"] == [70, -140, 50]
    assert out["strategy"]["name"] == "vibration"
    assert out["simulation"]["scheme"] == "rk4"
    assert out["strategy"]["label"] == "hello world"
    assert out["arm"]["payload"] == {"mass": 0.2}
    assert out["task"]["segments"][1]["xdd"] == [-1, -0.5]
    assert d == tomllib.loads(PAPER_TEXT)  # input untouched
    c = from_dict(out)
    assert c.arm.links[2].modes == 3
    assert c.initial.q == tuple(math.radians(a) for a in (70, -140, 50))
    assert dict(c.strategy.params) == {"xi_c": 0.5, "label": "hello world"}
    assert c.strategy.name == "vibration"


def test_unknown_override_path_fails_naming_it() -> None:
    """An override of an unknown key fails when validated, naming the path and the key."""
    d = apply_overrides(tomllib.loads(PAPER_TEXT), ["simulation.dtt=1e-3"])
    with pytest.raises(InvalidConfig) as err:
        from_dict(d)
    assert err.value.field == "simulation.dtt"
    assert "simulation.dtt" in str(err.value) and 'did you mean "dt"' in str(err.value)


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("arm.links[5].modes=1", "arm.links[5]"),
        ("simulation.dt.x=1", "simulation.dt"),
        ("initial.q_deg.x=1", "initial.q_deg"),
        ("no_equals_sign", "no_equals_sign"),
        ("arm..name=1", "arm..name"),
    ],
)
def test_bad_override_fails_naming_it(override: str, needle: str) -> None:
    """A malformed override or one through a missing index / a non-table fails naming it."""
    with pytest.raises(InvalidConfig) as err:
        apply_overrides(tomllib.loads(PAPER_TEXT), [override])
    assert needle in str(err.value)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


def _edit(old: str, new: str, count: int = 1) -> Callable[[], str]:
    def make() -> str:
        assert old in PAPER_TEXT, old
        return PAPER_TEXT.replace(old, new, count)

    return make


LINK3 = 'name = "link3"\nlength = 1.0'
SEC1 = 'section = { shape = "rectangle", height = 0.05, width = 0.05 }'
SEC3 = 'section = { shape = "rectangle", height = 0.05, width = 0.005 }'

# (id, text maker, expected field, substrings the message must contain)
BAD_CASES: list[tuple[str, Callable[[], str], str, tuple[str, ...]]] = [
    (
        "typo_key",
        _edit("length = 1.0", "lenght = 1.0"),
        "arm.links[0].lenght",
        ("arm.links[0].lenght", 'did you mean "length"', "1.0"),
    ),
    (
        "negative_length",
        _edit(LINK3, 'name = "link3"\nlength = -1.0'),
        "arm.links[2].length",
        ("arm.links[2].length must be a finite number in (0, 1000] [m], got -1.0",),
    ),
    (
        "zero_length",
        _edit(LINK3, 'name = "link3"\nlength = 0'),
        "arm.links[2].length",
        ("arm.links[2].length", "got 0"),
    ),
    (
        "boolean_length",
        _edit(LINK3, 'name = "link3"\nlength = true'),
        "arm.links[2].length",
        ("arm.links[2].length", "True"),
    ),
    (
        "flexible_zero_modes",
        _edit("modes = 2", "modes = 0"),
        "arm.links[2].modes",
        ("arm.links[2].modes", "flexible", "got 0"),
    ),
    (
        "flexible_missing_modes",
        _edit("modes = 2\n", ""),
        "arm.links[2].modes",
        ("arm.links[2].modes", "got 0"),
    ),
    (
        "rigid_with_modes",
        _edit("flexible = false", "flexible = false\nmodes = 1"),
        "arm.links[0].modes",
        ("arm.links[0].modes", "rigid", "got 1"),
    ),
    (
        "unknown_material",
        _edit('"steel"', '"stell"'),
        "arm.links[0].material",
        ("arm.links[0].material", '"stell"', 'did you mean "steel"', "aluminium"),
    ),
    (
        "material_missing_E",
        _edit("{ E = 71e9, density", "{ density"),
        "arm.links[2].material.E",
        ("arm.links[2].material.E", "required"),
    ),
    (
        "q_deg_wrong_size",
        _edit("q_deg = [75.0, -150.0, 60.0]", "q_deg = [75.0, -150.0]"),
        "initial.q_deg",
        ("initial.q_deg", "3 entries", "got 2", "[75.0, -150.0]"),
    ),
    (
        "qd_deg_s_wrong_size",
        _edit("qd_deg_s = [0.0, 0.0, 0.0]", "qd_deg_s = [0.0]"),
        "initial.qd_deg_s",
        ("initial.qd_deg_s", "3 entries", "got 1", "[0.0]"),
    ),
    (
        "q_in_radians_key",
        _edit("q_deg =", "q ="),
        "initial.q",
        ("initial.q", 'did you mean "q_deg"', "degrees"),
    ),
    (
        "nan",
        _edit(LINK3, 'name = "link3"\nlength = nan'),
        "arm.links[2].length",
        ("arm.links[2].length", "got nan"),
    ),
    (
        "inf",
        _edit(SEC3, 'section = { shape = "rectangle", height = inf, width = 0.005 }'),
        "arm.links[2].section.height",
        ("arm.links[2].section.height", "got inf"),
    ),
    (
        "nan_in_vector",
        _edit("q_deg = [75.0,", "q_deg = [nan,"),
        "initial.q_deg[0]",
        ("initial.q_deg[0]", "got nan"),
    ),
    (
        "damping_too_big",
        _edit("damping_ratio = 0.005", "damping_ratio = 1.5"),
        "arm.links[2].damping_ratio",
        ("arm.links[2].damping_ratio", "[0, 1)", "got 1.5"),
    ),
    (
        "tube_inner_ge_outer",
        _edit(SEC1, 'section = { shape = "tube", outer_diameter = 0.03, inner_diameter = 0.03 }'),
        "arm.links[0].section.inner_diameter",
        ("arm.links[0].section.inner_diameter", "outer_diameter", "got 0.03"),
    ),
    (
        "rectangle_with_diameter",
        _edit(
            SEC1, 'section = { shape = "rectangle", height = 0.05, width = 0.05, diameter = 0.07 }'
        ),
        "arm.links[0].section.diameter",
        ("arm.links[0].section.diameter", "rectangle", "0.07"),
    ),
    (
        "unknown_section_shape",
        _edit('shape = "rectangle"', 'shape = "square"'),
        "arm.links[0].section.shape",
        ("arm.links[0].section.shape", '"square"', "circle"),
    ),
    (
        "unknown_section_key",
        _edit("width = 0.005", "widht = 0.005"),
        "arm.links[2].section.widht",
        ("arm.links[2].section.widht", 'did you mean "width"'),
    ),
    (
        "direct_with_material",
        _edit(SEC3, 'section = { shape = "direct", EI = 1.0, rhoA = 0.2 }'),
        "arm.links[2].material",
        ("arm.links[2].material", "direct", "custom"),
    ),
    (
        "gravity_wrong_size",
        _edit("gravity = [0.0, 0.0]", "gravity = [0.0, 0.0, -9.81]"),
        "arm.gravity",
        ("arm.gravity", "2 entries", "got 3", "[0.0, 0.0, -9.81]"),
    ),
    (
        "unknown_task_kind",
        _edit('kind = "acceleration"', 'kind = "circle"'),
        "task.kind",
        ("task.kind", '"circle"', "waypoints"),
    ),
    (
        "segment_times_not_increasing",
        _edit("until = 3.0", "until = 1.5"),
        "task.segments[1].until",
        ("task.segments[1].until", "increasing", "got 1.5"),
    ),
    (
        "segment_time_negative",
        _edit("until = 1.5", "until = -1.5"),
        "task.segments[0].until",
        ("task.segments[0].until", "> 0", "got -1.5"),
    ),
    (
        "xdd_length_3",
        _edit("xdd = [0.5, 0.5]", "xdd = [0.5, 0.5, 0.0]"),
        "task.segments[0].xdd",
        ("task.segments[0].xdd", "2 entries", "got 3", "[0.5, 0.5, 0.0]"),
    ),
    (
        "task_key_of_other_kind",
        _edit('kind = "acceleration"', 'kind = "acceleration"\ngoal = 1'),
        "task.goal",
        ("task.goal", "segments"),
    ),
    ("dt_zero", _edit("dt = 1e-3", "dt = 0"), "simulation.dt", ("simulation.dt", "> 0", "got 0")),
    (
        "dt_negative",
        _edit("dt = 1e-3", "dt = -1e-3"),
        "simulation.dt",
        ("simulation.dt", "got -0.001"),
    ),
    (
        "unknown_scheme",
        _edit('scheme = "paper"', 'scheme = "euler"'),
        "simulation.scheme",
        ("simulation.scheme", '"euler"', "rk4"),
    ),
    (
        "qd_max_negative",
        _edit("qd_max_deg_s = 3600.0", "qd_max_deg_s = -1"),
        "simulation.qd_max_deg_s",
        ("simulation.qd_max_deg_s", "got -1"),
    ),
    (
        "feedback_negative",
        _edit('scheme = "paper"', 'scheme = "paper"\nfeedback = [1.0, -2.0]'),
        "simulation.feedback[1]",
        ("simulation.feedback[1]", ">= 0", "got -2.0"),
    ),
    (
        "strategy_param_nan",
        _edit("xi_c = 0.7", "xi_c = nan"),
        "strategy.xi_c",
        ("strategy.xi_c", "got nan"),
    ),
    (
        "unknown_top_level_table",
        lambda: PAPER_TEXT + '\n[output]\nformat = "csv"\n',
        "output",
        ("[output]", "[arm]", "[initial]", "[task]", "[strategy]", "[simulation]", '"csv"'),
    ),
]


@pytest.mark.parametrize(
    ("make", "field", "needles"),
    [pytest.param(m, f, n, id=i) for i, m, f, n in BAD_CASES],
)
def test_bad_model_file(
    tmp_path: Path, make: Callable[[], str], field: str, needles: tuple[str, ...]
) -> None:
    """An invalid model file raises InvalidConfig naming the field path and the bad value."""
    path = tmp_path / "model.toml"
    path.write_text(make(), encoding="utf-8")
    with pytest.raises(InvalidConfig) as err:
        load(path)
    message = str(err.value)
    assert err.value.field == field
    assert str(path) in message
    for needle in needles:
        assert needle in message, (needle, message)
    assert err.value.__cause__ is None and err.value.__suppress_context__


def test_missing_file_names_the_path(tmp_path: Path) -> None:
    """A missing model file raises ConfigFileError naming the path."""
    path = tmp_path / "nope.toml"
    with pytest.raises(ConfigFileError) as err:
        load(path)
    assert str(path) in str(err.value) and "not found" in str(err.value)
    assert isinstance(err.value, InvalidConfig)


def test_toml_syntax_error_gives_line(tmp_path: Path) -> None:
    """A TOML syntax error raises ConfigFileError with the file and the line number."""
    path = tmp_path / "broken.toml"
    path.write_text(PAPER_TEXT.replace("xi_c = 0.7", "xi_c = = 0.7"), encoding="utf-8")
    with pytest.raises(ConfigFileError) as err:
        load(path)
    line = PAPER_TEXT.splitlines().index("xi_c = 0.7") + 1
    assert str(path) in str(err.value) and f"line {line}" in str(err.value)


def test_missing_arm_and_initial_are_errors() -> None:
    """A file without [arm] or without [initial] is rejected naming the table."""
    with pytest.raises(InvalidConfig, match=r"^arm is required"):
        from_dict({})
    d = tomllib.loads(PAPER_TEXT)
    del d["initial"]
    with pytest.raises(InvalidConfig, match=r"^initial is required"):
        from_dict(d)


def test_task_may_be_absent_and_defaults_apply() -> None:
    """Without [task], [strategy] and [simulation] the task is None and defaults are used."""
    d = tomllib.loads(PAPER_TEXT)
    for key in ("task", "strategy", "simulation"):
        del d[key]
    c = from_dict(d)
    assert c.task is None and c.t_end is None
    assert c.strategy == StrategySpec() and c.simulation == SimulationSpec()


# --------------------------------------------------------------------------------------------
# the Python API
# --------------------------------------------------------------------------------------------


def test_section_formulas() -> None:
    """Section area and second moment follow the documented formulas."""
    r = Section.rectangle(height=0.05, width=0.005)
    assert r.second_moment() == pytest.approx(0.05 * 0.005**3 / 12, rel=1e-15)
    assert r.area() == pytest.approx(0.05 * 0.005, rel=1e-15)
    c = Section.circle(0.02)
    assert c.second_moment() == pytest.approx(math.pi * 0.02**4 / 64, rel=1e-15)
    assert c.area() == pytest.approx(math.pi * 0.02**2 / 4, rel=1e-15)
    t = Section.tube(0.03, 0.026)
    assert t.second_moment() == pytest.approx(math.pi * (0.03**4 - 0.026**4) / 64, rel=1e-15)
    assert t.area() == pytest.approx(math.pi * (0.03**2 - 0.026**2) / 4, rel=1e-15)
    with pytest.raises(InvalidConfig, match="direct"):
        Section.direct(1.0, 0.2).area()


def test_material_registry_and_alias() -> None:
    """Registry materials resolve case-insensitively; aluminum is an alias of aluminium."""
    assert Material.named("Aluminum") == Material.named("aluminium") == MATERIALS["aluminium"]
    assert Material.named("steel") == Material(210e9, 7850.0, "steel")
    assert {"steel", "aluminium", "aluminum", "titanium", "carbon_fibre", "brass"} == set(MATERIALS)
    with pytest.raises(InvalidConfig, match="brass"):
        Material.named("unobtainium")


def test_python_api_errors_name_the_field() -> None:
    """Specs built in Python report the field relative to the object, with the value."""
    with pytest.raises(
        InvalidConfig, match=r"^length must be a finite number in \(0, 1000\] \[m\], got -1.0"
    ):
        Link(-1.0, Section.circle(0.01), "steel")
    with pytest.raises(InvalidConfig, match=r"^material is required"):
        Link(1.0, Section.circle(0.01))
    with pytest.raises(InvalidConfig, match=r"^links must contain at least one link"):
        Arm(links=())
    with pytest.raises(InvalidConfig, match=r"^initial.q_deg must have 2 entries"):
        Config(Arm((Link(1.0, Section.circle(0.01), "steel"),) * 2), InitialState((0.0,)))
    with pytest.raises(InvalidConfig, match=r"^task.q_goal_deg must have 1 entry "):
        Config(
            Arm((Link(1.0, Section.circle(0.01), "steel"),)),
            InitialState((0.0,)),
            JointMotion((0.0, 1.0), 1.0),
        )
    with pytest.raises(InvalidConfig, match=r"^feedback must have 2 entries"):
        SimulationSpec(feedback=(1.0,))


def test_motion_tasks_duration_includes_hold() -> None:
    """LinePath/JointMotion take the motion time as `duration`; .duration adds the hold."""
    line = LinePath((1.0, 0.0), 2.0, hold=0.5)
    assert (line.motion_duration, line.hold, line.duration) == (2.0, 0.5, 2.5)
    assert LinePath(goal=(1.0, 0.0), duration=2.0, hold=0.5) == line
    assert JointMotion((0.1,), 1.0, 1.0).duration == 2.0
    assert WaypointPath(((0.0, 1.0), (1.0, 1.0)), (1.0, 2.0), 0.5).duration == 3.5


def test_docs_example_is_the_paper_file(paper: Config) -> None:
    """The complete example in docs/model-file.md loads to the same Config as paper.toml."""
    doc = (EXAMPLES.parent / "docs" / "model-file.md").read_text(encoding="utf-8")
    block = doc.split("## Complete example", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    assert loads(block) == paper


@pytest.mark.parametrize(
    "name", ["paper.toml", "five_joint.toml", "four_link.toml", "two_link_deluca.toml"]
)
def test_packaged_model_files_are_the_examples(name: str) -> None:
    """The copies shipped inside the package (for `flexarm reproduce`) equal examples/."""
    from flexarm.config import packaged_config

    assert packaged_config(name).read_text() == (EXAMPLES / name).read_text()


def test_utf8_byte_order_mark_is_accepted(tmp_path):
    """A model file saved with a UTF-8 BOM (as some Windows editors do) loads like one without."""
    paper = EXAMPLES / "paper.toml"
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbf" + paper.read_bytes())
    assert load(bom).arm == load(paper).arm
    assert loads("\ufeff" + paper.read_text(encoding="utf-8")).arm == load(paper).arm

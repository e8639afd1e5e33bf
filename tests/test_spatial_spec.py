"""The spatial model file (flexarm.spatial.spec): reading, writing, errors, and the command.

A model file and the URDF with the same options are one run: ``flexarm spatial-run
examples/spatial/seven_dof.toml`` writes the trajectories the README's option line writes, byte for
byte; ``import-urdf --spatial`` writes a file that reads back to the model it wrote.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexarm.exceptions import ConfigFileError, InvalidConfig
from flexarm.spatial import spec as sp

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "spatial" / "seven_dof.toml"
SEVEN = ROOT / "examples" / "seven_dof.urdf"

#: One task of each kind, as a model file's [task] table.
TASKS = {
    "line": {"kind": "line", "move": [0.1, 0.0, -0.05], "duration": 0.5, "hold": 0.1},
    "pose": {"kind": "pose", "move": [0.1, 0.0, 0.0], "turn_deg": [0, 10, 0], "duration": 0.5},
    "waypoints": {"kind": "waypoints", "points": [[0.05, 0, 0], [0.05, 0.05, 0]],
                  "durations": [0.3, 0.4], "hold": 0.2},
    "arc": {"kind": "arc", "center": [0.0, -0.1, 0.0], "axis": [0, 0, 1], "angle_deg": 90,
            "duration": 1.0},
    "spline": {"kind": "spline", "points": [[0.05, 0, 0], [0.1, 0.05, 0]], "times": [0.4, 0.9]},
}  # fmt: skip


def _model(task: dict[str, object]) -> dict[str, object]:
    return {"arm": {"urdf": "seven_dof.urdf", "flexible": ["link3:1,1"]}, "task": task}


def test_the_example_reads_in_si_units():
    """The shipped example: degrees in the file, radians in the model; the URDF beside it."""
    m = sp.load(EXAMPLE)
    assert m.urdf.resolve() == SEVEN and m.urdf.is_file()
    assert m.arm.modes == {"link3": 1} and m.arm.gravity == (0.0, 0.0, 0.0)
    assert m.initial.q is not None
    assert np.allclose(np.degrees(m.initial.q), [0, 34.4, 0, -68.8, 0, 45.8, 0], atol=1e-12)
    assert isinstance(m.task, sp.LineMove) and m.task.move == (0.15, 0.1, -0.1)
    assert m.run.strategies == ("pseudoinverse", "vibration", "zvd_shaper", "optimal")
    assert (m.trajectory.rate, m.trajectory.format) == (500.0, "mcap")


@pytest.mark.parametrize("kind", sorted(TASKS))
def test_dumps_then_loads_is_the_identity_for_every_task_kind(kind):
    """load -> dump -> load gives the same model (angles through degrees and back)."""
    import tomli_w

    m = sp.loads(tomli_w.dumps(_model(TASKS[kind])), "m.toml")
    text = sp.dumps(m, "a header line")
    assert text.startswith("# a header line\n")
    assert sp.loads(text, "m.toml") == m
    assert type(m.task) is sp.SPATIAL_TASK_KINDS[kind]


def test_the_example_round_trips():
    m = sp.load(EXAMPLE)
    assert sp.loads(sp.dumps(m), str(EXAMPLE)) == m


def test_the_tasks_start_at_the_tip():
    """Every point of a [task] is an offset from the start tip x0."""
    import tomli_w

    from flexarm.spatial.tasks import from_model

    x0 = np.array([0.3, -0.2, 0.5])
    tasks = {k: from_model(sp.loads(tomli_w.dumps(_model(t))).task, x0) for k, t in TASKS.items()}
    assert np.allclose(tasks["line"].goal, x0 + [0.1, 0.0, -0.05])
    assert np.allclose(tasks["pose"].rotation, [0.0, math.radians(10), 0.0])
    assert np.allclose(tasks["waypoints"].points, x0 + np.array([[0.05, 0, 0], [0.05, 0.05, 0]]))
    assert np.allclose(tasks["arc"].center, x0 + [0.0, -0.1, 0.0])
    assert tasks["arc"].angle == pytest.approx(math.pi / 2, rel=1e-15)
    assert np.allclose(tasks["arc"].path(x0, np.array([0.0, 1.0]))[-1], x0 + [-0.1, -0.1, 0.0])
    assert np.allclose(tasks["spline"].points[-1], x0 + [0.1, 0.05, 0])
    assert tasks["spline"].total == pytest.approx(0.9)


A = '[arm]\nurdf = "a"\n'
T = A + '[task]\nkind = "line"\nmove = [1, 2, 3]\n'


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (A + 'flexibel = ["x"]', 'arm.flexibel is not a valid key (did you mean "flexible"?)'),
        (A + '[tsk]\nkind = "line"', "[tsk] is not a table of a spatial model file (did you mean"),
        ("[initial]\nq_deg = [1]", "arm is required"),
        (A + 'flexible = ["l:a"]', "arm.flexible l:a: expected LINK, LINK:BEND or LINK:BEND,TOR"),
        (A + "gravity = [0, 0]", "arm.gravity must have 3 entries"),
        (A + "damping_ratio = -0.1", "arm.damping_ratio must be a finite number in [0, 1)"),
        (A + "[initial]\nq_deg = [nan]", "initial.q_deg[0] must be a finite number [deg], got nan"),
        (A + '[task]\nkind = "lin"', "task.kind must be one of line, pose, waypoints, arc, spl"),
        (A + "[task]\nmove = [1, 2, 3]", "task.kind is required"),
        (A + '[task]\nkind = "line"\nmove = [1, 2]\nduration = 1', "task.move must have 3 entr"),
        (T + "duration = -1", "task.duration must be a finite number > 0 [s], got -1.0"),
        (T, "task.duration is required"),
        (T + "duration = 1\nturn_deg = [0, 0, 1]", 'task.turn_deg is not a valid key'),
        (A + '[task]\nkind = "waypoints"\npoints = [[0, 0, 1], [1, 1, 1]]\ndurations = [1]',
         "task.durations must have one entry per point (2)"),
        (A + '[task]\nkind = "arc"\ncenter = [0, 0, 0]\naxis = [0, 0, 1]\nangle_deg = "x"\n'
         "duration = 1", "task.angle_deg must be a finite number [deg]"),
        (A + "[run]\nstrategies = []", "run.strategies must be a non-empty"),
        (A + "[run]\ndt = 0", "run.dt must be a finite number > 0 [s]"),
        (A + "[optimal]\nknots = 2", "optimal.knots must be an integer >= 4, got 2"),
        (A + "[optimal]\npeak_speed_deg_s = -3", "optimal.peak_speed_deg_s must be"),
        (A + "[optimal]\nmax_residual = 20", "optimal.max_residual must be a fin"),
        (A + '[trajectory]\nformat = "bag"', 'trajectory.format must be one of "csv"'),
    ],
)  # fmt: skip
def test_a_bad_file_names_the_key_and_the_value(text, needle):
    with pytest.raises(InvalidConfig) as info:
        sp.loads(text, "f.toml")
    assert str(info.value).startswith("f.toml: ")
    assert needle in str(info.value)


def test_bounds_of_the_plan_may_be_none():
    m = sp.loads('[arm]\nurdf = "a"\n[optimal]\npeak_speed_deg_s = inf\nmax_residual = inf')
    assert m.optimal.peak_speed == math.inf and m.optimal.max_residual == math.inf
    assert sp.loads(sp.dumps(m)) == m


def test_a_file_that_is_not_toml_or_not_there_is_a_file_error(tmp_path):
    with pytest.raises(ConfigFileError, match="model file not found"):
        sp.load(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm\n")
    with pytest.raises(ConfigFileError, match="TOML syntax error"):
        sp.load(bad)


def test_the_defaults_are_the_planners_and_the_exporters():
    """The file's defaults are those of the code they feed (stated once each)."""
    import inspect

    from flexarm.spatial.optimal import optimise
    from flexarm.studies import trajectory as tr
    from flexarm.studies.optimal import DEFAULT_MAX_RESIDUAL

    assert sp.TRAJECTORY_FORMATS == tuple(tr.FORMATS)
    assert sp.default(sp.OptimalTable, "max_residual") == DEFAULT_MAX_RESIDUAL
    params = inspect.signature(optimise).parameters
    for name in ("knots", "maxiter", "dt", "damping_ratio"):
        table = sp.RunTable if name == "dt" else sp.ArmTable if name == "damping_ratio" else (
            sp.OptimalTable)  # fmt: skip
        assert sp.default(table, name) == params[name].default, name


def test_spatial_run_defaults_are_the_files():
    """`spatial-run URDF`'s option defaults are the model file's (the CLI cannot import the
    spec at startup, so they are written there too; this keeps them one)."""
    import typer

    from flexarm.cli import app

    command = typer.main.get_command(app).commands["spatial-run"]  # type: ignore[attr-defined]
    options = {p.name: p.default for p in command.params}
    tables = {"knots": sp.OptimalTable, "maxiter": sp.OptimalTable,
              "max_residual": sp.OptimalTable, "robust_stiffness": sp.OptimalTable,
              "dt": sp.RunTable, "damping_ratio": sp.ArmTable,
              "rate": sp.TrajectoryTable, "format_": sp.TrajectoryTable}  # fmt: skip
    for name, table in tables.items():
        assert options[name] == sp.default(table, name.rstrip("_")), name
    gravity = tuple(float(x) for x in options["gravity"].split(","))
    assert gravity == sp.default(sp.ArmTable, "gravity")
    assert options["strategy"] is None and options["q0_deg"] is None  # the file's defaults


def test_the_spatial_spec_imports_no_compiled_code():
    """The command line reads a model file before anything compiles."""
    import subprocess
    import sys

    code = "import sys, flexarm.spatial.spec; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _invoke(args: list[str]):
    from typer.testing import CliRunner

    from flexarm.cli import app

    return CliRunner().invoke(app, args)


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--move", "0.1,0,0"], "--move: the [task] of seven_dof.toml gives the motion"),
        (["--duration", "2", "--hold", "1"], "--duration, --hold: the [task] of seven_dof.toml"),
        (["--q0-deg", "1,2"], "--q0-deg needs 7 angles (one per joint) [deg], got 2"),
        (["--peak-speed", "-1"], "--peak-speed must be a finite number > 0"),
        (["--format", "bag"], 'format must be one of "csv", "yaml", "mcap"'),
        (["--strategy", "nosuch"], "nosuch"),
        (["--knots", "2"], "--knots must be an integer >= 4, got 2"),
        (["--dt", "-1"], "--dt must be a finite number > 0 [s], got -1.0"),
        (["--flexible", "link3:x"], "--flexible link3:x: expected LINK, LINK:BEND"),
    ],
)
def test_spatial_run_of_a_file_refuses_bad_options_before_any_run(tmp_path, monkeypatch, extra,
                                                                   needle):  # fmt: skip
    import flexarm.spatial.run as spatial_run

    pytest.importorskip("yourdfpy")
    runs: list[object] = []
    monkeypatch.setattr(spatial_run, "simulate", lambda *a, **k: runs.append(a))
    out = tmp_path / "o"
    res = _invoke(["spatial-run", str(EXAMPLE), *extra, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert needle in " ".join(res.output.split())
    assert runs == [] and not out.exists()


def test_spatial_run_of_a_file_names_its_keys(tmp_path):
    """A file's own errors name the file and the key; a file with no [task] says to add one."""
    pytest.importorskip("yourdfpy")
    short = tmp_path / "arm.toml"
    text = EXAMPLE.read_text().replace('urdf = "../seven_dof.urdf"', f'urdf = "{SEVEN.as_posix()}"')
    short.write_text(text.replace("q_deg = [0.0, 34.4,", "q_deg = ["))
    res = _invoke(["spatial-run", str(short), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "initial.q_deg needs 7 angles (one per joint) [deg], got 5" in res.output
    i, j = text.index("\n[task]\n"), text.index("\n[run]\n")
    short.write_text(text[:i] + text[j:])
    res = _invoke(["spatial-run", str(short), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "no [task]; add one" in " ".join(res.output.split())
    short.write_text(text.replace(f'"{SEVEN.as_posix()}"', '"nowhere.urdf"'))
    res = _invoke(["spatial-run", str(short), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "URDF not found" in res.output


@pytest.mark.slow
def test_a_model_file_is_the_urdf_with_its_options(tmp_path):
    """`spatial-run FILE` with options over it writes, byte for byte, the trajectories and
    (but the wall time) the summaries of `spatial-run URDF` with the file's settings as
    options; the options given replace the file's (strategies, format, rate)."""
    pytest.importorskip("yourdfpy")
    common = ["--strategy", "pseudoinverse", "--strategy", "vibration", "--format", "csv",
              "--rate", "200", "--no-figures"]  # fmt: skip
    a, b = tmp_path / "a", tmp_path / "b"
    res = _invoke(["spatial-run", str(EXAMPLE), *common, "--out", str(a)])
    assert res.exit_code == 0, res.output
    line = ["--flexible", "link3:1", "--gravity", "0,0,0", "--q0-deg", "0,34.4,0,-68.8,0,45.8,0",
            "--move", "0.15,0.1,-0.1", "--duration", "0.8", "--hold", "0.4"]  # fmt: skip
    res = _invoke(["spatial-run", str(SEVEN), *line, *common, "--out", str(b)])
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir()) and len(names) == 6
    for name in names:
        if name.endswith(".csv"):
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
        elif name.endswith(".json"):
            sa, sb = (json.loads((d / name).read_text()) for d in (a, b))
            sa.pop("wall_time"), sb.pop("wall_time")
            assert sa == sb, name


def test_import_urdf_spatial_writes_a_file_that_reads_back(tmp_path):
    """`import-urdf --spatial`: the URDF by a path relative to the file, the flexible links,
    the start at the URDF's zero and a placeholder line; it reads back to that model."""
    pytest.importorskip("yourdfpy")
    out = tmp_path / "models" / "arm.toml"
    res = _invoke(["import-urdf", str(SEVEN), "--spatial", "--flexible", "link3:1,1",
                   "--flexible", "link5", "--gravity", "0,0,-1.62", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    text = out.read_text()
    assert text.startswith("# flexarm spatial model file of seven_dof.urdf: 7 joints")
    m = sp.load(out)
    assert m.urdf.resolve() == SEVEN.resolve() and not Path(m.arm.urdf).is_absolute()
    assert m.arm.modes == {"link3": (1, 1), "link5": None}
    assert m.arm.gravity == (0.0, 0.0, -1.62) and m.initial.q == (0.0,) * 7
    assert isinstance(m.task, sp.LineMove) and m.run == sp.RunTable()
    bad = _invoke(["import-urdf", str(SEVEN), "--spatial", "--flexible", "link9:1"])
    assert bad.exit_code == 2 and "link9" in bad.output
    planar = _invoke(["import-urdf", str(SEVEN), "--flexible", "link3:1"])
    assert planar.exit_code == 2 and "import it with --spatial" in " ".join(planar.output.split())


def test_a_planar_command_given_a_spatial_file_says_which_command_runs_it():
    from flexarm.config import load

    with pytest.raises(
        InvalidConfig, match="a spatial model file .* run it with flexarm spatial-run"
    ):
        load(EXAMPLE)

"""The ``flexarm`` command line: modes, run, strategies and how bad input is reported.

Everything goes through ``typer.testing.CliRunner`` against :data:`flexarm.cli.app`, except one
subprocess call of the installed ``flexarm`` console script (the entry point itself).

CliRunner catches unexpected exceptions (so "Traceback" never reaches its output); an input
error is therefore checked by its exit code 2 *and* by ``result.exception`` being the
``SystemExit`` of ``typer.Exit``, not some other exception.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.results import Result

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper.toml"
DELUCA = EXAMPLES / "two_link_deluca.toml"

runner = CliRunner()


def invoke(*args: str | Path):
    return runner.invoke(app, [str(a) for a in args])


def assert_input_error(result, *needles: str) -> str:
    """Exit code 2, a single 'error:' line naming ``needles``, no traceback; return the line."""
    out = result.output
    assert result.exit_code == 2, out
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in out
    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got:\n{out}"
    line = lines[0]
    assert line.startswith("error:"), line
    for needle in needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    return line


def write_variant(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def paper_with_link3(key_value: str) -> str:
    """paper.toml with link 3's ``length = 1.0`` line replaced by ``key_value``."""
    text = PAPER.read_text()
    head, sep, tail = text.partition('name = "link3"')
    assert sep, "paper.toml has no link3"
    new_tail, n = re.subn(r"^length = 1\.0$", key_value, tail, count=1, flags=re.M)
    assert n == 1
    return head + sep + new_tail


# --------------------------------------------------------------------------------------------
# flexarm modes
# --------------------------------------------------------------------------------------------


def test_modes_json_paper_link3_clamped_frequencies():
    """`modes --json` on the paper's arm is valid JSON with link 3 at 4.1342 and 25.9088 Hz."""
    r = invoke("modes", PAPER, "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    assert data["arm"] == "paper-3link"
    (link,) = data["links"]
    assert link["link"] == 3
    assert link["kind"] == "clamped-free"
    assert link["frequencies_hz"] == pytest.approx([4.1342, 25.9088], rel=1e-4)


def test_modes_json_paper_locked_joints_equal_clamped_link3():
    """Link 3 is the last (only flexible) link, so the locked-joint arm is its cantilever."""
    data = json.loads(invoke("modes", PAPER, "--json").stdout)
    clamped = data["links"][0]["frequencies_hz"]
    assert len(data["locked_joints_hz"]) == len(clamped) == 2
    assert data["locked_joints_hz"] == pytest.approx(clamped, rel=1e-6)


def test_modes_table_prints_units():
    """The table form of `modes` shows both frequencies with their units (Hz, rad/s)."""
    r = invoke("modes", PAPER)
    assert r.exit_code == 0, r.output
    assert "Hz" in r.stdout
    assert "rad/s" in r.stdout  # "[rad/s]" must not be swallowed as rich markup
    assert "4.1342" in r.stdout and "25.9088" in r.stdout
    assert f"{2 * math.pi * 4.134231524:.4f}" in r.stdout  # omega of mode 1


def test_modes_json_deluca_link_and_locked_frequencies():
    """De Luca's two-link arm: links at 0.48, 1.80 / 2.18, 15.91 Hz; the locked arm differs."""
    r = invoke("modes", DELUCA, "--json")
    assert r.exit_code == 0, r.output
    data = json.loads(r.stdout)
    links = {lk["link"]: lk for lk in data["links"]}
    assert sorted(links) == [1, 2]
    assert all(lk["kind"] == "clamped-mass" for lk in links.values())
    assert [round(f, 2) for f in links[1]["frequencies_hz"]] == [0.48, 1.80]
    assert [round(f, 2) for f in links[2]["frequencies_hz"]] == [2.18, 15.91]
    clamped = sorted(links[1]["frequencies_hz"] + links[2]["frequencies_hz"])
    locked = data["locked_joints_hz"]
    print("De Luca arm, joints locked:", locked)
    assert len(locked) == 4
    assert locked == sorted(locked) and locked[0] > 0
    # a coupled two-link system: every mode moved by more than 1 % from the clamped links'
    for f_lock, f_link in zip(locked, clamped, strict=True):
        assert abs(f_lock - f_link) > 0.01 * f_link, (locked, clamped)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------


def test_typo_key_is_named_with_suggestion(tmp_path):
    """A misspelt key (`lenght`) exits 2 with one line naming it and suggesting `length`."""
    cfg = write_variant(tmp_path, "typo.toml", paper_with_link3("lenght = 1.0"))
    line = assert_input_error(invoke("run", cfg, "--out", tmp_path / "out"), "lenght", "length")
    assert "arm.links[2]" in line  # the field's path survives (no rich markup eats "[2]")
    assert not (tmp_path / "out").exists()


def test_typo_key_in_modes(tmp_path):
    """`modes` reports the same typo the same way (exit 2, one line, no traceback)."""
    cfg = write_variant(tmp_path, "typo.toml", paper_with_link3("lenght = 1.0"))
    assert_input_error(invoke("modes", cfg), "lenght", "length")


@pytest.mark.parametrize(
    ("value", "needle"), [("-1.0", "-1"), ("nan", "nan")], ids=["negative", "nan"]
)
def test_bad_length_value_is_named(tmp_path, value, needle):
    """A negative or NaN link length exits 2 with one line naming the field and the value."""
    cfg = write_variant(tmp_path, "bad.toml", paper_with_link3(f"length = {value}"))
    assert_input_error(invoke("run", cfg, "--out", tmp_path / "out"), "arm.links[2].length", needle)
    assert not (tmp_path / "out").exists()


def test_unknown_strategy(tmp_path):
    """`--strategy nonsense` exits 2 with one line naming it and the valid strategies."""
    line = assert_input_error(
        invoke("run", PAPER, "--strategy", "nonsense", "--out", tmp_path / "out"),
        "nonsense",
        "strategy",
    )
    for name in ("pseudoinverse", "vibration", "vibration_mobility"):
        assert name in line
    assert not (tmp_path / "out").exists()


def test_unknown_override_path(tmp_path):
    """`--set strategy.bogus=1` exits 2 with one line naming `bogus`."""
    assert_input_error(
        invoke("run", PAPER, "--set", "strategy.bogus=1", "--out", tmp_path / "out"), "bogus"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["run", "modes"])
def test_missing_file(tmp_path, command):
    """A missing model file exits 2 with one line saying so and naming the file."""
    missing = tmp_path / "no_such_model.toml"
    assert_input_error(invoke(command, missing), "not found", "no_such_model.toml")


def test_unreachable_line_task_writes_nothing(tmp_path):
    """A line task beyond the arm's reach exits 2 with a workspace message and writes nothing."""
    text = PAPER.read_text()
    text, n = re.subn(
        r"^\[task\]\n(?:.+\n)+",
        '[task]\nkind = "line"\ngoal = [5.0, 0.0]\nduration = 1.0\n',
        text,
        count=1,
        flags=re.M,
    )
    assert n == 1
    cfg = write_variant(tmp_path, "far.toml", text)
    out = tmp_path / "out"
    assert_input_error(invoke("run", cfg, "--out", out), "workspace")
    assert not out.exists() or not any(out.rglob("*"))


# --------------------------------------------------------------------------------------------
# flexarm run
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_run_writes_result_summary_and_figures(tmp_path):
    """`run` writes paper-<strategy>.nc/.csv/.json and PNG figures prefixed the same way."""
    out = tmp_path / "out"
    r = invoke(
        "run", PAPER, "--strategy", "pseudoinverse", "--set", "simulation.t_end=0.2", "--out", out
    )
    assert r.exit_code == 0, r.output
    assert r.exception is None
    for name in ("paper-pseudoinverse.nc", "paper-pseudoinverse.csv", "paper-pseudoinverse.json"):
        assert (out / name).stat().st_size > 0, name
    pngs = sorted((out / "figures").glob("*.png"))
    assert pngs and all(p.stat().st_size > 0 for p in pngs)
    assert all(p.name.startswith("paper-pseudoinverse_") for p in pngs)
    df = pd.read_csv(out / "paper-pseudoinverse.csv")
    assert {"t_s", "q1_rad"} <= set(df.columns)
    assert df["t_s"].iloc[0] == 0.0 and df["t_s"].iloc[-1] == pytest.approx(0.2)
    summary = json.loads((out / "paper-pseudoinverse.json").read_text())
    assert {"vibration", "tracking", "mobility", "effort", "run"} <= set(summary)
    assert summary["run"]["status"] == "completed"
    assert summary["run"]["strategy"] == "pseudoinverse"
    # the metrics as a terminal table, units kept
    assert "max EE vibration [mm]" in r.stdout and "paper: pseudoinverse" in r.stdout
    status = next(ln for ln in r.stdout.splitlines() if ln.startswith("│ status"))
    assert "completed" in status
    # a second strategy into the same --out adds its own files, overwriting none
    r2 = invoke(
        "run", PAPER, "--strategy", "weighted", "--set", "simulation.t_end=0.2", "--out", out
    )
    assert r2.exit_code == 0, r2.output
    assert (out / "paper-pseudoinverse.nc").is_file() and (out / "paper-weighted.nc").is_file()
    assert len(list((out / "figures").glob("*.png"))) == 2 * len(pngs)


def test_run_vibration_mobility_warns_q_zero_once(tmp_path):
    """On the paper's arm Case 3's Q = 0 warning is printed exactly once per run."""
    r = invoke(
        "run",
        PAPER,
        "--strategy",
        "vibration_mobility",
        "--set",
        "simulation.t_end=0.05",
        "--out",
        tmp_path / "out",
        "--no-figures",
    )
    assert r.exit_code == 0, r.output
    assert r.output.count("Q = 0") == 1, r.output
    assert "warning:" in r.output


def test_diverging_run_still_writes_its_files(tmp_path):
    """A diverging run exits 0, says it stopped, and writes a shorter result marked diverged."""
    out = tmp_path / "out"
    t_end = 1.0
    r = invoke(
        "run",
        PAPER,
        "--strategy",
        "vibration",
        "--set",
        "simulation.qd_max_deg_s=60",
        "--set",
        f"simulation.t_end={t_end}",
        "--out",
        out,
        "--no-figures",
    )
    assert r.exit_code == 0, r.output
    assert r.exception is None
    assert r.output.count("exceeds qd_max") == 2  # once in the warning, once in the table
    summary = json.loads((out / "paper-vibration.json").read_text())
    run = summary["run"]
    assert run["status"] == "diverged"
    assert isinstance(run["stop_time_s"], float) and 0 < run["stop_time_s"] < t_end
    assert isinstance(run["stop_reason"], str) and run["stop_reason"]
    res = Result.load(out / "paper-vibration.nc")
    assert res.status == "diverged"
    dt = run["dt_s"]
    assert res.time.size < round(t_end / dt) + 1
    assert res.time[-1] < run["stop_time_s"] + 1e-12
    assert len(pd.read_csv(out / "paper-vibration.csv")) == res.time.size


# --------------------------------------------------------------------------------------------
# flexarm strategies, the console script
# --------------------------------------------------------------------------------------------


def test_strategies_lists_the_paper_strategies():
    """`strategies` lists pseudoinverse, vibration and vibration_mobility with parameters."""
    r = invoke("strategies")
    assert r.exit_code == 0, r.output
    names = set(re.findall(r"^\W*([a-z_]+)\b", r.stdout, flags=re.M))
    assert {"pseudoinverse", "vibration", "vibration_mobility"} <= names
    assert "xi_c" in r.stdout


def test_version_flag_prints_the_version():
    """`flexarm --version` prints "flexarm <version>" and exits 0, also before a command."""
    import flexarm

    for args in (["--version"], ["--version", "modes", str(PAPER)]):
        r = invoke(*args)
        assert r.exit_code == 0, r.output
        assert r.stdout == f"flexarm {flexarm.__version__}\n"
    assert "--version" in invoke("--help").stdout


@pytest.mark.slow
def test_console_script_entry_point():
    """The installed `flexarm` script runs `modes --json` in a fresh process."""
    exe = shutil.which("flexarm") or str(Path(sys.executable).with_name("flexarm"))
    assert Path(exe).exists(), "the flexarm console script is not installed"
    p = subprocess.run(
        [exe, "modes", str(PAPER), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    data = json.loads(p.stdout)
    assert data["links"][0]["frequencies_hz"] == pytest.approx([4.1342, 25.9088], rel=1e-4)


# the package's own __init__ is replaced by an empty module, so that this checks what cli.py
# itself imports, whatever the package imports
_STARTUP_PROBE = """
import sys, types
pkg = types.ModuleType("flexarm")
pkg.__path__ = [sys.argv[1]]
sys.modules["flexarm"] = pkg
import flexarm.cli
try:
    flexarm.cli.app(["--help"])
except SystemExit as exc:
    assert not exc.code, exc.code
heavy = ("numpy", "scipy", "xarray", "pandas", "numba", "matplotlib")
light = ("flexarm.cli", "flexarm.exceptions")
loaded = [m for m in sys.modules if m.split(".")[0] in heavy
          or (m.startswith("flexarm.") and m not in light)]
print("imported:", *sorted(loaded))
"""


def test_cli_module_imports_only_typer_and_rich_at_startup():
    """cli.py imports no numpy/scipy/xarray/numba nor the flexarm core until a command runs."""
    import flexarm

    p = subprocess.run(
        [sys.executable, "-c", _STARTUP_PROBE, str(Path(flexarm.__file__).parent)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert p.returncode == 0, p.stderr
    assert "Usage" in p.stdout
    assert p.stdout.strip().splitlines()[-1] == "imported:"


def test_example_prints_a_packaged_model_file_that_loads(tmp_path):
    """`flexarm example NAME` prints the shipped model file; it loads and equals examples/."""
    listing = invoke("example")
    assert listing.exit_code == 0
    assert {"paper", "five_joint", "two_link_deluca"} <= set(listing.output.split())
    r = invoke("example", "paper")
    assert r.exit_code == 0
    out = tmp_path / "paper.toml"
    out.write_text(r.output, encoding="utf-8")
    from flexarm.config import load

    assert load(out).arm == load(PAPER).arm


def test_example_unknown_name_is_a_one_line_error():
    """An unknown example exits 2 with one line listing the valid names."""
    r = invoke("example", "papr")
    assert r.exit_code == 2
    assert "valid: five_joint, four_link, paper, two_link_deluca" in r.output


@pytest.mark.slow
def test_mat_export_plot_and_report_from_saved_runs(tmp_path):
    """run --format nc,csv,mat; plot and report overlay saved runs; the .mat holds the states."""
    import scipy.io as sio

    runs = tmp_path / "runs"
    for strategy in ("weighted", "pseudoinverse"):
        r = invoke(
            "run",
            PAPER,
            "--strategy",
            strategy,
            "--set",
            "simulation.t_end=0.5",
            "--out",
            runs,
            "--no-figures",
            "--format",
            "nc,csv,mat",
        )
        assert r.exit_code == 0, r.output
    mat = sio.loadmat(runs / "paper-weighted.mat")
    res = Result.load(runs / "paper-weighted.nc")
    assert mat["q"].shape == (res.time.size, 3)
    assert abs(mat["q"] - res.ds["q"].values).max() == 0.0
    assert str(mat["units"]["q"][0, 0][0]) == "rad"
    ncs = sorted(runs.glob("*.nc"))
    p = invoke("plot", *ncs, "--out", tmp_path / "figs", "--format", "png,svg", "--dpi", "80")
    assert p.exit_code == 0, p.output
    assert (tmp_path / "figs" / "ee_vibration.svg").is_file()
    assert (tmp_path / "figs" / "ee_vibration.png").is_file()
    rep = invoke("report", *ncs, "--out", tmp_path / "rep")
    assert rep.exit_code == 0, rep.output
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "paper: weighted" in text and "paper: pseudoinverse" in text
    bad = invoke("plot", tmp_path / "nope.nc", "--out", tmp_path / "x")
    assert bad.exit_code == 2 and "does not exist" in bad.output


def test_a_cold_kernel_cache_is_announced_at_a_terminal(tmp_path, monkeypatch):
    """The first run of a version compiles for a minute: a terminal user is told, once."""
    import io

    from rich.console import Console

    import flexarm.cli as cli
    from flexarm import _jit

    if not _jit.ENABLED:
        pytest.skip("kernels are not compiled (FLEXARM_JIT=0)")
    from flexarm import _aot

    monkeypatch.setattr(_aot, "available", lambda: False)  # as without the install's build
    buf = io.StringIO()
    monkeypatch.setattr(cli, "err_console", Console(file=buf, force_terminal=True, width=300))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    with cli._progress(simulates=False):  # plot and report: nothing is compiled
        pass
    assert buf.getvalue() == ""
    with cli._progress():
        pass
    assert "compiling the simulation kernels" in buf.getvalue()
    assert _jit.cache_dir().startswith(str(tmp_path))
    (Path(_jit.cache_dir()) / "loop-1.py311.nbi").write_bytes(b"")  # a cached kernel
    buf.truncate(0)
    with cli._progress():
        pass
    assert "compiling" not in buf.getvalue()
    (Path(_jit.cache_dir()) / "loop-1.py311.nbi").unlink()  # cold again, but compiled at install
    monkeypatch.setattr(_aot, "available", lambda: True)
    with cli._progress():
        pass
    assert "compiling" not in buf.getvalue()


def test_two_writers_into_one_out_write_their_sets_one_after_the_other(tmp_path):
    """out_lock: a second holder waits until the first has written its whole set."""
    import threading
    import time

    from flexarm.cli import out_lock

    spans: list[tuple[float, float]] = []

    def writer() -> None:
        with out_lock(tmp_path):
            t0 = time.monotonic()
            time.sleep(0.2)
            spans.append((t0, time.monotonic()))

    threads = [threading.Thread(target=writer) for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    (a0, a1), (b0, b1) = sorted(spans)
    assert b0 >= a1  # no overlap


def test_run_writes_its_files_under_the_out_lock(tmp_path, monkeypatch):
    import contextlib

    import flexarm.cli as cli

    held: list[Path] = []

    @contextlib.contextmanager
    def spy(out):
        held.append(out)
        yield

    monkeypatch.setattr(cli, "out_lock", spy)
    res = CliRunner().invoke(
        app,
        [
            "run",
            str(PAPER),
            "--set",
            "simulation.t_end=0.05",
            "--no-figures",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    assert held == [tmp_path]


def test_docs_list_every_registered_strategy():
    """docs/cli.md holds the strategies table as `flexarm strategies` prints it (12, not 3)."""
    import flexarm.strategies  # noqa: F401 - registers them
    from flexarm.strategies.base import available, strategies_markdown

    text = (Path(__file__).resolve().parents[1] / "docs" / "cli.md").read_text()
    assert strategies_markdown() in text
    assert all(f"| `{name}` |" in text for name in available())
    res = CliRunner().invoke(app, ["strategies"])
    assert res.exit_code == 0 and all(name in res.output for name in available())


def test_help_summaries_are_whole_sentences():
    """`flexarm --help` at 80 columns: every command's summary ends with its full stop, uncut."""
    res = CliRunner().invoke(app, ["--help"], terminal_width=80)
    rows = [ln for ln in res.output.splitlines() if ln.startswith("  ") and "  " in ln.strip()]
    assert len(rows) >= 15
    for row in rows:
        assert row.rstrip().endswith(".") and not row.rstrip().endswith("..."), row


def test_tables_fold_at_80_columns_instead_of_cutting_names_and_numbers(tmp_path):
    """rich cut long names and numbers with an ellipsis at 80 columns; they fold now."""
    res = CliRunner().invoke(
        app,
        ["compare", str(PAPER), "--strategies", "pseudoinverse,manipulability_gradient"]
        + ["--set", "simulation.t_end=0.2", "--out", str(tmp_path)],
        terminal_width=80,
    )
    assert res.exit_code == 0, res.output
    assert "…" not in res.output
    assert "manipulability_gradi" in res.output  # folded across lines at worst, never cut

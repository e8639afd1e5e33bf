"""Bad input at the command line: exit 2, one line naming the field or path and the value,
and nothing written.  One row per input (the model file's own table is in test_config.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from flexarm.cli import app

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = str(EXAMPLES / "paper.toml")
FIVE = str(EXAMPLES / "five_joint.toml")

# (id, arguments after the command and model file, expected fragment of the one error line)
RUN_SET = [
    ("typo_key", ["--set", "simulation.dtt=1e-3"], "simulation.dtt is not a valid key"),
    ("negative_length", ["--set", "arm.links[0].length=-1"], "arm.links[0].length must be"),
    ("zero_length", ["--set", "arm.links[0].length=0"], "arm.links[0].length must be"),
    ("huge_length", ["--set", "arm.links[2].length=1e300"], "(0, 1000] [m], got 1e+300"),
    ("huge_modulus", ["--set", "arm.links[2].material.E=1e300"], "material.E must be"),
    ("huge_density", ["--set", "arm.links[2].material.density=1e300"], "material.density"),
    ("nan_density", ["--set", "arm.links[2].material.density=nan"], "material.density"),
    ("huge_section", ["--set", "arm.links[2].section.width=1e9"], "section.width"),
    ("too_many_modes", ["--set", "arm.links[2].modes=1000000000"], "must be <= 100"),
    ("modes_200", ["--set", "arm.links[2].modes=200"], "arm.links[2].modes must be <= 100"),
    ("float_modes", ["--set", "arm.links[2].modes=2.5"], "arm.links[2].modes must be an integer"),
    ("rigid_with_modes", ["--set", "arm.links[0].modes=2"], "must be 0 for a rigid link"),
    ("damping_one", ["--set", "arm.links[2].damping_ratio=1.0"], "damping_ratio"),
    ("negative_hub", ["--set", "arm.links[0].hub_mass=-1"], "arm.links[0].hub_mass"),
    ("huge_payload", ["--set", "arm.payload.mass=1e300"], "arm.payload.mass"),
    ("unknown_material", ["--set", "arm.links[0].material=unobtainium"], "unobtainium"),
    ("bad_shape", ["--set", "arm.links[0].section.shape=hexagon"], "hexagon"),
    ("gravity_size", ["--set", "arm.gravity=[0,0,9.81]"], "arm.gravity"),
    ("truncation", ["--set", "arm.truncation=quadric"], 'did you mean "quadratic"'),
    ("q_size", ["--set", "initial.q_deg=[1,2]"], "initial.q_deg must have 3 entries"),
    ("q_nan", ["--set", "initial.q_deg=[nan,0,0]"], "initial.q_deg"),
    ("qd_string", ["--set", "initial.qd_deg_s=fast"], "initial.qd_deg_s"),
    ("dt_zero", ["--set", "simulation.dt=0"], "simulation.dt must be"),
    ("dt_tiny", ["--set", "simulation.dt=1e-15"], "steps exceeds the limit"),
    ("t_end_huge", ["--set", "simulation.t_end=1e300"], "steps exceeds the limit"),
    ("t_end_below_dt", ["--set", "simulation.t_end=1e-5"], "simulation.t_end must be >= dt"),
    ("scheme", ["--set", "simulation.scheme=euler"], "simulation.scheme"),
    ("feedback_negative", ["--set", "simulation.feedback=[-1,0]"], "simulation.feedback"),
    ("qd_max_zero", ["--set", "simulation.qd_max_deg_s=0"], "simulation.qd_max_deg_s"),
    ("task_kind", ["--set", "task.kind=circle"], "task.kind"),
    ("segment_until", ["--set", "task.segments[0].until=-1"], "task.segments"),
    ("line_without_goal", ["--set", "task.kind=line"], "task"),
    ("unreachable", ["--set", "initial.q_deg=[0,0,0]"], "outside the workspace"),
    ("unknown_strategy", ["--strategy", "vibraton"], "did you mean 'vibration'"),
    ("strategy_param", ["--set", "strategy.xi=0.5"], "strategy.xi is not a parameter"),
    ("xi_negative", ["--set", "strategy.xi_c=-0.5"], "strategy.xi_c must be"),
    ("xi_list_size", ["--set", "strategy.xi_c=[0.5]"], "strategy.xi_c has 1 entries"),
    ("null_damping", ["--set", "strategy.null_damping=-1"], "strategy.null_damping"),
    ("weighted_lam", ["--strategy", "weighted", "--set", "strategy.lam=0"], "strategy.lam"),
    ("limit_negative", ["--set", "limits.qd_deg_s=-5"], "limits.qd_deg_s entries must be > 0"),
    ("limit_size", ["--set", "limits.tau_Nm=[1,2]"], "limits.tau_Nm must have 3 entries"),
    ("limit_key", ["--set", "limits.speed=5"], "limits.speed is not a valid key"),
    ("limit_order", ["--set", "limits.q_min_deg=10", "--set", "limits.q_max_deg=0"], "q_max"),
    ("bad_override", ["--set", "simulation.dt"], "dotted.path=value"),
    ("override_index", ["--set", "arm.links[9].length=1"], "out of range"),
    ("unset_missing", ["--unset", "task.segmnts"], "no such key"),
    ("top_table", ["--set", "simulaton.dt=1e-3"], "[simulaton] is not a valid top-level table"),
    ("result_format", ["--format", "nc,xls"], "--format 'nc,xls': valid formats are nc, csv, mat"),
]


def one_error_line(res, fragment: str) -> None:
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error:")]
    assert len(errors) == 1, res.output
    assert fragment in errors[0], errors[0]
    assert "Traceback" not in res.output


@pytest.mark.parametrize(("args", "fragment"), [pytest.param(a, f, id=i) for i, a, f in RUN_SET])
def test_bad_run_input_is_one_line_and_writes_nothing(tmp_path, args, fragment):
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", PAPER, *args, "--out", str(out)])
    one_error_line(res, fragment)
    assert not out.exists()


OUT_CASES = [
    ("out_is_file", "file", "exists and is not a directory"),
    ("out_under_file", "file/sub", "is a file, not a directory"),
    ("out_proc", "/proc/flexarm", "is under /proc"),
    ("out_sys", "/sys/flexarm", "is under /sys"),
]


@pytest.mark.parametrize("command", ["run", "compare", "sweep"])
@pytest.mark.parametrize(("out", "fragment"), [pytest.param(o, f, id=i) for i, o, f in OUT_CASES])
def test_bad_out_is_refused_before_any_run(tmp_path, command, out, fragment):
    (tmp_path / "file").write_text("keep me")
    target = out if out.startswith("/") else str(tmp_path / out)
    extra = ["--grid", "strategy.xi_c=0.5"] if command == "sweep" else []
    res = CliRunner().invoke(app, [command, PAPER, *extra, "--out", target])
    one_error_line(res, fragment)
    assert (tmp_path / "file").read_text() == "keep me"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_unwritable_out_is_refused(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    res = CliRunner().invoke(app, ["run", PAPER, "--out", str(ro / "x")])
    one_error_line(res, "is not writable")


OTHER = [
    ("compare_unknown", ["compare", PAPER, "--strategies", "wieghted"], "did you mean 'weighted'"),
    ("sweep_grid", ["sweep", PAPER, "--grid", "strategy.xi_c"], "--grid"),
    ("sweep_range", ["sweep", PAPER, "--random", "3", "--range", "strategy.xi_c=1:0"], "--range"),
    ("sweep_random", ["sweep", PAPER, "--random", "3"], "--random needs"),
    ("modes_missing_file", ["modes", "nope.toml"], "nope.toml"),
    ("run_missing_file", ["run", "nope.toml"], "nope.toml"),
    ("five_xi_size", ["run", FIVE, "--set", "strategy.xi_c=[0.5,0.5]"], "strategy.xi_c has 2"),
    ("example_unknown", ["example", "papr"], "is not shipped with flexarm"),
    ("linearize_at", ["linearize", PAPER, "--at", "q=75,-150"], "must be q=Q1,...,Q3 in degrees"),
    ("plot_missing", ["plot", "nope.nc"], "result 'nope.nc' does not exist"),
    ("sweep_key_typo", ["sweep", PAPER, "--grid", "strategy.xi_cc=0.5"], "did you mean 'xi_c'"),
    ("sweep_strategy", ["sweep", PAPER, "--strategies", "wieghted"], "did you mean 'weighted'"),
    ("sweep_twice", ["sweep", PAPER, "--grid", "strategy.xi_c=0.5,0.5"], "twice"),
    ("sweep_set_typo", ["sweep", PAPER, "--set", "simulation.dtt=1"], "simulation.dtt"),
    ("optimal_negative", ["optimal", PAPER, "--peak-speed=-5"], "--peak-speed must be"),
    ("optimal_nan", ["optimal", PAPER, "--peak-speed", "nan"], "got nan"),
    ("optimal_weight", ["optimal", PAPER, "--weights", "1,nan,1"], "--weights[1] must be"),
    ("optimal_zero_w", ["optimal", PAPER, "--weights", "0,0,0"], "must not all be 0"),
]


@pytest.mark.parametrize(("args", "fragment"), [pytest.param(a, f, id=i) for i, a, f in OTHER])
def test_other_bad_inputs(tmp_path, monkeypatch, args, fragment):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, args)
    one_error_line(res, fragment)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_sigterm_while_writing_leaves_no_partial_file(tmp_path):
    """SIGTERM while the files are written: one 'interrupted' line, exit 130, no temp file."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    # reproduce writes for seconds (results, figures, GIFs): the signal lands mid-writing
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from flexarm.cli import main; main()",
            "reproduce",
            "--out",
            str(out),
            "--t-end",
            "1.0",
            "--no-studies",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list(out.glob("*.nc")) and proc.poll() is None:
        time.sleep(0.01)
    assert proc.poll() is None, "reproduce finished before it could be interrupted"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    leftovers = [p for p in out.rglob("*") if ".tmp" in p.name]
    assert leftovers == []


def test_an_interrupt_python_swallowed_is_raised_at_the_next_write(tmp_path):
    """A Ctrl-C or SIGTERM that lands in a weakref callback (numba's compiler runs many) is
    swallowed by Python; the CLI records it without printing it, and the next atomic write
    raises it, once, leaving no file."""
    import subprocess
    import sys

    code = (
        "import weakref\n"
        "from flexarm.cli import _install_interrupt_hooks\n"
        "from flexarm._io import atomic_path\n"
        "_install_interrupt_hooks()\n"
        "class A: pass\n"
        "def cb(_): raise KeyboardInterrupt\n"
        "a = A(); r = weakref.ref(a, cb); del a\n"
        "try:\n"
        "    with atomic_path('a.txt') as p: p.write_text('x')\n"
        "except KeyboardInterrupt:\n"
        "    print('raised')\n"
        "with atomic_path('b.txt') as p: p.write_text('y')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "raised"
    assert "Exception ignored" not in proc.stderr and "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt"]


def test_singular_start_is_reported():
    import warnings

    import flexarm
    from flexarm.config import from_dict, to_dict

    d = to_dict(flexarm.load(PAPER))
    d["initial"]["q_deg"] = [30.0, 180.0, 180.0]  # every link on one line: J has rank 1
    d["strategy"] = {"name": "pseudoinverse"}
    d["simulation"]["t_end"] = 0.05
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.run(from_dict(d), outputs=())
    texts = [str(w.message) for w in caught if issubclass(w.category, flexarm.FlexarmWarning)]
    assert any("at or near a singularity" in t and "sigma_min(J)" in t for t in texts)
    d["initial"]["q_deg"] = [75.0, -150.0, 60.0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.run(from_dict(d), outputs=())
    assert not any("singularity" in str(w.message) for w in caught)


FOUR = EXAMPLES / "four_link.toml"


@pytest.mark.parametrize(("dt", "advice"), [(1.0, "use dt <= 0.0002 s"), (0.05, "0.12 steps")])
def test_a_time_step_that_does_not_resolve_the_model_warns_and_strict_refuses(tmp_path, dt, advice):
    """dt = 1 s and 0.05 s on four_link (modes to 161 Hz): a warning naming a dt; strict: exit 2."""
    import flexarm
    from flexarm.config import from_dict, to_dict
    from flexarm.exceptions import FlexarmWarning, InvalidConfig
    from flexarm.runner import prepare

    d = to_dict(flexarm.load(FOUR))
    d["simulation"].update(dt=dt, t_end=2 * dt)
    with pytest.warns(FlexarmWarning, match="does not resolve the model") as got:
        prepare(from_dict(d))
    assert advice in str(got[0].message)
    d["simulation"]["strict"] = True
    with pytest.raises(InvalidConfig, match="simulation.strict = true"):
        prepare(from_dict(d))
    res = CliRunner().invoke(
        app,
        ["run", str(FOUR), "--set", f"simulation.dt={dt}"]
        + ["--set", "simulation.strict=true", "--out", str(tmp_path / "o")],
    )
    assert res.exit_code == 2 and "use dt <=" in res.output
    assert not (tmp_path / "o").exists()


def test_the_shipped_examples_meet_the_time_step_rule():
    """No example warns: the rule does not cry wolf on the models it ships with."""
    import warnings

    import flexarm
    from flexarm.model import build_cached
    from flexarm.runner import check_resolution

    for path in sorted(EXAMPLES.glob("*.toml")):
        cfg = flexarm.load(path)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_resolution(build_cached(cfg.arm), cfg)


def test_a_deflection_beyond_the_small_deflection_range_warns():
    """A soft link (E / 100) deflects by a third of its length: the run says so."""
    import flexarm
    from flexarm.config import from_dict, to_dict
    from flexarm.exceptions import FlexarmWarning

    d = to_dict(flexarm.load(EXAMPLES / "paper.toml"))
    d["arm"]["links"][2]["material"] = {"E": 7.0e8, "density": 2700.0}
    d["strategy"] = {"name": "pseudoinverse"}
    d["simulation"]["t_end"] = 2.0
    with pytest.warns(FlexarmWarning, match=r"of its length: beyond the small-deflection") as w:
        r = flexarm.run(from_dict(d), outputs=())
    assert r.status == "completed" and len(w) >= 1
    assert "small-deflection" in r.attrs["warnings"]  # kept with the result, for its files


def test_a_run_whose_result_does_not_fit_in_memory_is_refused_before_it_starts(
    tmp_path, monkeypatch
):
    """The result's size is estimated from the schema and refused with the size (exit 2)."""
    from flexarm import runner

    monkeypatch.setattr(runner, "_available_memory", lambda: 1e6)  # 1 MB left
    res = CliRunner().invoke(app, ["run", PAPER, "--out", str(tmp_path / "o")])
    one_error_line(res, "GiB of memory, more than the")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("error", ["ENOSPC", "MemoryError"])
def test_a_full_disk_or_memory_is_one_line_not_a_traceback(tmp_path, monkeypatch, error):
    """A write that fails for lack of space (or memory) ends with one line and exit 1."""
    import errno

    from flexarm.results import Result

    def fail(*a, **k):
        if error == "MemoryError":
            raise MemoryError
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "o" / "x.nc"))

    monkeypatch.setattr(Result, "to_netcdf", fail)
    res = CliRunner().invoke(
        app, ["run", PAPER, "--set", "simulation.t_end=0.05", "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert ("No space left" in res.output) if error == "ENOSPC" else ("out of memory" in res.output)

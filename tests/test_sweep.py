"""`flexarm sweep`: points, executors, failures, interruption and resume, the report."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.studies.sweep import (
    METRICS,
    SweepSpec,
    load_table,
    parse_grid,
    parse_ranges,
    run_chunk,
    split_values,
    sweep,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper.toml"
SHORT = ["simulation.t_end=3.5"]


def spec(**kw) -> SweepSpec:
    grid = parse_grid(["strategy.xi_c=0.4,0.7", "simulation.t_end=3.5", *kw.pop("grid", [])])
    return SweepSpec(grid=grid, strategies=kw.pop("strategies", ["weighted"]), **kw)


def comparable(df: pd.DataFrame) -> pd.DataFrame:
    """The table without what legitimately differs between executions (time, worker)."""
    return df.drop(columns=["wall_s", "worker"]).sort_values("index").reset_index(drop=True)


def test_split_and_parse():
    assert split_values("0.1, 0.2,[1, 2],'a,b'") == ["0.1", "0.2", "[1, 2]", "'a,b'"]
    assert parse_grid(["initial.q_deg=[70, -140, 50],[75, -150, 60]"]) == {
        "initial.q_deg": [[70, -140, 50], [75, -150, 60]]
    }
    assert parse_ranges(["strategy.xi_c=0.2:0.9"]) == {"strategy.xi_c": (0.2, 0.9)}
    for bad in (["xi"], ["k="]):
        with pytest.raises(InvalidConfig, match="--grid"):
            parse_grid(bad)
    for bad in (["k=1"], ["k=2:1"], ["k=a:b"]):
        with pytest.raises(InvalidConfig, match="--range"):
            parse_ranges(bad)


def test_grid_is_a_product_crossed_with_strategies():
    s = SweepSpec(
        grid=parse_grid(["a.b=1,2,3", "c.d=x,y"]), strategies=["pseudoinverse", "weighted"]
    )
    pts = s.points()
    assert len(pts) == 2 * 3 * 2
    assert pts[0] == {"strategy.name": "pseudoinverse", "a.b": 1, "c.d": "x"}
    assert len({tuple(sorted(p.items())) for p in pts}) == len(pts)


def test_random_sampling_is_reproducible_and_stratified():
    ranges = parse_ranges(["strategy.xi_c=0.2:0.9", "simulation.dt=5e-4:2e-3"])
    a = SweepSpec(ranges=ranges, n_random=16, seed=3).points()
    b = SweepSpec(ranges=ranges, n_random=16, seed=3).points()
    c = SweepSpec(ranges=ranges, n_random=16, seed=4).points()
    assert a == b and a != c
    x = np.array([p["strategy.xi_c"] for p in a])
    assert x.min() >= 0.2 and x.max() <= 0.9
    # a Latin hypercube: one sample in each of the 16 equal bins of each range
    bins = np.floor((x - 0.2) / (0.7 / 16)).astype(int)
    assert sorted(bins) == list(range(16))
    with pytest.raises(InvalidConfig, match="--random needs"):
        SweepSpec(n_random=3).points()


def test_failing_run_is_recorded_and_the_sweep_goes_on(tmp_path):
    s = SweepSpec(
        grid=parse_grid(["strategy.xi_c=0.5,-1.0", "simulation.t_end=3.5"]), strategies=["weighted"]
    )
    out = sweep(PAPER, s, tmp_path / "s", workers=1)
    df = out.table
    assert list(df["status"]) == ["completed", "failed"]
    assert "strategy.xi_c must be a finite number > 0" in df.loc[1, "error"]
    assert np.isfinite(df.loc[0, "residual_mm"]) and np.isnan(df.loc[1, "residual_mm"])
    assert (tmp_path / "s" / "sweep.parquet").is_file()


def test_interrupt_then_resume_equals_an_uninterrupted_sweep(tmp_path):
    s = spec(strategies=["pseudoinverse", "weighted"])
    full = sweep(PAPER, s, tmp_path / "full", workers=1)

    calls = []

    def stop_after_first(p):
        calls.append(p.done)
        raise KeyboardInterrupt

    part = sweep(PAPER, s, tmp_path / "part", workers=1, chunk=1, progress=stop_after_first)
    assert part.interrupted and len(part.table) == 1 and part.files == []
    assert not (tmp_path / "part" / "sweep.parquet").exists()
    with pytest.raises(InvalidConfig, match="--resume"):
        sweep(PAPER, s, tmp_path / "part", workers=1)
    rest = sweep(PAPER, s, tmp_path / "part", workers=1, resume=True)
    assert rest.n_skipped == 1 and rest.n_run == full.n_points - 1
    pd.testing.assert_frame_equal(comparable(rest.table), comparable(full.table))


def kill_on_xi_04(items, series):
    """A run function whose worker dies on the point xi_c = 0.4 (a crash, not an error)."""
    if any(p.get("strategy.xi_c") == 0.4 for _, _, _, p in items):
        os._exit(3)
    return run_chunk(items, series)


@pytest.mark.slow
def test_a_killed_worker_loses_no_finished_row(tmp_path):
    s = SweepSpec(
        grid=parse_grid(["strategy.xi_c=0.3,0.4,0.5,0.6", "simulation.t_end=3.5"]),
        strategies=["weighted"],
    )
    out = sweep(PAPER, s, tmp_path / "k", workers=2, chunk=1, run_chunk_fn=kill_on_xi_04)
    df = out.table.set_index("strategy.xi_c")
    assert df.loc[0.4, "status"] == "failed" and "worker died twice" in df.loc[0.4, "error"]
    assert (df.drop(index=0.4)["status"] == "completed").all()
    assert len(df) == 4


@pytest.mark.slow
def test_local_processes_and_a_dask_local_cluster_give_the_same_table(tmp_path):
    s = spec(strategies=["pseudoinverse", "weighted"])
    serial = sweep(PAPER, s, tmp_path / "serial", workers=1)
    procs = sweep(PAPER, s, tmp_path / "procs", workers=2)
    dask = sweep(PAPER, s, tmp_path / "dask", workers=2, scheduler="local")
    assert (procs.executor, dask.executor) == ("processes", "dask")
    for other in (procs, dask):
        pd.testing.assert_frame_equal(comparable(other.table), comparable(serial.table))
    assert set(METRICS) <= set(serial.table.columns)


def test_cli_sweep_and_report(tmp_path):
    runner = CliRunner()
    out = tmp_path / "cli"
    res = runner.invoke(
        app,
        [
            "sweep",
            str(PAPER),
            "--grid",
            "strategy.xi_c=0.4,0.7",
            "--grid",
            "simulation.t_end=3.5",
            "--strategies",
            "weighted,vibration",
            "--workers",
            "1",
            "--out",
            str(out),
            "--csv",
        ],
    )
    assert res.exit_code == 0, res.output
    df = load_table(out)
    assert len(df) == 4 and set(df["status"]) == {"completed", "diverged"}
    assert pd.read_csv(out / "sweep.csv").shape[0] == 4
    again = runner.invoke(
        app,
        ["sweep", str(PAPER), "--grid", "strategy.xi_c=0.4", "--workers", "1", "--out", str(out)],
    )
    assert again.exit_code == 2 and "--resume" in again.output
    rep = runner.invoke(app, ["sweep-report", str(out), "--x", "strategy.xi_c"])
    assert rep.exit_code == 0, rep.output
    assert "| `vibration` | 2 | 0 | 2 |" in rep.output  # both diverged runs counted, not ranked
    assert (out / "sweep_report.md").is_file()
    assert list(out.glob("sweep_residual_mm_strategy.xi_c.png"))
    bad = runner.invoke(app, ["sweep-report", str(out), "--x", "nope"])
    assert bad.exit_code == 2 and "not a swept key" in bad.output


def test_keep_series_writes_one_netcdf_per_run(tmp_path):
    import xarray as xr

    s = SweepSpec(
        grid=parse_grid(["strategy.xi_c=0.4,0.7", "simulation.t_end=0.5"]), strategies=["weighted"]
    )
    out = sweep(PAPER, s, tmp_path / "ks", workers=1, keep_series=True)
    files = sorted((tmp_path / "ks" / "series").glob("*.nc"))
    assert [f.stem for f in files] == sorted(out.table["run_id"])
    with xr.open_dataset(files[0]) as ds:
        assert ds.sizes["time"] == 501 and ds.attrs["strategy"] == "weighted"


def raise_on_xi_04(items, series):
    """A run function that fails unexpectedly (not a flexarm error) on xi_c = 0.4."""
    if any(p.get("strategy.xi_c") == 0.4 for _, _, _, p in items):
        raise RuntimeError("unexpected failure")
    return run_chunk(items, series)


def test_an_unexpected_exception_is_recorded_and_the_sweep_goes_on(tmp_path):
    s = SweepSpec(
        grid=parse_grid(["strategy.xi_c=0.3,0.4,0.5", "simulation.t_end=0.5"]),
        strategies=["weighted"],
    )
    out = sweep(PAPER, s, tmp_path / "u", workers=1, chunk=1, run_chunk_fn=raise_on_xi_04)
    df = out.table.set_index("strategy.xi_c")
    assert df.loc[0.4, "status"] == "failed"
    assert df.loc[0.4, "error"] == "RuntimeError: unexpected failure"
    assert (df.drop(index=0.4)["status"] == "completed").all()


@pytest.mark.parametrize(
    ("grid", "strategies", "match"),
    [
        (["strategy.xi_cc=0.4,0.7"], ["weighted"], "xi_cc is not a parameter"),
        (["strategy.xi_c=0.4"], ["weigthed"], "did you mean 'weighted'"),
        (["simulation.dtt=1e-3"], ["weighted"], "dtt"),
    ],
)
def test_a_misspelt_key_or_strategy_is_an_input_error_before_any_run(
    tmp_path, grid, strategies, match
):
    """A typo in a swept key or a strategy name fails up front: no run, no table."""

    def never(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("a run started")

    s = SweepSpec(grid=parse_grid(grid), strategies=strategies)
    with pytest.raises(InvalidConfig, match=match):
        sweep(PAPER, s, tmp_path / "s", workers=1, run_chunk_fn=never)
    assert not (tmp_path / "s").exists()


def test_duplicate_grid_values_are_refused():
    """Each grid value is one point: a repeated value is an input error, not a merged row."""
    with pytest.raises(InvalidConfig, match="twice"):
        parse_grid(["strategy.xi_c=0.5,0.5"])


def test_a_parameter_a_crossed_strategy_does_not_take_is_left_out_of_its_runs(tmp_path):
    """pseudoinverse crossed with a swept xi_c: its runs complete (one row per point)."""
    s = spec(strategies=["pseudoinverse", "weighted"])
    df = sweep(PAPER, s, tmp_path / "s", workers=1).table
    assert len(df) == 4 and set(df["status"]) == {"completed"}
    assert df["run_id"].nunique() == 4


def test_cli_sweep_set_fixes_an_override_for_every_point(tmp_path):
    """`sweep --set KEY=V` applies to every point, as `run --set` does."""
    out = tmp_path / "sw"
    res = CliRunner().invoke(
        app,
        ["sweep", str(PAPER), "--grid", "strategy.xi_c=0.4", "--set", "simulation.t_end=0.5"]
        + ["--workers", "1", "--keep-series", "--out", str(out)],
    )
    assert res.exit_code == 0, res.output
    (series,) = (out / "series").glob("*.nc")
    from flexarm.results import Result

    assert np.isclose(Result.load(series).time[-1], 0.5)  # the run ended at the --set t_end
    bad = CliRunner().invoke(
        app, ["sweep", str(PAPER), "--set", "simulation.dtt=1", "--out", str(tmp_path / "b")]
    )
    assert bad.exit_code == 2 and "dtt" in bad.output


def test_a_column_of_mixed_types_is_written_as_text(tmp_path):
    """--grid 'strategy.xi_c=0.5,[0.5,0.3]' (valid on five_joint): one text column, every row."""
    five = EXAMPLES / "five_joint.toml"
    s = SweepSpec(grid=parse_grid(["strategy.xi_c=0.5,[0.5,0.3,0.4]", "simulation.t_end=0.2"]))
    df = sweep(five, s, tmp_path / "s", workers=1).table
    assert len(df) == 2 and all(isinstance(v, str) for v in df["strategy.xi_c"])
    assert sorted(v.replace("\n", "").replace(" ", "") for v in df["strategy.xi_c"]) == [
        "0.5",
        "[0.5,0.3,0.4,]",
    ]
    assert load_table(tmp_path / "s" / "sweep.parquet").shape[0] == 2


def test_a_corrupt_part_is_set_aside_and_its_points_run_again(tmp_path):
    """A truncated Parquet part (a crash mid-write) does not kill --resume."""
    s = spec(grid=["simulation.dt=1e-3"])
    first = sweep(PAPER, s, tmp_path / "s", workers=1, chunk=1)
    parts = sorted((tmp_path / "s" / "parts").glob("part-*.parquet"))
    lost = len(pd.read_parquet(parts[0]))
    parts[0].write_bytes(parts[0].read_bytes()[:20])
    with pytest.warns(FlexarmWarning, match="cannot be read"):
        again = sweep(PAPER, s, tmp_path / "s", workers=1, resume=True)
    assert again.n_run == lost and len(again.table) == len(first.table)
    assert list((tmp_path / "s" / "parts").glob("*.unreadable"))


def test_resume_of_another_sweep_is_refused(tmp_path):
    """--resume with a changed grid would merge two sweeps into one table."""
    sweep(PAPER, spec(), tmp_path / "s", workers=1)
    other = spec(grid=["simulation.dt=5e-4"])
    with pytest.raises(InvalidConfig, match="holds another sweep .its grid differ"):
        sweep(PAPER, other, tmp_path / "s", workers=1, resume=True)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({}, "nothing to sweep"),
        ({"grid": {"a.b": list(range(400)), "c.d": list(range(400))}}, "more than 100000"),
    ],
)
def test_an_empty_or_huge_sweep_is_refused_before_its_points_are_built(kw, match):
    with pytest.raises(InvalidConfig, match=match):
        SweepSpec(**kw).points()


def test_zero_workers_is_refused(tmp_path):
    with pytest.raises(InvalidConfig, match="--workers must be >= 1"):
        sweep(PAPER, spec(), tmp_path / "s", workers=0)


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_kill_9_of_a_sweep_leaves_no_worker_behind(tmp_path):
    """The workers (and the resource tracker) exit when the sweep's process is killed."""
    import signal
    import subprocess
    import sys
    import time

    def group(pgid: int) -> list[int]:
        pids = []
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                pids.append(int(stat.parent.name))
        return pids

    cmd = [sys.executable, "-m", "flexarm.cli", "sweep", str(PAPER), "--workers", "2"]
    cmd += ["--grid", "strategy.xi_c=" + ",".join(f"0.{k}" for k in range(1, 10))]
    cmd += ["--out", str(tmp_path / "s")]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while len(group(proc.pid)) < 3 and time.monotonic() < deadline:  # the sweep + 2 workers
        time.sleep(0.2)
    assert len(group(proc.pid)) >= 3, "the workers did not start"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 20
    while group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = group(proc.pid)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert left == []

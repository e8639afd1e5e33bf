"""`flexarm compare`: one table from the runs, verdicts computed from it, files written."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.metrics import summarize
from flexarm.studies.compare import compare, locked_residual, markdown_table, verdict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def paper_cmp(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmp")
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    return compare(cfg, ["pseudoinverse", "vibration", "weighted"], out), out


def test_table_rows_come_from_the_runs(paper_cmp):
    cmp, _ = paper_cmp
    df = cmp.table
    assert list(df.index) == ["pseudoinverse", "vibration", "weighted"]
    for name, r in cmp.results.items():
        s = summarize(r)
        assert df.loc[name, "max_ee_mm"] == pytest.approx(
            1e3 * s["vibration"]["max_ee_deflection_m"]
        )
        assert df.loc[name, "peak_qd_deg_s"] == pytest.approx(s["mobility"]["peak_qd_deg_s"])
    assert df.loc["vibration", "status"].startswith("diverged at 1.8")
    assert not df.loc["vibration", "completed"]
    assert math.isnan(df.loc["vibration", "residual_mm"])  # it never reached the rest phase


def test_diverged_metrics_are_marked(paper_cmp):
    cmp, _ = paper_cmp
    md = markdown_table(cmp.table)
    row = next(line for line in md.splitlines() if line.startswith("| `vibration`"))
    assert row.count("†") >= 5
    assert "covers the run up to its stop" in md
    assert any("`vibration` did not complete: diverged" in s for s in cmp.findings)


@pytest.mark.filterwarnings("ignore::flexarm.FlexarmWarning")
def test_locked_residual_is_the_free_vibration_bound():
    """Locked at rest with the links bent, the end-effector amplitude is |J_delta P| |eta|."""
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    r = flexarm.run(cfg, outputs=("kinematics",))
    k = 1500
    amp = locked_residual(r, k)
    assert amp > 0
    # the EE vibration a locked arm shows never exceeds the bound: compare with the
    # prescribed-joint (locked) simulation from that state
    from flexarm.config import to_dict

    d = to_dict(cfg)
    q = np.degrees(r.ds["q"].values[k]).tolist()
    d["initial"] = {"q_deg": q, "qd_deg_s": [0.0] * 3}
    d["task"] = {"kind": "joint", "q_goal_deg": q, "duration": 2.0, "hold": 0.0}
    d["simulation"]["t_end"] = 2.0
    built = flexarm.build(flexarm.from_dict(d))
    res = flexarm.simulate(
        built,
        flexarm.runner.start_task(built, flexarm.from_dict(d)),
        None,
        np.radians(q),
        np.zeros(3),
        flexarm.from_dict(d).simulation,
        phi0=r.ds["phi"].values[k],
        phid0=r.ds["phid"].values[k],
        outputs=("kinematics",),
    )
    ee = np.linalg.norm(res.ds["deflection_ee"].values, axis=1)
    # undamped bound over damped motion, and the bound is attained to within 20 %
    assert ee.max() <= amp * 1.001
    assert ee.max() >= 0.8 * amp


def test_the_five_joint_findings_follow_the_numbers():
    """On the five-joint arm weighted lowers the peak and RMS vibration but raises the residual.

    The findings say what the numbers say: "raises" names the residual only.
    """
    cfg = flexarm.load(EXAMPLES / "five_joint.toml")
    cmp = compare(cfg, ["pseudoinverse", "weighted"])
    df = cmp.table
    w, p = df.loc["weighted"], df.loc["pseudoinverse"]
    assert w["max_ee_mm"] < p["max_ee_mm"] and w["rms_ee_mm"] < p["rms_ee_mm"]
    assert w["residual_mm"] > 1.5 * p["residual_mm"]  # measured: 0.0054 vs 0.0025 mm
    said = [s for s in cmp.findings if s.startswith("`weighted` raises the vibration")]
    assert len(said) == 1
    assert "residual vibration after the motion" in said[0]
    assert "peak end-effector vibration" not in said[0] and "RMS" not in said[0]


def test_verdict_on_a_table():
    df = pd.DataFrame(
        {
            "status": ["completed", "completed", "diverged at 1 s"],
            "completed": [True, True, False],
            "max_ee_mm": [2.0, 4.0, 1.0],
            "rms_ee_mm": [1.0, 2.0, 0.5],
            "residual_mm": [1.0, 0.5, math.nan],
            "peak_qd_deg_s": [50.0, 40.0, 900.0],
            "qd_after_1s_deg_s": [20.0, 0.1, math.nan],
            "limit": ["", "", ""],
        },
        index=["pseudoinverse", "other", "bad"],
    )
    found = verdict(df)
    assert any(s.startswith("`other` raises the vibration") and "4 vs 2" in s for s in found)
    assert "Best peak end-effector vibration: `pseudoinverse` (2 mm)." in found  # bad excluded
    assert any(s.startswith("`pseudoinverse` leaves the joints moving") for s in found)
    assert any(s.startswith("`bad` did not complete") for s in found)


def test_cli_compare_writes_table_report_and_figure(tmp_path):
    out = tmp_path / "c"
    res = CliRunner().invoke(
        app,
        [
            "compare",
            str(EXAMPLES / "paper.toml"),
            "--strategies",
            "pseudoinverse,weighted",
            "--out",
            str(out),
            "--set",
            "simulation.t_end=3.5",
        ],
    )
    assert res.exit_code == 0, res.output
    assert {p.name for p in out.iterdir()} >= {"compare.csv", "compare.md", "figures"}
    assert (out / "figures" / "compare.png").stat().st_size > 10_000
    df = pd.read_csv(out / "compare.csv", index_col="strategy")
    assert list(df.index) == ["pseudoinverse", "weighted"]
    md = (out / "compare.md").read_text()
    assert "## Findings" in md and "`weighted`" in md
    # the optimal rows are on by default, and left out with the reason when they cannot be
    assert "No `optimal` row: the runs end before one second after the motion" in md


def test_cli_compare_unknown_strategy_is_an_input_error(tmp_path):
    res = CliRunner().invoke(
        app,
        [
            "compare",
            str(EXAMPLES / "paper.toml"),
            "--strategies",
            "pseudoinverse,wieghted",
            "--out",
            str(tmp_path / "x"),
        ],
    )
    assert res.exit_code == 2
    assert "did you mean 'weighted'" in res.output
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_compare_gains_an_optimal_row_when_asked():
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    # vibration first: it diverges at 1.83 s, and the optimal rows must not take its short run
    # for the length of every run
    cmp = compare(cfg, ["vibration", "pseudoinverse", "weighted"], optimal=True)
    df = cmp.table
    assert set(df.index) == {"vibration", "pseudoinverse", "weighted", "optimal", "plan_feedback"}
    assert df.loc["optimal", "status"] == "completed"
    # on the plant the plan was made for, the feedback leaves the plan as it is
    for key in ("residual_mm", "rms_ee_mm"):
        assert df.loc["plan_feedback", key] == pytest.approx(df.loc["optimal", key], rel=1e-4)
    assert df.loc["optimal", "residual_mm"] < 0.05 * df.loc["pseudoinverse", "residual_mm"]
    assert df.loc["optimal", "peak_qd_deg_s"] <= df.loc["pseudoinverse", "peak_qd_deg_s"] * 1.001
    assert any("`optimal`" in s and "residual" in s for s in cmp.findings)

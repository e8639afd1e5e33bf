"""Tests of flexarm.report: metrics table, paper column, figure links, data-driven diagnostics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.metrics import summarize
from flexarm.report import PAPER_RESULTS, classify_peak, format_table, write_report
from flexarm.results import Result

ALGO = "an algorithmic singularity of the vibration task, not a kinematic singularity"
KINE = "a kinematic singularity, not an algorithmic singularity of the vibration task"


@pytest.fixture
def cases(synthetic_result, diverged_result):
    return {"Case 2": synthetic_result, "Case 3": diverged_result}


@pytest.fixture
def report_text(cases, tmp_path):
    figs = tmp_path / "out" / "figs"
    figs.mkdir(parents=True)
    (figs / "ee.png").write_bytes(b"png")
    (figs / "stick 1.png").write_bytes(b"png")
    sums = {k: summarize(r) for k, r in cases.items()}
    path = write_report(
        cases,
        sums,
        tmp_path / "out",
        {"End-effector vibration": figs / "ee.png", "Stick figures": figs / "stick 1.png"},
        sections=[("Why Q = 0", "Q vanishes because ..."), ("Cause of the spike", "Because.")],
    )
    assert path == tmp_path / "out" / "report.md"
    return path.read_text(encoding="utf-8")


def _table_rows(text):
    return [ln for ln in text.splitlines() if ln.startswith("| Case")]


def test_report_has_metrics_table_with_paper_column(report_text):
    """report.md has the metrics table: header with 'paper', one row per case, paper text."""
    header = next(ln for ln in report_text.splitlines() if ln.startswith("| case | max EE"))
    assert header.rstrip().endswith("| paper |") and "peak joint speed [deg/s]" in header
    rows = _table_rows(report_text)
    metric_rows = [r for r in rows if r.count("|") == header.count("|")]
    assert sum(r.startswith("| Case 2 |") for r in metric_rows) == 1
    assert sum(r.startswith("| Case 3 |") for r in metric_rows) == 1
    case2 = next(r for r in metric_rows if r.startswith("| Case 2 |"))
    assert PAPER_RESULTS["Case 2"] in case2
    assert "812.3 (joint 2, t = 2.410 s)" in case2  # peak joint speed [deg/s]
    assert "1.701" in case2  # max EE vibration [mm]


def test_report_links_figures_relatively(report_text):
    """Figures are embedded with paths relative to the report (spaces in <...>)."""
    assert "![End-effector vibration](figs/ee.png)" in report_text
    assert "![Stick figures](<figs/stick 1.png>)" in report_text


def test_report_sections_in_order(report_text):
    """Title, parameters, metrics, figures, caller sections, diagnostics appear in this order."""
    keys = [
        "# flexarm report: synthetic 3R",
        "## Run parameters",
        "## Headline metrics",
        "## Figures",
        "## Why Q = 0",
        "Q vanishes because ...",
        "## Cause of the spike",
        "## Diagnostics",
    ]
    pos = [report_text.index(k) for k in keys]
    assert pos == sorted(pos)
    assert "`rk4`" not in report_text and "| rk4 |" in report_text
    assert '`{"k_v": 5.0, "xi_c": 0.7}`' in report_text
    assert "flexarm version: 0.1.0" in report_text


def test_report_diagnostics_sentence_from_data(report_text, synthetic_result):
    """The diagnostics classify the synthetic spike as algorithmic, with the data's percentages."""
    run = summarize(synthetic_result)["run"]
    pct = f"{100 * run['at_peak_qd']['coupling_over_median']:.3g} %"
    assert f"collapsed to {pct} of its median" in report_text
    assert ALGO in report_text
    assert "The mobility term eps2 had no effect" in report_text and "Max rank_Q = 2" in report_text
    assert "eps2_ineffective =" not in report_text  # no flag leaks as code
    assert "Q vanished identically" in report_text  # the run's recorded warning


def test_report_states_divergence_with_time_and_reason(report_text):
    """A diverged case is reported with its stop time and reason, in the table and the text."""
    rows = _table_rows(report_text)
    row3 = next(r for r in rows if r.startswith("| Case 3 |") and "diverged" in r)
    assert "diverged at t = 2.000 s: joint speed exceeded 1e3 rad/s" in row3
    assert "The run diverged at t = 2.000 s (joint speed exceeded 1e3 rad/s)" in report_text


def test_kinematic_singularity_is_classified_as_such(make_synthetic, synthetic_spec):
    """If sigma_min collapses at the peak while the coupling does not, the verdict is kinematic."""
    ds = make_synthetic()
    t = ds["time"].values
    g = np.exp(-(((t - synthetic_spec["spike_time"]) / 0.05) ** 2))
    ds["coupling"] = ds["coupling"] * 0 + 1.0
    ds["sigma_min"] = ds["sigma_min"] * (1 - 0.95 * g)
    kind, sentence = classify_peak(summarize(Result(ds)))
    assert kind == "kinematic"
    assert KINE in sentence and ALGO not in sentence


def test_no_singularity_and_missing_coupling(make_synthetic):
    """Flat coupling and sigma_min -> 'none'; all-NaN coupling is said to be not computed."""
    ds = make_synthetic()
    ds["coupling"] = ds["coupling"] * 0 + 1.0
    assert classify_peak(summarize(Result(ds)))[0] == "none"
    ds["coupling"] = ds["coupling"] * np.nan
    kind, sentence = classify_peak(summarize(Result(ds)))
    assert kind == "none" and "not computed by this strategy" in sentence


def test_nan_coupling_at_peak_is_not_called_uncomputed(diverged_result):
    """Coupling NaN only at the peak time (t = 0 here) is 'not available', not 'not computed'."""
    s = summarize(diverged_result)
    assert s["mobility"]["peak_qd_time_s"] == 0.0
    kind, sentence = classify_peak(s)
    assert "not available (NaN) at that time" in sentence and "not computed" not in sentence


def test_format_table_rows_and_paper_option(synthetic_result, diverged_result):
    """format_table: header, separator, one row per case; paper={} drops the paper column."""
    sums = {"Case 2": summarize(synthetic_result), "Case 3": summarize(diverged_result)}
    lines = format_table(sums).splitlines()
    assert len(lines) == 4 and lines[1].startswith("|---")
    assert "paper" in lines[0] and PAPER_RESULTS["Case 3"] in lines[3]
    plain = format_table(sums, paper={}).splitlines()
    assert "paper" not in plain[0] and plain[0].count("|") == lines[0].count("|") - 1
    custom = format_table({"Case 2": sums["Case 2"]}, paper={"case 2": "spike"}).splitlines()
    assert custom[2].endswith("| spike |")
    assert math.isnan(sums["Case 3"]["vibration"]["residual_vibration_m"])
    assert "| n/a |" in lines[3]
    # the diverged case's metrics are marked, the completed case's are not
    assert lines[3].count("†") >= 5 and "†" not in lines[2]


def test_report_written_atomically_without_leftovers(cases, tmp_path):
    """write_report computes missing summaries and leaves only report.md in the directory."""
    path = write_report(cases, None, tmp_path, {})
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]
    assert path.read_text().count("| Case") >= 2

"""`flexarm reproduce`, end to end on a short horizon: every file, the report, the progress bars.

The full reproduction (three cases, MATLAB-pinv case, sensitivity sweep, five-joint arm,
figures, two GIFs, report.md) runs ONCE, through the CLI, in a module-scoped fixture; the
tests below only read what it wrote.
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from flexarm.cli import app
from flexarm.results import Result
from flexarm.studies.reproduce import CASES, PAPER_CASES, reproduce

T_END = 0.2

CASE_LABELS = [c.label for c in PAPER_CASES]
MATLAB_LABEL = "Case 3 with MATLAB-style pinv"

EXPECTED_FILES = [
    *(
        f"{k}.{ext}"
        for k in ("case1", "case2", "case3", "flexarm_weighted")
        for ext in ("nc", "csv", "json")
    ),
    "case3_matlab_pinv.nc",
    "case3_matlab_pinv.csv",
    "sensitivity.csv",
    *(
        f"five_joint_{s}.{ext}"
        for s in ("vibration", "vibration_mobility")
        for ext in ("nc", "csv")
    ),
    "summary.json",
    "report.md",
    *(
        f"figures/{n}.png"
        for n in (
            "ee_vibration",
            "tracking_errors",
            "joint_speeds",
            "joint_angles",
            "joint_torques",
            "ee_path",
            "manipulability",
            "sensitivity_xi_c",
            "case3_matlab_pinv",
            "five_joint",
        )
    ),
    *(f"figures/{kind}_{i}.png" for kind in ("stick_figures", "diagnostics") for i in (1, 2, 3, 4)),
    "figures/arm_case1.gif",
    "figures/arm_case3.gif",
]


@pytest.fixture(scope="module")
def rep(tmp_path_factory):
    """Run `flexarm reproduce --out DIR --t-end 0.2` once; (result, out dir, seconds)."""
    out = tmp_path_factory.mktemp("reproduce") / "rep"
    t0 = time.perf_counter()
    result = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--t-end", str(T_END)])
    seconds = time.perf_counter() - t0
    print(f"flexarm reproduce --t-end {T_END}: {seconds:.1f} s")
    return result, out, seconds


@pytest.fixture(scope="module")
def report(rep) -> str:
    return (rep[1] / "report.md").read_text()


@pytest.mark.slow
def test_reproduce_exits_cleanly(rep):
    """`reproduce` exits 0 without an exception and names its report."""
    result, out, _ = rep
    assert result.exit_code == 0, result.output
    assert result.exception is None, repr(result.exception)
    assert "report:" in result.stdout and "report.md" in result.stdout


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPECTED_FILES)
def test_reproduce_writes_every_file(rep, name):
    """Each expected output file exists and is not empty."""
    path = rep[1] / name
    assert path.is_file(), f"{name} missing"
    assert path.stat().st_size > 0, f"{name} is empty"


@pytest.mark.slow
def test_reproduce_reports_the_number_of_files_it_wrote(rep):
    """The 'wrote N files' line counts exactly the files in the output directory."""
    result, out, _ = rep
    m = re.search(r"wrote (\d+) files to", result.stdout)
    assert m, result.stdout
    on_disk = [p for p in out.rglob("*") if p.is_file()]
    assert int(m.group(1)) == len(on_disk), sorted(str(p.relative_to(out)) for p in on_disk)


@pytest.mark.slow
def test_reproduce_images_are_images(rep):
    """The PNGs and GIFs carry their formats' signatures."""
    figs = rep[1] / "figures"
    for p in figs.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p.name
    for p in figs.glob("*.gif"):
        assert p.read_bytes()[:6] in (b"GIF87a", b"GIF89a"), p.name


@pytest.mark.slow
def test_reproduce_results_honour_t_end(rep):
    """--t-end shortens every case: the saved results end at 0.2 s and load back."""
    out = rep[1]
    for key in (
        "case1",
        "case2",
        "case3",
        "case3_matlab_pinv",
        "five_joint_vibration",
        "five_joint_vibration_mobility",
    ):
        res = Result.load(out / f"{key}.nc")
        assert res.time[0] == 0.0
        assert res.time[-1] == pytest.approx(T_END), key
        df = pd.read_csv(out / f"{key}.csv")
        assert {"t_s", "q1_rad"} <= set(df.columns)
        assert len(df) == res.time.size


@pytest.mark.slow
def test_reproduce_case_summaries(rep):
    """caseN.json and summary.json hold the documented groups for the paper's cases."""
    out = rep[1]
    for key, strategy in (
        ("case1", "pseudoinverse"),
        ("case2", "vibration"),
        ("case3", "vibration_mobility"),
    ):
        s = json.loads((out / f"{key}.json").read_text())
        assert {"vibration", "tracking", "mobility", "effort", "run"} <= set(s)
        assert s["run"]["strategy"] == strategy
        assert s["run"]["t_end_s"] == pytest.approx(T_END)
    allsum = json.loads((out / "summary.json").read_text())
    assert set(CASE_LABELS) | {MATLAB_LABEL} <= set(allsum)


@pytest.mark.slow
def test_reproduce_sensitivity_csv(rep):
    """sensitivity.csv has one row per swept value: 5 xi_c, 3 dt, 3 damping ratios."""
    df = pd.read_csv(rep[1] / "sensitivity.csv")
    assert df["parameter"].value_counts().to_dict() == {"xi_c": 5, "dt_s": 3, "damping_ratio": 3}
    assert {"status", "peak_qd_deg_s", "max_ee_vibration_mm"} <= set(df.columns)


@pytest.mark.slow
def test_report_images_exist(rep, report):
    """Every image report.md references exists next to it, including both GIFs."""
    refs = re.findall(r"!\[[^\]]*\]\(([^)\s]+)\)", report)
    assert refs
    for ref in refs:
        assert (rep[1] / ref).is_file(), ref
    assert {
        "figures/arm_case1.gif",
        "figures/arm_case3.gif",
        "figures/sensitivity_xi_c.png",
        "figures/case3_matlab_pinv.png",
        "figures/five_joint.png",
    } <= set(refs)


def _section(report: str, heading: str) -> str:
    m = re.search(rf"^## {re.escape(heading)}.*?\n(.*?)(?=^## |\Z)", report, flags=re.M | re.S)
    assert m, heading
    return m.group(1)


@pytest.mark.slow
def test_study_figures_sit_in_their_sections_with_their_numbers(rep, report):
    """The MATLAB-pinv figure is in the Q = 0 section, the five-joint one in its section, each
    followed by a sentence whose numbers are the runs' own (summary.json, the five-joint CSV)."""
    out = rep[1]
    q0 = _section(report, "The Q = 0 degeneracy")
    assert "![Case 3 with MATLAB-style pinv beside Case 3](figures/case3_matlab_pinv.png)" in q0
    summary = json.loads((out / "summary.json").read_text())
    sm, s3 = summary[MATLAB_LABEL], summary[CASE_LABELS[2]]
    sentence = q0.split("figures/case3_matlab_pinv.png)")[1]
    assert f"rank(Q) reaches {sm['run']['max_rank_Q']} where flexarm's stays at 0" in sentence
    em = 1e3 * sm["tracking"]["max_err_nominal_m"]
    assert f"the nominal tracking error grows to {em:.3g} mm" in sentence
    assert f"({1e3 * s3['tracking']['max_err_nominal_m']:.3g} mm" in sentence
    five = _section(report, "Where the mobility term does work")
    assert "(figures/five_joint.png)" in five
    vib, mob = (
        Result.load(out / f"five_joint_{n}.nc") for n in ("vibration", "vibration_mobility")
    )
    from flexarm.metrics import summarize

    rv, rm = (summarize(r)["mobility"]["rms_qd_norm_deg_s"] for r in (vib, mob))
    verb = "lowers" if rm < rv else "raises"
    assert f"eps2 {verb} the RMS norm of q' from {rv:.1f} to {rm:.1f} deg/s" in five


@pytest.mark.slow
def test_report_metrics_table_has_paper_column(report):
    """The headline table has a 'paper' column and one full row per paper case."""
    lines = report.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| case | max EE vibration"))
    cells = [c.strip() for c in lines[start].strip("|").split("|")]
    assert cells[-1] == "paper"
    table = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        table.append(ln)
    for label in CASE_LABELS:
        row = next(ln for ln in table if ln.startswith(f"| {label} |"))
        assert len(row.strip("|").split("|")) == len(cells), row
        assert row.rstrip().rstrip("|").strip().split("|")[-1].strip(), "empty paper cell"
    # flexarm's fourth row: no claim of the paper beside it, and it completed (no dagger)
    row = next(ln for ln in table if ln.startswith("| flexarm: weighted |"))
    assert row.rstrip().endswith("| - |") and "†" not in row and "| completed |" in row


@pytest.mark.slow
@pytest.mark.parametrize(
    "heading",
    [
        "The Q = 0 degeneracy",
        "The Case 2 joint-speed spike",
        "Parameters chosen where the paper gives none",
        "Where the mobility term does work: a five-joint arm",
    ],
)
def test_report_sections(report, heading):
    """report.md has the analysis section (a '## ' heading) and it is not empty."""
    m = re.search(rf"^## {re.escape(heading)}.*\n+(.+)", report, flags=re.M)
    assert m, heading
    assert m.group(1).strip()


@pytest.mark.slow
def test_report_tables_are_well_formed(report):
    """Every Markdown table in report.md has as many cells per row as its header."""
    blocks: list[list[str]] = []
    prev = False
    for ln in report.splitlines():
        is_row = ln.startswith("|")
        if is_row and not prev:
            blocks.append([])
        if is_row:
            blocks[-1].append(ln)
        prev = is_row
    assert len(blocks) >= 4
    for block in blocks:
        widths = {len(re.split(r"(?<!\\)\|", ln.strip())[1:-1]) for ln in block}
        assert len(widths) == 1, "\n".join(block)


def test_sensitivity_figure_marks_diverged_runs():
    """The report's sensitivity figure (reproduce.sensitivity_figure) never draws a diverged
    run's peak joint speed (where the divergence bound cut it) as a value: a red x on the
    axes' edge marks it, with a legend entry, and the stop times are shown below."""
    from flexarm.studies.reproduce import sensitivity_figure

    def row(xi, status, peak, stop):
        return {
            "study": "Case 2 vs xi_c",
            "parameter": "xi_c",
            "value": xi,
            "strategy": "vibration",
            "status": status,
            "stop_time_s": stop,
            "peak_qd_deg_s": peak,
            "peak_qd_time_s": 1.0,
            "peak_joint": 2,
            "max_ee_vibration_mm": 1.0,
            "residual_ee_vibration_mm": float("nan"),
            "max_err_nominal_mm": 0.5,
        }

    rows = [
        row(0.1, "diverged", 3256.5, 1.828),
        row(0.5, "completed", 120.0, float("nan")),
        row(0.7, "diverged", 2960.5, 1.827),
        row(1.0, "completed", 110.0, float("nan")),
        {**row(0.005, "completed", 57.8, float("nan")), "parameter": "damping_ratio"},
    ]
    fig = sensitivity_figure(rows)
    ax, ax_t = fig.axes
    drawn = np.concatenate(
        [ln.get_ydata() for ln in ax.lines if ln.get_transform() is ax.transData]
    ).astype(float)
    assert np.nanmax(drawn) == pytest.approx(120.0)  # never 3256.5 or 2960.5
    marks = [ln for ln in ax.lines if ln.get_label() == "diverged (stopped: no value)"]
    assert marks and marks[0].get_color() == "red" and list(marks[0].get_xdata()) == [0.1, 0.7]
    assert ax.get_legend() is not None
    assert sorted(np.concatenate([ln.get_ydata() for ln in ax_t.lines])) == [1.827, 1.828]
    assert sensitivity_figure([rows[-1]]) is None  # no xi_c study


@pytest.mark.slow
def test_progress_bars_show_each_case(rep):
    """The rich progress output on stderr names every run, finished at 100 %."""
    result = rep[0]
    err = result.stderr
    for label in [
        *CASE_LABELS,
        MATLAB_LABEL,
        "Case 2, xi_c = 0.1",
        "Case 2, dt_s = 0.0005",
        "Case 1, damping_ratio = 0.02",
        "five-joint arm, vibration_mobility",
        "Results (nc, csv, json)",
        "Figures",
        "GIF: Case 1: eps1 = 0",
        "GIF: Case 3: vibration + mobility",
    ]:
        assert any(label in ln and "100.0 %" in ln for ln in err.splitlines()), label


@pytest.mark.slow
def test_progress_bars_follow_the_job(rep):
    """The bars come in the order of the work: runs, results, sweep, figures, GIFs; the runs
    of the sweep that equal a paper case are marked as reused, not simulated again."""
    err = rep[0].stderr
    order = [
        "Case 1: eps1 = 0",
        "five-joint arm, vibration_mobility",
        "Results (nc, csv, json)",
        "Case 2, xi_c = 0.1",
        "Figures",
        "GIF: Case 1: eps1 = 0",
        "GIF: Case 3: vibration + mobility",
    ]
    pos = [err.find(label) for label in order]
    assert -1 not in pos and pos == sorted(pos), dict(zip(order, pos, strict=True))
    for label in (
        "Case 2, xi_c = 0.7 (= Case 2)",
        "Case 2, dt_s = 0.001 (= Case 2)",
        "Case 1, damping_ratio = 0.005 (= Case 1)",
    ):
        assert any(label in ln and "100.0 %" in ln for ln in err.splitlines()), label


@pytest.mark.slow
def test_reused_sweep_rows_equal_the_paper_cases(rep):
    """The sweep's rows at the file's own xi_c, dt and damping hold the paper cases' numbers."""
    out = rep[1]
    df = pd.read_csv(out / "sensitivity.csv")
    c1, c2 = (json.loads((out / f"{k}.json").read_text()) for k in ("case1", "case2"))
    for param, value, s in (("xi_c", 0.7, c2), ("dt_s", 1e-3, c2), ("damping_ratio", 0.005, c1)):
        row = df[(df["parameter"] == param) & np.isclose(df["value"], value)].iloc[0]
        assert row["peak_qd_deg_s"] == pytest.approx(s["mobility"]["peak_qd_deg_s"], rel=1e-12)
        assert row["max_ee_vibration_mm"] == pytest.approx(
            1e3 * s["vibration"]["max_ee_deflection_m"], rel=1e-12
        )
        assert row["status"] == s["run"]["status"]


def test_sensitivity_reuse_and_kinematics_only_rows_are_exact(monkeypatch):
    """A sweep row from a reused full-output run equals the same row simulated afresh with only
    the kinematics outputs (SENSITIVITY_OUTPUTS), and reusing simulates nothing."""
    from flexarm.config import load
    from flexarm.studies import reproduce as rp

    cfg = load(rp.packaged_config())
    extra = ["simulation.t_end=0.1"]
    sweep = {"xi_values": (0.7,), "dt_values": (), "zeta_values": (0.005,), "extra": extra}
    fresh = rp.sensitivity(cfg, **sweep)
    known = [
        (rp.case_config(cfg, c, extra), rp.run_case(cfg, c, extra=extra))
        for c in rp.PAPER_CASES[:2]
    ]
    runs: list[str] = []
    real = rp.run_config
    monkeypatch.setattr(
        rp, "run_config", lambda c, **kw: runs.append(kw["case_label"]) or real(c, **kw)
    )
    labels: list[str] = []

    def factory(label):
        labels.append(label)
        return lambda frac: None

    reused = rp.sensitivity(cfg, factory, reuse=known, **sweep)
    assert runs == []
    assert labels == ["Case 2, xi_c = 0.7 (= Case 2)", "Case 1, damping_ratio = 0.005 (= Case 1)"]
    assert pd.DataFrame(reused).equals(pd.DataFrame(fresh))
    assert rp.SENSITIVITY_OUTPUTS == ("kinematics",)


@pytest.mark.slow
def test_reproduce_api_without_studies(tmp_path):
    """reproduce(studies=False, animation=False) lists exactly the files it wrote."""
    outcome = reproduce(tmp_path / "quick", t_end=0.05, studies=False, animation=False)
    on_disk = {p for p in (tmp_path / "quick").rglob("*") if p.is_file()}
    assert {Path(p) for p in outcome.files} == on_disk
    assert set(outcome.summaries) == {c.label for c in CASES}
    assert outcome.sensitivity is None
    text = outcome.report.read_text()
    assert "five-joint" not in text and not list((tmp_path / "quick").glob("*.gif"))
    assert "## The Q = 0 degeneracy" in text
    from flexarm.studies.reproduce import PHASES

    t = outcome.timings
    assert list(t) == [*PHASES, "total"] and all(v >= 0 for v in t.values())
    assert sum(t[p] for p in PHASES) <= t["total"]
    assert t["sensitivity"] == t["gifs"] == 0.0 and t["simulations"] > 0 and t["figures"] > 0


@pytest.mark.slow
def test_reproduce_on_another_arm_says_what_its_numbers_say(tmp_path):
    """`reproduce --config` on the four-link arm: every sentence follows that arm's run (the
    answer's plans are the paper run's test, test_the_verdict_on_the_whole_paper_run)."""
    import json as _json
    import re as _re

    from flexarm.config import load

    cfg = load(Path(__file__).resolve().parents[1] / "examples" / "four_link.toml")
    outcome = reproduce(tmp_path / "four", config=cfg, studies=False, animation=False, answer=False)
    text = outcome.report.read_text()
    # not the paper's experiment: none of its claims or numbers beside these runs
    assert "1003.6" not in text and "2.77 s" not in text
    header = next(ln for ln in text.splitlines() if ln.startswith("| case | max EE vibration"))
    assert not header.rstrip().endswith("| paper |")
    assert "Case 1 against the paper" not in text
    # the arm's own facts
    assert "2 redundant joints (n_R - m = 2)" in text and "(n_R - m = 1)" not in text
    assert "aluminium E = 70 GPa, density 2700 kg/m^3 for links 1, 2, 3, 4" in text
    # the spike verdict follows the coupling ratio printed beside it (20 % criterion)
    c2 = outcome.summaries["Case 2: vibration only"]["run"]["at_peak_qd"]
    ratio = c2["coupling_over_median"]
    m = _re.search(
        r"coupling \|P\^T G n\| of the self-motion to the modes is \S+ \(([\d.]+) %", text
    )
    assert m and float(m.group(1)) == pytest.approx(100 * ratio, abs=0.06)
    if ratio < 0.2:
        assert "algorithmic singularity of the vibration task" in text
    else:
        assert "the peak joint speed is not associated with a singularity" in text
    summary = _json.loads((tmp_path / "four" / "summary.json").read_text())
    assert "flexarm: weighted" in summary
    # the verdict: two redundant joints, but rank(A) = 2 as well: Q = 0, and it says why
    v = _verdict(text)
    assert "with 2 redundant joints the mobility term eps2 has no effect" in v
    assert "the mobility term (Case 3)" in v and "Of the runs below, use" in v


def _verdict(text: str) -> str:
    lines = text.splitlines()
    assert lines[2] == "## Verdict", lines[:4]  # right under the title
    end = next(i for i, ln in enumerate(lines[3:], start=3) if ln.startswith("## "))
    return "\n".join(lines[3:end])


@pytest.mark.slow
def test_the_report_opens_with_the_verdict(report):
    """Runs shorter than the motion: the claims' table, and no recommendation without residuals."""
    v = _verdict(report)
    assert "| claim of the paper (section 7) | on this arm | the numbers |" in v
    assert "with 1 redundant joint the mobility term eps2 has no effect" in v
    assert "no recommendation from these runs" in v and "use `" not in v


@pytest.mark.slow
def test_the_verdict_on_the_whole_paper_run(tmp_path):
    """The whole motion: Cases 2 and 3 diverge; the answer is the optimal plan, beside the ZVD
    shaper and on the Pareto figure, and the recommendation carries its torque caveat."""
    outcome = reproduce(tmp_path / "p", studies=False, animation=False)
    text = outcome.report.read_text()
    v = _verdict(text)
    assert "| Case 2: vibration only completes the motion | **no**: diverged at" in v
    assert "before that it left the motors' limits (joint 2 speed" in v  # paper.toml's motors
    assert "Of the runs below, use `flexarm: optimal plan` on this arm" in v
    assert "times Case 1's peak joint torque" in v  # the caveat beside the claim
    assert "within the model file's joint limits" in v
    assert "--robust" in v and "plan_feedback" in v  # a plan's caveat: it is feed-forward
    # ... and the plan with feedback on a plant it was not made for, in a section of its own
    section = text.split("## The plan on a plant it was not made for", 1)[1].split("\n## ")[0]
    row = next(ln for ln in section.splitlines() if ln.startswith("| the plan with feedback"))
    assert float(row.split("|")[3].strip().rstrip(" %")) <= 10.0  # of Case 1's residual there
    assert "Case 1's joints still turn at" in v
    assert set(outcome.results) >= {"ZVD shaper", "flexarm: optimal plan"}
    assert outcome.results["flexarm: optimal plan"].attrs["plan_status"] == "feasible"
    assert "figures/pareto.png" in text and (tmp_path / "p" / "pareto.csv").is_file()
    assert "[30 values]" in text  # the plan's coefficients, not 30 numbers in a cell


@pytest.mark.slow
def test_the_report_claims_no_more_than_its_numbers(report):
    """No overclaim, no flag or None leaking as code (a new user's reading)."""
    for phrase in ("exactly such a difference", "can only come from", "eps2_ineffective =",
                   "| None |", "= True", "= False"):  # fmt: skip
        assert phrase not in report, phrase

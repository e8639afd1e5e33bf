"""The self-motion map (flexarm.studies.selfmotion, plot_self_motion_map, `flexarm map`).

Physics checked:

* every sample of the paper arm's self-motion curve reaches x0 = xi(q0) to 1e-9 m and its
  null vector satisfies J n = 0, |n| = 1;
* the paper arm has L1 = L2, so at q2 = 0 the self-motion is n = (1, -2, 1)/sqrt(6): links 1
  and 2 swing as a folding pair about a fixed O3 and link 3 does not move at all, hence
  P^T G n = 0 exactly.  The curve through q0 crosses q2 = 0 twice; there (and only there) the
  coupling of both modes collapses and the vibration task is ill-conditioned: the Case 2
  divergence near q2 = 0 (paper section 7);
* a rigid 3-link arm against closed forms: every sample is a two-link inverse-kinematics
  solution for its tip-link angle phi, the manipulability is Cauchy-Binet's
  sum_{i<j} ((x - O_i) x (x - O_j))^2, the phi range is where the wrist is within reach, and
  the curve of a tip on the x axis is mirror-symmetric (q -> -q).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import flexarm
from conftest import make_dataset
from flexarm.cli import app
from flexarm.config import apply_overrides, from_dict, to_dict
from flexarm.dynamics import dynamics
from flexarm.exceptions import InvalidConfig
from flexarm.kinematics import forward, jacobian, joint_positions
from flexarm.modal import modes
from flexarm.model import build
from flexarm.results import Result
from flexarm.studies.selfmotion import (
    SelfMotionMap,
    project,
    sample_grid,
    self_motion_map,
    trace_curve,
)

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PAPER = EXAMPLES / "paper.toml"
FOUR = EXAMPLES / "four_link.toml"
DELUCA = EXAMPLES / "two_link_deluca.toml"
DEG = math.pi / 180.0

runner = CliRunner()


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _rigid_paper(q_deg: list[float]) -> flexarm.Config:
    d = to_dict(flexarm.load(PAPER))
    d = apply_overrides(
        d,
        [
            "arm.links[2].flexible=false",
            "arm.links[2].modes=0",
            "arm.links[2].damping_ratio=0",
            f"initial.q_deg={q_deg}",
        ],
    )
    return from_dict(d)


@pytest.fixture(scope="module")
def paper():
    cfg = flexarm.load(PAPER)
    b = build(cfg.arm)
    return b, self_motion_map(b, np.asarray(cfg.initial.q))


@pytest.fixture(scope="module")
def rigid():
    cfg = _rigid_paper([60.0, -120.0, 60.0])  # tip at (2, 0) m
    b = build(cfg.arm)
    return b, self_motion_map(b, np.asarray(cfg.initial.q))


@pytest.fixture(scope="module")
def four():
    cfg = flexarm.load(FOUR)
    b = build(cfg.arm)
    return b, self_motion_map(b, np.asarray(cfg.initial.q), 21)


# --------------------------------------------------------------------------------------------
# the paper arm: one redundant joint
# --------------------------------------------------------------------------------------------
def test_paper_curve_stays_on_the_manifold(paper) -> None:
    b, sm = paper
    m = b.model
    assert isinstance(sm, SelfMotionMap)
    assert sm.kind == "curve" and sm.closed
    assert sm.q.shape == (361, 3) and sm.null is not None
    np.testing.assert_allclose(sm.x0, forward(m, sm.q0), atol=0)
    for q, n in zip(sm.q, sm.null, strict=True):
        assert np.linalg.norm(forward(m, q) - sm.x0) < 1e-9
        assert np.abs(jacobian(m, q) @ n).max() < 1e-12
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
    # q0 is the middle sample; both ends are the same configuration modulo 2 pi
    np.testing.assert_array_equal(sm.q[180], sm.q0)
    assert sm.arc_length is not None and sm.arc_length[180] == 0.0
    assert np.abs(_wrap(sm.q[0] - sm.q[-1])).max() < 1e-9
    # samples equally spaced along the curve: consecutive joint-space chords all equal
    chords = np.linalg.norm(np.diff(sm.q, axis=0), axis=1)
    np.testing.assert_allclose(chords, chords.mean(), rtol=1e-3)
    np.testing.assert_allclose(np.diff(sm.arc_length), chords, rtol=1e-3)
    # q1 turns back along the loop, so the curve is parametrised by its arc length
    assert sm.parameter_name == "s"
    # the fine trace agrees: a closed loop of the same length
    cv = trace_curve(b, sm.q0)
    assert cv.closed and cv.ends == ("closed", "closed")
    assert cv.length == pytest.approx(sm.arc_length[-1] - sm.arc_length[0], rel=1e-9)


def test_paper_q2_zero_decouples_link3_exactly(paper) -> None:
    """At q2 = 0 with L1 = L2, n = (1, -2, 1)/sqrt(6) and P^T G n = 0 (link 3 does not move)."""
    b, sm = paper
    m = b.model
    assert m.L[0] == m.L[1]
    x0 = sm.x0
    r = float(np.linalg.norm(x0))
    L12, L3 = m.L[0] + m.L[1], m.L[2]
    # the configurations of the loop with q2 = 0: a two-link (L1 + L2, L3) arm reaching x0
    c3 = (r**2 - L12**2 - L3**2) / (2 * L12 * L3)
    for q3 in (math.acos(c3), -math.acos(c3)):
        q1 = math.atan2(x0[1], x0[0]) - math.atan2(L3 * math.sin(q3), L12 + L3 * math.cos(q3))
        qs = np.array([q1, 0.0, q3])
        np.testing.assert_allclose(forward(m, qs), x0, atol=1e-12)
        J = jacobian(m, qs)
        n = np.array([1.0, -2.0, 1.0]) / math.sqrt(6.0)
        assert np.abs(J @ n).max() < 1e-12
        psi = np.zeros(m.n_q + m.n_f)
        psi[:3] = qs
        Ms = dynamics(m, psi, np.zeros_like(psi)).M
        _w, P = modes(np.ascontiguousarray(Ms[3:, 3:]), m.K)
        assert np.abs(P.T @ Ms[3:, :3] @ n).max() < 1e-12
        # the traced curve passes through it (within one sample spacing)
        spacing = float(np.diff(sm.arc_length).mean())
        d = np.linalg.norm(_wrap(sm.q - qs), axis=1)
        assert d.min() < spacing


def test_paper_coupling_collapses_only_near_q2_zero(paper) -> None:
    _b, sm = paper
    q2 = sm.q[:, 1]
    crossings = np.flatnonzero(np.sign(q2[:-1]) != np.sign(q2[1:]))
    assert len(crossings) == 2  # the loop crosses q2 = 0 twice
    for k in range(sm.n_modes):
        c = sm.coupling[:, k]
        med = float(np.median(c))
        # each crossing holds a sharp minimum: below 5 % of the median there, while 20 deg
        # of q2 away from it the coupling is back above 40 % of its median
        for i in crossings:
            window = slice(max(i - 1, 0), i + 3)
            assert c[window].min() < 0.05 * med
        far = np.abs(q2) > 20.0 * DEG
        assert c[far].min() > 0.4 * med
        # the global minimum of the coupling sits at q2 ~ 0
        assert abs(q2[int(np.argmin(c))]) < 2.0 * DEG
    # the ill-conditioned samples: two short stretches, each around a q2 = 0 crossing
    assert sm.coupling_defined and math.isfinite(sm.threshold)
    assert sm.threshold == pytest.approx(0.1 * np.median(sm.coupling_index))
    ill = sm.ill_conditioned
    assert 2 <= ill.sum() <= 20
    assert np.all(np.abs(q2[ill]) < 5.0 * DEG)
    ranges = sm.ill_conditioned_ranges()
    assert len(ranges) == 2
    # manipulability and sigma_min stay far from zero: an algorithmic, not kinematic, singularity
    assert sm.sigma_min.min() > 0.5
    assert sm.manipulability[ill].min() > 1.5
    # link 3 is the only flexible link and the last one: its locked frequencies are constant
    np.testing.assert_allclose(sm.frequencies, sm.frequencies[:1].repeat(361, 0), rtol=1e-7)
    assert sm.frequencies[0, 0] == pytest.approx(4.1342, abs=1e-3)


def test_project_puts_curve_samples_on_themselves(paper) -> None:
    _b, sm = paper
    # (the last sample is the first one again: leave it out)
    coord, dist = project(sm, sm.q[:-1:20] + 2 * math.pi)
    np.testing.assert_allclose(coord, sm.parameter[:-1:20])
    assert np.all(dist < 1e-9)


@pytest.mark.slow
# --------------------------------------------------------------------------------------------
# a rigid three-link arm: closed forms
# --------------------------------------------------------------------------------------------
def test_rigid_three_link_matches_closed_forms(rigid) -> None:
    b, sm = rigid
    m = b.model
    L1, L2, L3 = m.L
    x0 = sm.x0
    np.testing.assert_allclose(x0, [2.0, 0.0], atol=1e-12)
    assert not sm.coupling_defined
    assert sm.coupling.shape == (361, 0) and sm.frequencies.shape == (361, 0)
    assert not sm.ill_conditioned.any() and np.all(np.isnan(sm.coupling_index))
    assert any("no flexible link" in n for n in sm.notes)
    phi = sm.q.sum(axis=1)
    for q, ph, man in zip(sm.q, phi, sm.manipulability, strict=True):
        # two-link IK of the wrist w = x0 - L3 e(phi), on the elbow branch of the sample
        w = x0 - L3 * np.array([math.cos(ph), math.sin(ph)])
        c2 = (w @ w - L1**2 - L2**2) / (2 * L1 * L2)
        q2 = math.copysign(math.acos(min(1.0, c2)), _wrap(q[1]))
        q1 = math.atan2(w[1], w[0]) - math.atan2(L2 * math.sin(q2), L1 + L2 * math.cos(q2))
        assert abs(_wrap(q[0] - q1)) < 1e-6
        assert abs(_wrap(q[1] - q2)) < 1e-6
        # Cauchy-Binet: det(J J^T) = sum over column pairs of their 2 x 2 minors squared
        p = x0 - joint_positions(m, q)[:3]
        cb = sum((p[i, 0] * p[j, 1] - p[i, 1] * p[j, 0]) ** 2 for i in range(3) for j in range(i))
        assert man == pytest.approx(math.sqrt(cb), rel=1e-10)
    # phi sweeps exactly the range where the wrist is within reach: |x0 - e(phi)| <= 2,
    # i.e. cos(phi) >= 1/4 for x0 = (2, 0), L = (1, 1, 1); its ends are where q2 = 0
    ph = _wrap(phi)
    assert ph.max() == pytest.approx(math.acos(0.25), abs=2e-4)
    assert ph.min() == pytest.approx(-math.acos(0.25), abs=2e-4)
    # mirror symmetry about the x axis: -q is on the curve, with the same manipulability
    spacing = float(np.diff(sm.arc_length).mean())
    for q, man in zip(sm.q[::15], sm.manipulability[::15], strict=True):
        d = np.linalg.norm(_wrap(-q - sm.q), axis=1)
        k = int(np.argmin(d))
        assert d[k] < spacing
        assert sm.manipulability[k] == pytest.approx(man, abs=0.02)


@pytest.mark.slow
# --------------------------------------------------------------------------------------------
# four links: a grid
# --------------------------------------------------------------------------------------------
def test_four_link_grid(four) -> None:
    b, sm = four
    m = b.model
    assert sm.kind == "grid" and sm.q.shape == (21, 21, 4)
    assert sm.parameter.shape == (21,) and sm.parameter2 is not None
    ok = sm.valid
    assert ok.sum() >= 0.1 * ok.size
    # every solved node reaches x0 with the grid's own q1, q2
    for i, j in zip(*np.nonzero(ok), strict=True):
        q = sm.q[i, j]
        assert np.linalg.norm(forward(m, q) - sm.x0) < 1e-9
        assert q[0] == sm.parameter[i] and q[1] == sm.parameter2[j]
    # finite values exactly where a configuration was found
    for arr in (sm.manipulability, sm.sigma_min, sm.coupling_index):
        assert np.array_equal(np.isfinite(arr), ok)
    assert np.all(sm.coupling_index[ok] > 0)
    assert np.all(np.isfinite(sm.frequencies[ok])) and np.all(sm.frequencies[ok] > 0)
    assert sm.frequencies.shape == (21, 21, 4) and sm.coupling.shape == (21, 21, 4)
    # the coupling index is the weakest of the 2 singular values of P^T G Z (4 x 2): at most
    # their RMS ||P^T G Z||_F / sqrt(2), and ||.||_F^2 is the sum of the squared row norms.
    # (The largest row norm is no bound: rows (1, 0), (0, 1), (1, 0), (0, 1) have sigma_min =
    # sqrt(2); with the loaded modes of link 2 two nodes of this grid exceed it by 7 %.)
    fro = np.sqrt(np.sum(sm.coupling[ok] ** 2, axis=-1))
    assert np.all(sm.coupling_index[ok] <= fro / np.sqrt(2.0) + 1e-15)
    assert not sm.ill_conditioned[~ok].any()
    # columns flatten the grid row-major
    cols = sm.columns()
    assert len(cols["q1_rad"]) == 441 and "s_rad" not in cols


def test_sample_grid_whole_period_and_errors() -> None:
    cfg = flexarm.load(FOUR)
    b = build(cfg.arm)
    q0 = np.asarray(cfg.initial.q)
    g = sample_grid(b, q0, 9, span=math.pi)
    assert g.q.shape == (9, 9, 4)
    np.testing.assert_allclose(g.q[4, 4, :2], q0[:2])
    np.testing.assert_allclose(np.diff(g.q1), 2 * math.pi / 9)
    with pytest.raises(InvalidConfig, match="span"):
        sample_grid(b, q0, 9, span=4.0)
    with pytest.raises(InvalidConfig, match="trace_curve"):
        sample_grid(build(flexarm.load(PAPER).arm), np.zeros(3))
    with pytest.raises(InvalidConfig, match="sample_grid"):
        trace_curve(b, q0)


# --------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------
def test_two_joints_is_a_clear_error() -> None:
    cfg = flexarm.load(DELUCA)
    b = build(cfg.arm)
    assert b.n_q == 2
    with pytest.raises(InvalidConfig, match="map needs at least one redundant joint"):
        self_motion_map(b, np.asarray(cfg.initial.q))


def test_bad_arguments(paper) -> None:
    b, sm = paper
    with pytest.raises(InvalidConfig, match="q0 must have 3"):
        self_motion_map(b, np.zeros(4))
    with pytest.raises(InvalidConfig, match="points"):
        self_motion_map(b, sm.q0, 2)
    with pytest.raises(InvalidConfig, match="fraction"):
        self_motion_map(b, sm.q0, fraction=1.5)
    with pytest.raises(InvalidConfig, match="singularity"):
        self_motion_map(b, np.zeros(3))  # arm stretched out
    with pytest.raises(InvalidConfig, match="BuiltArm"):
        self_motion_map(flexarm.load(PAPER), sm.q0)  # type: ignore[arg-type]
    with pytest.raises(InvalidConfig, match="q must have 3"):
        project(sm, np.zeros((2, 4)))


def test_joint_limits_open_the_curve(paper) -> None:
    b, sm = paper
    lo = sm.q0 - 0.5
    hi = sm.q0 + 0.5
    cv = trace_curve(b, sm.q0, q_min=lo, q_max=hi)
    assert not cv.closed and cv.ends == ("joint limit", "joint limit")
    assert np.all(cv.q >= lo) and np.all(cv.q <= hi)
    np.testing.assert_array_equal(cv.q[cv.start], sm.q0)
    assert cv.s[cv.start] == 0.0 and np.all(np.diff(cv.s) > 0)
    lim = self_motion_map(b, sm.q0, 41, q_min=lo, q_max=hi)
    assert not lim.closed and 0.0 in lim.arc_length


@pytest.mark.slow
# --------------------------------------------------------------------------------------------
# plot and command line
# --------------------------------------------------------------------------------------------
def test_plot_with_a_diverged_run(paper, four) -> None:
    from flexarm.plotting import plot_self_motion_map

    _b, sm = paper
    run = Result(make_dataset(stop_index=200))  # a synthetic 3-joint run that diverged
    fig = plot_self_motion_map(sm, run)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert len(fig.axes) == 5 and labels[-1] == "t [s]"
    assert "deg" in fig.axes[-1].get_xlabel()
    assert any(ax.get_yscale() == "log" for ax in fig.axes)
    legend = [t for ax in fig.axes for t in ax.get_legend_handles_labels()[1]]
    assert any(t.startswith("diverged at t = ") for t in legend)
    assert any(t.startswith("ill-conditioned") for t in legend)
    fig_g = plot_self_motion_map(four[1])
    assert fig_g.axes[0].get_xlabel() == "q1 [deg]"
    with pytest.raises(ValueError, match="not the same arm"):
        plot_self_motion_map(four[1], run)


@pytest.mark.slow
def test_cli_writes_png_and_csv(tmp_path: Path) -> None:
    nc = Result(make_dataset(stop_index=200)).to_netcdf(tmp_path / "run.nc")
    out = tmp_path / "map"
    res = runner.invoke(
        app, ["map", str(PAPER), "--out", str(out), "--points", "61", "--result", str(nc)]
    )
    assert res.exit_code == 0, res.output
    png = out / "map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    df = pd.read_csv(out / "map.csv")
    assert len(df) == 61
    for col in ("s_rad", "q1_rad", "q2_rad", "q3_rad", "manipulability_m2", "sigma_min_m_rad"):
        assert col in df.columns
    assert {"f1_Hz", "f2_Hz", "coupling1_kg05_m", "coupling2_kg05_m"} <= set(df.columns)
    m = build(flexarm.load(PAPER).arm).model
    x0 = forward(m, np.asarray(flexarm.load(PAPER).initial.q))
    for q in df[["q1_rad", "q2_rad", "q3_rad"]].to_numpy():
        assert np.linalg.norm(forward(m, q) - x0) < 1e-9
    assert df["ill_conditioned"].sum() >= 1
    text = res.output
    assert "61 points along the closed self-motion curve" in text
    assert "min manipulability" in text and "ill-conditioned" in text
    assert "diverged" in text
    assert not list(out.glob(".*tmp*"))  # atomic writes leave no temporary files


def test_cli_two_joints_exits_2(tmp_path: Path) -> None:
    res = runner.invoke(app, ["map", str(DELUCA), "--out", str(tmp_path / "m")])
    assert res.exit_code == 2 and isinstance(res.exception, SystemExit)
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: map needs at least one redundant")
    assert not (tmp_path / "m").exists()


def test_map_with_the_fewest_points_on_a_grid_that_misses_x0_says_so(tmp_path):
    """--points 3 (the documented minimum) on five_joint: no grid node reaches x0; no crash."""
    five = Path(__file__).resolve().parents[1] / "examples" / "five_joint.toml"
    res = CliRunner().invoke(app, ["map", str(five), "--points", "3", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "no sampled point reaches x0" in res.output and "Traceback" not in res.output
    assert (tmp_path / "map.csv").is_file()

"""Tests of flexarm.plotting: labelled figures, PNG/GIF files, diverged runs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

from flexarm import plotting  # noqa: E402
from flexarm.results import Result  # noqa: E402
from helpers import python_stdout  # noqa: E402

SLOW = pytest.mark.slow

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

MULTI_CASE = [
    plotting.plot_ee_vibration,
    plotting.plot_tip_deflection,
    plotting.plot_tracking_errors,
    plotting.plot_joint_speeds,
    plotting.plot_joint_angles,
    plotting.plot_torques,
    plotting.plot_manipulability,
]


@pytest.fixture
def cases(synthetic_result, diverged_result):
    return {"Case 2": synthetic_result, "Case 3": diverged_result}


def _texts(fig):
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def _shows_ticklabels(axis):
    """Whether an axis draws its tick labels (stacked panels that share x hide the inner ones)."""
    return any(t.get_visible() and t.get_text() for t in axis.get_ticklabels()) or (
        axis.get_tick_params()["labelbottom"]
        if axis.axis_name == "x"
        else axis.get_tick_params()["labelleft"]
    )


def _check_labelled(fig, x_unit="[s]"):
    """Every panel has a title, its axes (where their tick labels show) units in their labels,
    and its labelled lines a legend: the panel's own or one legend for the whole figure."""
    from matplotlib.figure import Figure

    assert isinstance(fig, Figure)
    axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert axes
    for ax in axes:
        assert ax.get_title(), "axis without title"
        if _shows_ticklabels(ax.xaxis):
            assert x_unit in ax.get_xlabel(), ax.get_xlabel()
        if _shows_ticklabels(ax.yaxis):
            assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), ax.get_ylabel()
        n_labelled = len(ax.get_legend_handles_labels()[0])
        if n_labelled > 1:
            assert ax.get_legend() is not None or fig.legends, ax.get_title()
    assert any(x_unit in ax.get_xlabel() for ax in axes)


#: The multi-case figures the fast lane draws (stacked panels with a figure legend, and panels
#: with per-joint lines); the others are drawn in the slow lane: matplotlib's layout of one
#: figure takes about a second.
_FAST_MULTI_CASE = (plotting.plot_tip_deflection, plotting.plot_joint_speeds)


@pytest.mark.parametrize(
    "func",
    [f if f in _FAST_MULTI_CASE else pytest.param(f, marks=SLOW) for f in MULTI_CASE],
    ids=lambda f: f.__name__,
)
def test_multi_case_figures_are_labelled_laid_out_and_saved(func, cases, tmp_path):
    """Each multi-case plot returns a labelled Figure (one panel per case); drawn, no title,
    axis label or legend covers another or is cut off at the figure's edge, every panel spans
    most of the figure's width (the legend is not beside each panel) and only the bottom
    panel has an x label; and it saves a PNG."""
    fig = func(cases)
    _check_labelled(fig)
    assert _overlaps(fig) == []  # draws the figure
    assert _outside_figure(fig, draw=False) == []
    _check_panel_widths(fig)
    path = plotting.save_figure(fig, tmp_path / f"{func.__name__}.png")
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC) and len(data) > 5000
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_single_result_is_accepted(synthetic_result):
    """A bare Result is plotted as one case titled with its name."""
    fig = plotting.plot_ee_vibration(synthetic_result)
    assert len(fig.axes) == 1 and fig.axes[0].get_title() == synthetic_result.name


def test_ee_vibration_marks_motion_end_and_divergence(cases):
    """motion_end is a dashed vertical line; the diverged panel notes 'diverged at t = 2.000 s'."""
    fig = plotting.plot_ee_vibration(cases)
    ax2, ax3 = fig.axes
    assert ax2.get_ylabel() == "deflection [mm]"
    vlines = [ln for ln in ax2.lines if list(ln.get_xdata()) == [2.45, 2.45]]
    assert vlines and vlines[0].get_linestyle() == "--"
    assert not ax2.texts
    assert any("diverged at t = 2.000 s" in t.get_text() for t in ax3.texts)
    assert any(ln.get_marker() == "X" for ln in ax3.lines)
    ylim2, ylim3 = ax2.get_ylim(), ax3.get_ylim()
    assert ylim2 == ylim3  # shared y axis: cases compare
    assert max(ylim2) > 1.5  # mm, not m: the peak is ~1.7 mm


def test_joint_speeds_in_deg_s_with_peak_annotation(synthetic_result):
    """Joint speeds are in [deg/s] and the 812.3 deg/s peak of joint 2 at 2.41 s is annotated."""
    fig = plotting.plot_joint_speeds(synthetic_result)
    ax = fig.axes[0]
    assert "[deg/s]" in ax.get_ylabel()
    assert any("joint 2" in s and "812.3 deg/s" in s and "2.41 s" in s for s in _texts(fig))
    assert max(np.max(ln.get_ydata()) for ln in ax.lines[:3]) == pytest.approx(812.3)


def test_tracking_errors_log_axis(cases):
    """log=True puts the error panels on a log y axis."""
    fig = plotting.plot_tracking_errors(cases, log=True)
    assert all(ax.get_yscale() == "log" for ax in fig.axes)


def test_stick_figures(synthetic_result, diverged_result, tmp_path):
    """Stick figures: n snapshots, colorbar 't [s]', dashed desired path, equal aspect, [m]."""
    fig = plotting.plot_stick_figures(synthetic_result, n_snapshots=7)
    _check_labelled(fig, x_unit="[m]")
    ax = fig.axes[0]
    cbar_axes = [a for a in fig.axes if a is not ax]
    assert cbar_axes and cbar_axes[0].get_ylabel() == "t [s]"
    arms = [ln for ln in ax.lines if len(ln.get_xdata()) == synthetic_result.ds.sizes["point"]]
    assert len(arms) == 7
    assert any(ln.get_label() == "desired path" and ln.get_linestyle() == "--" for ln in ax.lines)
    assert ax.get_aspect() == 1.0
    fig_d = plotting.plot_stick_figures(diverged_result)
    assert "diverged" in fig_d.axes[0].get_title()
    assert plotting.save_figure(fig_d, tmp_path / "s.png").stat().st_size > 0


def test_manipulability_cases_on_one_axis(cases):
    """Manipulability of all cases shares one axis; sigma_min is on a second panel; a
    divergence is a legend entry (no overlapping text)."""
    fig = plotting.plot_manipulability(cases)
    ax_m, ax_s = fig.axes
    labels = ax_m.get_legend_handles_labels()[1]
    assert labels == ["Case 2", "Case 3", "Case 3: diverged at t = 2.000 s"]
    assert not ax_m.texts
    assert "[m^2]" in ax_m.get_ylabel() and "[m/rad]" in ax_s.get_ylabel()


def test_diagnostics_panels(synthetic_result, make_synthetic, tmp_path):
    """Diagnostics: coupling on a log axis; a strategy without diagnostics says so."""
    fig = plotting.plot_diagnostics(synthetic_result)
    _check_labelled(fig)
    titles = [ax.get_title() for ax in fig.axes]
    assert "coupling |P^T G n|" in titles
    assert fig.axes[titles.index("coupling |P^T G n|")].get_yscale() == "log"
    ds = make_synthetic()
    for v in ("coupling", "rank_A", "rank_Q", "residual"):
        ds[v] = ds[v] * np.nan
    fig2 = plotting.plot_diagnostics(Result(ds))
    assert sum("not computed" in s for s in _texts(fig2)) == 3
    assert plotting.save_figure(fig2, tmp_path / "d.png").stat().st_size > 0


@SLOW
def test_diverged_run_plots_without_error(diverged_result, tmp_path):
    """Every plot accepts a diverged (truncated) run."""
    for func in MULTI_CASE:
        plotting.save_figure(func(diverged_result), tmp_path / f"{func.__name__}.png")
    plotting.save_figure(plotting.plot_diagnostics(diverged_result), tmp_path / "diag.png")
    assert len(list(tmp_path.iterdir())) == len(MULTI_CASE) + 1


def test_animate_writes_gif_with_bounded_frames(synthetic_result, tmp_path):
    """animate writes a GIF with 1 < frames <= max_frames and an auto exaggeration in the title."""
    from PIL import Image

    path = plotting.animate(synthetic_result, tmp_path / "anim" / "arm.gif", max_frames=6, dpi=40)
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert 1 < im.n_frames <= 6
    assert [p.name for p in path.parent.iterdir()] == ["arm.gif"]


def _gif_frames(path):
    from PIL import Image

    with Image.open(path) as im:
        info = dict(im.info)
        frames = []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB"), dtype=int))
    return frames, info


def test_animate_gif_frames_size_and_motion(synthetic_result, diverged_result, tmp_path):
    """One GIF frame per sampled time step, 5 x 5 in at ``dpi``, looping at ``fps``; the arm
    moves (frames differ by much more than the time label), a diverged run's last frame
    still renders."""
    from PIL import Image

    path = plotting.animate(synthetic_result, tmp_path / "arm.gif", max_frames=10, dpi=50, fps=10)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.size == (250, 250)
    frames, info = _gif_frames(path)
    assert len(frames) == 10
    assert info["loop"] == 0 and info["duration"] == 100
    assert all(f.shape == (250, 250, 3) for f in frames)
    changed = [
        int((np.abs(a - b).max(axis=-1) > 0).sum())
        for a, b in zip(frames, frames[1:], strict=False)
    ]
    assert min(changed) > 0  # every frame is new (at least the time label changes)
    moved = (np.abs(frames[0] - frames[len(frames) // 2]).max(axis=-1) > 0).sum()
    assert moved > 1000  # the arm, not just the label: 1.6 % of the 62500 pixels
    white = np.all(frames[0] == 255, axis=-1).mean()
    assert white > 0.5  # background stays white through the shared palette
    dpath = plotting.animate(diverged_result, tmp_path / "div.gif", max_frames=4, dpi=40)
    dframes, _ = _gif_frames(dpath)
    assert len(dframes) == 4 and dframes[0].shape == (200, 200, 3)


@SLOW
def test_animate_blitting_matches_full_redraw(
    synthetic_result, diverged_result, monkeypatch, tmp_path
):
    """Redrawing only the moving artists gives the pixels of a full redraw of every frame
    (legend over the arm included), with the layout computed once."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    captured = []
    monkeypatch.setattr(plotting, "_write_gif", lambda frames, path, fps: captured.append(frames))
    fast = plotting._render_frames

    def full_redraw(fig, moving, update, n_frames, overlays=()):
        canvas = FigureCanvasAgg(fig)
        update(0)
        canvas.draw()
        fig.set_layout_engine("none")
        out = []
        for frame in range(n_frames):
            update(frame)
            canvas.draw()
            out.append(np.asarray(canvas.buffer_rgba()).copy())
        return np.stack(out)

    for result in (synthetic_result, diverged_result):
        for renderer in (fast, full_redraw):
            monkeypatch.setattr(plotting, "_render_frames", renderer)
            plotting.animate(result, tmp_path / "a.gif", max_frames=8, dpi=40, exaggeration=300.0)
        blit, full = captured[-2:]
        assert blit.shape == full.shape == (8, 200, 200, 4)
        assert np.array_equal(blit, full)


def test_gif_palette_lossless_and_nearest():
    """The shared palette is exact for <= 256 colours and maps rare colours to the nearest."""
    rng = np.random.default_rng(0)
    colors = rng.integers(0, 256, size=(200, 3), dtype=np.uint8)
    rgb = colors[rng.integers(0, 200, size=(3, 16, 16))]
    frames = np.concatenate([rgb, np.full((3, 16, 16, 1), 255, np.uint8)], axis=-1)
    idx, pal = plotting._gif_palette(frames)
    assert idx.shape == (3, 16, 16) and idx.dtype == np.uint8
    assert np.array_equal(pal[idx], rgb)
    idx2, pal2 = plotting._gif_palette(frames, n_colors=2)
    assert len(pal2) == 2
    d2 = ((rgb.astype(int)[..., None, :] - pal2.astype(int)) ** 2).sum(axis=-1)
    assert np.array_equal(pal2[idx2], pal2[d2.argmin(axis=-1)])


def test_auto_exaggeration_targets_ten_percent_of_arm_length(synthetic_result, synthetic_spec):
    """k * max deflection is ~10 % of the arm length (up to the 2-digit rounding of k)."""
    ds = synthetic_result.ds
    k = plotting.auto_exaggeration(synthetic_result)
    max_defl = float(np.linalg.norm(ds["arm_deformed"] - ds["arm_nominal"], axis=-1).max())
    length = sum(synthetic_spec["L"])
    assert k * max_defl == pytest.approx(0.1 * length, rel=0.05)


def test_animate_failure_leaves_no_file(synthetic_result, tmp_path, monkeypatch):
    """If writing the GIF fails midway, no (partial) GIF is left behind."""
    from PIL import Image

    def broken(self, fp, *args, **kwargs):
        Path(fp).write_bytes(b"GIF89a")
        raise RuntimeError("writer died")

    monkeypatch.setattr(Image.Image, "save", broken)
    with pytest.raises(RuntimeError):
        plotting.animate(synthetic_result, tmp_path / "arm.gif", max_frames=3)
    assert list(tmp_path.iterdir()) == []


def test_sensitivity_plot():
    """plot_sensitivity draws one line per hue value with unit labels from the column names."""
    table = pd.DataFrame(
        {
            "dt_s": [1e-3, 2e-3, 5e-3] * 2,
            "max_ee_deflection_m": [1e-3, 2e-3, 4e-3, 1e-4, 2e-4, 3e-4],
            "xi_c": [0.5] * 3 + [0.7] * 3,
        }
    )
    fig = plotting.plot_sensitivity(table, "dt_s", "max_ee_deflection_m", hue="xi_c", logx=True)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "dt [s]" and ax.get_ylabel() == "max_ee_deflection [m]"
    assert ax.get_title() and ax.get_xscale() == "log"
    assert ax.get_legend_handles_labels()[1] == ["xi_c = 0.5", "xi_c = 0.7"]
    with pytest.raises(KeyError):
        plotting.plot_sensitivity(table, "dt_s", "nope")


@pytest.mark.parametrize("gif", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_save_standard_figures_reports_progress(cases, tmp_path, monkeypatch, gif):
    """save_standard_figures writes every figure in report order and reports one progress step
    per file: fractions increasing to exactly 1.0, one per caption.  The fast variant builds
    every figure but does not draw it (each one's drawing is tested on its own here); the slow
    one draws and saves them all, with the animations' places."""
    gifs: list[Path] = []

    def fake_animate(result, path, **kwargs):  # the GIF itself is tested above
        gifs.append(Path(path))
        Path(path).write_bytes(b"GIF89a")
        return Path(path)

    def fake_save(fig, path, dpi=plotting.DPI):  # matplotlib's layout and drawing: ~1 s each
        assert fig.axes and any(ax.get_title() for ax in fig.axes)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_bytes(PNG_MAGIC)
        return Path(path)

    monkeypatch.setattr(plotting, "animate", fake_animate)
    if not gif:
        monkeypatch.setattr(plotting, "save_figure", fake_save)
    fractions: list[float] = []
    # a low resolution: the order, the files and the progress are tested here, not the pixels
    figs = plotting.save_standard_figures(
        cases, tmp_path, gif=gif, progress=fractions.append, dpi=30
    )
    n = 8 + len(cases) * (3 if gif else 2)
    assert len(figs) == n == len(fractions)
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and fractions[0] > 0
    assert list(figs)[:8] == [
        "End-effector vibration",
        "Tip deflection",
        "Tracking errors",
        "Joint speeds",
        "Joint angles",
        "Joint torques",
        "End-effector path",
        "Manipulability",
    ]
    assert all(p.is_file() for p in figs.values())
    assert len(gifs) == (len(cases) if gif else 0)
    assert (
        plotting.save_standard_figures(cases, tmp_path / "quiet", dpi=30).keys()
        == {k: v for k, v in figs.items() if not k.startswith("Animation")}.keys()
    )


def test_core_modules_do_not_import_matplotlib_and_a_summary_needs_no_dataset():
    """Importing results/metrics/report/plotting does not import matplotlib (lazy import), and
    a run with its summary imports neither xarray nor pandas (the dataset and the tables are
    built only when asked for: they cost a cached start about a second)."""
    code = (
        "import sys, warnings, flexarm, flexarm.results, flexarm.metrics, flexarm.report, "
        "flexarm.plotting;"
        "warnings.simplefilter('ignore');"
        f"flexarm.summarize(flexarm.run(flexarm.load({str(PAPER)!r})));"
        "print(sorted(m for m in ('matplotlib', 'xarray', 'pandas') if m in sys.modules))"
    )
    assert python_stdout(code).strip() == "[]"


def _label_boxes(fig, draw=True):
    """Window extents of every title, axis label and legend of the figure, drawn first (or as
    it was last drawn, ``draw=False``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if draw:
        FigureCanvasAgg(fig).draw()
    renderer = fig.canvas.get_renderer()
    boxes = []
    if fig._suptitle is not None and fig._suptitle.get_text():
        boxes.append(("suptitle", fig._suptitle.get_window_extent(renderer)))
    for k, ax in enumerate(fig.axes):
        for name, artist in (
            ("title", ax.title),
            ("xlabel", ax.xaxis.label),
            ("ylabel", ax.yaxis.label),
        ):
            if artist.get_text() and artist.get_visible():
                boxes.append((f"axes{k}.{name}", artist.get_window_extent(renderer)))
        leg = ax.get_legend()
        if leg is not None:
            boxes.append((f"axes{k}.legend", leg.get_window_extent(renderer)))
    for k, leg in enumerate(fig.legends):
        boxes.append((f"figure.legend{k}", leg.get_window_extent(renderer)))
    return boxes


def _outside_figure(fig, draw=True):
    """Titles, labels and legends that stick out of the figure (cut off in the PNG)."""
    box = fig.bbox
    return [
        name
        for name, b in _label_boxes(fig, draw)
        if b.x0 < box.x0 - 1 or b.y0 < box.y0 - 1 or b.x1 > box.x1 + 1 or b.y1 > box.y1 + 1
    ]


def _overlaps(fig):
    boxes = _label_boxes(fig)
    bad = []
    for i, (na, a) in enumerate(boxes):
        for nb, b in boxes[i + 1 :]:
            if a.overlaps(b) and a.intersection(a, b).width * a.intersection(a, b).height > 4:
                bad.append((na, nb))
    return bad


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda c: plotting.plot_ee_path(c), id="ee_path"),
        pytest.param(lambda c: plotting.plot_comparison(c), id="comparison", marks=SLOW),
        pytest.param(lambda c: plotting.plot_stick_figures(c["Case 2"]), id="stick_figures"),
        pytest.param(
            lambda c: plotting.plot_diagnostics(c["Case 2"]), id="diagnostics", marks=SLOW
        ),
        pytest.param(lambda c: plotting.plot_diagnostics(c["Case 3"]), id="diagnostics_diverged"),
        pytest.param(lambda c: plotting.plot_side_by_side(c), id="side_by_side", marks=SLOW),
    ],
)
def test_figure_labels_do_not_overlap(cases, make):
    """Every other figure type renders, and no title, axis label or legend covers another or is
    cut off at the figure's edge (the multi-case figures above; the joint-speed comparison in
    its own test)."""
    fig = make(cases)
    assert _overlaps(fig) == []
    assert _outside_figure(fig) == []


def test_ee_path_figure(cases, tmp_path):
    fig = plotting.plot_ee_path(cases)
    _check_labelled_ee = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    ax = _check_labelled_ee[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    labels = ax.get_legend_handles_labels()[1]
    assert "desired" in labels and "Case 2: actual" in labels
    assert plotting.save_figure(fig, tmp_path / "p.png").read_bytes().startswith(PNG_MAGIC)


def test_sweep_figures_mark_stopped_runs_and_do_not_overlap():
    df = pd.DataFrame(
        {
            "strategy": ["a"] * 4 + ["b"] * 4,
            "status": ["completed"] * 4 + ["completed", "diverged", "completed", "diverged"],
            "k": [0.1, 0.2, 0.1, 0.2] * 2,
            "m": [1, 1, 2, 2] * 2,
            "residual_mm": [1.0, 2.0, 3.0, 4.0, 0.5, 9e9, 0.7, 9e9],
        }
    )
    lines = plotting.plot_sweep(df, "k", "residual_mm")
    assert _overlaps(lines) == []
    ax = lines.axes[0]
    # the diverged runs' values (9e9) are never drawn as values
    assert all(np.nanmax(np.asarray(ln.get_ydata(), dtype=float)) < 1e3 for ln in ax.lines)
    assert "b: diverged, stopped early (no value)" in ax.get_legend_handles_labels()[1]
    b_line = next(ln for ln in ax.lines if ln.get_label() == "b")
    assert np.isnan(np.asarray(b_line.get_ydata(), dtype=float)).sum() == 2  # broken there
    assert _outside_figure(lines) == []
    heat = plotting.plot_sweep(df, "k", "residual_mm", y="m")
    assert _overlaps(heat) == []
    assert len([p for p in heat.axes[1].patches if p.get_hatch() == "xx"]) == 2


# --------------------------------------------------------------------------------------------
# the studies' figures, stopped runs in sweeps, the standard figures' layout
# --------------------------------------------------------------------------------------------
@pytest.fixture
def blowup(make_synthetic, synthetic_spec):
    """A completed run (joint 2 peaks at 50 deg/s) and one that stopped right after joint 2
    blew up to 5000 deg/s (its 99th speed percentile is far below that)."""
    calm = Result(make_synthetic({**synthetic_spec, "spike_speed": np.radians(50.0)}))
    wild = Result(
        make_synthetic(
            {**synthetic_spec, "spike_speed": np.radians(5000.0)},
            stop_index=245,
            case_label="blew up",
        )
    )
    return {"calm": calm, "blew up": wild}


@pytest.mark.slow
def test_side_by_side_columns_share_rows_and_zoom_past_a_blowup(blowup, cases):
    """A column per run; the joint-speed row zooms to the calm run and names the blow-up's
    speed; the stopped run ends with a red X; every row is one scale across the columns."""
    fig = plotting.plot_side_by_side(blowup)
    axes = np.array(fig.axes).reshape(4, 2)
    assert [ax.get_title().split("\n")[0] for ax in axes[0]] == ["calm", "blew up"]
    assert "diverged at t = " in axes[0, 1].get_title()
    top = axes[0, 0].get_ylim()[1]
    assert 50.0 < top < 1000.0  # about the range below the blow-up, not its 5000 deg/s
    assert axes[0, 1].get_ylim() == axes[0, 0].get_ylim()  # shared row
    note = [t.get_text() for t in axes[0, 1].texts]
    assert any("off scale: joint 2 reaches 5000 deg/s" in n for n in note), note
    xs = [ln for ln in axes[0, 1].lines if ln.get_marker() == "X"]
    assert xs and xs[0].get_ydata()[0] < top  # the stop's mark inside the zoomed axes
    assert axes[3, 0].get_ylabel() == "rank(Q) [-]"
    assert fig.legends and "joint 1" in [t.get_text() for t in fig.legends[0].get_texts()]
    assert _overlaps(fig) == [] and _outside_figure(fig) == []
    # without a blow-up nothing is zoomed: the peaks are in range
    calm = plotting.plot_side_by_side(cases)
    assert calm.axes[0].get_ylim()[1] >= 812.3
    assert _overlaps(calm) == [] and _outside_figure(calm) == []


def test_joint_speed_comparison_bars_are_the_summary_peaks(cases, blowup):
    """Bars per joint and for the RMS of |q'|, at the values of flexarm.metrics.summarize; a
    stopped run has no bars but red crosses and a legend entry saying so."""
    from flexarm.metrics import summarize

    fig = plotting.plot_joint_speed_comparison(cases)
    ax_q, ax_v, ax_b = fig.axes
    done = cases["Case 2"]
    mob = summarize(done)["mobility"]
    want = [mob["joints"][f"joint{j}"]["peak_qd_deg_s"] for j in (1, 2, 3)]
    want.append(mob["rms_qd_norm_deg_s"])
    heights = [p.get_height() for p in ax_b.patches]
    assert heights == pytest.approx(want)  # the diverged Case 3 has no bars
    assert [t.get_text() for t in ax_b.get_xticklabels()] == [
        "joint 1",
        "joint 2",
        "joint 3",
        "RMS of |q'|",
    ]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "Case 3: diverged at t = 2.000 s (no bars)" in labels
    assert _overlaps(fig) == [] and _outside_figure(fig) == []
    zoomed = plotting.plot_joint_speed_comparison(blowup)
    assert zoomed.axes[0].get_ylim()[1] < 1000.0
    assert any("off scale" in t.get_text() for t in zoomed.axes[0].texts)


def _sweep_table(statuses):
    n = len(statuses)
    return pd.DataFrame(
        {
            "value": [0.1 * (k + 1) for k in range(n)],
            "peak_qd_deg_s": [
                100.0 + k if s == "completed" else 9e9 for k, s in enumerate(statuses)
            ],
            "status": statuses,
            "stop_time_s": [
                np.nan if s == "completed" else 1.8 + 0.001 * k for k, s in enumerate(statuses)
            ],
        }
    )


def test_sensitivity_marks_stopped_runs_never_as_values():
    """plot_sensitivity draws a stopped run as a marker on the axes' bottom edge with a legend
    entry (a red x for 'diverged'), breaks the line there, and shows the stop times below."""
    table = _sweep_table(["completed", "diverged", "completed", "limit exceeded", "completed"])
    fig = plotting.plot_sensitivity(table, "value", "peak_qd_deg_s")
    ax, ax_t = fig.axes
    data_lines = [ln for ln in ax.lines if ln.get_transform() is ax.transData]
    assert all(np.nanmax(np.asarray(ln.get_ydata(), dtype=float)) < 1e3 for ln in data_lines)
    y = np.asarray(data_lines[0].get_ydata(), dtype=float)
    assert np.isnan(y[1]) and np.isnan(y[3])  # the line breaks at the stopped runs
    labels = ax.get_legend_handles_labels()[1]
    assert (
        "diverged (stopped: no value)" in labels and "limit exceeded (stopped: no value)" in labels
    )
    red = [ln for ln in ax.lines if ln.get_label().startswith("diverged")][0]
    assert red.get_marker() == "x" and red.get_color() == "red"
    assert list(red.get_ydata()) == [0.0]  # axes units: on the bottom edge
    assert ax_t.get_ylabel() == "stop time [s]"
    assert sorted(np.concatenate([ln.get_ydata() for ln in ax_t.lines])) == pytest.approx(
        [1.801, 1.803]
    )
    assert _overlaps(fig) == [] and _outside_figure(fig) == []
    # every run stopped: no value at all, and the panel says so
    allgone = plotting.plot_sensitivity(_sweep_table(["diverged"] * 3), "value", "peak_qd_deg_s")
    assert any("no run completed" in t.get_text() for t in allgone.axes[0].texts)
    legend = allgone.axes[0].get_legend()  # the one entry, the stop marks, has its legend
    assert [t.get_text() for t in legend.get_texts()] == ["diverged (stopped: no value)"]
    assert _overlaps(allgone) == []
    # a table without a status column: every row is a value, one panel
    plain = plotting.plot_sensitivity(table.drop(columns="status"), "value", "peak_qd_deg_s")
    assert len(plain.axes) == 1


def _check_panel_widths(fig):
    """On a drawn figure: every panel spans most of the figure's width, and the x label is on
    the bottom panel only."""
    for ax in fig.axes:
        assert ax.get_position().width > 0.75, ax.get_title()
    assert [bool(ax.get_xlabel()) for ax in fig.axes][-1]
    assert sum(bool(ax.get_xlabel()) for ax in fig.axes) == 1


def test_the_comparison_panels_keep_the_width(cases):
    """The legend is no longer beside each panel of the comparison (the multi-case figures are
    checked the same way above)."""
    fig = plotting.plot_comparison(cases)
    assert _outside_figure(fig) == []  # draws the figure
    _check_panel_widths(fig)


def test_joint_speeds_zoom_past_a_stopped_runs_blowup(blowup):
    """A stopped run's panel zooms to its speeds before the blow-up and names the peak it
    reached; the stop's X stays inside; a completed run's panel keeps its peak marker."""
    fig = plotting.plot_joint_speeds(blowup)
    ax_calm, ax_wild = fig.axes[:2]
    top = ax_wild.get_ylim()[1]
    assert top < 1000.0  # not the 5000 deg/s of the blow-up
    notes = [t.get_text() for t in ax_wild.texts]
    assert any("off scale: joint 2 reaches 5000.0 deg/s" in n for n in notes), notes
    xs = [ln for ln in ax_wild.lines if ln.get_marker() == "X"]
    assert xs and ax_wild.get_ylim()[0] < xs[0].get_ydata()[0] < top
    assert ax_calm.get_ylim()[1] >= 50.0
    assert any(t.get_text().startswith("peak: joint 2") for t in ax_calm.texts)
    assert _overlaps(fig) == [] and _outside_figure(fig) == []


def test_glyphs_missing_from_the_font_are_one_flexarm_warning(tmp_path):
    """A name in CJK glyphs: one FlexarmWarning naming the characters, not matplotlib's many."""
    import warnings

    import matplotlib.pyplot as plt

    from flexarm.exceptions import FlexarmWarning
    from flexarm.plotting import save_figure

    fig = plt.figure()
    fig.suptitle("arm 機械アーム")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        save_figure(fig, tmp_path / "cjk.png")
    plt.close(fig)
    ours = [w for w in caught if issubclass(w.category, FlexarmWarning)]
    assert len(ours) == 1 and "機" in str(ours[0].message)
    assert not [w for w in caught if "missing from font" in str(w.message)]


def test_eleven_cases_get_eleven_colours():
    """The 10-colour cycle gave two of eleven strategies the same colour."""
    from flexarm.plotting import _case_colors

    for n in (3, 11, 20, 25):
        assert len({tuple(c) for c in _case_colors(n)}) == n


def test_a_named_link_keeps_its_name_in_the_figures():
    """A link named forearm in the model file is 'forearm (link 3)' in the tip-deflection plot."""
    import flexarm
    from flexarm.config import from_dict, to_dict
    from flexarm.plotting import plot_tip_deflection

    d = to_dict(flexarm.load(PAPER))
    d["arm"]["links"][2]["name"] = "forearm"
    d["simulation"]["t_end"] = 0.05
    d["strategy"] = {"name": "pseudoinverse"}
    fig = plot_tip_deflection(flexarm.run(from_dict(d)))
    assert "forearm (link 3)" in [ln.get_label() for ln in fig.axes[0].lines]


def test_identical_runs_say_so_in_the_comparison_legend():
    """Case 3 equals Case 2 on the paper arm: the legend says its curve hides under Case 2's."""
    import flexarm
    from flexarm.config import from_dict, to_dict
    from flexarm.plotting import plot_comparison

    base = to_dict(flexarm.load(PAPER))
    base["simulation"]["t_end"] = 0.3
    runs = {}
    for name in ("vibration", "vibration_mobility", "pseudoinverse"):
        d = dict(
            base,
            strategy={"name": name, "xi_c": 0.7} if name != "pseudoinverse" else {"name": name},
        )
        runs[name] = flexarm.run(from_dict(d))
    fig = plot_comparison(runs)
    labels = {ln.get_label() for ln in fig.axes[0].lines}
    assert "vibration_mobility (= vibration: drawn under it)" in labels
    assert "pseudoinverse" in labels


def test_a_sweep_over_two_keys_draws_a_line_per_value_of_the_other_with_units():
    """Two swept keys on one x axis: a line per value of the second, not one zig-zag line."""
    import pandas as pd

    from flexarm.plotting import plot_sweep

    rows = [
        {"strategy": "weighted", "strategy.xi_c": xi, "simulation.dt": dt, "status": "completed",
         "residual_mm": xi * dt * 1e3}
        for xi in (0.3, 0.5, 0.7) for dt in (1e-3, 5e-4)
    ]  # fmt: skip
    fig = plot_sweep(pd.DataFrame(rows), "strategy.xi_c", "residual_mm")
    ax = fig.axes[0]
    labels = [ln.get_label() for ln in ax.lines if not ln.get_label().startswith("_")]
    assert len(labels) == 2 and all("simulation.dt = " in lb for lb in labels)
    assert ax.get_ylabel() == "residual [mm]" and ax.get_xlabel() == "strategy.xi_c"
    fig2 = plot_sweep(pd.DataFrame(rows), "simulation.dt", "residual_mm")
    assert fig2.axes[0].get_xlabel() == "simulation.dt [s]"


LONG = "a strategy label a user chose, long enough to run past any panel of a figure " * 2


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(  # stacked panels, a figure legend
            lambda c: plotting.plot_tip_deflection(c), id="tip_deflection"
        ),
        pytest.param(  # one panel and a colour bar
            lambda c: plotting.plot_stick_figures(c[LONG]), id="stick_figures", marks=SLOW
        ),
    ],
)
def test_long_titles_are_wrapped_not_cut_off(synthetic_result, diverged_result, make, tmp_path):
    """Titles carry the user's names (cases, links, models): a long one is wrapped when the
    figure is saved, so that no title runs past the figure's edge or over another label."""
    cases = {LONG: synthetic_result, "Case 3": diverged_result}
    fig = make(cases)
    fig.suptitle(fig.get_suptitle() + ": " + LONG)
    assert _outside_figure(fig), "the check would not notice a title cut off"
    plotting.save_figure(fig, tmp_path / "long.png")
    assert _outside_figure(fig) == []
    assert _overlaps(fig) == []
    assert LONG.split()[-1] in fig.get_suptitle().split()  # wrapped, nothing dropped


def test_fit_titles_leaves_short_titles_alone(cases, tmp_path):
    fig = plotting.plot_ee_vibration(cases)
    before = [ax.get_title() for ax in fig.axes] + [fig.get_suptitle()]
    plotting.save_figure(fig, tmp_path / "short.png")
    assert [ax.get_title() for ax in fig.axes] + [fig.get_suptitle()] == before


def test_footnote_of_the_pareto_figure_is_wrapped(tmp_path):
    """A figure text anchored at the left (the Pareto figure's footnote) keeps to the figure."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3), layout="constrained")
    fig.add_subplot().set_title("t")
    note = fig.supxlabel("not drawn: " + ", ".join(f"s{k} ({k} deg/s)" for k in range(60)))
    note.set(x=0.01, ha="left", fontsize=7)
    plotting.save_figure(fig, tmp_path / "note.png")
    assert note.get_text().count("\n") >= 1
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    assert note.get_window_extent(canvas.get_renderer()).x1 <= fig.bbox.x1 + 1

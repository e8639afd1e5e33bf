"""Figures and animations of :class:`~flexarm.results.Result` objects (matplotlib).

matplotlib is imported lazily inside the functions, so importing :mod:`flexarm` (or this
module) never pulls it in, and the simulation core never depends on it.  Figures are built
with the object-oriented API (:class:`matplotlib.figure.Figure`), not registered with pyplot:
they need no GUI backend, are garbage-collected normally and display in Jupyter as-is.  When
no display is available and no backend was chosen, the Agg backend is selected.

Every function takes one :class:`Result` or a ``{label: Result}`` dict (where it makes sense)
and returns the Figure; :func:`save_figure` writes it atomically as PNG.  Lengths are shown in
[mm] or [m], angular speeds in [deg/s] (plots are the only place where degrees appear).
"""

from __future__ import annotations

import math
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from flexarm._io import atomic_path
from flexarm.results import Result

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    from matplotlib.artist import Artist
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.transforms import Bbox
    from matplotlib.typing import LegendLocType

__all__ = [
    "animate",
    "plot_ee_path",
    "plot_joint_angles",
    "plot_torques",
    "plot_sweep",
    "plot_comparison",
    "plot_joint_speed_comparison",
    "plot_side_by_side",
    "auto_exaggeration",
    "plot_diagnostics",
    "plot_ee_vibration",
    "plot_joint_speeds",
    "plot_manipulability",
    "plot_self_motion_map",
    "plot_sensitivity",
    "plot_stick_figures",
    "plot_tip_deflection",
    "plot_tracking_errors",
    "fit_titles",
    "save_figure",
    "save_standard_figures",
]

#: Width of multi-panel figures [in].
FIG_WIDTH = 8.0
#: Height per panel [in].
PANEL_HEIGHT = 2.4
#: Default PNG resolution [dots per inch].
DPI = 120

Results = Result | Mapping[str, Result] | Iterable[Result]


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _has_display() -> bool:
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _mpl() -> Any:
    """Import matplotlib, selecting Agg when there is no display and no explicit backend."""
    import matplotlib

    if (
        "matplotlib.pyplot" not in sys.modules
        and not os.environ.get("MPLBACKEND")
        and not _has_display()
    ):
        matplotlib.use("Agg")
    return matplotlib


def _figure(width: float, height: float, dpi: float | None = None) -> Figure:
    _mpl()
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), dpi=dpi, layout="constrained")


def _as_results(results: Results) -> dict[str, Result]:
    """Normalise a Result / dict / iterable of Results to an ordered ``{label: Result}``."""
    if isinstance(results, Result):
        return {results.name: results}
    if isinstance(results, Mapping):
        out = dict(results)
    else:
        out = {}
        for r in results:
            label, k = r.name, 2
            while label in out:
                label, k = f"{r.name} ({k})", k + 1
            out[label] = r
    if not out:
        raise ValueError("no results to plot")
    for label, r in out.items():
        if not isinstance(r, Result):
            raise TypeError(f"{label!r} is a {type(r).__name__}, not a flexarm Result")
    return out


def _case_colors(n: int) -> list[Any]:
    """N distinct colours: tab10 up to 10 cases, tab20 up to 20, then a sampled colormap.

    Eleven strategies on tab10 gave two of them one colour.
    """
    cmaps = _mpl().colormaps
    if n <= 10:
        return [cmaps["tab10"](i) for i in range(n)]
    if n <= 20:
        # tab20 pairs a dark and a light shade: the dark ones first, then the light ones
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [cmaps["tab20"](order[i]) for i in range(n)]
    return [cmaps["turbo"](i / max(n - 1, 1)) for i in range(n)]


def _t_limits(rs: Mapping[str, Result]) -> tuple[float, float]:
    t0 = min(float(r.time[0]) if r.time.size else 0.0 for r in rs.values())
    ends = []
    for r in rs.values():
        te = float(r.ds.attrs.get("t_end", math.nan))
        ends.append(te if math.isfinite(te) else (float(r.time[-1]) if r.time.size else 1.0))
    t1 = max(ends)
    return (t0, t1 if t1 > t0 else t0 + 1.0)


def _last_finite(y: np.ndarray) -> float:
    y = np.asarray(y, dtype=float)
    ok = np.flatnonzero(np.isfinite(y))
    return float(y[ok[-1]]) if ok.size else 0.0


def _stop_time(r: Result) -> float:
    ts = float(r.ds.attrs.get("stop_time", math.nan))
    if not math.isfinite(ts):
        ts = float(r.time[-1]) if r.time.size else 0.0
    return ts


def _mark_motion_end(ax: Axes, r: Result) -> None:
    te = r.motion_end
    if math.isfinite(te):
        ax.axvline(te, color="0.35", ls="--", lw=1.0, label=f"motion end ({te:g} s)")


def _red_note(ax: Axes, x: float, y: float, text: str, va: str) -> None:
    """A red note on a white box at axes coordinates (x, y): an off-scale value, a stop."""
    ax.text(
        x,
        y,
        text,
        transform=ax.transAxes,
        va=va,
        fontsize="small",
        color="red",
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8},
    )


def _plot_stop(ax: Axes, x: float, y: float, ms: float = 10, **style: Any) -> None:
    """The X that marks where a run stopped (``style``: colour, label, zorder, ...; red)."""
    style.setdefault("color", "red")
    ax.plot([x], [y], ls="none", marker="X", ms=ms, **style)


def _mark_divergence(ax: Axes, r: Result, y: float) -> None:
    if not r.diverged:
        return
    ts = _stop_time(r)
    note = f"diverged at t = {ts:.3f} s"
    _plot_stop(ax, ts, y, label=note, zorder=5)
    ax.annotate(
        note,
        xy=(ts, y),
        xytext=(-8, 8),
        textcoords="offset points",
        ha="right",
        color="red",
        fontsize="small",
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8},
    )


def _finish(ax: Axes, *, xlabel: str, ylabel: str, title: str, legend_loc: str = "best") -> None:
    """Labels, title, grid and (with more than one labelled line) a legend.

    ``legend_loc="outside"`` puts the legend to the right of the axes, clear of the data;
    ``"none"`` draws none.
    """
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize="medium")
    ax.grid(True, alpha=0.3)
    handles, _labels = ax.get_legend_handles_labels()
    if len(handles) > 1 and legend_loc != "none":
        if legend_loc == "outside":
            ax.legend(
                loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0
            )
        else:
            ax.legend(loc=cast("LegendLocType", legend_loc), fontsize="small", framealpha=0.8)


def _figure_legend(fig: Figure, axes: Iterable[Axes], ncol: int | None = None) -> None:
    """One legend for the whole figure, centred below the panels, across the full width.

    It holds each distinct label of ``axes`` once (panels that repeat the same lines share
    it), in ``ncol`` columns (default: as many as fit, at most 5), so that no panel loses a
    quarter of its width to a legend of its own.  With a single label there is none.
    """
    seen: dict[str, Artist] = {}
    for ax in axes:
        for h, lb in zip(*ax.get_legend_handles_labels(), strict=True):
            if lb and not lb.startswith("_") and lb not in seen:
                seen[lb] = h
    if len(seen) < 2:
        return
    labels = list(seen)
    if ncol is None:
        ncol = 1
        for n in range(min(len(labels), 5), 1, -1):
            rows = -(-len(labels) // n)  # matplotlib fills the columns one after the other
            cols = [labels[k * rows : (k + 1) * rows] for k in range(n)]
            # "small" text: ~0.065 in a character; handle, padding and spacing ~0.5 in
            need = sum(0.065 * max(map(len, c)) + 0.5 for c in cols if c)
            if need <= 0.95 * fig.get_figwidth():
                ncol = n
                break
    fig.legend(
        list(seen.values()),
        labels,
        loc="outside lower center",
        ncol=ncol,
        fontsize="small",
        frameon=False,
        handlelength=1.8,
        columnspacing=1.2,
    )


def _bottom_xlabel(axes: Sequence[Axes]) -> None:
    """Keep the x label on the bottom panel only (stacked panels share their x axis)."""
    for ax in axes[:-1]:
        ax.set_xlabel("")


def _set_log(ax: Axes, *arrays: np.ndarray, min_decades: float = 0.0) -> bool:
    """Log y scale if the data has positive finite values spanning >= ``min_decades``.

    Returns:
        Whether the log scale was set.
    """
    if not arrays:
        return False
    vals = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    if pos.size and math.log10(pos.max() / pos.min()) >= min_decades:
        ax.set_yscale("log", nonpositive="mask")
        return True
    return False


def _panels(n: int, sharey: bool) -> tuple[Figure, list[Axes]]:
    fig = _figure(FIG_WIDTH, PANEL_HEIGHT * n + 0.7)
    axes = fig.subplots(n, 1, sharex=True, sharey=sharey, squeeze=False)[:, 0]
    return fig, list(axes)


def _close_panels(
    fig: Figure, axes: Sequence[Axes], rs: Mapping[str, Result], title: str
) -> Figure:
    """Finish a figure of one time panel per case.

    The cases' time span, the bottom panel's x label, one legend for the figure, the title.
    """
    axes[0].set_xlim(*_t_limits(rs))
    _bottom_xlabel(axes)
    _figure_legend(fig, axes)
    fig.suptitle(title)
    return fig


def _time_panels(
    results: Results,
    sharey: bool,
    title: str,
    ylabel: str,
    draw: Callable[[Axes, str, Result], float],
) -> Figure:
    """A figure of one time panel per case, the frame every time-history plot shares.

    ``draw(ax, label, r)`` plots one case on its panel and returns the y at which a run that stopped
    early is marked; the end of the commanded motion, the labels, the legend and the title are
    added here.
    """
    rs = _as_results(results)
    fig, axes = _panels(len(rs), sharey)
    for ax, (label, r) in zip(axes, rs.items(), strict=True):
        y_stop = draw(ax, label, r)
        _mark_motion_end(ax, r)
        _mark_divergence(ax, r, y_stop)
        _finish(ax, xlabel="t [s]", ylabel=ylabel, title=ax.get_title() or label, legend_loc="none")
    return _close_panels(fig, axes, rs, title)


def _no_data(ax: Axes, text: str = "not computed by this strategy") -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


# --------------------------------------------------------------------------------------------
# time histories
# --------------------------------------------------------------------------------------------
def plot_ee_vibration(results: Results, sharey: bool = True) -> Figure:
    """End-effector vibration ``x_actual - x_nominal`` (x, y components and norm) vs time.

    One panel per case, y axes shared so cases compare (paper Figs. 2, 3, 7).  The end of the
    commanded motion is a dashed vertical line; a diverged run ends with a red X.

    Args:
        results: one result or ``{label: result}``.
        sharey: share the y axis between panels.

    Returns:
        The figure.
    """

    def draw(ax: Axes, label: str, r: Result) -> float:
        t = r.time
        d = np.asarray(r.ds["deflection_ee"].values, dtype=float) * 1e3
        nrm = np.linalg.norm(d, axis=1)
        ax.plot(t, d[:, 0], lw=0.9, color="tab:blue", label="x component")
        ax.plot(t, d[:, 1], lw=0.9, color="tab:orange", label="y component")
        ax.plot(t, nrm, lw=1.3, color="k", label="norm")
        return _last_finite(nrm)

    title = "End-effector vibration (actual - nominal position)"
    return _time_panels(results, sharey, title, "deflection [mm]", draw)


def _flexible_link_names(r: Result) -> list[str]:
    """The model file's names of the flexible links, in ``flink`` order (from the flex labels)."""
    names: list[str] = []
    for label in r.ds["flex"].values:
        name = str(label).rsplit(".mode", 1)[0]
        if name not in names:
            names.append(name)
    return names


def plot_tip_deflection(results: Results, sharey: bool = True) -> Figure:
    """Transverse tip deflection [mm] of every flexible link (in its own frame) vs time.

    A line per flexible link, a panel per case (``sharey``: one y scale for all panels).
    """

    def draw(ax: Axes, label: str, r: Result) -> float:
        t = r.time
        da = r.ds["tip_deflection"]
        last = 0.0
        names = _flexible_link_names(r)
        for k, n in enumerate(r.ds["flink"].values):
            y = np.asarray(da.values[:, k], dtype=float) * 1e3
            name = names[k] if k < len(names) else f"link{int(n)}"
            ax.plot(t, y, lw=1.0, label=name if name == f"link{int(n)}" else f"{name} (link {n})")
            last = _last_finite(y)
        if r.ds.sizes["flink"] == 0:
            _no_data(ax, "no flexible links")
        return last

    title = "Tip deflection of the flexible links"
    return _time_panels(results, sharey, title, "tip deflection [mm]", draw)


def plot_tracking_errors(results: Results, log: bool = False, sharey: bool = True) -> Figure:
    """Nominal and actual end-effector tracking errors [mm] vs time, a panel per case.

    ``log``: a logarithmic y axis; ``sharey``: one y scale for all panels.
    """

    def draw(ax: Axes, label: str, r: Result) -> float:
        t = r.time
        en = np.asarray(r.ds["err_nominal"].values, dtype=float) * 1e3
        ea = np.asarray(r.ds["err_actual"].values, dtype=float) * 1e3
        ax.plot(t, en, lw=1.2, label="nominal |xi(q) - x_d|")
        ax.plot(t, ea, lw=1.0, label="actual |x - x_d|")
        if log:
            _set_log(ax, en, ea)
        return _last_finite(ea)

    title = "End-effector tracking errors"
    return _time_panels(results, sharey, title, "tracking error [mm]", draw)


def plot_joint_angles(results: Results, sharey: bool = False) -> Figure:
    """Joint angles q(t) [deg], a line per joint, a panel per case."""

    def draw(ax: Axes, label: str, r: Result) -> float:
        q = np.degrees(np.asarray(r.ds["q"].values, dtype=float))
        for k, j in enumerate(r.ds["joint"].values):
            ax.plot(r.time, q[:, k], lw=1.1, label=f"joint {int(j)}")
        return _last_finite(q[:, 0]) if q.size else 0.0

    return _time_panels(results, sharey, "Joint angles", "joint angle [deg]", draw)


def plot_torques(results: Results, sharey: bool = False) -> Figure:
    """Joint torques tau(t) of eq. (10) [N m], a line per joint, a panel per case."""

    def draw(ax: Axes, label: str, r: Result) -> float:
        tau = np.asarray(r.ds["tau"].values, dtype=float)
        for k, j in enumerate(r.ds["joint"].values):
            ax.plot(r.time, tau[:, k], lw=1.1, label=f"joint {int(j)}")
        if np.isfinite(tau).any() and np.nanmax(np.abs(tau)) > 0:
            lim = np.nanpercentile(np.abs(tau), 99.5)
            if np.nanmax(np.abs(tau)) > 20 * max(lim, 1e-300):  # a blow-up: keep the rest visible
                ax.set_ylim(-1.5 * lim, 1.5 * lim)
                peak = np.nanmax(np.abs(tau))
                ax.set_title(f"{label} (clipped: peak {peak:.3g} N m)")
        return 0.0

    return _time_panels(results, sharey, "Joint torques, eq. (10)", "joint torque [N m]", draw)


def plot_ee_path(results: Results) -> Figure:
    """The end-effector path in the plane [m], and its deviation from the desired path [mm].

    The paths differ by millimetres over metres, which the plane cannot show: the second
    panel gives ``|x_actual - x_desired|`` against time, on a log axis where a run that
    diverged would flatten the others.
    """
    rs = _as_results(results)
    fig = _figure(11.0, 5.0)
    ax, dev = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    colors = _case_colors(len(rs))
    first = True
    curves = []
    for (label, r), color in zip(rs.items(), colors, strict=True):
        xd = np.asarray(r.ds["x_desired"].values, dtype=float)
        xa = np.asarray(r.ds["x_actual"].values, dtype=float)
        if first:
            ax.plot(xd[:, 0], xd[:, 1], color="k", lw=2.5, alpha=0.25, label="desired")
            ax.plot(xd[:1, 0], xd[:1, 1], "ko", ms=5, label="start")
            first = False
        ax.plot(xa[:, 0], xa[:, 1], color=color, lw=1.0, label=f"{label}: actual")
        e = 1e3 * np.linalg.norm(xa - xd, axis=1)
        curves.append(e)
        dev.plot(r.time, e, color=color, lw=1.0)
        if r.stopped and xa.size:
            ax.plot(xa[-1:, 0], xa[-1:, 1], marker="x", ms=9, mew=2, color=color)
            _plot_stop(dev, float(r.time[-1]), _last_finite(e), color=color)
    ax.set_aspect("equal", adjustable="datalim")
    _finish(ax, xlabel="x [m]", ylabel="y [m]", title="path", legend_loc="none")
    _set_log(dev, *curves, min_decades=2.0)
    _finish(
        dev,
        xlabel="t [s]",
        ylabel="|x_actual - x_desired| [mm]",
        title="deviation from the desired path",
        legend_loc="none",
    )
    _figure_legend(fig, [ax], ncol=2)
    fig.suptitle("End-effector path (x: run stopped early)")
    return fig


def plot_joint_speeds(results: Results, sharey: bool = False) -> Figure:
    """Joint speeds [deg/s] per joint vs time, annotating the peak |speed| and its time.

    A run that stopped after a blow-up (beyond three times its speeds before the last 5 % of
    its duration) is zoomed to the speeds before it, and a note gives the peak it reached.

    Args:
        results: one result or ``{label: result}``.
        sharey: share the y axis between panels (off by default: a spike would flatten the
            other cases).

    Returns:
        The figure.
    """
    rs = _as_results(results)
    t_lo, t_hi = _t_limits(rs)

    def draw(ax: Axes, label: str, r: Result) -> float:
        t = r.time
        qd = np.degrees(np.asarray(r.ds["qd"].values, dtype=float))
        for k, j in enumerate(r.ds["joint"].values):
            ax.plot(t, qd[:, k], lw=1.0, label=f"joint {int(j)}")
        # a run that blew up before it stopped: zoom to the speeds before the blow-up
        zoom = None if sharey else _blowup_zoom([(r, qd)])
        a = np.where(np.isfinite(qd), np.abs(qd), -np.inf)
        if a.size and np.isfinite(a).any() and a.max() > -np.inf:
            i, k = cast(tuple[int, int], np.unravel_index(int(np.argmax(a)), a.shape))
            j, v, tp = int(r.ds["joint"].values[k]), float(qd[i, k]), float(t[i])
            left = (tp - t_lo) > 0.5 * (t_hi - t_lo)
            if zoom is None:
                ax.plot([tp], [v], ls="none", marker="o", mfc="none", mec="k", ms=8)
                ax.annotate(
                    f"peak: joint {j}, {abs(v):.1f} deg/s at t = {tp:.2f} s",
                    xy=(tp, v),
                    xytext=(-12 if left else 12, -14 if v > 0 else 14),
                    textcoords="offset points",
                    ha="right" if left else "left",
                    va="center",
                    fontsize="small",
                    arrowprops={"arrowstyle": "-", "color": "0.3", "lw": 0.8},
                )
            else:
                ax.set_ylim(*zoom)
                _red_note(
                    ax,
                    0.02,
                    0.95,
                    f"off scale: joint {j} reaches {abs(v):.1f} deg/s at t = {tp:.3f} s",
                    "top",
                )
        y_stop = _last_finite(qd[:, 0]) if qd.size else 0.0
        return y_stop if zoom is None else _inside(y_stop, zoom)

    return _time_panels(rs, sharey, "Joint speeds", "joint speed [deg/s]", draw)


def plot_manipulability(results: Results) -> Figure:
    """Manipulability ``sqrt(det(J J^T))`` of several cases on one axis, sigma_min(J) below.

    Args:
        results: one result or ``{label: result}`` (paper Fig. 6 compares the cases).

    Returns:
        The figure (two panels).
    """
    rs = _as_results(results)
    fig = _figure(FIG_WIDTH, 2 * PANEL_HEIGHT + 0.9)
    ax_m, ax_s = fig.subplots(2, 1, sharex=True)
    styles = ("-", "--", ":", "-.")  # identical runs (Case 3 = Case 2 here) stay visible
    for n, (color, (label, r)) in enumerate(zip(_case_colors(len(rs)), rs.items(), strict=True)):
        t = r.time
        m = np.asarray(r.ds["manipulability"].values, dtype=float)
        s = np.asarray(r.ds["sigma_min"].values, dtype=float)
        ls = styles[n % len(styles)]
        ax_m.plot(t, m, color=color, lw=1.4, ls=ls, label=label)
        ax_s.plot(t, s, color=color, lw=1.4, ls=ls, label=label)
        if r.diverged:
            # in the legend, not as text: several cases may stop at the same place
            ts = _stop_time(r)
            for ax, y in ((ax_m, m), (ax_s, s)):
                _plot_stop(
                    ax,
                    ts,
                    _last_finite(y),
                    ms=9,
                    color=color,
                    markeredgecolor="red",
                    label=f"{label}: diverged at t = {ts:.3f} s",
                )
    _finish(
        ax_m,
        xlabel="t [s]",
        ylabel="manipulability [m^2]",
        title="sqrt(det(J J^T))",
        legend_loc="none",
    )
    _finish(
        ax_s,
        xlabel="t [s]",
        ylabel="sigma_min(J) [m/rad]",
        title="smallest singular value of J",
        legend_loc="none",
    )
    _bottom_xlabel([ax_m, ax_s])
    _figure_legend(fig, [ax_m, ax_s])  # both panels show the same cases
    ax_m.set_xlim(*_t_limits(rs))
    fig.suptitle("Manipulability")
    return fig


def plot_diagnostics(result: Result) -> Figure:
    """Redundancy-resolution diagnostics of one run vs time.

    Panels: coupling ``|P^T G n|`` (log), sigma_min(J) (log), ``rank_A`` / ``rank_Q``, and the
    residual ``|A eps1 - b|`` (log).  The time of the peak joint speed is a dotted line in each
    panel, to tell an algorithmic singularity (coupling collapses) from a kinematic one
    (sigma_min collapses).  Panels a strategy does not compute say so.

    Args:
        result: one result.

    Returns:
        The figure (2 x 2 panels).
    """
    _mpl()
    from matplotlib.ticker import MaxNLocator

    ds = result.ds
    t = result.time
    fig = _figure(FIG_WIDTH + 1.0, 2 * PANEL_HEIGHT + 1.2)
    axes = fig.subplots(2, 2, sharex=True)
    qd = np.abs(np.asarray(ds["qd"].values, dtype=float))
    t_peak = math.nan
    if qd.size and np.isfinite(qd).any():
        i = int(np.argmax(np.where(np.isfinite(qd), qd, -np.inf)) // qd.shape[1])
        t_peak = float(t[i])

    def series(ax: Axes, names: list[tuple[str, str]], ylabel: str, title: str, kind: str) -> None:
        arrays, lines = [], []
        for var, lab in names:
            y = np.asarray(ds[var].values, dtype=float)
            if np.isfinite(y).any():
                drawstyle = "steps-post" if kind == "rank" else "default"
                # a panel's one series is named by its title; only several need a legend
                label = lab if len(names) > 1 else None
                lines += ax.plot(t, y, lw=1.1, label=label, drawstyle=drawstyle)
                arrays.append(y)
        if not arrays:
            _no_data(ax)
        elif kind == "log":
            _set_log(ax, *arrays, min_decades=1.0)
        if kind == "rank":
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            top = max((float(np.nanmax(y)) for y in arrays), default=1.0)
            ax.set_ylim(-0.3, max(top, 1.0) + 0.3)  # whole ranks, 0 included
        if math.isfinite(t_peak):
            ax.axvline(
                t_peak, color="red", ls=":", lw=1.2, label=f"peak joint speed ({t_peak:.2f} s)"
            )
        _mark_motion_end(ax, result)
        _finish(ax, xlabel="t [s]", ylabel=ylabel, title=title, legend_loc="none")
        if len(lines) > 1:  # the series only; the time marks are in the figure's legend
            ax.legend(handles=lines, loc="best", fontsize="small", framealpha=0.8)

    def unit(var: str) -> str:
        u = str(ds[var].attrs.get("units", "") or "")
        return u if u not in ("", "1", "-") else "a.u."

    series(
        axes[0, 0],
        [("coupling", "|P^T G n|")],
        f"coupling [{unit('coupling')}]",
        "coupling |P^T G n|",
        "log",
    )
    series(axes[0, 1], [("sigma_min", "sigma_min(J)")], "sigma_min [m/rad]", "sigma_min(J)", "log")
    series(axes[1, 0], [("rank_A", "rank A"), ("rank_Q", "rank Q")], "rank [-]", "ranks", "rank")
    series(
        axes[1, 1],
        [("residual", "|A eps1 - b|")],
        f"residual [{unit('residual')}]",
        "residual",
        "log",
    )
    axes[0, 0].set_xlim(*_t_limits({result.name: result}))
    for ax in axes[0]:
        ax.set_xlabel("")
    _figure_legend(fig, [axes[0, 0]])  # the time marks, the same in every panel
    title = f"Diagnostics: {result.name}"
    if result.diverged:
        title += f" (diverged at t = {_stop_time(result):.3f} s)"
    fig.suptitle(title)
    return fig


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------
def _snapshot_indices(n_time: int, n: int) -> np.ndarray:
    if n_time == 0:
        return np.zeros(0, dtype=int)
    n = max(1, min(int(n), n_time))
    return np.unique(np.linspace(0, n_time - 1, n).round().astype(int))


def plot_stick_figures(result: Result, n_snapshots: int = 12) -> Figure:
    """Nominal (rigid) arm configurations at evenly spaced times, colour-graded in time.

    The desired end-effector path is dashed, the nominal end-effector path thin; joints are
    dots; equal aspect (paper Figs. 5, 8).

    Args:
        result: one result.
        n_snapshots: number of stick figures.

    Returns:
        The figure.
    """
    mpl = _mpl()
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    ds = result.ds
    t = result.time
    arm = np.asarray(ds["arm_nominal"].values, dtype=float)
    jp = [i for i in result.joint_points if 0 <= i < arm.shape[1]]
    fig = _figure(6.5, 5.5)
    ax = fig.subplots()
    cmap = mpl.colormaps["viridis"]
    t0 = float(t[0]) if t.size else 0.0
    t1 = float(t[-1]) if t.size > 1 else t0 + 1.0
    norm = Normalize(vmin=t0, vmax=t1)
    for n, i in enumerate(_snapshot_indices(t.size, n_snapshots)):
        col = cmap(norm(t[i]))
        label = "arm (nominal)" if n == 0 else None
        ax.plot(arm[i, :, 0], arm[i, :, 1], color=col, lw=1.6, label=label)
        if jp:
            ax.plot(arm[i, jp, 0], arm[i, jp, 1], ls="none", marker="o", ms=3.5, color=col)
    xd = np.asarray(ds["x_desired"].values, dtype=float)
    xn = np.asarray(ds["x_nominal"].values, dtype=float)
    ax.plot(xd[:, 0], xd[:, 1], "k--", lw=1.2, label="desired path")
    ax.plot(xn[:, 0], xn[:, 1], color="tab:red", lw=0.8, label="end-effector path (nominal)")
    ax.plot([0.0], [0.0], ls="none", marker="s", color="k", ms=6)
    ax.set_aspect("equal", adjustable="datalim")
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.85)
    cb.set_label("t [s]")
    title = f"Arm configurations (nominal): {result.name}"
    if result.diverged:
        title += f"\ndiverged at t = {_stop_time(result):.3f} s"
    _finish(ax, xlabel="x [m]", ylabel="y [m]", title=title)
    return fig


def _nice(k: float) -> float:
    """Round an exaggeration factor to an integer (<10) or two significant digits."""
    if k < 10:
        return float(max(1, round(k)))
    e = 10 ** math.floor(math.log10(k) - 1)
    return float(round(k / e) * e)


#: A deflection below this fraction of the arm's length is rounding, not a shape: the automatic
#: exaggeration leaves it at 1 (a strategy that keeps the links straight would otherwise be
#: drawn 1e20 times its rounding error).
VISIBLE = 1e-9


def auto_exaggeration(result: Result, fraction: float = 0.1) -> float:
    """Deformation scale making the largest centreline deflection ``fraction`` of the arm length.

    A deflection below :data:`VISIBLE` times the length counts as none.

    Args:
        result: one result.
        fraction: target largest displayed deflection / arm length [-].

    Returns:
        Factor ``k >= 1``, rounded (1 if the arm never deflects).
    """
    nom = np.asarray(result.ds["arm_nominal"].values, dtype=float)
    dfm = np.asarray(result.ds["arm_deformed"].values, dtype=float)
    if nom.shape[0] == 0:
        return 1.0
    d = np.linalg.norm(dfm - nom, axis=-1)
    d = d[np.isfinite(d)]
    length = float(np.nansum(np.linalg.norm(np.diff(nom[0], axis=0), axis=-1)))
    if not d.size or not math.isfinite(length) or length <= 0 or d.max() <= VISIBLE * length:
        return 1.0
    return _nice(fraction * length / float(d.max()))


def _fmt_k(k: float) -> str:
    return f"{k:.0f}" if float(k).is_integer() else f"{k:.3g}"


def animate(
    result: Result,
    path: str | os.PathLike[str],
    exaggeration: float | None = None,
    fps: int = 20,
    max_frames: int = 120,
    dpi: int = 80,
) -> Path:
    """Write a GIF of the arm: faint nominal stick figure, exaggerated deformed centreline.

    The deformed centreline is drawn as ``nominal + k (deformed - nominal)``; ``k`` defaults
    to :func:`auto_exaggeration` (largest deflection ~10 % of the arm length).  The figure is
    laid out once and only the arm and the time label are redrawn per frame; the GIF has one
    palette shared by all frames.  The file is written atomically.

    Args:
        result: one result.
        path: destination ``.gif`` (parent directory created).
        exaggeration: deformation scale ``k`` (``None``: automatic).
        fps: frames per second.
        max_frames: at most this many frames (time steps are sub-sampled evenly).
        dpi: resolution [dots per inch] of the 5 x 5 in frames.

    Returns:
        The destination path.
    """
    ds = result.ds
    t = result.time
    if t.size == 0:
        raise ValueError("cannot animate a result without time steps")
    k = auto_exaggeration(result) if exaggeration is None else float(exaggeration)
    nom = np.asarray(ds["arm_nominal"].values, dtype=float)
    shown = nom + k * (np.asarray(ds["arm_deformed"].values, dtype=float) - nom)
    xd = np.asarray(ds["x_desired"].values, dtype=float)
    idx = _snapshot_indices(t.size, max(1, int(max_frames)))
    jp = [i for i in result.joint_points if 0 <= i < nom.shape[1]]

    fig = _figure(5.0, 5.0, dpi=dpi)
    ax = fig.subplots()
    allpts = np.concatenate([nom[idx].reshape(-1, 2), shown[idx].reshape(-1, 2), xd, [[0, 0]]])
    allpts = allpts[np.all(np.isfinite(allpts), axis=1)]
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.08 * max(float((hi - lo).max()), 1e-9)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.plot(xd[:, 0], xd[:, 1], "k--", lw=1.0, label="desired path")
    (l_nom,) = ax.plot([], [], color="0.6", lw=3, alpha=0.45, label="nominal (rigid)")
    (l_def,) = ax.plot([], [], color="tab:blue", lw=2, label=f"deformed (x{_fmt_k(k)})")
    (l_jnt,) = ax.plot([], [], ls="none", marker="o", ms=4, color="tab:blue")
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize="small")
    _finish(
        ax,
        xlabel="x [m]",
        ylabel="y [m]",
        title=f"{result.name}\ndeformation exaggerated x{_fmt_k(k)}",
        legend_loc="lower right",
    )
    legend = ax.get_legend()

    def update(frame: int) -> None:
        i = int(idx[frame])
        l_nom.set_data(nom[i, :, 0], nom[i, :, 1])
        l_def.set_data(shown[i, :, 0], shown[i, :, 1])
        if jp:
            l_jnt.set_data(shown[i, jp, 0], shown[i, jp, 1])
        text = f"t = {t[i]:.2f} s"
        if result.diverged and i == t.size - 1:
            text += f"  (diverged at t = {_stop_time(result):.3f} s)"
        stamp.set_text(text)

    overlays = [legend] if legend is not None else []  # above the arm, as in a full redraw
    fit_titles(fig)  # a 5-inch frame and the model's name: wrap, do not cut
    frames = _render_frames(fig, [l_nom, l_def, l_jnt, stamp], update, len(idx), overlays)
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dest) as tmp:
        _write_gif(frames, tmp, fps)
    return dest


def _render_frames(
    fig: Figure,
    moving: list[Artist],
    update: Callable[[int], None],
    n_frames: int,
    overlays: Iterable[Artist] = (),
) -> np.ndarray:
    """Render ``n_frames`` frames of ``fig`` to RGBA arrays, laying the figure out only once.

    The first frame is drawn in full (the layout engine runs once), then the layout is frozen
    and the static part is kept as a bitmap: each frame restores it and redraws only the
    ``moving`` artists (in z-order) after ``update(frame)`` changed them.  ``overlays`` are
    static artists above all moving ones (a legend): they are pasted back from a bitmap, and
    only redrawn in frames where a moving artist reaches under them.

    Returns:
        The frames, shape ``(n_frames, height, width, 4)``, dtype uint8.
    """
    _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.transforms import Bbox

    canvas = FigureCanvasAgg(fig)
    update(0)
    canvas.draw()  # the one (constrained) layout pass
    fig.set_layout_engine("none")  # keep the positions it found
    overlays = list(overlays)
    for a in moving + overlays:
        a.set_animated(True)
    canvas.draw()  # the static background, without the moving artists and overlays
    background = canvas.copy_from_bbox(fig.bbox)
    renderer = canvas.get_renderer()
    for a in overlays:
        a.draw(renderer)
    patches = []
    for a in overlays:
        x0, y0, x1, y1 = a.get_window_extent(renderer).extents
        # whole pixels, 3 px wider: antialiased edges, and copy_from_bbox truncates
        box = Bbox.from_extents(
            math.floor(x0) - 3, math.floor(y0) - 3, math.ceil(x1) + 3, math.ceil(y1) + 3
        )
        patches.append((a, box, canvas.copy_from_bbox(box)))
    moving = sorted(moving, key=lambda a: a.get_zorder())
    frames = np.empty((n_frames, *np.asarray(canvas.buffer_rgba()).shape), dtype=np.uint8)
    for frame in range(n_frames):
        update(frame)
        canvas.restore_region(background)
        for a in moving:
            a.draw(renderer)
        for a, box, patch in patches:
            if any(_may_paint(m, box, renderer) for m in moving):
                a.draw(renderer)
            else:
                canvas.restore_region(patch)
        frames[frame] = np.asarray(canvas.buffer_rgba())
    return frames


def _may_paint(artist: Artist, box: Bbox, renderer: Any) -> bool:
    """Whether ``artist`` may paint pixels inside ``box`` (display coordinates); conservative.

    A line is tested segment by segment (separating axes: x, y and the segment's normal)
    against ``box`` widened by the line width, the marker radius and 2 px of antialiasing;
    other artists by their window extent.
    """
    from matplotlib.lines import Line2D

    if not artist.get_visible():
        return False
    if not isinstance(artist, Line2D):
        ext = artist.get_window_extent(renderer)
        return bool(np.isfinite(ext.extents).all() and ext.padded(2.0).overlaps(box))
    xy = artist.get_transform().transform(np.asarray(artist.get_xydata(), dtype=float))
    xy = xy[np.all(np.isfinite(xy), axis=1)]  # joining across gaps only widens the test
    if not len(xy):
        return False
    marker = artist.get_marker()
    ms = 0.0 if marker in (None, "", " ", "None", "none") else artist.get_markersize()
    ms += artist.get_markeredgewidth() if ms else 0.0
    # a line width covers half-width strokes and projecting caps; 2 px of antialiasing
    pad = (artist.get_linewidth() + 0.5 * ms) * artist.figure.dpi / 72.0 + 2.0
    x0, y0, x1, y1 = box.x0 - pad, box.y0 - pad, box.x1 + pad, box.y1 + pad
    p, q = (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    near = (lo[:, 0] <= x1) & (hi[:, 0] >= x0) & (lo[:, 1] <= y1) & (hi[:, 1] >= y0)
    corners = np.array([[x0, y0], [x1, y0], [x0, y1], [x1, y1]])
    d = q - p
    side = d[:, None, 0] * (corners[None, :, 1] - p[:, None, 1]) - d[:, None, 1] * (
        corners[None, :, 0] - p[:, None, 0]
    )
    crosses = (side.min(axis=1) <= 0) & (side.max(axis=1) >= 0)
    return bool(np.any(near & crosses))


def _gif_palette(frames: np.ndarray, n_colors: int = 256) -> tuple[np.ndarray, np.ndarray]:
    """One palette for all frames, and the frames as indices into it (GIF: <= 256 colours).

    The palette holds the ``n_colors`` most frequent colours of all frames (background, lines,
    text); every other colour (a rare antialiasing blend) maps to its nearest palette colour.
    Lossless when the frames have no more than ``n_colors`` colours.  Alpha is ignored.

    Args:
        frames: RGBA frames, shape ``(n, height, width, 4)``, dtype uint8.
        n_colors: palette size.

    Returns:
        ``(indices, palette)``: shapes ``(n, height, width)`` and ``(<= n_colors, 3)``, uint8.
    """
    code = np.ascontiguousarray(frames).view("<u4")[..., 0] & 0xFFFFFF  # 0xBBGGRR
    colors, counts = np.unique(code, return_counts=True)
    keep = colors[np.argsort(-counts, kind="stable")[:n_colors]]

    def rgb(c: np.ndarray) -> np.ndarray:
        return np.stack([c & 0xFF, (c >> 8) & 0xFF, (c >> 16) & 0xFF], axis=1).astype(np.int32)

    palette, all_rgb = rgb(keep), rgb(colors)
    nearest = np.empty(colors.size, dtype=np.uint8)
    for s in range(0, colors.size, 4096):  # bounded (4096, n_colors, 3) temporaries
        d2 = ((all_rgb[s : s + 4096, None, :] - palette[None, :, :]) ** 2).sum(axis=-1)
        nearest[s : s + 4096] = d2.argmin(axis=1)
    lut = np.zeros(1 << 24, dtype=np.uint8)
    lut[colors] = nearest
    return lut[code], palette.astype(np.uint8)


def _write_gif(frames: np.ndarray, path: Path, fps: int) -> None:
    """Write RGBA frames as a looping GIF with one shared palette (Pillow)."""
    from PIL import Image

    indices, palette = _gif_palette(frames)
    flat = palette.ravel().tolist()
    images = []
    for index in indices:
        im = Image.fromarray(index)  # mode "L"; putpalette makes it "P"
        im.putpalette(flat)
        images.append(im)
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=int(1000 / fps),
        loop=0,
        optimize=False,  # one shared palette: no per-frame palette pruning
    )


# --------------------------------------------------------------------------------------------
# parameter sweeps
# --------------------------------------------------------------------------------------------
_UNIT_SUFFIXES = (
    ("_deg_s", "deg/s"),
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_m_rad", "m/rad"),
    ("_m2", "m^2"),
    ("_mm", "mm"),
    ("_Nm", "N m"),
    ("_rad", "rad"),
    ("_s", "s"),
    ("_m", "m"),
)


def _label(column: str) -> str:
    """Axis label from a unit-suffixed column name: ``"dt_s"`` -> ``"dt [s]"``.

    A model-file key (``simulation.dt``) takes its unit from the schema (``[s]``), or none.
    """
    if "." in column:
        from flexarm.config import key_unit

        unit = key_unit(column)
        return f"{column} [{unit}]" if unit else column
    for suffix, unit in _UNIT_SUFFIXES:
        if column.endswith(suffix) and len(column) > len(suffix):
            return f"{column[: -len(suffix)]} [{unit}]"
    return f"{column} [-]"


#: How a run that did not complete is marked in the sweep figures: ``status -> (marker, colour)``.
_STOP_MARKS: dict[str, tuple[str, str]] = {
    "diverged": ("x", "red"),
    "limit exceeded": ("^", "darkorange"),
    "failed": ("s", "0.35"),
}


def _stop_mark(status: str) -> tuple[str, str]:
    return _STOP_MARKS.get(status, ("x", "red"))


def plot_sensitivity(
    table: pd.DataFrame,
    x: str,
    y: str,
    hue: str | None = None,
    *,
    logx: bool = False,
    logy: bool = False,
    xlabel: str | None = None,
    ylabel: str | None = None,
    title: str | None = None,
    status: str | None = "status",
    stop_time: str | None = "stop_time_s",
) -> Figure:
    """Line plot of a parameter sweep: ``y`` vs ``x``, one line per value of ``hue``.

    Axis labels default to the column names with their unit suffix turned into brackets
    (``"dt_s"`` -> ``"dt [s]"``, no suffix -> ``"[-]"``).

    A run that did not complete (its ``status`` column is not ``"completed"``) is never drawn
    as a value: its metric is only what the run reached when the divergence bound or a limit
    stopped it.  It is a marker on the bottom edge of the axes instead (a red x for
    ``"diverged"``, a triangle for ``"limit exceeded"``), with a legend entry, and the line
    breaks there.  When the table has a ``stop_time`` column, a second panel shows when each
    such run stopped.

    Args:
        table: one row per run.
        x: column swept.
        y: column plotted.
        hue: column distinguishing lines (``None``: one line).
        logx: logarithmic x axis.
        logy: logarithmic y axis.
        xlabel: x axis label override.
        ylabel: y axis label override.
        title: title override.
        status: column of the runs' status (``None`` or absent: every run completed).
        stop_time: column of the time a stopped run stopped [s] (``None`` or absent: no
            second panel).

    Returns:
        The figure.
    """
    for col in (x, y) + ((hue,) if hue else ()):
        if col not in table.columns:
            raise KeyError(f"column {col!r} not in table (columns: {list(table.columns)})")
    ok = np.ones(len(table), dtype=bool)
    if status is not None and status in table.columns:
        ok = (table[status].astype(str) == "completed").to_numpy()
    else:
        status = None
    with_stops = bool((~ok).any() and stop_time is not None and stop_time in table.columns)
    fig = _figure(6.5, 5.6 if with_stops else 4.0)
    if with_stops:
        ax, ax_t = fig.subplots(
            2, 1, sharex=True, gridspec_kw={"height_ratios": (2.0, 1.0)}, squeeze=True
        )
    else:
        ax, ax_t = fig.subplots(), None
    table = table.assign(_ok=ok)
    groups = [(None, table)] if hue is None else list(table.groupby(hue, sort=True))
    colors = _case_colors(len(groups))
    for (key, sub), color in zip(groups, colors, strict=True):
        sub = sub.sort_values(x)
        label = ("completed runs" if status else y) if key is None else f"{hue} = {key}"
        xs = sub[x].to_numpy()
        good = sub["_ok"].to_numpy(dtype=bool)
        # the line breaks at a stopped run: it is not interpolated across
        ys = np.where(good, _numeric(sub[y]), np.nan)
        shown = label if good.any() else None  # no legend entry for a line with no point
        ax.plot(xs, ys, marker="o", ms=4, lw=1.2, color=color, label=shown)
        for st in dict.fromkeys(sub.loc[~good, status].astype(str)) if status else ():
            rows = sub[(~good) & (sub[status].astype(str) == st)]
            marker, mcolor = _stop_mark(st)
            mcolor = mcolor if key is None else color
            what = st if key is None else f"{label}: {st}"
            ax.plot(
                rows[x].to_numpy(),
                np.zeros(len(rows)),
                ls="none",
                marker=marker,
                ms=9,
                mew=2,
                color=mcolor,
                transform=ax.get_xaxis_transform(),  # y in axes units: the bottom edge
                clip_on=False,
                zorder=5,
                label=f"{what} (stopped: no value)",
            )
            if ax_t is not None:
                ax_t.plot(
                    rows[x].to_numpy(),
                    _numeric(rows[stop_time]),
                    ls="none",
                    marker=marker,
                    ms=8,
                    mew=2,
                    color=mcolor,
                    label=what,
                )
    if not ok.any():
        _no_data(ax, "no run completed: each stopped before the end (marks below)")
        ax.set_yticks([])
    if logx:
        ax.set_xscale("log")
    if logy and ok.any():
        _set_log(ax, _numeric(table.loc[ok, y]))
    _finish(
        ax,
        xlabel="" if ax_t is not None else xlabel or _label(x),
        ylabel=ylabel or _label(y),
        title=title or f"Sensitivity of {y} to {x}",
    )
    if ax.get_legend() is None and (~ok).any():  # the stop marks always say what they are
        ax.legend(loc="best", fontsize="small", framealpha=0.8)
    if ax_t is not None:
        _finish(
            ax_t,
            xlabel=xlabel or _label(x),
            ylabel="stop time [s]",
            title="when the stopped runs stopped",
            legend_loc="none",
        )
    return fig


def _numeric(values: Any) -> np.ndarray:
    """A column as floats (non-numbers -> NaN)."""
    import pandas as pd

    return np.asarray(pd.to_numeric(values, errors="coerce"), dtype=float)


# --------------------------------------------------------------------------------------------
# saving
# --------------------------------------------------------------------------------------------
def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = DPI) -> Path:
    """Save a figure atomically (format from the suffix, PNG by default; parents created).

    Args:
        fig: the figure.
        path: destination file.
        dpi: resolution [dots per inch].

    Returns:
        The destination path.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    fmt = dest.suffix.lstrip(".").lower() or "png"
    with atomic_path(dest) as tmp, warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fig.savefig(tmp, dpi=dpi, format=fmt)
        # the save laid the figure out: measure the titles on that layout, and save again only
        # if one had to be wrapped (most figures are drawn once, not twice)
        if fit_titles(fig, drawn=True):
            fig.savefig(tmp, dpi=dpi, format=fmt)
    _glyphs_missing(caught, dest)
    return dest


def fit_titles(fig: Figure, rounds: int = 3, drawn: bool = False) -> bool:
    """Wrap every title that would be cut off: wider than its room, onto more lines.

    A figure text (``suptitle``, a footnote) gets the room between its anchor and the
    figure's edges, less 2 % of the width; an axes title the axes' width (never more than
    the figure's).
    Model, link and strategy names come from the user's file, so a title's length is not
    known when the figure is laid out; wrapped, the layout engine makes room for the extra
    lines when the figure is saved.  Texts that fit are left as they are.

    Args:
        fig: the figure.
        rounds: at most this many layouts (a wrapped title changes the layout).
        drawn: the figure was just drawn (saved): its first round measures that layout
            instead of drawing it again.

    Returns:
        True if a text was wrapped.
    """
    import textwrap

    wrapped_any = False
    for k in range(rounds):
        if k > 0 or not drawn:
            fig.draw_without_rendering()
        fig_w = fig.bbox.width
        room: list[tuple[Any, float]] = []
        for t in fig.texts:  # the room from its anchor to the figure's edges
            x = float(t.get_position()[0])
            share = {"left": 1.0 - x, "right": x}.get(
                t.get_horizontalalignment(), 2.0 * min(x, 1.0 - x)
            )
            room.append((t, max(0.1, share - 0.02) * fig_w))
        room += [(ax.title, min(ax.bbox.width, 0.96 * fig_w)) for ax in fig.axes]
        changed = False
        for text, width in room:
            label = text.get_text()
            if not label.strip() or not text.get_visible():
                continue
            actual = text.get_window_extent().width
            if actual <= width + 0.5:
                continue
            lines = label.split("\n")
            chars = max(12, int(max(len(x) for x in lines) * width / actual * 0.97))
            wrapped = "\n".join(textwrap.fill(x, chars) if len(x) > chars else x for x in lines)
            if wrapped != label:
                text.set_text(wrapped)
                changed = True
        wrapped_any = wrapped_any or changed
        if not changed:
            return wrapped_any
    return wrapped_any


_GLYPH = re.compile(r"Glyph \d+ \((.*)\) missing from font")


def _glyphs_missing(caught: list[warnings.WarningMessage], dest: Path) -> None:
    """Matplotlib's per-glyph warnings of a figure as one FlexarmWarning; others passed on."""
    from flexarm.exceptions import FlexarmWarning

    missing = []
    for w in caught:
        m = _GLYPH.search(str(w.message))
        if m is None:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        else:
            try:  # matplotlib names the glyph: \N{KATAKANA LETTER A}
                char = m.group(1).encode().decode("unicode_escape")
            except UnicodeDecodeError:
                char = m.group(1)
            if char not in missing:
                missing.append(char)
    if missing:
        shown = ", ".join(missing[:5]) + (", ..." if len(missing) > 5 else "")
        warnings.warn(
            f"figure {dest.name}: the font has no glyph for {shown} (a name in the model file?); "
            "they show as boxes (matplotlib's rcParams['font.family'] can name a font that has "
            "them)",
            FlexarmWarning,
            stacklevel=3,
        )


def save_standard_figures(
    results: Results,
    out_dir: str | os.PathLike[str],
    gif: bool = False,
    progress: Callable[[float], None] | None = None,
    prefix: str = "",
    ext: str = "png",
    dpi: int = DPI,
) -> dict[str, Path]:
    """Write the standard set of figures for a group of cases into ``out_dir``.

    Args:
        results: one result or ``{label: result}``.
        out_dir: output directory (created).
        gif: also write one animation per case (slower).
        progress: called with the completed fraction (figures written / figures to write)
            after each figure.
        prefix: prepended to every file name (``"paper-vibration_"``), so that the figures
            of several runs share a directory.
        ext: the figures' format (``"png"``, ``"pdf"``, ``"svg"``).
        dpi: resolution of raster formats [dots per inch].

    Returns:
        ``{caption: path}`` in report order, ready for :func:`flexarm.report.write_report`.
    """
    rs = _as_results(results)
    out = Path(out_dir)
    total = 8 + len(rs) * (3 if gif else 2)
    figs: dict[str, Path] = {}

    def put(caption: str, path: Path) -> None:
        figs[caption] = path
        if progress is not None:
            progress(min(1.0, len(figs) / total))

    def to(name: str) -> Path:
        return out / f"{prefix}{name}.{ext}"

    def save(fig: Figure, name: str) -> Path:
        return save_figure(fig, to(name), dpi=dpi)

    put("End-effector vibration", save(plot_ee_vibration(rs), "ee_vibration"))
    put("Tip deflection", save(plot_tip_deflection(rs), "tip_deflection"))
    put("Tracking errors", save(plot_tracking_errors(rs), "tracking_errors"))
    put("Joint speeds", save(plot_joint_speeds(rs), "joint_speeds"))
    put("Joint angles", save(plot_joint_angles(rs), "joint_angles"))
    put("Joint torques", save(plot_torques(rs), "joint_torques"))
    put("End-effector path", save(plot_ee_path(rs), "ee_path"))
    put("Manipulability", save(plot_manipulability(rs), "manipulability"))
    for n, (label, r) in enumerate(rs.items(), start=1):
        put(f"Stick figures: {label}", save(plot_stick_figures(r), f"stick_figures_{n}"))
        put(f"Diagnostics: {label}", save(plot_diagnostics(r), f"diagnostics_{n}"))
        if gif:
            put(f"Animation: {label}", animate(r, out / f"{prefix}arm_{n}.gif"))
    return figs


# --------------------------------------------------------------------------------------------
# self-motion map
# --------------------------------------------------------------------------------------------
def plot_self_motion_map(smap: Any, result: Result | None = None) -> Figure:
    """The self-motion map of a fixed tip (:func:`flexarm.studies.selfmotion.self_motion_map`).

    A curve (one redundant joint) is drawn against its parameter in degrees (``q1``, or the
    joint-space arc length ``s`` from ``q0`` when ``q1`` turns back), in panels: manipulability
    and sigma_min(J); the coupling ``|P^T G n|`` of the self-motion to each mode (log y) with
    the ill-conditioning threshold; the locked-arm frequencies [Hz]; the joint angles.  A grid
    (two or more redundant joints) is drawn as heat maps over ``(q1, q2)`` [deg] of the
    manipulability, sigma_min(J), the coupling index (log colour) and the lowest frequency.
    Ill-conditioned samples (coupling index below ``fraction`` x its median) are shaded red.

    With ``result``, the run's trajectory is overlaid: for a curve, each sample q(t) goes to the
    nearest curve point in joint space (``smap.project``; the run's tip moves, so it is in
    general off this manifold) and a last panel shows that parameter against time;
    for a grid, the run's (q1, q2) path is drawn on every map.  Time markers every ~0.5 s; a
    diverged run's stop is a red cross (and a dotted line on the curve panels).

    Args:
        smap: a :class:`~flexarm.studies.selfmotion.SelfMotionMap`.
        result: a run of the same arm to overlay, or None.

    Returns:
        The figure.
    """
    _mpl()
    deg = 180.0 / math.pi
    q_run: np.ndarray | None = None
    t_run = np.zeros(0)
    if result is not None:
        q_run = np.asarray(result.ds["q"].values, dtype=float)
        t_run = np.asarray(result.time, dtype=float)
        if q_run.ndim != 2 or q_run.shape[1] != smap.n_q:
            raise ValueError(
                f"the result has {q_run.shape[-1]} joints, the map {smap.n_q}: not the same arm"
            )

    def time_marks(t: np.ndarray) -> np.ndarray:
        if t.size < 2:
            return np.arange(t.size)
        span = float(t[-1] - t[0])
        dt_mark = 0.5 if span > 1.0 else max(span / 4.0, 1e-9)
        marks = np.arange(t[0], t[-1] + 1e-12, dt_mark)
        return np.unique(np.searchsorted(t, marks).clip(0, t.size - 1))

    title = (
        f"Self-motion map of {smap.arm_name}: tip fixed at "
        f"x0 = ({smap.x0[0]:.3f}, {smap.x0[1]:.3f}) m"
    )

    if smap.kind == "curve":
        x = np.asarray(smap.parameter, dtype=float) * deg
        xlabel = (
            "q1 [deg]"
            if smap.parameter_name == "q1"
            else "arc length s along the self-motion curve from q0 [deg]"
        )
        n_panels = 4 + (1 if q_run is not None else 0)
        fig = _figure(FIG_WIDTH + 1.2, PANEL_HEIGHT * n_panels + 0.9)
        axes = list(fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0])
        ill = np.asarray(smap.ill_conditioned, dtype=bool)

        def shade(ax: Axes, label: bool) -> None:
            i, n = 0, ill.size
            first = True
            while i < n:
                if ill[i]:
                    j = i
                    while j + 1 < n and ill[j + 1]:
                        j += 1
                    lo = x[max(i - 1, 0)] if i > 0 else x[i]
                    hi = x[min(j + 1, n - 1)]
                    ax.axvspan(
                        0.5 * (lo + x[i]),
                        0.5 * (hi + x[j]),
                        color="red",
                        alpha=0.15,
                        lw=0,
                        label=(
                            f"ill-conditioned (coupling < {smap.fraction:g} x median)"
                            if label and first
                            else None
                        ),
                    )
                    first = False
                    i = j + 1
                else:
                    i += 1

        ax_m, ax_c, ax_f, ax_q = axes[:4]
        ax_m.plot(x, smap.manipulability, color="C0", lw=1.4, label="manipulability [m^2]")
        ax_m.plot(x, smap.sigma_min, color="C1", lw=1.4, ls="--", label="sigma_min(J) [m/rad]")
        k_m = int(np.nanargmin(smap.manipulability))
        ax_m.plot(
            [x[k_m]],
            [smap.manipulability[k_m]],
            ls="none",
            marker="v",
            color="C0",
            label=f"min manipulability {smap.manipulability[k_m]:.3g} m^2",
        )
        if smap.coupling_defined:
            for k in range(smap.n_modes):
                ax_c.plot(x, smap.coupling[:, k], lw=1.3, label=f"mode {k + 1}")
            if math.isfinite(smap.threshold):
                ax_c.axhline(
                    smap.threshold,
                    color="red",
                    ls=":",
                    lw=1.0,
                    label=f"threshold {smap.fraction:g} x median",
                )
            _set_log(ax_c, smap.coupling)
            for k in range(smap.n_modes):
                ax_f.plot(x, smap.frequencies[:, k], lw=1.3, label=f"mode {k + 1}")
            _set_log(ax_f, smap.frequencies, min_decades=1.0)
        else:
            _no_data(ax_c, "coupling not defined: the arm has no flexible link")
            _no_data(ax_f, "no flexible link: no vibration modes")
        for j in range(smap.n_q):
            ax_q.plot(x, smap.q[:, j] * deg, lw=1.3, label=f"q{j + 1}")
        ax_q.axhline(0.0, color="0.5", lw=0.8)
        for n_ax, ax in enumerate(axes[:4]):
            shade(ax, label=n_ax == 1 or (n_ax == 0 and not smap.coupling_defined))
            ax.axvline(
                0.0 if smap.parameter_name == "s" else smap.q0[0] * deg,
                color="0.35",
                ls="--",
                lw=0.9,
                label="q0 (the config's initial.q)" if n_ax == 0 else None,
            )
        if q_run is not None:
            ax_t = axes[4]
            coord, dist = smap.project(q_run)
            xr_ = np.asarray(coord, dtype=float) * deg
            ax_t.plot(xr_, t_run, ".", ms=2.0, color="0.3", label="run, projected on the curve")
            marks = time_marks(t_run)
            ax_t.plot(xr_[marks], t_run[marks], "o", ms=5, color="C2", label="every 0.5 s")
            for i in marks:
                if np.isfinite(xr_[i]):
                    ax_t.annotate(
                        f"{t_run[i]:.1f} s",
                        xy=(xr_[i], t_run[i]),
                        xytext=(4, 2),
                        textcoords="offset points",
                        fontsize="x-small",
                    )
            shade(ax_t, label=False)
            finite = np.flatnonzero(np.isfinite(xr_))
            if result is not None and result.diverged and finite.size:
                i_end = int(finite[-1])
                ts = _stop_time(result)
                note = (
                    f"diverged at t = {ts:.3f} s (q2 = {q_run[i_end, 1] * deg:.1f} deg; "
                    f"{dist[i_end] * deg:.0f} deg from the curve)"
                )
                _plot_stop(ax_t, xr_[i_end], t_run[i_end], label=note, zorder=5)
                for ax in axes[:4]:
                    ax.axvline(xr_[i_end], color="red", ls=":", lw=1.2)
            _finish(
                ax_t,
                xlabel=xlabel,
                ylabel="t [s]",
                title=f"trajectory of {result.name if result is not None else 'the run'}",
                legend_loc="outside",
            )
        _finish(
            ax_m,
            xlabel=xlabel,
            ylabel="[m^2], [m/rad]",
            title="manipulability sqrt(det(J J^T)) and sigma_min(J)",
            legend_loc="outside",
        )
        _finish(
            ax_c,
            xlabel=xlabel,
            ylabel="|P^T G n| [kg^0.5 m]",
            title="coupling of the self-motion to each mode",
            legend_loc="outside",
        )
        _finish(
            ax_f,
            xlabel=xlabel,
            ylabel="f [Hz]",
            title="locked-arm natural frequencies",
            legend_loc="outside",
        )
        _finish(
            ax_q,
            xlabel=xlabel,
            ylabel="q [deg]",
            title="joint angles along the curve",
            legend_loc="outside",
        )
        for ax in axes[:-1]:
            ax.set_xlabel("")
        axes[0].set_xlim(float(np.nanmin(x)), float(np.nanmax(x)))
        fig.suptitle(title + (" (closed curve)" if smap.closed else ""))
        return fig

    # grid: heat maps over (q1, q2)
    assert smap.parameter2 is not None
    from matplotlib.colors import LogNorm

    x1 = np.asarray(smap.parameter, dtype=float) * deg
    x2 = np.asarray(smap.parameter2, dtype=float) * deg
    fig = _figure(FIG_WIDTH + 2.0, 2 * (PANEL_HEIGHT + 1.4) + 0.6)
    axes = list(fig.subplots(2, 2, sharex=True, sharey=True).ravel())
    f1 = smap.frequencies[..., 0] if smap.n_modes else np.full(smap.manipulability.shape, np.nan)
    panels: list[tuple[np.ndarray, str, str, bool]] = [
        (smap.manipulability, "manipulability [m^2]", "sqrt(det(J J^T))", False),
        (smap.sigma_min, "sigma_min(J) [m/rad]", "sigma_min(J)", False),
        (
            smap.coupling_index,
            "coupling index [kg^0.5 m]",
            "weakest singular value of P^T G Z",
            True,
        ),
        (f1, "f1 [Hz]", "lowest locked-arm frequency", False),
    ]
    grid_xy: np.ndarray | None = None
    if q_run is not None:
        grid_xy, _dist = smap.project(q_run)
    for ax, (z, clabel, ptitle, log) in zip(axes, panels, strict=True):
        zz = np.asarray(z, dtype=float)
        fin = zz[np.isfinite(zz)]
        if not fin.size:
            _no_data(
                ax,
                "coupling not defined: the arm has no flexible link"
                if not smap.coupling_defined
                else "no data",
            )
        else:
            norm = None
            if log and np.all(fin > 0) and fin.max() > fin.min():
                norm = LogNorm(vmin=float(fin.min()), vmax=float(fin.max()))
            mesh = ax.pcolormesh(x1, x2, zz.T, shading="nearest", cmap="viridis", norm=norm)
            fig.colorbar(mesh, ax=ax, label=clabel)
        ill = np.asarray(smap.ill_conditioned, dtype=bool)
        if ill.any():
            ax.contourf(
                x1, x2, ill.T.astype(float), levels=[0.5, 1.5], colors="none", hatches=["////"]
            )
            ax.contour(x1, x2, ill.T.astype(float), levels=[0.5], colors="red", linewidths=1.0)
        ax.plot(
            [smap.q0[0] * deg],
            [smap.q0[1] * deg],
            marker="*",
            ms=11,
            color="white",
            markeredgecolor="black",
            ls="none",
            label="q0",
        )
        if grid_xy is not None:
            c1, c2 = grid_xy[:, 0] * deg, grid_xy[:, 1] * deg
            # break the line where it wraps around the period
            jump = np.flatnonzero(np.abs(np.diff(c1)) + np.abs(np.diff(c2)) > 90.0)
            c1p, c2p = np.insert(c1, jump + 1, np.nan), np.insert(c2, jump + 1, np.nan)
            ax.plot(c1p, c2p, color="white", lw=1.6)
            ax.plot(
                c1p, c2p, color="C3", lw=0.9, label=result.name if result is not None else "run"
            )
            marks = time_marks(t_run)
            ax.plot(c1[marks], c2[marks], "o", ms=4, color="C1", label="every 0.5 s")
            if result is not None and result.diverged:
                fin_i = np.flatnonzero(np.isfinite(c1))
                if fin_i.size:
                    i_end = int(fin_i[-1])
                    note = f"diverged at t = {_stop_time(result):.3f} s"
                    _plot_stop(ax, c1[i_end], c2[i_end], label=note)
        ax.set_title(ptitle, fontsize="medium")
        ax.set_xlabel("q1 [deg]")
        ax.set_ylabel("q2 [deg]")
    axes[0].set_xlim(float(x1.min()), float(x1.max()))
    axes[0].set_ylim(float(x2.min()), float(x2.max()))
    handles, labels = axes[0].get_legend_handles_labels()
    if handles:
        axes[0].legend(handles, labels, loc="best", fontsize="small", framealpha=0.8)
    note = (
        f"; hatched: coupling index < {smap.fraction:g} x median"
        if smap.ill_conditioned.any()
        else ""
    )
    fig.suptitle(title + "\n(blank: no configuration reaches x0" + note + ")")
    return fig


def plot_comparison(results: Results) -> Figure:
    """Several strategies overlaid: end-effector vibration, joint speed and manipulability.

    Three stacked axes against time: the end-effector vibration ``|x_actual - x_nominal|``
    [mm], the norm of the joint speeds [deg/s] (log scale when the runs span more than two
    decades, so a blow-up does not flatten the rest) and the manipulability [m^2].  A run that
    stopped early ends with a cross at its stop; the motion's end is marked.

    Args:
        results: ``{label: result}`` (the strategies, on one arm and task).

    Returns:
        The figure.
    """
    rs = _as_results(results)
    fig = _figure(9.0, 8.0)
    axes = fig.subplots(3, 1, sharex=True)
    colors = _case_colors(len(rs))
    speeds = []
    same = _same_as(rs)
    for (label, r), color in zip(rs.items(), colors, strict=True):
        t = r.time
        ee = 1e3 * np.linalg.norm(np.asarray(r.ds["deflection_ee"].values, dtype=float), axis=1)
        qd = np.degrees(np.linalg.norm(np.asarray(r.ds["qd"].values, dtype=float), axis=1))
        man = np.asarray(r.ds["manipulability"].values, dtype=float)
        speeds.append(qd)
        shown = label if label not in same else f"{label} (= {same[label]}: drawn under it)"
        for ax, y in zip(axes, (ee, qd, man), strict=True):
            ax.plot(t, y, lw=1.1, color=color, label=shown)
            if r.stopped and t.size:
                ax.plot([t[-1]], [_last_finite(y)], marker="x", ms=8, mew=2, color=color)
    first = next(iter(rs.values()))
    for ax in axes:
        _mark_motion_end(ax, first)
    allq = np.concatenate(speeds) if speeds else np.zeros(0)
    allq = allq[np.isfinite(allq) & (allq > 0)]
    if allq.size and allq.max() > 100.0 * np.median(allq):  # a blow-up: log scale
        axes[1].set_yscale("log", nonpositive="mask")
        axes[1].set_ylim(bottom=max(np.percentile(allq, 5), allq.max() * 1e-6))
    _finish(axes[0], xlabel="", ylabel="EE vibration [mm]", title="", legend_loc="none")
    _finish(axes[1], xlabel="", ylabel="|joint speed| [deg/s]", title="", legend_loc="none")
    _finish(axes[2], xlabel="t [s]", ylabel="manipulability [m^2]", title="", legend_loc="none")
    _figure_legend(fig, axes)
    axes[0].set_xlim(*_t_limits(rs))
    fig.suptitle("Strategies compared (x: run stopped early)")
    return fig


def _same_as(rs: Mapping[str, Result]) -> dict[str, str]:
    """Runs whose states equal an earlier run's (identical curves hide each other).

    ``{label: the earlier label}``; equal to 1e-12 relative in q and the flexural coordinates.
    """
    out: dict[str, str] = {}
    seen: list[tuple[str, np.ndarray]] = []
    for label, r in rs.items():
        x = np.hstack((np.asarray(r["q"], dtype=float), np.asarray(r["phi"], dtype=float)))
        for other, y in seen:
            scale = max(float(np.nanmax(np.abs(y))) if y.size else 0.0, 1e-300)
            if x.shape == y.shape and np.allclose(x, y, rtol=0, atol=1e-12 * scale, equal_nan=True):
                out[label] = other
                break
        else:
            seen.append((label, x))
    return out


def _peak(a: np.ndarray) -> float:
    """Largest finite |a| (0 when there is none)."""
    fin = np.abs(np.asarray(a, dtype=float))
    fin = fin[np.isfinite(fin)]
    return float(fin.max()) if fin.size else 0.0


def _blowup_zoom(
    runs: Sequence[tuple[Result, np.ndarray]], factor: float = 3.0, margin: float = 0.08
) -> tuple[float, float] | None:
    """The y limits that keep a stopped run's blow-up from flattening every other curve.

    ``runs`` are ``(result, values)`` pairs, the values along the result's time.  The
    reference scale is the largest |value| of the completed runs and, of a run that stopped
    early, the largest before the last 5 % of its duration (a blow-up fills only the last
    samples before the stop).  When a stopped run exceeds ``factor`` times that scale, the
    limits span the data clipped to it (with a ``margin``).

    Returns:
        ``(low, high)``, or None (nothing to zoom: autoscale).
    """
    arrays = [(r, np.asarray(a, dtype=float)) for r, a in runs]
    scales = []
    for r, a in arrays:
        if r.stopped and r.time.size:
            t = np.asarray(r.time, dtype=float)
            a = a[t < t[0] + 0.95 * (_stop_time(r) - t[0])]
        scales.append(_peak(a))
    ref = max(scales, default=0.0)
    if ref <= 0 or not any(r.stopped and _peak(a) > factor * ref for r, a in arrays):
        return None
    vals = np.concatenate([a.ravel() for _, a in arrays])
    vals = vals[np.isfinite(vals)]
    lo, hi = max(float(vals.min()), -ref), min(float(vals.max()), ref)
    pad = margin * max(hi - lo, abs(hi), 1e-12)
    return lo - pad, hi + pad


def _inside(y: float, limits: tuple[float, float], inset: float = 0.06) -> float:
    """``y`` moved just inside ``limits`` (a marker for an off-scale value, at the edge)."""
    d = inset * (limits[1] - limits[0])
    return min(max(y, limits[0] + d), limits[1] - d)


def plot_side_by_side(results: Results) -> Figure:
    """A few runs of one arm side by side, a column each, on shared axes row by row.

    Rows: the joint speeds [deg/s]; the end-effector vibration ``|x_actual - x_nominal|``
    [mm]; the nominal tracking error ``|xi(q) - x_d|`` [mm]; rank(Q) of eq. (31).  The
    vibration and the error go on a log axis when the runs span more than a decade.  When a
    run that stopped early blew up (beyond three times the fastest completed run and the
    speeds of the stopped ones before their last 5 %), the joint-speed row is zoomed to the rest,
    the blow-up leaves the axes and a note gives the speed it reached; a stopped run ends
    with a red X (at the edge if off scale).

    ``flexarm reproduce`` draws its Case 3 with flexarm's absolute cut-off beside Case 3 with
    MATLAB's relative one (``pinv``'s default tolerance) with it.

    Args:
        results: ``{label: result}``, one column each.

    Returns:
        The figure.
    """
    from matplotlib.ticker import MaxNLocator

    rs = _as_results(results)
    n = len(rs)
    fig = _figure(max(FIG_WIDTH, 4.4 * n + 0.9), 4 * 2.0 + 1.4)
    axes = fig.subplots(4, n, sharex=True, sharey="row", squeeze=False)
    speeds = {lb: np.degrees(np.asarray(r.ds["qd"].values, dtype=float)) for lb, r in rs.items()}
    zoom = _blowup_zoom([(r, speeds[lb]) for lb, r in rs.items()])
    vib, err = [], []
    for col, (label, r) in enumerate(rs.items()):
        ax_q, ax_v, ax_e, ax_r = axes[:, col]
        t = r.time
        qd = speeds[label]
        for k, j in enumerate(r.ds["joint"].values):
            ax_q.plot(t, qd[:, k], lw=1.0, color=f"C{k}", label=f"joint {int(j)}")
        v = 1e3 * np.linalg.norm(np.asarray(r.ds["deflection_ee"].values, dtype=float), axis=1)
        e = 1e3 * np.asarray(r.ds["err_nominal"].values, dtype=float)
        vib.append(v)
        err.append(e)
        ax_v.plot(t, v, lw=1.0, color="k")
        ax_e.plot(t, e, lw=1.2, color="tab:purple")
        rq = np.asarray(r.ds["rank_Q"].values, dtype=float)
        if np.isfinite(rq).any():
            ax_r.plot(t, rq, lw=1.0, color="tab:brown", drawstyle="steps-post")
        else:
            _no_data(ax_r, "rank(Q): not computed by this strategy")
        for ax in axes[:, col]:
            _mark_motion_end(ax, r)
        title = label
        if r.stopped:
            ts = _stop_time(r)
            title += f"\n{r.status} at t = {ts:.3f} s"
            last = np.flatnonzero(np.all(np.isfinite(qd), axis=1))
            yq = 0.0
            if last.size:
                row = qd[last[-1]]
                yq = float(row[int(np.argmax(np.abs(row)))])
            if zoom is not None:  # off scale: at the edge, just inside
                yq = _inside(yq, zoom)
            for ax, y in ((ax_q, yq), (ax_v, _last_finite(v)), (ax_e, _last_finite(e))):
                _plot_stop(
                    ax, ts, y, ms=9, clip_on=False, zorder=5, label=f"{r.status} (run stopped)"
                )
        if zoom is not None and _peak(qd) > zoom[1]:
            a = np.where(np.isfinite(qd), np.abs(qd), -np.inf)
            i, k = cast(tuple[int, int], np.unravel_index(int(np.argmax(a)), a.shape))
            _red_note(
                ax_q,
                0.02,
                0.04,
                f"off scale: joint {int(r.ds['joint'].values[k])} reaches "
                f"{abs(qd[i, k]):.0f} deg/s at t = {t[i]:.3f} s",
                "bottom",
            )
        ax_q.set_title(title, fontsize="medium")
        for ax in axes[:, col]:
            ax.grid(True, alpha=0.3)
    if zoom is not None:
        axes[0, 0].set_ylim(*zoom)
    for ax_row, arrays in ((axes[1, 0], vib), (axes[2, 0], err)):
        if _set_log(ax_row, *arrays, min_decades=1.0):
            hi = max(_peak(a) for a in arrays)
            low = min(_peak(a) for a in arrays if _peak(a) > 0)
            ax_row.set_ylim(min(1e-4 * hi, 0.01 * low), 2.0 * hi)
    axes[3, 0].yaxis.set_major_locator(MaxNLocator(integer=True))
    rq_all = [np.asarray(r.ds["rank_Q"].values, dtype=float) for r in rs.values()]
    rq_top = max((_peak(a) for a in rq_all), default=0.0)
    axes[3, 0].set_ylim(-0.3, max(rq_top, 1.0) + 0.3)
    ylabels = (
        "joint speed [deg/s]",
        "EE vibration [mm]",
        "nominal error |xi(q) - x_d| [mm]",
        "rank(Q) [-]",
    )
    for ax, lab in zip(axes[:, 0], ylabels, strict=True):
        ax.set_ylabel(lab)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].set_xlim(*_t_limits(rs))
    _figure_legend(fig, axes.ravel())
    fig.suptitle("Side by side: joint speeds, vibration, nominal tracking error, rank(Q)")
    return fig


def plot_joint_speed_comparison(results: Results) -> Figure:
    """Strategies on one arm and task: how fast the joints turn, and at what vibration.

    Three panels: the norm of the joint speeds ``|q'|`` [deg/s] against time, a line per run;
    the end-effector vibration ``|x_actual - x_nominal|`` [mm] (log when it spans more than
    a decade); grouped bars of each joint's peak ``|q'_j|`` and of the RMS of ``|q'|`` over
    the run (:func:`flexarm.metrics.summarize`), the values written on the bars.  A run that
    stopped early ends with a red X on the lines and has no bars (its peaks are only what it
    reached before the stop): red crosses on the bars' axis mark it.  When such a run blew up,
    the speed panel is zoomed to the rest (as in :func:`plot_side_by_side`) and a note gives
    the speed it reached.

    ``flexarm reproduce`` draws its five-joint arm's ``vibration`` and ``vibration_mobility``
    with it.

    Args:
        results: ``{label: result}`` (runs of one arm: the joints are matched by label).

    Returns:
        The figure.
    """
    from flexarm.metrics import summarize

    rs = _as_results(results)
    fig = _figure(FIG_WIDTH, 3 * PANEL_HEIGHT + 1.3)
    ax_q, ax_v, ax_b = fig.subplots(3, 1, gridspec_kw={"height_ratios": (1.0, 1.0, 1.1)})
    ax_v.sharex(ax_q)
    colors = _case_colors(len(rs))
    norms = {
        lb: np.linalg.norm(np.degrees(np.asarray(r.ds["qd"].values, dtype=float)), axis=1)
        for lb, r in rs.items()
    }
    vib = {
        lb: 1e3 * np.linalg.norm(np.asarray(r.ds["deflection_ee"].values, dtype=float), axis=1)
        for lb, r in rs.items()
    }
    zoom = _blowup_zoom([(r, norms[lb]) for lb, r in rs.items()])
    joints = list(dict.fromkeys(int(j) for r in rs.values() for j in r.ds["joint"].values))
    groups = [f"joint {j}" for j in joints] + ["RMS of |q'|"]
    width = 0.8 / len(rs)
    notes = []
    for m, ((label, r), color) in enumerate(zip(rs.items(), colors, strict=True)):
        t, nq, v = r.time, norms[label], vib[label]
        ax_q.plot(t, nq, lw=1.3, color=color, label=label)
        ax_v.plot(t, v, lw=1.1, color=color, label=label)
        if zoom is not None and _peak(nq) > zoom[1]:
            i = int(np.nanargmax(nq))
            notes.append(f"{label} off scale: {nq[i]:.0f} deg/s at t = {t[i]:.3f} s")
        pos = np.arange(len(groups)) + (m - (len(rs) - 1) / 2) * width
        if r.stopped:
            ts = _stop_time(r)
            yq = _last_finite(nq) if zoom is None else _inside(_last_finite(nq), zoom)
            for ax, y in ((ax_q, yq), (ax_v, _last_finite(v))):
                _plot_stop(ax, ts, y, ms=9, zorder=5)
            ax_b.plot(
                pos,
                np.zeros(len(pos)),
                ls="none",
                marker="x",
                ms=9,
                mew=2,
                color="red",
                transform=ax_b.get_xaxis_transform(),
                clip_on=False,
                label=f"{label}: {r.status} at t = {ts:.3f} s (no bars)",
            )
            continue
        mob = summarize(r)["mobility"]
        vals = [
            float(mob["joints"].get(f"joint{j}", {}).get("peak_qd_deg_s", math.nan)) for j in joints
        ] + [float(mob.get("rms_qd_norm_deg_s", math.nan))]
        bars = ax_b.bar(pos, vals, width, color=color, label=label)
        ax_b.bar_label(bars, fmt="%.0f", fontsize="x-small", padding=1)
    if zoom is not None:
        ax_q.set_ylim(*zoom)
    for k, note in enumerate(notes):
        _red_note(ax_q, 0.01, 0.96 - 0.11 * k, note, "top")
    first = next(iter(rs.values()))
    _mark_motion_end(ax_q, first)
    _mark_motion_end(ax_v, first)
    _set_log(ax_v, *vib.values(), min_decades=1.0)
    title = "end-effector vibration |x - xi(q)|"
    maxima = "; ".join(f"{lb} {_peak(v):.3g} mm" for lb, v in vib.items())
    if len(maxima) <= 60:  # the maxima in the title when they fit (the report has them all)
        title += f", max: {maxima}"
    ax_b.set_xticks(range(len(groups)), groups)
    ax_b.margins(y=0.12)
    _finish(
        ax_q, xlabel="", ylabel="|q'| [deg/s]", title="norm of the joint speeds", legend_loc="none"
    )
    _finish(ax_v, xlabel="t [s]", ylabel="EE vibration [mm]", title=title, legend_loc="none")
    _finish(
        ax_b,
        xlabel="",
        ylabel="[deg/s]",
        title="peak joint speed per joint, and the RMS of |q'| over the run",
        legend_loc="none",
    )
    ax_q.tick_params(labelbottom=False)
    ax_q.set_xlim(*_t_limits(rs))
    _figure_legend(fig, [ax_q, ax_b])
    fig.suptitle("Joint speeds and vibration of each strategy")
    return fig


def plot_sweep(table: Any, x: str, metric: str, y: str | None = None) -> Figure:
    """A sweep's metric over one swept key (a line per strategy) or two (a heat map each).

    Runs that did not complete are never drawn as values: markers in the strategy's colour on
    the bottom edge of the axes (a cross for ``"diverged"``, a triangle for ``"limit
    exceeded"``), one legend entry per status, the line broken there; hatched cells in the
    heat maps.

    Args:
        table: the sweep's table (:func:`flexarm.studies.sweep.load_table`).
        x: swept key on the x axis.
        metric: the metric column.
        y: a second swept key (heat maps).

    Returns:
        The figure.
    """
    import pandas as pd

    df = table
    strategies = list(dict.fromkeys(df["strategy"]))
    if y is None:
        fig = _figure(8.0, 4.8)
        ax = fig.add_subplot(1, 1, 1)
        numeric = pd.api.types.is_numeric_dtype(df[x])
        cats = list(dict.fromkeys(df[x])) if not numeric else []
        # another swept key gives a line per value, not a zig-zag through them all
        others = [
            c for c in df.columns
            if "." in c and c not in (x, "strategy.name") and df[c].nunique(dropna=False) > 1
        ]  # fmt: skip
        lines: list[tuple[str, Any]] = []
        for name in strategies:
            sub = df[df["strategy"] == name]
            if not others:
                lines.append((name, sub))
                continue
            for key, g0 in sub.groupby(others, sort=True, dropna=False):
                vals = key if isinstance(key, tuple) else (key,)
                tag = ", ".join(f"{k} = {v}" for k, v in zip(others, vals, strict=True))
                lines.append((f"{name}, {tag}", g0))
        colors = _case_colors(len(lines))
        for (name, g), color in zip(lines, colors, strict=True):
            g = g.copy()
            g["_x"] = g[x] if numeric else g[x].map(cats.index)
            g = g.sort_values("_x")
            done = (g["status"] == "completed").to_numpy()
            # the line breaks at a stopped run: it is not interpolated across
            yv = np.where(done, _numeric(g[metric]), np.nan)
            ax.plot(g["_x"], yv, marker="o", ms=4, lw=1.2, color=color, label=name)
            for st in dict.fromkeys(g.loc[~done, "status"].astype(str)):
                bad = g[g["status"].astype(str) == st]
                ax.plot(
                    bad["_x"],
                    np.zeros(len(bad)),
                    ls="none",
                    marker=_stop_mark(st)[0],
                    ms=8,
                    mew=2,
                    color=color,
                    transform=ax.get_xaxis_transform(),  # the bottom edge
                    clip_on=False,
                    label=f"{name}: {st}, stopped early (no value)",
                )
        if not numeric:
            ax.set_xticks(range(len(cats)), [str(c) for c in cats])
        _finish(
            ax,
            xlabel=_label(x),
            ylabel=_label(metric),
            title=f"{metric} over {x}",
            legend_loc="outside",
        )
        return fig
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Rectangle

    n = len(strategies)
    fig = _figure(5.0 * n + 1.0, 4.4)
    axes = fig.subplots(1, n, squeeze=False)[0]
    # one colour scale for every strategy (log when the values span more than a decade)
    vals = pd.to_numeric(df.loc[df["status"] == "completed", metric], errors="coerce")
    vals = vals[np.isfinite(vals)]
    norm: Any = None
    if len(vals):
        lo, hi = float(vals.min()), float(vals.max())
        norm = LogNorm(lo, hi) if lo > 0 and hi > 10 * lo else Normalize(lo, max(hi, lo + 1e-300))
    for ax, name in zip(axes, strategies, strict=True):
        g = df[df["strategy"] == name]
        xs = sorted(dict.fromkeys(g[x]))
        ys = sorted(dict.fromkeys(g[y]))
        Z = np.full((len(ys), len(xs)), np.nan)
        bad = np.zeros_like(Z, dtype=bool)
        for _, row in g.iterrows():
            i, j = ys.index(row[y]), xs.index(row[x])
            if row["status"] == "completed":
                Z[i, j] = row[metric]
            else:
                bad[i, j] = True
        im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis", norm=norm)
        fig.colorbar(im, ax=ax, label=metric)
        for i, j in zip(*np.nonzero(bad), strict=True):
            ax.add_patch(
                Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="xx", ec="tab:red", lw=0)
            )
        ax.set_xticks(range(len(xs)), [f"{v:g}" if isinstance(v, float) else str(v) for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" if isinstance(v, float) else str(v) for v in ys])
        _finish(ax, xlabel=x, ylabel=y, title=f"{name} (hatched: stopped early)", legend_loc="none")
    fig.suptitle(f"{metric} over {x} and {y}")
    return fig

"""3-D figures and animations of a :class:`~flexarm.spatial.chain.SpatialArm` (matplotlib).

The arm is drawn as its **centreline**: one polyline from the base origin through every joint
to the tip point.  A rigid body is the straight segment from its joint (the body frame's
origin) to the next joint (or the tip point for the last body); a flexible body is its beam,
sampled at ``n_points`` abscissae ``x`` along the body frame's x axis and deflected to
``[x, v(x), w(x)]`` by its bending modes (:meth:`flexarm.beam.ModeSet.shape`, the beam's own
mode sets), then the straight segment from the beam's tip (the distal frame's origin) to the
next joint.  The twist does not move the centreline; it turns the frames after the beam, and
with them the later joint axes.

**Exaggeration.**  A deflection of a millimetre does not show on a metre-long arm, so the
modal coordinates are scaled: the shape drawn at ``exaggeration = k`` is the arm's own
kinematics (:func:`flexarm.spatial.dynamics.forward_kinematics`) at ``psi = [q; k delta]``.
The joint angles are untouched, so the undeformed pose (``delta = 0``) is the same at every
``k``; every beam's deflection in its body frame is exactly ``k`` times the true one, and the
bodies after a beam follow its ``k``-fold tip slopes and twist (so, unlike the planar
:func:`flexarm.plotting.animate`, which scales world displacements linearly, points after the
first flexible body move by about, not exactly, ``k`` times their true displacement).  The
automatic factor (:func:`auto_exaggeration_3d`) makes the largest displacement of the
centreline from its undeformed pose about 10 % of the arm's reach, rounded as the planar
figures round it.

matplotlib is imported lazily (through :mod:`flexarm.plotting`'s helpers): figures are
:class:`matplotlib.figure.Figure` objects not registered with pyplot; save them with
:func:`flexarm.plotting.save_figure` (atomic).  Lengths are in metres; angles never appear.
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from flexarm._io import atomic_path
from flexarm._types import FloatArray
from flexarm.beam import S_at
from flexarm.exceptions import InvalidConfig
from flexarm.plotting import (
    VISIBLE,
    _case_colors,
    _figure,
    _fmt_k,
    _mpl,
    _nice,
    _render_frames,
    _snapshot_indices,
    _write_gif,
    fit_titles,
)
from flexarm.spatial.chain import SpatialArm
from flexarm.spatial.dynamics import forward_kinematics

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D

__all__ = [
    "Centrelines",
    "animate_3d",
    "auto_exaggeration_3d",
    "centrelines",
    "plot_arm_3d",
    "plot_snapshots_3d",
    "reach",
]

#: Default number of points sampled along each beam [-].
N_POINTS = 16
#: Length of the joint-axis arrows as a fraction of the arm's reach [-].
AXIS_ARROW = 0.08
#: Smallest box extent along an axis, as a fraction of the largest (a flat arm keeps a box).
MIN_EXTENT = 0.3


class Centrelines(NamedTuple):
    """The drawn geometry of a spatial arm at one configuration (base frame, metres).

    Attributes:
        joints: origin of each joint (its body frame's origin), (n, 3).
        axes: each joint's unit axis in the base frame, (n, 3).
        bodies: each body's centreline, from its joint to the next joint (the tip point for
            the last body), (m_i, 3) each: two points for a rigid body; the ``n_points``
            beam samples and the next joint for a flexible one.
        beams: each flexible body's deflected beam, ``n_points`` samples from its joint to
            its tip (the distal frame's origin), (n_points, 3); ``None`` for a rigid body.
        tip: the end-effector point, (3,).
    """

    joints: FloatArray
    axes: FloatArray
    bodies: tuple[FloatArray, ...]
    beams: tuple[FloatArray | None, ...]
    tip: FloatArray

    def polyline(self) -> FloatArray:
        """The whole arm as one polyline: base origin, every body, the tip, (m, 3).

        The base origin comes first (the base's segment to the first joint is its fixed
        offset); points that repeat the previous one are dropped.
        """
        pts = np.concatenate([np.zeros((1, 3)), *self.bodies])
        keep = np.ones(len(pts), dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        return pts[keep]


# --------------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------------
def _check_arm(arm: object) -> SpatialArm:
    if not isinstance(arm, SpatialArm):
        raise InvalidConfig(f"arm must be a SpatialArm, got {type(arm).__name__}", "arm", arm)
    return arm


def _psi_rows(arm: SpatialArm, psi: ArrayLike, name: str, ndim: int | None = None) -> FloatArray:
    """``psi`` as an (m, n) array of finite configurations (one row for a single ``psi``)."""
    try:
        a = np.asarray(psi, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidConfig(
            f"{name} must be numbers, {arm.n} per configuration, got {psi!r}", name, psi
        ) from None
    single = a.ndim == 1
    if (ndim is not None and a.ndim != ndim) or a.ndim not in (1, 2) or a.shape[-1] != arm.n:
        want = {1: f"({arm.n},)", 2: f"(n_t, {arm.n})"}.get(
            ndim or 0, f"({arm.n},) or (m, {arm.n})"
        )
        raise InvalidConfig(
            f"{name} must have shape {want}: {arm.n} = n_q ({arm.n_q} joint angles) + n_f "
            f"({arm.n_f} modal coordinates) per configuration, got shape {a.shape}",
            name,
            a.tolist(),
        )
    rows = a.reshape(1, -1) if single else a
    if rows.shape[0] == 0:
        raise InvalidConfig(f"{name} holds no configuration", name, a.tolist())
    bad = np.argwhere(~np.isfinite(rows))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        where = f"{name}[{j}]" if single else f"{name}[{i}, {j}]"
        value = float(rows[i, j])
        raise InvalidConfig(f"{where} must be finite, got {value!r}", where, value)
    return rows


def _exaggeration(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidConfig(
            f"exaggeration must be a real number >= 0, got {value!r}", "exaggeration", value
        )
    k = float(value)
    if not (math.isfinite(k) and k >= 0.0):
        raise InvalidConfig(
            f"exaggeration must be a finite number >= 0, got {value!r}", "exaggeration", value
        )
    return k


def _integer(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or int(value) < low:
        raise InvalidConfig(f"{name} must be an integer >= {low}, got {value!r}", name, value)
    return int(value)


def _time(time: ArrayLike, n_t: int) -> FloatArray:
    try:
        t = np.asarray(time, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidConfig(f"time must be numbers [s], got {time!r}", "time", time) from None
    if t.shape != (n_t,):
        raise InvalidConfig(
            f"time must have shape ({n_t},), one per row of psi_history, got shape {t.shape}",
            "time",
            t.tolist(),
        )
    if not np.all(np.isfinite(t)):
        j = int(np.argmax(~np.isfinite(t)))
        raise InvalidConfig(f"time[{j}] must be finite, got {float(t[j])!r}", f"time[{j}]",
                            float(t[j]))  # fmt: skip
    if np.any(np.diff(t) < 0.0):
        j = int(np.argmax(np.diff(t) < 0.0)) + 1
        raise InvalidConfig(
            f"time must not decrease, time[{j}] = {float(t[j])!r} < time[{j - 1}] = "
            f"{float(t[j - 1])!r}",
            f"time[{j}]",
            float(t[j]),
        )
    return t


# --------------------------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------------------------
def _centrelines(arm: SpatialArm, psi: FloatArray, k: float, n_points: int) -> Centrelines:
    """:func:`centrelines` without the input checks (``psi`` a checked (n,) array)."""
    nq = arm.n_q
    shown = psi.copy()
    shown[nq:] *= k
    kin = forward_kinematics(arm, shown)
    joints = kin.body[:, :3, 3].copy()
    axes = np.einsum("nij,nj->ni", kin.body[:, :3, :3], arm.axes)
    bodies: list[FloatArray] = []
    beams: list[FloatArray | None] = []
    for i, beam in enumerate(arm.beams):
        nxt = kin.tip if i + 1 == nq else kin.body[i + 1, :3, 3]
        if beam is None:
            beams.append(None)
            bodies.append(np.array([joints[i], nxt]))
            continue
        x = np.linspace(0.0, beam.L, n_points)
        d = shown[nq + arm.off[i] : nq + arm.off[i] + beam.n]
        local = np.zeros((n_points, 3))
        local[:, 0] = x
        for c, ms, lo in ((1, beam.modes_y, 0), (2, beam.modes_z, beam.n_y)):
            if ms is None:
                continue
            dc = d[lo : lo + ms.n]
            local[:, c] = dc @ ms.shape(x, 0)
            if beam.stiffening:  # the foreshortening u = -1/2 d^T S(x) d
                local[:, 0] -= 0.5 * np.einsum("a,abx,b->x", dc, S_at(ms, x), dc)
        R, o = kin.body[i, :3, :3], kin.body[i, :3, 3]
        pts = o[None, :] + local @ R.T
        beams.append(pts)
        bodies.append(np.concatenate([pts, nxt[None, :]]))
    return Centrelines(joints, axes, tuple(bodies), tuple(beams), kin.tip.copy())


def _tips(arm: SpatialArm, rows: FloatArray, k: float) -> FloatArray:
    """The tip point of every row with the deflection scaled by ``k``, (n_t, 3).

    :func:`_centrelines`' ``tip`` (the same kinematics at ``[q; k delta]``) without sampling
    the beams: a hundred times cheaper a row, for the tip path of every step.
    """
    nq = arm.n_q
    out = np.empty((len(rows), 3))
    for i, r in enumerate(rows):
        shown = np.array(r, dtype=float)
        shown[nq:] *= k
        out[i] = forward_kinematics(arm, shown).tip
    return out


def centrelines(
    arm: SpatialArm, psi: ArrayLike, exaggeration: float = 1.0, n_points: int = N_POINTS
) -> Centrelines:
    """The 3-D centreline of every body at ``psi = [q; delta]``, deflection scaled by ``k``.

    A rigid body is the segment from its joint to the next joint; a flexible body is its
    beam at ``n_points`` evenly spaced abscissae, deflected by its bending modes (and
    shortened by its foreshortening ``u``), then the segment to the next joint.  The shape is
    that of the arm's kinematics at ``[q; k delta]`` (module docstring): ``k = 1`` is the
    true deflected arm (each beam's last sample is the distal frame's origin of
    :func:`~flexarm.spatial.dynamics.forward_kinematics`), ``k = 0`` the undeformed one.

    Args:
        arm: the arm.
        psi: generalised coordinates ``[q; delta]`` [rad, m / rad], (n,).
        exaggeration: the factor ``k >= 0`` on the modal coordinates [-].
        n_points: samples along each beam, ``>= 2`` [-].

    Returns:
        The joints, their axes, the bodies' centrelines, the beams and the tip point.

    Raises:
        InvalidConfig: ``psi`` of the wrong size or not finite, ``exaggeration`` negative or
            not finite, ``n_points < 2``; the message names the field and the value.
    """
    arm = _check_arm(arm)
    rows = _psi_rows(arm, psi, "psi", ndim=1)
    k = _exaggeration(exaggeration)
    return _centrelines(arm, rows[0], k, _integer("n_points", n_points, 2))


def _length(points: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def reach(arm: SpatialArm) -> float:
    """The length of the undeformed centreline from the first joint to the tip [m].

    The sum of the fixed offsets between the joints, the beams' lengths and the tip's offset
    (it does not depend on the joint angles).

    Args:
        arm: the arm.

    Returns:
        The reach [m] (``0`` for an arm whose joints and tip all coincide).
    """
    arm = _check_arm(arm)
    shape = _centrelines(arm, np.zeros(arm.n), 0.0, 2)
    return sum(_length(b) for b in shape.bodies)


def _displacement(arm: SpatialArm, rows: FloatArray, n_points: int) -> float:
    """The largest distance of a centreline point from its undeformed place, over ``rows``."""
    if arm.n_f == 0:
        return 0.0
    worst = 0.0
    for psi in rows:
        if not np.any(psi[arm.n_q :]):
            continue
        a = _centrelines(arm, psi, 1.0, n_points)
        b = _centrelines(arm, psi, 0.0, n_points)
        for p, r in zip(a.bodies, b.bodies, strict=True):
            worst = max(worst, float(np.linalg.norm(p - r, axis=1).max()))
    return worst


def auto_exaggeration_3d(
    arm: SpatialArm, psi: ArrayLike, fraction: float = 0.1, n_points: int = N_POINTS
) -> float:
    """The deflection scale making the largest displacement ``fraction`` of the arm's reach.

    The displacement is that of a centreline point from its undeformed place (same joint
    angles, ``delta = 0``), the largest over the bodies and the configurations; the factor
    is rounded like :func:`flexarm.plotting.auto_exaggeration` (an integer below 10, two
    significant digits above) and never below 1.

    Args:
        arm: the arm.
        psi: one configuration (n,) or several (m, n).
        fraction: the largest drawn displacement / :func:`reach` [-], ``> 0``.
        n_points: samples along each beam [-].

    Returns:
        The factor ``k >= 1`` (1 for a rigid arm or one that never deflects by more than
        :data:`flexarm.plotting.VISIBLE` of its reach).
    """
    arm = _check_arm(arm)
    rows = _psi_rows(arm, psi, "psi")
    f = _exaggeration(fraction)
    if f == 0.0:
        raise InvalidConfig(f"fraction must be > 0, got {fraction!r}", "fraction", fraction)
    d = _displacement(arm, rows, _integer("n_points", n_points, 2))
    length = reach(arm)
    if length <= 0.0 or d <= VISIBLE * length:  # none, or rounding (not a shape)
        return 1.0
    return max(1.0, _nice(f * length / d))


# --------------------------------------------------------------------------------------------
# drawing
# --------------------------------------------------------------------------------------------
def _axes3d(ax: Any, width: float = 6.5, height: float = 6.0,
            dpi: float | None = None) -> tuple[Figure, Axes3D]:  # fmt: skip
    """The given 3-D axes and its (root) figure, or a new figure with one."""
    if ax is None:
        _mpl()
        fig = _figure(width, height, dpi)
        return fig, fig.add_subplot(projection="3d")
    if getattr(ax, "name", None) != "3d":
        raise InvalidConfig(
            f"ax must be a 3-D axes (projection='3d'), got {type(ax).__name__}", "ax", ax
        )
    fig = ax.figure
    while getattr(fig, "figure", fig) is not fig:  # a subfigure: up to the figure
        fig = fig.figure
    return fig, ax


def _equal_box(ax: Axes3D, points: FloatArray, pad: float = 0.06) -> None:
    """Limits around ``points`` with one scale on all three axes (box aspect from the ranges).

    An axis along which the points hardly spread (a planar arm) keeps an extent of at least
    :data:`MIN_EXTENT` of the largest, so that the box does not collapse.
    """
    pts = points[np.all(np.isfinite(points), axis=1)]
    if not len(pts):
        pts = np.zeros((1, 3))
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = hi - lo
    big = max(float(span.max()), 1e-9)
    extent = np.maximum(span, MIN_EXTENT * big) * (1.0 + 2.0 * pad)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - extent[0] / 2, mid[0] + extent[0] / 2)
    ax.set_ylim(mid[1] - extent[1] / 2, mid[1] + extent[1] / 2)
    ax.set_zlim(mid[2] - extent[2] / 2, mid[2] + extent[2] / 2)
    ax.set_box_aspect(tuple(float(e) for e in extent), zoom=0.82)  # room for the labels
    from matplotlib.ticker import MaxNLocator

    for axis, e in zip((ax.xaxis, ax.yaxis, ax.zaxis), extent, strict=True):
        # about one tick per 0.15 of the largest extent: narrow axes keep legible labels
        axis.set_major_locator(MaxNLocator(nbins=max(2, min(6, round(e / big / 0.15)))))


def _labels(ax: Axes3D, title: str) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title, fontsize="medium")


def _describe(arm: SpatialArm) -> str:
    flex = [name for name, b in zip(arm.names, arm.beams, strict=True) if b is not None]
    text = f"{arm.n_q}-joint spatial arm"
    if flex:
        text += f", flexible: {', '.join(flex)}"
    return text


def _deflection_note(arm: SpatialArm, k: float) -> str:
    return f"deflection x {_fmt_k(k)}" if arm.n_f else "rigid"


def _draw_joint_axes(ax: Axes3D, shape: Centrelines, length: float, color: Any,
                     label: str | None) -> None:  # fmt: skip
    p, u = shape.joints, shape.axes * length
    ax.quiver(p[:, 0], p[:, 1], p[:, 2], u[:, 0], u[:, 1], u[:, 2], color=color, lw=1.0,
              arrow_length_ratio=0.3, label=label)  # fmt: skip


def _base(ax: Axes3D) -> None:
    ax.plot([0.0], [0.0], [0.0], ls="none", marker="s", color="k", ms=6)


def _resolve_k(arm: SpatialArm, rows: FloatArray, exaggeration: float | None,
               n_points: int) -> float:  # fmt: skip
    if exaggeration is None:
        return auto_exaggeration_3d(arm, rows, n_points=n_points)
    return _exaggeration(exaggeration)


def plot_arm_3d(
    arm: SpatialArm,
    psi: ArrayLike,
    exaggeration: float | None = None,
    ax: Axes3D | None = None,
    *,
    joint_axes: bool = True,
    undeformed: bool = True,
    title: str | None = None,
    n_points: int = N_POINTS,
) -> Figure:
    """A 3-D stick figure of the arm at one or several configurations.

    Links are lines (the centrelines of :func:`centrelines`, flexible bodies deflected by
    ``exaggeration``), joints dots, the base origin a black square, the tip a cross; the
    joint axes are short arrows (``joint_axes``).  With ``undeformed``, a flexible arm's
    undeformed pose (``delta = 0``) is drawn under it, thick and grey.  Several
    configurations get one colour each and the tip path (their tips, in order, as drawn).
    One scale on the three axes; the deflection factor is in the title.

    Args:
        arm: the arm.
        psi: one configuration (n,) or several (m, n) ``[q; delta]``.
        exaggeration: the factor on the modal coordinates (``None``: automatic,
            :func:`auto_exaggeration_3d`).
        ax: a 3-D axes to draw into (``None``: a new figure).
        joint_axes: draw the joint axes as arrows.
        undeformed: draw the undeformed pose of a flexible arm.
        title: the title (default: the arm's joints and flexible bodies); the deflection
            factor is added on its own line.
        n_points: samples along each beam [-].

    Returns:
        The figure.

    Raises:
        InvalidConfig: bad ``psi``, ``exaggeration``, ``n_points`` or ``ax``.
    """
    arm = _check_arm(arm)
    rows = _psi_rows(arm, psi, "psi")
    n_points = _integer("n_points", n_points, 2)
    k = _resolve_k(arm, rows, exaggeration, n_points)
    fig, ax3 = _axes3d(ax)
    length = reach(arm)
    colors = ["tab:blue"] if len(rows) == 1 else _case_colors(len(rows))
    everything: list[FloatArray] = [np.zeros((1, 3))]
    tips = []
    for m, (psi_m, col) in enumerate(zip(rows, colors, strict=True)):
        shape = _centrelines(arm, psi_m, k, n_points)
        line = shape.polyline()
        if undeformed and arm.n_f:
            rest = _centrelines(arm, psi_m, 0.0, n_points).polyline()
            ax3.plot(*rest.T, color="0.6", lw=3.5, alpha=0.45,
                     label="undeformed" if m == 0 else None)  # fmt: skip
            everything.append(rest)
        if len(rows) == 1:
            label = f"deformed (x {_fmt_k(k)})" if arm.n_f else "arm"
        else:
            label = f"configuration {m + 1}"
        ax3.plot(*line.T, color=col, lw=2.0, label=label)
        ax3.plot(*shape.joints.T, ls="none", marker="o", ms=4.5, color=col)
        ax3.plot(*shape.tip, ls="none", marker="x", ms=7, mew=2, color=col)
        if joint_axes and length > 0:
            _draw_joint_axes(ax3, shape, AXIS_ARROW * length, "0.2",
                             "joint axes" if m == 0 else None)  # fmt: skip
            everything.append(shape.joints + AXIS_ARROW * length * shape.axes)
        everything.append(line)
        tips.append(shape.tip)
    if len(rows) > 1:
        path = np.array(tips)
        ax3.plot(*path.T, "k--", lw=1.0, label="tip path")
    _base(ax3)
    _equal_box(ax3, np.concatenate(everything))
    head = _describe(arm) if title is None else title
    _labels(ax3, f"{head}\n{_deflection_note(arm, k)}")
    handles, names = ax3.get_legend_handles_labels()
    if len(handles) > 1:  # the arm's lines first, then the joint axes and the tip path
        order = sorted(range(len(names)), key=lambda j: names[j] in ("joint axes", "tip path"))
        ax3.legend([handles[j] for j in order], [names[j] for j in order], loc="upper left",
                   fontsize="small", framealpha=0.8)  # fmt: skip
    return fig


def plot_snapshots_3d(
    arm: SpatialArm,
    time: ArrayLike,
    psi_history: ArrayLike,
    n_snapshots: int = 8,
    exaggeration: float | None = None,
    *,
    title: str | None = None,
    n_points: int = N_POINTS,
) -> Figure:
    """Stick figures of the arm at evenly spaced times along a motion, fading in time.

    The snapshots are coloured by time (viridis; the earlier the fainter), flexible bodies
    deflected by ``exaggeration``; the tip path of every time step (as drawn) is a thin red
    line, the undeformed tip path a dashed black one when the arm is flexible.

    Args:
        arm: the arm.
        time: the times [s], (n_t,), non-decreasing.
        psi_history: the configurations ``[q; delta]`` at those times, (n_t, n).
        n_snapshots: number of stick figures (at most ``n_t``).
        exaggeration: the factor on the modal coordinates (``None``: automatic over the
            whole history, :func:`auto_exaggeration_3d`).
        title: the title (default: the arm's joints and flexible bodies).
        n_points: samples along each beam [-].

    Returns:
        The figure.

    Raises:
        InvalidConfig: bad ``time``, ``psi_history``, ``n_snapshots``, ``exaggeration``.
    """
    mpl = _mpl()
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    arm = _check_arm(arm)
    rows = _psi_rows(arm, psi_history, "psi_history", ndim=2)
    t = _time(time, len(rows))
    n_snap = _integer("n_snapshots", n_snapshots, 1)
    n_points = _integer("n_points", n_points, 2)
    k = _resolve_k(arm, rows, exaggeration, n_points)
    fig, ax = _axes3d(None, 7.0, 6.0)
    cmap = mpl.colormaps["viridis"]
    t0 = float(t[0])
    t1 = float(t[-1]) if t[-1] > t[0] else t0 + 1.0
    norm = Normalize(vmin=t0, vmax=t1)
    everything: list[FloatArray] = [np.zeros((1, 3))]
    idx = _snapshot_indices(len(t), n_snap)
    for n, i in enumerate(idx):
        shape = _centrelines(arm, rows[i], k, n_points)
        line = shape.polyline()
        frac = 1.0 if len(idx) == 1 else n / (len(idx) - 1)
        col = cmap(norm(t[i]))
        alpha = 0.3 + 0.7 * frac
        ax.plot(*line.T, color=col, lw=1.8, alpha=alpha, label="arm" if n == 0 else None)
        ax.plot(*shape.joints.T, ls="none", marker="o", ms=3.5, color=col, alpha=alpha)
        everything.append(line)
    tip = _tips(arm, rows, k)
    label = f"tip path (deflection x {_fmt_k(k)})" if arm.n_f else "tip path"
    ax.plot(*tip.T, color="tab:red", lw=1.0, label=label)
    everything.append(tip)
    if arm.n_f:
        rest = _tips(arm, rows, 0.0)
        ax.plot(*rest.T, "k--", lw=0.9, label="tip path (undeformed)")
        everything.append(rest)
    _base(ax)
    _equal_box(ax, np.concatenate(everything))
    head = _describe(arm) if title is None else title
    _labels(ax, f"{head}: {len(idx)} snapshots, t = {t0:.3g} to {float(t[-1]):.3g} s\n"
                f"{_deflection_note(arm, k)}")  # fmt: skip
    ax.legend(loc="upper left", fontsize="small", framealpha=0.8)
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6, pad=0.04)
    cb.set_label("t [s]")
    return fig


def animate_3d(
    arm: SpatialArm,
    time: ArrayLike,
    psi_history: ArrayLike,
    path: str | os.PathLike[str],
    exaggeration: float | None = None,
    fps: int = 20,
    max_frames: int = 120,
    dpi: int = 80,
    *,
    title: str | None = None,
    n_points: int = N_POINTS,
) -> Path:
    """Write a GIF of the arm moving in 3-D: faint undeformed pose, exaggerated deformed one.

    The view, the limits (over all frames) and the tip path (every step, as drawn) are fixed;
    per frame the undeformed and deformed centrelines, the joints and the time label are
    redrawn (:func:`flexarm.plotting.animate`'s renderer and its one-palette GIF writer).
    The file is written atomically: if anything fails, no file (or the old one) is left.

    Args:
        arm: the arm.
        time: the times [s], (n_t,), non-decreasing.
        psi_history: the configurations ``[q; delta]`` at those times, (n_t, n).
        path: destination ``.gif`` (parent directory created).
        exaggeration: the factor on the modal coordinates (``None``: automatic,
            :func:`auto_exaggeration_3d`, the largest displacement ~10 % of the reach).
        fps: frames per second, ``>= 1``.
        max_frames: at most this many frames (time steps sub-sampled evenly), ``>= 1``.
        dpi: resolution [dots per inch] of the 5.5 x 5 in frames.
        title: the title (default: the arm's joints and flexible bodies).
        n_points: samples along each beam [-].

    Returns:
        The destination path.

    Raises:
        InvalidConfig: bad ``time``, ``psi_history``, ``exaggeration``, ``fps``,
            ``max_frames``, ``dpi``.
    """
    arm = _check_arm(arm)
    rows = _psi_rows(arm, psi_history, "psi_history", ndim=2)
    t = _time(time, len(rows))
    fps = _integer("fps", fps, 1)
    n_frames = _integer("max_frames", max_frames, 1)
    dpi = _integer("dpi", dpi, 10)
    n_points = _integer("n_points", n_points, 2)
    k = _resolve_k(arm, rows, exaggeration, n_points)
    idx = _snapshot_indices(len(t), n_frames)
    shown = [_centrelines(arm, rows[i], k, n_points) for i in idx]
    rest = [_centrelines(arm, rows[i], 0.0, n_points) for i in idx] if arm.n_f else []
    lines = [s.polyline() for s in shown]
    rest_lines = [r.polyline() for r in rest]
    tip = _tips(arm, rows, k)  # every step, as drawn

    fig, ax = _axes3d(None, 5.5, 5.0, dpi)
    _equal_box(ax, np.concatenate([np.zeros((1, 3)), tip, *lines, *rest_lines]))
    (l_tip,) = ax.plot(*tip.T, color="tab:red", lw=0.8, alpha=0.6, label="tip path")
    _base(ax)
    (l_rest,) = ax.plot([], [], [], color="0.6", lw=3.5, alpha=0.45, label="undeformed")
    label = f"deformed (x {_fmt_k(k)})" if arm.n_f else "arm"
    (l_arm,) = ax.plot([], [], [], color="tab:blue", lw=2.0, label=label)
    (l_jnt,) = ax.plot([], [], [], ls="none", marker="o", ms=4, color="tab:blue")
    if not arm.n_f:
        l_rest.remove()
    stamp = ax.text2D(0.02, 0.02, "", transform=ax.transAxes, fontsize="small")
    head = _describe(arm) if title is None else title
    _labels(ax, f"{head}\n{_deflection_note(arm, k)}")
    shown_lines = [*([l_rest] if arm.n_f else []), l_arm, l_tip]
    legend = ax.legend(shown_lines, [ln.get_label() for ln in shown_lines], loc="upper left",
                       fontsize="small", framealpha=0.8)  # fmt: skip
    moving: list[Any] = ([l_rest] if arm.n_f else []) + [l_arm, l_jnt, stamp]  # bottom up

    def update(frame: int) -> None:
        line = lines[frame]
        l_arm.set_data_3d(line[:, 0], line[:, 1], line[:, 2])
        j = shown[frame].joints
        l_jnt.set_data_3d(j[:, 0], j[:, 1], j[:, 2])
        if rest_lines:
            r = rest_lines[frame]
            l_rest.set_data_3d(r[:, 0], r[:, 1], r[:, 2])
        stamp.set_text(f"t = {float(t[idx[frame]]):.2f} s")

    fit_titles(fig)
    frames = _render_frames(fig, moving, update, len(idx), [legend])
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(dest) as tmp:
        _write_gif(frames, tmp, fps)
    return dest

"""3-D end-effector tasks for the spatial runs: a line, waypoints, an arc, a spline, a pose.

The planar tasks' compiled form is already dimension-free: a
:class:`flexarm.tasks.compiled.CompiledWaypoints` evaluates rest-to-rest straight segments with
the minimum-jerk timing law :func:`flexarm.tasks.compiled.min_jerk` in as many coordinates as
its points have, and a :class:`flexarm.tasks.compiled.CompiledPath` a sampled path as a
natural cubic in time.  The specs here describe a 3-D task (:class:`SpatialLine`,
:class:`SpatialWaypoints`, :class:`SpatialArc`, :class:`SpatialSpline`), check it, and compile
it against the arm's start tip into those same objects with 3-D points
(:func:`compile_spatial_task`), so a spatial run reads its desired acceleration through the
very functions the planar loop reads it with (:func:`flexarm.tasks.compiled.task_acc_into`).
No timing law is written again here: the arc's angle follows the planar arc's minimum-jerk
law, the spline is the planar spline's quintic (:func:`flexarm.tasks.compiled.spline_path`).

Every task starts at rest at the arm's nominal tip ``xi(q0)`` (the rigid tip with
``delta = 0``); a line and waypoints stop at rest at each point, an arc and a spline only at
their end; afterwards the last point is held.  A pose (:class:`SpatialPose`) adds the tip
frame's orientation: six rows, compiled as waypoints whose points are the position and the
rotation vector of the frame's turn from the start.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._types import FloatArray
from flexarm._validate import check_real, check_vector, fail
from flexarm.exceptions import InvalidConfig
from flexarm.spatial.spec import ArcMove, LineMove, Move, PoseMove, WaypointsMove

if TYPE_CHECKING:
    from flexarm.spatial.chain import SpatialArm
    from flexarm.tasks.compiled import CompiledPath, CompiledWaypoints

__all__ = [
    "SpatialArc",
    "SpatialLine",
    "SpatialPose",
    "SpatialSpline",
    "SpatialTask",
    "SpatialWaypoints",
    "compile_spatial_task",
    "from_model",
    "reach",
]


def _point(value: object, field: str) -> FloatArray:
    return np.array(check_vector(value, field, 3, unit="m", what="x, y, z in the base frame"))


def _points(value: ArrayLike) -> FloatArray:
    """``task.points``: a non-empty list of 3-D points, (K, 3) [m]."""
    rows = value.tolist() if isinstance(value, np.ndarray) else value
    if not isinstance(rows, list | tuple) or len(rows) == 0:
        fail("task.points", "must be a non-empty list of [x, y, z] points [m]", rows)
    return np.array([_point(p, f"task.points[{i}]") for i, p in enumerate(rows)])


def _hold(task: object, hold: float) -> None:
    """Check and store a task's ``hold`` (>= 0) [s]."""
    object.__setattr__(task, "hold", check_real(hold, "task.hold", ge=0, unit="s"))


def _timing(task: object, duration: float, hold: float) -> None:
    """Check and store a task's ``duration`` (> 0) and ``hold`` (>= 0) [s]."""
    object.__setattr__(task, "duration", check_real(duration, "task.duration", gt=0, unit="s"))
    _hold(task, hold)


def _per_point(
    task: object, points: ArrayLike, key: str, values: ArrayLike, increasing: bool = False
) -> None:
    """Check and store a task's ``points`` and its ``key``: a time [s] > 0 for each point.

    With ``increasing``, each time must be greater than the one before (InvalidConfig naming
    the first that is not).
    """
    pts = _points(points)
    ts = np.array(check_vector(values, f"task.{key}", len(pts), unit="s", gt=0,
                               what="one per point"))  # fmt: skip
    if increasing:
        for k in range(1, ts.size):
            if not ts[k] > ts[k - 1]:
                fail(f"task.{key}[{k}]", f"must be greater than task.{key}[{k - 1}] [s]", ts[k])
    object.__setattr__(task, "points", pts)
    object.__setattr__(task, key, ts)


@dataclass(frozen=True, init=False)
class SpatialLine:
    """A straight line from the start tip to ``goal`` with minimum-jerk timing, then a hold.

    Attributes:
        goal: goal position of the tip in the base frame, (3,) [m].
        duration: time of the motion [s], ``> 0``.
        hold: time the goal is held afterwards [s], ``>= 0``.
    """

    goal: FloatArray
    duration: float
    hold: float

    def __init__(self, goal: ArrayLike, duration: float, hold: float = 0.0) -> None:
        """Check and store the fields (InvalidConfig naming the field and the value)."""
        object.__setattr__(self, "goal", _point(goal, "task.goal"))
        _timing(self, duration, hold)

    @property
    def points(self) -> FloatArray:
        """The points the tip stops at, (1, 3) [m]."""
        return self.goal[None, :].copy()

    @property
    def durations(self) -> FloatArray:
        """The time of each segment, (1,) [s]."""
        return np.array([self.duration])

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return self.duration + self.hold


@dataclass(frozen=True, init=False)
class SpatialWaypoints:
    """Straight segments through ``points``, each minimum-jerk and stopping there, then a hold.

    Attributes:
        points: the points in order, (K, 3) [m] (the start tip is not one of them).
        durations: the time of each segment, (K,) [s], each ``> 0``.
        hold: time the last point is held afterwards [s], ``>= 0``.
    """

    points: FloatArray
    durations: FloatArray
    hold: float

    def __init__(self, points: ArrayLike, durations: ArrayLike, hold: float = 0.0) -> None:
        """Check and store the fields (InvalidConfig naming the field and the value)."""
        _per_point(self, points, "durations", durations)
        _hold(self, hold)

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return float(np.sum(self.durations)) + self.hold


@dataclass(frozen=True, init=False)
class SpatialArc:
    """An arc (or a whole circle) about an axis through ``center``, then a hold.

    The tip turns about the line through ``center`` along ``axis`` by ``angle`` (right-handed
    about ``axis``; ``2 pi``: the whole circle) on the circle through the start tip, with the
    planar arc's minimum-jerk timing of the angle: it starts and ends at rest with zero
    acceleration.

    Attributes:
        center: a point of the axis, (3,) [m].
        axis: the axis's direction, (3,) (normalised).
        angle: the angle turned [rad], not 0.
        duration: time of the motion [s], ``> 0``.
        hold: time the end point is held afterwards [s], ``>= 0``.
    """

    center: FloatArray
    axis: FloatArray
    angle: float
    duration: float
    hold: float

    def __init__(self, center: ArrayLike, axis: ArrayLike, angle: float, duration: float,
                 hold: float = 0.0) -> None:  # fmt: skip
        """Check and store the fields (InvalidConfig naming the field and the value)."""
        a = np.array(check_vector(axis, "task.axis", 3, what="its direction x, y, z"))
        norm = float(np.linalg.norm(a))
        if norm < 1e-12:
            fail("task.axis", "must not be the zero vector", a.tolist())
        object.__setattr__(self, "center", _point(center, "task.center"))
        object.__setattr__(self, "axis", a / norm)
        angle = check_real(angle, "task.angle", unit="rad")
        if angle == 0.0:
            fail("task.angle", "must not be 0 (the angle turned about the axis) [rad]", 0.0)
        object.__setattr__(self, "angle", angle)
        _timing(self, duration, hold)

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return self.duration + self.hold

    def path(self, x0: FloatArray, times: FloatArray) -> FloatArray:
        """The tip's positions at ``times`` from the start tip ``x0``, (T, 3) [m]."""
        from flexarm.spatial.chain import rotation
        from flexarm.tasks.compiled import min_jerk

        r = x0 - self.center
        r_axis = r - float(r @ self.axis) * self.axis
        if float(np.linalg.norm(r_axis)) < 1e-9:
            raise InvalidConfig(
                "task.center: the start tip lies on the arc's axis, so the arc has no radius",
                "task.center",
                self.center.tolist(),
            )
        s = np.array([min_jerk(u)[0] for u in np.clip(times / self.duration, 0.0, 1.0)])
        x = np.array([self.center + rotation(self.axis, self.angle * si) @ r for si in s])
        x[0] = x0
        return x


@dataclass(frozen=True, init=False)
class SpatialSpline:
    """A smooth path through ``points`` at ``times`` without stopping there, then a hold.

    The planar spline's quintic in 3-D: from the start tip, starting and ending at rest with
    zero acceleration, velocity and acceleration continuous in between.

    Attributes:
        points: the points passed, in order, (K, 3) [m].
        times: when each is passed, from the start, increasing, (K,) [s].
        hold: time the last point is held afterwards [s], ``>= 0``.
    """

    points: FloatArray
    times: FloatArray
    hold: float

    def __init__(self, points: ArrayLike, times: ArrayLike, hold: float = 0.0) -> None:
        """Check and store the fields (InvalidConfig naming the field and the value)."""
        _per_point(self, points, "times", times, increasing=True)
        _hold(self, hold)

    @property
    def duration(self) -> float:
        """When the last point is passed [s]."""
        return float(self.times[-1])

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return self.duration + self.hold


#: The spatial tasks.
@dataclass(frozen=True, init=False)
class SpatialPose:
    """A pose: the tip on a straight line to ``goal``, its frame turned by ``rotation``.

    Both with one minimum-jerk timing about a fixed axis, then a hold.

    The tip frame's orientation follows ``R_d(t) = Rot(s(t) rotation) R(q0)`` (``rotation`` a
    rotation vector in the base frame, its direction the axis, its length the angle; ``s`` the
    minimum-jerk law from 0 to 1), so its angular velocity is ``s'(t) rotation``.  A zero
    ``rotation`` holds the start orientation while the tip moves.  The task has six rows
    (position, then orientation; the orientation error is ``log(R_d R(q)^T)``, module
    docstring of :mod:`flexarm.spatial.run`).

    Attributes:
        goal: goal position of the tip in the base frame, (3,) [m].
        rotation: the rotation vector of the tip frame's turn, (3,) [rad], its length below
            pi.
        duration: time of the motion [s], ``> 0``.
        hold: time the goal is held afterwards [s], ``>= 0``.
    """

    goal: FloatArray
    rotation: FloatArray
    duration: float
    hold: float

    def __init__(self, goal: ArrayLike, rotation: ArrayLike, duration: float,
                 hold: float = 0.0) -> None:  # fmt: skip
        """Check and store the fields (InvalidConfig naming the field and the value)."""
        object.__setattr__(self, "goal", _point(goal, "task.goal"))
        r = np.array(check_vector(rotation, "task.rotation", 3, unit="rad",
                                  what="a rotation vector x, y, z"))  # fmt: skip
        if not float(np.linalg.norm(r)) < np.pi:
            fail("task.rotation", "must turn by less than pi (its length) [rad]", r.tolist())
        object.__setattr__(self, "rotation", r)
        _timing(self, duration, hold)

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return self.duration + self.hold


SpatialTask = SpatialLine | SpatialWaypoints | SpatialArc | SpatialSpline | SpatialPose


def from_model(move: Move, x0: ArrayLike) -> SpatialTask:
    """The task a spatial model file's ``[task]`` describes, from the start tip ``x0`` (3,) [m].

    The file's points are offsets from the tip's start (:mod:`flexarm.spatial.spec`).
    """
    x = np.asarray(x0, dtype=float)
    if isinstance(move, LineMove):
        return SpatialLine(x + move.move, move.duration, move.hold)
    if isinstance(move, PoseMove):
        return SpatialPose(x + move.move, move.turn, move.duration, move.hold)
    if isinstance(move, WaypointsMove):
        return SpatialWaypoints(x + np.array(move.points), move.durations, move.hold)
    if isinstance(move, ArcMove):
        return SpatialArc(x + move.center, move.axis, move.angle, move.duration, move.hold)
    return SpatialSpline(x + np.array(move.points), move.times, move.hold)


def reach(arm: SpatialArm) -> float:
    """An upper bound of the tip's distance from the first joint's origin [m].

    The sum of the fixed offsets between the joints, the beams' lengths and the tip's offset:
    no configuration (and, for small deflections, no deflection) puts the tip farther.
    """
    return (
        float(np.sum(np.linalg.norm(arm.p0[1:], axis=1)))
        + sum(0.0 if b is None else b.L for b in arm.beams)
        + float(np.linalg.norm(arm.tip))
    )


def _check_reach(points: FloatArray, fields: list[str], arm: SpatialArm) -> None:
    """InvalidConfig naming the first point farther from the first joint than :func:`reach`."""
    r_max = reach(arm)
    base = arm.p0[0]
    for field, p in zip(fields, points, strict=True):
        r = float(np.linalg.norm(p - base))
        if r > r_max:
            raise InvalidConfig(
                f"{field} ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {r:.4g} m from the first "
                f"joint, beyond the arm's reach of {r_max:.4g} m: unreachable",
                field,
                p.tolist(),
            )


def compile_spatial_task(
    task: SpatialTask, x0: ArrayLike, arm: SpatialArm
) -> CompiledWaypoints | CompiledPath:
    """The task as the planar compiled task with 3-D points (a pose's: 6-D).

    A pose's points are its position and, after it, the rotation vector from zero.

    Args:
        task: the task.
        x0: the start tip ``xi(q0)``, (3,) [m].
        arm: the arm (its reach is checked).

    Returns:
        A :class:`flexarm.tasks.compiled.CompiledWaypoints` (a line, waypoints) or
        :class:`flexarm.tasks.compiled.CompiledPath` (an arc, a spline) whose ``at(t)`` gives
        ``(x_d, x'_d, x''_d)``, each (3,) (a pose's (6,)).

    Raises:
        InvalidConfig: not a spatial task, an arc whose axis passes through the start tip, or
            a point (of a path: a sample) farther from the first joint than the arm reaches
            (:func:`reach`; the segments between the start and the points of a line or
            waypoints lie in the same ball, which is convex).
    """
    from flexarm.tasks.compiled import CompiledPath, CompiledWaypoints

    if not isinstance(task, SpatialLine | SpatialWaypoints | SpatialArc | SpatialSpline
                      | SpatialPose):  # fmt: skip
        raise InvalidConfig(
            "task must be a SpatialLine, SpatialWaypoints, SpatialArc, SpatialSpline or "
            f"SpatialPose, got {task!r}",
            "task",
            task,
        )
    start = np.asarray(x0, dtype=float).reshape(3)
    if isinstance(task, SpatialPose):  # six rows: the position, the rotation vector from 0
        _check_reach(task.goal[None, :], ["task.goal"], arm)
        s6 = np.concatenate((start, np.zeros(3)))
        return CompiledWaypoints(
            x0=s6,
            xd0=np.zeros(6),
            motion_end=float(task.duration),
            duration=float(task.total),
            points=np.vstack((s6, np.concatenate((task.goal, task.rotation)))),
            t_nodes=np.array([0.0, task.duration]),
        )
    if isinstance(task, SpatialArc | SpatialSpline):
        from flexarm.tasks.compiled import path_table, path_times, spline_path

        if isinstance(task, SpatialArc):
            ts = path_times(task.duration)
            x = task.path(start, ts)
            knots, coeffs = path_table(ts, x, task.hold)
            where = ["task.center"] * x.shape[0]
        else:
            knots, coeffs = spline_path(start, task.points, task.times, task.hold)
            x = coeffs[::4][: knots.size - 1]  # the sampled points (each interval's start)
            where = ["task.points"] * x.shape[0]
        _check_reach(x, where, arm)
        return CompiledPath(
            x0=start,
            xd0=np.zeros(3),
            motion_end=float(task.duration),
            duration=float(task.total),
            knots=knots,
            coeffs=coeffs,
        )
    fields = ["task.goal"] if isinstance(task, SpatialLine) else [
        f"task.points[{i}]" for i in range(len(task.points))
    ]  # fmt: skip
    _check_reach(task.points, fields, arm)
    t_nodes = np.concatenate(([0.0], np.cumsum(task.durations)))
    return CompiledWaypoints(
        x0=start,
        xd0=np.zeros(3),
        motion_end=float(t_nodes[-1]),
        duration=float(t_nodes[-1] + task.hold),
        points=np.vstack((start, task.points)),
        t_nodes=t_nodes,
    )

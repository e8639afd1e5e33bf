"""3-D end-effector tasks for the spatial runs: a straight line, rest-to-rest waypoints.

The planar tasks' compiled form is already dimension-free: a
:class:`flexarm.tasks.compiled.CompiledWaypoints` evaluates rest-to-rest straight segments with
the minimum-jerk timing law :func:`flexarm.tasks.compiled.min_jerk` in as many coordinates as
its points have.  The specs here describe a 3-D task (:class:`SpatialLine`,
:class:`SpatialWaypoints`), check it, and compile it against the arm's start tip into that
same object with 3-D points (:func:`compile_spatial_task`), so a spatial run reads its desired
acceleration through the very functions the planar loop reads it with
(:func:`flexarm.tasks.compiled.task_acc_into`).  No timing law is written again here.

Every task starts at rest at the arm's nominal tip ``xi(q0)`` (the rigid tip with
``delta = 0``) and stops at rest at each point; afterwards the last point is held.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from flexarm._types import FloatArray
from flexarm._validate import check_real, check_vector, fail
from flexarm.exceptions import InvalidConfig

if TYPE_CHECKING:
    from flexarm.spatial.chain import SpatialArm
    from flexarm.tasks.compiled import CompiledWaypoints

__all__ = [
    "SpatialLine",
    "SpatialTask",
    "SpatialWaypoints",
    "compile_spatial_task",
    "reach",
]


def _point(value: object, field: str) -> FloatArray:
    return np.array(check_vector(value, field, 3, unit="m", what="x, y, z in the base frame"))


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
        object.__setattr__(self, "duration", check_real(duration, "task.duration", gt=0, unit="s"))
        object.__setattr__(self, "hold", check_real(hold, "task.hold", ge=0, unit="s"))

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
        rows = points.tolist() if isinstance(points, np.ndarray) else points
        if not isinstance(rows, list | tuple) or len(rows) == 0:
            fail("task.points", "must be a non-empty list of [x, y, z] points [m]", rows)
        pts = np.array([_point(p, f"task.points[{i}]") for i, p in enumerate(rows)])
        durs = np.array(
            check_vector(
                durations, "task.durations", len(pts), unit="s", gt=0, what="one per point"
            )  # fmt: skip
        )
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "durations", durs)
        object.__setattr__(self, "hold", check_real(hold, "task.hold", ge=0, unit="s"))

    @property
    def total(self) -> float:
        """Motion plus hold [s]."""
        return float(np.sum(self.durations)) + self.hold


#: The spatial tasks.
SpatialTask = SpatialLine | SpatialWaypoints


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


def compile_spatial_task(task: SpatialTask, x0: ArrayLike, arm: SpatialArm) -> CompiledWaypoints:
    """The task as the planar compiled waypoint task with 3-D points.

    Args:
        task: the task.
        x0: the start tip ``xi(q0)``, (3,) [m].
        arm: the arm (its reach is checked).

    Returns:
        A :class:`flexarm.tasks.compiled.CompiledWaypoints` whose ``at(t)`` gives
        ``(x_d, x'_d, x''_d)``, each (3,).

    Raises:
        InvalidConfig: not a spatial task, or a point farther from the first joint than the
            arm reaches (:func:`reach`; the segments between the start and the points lie in
            the same ball, which is convex).
    """
    from flexarm.tasks.compiled import CompiledWaypoints

    if not isinstance(task, SpatialLine | SpatialWaypoints):
        raise InvalidConfig(
            f"task must be a SpatialLine or SpatialWaypoints, got {task!r}", "task", task
        )
    start = np.asarray(x0, dtype=float).reshape(3)
    r_max = reach(arm)
    base = arm.p0[0]
    for i, p in enumerate(task.points):
        r = float(np.linalg.norm(p - base))
        if r > r_max:
            field = "task.goal" if isinstance(task, SpatialLine) else f"task.points[{i}]"
            raise InvalidConfig(
                f"{field} ({p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g}) m is {r:.4g} m from the first "
                f"joint, beyond the arm's reach of {r_max:.4g} m: unreachable",
                field,
                p.tolist(),
            )
    t_nodes = np.concatenate(([0.0], np.cumsum(task.durations)))
    return CompiledWaypoints(
        x0=start,
        xd0=np.zeros(3),
        motion_end=float(t_nodes[-1]),
        duration=float(t_nodes[-1] + task.hold),
        points=np.vstack((start, task.points)),
        t_nodes=t_nodes,
    )

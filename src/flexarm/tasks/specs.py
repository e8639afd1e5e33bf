"""The task specs: what the end-effector (or the joints) must do, as the model file states it.

A task is a frozen, validated dataclass with a ``kind`` (its ``[task] kind`` in the model file)
and a ``duration``; :mod:`flexarm.tasks.compiled` turns one into the arrays the kernels read.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import MISSING, dataclass
from types import MappingProxyType
from typing import Any, ClassVar, TypeAlias

from flexarm._schema import _POSITIVE, _check, _joints, _key, _real, _set, _vector
from flexarm._validate import (
    as_list,
    check_real,
    check_vector,
    fail,
)
from flexarm.exceptions import InvalidConfig

# --------------------------------------------------------------------------------------------
# tasks
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class AccelerationProfile:
    """Piecewise-constant desired end-effector acceleration (the paper's task).

    Segment ``k`` applies for ``until[k-1] <= t < until[k]`` (``until[-1] = 0``): its
    ``segments`` are ``((until [s], (xdd, ydd) [m/s^2]), ...)``.
    """

    segments: tuple[tuple[float, tuple[float, float]], ...] = _key(
        MISSING,
        "",
        "piecewise-constant end-effector acceleration `xdd` [m/s^2] (2 entries) from the "
        "previous `until` (0 for the first) up to `until` [s]; `until > 0` and strictly "
        "increasing",
        type="array of inline tables `{ until, xdd }`",
        need="an array of inline tables { until = [s], xdd = [ax, ay] [m/s^2] }",
    )
    kind: ClassVar[str] = "acceleration"

    def __post_init__(self) -> None:
        segs = as_list(self.segments)
        pair_text = "(until [s], xdd [m/s^2])"
        if not segs:
            fail("segments", f"must be a non-empty sequence of {pair_text}", self.segments)
        out = []
        previous = 0.0
        for i, seg in enumerate(segs):
            pair = as_list(seg)
            if pair is None or len(pair) != 2:
                fail(f"segments[{i}]", f"must be a pair {pair_text}", seg)
            t = check_real(pair[0], f"segments[{i}].until", gt=0, unit="s")
            if i > 0 and not t > previous:
                fail(
                    f"segments[{i}].until",
                    f"must be greater than the previous segment's until = {previous!r} [s] "
                    "(end times strictly increasing)",
                    t,
                )
            xdd = check_vector(pair[1], f"segments[{i}].xdd", 2, unit="m/s^2")
            out.append((t, xdd))
            previous = t
        _set(self, "segments", tuple(out))

    @property
    def duration(self) -> float:
        """Total duration: the last segment's end time [s]."""
        return self.segments[-1][0]


def _motion_init(
    obj: object, duration: float | None, motion_duration: float | None, hold: float
) -> None:
    if duration is not None and motion_duration is not None and duration != motion_duration:
        raise InvalidConfig(
            "give either duration or motion_duration, not both", field="duration", value=duration
        )
    value = duration if duration is not None else motion_duration
    if value is None:
        fail("duration", "is required [s]", show_value=False)
    _set(obj, "motion_duration", value)
    _set(obj, "hold", hold)


def _duration(doc: str) -> Any:
    """``motion_duration``: the time of the motion, the file's (and constructor's) ``duration``."""
    return _key(MISSING, "s", doc, _POSITIVE, key="duration", label="duration")


class _ThenHold:
    """A motion of ``motion_duration``, then a ``hold`` (built as ``(..., duration, hold)``).

    The tasks' :attr:`duration` is the total time, as every task's.
    """

    motion_duration: float
    hold: float

    def __post_init__(self) -> None:
        _check(self)

    @property
    def duration(self) -> float:
        """Total duration: the motion plus the hold [s]."""
        return self.motion_duration + self.hold


@dataclass(frozen=True, init=False)
class LinePath(_ThenHold):
    """Straight line from the start position to ``goal`` with minimum-jerk timing, then hold.

    Constructed as ``LinePath(goal, duration, hold=0.0)`` where ``duration`` is the time of the
    motion; it is stored as :attr:`motion_duration`, and the :attr:`duration` property is the
    total time ``motion_duration + hold`` (like every task's ``duration``).
    """

    goal: tuple[float, float] = _key(MISSING, "m", "goal position in the base frame", _vector(n=2))
    motion_duration: float = _duration("time of the motion (minimum-jerk timing)")
    hold: float = _key(0.0, "s", "time the goal is held afterwards", _real(ge=0))
    kind: ClassVar[str] = "line"

    def __init__(
        self,
        goal: tuple[float, float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "goal", goal)
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()


def _check_points(spec: Any, per: str, what: str) -> int:
    """Check a path's ``points`` ([x, y] each, at least one) and its ``per`` entry per point.

    Returns:
        The number of points.
    """
    points = as_list(spec.points)
    if not points:
        fail("points", "must be a non-empty array of [x, y] points [m]", spec.points)
    n = len(points)
    _set(
        spec,
        "points",
        tuple(check_vector(p, f"points[{i}]", 2, unit="m") for i, p in enumerate(points)),
    )
    values = check_vector(getattr(spec, per), per, n, unit="s", what=f"{what}, len(points) = {n}")
    _set(spec, per, values)
    return n


@dataclass(frozen=True)
class WaypointPath:
    """Straight segments from the start position through each point, then hold.

    Each segment has minimum-jerk timing and stops at its point; ``len(durations) ==
    len(points)``.
    """

    points: tuple[tuple[float, float], ...] = _key(
        MISSING, "m", "waypoints: segment `k` ends at `points[k]`", type="array of [x, y]"
    )
    durations: tuple[float, ...] = _key(
        MISSING, "s", "one per segment, minimum-jerk, stopping at each point", _vector(gt=0)
    )
    hold: float = _key(0.0, "s", "time the last point is held", _real(ge=0))
    kind: ClassVar[str] = "waypoints"

    def __post_init__(self) -> None:
        _check_points(self, "durations", "one per segment")
        _check(self)

    @property
    def duration(self) -> float:
        """Total duration: all segments plus hold [s]."""
        return sum(self.durations) + self.hold


@dataclass(frozen=True, init=False)
class JointMotion(_ThenHold):
    """Quintic joint-space motion from the initial ``q`` to ``q_goal``, then hold (model checks).

    Constructed as ``JointMotion(q_goal, duration, hold=0.0)``; ``duration`` is the motion
    time, stored as :attr:`motion_duration`; the :attr:`duration` property is the total time.
    """

    q_goal: tuple[float, ...] = _joints("q_goal_deg", "rad", "goal joint angles")
    motion_duration: float = _duration("time of the quintic motion from `initial.q_deg`")
    hold: float = _key(0.0, "s", "time the goal is held afterwards", _real(ge=0))
    kind: ClassVar[str] = "joint"

    def __init__(
        self,
        q_goal: Sequence[float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "q_goal", q_goal)
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()


def _derived(doc: str) -> Any:
    """The inherited ``q_goal`` of a motion that is not a move to a goal (not in the file)."""
    return _key((), "rad", doc, compare=False, repr_=False, file=False)


@dataclass(frozen=True, init=False)
class SpinUp(JointMotion):  # type: ignore[misc]  # own __init__: field order is free
    """Kane-Ryan-Banerjee spin-up of the joints from rest, then constant rate (model checks).

    Joint ``j`` turns from its initial angle by
    ``W_j / T (t^2 / 2 + (T / (2 pi))^2 (cos(2 pi t / T) - 1))`` for ``t <= T`` and at the
    constant rate ``W_j`` afterwards (``W_j (t - T / 2)``); its acceleration
    ``W_j / T (1 - cos(2 pi t / T))`` is continuous and zero at both ends of the spin-up.

    Constructed as ``SpinUp(rate, duration, hold=0.0)``.  A ``SpinUp`` is a
    :class:`JointMotion` (a prescribed joint motion: only the flexural equations (8) are
    integrated).
    """

    q_goal: tuple[float, ...] = _derived("unused (empty)")
    motion_duration: float = _duration("spin-up time T")
    hold: float = _key(0.0, "s", "time at the constant rate W afterwards", _real(ge=0))
    rate: tuple[float, ...] = _joints(
        "rate_deg_s", "rad/s", "final rates W (**one number: joint 1 only**)", scalar="first"
    )
    kind: ClassVar[str] = "spinup"

    def __init__(
        self,
        rate: Sequence[float],
        duration: float | None = None,
        hold: float = 0.0,
        *,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "rate", rate)
        _set(self, "q_goal", ())
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()


@dataclass(frozen=True, init=False)
class JointTable(JointMotion):  # type: ignore[misc]  # own __init__: field order is free
    """Tabulated joint motion, interpolated with continuous acceleration (model checks).

    The samples ``(times[k], q[k])`` are joined by a natural cubic spline per joint
    (``scipy.interpolate.CubicSpline``, ``bc_type="natural"``: q, q', q'' continuous, q'' = 0
    at both ends); after the last sample the joints go on at the spline's end rate (zero
    acceleration, so q'' stays continuous), for ``hold`` seconds.  A table that ends at rest
    holds its last angles.  ``times[0]`` must be 0 and ``q[0]`` the initial joint angles
    (checked when the task is compiled).

    Constructed as ``JointTable(times, q, hold=0.0)`` or from a Python function with
    :meth:`from_callable` (sampled, then interpolated).  A ``JointTable`` is a
    :class:`JointMotion` (a prescribed joint motion).
    """

    q_goal: tuple[float, ...] = _derived("the last sample")
    motion_duration: float = _key(0.0, "s", "the last sample time", file=False)
    hold: float = _key(0.0, "s", "time after the last sample", _real(ge=0))
    times: tuple[float, ...] = _key(
        MISSING,
        "s",
        "sample times (or `file`) from `0`, increasing, at least 2",
        _vector(),
        shown="-",
    )
    q: tuple[tuple[float, ...], ...] = _key(
        MISSING,
        "rad",
        "joint angles: one row per time, one entry per joint (with `times`)",
        key="q_deg",
        per_joint=True,
        type="array of arrays",
        shown="-",
    )
    kind: ClassVar[str] = "table"

    def __init__(
        self, times: Sequence[float], q: Sequence[Sequence[float]], hold: float = 0.0
    ) -> None:
        _set(self, "times", times)
        _set(self, "q", q)
        _set(self, "hold", hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        _check(self)
        times = self.times
        if len(times) < 2:
            fail("times", "must have at least 2 samples", list(times))
        if times[0] != 0.0:
            fail("times[0]", "must be 0 (the table starts the run)", times[0])
        for k in range(1, len(times)):
            if not times[k] > times[k - 1]:
                fail(f"times[{k}]", f"must be greater than times[{k - 1}] [s]", times[k])
        rows = as_list(self.q)
        if rows is None or len(rows) != len(times):
            fail("q", f"must have one row per sample time ({len(times)} rows)", self.q)
        first = check_vector(rows[0], "q[0]", unit="rad")
        if not first:
            fail("q[0]", "must have at least one entry (one per joint)", [])
        q = tuple(
            check_vector(r, f"q[{k}]", len(first), unit="rad", what="one per joint")
            for k, r in enumerate(rows)
        )
        _set(self, "q", q)
        _set(self, "q_goal", q[-1])
        _set(self, "motion_duration", times[-1])

    @classmethod
    def from_callable(
        cls, fn: Callable[[float], Sequence[float]], duration: float, step: float, hold: float = 0.0
    ) -> JointTable:
        """Sample ``q = fn(t)`` [rad] every ``step`` [s] over ``[0, duration]`` into a table.

        The motion is the table's spline through the samples, not ``fn`` itself: with a step
        well below the shortest period of interest the two differ by O(step^4 q'''').
        """
        step = check_real(step, "step", gt=0, unit="s")
        duration = check_real(duration, "duration", gt=0, unit="s")
        n = max(2, int(math.ceil(duration / step - 1e-9)) + 1)
        times = [duration * k / (n - 1) for k in range(n)]
        return cls(times, [tuple(float(v) for v in fn(t)) for t in times], hold)


@dataclass(frozen=True, init=False)
class ArcPath(_ThenHold):
    """An arc (or a whole circle) about ``center`` from the start position, then hold.

    The radius is the start's distance from ``center``; the end-effector turns by ``angle``
    (positive: counter-clockwise; ``2 pi``: the whole circle) with minimum-jerk timing of the
    angle, so it starts and ends at rest with zero acceleration.

    Constructed as ``ArcPath(center, angle, duration, hold=0.0)``.
    """

    center: tuple[float, float] = _key(MISSING, "m", "centre of the arc", _vector(n=2))
    angle: float = _key(
        MISSING,
        "rad",
        "angle turned about the centre (positive: counter-clockwise; 360 deg: a circle), not 0",
        _real(),
        key="angle_deg",
    )
    motion_duration: float = _duration("time of the motion (minimum-jerk timing of the angle)")
    hold: float = _key(0.0, "s", "time the end point is held", _real(ge=0))
    kind: ClassVar[str] = "arc"

    def __init__(
        self,
        center: Sequence[float],
        angle: float,
        duration: float | None = None,
        hold: float = 0.0,
        motion_duration: float | None = None,
    ) -> None:
        _set(self, "center", center)
        _set(self, "angle", angle)
        _motion_init(self, duration, motion_duration, hold)
        self.__post_init__()

    def __post_init__(self) -> None:
        _check(self)
        if self.angle == 0.0:
            fail("angle_deg", "must not be 0 (the angle turned about the centre) [deg]", 0.0)


@dataclass(frozen=True)
class SplinePath:
    """A smooth path through points at given times, without stopping at them, then hold.

    The end-effector passes ``points[k]`` at ``times[k]`` on a quintic spline from the start
    position that starts and ends at rest with zero acceleration (velocity and acceleration
    continuous in between), then holds the last point.  From a model file, ``file`` names a
    CSV of ``t [s], x [m], y [m]`` rows instead, its first row at ``t = 0`` the start.
    """

    points: tuple[tuple[float, float], ...] = _key(
        MISSING, "m", "the points passed, in order", type="array of [x, y]", shown="-"
    )
    times: tuple[float, ...] = _key(
        MISSING, "s", "when each point is passed, from the start, increasing", _vector(gt=0)
    )
    hold: float = _key(0.0, "s", "time the last point is held", _real(ge=0))
    start: tuple[float, ...] = _key(
        (), "m", "the start position a file gives (checked against the arm's)", file=False
    )
    kind: ClassVar[str] = "spline"

    def __post_init__(self) -> None:
        n = _check_points(self, "times", "one per point")
        _check(self)
        for k in range(1, n):
            if not self.times[k] > self.times[k - 1]:
                fail(f"times[{k}]", f"must be greater than times[{k - 1}] [s]", self.times[k])

    @property
    def motion_duration(self) -> float:
        """When the last point is reached [s]."""
        return self.times[-1]

    @property
    def duration(self) -> float:
        """Total duration: the motion plus the hold [s]."""
        return self.times[-1] + self.hold


#: Any task.
Task: TypeAlias = (
    AccelerationProfile
    | LinePath
    | WaypointPath
    | ArcPath
    | SplinePath
    | JointMotion
    | SpinUp
    | JointTable
)
#: ``kind -> task class``.
TASK_KINDS: Mapping[str, type] = MappingProxyType(
    {
        cls.kind: cls
        for cls in (
            AccelerationProfile,
            LinePath,
            WaypointPath,
            ArcPath,
            SplinePath,
            JointMotion,
            SpinUp,
            JointTable,
        )
    }
)

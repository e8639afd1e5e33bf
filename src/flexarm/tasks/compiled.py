"""Desired motion: end-effector acceleration profiles, straight-line and waypoint paths, joints.

A task is compiled from its spec and the arm's start state into an object with a method
``at(t) -> (x, xd, xdd)`` (end-effector tasks) or ``joint_at(t) -> (q, qd, qdd)`` (joint
motion).  Timing laws are closed form (minimum-jerk quintics), so a task is exact at any t.

A task may carry an input shaper (:mod:`flexarm.shaping`): impulses of amplitudes ``A_k``
(``sum A_k = 1``) at delays ``t_k``, and the command is the convolution
``x_s(t) = sum_k A_k x_d(t - t_k)`` (the same sum for x' and x'', so the three stay
consistent and a rest-to-rest task stays rest-to-rest).  Before its delayed start
(``t - t_k < 0``) the base task is at its start state, extrapolated at the start velocity
(``x0 + xd0 (t - t_k)``, velocity ``xd0``, zero acceleration); the shaped position is offset
by ``xd0 sum_k A_k t_k`` so that it starts at ``x0`` even from a moving start (what is
shaped is the deviation from the coasting motion ``x0 + xd0 t``).  An unshaped task has one
impulse, ``t = [0]``, ``A = [1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from flexarm._jit import njit
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.tasks import specs

#: Task kinds of :class:`TaskArrays`.
ACCELERATION, WAYPOINTS, JOINT_QUINTIC, JOINT_SPINUP, JOINT_TABLE = 0, 1, 2, 3, 4


class TaskArrays(NamedTuple):
    """A compiled task as arrays, for the compiled loop (:func:`task_eval`).

    Attributes:
        kind: :data:`ACCELERATION` (times = segment ends, vecs = accelerations),
            :data:`WAYPOINTS` (times = node times, vecs = points), :data:`JOINT_QUINTIC`
            (x0 = q0, vecs[0] = q_goal, T = duration), :data:`JOINT_SPINUP` (x0 = q0,
            vecs[0] = the final rates W, T = spin-up time) or :data:`JOINT_TABLE` (times =
            the K + 1 knots, vecs[4 k + p] = the coefficient of (t - times[k])^p of the cubic
            on knot interval k, T = the last knot; beyond it the end rate is kept).
        times: (K,) [s].
        vecs: (K, dim).
        x0: start position, (dim,).
        xd0: start velocity, (dim,).
        T: motion duration of a quintic [s].
        sh_t: input-shaper delays, (K,) [s] (``[0.0]``: unshaped).
        sh_a: input-shaper amplitudes, (K,), summing to 1 (``[1.0]``: unshaped).
    """

    kind: int
    times: FloatArray
    vecs: FloatArray
    x0: FloatArray
    xd0: FloatArray
    T: float
    sh_t: FloatArray
    sh_a: FloatArray


@njit(inline="always")
def _base_eval_into(
    ta: TaskArrays, t: float, x: FloatArray, v: FloatArray, acc: FloatArray
) -> None:
    """The unshaped task at time t [s] into ``x, v, acc``; before t = 0 its start state.

    Written as loops over the components (no array expressions, which numba compiles one
    kernel each): the same arithmetic, element by element.
    """
    vecs = ta.vecs
    times = ta.times
    x0 = ta.x0
    xd0 = ta.xd0
    dim = x0.shape[0]
    if t < 0.0:  # before the (delayed) start: the start state, coasting at xd0
        for r in range(dim):
            x[r] = x0[r] + xd0[r] * t
            v[r] = xd0[r]
            acc[r] = 0.0
        return
    if ta.kind == ACCELERATION:
        for r in range(dim):
            x[r] = x0[r]
            v[r] = xd0[r]
            acc[r] = 0.0
        t0 = 0.0
        found = False
        for k in range(times.shape[0]):
            te = times[k]
            hk = min(max(t - t0, 0.0), te - t0)
            for r in range(dim):
                x[r] += v[r] * hk + 0.5 * vecs[k, r] * hk * hk
                v[r] += vecs[k, r] * hk
            if not found and t <= te:
                found = True
                for r in range(dim):
                    acc[r] = vecs[k, r]
            t0 = te
        coast = max(t - t0, 0.0)  # beyond the last segment: coast
        for r in range(dim):
            x[r] += v[r] * coast
        return
    if ta.kind == WAYPOINTS:
        tn = times
        last = tn.shape[0] - 1
        if t >= tn[last]:
            for r in range(dim):
                x[r] = vecs[last, r]
                v[r] = 0.0
                acc[r] = 0.0
            return
        k = 0
        while k < last - 1 and tn[k + 1] <= t:
            k += 1
        T = tn[k + 1] - tn[k]
        s, ds, dds = min_jerk((t - tn[k]) / T)
        cv = ds / T
        ca = dds / T**2
        for r in range(dim):
            d = vecs[k + 1, r] - vecs[k, r]
            x[r] = vecs[k, r] + s * d
            v[r] = cv * d
            acc[r] = ca * d
        return
    if ta.kind == JOINT_SPINUP:
        s, ds, dds = spin_up(t, ta.T)
        for r in range(dim):
            w = vecs[0, r]
            x[r] = x0[r] + s * w
            v[r] = ds * w
            acc[r] = dds * w
        return
    if ta.kind == JOINT_TABLE:
        k, h = _table_interval(times, t)
        if h > times[k + 1] - times[k]:  # beyond the last knot: its rate, no acceleration
            hl = times[k + 1] - times[k]
            for r in range(dim):
                c0 = vecs[4 * k, r]
                c1 = vecs[4 * k + 1, r]
                c2 = vecs[4 * k + 2, r]
                c3 = vecs[4 * k + 3, r]
                vr = c1 + hl * (2.0 * c2 + 3.0 * hl * c3)
                x[r] = c0 + hl * (c1 + hl * (c2 + hl * c3)) + (h - hl) * vr
                v[r] = vr
                acc[r] = 0.0
            return
        for r in range(dim):
            c0 = vecs[4 * k, r]
            c1 = vecs[4 * k + 1, r]
            c2 = vecs[4 * k + 2, r]
            c3 = vecs[4 * k + 3, r]
            x[r] = c0 + h * (c1 + h * (c2 + h * c3))
            v[r] = c1 + h * (2.0 * c2 + 3.0 * h * c3)
            acc[r] = 2.0 * c2 + 6.0 * h * c3
        return
    # joint quintic
    s, ds, dds = min_jerk(t / ta.T)
    cv = ds / ta.T
    ca = dds / ta.T**2
    for r in range(dim):
        d = vecs[0, r] - x0[r]
        x[r] = x0[r] + s * d
        v[r] = cv * d
        acc[r] = ca * d


@njit(inline="always")
def _table_interval(times: FloatArray, t: float) -> tuple[int, float]:
    """The knot interval k holding t (the last one beyond the end) and t - times[k]."""
    last = times.shape[0] - 2
    lo, hi = 0, last
    while lo < hi:  # the largest k <= last with times[k] <= t
        mid = (lo + hi + 1) // 2
        if times[mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo, t - times[lo]


@njit
def task_eval(ta: TaskArrays, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Desired position, velocity and acceleration of a compiled task at time t [s].

    End-effector tasks give x [m], x' [m/s], x'' [m/s^2]; a joint motion q, q', q''.  A shaped
    task gives the shaped command ``sum_k A_k x_d(t - t_k)`` (module docstring).
    """
    sh_t = ta.sh_t
    sh_a = ta.sh_a
    n = sh_t.shape[0]
    dim = ta.x0.shape[0]
    x = np.empty(dim)
    v = np.empty(dim)
    acc = np.empty(dim)
    _base_eval_into(ta, t - sh_t[0], x, v, acc)
    if n == 1 and sh_t[0] == 0.0 and sh_a[0] == 1.0:  # unshaped
        return x, v, acc
    a0 = sh_a[0]
    for r in range(dim):
        x[r] *= a0
        v[r] *= a0
        acc[r] *= a0
    lag = a0 * sh_t[0]
    xk = np.empty(dim)
    vk = np.empty(dim)
    acck = np.empty(dim)
    for k in range(1, n):
        ak = sh_a[k]
        _base_eval_into(ta, t - sh_t[k], xk, vk, acck)
        for r in range(dim):
            x[r] += ak * xk[r]
            v[r] += ak * vk[r]
            acc[r] += ak * acck[r]
        lag += ak * sh_t[k]
    xd0 = ta.xd0
    for r in range(dim):  # start at x0 from a moving start (module docstring)
        x[r] += xd0[r] * lag
    return x, v, acc


@njit
def first_unreachable(inner: float, reach: float, task: TaskArrays, times: FloatArray) -> int:
    """Index of the first time whose desired point leaves the annulus [inner, reach] [m], or -1.

    The reachability check of a run (:func:`flexarm.runner.check_reachable`).
    """
    for k in range(times.shape[0]):
        x = task_eval(task, times[k])[0]
        r = math.hypot(x[0], x[1])
        if r > reach * (1 - 1e-9) or r < inner * (1 + 1e-9):
            return k
    return -1


@njit(inline="always")
def _base_acc_add(ta: TaskArrays, t: float, a: float, out: FloatArray) -> None:
    """Add ``a`` times the unshaped task's acceleration at time t [s] to ``out``."""
    if t < 0.0:  # before the (delayed) start: at rest relative to the start state
        return
    vecs = ta.vecs
    times = ta.times
    dim = out.shape[0]
    if ta.kind == ACCELERATION:
        for k in range(times.shape[0]):
            if t <= times[k]:
                for r in range(dim):
                    out[r] += a * vecs[k, r]
                return
        return
    if ta.kind == WAYPOINTS:
        last = times.shape[0] - 1
        if t >= times[last]:
            return
        k = 0
        while k < last - 1 and times[k + 1] <= t:
            k += 1
        T = times[k + 1] - times[k]
        dds = min_jerk((t - times[k]) / T)[2]
        for r in range(dim):
            out[r] += a * (dds / T**2 * (vecs[k + 1, r] - vecs[k, r]))
        return
    if ta.kind == JOINT_SPINUP:
        dds = spin_up(t, ta.T)[2]
        for r in range(dim):
            out[r] += a * dds * vecs[0, r]
        return
    if ta.kind == JOINT_TABLE:
        k, h = _table_interval(times, t)
        if h > times[k + 1] - times[k]:
            return
        for r in range(dim):
            out[r] += a * (2.0 * vecs[4 * k + 2, r] + 6.0 * h * vecs[4 * k + 3, r])
        return
    dds = min_jerk(t / ta.T)[2]
    for r in range(dim):
        out[r] += a * (dds / ta.T**2 * (vecs[0, r] - ta.x0[r]))


@njit(inline="always")
def task_acc_into(ta: TaskArrays, t: float, out: FloatArray) -> None:
    """The desired acceleration of a compiled task at time t into ``out`` (no allocation).

    The same values as the third output of :func:`task_eval` (the shaped sum for a shaped
    task; one impulse of amplitude 1 for an unshaped one).
    """
    sh_t = ta.sh_t
    sh_a = ta.sh_a
    for r in range(out.shape[0]):
        out[r] = 0.0
    for k in range(sh_t.shape[0]):
        _base_acc_add(ta, t - sh_t[k], sh_a[k], out)


@njit(inline="always")
def min_jerk(tau: float) -> tuple[float, float, float]:
    """Minimum-jerk timing law s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and its derivatives.

    Args:
        tau: normalised time, clipped to [0, 1].

    Returns:
        ``(s, ds/dtau, d2s/dtau2)``.
    """
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@njit(inline="always")
def spin_up(t: float, T: float) -> tuple[float, float, float]:
    """Kane-Ryan-Banerjee spin-up law per unit final rate, and its derivatives.

    ``s(t) = (t^2 / 2 + (T / (2 pi))^2 (cos(2 pi t / T) - 1)) / T`` for ``0 <= t <= T``,
    ``t - T / 2`` afterwards; ``s' = (t - sin(2 pi t / T) T / (2 pi)) / T`` then 1;
    ``s'' = (1 - cos(2 pi t / T)) / T`` then 0 (continuous, zero at 0 and T).

    Args:
        t: time [s], ``>= 0``.
        T: spin-up time [s].

    Returns:
        ``(s [s], s' [1], s'' [1/s])``: multiply by the final rate W [rad/s].
    """
    if t >= T:
        return t - 0.5 * T, 1.0, 0.0
    a = 2.0 * math.pi / T
    return (
        (0.5 * t * t + (math.cos(a * t) - 1.0) / (a * a)) / T,
        (t - math.sin(a * t) / a) / T,
        (1.0 - math.cos(a * t)) / T,
    )


def _shaper_arrays(
    delays: tuple[float, ...], amplitudes: tuple[float, ...]
) -> tuple[FloatArray, FloatArray]:
    """The fields ``sh_t, sh_a`` of :class:`TaskArrays`."""
    return np.array(delays, dtype=float), np.array(amplitudes, dtype=float)


def _task_arrays(
    kind: int,
    times: FloatArray,
    data: FloatArray,
    start: FloatArray,
    rate: FloatArray,
    end: float,
    shaper: tuple[tuple[float, ...], tuple[float, ...]],
) -> TaskArrays:
    """A :class:`TaskArrays` of contiguous float arrays (every compiled task's ``arrays``)."""

    def c(a: FloatArray) -> FloatArray:
        return np.ascontiguousarray(a, dtype=float)

    return TaskArrays(
        kind, c(times), c(data), c(start), c(rate), float(end), *_shaper_arrays(*shaper)
    )


@dataclass(frozen=True, kw_only=True)
class EndEffectorTask:
    """Base of the compiled end-effector tasks; ``motion_end`` is when commanded motion stops.

    ``shaper_delays`` [s] and ``shaper_amplitudes`` are the input shaper the command is
    convolved with (module docstring; :func:`flexarm.shaping.shape`); by default none.  A
    shaped task's ``motion_end`` and ``duration`` include the last delay.
    """

    x0: FloatArray
    xd0: FloatArray
    motion_end: float
    duration: float
    shaper_delays: tuple[float, ...] = (0.0,)
    shaper_amplitudes: tuple[float, ...] = (1.0,)

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        raise NotImplementedError

    def at(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Desired position [m], velocity [m/s] and acceleration [m/s^2] at time t [s]."""
        return task_eval(self.arrays, float(t))


@dataclass(frozen=True, kw_only=True)
class CompiledAcceleration(EndEffectorTask):
    """Piecewise-constant end-effector acceleration from a start state (the paper's task).

    Segment k applies ``xdd_k`` for ``t_{k-1} < t <= t_k``; after the last segment the
    acceleration is zero and the velocity is held.
    """

    t_ends: FloatArray
    xdds: FloatArray

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        xdds = np.asarray(self.xdds, dtype=float).reshape(-1, 2)
        shaper = (self.shaper_delays, self.shaper_amplitudes)
        return _task_arrays(ACCELERATION, self.t_ends, xdds, self.x0, self.xd0, 1.0, shaper)

    def accel_at(self, t: float) -> FloatArray:
        """Commanded acceleration at time t [m/s^2] (right-continuous at segment ends)."""
        return self.at(t)[2]


@dataclass(frozen=True, kw_only=True)
class CompiledWaypoints(EndEffectorTask):
    """Rest-to-rest straight segments through waypoints, each with a minimum-jerk timing law."""

    points: FloatArray
    t_nodes: FloatArray

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        shaper = (self.shaper_delays, self.shaper_amplitudes)
        return _task_arrays(WAYPOINTS, self.t_nodes, self.points, self.x0, self.xd0, 1.0, shaper)


@dataclass(frozen=True)
class CompiledJointMotion:
    """Quintic (minimum-jerk) joint motion from q0 to q_goal over T, then hold."""

    q0: FloatArray
    q_goal: FloatArray
    T: float
    motion_end: float
    duration: float
    shaper_delays: tuple[float, ...] = (0.0,)
    shaper_amplitudes: tuple[float, ...] = (1.0,)

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        goal = np.asarray(self.q_goal, dtype=float).reshape(1, -1)
        return self._joint_arrays(JOINT_QUINTIC, np.zeros(1), goal)

    def _joint_arrays(self, kind: int, times: FloatArray, data: FloatArray) -> TaskArrays:
        """The arrays of a joint task from q0 at rest (the joint kinds share all but these)."""
        q0 = np.asarray(self.q0, dtype=float)
        shaper = (self.shaper_delays, self.shaper_amplitudes)
        return _task_arrays(kind, times, data, q0, np.zeros_like(q0), self.T, shaper)

    def joint_at(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Joint positions [rad], rates [rad/s], accelerations [rad/s^2] at time t [s]."""
        return task_eval(self.arrays, float(t))


@dataclass(frozen=True)
class CompiledSpinUp(CompiledJointMotion):
    """KRB spin-up from q0 to the final rates ``rate`` over ``T``, then constant rate.

    A :class:`CompiledJointMotion` (the runner integrates eq. (8) only); ``q_goal`` is where
    the spin-up ends, ``q0 + rate T / 2``.
    """

    rate: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        rate = np.asarray(self.rate, dtype=float).reshape(1, -1)
        return self._joint_arrays(JOINT_SPINUP, np.zeros(1), rate)


@dataclass(frozen=True)
class CompiledJointTable(CompiledJointMotion):
    """Tabulated joint motion as a piecewise cubic (a natural spline through the samples).

    ``knots`` (K + 1,) [s]; ``coeffs`` (4 K, n): row ``4 k + p`` is the coefficient of
    ``(t - knots[k])^p`` on interval k.  ``T`` is the last knot.
    """

    knots: FloatArray = field(default_factory=lambda: np.zeros(0))
    coeffs: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        return self._joint_arrays(JOINT_TABLE, self.knots, self.coeffs)


def table_coefficients(times: FloatArray, q: FloatArray) -> FloatArray:
    """The (4 K, n) power-basis coefficients of the natural cubic spline through (times, q)."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(np.asarray(times, float), np.asarray(q, float), bc_type="natural")
    c = np.asarray(spline.c)  # (4, K, n), highest power first
    K, n = c.shape[1], c.shape[2]
    out = np.empty((4 * K, n))
    for p in range(4):
        out[p::4] = c[3 - p]
    return out


@dataclass(frozen=True, kw_only=True)
class CompiledPath(EndEffectorTask):
    """An end-effector path as a piecewise cubic in time (an arc, a spline through points).

    The path is sampled densely (:data:`PATH_STEP`) from its exact form and joined by a
    natural cubic spline (continuous acceleration, as the kernel's ``JOINT_TABLE`` kind reads
    it for any dimension); a last interval of zero rate holds the end point.
    """

    knots: FloatArray
    coeffs: FloatArray

    @property
    def arrays(self) -> TaskArrays:
        """The task as arrays for the compiled loop."""
        shaper = (self.shaper_delays, self.shaper_amplitudes)
        end = float(self.knots[-1])
        return _task_arrays(JOINT_TABLE, self.knots, self.coeffs, self.x0, self.xd0, end, shaper)


#: The sample step of a path task's exact form [s] (at most; 2000 samples at least).
PATH_STEP = 1e-3


def path_table(times: FloatArray, x: FloatArray, hold: float) -> tuple[FloatArray, FloatArray]:
    """Knots and coefficients of the natural cubic through ``(times, x)``, then a held end."""
    coeffs = table_coefficients(times, x)
    knots = np.append(times, times[-1] + max(hold, 1.0))
    held = np.zeros((4, x.shape[1]))
    held[0] = x[-1]
    return knots, np.vstack((coeffs, held))


def path_times(T: float, nodes: FloatArray | None = None) -> FloatArray:
    """The sample times of a path's exact form over ``[0, T]`` (:data:`PATH_STEP`), nodes added."""
    n = max(2000, int(math.ceil(T / PATH_STEP)))
    grid = np.linspace(0.0, T, n + 1)
    return grid if nodes is None else np.unique(np.concatenate((grid, nodes)))


def compile_path(
    spec: specs.ArcPath | specs.SplinePath, x0: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The knots and coefficients of an arc or a spline path from ``x0`` (see CompiledPath)."""
    if isinstance(spec, specs.ArcPath):
        c = np.asarray(spec.center, dtype=float)
        r = float(np.hypot(*(x0 - c)))
        if r < 1e-9:
            raise InvalidConfig(
                "task.center is the start position: an arc about it has no radius",
                "task.center",
                list(spec.center),
            )
        T = spec.motion_duration
        ts = path_times(T)
        s = np.array([min_jerk(u)[0] for u in ts / T])
        theta = math.atan2(x0[1] - c[1], x0[0] - c[0]) + spec.angle * s
        x = c + r * np.column_stack((np.cos(theta), np.sin(theta)))
        x[0] = x0
        return path_table(ts, x, spec.hold)
    if spec.start and float(np.hypot(*(np.asarray(spec.start) - x0))) > 1e-6:
        raise InvalidConfig(
            f"task.file: its first row {list(spec.start)} m must be the start position "
            f"{np.round(x0, 6).tolist()} m (initial.q_deg's end-effector)",
            "task.file",
            list(spec.start),
        )
    return spline_path(x0, spec.points, spec.times, spec.hold)


def spline_path(
    x0: FloatArray, points: Any, times: Any, hold: float
) -> tuple[FloatArray, FloatArray]:
    """Knots and coefficients of the quintic from ``x0`` through ``points`` at ``times``.

    The quintic starts and ends at rest with zero acceleration (:class:`SplinePath`), in as
    many coordinates as the points have; sampled and tabled as :func:`path_table`.
    """
    from scipy.interpolate import make_interp_spline

    nodes = np.concatenate(([0.0], np.asarray(times, dtype=float)))
    pts = np.vstack((x0, np.asarray(points, dtype=float)))
    rest = [(1, np.zeros(pts.shape[1])), (2, np.zeros(pts.shape[1]))]
    quintic = make_interp_spline(nodes, pts, k=5, bc_type=(rest, rest))
    ts = path_times(float(nodes[-1]), nodes)
    x = np.asarray(quintic(ts))
    return path_table(ts, x, hold)


Task = CompiledAcceleration | CompiledWaypoints | CompiledPath | CompiledJointMotion


def _check_at_rest(kind: str, xd0: FloatArray, why: str) -> None:
    """Raise InvalidConfig naming ``initial.qd_deg_s`` if a path task does not start at rest."""
    if np.linalg.norm(xd0) > 1e-12:
        raise InvalidConfig(
            f"initial.qd_deg_s must be zero for a {kind} task ({why}), "
            f"got an end-effector speed of {np.linalg.norm(xd0):.3g} m/s",
            "initial.qd_deg_s",
            xd0.tolist(),
        )


def compile_task(
    spec: specs.Task,
    x0: FloatArray,
    xd0: FloatArray,
    q0: FloatArray,
) -> Task:
    """Compile a task description against the arm's start state.

    Args:
        spec: the task description.
        x0: start end-effector position, (2,) [m].
        xd0: start end-effector velocity, (2,) [m/s].
        q0: start joint configuration, (n,) [rad].

    Returns:
        The compiled task.

    Raises:
        InvalidConfig: for a path task that does not start at rest, or a joint goal of the wrong
            size.
    """
    x0 = np.asarray(x0, dtype=float)
    xd0 = np.asarray(xd0, dtype=float)

    def start(motion_end: float) -> dict[str, Any]:
        """The fields every end-effector task shares."""
        return {"x0": x0, "xd0": xd0, "motion_end": motion_end, "duration": spec.duration}

    if isinstance(spec, specs.AccelerationProfile):
        t_ends = np.array([s[0] for s in spec.segments], dtype=float)
        xdds = np.array([s[1] for s in spec.segments], dtype=float)
        return CompiledAcceleration(**start(float(t_ends[-1])), t_ends=t_ends, xdds=xdds)
    if isinstance(spec, specs.LinePath | specs.WaypointPath):
        _check_at_rest(spec.kind, xd0, "rest-to-rest")
        if isinstance(spec, specs.LinePath):
            pts = np.vstack((x0, np.asarray(spec.goal, dtype=float)))
            durs = np.array([spec.motion_duration])
        else:
            pts = np.vstack((x0, np.asarray(spec.points, dtype=float)))
            durs = np.asarray(spec.durations, dtype=float)
        t_nodes = np.concatenate(([0.0], np.cumsum(durs)))
        return CompiledWaypoints(**start(float(t_nodes[-1])), points=pts, t_nodes=t_nodes)
    if isinstance(spec, specs.ArcPath | specs.SplinePath):
        _check_at_rest(spec.kind, xd0, "it starts at rest")
        knots, coeffs = compile_path(spec, x0)
        return CompiledPath(**start(float(spec.motion_duration)), knots=knots, coeffs=coeffs)
    if isinstance(spec, specs.SpinUp):
        rate = np.asarray(spec.rate, dtype=float)
        if rate.shape != np.shape(q0):
            raise InvalidConfig(
                f"task.rate_deg_s must have {len(q0)} entries, got {rate.size}",
                "task.rate_deg_s",
                rate.tolist(),
            )
        T = spec.motion_duration
        q0a = np.asarray(q0, float)
        return CompiledSpinUp(q0a, q0a + 0.5 * T * rate, T, T, spec.duration, rate=rate)
    if isinstance(spec, specs.JointTable):
        tq = np.asarray(spec.q, dtype=float)
        if tq.shape[1:] != np.shape(q0):
            raise InvalidConfig(
                f"task.q_deg rows must have {len(q0)} entries, got {tq.shape[1]}",
                "task.q_deg",
                np.degrees(tq[0]).tolist(),
            )
        if np.max(np.abs(tq[0] - np.asarray(q0, float))) > 1e-9:
            raise InvalidConfig(
                "task.q_deg[0] must equal initial.q_deg (the table starts at the initial "
                f"pose), got {np.degrees(tq[0]).round(6).tolist()} deg against "
                f"{np.degrees(q0).round(6).tolist()} deg",
                "task.q_deg[0]",
                np.degrees(tq[0]).tolist(),
            )
        knots = np.asarray(spec.times, dtype=float)
        T = float(knots[-1])
        return CompiledJointTable(
            tq[0].copy(),
            tq[-1].copy(),
            T,
            T,
            spec.duration,
            knots=knots,
            coeffs=table_coefficients(knots, tq),
        )
    if isinstance(spec, specs.JointMotion):
        qg = np.asarray(spec.q_goal, dtype=float)
        if qg.shape != np.shape(q0):
            raise InvalidConfig(
                f"task.q_goal_deg must have {len(q0)} entries, got {qg.size}",
                "task.q_goal_deg",
                qg.tolist(),
            )
        T = spec.motion_duration
        return CompiledJointMotion(np.asarray(q0, float), qg, T, T, spec.duration)
    raise InvalidConfig(f"unknown task {spec!r}", "task", spec)  # pragma: no cover

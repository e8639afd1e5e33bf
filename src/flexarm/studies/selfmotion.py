"""The self-motion manifold of a fixed end-effector position, and the vibration task on it.

For a fixed nominal tip ``x0 = xi(q0)`` (eq. (1)), the joint configurations that reach it form
the self-motion manifold ``{q : xi(q) = x0}``, of dimension ``n_R - 2`` for a planar position
task.  Along it this module evaluates, at zero deflection:

* the manipulability ``sqrt(det(J J^T))`` [m^2] and the smallest singular value
  ``sigma_min(J)`` [m/rad] of the rigid Jacobian of eq. (2);
* the locked-arm natural frequencies [Hz]: the eigenvalues of ``(K, M_ff(q))``, the flexural
  block of the mass matrix with the joints locked (:func:`flexarm.modal.modes`);
* the coupling of the self-motion to the modes, ``P^T G Z`` with ``G = M_s[f, q]`` the
  flexural-rigid block of eq. (6), ``P`` the mass-normalised modes (``P^T M_ff P = I``) and
  ``Z`` an orthonormal basis of the null space of ``J`` [kg^0.5 m].  Per mode ``k`` the map
  keeps the norm of row ``k`` of ``P^T G Z``, i.e. ``|(P^T G n)_k|`` with one redundant joint.

The vibration task of eq. (21), ``A eps1 = b`` with ``A = P^T G N`` (``N = I - J^+ J = Z Z^T``),
can only be solved well where the self-motion still moves the modes: where the coupling
collapses, ``A^+`` blows up (the Case 2 joint-speed spike of the paper, docs/method.md).  The
*coupling index* measures that:

the ``min(n_R - 2, n_F)``-th singular value of ``P^T G Z`` (the nonzero singular values of
``A = P^T G N`` are those of ``P^T G Z``): ``|P^T G n|`` with one redundant joint.  It is
:func:`flexarm.modal.coupling_index`, the same quantity a run's ``coupling`` output holds.

A sample is *ill-conditioned* where the coupling index falls below ``fraction`` (default 0.1)
of its median over the manifold.

Sampling:

* ``n_R = 3`` (:func:`trace_curve`): the manifold is a curve.  It is traced from ``q0`` by
  integrating ``dq/ds = n(q)`` (midpoint rule), ``n`` the unit null vector
  ``J[0] x J[1] / |J[0] x J[1]|`` (continuous wherever ``J`` has full rank), each step followed
  by a Newton correction ``q <- q + J^+ (x0 - xi(q))`` back onto the manifold.  It stops when
  the curve closes on itself (modulo 2 pi per joint), at a kinematic singularity, at a joint
  limit or at the maximum arc length; an open curve is traced in both directions.  The fine
  polyline is then resampled at ``points`` equal steps of arc length, each sample corrected
  onto the manifold again.  The joint angles are kept continuous (unwrapped) along the curve.
  The curve is parametrised by ``q1`` when ``q1`` is strictly monotone along it, otherwise
  (the usual case: a closed loop turns back in ``q1``) by the joint-space arc length
  ``s = int |dq|`` from ``q0`` [rad], positive in the direction of ``n``; a closed loop of
  length ``L`` is sampled over ``s`` in ``[-L/2, L/2]`` (both ends are the same point).
* ``n_R >= 4`` (:func:`sample_grid`): ``q1`` and ``q2`` are swept on a ``points x points`` grid
  over one period centred on ``q0``; the other joints are solved by damped least squares for
  the fixed tip, starting from the solution of an already solved neighbour (a flood fill from
  ``q0``), so that the grid follows one continuous sheet of the manifold.  Where no solution is
  found (the rest of the chain cannot reach ``x0``) the sample is NaN.  With ``n_R >= 5`` the
  remaining joints are themselves redundant; continuation picks the solution closest to the
  neighbour's.

SI units throughout (angles in rad, lengths in m, frequencies in Hz); degrees appear only in
:func:`flexarm.plotting.plot_self_motion_map` and the ``flexarm map`` command.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from flexarm._linalg import singular_values_2xn
from flexarm._types import BoolArray, FloatArray
from flexarm.dynamics import dynamics
from flexarm.exceptions import InvalidConfig
from flexarm.kinematics import forward, jacobian
from flexarm.modal import coupling_index, modes
from flexarm.model import ArmModel, BuiltArm

__all__ = [
    "Curve",
    "Grid",
    "SelfMotionMap",
    "project",
    "sample_grid",
    "self_motion_map",
    "trace_curve",
]

#: Default fraction of the median coupling index below which a sample is ill-conditioned.
FRACTION = 0.1
#: Default number of samples along a curve (n_R = 3).
CURVE_POINTS = 361
#: Default number of samples per grid axis (n_R >= 4).
GRID_POINTS = 41
#: Tolerance of the fixed tip: every sample satisfies |xi(q) - x0| <= this [m].
TIP_TOL = 1e-10
#: sigma_min(J) below which J is treated as singular (the null vector is undefined) [m/rad].
SINGULAR_TOL = 1e-9


class Curve(NamedTuple):
    """A traced self-motion curve (one redundant joint).

    Attributes:
        q: the fine polyline of joint angles, continuous (unwrapped), (K, n_R) [rad].
        s: joint-space arc length of each point from ``q0`` (negative on the backward
            branch), (K,) [rad].
        closed: the curve closed on itself: its last point is one step before ``q0``
            (modulo 2 pi per joint), and ``q[-1] + gap`` returns there.
        length: total arc length [rad] (for a closed curve, including the closing gap).
        start: index of ``q0`` in ``q``.
        ends: why tracing stopped, backward then forward (``"closed"``, ``"singular"``,
            ``"joint limit"``, ``"max arc length"``); ``("closed", "closed")`` for a loop.
    """

    q: FloatArray
    s: FloatArray
    closed: bool
    length: float
    start: int
    ends: tuple[str, str]


class Grid(NamedTuple):
    """Self-motion samples on a (q1, q2) grid (two or more redundant joints).

    Attributes:
        q1: the q1 axis, (P1,) [rad].
        q2: the q2 axis, (P2,) [rad].
        q: the joint angles at each node, (P1, P2, n_R) [rad]; NaN where no solution was found.
    """

    q1: FloatArray
    q2: FloatArray
    q: FloatArray


@dataclass(frozen=True)
class SelfMotionMap:
    """The self-motion manifold of one fixed tip and the vibration task's conditioning on it.

    ``S`` below is the sample shape: ``(P,)`` for a curve, ``(P1, P2)`` for a grid.

    Attributes:
        kind: ``"curve"`` (n_R = 3) or ``"grid"`` (n_R >= 4).
        arm_name: the arm's name.
        x0: the fixed nominal end-effector position, (2,) [m].
        q0: the configuration it was sampled from, (n_R,) [rad].
        parameter_name: what :attr:`parameter` is: ``"q1"`` (monotone along the curve) or
            ``"s"`` (joint-space arc length from ``q0``) for a curve; ``"q1"`` for a grid.
        parameter: the curve parameter, (P,) [rad]; for a grid the q1 axis, (P1,) [rad].
        parameter2: for a grid the q2 axis, (P2,) [rad]; None for a curve.
        arc_length: joint-space arc length from ``q0``, (P,) [rad]; None for a grid.
        q: joint angles of the samples, S + (n_R,) [rad]; continuous along a curve; NaN where
            a grid node has no solution.
        null: the unit null vector n of J at each curve sample (the direction of increasing
            arc length), (P, n_R); None for a grid.
        manipulability: sqrt(det(J J^T)), S [m^2].
        sigma_min: smallest singular value of J, S [m/rad].
        frequencies: locked-arm natural frequencies, ascending, S + (n_F,) [Hz].
        coupling: per mode, the norm of its row of ``P^T G Z`` (``|(P^T G n)_k|`` on a curve),
            S + (n_F,) [kg^0.5 m].
        coupling_index: the coupling measure the ill-conditioning is judged on (module
            docstring), S [kg^0.5 m]; NaN without flexible links.
        threshold: ``fraction`` times the median coupling index [kg^0.5 m] (NaN if undefined).
        fraction: the fraction of the median used.
        ill_conditioned: samples whose coupling index is below :attr:`threshold`, S (bool).
        closed: a curve that closes on itself (False for a grid).
        coupling_defined: False for an arm without flexible links (coupling, frequencies and
            the ill-conditioning are then empty / NaN / False).
        notes: remarks for the user (e.g. why the coupling is not defined).
    """

    kind: Literal["curve", "grid"]
    arm_name: str
    x0: FloatArray
    q0: FloatArray
    parameter_name: str
    parameter: FloatArray
    parameter2: FloatArray | None
    arc_length: FloatArray | None
    q: FloatArray
    null: FloatArray | None
    manipulability: FloatArray
    sigma_min: FloatArray
    frequencies: FloatArray
    coupling: FloatArray
    coupling_index: FloatArray
    threshold: float
    fraction: float
    ill_conditioned: BoolArray
    closed: bool
    coupling_defined: bool
    notes: tuple[str, ...] = ()

    @property
    def n_q(self) -> int:
        """Number of joints n_R."""
        return int(self.q0.shape[0])

    @property
    def n_modes(self) -> int:
        """Number of locked-arm modes n_F."""
        return int(self.frequencies.shape[-1])

    @property
    def valid(self) -> BoolArray:
        """Samples with a solution (all of a curve; the solved nodes of a grid), S (bool)."""
        return np.asarray(np.all(np.isfinite(self.q), axis=-1))

    def ill_conditioned_ranges(self) -> list[tuple[float, float]]:
        """Contiguous ill-conditioned stretches of a curve as ``(lo, hi)`` of :attr:`parameter`.

        For a grid: the stretches of the q1 axis with at least one ill-conditioned node.
        A closed curve's stretch that wraps through its ends is returned as two pieces.

        Returns:
            ``[(lo, hi), ...]`` [rad], in increasing order along the samples.
        """
        mask = self.ill_conditioned
        if self.kind == "grid":
            mask = np.any(mask, axis=1)
        p = self.parameter
        out: list[tuple[float, float]] = []
        i, n = 0, mask.shape[0]
        while i < n:
            if mask[i]:
                j = i
                while j + 1 < n and mask[j + 1]:
                    j += 1
                out.append((float(p[i]), float(p[j])))
                i = j + 1
            else:
                i += 1
        return out

    def project(self, q: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Joint configurations onto this map (:func:`project`): ``(coordinates, distances)``."""
        return project(self, q)

    def columns(self) -> dict[str, FloatArray]:
        """The sampled arrays as flat columns with units in their names (for CSV).

        One row per sample (grid nodes in row-major order, q1 slowest): ``s_rad`` (curves),
        ``q<j>_rad``, ``manipulability_m2``, ``sigma_min_m_rad``, ``f<k>_Hz``,
        ``coupling<k>_kg05_m``, ``coupling_index_kg05_m``, ``ill_conditioned`` (0 / 1).
        """
        cols: dict[str, FloatArray] = {}
        shape = self.manipulability.shape
        if self.arc_length is not None:
            cols["s_rad"] = self.arc_length
        for j in range(self.n_q):
            cols[f"q{j + 1}_rad"] = self.q[..., j].reshape(-1)
        cols["manipulability_m2"] = self.manipulability.reshape(-1)
        cols["sigma_min_m_rad"] = self.sigma_min.reshape(-1)
        for k in range(self.n_modes):
            cols[f"f{k + 1}_Hz"] = self.frequencies[..., k].reshape(-1)
        for k in range(self.n_modes):
            cols[f"coupling{k + 1}_kg05_m"] = self.coupling[..., k].reshape(-1)
        cols["coupling_index_kg05_m"] = self.coupling_index.reshape(-1)
        cols["ill_conditioned"] = self.ill_conditioned.reshape(-1).astype(float)
        assert all(c.shape == (math.prod(shape),) for c in cols.values())
        return cols


# --------------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------------
def _wrap(a: FloatArray) -> FloatArray:
    """Angles wrapped into [-pi, pi)."""
    return np.asarray((np.asarray(a) + math.pi) % (2.0 * math.pi) - math.pi)


def _check_q0(built: BuiltArm, q0: FloatArray) -> tuple[ArmModel, FloatArray]:
    if not isinstance(built, BuiltArm):
        raise InvalidConfig(
            f"the self-motion map needs a BuiltArm (flexarm.build), got {type(built).__name__}",
            "built",
            type(built).__name__,
        )
    model = built.model
    n = model.n_q
    if n < 3:
        raise InvalidConfig(
            f"map needs at least one redundant joint: the arm {built.spec.name!r} has {n} "
            f"joint{'s' if n != 1 else ''} for a 2-D position task (n_R >= 3 needed)",
            "arm.links",
            n,
        )
    q = np.asarray(q0, dtype=float)
    if q.shape != (n,) or not np.all(np.isfinite(q)):
        raise InvalidConfig(
            f"q0 must have {n} finite joint angles [rad], got {np.asarray(q0).tolist()}",
            "initial.q",
            np.asarray(q0).tolist(),
        )
    return model, q


def _null3(model: ArmModel, q: FloatArray) -> tuple[FloatArray, float]:
    """Unit null vector J[0] x J[1] / |.| of a 2 x 3 Jacobian and sigma_min(J)."""
    J = jacobian(model, q)
    c = np.cross(J[0], J[1])
    nc = float(np.linalg.norm(c))
    smin = float(np.linalg.svd(J, compute_uv=False)[-1])
    if nc == 0.0:
        return np.zeros(3), smin
    return c / nc, smin


def _newton(
    model: ArmModel, q: FloatArray, x0: FloatArray, tol: float = 1e-13, max_iter: int = 30
) -> tuple[FloatArray, float]:
    """Minimum-norm Newton correction of ``q`` onto xi(q) = x0; returns (q, |residual|)."""
    q = np.array(q, dtype=float)
    err = math.inf
    for _ in range(max_iter):
        e = x0 - forward(model, q)
        err = float(np.linalg.norm(e))
        if err <= tol:
            break
        J = jacobian(model, q)
        q += np.linalg.lstsq(J, e, rcond=None)[0]
    return q, err


def _outside(q: FloatArray, q_min: FloatArray | None, q_max: FloatArray | None) -> bool:
    if q_min is not None and np.any(q < q_min):
        return True
    return bool(q_max is not None and np.any(q > q_max))


# --------------------------------------------------------------------------------------------
# sampling
# --------------------------------------------------------------------------------------------
def trace_curve(
    built: BuiltArm,
    q0: FloatArray,
    *,
    step: float = math.radians(0.5),
    max_arc: float = 40.0 * math.pi,
    q_min: FloatArray | None = None,
    q_max: FloatArray | None = None,
) -> Curve:
    """Trace the self-motion curve through ``q0`` of an arm with one redundant joint (n_R = 3).

    Integrates ``dq/ds = n(q)`` with the midpoint rule and a Newton correction onto
    ``xi(q) = xi(q0)`` after every step (module docstring).

    Args:
        built: the arm (three joints).
        q0: the start configuration, (3,) [rad]; the fixed tip is ``xi(q0)``.
        step: arc-length step in joint space [rad].
        max_arc: longest arc traced in each direction [rad].
        q_min: lower joint limits, (3,) [rad] (None: unlimited); tracing stops before them.
        q_max: upper joint limits, (3,) [rad] (None: unlimited).

    Returns:
        The :class:`Curve`.

    Raises:
        InvalidConfig: not three joints, a bad ``q0``, ``step`` or ``max_arc``, ``q0`` at a
            kinematic singularity or outside the joint limits.
    """
    model, q0 = _check_q0(built, q0)
    if model.n_q != 3:
        raise InvalidConfig(
            f"trace_curve needs exactly one redundant joint (3 joints), got {model.n_q}; "
            "use sample_grid",
            "arm.links",
            model.n_q,
        )
    if not (math.isfinite(step) and step > 0):
        raise InvalidConfig(f"step must be > 0 [rad], got {step}", "step", step)
    if not (math.isfinite(max_arc) and max_arc > step):
        raise InvalidConfig(f"max_arc must exceed step [rad], got {max_arc}", "max_arc", max_arc)
    lo = None if q_min is None else np.asarray(q_min, dtype=float)
    hi = None if q_max is None else np.asarray(q_max, dtype=float)
    if _outside(q0, lo, hi):
        raise InvalidConfig("q0 is outside the joint limits", "initial.q", q0.tolist())
    x0 = forward(model, q0)
    _, smin0 = _null3(model, q0)
    if smin0 < SINGULAR_TOL:
        raise InvalidConfig(
            f"q0 is a kinematic singularity (sigma_min(J) = {smin0:.3g} m/rad): the "
            "self-motion direction is undefined there",
            "initial.q",
            q0.tolist(),
        )
    n_max = int(math.ceil(max_arc / step))

    def march(sign: float) -> tuple[list[FloatArray], list[float], str]:
        pts, arcs = [q0.copy()], [0.0]
        q = q0.copy()
        s = 0.0
        for _ in range(n_max):
            n1, _s1 = _null3(model, q)
            nm, sm = _null3(model, q + 0.5 * sign * step * n1)
            if sm < SINGULAR_TOL or not np.any(nm):
                return pts, arcs, "singular"
            qn, err = _newton(model, q + sign * step * nm, x0)
            if err > TIP_TOL or _null3(model, qn)[1] < SINGULAR_TOL:
                return pts, arcs, "singular"
            if _outside(qn, lo, hi):
                return pts, arcs, "joint limit"
            s += sign * float(np.linalg.norm(qn - q))
            q = qn
            gap = float(np.linalg.norm(_wrap(q0 - q)))
            if abs(s) > 3.0 * step and gap < 0.75 * step:
                return pts, arcs, "closed"  # q is q0 again (modulo 2 pi): not kept
            pts.append(q.copy())
            arcs.append(s)
        return pts, arcs, "max arc length"

    fpts, farcs, fend = march(1.0)
    if fend == "closed":
        q = np.array(fpts)
        s = np.array(farcs)
        length = float(s[-1] + np.linalg.norm(_wrap(q0 - q[-1])))
        return Curve(q, s, True, length, 0, ("closed", "closed"))
    bpts, barcs, bend = march(-1.0)
    q = np.array(bpts[:0:-1] + fpts)
    s = np.array(barcs[:0:-1] + farcs)
    return Curve(q, s, False, float(s[-1] - s[0]), len(bpts) - 1, (bend, fend))


def _dls(
    model: ArmModel,
    q: FloatArray,
    x0: FloatArray,
    free: slice,
    damping: float,
    max_iter: int,
) -> tuple[FloatArray, float]:
    """Solve xi(q) = x0 for the joints ``q[free]`` by damped least squares, then Newton."""
    q = np.array(q, dtype=float)
    err = math.inf
    lam2 = damping * damping
    for it in range(max_iter):
        e = x0 - forward(model, q)
        err = float(np.linalg.norm(e))
        if err <= 1e-13:
            break
        Jr = jacobian(model, q)[:, free]
        if err < 1e-4 or it >= max_iter // 2:
            dq = np.linalg.lstsq(Jr, e, rcond=None)[0]  # Newton near the solution
        else:
            dq = Jr.T @ np.linalg.solve(Jr @ Jr.T + lam2 * np.eye(2), e)
        nd = float(np.linalg.norm(dq))
        if nd > 0.5:
            dq *= 0.5 / nd
        q[free] += dq
    return q, err


def sample_grid(
    built: BuiltArm,
    q0: FloatArray,
    points: int = GRID_POINTS,
    *,
    span: float | tuple[float, float] | None = None,
    damping: float = 0.05,
    max_iter: int = 60,
) -> Grid:
    """Sample the self-motion manifold on a (q1, q2) grid (two or more redundant joints).

    With a given ``span``, ``q1`` and ``q2`` take ``points`` values each,
    ``q0[j] + (k - points // 2) 2 span_j / points`` (so ``q0`` is a node and ``span_j = pi``
    covers one period).  By default (``span=None``) a coarse 24 x 24 pass over the whole period
    finds the reachable part, and each axis spans it (one coarse cell of margin; the whole
    period if it is reachable throughout), so that the nodes are not spent where no
    configuration reaches ``x0``.  The other joints are solved by damped least squares for the
    tip ``xi(q0)``, the node nearest ``q0`` from ``q0``, every other node from an already solved
    neighbour's solution (a flood fill; over a whole period, neighbours modulo the period).

    Args:
        built: the arm (n_R >= 4).
        q0: the start configuration, (n_R,) [rad]; the fixed tip is ``xi(q0)``.
        points: nodes per axis (>= 3).
        span: half-width of the axes [rad], in (0, pi], one for both or ``(span1, span2)``;
            None: narrowed to the reachable region (see above).
        damping: damping of the least-squares steps [m].
        max_iter: iterations per node.

    Returns:
        The :class:`Grid`; nodes without a solution (|xi(q) - x0| > 1e-10 m) are NaN.

    Raises:
        InvalidConfig: fewer than four joints, bad ``q0``, ``points`` or ``span``.
    """
    model, q0 = _check_q0(built, q0)
    n = model.n_q
    if n < 4:
        raise InvalidConfig(
            f"sample_grid needs at least two redundant joints (4 joints), got {n}; use trace_curve",
            "arm.links",
            n,
        )
    if int(points) != points or points < 3:
        raise InvalidConfig(f"points must be an integer >= 3, got {points}", "points", points)
    P = int(points)
    period = 2.0 * math.pi
    if span is None:
        nc = 24
        full = q0[:2, None] + (np.arange(nc) - nc // 2) * (period / nc)
        coarse = _flood(model, q0, full[0], full[1], (True, True), damping, max_iter)
        solved = np.isfinite(coarse.q[..., 0])
        axes, wraps = [], []
        for axis in (0, 1):
            used = np.flatnonzero(np.any(solved, axis=1 - axis))
            lo, hi = int(used.min()) - 1, int(used.max()) + 1
            if lo < 0 or hi > nc - 1:  # reachable across the whole period: keep it
                axes.append(q0[axis] + (np.arange(P) - P // 2) * (period / P))
                wraps.append(True)
            else:
                axes.append(np.linspace(full[axis, lo], full[axis, hi], P))
                wraps.append(False)
        return _flood(model, q0, axes[0], axes[1], (wraps[0], wraps[1]), damping, max_iter)
    sp = (
        (float(span), float(span))
        if isinstance(span, (int, float))
        else tuple(float(v) for v in span)
    )
    if len(sp) != 2 or not all(0 < v <= math.pi for v in sp):
        raise InvalidConfig(f"span must be in (0, pi] [rad], got {span}", "span", span)
    steps = np.arange(P) - P // 2
    ax1 = q0[0] + steps * (2.0 * sp[0] / P)
    ax2 = q0[1] + steps * (2.0 * sp[1] / P)
    wraps2 = (sp[0] >= math.pi - 1e-12, sp[1] >= math.pi - 1e-12)
    return _flood(model, q0, ax1, ax2, wraps2, damping, max_iter)


def _flood(
    model: ArmModel,
    q0: FloatArray,
    ax1: FloatArray,
    ax2: FloatArray,
    wrap: tuple[bool, bool],
    damping: float,
    max_iter: int,
) -> Grid:
    """The flood fill of :func:`sample_grid` over the axes ``ax1`` x ``ax2`` [rad].

    The seed is the node nearest ``q0`` (solved from ``q0``); ``wrap``: an axis covering one
    whole period, whose first and last nodes are neighbours.
    """
    n = model.n_q
    P1, P2 = ax1.shape[0], ax2.shape[0]
    x0 = forward(model, q0)
    Q = np.full((P1, P2, n), np.nan)
    free = slice(2, n)
    tried = np.zeros((P1, P2), dtype=np.int64)
    queue: deque[tuple[int, int, int, int]] = deque()

    def push(i: int, j: int) -> None:
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            a, b = i + di, j + dj
            if wrap[0]:
                a %= P1
            if wrap[1]:
                b %= P2
            if 0 <= a < P1 and 0 <= b < P2 and np.isnan(Q[a, b, 0]) and tried[a, b] < 4:
                queue.append((a, b, i, j))

    c1 = int(np.argmin(np.abs(_wrap(ax1 - q0[0]))))
    c2 = int(np.argmin(np.abs(_wrap(ax2 - q0[1]))))
    guess = q0.copy()
    guess[0], guess[1] = ax1[c1], ax2[c2]
    q, err = _dls(model, guess, x0, free, damping, max_iter)
    if err <= TIP_TOL:
        Q[c1, c2] = q
        push(c1, c2)
    while queue:
        a, b, i, j = queue.popleft()
        if not np.isnan(Q[a, b, 0]) or tried[a, b] >= 4:
            continue
        tried[a, b] += 1
        guess = Q[i, j].copy()
        guess[0], guess[1] = ax1[a], ax2[b]
        q, err = _dls(model, guess, x0, free, damping, max_iter)
        if err <= TIP_TOL:
            Q[a, b] = q
            push(a, b)
    return Grid(ax1, ax2, Q)


# --------------------------------------------------------------------------------------------
# the map
# --------------------------------------------------------------------------------------------
def _metrics(
    model: ArmModel, q: FloatArray, Z: FloatArray | None
) -> tuple[float, float, FloatArray, FloatArray, float]:
    """manipulability, sigma_min, frequencies [Hz], per-mode coupling, coupling index at q.

    ``Z``: the orthonormal null basis to use (the curve's oriented n), or None to take it
    from the SVD of J.
    """
    nq, nf = model.n_q, model.n_f
    J = jacobian(model, q)
    smax, smin = singular_values_2xn(J)
    manip = smax * smin
    if Z is None:
        _, s, Vt = np.linalg.svd(J)
        rank = int(np.sum(s > SINGULAR_TOL))
        Z = Vt[rank:].T
    if nf == 0:
        return manip, smin, np.zeros(0), np.zeros(0), math.nan
    psi = np.zeros(nq + nf)
    psi[:nq] = q
    Ms = dynamics(model, psi, np.zeros(nq + nf)).M
    w, P = modes(np.ascontiguousarray(Ms[nq:, nq:]), model.K)
    PtG = np.ascontiguousarray(P.T @ np.ascontiguousarray(Ms[nq:, :nq]))
    per_mode = np.linalg.norm(PtG @ Z, axis=1)  # (n_F,): each mode's coupling
    index = coupling_index(PtG, np.ascontiguousarray(Z @ Z.T)) if Z.shape[1] else 0.0
    return manip, smin, np.asarray(w) / (2.0 * math.pi), per_mode, index


def self_motion_map(
    built: BuiltArm,
    q0: FloatArray,
    points: int | None = None,
    *,
    fraction: float = FRACTION,
    step: float = math.radians(0.5),
    max_arc: float = 40.0 * math.pi,
    q_min: FloatArray | None = None,
    q_max: FloatArray | None = None,
) -> SelfMotionMap:
    """Sample the self-motion manifold of the tip ``xi(q0)`` and evaluate the task on it.

    A curve for one redundant joint (n_R = 3, :func:`trace_curve`, then ``points`` samples
    equally spaced in arc length), a ``points x points`` grid otherwise
    (:func:`sample_grid`).  See the module docstring for the quantities.

    Args:
        built: the arm (:func:`flexarm.build`).
        q0: configuration on the manifold, (n_R,) [rad] (a config's ``initial.q``).
        points: samples along the curve (default 361) or per grid axis (default 41); >= 3.
        fraction: a sample is ill-conditioned where the coupling index is below this fraction
            of its median, in (0, 1).
        step: tracing step of a curve [rad] (the resampled points do not depend on it beyond
            its accuracy).
        max_arc: longest arc traced in each direction [rad].
        q_min: lower joint limits of a curve, (n_R,) [rad] (None: unlimited).
        q_max: upper joint limits of a curve, (n_R,) [rad] (None: unlimited).

    Returns:
        The :class:`SelfMotionMap`.

    Raises:
        InvalidConfig: an arm without redundancy ("map needs at least one redundant joint"),
            a bad ``q0``, ``points`` or ``fraction``, ``q0`` at a kinematic singularity.
    """
    model, q0 = _check_q0(built, q0)
    if points is not None and (int(points) != points or points < 3):
        raise InvalidConfig(f"points must be an integer >= 3, got {points}", "points", points)
    if not (0.0 < fraction < 1.0):
        raise InvalidConfig(f"fraction must be in (0, 1), got {fraction}", "fraction", fraction)
    nq, nf = model.n_q, model.n_f
    x0 = forward(model, q0)
    notes: list[str] = []
    if nf == 0:
        notes.append(
            "the arm has no flexible link: the coupling, the frequencies and the "
            "ill-conditioning of the vibration task are not defined"
        )
    null: FloatArray | None = None
    arc: FloatArray | None = None
    par2: FloatArray | None = None
    closed = False
    if nq == 3:
        kind: Literal["curve", "grid"] = "curve"
        P = CURVE_POINTS if points is None else int(points)
        cv = trace_curve(built, q0, step=step, max_arc=max_arc, q_min=q_min, q_max=q_max)
        closed = cv.closed
        if cv.q.shape[0] < 2:
            raise InvalidConfig(
                f"the self-motion curve through q0 could not be traced ({cv.ends[1]} at once)",
                "initial.q",
                q0.tolist(),
            )
        qs, ss = cv.q, cv.s
        if closed:
            # the loop as s in [-L, L]: its end is q0 + 2 pi k, so s < 0 is the loop shifted by
            # -2 pi k, continuous through q0; the samples span [-L/2, L/2], q0 in the middle
            L = cv.length
            shift = (qs[-1] + _wrap(q0 - qs[-1])) - q0
            loop_q = np.vstack((qs, q0 + shift))
            loop_s = np.append(ss, L)
            qs = np.vstack((loop_q[:-1] - shift, loop_q))
            ss = np.concatenate((loop_s[:-1] - L, loop_s))
            targets = np.linspace(-0.5 * L, 0.5 * L, P)
        else:
            targets = np.linspace(ss[0], ss[-1], P)
        k0 = int(np.argmin(np.abs(targets)))
        if closed or cv.start not in (0, len(ss) - 1):  # keep q0 itself as a sample
            targets[k0] = 0.0
        Q = np.empty((P, nq))
        for j in range(nq):
            Q[:, j] = np.interp(targets, ss, qs[:, j])
        for k in range(P):
            Q[k], err = _newton(model, Q[k], x0)
            if err > TIP_TOL:  # pragma: no cover - the polyline is on the manifold
                raise InvalidConfig(
                    f"a resampled point left the manifold by {err:.3g} m", "step", step
                )
        if targets[k0] == 0.0:
            Q[k0] = q0
        arc = targets
        # orientation of n: increasing arc length
        null = np.array([_null3(model, q)[0] for q in Q])
        d1 = np.diff(Q[:, 0])
        if d1.size and (np.all(d1 > 0) or np.all(d1 < 0)):
            pname, par = "q1", Q[:, 0].copy()
        else:
            pname, par = "s", arc
        shape: tuple[int, ...] = (P,)
        flat_q = Q
        Zs: list[FloatArray | None] = [n[:, None] for n in null]
    else:
        kind = "grid"
        P = GRID_POINTS if points is None else int(points)
        g = sample_grid(built, q0, P)
        pname, par, par2 = "q1", g.q1, g.q2
        Q = g.q
        shape = (P, P)
        flat_q = Q.reshape(-1, nq)
        Zs = [None] * flat_q.shape[0]
    m = flat_q.shape[0]
    manip = np.full(m, np.nan)
    smin = np.full(m, np.nan)
    freq = np.full((m, nf), np.nan)
    coup = np.full((m, nf), np.nan)
    index = np.full(m, np.nan)
    for k in range(m):
        q = flat_q[k]
        if not np.all(np.isfinite(q)):
            continue
        manip[k], smin[k], f, c, idx = _metrics(model, q, Zs[k])
        freq[k], coup[k], index[k] = f, c, idx
    fin = index[np.isfinite(index)]
    threshold = float(fraction * np.median(fin)) if fin.size else math.nan
    ill = np.zeros(m, dtype=bool)
    if fin.size:
        ill = np.isfinite(index) & (index < threshold)
    if nq > 3 and np.any(~np.isfinite(manip)):
        bad = int(np.sum(~np.isfinite(manip)))
        notes.append(f"{bad} of {m} grid nodes have no configuration reaching x0 (NaN)")
    return SelfMotionMap(
        kind=kind,
        arm_name=str(built.spec.name),
        x0=np.asarray(x0, dtype=float),
        q0=q0.copy(),
        parameter_name=pname,
        parameter=np.asarray(par, dtype=float),
        parameter2=par2,
        arc_length=arc,
        q=Q,
        null=null,
        manipulability=manip.reshape(shape),
        sigma_min=smin.reshape(shape),
        frequencies=freq.reshape(shape + (nf,)),
        coupling=coup.reshape(shape + (nf,)),
        coupling_index=index.reshape(shape),
        threshold=threshold,
        fraction=float(fraction),
        ill_conditioned=ill.reshape(shape),
        closed=closed,
        coupling_defined=nf > 0,
        notes=tuple(notes),
    )


def project(smap: SelfMotionMap, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Map joint configurations (e.g. a run's q(t)) onto the map's coordinates.

    A run's tip moves, so its configurations are in general off the manifold of ``x0``:

    * curve: each configuration goes to the nearest curve sample in joint space (angle
      differences taken modulo 2 pi); returns that sample's :attr:`SelfMotionMap.parameter`
      and the joint-space distance [rad];
    * grid: each configuration's ``(q1, q2)`` wrapped into ``q0 -+ pi``; returns them as
      a (T, 2) array and the distance to the nearest solved node's full configuration [rad].

    Args:
        smap: the map.
        q: joint angles, (T, n_R) [rad].

    Returns:
        ``(coordinate, distance)``: (T,) (curve) or (T, 2) (grid) [rad], and (T,) [rad].
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if q.shape[-1] != smap.n_q:
        raise InvalidConfig(
            f"q must have {smap.n_q} joint angles per row, got shape {q.shape}", "q", q.shape
        )
    samples = smap.q.reshape(-1, smap.n_q)
    ok = np.all(np.isfinite(samples), axis=1)
    idx = np.flatnonzero(ok)
    good = samples[ok]
    coord = (
        np.full(q.shape[0], np.nan) if smap.kind == "curve" else np.full((q.shape[0], 2), np.nan)
    )
    dist = np.full(q.shape[0], np.nan)
    for t in range(q.shape[0]):
        if not np.all(np.isfinite(q[t])) or not good.size:
            continue
        d = np.linalg.norm(_wrap(q[t] - good), axis=1)
        k = int(np.argmin(d))
        dist[t] = d[k]
        if smap.kind == "curve":
            coord[t] = smap.parameter[idx[k]]
    if smap.kind == "grid":
        coord[:, 0] = smap.q0[0] + _wrap(q[:, 0] - smap.q0[0])
        coord[:, 1] = smap.q0[1] + _wrap(q[:, 1] - smap.q0[1])
    return coord, dist

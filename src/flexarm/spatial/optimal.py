"""The self-motion of a spatial arm planned over the whole motion, by direct shooting.

The spatial counterpart of :mod:`flexarm.studies.optimal`, on the same nonlinear program:
the strategy ``planned`` plays ``eps1(t) = B(q) s(t)`` with ``s`` a clamped cubic B-spline
of ``K`` coefficients per self-motion direction, ``B = N(q) E`` with ``E`` the null space of
the task's Jacobian at the start (:func:`flexarm.spatial.run.task_jacobian`: ``n_d = n_R - 3``
for a position task, ``n_R - 6`` for a pose), and the coefficients are chosen by SLSQP
(:class:`flexarm.studies.optimal.Problem`, the continuation of
:func:`flexarm.studies.optimal.search`) over runs of the compiled spatial loop
(:func:`flexarm.spatial.run.simulate`).  Nothing of the program is written here again: this
module gives it a :class:`SpatialShooter`, which measures each spatial run as the planar
shooter measures a planar one:

* the locked residual ``R = sum_i |J_delta P_i| a_i`` at the motion end
  (:func:`locked_modes`: the modes of the flexural block of ``M`` at the state, ``a_i`` from the
  modal state of eq. (11), ``J_delta`` the tip's partial velocities of the modal coordinates);
  the objective ``residual`` is ``R^2``-like, ``sum_i (|J_delta P_i| a_i)^2``;
* the peak joint speed on windows of :data:`~flexarm.studies.optimal.WINDOW` s;
* with ``rest`` (the default here), the self-motion velocity ``B(q)^T q'`` at the first sample
  after the motion: zero, so the joints stop with the motion and the vibration after it is the
  locked arm's, which ``R`` measures;
* the joint limits (:func:`flexarm.studies.optimal.limit_constraints`), from the run's own
  torques.

The gradients are forward differences: ``n_d K + 1`` runs in parallel threads (the compiled
loop releases the GIL), the perturbed ones from the base run's rows where their coefficient's
spline support begins (:meth:`SpatialShooter.gradient_batch`).  Each start ends at its best
feasible iterate; a plan that meets no constraint set is reported ``infeasible`` and is never
given as a solution (:attr:`SpatialPlan.status`).  :func:`with_feedback` adds vibration
feedback on the deviation from the plan (strategy ``plan_feedback``), as the planar
:func:`flexarm.studies.optimal.with_feedback` does; :func:`optimise_robust` plans for a family
of plants (:class:`SpatialEnsemble`, the planar :mod:`flexarm.studies.robust`'s problem).
"""

from __future__ import annotations

import math
import os
import time as _time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from flexarm._types import FloatArray
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.spatial.chain import SpatialArm
from flexarm.spatial.run import SpatialResult, simulate, task_jacobian
from flexarm.spatial.tasks import SpatialPose, SpatialTask
from flexarm.spec import JointLimits
from flexarm.strategies.plan_feedback import PlanFeedback
from flexarm.strategies.planned import null_basis
from flexarm.studies.optimal import (
    DEFAULT_MAX_RESIDUAL,
    Evaluation,
    Problem,
    SearchRun,
    StartOutcome,
    check_settings,
    feedback_table,
    limit_constraints,
    motion_rows,
    rank_outcome,
    residual_cap,
    search,
    speed_bound,
    support_row,
    terminal_recorder,
    tightened,
    tightest_bound,
    violations,
    warn_interrupted,
    window_max,
)
from flexarm.studies.robust import MemberRuns, family_status

__all__ = [
    "DEFAULT_KNOTS",
    "SpatialEnsemble",
    "SpatialPlan",
    "SpatialRobustPlan",
    "SpatialShooter",
    "check_plan",
    "detune",
    "locked_modes",
    "need_flexible",
    "optimise",
    "optimise_robust",
    "with_feedback",
]

#: Spline coefficients per self-motion direction (a 7-DoF arm on a position task has four
#: directions: 32 coefficients, 33 runs a gradient).
DEFAULT_KNOTS = 8


def locked_modes(
    arm: SpatialArm, K: FloatArray, q: ArrayLike, phi: ArrayLike, phid: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """The free amplitude ``a_i`` and tip gain ``|J_delta P_i|`` of each locked mode at a state.

    The spatial :func:`flexarm.outputs.locked_modes`: with the joints locked (q' = 0) the
    beams vibrate in the modes of the flexural block ``M_ff`` of ``M`` at ``(q, phi)`` and the
    stiffness ``K`` (:func:`flexarm.modal.modes`, mass-normalised); each keeps
    ``a_i = sqrt(eta_i^2 + (eta'_i / omega_i)^2)`` of its modal state ``eta = P^T M_ff phi``
    (eq. (11), :func:`flexarm.modal.locked_amplitudes`; damping neglected) and moves the tip
    by ``|J_delta P_i|`` per unit, ``J_delta`` the tip's ``J_v`` columns of the modal
    coordinates at the state.

    Returns:
        ``(a [kg^0.5 m], gains [1/kg^0.5])``, (n_F,) each; empty for a rigid arm.
    """
    from flexarm._linalg import no_arena
    from flexarm.modal import locked_amplitudes, modes
    from flexarm.spatial.dynamics import jacobian, mass_matrix

    nq, nf = arm.n_q, arm.n_f
    if nf == 0:
        return np.zeros(0), np.zeros(0)
    psi = np.concatenate((np.asarray(q, dtype=float), np.asarray(phi, dtype=float)))
    Mf = np.ascontiguousarray(mass_matrix(arm, psi)[nq:, nq:])
    omega, P = modes(Mf, np.ascontiguousarray(K, dtype=float))
    x, xd = (np.ascontiguousarray(v, dtype=float) for v in (phi, phid))
    amp = locked_amplitudes(Mf, P, omega, x, xd, no_arena())
    gains = np.linalg.norm(jacobian(arm, psi)[:, nq:] @ P, axis=0)
    return amp, gains


def need_flexible(arm: SpatialArm) -> None:
    """Refuse an arm with no flexible link: a plan has no vibration to act against."""
    if arm.n_f == 0:
        raise InvalidConfig(
            "strategy 'optimal' plans against the beams' vibration: the arm has no flexible "
            "link (--flexible LINK)",
            "flexible",
            None,
        )


def check_plan(
    arm: SpatialArm,
    peak_speed: float | None,
    knots: int,
    maxiter: int = 100,
    ftol: float = 1e-7,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
) -> float | None:
    """Refuse a plan's settings before any run (the options' names in the messages).

    The peak-speed bound, iterations and precision (:func:`flexarm.studies.optimal.check_settings`),
    ``--knots`` (>= 4), a flexible link on the arm; returns the residual cap
    (:func:`flexarm.studies.optimal.residual_cap`: None for none).
    """
    from flexarm._validate import check_int

    check_settings(peak_speed, (1.0, 1.0, 1.0), maxiter, ftol)
    check_int(knots, "--knots", ge=4)
    need_flexible(arm)
    return residual_cap(max_residual)


class SpatialShooter:
    """Runs ``planned`` on a spatial arm for many coefficient vectors.

    The planar :class:`flexarm.studies.optimal.Shooter`'s interface
    (:class:`~flexarm.studies.optimal.Runs`), on :func:`flexarm.spatial.run.simulate`.

    Args:
        arm: the spatial arm (at least one flexible link, redundant for the task).
        task: its task (position or pose), from the nominal tip at ``q0``.
        q0: the start joint angles, (n_R,) [rad].
        knots: K, spline coefficients per self-motion direction (>= 4).
        dt: time step [s].
        damping_ratio: the beams' structural damping ratio [-].
        limits: the joints' limits the plan keeps to (None: none).
        threads: worker threads (default: the cores).
        rms: also measure the mean square tip deflection over the motion (objective ``rms``).
    """

    def __init__(
        self,
        arm: SpatialArm,
        task: SpatialTask,
        q0: ArrayLike,
        knots: int = DEFAULT_KNOTS,
        dt: float = 1e-3,
        damping_ratio: float = 0.0,
        limits: JointLimits | None = None,
        threads: int | None = None,
        rms: bool = True,
    ) -> None:
        from flexarm._validate import check_int

        check_int(knots, "knots", ge=4)
        need_flexible(arm)  # before the first run
        self.arm, self.task, self.dt, self.damping_ratio = arm, task, float(dt), damping_ratio
        self.knots = int(knots)
        self.limits = limits if limits is not None else JointLimits()
        # the pseudo-inverse's run checks the arm, the task, q0 and dt (its messages)
        ref = simulate(arm, task, "pseudoinverse", q0=q0, dt=dt, damping_ratio=damping_ratio)
        self.q0 = np.array(ref.q[0])
        self.n_q, self.n_f = arm.n_q, arm.n_f
        self.pose = isinstance(task, SpatialPose)
        E = null_basis(task_jacobian(arm, self.q0, self.pose))
        self.n_d = int(E.shape[1])
        if self.n_d == 0:
            raise InvalidConfig(
                f"the arm has no self-motion for this task: {self.n_q} joints for a "
                f"{'6-D pose' if self.pose else '3-D position'} task",
                "strategy.name",
                "optimal",
            )
        self.E = E
        self.basis = tuple(float(v) for v in E.ravel())
        self.n_c = self.n_d * self.knots
        self.motion_end = float(ref.motion_end)
        self._rows = int(ref.time.shape[0])
        self.k_end, self.window, self.rms_rows = motion_rows(ref.time, self.motion_end, self.dt)
        self.want_rms = rms
        self.want_tau = False
        self.K = np.ascontiguousarray(arm.stiffness()[self.n_q :, self.n_q :])
        self.lim = tightened(self.limits, self.n_q)
        self.threads = max(1, threads if threads is not None else (os.cpu_count() or 1))
        self._pool = ThreadPoolExecutor(max_workers=self.threads)
        self.runs = 0
        self.sim_time = 0.0
        self.pseudoinverse = ref
        self.reference: Evaluation = self._measure(ref, self._rows)
        self.runs += 1

    @property
    def n_rows(self) -> int:
        """The rows of a whole run."""
        return self._rows

    def close(self) -> None:
        """Stop the worker threads."""
        self._pool.shutdown(wait=True)

    def __enter__(self) -> SpatialShooter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def measure_torque(self) -> None:
        """From now on, measure every run's mean square joint torque (``Evaluation.tau2``)."""
        self.want_tau = True

    def strategy_params(self, coefficients: ArrayLike) -> dict[str, Any]:
        """The parameters of ``planned`` that play these coefficients [rad/s^2]."""
        return {
            "coefficients": [float(c) for c in np.asarray(coefficients, dtype=float)],
            "horizon": self.motion_end,
            "basis": list(self.basis),
        }

    def run(
        self,
        coefficients: ArrayLike,
        rows: int | None = None,
        start: tuple[int, tuple[FloatArray, ...]] | None = None,
        keep: bool = False,
    ) -> SpatialResult:
        """The plan's run: ``planned`` with these coefficients, rows ``0 .. rows - 1``.

        ``start``, ``keep``: :func:`flexarm.spatial.run.simulate`'s (a run from another
        run's rows, and the rows kept for such runs).
        """
        T = self._rows if rows is None else int(rows)
        return simulate(
            self.arm, self.task, "planned", self.strategy_params(coefficients), q0=self.q0,
            dt=self.dt, t_end=(T - 1) * self.dt, damping_ratio=self.damping_ratio,
            start=start, keep=keep,
        )  # fmt: skip

    def _one(
        self, coefs: FloatArray, rows: int | None, start: Any = None
    ) -> tuple[Evaluation, float]:
        T = self._rows if rows is None else int(rows)
        r = self.run(coefs, T, start)
        return self._measure(r, T), r.wall_time

    def _rest(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The self-motion velocity ``(N(q) E)^T q'`` in ``planned``'s own directions."""
        J = task_jacobian(self.arm, q, self.pose)
        N = np.eye(self.n_q) - np.linalg.pinv(J) @ J
        out: FloatArray = (N @ self.E).T @ qd
        return out

    def _mean_over_motion(self, r: SpatialResult, values: FloatArray) -> float:
        """The time mean of ``values`` (one per row) on the motion's rows sampled every 5 ms."""
        idx = self.rms_rows[self.rms_rows < r.time.shape[0]]
        v, t = values[idx], r.time[idx]
        if idx.shape[0] < 2 or t[-1] <= t[0]:
            return float(np.mean(v))
        return float(np.trapezoid(v, t) / (t[-1] - t[0]))

    def _measure(self, r: SpatialResult, T: int) -> Evaluation:
        rows = max(1, min(r.time.shape[0], T))
        ok = r.status == "completed" and r.time.shape[0] == T
        ke = min(self.k_end, rows - 1)
        amp, cw = locked_modes(self.arm, self.K, r.q[ke], r.phi[ke], r.phid[ke])
        res2 = float(np.sum((cw * amp) ** 2))
        locked = float(np.sum(cw * amp))
        rms2 = math.nan
        if self.want_rms:
            rms2 = self._mean_over_motion(r, np.sum((r.x_actual - r.x_nominal) ** 2, axis=1))
        speed = np.abs(r.qd[:rows]).max(axis=1)
        windows = window_max(speed, self.window)
        k = min(ke + 1, rows - 1)
        rest = self._rest(r.q[k], r.qd[k])
        tau = np.nan_to_num(r.tau[:rows])
        none = np.zeros(0)
        qd_lim, lim, tau_lim = none, none, none
        if self.limits.any:
            qd_lim, lim, tau_lim = limit_constraints(
                self.lim, self.window, rows, T, r.q, r.qd, r.qdd, lambda: tau
            )
        tau2 = self._mean_over_motion(r, np.sum(tau**2, axis=1)) if self.want_tau else math.nan
        if not ok:  # a diverged run: every constraint violated, the objective large
            res2, rms2 = 1e6 * max(res2, 1e-12), 1e6
            windows = np.full(-(-T // self.window), 1e3)
        return Evaluation(
            ok, res2, locked, rms2, float(speed.max()), windows, rest, lim, tau2, qd_lim, tau_lim
        )

    def evaluate(self, coefs: Any, rows: int | None = None) -> list[Evaluation]:
        """Run every coefficient vector (in rad/s^2), in parallel; one Evaluation each."""
        jobs = [np.ascontiguousarray(c, dtype=float) for c in coefs]
        out = list(self._pool.map(lambda c: self._one(c, rows), jobs))
        self.runs += len(jobs)
        self.sim_time += sum(w for _, w in out)
        return [e for e, _ in out]

    def gradient_batch(self, c: FloatArray, h: float, rows: int | None = None) -> list[Evaluation]:
        """The run at ``c`` and at ``c + h e_i`` for every coefficient i (forward differences).

        As the planar shooter's, the perturbed runs start from the base run's rows at
        :func:`~flexarm.studies.optimal.support_row` (the rows before are the base run's,
        bit for bit), which about halves a gradient's steps.
        """
        c = np.ascontiguousarray(c, dtype=float)
        T = self._rows if rows is None else int(rows)
        base = self.run(c, T, keep=True)
        assert base.rows is not None
        last = base.time.shape[0] - 1  # a diverged base run: its last finite row
        jobs = []
        for i in range(self.n_c):
            ci = c.copy()
            ci[i] += h
            n0 = min(support_row(i, self.knots, self.motion_end, base.time), last)
            jobs.append((ci, (n0, base.rows)))
        out = list(self._pool.map(lambda j: self._one(j[0], T, j[1]), jobs))
        self.runs += 1 + len(jobs)
        self.sim_time += base.wall_time + sum(w for _, w in out)
        return [self._measure(base, T)] + [e for e, _ in out]


@dataclass
class SpatialPlan:
    """What :func:`optimise` found (SI units).

    Attributes:
        coefficients: the spline coefficients [rad/s^2] (direction-major).
        strategy_params: ``planned``'s parameters that play the plan
            (``simulate(arm, task, "planned", strategy_params, ...)`` runs it again).
        result: the plan's whole run.
        reference: the pseudo-inverse's whole run on the same arm and task.
        status: ``feasible`` (every constraint met) or ``infeasible`` (the best end point,
            which is not a solution: ``violated`` says what it breaks).
        objective: the normalised objective (1: the pseudo-inverse's value).
        violation: the largest normalised constraint violation (0: feasible).
        bound: the peak joint speed bound [rad/s] (None: unbounded).
        locked_residual: the plan's locked residual at the motion end [m], and
            ``locked_residual_reference`` the pseudo-inverse's.
        starts, history, wall, runs, sim_time: every start's end point, one dict per
            iteration, the wall time [s], the runs and their loop time [s].
    """

    coefficients: FloatArray
    strategy_params: dict[str, Any]
    result: SpatialResult
    reference: SpatialResult
    status: str
    violated: str
    objective: float
    violation: float
    bound: float | None
    rest: bool
    knots: int
    n_d: int
    max_residual: float | None
    locked_residual: float
    locked_residual_reference: float
    starts: list[StartOutcome]
    history: list[dict[str, Any]]
    wall: float
    runs: int
    sim_time: float
    interrupted: bool = False
    suggested_bound: float | None = None

    @property
    def feasible(self) -> bool:
        """True if the plan meets its constraints."""
        return self.status == "feasible"

    def summary(self) -> dict[str, Any]:
        """The plan in numbers: its run's summary and the plan's own (SI units, radians)."""
        return {
            **self.result.summary(),
            "strategy": "optimal",
            "plan_status": self.status,
            "plan_violation": self.violated,
            "plan_objective": self.objective,
            "plan_bound_rad_s": math.nan if self.bound is None else self.bound,
            "plan_rest": self.rest,
            "plan_knots": self.knots,
            "plan_directions": self.n_d,
            "locked_residual": self.locked_residual,
            "locked_residual_pseudoinverse": self.locked_residual_reference,
            "plan_wall_time": self.wall,
            "plan_runs": self.runs,
        }


def _after(r: SpatialResult) -> float:
    """When the rest is checked [s after the motion]: 1 s, or the hold if it is shorter."""
    return max(0.0, min(1.0, float(r.time[-1]) - r.motion_end))


def _row(sh: SpatialShooter | SpatialEnsemble, r: SpatialResult) -> dict[str, Any]:
    """A run's numbers in the units :func:`flexarm.studies.optimal.violations` reads."""
    ke = min(sh.k_end, r.time.shape[0] - 1)
    amp, cw = locked_modes(sh.arm, sh.K, r.q[ke], r.phi[ke], r.phid[ke])
    after = r.time >= r.motion_end + _after(r) - 1e-9
    qd_after = float(np.degrees(np.abs(r.qd[after]).max())) if after.any() else math.nan
    return {
        "locked_residual_mm": 1e3 * float(np.sum(cw * amp)),
        "peak_qd_deg_s": float(np.degrees(np.abs(r.qd).max())),
        "qd_after_1s_deg_s": qd_after,
    }


def optimise(
    arm: SpatialArm,
    task: SpatialTask,
    q0: ArrayLike,
    peak_speed: float | None = None,
    objective: str = "residual",
    rest: bool = True,
    knots: int = DEFAULT_KNOTS,
    dt: float = 1e-3,
    damping_ratio: float = 0.0,
    limits: JointLimits | None = None,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
    maxiter: int = 100,
    ftol: float = 1e-7,
    threads: int | None = None,
    continuation: bool = True,
    progress: Callable[[dict[str, Any]], None] | None = None,
    shooter: SpatialShooter | SpatialEnsemble | None = None,
) -> SpatialPlan:
    """Plan the self-motion of a spatial arm over its whole motion (module docstring).

    Args:
        arm: the spatial arm.
        task: its task, from the nominal tip at ``q0``.
        q0: the start joint angles, (n_R,) [rad].
        peak_speed: bound on every joint's speed [deg/s]; None: the pseudo-inverse's peak;
            ``math.inf``: no bound.
        objective: ``residual``, ``rms``, ``peak`` or ``weighted``
            (:data:`flexarm.studies.optimal.OBJECTIVES`).
        rest: the joints at rest at the motion's end (default: on).
        knots: K, spline coefficients per self-motion direction.
        dt: the runs' time step [s].
        damping_ratio: the beams' structural damping ratio [-].
        limits: the joints' limits the plan keeps to (:func:`flexarm.spatial.urdf.joint_limits`).
        max_residual: cap on the locked residual, a fraction of the pseudo-inverse's (None or
            inf: no cap).
        maxiter: SLSQP's iterations per start.
        ftol: SLSQP's precision goal on the normalised objective.
        threads: worker threads (default: the cores).
        continuation: with a bound, solve without it first (planar ``optimise``).
        progress: called once per iteration with a dict (start, bound, iteration, objective,
            violation, runs, elapsed_s).
        shooter: the runs to plan on, made for these ``arm``, ``task``, ``q0`` and settings
            (default: a :class:`SpatialShooter` of them; :func:`optimise_robust` gives a
            :class:`SpatialEnsemble`); closed at the end.

    Returns:
        The :class:`SpatialPlan`; an infeasible one warns (:class:`FlexarmWarning`).
    """
    max_residual = check_plan(arm, peak_speed, knots, maxiter, ftol, max_residual)
    t_start = _time.perf_counter()
    if shooter is None:
        shooter = SpatialShooter(arm, task, q0, knots, dt, damping_ratio, limits, threads)
    with shooter as sh:
        run = SearchRun(sh, {}, ftol, progress, t_start, sh.runs)
        sim0 = sh.sim_time
        bound = speed_bound(peak_speed, sh.reference.peak)

        def make(b: float | None) -> Problem:
            return Problem(sh, objective, b, rest, max_residual=max_residual)

        prob = make(bound)
        named = [("zero", np.zeros(sh.n_c))]
        outcomes, interrupted = search(run, prob, make, named, maxiter, continuation, False)
        best = min(outcomes, key=rank_outcome)
        result = sh.run(best.coefficients)
        ref = sh.pseudoinverse
        row, ref_row = _row(sh, result), _row(sh, ref)
        when = f"{_after(result):.3g} s after the motion"
        broken = violations(row, bound, rest, max_residual, ref_row, when)
        if result.status != "completed":
            broken.append(f"its run: {result.status} ({result.reason})")
        suggested = None
        if broken and bound is not None and not interrupted:
            suggested = tightest_bound(run, make, bound)
        status = "infeasible" if broken else "feasible"
        if broken:
            hint = "more --maxiter, a looser --max-residual or --peak-speed, or more --knots"
            if suggested is not None:
                hint = (
                    f"the tightest bound at which a plan met every other constraint was "
                    f"{math.degrees(suggested):.4g} deg/s"
                )
            warnings.warn(
                f"optimal: no plan met its constraints; the best one breaks "
                f"{'; '.join(broken)}. It is not a solution: {hint}",
                FlexarmWarning,
                stacklevel=2,
            )
        if interrupted:
            warn_interrupted(len(run.history), status)
        return SpatialPlan(
            best.coefficients, sh.strategy_params(best.coefficients), result, ref, status,
            "; ".join(broken), best.objective, best.violation, bound, rest, sh.knots, sh.n_d,
            max_residual, 1e-3 * row["locked_residual_mm"], 1e-3 * ref_row["locked_residual_mm"],
            outcomes, run.history, _time.perf_counter() - t_start, sh.runs - run.runs0,
            sh.sim_time - sim0, interrupted, suggested,
        )  # fmt: skip


def with_feedback(
    plan: SpatialPlan,
    arm: SpatialArm,
    task: SpatialTask,
    q0: ArrayLike,
    damping_ratio: float = 0.0,
    xi_fb: float = PlanFeedback.xi_fb,
    lam: float = PlanFeedback.lam,
    w_v: float = PlanFeedback.w_v,
    k_fb: float = PlanFeedback.k_fb,
    tm_lead: float = PlanFeedback.tm_lead,
    tm_ramp: float = PlanFeedback.tm_ramp,
) -> dict[str, Any]:
    """The plan as strategy ``plan_feedback``: its parameters for a spatial run.

    The planar :func:`flexarm.studies.optimal.with_feedback` on a spatial plan: the reference
    is the plan's own run (its joint rates and modal coordinates at every sample), and with
    ``tm_lead > 0`` the terminal manifold, recorded by one more run of the plan on its own
    plant (``arm``, ``task``, ``q0`` and ``damping_ratio`` the plan was made on, up to its
    horizon).  Run it on another plant with ``simulate(other_arm, task, "plan_feedback",
    params, q0=q0, dt=plan.result.dt, ...)``; on the plan's own it is the plan, to the
    reference's linear interpolation at RK4's midpoint stages (docs/spatial-runs.md).
    """
    res = plan.result
    strat = feedback_table(plan.strategy_params, res.time, res.qd, res.phi, res.phid, xi_fb,
                           lam, w_v, k_fb)  # fmt: skip
    if tm_lead > 0 and res.phid.shape[1] > 0:
        strat.update(tm_lead=float(tm_lead), tm_ramp=float(tm_ramp))
        rec = terminal_recorder(strat)
        rec.bind(arm.n_q, arm.n_f)
        simulate(arm, task, rec, q0=q0, dt=res.dt, t_end=rec.horizon,
                 damping_ratio=damping_ratio)  # fmt: skip
        strat["ref_tm"] = list(rec.rows())
    del strat["name"]
    return strat


class SpatialEnsemble(MemberRuns):
    """A :class:`SpatialShooter` over a family of spatial plants: one plan, every member run.

    The planar :class:`flexarm.studies.robust.Ensemble`'s problem (its module docstring): the
    objective the mean over the members, the residual cap, the speed bound and the joint
    limits on every member, the rest on the nominal one; every run one run per member
    (:class:`~flexarm.studies.robust.MemberRuns`).  The first member is the nominal plant:
    what the optimiser reads besides the runs (the directions, the rows, the pseudo-inverse's
    reference, the final run) is its.

    Args:
        plants: ``(label, arm, damping_ratio)`` per member, the nominal first; the same joints,
            flexible links and modes (:func:`detune` makes them).
        task, q0, knots, dt, limits, threads: as :class:`SpatialShooter`'s.
    """

    def __init__(
        self,
        plants: Sequence[tuple[str, SpatialArm, float]],
        task: SpatialTask,
        q0: ArrayLike,
        knots: int = DEFAULT_KNOTS,
        dt: float = 1e-3,
        limits: JointLimits | None = None,
        threads: int | None = None,
    ) -> None:
        if not plants:
            raise InvalidConfig("a family of plants needs at least one member", "plants", 0)
        self.labels = [str(label) for label, _, _ in plants]
        self.members = []
        try:
            for _, arm, zeta in plants:
                self.members.append(SpatialShooter(arm, task, q0, knots, dt, zeta, limits, threads))
        except BaseException:
            self.close()
            raise
        sizes = {(m.n_q, m.n_f) for m in self.members}
        if len(sizes) != 1:
            self.close()
            raise InvalidConfig(
                f"the members of a family differ in their joints or modes: {sorted(sizes)}",
                "plants",
                len(sizes),
            )
        self.runs = 0
        self.sim_time = 0.0

    def __getattr__(self, name: str) -> Any:
        """What the optimiser reads of a shooter besides the runs: the nominal member's."""
        if name.startswith("__") or name in ("members", "labels"):
            raise AttributeError(name)
        return getattr(self.__dict__["members"][0], name)


def detune(
    arm: SpatialArm, stiffness: float = 1.0, payload: float = 1.0, bodies: Sequence[int] = ()
) -> SpatialArm:
    """``arm`` with its beams' stiffness and its payload scaled: a plant a plan was not made for.

    Args:
        arm: the spatial arm.
        stiffness: factor on every beam's ``EIy``, ``EIz`` and ``GJ`` (or those of
            ``bodies``), ``> 0``.
        payload: factor on the payload's mass and inertia, ``> 0``.
        bodies: the bodies whose beams change (indices; default: every flexible one).
    """
    from dataclasses import replace

    from flexarm._validate import check_real

    f = check_real(stiffness, "stiffness", gt=0.0)
    g = check_real(payload, "payload", gt=0.0)
    flexible = {i for i, b in enumerate(arm.beams) if b is not None}
    which = flexible if not bodies else {int(i) for i in bodies}
    bad = sorted(which - flexible)
    if bad:
        raise InvalidConfig(
            f"bodies {bad} are not flexible bodies of the arm (0 .. {arm.n_q - 1})", "bodies", bad
        )
    beams = tuple(
        replace(b, EIy=f * b.EIy, EIz=f * b.EIz, GJ=f * b.GJ) if b is not None and i in which
        else b
        for i, b in enumerate(arm.beams)
    )  # fmt: skip
    pl = arm.payload
    return replace(arm, beams=beams, payload=replace(pl, mass=g * pl.mass, inertia=g * pl.inertia))


@dataclass
class SpatialRobustPlan:
    """What :func:`optimise_robust` found.

    Attributes:
        plan: the robust plan (its status counts every member's locked residual against the
            cap).
        nominal: the plan for the nominal plant alone (None if not asked for).
        table: per member (by label), the locked residual [m] and the residual tip deflection
            after the motion [m] of the robust plan, the nominal plan and the pseudo-inverse,
            and their peak joint speeds [rad/s] and torques [N m].
    """

    plan: SpatialPlan
    nominal: SpatialPlan | None
    table: dict[str, dict[str, float]]

    def worst(self, name: str = "robust", key: str = "residual") -> float:
        """The largest value of a column over the members (``robust_residual``, ...)."""
        return max(row[f"{name}_{key}"] for row in self.table.values())


def optimise_robust(
    plants: Sequence[tuple[str, SpatialArm, float]],
    task: SpatialTask,
    q0: ArrayLike,
    nominal: bool = True,
    knots: int = DEFAULT_KNOTS,
    dt: float = 1e-3,
    limits: JointLimits | None = None,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
    threads: int | None = None,
    **kw: Any,
) -> SpatialRobustPlan:
    """A plan for a family of spatial plants (the planar robust plan's problem).

    :class:`SpatialEnsemble`; the planar :func:`flexarm.studies.robust.optimise_robust`.

    Args:
        plants: ``(label, arm, damping_ratio)`` per member, the nominal first
            (:func:`detune` makes the others).
        task: the task, from the nominal tip at ``q0``.
        q0: the start joint angles, (n_R,) [rad].
        knots: spline coefficients per self-motion direction.
        dt: the runs' time step [s].
        limits: the joints' limits the plan keeps to on every member.
        threads: worker threads per member.
        nominal: also plan for the nominal plant alone, and report it on every member.
        max_residual: the cap on every member's locked residual, a fraction of the nominal
            pseudo-inverse's (None: no cap).
        **kw: passed to :func:`optimise` (``peak_speed``, ``objective``, ``maxiter`` ...).

    Returns:
        The :class:`SpatialRobustPlan`; a plan that breaks the cap on a member is
        ``infeasible`` and warns.
    """
    nominal_arm, zeta0 = plants[0][1], plants[0][2]
    args = dict(knots=knots, dt=dt, limits=limits, max_residual=max_residual, **kw)
    ens = SpatialEnsemble(plants, task, q0, knots, dt, limits, threads)
    shooters = list(ens.members)
    robust = optimise(nominal_arm, task, q0, shooter=ens, **args)
    base = None
    if nominal:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)  # its status is the nominal one's
            base = optimise(nominal_arm, task, q0, damping_ratio=zeta0, threads=threads, **args)
    plans = {"robust": robust} | ({"nominal": base} if base is not None else {})
    table: dict[str, dict[str, float]] = {}
    for (label, arm, zeta), sh in zip(plants, shooters, strict=True):
        row: dict[str, float] = {}
        runs = {"pseudoinverse": sh.pseudoinverse}
        for name, plan in plans.items():
            runs[name] = simulate(arm, task, "planned", plan.strategy_params, q0=q0, dt=dt,
                                  damping_ratio=zeta, limits=limits)  # fmt: skip
        for name, r in runs.items():
            s = r.summary()
            row[f"{name}_locked_residual"] = 1e-3 * _row(sh, r)["locked_residual_mm"]
            row[f"{name}_residual"] = float(s["residual_deflection"])
            row[f"{name}_peak_joint_speed"] = float(s["peak_joint_speed"])
            row[f"{name}_peak_torque"] = float(s["peak_torque"])
        table[label] = row
    locked = {k: 1e3 * v["robust_locked_residual"] for k, v in table.items()}
    ref = 1e3 * robust.locked_residual_reference
    robust = family_status(robust, locked, ref, max_residual, "optimal (robust)")
    return SpatialRobustPlan(robust, base, table)

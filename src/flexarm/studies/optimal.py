"""``flexarm optimal``: the self-motion optimised over the whole motion, by direct shooting.

The greedy strategies choose eps1 step by step from the current state.  Here the self-motion
is a function of time chosen for the whole horizon (the strategy ``planned``,
:mod:`flexarm.strategies.planned`)::

    eps1(t) = B(q) s(t),      s(t) = sum_k c_k N_k(t)   (clamped uniform cubic B-spline, K knots)

so the nominal end-effector still follows the task exactly (``step.finish`` applies N), and
the coefficients ``c`` are chosen by a nonlinear program over the compiled simulator (one
source of truth for the dynamics): every evaluation is one run of the scheme's compiled loop on
preallocated arrays, and the gradients are forward differences computed as one batch of runs
in parallel threads (the loop releases the GIL), without building a Result.

Objectives (each normalised by the plain pseudo-inverse's value on the same arm and task):

* ``residual``: the squared tip amplitude the arm keeps if its joints stop at the motion end,
  ``R^2 = sum_i (|J_delta P_i| a_i)^2``, ``a_i = sqrt(eta_i^2 + (eta'_i / omega_i)^2)`` of the
  locked-arm modes at the motion's end (the terms of :func:`flexarm.studies.common.locked_residual`,
  whose sum ``sum_i |J_delta P_i| a_i`` is reported).  With ``rest`` the joints do stop there
  (after the motion x''_c = 0 and s = 0, so q' = 0 gives q'' = 0): the free vibration after
  the motion is then exactly that of the locked arm, and this one state measures it.  It is a
  smooth (quadratic) function of the final state, where the largest deflection after the
  motion is a maximum over a thousand samples (not differentiable) and needs the simulation of
  the rest period; the squared sum is smooth even at zero, where the amplitudes' sum is not;
* ``rms``: the mean square end-effector deflection ``|x_actual - x_nominal|^2`` over the motion
  (sampled every 5 ms);
* ``peak``: the peak joint speed, in epigraph form (an extra variable z >= every window's peak);
* ``weighted``: ``w_res R^2 + w_rms RMS^2 + w_peak z`` of the normalised terms.

Constraints (SLSQP inequality constraints ``g >= 0``, each normalised by its bound):

* the peak joint speed: ``|q'_j(t)| <= bound`` on windows of :data:`WINDOW` s (one
  constraint per window: the largest ``|q'_j|`` of its samples and joints; exact at the
  samples, a kink only where the window's maximum moves to another sample);
* the model file's joint limits (``config.limits``: position, speed, acceleration, torque),
  on the same windows;
* with ``rest``: the self-motion velocity at the first sample after the motion is zero,
  ``B(q)^T q' = 0`` (n_R - 2 equalities, in ``planned``'s own directions B(q), evaluated at
  that sample's configuration; after the motion ``J q' = x'_d = 0``, so q' lies in the null
  space and this is q' = 0).  A fixed direction would not do: the optimiser found plans that
  end with the joints turning at 35 deg/s along a null direction that had rotated until it
  was orthogonal to the fixed one.  The first sample after the motion, not the motion end's:
  with the paper scheme the velocity that carries on is the difference ``(q_n - q_{n-1}) /
  dt``, which differs from the stored q'_n by ``dt q''_{n-1} / 2`` (0.03 deg/s on the paper's
  arm); after the motion nothing drives the self-motion (s = 0), so it stays at rest.

The optimiser is scipy's SLSQP.  With a peak-speed bound it runs a continuation by default:
the problem without the bound first (from zero, the pseudo-inverse, and from the ``weighted``
strategy's self-motion ``s_w(t) = B(q)^+ q''_w(t)`` fitted by least squares on the spline),
then at the bound from that plan and from the two starts again.  Solved directly at a tight
bound the starts end in a worse family of local optima (docs/optimal.md, "Continuation").
Every constraint includes, by default, a cap on the locked residual of 1 % of the
pseudo-inverse's (:data:`DEFAULT_MAX_RESIDUAL`).  Each start ends at its best feasible iterate;
the best feasible end point wins, and a plan that meets no constraint set is reported
``infeasible``, never as a solution.  The plan is then run once more through
:func:`flexarm.runner.run_config` with strategy ``planned`` and the optimal coefficients, so it
is a Result like any other run and reproducible from its model file.

Two things make a gradient cheaper than K + 1 whole runs, with the same numbers bit for bit
(tested): a perturbed run starts from the base run's state where its coefficient's spline
support begins (:meth:`Shooter.gradient_batch`), and with ``rest`` the runs stop at the first
sample after the motion (the joints stay at rest from there).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import threading
import time as _time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from flexarm._aot import entry
from flexarm._types import FloatArray
from flexarm.config import from_dict, to_dict
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.outputs import arm_of, kinematics_at, locked_modes, torques_at
from flexarm.runner import Plan
from flexarm.spec import Config, JointLimits
from flexarm.strategies.base import SelfMotion, StepContext
from flexarm.strategies.plan_feedback import PlanFeedback, terminal_manifold
from flexarm.strategies.planned import null_basis

#: The objectives.
OBJECTIVES = ("residual", "rms", "peak", "weighted")

#: Default spline coefficients per self-motion direction.
DEFAULT_KNOTS = 30

#: Constraint windows [s] (one peak-speed constraint per window).
WINDOW = 0.02

#: Sampling of the RMS objective [s].
RMS_STEP = 0.005

#: Forward-difference step in the scaled variables (coefficients in rad/s^2 / COEF_SCALE).
FD_STEP = 1e-6

#: Scale of the coefficients [rad/s^2]: the optimiser's variables are c / COEF_SCALE.
COEF_SCALE = 1.0

#: A constraint counts as met within this (normalised) violation.
FEAS_TOL = 1e-6

#: The model file's joint limits are constraints tightened by this fraction (rad for the
#: positions), so that a plan that meets them within FEAS_TOL keeps to the limits themselves.
LIMIT_MARGIN = 1e-4

#: A gradient batch whose base run keeps every joint's torque at least this fraction below
#: its limit in every window gives its perturbed runs the base's torque constraints (zero
#: gradient: the constraint is inactive within one step) instead of computing their torques;
#: the next iterate's base run measures them again, and a final run checks every row.
TORQUE_LAZY = 0.15

#: The default cap on the locked residual vibration, a fraction of the pseudo-inverse's
#: (``--max-residual``): the plan must leave at most 1 % of the plain method's vibration.
DEFAULT_MAX_RESIDUAL = 0.01

#: Continuation: SLSQP iterations of the stage without a speed bound.
STAGE_ITER = 40

#: A start stops ("stalled") when its best feasible objective improved by less than this
#: fraction over the last :data:`STALL_ITER` iterations.
STALL_RTOL = 1e-3
STALL_ITER = 10

#: Steps of the continuation that looks for the tightest feasible bound (an infeasible bound).
SUGGEST_STEPS = 4

#: The Pareto front's peak-speed bounds, as multiples of the pseudo-inverse's peak.
PARETO_FACTORS = (0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0)


# --------------------------------------------------------------------------------------------
# the shooting evaluator: the compiled loop on preallocated arrays, several threads
# --------------------------------------------------------------------------------------------
@dataclass
class Evaluation:
    """What one run gives the optimiser (SI units).

    Attributes:
        ok: the run completed (no divergence).
        res2: the locked-arm squared residual R^2 at the motion end [m^2].
        locked: the locked residual ``sum_i |J_delta P_i| a_i`` [m] (compare's column).
        rms2: mean square end-effector deflection over the motion [m^2] (NaN: not computed).
        peak: the peak joint speed over the run [rad/s].
        windows: each window's largest joint speed [rad/s].
        rest: the self-motion velocity ``B(q)^T q'`` just after the motion [rad/s].
        limits: the normalised joint-limit constraints (>= 0 when met) of the positions and
            accelerations.
        tau2: the mean square joint torque over the motion, ``sum_j tau_j^2`` [N^2 m^2]
            (NaN: not computed, :meth:`Shooter.measure_torque`).
        speed_limits: the joint-speed limits' constraints (>= 0 when met).
        torque_limits: the joint-torque limits' constraints (>= 0 when met).
    """

    ok: bool
    res2: float
    locked: float
    rms2: float
    peak: float
    windows: FloatArray
    rest: FloatArray
    limits: FloatArray
    tau2: float = math.nan
    speed_limits: FloatArray = field(default_factory=lambda: np.zeros(0))
    torque_limits: FloatArray = field(default_factory=lambda: np.zeros(0))


class Runs(Protocol):
    """What the nonlinear program reads of a shooter (:class:`Shooter`, or the spatial one).

    ``reference`` is the pseudo-inverse's run (zero coefficients), ``n_c`` the coefficients,
    ``k_end`` the motion end's row, ``lim`` the joint limits (``JointLimits.vectors``,
    tightened by :data:`LIMIT_MARGIN`), ``runs`` the runs made so far.
    """

    reference: Evaluation
    n_c: int
    k_end: int
    lim: dict[str, FloatArray]
    runs: int

    @property
    def n_rows(self) -> int:
        """The rows of a whole run."""
        ...

    def evaluate(self, coefs: Sequence[FloatArray], rows: int | None = None) -> list[Evaluation]:
        """One run per coefficient vector, its first ``rows`` rows (None: all)."""
        ...

    def gradient_batch(self, c: FloatArray, h: float, rows: int | None = None) -> list[Evaluation]:
        """The run at ``c`` and at ``c + h e_i`` for every coefficient i."""
        ...

    def measure_torque(self) -> None:
        """From now on, measure every run's mean square joint torque."""
        ...


def motion_rows(time: FloatArray, motion_end: float, dt: float) -> tuple[int, int, Any]:
    """A shooter's rows: the motion end's, a constraint window's length, the RMS samples'.

    The first row at the motion's end (within 1e-9 of it), :data:`WINDOW` in rows, and every
    :data:`RMS_STEP` from row 0 to the motion's end.
    """
    k_end = min(int(np.searchsorted(time, motion_end - 1e-9 * motion_end)), time.shape[0] - 1)
    window = max(1, int(round(WINDOW / dt)))
    return k_end, window, np.arange(0, k_end + 1, max(1, int(round(RMS_STEP / dt))))


def tightened(limits: JointLimits, n_q: int) -> dict[str, FloatArray]:
    """The joint limits as vectors (``JointLimits.vectors``) tightened by :data:`LIMIT_MARGIN`.

    Positions by the margin in rad, the rest by the fraction: a plan met within
    :data:`FEAS_TOL` keeps to the limits themselves.
    """
    return {
        k: v - LIMIT_MARGIN if k == "q_max" else v + LIMIT_MARGIN if k == "q_min" else
        v * (1.0 - LIMIT_MARGIN)
        for k, v in limits.vectors(n_q).items()
    }  # fmt: skip


def window_max(a: FloatArray, w: int) -> FloatArray:
    """The maximum of each block of ``w`` rows of a 1-D array (the last block may be short)."""
    n = a.shape[0]
    nb = -(-n // w)
    pad = np.full(nb * w, -np.inf)
    pad[:n] = a
    return pad.reshape(nb, w).max(axis=1)


class Shooter:
    """Runs the ``planned`` strategy for many coefficient vectors on the compiled loop.

    Each worker thread owns a copy of the arm's and the task's arrays and its own state arrays
    (numba counts references to an array atomically: threads sharing one would contend), so
    runs step in parallel; nothing is allocated per run but the results' small arrays.

    Args:
        cfg: the arm, task and settings (any strategy: it is replaced by ``planned``).
        knots: K, spline coefficients per self-motion direction (>= 4).
        threads: worker threads (default: the cores).
        rms: compute the RMS end-effector deflection of every run.
    """

    def __init__(
        self, cfg: Config, knots: int = DEFAULT_KNOTS, threads: int | None = None, rms: bool = True
    ) -> None:
        from flexarm import runner
        from flexarm.kinematics import jacobian

        if knots < 4:
            raise InvalidConfig(f"--knots must be >= 4, got {knots}", "knots", knots)
        self.cfg = cfg
        self.knots = int(knots)
        ref = runner.prepare(_with_strategy(cfg, {"name": "pseudoinverse"}), ())
        if ref.prescribed:
            raise InvalidConfig(
                "flexarm optimal needs an end-effector task (a joint-motion task has no "
                "self-motion)",
                "task.kind",
                "joint",
            )
        if ref.scheme.name not in ("paper", "rk4"):
            raise InvalidConfig(
                f"flexarm optimal needs a fixed-step compiled scheme (paper or rk4), got "
                f"{ref.scheme.name!r}",
                "simulation.scheme",
                ref.scheme.name,
            )
        model = ref.built.model
        self.n_q, self.n_f = int(model.n_q), int(model.n_f)
        if self.n_q < 3:
            raise InvalidConfig(
                f"flexarm optimal needs a redundant arm (>= 3 joints), this one has {self.n_q}",
                "arm.links",
                self.n_q,
            )
        self.n_d = self.n_q - 2
        self.motion_end = float(ref.task.motion_end)
        if not self.motion_end > 0:
            raise InvalidConfig("the task has no motion to plan (motion end 0)", "task", None)
        q0 = np.asarray(cfg.initial.q, dtype=float)
        self.basis: tuple[float, ...] = ()
        if self.n_q != 3:
            self.basis = tuple(float(v) for v in null_basis(entry(jacobian)(model, q0)).ravel())
        self.template = self.plan_config(np.zeros(self.n_d * self.knots))
        self.plan = runner.prepare(self.template, ())
        strategy = self.plan.strategy
        assert strategy is not None
        # where the coefficients lie in the plan's parameter vector
        self.coefficients = strategy.layout.slices(**strategy.slot_sizes(self.n_q, self.n_f))[
            "coefficients"
        ]
        self.n_c = self.n_d * self.knots
        time = self.plan.states.time
        self.dt = float(self.plan.settings.dt)
        self.k_end, self.window, self.rms_rows = motion_rows(time, self.motion_end, self.dt)
        self.want_rms = rms
        self.want_tau = False
        self.limits = cfg.limits
        self.lim = tightened(cfg.limits, self.n_q)
        self.threads = max(1, threads if threads is not None else (os.cpu_count() or 1))
        self._local = threading.local()
        self._pool = ThreadPoolExecutor(max_workers=self.threads)
        self.runs = 0
        self.sim_time = 0.0
        self.reference: Evaluation = self.evaluate([np.zeros(self.n_c)])[0]

    @property
    def n_rows(self) -> int:
        """The rows of a whole run."""
        return int(self.plan.rows)

    def close(self) -> None:
        """Stop the worker threads."""
        self._pool.shutdown(wait=True)

    def measure_torque(self) -> None:
        """From now on, measure every run's mean square joint torque (``Evaluation.tau2``)."""
        self.want_tau = True

    def __enter__(self) -> Shooter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def plan_config(self, coefficients: FloatArray) -> Config:
        """The model file of the plan: ``cfg`` with strategy ``planned`` and these coefficients."""
        strat: dict[str, Any] = {
            "name": "planned",
            "coefficients": [float(c) for c in coefficients],
            "horizon": self.motion_end,
        }
        if self.basis:
            strat["basis"] = list(self.basis)
        return _with_strategy(self.cfg, strat)

    def _workspace(self) -> Plan:
        # each thread steps its own copy of the plan (arm, task, parameters, state buffers)
        ws = getattr(self._local, "ws", None)
        if ws is None:
            ws = self._local.ws = self.plan.copy()
        return ws

    def _one(
        self,
        coefs: FloatArray,
        n1: int | None = None,
        n0: int = 0,
        prefix: Prefix | None = None,
        keep: bool = False,
    ) -> tuple[Evaluation, float, Prefix | None]:
        """One run of rows ``n0 .. n1 - 1``; rows ``0 .. n0`` copied from ``prefix`` first.

        ``keep``: also return a copy of the run's state arrays and torques (a prefix for
        other runs).
        """
        from flexarm.runner import advance

        ws = self._workspace()
        ws.inputs.law.params[self.coefficients] = coefs
        if n0 > 0:
            assert prefix is not None
            for dst, src in zip(ws.states, prefix.states, strict=True):
                dst[: n0 + 1] = src[: n0 + 1]
        T = self.plan.rows if n1 is None else int(n1)
        t0 = _time.perf_counter()
        out = advance(ws, n0, T)
        wall = _time.perf_counter() - t0
        local = self._local
        local.torques = None
        local.tau_part = prefix.tau_part if prefix is not None else None
        if n0 > 0 and prefix is not None and prefix.torques is not None:
            local.torques = (n0, prefix.torques)  # rows < n0 are the prefix's, bit for bit
        ev = self._measure(ws, out.stop, out.rows, T)
        snap = None
        if keep:
            got = local.torques
            tau = got[1] if got is not None and got[0] == 0 else None
            snap = Prefix(tuple(a[:T].copy() for a in ws.states), tau, None)
        return ev, wall, snap

    def _torques(self, ws: Plan, rows: int) -> FloatArray:
        """The run's joint torques of eq. (10) on rows ``0 .. rows - 1`` (T, n_R) [N m].

        Rows before a prefix's start are the prefix run's (its torques, computed once for a
        whole gradient batch); the rest are computed here.  Kept (per thread) for the run's
        other measures.
        """
        got = getattr(self._local, "torques", None)
        if got is not None and got[0] == 0 and got[1].shape[0] >= rows:
            return np.asarray(got[1][:rows])
        _, Q, QD, QDD, D, DD, _, _ = ws.states
        tau = np.empty((rows, self.n_q))
        n0 = 0
        if got is not None:
            n0 = min(int(got[0]), rows, got[1].shape[0])
            tau[:n0] = got[1][:n0]
        sl = slice(n0, rows)
        qdd = np.nan_to_num(QDD[sl])
        tau[sl] = torques_at(ws.inputs.law.model, Q[sl], QD[sl], qdd, D[sl], DD[sl])
        self._local.torques = (0, tau)
        return tau

    def _measure(self, ws: Plan, stop: int, rows: int, T: int) -> Evaluation:
        model = ws.inputs.law.model
        time, Q, QD, QDD, D, DD, _, _ = ws.states
        ok = stop == 0 and rows == T
        rows = max(1, min(rows, T))
        ke = min(self.k_end, rows - 1)
        amp, cw = locked_modes(model, Q[ke], D[ke], DD[ke])
        res2 = float(np.sum((cw * amp) ** 2))
        locked = float(np.sum(cw * amp))
        rms2 = math.nan
        if self.want_rms:
            rms2 = self._rms2(ws, rows)
        aqd = np.abs(QD[:rows])
        speed = aqd.max(axis=1)
        windows = window_max(speed, self.window)
        rest = self._rest(model, Q[min(ke + 1, rows - 1)], QD[min(ke + 1, rows - 1)])
        qd_lim, lim, tau_lim = self._limits(ws, rows, T)
        tau2 = self._tau2(ws, rows) if self.want_tau else math.nan  # after: its torques kept
        if not ok:  # a diverged run: mark every constraint violated, the objective large
            res2, rms2 = 1e6 * max(res2, 1e-12), 1e6
            windows = np.full(-(-T // self.window), 1e3)
        return Evaluation(
            ok, res2, locked, rms2, float(speed.max()), windows, rest, lim, tau2, qd_lim, tau_lim
        )

    def _rest(self, model: Any, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The self-motion velocity ``B(q)^T q'`` at a state, in ``planned``'s own directions.

        B is the unit cofactor vector for n_R = 3, ``N(q) E`` otherwise.
        """
        from flexarm.kinematics import jacobian

        J = jacobian(model, q)
        if not self.basis:
            return null_basis(J).T @ qd
        E = np.asarray(self.basis).reshape(self.n_q, self.n_d)
        N = np.eye(self.n_q) - np.linalg.pinv(J) @ J
        return (N @ E).T @ qd

    def _rms2(self, ws: Plan, rows: int) -> float:
        time, Q, QD, _, D, _, _, _ = ws.states
        if self.n_f == 0:
            return 0.0
        idx = self.rms_rows[self.rms_rows < rows]
        n = idx.shape[0]
        k = kinematics_at(
            ws.inputs.law.model, ws.inputs.law.task, False, time[idx], Q[idx], QD[idx], D[idx]
        )
        ee = np.sum((k["x_actual"] - k["x_nominal"]) ** 2, axis=1)
        t = time[idx]
        if n < 2 or t[-1] <= t[0]:
            return float(np.mean(ee))
        return float(np.trapezoid(ee, t) / (t[-1] - t[0]))

    def _tau2(self, ws: Plan, rows: int) -> float:
        """The mean square of ``sum_j tau_j^2`` over the motion (eq. (10), every 5 ms).

        The torque limits' check may have computed every row's torques already: then those
        rows, else only the sampled rows (the same numbers either way).
        """
        time, Q, QD, QDD, D, DD, _, _ = ws.states
        idx = self.rms_rows[self.rms_rows < rows]
        got = getattr(self._local, "torques", None)
        if got is not None and got[0] == 0 and got[1].shape[0] >= rows:
            tau = got[1][idx]
        else:
            qdd = np.nan_to_num(QDD[idx])
            tau = torques_at(ws.inputs.law.model, Q[idx], QD[idx], qdd, D[idx], DD[idx])
        sq = np.sum(tau**2, axis=1)
        t = time[idx]
        if idx.shape[0] < 2 or t[-1] <= t[0]:
            return float(np.mean(sq))
        return float(np.trapezoid(sq, t) / (t[-1] - t[0]))

    def _limits(self, ws: Plan, rows: int, T: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The joint limits as constraints (:func:`limit_constraints`) of the run in ``ws``.

        The torques are the base run's constraints where a gradient reuses them
        (:data:`TORQUE_LAZY`), else computed here (:meth:`_torques`).
        """
        if not self.limits.any:
            none = np.zeros(0)
            return none, none, none
        _, Q, QD, QDD, D, DD, _, _ = ws.states
        part: FloatArray | None = getattr(self._local, "tau_part", None)  # the base's
        return limit_constraints(
            self.lim, self.window, rows, T, Q, QD, QDD,
            part if part is not None else lambda: self._torques(ws, rows),
        )  # fmt: skip

    def evaluate(self, coefs: Sequence[FloatArray], rows: int | None = None) -> list[Evaluation]:
        """Run every coefficient vector (in rad/s^2), in parallel; one Evaluation each.

        ``rows``: run only the first ``rows`` rows (default: the whole run).
        """
        jobs = [np.ascontiguousarray(c, dtype=float) for c in coefs]
        out = list(self._pool.map(lambda c: self._one(c, rows), jobs))
        self.runs += len(jobs)
        self.sim_time += sum(w for _, w, _ in out)
        return [e for e, _, _ in out]

    def first_row(self, i: int) -> int:
        """The last row whose run does not depend on coefficient ``i`` (:func:`support_row`)."""
        return support_row(i, self.knots, self.motion_end, self.plan.states.time)

    def gradient_batch(self, c: FloatArray, h: float, rows: int | None = None) -> list[Evaluation]:
        """The run at ``c`` and at ``c + h e_i`` for every coefficient i (forward differences).

        The perturbed runs start from the base run's state at :meth:`first_row` instead of
        row 0 (their earlier rows are the base run's, bit for bit): on a clamped spline that
        halves the steps of a gradient.  They reuse the base run's torques on those rows, and
        its torque constraints altogether while it keeps :data:`TORQUE_LAZY` from every
        torque limit.
        """
        c = np.ascontiguousarray(c, dtype=float)
        base, wall, snap = self._one(c, rows, keep=True)
        assert snap is not None
        part = base.torque_limits
        if base.ok and part.size and float(part.min()) > TORQUE_LAZY:
            snap = snap._replace(tau_part=part)
        jobs = []
        for i in range(self.n_c):
            ci = c.copy()
            ci[i] += h
            jobs.append((ci, self.first_row(i)))
        out = list(self._pool.map(lambda j: self._one(j[0], rows, j[1], snap), jobs))
        self.runs += 1 + len(jobs)
        self.sim_time += wall + sum(w for _, w, _ in out)
        return [base] + [e for e, _, _ in out]


def support_row(i: int, knots: int, horizon: float, time: FloatArray) -> int:
    """The last row of a run on ``time`` that does not depend on ``planned``'s coefficient ``i``.

    Coefficient k of a direction (direction-major: ``k = i % knots``) enters s(t) from the
    knot ``max(k - 3, 0) h`` on (``h = horizon / (knots - 3)``, de Boor's local support), so
    every row before it is the same in a run that changes only this coefficient; two rows of
    margin (the step reads row n - 1, and RK4's stages reach t + dt).  A gradient's perturbed
    runs start there, from the base run's state (planar and spatial shooters).
    """
    k = i % knots
    t_k = max(k - 3, 0) * horizon / (knots - 3)
    n = int(np.searchsorted(time, t_k, side="left")) - 2
    return max(n, 0)


def limit_constraints(
    lim: Mapping[str, FloatArray],
    window: int,
    rows: int,
    T: int,
    Q: FloatArray,
    QD: FloatArray,
    QDD: FloatArray,
    torques: FloatArray | Callable[[], FloatArray],
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The joint limits as constraints (>= 0 when met): speeds, the rest, torques.

    One constraint per window of ``window`` rows and quantity, over every joint at once (the
    largest of the joints' normalised values, as the peak-speed bound), with the limits ``lim``
    (``JointLimits.vectors``) already tightened by :data:`LIMIT_MARGIN` so that a plan met within
    :data:`FEAS_TOL` keeps to the model file's limits themselves.  The speed limits are apart
    because a peak-speed bound below every joint's limit implies them
    (:meth:`Problem._vector` leaves them out), the torque limits because a gradient may reuse
    its base run's (:data:`TORQUE_LAZY`): ``torques`` is those constraints, or a callable
    that gives the run's joint torques (rows, n_R) [N m].  A run that stopped before row ``T``
    (``rows`` rows) has its missing windows violated (-1).
    """
    v = lim
    none = np.zeros(0)
    w = window
    nb = -(-T // w)

    def windows(margin: FloatArray) -> FloatArray:
        out = np.full(nb, -1.0)
        got = -window_max(-margin, w)[:nb]
        out[: got.shape[0]] = got
        return out

    def over(values: FloatArray, lim: FloatArray) -> list[FloatArray]:
        keep = np.isfinite(lim)
        if not keep.any():
            return []
        return [windows(1.0 - (np.abs(values[:, keep]) / lim[keep]).max(axis=1))]

    q = Q[:rows]
    parts: list[FloatArray] = []
    for sign, key in ((1.0, "q_max"), (-1.0, "q_min")):
        keep = np.isfinite(v[key])
        if keep.any():
            parts.append(windows(-(sign * (q - v[key]))[:, keep].max(axis=1)))
    parts += over(np.nan_to_num(QDD[:rows]), v["qdd"])
    if callable(torques):
        got = over(torques(), v["tau"]) if np.isfinite(v["tau"]).any() else []
        torque = got[0] if got else none
    else:
        torque = torques
    speed = over(QD[:rows], v["qd"])
    return (
        speed[0] if speed else none,
        np.concatenate(parts) if parts else none,
        torque,
    )


class Prefix(NamedTuple):
    """A base run's rows for the perturbed runs of a gradient batch (:meth:`Shooter._one`)."""

    states: tuple[FloatArray, ...]
    torques: FloatArray | None  # its joint torques, if a measure needed them
    tau_part: FloatArray | None = None  # its torque constraints, to reuse (TORQUE_LAZY)


def _with_strategy(cfg: Config, strategy: dict[str, Any]) -> Config:
    d = to_dict(cfg)
    d["strategy"] = copy.deepcopy(strategy)
    return from_dict(d, source=cfg.source)


# --------------------------------------------------------------------------------------------
# the nonlinear program
# --------------------------------------------------------------------------------------------
@dataclass
class Problem:
    """The NLP over the scaled coefficients (and z for a peak objective)."""

    shooter: Runs
    objective: str = "residual"
    bound: float | None = None  # rad/s
    rest: bool = False
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    #: cap on the locked residual R, as a fraction of the pseudo-inverse's (None: no cap)
    max_residual: float | None = None
    #: weight of the mean square joint torque (over the pseudo-inverse's) in the objective
    torque_weight: float = 0.0
    _cache: dict[bytes, tuple[Evaluation, FloatArray | None]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise InvalidConfig(
                f"--objective {self.objective!r} unknown; valid: {', '.join(OBJECTIVES)}",
                "objective",
                self.objective,
            )
        ref = self.shooter.reference
        self.res2_ref = max(ref.res2, 1e-30)
        self.locked_ref = max(ref.locked, 1e-15)
        self.rms2_ref = max(ref.rms2, 1e-30) if math.isfinite(ref.rms2) else 1.0
        self.peak_ref = max(ref.peak, 1e-9)
        self.qd_ref = self.peak_ref
        w = self.weights
        self.w_res, self.w_rms, self.w_peak = {
            "residual": (1.0, 0.0, 0.0),
            "rms": (0.0, 1.0, 0.0),
            "peak": (0.0, 0.0, 1.0),
            "weighted": (float(w[0]), float(w[1]), float(w[2])),
        }[self.objective]
        self.has_z = self.w_peak > 0
        self.n_c = self.shooter.n_c
        # a peak-speed bound at or below every joint's speed limit implies the limits
        qd_lim = self.shooter.lim["qd"]
        self.speed_implied = self.bound is not None and bool(np.all(self.bound <= qd_lim))
        # with rest the joints stay at rest after the first sample past the motion (s = 0 and
        # x''_c = 0 there, so q' = 0 gives q'' = 0): the runs stop at that sample, and only the
        # plan's own run (optimise) simulates the rest period
        sh = self.shooter
        self.rows: int | None = min(sh.k_end + 2, sh.n_rows) if self.rest else None
        if self.torque_weight > 0:
            sh.measure_torque()
        #: the pseudo-inverse on the problem's rows (its constraints' sizes, its torque): one
        #: run, unless the shooter's reference already is that
        fresh = self.rows is not None or self.torque_weight > 0
        self.zero = sh.evaluate([np.zeros(sh.n_c)], self.rows)[0] if fresh else sh.reference
        self.tau2_ref = max(self.zero.tau2, 1e-30) if self.torque_weight > 0 else 1.0

    @property
    def n_x(self) -> int:
        """The number of variables (the coefficients, and z for a peak objective)."""
        return self.n_c + (1 if self.has_z else 0)

    def coefs(self, x: FloatArray) -> FloatArray:
        """The coefficients [rad/s^2] of the variables x."""
        return np.asarray(x[: self.n_c], dtype=float) * COEF_SCALE

    def x_of(self, coefs: FloatArray) -> FloatArray:
        """Scaled variables of a coefficient vector (z: the run's own normalised peak)."""
        x = np.asarray(coefs, dtype=float) / COEF_SCALE
        if self.has_z:
            ev = self.shooter.evaluate([np.asarray(coefs, dtype=float)], self.rows)[0]
            x = np.concatenate((x, [ev.peak / self.peak_ref]))
        return x

    def _vector(self, ev: Evaluation) -> FloatArray:
        """[objective without z, inequalities without z, equalities] of a run."""
        f = 0.0
        if self.w_res:
            f += self.w_res * ev.res2 / self.res2_ref
        if self.w_rms:
            f += self.w_rms * ev.rms2 / self.rms2_ref
        if self.torque_weight > 0:
            f += self.torque_weight * ev.tau2 / self.tau2_ref
        parts = [np.array([f])]
        if self.bound is not None:
            parts.append(1.0 - ev.windows / self.bound)
        if self.has_z:
            parts.append(-ev.windows / self.peak_ref)  # + z
        if not self.speed_implied:
            parts.append(ev.speed_limits)
        parts += [ev.limits, ev.torque_limits]
        if self.max_residual is not None:  # R <= cap R_ref (the locked residual), normalised
            parts.append(np.array([1.0 - ev.locked / (self.max_residual * self.locked_ref)]))
        if self.rest:
            parts.append(ev.rest / self.qd_ref)
        return np.concatenate(parts)

    def _sizes(self, ev: Evaluation) -> tuple[int, int, int, int]:
        nb = ev.windows.shape[0] if self.bound is not None else 0
        nz = ev.windows.shape[0] if self.has_z else 0
        nl = ev.limits.shape[0] + ev.torque_limits.shape[0]
        nl += 1 if self.max_residual is not None else 0
        nl += 0 if self.speed_implied else ev.speed_limits.shape[0]
        return nb, nz, nl, ev.rest.shape[0] if self.rest else 0

    def at(self, x: FloatArray, grad: bool = False) -> tuple[Evaluation, FloatArray, Any]:
        """The run at x, its vector and (with ``grad``) the vector's Jacobian in x's coefs."""
        key = np.asarray(x, dtype=float).tobytes()
        hit = self._cache.get(key)
        if hit is not None and (hit[1] is not None or not grad):
            ev, jac = hit
            return ev, self._vector(ev), jac
        c = self.coefs(x)
        if grad:
            h = FD_STEP
            evs = self.shooter.gradient_batch(c, h * COEF_SCALE, self.rows)
            ev = evs[0]
            v0 = self._vector(ev)
            jac = np.stack([(self._vector(e) - v0) / h for e in evs[1:]], axis=1)
        else:
            ev = hit[0] if hit is not None else self.shooter.evaluate([c], self.rows)[0]
            jac = None
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[key] = (ev, jac)
        return ev, self._vector(ev), jac

    # the SLSQP callables -------------------------------------------------------------------
    def fun(self, x: FloatArray) -> float:
        """The objective."""
        _, v, _ = self.at(x)
        return float(v[0] + (self.w_peak * x[-1] if self.has_z else 0.0))

    def jac(self, x: FloatArray) -> FloatArray:
        """The objective's gradient (forward differences, one batch of runs)."""
        _, _, J = self.at(x, grad=True)
        g = np.zeros(self.n_x)
        g[: self.n_c] = J[0]
        if self.has_z:
            g[-1] = self.w_peak
        return g

    def _split(self, ev: Evaluation, v: FloatArray) -> tuple[slice, slice, slice]:
        nb, nz, nl, ne = self._sizes(ev)
        i0 = 1
        ineq = slice(i0, i0 + nb + nz + nl)
        eq = slice(i0 + nb + nz + nl, i0 + nb + nz + nl + ne)
        zs = slice(i0 + nb, i0 + nb + nz)
        return ineq, eq, zs

    def ineq(self, x: FloatArray) -> FloatArray:
        """The inequality constraints (>= 0 when met)."""
        ev, v, _ = self.at(x)
        ineq, _, zs = self._split(ev, v)
        out = v[ineq].copy()
        if self.has_z:
            out[zs.start - ineq.start : zs.stop - ineq.start] += x[-1]
        return out

    def ineq_jac(self, x: FloatArray) -> FloatArray:
        """Their Jacobian."""
        ev, v, J = self.at(x, grad=True)
        ineq, _, zs = self._split(ev, v)
        out = np.zeros((ineq.stop - ineq.start, self.n_x))
        out[:, : self.n_c] = J[ineq]
        if self.has_z:
            out[zs.start - ineq.start : zs.stop - ineq.start, -1] = 1.0
        return out

    def eq(self, x: FloatArray) -> FloatArray:
        """The equality constraints (the rest at the end)."""
        ev, v, _ = self.at(x)
        _, eq, _ = self._split(ev, v)
        return v[eq].copy()

    def eq_jac(self, x: FloatArray) -> FloatArray:
        """Their Jacobian."""
        ev, v, J = self.at(x, grad=True)
        _, eq, _ = self._split(ev, v)
        out = np.zeros((eq.stop - eq.start, self.n_x))
        out[:, : self.n_c] = J[eq]
        return out

    def violation(self, x: FloatArray) -> float:
        """The largest normalised constraint violation at x (0: feasible)."""
        g = self.ineq(x)
        e = self.eq(x)
        worst = float(max(0.0, -g.min())) if g.size else 0.0
        if e.size:
            worst = max(worst, float(np.abs(e).max()))
        ev = self.at(x)[0]
        return worst if ev.ok else math.inf

    def feasible_but_bound(self, x: FloatArray) -> bool:
        """True if the run at x meets every constraint but the peak-speed bound.

        Its peak joint speed is then a bound that a plan is known to meet (the smallest one
        seen is suggested when the asked bound is infeasible).
        """
        ev, v, _ = self.at(x)
        if not ev.ok:
            return False
        nb, nz, nl, ne = self._sizes(ev)
        other = v[1 + nb + nz : 1 + nb + nz + nl]
        rest = v[1 + nb + nz + nl : 1 + nb + nz + nl + ne]
        tol = FEAS_TOL * 10
        return bool(np.all(other >= -tol) and np.all(np.abs(rest) <= tol))

    def constraints(self) -> list[dict[str, Any]]:
        """The constraints in scipy's form."""
        nb, nz, nl, ne = self._sizes(self.zero)
        cons: list[dict[str, Any]] = []
        if nb + nz + nl:
            cons.append({"type": "ineq", "fun": self.ineq, "jac": self.ineq_jac})
        if ne:
            cons.append({"type": "eq", "fun": self.eq, "jac": self.eq_jac})
        return cons


# --------------------------------------------------------------------------------------------
# starts, the optimisation, the plan
# --------------------------------------------------------------------------------------------
def knot_vector(K: int, horizon: float) -> FloatArray:
    """The clamped uniform cubic knot vector of ``planned`` (K coefficients over [0, horizon])."""
    return np.concatenate(([0.0] * 3, np.linspace(0.0, horizon, K - 2), [horizon] * 3))


def fit_self_motion(
    result: Any, knots: int, horizon: float, basis: FloatArray | None
) -> FloatArray:
    """The spline coefficients that fit a run's self-motion ``s(t) = B(q)^+ q''`` on [0, horizon).

    ``B(q)`` is ``planned``'s direction (the unit cofactor vector, or ``N(q) E``).
    """
    from scipy.interpolate import BSpline

    from flexarm.kinematics import jacobian

    model = arm_of(result).model
    t = np.asarray(result.time, dtype=float)
    q = np.asarray(result["q"], dtype=float)
    qdd = np.asarray(result["qdd"], dtype=float)
    keep = (t < horizon * (1 - 1e-10)) & np.all(np.isfinite(qdd), axis=1)
    t, q, qdd = t[keep], q[keep], qdd[keep]
    nq = q.shape[1]
    nd = nq - 2
    s = np.zeros((t.shape[0], nd))
    for k in range(t.shape[0]):
        J = jacobian(model, q[k])
        if basis is None:
            B = null_basis(J)
        else:
            Jp = np.linalg.pinv(J)
            B = (np.eye(nq) - Jp @ J) @ basis
        s[k] = np.linalg.lstsq(B, qdd[k], rcond=None)[0]
    Bm = BSpline.design_matrix(t, knot_vector(knots, horizon), 3).toarray()
    c = np.linalg.lstsq(Bm, s, rcond=None)[0]  # (K, nd)
    return np.ascontiguousarray(c.T.ravel())


@dataclass
class StartOutcome:
    """One start's end point."""

    name: str
    coefficients: FloatArray
    objective: float
    violation: float
    iterations: int
    message: str


@dataclass
class OptimalPlan:
    """What :func:`optimise` found.

    Attributes:
        config: the plan as a model file (strategy ``planned`` with the coefficients).
        coefficients: the spline coefficients [rad/s^2] (direction-major).
        result: the plan's Result (through :func:`flexarm.runner.run_config`).
        objective: the normalised objective (1: the pseudo-inverse's value).
        violation: the largest normalised constraint violation (0: feasible).
        bound: the peak joint speed bound [rad/s] (None: unbounded).
        starts: every start's end point.
        history: one dict per iteration (start, iteration, objective, violation, runs, time).
        table: compare's rows of the plan, ``pseudoinverse`` and ``weighted``.
        wall: the optimisation's wall time [s]; runs: simulations; sim_time: their loop time.
    """

    config: Config
    coefficients: FloatArray
    result: Any
    objective: float
    violation: float
    bound: float | None
    rest: bool
    objective_name: str
    knots: int
    starts: list[StartOutcome]
    history: list[dict[str, Any]]
    table: pd.DataFrame
    wall: float
    runs: int
    sim_time: float
    status: str = "feasible"
    violated: str = ""
    interrupted: bool = False
    #: the cap on the locked residual, a fraction of the pseudo-inverse's (None: no cap)
    max_residual: float | None = None
    #: when infeasible: the tightest peak-speed bound [rad/s] at which a plan met every
    #: constraint (:func:`tightest_bound`; None: none found)
    suggested_bound: float | None = None

    @property
    def feasible(self) -> bool:
        """True if the plan meets its constraints (peak-speed bound, rest at the end)."""
        return self.status == "feasible"


Report = Callable[[dict[str, Any]], None]


def violations(
    row: Mapping[str, Any],
    bound: float | None,
    rest: bool,
    max_residual: float | None = None,
    ref: Mapping[str, Any] | None = None,
    after: str = "one second after the motion",
) -> list[str]:
    """The constraints a plan's compare row breaks, each with by how much.

    ``max_residual``: the cap on the locked residual as a fraction of ``ref``'s (the
    pseudo-inverse's compare row); ``after``: when ``qd_after_1s_deg_s`` was read.
    """
    out = []
    if max_residual is not None and ref is not None:
        cap = max_residual * float(ref.get("locked_residual_mm", math.nan))
        got = float(row.get("locked_residual_mm", math.nan))
        if math.isfinite(cap) and not got <= cap * (1 + 1e-2):
            out.append(
                f"locked residual {got:.3g} mm against the cap {cap:.3g} mm "
                f"({100 * max_residual:g} % of the pseudo-inverse's)"
            )
    peak = float(row.get("peak_qd_deg_s", math.nan))
    if bound is not None and math.isfinite(bound):
        b = math.degrees(bound)
        if not peak <= b * (1 + 1e-3):
            out.append(
                f"peak joint speed {peak:.4g} deg/s against the bound {b:.4g} deg/s "
                f"({100 * (peak / b - 1):+.3g} %)"
            )
    end = float(row.get("qd_after_1s_deg_s", math.nan))
    if rest and math.isfinite(end) and end > 1.0:
        out.append(f"the joints still turn {end:.3g} deg/s {after} (rest)")
    return out


def _greedy(cfg: Config, names: Sequence[str]) -> dict[str, Any]:
    from flexarm.runner import run_config
    from flexarm.studies.common import strategy_config

    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        for name in names:
            out[name] = run_config(strategy_config(cfg, name), case_label=name)
    return out


def rank_outcome(o: StartOutcome) -> tuple[bool, float]:
    """Order of end points: the feasible ones by objective, then the others by violation."""
    bad = not o.violation <= FEAS_TOL * 10
    return bad, o.violation if bad else o.objective


def _start_point(st: str | FloatArray, sh: Shooter, greedy: dict[str, Any]) -> FloatArray:
    """A start's coefficients: ``"zero"``, ``"weighted"`` (its self-motion fitted) or a vector."""
    if isinstance(st, str):
        if st == "zero":
            return np.zeros(sh.n_c)
        if st == "weighted":
            return fit_self_motion(
                greedy["weighted"], sh.knots, sh.motion_end,
                np.asarray(sh.basis).reshape(sh.n_q, sh.n_d) if sh.basis else None,
            )  # fmt: skip
        raise InvalidConfig(f"unknown start {st!r}", "starts", st)
    return np.asarray(st, dtype=float)


@dataclass
class SearchRun:
    """What the starts of one optimisation share: its clock, its log, every iterate seen."""

    sh: Runs
    greedy: dict[str, Any]
    ftol: float
    progress: Report | None
    t_start: float
    runs0: int
    history: list[dict[str, Any]] = field(default_factory=list)
    #: (label, x, iteration) of every iterate, for an interrupted optimisation
    seen: list[tuple[str, FloatArray, int]] = field(default_factory=list)
    #: the smallest peak joint speed [rad/s] of an iterate that met every other constraint,
    #: and that iterate's coefficients
    best_peak: float = math.inf
    best_peak_c: FloatArray | None = None


def _solve(
    run: SearchRun, prob: Problem, starts: Sequence[tuple[str, FloatArray]], maxiter: int
) -> list[StartOutcome]:
    """SLSQP from each start on one problem; each start's best feasible iterate.

    A start ends at SLSQP's own test (``ftol``), at ``maxiter`` iterations, or when its best
    feasible objective improved by less than :data:`STALL_RTOL` (relative) over the last
    :data:`STALL_ITER` iterations ("stalled"): the objectives other than ``residual`` creep
    on for hundreds of iterations by a few per mille.  Its outcome is the best feasible
    iterate seen (SLSQP's iterates are not all feasible, and its last one is not always the
    best), else its last point.
    """
    from scipy.optimize import minimize

    stage = "no bound" if prob.bound is None else f"{math.degrees(prob.bound):.4g} deg/s"
    outcomes = []
    for label, c0 in starts:
        x0 = prob.x_of(c0)
        it = [0]
        best: list[Any] = [math.inf, None]  # objective and x of the best feasible iterate
        track: list[float] = []
        stalled = [False]

        def callback(
            xk: FloatArray, label: str = label, it: list[int] = it, best: list[Any] = best,
            track: list[float] = track, stalled: list[bool] = stalled,
        ) -> None:  # fmt: skip
            it[0] += 1
            f, v = prob.fun(xk), prob.violation(xk)
            info = {
                "start": label,
                "bound": stage,
                "iteration": it[0],
                "objective": f,
                "violation": v,
                "runs": run.sh.runs - run.runs0,
                "elapsed_s": _time.perf_counter() - run.t_start,
            }
            run.history.append(info)
            run.seen.append((label, np.array(xk, dtype=float), it[0]))
            ev = prob.at(xk)[0]
            if prob.feasible_but_bound(xk) and ev.peak < run.best_peak:
                run.best_peak, run.best_peak_c = ev.peak, prob.coefs(xk)
            if v <= FEAS_TOL * 10 and f < best[0]:
                best[:] = [f, np.array(xk, dtype=float)]
            track.append(best[0])
            if run.progress is not None:
                run.progress(info)
            if len(track) > STALL_ITER and math.isfinite(track[-1]):
                if track[-1 - STALL_ITER] - track[-1] <= STALL_RTOL * abs(track[-1]):
                    stalled[0] = True
                    raise StopIteration

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = minimize(
                prob.fun, x0, jac=prob.jac, method="SLSQP",
                constraints=prob.constraints(), callback=callback,
                options={"maxiter": maxiter, "ftol": run.ftol},
            )  # fmt: skip
        x = np.asarray(res.x, dtype=float)
        f, v = prob.fun(x), prob.violation(x)
        if best[1] is not None and (v > FEAS_TOL * 10 or best[0] < f):
            x, f, v = best[1], best[0], prob.violation(best[1])
        if stalled[0]:
            message = (
                f"stalled: the objective improved by less than {100 * STALL_RTOL:g} % in "
                f"{STALL_ITER} iterations"
            )
        elif it[0] >= maxiter:
            message = f"iteration limit ({maxiter})"
        else:
            message = str(res.message)
        outcomes.append(StartOutcome(f"{label} @ {stage}", prob.coefs(x), f, v, it[0], message))
    return outcomes


def tightest_bound(run: SearchRun, make: Callable[[float], Problem], bound: float) -> float | None:
    """The tightest peak-speed bound [rad/s] above ``bound`` at which a plan was found.

    Called when ``bound`` is infeasible: from the slowest plan seen that meets every other
    constraint (its peak P), a continuation down the bounds ``P r^k`` (``r`` such that
    :data:`SUGGEST_STEPS` steps reach ``bound``), each warm-started from the last feasible
    plan, at most :data:`STAGE_ITER` iterations each; it stops at the first bound with no
    feasible plan.  None if no plan met the other constraints.
    """
    if run.best_peak_c is None or not math.isfinite(run.best_peak):
        return None
    best, warm = run.best_peak, run.best_peak_c
    r = (bound / best) ** (1.0 / SUGGEST_STEPS)
    for _ in range(1, SUGGEST_STEPS):  # the last step would be the bound itself
        b = best * r
        got = min(_solve(run, make(b), [("towards the bound", warm)], STAGE_ITER), key=rank_outcome)
        if not got.violation <= FEAS_TOL * 10:
            break
        best, warm = b, got.coefficients
    return best


def search(
    run: SearchRun,
    prob: Problem,
    make: Callable[[float | None], Problem],
    named: Sequence[tuple[str, FloatArray]],
    maxiter: int,
    continuation: bool = True,
    restart: bool = True,
) -> tuple[list[StartOutcome], bool]:
    """Every start's end point on ``prob`` (at its bound), and whether it was interrupted.

    With ``continuation`` and a bound, the problem without it (``make(None)``) is solved
    first from ``named`` (at most :data:`STAGE_ITER` iterations), and its best end point starts
    the bounded problem (with ``restart``, ``named`` too).  Interrupted (Ctrl-C), every
    iterate seen is an outcome against ``prob``.
    """
    outcomes: list[StartOutcome] = []
    try:
        first = list(named)
        if continuation and prob.bound is not None:
            found = _solve(run, make(None), named, min(STAGE_ITER, maxiter))
            warm = min(found, key=rank_outcome)
            first = [("continued", warm.coefficients)] + (list(named) if restart else [])
        outcomes += _solve(run, prob, first, maxiter)
    except KeyboardInterrupt:
        if not run.seen and not outcomes:
            raise
        outcomes += [
            StartOutcome(label, prob.coefs(x), prob.fun(x), prob.violation(x), n, "interrupted")
            for label, x, n in run.seen  # each iterate, against the asked problem
        ]
        return outcomes, True
    return outcomes, False


def warn_interrupted(iterations: int, status: str) -> None:
    """Warn (at the optimiser's caller) that a plan is the best iterate of an interrupted run."""
    warnings.warn(
        f"optimal: interrupted after {iterations} iterations; the plan is the best iterate so "
        f"far ({status})",
        FlexarmWarning,
        stacklevel=3,
    )


def speed_bound(peak_speed: float | None, reference_peak: float) -> float | None:
    """The peak-speed bound [rad/s] of ``peak_speed`` [deg/s] (None: no bound).

    ``peak_speed`` None (the default) is the pseudo-inverse's peak ``reference_peak``
    [rad/s]; ``inf`` is no bound.
    """
    if peak_speed is None:
        return reference_peak
    return math.radians(float(peak_speed)) if math.isfinite(peak_speed) else None


def residual_cap(max_residual: float | None) -> float | None:
    """The cap on the locked residual (a fraction of the pseudo-inverse's), checked; None: none.

    ``inf`` is no cap (None); otherwise a number in (0, 10].
    """
    from flexarm._validate import check_real

    if max_residual is None or max_residual == math.inf:
        return None
    check_real(max_residual, "--max-residual", gt=0, le=10, unit="or inf: no cap")
    return float(max_residual)


def check_settings(
    peak_speed: float | None,
    weights: Sequence[float] = (1.0, 1.0, 1.0),
    maxiter: int = 100,
    ftol: float = 1e-7,
) -> None:
    """Raise InvalidConfig for a bound, weight or stopping setting the optimiser cannot honour.

    A peak-speed bound is a number > 0 [deg/s] or inf (none): a NaN bound is not "none" and a
    negative one cannot be met.  The weights are three finite numbers >= 0, not all zero.
    """
    from flexarm._validate import check_int, check_real, check_vector

    if peak_speed is not None and peak_speed != math.inf:
        check_real(peak_speed, "--peak-speed", gt=0, unit="deg/s, or inf: no bound")
    w = check_vector(weights, "--weights", 3, ge=0)
    if not any(w):
        raise InvalidConfig("--weights must not all be 0, got 0,0,0", "weights", tuple(weights))
    check_int(maxiter, "--maxiter", ge=1)
    check_real(ftol, "--ftol", gt=0)


def optimise(
    cfg: Config,
    objective: str = "residual",
    peak_speed: float | None = None,
    rest: bool = False,
    knots: int = DEFAULT_KNOTS,
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0),
    starts: Sequence[str | FloatArray] = ("zero", "weighted"),
    maxiter: int = 100,
    ftol: float = 1e-7,
    threads: int | None = None,
    progress: Report | None = None,
    shooter: Shooter | None = None,
    greedy: dict[str, Any] | None = None,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
    continuation: bool = True,
    restart: bool = True,
    torque_weight: float = 0.0,
) -> OptimalPlan:
    """Optimise the self-motion over the whole motion (module docstring).

    With a peak-speed bound and ``continuation`` (the default), the problem is solved twice:
    first without the bound (``starts``, at most :data:`STAGE_ITER` iterations), then with it,
    warm-started from that plan (and, with ``restart``, from ``starts`` again); the best
    feasible end point wins.  On the paper's arm the direct starts at a tight bound end in a
    worse family of local optima (docs/optimal.md, "Continuation").

    Args:
        cfg: arm, task and settings.
        objective: ``residual``, ``rms``, ``peak`` or ``weighted``.
        peak_speed: bound on every joint's speed [deg/s]; None: the pseudo-inverse's peak;
            ``math.inf``: no bound.
        rest: the joints at rest at the motion's end.
        knots: K, spline coefficients per self-motion direction.
        weights: ``(w_res, w_rms, w_peak)`` of the ``weighted`` objective.
        starts: ``"zero"``, ``"weighted"`` (its self-motion fitted) or coefficient vectors.
        maxiter: SLSQP iterations per start at the asked bound.
        ftol: SLSQP's precision goal on the (normalised) objective.
        threads: worker threads (default: the cores).
        progress: called once per iteration with a dict (start, bound, iteration, objective,
            violation, runs, elapsed).
        shooter: a :class:`Shooter` to reuse (the Pareto front shares one).
        greedy: results of ``pseudoinverse`` and ``weighted`` already run (else they are run).
        max_residual: cap on the locked residual vibration, as a fraction of the
            pseudo-inverse's (default :data:`DEFAULT_MAX_RESIDUAL`; None or inf: no cap), a
            constraint for every objective.
        continuation: solve without the bound first (above).
        restart: with continuation, also run ``starts`` at the asked bound.
        torque_weight: adds ``torque_weight`` times the mean square joint torque over the
            motion, over the pseudo-inverse's, to every objective (0: torque not weighed).

    Returns:
        The :class:`OptimalPlan`.
    """
    from flexarm.runner import run_config
    from flexarm.studies.common import row_of

    check_settings(peak_speed, weights, maxiter, ftol)
    from flexarm._validate import check_real

    check_real(torque_weight, "--torque-weight", ge=0)
    max_residual = residual_cap(max_residual)
    t_start = _time.perf_counter()
    own = shooter is None
    sh = shooter if shooter is not None else Shooter(cfg, knots, threads, rms=True)
    try:
        if greedy is None:
            greedy = _greedy(cfg, ("pseudoinverse", "weighted"))
        run = SearchRun(sh, greedy, ftol, progress, t_start, sh.runs)
        sim0 = sh.sim_time
        bound = speed_bound(peak_speed, sh.reference.peak)
        w = (float(weights[0]), float(weights[1]), float(weights[2]))

        def make(b: float | None) -> Problem:
            return Problem(sh, objective, b, rest, w, max_residual, torque_weight)

        prob = make(bound)
        named = [
            (st if isinstance(st, str) else f"start {k + 1}", _start_point(st, sh, greedy))
            for k, st in enumerate(starts)
        ]
        outcomes, interrupted = search(run, prob, make, named, maxiter, continuation, restart)
        best = min(outcomes, key=rank_outcome)
        plan_cfg = sh.plan_config(best.coefficients)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)
            result = run_config(plan_cfg, case_label="optimal")
        wall = _time.perf_counter() - t_start
        rows = {"optimal": row_of(result, wall)}
        for name in ("pseudoinverse", "weighted"):
            rows[name] = row_of(greedy[name], math.nan)
        table = pd.DataFrame.from_dict(rows, orient="index")
        broken = violations(rows["optimal"], bound, rest, max_residual, rows["pseudoinverse"])
        if result.status != "completed":
            broken.append(f"its run: {result.status} ({result.attrs.get('stop_reason', '')})")
        elif result.attrs.get("limit_exceeded"):  # limits.on_exceed = "warn": it ran on
            broken.append(f"the joint limits: {result.attrs['limit_exceeded']}")
        status = "infeasible" if broken else "feasible"
        suggested = None
        if broken and bound is not None and not interrupted:
            suggested = tightest_bound(run, make, bound)
        result.annotate(plan_status=status, plan_violation="; ".join(broken))
        if interrupted:
            warn_interrupted(len(run.history), status)
        if broken:
            violated = "; ".join(broken)
            hint = "more --maxiter, a looser --max-residual or --peak-speed, or no --rest"
            if suggested is not None:
                hint = (
                    f"the tightest bound at which a plan met every other constraint was "
                    f"{math.degrees(suggested):.4g} deg/s: try --peak-speed "
                    f"{math.ceil(math.degrees(suggested) * 10) / 10:g}"
                )
            warnings.warn(
                f"optimal: no start found a plan that meets its constraints; the best one breaks "
                f"{violated}. It is not a solution: {hint}",
                FlexarmWarning,
                stacklevel=2,
            )
        return OptimalPlan(
            plan_cfg, best.coefficients, result, best.objective, best.violation, bound, rest,
            objective, sh.knots, outcomes, run.history, table, wall, sh.runs - run.runs0,
            sh.sim_time - sim0, status, "; ".join(broken), interrupted, max_residual, suggested,
        )  # fmt: skip
    finally:
        if own:
            sh.close()


def with_feedback(
    plan: OptimalPlan,
    xi_fb: float = PlanFeedback.xi_fb,
    lam: float = PlanFeedback.lam,
    w_v: float = PlanFeedback.w_v,
    k_fb: float = PlanFeedback.k_fb,
    tm_lead: float = PlanFeedback.tm_lead,
    tm_ramp: float = PlanFeedback.tm_ramp,
) -> Config:
    """The plan as strategy ``plan_feedback``: its self-motion plus feedback on the deviation.

    The reference is the plan's own run (its flexural and joint rates at every sample), so on
    the plant the plan was made for the feedback stays at zero
    (:mod:`flexarm.strategies.plan_feedback`; the defaults are the strategy's).  ``tm_lead >
    0`` (the default, 1 s) adds the terminal-manifold reference from ``tm_lead`` seconds
    before the plan's horizon, recorded by one more run of the plan on its own plant
    (:func:`terminal_reference`); 0 leaves the plan's rates alone as the reference (with
    ``xi_fb=6``, the former default: docs/optimal.md, "Plan plus feedback").  ``k_fb`` adds
    the modal displacement deviation (``ref_d``, the plan's flexural displacements).
    Put the result on another plant with :func:`flexarm.config.apply_overrides` (or ``--set``).
    """
    res = plan.result
    strat = feedback_table(to_dict(plan.config)["strategy"], res.time, res["qd"], res["phi"],
                           res["phid"], xi_fb, lam, w_v, k_fb)  # fmt: skip
    cfg = _with_strategy(plan.config, strat)
    if tm_lead > 0 and np.asarray(res["phid"]).shape[1] > 0:
        strat.update(tm_lead=float(tm_lead), tm_ramp=float(tm_ramp))
        strat["ref_tm"] = list(terminal_reference(_with_strategy(plan.config, strat)))
        cfg = _with_strategy(plan.config, strat)
    return cfg


def feedback_table(
    plan: Mapping[str, Any],
    time: ArrayLike,
    qd: ArrayLike,
    phi: ArrayLike,
    phid: ArrayLike,
    xi_fb: float,
    lam: float,
    w_v: float,
    k_fb: float,
) -> dict[str, Any]:
    """The ``plan_feedback`` table of a plan without its terminal manifold (planar or spatial).

    ``plan``: the plan's ``planned`` table (``coefficients``, ``horizon``, ``basis``); the
    references: its own run's time [s], joint rates [rad/s], flexural coordinates [m] and
    rates [m/s], one row per sample (:func:`with_feedback`).
    """
    t = np.asarray(time, dtype=float)
    strat: dict[str, Any] = {
        "name": "plan_feedback",
        "coefficients": plan.get("coefficients", []),
        "horizon": plan.get("horizon", 0.0),
        "xi_fb": float(xi_fb),
        "lam": float(lam),
        "ref_dt": float(t[1] - t[0]) if t.size > 1 else 0.0,
        "ref_dd": [float(v) for v in np.asarray(phid, dtype=float).ravel()],
        "w_v": float(w_v),
        "ref_qd": [float(v) for v in np.asarray(qd, dtype=float).ravel()],
    }
    if k_fb > 0:
        strat["k_fb"] = float(k_fb)
        strat["ref_d"] = [float(v) for v in np.asarray(phi, dtype=float).ravel()]
    if plan.get("basis"):
        strat["basis"] = plan["basis"]
    return strat


@dataclass(frozen=True)
class _TerminalRecorder(PlanFeedback):
    """The plan alone (``planned`` and ``settle``), recording ``P z``, ``P z'`` at each sample.

    Each sample keeps the last evaluation at its time: the accepted state's (a scheme's later
    stage at the same time, RK4's next row's first, comes after its predictor's).  A sample no
    evaluation fell on (an adaptive scheme's) keeps the last evaluation nearest it.
    """

    @functools.cached_property
    def recorded(self) -> dict[int, FloatArray]:
        """Rows by sample index, evaluated at the sample's time (filled as the run steps)."""
        return {}

    @functools.cached_property
    def nearby(self) -> dict[int, FloatArray]:
        """Rows by sample index, evaluated between samples (the nearest sample's)."""
        return {}

    def self_motion(self, step: StepContext) -> SelfMotion:
        ff = self.plan.self_motion(step).eps1
        x = step.t / self.ref_dt
        k = int(round(x))
        z, zd = terminal_manifold(step, ff, self.horizon)
        # a sample, or a stage between two (RK4's midpoints, an adaptive scheme's steps)
        where = self.recorded if abs(x - k) < 1e-6 else self.nearby
        where[k] = np.concatenate((step.P @ z, step.P @ zd))
        eps = ff
        if self.settle > 0 and step.t >= self.horizon:
            eps = eps - np.asarray(step.qd) / self.settle
        return SelfMotion(eps, {"eps1_norm": float(np.linalg.norm(eps)), "feedback_norm": 0.0})

    def rows(self) -> tuple[float, ...]:
        """``ref_tm``: the recorded rows every ``ref_dt`` from t = 0 to the horizon.

        A sample the run did not reach holds the one before.
        """
        rows = {**self.nearby, **self.recorded}
        if not rows:
            return ()
        out, last = [], rows[min(rows)]
        for i in range(int(round(self.horizon / self.ref_dt)) + 1):
            last = rows.get(i, last)
            out.append(last)
        return tuple(float(v) for v in np.concatenate(out))


def terminal_reference(config: Config) -> tuple[float, ...]:
    """``ref_tm`` of a ``plan_feedback`` config: its plan run once on the config's own plant.

    Rows of ``P z``, ``P z'`` (:func:`flexarm.strategies.plan_feedback.terminal_manifold`)
    every ``ref_dt`` from t = 0 to the plan's horizon.
    """
    from flexarm.runner import advance, prepare

    rec = terminal_recorder(config.strategy.params)
    plan = prepare(config, ())
    rec.bind(plan.inputs.law.model.n_q, plan.inputs.law.model.n_f)
    advance(dataclasses.replace(plan, strategy=rec))
    return rec.rows()


def terminal_recorder(params: Mapping[str, Any]) -> _TerminalRecorder:
    """The plan of a ``plan_feedback`` table alone, as a strategy that records ``ref_tm``.

    Run it on the plan's own plant (any scheme or arm: :func:`terminal_reference`, the
    spatial :func:`flexarm.spatial.optimal.with_feedback`), then read
    :meth:`_TerminalRecorder.rows`.
    """
    names = {f.name for f in dataclasses.fields(PlanFeedback)}
    kw: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in params.items() if k in names
    }
    return _TerminalRecorder(**kw)


def write_plan(plan: OptimalPlan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's files into ``out_dir``.

    ``optimal.toml`` (the model file), ``optimal.nc``/``.csv`` (the Result),
    ``optimal_table.csv`` (the plan beside ``pseudoinverse`` and ``weighted``),
    ``optimal_history.csv`` and the standard figures under ``figures/``.
    """
    from flexarm._io import atomic_path, atomic_write_text
    from flexarm.config import dumps

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = [atomic_write_text(out / "optimal.toml", dumps(plan.config))]
    files += list(plan.result.save(out, "optimal").values())
    with atomic_path(out / "optimal_table.csv") as tmp:
        plan.table.drop(columns=["completed"]).to_csv(tmp, index_label="strategy")
    files.append(out / "optimal_table.csv")
    with atomic_path(out / "optimal_history.csv") as tmp:
        pd.DataFrame(plan.history).to_csv(tmp, index=False)
    files.append(out / "optimal_history.csv")
    if figures:
        from flexarm.plotting import save_standard_figures

        files += list(save_standard_figures({"optimal": plan.result}, out / "figures").values())
    return files


# --------------------------------------------------------------------------------------------
# the Pareto front
# --------------------------------------------------------------------------------------------
@dataclass
class Pareto:
    """The trade-off of the vibration against the peak-speed bound.

    Attributes:
        table: one row per bound (the bound, the plan's compare row, objective, violation).
        greedy: compare's table of the greedy strategies.
        plans: the plans, by bound [deg/s].
    """

    table: pd.DataFrame
    greedy: pd.DataFrame
    plans: dict[float, OptimalPlan]
    wall: float


def pareto(
    cfg: Config,
    bounds: Sequence[float] | None = None,
    objective: str = "residual",
    rest: bool = True,
    knots: int = DEFAULT_KNOTS,
    maxiter: int = 100,
    threads: int | None = None,
    progress: Report | None = None,
    strategies: Sequence[str] | None = None,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
) -> Pareto:
    """The optimal plan at each peak-speed bound, and every greedy strategy on the same axes.

    Bounds [deg/s], default :data:`PARETO_FACTORS` times the pseudo-inverse's peak.  The
    path is :func:`optimise`'s continuation: the problem without a bound first (from zero and
    from ``weighted``), then each bound from the loosest to the tightest, warm-started from
    the previous plan.  A plan feasible for a bound is feasible for every looser one, so each
    point is the better of its own plan and the tighter bounds' feasible plans: the front
    never rises as the bound loosens (``plan_bound_deg_s`` names the bound a point's plan was
    found at).  The greedy strategies are :func:`flexarm.studies.common.run_strategies`'s.
    """
    from flexarm.studies.common import run_strategies, table

    t0 = _time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        results, walls, _ = run_strategies(cfg, strategies)
    results.pop("planned", None)  # with no coefficients: the pseudo-inverse again
    greedy_df = table(results, walls)
    found: dict[float, OptimalPlan] = {}
    with Shooter(cfg, knots, threads, rms=True) as sh:
        peak0 = math.degrees(sh.reference.peak)
        bs = sorted(bounds if bounds is not None else [f * peak0 for f in PARETO_FACTORS])
        greedy: dict[str, Any] = {
            n: results[n] for n in ("pseudoinverse", "weighted") if n in results
        }
        if len(greedy) < 2:
            greedy = _greedy(cfg, ("pseudoinverse", "weighted"))
        common: dict[str, Any] = dict(
            rest=rest, knots=knots, progress=progress, shooter=sh, greedy=greedy,
            max_residual=max_residual, continuation=False,
        )  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)  # the front's own status says
            loose = optimise(cfg, objective, math.inf, maxiter=min(STAGE_ITER, maxiter), **common)
            warm = loose.coefficients
            for b in reversed(bs):  # loosest first: each plan warm-starts the next, tighter one
                plan = optimise(
                    cfg, objective, b, starts=[warm, "zero", "weighted"], maxiter=maxiter, **common
                )
                found[b] = plan
                if plan.feasible:
                    warm = plan.coefficients
    plans: dict[float, OptimalPlan] = {}
    at: dict[float, float] = {}
    for i, b in enumerate(bs):  # tightest first: a tighter feasible plan meets this bound too
        best, best_b = found[b], b
        for t in bs[:i]:
            p = found[t]
            if p.feasible and (not best.feasible or p.objective < best.objective):
                best, best_b = p, t
        plans[b], at[b] = best, best_b
    rows = []
    for b in bs:
        p = plans[b]
        r = p.table.loc["optimal"].to_dict()
        rows.append({
            "bound_deg_s": b, "plan_bound_deg_s": at[b], "plan_status": p.status,
            "objective": p.objective, "violation": p.violation, **r,
        })  # fmt: skip
    df = pd.DataFrame(rows).drop(columns=["completed"])
    return Pareto(df, greedy_df, plans, _time.perf_counter() - t0)


def write_pareto(front: Pareto, out_dir: str | Path) -> list[Path]:
    """Write ``pareto.csv`` (the plans), ``pareto_greedy.csv`` and ``figures/pareto.png``."""
    from flexarm._io import atomic_path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "pareto.csv") as tmp:
        front.table.to_csv(tmp, index=False)
    with atomic_path(out / "pareto_greedy.csv") as tmp:
        front.greedy.drop(columns=["completed"]).to_csv(tmp, index_label="strategy")
    fig = plot_pareto(front, out / "figures" / "pareto.png")
    return [out / "pareto.csv", out / "pareto_greedy.csv", fig]


def plot_pareto(front: Pareto, path: str | Path) -> Path:
    """Residual and RMS vibration, and the peak torque, against the peak joint speed.

    The feasible optimal plans are a line over the bounds (the bounds without one are listed
    under the figure), every completed greedy strategy a labelled point (those beyond three
    times the largest bound are listed, not drawn).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm.plotting import save_figure

    every = front.table
    df = every[every["plan_status"] == "feasible"]  # an infeasible plan is not a point of it
    g = front.greedy[front.greedy["completed"]]
    xmax = 3.0 * float(every["bound_deg_s"].max())
    shown = g[g["peak_qd_deg_s"] <= xmax]
    hidden = g[g["peak_qd_deg_s"] > xmax]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8), layout="constrained")
    panels = (
        ("residual_mm", "residual after the motion [mm]"),
        ("rms_ee_mm", "RMS EE vibration over the run [mm]"),
        ("peak_tau_Nm", "peak joint torque [N m]"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        ax.plot(df["peak_qd_deg_s"], df[key], "o-", color="C3", label="optimal (bound met)")
        if key == "residual_mm":
            ax.plot(
                df["peak_qd_deg_s"], df["locked_residual_mm"], "s--", color="C3", alpha=0.5,
                label="optimal, residual if locked",
            )  # fmt: skip
        for k, (name, row) in enumerate(shown.iterrows()):
            ax.plot(row["peak_qd_deg_s"], row[key], "x", color=f"C{k % 10}", ms=8)
            ax.annotate(
                str(name), (row["peak_qd_deg_s"], row[key]), textcoords="offset points",
                xytext=(4, 4), fontsize=7,
            )  # fmt: skip
        ax.set_xlabel("peak joint speed [deg/s]")
        ax.set_ylabel(label)
        ax.set_yscale("log" if key != "peak_tau_Nm" else "linear")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    notes = []
    if not hidden.empty:
        notes.append(
            "not drawn (peak speed beyond the axes): "
            + ", ".join(f"{n} ({r['peak_qd_deg_s']:.0f} deg/s)" for n, r in hidden.iterrows())
        )
    bad = every[every["plan_status"] != "feasible"]
    if not bad.empty:
        notes.append(
            "no feasible plan found at the bounds "
            + ", ".join(f"{b:.3g}" for b in bad["bound_deg_s"])
            + " deg/s"
        )
    if notes:  # a footnote the layout makes room for (wrapped by save_figure if too long)
        fig.supxlabel("\n".join(notes), x=0.01, ha="left", fontsize=7)
    fig.suptitle(
        "Optimal self-motion vs greedy strategies: vibration and torque against peak joint speed"
    )
    return save_figure(fig, Path(path))


__all__ = [
    "DEFAULT_KNOTS",
    "OBJECTIVES",
    "Evaluation",
    "OptimalPlan",
    "Pareto",
    "Problem",
    "Runs",
    "SearchRun",
    "Shooter",
    "StartOutcome",
    "check_settings",
    "feedback_table",
    "fit_self_motion",
    "knot_vector",
    "limit_constraints",
    "motion_rows",
    "null_basis",
    "optimise",
    "pareto",
    "plot_pareto",
    "rank_outcome",
    "residual_cap",
    "search",
    "speed_bound",
    "support_row",
    "terminal_recorder",
    "terminal_reference",
    "tightened",
    "tightest_bound",
    "violations",
    "warn_interrupted",
    "window_max",
    "write_pareto",
    "with_feedback",
    "write_plan",
]

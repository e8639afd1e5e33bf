"""``qp``: the ``weighted`` objective as a quadratic program per step, with the joint limits.

Each step minimises ``weighted``'s objective (:mod:`flexarm.strategies.weighted`: the
tip-weighted vibration task, the self-motion speed at the horizon ``tau`` with the weight
``w_task`` during the commanded motion and ``w`` after it, the regularisation)
over eps1, subject to the model file's ``[limits]`` on the joint accelerations the step
produces, ``q'' = q''_0 + N eps1`` with ``q''_0 = J^+ (x''_c - J' q') - N q' / T`` (``T``:
``null_damping``, which the caller applies after the strategy)::

    min  1/2 eps^T H eps - g^T eps        (H, g: weighted's normal equations)
    s.t. |q''|                    <= qdd                      acceleration
         |q'_+ + gain q''|        <= qd                       speed, the scheme's next sample
         |q' + h q''|             <= qd                       speed, at the look-ahead h
         q_+ + u_+^2 / (2 B)      <= q_max   (and mirrored)   position, with braking
         |tau_0 + T_q q''|        <= tau                      torque, eqs. (8), (10)

The end-effector task is not a variable: every candidate q'' meets it (``J N = 0``).  The
speed and position rows use the scheme's velocity map ``q'_+ = qd_base + qd_gain q''``; for
the ``paper`` scheme the next stored sample is exactly ``q_+ = q + dt qd_base + dt^2 q''``,
``u_+ = qd_base + dt q''`` (dt = qd_gain / 1.5), so a feasible step keeps the next sample
within every limit, and the braking row keeps the joint able to stop at ``B`` before its
position limit (recursively feasible for that joint).  The continuous schemes use the
horizon ``h`` instead of the step.  Torque is affine in q'': ``tau = D q'' + U phi'' - tau_R``
with ``phi'' = M^-1 (f - G q'' - C phi' - K phi)``.

Infeasible steps are not clipped silently: a first QP minimises the slack on the limit rows
(each normalised by its bound), a second solves the objective with the rows relaxed by that
much; the step is marked ``qp_infeasible = 1`` with ``qp_slack`` its largest slack, and the
first one in a run warns.  A run whose state then leaves a limit ends ``limit exceeded``.

Backend: DAQP through ``qpsolvers`` (chosen against quadprog, ProxQP and OSQP).  A Python
strategy: it runs in its scheme's Python-driven loop, about a hundred times slower per step
than a compiled one (docs/strategies.md, "qp", has the measured figures).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from flexarm._types import FloatArray
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.spec import JointLimits
from flexarm.strategies.base import SelfMotion, StepContext, check_positive, register
from flexarm.strategies.diagnostics import EPS1_NORM, Diagnostic
from flexarm.strategies.paper import _xi_vector
from flexarm.strategies.weighted import WeightedObjective

#: The backends ``solver`` may name (all through ``qpsolvers``).
SOLVERS = ("daqp", "quadprog", "proxqp", "osqp")

#: Per-backend settings: tight primal tolerances (the limit check allows 1e-9 relative).
_SOLVER_OPTIONS: dict[str, dict[str, Any]] = {
    "daqp": {"primal_tol": 1e-10},
    "quadprog": {},
    "proxqp": {"eps_abs": 1e-10, "eps_rel": 0.0},
    "osqp": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "polishing": True,
        "max_iter": 20000,
        "verbose": False,
    },
}

#: Default look-ahead of the speed rows and of the continuous schemes' position rows [s].
HORIZON_MIN = 0.01

#: The braking deceleration where a joint has no acceleration limit [rad/s^2].
BRAKE_UNLIMITED = 1.0

#: A step is infeasible if the least-slack QP needs more slack than this (fraction of a bound).
SLACK_TOL = 1e-9

QP_INFEASIBLE = Diagnostic("qp_infeasible", "1", "1 where the limits QP was infeasible (relaxed)")
QP_SLACK = Diagnostic("qp_slack", "1", "largest slack of a relaxed limit, relative to its bound")


class Objective(NamedTuple):
    """``weighted``'s per-step objective ``1/2 eps^T H eps - g^T eps`` and its vibration task."""

    H: FloatArray
    g: FloatArray
    A: FloatArray
    b: FloatArray


def weighted_objective(
    ctx: StepContext, w: float, lam: float, tau: float, xi_c: FloatArray
) -> Objective:
    """The normal equations of ``weighted`` at a step, recomputed from the step context.

    The same quantities as :func:`flexarm.strategies.weighted.weighted_kernel`: the vibration
    task ``A = P^T G N``, ``b = P^T f - P^T G q''_p - (P^T C P - diag(2 xi_c omega)) eta'``,
    the tip weights ``W_i = |J_delta P_i| (omega_1 / omega_i)^2``, and
    ``H = A^T W^2 A + w L^2 N + lam^2 L^2 I``, ``g = A^T W^2 b - w L^2 N q' / tau``.
    """
    from flexarm._linalg import no_arena
    from flexarm.modal import tip_gains_a

    model = ctx.model
    nq = ctx.q.shape[0]
    P, omega, A = ctx.P, ctx.omega, ctx.A
    fm = (P.T @ ctx.C @ P) @ ctx.etad - 2.0 * xi_c * omega * ctx.etad
    b = P.T @ ctx.f - (P.T @ ctx.G) @ ctx.qdd_p - fm
    gains = tip_gains_a(ctx.partial_velocities(), P, nq, no_arena())
    w1 = omega[0] if omega[0] > 0 else 1.0
    r = np.where(omega > 0, w1 / np.where(omega > 0, omega, 1.0), 1.0)
    W2 = (gains * r * r) ** 2
    L2 = float(np.sum(model.L)) ** 2
    H = A.T @ (W2[:, None] * A) + w * L2 * ctx.N + lam * lam * L2 * np.eye(nq)
    g = A.T @ (W2 * b) - w * L2 * (ctx.N @ ctx.qd) / tau
    return Objective(0.5 * (H + H.T), g, A, b)


class Rows(NamedTuple):
    """Limit rows on q'': ``S q'' <= r``, each normalised by its bound (r about 1).

    Attributes:
        S: (m, n_R); r: (m,); kind: each row's quantity (``"acceleration"``, ``"speed"``,
        ``"position"``, ``"torque"``) and joint, for messages.
    """

    S: FloatArray
    r: FloatArray
    kind: list[tuple[str, int]]


def _brake_bound(
    alpha: float, beta: float, gamma: float, delta: float, q_max: float, B: float
) -> float:
    """The largest a with ``q_h(a) + max(v_h(a), 0)^2 / (2 B) <= q_max`` [rad/s^2].

    With ``q_h = alpha + beta a`` and ``v_h = gamma + delta a`` (beta, delta > 0), the left
    side increases with a; in terms of ``x = v_h`` it is ``x^2 / (2B) + k x + q0 <= q_max``
    (``k = beta / delta``, ``q0 = alpha - k gamma``, the position where v_h = 0), so
    ``x <= -B k + sqrt((B k)^2 + 2 B (q_max - q0))`` if ``q0 <= q_max``, else
    ``x <= (q_max - q0) / k`` (the joint is already past its bound: back at once).
    """
    k = beta / delta
    q0 = alpha - k * gamma
    room = q_max - q0
    if room >= 0.0:
        x = -B * k + math.sqrt((B * k) ** 2 + 2.0 * B * room)
    else:
        x = room / k
    return (x - gamma) / delta


@register
@dataclass(frozen=True)
class QP(WeightedObjective):
    """``weighted``'s objective as a QP with the joint limits (module docstring).

    Attributes:
        w, w_task, lam, tau, xi_c: ``weighted``'s objective
            (:class:`~flexarm.strategies.weighted.Weighted`; ``w_task`` is the speed weight
            while ``t <= motion_end``, ``w`` after).
        horizon: look-ahead h of the speed rows ``|q' + h q''| <= qd`` (and, for the continuous
            schemes, of the position rows) [s]; 0: ``max(qd_gain, 10 ms)``.
        brake: the deceleration the position rows plan to stop with [rad/s^2]; 0: half the
            joint's acceleration limit (1 rad/s^2 where it has none).
        margin: the rows keep this fraction inside each bound [-].
        solver: the ``qpsolvers`` backend, one of ``daqp`` (default), ``quadprog``,
            ``proxqp``, ``osqp``.
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`).
    """

    horizon: float = 0.0
    brake: float = 0.0
    margin: float = 1e-6
    solver: str = "daqp"
    name: ClassVar[str] = "qp"
    description: ClassVar[str] = (
        "weighted's objective as a QP per step with the joint position, speed, acceleration "
        "and torque limits"
    )
    kernel_code: ClassVar[int | None] = None
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (QP_INFEASIBLE, QP_SLACK, EPS1_NORM)
    # per-run state, set with object.__setattr__ (not dataclass fields: not parameters, not
    # part of equality, not listed by the CLI)
    _limits: ClassVar[JointLimits | None] = None
    _n_infeasible: ClassVar[int] = 0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("horizon", self.horizon, allow_zero=True)
        check_positive("brake", self.brake, allow_zero=True)
        check_positive("margin", self.margin, allow_zero=True)
        if not (isinstance(self.margin, int | float) and self.margin < 0.5):
            raise InvalidConfig(
                f"strategy.margin must be < 0.5, got {self.margin!r}",
                "strategy.margin",
                self.margin,
            )
        if self.solver not in SOLVERS:
            raise InvalidConfig(
                f"strategy.solver {self.solver!r} is not a backend; valid: {', '.join(SOLVERS)}",
                "strategy.solver",
                self.solver,
            )

    def bind(self, n_q: int, n_f: int) -> None:
        """Check xi_c against the modes and that the backend is installed."""
        super().bind(n_q, n_f)
        import qpsolvers

        if self.solver not in qpsolvers.available_solvers:
            raise InvalidConfig(
                f"strategy.solver {self.solver!r} is not installed; installed: "
                f"{', '.join(s for s in SOLVERS if s in qpsolvers.available_solvers) or 'none'}",
                "strategy.solver",
                self.solver,
            )
        object.__setattr__(self, "_n_infeasible", 0)

    def bind_limits(self, limits: JointLimits) -> None:
        """Receive the run's joint limits (called by the runner after :meth:`bind`)."""
        object.__setattr__(self, "_limits", limits)
        object.__setattr__(self, "_n_infeasible", 0)

    def rows(self, ctx: StepContext) -> Rows:
        """The limit rows ``S q'' <= r`` at a step (module docstring), margins applied."""
        nq = ctx.q.shape[0]
        v = (self._limits or JointLimits()).vectors(nq)
        keep = 1.0 - self.margin
        gain = ctx.qd_gain
        discrete = math.isfinite(gain) and gain > 0
        h = self.horizon if self.horizon > 0 else max(gain if discrete else 0.0, HORIZON_MIN)
        v0 = ctx.qd_base if discrete else ctx.qd
        if np.isfinite(v["tau"]).any():  # tau = Tq q'' + tau0, eqs. (8), (10)
            Tq = ctx.D - ctx.U @ np.linalg.solve(ctx.M, ctx.G)
            rhs8 = ctx.f - ctx.C @ ctx.phid - ctx.K @ ctx.phi
            tau0 = ctx.U @ np.linalg.solve(ctx.M, rhs8) - ctx.tau_R
        S: list[FloatArray] = []
        r: list[float] = []
        kind: list[tuple[str, int]] = []

        def pair(row: FloatArray, value: float, what: str, j: int) -> None:
            """``|value + row q''| <= keep`` as two rows."""
            S.extend((row, -row))
            r.extend((keep - value, keep + value))
            kind.extend(((what, j), (what, j)))

        for j in range(nq):
            e = np.zeros(nq)
            e[j] = 1.0
            acc = v["qdd"][j]
            if math.isfinite(acc):  # |q''| / qdd <= 1
                pair(e / acc, 0.0, "acceleration", j)
            V = v["qd"][j]
            if math.isfinite(V):  # |v + g q''| / qd <= 1: the next sample, and at h
                if discrete:
                    pair(gain * e / V, v0[j] / V, "speed", j)
                pair(h * e / V, v0[j] / V, "speed", j)
            lo, hi = v["q_min"][j], v["q_max"][j]
            if math.isfinite(lo) or math.isfinite(hi):
                B = self.brake if self.brake > 0 else 0.5 * acc
                if not math.isfinite(B):
                    B = BRAKE_UNLIMITED
                if discrete:  # q_+ = q + dt qd_base + dt^2 q'', u_+ = qd_base + dt q''
                    dt = gain / 1.5
                    alpha, beta, gamma, delta = ctx.q[j] + dt * v0[j], dt * dt, v0[j], dt
                else:  # q + 2 h q' + h^2 q'': a critically damped approach to the bound
                    alpha, beta, gamma, delta = ctx.q[j] + 2.0 * h * v0[j], h * h, v0[j], h
                for sign, bound in ((1.0, hi), (-1.0, -lo)):
                    if math.isfinite(bound):  # sign q'' / B <= a_max / B
                        bound -= self.margin * max(1.0, abs(bound))
                        a_max = _brake_bound(sign * alpha, beta, sign * gamma, delta, bound, B)
                        S.append(sign * e / B)
                        r.append(a_max / B)
                        kind.append(("position", j))
            T = v["tau"][j]
            if math.isfinite(T):  # |tau0 + Tq q''| / tau <= 1
                pair(Tq[j] / T, tau0[j] / T, "torque", j)
        S_ = np.array(S) if S else np.zeros((0, nq))
        return Rows(S_, np.array(r, dtype=float), kind)

    def _solve(
        self, H: FloatArray, c: FloatArray, G: FloatArray | None, h: FloatArray | None
    ) -> FloatArray | None:
        """``argmin 1/2 x^T H x + c^T x`` s.t. ``G x <= h`` through qpsolvers (None: not found)."""
        from qpsolvers import Problem, solve_problem

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the backends' own infeasibility warnings
            sol = solve_problem(
                Problem(H, c, G, h), solver=self.solver, **_SOLVER_OPTIONS[self.solver]
            )
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
            return None
        return np.asarray(sol.x, dtype=float)

    def self_motion(self, step: StepContext) -> SelfMotion:
        """Solve the step's QP; relax the limit rows by the least slack if it is infeasible."""
        ctx = step
        nq = ctx.q.shape[0]
        w = self.w_task if ctx.t <= ctx.motion_end else self.w  # as weighted: by the phase
        obj = weighted_objective(
            ctx, w, self.lam, self.tau, _xi_vector(self.xi_c, ctx.phi.shape[0])
        )
        qdd0 = ctx.qdd_p.copy()
        if self.null_damping > 0:  # the caller applies eps1 - q' / T
            qdd0 -= ctx.N @ ctx.qd / self.null_damping
        rows = self.rows(ctx)
        G = rows.S @ ctx.N
        h = rows.r - rows.S @ qdd0
        m = G.shape[0]
        infeasible = 0.0
        slack = 0.0
        eps = self._solve(obj.H, -obj.g, G if m else None, h if m else None)
        if eps is None:
            eps, slack = self._relaxed(obj, G, h)
        if slack > SLACK_TOL:  # (a backend failure on a feasible QP has no slack)
            infeasible = 1.0
            n_bad = self._n_infeasible + 1
            object.__setattr__(self, "_n_infeasible", n_bad)
            if n_bad == 1:
                warnings.warn(
                    f"qp: infeasible at t = {ctx.t:.6g} s (the run's first infeasible step): "
                    f"the limit rows were relaxed by up to {slack:.3g} of their bound, the "
                    "end-effector task kept; qp_infeasible = 1 in the result marks every such step",
                    FlexarmWarning,
                    stacklevel=2,
                )
        else:
            slack = 0.0
        diag = {
            "qp_infeasible": infeasible,
            "qp_slack": slack,
            "eps1_norm": float(np.linalg.norm(eps)),
        }
        return SelfMotion(np.asarray(eps, dtype=float).reshape(nq), diag)

    def _relaxed(self, obj: Objective, G: FloatArray, h: FloatArray) -> tuple[FloatArray, float]:
        """The least-slack relaxation: min |s|^2 s.t. G eps <= h + s, s >= 0, then the objective.

        A tiny multiple of the objective keeps the first problem strictly convex in eps; the
        second solves the objective with the rows moved by the slack found.  Returns eps and
        the largest slack (relative to the bounds).
        """
        nq = obj.H.shape[0]
        m = G.shape[0]
        scale = 1e-9 / max(1.0, float(np.linalg.norm(obj.H, 2)))
        H1 = np.zeros((nq + m, nq + m))
        H1[:nq, :nq] = scale * obj.H
        H1[nq:, nq:] = np.eye(m)
        c1 = np.concatenate((-scale * obj.g, np.zeros(m)))
        G1 = np.block([[G, -np.eye(m)], [np.zeros((m, nq)), -np.eye(m)]])
        h1 = np.concatenate((h, np.zeros(m)))
        z = self._solve(H1, c1, G1, h1)
        if z is None:  # the backend failed on this always-feasible problem: eps = 0
            z = np.zeros(nq + m)
            s = np.maximum(-h, 0.0)
        else:
            s = np.maximum(G @ z[:nq] - h, 0.0)
        eps = self._solve(obj.H, -obj.g, G, h + s + 1e-12 * (1.0 + np.abs(h)))
        if eps is None:
            eps = z[:nq]
        return eps, float(np.max(s)) if m else 0.0


def infeasibility_message(time: FloatArray, qp_infeasible: FloatArray) -> str | None:
    """``"qp: N steps infeasible, first at t = ..."`` from a run's diagnostic (None: none)."""
    bad = np.flatnonzero(np.asarray(qp_infeasible) > 0.5)
    if bad.size == 0:
        return None
    return f"qp: {bad.size} steps infeasible, first at t = {float(time[bad[0]]):.6g} s"


__all__ = ["QP", "SOLVERS", "Objective", "Rows", "infeasibility_message", "weighted_objective"]

"""``plan_feedback``: a planned self-motion as feed-forward, with vibration feedback around it.

A plan of ``flexarm optimal`` (strategy ``planned``) is pure feed-forward: on a plant it was
not made for (another stiffness, damping or payload) nothing corrects it.  ``plan_feedback``
runs the plan's self-motion and adds a greedy correction that acts only on the *deviation*
of the modal state from the plan's::

    eps1 = B(q) s(t)  +  eps_fb,                      (the plan: ``planned``)
    eps_fb = argmin || W (A eps - r) ||^2 + mu^2 || eps ||^2
                    + w_v L^2 || N (q' - q'_plan(t) + tau eps) / tau ||^2,
    r_i = 2 xi_fb omega_i (eta'_i - eta'_ref,i(t)) + k_fb omega_i^2 (eta_i - eta_ref,i(t)),
    eta = P^T M_F phi,  eta' = P^T M_F phi'   (eq. (11))

* ``A = P^T G N`` is the vibration task's matrix (eq. (21)): a self-motion acceleration eps
  changes the modal accelerations by ``-A eps``, so ``A eps_fb = r`` adds the modal damping
  ``2 xi_fb omega_i`` to the deviation's rates, the modal target of Case 2 (eqs. (17)-(20))
  applied to the deviation instead of the state.
* ``eta'_plan(t)`` are the modal rates the plan produced on its own plant, from the plan's
  stored flexural rates ``phi'_plan`` (``ref_dd``, one row of n_F per ``ref_dt`` from t = 0,
  linear between rows, the last row held) through the current step's modes.  On the plant
  the plan was made for the deviation is zero up to the scheme's rounding, and the strategy
  is the plan (tested).
* ``k_fb`` adds a stiffness-like term on the modal *displacement* deviation (the plan's
  flexural displacements ``phi_plan``, ``ref_d``, sampled like ``ref_dd``).  On a plant with
  another payload the rate term alone leaves the deviation's quasi-static part and phase
  uncorrected (docs/optimal.md, "Plan plus feedback").
* The terminal manifold (``tm_lead > 0``): from ``horizon - tm_lead`` on, blended in over
  ``tm_ramp`` seconds, the reference is shifted by ``z(t) - z_plan(t)``.  ``z`` is the free
  oscillation that reaches eta = eta' = 0 at the horizon under the current modal load
  ``Q = P^T f - P^T G qdd_p - A eps_ff`` held constant: ``z = Q/omega^2 (1 - cos omega (T - t))``,
  ``z' = -Q/omega sin omega (T - t)``, computed from the current step (the actual plant's
  frequencies and load).  ``z_plan`` is the same on the plan's own plant along its run
  (``ref_tm``: the flexural coordinates and rates ``P z``, ``P z'`` per ``ref_dt``, from
  :func:`flexarm.studies.optimal.terminal_reference`), so on that plant the shift is zero and
  the strategy is the plan.
* ``W = diag(c_i (omega_1 / omega_i)^2)`` weights the modes by what they do at the tip, as in
  ``weighted``; ``mu = lam ||W A||`` regularises where A loses rank (the Case 2 spike).
* The last term keeps the joints near the plan's motion: the self-motion velocity's deviation
  from the plan's joint rates ``q'_plan`` (``ref_qd``), ``tau`` seconds ahead, weighted by
  ``w_v`` (``L`` the arm's reach), as ``weighted`` weighs the self-motion speed.  Without it
  (``w_v = 0``) the feedback turned the four-link arm's joints at up to 147 deg/s against the
  plan's 52.9 (docs/optimal.md).

A Python strategy (its feedback runs in the scheme's Python-driven loop over the compiled
pieces; the feed-forward is ``planned``'s compiled kernel).  Build one from a plan with
:func:`flexarm.studies.optimal.with_feedback` or ``flexarm optimal --feedback``; on a spatial
arm from a spatial plan with :func:`flexarm.spatial.optimal.with_feedback` (the tip weights
from the spatial chain's partial velocities, :meth:`StepContext.partial_velocities`; ``L``
the bodies' spans).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.strategies.base import (
    SelfMotion,
    StepContext,
    Strategy,
    check_numbers,
    check_positive,
    register,
)
from flexarm.strategies.diagnostics import EPS1_NORM, Diagnostic
from flexarm.strategies.planned import Planned

#: The reference rows a plan's own run gives (``ref_<name>``, sampled every ``ref_dt``).
REFERENCES = ("dd", "qd", "d", "tm")

#: The feedback's share of eps1, per step.
FEEDBACK_NORM = Diagnostic("feedback_norm", "rad/s^2", "norm of the feedback part of eps1")


@register
@dataclass(frozen=True)
class PlanFeedback(Strategy):
    """A plan's self-motion plus vibration feedback on the deviation from it (module docstring).

    Attributes:
        coefficients, horizon, basis: the plan, as strategy ``planned`` reads them.
        xi_fb: the damping ratio the feedback asks of the deviation's modal rates (0: the plan
            alone; the tip weights and the other terms leave less of it in effect).
        lam: regularisation, relative to ``||W A||``.
        settle: after the plan's horizon, ``-q' / settle`` brings the joints to rest [s] (0:
            off).
        w_v: weight of the joints' deviation from the plan's rates (0: off).
        tau: horizon of that term [s].
        ref_qd: the plan's joint rates on its own plant [rad/s], rows of n_R, row-major.
        ref_dt: the sampling of ``ref_dd`` [s].
        ref_dd: the plan's flexural rates on its own plant [m/s], rows of n_F, row-major.
        k_fb: weight of the modal displacement deviation, ``k_fb omega^2`` (0: off; needs ref_d).
        ref_d: the plan's flexural displacements on its own plant [m], rows of n_F.
        tm_lead: the terminal-manifold reference starts this long before ``horizon`` [s]
            (0: off; it needs ref_tm, which :func:`flexarm.studies.optimal.with_feedback`
            records).
        tm_ramp: and is blended in over this long [s].
        ref_tm: the plan's terminal manifold on its own plant, rows of 2 n_F (``P z``, ``P z'``).
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`; 0 here).
    """

    coefficients: tuple[float, ...] = ()
    horizon: float = 0.0
    basis: tuple[float, ...] = ()
    xi_fb: float = 3.0
    lam: float = 0.02
    settle: float = 2.0
    w_v: float = 0.001
    tau: float = 0.5
    ref_dt: float = 0.0
    ref_dd: tuple[float, ...] = ()
    ref_qd: tuple[float, ...] = ()
    k_fb: float = 0.0
    ref_d: tuple[float, ...] = ()
    tm_lead: float = 1.0
    tm_ramp: float = 0.5
    ref_tm: tuple[float, ...] = ()
    null_damping: float = 0.0
    name: ClassVar[str] = "plan_feedback"
    description: ClassVar[str] = (
        "a planned self-motion (flexarm optimal) as feed-forward, plus vibration feedback on "
        "the modal state's deviation from the plan's"
    )
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (EPS1_NORM, FEEDBACK_NORM)

    def __post_init__(self) -> None:
        self.plan  # noqa: B018 - builds (and so checks) the plan's own parameters
        check_positive("xi_fb", self.xi_fb, allow_zero=True)
        check_positive("lam", self.lam)
        check_positive("settle", self.settle, allow_zero=True)
        check_positive("w_v", self.w_v, allow_zero=True)
        check_positive("tau", self.tau)
        check_positive("k_fb", self.k_fb, allow_zero=True)
        check_positive("tm_lead", self.tm_lead, allow_zero=True)
        check_positive("tm_ramp", self.tm_ramp, allow_zero=True)
        check_positive("ref_dt", self.ref_dt, allow_zero=True)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        for key in ("ref_dd", "ref_qd", "ref_d", "ref_tm"):
            check_numbers(key, getattr(self, key))
        if self.ref_dd and not self.ref_dt > 0:
            raise InvalidConfig(
                f"strategy.ref_dt must be > 0 when strategy.ref_dd is given, got {self.ref_dt!r}",
                "strategy.ref_dt",
                self.ref_dt,
            )

    @functools.cached_property
    def plan(self) -> Planned:
        """The feed-forward: strategy ``planned`` with the same plan."""
        return Planned(coefficients=self.coefficients, horizon=self.horizon, basis=self.basis)

    def bind(self, n_q: int, n_f: int) -> None:
        """Check the plan against the arm and the reference rows against n_F and n_R."""
        self.plan.bind(n_q, n_f)
        widths = (("ref_dd", n_f, "n_F"), ("ref_qd", n_q, "n_R"), ("ref_d", n_f, "n_F"),
                  ("ref_tm", 2 * n_f, "2 n_F"))  # fmt: skip
        for key, width, label in widths:
            value = getattr(self, key)
            if value and (width == 0 or len(value) % width != 0):
                raise InvalidConfig(
                    f"strategy.{key} has {len(value)} entries, not rows of {label} = {width}",
                    f"strategy.{key}",
                    len(value),
                )

    @functools.cached_property
    def _rows(self) -> dict[str, FloatArray]:
        """The reference rows as arrays, once (the step reads them every time)."""
        return {k: np.asarray(getattr(self, f"ref_{k}"), dtype=float) for k in REFERENCES}

    def reference(self, t: float, n: int, which: str = "dd") -> FloatArray:
        """The plan's reference ``which`` at ``t``: rows of ``n`` values every ``ref_dt``.

        ``"dd"`` the flexural rates [m/s], ``"qd"`` the joint rates [rad/s], ``"d"`` the
        flexural displacements [m], ``"tm"`` the terminal-manifold rows; linear between rows,
        the last row held.
        """
        src = self._rows[which]
        ref = src.reshape(-1, n)
        x = max(t, 0.0) / self.ref_dt
        k = int(math.floor(x + 1e-9))
        if k >= ref.shape[0] - 1:
            return ref[-1]
        a = x - k
        if a <= 1e-9:
            return ref[k]
        return (1.0 - a) * ref[k] + a * ref[k + 1]

    def self_motion(self, step: StepContext) -> SelfMotion:
        """The plan's eps1 and the feedback on the modal rates' deviation (module docstring)."""
        ff = self.plan.self_motion(step).eps1
        n_f = step.phi.shape[0]
        fb = np.zeros_like(ff)
        if n_f and self.xi_fb > 0 and self.ref_dd:
            from flexarm._linalg import arena
            from flexarm.strategies.weighted import tip_mode_weights

            PM = step.P.T @ step.M
            dev = PM @ (np.asarray(step.phid) - self.reference(step.t, n_f))
            devd = (
                PM @ (np.asarray(step.phi) - self.reference(step.t, n_f, "d"))
                if self.k_fb > 0 and self.ref_d
                else np.zeros(n_f)
            )
            beta = self._tm_weight(step.t)
            if beta > 0:
                z, zd = terminal_manifold(step, ff, self.horizon)
                rows = self.reference(step.t, 2 * n_f, "tm")
                devd = devd - beta * (z - PM @ rows[:n_f])
                dev = dev - beta * (zd - PM @ rows[n_f:])
            r = 2.0 * self.xi_fb * step.omega * dev + self.k_fb * step.omega**2 * devd
            W = tip_mode_weights(
                step.model, step.partial_velocities(), step.omega, step.P, arena(0)
            )
            WA = W[:, None] * step.A
            mu = self.lam * float(np.linalg.norm(WA, 2))
            H = WA.T @ WA + (mu * mu + 1e-300) * np.eye(ff.shape[0])
            g = WA.T @ (W * r)
            if self.w_v > 0 and self.ref_qd:
                n_q = ff.shape[0]
                L2 = float(np.sum(step.model.L)) ** 2
                dq = np.asarray(step.qd) - self.reference(step.t, n_q, "qd")
                H = H + self.w_v * L2 * step.N
                g = g - self.w_v * L2 * (step.N @ dq) / self.tau
            fb = np.linalg.solve(H, g)
        eps = ff + fb
        if self.settle > 0 and step.t >= self.horizon:  # after the plan: bring the joints to rest
            eps = eps - np.asarray(step.qd) / self.settle
        return SelfMotion(
            eps,
            {"eps1_norm": float(np.linalg.norm(eps)), "feedback_norm": float(np.linalg.norm(fb))},
        )

    def _tm_weight(self, t: float) -> float:
        """The terminal manifold's share of the reference at ``t`` (0 before, 1 after the ramp)."""
        if not (self.tm_lead > 0 and self.ref_tm) or t >= self.horizon:
            return 0.0
        t0 = self.horizon - self.tm_lead
        if t < t0:
            return 0.0
        return 1.0 if self.tm_ramp <= 0 else min(1.0, (t - t0) / self.tm_ramp)


def terminal_manifold(
    step: StepContext, ff: FloatArray, horizon: float
) -> tuple[FloatArray, FloatArray]:
    """The modal state ``(z, z')`` whose free oscillation comes to rest at ``horizon``.

    Under the current modal load ``Q = P^T f - P^T G qdd_p - A eps_ff`` (eq. (21)'s load
    without the structural terms) held constant: ``z = Q / omega^2 (1 - cos omega dT)``,
    ``z' = -Q / omega sin omega dT``, ``dT = horizon - t``.
    """
    P = step.P
    om = np.asarray(step.omega)
    Q = P.T @ np.asarray(step.f) - P.T @ (step.G @ np.asarray(step.qdd_p)) - step.A @ ff
    safe = np.where(om > 0, om, 1.0)
    qs = np.where(om > 0, Q / safe**2, 0.0)
    dT = max(horizon - step.t, 0.0)
    return qs * (1.0 - np.cos(om * dT)), -qs * om * np.sin(om * dT)


__all__ = ["FEEDBACK_NORM", "REFERENCES", "PlanFeedback", "terminal_manifold"]

"""``plan_feedback``: a planned self-motion as feed-forward, with vibration feedback around it.

A plan of ``flexarm optimal`` (strategy ``planned``) is pure feed-forward: on a plant it was
not made for (another stiffness, damping or payload) nothing corrects it.  ``plan_feedback``
runs the plan's self-motion and adds a greedy correction that acts only on the *deviation*
of the modal state from the plan's::

    eps1 = B(q) s(t)  +  eps_fb,                      (the plan: ``planned``)
    eps_fb = argmin || W (A eps - r) ||^2 + mu^2 || eps ||^2
                    + w_v L^2 || N (q' - q'_plan(t) + tau eps) / tau ||^2,
    r_i = 2 xi_fb omega_i (eta'_i - eta'_plan,i(t)),   eta' = P^T M_F phi'   (eq. (11))

* ``A = P^T G N`` is the vibration task's matrix (eq. (21)): a self-motion acceleration eps
  changes the modal accelerations by ``-A eps``, so ``A eps_fb = r`` adds the modal damping
  ``2 xi_fb omega_i`` to the deviation's rates, the modal target of Case 2 (eqs. (17)-(20))
  applied to the deviation instead of the state.
* ``eta'_plan(t)`` are the modal rates the plan produced on its own plant, from the plan's
  stored flexural rates ``phi'_plan`` (``ref_dd``, one row of n_F per ``ref_dt`` from t = 0,
  linear between rows, the last row held) through the current step's modes.  On the plant
  the plan was made for the deviation is zero up to the scheme's rounding, and the strategy
  is the plan (tested).
* ``W = diag(c_i (omega_1 / omega_i)^2)`` weights the modes by what they do at the tip, as in
  ``weighted``; ``mu = lam ||W A||`` regularises where A loses rank (the Case 2 spike).
* The last term keeps the joints near the plan's motion: the self-motion velocity's deviation
  from the plan's joint rates ``q'_plan`` (``ref_qd``), ``tau`` seconds ahead, weighted by
  ``w_v`` (``L`` the arm's reach), as ``weighted`` weighs the self-motion speed.  Without it
  (``w_v = 0``) the feedback turned the four-link arm's joints at up to 147 deg/s against the
  plan's 52.9 (docs/optimal.md).

A Python strategy (its feedback runs in the scheme's Python-driven loop over the compiled
pieces; the feed-forward is ``planned``'s compiled kernel).  Build one from a plan with
:func:`flexarm.studies.optimal.with_feedback` or ``flexarm optimal --feedback``.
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
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`; 0 here).
    """

    coefficients: tuple[float, ...] = ()
    horizon: float = 0.0
    basis: tuple[float, ...] = ()
    xi_fb: float = 6.0
    lam: float = 0.02
    settle: float = 2.0
    w_v: float = 0.001
    tau: float = 0.5
    ref_dt: float = 0.0
    ref_dd: tuple[float, ...] = ()
    ref_qd: tuple[float, ...] = ()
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
        check_positive("ref_dt", self.ref_dt, allow_zero=True)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        for key in ("ref_dd", "ref_qd"):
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
        if self.ref_dd and (n_f == 0 or len(self.ref_dd) % n_f != 0):
            raise InvalidConfig(
                f"strategy.ref_dd has {len(self.ref_dd)} entries, not rows of n_F = {n_f}",
                "strategy.ref_dd",
                len(self.ref_dd),
            )
        if self.ref_qd and len(self.ref_qd) % n_q != 0:
            raise InvalidConfig(
                f"strategy.ref_qd has {len(self.ref_qd)} entries, not rows of n_R = {n_q}",
                "strategy.ref_qd",
                len(self.ref_qd),
            )

    @functools.cached_property
    def _ref_dd(self) -> FloatArray:
        """``ref_dd`` as an array, once (the step reads it every time)."""
        return np.asarray(self.ref_dd, dtype=float)

    @functools.cached_property
    def _ref_qd(self) -> FloatArray:
        """``ref_qd`` as an array, once."""
        return np.asarray(self.ref_qd, dtype=float)

    def reference(self, t: float, n: int, joints: bool = False) -> FloatArray:
        """The plan's flexural rates [m/s] (``joints``: joint rates [rad/s]) at ``t``.

        Rows of ``n`` values every ``ref_dt``; linear between rows, the last row held.
        """
        ref = (self._ref_qd if joints else self._ref_dd).reshape(-1, n)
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
            from flexarm.kinematics import chain
            from flexarm.strategies.weighted import tip_mode_weights

            dev = step.P.T @ step.M @ (np.asarray(step.phid) - self.reference(step.t, n_f))
            r = 2.0 * self.xi_fb * step.omega * dev
            psi = np.concatenate((step.q, step.phi))
            Apv = chain(step.model, psi, np.zeros_like(psi)).A
            W = tip_mode_weights(step.model, Apv, step.omega, step.P, arena(0))
            WA = W[:, None] * step.A
            mu = self.lam * float(np.linalg.norm(WA, 2))
            H = WA.T @ WA + (mu * mu + 1e-300) * np.eye(ff.shape[0])
            g = WA.T @ (W * r)
            if self.w_v > 0 and self.ref_qd:
                n_q = ff.shape[0]
                L2 = float(np.sum(step.model.L)) ** 2
                dq = np.asarray(step.qd) - self.reference(step.t, n_q, joints=True)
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


__all__ = ["FEEDBACK_NORM", "PlanFeedback"]

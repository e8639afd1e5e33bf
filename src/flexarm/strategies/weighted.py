"""``weighted``: one per-step objective trading the vibration task against the self-motion speed.

The paper's Case 2 solves the vibration task ``A eps1 = b`` of eqs. (17)-(21) exactly in the
least-squares sense, and A^+ blows up where the coupling |P^T G n| of the self-motion to the
modes vanishes (docs/method.md, "The Case 2 spike").  ``weighted`` minimises instead, at every
step, in the velocity-level form of eq. (31) with a horizon ``tau``::

    || W (A eps - b) ||^2  +  w L^2 || N (q' + tau eps) / tau ||^2  +  lambda^2 L^2 || eps ||^2

* ``W = diag(c_i (omega_1 / omega_i)^2)`` weights the modes by what they do at the tip:
  ``c_i = |J_delta P_i|`` is the end-effector displacement per unit of modal coordinate i (the
  elastic part of the end-effector Jacobian times the mass-normalised mode), and a residual
  modal force r_i moves the tip quasi-statically by ``c_i r_i / omega_i^2``; the factor
  ``omega_1^2`` gives the term the unit of a tip acceleration [m/s^2].  Without it the least
  squares over n_F modes with a rank-deficient A serves mostly the stiff modes, whose modal
  forces are large and whose tip motion is small.
* ``N (q' + tau eps)`` is the self-motion velocity ``tau`` seconds ahead (eq. (31) with the
  horizon ``tau`` instead of 3 dt / 2: the result does not depend on dt); ``L`` is the arm's
  reach, so ``w`` and ``lambda`` are dimensionless.
* ``lambda`` regularises where A loses rank (the algorithmic singularity).
* The speed weight follows the task's phase: ``w_task`` while the end-effector motion is
  commanded (``t <= motion_end`` of the task, shaper delays included), ``w`` after it.  During
  the motion the joints must move anyway and a light weight leaves the self-motion to the
  vibration task; after it the arm must settle, and the heavier ``w`` (with ``null_damping``)
  stops the self-motion.  One constant weight cannot serve both: on the four-link arm the
  joints come to rest only for ``w >= ~0.055``, on the five-joint arm the vibration is lower
  than the pseudo-inverse's only for ``w <= ~0.03`` (docs/strategies.md, "weighted").

The minimiser is closed form, ``eps = H^-1 (A^T W^2 b - w L^2 N q' / tau)`` with
``H = A^T W^2 A + w L^2 N + lambda^2 L^2 I`` (symmetric positive definite for lambda > 0),
solved by Cholesky in the compiled kernel (``w`` standing for ``w_task`` during the motion).
``null_damping`` (on by default) then stops the self-motion once the task has ended.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from flexarm._jit import njit
from flexarm._linalg import (
    Arena,
    cho_solve_into,
    cholesky_into,
    norm_vec,
    residual_norm,
    take,
    take1,
)
from flexarm._types import FloatArray
from flexarm.modal import tip_gains_a
from flexarm.model import ArmModel
from flexarm.strategies.base import COMMON, Layout, StepArrays, Strategy, check_positive, register
from flexarm.strategies.diagnostics import EPS1_NORM, RESIDUAL, Diagnostic
from flexarm.strategies.paper import _check_xi, vibration_task_of


@njit
def tip_mode_weights(
    model: ArmModel, Apv: FloatArray, omega: FloatArray, P: FloatArray, ar: Arena
) -> FloatArray:
    """``W_i = |J_delta P_i| (omega_1 / omega_i)^2`` of each mode [1/sqrt(kg)].

    ``Apv`` are the chain's partial velocities (``flexarm.dynamics`` workspace), whose last
    row holds the end-effector Jacobian; its columns beyond n_R are J_delta.
    """
    nf = model.n_f
    W = tip_gains_a(Apv, P, model.n_q, ar)
    w1 = omega[0] if omega[0] > 0.0 else 1.0
    for i in range(nf):
        r = w1 / omega[i] if omega[i] > 0.0 else 1.0
        W[i] = W[i] * r * r
    return W


#: The parameters of ``weighted``: the speed weight after and during the motion, the
#: regularisation, the speed horizon and the selected damping per mode.
WEIGHTED = Layout("w", "w_task", "lam", "tau", ("xi_c", "n_f"))
_W = WEIGHTED.at


@njit
def weighted_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """The closed-form minimiser (module docstring) at time ``t`` [s].

    params: :data:`WEIGHTED`: ``w_task`` replaces ``w`` while ``t <= motion_end`` (the task's
    motion end, a slot every strategy has).
    diag: the residual |A eps - b| [sqrt(kg) m/s^2] and |eps| [rad/s^2].
    """
    qd = st.qd
    N = st.N
    nq = model.n_q
    nf = model.n_f
    w = params[_W.w]
    lam = params[_W.lam]
    tau = params[_W.tau]
    if st.t <= params[COMMON.motion_end]:  # during the commanded motion
        w = params[_W.w_task]
    A, b, omega, P = vibration_task_of(model, st, params[_W.xi_c : _W.xi_c + nf], ar)
    W = tip_mode_weights(model, st.Apv, omega, P, ar)
    L2 = 0.0
    for i in range(model.n_links):
        L2 += model.L[i]
    L2 = L2 * L2
    H = take(ar, nq, nq)
    g = take1(ar, nq)
    for i in range(nq):
        nqd = 0.0
        for j in range(nq):
            acc = w * L2 * N[i, j]
            for k in range(nf):
                acc += W[k] * W[k] * A[k, i] * A[k, j]
            H[i, j] = acc
            nqd += N[i, j] * qd[j]
        H[i, i] += lam * lam * L2
        acc = -w * L2 * nqd / tau
        for k in range(nf):
            acc += W[k] * W[k] * A[k, i] * b[k]
        g[i] = acc
    Lc = take(ar, nq, nq)
    cholesky_into(H, Lc)
    eps = take1(ar, nq)
    cho_solve_into(Lc, g, eps)
    diag[0] = residual_norm(A, b, eps)
    diag[1] = norm_vec(eps)
    return eps


@dataclass(frozen=True)
class WeightedObjective(Strategy):
    """The parameters, checks and binding of ``weighted``'s objective (``weighted``, ``qp``).

    Attributes:
        w, w_task, lam, tau, xi_c, null_damping: as :class:`Weighted` states them.
    """

    w: float = 0.1
    w_task: float = 0.012
    lam: float = 0.02
    tau: float = 0.5
    xi_c: float | tuple[float, ...] = 0.7
    null_damping: float = 0.5

    def __post_init__(self) -> None:
        check_positive("w", self.w, allow_zero=True)
        check_positive("w_task", self.w_task, allow_zero=True)
        check_positive("lam", self.lam)
        check_positive("tau", self.tau)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        _check_xi(self.xi_c)

    def bind(self, n_q: int, n_f: int) -> None:
        """Check xi_c against the modes; the strategy needs a flexible link."""
        from flexarm.strategies.paper import Vibration

        Vibration.bind(self, n_q, n_f)  # type: ignore[arg-type]


@register
@dataclass(frozen=True)
class Weighted(WeightedObjective):
    """Vibration task against self-motion speed, weighted per step (module docstring).

    Attributes:
        w: weight of the self-motion speed term after the commanded motion [-] (larger: slower
            joints, less vibration control).
        w_task: the same weight during the commanded motion (``t <= motion_end``) [-].
        lam: regularisation lambda [-] (keeps the step bounded where A loses rank).
        tau: horizon of the self-motion speed term [s].
        xi_c: the modal damping ratio the vibration task imposes, one number or one per mode.
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`).
    """

    name: ClassVar[str] = "weighted"
    description: ClassVar[str] = (
        "tip-weighted vibration task vs self-motion speed, regularised, closed form"
    )
    kernel_code: ClassVar[int | None] = 3
    kernel: ClassVar[Any] = staticmethod(weighted_kernel)
    layout: ClassVar[Layout] = WEIGHTED
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM)

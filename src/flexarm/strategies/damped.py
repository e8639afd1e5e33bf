"""``damped_vibration``: damped least squares on the vibration task, damping from its conditioning.

The paper's Case 2 takes the least-squares solution ``eps1 = A^+ b`` of the vibration task
``A eps1 = b`` (eqs. (20)-(21), (26)), ``A = P^T G N``.  Its gain ``1 / s`` grows without bound
where the self-motion decouples from the modes (the algorithmic singularity, docs/method.md,
"The Case 2 spike").  The classical remedy for a singular inverse (Nakamura & Hanafusa 1986;
the singular-value-dependent damping of Chiaverini 1997) is the damped least squares::

    A = U S V^T,   eps1 = sum_i  s_i / (s_i^2 + mu^2)  (u_i . b)  v_i,

    mu^2 = mu_max^2 (1 - (s_min / sigma0)^2)   if s_min < sigma0,   0 otherwise,

i.e. the minimiser of ``|A eps1 - b|^2 + mu^2 |eps1|^2``: undamped (Case 2 exactly) while the
task is well conditioned, and damped more and more as its smallest singular value ``s_min``
falls below the threshold ``sigma0``.  The gain ``s / (s^2 + mu^2)`` is then at most
``1 / (2 mu)``.  The sum and ``s_min`` run over the singular values above the absolute floor
``atol`` only (docs/method.md, "Absolute cut-offs"): A has rank <= n_R - 2, and its other
singular values are rounding noise.

The damping trades tracking of the vibration task for a bounded self-motion; it does not move
the nominal end-effector (``N`` is applied by the caller).  It is kept as a baseline whatever
it does on the examples: docs/strategies.md gives the measured numbers.  On the
paper's arm it does not prevent the blow-up (it only delays it, from 1.83 s to 2.52 s): Case
2's self-motion speed builds up steadily while the coupling is still well above sigma0, and the
arm reaches the algorithmic singularity (near q2 = 0) at several hundred deg/s; bounding the
gain there cannot undo the speed.  ``null_damping`` (0.5 s) acts on the speed and prevents it.

:func:`dls_solve` is shared with ``task_priority`` (:mod:`flexarm.strategies.priority`) and
``switching`` (:mod:`flexarm.strategies.gradient`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from flexarm._jit import njit
from flexarm._linalg import Arena, norm_vec, residual_norm, svd_a, take1
from flexarm._types import FloatArray
from flexarm.model import ArmModel
from flexarm.strategies.base import Layout, StepArrays, Strategy, check_positive, register
from flexarm.strategies.diagnostics import EPS1_NORM, RESIDUAL, Diagnostic
from flexarm.strategies.paper import _check_xi, vibration_task_of

#: The damping of the damped least squares, per step (0 while the task is well conditioned).
DLS_MU = Diagnostic("dls_mu", "kg^0.5 m", "damping mu of the damped least squares (0: none)")

#: Default conditioning threshold sigma0 [sqrt(kg) m]: on the paper's arm the coupling
#: |P^T G n| has a median of about 0.14 and falls to ~0.007 at the Case 2 spike.
DEFAULT_SIGMA0 = 0.05
#: Default largest damping mu_max [sqrt(kg) m]: the gain s / (s^2 + mu^2) stays <= 1 / (2 mu).
DEFAULT_MU_MAX = 0.05


@njit
def dls_solve(
    A: FloatArray,
    b: FloatArray,
    atol: float,
    sigma0: float,
    mu_max: float,
    ar: Arena,
) -> tuple[FloatArray, float, float, int, FloatArray, FloatArray]:
    """Damped least squares of ``A x = b`` with the damping from ``s_min`` (module docstring).

    Args:
        A: (n_F, n_R) [sqrt(kg) m].
        b: (n_F,) [sqrt(kg) m/s^2].
        atol: absolute floor: singular values ``<= atol`` are exact zeros [sqrt(kg) m].
        sigma0: the conditioning threshold [sqrt(kg) m].
        mu_max: the largest damping, at ``s_min = 0`` [sqrt(kg) m]; 0 gives ``A^+ b``.
        ar: scratch arena.

    Returns:
        ``(x, s_min, mu2, rank, s, V)``: the solution (n_R,) [rad/s^2]; the smallest singular
        value above the floor (0 if there is none); ``mu^2``; the rank above the floor; the
        singular values (descending) and the right singular vectors V (n_R, r) as columns.
    """
    nf, nq = A.shape
    x = take1(ar, nq)
    U, s, V = svd_a(A, ar)
    rank = 0
    for k in range(s.shape[0]):
        if s[k] > atol:
            rank += 1
    s_min = s[rank - 1] if rank > 0 else 0.0
    mu2 = 0.0
    if s_min < sigma0:
        r = s_min / sigma0
        mu2 = mu_max * mu_max * (1.0 - r * r)
    for k in range(rank):
        ub = 0.0
        for i in range(nf):
            ub += U[i, k] * b[i]
        g = s[k] / (s[k] * s[k] + mu2) * ub
        for j in range(nq):
            x[j] += g * V[j, k]
    return x, s_min, mu2, rank, s, V


#: The parameters of ``damped_vibration``: A's cut-off, the coupling below which the damping
#: starts, the largest damping and the selected damping per mode.
DAMPED = Layout("atol", "sigma0", "mu_max", ("xi_c", "n_f"))
_D = DAMPED.at


@njit
def damped_vibration_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """The damped least squares of the vibration task; params :data:`DAMPED`.

    diag: the residual |A eps1 - b| [sqrt(kg) m/s^2], |eps1| [rad/s^2], mu [sqrt(kg) m].
    """
    nf = model.n_f
    A, b, _, _ = vibration_task_of(model, st, params[_D.xi_c : _D.xi_c + nf], ar)
    eps, _, mu2, _, _, _ = dls_solve(
        A, b, params[_D.atol], params[_D.sigma0], params[_D.mu_max], ar
    )
    diag[0] = residual_norm(A, b, eps)
    diag[1] = norm_vec(eps)
    diag[2] = math.sqrt(mu2)
    return eps


def check_dls(atol: float, sigma0: float, mu_max: float) -> None:
    """Validate the damped-least-squares parameters (InvalidConfig naming the field)."""
    check_positive("atol", atol)
    check_positive("sigma0", sigma0)
    check_positive("mu_max", mu_max, allow_zero=True)


@register
@dataclass(frozen=True)
class DampedVibration(Strategy):
    """Damped least squares on the vibration task, damped by its conditioning (module docstring).

    Attributes:
        sigma0: conditioning threshold: damping starts where the smallest singular value of A
            (above ``atol``) falls below it [sqrt(kg) m].
        mu_max: the damping at ``s_min = 0`` [sqrt(kg) m] (0: Case 2 exactly).
        xi_c: the modal damping ratio the vibration task imposes, one number or one per mode.
        atol: absolute singular-value floor of A [sqrt(kg) m].
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`), off.
    """

    sigma0: float = DEFAULT_SIGMA0
    mu_max: float = DEFAULT_MU_MAX
    xi_c: float | tuple[float, ...] = 0.7
    atol: float = 1e-9
    name: ClassVar[str] = "damped_vibration"
    description: ClassVar[str] = (
        "vibration task by damped least squares, damping from its smallest singular value"
    )
    kernel_code: ClassVar[int | None] = 4
    kernel: ClassVar[Any] = staticmethod(damped_vibration_kernel)
    layout: ClassVar[Layout] = DAMPED
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM, DLS_MU)

    def __post_init__(self) -> None:
        check_dls(self.atol, self.sigma0, self.mu_max)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        _check_xi(self.xi_c)

    def bind(self, n_q: int, n_f: int) -> None:
        """Check xi_c against the modes; the strategy needs a flexible link."""
        from flexarm.strategies.paper import Vibration

        Vibration.bind(self, n_q, n_f)  # type: ignore[arg-type]

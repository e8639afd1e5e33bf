"""``task_priority``: the vibration task first, joint-speed minimisation strictly in its null space.

For an arm with several redundant joints (n_R - 2 >= 2)::

    eps1 = eps_v + (I - A^+ A) z,
    eps_v = the damped least squares of A eps = b        (damped_vibration's, eqs. (20)-(21)),
    z     = -(N (I - A^+ A))^+ (qd_base + h (qdd_p + N eps_v)) / h,

so that ``z`` minimises the next joint velocity ``q'_new = qd_base + h q''`` (the velocity-level
form of the paper's eq. (31)-(33)) over the directions the vibration task leaves free, with
``h`` the scheme's velocity horizon ``qd_gain`` (3 dt / 2 for the paper scheme) or, for the
continuous schemes (``qd_gain`` NaN), the parameter ``horizon`` (1.5 ms).  ``I - A^+ A`` is
the projector onto the null space of A taken with the absolute floor ``atol`` (from the same
SVD as eps_v), so ``A (I - A^+ A) z = 0`` exactly: the mobility term never disturbs the modal
control.  ``N (I - A^+ A) = N - A^+ A`` is an orthogonal projector of rank
``n_R - 2 - rank(A)`` (the row space of A lies in the range of N); it is pseudo-inverted with
the floor ``q_tol``.

**Why not ``vibration_mobility``.**  Read closely, ``vibration_mobility_kernel`` (Case 3)
already *is* this two-level priority with a consistent null-space projector: it computes
``I - A^+ A`` from the floored A^+, forms ``N (I - A^+ A)``, and is meaningful whenever
n_R - 2 > rank(A) (``examples/five_joint.toml``: rank Q = 2).  A copy would add nothing.
``task_priority`` differs where Case 3 fails: its first level is the *damped* least squares
of ``damped_vibration`` (threshold ``sigma0``, damping up to ``mu_max``) instead of A^+ b, so
it stays bounded at the algorithmic singularity (``s_min(A) -> 0``), where Case 2 and Case 3
have the gain 1 / s_min; the damped eps_v still lies in the row space of A, so the second
level is unchanged.  Away from the singularity (``s_min >= sigma0``) it *is* Case 3; with
``mu_max = 0`` it is Case 3 everywhere (tested).  Its default ``sigma0 = 0.02 sqrt(kg) m``
is lower than ``damped_vibration``'s 0.05 because the first level must stay exact where the
task is well posed: on the five-joint arm the coupling stays within 0.030-0.049 over the run
(Case 3), so a threshold of 0.05 would damp it at every step and give up the vibration task.

**Why ``null_damping`` stays off.**  A null-space velocity damping ``eps1 - q' / T`` acts on
top of both levels and so perturbs the vibration task by ``A q' / T``: it breaks the
priority: on the five-joint arm it leaves as much vibration as no vibration control at all
(docs/strategies.md, "task_priority", has the figures).  In the free directions the second
level already zeroes the next self-motion velocity at every step, and along the row space of A
the velocity is fixed by the task, so a damping that respects the priority has nothing left to
act on.

With two redundant joints and more than one mode (``four_link.toml``), A has the full rank
n_R - 2, ``N (I - A^+ A) = 0`` and z has no effect (``rank_Q = 0``): the strategy is then
``damped_vibration`` with null-space damping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from flexarm._jit import njit
from flexarm._linalg import Arena, norm_vec, pinv_abs_a, residual_norm
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import ArmModel
from flexarm.strategies.base import Layout, StepArrays, Strategy, check_positive, register
from flexarm.strategies.damped import DLS_MU, check_dls, dls_solve
from flexarm.strategies.diagnostics import EPS1_NORM, NORM_Q, RANK_Q, RESIDUAL, Diagnostic
from flexarm.strategies.paper import (
    _check_xi,
    free_directions_a,
    least_velocity_into,
    velocity_horizon,
    vibration_task_of,
)

#: Default threshold and largest damping of the damped first level [sqrt(kg) m] (module
#: docstring: below the five-joint arm's coupling, so that the first level stays exact there).
PRIORITY_SIGMA0 = 0.02
PRIORITY_MU_MAX = 0.02


#: The parameters of ``task_priority``: those of ``damped_vibration``, Q's cut-off and the
#: velocity horizon (NaN: the scheme's own).
PRIORITY = Layout("atol", "sigma0", "mu_max", "q_tol", "horizon", ("xi_c", "n_f"))
_P = PRIORITY.at


@njit
def task_priority_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """The two-level solution (module docstring).

    params :data:`PRIORITY`; diag: the
    residual |A eps1 - b|, |eps1|, rank and spectral norm of Q = h N (I - A^+ A) [s], mu.
    """
    N = st.N
    nf = model.n_f
    A, b, _, _ = vibration_task_of(model, st, params[_P.xi_c : _P.xi_c + nf], ar)
    eps_v, _, mu2, rank, _, V = dls_solve(
        A, b, params[_P.atol], params[_P.sigma0], params[_P.mu_max], ar
    )
    hz = velocity_horizon(params[_P.horizon], st.qd_gain)
    # I - A^+ A = I - sum_{s_k > atol} v_k v_k^T, and N (I - A^+ A) = Q / h
    free, Pi = free_directions_a(N, V, V, rank, ar)
    Pi_pinv, rank_Q, sQ = pinv_abs_a(Pi, params[_P.q_tol], 0.0, ar)
    eps1 = least_velocity_into(eps_v, free, Pi_pinv, N, st.qdd_p, st.qd_base, hz, ar)
    diag[0] = residual_norm(A, b, eps1)
    diag[1] = norm_vec(eps1)
    diag[2] = float(rank_Q)
    diag[3] = hz * sQ[0] if sQ.shape[0] > 0 else 0.0
    diag[4] = math.sqrt(mu2)
    return eps1


@register
@dataclass(frozen=True)
class TaskPriority(Strategy):
    """The vibration task first, joint speed in its null space (module docstring).

    Attributes:
        sigma0: conditioning threshold of the damped first level [sqrt(kg) m].
        mu_max: its damping at ``s_min(A) = 0`` [sqrt(kg) m] (0: Case 3's undamped A^+ b).
        q_tol: absolute singular-value floor of the projector N (I - A^+ A) [-].
        horizon: the velocity horizon h [s]; None (default): the scheme's own velocity map
            (3 dt / 2 for the paper scheme), and ``DEFAULT_HORIZON`` = 1.5 ms for the
            continuous schemes, which have none (as ``vibration_mobility``).
        xi_c: the modal damping ratio the vibration task imposes, one number or one per mode.
        atol: absolute singular-value floor of A [sqrt(kg) m].
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`), off: it
            would break the priority (module docstring).
    """

    sigma0: float = PRIORITY_SIGMA0
    mu_max: float = PRIORITY_MU_MAX
    q_tol: float = 1e-8
    horizon: float | None = None
    xi_c: float | tuple[float, ...] = 0.7
    atol: float = 1e-9
    name: ClassVar[str] = "task_priority"
    description: ClassVar[str] = (
        "damped vibration task first, next joint speed minimised in its null space"
    )
    kernel_code: ClassVar[int | None] = 5
    kernel: ClassVar[Any] = staticmethod(task_priority_kernel)
    layout: ClassVar[Layout] = PRIORITY
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM, RANK_Q, NORM_Q, DLS_MU)

    def __post_init__(self) -> None:
        check_dls(self.atol, self.sigma0, self.mu_max)
        check_positive("q_tol", self.q_tol)
        if self.horizon is not None:
            check_positive("horizon", self.horizon)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        _check_xi(self.xi_c)

    def bind(self, n_q: int, n_f: int) -> None:
        """Needs two redundant joints or more and a flexible link; xi_c against the modes."""
        from flexarm.strategies.paper import Vibration

        if n_q - 2 < 2:
            raise InvalidConfig(
                f"strategy {self.name!r} needs at least 2 redundant joints (n_R - 2 >= 2 for "
                f"the 2-D position task); the arm has {n_q} joints, {n_q - 2} redundant: use "
                f"'damped_vibration' (with one redundant joint its second level is empty)",
                "strategy.name",
                self.name,
            )
        Vibration.bind(self, n_q, n_f)  # type: ignore[arg-type]

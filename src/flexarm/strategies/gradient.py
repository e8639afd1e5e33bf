"""``manipulability_gradient`` and ``switching``: gradient projection on Yoshikawa's measure.

**manipulability_gradient.**  The classical gradient projection (Liegeois 1977) at the
acceleration level: the self-motion accelerates up the gradient of the manipulability
``w(q) = sqrt(det(J J^T))`` (Yoshikawa 1985) with a velocity damping ``c``, so that it settles
instead of oscillating about a maximum::

    eps1 = k grad_q w - c q',        q'' = J^+ (x''_c - J' q') + N eps1     (eq. (3)).

Projected by N, the self-motion velocity ``N q'`` relaxes with the time constant 1 / c
towards ``(k / c) N grad_q w``: the arm drifts up the gradient along its self-motion manifold.
(``- c q'`` is the same term as ``null_damping = 1 / c`` of every strategy; it is part of this
strategy so that its defaults come together.)  It ignores the modes entirely: a kinematic
baseline, for arms with or without flexible links.

The gradient is analytic.  For a planar chain, column j of J is the sum of the link terms
``L_i [-sin theta_i, cos theta_i]`` over i >= j, and ``theta_i`` depends on ``q_k`` iff k <= i, so

    dJ[:, j] / dq_k = E J[:, max(j, k)],     E = [[0, -1], [1, 0]],

i.e. ``dJ[0, j]/dq_k = -J[1, m]``, ``dJ[1, j]/dq_k = J[0, m]`` with m = max(j, k).  With
``J J^T = [[a, b], [b, c]]``, ``d det / dq_k = a' c + a c' - 2 b b'`` and
``dw / dq_k = (d det / dq_k) / (2 w)`` (0 where w = 0, at a kinematic singularity, where w is
not differentiable).  :func:`manipulability_gradient_into` computes it from J alone in
O(n_R^2); the tests compare it with central differences of ``sqrt(det(J J^T))``.

A spatial revolute chain (J is 3 x n_R, the tip's linear velocity) has the same rule with the
joints' axes ``u_j`` in the base frame: turning joint k turns everything after it, so
``dJ[:, j] / dq_k = u_min(j,k) x J[:, max(j,k)]`` (with ``u = e_z`` and a planar J it is the
planar rule), and ``dw / dq_k = w sum_j (G^-1 J_j) . dJ_j / dq_k`` with ``G = J J^T``
(Jacobi's formula); :func:`spatial_manipulability_gradient_into`.  A planar arm in 3-D has a
J with a zero row: there w is the product of the non-zero singular values and ``G^-1`` the
pseudo-inverse on the row space, which is the planar measure.

Units: w [m^2], ``grad_q w`` [m^2/rad], so the gain k is in [rad^2/(m^2 s^2)] (1/(m^2 s^2) with
rad = 1) and the damping c in [1/s].

**switching.**  The vibration task (Case 2 least squares, ``eps_v = A^+ b``) away from the
algorithmic singularity, the manipulability gradient near it::

    eps1 = beta eps_v + (1 - beta) (k grad_q w - c q'),
    beta = smoothstep((s - sigma0 (1 - band)) / (sigma0 band)),   smoothstep(x) = 3x^2 - 2x^3

on [0, 1] (clamped), with s the coupling of the task: the smallest singular value of A above
the absolute floor ``atol`` (with one redundant joint, A has rank 1 and s = |P^T G n|).  beta is
1 (pure Case 2) for ``s >= sigma0`` and 0 (pure gradient) for ``s <= sigma0 (1 - band)``.

Why a blend and not a switch: a hard switch at ``s = sigma0`` makes eps1, and so q'', jump
each time the coupling crosses the threshold; near it the state crosses back and forth from
step to step (chattering), and every jump of q'' is a step input to the modes -- the very
excitation the vibration task is meant to remove -- and a jump of the joint torques.  The
smoothstep makes eps1 a C^1 function of the state.  It also bounds Case 2's gain where it
still acts: beta > 0 only for ``s > sigma0 (1 - band)``, so ``|beta eps_v| <= |b| / (sigma0
(1 - band))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from flexarm._jit import njit
from flexarm._linalg import Arena, gram_2xn, norm_vec, residual_norm, take1
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import ArmModel
from flexarm.strategies.base import Layout, StepArrays, Strategy, check_positive, register
from flexarm.strategies.damped import DEFAULT_SIGMA0, dls_solve
from flexarm.strategies.diagnostics import EPS1_NORM, RESIDUAL, Diagnostic
from flexarm.strategies.paper import _check_xi, vibration_task_of

#: The null-space share of the manipulability gradient, per step.
GRAD_NORM = Diagnostic(
    "grad_w_null", "m^2/rad", "norm of N grad_q sqrt(det(J J^T)), the self-motion's share"
)
#: The blend factor of ``switching``: 1 vibration task, 0 manipulability gradient.
BLEND = Diagnostic("blend", "1", "switching blend factor (1: vibration task, 0: gradient)")

#: Default gain k of the manipulability gradient [1/(m^2 s^2)].
DEFAULT_GAIN = 2.0
#: Default velocity damping c of the manipulability gradient [1/s].
DEFAULT_DAMPING = 2.0


@njit
def manipulability_gradient_into(J: FloatArray, grad: FloatArray) -> float:
    """Yoshikawa's w = sqrt(det(J J^T)) [m^2] and, into ``grad``, dw/dq [m^2/rad], analytic.

    ``J`` is the planar chain's rigid Jacobian (2, n) of eq. (2) (module docstring); the
    gradient is 0 where ``det(J J^T) <= 0`` (a kinematic singularity).
    """
    n = J.shape[1]
    a, b, c = gram_2xn(J)
    det = a * c - b * b
    if not det > 0.0:
        for k in range(n):
            grad[k] = 0.0
        return 0.0
    w = math.sqrt(det)
    for k in range(n):
        da = 0.0
        db = 0.0
        dc = 0.0
        for j in range(n):
            m = j if j > k else k
            d0 = -J[1, m]  # dJ[0, j] / dq_k
            d1 = J[0, m]  # dJ[1, j] / dq_k
            da += 2.0 * J[0, j] * d0
            dc += 2.0 * J[1, j] * d1
            db += d0 * J[1, j] + J[0, j] * d1
        grad[k] = (da * c + a * dc - 2.0 * b * db) / (2.0 * w)
    return w


@njit
def spatial_manipulability_gradient_into(J: FloatArray, U: FloatArray, grad: FloatArray) -> float:
    """Yoshikawa's w [m^2] of a spatial revolute chain and dw/dq [m^2/rad] (module docstring).

    ``J`` the tip's linear-velocity Jacobian (3, n), ``U`` the joints' unit axes in the base
    frame (3, n).  ``w`` is the product of J's singular values above a relative floor of
    1e-12 of ``G = J J^T``'s largest eigenvalue (``sqrt(det G)`` where J has full rank; the
    planar measure for a planar arm, whose J has a zero row), and its gradient takes ``G``'s
    pseudo-inverse on that row space; 0 where no singular value is left.
    """
    n = J.shape[1]
    G = np.zeros((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for j in range(n):
                acc += J[a, j] * J[b, j]
            G[a, b] = acc
    ev, V = np.linalg.eigh(G)
    floor = 1e-12 * ev[2]
    det = 1.0
    rank = 0
    Gp = np.zeros((3, 3))  # G^+ on the row space
    for i in range(3):
        if ev[i] > floor and ev[i] > 0.0:
            rank += 1
            det *= ev[i]
            for a in range(3):
                for b in range(3):
                    Gp[a, b] += V[a, i] * V[b, i] / ev[i]
    if rank == 0:
        for k in range(n):
            grad[k] = 0.0
        return 0.0
    w = math.sqrt(det)
    H = np.empty((3, n))  # G^+ J
    for a in range(3):
        for j in range(n):
            H[a, j] = Gp[a, 0] * J[0, j] + Gp[a, 1] * J[1, j] + Gp[a, 2] * J[2, j]
    for k in range(n):
        acc = 0.0
        for j in range(n):
            lo = j if j < k else k
            hi = k if j < k else j
            u0, u1, u2 = U[0, lo], U[1, lo], U[2, lo]
            x0, x1, x2 = J[0, hi], J[1, hi], J[2, hi]
            acc += H[0, j] * (u1 * x2 - u2 * x1) + H[1, j] * (u2 * x0 - u0 * x2)
            acc += H[2, j] * (u0 * x1 - u1 * x0)
        grad[k] = w * acc
    return w


@njit
def _gradient_step(
    J: FloatArray,
    Apv: FloatArray,
    N: FloatArray,
    qd: FloatArray,
    gain: float,
    damping: float,
    ar: Arena,
) -> tuple[FloatArray, float]:
    """``k grad_q w - c q'`` and ``|N grad_q w|``.

    A planar J (2 rows) by :func:`manipulability_gradient_into`; a spatial one (3 rows) by
    :func:`spatial_manipulability_gradient_into` with the joints' axes ``Apv[0]`` (the
    spatial evaluation hands them there).
    """
    nq = J.shape[1]
    grad = take1(ar, nq)
    if J.shape[0] == 2:
        manipulability_gradient_into(J, grad)
    else:
        spatial_manipulability_gradient_into(J, Apv[0], grad)
    eps = take1(ar, nq)
    g2 = 0.0
    for i in range(nq):
        eps[i] = gain * grad[i] - damping * qd[i]
        acc = 0.0
        for j in range(nq):
            acc += N[i, j] * grad[j]
        g2 += acc * acc
    return eps, math.sqrt(g2)


#: The parameters of ``manipulability_gradient``: the gain k and the damping c.
GRADIENT = Layout("gain", "damping")
_G = GRADIENT.at
#: The parameters of ``switching``: A's cut-off, the coupling threshold, the blend's band, the
#: gradient's gain and damping, the selected damping per mode.
SWITCHING = Layout("atol", "sigma0", "band", "gain", "damping", ("xi_c", "n_f"))
_S = SWITCHING.at


@njit
def manipulability_gradient_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """``eps1 = k grad_q w - c q'``; params :data:`GRADIENT`; diag |eps1|, |N grad w|."""
    eps, gnull = _gradient_step(st.J, st.Apv, st.N, st.qd, params[_G.gain], params[_G.damping], ar)
    diag[0] = norm_vec(eps)
    diag[1] = gnull
    return eps


@njit
def switching_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """The blend of Case 2 and the gradient (module docstring).

    params :data:`SWITCHING`; diag: the residual |A eps1 - b|,
    |eps1|, the blend factor beta.
    """
    nq = model.n_q
    nf = model.n_f
    sigma0 = params[_S.sigma0]
    A, b, _, _ = vibration_task_of(model, st, params[_S.xi_c : _S.xi_c + nf], ar)
    eps_v, s_c, _, _, _, _ = dls_solve(A, b, params[_S.atol], sigma0, 0.0, ar)
    lo = sigma0 * (1.0 - params[_S.band])
    x = (s_c - lo) / (sigma0 - lo)
    x = min(max(x, 0.0), 1.0)
    beta = x * x * (3.0 - 2.0 * x)
    eps1 = take1(ar, nq)
    if beta < 1.0:
        eps_g, _ = _gradient_step(
            st.J, st.Apv, st.N, st.qd, params[_S.gain], params[_S.damping], ar
        )
        for i in range(nq):
            eps1[i] = beta * eps_v[i] + (1.0 - beta) * eps_g[i]
    else:
        for i in range(nq):
            eps1[i] = eps_v[i]
    diag[0] = residual_norm(A, b, eps1)
    diag[1] = norm_vec(eps1)
    diag[2] = beta
    return eps1


def _check_gradient(gain: float, damping: float) -> None:
    check_positive("gain", gain)
    check_positive("damping", damping, allow_zero=True)


@register
@dataclass(frozen=True)
class ManipulabilityGradient(Strategy):
    """Gradient projection on Yoshikawa's manipulability, with damping (module docstring).

    Attributes:
        gain: k, the self-motion acceleration per unit gradient [1/(m^2 s^2)] (rad = 1).
        damping: c, the velocity damping of the self-motion [1/s].
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`), off (the
            strategy's own ``damping`` does this).
    """

    gain: float = DEFAULT_GAIN
    damping: float = DEFAULT_DAMPING
    name: ClassVar[str] = "manipulability_gradient"
    description: ClassVar[str] = (
        "self-motion up the gradient of sqrt(det(J J^T)), damped (eps1 = k grad w - c q')"
    )
    kernel_code: ClassVar[int | None] = 6
    kernel: ClassVar[Any] = staticmethod(manipulability_gradient_kernel)
    layout: ClassVar[Layout] = GRADIENT
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (EPS1_NORM, GRAD_NORM)

    def __post_init__(self) -> None:
        _check_gradient(self.gain, self.damping)
        check_positive("null_damping", self.null_damping, allow_zero=True)


@register
@dataclass(frozen=True)
class Switching(Strategy):
    """Case 2 away from the algorithmic singularity, the gradient near it (module docstring).

    Attributes:
        sigma0: coupling threshold: pure Case 2 above it [sqrt(kg) m].
        band: relative width of the blend below ``sigma0`` (0 < band <= 1): pure gradient
            below ``sigma0 (1 - band)`` [-].
        gain: k of the manipulability gradient [1/(m^2 s^2)].
        damping: c of the manipulability gradient [1/s].
        xi_c: the modal damping ratio the vibration task imposes, one number or one per mode.
        atol: absolute singular-value floor of A [sqrt(kg) m].
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`), off.
    """

    sigma0: float = DEFAULT_SIGMA0
    band: float = 0.5
    gain: float = DEFAULT_GAIN
    damping: float = DEFAULT_DAMPING
    xi_c: float | tuple[float, ...] = 0.7
    atol: float = 1e-9
    name: ClassVar[str] = "switching"
    description: ClassVar[str] = (
        "Case 2 where the self-motion couples to the modes, manipulability gradient where not"
    )
    kernel_code: ClassVar[int | None] = 7
    kernel: ClassVar[Any] = staticmethod(switching_kernel)
    layout: ClassVar[Layout] = SWITCHING
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM, BLEND)

    def __post_init__(self) -> None:
        check_positive("sigma0", self.sigma0)
        check_positive("band", self.band)
        if self.band > 1.0:
            raise InvalidConfig(
                f"strategy.band must be in (0, 1], got {self.band!r}", "strategy.band", self.band
            )
        check_positive("atol", self.atol)
        _check_gradient(self.gain, self.damping)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        _check_xi(self.xi_c)

    def bind(self, n_q: int, n_f: int) -> None:
        """Check xi_c against the modes; the strategy needs a flexible link."""
        from flexarm.strategies.paper import Vibration

        Vibration.bind(self, n_q, n_f)  # type: ignore[arg-type]

"""The source paper's three cases: eps1 = 0, vibration reduction, vibration + mobility.

* ``pseudoinverse`` (Case 1): eps1 = 0 in eq. (3).
* ``vibration`` (Case 2): eps1 = A^+ b, the least-squares solution of eq. (21), eqs. (17)-(26)
  with eps2 = 0.
* ``vibration_mobility`` (Case 3): eps1 = A^+ b + (I - A^+ A) eps2 with eps2 = -Q^+ H,
  eqs. (29)-(33): of the joint accelerations that damp the modes equally, the one whose next
  joint velocity is the smallest.

Departures from the printed paper, on purpose:

* eq. (18) as printed keeps the structural damping xi_i; from (16)-(17) the closed loop is
  ``eta'' + 2 xi_c omega eta' + omega^2 eta = 0`` (docs/method.md, "Eq. (18)").  More generally the
  modal damping matrix ``P^T C P`` is cancelled whole (it is diagonal for proportional
  damping), so ``f_m = (P^T C P - diag(2 xi_c omega)) eta'``.
* every pseudo-inverse has an ABSOLUTE singular-value floor (docs/method.md, "Absolute
  cut-offs"): the
  rank-deficient A and Q are never inverted on their rounding noise.  With one redundant
  joint, Q = 0 exactly and eps2 has no effect; the strategy then flags ``rank_Q = 0`` and the
  run reports it.

Each strategy has a compiled kernel (``kernel_code``, dispatched by
:mod:`flexarm.strategies.kernels`) and declares its per-step diagnostics; the Python-level
``self_motion`` (:class:`~flexarm.strategies.base.Strategy`) goes through the same dispatch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from flexarm._jit import njit
from flexarm._linalg import (
    Arena,
    matmul_a,
    norm_vec,
    pinv_abs_a,
    pinv_lapack,
    residual_norm,
    take,
    take1,
)
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.modal import modal_coordinates_a, modes_a, task_matrix_a
from flexarm.model import ArmModel
from flexarm.strategies.base import Layout, StepArrays, Strategy, check_positive, register
from flexarm.strategies.diagnostics import EPS1_NORM, NORM_Q, RANK_Q, RESIDUAL, Diagnostic

#: The velocity horizon of eq. (31) for continuous schemes, which have no velocity map of
#: their own [s]: 3 dt / 2 of the paper scheme at its example's dt = 1 ms.
DEFAULT_HORIZON = 1.5e-3


#: The parameters of ``vibration``: the absolute and relative cut-offs of A^+, LAPACK's SVD
#: (0 / 1) and the selected damping per mode.
VIBRATION = Layout("atol", "rtol", "lapack_svd", ("xi_c", "n_f"))
_V = VIBRATION.at
#: The parameters of ``vibration_mobility``: those of ``vibration`` and Q's cut-off and the
#: velocity horizon (NaN: the scheme's own).
VIBRATION_MOBILITY = Layout("atol", "rtol", "q_tol", "horizon", "lapack_svd", ("xi_c", "n_f"))
_VM = VIBRATION_MOBILITY.at


@njit
def vibration_task(
    K_: FloatArray,
    C_: FloatArray,
    xi_c: FloatArray,
    dd: FloatArray,
    N: FloatArray,
    qdd_p: FloatArray,
    Ms: FloatArray,
    f: FloatArray,
    ar: Arena,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The vibration task ``A eps1 = b`` of eqs. (17)-(21) at a state.

    The modes of the flexural block (11)-(12) at the state, ``A = P^T G N`` (21) and
    ``b = P^T f - P^T G J^+ (x''_c - J' q') - f_m`` with the modal control target
    ``f_m = (P^T C P - diag(2 xi_c omega)) eta'`` (eqs. (17), (19), (20)).

    Returns:
        ``(A, b, omega, P)``: A (n_F, n_R) [sqrt(kg) m], b (n_F,) [sqrt(kg) m/s^2], the modal
        frequencies [rad/s] and the mass-normalised modes; every array from the arena ``ar``.
    """
    nq = N.shape[0]
    nf = K_.shape[0]
    Mf = take(ar, nf, nf)
    for a in range(nf):
        for b_ in range(nf):
            Mf[a, b_] = Ms[nq + a, nq + b_]
    omega, P = modes_a(Mf, K_, ar)
    etad = modal_coordinates_a(Mf, P, dd, ar)  # eta' of eq. (11)
    PtG, A = task_matrix_a(P, Ms, N, ar)  # eq. (21)
    CP = matmul_a(C_, P, ar)  # modal damping P^T C P
    b = take1(ar, nf)
    for i in range(nf):
        acc = 0.0
        for a in range(nf):
            acc += P[a, i] * f[a]
        for k in range(nq):
            acc -= PtG[i, k] * qdd_p[k]
        fm = -2.0 * xi_c[i] * omega[i] * etad[i]
        for j in range(nf):
            cij = 0.0
            for a in range(nf):
                cij += P[a, i] * CP[a, j]
            fm += cij * etad[j]
        b[i] = acc - fm
    return A, b, omega, P


@njit(inline="always")
def vibration_task_of(
    model: ArmModel, st: StepArrays, xi_c: FloatArray, ar: Arena
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`vibration_task` at a step's arrays ``st`` (every vibration strategy's first call)."""
    return vibration_task(model.K, model.C, xi_c, st.dd, st.N, st.qdd_p, st.Ms, st.f, ar)


@njit(inline="always")
def vibration_solve(
    model: ArmModel,
    st: StepArrays,
    xi_c: FloatArray,
    atol: float,
    rtol: float,
    ar: Arena,
    lapack: bool = False,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, int]:
    """The least-squares self-motion of eqs. (17)-(26): eps1 = A^+ b (:func:`vibration_task`).

    Returns:
        ``(eps1, A_pinv, A, b, residual, rank)`` with ``residual = |A eps1 - b|`` and the
        numerical rank of A; every array comes from the scratch arena ``ar``.
    """
    nq = model.n_q
    nf = model.n_f
    A, b, _, _ = vibration_task_of(model, st, xi_c, ar)
    if lapack:
        A_pinv, rank = pinv_lapack(A, atol, rtol)[:2]
    else:
        A_pinv, rank = pinv_abs_a(A, atol, rtol, ar)[:2]
    eps1 = take1(ar, nq)
    for j in range(nq):
        for i in range(nf):
            eps1[j] += A_pinv[j, i] * b[i]
    return eps1, A_pinv, A, b, residual_norm(A, b, eps1), rank


@njit(inline="always")
def velocity_horizon(horizon: float, qd_gain: float) -> float:
    """The velocity horizon h of eq. (31) [s].

    The parameter ``horizon`` if set (finite), else the scheme's own ``qd_gain``, else (the
    continuous schemes, which have none) :data:`DEFAULT_HORIZON`.
    """
    if not math.isfinite(horizon):
        horizon = qd_gain if math.isfinite(qd_gain) else DEFAULT_HORIZON
    return horizon


@njit(inline="always")
def free_directions_a(
    N: FloatArray, X: FloatArray, Y: FloatArray, k: int, ar: Arena
) -> tuple[FloatArray, FloatArray]:
    """``free = I - X Y^T`` over the first ``k`` columns, and ``Pi = N free``, from the arena.

    ``free`` is ``I - A^+ A``, the directions the first level of eqs. (31)-(33) leaves free
    (``X = A^+``, ``Y = A^T`` with k = n_F; or ``X = Y = V``, the right singular vectors of A's
    rank k), and ``Pi = N (I - A^+ A) = Q / h`` of eq. (31).
    """
    nq = X.shape[0]
    free = take(ar, nq, nq)
    for i in range(nq):
        for j in range(nq):
            acc = 1.0 if i == j else 0.0
            for a in range(k):
                acc -= X[i, a] * Y[j, a]
            free[i, j] = acc
    return free, matmul_a(N, free, ar)


@njit(inline="always")
def least_velocity_into(
    eps_v: FloatArray,
    free: FloatArray,
    Pi_pinv: FloatArray,
    N: FloatArray,
    qdd_p: FloatArray,
    qd_base: FloatArray,
    hz: float,
    ar: Arena,
) -> FloatArray:
    """The second level of eqs. (31)-(33): ``eps1 = eps_v + free (-Q^+ H)``, from the arena.

    ``H = qd_base + h (qdd_p + N eps_v)`` is the next joint velocity without it, ``Q^+ H =
    Pi^+ H / h`` with ``Pi = Q / h`` (``Pi_pinv`` its pseudo-inverse) and ``free`` the
    directions the first level leaves free (``I - A^+ A``).
    """
    nq = eps_v.shape[0]
    H = take1(ar, nq)
    for i in range(nq):
        acc = qdd_p[i]
        for j in range(nq):
            acc += N[i, j] * eps_v[j]
        H[i] = qd_base[i] + hz * acc
    z = take1(ar, nq)
    for i in range(nq):
        for j in range(nq):
            z[i] -= Pi_pinv[i, j] * H[j] / hz  # eq. (33): -Q^+ H
    eps1 = take1(ar, nq)
    for i in range(nq):
        acc = eps_v[i]
        for j in range(nq):
            acc += free[i, j] * z[j]
        eps1[i] = acc
    return eps1


@njit
def vibration_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """Case 2, eq. (26) with eps2 = 0; params :data:`VIBRATION`; diag residual, |eps1|."""
    nf = model.n_f
    xi_c = params[_V.xi_c : _V.xi_c + nf]
    lapack = params[_V.lapack_svd] != 0.0
    eps1, _, _, _, res, _ = vibration_solve(
        model, st, xi_c, params[_V.atol], params[_V.rtol], ar, lapack
    )
    diag[0] = res
    diag[1] = norm_vec(eps1)
    return eps1


@njit
def vibration_mobility_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """Case 3, eqs. (25), (31), (33): eps1 = A^+ b + (I - A^+ A)(-Q^+ H).

    params :data:`VIBRATION_MOBILITY` (horizon NaN: the scheme's own velocity map, or
    :data:`DEFAULT_HORIZON` for continuous schemes); diag (residual, |eps1|, rank Q, |Q|),
    rank and norm 0 where rank A = rank N (then Q = 0 exactly).
    """
    N = st.N
    nq = model.n_q
    nf = model.n_f
    lapack = params[_VM.lapack_svd] != 0.0
    xi_c = params[_VM.xi_c : _VM.xi_c + nf]
    eps1_v, A_pinv, A, _, res, rank_A = vibration_solve(
        model, st, xi_c, params[_VM.atol], params[_VM.rtol], ar, lapack
    )
    if not lapack:
        # the rows of A = P^T G N lie in the range of the projector N, whose rank is its trace
        # (n_R - rank J); when A has that rank, A^+ A = N and Q = N (I - A^+ A) = 0 exactly, so
        # eps2 has no effect (with one redundant joint, at every step): no need to form Q
        tr_N = 0.0
        for i in range(nq):
            tr_N += N[i, i]
        if rank_A == int(tr_N + 0.5):
            diag[0] = res
            diag[1] = norm_vec(eps1_v)
            diag[2] = 0.0
            diag[3] = 0.0
            return eps1_v
    hz = velocity_horizon(params[_VM.horizon], st.qd_gain)
    free, Pi = free_directions_a(N, A_pinv, A.T, nf, ar)  # I - A^+ A; Q / horizon, eq. (31)
    if lapack:
        Pi_pinv, rank_Q, sQ = pinv_lapack(Pi, params[_VM.q_tol], params[_VM.rtol])
    else:
        Pi_pinv, rank_Q, sQ = pinv_abs_a(Pi, params[_VM.q_tol], params[_VM.rtol], ar)
    eps1 = least_velocity_into(eps1_v, free, Pi_pinv, N, st.qdd_p, st.qd_base, hz, ar)
    diag[0] = res
    diag[1] = norm_vec(eps1)
    diag[2] = float(rank_Q)
    diag[3] = hz * sQ[0]
    return eps1


@njit
def pseudoinverse_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """Case 1, eps1 = 0; diag |eps1| = 0."""
    eps = take1(ar, st.q.shape[0])
    for i in range(eps.shape[0]):
        eps[i] = 0.0
    if diag.shape[0] > 0:
        diag[0] = 0.0
    return eps


@register
@dataclass(frozen=True)
class Pseudoinverse(Strategy):
    """Case 1 of the paper: no self-motion, eps1 = 0 in eq. (3)."""

    name: ClassVar[str] = "pseudoinverse"
    description: ClassVar[str] = "Case 1: minimum-norm joint acceleration, eps1 = 0"
    kernel_code: ClassVar[int | None] = 0
    kernel: ClassVar[Any] = staticmethod(pseudoinverse_kernel)
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (EPS1_NORM,)


def _xi_vector(xi_c: float | tuple[float, ...], n_f: int) -> FloatArray:
    if isinstance(xi_c, tuple):
        return np.asarray(xi_c, dtype=float)
    return np.full(n_f, float(xi_c))


def _check_xi(xi_c: float | tuple[float, ...]) -> None:
    values = xi_c if isinstance(xi_c, tuple) else (xi_c,)
    for v in values:
        ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
        if not ok:
            raise InvalidConfig(
                f"strategy.xi_c must be a finite number > 0 or a list of them, got {xi_c!r}",
                "strategy.xi_c",
                xi_c,
            )


@register
@dataclass(frozen=True)
class Vibration(Strategy):
    r"""Case 2: cancel the modal exciting force and impose damping ratio ``xi_c`` (sect. 3).

    Least-squares solution of A eps1 = b, A = P^T G (I - J^+ J), eqs. (21), (26), eps2 = 0.
    Departure from the printed eq. (18): the closed loop is
    ``eta'' + 2 xi_c omega eta' + omega^2 eta = 0`` and the modal damping matrix ``P^T C P`` is
    cancelled whole (docs/method.md, "Eq. (18)").

    Attributes:
        xi_c: selected modal damping ratio, one number or one per mode [-].
        atol: absolute singular-value floor for A^+ [sqrt(kg) m].
        rtol: relative singular-value floor (times the largest) for every pseudo-inverse of
            the strategy.  Zero by default; ``rtol = 6.7e-16, atol = q_tol = 0`` imitates
            MATLAB's ``pinv`` (``max(size) * eps * norm``) for the comparison in the report:
            it inverts rounding noise (docs/method.md, "Absolute cut-offs").
        lapack_svd: take the pseudo-inverses through LAPACK's SVD, as MATLAB and numpy do,
            instead of the Jacobi SVD.  Only meaningful with a relative cut-off, to imitate
            those tools: which rounding noise gets inverted depends on the SVD.
    """

    xi_c: float | tuple[float, ...] = 0.7
    atol: float = 1e-9
    rtol: float = 0.0
    lapack_svd: bool = False
    name: ClassVar[str] = "vibration"
    description: ClassVar[str] = "Case 2: self-motion damps the modes (eps1 = A^+ b, eps2 = 0)"
    kernel_code: ClassVar[int | None] = 1
    kernel: ClassVar[Any] = staticmethod(vibration_kernel)
    layout: ClassVar[Layout] = VIBRATION
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM)

    def __post_init__(self) -> None:
        _check_xi(self.xi_c)
        check_positive("atol", self.atol, allow_zero=True)
        check_positive("rtol", self.rtol, allow_zero=True)
        if not isinstance(self.lapack_svd, bool):
            raise InvalidConfig(
                f"strategy.lapack_svd must be true or false, got {self.lapack_svd!r}",
                "strategy.lapack_svd",
                self.lapack_svd,
            )
        if self.atol == 0 and self.rtol == 0:
            raise InvalidConfig(
                "strategy.atol and strategy.rtol cannot both be 0: a "
                "pseudo-inverse needs a cut-off",
                "strategy.atol",
                self.atol,
            )

    def bind(self, n_q: int, n_f: int) -> None:
        """Check a per-mode xi_c list against the number of modes."""
        if isinstance(self.xi_c, tuple) and len(self.xi_c) != n_f:
            raise InvalidConfig(
                f"strategy.xi_c has {len(self.xi_c)} entries but the arm has {n_f} modes",
                "strategy.xi_c",
                list(self.xi_c),
            )
        if n_f == 0:
            raise InvalidConfig(
                f"strategy {self.name!r} needs at least one flexible link; the arm has none",
                "strategy.name",
                self.name,
            )


@register
@dataclass(frozen=True)
class VibrationMobility(Vibration):
    r"""Case 3: vibration reduction plus minimum joint velocity, eqs. (29)-(33).

    ``eps1 = A^+ b + (I - A^+ A) eps2`` with ``eps2 = -Q^+ H`` minimising the next joint velocity
    ``q'_n = H + Q eps2`` (31), ``H = qd_base + h (J^+ (x''_d - J' q') + N A^+ b)`` and
    ``Q = h N (I - A^+ A)`` with the velocity horizon ``h``.  ``Q / h`` is an orthogonal
    projector; its rank is taken with the absolute floor ``q_tol``, so rounding noise is never
    inverted.  With one redundant joint Q = 0 exactly and eps2 has no effect
    (docs/method.md, "eps2 with one redundant joint").

    Attributes:
        q_tol: absolute singular-value floor for Q^+ [-].
        horizon: the velocity horizon h of eq. (31) [s]; None (default): the scheme's own
            velocity map (3 dt / 2 for the paper scheme), and for the continuous schemes,
            which have none, ``DEFAULT_HORIZON`` = 1.5 ms whatever the output step.
    """

    q_tol: float = 1e-8
    horizon: float | None = None
    name: ClassVar[str] = "vibration_mobility"
    uses_eps2: ClassVar[bool] = True
    description: ClassVar[str] = (
        "Case 3: vibration reduction, then the smallest next joint velocity (eps2 = -Q^+ H)"
    )
    kernel_code: ClassVar[int | None] = 2
    kernel: ClassVar[Any] = staticmethod(vibration_mobility_kernel)
    layout: ClassVar[Layout] = VIBRATION_MOBILITY
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (RESIDUAL, EPS1_NORM, RANK_Q, NORM_Q)

    def __post_init__(self) -> None:
        super().__post_init__()
        check_positive("q_tol", self.q_tol, allow_zero=True)
        if self.q_tol == 0 and self.rtol == 0:
            raise InvalidConfig(
                "strategy.q_tol and strategy.rtol cannot both be 0: Q's "
                "pseudo-inverse needs a cut-off",
                "strategy.q_tol",
                self.q_tol,
            )
        if self.horizon is not None:
            check_positive("horizon", self.horizon)

"""Spatial runs: a spatial arm on a 3-D end-effector task, the redundancy resolved by eq. (3).

One evaluation at a state ``(t, q, q', delta, delta')`` (:func:`evaluate`), the planar
evaluation of :mod:`flexarm.step` with the spatial model:

1. the commanded tip acceleration ``x''_c``: the task's, read inside the step being taken as
   :func:`flexarm.step.command` reads it (through the same compiled task functions), plus the
   optional feedback ``kd (x'_d - J q') + kp (x_d - xi(q))`` on the nominal tip;
2. the rigid task map at ``delta = 0``: the nominal tip ``xi(q)``, its Jacobian ``J``
   (3 x n_R: the joint columns of the tip Jacobian) and ``J' q'`` (the tip's velocity-product
   acceleration with ``delta = delta' = 0``, exact, from the spatial recursion), ``J^+`` with
   the absolute singular-value floor :data:`flexarm.step.J_ATOL`, ``N = I - J^+ J`` and
   ``qdd_p = J^+ (x''_c - J' q')``;
3. the terms of eq. (4) (:func:`flexarm.spatial.dynamics.terms`) and
   ``f = -h_f + g_f`` of eq. (6) (the sign of :func:`flexarm.step.blocks_into`);
4. the self-motion eps1 from flexarm's own compiled strategy kernel (the call
   :meth:`flexarm.strategies.base.Strategy.self_motion` makes, with the spatial blocks), then
   the null-space damping :func:`flexarm.strategies.kernels.null_damping_into`;
5. ``q'' = qdd_p + N eps1``, eq. (3), and ``delta''`` from eq. (8),
   ``M_ff delta'' = f - G q'' - C delta' - K delta``.

**Pose tasks** (:class:`~flexarm.spatial.tasks.SpatialPose`): six rows, the tip's position
and the rotation vector ``r`` of its frame's turn from the start, ``R_d = Rot(r_d) R0`` with
``R0`` the tip frame at ``q0`` (:func:`~flexarm.spatial.dynamics.tip_rotation`).  ``J`` stacks
the tip's ``J_v`` and the tip frame's ``J_w`` (6 x n_R), ``J' q'`` its ``a_v`` and ``a_w``;
the nominal orientation is ``log(R(q) R0^T)`` (:func:`~flexarm.spatial.chain.log_rotation`)
and the feedback's orientation error ``log(R_d R(q)^T)``, with ``omega_d = r_d'`` (the turn is
about a fixed axis).

**What the strategies see.**  A strategy kernel reads the step's arrays
(:class:`~flexarm.strategies.base.StepArrays`: ``N``, ``qdd_p``, ``M_s``, ``f`` ...) and, of the
arm, only ``n_q``, ``n_f``, the flexural stiffness ``K`` and damping ``C``; ``weighted`` also
the tip's partial velocities (``Apv``'s last row: here the spatial tip's ``J_v``, 3 x n, for
its mode weights ``|J_delta P_i|``) and the arm's reach (the sum of ``L``: the bodies' spans),
``manipulability_gradient`` and ``switching`` the joints' axes in the base frame (``Apv[0]``,
for the spatial rule of the gradient), ``planned`` only the time and its fixed directions ``E``
(given no ``basis``, the null space of the task's Jacobian at ``q0``, :func:`task_jacobian`:
``n_d = n_R - 3`` for a position task, ``n_R - 6`` for a pose; ``flexarm.spatial.optimal``
plans its coefficients).  The Python strategies (``qp``, ``plan_feedback``) read the
:class:`~flexarm.strategies.StepContext` of the step, the spatial ``Apv`` in it.
The spatial arm is handed to the kernels as :func:`strategy_model`: an
:class:`~flexarm.model.ArmModel` whose sizes, ``K`` and ``C`` are the spatial arm's and whose
planar geometry is empty, and only the strategies that read nothing else run
(:data:`SPATIAL_STRATEGIES`: every strategy flexarm registers); one registered later, which
may read the planar chain, is refused by name (``planar only``).  No strategy's
formula is written here: the kernels form the modes of the flexural block and
``A = P^T G N`` of eq. (21) from ``M_s`` and ``N`` themselves.  The first call of a strategy
compiles its kernel for this argument type (minutes; cached afterwards).

**Time integration** (:func:`simulate`): classical RK4 with the stage layout of
:func:`flexarm.schemes.rk4.python_loop` (the first stage is the row's record; the desired
acceleration is read inside ``[t, t + dt]``; ``qd_base = q'`` and a NaN gain: strategies use
their own velocity horizon) and :func:`flexarm.schemes.rk4.rk4_sum`, the divergence check
:func:`flexarm.step.check_state`.  A planar arm mapped by
:func:`~flexarm.spatial.chain.from_planar` with its task lifted to ``z = 0`` gives the planar
``rk4`` run (``tests/test_spatial_run.py``).

**Compiled.**  The evaluation (:func:`_evaluate_into`) and the RK4 loop (:func:`_rk4_rows`,
run in chunks of rows when ``progress`` is to be called between them, else in one call) are
kernels: the spatial recursion :func:`flexarm.spatial.dynamics.recursion_with` (its work
arrays allocated once per run), the pseudo-inverse by Householder QR of ``J^T`` where ``J``
has full rank with room above the floor (:func:`flexarm._linalg.pinv_qr_into`), else the
Jacobi SVD (:func:`flexarm._linalg.pinv_abs_a`), the strategy by its ``kernel_code``
(:func:`flexarm.strategies.kernels.eps1_of`, the compiled planar loop's dispatch) and a
Cholesky solve of eq. (8).  The deflected tip (from the record's own recursion) and the
desired tip of every row come from the same loop.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from flexarm._jit import borrow, keep_alive, njit
from flexarm._linalg import (
    arena,
    cho_solve_into,
    cholesky_into,
    matvec_into,
    null_projector_into,
    pinv_abs_a,
    pinv_qr_into,
    take,
)
from flexarm._types import FloatArray
from flexarm._validate import check_real, check_vector
from flexarm.exceptions import FlexarmError, InvalidConfig
from flexarm.schemes.paper import joint_update_into, newmark_into
from flexarm.schemes.rk4 import rk4_sum, rk4_sum_into
from flexarm.shaping import shape
from flexarm.spatial.chain import SpatialArm, log_rotation_into, rotation_into
from flexarm.spatial.dynamics import (
    mass_matrix,
    recursion_with,
    recursion_workspace,
    spatial_model,
    tip_map,
    tip_rotation,
)
from flexarm.spatial.spec import SPATIAL_SCHEMES
from flexarm.spatial.tasks import SpatialPose, SpatialTask, compile_spatial_task
from flexarm.spec import JointLimits
from flexarm.step import (
    ARENA_PER_SIZE,
    J_ATOL,
    check_state,
    context_from,
    joint_torques_into,
    python_eps1,
)
from flexarm.strategies.base import StepArrays, Strategy
from flexarm.strategies.kernels import eps1_of
from flexarm.strategies.shaping import ShaperStrategy
from flexarm.tasks.compiled import task_acc_into, task_eval

__all__ = [
    "SPATIAL_SCHEMES",
    "SPATIAL_STRATEGIES",
    "check_strategy",
    "SpatialResult",
    "evaluate",
    "modal_damping",
    "nominal",
    "simulate",
    "spatial_trajectory",
    "trajectory_stride",
    "strategy_model",
    "task_jacobian",
]

#: The strategies that run on a spatial arm: they read of the arm only its sizes, ``K`` and
#: ``C``, and ``weighted`` the tip's ``J_v`` and the reach, the gradient strategies the joints'
#: axes, ``plan_feedback`` the step's ``Apv`` (module docstring).  Every strategy flexarm
#: registers; one registered later is refused (it may read the planar chain).
SPATIAL_STRATEGIES: tuple[str, ...] = (
    "pseudoinverse",
    "vibration",
    "vibration_mobility",
    "damped_vibration",
    "task_priority",
    "weighted",
    "manipulability_gradient",
    "switching",
    "zv_shaper",
    "zvd_shaper",
    "qp",
    "planned",
    "plan_feedback",
)

#: The strategies that read the tip's position Jacobian as a whole (its manipulability):
#: refused on a pose task.
POSITION_ONLY: tuple[str, ...] = ("manipulability_gradient", "switching")

#: Divergence bound on the joint speeds, the planar default (``simulation.qd_max_deg_s``).
QD_MAX = math.radians(3600.0)


# --------------------------------------------------------------------------- the arm's view
def _beam_mass(beam: Any) -> FloatArray:
    """A beam's own modal mass matrix (its clamped modes), with its mode families' tip body."""
    S, w = beam.shapes, beam.w
    M = np.zeros((beam.n, beam.n))
    for comp, rho in ((0, beam.rhoA), (1, beam.rhoA), (2, beam.rhoIp)):
        F = S[0, comp]
        M += (F * (rho * w)) @ F.T
    T = beam.tip
    for comp, ms in ((0, beam.modes_y), (1, beam.modes_z)):
        if ms is not None:
            M += ms.tip_mass * np.outer(T[0, comp], T[0, comp])
            M += ms.tip_inertia * np.outer(T[1, comp], T[1, comp])
    return 0.5 * (M + M.T)


def modal_damping(arm: SpatialArm, ratio: float) -> FloatArray:
    """Flexural damping giving every beam's own clamped modes the damping ratio ``ratio``.

    The planar model's rule (:func:`flexarm.model.build`, a link's ``damping_ratio``), beam by
    beam: ``C_l = M_l Phi diag(2 ratio omega) Phi^T M_l`` with ``(K_l, M_l)`` the beam's
    clamped eigenproblem (its stiffness and modal mass, the tip body of its mode families
    included) and ``Phi`` mass-normalised, so that ``Phi^T C_l Phi = diag(2 ratio omega)``
    (the proportional damping of eq. (12)).  Block diagonal, constant.

    Args:
        arm: the arm.
        ratio: the damping ratio [-], ``>= 0``.

    Returns:
        ``C``, (n_f, n_f) [N s/m].
    """
    ratio = check_real(ratio, "damping_ratio", ge=0)
    C = np.zeros((arm.n_f, arm.n_f))
    for beam, o in zip(arm.beams, arm.off, strict=True):
        if beam is None or beam.n == 0:
            continue
        M_l = _beam_mass(beam)
        Lc = np.linalg.cholesky(M_l)
        Li = np.linalg.inv(Lc)
        w2, V = np.linalg.eigh(Li @ beam.K @ Li.T)
        Phi = Li.T @ V
        omega = np.sqrt(np.maximum(w2, 0.0))
        C_l = M_l @ Phi @ np.diag(2.0 * ratio * omega) @ Phi.T @ M_l
        s = slice(o, o + beam.n)
        C[s, s] = 0.5 * (C_l + C_l.T)
    return C


def damping(arm: SpatialArm, C: ArrayLike | None, damping_ratio: float) -> FloatArray:
    """The flexural damping of a run: ``C`` itself (checked), or :func:`modal_damping`.

    Raises:
        InvalidConfig: ``C`` is not a finite (n_f, n_f) matrix, or both are given.
    """
    if C is None:
        return modal_damping(arm, damping_ratio)
    nf = arm.n_f
    Cm = np.array(C, dtype=float)
    if Cm.shape != (nf, nf) or not np.all(np.isfinite(Cm)):
        raise InvalidConfig(
            f"C must be a finite ({nf}, {nf}) matrix, got shape {Cm.shape}", "C", Cm.shape
        )
    if damping_ratio:
        raise InvalidConfig(
            "give either C or damping_ratio, not both", "damping_ratio", damping_ratio
        )
    return Cm


def strategy_model(arm: SpatialArm, C: ArrayLike | None = None) -> Any:
    """The spatial arm as the strategy kernels read it: an :class:`~flexarm.model.ArmModel`.

    Its sizes (``n_links = n_q``, ``n_f``, ``off``, ``nmodes``), the flexural stiffness ``K``
    and damping ``C`` are the spatial arm's; ``L`` holds each body's span (its beam's length
    or the offset to the next joint); the planar beam integrals are empty and the planar
    masses zero: only :data:`SPATIAL_STRATEGIES`, which read none of them, are given it.

    Args:
        arm: the arm.
        C: flexural damping (n_f, n_f) [N s/m] (default zero).

    Returns:
        The :class:`~flexarm.model.ArmModel`.
    """
    from flexarm.model import ArmModel

    nq, nf = arm.n_q, arm.n_f
    K = np.ascontiguousarray(arm.stiffness()[nq:, nq:])
    Cm = np.zeros((nf, nf)) if C is None else np.ascontiguousarray(C, dtype=float)
    span = np.array(
        [
            b.L if b is not None else (float(np.linalg.norm(arm.p0[i + 1])) if i + 1 < nq else 0.0)
            for i, b in enumerate(arm.beams)
        ]
    )
    z = np.zeros(nq)
    return ArmModel(
        nq, nq, nf, 0, span, z.copy(), z.copy(), z.copy(),
        np.array([0 if b is None else b.n for b in arm.beams], dtype=np.int64),
        np.array(arm.off, dtype=np.int64),
        np.zeros((nq, 0)), np.zeros((nq, 0)), np.zeros((nq, 0, 0)), np.zeros((nq, 0)),
        np.zeros((nq, 0)), np.zeros((nq, 0, 0)), np.zeros((nq, 0, 0)), np.zeros((nq, 0, 0)),
        np.zeros((nq, 0, 0, 0)), np.zeros((nq, 0, 0, 0, 0)), 0, z.copy(), z.copy(), 0.0, 0.0,
        K, Cm, np.zeros(2),
    )  # fmt: skip


# --------------------------------------------------------------------------- one evaluation
def first_mode(arm: SpatialArm, q: FloatArray, K: FloatArray, C: FloatArray) -> tuple[float, float]:
    """``(omega_1 [rad/s], zeta_1)``: the first mode of the arm locked at ``q``, undeformed.

    The planar :func:`flexarm.shaping.first_mode` on the spatial model: the modes of the
    flexural block of ``M`` at ``(q, delta = 0)`` with the flexural stiffness ``K``
    (:func:`flexarm.modal.modes`), the damping ratio from ``P^T C P``
    (:func:`flexarm.shaping.lowest`).  What the input shapers are tuned to.

    Raises:
        InvalidConfig: the arm has no flexible link.
    """
    from flexarm.modal import modes
    from flexarm.shaping import lowest, no_mode_error

    nq = arm.n_q
    if arm.n_f == 0:
        raise no_mode_error()
    psi = np.zeros(arm.n)
    psi[:nq] = q
    omega, P = modes(mass_matrix(arm, psi)[nq:, nq:], K)
    return lowest(omega, P, C)


def nominal(arm: SpatialArm, q: FloatArray, qd: FloatArray) -> tuple[FloatArray, ...]:
    """The nominal (rigid, ``delta = 0``) tip map at ``(q, q')``.

    Returns:
        ``(xi, J, Jdqd)``: the nominal tip ``xi(q)`` (3,) [m], its Jacobian ``J = d xi / d q``
        (3, n_R) [m/rad] and ``J' q'`` (3,) [m/s^2], the tip's acceleration at ``q'' = 0``
        with ``delta = delta' = 0`` (the recursion's velocity-product acceleration: exact).
    """
    nq = arm.n_q
    psi = np.zeros(arm.n)
    psid = np.zeros(arm.n)
    psi[:nq] = q
    psid[:nq] = qd
    o, Jv, av = tip_map(arm, psi, psid)
    return o, np.ascontiguousarray(Jv[:, :nq]), av


def task_jacobian(arm: SpatialArm, q: ArrayLike, pose: bool = False) -> FloatArray:
    """The nominal (``delta = 0``) task Jacobian at ``q``, (3, n_R) or a pose task's (6, n_R).

    The tip's ``J_v``, and for a pose the tip frame's ``J_w`` below it.  ``J_w``'s column of a
    revolute joint is its axis in the base frame (the body frame after the joint turns its own
    axis: ``B_i a_i``), of a prismatic joint zero; undeflected, the beams add no turn.
    """
    from flexarm.spatial.dynamics import forward_kinematics

    nq = arm.n_q
    qa = _vec(q, nq, "q")
    J = nominal(arm, qa, np.zeros(nq))[1]
    if not pose:
        return J
    psi = np.zeros(arm.n)
    psi[:nq] = qa
    body = forward_kinematics(arm, psi).body
    Jw = np.zeros((3, nq))
    for i in range(nq):
        if not arm.prismatic[i]:
            Jw[:, i] = body[i, :3, :3] @ arm.axes[i]
    return np.vstack((J, Jw))


@dataclass(frozen=True)
class _Setup:
    """What every evaluation of one run reads."""

    arm: SpatialArm
    task: Any  # CompiledWaypoints
    arrays: Any  # TaskArrays
    strategy: Any  # Strategy
    model: Any  # ArmModel (strategy_model)
    params: FloatArray
    C: FloatArray
    kp: float
    kd: float
    #: the joints' axes at the nominal state and the tip's partial velocities J_v at the
    #: evaluated state, (2, 3, n) (``manipulability_gradient``, ``switching``, ``weighted``)
    apv: FloatArray = field(default_factory=lambda: np.zeros((2, 3, 1)))
    #: the tip frame's orientation at the start, (3, 3): a pose task's reference
    R0: FloatArray = field(default_factory=lambda: np.eye(3))


class _Eval:
    """One evaluation's outputs (the row's record takes them all)."""

    __slots__ = ("qdd", "ddd", "xdd", "tau", "x_nom")

    def __init__(self, qdd: FloatArray, ddd: FloatArray, xdd: FloatArray, tau: FloatArray,
                 x_nom: FloatArray) -> None:  # fmt: skip
        self.qdd, self.ddd, self.xdd, self.tau, self.x_nom = qdd, ddd, xdd, tau, x_nom


@njit
def _workspace(P: Any, n: int, nq: int, m: int) -> tuple[Any, ...]:
    """The work arrays of :func:`_evaluate_into` (allocated once per run).

    The recursion's (:func:`~flexarm.spatial.dynamics.recursion_workspace`), the
    pseudo-inverse's arena, then the evaluation's own.
    """
    nf = n - nq
    return (
        recursion_workspace(P), arena(8 * (nq + 6) ** 2),
        np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros(n), np.zeros(n), np.zeros(1),
        np.zeros(3), np.zeros((3, n)), np.zeros(3), np.zeros((0, 4, 4)), np.zeros((m, nq)),
        np.zeros((nq, nq)), np.zeros(nq), np.zeros(m), np.zeros(nf), np.zeros((nf, nf)),
        np.zeros(nf), np.zeros((0, 0)), np.zeros(0), np.zeros(m), np.zeros(nq),
        arena(ARENA_PER_SIZE * (n + 2) ** 2), np.zeros((nq, 4, 4)), np.zeros((nq, 4, 4)),
        np.zeros((nq, m)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)),
    )  # fmt: skip


@njit
def _tip_frame_rows(rws: tuple[Any, ...], R0: FloatArray, nq: int, J: FloatArray,
                    r3: FloatArray, x_nom: FloatArray, Rn: FloatArray, Rd: FloatArray,
                    v3: FloatArray) -> None:  # fmt: skip
    """A pose task's rows 3-5 from the nominal recursion's last frame (its work arrays ``rws``).

    ``J[3:] = J_w``, ``r3[3:] = -J_w' q'``, ``Rn = R(q)`` and ``x_nom[3:] = log(R(q) R0^T)``.
    """
    Rt, Jw, aw = rws[0], rws[4], rws[8]
    for i in range(3):
        r3[3 + i] = -aw[i]
        for j in range(nq):
            J[3 + i, j] = Jw[i, j]
        for j in range(3):
            Rn[i, j] = Rt[i, j]
            Rd[i, j] = Rt[i, 0] * R0[j, 0] + Rt[i, 1] * R0[j, 1] + Rt[i, 2] * R0[j, 2]
    log_rotation_into(Rd, v3)
    for i in range(3):
        x_nom[3 + i] = v3[i]


@njit
def _orientation_feedback(x_d: FloatArray, xd_d: FloatArray, xd: FloatArray, R0: FloatArray,
                          Rn: FloatArray, Rd: FloatArray, Rx: FloatArray, v3: FloatArray,
                          kp: float, kd: float, xdd: FloatArray) -> None:  # fmt: skip
    """A pose task's feedback: ``xdd[3:] += kp log(R_d R(q)^T) + kd (omega_d - J_w q')``.

    ``R_d = Rot(r_d) R0`` with ``r_d = x_d[3:]``; ``omega_d = xd_d[3:]`` (a turn about one
    axis); ``xd = J q'``; ``Rn = R(q)``.
    """
    ang = math.sqrt(x_d[3] * x_d[3] + x_d[4] * x_d[4] + x_d[5] * x_d[5])
    if ang > 0.0:
        for i in range(3):
            v3[i] = x_d[3 + i] / ang
        rotation_into(v3, ang, Rd)
    else:
        for i in range(3):
            for j in range(3):
                Rd[i, j] = 1.0 if i == j else 0.0
    for i in range(3):
        for j in range(3):
            Rx[i, j] = Rd[i, 0] * R0[0, j] + Rd[i, 1] * R0[1, j] + Rd[i, 2] * R0[2, j]
    for i in range(3):
        for j in range(3):
            Rd[i, j] = Rx[i, 0] * Rn[j, 0] + Rx[i, 1] * Rn[j, 1] + Rx[i, 2] * Rn[j, 2]
    log_rotation_into(Rd, v3)
    for i in range(3):
        xdd[3 + i] += kd * (xd_d[3 + i] - xd[3 + i]) + kp * v3[i]


@njit(inline="always")
def _prepare_into(P: Any, ta: Any, apv: FloatArray, R0: FloatArray, kp: float, kd: float,
                  t: float, lo: float, hi: float, q: FloatArray, qd: FloatArray, d: FloatArray,
                  dd: FloatArray, wk: tuple[Any, ...], xdd: FloatArray,
                  x_nom: FloatArray) -> None:  # fmt: skip
    """Steps 1-3 of an evaluation (module docstring) into ``wk``, ``xdd`` and ``x_nom``.

    The nominal tip map from :func:`~flexarm.spatial.dynamics.recursion_with` at
    ``delta = delta' = 0``; ``x''_c`` as :func:`flexarm.step.command` forms it; ``J^+`` with
    the floor :data:`flexarm.step.J_ATOL` (by QR where J has full rank above it, else by the
    SVD, module docstring) and ``N = I - J^+ J``; the terms of eq. (4) and ``f``; ``apv``: the
    joints' axes and the tip's partial velocities at the state.  A pose task (``m = 6``,
    ``xdd`` and ``x_nom`` of 6) adds the tip frame's rows: ``J_w``, its ``J_w' q'``, the
    nominal orientation as the rotation vector of ``R(q) R0^T`` and the orientation feedback
    on ``log(R_d R(q)^T)``, ``R_d = Rot(r_d) R0`` (module docstring).
    """
    (rws, arp, psi, psid, M, h, g, V, tip, Jtip, atip, nofr, J, N, qdd_p, r3, f, Lc, rhs, e2, e1,
     xd, eps1, ar, body, distal, Jpw, Rn, Rd, v3, Rx) = wk  # fmt: skip
    nq = q.shape[0]
    n = psi.shape[0]
    nf = n - nq
    m = xdd.shape[0]
    for i in range(n):
        psi[i] = 0.0
        psid[i] = 0.0
    for i in range(nq):
        psi[i] = q[i]
        psid[i] = qd[i]
    recursion_with(P, rws, psi, psid, False, e2, e1, e1, V, x_nom, Jtip, atip, body, distal)
    for i in range(3):
        for j in range(nq):
            J[i, j] = Jtip[i, j]
    for j in range(nq):  # the joints' axes in the base frame (the manipulability gradient's)
        for a in range(3):
            acc = 0.0
            for b in range(3):
                acc += body[j, a, b] * P.axes[j, b]
            apv[0, a, j] = acc
    # x''_c (flexarm.step.command): the task's acceleration inside [lo, hi], the feedback
    tt = t
    if hi > lo:
        eps = 1e-9 * (hi - lo)
        tt = min(max(t, lo + eps), hi - eps)
    task_acc_into(ta, tt, xdd)
    for i in range(3):
        r3[i] = -atip[i]
    if m == 6:  # out of line: the position tasks' step keeps its size
        _tip_frame_rows(rws, R0, nq, J, r3, x_nom, Rn, Rd, v3)
    if kp != 0.0 or kd != 0.0:
        x_d, xd_d, _ = task_eval(ta, t)
        matvec_into(J, qd, xd)
        for i in range(3):
            xdd[i] += kd * (xd_d[i] - xd[i]) + kp * (x_d[i] - x_nom[i])
        if m == 6:
            _orientation_feedback(x_d, xd_d, xd, R0, Rn, Rd, Rx, v3, kp, kd, xdd)
    for i in range(m):
        r3[i] += xdd[i]
    arp[1][0] = 0
    Jp = take(arp, nq, m)
    if not pinv_qr_into(J, J_ATOL, Jp, arp):  # rank-deficient (a planar arm's zero row)
        arp[1][0] = 0
        Jp = pinv_abs_a(J, J_ATOL, 0.0, arp)[0]
    for i in range(nq):
        for j in range(m):
            Jpw[i, j] = Jp[i, j]
    null_projector_into(J, Jpw, N)
    matvec_into(Jpw, r3, qdd_p)
    for i in range(nq, n):
        psi[i] = d[i - nq]
        psid[i] = dd[i - nq]
    recursion_with(P, rws, psi, psid, True, M, h, g, V, tip, Jtip, atip, nofr, nofr)
    for i in range(nf):
        f[i] = -h[nq + i] + g[nq + i]
    for a in range(3):  # the tip's partial velocities at the state (weighted's mode weights)
        for j in range(n):
            apv[1, a, j] = Jtip[a, j]


@njit(inline="always")
def _finish_into(C: FloatArray, Kf: FloatArray, d: FloatArray, dd: FloatArray,
                 wk: tuple[Any, ...], qdd: FloatArray, ddd: FloatArray,
                 tau: FloatArray) -> None:  # fmt: skip
    """Step 5 from :func:`_prepare_into`'s ``wk`` and the self-motion in it (``eps1``).

    ``q''`` by eq. (3), ``delta''`` by eq. (8) (a Cholesky solve with ``M_ff``) and ``tau`` by
    eq. (10).
    """
    (rws, arp, psi, psid, M, h, g, V, tip, Jtip, atip, nofr, J, N, qdd_p, r3, f, Lc, rhs, e2, e1,
     xd, eps1, ar, body, distal, Jpw, Rn, Rd, v3, Rx) = wk  # fmt: skip
    nq = qdd.shape[0]
    nf = d.shape[0]
    for i in range(nq):  # eq. (3)
        acc = qdd_p[i]
        for j in range(nq):
            acc += N[i, j] * eps1[j]
        qdd[i] = acc
    for i in range(nf):  # eq. (8)
        acc = f[i]
        for j in range(nq):
            acc -= M[nq + i, j] * qdd[j]
        for j in range(nf):
            acc -= C[i, j] * dd[j] + Kf[i, j] * d[j]
        rhs[i] = acc
    cholesky_into(M[nq:, nq:], Lc)
    cho_solve_into(Lc, rhs, ddd)
    joint_torques_into(M, h, g, nq, nf, qdd, ddd, tau)  # eq. (10)


@njit(inline="always")
def _evaluate_into(P: Any, ta: Any, code: int, params: FloatArray, model: Any,
                   C: FloatArray, Kf: FloatArray, apv: FloatArray, R0: FloatArray, kp: float,
                   kd: float, t: float, lo: float, hi: float, q: FloatArray,
                   qd: FloatArray, d: FloatArray, dd: FloatArray, qd_base: FloatArray,
                   qd_gain: float, diag: FloatArray, wk: tuple[Any, ...], qdd: FloatArray,
                   ddd: FloatArray, xdd: FloatArray, tau: FloatArray,
                   x_nom: FloatArray) -> None:  # fmt: skip
    """One evaluation (module docstring, steps 1-5) into preallocated outputs.

    ``qdd``, ``ddd``, ``xdd``, ``tau``, ``x_nom``: ``q''``, ``delta''``, ``x''_c``, the torques
    of eq. (10) and the nominal tip.  ``qd_base``, ``qd_gain``: the scheme's velocity map
    ``q'_new = qd_base + qd_gain q''`` the strategies see (RK4: ``q'`` and NaN; the paper's
    scheme, eq. (31): ``(q_{n-1} - q_{n-2}) / dt`` and ``3 dt / 2``).  :func:`_prepare_into`,
    the strategy's eps1 and the null-space damping (:func:`flexarm.strategies.kernels.eps1_of`,
    the compiled loop's dispatch by ``code``), :func:`_finish_into`.
    """
    _prepare_into(P, ta, apv, R0, kp, kd, t, lo, hi, q, qd, d, dd, wk, xdd, x_nom)
    M, J, N, qdd_p, f, eps1, ar, Jpw = wk[4], wk[12], wk[13], wk[14], wk[16], wk[22], wk[23], wk[26]
    st = StepArrays(t, q, qd, d, dd, J, Jpw, N, qdd_p, M, f, qd_base, qd_gain, apv)
    eps1_of(code, params, model, st, diag, eps1, ar)
    _finish_into(C, Kf, d, dd, wk, qdd, ddd, tau)


@njit
def _evaluate_once(P: Any, ta: Any, code: int, params: FloatArray, model: Any,
                   C: FloatArray, Kf: FloatArray, apv: FloatArray, R0: FloatArray, kp: float,
                   kd: float, t: float, lo: float, hi: float, q: FloatArray,
                   qd: FloatArray, d: FloatArray, dd: FloatArray,
                   diag: FloatArray) -> tuple[FloatArray, ...]:  # fmt: skip
    """:func:`_evaluate_into` into fresh arrays: ``(q'', delta'', x''_c, tau, x_nom)``."""
    nq, nf, m = q.shape[0], d.shape[0], ta.x0.shape[0]
    out = (np.zeros(nq), np.zeros(nf), np.zeros(m), np.zeros(nq), np.zeros(m))
    wk = _workspace(P, nq + nf, nq, m)
    _evaluate_into(P, ta, code, params, model, C, Kf, apv, R0, kp, kd, t, lo, hi, q, qd,
                   d, dd, qd, math.nan, diag, wk, out[0], out[1], out[2], out[3],
                   out[4])  # fmt: skip
    return out


@njit(inline="always")
def _record_tips(ta: Any, t: float, wk: tuple[Any, ...], xa: FloatArray, xd: FloatArray) -> None:
    """A row's deflected and desired tips into ``xa``, ``xd``.

    The deflected tip is the terms' recursion's, left in ``wk`` by the row's evaluation at
    ``(q, delta)``; the desired one the task's at ``t``.
    """
    tip = wk[8]
    for a in range(3):
        xa[a] = tip[a]
    xd[:] = task_eval(ta, t)[0]


@njit
def _rk4_rows(P: Any, ta: Any, code: int, params: FloatArray, model: Any, C: FloatArray,
              Kf: FloatArray, apv: FloatArray, R0: FloatArray, kp: float, kd: float,
              dt: float, n_steps: int, qd_max: float, time: FloatArray, Y: tuple[Any, ...],
              n0: int, n1: int) -> tuple[int, int, float, int]:  # fmt: skip
    """Rows ``n0 <= n < n1`` of the RK4 run (the stage layout of :func:`simulate`).

    Row ``n``'s record is its first stage's evaluation (and the deflected tip, the desired
    tip); the new state is :func:`flexarm.schemes.rk4.rk4_sum`, checked by
    :func:`flexarm.step.check_state`.  Returns ``(stop, joint, speed, n)``: ``stop != 0`` at
    the step from row ``n`` that diverged, else ``n = n1``.
    """
    nq, nf, m = Y[0].shape[1], Y[2].shape[1], Y[6].shape[1]
    n = nq + nf
    wk_owner = _workspace(P, n, nq, m)
    ys_owner = (_stage(nq, nf), _stage(nq, nf), _stage(nq, nf))
    ks_owner = (_stage(nq, nf), _stage(nq, nf), _stage(nq, nf), _stage(nq, nf))
    loose_owner = (np.zeros(m), np.zeros(m), np.zeros(nq))
    # borrowed views: no reference counting in the loop (the owners live until the return;
    # the counting cost more than the arithmetic, flexarm._jit.borrow)
    P, ta, params, model, C, Kf, apv, R0, time = borrow(
        (P, ta, params, model, C, Kf, apv, R0, time)
    )
    wk, ys, ks, loose, Y_ = borrow((wk_owner, ys_owner, ks_owner, loose_owner, Y))
    Q, QD, D, DD, QDD, DDD, XDD, TAU, XN, XA, XD, DIAG, scratch = Y_
    a3, x3, t3 = loose
    h2 = 0.5 * dt
    result = (0, 0, 0.0, n1)
    for row in range(n0, n1):
        t = time[row]
        q, qd, d, dd = Q[row], QD[row], D[row], DD[row]
        y0 = (q, qd, d, dd)
        k1 = (qd, QDD[row], dd, DDD[row])
        last = False
        # the four stages through one inlined evaluation (one copy of it in the build); stage 1
        # is the row's record, stage s > 1 the state y0 + h k_{s-1} (h = dt/2, dt/2, dt)
        for s in range(4):
            if s == 0:
                ts, y, dg = t, y0, DIAG[row]
                out = (QDD[row], DDD[row], XDD[row], TAU[row], XN[row])
            else:
                y, kp_ = ys[s - 1], (k1 if s == 1 else ks[s - 1])
                hs = dt if s == 3 else h2
                for c in range(4):
                    for i in range(y[c].shape[0]):
                        y[c][i] = y0[c][i] + hs * kp_[c][i]
                kn = ks[s]
                for i in range(nq):
                    kn[0][i] = y[1][i]
                for i in range(nf):
                    kn[2][i] = y[3][i]
                ts, dg = t + hs, scratch
                out = (kn[1], kn[3], x3, t3, a3)
            _evaluate_into(P, ta, code, params, model, C, Kf, apv, R0, kp, kd, ts, t, t + dt,
                           y[0], y[1], y[2], y[3], y[1], math.nan, dg, wk, out[0], out[1],
                           out[2], out[3], out[4])  # fmt: skip
            if s == 0:
                _record_tips(ta, t, wk, XA[row], XD[row])
                if row == n_steps:
                    last = True
                    break
        if last:
            break
        new = (Q[row + 1], QD[row + 1], D[row + 1], DD[row + 1])  # not kept if it fails
        for c in range(4):
            rk4_sum_into(y0[c], k1[c], ks[1][c], ks[2][c], ks[3][c], dt, new[c])
        stop, joint, speed = check_state(new[0], new[1], new[2], new[3], qd_max)
        if stop != 0:
            result = (stop, joint, speed, row)
            break
    keep_alive(wk_owner, ys_owner, ks_owner, loose_owner)
    return result


@njit
def _paper_rows(P: Any, ta: Any, code: int, params: FloatArray, model: Any, C: FloatArray,
                Kf: FloatArray, apv: FloatArray, R0: FloatArray, kp: float, kd: float,
                dt: float, n_steps: int, qd_max: float, time: FloatArray, Y: tuple[Any, ...],
                n0: int, n1: int, q_prev0: FloatArray) -> tuple[int, int, float, int]:  # fmt: skip
    """Rows ``n0 <= n < n1`` of a run by the paper's scheme, eqs. (29)-(31) (one evaluation).

    As the planar :func:`flexarm.schemes.paper.loop`: row ``n`` is evaluated at its state
    with the strategies' velocity map ``q'_new = (q_{n-1} - q_{n-2}) / dt + 3 dt / 2 q''``
    (``q_prev0 = q_0 - dt q'_0`` before row 0); the joints advance by
    :func:`~flexarm.schemes.paper.joint_update_into`, the modes by Newmark's average
    acceleration (:func:`~flexarm.schemes.paper.newmark_into`, implicit in K and C: stable at
    any step).  Returns ``(stop, joint, speed, n)`` as :func:`_rk4_rows`.
    """
    nq, nf, m = Y[0].shape[1], Y[2].shape[1], Y[6].shape[1]
    n = nq + nf
    wk_owner = _workspace(P, n, nq, m)
    loose_owner = (np.zeros(nq), np.zeros((nf, nf)), np.zeros((nf, nf)), np.zeros(nf))
    # borrowed views: no reference counting in the loop (as _rk4_rows)
    P, ta, params, model, C, Kf, apv, R0, time, q_prev0 = borrow(
        (P, ta, params, model, C, Kf, apv, R0, time, q_prev0)
    )
    wk, loose, Y_ = borrow((wk_owner, loose_owner, Y))
    Q, QD, D, DD, QDD, DDD, XDD, TAU, XN, XA, XD, DIAG, scratch = Y_
    qd_base, Keff, Lc, rhs = loose
    M, f = wk[4], wk[16]
    result = (0, 0, 0.0, n1)
    for row in range(n0, n1):
        q, d, dd = Q[row], D[row], DD[row]
        q_prev = Q[row - 1] if row > 0 else q_prev0
        for i in range(nq):
            qd_base[i] = (q[i] - q_prev[i]) / dt
        t = time[row]  # the row's record: its evaluation at its state, and the tips
        _evaluate_into(P, ta, code, params, model, C, Kf, apv, R0, kp, kd, t, t, t + dt, q,
                       QD[row], d, dd, qd_base, 1.5 * dt, DIAG[row], wk, QDD[row], DDD[row],
                       XDD[row], TAU[row], XN[row])  # fmt: skip
        _record_tips(ta, t, wk, XA[row], XD[row])
        if row == n_steps:
            break
        joint_update_into(q_prev, q, QDD[row], dt, Q[row + 1], QD[row + 1])
        newmark_into(M, f, C, Kf, nq, QDD[row], d, dd, DDD[row], dt, Keff, Lc, rhs, D[row + 1],
                     DD[row + 1])  # fmt: skip
        stop, joint, speed = check_state(Q[row + 1], QD[row + 1], D[row + 1], DD[row + 1],
                                         qd_max)  # fmt: skip
        if stop != 0:
            result = (stop, joint, speed, row)
            break
    keep_alive(wk_owner, loose_owner)
    return result


@njit
def _stage(nq: int, nf: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """One RK4 stage's ``(q, q', delta, delta')`` (or their rates), zero."""
    return np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)


@njit
def _prepare_once(P: Any, ta: Any, apv: FloatArray, R0: FloatArray, kp: float, kd: float,
                  t: float, lo: float, hi: float, q: FloatArray, qd: FloatArray, d: FloatArray,
                  dd: FloatArray, wk: tuple[Any, ...], xdd: FloatArray,
                  x_nom: FloatArray) -> None:  # fmt: skip
    """:func:`_prepare_into`, called from Python (a Python strategy's run, :func:`_rk4_python`)."""
    _prepare_into(P, ta, apv, R0, kp, kd, t, lo, hi, q, qd, d, dd, wk, xdd, x_nom)


@njit
def _finish_once(C: FloatArray, Kf: FloatArray, d: FloatArray, dd: FloatArray,
                 wk: tuple[Any, ...], qdd: FloatArray, ddd: FloatArray,
                 tau: FloatArray) -> None:  # fmt: skip
    """:func:`_finish_into`, called from Python (a Python strategy's run)."""
    _finish_into(C, Kf, d, dd, wk, qdd, ddd, tau)


def _evaluate_python(s: _Setup, P: Any, wk: tuple[Any, ...], t: float, lo: float, hi: float,
                     q: FloatArray, qd: FloatArray, d: FloatArray, dd: FloatArray,
                     diag: FloatArray, qdd: FloatArray, ddd: FloatArray, xdd: FloatArray,
                     tau: FloatArray, x_nom: FloatArray) -> None:  # fmt: skip
    """:func:`_evaluate_into` with a Python strategy (qp, plan_feedback) between its halves.

    The strategy reads the :class:`~flexarm.strategies.StepContext` of the prepared step
    (:func:`flexarm.step.context_from`, with the spatial ``Apv``) and its eps1 gets the
    null-space damping as the compiled loop's (:func:`flexarm.step.python_eps1`).
    """
    nq = q.shape[0]
    _prepare_once(P, s.arrays, s.apv, s.R0, s.kp, s.kd, t, lo, hi, q, qd, d, dd, wk, xdd, x_nom)
    Ms, h, g, J, N, qdd_p, f, eps1, Jp = (wk[i] for i in (4, 5, 6, 12, 13, 14, 16, 22, 26))
    ctx = context_from(s.model, t, q.copy(), qd.copy(), d.copy(), dd.copy(), J, Jp, N, qdd_p,
                       Ms, f, -h[:nq] + g[:nq], qd.copy(), math.nan, float(s.task.motion_end),
                       s.apv.copy())  # fmt: skip
    e, values = python_eps1(s.strategy, ctx)
    eps1[:] = e
    for k, dg in enumerate(s.strategy.diagnostics):
        diag[k] = float(values.get(dg.name, math.nan))
    _finish_once(s.C, s.model.K, d, dd, wk, qdd, ddd, tau)


def _rk4_python(s: _Setup, dt: float, n_steps: int, qd_max: float, time: FloatArray,
                Y: tuple[Any, ...], progress: Callable[[float], None] | None,
                every: int) -> tuple[int, int, float, int]:  # fmt: skip
    """:func:`_rk4_rows` for a Python strategy, every row (the same stages, in Python).

    Returns ``(stop, joint, speed, n)`` as :func:`_rk4_rows` (``n``: the row that diverged).
    """
    Q, QD, D, DD, QDD, DDD, XDD, TAU, XN, XA, XD, DIAG, scratch = Y
    nq, nf, m = Q.shape[1], D.shape[1], XDD.shape[1]
    P = spatial_model(s.arm)
    wk = _workspace(P, nq + nf, nq, m)
    tip = wk[8]  # the terms' recursion's tip: at (q, delta), the deflected tip
    x3, t3, a3 = np.zeros(m), np.zeros(nq), np.zeros(m)
    for row in range(n_steps + 1):
        t = float(time[row])
        y0 = (Q[row], QD[row], D[row], DD[row])
        _evaluate_python(s, P, wk, t, t, t + dt, *y0, DIAG[row], QDD[row], DDD[row], XDD[row],
                         TAU[row], XN[row])  # fmt: skip
        XA[row] = tip[:3]
        XD[row] = task_eval(s.arrays, t)[0]
        if row == n_steps:
            break
        ks = [(QD[row], QDD[row], DD[row], DDD[row])]
        for stage in range(3):
            hs = dt if stage == 2 else 0.5 * dt
            y = [y0[c] + hs * ks[-1][c] for c in range(4)]
            qdd, ddd = np.zeros(nq), np.zeros(nf)
            _evaluate_python(s, P, wk, t + hs, t, t + dt, y[0], y[1], y[2], y[3], scratch, qdd,
                             ddd, x3, t3, a3)  # fmt: skip
            ks.append((y[1], qdd, y[3], ddd))
        new = [rk4_sum(y0[c], ks[0][c], ks[1][c], ks[2][c], ks[3][c], dt) for c in range(4)]
        stop, joint, speed = check_state(new[0], new[1], new[2], new[3], qd_max)
        if stop != 0:
            return stop, joint, speed, row
        Q[row + 1], QD[row + 1], D[row + 1], DD[row + 1] = new
        if progress is not None and (row + 1) % every == 0 and row + 1 < n_steps:
            progress((row + 1) / n_steps)
    return 0, 0, 0.0, n_steps + 1


def _args(s: _Setup) -> tuple[Any, ...]:
    """The arguments every compiled evaluation of the run takes, before the time."""
    code = int(type(s.strategy).kernel_code)
    Kf = s.model.K  # the flexural stiffness, as strategy_model packs it
    return (spatial_model(s.arm), s.arrays, code, s.params, s.model, s.C, Kf, s.apv, s.R0, s.kp,
            s.kd)  # fmt: skip


def _evaluate(s: _Setup, t: float, lo: float, hi: float, q: FloatArray, qd: FloatArray,
              d: FloatArray, dd: FloatArray, diag: FloatArray) -> _Eval:  # fmt: skip
    with np.errstate(over="ignore"):  # the Jacobi SVD's benign overflow (plain Python only)
        if s.strategy.kernel is not None:
            return _Eval(*_evaluate_once(*_args(s), t, lo, hi, q, qd, d, dd, diag))
        nq, nf, m = q.shape[0], d.shape[0], s.task.x0.shape[0]
        P = spatial_model(s.arm)
        out = (np.zeros(nq), np.zeros(nf), np.zeros(m), np.zeros(nq), np.zeros(m))
        wk = _workspace(P, nq + nf, nq, m)
        _evaluate_python(s, P, wk, t, lo, hi, q, qd, d, dd, diag, *out)
        return _Eval(*out)


def evaluate(
    arm: SpatialArm,
    task: SpatialTask,
    q: ArrayLike,
    qd: ArrayLike,
    d: ArrayLike | None = None,
    dd: ArrayLike | None = None,
    t: float = 0.0,
    strategy: str = "vibration",
    strategy_params: dict[str, Any] | None = None,
    q0: ArrayLike | None = None,
    kp: float = 0.0,
    kd: float = 0.0,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eqs. (3) and (8) at one state (the evaluation :func:`simulate` integrates).

    Args:
        arm: the arm.
        task: the task (compiled against the nominal tip at ``q0``, default ``q``).
        q: joint angles, (n_R,) [rad].
        qd: joint rates, (n_R,) [rad/s].
        d: modal coordinates, (n_F,) (default zero).
        dd: modal rates, (n_F,) (default zero).
        t: time [s] (the task is read at ``t``).
        strategy: the strategy's name (:data:`SPATIAL_STRATEGIES`).
        strategy_params: its parameters.
        q0: the start configuration the task starts from.
        kp: feedback gain on the nominal tip's position (a pose's: and orientation) [1/s^2].
        kd: feedback gain on its velocity (and angular velocity) [1/s].

    Returns:
        ``(q'', delta'', x''_c)`` (``x''_c`` (3,), a pose task's (6,): the angular part last).
    """
    s = _setup(arm, task, strategy, strategy_params, q if q0 is None else q0, None, None, 0.0,
               kp, kd)[0]  # fmt: skip
    qa, qda = _vec(q, arm.n_q, "q"), _vec(qd, arm.n_q, "qd")
    da = np.zeros(arm.n_f) if d is None else _vec(d, arm.n_f, "d")
    dda = np.zeros(arm.n_f) if dd is None else _vec(dd, arm.n_f, "dd")
    diag = np.zeros(len(s.strategy.diagnostics))
    e = _evaluate(s, float(t), float(t), float(t), qa, qda, da, dda, diag)
    return e.qdd, e.ddd, e.xdd


# --------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class SpatialResult:
    """A spatial run (every array a row per sample ``time``; SI units, radians).

    Attributes:
        time: (T,) [s].
        q, qd, qdd: joint angles, rates, accelerations, (T, n_R).
        phi, phid, phidd: modal coordinates, rates, accelerations, (T, n_F).
        tau: joint torques of eq. (10) holding the flexible arm on the motion, (T, n_R) [N m].
        x_nominal: the nominal tip ``xi(q)`` (rigid, ``delta = 0``), (T, 3) [m].
        x_actual: the deflected tip, (T, 3) [m].
        x_desired: the task's tip, (T, 3) [m].
        xdd_c: the commanded tip acceleration, (T, 3) [m/s^2].
        err_nominal: ``|x_nominal - x_desired|``, (T,) [m].
        diagnostics: the strategy's per-step diagnostics by name, (T,) each.
        status: ``"completed"`` or ``"diverged"``.
        reason: why a run stopped early (empty when completed).
        strategy: the strategy's name.
        motion_end: when the task's commanded motion ends [s].
        dt: the time step [s].
        wall_time: the run's wall-clock time [s].
        r_nominal: a pose task's nominal orientation, the rotation vector of
            ``R(q) R(q0)^T`` (base frame), (T, 3) [rad]; None for a position task.
        r_desired: the pose task's, ``r_d`` of ``R_d = Rot(r_d) R(q0)``, (T, 3) [rad].
        alpha_c: the commanded angular acceleration of the tip frame, (T, 3) [rad/s^2].
        err_orientation: the angle of ``R_d R(q)^T``, (T,) [rad].
        rows: the run's whole state and record arrays, kept by ``simulate(..., keep=True)``
            for runs that start from this one's rows (``simulate``'s ``start``); else None.
        scheme: the time integrator, ``"rk4"`` or ``"paper"`` (:data:`SPATIAL_SCHEMES`).
    """

    time: FloatArray
    q: FloatArray
    qd: FloatArray
    qdd: FloatArray
    phi: FloatArray
    phid: FloatArray
    phidd: FloatArray
    tau: FloatArray
    x_nominal: FloatArray
    x_actual: FloatArray
    x_desired: FloatArray
    xdd_c: FloatArray
    err_nominal: FloatArray
    diagnostics: dict[str, FloatArray]
    status: str
    reason: str
    strategy: str
    motion_end: float
    dt: float
    wall_time: float
    r_nominal: FloatArray | None = None
    r_desired: FloatArray | None = None
    alpha_c: FloatArray | None = None
    err_orientation: FloatArray | None = None
    rows: tuple[FloatArray, ...] | None = field(default=None, repr=False, compare=False)
    scheme: str = "rk4"

    @property
    def deflection(self) -> FloatArray:
        """The tip's deflection ``|x_actual - x_nominal|``, (T,) [m]: the links' vibration."""
        out: FloatArray = np.linalg.norm(self.x_actual - self.x_nominal, axis=1)
        return out

    def summary(self) -> dict[str, Any]:
        """The run in numbers (SI units).

        ``max_deflection`` and ``residual_deflection`` are the largest tip deflection over the
        run and after the motion end [m]; ``max_tracking_error`` the largest
        ``err_nominal`` [m]; ``peak_joint_speed`` the largest ``|q'_i|`` [rad/s] and
        ``final_joint_speed`` the largest at the end (a self-motion still running); a pose
        run adds ``max_orientation_error``, the largest ``err_orientation`` [rad].
        """
        after = self.time >= self.motion_end - 1e-12
        defl = self.deflection
        return {
            "strategy": self.strategy,
            "status": self.status,
            "t_end": float(self.time[-1]),
            "max_deflection": float(np.max(defl)),
            "residual_deflection": float(np.max(defl[after])) if np.any(after) else math.nan,
            "peak_joint_speed": float(np.max(np.abs(self.qd))),
            "final_joint_speed": float(np.max(np.abs(self.qd[-1]))),
            "max_tracking_error": float(np.max(self.err_nominal)),
            "peak_torque": float(np.max(np.abs(self.tau))),
            "wall_time": self.wall_time,
            **(
                {"max_orientation_error": float(np.max(self.err_orientation))}
                if self.err_orientation is not None
                else {}
            ),
        }


def _vec(v: ArrayLike, n: int, name: str) -> FloatArray:
    """``v`` as ``n`` finite numbers (:func:`flexarm._validate.check_vector`'s message)."""
    return np.array(check_vector(v, name, n), dtype=np.float64)


def _strategy(name: str | Strategy, params: dict[str, Any] | None, arm: SpatialArm, m: int,
              q0: FloatArray) -> Any:  # fmt: skip
    from flexarm.strategies import make
    from flexarm.strategies.planned import null_basis

    nq, nf, slides = arm.n_q, arm.n_f, any(arm.prismatic)
    if isinstance(name, Strategy):  # a strategy object (a study's recorder): checked alike
        strat, name = name, name.name
    else:
        if name in ("planned", "plan_feedback") and not (params or {}).get("basis"):
            # the task's null space at the start: n_d = n_R - m directions (module docstring)
            E = null_basis(task_jacobian(arm, q0, m == 6))
            params = {**(params or {}), "basis": [float(v) for v in E.ravel()]}
        strat = make(name, params)
    if name not in SPATIAL_STRATEGIES:
        raise InvalidConfig(
            f"strategy {name!r} is planar only (it reads the planar chain or a 2-D task); "
            f"on a spatial arm use one of: {', '.join(SPATIAL_STRATEGIES)}",
            "strategy.name",
            name,
        )
    if name == "task_priority" and nq - m < 2:
        task = "3-D position" if m == 3 else "6-D pose"
        raise InvalidConfig(
            f"strategy 'task_priority' needs at least 2 redundant joints (n_R - {m} >= 2 for "
            f"the {task} task); the arm has {nq} joints",
            "strategy.name",
            name,
        )
    if slides and name in POSITION_ONLY:
        raise InvalidConfig(
            f"strategy {name!r} takes the manipulability's gradient by the rule of revolute "
            "joints; this arm has a prismatic joint",
            "strategy.name",
            name,
        )
    if m == 6 and name in POSITION_ONLY:
        raise InvalidConfig(
            f"strategy {name!r} reads the manipulability of the tip's position Jacobian: a "
            "position task only (SpatialLine, SpatialWaypoints, SpatialArc, SpatialSpline), "
            "not a SpatialPose",
            "strategy.name",
            name,
        )
    strat.bind(nq, nf)
    return strat


def check_strategy(
    arm: SpatialArm,
    name: str,
    params: dict[str, Any] | None = None,
    pose: bool = False,
    q0: ArrayLike | None = None,
    scheme: str = "rk4",
) -> None:
    """Refuse a strategy that cannot run on ``arm`` (with ``scheme``) before any run starts.

    The checks :func:`simulate` makes of its strategy (the name among
    :data:`SPATIAL_STRATEGIES`, its parameters, what it needs of the arm: a flexible link, two
    redundant joints, revolute joints), for a position task or, with ``pose``, a pose task;
    ``flexarm spatial-run`` checks every strategy it is given before the first one runs.
    ``q0``: the start (default zero), where ``planned`` takes its directions.

    Raises:
        InvalidConfig: the strategy cannot run on this arm (the message names it and why).
    """
    q = np.zeros(arm.n_q) if q0 is None else _vec(q0, arm.n_q, "q0")
    _check_scheme(scheme, _strategy(name, params, arm, 6 if pose else 3, q))


def _check_scheme(scheme: str, strategy: Strategy) -> None:
    """Refuse a scheme not in :data:`SPATIAL_SCHEMES`, or ``"paper"`` with a Python strategy.

    The paper's loop (:func:`_paper_rows`) runs the compiled strategies only.
    """
    if scheme not in SPATIAL_SCHEMES:
        raise InvalidConfig(
            f"scheme must be one of {', '.join(SPATIAL_SCHEMES)} for a spatial arm, got {scheme!r}",
            "scheme",
            scheme,
        )
    if scheme == "paper" and strategy.kernel is None:
        raise InvalidConfig(
            f"scheme 'paper' runs the compiled strategies; {strategy.name} (Python) runs with "
            "scheme 'rk4'",
            "scheme",
            scheme,
        )


def trajectory_stride(dt: float, rate_hz: float) -> int:
    """The samples between a trajectory's points at ``rate_hz`` from a run at step ``dt``.

    Raises:
        InvalidConfig: ``dt`` is not a step, or ``rate_hz`` does not divide the run's
            sample rate ``1 / dt``.
    """
    check_real(dt, "dt", gt=0, unit="s")
    ok = isinstance(rate_hz, int | float) and not isinstance(rate_hz, bool)
    ratio = 1.0 / (dt * rate_hz) if ok and rate_hz > 0 else math.nan
    stride = int(round(ratio)) if math.isfinite(ratio) else 0
    if stride < 1 or abs(ratio - stride) > 1e-9 * max(ratio, 1.0):
        raise InvalidConfig(
            f"rate_hz must divide the run's sample rate {1 / dt:.6g} Hz, got {rate_hz!r}",
            "rate_hz",
            rate_hz,
        )
    return stride


def _setup(
    arm: SpatialArm,
    task: SpatialTask,
    strategy: str | Strategy,
    strategy_params: dict[str, Any] | None,
    q0: ArrayLike | None,
    qd0: ArrayLike | None,
    C: ArrayLike | None,
    damping_ratio: float,
    kp: float,
    kd: float = 0.0,
    limits: JointLimits | None = None,
) -> tuple[_Setup, FloatArray, FloatArray, FloatArray, FloatArray]:
    if not isinstance(arm, SpatialArm):
        raise InvalidConfig(f"arm must be a SpatialArm, got {arm!r}", "arm", arm)
    nq, nf = arm.n_q, arm.n_f
    q = np.zeros(nq) if q0 is None else _vec(q0, nq, "q0")
    qd = np.zeros(nq) if qd0 is None else _vec(qd0, nq, "qd0")
    if np.any(qd != 0.0):
        raise InvalidConfig("qd0 must be zero: the spatial tasks start at rest", "qd0", qd.tolist())
    check_real(kp, "kp", ge=0, unit="1/s^2")
    check_real(kd, "kd", ge=0, unit="1/s")
    m = 6 if isinstance(task, SpatialPose) else 3  # the task's rows
    strat = _strategy(strategy, strategy_params, arm, m, q)
    if limits is not None:
        if not isinstance(limits, JointLimits):
            raise InvalidConfig(f"limits must be a JointLimits, got {limits!r}", "limits", limits)
        for name in JointLimits.QUANTITIES:
            v = getattr(limits, name)
            if v is not None and len(v) != nq:
                raise InvalidConfig(
                    f"limits.{name} needs {nq} entries (one per joint), got {len(v)}",
                    f"limits.{name}",
                    list(v),
                )
    if hasattr(strat, "bind_limits"):  # qp keeps to them
        strat.bind_limits(limits if limits is not None else JointLimits())
    Cm = damping(arm, C, damping_ratio)
    xi0 = nominal(arm, q, qd)[0]
    ctask = compile_spatial_task(task, xi0, arm)
    model = strategy_model(arm, Cm)
    if isinstance(strat, ShaperStrategy):  # the pseudo-inverse on the shaped command
        omega, zeta = strat.tuned(lambda: first_mode(arm, q, model.K, Cm), nf)
        ctask = shape(ctask, *strat.designed(omega, zeta))
    params = strat.packed_params(nq, nf, float(ctask.motion_end))
    psi0 = np.concatenate((q, np.zeros(nf)))
    s = _Setup(arm, ctask, ctask.arrays, strat, model, params, Cm,
               float(kp), float(kd), np.zeros((2, 3, arm.n)), tip_rotation(arm, psi0))  # fmt: skip
    return s, q, qd, np.zeros(nf), np.zeros(nf)


def simulate(
    arm: SpatialArm,
    task: SpatialTask,
    strategy: str | Strategy = "vibration",
    strategy_params: dict[str, Any] | None = None,
    q0: ArrayLike | None = None,
    qd0: ArrayLike | None = None,
    dt: float = 1e-3,
    t_end: float | None = None,
    kp: float = 0.0,
    kd: float = 0.0,
    damping_ratio: float = 0.0,
    C: ArrayLike | None = None,
    qd_max: float = QD_MAX,
    progress: Callable[[float], None] | None = None,
    limits: JointLimits | None = None,
    start: tuple[int, tuple[FloatArray, ...]] | None = None,
    keep: bool = False,
    scheme: str = "rk4",
) -> SpatialResult:
    """Integrate eqs. (3) and (8) by RK4 or the paper's scheme while the nominal tip follows task.

    Args:
        arm: the spatial arm.
        task: a :data:`~flexarm.spatial.tasks.SpatialTask` (a line, waypoints, an arc or a
            spline), from the nominal tip at ``q0``.
        strategy: the strategy's name, one of :data:`SPATIAL_STRATEGIES` (or a strategy
            object of one of them, which ``strategy_params`` do not change).
        strategy_params: its parameters (``{"xi_c": 0.7}``).
        q0: start joint angles, (n_R,) [rad] (default zero); the arm starts undeflected.
        qd0: start joint rates, (n_R,) [rad/s]; must be zero (the tasks start at rest).
        dt: time step [s].
        t_end: end time [s] (default: the task's motion plus hold).
        kp: feedback gain on the nominal tip position [1/s^2].
        kd: feedback gain on the nominal tip velocity [1/s].
        damping_ratio: structural damping ratio of every beam's own modes [-]
            (:func:`modal_damping`; default 0: undamped, as the spatial model).
        C: or the flexural damping matrix itself, (n_F, n_F) [N s/m].
        qd_max: divergence bound on the joint speeds [rad/s].
        progress: called with the fraction done, about 100 times.
        limits: the joints' limits ``qp`` keeps to (:class:`~flexarm.spec.JointLimits`, one
            entry per joint; :func:`flexarm.spatial.urdf.joint_limits` reads a URDF's); the
            other strategies do not read them.
        start: ``(n0, rows)``: start at row ``n0`` from ``rows``, the arrays of another run
            (:attr:`SpatialResult.rows` of a ``keep`` run) whose rows ``0 .. n0`` are this
            run's (the same arm, start, task, ``dt`` and ``t_end``, a strategy that acts alike
            before ``n0``; the planner's perturbed runs): those rows are copied, the others
            integrated, bit for bit the whole run.  Compiled strategies only.
        keep: keep the run's arrays on the result (:attr:`SpatialResult.rows`).
        scheme: ``"rk4"`` (four evaluations a step) or ``"paper"``: the paper's scheme, eqs.
            (29)-(31), with Newmark's average acceleration for eq. (8) (one evaluation a
            step, stable at any step for the stiff modes; :func:`_paper_rows`); compiled
            strategies only.

    Returns:
        The :class:`SpatialResult` (a diverged run keeps its rows up to the last finite one).

    Raises:
        InvalidConfig: a bad input (the message names it): the state's sizes or values, the
            task (an unreachable point), a strategy not among :data:`SPATIAL_STRATEGIES`,
            ``dt``, ``t_end``, a ``scheme`` other than the two, or ``"paper"`` with a Python
            strategy.
    """
    s, q, qd, d, dd = _setup(arm, task, strategy, strategy_params, q0, qd0, C, damping_ratio,
                             kp, kd, limits)  # fmt: skip
    _check_scheme(scheme, s.strategy)  # before any row runs
    check_real(dt, "dt", gt=0, unit="s")
    check_real(qd_max, "qd_max", gt=0, unit="rad/s")
    if t_end is not None:
        check_real(t_end, "t_end", gt=0, unit="s")
    T_end = float(s.task.duration if t_end is None else t_end)
    n_steps = int(round(T_end / dt))
    if n_steps < 1:
        raise InvalidConfig(f"t_end must be at least dt = {dt!r} s, got {T_end!r}", "t_end", T_end)
    nq, nf = arm.n_q, arm.n_f
    rows = n_steps + 1
    time = dt * np.arange(rows, dtype=float)
    Q, QD, QDD, TAU = (np.full((rows, nq), np.nan) for _ in range(4))
    D, DD, DDD = (np.full((rows, nf), np.nan) for _ in range(3))
    dim = int(s.task.x0.shape[0])  # 3: a position task, 6: a pose task
    XN, XDD = np.full((rows, dim), np.nan), np.full((rows, dim), np.nan)
    names = [dg.name for dg in s.strategy.diagnostics]
    DIAG = np.full((rows, len(names)), np.nan)
    scratch = np.zeros(len(names))
    XA, XD = np.full((rows, 3), np.nan), np.full((rows, dim), np.nan)
    Q[0], QD[0], D[0], DD[0] = q, qd, d, dd
    every = max(1, n_steps // 100) if progress is not None else n_steps  # progress's chunks
    stop, valid, reason = 0, rows, ""
    args = _args(s) if s.strategy.kernel is not None else ()
    Y = (Q, QD, D, DD, QDD, DDD, XDD, TAU, XN, XA, XD, DIAG, scratch)
    n = 0 if start is None else _resume(Y, start, s.strategy.kernel is None)
    wall = _time.perf_counter()
    if s.strategy.kernel is None:  # a Python strategy (qp, plan_feedback): every row from Python
        with np.errstate(over="ignore"):
            stop, joint, speed, m = _rk4_python(s, float(dt), n_steps, float(qd_max), time, Y,
                                                progress, max(1, n_steps // 100))  # fmt: skip
    rows_of = _paper_rows if scheme == "paper" else _rk4_rows
    extra = (Q[0] - dt * QD[0],) if scheme == "paper" else ()  # q_{-1}, eq. (31)'s start
    while s.strategy.kernel is not None and n <= n_steps:
        # chunks of ``every`` steps (the progress calls), the last row on its own
        n1 = min(n + every, n_steps) if n < n_steps else n_steps + 1
        # the Jacobi SVD's rotation angle overflows to its limit t = 0 for a zero row of J
        # (a planar arm's z); compiled code does not warn, plain Python (FLEXARM_JIT=0) would
        with np.errstate(over="ignore"):
            stop, joint, speed, m = rows_of(*args, float(dt), n_steps, float(qd_max), time, Y,
                                            n, n1, *extra)  # fmt: skip
        if stop != 0:
            break
        if progress is not None and n1 <= n_steps and n1 % every == 0:
            progress(n1 / n_steps)
        n = n1
    if stop != 0:
        from flexarm.runner import stop_reason

        valid = m + 1
        reason = stop_reason(stop, joint, speed, float(time[m]) + dt, float(qd_max))
    elif progress is not None:
        progress(1.0)
    wall = _time.perf_counter() - wall
    k = slice(0, valid)
    return SpatialResult(
        time=time[k],
        q=Q[k],
        qd=QD[k],
        qdd=QDD[k],
        phi=D[k],
        phid=DD[k],
        phidd=DDD[k],
        tau=TAU[k],
        x_nominal=XN[k, :3],
        x_actual=XA[k],
        x_desired=XD[k, :3],
        xdd_c=XDD[k, :3],
        err_nominal=np.linalg.norm(XN[k, :3] - XD[k, :3], axis=1),
        diagnostics={nm: DIAG[k, i].copy() for i, nm in enumerate(names)},
        status="completed" if stop == 0 else "diverged",
        reason=reason,
        strategy=s.strategy.name,
        motion_end=float(s.task.motion_end),
        dt=float(dt),
        wall_time=wall,
        **(orientation_series(XN[k, 3:], XD[k, 3:], XDD[k, 3:]) if dim == 6 else {}),
        rows=Y if keep else None,
        scheme=scheme,
    )


def _resume(Y: tuple[FloatArray, ...], start: tuple[int, tuple[FloatArray, ...]],
            python: bool) -> int:  # fmt: skip
    """Copy rows ``0 .. n0`` of ``start``'s arrays into the run's ``Y``; returns ``n0``."""
    n0, prior = start
    if python:
        raise InvalidConfig(
            "start: a Python strategy (qp, plan_feedback) integrates every row", "start", n0
        )
    rows = Y[0].shape[0]
    if not (isinstance(n0, int | np.integer) and 0 <= n0 < rows):
        raise InvalidConfig(f"start: the row must be in [0, {rows - 1}], got {n0!r}", "start", n0)
    if len(prior) != len(Y) or any(
        p.shape[1:] != y.shape[1:] or p.shape[0] <= n0
        for p, y in zip(prior[:-1], Y[:-1], strict=True)
    ):
        raise InvalidConfig("start: the arrays are not those of a run of this arm and task",
                            "start", n0)  # fmt: skip
    for dst, src in zip(Y[:-1], prior[:-1], strict=True):  # the scratch row is not a row
        dst[: n0 + 1] = src[: n0 + 1]
    return int(n0)


def orientation_series(r_nom: FloatArray, r_des: FloatArray, alpha: FloatArray) -> dict[str, Any]:
    """A pose run's orientation series: the rotation vectors, the command, the error angle."""
    from scipy.spatial.transform import Rotation

    err = (Rotation.from_rotvec(r_des) * Rotation.from_rotvec(r_nom).inv()).magnitude()
    return {
        "r_nominal": r_nom,
        "r_desired": r_des,
        "alpha_c": alpha,
        "err_orientation": np.asarray(err, dtype=float),
    }


# --------------------------------------------------------------------------- trajectories
def spatial_trajectory(
    result: SpatialResult,
    rate_hz: float,
    joint_names: Sequence[str] | None = None,
    prismatic: Sequence[bool] = (),
) -> Any:
    """A spatial run as a controller's :class:`flexarm.studies.trajectory.JointTrajectory`.

    The points are the run's own samples at ``rate_hz``, which must divide the run's sample
    rate ``1 / dt`` (1 kHz or 500 Hz from dt = 1 ms): no interpolation.  ``effort`` is the
    feed-forward torque of eq. (10), ``tau = M_qq q'' + M_qf delta'' + h_q - g_q`` (the joints
    carry no stiffness), which holds the flexible arm on the run's motion.
    ``JointTrajectory.save(path)`` writes it as csv, yaml or an mcap bag.

    Args:
        result: the run.
        rate_hz: the controller's rate [Hz].
        joint_names: one per joint (default ``joint1`` ...).
        prismatic: per joint, whether it slides (the arm's ``SpatialArm.prismatic``; empty:
            every joint revolute), so that its columns are labelled m, m/s, m/s^2 and N.

    Returns:
        The :class:`~flexarm.studies.trajectory.JointTrajectory`.

    Raises:
        InvalidConfig: a rate that does not divide ``1 / dt``, or the wrong number of names.
        FlexarmError: the run stopped early (its motion is not one a controller should run).
    """
    from flexarm.studies.trajectory import JointTrajectory

    if result.status != "completed":
        raise FlexarmError(
            f"trajectory: the {result.strategy} run stopped early ({result.status} at t = "
            f"{float(result.time[-1]):.6g} s: {result.reason}); a controller should not be "
            "given its motion"
        )
    nq = result.q.shape[1]
    names = tuple(joint_names) if joint_names is not None else tuple(
        f"joint{i + 1}" for i in range(nq)
    )  # fmt: skip
    if len(names) != nq:
        raise InvalidConfig(
            f"joint_names must have {nq} names, got {len(names)}", "joint_names", list(names)
        )
    k = slice(0, None, trajectory_stride(result.dt, rate_hz))
    return JointTrajectory(
        names,
        result.time[k].copy(),
        result.q[k].copy(),
        result.qd[k].copy(),
        result.qdd[k].copy(),
        result.tau[k].copy(),
        prismatic=tuple(prismatic),
    )

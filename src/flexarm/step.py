"""One evaluation of the resolved dynamics: eqs. (3), (8) and (10), compiled.

At a state ``(t, q, q', phi, phi')``:

1. the commanded end-effector acceleration ``x''_c`` (the task, plus optional feedback on
   the nominal tip) (:func:`command`);
2. the rigid task map: ``J``, ``J^+`` (closed form, absolute floor :data:`J_ATOL`),
   ``N = I - J^+ J`` and the particular joint acceleration ``J^+ (x''_c - J' q')`` (:func:`prepare`);
3. the coupled blocks of eqs. (5)-(8) from the dynamics kernel;
4. the strategy's self-motion eps1 (:mod:`flexarm.strategies.kernels`);
5. ``q'' = J^+ (x''_c - J' q') + N eps1``, eq. (3): **the only place ``N eps1`` is applied**,
   so no strategy can move the nominal end-effector; then ``phi''`` from eq. (8)
   (:func:`finish`).

Joint torques of eq. (10) are derived after the run from the stored states
(:mod:`flexarm.outputs`), with :func:`torques`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit
from flexarm._linalg import null_projector, pinv_2xn, spd_solve
from flexarm.dynamics import dynamics_into
from flexarm.kinematics import forward, jacobian, jacobian_dot_qd
from flexarm.model import ArmModel
from flexarm.strategies.base import StepContext, Strategy
from flexarm.strategies.kernels import eps1_of
from flexarm.tasks import TaskArrays, task_eval

FloatArray = NDArray[np.float64]

#: Absolute singular-value floor for J^+ [m/rad].
J_ATOL = 1e-9


class Work(NamedTuple):
    """Per-run scratch arrays reused by every evaluation (no allocation per step for them)."""

    Ms: FloatArray  # (n, n) system mass matrix of eq. (4)
    h: FloatArray  # (n,) velocity terms
    g: FloatArray  # (n,) gravity forces
    psi: FloatArray  # (n,) [q; phi]
    psid: FloatArray  # (n,) [q'; phi']
    chain: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]


@njit
def make_work(model: ArmModel) -> Work:
    """Allocate the scratch arrays of one run."""
    n = model.n_q + model.n_f
    nl = model.n_links
    return Work(
        np.zeros((n, n)),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        (
            np.zeros((nl + 1, 2)),
            np.zeros((nl + 1, 2, n)),
            np.zeros((nl + 1, n)),
            np.zeros((nl + 1, 2)),
            np.zeros(nl),
            np.zeros(nl),
        ),
    )


@njit
def command(
    model: ArmModel,
    task: TaskArrays,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    kp: float,
    kd: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Desired x, x' and the commanded x'' (with optional feedback on the nominal tip).

    ``[lo, hi]`` is the step being taken: the desired acceleration is read inside it, so that
    a step starting exactly at a jump of a piecewise-constant profile uses the new value.

    Returns:
        ``(x_d, xd_d, xdd_c)``, each (2,) [m, m/s, m/s^2].
    """
    x_d, xd_d, xdd_d = task_eval(task, t)
    if hi > lo:
        eps = 1e-9 * (hi - lo)
        xdd_d = task_eval(task, min(max(t, lo + eps), hi - eps))[2]
    xdd_c = xdd_d.copy()
    if kp != 0.0 or kd != 0.0:
        x = forward(model, q)
        J = jacobian(model, q)
        for r in range(2):
            xd = 0.0
            for j in range(q.shape[0]):
                xd += J[r, j] * qd[j]
            xdd_c[r] += kd * (xd_d[r] - xd) + kp * (x_d[r] - x[r])
    return x_d, xd_d, xdd_c


@njit
def prepare(
    model: ArmModel,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    xdd_c: FloatArray,
    work: Work,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The task map at a state and the coupled dynamics into ``work``.

    Returns:
        ``(J, J_pinv, N, qdd_p)``: (2, n_R), (n_R, 2), (n_R, n_R), and the particular joint
        acceleration J^+ (x''_c - J' q') of eq. (3), (n_R,) [rad/s^2].  The blocks of eqs.
        (5)-(8) are then views of ``work`` (:func:`blocks_of`).
    """
    nq = model.n_q
    nf = model.n_f
    J = jacobian(model, q)
    J_pinv = pinv_2xn(J, J_ATOL)[0]
    N = null_projector(J, J_pinv)
    Jd = jacobian_dot_qd(model, q, qd)
    r0 = xdd_c[0] - Jd[0]
    r1 = xdd_c[1] - Jd[1]
    qdd_p = np.empty(nq)
    for i in range(nq):
        qdd_p[i] = J_pinv[i, 0] * r0 + J_pinv[i, 1] * r1
    for i in range(nq):
        work.psi[i] = q[i]
        work.psid[i] = qd[i]
    for a in range(nf):
        work.psi[nq + a] = d[a]
        work.psid[nq + a] = dd[a]
    dynamics_into(model, work.psi, work.psid, work.Ms, work.h, work.g, work.chain)
    return J, J_pinv, N, qdd_p


@njit
def flex_force(model: ArmModel, work: Work) -> FloatArray:
    """Flexible component of the nonlinear force, f = -h_f + g_f of eq. (6), (n_F,)."""
    h_ = work.h
    g_ = work.g
    nq = model.n_q
    f = np.empty(model.n_f)
    for a in range(model.n_f):
        f[a] = -h_[nq + a] + g_[nq + a]
    return f


@njit
def flexural_acc(
    model: ArmModel, work: Work, f: FloatArray, qdd: FloatArray, d: FloatArray, dd: FloatArray
) -> FloatArray:
    """Eq. (8): M phi'' = f - G q'' - C phi' - K phi with the blocks in ``work``, (n_F,)."""
    Ms_ = work.Ms
    K_ = model.K
    C_ = model.C
    nq = model.n_q
    nf = model.n_f
    rhs = np.empty(nf)
    for a in range(nf):
        acc = f[a]
        for j in range(nq):
            acc -= Ms_[nq + a, j] * qdd[j]
        for b in range(nf):
            acc -= C_[a, b] * dd[b] + K_[a, b] * d[b]
        rhs[a] = acc
    Mf = np.ascontiguousarray(Ms_[nq:, nq:])
    return spd_solve(Mf, rhs)


@njit
def finish(
    model: ArmModel,
    work: Work,
    f: FloatArray,
    qdd_p: FloatArray,
    N: FloatArray,
    eps1: FloatArray,
    d: FloatArray,
    dd: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Eq. (3), ``q'' = J^+ (x''_c - J' q') + N eps1`` (the one place N eps1 is applied), and (8).

    Returns:
        ``(qdd, ddd)``: (n_R,) [rad/s^2] and (n_F,) [m/s^2].
    """
    nq = model.n_q
    qdd = np.empty(nq)
    for i in range(nq):
        acc = qdd_p[i]
        for j in range(nq):
            acc += N[i, j] * eps1[j]
        qdd[i] = acc
    return qdd, flexural_acc(model, work, f, qdd, d, dd)


@njit
def evaluate(
    model: ArmModel,
    task: TaskArrays,
    code: int,
    params: FloatArray,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    qd_base: FloatArray,
    qd_gain: float,
    kp: float,
    kd: float,
    work: Work,
    diag: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The resolved accelerations at a state with a compiled strategy.

    Args:
        model: the arm.
        task: the compiled end-effector task.
        code: the strategy's kernel code (:mod:`flexarm.strategies.kernels`).
        params: the strategy's parameters as an array.
        t: time [s]; ``[lo, hi]`` the step being taken [s] (see :func:`command`).
        q, qd, d, dd: the state [rad, rad/s, m, m/s].
        qd_base, qd_gain: the scheme's velocity map q'_new = qd_base + qd_gain q''
            (NaN gain for continuous schemes: the strategy then uses its own horizon).
        kp, kd: feedback gains on the nominal tip [1/s^2, 1/s].
        work: scratch arrays (:func:`make_work`); holds the blocks of the state afterwards.
        diag: the strategy's diagnostics of this step (written).

    Returns:
        ``(qdd, ddd, xdd_c, f)``: joint and flexural accelerations, the commanded end-effector
        acceleration, and the flexible force f of eq. (6).
    """
    xdd_c = command(model, task, t, lo, hi, q, qd, kp, kd)[2]
    J, J_pinv, N, qdd_p = prepare(model, q, qd, d, dd, xdd_c, work)
    f = flex_force(model, work)
    eps1 = eps1_of(code, params, model, q, qd, d, dd, J, J_pinv, N, qdd_p, work.Ms, f,
                   qd_base, qd_gain, diag)
    qdd, ddd = finish(model, work, f, qdd_p, N, eps1, d, dd)
    return qdd, ddd, xdd_c, f


@njit
def evaluate_prescribed(
    model: ArmModel,
    task: TaskArrays,
    t: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    work: Work,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Prescribed joint motion: q'' from the task and phi'' from eq. (8).

    Returns:
        ``(qdd, ddd, f)``.
    """
    qdd = task_eval(task, t)[2]
    xdd = np.zeros(2)
    prepare(model, q, qd, d, dd, xdd, work)
    f = flex_force(model, work)
    return qdd, flexural_acc(model, work, f, qdd, d, dd), f


@njit
def torques(model: ArmModel, work: Work, qdd: FloatArray, ddd: FloatArray) -> FloatArray:
    """Joint torques of eq. (10): tau = D q'' + U phi'' - tau_R, tau_R = -h_q + g_q (7)."""
    Ms_ = work.Ms
    h_ = work.h
    g_ = work.g
    nq = model.n_q
    nf = model.n_f
    tau = np.empty(nq)
    for i in range(nq):
        acc = h_[i] - g_[i]
        for j in range(nq):
            acc += Ms_[i, j] * qdd[j]
        for a in range(nf):
            acc += Ms_[i, nq + a] * ddd[a]
        tau[i] = acc
    return tau


@njit
def check_state(
    q: FloatArray, qd: FloatArray, d: FloatArray, dd: FloatArray, qd_max: float
) -> tuple[int, int, float]:
    """Divergence check of a new state.

    Returns:
        ``(code, joint, speed)``: code 0 fine, 1 non-finite state, 2 a joint speed beyond
        ``qd_max`` (the 0-based joint and its speed [rad/s]).
    """
    for x in (q, qd, d, dd):
        for v in x:
            if not math.isfinite(v):
                return 1, -1, math.nan
    j = 0
    big = 0.0
    for i in range(qd.shape[0]):
        if abs(qd[i]) > big:
            big = abs(qd[i])
            j = i
    if big > qd_max:
        return 2, j, big
    return 0, -1, 0.0


def step_context(
    model: ArmModel,
    t: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    xdd_cmd: FloatArray,
    qd_base: FloatArray,
    qd_gain: float,
) -> StepContext:
    """Everything a Python strategy may use at one state (the compiled kernels, evaluated).

    Args:
        model: the arm.
        t: time [s].
        q, qd: joint angles [rad] and rates [rad/s], (n_R,).
        d, dd: flexural coordinates [m] and rates [m/s], (n_F,).
        xdd_cmd: commanded end-effector acceleration, (2,) [m/s^2].
        qd_base: the scheme's velocity map offset, (n_R,) [rad/s].
        qd_gain: the scheme's velocity map gain [s] (NaN for continuous schemes).

    Returns:
        The :class:`~flexarm.strategies.StepContext`.
    """
    from flexarm.modal import modes

    f64 = np.float64
    q, qd, d, dd = (np.ascontiguousarray(x, dtype=f64) for x in (q, qd, d, dd))
    work = make_work(model)
    J, J_pinv, N, qdd_p = prepare(model, q, qd, d, dd, np.asarray(xdd_cmd, dtype=f64), work)
    f = flex_force(model, work)
    nq = model.n_q
    Ms = work.Ms
    M = Ms[nq:, nq:].copy()
    G = Ms[nq:, :nq].copy()
    omega, P = modes(M, model.K)
    PtM = P.T @ M
    tau_R = -work.h[:nq] + work.g[:nq]
    return StepContext(
        t, q, qd, d, dd, J, J_pinv, N, qdd_p, Ms[:nq, :nq].copy(), Ms[:nq, nq:].copy(), G, M,
        model.C, model.K, f, tau_R, P, omega, PtM @ d, PtM @ dd, P.T @ G @ N,
        np.asarray(qd_base, dtype=f64), float(qd_gain), model,
    )


class Command(NamedTuple):
    """What one evaluation of the resolved dynamics gives (the Python-level API)."""

    ctx: StepContext
    qdd: FloatArray
    ddd: FloatArray
    tau: FloatArray
    diag: dict[str, float]


def _work_of(ctx: StepContext) -> Work:
    nq = ctx.q.shape[0]
    n = nq + ctx.phi.shape[0]
    Ms = np.block([[ctx.D, ctx.U], [ctx.G, ctx.M]])
    h = np.zeros(n)
    g = np.zeros(n)
    h[:nq] = -ctx.tau_R
    h[nq:] = -ctx.f
    psi = np.concatenate((ctx.q, ctx.phi))
    psid = np.concatenate((ctx.qd, ctx.phid))
    return Work(Ms, h, g, psi, psid, make_work(ctx.model).chain)


def resolve(strategy: Strategy, ctx: StepContext) -> Command:
    """Eqs. (3), (8) and (10) at a step with a strategy's self-motion (through :func:`finish`)."""
    sm = strategy.self_motion(ctx)
    work = _work_of(ctx)
    eps1 = np.ascontiguousarray(sm.eps1, dtype=np.float64)
    qdd, ddd = finish(ctx.model, work, ctx.f, ctx.qdd_p, ctx.N, eps1, ctx.phi, ctx.phid)
    return Command(ctx, qdd, ddd, torques(ctx.model, work, qdd, ddd), dict(sm.diagnostics))

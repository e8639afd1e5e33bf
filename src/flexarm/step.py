"""One evaluation of the resolved dynamics: eqs. (3), (8) and (10), compiled.

At a state ``(t, q, q', phi, phi')``:

1. the commanded end-effector acceleration ``x''_c`` (the task, plus optional feedback on
   the nominal tip) (:func:`command`);
2. the rigid task map: ``J``, ``J^+`` (closed form, absolute floor :data:`J_ATOL`),
   ``N = I - J^+ J`` and the particular joint acceleration ``J^+ (x''_c - J' q')``
   (:func:`prepare`);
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

from flexarm._jit import njit
from flexarm._linalg import (
    Arena,
    arena,
    cho_solve_into,
    cholesky_into,
    copy_into,
    null_projector_into,
    pinv_2xn_into,
    row_dot,
)
from flexarm._types import FloatArray
from flexarm.dynamics import Workspace, dynamics_into, workspace
from flexarm.kinematics import forward, jacobian, jacobian_and_jdot_into
from flexarm.model import ArmModel
from flexarm.strategies.base import StepArrays, StepContext, Strategy
from flexarm.strategies.kernels import eps1_of, null_damping_into
from flexarm.tasks.compiled import TaskArrays, task_acc_into, task_eval

#: Absolute singular-value floor for J^+ [m/rad].
J_ATOL = 1e-9

#: The strategies' scratch arena holds this many times (n + 2)^2 floats, n = n_R + n_F (the
#: paper's strategies use about 20 (n_R + n_F)^2; a larger arm falls back to allocation).
ARENA_PER_SIZE = 32


class Law(NamedTuple):
    """What an evaluation (:func:`evaluate`) takes from its run: the same at every step.

    Attributes:
        model: the arm's arrays.
        task: the compiled task's arrays.
        prescribed: True for a prescribed joint motion: q'' is the task's, only the flexural
            equations (8) are solved, and the strategy is not called.
        code: the strategy's kernel code (:mod:`flexarm.strategies.kernels`; -1: none, a
            Python strategy or a prescribed motion).
        params: the strategy's parameters as its kernel reads them
            (:meth:`~flexarm.strategies.Strategy.packed_params`).
        kp: feedback gain on the nominal tip position [1/s^2].
        kd: feedback gain on the nominal tip velocity [1/s].
    """

    model: ArmModel
    task: TaskArrays
    prescribed: bool
    code: int
    params: FloatArray
    kp: float
    kd: float


class Work(NamedTuple):
    """Per-run scratch arrays reused by every evaluation: the hot path allocates nothing.

    Attributes (n = n_R + n_F):
        Ms, h, g: system mass matrix (n, n), velocity terms and gravity forces (n,) of (4).
        psi, psid: [q; phi] and [q'; phi'], (n,).
        ws: the dynamics kernel's workspace (:func:`flexarm.dynamics.workspace`).
        J, Jp, N: J (2, n_R), J^+ (n_R, 2), N = I - J^+ J (n_R, n_R).
        jd, xdd: J' q' and the commanded x'', (2,).
        qddp: J^+ (x''_c - J' q'), (n_R,).
        f: flexible force of eq. (6), (n_F,).
        eps1, qdd: the self-motion and the joint accelerations of eq. (3), (n_R,).
        ddd: the flexural accelerations of eq. (8), (n_F,).
        Mf, Lc, rhs: flexural mass block, its Cholesky factor (n_F, n_F), a right-hand side.
        d1, dd1, q1, qd1: the state at the end of a step.
        ar: the strategies' scratch arena (:func:`flexarm._linalg.take`).
    """

    Ms: FloatArray
    h: FloatArray
    g: FloatArray
    psi: FloatArray
    psid: FloatArray
    ws: Workspace
    J: FloatArray
    Jp: FloatArray
    N: FloatArray
    jd: FloatArray
    xdd: FloatArray
    qddp: FloatArray
    f: FloatArray
    eps1: FloatArray
    qdd: FloatArray
    ddd: FloatArray
    Mf: FloatArray
    Lc: FloatArray
    rhs: FloatArray
    d1: FloatArray
    dd1: FloatArray
    q1: FloatArray
    qd1: FloatArray
    ar: Arena


@njit
def make_work(model: ArmModel) -> Work:
    """Allocate the scratch arrays of one run."""
    nq = model.n_q
    nf = model.n_f
    n = nq + nf
    return Work(
        np.zeros((n, n)),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        np.zeros(n),
        workspace(model),
        np.zeros((2, nq)),
        np.zeros((nq, 2)),
        np.zeros((nq, nq)),
        np.zeros(2),
        np.zeros(2),
        np.zeros(nq),
        np.zeros(nf),
        np.zeros(nq),
        np.zeros(nq),
        np.zeros(nf),
        np.zeros((nf, nf)),
        np.zeros((nf, nf)),
        np.zeros(nf),
        np.zeros(nf),
        np.zeros(nf),
        np.zeros(nq),
        np.zeros(nq),
        arena(ARENA_PER_SIZE * (n + 2) * (n + 2)),
    )


@njit(inline="always")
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
    out: FloatArray,
) -> None:
    """The commanded end-effector acceleration x''_c into ``out``, (2,) [m/s^2].

    The task's desired acceleration, read inside the step being taken ``[lo, hi]`` (so that
    a step starting exactly at a jump of a piecewise-constant profile uses the new value),
    plus optional feedback on the nominal tip, ``kd (x'_d - J q') + kp (x_d - xi(q))``.
    """
    tt = t
    if hi > lo:
        eps = 1e-9 * (hi - lo)
        tt = min(max(t, lo + eps), hi - eps)
    task_acc_into(task, tt, out)
    if kp != 0.0 or kd != 0.0:
        x_d, xd_d, _ = task_eval(task, t)
        x = forward(model, q)
        J = jacobian(model, q)
        for r in range(2):
            out[r] += kd * (xd_d[r] - row_dot(J, r, qd)) + kp * (x_d[r] - x[r])


@njit(inline="always")
def prepare(
    model: ArmModel, q: FloatArray, qd: FloatArray, d: FloatArray, dd: FloatArray, work: Work
) -> None:
    """The task map and the coupled dynamics at a state, into ``work``.

    Fills J, J^+ (closed form, floor :data:`J_ATOL`), N = I - J^+ J, the particular joint
    acceleration J^+ (x''_c - J' q') of eq. (3) from ``work.xdd``, the blocks of eqs.
    (4)-(8) (``work.Ms``, ``h``, ``g``) and f of eq. (6) (:func:`blocks_into`).
    """
    nq = model.n_q
    J = work.J
    Jp = work.Jp
    jd = work.jd
    xdd = work.xdd
    qddp = work.qddp
    jacobian_and_jdot_into(model, q, qd, J, jd)
    pinv_2xn_into(J, J_ATOL, Jp)
    null_projector_into(J, Jp, work.N)
    r0 = xdd[0] - jd[0]
    r1 = xdd[1] - jd[1]
    for i in range(nq):
        qddp[i] = Jp[i, 0] * r0 + Jp[i, 1] * r1
    blocks_into(model, q, qd, d, dd, work)


@njit(inline="always")
def blocks_into(
    model: ArmModel, q: FloatArray, qd: FloatArray, d: FloatArray, dd: FloatArray, work: Work
) -> None:
    """The blocks of eqs. (4)-(8) at a state into ``work`` (``Ms``, ``h``, ``g``, ``f``).

    The part of :func:`prepare` that does not need the task map (the torques of eq. (10)
    after a run, :func:`flexarm.outputs.torques_at`).
    """
    nq = model.n_q
    nf = model.n_f
    psi = work.psi
    psid = work.psid
    h = work.h
    g = work.g
    f = work.f
    for i in range(nq):
        psi[i] = q[i]
        psid[i] = qd[i]
    for a in range(nf):
        psi[nq + a] = d[a]
        psid[nq + a] = dd[a]
    dynamics_into(model, psi, psid, work.Ms, h, g, work.ws)
    for a in range(nf):
        f[a] = -h[nq + a] + g[nq + a]


@njit(inline="always")
def flexural_acc(
    model: ArmModel, work: Work, qdd: FloatArray, d: FloatArray, dd: FloatArray, out: FloatArray
) -> None:
    """Eq. (8): M phi'' = f - G q'' - C phi' - K phi with the blocks in ``work``, into ``out``."""
    C_ = model.C
    K_ = model.K
    Ms = work.Ms
    f = work.f
    Mf = work.Mf
    rhs = work.rhs
    nq = model.n_q
    nf = model.n_f
    for a in range(nf):
        acc = f[a]
        for j in range(nq):
            acc -= Ms[nq + a, j] * qdd[j]
        for b in range(nf):
            acc -= C_[a, b] * dd[b] + K_[a, b] * d[b]
            Mf[a, b] = Ms[nq + a, nq + b]
        rhs[a] = acc
    cholesky_into(Mf, work.Lc)
    cho_solve_into(work.Lc, rhs, out)


@njit(inline="always")
def finish(model: ArmModel, work: Work, d: FloatArray, dd: FloatArray) -> None:
    """Eq. (3), ``q'' = J^+ (x''_c - J' q') + N eps1`` (the one place N eps1 is applied), and (8).

    Reads ``work.qddp``, ``work.N`` and ``work.eps1``; writes ``work.qdd`` and ``work.ddd``.
    """
    nq = model.n_q
    N = work.N
    eps1 = work.eps1
    qddp = work.qddp
    qdd = work.qdd
    for i in range(nq):
        acc = qddp[i]
        for j in range(nq):
            acc += N[i, j] * eps1[j]
        qdd[i] = acc
    flexural_acc(model, work, qdd, d, dd, work.ddd)


@njit(inline="always")
def evaluate(
    law: Law,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    qd_base: FloatArray,
    qd_gain: float,
    work: Work,
    diag: FloatArray,
) -> None:
    """The resolved accelerations at a state with a compiled strategy, into ``work``.

    One call of :func:`prepare` for both kinds of task, so that a loop holds one inlined copy
    of the dynamics kernel (its compile time is most of the build's).

    Args:
        law: the run's model, task, strategy and feedback gains (:class:`Law`; a prescribed
            motion's q'' is the task's, read at ``t``).
        t: time [s].
        lo: start of the step being taken [s] (see :func:`command`).
        hi: its end [s].
        q: joint angles, (n_R,) [rad].
        qd: joint rates, (n_R,) [rad/s].
        d: flexural coordinates, (n_F,) [m].
        dd: flexural rates, (n_F,) [m/s].
        qd_base: the scheme's velocity map q'_new = qd_base + qd_gain q'', (n_R,) [rad/s].
        qd_gain: its gain [s] (NaN for continuous schemes: the strategy then uses its own
            horizon).
        work: scratch arrays (:func:`make_work`); afterwards ``work.qdd``, ``work.ddd``,
            ``work.xdd`` (x''_c; zero for a prescribed motion) and the blocks of the state.
        diag: the strategy's diagnostics of this step (written; untouched when prescribed).
    """
    model = law.model
    task = law.task
    prescribed = law.prescribed
    if prescribed:
        task_acc_into(task, t, work.qdd)
        work.xdd[:] = 0.0
    else:
        command(model, task, t, lo, hi, q, qd, law.kp, law.kd, work.xdd)
    prepare(model, q, qd, d, dd, work)
    if prescribed:
        flexural_acc(model, work, work.qdd, d, dd, work.ddd)
    else:
        st = StepArrays(
            t,
            q,
            qd,
            d,
            dd,
            work.J,
            work.Jp,
            work.N,
            work.qddp,
            work.Ms,
            work.f,
            qd_base,
            qd_gain,
            work.ws[1],
        )
        eps1_of(law.code, law.params, model, st, diag, work.eps1, work.ar)
        finish(model, work, d, dd)


@njit(inline="always")
def torques_into(
    model: ArmModel, work: Work, qdd: FloatArray, ddd: FloatArray, out: FloatArray
) -> None:
    """Joint torques of eq. (10) into ``out``: tau = D q'' + U phi'' - tau_R, tau_R = -h_q + g_q."""
    joint_torques_into(work.Ms, work.h, work.g, model.n_q, model.n_f, qdd, ddd, out)


@njit(inline="always")
def joint_torques_into(
    Ms: FloatArray, h: FloatArray, g: FloatArray, nq: int, nf: int, qdd: FloatArray,
    ddd: FloatArray, out: FloatArray,
) -> None:  # fmt: skip
    """Eq. (10) from the terms of eq. (4): ``tau = M_qq q'' + M_qf delta'' + h_q - g_q``."""
    for i in range(nq):
        acc = h[i] - g[i]
        for j in range(nq):
            acc += Ms[i, j] * qdd[j]
        for a in range(nf):
            acc += Ms[i, nq + a] * ddd[a]
        out[i] = acc


@njit
def torques(model: ArmModel, work: Work, qdd: FloatArray, ddd: FloatArray) -> FloatArray:
    """Joint torques of eq. (10) (:func:`torques_into`), a new (n_R,) array [N m]."""
    tau = np.empty(model.n_q)
    torques_into(model, work, qdd, ddd, tau)
    return tau


@njit(inline="always")
def check_state(
    q: FloatArray, qd: FloatArray, d: FloatArray, dd: FloatArray, qd_max: float
) -> tuple[int, int, float]:
    """Divergence check of a new state.

    Returns:
        ``(code, joint, speed)``: code 0 fine, 1 non-finite state, 2 a joint speed beyond
        ``qd_max`` (the 0-based joint and its speed [rad/s]).
    """
    ok = True
    for i in range(q.shape[0]):
        ok = ok and math.isfinite(q[i]) and math.isfinite(qd[i])
    for a in range(d.shape[0]):
        ok = ok and math.isfinite(d[a]) and math.isfinite(dd[a])
    if not ok:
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


@njit(inline="always")
def accept_state(
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    qd_max: float,
    q_row: FloatArray,
    qd_row: FloatArray,
    d_row: FloatArray,
    dd_row: FloatArray,
) -> tuple[int, int, float]:
    """:func:`check_state` of a step's new state, copied into the next rows if it passes.

    Returns:
        :func:`check_state`'s ``(code, joint, speed)``; the rows are written only for code 0.
    """
    stop, joint, speed = check_state(q, qd, d, dd, qd_max)
    if stop == 0:
        copy_into(q_row, q)
        copy_into(qd_row, qd)
        copy_into(d_row, d)
        copy_into(dd_row, dd)
    return stop, joint, speed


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
    motion_end: float = math.inf,
) -> StepContext:
    """Everything a Python strategy may use at one state (the compiled kernels, evaluated).

    Args:
        model: the arm.
        t: time [s].
        q: joint angles, (n_R,) [rad].
        qd: joint rates, (n_R,) [rad/s].
        d: flexural coordinates, (n_F,) [m].
        dd: flexural rates, (n_F,) [m/s].
        xdd_cmd: commanded end-effector acceleration, (2,) [m/s^2].
        qd_base: the scheme's velocity map offset, (n_R,) [rad/s].
        qd_gain: the scheme's velocity map gain [s] (NaN for continuous schemes).
        motion_end: when the task's commanded motion ends [s] (inf: not known).

    Returns:
        The :class:`~flexarm.strategies.StepContext`.
    """
    f64 = np.float64
    q, qd, d, dd = (np.ascontiguousarray(x, dtype=f64) for x in (q, qd, d, dd))
    work = make_work(model)
    work.xdd[:] = np.asarray(xdd_cmd, dtype=f64)
    prepare(model, q, qd, d, dd, work)
    nq = model.n_q
    tau_R = -work.h[:nq] + work.g[:nq]
    return context_from(model, t, q, qd, d, dd, work.J, work.Jp, work.N, work.qddp, work.Ms,
                        work.f, tau_R, np.asarray(qd_base, dtype=f64), float(qd_gain),
                        float(motion_end))  # fmt: skip


def context_from(
    model: ArmModel,
    t: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    J: FloatArray,
    J_pinv: FloatArray,
    N: FloatArray,
    qdd_p: FloatArray,
    Ms: FloatArray,
    f: FloatArray,
    tau_R: FloatArray,
    qd_base: FloatArray,
    qd_gain: float,
    motion_end: float,
    Apv: FloatArray | None = None,
) -> StepContext:
    """The :class:`~flexarm.strategies.StepContext` of an evaluated step (copies of its arrays).

    From the step's J, J^+, N, ``qdd_p``, the system mass matrix ``Ms`` of eq. (4) and ``f``:
    the blocks of eqs. (5)-(8), the modes of the flexural block with ``model.K``
    (:func:`flexarm.modal.modes`), ``A = P^T G N`` of eq. (21) and the modal coordinates of
    eq. (11).  :func:`step_context` (the planar arm) and the spatial runs' Python strategies
    (:mod:`flexarm.spatial.run`) build theirs here.
    """
    from flexarm._linalg import no_arena
    from flexarm.modal import modal_coordinates_a, modes, task_matrix_a

    nq = q.shape[0]
    M = Ms[nq:, nq:].copy()
    G = Ms[nq:, :nq].copy()
    omega, P = modes(M, model.K)
    ar = no_arena()
    _, A = task_matrix_a(P, Ms, N, ar)
    return StepContext(
        t,
        q,
        qd,
        d,
        dd,
        J.copy(),
        J_pinv.copy(),
        N.copy(),
        qdd_p.copy(),
        Ms[:nq, :nq].copy(),
        Ms[:nq, nq:].copy(),
        G,
        M,
        model.C,
        model.K,
        f.copy(),
        tau_R,
        P,
        omega,
        modal_coordinates_a(M, P, d, ar),
        modal_coordinates_a(M, P, dd, ar),
        A,
        qd_base,
        qd_gain,
        model,
        motion_end,
        Apv,
    )


def python_eps1(strategy: Strategy, ctx: StepContext) -> tuple[FloatArray, dict[str, float]]:
    """A strategy's eps1 at a step with its null-space damping applied, and its diagnostics.

    :func:`~flexarm.strategies.kernels.null_damping_into`, as the compiled loop applies it
    (:meth:`Strategy.self_motion` leaves it out).
    """
    sm = strategy.self_motion(ctx)
    eps1 = np.array(sm.eps1, dtype=np.float64)
    null_damping_into(eps1, ctx.qd, float(strategy.null_damping))
    return eps1, dict(sm.diagnostics)


def evaluate_python(
    strategy: Strategy,
    law: Law,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    qd_base: FloatArray,
    qd_gain: float,
    work: Work,
    diag: FloatArray,
    motion_end: float = math.inf,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`evaluate` with a Python strategy (the Python-driven loops of the schemes).

    ``law.code`` and ``law.params`` are not read: ``strategy`` gives the self-motion.

    Returns:
        Copies of ``(qdd, ddd, xdd_c)``; ``diag`` holds the strategy's diagnostics.
    """
    model = law.model
    xdd_c = np.zeros(2)
    command(model, law.task, t, lo, hi, q, qd, law.kp, law.kd, xdd_c)
    ctx = step_context(model, t, q, qd, d, dd, xdd_c, qd_base, qd_gain, motion_end)
    eps1, diagnostics = python_eps1(strategy, ctx)
    for k, dg in enumerate(strategy.diagnostics):
        diag[k] = float(diagnostics.get(dg.name, math.nan))
    work.xdd[:] = xdd_c
    prepare(model, q, qd, d, dd, work)
    work.eps1[:] = eps1
    finish(model, work, d, dd)
    return work.qdd.copy(), work.ddd.copy(), xdd_c


class Command(NamedTuple):
    """What one evaluation of the resolved dynamics gives (the Python-level API)."""

    ctx: StepContext
    qdd: FloatArray
    ddd: FloatArray
    tau: FloatArray
    diag: dict[str, float]


def _work_of(ctx: StepContext) -> Work:
    """A :class:`Work` holding a step context's blocks (for :func:`finish`)."""
    nq = ctx.q.shape[0]
    work = make_work(ctx.model)
    work.Ms[:] = ctx.mass_matrix()
    work.h[:nq] = -ctx.tau_R
    work.h[nq:] = -ctx.f
    work.g[:] = 0.0
    work.f[:] = ctx.f
    work.N[:] = ctx.N
    work.qddp[:] = ctx.qdd_p
    return work


def resolve(strategy: Strategy, ctx: StepContext) -> Command:
    """Eqs. (3), (8) and (10) at a step with a strategy's self-motion (through :func:`finish`)."""
    eps1, diagnostics = python_eps1(strategy, ctx)
    work = _work_of(ctx)
    work.eps1[:] = eps1
    finish(ctx.model, work, ctx.phi, ctx.phid)
    qdd, ddd = work.qdd.copy(), work.ddd.copy()
    return Command(ctx, qdd, ddd, torques(ctx.model, work, qdd, ddd), diagnostics)

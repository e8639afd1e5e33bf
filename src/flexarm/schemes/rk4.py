"""Classical Runge-Kutta over the coupled state (q, q', phi, phi') of eqs. (3) + (8), compiled.

The first stage of a step is the evaluation that is recorded for the step's start (it is
evaluated once, not twice).  The desired acceleration is read inside the step being taken.
Continuous schemes have no velocity map of their own: strategies get ``qd_base = q'`` and a NaN
gain, and use their own velocity horizon.
"""

from __future__ import annotations

import math

import numpy as np

from flexarm._jit import borrow, keep_alive, njit
from flexarm._linalg import copy_into
from flexarm._types import FloatArray
from flexarm.schemes.base import Outcome, RunInputs, States
from flexarm.step import Law, Work, accept_state, check_state, evaluate, evaluate_python, make_work
from flexarm.strategies.base import Strategy


@njit(inline="always")
def rk4_sum(
    y: FloatArray, k1: FloatArray, k2: FloatArray, k3: FloatArray, k4: FloatArray, dt: float
) -> FloatArray:
    """The classical Runge-Kutta update ``y + dt / 6 (k1 + 2 k2 + 2 k3 + k4)``: THE RK4 formula."""
    out = np.empty_like(y)
    rk4_sum_into(y, k1, k2, k3, k4, dt, out)
    return out


@njit(inline="always")
def rk4_sum_into(
    y: FloatArray,
    k1: FloatArray,
    k2: FloatArray,
    k3: FloatArray,
    k4: FloatArray,
    dt: float,
    out: FloatArray,
) -> None:
    """:func:`rk4_sum` into ``out`` (its formula, element by element)."""
    h = dt / 6.0
    for i in range(y.shape[0]):
        out[i] = y[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit
def stage_into(
    law: Law,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    work: Work,
    diag: FloatArray,
) -> None:
    """One right-hand-side evaluation at a state, into ``work.qdd``, ``work.ddd``, ``work.xdd``.

    Compiled once and called by every stage of :func:`loop` (not inlined: one copy of the
    dynamics in the loop's build).
    """
    evaluate(law, t, lo, hi, q, qd, d, dd, qd, math.nan, work, diag)


@njit
def stage(
    law: Law,
    t: float,
    lo: float,
    hi: float,
    q: FloatArray,
    qd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    work: Work,
    diag: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """:func:`stage_into` as copies of ``(qdd, ddd, xdd_c)`` (Python's call: ``adaptive``)."""
    stage_into(law, t, lo, hi, q, qd, d, dd, work, diag)
    return work.qdd.copy(), work.ddd.copy(), work.xdd.copy()


#: What every stage of a run shares: ``(law, work, diag)`` (the arguments of :func:`stage`
#: that do not change from stage to stage).
StageRun = tuple[Law, Work, FloatArray]
#: A state or its slopes: ``(q, q', phi, phi')`` or ``(q', q'', phi', phi'')``.
Quad = tuple[FloatArray, FloatArray, FloatArray, FloatArray]


@njit(inline="always")
def shifted_into(y: FloatArray, h: float, k: FloatArray, out: FloatArray) -> None:
    """``out = y + h k``, element by element (a stage's state from the step's start)."""
    for i in range(y.shape[0]):
        out[i] = y[i] + h * k[i]


@njit(inline="always")
def substage(
    run: StageRun,
    t: float,
    lo: float,
    hi: float,
    y: Quad,
    h: float,
    k: Quad,
    ys: Quad,
    a: FloatArray,
    b: FloatArray,
) -> None:
    """A later RK4 stage: the state ``ys = y + h k`` and its accelerations at ``t + h``.

    Into the caller's arrays: ``ys`` the stage's ``(q, q', phi, phi')`` (so its rates are
    ``ys[1]``, ``ys[3]``), ``a`` and ``b`` its ``q''`` and ``phi''`` (:func:`stage_into`).
    """
    law, work, dg = run
    shifted_into(y[0], h, k[0], ys[0])
    shifted_into(y[1], h, k[1], ys[1])
    shifted_into(y[2], h, k[2], ys[2])
    shifted_into(y[3], h, k[3], ys[3])
    stage_into(law, t + h, lo, hi, ys[0], ys[1], ys[2], ys[3], work, dg)
    copy_into(a, work.qdd)
    copy_into(b, work.ddd)


@njit
def loop(inputs: RunInputs, states: States, n0: int, n1: int) -> tuple[int, int, int, float]:
    """Rows ``n0 .. n1 - 1`` of an RK4 run (same contract as :func:`flexarm.schemes.paper.loop`).

    Every stage writes into arrays allocated once per call (a step allocates nothing).
    """
    dt = inputs.dt
    n_steps = inputs.n_steps
    qd_max = inputs.qd_max
    owner = make_work(inputs.law.model)
    nq = inputs.law.model.n_q
    nf = inputs.law.model.n_f
    scratch_owner = np.zeros(states.DIAG.shape[1])
    # the stages' states (2-4), their accelerations (1-4) and the new state
    stages_owner = (
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
    )
    acc_owner = (np.zeros(nf), np.zeros(nq), np.zeros(nf), np.zeros(nq), np.zeros(nf))
    new_owner = (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf))
    # borrowed views: no reference counting in the loop (the owners live until the return)
    work, law, scratch = borrow((owner, inputs.law, scratch_owner))
    y2, y3, y4 = borrow(stages_owner)
    b1, a2, b2, a3, b3 = borrow(acc_owner)
    q1, qd1, d1, dd1 = borrow(new_owner)
    a4 = work.qdd  # the last stage's accelerations are read where its evaluation left them
    b4 = work.ddd
    time, Q, QD, QDD, D, DD, XDD, DIAG = borrow(states)
    run = (law, work, scratch)
    h2 = 0.5 * dt
    result = (0, n1, -1, 0.0)
    for n in range(n0, n1):
        t = time[n]
        lo = t
        hi = t + dt
        q = Q[n]
        qd = QD[n]
        d = D[n]
        dd = DD[n]
        stage_into(law, t, lo, hi, q, qd, d, dd, work, DIAG[n])
        a1 = QDD[n]
        copy_into(a1, work.qdd)
        copy_into(b1, work.ddd)
        copy_into(XDD[n], work.xdd)
        if n == n_steps:
            result = (0, n + 1, -1, 0.0)
            break
        y = (q, qd, d, dd)
        substage(run, t, lo, hi, y, h2, (qd, a1, dd, b1), y2, a2, b2)
        substage(run, t, lo, hi, y, h2, (y2[1], a2, y2[3], b2), y3, a3, b3)
        stage4 = (y3[1], a3, y3[3], b3)
        shifted_into(q, dt, stage4[0], y4[0])
        shifted_into(qd, dt, stage4[1], y4[1])
        shifted_into(d, dt, stage4[2], y4[2])
        shifted_into(dd, dt, stage4[3], y4[3])
        stage_into(law, t + dt, lo, hi, y4[0], y4[1], y4[2], y4[3], work, scratch)
        rk4_sum_into(q, qd, y2[1], y3[1], y4[1], dt, q1)
        rk4_sum_into(qd, a1, a2, a3, a4, dt, qd1)
        rk4_sum_into(d, dd, y2[3], y3[3], y4[3], dt, d1)
        rk4_sum_into(dd, b1, b2, b3, b4, dt, dd1)
        stop, joint, speed = accept_state(
            q1, qd1, d1, dd1, qd_max, Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1]
        )
        if stop != 0:
            result = (stop, n + 1, joint, speed)
            break
    keep_alive(owner, inputs, scratch_owner, stages_owner, acc_owner, new_owner)
    return result


def python_loop(strategy: Strategy, inputs: RunInputs, states: States, n0: int, n1: int) -> Outcome:
    """Rows ``n0 .. n1 - 1`` of an RK4 run with a Python strategy, driven from Python.

    The stages are :func:`flexarm.step.evaluate_python`, the compiled evaluation with the
    strategy's ``self_motion``; the first stage is the row's record, as in :func:`loop`.
    """
    law = inputs.law
    dt = inputs.dt
    time, Q, QD, QDD, D, DD, XDD, DIAG = states
    work = make_work(law.model)
    scratch = np.zeros(DIAG.shape[1])
    nan = math.nan
    for n in range(n0, n1):
        t = float(time[n])
        xdd_rec = np.zeros(2)

        def rhs(
            tt: float, y: tuple[FloatArray, ...], dg: FloatArray, rec: FloatArray, lo: float = t
        ) -> tuple[FloatArray, ...]:
            a, b, xc = evaluate_python(
                strategy, law, tt, lo, lo + dt, y[0], y[1], y[2], y[3], y[1], nan, work, dg,
                inputs.motion_end,
            )  # fmt: skip
            rec[:] = xc
            return y[1], a, y[3], b

        y0 = (Q[n], QD[n], D[n], DD[n])
        k1 = rhs(t, y0, DIAG[n], xdd_rec)
        QDD[n] = k1[1]
        XDD[n] = xdd_rec
        if n == inputs.n_steps:
            return Outcome(0, n + 1)
        h2 = 0.5 * dt
        k2 = rhs(t + h2, tuple(a + h2 * b for a, b in zip(y0, k1, strict=True)), scratch, xdd_rec)
        k3 = rhs(t + h2, tuple(a + h2 * b for a, b in zip(y0, k2, strict=True)), scratch, xdd_rec)
        k4 = rhs(t + dt, tuple(a + dt * b for a, b in zip(y0, k3, strict=True)), scratch, xdd_rec)
        q1, qd1, d1, dd1 = (rk4_sum(*ks, dt) for ks in zip(y0, k1, k2, k3, k4, strict=True))
        stop, joint, speed = check_state(q1, qd1, d1, dd1, inputs.qd_max)
        if stop != 0:
            return Outcome(stop, n + 1, joint, speed)
        Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1] = q1, qd1, d1, dd1
    return Outcome(0, n1)


#: The kernels Python calls (the ahead-of-time compiler exports them).
ENTRIES = (loop,)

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
    """One right-hand-side evaluation: copies of ``(qdd, ddd, xdd_c)`` at a state.

    What Python calls (the ``adaptive`` scheme); :func:`loop` evaluates its stages inline.
    """
    evaluate(law, t, lo, hi, q, qd, d, dd, qd, math.nan, work, diag)
    return work.qdd.copy(), work.ddd.copy(), work.xdd.copy()


@njit(inline="always")
def shifted_into(y: FloatArray, h: float, k: FloatArray, out: FloatArray) -> None:
    """``out = y + h k``, element by element (a stage's state from the step's start)."""
    for i in range(y.shape[0]):
        out[i] = y[i] + h * k[i]


@njit
def loop(inputs: RunInputs, states: States, n0: int, n1: int) -> tuple[int, int, int, float]:
    """Rows ``n0 .. n1 - 1`` of an RK4 run (same contract as :func:`flexarm.schemes.paper.loop`).

    The four stages of a step go through one inlined evaluation (one copy of the dynamics in
    the loop's build, no call per stage), each stage's state and accelerations in arrays made
    once per call (a step allocates nothing).  Stage 1 is row n's record; stage s > 1 is
    evaluated at ``y + h k_{s-1}`` (h = dt / 2, dt / 2, dt).
    """
    dt = inputs.dt
    n_steps = inputs.n_steps
    qd_max = inputs.qd_max
    owner = make_work(inputs.law.model)
    nq = inputs.law.model.n_q
    nf = inputs.law.model.n_f
    scratch_owner = np.zeros(states.DIAG.shape[1])
    # the states of stages 2-4, the joint and flexural accelerations of stages 1-4, the new state
    ys_owner = (
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
        (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf)),
    )
    aq_owner = (np.zeros(nq), np.zeros(nq), np.zeros(nq), np.zeros(nq))
    ad_owner = (np.zeros(nf), np.zeros(nf), np.zeros(nf), np.zeros(nf))
    new_owner = (np.zeros(nq), np.zeros(nq), np.zeros(nf), np.zeros(nf))
    # borrowed views: no reference counting in the loop (the owners live until the return)
    work, law, scratch = borrow((owner, inputs.law, scratch_owner))
    ys, aq, ad = borrow((ys_owner, aq_owner, ad_owner))
    q1, qd1, d1, dd1 = borrow(new_owner)
    time, Q, QD, QDD, D, DD, XDD, DIAG = borrow(states)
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
        last = False
        for s in range(4):
            if s == 0:
                sq, sqd, sd, sdd = q, qd, d, dd
                ts = t
                dg = DIAG[n]
            else:
                h = dt if s == 3 else h2
                # k_{s-1}: the previous stage's rates and accelerations
                vq, vd = (qd, dd) if s == 1 else (ys[s - 2][1], ys[s - 2][3])
                sq, sqd, sd, sdd = ys[s - 1]
                shifted_into(q, h, vq, sq)
                shifted_into(qd, h, aq[s - 1], sqd)
                shifted_into(d, h, vd, sd)
                shifted_into(dd, h, ad[s - 1], sdd)
                ts = t + h
                dg = scratch
            evaluate(law, ts, lo, hi, sq, sqd, sd, sdd, sqd, math.nan, work, dg)
            copy_into(aq[s], work.qdd)
            copy_into(ad[s], work.ddd)
            if s == 0:
                copy_into(QDD[n], work.qdd)
                copy_into(XDD[n], work.xdd)
                if n == n_steps:
                    last = True
                    break
        if last:
            result = (0, n + 1, -1, 0.0)
            break
        rk4_sum_into(q, qd, ys[0][1], ys[1][1], ys[2][1], dt, q1)
        rk4_sum_into(qd, aq[0], aq[1], aq[2], aq[3], dt, qd1)
        rk4_sum_into(d, dd, ys[0][3], ys[1][3], ys[2][3], dt, d1)
        rk4_sum_into(dd, ad[0], ad[1], ad[2], ad[3], dt, dd1)
        stop, joint, speed = accept_state(
            q1, qd1, d1, dd1, qd_max, Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1]
        )
        if stop != 0:
            result = (stop, n + 1, joint, speed)
            break
    keep_alive(owner, inputs, scratch_owner, ys_owner, aq_owner, ad_owner, new_owner)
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

"""The Python-driven loop, for strategies without a compiled kernel.

A strategy whose ``self_motion`` is Python (for instance one that calls a QP solver each step)
cannot run inside a compiled loop.  This loop drives the same compiled pieces from Python:
:func:`flexarm.step.prepare`, the strategy, :func:`flexarm.step.finish`, and the schemes' own
compiled updates (:func:`flexarm.schemes.paper.joint_update`, :func:`~flexarm.schemes.paper.newmark`
and the RK4 stages), so no equation has a second copy.  It is about 100x slower per step than
the compiled loop.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flexarm.model import ArmModel
from flexarm.schemes.base import Outcome
from flexarm.schemes.paper import joint_update, newmark
from flexarm.step import (
    Work,
    check_state,
    command,
    finish,
    make_work,
    prepare,
    step_context,
)
from flexarm.strategies.base import Strategy
from flexarm.tasks import TaskArrays

FloatArray = NDArray[np.float64]


def evaluate_py(
    strategy: Strategy,
    model: ArmModel,
    task: TaskArrays,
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
    motion_end: float = math.inf,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`flexarm.step.evaluate` with a Python strategy; the same return values."""
    xdd_c = np.zeros(2)
    command(model, task, t, lo, hi, q, qd, kp, kd, xdd_c)
    ctx = step_context(model, t, q, qd, d, dd, xdd_c, qd_base, qd_gain, motion_end)
    sm = strategy.self_motion(ctx)
    for k, dg in enumerate(strategy.diagnostics):
        diag[k] = float(sm.diagnostics.get(dg.name, math.nan))
    work.xdd[:] = xdd_c
    prepare(model, q, qd, d, dd, work)
    work.eps1[:] = np.asarray(sm.eps1, dtype=np.float64)
    if strategy.null_damping > 0:  # as eps1_of does for the compiled strategies
        work.eps1[:] -= qd / strategy.null_damping
    finish(model, work, d, dd)
    return work.qdd.copy(), work.ddd.copy(), xdd_c, work.f


def run(
    scheme: str,
    strategy: Strategy,
    model: ArmModel,
    task: TaskArrays,
    dt: float,
    n_steps: int,
    qd_max: float,
    kp: float,
    kd: float,
    q_prev0: FloatArray,
    time: FloatArray,
    Q: FloatArray,
    QD: FloatArray,
    QDD: FloatArray,
    D: FloatArray,
    DD: FloatArray,
    XDD: FloatArray,
    DIAG: FloatArray,
    *,
    motion_end: float = math.inf,
) -> Outcome:
    """Rows 0 .. n_steps of a run with a Python strategy under ``paper`` or ``rk4``.

    ``motion_end`` [s] is the task's: every step's
    :attr:`~flexarm.strategies.StepContext.motion_end`.
    """
    work = make_work(model)
    scratch = np.zeros(DIAG.shape[1])
    nan = math.nan
    for n in range(n_steps + 1):
        t = float(time[n])
        q, qd, d, dd = Q[n], QD[n], D[n], DD[n]
        if scheme == "paper":
            q_prev = Q[n - 1] if n > 0 else q_prev0
            qdd, ddd, xdd_c, f = evaluate_py(
                strategy,
                model,
                task,
                t,
                t,
                t + dt,
                q,
                qd,
                d,
                dd,
                (q - q_prev) / dt,
                1.5 * dt,
                kp,
                kd,
                work,
                DIAG[n],
                motion_end,
            )
            QDD[n], XDD[n] = qdd, xdd_c
            if n == n_steps:
                break
            q1, qd1 = joint_update(q_prev, q, qdd, dt, work)
            d1, dd1 = newmark(model, work, qdd, d, dd, ddd, dt)
        else:
            xdd_rec = np.zeros(2)

            def rhs(
                tt: float, y: tuple[FloatArray, ...], dg: FloatArray, rec: FloatArray, lo: float = t
            ) -> tuple[FloatArray, ...]:
                a, b, xc, _ = evaluate_py(
                    strategy,
                    model,
                    task,
                    tt,
                    lo,
                    lo + dt,
                    y[0],
                    y[1],
                    y[2],
                    y[3],
                    y[1],
                    nan,
                    kp,
                    kd,
                    work,
                    dg,
                    motion_end,
                )
                rec[:] = xc
                return y[1], a, y[3], b

            y0 = (q, qd, d, dd)
            k1 = rhs(t, y0, DIAG[n], xdd_rec)
            QDD[n] = k1[1]
            XDD[n] = xdd_rec
            if n == n_steps:
                break
            h2 = 0.5 * dt
            k2 = rhs(
                t + h2, tuple(a + h2 * b for a, b in zip(y0, k1, strict=True)), scratch, xdd_rec
            )
            k3 = rhs(
                t + h2, tuple(a + h2 * b for a, b in zip(y0, k2, strict=True)), scratch, xdd_rec
            )
            k4 = rhs(
                t + dt, tuple(a + dt * b for a, b in zip(y0, k3, strict=True)), scratch, xdd_rec
            )
            q1, qd1, d1, dd1 = (
                a + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(y0, k1, k2, k3, k4, strict=True)
            )
        stop, joint, speed = check_state(q1, qd1, d1, dd1, qd_max)
        if stop != 0:
            return Outcome(stop, n + 1, joint, speed)
        Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1] = q1, qd1, d1, dd1
    return Outcome(0, n_steps + 1)

"""The paper's fixed-step scheme (29)-(31), compiled.

The joint acceleration of step n comes from the state at n-1, eq. (29); the joint velocity from
the velocity-level form (30)-(31), ``q'_n = (q_{n-1} - q_{n-2}) / dt + 3 dt / 2 q''``; the joint
angles from the update CONSISTENT with (30), ``q_n = (4 q_{n-1} - q_{n-2} + 2 dt q'_n) / 3``
(equivalently ``q_n = 2 q_{n-1} - q_{n-2} + dt^2 q''``: the naive ``q_n = q_{n-1} + dt q'_n``
applies 1.5 times the commanded acceleration; docs/method.md, "The joint update").  The
flexural equations (8) are integrated alongside with Newmark's average-acceleration rule
(implicit in K and C, so the stiff high modes stay stable at any step) with the blocks of the
step's start.  Strategies see the scheme as ``qd_base = (q_{n-1} - q_{n-2}) / dt`` and
``qd_gain = 3 dt / 2``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit
from flexarm._linalg import spd_solve
from flexarm.model import ArmModel
from flexarm.step import Work, check_state, evaluate, evaluate_prescribed, make_work
from flexarm.tasks import TaskArrays, task_eval

FloatArray = NDArray[np.float64]


@njit
def newmark(
    model: ArmModel,
    work: Work,
    f: FloatArray,
    qdd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    acc0: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """One average-acceleration Newmark step of eq. (8) with the blocks in ``work``.

    Returns:
        ``(d1, dd1)``, the flexural coordinates [m] and rates [m/s] at the step's end.
    """
    Ms_ = work.Ms
    K_ = model.K
    C_ = model.C
    nq = model.n_q
    nf = model.n_f
    Keff = np.empty((nf, nf))
    rhs = np.empty(nf)
    for a in range(nf):
        acc = f[a]
        for j in range(nq):
            acc -= Ms_[nq + a, j] * qdd[j]
        for b in range(nf):
            Keff[a, b] = (
                Ms_[nq + a, nq + b] + 0.5 * dt * C_[a, b] + 0.25 * dt * dt * K_[a, b]
            )
            acc -= C_[a, b] * (dd[b] + 0.5 * dt * acc0[b])
            acc -= K_[a, b] * (d[b] + dt * dd[b] + 0.25 * dt * dt * acc0[b])
        rhs[a] = acc
    acc1 = spd_solve(Keff, rhs)
    d1 = np.empty(nf)
    dd1 = np.empty(nf)
    for a in range(nf):
        d1[a] = d[a] + dt * dd[a] + 0.25 * dt * dt * (acc0[a] + acc1[a])
        dd1[a] = dd[a] + 0.5 * dt * (acc0[a] + acc1[a])
    return d1, dd1


@njit
def joint_update(
    q_prev: FloatArray, q: FloatArray, qdd: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray]:
    """Eqs. (30)-(31): q'_n = (q_{n-1} - q_{n-2})/dt + 3 dt/2 q'', and the consistent q_n."""
    qd1 = (q - q_prev) / dt + 1.5 * dt * qdd
    q1 = (4.0 * q - q_prev + 2.0 * dt * qd1) / 3.0
    return q1, qd1


@njit
def loop(
    model: ArmModel,
    task: TaskArrays,
    prescribed: bool,
    code: int,
    params: FloatArray,
    dt: float,
    n0: int,
    n1: int,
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
) -> tuple[int, int, int, float]:
    """Rows ``n0 .. n1 - 1`` of a run: evaluate row n, record, advance to row n + 1.

    Row n's state (``Q, QD, D, DD``) must be filled on entry (row 0: the initial state);
    ``q_prev0`` is ``q_{-1} = q_0 - dt q'_0``.  The recorded arrays are the state only.

    Returns:
        ``(stop, rows, joint, speed)``: stop 0 if every row ran, else the code of
        :func:`~flexarm.step.check_state` for the state after row ``rows - 1``; ``rows`` the
        number of valid rows; the 0-based joint and speed [rad/s] for a speed stop.
    """
    work = make_work(model)
    for n in range(n0, n1):
        t = time[n]
        q = Q[n]
        qd = QD[n]
        d = D[n]
        dd = DD[n]
        q_prev = Q[n - 1] if n > 0 else q_prev0
        if prescribed:
            qdd, ddd, f = evaluate_prescribed(model, task, t, q, qd, d, dd, work)
        else:
            qd_base = (q - q_prev) / dt
            qdd, ddd, xdd_c, f = evaluate(model, task, code, params, t, t, t + dt, q, qd, d, dd,
                                          qd_base, 1.5 * dt, kp, kd, work, DIAG[n])
            XDD[n] = xdd_c
        QDD[n] = qdd
        if n == n_steps:
            return 0, n + 1, -1, 0.0
        t1 = time[n + 1]
        if prescribed:
            qs = task_eval(task, t1)
            q1 = qs[0]
            qd1 = qs[1]
        else:
            q1, qd1 = joint_update(q_prev, q, qdd, dt)
        d1, dd1 = newmark(model, work, f, qdd, d, dd, ddd, dt)
        stop, joint, speed = check_state(q1, qd1, d1, dd1, qd_max)
        if stop != 0:
            return stop, n + 1, joint, speed
        Q[n + 1] = q1
        QD[n + 1] = qd1
        D[n + 1] = d1
        DD[n + 1] = dd1
    return 0, n1, -1, 0.0

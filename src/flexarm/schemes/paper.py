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

from flexarm._jit import borrow, keep_alive, njit
from flexarm._linalg import cho_solve_into, cholesky_into, copy_into
from flexarm._types import FloatArray
from flexarm.model import ArmModel
from flexarm.schemes.base import Outcome, RunInputs, States
from flexarm.step import (
    Work,
    accept_state,
    check_state,
    evaluate,
    evaluate_python,
    make_work,
)
from flexarm.strategies.base import Strategy
from flexarm.tasks.compiled import task_eval


@njit(inline="always")
def newmark(
    model: ArmModel,
    work: Work,
    qdd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    acc0: FloatArray,
    dt: float,
) -> tuple[FloatArray, FloatArray]:
    """One average-acceleration Newmark step of eq. (8) with the blocks in ``work``.

    Returns:
        ``(d1, dd1)``, the flexural coordinates [m] and rates [m/s] at the step's end
        (``work.d1``, ``work.dd1``).
    """
    newmark_into(work.Ms, work.f, model.C, model.K, model.n_q, qdd, d, dd, acc0, dt, work.Mf,
                 work.Lc, work.rhs, work.d1, work.dd1)  # fmt: skip
    return work.d1, work.dd1


@njit(inline="always")
def newmark_into(
    Ms: FloatArray,
    f: FloatArray,
    C: FloatArray,
    K: FloatArray,
    nq: int,
    qdd: FloatArray,
    d: FloatArray,
    dd: FloatArray,
    acc0: FloatArray,
    dt: float,
    Keff: FloatArray,
    Lc: FloatArray,
    rhs: FloatArray,
    d1: FloatArray,
    dd1: FloatArray,
) -> None:
    """:func:`newmark` on arrays: eq. (8) ``M_ff delta'' + C delta' + K delta = f - M_fq q''``.

    ``Ms`` the mass matrix (n, n), ``f`` the flexural forces of the step's start without the
    stiffness and damping (n_F,), ``C``, ``K`` the flexural damping and stiffness, ``acc0``
    the step's starting ``delta''``; ``Keff``, ``Lc`` (n_F, n_F) and ``rhs`` (n_F,) work
    arrays; the step's end into ``d1``, ``dd1``.  The planar and the spatial schemes' one copy.
    """
    nf = f.shape[0]
    h2 = 0.25 * dt * dt
    for a in range(nf):
        acc = f[a]
        for j in range(nq):
            acc -= Ms[nq + a, j] * qdd[j]
        for b in range(nf):
            Keff[a, b] = Ms[nq + a, nq + b] + 0.5 * dt * C[a, b] + h2 * K[a, b]
            acc -= C[a, b] * (dd[b] + 0.5 * dt * acc0[b])
            acc -= K[a, b] * (d[b] + dt * dd[b] + h2 * acc0[b])
        rhs[a] = acc
    cholesky_into(Keff, Lc)
    cho_solve_into(Lc, rhs, rhs)  # rhs now holds the end-of-step acceleration
    for a in range(nf):
        d1[a] = d[a] + dt * dd[a] + h2 * (acc0[a] + rhs[a])
        dd1[a] = dd[a] + 0.5 * dt * (acc0[a] + rhs[a])


@njit(inline="always")
def joint_update(
    q_prev: FloatArray, q: FloatArray, qdd: FloatArray, dt: float, work: Work
) -> tuple[FloatArray, FloatArray]:
    """Eqs. (30)-(31): q'_n = (q_{n-1} - q_{n-2})/dt + 3 dt/2 q'', and the consistent q_n.

    Returns:
        ``(q1, qd1)`` (``work.q1``, ``work.qd1``).
    """
    joint_update_into(q_prev, q, qdd, dt, work.q1, work.qd1)
    return work.q1, work.qd1


@njit(inline="always")
def joint_update_into(
    q_prev: FloatArray, q: FloatArray, qdd: FloatArray, dt: float, q1: FloatArray,
    qd1: FloatArray,
) -> None:  # fmt: skip
    """:func:`joint_update` into ``q1``, ``qd1`` (the planar and the spatial schemes' one copy)."""
    for i in range(q.shape[0]):
        v = (q[i] - q_prev[i]) / dt + 1.5 * dt * qdd[i]
        qd1[i] = v
        q1[i] = (4.0 * q[i] - q_prev[i] + 2.0 * dt * v) / 3.0


@njit
def loop(inputs: RunInputs, states: States, n0: int, n1: int) -> tuple[int, int, int, float]:
    """Rows ``n0 .. n1 - 1`` of a run: evaluate row n, record, advance to row n + 1.

    Row n's state (``Q, QD, D, DD``) must be filled on entry (row 0: the initial state);
    ``inputs.q_prev0`` is ``q_{-1} = q_0 - dt q'_0``.  The recorded arrays are the state only.

    Returns:
        ``(stop, rows, joint, speed)``: stop 0 if every row ran, else the code of
        :func:`~flexarm.step.check_state` for the state after row ``rows - 1``; ``rows`` the
        number of valid rows; the 0-based joint and speed [rad/s] for a speed stop.
    """
    prescribed = inputs.law.prescribed
    dt = inputs.dt
    n_steps = inputs.n_steps
    qd_max = inputs.qd_max
    owner = make_work(inputs.law.model)
    # borrowed views: no reference counting in the loop (the owners live until the return)
    work, law, q_prev0 = borrow((owner, inputs.law, inputs.q_prev0))
    model = law.model
    task = law.task
    time, Q, QD, QDD, D, DD, XDD, DIAG = borrow(states)
    nq = model.n_q
    qd_base = np.empty(nq)
    result = (0, n1, -1, 0.0)
    for n in range(n0, n1):
        t = time[n]
        q = Q[n]
        qd = QD[n]
        d = D[n]
        dd = DD[n]
        q_prev = Q[n - 1] if n > 0 else q_prev0
        if not prescribed:
            for i in range(nq):
                qd_base[i] = (q[i] - q_prev[i]) / dt
        evaluate(law, t, t, t + dt, q, qd, d, dd, qd_base, 1.5 * dt, work, DIAG[n])
        if not prescribed:
            copy_into(XDD[n], work.xdd)
        copy_into(QDD[n], work.qdd)
        if n == n_steps:
            result = (0, n + 1, -1, 0.0)
            break
        if prescribed:
            x, v, _ = task_eval(task, time[n + 1])
            copy_into(work.q1, x)
            copy_into(work.qd1, v)
            q1 = work.q1
            qd1 = work.qd1
        else:
            q1, qd1 = joint_update(q_prev, q, work.qdd, dt, work)
        d1, dd1 = newmark(model, work, work.qdd, d, dd, work.ddd, dt)
        stop, joint, speed = accept_state(
            q1, qd1, d1, dd1, qd_max, Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1]
        )
        if stop != 0:
            result = (stop, n + 1, joint, speed)
            break
    keep_alive(owner, inputs)
    return result


def python_loop(strategy: Strategy, inputs: RunInputs, states: States, n0: int, n1: int) -> Outcome:
    """Rows ``n0 .. n1 - 1`` with a Python strategy: the loop above, driven from Python.

    The same compiled pieces (:func:`flexarm.step.evaluate_python`, :func:`joint_update`,
    :func:`newmark`), so no equation has a second copy; about 100x slower per step.
    """
    model = inputs.law.model
    dt = inputs.dt
    time, Q, QD, QDD, D, DD, XDD, DIAG = states
    work = make_work(model)
    for n in range(n0, n1):
        t = float(time[n])
        q, qd, d, dd = Q[n], QD[n], D[n], DD[n]
        q_prev = Q[n - 1] if n > 0 else inputs.q_prev0
        qdd, ddd, xdd_c = evaluate_python(
            strategy, inputs.law, t, t, t + dt, q, qd, d, dd, (q - q_prev) / dt, 1.5 * dt, work,
            DIAG[n], inputs.motion_end,
        )  # fmt: skip
        QDD[n], XDD[n] = qdd, xdd_c
        if n == inputs.n_steps:
            return Outcome(0, n + 1)
        q1, qd1 = joint_update(q_prev, q, qdd, dt, work)
        d1, dd1 = newmark(model, work, qdd, d, dd, ddd, dt)
        stop, joint, speed = check_state(q1, qd1, d1, dd1, inputs.qd_max)
        if stop != 0:
            return Outcome(stop, n + 1, joint, speed)
        Q[n + 1], QD[n + 1], D[n + 1], DD[n + 1] = q1, qd1, d1, dd1
    return Outcome(0, n1)


#: The kernels Python calls (the ahead-of-time compiler exports them).
ENTRIES = (loop,)

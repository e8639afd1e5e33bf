"""scipy's DOP853 on the resolved system (3) + (8): the accurate reference, Python-driven.

The right-hand side is the compiled evaluation (:func:`flexarm.schemes.rk4.stage`).  The run is
integrated piecewise between the task's breakpoints, so discontinuities of the desired
acceleration are hit exactly, and sampled every output step; the recorded accelerations and
diagnostics are evaluated at the samples afterwards.  There is no velocity map: strategies use
their own horizon, so the run does not depend on the output step.
"""

from __future__ import annotations

import numpy as np

from flexarm._aot import entry
from flexarm._types import FloatArray
from flexarm.schemes.base import Outcome, RunInputs, States
from flexarm.schemes.rk4 import stage
from flexarm.step import check_state, make_work


def loop(inputs: RunInputs, states: States, n0: int = 0, n1: int = -1) -> Outcome:
    """Integrate from row 0 (filled) over ``time``; same arrays as the compiled loops.

    The whole run at once (the registry marks the scheme ``chunks=False``): ``n0`` must be 0
    and ``n1`` is ignored.  A strategy needs a compiled kernel here.
    """
    import scipy.integrate

    assert n0 == 0, "the adaptive scheme integrates a whole run"
    law = inputs.law
    model = law.model
    qd_max, rtol, atol = inputs.qd_max, inputs.rtol, inputs.atol
    breaks = [float(b) for b in inputs.breaks]
    time, Q, QD, QDD, D, DD, XDD, DIAG = states

    nq = model.n_q
    nf = model.n_f
    work = entry(make_work)(model)
    stage_ = entry(stage)
    check_state_ = entry(check_state)
    scratch = np.zeros(DIAG.shape[1])
    window = [0.0, 0.0]

    def rhs(t: float, y: FloatArray) -> FloatArray:
        y = np.ascontiguousarray(y)
        q, qd = y[:nq], y[nq : 2 * nq]
        d, dd = y[2 * nq : 2 * nq + nf], y[2 * nq + nf :]
        qdd, ddd, _ = stage_(law, t, window[0], window[1], q, qd, d, dd, work, scratch)
        return np.concatenate((qd, qdd, dd, ddd))

    n_rows = time.shape[0]
    dt = float(time[1] - time[0]) if n_rows > 1 else 1.0
    y = np.concatenate((Q[0], QD[0], D[0], DD[0]))
    row = 1
    outcome = Outcome(0, n_rows)
    for a, b in zip(breaks[:-1], breaks[1:], strict=True):
        sel = np.nonzero((time > a + 1e-12) & (time <= b + 1e-12))[0]
        if sel.size == 0:
            continue
        window[0], window[1] = a, b
        sol = scipy.integrate.solve_ivp(
            rhs, (a, b), y, method="DOP853", t_eval=np.minimum(time[sel], b), rtol=rtol, atol=atol
        )
        got = sol.y.shape[1]
        for j in range(got):
            yv = sol.y[:, j]
            Q[row], QD[row] = yv[:nq], yv[nq : 2 * nq]
            D[row], DD[row] = yv[2 * nq : 2 * nq + nf], yv[2 * nq + nf :]
            row += 1
        if not sol.success or got < sel.size:
            outcome = Outcome(3, row, message=f"adaptive integrator failed: {sol.message}")
            break
        y = sol.y[:, -1]
    # evaluate the recorded accelerations at the samples, with the step after each as window
    for n in range(row):
        stop, joint, speed = check_state_(Q[n], QD[n], D[n], DD[n], qd_max)
        if stop != 0:
            return Outcome(stop, n, joint, speed)
        t = float(time[n])
        qdd, _, xdd_c = stage_(law, t, t, t + dt, Q[n], QD[n], D[n], DD[n], work, DIAG[n])
        QDD[n] = qdd
        XDD[n] = xdd_c
    return outcome


#: The kernels Python calls (the ahead-of-time compiler exports them).
ENTRIES = (stage, check_state, make_work)

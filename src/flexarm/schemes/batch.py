"""Many runs of one arm stepped together: the compiled loops over runs, ``prange`` in parallel.

Runs of a batch share the arm (the model arrays), the scheme, the strategy kernel, the step
and the horizon; they differ in the start state, the strategy's parameters, the task's arrays
(same kind and sizes), the divergence bound and the feedback gains.  Each run is the same
compiled loop as a single run (:func:`flexarm.schemes.paper.loop`,
:func:`flexarm.schemes.rk4.loop`), so a batch gives bit-identical states.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit, prange
from flexarm.model import ArmModel
from flexarm.schemes import paper, rk4
from flexarm.tasks import TaskArrays

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@njit(parallel=True)
def loop_batch(
    model: ArmModel,
    scheme: int,
    prescribed: bool,
    kind: int,
    times: FloatArray,
    vecs: FloatArray,
    x0: FloatArray,
    xd0: FloatArray,
    T: FloatArray,
    code: int,
    params: FloatArray,
    dt: float,
    n_steps: int,
    qd_max: FloatArray,
    kp: FloatArray,
    kd: FloatArray,
    q_prev0: FloatArray,
    time: FloatArray,
    Q: FloatArray,
    QD: FloatArray,
    QDD: FloatArray,
    D: FloatArray,
    DD: FloatArray,
    XDD: FloatArray,
    DIAG: FloatArray,
    out: IntArray,
    speed: FloatArray,
) -> None:
    """Run R runs (leading axis of every per-run array) with scheme 0 ``paper`` or 1 ``rk4``.

    ``out[r] = (stop, rows, joint)`` and ``speed[r]`` as the single-run loops return them.
    """
    R = Q.shape[0]
    for r in prange(R):
        task = TaskArrays(kind, times[r], vecs[r], x0[r], xd0[r], T[r])
        if scheme == 0:
            res = paper.loop(model, task, prescribed, code, params[r], dt, 0, n_steps + 1,
                             n_steps, qd_max[r], kp[r], kd[r], q_prev0[r], time, Q[r], QD[r],
                             QDD[r], D[r], DD[r], XDD[r], DIAG[r])
        else:
            res = rk4.loop(model, task, prescribed, code, params[r], dt, 0, n_steps + 1,
                           n_steps, qd_max[r], kp[r], kd[r], q_prev0[r], time, Q[r], QD[r],
                           QDD[r], D[r], DD[r], XDD[r], DIAG[r])
        out[r, 0] = res[0]
        out[r, 1] = res[1]
        out[r, 2] = res[2]
        speed[r] = res[3]

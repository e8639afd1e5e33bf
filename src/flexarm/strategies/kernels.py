"""The compiled strategies, dispatched by code inside the compiled time loop.

numba caches a loop only if it does not take functions as arguments, so the loop calls
:func:`eps1_of` with the strategy's integer ``kernel_code`` and its parameters as an array.
A strategy with a kernel adds one branch here; a strategy without one (a Python
``self_motion``, e.g. one that calls a QP solver) runs in the Python-driven loop instead
(:mod:`flexarm.schemes`), over the same compiled evaluation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit
from flexarm._linalg import Arena, arena, copy_into
from flexarm.model import ArmModel
from flexarm.strategies.base import SelfMotion, StepContext, Strategy
from flexarm.strategies.damped import damped_vibration_kernel
from flexarm.strategies.gradient import manipulability_gradient_kernel, switching_kernel
from flexarm.strategies.paper import vibration_kernel, vibration_mobility_kernel
from flexarm.strategies.planned import planned_kernel
from flexarm.strategies.priority import task_priority_kernel
from flexarm.strategies.weighted import weighted_kernel

FloatArray = NDArray[np.float64]


@njit(inline="always")
def eps1_of(
    code: int,
    params: FloatArray,
    t: float,
    model: ArmModel,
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
    qd_base: FloatArray,
    qd_gain: float,
    Apv: FloatArray,
    diag: FloatArray,
    out: FloatArray,
    ar: Arena,
) -> None:
    """The self-motion eps1 of eq. (3) of the compiled strategy ``code`` into ``out`` [rad/s^2].

    Codes: 0 ``pseudoinverse``, 1 ``vibration``, 2 ``vibration_mobility``, 3 ``weighted``,
    4 ``damped_vibration``, 5 ``task_priority``, 6 ``manipulability_gradient``,
    7 ``switching``, 8 ``planned``.
    ``t`` is the time [s] (``planned``, whose self-motion is a function of time, and
    ``weighted``, whose speed weight depends on the task's phase, read it).
    ``diag`` receives the strategy's declared diagnostics in order.  The kernels take their
    scratch arrays from the arena ``ar`` (emptied here), so that a step allocates nothing.
    ``Apv`` are the chain's partial velocities at the state (the dynamics' workspace).  The
    last two parameters are every strategy's (:meth:`Strategy.packed_params`): the task's
    ``motion_end`` [s] (inf: not known) and ``null_damping`` T [s]: ``eps1 -= q' / T`` if T > 0.
    """
    ar[1][0] = 0
    if code == 1:
        copy_into(out, vibration_kernel(params, model, dd, N, qdd_p, Ms, f, diag, ar))
    elif code == 2:
        copy_into(
            out,
            vibration_mobility_kernel(
                params, model, dd, N, qdd_p, Ms, f, qd_base, qd_gain, diag, ar
            ),
        )
    elif code == 3:
        copy_into(out, weighted_kernel(params, t, model, qd, dd, N, qdd_p, Ms, f, Apv, diag, ar))
    elif code == 4:
        copy_into(out, damped_vibration_kernel(params, model, dd, N, qdd_p, Ms, f, diag, ar))
    elif code == 5:
        copy_into(
            out,
            task_priority_kernel(params, model, dd, N, qdd_p, Ms, f, qd_base, qd_gain, diag, ar),
        )
    elif code == 6:
        copy_into(out, manipulability_gradient_kernel(params, J, N, qd, diag, ar))
    elif code == 7:
        copy_into(out, switching_kernel(params, model, qd, J, dd, N, qdd_p, Ms, f, diag, ar))
    elif code == 8:
        copy_into(out, planned_kernel(params, t, J, diag, ar))
    else:
        for i in range(out.shape[0]):
            out[i] = 0.0
        if diag.shape[0] > 0:
            diag[0] = 0.0
    T = params[params.shape[0] - 1] if params.shape[0] > 0 else 0.0
    if T > 0.0:
        for i in range(out.shape[0]):
            out[i] -= qd[i] / T


def self_motion_of(strategy: Strategy, step: StepContext) -> SelfMotion:
    """A compiled strategy's eps1 and diagnostics at a step, through :func:`eps1_of`.

    The Python-level API (:meth:`Strategy.self_motion`) of every compiled strategy: the same
    dispatch and parameters as the compiled loop (the motion end from ``step.motion_end``), but
    without ``null_damping`` (the callers, :func:`flexarm.step.resolve` and the Python-driven
    loop, apply it).
    """
    from flexarm.kinematics import chain

    assert strategy.kernel_code is not None
    c = np.ascontiguousarray
    q, qd, d, dd = (c(x, dtype=np.float64) for x in (step.q, step.qd, step.phi, step.phid))
    n_q, n_f = q.shape[0], d.shape[0]
    params = strategy.packed_params(n_q, n_f, float(step.motion_end))  # the loop's layout
    params[-1] = 0.0  # null_damping off here
    psi = np.concatenate((q, d))
    Apv = chain(step.model, psi, np.zeros_like(psi)).A  # the partial velocities (weighted)
    diag = np.zeros(len(strategy.diagnostics))
    out = np.zeros(n_q)
    eps1_of(
        int(strategy.kernel_code),
        params,
        float(step.t),
        step.model,
        q,
        qd,
        d,
        dd,
        c(step.J),
        c(step.J_pinv),
        c(step.N),
        c(step.qdd_p),
        c(step.mass_matrix()),
        c(step.f),
        c(step.qd_base, dtype=np.float64),
        float(step.qd_gain),
        Apv,
        diag,
        out,
        arena(0),
    )
    names = [dg.name for dg in strategy.diagnostics]
    return SelfMotion(out, {k: float(v) for k, v in zip(names, diag, strict=True)})

"""The compiled strategies, dispatched by code inside the compiled time loop.

numba caches a loop only if it does not take functions as arguments, so the loop calls
:func:`eps1_of` with the strategy's integer ``kernel_code`` and its parameters as an array.
Every kernel has the same signature, ``kernel(params, model, st, diag, ar) -> eps1``
(:class:`~flexarm.strategies.base.StepArrays`), so a compiled strategy adds one branch here.
A strategy without a kernel (a Python ``self_motion``, e.g. one that calls a QP solver) runs
in the Python-driven loop instead (:mod:`flexarm.schemes`), over the same compiled evaluation.
"""

from __future__ import annotations

from flexarm._jit import njit
from flexarm._linalg import Arena, copy_into
from flexarm._types import FloatArray
from flexarm.model import ArmModel
from flexarm.strategies.base import COMMON, StepArrays
from flexarm.strategies.damped import damped_vibration_kernel
from flexarm.strategies.gradient import manipulability_gradient_kernel, switching_kernel
from flexarm.strategies.paper import (
    pseudoinverse_kernel,
    vibration_kernel,
    vibration_mobility_kernel,
)
from flexarm.strategies.planned import planned_kernel
from flexarm.strategies.priority import task_priority_kernel
from flexarm.strategies.weighted import weighted_kernel


@njit(inline="always")
def eps1_of(
    code: int,
    params: FloatArray,
    model: ArmModel,
    st: StepArrays,
    diag: FloatArray,
    out: FloatArray,
    ar: Arena,
) -> None:
    """The self-motion eps1 of eq. (3) of the compiled strategy ``code`` into ``out`` [rad/s^2].

    Codes: 0 ``pseudoinverse``, 1 ``vibration``, 2 ``vibration_mobility``, 3 ``weighted``,
    4 ``damped_vibration``, 5 ``task_priority``, 6 ``manipulability_gradient``,
    7 ``switching``, 8 ``planned``.  ``diag`` receives the strategy's declared diagnostics in
    order.  The kernels take their scratch arrays from the arena ``ar`` (emptied here), so
    that a step allocates nothing.  Every parameter vector starts with the slots every
    strategy has (:data:`~flexarm.strategies.base.COMMON`): the task's ``motion_end`` [s] (inf:
    not known) and ``null_damping`` T [s]: ``eps1 -= q' / T`` if T > 0.
    """
    ar[1][0] = 0
    if code == 1:
        copy_into(out, vibration_kernel(params, model, st, diag, ar))
    elif code == 2:
        copy_into(out, vibration_mobility_kernel(params, model, st, diag, ar))
    elif code == 3:
        copy_into(out, weighted_kernel(params, model, st, diag, ar))
    elif code == 4:
        copy_into(out, damped_vibration_kernel(params, model, st, diag, ar))
    elif code == 5:
        copy_into(out, task_priority_kernel(params, model, st, diag, ar))
    elif code == 6:
        copy_into(out, manipulability_gradient_kernel(params, model, st, diag, ar))
    elif code == 7:
        copy_into(out, switching_kernel(params, model, st, diag, ar))
    elif code == 8:
        copy_into(out, planned_kernel(params, model, st, diag, ar))
    else:
        copy_into(out, pseudoinverse_kernel(params, model, st, diag, ar))
    null_damping_into(out, st.qd, params[COMMON.null_damping])


@njit(inline="always")
def null_damping_into(eps1: FloatArray, qd: FloatArray, T: float) -> None:
    """Every strategy's null-space damping: ``eps1 -= q' / T`` if T > 0 [s] (in place)."""
    if T > 0.0:
        for i in range(eps1.shape[0]):
            eps1[i] -= qd[i] / T

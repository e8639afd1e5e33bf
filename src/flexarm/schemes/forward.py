"""Forward dynamics: the full coupled system (4) under given joint torques, Python-driven.

``M_s(psi) psi'' + h + C_s psi' + K_s psi = [tau; 0] + g`` integrated with scipy's DOP853; the
right-hand side is the compiled dynamics kernel (:func:`flexarm.dynamics.accelerations`).  Used
to check eq. (10) against the dynamics and, later, to replay a plan on the plant.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flexarm._types import FloatArray
from flexarm.dynamics import accelerations
from flexarm.exceptions import SimulationError
from flexarm.model import ArmModel


def forward_dynamics(
    model: ArmModel,
    psi0: FloatArray,
    psid0: FloatArray,
    t_eval: FloatArray,
    tau: Callable[[float, FloatArray, FloatArray], FloatArray] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Integrate the full coupled system (4) under joint torques tau(t, psi, psi').

    Args:
        model: the arm.
        psi0: initial coordinates [q; delta], (n,) [rad, m].
        psid0: initial rates, (n,) [rad/s, m/s].
        t_eval: output times, ascending, starting at the initial time [s].
        tau: joint torques [N m] as a function of time and state (None: zero torque).
        rtol: DOP853 relative tolerance.
        atol: DOP853 absolute tolerance.

    Returns:
        ``(t, psi, psid)`` with shapes (T,), (T, n), (T, n).
    """
    import scipy.integrate

    n = psi0.shape[0]
    zero = np.zeros(model.n_q)

    def rhs(t: float, y: FloatArray) -> FloatArray:
        psi, psid = y[:n], y[n:]
        tq = zero if tau is None else tau(t, psi, psid)
        return np.concatenate((psid, accelerations(model, psi, psid, tq)))

    sol = scipy.integrate.solve_ivp(
        rhs,
        (t_eval[0], t_eval[-1]),
        np.concatenate((psi0, psid0)),
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
    )
    if not sol.success:
        raise SimulationError(f"forward dynamics failed: {sol.message}")
    return sol.t, sol.y[:n].T, sol.y[n:].T

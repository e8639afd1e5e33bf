"""What a scheme's loop reads and fills: the run's inputs, its state buffers, its outcome.

A prepared run (:class:`flexarm.runner.Plan`) holds one :class:`RunInputs` and one
:class:`States`; every loop takes both, ``loop(inputs, states, n0, n1)``, so the run's arrays
travel as two typed values instead of a long positional list.  No compiled code here.
"""

from __future__ import annotations

from typing import NamedTuple

from flexarm._types import FloatArray
from flexarm.step import Law


class RunInputs(NamedTuple):
    """The run's inputs, as the loops read them (arrays in SI units).

    Attributes:
        law: what every evaluation of the run takes (:class:`flexarm.step.Law`: the model,
            the compiled task, prescribed or not, the strategy's kernel code and parameters,
            the feedback gains).
        dt: the time step [s] (the output step of continuous schemes).
        n_steps: the number of steps; the run has ``n_steps + 1`` rows.
        qd_max: the divergence bound on every joint speed [rad/s].
        q_prev0: ``q_{-1} = q_0 - dt q'_0`` [rad] (the paper scheme's start).
        rtol: relative tolerance (``adaptive``).
        atol: absolute tolerance (``adaptive``).
        breaks: the times where the task's acceleration may jump [s] (``adaptive``).
        motion_end: when the task's commanded motion ends [s].
    """

    law: Law
    dt: float
    n_steps: int
    qd_max: float
    q_prev0: FloatArray
    rtol: float
    atol: float
    breaks: FloatArray
    motion_end: float


class States(NamedTuple):
    """The state buffers a run fills, one row per sample (row 0: the initial state).

    Attributes:
        time: (T,) [s]; Q, QD, QDD: (T, n_R) [rad, rad/s, rad/s^2]; D, DD: (T, n_F) [m, m/s];
        XDD: the commanded end-effector acceleration (T, 2) [m/s^2]; DIAG: the strategy's
        diagnostics (T, n_diag).
    """

    time: FloatArray
    Q: FloatArray
    QD: FloatArray
    QDD: FloatArray
    D: FloatArray
    DD: FloatArray
    XDD: FloatArray
    DIAG: FloatArray


class Outcome(NamedTuple):
    """How the time loop ended.

    Attributes:
        stop: 0 completed, 1 non-finite state, 2 joint speed beyond qd_max, 3 integrator failure.
        rows: number of valid rows.
        joint: 0-based joint of a speed stop (-1 otherwise).
        speed: its speed [rad/s].
        message: integrator message for stop 3.
    """

    stop: int
    rows: int
    joint: int = -1
    speed: float = 0.0
    message: str = ""


__all__ = ["Outcome", "RunInputs", "States"]

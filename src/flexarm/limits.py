"""Joint limits: the first sample of a run that leaves the bounds of the model file's ``[limits]``.

The check runs on the stored states after the loop (positions, speeds and accelerations as
recorded, torques from eq. (10) through :mod:`flexarm.outputs`), so it costs the loop nothing;
the run's Result is cut at the first violating sample, which it keeps so that the excess shows.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from flexarm._types import FloatArray
from flexarm.spec import JointLimits

#: Relative tolerance of the check (a value at its bound is within it).
RTOL = 1e-9

#: The quantities in the order they are checked at a sample, with their display units.
QUANTITIES: tuple[tuple[str, str, str], ...] = (
    ("position", "deg", "q"),
    ("speed", "deg/s", "qd"),
    ("acceleration", "deg/s^2", "qdd"),
    ("torque", "N m", "tau"),
)


class LimitHit(NamedTuple):
    """The first violated limit of a run.

    Attributes:
        row: index of the first violating sample.
        time: its time [s].
        quantity: ``"position"``, ``"speed"``, ``"acceleration"`` or ``"torque"``.
        joint: 0-based joint.
        value: the value there (SI: rad, rad/s, rad/s^2, N m).
        bound: the bound it exceeds (SI; for a position the violated side).
    """

    row: int
    time: float
    quantity: str
    joint: int
    value: float
    bound: float

    def message(self) -> str:
        """One line: which limit, which joint, when (degrees for angles)."""
        unit = dict((q, u) for q, u, _ in QUANTITIES)[self.quantity]
        scale = 1.0 if self.quantity == "torque" else 180.0 / math.pi
        if self.quantity == "position":
            side = "above its upper" if self.value > self.bound else "below its lower"
            rel = f"{side} limit {self.bound * scale:.6g} {unit}"
            shown = f"{self.value * scale:.6g}"
        else:
            rel = f"exceeds its limit {self.bound * scale:.6g} {unit}"
            shown = f"{abs(self.value) * scale:.6g}"
        return (
            f"joint {self.joint + 1} {self.quantity} {shown} {unit} {rel} at t = {self.time:.6g} s"
        )


def first_violation(
    limits: JointLimits,
    time: FloatArray,
    q: FloatArray,
    qd: FloatArray,
    qdd: FloatArray,
    tau: FloatArray | None,
) -> LimitHit | None:
    """The first sample (and, there, the first quantity and joint) outside the limits.

    Args:
        limits: the limits.
        time: sample times, (T,) [s].
        q: joint positions, (T, n) [rad].
        qd: joint speeds, (T, n) [rad/s].
        qdd: joint accelerations, (T, n) [rad/s^2].
        tau: joint torques, (T, n) [N m] (None: torques are not checked).

    Returns:
        The :class:`LimitHit`, or None if every sample keeps to every limit.  NaN samples
        (an acceleration not evaluated) are not violations.
    """
    n = q.shape[1]
    v = limits.vectors(n)
    T = time.shape[0]
    first = T
    hits: list[tuple[int, int, int, float, float]] = []  # row, order, joint, value, bound
    with np.errstate(invalid="ignore"):
        checks = [
            (0, q, q > v["q_max"] + RTOL * np.maximum(1.0, np.abs(v["q_max"])), v["q_max"]),
            (0, q, q < v["q_min"] - RTOL * np.maximum(1.0, np.abs(v["q_min"])), v["q_min"]),
            (1, qd, np.abs(qd) > v["qd"] * (1 + RTOL), v["qd"]),
            (2, qdd, np.abs(qdd) > v["qdd"] * (1 + RTOL), v["qdd"]),
        ]
        if tau is not None:
            checks.append((3, tau, np.abs(tau) > v["tau"] * (1 + RTOL), v["tau"]))
    for order, values, bad, bound in checks:
        rows = np.flatnonzero(bad.any(axis=1))
        if rows.size and rows[0] <= first:
            r = int(rows[0])
            j = int(np.flatnonzero(bad[r])[0])
            first = r
            hits.append((r, order, j, float(values[r, j]), float(bound[j])))
    if not hits:
        return None
    r, order, j, value, bound = min(h for h in hits if h[0] == first)
    return LimitHit(r, float(time[r]), QUANTITIES[order][0], j, value, bound)


__all__ = ["QUANTITIES", "LimitHit", "first_violation"]

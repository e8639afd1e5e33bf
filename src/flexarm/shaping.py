"""Input shaping: ZV and ZVD shapers tuned to the first mode of the locked arm.

An input shaper is a sequence of impulses, amplitudes ``A_k`` (``sum A_k = 1``) at delays
``t_k``; the shaped command is the convolution ``x_s(t) = sum_k A_k x_d(t - t_k)`` of the
end-effector task with it (:mod:`flexarm.tasks`).  Tuned to an undamped frequency ``omega``
and damping ratio ``zeta``, with ``K = exp(-zeta pi / sqrt(1 - zeta^2))`` and the damped
period ``Td = 2 pi / (omega sqrt(1 - zeta^2))``:

* ZV (zero vibration): ``A = [1, K] / (1 + K)``, ``t = [0, Td / 2]``: no residual vibration of
  a linear oscillator at exactly (omega, zeta);
* ZVD (zero vibration and derivative): ``A = [1, 2K, K^2] / (1 + K)^2``,
  ``t = [0, Td / 2, Td]``: also zero slope of the residual vibration with respect to the
  frequency there, so it tolerates a mistuned or drifting frequency better, at twice the delay.

The price is delay: the shaped command ends ``t_last`` (``Td / 2`` or ``Td``) after the task.
The tuning is the arm's first mode locked at its START configuration (:func:`first_mode`);
the frequency changes as the arm moves, and the shaper does not follow it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TypeVar

import numpy as np

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import BuiltArm
from flexarm.tasks.compiled import (
    CompiledAcceleration,
    CompiledJointMotion,
    CompiledPath,
    CompiledWaypoints,
)

T_ = TypeVar(
    "T_", bound=CompiledAcceleration | CompiledWaypoints | CompiledPath | CompiledJointMotion
)

#: The shapers :func:`design` knows.
KINDS = ("zv", "zvd")


def design(kind: str, omega: float, zeta: float) -> tuple[FloatArray, FloatArray]:
    """The impulses of a ZV or ZVD shaper tuned to (omega, zeta).

    Args:
        kind: ``"zv"`` or ``"zvd"``.
        omega: undamped natural frequency [rad/s], > 0.
        zeta: damping ratio, 0 <= zeta < 1.

    Returns:
        ``(delays, amplitudes)``: (K,) [s], starting at 0, and (K,), summing to 1.

    Raises:
        InvalidConfig: unknown kind, omega not > 0, zeta not in [0, 1).
    """
    if kind not in KINDS:
        raise InvalidConfig(f"shaper {kind!r} unknown; valid: {', '.join(KINDS)}", "shaper", kind)
    if not (isinstance(omega, int | float) and math.isfinite(omega) and omega > 0):
        raise InvalidConfig(
            f"shaper frequency must be a finite number > 0 rad/s, got {omega!r}", "omega", omega
        )
    if not (isinstance(zeta, int | float) and math.isfinite(zeta) and 0 <= zeta < 1):
        raise InvalidConfig(
            f"shaper damping ratio must be a number in [0, 1), got {zeta!r}", "zeta", zeta
        )
    root = math.sqrt(1.0 - zeta * zeta)
    K = math.exp(-zeta * math.pi / root)
    Td = 2.0 * math.pi / (omega * root)
    if kind == "zv":
        return np.array([0.0, Td / 2]), np.array([1.0, K]) / (1.0 + K)
    return np.array([0.0, Td / 2, Td]), np.array([1.0, 2.0 * K, K * K]) / (1.0 + K) ** 2


def first_mode(built: BuiltArm, q0: FloatArray) -> tuple[float, float]:
    """The first mode of the arm with its joints locked at ``q0``, undeformed.

    The frequency is that of ``flexarm modes`` (the flexural block of M_s at (q0, 0) with K,
    :func:`flexarm.modal.locked_joint_frequencies`); the damping ratio is the mode's diagonal
    entry of the modal damping ``P^T C P`` over ``2 omega`` (exact for proportional damping,
    the usual diagonal approximation otherwise).

    Args:
        built: the arm.
        q0: joint configuration, (n_R,) [rad].

    Returns:
        ``(omega [rad/s], zeta)``.

    Raises:
        InvalidConfig: if the arm has no flexible link.
    """
    from flexarm.modal import locked_joint_frequencies

    model = built.model
    if model.n_f == 0:
        raise no_mode_error()
    omega, P = locked_joint_frequencies(model, np.asarray(q0, dtype=float))
    return lowest(omega, P, model.C)


def no_mode_error() -> InvalidConfig:
    """The error of a shaper tuned to the first mode of an arm with no flexible link."""
    return InvalidConfig(
        "an input shaper is tuned to the arm's first flexible mode, but this arm has no "
        "flexible link; give strategy.frequency_hz",
        "strategy.frequency_hz",
        None,
    )


def lowest(omega: FloatArray, P: FloatArray, C: FloatArray) -> tuple[float, float]:
    """``(omega_1 [rad/s], zeta_1)`` of modes ``(omega, P)`` (:func:`flexarm.modal.modes`).

    The damping ratio is the first diagonal entry of the modal damping ``P^T C P`` over
    ``2 omega_1`` (exact for proportional damping, the usual diagonal approximation otherwise).
    """
    from flexarm.modal import modal_damping

    w1 = float(omega[0])
    return w1, float(modal_damping(P, C)[0, 0]) / (2.0 * w1)


def shape(task: T_, delays: FloatArray, amplitudes: FloatArray) -> T_:
    """The task convolved with a shaper: ``x_s(t) = sum_k A_k x_d(t - t_k)``.

    ``motion_end`` and ``duration`` grow by the last delay.  Shaping a shaped task composes
    the shapers (all sums of delays, products of amplitudes).

    Args:
        task: a compiled task (:func:`flexarm.tasks.compiled.compile_task`).
        delays: (K,) [s], >= 0.
        amplitudes: (K,), summing to 1.

    Returns:
        A copy of the task with the shaper.

    Raises:
        ValueError: delays negative or not finite, sizes differ, amplitudes not summing to 1.
    """
    t = np.atleast_1d(np.asarray(delays, dtype=float))
    a = np.atleast_1d(np.asarray(amplitudes, dtype=float))
    if t.ndim != 1 or t.shape != a.shape or t.size == 0:
        raise ValueError(f"delays and amplitudes must be two (K,) arrays, got {t.shape}, {a.shape}")
    if not (np.all(np.isfinite(t)) and np.all(t >= 0) and np.all(np.isfinite(a))):
        raise ValueError(f"delays must be finite and >= 0, amplitudes finite: {t}, {a}")
    if abs(float(a.sum()) - 1.0) > 1e-12:
        raise ValueError(f"amplitudes must sum to 1 (a rest-to-rest task stays so), got {a.sum()}")
    old_t = np.asarray(task.shaper_delays, dtype=float)
    old_a = np.asarray(task.shaper_amplitudes, dtype=float)
    new_t = (old_t[:, None] + t[None, :]).ravel()
    new_a = (old_a[:, None] * a[None, :]).ravel()
    grow = float(t.max())
    return dataclasses.replace(
        task,
        shaper_delays=tuple(float(x) for x in new_t),
        shaper_amplitudes=tuple(float(x) for x in new_a),
        motion_end=float(task.motion_end) + grow,
        duration=float(task.duration) + grow,
    )


def residual_vibration(
    delays: FloatArray, amplitudes: FloatArray, omega: float, zeta: float
) -> float:
    """The classical residual-vibration ratio of a shaper on a damped oscillator.

    ``V = exp(-zeta omega t_K) |sum_k A_k exp(zeta omega t_k) exp(i omega_d t_k)|``: the
    amplitude of the oscillation left after the last impulse, relative to that of one unit
    impulse (1 for no shaper; 0 for a ZV or ZVD shaper at its design point).

    Args:
        delays: (K,) [s].
        amplitudes: (K,).
        omega: undamped frequency of the oscillator [rad/s].
        zeta: its damping ratio.
    """
    t = np.asarray(delays, dtype=float)
    a = np.asarray(amplitudes, dtype=float)
    wd = omega * math.sqrt(1.0 - zeta * zeta)
    w = a * np.exp(zeta * omega * (t - t.max()))
    return float(abs(np.sum(w * np.exp(1j * wd * t))))


__all__ = ["KINDS", "design", "first_mode", "residual_vibration", "shape"]

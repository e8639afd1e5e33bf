"""Input shaping with the plain pseudo-inverse: the industrial baseline (no redundancy used).

* ``zv_shaper``: the end-effector command convolved with a ZV shaper, eps1 = 0;
* ``zvd_shaper``: the same with a ZVD shaper (twice the delay, robust to mistuning).

The shaper is tuned to the first mode of the arm locked at its start configuration
(:func:`flexarm.shaping.first_mode`, the frequency ``flexarm modes`` prints) unless
``frequency_hz`` / ``zeta`` override it.  The strategy itself is the pseudo-inverse (kernel
code 0); the runner applies the shaper to the task (:meth:`ShaperStrategy.shaper_design`,
:func:`flexarm.shaping.shape`), and the shaped command delays the motion's end by the
shaper's last delay.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import BuiltArm
from flexarm.strategies.base import register
from flexarm.strategies.paper import Pseudoinverse


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


@dataclass(frozen=True)
class ShaperStrategy(Pseudoinverse):
    """The pseudo-inverse (eps1 = 0) on a shaped end-effector command.

    Attributes:
        frequency_hz: the frequency the shaper is tuned to [Hz]; default the first mode of
            the arm locked at its start configuration.
        zeta: the damping ratio the shaper is tuned to [-]; default that of the same mode
            (from the arm's structural damping).
    """

    name: ClassVar[str] = "_shaper"
    #: the shaper, a kind of :func:`flexarm.shaping.design`.
    shaper: ClassVar[str] = ""

    frequency_hz: float | None = None
    zeta: float | None = None

    def __post_init__(self) -> None:
        f = self.frequency_hz
        if f is not None and not (_is_number(f) and f > 0):
            raise InvalidConfig(
                f"strategy.frequency_hz must be a finite number > 0 [Hz] (or absent: the "
                f"arm's first mode at its start), got {f!r}",
                "strategy.frequency_hz",
                f,
            )
        z = self.zeta
        if z is not None and not (_is_number(z) and 0 <= z < 1):
            raise InvalidConfig(
                f"strategy.zeta must be a number in [0, 1) (or absent: the damping of the "
                f"arm's first mode), got {z!r}",
                "strategy.zeta",
                z,
            )

    def tuning(self, built: BuiltArm, q0: FloatArray) -> tuple[float, float]:
        """The (omega [rad/s], zeta) the shaper is tuned to on this arm at ``q0``."""
        from flexarm.shaping import first_mode

        return self.tuned(lambda: first_mode(built, q0), built.model.n_f)

    def tuned(self, first: Callable[[], tuple[float, float]], n_f: int) -> tuple[float, float]:
        """The (omega [rad/s], zeta) the shaper is tuned to.

        ``frequency_hz`` and ``zeta`` where given, the rest from ``first()`` (the arm's first
        mode at its start; not called when both are given, or the frequency is and the arm
        has no modes, ``n_f = 0``).
        """
        if self.frequency_hz is not None and (self.zeta is not None or n_f == 0):
            return 2.0 * math.pi * float(self.frequency_hz), float(self.zeta or 0.0)
        omega, zeta = first()
        if self.frequency_hz is not None:
            omega = 2.0 * math.pi * float(self.frequency_hz)
        if self.zeta is not None:
            zeta = float(self.zeta)
        return omega, zeta

    def shaper_design(self, built: BuiltArm, q0: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The shaper's ``(delays [s], amplitudes)`` on this arm at its start ``q0``."""
        return self.designed(*self.tuning(built, q0))

    def designed(self, omega: float, zeta: float) -> tuple[FloatArray, FloatArray]:
        """The shaper's ``(delays [s], amplitudes)`` tuned to ``(omega [rad/s], zeta)``.

        The design is also recorded for :meth:`params` (the Result's ``strategy_params``).
        """
        from flexarm.shaping import design

        delays, amplitudes = design(self.shaper, omega, zeta)
        object.__setattr__(
            self,
            "_design",
            {
                "shaper": self.shaper,
                "tuned_frequency_hz": omega / (2.0 * math.pi),
                "tuned_zeta": zeta,
                "delays_s": [float(x) for x in delays],
                "amplitudes": [float(x) for x in amplitudes],
            },
        )
        return delays, amplitudes

    def params(self) -> dict[str, Any]:
        """The parameters, and the designed shaper once :meth:`shaper_design` has run."""
        out = super().params()
        out.update(getattr(self, "_design", {"shaper": self.shaper}))
        return out


@register
@dataclass(frozen=True)
class ZVShaper(ShaperStrategy):
    """Pseudo-inverse on a ZV-shaped command: delay half a period of the first mode."""

    name: ClassVar[str] = "zv_shaper"
    description: ClassVar[str] = (
        "baseline: pseudo-inverse on a ZV-shaped command (first mode at the start)"
    )
    shaper: ClassVar[str] = "zv"


@register
@dataclass(frozen=True)
class ZVDShaper(ShaperStrategy):
    """Pseudo-inverse on a ZVD-shaped command: delay one period of the first mode."""

    name: ClassVar[str] = "zvd_shaper"
    description: ClassVar[str] = (
        "baseline: pseudo-inverse on a ZVD-shaped command (first mode at the start)"
    )
    shaper: ClassVar[str] = "zvd"


__all__ = ["ShaperStrategy", "ZVDShaper", "ZVShaper"]

"""Spatial runs side by side: the verdict ``flexarm spatial-run`` prints first.

Each run's residual tip vibration (``SpatialResult.summary()["residual_deflection"]``, the
largest tip deflection after the motion end) is compared with the reference's: the first run
that completed (a run that stopped has no residual), with its peak joint speed, peak torque,
tracking error and, for a pose task, its orientation error beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

__all__ = ["reference", "verdict_lines"]


def reference(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """The run the others are compared with: the first that completed (else the first)."""
    names = list(summaries)
    return next((n for n in names if summaries[n]["status"] == "completed"), names[0])


def _versus(res: float, base: float, ref: str) -> str:
    """How a residual compares with the reference's, as the verdict says it."""
    if not (math.isfinite(res) and math.isfinite(base)):
        return ""
    if res == base:
        return f" (as {ref})"
    if 0.0 < res < 1.1 * base and base < 1.1 * res:  # within 10 %: a percentage, not "1x"
        pct = 100.0 * (res / base - 1.0)
        return f" ({abs(pct):.2g} % {'lower' if pct < 0 else 'higher'} than {ref})"
    if res == 0.0 or base > res:
        return f" ({base / res:.3g}x lower than {ref})" if res > 0 else (
            f" (none: {ref} leaves {base * 1e3:.3g} mm)"
        )  # fmt: skip
    return f" ({res / base:.3g}x higher than {ref})" if base > 0 else f" ({ref} leaves none)"


def verdict_lines(
    summaries: Mapping[str, Mapping[str, Any]], reasons: Mapping[str, str]
) -> list[str]:
    """The verdict: one line per run, in the order given.

    Each line gives the run's status, its residual tip vibration against the :func:`reference`
    run's, its peak joint speed [deg/s], peak torque [N m], tracking error [m] (and orientation
    error [deg]).

    Args:
        summaries: each run's ``SpatialResult.summary()``, by strategy name.
        reasons: why each run stopped (``SpatialResult.reason``; read only for a run that did
            not complete).
    """
    ref = reference(summaries)
    base = summaries[ref]["residual_deflection"]
    lines = []
    for name, sm in summaries.items():
        if sm["status"] == "completed":
            vs = "" if name == ref else _versus(sm["residual_deflection"], base, ref)
            vib = f"residual tip vibration {sm['residual_deflection'] * 1e3:.3g} mm{vs}"
        else:
            vib = f"{reasons[name]}, no residual vibration"
        head = f"{name}: {sm['status']}"
        if "plan_status" in sm:  # a plan (flexarm.spatial.optimal): is it one?
            b = sm["plan_bound_rad_s"]
            bound = f"joint speeds <= {math.degrees(b):.4g} deg/s" if math.isfinite(b) else (
                "no speed bound")  # fmt: skip
            rest = ", joints at rest at the motion's end" if sm.get("plan_rest") else ""
            head += f" ({sm['plan_status']} plan: {bound}{rest})"
            if sm["plan_status"] != "feasible":
                head += f", it breaks {sm['plan_violation']}"
        line = (
            f"{head}, {vib}, peak joint speed "
            f"{math.degrees(sm['peak_joint_speed']):.3g} deg/s, peak torque "
            f"{sm['peak_torque']:.3g} N m, tracking error {sm['max_tracking_error']:.2g} m"
        )
        if "max_orientation_error" in sm:
            line += f", orientation error {math.degrees(sm['max_orientation_error']):.2g} deg"
        lines.append(line)
    return lines

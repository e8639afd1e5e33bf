"""What the studies share: one config per strategy, the runs, and the comparison row of a run.

:func:`strategy_config` swaps a config's strategy (the parameters that apply carried over),
:func:`run_strategies` runs a config under several strategies, and :func:`row_of` /
:func:`table` turn results into the comparison table of ``flexarm compare`` (also the rows of
``optimal``'s plans and of sweeps).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from flexarm import outputs
from flexarm._validate import suggest
from flexarm.config import apply_overrides, from_dict, to_dict
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.metrics import summarize
from flexarm.outputs import arm_of
from flexarm.results import Result
from flexarm.spec import Config
from flexarm.strategies import available, swap

ProgressFactory = Callable[[str], Callable[[float], None]]

#: The reference every other strategy is held against.
REFERENCE = "pseudoinverse"

#: Table columns: key, header (with unit), "lower" or "higher" is better (None: not ranked).
COLUMNS: tuple[tuple[str, str, str | None], ...] = (
    ("status", "status", None),
    ("max_ee_mm", "max EE vibration [mm]", "lower"),
    ("rms_ee_mm", "RMS EE vibration [mm]", "lower"),
    ("residual_mm", "residual after motion [mm]", "lower"),
    ("locked_residual_mm", "residual if locked [mm]", "lower"),
    ("max_err_nominal_mm", "nominal tracking [mm]", "lower"),
    ("max_err_actual_mm", "actual tracking [mm]", "lower"),
    ("peak_qd_deg_s", "peak joint speed [deg/s]", "lower"),
    ("rms_qd_deg_s", "RMS joint speed [deg/s]", "lower"),
    ("qd_after_1s_deg_s", "joint speed 1 s after [deg/s]", "lower"),
    ("qd_final_deg_s", "final joint speed [deg/s]", "lower"),
    ("motion_end_s", "motion end [s]", "lower"),
    ("min_manipulability_m2", "min manipulability [m^2]", "higher"),
    ("peak_tau_Nm", "peak torque [N m]", "lower"),
    ("limit", "limit hit", None),
    ("replay_open_mm", "open-loop replay drift [mm]", "lower"),
    ("replay_closed_mm", "closed-loop replay deviation [mm]", "lower"),
    ("wall_s", "wall time [s]", None),
)

#: What each ranked column measures, for the report's sentences.
MEANING: dict[str, str] = {
    "max_ee_mm": "peak end-effector vibration",
    "rms_ee_mm": "RMS end-effector vibration",
    "residual_mm": "residual vibration after the motion",
    "locked_residual_mm": "residual vibration if the joints were locked at the end",
    "max_err_nominal_mm": "nominal tracking",
    "max_err_actual_mm": "actual (deformed) tracking",
    "peak_qd_deg_s": "peak joint speed",
    "rms_qd_deg_s": "RMS joint speed",
    "qd_after_1s_deg_s": "joints at rest one second after the task",
    "qd_final_deg_s": "joints at rest at the end of the run",
    "motion_end_s": "motion end (an input shaper delays it)",
    "min_manipulability_m2": "minimum manipulability",
    "peak_tau_Nm": "peak joint torque",
    "replay_open_mm": "open-loop plant replay (the torques of eq. (10) on the plant)",
    "replay_closed_mm": "closed-loop plant replay (the same with the joint servo)",
}


#: Registered strategies left out of the default list: ``planned`` needs the coefficients of
#: ``flexarm optimal`` (with none it is the pseudo-inverse again), ``plan_feedback`` a plan too.
NOT_BY_DEFAULT: tuple[str, ...] = ("planned", "plan_feedback")


def default_strategies() -> list[str]:
    """Every registered strategy (but :data:`NOT_BY_DEFAULT`), the reference first."""
    names = sorted(n for n in available() if n not in NOT_BY_DEFAULT)
    return [REFERENCE, *[n for n in names if n != REFERENCE]] if REFERENCE in names else names


def strategy_config(cfg: Config, name: str, overrides: Sequence[str] = ()) -> Config:
    """``cfg`` with its strategy swapped to ``name`` (the parameters that apply kept)."""
    d = to_dict(cfg)
    d["strategy"] = swap(d.get("strategy", {}), name)
    return from_dict(apply_overrides(d, list(overrides)), source=cfg.source, text=cfg.text)


def locked_residual(result: Result, row: int) -> float:
    """End-effector vibration amplitude [m] if the joints were locked at sample ``row``.

    :func:`flexarm.outputs.locked_residual` at the result's stored state.
    """
    model = arm_of(result).model
    q, phi, phid = (np.asarray(result[k][row], dtype=float) for k in ("q", "phi", "phid"))
    return outputs.locked_residual(model, q, phi, np.asarray(phid))


def row_of(result: Result, wall: float) -> dict[str, Any]:
    """The comparison table's row of one result (SI converted to the headers' units)."""
    s = summarize(result)
    v, tr, mo, ef, run = (s[k] for k in ("vibration", "tracking", "mobility", "effort", "run"))
    t = result.time
    me = result.motion_end
    k_end = int(np.searchsorted(t, me - 1e-9 * max(1.0, me)))
    locked = locked_residual(result, k_end) if k_end < t.size else math.nan
    after = t >= me + 1.0 - 1e-9
    qd = np.abs(np.asarray(result["qd"], dtype=float))
    qd_after = float(np.degrees(qd[after].max())) if after.any() else math.nan
    status = result.status
    limit = str(run["limit_exceeded"] or (run["stop_reason"] if status == "limit exceeded" else ""))
    stop = run["stop_time_s"]
    return {
        "status": status if status == "completed" else f"{status} at {stop:.4g} s",
        "completed": status == "completed",
        "max_ee_mm": 1e3 * v["max_ee_deflection_m"],
        "rms_ee_mm": 1e3 * v["rms_ee_deflection_m"],
        "residual_mm": 1e3 * v["residual_vibration_m"],
        "locked_residual_mm": 1e3 * locked,
        "max_err_nominal_mm": 1e3 * tr["max_err_nominal_m"],
        "max_err_actual_mm": 1e3 * tr["max_err_actual_m"],
        "peak_qd_deg_s": mo["peak_qd_deg_s"],
        "peak_qd_time_s": mo["peak_qd_time_s"],
        "peak_joint": math.nan if mo["peak_joint"] is None else float(mo["peak_joint"]),
        "rms_qd_deg_s": mo["rms_qd_norm_deg_s"],
        "qd_after_1s_deg_s": qd_after,
        "qd_final_deg_s": float(np.degrees(qd[-1].max())) if t.size else math.nan,
        "motion_end_s": me,
        "min_manipulability_m2": mo["min_manipulability_m2"],
        "peak_tau_Nm": ef["peak_tau_Nm"],
        "limit": limit,
        "wall_s": wall,
    }


def run_strategies(
    cfg: Config,
    strategies: Sequence[str] | None = None,
    overrides: Sequence[str] = (),
    progress: ProgressFactory | None = None,
) -> tuple[dict[str, Result], dict[str, float], dict[str, str]]:
    """Run ``cfg`` under each strategy.

    Returns:
        ``(results, wall times [s], skipped)``: the results by strategy name, their wall
        times, and the strategies that do not apply to this arm with the reason (e.g.
        ``task_priority`` on an arm with one redundant joint).

    Raises:
        InvalidConfig: an unknown strategy name (listing the valid ones).
    """
    from flexarm.runner import run_config

    names = list(strategies) if strategies else default_strategies()
    valid = available()
    for name in names:
        if name not in valid:
            hint = suggest(name, valid, "{!r}")
            raise InvalidConfig(
                f"--strategies: {name!r} is not a strategy{hint}; valid: "
                f"{', '.join(sorted(valid))}",
                "strategies",
                name,
            )
    results: dict[str, Result] = {}
    walls: dict[str, float] = {}
    skipped: dict[str, str] = {}
    for name in names:
        try:
            c = strategy_config(cfg, name, overrides)
            cb = progress(name) if progress else None
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                results[name] = run_config(c, progress=cb, case_label=name)
            walls[name] = time.perf_counter() - t0
        except InvalidConfig as error:
            if strategies:  # asked for by name: the user must see why it cannot run
                raise
            skipped[name] = str(error)
    return results, walls, skipped


def table(results: dict[str, Result], walls: dict[str, float]) -> pd.DataFrame:
    """The comparison table, one row per strategy (index: the strategy name)."""
    rows = {name: row_of(r, walls.get(name, math.nan)) for name, r in results.items()}
    return pd.DataFrame.from_dict(rows, orient="index")


__all__ = [
    "COLUMNS",
    "MEANING",
    "NOT_BY_DEFAULT",
    "REFERENCE",
    "ProgressFactory",
    "default_strategies",
    "locked_residual",
    "row_of",
    "run_strategies",
    "strategy_config",
    "table",
]

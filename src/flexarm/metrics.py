"""Scalar metrics of a :class:`~flexarm.results.Result`: vibration, tracking, mobility, effort.

:func:`summarize` reduces a result to a nested dict of plain Python values (floats, ints, str,
bool, lists, dicts; missing values are ``float("nan")``), :func:`save_summary` writes it as
strict JSON (NaN -> ``null``) and :func:`compare` tabulates the headline numbers of several
cases.  All values are SI unless the key says otherwise (``_deg_s``).

Conventions:
    * "max" is the largest absolute value over the samples; "RMS" is the time-weighted
      (trapezoidal) root mean square over the stored samples, ``sqrt(int x^2 dt / (t1 - t0))``.
    * End-effector vibration is the norm of ``deflection_ee = x_actual - x_nominal``.
    * Residual values are taken over the samples with ``t > motion_end`` (strictly, with a
      1e-9 relative tolerance so that rounding of ``k dt`` does not matter; NaN if there is
      none, e.g. when a run diverged before the motion ended).
    * The "overall" tip-deflection values are those of the worst flexible link.
    * NaN samples (diagnostics a strategy does not compute) are ignored; a quantity with no
      finite sample is NaN.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from flexarm._io import atomic_write_text
from flexarm.results import Result

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["compare", "save_summary", "summarize", "summary_to_json", "to_jsonable"]

NAN = math.nan


# --------------------------------------------------------------------------------------------
# NaN-safe reductions (no RuntimeWarning on all-NaN / empty input)
# --------------------------------------------------------------------------------------------
def _f(x: Any) -> float:
    """Plain float (NaN for None / non-finite-convertible)."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return NAN


def _finite(a: ArrayLike) -> np.ndarray:
    a = np.asarray(a, dtype=float).ravel()
    ok = np.isfinite(a)
    return a if ok.all() else a[ok]  # a run's outputs are mostly finite: no copy then


def _max(a: ArrayLike) -> float:
    v = _finite(a)
    return float(v.max()) if v.size else NAN


def _min(a: np.ndarray) -> float:
    v = _finite(a)
    return float(v.min()) if v.size else NAN


def _median(a: np.ndarray) -> float:
    v = _finite(a)
    return float(np.median(v)) if v.size else NAN


def _arg_extreme(a: np.ndarray, pick: Any, fill: float) -> int | None:
    """``pick`` (np.argmax / np.argmin) over the finite values of ``a``; None if there is none."""
    a = np.asarray(a, dtype=float)
    ok = np.isfinite(a)
    if ok.all():
        return int(pick(a))
    if not ok.any():
        return None
    return int(pick(np.where(ok, a, fill)))


def _argmax(a: np.ndarray) -> int | None:
    """Index of the largest finite value (first one), None if there is none."""
    return _arg_extreme(a, np.argmax, -np.inf)


def _argmin(a: np.ndarray) -> int | None:
    """Index of the smallest finite value (first one), None if there is none."""
    return _arg_extreme(a, np.argmin, np.inf)


def _rms(t: np.ndarray, a: np.ndarray) -> float:
    """Trapezoidal time-weighted RMS of ``a`` over ``t``, ignoring non-finite samples."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    ok = np.isfinite(a)
    if not ok.all():
        t, a = t[ok], a[ok]
    if a.size == 0:
        return NAN
    if a.size == 1 or t[-1] <= t[0]:
        return float(np.sqrt(np.mean(a**2)))
    return float(np.sqrt(np.trapezoid(a**2, t) / (t[-1] - t[0])))


def _at(a: np.ndarray, i: int | None) -> float:
    return NAN if i is None else _f(np.asarray(a, dtype=float)[i])


def _int_or_none(x: float) -> int | None:
    return None if not math.isfinite(x) else int(round(x))


def _ratio(a: float, b: float) -> float:
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0.0:
        return NAN
    return a / b


# --------------------------------------------------------------------------------------------
# summary
# --------------------------------------------------------------------------------------------
def summarize(result: Result) -> dict[str, Any]:
    """Reduce a result to its scalar metrics.

    Args:
        result: a validated result.

    Returns:
        ``{"case", "vibration", "tracking", "mobility", "effort", "run"}``; see the module
        docstring for conventions and ``docs/results.md`` for every key.  Missing values are
        ``float("nan")`` (``null`` once written by :func:`save_summary`).
    """
    result.compute(("kinematics", "torques", "modal", "jacobian"))  # together: shared work
    a = result.attrs
    t = result.time
    motion_end = _f(a["motion_end"])
    # strictly after motion_end; the tolerance keeps a sample at motion_end (up to rounding of
    # k * dt) out of the residual window
    after = t > motion_end + 1e-9 * max(1.0, abs(motion_end))

    # -- vibration ----------------------------------------------------------------------------
    links: dict[str, dict[str, Any]] = {}
    tip = np.abs(np.asarray(result["tip_deflection"], dtype=float))
    names = list(dict.fromkeys(str(f).rsplit(".mode", 1)[0] for f in result.labels("flex")))
    for k, n in enumerate(result.labels("flink")):
        d = tip[:, k]
        links[f"link{int(n)}"] = {
            "name": names[k] if k < len(names) else f"link{int(n)}",  # the model file's
            "max_tip_deflection_m": _max(d),
            "rms_tip_deflection_m": _rms(t, d),
            "residual_tip_deflection_m": _max(d[after]) if after.any() else NAN,
        }
    ee = np.linalg.norm(np.asarray(result["deflection_ee"], dtype=float), axis=1)
    vibration = {
        "links": links,
        "max_tip_deflection_m": _max([v["max_tip_deflection_m"] for v in links.values()]),
        "rms_tip_deflection_m": _max([v["rms_tip_deflection_m"] for v in links.values()]),
        "residual_tip_deflection_m": _max([v["residual_tip_deflection_m"] for v in links.values()]),
        "max_ee_deflection_m": _max(ee),
        "rms_ee_deflection_m": _rms(t, ee),
        "residual_vibration_m": _max(ee[after]) if after.any() else NAN,
        "n_samples_after_motion_end": int(after.sum()),
    }

    # -- tracking -----------------------------------------------------------------------------
    tracking: dict[str, float] = {}
    for key, var in (("nominal", "err_nominal"), ("actual", "err_actual")):
        e = np.abs(np.asarray(result[var], dtype=float))
        tracking[f"max_err_{key}_m"] = _max(e)
        tracking[f"rms_err_{key}_m"] = _rms(t, e)
        tracking[f"final_err_{key}_m"] = _f(e[-1]) if e.size else NAN

    # -- mobility -----------------------------------------------------------------------------
    qd = np.abs(np.asarray(result["qd"], dtype=float))
    joint_labels = result.labels("joint")
    joints: dict[str, dict[str, float]] = {}
    best_j, best_v, best_i = None, -np.inf, None
    for k, j in enumerate(joint_labels):
        i = _argmax(qd[:, k])
        v = _at(qd[:, k], i)
        joints[f"joint{int(j)}"] = {
            "peak_qd_rad_s": v,
            "peak_qd_deg_s": math.degrees(v),
            "peak_qd_time_s": _at(t, i),
            "rms_qd_rad_s": _rms(t, qd[:, k]),
        }
        if i is not None and v > best_v:
            best_j, best_v, best_i = int(j), v, i
    manip = np.asarray(result["manipulability"], dtype=float)
    smin = np.asarray(result["sigma_min"], dtype=float)
    i_mm, i_sm = _argmin(manip), _argmin(smin)
    peak_v = best_v if best_i is not None else NAN
    rms_norm = _rms(t, np.linalg.norm(qd, axis=1)) if qd.size else NAN
    mobility = {
        "joints": joints,
        "peak_joint": best_j,
        "peak_qd_rad_s": peak_v,
        "peak_qd_deg_s": math.degrees(peak_v),
        "peak_qd_time_s": _at(t, best_i),
        "rms_qd_norm_rad_s": rms_norm,
        "rms_qd_norm_deg_s": math.degrees(rms_norm),
        "min_manipulability_m2": _at(manip, i_mm),
        "time_of_min_manipulability_s": _at(t, i_mm),
        "min_sigma_min": _at(smin, i_sm),
        "time_of_min_sigma_min_s": _at(t, i_sm),
    }

    # -- effort -------------------------------------------------------------------------------
    tau = np.asarray(result["tau"], dtype=float)
    ejoints: dict[str, dict[str, float]] = {}
    for k, j in enumerate(joint_labels):
        ejoints[f"joint{int(j)}"] = {
            "peak_tau_Nm": _max(np.abs(tau[:, k])),
            "rms_tau_Nm": _rms(t, tau[:, k]),
        }
    peaks = [v["peak_tau_Nm"] for v in ejoints.values()]
    k_tau = _argmax(np.asarray(peaks, dtype=float)) if peaks else None
    effort = {
        "joints": ejoints,
        "peak_tau_Nm": _max(peaks),
        "peak_tau_joint": None if k_tau is None else int(joint_labels[k_tau]),
    }

    # -- run ----------------------------------------------------------------------------------
    coupling = np.asarray(result["coupling"], dtype=float)
    try:
        params: Any = json.loads(a.get("strategy_params", "{}") or "{}")
    except json.JSONDecodeError:
        params = a.get("strategy_params", "")
    try:
        warns = json.loads(a.get("warnings", "[]") or "[]")
    except json.JSONDecodeError:
        warns = [str(a.get("warnings"))]
    med_c, med_s, med_m = _median(coupling), _median(smin), _median(manip)
    c_pk, s_pk, m_pk = _at(coupling, best_i), _at(smin, best_i), _at(manip, best_i)
    run = {
        "case_label": str(a.get("case_label", "")),
        "arm_name": str(a.get("arm_name", "")),
        "status": result.status,
        "stop_time_s": _f(a.get("stop_time")),
        "stop_reason": str(a.get("stop_reason", "")),
        "limit_exceeded": str(a.get("limit_exceeded", "")),
        "last_time_s": _f(t[-1]) if t.size else NAN,
        "n_steps": int(t.size),
        "wall_time_s": _f(a.get("wall_time_s")),
        "strategy": str(a.get("strategy", "")),
        "strategy_params": params,
        "scheme": str(a.get("scheme", "")),
        "dt_s": _f(a.get("dt")),
        "t_end_s": _f(a.get("t_end")),
        "motion_end_s": motion_end,
        "flexarm_version": str(a.get("flexarm_version", "")),
        "eps2_ineffective": bool(int(a.get("eps2_ineffective", 0))),
        "max_rank_A": _int_or_none(_max(result["rank_A"])),
        "max_rank_Q": _int_or_none(_max(result["rank_Q"])),
        "min_coupling": _min(coupling),
        "median_coupling": med_c,
        "median_sigma_min": med_s,
        "median_manipulability_m2": med_m,
        "max_residual": _max(np.abs(np.asarray(result["residual"], dtype=float))),
        "at_peak_qd": {
            "time_s": _at(t, best_i),
            "joint": best_j,
            "coupling": c_pk,
            "sigma_min": s_pk,
            "manipulability_m2": m_pk,
            "coupling_over_median": _ratio(c_pk, med_c),
            "sigma_min_over_median": _ratio(s_pk, med_s),
            "manipulability_over_median": _ratio(m_pk, med_m),
        },
        "warnings": [str(w) for w in warns] if isinstance(warns, list) else [str(warns)],
    }
    return {
        "case": result.name,
        "vibration": vibration,
        "tracking": tracking,
        "mobility": mobility,
        "effort": effort,
        "run": run,
    }


# --------------------------------------------------------------------------------------------
# JSON
# --------------------------------------------------------------------------------------------
def to_jsonable(obj: Any) -> Any:
    """Copy of ``obj`` with numpy scalars/arrays made Python and non-finite floats -> None."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def summary_to_json(summary: dict[str, Any], indent: int = 2) -> str:
    """Strict JSON text of a summary (NaN/inf written as ``null``).

    Args:
        summary: output of :func:`summarize` (or a dict of them).
        indent: JSON indentation.

    Returns:
        JSON text ending with a newline.
    """
    return json.dumps(to_jsonable(summary), indent=indent, allow_nan=False) + "\n"


def save_summary(summary: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """Write a summary as strict JSON, atomically (the parent directory is created).

    Args:
        summary: output of :func:`summarize` (or a dict of them).
        path: destination ``.json`` file.

    Returns:
        The destination path.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(p, summary_to_json(summary))


# --------------------------------------------------------------------------------------------
# comparison table
# --------------------------------------------------------------------------------------------
#: Headline columns of :func:`compare`: (column, section, key).
HEADLINE: tuple[tuple[str, str, str], ...] = (
    ("max_ee_deflection_m", "vibration", "max_ee_deflection_m"),
    ("rms_ee_deflection_m", "vibration", "rms_ee_deflection_m"),
    ("residual_vibration_m", "vibration", "residual_vibration_m"),
    ("max_tip_deflection_m", "vibration", "max_tip_deflection_m"),
    ("max_err_nominal_m", "tracking", "max_err_nominal_m"),
    ("max_err_actual_m", "tracking", "max_err_actual_m"),
    ("peak_qd_deg_s", "mobility", "peak_qd_deg_s"),
    ("peak_joint", "mobility", "peak_joint"),
    ("peak_qd_time_s", "mobility", "peak_qd_time_s"),
    ("min_manipulability_m2", "mobility", "min_manipulability_m2"),
    ("min_sigma_min", "mobility", "min_sigma_min"),
    ("peak_tau_Nm", "effort", "peak_tau_Nm"),
    ("status", "run", "status"),
    ("stop_time_s", "run", "stop_time_s"),
)


def compare(summaries: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per case with the headline numbers (SI units, in the column names).

    Args:
        summaries: ``{case label: summarize(result)}``.

    Returns:
        DataFrame indexed by case label (index name ``"case"``) with the :data:`HEADLINE`
        columns; missing values are NaN / None.
    """
    import pandas as pd  # imported where a table is made: a summary needs none

    rows = []
    for label, s in summaries.items():
        row: dict[str, Any] = {"case": label}
        for col, section, key in HEADLINE:
            row[col] = s.get(section, {}).get(key)
        rows.append(row)
    df = pd.DataFrame(rows, columns=["case"] + [c for c, _, _ in HEADLINE])
    return df.set_index("case")

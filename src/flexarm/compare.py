"""`flexarm compare`: several strategies on one arm and task, one table, overlays, a verdict.

Every strategy runs on the same arm, initial state, task and scheme (its parameters from the
model file where they apply, :func:`flexarm.strategies.applicable_params`).  The table holds,
per strategy: status, end-effector vibration (max, RMS, residual after the motion, and the
residual the arm would keep if its joints were locked at the end of the motion), nominal and
actual tracking, peak and RMS joint speed, joints still moving one second after the motion,
minimum manipulability, peak torque, the limit hit and the wall time; with ``replay=True`` also
each run's plant replay (:mod:`flexarm.replay`): how far the actual end-effector drifts from the
plan when the run's torques of eq. (10) drive the full plant, open loop and with the joint
servo.  The report's sentences are computed from that table: which strategy wins on what, which
raise the vibration above the plain pseudo-inverse's, which diverged (their metrics cover the
run up to the stop and are marked so).

This module is an edge (it imports plotting); the core never imports it.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from flexarm.config import apply_overrides, from_dict, to_dict
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.metrics import summarize
from flexarm.results import Result, atomic_path, atomic_write_text
from flexarm.spec import Config
from flexarm.strategies import applicable_params, available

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
#: ``flexarm optimal`` (with none it is the pseudo-inverse again).
NOT_BY_DEFAULT: tuple[str, ...] = ("planned",)


def default_strategies() -> list[str]:
    """Every registered strategy (but :data:`NOT_BY_DEFAULT`), the reference first."""
    names = sorted(n for n in available() if n not in NOT_BY_DEFAULT)
    return [REFERENCE, *[n for n in names if n != REFERENCE]] if REFERENCE in names else names


def strategy_config(cfg: Config, name: str, overrides: Sequence[str] = ()) -> Config:
    """``cfg`` with its strategy swapped to ``name`` (the parameters that apply kept)."""
    d = to_dict(cfg)
    params = {k: v for k, v in d.get("strategy", {}).items() if k != "name"}
    d["strategy"] = {"name": name, **applicable_params(name, params)}
    return from_dict(apply_overrides(d, list(overrides)), source=cfg.source, text=cfg.text)


def locked_residual(result: Result, row: int) -> float:
    """End-effector vibration amplitude [m] if the joints were locked at sample ``row``.

    With the joints locked the links vibrate freely in the locked-arm modes: each mode keeps
    the amplitude ``sqrt(eta_i^2 + (eta'_i / omega_i)^2)`` of its state (damping neglected, so
    this bounds the residual from above), and moves the end-effector by ``|J_delta P_i|`` per
    unit; the amplitudes add in the worst case.
    """
    from flexarm.config import loads
    from flexarm.dynamics import dynamics
    from flexarm.kinematics import chain
    from flexarm.modal import modes
    from flexarm.runner import build_cached

    built = build_cached(loads(str(result.ds.attrs["config_toml"])).arm)
    model = built.model
    nq, nf = model.n_q, model.n_f
    if nf == 0:
        return 0.0
    ds = result.ds
    psi = np.concatenate((ds["q"].values[row], ds["phi"].values[row]))
    psid = np.concatenate((np.zeros(nq), ds["phid"].values[row]))
    M = dynamics(model, psi, np.zeros_like(psi)).M[nq:, nq:]
    omega, P = modes(M, model.K)
    eta = P.T @ M @ psi[nq:]
    etad = P.T @ M @ psid[nq:]
    amp = np.sqrt(eta**2 + (etad / omega) ** 2)
    Jd = chain(model, psi, np.zeros_like(psi)).A[-1][:, nq:]
    return float(np.sum(np.linalg.norm(Jd @ P, axis=0) * amp))


def row_of(result: Result, wall: float) -> dict[str, Any]:
    """The comparison table's row of one result (SI converted to the headers' units)."""
    s = summarize(result)
    v, tr, mo, ef, run = (s[k] for k in ("vibration", "tracking", "mobility", "effort", "run"))
    t = result.time
    me = float(result.ds.attrs["motion_end"])
    k_end = int(np.searchsorted(t, me - 1e-9 * max(1.0, me)))
    locked = locked_residual(result, k_end) if k_end < t.size else math.nan
    after = t >= me + 1.0 - 1e-9
    qd = np.abs(np.asarray(result.ds["qd"].values, dtype=float))
    qd_after = float(np.degrees(qd[after].max())) if after.any() else math.nan
    status = result.status
    limit = str(run["stop_reason"]) if status == "limit exceeded" else ""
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
            import difflib

            close = difflib.get_close_matches(name, list(valid), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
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


def add_replay(
    df: pd.DataFrame, results: dict[str, Result], progress: ProgressFactory | None = None
) -> pd.DataFrame:
    """The table with each run's plant replay: max end-effector deviation [mm], both loops.

    A run that stopped early is replayed up to its stop (its row carries the dagger).
    """
    from flexarm.replay import replay

    out = df.copy()
    for key, closed in (("replay_open_mm", False), ("replay_closed_mm", True)):
        values = {}
        loop = "closed" if closed else "open"
        for name, r in results.items():
            cb = progress(f"{name}: replay, {loop} loop") if progress else None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                rp = replay(r, closed_loop=closed, progress=cb)
            values[name] = 1e3 * rp.metrics()["max_ee_error_m"]
        out[key] = pd.Series(values)
    return out


def _fmt(x: Any) -> str:
    if isinstance(x, str):
        return x
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return f"{x:.3g}"


def markdown_table(df: pd.DataFrame) -> str:
    """The table as Markdown; a stopped run's metrics carry a dagger (up to the stop)."""
    keys = [k for k, _, _ in COLUMNS if k in df.columns]
    head = ["strategy", *[h for k, h, _ in COLUMNS if k in keys]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, row in df.iterrows():
        cells = [f"`{name}`"]
        for k in keys:
            text = _fmt(row[k])
            if not row["completed"] and k not in ("status", "limit", "wall_s") and text != "n/a":
                text += " †"
            cells.append(text.replace("|", "/"))
        lines.append("| " + " | ".join(cells) + " |")
    if not df["completed"].all():
        lines.append("")
        lines.append("† the run stopped early: the value covers the run up to its stop only.")
    return "\n".join(lines)


def verdict(df: pd.DataFrame) -> list[str]:
    """The report's findings, each computed from the table."""
    out: list[str] = []
    done = df[df["completed"]]
    stopped = df[~df["completed"]]
    for name, row in stopped.iterrows():
        out.append(
            f"`{name}` did not complete: {row['status']}"
            + (f" ({row['limit']})." if row["limit"] else ".")
        )
    if done.empty:
        out.append("No strategy completed the run; nothing is ranked.")
        return out
    for key, _, better in COLUMNS:
        if better is None or key not in done.columns:
            continue
        col = pd.to_numeric(done[key], errors="coerce")
        col = col[np.isfinite(col)]
        if col.empty:
            continue
        best = col.idxmax() if better == "higher" else col.idxmin()
        ties = col[np.isclose(col, col[best], rtol=1e-3, atol=0)]
        who = ", ".join(f"`{n}`" for n in ties.index)
        out.append(f"Best {MEANING[key]}: {who} ({_fmt(col[best])} {_unit(key)}).")
    if REFERENCE in df.index and df.loc[REFERENCE, "completed"]:
        ref = df.loc[REFERENCE]
        for name, row in done.iterrows():
            if name == REFERENCE:
                continue
            worse = [
                f"{MEANING[k]} {_fmt(row[k])} vs {_fmt(ref[k])} {_unit(k)}"
                for k in ("max_ee_mm", "rms_ee_mm", "residual_mm")
                if _gt(row[k], ref[k])
            ]
            if worse:
                out.append(
                    f"`{name}` raises the vibration above the plain pseudo-inverse's: "
                    + "; ".join(worse)
                    + "."
                )
            elif all(_lt(row[k], ref[k]) for k in ("max_ee_mm", "rms_ee_mm")):
                ratio = row["rms_ee_mm"] / ref["rms_ee_mm"] if ref["rms_ee_mm"] > 0 else math.nan
                out.append(
                    f"`{name}` lowers the RMS end-effector vibration to {_fmt(100 * ratio)} % of "
                    f"the pseudo-inverse's at a peak joint speed of {_fmt(row['peak_qd_deg_s'])} "
                    f"deg/s (pseudo-inverse: {_fmt(ref['peak_qd_deg_s'])} deg/s)."
                )
    if "replay_open_mm" in done.columns and "replay_closed_mm" in done.columns:
        o = pd.to_numeric(done["replay_open_mm"], errors="coerce")
        c = pd.to_numeric(done["replay_closed_mm"], errors="coerce")
        if np.isfinite(o).any() and np.isfinite(c).any():
            from flexarm.replay import Gains

            servo = Gains()
            out.append(
                f"Plant replay of the completed runs (their torques of eq. (10) on the full "
                f"plant): open loop the actual end-effector drifts {_fmt(o.min())} to "
                f"{_fmt(o.max())} mm from the plans (the scheme's discretisation error, carried "
                f"on by the free joints); with the joint servo ({servo.frequency_hz:g} Hz, "
                f"damping ratio {servo.damping_ratio:g}) it stays within {_fmt(c.max())} mm."
            )
    moving = done[pd.to_numeric(done["qd_after_1s_deg_s"], errors="coerce") > 1.0]
    for name, row in moving.iterrows():
        out.append(
            f"`{name}` leaves the joints moving after the task: "
            f"{_fmt(row['qd_after_1s_deg_s'])} deg/s one second after the motion ends."
        )
    return out


def _gt(a: Any, b: Any) -> bool:
    return bool(np.isfinite(a) and np.isfinite(b) and a > b * (1 + 1e-3))


def _lt(a: Any, b: Any) -> bool:
    return bool(np.isfinite(a) and np.isfinite(b) and a < b * (1 - 1e-3))


def _unit(key: str) -> str:
    header = dict((k, h) for k, h, _ in COLUMNS)[key]
    return header[header.rfind("[") + 1 : -1] if "[" in header else ""


@dataclass
class Comparison:
    """What :func:`compare` computed and wrote."""

    results: dict[str, Result]
    table: pd.DataFrame
    findings: list[str]
    skipped: dict[str, str]
    files: list[Path]


def compare(
    cfg: Config,
    strategies: Sequence[str] | None = None,
    out_dir: str | Path | None = None,
    overrides: Sequence[str] = (),
    progress: ProgressFactory | None = None,
    save_results: bool = False,
    optimal: bool = False,
    replay: bool = False,
) -> Comparison:
    """Run the strategies on one arm and task; write the table, overlays and ``compare.md``.

    Args:
        cfg: the arm, task and settings (its strategy is replaced by each in turn).
        strategies: names (default: every registered strategy that applies to the arm).
        out_dir: where to write ``compare.csv``, ``compare.md`` and ``figures/`` (None:
            nothing is written).
        overrides: ``key=value`` overrides applied to every run.
        progress: ``progress(label)`` returns a callback taking the completed fraction.
        save_results: also write each run's NetCDF (``<strategy>.nc``).
        optimal: add a row ``optimal``: the self-motion optimised over the whole motion
            (:func:`flexarm.optimal.optimise`, residual objective, the pseudo-inverse's peak
            joint speed as the bound, the joints at rest at the end).
        replay: add the columns ``replay_open_mm`` and ``replay_closed_mm``: the largest
            distance [mm] of the actual end-effector from the plan when each run's torques
            of eq. (10) drive the full plant, open loop and with the default joint servo
            (:func:`flexarm.replay.replay`; seconds per run and loop).

    Returns:
        A :class:`Comparison`.
    """
    results, walls, skipped = run_strategies(cfg, strategies, overrides, progress)
    if optimal:
        from flexarm.config import apply_overrides, from_dict, to_dict
        from flexarm.optimal import optimise

        base = from_dict(apply_overrides(to_dict(cfg), list(overrides)), source=cfg.source)
        cb = progress("optimal") if progress else None
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)
            plan = optimise(base, rest=True)
        if cb is not None:
            cb(1.0)
        results["optimal"] = plan.result
        walls["optimal"] = time.perf_counter() - t0
    df = table(results, walls)
    if replay:
        df = add_replay(df, results, progress)
    findings = verdict(df)
    files: list[Path] = []
    if out_dir is not None:
        from flexarm.plotting import plot_comparison, save_figure

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        with atomic_path(out / "compare.csv") as tmp:
            df.drop(columns=["completed"]).to_csv(tmp, index_label="strategy")
        files.append(out / "compare.csv")
        fig = save_figure(plot_comparison(results), out / "figures" / "compare.png")
        files.append(fig)
        if save_results:
            for name, r in results.items():
                files += list(r.save(out, name).values())
        arm = cfg.arm.name or Path(cfg.source).stem or "arm"
        lines = [
            f"# flexarm compare: {arm}",
            "",
            f"{len(results)} strategies on the same arm, task and scheme "
            f"(`{cfg.simulation.scheme}`, dt = {cfg.simulation.dt:g} s).",
            "",
            markdown_table(df),
            "",
            "## Findings",
            "",
            *[f"- {s}" for s in findings],
            "",
            f"![comparison](figures/{fig.name})",
            "",
        ]
        if skipped:
            lines += ["## Not applicable to this arm", ""]
            lines += [f"- `{n}`: {why}" for n, why in skipped.items()]
            lines.append("")
        files.append(atomic_write_text(out / "compare.md", "\n".join(lines)))
    return Comparison(results, df, findings, skipped, files)


__all__ = [
    "COLUMNS",
    "Comparison",
    "add_replay",
    "compare",
    "locked_residual",
    "markdown_table",
    "table",
    "verdict",
]

"""`flexarm compare`: several strategies on one arm and task, one table, overlays, a verdict.

Every strategy runs on the same arm, initial state, task and scheme (its parameters from the
model file where they apply, :func:`flexarm.strategies.applicable_params`).  The table holds,
per strategy: status, end-effector vibration (max, RMS, residual after the motion, and the
residual the arm would keep if its joints were locked at the end of the motion), nominal and
actual tracking, peak and RMS joint speed, joints still moving one second after the motion,
minimum manipulability, peak torque, the limit hit and the wall time; with ``replay=True`` also
each run's plant replay (:mod:`flexarm.studies.replay`): how far the actual end-effector
drifts from the plan when the run's torques of eq. (10) drive the full plant, open loop and with
the joint servo.  The report's sentences are computed from that table: which strategy wins
on what, which raise the vibration above the plain pseudo-inverse's, which diverged (their
metrics cover the run up to the stop and are marked so).

This module is an edge (it imports plotting); the core never imports it.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from flexarm._io import atomic_path, atomic_write_text
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.results import Result
from flexarm.spec import Config
from flexarm.studies.common import (
    COLUMNS,
    MEANING,
    NOT_BY_DEFAULT,
    REFERENCE,
    ProgressFactory,
    default_strategies,
    locked_residual,
    row_of,
    run_strategies,
    strategy_config,
    table,
)


def add_replay(
    df: pd.DataFrame, results: dict[str, Result], progress: ProgressFactory | None = None
) -> pd.DataFrame:
    """The table with each run's plant replay: max end-effector deviation [mm], both loops.

    A run that stopped early is replayed up to its stop (its row carries the dagger).
    """
    from flexarm.studies.replay import replay

    out = df.copy()
    for key, closed in (("replay_open_mm", False), ("replay_closed_mm", True)):
        values, statuses = {}, {}
        loop = "closed" if closed else "open"
        for name, r in results.items():
            cb = progress(f"{name}: replay, {loop} loop") if progress else None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                rp = replay(r, closed_loop=closed, progress=cb)
            m = rp.metrics()
            values[name] = 1e3 * m["max_ee_error_m"]
            statuses[name] = replay_status(rp.status, m["replayed_s"], float(r.time[-1]))
        out[key] = pd.Series(values)
        out[key.removesuffix("_mm") + "_status"] = pd.Series(statuses)
    return out


def replay_status(status: str, replayed_s: float, run_s: float) -> str:
    """``completed``, or how a replay stopped: ``diverged at 3.02 s of 4 s``.

    A replay that stopped is not a clean number: its drift covers only the time it replayed.
    """
    if status == "completed":
        return status
    return f"{status} at {replayed_s:.3g} s of {run_s:.3g} s"


def replay_cell(row: Mapping[str, Any], key: str, text: str) -> str:
    """A replay column's cell: the number, and how the replay stopped if it did."""
    status = row.get(key.removesuffix("_mm") + "_status", "completed")
    return text if status == "completed" or text == "n/a" else f"{text} ({status})"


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
            if k.startswith("replay_"):
                text = replay_cell(row, k, text)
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
        status = key.removesuffix("_mm") + "_status"
        if key.startswith("replay_") and status in done.columns:  # a stopped replay: no rank
            col = col[done[status].eq("completed")]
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
        clean = {
            k: done[k.removesuffix("_mm") + "_status"].eq("completed")
            if k.removesuffix("_mm") + "_status" in done.columns
            else pd.Series(True, index=done.index)
            for k in ("replay_open_mm", "replay_closed_mm")
        }
        o = pd.to_numeric(done["replay_open_mm"], errors="coerce").where(clean["replay_open_mm"])
        c = pd.to_numeric(done["replay_closed_mm"], errors="coerce").where(
            clean["replay_closed_mm"]
        )
        for k, ok in clean.items():
            for name in ok.index[~ok]:
                loop = "open" if "open" in k else "closed"
                out.append(
                    f"The {loop}-loop replay of `{name}` stopped "
                    f"({done.loc[name, k.removesuffix('_mm') + '_status']}): its drift covers "
                    "only the time it replayed and is left out of the range below."
                )
        if np.isfinite(o).any() and np.isfinite(c).any():
            from flexarm.studies.replay import Gains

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
            (:func:`flexarm.studies.optimal.optimise`, residual objective, the pseudo-inverse's peak
            joint speed as the bound, the joints at rest at the end), and ``plan_feedback``: the
            plan with vibration feedback on the deviation from it (on this plant, the plan).
        replay: add the columns ``replay_open_mm`` and ``replay_closed_mm``: the largest
            distance [mm] of the actual end-effector from the plan when each run's torques
            of eq. (10) drive the full plant, open loop and with the default joint servo
            (:func:`flexarm.studies.replay.replay`; seconds per run and loop).

    Returns:
        A :class:`Comparison`.
    """
    results, walls, skipped = run_strategies(cfg, strategies, overrides, progress)
    not_planned = ""
    if optimal:
        # the longest run (a diverged one stops early): does it reach a second past the motion?
        ends = [(float(r.time[-1]), r.motion_end) for r in results.values() if r.time.size]
        if not ends or not max(t - me for t, me in ends) >= 1.0 - 1e-9:
            not_planned = (
                "No `optimal` row: the runs end before one second after the motion, which the "
                "plan's rest and residual need."
            )
            optimal = False
    if optimal:
        from flexarm.config import apply_overrides, from_dict, to_dict
        from flexarm.runner import run_config
        from flexarm.studies.optimal import optimise, with_feedback

        base = from_dict(apply_overrides(to_dict(cfg), list(overrides)), source=cfg.source)
        cb = progress("optimal") if progress else None
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                plan = optimise(base, rest=True)
        except InvalidConfig as e:  # no self-motion to plan on this arm or task: say why
            plan = None
            not_planned = f"No `optimal` row: {e}."
        if cb is not None:
            cb(1.0)
        if plan is not None:
            results["optimal"] = plan.result
            walls["optimal"] = time.perf_counter() - t0
            # the plan with vibration feedback on the deviation from it: here, the plan
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                results["plan_feedback"] = run_config(
                    with_feedback(plan), case_label="plan_feedback"
                )
            walls["plan_feedback"] = time.perf_counter() - t0
    df = table(results, walls)
    if replay:
        df = add_replay(df, results, progress)
    findings = verdict(df) + ([not_planned] if not_planned else [])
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
    "MEANING",
    "NOT_BY_DEFAULT",
    "REFERENCE",
    "Comparison",
    "add_replay",
    "compare",
    "default_strategies",
    "locked_residual",
    "markdown_table",
    "row_of",
    "run_strategies",
    "strategy_config",
    "table",
    "verdict",
]

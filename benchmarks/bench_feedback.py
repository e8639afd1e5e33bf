"""``plan_feedback`` on plants its plan was not made for: the table of docs/optimal.md.

Run by hand (never in the unit suite; about a minute):

    python benchmarks/bench_feedback.py

For the paper's arm (as shipped, and with a 0.5 kg payload) and the four-link arm (as
shipped, and with a 0.2 kg payload), makes the residual plan (``--rest``, the default cap) for
the nominal plant, then runs the pseudo-inverse, the open-loop plan, the rates-only feedback
(``xi_fb=6, tm_lead=0``, the former default) and ``plan_feedback`` with its defaults on the
nominal and on the perturbed plant (stiffness -5 %, damping x2, the payload +50 %). Prints
each run's residual (and its share of the pseudo-inverse's on the same plant), RMS, peak
speed, peak torque, the joints' speed one second after the motion and any limit it left.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import time
import warnings
from pathlib import Path
from typing import Any

import flexarm
from flexarm.config import apply_overrides, from_dict, to_dict
from flexarm.runner import run_config
from flexarm.studies.common import row_of, strategy_config
from flexarm.studies.optimal import optimise, with_feedback
from flexarm.studies.robust import detuned

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def show(arm: str, plant: str, name: str, r: dict[str, Any], ref: float | None) -> None:
    share = f"{100 * r['residual_mm'] / ref:.3g} %" if ref else "-"
    print(
        f"| {arm} | {plant} | {name} | {r['residual_mm']:.4g} | {share} | {r['rms_ee_mm']:.3g} "
        f"| {r['peak_qd_deg_s']:.1f} | {r['peak_tau_Nm']:.3g} | {r['qd_after_1s_deg_s']:.2g} "
        f"| {r['limit'] or ''} |",
        flush=True,
    )


def main() -> None:
    warnings.simplefilter("ignore", flexarm.FlexarmWarning)
    print("| arm | plant | run | residual [mm] | of pinv | RMS [mm] | peak speed [deg/s] "
          "| peak torque [N m] | speed 1 s after [deg/s] | limit |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for example, knots, payload in (
        ("paper.toml", 30, None),
        ("paper.toml", 30, 0.5),
        ("four_link.toml", 10, None),
        ("four_link.toml", 10, 0.2),
    ):
        cfg = flexarm.load(EXAMPLES / example)
        if payload is not None:
            cfg = from_dict(apply_overrides(to_dict(cfg), [f"arm.payload.mass={payload!r}"]))
        arm = example.removesuffix(".toml") + (f" + {payload:g} kg" if payload else "")
        t0 = time.perf_counter()
        plan = optimise(cfg, "residual", None, True, knots)
        fed = with_feedback(plan)
        print(f"| {arm} | (plan {plan.status}, {time.perf_counter() - t0:.1f} s) | | | | | | | | |")
        rates = with_feedback(plan, xi_fb=6.0, tm_lead=0.0)
        nominal = row_of(run_config(plan.config), 0)
        show(arm, "nominal", "open-loop plan", nominal, None)
        show(arm, "nominal", "plan_feedback", row_of(run_config(fed), 0), None)
        heavier = None if payload is None else 1.5
        plant = "EI -5 %, damping x2" + ("" if heavier is None else ", payload +50 %")
        pinv = row_of(
            run_config(detuned(strategy_config(cfg, "pseudoinverse"), payload=heavier)), 0
        )
        ref = pinv["residual_mm"]
        show(arm, plant, "pseudoinverse", pinv, None)
        runs = (("open-loop plan", plan.config), ("rates only", rates), ("plan_feedback", fed))
        for name, c in runs:
            show(arm, plant, name, row_of(run_config(detuned(c, payload=heavier)), 0), ref)
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

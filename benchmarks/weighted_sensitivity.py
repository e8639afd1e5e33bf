"""Sensitivity of the ``weighted`` strategy to its parameters, on the example arms.

Each parameter is moved alone to a third and to three times its default (``null_damping`` also
to 0, off); the table gives, against ``pseudoinverse`` on the same arm, the RMS and residual
end-effector vibration, the peak joint speed and the joint speed one second after the motion.

    python benchmarks/weighted_sensitivity.py [--arms paper four_link five_joint]

Prints Markdown (the table of docs/strategies.md).
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import math
import warnings
from pathlib import Path

import numpy as np

import flexarm
from flexarm.studies.compare import row_of, strategy_config

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DEFAULTS = {"w": 0.1, "w_task": 0.012, "lam": 0.02, "tau": 0.5, "null_damping": 0.5}


def metrics(cfg: flexarm.Config) -> dict[str, float]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        r = flexarm.run(cfg, outputs=("kinematics", "torques"))
    return row_of(r, math.nan)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arms", nargs="+", default=["paper", "four_link", "five_joint"])
    args = ap.parse_args()
    print(
        "| arm | setting | status | RMS EE [% of pinv] | residual [% of pinv] | "
        "peak speed [% of pinv] | speed 1 s after [deg/s] |"
    )
    print("|---|---|---|---|---|---|---|")
    for arm in args.arms:
        base = flexarm.load(EXAMPLES / f"{arm}.toml")
        ref = metrics(strategy_config(base, "pseudoinverse"))
        settings: list[tuple[str, list[str]]] = [("defaults", [])]
        for key, v in DEFAULTS.items():
            values = [v / 3, v * 3] + ([0.0] if key == "null_damping" else [])
            settings += [(f"{key} = {x:.3g}", [f"strategy.{key}={x!r}"]) for x in values]
        for label, ov in settings:
            m = metrics(strategy_config(base, "weighted", ov))

            def pct(k: str, m: dict[str, float] = m, ref: dict[str, float] = ref) -> str:
                a, b = m[k], ref[k]
                return f"{100 * a / b:.0f}" if np.isfinite(a) and np.isfinite(b) and b else "n/a"

            print(
                f"| {arm} | {label} | {m['status']} | {pct('rms_ee_mm')} | {pct('residual_mm')} "
                f"| {pct('peak_qd_deg_s')} | {m['qd_after_1s_deg_s']:.3g} |"
            )
        print(
            f"| {arm} | pseudoinverse | {ref['status']} | 100 | 100 | 100 "
            f"| {ref['qd_after_1s_deg_s']:.3g} |"
        )


if __name__ == "__main__":
    main()

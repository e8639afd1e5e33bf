"""flexarm's two energy truncations against Exudyn (one converged Exudyn run per case).

    python benchmarks/truncation_vs_exudyn.py [--refined] [--cases krb4,krb6,krb10,link3,four]

For each case the Exudyn reference is run once (ANCF cables, the tests' settings; with
``--refined`` also with elements doubled and the step halved, and the refined run is the
reference) and flexarm is run with ``arm.truncation = "quadratic"`` (the default) and
``"kinetic-quartic"`` (flexarm 0.1).  Prints the relative errors of the peak tip deflection,
the free-vibration amplitude and its frequency, per flexible link.  Needs Exudyn
(``pip install ".[validate]"``); a case takes 5-60 s.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import math
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from flexarm.config import apply_overrides, from_dict  # noqa: E402
from flexarm.runner import run_config  # noqa: E402
from flexarm.studies.validate import (  # noqa: E402
    Comparison,
    ExudynSettings,
    compare,
    flexarm_series,
    motion_of_config,
    signal_metrics,
)
from test_validate import FOUR_LINK, KRB, PAPER_LINK3  # noqa: E402

EXAMPLES = ROOT / "examples"
CASES = {
    "krb4": (KRB.format(rate=math.degrees(4.0)), [], ExudynSettings(16, 2.5e-3)),
    "krb6": (KRB.format(rate=math.degrees(6.0)), [], ExudynSettings(16, 2.5e-3)),
    "krb10": (KRB.format(rate=math.degrees(10.0)), [], ExudynSettings(16, 2.5e-3)),
    "link3": ((EXAMPLES / "paper.toml").read_text(), PAPER_LINK3, ExudynSettings(8, 1e-3)),
    "four": ((EXAMPLES / "four_link.toml").read_text(), FOUR_LINK, ExudynSettings(8, 1e-3)),
}


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--refined", action="store_true")
    args = ap.parse_args()
    print("| case | link | truncation | peak | free amplitude | frequency |")
    print("|---|---|---|---|---|---|")
    for name in args.cases.split(","):
        text, overrides, settings = CASES[name]
        base = apply_overrides(tomllib.loads(text), list(overrides))
        config = from_dict(base)
        motion, motion_end = motion_of_config(config)
        reference = None
        for truncation in ("quadratic", "kinetic-quartic"):
            cfg = from_dict(apply_overrides(base, [f'arm.truncation="{truncation}"']))
            result = run_config(cfg)
            if reference is None:
                c = compare(cfg, result, motion, motion_end, settings, converge=args.refined)
                reference = c
            else:
                # the same Exudyn run: compare against the first comparison's reference
                fx = flexarm_series(result, cfg)
                rows = []
                for r in reference.rows:
                    if r["quantity"] != "tip_w":
                        continue
                    col = reference.link_names.index(r["link"])
                    mf = signal_metrics(fx.time, fx.tip_w[:, col], motion_end)[r["metric"]]
                    rows.append(
                        {**r, "flexarm": mf, "rel_error": (mf - r["exudyn"]) / abs(r["exudyn"])}
                    )
                c = Comparison(
                    rows,
                    fx,
                    reference.exudyn,
                    None,
                    settings,
                    motion_end,
                    math.nan,
                    reference.link_names,
                )
            for link in c.link_names:
                errs = [
                    c.row(link, "tip_w", m)["rel_error"] * 100
                    for m in ("peak", "free_amplitude", "frequency")
                ]
                print(
                    f"| {name} | {link} | {truncation} | {errs[0]:+.2f} % | {errs[1]:+.2f} % | "
                    f"{errs[2]:+.3f} % |",
                    flush=True,
                )


if __name__ == "__main__":
    main()

"""Golden values of the paper's three cases (tests/golden/paper_cases.json), tolerant.

They catch an unintended change of the physics or the scheme anywhere in the chain; a change
made on purpose regenerates the file: ``python tests/test_golden.py`` (see `regenerate`).  The
tolerances allow rounding differences between machines (the compiled kernels may contract
multiply-adds differently on another CPU), not a different result: states to 1e-7 relative
before the Case 2 blow-up, its stop time to two steps.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import flexarm
from flexarm.config import packaged_config
from flexarm.metrics import summarize
from flexarm.studies.reproduce import PAPER_CASES, run_case

GOLDEN = json.loads((Path(__file__).parent / "golden" / "paper_cases.json").read_text())


@pytest.fixture(scope="module")
def runs():
    cfg = flexarm.load(packaged_config())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        return {c.key: run_case(cfg, c, outputs=("kinematics", "torques")) for c in PAPER_CASES}


@pytest.mark.parametrize("key", ["case1", "case2", "case3"])
def test_paper_case_matches_its_golden_values(runs, key):
    g = GOLDEN[key]
    r = runs[key]
    s = summarize(r)
    assert r.status == g["status"]
    if g["status"] == "completed":
        assert r.ds.sizes["time"] == g["rows"]
        for name, got in (
            ("peak_qd_deg_s", s["mobility"]["peak_qd_deg_s"]),
            ("max_ee_deflection_m", s["vibration"]["max_ee_deflection_m"]),
            ("max_err_nominal_m", s["tracking"]["max_err_nominal_m"]),
        ):
            assert got == pytest.approx(g[name], rel=1e-7), name
    else:  # a blow-up amplifies rounding: the stop within two steps, the speed a blow-up
        assert abs(r.ds.sizes["time"] - g["rows"]) <= 2
        assert s["run"]["stop_time_s"] == pytest.approx(g["stop_time_s"], abs=2.5e-3)
        assert s["mobility"]["peak_qd_deg_s"] > 1000.0
    for i, sample in g["samples"].items():
        k = int(i)
        if g["status"] != "completed" and k > 1500:
            continue
        np.testing.assert_allclose(r.ds["q"].values[k], sample["q"], rtol=1e-7, atol=1e-12)
        scale = max(1e-9, float(np.max(np.abs(sample["phi"]))))
        np.testing.assert_allclose(r.ds["phi"].values[k], sample["phi"], rtol=0, atol=1e-7 * scale)


def test_golden_file_is_complete():
    assert set(GOLDEN) == {"case1", "case2", "case3"}
    assert all(math.isfinite(GOLDEN[k]["peak_qd_deg_s"]) for k in GOLDEN)


def regenerate(path: Path = Path(__file__).parent / "golden" / "paper_cases.json") -> None:
    """Write the golden file from the current code (after a change made on purpose)."""
    cfg = flexarm.load(packaged_config())
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        for c in PAPER_CASES:
            r = run_case(cfg, c, outputs=("kinematics", "torques"))
            s = summarize(r)
            ds = r.ds
            rows = [0, 500, 1000, 1500, min(1800, ds.sizes["time"] - 1)]
            out[c.key] = {
                "status": r.status,
                "rows": int(ds.sizes["time"]),
                "stop_time_s": s["run"]["stop_time_s"],
                "peak_qd_deg_s": s["mobility"]["peak_qd_deg_s"],
                "max_ee_deflection_m": s["vibration"]["max_ee_deflection_m"],
                "max_err_nominal_m": s["tracking"]["max_err_nominal_m"],
                "samples": {
                    str(i): {"q": ds["q"].values[i].tolist(), "phi": ds["phi"].values[i].tolist()}
                    for i in rows
                },
            }
    path.write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    regenerate()

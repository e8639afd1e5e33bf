"""The example scripts run from any directory (not only the repository root)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def test_there_are_example_scripts():
    assert [p.name for p in SCRIPTS] == ["python_api.py"]


# python_api.py runs two 4 s simulations of the paper's arm and writes a figure: ~5 s
@pytest.mark.slow
@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_script_runs_from_another_directory(script, tmp_path):
    """Each script runs unchanged with a temporary directory as the working directory, and
    writes its outputs there."""
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr
    if script.name == "python_api.py":
        written = sorted(p.name for p in (tmp_path / "api-out").iterdir())
        assert written == [
            "ee_vibration.png",
            "pseudoinverse.csv",
            "pseudoinverse.nc",
            "vibration.csv",
            "vibration.nc",
        ]
        assert "pseudoinverse  status=completed" in out.stdout

"""The one validation toolkit (flexarm._validate): its checks, messages and imports."""

from __future__ import annotations

import ast
import math
import subprocess
import sys
from pathlib import Path

import pytest

from flexarm import _validate
from flexarm.exceptions import InvalidConfig

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------------------------
# the validation toolkit
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value", [1.0, 0, 0.0, -1, 2, True, "x", None, math.nan, math.inf, -0.0, [1.0], 1e-300]
)
@pytest.mark.parametrize("allow_zero", [False, True])
def test_check_positive_is_the_strategies_one(value: object, allow_zero: bool) -> None:
    """_validate.check_positive passes and fails as strategies.base.check_positive, same message."""
    from flexarm.strategies.base import check_positive

    outcomes = []
    for check in (check_positive, _validate.check_positive):
        try:
            outcomes.append(check("xi_c", value, allow_zero))
        except InvalidConfig as err:
            outcomes.append((str(err), err.field, repr(err.value)))
    assert outcomes[0] == outcomes[1]


def test_the_message_style() -> None:
    """<field path> must be <what> [unit], got <value>; did-you-mean; paths re-rooted."""
    with pytest.raises(
        InvalidConfig, match=r"^length must be a finite number > 0 \[m\], got -1.0$"
    ):
        _validate.check_real(-1, "length", gt=0, unit="m")
    with pytest.raises(InvalidConfig, match=r"got True \(bool\)"):
        _validate.check_real(True, "x")
    with pytest.raises(InvalidConfig, match=r'did you mean "paper"\?'):
        _validate.check_choice("papr", "scheme", ("paper", "rk4"))
    with pytest.raises(InvalidConfig, match=r"^q must have 2 entries \(one per joint\)"):
        _validate.check_vector([1.0], "q", 2, what="one per joint")
    with pytest.raises(InvalidConfig) as err:
        _validate.unknown_key("initial", "q", [1], ["q_deg", "qd_deg_s"])
    assert 'did you mean "q_deg"? angles are given in degrees' in str(err.value)
    with pytest.raises(InvalidConfig) as err:
        _validate.unknown_key("limits", "qdd", [1], ["qd_deg_s", "qdd_deg_s2"])
    assert 'did you mean "qdd_deg_s2"?' in str(err.value)
    inner = InvalidConfig("q_max must exceed q_min, got [1.0]", field="q_max", value=[1.0])
    outer = _validate.prefixed(inner, "limits", {"q_max": "q_max_deg"})
    assert str(outer) == "limits.q_max_deg must exceed q_min, got [1.0]"
    assert (outer.field, outer.value) == ("limits.q_max_deg", [1.0])
    with pytest.raises(InvalidConfig, match=r"^arm\.links\[2\]\.length "):
        with _validate.at("arm.links[2]"):
            _validate.check_real(0, "length", gt=0)


def test_validate_is_light_and_imports_only_the_exceptions() -> None:
    """flexarm._validate imports nothing heavy and nothing of flexarm but flexarm.exceptions."""
    source = (ROOT / "src" / "flexarm" / "_validate.py").read_text(encoding="utf-8")
    imported = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
    assert {m for m in imported if m.startswith("flexarm")} == {"flexarm.exceptions"}
    assert not imported & {"numpy", "scipy", "xarray", "pandas", "numba", "tomli_w"}
    code = "import sys, flexarm; print('numpy' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"  # import flexarm (specs, config) loads no numpy

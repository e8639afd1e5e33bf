"""Packaging: the wheel is pure Python; a compiled module that does not fit is refused."""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from flexarm import _aot, _jit
from flexarm.exceptions import FlexarmWarning

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_the_wheel_is_pure_python_and_carries_no_compiled_module(tmp_path: Path) -> None:
    """An install builds nothing platform-specific: a py3-none-any wheel without a binary."""
    pytest.importorskip("setuptools", minversion="77")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + ["-w", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    (wheel,) = tmp_path.glob("flexarm-*.whl")
    assert wheel.name.endswith("-py3-none-any.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert not [n for n in names if n.endswith((".so", ".pyd", ".dylib")) or "/_aot_" in n]
    assert any(n.endswith("licenses/LICENSE") for n in names)


@pytest.fixture
def fake_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A stand-in for a compiled module in a package directory of its own (never imported)."""
    if not (_jit.ENABLED and _aot.USE):
        pytest.skip("kernels not compiled, or FLEXARM_AOT=0")
    name = _aot.module_name()
    (tmp_path / f"{name}.cpython-311-x86_64-linux-gnu.so").write_bytes(b"not a module")
    monkeypatch.setattr(_aot, "_module_dir", lambda: tmp_path)
    _aot.compiled_module.cache_clear()
    yield tmp_path / f"{name}.json"
    _aot.compiled_module.cache_clear()


@pytest.mark.parametrize(
    ("record", "why"),
    [
        ({"machine": "sparc64", "cpu": "v9"}, "built for 'sparc64'"),
        (None, "no build record"),
    ],
)
def test_a_module_built_for_another_machine_is_refused_before_it_loads(
    fake_module: Path, record: dict[str, str] | None, why: str
) -> None:
    """Another architecture, or no record: a warning and the JIT path, no import at all."""
    if record is not None:
        fake_module.write_text(json.dumps(record))
    with pytest.warns(FlexarmWarning, match=why):
        assert _aot.compiled_module() is None


def test_a_module_built_for_a_specific_cpu_is_refused(fake_module: Path) -> None:
    """A module built for one CPU model (say, with AVX-512) is not the portable baseline."""
    import platform

    fake_module.write_text(json.dumps({"machine": platform.machine().lower(), "cpu": "znver4"}))
    with pytest.warns(FlexarmWarning, match="portable"):
        assert _aot.compiled_module() is None


def test_a_fitting_record_is_accepted() -> None:
    """The record the build writes on this machine passes the check."""
    import platform

    record = {"machine": platform.machine().lower(), "cpu": _aot.portable_cpu()}
    assert _aot.refusal(record) is None

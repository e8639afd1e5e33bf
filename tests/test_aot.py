"""The kernels compiled ahead of time (flexarm._aot): used where they fit, equal to the JIT.

These tests need the module that ``flexarm compile`` builds (an install builds none).  Without
it they skip, unless ``FLEXARM_AOT_REQUIRED=1`` (for a machine that ran ``flexarm compile``):
then a missing module is a failure, not a skip.  tests/test_packaging.py checks that a module
that does not fit the machine is refused.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

import flexarm
import flexarm.schemes.paper
import flexarm.schemes.rk4
from flexarm import _aot, _jit
from flexarm.config import packaged_config
from flexarm.kinematics import forward, jacobian
from flexarm.studies.reproduce import CASES, case_config

REQUIRED = os.environ.get("FLEXARM_AOT_REQUIRED", "0") == "1"


@pytest.fixture(scope="module")
def compiled() -> object:
    if not _jit.ENABLED:
        pytest.skip("kernels are not compiled (FLEXARM_JIT=0)")
    mod = _aot.compiled_module()
    if mod is None:
        msg = f"no kernels compiled ahead of time for this source ({_aot.module_name()})"
        if REQUIRED:
            pytest.fail(msg + " but FLEXARM_AOT_REQUIRED=1")
        pytest.skip(msg)
    return mod


@pytest.fixture
def jit_only(monkeypatch: pytest.MonkeyPatch):
    """Within the test, every entry calls its JIT dispatcher."""

    def use_jit() -> None:
        monkeypatch.setattr(_aot, "compiled_module", lambda: None)

    return use_jit


def _short(case_index: int, scheme: str = "paper") -> flexarm.Config:
    cfg = case_config(flexarm.load(packaged_config("paper.toml")), CASES[case_index])
    d = flexarm.config.to_dict(cfg)
    d["simulation"] = {**d["simulation"], "t_end": 1.0, "scheme": scheme}
    return flexarm.config.from_dict(d)


#: The output groups compared: those whose kernels do not evaluate the dynamics (the JIT
#: compile of the torque and modal kernels, each with the dynamics inlined, took 40 s).
GROUPS_COMPARED = ("kinematics", "jacobian", "centrelines")


@pytest.mark.slow  # the JIT side compiles the paper loop (about 80 s on a cold cache)
@pytest.mark.parametrize(("case_index", "scheme"), [(0, "paper"), (1, "paper"), (2, "paper")])
def test_compiled_at_install_equals_the_jit_bit_for_bit(compiled, jit_only, case_index, scheme):
    """The paper's three cases: the same states and outputs from both paths.

    Checked at the cost of a JIT compile here, on a cold cache: the paper loop and the output
    kernels of :data:`GROUPS_COMPARED`.  The rk4 loop compiled at install is checked against
    the uncompiled source instead (``test_core.test_compiled_and_uncompiled_runs_agree``, to
    1e-10), the torque kernel by the plant replays of ``tau`` (``tests/test_replay.py``) and
    the modal kernel by the imposed-damping test of ``tests/test_strategies.py``.
    """
    cfg = _short(case_index, scheme)
    aot = flexarm.run(cfg, outputs=GROUPS_COMPARED)
    loop = _aot.entry(getattr(flexarm.schemes, scheme).loop)
    assert loop.used_compiled  # type: ignore[attr-defined]
    assert aot.ds["q"].shape[0] > 900
    jit_only()
    jit = flexarm.run(cfg, outputs=GROUPS_COMPARED)
    # every variable of the dataset: the states and the derived outputs (NaN where equal)
    assert set(aot.ds.data_vars) == set(jit.ds.data_vars)
    assert {"q", "phi", "phid", "x_actual", "sigma_min", "arm_deformed"} <= set(aot.ds.data_vars)
    assert np.all(np.isfinite(aot.ds["sigma_min"].values))
    for name in aot.ds.data_vars:
        np.testing.assert_array_equal(aot.ds[name].values, jit.ds[name].values, err_msg=name)
    # the arm really moved and bent
    assert float(np.ptp(aot.ds["q"].values, axis=0).max()) > 1e-2


def test_an_entry_falls_back_to_the_jit_for_other_argument_types(compiled):
    """A writable model or a float32 vector has no compiled symbol: the dispatcher runs."""
    built = flexarm.build(flexarm.load(packaged_config("paper.toml")))
    q = np.array([1.3, -2.6, 1.0])
    fwd = _aot.entry(forward)
    assert fwd.compiled_for(built.model, q) is not None  # type: ignore[attr-defined]
    writable = built.model._replace(L=np.array(built.model.L))
    assert fwd.compiled_for(writable, q) is None  # type: ignore[attr-defined]
    np.testing.assert_array_equal(fwd(writable, q), fwd(built.model, q))
    np.testing.assert_array_equal(_aot.entry(jacobian)(built.model, q), jacobian(built.model, q))


def test_a_stale_module_is_never_loaded(compiled, monkeypatch):
    """The module's name carries the hash of the kernel sources: an edit turns it off."""
    assert compiled.__name__ == f"flexarm.{_aot.module_name()}"
    monkeypatch.setattr(_jit, "_source_key", lambda: "0" * 16)
    _aot.compiled_module.cache_clear()
    try:
        assert _aot.compiled_module() is None
    finally:
        monkeypatch.undo()
        _aot.compiled_module.cache_clear()
    assert _aot.compiled_module() is not None


def test_a_run_on_the_compiled_module_loads_no_numba_compiler(compiled):
    """The paper's run in a fresh process calls only the module's kernels: numba's compiler
    (its typing registries, which import scipy.linalg, about a second) is never loaded."""
    from helpers import python_stdout

    code = (
        "import sys, warnings, flexarm; warnings.simplefilter('ignore');"
        f"flexarm.run(flexarm.load({str(packaged_config('paper.toml'))!r}), outputs=());"
        "from flexarm import _aot; print(_aot.available(), 'numba.np.arraymath' in sys.modules)"
    )
    assert python_stdout(code).split() == ["True", "False"]

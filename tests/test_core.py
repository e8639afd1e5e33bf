"""The compiled simulation core: compiled = uncompiled, step-independent horizon, RK4 evaluation
count, eq. (3) on the recorded runs, Python strategies with their own diagnostics, Config
pickling, and the lazy ``import flexarm``."""

from __future__ import annotations

import copy
import json
import os
import pickle
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

import flexarm
import flexarm._jit
import flexarm.schemes.paper
import flexarm.schemes.rk4
import flexarm.step
from flexarm._aot import entry
from flexarm.kinematics import jacobian, jacobian_dot_qd
from flexarm.runner import simulate, start_task
from flexarm.strategies.base import (
    Diagnostic,
    SelfMotion,
    StepContext,
    Strategy,
    applicable_params,
)
from flexarm.strategies.paper import DEFAULT_HORIZON

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
STATE_VARS = ("q", "qd", "qdd", "phi", "phid")
IGNORE_FLEXARM_WARNINGS = pytest.mark.filterwarnings("ignore::flexarm.exceptions.FlexarmWarning")


def example(name: str) -> dict[str, Any]:
    """An example model file as a plain dict."""
    return flexarm.to_dict(flexarm.load(EXAMPLES / name))


def with_strategy(d: dict[str, Any], name: str, **sim: Any) -> dict[str, Any]:
    """A copy of config dict ``d`` with strategy ``name`` (applicable params kept) and sim keys."""
    d = copy.deepcopy(d)
    params = {k: v for k, v in d["strategy"].items() if k != "name"}
    d["strategy"] = {"name": name, **applicable_params(name, params)}
    d["simulation"].update(sim)
    return d


def two_flex_arm() -> dict[str, Any]:
    """Four links, links 2 and 4 flexible (the paper's aluminium strip, 2 modes each)."""
    d = example("paper.toml")
    rigid, flex = d["arm"]["links"][0], d["arm"]["links"][2]
    links = []
    for i, proto in enumerate((rigid, flex, rigid, flex)):
        link = copy.deepcopy(proto)
        link.update(name=f"link{i + 1}", length=0.6)
        links.append(link)
    d["arm"]["links"] = links
    d["arm"]["name"] = "two-flex-4link"
    d.pop("limits", None)  # the paper arm's motors are for three joints
    d["initial"] = {"q_deg": [60.0, -60.0, -45.0, -30.0], "qd_deg_s": [0.0] * 4}
    return d


def run_dict(d: dict[str, Any], outputs: tuple[str, ...] = ()) -> flexarm.Result:
    """Run a config dict."""
    return flexarm.run(flexarm.from_dict(d), outputs=outputs)


def rel_err(a: np.ndarray, b: np.ndarray, floor: float = 1e-6) -> float:
    """max |a - b| / max(max |b|, floor): relative to the signal's largest magnitude.

    The floor (1e-6 in the signal's SI unit: a micrometre, a microradian) keeps a signal that
    is zero to rounding (a mode cancelled exactly) from turning rounding noise into an O(1)
    relative error; below it the comparison is absolute (1e-10 * 1e-6).
    """
    if b.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b))) / max(float(np.max(np.abs(b))), floor)


# --------------------------------------------------------------------------------------------
# 1. compiled == uncompiled
# --------------------------------------------------------------------------------------------
def jit_cases() -> dict[str, dict[str, Any]]:
    """The runs compared compiled vs uncompiled (short: the uncompiled loop is plain Python)."""
    paper = example("paper.toml")
    two = two_flex_arm()
    five = example("five_joint.toml")
    sim = {"t_end": 0.3, "dt": 1e-3}
    baselines = ("damped_vibration", "manipulability_gradient", "switching")
    cases = {
        f"paper-{s}": with_strategy(paper, s, **sim)
        for s in ("pseudoinverse", "vibration", "vibration_mobility", "weighted") + baselines
    }
    cases.update(
        {
            f"two_flex-{s}": with_strategy(two, s, **sim)
            for s in ("pseudoinverse", "vibration", "vibration_mobility", "weighted")
            + baselines
            + ("task_priority",)
        }
    )
    # the damped and the blended branches (the paper arm's coupling starts at 0.096)
    cases["paper-damped_vibration-damped"] = with_strategy(paper, "damped_vibration", **sim)
    cases["paper-damped_vibration-damped"]["strategy"]["sigma0"] = 0.2
    cases["paper-switching-blend"] = with_strategy(paper, "switching", **sim)
    cases["paper-switching-blend"]["strategy"]["sigma0"] = 0.1
    cases["two_flex-vibration-rk4"] = with_strategy(
        two, "vibration", scheme="rk4", t_end=0.1, dt=1e-3
    )
    # five joints, one mode: rank Q > 0, so the eps2 branch of Case 3 runs too
    cases["five_joint-vibration_mobility"] = with_strategy(five, "vibration_mobility", **sim)
    cases["five_joint-task_priority"] = with_strategy(five, "task_priority", **sim)
    # a time-varying planned self-motion, its spline ending inside the run (s = 0 after it)
    cases["paper-planned"] = with_strategy(paper, "planned", **sim)
    cases["paper-planned"]["strategy"].update(
        coefficients=[0.8, -0.4, 1.2, 0.3, -0.9, 0.5, 0.1, -0.2], horizon=0.25
    )
    return cases


UNCOMPILED = textwrap.dedent(
    """
    import json, sys, warnings
    import numpy as np
    import flexarm, flexarm._jit, flexarm.step
    warnings.simplefilter("ignore")
    cases = json.loads(open(sys.argv[1]).read())
    out = {}
    for name, d in cases.items():
        ds = flexarm.run(flexarm.from_dict(d), outputs=()).ds
        for v in json.loads(sys.argv[3]):
            out[name + "/" + v] = ds[v].values
        out[name + "/rows"] = np.array(ds.sizes["time"])
    np.savez(sys.argv[2], **out)
    import types, flexarm.schemes.paper, flexarm.schemes.rk4
    kernels = (flexarm.step.evaluate, flexarm.schemes.paper.loop, flexarm.schemes.rk4.loop)
    print(json.dumps({"enabled": flexarm._jit.ENABLED,
                      "plain": all(isinstance(f, types.FunctionType) for f in kernels)}))
    """
)


@pytest.mark.slow
@IGNORE_FLEXARM_WARNINGS
def test_compiled_and_uncompiled_runs_agree(tmp_path):
    """Compiled and FLEXARM_JIT=0 runs agree to 1e-10 of each signal's max magnitude (>= 1e-6)."""
    if not flexarm._jit.ENABLED:
        pytest.skip("FLEXARM_JIT disables numba in this process")
    cases = jit_cases()
    spec = tmp_path / "cases.json"
    spec.write_text(json.dumps(cases))
    npz = tmp_path / "uncompiled.npz"
    proc = subprocess.run(
        [sys.executable, "-c", UNCOMPILED, str(spec), str(npz), json.dumps(STATE_VARS)],
        env={**os.environ, "FLEXARM_JIT": "0"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    assert info == {"enabled": False, "plain": True}
    ref = np.load(npz)
    errors = {}
    for name, d in cases.items():
        ds = run_dict(d).ds
        assert (
            ds.sizes["time"]
            == int(ref[f"{name}/rows"])
            == round(d["simulation"]["t_end"] / d["simulation"]["dt"]) + 1
        ), name
        for v in STATE_VARS:
            errors[f"{name}/{v}"] = rel_err(ds[v].values, ref[f"{name}/{v}"])
        # a real comparison: the arm moves and its links bend
        assert float(np.ptp(ref[f"{name}/q"], axis=0).max()) > 1e-3, name
        if not name.startswith("five_joint"):  # there one mode is cancelled to rounding level
            assert float(np.max(np.abs(ref[f"{name}/phi"]))) > 1e-5, name
    # the in-process side really ran compiled
    assert flexarm._jit.ENABLED is True
    # evaluate is a numba dispatcher; it is compiled inside the scheme loops (which may be
    # loaded from numba's cache without compiling evaluate on its own), so the loops that were
    # called from Python carry the signatures, or the calls went to the loops compiled at
    # install (flexarm._aot)
    assert type(flexarm.step.evaluate).__name__ == "CPUDispatcher"
    for loop in (flexarm.schemes.paper.loop, flexarm.schemes.rk4.loop):
        assert len(loop.signatures) >= 1 or entry(loop).used_compiled, loop
        if os.environ.get("FLEXARM_AOT_REQUIRED", "0") == "1":
            # CI: this comparison also checks the loops compiled at install (test_aot
            # compares the paper loop with the JIT; rk4 is checked here only)
            assert entry(loop).used_compiled, loop
    bad = {k: e for k, e in errors.items() if not e <= 1e-10}
    assert not bad, bad


# --------------------------------------------------------------------------------------------
# 2. the velocity horizon does not depend on the output step
# --------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_adaptive_vibration_mobility_does_not_depend_on_the_output_step():
    """Adaptive Case 3 on the five-joint arm: q at dt = 1 ms and 2 ms agree to 1e-8 rad."""
    five = example("five_joint.toml")
    assert five["strategy"]["name"] == "vibration_mobility"
    runs = {
        dt: run_dict(with_strategy(five, "vibration_mobility", scheme="adaptive", dt=dt)).ds
        for dt in (1e-3, 2e-3)
    }
    fine, coarse = runs[1e-3], runs[2e-3]
    assert fine.attrs["status"] == coarse.attrs["status"] == "completed"
    assert np.nanmax(fine.rank_Q.values) >= 1  # eps2, and so the horizon, is active
    np.testing.assert_allclose(fine.time.values[::2], coarse.time.values, rtol=0, atol=1e-12)
    diff = float(np.max(np.abs(fine.q.values[::2] - coarse.q.values)))
    assert diff <= 1e-8, f"max |q(1 ms) - q(2 ms)| = {diff:.3g} rad"
    # the default is DEFAULT_HORIZON (1.5 ms) whatever dt ...
    explicit = with_strategy(five, "vibration_mobility", scheme="adaptive", dt=2e-3)
    explicit["strategy"]["horizon"] = DEFAULT_HORIZON
    same = float(np.max(np.abs(run_dict(explicit).ds.q.values - coarse.q.values)))
    assert same <= 1e-12, f"default vs explicit 1.5 ms horizon: {same:.3g} rad"
    # ... and the horizon matters: 3 ms (3 dt/2 at dt = 2 ms) moves q by ~1e-3 rad, so the
    # agreement above is not vacuous
    explicit["strategy"]["horizon"] = 3e-3
    moved = float(np.max(np.abs(run_dict(explicit).ds.q.values - coarse.q.values)))
    assert moved > 1e-4, f"3 ms vs 1.5 ms horizon: {moved:.3g} rad"


# --------------------------------------------------------------------------------------------
# Python-level strategies (run in the Python-driven loop, schemes/driven.py)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CountingZero(Strategy):
    """eps1 = 0 from Python; records the time of every call."""

    name: ClassVar[str] = "test_core_counting_zero"  # not registered

    def __post_init__(self) -> None:
        object.__setattr__(self, "calls", [])

    def self_motion(self, step: StepContext) -> SelfMotion:
        """Return eps1 = 0 and count the call."""
        self.calls.append(float(step.t))  # type: ignore[attr-defined]
        return SelfMotion(np.zeros(step.q.shape[0]), {})


@dataclass(frozen=True)
class WithDiagnostic(Strategy):
    """eps1 = 0 from Python with one declared diagnostic, my_diag = 1 + t."""

    name: ClassVar[str] = "test_core_with_diagnostic"  # not registered
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (Diagnostic("my_diag", "1", "test diagnostic"),)

    def self_motion(self, step: StepContext) -> SelfMotion:
        """Return eps1 = 0 and my_diag = 1 + t."""
        return SelfMotion(np.zeros(step.q.shape[0]), {"my_diag": 1.0 + float(step.t)})


def simulate_python(strategy: Strategy, scheme: str, t_end: float, dt: float = 1e-3):
    """The paper's arm and task under a Python strategy through flexarm.runner.simulate."""
    d = with_strategy(example("paper.toml"), "pseudoinverse", scheme=scheme, t_end=t_end, dt=dt)
    cfg = flexarm.from_dict(d)
    built = flexarm.build(cfg)
    task = start_task(built, cfg)
    res = simulate(
        built, task, strategy, np.asarray(cfg.initial.q), np.asarray(cfg.initial.qd), cfg.simulation
    )
    return res, d


# --------------------------------------------------------------------------------------------
# 3. RK4 evaluates each step's start once
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["rk4", "paper"])
def test_python_strategy_evaluation_count_and_equality_with_compiled(scheme):
    """RK4 calls the strategy 4 times a step + 1 (paper: once), and equals compiled Case 1."""
    n_steps, dt = 40, 1e-3
    strategy = CountingZero()
    assert not strategy.compiled
    res, d = simulate_python(strategy, scheme, n_steps * dt, dt)
    ds = res.ds
    assert res.status == "completed" and ds.sizes["time"] == n_steps + 1
    calls = np.asarray(strategy.calls)  # type: ignore[attr-defined]
    t = ds.time.values
    if scheme == "rk4":
        assert calls.size == 4 * n_steps + 1
        h2 = 0.5 * dt
        expected = np.append(
            np.stack([t[:-1], t[:-1] + h2, t[:-1] + h2, t[:-1] + dt], axis=1).ravel(), t[-1]
        )
    else:
        assert calls.size == n_steps + 1
        expected = t
    np.testing.assert_allclose(calls, expected, rtol=0, atol=1e-12)
    compiled = run_dict(d).ds
    assert compiled.attrs["strategy"] == "pseudoinverse"
    for v in STATE_VARS + ("xdd_cmd",):
        a, b = ds[v].values, compiled[v].values
        assert a.shape == b.shape
        err = float(np.max(np.abs(a - b)))
        assert err <= 1e-12, f"{scheme} {v}: max |python - compiled| = {err:.3g}"


# --------------------------------------------------------------------------------------------
# 4. J N eps1 = 0 on the recorded runs
# --------------------------------------------------------------------------------------------
@IGNORE_FLEXARM_WARNINGS
@pytest.mark.parametrize("scheme", ["paper", "rk4", "adaptive"])
@pytest.mark.parametrize(
    ("arm", "strategy"),
    [
        ("paper", "pseudoinverse"),
        ("paper", "vibration"),
        ("paper", "vibration_mobility"),
        ("five_joint", "vibration_mobility"),
        ("paper", "weighted"),
        ("four_link", "weighted"),
    ],
)
def test_recorded_nominal_acceleration_is_the_command(arm, strategy, scheme):
    """J q'' + J' q' equals the recorded commanded x'' to 1e-9 m/s^2 at every row."""
    d = with_strategy(example(f"{arm}.toml"), strategy, scheme=scheme, t_end=0.5, dt=1e-3)
    res = run_dict(d)
    ds = res.ds
    assert res.status == "completed"
    model = flexarm.build(flexarm.from_dict(d)).model
    q, qd, qdd, xdd = (ds[v].values for v in ("q", "qd", "qdd", "xdd_cmd"))
    assert np.all(np.isfinite(xdd)) and np.all(np.isfinite(qdd))
    nominal = np.array(
        [
            jacobian(model, q[k]) @ qdd[k] + jacobian_dot_qd(model, q[k], qd[k])
            for k in range(q.shape[0])
        ]
    )
    err = float(np.max(np.abs(nominal - xdd)))
    assert err <= 1e-9, f"max |J q'' + J' q' - x''_cmd| = {err:.3g} m/s^2"
    if strategy != "pseudoinverse":  # the self-motion is really non-zero
        assert float(np.nanmax(ds.eps1_norm.values)) > 1e-6


# --------------------------------------------------------------------------------------------
# 5. a Python strategy's own diagnostic reaches the dataset and the CSV
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scheme", ["paper", "rk4"])
def test_python_strategy_diagnostic_reaches_dataset_and_csv(scheme, tmp_path):
    """A declared diagnostic of a Python strategy is a dataset variable and a CSV column."""
    res, _ = simulate_python(WithDiagnostic(), scheme, 0.02)
    ds = res.ds
    assert "my_diag" in ds.data_vars
    assert ds["my_diag"].dims == ("time",)
    assert ds["my_diag"].attrs["units"] == "1"
    assert ds["my_diag"].attrs["long_name"] == "test diagnostic"
    expected = 1.0 + ds.time.values  # the step's start, not an intermediate RK4 stage
    np.testing.assert_allclose(ds["my_diag"].values, expected, rtol=0, atol=1e-15)
    df = res.to_dataframe()
    assert "my_diag" in df.columns
    np.testing.assert_allclose(df["my_diag"].to_numpy(), expected, rtol=0, atol=1e-15)
    path = res.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert "my_diag" in header


# --------------------------------------------------------------------------------------------
# 6. Config pickling, build(Config), build(42)
# --------------------------------------------------------------------------------------------
def test_config_pickles_and_build_accepts_only_arm_or_config():
    """A Config pickles and round-trips; build takes a Config; build(42) names int."""
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    back = pickle.loads(pickle.dumps(cfg))
    assert isinstance(back, flexarm.Config)
    assert back == cfg
    assert flexarm.to_dict(back) == flexarm.to_dict(cfg)
    built = flexarm.build(back)
    assert (built.model.n_q, built.model.n_f) == (3, 2)
    np.testing.assert_array_equal(built.model.K, flexarm.build(cfg.arm).model.K)
    with pytest.raises(flexarm.InvalidConfig, match=r"\bint\b"):
        flexarm.build(42)


# --------------------------------------------------------------------------------------------
# 7. import flexarm stays light
# --------------------------------------------------------------------------------------------
def test_import_flexarm_loads_no_heavy_dependency():
    """import flexarm imports none of numba, scipy, xarray, pandas, matplotlib."""
    heavy = ("numba", "scipy", "xarray", "pandas", "matplotlib")
    code = (
        "import json, sys; import flexarm; "
        f"print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r})))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []

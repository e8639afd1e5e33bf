"""Plant replay (``flexarm.studies.replay``): a run's torques of eq. (10) on the full coupled plant.

The numbers in the docstrings were measured on the paper's example (vibration_mobility, the
paper scheme unless said otherwise) and are quoted in docs/validation.md.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.exceptions import FlexarmWarning, InvalidConfig, SimulationError
from flexarm.studies.compare import strategy_config
from flexarm.studies.replay import Gains, replay

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def paper(strategy: str = "vibration_mobility", **sim: Any) -> flexarm.Config:
    """The paper's example with its strategy swapped and simulation settings overridden."""
    overrides = [f"simulation.{k}={v}" for k, v in sim.items()]
    return strategy_config(flexarm.load(EXAMPLES / "paper.toml"), strategy, overrides)


def rigid(cfg: flexarm.Config, task: dict[str, Any] | None = None) -> flexarm.Config:
    """``cfg`` with every link rigid (and optionally another task)."""
    d = flexarm.to_dict(cfg)
    d.pop("limits", None)  # the flexible arm's motors: a rigid link 3 weighs ten times as much
    for link in d["arm"]["links"]:
        link["flexible"] = False
        link.pop("modes", None)
        link.pop("damping_ratio", None)
    if task is not None:
        d["task"] = task
    return flexarm.from_dict(d)


def run(cfg: flexarm.Config, **kw: Any) -> flexarm.Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        return flexarm.run(cfg, **kw)


@pytest.fixture(scope="module")
def short() -> flexarm.Result:
    """The paper's example over its first 0.3 s at dt = 1 ms."""
    return run(paper(t_end=0.3))


# ------------------------------------------------------------------------- eq. (10) check
def test_open_loop_drift_shrinks_at_the_paper_schemes_order():
    """dt 2 -> 1 -> 0.5 ms over 0.5 s: max EE drift 0.334 / 0.166 / 0.0827 mm (order 1.010,
    1.004), joint drift 0.0648 / 0.0318 / 0.0158 deg: eq. (10) is the inverse of the forward
    dynamics, and the drift is the paper scheme's own first-order error."""
    drift, joint = [], []
    for dt in (2e-3, 1e-3, 5e-4):
        m = replay(run(paper(t_end=0.5, dt=dt))).metrics()
        assert m["status"] == "completed"
        drift.append(m["max_ee_error_m"])
        joint.append(m["max_joint_error_rad"])
    order = np.log2(np.array(drift[:-1]) / np.array(drift[1:]))
    assert np.all(np.abs(order - 1.0) < 0.1), order
    assert np.all(np.abs(np.log2(np.array(joint[:-1]) / np.array(joint[1:])) - 1.0) < 0.1)
    assert drift[-1] < 1e-4  # 0.05 mm at 0.5 ms


@pytest.mark.slow
def test_open_loop_drift_of_rk4_shrinks_at_fourth_order():
    """RK4, dt 4 -> 2 -> 1 ms over 1 s: 5.2e-3 / 2.0e-4 / 7.8e-6 mm (order 4.7, 4.7; linear
    torque interpolation would cap it at 2: 0.081 / 0.021 / 0.0053 mm)."""
    drift = []
    for dt in (4e-3, 2e-3, 1e-3):
        drift.append(replay(run(paper(t_end=1.0, dt=dt, scheme="rk4"))).metrics())
    e = np.array([m["max_ee_error_m"] for m in drift])
    order = np.log2(e[:-1] / e[1:])
    assert np.all(order > 3.7), order
    assert e[-1] < 1e-7


def test_rigid_arm_replays_to_integrator_precision():
    """No flexural coordinates: eq. (10) is the exact inverse dynamics.  An RK4 run replays to
    1.2e-11 m, a prescribed joint motion (paper scheme, q(t) exact) to 3.3e-10 m: the
    integrators' tolerances.  (The paper scheme's resolved runs drift at first order, rigid
    or not: 0.67 mm at dt = 2 ms over 1 s.)"""
    r = run(rigid(paper("pseudoinverse", t_end=1.0, dt=2e-3, scheme="rk4")))
    assert r.ds.sizes["flex"] == 0
    m = replay(r).metrics()
    assert m["max_ee_error_m"] < 1e-9 and m["max_joint_error_rad"] < 1e-9
    joint = {"kind": "joint", "q_goal_deg": [90.0, -120.0, 30.0], "duration": 0.8, "hold": 0.2}
    m = replay(run(rigid(paper("pseudoinverse", t_end=1.0), joint))).metrics()
    assert m["max_ee_error_m"] < 1e-8 and m["max_joint_error_rad"] < 1e-8


def test_torques_are_recomputed_by_eq10_when_the_result_has_none():
    """A run without the torques output group replays exactly as one with it."""
    cfg = paper(t_end=0.2)
    with_tau = replay(run(cfg)).metrics()
    without = run(cfg, outputs=())
    assert not np.isfinite(without.ds["tau"].values).any()
    m = replay(without).metrics()
    assert m["max_ee_error_m"] == pytest.approx(with_tau["max_ee_error_m"], rel=1e-9)


# ------------------------------------------------------------------------ the plant's rhs
@pytest.mark.parametrize("closed_loop", [False, True])
def test_the_plant_rhs_solves_eq4_under_the_servo_and_the_bounds(closed_loop):
    """``plant_rhs_into`` at a random state: ``psi''`` satisfies ``M psi'' = g - h + [tau;
    -(K delta + C delta')]`` with ``tau`` the interpolant's torque (plus the servo on the
    interpolated references in closed loop) cut to the bounds; a mass matrix that is not
    positive definite is reported, not solved."""
    from flexarm.studies.replay import _Poly, plant_rhs_into

    rng = np.random.default_rng(7)
    nq, nf = 3, 2
    n = nq + nf
    cols = 3 * nq if closed_loop else nq
    times = np.array([0.0, 0.1, 0.2, 0.3])
    poly = _Poly(times, rng.normal(size=(4, 3, cols)))
    A = rng.normal(size=(n, n))
    M = A @ A.T + n * np.eye(n)
    h, g, y = rng.normal(size=n), rng.normal(size=n), rng.normal(size=2 * n)
    KC = rng.normal(size=(nf, 2 * n))
    kp, kd, t = 40.0, 9.0, 0.17
    bound = np.array([0.5, 5.0, 5.0])
    out, tau, e, Lc = np.empty(2 * n), np.zeros(nq), np.zeros(nq), np.zeros((n, n))
    assert plant_rhs_into(t, y, poly.x, poly.c, nq, closed_loop, kp, kd, -bound, bound, KC,
                          M, h, g, Lc, e, tau, out)  # fmt: skip
    s = poly.many(np.array([t]))[0]
    want = s[:nq]
    if closed_loop:
        want = want + M[:nq, :nq] @ (
            kp * (s[nq : 2 * nq] - y[:nq]) + kd * (s[2 * nq :] - y[n : n + nq])
        )
    want = np.clip(want, -bound, bound)
    np.testing.assert_allclose(tau, want, rtol=1e-13, atol=1e-13)
    assert abs(tau[0]) == 0.5 or abs(want[0]) < 0.5  # the bound is met where it binds
    np.testing.assert_array_equal(out[:n], y[n:])
    f = g - h
    f[:nq] += tau
    f[nq:] -= KC @ y
    np.testing.assert_allclose(M @ out[n:], f, rtol=1e-12, atol=1e-12)
    # no bounds: the interpolant's torque as it is
    plant_rhs_into(t, y, poly.x, poly.c, nq, False, kp, kd, np.zeros(0), np.zeros(0), KC, M,
                   h, g, Lc, e, tau, out)  # fmt: skip
    np.testing.assert_allclose(tau, s[:nq], rtol=1e-13, atol=1e-13)
    M[0, 0] = -1.0
    assert not plant_rhs_into(t, y, poly.x, poly.c, nq, closed_loop, kp, kd, -bound, bound,
                              KC, M, h, g, Lc, e, tau, out)  # fmt: skip


@pytest.mark.slow
# ---------------------------------------------------------------------------- closed loop
def test_closed_loop_follows_the_plan_where_open_loop_drifts():
    """First second at dt = 2 ms: open loop drifts 0.811 mm, the 20 Hz servo keeps the actual
    end-effector within 0.0150 mm of the plan (joints within 3.8e-4 deg)."""
    r = run(paper(t_end=1.0, dt=2e-3))
    o = replay(r).metrics()
    c = replay(r, closed_loop=True).metrics()
    assert c["status"] == "completed"
    assert o["max_ee_error_m"] > 5e-4
    assert c["max_ee_error_m"] < 3e-5
    assert c["max_ee_error_m"] < o["max_ee_error_m"] / 20
    assert math.degrees(c["max_joint_error_rad"]) < 1e-3


@pytest.mark.slow
def test_closed_loop_holds_the_plan_on_a_plant_it_was_not_made_for():
    """The same plan on a plant with an unmodelled 50 g payload at the tip (a config with the
    same coordinates is a model mismatch): open loop 57.8 mm (3.3 deg) off, the 20 Hz servo
    0.79 mm (1.2e-3 deg)."""
    r = run(paper(t_end=1.0, dt=2e-3))
    d = flexarm.to_dict(paper(t_end=1.0, dt=2e-3))
    d["arm"]["payload"] = {"mass": 0.05, "inertia": 0.0}
    plant = flexarm.from_dict(d)
    o = replay(r, config=plant).metrics()
    c = replay(r, config=plant, closed_loop=True).metrics()
    assert o["max_ee_error_m"] > 1e-2
    assert c["max_ee_error_m"] < 2e-3 and c["max_ee_error_m"] < o["max_ee_error_m"] / 20
    assert math.degrees(c["max_joint_error_rad"]) < 5e-3


@pytest.mark.slow
def test_stiffer_servo_tracks_the_joints_closer(short):
    """5 Hz: 7.1e-4 deg; 40 Hz: 9.7e-5 deg (max joint error over the first 0.3 s)."""
    soft = replay(short, closed_loop=True, gains=Gains(5.0, 1.0)).metrics()
    stiff = replay(short, closed_loop=True, gains=Gains(40.0, 1.0)).metrics()
    assert stiff["max_joint_error_rad"] < soft["max_joint_error_rad"]


@pytest.mark.slow
def test_torque_limits_saturate_and_are_reported(short):
    """Bounds below the plan's torques (joint 1 peaks at 30.2 N m, joint 2 at 5.6 N m; bounds
    15.1 and 4.5 N m): joint 1 saturates at every sample, joint 2 at 91 %, from t = 0; the
    actual end-effector falls 8.7 mm behind (7.4 um unsaturated)."""
    peak = np.abs(short.ds["tau"].values).max(axis=0)
    bounds = [0.5 * peak[0], 0.8 * peak[1], 10 * peak[2]]
    free = replay(short, closed_loop=True, limits=None)
    cut = replay(short, closed_loop=True, limits=bounds)
    m = cut.metrics()
    assert not free.saturated.any() and free.metrics()["saturated_samples"] == 0
    assert m["saturated_samples"] > 0 and 0 < m["saturated_fraction"] <= 1
    frac = m["saturated_fraction_joints"]
    assert frac[0] > 0 and frac[1] > 0 and frac[2] == 0
    assert m["first_saturation_s"] == pytest.approx(float(cut.time[cut.saturated.any(axis=1)][0]))
    assert np.all(np.abs(cut.tau) <= np.array(bounds) * (1 + 1e-12))
    assert m["max_ee_error_m"] > 10 * free.metrics()["max_ee_error_m"]
    # the same bounds from the model file's [limits] (limits="model", the default)
    d = flexarm.to_dict(paper(t_end=0.3))
    d["limits"] = {"tau_Nm": bounds}
    model = replay(short, flexarm.from_dict(d), closed_loop=True)
    np.testing.assert_array_equal(model.saturated, cut.saturated)
    assert model.tau_max == pytest.approx(tuple(bounds))


# ------------------------------------------------------------------------- early stops, errors
def test_a_run_that_stopped_is_replayed_up_to_its_stop():
    d = flexarm.to_dict(paper("pseudoinverse", t_end=1.0))
    d["limits"] = {"qd_deg_s": 5.0}
    r = run(flexarm.from_dict(d))
    assert r.status == "limit exceeded"
    with pytest.warns(FlexarmWarning, match="stopped early"):
        rp = replay(r)
    assert rp.plan_status == "limit exceeded" and rp.status == "completed"
    assert rp.time[-1] == r.time[-1] and rp.time.size == r.time.size


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"gains": Gains}, "gains must be a flexarm.studies.replay.Gains"),
        ({"limits": [1.0, -2.0, 3.0]}, "one number > 0 per joint"),
        ({"limits": [1.0, 2.0]}, "one number > 0 per joint (3)"),
        ({"limits": "tight"}, "limits must be 'model'"),
        ({"interpolation": "quintic"}, "interpolation 'quintic' unknown"),
        ({"rtol": 0.0}, "rtol must be a number > 0"),
        ({"method": "Euler"}, "method 'Euler' unknown"),
    ],
)
def test_bad_settings_are_invalid_config(short, kwargs, fragment):
    with pytest.raises(InvalidConfig) as err:
        replay(short, closed_loop=True, **kwargs)
    assert fragment in str(err.value)


@pytest.mark.parametrize(
    ("f", "zeta", "fragment"),
    [
        (-20.0, 1.0, "frequency_hz must be a finite number > 0"),
        (0.0, 1.0, "frequency_hz must be a finite number > 0"),
        (math.nan, 1.0, "frequency_hz must be a finite number > 0"),
        (20.0, -0.1, "damping_ratio must be a finite number >= 0"),
        (20.0, math.inf, "damping_ratio must be a finite number >= 0"),
    ],
)
def test_bad_gains_are_invalid_config(f, zeta, fragment):
    with pytest.raises(InvalidConfig) as err:
        Gains(f, zeta)
    assert fragment in str(err.value)


def test_a_result_without_the_states_or_its_model_is_refused(short, synthetic_result):
    ds = short.ds.copy(deep=True)
    ds["phid"].values[5, 0] = np.nan
    with pytest.raises(SimulationError, match="'phid' is not finite at t = 0.005 s"):
        replay(flexarm.Result(ds))
    ds = short.ds.copy(deep=True)
    ds.attrs["config_toml"] = ""
    with pytest.raises(InvalidConfig, match="stores no model file"):
        replay(flexarm.Result(ds))
    with pytest.raises(
        InvalidConfig, match="4 joints and 4 flexural coordinates, the result 3 and 2"
    ):
        replay(short, flexarm.load(EXAMPLES / "four_link.toml"))
    with pytest.raises(InvalidConfig):  # its config_toml is no model file
        replay(synthetic_result)
    with pytest.raises(InvalidConfig, match="needs a flexarm Result"):
        replay(short.ds)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------- CLI, compare
@pytest.mark.slow
def test_replay_command_writes_its_files(short, tmp_path):
    src = short.save(tmp_path, "paper-short")["nc"]
    out = tmp_path / "replay"
    res = CliRunner().invoke(app, ["replay", str(src), "--closed-loop", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "EE max" in res.output and "closed loop" in res.output
    for loop in ("open", "closed"):
        ds = xr.load_dataset(out / f"paper-short-replay-{loop}.nc", engine="scipy")
        assert ds.sizes["time"] == short.time.size and ds.attrs["loop"] == loop
        head = (out / f"paper-short-replay-{loop}.csv").read_text().splitlines()[0]
        assert head.startswith("t_s,q1_plan_rad") and "ee_error_m" in head
    metrics = json.loads((out / "paper-short-replay.json").read_text())
    assert metrics["closed"]["max_ee_error_m"] < metrics["open"]["max_ee_error_m"]
    assert (out / "figures" / "paper-short-replay.png").stat().st_size > 0
    assert not list(out.rglob(".*tmp*"))  # atomic writes leave no temporary file


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--frequency-hz", "-5"], "frequency_hz must be a finite number > 0"),
        (["--tau-max-nm", "a,b"], "--tau-max-nm needs numbers"),
    ],
)
def test_replay_command_reports_bad_options(short, tmp_path, args, needle):
    src = short.save(tmp_path, "paper-short")["nc"]
    res = CliRunner().invoke(app, ["replay", str(src), *args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and isinstance(res.exception, SystemExit)
    assert needle in res.output and "Traceback" not in res.output


@pytest.mark.slow
def test_compare_reports_the_replay_of_each_strategy():
    from flexarm.studies.compare import compare

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    cmp = compare(cfg, ["pseudoinverse", "vibration"], None, ["simulation.t_end=0.3"], replay=True)
    t = cmp.table
    assert np.all(np.isfinite(t["replay_open_mm"])) and np.all(np.isfinite(t["replay_closed_mm"]))
    assert np.all(t["replay_closed_mm"] < t["replay_open_mm"])
    assert any(f.startswith("Plant replay of the completed runs") for f in cmp.findings)
    plain = compare(cfg, ["pseudoinverse"], None, ["simulation.t_end=0.3"])
    assert "replay_open_mm" not in plain.table.columns


def test_a_stopped_replay_is_not_a_clean_number_in_the_table(monkeypatch):
    """compare's replay cells carry the replay's status; a stopped one is left out of the range."""
    from flexarm.studies import compare as cmp_mod
    from flexarm.studies import replay as replay_mod

    real = replay_mod.replay

    def stopped(result, closed_loop=False, **kw):  # an open-loop replay that diverged half-way
        rp = real(result, closed_loop=closed_loop, **kw)
        if closed_loop:
            return rp
        import dataclasses

        half = rp.time.size // 2
        cut = {
            f.name: getattr(rp, f.name)[:half]
            for f in dataclasses.fields(rp)
            if isinstance(getattr(rp, f.name), np.ndarray)
            and getattr(rp, f.name).ndim >= 1
            and getattr(rp, f.name).shape[0] == rp.time.size
        }
        return dataclasses.replace(rp, status="diverged", **cut)

    monkeypatch.setattr(replay_mod, "replay", stopped)
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    cmp = cmp_mod.compare(cfg, ["pseudoinverse"], None, ["simulation.t_end=0.1"], replay=True)
    row = cmp.table.loc["pseudoinverse"]
    assert row["replay_open_status"].startswith("diverged at")
    assert row["replay_closed_status"] == "completed"
    assert "(diverged at" in cmp_mod.markdown_table(cmp.table)
    assert any("open-loop replay of `pseudoinverse` stopped" in f for f in cmp.findings)
    assert not any(f.startswith("Plant replay of the completed runs") for f in cmp.findings)
    assert not any(f.startswith("Best open-loop") for f in cmp.findings)  # never crowned


@pytest.mark.slow
def test_open_loop_replay_of_a_multi_flexible_arm_runs_through_the_hold():
    """four_link, open loop: the replay crosses the task's breakpoints and replays the hold.

    It stopped at t = 1 s with "the mass matrix became singular": the integrator's first trial
    step of a piece overshot the stiff flexural modes, and that non-finite trial state was
    reported as a singular mass matrix.
    """
    from flexarm.studies.replay import replay

    cfg = flexarm.load(EXAMPLES / "four_link.toml")
    d = flexarm.config.to_dict(cfg)
    d["strategy"] = {"name": "pseudoinverse"}
    d["simulation"]["t_end"] = 3.0  # the motion ends at 2.5 s: half a second of hold
    run = flexarm.run(flexarm.config.from_dict(d))
    rp = replay(run)
    assert rp.status == "completed", rp.message
    assert rp.time[-1] == pytest.approx(3.0)
    assert np.all(np.isfinite(rp.ee_error))


def test_a_stopped_replay_ends_with_a_mark_in_the_figure():
    """A replay that stopped ends with an X and says how it stopped in the legend."""
    import dataclasses

    from flexarm.studies.replay import figure, replay

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    d = flexarm.config.to_dict(cfg)
    d["simulation"]["t_end"] = 0.2
    rp = replay(flexarm.run(flexarm.config.from_dict(d)))
    half = rp.time.size // 2
    cut = {
        f.name: getattr(rp, f.name)[:half]
        for f in dataclasses.fields(rp)
        if isinstance(getattr(rp, f.name), np.ndarray) and getattr(rp, f.name).ndim >= 1
        and getattr(rp, f.name).shape[0] == rp.time.size
    }  # fmt: skip
    fig = figure([dataclasses.replace(rp, status="diverged", **cut)])
    ax_err = fig.axes[1]
    assert any(ln.get_marker() == "X" for ln in ax_err.lines)
    assert any("diverged at" in ln.get_label() for ln in ax_err.lines)

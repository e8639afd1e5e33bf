"""``planned`` (a self-motion planned over the motion) and ``flexarm optimal`` on the paper's arm.

The optimisation tests share one optimisation of the paper's example (the joints at rest at
the end, the peak joint speed bounded by the pseudo-inverse's); the objectives other than the
residual are slow (about a minute each) and marked so.
"""

from __future__ import annotations

import copy
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import flexarm
from flexarm.kinematics import jacobian, jacobian_dot_qd
from flexarm.step import resolve, step_context
from flexarm.strategies import make
from flexarm.studies.compare import row_of, strategy_config

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
COEFS = [0.8, -0.4, 1.2, 0.3, -0.9, 0.5, 0.1, -0.2, 0.7, -1.1]


def paper(strategy: dict[str, Any] | None = None, **sim: Any) -> flexarm.Config:
    d = flexarm.to_dict(flexarm.load(EXAMPLES / "paper.toml"))
    d["strategy"] = copy.deepcopy(strategy or {"name": "pseudoinverse"})
    d["simulation"].update(sim)
    return flexarm.from_dict(d)


def run(cfg: flexarm.Config, outputs: tuple[str, ...] = ()) -> flexarm.Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        return flexarm.run(cfg, outputs=outputs)


# ---------------------------------------------------------------------------------- planned
@pytest.mark.parametrize("coefficients", [[0.0] * 12, []])
def test_planned_with_zero_coefficients_is_the_pseudoinverse(coefficients):
    p = run(paper())
    z = run(paper({"name": "planned", "coefficients": coefficients, "horizon": 3.0}))
    assert z.status == p.status == "completed"
    for v in ("q", "qd", "qdd", "phi", "phid"):
        np.testing.assert_array_equal(z.ds[v].values, p.ds[v].values)


def test_bspline_is_scipys_clamped_uniform_spline():
    from scipy.interpolate import BSpline

    from flexarm.strategies.planned import bspline_value
    from flexarm.studies.optimal import knot_vector

    rng = np.random.default_rng(1)
    for K, T in ((4, 1.0), (7, 2.5), (30, 3.0)):
        c = rng.normal(size=K)
        spline = BSpline(knot_vector(K, T), c, 3)
        u = np.linspace(0.0, T * (1 - 1e-9), 501)
        got = np.array([bspline_value(c, T, x) for x in u])
        np.testing.assert_allclose(got, spline(u), atol=1e-12)
        assert bspline_value(c, T, T) == 0.0 and bspline_value(c, T, T + 0.1) == 0.0
        assert bspline_value(c, T, 0.0) == pytest.approx(c[0])


def test_planned_self_motion_is_the_unit_null_vector_times_s():
    """eps1 = s(t) n(q): J eps1 = 0, |eps1| = |s(t)|, and the sign of n is continuous."""
    from flexarm.strategies.planned import bspline_value

    cfg = paper()
    model = flexarm.build(cfg).model
    strategy = make("planned", {"coefficients": COEFS, "horizon": 3.0})
    rng = np.random.default_rng(3)
    prev = None
    q = np.asarray(cfg.initial.q)
    for k in range(40):
        t = 3.0 * k / 40
        q = q + rng.normal(0.0, 0.02, 3)  # a small step: n must not flip
        ctx = step_context(model, t, q, np.zeros(3), np.zeros(2), np.zeros(2), np.zeros(2),
                           np.zeros(3), math.nan)  # fmt: skip
        eps1 = strategy.self_motion(ctx).eps1
        s = bspline_value(np.asarray(COEFS), 3.0, t)
        np.testing.assert_allclose(jacobian(model, q) @ eps1, 0.0, atol=1e-12)
        assert np.linalg.norm(eps1) == pytest.approx(abs(s), rel=1e-12)
        n = eps1 / s
        if prev is not None:
            assert float(n @ prev) > 0.9
        prev = n


def test_planned_leaves_the_nominal_end_effector():
    """J q'' + J' q' = x''_c on every row of a planned run (N eps1 is applied in step.finish)."""
    cfg = paper({"name": "planned", "coefficients": COEFS, "horizon": 3.0})
    r = run(cfg)
    p = run(paper())
    model = flexarm.build(cfg).model
    q, qd, qdd, xdd = (r.ds[v].values for v in ("q", "qd", "qdd", "xdd_cmd"))
    assert r.status == "completed"
    assert float(np.max(np.abs(q - p.ds["q"].values))) > 1e-2  # it does move the joints
    for k in range(0, q.shape[0], 37):
        nominal = jacobian(model, q[k]) @ qdd[k] + jacobian_dot_qd(model, q[k], qd[k])
        np.testing.assert_allclose(nominal, xdd[k], atol=1e-9)
    # and through the Python-level resolve
    strategy = make("planned", {"coefficients": COEFS, "horizon": 3.0})
    ctx = step_context(model, 1.3, q[1300], qd[1300], r.ds["phi"].values[1300],
                       r.ds["phid"].values[1300], xdd[1300], qd[1300], math.nan)  # fmt: skip
    cmd = resolve(strategy, ctx)
    nominal = jacobian(model, q[1300]) @ cmd.qdd + jacobian_dot_qd(model, q[1300], qd[1300])
    np.testing.assert_allclose(nominal, xdd[1300], atol=1e-9)


@pytest.mark.parametrize(
    ("params", "fragment"),
    [
        ({"coefficients": [1.0, 2.0, 3.0], "horizon": 3.0}, "needs 1 x K entries with K >= 4"),
        ({"coefficients": [1.0] * 6}, "strategy.horizon must be > 0"),
        ({"coefficients": [1.0] * 6, "horizon": 3.0, "basis": [1.0, 0.0]}, "strategy.basis"),
        ({"coefficients": [1.0, math.nan, 0, 0], "horizon": 3.0}, "must be a finite number"),
    ],
)
def test_bad_planned_parameters_name_the_field(params, fragment):
    with pytest.raises(flexarm.InvalidConfig) as err:
        run(paper({"name": "planned", **params}))
    assert fragment in str(err.value)


# ---------------------------------------------------------------------------------- optimal
@pytest.fixture(scope="module")
def greedy() -> dict[str, flexarm.Result]:
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        return {n: flexarm.run(strategy_config(cfg, n)) for n in ("pseudoinverse", "weighted")}


def optimise(objective: str, greedy: dict[str, Any], **kw: Any) -> Any:
    from flexarm.studies.optimal import optimise as opt

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    return opt(cfg, objective, kw.pop("peak_speed", None), True, 30, threads=2, greedy=greedy, **kw)


@pytest.fixture(scope="module")
def residual_plan(greedy):
    return optimise("residual", greedy)


def rows(plan, greedy):
    return (
        plan.table.loc["optimal"],
        row_of(greedy["pseudoinverse"], 0),
        row_of(greedy["weighted"], 0),
    )


@pytest.mark.slow
def test_optimal_residual_is_at_most_5_percent_of_the_pseudoinverse(residual_plan, greedy):
    """Peak joint speed bounded by the pseudo-inverse's, joints at rest at the end."""
    opt, pinv, wtd = rows(residual_plan, greedy)
    assert opt["status"] == "completed"
    for key in ("residual_mm", "locked_residual_mm"):
        assert opt[key] <= 0.05 * pinv[key], key
        assert opt[key] <= wtd[key], key


@pytest.mark.slow
def test_optimal_plan_meets_its_constraints(residual_plan, greedy):
    opt, pinv, wtd = rows(residual_plan, greedy)
    assert residual_plan.violation <= 1e-5
    assert opt["peak_qd_deg_s"] <= pinv["peak_qd_deg_s"] * (1 + 1e-5)  # the bound
    assert opt["qd_after_1s_deg_s"] < 0.01  # at rest (pseudo-inverse: 27.9 deg/s)
    assert opt["qd_final_deg_s"] < 0.01


@pytest.mark.slow
def test_optimal_nominal_tracking_is_the_greedy_runs(residual_plan, greedy):
    """The self-motion cannot move the nominal end-effector: its error is theirs (within 1 %)."""
    opt, pinv, wtd = rows(residual_plan, greedy)
    for ref in (pinv, wtd):
        assert opt["max_err_nominal_mm"] == pytest.approx(ref["max_err_nominal_mm"], rel=0.01)


@pytest.mark.slow
def test_optimal_plan_is_a_reproducible_planned_run(residual_plan):
    """The Result is a planned run of the plan's model file; the shooter measured the same."""
    from flexarm.config import dumps, loads
    from flexarm.studies.compare import locked_residual
    from flexarm.studies.optimal import Shooter

    r = residual_plan.result
    assert r.ds.attrs["strategy"] == "planned"
    again = run(loads(dumps(residual_plan.config)))
    np.testing.assert_array_equal(again.ds["q"].values, r.ds["q"].values)
    with Shooter(residual_plan.config, 30, threads=1) as sh:
        ev = sh.evaluate([residual_plan.coefficients])[0]
    k = int(np.searchsorted(r.time, 3.0 - 1e-9))
    assert ev.locked == pytest.approx(locked_residual(r, k), rel=1e-9)
    assert ev.peak == pytest.approx(float(np.abs(r.ds["qd"].values).max()), rel=1e-12)


@pytest.mark.slow
def test_the_optimal_plan_replays_on_the_plant(residual_plan):
    """The plan's torques of eq. (10) drive the full coupled plant (flexarm.studies.replay).  With
    the joint servo (20 Hz, damping ratio 1) the actual end-effector stays within 15.4 um of the
    plan over the 4 s at dt = 1 ms.  Open loop it drifts as any other plan does at that step:
    0.463 mm, the pseudo-inverse's plan 0.504 mm (the paper scheme's first-order drift,
    halved with the step: 0.925 / 0.463 / 0.231 mm at 2 / 1 / 0.5 ms; tests/test_replay.py
    checks that order)."""
    from flexarm.studies.replay import replay

    closed = replay(residual_plan.result, closed_loop=True).metrics()
    assert closed["status"] == "completed"
    assert closed["max_ee_error_m"] < 3e-5
    opened = replay(residual_plan.result).metrics()
    assert opened["status"] == "completed"
    assert opened["max_ee_error_m"] < 8e-4
    assert math.degrees(opened["max_joint_error_rad"]) < 0.06
    d = flexarm.to_dict(residual_plan.config)
    d["strategy"] = {"name": "pseudoinverse"}
    other = replay(run(flexarm.from_dict(d))).metrics()["max_ee_error_m"]
    assert 0.5 < opened["max_ee_error_m"] / other < 2.0


@pytest.mark.slow
@pytest.mark.parametrize(("objective", "key"), [("rms", "rms_ee_mm"), ("peak", "peak_qd_deg_s")])
def test_optimal_is_never_worse_than_the_greedy_strategies(objective, key, greedy):
    """On its own objective at a peak-speed bound both greedy runs keep (and at rest at the end).

    The bound is the larger greedy peak: weighted's (61.5 deg/s) is above the pseudo-inverse's
    (57.8) since its light speed weight during the motion (w_task).
    """
    bound = max(row_of(greedy[n], 0)["peak_qd_deg_s"] for n in greedy)
    plan = optimise(objective, greedy, starts=("zero",), maxiter=40, peak_speed=bound)
    opt, pinv, wtd = rows(plan, greedy)
    assert opt["status"] == "completed"
    assert opt[key] <= pinv[key] and opt[key] <= wtd[key]
    assert opt["peak_qd_deg_s"] <= bound * (1 + 1e-4)
    assert opt["qd_after_1s_deg_s"] < 0.05


@pytest.mark.slow
def test_optimal_command_writes_a_reproducible_plan(tmp_path):
    from typer.testing import CliRunner

    from flexarm.cli import app

    out = tmp_path / "plan"
    res = CliRunner().invoke(
        app,
        [
            "optimal",
            str(EXAMPLES / "paper.toml"),
            "--rest",
            "--knots",
            "12",
            "--maxiter",
            "8",
            "--max-residual",
            "inf",
            "--out",
            str(out),
        ],
    )  # fmt: skip  (8 iterations reach the 1 % cap only just: the files are the point here)
    assert res.exit_code == 0, res.output
    for name in ("optimal.toml", "optimal.nc", "optimal.csv", "optimal_table.csv"):
        assert (out / name).is_file(), name
    plan = flexarm.load(out / "optimal.toml")
    assert plan.strategy.name == "planned" and len(plan.strategy.params["coefficients"]) == 12
    again = run(plan)
    saved = flexarm.Result.load(out / "optimal.nc")
    np.testing.assert_allclose(again.ds["q"].values, saved.ds["q"].values, rtol=0, atol=1e-12)
    bad = CliRunner().invoke(app, ["optimal", str(EXAMPLES / "paper.toml"), "--objective", "x"])
    assert bad.exit_code == 2


@pytest.mark.slow
def test_optimal_with_two_redundant_joints_uses_the_null_space_basis():
    """The four-link arm (two redundant joints, a two-column basis): with the peak joint speed
    bounded by the pseudo-inverse's and the joints at rest, the residual is <= 5 % of its."""
    from flexarm.studies.optimal import optimise

    cfg = flexarm.load(Path(__file__).resolve().parents[1] / "examples" / "four_link.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        plan = optimise(cfg, rest=True, knots=10, starts=("zero",))
    t = plan.table
    assert plan.coefficients.size == 2 * 10  # K coefficients per null-space direction
    assert t.loc["optimal", "status"] == "completed"
    assert t.loc["optimal", "residual_mm"] <= 0.05 * t.loc["pseudoinverse", "residual_mm"]
    assert t.loc["optimal", "peak_qd_deg_s"] <= t.loc["pseudoinverse", "peak_qd_deg_s"] * (1 + 1e-3)
    assert t.loc["optimal", "qd_after_1s_deg_s"] < 1.0


@pytest.mark.slow
def test_an_infeasible_bound_gives_an_infeasible_plan_never_a_solution(tmp_path):
    """Bound 30 deg/s with the joints at rest on the paper arm: no plan meets it.

    The plan says so (status, the violated constraint and by how much, in the plan and its
    Result), a FlexarmWarning says so, and the CLI exits with code 3.
    """
    from typer.testing import CliRunner

    from flexarm.cli import app
    from flexarm.exceptions import FlexarmWarning
    from flexarm.studies.optimal import optimise

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with pytest.warns(FlexarmWarning, match="no start found a plan that meets its constraints"):
        plan = optimise(cfg, "residual", 30.0, rest=True, knots=8, maxiter=5)
    assert plan.status == "infeasible" and not plan.feasible
    assert "against the bound 30 deg/s" in plan.violated
    # no plan below the suggested bound was found, and it is one a plan met
    assert plan.suggested_bound is None or math.degrees(plan.suggested_bound) > 30.0
    assert plan.result.attrs["plan_status"] == "infeasible"
    res = CliRunner().invoke(
        app,
        ["optimal", str(EXAMPLES / "paper.toml"), "--peak-speed", "30", "--rest"]
        + ["--maxiter", "5", "--knots", "8", "--out", str(tmp_path / "o")],
    )
    assert res.exit_code == 3 and "infeasible:" in res.output


@pytest.mark.slow
def test_an_unbounded_plan_is_feasible():
    from flexarm.studies.optimal import optimise

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    plan = optimise(cfg, "residual", math.inf, rest=False, knots=8, maxiter=3, max_residual=None)
    assert plan.status == "feasible" and plan.violated == ""
    assert plan.result.attrs["plan_status"] == "feasible"


def test_an_interrupted_optimisation_keeps_its_best_plan_so_far():
    """Ctrl-C during SLSQP: the plan is the best iterate so far, flagged as interrupted."""
    from flexarm.exceptions import FlexarmWarning
    from flexarm.studies.optimal import optimise

    def stop_at_the_third(info):
        if info["iteration"] == 3:
            raise KeyboardInterrupt

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with pytest.warns(FlexarmWarning, match="interrupted after 3 iterations"):
        plan = optimise(
            cfg, "residual", math.inf, knots=8, maxiter=20, progress=stop_at_the_third,
            max_residual=None,
        )  # fmt: skip
    assert plan.interrupted and plan.result.status in ("completed", "diverged")
    from flexarm.studies.optimal import FEAS_TOL

    feasible = [o.objective for o in plan.starts if o.violation <= FEAS_TOL * 10]
    assert feasible and plan.objective <= min(feasible) + 1e-12  # the best that meets the limits


@pytest.mark.slow
def test_a_residual_cap_is_a_constraint_of_every_objective():
    """rms with --max-residual 0.05: the plan keeps 5 % of the pseudo-inverse's locked residual
    (without the cap it left 0.12 mm of 0.975), or says it is infeasible."""
    from flexarm.studies.optimal import optimise

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    plan = optimise(cfg, "rms", math.inf, knots=8, maxiter=12, max_residual=0.05)
    got = plan.table.loc["optimal", "locked_residual_mm"]
    cap = 0.05 * plan.table.loc["pseudoinverse", "locked_residual_mm"]
    assert (plan.feasible and got <= cap * 1.01) or (not plan.feasible and "cap" in plan.violated)


def test_a_residual_cap_must_be_positive():
    from flexarm.exceptions import InvalidConfig
    from flexarm.studies.optimal import optimise

    with pytest.raises(InvalidConfig, match="--max-residual"):
        optimise(flexarm.load(EXAMPLES / "paper.toml"), "rms", math.inf, max_residual=-0.1)


@pytest.mark.slow
def test_an_infeasible_bound_suggests_the_tightest_bound_a_plan_met():
    """Bound 30 deg/s: the continuation towards it stops where no plan is feasible, and the
    last bound that had one is suggested; that bound, asked for, gives a feasible plan."""
    from flexarm.exceptions import FlexarmWarning
    from flexarm.studies.optimal import optimise

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with pytest.warns(FlexarmWarning, match="try --peak-speed"):
        plan = optimise(cfg, "residual", 30.0, rest=True, knots=8, maxiter=20)
    assert plan.suggested_bound is not None
    b = math.degrees(plan.suggested_bound)
    assert 30.0 < b < 80.0
    again = optimise(cfg, "residual", math.ceil(b * 10) / 10, rest=True, knots=8, maxiter=20)
    assert again.feasible, again.violated


@pytest.mark.slow
def test_the_default_cap_is_one_percent_of_the_pseudoinverses_residual(residual_plan):
    from flexarm.studies.optimal import DEFAULT_MAX_RESIDUAL

    assert DEFAULT_MAX_RESIDUAL == 0.01 and residual_plan.max_residual == 0.01
    t = residual_plan.table
    assert (
        t.loc["optimal", "locked_residual_mm"]
        <= 0.01 * t.loc["pseudoinverse", "locked_residual_mm"]
    )


@pytest.mark.slow
def test_the_default_planner_finds_the_better_family(greedy):
    """rms at 52 deg/s with the joints at rest (every greedy strategy needs >= 57 deg/s): the
    continuation (no bound first, then 52) ends well below the direct starts from zero and
    from weighted (0.63 against 0.73 mm RMS measured), meets its constraints, leaves under 1 %
    of the pseudo-inverse's residual and beats the greedy strategies on RMS and residual."""
    plan = optimise("rms", greedy, peak_speed=52.0)
    assert plan.feasible, plan.violated
    by = {o.name.split(" @ ")[0]: o for o in plan.starts}
    assert set(by) == {"continued", "zero", "weighted"}
    assert plan.objective == by["continued"].objective
    assert by["continued"].objective < 0.85 * min(by["zero"].objective, by["weighted"].objective)
    assert all(o.iterations < 100 for o in plan.starts)  # stopped by a test, not the limit
    opt = plan.table.loc["optimal"]
    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        zvd = row_of(flexarm.run(strategy_config(cfg, "zvd_shaper")), 0)
    for ref in (row_of(greedy["pseudoinverse"], 0), row_of(greedy["weighted"], 0), zvd):
        assert ref["peak_qd_deg_s"] > 52.0
        assert opt["rms_ee_mm"] < ref["rms_ee_mm"] and opt["residual_mm"] < ref["residual_mm"]
    assert opt["residual_mm"] < 0.01 * row_of(greedy["pseudoinverse"], 0)["residual_mm"]
    assert opt["peak_qd_deg_s"] <= 52.0 * (1 + 1e-3) and opt["qd_after_1s_deg_s"] < 0.05


@pytest.mark.slow
def test_the_pareto_front_is_monotone_and_every_point_meets_its_constraints():
    from flexarm.studies.optimal import pareto

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    front = pareto(
        cfg, bounds=[45.0, 50.0, 57.8], maxiter=60, strategies=["pseudoinverse", "weighted"]
    )
    df = front.table.sort_values("bound_deg_s")
    pinv = front.greedy.loc["pseudoinverse"]
    assert list(df["plan_status"]) == ["feasible"] * 3
    assert np.all(np.diff(df["objective"].to_numpy()) <= 1e-12)  # never rises as it loosens
    for _, row in df.iterrows():
        assert row["plan_bound_deg_s"] <= row["bound_deg_s"]
        assert row["peak_qd_deg_s"] <= row["bound_deg_s"] * (1 + 1e-3)
        assert row["locked_residual_mm"] <= 0.0101 * pinv["locked_residual_mm"]
        assert row["qd_after_1s_deg_s"] < 1.0


@pytest.mark.parametrize("example", ["paper.toml", "four_link.toml"])
def test_a_gradient_batch_reuses_the_shared_prefix_bit_for_bit(example, monkeypatch):
    """The perturbed runs of a forward-difference gradient start from the base run's state
    where the changed coefficient's spline support begins: every measure equals the full
    runs' exactly (and with the runs cut after the motion, as --rest does), the torque
    limits' constraints of the paper's motors among them (their earlier rows reused too)."""
    import flexarm.studies.optimal as optimal
    from flexarm.studies.optimal import Shooter

    monkeypatch.setattr(optimal, "TORQUE_LAZY", math.inf)  # every torque measured (below)
    cfg = flexarm.load(EXAMPLES / example)
    assert (cfg.limits.tau is not None) == (example == "paper.toml")
    with Shooter(cfg, 8, threads=2) as sh:
        c = np.random.default_rng(1).normal(size=sh.n_c) * 0.3
        assert sh.first_row(0) == 0 and sh.first_row(sh.knots - 1) > 0
        for rows in (None, sh.k_end + 2):
            fast = sh.gradient_batch(c, 1e-6, rows)
            full = sh.evaluate([c] + [c + 1e-6 * e for e in np.eye(sh.n_c)], rows)
            for a, b in zip(fast, full, strict=True):
                assert (a.ok, a.res2, a.rms2, a.peak) == (b.ok, b.res2, b.rms2, b.peak)
                for x, y in (
                    (a.windows, b.windows),
                    (a.rest, b.rest),
                    (a.limits, b.limits),
                    (a.speed_limits, b.speed_limits),
                    (a.torque_limits, b.torque_limits),
                ):
                    np.testing.assert_array_equal(x, y)
            if example == "paper.toml":
                assert fast[0].torque_limits.size and fast[0].speed_limits.size


def test_a_gradient_batch_far_from_the_torque_limits_reuses_the_base_runs_torques():
    """With every torque at least TORQUE_LAZY below its limit in the base run, the perturbed
    runs carry the base's torque constraints (an inactive constraint, zero gradient) and
    compute no torques; their own torques are as far from the limits."""
    from flexarm.studies.optimal import TORQUE_LAZY, Shooter

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    with Shooter(cfg, 8, threads=2) as sh:
        c = np.random.default_rng(1).normal(size=sh.n_c) * 0.3
        nb = -(-sh.plan.rows // sh.window)
        fast = sh.gradient_batch(c, 1e-6)
        full = sh.evaluate([c] + [c + 1e-6 * e for e in np.eye(sh.n_c)])
        assert fast[0].torque_limits.shape == (nb,)  # one constraint a window
        assert fast[0].torque_limits.min() > TORQUE_LAZY  # the lazy case
        for a, b in zip(fast, full, strict=True):
            np.testing.assert_array_equal(a.torque_limits, fast[0].torque_limits)
            np.testing.assert_array_equal(a.limits, b.limits)
            assert b.torque_limits.min() > 0.9 * TORQUE_LAZY  # inactive in every run
            assert (a.res2, a.rms2, a.peak) == (b.res2, b.rms2, b.peak)


@pytest.mark.slow
def test_a_torque_weight_trades_vibration_for_torque():
    """rms with a torque weight: the plan's mean square joint torque falls, its RMS vibration
    rises (measured at K = 30, 58 deg/s: 47.5 / 19.3 / 11.3 N m peak for weights 0 / 0.1 /
    0.5, at 0.545 / 0.723 / 0.812 mm RMS)."""
    from flexarm.studies.optimal import Shooter, optimise

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    kw: dict[str, Any] = dict(knots=8, maxiter=15, max_residual=None, starts=("zero",))
    plans = [optimise(cfg, "rms", math.inf, True, torque_weight=w, **kw) for w in (0.0, 1.0)]
    with Shooter(cfg, 8, threads=2) as sh:
        sh.measure_torque()
        ev = sh.evaluate([p.coefficients for p in plans])
    assert ev[1].tau2 < 0.8 * ev[0].tau2
    assert ev[1].rms2 > ev[0].rms2
    with pytest.raises(flexarm.InvalidConfig, match="--torque-weight"):
        optimise(cfg, "rms", math.inf, torque_weight=-1.0)


@pytest.mark.slow
def test_with_two_redundant_joints_infeasible_is_never_a_solution_and_the_front_is_monotone():
    """four_link (two self-motion directions): bound 20 deg/s ends infeasible; the Pareto front
    at 45 and 52.9 deg/s is feasible, meets its constraints and does not rise as it loosens."""
    from flexarm.studies.optimal import optimise, pareto

    cfg = flexarm.load(EXAMPLES / "four_link.toml")
    with pytest.warns(flexarm.FlexarmWarning, match="no start found a plan"):
        bad = optimise(cfg, "residual", 20.0, rest=True, knots=8, maxiter=5)
    assert bad.status == "infeasible" and bad.result.attrs["plan_status"] == "infeasible"
    front = pareto(
        cfg, bounds=[45.0, 52.9], knots=10, maxiter=30, strategies=["pseudoinverse", "weighted"]
    )
    df = front.table.sort_values("bound_deg_s")
    pinv = front.greedy.loc["pseudoinverse"]
    assert list(df["plan_status"]) == ["feasible"] * 2
    assert np.all(np.diff(df["objective"].to_numpy()) <= 1e-12)
    for _, row in df.iterrows():
        assert row["peak_qd_deg_s"] <= row["bound_deg_s"] * (1 + 1e-3)
        assert row["locked_residual_mm"] <= 0.0101 * pinv["locked_residual_mm"]
        assert row["qd_after_1s_deg_s"] < 1.0

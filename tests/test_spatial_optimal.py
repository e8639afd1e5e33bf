"""The spatial planner (``flexarm.spatial.optimal``): ``planned`` on a spatial arm, by shooting.

Checked: the spatial locked-mode amplitudes and tip gains are the planar model's on the paper
arm described in 3-D (two independent derivations); a plan on that arm meets its constraints
(peak joint speed, joints at rest, the residual cap), its nominal tip still follows the task,
and the vibration after the motion stays within the locked residual it was planned for; a
bound no plan can meet is reported infeasible, never as a solution; ``flexarm spatial-run
--strategy optimal`` writes no trajectory for an infeasible plan.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import flexarm
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.spatial import from_planar
from flexarm.spatial.optimal import SpatialShooter, locked_modes, optimise
from flexarm.spatial.run import nominal, simulate
from flexarm.spatial.tasks import SpatialLine

ROOT = Path(__file__).resolve().parents[1]
STEP = (0.25, 0.0, 0.0)  # the line from the paper arm's start tip [m]
MOTION, HOLD = 1.0, 0.5


@pytest.fixture(scope="module")
def paper():
    """The paper arm (stiffening off) in 3-D, its task and start: three joints, two modes, one
    self-motion direction for the 3-D line in the plane."""
    text = (
        (ROOT / "examples" / "paper.toml")
        .read_text()
        .replace("stiffening = true", "stiffening = false")
    )
    text = text[: text.index("# The motors")]  # no joint limits
    cfg = flexarm.loads(text)
    arm = from_planar(cfg)
    q0 = np.asarray(cfg.initial.q, dtype=float)
    task = SpatialLine(nominal(arm, q0, np.zeros(3))[0] + STEP, MOTION, HOLD)
    return cfg, arm, task, q0


def test_the_locked_modes_are_the_planar_models(paper):
    """At deflected states of the paper arm, the spatial ``locked_modes`` (the spatial mass
    matrix's flexural block, the spatial tip Jacobian) gives the planar
    :func:`flexarm.outputs.locked_modes` to 1e-10 (relative)."""
    from flexarm import outputs

    cfg, arm, _, q0 = paper
    model = flexarm.build(cfg.arm).model
    K = np.asarray(model.K)
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = q0 + rng.normal(scale=0.3, size=3)
        phi, phid = rng.normal(scale=1e-3, size=2), rng.normal(scale=1e-1, size=2)
        a_sp, g_sp = locked_modes(arm, K, q, phi, phid)
        a_pl, g_pl = outputs.locked_modes(model, q, phi, phid)
        np.testing.assert_allclose(a_sp, a_pl, rtol=1e-10)
        np.testing.assert_allclose(g_sp, g_pl, rtol=1e-10)


@pytest.fixture(scope="module")
def plan(paper):
    """The default plan on the paper arm's 0.25 m line in 1 s (dt = 1 ms, 8 knots)."""
    _, arm, task, q0 = paper
    return optimise(arm, task, q0, knots=8, dt=1e-3)


@pytest.mark.slow
def test_a_plan_meets_its_bound_rests_and_leaves_the_vibration_it_planned(paper, plan):
    """The default problem on a 0.25 m line in 1 s (the residual, the pseudo-inverse's peak
    joint speed as the bound, the joints at rest at the motion's end, at most 1 % of the
    pseudo-inverse's locked residual): the plan is feasible, keeps every constraint, its
    nominal tip is on the line to 1e-9 m, and the largest tip deflection after the motion is
    within the locked residual (the amplitudes' sum bounds the free vibration of the arm at
    rest), under 1 % of the pseudo-inverse's (measured 0.45 %: 1.6e-6 against 3.6e-4 m)."""
    _, arm, task, q0 = paper
    dt = 1e-3
    ref = plan.reference.summary()
    got = plan.result.summary()
    print(plan.summary(), ref)
    assert plan.status == "feasible" and plan.feasible, plan.violated
    assert got["peak_joint_speed"] <= ref["peak_joint_speed"] * (1 + 1e-3)
    assert plan.locked_residual <= 0.01 * plan.locked_residual_reference * (1 + 1e-2)
    assert got["max_tracking_error"] < 1e-9
    assert got["final_joint_speed"] < math.radians(1.0)
    assert got["residual_deflection"] <= plan.locked_residual * (1 + 1e-6) + 1e-12
    assert got["residual_deflection"] < 0.01 * ref["residual_deflection"]
    # the plan is a strategy like any other: the same run from its parameters
    again = simulate(arm, task, "planned", plan.strategy_params, q0=q0, dt=dt)
    np.testing.assert_array_equal(again.q, plan.result.q)


@pytest.mark.slow
def test_plan_feedback_is_the_plan_on_its_plant_and_keeps_it_on_another(paper, plan):
    """``with_feedback`` on a spatial plan.  On the plant the plan was made for, the run is the
    plan's to the reference's linear interpolation at RK4's midpoint stages (measured: 3.1e-6
    rad, the feedback at most 0.11 % of eps1).  On the link 5 % softer with a damping ratio of
    0.01 (the plan's plant has none) the open-loop plan leaves more residual vibration than on
    its own plant (measured 0.108 mm against 0.0016 mm); the feedback leaves less than the
    plan alone, and under 10 % of the pseudo-inverse's there (measured 0.0102 mm, 5.7 % of
    0.179 mm; the plan alone 60 %), its joints no faster (27.2 against 27.3 deg/s)."""
    from flexarm.config import apply_overrides, from_dict, to_dict
    from flexarm.spatial.optimal import with_feedback

    cfg, arm, task, q0 = paper
    params = with_feedback(plan, arm, task, q0)
    assert len(params["ref_tm"]) > 0
    own = simulate(arm, task, "plan_feedback", params, q0=q0, dt=1e-3)
    fb, eps = own.diagnostics["feedback_norm"], own.diagnostics["eps1_norm"]
    gaps = (np.max(np.abs(own.q - plan.result.q)), np.max(np.abs(own.phi - plan.result.phi)))
    print("own plant:", [f"{g:.2e}" for g in gaps], f"{np.max(fb) / np.max(eps):.2e}")
    assert gaps[0] < 1e-5 and gaps[1] < 1e-7
    assert float(np.max(fb)) < 3e-3 * float(np.max(eps))
    soft = from_planar(
        from_dict(apply_overrides(to_dict(cfg), ["arm.links[2].material.E=6.745e10"]))
    )
    runs = {
        name: simulate(soft, task, name, p, q0=q0, dt=1e-3, damping_ratio=0.01).summary()
        for name, p in (
            ("pseudoinverse", None),
            ("planned", plan.strategy_params),
            ("plan_feedback", params),
        )
    }
    res = {k: v["residual_deflection"] for k, v in runs.items()}
    for k, v in runs.items():
        print(k, f"{res[k]:.3e} m", f"{math.degrees(v['peak_joint_speed']):.1f} deg/s",
              f"{v['peak_torque']:.2f} N m")  # fmt: skip
    assert all(v["status"] == "completed" for v in runs.values())
    assert res["planned"] > plan.result.summary()["residual_deflection"]
    assert res["plan_feedback"] < res["planned"]
    assert res["plan_feedback"] < 0.1 * res["pseudoinverse"]
    peak = runs["planned"]["peak_joint_speed"]
    assert runs["plan_feedback"]["peak_joint_speed"] <= peak * (1 + 1e-2)


@pytest.mark.slow
def test_an_unreachable_bound_is_reported_infeasible(paper):
    """A peak joint speed of a tenth of the pseudo-inverse's cannot carry the tip along the
    line in time: the plan is ``infeasible`` with the bound named, and it warns."""
    _, arm, task, q0 = paper
    with SpatialShooter(arm, task, q0, knots=6) as sh:
        peak = math.degrees(sh.reference.peak)
    with pytest.warns(FlexarmWarning, match="It is not a solution"):
        plan = optimise(arm, task, q0, 0.1 * peak, knots=6, maxiter=10, continuation=False)
    assert plan.status == "infeasible" and not plan.feasible
    assert "peak joint speed" in plan.violated
    assert plan.summary()["plan_status"] == "infeasible"


def test_a_run_from_another_runs_rows_is_the_whole_run_bit_for_bit(paper):
    """``simulate(start=(n0, rows))``: a perturbed plan started from the base run's rows at
    the coefficient's support gives, bit for bit, the run integrated from row 0; so do the
    gradient's evaluations (the shooter's prefix reuse changes no number of a plan)."""
    from flexarm.studies.optimal import support_row

    _, arm, task, q0 = paper
    with SpatialShooter(arm, task, q0, knots=6, threads=1) as sh:
        c = np.random.default_rng(5).normal(0.0, 0.3, sh.n_c)
        base = sh.run(c, keep=True)
        assert base.rows is not None and sh.run(c).rows is None
        for i in (0, 3, sh.n_c - 1):
            ci = c.copy()
            ci[i] += 1e-3
            n0 = support_row(i, sh.knots, sh.motion_end, base.time)
            assert (n0 == 0) == (i % sh.knots <= 3)  # the first four start at t = 0
            whole, resumed = sh.run(ci), sh.run(ci, start=(n0, base.rows))
            for name in ("q", "qd", "qdd", "phi", "phid", "phidd", "tau", "x_actual"):
                np.testing.assert_array_equal(getattr(resumed, name), getattr(whole, name))
            if n0 > 0:  # the coefficient acts after n0: the rows differ after it, not before
                assert not np.array_equal(whole.q, base.q)
                np.testing.assert_array_equal(whole.q[: n0 + 1], base.q[: n0 + 1])
        h = 1e-6
        got = sh.gradient_batch(c, h)
        jobs = [c] + [c + h * np.eye(sh.n_c)[i] for i in range(sh.n_c)]
        for a, b in zip(got, sh.evaluate(jobs), strict=True):
            for f in dataclasses.fields(a):
                np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), f.name)
        with pytest.raises(InvalidConfig, match="start: the row must be"):
            sh.run(c, start=(base.time.shape[0], base.rows))
        with pytest.raises(InvalidConfig, match="start: the arrays are not"):
            sh.run(c, start=(5, base.rows[:3]))


def test_bad_plans_are_refused_with_the_field_named(paper):
    cfg, arm, task, q0 = paper
    text = (ROOT / "examples" / "paper.toml").read_text()
    text = text.replace("flexible = true\nmodes = 2\ndamping_ratio = 0.005", "flexible = false")
    rigid = from_planar(flexarm.loads(text))
    cases = [
        (lambda: SpatialShooter(arm, task, q0, knots=3), "knots"),
        (lambda: SpatialShooter(rigid, task, q0), "flexible"),
        (lambda: optimise(arm, task, q0, peak_speed=math.nan), "--peak-speed"),
        (lambda: SpatialShooter(arm, task, q0[:2]), "q0"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidConfig) as err:
            call()
        assert err.value.field == field, (field, str(err.value))


@pytest.mark.slow
def test_spatial_run_gives_no_trajectory_for_an_infeasible_plan(tmp_path):
    """``flexarm spatial-run --strategy optimal`` with a peak joint speed of 1 deg/s on a
    0.1 s move (a pose task: one self-motion direction): the plan is run, saved and marked
    infeasible in the verdict and its summary, and no trajectory is written for it; the
    pseudo-inverse's is."""
    import json

    from typer.testing import CliRunner

    from flexarm.cli import app

    pytest.importorskip("yourdfpy")
    out = tmp_path / "o"
    args = ["spatial-run", str(ROOT / "examples" / "seven_dof.urdf"), "--flexible", "link3:1",
            "--q0-deg", "0,34.4,0,-68.8,0,45.8,0", "--move", "0.03,0.02,-0.02", "--turn-deg",
            "0,0,0", "--duration", "0.1", "--hold", "0.02", "--gravity", "0,0,0",
            "--strategy", "pseudoinverse", "--strategy", "optimal", "--peak-speed", "1",
            "--knots", "4", "--maxiter", "3", "--no-figures", "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    assert "optimal: completed (infeasible plan: joint speeds <= 1 deg/s" in text
    assert "no trajectory written" in text
    summary = json.loads((out / "seven_dof-optimal.json").read_text())
    assert summary["plan_status"] == "infeasible"
    assert "peak joint speed" in summary["plan_violation"]
    assert (out / "seven_dof-optimal.nc").exists()
    assert not list(out.glob("seven_dof-optimal-trajectory*"))
    assert list(out.glob("seven_dof-pseudoinverse-trajectory*"))


# --------------------------------------------------------------------------- robust plans
def test_detune_scales_the_beams_stiffness_and_the_payload(paper):
    """``detune``: the flexible beam's stiffness matrix scales by the factor, its mass and the
    rigid bodies do not, so every clamped-beam frequency scales by its square root; the
    payload's mass and inertia scale by theirs.  Bad factors and bodies name their field."""
    from flexarm.spatial.optimal import detune

    _, arm, _, _ = paper
    soft = detune(arm, 0.95, payload=1.5)
    b, s = arm.beams[2], soft.beams[2]
    assert b is not None and s is not None
    tol = 1e-12 * float(np.max(np.abs(b.K)))  # the off-diagonal terms are quadrature rounding
    np.testing.assert_allclose(s.K, 0.95 * b.K, rtol=1e-12, atol=tol)
    assert s.mass == b.mass and soft.bodies == arm.bodies
    assert soft.payload.mass == 1.5 * arm.payload.mass
    n = arm.n_q
    K0, K1 = arm.stiffness()[n:, n:], soft.stiffness()[n:, n:]
    np.testing.assert_allclose(K1, 0.95 * K0, rtol=1e-12, atol=tol)
    for kw, field in (({"stiffness": -1.0}, "stiffness"), ({"payload": math.nan}, "payload"),
                      ({"bodies": [0]}, "bodies")):  # fmt: skip
        with pytest.raises(InvalidConfig) as err:
            detune(arm, **kw)
        assert err.value.field == field


def test_a_family_of_plants_is_every_member_run_and_combined(paper):
    """``SpatialEnsemble``: one evaluation is each member's own shooter's run of the same
    coefficients, combined as the planar ensemble combines them (the mean objective, the
    worst locked residual and joint speed); what the optimiser reads besides is the nominal
    member's.  A family of arms of different sizes, or of none, is refused."""
    from flexarm.spatial.optimal import SpatialEnsemble, detune
    from flexarm.studies.robust import _combine

    cfg, arm, task, q0 = paper
    plants = [("nominal", arm, 0.0), ("soft", detune(arm, 0.95), 0.01)]
    c = np.random.default_rng(2).normal(0.0, 0.3, 6)
    with SpatialEnsemble(plants, task, q0, knots=6) as ens:
        got = ens.evaluate([c])[0]
        assert ens.runs == 2
        ref, n_c = ens.reference, ens.n_c
    alone = []
    for _, a, zeta in plants:
        with SpatialShooter(a, task, q0, knots=6, damping_ratio=zeta) as sh:
            alone.append(sh.evaluate([c])[0])
            if zeta == 0.0:
                assert sh.reference.res2 == ref.res2 and sh.n_c == n_c
    want = _combine(alone)
    assert got.res2 == want.res2 and got.locked == want.locked and got.peak == want.peak
    assert got.locked == max(e.locked for e in alone) and alone[0].locked != alone[1].locked
    np.testing.assert_array_equal(got.windows, want.windows)
    with pytest.raises(InvalidConfig, match="at least one member"):
        SpatialEnsemble([], task, q0)
    from flexarm.config import apply_overrides, from_dict, to_dict

    one = from_planar(from_dict(apply_overrides(to_dict(cfg), ["arm.links[2].modes=1"])))
    with pytest.raises(InvalidConfig, match="differ in their joints or modes") as err:
        SpatialEnsemble([("nominal", arm, 0.0), ("one mode", one, 0.0)], task, q0)
    assert err.value.field == "plants"


@pytest.mark.slow
@pytest.mark.long
def test_a_robust_plan_holds_the_cap_on_every_member(paper, plan):
    """A plan for the nominal plant and its link 5 % softer (with a damping ratio of 0.01) and
    5 % stiffer: feasible, every member's locked residual within the cap of 1 % of the
    nominal pseudo-inverse's, where the nominal plan leaves about 30 times the cap on the
    other members (measured: 3.6e-6 m on every member against 1.1e-4 and 9.9e-5 m; the
    robust plan's peak torque 38.9 N m against the nominal plan's 20.6; 4932 runs)."""
    from flexarm.spatial.optimal import detune, optimise_robust

    _, arm, task, q0 = paper
    plants = [("nominal", arm, 0.0), ("EI x0.95, zeta 0.01", detune(arm, 0.95), 0.01),
              ("EI x1.05", detune(arm, 1.05), 0.0)]  # fmt: skip
    rp = optimise_robust(plants, task, q0, knots=8, nominal=False)
    cap = 0.01 * rp.plan.locked_residual_reference
    assert rp.plan.status == "feasible", rp.plan.violated
    assert rp.worst("robust", "locked_residual") <= cap * (1 + 1e-2)
    for label, a, zeta in plants[1:]:
        r = simulate(a, task, "planned", plan.strategy_params, q0=q0, dt=1e-3, damping_ratio=zeta)
        with SpatialShooter(a, task, q0, knots=8, damping_ratio=zeta) as sh:
            ke = sh.k_end
            amp, cw = locked_modes(a, sh.K, r.q[ke], r.phi[ke], r.phid[ke])
        assert float(np.sum(cw * amp)) > 10 * cap, label
        assert rp.table[label]["robust_locked_residual"] < 0.1 * float(np.sum(cw * amp))


@pytest.mark.slow
def test_spatial_run_plans_for_a_family_with_robust_stiffness(tmp_path):
    """``flexarm spatial-run --strategy optimal --robust-stiffness 0.05``: the plan is made for
    the arm and its flexible link 5 % softer and stiffer; the verdict gives the plan's locked
    residual on each, and the summary holds them beside the pseudo-inverse's on the same arm
    (a short line, few iterations: the feature, not the plan's quality)."""
    import json

    from typer.testing import CliRunner

    from flexarm.cli import app

    pytest.importorskip("yourdfpy")
    out = tmp_path / "o"
    args = ["spatial-run", str(ROOT / "examples" / "seven_dof.urdf"), "--flexible", "link3:1",
            "--q0-deg", "0,34.4,0,-68.8,0,45.8,0", "--move", "0.03,0.02,-0.02",
            "--duration", "0.2", "--hold", "0.05", "--gravity", "0,0,0",
            "--strategy", "pseudoinverse", "--strategy", "optimal", "--robust-stiffness", "0.05",
            "--max-residual", "inf", "--knots", "4", "--maxiter", "2", "--no-figures",
            "--out", str(out)]  # fmt: skip
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())
    for label in ("nominal", "stiffness x0.95", "stiffness x1.05"):
        assert f"optimal on the {label} arm: locked residual" in text, text
    summary = json.loads((out / "seven_dof-optimal.json").read_text())
    assert summary["robust_members"] == ["nominal", "stiffness x0.95", "stiffness x1.05"]
    locked, ref = summary["robust_locked_residual"], summary["robust_pseudoinverse_locked_residual"]
    assert len(locked) == len(ref) == 3 and all(v > 0 for v in locked + ref)
    assert len(set(ref)) == 3  # three arms, three pseudo-inverse runs
    bad = CliRunner().invoke(app, [*args[:-2], "--robust-stiffness", "0.7", "--out", str(out)])
    assert bad.exit_code != 0 and "--robust-stiffness" in " ".join(bad.output.split())

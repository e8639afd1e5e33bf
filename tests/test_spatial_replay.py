"""A spatial run saved, loaded, exported and replayed on the full spatial plant.

The replay integrates the forward dynamics (4) of the spatial model under the run's own
feed-forward torques of eq. (10) (or a controller's trajectory of them), from the run's first
state.  Eq. (10) and eq. (4) are exact inverses at every sample, so the open-loop drift is the
run's RK4 error carried forward: it must shrink at about fourth order as dt is refined.  The
arm: examples/seven_dof.urdf with link3 flexible (one bending mode per plane), on a short 3-D
line under the pseudo-inverse, which leaves the tube vibrating (0.78 mm at the tip).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from flexarm.exceptions import InvalidConfig

pytest.importorskip("yourdfpy")

from flexarm.spatial.dynamics import terms  # noqa: E402
from flexarm.spatial.replay import Source, is_spatial_run, load_run, replay, save_run  # noqa: E402
from flexarm.spatial.run import nominal, simulate, spatial_trajectory  # noqa: E402
from flexarm.spatial.tasks import SpatialLine  # noqa: E402
from flexarm.spatial.urdf import import_spatial_urdf  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEVEN = ROOT / "examples" / "seven_dof.urdf"
FLEX = {"link3": 1}
GRAVITY = (0.0, 0.0, -9.81)
Q0 = np.radians([0.0, 34.4, 0.0, -68.8, 0.0, 45.8, 0.0])
STEP = np.array([0.15, 0.1, -0.1])
MOTION, HOLD = 0.2, 0.05  # a short line, then rest [s]
DAMPING = 0.01


@pytest.fixture(scope="module")
def arm():
    return import_spatial_urdf(SEVEN, FLEX, None, GRAVITY)


def _run(arm, dt: float, strategy: str = "pseudoinverse", t_end: float | None = None,
         scheme: str = "rk4"):  # fmt: skip
    x0 = nominal(arm, Q0, np.zeros(7))[0]
    task = SpatialLine(x0 + STEP, MOTION, HOLD)
    return simulate(arm, task, strategy, q0=Q0, dt=dt, t_end=t_end, damping_ratio=DAMPING,
                    scheme=scheme)  # fmt: skip


@pytest.fixture(scope="module")
def run_1ms(arm):
    return _run(arm, 1e-3)


@pytest.fixture(scope="module")
def open_1ms(arm, run_1ms):
    return replay(arm, run_1ms, damping_ratio=DAMPING)


def test_a_saved_spatial_run_loads_back_with_its_arm(arm, tmp_path):
    """Every series, the source and the rebuilt arm's dynamics come back as they were."""
    r = _run(arm, 1e-3, "vibration", t_end=0.02)
    src = Source.read(SEVEN, FLEX, None, GRAVITY, DAMPING)
    path = save_run(r, src, tmp_path / "run.nc")
    assert is_spatial_run(path)
    arm2, back, src2 = load_run(path)
    assert src2 == src
    for name in ("time", "q", "qd", "qdd", "phi", "phid", "phidd", "tau", "x_actual"):
        assert np.array_equal(getattr(back, name), getattr(r, name)), name
    assert back.diagnostics.keys() == r.diagnostics.keys()
    assert (back.status, back.strategy, back.dt, back.motion_end, back.scheme) == (
        r.status, r.strategy, r.dt, r.motion_end, "rk4"
    )  # fmt: skip
    paper = _run(arm, 1e-3, "vibration", t_end=0.02, scheme="paper")
    assert load_run(save_run(paper, src, tmp_path / "paper.nc"))[1].scheme == "paper"
    psi = np.concatenate((r.q[-1], r.phi[-1]))
    psid = np.concatenate((r.qd[-1], r.phid[-1]))
    a, b = terms(arm, psi, psid), terms(arm2, psi, psid)
    assert np.array_equal(a.M, b.M) and np.array_equal(a.h, b.h) and np.array_equal(a.K, b.K)
    # the import options come back too: a run of an arm without the foreshortening
    stiff = Source.read(SEVEN, FLEX, None, GRAVITY, DAMPING, stiffening=False)
    arm3, _, src3 = load_run(save_run(r, stiff, tmp_path / "run-linear.nc"))
    assert src3 == stiff and all(b is None or not b.stiffening for b in arm3.beams)


def test_a_file_that_is_not_a_spatial_run_is_refused(tmp_path, synthetic_result):
    planar = synthetic_result.save(tmp_path, "planar")["nc"]
    assert not is_spatial_run(planar)
    with pytest.raises(InvalidConfig, match="not a saved spatial run"):
        load_run(planar)
    text = tmp_path / "notes.nc"
    text.write_text("hello")
    assert not is_spatial_run(text)
    with pytest.raises(InvalidConfig, match="not a NetCDF file"):
        load_run(text)
    with pytest.raises(InvalidConfig, match="no such file"):
        load_run(tmp_path / "missing.nc")


def test_a_replay_of_another_arm_is_refused(run_1ms):
    other = import_spatial_urdf(SEVEN, {"link3": 1, "link5": 1}, None, GRAVITY)
    with pytest.raises(InvalidConfig, match="4 modal coordinates, the run 7 and 2"):
        replay(other, run_1ms)


def test_open_loop_drift_shrinks_at_rk4_order(arm, open_1ms):
    """The plan happens on the plant: 0.25 um of tip drift at dt = 1 ms where the tube
    vibrates by 0.78 mm, shrinking 41x when dt halves (measured order 5.4; RK4's is 4)."""
    coarse = replay(arm, _run(arm, 2e-3), damping_ratio=DAMPING)
    fine = open_1ms.metrics()
    assert open_1ms.status == coarse.status == "completed"
    ratio = coarse.metrics()["max_ee_error_m"] / fine["max_ee_error_m"]
    print(f"open-loop drift {coarse.metrics()['max_ee_error_m']:.3e} m at 2 ms, "
          f"{fine['max_ee_error_m']:.3e} m at 1 ms: order {math.log2(ratio):.2f}")  # fmt: skip
    assert math.log2(ratio) > 3.5
    vibration = float(
        np.max(np.linalg.norm(open_1ms.x_plan - _nominal_tips(arm, open_1ms), axis=1))
    )
    assert vibration > 1e-5  # the plan does vibrate: the drift is not measured on a still arm
    assert fine["max_ee_error_m"] < 1e-3 * vibration


def _nominal_tips(arm, r) -> np.ndarray:
    return np.array([nominal(arm, q, np.zeros(7))[0] for q in r.q_plan])


@pytest.mark.slow
def test_the_exported_trajectory_replays_the_run(arm, run_1ms, open_1ms, tmp_path):
    """At the run's own rate the exported CSV commands the plant exactly as the run does (bit
    for bit: the CSV holds every digit); at 500 Hz the torques between the points are
    interpolated, and the drift stays within 3 % of the tube's vibration (11 um of 0.78 mm,
    1.4 %); the joint servo holds the plan 15x closer (0.77 um)."""
    from flexarm.studies.trajectory import read

    src = spatial_trajectory(run_1ms, 1000.0, arm.joint_names).save(tmp_path / "t1000.csv")
    same = replay(arm, run_1ms, read(src).reference(), damping_ratio=DAMPING)
    assert np.array_equal(same.q, open_1ms.q) and np.array_equal(same.x, open_1ms.x)
    half = spatial_trajectory(run_1ms, 500.0, arm.joint_names).save(tmp_path / "t500.csv")
    ref = read(half).reference()
    open_500 = replay(arm, run_1ms, ref, damping_ratio=DAMPING).metrics()
    closed_500 = replay(arm, run_1ms, ref, closed_loop=True, damping_ratio=DAMPING).metrics()
    vibration = float(np.max(np.linalg.norm(run_1ms.x_actual - run_1ms.x_nominal, axis=1)))
    print(f"500 Hz trajectory: open {open_500['max_ee_error_m']:.3e} m, closed "
          f"{closed_500['max_ee_error_m']:.3e} m; vibration {vibration:.3e} m")  # fmt: skip
    assert open_500["max_ee_error_m"] < 0.03 * vibration
    assert closed_500["max_ee_error_m"] < 0.2 * open_500["max_ee_error_m"]


@pytest.mark.slow
def test_spatial_run_then_replay_from_the_command_line(tmp_path):
    """spatial-run saves each run; replay reads it with its exported CSV; export-trajectory
    samples it again at another rate."""
    from flexarm.cli import app

    cli = CliRunner()
    out = tmp_path / "so"
    res = cli.invoke(app, [
        "spatial-run", str(SEVEN), "--flexible", "link3:1", "--gravity", "0,0,0",
        "--q0-deg", "0,34.4,0,-68.8,0,45.8,0", "--move", "0.15,0.1,-0.1", "--duration", "0.1",
        "--hold", "0.02", "--rate", "500", "--strategy", "pseudoinverse", "--no-figures",
        "--out", str(out),
    ])  # fmt: skip
    assert res.exit_code == 0, res.output
    nc = out / "seven_dof-pseudoinverse.nc"
    traj = out / "seven_dof-pseudoinverse-trajectory.csv"
    assert nc.is_file() and traj.is_file()
    rp = tmp_path / "rp"
    res = cli.invoke(app, ["replay", str(nc), "--trajectory", str(traj), "--out", str(rp)])
    assert res.exit_code == 0, res.output
    assert (rp / "seven_dof-pseudoinverse-replay-open.nc").is_file()
    assert (rp / "figures" / "seven_dof-pseudoinverse-replay.png").is_file()
    assert "plant replay (rk4, dt = 0.001 s, plan completed" in " ".join(res.output.split())
    bad = cli.invoke(app, ["replay", str(nc), "--set", "simulation.dt=1e-4", "--out", str(rp)])
    assert bad.exit_code != 0 and "--set changes a model file" in bad.output
    assert "Traceback" not in bad.output
    # export-trajectory reads the saved run too, at another rate and format
    from flexarm.studies.trajectory import read

    yaml = tmp_path / "t250.yaml"
    res = cli.invoke(app, ["export-trajectory", str(nc), "--rate", "250", "--format", "yaml",
                           "--out", str(yaml)])  # fmt: skip
    assert res.exit_code == 0, res.output
    _, run, _ = load_run(nc)
    traj = read(yaml)
    assert traj.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    assert np.array_equal(traj.positions, run.q[::4]) and np.array_equal(traj.effort, run.tau[::4])
    bad = cli.invoke(app, ["export-trajectory", str(nc), "--rate", "300", "--out", str(yaml)])
    assert bad.exit_code != 0 and "rate_hz must divide" in bad.output


def test_a_run_that_stopped_is_no_controllers_trajectory(arm):
    """A diverged run (here: a joint-speed bound the motion exceeds at once) is refused."""
    from flexarm.exceptions import FlexarmError

    x0 = nominal(arm, Q0, np.zeros(7))[0]
    r = simulate(arm, SpatialLine(x0 + STEP, MOTION, HOLD), "pseudoinverse", q0=Q0,
                 qd_max=1e-3)  # fmt: skip
    assert r.status == "diverged"
    with pytest.raises(FlexarmError, match="stopped early"):
        spatial_trajectory(r, 500.0)

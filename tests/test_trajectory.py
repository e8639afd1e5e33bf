"""Export to a controller (``flexarm.studies.trajectory``): a run sampled at a controller's rate.

The exported points are the run's own samples where their times coincide, a consistent
interpolation between them (positions, velocities and accelerations agree with each other as
derivatives, the torques with eq. (10) at the interpolated states), every format reads back
to what was written, and the exported file commanded on the plant (``flexarm replay
--trajectory``) reproduces the replay of the run itself.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.exceptions import FlexarmError, FlexarmWarning, InvalidConfig
from flexarm.outputs import torques_at
from flexarm.studies import trajectory as tr
from flexarm.studies.common import strategy_config
from flexarm.studies.replay import Reference, replay

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(cfg: flexarm.Config) -> flexarm.Result:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        return flexarm.run(cfg)


@pytest.fixture(scope="module")
def short() -> flexarm.Result:
    """The paper's arm under the pseudo-inverse over its first 0.6 s at dt = 1 ms, named
    joints."""
    cfg = strategy_config(
        flexarm.load(EXAMPLES / "paper.toml"), "pseudoinverse", ["simulation.t_end=0.6"]
    )
    links = tuple(
        dataclasses.replace(link, joint=name)
        for link, name in zip(cfg.arm.links, ("shoulder", "elbow", "wrist"), strict=True)
    )
    return _run(dataclasses.replace(cfg, arm=dataclasses.replace(cfg.arm, links=links)))


def test_points_at_the_runs_samples_are_the_samples(short):
    traj = tr.from_result(short, 500.0)  # every second sample of dt = 1 ms
    assert traj.joint_names == ("shoulder", "elbow", "wrist")
    np.testing.assert_array_equal(traj.time, short.time[::2])
    for name, var in (("positions", "q"), ("velocities", "qd"), ("accelerations", "qdd")):
        np.testing.assert_array_equal(getattr(traj, name), np.asarray(short[var])[::2])
    np.testing.assert_array_equal(traj.effort, np.asarray(short["tau"])[::2])
    assert traj.rate_hz == pytest.approx(500.0, rel=1e-12)


def test_points_between_samples_are_consistent_derivatives_and_eq10(short):
    """At 300 Hz (no common multiple with 1 kHz before 10 ms): the positions' derivative is the
    velocities and the velocities' the accelerations (central differences, O(h^2)), and the
    torques are eq. (10) at the states interpolated the same way.

    Measured: 1.3e-6 and 4.0e-4 of the peak speed and acceleration, and 4e-9 of each joint's
    peak torque.  The first interval is left out: the paper scheme's first step (first order)
    leaves the run's own first samples of q, q' and q'' consistent only to O(dt) (1e-4 and
    0.11 there)."""
    traj = tr.from_result(short, 300.0)
    t = traj.time
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.6, abs=1e-12)
    assert np.allclose(np.diff(t), 1 / 300, rtol=1e-9)
    h = np.diff(t)[1:, None]
    P, V, A = traj.positions[1:], traj.velocities[1:], traj.accelerations[1:]
    vel = (P[1:] - P[:-1]) / h
    assert np.max(np.abs(vel - 0.5 * (V[1:] + V[:-1]))) < 1e-5 * np.max(np.abs(V))
    acc = (V[1:] - V[:-1]) / h
    assert np.max(np.abs(acc - 0.5 * (A[1:] + A[:-1]))) < 2e-3 * np.max(np.abs(A))
    # eq. (10) at the interpolated states: the flexural state interpolated like the joints
    from flexarm.studies.replay import Piecewise

    phi = np.hstack((np.asarray(short["phi"]), np.asarray(short["phid"])))
    pw = Piecewise(short.time, phi, [0.0, 0.6], "cubic").piece(0).many(t)
    nf = phi.shape[1] // 2
    model = short.built.model
    tau = torques_at(model, traj.positions, traj.velocities, traj.accelerations, pw[:, :nf],
                     pw[:, nf:])  # fmt: skip
    scale = np.max(np.abs(traj.effort), axis=0)
    assert np.all(np.max(np.abs(tau - traj.effort), axis=0) < 1e-7 * scale)


@pytest.mark.parametrize("fmt", ["csv", "yaml"])
def test_files_read_back_to_what_was_written(short, tmp_path, fmt):
    traj = tr.from_result(short, 300.0)
    path = traj.save(tmp_path / f"t.{fmt}")
    back = tr.read(path)
    assert back.joint_names == traj.joint_names
    for name, _ in tr.QUANTITIES:
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    # ROS time is whole nanoseconds
    np.testing.assert_allclose(back.time, traj.time, rtol=0, atol=0.5e-9)
    assert not list(tmp_path.glob(".*"))  # atomic: no temporary file left


def test_yaml_is_the_ros_message_layout(short, tmp_path):
    yaml = pytest.importorskip("yaml")
    traj = tr.from_result(short, 100.0)
    msg = yaml.safe_load(traj.save(tmp_path / "t.yaml").read_text())
    assert msg["joint_names"] == ["shoulder", "elbow", "wrist"]
    assert set(msg["points"][1]) == {
        "positions", "velocities", "accelerations", "effort", "time_from_start"
    }  # fmt: skip
    assert msg["points"][1]["time_from_start"] == {"sec": 0, "nanosec": 10_000_000}
    assert msg["points"][-1]["time_from_start"] == {"sec": 0, "nanosec": 600_000_000}


def test_a_ros2_bag_reads_back(short, tmp_path):
    pytest.importorskip("rosbags")
    traj = tr.from_result(short, 250.0)
    bag = traj.save(tmp_path / "bag", "mcap")
    assert (bag / "metadata.yaml").is_file() and list(bag.glob("*.mcap"))
    back = tr.read(bag)
    assert back.joint_names == traj.joint_names
    np.testing.assert_array_equal(back.effort, traj.effort)
    with pytest.raises(InvalidConfig, match="exists"):
        traj.save(bag, "mcap")
    with pytest.raises(InvalidConfig, match="no trajectory_msgs"):
        tr.read(bag, topic="/other")


@pytest.mark.slow  # replays on the full plant: 2-3 s
def test_the_exported_trajectory_replays_as_the_run_does(short):
    """Open loop on the plant: the run's own samples and an export at 1 kHz give the same
    replay bit for bit; an export at 500 Hz drifts from the plan by the same amount within
    1 % (the paper scheme's own first-order error dominates, not the controller's rate)."""
    own = replay(short).metrics()
    same = tr.from_result(short, 1000.0).reference()
    assert replay(short, reference=same).metrics() == own
    half = replay(short, reference=tr.from_result(short, 500.0).reference()).metrics()
    assert half["status"] == "completed"
    assert half["max_ee_error_m"] == pytest.approx(own["max_ee_error_m"], rel=1e-2)


def test_bad_input_is_refused_clearly(short, tmp_path):
    for rate in (0.0, -1.0, float("nan"), True, 2e6):
        with pytest.raises(
            InvalidConfig, match=r"rate must be a finite number in \(0, 1e\+06\] \[Hz\]"
        ):
            tr.from_result(short, rate)  # type: ignore[arg-type]
    with pytest.raises(InvalidConfig, match="fewer than two points"):
        tr.from_result(short, 1.0)
    with pytest.raises(InvalidConfig, match="format 'xml' unknown"):
        tr.from_result(short, 100.0).save(tmp_path / "t.csv", "xml")
    with pytest.raises(InvalidConfig, match="cannot tell the format"):
        tr.from_result(short, 100.0).save(tmp_path / "t.txt")
    (tmp_path / "bad.csv").write_text("t,q\n0,1\n")
    with pytest.raises(InvalidConfig, match="bad.csv' is not a joint trajectory"):
        tr.read(tmp_path / "bad.csv")
    with pytest.raises(InvalidConfig, match="does not exist"):
        tr.read(tmp_path / "none.csv")
    ref = tr.from_result(short, 100.0).reference()
    with pytest.raises(InvalidConfig, match=r"reference's q has shape \(61, 2\)"):
        replay(short, reference=ref._replace(q=ref.q[:, :2]))
    with pytest.raises(InvalidConfig, match="the reference spans 0 to 0.3 s"):
        replay(short, reference=Reference(*(a[:31] for a in ref)))


def test_a_run_that_stopped_is_not_exported():
    cfg = flexarm.load(EXAMPLES / "paper.toml")  # Case 3 diverges at 1.827 s
    res = _run(strategy_config(cfg, "vibration_mobility", ["simulation.t_end=2.0"]))
    assert res.stopped
    with pytest.raises(FlexarmError, match="stopped early .*diverged"):
        tr.from_result(res, 100.0)


@pytest.mark.slow  # replays on the full plant: 2-3 s
def test_export_and_replay_commands(short, tmp_path):
    src = short.save(tmp_path, "short")["nc"]
    out = tmp_path / "t.csv"
    res = CliRunner().invoke(
        app, ["export-trajectory", str(src), "--rate", "500", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "301 points at 500 Hz" in res.output and "shoulder, elbow, wrist" in res.output
    assert out.read_text().startswith("time_from_start_s,shoulder.position_rad,")
    res = CliRunner().invoke(
        app, ["replay", str(src), "--trajectory", str(out), "--out", str(tmp_path / "r")]
    )
    assert res.exit_code == 0, res.output
    assert "commanding t.csv" in res.output
    other = tmp_path / "other.csv"
    other.write_text(out.read_text().replace("shoulder", "base"))
    res = CliRunner().invoke(
        app, ["replay", str(src), "--trajectory", str(other), "--out", str(tmp_path / "r2")]
    )
    assert res.exit_code == 2 and "joints ['base', 'elbow', 'wrist']" in res.output
    res = CliRunner().invoke(app, ["export-trajectory", str(src), "--format", "xml"])
    assert res.exit_code == 2 and "--format 'xml' unknown" in res.output


def test_a_file_that_is_not_a_trajectory_is_an_input_error(tmp_path):
    (tmp_path / "bad.yaml").write_text("joint_names: [a\npoints: {")
    with pytest.raises(InvalidConfig, match="bad.yaml' is not a joint trajectory"):
        tr.read(tmp_path / "bad.yaml")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InvalidConfig, match="empty.csv' is not a joint trajectory"):
        tr.read(tmp_path / "empty.csv")


def test_a_prismatic_joints_columns_are_in_metres_and_newtons(tmp_path):
    """A slide's position, velocity, acceleration and effort are a length and a force: the
    CSV labels its columns m, m/s, m/s^2 and N (the revolute joints' rad and N m), reads the
    kinds back from them, and the YAML header names the slide; a wrong number of flags is
    refused."""
    t = np.linspace(0.0, 0.02, 3)
    rng = np.random.default_rng(3)
    parts = [rng.normal(size=(3, 3)) for _ in range(4)]
    traj = tr.JointTrajectory(("a", "slide", "c"), t, *parts, prismatic=(False, True, False))
    path = traj.save(tmp_path / "p.csv")
    head = path.read_text().splitlines()[0].split(",")
    assert "slide.position_m" in head and "slide.effort_N" in head
    assert "a.position_rad" in head and "c.effort_Nm" in head
    assert not any(h.startswith("slide.") and ("rad" in h or "Nm" in h) for h in head)
    back = tr.read(path)
    assert back.prismatic == (False, True, False)
    for name, _ in tr.QUANTITIES:
        np.testing.assert_array_equal(getattr(back, name), getattr(traj, name))
    yaml_head = traj.save(tmp_path / "p.yaml").read_text().splitlines()[0]
    assert "prismatic joints (slide): m, m/s, m/s^2, N" in yaml_head
    revolute = tr.read(dataclasses.replace(traj, prismatic=()).save(tmp_path / "r.csv"))
    assert revolute.prismatic == ()
    assert (
        tr.JointTrajectory(("a", "slide", "c"), t, *parts, prismatic=(False,) * 3).prismatic == ()
    )
    with pytest.raises(InvalidConfig, match="prismatic must be 3 flags"):
        tr.JointTrajectory(("a", "slide", "c"), t, *parts, prismatic=(True,))

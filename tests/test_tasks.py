from pathlib import Path

import numpy as np
import pytest

from flexarm.spec import AccelerationProfile, JointMotion, LinePath, WaypointPath
from flexarm.tasks.compiled import compile_task, min_jerk


def test_min_jerk_is_rest_to_rest():
    """s(0) = 0, s(1) = 1 with zero rate and acceleration at both ends; s(1/2) = 1/2."""
    assert min_jerk(0.0) == (0.0, 0.0, 0.0)
    s, ds, dds = min_jerk(1.0)
    assert (s, ds, dds) == (1.0, 0.0, 0.0)
    assert min_jerk(0.5)[0] == pytest.approx(0.5)


def test_acceleration_profile_integrates_exactly():
    """Piecewise-constant x'' gives x = x0 + v0 t + a t^2/2 per segment (the paper's task)."""
    spec = AccelerationProfile(segments=((1.5, (0.5, 0.5)), (3.0, (-0.5, -0.5))))
    x0, v0 = np.array([1.0, -0.2]), np.array([0.1, 0.0])
    task = compile_task(spec, x0, v0, np.zeros(3))
    x, v, a = task.at(1.0)
    assert np.allclose(x, x0 + v0 * 1.0 + 0.25 * np.array([1, 1]))
    assert np.allclose(a, [0.5, 0.5])
    x15, v15, _ = task.at(1.5)
    x, v, a = task.at(2.5)
    assert np.allclose(v, v15 - 0.5 * 1.0)
    assert np.allclose(x, x15 + v15 * 1.0 - 0.25)
    assert np.allclose(a, [-0.5, -0.5])
    x3, v3, _ = task.at(3.0)
    x4, v4, a4 = task.at(4.0)  # after the profile: coast with constant velocity
    assert np.allclose(v4, v3) and np.allclose(x4, x3 + v3) and np.allclose(a4, 0)


def test_acceleration_matches_finite_differences_of_position():
    """x' and x'' of a task are the derivatives of its x (line, waypoints)."""
    x0 = np.array([1.0, 0.5])
    for spec in (
        LinePath(goal=(1.3, 0.9), duration=2.0, hold=0.5),
        WaypointPath(points=((1.2, 0.5), (1.2, 0.8)), durations=(1.0, 1.5)),
    ):
        task = compile_task(spec, x0, np.zeros(2), np.zeros(3))
        h = 1e-5
        for t in (0.3, 0.9, 1.7):
            xm, xp = task.at(t - h)[0], task.at(t + h)[0]
            _, v, a = task.at(t)
            assert np.allclose((xp - xm) / (2 * h), v, atol=1e-8)
            vm, vp = task.at(t - h)[1], task.at(t + h)[1]
            assert np.allclose((vp - vm) / (2 * h), a, atol=1e-6)
        assert np.allclose(
            task.at(spec.duration)[0], spec.goal if hasattr(spec, "goal") else spec.points[-1]
        )


def test_joint_motion_reaches_the_goal_and_holds():
    """The quintic joint motion ends at q_goal at rest and holds it."""
    spec = JointMotion(q_goal=(0.5, -0.2, 0.1), duration=1.0, hold=0.5)
    task = compile_task(spec, np.zeros(2), np.zeros(2), np.zeros(3))
    q, qd, qdd = task.joint_at(1.2)
    assert np.allclose(q, [0.5, -0.2, 0.1]) and np.allclose(qd, 0) and np.allclose(qdd, 0)
    assert task.duration == 1.5 and task.motion_end == 1.0


# --------------------------------------------------------------------------------------------
# arcs, circles and smooth paths through points
# --------------------------------------------------------------------------------------------
X0 = np.array([1.48356392, -0.25881905])


def _kinematics_along(task, T, n=4001):
    ts = np.linspace(0.0, T, n)
    xs, vs, acc = (np.array(a) for a in zip(*(task.at(t) for t in ts), strict=True))
    return ts, xs, vs, acc


def test_a_circle_stays_on_its_circle_and_starts_and_ends_at_rest():
    import math

    from flexarm.spec import ArcPath

    c = X0 + np.array([-0.1, 0.05])
    task = compile_task(ArcPath(tuple(c), 2 * math.pi, 2.0, hold=0.5), X0, np.zeros(2), None)
    ts, xs, vs, acc = _kinematics_along(task, 2.5)
    r = np.hypot(*(X0 - c))
    assert np.max(np.abs(np.hypot(*(xs - c).T) - r)) < 1e-9  # on the circle
    assert np.allclose(xs[-1], X0, atol=1e-9)  # a whole turn, then held
    assert np.linalg.norm(vs[0]) < 1e-6 and np.linalg.norm(vs[-1]) < 1e-9
    jumps = np.max(np.abs(np.diff(acc, axis=0)), axis=0)
    assert np.all(jumps < 1e-2 * np.max(np.abs(acc)))  # continuous acceleration
    assert task.motion_end == 2.0 and task.duration == 2.5


def test_a_spline_passes_its_points_at_their_times_without_stopping():
    from flexarm.spec import SplinePath

    pts = ((1.55, -0.2), (1.6, -0.1), (1.5, 0.0))
    times = (0.6, 1.2, 2.0)
    task = compile_task(SplinePath(pts, times, hold=0.3), X0, np.zeros(2), None)
    for p, t in zip(pts, times, strict=True):
        assert np.allclose(task.at(t)[0], p, atol=1e-9)
    assert np.linalg.norm(task.at(0.6)[1]) > 1e-2  # it does not stop at a point
    ts, xs, vs, acc = _kinematics_along(task, 2.3)
    assert np.linalg.norm(vs[0]) < 1e-6 and np.allclose(xs[-1], pts[-1], atol=1e-9)
    jumps = np.max(np.abs(np.diff(acc, axis=0)), axis=0)
    assert np.all(jumps < 1e-2 * np.max(np.abs(acc)))


def test_a_spline_path_from_a_csv_file_and_its_checks(tmp_path):
    from flexarm.config import loads
    from flexarm.exceptions import InvalidConfig

    base = (Path(__file__).resolve().parents[1] / "examples" / "paper.toml").read_text()
    head = base.split("[task]")[0]
    tail = "[strategy]" + base.split("[strategy]")[1]
    csv = tmp_path / "path.csv"
    csv.write_text("t,x,y\n0,1.48356392,-0.25881905\n1,1.55,-0.2\n2,1.5,0.0\n")
    cfg = loads(head + f'[task]\nkind = "spline"\nfile = "{csv}"\nhold = 0.5\n' + tail)
    assert cfg.task.times == (1.0, 2.0) and cfg.task.points[-1] == (1.5, 0.0)
    with pytest.raises(InvalidConfig, match="must be the start position"):
        compile_task(cfg.task, X0 + 0.01, np.zeros(2), None)
    with pytest.raises(InvalidConfig, match=r"times\[1\] must be greater"):
        loads(head + '[task]\nkind = "spline"\npoints = [[1.5, 0], [1.6, 0]]\n'
              "times = [1.0, 1.0]\n" + tail)  # fmt: skip
    with pytest.raises(InvalidConfig, match="angle_deg must not be 0"):
        loads(head + '[task]\nkind = "arc"\ncenter = [1.4, -0.25]\nangle_deg = 0\n'
              "duration = 2\n" + tail)  # fmt: skip


def test_the_paper_arm_draws_a_circle():
    """An arc task through the runner: the whole circle completes, tracked to micrometres."""
    import flexarm
    from flexarm.config import from_dict, to_dict

    d = to_dict(flexarm.load(Path(__file__).resolve().parents[1] / "examples" / "paper.toml"))
    d["strategy"] = {"name": "weighted"}
    d["task"] = {"kind": "arc", "center": [1.38356392, -0.25881905], "angle_deg": 360.0,
                 "duration": 3.0, "hold": 0.5}  # fmt: skip
    d["simulation"]["t_end"] = 3.5
    r = flexarm.run(from_dict(d))
    assert r.status == "completed"
    assert flexarm.summarize(r)["tracking"]["max_err_nominal_m"] < 1e-5

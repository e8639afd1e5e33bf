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

"""The prescribed joint motions beyond the quintic: the KRB spin-up and a tabulated motion.

Both are compiled into TaskArrays (kinds JOINT_SPINUP and JOINT_TABLE) and evaluated by the
same compiled ``task_eval`` as every task: q, q', q'' exact (the closed form; the spline).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from flexarm.config import dumps, load, loads
from flexarm.exceptions import InvalidConfig
from flexarm.spec import JointMotion, JointTable, SpinUp
from flexarm.tasks.compiled import JOINT_SPINUP, JOINT_TABLE, compile_task

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
ARM = (EXAMPLES / "paper.toml").read_text().split("[task]")[0]


def krb(t: float, w: float, T: float) -> tuple[float, float, float]:
    """Kane, Ryan & Banerjee's spin-up law (their eq. for theta) and its derivatives."""
    if t <= T:
        return (
            w / T * (t * t / 2 + (T / (2 * math.pi)) ** 2 * (math.cos(2 * math.pi * t / T) - 1)),
            w / T * (t - T / (2 * math.pi) * math.sin(2 * math.pi * t / T)),
            w / T * (1 - math.cos(2 * math.pi * t / T)),
        )
    return w * (t - T / 2), w, 0.0


def test_spinup_is_krb_profile_exactly():
    """q, q', q'' of the compiled spin-up equal KRB's closed form, per joint, to rounding."""
    q0 = np.array([0.3, -0.2, 0.1])
    rate = np.array([6.0, -2.0, 0.0])
    task = compile_task(SpinUp(rate, 15.0, 5.0), np.zeros(2), np.zeros(2), q0)
    assert task.arrays.kind == JOINT_SPINUP
    assert task.duration == 20.0 and task.motion_end == 15.0
    for t in (0.0, 0.7, 7.5, 14.99, 15.0, 19.0):
        q, qd, qdd = task.joint_at(t)
        for j in range(3):
            ref = krb(t, rate[j], 15.0)
            assert q[j] == pytest.approx(q0[j] + ref[0], rel=1e-13, abs=1e-13)
            assert qd[j] == pytest.approx(ref[1], rel=1e-13, abs=1e-13)
            assert qdd[j] == pytest.approx(ref[2], rel=1e-13, abs=1e-13)
    np.testing.assert_allclose(task.q_goal, q0 + 7.5 * rate)


def test_spinup_acceleration_is_continuous_and_rate_integrates():
    """q'' is 0 at both ends of the spin-up; q' and q are its integrals (finite differences)."""
    task = compile_task(SpinUp([4.0], 10.0, 2.0), np.zeros(2), np.zeros(2), np.zeros(1))
    h = 1e-5
    for t in (1.0, 5.0, 9.0, 11.0):
        qm, qdm, _ = task.joint_at(t - h)
        qp, qdp, _ = task.joint_at(t + h)
        _, qd, qdd = task.joint_at(t)
        assert (qp - qm)[0] / (2 * h) == pytest.approx(qd[0], rel=1e-8)
        assert (qdp - qdm)[0] / (2 * h) == pytest.approx(qdd[0], rel=1e-6, abs=1e-9)
    assert task.joint_at(0.0)[2][0] == 0.0
    assert abs(task.joint_at(10.0 - 1e-9)[2][0]) < 1e-9
    assert task.joint_at(10.0)[2][0] == 0.0


def test_spinup_model_file_one_number_is_joint_one():
    """rate_deg_s = one number turns joint 1 only; an array sets every joint; round trip."""
    c = loads(ARM + '[task]\nkind = "spinup"\nrate_deg_s = 30\nduration = 2.0\nhold = 1\n')
    assert isinstance(c.task, SpinUp) and isinstance(c.task, JointMotion)
    assert c.task.rate == pytest.approx((math.radians(30), 0.0, 0.0))
    assert c.t_end == 3.0
    assert loads(dumps(c)) == c
    c = loads(ARM + '[task]\nkind = "spinup"\nrate_deg_s = [10, 20, -5]\nduration = 2.0\n')
    assert c.task.rate == pytest.approx(tuple(math.radians(v) for v in (10, 20, -5)))
    assert loads(dumps(c)) == c
    with pytest.raises(InvalidConfig, match="task.rate_deg_s must have 3 entries"):
        loads(ARM + '[task]\nkind = "spinup"\nrate_deg_s = [1, 2]\nduration = 2.0\n')
    with pytest.raises(InvalidConfig, match="task.duration"):
        loads(ARM + '[task]\nkind = "spinup"\nrate_deg_s = 1\nduration = 0\n')
    with pytest.raises(InvalidConfig, match="q_goal_deg is not a valid key"):
        loads(ARM + '[task]\nkind = "spinup"\nrate_deg_s = 1\nduration = 1\nq_goal_deg = [0,0,0]\n')


def test_table_is_a_natural_spline_then_keeps_its_end_rate():
    """The table's q, q', q'' are scipy's natural CubicSpline; after the end, its rate."""
    ts = np.linspace(0.0, 2.0, 11)
    q = np.column_stack((0.2 + np.sin(2 * ts), 0.5 * ts**2, np.zeros_like(ts)))
    task = compile_task(JointTable(ts, q, hold=1.0), np.zeros(2), np.zeros(2), q[0])
    assert task.arrays.kind == JOINT_TABLE and task.duration == 3.0
    spline = CubicSpline(ts, q, bc_type="natural")
    for t in (0.0, 0.05, 0.2, 1.33, 1.999, 2.0):
        qq, qd, qdd = task.joint_at(t)
        np.testing.assert_allclose(qq, spline(t), atol=1e-13)
        np.testing.assert_allclose(qd, spline(t, 1), atol=1e-12)
        np.testing.assert_allclose(qdd, spline(t, 2), atol=1e-10)
    qq, qd, qdd = task.joint_at(2.5)
    np.testing.assert_allclose(qd, spline(2.0, 1), atol=1e-12)
    np.testing.assert_allclose(qq, spline(2.0) + 0.5 * spline(2.0, 1), atol=1e-12)
    assert np.all(qdd == 0.0)


def test_table_from_csv_and_inline_and_callable(tmp_path):
    """A CSV next to the model file, the inline arrays and a sampled callable agree."""
    ts = np.linspace(0.0, 1.0, 21)
    deg = np.column_stack((75 + 10 * ts**3, -150 + 0 * ts, 60 + 5 * np.sin(3 * ts)))
    csv = tmp_path / "motion.csv"
    csv.write_text(
        "t,q1_deg,q2_deg,q3_deg\n"
        + "\n".join(
            ",".join(repr(float(v)) for v in (t, *row)) for t, row in zip(ts, deg, strict=True)
        )
    )
    model = tmp_path / "arm.toml"
    model.write_text(ARM + '[task]\nkind = "table"\nfile = "motion.csv"\nhold = 0.5\n')
    c = load(model)
    assert isinstance(c.task, JointTable)
    np.testing.assert_allclose(np.degrees(np.array(c.task.q)), deg, atol=1e-12)
    assert loads(dumps(c)) == c  # written back inline
    fn = JointTable.from_callable(
        lambda t: np.radians([75 + 10 * t**3, -150.0, 60 + 5 * math.sin(3 * t)]), 1.0, 0.05, 0.5
    )
    np.testing.assert_allclose(fn.times, c.task.times, atol=1e-15)
    np.testing.assert_allclose(fn.q, c.task.q, atol=1e-12)
    with pytest.raises(InvalidConfig, match="must equal initial.q_deg"):
        bad = loads(
            ARM.replace("q_deg = [75.0", "q_deg = [70.0") + '[task]\nkind = "table"\n'
            "times = [0, 1]\nq_deg = [[75, -150, 60], [80, -150, 60]]\n"
        )
        compile_task(bad.task, np.zeros(2), np.zeros(2), np.array(bad.initial.q))
    with pytest.raises(InvalidConfig, match="cannot read"):
        loads(ARM + '[task]\nkind = "table"\nfile = "/nonexistent/m.csv"\n')
    secret = tmp_path / "secret.csv"  # a file that is not a motion: its content is not quoted
    secret.write_text("t,q1,q2,q3\n0,75,-150,60\n1,password123,-150,60\n")
    with pytest.raises(InvalidConfig, match=r"line 3, column 2: not a number") as err:
        loads(ARM + f'[task]\nkind = "table"\nfile = "{secret}"\n')
    assert "password123" not in str(err.value)
    with pytest.raises(InvalidConfig, match="times.1. must be greater"):
        JointTable([0.0, 0.0], [[0.0], [1.0]])


def test_spinup_runs_as_prescribed_motion():
    """run_config integrates eq. (8) only: the recorded q is the spin-up, exactly."""
    import flexarm

    c = loads(
        ARM + '[task]\nkind = "spinup"\nrate_deg_s = [0, 0, 60]\nduration = 0.5\nhold = 0.1\n'
        "[simulation]\ndt = 1e-3\n"
    )
    r = flexarm.run(c, outputs=())
    q = np.asarray(r.ds.q.values)
    t = np.asarray(r.ds.time.values)
    ref = np.array([krb(tt, math.radians(60), 0.5)[0] for tt in t]) + c.initial.q[2]
    np.testing.assert_allclose(q[:, 2], ref, atol=1e-12)
    np.testing.assert_allclose(q[:, 0], c.initial.q[0], atol=0)

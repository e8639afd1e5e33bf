"""Input shaping (``zv_shaper``, ``zvd_shaper``): the shaper design, the shaped task, the arm.

* the ZV and ZVD formulas leave no residual vibration on a damped oscillator at their design
  point (closed-form superposition of impulse responses, and the classical ratio V), ZVD also
  with zero slope there;
* the shaped task is consistent (x' = dx/dt, x'' = dx'/dt), starts where the task starts and
  ends at rest where it ends, ``shaper_delays`` later;
* on the paper's arm the shaped pseudo-inverse leaves less residual vibration than the plain
  one, and ends its motion half a period (ZV) or one period (ZVD) of the first mode later;
* bad parameters are named.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import flexarm
from flexarm.config import from_dict, load, to_dict
from flexarm.exceptions import InvalidConfig
from flexarm.metrics import summarize
from flexarm.model import build_cached
from flexarm.runner import start_task
from flexarm.shaping import design, first_mode, residual_vibration, shape
from flexarm.spec import AccelerationProfile, LinePath, WaypointPath
from flexarm.strategies import make
from flexarm.tasks.compiled import compile_task, task_acc_into

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"

OMEGA = 2.0 * math.pi * 4.0  # [rad/s]


def _oscillator_residual(delays, amplitudes, omega, zeta):
    """Amplitude of a damped oscillator's free motion after an impulse train (time domain).

    The unit-impulse response is ``exp(-zeta w s) sin(wd s) / wd``.  The summed responses at
    the last impulse, (x, v), start a free motion ``exp(-zeta w s) (c1 cos wd s + c2 sin wd s)``
    with ``c1 = x``, ``c2 = (v + zeta w x) / wd``; its amplitude ``hypot(c1, c2)`` relative to
    that of one unit impulse at that instant (``1 / wd``) is returned.
    """
    wd = omega * math.sqrt(1 - zeta**2)
    t = float(np.max(delays))
    x = v = 0.0
    for tk, ak in zip(delays, amplitudes, strict=True):
        s = t - tk
        e = math.exp(-zeta * omega * s)
        x += ak * e * math.sin(wd * s) / wd
        v += ak * e * (math.cos(wd * s) - zeta * omega / wd * math.sin(wd * s))
    c1, c2 = x, (v + zeta * omega * x) / wd
    return math.hypot(c1, c2) * wd


@pytest.mark.parametrize("kind", ["zv", "zvd"])
@pytest.mark.parametrize("zeta", [0.0, 0.005, 0.05, 0.3])
def test_shaper_cancels_the_design_mode(kind: str, zeta: float) -> None:
    """At its design (omega, zeta) a ZV / ZVD shaper leaves no vibration; sum A = 1."""
    t, a = design(kind, OMEGA, zeta)
    assert t.shape == a.shape == ((2,) if kind == "zv" else (3,))
    assert a.sum() == pytest.approx(1.0, abs=1e-15) and np.all(a > 0) and t[0] == 0.0
    Td = 2 * math.pi / (OMEGA * math.sqrt(1 - zeta**2))
    assert t[-1] == pytest.approx(Td / 2 if kind == "zv" else Td, rel=1e-14)
    assert _oscillator_residual(t, a, OMEGA, zeta) < 1e-12
    assert residual_vibration(t, a, OMEGA, zeta) < 1e-12
    # one impulse (no shaper) leaves all of it; a shaper tuned 30 % off leaves a lot
    assert _oscillator_residual([0.0], [1.0], OMEGA, zeta) == pytest.approx(1.0)
    t_off, a_off = design(kind, 1.3 * OMEGA, zeta)
    assert _oscillator_residual(t_off, a_off, OMEGA, zeta) > 0.05
    assert residual_vibration(t_off, a_off, OMEGA, zeta) == pytest.approx(
        _oscillator_residual(t_off, a_off, OMEGA, zeta), rel=1e-10
    )


@pytest.mark.parametrize("r", [0.5, 0.8, 0.95, 1.1, 1.25, 1.6])
def test_undamped_residual_has_the_classical_closed_form(r: float) -> None:
    """Undamped: V_ZV(r) = |cos(pi r / 2)| and V_ZVD(r) = cos^2(pi r / 2), r = omega / omega_0."""
    c = math.cos(math.pi * r / 2)
    t, a = design("zv", OMEGA, 0.0)
    assert residual_vibration(t, a, r * OMEGA, 0.0) == pytest.approx(abs(c), abs=1e-13)
    t, a = design("zvd", OMEGA, 0.0)
    assert residual_vibration(t, a, r * OMEGA, 0.0) == pytest.approx(c * c, abs=1e-13)
    assert _oscillator_residual(t, a, r * OMEGA, 0.0) == pytest.approx(c * c, abs=1e-12)


@pytest.mark.parametrize("zeta", [0.0, 0.01, 0.1])
def test_zvd_is_flat_at_the_design_frequency_zv_is_not(zeta: float) -> None:
    """dV/domega = 0 at the design point for ZVD (V ~ c h^2), not for ZV (V ~ c |h|).

    Undamped, c = pi / 2 (ZV) and pi^2 / 4 (ZVD): the slopes of |cos(pi r / 2)| and its square.
    """
    for sign in (1.0, -1.0):
        v_zv, v_zvd = [], []
        for h in (1e-3, 1e-4):
            w = OMEGA * (1 + sign * h)
            v_zv.append(residual_vibration(*design("zv", OMEGA, zeta), w, zeta) / h)
            v_zvd.append(residual_vibration(*design("zvd", OMEGA, zeta), w, zeta) / h**2)
        assert v_zv[0] == pytest.approx(v_zv[1], rel=1e-3) and v_zv[1] > 1.0  # a slope
        assert v_zvd[0] == pytest.approx(v_zvd[1], rel=1e-3)  # no slope: quadratic
        if zeta == 0.0:
            assert v_zv[1] == pytest.approx(math.pi / 2, rel=1e-6)
            assert v_zvd[1] == pytest.approx(math.pi**2 / 4, rel=1e-6)
    # what the flatness buys (at twice the delay): ZVD is more robust to a +-20 % mistuning
    for r in (0.8, 1.2):
        v_zv = residual_vibration(*design("zv", OMEGA, zeta), r * OMEGA, zeta)
        v_zvd = residual_vibration(*design("zvd", OMEGA, zeta), r * OMEGA, zeta)
        assert v_zvd < 0.4 * v_zv


def test_design_rejects_bad_input() -> None:
    for kind, w, z, field in (
        ("zvdd", OMEGA, 0.0, "shaper"),
        ("zv", -1.0, 0.0, "omega"),
        ("zv", 0.0, 0.0, "omega"),
        ("zv", math.inf, 0.0, "omega"),
        ("zvd", OMEGA, 1.0, "zeta"),
        ("zvd", OMEGA, -0.1, "zeta"),
    ):
        with pytest.raises(InvalidConfig) as e:
            design(kind, w, z)
        assert e.value.field == field


# -- the shaped task ---------------------------------------------------------------------------


def _tasks():
    x0 = np.array([1.0, 0.5])
    yield compile_task(
        AccelerationProfile(segments=((1.5, (0.5, 0.5)), (3.0, (-0.5, -0.5)))),
        x0,
        np.zeros(2),
        np.zeros(3),
    )
    yield compile_task(LinePath(goal=(1.3, 0.9), duration=1.0, hold=0.5), x0, np.zeros(2), [0.0])
    yield compile_task(
        WaypointPath(points=((1.2, 0.5), (1.2, 0.8)), durations=(0.7, 0.6)),
        x0,
        np.zeros(2),
        np.zeros(3),
    )


@pytest.mark.parametrize("k", [0, 1, 2])
@pytest.mark.parametrize("kind", ["zv", "zvd"])
def test_shaped_task_is_consistent_and_rest_to_rest(k: int, kind: str) -> None:
    """x' = dx/dt and x'' = dx'/dt (between jumps); same start, same end, later, at rest."""
    task = list(_tasks())[k]
    delays, amps = design(kind, OMEGA, 0.02)
    sh = shape(task, delays, amps)
    assert sum(sh.shaper_amplitudes) == pytest.approx(1.0, abs=1e-15)
    assert sh.motion_end == pytest.approx(task.motion_end + delays[-1], rel=1e-14)
    assert sh.duration == pytest.approx(task.duration + delays[-1], rel=1e-14)
    arr = sh.arrays
    assert np.array_equal(arr.sh_t, delays) and np.array_equal(arr.sh_a, amps)
    # jumps of x'' (acceleration profile): segment ends shifted by each delay
    jumps = np.add.outer(delays, np.r_[0.0, getattr(task, "t_ends", [])]).ravel()
    h = 1e-6
    out = np.zeros(2)
    for t in np.linspace(0.013, sh.motion_end + 0.3, 97):
        if np.min(np.abs(jumps - t)) < 10 * h:
            continue
        x, v, a = sh.at(t)
        assert np.allclose((sh.at(t + h)[0] - sh.at(t - h)[0]) / (2 * h), v, atol=1e-8)
        assert np.allclose((sh.at(t + h)[1] - sh.at(t - h)[1]) / (2 * h), a, atol=1e-6)
        task_acc_into(arr, float(t), out)
        assert np.array_equal(out, a)
    # the same start state; the same end, reached the last delay later, at rest
    x_0, v_0, _ = sh.at(0.0)
    assert np.allclose(x_0, task.at(0.0)[0]) and np.allclose(v_0, 0.0)
    x_end, v_end, a_end = task.at(task.motion_end)
    for t in (sh.motion_end, sh.motion_end + 1e-9, sh.motion_end + 0.7):
        x, v, a = sh.at(t)
        assert np.allclose(x, x_end, atol=1e-14) and np.allclose(v, 0.0, atol=1e-14)
        if t > sh.motion_end:  # (a profile's segment includes its end)
            assert np.allclose(a, 0.0)
    # before the motion ends the shaped command lags
    x_mid = sh.at(0.5 * task.motion_end)[0]
    assert np.linalg.norm(x_mid - task.at(0.5 * task.motion_end)[0]) > 1e-4


def test_unshaped_task_has_one_unit_impulse_and_shaping_composes() -> None:
    task = next(_tasks())
    arr = task.arrays
    assert arr.sh_t.tolist() == [0.0] and arr.sh_a.tolist() == [1.0]
    d1, a1 = design("zv", OMEGA, 0.0)
    d2, a2 = design("zv", OMEGA, 0.0)
    twice = shape(shape(task, d1, a1), d2, a2)  # ZV * ZV = ZVD (undamped)
    d, a = design("zvd", OMEGA, 0.0)
    assert twice.motion_end == pytest.approx(shape(task, d, a).motion_end)
    for t in (0.1, 1.4, 1.55, 2.9, 3.2):
        assert np.allclose(twice.at(t)[0], shape(task, d, a).at(t)[0], atol=1e-14)
    with pytest.raises(ValueError, match="sum to 1"):
        shape(task, [0.0, 0.1], [0.5, 0.6])
    with pytest.raises(ValueError, match=">= 0"):
        shape(task, [-0.1, 0.1], [0.5, 0.5])


def test_shaped_task_from_a_moving_start_starts_at_x0() -> None:
    """With x'(0) != 0 the shaped command starts at x0 and ends on the unshaped coasting line."""
    x0, v0 = np.array([1.0, -0.2]), np.array([0.1, 0.05])
    task = compile_task(
        AccelerationProfile(segments=((1.0, (0.3, 0.0)), (2.0, (-0.3, 0.0)))),
        x0,
        v0,
        np.zeros(3),
    )
    sh = shape(task, *design("zvd", OMEGA, 0.0))
    x, v, a = sh.at(0.0)
    assert np.allclose(x, x0, atol=1e-15) and np.allclose(v, v0)
    assert np.allclose(a, [0.3 / 4, 0.0])  # the first impulse, A_0 = 1/4 (undamped ZVD)
    for t in (2.5, 3.0):
        assert np.allclose(sh.at(t)[0], task.at(t)[0], atol=1e-14)
        assert np.allclose(sh.at(t)[1], v0)


# -- on the arm --------------------------------------------------------------------------------


def _paper(strategy: str, **params):
    cfg = load(PAPER)
    d = to_dict(cfg)
    d["strategy"] = {"name": strategy, **params}
    return from_dict(d)


@pytest.fixture(scope="module")
def paper_runs():
    return {
        s: flexarm.run(_paper(s), outputs=("kinematics",))
        for s in ("pseudoinverse", "zv_shaper", "zvd_shaper")
    }


def test_first_mode_is_that_of_flexarm_modes() -> None:
    """4.134 Hz on the paper arm at q0 (``flexarm modes``), damping the link's 0.5 %."""
    cfg = load(PAPER)
    omega, zeta = first_mode(build_cached(cfg.arm), np.asarray(cfg.initial.q))
    assert omega / (2 * math.pi) == pytest.approx(4.1342, abs=1e-4)
    assert zeta == pytest.approx(0.005, rel=1e-6)


def test_shaper_reduces_residual_vibration_on_the_paper_arm(paper_runs) -> None:
    """Residual EE vibration (t > motion end, to 4 s): pinv 1.00 mm, ZV 0.18 mm, ZVD 0.13 mm.

    The shaper is tuned to the first mode at q0 (4.134 Hz); the arm's frequency drifts as it
    moves and the second mode (25.9 Hz) is not shaped, so the residual is not zero, but it
    is more than five times lower, and the peak EE vibration is halved.
    """
    s = {k: summarize(r)["vibration"] for k, r in paper_runs.items()}
    assert all(r.status == "completed" for r in paper_runs.values())
    pinv = s["pseudoinverse"]["residual_vibration_m"]
    zv = s["zv_shaper"]["residual_vibration_m"]
    zvd = s["zvd_shaper"]["residual_vibration_m"]
    assert pinv == pytest.approx(1.0e-3, rel=0.05)
    assert zv < pinv / 5 and zvd < zv
    for k in ("zv_shaper", "zvd_shaper"):
        assert s[k]["max_ee_deflection_m"] < 0.6 * s["pseudoinverse"]["max_ee_deflection_m"]
    # the cost: the motion ends half a period (ZV) or one period (ZVD) later
    half = 0.5 / 4.13423152427555 / math.sqrt(1 - 0.005**2)
    assert paper_runs["pseudoinverse"].motion_end == pytest.approx(3.0)
    assert paper_runs["zv_shaper"].motion_end == pytest.approx(3.0 + half, rel=1e-9)
    assert paper_runs["zvd_shaper"].motion_end == pytest.approx(3.0 + 2 * half, rel=1e-9)


def test_shaped_run_records_its_shaper_and_tracks_the_shaped_command(paper_runs) -> None:
    r = paper_runs["zvd_shaper"]
    p = json.loads(r.attrs["strategy_params"])
    assert r.attrs["strategy"] == "zvd_shaper"
    assert p["shaper"] == "zvd" and p["frequency_hz"] is None
    assert p["tuned_frequency_hz"] == pytest.approx(4.1342, abs=1e-4)
    assert len(p["delays_s"]) == 3 and sum(p["amplitudes"]) == pytest.approx(1.0)
    # the desired end-effector of the result is the shaped one: the nominal EE follows it
    ds = r.ds
    x_des = ds["x_desired"].values
    err = np.linalg.norm(x_des - ds["x_nominal"].values, axis=1)
    assert np.max(err) < 1e-3
    cfg = _paper("zvd_shaper")
    task = shape(start_task(build_cached(cfg.arm), cfg), p["delays_s"], p["amplitudes"])
    for k in (500, 1500, 3100):
        assert np.allclose(x_des[k], task.at(float(r.time[k]))[0], atol=1e-12)


def test_frequency_override() -> None:
    """frequency_hz and zeta replace the tuning: delays 1 / (2 f) for ZV, undamped."""
    s = make("zv_shaper", {"frequency_hz": 5.0, "zeta": 0.0})
    cfg = load(PAPER)
    t, a = s.shaper_design(build_cached(cfg.arm), np.asarray(cfg.initial.q))
    assert t.tolist() == pytest.approx([0.0, 0.1]) and a.tolist() == pytest.approx([0.5, 0.5])
    assert s.params()["tuned_frequency_hz"] == pytest.approx(5.0)


@pytest.mark.parametrize(
    ("params", "field"),
    [
        ({"frequency_hz": -2.0}, "strategy.frequency_hz"),
        ({"frequency_hz": 0.0}, "strategy.frequency_hz"),
        ({"frequency_hz": "4"}, "strategy.frequency_hz"),
        ({"zeta": 1.0}, "strategy.zeta"),
        ({"zeta": 1.5}, "strategy.zeta"),
        ({"zeta": -0.01}, "strategy.zeta"),
        ({"zeta": math.nan}, "strategy.zeta"),
    ],
)
@pytest.mark.parametrize("name", ["zv_shaper", "zvd_shaper"])
def test_bad_parameters_name_the_field(name: str, params: dict, field: str) -> None:
    with pytest.raises(InvalidConfig) as e:
        make(name, params)
    assert e.value.field == field and field in str(e.value)
    with pytest.raises(InvalidConfig) as e:
        flexarm.run(_paper(name, **params))  # the same from a config (at load or at run)
    assert e.value.field == field


def test_rigid_arm_needs_a_frequency() -> None:
    """No flexible link: no mode to tune to, unless frequency_hz is given."""
    d = to_dict(load(PAPER))
    d["arm"]["links"][2]["flexible"] = False
    d["arm"]["links"][2]["modes"] = 0
    d["arm"]["links"][2]["damping_ratio"] = 0.0
    d["strategy"] = {"name": "zv_shaper"}
    with pytest.raises(InvalidConfig, match="frequency_hz") as e:
        flexarm.run(from_dict(d))
    assert e.value.field == "strategy.frequency_hz"
    d["strategy"]["frequency_hz"] = 4.0
    r = flexarm.run(from_dict(d), outputs=("kinematics",))
    assert r.status == "completed" and r.motion_end == pytest.approx(3.125)

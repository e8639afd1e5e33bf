"""Shared fixtures: a fake but physically shaped result dataset with known analytic signals.

The synthetic arm is a planar 3R arm (link lengths 1.0, 0.8, 0.6 m) whose third link is
flexible with two assumed modes.  Its signals are closed-form so that metrics have exact
answers:

* tip deflection of link 3:  w(t) = A exp(-t) sin(w_v t); since link 3 is the last link, the
  end-effector deflection is w(t) times the link's unit normal, so |deflection_ee| = |w(t)|;
* joint 2 speed: a Gaussian spike S exp(-((t - t_c)/s)^2) with S = 812.3 deg/s, t_c = 2.41 s
  (a synthetic spike, deliberately not the paper's numbers); joints 1 and 3 move slowly;
* nominal tracking error: e(t) = E t / t_end (x_desired = x_nominal - e(t) e_x);
* torques: sinusoids with known amplitudes over whole periods;
* coupling |P^T G n|: ~1 but collapsing to 1 % at t_c (NaN at the first step), while
  sigma_min(J) is the true smallest singular value of the 2x3 Jacobian (well conditioned).
"""

from __future__ import annotations

import json
import math
import os

os.environ.setdefault("MPLBACKEND", "Agg")
# the suite compiles in its own processes: never the uncompiled first run and background
# compile of FLEXARM_JIT=auto (tests/test_cache.py tests that mode in subprocesses)
os.environ.setdefault("FLEXARM_JIT", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from scipy.special import erf  # noqa: E402

from flexarm.results import Result  # noqa: E402

SPEC: dict[str, float] = {
    "dt": 0.01,
    "n_steps": 301,
    "motion_end": 2.45,  # a residual-vibration peak (t = 2.49 s) lies after it
    "A": 2.0e-3,  # tip-deflection amplitude [m]
    "w_vib": 2.0 * math.pi * 1.5,  # vibration angular frequency [rad/s]
    "spike_speed": math.radians(812.3),  # joint 2 peak speed [rad/s]
    "spike_time": 2.41,  # [s]
    "spike_width": 0.03,  # [s]
    "E": 1.0e-4,  # final nominal tracking error [m]
    "tau_amp": (10.0, 4.0, 1.5),  # [N m]
    "coupling_dip": 0.01,  # coupling at spike_time relative to its baseline
    "L": (1.0, 0.8, 0.6),  # link lengths [m]
}


def make_dataset(
    spec: dict | None = None, stop_index: int | None = None, **attrs_override: object
) -> xr.Dataset:
    """Build the synthetic result dataset (see module docstring).

    Args:
        spec: parameters (defaults to :data:`SPEC`).
        stop_index: if given, the run "diverged": arrays end after this many samples.
        **attrs_override: dataset attributes to replace.

    Returns:
        The dataset.
    """
    p = dict(SPEC if spec is None else spec)
    n = int(p["n_steps"]) if stop_index is None else int(stop_index)
    dt = p["dt"]
    t = np.arange(n) * dt
    t_end = (int(p["n_steps"]) - 1) * dt
    L = np.asarray(p["L"])
    S, tc, sw = p["spike_speed"], p["spike_time"], p["spike_width"]

    # joints
    q = np.empty((n, 3))
    qd = np.empty((n, 3))
    qdd = np.empty((n, 3))
    q[:, 0] = 0.2 + 0.3 * np.sin(0.5 * t)
    qd[:, 0] = 0.15 * np.cos(0.5 * t)
    qdd[:, 0] = -0.075 * np.sin(0.5 * t)
    g = np.exp(-(((t - tc) / sw) ** 2))
    q[:, 1] = 1.0 + S * sw * math.sqrt(math.pi) / 2 * (erf((t - tc) / sw) + erf(tc / sw))
    qd[:, 1] = S * g
    qdd[:, 1] = S * g * (-2 * (t - tc) / sw**2)
    q[:, 2] = 0.6 - 0.2 * t / t_end
    qd[:, 2] = -0.2 / t_end
    qdd[:, 2] = 0.0

    # kinematics
    th = np.cumsum(q, axis=1)  # absolute link angles
    c, s = np.cos(th), np.sin(th)
    J = np.zeros((n, 2, 3))
    for k in range(3):
        J[:, 0, k] = -(L[k:] * s[:, k:]).sum(axis=1)
        J[:, 1, k] = (L[k:] * c[:, k:]).sum(axis=1)
    sv = np.linalg.svd(J, compute_uv=False)
    manip = np.sqrt(np.linalg.det(J @ np.swapaxes(J, 1, 2)))

    frac = np.linspace(0.0, 1.0, 5)  # samples along each link
    pts = [np.zeros((n, 2))]
    base = np.zeros((n, 2))
    for k in range(3):
        u = np.stack([c[:, k], s[:, k]], axis=1)
        for f in frac[1:]:
            pts.append(base + f * L[k] * u)
        base = base + L[k] * u
    arm_nom = np.stack(pts, axis=1)  # (n, 13, 2)
    joint_points = [0, 4, 8, 12]

    w = p["A"] * np.exp(-t) * np.sin(p["w_vib"] * t)
    wd = p["A"] * np.exp(-t) * (p["w_vib"] * np.cos(p["w_vib"] * t) - np.sin(p["w_vib"] * t))
    n3 = np.stack([-s[:, 2], c[:, 2]], axis=1)
    arm_def = arm_nom.copy()
    for i, f in enumerate(frac):
        arm_def[:, 8 + i, :] += (f**2) * w[:, None] * n3
    x_nom = arm_nom[:, -1, :]
    defl = w[:, None] * n3
    x_act = x_nom + defl
    e_nom = p["E"] * t / t_end
    x_des = x_nom - e_nom[:, None] * np.array([1.0, 0.0])
    xd_nom = np.einsum("tij,tj->ti", J, qd)
    xd_des = xd_nom - (p["E"] / t_end) * np.array([1.0, 0.0])
    err_nom = np.linalg.norm(x_nom - x_des, axis=1)
    err_act = np.linalg.norm(x_act - x_des, axis=1)

    phi = np.stack([0.95 * w, 0.05 * w], axis=1)
    phid = np.stack([0.95 * wd, 0.05 * wd], axis=1)
    omega = np.stack([p["w_vib"] * (1 + 0.01 * np.sin(t)), 2 * math.pi * 9.0 * np.ones(n)], axis=1)
    a1, a2, a3 = p["tau_amp"]
    tau = np.stack(
        [
            a1 * np.sin(2 * math.pi * t / t_end),
            a2 * np.cos(2 * math.pi * t / t_end),
            a3 * np.sin(4 * math.pi * t / t_end),
        ],
        axis=1,
    )
    dip = (1 - p["coupling_dip"]) * np.exp(-(((t - tc) / 0.05) ** 2))
    coupling = (1 + 0.2 * np.sin(t)) * (1 - dip)
    coupling[0] = np.nan
    rank_A = np.ones(n)
    rank_A[0] = np.nan
    rank_Q = np.where(np.abs(t - tc) < 0.05, 1.0, 2.0)
    nan_first = np.ones(n)
    nan_first[0] = np.nan

    TJ = ("time", "joint")
    TX = ("time", "xy")
    T = ("time",)
    dv = {
        "q": (TJ, q, "rad", "joint angle"),
        "qd": (TJ, qd, "rad/s", "joint speed"),
        "qdd": (TJ, qdd, "rad/s^2", "joint acceleration"),
        "phi": (("time", "flex"), phi, "m", "flexural coordinate"),
        "phid": (("time", "flex"), phid, "m/s", "flexural rate"),
        "eta": (("time", "mode"), 1.3 * phi, "kg^0.5 m", "modal coordinate"),
        "etad": (("time", "mode"), 1.3 * phid, "kg^0.5 m/s", "modal rate"),
        "omega": (("time", "mode"), omega, "rad/s", "natural frequency"),
        "tip_deflection": (("time", "flink"), w[:, None], "m", "tip deflection"),
        "x_nominal": (TX, x_nom, "m", "nominal end-effector position"),
        "x_actual": (TX, x_act, "m", "actual end-effector position"),
        "x_desired": (TX, x_des, "m", "desired end-effector position"),
        "xd_nominal": (TX, xd_nom, "m/s", "nominal end-effector velocity"),
        "xd_desired": (TX, xd_des, "m/s", "desired end-effector velocity"),
        "deflection_ee": (TX, defl, "m", "end-effector deflection"),
        "err_nominal": (T, err_nom, "m", "nominal tracking error"),
        "err_actual": (T, err_act, "m", "actual tracking error"),
        "tau": (TJ, tau, "N m", "joint torque"),
        "manipulability": (T, manip, "m^2", "manipulability"),
        "sigma_min": (T, sv[:, -1], "m/rad", "smallest singular value of J"),
        "sigma_max": (T, sv[:, 0], "m/rad", "largest singular value of J"),
        "rank_A": (T, rank_A, "1", "rank of A"),
        "norm_A": (T, (0.5 + 0.1 * np.sin(t)) * nan_first, "a.u.", "norm of A"),
        "rank_Q": (T, rank_Q * nan_first, "1", "rank of Q"),
        "norm_Q": (T, 0.2 * rank_Q * nan_first, "a.u.", "norm of Q"),
        "coupling": (T, coupling, "a.u.", "|P^T G n|"),
        "residual": (T, 1e-12 * (1 + t) * nan_first, "a.u.", "|A eps1 - b|"),
        "eps1_norm": (T, np.abs(qdd).sum(axis=1) * nan_first, "rad/s^2", "|eps1|"),
        "arm_nominal": (("time", "point", "xy"), arm_nom, "m", "nominal centreline"),
        "arm_deformed": (("time", "point", "xy"), arm_def, "m", "deformed centreline"),
    }
    data_vars = {
        k: xr.Variable(dims, vals, attrs={"units": u, "long_name": ln})
        for k, (dims, vals, u, ln) in dv.items()
    }
    coords = {
        "time": ("time", t, {"units": "s", "long_name": "time"}),
        "joint": ("joint", np.arange(1, 4)),
        "flex": ("flex", np.array(["link3.mode1", "link3.mode2"])),
        "mode": ("mode", np.arange(1, 3)),
        "flink": ("flink", np.array([3])),
        "xy": ("xy", np.array(["x", "y"])),
        "point": ("point", np.arange(arm_nom.shape[1])),
    }
    diverged = stop_index is not None
    attrs = {
        "strategy": "vibration",
        "strategy_params": json.dumps({"k_v": 5.0, "xi_c": 0.7}),
        "scheme": "rk4",
        "dt": dt,
        "t_end": t_end,
        "motion_end": p["motion_end"],
        "status": "diverged" if diverged else "completed",
        "stop_time": float(t[-1] + dt) if diverged else math.nan,
        "stop_reason": "joint speed exceeded 1e3 rad/s" if diverged else "",
        "eps2_ineffective": 1,
        "n_joints": 3,
        "n_flex": 2,
        "arm_name": "synthetic 3R",
        "case_label": "Case 2: vibration only",
        "config_toml": '[arm]\nname = "synthetic 3R"\n',
        "flexarm_version": "0.1.0",
        "wall_time_s": 1.25,
        "warnings": json.dumps(["Q vanished identically"]),
        "joint_points": joint_points,
    }
    attrs.update(attrs_override)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


@pytest.fixture
def synthetic_spec() -> dict:
    """The analytic parameters of the synthetic dataset."""
    return dict(SPEC)


@pytest.fixture
def make_synthetic():
    """Factory ``make_synthetic(stop_index=None, **attrs) -> xr.Dataset``."""
    return make_dataset


@pytest.fixture
def synthetic_result() -> Result:
    """A completed synthetic run (301 steps, 3 joints, one flexible link with 2 modes)."""
    return Result(make_dataset())


@pytest.fixture
def diverged_result() -> Result:
    """A synthetic run that diverged: arrays end after 200 steps (t = 1.99 s), stop at 2.0 s."""
    return Result(
        make_dataset(
            stop_index=200,
            strategy="vibration_mobility",
            case_label="Case 3: vibration + mobility",
            eps2_ineffective=0,
        )
    )


def pytest_configure(config: pytest.Config) -> None:
    """On an empty kernel cache, compile the kernels in two processes before the tests start.

    Only for a run of the whole suite (or a marker's lane of it) in the controlling process:
    not in an xdist worker, not when files or tests are named.  ``FLEXARM_TEST_WARMUP=0``
    switches it off.  tests/warm_kernels.py says why.
    """
    if hasattr(config, "workerinput") or config.option.file_or_dir or config.option.collectonly:
        return
    if os.environ.get("FLEXARM_TEST_WARMUP", "1").lower() in ("0", "false", "no", "off"):
        return
    from flexarm import _cache

    if _cache.any_cached() or _cache.aot_present():
        return
    import subprocess
    import sys
    import time
    from pathlib import Path

    script = Path(__file__).with_name("warm_kernels.py")
    print(
        "flexarm: an empty kernel cache; compiling the planar and the spatial kernels side by "
        "side before the tests (a few minutes)",
        file=sys.stderr,
        flush=True,
    )
    t0 = time.perf_counter()
    parts = ("planar", "spatial")
    children = [
        subprocess.Popen([sys.executable, str(script), part], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
        for part in parts
    ]  # fmt: skip
    for part, child in zip(parts, children, strict=True):
        try:
            out, _ = child.communicate(timeout=1800)
        except subprocess.TimeoutExpired:  # never expected: the compile takes minutes
            child.kill()
            out, _ = child.communicate()
        if child.returncode != 0:  # the tests compile what it did not, and show any error
            print(f"flexarm: the {part} warm-up failed:\n{out[-2000:]}", file=sys.stderr)
    print(f"flexarm: kernels compiled in {time.perf_counter() - t0:.0f} s", file=sys.stderr)

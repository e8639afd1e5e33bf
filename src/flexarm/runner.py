"""The one entry point: Config -> model, task, strategy, scheme -> loop -> Result.

The CLI, ``reproduce``, sweeps and the Python API (``flexarm.run``) all come through
:func:`run_config` (or :func:`simulate` for a built arm and a compiled task):

1. ``build`` the arm (cached per arm description: a sweep over task or strategy parameters
   builds it once), compile the task to arrays, make the strategy and pack its parameters;
2. run the scheme's loop over preallocated state arrays: compiled for ``paper`` and ``rk4``
   with a compiled strategy, Python-driven otherwise (:mod:`flexarm.schemes`);
3. wrap the states in a :class:`~flexarm.results.Result`; the derived outputs
   (:mod:`flexarm.outputs`) are computed when the dataset is first used, and only the groups
   asked for.

This module is named ``runner`` so that neither it nor ``flexarm.simulate`` is shadowed by the
functions ``flexarm.run`` and ``flexarm.simulate``.
"""

from __future__ import annotations

import functools
import importlib
import json
import math
import time as _time
import warnings
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit
from flexarm.exceptions import FlexarmWarning, InvalidConfig, SimulationError, UnreachableTask
from flexarm.kinematics import forward, jacobian
from flexarm.model import ArmModel, BuiltArm, build
from flexarm.outputs import GROUPS
from flexarm.schemes.base import Outcome, scheme_info
from flexarm.spec import Arm, Config, JointMotion, SimulationSpec
from flexarm.strategies import Strategy, make
from flexarm.tasks import CompiledJointMotion, Task, TaskArrays, compile_task, task_eval

if TYPE_CHECKING:
    from flexarm.results import Result

FloatArray = NDArray[np.float64]
Progress = Callable[[float], None]

#: Rows per compiled call when a progress callback is given (about 100 updates a run).
_PROGRESS_CHUNKS = 100


@njit
def _first_unreachable(L: FloatArray, task: TaskArrays, times: FloatArray) -> int:
    """Index of the first time whose desired point leaves the annulus the arm can reach."""
    reach = 0.0
    longest = 0.0
    for v in L:
        reach += v
        longest = max(longest, v)
    inner = max(0.0, 2.0 * longest - reach)
    for k in range(times.shape[0]):
        x = task_eval(task, times[k])[0]
        r = math.hypot(x[0], x[1])
        if r > reach * (1 - 1e-9) or r < inner * (1 + 1e-9):
            return k
    return -1


def check_reachable(model: ArmModel, task: Task, times: FloatArray) -> None:
    """Raise UnreachableTask if the desired end-effector leaves the annulus the arm can reach."""
    if isinstance(task, CompiledJointMotion):
        return
    k = _first_unreachable(model.L, task.arrays, np.ascontiguousarray(times, dtype=float))
    if k >= 0:
        t = float(times[k])
        x = task.at(t)[0]
        r = float(np.hypot(*x))
        reach = float(np.sum(model.L))
        inner = max(0.0, 2.0 * float(np.max(model.L)) - reach)
        raise UnreachableTask(
            f"task: the desired end-effector reaches ({x[0]:.4g}, {x[1]:.4g}) m at "
            f"t = {t:.4g} s, {r:.4g} m from the base, outside the workspace "
            f"[{inner:.4g}, {reach:.4g}] m of this arm"
        )


def breakpoints(task: Task, t_end: float) -> list[float]:
    """Times where the task's acceleration may jump (segment ends, waypoints, motion end)."""
    pts = {0.0, float(t_end)}
    for name in ("t_ends", "t_nodes"):
        values = getattr(task, name, None)
        if values is not None:
            pts.update(float(x) for x in values if 0 < x < t_end)
    if isinstance(task, CompiledJointMotion) and 0 < task.T < t_end:
        pts.add(float(task.T))
    return sorted(pts)


def _reason(out: Outcome, time: FloatArray, qd_max: float) -> str:
    t1 = float(time[min(out.rows, time.shape[0] - 1)])
    if out.stop == 1:
        return f"non-finite state at t = {t1:.6g} s"
    if out.stop == 2:
        return (f"joint {out.joint + 1} speed {math.degrees(out.speed):.6g} deg/s exceeds "
                f"qd_max = {math.degrees(qd_max):.6g} deg/s at t = {t1:.6g} s")
    return out.message


def simulate(
    built: BuiltArm,
    task: Task,
    strategy: Strategy | None,
    q0: FloatArray,
    qd0: FloatArray,
    settings: SimulationSpec,
    progress: Progress | None = None,
    case_label: str = "",
    config_text: str = "",
    phi0: FloatArray | None = None,
    phid0: FloatArray | None = None,
    outputs: Sequence[str] = GROUPS,
) -> Result:
    """Simulate one run and return its :class:`~flexarm.results.Result`.

    Args:
        built: the compiled arm (:func:`flexarm.model.build`).
        task: compiled task (:func:`flexarm.tasks.compile_task`); a joint-motion task
            prescribes q(t) and only the flexural equations (8) are integrated.
        strategy: the redundancy-resolution strategy (ignored for joint motion).
        q0: initial joint angles, (n_R,) [rad].
        qd0: initial joint rates, (n_R,) [rad/s].
        settings: step, horizon, scheme, divergence bound, feedback gains, tolerances.
        progress: called with the completed fraction in [0, 1].
        case_label: a label for reports ("Case 2: vibration only").
        config_text: the TOML the run came from, stored in the result.
        phi0: initial flexural coordinates, (n_F,) [m] (default: undeformed).
        phid0: initial flexural rates, (n_F,) [m/s] (default: at rest).
        outputs: the derived output groups of :data:`flexarm.outputs.GROUPS` the Result
            holds (computed when its dataset is first used).

    Returns:
        The result; ``status`` is ``"diverged"`` if the run stopped early.
    """
    from flexarm.results import Result

    wall0 = _time.perf_counter()
    model = built.model
    nq, nf = model.n_q, model.n_f
    q0 = np.asarray(q0, dtype=float)
    qd0 = np.asarray(qd0, dtype=float)
    if q0.shape != (nq,) or qd0.shape != (nq,):
        raise SimulationError(f"initial state must have {nq} joints, got {q0.shape}, {qd0.shape}")
    groups = tuple(outputs)
    bad = [g for g in groups if g not in GROUPS]
    if bad:
        raise InvalidConfig(f"outputs {bad} unknown; valid: {', '.join(GROUPS)}", "outputs", bad)
    info = scheme_info(settings.scheme)
    if not info.from_config:
        raise InvalidConfig(f"simulation.scheme {settings.scheme!r} needs joint torques; use "
                            "flexarm.forward_dynamics", "simulation.scheme", settings.scheme)
    dt = settings.dt
    t_end = settings.t_end if settings.t_end is not None else task.duration
    n_steps = int(round(t_end / dt))
    if n_steps < 1:
        raise InvalidConfig(f"simulation.t_end = {t_end} s is shorter than one step dt = {dt} s",
                            "simulation.t_end", t_end)
    time = dt * np.arange(n_steps + 1, dtype=float)
    check_reachable(model, task, time[:: max(1, n_steps // 200)])
    prescribed = isinstance(task, CompiledJointMotion)
    if not prescribed:
        if strategy is None:
            raise SimulationError("an end-effector task needs a strategy")
        strategy.bind(nq, nf)
    d0 = np.zeros(nf) if phi0 is None else np.asarray(phi0, dtype=float)
    dd0 = np.zeros(nf) if phid0 is None else np.asarray(phid0, dtype=float)
    if d0.shape != (nf,) or dd0.shape != (nf,):
        raise SimulationError(f"phi0 and phid0 must have {nf} entries (the arm's flexural "
                              f"coordinates), got {d0.shape} and {dd0.shape}")
    ta = task.arrays
    if prescribed:
        q0, qd0, _ = task_eval(ta, 0.0)
    diag_defs = () if prescribed or strategy is None else strategy.diagnostics
    T = n_steps + 1
    Q = np.full((T, nq), np.nan)
    QD = np.full((T, nq), np.nan)
    QDD = np.full((T, nq), np.nan)
    D = np.full((T, nf), np.nan)
    DD = np.full((T, nf), np.nan)
    XDD = np.full((T, 2), np.nan)
    DIAG = np.full((T, len(diag_defs)), np.nan)
    Q[0], QD[0], D[0], DD[0] = q0, qd0, d0, dd0
    q_prev0 = q0 - dt * qd0  # q_{-1}: consistent with q'(0)
    kp, kd = (float(g) for g in settings.feedback)
    compiled = prescribed or (strategy is not None and strategy.compiled)
    code = -1 if prescribed or strategy is None or strategy.kernel_code is None else int(
        strategy.kernel_code)
    params = (np.zeros(0) if prescribed or strategy is None
              else np.ascontiguousarray(strategy.kernel_params(nq, nf), dtype=float))
    arrays = (time, Q, QD, QDD, D, DD, XDD, DIAG)
    if info.name == "adaptive":
        from flexarm.schemes import adaptive

        if not compiled:
            raise InvalidConfig(f"strategy {strategy.name!r} has no compiled kernel; the "  # type: ignore[union-attr]
                                "adaptive scheme needs one (use paper or rk4)",
                                "simulation.scheme", info.name)
        out = adaptive.run(model, ta, prescribed, code, params, breakpoints(task, t_end),
                           settings.qd_max, kp, kd, settings.rtol, settings.atol, *arrays)
        if progress is not None:
            progress(1.0)
    elif compiled:
        loop = importlib.import_module(info.module).loop
        chunk = T if progress is None else max(1, T // _PROGRESS_CHUNKS)
        n0 = 0
        while True:
            n1 = min(T, n0 + chunk)
            stop, rows, joint, speed = loop(model, ta, prescribed, code, params, dt, n0, n1,
                                            n_steps, settings.qd_max, kp, kd, q_prev0, *arrays)
            if progress is not None:
                progress(min(rows, T) / T)
            if stop != 0 or n1 >= T:
                out = Outcome(int(stop), int(rows), int(joint), float(speed))
                break
            n0 = n1
    else:
        from flexarm.schemes import driven

        out = driven.run(info.name, strategy, model, ta, dt, n_steps, settings.qd_max,  # type: ignore[arg-type]
                         kp, kd, q_prev0, *arrays)
        if progress is not None:
            progress(1.0)
    rows = out.rows
    if progress is not None and out.stop != 0:
        progress(1.0)  # the run is over (it stopped early; the result says when and why)
    status = "completed" if out.stop == 0 else "diverged"
    reason = "" if out.stop == 0 else _reason(out, time, settings.qd_max)
    stop_time = math.nan if out.stop == 0 else float(time[min(rows, T - 1)])
    states = {
        "time": time[:rows], "q": Q[:rows], "qd": QD[:rows], "qdd": QDD[:rows],
        "phi": D[:rows], "phid": DD[:rows], "xdd_cmd": XDD[:rows],
    }
    diags = {dg.name: DIAG[:rows, k] for k, dg in enumerate(diag_defs)}
    warn_list: list[str] = []
    eps2_ineffective = 0
    if strategy is not None and strategy.uses_eps2 and not prescribed and "rank_Q" in diags:
        rq = diags["rank_Q"]
        if np.any(np.isfinite(rq)) and np.nanmax(rq) == 0:
            eps2_ineffective = 1
            n_red = nq - 2
            msg = (
                f"strategy {strategy.name!r}: Q = 0 at every step (rank 0), so eps2 has no "
                f"effect and the run equals 'vibration' ({n_red} redundant joint"
                f"{'s' if n_red != 1 else ''}: A^+A = N at every step). Mobility needs more "
                f"redundant joints than the rank of A (docs/method.md, 'eps2 with one "
                f"redundant joint')."
            )
            warn_list.append(msg)
            warnings.warn(msg, FlexarmWarning, stacklevel=2)
    if status == "diverged":
        warn_list.append(f"run stopped: {reason}")
    attrs = {
        "strategy": "prescribed" if prescribed else strategy.name,  # type: ignore[union-attr]
        "strategy_params": json.dumps({} if prescribed or strategy is None else strategy.params()),
        "scheme": info.name,
        "dt": dt,
        "t_end": float(t_end),
        "motion_end": float(task.motion_end),
        "status": status,
        "stop_time": stop_time,
        "stop_reason": reason,
        "eps2_ineffective": eps2_ineffective,
        "n_joints": nq,
        "n_flex": nf,
        "arm_name": built.spec.name,
        "case_label": case_label,
        "config_toml": config_text,
        "wall_time_s": _time.perf_counter() - wall0,
        "warnings": json.dumps(warn_list),
    }
    return Result.from_states(built, ta, prescribed, states, diags, diag_defs, attrs, groups)


@functools.lru_cache(maxsize=32)
def build_cached(arm: Arm) -> BuiltArm:
    """:func:`flexarm.model.build`, cached per (frozen, hashable) arm description."""
    return build(arm)


def start_task(built: BuiltArm, config: Config) -> Task:
    """Compile the config's task against its initial state."""
    q0 = np.asarray(config.initial.q, dtype=float)
    qd0 = np.asarray(config.initial.qd, dtype=float)
    x0 = forward(built.model, q0)
    xd0 = jacobian(built.model, q0) @ qd0
    assert config.task is not None
    return compile_task(config.task, x0, xd0, q0)


def run_config(
    config: Config,
    progress: Progress | None = None,
    case_label: str = "",
    outputs: Sequence[str] = GROUPS,
) -> Result:
    """Build, compile and simulate everything a :class:`~flexarm.spec.Config` describes.

    Args:
        config: the validated description (:func:`flexarm.load`).
        progress: called with the completed fraction in [0, 1].
        case_label: a label for reports.
        outputs: derived output groups (:data:`flexarm.outputs.GROUPS`).

    Returns:
        The :class:`~flexarm.results.Result`.
    """
    if not isinstance(config, Config):
        raise InvalidConfig(
            f"flexarm.run needs a Config (from flexarm.load), got {type(config).__name__}; "
            "to simulate a built arm use flexarm.simulate", "config", type(config).__name__)
    if config.task is None:
        raise InvalidConfig("the config has no [task] table; a run needs one", "task", None)
    try:
        built = build_cached(config.arm)
    except TypeError:  # an unhashable arm description: build it afresh
        built = build(config.arm)
    strategy = None if isinstance(config.task, JointMotion) else make(
        config.strategy.name, config.strategy.params)
    task = start_task(built, config)
    return simulate(built, task, strategy, np.asarray(config.initial.q),
                    np.asarray(config.initial.qd), config.simulation, progress=progress,
                    case_label=case_label, config_text=config.text, outputs=outputs)


__all__ = ["build_cached", "check_reachable", "run_config", "simulate", "start_task"]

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
import threading
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from flexarm._aot import entry
from flexarm.exceptions import FlexarmWarning, InvalidConfig, SimulationError, UnreachableTask
from flexarm.kinematics import forward, jacobian
from flexarm.model import ArmModel, BuiltArm, build
from flexarm.outputs import GROUPS
from flexarm.schemes.base import Outcome, SchemeInfo, scheme_info
from flexarm.spec import Arm, Config, JointLimits, JointMotion, SimulationSpec, check_steps
from flexarm.strategies import Strategy, make
from flexarm.strategies.base import Diagnostic
from flexarm.tasks import (
    CompiledJointMotion,
    Task,
    TaskArrays,
    compile_task,
    first_unreachable,
    task_eval,
)

if TYPE_CHECKING:
    from flexarm.limits import LimitHit
    from flexarm.results import Result

FloatArray = NDArray[np.float64]
Progress = Callable[[float], None]

#: Rows per compiled call when a progress callback is given (about 100 updates a run).
_PROGRESS_CHUNKS = 100


def check_reachable(model: ArmModel, task: Task, times: FloatArray) -> None:
    """Raise UnreachableTask if the desired end-effector leaves the annulus the arm can reach."""
    if isinstance(task, CompiledJointMotion):
        return
    reach = float(np.sum(model.L))
    inner = max(0.0, 2.0 * float(np.max(model.L)) - reach)
    times = np.ascontiguousarray(times, dtype=float)
    k = entry(first_unreachable)(inner, reach, task.arrays, times)
    if k >= 0:
        t = float(times[k])
        x = task.at(t)[0]
        r = float(np.hypot(*x))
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
        return (
            f"joint {out.joint + 1} speed {math.degrees(out.speed):.6g} deg/s exceeds "
            f"qd_max = {math.degrees(qd_max):.6g} deg/s at t = {t1:.6g} s"
        )
    return out.message


@dataclass
class _Run:
    """One run set up for a loop: its inputs as arrays and the state arrays it fills."""

    built: BuiltArm
    task: Task
    ta: TaskArrays
    strategy: Strategy | None
    prescribed: bool
    scheme: SchemeInfo
    settings: SimulationSpec
    t_end: float
    n_steps: int
    code: int
    params: FloatArray
    q_prev0: FloatArray
    kp: float
    kd: float
    diag_defs: tuple[Diagnostic, ...]
    arrays: tuple[FloatArray, ...]  # time, Q, QD, QDD, D, DD, XDD, DIAG
    groups: tuple[str, ...]
    case_label: str
    config_text: str | Callable[[], str]  # a callable: the dump of a config built in code
    wall0: float
    limits: JointLimits

    @property
    def compiled(self) -> bool:
        """True if the run can go through a compiled loop (paper, rk4) or the adaptive one."""
        return self.prescribed or (self.strategy is not None and self.strategy.compiled)


def _setup(
    built: BuiltArm,
    task: Task,
    strategy: Strategy | None,
    q0: FloatArray,
    qd0: FloatArray,
    settings: SimulationSpec,
    phi0: FloatArray | None,
    phid0: FloatArray | None,
    outputs: Sequence[str],
    case_label: str,
    config_text: str | Callable[[], str],
    limits: JointLimits | None = None,
) -> _Run:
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
        raise InvalidConfig(
            f"simulation.scheme {settings.scheme!r} needs joint torques; use "
            "flexarm.forward_dynamics",
            "simulation.scheme",
            settings.scheme,
        )
    task = shaped_task(built, task, strategy, q0)
    dt = settings.dt
    t_end = settings.t_end if settings.t_end is not None else task.duration
    try:
        check_steps(t_end, dt)
    except InvalidConfig as error:
        raise InvalidConfig(f"simulation.{error}", "simulation.t_end", t_end) from None
    n_steps = int(round(t_end / dt))
    if n_steps < 1:
        raise InvalidConfig(
            f"simulation.t_end = {t_end} s is shorter than one step dt = {dt} s",
            "simulation.t_end",
            t_end,
        )
    time = dt * np.arange(n_steps + 1, dtype=float)
    check_reachable(model, task, time[:: max(1, n_steps // 200)])
    prescribed = isinstance(task, CompiledJointMotion)
    if not prescribed:
        _warn_singular_start(model, q0)
    if not prescribed:
        if strategy is None:
            raise SimulationError("an end-effector task needs a strategy")
        strategy.bind(nq, nf)
        bind_limits = getattr(strategy, "bind_limits", None)  # the qp strategy keeps to them
        if bind_limits is not None:
            bind_limits(limits or JointLimits())
    d0 = np.zeros(nf) if phi0 is None else np.asarray(phi0, dtype=float)
    dd0 = np.zeros(nf) if phid0 is None else np.asarray(phid0, dtype=float)
    if d0.shape != (nf,) or dd0.shape != (nf,):
        raise SimulationError(
            f"phi0 and phid0 must have {nf} entries (the arm's flexural "
            f"coordinates), got {d0.shape} and {dd0.shape}"
        )
    ta = task.arrays
    if prescribed:
        q0, qd0, _ = task_eval(ta, 0.0)
    diag_defs = () if prescribed or strategy is None else tuple(strategy.diagnostics)
    T = n_steps + 1
    Q, QD, QDD = (np.full((T, nq), np.nan) for _ in range(3))
    D, DD = (np.full((T, nf), np.nan) for _ in range(2))
    XDD = np.full((T, 2), np.nan)
    DIAG = np.full((T, len(diag_defs)), np.nan)
    Q[0], QD[0], D[0], DD[0] = q0, qd0, d0, dd0
    kp, kd = (float(g) for g in settings.feedback)
    code = -1
    params = np.zeros(0)
    if not prescribed and strategy is not None:
        code = -1 if strategy.kernel_code is None else int(strategy.kernel_code)
        params = strategy.packed_params(nq, nf, float(task.motion_end))
    return _Run(
        built,
        task,
        ta,
        strategy,
        prescribed,
        info,
        settings,
        float(t_end),
        n_steps,
        code,
        params,
        q0 - dt * qd0,
        kp,
        kd,
        diag_defs,
        (time, Q, QD, QDD, D, DD, XDD, DIAG),
        groups,
        case_label,
        config_text,
        wall0,
        limits if limits is not None else JointLimits(),
    )


def _execute(run: _Run, progress: Progress | None, model: ArmModel | None = None) -> Outcome:
    """Run the scheme's loop over the run's arrays (on ``model``, default the run's arm)."""
    if model is None:
        model = run.built.model
    st = run.settings
    T = run.n_steps + 1
    if run.scheme.name == "adaptive":
        from flexarm.schemes import adaptive

        if not run.compiled:
            name = run.strategy.name if run.strategy is not None else "?"
            raise InvalidConfig(
                f"strategy {name!r} has no compiled kernel; the adaptive scheme "
                "needs one (use paper or rk4)",
                "simulation.scheme",
                "adaptive",
            )
        out = adaptive.run(
            model,
            run.ta,
            run.prescribed,
            run.code,
            run.params,
            breakpoints(run.task, run.t_end),
            st.qd_max,
            run.kp,
            run.kd,
            st.rtol,
            st.atol,
            *run.arrays,
        )
    elif run.compiled:
        loop = entry(importlib.import_module(run.scheme.module).loop)
        chunk = T if progress is None else max(1, T // _PROGRESS_CHUNKS)
        n0 = 0
        while True:
            n1 = min(T, n0 + chunk)
            stop, rows, joint, speed = loop(
                model,
                run.ta,
                run.prescribed,
                run.code,
                run.params,
                st.dt,
                n0,
                n1,
                run.n_steps,
                st.qd_max,
                run.kp,
                run.kd,
                run.q_prev0,
                *run.arrays,
            )
            if progress is not None:
                progress(min(rows, T) / T)
            if stop != 0 or n1 >= T:
                out = Outcome(int(stop), int(rows), int(joint), float(speed))
                break
            n0 = n1
    else:
        from flexarm.schemes import driven

        assert run.strategy is not None
        out = driven.run(
            run.scheme.name,
            run.strategy,
            model,
            run.ta,
            st.dt,
            run.n_steps,
            st.qd_max,
            run.kp,
            run.kd,
            run.q_prev0,
            *run.arrays,
            motion_end=float(run.task.motion_end),
        )
    if progress is not None:
        progress(1.0)  # also when the run stopped early: it is over (the result says why)
    return out


def _result(run: _Run, out: Outcome) -> Result:
    """Wrap a finished run's states as a :class:`~flexarm.results.Result`."""
    from flexarm.results import Result

    time, Q, QD, QDD, D, DD, XDD, DIAG = run.arrays
    rows = out.rows
    T = run.n_steps + 1
    qd_max = run.settings.qd_max
    status = "completed" if out.stop == 0 else "diverged"
    reason = "" if out.stop == 0 else _reason(out, time, qd_max)
    stop_time = math.nan if out.stop == 0 else float(time[min(rows, T - 1)])
    hit = _limit_hit(run, rows)
    if hit is not None:
        rows = hit.row + 1
        status = "limit exceeded"
        reason = hit.message()
        stop_time = hit.time
    states = {
        "time": time[:rows],
        "q": Q[:rows],
        "qd": QD[:rows],
        "qdd": QDD[:rows],
        "phi": D[:rows],
        "phid": DD[:rows],
        "xdd_cmd": XDD[:rows],
    }
    diags = {dg.name: DIAG[:rows, k] for k, dg in enumerate(run.diag_defs)}
    strategy = run.strategy
    warn_list: list[str] = []
    eps2_ineffective = 0
    nq = run.built.model.n_q
    if strategy is not None and strategy.uses_eps2 and not run.prescribed and "rank_Q" in diags:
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
            warnings.warn(msg, FlexarmWarning, stacklevel=3)
    if status != "completed":
        msg = f"run stopped ({status}): {reason}"
        warn_list.append(msg)
        warnings.warn(msg, FlexarmWarning, stacklevel=3)
    attrs = {
        "strategy": "prescribed" if run.prescribed or strategy is None else strategy.name,
        "strategy_params": json.dumps(
            {} if run.prescribed or strategy is None else strategy.params()
        ),
        "scheme": run.scheme.name,
        "dt": run.settings.dt,
        "t_end": run.t_end,
        "motion_end": float(run.task.motion_end),
        "status": status,
        "stop_time": stop_time,
        "stop_reason": reason,
        "eps2_ineffective": eps2_ineffective,
        "n_joints": nq,
        "n_flex": run.built.model.n_f,
        "arm_name": run.built.spec.name,
        "case_label": run.case_label,
        "config_toml": run.config_text,
        "wall_time_s": _time.perf_counter() - run.wall0,
        "warnings": json.dumps(warn_list),
    }
    return Result.from_states(
        run.built, run.ta, run.prescribed, states, diags, run.diag_defs, attrs, run.groups
    )


#: A start with sigma_min(J) below this fraction of the arm's reach is reported [-].
SINGULAR_START = 1e-3


def singular_values_2xn(J: FloatArray) -> tuple[float, float]:
    """The two singular values of a 2 x n matrix, largest first, in closed form.

    The eigenvalues of the 2 x 2 ``J J^T = [[a, b], [b, c]]``: ``l_max = (a + c)/2 +
    hypot((a - c)/2, b)`` and ``l_min = (a c - b^2) / l_max`` (the product of the two, so no
    cancellation in ``l_min``'s own formula).  A tenth of the cost of ``np.linalg.svd`` on a
    matrix this small, which was a sixth of a batch run's setup.
    """
    a, b, c = float(J[0] @ J[0]), float(J[0] @ J[1]), float(J[1] @ J[1])
    lam_max = 0.5 * (a + c) + math.hypot(0.5 * (a - c), b)
    lam_min = (a * c - b * b) / lam_max if lam_max > 0 else 0.0
    return math.sqrt(lam_max), math.sqrt(max(lam_min, 0.0))


def _warn_singular_start(model: ArmModel, q0: FloatArray) -> None:
    """Warn (FlexarmWarning) if the start configuration is at or near a singularity of J."""
    s = singular_values_2xn(entry(jacobian)(model, np.asarray(q0, dtype=float)))
    reach = float(np.sum(model.L))
    if s[-1] < SINGULAR_START * reach:
        warnings.warn(
            f"initial.q_deg = {np.degrees(q0).round(4).tolist()} is at or near a singularity of "
            f"the task Jacobian: sigma_min(J) = {s[-1]:.3g} m/rad ({s[-1] / reach:.2g} of the "
            "reach): the end-effector cannot move along one direction there, and a task that asks "
            "for it drives the joints without bound",
            FlexarmWarning,
            stacklevel=4,
        )


def _limit_hit(run: _Run, rows: int) -> LimitHit | None:
    """The first sample of the run's valid rows that leaves the joint limits (or None)."""
    if not run.limits.any or rows == 0:
        return None
    from flexarm.limits import first_violation

    time, Q, QD, QDD, D, DD, _, _ = run.arrays
    tau = None
    if run.limits.tau is not None:
        from flexarm.outputs import _torques

        tau = np.zeros((rows, run.built.model.n_q))
        entry(_torques)(run.built.model, Q[:rows], QD[:rows], QDD[:rows], D[:rows], DD[:rows], tau)
    return first_violation(run.limits, time[:rows], Q[:rows], QD[:rows], QDD[:rows], tau)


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
    limits: JointLimits | None = None,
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
        limits: joint limits; a run that leaves them is cut at the first violating sample.

    Returns:
        The result; ``status`` is ``"diverged"`` or ``"limit exceeded"`` if the run stopped
        early (a FlexarmWarning says why).
    """
    run = _setup(
        built,
        task,
        strategy,
        q0,
        qd0,
        settings,
        phi0,
        phid0,
        outputs,
        case_label,
        config_text,
        limits,
    )
    return _result(run, _execute(run, progress))


@functools.lru_cache(maxsize=32)
def build_cached(arm: Arm) -> BuiltArm:
    """:func:`flexarm.model.build`, cached per (frozen, hashable) arm description."""
    return build(arm)


def shaped_task(built: BuiltArm, task: Task, strategy: Strategy | None, q0: FloatArray) -> Task:
    """The task a strategy runs: its shaper applied to an end-effector task.

    An input-shaping strategy (:mod:`flexarm.shaping`) runs the shaped command; any other
    strategy, and a joint motion, run the task unchanged.
    """
    shaper = getattr(strategy, "shaper_design", None)  # an input-shaping strategy
    if shaper is None or isinstance(task, CompiledJointMotion):
        return task
    from flexarm.shaping import shape

    return shape(task, *shaper(built, q0))


def start_task(built: BuiltArm, config: Config) -> Task:
    """Compile the config's task against its initial state."""
    q0 = np.asarray(config.initial.q, dtype=float)
    qd0 = np.asarray(config.initial.qd, dtype=float)
    x0 = entry(forward)(built.model, q0)
    xd0 = entry(jacobian)(built.model, q0) @ qd0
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
    run = _setup_config(config, outputs, case_label)
    return _result(run, _execute(run, progress))


def _setup_config(config: Config, outputs: Sequence[str], case_label: str) -> _Run:
    if not isinstance(config, Config):
        raise InvalidConfig(
            f"flexarm.run needs a Config (from flexarm.load), got {type(config).__name__}; "
            "to simulate a built arm use flexarm.simulate",
            "config",
            type(config).__name__,
        )
    if config.task is None:
        raise InvalidConfig("the config has no [task] table; a run needs one", "task", None)
    try:
        built = build_cached(config.arm)
    except TypeError:  # an unhashable arm description: build it afresh
        built = build(config.arm)
    strategy = (
        None
        if isinstance(config.task, JointMotion)
        else make(config.strategy.name, config.strategy.params)
    )
    task = start_task(built, config)
    phi0 = None
    if config.initial.deflection == "static":
        from flexarm.modal import static_deflection

        phi0 = static_deflection(built.model, np.asarray(config.initial.q, dtype=float))[0]
    return _setup(
        built,
        task,
        strategy,
        np.asarray(config.initial.q),
        np.asarray(config.initial.qd),
        config.simulation,
        phi0,
        None,
        outputs,
        case_label,
        config.text or functools.partial(_config_text, config),
        config.limits,
    )


def _config_text(config: Config) -> str:
    """The model-file text of a config built in code (stored in the result, as a file's is)."""
    from flexarm.config import dumps

    return dumps(config)


def _copy_model(model: ArmModel) -> ArmModel:
    """A copy of the arm's arrays (read-only like the original)."""
    fields = {}
    for name, value in model._asdict().items():
        if isinstance(value, np.ndarray):
            value = value.copy()
            value.setflags(write=False)
        fields[name] = value
    return ArmModel(**fields)


def run_batch(
    configs: Sequence[Config],
    outputs: Sequence[str] = GROUPS,
    threads: int | None = None,
    progress: Progress | None = None,
) -> list[Result]:
    """Run many configs, in parallel threads over the compiled loops.

    The compiled loops release the GIL (``nogil``), so ``threads`` runs step at the same time
    on as many cores, each in its own arrays, with no extra compilation: a batch reuses the
    cached single-run loop.  Runs that need the Python-driven loop (a Python strategy, the
    adaptive scheme) run in the same pool, one GIL at a time.  The results equal those of
    :func:`run_config` run by run, bit for bit.  With several threads the runs are set up
    (Python) in the calling thread while ``threads - 1`` workers step the ones set up before;
    then the calling thread steps the runs no worker has started, from the last one back.  So
    ``threads`` threads are busy at every moment, never more: 32 paper runs on two cores
    take 4-6 % less time than with two workers beside the setting-up caller.  With one,
    everything runs in the calling thread.

    Args:
        configs: the run descriptions.
        outputs: derived output groups of every Result.
        threads: threads that step the runs, the calling thread included (default: the
            number of cores).
        progress: called with the fraction of runs done.

    Returns:
        One Result per config, in order.
    """
    import os
    from concurrent.futures import ThreadPoolExecutor

    n = len(configs)
    if n == 0:
        return []
    workers = max(1, min(n, threads if threads is not None else (os.cpu_count() or 1)))
    local = threading.local()

    def work(run: _Run) -> Outcome:
        # each thread steps on its own copy of the arm's arrays: numba counts references to
        # an array atomically, and threads sharing one array would contend for its counter
        copies = getattr(local, "models", None)
        if copies is None:
            copies = local.models = {}
        key = id(run.built.model)
        if key not in copies:
            copies[key] = _copy_model(run.built.model)
        return _execute(run, None, copies[key])

    runs: list[_Run] = []
    if workers == 1:  # in this thread: a worker would wait for the GIL the setup holds
        runs = [_setup_config(c, outputs, "") for c in configs]
        outcomes: list[Outcome] = []
        for k, run in enumerate(runs):
            outcomes.append(_execute(run, None))
            if progress is not None:
                progress((k + 1) / n)
        return [_result(r, o) for r, o in zip(runs, outcomes, strict=True)]
    done: dict[int, Outcome] = {}
    with ThreadPoolExecutor(max_workers=workers - 1) as pool:
        futures = []
        for c in configs:
            # set up in this thread (its warnings and errors are the caller's, in order) while
            # the workers step the runs already submitted: the compiled loops release the GIL
            runs.append(_setup_config(c, outputs, ""))
            futures.append(pool.submit(work, runs[-1]))
        # then step here too: the runs not started yet, from the end (the workers go on from
        # the front); this thread's arrays are the arm's own
        for k in range(n - 1, -1, -1):
            if futures[k].cancel():
                done[k] = _execute(runs[k], None)
                if progress is not None:
                    progress(len(done) / n)
        for k, fut in enumerate(futures):
            if k not in done:
                done[k] = fut.result()
                if progress is not None:
                    progress(len(done) / n)
    return [_result(runs[k], done[k]) for k in range(n)]


__all__ = [
    "build_cached",
    "check_reachable",
    "run_batch",
    "run_config",
    "simulate",
    "start_task",
]

"""The narrow waist: ``prepare(config) -> Plan``, ``advance(plan, n0, n1)``, ``finish -> Result``.

Everything that runs the core (the CLI, the studies, sweeps, the optimiser and the Python API
``flexarm.run``) comes through these three functions:

1. :func:`prepare` builds the arm (cached per arm description: a sweep over task or strategy
   parameters builds it once), compiles the task to arrays, makes the strategy, packs its
   parameters and allocates the state buffers: a :class:`Plan`, the run as one typed value
   (its :class:`~flexarm.schemes.base.RunInputs` and :class:`~flexarm.schemes.base.States`);
2. :func:`advance` runs rows ``n0 .. n1 - 1`` through the scheme's loop (compiled with a
   compiled strategy, Python-driven with a Python one: :mod:`flexarm.schemes`);
3. :func:`finish` wraps the states in a :class:`~flexarm.results.Result`; the derived outputs
   (:mod:`flexarm.outputs`) are computed when they are first read, and only the groups asked
   for.

:func:`run_config` (``flexarm.run``), :func:`simulate` (a built arm and a compiled task) and
:func:`run_batch` (many runs on every core) are those three in a row.

This module is named ``runner`` so that neither it nor ``flexarm.simulate`` is shadowed by the
functions ``flexarm.run`` and ``flexarm.simulate``.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import threading
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm._aot import entry
from flexarm._types import FloatArray
from flexarm._version import __version__
from flexarm.config import dumps, file_text
from flexarm.exceptions import FlexarmWarning, InvalidConfig, SimulationError, UnreachableTask
from flexarm.kinematics import forward, jacobian
from flexarm.model import ArmModel, BuiltArm, build_cached
from flexarm.outputs import _jacobian, centreline_samples, derive, torques_at
from flexarm.results import GROUPS, Coords, Result
from flexarm.schemes import Scheme, scheme
from flexarm.schemes.base import Outcome, RunInputs, States
from flexarm.spec import Config, JointLimits, JointMotion, SimulationSpec, check_steps
from flexarm.step import Law
from flexarm.strategies import Strategy, make
from flexarm.strategies.base import Diagnostic
from flexarm.tasks.compiled import (
    CompiledJointMotion,
    Task,
    compile_task,
    first_unreachable,
    task_eval,
)

if TYPE_CHECKING:
    from flexarm.limits import LimitHit

Progress = Callable[[float], None]

#: Rows per compiled call when a progress callback is given (about 100 updates a run).
_PROGRESS_CHUNKS = 100
#: A Python strategy's run with limits that stop it is stepped in this many chunks, each
#: checked against the limits (0: in one call, checked at the end).
_LIMIT_CHUNKS = 100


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
    return stop_reason(out.stop, out.joint, out.speed, t1, qd_max) or out.message


def stop_reason(stop: int, joint: int, speed: float, t: float, qd_max: float) -> str:
    """Why :func:`flexarm.step.check_state` stopped a run at ``t`` [s] ("" for another code).

    ``stop`` 1: a non-finite state; 2: joint ``joint``'s speed ``speed`` [rad/s] beyond
    ``qd_max`` [rad/s].
    """
    if stop == 1:
        return f"non-finite state at t = {t:.6g} s"
    if stop == 2:
        return (
            f"joint {joint + 1} speed {math.degrees(speed):.6g} deg/s exceeds "
            f"qd_max = {math.degrees(qd_max):.6g} deg/s at t = {t:.6g} s"
        )
    return ""


@dataclass(frozen=True)
class Plan:
    """A prepared run: everything :func:`advance` and :func:`finish` need, as one value.

    The loops read :attr:`inputs` and fill :attr:`states` (two NamedTuples of arrays); the
    rest is what :func:`finish` puts into the Result.  A plan is filled once: to run it again
    (the optimiser's shooter), :meth:`copy` it.

    Attributes:
        built: the arm (:func:`flexarm.model.build`).
        task: the compiled task (:func:`flexarm.tasks.compiled.compile_task`), shaped for an
            input-shaping strategy.
        strategy: the strategy (None for a prescribed joint motion).
        scheme: the registered scheme (:mod:`flexarm.schemes`).
        settings: the simulation settings.
        inputs: the loops' inputs (:class:`~flexarm.schemes.base.RunInputs`).
        states: the state buffers (:class:`~flexarm.schemes.base.States`), row 0 filled.
        diagnostics: the strategy's per-step diagnostics (the columns of ``states.DIAG``).
        groups: the derived output groups the Result holds.
        limits: the joint limits checked after the run.
        t_end: the end time [s] (the settings', or the task's duration).
        case_label: a label for reports.
        config_text: the model file of the run (a callable: the dump of a config built in code,
            made when the Result's attributes are first read).
        started: :func:`time.perf_counter` when the plan was prepared [s].
    """

    built: BuiltArm
    task: Task
    strategy: Strategy | None
    scheme: Scheme
    settings: SimulationSpec
    inputs: RunInputs
    states: States
    diagnostics: tuple[Diagnostic, ...]
    groups: tuple[str, ...]
    limits: JointLimits
    t_end: float
    case_label: str = ""
    config_text: str | Callable[[], str] = ""
    started: float = 0.0

    @property
    def prescribed(self) -> bool:
        """True for a prescribed joint motion."""
        return self.inputs.law.prescribed

    @property
    def compiled(self) -> bool:
        """True if the run goes through the scheme's compiled ``loop`` (not ``python_loop``)."""
        return self.prescribed or (self.strategy is not None and self.strategy.compiled)

    @property
    def rows(self) -> int:
        """Rows of the state buffers, ``n_steps + 1``."""
        return self.inputs.n_steps + 1

    def on(self, model: ArmModel) -> Plan:
        """The same plan, its loops reading ``model`` (a copy of the arm's arrays)."""
        law = self.inputs.law._replace(model=model)
        return dataclasses.replace(self, inputs=self.inputs._replace(law=law))

    def copy(self, model: ArmModel | None = None) -> Plan:
        """A plan with its own arrays (the model's too unless ``model`` is given).

        Threads that step plans at the same time must not share arrays: numba counts
        references to an array atomically, and threads sharing one contend for its counter.
        """
        law = self.inputs.law
        law = law._replace(
            model=_copy_model(law.model) if model is None else model,
            task=type(law.task)(*(_copy(v) for v in law.task)),
            params=law.params.copy(),
        )
        inputs = self.inputs._replace(law=law, q_prev0=self.inputs.q_prev0.copy())
        states = States(*(a.copy() for a in self.states))
        return dataclasses.replace(self, inputs=inputs, states=states)


def result_bytes(built: BuiltArm, rows: int, groups: Sequence[str]) -> int:
    """About how many bytes a run's result takes: its states and the output groups asked for.

    Every variable of :data:`flexarm.results.SCHEMA` of a ``state`` group or of ``groups``,
    float64, ``rows`` samples (the strategy's few diagnostics are left out).
    """
    from flexarm.results import SCHEMA

    sizes = {
        "joint": built.n_q,
        "flex": built.n_f,
        "mode": built.n_f,
        "flink": len(built.flexible_links),
        "xy": 2,
        "point": centreline_samples(built)[1][-1] + 1,
    }
    per_row = 1  # time
    for var in SCHEMA.values():
        if var.group == "state" or var.group in groups:
            per_row += int(np.prod([sizes.get(d, 1) for d in var.dims]))
    return 8 * rows * per_row


def _available_memory() -> float:
    """Bytes of memory available to a new allocation (inf where the system does not say).

    Linux's ``MemAvailable`` (free memory plus the page cache it can drop), else the free
    physical pages.
    """
    import os

    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return 1024.0 * float(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_memory(
    built: BuiltArm, rows: int, groups: Sequence[str], t_end: float, dt: float
) -> None:
    """Refuse, before any allocation, a run whose result would not fit in the memory left.

    Raises:
        InvalidConfig: naming ``simulation.dt``, with the size and what is available.
    """
    need = result_bytes(built, rows, groups)
    have = _available_memory()
    if need > have:
        raise InvalidConfig(
            f"simulation.dt = {dt:g} s over t_end = {t_end:g} s gives {rows} samples, whose "
            f"result needs about {need / 2**30:.3g} GiB of memory, more than the "
            f"{have / 2**30:.3g} GiB available (a larger dt, a shorter t_end, or fewer output "
            "groups: outputs=() keeps the states only)",
            "simulation.dt",
            dt,
        )


def _copy(value: Any) -> Any:
    return value.copy() if isinstance(value, np.ndarray) else value


def prepare_run(
    built: BuiltArm,
    task: Task,
    strategy: Strategy | None,
    q0: FloatArray,
    qd0: FloatArray,
    settings: SimulationSpec,
    phi0: FloatArray | None = None,
    phid0: FloatArray | None = None,
    outputs: Sequence[str] = GROUPS,
    case_label: str = "",
    config_text: str | Callable[[], str] = "",
    limits: JointLimits | None = None,
) -> Plan:
    """A :class:`Plan` from a built arm, a compiled task and a strategy (see :func:`simulate`).

    Raises:
        InvalidConfig: an unknown output group or scheme, a scheme that cannot run this
            strategy, an end time of less than one step, or a strategy that does not fit the
            arm.
        UnreachableTask: the desired end-effector leaves the workspace.
        SimulationError: initial states of the wrong size.
    """
    started = _time.perf_counter()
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
    info = scheme(settings.scheme)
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
    check_memory(built, n_steps + 1, groups, t_end, dt)
    time = dt * np.arange(n_steps + 1, dtype=float)
    check_reachable(model, task, time[:: max(1, n_steps // 200)])
    prescribed = isinstance(task, CompiledJointMotion)
    if not prescribed:
        _warn_singular_start(model, q0)
        if strategy is None:
            raise SimulationError("an end-effector task needs a strategy")
        strategy.bind(nq, nf)
        bind_limits = getattr(strategy, "bind_limits", None)  # the qp strategy keeps to them
        if bind_limits is not None:
            bind_limits(limits or JointLimits())
        if not strategy.compiled and info.python_loop is None:
            raise InvalidConfig(
                f"strategy {strategy.name!r} has no compiled kernel; the {info.name} scheme "
                "runs compiled strategies only (use paper or rk4)",
                "simulation.scheme",
                info.name,
            )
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
    inputs = RunInputs(
        Law(model, ta, prescribed, code, params, kp, kd),
        dt,
        n_steps,
        settings.qd_max,
        q0 - dt * qd0,
        settings.rtol,
        settings.atol,
        np.asarray(breakpoints(task, float(t_end)), dtype=float),
        float(task.motion_end),
    )
    return Plan(
        built,
        task,
        strategy,
        info,
        settings,
        inputs,
        States(time, Q, QD, QDD, D, DD, XDD, DIAG),
        diag_defs,
        groups,
        limits if limits is not None else JointLimits(),
        float(t_end),
        case_label,
        config_text,
        started,
    )


def advance(
    plan: Plan,
    n0: int = 0,
    n1: int | None = None,
    progress: Progress | None = None,
    until_limit: bool = False,
) -> Outcome:
    """Run rows ``n0 .. n1 - 1`` of a plan (default: all, from row 0) through its scheme.

    Row ``n0`` must be filled (row 0 is, by :func:`prepare`).  With ``progress``, a chunked
    scheme runs in about 100 calls and reports the completed fraction after each.  With
    ``until_limit``, a Python strategy's run whose limits stop it (``limits.on_exceed =
    "stop"``) is stepped in chunks (1 % of the rows each) checked against the limits, and
    ends, with fewer rows, within a chunk of where a joint left them: :func:`finish` then
    gives the same result as after all rows, without the steps it would cut off.

    Returns:
        The :class:`~flexarm.schemes.base.Outcome`: how the rows ended, how many are valid.
    """
    T = plan.rows
    n1 = T if n1 is None else min(int(n1), T)
    info = plan.scheme
    if plan.compiled:
        loop = entry(info.loop)
    else:
        assert plan.strategy is not None
        strategy = plan.strategy
        py_loop = info.python_loop

        def loop(inputs: RunInputs, states: States, a: int, b: int) -> Outcome:
            return py_loop(strategy, inputs, states, a, b)  # type: ignore[no-any-return]

    # a Python strategy's run that stops at a joint limit stops when it leaves one, not at t_end
    # (its steps cost about a millisecond): the rows are checked as they come, chunk by chunk
    watch = (
        until_limit
        and not plan.compiled
        and info.chunks
        and plan.limits.any
        and plan.limits.on_exceed == "stop"
        and _LIMIT_CHUNKS > 0
    )
    chunk = n1 - n0
    if info.chunks and (progress is not None or watch):
        chunk = max(1, T // (_LIMIT_CHUNKS if watch else _PROGRESS_CHUNKS))
    start = checked = n0
    while True:
        stop_ = min(n1, start + chunk)
        got = loop(plan.inputs, plan.states, start, stop_)
        out = (
            got
            if isinstance(got, Outcome)
            else Outcome(int(got[0]), int(got[1]), int(got[2]), float(got[3]))
        )
        if progress is not None:
            progress(min(out.rows, T) / T)
        if out.stop != 0 or stop_ >= n1 or not info.chunks:
            break
        if watch:
            # every row before the last valid one is complete (the last one's acceleration may
            # not be evaluated yet); the first hit among them is the one finish() finds
            if _limit_hit(plan, out.rows - 1, checked)[0] is not None:
                break
            checked = max(checked, out.rows - 1)
        start = stop_
    if progress is not None:
        progress(1.0)  # also when the run stopped early: it is over (the result says why)
    return out


def finish(plan: Plan, out: Outcome) -> Result:
    """Wrap a plan's states after :func:`advance` as a :class:`~flexarm.results.Result`."""
    time, Q, QD, QDD, D, DD, XDD, DIAG = plan.states
    rows = out.rows
    T = plan.rows
    qd_max = plan.settings.qd_max
    status = "completed" if out.stop == 0 else "diverged"
    reason = "" if out.stop == 0 else _reason(out, time, qd_max)
    stop_time = math.nan if out.stop == 0 else float(time[min(rows, T - 1)])
    hit, tau = _limit_hit(plan, rows)
    exceeded = "" if hit is None else hit.message() + _relaxed_note(plan, hit.row)
    if hit is not None and plan.limits.on_exceed == "stop":
        rows = hit.row + 1
        status = "limit exceeded"
        reason = exceeded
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
    diags = {dg.name: DIAG[:rows, k] for k, dg in enumerate(plan.diagnostics)}
    strategy = plan.strategy
    warn_list: list[str] = []
    eps2_ineffective = 0
    nq = plan.built.model.n_q
    if strategy is not None and strategy.uses_eps2 and not plan.prescribed and "rank_Q" in diags:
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
    if exceeded and status != "limit exceeded":  # limits.on_exceed = "warn": it ran on
        msg = f"the run left a joint limit (limits.on_exceed = 'warn': it ran on): {exceeded}"
        warn_list.append(msg)
        warnings.warn(msg, FlexarmWarning, stacklevel=3)
    if status != "completed":
        msg = f"run stopped ({status}): {reason}"
        warn_list.append(msg)
        warnings.warn(msg, FlexarmWarning, stacklevel=3)
    else:
        msg = large_deflection(plan.built, states["phi"])
        if msg:
            warn_list.append(msg)
            warnings.warn(msg, FlexarmWarning, stacklevel=3)
    attrs = {
        "strategy": "prescribed" if plan.prescribed or strategy is None else strategy.name,
        "strategy_params": json.dumps(
            {} if plan.prescribed or strategy is None else strategy.params()
        ),
        "scheme": plan.scheme.name,
        "dt": plan.settings.dt,
        "t_end": plan.t_end,
        "motion_end": float(plan.task.motion_end),
        "status": status,
        "stop_time": stop_time,
        "stop_reason": reason,
        "limit_exceeded": exceeded,
        "eps2_ineffective": eps2_ineffective,
        "n_joints": nq,
        "n_flex": plan.built.model.n_f,
        "arm_name": plan.built.spec.name,
        "case_label": plan.case_label,
        "config_toml": plan.config_text,
        "wall_time_s": _time.perf_counter() - plan.started,
        "warnings": json.dumps(warn_list),
        "flexarm_version": __version__,
    }
    built = plan.built
    coords = Coords(
        built.flex_labels,
        tuple(i + 1 for i in built.flexible_links),
        tuple(centreline_samples(built)[1]),
    )
    derive_: Callable[..., dict[str, FloatArray]] = functools.partial(
        derive, built, plan.inputs.law.task, plan.prescribed, states
    )
    if tau is not None and tau.shape[0] >= rows:  # the limit check's torques: computed once
        derive_ = functools.partial(_derive_with, derive_, {"tau": tau[:rows]})
    return Result.from_states(
        states, diags, plan.diagnostics, attrs, coords, derive_, plan.groups, built
    )


#: The small-deflection model's range: a link's tip deflection up to this fraction of its
#: length (docs/method.md, "The small-deflection range").
SMALL_DEFLECTION = 0.10


def large_deflection(built: BuiltArm, D: FloatArray) -> str:
    """A warning if a link's tip deflects beyond :data:`SMALL_DEFLECTION` of its length, else "".

    The assumed modes with the axial foreshortening to second order (method.md, section 1)
    hold for small deflections: against Exudyn's exact beam to 1 % at 7.3 % of the length
    (docs/method.md, "The small-deflection range"); beyond the threshold the figures are
    qualitative.
    """
    m = built.model
    worst = (0.0, -1, 0.0)
    for i in built.flexible_links:
        n, o = int(m.nmodes[i]), int(m.off[i])
        if n == 0 or D.shape[0] == 0:
            continue
        w = np.abs(D[:, o : o + n] @ m.phiL[i, :n])
        peak = float(np.max(w[np.isfinite(w)], initial=0.0))
        if peak / float(m.L[i]) > worst[0]:
            worst = (peak / float(m.L[i]), i, peak)
    frac, i, peak = worst
    if frac <= SMALL_DEFLECTION:
        return ""
    name = built.spec.links[i].name or f"link {i + 1}"
    return (
        f"{name}'s tip deflects up to {1e3 * peak:.4g} mm, {100 * frac:.3g} % of its length: "
        f"beyond the small-deflection model's range ({100 * SMALL_DEFLECTION:g} %), the results "
        "are qualitative there (a stiffer link, or a slower task)"
    )


#: A start with sigma_min(J) below this fraction of the arm's reach is reported [-].
SINGULAR_START = 1e-3


def _warn_singular_start(model: ArmModel, q0: FloatArray) -> None:
    """Warn (FlexarmWarning) if the start configuration is at or near a singularity of J."""
    # sigma_min as the dataset computes it (the jacobian group's kernel, one row), through its
    # compiled entry: a kernel called here from Python outside the module compiled ahead of
    # time would load numba's compiler (about a second)
    smin, smax, manip = np.zeros(1), np.zeros(1), np.zeros(1)
    entry(_jacobian)(model, np.asarray(q0, dtype=float)[None, :], smin, smax, manip)
    s = float(smin[0])
    reach = float(np.sum(model.L))
    if s < SINGULAR_START * reach:
        warnings.warn(
            f"initial.q_deg = {np.degrees(q0).round(4).tolist()} is at or near a singularity of "
            f"the task Jacobian: sigma_min(J) = {s:.3g} m/rad ({s / reach:.2g} of the "
            "reach): the end-effector cannot move along one direction there, and a task that asks "
            "for it drives the joints without bound",
            FlexarmWarning,
            stacklevel=4,
        )


def _relaxed_note(plan: Plan, row: int) -> str:
    """Why a strategy that keeps to the limits left one: its QP relaxed them (the task needs it).

    A strategy that reports ``qp_infeasible`` relaxes a limit only where no motion of the
    self-motion keeps to every one: the end-effector task itself needs more than the limits.
    """
    names = [dg.name for dg in plan.diagnostics]
    if "qp_infeasible" not in names:
        return ""
    flags = plan.states.DIAG[: row + 1, names.index("qp_infeasible")]
    relaxed = np.flatnonzero(flags > 0.5)
    if relaxed.size == 0:
        return ""
    t0 = float(plan.states.time[relaxed[0]])
    return (
        f"; the QP could not keep to the limits from t = {t0:.6g} s ({relaxed.size} steps "
        "relaxed): the end-effector task itself needs more than the limits allow (a slower "
        "task, or wider limits)"
    )


def _limit_hit(plan: Plan, rows: int, first: int = 0) -> tuple[LimitHit | None, FloatArray | None]:
    """The first sample of the run's valid rows that leaves the joint limits (or None).

    Also the torques of eq. (10) it computed to check them (None: no torque limit).  With
    ``first``, rows ``first .. rows - 1`` alone (the hit's row then counts from ``first``).
    """
    if not plan.limits.any or rows <= first:
        return None, None
    from flexarm.limits import first_violation

    time, Q, QD, QDD, D, DD, _, _ = (x[first:rows] for x in plan.states)
    tau = None
    if plan.limits.tau is not None:
        tau = torques_at(plan.built.model, Q, QD, QDD, D, DD)
    hit = first_violation(plan.limits, time, Q, QD, QDD, tau)
    return hit, tau


def _derive_with(
    derive_: Callable[..., dict[str, FloatArray]],
    known: dict[str, FloatArray],
    groups: tuple[str, ...] = GROUPS,
) -> dict[str, FloatArray]:
    """``derive_`` with the torques group taken from ``known`` (the limit check's)."""
    if "torques" not in groups:
        return derive_(groups)
    out = derive_(tuple(g for g in groups if g != "torques"))
    out.update(known)
    return out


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
        task: compiled task (:func:`flexarm.tasks.compiled.compile_task`); a joint-motion task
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
    plan = prepare_run(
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
    return finish(plan, advance(plan, progress=progress, until_limit=True))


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
    from flexarm._cache import take_notice

    notice = take_notice()  # the first run of a process that runs the kernels uncompiled
    if notice is not None:
        warnings.warn(notice, FlexarmWarning, stacklevel=2)
    plan = prepare(config, outputs, case_label)
    return finish(plan, advance(plan, progress=progress, until_limit=True))


def prepare(config: Config, outputs: Sequence[str] = GROUPS, case_label: str = "") -> Plan:
    """The :class:`Plan` of everything a :class:`~flexarm.spec.Config` describes.

    Args:
        config: the validated description (:func:`flexarm.load`).
        outputs: derived output groups the Result holds (:data:`flexarm.outputs.GROUPS`).
        case_label: a label for reports.

    Raises:
        InvalidConfig: not a Config, no task, or what :func:`prepare_run` raises.
    """
    if not isinstance(config, Config):
        raise InvalidConfig(
            f"flexarm.run needs a Config (from flexarm.load), got {type(config).__name__}; "
            "to simulate a built arm use flexarm.simulate",
            "config",
            type(config).__name__,
        )
    if config.task is None:
        raise InvalidConfig("the config has no [task] table; a run needs one", "task", None)
    built = build_cached(config.arm)
    strategy = (
        None
        if isinstance(config.task, JointMotion)
        else make(config.strategy.name, config.strategy.params)
    )
    check_resolution(built, config)
    task = start_task(built, config)
    phi0 = None
    if config.initial.deflection == "static":
        from flexarm.modal import static_deflection

        phi0 = static_deflection(built.model, np.asarray(config.initial.q, dtype=float))[0]
    return prepare_run(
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
        file_text(config) or functools.partial(_config_text, config),
        config.limits,
    )


#: The time step's rule (docs/method.md, "The time step"): at least this many steps per period
#: of the highest retained mode (the fixed-step schemes), and per motion.
STEPS_PER_PERIOD = 4
STEPS_PER_TASK = 100


def _round_down(x: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``x``."""
    e = math.floor(math.log10(x))
    return max(m * 10.0**e for m in (1, 2, 5) if m * 10.0**e <= x * (1 + 1e-12))


def check_resolution(built: BuiltArm, config: Config) -> None:
    """Warn (or, with ``simulation.strict``, refuse) a dt that does not resolve the model.

    The rule: a fixed-step scheme takes at least :data:`STEPS_PER_PERIOD` steps per period of
    the highest retained mode (its clamped-link frequency, as ``flexarm modes`` lists it), and
    every scheme at least :data:`STEPS_PER_TASK` samples over the task.  The message names a dt
    that resolves both (20 steps per period).
    """
    sim = config.simulation
    dt = sim.dt
    reasons = []
    freqs = [float(f) for ms in built.modesets if ms is not None for f in ms.frequency_hz]
    good = math.inf
    if freqs and sim.scheme != "adaptive":
        f_max = max(freqs)
        good = 1.0 / (20.0 * f_max)
        if dt * f_max > 1.0 / STEPS_PER_PERIOD:
            reasons.append(
                f"it takes {1.0 / (dt * f_max):.2g} steps per period of the highest retained mode "
                f"({f_max:.4g} Hz; at least {STEPS_PER_PERIOD} are needed)"
            )
    duration = float(getattr(config.task, "duration", math.inf))
    if math.isfinite(duration) and duration > 0:
        good = min(good, duration / (2 * STEPS_PER_TASK))
        if dt > duration / STEPS_PER_TASK:
            reasons.append(
                f"it samples the {duration:.4g} s task {duration / dt:.3g} times (at least "
                f"{STEPS_PER_TASK})"
            )
    if not reasons:
        return
    text = (
        f"simulation.dt = {dt:g} s does not resolve the model: {'; '.join(reasons)}; "
        f"use dt <= {_round_down(good):g} s"
    )
    if sim.strict:
        raise InvalidConfig(text + " (simulation.strict = true)", "simulation.dt", dt)
    warnings.warn(text + " (simulation.strict = true makes this an error)", FlexarmWarning, 3)


def _config_text(config: Config) -> str:
    """The model-file text of a config built in code, or changed since it was loaded."""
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

    def work(plan: Plan) -> Outcome:
        # each thread steps on its own copy of the arm's arrays: numba counts references to
        # an array atomically, and threads sharing one array would contend for its counter
        copies = getattr(local, "models", None)
        if copies is None:
            copies = local.models = {}
        key = id(plan.built.model)
        if key not in copies:
            copies[key] = _copy_model(plan.built.model)
        return advance(plan.on(copies[key]))

    plans: list[Plan] = []
    if workers == 1:  # in this thread: a worker would wait for the GIL the setup holds
        plans = [prepare(c, outputs) for c in configs]
        outcomes: list[Outcome] = []
        for k, plan in enumerate(plans):
            outcomes.append(advance(plan))
            if progress is not None:
                progress((k + 1) / n)
        return [finish(p, o) for p, o in zip(plans, outcomes, strict=True)]
    done: dict[int, Outcome] = {}
    with ThreadPoolExecutor(max_workers=workers - 1) as pool:
        futures = []
        for c in configs:
            # set up in this thread (its warnings and errors are the caller's, in order) while
            # the workers step the runs already submitted: the compiled loops release the GIL
            plans.append(prepare(c, outputs))
            futures.append(pool.submit(work, plans[-1]))
        # then step here too: the runs not started yet, from the end (the workers go on from
        # the front); this thread's arrays are the arm's own
        for k in range(n - 1, -1, -1):
            if futures[k].cancel():
                done[k] = advance(plans[k])
                if progress is not None:
                    progress(len(done) / n)
        for k, fut in enumerate(futures):
            if k not in done:
                done[k] = fut.result()
                if progress is not None:
                    progress(len(done) / n)
    return [finish(plans[k], done[k]) for k in range(n)]


__all__ = [
    "Plan",
    "advance",
    "build_cached",
    "check_reachable",
    "finish",
    "prepare",
    "prepare_run",
    "run_batch",
    "run_config",
    "simulate",
    "start_task",
]

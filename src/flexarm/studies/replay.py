"""Plant replay: does the plan really happen?  A run's torques of eq. (10) on the full plant.

A resolved run computes the joint motion q(t) from the end-effector task and the modal
deflections delta(t) from the coupled assumed-modes dynamics; its joint torques are those of
eq. (10), ``tau = D q'' + U delta'' - tau_R``, evaluated afterwards at the stored states
(:func:`flexarm.step.torques`).  :func:`replay` applies them to the full coupled forward
dynamics (4), ``M_s psi'' + h + C_s psi' + K_s psi = [tau; 0] + g``, from the run's own
initial state (q, q', delta, delta' at t = 0), and reports how far the plant drifts from the
plan: the actual (deformed) end-effector and the joint angles, over time.

* **Open loop** (``closed_loop=False``): ``tau(t) = tau_plan(t)``.  This is a check of
  eq. (10) against the forward dynamics: at every sample, eq. (10) and eq. (4) are exact
  inverses of each other, so the drift is the run's discretisation error (and the torque
  interpolation's) carried forward by the plant.  It must shrink as the run's step dt is
  refined, at the scheme's order.  A free joint under open-loop torque is a double
  integrator (neutrally stable), so any error grows with time: the drift is reported, not
  hidden.
* **Closed loop** (``closed_loop=True``): a joint-level computed-torque + PD servo,

      tau = tau_plan(t) + D(q, delta) [Kp (q_plan - q) + Kd (q'_plan - q')],
      Kp = omega_n^2,  Kd = 2 zeta omega_n,  omega_n = 2 pi f_n,

  with D the joint block M_qq of the system mass matrix at the plant's current state.  On a
  rigid arm near the plan the joint error then obeys ``e'' + 2 zeta omega_n e' +
  omega_n^2 e = 0`` (the inertia is cancelled, so f_n and zeta are the loop's natural
  frequency and damping ratio, whatever the arm).  The feedback is collocated (joint
  torque on joint angle), which keeps a flexible arm stable for any positive gains.
  Defaults (:class:`Gains`): f_n = 20 Hz, zeta = 1.  20 Hz is about five times the paper
  arm's first bending frequency (4.13 Hz clamped), so the servo holds the joints close to
  the plan's motion (the plan computes delta(t) as the response to that motion), and far
  above the task's bandwidth (segments of 1.5 s); critical damping gives no overshoot.

* **Torque limits** (``limits``): the commanded torque (plan, plus feedback in closed loop)
  is saturated at ``|tau_j| <= tau_max_j``, by default the model file's
  ``limits.tau_Nm``; the result says at which samples, for how long, and from when.

**Torque interpolation.**  The run's torques are samples every dt; the integrator needs
tau(t) between them.  By default (``interpolation="cubic"``) a not-a-knot cubic spline is
fitted *piecewise between the task's breakpoints* (where the commanded acceleration, and so
tau, jumps: the ends of acceleration segments, waypoint nodes, the end of a joint motion,
shifted by an input shaper's delays), so it never rings across a jump.  Within a piece it is
C2 and fourth-order accurate: its error stays far below the run's own (the paper scheme is
first order), and DOP853 sees a smooth right-hand side (piecewise-linear torques kink at every
sample, which forces small steps and caps the observed order of an RK4 run at 2; docs/
validation.md measures both); ``"linear"`` is there to check that.  A
sample at a breakpoint belongs to the piece that starts there (the runs record the
acceleration of the step that starts at the sample).

**A controller's trajectory** (``reference``, :class:`Reference`): the torques and, in closed
loop, the joint references are taken from given samples instead of the run's own, for
instance a trajectory exported at a controller's rate (:mod:`flexarm.studies.trajectory`,
``flexarm replay --trajectory``), interpolated the same way; the drift is still measured from
the run.

**A run that stopped early** (diverged, or a joint limit exceeded) is replayed up to its
last stored sample; the result says so (:attr:`ReplayResult.plan_status`) and a
FlexarmWarning is issued.  A replay whose own joint speed exceeds the run's ``qd_max``
stops there with status ``"diverged"``.

Integration: scipy's ``solve_ivp`` (rtol 1e-10, atol 1e-12 by default) over the compiled
dynamics kernel (:func:`flexarm.dynamics.dynamics_into`), piecewise between the breakpoints,
sampled at the run's sample times: DOP853 in open loop; LSODA in closed loop, where the rate
term on a light flexible link is a stiff pole (docs/validation.md, "Plant replay").  The rest
of a right-hand side (the command's interpolant, the servo, the torque bounds and the solve of
eq. (4)) is one compiled kernel too, :func:`plant_rhs_into`.

The drift shrinks with the run's dt at its scheme's order (1 for the paper scheme, about 4.7
for RK4); docs/validation.md, "Plant replay", gives the measured figures and the commands
that give them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np

from flexarm._aot import entry
from flexarm._jit import njit
from flexarm._linalg import cho_solve_into, cholesky_into
from flexarm._types import BoolArray, FloatArray
from flexarm.exceptions import FlexarmWarning, InvalidConfig, SimulationError
from flexarm.spec import Config, JointMotion

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr
    from matplotlib.figure import Figure

    from flexarm.model import BuiltArm
    from flexarm.results import Result

Progress = Callable[[float], None]
Limits = Literal["model"] | float | Sequence[float] | None

#: The interpolations of the run's torque samples.
INTERPOLATIONS: tuple[str, ...] = ("cubic", "linear")

#: Relative distance [in units of the sample step] within which a breakpoint is a sample.
_SNAP = 1e-6

#: scipy integrators a replay may use; default DOP853 open loop, LSODA closed loop.
METHODS: tuple[str, ...] = ("DOP853", "LSODA", "Radau", "BDF", "RK45")


@dataclass(frozen=True)
class Gains:
    """The closed-loop joint servo, as a natural frequency and a damping ratio.

    The servo is ``tau = tau_plan + D (Kp e + Kd e')`` with ``e = q_plan - q``; the gains
    follow from ``Kp = omega_n^2`` and ``Kd = 2 zeta omega_n``, ``omega_n = 2 pi f_n``.

    Attributes:
        frequency_hz: natural frequency f_n of the joint error dynamics [Hz], > 0.
        damping_ratio: damping ratio zeta of the joint error dynamics [-], >= 0.
    """

    frequency_hz: float = 20.0
    damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        for name, low, strict in (("frequency_hz", 0.0, True), ("damping_ratio", 0.0, False)):
            v = getattr(self, name)
            ok = isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            ok = ok and (v > low if strict else v >= low)
            if not ok:
                rel = "> 0" if strict else ">= 0"
                unit = " [Hz]" if name == "frequency_hz" else ""
                raise InvalidConfig(
                    f"replay gains: {name} must be a finite number {rel}{unit}, got {v!r}",
                    f"gains.{name}",
                    v,
                )

    @property
    def omega(self) -> float:
        """Natural angular frequency omega_n = 2 pi f_n [rad/s]."""
        return 2.0 * math.pi * float(self.frequency_hz)

    @property
    def kp(self) -> float:
        """Position gain Kp = omega_n^2 [1/s^2] (times D: N m/rad)."""
        return self.omega**2

    @property
    def kd(self) -> float:
        """Rate gain Kd = 2 zeta omega_n [1/s] (times D: N m s/rad)."""
        return 2.0 * float(self.damping_ratio) * self.omega


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """A replayed run: the plan, the plant's response, and how far they differ.

    Arrays are sampled at the run's sample times (up to where the replay or the run
    stopped); SI units throughout.

    Attributes:
        name: the run's display name (its case label or strategy).
        closed_loop: True for the computed-torque + PD servo, False for open loop.
        gains: the servo (None in open loop).
        tau_max: the torque bounds applied, (n_R,) [N m] (None: unlimited).
        interpolation: how the torque samples were interpolated (``cubic``, ``linear``).
        method: the scipy integrator (``DOP853``, ``LSODA`` ...).
        status: ``"completed"``, or ``"diverged"`` if the replay stopped early.
        message: why the replay stopped (empty if it completed).
        plan_status: the run's own status (a stopped run is replayed up to its stop).
        plan_dt: the run's step [s].
        scheme: the run's scheme.
        strategy: the run's strategy.
        time: sample times, (T,) [s].
        q_plan, q: planned and replayed joint angles, (T, n_R) [rad].
        qd_plan, qd: planned and replayed joint rates, (T, n_R) [rad/s].
        phi_plan, phi: planned and replayed flexural coordinates, (T, n_F) [m].
        x_plan, x: planned and replayed actual (deformed) end-effector, (T, 2) for a planar
            arm, (T, 3) for a spatial one [m].
        tau_plan: the run's torques of eq. (10), (T, n_R) [N m].
        tau: the torque commanded to the plant at the samples (saturated), (T, n_R) [N m].
        saturated: where the command was cut at a bound, (T, n_R).
    """

    name: str
    closed_loop: bool
    gains: Gains | None
    tau_max: tuple[float, ...] | None
    interpolation: str
    method: str
    status: str
    message: str
    plan_status: str
    plan_dt: float
    scheme: str
    strategy: str
    time: FloatArray = field(repr=False)
    q_plan: FloatArray = field(repr=False)
    q: FloatArray = field(repr=False)
    qd_plan: FloatArray = field(repr=False)
    qd: FloatArray = field(repr=False)
    phi_plan: FloatArray = field(repr=False)
    phi: FloatArray = field(repr=False)
    x_plan: FloatArray = field(repr=False)
    x: FloatArray = field(repr=False)
    tau_plan: FloatArray = field(repr=False)
    tau: FloatArray = field(repr=False)
    saturated: BoolArray = field(repr=False)

    # -- errors -------------------------------------------------------------------------------
    @property
    def loop(self) -> str:
        """``"closed loop"`` or ``"open loop"``."""
        return "closed loop" if self.closed_loop else "open loop"

    @property
    def ee_error(self) -> FloatArray:
        """Distance of the replayed actual end-effector from the planned one, (T,) [m]."""
        return np.asarray(np.linalg.norm(self.x - self.x_plan, axis=1), dtype=float)

    @property
    def joint_error(self) -> FloatArray:
        """Replayed minus planned joint angles, (T, n_R) [rad]."""
        return self.q - self.q_plan

    @property
    def deflection_error(self) -> FloatArray:
        """Replayed minus planned flexural coordinates, (T, n_F) [m]."""
        return self.phi - self.phi_plan

    def metrics(self) -> dict[str, Any]:
        """The replay's numbers (SI, names carry the unit).

        Returns:
            ``max_ee_error_m`` / ``final_ee_error_m`` (actual end-effector), the time of the
            maximum, ``max_joint_error_rad`` / ``final_joint_error_rad`` (largest joint),
            ``max_deflection_error_m`` (largest flexural coordinate), torque saturation
            (``saturated_samples``, ``saturated_fraction``, ``saturated_time_s`` (samples
            times dt), ``first_saturation_s``, per joint ``saturated_fraction_joints``),
            ``replayed_s`` (the time covered) and the statuses.
        """
        e = self.ee_error
        je = np.abs(self.joint_error)
        de = np.abs(self.deflection_error)
        sat = self.saturated
        T = self.time.shape[0]
        any_sat = sat.any(axis=1) if sat.size else np.zeros(T, dtype=bool)
        first = float(self.time[np.argmax(any_sat)]) if any_sat.any() else math.nan
        k = int(np.argmax(e)) if T else 0
        return {
            "loop": "closed" if self.closed_loop else "open",
            "status": self.status,
            "plan_status": self.plan_status,
            "replayed_s": float(self.time[-1] - self.time[0]) if T else 0.0,
            "max_ee_error_m": float(e.max()) if T else math.nan,
            "max_ee_error_time_s": float(self.time[k]) if T else math.nan,
            "final_ee_error_m": float(e[-1]) if T else math.nan,
            "max_joint_error_rad": float(je.max()) if je.size else math.nan,
            "final_joint_error_rad": float(je[-1].max()) if je.size else math.nan,
            "max_deflection_error_m": float(de.max()) if de.size else 0.0,
            "saturated_samples": int(any_sat.sum()),
            "saturated_fraction": float(any_sat.mean()) if T else 0.0,
            "saturated_time_s": float(any_sat.sum() * self.plan_dt),
            "first_saturation_s": first,
            "saturated_fraction_joints": [float(x) for x in sat.mean(axis=0)] if T else [],
        }

    # -- tables and files ---------------------------------------------------------------------
    def to_dataset(self) -> xr.Dataset:
        """The replayed series as an :class:`xarray.Dataset` (units in ``attrs``)."""
        import json

        import xarray as xr

        from flexarm.metrics import summary_to_json

        nq = self.q.shape[1]
        nf = self.phi.shape[1]
        axes = "xyz"[: self.x.shape[1]]
        TJ, TF, TX = ("time", "joint"), ("time", "flex"), ("time", axes)
        spec: dict[str, tuple[tuple[str, ...], Any, str, str]] = {
            "q_plan": (TJ, self.q_plan, "rad", "planned joint angle"),
            "q": (TJ, self.q, "rad", "replayed joint angle"),
            "qd_plan": (TJ, self.qd_plan, "rad/s", "planned joint rate"),
            "qd": (TJ, self.qd, "rad/s", "replayed joint rate"),
            "phi_plan": (TF, self.phi_plan, "m", "planned flexural coordinate"),
            "phi": (TF, self.phi, "m", "replayed flexural coordinate"),
            "x_plan": (TX, self.x_plan, "m", "planned actual end-effector"),
            "x": (TX, self.x, "m", "replayed actual end-effector"),
            "ee_error": (("time",), self.ee_error, "m", "end-effector deviation from the plan"),
            "tau_plan": (TJ, self.tau_plan, "N m", "planned joint torque, eq. (10)"),
            "tau": (TJ, self.tau, "N m", "commanded joint torque (saturated)"),
            "saturated": (TJ, self.saturated.astype(np.int8), "1", "torque at its bound"),
        }
        data = {k: (d, v, {"units": u, "long_name": ln}) for k, (d, v, u, ln) in spec.items()}
        m = self.metrics()
        attrs: dict[str, Any] = {
            "name": self.name,
            "loop": m["loop"],
            "interpolation": self.interpolation,
            "method": self.method,
            "status": self.status,
            "message": self.message,
            "plan_status": self.plan_status,
            "plan_dt": self.plan_dt,
            "scheme": self.scheme,
            "strategy": self.strategy,
            "frequency_hz": self.gains.frequency_hz if self.gains else math.nan,
            "damping_ratio": self.gains.damping_ratio if self.gains else math.nan,
            "tau_max_Nm": json.dumps(list(self.tau_max) if self.tau_max else None),
            "metrics": summary_to_json(m, indent=0).strip(),
        }
        coords = {
            "time": ("time", self.time, {"units": "s", "long_name": "time"}),
            "joint": ("joint", np.arange(1, nq + 1)),
            "flex": ("flex", np.arange(1, nf + 1)),
            axes: (axes, np.array(list(axes))),
        }
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def to_dataframe(self) -> pd.DataFrame:
        """One row per sample, unit-suffixed columns (``t_s``, ``q1_rad``, ``x_m`` ...)."""
        import pandas as pd

        cols: dict[str, Any] = {"t_s": self.time}
        nq = self.q.shape[1]
        for name, arr, unit in (
            ("q{j}_plan", self.q_plan, "rad"),
            ("q{j}", self.q, "rad"),
            ("tau{j}_plan", self.tau_plan, "Nm"),
            ("tau{j}", self.tau, "Nm"),
        ):
            for j in range(nq):
                cols[f"{name.format(j=j + 1)}_{unit}"] = arr[:, j]
        for c, xy in enumerate("xyz"[: self.x.shape[1]]):
            cols[f"{xy}_plan_m"] = self.x_plan[:, c]
            cols[f"{xy}_m"] = self.x[:, c]
        cols["ee_error_m"] = self.ee_error
        for j in range(nq):
            cols[f"saturated{j + 1}"] = self.saturated[:, j].astype(int)
        return pd.DataFrame(cols)

    def save(self, out_dir: str | Path, stem: str) -> dict[str, Path]:
        """Write ``<stem>.nc`` and ``<stem>.csv`` into ``out_dir`` (created), atomically."""
        from flexarm._io import atomic_path

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"nc": out / f"{stem}.nc", "csv": out / f"{stem}.csv"}
        with atomic_path(paths["nc"]) as tmp_nc, atomic_path(paths["csv"]) as tmp_csv:
            self.to_dataset().to_netcdf(tmp_nc, engine="scipy")
            self.to_dataframe().to_csv(tmp_csv, index=False)
        return paths


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------
def config_of(result: Result, config: Config | None) -> Config:
    """The run's model file: ``config`` (checked), else the one the result stores."""
    if config is not None:
        if not isinstance(config, Config):
            raise InvalidConfig(
                f"replay: config must be a Config (flexarm.load), got {type(config).__name__}",
                "config",
                type(config).__name__,
            )
        return config
    from flexarm.config import loads

    text = str(result.attrs.get("config_toml", "") or "")
    if not text:
        raise InvalidConfig(
            "replay: the result stores no model file (attribute config_toml); pass config=",
            "config_toml",
            None,
        )
    return loads(text, source=f"<{result.name}: config_toml>")


def tau_bounds(limits: Limits, config: Config | None, nq: int) -> FloatArray | None:
    """The torque bounds a replay saturates at, (n_R,) [N m], or None (see :func:`replay`).

    ``"model"`` reads ``config``'s ``limits.tau_Nm`` (a spatial run has no model file: None).
    """
    if isinstance(limits, str):
        if limits != "model":
            raise InvalidConfig(
                f"replay: limits must be 'model', None or torque bounds [N m], got {limits!r}",
                "limits",
                limits,
            )
        if config is None or config.limits.tau is None:
            return None
        return np.asarray(config.limits.vectors(nq)["tau"], dtype=float)
    if limits is None:
        return None
    try:
        v = np.asarray(limits, dtype=float)
    except (TypeError, ValueError):
        raise InvalidConfig(
            f"replay: torque bounds must be numbers [N m], got {limits!r}", "limits", limits
        ) from None
    v = np.broadcast_to(v, (nq,)).copy() if v.ndim == 0 else v
    if v.shape != (nq,) or not np.all(v > 0) or np.any(np.isnan(v)):
        raise InvalidConfig(
            f"replay: torque bounds must be one number > 0 per joint ({nq}) [N m], got "
            f"{np.asarray(limits).tolist()!r}",
            "limits",
            limits,
        )
    return v


def finite_states(result: Result, names: Sequence[str], rows: int) -> dict[str, FloatArray]:
    """The result's variables ``names`` over its first ``rows`` samples, checked finite."""
    out = {}
    for name in names:
        try:
            v = np.asarray(result[name][:rows], dtype=float)
        except KeyError:
            raise SimulationError(f"replay: the result has no variable {name!r}") from None
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero((~np.isfinite(v.reshape(rows, -1))).any(axis=1))[0])
            raise SimulationError(
                f"replay: the result's {name!r} is not finite at t = {float(result.time[bad]):.6g}"
                f" s (row {bad}); replay needs the stored states q, qd, phi, phid and qdd or tau"
            )
        out[name] = v
    return out


class Reference(NamedTuple):
    """What a controller is given to follow: samples of the torques and the joint motion."""

    time: FloatArray  #: (P,) [s], increasing
    tau: FloatArray  #: (P, n_R) [N m], the feed-forward torques
    q: FloatArray  #: (P, n_R) [rad]
    qd: FloatArray  #: (P, n_R) [rad/s]


def reference_series(
    reference: Reference, nq: int, t0: float, t1: float, closed_loop: bool
) -> tuple[FloatArray, FloatArray]:
    """Check a reference against the run (joints, span, finite) and stack its series."""
    time = np.asarray(reference.time, dtype=float)
    arrays = [np.asarray(a, dtype=float) for a in (reference.tau, reference.q, reference.qd)]
    P = time.shape[0] if time.ndim == 1 else 0
    for name, a in zip(("tau", "q", "qd"), arrays, strict=True):
        if a.shape != (P, nq):
            raise InvalidConfig(
                f"replay: the reference's {name} has shape {a.shape}, expected ({P}, {nq}) "
                f"(one row per sample, one column per joint of the arm)",
                f"reference.{name}",
                a.shape,
            )
    if P < 2 or not np.all(np.diff(time) > 0):
        raise InvalidConfig(
            "replay: the reference needs at least two samples at increasing times",
            "reference.time",
            P,
        )
    if not all(np.all(np.isfinite(a)) for a in (time, *arrays)):
        raise InvalidConfig("replay: the reference holds a non-finite value", "reference", None)
    step = float(np.max(np.diff(time)))
    tol = 1e-9 * max(1.0, abs(t1))
    if time[0] > t0 + tol or time[-1] < t1 - step - tol:
        raise InvalidConfig(
            f"replay: the reference spans {time[0]:.6g} to {time[-1]:.6g} s, the run "
            f"{t0:.6g} to {t1:.6g} s",
            "reference.time",
            (float(time[0]), float(time[-1])),
        )
    series = np.hstack(arrays) if closed_loop else arrays[0]
    return time, series


def plan_torques(result: Result, model: Any, states: dict[str, FloatArray]) -> FloatArray:
    """The run's joint torques of eq. (10), (T, n_R) [N m]: stored, or computed from its states.

    ``states`` holds the run's finite ``q, qd, phi, phid`` rows (:func:`finite_states`).
    """
    rows = states["q"].shape[0]
    tau = np.asarray(result["tau"][:rows], dtype=float)
    if np.all(np.isfinite(tau)):
        return tau
    from flexarm.outputs import torques_at  # the torques group was not computed: eq. (10) now

    qdd = finite_states(result, ("qdd",), rows)["qdd"]
    tau = torques_at(model, states["q"], states["qd"], qdd, states["phi"], states["phid"])
    if not np.all(np.isfinite(tau)):
        raise SimulationError("the torques of eq. (10) are not finite at the run's states")
    return tau


def task_of(built: BuiltArm, config: Config) -> Any:
    """The run's compiled task as the runner builds it (an input shaper applied)."""
    from flexarm.runner import shaped_task, start_task
    from flexarm.strategies import make

    task = start_task(built, config)
    if isinstance(config.task, JointMotion):
        return task
    strategy = make(config.strategy.name, config.strategy.params)
    return shaped_task(built, task, strategy, np.asarray(config.initial.q, dtype=float))


def task_edges(
    built: BuiltArm, config: Config, t0: float, t1: float, time: FloatArray, who: str,
    stacklevel: int = 2,
) -> list[float]:  # fmt: skip
    """The edges of the pieces a run's samples are interpolated in (:class:`Piecewise`).

    ``[t0, breakpoints of the task in (t0, t1)..., t1]``, or ``[t0, t1]`` with a warning from
    ``who`` when the model file's task cannot be rebuilt.
    """
    try:
        inner = breaks(task_of(built, config), t0, t1, time)
    except Exception as error:  # noqa: BLE001 - a task the model file cannot rebuild
        warnings.warn(
            f"{who}: the task's breakpoints are unknown ({error}); the samples are interpolated "
            "as one piece",
            FlexarmWarning,
            stacklevel=stacklevel + 1,
        )
        inner = []
    return [t0, *inner, t1]


def breaks(task: Any, t0: float, t1: float, time: FloatArray) -> list[float]:
    """Breakpoints of the task in (t0, t1), shifted by a shaper's delays, snapped to samples."""
    from flexarm.runner import breakpoints

    base = breakpoints(task, t1 + 1.0)  # its end point t1 + 1 falls outside (t0, t1)
    delays = tuple(getattr(task, "shaper_delays", (0.0,))) or (0.0,)
    dt = float(np.min(np.diff(time))) if time.size > 1 else 1.0
    pts = set()
    for b in base:
        for d in delays:
            t = float(b) + float(d)
            if t0 < t < t1:
                k = int(np.argmin(np.abs(time - t)))
                pts.add(float(time[k]) if abs(time[k] - t) < _SNAP * dt else t)
    return sorted(p for p in pts if t0 < p < t1)


class _Poly:
    """A piecewise polynomial of one piece, evaluated cheaply (it runs at every RHS call).

    ``x`` holds the piece's sample times, ``c`` the coefficients, highest power first,
    shape (degree + 1, intervals, columns) (scipy's :class:`~scipy.interpolate.PPoly`
    layout); outside ``[x[0], x[-1]]`` the end polynomials are extended.
    """

    def __init__(self, x: FloatArray, c: FloatArray) -> None:
        self.x = np.array(x, dtype=np.float64)  # contiguous: plant_rhs_into reads it
        c = np.asarray(c, dtype=float)
        # cubic: pad lower degrees with zero leading coefficients (one evaluation path)
        full = np.zeros((4, *c.shape[1:]))
        full[4 - c.shape[0] :] = c
        self.c = np.ascontiguousarray(np.moveaxis(full, 1, 0))  # (intervals, 4, columns)
        self.last = self.c.shape[0] - 1

    def many(self, t: FloatArray) -> FloatArray:
        """The values at the times ``t`` (1-D), one row each.

        :func:`plant_rhs_into` reads one time the same way.
        """
        x = self.x
        i = np.clip(np.searchsorted(x, t, side="right") - 1, 0, self.last)
        s = (t - x[i])[:, None]
        c = self.c[i]
        return ((c[:, 0] * s + c[:, 1]) * s + c[:, 2]) * s + c[:, 3]


class Piecewise:
    """Interpolants of sampled series, piecewise between breakpoints (right-continuous).

    A sample at a breakpoint belongs to the piece that starts there; the piece before it is
    extended up to the breakpoint by its last polynomial.
    """

    def __init__(self, time: FloatArray, values: FloatArray, edges: list[float], kind: str):
        from scipy.interpolate import CubicSpline

        self.parts: list[_Poly] = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            last = b == edges[-1]
            sel = (time >= a) & ((time <= b) if last else (time < b))
            t, v = time[sel], values[sel]
            if t.size == 0:  # a piece shorter than a sample step: hold the nearest sample
                k = int(np.argmin(np.abs(time - a)))
                self.parts.append(_Poly(np.array([a, b]), values[k][None, None, :]))
            elif t.size == 1:
                self.parts.append(_Poly(np.array([a, b]), v[None, :, :]))
            elif kind == "linear" or t.size == 2:
                slope = np.diff(v, axis=0) / np.diff(t)[:, None]
                self.parts.append(_Poly(t, np.stack((slope, v[:-1]))))
            else:
                cs = CubicSpline(t, v, axis=0, bc_type="not-a-knot")
                self.parts.append(_Poly(cs.x, cs.c))

    def piece(self, k: int) -> _Poly:
        """The interpolant of piece ``k`` (between ``edges[k]`` and ``edges[k + 1]``)."""
        return self.parts[k]


def options(
    interpolation: str, rtol: float, atol: float, method: str | None, closed_loop: bool,
    gains: Gains | None,
) -> tuple[str, Gains]:  # fmt: skip
    """Check a replay's options (:func:`replay`); the integrator and the servo to use."""
    if interpolation not in INTERPOLATIONS:
        raise InvalidConfig(
            f"replay: interpolation {interpolation!r} unknown; valid: {', '.join(INTERPOLATIONS)}",
            "interpolation",
            interpolation,
        )
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not (isinstance(tol, int | float) and math.isfinite(tol) and tol > 0):
            raise InvalidConfig(f"replay: {name} must be a number > 0, got {tol!r}", name, tol)
    if method is None:
        method = "LSODA" if closed_loop else "DOP853"
    elif method not in METHODS:
        raise InvalidConfig(
            f"replay: method {method!r} unknown; valid: {', '.join(METHODS)}", "method", method
        )
    if gains is None:
        gains = Gains()
    elif not isinstance(gains, Gains):
        raise InvalidConfig(
            f"replay: gains must be a flexarm.studies.replay.Gains, got {type(gains).__name__}",
            "gains",
            gains,
        )
    return method, gains


@njit(inline="always")
def _cubic(c: FloatArray, i: int, j: int, s: float) -> float:
    """Column ``j`` of interval ``i``'s cubic, ``s`` past its start (Horner, as in ``_Poly``)."""
    return ((c[i, 0, j] * s + c[i, 1, j]) * s + c[i, 2, j]) * s + c[i, 3, j]


@njit
def plant_rhs_into(
    t: float, y: FloatArray, x: FloatArray, c: FloatArray, nq: int, closed_loop: bool,
    kp: float, kd: float, lo: FloatArray, hi: FloatArray, KC: FloatArray, M: FloatArray,
    h: FloatArray, g: FloatArray, Lc: FloatArray, e: FloatArray, tau: FloatArray,
    out: FloatArray,
) -> bool:  # fmt: skip
    """The plant's state derivative under the command, given ``M, h, g`` of eq. (4) at ``y``.

    ``y = [q; delta; q'; delta']`` (2n,).  The command: the interpolant of one piece (``x``
    its sample times, ``c`` its coefficients (intervals, 4, columns), highest power first, as
    :class:`_Poly` holds them; the end polynomials extended) read at ``t``: the torques
    (columns ``0 .. n_R``), and in closed loop the joint references after them, which add the
    servo ``M_RR (kp (q_ref - q) + kd (q'_ref - q'))``; then cut to ``[lo, hi]`` (none when
    ``lo`` is empty).  Into ``tau`` (the commanded torque, (n_R,)) and ``out = [psi';
    psi'']``, ``psi''`` solving ``M psi'' = g - h + [tau; -(K delta + C delta')]``
    (``KC @ y`` the flexural stiffness and damping terms) by Cholesky (``Lc``, ``e`` scratch).

    Returns:
        False where ``M`` is not positive definite (``out`` is then not written).
    """
    n = M.shape[0]
    i = np.searchsorted(x, t, side="right") - 1
    i = min(max(i, 0), c.shape[0] - 1)
    s = t - x[i]
    for j in range(nq):
        tau[j] = _cubic(c, i, j, s)
    if closed_loop:
        for j in range(nq):
            ref, refd = _cubic(c, i, nq + j, s), _cubic(c, i, 2 * nq + j, s)
            e[j] = kp * (ref - y[j]) + kd * (refd - y[n + j])
        for j in range(nq):
            acc = 0.0
            for k in range(nq):
                acc += M[j, k] * e[k]
            tau[j] = tau[j] + acc
    if lo.shape[0] > 0:
        for j in range(nq):
            v = tau[j]
            if v < lo[j]:
                v = lo[j]
            if v > hi[j]:
                v = hi[j]
            tau[j] = v
    cholesky_into(M, Lc)
    for j in range(n):
        if not Lc[j, j] > 0.0:
            return False
    rhs = out[n:]
    for j in range(n):
        rhs[j] = g[j] - h[j]
    for j in range(nq):
        rhs[j] += tau[j]
    for r in range(n - nq):
        acc = 0.0
        for k in range(2 * n):
            acc += KC[r, k] * y[k]
        rhs[nq + r] -= acc
    cho_solve_into(Lc, rhs, rhs)
    for j in range(n):
        out[j] = y[n + j]
    return True


class Plant(NamedTuple):
    """The full coupled plant (4) a replay integrates, whatever model the arm has."""

    n_q: int  #: joints
    n_f: int  #: flexural coordinates
    #: ``dynamics(psi, psid, M, h, g)`` fills ``M, h, g`` of eq. (4) at a state
    dynamics: Callable[[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray], None]
    tip: Callable[[FloatArray], FloatArray]  #: the actual end-effector at ``psi``
    K: FloatArray  #: flexural stiffness, (n_F, n_F)
    C: FloatArray  #: flexural damping, (n_F, n_F)
    qd_max: float  #: the joint speed at which the replay stops [rad/s]
    dt: float  #: the run's step [s]: the first step of each piece


def integrate(
    plant: Plant, time: FloatArray, y0: FloatArray, interp: Piecewise, edges: list[float],
    closed_loop: bool, gains: Gains, tau_max: FloatArray | None, rtol: float, atol: float,
    method: str, progress: Progress | None,
) -> tuple[str, str, FloatArray, FloatArray, FloatArray, BoolArray]:  # fmt: skip
    """Integrate ``M psi'' + h + C delta' + K delta = [tau; 0] + g`` under the command.

    The command is the interpolated reference (``interp``: the torques, and in closed loop
    the joint references after them), plus the servo in closed loop, saturated at
    ``tau_max``; :func:`replay` gives the rules.  The state starts at ``y0 =
    [q; delta; q'; delta']`` at ``time[0]`` and is sampled at ``time``.

    Returns:
        ``(status, message, Y, x, tau, saturated)``: the states (T, 2n) up to where the replay
        stopped, the actual end-effector (T, d), the commanded torque and where it was cut.
    """
    import scipy.integrate

    nq, nf = plant.n_q, plant.n_f
    n = nq + nf
    rows = time.shape[0]
    t0, t1 = float(time[0]), float(time[-1])
    kp, kd = gains.kp, gains.kd
    KC = np.zeros((nf, 2 * n))  # K delta + C delta' = KC @ [q; delta; q'; delta']
    KC[:, nq:n] = plant.K
    KC[:, n + nq :] = plant.C
    M = np.zeros((n, n))
    h = np.zeros(n)
    g = np.zeros(n)
    dynamics = plant.dynamics
    qd_max = float(plant.qd_max)
    current: list[_Poly] = [interp.piece(0)]
    if tau_max is None:
        lo = hi = np.zeros(0)
    else:
        hi = np.ascontiguousarray(tau_max, dtype=np.float64)
        lo = -hi
    Lc = np.zeros((n, n))
    e = np.zeros(nq)
    tau = np.zeros(nq)
    kernel = entry(plant_rhs_into)
    shown = [0.0]
    span = max(t1 - t0, 1e-300)

    def rhs(t: float, y: FloatArray) -> FloatArray:
        y = np.ascontiguousarray(y, dtype=float)
        # the sum is finite when every entry is (the full check only where it is not)
        if not math.isfinite(y.sum()) and not np.isfinite(y).all():
            # a trial step the integrator will reject (its error is not finite): not a
            # singular mass matrix
            return np.full(2 * n, np.nan)
        dynamics(y[:n], y[n:], M, h, g)
        if progress is not None and t - shown[0] > 0.01 * span:
            shown[0] = t
            progress(min(1.0, (t - t0) / span))
        out = np.empty(2 * n)
        p = current[0]
        if not kernel(float(t), y, p.x, p.c, nq, closed_loop, kp, kd, lo, hi, KC, M, h, g,
                      Lc, e, tau, out):  # fmt: skip
            raise np.linalg.LinAlgError("mass matrix not positive definite")
        return out

    def too_fast(t: float, y: FloatArray) -> float:
        return qd_max - float(np.max(np.abs(y[n : n + nq])))

    too_fast.terminal = True  # type: ignore[attr-defined]

    # each piece starts with a step of the run's own dt (at most): scipy's guess from the
    # state's derivatives overshot the stiff flexural modes at a piece's start
    first = float(plant.dt)
    Y = np.full((rows, 2 * n), np.nan)
    Y[0] = y0
    status, message = "completed", ""
    filled = 1
    y = Y[0].copy()
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        current[0] = interp.piece(k)
        sel = np.flatnonzero((time > a) & (time <= b))  # the state is continuous at b
        at_b = bool(sel.size) and float(time[sel[-1]]) == b
        t_eval = time[sel] if at_b else np.concatenate((time[sel], [b]))
        try:
            sol = scipy.integrate.solve_ivp(
                rhs, (a, b), y, method=method, t_eval=t_eval, rtol=rtol, atol=atol,
                events=too_fast, first_step=min(first, b - a),
            )  # fmt: skip
        except np.linalg.LinAlgError:  # a finite state whose mass matrix is not definite
            status = "diverged"
            message = (
                f"the mass matrix is not positive definite after t = {float(time[filled - 1]):.6g}"
                " s (the replayed state left the model's range)"
            )
            break
        got = np.asarray(sol.y.T, dtype=float)
        finite = np.all(np.isfinite(got), axis=1)
        good = got.shape[0] if finite.all() else int(np.argmin(finite))
        m = min(sel.size, good)
        Y[sel[:m]] = got[:m]
        if m:
            filled = int(sel[m - 1]) + 1
        if sol.status == 1:
            te = float(sol.t_events[0][0]) if len(sol.t_events[0]) else float(sol.t[-1])
            status = "diverged"
            message = (
                f"a joint speed exceeds qd_max = {math.degrees(qd_max):.6g} deg/s at t = {te:.6g} s"
            )
            break
        if sol.status != 0 or got.shape[0] < t_eval.size or not finite.all():
            t_fail = float(sol.t[-1]) if sol.t.size else a
            status = "diverged"
            message = f"the integration failed at t = {t_fail:.6g} s: {sol.message}"
            break
        y = got[-1].copy()
    if progress is not None:
        progress(1.0)
    T = filled
    Yv = Y[:T]
    x = np.array([plant.tip(np.ascontiguousarray(Yv[r, :n])) for r in range(T)])
    tau_cmd = np.zeros((T, nq))
    sat = np.zeros((T, nq), dtype=bool)
    for r in range(T):
        k = max(0, int(np.searchsorted(edges, time[r], side="right")) - 1)
        current[0] = interp.piece(min(k, len(edges) - 2))
        yr = np.ascontiguousarray(Yv[r])
        dynamics(yr[:n], yr[n:], M, h, g)
        p = current[0]
        kernel(float(time[r]), yr, p.x, p.c, nq, closed_loop, kp, kd, lo, hi, KC, M, h, g, Lc,
               e, tau, np.empty(2 * n))  # fmt: skip
        tau_cmd[r] = tau
        if tau_max is not None:
            sat[r] = np.abs(tau_cmd[r]) >= tau_max * (1 - 1e-12)
    return status, message, Yv, x, tau_cmd, sat


# --------------------------------------------------------------------------------------------
# the replay
# --------------------------------------------------------------------------------------------
def replay(
    result: Result,
    config: Config | None = None,
    closed_loop: bool = False,
    gains: Gains | None = None,
    limits: Limits = "model",
    interpolation: str = "cubic",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str | None = None,
    progress: Progress | None = None,
    reference: Reference | None = None,
) -> ReplayResult:
    """Apply a run's joint torques of eq. (10) to the full coupled plant (4) and compare.

    Open loop, ``tau(t) = tau_plan(t)`` (interpolated, see the module docstring); closed
    loop, ``tau = tau_plan(t) + D(q, delta) [Kp (q_plan - q) + Kd (q'_plan - q')]``; either
    saturated at the torque bounds.  The plant starts from the run's first sample
    (q, q', delta, delta').

    Args:
        result: a run (:func:`flexarm.run`, or :meth:`flexarm.Result.load`) of an
            end-effector task or a prescribed joint motion.  Its torques ``tau`` are used if
            stored, else computed from the states by eq. (10).
        config: the run's model file (default: the one stored in the result).  Another
            one with the same joints and modes is a plant the plan was not made for (a model
            mismatch: an unmodelled payload, other damping), the realistic test of a plan.
        closed_loop: add the computed-torque + PD joint servo.
        gains: the servo (default :class:`Gains`: 20 Hz, damping ratio 1); ignored in open
            loop.
        limits: torque bounds |tau_j| <= tau_max_j: ``"model"`` (the model file's
            ``limits.tau_Nm``, none if it has none), None (unlimited), or one bound or one
            per joint [N m].
        interpolation: ``"cubic"`` (piecewise not-a-knot spline) or ``"linear"``.
        rtol: the integrator's relative tolerance.
        atol: the integrator's absolute tolerance (on rad, m, rad/s and m/s alike).
        method: the scipy integrator (:data:`METHODS`); default DOP853 in open loop and
            LSODA in closed loop, where the servo makes the plant stiff.
        progress: called with the replayed fraction in [0, 1].
        reference: what the controller is given, if not the run's own samples: the times
            [s], torques [N m], joint angles [rad] and speeds [rad/s] of a trajectory exported
            from the run (:class:`Reference`, e.g.
            :meth:`flexarm.studies.trajectory.JointTrajectory.reference`), interpolated the
            same way.  It must span the run's time.

    Returns:
        The :class:`ReplayResult` (its :meth:`~ReplayResult.metrics` hold the drift).

    Raises:
        InvalidConfig: bad gains, limits, interpolation or tolerances, or a config that does
            not match the result.
        SimulationError: the result lacks the states (or torques) a replay needs.
    """
    from flexarm.dynamics import dynamics_into, workspace
    from flexarm.kinematics import tip_position
    from flexarm.model import build_cached
    from flexarm.results import Result as _Result

    if not isinstance(result, _Result):
        raise InvalidConfig(
            f"replay needs a flexarm Result, got {type(result).__name__}",
            "result",
            type(result).__name__,
        )
    method, gains = options(interpolation, rtol, atol, method, closed_loop, gains)
    cfg = config_of(result, config)
    built = build_cached(cfg.arm)
    model = built.model
    nq, nf = model.n_q, model.n_f
    n_joint, n_flex = (result.labels(d).shape[0] for d in ("joint", "flex"))
    if n_joint != nq or n_flex != nf:
        raise InvalidConfig(
            f"replay: the model file's arm has {nq} joints and {nf} flexural coordinates, the "
            f"result {n_joint} and {n_flex}",
            "config",
            None,
        )
    time = np.asarray(result.time, dtype=float)
    rows = time.shape[0]
    if rows < 2:
        raise SimulationError(
            f"replay: the result has {rows} sample(s); a replay needs at least two"
        )
    states = finite_states(result, ("q", "qd", "phi", "phid"), rows)
    tau_all = plan_torques(result, model, states)
    plan_status = result.status
    if result.stopped:
        warnings.warn(
            f"replay: the run stopped early ({plan_status} at t = "
            f"{float(result.attrs.get('stop_time', time[-1])):.6g} s); replaying its "
            f"{time[-1] - time[0]:.6g} s up to the last stored sample",
            FlexarmWarning,
            stacklevel=2,
        )
    tau_max = tau_bounds(limits, cfg, nq)
    q_plan, qd_plan = states["q"], states["qd"]
    phi_plan, phid_plan = states["phi"], states["phid"]
    t0, t1 = float(time[0]), float(time[-1])
    if reference is None:
        ref_time = time
        ref_series = np.hstack((tau_all, q_plan, qd_plan)) if closed_loop else tau_all
    else:
        ref_time, ref_series = reference_series(reference, nq, t0, t1, closed_loop)
    edges = task_edges(built, cfg, t0, t1, ref_time, "replay", stacklevel=3)
    ws = workspace(model)

    def dynamics(psi: FloatArray, psid: FloatArray, M: FloatArray, h: FloatArray,
                 g: FloatArray) -> None:  # fmt: skip
        dynamics_into(model, psi, psid, M, h, g, ws)

    plant = Plant(nq, nf, dynamics, lambda psi: tip_position(model, psi),
                  np.asarray(model.K, dtype=float), np.asarray(model.C, dtype=float),
                  float(cfg.simulation.qd_max), float(cfg.simulation.dt))  # fmt: skip
    return replay_plant(
        plant, time, (q_plan, qd_plan, phi_plan, phid_plan, tau_all),
        lambda T: _plan_tip(result, model, q_plan, phi_plan, T, tip_position),
        (ref_time, ref_series), edges, closed_loop, gains, tau_max, interpolation, rtol, atol,
        method, progress, name=result.name, plan_status=plan_status,
        plan_dt=float(result.attrs.get("dt", np.diff(time).mean())),
        scheme=str(result.attrs.get("scheme", "")),
        strategy=str(result.attrs.get("strategy", "")),
    )  # fmt: skip


def replay_plant(
    plant: Plant,
    time: FloatArray,
    plan: tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray],
    plan_tip: FloatArray | Callable[[int], FloatArray],
    command: tuple[FloatArray, FloatArray],
    edges: list[float],
    closed_loop: bool, gains: Gains, tau_max: FloatArray | None, interpolation: str,
    rtol: float, atol: float, method: str, progress: Progress | None,
    *,
    name: str,
    plan_status: str,
    plan_dt: float,
    scheme: str,
    strategy: str,
) -> ReplayResult:  # fmt: skip
    """A replay's integration and its result, planar or spatial: one home for both replays.

    The ``plant`` starts from the first state of the ``plan`` (the run's ``q, q', delta,
    delta'`` and torques) and is driven through :func:`integrate` (with its options) by the
    ``command``, the ``(times, series)`` that :class:`Piecewise` interpolates between the
    ``edges``; :func:`replay_result` compares the replay with the plan and labels it (``name``
    to ``strategy``).  ``plan_tip`` is the planned actual end-effector, or a callable giving
    its first ``T`` rows for a replay of ``T`` samples (called after the integration).
    """
    q_plan, qd_plan, phi_plan, phid_plan, tau_plan = plan
    y0 = np.concatenate((q_plan[0], phi_plan[0], qd_plan[0], phid_plan[0]))
    out = integrate(
        plant, time, y0, Piecewise(*command, edges, interpolation), edges,
        closed_loop, gains, tau_max, rtol, atol, method, progress,
    )  # fmt: skip
    x_plan = plan_tip(out[2].shape[0]) if callable(plan_tip) else plan_tip
    return replay_result(
        out,
        (q_plan, qd_plan, phi_plan, x_plan, tau_plan),
        name=name,
        closed_loop=closed_loop,
        gains=gains,
        tau_max=tau_max,
        interpolation=interpolation,
        method=method,
        plan_status=plan_status,
        plan_dt=plan_dt,
        scheme=scheme,
        strategy=strategy,
        time=time,
    )


def replay_result(
    out: tuple[str, str, FloatArray, FloatArray, FloatArray, BoolArray],
    plan: tuple[FloatArray, ...],
    *,
    name: str,
    closed_loop: bool,
    gains: Gains,
    tau_max: FloatArray | None,
    interpolation: str,
    method: str,
    plan_status: str,
    plan_dt: float,
    scheme: str,
    strategy: str,
    time: FloatArray,
) -> ReplayResult:
    """The :class:`ReplayResult` of :func:`integrate`'s ``out`` against the ``plan``.

    ``plan`` holds the run's ``q, q', delta``, the planned actual end-effector and the torques,
    each at least as long as the replay (cut to it).
    """
    status, message, Y, x, tau_cmd, sat = out
    q_plan, qd_plan, phi_plan, x_plan, tau_plan = plan
    T = Y.shape[0]
    nq = q_plan.shape[1]
    n = Y.shape[1] // 2
    return ReplayResult(
        name=name,
        closed_loop=bool(closed_loop),
        gains=gains if closed_loop else None,
        tau_max=None if tau_max is None else tuple(float(v) for v in tau_max),
        interpolation=interpolation,
        method=method,
        status=status,
        message=message,
        plan_status=plan_status,
        plan_dt=plan_dt,
        scheme=scheme,
        strategy=strategy,
        time=time[:T].copy(),
        q_plan=q_plan[:T].copy(),
        q=Y[:, :nq].copy(),
        qd_plan=qd_plan[:T].copy(),
        qd=Y[:, n : n + nq].copy(),
        phi_plan=phi_plan[:T].copy(),
        phi=Y[:, nq:n].copy(),
        x_plan=x_plan[:T].copy(),
        x=x,
        tau_plan=tau_plan[:T].copy(),
        tau=tau_cmd,
        saturated=sat,
    )


def _plan_tip(
    result: Result, model: Any, q: FloatArray, phi: FloatArray, T: int, tip: Callable[..., Any]
) -> FloatArray:
    """The planned actual end-effector: the result's ``x_actual``, or from its states."""
    x = np.asarray(result["x_actual"][:T], dtype=float)
    if np.all(np.isfinite(x)):
        return x.copy()
    return np.array([tip(model, np.concatenate((q[r], phi[r]))) for r in range(T)])


def both(
    result: Result,
    config: Config | None = None,
    gains: Gains | None = None,
    limits: Limits = "model",
    progress: Callable[[str], Progress] | None = None,
) -> tuple[ReplayResult, ReplayResult]:
    """Open-loop and closed-loop replay of one run (``progress(label)`` gives a callback)."""
    open_ = replay(
        result, config, False, None, limits, progress=progress("open loop") if progress else None
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)  # the early stop: said once above
        closed = replay(
            result,
            config,
            True,
            gains,
            limits,
            progress=progress("closed loop") if progress else None,
        )
    return open_, closed


def summary_rows(replays: Sequence[ReplayResult]) -> list[dict[str, Any]]:
    """One table row per replay, in display units (mm, deg, %)."""
    rows = []
    for r in replays:
        m = r.metrics()
        rows.append(
            {
                "loop": r.loop,
                "status": r.status,
                "message": r.message,
                "max_ee_mm": 1e3 * m["max_ee_error_m"],
                "final_ee_mm": 1e3 * m["final_ee_error_m"],
                "max_joint_deg": math.degrees(m["max_joint_error_rad"]),
                "final_joint_deg": math.degrees(m["final_joint_error_rad"]),
                "saturated_pct": 100.0 * m["saturated_fraction"],
                "first_saturation_s": m["first_saturation_s"],
            }
        )
    return rows


def figure(replays: Sequence[ReplayResult]) -> Figure:
    """Planned vs replayed end-effector path, its deviation and the joint error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8), layout="constrained")
    ax_path, ax_err, ax_joint, ax_tau = axes.ravel()
    first = replays[0]
    ax_path.plot(first.x_plan[:, 0], first.x_plan[:, 1], "k-", lw=2.0, label="plan (actual tip)")
    for r, style in zip(replays, ("--", ":", "-."), strict=False):
        stopped = r.status != "completed"
        tag = f" ({r.status} at {r.time[-1]:.3g} s)" if stopped and r.time.size else ""
        (ln,) = ax_path.plot(r.x[:, 0], r.x[:, 1], style, label=f"replayed, {r.loop}{tag}")
        ej = np.degrees(np.abs(r.joint_error).max(axis=1))
        ax_err.plot(r.time, 1e3 * r.ee_error, style, color=ln.get_color(), label=r.loop + tag)
        ax_joint.plot(r.time, ej, style, color=ln.get_color(), label=r.loop + tag)
        if stopped and r.time.size:  # where the replay stopped: an X, not a line that just ends
            mark = {"marker": "X", "ms": 10, "color": ln.get_color(), "ls": "none"}
            ax_path.plot(r.x[-1:, 0], r.x[-1:, 1], **mark)
            ax_err.plot(r.time[-1:], 1e3 * r.ee_error[-1:], **mark)
            ax_joint.plot(r.time[-1:], ej[-1:], **mark)
    plane = "in the plane" if first.x.shape[1] == 2 else "seen from above (x-y)"
    ax_path.set(xlabel="x [m]", ylabel="y [m]", title=f"end-effector path {plane}")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.legend(fontsize=8)
    ax_err.set(xlabel="time [s]", ylabel="deviation [mm]", title="end-effector deviation")
    ax_err.legend(fontsize=8)
    ax_joint.set(
        xlabel="time [s]", ylabel="max |q - q_plan| [deg]", title="joint drift (largest joint)"
    )
    ax_joint.legend(fontsize=8)
    last = replays[-1]
    for j in range(last.q.shape[1]):
        (line,) = ax_tau.plot(last.time, last.tau_plan[:, j], lw=1.0, label=f"plan, joint {j + 1}")
        ax_tau.plot(last.time, last.tau[:, j], "--", color=line.get_color(), lw=1.0)
        if last.tau_max is not None:
            for s in (-1, 1):
                ax_tau.axhline(s * last.tau_max[j], color=line.get_color(), lw=0.6, ls=":")
    ax_tau.set(
        xlabel="time [s]",
        ylabel="torque [N m]",
        title=f"joint torque: plan, eq. (10) (solid), commanded {last.loop} (dashed)",
    )
    ax_tau.legend(fontsize=8)
    fig.suptitle(f"plant replay: {first.name} ({first.scheme}, dt = {first.plan_dt:g} s)")
    return fig


__all__ = [
    "INTERPOLATIONS",
    "Gains",
    "Piecewise",
    "Plant",
    "Reference",
    "ReplayResult",
    "both",
    "breaks",
    "config_of",
    "figure",
    "finite_states",
    "integrate",
    "options",
    "plan_torques",
    "reference_series",
    "replay",
    "replay_plant",
    "replay_result",
    "summary_rows",
    "task_edges",
    "task_of",
    "tau_bounds",
]

"""A spatial run on disk, and its replay on the full plant: does the exported plan happen?

**On disk.**  :func:`save_run` writes a :class:`~flexarm.spatial.run.SpatialResult` as one
NetCDF file with what rebuilds its arm (:class:`Source`: the URDF's text, the flexible links
and their modes, the tip link, gravity, the beams' damping ratio), and :func:`load_run` reads
it back: ``flexarm spatial-run`` writes one per strategy, ``flexarm replay`` reads them.

**The replay** (:func:`replay`) is the planar one's (:mod:`flexarm.studies.replay`, the same
integration, :func:`flexarm.studies.replay.integrate`) on the spatial plant, eq. (4) of the
paper in the spatial model (:mod:`flexarm.spatial.dynamics`)::

    M(psi) psi'' + h(psi, psi') + [0; C delta' + K delta] = [tau; 0] + g(psi)

driven from the run's first state by the run's feed-forward torques of eq. (10) (open loop),
or by those plus the joint servo ``D (Kp e + Kd e')`` (closed loop), interpolated piecewise
between the task's motion end.  Given a controller's trajectory instead
(:class:`~flexarm.studies.replay.Reference`, e.g. a file ``flexarm spatial-run`` exported, read
by :func:`flexarm.studies.trajectory.read`), the plant is commanded from its samples.  The
drift from the run (the tip, the joints, the deflections) is the check: eq. (10) and the
forward dynamics are exact inverses at every sample, so the open-loop drift is the run's RK4
error carried forward, plus the interpolation's between the trajectory's points.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.spatial.chain import SpatialArm
from flexarm.spatial.run import SpatialResult, damping
from flexarm.studies.replay import Gains, Progress, Reference, ReplayResult

__all__ = ["KIND", "Source", "is_spatial_run", "load_run", "replay", "save_run"]

#: A flexible link's modes: (bending per plane, torsion), bending only, or the element's.
Modes = tuple[int, int] | int | None

#: The ``kind`` attribute of a saved spatial run.
KIND = "flexarm spatial run"

#: The run's series saved: attribute of :class:`SpatialResult`, dimensions, units.
_SERIES: tuple[tuple[str, str, str], ...] = (
    ("q", "joint", "rad"),
    ("qd", "joint", "rad/s"),
    ("qdd", "joint", "rad/s^2"),
    ("phi", "flex", "m or rad"),
    ("phid", "flex", "m/s or rad/s"),
    ("phidd", "flex", "m/s^2 or rad/s^2"),
    ("tau", "joint", "N m"),
    ("x_nominal", "xyz", "m"),
    ("x_actual", "xyz", "m"),
    ("x_desired", "xyz", "m"),
    ("xdd_c", "xyz", "m/s^2"),
)
#: A pose run's orientation series (:class:`~flexarm.spatial.run.SpatialResult`), kept when
#: the run has them.
_POSE_SERIES: tuple[tuple[str, str, str], ...] = (
    ("r_nominal", "xyz", "rad"),
    ("r_desired", "xyz", "rad"),
    ("alpha_c", "xyz", "rad/s^2"),
)


@dataclass(frozen=True)
class Source:
    """What rebuilds a spatial run's arm (the arguments of ``import_spatial_urdf``).

    Attributes:
        urdf: the URDF's text.
        name: its file name (``seven_dof.urdf``).
        flexible: the flexible links and their modes, as ``import_spatial_urdf`` takes them:
            ``(bending per plane, torsion)``, bending only, or None (the element's).
        tip: the end-effector link (None: the importer's default).
        gravity: gravity in the root frame [m/s^2].
        damping_ratio: the beams' modal damping ratio of the run [-].
        stiffening: the beams' foreshortening (and centrifugal stiffening) on.
    """

    urdf: str
    name: str
    flexible: dict[str, Modes]
    tip: str | None
    gravity: tuple[float, float, float]
    damping_ratio: float = 0.0
    stiffening: bool = True

    @classmethod
    def read(
        cls,
        path: str | Path,
        flexible: Mapping[str, Modes],
        tip: str | None,
        gravity: tuple[float, float, float],
        damping_ratio: float = 0.0,
        stiffening: bool = True,
    ) -> Source:
        """The source of an arm imported from the URDF at ``path`` with these arguments."""
        p = Path(path)
        return cls(p.read_text(), p.name, dict(flexible), tip, gravity, float(damping_ratio),
                   bool(stiffening))  # fmt: skip

    def arm(self) -> SpatialArm:
        """The arm, imported again from the stored URDF."""
        from flexarm.spatial.urdf import import_spatial_urdf

        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / (self.name or "robot.urdf")
            path.write_text(self.urdf)
            return import_spatial_urdf(path, self.flexible, self.tip, self.gravity, self.stiffening)


def save_run(result: SpatialResult, source: Source, path: str | Path) -> Path:
    """Write a spatial run and its :class:`Source` to ``path`` (NetCDF), atomically.

    Returns:
        The path.
    """
    import xarray as xr

    from flexarm._io import atomic_write

    nq, nf = result.q.shape[1], result.phi.shape[1]
    data: dict[str, Any] = {
        name: (("time", dim), getattr(result, name), {"units": unit}) for name, dim, unit in _SERIES
    }
    for name, dim, unit in _POSE_SERIES:
        if getattr(result, name) is not None:
            data[name] = (("time", dim), getattr(result, name), {"units": unit})
    for name, values in result.diagnostics.items():
        data[f"diag_{name}"] = (("time",), values)
    attrs = {
        "kind": KIND,
        "strategy": result.strategy,
        "status": result.status,
        "reason": result.reason,
        "motion_end": float(result.motion_end),
        "dt": float(result.dt),
        "scheme": result.scheme,
        "wall_time": float(result.wall_time),
        "urdf": source.urdf,
        "urdf_name": source.name,
        "flexible": json.dumps(source.flexible),
        "tip": source.tip or "",
        "gravity": json.dumps(list(source.gravity)),
        "damping_ratio": float(source.damping_ratio),
        "stiffening": int(source.stiffening),
    }
    coords = {
        "time": ("time", result.time, {"units": "s"}),
        "joint": ("joint", np.arange(1, nq + 1)),
        "flex": ("flex", np.arange(1, nf + 1)),
        "xyz": ("xyz", np.array(["x", "y", "z"])),
    }
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    return atomic_write(path, lambda tmp: ds.to_netcdf(tmp, engine="scipy"))


def _open(path: str | Path, load: bool = True) -> Any:
    """The NetCDF file at ``path``: loaded, or (``load=False``) opened lazily, to be closed."""
    import xarray as xr

    p = Path(path)
    if not p.is_file():
        raise InvalidConfig(f"{p}: no such file", "path", str(p))
    try:
        return (xr.load_dataset if load else xr.open_dataset)(p, engine="scipy")
    except Exception as error:  # noqa: BLE001 - not a NetCDF file flexarm can read
        raise InvalidConfig(f"{p}: not a NetCDF file ({error})", "path", str(p)) from None


def is_spatial_run(path: str | Path) -> bool:
    """Whether ``path`` is a NetCDF file :func:`save_run` wrote (its attributes only are read)."""
    try:
        with _open(path, load=False) as ds:
            return bool(ds.attrs.get("kind") == KIND)
    except InvalidConfig:
        return False


def load_run(path: str | Path) -> tuple[SpatialArm, SpatialResult, Source]:
    """Read a file :func:`save_run` wrote: the arm (imported again), the run, its source.

    Raises:
        InvalidConfig: the file is missing, not NetCDF, or not a saved spatial run.
    """
    ds = _open(path)
    a = ds.attrs
    if a.get("kind") != KIND:
        raise InvalidConfig(
            f"{path}: not a saved spatial run (its kind is {a.get('kind')!r})", "path", str(path)
        )
    flexible: dict[str, Modes] = {
        k: tuple(v) if isinstance(v, list) else v  # type: ignore[misc]
        for k, v in json.loads(a["flexible"]).items()
    }
    g = json.loads(a["gravity"])
    source = Source(str(a["urdf"]), str(a["urdf_name"]), flexible, str(a["tip"]) or None,
                    (float(g[0]), float(g[1]), float(g[2])), float(a["damping_ratio"]),
                    bool(int(a.get("stiffening", 1))))  # fmt: skip
    series: dict[str, Any] = {n: np.asarray(ds[n].values, dtype=float) for n, _, _ in _SERIES}
    pose: dict[str, Any] = {}
    if "r_nominal" in ds:  # a pose run (its orientation error as simulate forms it)
        from flexarm.spatial.run import orientation_series

        r = [np.asarray(ds[k].values, dtype=float) for k, _, _ in _POSE_SERIES]
        pose = orientation_series(r[0], r[1], r[2])
    diagnostics = {
        str(k)[5:]: np.asarray(ds[k].values, dtype=float)
        for k in ds.data_vars
        if k.startswith("diag_")
    }
    time = np.asarray(ds["time"].values, dtype=float)
    result = SpatialResult(
        time=time,
        **series,
        err_nominal=np.linalg.norm(series["x_nominal"] - series["x_desired"], axis=1),
        diagnostics=diagnostics,
        status=str(a["status"]),
        reason=str(a["reason"]),
        strategy=str(a["strategy"]),
        motion_end=float(a["motion_end"]),
        dt=float(a["dt"]),
        wall_time=float(a["wall_time"]),
        **pose,
        scheme=str(a.get("scheme", "rk4")),  # files written before the paper scheme: rk4
    )
    return source.arm(), result, source


def replay(
    arm: SpatialArm,
    result: SpatialResult,
    reference: Reference | None = None,
    closed_loop: bool = False,
    gains: Gains | None = None,
    damping_ratio: float = 0.0,
    C: ArrayLike | None = None,
    interpolation: str = "cubic",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    method: str | None = None,
    qd_max: float | None = None,
    limits: float | Sequence[float] | None = None,
    progress: Progress | None = None,
) -> ReplayResult:
    """Drive the spatial plant by a run's torques (or a trajectory's) and compare.

    Args:
        arm: the run's arm (or another with the same joints and modes: a model mismatch).
        result: the run (:func:`flexarm.spatial.run.simulate`, or :func:`load_run`).
        reference: a controller's samples to command instead of the run's own (times from
            the run's start [s], torques [N m], joint angles [rad], speeds [rad/s]); it must
            span the run.
        closed_loop: add the joint servo ``tau += M_qq (Kp e + Kd e')``.
        gains: the servo (default :class:`~flexarm.studies.replay.Gains`: 20 Hz, ratio 1).
        damping_ratio: the plant's modal damping ratio [-] (:func:`modal_damping`; the run's).
        C: or its flexural damping matrix, (n_F, n_F) [N s/m] (not both).
        interpolation: ``"cubic"`` or ``"linear"`` between the samples.
        rtol: the integrator's relative tolerance.
        atol: its absolute tolerance.
        method: the scipy integrator (default DOP853 open loop, LSODA closed loop).
        qd_max: the joint speed at which the replay stops [rad/s] (default: the run's bound).
        limits: torque bounds ``|tau_j| <= tau_max_j``, one or one per joint [N m] (default
            none); the command is saturated at them.
        progress: called with the replayed fraction.

    Returns:
        A :class:`~flexarm.studies.replay.ReplayResult` (tips in 3-D); its ``metrics()`` hold
        the drift.

    Raises:
        InvalidConfig: an arm of other sizes, a bad reference, option or tolerance.
    """
    from flexarm.spatial.dynamics import forward_kinematics, recursion_into, spatial_model
    from flexarm.spatial.run import QD_MAX
    from flexarm.studies.replay import (
        Plant,
        options,
        reference_series,
        replay_plant,
        tau_bounds,
    )

    if not isinstance(arm, SpatialArm) or not isinstance(result, SpatialResult):
        raise InvalidConfig(
            "replay needs a SpatialArm and a SpatialResult, got "
            f"{type(arm).__name__} and {type(result).__name__}",
            "result",
            type(result).__name__,
        )
    nq, nf = arm.n_q, arm.n_f
    if result.q.shape[1] != nq or result.phi.shape[1] != nf:
        raise InvalidConfig(
            f"replay: the arm has {nq} joints and {nf} modal coordinates, the run "
            f"{result.q.shape[1]} and {result.phi.shape[1]}",
            "arm",
            None,
        )
    method, gains = options(interpolation, rtol, atol, method, closed_loop, gains)
    tau_max = None if limits is None else tau_bounds(limits, None, nq)
    Cm = damping(arm, C, damping_ratio)
    time = np.asarray(result.time, dtype=float)
    if time.shape[0] < 2:
        raise InvalidConfig(
            f"replay: the run has {time.shape[0]} sample(s); a replay needs two", "result", None
        )
    t0, t1 = float(time[0]), float(time[-1])
    if reference is None:
        ref_time = time
        ref_series = (
            np.hstack((result.tau, result.q, result.qd)) if closed_loop else result.tau.copy()
        )
    else:
        ref_time, ref_series = reference_series(reference, nq, t0, t1, closed_loop)
    inner = [float(result.motion_end)] if t0 < result.motion_end < t1 else []
    edges = [t0, *inner, t1]
    K = np.ascontiguousarray(arm.stiffness()[nq:, nq:])

    P = spatial_model(arm)
    # the recursion's other outputs (the potential, the tip map), written and not read
    V, tip_, Jtip, atip = np.zeros(1), np.zeros(3), np.zeros((3, arm.n)), np.zeros(3)
    frames = np.zeros((0, 4, 4))

    def dynamics(psi: FloatArray, psid: FloatArray, M: FloatArray, h: FloatArray,
                 g: FloatArray) -> None:  # fmt: skip
        # terms()'s kernel, into the integrator's arrays (no checks or copies per call)
        recursion_into(P, psi, psid, True, M, h, g, V, tip_, Jtip, atip, frames, frames)

    def tip(psi: FloatArray) -> FloatArray:
        return forward_kinematics(arm, psi).tip

    plant = Plant(nq, nf, dynamics, tip, K, Cm, float(QD_MAX if qd_max is None else qd_max),
                  float(result.dt))  # fmt: skip
    return replay_plant(
        plant, time, (result.q, result.qd, result.phi, result.phid, result.tau), result.x_actual,
        (ref_time, ref_series), edges, closed_loop, gains, tau_max, interpolation, rtol, atol,
        method, progress, name=result.strategy, plan_status=result.status,
        plan_dt=float(result.dt), scheme=result.scheme, strategy=result.strategy,
    )  # fmt: skip

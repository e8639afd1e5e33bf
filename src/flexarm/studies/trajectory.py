"""A run as a controller's trajectory: joint positions, velocities, accelerations and torques.

:func:`from_result` samples a run at a controller's rate into a :class:`JointTrajectory`,
in the layout of ROS ``trajectory_msgs/JointTrajectory``: the joint names of the model file
(``links[i].joint``, default ``joint1``, ``joint2``...) and one point per sample, each with
the positions [rad] (counted from each joint's ``joint_offset``, as the controller counts them:
``q - offset``), velocities [rad/s], accelerations [rad/s^2] and feed-forward torques
(``effort``, [N m]) of every joint and its ``time_from_start`` [s].  The torques are those of
eq. (10), ``tau = D q'' + U phi'' - tau_R``, which hold the flexible arm on the run's motion
(:func:`flexarm.outputs.torques_at`): a rigid-body inverse dynamics would miss the links'
elastic reaction.

**Sampling.**  A point whose time is one of the run's samples takes that sample's values
exactly.  Between samples, every series is interpolated the way ``flexarm replay`` reads a
run: a not-a-knot cubic spline, piecewise between the task's breakpoints (where the
commanded acceleration and the torque jump), so it never rings across a jump
(:class:`flexarm.studies.replay.Piecewise`).  A controller rate that divides the run's sample
rate (1 kHz or 500 Hz from dt = 1 ms) therefore gives the run's own values.

**Formats** (:data:`FORMATS`; docs/trajectory.md): ``csv`` (one row per point: the time and
the four quantities of each joint, their units in the column names), ``yaml`` (the ROS 2
message as YAML, ``time_from_start`` as ``{sec, nanosec}``), ``mcap`` (a ROS 2 bag in MCAP
storage with the message on one topic; needs the ``ros`` extra, ``pip install
"flexarm[ros]"``).  :func:`read` loads any of them back, so an exported trajectory can be
replayed on the plant (``flexarm replay RESULT --trajectory FILE``,
:meth:`JointTrajectory.reference`).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flexarm._io import atomic_write_text
from flexarm._types import FloatArray
from flexarm._validate import check_real
from flexarm.exceptions import FlexarmError, FlexarmWarning, InvalidConfig
from flexarm.results import Result
from flexarm.spec import Config
from flexarm.studies.replay import (
    Piecewise,
    Reference,
    config_of,
    finite_states,
    plan_torques,
    task_edges,
)

#: Export formats and the file suffix each writes (``mcap``: a ROS 2 bag directory).
FORMATS: dict[str, str] = {"csv": ".csv", "yaml": ".yaml", "mcap": ""}

#: The ROS 2 message type of the exported trajectory.
MSGTYPE = "trajectory_msgs/msg/JointTrajectory"

#: The topic of the trajectory in an exported bag (``--topic``).
TOPIC = "/joint_trajectory"

#: The quantities of a point: (attribute, CSV column suffix of a revolute joint).
QUANTITIES: tuple[tuple[str, str], ...] = (
    ("positions", "position_rad"),
    ("velocities", "velocity_rad_s"),
    ("accelerations", "acceleration_rad_s2"),
    ("effort", "effort_Nm"),
)

#: The CSV column suffixes of a prismatic joint, in the order of :data:`QUANTITIES`: its
#: coordinate is a length and its effort a force.
PRISMATIC_SUFFIXES: tuple[str, ...] = (
    "position_m",
    "velocity_m_s",
    "acceleration_m_s2",
    "effort_N",
)

#: Largest controller rate accepted [Hz].
MAX_RATE_HZ = 1e6


@dataclass(frozen=True)
class JointTrajectory:
    """Joint trajectory points for a controller (ROS ``trajectory_msgs/JointTrajectory``).

    Attributes:
        joint_names: one per joint, base to tip.
        time: ``time_from_start`` of each point, (P,) [s].
        positions: joint angles, (P, n) [rad].
        velocities: joint speeds, (P, n) [rad/s].
        accelerations: joint accelerations, (P, n) [rad/s^2].
        effort: feed-forward joint torques of eq. (10), (P, n) [N m].
        prismatic: per joint, whether it slides (a spatial arm's prismatic joint: its
            position in m, velocity in m/s, acceleration in m/s^2 and effort a force in N);
            empty (also when every flag given is False): every joint revolute.  The CSV's
            column names carry the units; a ROS message has no units, so a trajectory read
            from yaml or mcap has none set.
    """

    joint_names: tuple[str, ...]
    time: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    effort: FloatArray
    prismatic: tuple[bool, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        P = int(np.asarray(self.time).shape[0])
        if n == 0 or len(set(self.joint_names)) != n:
            raise InvalidConfig(
                f"trajectory: joint names must be unique and non-empty, got {self.joint_names}",
                "joint_names",
                self.joint_names,
            )
        for name, _ in QUANTITIES:
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (P, n):
                raise InvalidConfig(
                    f"trajectory: {name} has shape {a.shape}, expected ({P}, {n})",
                    name,
                    a.shape,
                )
        slides = tuple(bool(p) for p in self.prismatic)
        if len(slides) not in (0, n):
            raise InvalidConfig(
                f"trajectory: prismatic must be {n} flags (one per joint) or none, got "
                f"{self.prismatic!r}",
                "prismatic",
                self.prismatic,
            )
        # one form for "every joint revolute": no flags
        object.__setattr__(self, "prismatic", slides if any(slides) else ())
        if P < 2 or not np.all(np.diff(self.time) > 0):
            raise InvalidConfig(
                "trajectory: needs at least two points at increasing times", "time", P
            )

    @property
    def rate_hz(self) -> float:
        """The points' rate [Hz] (from their mean spacing)."""
        return float((self.time.shape[0] - 1) / (self.time[-1] - self.time[0]))

    def reference(self, offsets: Sequence[float] | None = None) -> Reference:
        """The trajectory as :func:`flexarm.studies.replay.replay` commands it.

        Args:
            offsets: the arm's joint offsets [rad] (``Arm.joint_offsets``): flexarm's angle is
                the controller's plus the offset.  Default: none.
        """
        q = self.positions if offsets is None else self.positions + np.asarray(offsets, float)
        return Reference(self.time, self.effort, q, self.velocities)

    def save(self, path: str | Path, fmt: str | None = None, topic: str = TOPIC) -> Path:
        """Write the trajectory atomically as ``fmt`` (default: from the suffix): :func:`save`."""
        return save(self, path, fmt, topic)


def from_result(result: Result, rate_hz: float, config: Config | None = None) -> JointTrajectory:
    """Sample a run at a controller's rate (see the module docstring).

    Args:
        result: a completed run (a run that stopped early is refused: its motion is not one
            a controller should execute).
        rate_hz: the controller's rate [Hz]; points at ``t0 + k / rate_hz`` up to the run's
            last sample.
        config: the run's model file (default: the one the result stores), for the joint
            names and the task's breakpoints.

    Raises:
        InvalidConfig: a bad rate, or a rate too low for two points.
        FlexarmError: a run that stopped early, or one without its states.
    """
    from flexarm.model import build_cached

    rate = check_real(rate_hz, "rate", gt=0, le=MAX_RATE_HZ, unit="Hz")
    if result.stopped:
        raise FlexarmError(
            f"trajectory: run {result.name!r} stopped early ({result.status} at t = "
            f"{float(result.attrs.get('stop_time', result.time[-1])):.6g} s); a controller "
            "should not be given its motion"
        )
    if result.attrs.get("limit_exceeded"):
        warnings.warn(
            f"trajectory: run {result.name!r} left a joint limit "
            f"({result.attrs['limit_exceeded']}); the exported motion does too",
            FlexarmWarning,
            stacklevel=2,
        )
    cfg = config_of(result, config)
    built = build_cached(cfg.arm)
    time = np.asarray(result.time, dtype=float)
    rows = time.shape[0]
    states = finite_states(result, ("q", "qd", "qdd", "phi", "phid"), rows)
    tau = plan_torques(result, built.model, states)
    t0, t1 = float(time[0]), float(time[-1])
    count = int(math.floor((t1 - t0) * rate + 1e-9)) + 1
    if count < 2:
        raise InvalidConfig(
            f"trajectory: at {rate:g} Hz the run's {t1 - t0:.6g} s hold fewer than two points",
            "rate",
            rate_hz,
        )
    t = t0 + np.arange(count) / rate
    t[-1] = min(t[-1], t1)
    edges = task_edges(built, cfg, t0, t1, time, "trajectory", stacklevel=3)
    series = np.hstack((states["q"], states["qd"], states["qdd"], tau))
    interp = Piecewise(time, series, edges, "cubic")
    out = np.empty((count, series.shape[1]))
    piece = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(edges) - 2)
    for k in np.unique(piece):
        sel = piece == k
        out[sel] = interp.piece(int(k)).many(t[sel])
    # a point at one of the run's samples takes the sample itself
    dt = float(np.min(np.diff(time)))
    k = np.clip(np.searchsorted(time, t), 0, rows - 1)
    k_near = np.where((k > 0) & (np.abs(time[k - 1] - t) < np.abs(time[k] - t)), k - 1, k)
    exact = np.abs(time[k_near] - t) <= 1e-9 * dt
    out[exact] = series[k_near[exact]]
    t[exact] = time[k_near[exact]]
    nq = built.model.n_q
    q, qd, qdd, effort = (out[:, i * nq : (i + 1) * nq].copy() for i in range(4))
    q -= np.asarray(cfg.arm.joint_offsets, dtype=float)  # the controller's zero
    return JointTrajectory(cfg.arm.joint_names, t - t0, q, qd, qdd, effort)


# --------------------------------------------------------------------------------------------
# writers and readers
# --------------------------------------------------------------------------------------------
def _format(path: Path, fmt: str | None) -> str:
    if fmt is None:
        suffix = path.suffix.lower()
        fmt = {".csv": "csv", ".yaml": "yaml", ".yml": "yaml", ".mcap": "mcap"}.get(
            suffix, "mcap" if path.is_dir() else ""
        )
        if not fmt:
            raise InvalidConfig(
                f"trajectory: cannot tell the format of {str(path)!r} from its suffix; "
                f"give one of {', '.join(FORMATS)}",
                "format",
                suffix,
            )
    if fmt not in FORMATS:
        raise InvalidConfig(
            f"trajectory: format {fmt!r} unknown; valid: {', '.join(FORMATS)}", "format", fmt
        )
    return fmt


def _suffixes(prismatic: bool) -> tuple[str, ...]:
    return PRISMATIC_SUFFIXES if prismatic else tuple(sx for _, sx in QUANTITIES)


def _columns(names: tuple[str, ...], prismatic: Sequence[bool] = ()) -> list[str]:
    slides = tuple(prismatic) or (False,) * len(names)
    return ["time_from_start_s"] + [
        f"{j}.{_suffixes(p)[i]}"
        for i in range(len(QUANTITIES))
        for j, p in zip(names, slides, strict=True)
    ]


def _units_note(traj: JointTrajectory) -> str:
    """The units of the points, per kind of joint (the YAML header)."""
    revolute = "rad, rad/s, rad/s^2, N m"
    slides = [j for j, p in zip(traj.joint_names, traj.prismatic, strict=False) if p]
    if not slides:
        return revolute
    return f"{revolute}; prismatic joints ({', '.join(slides)}): m, m/s, m/s^2, N"


def _duration(t: float) -> dict[str, int]:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def _csv_text(traj: JointTrajectory) -> str:
    table = np.column_stack([traj.time] + [getattr(traj, a) for a, _ in QUANTITIES])
    lines = [",".join(_columns(traj.joint_names, traj.prismatic))]
    lines += [",".join(repr(float(v)) for v in row) for row in table]
    return "\n".join(lines) + "\n"


def _yaml_text(traj: JointTrajectory) -> str:
    import yaml

    msg = {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": list(traj.joint_names),
        "points": [
            {
                **{a: [float(v) for v in getattr(traj, a)[r]] for a, _ in QUANTITIES},
                "time_from_start": _duration(float(traj.time[r])),
            }
            for r in range(traj.time.shape[0])
        ],
    }
    head = (
        f"# {MSGTYPE}: {len(traj.joint_names)} joints, {traj.time.shape[0]} points at "
        f"{traj.rate_hz:.6g} Hz; {_units_note(traj)} (effort: eq. (10) of the flexible "
        "arm)\n"
    )
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml's, where PyYAML has it
    body = yaml.dump(msg, Dumper=dumper, sort_keys=False, default_flow_style=None, width=1_000_000)
    return head + body


def _ros_message(traj: JointTrajectory, typestore: Any) -> Any:
    T = typestore.types
    Time = T["builtin_interfaces/msg/Time"]
    Duration = T["builtin_interfaces/msg/Duration"]
    Header = T["std_msgs/msg/Header"]
    Point = T["trajectory_msgs/msg/JointTrajectoryPoint"]
    points = [
        Point(
            positions=np.ascontiguousarray(traj.positions[r], dtype=np.float64),
            velocities=np.ascontiguousarray(traj.velocities[r], dtype=np.float64),
            accelerations=np.ascontiguousarray(traj.accelerations[r], dtype=np.float64),
            effort=np.ascontiguousarray(traj.effort[r], dtype=np.float64),
            time_from_start=Duration(**_duration(float(traj.time[r]))),
        )
        for r in range(traj.time.shape[0])
    ]
    return T[MSGTYPE](
        header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
        joint_names=list(traj.joint_names),
        points=points,
    )


def _typestore() -> Any:
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise FlexarmError(
            'trajectory: the mcap format needs rosbags: pip install "flexarm[ros]"'
        ) from None
    return get_typestore(Stores.ROS2_HUMBLE)


def _write_bag(traj: JointTrajectory, path: Path, topic: str) -> Path:
    """A ROS 2 bag (MCAP storage) with the trajectory as one message, written atomically."""
    typestore = _typestore()
    from rosbags.rosbag2 import StoragePlugin, Writer

    if path.exists():
        raise InvalidConfig(
            f"trajectory: {str(path)!r} exists; a bag is a new directory (remove it, or give "
            "another path)",
            "out",
            str(path),
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    bag = tmp / path.name
    try:
        with Writer(bag, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
            conn = writer.add_connection(topic, MSGTYPE, typestore=typestore)
            data = typestore.serialize_cdr(_ros_message(traj, typestore), MSGTYPE)
            writer.write(conn, 0, data)
        os.replace(bag, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return path


def save(
    traj: JointTrajectory, path: str | Path, fmt: str | None = None, topic: str = TOPIC
) -> Path:
    """Write a trajectory as ``csv``, ``yaml`` or ``mcap`` (a ROS 2 bag directory).

    Files are written atomically: an interrupted export leaves no partial file.
    """
    p = Path(path)
    fmt = _format(p, fmt)
    if fmt == "mcap":
        return _write_bag(traj, p, topic)
    text = _csv_text(traj) if fmt == "csv" else _yaml_text(traj)
    p.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(p, text)


def _from_message(joint_names: Any, points: list[Any], get: Any) -> JointTrajectory:
    time = np.array([get(p, "time_from_start") for p in points], dtype=float)
    q, qd, qdd, effort = (np.array([get(p, a) for p in points], dtype=float) for a, _ in QUANTITIES)
    return JointTrajectory(tuple(str(n) for n in joint_names), time, q, qd, qdd, effort)


def _seconds(d: Any) -> float:
    if isinstance(d, dict):
        return int(d["sec"]) + int(d["nanosec"]) * 1e-9
    return int(d.sec) + int(d.nanosec) * 1e-9


def read(path: str | Path, fmt: str | None = None, topic: str = TOPIC) -> JointTrajectory:
    """Load a trajectory written by :func:`save` (any of :data:`FORMATS`).

    Raises:
        InvalidConfig: an unknown format, or a file that is not such a trajectory (the
            message names the file and what is missing).
    """
    p = Path(path)
    if not p.exists():
        raise InvalidConfig(f"trajectory: {str(p)!r} does not exist", "trajectory", str(p))
    fmt = _format(p, fmt)
    try:
        if fmt == "csv":
            return _read_csv(p)
        if fmt == "yaml":
            import yaml

            loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
            msg = yaml.load(p.read_text(encoding="utf-8"), Loader=loader)  # noqa: S506 - safe
            return _from_message(
                msg["joint_names"],
                msg["points"],
                lambda pt, a: _seconds(pt[a]) if a == "time_from_start" else pt[a],
            )
        return _read_bag(p, topic)
    except (InvalidConfig, FlexarmError):
        raise
    except Exception as error:  # noqa: BLE001 - the parsers' many kinds (YAML, CSV, a bag)
        raise InvalidConfig(
            f"trajectory: {str(p)!r} is not a joint trajectory ({fmt}): {error!r}",
            "trajectory",
            str(p),
        ) from None


def _read_csv(path: Path) -> JointTrajectory:
    import pandas as pd

    df = pd.read_csv(path)
    heads = list(df.columns)
    if not heads or heads[0] != "time_from_start_s":
        raise ValueError(f"the first column is {heads[:1]}, expected 'time_from_start_s'")
    names: list[str] = []
    slides: list[bool] = []
    for h in heads[1:]:  # the position columns name the joints and their kind
        for prismatic in (False, True):
            suffix = "." + _suffixes(prismatic)[0]
            if h.endswith(suffix):
                names.append(h[: -len(suffix)])
                slides.append(prismatic)
    if heads != _columns(tuple(names), slides):
        raise ValueError(f"columns {heads} are not those of joints {tuple(names)}")
    data = df.to_numpy(dtype=float)
    n = len(names)
    q, qd, qdd, effort = (data[:, 1 + i * n : 1 + (i + 1) * n] for i in range(4))
    return JointTrajectory(tuple(names), data[:, 0].copy(), q, qd, qdd, effort, tuple(slides))


def _read_bag(path: Path, topic: str) -> JointTrajectory:
    typestore = _typestore()
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        conns = [c for c in reader.connections if c.topic == topic and c.msgtype == MSGTYPE]
        if not conns:
            raise ValueError(f"no {MSGTYPE} on topic {topic!r}")
        for _, _, raw in reader.messages(connections=conns):
            msg = typestore.deserialize_cdr(raw, MSGTYPE)
            return _from_message(
                msg.joint_names,
                list(msg.points),
                lambda pt, a: (
                    _seconds(getattr(pt, a)) if a == "time_from_start" else getattr(pt, a)
                ),
            )
    raise ValueError(f"topic {topic!r} holds no message")


__all__ = ["FORMATS", "MSGTYPE", "TOPIC", "JointTrajectory", "from_result", "read", "save"]

"""flexarm against an independent engine: the same arm and joint motion in Exudyn.

:func:`validate` takes a run (a saved result or a model file, which it runs first), takes its
joint motion q(t), and rebuilds the arm in `Exudyn <https://github.com/jgerstmayr/EXUDYN>`_:

* every flexible link is a chain of 2-D ANCF cable elements (``ObjectANCFCable2D``,
  Euler-Bernoulli with axial strain: geometrically exact, extensible), its first node
  clamped to the link's joint frame (position and slope) by a ``GenericJoint`` whose
  rotation offset is the prescribed joint angle q_i(t);
* every rigid link is a ``RigidBody2D`` (mass rhoA L, inertia rhoA L^3 / 3 about the joint,
  plus its hub and, for the last link, the payload), joined the same way;
* a link's joint frame is the tip of the link before it: the tip node of a flexible link
  (its position and tip slope) or the end point of a rigid body, so a link behind a
  flexible one moves with that link's tip deflection and slope, as in flexarm's kinematics
  (theta_i = sum q + sum of the tip slopes of the flexible links before i);
* hubs of links behind the first joint are masses (and inertias) at the joint, rotating
  with their link; the payload sits at the last tip; gravity acts on every mass;
* time integration: generalised-alpha (spectral radius from :class:`ExudynSettings`,
  0.9 by default), index-3 constraints, Newton tolerances from :class:`ExudynSettings`.

It then compares, link by link, the tip deflection and the axial tip displacement in the
link's undeformed frame (the joint frame), their peak, free-vibration amplitude (half the
peak-to-peak after the motion ends) and dominant frequency, and the end-effector path; and
the Exudyn side's own convergence (elements and step halved once).

Exudyn is an optional dependency (``pip install "flexarm[validate]"``); without it
:func:`exudyn_missing` says how to install it.
"""

from __future__ import annotations

import functools
import math
import re
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar, cast

import numpy as np

from flexarm._types import FloatArray
from flexarm.exceptions import FlexarmError, FlexarmWarning, InvalidConfig
from flexarm.spec import Config, JointMotion, Link

#: What to do without Exudyn.
INSTALL_HINT = (
    'Exudyn is not installed; install it with  pip install "flexarm[validate]"  '
    "(or  pip install exudyn)"
)

#: Slenderness assumed for the axial stiffness of a ``direct`` section (no geometry):
#: EA = 12 EI / h^2 with h = L / DIRECT_SLENDERNESS (a square-ish solid section).
DIRECT_SLENDERNESS = 100.0
VERBOSE = 0
#: Default Newton absolute tolerance per unit axial stiffness [N / N].
ATOL_PER_EA = 1e-11


def exudyn_missing() -> str | None:
    """``None`` if Exudyn can be imported, else the reason and how to install it."""
    try:
        import exudyn  # noqa: F401
    except ImportError as error:
        return f"{INSTALL_HINT} ({error})"
    return None


def _require_exudyn() -> Any:
    try:
        import exudyn
    except ImportError as error:
        raise FlexarmError(f"{INSTALL_HINT} ({error})") from None
    return exudyn


@dataclass(frozen=True)
class ExudynSettings:
    """The Exudyn side's discretisation and solver settings.

    Attributes:
        elements: ANCF cable elements per flexible link.
        step: time step [s].
        spectral_radius: generalised-alpha spectral radius (0.9, Exudyn's own default).
            Close to 1 a step-to-step oscillation (omega h = pi) at the clamped first node
            grows with the spin rate until the beam flips; 0.9 damps it, and at the bending
            modes (omega h < 0.1) its numerical damping hardly moves the results
            (docs/validation.md, "Against Exudyn", has the figures).
        newton_rtol: Newton's relative tolerance (on the residual, relative to the step's
            first one).  Exudyn's default, 1e-8, is below the round-off floor of a slender
            cable's stiff axial terms (EA / EI ~ 1e5-1e7), where Newton stalls and keeps
            halving the step; full Newton at 1e-6 converges (docs/validation.md).
        newton_atol: Newton's absolute tolerance on the residual [N]; ``None``:
            ``ATOL_PER_EA`` times the largest axial stiffness EA of the arm's flexible links,
            above the round-off floor of a cable's residual (about 1e-15 EA), which Exudyn's
            default, 1e-10 N, is below for any real beam.
        modified_newton: reuse the Jacobian across iterations (Exudyn's default; off).
    """

    elements: int = 8
    step: float = 1e-3
    spectral_radius: float = 0.9
    newton_rtol: float = 1e-6
    newton_atol: float | None = None
    modified_newton: bool = False

    def refined(self) -> ExudynSettings:
        """Elements doubled and the step halved (the convergence check)."""
        return ExudynSettings(
            2 * self.elements,
            self.step / 2,
            self.spectral_radius,
            self.newton_rtol,
            self.newton_atol,
            self.modified_newton,
        )


@dataclass
class Series:
    """Time series of one side, at the common output times.

    Attributes:
        time: (T,) [s].
        tip_w: (T, n_flex) tip deflection in each flexible link's joint frame [m].
        tip_u: (T, n_flex) axial tip displacement in that frame [m] (flexarm: the
            foreshortening -1/2 delta^T S(L) delta; Exudyn: foreshortening and stretch).
        ee: (T, 2) end-effector position [m].
        wall: wall-clock time of the run [s].
        label: which side and settings.
    """

    time: FloatArray
    tip_w: FloatArray
    tip_u: FloatArray
    ee: FloatArray
    wall: float = 0.0
    label: str = ""


MotionFn = Callable[[float], tuple[FloatArray, FloatArray]]


def _axial_stiffness(link: Link) -> float:
    """EA [N] of a link: E A, or 12 EI / h^2 (h = L / DIRECT_SLENDERNESS) for ``direct``."""
    if link.section.shape != "direct" and link.material is not None:
        return link.material.E * link.section.area()
    h = link.length / DIRECT_SLENDERNESS
    return 12.0 * link.EI / h**2


def _first_frequency(built: Any, i: int) -> float:
    """The first bending frequency [rad/s] of link i from its modal integrals (joints locked)."""
    import scipy.linalg

    integ = built.integrals[i]
    w2 = scipy.linalg.eigh(np.asarray(integ.Kpp), np.asarray(integ.Mpp), eigvals_only=True)
    return float(math.sqrt(max(w2[0], 0.0)))


def motion_of_config(config: Config) -> tuple[MotionFn, float]:
    """q(t), q'(t) of a config's prescribed joint task, exactly, and its motion end [s]."""
    from flexarm.model import build_cached
    from flexarm.runner import start_task

    if not isinstance(config.task, JointMotion):
        raise InvalidConfig(
            "validate needs a prescribed joint motion (task kind joint, spinup or table) "
            "or a result to take the joint motion from",
            "task",
            getattr(config.task, "kind", None),
        )
    task = start_task(build_cached(config.arm), config)

    def motion(t: float) -> tuple[FloatArray, FloatArray]:
        q, qd, _ = task.joint_at(t)  # type: ignore[union-attr]
        return q, qd

    return motion, float(task.motion_end)


def motion_of_samples(time: FloatArray, q: FloatArray) -> MotionFn:
    """q(t), q'(t) through stored samples: a natural cubic spline (continuous q'')."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(np.asarray(time, float), np.asarray(q, float), bc_type="natural")
    t_last = float(time[-1])

    def motion(t: float) -> tuple[FloatArray, FloatArray]:
        tc = min(max(t, 0.0), t_last)
        return np.asarray(spline(tc)), np.asarray(spline(tc, 1))

    return motion


def _rigid_frames(
    config: Config, q: FloatArray, qd: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Joint points O_i, their velocities, link angles and rates of the undeformed arm."""
    links = config.arm.links
    n = len(links)
    O = np.zeros((n + 1, 2))
    V = np.zeros((n + 1, 2))
    th = np.cumsum(q)
    thd = np.cumsum(qd)
    for i, link in enumerate(links):
        e = np.array([math.cos(th[i]), math.sin(th[i])])
        O[i + 1] = O[i] + link.length * e
        V[i + 1] = V[i] + link.length * thd[i] * np.array([-e[1], e[0]])
    return O, V, th, thd


F = TypeVar("F", bound=Callable[..., Any])


def _quiet_exudyn(fn: F) -> F:
    """``fn`` with Exudyn's DeprecationWarnings not shown.

    Exudyn >= 1.12 deprecates the ``physics*`` parameter names that flexarm keeps so that
    Exudyn 1.9-1.11 still work; those warnings are Exudyn's business, not the user's.
    """

    @functools.wraps(fn)
    def quiet(*args: Any, **kwargs: Any) -> Any:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return fn(*args, **kwargs)

    return cast(F, quiet)


def node_sensor(mbs: Any, ei: Any, node: int, what: Any) -> int:
    """Add to ``mbs`` a sensor of the node's ``what`` (an ``OutputVariableType``).

    Its data are kept in memory for ``GetSensorStoredData``, no file written; ``ei`` is
    Exudyn's ``itemInterface``.  Returns the sensor's number.
    """
    return int(
        mbs.AddSensor(
            ei.SensorNode(
                nodeNumber=node, storeInternal=True, writeToFile=False, outputVariableType=what
            )
        )
    )


def solve(exu: Any, mbs: Any, ss: Any, write_dt: float) -> float:
    """Run Exudyn's dynamic solver on ``mbs`` with the settings ``ss``.

    Sensors are written every ``write_dt`` [s]; no files, no output, the sparse solver.

    Returns:
        The solver's wall time [s].

    Raises:
        FlexarmError: Newton failed or the solver did not converge.
    """
    ss.solutionSettings.writeSolutionToFile = False
    ss.solutionSettings.sensorsWritePeriod = write_dt
    ss.displayStatistics = False
    ss.displayComputationTime = False
    ss.linearSolverType = exu.LinearSolverType.EigenSparse
    start = _time.perf_counter()
    try:
        ok = mbs.SolveDynamic(ss)
    except Exception as error:  # Exudyn raises a plain exception when Newton fails
        raise FlexarmError(f"Exudyn's solver failed: {error}") from None
    if ok is False:
        raise FlexarmError("Exudyn's solver did not converge (SolveDynamic returned False)")
    return _time.perf_counter() - start


@_quiet_exudyn
def run_exudyn(
    config: Config,
    motion: MotionFn,
    t_end: float,
    settings: ExudynSettings,
    out_dt: float,
) -> Series:
    """Simulate the config's arm in Exudyn under the prescribed joint motion.

    Args:
        config: the arm (links, hubs, payload, gravity, damping ratios).
        motion: ``t -> (q, q')`` [rad, rad/s], the prescribed joint angles.
        t_end: end time [s].
        settings: elements, step and solver settings.
        out_dt: output step [s] (a multiple of ``settings.step``).

    Returns:
        The tip deflections, axial tip displacements and end-effector path.

    Raises:
        FlexarmError: Exudyn is missing, or its solver failed.
    """
    exu = _require_exudyn()
    from exudyn import itemInterface as ei  # noqa: N813

    from flexarm.model import build_cached

    arm = config.arm
    links = arm.links
    n = len(links)
    gx, gy = (float(g) for g in arm.gravity)
    gravity = [gx, gy, 0.0]
    has_gravity = gx != 0.0 or gy != 0.0
    built = build_cached(arm)
    q0, qd0 = motion(0.0)
    O, V, th, thd = _rigid_frames(config, np.asarray(q0, float), np.asarray(qd0, float))

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(ei.ObjectGround(referencePosition=[0.0, 0.0, 0.0]))
    anchor = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))

    def joint_offset(j: int) -> Callable[..., list[float]]:
        def uf(mbs_: Any, t: float, item: int, params: Any) -> list[float]:
            return [0.0, 0.0, 0.0, 0.0, 0.0, float(motion(t)[0][j])]

        return uf

    def attach(marker_a: int, marker_b: int, j: int | None) -> None:
        """Clamp b to a (2-D position and rotation), rotated by q_j(t) if j is given."""
        kwargs: dict[str, Any] = {}
        if j is not None:
            kwargs["offsetUserFunction"] = joint_offset(j)
        mbs.AddObject(
            ei.GenericJoint(
                markerNumbers=[marker_a, marker_b],
                constrainedAxes=[1, 1, 0, 0, 0, 1],
                visualization=ei.VGenericJoint(show=False),
                **kwargs,
            )
        )

    def point_mass(
        marker: int,
        where: FloatArray,
        vel: FloatArray,
        angle: float,
        omega: float,
        mass: float,
        inertia: float,
    ) -> None:
        """A hub or payload: a mass (and inertia) welded to a flexible link's node."""
        if mass <= 0.0 and inertia <= 0.0:
            return
        if inertia <= 0.0:
            node = mbs.AddNode(
                ei.NodePoint2D(referenceCoordinates=list(where), initialVelocities=list(vel))
            )
            body = mbs.AddObject(ei.MassPoint2D(physicsMass=mass, nodeNumber=node))
            mb = mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=node))
            # a point mass has no rotation: a pin (position only; a GenericJoint needs rigid
            # markers on both sides)
            mbs.AddObject(
                ei.RevoluteJoint2D(
                    markerNumbers=[marker, mb], visualization=ei.VRevoluteJoint2D(show=False)
                )
            )
        else:
            if mass <= 0.0:
                raise FlexarmError(
                    "validate: a hub or payload with an inertia but no mass on a flexible "
                    "link is not supported (Exudyn's rigid body would have no mass)"
                )
            node = mbs.AddNode(
                ei.NodeRigidBody2D(
                    referenceCoordinates=[where[0], where[1], angle],
                    initialVelocities=[vel[0], vel[1], omega],
                )
            )
            body = mbs.AddObject(
                ei.RigidBody2D(physicsMass=mass, physicsInertia=inertia, nodeNumber=node)
            )
            mb = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body, localPosition=[0.0, 0.0, 0.0]))
            attach(marker, mb, None)
        if has_gravity:
            mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=body))
            mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm, loadVector=gravity))

    flex_nodes: list[tuple[int, int]] = []
    ee: tuple[str, int, float] = ("", -1, 0.0)
    pay = arm.payload
    for i, link in enumerate(links):
        last = i == n - 1
        c, s = math.cos(th[i]), math.sin(th[i])
        L = link.length
        hub_m = link.hub_mass if i > 0 else 0.0  # the first hub only turns about the base
        hub_I = link.hub_inertia if i > 0 else 0.0
        if not link.flexible:
            m_link = link.rhoA * L
            mass = m_link + hub_m
            first = 0.5 * m_link * L
            inertia = m_link * L * L / 3.0 + hub_I
            if last:
                mass += pay.mass
                first += pay.mass * L
                inertia += pay.mass * L * L + pay.inertia
            node = mbs.AddNode(
                ei.NodeRigidBody2D(
                    referenceCoordinates=[O[i, 0], O[i, 1], th[i]],
                    initialVelocities=[V[i, 0], V[i, 1], thd[i]],
                )
            )
            body = mbs.AddObject(
                ei.RigidBody2D(
                    physicsMass=mass,
                    physicsInertia=inertia,
                    physicsCenterOfMass=[first / mass, 0.0],
                    nodeNumber=node,
                )
            )
            base = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body, localPosition=[0.0, 0.0, 0.0]))
            attach(anchor, base, i)
            anchor = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body, localPosition=[L, 0.0, 0.0]))
            if has_gravity:
                mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=body))
                mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm, loadVector=gravity))
            ee = ("body", body, L)
            continue
        ne = settings.elements
        le = L / ne
        zeta = link.damping_ratio
        damping = 2.0 * zeta * link.EI / _first_frequency(built, i) if zeta > 0 else 0.0
        nodes = []
        for k in range(ne + 1):
            x = k * le
            p = O[i] + x * np.array([c, s])
            v = V[i] + thd[i] * x * np.array([-s, c])
            nodes.append(
                mbs.AddNode(
                    ei.NodePoint2DSlope1(
                        referenceCoordinates=[p[0], p[1], c, s],
                        initialVelocities=[v[0], v[1], -thd[i] * s, thd[i] * c],
                    )
                )
            )
        EA = _axial_stiffness(link)
        for k in range(ne):
            elem = mbs.AddObject(
                ei.Cable2D(
                    physicsLength=le,
                    physicsMassPerLength=link.rhoA,
                    physicsBendingStiffness=link.EI,
                    physicsAxialStiffness=EA,
                    physicsBendingDamping=damping,
                    nodeNumbers=[nodes[k], nodes[k + 1]],
                    visualization=ei.VCable2D(show=False),
                )
            )
            if has_gravity:
                mm = mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=elem))
                mbs.AddLoad(ei.LoadMassProportional(markerNumber=mm, loadVector=gravity))
        m_first = mbs.AddMarker(ei.MarkerNodeRigid(nodeNumber=nodes[0]))
        attach(anchor, m_first, i)
        point_mass(m_first, O[i], V[i], th[i], thd[i], hub_m, hub_I)
        anchor = mbs.AddMarker(ei.MarkerNodeRigid(nodeNumber=nodes[-1]))
        if last:
            point_mass(anchor, O[i + 1], V[i + 1], th[i], thd[i], pay.mass, pay.inertia)
        flex_nodes.append((nodes[0], nodes[-1]))
        ee = ("node", nodes[-1], 0.0)

    coords = exu.OutputVariableType.Coordinates
    sensors = [
        (node_sensor(mbs, ei, a, coords), node_sensor(mbs, ei, b, coords)) for a, b in flex_nodes
    ]
    if ee[0] == "body":
        ee_sensor = mbs.AddSensor(
            ei.SensorBody(
                bodyNumber=ee[1],
                localPosition=[ee[2], 0.0, 0.0],
                storeInternal=True,
                writeToFile=False,
                outputVariableType=exu.OutputVariableType.Position,
            )
        )
    else:
        ee_sensor = node_sensor(mbs, ei, ee[1], exu.OutputVariableType.Position)
    mbs.Assemble()

    ss = exu.SimulationSettings()
    steps = int(round(t_end / settings.step))
    ti = ss.timeIntegration
    ti.numberOfSteps = steps
    ti.endTime = steps * settings.step
    ti.verboseMode = VERBOSE
    ti.generalizedAlpha.spectralRadius = settings.spectral_radius
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = settings.newton_rtol
    atol = settings.newton_atol
    if atol is None:
        ea = [_axial_stiffness(link) for link in links if link.flexible]
        atol = ATOL_PER_EA * max(ea, default=1.0)
    ti.newton.absoluteTolerance = atol
    ti.newton.useModifiedNewton = settings.modified_newton
    wall = solve(exu, mbs, ss, out_dt)

    ref = mbs.systemData.GetODE2Coordinates(configuration=exu.ConfigurationType.Reference)
    out_w: list[FloatArray] = []
    out_u: list[FloatArray] = []
    t_out = None
    for (a, b), (sa, sb) in zip(flex_nodes, sensors, strict=True):
        ra = np.asarray(mbs.GetSensorStoredData(sa))
        rb = np.asarray(mbs.GetSensorStoredData(sb))
        t_out = ra[:, 0]
        ia = mbs.GetNodeODE2Index(a)
        ib = mbs.GetNodeODE2Index(b)
        pa = ra[:, 1:5] + np.asarray(ref[ia : ia + 4])
        pb = rb[:, 1:5] + np.asarray(ref[ib : ib + 4])
        tang = pa[:, 2:4] / np.linalg.norm(pa[:, 2:4], axis=1)[:, None]
        normal = np.column_stack((-tang[:, 1], tang[:, 0]))
        d = pb[:, 0:2] - pa[:, 0:2]
        length = links[config.arm.flexible_links[len(out_w)]].length
        out_w.append(np.sum(d * normal, axis=1))
        out_u.append(np.sum(d * tang, axis=1) - length)
    re = np.asarray(mbs.GetSensorStoredData(ee_sensor))
    if t_out is None:
        t_out = re[:, 0]
    nf = len(flex_nodes)
    return Series(
        time=np.asarray(t_out, float),
        tip_w=np.column_stack(out_w) if nf else np.zeros((len(t_out), 0)),
        tip_u=np.column_stack(out_u) if nf else np.zeros((len(t_out), 0)),
        ee=re[:, 1:3].astype(float),
        wall=wall,
        label=f"Exudyn ({settings.elements} elements/link, h = {settings.step:g} s)",
    )


# --------------------------------------------------------------------------------------------
# flexarm's side, metrics, the comparison
# --------------------------------------------------------------------------------------------


def flexarm_series(result: Any, config: Config) -> Series:
    """Tip deflection, axial tip displacement (foreshortening) and end effector of a run."""
    ds = result.ds
    w = np.asarray(ds["tip_deflection"].values, dtype=float).reshape(len(ds.time), -1)
    # the Result's own u(L) (flexarm.outputs.axial_tip_displacement), not a copy of it
    u = np.asarray(ds["tip_axial"].values, dtype=float).reshape(w.shape)
    if u.size and not np.isfinite(u).any():  # a result file written before tip_axial existed
        from flexarm.model import build_cached
        from flexarm.outputs import axial_tip_displacement

        phi = np.asarray(ds["phi"].values, dtype=float)
        u = axial_tip_displacement(build_cached(config.arm).model, phi).reshape(w.shape)
    return Series(
        time=np.asarray(ds.time.values, dtype=float),
        tip_w=w,
        tip_u=u,
        ee=np.asarray(ds["x_actual"].values, dtype=float),
        label="flexarm",
    )


def dominant_frequency(t: FloatArray, x: FloatArray) -> float:
    """The dominant frequency [Hz] of a signal: the Hann-windowed spectrum's peak, refined.

    The mean is removed; the spectrum is zero-padded 16 times and the peak refined by a
    parabola through the three largest samples (log magnitudes).  ``nan`` for fewer than
    16 samples or a constant signal.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    if t.size < 16 or np.ptp(x) == 0.0:
        return math.nan
    dt = float(np.mean(np.diff(t)))
    y = (x - x.mean()) * np.hanning(x.size)
    nfft = 16 * int(2 ** math.ceil(math.log2(x.size)))
    spec = np.abs(np.fft.rfft(y, nfft))
    freqs = np.fft.rfftfreq(nfft, dt)
    k = int(np.argmax(spec[1:])) + 1
    if 1 <= k < spec.size - 1:
        a, b, c = np.log(spec[k - 1 : k + 2] + 1e-300)
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        return float(freqs[k] + shift * (freqs[1] - freqs[0]))
    return float(freqs[k])


def signal_metrics(t: FloatArray, x: FloatArray, motion_end: float) -> dict[str, float]:
    """Peak |x|, free-vibration amplitude (half peak-to-peak after motion_end), frequency."""
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    free = t > motion_end
    out = {"peak": float(np.max(np.abs(x))) if x.size else math.nan}
    if np.count_nonzero(free) >= 2:
        xf = x[free]
        out["free_amplitude"] = float(0.5 * (xf.max() - xf.min()))
        out["frequency"] = dominant_frequency(t[free], xf)
    else:
        out["free_amplitude"] = math.nan
        out["frequency"] = math.nan
    return out


def _rel(a: float, b: float) -> float:
    """Relative error of a against the reference b."""
    if not (math.isfinite(a) and math.isfinite(b)) or b == 0.0:
        return math.nan
    return (a - b) / abs(b)


@dataclass
class Comparison:
    """flexarm against Exudyn, metric by metric.

    Attributes:
        rows: one dict per metric: ``link`` (name), ``quantity``, ``metric``, ``unit``,
            ``flexarm``, ``exudyn`` (the refined run if there is one), ``rel_error``
            ((flexarm - Exudyn) / |Exudyn|), ``exudyn_coarse`` and ``exudyn_convergence``
            ((coarse - refined) / |refined|).
        flexarm: flexarm's series.
        exudyn: Exudyn's series at the given settings.
        exudyn_refined: elements and step halved once, or None.
        settings: the Exudyn settings.
        motion_end: when the commanded motion ends [s] (free vibration after it).
        ee_max_deviation: max |ee_flexarm - ee_exudyn| [m].
    """

    rows: list[dict[str, Any]]
    flexarm: Series
    exudyn: Series
    exudyn_refined: Series | None
    settings: ExudynSettings
    motion_end: float
    ee_max_deviation: float
    link_names: list[str] = field(default_factory=list)
    source: str = ""
    #: True if a flexible link has structural damping (the damping models then differ)
    damped: bool = False
    #: the same arm and motion without structural damping (a damped run has one), or None
    undamped: Comparison | None = None

    def row(self, link: str, quantity: str, metric: str) -> dict[str, Any]:
        """The row of one link's metric (``quantity`` ``tip_w`` or ``tip_u``)."""
        for r in self.rows:
            if (r["link"], r["quantity"], r["metric"]) == (link, quantity, metric):
                return r
        raise KeyError((link, quantity, metric))


def _resample(series: Series, t: FloatArray) -> Series:
    def at(y: FloatArray) -> FloatArray:
        if y.shape[1] == 0:
            return np.zeros((t.size, 0))
        return np.column_stack([np.interp(t, series.time, y[:, j]) for j in range(y.shape[1])])

    return Series(t, at(series.tip_w), at(series.tip_u), at(series.ee), series.wall, series.label)


def compare(
    config: Config,
    result: Any,
    motion: MotionFn,
    motion_end: float,
    settings: ExudynSettings | None = None,
    converge: bool = True,
    source: str = "",
) -> Comparison:
    """Run Exudyn (twice with ``converge``: as given, then refined) and compare with a run.

    Args:
        config: the run's config.
        result: the flexarm result (its time, tip deflection, phi and x_actual).
        motion: the joint motion ``t -> (q, q')``.
        motion_end: when the commanded motion ends [s].
        settings: Exudyn's settings (default :class:`ExudynSettings`).
        converge: also run with elements doubled and the step halved.
        source: where the run came from (for the report).
    """
    settings = settings or ExudynSettings()
    fx = flexarm_series(result, config)
    t = fx.time
    t_end = float(t[-1])
    out_dt = float(np.median(np.diff(t))) if t.size > 1 else t_end
    out_dt = max(settings.step, round(out_dt / settings.step) * settings.step)
    ex = _resample(run_exudyn(config, motion, t_end, settings, out_dt), t)
    exr = None
    if converge:
        exr = _resample(run_exudyn(config, motion, t_end, settings.refined(), out_dt), t)
    ref = exr if exr is not None else ex
    names = [config.arm.links[i].name or f"link{i + 1}" for i in config.arm.flexible_links]
    rows: list[dict[str, Any]] = []
    units = {"peak": "m", "free_amplitude": "m", "frequency": "Hz"}
    for col, name in enumerate(names):
        for quantity in ("tip_w", "tip_u"):
            mf = signal_metrics(t, getattr(fx, quantity)[:, col], motion_end)
            me = signal_metrics(t, getattr(ref, quantity)[:, col], motion_end)
            mc = signal_metrics(t, getattr(ex, quantity)[:, col], motion_end) if exr else None
            for metric in ("peak", "free_amplitude", "frequency"):
                rows.append(
                    {
                        "link": name,
                        "quantity": quantity,
                        "metric": metric,
                        "unit": units[metric],
                        "flexarm": mf[metric],
                        "exudyn": me[metric],
                        "rel_error": _rel(mf[metric], me[metric]),
                        "exudyn_coarse": mc[metric] if mc else math.nan,
                        "exudyn_convergence": _rel(mc[metric], me[metric]) if mc else math.nan,
                    }
                )
    dev = np.linalg.norm(fx.ee - ref.ee, axis=1)
    coarse_dev = np.linalg.norm(ex.ee - ref.ee, axis=1) if exr is not None else None
    rows.append(
        {
            "link": "end-effector",
            "quantity": "ee",
            "metric": "max_deviation",
            "unit": "m",
            "flexarm": float(dev.max()),
            "exudyn": 0.0,
            "rel_error": math.nan,
            "exudyn_coarse": float(coarse_dev.max()) if coarse_dev is not None else math.nan,
            "exudyn_convergence": math.nan,
        }
    )
    damped = any(lk.flexible and lk.damping_ratio > 0 for lk in config.arm.links)
    return Comparison(
        rows, fx, ex, exr, settings, motion_end, float(dev.max()), names, source, damped
    )


def load_run(
    path: str | Path, overrides: Sequence[str] = ()
) -> tuple[Config, Any, MotionFn, float]:
    """A result file (.nc) or a model file: its config, result, joint motion and motion end.

    A model file is run first.  A result whose task is a prescribed joint motion is
    compared under that exact motion; any other result under a natural cubic spline through
    its stored joint angles.
    """
    from flexarm.config import apply_overrides, from_dict, loads
    from flexarm.results import Result
    from flexarm.runner import run_config

    p = Path(path)
    if p.suffix == ".nc":
        result = Result.load(p)
        text = str(result.attrs.get("config_toml", ""))
        if not text:
            raise FlexarmError(f"{p}: the result stores no config (attribute config_toml)")
        config = loads(text, source=str(p))
        if overrides:
            raise InvalidConfig("--set applies to a model file, not to a result", "set", overrides)
        _check_same_arm(config, result, p)
    else:
        import tomllib

        if overrides:
            d = apply_overrides(tomllib.loads(p.read_text(encoding="utf-8")), overrides)
            config = from_dict(d, source=str(p), text=p.read_text(encoding="utf-8"))
        else:
            from flexarm.config import load

            config = load(p)
        result = run_config(config)
    if isinstance(config.task, JointMotion):
        motion, motion_end = motion_of_config(config)
    else:
        ds = result.ds
        motion = motion_of_samples(ds.time.values, ds["q"].values)
        motion_end = float(result.motion_end)
    return config, result, motion, motion_end


def _check_same_arm(config: Config, result: Any, path: Path) -> None:
    """Refuse a result whose stored model file describes another arm than its states."""
    n_q = len(config.arm.links)
    n_f = sum(lk.modes for lk in config.arm.links if lk.flexible)
    got = (int(np.shape(result["q"])[1]), int(np.shape(result["phi"])[1]))
    if got != (n_q, n_f):
        raise FlexarmError(
            f"{path}: its stored model file describes an arm of {n_q} joints and {n_f} "
            f"flexural coordinates, but its states have {got[0]} and {got[1]}: the result "
            "belongs to another arm (validate the model file it was run from)"
        )


def file_stem(name: str, index: int) -> str:
    """A link's name as a file name: only its file-name-safe characters (``a/b`` -> ``a_b``).

    A link's name is the user's text; one that keeps nothing safe is ``link<index + 1>``.
    """
    return re.sub(r"[^0-9A-Za-z._-]+", "_", str(name)).strip("._") or f"link{index + 1}"


def plot(comparison: Comparison, out: Path) -> list[Path]:
    """Figures: per flexible link its tip deflection and axial displacement; the EE path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flexarm.plotting import save_figure

    c = comparison
    ref = c.exudyn_refined or c.exudyn
    paths = []
    for col, name in enumerate(c.link_names):
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True, layout="constrained")
        for ax, quantity, label in (
            (axes[0], "tip_w", "tip deflection w(L) [mm]"),
            (axes[1], "tip_u", "axial tip displacement u(L) [mm]"),
        ):
            ax.plot(c.flexarm.time, 1e3 * getattr(c.flexarm, quantity)[:, col], label="flexarm")
            ax.plot(ref.time, 1e3 * getattr(ref, quantity)[:, col], "--", label=ref.label)
            ax.axvline(c.motion_end, color="0.7", lw=0.8)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
        axes[0].legend(loc="best", fontsize=8)
        axes[0].set_title(f"{name}: in the link's joint frame")
        axes[1].set_xlabel("time [s]")
        path = out / f"validate_{file_stem(name, col)}.png"
        save_figure(fig, path, dpi=110)
        plt.close(fig)
        paths.append(path)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5), layout="constrained")
    axes[0].plot(c.flexarm.ee[:, 0], c.flexarm.ee[:, 1], label="flexarm")
    axes[0].plot(ref.ee[:, 0], ref.ee[:, 1], "--", label=ref.label)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("end-effector path")
    axes[1].plot(c.flexarm.time, 1e3 * np.linalg.norm(c.flexarm.ee - ref.ee, axis=1))
    axes[1].set_xlabel("time [s]")
    axes[1].set_ylabel("|ee flexarm - ee Exudyn| [mm]")
    axes[1].grid(True, alpha=0.3)
    path = out / "validate_end_effector.png"
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    paths.append(path)
    return paths


def _fmt(x: float, digits: int = 5) -> str:
    return "-" if not math.isfinite(x) else f"{x:.{digits}g}"


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:+.3f} %"


def write(comparison: Comparison, out: str | Path, figures: bool = True) -> dict[str, Path]:
    """Write validate.csv (metrics), validate.md (the report) and the figures into ``out``."""
    import pandas as pd

    from flexarm._io import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    c = comparison
    paths: dict[str, Path] = {}
    df = pd.DataFrame(c.rows)
    paths["csv"] = atomic_write_text(out / "validate.csv", df.to_csv(index=False))
    figs = plot(c, out) if figures else []
    s = c.settings
    r = s.refined()
    atol_text = f"{s.newton_atol:g} N" if s.newton_atol is not None else f"{ATOL_PER_EA:g} EA"
    lines = [
        "# flexarm against Exudyn",
        "",
        f"Run: `{c.source}`; free vibration after t = {c.motion_end:g} s.",
        "",
        "Exudyn side: every flexible link a chain of 2-D ANCF cable elements (geometrically "
        "exact, extensible) clamped to its joint frame; rigid links as rigid bodies; the "
        "joint angles prescribed through the joints' rotation offsets; generalised-alpha.",
        "",
        "| setting | value |",
        "|---|---|",
        f"| elements per flexible link | {s.elements} (refined: {r.elements}) |",
        f"| time step | {s.step:g} s (refined: {r.step:g} s) |",
        f"| generalised-alpha spectral radius | {s.spectral_radius:g} |",
        f"| Newton | relative tolerance {s.newton_rtol:g}, absolute "
        f"{atol_text}"
        f", {'modified' if s.modified_newton else 'full'} Newton |",
        f"| wall time | {c.exudyn.wall:.1f} s"
        + (f" (refined: {c.exudyn_refined.wall:.1f} s)" if c.exudyn_refined else "")
        + " |",
        "",
        "Errors are (flexarm - Exudyn) / |Exudyn| against the refined Exudyn run; Exudyn's "
        "convergence is (coarse - refined) / |refined|.",
        "",
        "| link | quantity | metric | flexarm | Exudyn | error | Exudyn convergence |",
        "|---|---|---|---|---|---|---|",
    ]
    qn = {"tip_w": "tip deflection", "tip_u": "axial tip displacement", "ee": "path"}
    for row in c.rows:
        unit = row["unit"]
        lines.append(
            f"| {row['link']} | {qn[row['quantity']]} | {row['metric'].replace('_', ' ')} | "
            f"{_fmt(row['flexarm'])} {unit} | {_fmt(row['exudyn'])} {unit} | "
            f"{_pct(row['rel_error'])} | {_pct(row['exudyn_convergence'])} |"
        )
    lines += [
        "",
        f"End effector: flexarm's path stays within {1e3 * c.ee_max_deviation:.3f} mm of Exudyn's.",
        "",
    ]
    if c.damped:
        lines += [
            "**The damping models differ.** flexarm damps every mode by its damping ratio "
            "(modal damping, eq. (8)); Exudyn's cable has stiffness-proportional damping, "
            "matched at each link's first mode, which damps mode k by omega_k / omega_1 "
            "times more. The free amplitudes and decay above compare two damped models; "
            + (
                "the comparison of the same arm and motion without damping, the model check, "
                "follows."
                if c.undamped is not None
                else "for the model check, validate the model file with every "
                "`arm.links[i].damping_ratio=0` (an undamped run)."
            ),
            "",
        ]
    if c.undamped is not None:
        u = c.undamped
        lines += [
            "### Without damping (the model check)",
            "",
            "| link | quantity | metric | flexarm | Exudyn | error |",
            "|---|---|---|---|---|---|",
        ]
        for row in u.rows:
            unit = row["unit"]
            lines.append(
                f"| {row['link']} | {qn[row['quantity']]} | {row['metric'].replace('_', ' ')} | "
                f"{_fmt(row['flexarm'])} {unit} | {_fmt(row['exudyn'])} {unit} | "
                f"{_pct(row['rel_error'])} |"
            )
        lines += ["", f"End effector, undamped: within {1e3 * u.ee_max_deviation:.3f} mm.", ""]
    lines += [
        "",
        "The axial tip displacement of flexarm is the foreshortening -1/2 delta^T S(L) delta "
        "of an inextensible beam; Exudyn's adds the axial stretch (EA finite).",
        "",
    ]
    lines += [f"![{p.stem}]({p.name})" for p in figs]
    paths["md"] = atomic_write_text(out / "validate.md", "\n".join(lines) + "\n")
    for p in figs:
        paths[p.stem] = p
    return paths


def undamped_config(config: Config) -> Config | None:
    """The config with every link's damping ratio 0, or None if none is damped."""
    if not any(lk.flexible and lk.damping_ratio > 0 for lk in config.arm.links):
        return None
    from flexarm.config import from_dict, to_dict

    d = to_dict(config)
    for link in d["arm"]["links"]:
        if "damping_ratio" in link:
            link["damping_ratio"] = 0.0
    return from_dict(d)


def validate(
    source: str | Path,
    elements: int = 8,
    step: float = 1e-3,
    out: str | Path | None = None,
    converge: bool = True,
    overrides: Sequence[str] = (),
    figures: bool = True,
) -> Comparison:
    """``flexarm validate``: compare a run (result or model file) with Exudyn.

    Args:
        source: a result (.nc) or a model file (run first).
        elements: ANCF elements per flexible link.
        step: Exudyn's time step [s].
        out: directory for validate.md, validate.csv and figures (None: write nothing).
        converge: also run Exudyn with elements doubled and the step halved.
        overrides: ``--set`` overrides for a model file.
        figures: write figures.
    """
    _require_exudyn()
    config, result, motion, motion_end = load_run(source, overrides)
    settings = ExudynSettings(elements=elements, step=step)
    comparison = compare(
        config, result, motion, motion_end, settings, converge=converge, source=str(source)
    )
    plain = undamped_config(config)
    if plain is not None and isinstance(config.task, JointMotion):
        # the model check beside the damped comparison: the damping models differ
        from flexarm.runner import run_config

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)
            run_u = run_config(plain)
        comparison.undamped = compare(
            plain, run_u, motion, motion_end, settings, converge=False, source=str(source)
        )
    if out is not None:
        write(comparison, out, figures=figures)
    return comparison


__all__ = [
    "INSTALL_HINT",
    "Comparison",
    "ExudynSettings",
    "Series",
    "compare",
    "dominant_frequency",
    "exudyn_missing",
    "flexarm_series",
    "load_run",
    "motion_of_config",
    "motion_of_samples",
    "node_sensor",
    "run_exudyn",
    "solve",
    "signal_metrics",
    "validate",
    "write",
]

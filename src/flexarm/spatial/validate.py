"""The spatial model against an independent engine: one flexible link, a spatial motion.

One uniform beam (a rectangular section, so that its two bending planes have different
stiffnesses) is clamped to a frame turned by two prescribed joints: ``q_1`` about the base's
y axis, then ``q_2`` about the turned z axis, ``R(t) = Rot_y(q_1) Rot_z(q_2)``.  ``q_2''``
bends the beam in its local x-y plane, ``q_1''`` (seen in the beam's frame as a rotation
about ``[sin q_2, cos q_2, 0]``) in its x-z plane: a spatial prescribed motion that excites
both planes.  Gravity is off.

* **flexarm** (:func:`prescribed_response`): the spatial model (:mod:`flexarm.spatial`) with
  the joint angles imposed; only the flexural equations are integrated,
  ``M_ff delta'' = g_f - h_f - K_ff delta - M_fq q''`` (the flexural rows of
  ``M psi'' + h + K psi = [tau; 0] + g``), with scipy's ``solve_ivp`` at tight tolerances.
  The tip deflection in the beam's undeformed frame is ``v(L)``, ``w(L)`` (and the twist
  ``theta(L)``), linear in the modal coordinates.
* **Exudyn** (:func:`exudyn_response`): the beam is a chain of 3-D ANCF beam elements
  (``ObjectANCFBeam``: shear and cross-section deformable, geometrically exact, extensible;
  nodes ``NodePointSlope23``); its first node is clamped (``GenericJoint``, all six axes)
  to a rigid body whose six coordinates (``NodeRigidBodyRxyz``: position and Tait-Bryan
  angles ``[0, q_1, q_2]``, ``R = Rot_x Rot_y Rot_z``) are prescribed by coordinate
  constraints with offset user functions.  Generalised-alpha, index 3.  The tip deflection
  is the tip node's position relative to the clamped node, rotated into the driven body's
  frame (measured by a sensor, not taken from the prescription).

  Exudyn's Simo-Reissner element (``ObjectBeamGeometricallyExact``, Lie-group nodes) was
  tried first: with Exudyn 1.13.6's implicit integrator its Newton iterations stall (a
  contraction of 0.9997 per iteration on a clamped cantilever) and its first bending
  frequencies come out three times too high; it is not used.

:func:`compare_spatial` compares, per bending plane, the peak, the free-vibration amplitude
(half the peak-to-peak after the motion ends) and the dominant frequency, with the signal
metrics of the planar validation (:func:`flexarm.studies.validate.signal_metrics`), and
checks Exudyn's own convergence (elements doubled and step halved once).  See
docs/spatial-validation.md; ``python -m flexarm.spatial.validate`` reproduces it.
"""

from __future__ import annotations

import math
import time as _time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from flexarm._types import FloatArray
from flexarm.exceptions import FlexarmError, InvalidConfig
from flexarm.spatial.chain import Beam, RigidBody, SpatialArm
from flexarm.spatial.dynamics import terms
from flexarm.studies.validate import (
    ATOL_PER_EA,
    ExudynSettings,
    _rel,
    _require_exudyn,
    node_sensor,
    signal_metrics,
    solve,
)

__all__ = [
    "PLANES",
    "SpatialCase",
    "SpatialComparison",
    "TipSeries",
    "compare_spatial",
    "exudyn_response",
    "mode_convergence",
    "plot_spatial",
    "prescribed_response",
    "rest_to_rest",
]

#: ``t -> (q, q', q'')`` [rad, rad/s, rad/s^2], each (n_q,).
SpatialMotion = Callable[[float], tuple[FloatArray, FloatArray, FloatArray]]

#: The tip deflection components compared: along the beam's local y and z axes.
PLANES = ("v", "w")

#: The default Exudyn discretisation of the spatial case (the refined run doubles it).
DEFAULT_SETTINGS = ExudynSettings(elements=16, step=1e-3)


def rest_to_rest(amplitudes: Sequence[float], durations: Sequence[float]) -> SpatialMotion:
    """Cycloidal rest-to-rest joint motions, one per joint, all starting at ``t = 0``.

    ``q = A (s - sin(2 pi s) / (2 pi))`` with ``s = t / T`` clipped to [0, 1]: ``q'`` and
    ``q''`` are continuous and vanish at both ends (``q''(0) = 0``: the arm starts at rest in
    equilibrium, as Exudyn's index-3 start needs).

    Args:
        amplitudes: the joint travels ``A`` [rad].
        durations: the motion times ``T`` [s], each > 0.

    Returns:
        ``t -> (q, q', q'')``.

    Raises:
        InvalidConfig: the lengths differ or a duration is not positive.
    """
    A = np.asarray(amplitudes, dtype=float)
    T = np.asarray(durations, dtype=float)
    if A.shape != T.shape or A.ndim != 1:
        raise InvalidConfig("amplitudes and durations must be 1-D of one length", "durations",
                            T.tolist())  # fmt: skip
    if not np.all(T > 0):
        raise InvalidConfig("durations must be > 0", "durations", T.tolist())
    two_pi = 2.0 * math.pi

    def motion(t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        s = np.clip(t / T, 0.0, 1.0)
        q = A * (s - np.sin(two_pi * s) / two_pi)
        qd = A / T * (1.0 - np.cos(two_pi * s))
        qdd = A / T**2 * two_pi * np.sin(two_pi * s)
        return q, qd, qdd

    return motion


def _torsion_constant(a: float, b: float) -> float:
    """Saint-Venant torsion constant of an ``a`` x ``b`` rectangle [m^4] (Roark, ``a >= b``)."""
    a, b = max(a, b), min(a, b)
    return a * b**3 * (1.0 / 3.0 - 0.21 * b / a * (1.0 - b**4 / (12.0 * a**4)))


@dataclass(frozen=True)
class SpatialCase:
    """The validation case: a solid rectangular aluminium beam on two prescribed joints.

    The beam lies along the local x axis of the driven frame ``Rot_y(q_1) Rot_z(q_2)``; its
    section is ``width_y`` along local y and ``width_z`` along local z.

    Attributes:
        length: beam length [m].
        width_y: section size along local y [m] (bending along y: ``E I_z``).
        width_z: section size along local z [m] (bending along z: ``E I_y``).
        E: Young's modulus [Pa].
        G: shear modulus [Pa].
        rho: density [kg/m^3].
        amplitudes: travels of ``q_1`` (about y) and ``q_2`` (about z) [rad].
        durations: their motion times [s].
        t_end: simulated time [s].
        dt: output step [s].
        tip_mass: a point mass at the beam's tip [kg] (0: none).
    """

    length: float = 1.0
    width_y: float = 8e-3
    width_z: float = 5e-3
    E: float = 70e9
    G: float = 26e9
    rho: float = 2700.0
    amplitudes: tuple[float, float] = (0.4, 0.5)
    durations: tuple[float, float] = (0.6, 0.53)
    t_end: float = 2.0
    dt: float = 1e-3
    tip_mass: float = 0.0

    @property
    def area(self) -> float:
        """Section area [m^2]."""
        return self.width_y * self.width_z

    @property
    def Iy(self) -> float:  # noqa: N802
        """Second moment about local y (bending along z) [m^4]."""
        return self.width_y * self.width_z**3 / 12.0

    @property
    def Iz(self) -> float:  # noqa: N802
        """Second moment about local z (bending along y) [m^4]."""
        return self.width_z * self.width_y**3 / 12.0

    @property
    def J(self) -> float:  # noqa: N802
        """Torsion constant [m^4]."""
        return _torsion_constant(self.width_y, self.width_z)

    @property
    def rhoA(self) -> float:  # noqa: N802
        """Mass per length [kg/m]."""
        return self.rho * self.area

    @property
    def motion_end(self) -> float:
        """When both joints are at rest again [s]."""
        return float(max(self.durations))

    def motion(self) -> SpatialMotion:
        """The prescribed joint motion ``t -> (q, q', q'')``."""
        return rest_to_rest(self.amplitudes, self.durations)

    def scaled(self, factor: float) -> SpatialCase:
        """The same case with the joint travels times ``factor`` (the linearity check)."""
        a1, a2 = self.amplitudes
        return replace(self, amplitudes=(factor * a1, factor * a2))

    def frequencies(self) -> tuple[float, float]:
        """First clamped-free bending frequencies along y and z [Hz] (Euler-Bernoulli)."""
        beta = 1.8751040687119611
        c = beta**2 / (2.0 * math.pi * self.length**2)
        return (
            c * math.sqrt(self.E * self.Iz / self.rhoA),
            c * math.sqrt(self.E * self.Iy / self.rhoA),
        )

    def arm(self, n_bend: int = 4, n_torsion: int = 0) -> SpatialArm:
        """The spatial arm of flexarm: joints about y and z at the base, the beam on the second.

        Args:
            n_bend: clamped-free bending modes per plane.
            n_torsion: torsion modes (the section is doubly symmetric: the twist does not
                couple with the bending to first order).

        Returns:
            The arm, gravity off; the payload is the tip mass (a point at the deflected tip).
        """
        beam = Beam.clamped_free(
            self.length,
            self.rhoA,
            self.E * self.Iy,
            self.E * self.Iz,
            GJ=self.G * self.J,
            rhoIp=self.rho * (self.Iy + self.Iz),
            n_bend=n_bend,
            n_torsion=n_torsion,
        )
        return SpatialArm(
            axes=np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            R0=np.tile(np.eye(3), (2, 1, 1)),
            p0=np.zeros((2, 3)),
            bodies=(RigidBody(), RigidBody()),
            beams=(None, beam),
            payload=RigidBody(mass=self.tip_mass),
            gravity=np.zeros(3),
        )


#: The second case: a tip mass of about half the beam's, the travels halved, each motion time
#: about 2.5 periods of the lowered first mode it excites (2.42 Hz along z, 3.87 Hz along y).
TIP_MASS_CASE = SpatialCase(
    amplitudes=(0.2, 0.25), durations=(1.04, 0.65), t_end=3.0, tip_mass=0.05
)


@dataclass
class TipSeries:
    """The tip deflection of the flexible link in its undeformed (joint) frame.

    Attributes:
        time: (T,) [s].
        v: deflection along the link's local y [m], (T,).
        w: deflection along local z [m], (T,).
        twist: tip twist about local x [rad], (T,) (zeros without torsion modes).
        u: axial tip displacement [m], (T,) (flexarm: zero, no foreshortening).
        wall: wall-clock time [s].
        label: which engine and settings.
    """

    time: FloatArray
    v: FloatArray
    w: FloatArray
    twist: FloatArray
    u: FloatArray
    wall: float = 0.0
    label: str = ""

    def at(self, t: FloatArray) -> TipSeries:
        """The series linearly interpolated to the times ``t``."""

        def f(y: FloatArray) -> FloatArray:
            return np.interp(t, self.time, y)

        return TipSeries(t, f(self.v), f(self.w), f(self.twist), f(self.u), self.wall, self.label)


def _flexible_link(arm: SpatialArm, link: int | None) -> int:
    flex = [i for i, b in enumerate(arm.beams) if b is not None and b.n]
    if not flex:
        raise InvalidConfig("the arm has no flexible link with modes", "beams", None)
    if link is None:
        return flex[-1]
    if link not in flex:
        raise InvalidConfig(f"link {link} is not a flexible link (those are {flex})", "link",
                            link)  # fmt: skip
    return link


def prescribed_response(
    arm: SpatialArm,
    motion: SpatialMotion,
    t_end: float,
    dt: float,
    link: int | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> TipSeries:
    """The response of flexarm's model to prescribed joint angles: the flexural equations only.

    With ``q(t)`` imposed, the flexural rows of ``M psi'' + h + K psi = [tau; 0] + g`` are
    ``M_ff delta'' = g_f - h_f - K_ff delta - M_fq q''``
    (``M``, ``h``, ``g`` from :func:`flexarm.spatial.dynamics.terms` at every state); they are
    integrated from rest (``delta = delta' = 0``) with ``solve_ivp`` (DOP853).

    Args:
        arm: the spatial arm.
        motion: ``t -> (q, q', q'')``.
        t_end: end time [s].
        dt: output step [s].
        link: the flexible link whose tip is reported (default: the last flexible one).
        rtol: relative tolerance of the integrator.
        atol: absolute tolerance [m, m/s].

    Returns:
        The tip deflection along the link's local y and z, its twist (zero without torsion
        modes) in the link's undeformed frame; ``u`` is zero (the model has no foreshortening).

    Raises:
        FlexarmError: the integration failed.
    """
    i = _flexible_link(arm, link)
    nq, nf = arm.n_q, arm.n_f
    f = slice(nq, nq + nf)

    def rhs(t: float, y: FloatArray) -> FloatArray:
        q, qd, qdd = motion(t)
        d, dd = y[:nf], y[nf:]
        T = terms(arm, np.concatenate((q, d)), np.concatenate((qd, dd)))
        r = T.g[f] - T.h[f] - T.K[f, f] @ d - T.M[f, :nq] @ qdd
        return np.concatenate((dd, np.linalg.solve(T.M[f, f], r)))

    times = np.arange(int(round(t_end / dt)) + 1) * dt
    start = _time.perf_counter()
    sol = solve_ivp(rhs, (0.0, float(times[-1])), np.zeros(2 * nf), method="DOP853",
                    t_eval=times, rtol=rtol, atol=atol)  # fmt: skip
    wall = _time.perf_counter() - start
    if not sol.success:
        raise FlexarmError(f"the flexural integration failed: {sol.message}")
    beam = arm.beams[i]
    assert beam is not None
    o = arm.off[i]
    delta = sol.y[o : o + beam.n]  # (k, T)
    tip = beam.tip[0]  # (component v/w/theta, coordinate)
    n_modes = f"{beam.n_y}+{beam.n_z} bending" + (
        f", {beam.n_torsion} torsion" if beam.n_torsion else ""
    )
    return TipSeries(
        time=sol.t,
        v=tip[0] @ delta,
        w=tip[1] @ delta,
        twist=tip[2] @ delta,
        u=np.zeros(sol.t.size),
        wall=wall,
        label=f"flexarm ({n_modes} modes)",
    )


def exudyn_response(case: SpatialCase, settings: ExudynSettings = DEFAULT_SETTINGS) -> TipSeries:
    """Exudyn's response of the case (see the module docstring), sampled every ``case.dt``.

    Exudyn >= 1.12 deprecates the ``physics*`` names kept here so that older versions still
    work; those DeprecationWarnings are not shown.

    Args:
        case: the beam and the motion.
        settings: elements, step and Newton settings (the planar validation's).

    Returns:
        The tip deflection in the driven frame (measured: the driven body's rotation sensor).

    Raises:
        FlexarmError: Exudyn is missing or its solver failed.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return _exudyn_response(case, settings)


def _exudyn_response(case: SpatialCase, settings: ExudynSettings) -> TipSeries:
    exu = _require_exudyn()
    from exudyn import itemInterface as ei  # noqa: N813

    motion = case.motion()
    L = case.length
    EA = case.E * case.area
    GA = 5.0 / 6.0 * case.G * case.area  # rectangle's shear correction factor
    sec = exu.BeamSection()
    sec.massPerLength = case.rhoA
    sec.stiffnessMatrix = np.diag(
        [EA, GA, GA, case.G * case.J, case.E * case.Iy, case.E * case.Iz]
    ).tolist()
    sec.inertia = (case.rho * np.diag([case.Iy + case.Iz, case.Iy, case.Iz])).tolist()

    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddNode(ei.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    m_ground = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
    # the driven frame: a rigid body whose coordinates [x, y, z, 0, q1, q2] are prescribed
    dnode = mbs.AddNode(ei.NodeRigidBodyRxyz(referenceCoordinates=[0.0] * 6))
    m_drv = 0.1 * case.rhoA * L  # any mass: every coordinate of it is prescribed
    body = mbs.AddObject(
        ei.ObjectRigidBody(
            physicsMass=m_drv,
            physicsInertia=[m_drv * 1e-4] * 3 + [0.0] * 3,
            nodeNumber=dnode,
            visualization=ei.VObjectRigidBody(show=False),
        )
    )

    def joint(j: int) -> Callable[..., float]:
        def uf(mbs_: Any, t: float, item: int, offset: float) -> float:
            return float(motion(t)[0][j])

        return uf

    for k in range(6):
        mk = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=dnode, coordinate=k))
        kwargs: dict[str, Any] = {}
        if k in (4, 5):
            kwargs["offsetUserFunction"] = joint(k - 4)
        mbs.AddObject(
            ei.CoordinateConstraint(
                markerNumbers=[m_ground, mk],
                visualization=ei.VCoordinateConstraint(show=False),
                **kwargs,
            )
        )
    ne = settings.elements
    le = L / ne
    nodes = [
        mbs.AddNode(ei.NodePointSlope23(referenceCoordinates=[k * le, 0, 0, 0, 1, 0, 0, 0, 1]))
        for k in range(ne + 1)
    ]
    for k in range(ne):
        mbs.AddObject(
            ei.ObjectANCFBeam(
                nodeNumbers=[nodes[k], nodes[k + 1]],
                physicsLength=le,
                sectionData=sec,
                visualization=ei.VObjectANCFBeam(show=False),
            )
        )
    if case.tip_mass > 0.0:
        # a point mass pinned (spherical joint) to the tip node
        pnode = mbs.AddNode(ei.NodePoint(referenceCoordinates=[L, 0.0, 0.0]))
        mbs.AddObject(ei.MassPoint(physicsMass=case.tip_mass, nodeNumber=pnode,
                                   visualization=ei.VMassPoint(show=False)))  # fmt: skip
        mbs.AddObject(
            ei.SphericalJoint(
                markerNumbers=[
                    mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=nodes[-1])),
                    mbs.AddMarker(ei.MarkerNodePosition(nodeNumber=pnode)),
                ],
                visualization=ei.VSphericalJoint(show=False),
            )
        )
    m_body = mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=body, localPosition=[0.0, 0.0, 0.0]))
    m_first = mbs.AddMarker(ei.MarkerNodeRigid(nodeNumber=nodes[0]))
    mbs.AddObject(
        ei.GenericJoint(
            markerNumbers=[m_body, m_first],
            constrainedAxes=[1] * 6,
            visualization=ei.VGenericJoint(show=False),
        )
    )
    ovt = exu.OutputVariableType
    s_root = node_sensor(mbs, ei, nodes[0], ovt.Position)
    s_tip = node_sensor(mbs, ei, nodes[-1], ovt.Position)
    s_tip_rot = node_sensor(mbs, ei, nodes[-1], ovt.RotationMatrix)
    s_frame = node_sensor(mbs, ei, dnode, ovt.RotationMatrix)
    mbs.Assemble()

    ss = exu.SimulationSettings()
    steps = int(round(case.t_end / settings.step))
    ti = ss.timeIntegration
    ti.numberOfSteps = steps
    ti.endTime = steps * settings.step
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = settings.spectral_radius
    # the start is at rest with q''(0) = 0; the slope nodes' mass matrix with the clamp is
    # reported singular for the initial accelerations (which are zero anyway)
    ti.generalizedAlpha.computeInitialAccelerations = False
    ti.newton.relativeTolerance = settings.newton_rtol
    atol = settings.newton_atol
    ti.newton.absoluteTolerance = ATOL_PER_EA * EA if atol is None else atol
    ti.newton.useModifiedNewton = settings.modified_newton
    wall = solve(exu, mbs, ss, case.dt)

    def data(s: int) -> FloatArray:
        return np.asarray(mbs.GetSensorStoredData(s), dtype=float)

    root, tip, tip_rot, frame = data(s_root), data(s_tip), data(s_tip_rot), data(s_frame)
    t = root[:, 0]
    R = frame[:, 1:10].reshape(-1, 3, 3)  # row-major rotation matrices, frame -> world
    d = np.einsum("tji,tj->ti", R, tip[:, 1:4] - root[:, 1:4])  # R^T (p_tip - p_root)
    Rt = np.einsum("tji,tjk->tik", R, tip_rot[:, 1:10].reshape(-1, 3, 3))  # R^T R_tip
    twist = 0.5 * (Rt[:, 2, 1] - Rt[:, 1, 2])
    return TipSeries(
        time=t,
        v=d[:, 1],
        w=d[:, 2],
        twist=twist,
        u=d[:, 0] - L,
        wall=wall,
        label=f"Exudyn ({ne} ANCF beam elements, h = {settings.step:g} s)",
    )


@dataclass
class SpatialComparison:
    """flexarm against Exudyn on the spatial case, per bending plane and metric.

    Attributes:
        rows: one dict per plane (``v``: along local y, ``w``: along local z) and metric
            (``peak``, ``free_amplitude``, ``frequency``): ``flexarm``, ``exudyn`` (the refined
            run if there is one), ``rel_error`` ((flexarm - Exudyn) / |Exudyn|),
            ``exudyn_coarse``, ``exudyn_convergence`` ((coarse - refined) / |refined|).
        flexarm: flexarm's series.
        exudyn: Exudyn's series at the given settings.
        exudyn_refined: elements doubled, step halved (or None).
        case: the case.
        settings: Exudyn's settings.
        n_bend: flexarm's bending modes per plane.
    """

    rows: list[dict[str, Any]]
    flexarm: TipSeries
    exudyn: TipSeries
    exudyn_refined: TipSeries | None
    case: SpatialCase
    settings: ExudynSettings
    n_bend: int
    notes: list[str] = field(default_factory=list)

    def row(self, plane: str, metric: str) -> dict[str, Any]:
        """The row of one plane's metric."""
        for r in self.rows:
            if (r["plane"], r["metric"]) == (plane, metric):
                return r
        raise KeyError((plane, metric))

    def table(self) -> str:
        """The rows as a Markdown table (deflections in mm, frequencies in Hz)."""
        lines = [
            "| plane | metric | flexarm | Exudyn (refined) | error | Exudyn coarse | "
            "Exudyn convergence |",
            "|---|---|---|---|---|---|---|",
        ]
        plane_name = {"v": "v (local y)", "w": "w (local z)"}
        for r in self.rows:
            scale, unit = (1.0, "Hz") if r["metric"] == "frequency" else (1e3, "mm")
            lines.append(
                f"| {plane_name[r['plane']]} | {r['metric'].replace('_', ' ')} | "
                f"{scale * r['flexarm']:.5g} {unit} | {scale * r['exudyn']:.5g} {unit} | "
                f"{_pct(r['rel_error'])} | {scale * r['exudyn_coarse']:.5g} {unit} | "
                f"{_pct(r['exudyn_convergence'])} |"
            )
        return "\n".join(lines)


def _pct(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{100 * x:+.3f} %"


def _metrics(s: TipSeries, plane: str, motion_end: float) -> dict[str, float]:
    return signal_metrics(s.time, getattr(s, plane), motion_end)


def compare_spatial(
    case: SpatialCase | None = None,
    n_bend: int = 4,
    settings: ExudynSettings = DEFAULT_SETTINGS,
    converge: bool = True,
    n_torsion: int = 0,
) -> SpatialComparison:
    """Run both engines on the case and compare the tip deflection in both planes.

    Args:
        case: the case (default :class:`SpatialCase`).
        n_bend: flexarm's clamped-free bending modes per plane.
        settings: Exudyn's settings.
        converge: also run Exudyn with elements doubled and the step halved (the reference).
        n_torsion: flexarm's torsion modes.

    Returns:
        The comparison.
    """
    case = case or SpatialCase()
    fx = prescribed_response(case.arm(n_bend, n_torsion), case.motion(), case.t_end, case.dt)
    t = fx.time
    ex = exudyn_response(case, settings).at(t)
    exr = exudyn_response(case, settings.refined()).at(t) if converge else None
    ref = exr if exr is not None else ex
    rows: list[dict[str, Any]] = []
    for plane in PLANES:
        mf = _metrics(fx, plane, case.motion_end)
        me = _metrics(ref, plane, case.motion_end)
        mc = _metrics(ex, plane, case.motion_end) if exr is not None else None
        for metric in ("peak", "free_amplitude", "frequency"):
            rows.append(
                {
                    "plane": plane,
                    "metric": metric,
                    "flexarm": mf[metric],
                    "exudyn": me[metric],
                    "rel_error": _rel(mf[metric], me[metric]),
                    "exudyn_coarse": mc[metric] if mc else math.nan,
                    "exudyn_convergence": _rel(mc[metric], me[metric]) if mc else math.nan,
                }
            )
    return SpatialComparison(rows, fx, ex, exr, case, settings, n_bend)


def mode_convergence(
    case: SpatialCase | None = None, n_bends: Sequence[int] = (1, 2, 3, 4, 5)
) -> list[dict[str, Any]]:
    """The metrics of flexarm's model per plane for a growing number of bending modes per plane.

    Args:
        case: the case (default :class:`SpatialCase`).
        n_bends: the numbers of modes per plane to run.

    Returns:
        One dict per ``n_bend``: ``n_bend``, ``wall`` [s] and, per plane ``p`` and metric
        ``m``, the value ``"{p}_{m}"``.
    """
    case = case or SpatialCase()
    out = []
    for nb in n_bends:
        s = prescribed_response(case.arm(nb), case.motion(), case.t_end, case.dt)
        row: dict[str, Any] = {"n_bend": nb, "wall": s.wall}
        for plane in PLANES:
            for k, v in _metrics(s, plane, case.motion_end).items():
                row[f"{plane}_{k}"] = v
        out.append(row)
    return out


def plot_spatial(comparison: SpatialComparison, path: str | Path, dpi: int = 90) -> Path:
    """Tip deflection in both planes, both engines, against time; saved to ``path``.

    Args:
        comparison: the comparison.
        path: the image file.
        dpi: its resolution.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = comparison
    ref = c.exudyn_refined or c.exudyn
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True, layout="constrained")
    for ax, plane, label in (
        (axes[0], "v", "v(L), along local y [mm]"),
        (axes[1], "w", "w(L), along local z [mm]"),
    ):
        ax.plot(c.flexarm.time, 1e3 * getattr(c.flexarm, plane), lw=1.4, label=c.flexarm.label)
        ax.plot(ref.time, 1e3 * getattr(ref, plane), "--", lw=1.1, label=ref.label)
        ax.axvline(c.case.motion_end, color="0.7", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("tip deflection in the link's undeformed frame")
    axes[1].set_xlabel("time [s]")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Print the comparison, the mode convergence and the half-rate check; save the figure.

    ``python -m flexarm.spatial.validate [--figure PATH] [--n-bend N] [--tip-mass]
    [--modes N ...] [--no-half]``.
    """
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else "")
    parser.add_argument("--figure", type=Path, default=None, help="save the figure here")
    parser.add_argument("--n-bend", type=int, default=4, help="flexarm's modes per plane")
    parser.add_argument("--tip-mass", action="store_true", help="the tip-mass case instead")
    parser.add_argument("--modes", type=int, nargs="*", default=[1, 2, 3, 4, 5],
                        help="modes per plane of the mode study")  # fmt: skip
    parser.add_argument("--no-half", action="store_true", help="skip the half-rate check")
    args = parser.parse_args(argv)
    case = TIP_MASS_CASE if args.tip_mass else SpatialCase()
    f_y, f_z = case.frequencies()
    bare = " of the bare beam" if case.tip_mass else ""
    print(f"first bending frequencies{bare} (Euler-Bernoulli): {f_y:.4f} Hz (y), {f_z:.4f} Hz (z)")
    c = compare_spatial(case, n_bend=args.n_bend)
    print(c.table())
    print(f"walls: flexarm {c.flexarm.wall:.1f} s, Exudyn {c.exudyn.wall:.1f} s, refined "
          f"{c.exudyn_refined.wall if c.exudyn_refined else math.nan:.1f} s")  # fmt: skip
    print("\nflexarm, modes per plane:")
    for row in mode_convergence(case, args.modes):
        print(
            f"  {row['n_bend']}: v peak {1e3 * row['v_peak']:.5f} mm, free "
            f"{1e3 * row['v_free_amplitude']:.5f} mm; w peak {1e3 * row['w_peak']:.5f} mm, "
            f"free {1e3 * row['w_free_amplitude']:.5f} mm"
        )
    # an effect that grows with the joint rates squared drops about four times when the travels
    # are halved (same timing, half the rates): the check of what the model still lacks
    half = None
    if not args.no_half:
        half = compare_spatial(case.scaled(0.5), args.n_bend, DEFAULT_SETTINGS.refined(), False)
        print("\ntravels halved (rates halved), against Exudyn refined:")
    for r in half.rows if half is not None else []:
        if r["metric"] != "frequency":
            print(f"  {r['plane']} {r['metric']}: {1e3 * r['flexarm']:.5g} mm against "
                  f"{1e3 * r['exudyn']:.5g} mm, error {_pct(r['rel_error'])}")  # fmt: skip
    if args.figure is not None:
        print(f"figure: {plot_spatial(c, args.figure)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The spatial dynamics against sympy's Kane's method (``sympy.physics.mechanics.KanesMethod``).

One revolute joint about a tilted axis (neither vertical nor in a coordinate plane), at a
fixed offset and rotation from the base, turns a body with a rigid part and a beam bending in
both planes and twisting (one mode each); a payload sits at the beam's deflected, rotated tip.
sympy builds the same system from its frames and points (the beam as a body per Gauss node: its
mass at the deflected point, its section's rotary inertia about the beam axis), independently of
:mod:`flexarm.spatial.dynamics`'s recursion, and gives ``M`` and the forcing; flexarm's ``M``
and ``-(h - g)`` agree with them at random states to 1e-9.  Two Gauss nodes on both sides keep
sympy's part to a few seconds (the nodes enter both models as the same sum, so more of them
would test nothing more).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.spatial import Beam, RigidBody, SpatialArm
from flexarm.spatial import dynamics as sd

sp = pytest.importorskip("sympy")
me = pytest.importorskip("sympy.physics.mechanics")

N_QUAD = 2  # Gauss nodes along the beam (the same rule on both sides)


def _arm(torsion: int) -> SpatialArm:
    beam = Beam.clamped_free(0.6, 0.9, EIy=40.0, EIz=25.0, GJ=8.0, rhoIp=3e-4, n_bend=1,
                             n_torsion=torsion)  # fmt: skip
    # the sympy derivation has no foreshortening (u = 0): the brute-force energy test of
    # tests/test_spatial.py checks it
    beam = Beam(beam.L, beam.rhoA, beam.EIy, beam.EIz, beam.GJ, beam.rhoIp, beam.modes_y,
                beam.modes_z, beam.n_torsion, n_quad=N_QUAD, stiffening=False)  # fmt: skip
    axis = np.array([0.3, -0.5, 0.8])
    c, s = math.cos(0.4), math.sin(0.4)
    R0 = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # a fixed turn about y
    return SpatialArm(
        axes=(axis / np.linalg.norm(axis))[None],
        R0=R0[None],
        p0=np.array([[0.05, -0.02, 0.1]]),
        bodies=(RigidBody(1.2, np.array([0.03, 0.02, -0.01]), np.diag([0.004, 0.006, 0.005])),),
        beams=(beam,),
        payload=RigidBody(0.4, np.array([0.04, -0.03, 0.02]), np.diag([1e-3, 1.5e-3, 2e-3])),
        gravity=np.array([0.5, -1.0, -9.81]),
    )


def _kane(arm: SpatialArm):
    """``M`` and the forcing of Kane's equations, lambdified in (psi, psid)."""
    beam = arm.beams[0]
    torsion = beam.n_torsion == 1
    q, d1, d2, d3 = me.dynamicsymbols("q d1 d2 d3")
    coords = [q, d1, d2, d3] if torsion else [q, d1, d2]
    u = me.dynamicsymbols(f"u0:{len(coords)}")
    Nf = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(Nf, 0)
    F0 = me.ReferenceFrame("F0")
    F0.orient_explicit(Nf, sp.Matrix(arm.R0[0]))  # F0.x, .y, .z: the columns of R0 in N
    a = arm.axes[0]
    axis = a[0] * F0.x + a[1] * F0.y + a[2] * F0.z
    B = F0.orientnew("B", "Axis", [q, axis])
    p0 = arm.p0[0]
    J = O.locatenew("J", p0[0] * Nf.x + p0[1] * Nf.y + p0[2] * Nf.z)
    g = arm.gravity
    gvec = g[0] * Nf.x + g[1] * Nf.y + g[2] * Nf.z
    bodies, loads = [], []

    def rigid(frame, origin, body, name):
        P = origin.locatenew(name + "c", body.com[0] * frame.x + body.com[1] * frame.y
                             + body.com[2] * frame.z)  # fmt: skip
        P.set_vel(Nf, P.pos_from(O).dt(Nf))
        I = body.inertia
        dyad = sum(
            (I[i, j] * (fi | fj) for i, fi in enumerate((frame.x, frame.y, frame.z))
             for j, fj in enumerate((frame.x, frame.y, frame.z))),
            0 * (frame.x | frame.x),
        )  # fmt: skip
        bodies.append(me.RigidBody(name, P, frame, body.mass, (dyad, P)))
        loads.append((P, body.mass * gvec))

    rigid(B, J, arm.bodies[0], "body")
    S = beam.shapes  # (deriv, component, coordinate, node)
    for k, (x, w) in enumerate(zip(beam.x, beam.w, strict=True)):
        fy, fz = S[0, 0, 0, k], S[0, 1, 1, k]
        P = J.locatenew(f"p{k}", x * B.x + fy * d1 * B.y + fz * d2 * B.z)
        P.set_vel(Nf, P.pos_from(O).dt(Nf))
        loads.append((P, beam.rhoA * w * gvec))
        # the slice: its mass at the deflected point and its section's rotary inertia about
        # the beam axis, turning with the twist (one body: T = m v^2 / 2 + omega . I omega / 2)
        Sec = B.orientnew(f"s{k}", "Axis", [S[0, 2, 2, k] * d3, B.x]) if torsion else B
        rotor = (beam.rhoIp * w * (Sec.x | Sec.x), P)
        bodies.append(me.RigidBody(f"r{k}", P, Sec, beam.rhoA * w, rotor))
    T = beam.tip  # (deriv, component, coordinate)
    tip = J.locatenew("tip", beam.L * B.x + T[0, 0, 0] * d1 * B.y + T[0, 1, 1] * d2 * B.z)
    Tz = B.orientnew("Tz", "Axis", [T[1, 0, 0] * d1, B.z])
    Ty = Tz.orientnew("Ty", "Axis", [-T[1, 1, 1] * d2, Tz.y])
    Tx = Ty.orientnew("Tx", "Axis", [T[0, 2, 2] * d3, Ty.x]) if torsion else Ty
    rigid(Tx, tip, arm.payload, "payload")
    kd = [c.diff() - ui for c, ui in zip(coords, u, strict=True)]
    kane = me.KanesMethod(Nf, q_ind=coords, u_ind=u, kd_eqs=kd)
    kane.kanes_equations(bodies, loads)
    sub = {c.diff(): ui for c, ui in zip(coords, u, strict=True)}
    Mexpr = me.msubs(kane.mass_matrix, sub)
    fexpr = me.msubs(kane.forcing, sub)
    args = [*coords, *u]
    return sp.lambdify(args, Mexpr, "numpy", cse=True), sp.lambdify(args, fexpr, "numpy", cse=True)


@pytest.mark.slow  # sympy's derivation: about 10 s of CPU
def test_the_spatial_dynamics_are_kanes_method_in_sympy():
    """M and -(h - g) at 5 random states against KanesMethod's mass matrix and forcing (the
    joint, one bending mode per plane and one torsion mode: 4 coordinates): to 1e-9."""
    arm = _arm(torsion=1)
    Mf, ff = _kane(arm)
    rng = np.random.default_rng(9)
    worst = 0.0
    for _ in range(5):
        psi = np.concatenate([rng.uniform(-math.pi, math.pi, 1), 0.05 * rng.normal(size=arm.n_f)])
        psid = rng.normal(size=arm.n)
        t = sd.terms(arm, psi, psid)
        M_ref = np.array(Mf(*psi, *psid), dtype=float)
        f_ref = np.array(ff(*psi, *psid), dtype=float).ravel()
        scale_f = max(np.max(np.abs(f_ref)), 1e-300)
        worst = max(
            worst,
            float(np.max(np.abs(t.M - M_ref)) / np.max(np.abs(M_ref))),
            float(np.max(np.abs(-(t.h - t.g) - f_ref)) / scale_f),
        )
    assert worst < 1e-9, worst

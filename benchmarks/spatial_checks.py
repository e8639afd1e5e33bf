"""The spatial core's checks (tests/test_spatial*.py) with their measured errors printed.

    PYTHONPATH=src FLEXARM_JIT=0 python benchmarks/spatial_checks.py

Runs what the tests assert and prints the worst relative error of each (docs/spatial.md
quotes them): the rigid 7-DoF arm against Pinocchio, the locked cantilever's frequencies,
energy drift in free motion, the work identity, planar arms against the planar model, the
sympy KanesMethod reference; then the 7-DoF arm's locked frequencies and the cost of one
evaluation of M, h and g.  Needs pinocchio, yourdfpy and sympy; about 30 s.
"""

# ruff: noqa: E402, E501, E741, N816, B007, B023, UP031, I001
from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
os.chdir(ROOT)

import numpy as np
import test_spatial as ts
import test_spatial_sympy as tsy
from scipy.integrate import solve_ivp
from scipy.linalg import eigh

import flexarm.config as cfg
from flexarm.beam import clamped_free_roots
from flexarm.spatial import Beam, RigidBody, SpatialArm, from_planar
from flexarm.spatial import dynamics as sd
from flexarm.spatial.urdf import import_spatial_urdf

rel = ts._rel
rigid = import_spatial_urdf(ts.SEVEN)
flex = import_spatial_urdf(ts.SEVEN, flexible=ts.FLEX)
rng = np.random.default_rng(11)
worst = np.zeros(8)
for _ in range(20):
    q = rng.uniform(-math.pi, math.pi, 7)
    v = rng.normal(scale=2.0, size=7)
    M, h, g, tip, J = ts._pinocchio(q, v)
    t = sd.terms(rigid, q, v)
    z = np.zeros(flex.n_f)
    tf = sd.terms(flex, np.concatenate([q, z]), np.concatenate([v, z]))
    worst = np.maximum(
        worst,
        [
            rel(t.M, M),
            rel(t.h, h),
            rel(t.g, g),
            rel(tf.M[:7, :7], M),
            rel(tf.h[:7], h),
            rel(tf.g[:7], g),
            rel(sd.forward_kinematics(rigid, q).tip, tip),
            rel(sd.jacobian(rigid, q), J),
        ],
    )
print("pinocchio M h g | flex(delta=0) M h g | tip J:", ["%.1e" % w for w in worst])
# frequencies
E, G, rho = 70e9, 26e9, 2700.0
b, hh, L = 0.02, 0.008, 0.7
A, Iz, Iy = b * hh, hh * b**3 / 12, b * hh**3 / 12
Jt = 0.5 * (Iy + Iz)
beam = Beam.clamped_free(L, rho * A, E * Iy, E * Iz, G * Jt, rho * (Iy + Iz), 4, 3)
arm = SpatialArm(
    np.array([[0, 0, 1.0]]),
    np.eye(3)[None],
    np.zeros((1, 3)),
    (RigidBody(),),
    (beam,),
    gravity=np.zeros(3),
)
M = sd.mass_matrix(arm, np.zeros(arm.n))[1:, 1:]
K = arm.stiffness()[1:, 1:]
z = clamped_free_roots(4)
ex = {
    "y": z**2 * math.sqrt(E * Iz / (rho * A * L**4)),
    "z": z**2 * math.sqrt(E * Iy / (rho * A * L**4)),
    "t": (2 * np.arange(1, 4) - 1) * math.pi / (2 * L) * math.sqrt(G * Jt / (rho * (Iy + Iz))),
}
for key, s in {"y": slice(0, 4), "z": slice(4, 8), "t": slice(8, 11)}.items():
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M[s, s], K[s, s])).real))
    print("freq", key, (w / 2 / np.pi).round(2), "Hz; rel err %.1e" % rel(w, ex[key]))
# seven-dof locked frequencies of the tubes (info)
# energy
for grav in ((0, 0, 0), (0, 0, -9.81)):
    a = ts._soft_arm(grav, n_bend=1)
    rng = np.random.default_rng(2)
    p0, v0 = ts._state(a, rng, 0.01)
    n = a.n

    def rhs(_t, y):
        t = sd.terms(a, y[:n], y[n:])
        return np.concatenate([y[n:], np.linalg.solve(t.M, -(t.h - t.g + t.K @ y[:n]))])

    sol = solve_ivp(rhs, (0, 0.5), np.concatenate([p0, v0]), method="DOP853", rtol=1e-9, atol=1e-11)
    E0, E1 = (sd.total_energy(a, y[:n], y[n:]) for y in sol.y.T[[0, -1]])
    sc = sd.kinetic_energy(a, p0, v0) + 0.5 * p0 @ a.stiffness() @ p0
    print("energy", grav, "nfev", sol.nfev, "drift/(T0+U0) %.1e" % (abs(E1 - E0) / sc))
# work identity
rng = np.random.default_rng(5)
wi = 0
for a in (flex, ts._soft_arm()):
    for _ in range(5):
        psi, psid = ts._state(a, rng, 0.02)
        eps = 1e-6
        Md = (sd.mass_matrix(a, psi + eps * psid) - sd.mass_matrix(a, psi - eps * psid)) / (2 * eps)
        lhs = psid @ Md @ psid
        rhs_ = 2 * psid @ sd.terms(a, psi, psid).h
        wi = max(wi, abs(lhs - rhs_) / abs(rhs_))
print("work identity %.1e" % wi)
# planar
env = dict(os.environ, FLEXARM_JIT="0")
res = subprocess.run(
    [sys.executable, "-c", ts._PLANAR, os.getcwd()],
    capture_output=True,
    text=True,
    env=env,
    check=True,
)
for key, rows in json.loads(res.stdout).items():
    name, stiff = key.split(":")
    c = cfg.load(f"examples/{name}.toml")
    a = from_planar(dataclasses.replace(c.arm, stiffening=stiff == "1", gravity=(0.3, -9.81)))
    w = 0
    for psi, psid, M, h, g, K, T, V in rows:
        t = sd.terms(a, psi, psid)
        w = max(
            w,
            rel(t.M, np.array(M)),
            rel(t.h, np.array(h)),
            rel(t.g, np.array(g)),
            abs(sd.kinetic_energy(a, psi, psid) - T) / abs(T),
            abs(sd.potential_energy(a, psi) - V) / abs(V),
        )
    print("planar", name, "stiffening" if stiff == "1" else "no stiffening", "%.1e" % w)
# sympy
a = tsy._arm(1)
Mf, ff = tsy._kane(a)
rng = np.random.default_rng(9)
w = 0
for _ in range(5):
    psi = np.concatenate([rng.uniform(-math.pi, math.pi, 1), 0.05 * rng.normal(size=a.n_f)])
    psid = rng.normal(size=a.n)
    t = sd.terms(a, psi, psid)
    Mr = np.array(Mf(*psi, *psid), float)
    fr = np.array(ff(*psi, *psid), float).ravel()
    w = max(w, rel(t.M, Mr), rel(-(t.h - t.g), fr))
print("sympy KanesMethod %.1e" % w)
M0 = sd.mass_matrix(flex, np.zeros(flex.n))
K0 = flex.stiffness()
print(
    "seven_dof.urdf, flexible, joints locked at q = 0: frequencies [Hz]",
    (np.sqrt(eigh(K0[7:, 7:], M0[7:, 7:], eigvals_only=True)) / 2 / np.pi).round(0),
)
for a, nm in ((rigid, "rigid 7"), (flex, "flex 7+10")):
    psi = np.zeros(a.n)
    t0 = time.process_time()
    [sd.terms(a, psi, psi) for _ in range(200)]
    print(nm, "terms ms %.2f" % ((time.process_time() - t0) / 200 * 1e3))

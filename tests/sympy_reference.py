"""Independent symbolic reference for the flexible planar chain (sympy KanesMethod).

This module derives the equations of motion of a planar chain of rigid and/or
flexible (assumed-modes) links with ``sympy.physics.mechanics.KanesMethod``.  It
is deliberately independent of the ``flexarm`` kernels and is used only as
ground truth in tests.

Model (all angles absolute from the base x axis)
-------------------------------------------------
* Joint ``i`` sits at ``O_i`` (``O_1`` = origin).  Link ``i`` has length ``L_i``
  and mass per length ``rhoA_i`` (a line of mass, no rotary cross-section
  inertia).  A flexible link carries ``n_i`` assumed modes,
  ``w_i(x) = phi_i(x) . delta_i``.
* ``theta_i = sum_{k<=i} q_k + sum_{k<i} alpha_k`` with
  ``alpha_k = dphi_k(L_k) . delta_k`` (tip slope of flexible link ``k``).
* ``r_i(x) = O_i + R(theta_i) [x + u_i(x), w_i(x)]``,
  ``u_i(x) = -1/2 delta_i^T S_i(x) delta_i``, ``S_i(x) = int_0^x dphi dphi^T``.
  ``stiffening=False`` sets ``u = 0``.  ``O_{i+1} = r_i(L_i)``.
* ``truncation="quadratic"`` (flexarm's default): each flexible link's own particles keep
  their kinetic energy to second order in that link's deflection.  With ``v`` the particle's
  velocity split by powers of the link's own ``(delta, delta')``, the dropped part is
  ``1/2 m (2 v1 . v2 + |v2|^2) = 1/2 m (2 theta' (w' u - w u') + u'^2 + theta'^2 u^2)``
  (primes on ``u, w`` are time derivatives here), and its Lagrange equations are subtracted
  from KanesMethod's.  ``"kinetic-quartic"`` keeps the particles' kinetic energy whole.
* Hub ``i``: point mass ``hub_mass`` at ``O_i`` plus rotary inertia
  ``hub_inertia`` rotating with ``theta_i``.  Payload: point mass at ``O_{n+1}``
  plus rotary inertia rotating with ``theta_n + alpha_n``.
* Coordinates ``psi = [q_1..q_n, delta_(first flexible link), delta_(next), ...]``,
  speeds ``psi_dot``.

Each beam is discretised by Gauss-Legendre particles (``n_particles`` per link),
so ``M`` and ``h`` are exactly the Gauss-quadrature versions of the continuous
beam integrals.

Sign conventions
----------------
``M(psi) psi_ddot + h(psi, psi_dot) = Q_gravity(psi) + Q_active``.
``h`` is ``-forcing`` of KanesMethod with gravity switched off (so e.g. for a
rigid 2R arm ``h_2 = +m2 L1 lc2 sin(q2) q1dot^2``); ``Q_gravity`` is the
generalized gravity force (``= -dV/dpsi``), i.e. it sits on the right-hand side.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp
from sympy.physics import mechanics as me

__all__ = ["RefLink", "Reference", "build_reference"]

_N_S_QUAD = 30  # Gauss points for S(x) = int_0^x dphi dphi^T


@dataclass(frozen=True)
class RefLink:
    """One link of the reference chain (rigid if ``n_modes == 0``)."""

    L: float
    rhoA: float
    n_modes: int = 0
    phi: Callable | None = None
    dphi: Callable | None = None
    hub_mass: float = 0.0
    hub_inertia: float = 0.0


# --------------------------------------------------------------------------- #
# numeric preprocessing of the mode shapes
# --------------------------------------------------------------------------- #
def _gauss(a: float, b: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    xi, wi = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * (xi + 1.0) + a, 0.5 * (b - a) * wi


def _S_of(dphi: Callable, x: float, n_modes: int) -> np.ndarray:
    """S(x) = int_0^x dphi(s) dphi(s)^T ds by Gauss quadrature."""
    S = np.zeros((n_modes, n_modes))
    if x <= 0.0:
        return S
    s, w = _gauss(0.0, x, _N_S_QUAD)
    for sk, wk in zip(s, w, strict=True):
        d = np.asarray(dphi(float(sk)), dtype=float).reshape(n_modes)
        S += wk * np.outer(d, d)
    return S


def _link_data(link: RefLink, n_particles: int) -> tuple:
    """Hashable numeric description of one link (nodes, weights, phi, S, ...)."""
    x, w = _gauss(0.0, float(link.L), n_particles)
    nm = int(link.n_modes)
    if nm == 0:
        phi_n = S_n = phi_L = S_L = dphi_L = ()
    else:
        if link.phi is None or link.dphi is None:
            raise ValueError("flexible RefLink needs phi and dphi callables")

        def vec(f, xx):
            return tuple(float(v) for v in np.asarray(f(float(xx)), dtype=float).reshape(nm))

        def mat(S):
            return tuple(tuple(float(v) for v in row) for row in S)

        phi_n = tuple(vec(link.phi, xk) for xk in x)
        S_n = tuple(mat(_S_of(link.dphi, float(xk), nm)) for xk in x)
        phi_L = vec(link.phi, link.L)
        dphi_L = vec(link.dphi, link.L)
        S_L = mat(_S_of(link.dphi, float(link.L), nm))
    return (
        float(link.L),
        float(link.rhoA),
        nm,
        tuple(float(v) for v in x),
        tuple(float(v) for v in w),
        phi_n,
        S_n,
        phi_L,
        S_L,
        dphi_L,
        float(link.hub_mass),
        float(link.hub_inertia),
    )


# --------------------------------------------------------------------------- #
# symbolic build (cached on the numeric description)
# --------------------------------------------------------------------------- #
def _dot(c, d) -> sp.Expr:
    return sp.Add(*[sp.Float(ci) * di for ci, di in zip(c, d, strict=True) if ci != 0.0])


def _quad(S, d) -> sp.Expr:
    n = len(d)
    terms = []
    for a in range(n):
        for b in range(n):
            if S[a][b] != 0.0:
                terms.append(sp.Float(S[a][b]) * d[a] * d[b])
    return sp.Add(*terms)


@functools.lru_cache(maxsize=32)
def _build(
    data: tuple,
    payload_mass: float,
    payload_inertia: float,
    stiffening: bool,
    truncation: str = "quadratic",
):
    t = me.dynamicsymbols._t
    n = len(data)
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    gx, gy = sp.symbols("g_x g_y")

    q = list(me.dynamicsymbols(f"q1:{n + 1}"))
    deltas: list[list] = []
    for i, ld in enumerate(data):
        nm = ld[2]
        deltas.append(list(me.dynamicsymbols(f"d{i + 1}_1:{nm + 1}")) if nm else [])
    coords = q + [d for dl in deltas for d in dl]
    speeds = list(me.dynamicsymbols(f"u1:{len(coords) + 1}"))
    kd = [c.diff(t) - s for c, s in zip(coords, speeds, strict=True)]

    bodies = []
    loads = []
    masses: list[float] = []
    positions: list[tuple] = []  # (x_expr, y_expr)
    rot_inertias: list[float] = []
    rot_angles: list = []

    def add_point_mass(name, m, xy, inertia=0.0, angle=None):
        if m == 0.0 and inertia == 0.0:
            return
        P = me.Point(name)
        vec = xy[0] * N.x + xy[1] * N.y
        P.set_pos(O, vec)
        P.set_vel(N, vec.dt(N))
        if inertia != 0.0:
            A = N.orientnew(name + "_frame", "Axis", (angle, N.z))
            body = me.RigidBody(
                name + "_body", P, A, sp.Float(m), (sp.Float(inertia) * me.outer(A.z, A.z), P)
            )
            rot_inertias.append(inertia)
            rot_angles.append(angle)
        else:
            body = me.Particle(name + "_particle", P, sp.Float(m))
        bodies.append(body)
        if m != 0.0:
            loads.append((P, sp.Float(m) * (gx * N.x + gy * N.y)))
            masses.append(m)
            positions.append(xy)

    Ox, Oy = sp.Integer(0), sp.Integer(0)
    theta = sp.Integer(0)
    alpha_prev = sp.Integer(0)
    dropped = sp.Integer(0)  # the kinetic energy beyond second order in each link's own delta
    for i, ld in enumerate(data):
        L, rhoA, nm, xs, ws, phi_n, S_n, phi_L, S_L, dphi_L, mh, Ih = ld
        d = deltas[i]
        theta = theta + q[i] + alpha_prev
        if nm and stiffening and truncation == "quadratic":
            thd = theta.diff(t)
            dd = [di.diff(t) for di in d]
            for xk, wk, phik, Sk in zip(xs, ws, phi_n, S_n, strict=True):
                del xk
                u_k = -sp.Rational(1, 2) * _quad(Sk, d)
                ud_k = -sp.Add(
                    *[sp.Float(Sk[a][b]) * d[a] * dd[b] for a in range(nm) for b in range(nm)]
                )
                w_k = _dot(phik, d)
                wd_k = _dot(phik, dd)
                dropped += sp.Float(rhoA * wk / 2.0) * (
                    2 * thd * (wd_k * u_k - w_k * ud_k) + ud_k**2 + thd**2 * u_k**2
                )
        c, s = sp.cos(theta), sp.sin(theta)
        if mh != 0.0 or Ih != 0.0:
            add_point_mass(f"H{i + 1}", mh, (Ox, Oy), Ih, theta)

        def r(xk, phik, Sk, Ox=Ox, Oy=Oy, c=c, s=s, d=d, nm=nm):
            ax = sp.Float(xk)
            wv = sp.Integer(0)
            if nm:
                wv = _dot(phik, d)
                if stiffening:
                    ax = ax - sp.Rational(1, 2) * _quad(Sk, d)
            return (Ox + c * ax - s * wv, Oy + s * ax + c * wv)

        for k, (xk, wk) in enumerate(zip(xs, ws, strict=True)):
            phik = phi_n[k] if nm else None
            Sk = S_n[k] if nm else None
            add_point_mass(f"P{i + 1}_{k + 1}", rhoA * wk, r(xk, phik, Sk))
        Ox, Oy = r(L, phi_L if nm else None, S_L if nm else None)
        alpha_prev = _dot(dphi_L, d) if nm else sp.Integer(0)

    if payload_mass != 0.0 or payload_inertia != 0.0:
        add_point_mass("PL", payload_mass, (Ox, Oy), payload_inertia, theta + alpha_prev)

    kane = me.KanesMethod(N, q_ind=coords, u_ind=speeds, kd_eqs=kd)
    kane.kanes_equations(bodies, loads)
    MM = kane.mass_matrix
    F = kane.forcing
    T = me.kinetic_energy(N, *bodies)
    # replace time functions by plain symbols for lambdify
    qs = sp.symbols(f"psi0:{len(coords)}")
    us = sp.symbols(f"dpsi0:{len(coords)}")
    rep = {}
    for c_, s_, _qq, uu in zip(coords, speeds, qs, us, strict=True):
        rep[c_.diff(t)] = uu
        rep[s_] = uu
    rep2 = {c_: qq for c_, qq in zip(coords, qs, strict=True)}

    def plain(e):
        return sp.sympify(e).xreplace(rep).xreplace(rep2)

    MM_p = MM.applyfunc(plain)
    F_p = F.applyfunc(plain)
    T_p = plain(T)
    if dropped != 0:
        # Lagrange's equations of the dropped part, d/dt dT/dpsi' - dT/dpsi = dM psi'' + dh,
        # come off M and h (forcing = -h + gravity); taken on the plain symbols psi, psi'
        # (the same partial derivatives, without sympy's derivatives by functions of time)
        Dp = plain(dropped)
        grad = [Dp.diff(v) for v in us]
        dM = sp.Matrix([[g_.diff(v) for v in us] for g_ in grad])
        dh = sp.Matrix(
            [
                sp.Add(*[g_.diff(c_) * v for c_, v in zip(qs, us, strict=True)]) - Dp.diff(c_r)
                for g_, c_r in zip(grad, qs, strict=True)
            ]
        )
        MM_p = MM_p - dM
        F_p = F_p + dh
        T_p = T_p - Dp
    pos_p = sp.Matrix([[plain(p[0]), plain(p[1])] for p in positions])
    tip_p = sp.Matrix([plain(Ox), plain(Oy)])
    ang_p = sp.Matrix([plain(a) for a in rot_angles]) if rot_angles else sp.zeros(0, 1)

    fM = sp.lambdify([qs], MM_p, modules="numpy", cse=True)
    fF = sp.lambdify([qs, us, (gx, gy)], F_p, modules="numpy", cse=True)
    fT = sp.lambdify([qs, us], T_p, modules="numpy", cse=True)
    fpos = sp.lambdify([qs], pos_p, modules="numpy", cse=True)
    ftip = sp.lambdify([qs], tip_p, modules="numpy", cse=True)
    fang = sp.lambdify([qs], ang_p, modules="numpy", cse=True)
    return dict(
        n=len(coords),
        n_joints=n,
        M=fM,
        F=fF,
        T=fT,
        pos=fpos,
        tip=ftip,
        ang=fang,
        masses=np.array(masses, dtype=float),
        rot_inertias=np.array(rot_inertias, dtype=float),
        exprs=dict(M=MM_p, forcing=F_p, T=T_p, symbols=(qs, us, (gx, gy))),
    )


class Reference:
    """Lambdified reference equations of motion ``M psi_ddot + h = Q_gravity``."""

    def __init__(self, built: dict, gravity: tuple[float, float]):
        self._b = built
        self.n: int = built["n"]
        self.n_joints: int = built["n_joints"]
        self.gravity = (float(gravity[0]), float(gravity[1]))
        #: masses of all point masses (particles, hubs, payload), order of ``positions``
        self.masses: np.ndarray = built["masses"]
        #: rotary inertias of hubs/payload (order of ``rotation_angles``)
        self.rot_inertias: np.ndarray = built["rot_inertias"]
        #: symbolic expressions (plain symbols psi_i, dpsi_i, g_x, g_y)
        self.exprs: dict = built["exprs"]

    def _psi(self, psi) -> list[float]:
        psi = np.asarray(psi, dtype=float).reshape(-1)
        if psi.size != self.n:
            raise ValueError(f"expected {self.n} coordinates, got {psi.size}")
        return [float(v) for v in psi]

    def M(self, psi) -> np.ndarray:
        """Mass matrix (n, n)."""
        return np.asarray(self._b["M"](self._psi(psi)), dtype=float).reshape(self.n, self.n)

    def h(self, psi, psi_dot) -> np.ndarray:
        """Velocity-dependent terms (LHS convention: ``M psi_ddot + h = Q``)."""
        F = self._b["F"](self._psi(psi), self._psi(psi_dot), (0.0, 0.0))
        return -np.asarray(F, dtype=float).reshape(self.n)

    def Q_gravity(self, psi) -> np.ndarray:
        """Generalized gravity force (RHS convention, ``= -dV/dpsi``)."""
        F = self._b["F"](self._psi(psi), [0.0] * self.n, self.gravity)
        return np.asarray(F, dtype=float).reshape(self.n)

    def kinetic_energy(self, psi, psi_dot) -> float:
        """Kinetic energy from sympy's ``kinetic_energy`` of all bodies."""
        return float(self._b["T"](self._psi(psi), self._psi(psi_dot)))

    def tip(self, psi) -> np.ndarray:
        """End-effector position ``O_{n+1}`` (2,)."""
        return np.asarray(self._b["tip"](self._psi(psi)), dtype=float).reshape(2)

    def positions(self, psi) -> np.ndarray:
        """Positions (P, 2) of all point masses, matching ``masses``."""
        return np.asarray(self._b["pos"](self._psi(psi)), dtype=float).reshape(-1, 2)

    def rotation_angles(self, psi) -> np.ndarray:
        """Absolute angles of the rotary inertias, matching ``rot_inertias``."""
        return np.asarray(self._b["ang"](self._psi(psi)), dtype=float).reshape(-1)


def build_reference(
    links: list[RefLink],
    payload_mass: float = 0.0,
    payload_inertia: float = 0.0,
    gravity: tuple[float, float] = (0.0, 0.0),
    stiffening: bool = True,
    n_particles: int = 12,
    truncation: str = "quadratic",
) -> Reference:
    """Build (cached) the KanesMethod reference model of the chain ``links``."""
    if truncation not in ("quadratic", "kinetic-quartic"):
        raise ValueError(f"truncation must be quadratic or kinetic-quartic, got {truncation!r}")
    data = tuple(_link_data(lk, int(n_particles)) for lk in links)
    built = _build(data, float(payload_mass), float(payload_inertia), bool(stiffening), truncation)
    return Reference(built, gravity)

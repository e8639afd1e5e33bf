"""Euler-Bernoulli beam mode shapes and the beam integrals used by the dynamics kernels.

A uniform beam of length ``L`` [m], mass per length ``rhoA`` [kg/m] and bending stiffness
``EI`` [N m^2] is clamped at ``x = 0``.  Its transverse deflection is expanded in assumed modes,
``w(x, t) = sum_a phi_a(x) delta_a(t)``.  Two families of modes are provided:

* ``"clamped-free"``: the classical cantilever modes, roots of ``1 + cos z cosh z = 0``;
* ``"clamped-mass"``: a cantilever carrying a tip body of mass ``m_t`` [kg] and rotary inertia
  ``J_t`` [kg m^2] (about the tip point).  Stationarity of the Rayleigh quotient
  ``omega^2 = int EI w''^2 / (int rhoA w^2 + m_t w(L)^2 + J_t w'(L)^2)`` gives the tip boundary
  conditions ``EI w''(L) - omega^2 J_t w'(L) = 0`` and ``EI w'''(L) + omega^2 m_t w(L) = 0``.

With ``z = beta L`` and ``omega^2 = beta^4 EI / rhoA``, ``mu = m_t / (rhoA L)`` and
``j = J_t / (rhoA L^3)`` the frequency equation (the 2x2 boundary determinant of
``w = a (cosh bx - cos bx) + b (sinh bx - sin bx)``, halved) is::

    1 + cos z cosh z + mu z (cos z sinh z - sin z cosh z)
      - j z^3 (cos z sinh z + sin z cosh z) + mu j z^4 (1 - cos z cosh z) = 0

which is solved after division by ``cosh z`` (no overflow, no cancellation).

Numerical stability of high modes
---------------------------------
The textbook form ``cosh bx - cos bx - sigma (sinh bx - sin bx)`` loses every digit for
``z > ~15`` because ``cosh`` and ``sigma sinh`` cancel.  Here every mode is written as::

    W(u) = ((1 - sigma) e^u + (1 + sigma) e^-u) / 2 - cos u + sigma sin u,   u = beta x,

with ``g = (1 - sigma) e^z`` computed directly from a cancellation-free expression and
``(1 - sigma) e^u = g e^(u - z)``, so nothing overflows and nothing cancels.  The modes are
normalised so that ``int rhoA phi^2 + m_t phi(L)^2 + J_t phi'(L)^2 = rhoA L`` (the modal
coordinates ``delta`` are then in metres), with ``phi(L) > 0``.

All beam integrals needed at run time are precomputed by :func:`link_integrals` with composite
Gauss-Legendre quadrature, so the dynamics kernels never integrate over the beam.  The
foreshortening kernel ``S_ab`` is kept for the pairs ``a <= b`` only and the quartic ``T4`` is
one BLAS product, so 30 modes take a few hundredths of a second.  The module imports
nothing beyond numpy (the roots use a pure-Python Brent's method).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig

__all__ = [
    "QUAD_ORDER",
    "LinkIntegrals",
    "ModeSet",
    "S_at",
    "clamped_free_roots",
    "clamped_mass_roots",
    "default_n_quad",
    "link_integrals",
    "quadrature",
]

#: Gauss-Legendre points per panel of the composite rules.
QUAD_ORDER = 20
#: Widest default panel in ``u = beta_max x`` [-] (see :func:`default_n_quad`).
_PANEL_WIDTH = 1.5 * math.pi
#: Relative tolerance on ``x`` outside ``[0, L]`` accepted (and clipped) by the shape functions.
_X_TOL = 1e-12
#: Below this root ``z`` the modal norm is integrated numerically (the closed form cancels).
_Z_CLOSED_FORM = 1.0
#: Tolerance on the scaled frequency-equation residual of user-supplied roots.
_ROOT_RESIDUAL_TOL = 1e-8

_EPS = float(np.finfo(float).eps)
_BRENT_RTOL = 4.0 * _EPS
_BRENT_MAXITER = 500

ModeKind = Literal["clamped-free", "clamped-mass"]


# --------------------------------------------------------------------------- #
# argument checks
# --------------------------------------------------------------------------- #
def _real(name: str, value: object) -> float:
    """Return ``value`` as a finite float or raise :class:`InvalidConfig` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidConfig(f"{name} must be a real number, got {value!r}", name, value)
    v = float(value)
    if not math.isfinite(v):
        raise InvalidConfig(f"{name} must be finite, got {value!r}", name, value)
    return v


def _positive(name: str, value: object) -> float:
    """Return ``value`` as a finite float > 0 or raise :class:`InvalidConfig`."""
    v = _real(name, value)
    if v <= 0.0:
        raise InvalidConfig(f"{name} must be > 0, got {value!r}", name, value)
    return v


def _non_negative(name: str, value: object) -> float:
    """Return ``value`` as a finite float >= 0 or raise :class:`InvalidConfig`."""
    v = _real(name, value)
    if v < 0.0:
        raise InvalidConfig(f"{name} must be >= 0, got {value!r}", name, value)
    return v


def _count(name: str, value: object, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum`` or raise :class:`InvalidConfig`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidConfig(f"{name} must be an integer, got {value!r}", name, value)
    v = int(value)
    if v < minimum:
        raise InvalidConfig(f"{name} must be >= {minimum}, got {value!r}", name, value)
    return v


def readonly(a: ArrayLike) -> FloatArray:
    """Return a C-contiguous float64 copy of ``a`` marked read-only."""
    arr = np.array(a, dtype=np.float64, copy=True, order="C")
    arr.setflags(write=False)
    return arr


# --------------------------------------------------------------------------- #
# frequency equations
# --------------------------------------------------------------------------- #
def _sech(z: FloatArray | float) -> FloatArray:
    """``1 / cosh z`` without overflow, for ``z >= 0``."""
    e = np.exp(-np.abs(z))
    return 2.0 * e / (1.0 + e * e)


def _clamped_free_fn(z: float) -> float:
    """``(1 + cos z cosh z) / cosh z`` [-], well conditioned for any ``z >= 0``."""
    return float(np.cos(z) + _sech(z))


def _clamped_mass_fn(z: ArrayLike, mu: float, j: float) -> FloatArray:
    """Half the clamped-mass boundary determinant divided by ``cosh z`` [-].

    Args:
        z: dimensionless wavenumbers ``beta L`` [-], ``z >= 0``.
        mu: tip mass ratio ``m_t / (rhoA L)`` [-].
        j: tip inertia ratio ``J_t / (rhoA L^3)`` [-].

    Returns:
        ``(1 + c C + M (c S - s C) - J (c S + s C) + M J (1 - c C)) / C`` with ``c = cos z``,
        ``s = sin z``, ``C = cosh z``, ``S = sinh z``, ``M = mu z``, ``J = j z^3``.
    """
    z = np.asarray(z, dtype=np.float64)
    sech = _sech(z)
    th = np.tanh(z)
    c, s = np.cos(z), np.sin(z)
    M = mu * z
    J = j * z**3
    return sech + c + M * (c * th - s) - J * (c * th + s) + M * J * (sech - c)


def _clamped_mass_scale(z: ArrayLike, mu: float, j: float) -> FloatArray:
    """Magnitude scale of :func:`_clamped_mass_fn` (for relative residuals) [-]."""
    z = np.asarray(z, dtype=np.float64)
    M = mu * z
    J = j * z**3
    return 1.0 + M + J + M * J


def _brent(f: Callable[[float], float], a: float, b: float) -> float:
    """Root of ``f`` in the sign-changing bracket ``[a, b]`` to full double precision.

    Brent's method (R. P. Brent, *Algorithms for Minimization without Derivatives*, 1973,
    ch. 4, procedure ``zero``): inverse quadratic interpolation or secant steps, safeguarded by
    bisection, so the bracket always shrinks and the root is found in at most a few times the
    iterations of plain bisection.  It stops when the bracket is narrower than
    ``4 eps |x| + xtol``, as ``scipy.optimize.brentq(f, a, b, rtol=4 eps)`` does (scipy is not
    imported: it would cost most of ``import flexarm``).

    Args:
        f: continuous function with ``f(a) f(b) <= 0``.
        a: one end of the bracket.
        b: the other end.

    Returns:
        The root [same unit as ``a``].

    Raises:
        ValueError: if ``f(a)`` and ``f(b)`` have the same sign or the iteration does not
            converge (neither happens for the frequency equations here).
    """
    xtol = 1e-300 + 1e-3 * _EPS * min(abs(a), abs(b))
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return float(a)
    if fb == 0.0:
        return float(b)
    if (fa > 0.0) == (fb > 0.0):
        raise ValueError(f"f({a!r}) and f({b!r}) have the same sign")
    c, fc = a, fa
    d = e = b - a
    for _ in range(_BRENT_MAXITER):
        if (fb > 0.0) == (fc > 0.0):  # keep the root between b and c
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):  # b is the best estimate so far
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 0.5 * (_BRENT_RTOL * abs(b) + xtol)
        m = 0.5 * (c - b)
        if fb == 0.0 or abs(m) <= tol:
            return float(b)
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:  # secant
                p = 2.0 * m * s
                q = 1.0 - s
            else:  # inverse quadratic interpolation
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q  # accept the interpolation
            else:
                d = e = m  # bisect
        else:
            d = e = m  # bisect
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    raise ValueError(f"Brent's method did not converge in [{a!r}, {c!r}]")  # pragma: no cover


def clamped_free_roots(n: int) -> FloatArray:
    """First ``n`` roots ``z = beta L`` of the cantilever equation ``1 + cos z cosh z = 0``.

    The roots are found numerically (Brent's method) from the equivalent, well-conditioned
    equation ``cos z + 1 / cosh z = 0``; the ``k``-th root lies in ``[(k - 1) pi, k pi]``, around
    ``(2k - 1) pi / 2``.

    Args:
        n: number of roots [-], ``n >= 1``.

    Returns:
        Array of shape (n,) with ``1.8751040687, 4.6940911330, 7.8547574382, ...`` [-].

    Raises:
        InvalidConfig: if ``n`` is not an integer ``>= 1``.
    """
    n = _count("n", n)
    roots = np.empty(n)
    for k in range(1, n + 1):
        roots[k - 1] = _brent(_clamped_free_fn, (k - 1) * math.pi, k * math.pi)
    return roots


def clamped_mass_roots(n: int, mu: float, j: float) -> FloatArray:
    """First ``n`` roots ``z = beta L`` of a cantilever carrying a tip body.

    The tip body has mass ``m_t`` and rotary inertia ``J_t`` about the tip point; the boundary
    conditions at ``x = L`` are ``EI w'' - omega^2 J_t w' = 0`` and ``EI w''' + omega^2 m_t w = 0``.
    The scaled boundary determinant (see the module docstring) is sampled on a fine grid in
    ``z``; every sign change is refined with Brent's method.

    Args:
        n: number of roots [-], ``n >= 1``.
        mu: tip mass ratio ``m_t / (rhoA L)`` [-], ``>= 0``.
        j: tip inertia ratio ``J_t / (rhoA L^3)`` [-], ``>= 0``.

    Returns:
        Array of shape (n,), increasing [-].  With ``mu = j = 0`` these are the
        :func:`clamped_free_roots`.

    Raises:
        InvalidConfig: if ``n < 1`` or ``mu``/``j`` is negative or not finite.
    """
    n = _count("n", n)
    mu = _non_negative("mu", mu)
    j = _non_negative("j", j)

    def f(zz: float) -> float:
        return float(_clamped_mass_fn(zz, mu, j))

    # Lower bound of the first root: the small-z expansion of the determinant gives
    # z1^4 >= 12 / (1 + 4 mu + 12 j).
    z_lo = 0.5 * (12.0 / (1.0 + 4.0 * mu + 12.0 * j)) ** 0.25
    while f(z_lo) <= 0.0:  # never expected; keeps the bracket search honest
        z_lo *= 0.5
        if z_lo < 1e-12:
            raise InvalidConfig(
                f"cannot bracket the first clamped-mass root for mu={mu!r}, j={j!r}", "mu", mu
            )
    step = 0.01
    grid = np.concatenate([np.geomspace(z_lo, 2.0, 400), np.arange(2.0 + step, 2.0 + 4.0, step)])
    roots: list[float] = []
    z_hi = float(grid[-1])
    while True:
        fv = _clamped_mass_fn(grid, mu, j)
        for i in range(grid.size - 1):
            if len(roots) == n:
                break
            if fv[i] == 0.0:
                roots.append(float(grid[i]))
            elif fv[i] * fv[i + 1] < 0.0:
                roots.append(_brent(f, float(grid[i]), float(grid[i + 1])))
        if len(roots) >= n:
            break
        # extend the grid (the k-th root is below the k-th clamped-free root ~ (k - 1/2) pi)
        n_more = n - len(roots) + 2
        new_hi = z_hi + n_more * math.pi
        grid = np.arange(z_hi, new_hi + step, step)
        z_hi = float(grid[-1])
        if fv[-1] == 0.0:  # a root exactly on the old last node was not yet recorded
            roots.append(float(grid[0]))
            grid = grid[1:]
    return np.asarray(roots[:n], dtype=np.float64)


# --------------------------------------------------------------------------- #
# stable mode shapes in the dimensionless coordinate u = beta x
# --------------------------------------------------------------------------- #
def _coefficients(z: FloatArray, mu: float) -> tuple[FloatArray, FloatArray]:
    """Mode-shape ratio ``sigma`` and the growing-exponential weight ``g = (1 - sigma) e^z``.

    ``sigma`` is taken from the shear condition ``W''' + mu z W = 0`` at ``u = z``, whose
    denominator ``cosh z + cos z + mu z (sinh z - sin z)`` is positive for every ``z > 0``;
    numerator and denominator are multiplied by ``e^-z`` so nothing overflows and
    ``1 - sigma`` is obtained without cancellation.

    Args:
        z: roots ``beta L`` [-], shape (n,).
        mu: tip mass ratio ``m_t / (rhoA L)`` [-].

    Returns:
        ``(sigma, g)``, both shape (n,) [-].
    """
    e = np.exp(-z)
    c, s = np.cos(z), np.sin(z)
    M = mu * z
    num = (1.0 - M) * e + c + s + M * (c - s)
    den = 0.5 * (1.0 + e * e) + c * e + M * (0.5 * (1.0 - e * e) - s * e)
    g = num / den
    sigma = 1.0 - g * e
    return sigma, g


def _unit_shape(
    u: FloatArray,
    z: FloatArray,
    sigma: FloatArray,
    g: FloatArray,
    deriv: int,
) -> FloatArray:
    """Un-normalised ``d^k W / du^k`` of ``W = cosh u - cos u - sigma (sinh u - sin u)``.

    Args:
        u: dimensionless abscissae ``beta x`` [-], broadcastable against ``z`` (``0 <= u <= z``).
        z: roots [-].
        sigma: mode-shape ratios [-].
        g: ``(1 - sigma) e^z`` [-].
        deriv: derivative order ``k`` (any non-negative integer).

    Returns:
        ``d^k W / du^k`` [-], broadcast shape.
    """
    sign = -1.0 if deriv % 2 else 1.0
    hyp = 0.5 * (g * np.exp(u - z) + sign * (1.0 + sigma) * np.exp(-u))
    cu, su = np.cos(u), np.sin(u)
    k = deriv % 4
    if k == 0:
        trig = -cu + sigma * su
    elif k == 1:
        trig = su + sigma * cu
    elif k == 2:
        trig = cu - sigma * su
    else:
        trig = -su - sigma * cu
    return hyp + trig


def _unit_norm_integral(z: FloatArray, sigma: FloatArray, g: FloatArray) -> FloatArray:
    """``int_0^z W(u)^2 du`` for every mode [-].

    For ``z >= 1`` the closed form (valid for any solution of ``W'''' = W`` with
    ``W(0) = W'(0) = 0``)::

        4 int_0^z W^2 du = z (W^2 - 2 W' W''' + W''^2) + 3 W W''' - W' W''   at u = z

    is used; for smaller ``z`` (heavy tip loads) it cancels, so a 40-point Gauss rule on
    ``[0, z]`` (exact to rounding for such short, smooth integrands) is used instead.
    """
    W0, W1, W2, W3 = (_unit_shape(z, z, sigma, g, k) for k in range(4))
    out = 0.25 * (z * (W0 * W0 - 2.0 * W1 * W3 + W2 * W2) + 3.0 * W0 * W3 - W1 * W2)
    small = z < _Z_CLOSED_FORM
    if np.any(small):
        xi, wi = np.polynomial.legendre.leggauss(40)
        zs, ss, gs = z[small, None], sigma[small, None], g[small, None]
        u = 0.5 * zs * (xi[None, :] + 1.0)
        W = _unit_shape(u, zs, ss, gs, 0)
        out[small] = 0.5 * z[small] * np.sum(wi[None, :] * W * W, axis=1)
    return out


# --------------------------------------------------------------------------- #
# mode sets
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, eq=False)
class ModeSet:
    """Normalised bending modes of a uniform beam clamped at ``x = 0``.

    Each mode satisfies ``int_0^L rhoA phi^2 dx + m_t phi(L)^2 + J_t phi'(L)^2 = rhoA L`` and
    ``phi(L) > 0``; the modal coordinates are therefore in metres.  Instances are immutable;
    equality is identity (the fields hold arrays).

    Attributes:
        L: beam length [m].
        rhoA: mass per unit length [kg/m].
        EI: bending stiffness [N m^2].
        z: dimensionless roots ``beta_a L`` [-], shape (n,), read-only.
        tip_mass: tip body mass ``m_t`` [kg] (``0`` for clamped-free).
        tip_inertia: tip body rotary inertia ``J_t`` about the tip point [kg m^2].
        kind: ``"clamped-free"`` or ``"clamped-mass"``.
    """

    L: float
    rhoA: float
    EI: float
    z: FloatArray
    tip_mass: float = 0.0
    tip_inertia: float = 0.0
    kind: ModeKind = "clamped-free"
    _sigma: FloatArray = field(init=False, repr=False, compare=False)
    _g: FloatArray = field(init=False, repr=False, compare=False)
    _scale: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate the fields and precompute the normalised shape coefficients."""
        L = _positive("L", self.L)
        rhoA = _positive("rhoA", self.rhoA)
        EI = _positive("EI", self.EI)
        m_t = _non_negative("tip_mass", self.tip_mass)
        J_t = _non_negative("tip_inertia", self.tip_inertia)
        if self.kind not in ("clamped-free", "clamped-mass"):
            raise InvalidConfig(
                f"kind must be 'clamped-free' or 'clamped-mass', got {self.kind!r}",
                "kind",
                self.kind,
            )
        if self.kind == "clamped-free" and (m_t != 0.0 or J_t != 0.0):
            raise InvalidConfig(
                "clamped-free modes carry no tip load; use kind='clamped-mass' "
                f"(tip_mass={self.tip_mass!r}, tip_inertia={self.tip_inertia!r})",
                "tip_mass" if m_t != 0.0 else "tip_inertia",
                self.tip_mass if m_t != 0.0 else self.tip_inertia,
            )
        try:
            z = np.array(self.z, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise InvalidConfig(
                f"z must be an array of roots, got {self.z!r}", "z", self.z
            ) from exc
        if z.ndim != 1 or z.size < 1:
            raise InvalidConfig(f"z must be a non-empty 1-D array, got shape {z.shape}", "z", z)
        if not np.all(np.isfinite(z)) or np.any(z <= 0.0):
            raise InvalidConfig(f"z must hold finite positive roots, got {z!r}", "z", z)
        mu = m_t / (rhoA * L)
        j = J_t / (rhoA * L**3)
        resid = np.abs(_clamped_mass_fn(z, mu, j)) / _clamped_mass_scale(z, mu, j)
        if np.any(resid > _ROOT_RESIDUAL_TOL):
            bad = int(np.argmax(resid))
            raise InvalidConfig(
                f"z[{bad}]={z[bad]!r} is not a root of the {self.kind} frequency equation "
                f"(scaled residual {resid[bad]:.3g})",
                f"z[{bad}]",
                float(z[bad]),
            )
        sigma, g = _coefficients(z, mu)
        W_L = _unit_shape(z, z, sigma, g, 0)
        dW_L = _unit_shape(z, z, sigma, g, 1)
        norm2 = _unit_norm_integral(z, sigma, g) / z + mu * W_L**2 + j * z**2 * dW_L**2
        sgn = np.where(W_L != 0.0, np.sign(W_L), np.where(dW_L >= 0.0, 1.0, -1.0))
        scale = sgn / np.sqrt(norm2)
        for name, value in (
            ("L", L),
            ("rhoA", rhoA),
            ("EI", EI),
            ("tip_mass", m_t),
            ("tip_inertia", J_t),
            ("z", readonly(z)),
            ("_sigma", readonly(sigma)),
            ("_g", readonly(g)),
            ("_scale", readonly(scale)),
        ):
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------- constructors
    @classmethod
    def clamped_free(cls, n: int, L: float, rhoA: float, EI: float) -> ModeSet:
        """First ``n`` cantilever (clamped-free) modes.

        Args:
            n: number of modes [-], ``>= 1``.
            L: length [m].
            rhoA: mass per unit length [kg/m].
            EI: bending stiffness [N m^2].

        Returns:
            The mode set, ``kind == "clamped-free"``.

        Raises:
            InvalidConfig: on a non-positive or non-finite argument or ``n < 1``.
        """
        n = _count("n", n)
        L = _positive("L", L)
        rhoA = _positive("rhoA", rhoA)
        EI = _positive("EI", EI)
        return cls(L=L, rhoA=rhoA, EI=EI, z=clamped_free_roots(n), kind="clamped-free")

    @classmethod
    def clamped_mass(
        cls,
        n: int,
        L: float,
        rhoA: float,
        EI: float,
        tip_mass: float = 0.0,
        tip_inertia: float = 0.0,
    ) -> ModeSet:
        """First ``n`` modes of a cantilever carrying a tip body.

        Args:
            n: number of modes [-], ``>= 1``.
            L: length [m].
            rhoA: mass per unit length [kg/m].
            EI: bending stiffness [N m^2].
            tip_mass: tip body mass ``m_t`` [kg], ``>= 0``.
            tip_inertia: tip body rotary inertia about the tip point ``J_t`` [kg m^2], ``>= 0``.

        Returns:
            The mode set, ``kind == "clamped-mass"`` (also for a zero tip load).

        Raises:
            InvalidConfig: on a non-positive/negative or non-finite argument or ``n < 1``.
        """
        n = _count("n", n)
        L = _positive("L", L)
        rhoA = _positive("rhoA", rhoA)
        EI = _positive("EI", EI)
        m_t = _non_negative("tip_mass", tip_mass)
        J_t = _non_negative("tip_inertia", tip_inertia)
        z = clamped_mass_roots(n, m_t / (rhoA * L), J_t / (rhoA * L**3))
        return cls(L=L, rhoA=rhoA, EI=EI, z=z, tip_mass=m_t, tip_inertia=J_t, kind="clamped-mass")

    # ----------------------------------------------------------------- properties
    @property
    def n(self) -> int:
        """Number of modes [-]."""
        return int(self.z.size)

    @property
    def beta(self) -> FloatArray:
        """Wavenumbers ``beta_a = z_a / L`` [1/m], shape (n,)."""
        return self.z / self.L

    @property
    def omega(self) -> FloatArray:
        """Natural angular frequencies ``beta^2 sqrt(EI / rhoA)`` [rad/s], shape (n,)."""
        return self.beta**2 * math.sqrt(self.EI / self.rhoA)

    @property
    def frequency_hz(self) -> FloatArray:
        """Natural frequencies ``omega / (2 pi)`` [Hz], shape (n,)."""
        return self.omega / (2.0 * math.pi)

    @property
    def mu(self) -> float:
        """Tip mass ratio ``m_t / (rhoA L)`` [-]."""
        return self.tip_mass / (self.rhoA * self.L)

    @property
    def j(self) -> float:
        """Tip inertia ratio ``J_t / (rhoA L^3)`` [-]."""
        return self.tip_inertia / (self.rhoA * self.L**3)

    # ----------------------------------------------------------------- evaluation
    def shape(self, x: ArrayLike, deriv: int = 0) -> FloatArray:
        """Mode shapes or their derivatives ``d^k phi_a / dx^k`` at the abscissae ``x``.

        Args:
            x: abscissae [m] in ``[0, L]`` (values outside by less than ``1e-12 L`` are
                clipped); scalar or array.
            deriv: derivative order ``k`` in ``0..4`` (``k = 4`` equals ``beta^4 phi``).

        Returns:
            Array of shape ``(n,) + shape(x)``, i.e. (n, len(x)) for a 1-D ``x``
            [m^-k, since ``phi`` is dimensionless].

        Raises:
            InvalidConfig: if ``x`` is outside ``[0, L]``, not finite, or ``deriv`` is invalid.
        """
        if (
            isinstance(deriv, bool)
            or not isinstance(deriv, numbers.Integral)
            or not (0 <= int(deriv) <= 4)
        ):
            raise InvalidConfig(f"deriv must be an integer in 0..4, got {deriv!r}", "deriv", deriv)
        xa = self._check_x(x)
        k = int(deriv)
        beta = self.beta
        u = np.multiply.outer(beta, xa)
        ex = (slice(None),) + (None,) * xa.ndim
        W = _unit_shape(u, self.z[ex], self._sigma[ex], self._g[ex], k)
        return (self._scale * beta**k)[ex] * W

    def _check_x(self, x: ArrayLike) -> FloatArray:
        """Validate abscissae against ``[0, L]`` and clip rounding excursions."""
        try:
            xa = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidConfig(f"x must be numeric, got {x!r}", "x", x) from exc
        if not np.all(np.isfinite(xa)):
            raise InvalidConfig("x must be finite (got NaN or inf)", "x", x)
        tol = _X_TOL * self.L
        if xa.size and (xa.min() < -tol or xa.max() > self.L + tol):
            bad = float(xa.min()) if xa.min() < -tol else float(xa.max())
            raise InvalidConfig(f"x={bad!r} is outside the beam [0, {self.L!r}] m", "x", bad)
        return np.clip(xa, 0.0, self.L)


# --------------------------------------------------------------------------- #
# quadrature
# --------------------------------------------------------------------------- #
def default_n_quad(modes: ModeSet | None) -> int:
    """Default number of quadrature nodes for :func:`link_integrals` [-].

    The quartic integrands (``T4``) oscillate with wavenumber up to ``4 beta_max``, and
    ``S(x)`` is integrated from an interpolant of ``phi_a' phi_b'`` (wavenumber up to
    ``2 beta_max``) on each panel's nodes.  Panels of ``QUAD_ORDER`` Gauss points spanning at
    most :data:`_PANEL_WIDTH` ``= 3 pi / 2`` in ``u = beta_max x`` give every integral to
    rounding: the error reaches rounding (~1e-15) with 14 points per such panel already, and
    panels four times narrower change nothing (see the tests).

    Args:
        modes: the mode set (``None`` for a rigid link).

    Returns:
        Number of nodes, a multiple of :data:`QUAD_ORDER`.
    """
    if modes is None:
        return QUAD_ORDER
    z_max = float(np.max(modes.z))
    n_panels = max(2, math.ceil(z_max / _PANEL_WIDTH))
    return QUAD_ORDER * n_panels


def panels(L: float, n_quad: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Composite Gauss-Legendre rule on ``[0, L]`` organised by panels.

    Args:
        L: interval length [m].
        n_quad: requested number of nodes; rounded up to ``n_panels * QUAD_ORDER`` (a single
            panel of ``n_quad`` nodes when ``n_quad <= QUAD_ORDER``).

    Returns:
        ``(edges, x, w)``: panel edges, shape (P + 1,) [m]; nodes, shape (P, m) [m]; weights,
        shape (P, m) [m].
    """
    if n_quad <= QUAD_ORDER:
        n_panels, m = 1, n_quad
    else:
        n_panels, m = math.ceil(n_quad / QUAD_ORDER), QUAD_ORDER
    xi, wi = np.polynomial.legendre.leggauss(m)
    edges = np.linspace(0.0, L, n_panels + 1)
    h = np.diff(edges)[:, None]
    x = edges[:-1, None] + 0.5 * h * (xi[None, :] + 1.0)
    w = 0.5 * h * wi[None, :]
    return edges, x, w


def quadrature(L: float, n_quad: int) -> tuple[FloatArray, FloatArray]:
    """Composite Gauss-Legendre nodes and weights on ``[0, L]``.

    Args:
        L: interval length [m], ``> 0``.
        n_quad: requested number of nodes [-], ``>= 1``; rounded up to a whole number of
            :data:`QUAD_ORDER`-point panels when larger than :data:`QUAD_ORDER`.

    Returns:
        ``(x, w)``: increasing nodes [m] and weights [m], both shape (N,), ``N >= n_quad``.

    Raises:
        InvalidConfig: if ``L <= 0`` or ``n_quad < 1``.
    """
    L = _positive("L", L)
    n_quad = _count("n_quad", n_quad)
    _, x, w = panels(L, n_quad)
    return x.ravel(), w.ravel()


def _pairs(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The ``n (n + 1) / 2`` mode pairs ``a <= b`` and the map back to full ``(a, b)``.

    Returns:
        ``(ia, ib, ip)``: pair ``k`` is ``(ia[k], ib[k])``; ``ip[a, b] = ip[b, a]`` is the pair
        index of ``(a, b)``, shape (n, n).  ``X[ip]`` unpacks a packed array ``X`` of shape
        (n_pairs, ...) to (n, n, ...) with exact symmetry.
    """
    ia, ib = np.triu_indices(n)
    ip = np.empty((n, n), dtype=np.intp)
    k = np.arange(ia.size)
    ip[ia, ib] = k
    ip[ib, ia] = k
    return ia, ib, ip


def _integration_weights(m: int, xi: FloatArray) -> FloatArray:
    """Weights ``A[i, j] = int_{-1}^{xi_i} l_j(s) ds`` of the ``m``-point Gauss interpolant.

    ``l_j`` is the Lagrange polynomial of degree ``m - 1`` through the Gauss-Legendre nodes
    ``eta`` (``l_j(eta_k) = delta_jk``), so ``sum_j A[i, j] f(eta_j)`` integrates the
    interpolant of ``f`` from ``-1`` to ``xi_i``.  With the discrete orthogonality of the
    Legendre polynomials on the Gauss nodes, ``l_j(s) = w_j sum_k (k + 1/2) P_k(eta_j) P_k(s)``,
    and ``int_{-1}^{xi} P_k = (P_{k+1}(xi) - P_{k-1}(xi)) / (2k + 1)`` (``xi + 1`` for
    ``k = 0``).  ``A`` is exactly zero at ``xi = -1`` and equals the Gauss weights at ``xi = 1``
    (to rounding).

    Args:
        m: number of Gauss nodes ``eta`` [-].
        xi: upper limits in ``[-1, 1]`` [-], shape (X,).

    Returns:
        Array of shape (X, m) [-].
    """
    eta, w = np.polynomial.legendre.leggauss(m)
    V = np.polynomial.legendre.legvander(eta, m - 1)  # (m, m): P_k(eta_j)
    Px = np.polynomial.legendre.legvander(xi, m)  # (X, m + 1): P_k(xi)
    I = np.empty((xi.size, m))
    I[:, 0] = xi + 1.0
    k = np.arange(1, m)
    I[:, 1:] = (Px[:, 2:] - Px[:, :-2]) / (2 * k + 1)
    return (I * (np.arange(m) + 0.5)) @ (V * w[:, None]).T


def slope_products(
    modes: ModeSet, edges: FloatArray, m: int
) -> tuple[FloatArray, FloatArray, NDArray[np.intp]]:
    """``phi_a' phi_b'`` (pairs ``a <= b``) on the panel nodes and its cumulative panel integrals.

    Args:
        modes: the mode set.
        edges: equally spaced panel edges on ``[0, L]``, shape (P + 1,) [m].
        m: Gauss points per panel.

    Returns:
        ``(F, C, ip)``: ``F`` of shape (n_pairs, P, m) [1/m^2] at the Gauss nodes of each panel;
        ``C[:, p] = S(edges[p])``, shape (n_pairs, P + 1) [1/m], from the panels' Gauss rules
        (``C[:, 0] = 0``, ``C[:, P] = S(L)``); ``ip`` from :func:`_pairs`.
    """
    xi, wi = np.polynomial.legendre.leggauss(m)
    h = edges[1] - edges[0]
    xp = edges[:-1, None] + 0.5 * h * (xi[None, :] + 1.0)  # (P, m)
    d = modes.shape(xp, 1)  # (n, P, m)
    ia, ib, ip = _pairs(modes.n)
    F = d[ia] * d[ib]  # (n_pairs, P, m)
    C = np.zeros((ia.size, edges.size))
    np.cumsum(F @ (0.5 * h * wi), axis=1, out=C[:, 1:])
    return F, C, ip


def S_nodes(F: FloatArray, C: FloatArray, edges: FloatArray) -> FloatArray:
    """Packed ``S_ab`` at every panel node, shape (n_pairs, P * m) [1/m].

    The nodes are in the order of :func:`panels`; ``F`` and ``C`` come from
    :func:`slope_products`.  ``S(x_i) = S(edge_p) + int_{edge_p}^{x_i}`` of the panel's
    degree ``m - 1`` interpolant of ``phi_a' phi_b'``.
    """
    m = F.shape[2]
    xi, _ = np.polynomial.legendre.leggauss(m)
    A = (0.5 * (edges[1] - edges[0])) * _integration_weights(m, xi)  # (m, m)
    S = C[:, :-1, None] + F @ A.T  # (n_pairs, P, m)
    return S.reshape(F.shape[0], -1)


def _S_points(
    modes: ModeSet,
    C: FloatArray,
    edges: FloatArray,
    m: int,
    x: FloatArray,
) -> FloatArray:
    """Packed ``S_ab`` at arbitrary ``x`` in ``[0, L]``, shape (n_pairs, len(x)) [1/m].

    ``S(x) = S(edge_p) + int_{edge_p}^x phi_a' phi_b'`` with ``p`` the panel holding ``x``;
    the partial panel gets its own ``m``-point Gauss rule (exact to degree ``2m - 1``, more
    accurate between the nodes than integrating the panel's interpolant).  ``C`` is the
    cumulative array of :func:`slope_products`.
    """
    xi, wi = np.polynomial.legendre.leggauss(m)
    h = edges[1] - edges[0]
    n_panels = edges.size - 1
    p = np.clip(np.floor(x / h).astype(np.intp), 0, n_panels - 1)
    a = edges[p]
    span = x - a  # (X,)
    t = a[:, None] + 0.5 * span[:, None] * (xi[None, :] + 1.0)  # (X, m)
    D = np.transpose(modes.shape(t, 1), (1, 0, 2))  # (X, n, m)
    wt = 0.5 * span[:, None] * wi[None, :]  # (X, m)
    partial = np.matmul(D * wt[:, None, :], np.transpose(D, (0, 2, 1)))  # (X, n, n)
    ia, ib, _ = _pairs(modes.n)
    return C[:, p] + partial[:, ia, ib].T


def S_at(modes: ModeSet, x: ArrayLike, n_quad: int | None = None) -> FloatArray:
    """Foreshortening kernel ``S_ab(x) = int_0^x phi_a'(s) phi_b'(s) ds`` [1/m].

    Args:
        modes: the mode set.
        x: abscissae [m] in ``[0, L]``, scalar or 1-D.
        n_quad: nodes of the underlying composite rule on ``[0, L]`` (default
            :func:`default_n_quad`).

    Returns:
        Array of shape (n, n, len(x)), exactly symmetric in its first two axes.

    Raises:
        InvalidConfig: if ``x`` is outside the beam or ``n_quad < 1``.
    """
    xa = np.atleast_1d(modes._check_x(x))
    if xa.ndim != 1:
        raise InvalidConfig(f"x must be scalar or 1-D, got shape {xa.shape}", "x", x)
    n_quad = default_n_quad(modes) if n_quad is None else _count("n_quad", n_quad)
    edges, xq, _ = panels(modes.L, n_quad)
    _, C, ip = slope_products(modes, edges, xq.shape[1])
    return _S_points(modes, C, edges, xq.shape[1], xa)[ip]


# --------------------------------------------------------------------------- #
# link integrals
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, eq=False)
class LinkIntegrals:
    """Precomputed beam integrals of one link (rigid if it has no modes).

    ``n`` is the number of modes (``0`` for a rigid link, then every modal array has a zero
    dimension) and ``S_ab(x) = int_0^x phi_a' phi_b' ds`` [1/m] is the foreshortening kernel.
    All arrays are float64 and read-only.

    Attributes:
        m: link mass ``rhoA L`` [kg].
        s1: first moment about the base ``rhoA L^2 / 2`` [kg m].
        J0: moment of inertia of the line of mass about the base ``rhoA L^3 / 3`` [kg m^2].
        sphi: ``int rhoA phi_a dx`` [kg], shape (n,).
        xphi: ``int rhoA x phi_a dx`` [kg m], shape (n,).
        Mpp: ``int rhoA phi_a phi_b dx`` [kg], shape (n, n).
        Kpp: ``int EI phi_a'' phi_b'' dx`` [N/m], shape (n, n).
        phiL: ``phi_a(L)`` [-], shape (n,).
        dphiL: ``phi_a'(L)`` [1/m], shape (n,).
        SL: ``S_ab(L)`` [1/m], shape (n, n).
        Sbar: ``int rhoA S_ab dx`` [kg/m], shape (n, n).
        XS: ``int rhoA x S_ab dx`` [kg], shape (n, n).
        T3: ``int rhoA phi_a S_bc dx`` [kg/m], shape (n, n, n).
        T4: ``int rhoA S_ab S_cd dx`` [kg/m^2], shape (n, n, n, n).
    """

    m: float
    s1: float
    J0: float
    sphi: FloatArray
    xphi: FloatArray
    Mpp: FloatArray
    Kpp: FloatArray
    phiL: FloatArray
    dphiL: FloatArray
    SL: FloatArray
    Sbar: FloatArray
    XS: FloatArray
    T3: FloatArray
    T4: FloatArray

    def __post_init__(self) -> None:
        """Store every array as a read-only float64 copy."""
        for name in ("sphi", "xphi", "Mpp", "Kpp", "phiL", "dphiL", "SL", "Sbar", "XS", "T3", "T4"):
            object.__setattr__(self, name, readonly(getattr(self, name)))
        for name in ("m", "s1", "J0"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def n(self) -> int:
        """Number of modes [-] (``0`` for a rigid link)."""
        return int(self.sphi.size)


def _same(name: str, given: float, expected: float) -> None:
    """Raise :class:`InvalidConfig` unless ``given`` equals the mode set's ``expected``."""
    if abs(given - expected) > 1e-12 * abs(expected):
        raise InvalidConfig(
            f"{name}={given!r} differs from the mode set's {name}={expected!r}", name, given
        )


def link_integrals(
    modes: ModeSet | None,
    L: float,
    rhoA: float,
    EI: float,
    n_quad: int | None = None,
) -> LinkIntegrals:
    """Precompute every beam integral the dynamics kernels need for one link.

    Integrals use a composite Gauss-Legendre rule on ``[0, L]``.  ``S_ab(x)`` at each node is
    the cumulative sum of the whole panels' Gauss rules plus the integral of the panel's
    interpolant of ``phi_a' phi_b'`` up to the node, for the ``n (n + 1) / 2`` pairs
    ``a <= b`` only.  ``T4`` is then one symmetric matrix product (BLAS ``syrk``) of the
    (n_pairs, Q) array ``S sqrt(rhoA w)``, ``T3`` one product with ``phi``, so the cost is
    about ``n^4 Q / 8`` multiply-adds instead of ``n^4 Q``.  With the default rule every
    integral agrees with a rule four times finer to about ``1e-15`` relative, and ``SL``,
    ``Sbar``, ``XS``, ``T3`` (in ``b, c``) and ``T4`` (``a <-> b``, ``c <-> d``,
    ``(ab) <-> (cd)``) are exactly symmetric.

    Args:
        modes: the link's mode set, or ``None`` for a rigid link.
        L: length [m] (must match ``modes.L``).
        rhoA: mass per unit length [kg/m] (must match ``modes.rhoA``).
        EI: bending stiffness [N m^2] (must match ``modes.EI``).
        n_quad: number of quadrature nodes (default :func:`default_n_quad`).

    Returns:
        The integrals; for a rigid link the modal arrays have shapes (0,), (0, 0), ...

    Raises:
        InvalidConfig: on a non-positive or non-finite ``L``, ``rhoA``, ``EI``, on ``n_quad < 1``,
            or if ``L``/``rhoA``/``EI`` disagree with ``modes``.
    """
    L = _positive("L", L)
    rhoA = _positive("rhoA", rhoA)
    EI = _positive("EI", EI)
    m, s1, J0 = rhoA * L, rhoA * L**2 / 2.0, rhoA * L**3 / 3.0
    if modes is None:
        if n_quad is not None:
            _count("n_quad", n_quad)
        z1, z2, z3, z4 = (np.zeros((0,) * k) for k in (1, 2, 3, 4))
        return LinkIntegrals(
            m=m,
            s1=s1,
            J0=J0,
            sphi=z1,
            xphi=z1,
            Mpp=z2,
            Kpp=z2,
            phiL=z1,
            dphiL=z1,
            SL=z2,
            Sbar=z2,
            XS=z2,
            T3=z3,
            T4=z4,
        )
    if not isinstance(modes, ModeSet):
        raise InvalidConfig(f"modes must be a ModeSet or None, got {modes!r}", "modes", modes)
    _same("L", L, modes.L)
    _same("rhoA", rhoA, modes.rhoA)
    _same("EI", EI, modes.EI)
    n_quad = default_n_quad(modes) if n_quad is None else _count("n_quad", n_quad)
    edges, xq, wq = panels(L, n_quad)
    x, w = xq.ravel(), wq.ravel()
    n = modes.n

    phi = modes.shape(x, 0)  # (n, Q)
    ddphi = modes.shape(x, 2)
    rw = rhoA * w

    sphi = phi @ rw
    xphi = phi @ (rw * x)
    Mpp = (phi * rw) @ phi.T
    Kpp = (ddphi * (EI * w)) @ ddphi.T
    Mpp = 0.5 * (Mpp + Mpp.T)
    Kpp = 0.5 * (Kpp + Kpp.T)
    ends = np.array([0.0, L])
    phiL = modes.shape(ends, 0)[:, 1]
    dphiL = modes.shape(ends, 1)[:, 1]

    # S only for the n (n + 1) / 2 pairs a <= b ("packed"); unpacking with ip makes every
    # symmetry of SL, Sbar, XS, T3 and T4 exact.
    F, C, ip = slope_products(modes, edges, xq.shape[1])
    S = S_nodes(F, C, edges)  # (n_pairs, Q)
    del F
    SL = C[:, -1][ip]
    Sbar = (S @ rw)[ip]
    XS = (S @ (rw * x))[ip]
    T3 = ((phi * rw) @ S.T)[:, ip]  # (n, n, n)
    # T4 = G[ip, ip] with the Gram matrix G = (S sqrt(rw)) (S sqrt(rw))^T of the pairs: one
    # symmetric BLAS product (syrk) of (n_pairs, Q), an eighth of the flops of the full
    # (n^2, Q) product, and G is exactly symmetric.
    B = S * np.sqrt(rw)
    del S
    G = B @ B.T  # (n_pairs, n_pairs)
    del B
    T4 = np.empty((n, n, n, n))
    for a in range(n):  # unpack one slab at a time (no (n^2, n_pairs) temporary)
        T4[a] = G[ip[a]][:, ip]
    del G
    return LinkIntegrals(
        m=m,
        s1=s1,
        J0=J0,
        sphi=sphi,
        xphi=xphi,
        Mpp=Mpp,
        Kpp=Kpp,
        phiL=phiL,
        dphiL=dphiL,
        SL=SL,
        Sbar=Sbar,
        XS=XS,
        T3=T3,
        T4=T4,
    )

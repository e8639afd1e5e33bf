"""``planned``: a self-motion planned over the whole motion, ``eps1(t) = B(q) s(t)``.

The greedy strategies choose eps1 from the state of each step; ``planned`` plays back a
self-motion chosen beforehand for the whole horizon (``flexarm optimal`` computes one by
direct shooting over the compiled simulator, :mod:`flexarm.studies.optimal`)::

    eps1(t) = B(q) s(t),        q'' = J^+ (x''_c - J' q') + N eps1     (eq. (3), step.finish)

* ``s(t)`` has one component per self-motion direction (``n_d``: the basis' columns, else
  ``n_R - 2``, the redundancy of the planar 2-D task), each a clamped cubic
  B-spline with ``K`` coefficients on uniform knots over ``[0, horizon]``:
  the knot vector is ``0, 0, 0, 0, h, 2h, ..., (K - 4) h, horizon x 4`` with
  ``h = horizon / (K - 3)``, so ``s(0)`` is the first coefficient and ``s`` tends to the last
  one at the horizon.  From ``horizon`` on, ``s = 0`` (the plain pseudo-inverse, plus the
  null-space damping if one is set).  The coefficients are stored direction-major,
  ``coefficients[d K + k]``, in rad/s^2.
* ``B(q)``, the self-motion directions, (n_R, n_d):

  - one redundant joint (n_R = 3, ``basis`` empty): the unit null-space vector of J with its
    sign fixed continuously, the cofactor (cross) product of J's two rows,
    ``n = J[0, :] x J[1, :] / |J[0, :] x J[1, :]|``.  ``J n = 0`` and ``|n| = 1``; the
    unnormalised vector is a polynomial in J (so it never flips sign) and its norm is the
    manipulability ``sqrt(det(J J^T))``, zero only at a kinematic singularity (there
    ``eps1 = 0``).  Then ``N eps1 = eps1`` and ``s`` is the self-motion acceleration itself.
  - otherwise ``B = E``, a fixed (n_R, n_d) matrix (``basis``, row-major; default: the last
    ``n_d`` unit vectors), projected by N in ``step.finish``: ``N E s``.  It spans the null
    space wherever ``E^T Z(q)`` (Z an orthonormal null-space basis) is nonsingular;
    :mod:`flexarm.studies.optimal` takes for E the null-space basis at the initial
    configuration (:func:`null_basis`), and so does a spatial arm (3-D position or 6-D pose
    task, ``n_d = n_R - 3`` or ``n_R - 6``) given no basis (:mod:`flexarm.spatial.run`).

With no coefficients (the default) or all of them zero, ``planned`` is ``pseudoinverse`` exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from flexarm._jit import njit
from flexarm._linalg import Arena, take1
from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.model import ArmModel
from flexarm.strategies.base import (
    Layout,
    StepArrays,
    Strategy,
    check_numbers,
    check_positive,
    register,
)
from flexarm.strategies.diagnostics import EPS1_NORM, Diagnostic

#: Below this |J[0] x J[1]| [m^2] (a kinematic singularity) the direction is not defined: eps1 = 0.
N_FLOOR = 1e-12

#: s = 0 from ``horizon (1 - HORIZON_RTOL)`` on (so that a sample at the horizon, k dt up to
#: rounding, already has the plain pseudo-inverse, as the task's acceleration does).
HORIZON_RTOL = 1e-10


@njit(inline="always")
def _knot(i: int, K: int, T: float) -> float:
    """Knot i of the clamped uniform cubic knot vector of K coefficients over [0, T]."""
    x = (i - 3) * T / (K - 3)
    return min(max(x, 0.0), T)


@njit
def bspline_value(c: FloatArray, T: float, u: float) -> float:
    """The clamped uniform cubic B-spline with coefficients ``c`` over [0, T] at ``u`` (de Boor).

    Zero outside ``[0, T (1 - HORIZON_RTOL))``; K = ``c.shape[0]`` >= 4.
    """
    K = c.shape[0]
    if K < 4 or u < 0.0 or u >= T * (1.0 - HORIZON_RTOL):
        return 0.0
    h = T / (K - 3)
    j = int(u / h)
    if j > K - 4:
        j = K - 4
    mu = j + 3
    d0 = c[mu - 3]
    d1 = c[mu - 2]
    d2 = c[mu - 1]
    d3 = c[mu]
    for r in range(1, 4):
        # jj = 3 .. r, downwards (unrolled over the four de Boor points)
        i = mu
        a = (u - _knot(i, K, T)) / max(_knot(i + 4 - r, K, T) - _knot(i, K, T), 1e-300)
        d3 = (1.0 - a) * d2 + a * d3
        if r <= 2:
            i = mu - 1
            a = (u - _knot(i, K, T)) / max(_knot(i + 4 - r, K, T) - _knot(i, K, T), 1e-300)
            d2 = (1.0 - a) * d1 + a * d2
        if r <= 1:
            i = mu - 2
            a = (u - _knot(i, K, T)) / max(_knot(i + 4 - r, K, T) - _knot(i, K, T), 1e-300)
            d1 = (1.0 - a) * d0 + a * d1
    return d3


#: The parameters of ``planned``: the spline's end [s], K, n_d, whether the fixed basis E is
#: used (else the unit null-space vector of a 3-joint arm), E (n_R n_d, row-major) and the
#: coefficients (n_d K, direction-major).
PLANNED = Layout(
    "horizon", "K", "n_d", "use_basis", ("basis", "n_q*n_d"), ("coefficients", "n_d*K")
)
_PL = PLANNED.at


@njit
def planned_kernel(
    params: FloatArray, model: ArmModel, st: StepArrays, diag: FloatArray, ar: Arena
) -> FloatArray:
    """eps1 = B(q) s(t) (module docstring).

    params: :data:`PLANNED`.
    diag: |eps1| [rad/s^2].
    """
    t = st.t
    J = st.J
    nq = J.shape[1]
    T = params[_PL.horizon]
    K = int(params[_PL.K])
    nd = int(params[_PL.n_d])
    use_basis = params[_PL.use_basis] > 0.5
    e0 = _PL.basis
    c0 = e0 + nq * nd
    eps = take1(ar, nq)
    for i in range(nq):
        eps[i] = 0.0
    if K >= 4 and T > 0.0:
        if not use_basis:
            n0 = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
            n1 = J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]
            n2 = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
            nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            if nn > N_FLOOR:
                s = bspline_value(params[c0 : c0 + K], T, t)
                eps[0] = s * n0 / nn
                eps[1] = s * n1 / nn
                eps[2] = s * n2 / nn
        else:
            for d in range(nd):
                s = bspline_value(params[c0 + d * K : c0 + (d + 1) * K], T, t)
                for i in range(nq):
                    eps[i] += params[e0 + i * nd + d] * s
    n2_ = 0.0
    for i in range(nq):
        n2_ += eps[i] * eps[i]
    if diag.shape[0] > 0:
        diag[0] = math.sqrt(n2_)
    return eps


def null_basis(J: FloatArray) -> FloatArray:
    """A null-space basis of a task Jacobian ``J`` (m, n_R): (n_R, n_d), orthonormal columns.

    For the planar 2 x 3 Jacobian the unit cofactor vector (the direction ``planned`` uses
    without a basis); otherwise the right singular vectors past J's numerical rank (singular
    values above ``max(m, n_R) eps s_max``, numpy's ``matrix_rank`` rule): ``n_d = n_R - 2`` for
    a planar arm of full rank, ``n_R - 3`` or ``n_R - 6`` for a spatial position or pose task,
    more where the task's rows are dependent (a planar arm described in 3-D has a zero row).
    """
    J = np.asarray(J, dtype=float)
    if J.shape == (2, 3):
        n = np.cross(J[0], J[1])
        return (n / max(float(np.linalg.norm(n)), 1e-300))[:, None]
    _, sv, vt = np.linalg.svd(J)
    tol = (sv[0] if sv.size else 0.0) * max(J.shape) * np.finfo(float).eps
    rank = int(np.sum(sv > tol))
    return np.ascontiguousarray(vt[rank:].T)


def default_basis(n_q: int) -> FloatArray:
    """The default fixed basis E for n_R > 3: the last n_R - 2 unit vectors, (n_R, n_d)."""
    nd = n_q - 2
    E = np.zeros((n_q, nd))
    for d in range(nd):
        E[2 + d, d] = 1.0
    return E


@register
@dataclass(frozen=True)
class Planned(Strategy):
    """A self-motion planned over the whole motion, ``eps1 = B(q) s(t)`` (module docstring).

    Attributes:
        coefficients: the B-spline coefficients of s [rad/s^2], direction-major
            (``n_d K`` values, K >= 4 per direction; empty: s = 0).
        horizon: the spline's end [s] (``flexarm optimal``: the motion's end); s = 0 after it.
        basis: the fixed directions E, (n_R, n_d) row-major (empty: the unit null-space vector
            for n_R = 3, the last n_d unit vectors otherwise).
        null_damping: null-space velocity damping time [s] (see :class:`Strategy`; 0 here).
    """

    coefficients: tuple[float, ...] = ()
    horizon: float = 0.0
    basis: tuple[float, ...] = ()
    null_damping: float = 0.0
    name: ClassVar[str] = "planned"
    description: ClassVar[str] = (
        "self-motion planned over the whole motion: eps1 = B(q) s(t), s a cubic B-spline "
        "(flexarm optimal)"
    )
    kernel_code: ClassVar[int | None] = 8
    kernel: ClassVar[Any] = staticmethod(planned_kernel)
    layout: ClassVar[Layout] = PLANNED
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = (EPS1_NORM,)

    def __post_init__(self) -> None:
        check_positive("horizon", self.horizon, allow_zero=True)
        check_positive("null_damping", self.null_damping, allow_zero=True)
        for key in ("coefficients", "basis"):
            check_numbers(key, getattr(self, key))
        if self.coefficients and self.horizon <= 0:
            raise InvalidConfig(
                "strategy.horizon must be > 0 when strategy.coefficients are given (the "
                f"spline's end [s]), got {self.horizon!r}",
                "strategy.horizon",
                self.horizon,
            )

    def n_directions(self, n_q: int) -> int:
        """n_d, the self-motion directions: the basis' columns, else ``n_R - 2`` (planar)."""
        if self.basis:
            return max(1, len(self.basis) // max(1, n_q))
        return max(1, n_q - 2)

    def n_knots(self, n_q: int) -> int:
        """K, the coefficients per self-motion direction."""
        return len(self.coefficients) // self.n_directions(n_q)

    def bind(self, n_q: int, n_f: int) -> None:
        """Check the coefficients and the basis against the arm's redundancy."""
        if n_q < 3:
            raise InvalidConfig(
                f"strategy 'planned' needs a redundant arm (>= 3 joints), this one has {n_q}",
                "strategy.name",
                "planned",
            )
        if self.basis and (len(self.basis) % n_q != 0 or len(self.basis) // n_q >= n_q):
            raise InvalidConfig(
                f"strategy.basis has {len(self.basis)} entries; it needs n_R x n_d = "
                f"{n_q} x n_d entries (row-major), 1 <= n_d < n_R = {n_q}",
                "strategy.basis",
                len(self.basis),
            )
        nd = self.n_directions(n_q)
        nc = len(self.coefficients)
        if nc and (nc % nd != 0 or nc // nd < 4):
            raise InvalidConfig(
                f"strategy.coefficients has {nc} entries; the "
                f"{'basis' if self.basis else 'arm'} has {nd} self-motion "
                f"direction{'s' if nd != 1 else ''}, so it needs {nd} x K entries with K >= 4",
                "strategy.coefficients",
                nc,
            )

    def slot_values(self, n_q: int, n_f: int) -> dict[str, Any]:
        """:data:`PLANNED`: the horizon, K, n_d, whether the basis is used, E, the coefficients."""
        nd = self.n_directions(n_q)
        K = self.n_knots(n_q)
        if self.basis:
            E = np.asarray(self.basis, dtype=float)
        elif n_q != 3:
            E = default_basis(n_q).ravel()
        else:
            E = np.zeros(n_q * nd)
        return {
            "horizon": float(self.horizon),
            "K": float(K),
            "n_d": float(nd),
            "use_basis": bool(self.basis) or n_q != 3,
            "basis": E,
            "coefficients": np.asarray(self.coefficients, dtype=float) if K else np.zeros(0),
        }

    def slot_sizes(self, n_q: int, n_f: int) -> dict[str, int]:
        """The sizes of the basis and the coefficients: n_d and K."""
        return {"n_q": n_q, "n_d": self.n_directions(n_q), "K": self.n_knots(n_q)}

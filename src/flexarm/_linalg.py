"""Small dense linear algebra for the kernels, with ABSOLUTE singular-value cut-offs.

With one redundant joint, ``A = P^T G (I - J^+ J)`` has rank 1 and its other singular values
are rounding noise (~1e-16 |A|).  A pseudo-inverse with a *relative* cut-off (numpy's default
``rcond``, MATLAB's ``pinv``) may invert that noise; the product ``N A^+ b`` then leaves the
null space of ``J`` and the nominal end-effector is pushed off its path (docs/method.md,
"Absolute cut-offs").  Every pseudo-inverse in flexarm goes through :func:`pinv_abs`, which
drops singular values below ``atol + rtol * s_max`` with a non-zero absolute floor.

The matrices of a step are tiny (2 x n_R, n_F x n_R, n_F x n_F), so the kernels here are
explicit loops compiled by numba (:mod:`flexarm._jit`): a one-sided Jacobi SVD (Hestenes),
which resolves small singular values to ``eps * s_max`` (squaring the matrix, as an SVD through
the eigenvalues of ``A^T A`` would, cannot tell rank-1 noise from the 1e-9 floor); a cyclic
Jacobi symmetric eigensolver; Cholesky.  For a 2 x n Jacobian the pseudo-inverse is the closed
form ``J^T (J J^T)^-1`` through the 2 x 2 eigen-decomposition of ``J J^T`` with the same
absolute cut-off (:func:`pinv_2xn`).  No LAPACK call, no allocation beyond the results.
"""

from __future__ import annotations

import math

import numpy as np

from flexarm._jit import matrix_view, njit
from flexarm._types import FloatArray, IntArray

#: A scratch arena: a float buffer and the position of its first free entry (:func:`take`).
Arena = tuple[FloatArray, IntArray]

#: Default absolute singular-value floor [same unit as the matrix entries].
ATOL = 1e-10
#: Default relative singular-value cut-off (times the largest singular value).
RTOL = 1e-10
#: Jacobi sweeps (quadratic convergence: tiny matrices need 3-6).
_MAX_SWEEPS = 60


@njit(inline="always")
def copy_into(dst: FloatArray, src: FloatArray) -> None:
    """``dst[:] = src`` for 1-D arrays of equal length, as a loop (no broadcasting checks)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@njit(inline="always")
def row_dot(A: FloatArray, i: int, x: FloatArray) -> float:
    """``A[i] . x`` summed over the entries of ``x`` in order."""
    acc = 0.0
    for j in range(x.shape[0]):
        acc += A[i, j] * x[j]
    return acc


@njit(inline="always")
def matvec_into(A: FloatArray, x: FloatArray, out: FloatArray) -> None:
    """``out = A x`` (:func:`row_dot` per row of A)."""
    for i in range(A.shape[0]):
        out[i] = row_dot(A, i, x)


@njit(inline="always")
def norm_vec(x: FloatArray) -> float:
    """The Euclidean norm of a 1-D array, ``sqrt(sum x_i^2)`` summed in order."""
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * x[i]
    return math.sqrt(acc)


@njit(inline="always")
def residual_norm(A: FloatArray, b: FloatArray, x: FloatArray) -> float:
    """``|A x - b|`` (each row's residual summed from ``-b_i``)."""
    res = 0.0
    for i in range(A.shape[0]):
        r = -b[i]
        for j in range(A.shape[1]):
            r += A[i, j] * x[j]
        res += r * r
    return math.sqrt(res)


@njit
def arena(size: int) -> Arena:
    """A scratch arena of ``size`` floats: views are carved out of it instead of allocated."""
    return np.zeros(max(int(size), 0)), np.zeros(1, dtype=np.int64)


#: An arena with no room: every :func:`take` falls back to a fresh allocation.
@njit(inline="always")
def no_arena() -> Arena:
    """An empty arena (every :func:`take` allocates)."""
    return np.zeros(0), np.zeros(1, dtype=np.int64)


@njit(inline="always")
def take(ar: Arena, m: int, n: int) -> FloatArray:
    """A zeroed (m, n) array from the arena, or a new one when the arena is full."""
    buf, pos = ar
    p = pos[0]
    k = m * n
    if p + k <= buf.shape[0]:
        pos[0] = p + k
        out = matrix_view(buf[p:], m, n)  # an (m, n) view of buf[p : p + k], not counted
        for i in range(m):
            for j in range(n):
                out[i, j] = 0.0
        return out
    return np.zeros((m, n))


@njit(inline="always")
def take1(ar: Arena, n: int) -> FloatArray:
    """A zeroed (n,) array from the arena, or a new one when the arena is full."""
    buf, pos = ar
    p = pos[0]
    if p + n <= buf.shape[0]:
        pos[0] = p + n
        out = buf[p : p + n]
        for i in range(n):
            out[i] = 0.0
        return out
    return np.zeros(n)


@njit(inline="always")
def matmul_a(A: FloatArray, B: FloatArray, ar: Arena) -> FloatArray:
    """``A @ B`` (m, k) x (k, n) into an array from the arena, each entry summed over k in order."""
    m, kk = A.shape
    n = B.shape[1]
    out = take(ar, m, n)
    for i in range(m):
        for j in range(n):
            acc = 0.0
            for k in range(kk):
                acc += A[i, k] * B[k, j]
            out[i, j] = acc
    return out


@njit(inline="always")
def rotate_columns(X: FloatArray, p: int, q: int, c: float, s: float) -> None:
    """The plane rotation of the Jacobi methods on columns p, q of X, in place.

    ``x_p, x_q <- c x_p - s x_q, s x_p + c x_q`` (row by row).
    """
    for i in range(X.shape[0]):
        xp = X[i, p]
        xq = X[i, q]
        X[i, p] = c * xp - s * xq
        X[i, q] = s * xp + c * xq


@njit
def _hestenes(A: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray, FloatArray]:
    """One-sided Jacobi SVD of an m x n matrix with m >= n: ``A = U diag(s) V^T``.

    Returns U (m, n) with orthonormal columns (zero columns for zero singular values),
    s (n,) descending, V (n, n); all from the arena ``ar``.
    """
    m, n = A.shape
    U = take(ar, m, n)
    for i in range(m):
        for j in range(n):
            U[i, j] = A[i, j]
    V = take(ar, n, n)
    for j in range(n):
        V[j, j] = 1.0
    for _sweep in range(_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(m):
                    up = U[i, p]
                    uq = U[i, q]
                    alpha += up * up
                    beta += uq * uq
                    gamma += up * uq
                if gamma == 0.0 or abs(gamma) <= 1e-15 * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                rotate_columns(U, p, q, c, s)
                rotate_columns(V, p, q, c, s)
        if not rotated:
            break
    sv = take1(ar, n)
    for j in range(n):
        acc = 0.0
        for i in range(m):
            acc += U[i, j] * U[i, j]
        sv[j] = math.sqrt(acc)
    # stable insertion sort by descending singular value, swapping the columns along
    for j in range(1, n):
        k = j
        while k > 0 and sv[k] > sv[k - 1]:
            sv[k], sv[k - 1] = sv[k - 1], sv[k]
            for i in range(m):
                U[i, k], U[i, k - 1] = U[i, k - 1], U[i, k]
            for i in range(n):
                V[i, k], V[i, k - 1] = V[i, k - 1], V[i, k]
            k -= 1
    for j in range(n):
        inv = 1.0 / sv[j] if sv[j] > 0.0 else 0.0
        for i in range(m):
            U[i, j] *= inv
    return U, sv, V


@njit
def svd_a(A: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Thin SVD ``A = U diag(s) V^T`` of a small matrix, s descending, from the arena ``ar``.

    Args:
        A: (m, n).
        ar: scratch arena (:func:`no_arena`: every array allocated).

    Returns:
        ``(U, s, V)`` with shapes (m, r), (r,), (n, r), r = min(m, n).
    """
    m, n = A.shape
    if m >= n:
        return _hestenes(A, ar)
    At = take(ar, n, m)
    for i in range(m):
        for j in range(n):
            At[j, i] = A[i, j]
    U, s, V = _hestenes(At, ar)
    return V, s, U


@njit(inline="always")
def pinv_from_svd_into(
    U: FloatArray, s: FloatArray, V: FloatArray, atol: float, rtol: float, out: FloatArray
) -> int:
    """``out += sum_k v_k u_k^T / s_k`` over ``s_k > atol + rtol * s_max``: the numerical rank.

    The pseudo-inverse of ``A = U diag(s) V^T`` (s descending, non-empty; U (m, r), V (n, r))
    into the zeroed ``out`` (n, m), with the cut-off of :func:`pinv_abs` (:func:`rank_of`).
    """
    n = V.shape[0]
    m = U.shape[0]
    tol = atol + rtol * s[0]
    rank = 0
    for k in range(s.shape[0]):
        if s[k] > tol:
            rank += 1
            inv = 1.0 / s[k]
            for i in range(n):
                vik = V[i, k] * inv
                for j in range(m):
                    out[i, j] += vik * U[j, k]
    return rank


@njit
def pinv_abs_a(
    A: FloatArray, atol: float, rtol: float, ar: Arena
) -> tuple[FloatArray, int, FloatArray]:
    """:func:`pinv_abs` with its arrays from the arena ``ar``."""
    m, n = A.shape
    out = take(ar, n, m)
    if m == 0 or n == 0:
        return out, 0, take1(ar, 0)
    U, s, V = svd_a(A, ar)
    return out, pinv_from_svd_into(U, s, V, atol, rtol, out), s


@njit
def pinv_lapack(A: FloatArray, atol: float, rtol: float) -> tuple[FloatArray, int, FloatArray]:
    """:func:`pinv_abs` through LAPACK's SVD (``gesdd``), as MATLAB's and numpy's ``pinv`` do.

    Only for imitating those tools: LAPACK resolves the small singular values of a
    rank-deficient matrix less accurately than the Jacobi SVD, so a pseudo-inverse with a
    relative cut-off inverts LAPACK's rounding noise, which is what such a tool does.
    """
    m, n = A.shape
    out = np.zeros((n, m))
    if m == 0 or n == 0:
        return out, 0, np.zeros(0)
    U, s, Vt = np.linalg.svd(np.ascontiguousarray(A), full_matrices=False)
    return out, pinv_from_svd_into(U, s, Vt.T, atol, rtol, out), s


@njit
def pinv_abs(
    A: FloatArray, atol: float = ATOL, rtol: float = RTOL
) -> tuple[FloatArray, int, FloatArray]:
    """Moore-Penrose pseudo-inverse with an absolute + relative singular-value cut-off.

    Singular values ``s_k <= atol + rtol * s_max`` are treated as exact zeros.

    Args:
        A: matrix, shape (m, n).
        atol: absolute floor on kept singular values [unit of A].
        rtol: relative floor, times the largest singular value.

    Returns:
        ``(A_pinv, rank, s)``: the pseudo-inverse, shape (n, m); the numerical rank; the
        singular values of ``A`` in descending order, (min(m, n),).
    """
    return pinv_abs_a(A, atol, rtol, no_arena())


@njit(inline="always")
def pinv_qr_into(J: FloatArray, atol: float, out: FloatArray, ar: Arena) -> bool:
    """``J^+ = Q R^-T`` of a wide ``J`` (m <= n) of full row rank, by Householder QR of ``J^T``.

    ``J^T = Q R`` (Q (n, m) with orthonormal columns, R (m, m) upper triangular), so
    ``J^+ = J^T (J J^T)^-1 = Q R^-T``, as accurate as the SVD (no normal equations).  The rank
    test is a bound: ``sigma_min(J) = sigma_min(R) >= 1 / |R^-1|_F``; when that bound is above
    ``atol`` every singular value is kept by :func:`pinv_abs`'s cut-off (``rtol = 0``) and
    ``out`` is the same pseudo-inverse to rounding.  Otherwise (a rank-deficient or nearly
    singular ``J``, or ``m > n``) returns False with ``out`` unspecified: take the SVD then.

    Args:
        J: (m, n).
        atol: the absolute singular-value floor.
        out: (n, m), receives ``J^+``.
        ar: scratch arena (three (n, m) and one (m, m) arrays).
    """
    m, n = J.shape
    if m > n or m == 0:
        return False
    A = take(ar, n, m)  # J^T, then R in its top m rows
    V = take(ar, n, m)  # the Householder vectors, column k from row k
    Q = take(ar, n, m)
    Ri = take(ar, m, m)
    for i in range(m):
        for j in range(n):
            A[j, i] = J[i, j]
    for k in range(m):
        xx = 0.0
        for i in range(k, n):
            xx += A[i, k] * A[i, k]
        nx = math.sqrt(xx)
        if nx == 0.0:
            return False
        alpha = -nx if A[k, k] >= 0.0 else nx
        vv = xx - 2.0 * alpha * A[k, k] + alpha * alpha  # |x - alpha e_1|^2
        if vv == 0.0:
            return False
        sc = 1.0 / math.sqrt(vv)
        for i in range(k, n):
            V[i, k] = A[i, k] * sc
        V[k, k] = (A[k, k] - alpha) * sc
        for j in range(k, m):  # A <- (I - 2 v v^T) A
            d = 0.0
            for i in range(k, n):
                d += V[i, k] * A[i, j]
            for i in range(k, n):
                A[i, j] -= 2.0 * d * V[i, k]
    for i in range(m):
        Q[i, i] = 1.0
    for k in range(m - 1, -1, -1):  # Q = H_0 ... H_{m-1} [I; 0]
        for j in range(m):
            d = 0.0
            for i in range(k, n):
                d += V[i, k] * Q[i, j]
            for i in range(k, n):
                Q[i, j] -= 2.0 * d * V[i, k]
    fro = 0.0
    for j in range(m - 1, -1, -1):  # R^-1 by back substitution (R[k, k] = alpha_k != 0)
        Ri[j, j] = 1.0 / A[j, j]
        for i in range(j - 1, -1, -1):
            acc = 0.0
            for l in range(i + 1, j + 1):
                acc += A[i, l] * Ri[l, j]
            Ri[i, j] = -acc / A[i, i]
    for i in range(m):
        for j in range(m):
            fro += Ri[i, j] * Ri[i, j]
    if not (atol * math.sqrt(fro) < 1.0):  # sigma_min may be <= atol (or a NaN)
        return False
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(j, m):  # R^-T[k, j] = Ri[j, k], zero for k < j
                acc += Q[i, k] * Ri[j, k]
            out[i, j] = acc
    return True


@njit(inline="always")
def rank_of(s: FloatArray, atol: float, rtol: float) -> int:
    """The numerical rank of a matrix from its singular values ``s`` (descending, non-empty).

    The cut-off of :func:`pinv_abs`: ``s_k > atol + rtol * s_max`` count.
    """
    tol = atol + rtol * s[0]
    r = 0
    for k in range(s.shape[0]):
        if s[k] > tol:
            r += 1
    return r


@njit(inline="always")
def sym_eig2(a: float, b: float, c: float) -> tuple[float, float, float, float]:
    """Eigen-decomposition of the symmetric 2 x 2 matrix [[a, b], [b, c]].

    Returns:
        ``(l1, l2, u0, u1)``: eigenvalues l1 >= l2 and the unit eigenvector (u0, u1) of l1
        (the other is (-u1, u0)).
    """
    half = 0.5 * (a - c)
    r = math.hypot(half, b)
    mean = 0.5 * (a + c)
    l1 = mean + r
    l2 = mean - r
    if r == 0.0:
        return l1, l2, 1.0, 0.0
    # rotation angle: tan(2 phi) = 2 b / (a - c), eigenvector (cos phi, sin phi) of l1
    phi = 0.5 * math.atan2(b, half)
    return l1, l2, math.cos(phi), math.sin(phi)


@njit(inline="always")
def gram_2xn(J: FloatArray) -> tuple[float, float, float]:
    """The entries ``(a, b, c)`` of the symmetric 2 x 2 ``J J^T = [[a, b], [b, c]]``, J (2, n)."""
    a = 0.0
    b = 0.0
    c = 0.0
    for j in range(J.shape[1]):
        a += J[0, j] * J[0, j]
        b += J[0, j] * J[1, j]
        c += J[1, j] * J[1, j]
    return a, b, c


@njit(inline="always")
def singular_values_2xn(J: FloatArray) -> tuple[float, float]:
    """The two singular values of a 2 x n matrix, largest first, in closed form.

    The square roots of the eigenvalues of the 2 x 2 ``J J^T`` (:func:`sym_eig2`), as
    :func:`pinv_2xn_into` computes them: the ``sigma_min(J)`` and manipulability ``s_max
    s_min`` of eq. (28), without an SVD.
    """
    a, b, c = gram_2xn(J)
    l1, l2, _, _ = sym_eig2(a, b, c)
    return math.sqrt(max(l1, 0.0)), math.sqrt(max(l2, 0.0))


@njit(inline="always")
def pinv_2xn_into(J: FloatArray, atol: float, out: FloatArray) -> tuple[float, float]:
    """Closed-form pseudo-inverse of a 2 x n matrix with an absolute singular-value floor.

    ``J^+ = J^T U diag(1/s_k^2) U^T`` over the singular values ``s_k > atol`` of J, with
    ``J J^T = U diag(s^2) U^T`` decomposed in closed form (:func:`sym_eig2`); for full rank
    this is ``J^T (J J^T)^-1``.

    Args:
        J: (2, n) [m/rad].
        atol: absolute floor on the kept singular values [m/rad].
        out: (n, 2), receives J^+.

    Returns:
        ``(s_max, s_min)``, the two singular values of J.
    """
    n = J.shape[1]
    a, b, c = gram_2xn(J)
    l1, l2, u0, u1 = sym_eig2(a, b, c)
    s1 = math.sqrt(max(l1, 0.0))
    s2 = math.sqrt(max(l2, 0.0))
    # W = U diag(1/s^2 kept) U^T, 2 x 2
    w00 = 0.0
    w01 = 0.0
    w11 = 0.0
    if s1 > atol:
        k = 1.0 / l1
        w00 += k * u0 * u0
        w01 += k * u0 * u1
        w11 += k * u1 * u1
    if s2 > atol:
        k = 1.0 / l2
        w00 += k * u1 * u1
        w01 -= k * u0 * u1
        w11 += k * u0 * u0
    for j in range(n):
        out[j, 0] = J[0, j] * w00 + J[1, j] * w01
        out[j, 1] = J[0, j] * w01 + J[1, j] * w11
    return s1, s2


@njit
def pinv_2xn(J: FloatArray, atol: float) -> tuple[FloatArray, float, float]:
    """:func:`pinv_2xn_into` into a new array: ``(J_pinv, s_max, s_min)``."""
    out = np.empty((J.shape[1], 2))
    s1, s2 = pinv_2xn_into(J, atol, out)
    return out, s1, s2


@njit(inline="always")
def null_projector_into(J: FloatArray, J_pinv: FloatArray, N: FloatArray) -> None:
    """Null-space projector ``N = I - J^+ J`` of eq. (3) into ``N``, symmetrised against rounding.

    Args:
        J: Jacobian, shape (m, n).
        J_pinv: its pseudo-inverse, shape (n, m).
        N: (n, n), receives the projector: symmetric, idempotent, ``J N = 0`` to rounding.
    """
    m, n = J.shape
    for i in range(n):
        for j in range(i, n):
            pij = 0.0
            pji = 0.0
            for k in range(m):
                pij += J_pinv[i, k] * J[k, j]
                pji += J_pinv[j, k] * J[k, i]
            v = -0.5 * (pij + pji)
            if i == j:
                v += 1.0
            N[i, j] = v
            N[j, i] = v


@njit(inline="always")
def cholesky_into(M: FloatArray, Lc: FloatArray) -> None:
    """Lower Cholesky factor of a small symmetric positive-definite matrix, into ``Lc``.

    Only the lower triangle of ``Lc`` is written (the upper is never read).  A non-positive
    pivot (M not positive definite) gives NaN entries, which the simulation's finite-state
    check turns into a clean divergence.
    """
    n = M.shape[0]
    for j in range(n):
        acc = M[j, j]
        for k in range(j):
            acc -= Lc[j, k] * Lc[j, k]
        d = math.sqrt(acc) if acc > 0.0 else math.nan
        Lc[j, j] = d
        for i in range(j + 1, n):
            acc = M[i, j]
            for k in range(j):
                acc -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = acc / d


@njit(inline="always")
def cho_solve_into(Lc: FloatArray, b: FloatArray, y: FloatArray) -> None:
    """Solve ``L L^T y = b`` for y (into ``y``; ``y`` may be ``b``)."""
    n = Lc.shape[0]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= Lc[i, k] * y[k]
        y[i] = acc / Lc[i, i]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= Lc[k, i] * y[k]
        y[i] = acc / Lc[i, i]


@njit
def sym_eigh_a(S: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray]:
    """Eigen-decomposition of a small symmetric matrix by cyclic Jacobi rotations.

    Returns:
        ``(w, V)``: eigenvalues ascending, (n,); orthonormal eigenvectors as columns, (n, n);
        both from the arena ``ar``.
    """
    n = S.shape[0]
    A = take(ar, n, n)
    for i in range(n):
        for j in range(n):
            A[i, j] = 0.5 * (S[i, j] + S[j, i])
    V = take(ar, n, n)
    for i in range(n):
        V[i, i] = 1.0
    for _sweep in range(_MAX_SWEEPS):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += A[i, i] * A[i, i]
            for j in range(i + 1, n):
                off += A[i, j] * A[i, j]
        if off <= 1e-32 * diag or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                rotate_columns(A, p, q, c, s)
                rotate_columns(A.T, p, q, c, s)  # the rows p, q
                rotate_columns(V, p, q, c, s)
    w = take1(ar, n)
    for i in range(n):
        w[i] = A[i, i]
    # stable insertion sort, ascending, swapping the eigenvectors along
    for j in range(1, n):
        k = j
        while k > 0 and w[k] < w[k - 1]:
            w[k], w[k - 1] = w[k - 1], w[k]
            for i in range(n):
                V[i, k], V[i, k - 1] = V[i, k - 1], V[i, k]
            k -= 1
    return w, V


@njit(inline="always")
def _gen_eigh2(K: FloatArray, M: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray]:
    """:func:`gen_eigh_a` of a 2 x 2 pencil in closed form (the one Jacobi rotation exactly).

    ``M = L L^T`` (2 x 2 Cholesky), ``S = L^-1 K L^-T`` decomposed by :func:`sym_eig2`,
    ``P = L^-T V``.
    """
    l00 = math.sqrt(M[0, 0]) if M[0, 0] > 0.0 else math.nan
    l10 = M[1, 0] / l00
    r = M[1, 1] - l10 * l10
    l11 = math.sqrt(r) if r > 0.0 else math.nan
    # L^-1 = [[i00, 0], [i10, i11]]
    i00 = 1.0 / l00
    i11 = 1.0 / l11
    i10 = -l10 * i00 * i11
    # S = L^-1 K L^-T (symmetric; K symmetrised)
    k01 = 0.5 * (K[0, 1] + K[1, 0])
    s00 = i00 * i00 * K[0, 0]
    s01 = i00 * (i10 * K[0, 0] + i11 * k01)
    s11 = i10 * i10 * K[0, 0] + 2.0 * i10 * i11 * k01 + i11 * i11 * K[1, 1]
    l1, l2, u0, u1 = sym_eig2(s00, s01, s11)
    w = take1(ar, 2)
    w[0] = l2  # ascending
    w[1] = l1
    # V = [[-u1, u0], [u0, u1]] (columns: the eigenvectors of l2, l1); P = L^-T V
    P = take(ar, 2, 2)
    P[0, 0] = i00 * -u1 + i10 * u0
    P[1, 0] = i11 * u0
    P[0, 1] = i00 * u0 + i10 * u1
    P[1, 1] = i11 * u1
    return w, P


@njit
def gen_eigh_a(K: FloatArray, M: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray]:
    """:func:`gen_eigh` with its arrays from the arena ``ar``."""
    n = M.shape[0]
    if n == 2:
        return _gen_eigh2(K, M, ar)
    Lc = take(ar, n, n)
    cholesky_into(M, Lc)
    # Li = L^-1 (lower triangular)
    Li = take(ar, n, n)
    for j in range(n):
        Li[j, j] = 1.0 / Lc[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc -= Lc[i, k] * Li[k, j]
            Li[i, j] = acc / Lc[i, i]
    # S = Li K Li^T
    T = take(ar, n, n)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(i + 1):
                acc += Li[i, k] * K[k, j]
            T[i, j] = acc
    S = take(ar, n, n)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(j + 1):
                acc += T[i, k] * Li[j, k]
            S[i, j] = acc
    w, V = sym_eigh_a(S, ar)
    # P = Li^T V
    P = take(ar, n, n)
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(i, n):
                acc += Li[k, i] * V[k, j]
            P[i, j] = acc
    return w, P


@njit
def gen_eigh(K: FloatArray, M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Generalised symmetric eigenproblem ``K P = M P diag(w)``, ``P^T M P = I``.

    Cholesky ``M = L L^T``, then the standard problem ``L^-1 K L^-T`` by :func:`sym_eigh_a`.

    Returns:
        ``(w, P)``: eigenvalues ascending, (n,); mass-normalised eigenvectors, (n, n).
    """
    return gen_eigh_a(K, M, no_arena())

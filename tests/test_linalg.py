"""The small dense kernels of flexarm._linalg against LAPACK (through numpy and scipy)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from flexarm._linalg import arena, gen_eigh, gen_eigh_a, pinv_abs, pinv_qr_into


def _pencil(seed: int, n: int, stiff: float) -> tuple[np.ndarray, np.ndarray]:
    """A random SPD mass matrix and PSD stiffness matrix of size n."""
    rng = np.random.default_rng(seed)
    B = rng.normal(size=(n, n))
    M = B @ B.T + 0.05 * np.eye(n)
    C = rng.normal(size=(n, n))
    return (C @ C.T) * stiff, M


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 4),
    log_stiff=st.floats(-2.0, 6.0),
)
def test_generalised_eigenproblem_matches_lapack(seed, n, log_stiff):
    """K P = M P diag(w), P^T M P = I, w ascending and equal to scipy's, for n = 1..4.

    n = 2 goes through the closed form, the other sizes through Cholesky + Jacobi.
    """
    K, M = _pencil(seed, n, 10.0**log_stiff)
    w, P = gen_eigh(K, M)
    ref = sla.eigh(K, M, eigvals_only=True)
    scale = max(1.0, float(np.max(np.abs(ref))))
    np.testing.assert_allclose(w, ref, rtol=0, atol=1e-9 * scale)
    assert np.all(np.diff(w) >= 0)
    np.testing.assert_allclose(P.T @ M @ P, np.eye(n), atol=1e-9)
    np.testing.assert_allclose(K @ P, M @ P @ np.diag(w), atol=1e-9 * scale)


def test_closed_form_2x2_agrees_with_the_general_path():
    """The 2 x 2 closed form and Jacobi (on a 2 x 2 block padded to 3 x 3) give one spectrum."""
    K, M = _pencil(7, 2, 1e3)
    w2, P2 = gen_eigh_a(K, M, arena(64))
    K3 = np.zeros((3, 3))
    M3 = np.eye(3)
    K3[:2, :2] = K
    M3[:2, :2] = M
    K3[2, 2] = 1e9  # a decoupled stiff third coordinate, last in ascending order
    w3, P3 = gen_eigh_a(K3, M3, arena(64))
    np.testing.assert_allclose(w3[:2], w2, rtol=1e-12)
    for j in range(2):  # the same mode up to sign
        a, b = P3[:2, j], P2[:, j]
        assert min(np.abs(a - b).max(), np.abs(a + b).max()) < 1e-10


@pytest.mark.parametrize("shape", [(2, 3), (3, 2), (3, 3), (2, 5)])
def test_pinv_with_absolute_floor_matches_numpy_on_full_rank(shape):
    A = np.random.default_rng(1).normal(size=shape)
    Ap, rank, s = pinv_abs(A, 1e-10, 0.0)
    assert rank == min(shape)
    np.testing.assert_allclose(Ap, np.linalg.pinv(A), atol=1e-12)
    np.testing.assert_allclose(s, np.linalg.svd(A, compute_uv=False), atol=1e-12)


def test_pinv_drops_rank_one_noise_that_a_relative_cutoff_keeps():
    """A rank-1 2 x 3 matrix plus 1e-14 noise: the absolute floor 1e-9 keeps rank 1."""
    rng = np.random.default_rng(2)
    A = np.outer(rng.normal(size=2), rng.normal(size=3)) + 1e-14 * rng.normal(size=(2, 3))
    Ap, rank, _ = pinv_abs(A, 1e-9, 0.0)
    assert rank == 1
    assert np.linalg.norm(Ap) < 10.0 / np.linalg.norm(A)  # the noise is not inverted
    assert np.linalg.matrix_rank(A, tol=1e-16) == 2  # what a relative cut-off would keep


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    m=st.integers(1, 3),
    extra=st.integers(0, 5),
    log_smin=st.floats(-12.0, 1.0),
)
def test_the_qr_pseudo_inverse_is_the_svds_or_declines(seed, m, extra, log_smin):
    """A wide J (m x n) with singular values from 10^log_smin to 1: where the QR path answers
    it is the SVD pseudo-inverse to the rounding both carry (1e-13 of its largest entry times
    the condition number); it answers whenever sigma_min clears the floor by the bound's
    sqrt(m), and never when sigma_min is at or below it."""
    n = m + extra
    rng = np.random.default_rng(seed)
    U = np.linalg.qr(rng.normal(size=(m, m)))[0]
    V = np.linalg.qr(rng.normal(size=(n, n)))[0][:, :m]
    s = np.geomspace(1.0, 10.0**log_smin, m)
    J = U @ np.diag(s) @ V.T
    atol = 1e-9
    out = np.zeros((n, m))
    ok = pinv_qr_into(J, atol, out, arena(8 * (n + 3) ** 2))
    smin = np.linalg.svd(J, compute_uv=False).min()
    if ok:
        ref = pinv_abs(J, atol, 0.0)[0]
        cond = 1.0 / smin
        assert np.abs(out - ref).max() <= 1e-13 * cond * np.abs(ref).max()
        assert smin > atol
    if smin > 1.01 * np.sqrt(m) * atol:
        assert ok
    if smin <= atol:
        assert not ok


def test_the_qr_pseudo_inverse_declines_a_zero_row_and_a_tall_matrix():
    """A planar arm's 3 x n Jacobian in 3-D has a zero row: the SVD decides (its floor drops
    the zero singular value); a tall matrix is not its case."""
    J = np.zeros((3, 4))
    J[:2] = np.random.default_rng(3).normal(size=(2, 4))
    assert not pinv_qr_into(J, 1e-9, np.zeros((4, 3)), arena(200))
    assert not pinv_qr_into(np.ones((3, 2)), 1e-9, np.zeros((2, 3)), arena(200))

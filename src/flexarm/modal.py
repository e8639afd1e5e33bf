"""Modal analysis of the flexural equations: mode matrix P and frequencies, eqs. (11)-(12).

At a configuration, the flexural block of eq. (6) has the mass matrix ``M(psi)`` and the
stiffness ``K``.  The mode matrix ``P`` solves ``K P = M P diag(omega^2)`` with the mass
normalisation ``P^T M P = I`` and ``P^T K P = diag(omega^2)``, so that ``phi = P eta`` (11)
turns eq. (9) into the uncoupled form (12) with the modal force ``f_g = P^T u``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flexarm._jit import njit
from flexarm._linalg import Arena, gen_eigh_a, no_arena, take, take1
from flexarm.dynamics import dynamics
from flexarm.exceptions import SimulationError
from flexarm.model import ArmModel

FloatArray = NDArray[np.float64]


@njit
def modes_a(M: FloatArray, K: FloatArray, ar: Arena) -> tuple[FloatArray, FloatArray]:
    """:func:`modes` with its arrays from the scratch arena ``ar``."""
    n = M.shape[0]
    if n == 0:
        return take1(ar, 0), take(ar, 0, 0)
    w2, P = gen_eigh_a(K, M, ar)
    omega = take1(ar, n)
    for j in range(n):
        omega[j] = math.sqrt(max(w2[j], 0.0))
        # deterministic sign: the largest-magnitude entry of each mode positive
        big = 0.0
        sgn = 1.0
        for i in range(n):
            if abs(P[i, j]) > big:
                big = abs(P[i, j])
                sgn = 1.0 if P[i, j] >= 0.0 else -1.0
        if sgn < 0.0:
            for i in range(n):
                P[i, j] = -P[i, j]
    return omega, P


@njit
def modes(M: FloatArray, K: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Natural frequencies and mass-normalised mode matrix of (K, M), eqs. (11)-(12).

    Cholesky of M and a Jacobi eigensolver (:func:`flexarm._linalg.gen_eigh`), compiled.

    Args:
        M: flexural mass matrix, (n_F, n_F), symmetric positive definite.
        K: flexural stiffness matrix, (n_F, n_F), symmetric positive semi-definite.

    Returns:
        ``(omega, P)``: frequencies in ascending order, (n_F,) [rad/s]; mode matrix with
        ``P^T M P = I``, (n_F, n_F), each column's largest-magnitude entry made positive.
    """
    return modes_a(M, K, no_arena())


def locked_joint_frequencies(model: ArmModel, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Natural frequencies of the whole arm linearised at ``q`` with its joints locked.

    Args:
        model: the arm.
        q: joint configuration, (n_R,) [rad].

    Returns:
        ``(omega, P)`` as :func:`modes`, from the flexural block of M_s at ``(q, delta = 0)``.
    """
    n = model.n_q + model.n_f
    psi = np.zeros(n)
    psi[: model.n_q] = q
    M = dynamics(model, psi, np.zeros(n)).M[model.n_q :, model.n_q :]
    return modes(M, model.K)


def modal_damping(P: FloatArray, C: FloatArray) -> FloatArray:
    """Modal damping matrix P^T C P; diagonal ``2 xi_i omega_i`` for proportional damping (12)."""
    return P.T @ C @ P


def static_deflection(
    model: ArmModel, q: FloatArray, tol: float = 1e-13, max_iter: int = 100
) -> tuple[FloatArray, FloatArray]:
    """The links' static deflection at ``q`` and the joint torques that hold the arm there.

    Solves ``K delta = g_delta(q, delta)`` by fixed-point iteration (the gravity forces depend
    on the deflection only through the small change of the links' shape), then
    ``tau = -g_q(q, delta)``.

    Returns:
        ``(delta [m], tau [N m])``.

    Raises:
        SimulationError: the iteration does not converge (a link too soft to carry itself).
    """
    nq, nf = model.n_q, model.n_f
    delta = np.zeros(nf)
    zero = np.zeros(nq + nf)
    if nf:
        K = np.asarray(model.K)
        for _ in range(max_iter):
            g = dynamics(model, np.concatenate((q, delta)), zero).g
            new = np.asarray(np.linalg.solve(K, g[nq:]), dtype=float)
            step = float(np.max(np.abs(new - delta)))
            delta = new
            if step <= tol * max(1.0, float(np.max(np.abs(delta)))):
                break
        else:
            raise SimulationError(
                f"static deflection at q = {np.degrees(q).round(3).tolist()} deg did not "
                f"converge in {max_iter} iterations (a link too soft to carry its own weight?)"
            )
    g = dynamics(model, np.concatenate((q, delta)), zero).g
    return delta, -g[:nq]

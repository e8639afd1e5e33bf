"""Modal analysis of the flexural equations, eqs. (11)-(12) and (21): THE home of their formulas.

At a configuration, the flexural block of eq. (6) has the mass matrix ``M(psi)`` and the
stiffness ``K``.  The mode matrix ``P`` solves ``K P = M P diag(omega^2)`` with the mass
normalisation ``P^T M P = I`` and ``P^T K P = diag(omega^2)``, so that ``phi = P eta`` (11)
turns eq. (9) into the uncoupled form (12) with the modal force ``f_g = P^T u``.

The per-state formulas every other module uses are here, compiled: the modes
(:func:`modes`), the modal coordinates ``eta = P^T M phi`` (:func:`modal_coordinates_a`), the
coupling of the joints to the modes ``P^T G`` and the vibration task's ``A = P^T G N`` of
eq. (21) (:func:`task_matrix_a`), the end-effector gain of each mode ``|J_delta P_i|``
(:func:`tip_gains_a`), and the coupling index of the self-motion to the modes
(:func:`coupling_index`).  The strategies call them at every step, :mod:`flexarm.outputs`
along a run.
"""

from __future__ import annotations

import math

import numpy as np

from flexarm._jit import njit
from flexarm._linalg import Arena, gen_eigh_a, matmul_a, no_arena, svd_a, take, take1
from flexarm._types import FloatArray
from flexarm.dynamics import dynamics
from flexarm.exceptions import SimulationError
from flexarm.model import ArmModel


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


@njit(inline="always")
def modal_coordinates_a(Mf: FloatArray, P: FloatArray, x: FloatArray, ar: Arena) -> FloatArray:
    """Modal coordinates ``P^T M x`` of eq. (11) (``P^T M P = I``: x = P eta).

    ``x`` is the flexural state phi [m] (giving eta) or its rate phi' [m/s] (giving eta').

    Args:
        Mf: the flexural mass block M, (n_F, n_F).
        P: the mass-normalised modes (:func:`modes`), (n_F, n_F).
        x: flexural coordinates or rates, (n_F,).
        ar: scratch arena.

    Returns:
        (n_F,) [kg^0.5 m] or [kg^0.5 m/s], from the arena.
    """
    nf = P.shape[0]
    Mx = take1(ar, nf)
    for a in range(nf):
        for b in range(nf):
            Mx[a] += Mf[a, b] * x[b]
    eta = take1(ar, nf)
    for i in range(nf):
        for a in range(nf):
            eta[i] += P[a, i] * Mx[a]
    return eta


@njit(inline="always")
def locked_amplitudes(
    Mf: FloatArray, P: FloatArray, omega: FloatArray, phi: FloatArray, phid: FloatArray, ar: Arena
) -> FloatArray:
    """The free amplitude ``a_i = sqrt(eta_i^2 + (eta'_i / omega_i)^2)`` of each locked mode.

    With the joints locked the links vibrate freely in the modes ``P``, ``omega`` of the
    flexural block ``Mf`` (:func:`modes`), each with the amplitude of its modal state
    ``eta = P^T M phi`` (eq. (11), :func:`modal_coordinates_a`; damping neglected, so this
    bounds the residual from above).  The planar and the spatial locked residual read it.

    Returns:
        (n_F,) [kg^0.5 m], a new array.
    """
    eta = modal_coordinates_a(Mf, P, phi, ar)
    etad = modal_coordinates_a(Mf, P, phid, ar)
    amp = np.empty(eta.shape[0])
    for i in range(eta.shape[0]):
        amp[i] = math.sqrt(eta[i] ** 2 + (etad[i] / omega[i]) ** 2)
    return amp


@njit(inline="always")
def task_matrix_a(
    P: FloatArray, Ms: FloatArray, N: FloatArray, ar: Arena
) -> tuple[FloatArray, FloatArray]:
    """The coupling ``P^T G`` of the joints to the modes and ``A = P^T G N`` of eq. (21).

    Args:
        P: the mass-normalised modes, (n_F, n_F).
        Ms: the system mass matrix M_s of eq. (4), (n, n); G = M_s[f, q].
        N: the null-space projector I - J^+ J, (n_R, n_R).
        ar: scratch arena.

    Returns:
        ``(PtG, A)``, both (n_F, n_R) [kg^0.5 m], from the arena.
    """
    nq = N.shape[0]
    PtG = matmul_a(P.T, Ms[nq:, :nq], ar)
    return PtG, matmul_a(PtG, N, ar)


@njit(inline="always")
def tip_gains_a(Apv: FloatArray, P: FloatArray, nq: int, ar: Arena) -> FloatArray:
    """The end-effector displacement per unit of each mode, ``|J_delta P_i|`` [1/kg^0.5].

    ``J_delta`` are the columns beyond n_R of the end-effector's partial velocities, the last
    row of the chain's ``Apv`` (:func:`flexarm.kinematics.chain`, (n_links + 1, 2, n)); a
    spatial arm gives (2, 3, n), its last row the tip's ``J_v``.
    """
    nl = Apv.shape[0] - 1
    dim = Apv.shape[1]
    nf = P.shape[0]
    gains = take1(ar, nf)
    for i in range(nf):
        s = 0.0
        for c in range(dim):
            x = 0.0
            for a in range(nf):
                x += Apv[nl, c, nq + a] * P[a, i]
            s += x * x
        gains[i] = math.sqrt(s)
    return gains


@njit(inline="always")
def null_dimension(N: FloatArray) -> int:
    """``n_Z``, the dimension of J's null space: the trace of the projector N, rounded.

    N = I - J^+ J has the eigenvalues 1 (n_Z times) and 0, so its trace counts the ones.
    """
    t = 0.0
    for i in range(N.shape[0]):
        t += N[i, i]
    return int(math.floor(t + 0.5))


@njit(inline="always")
def coupling_of_spectrum(s: FloatArray, nz: int) -> float:
    """The coupling index from the singular values ``s`` of ``A = P^T G N`` (descending).

    The ``min(n_Z, n_F)``-th of them (:func:`coupling_index`); NaN without a null space or
    modes.
    """
    k = min(nz, s.shape[0])
    if k <= 0:
        return math.nan
    return float(s[k - 1])


@njit
def coupling_index_a(PtG: FloatArray, N: FloatArray, ar: Arena) -> float:
    """:func:`coupling_index` with its arrays from the scratch arena ``ar``."""
    nz = null_dimension(N)
    if nz == 0 or PtG.shape[0] == 0:
        return math.nan
    return coupling_of_spectrum(svd_a(matmul_a(PtG, N, ar), ar)[1], nz)


@njit
def coupling_index(PtG: FloatArray, N: FloatArray) -> float:
    """How strongly the self-motion moves the modes: the weakest singular value of P^T G Z.

    ``Z`` is an orthonormal basis of the null space of J (``N = Z Z^T``, ``n_Z`` columns); the
    nonzero singular values of ``A = P^T G N = (P^T G Z) Z^T`` of eq. (21) are those of
    ``P^T G Z``, and the ``min(n_Z, n_F)``-th is the one whose collapse makes ``A^+`` blow up
    (the algorithmic singularity of the vibration task, docs/method.md, "The Case 2 spike").
    It is computed from the singular values of A (:func:`coupling_of_spectrum`), so a run's
    outputs take it from the same SVD as the rank and norm of A.  With one redundant joint it
    is ``|P^T G n|``.  NaN where J has no null space.

    Args:
        PtG: P^T G, (n_F, n_R) [kg^0.5 m].
        N: the null-space projector, (n_R, n_R).

    Returns:
        The coupling index [kg^0.5 m].
    """
    return coupling_index_a(PtG, N, no_arena())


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

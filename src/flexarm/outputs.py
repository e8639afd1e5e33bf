"""What is derived after a run from its stored states, vectorised and compiled.

The time loop records the state only (q, q', q'', phi, phi', the commanded x'').  Everything
else a Result holds is computed here, afterwards, from those rows, in groups that a caller
can choose (:data:`GROUPS`):

* ``kinematics``: nominal end-effector x = xi(q) (1) and x' = J q' (2), the actual (deformed)
  tip, the desired path, the tip deflection and the axial tip displacement
  (:func:`axial_tip_displacement`) of every flexible link;
* ``torques``: the joint torques of eq. (10), tau = D q'' + U phi'' - tau_R, with phi'' from
  eq. (8) at the stored state and q'';
* ``modal``: the modes of the flexural block (11)-(12) (omega, eta, eta'), rank and norm of
  A = P^T G N (21), and the coupling of the self-motion to the modes, the weakest singular
  value of P^T G Z (|P^T G n| with one redundant joint: docs/method.md, "The Case 2 spike");
* ``jacobian``: singular values of J (28) and the manipulability sqrt(det J J^T);
* ``centrelines``: the nominal and deformed centreline of the whole arm (for figures and
  animations).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flexarm._aot import entry
from flexarm._jit import njit
from flexarm._linalg import norm2, pinv_2xn, rank_abs, svd, sym_eigh
from flexarm.kinematics import chain_into, forward, jacobian
from flexarm.modal import modes
from flexarm.model import ArmModel, BuiltArm
from flexarm.step import J_ATOL, flexural_acc, make_work, prepare, torques
from flexarm.tasks import TaskArrays, task_eval

FloatArray = NDArray[np.float64]

#: The output groups, in the order they are computed.
GROUPS: tuple[str, ...] = ("kinematics", "torques", "modal", "jacobian", "centrelines")

#: Absolute floor for the rank of A in the outputs [sqrt(kg) m].
A_ATOL = 1e-9

#: Centreline samples per flexible link (a rigid link is drawn by its two ends).
SAMPLES_FLEXIBLE = 10


@njit
def _kinematics(
    model: ArmModel,
    task: TaskArrays,
    prescribed: bool,
    time: FloatArray,
    Q: FloatArray,
    QD: FloatArray,
    D: FloatArray,
    x_nom: FloatArray,
    xd_nom: FloatArray,
    x_act: FloatArray,
    x_des: FloatArray,
    xd_des: FloatArray,
    tip: FloatArray,
) -> None:
    nmodes_ = model.nmodes
    off_ = model.off
    phiL_ = model.phiL
    nl = model.n_links
    n = model.n_q + model.n_f
    O = np.zeros((nl + 1, 2))
    A = np.zeros((1, 1, 1))
    Th = np.zeros((1, 1))
    arem = np.zeros((1, 2))
    theta = np.zeros(nl)
    thd = np.zeros(1)
    cth = np.zeros(nl)
    sth = np.zeros(nl)
    psi = np.zeros(n)
    for r in range(time.shape[0]):
        q = Q[r]
        x_nom[r] = forward(model, q)
        J = jacobian(model, q)
        for c in range(2):
            acc = 0.0
            for j in range(q.shape[0]):
                acc += J[c, j] * QD[r, j]
            xd_nom[r, c] = acc
        psi[: model.n_q] = q
        psi[model.n_q :] = D[r]
        chain_into(model, psi, psi, False, O, A, Th, arem, theta, thd, cth, sth)
        x_act[r] = O[nl]
        xs, vs, _ = task_eval(task, time[r])
        if prescribed:
            x_des[r] = forward(model, xs)
            Jd = jacobian(model, xs)
            for c in range(2):
                acc = 0.0
                for j in range(xs.shape[0]):
                    acc += Jd[c, j] * vs[j]
                xd_des[r, c] = acc
        else:
            x_des[r] = xs
            xd_des[r] = vs
        col = 0
        for i in range(nl):
            k = nmodes_[i]
            if k == 0:
                continue
            o = off_[i]
            w = 0.0
            for a in range(k):
                w += phiL_[i, a] * D[r, o + a]
            tip[r, col] = w
            col += 1


def axial_tip_displacement(model: ArmModel, delta: FloatArray) -> FloatArray:
    """The axial tip displacement u(L) of every flexible link in its own frame, over time.

    The foreshortening of the inextensible centreline at the tip,
    ``u_i(L_i) = -1/2 delta_i^T S_i(L_i) delta_i`` with ``S_i(L_i) = int_0^L phi_i' phi_i'^T``
    (``model.SL``; zero with ``stiffening = false``, where the model has no foreshortening),
    so ``u <= 0``.  This is the one place the Result's ``tip_axial`` is computed: a
    higher-order shortening changes only this function.

    Args:
        model: the arm.
        delta: flexural coordinates, (T, n_F) or (n_F,) [m].

    Returns:
        (T, n_flex) or (n_flex,) [m], one column per flexible link in link order (the
        ``flink`` coordinate).
    """
    D = np.asarray(delta, dtype=float)
    rows = np.atleast_2d(D)
    cols = []
    for i in range(model.n_links):
        k = int(model.nmodes[i])
        if k == 0:
            continue
        o = int(model.off[i])
        d = rows[:, o : o + k]
        cols.append(-0.5 * np.einsum("ta,ab,tb->t", d, model.SL[i, :k, :k], d))
    out = np.stack(cols, axis=1) if cols else np.zeros((rows.shape[0], 0))
    return out[0] if D.ndim == 1 else out


@njit
def _torques(
    model: ArmModel,
    Q: FloatArray,
    QD: FloatArray,
    QDD: FloatArray,
    D: FloatArray,
    DD: FloatArray,
    tau: FloatArray,
) -> None:
    work = make_work(model)
    for r in range(Q.shape[0]):
        prepare(model, Q[r], QD[r], D[r], DD[r], work)
        flexural_acc(model, work, QDD[r], D[r], DD[r], work.ddd)
        tau[r] = torques(model, work, QDD[r], work.ddd)


@njit
def _modal(
    model: ArmModel,
    Q: FloatArray,
    QD: FloatArray,
    D: FloatArray,
    DD: FloatArray,
    omega: FloatArray,
    eta: FloatArray,
    etad: FloatArray,
    rank_A: FloatArray,
    norm_A: FloatArray,
    coupling: FloatArray,
) -> None:
    K_ = model.K
    nq = model.n_q
    nf = model.n_f
    work = make_work(model)
    N = work.N
    for r in range(Q.shape[0]):
        prepare(model, Q[r], QD[r], D[r], DD[r], work)
        Mf = np.ascontiguousarray(work.Ms[nq:, nq:])
        G = np.ascontiguousarray(work.Ms[nq:, :nq])
        w, P = modes(Mf, K_)
        omega[r] = w
        PtM = P.T @ Mf
        eta[r] = PtM @ D[r]
        etad[r] = PtM @ DD[r]
        PtG = P.T @ G
        A = PtG @ N
        rank_A[r] = rank_abs(A, A_ATOL, 0.0)
        norm_A[r] = norm2(A)
        # orthonormal null-space basis Z of J: the eigenvectors of N with eigenvalue 1
        wn, Vn = sym_eigh(N)
        nz = 0
        for j in range(nq):
            if wn[j] > 0.5:
                nz += 1
        if nz == 0:
            coupling[r] = math.nan
            continue
        Z = np.ascontiguousarray(Vn[:, nq - nz :])
        s = svd(np.ascontiguousarray(PtG @ Z))[1]
        coupling[r] = s[min(nz, nf) - 1]


@njit
def _jacobian(
    model: ArmModel, Q: FloatArray, smin: FloatArray, smax: FloatArray, manip: FloatArray
) -> None:
    for r in range(Q.shape[0]):
        J = jacobian(model, Q[r])
        _, s1, s2 = pinv_2xn(J, J_ATOL)
        smax[r] = s1
        smin[r] = s2
        manip[r] = s1 * s2


def centreline_samples(built: BuiltArm) -> tuple[list[FloatArray], list[int]]:
    """Abscissae per link for the centrelines, and the point index of each joint and the tip."""
    xs: list[FloatArray] = []
    joint_points = [0]
    count = 1
    for i, ms in enumerate(built.modesets):
        ns = SAMPLES_FLEXIBLE if ms is not None else 1
        xs.append(np.linspace(0.0, float(built.model.L[i]), ns + 1)[1:])
        count += ns
        joint_points.append(count - 1)
    return xs, joint_points


def centrelines(built: BuiltArm, Q: FloatArray, D: FloatArray, deformed: bool = True) -> FloatArray:
    """The arm's centreline at every stored state, vectorised over time.

    Args:
        built: the arm.
        Q: joint angles, (T, n_R) [rad].
        D: flexural coordinates, (T, n_F) [m].
        deformed: False for the nominal (undeformed) arm.

    Returns:
        (T, points, 2) [m], points = 1 + the samples of :func:`centreline_samples`.
    """
    from flexarm.beam import S_at

    m = built.model
    T = Q.shape[0]
    Dv = D if deformed else np.zeros_like(D)
    xs, _ = centreline_samples(built)
    # joint positions and link angles over time (the chain, positions only)
    O, theta = entry(_positions)(m, np.ascontiguousarray(Q), np.ascontiguousarray(Dv))
    out = [np.zeros((T, 1, 2))]
    for i, ms in enumerate(built.modesets):
        x = xs[i]
        k = int(m.nmodes[i])
        o = int(m.off[i])
        if ms is not None and k:
            d = Dv[:, o : o + k]
            w = d @ ms.shape(x)
            if built.spec.stiffening:
                S = S_at(ms, x)  # (k, k, s)
                u = -0.5 * np.einsum("ta,abs,tb->ts", d, S, d)
            else:
                u = np.zeros_like(w)
        else:
            w = np.zeros((T, x.size))
            u = np.zeros((T, x.size))
        px = x[None, :] + u
        c = np.cos(theta[:, i])[:, None]
        s = np.sin(theta[:, i])[:, None]
        pts = np.empty((T, x.size, 2))
        pts[..., 0] = O[:, i, 0][:, None] + c * px - s * w
        pts[..., 1] = O[:, i, 1][:, None] + s * px + c * w
        out.append(pts)
    return np.concatenate(out, axis=1)


@njit
def _positions(model: ArmModel, Q: FloatArray, D: FloatArray) -> tuple[FloatArray, FloatArray]:
    nl = model.n_links
    n = model.n_q + model.n_f
    T = Q.shape[0]
    Oall = np.zeros((T, nl + 1, 2))
    thall = np.zeros((T, nl))
    O = np.zeros((nl + 1, 2))
    A = np.zeros((1, 1, 1))
    Th = np.zeros((1, 1))
    arem = np.zeros((1, 2))
    theta = np.zeros(nl)
    thd = np.zeros(1)
    cth = np.zeros(nl)
    sth = np.zeros(nl)
    psi = np.zeros(n)
    for r in range(T):
        psi[: model.n_q] = Q[r]
        psi[model.n_q :] = D[r]
        chain_into(model, psi, psi, False, O, A, Th, arem, theta, thd, cth, sth)
        Oall[r] = O
        thall[r] = theta
    return Oall, thall


def derive(
    built: BuiltArm,
    task: TaskArrays,
    prescribed: bool,
    states: dict[str, FloatArray],
    groups: tuple[str, ...] = GROUPS,
) -> dict[str, FloatArray]:
    """Compute the requested output groups from a run's stored states.

    Args:
        built: the arm.
        task: the run's compiled task.
        prescribed: True for a prescribed joint motion (the desired path is xi(q_task)).
        states: ``time, q, qd, qdd, phi, phid`` (T rows).
        groups: names from :data:`GROUPS`.

    Returns:
        Arrays by Result variable name.
    """
    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        from flexarm.exceptions import InvalidConfig

        raise InvalidConfig(
            f"outputs {unknown} unknown; valid: {', '.join(GROUPS)}", "outputs", unknown
        )
    m = built.model
    time = states["time"]
    Q, QD, QDD = states["q"], states["qd"], states["qdd"]
    D, DD = states["phi"], states["phid"]
    T = time.shape[0]
    nf = m.n_f
    out: dict[str, FloatArray] = {}
    if "kinematics" in groups:
        nfl = len(built.flexible_links)
        arrs = [np.zeros((T, 2)) for _ in range(5)] + [np.zeros((T, nfl))]
        entry(_kinematics)(m, task, prescribed, time, Q, QD, D, *arrs)
        for name, a in zip(
            ("x_nominal", "xd_nominal", "x_actual", "x_desired", "xd_desired", "tip_deflection"),
            arrs,
            strict=True,
        ):
            out[name] = a
        out["tip_axial"] = axial_tip_displacement(m, D)
    if "torques" in groups:
        tau = np.zeros((T, m.n_q))
        entry(_torques)(m, Q, QD, QDD, D, DD, tau)
        out["tau"] = tau
    if "modal" in groups:
        om, eta, etad = np.zeros((T, nf)), np.zeros((T, nf)), np.zeros((T, nf))
        rA, nA, cp = np.zeros(T), np.zeros(T), np.zeros(T)
        if nf:
            entry(_modal)(m, Q, QD, D, DD, om, eta, etad, rA, nA, cp)
        else:
            rA[:], nA[:], cp[:] = np.nan, np.nan, np.nan
        out.update(omega=om, eta=eta, etad=etad, rank_A=rA, norm_A=nA, coupling=cp)
    if "jacobian" in groups:
        smin, smax, man = np.zeros(T), np.zeros(T), np.zeros(T)
        entry(_jacobian)(m, Q, smin, smax, man)
        out.update(sigma_min=smin, sigma_max=smax, manipulability=man)
    if "centrelines" in groups:
        out["arm_nominal"] = centrelines(built, Q, D, deformed=False)
        out["arm_deformed"] = centrelines(built, Q, D, deformed=True)
    return out

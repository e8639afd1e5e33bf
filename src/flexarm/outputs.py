"""What is derived from stored states, vectorised and compiled: THE home of derived quantities.

The time loop records the state only (q, q', q'', phi, phi', the commanded x'').  Everything
else a Result holds is computed here, afterwards, from those rows, in groups that a caller
can choose (:data:`~flexarm.results.GROUPS`; :func:`derive` is the callback a Result holds):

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

The studies and edges take what they need from here too, never a formula of their own: the
torques of eq. (10) at given states (:func:`torques_at`), the kinematics of sampled states
(:func:`kinematics_at`), the residual vibration of the arm locked at a state
(:func:`locked_modes`, :func:`locked_residual`), and the arm a stored result belongs to
(:func:`arm_of`).  The per-state formulas are the kernels' (:mod:`flexarm.modal`,
:mod:`flexarm.kinematics`, :mod:`flexarm.step`).
"""

from __future__ import annotations

import numpy as np

from flexarm._aot import entry
from flexarm._jit import borrow, keep_alive, njit
from flexarm._linalg import matvec_into, no_arena, rank_of, singular_values_2xn, svd_a
from flexarm._types import FloatArray
from flexarm.kinematics import forward_into, jacobian_into, positions_into, positions_work
from flexarm.modal import (
    coupling_of_spectrum,
    locked_amplitudes,
    modal_coordinates_a,
    modes,
    modes_a,
    null_dimension,
    task_matrix_a,
    tip_gains_a,
)
from flexarm.model import ArmModel, BuiltArm, build_cached
from flexarm.results import GROUPS, Result
from flexarm.step import blocks_into, flexural_acc, make_work, prepare, torques_into
from flexarm.tasks.compiled import TaskArrays, task_eval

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
    # borrowed views: no reference counting in the loop (the arguments outlive it), as in the
    # schemes' loops; rows are written in place, the Jacobians into one buffer
    arm, ta = borrow((model, task))
    time_, Q_, QD_, D_ = borrow((time, Q, QD, D))
    x_nom_, xd_nom_, x_act_, x_des_, xd_des_, tip_ = borrow(
        (x_nom, xd_nom, x_act, x_des, xd_des, tip)
    )
    nmodes_ = arm.nmodes
    off_ = arm.off
    phiL_ = arm.phiL
    nl = arm.n_links
    pw = positions_work(arm)
    O = pw[1]
    J = np.zeros((2, nl))
    for r in range(time_.shape[0]):
        q = Q_[r]
        qd = QD_[r]
        d = D_[r]
        forward_into(arm, q, x_nom_[r])
        jacobian_into(arm, q, J)
        matvec_into(J, qd, xd_nom_[r])
        positions_into(arm, q, d, pw)
        x_act_[r, 0] = O[nl, 0]
        x_act_[r, 1] = O[nl, 1]
        xs, vs, _ = task_eval(ta, time_[r])
        if prescribed:
            forward_into(arm, xs, x_des_[r])
            jacobian_into(arm, xs, J)
            matvec_into(J, vs, xd_des_[r])
        else:
            for c in range(2):
                x_des_[r, c] = xs[c]
                xd_des_[r, c] = vs[c]
        col = 0
        for i in range(nl):
            k = nmodes_[i]
            if k == 0:
                continue
            o = off_[i]
            w = 0.0
            for a in range(k):
                w += phiL_[i, a] * d[o + a]
            tip_[r, col] = w
            col += 1
    keep_alive(model, task, time, Q, QD, D, x_nom, xd_nom, x_act, x_des, xd_des, tip)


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
    owner = make_work(model)
    # borrowed views: no reference counting in the loop (the owners live until the return),
    # as in the schemes' loops (flexarm.schemes.paper.loop); tau written row by row in place
    work, arm = borrow((owner, model))
    Q_, QD_, QDD_, D_, DD_, tau_ = borrow((Q, QD, QDD, D, DD, tau))
    ddd = work.ddd
    for r in range(Q_.shape[0]):
        qdd = QDD_[r]
        d = D_[r]
        dd = DD_[r]
        blocks_into(arm, Q_[r], QD_[r], d, dd, work)  # the task map (J, N) is not needed
        flexural_acc(arm, work, qdd, d, dd, ddd)
        torques_into(arm, work, qdd, ddd, tau_[r])
    keep_alive(owner, model, Q, QD, QDD, D, DD, tau)


@njit
def _modal(
    model: ArmModel,
    Q: FloatArray,
    QD: FloatArray,
    QDD: FloatArray,
    D: FloatArray,
    DD: FloatArray,
    tau: FloatArray,
    omega: FloatArray,
    eta: FloatArray,
    etad: FloatArray,
    rank_A: FloatArray,
    norm_A: FloatArray,
    coupling: FloatArray,
) -> None:
    """The modal group at every row; with ``tau`` of T rows also the torques (eq. (10)).

    The torques then come from the same blocks (one evaluation of the dynamics a row for
    both groups), the same arithmetic as :func:`_torques`; ``tau`` of no rows skips them.
    The rank, norm and coupling index all come from one SVD of A (eq. (21)).
    """
    owner = make_work(model)
    # borrowed views: no reference counting in the loop (the owners live until the return);
    # every per-row array comes from the work's arena, emptied at each row (no allocation)
    work, arm = borrow((owner, model))
    Q_, QD_, QDD_, D_, DD_, tau_ = borrow((Q, QD, QDD, D, DD, tau))
    omega_, eta_, etad_, rank_A_, norm_A_, coupling_ = borrow(
        (omega, eta, etad, rank_A, norm_A, coupling)
    )
    K_ = arm.K
    nq = arm.n_q
    nf = arm.n_f
    Ms = work.Ms
    N = work.N
    Mf = work.Mf
    ar = work.ar
    pos = ar[1]
    ddd = work.ddd
    with_tau = tau_.shape[0] > 0
    for r in range(Q_.shape[0]):
        d = D_[r]
        dd = DD_[r]
        prepare(arm, Q_[r], QD_[r], d, dd, work)
        if with_tau:
            qdd = QDD_[r]
            flexural_acc(arm, work, qdd, d, dd, ddd)
            torques_into(arm, work, qdd, ddd, tau_[r])
        pos[0] = 0
        for a in range(nf):
            for b in range(nf):
                Mf[a, b] = Ms[nq + a, nq + b]
        w, P = modes_a(Mf, K_, ar)
        e = modal_coordinates_a(Mf, P, d, ar)
        ed = modal_coordinates_a(Mf, P, dd, ar)
        for i in range(nf):
            omega_[r, i] = w[i]
            eta_[r, i] = e[i]
            etad_[r, i] = ed[i]
        PtG, A = task_matrix_a(P, Ms, N, ar)
        s = svd_a(A, ar)[1]
        rank_A_[r] = rank_of(s, A_ATOL, 0.0)
        norm_A_[r] = s[0]
        coupling_[r] = coupling_of_spectrum(s, null_dimension(N))
    keep_alive(owner, model, Q, QD, QDD, D, DD, tau, omega, eta, etad, rank_A, norm_A, coupling)


@njit
def _jacobian(
    model: ArmModel, Q: FloatArray, smin: FloatArray, smax: FloatArray, manip: FloatArray
) -> None:
    arm = borrow(model)
    Q_, smin_, smax_, manip_ = borrow((Q, smin, smax, manip))
    J = np.zeros((2, arm.n_links))
    for r in range(Q_.shape[0]):
        jacobian_into(arm, Q_[r], J)
        s1, s2 = singular_values_2xn(J)
        smax_[r] = s1
        smin_[r] = s2
        manip_[r] = s1 * s2
    keep_alive(model, Q, smin, smax, manip)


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
    T = Q.shape[0]
    Oall = np.zeros((T, nl + 1, 2))
    thall = np.zeros((T, nl))
    pw = positions_work(model)
    O, theta = pw[1], pw[5]
    for r in range(T):
        positions_into(model, Q[r], D[r], pw)
        Oall[r] = O
        thall[r] = theta
    return Oall, thall


def torques_at(
    model: ArmModel, Q: FloatArray, QD: FloatArray, QDD: FloatArray, D: FloatArray, DD: FloatArray
) -> FloatArray:
    """The joint torques of eq. (10) at stored states (rows), (T, n_R) [N m].

    ``tau = D q'' + U phi'' - tau_R`` with phi'' from eq. (8) at each state and q''.
    """
    tau = np.zeros((Q.shape[0], model.n_q))
    c = np.ascontiguousarray
    entry(_torques)(model, c(Q), c(QD), c(QDD), c(D), c(DD), tau)
    return tau


def kinematics_at(
    model: ArmModel, task: TaskArrays, prescribed: bool, time: FloatArray, Q: FloatArray,
    QD: FloatArray, D: FloatArray,
) -> dict[str, FloatArray]:  # fmt: skip
    """The nominal, actual and desired end-effector and the tip deflections at sampled states.

    Returns:
        ``x_nominal, xd_nominal, x_actual, x_desired, xd_desired`` (T, 2) [m, m/s] and
        ``tip_deflection`` (T, n_flex) [m], as in a Result.
    """
    T = time.shape[0]
    nfl = int(np.sum(np.asarray(model.nmodes) > 0))
    arrs = [np.zeros((T, 2)) for _ in range(5)] + [np.zeros((T, nfl))]
    c = np.ascontiguousarray
    entry(_kinematics)(model, task, prescribed, c(time), c(Q), c(QD), c(D), *arrs)
    names = ("x_nominal", "xd_nominal", "x_actual", "x_desired", "xd_desired", "tip_deflection")
    return dict(zip(names, arrs, strict=True))


def locked_modes(
    model: ArmModel, q: FloatArray, phi: FloatArray, phid: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The free amplitude ``a_i`` and end-effector gain ``|J_delta P_i|`` of each locked mode.

    With the joints locked at the state (q' = 0), the links vibrate freely in the locked-arm
    modes: each keeps the amplitude ``a_i = sqrt(eta_i^2 + (eta'_i / omega_i)^2)`` of its
    modal state (eq. (11); damping neglected, so this bounds the residual from above) and
    moves the end-effector by ``|J_delta P_i|`` per unit.

    Returns:
        ``(a [kg^0.5 m], gains [1/kg^0.5])``, (n_F,) each; empty for a rigid arm.
    """
    if int(model.n_f) == 0:
        return np.zeros(0), np.zeros(0)
    q, phi, phid = (np.ascontiguousarray(x, dtype=float) for x in (q, phi, phid))
    return entry(_locked_modes)(model, q, phi, phid)


@njit
def _locked_modes(
    model: ArmModel, q: FloatArray, phi: FloatArray, phid: FloatArray
) -> tuple[FloatArray, FloatArray]:
    nq = model.n_q
    nf = model.n_f
    work = make_work(model)
    prepare(model, q, np.zeros(nq), phi, np.zeros(nf), work)
    ar = no_arena()
    Mf = np.ascontiguousarray(work.Ms[nq:, nq:])
    omega, P = modes(Mf, model.K)
    amp = locked_amplitudes(Mf, P, omega, phi, phid, ar)
    return amp, tip_gains_a(work.ws[1], P, nq, ar)  # the partial velocities at the state


def locked_residual(model: ArmModel, q: FloatArray, phi: FloatArray, phid: FloatArray) -> float:
    """End-effector vibration amplitude [m] if the joints were locked at the state.

    ``sum_i |J_delta P_i| a_i`` (:func:`locked_modes`): the amplitudes add in the worst case.
    """
    amp, gains = locked_modes(model, q, phi, phid)
    return float(np.sum(gains * amp))


def arm_of(result: Result) -> BuiltArm:
    """The arm of a result: the run's own, or rebuilt (once) from the model file it stores."""
    if result.built is not None:
        return result.built
    from flexarm.config import loads
    from flexarm.exceptions import FlexarmError

    text = str(result.attrs.get("config_toml", "") or "")
    if not text:
        raise FlexarmError(f"result {result.name!r} stores no model file (attribute config_toml)")
    result.built = build_cached(loads(text, source=f"<{result.name}: config_toml>").arm)
    return result.built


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
        out["deflection_ee"] = out["x_actual"] - out["x_nominal"]
        out["err_nominal"] = np.linalg.norm(out["x_nominal"] - out["x_desired"], axis=1)
        out["err_actual"] = np.linalg.norm(out["x_actual"] - out["x_desired"], axis=1)
    modal = "modal" in groups and nf > 0
    if "torques" in groups:
        # with the modal group, from the same evaluation of the dynamics a row (_modal)
        tau = np.zeros((T, m.n_q))
        if not modal:
            entry(_torques)(m, Q, QD, QDD, D, DD, tau)
        out["tau"] = tau
    if "modal" in groups:
        om, eta, etad = np.zeros((T, nf)), np.zeros((T, nf)), np.zeros((T, nf))
        rA, nA, cp = np.zeros(T), np.zeros(T), np.zeros(T)
        if modal:
            tau_rows = out["tau"] if "torques" in groups else np.zeros((0, m.n_q))
            entry(_modal)(m, Q, QD, QDD, D, DD, tau_rows, om, eta, etad, rA, nA, cp)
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

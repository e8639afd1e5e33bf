"""Hand-written sympy + scipy baseline of the paper's Case 1 run, for the benchmarks.

What a researcher would write without flexarm: the kinetic energy of the planar chain derived
symbolically, Lagrange's equations (identical to Kane's equations for this holonomic system)
differentiated by sympy, ``M(psi)`` and ``h(psi, psi')`` lambdified (``cse=True``, numpy), the
resolved-rate right-hand side written by hand and integrated with ``scipy.integrate.solve_ivp``.

The model is flexarm's (``src/flexarm/kinematics.py``, ``src/flexarm/dynamics.py``), derived
independently:

* link ``i``'s base frame has the absolute angle ``theta_i = sum_{k<=i} q_k + sum_{k<i} alpha_k``,
  ``alpha_k = phi_k'(L_k)^T delta_k`` (tip slope of a flexible link);
* a point at abscissa ``x`` of link ``i`` is ``r = O_i + R(theta_i) p(x)``,
  ``p = [x + u, w]``, ``w = phi^T delta``, ``u = -1/2 delta^T S(x) delta`` (exact axial
  foreshortening, ``S(x) = int_0^x phi' phi'^T``), and ``O_{i+1} = r(L_i)``;
* the beam's kinetic energy ``1/2 int rhoA |r'|^2 dx`` is written in closed form through the
  link's modal integrals (``m, s1, J0, sphi, xphi, Mpp, Sbar, XS, T3, T4``; ``SL``, ``phiL``,
  ``dphiL`` for the tip), which enter as sympy symbols whose numeric values are taken from
  ``flexarm.build(cfg.arm).model``: no shape function is integrated symbolically;
* Case 1 (pseudo-inverse): ``q'' = J^+ (x''_d - J' q')`` with the nominal (rigid) Jacobian,
  and the flexural equations (8) ``M(psi) delta'' = f - G q'' - C delta' - K delta`` with
  ``f = -h_f`` (no gravity), ``G = M_s[f, q]``, ``M = M_s[f, f]``.

Importing this module has no side effects; the derivation happens in :func:`setup_baseline`.

Run by hand:  python benchmarks/baseline_sympy.py [--repeat 3]
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The paper's example arm (three 1 m links, the last one flexible with 2 modes).
PAPER_TOML = Path(__file__).resolve().parents[1] / "examples" / "paper.toml"


@dataclass
class Baseline:
    """The lambdified equations of the arm and the task, ready to integrate.

    Attributes:
        n_q: number of joints.
        n_f: number of flexural coordinates.
        M: ``M(psi, p) -> (n, n)``, the system mass matrix.
        h: ``h(psi, psid, p) -> (n,)``, the velocity-product terms (``M psi'' + h + ... = Q``).
        J: ``J(q, p) -> (2, n_q)``, the nominal end-effector Jacobian.
        Jdqd: ``Jdqd(q, qd, p) -> (2,)``, ``J' q'``.
        p: numeric values of the parameter symbols (lengths and modal integrals).
        K: flexural stiffness matrix, (n_f, n_f).
        C: flexural damping matrix, (n_f, n_f).
        q0: initial joint angles [rad]; qd0: initial joint rates [rad/s].
        segments: ``[(t_start, t_end, xdd), ...]`` of the acceleration task.
        build_time: wall time of ``flexarm.build`` (numeric modal integrals) [s].
        derive_time: wall time of the symbolic derivation [s].
        lambdify_time: wall time of lambdify [s].
        exprs: the symbolic expressions (``M``, ``h``, ``J``, ``Jdqd``, ``T``).
    """

    n_q: int
    n_f: int
    M: Any
    h: Any
    J: Any
    Jdqd: Any
    p: np.ndarray
    K: np.ndarray
    C: np.ndarray
    q0: np.ndarray
    qd0: np.ndarray
    segments: list[tuple[float, float, np.ndarray]]
    build_time: float = 0.0
    derive_time: float = 0.0
    lambdify_time: float = 0.0
    exprs: dict[str, Any] = field(default_factory=dict, repr=False)

    def rhs(self, t: float, y: np.ndarray, xdd: np.ndarray) -> np.ndarray:
        """State derivative of ``y = [q, q', delta, delta']`` under the task acceleration."""
        nq, nf = self.n_q, self.n_f
        q, qd = y[:nq], y[nq : 2 * nq]
        d, dd = y[2 * nq : 2 * nq + nf], y[2 * nq + nf :]
        psi = y[np.r_[0:nq, 2 * nq : 2 * nq + nf]]
        psid = y[np.r_[nq : 2 * nq, 2 * nq + nf : 2 * nq + 2 * nf]]
        p = self.p
        # Case 1: q'' = J^+ (x''_d - J' q'), J^+ = J^T (J J^T)^-1 (J has full row rank here)
        J = self.J(q, p)
        qdd = J.T @ np.linalg.solve(J @ J.T, xdd - self.Jdqd(q, qd, p))
        # eq. (8): M delta'' = f - G q'' - C delta' - K delta, f = -h_f
        Ms = self.M(psi, p)
        hs = self.h(psi, psid, p)
        G = Ms[nq:, :nq]
        Mf = Ms[nq:, nq:]
        ddd = np.linalg.solve(Mf, -hs[nq:] - G @ qdd - self.C @ dd - self.K @ d)
        return np.concatenate((qd, qdd, dd, ddd))

    def __call__(self, **kwargs: Any) -> dict[str, Any]:
        """Same as :func:`run_baseline` with this baseline."""
        return run_baseline(baseline=self, **kwargs)


def _derive(model: Any) -> tuple[dict[str, Any], list[Any], list[float], list, list]:
    """Kinetic energy and Lagrange's equations of the chain, symbolically.

    Returns ``(exprs, param_symbols, param_values, psi_symbols, psid_symbols)``.
    """
    import sympy as sp

    nl, nq, nf = int(model.n_links), int(model.n_q), int(model.n_f)
    psi = list(sp.symbols(f"psi0:{nq + nf}", real=True))
    psid = list(sp.symbols(f"psid0:{nq + nf}", real=True))
    q, qd = psi[:nq], psid[:nq]

    psyms: list[Any] = []
    pvals: list[float] = []

    def par(name: str, value: float) -> Any:
        s = sp.Symbol(name, real=True)
        psyms.append(s)
        pvals.append(float(value))
        return s

    def vec(name: str, arr: np.ndarray) -> list[Any]:
        return [par(f"{name}_{a}", arr[a]) for a in range(arr.shape[0])]

    def mat(name: str, arr: np.ndarray) -> sp.Matrix:
        k = arr.shape[0]
        return sp.Matrix(k, k, lambda a, b: par(f"{name}_{a}{b}", arr[a, b]))

    def tens(name: str, arr: np.ndarray) -> dict[tuple[int, ...], Any]:
        return {
            ix: par(f"{name}_{''.join(map(str, ix))}", arr[ix]) for ix in np.ndindex(*arr.shape)
        }

    def rate(expr: Any) -> Any:
        """Time derivative of an expression of psi."""
        return sum((sp.diff(expr, c) * v for c, v in zip(psi, psid, strict=True)), sp.Integer(0))

    def rot(th: Any) -> sp.Matrix:
        return sp.Matrix([[sp.cos(th), -sp.sin(th)], [sp.sin(th), sp.cos(th)]])

    E = sp.Matrix([[0, -1], [1, 0]])
    T = sp.Integer(0)
    O = sp.zeros(2, 1)  # joint position O_i
    th_prev = sp.Integer(0)  # absolute angle of the previous link's tip frame
    Ls = []
    for i in range(nl):
        k = int(model.nmodes[i])
        o = nq + int(model.off[i])
        d = sp.Matrix(psi[o : o + k])
        dd = sp.Matrix(psid[o : o + k])
        L = par(f"L{i}", model.L[i])
        Ls.append(L)
        m = par(f"m{i}", model.m[i])
        s1 = par(f"s1_{i}", model.s1[i])
        J0 = par(f"J0_{i}", model.J0[i])
        th = th_prev + q[i]
        R = rot(th)
        thd = rate(th)
        Od = O.applyfunc(rate)
        if k == 0:
            # rigid rod: 1/2 m |O'|^2 + th' O'.(E R [s1, 0]) + 1/2 J0 th'^2
            Pbar = sp.Matrix([s1, 0])
            T += Od.dot(Od) * m / 2 + thd * Od.dot(E * R * Pbar) + J0 * thd**2 / 2
            O = O + R * sp.Matrix([L, 0])
            th_prev = th
            continue
        sphi = sp.Matrix(vec(f"sphi{i}", model.sphi[i, :k]))
        xphi = sp.Matrix(vec(f"xphi{i}", model.xphi[i, :k]))
        phiL = sp.Matrix(vec(f"phiL{i}", model.phiL[i, :k]))
        dphiL = sp.Matrix(vec(f"dphiL{i}", model.dphiL[i, :k]))
        Mpp = mat(f"Mpp{i}", model.Mpp[i, :k, :k])
        SL = mat(f"SL{i}", model.SL[i, :k, :k])
        Sbar = mat(f"Sbar{i}", model.Sbar[i, :k, :k])
        XS = mat(f"XS{i}", model.XS[i, :k, :k])
        T3 = tens(f"T3_{i}", model.T3[i, :k, :k, :k])  # int rhoA phi_a S_bc
        T4 = tens(f"T4_{i}", model.T4[i, :k, :k, :k, :k])  # int rhoA S_ab S_cd
        rk = range(k)

        def qf(A: sp.Matrix, x: sp.Matrix, y: sp.Matrix) -> Any:
            return (x.T * A * y)[0, 0]

        # int rhoA p = [s1 - 1/2 d^T Sbar d, sphi.d];  int rhoA p' = [-d^T Sbar d', sphi.d']
        Pbar = sp.Matrix([s1 - qf(Sbar, d, d) / 2, sphi.dot(d)])
        Pdbar = sp.Matrix([-qf(Sbar, d, dd), sphi.dot(dd)])
        # int rhoA |p|^2 = J0 + 2 int rhoA x u + int rhoA u^2 + int rhoA w^2
        T4dddd = sum(
            T4[a, b, c, e] * d[a] * d[b] * d[c] * d[e]
            for a in rk
            for b in rk
            for c in rk
            for e in rk
        )
        pp = J0 - qf(XS, d, d) + T4dddd / 4 + qf(Mpp, d, d)
        # int rhoA (E p).p' = int rhoA ((x + u) w' - w u')
        #   = xphi.d' - 1/2 sum T3_cab d'_c d_a d_b + sum T3_abc d_a d_b d'_c
        vp = (
            xphi.dot(dd)
            - sum(T3[c, a, b] * dd[c] * d[a] * d[b] for a in rk for b in rk for c in rk) / 2
            + sum(T3[a, b, c] * d[a] * d[b] * dd[c] for a in rk for b in rk for c in rk)
        )
        # int rhoA |p'|^2 = d'^T Mpp d' + int rhoA (d^T S d')^2
        pdpd = qf(Mpp, dd, dd) + sum(
            T4[a, b, c, e] * d[a] * dd[b] * d[c] * dd[e]
            for a in rk
            for b in rk
            for c in rk
            for e in rk
        )
        # 1/2 int rhoA |O' + th' E R p + R p'|^2
        T += (
            m * Od.dot(Od) / 2
            + thd * Od.dot(E * R * Pbar)
            + Od.dot(R * Pdbar)
            + thd**2 * pp / 2
            + thd * vp
            + pdpd / 2
        )
        O = O + R * sp.Matrix([L - qf(SL, d, d) / 2, phiL.dot(d)])
        th_prev = th + dphiL.dot(d)

    # Lagrange: M = d^2T/dpsid^2, h_j = sum_k d^2T/dpsid_j dpsi_k psid_k - dT/dpsi_j
    dT_du = [sp.diff(T, u) for u in psid]
    n = nq + nf
    M = sp.Matrix(n, n, lambda j, k: sp.diff(dT_du[j], psid[k]) if k >= j else 0)
    M = M + M.T - sp.diag(*[M[j, j] for j in range(n)])
    h = sp.Matrix([rate(dT_du[j]) - sp.diff(T, psi[j]) for j in range(n)])
    # (T is quadratic in psid, so M depends on psi only and h is quadratic in psid)
    # nominal end-effector of eq. (1): rigid chain with the same lengths
    thn = [sum(q[: i + 1], sp.Integer(0)) for i in range(nl)]
    xn = sp.Matrix(
        [
            sum(Ls[i] * sp.cos(thn[i]) for i in range(nl)),
            sum(Ls[i] * sp.sin(thn[i]) for i in range(nl)),
        ]
    )
    J = xn.jacobian(q)
    Jdqd = sp.Matrix(
        [sum(sp.diff((J * sp.Matrix(qd))[r], q[c]) * qd[c] for c in range(nq)) for r in range(2)]
    )
    exprs = {"T": T, "M": M, "h": h, "J": J, "Jdqd": Jdqd}
    return exprs, psyms, pvals, psi, psid


def _task_segments(config: Any) -> list[tuple[float, float, np.ndarray]]:
    """``[(t_start, t_end, xdd)]`` of an acceleration task (segment k holds on (t_{k-1}, t_k])."""
    task = config.task
    if getattr(task, "segments", None) is None:
        raise NotImplementedError("the baseline handles acceleration tasks only")
    out = []
    t0 = 0.0
    for t1, xdd in task.segments:
        out.append((t0, float(t1), np.asarray(xdd, dtype=float)))
        t0 = float(t1)
    return out


def setup_baseline(config_path: str | Path = PAPER_TOML) -> Baseline:
    """Derive the equations symbolically and lambdify them (timed separately).

    Args:
        config_path: flexarm model file of the arm, the initial state and the acceleration
            task (default: the paper's example ``examples/paper.toml``).

    Returns:
        The :class:`Baseline`, with ``build_time``, ``derive_time`` and ``lambdify_time``.
    """
    import sympy as sp

    import flexarm

    cfg = flexarm.load(config_path)
    t0 = time.perf_counter()
    built = flexarm.build(cfg.arm)
    model = built.model
    t1 = time.perf_counter()
    if np.any(model.gravity != 0.0) or np.any(model.hub_m != 0.0) or np.any(model.hub_I != 0.0):
        raise NotImplementedError("the baseline models neither gravity nor hubs")
    if model.pay_m != 0.0 or model.pay_I != 0.0:
        raise NotImplementedError("the baseline models no payload")
    exprs, psyms, pvals, psi, psid = _derive(model)
    t2 = time.perf_counter()
    nq = int(model.n_q)
    q, qd = psi[:nq], psid[:nq]
    kw = {"modules": "numpy", "cse": True}
    fM = sp.lambdify((psi, psyms), exprs["M"], **kw)
    fh = sp.lambdify((psi, psid, psyms), exprs["h"], **kw)
    fJ = sp.lambdify((q, psyms), exprs["J"], **kw)
    fJd = sp.lambdify((q, qd, psyms), exprs["Jdqd"], **kw)
    t3 = time.perf_counter()
    n = nq + int(model.n_f)
    return Baseline(
        n_q=nq,
        n_f=int(model.n_f),
        M=fM,
        h=lambda a, b, p: fh(a, b, p).reshape(n),
        J=fJ,
        Jdqd=lambda a, b, p: fJd(a, b, p).reshape(2),
        p=np.array(pvals, dtype=float),
        K=np.array(model.K, dtype=float),
        C=np.array(model.C, dtype=float),
        q0=np.asarray(cfg.initial.q, dtype=float),
        qd0=np.asarray(cfg.initial.qd, dtype=float),
        segments=_task_segments(cfg),
        build_time=t1 - t0,
        derive_time=t2 - t1,
        lambdify_time=t3 - t2,
        exprs=exprs,
    )


_CACHE: dict[str, Baseline] = {}


def run_baseline(
    t_end: float = 3.0,
    dt: float = 1e-3,
    method: str = "DOP853",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    baseline: Baseline | None = None,
) -> dict[str, Any]:
    """Integrate the Case 1 run with ``solve_ivp``, sampled every ``dt``.

    The integration restarts at each breakpoint of the acceleration profile (as flexarm's
    adaptive scheme does), so the discontinuity is hit exactly.

    Args:
        t_end: end time [s].
        dt: output interval [s] (``t_eval``).
        method: ``solve_ivp`` method (``"RK45"``, ``"DOP853"``, ...).
        rtol: relative tolerance.
        atol: absolute tolerance.
        baseline: a :class:`Baseline` from :func:`setup_baseline`; None derives (once, cached)
            the paper's arm.

    Returns:
        ``{"times": (T,), "q": (T, n_q), "delta": (T, n_f), "qd": (T, n_q),
        "deltad": (T, n_f), "wall_time": s, "nfev": int, "n_steps": T - 1}``.
    """
    import scipy.integrate

    if baseline is None:
        if "paper" not in _CACHE:
            _CACHE["paper"] = setup_baseline()
        baseline = _CACHE["paper"]
    b = baseline
    nq, nf = b.n_q, b.n_f
    n_steps = int(round(t_end / dt))
    times = dt * np.arange(n_steps + 1)
    y = np.concatenate((b.q0, b.qd0, np.zeros(nf), np.zeros(nf)))
    pieces = [(float(a), min(float(e), t_end), xdd) for a, e, xdd in b.segments if a < t_end]
    last = pieces[-1][1] if pieces else 0.0
    if last < t_end:
        pieces.append((last, t_end, np.zeros(2)))  # after the profile: x''_d = 0
    ys = [y[:, None]]
    nfev = 0
    wall0 = time.perf_counter()
    for a, e, xdd in pieces:
        ev = np.minimum(times[(times > a + 1e-12) & (times <= e + 1e-12)], e)
        if ev.size == 0:
            continue
        sol = scipy.integrate.solve_ivp(
            b.rhs,
            (a, e),
            ys[-1][:, -1],
            method=method,
            t_eval=ev,
            rtol=rtol,
            atol=atol,
            args=(xdd,),
        )
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {sol.t[-1]}: {sol.message}")
        nfev += int(sol.nfev)
        ys.append(sol.y)
    wall = time.perf_counter() - wall0
    Y = np.hstack(ys).T
    return {
        "times": times[: Y.shape[0]],
        "q": Y[:, :nq],
        "qd": Y[:, nq : 2 * nq],
        "delta": Y[:, 2 * nq : 2 * nq + nf],
        "deltad": Y[:, 2 * nq + nf :],
        "wall_time": wall,
        "nfev": nfev,
        "n_steps": Y.shape[0] - 1,
    }


def flexarm_reference(t_end: float = 3.0, config_path: str | Path = PAPER_TOML) -> Any:
    """flexarm's own adaptive (DOP853) Case 1 run of the same arm: a :class:`flexarm.Result`."""
    import flexarm
    from flexarm.strategies.base import applicable_params

    d = flexarm.to_dict(flexarm.load(config_path))
    d = flexarm.apply_overrides(
        d,
        ["strategy.name=pseudoinverse", "simulation.scheme=adaptive", f"simulation.t_end={t_end}"],
    )
    # xi_c belongs to vibration_mobility; pseudoinverse takes no parameter
    params = {k: v for k, v in d["strategy"].items() if k != "name"}
    d["strategy"] = {"name": "pseudoinverse", **applicable_params("pseudoinverse", params)}
    return flexarm.run(flexarm.from_dict(d))


def _stats(xs: Sequence[float]) -> str:
    return f"min {min(xs):.4g}  median {statistics.median(xs):.4g}  max {max(xs):.4g}"


def main(argv: Sequence[str] | None = None) -> None:
    """Print derivation, lambdify and integration times and the agreement with flexarm."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="integration repeats")
    ap.add_argument("--method", default="DOP853")
    ap.add_argument("--rtol", type=float, default=1e-8)
    ap.add_argument("--atol", type=float, default=1e-10)
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--dt", type=float, default=1e-3)
    args = ap.parse_args(argv)

    b = setup_baseline()
    print(f"flexarm.build (modal integrals): {b.build_time:.4g} s")
    print(f"symbolic derivation:             {b.derive_time:.4g} s")
    print(f"lambdify (cse):                  {b.lambdify_time:.4g} s")
    runs = [
        run_baseline(args.t_end, args.dt, args.method, args.rtol, args.atol, baseline=b)
        for _ in range(max(1, args.repeat))
    ]
    walls = [r["wall_time"] for r in runs]
    n_out = runs[0]["n_steps"]
    print(
        f"integration ({args.method}, rtol {args.rtol:g}, atol {args.atol:g}), "
        f"{n_out} output steps, {runs[0]['nfev']} rhs evaluations, {len(runs)} repeats:"
    )
    print(f"  per run [s]:          {_stats(walls)}")
    print(f"  per output step [us]: {_stats([w / n_out * 1e6 for w in walls])}")
    print(f"  per rhs call [us]:    {_stats([w / runs[0]['nfev'] * 1e6 for w in walls])}")

    t0 = time.perf_counter()
    ref = flexarm_reference(args.t_end)
    t_ref = time.perf_counter() - t0
    ds = ref.ds
    print(
        f"flexarm adaptive reference: {t_ref:.4g} s (run wall {ds.attrs['wall_time_s']:.4g} s, "
        f"status {ds.attrs['status']})"
    )
    r = runs[0]
    t_f = ds["time"].values
    if t_f.shape != r["times"].shape or np.max(np.abs(t_f - r["times"])) > 1e-9:
        raise SystemExit("time grids differ")
    dq = np.max(np.abs(ds["q"].values - r["q"]))
    dd = np.max(np.abs(ds["phi"].values - r["delta"]))
    print(f"max |q - q_flexarm|         = {dq:.3e} rad")
    print(
        f"max |delta - delta_flexarm| = {dd:.3e} m   (max |delta| = "
        f"{np.max(np.abs(r['delta'])):.3e} m)"
    )


if __name__ == "__main__":
    main()

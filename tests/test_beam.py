"""Tests of flexarm.beam: Euler-Bernoulli mode shapes, frequencies and beam integrals."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, quad, simpson

from flexarm.beam import (
    LinkIntegrals,
    ModeSet,
    S_at,
    clamped_free_roots,
    clamped_mass_roots,
    default_n_quad,
    link_integrals,
    quadrature,
)
from flexarm.exceptions import InvalidConfig

# first cantilever roots (Blevins, "Formulas for natural frequency and mode shape", table 8-1)
CANTILEVER_ROOTS = [
    1.8751040687,
    4.6940911330,
    7.8547574382,
    10.9955407349,
    14.1371683910,
    17.2787595321,
]

L0, RHOA0, EI0 = 1.3, 2.0, 3.0


def _mode_sets() -> dict[str, ModeSet]:
    return {
        "cf6": ModeSet.clamped_free(6, L0, RHOA0, EI0),
        "cf30": ModeSet.clamped_free(30, L0, RHOA0, EI0),
        "cm6": ModeSet.clamped_mass(6, L0, RHOA0, EI0, 0.5 * RHOA0 * L0, 0.1 * RHOA0 * L0**3),
        "cm30": ModeSet.clamped_mass(30, L0, RHOA0, EI0, 0.5 * RHOA0 * L0, 0.1 * RHOA0 * L0**3),
        "heavy": ModeSet.clamped_mass(4, L0, RHOA0, EI0, 50.0 * RHOA0 * L0, 5.0 * RHOA0 * L0**3),
    }


MODE_SETS = _mode_sets()


def _integrals(ms: ModeSet) -> LinkIntegrals:
    return link_integrals(ms, ms.L, ms.rhoA, ms.EI)


def _tip_mass_matrix(ms: ModeSet, li: LinkIntegrals) -> np.ndarray:
    return (
        li.Mpp
        + ms.tip_mass * np.outer(li.phiL, li.phiL)
        + ms.tip_inertia * np.outer(li.dphiL, li.dphiL)
    )


# --------------------------------------------------------------------------- roots
def test_clamped_free_roots_solve_frequency_equation() -> None:
    """The cantilever roots satisfy 1 + cos z cosh z = 0 (scaled by cosh z) up to n = 50."""
    z = clamped_free_roots(50)
    assert z.shape == (50,)
    assert np.all(np.diff(z) > 2.5)
    resid = np.cos(z) + 1.0 / np.cosh(z)
    assert np.max(np.abs(resid)) < 1e-10
    # the asymptotic law z_k -> (2k - 1) pi / 2
    assert abs(z[-1] - 99 * math.pi / 2) < 1e-12


def test_clamped_free_roots_match_published_values() -> None:
    """The first six cantilever roots equal the tabulated 1.8751..., 4.6941..., ... to 1e-9."""
    np.testing.assert_allclose(clamped_free_roots(6), CANTILEVER_ROOTS, rtol=0, atol=1e-9)


def test_clamped_mass_without_load_is_clamped_free() -> None:
    """A zero tip load reproduces the cantilever roots to 1e-12."""
    np.testing.assert_allclose(
        clamped_mass_roots(50, 0.0, 0.0), clamped_free_roots(50), rtol=0, atol=1e-12
    )


@pytest.mark.parametrize(("mu", "j"), [(0.5, 0.1), (12.0, 5.35), (0.0, 2.0), (3.0, 0.0)])
def test_clamped_mass_roots_zero_the_boundary_determinant(mu: float, j: float) -> None:
    """The tip-body roots make the 2x2 boundary matrix of w = a C1 + b C2 singular."""
    z = clamped_mass_roots(6, mu, j)
    assert np.all(np.diff(z) > 0.5)
    for zz in z:
        ch, sh, c, s = np.cosh(zz), np.sinh(zz), np.cos(zz), np.sin(zz)
        J, M = j * zz**3, mu * zz
        # rows: W'' - j z^3 W' = 0 and W''' + mu z W = 0 for C1 = cosh - cos, C2 = sinh - sin
        A = np.array(
            [
                [(ch + c) - J * (sh + s), (sh + s) - J * (ch - c)],
                [(sh - s) + M * (ch - c), (ch + c) + M * (sh - s)],
            ]
        )
        row_scale = np.abs(A).sum(axis=1)
        An = A / row_scale[:, None]
        assert abs(np.linalg.det(An)) < 1e-10


def test_tip_load_lowers_every_frequency() -> None:
    """Adding tip mass or inertia lowers every natural frequency (Rayleigh's principle)."""
    free = clamped_free_roots(6)
    assert np.all(clamped_mass_roots(6, 0.5, 0.0) < free)
    assert np.all(clamped_mass_roots(6, 0.0, 0.1) < free)
    assert np.all(clamped_mass_roots(6, 0.5, 0.1) < clamped_mass_roots(6, 0.5, 0.0))


# --------------------------------------------------------------------------- frequencies
def test_omega_equals_beam_formula_and_rayleigh_quotient() -> None:
    """omega_a = (beta_a L)^2 sqrt(EI/(rhoA L^4)) = sqrt(Kpp_aa / Mpp_aa) for 6 cantilever modes."""
    ms = MODE_SETS["cf6"]
    expected = np.asarray(CANTILEVER_ROOTS) ** 2 * math.sqrt(EI0 / (RHOA0 * L0**4))
    np.testing.assert_allclose(ms.omega, expected, rtol=1e-6)
    li = _integrals(ms)
    rayleigh = np.sqrt(np.diag(li.Kpp) / np.diag(li.Mpp))
    np.testing.assert_allclose(ms.omega, rayleigh, rtol=1e-6)
    np.testing.assert_allclose(ms.frequency_hz, ms.omega / (2 * math.pi), rtol=1e-15)
    np.testing.assert_allclose(ms.beta, ms.z / L0, rtol=1e-15)


def test_clamped_mass_omega_equals_rayleigh_quotient_with_tip_body() -> None:
    """With a tip body, omega^2 = Kpp_aa / (Mpp_aa + m_t phi(L)^2 + J_t phi'(L)^2)."""
    ms = MODE_SETS["cm6"]
    li = _integrals(ms)
    rayleigh = np.sqrt(np.diag(li.Kpp) / np.diag(_tip_mass_matrix(ms, li)))
    np.testing.assert_allclose(ms.omega, rayleigh, rtol=1e-9)


def test_de_luca_siciliano_two_link_frequencies() -> None:
    """The De Luca-Siciliano (1991) two-link arm has modes at 0.48, 1.80 Hz and 2.18, 15.91 Hz."""
    L, rhoA, EI = 0.5, 0.2, 1.0
    J1 = 0.1 + 0.1 * 0.5**2 / 3 + 5e-4 + 0.1 * 0.5**2
    link1 = ModeSet.clamped_mass(2, L, rhoA, EI, tip_mass=1.2, tip_inertia=J1)
    link2 = ModeSet.clamped_mass(2, L, rhoA, EI, tip_mass=0.1, tip_inertia=5e-4)
    print("De Luca link 1 [Hz]:", link1.frequency_hz, "link 2 [Hz]:", link2.frequency_hz)
    assert [round(float(f), 2) for f in link1.frequency_hz] == [0.48, 1.80]
    assert [round(float(f), 2) for f in link2.frequency_hz] == [2.18, 15.91]
    assert link1.kind == link2.kind == "clamped-mass"


# --------------------------------------------------------------------------- orthonormality
@pytest.mark.parametrize("key", ["cf6", "cf30", "cm6", "cm30", "heavy"])
def test_modes_are_mass_orthonormal_and_stiffness_diagonal(key: str) -> None:
    """Mpp + m_t phiL phiL^T + J_t dphiL dphiL^T = rhoA L I and Kpp = rhoA L diag(omega^2)."""
    ms = MODE_SETS[key]
    li = _integrals(ms)
    m = ms.rhoA * ms.L
    np.testing.assert_allclose(_tip_mass_matrix(ms, li) / m, np.eye(ms.n), rtol=0, atol=1e-9)
    Kn = li.Kpp / (m * np.sqrt(np.outer(ms.omega**2, ms.omega**2)))
    np.testing.assert_allclose(Kn, np.eye(ms.n), rtol=0, atol=1e-9)


@pytest.mark.parametrize("key", ["cf30", "cm30"])
def test_high_modes_stay_bounded(key: str) -> None:
    """High modes evaluated in the stable form stay finite and bounded (|phi| <= 2 cantilever)."""
    ms = MODE_SETS[key]
    x = np.linspace(0.0, ms.L, 4001)
    phi = ms.shape(x)
    assert phi.shape == (ms.n, x.size)
    assert np.all(np.isfinite(phi))
    bound = 2.0 + 1e-9 if ms.kind == "clamped-free" else 2.5
    assert np.max(np.abs(phi)) <= bound
    for k in range(1, 4):
        scaled = ms.shape(x, k) / ms.beta[:, None] ** k
        assert np.all(np.isfinite(scaled))
        assert np.max(np.abs(scaled)) <= 2.5


def test_cantilever_tip_deflection_is_two() -> None:
    """Cantilever modes normalised to int phi^2 = L have phi(L) = +2 exactly."""
    li = _integrals(MODE_SETS["cf30"])
    np.testing.assert_allclose(li.phiL, 2.0, rtol=0, atol=1e-10)


@pytest.mark.parametrize("key", ["cf6", "cm6", "heavy"])
def test_tip_deflection_is_positive(key: str) -> None:
    """Every mode is signed so that phi_a(L) > 0."""
    assert np.all(_integrals(MODE_SETS[key]).phiL > 0.0)


# --------------------------------------------------------------------------- derivatives
@pytest.mark.parametrize("key", ["cf6", "cm6", "heavy"])
@pytest.mark.parametrize("deriv", [1, 2, 3])
def test_derivatives_match_finite_differences(key: str, deriv: int) -> None:
    """shape(x, d) is the x-derivative of shape(x, d - 1) (central differences)."""
    ms = MODE_SETS[key]
    h = 1e-5 * ms.L
    x = np.linspace(2 * h, ms.L - 2 * h, 101)
    fd = (ms.shape(x + h, deriv - 1) - ms.shape(x - h, deriv - 1)) / (2 * h)
    exact = ms.shape(x, deriv)
    scale = ms.beta[:, None] ** deriv
    assert np.max(np.abs(fd - exact) / scale) < 1e-6


@pytest.mark.parametrize("key", ["cf6", "cm6", "heavy"])
def test_differential_equation(key: str) -> None:
    """Each mode solves EI phi'''' = omega^2 rhoA phi (finite difference of phi''')."""
    ms = MODE_SETS[key]
    h = 1e-5 * ms.L
    x = np.linspace(2 * h, ms.L - 2 * h, 101)
    d4 = (ms.shape(x + h, 3) - ms.shape(x - h, 3)) / (2 * h)
    rhs = (ms.omega**2 * ms.rhoA / ms.EI)[:, None] * ms.shape(x)
    assert (
        np.max(
            np.abs(ms.EI * d4 / ms.rhoA - (ms.omega**2)[:, None] * ms.shape(x))
            / (ms.omega**2)[:, None]
        )
        < 1e-6
    )
    assert np.max(np.abs(d4 - rhs) / ms.beta[:, None] ** 4) < 1e-6


@pytest.mark.parametrize("key", ["cf6", "cf30", "cm6", "cm30", "heavy"])
def test_clamped_root_conditions(key: str) -> None:
    """phi(0) = phi'(0) = 0 at the clamp."""
    ms = MODE_SETS[key]
    assert np.max(np.abs(ms.shape(0.0, 0))) < 1e-12
    assert np.max(np.abs(ms.shape(0.0, 1) / ms.beta)) < 1e-12


@pytest.mark.parametrize("key", ["cf6", "cf30"])
def test_free_tip_conditions(key: str) -> None:
    """A free tip carries no moment and no shear: phi''(L) = phi'''(L) = 0."""
    ms = MODE_SETS[key]
    assert np.max(np.abs(ms.shape(ms.L, 2) / ms.beta**2)) < 1e-8
    assert np.max(np.abs(ms.shape(ms.L, 3) / ms.beta**3)) < 1e-8


@pytest.mark.parametrize("key", ["cm6", "cm30", "heavy"])
def test_tip_body_conditions(key: str) -> None:
    """A tip body balances the moment (EI phi'' = omega^2 J_t phi') and shear at x = L."""
    ms = MODE_SETS[key]
    w2 = ms.omega**2
    phi, d1, d2, d3 = (ms.shape(ms.L, k) for k in range(4))
    moment = ms.EI * d2 - w2 * ms.tip_inertia * d1
    shear = ms.EI * d3 + w2 * ms.tip_mass * phi
    assert np.max(np.abs(moment) / (ms.EI * ms.beta**2 + w2 * ms.tip_inertia * ms.beta)) < 1e-8
    assert np.max(np.abs(shear) / (ms.EI * ms.beta**3 + w2 * ms.tip_mass)) < 1e-8


def test_fourth_derivative_is_beta4_phi() -> None:
    """The analytic fourth derivative equals beta^4 phi."""
    ms = MODE_SETS["cm6"]
    x = np.linspace(0.0, ms.L, 51)
    np.testing.assert_allclose(
        ms.shape(x, 4), ms.beta[:, None] ** 4 * ms.shape(x), rtol=0, atol=1e-9 * ms.beta.max() ** 4
    )


# --------------------------------------------------------------------------- integrals
def _brute_force(ms: ModeSet, n_grid: int = 20001) -> dict[str, np.ndarray]:
    """Independent integrals on a fine uniform grid (cumulative Simpson for S, Simpson outside)."""
    x = np.linspace(0.0, ms.L, n_grid)
    phi = ms.shape(x)
    d = ms.shape(x, 1)
    dd = ms.shape(x, 2)
    prod = d[:, None, :] * d[None, :, :]
    S = cumulative_simpson(prod, x=x, axis=-1, initial=0.0)
    r = ms.rhoA

    def integ(f: np.ndarray) -> np.ndarray:
        return simpson(f, x=x, axis=-1)

    return {
        "sphi": integ(r * phi),
        "xphi": integ(r * x * phi),
        "Mpp": integ(r * phi[:, None, :] * phi[None, :, :]),
        "Kpp": integ(ms.EI * dd[:, None, :] * dd[None, :, :]),
        "SL": S[..., -1],
        "Sbar": integ(r * S),
        "XS": integ(r * x * S),
        "T3": integ(r * phi[:, None, None, :] * S[None, :, :, :]),
        "T4": integ(r * S[:, :, None, None, :] * S[None, None, :, :, :]),
    }


@pytest.mark.parametrize("key", ["cf3", "cm3"])
def test_integrals_match_brute_force(key: str) -> None:
    """All modal integrals agree with an independent fine-grid Simpson evaluation to 1e-8."""
    if key == "cf3":
        ms = ModeSet.clamped_free(3, L0, RHOA0, EI0)
    else:
        ms = ModeSet.clamped_mass(3, L0, RHOA0, EI0, 0.7, 0.05)
    li = _integrals(ms)
    ref = _brute_force(ms)
    for name, expected in ref.items():
        got = getattr(li, name)
        assert got.shape == expected.shape, name
        err = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
        assert err < 1e-8, (name, err)
    # symmetry of the foreshortening kernel
    np.testing.assert_allclose(li.T3, np.transpose(li.T3, (0, 2, 1)), rtol=0, atol=1e-14)
    np.testing.assert_allclose(li.T4, np.transpose(li.T4, (2, 3, 0, 1)), rtol=0, atol=1e-14)
    np.testing.assert_allclose(li.T4, np.transpose(li.T4, (1, 0, 2, 3)), rtol=0, atol=1e-14)


def test_single_mode_T4_and_SL_by_nested_quad() -> None:
    """With one mode, T4 = int rhoA S(x)^2 dx and SL = int phi'^2 dx (nested adaptive quad)."""
    ms = ModeSet.clamped_mass(1, L0, RHOA0, EI0, 0.3, 0.02)
    li = _integrals(ms)

    def dphi2(s: float) -> float:
        return float(ms.shape(s, 1)[0]) ** 2

    def S(x: float) -> float:
        return quad(dphi2, 0.0, x, epsabs=0, epsrel=1e-13)[0]

    SL = quad(dphi2, 0.0, ms.L, epsabs=0, epsrel=1e-13)[0]
    T4 = quad(lambda x: ms.rhoA * S(x) ** 2, 0.0, ms.L, epsabs=0, epsrel=1e-12)[0]
    assert li.T4.shape == (1, 1, 1, 1)
    assert abs(li.SL[0, 0] - SL) < 1e-10 * SL
    assert abs(li.T4[0, 0, 0, 0] - T4) < 1e-9 * T4


def test_SL_diagonal_is_slope_energy() -> None:
    """diag(SL) = int phi_a'^2 dx and SL = S(L) from S_at; S(0) = 0."""
    ms = MODE_SETS["cf6"]
    li = _integrals(ms)
    x, w = quadrature(ms.L, 400)
    d = ms.shape(x, 1)
    np.testing.assert_allclose(np.diag(li.SL), (d * d) @ w, rtol=1e-12)
    S = S_at(ms, np.array([0.0, 0.4 * ms.L, ms.L]))
    assert S.shape == (6, 6, 3)
    np.testing.assert_allclose(S[..., 0], 0.0, atol=0)
    np.testing.assert_allclose(S[..., 2], li.SL, rtol=0, atol=1e-12 * np.abs(li.SL).max())
    np.testing.assert_allclose(S[..., 1], S[..., 1].T, rtol=0, atol=0)


def test_rigid_body_integrals_of_a_line_of_mass() -> None:
    """m = rhoA L, s1 = rhoA L^2/2, J0 = rhoA L^3/3 and a rigid link has empty modal arrays."""
    li = link_integrals(None, L0, RHOA0, EI0)
    assert li.m == pytest.approx(RHOA0 * L0, rel=1e-15)
    assert li.s1 == pytest.approx(RHOA0 * L0**2 / 2, rel=1e-15)
    assert li.J0 == pytest.approx(RHOA0 * L0**3 / 3, rel=1e-15)
    assert li.n == 0
    assert li.sphi.shape == li.xphi.shape == li.phiL.shape == li.dphiL.shape == (0,)
    for name in ("Mpp", "Kpp", "SL", "Sbar", "XS"):
        assert getattr(li, name).shape == (0, 0)
    assert li.T3.shape == (0, 0, 0)
    assert li.T4.shape == (0, 0, 0, 0)
    flex = _integrals(MODE_SETS["cf6"])
    assert (flex.m, flex.s1, flex.J0) == (li.m, li.s1, li.J0)


def test_integral_arrays_are_read_only() -> None:
    """Precomputed integrals and roots cannot be modified in place."""
    ms = MODE_SETS["cf6"]
    li = _integrals(ms)
    for name in ("sphi", "Mpp", "T3", "T4"):
        arr = getattr(li, name)
        assert arr.dtype == np.float64
        with pytest.raises(ValueError):
            arr[(0,) * arr.ndim] = 1.0
    with pytest.raises(ValueError):
        ms.z[0] = 1.0
    with pytest.raises(AttributeError):
        ms.L = 2.0  # type: ignore[misc]


def test_default_quadrature_is_converged() -> None:
    """The default rule agrees with a rule four times finer to 1e-12 relative (n = 30)."""
    ms = MODE_SETS["cf30"]
    a = _integrals(ms)
    b = link_integrals(ms, ms.L, ms.rhoA, ms.EI, n_quad=4 * default_n_quad(ms))
    for name in ("Mpp", "Kpp", "Sbar", "XS", "T3", "T4"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.max(np.abs(x - y)) <= 1e-12 * np.max(np.abs(y)), name


def test_quadrature_integrates_polynomials() -> None:
    """The composite Gauss rule integrates x^5 on [0, L] exactly."""
    x, w = quadrature(2.0, 45)
    assert x.size >= 45 and np.all(np.diff(x) > 0)
    assert abs(w @ x**5 - 2.0**6 / 6) < 1e-12


def _gauss(a: float, b: float, m: int) -> tuple[np.ndarray, np.ndarray]:
    """m-point Gauss-Legendre nodes and weights on [a, b] (numpy, not flexarm's rule)."""
    xi, wi = _leggauss(m)
    return a + 0.5 * (b - a) * (xi + 1.0), 0.5 * (b - a) * wi


@functools.cache
def _leggauss(m: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(m)


def _direct_integrals(ms: ModeSet, m_outer: int = 300, m_inner: int = 200) -> dict:
    """S, T3, T4, ... by plain nested Gauss quadrature: one global rule on [0, L] and, at each
    of its nodes x_q, its own rule on [0, x_q] for S(x_q) (full (n, n, Q) arrays, no pairs)."""
    x, w = _gauss(0.0, ms.L, m_outer)
    S = np.empty((ms.n, ms.n, x.size))
    for q, xq in enumerate(x):
        s, ws = _gauss(0.0, float(xq), m_inner)
        d = ms.shape(s, 1)
        S[..., q] = (d * ws) @ d.T
    s, ws = _gauss(0.0, ms.L, m_inner)
    d = ms.shape(s, 1)
    rw = ms.rhoA * w
    phi = ms.shape(x)
    return {
        "SL": (d * ws) @ d.T,
        "Sbar": S @ rw,
        "XS": S @ (rw * x),
        "T3": np.einsum("aq,bcq,q->abc", phi, S, rw),
        "T4": np.einsum("abq,cdq,q->abcd", S, S, rw),
    }


@pytest.mark.parametrize("key", ["cf4", "cm4", "heavy"])
def test_pair_packed_integrals_equal_direct_quadrature(key: str) -> None:
    """T4, T3, Sbar, XS, SL (S for pairs a <= b, T4 by one symmetric BLAS product) equal a
    direct nested Gauss evaluation with full S arrays to 1e-12 relative."""
    if key == "cf4":
        ms = ModeSet.clamped_free(4, L0, RHOA0, EI0)
    elif key == "cm4":
        ms = ModeSet.clamped_mass(4, L0, RHOA0, EI0, 0.7, 0.05)
    else:
        ms = MODE_SETS["heavy"]
    li = _integrals(ms)
    for name, expected in _direct_integrals(ms).items():
        got = getattr(li, name)
        assert got.shape == expected.shape, name
        err = np.max(np.abs(got - expected)) / np.max(np.abs(expected))
        assert err < 1e-12, (name, err)


@pytest.mark.parametrize("key", ["cf30", "cm30"])
def test_30_mode_foreshortening_integrals_symmetric_and_positive(key: str) -> None:
    """With 30 modes SL, Sbar, XS, T3 and T4 keep their symmetries exactly, and T4, the Gram
    matrix int rhoA S_ab S_cd of the kernels, is positive semi-definite (to rounding)."""
    li = _integrals(MODE_SETS[key])
    n = li.n
    for name in ("SL", "Sbar", "XS"):
        arr = getattr(li, name)
        np.testing.assert_array_equal(arr, arr.T, err_msg=name)
    np.testing.assert_array_equal(li.T3, np.transpose(li.T3, (0, 2, 1)))
    for perm in [(1, 0, 2, 3), (0, 1, 3, 2), (2, 3, 0, 1)]:
        np.testing.assert_array_equal(li.T4, np.transpose(li.T4, perm), err_msg=str(perm))
    ev = np.linalg.eigvalsh(li.T4.reshape(n * n, n * n))
    assert ev.min() >= -1e-12 * ev.max()
    # int rhoA S_aa >= 0 and S_aa(L) = int phi_a'^2 > 0
    assert np.all(np.diag(li.Sbar) > 0.0) and np.all(np.diag(li.SL) > 0.0)


@pytest.mark.parametrize("key", ["cf30", "cm30"])
def test_S_at_between_nodes_equals_direct_quadrature(key: str) -> None:
    """S_at at arbitrary abscissae equals a 400-point Gauss rule on [0, x] to 1e-12 relative."""
    ms = MODE_SETS[key]
    x = np.random.default_rng(7).uniform(0.0, ms.L, 25)
    S = S_at(ms, x)
    ref = np.empty_like(S)
    for k, xk in enumerate(x):
        s, ws = _gauss(0.0, float(xk), 400)
        d = ms.shape(s, 1)
        ref[..., k] = (d * ws) @ d.T
    assert np.max(np.abs(S - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_roots_equal_scipy_brentq() -> None:
    """The pure-Python Brent refinement gives the roots scipy.optimize.brentq gives (4 eps)."""
    from scipy.optimize import brentq

    eps = np.finfo(float).eps
    z = clamped_free_roots(60)
    for k, zk in enumerate(z, start=1):
        ref = brentq(
            lambda t: np.cos(t) + 1.0 / np.cosh(t),
            (k - 1) * math.pi,
            k * math.pi,
            xtol=1e-300,
            rtol=4 * eps,
        )
        assert abs(zk - ref) <= 4 * eps * ref
    mu, j = 0.5, 0.1
    for zk in clamped_mass_roots(30, mu, j):

        def f(t: float) -> float:
            c, s, ch, sh = np.cos(t), np.sin(t), np.cosh(t), np.sinh(t)
            M, J = mu * t, j * t**3
            det = 1 + c * ch + M * (c * sh - s * ch) - J * (c * sh + s * ch) + M * J * (1 - c * ch)
            return det / ch

        ref = brentq(f, zk - 0.05, zk + 0.05, xtol=1e-300, rtol=4 * eps)
        assert abs(zk - ref) <= 4 * eps * ref


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: ModeSet.clamped_free(0, 1.0, 1.0, 1.0), "n"),
        (lambda: ModeSet.clamped_free(2, 0.0, 1.0, 1.0), "L"),
        (lambda: ModeSet.clamped_free(2, -1.0, 1.0, 1.0), "L"),
        (lambda: ModeSet.clamped_free(2, 1.0, float("nan"), 1.0), "rhoA"),
        (lambda: ModeSet.clamped_free(2, 1.0, 1.0, float("inf")), "EI"),
        (lambda: ModeSet.clamped_mass(2, 1.0, 1.0, 1.0, -0.1, 0.0), "tip_mass"),
        (lambda: ModeSet.clamped_mass(2, 1.0, 1.0, 1.0, 0.1, -1e-3), "tip_inertia"),
        (lambda: clamped_free_roots(0), "n"),
        (lambda: clamped_mass_roots(0, 0.1, 0.1), "n"),
        (lambda: clamped_mass_roots(3, float("nan"), 0.1), "mu"),
        (lambda: clamped_mass_roots(3, 0.1, -1.0), "j"),
        (lambda: link_integrals(None, -1.0, 1.0, 1.0), "L"),
        (lambda: link_integrals(MODE_SETS["cf6"], 2.0 * L0, RHOA0, EI0), "L"),
        (lambda: MODE_SETS["cf6"].shape(np.array([0.0, 1.01 * L0])), "x"),
        (lambda: MODE_SETS["cf6"].shape(np.array([-0.01])), "x"),
        (lambda: MODE_SETS["cf6"].shape(0.5, deriv=5), "deriv"),
        (lambda: ModeSet(L=1.0, rhoA=1.0, EI=1.0, z=np.array([1.8])), "z[0]"),
    ],
)
def test_bad_input_raises_invalid_config(call: Callable[[], object], field: str) -> None:
    """Invalid arguments raise InvalidConfig naming the argument and its value."""
    with pytest.raises(InvalidConfig) as info:
        call()
    assert info.value.field == field
    assert field.split("[")[0] in str(info.value)


def test_invalid_config_is_a_value_error() -> None:
    """InvalidConfig from the beam module is catchable as ValueError and carries the value."""
    with pytest.raises(ValueError):
        clamped_free_roots(-3)
    with pytest.raises(InvalidConfig) as info:
        ModeSet.clamped_free(2, 1.0, -2.5, 1.0)
    assert info.value.value == -2.5
    assert "-2.5" in str(info.value)

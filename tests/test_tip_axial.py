"""The axial tip displacement u(L) of the flexible links (Result variable ``tip_axial``).

u(L) = -1/2 delta^T S(L) delta is checked against S(L) integrated here from the mode slopes
(``ModeSet.shape(x, 1)``, numpy's own Gauss-Legendre rule, not flexarm's quadrature) and
against -1/2 int_0^L w'^2 dx of the deflected centreline w(x) = phi(x)^T delta (differentiated
numerically, Simpson's rule): the same quantity by two independent roads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson

from flexarm.outputs import axial_tip_displacement
from helpers import built_arm, mixed_arm, rod

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _S_by_quadrature(ms, nodes: int = 200) -> np.ndarray:
    """S_ab(L) = int_0^L phi_a' phi_b' dx by a plain Gauss-Legendre rule."""
    xi, wi = np.polynomial.legendre.leggauss(nodes)
    x = 0.5 * ms.L * (xi + 1.0)
    w = 0.5 * ms.L * wi
    dphi = ms.shape(x, 1)  # (n, nodes)
    return (dphi * w) @ dphi.T


@pytest.mark.parametrize("mode_shape", ["clamped-free", "clamped-loaded"])
def test_single_link_tip_axial_is_minus_half_delta_S_delta(mode_shape):
    """One flexible link: u(L) = -1/2 sum_ab delta_a delta_b S_ab(L), and it is <= 0."""
    b = built_arm([rod(0.9, 1.3, True, 4, EI=30.0, mode_shape=mode_shape)], payload=(0.25, 0.004))
    ms = b.modesets[0]
    rng = np.random.default_rng(7)
    D = rng.uniform(-0.05, 0.05, (50, 4))
    u = axial_tip_displacement(b.model, D)
    assert u.shape == (50, 1)
    S = _S_by_quadrature(ms)
    ref = -0.5 * np.einsum("ta,ab,tb->t", D, S, D)
    np.testing.assert_allclose(u[:, 0], ref, rtol=1e-12, atol=0.0)
    assert np.all(u <= 0.0)
    # one state at a time gives the same, as a vector of one entry per flexible link
    np.testing.assert_allclose(axial_tip_displacement(b.model, D[3]), u[3], rtol=0, atol=0)
    assert np.all(axial_tip_displacement(b.model, np.zeros((3, 4))) == 0.0)


def test_single_link_tip_axial_is_the_centreline_foreshortening():
    """u(L) = -1/2 int_0^L w'(x)^2 dx of the centreline w = phi^T delta."""
    b = built_arm([rod(1.2, 0.9, True, 3, EI=20.0)])
    ms = b.modesets[0]
    x = np.linspace(0.0, ms.L, 20001)
    rng = np.random.default_rng(3)
    D = rng.uniform(-0.04, 0.04, (5, 3))
    u = axial_tip_displacement(b.model, D)[:, 0]
    for t in range(D.shape[0]):
        w = D[t] @ ms.shape(x)
        dw = np.gradient(w, x, edge_order=2)
        ref = -0.5 * simpson(dw**2, x=x)
        assert u[t] == pytest.approx(ref, rel=2e-7)  # second-order differences, h = 60 um
        assert u[t] < 0.0


def test_each_flexible_link_has_its_own_column():
    """Two flexible links (first and last): each column uses only that link's coordinates."""
    b = mixed_arm()
    m = b.model
    rng = np.random.default_rng(11)
    D = rng.uniform(-0.03, 0.03, (20, m.n_f))
    u = axial_tip_displacement(m, D)
    assert u.shape == (20, 2)
    for col, i in enumerate(b.flexible_links):
        o, k = int(m.off[i]), int(m.nmodes[i])
        S = _S_by_quadrature(b.modesets[i])
        d = D[:, o : o + k]
        np.testing.assert_allclose(
            u[:, col], -0.5 * np.einsum("ta,ab,tb->t", d, S, d), rtol=1e-12, atol=0.0
        )


def test_no_foreshortening_without_stiffening():
    """stiffening = false has no u in its kinematics: u(L) = 0 (as its centreline)."""
    b = mixed_arm(stiffening=False)
    D = np.random.default_rng(5).uniform(-0.03, 0.03, (4, b.model.n_f))
    assert np.all(axial_tip_displacement(b.model, D) == 0.0)


@pytest.fixture(scope="module")
def paper_run():
    """0.3 s of the paper's arm (Case 2's strategy): link 3 bends by millimetres."""
    import flexarm

    cfg = flexarm.load(EXAMPLES / "paper.toml")
    cfg = flexarm.from_dict(
        flexarm.apply_overrides(
            flexarm.to_dict(cfg), ["simulation.t_end=0.3", 'strategy={name="vibration", xi_c=0.7}']
        )
    )
    return cfg, flexarm.run(cfg)


def test_tip_axial_reaches_the_result_and_the_csv(paper_run):
    """A short paper run: ``tip_axial`` is u(L) of the stored phi, and a CSV column."""
    import flexarm

    cfg, res = paper_run
    ds = res.ds
    assert ds["tip_axial"].dims == ("time", "flink")
    assert ds["tip_axial"].attrs["units"] == "m"
    b = flexarm.build(cfg.arm)
    phi = ds["phi"].values
    S = _S_by_quadrature(b.modesets[2])
    ref = -0.5 * np.einsum("ta,ab,tb->t", phi, S, phi)
    np.testing.assert_allclose(ds["tip_axial"].values[:, 0], ref, rtol=1e-12, atol=1e-300)
    assert np.max(np.abs(ref)) > 0.0  # the link has bent
    df = res.to_dataframe()
    np.testing.assert_array_equal(df["tip_axial_link3_m"].values, ds["tip_axial"].values[:, 0])


def test_validate_uses_the_results_tip_axial_and_recomputes_it_for_old_files(paper_run):
    """flexarm validate's u(L) is the Result's; a file without it gets the same from phi."""
    from flexarm.results import Result
    from flexarm.studies.validate import flexarm_series

    cfg, res = paper_run
    u = res.ds["tip_axial"].values
    np.testing.assert_array_equal(flexarm_series(res, cfg).tip_u, u)
    old = Result(res.ds.drop_vars("tip_axial"))  # as read from a file written before it existed
    assert np.all(np.isnan(old.ds["tip_axial"].values))
    np.testing.assert_allclose(flexarm_series(old, cfg).tip_u, u, rtol=0, atol=0)

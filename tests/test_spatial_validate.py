"""The spatial model against Exudyn: one beam on two prescribed joints (about y, then z).

flexarm's spatial model (:mod:`flexarm.spatial`) with the joint angles imposed, against a
chain of Exudyn's 3-D ANCF beam elements clamped to a driven rigid body
(:mod:`flexarm.spatial.validate`, docs/spatial-validation.md).  Gravity is off.  The
issue's targets: the tip deflection's peak within 1 % and its free-vibration amplitude
within 2 %, in both bending planes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm.spatial.validate import (
    PLANES,
    TIP_MASS_CASE,
    SpatialCase,
    compare_spatial,
    exudyn_response,
    mode_convergence,
    plot_spatial,
    prescribed_response,
    rest_to_rest,
)
from flexarm.studies.validate import ExudynSettings, signal_metrics

pytest.importorskip("exudyn")


def test_rest_to_rest_is_smooth_and_consistent() -> None:
    """q' and q'' are the derivatives of q; all start at rest and end at rest at the travel."""
    motion = rest_to_rest([0.4, -0.5], [0.6, 0.53])
    h = 1e-6
    for t in (0.05, 0.3, 0.52):
        q0, qd0, qdd0 = motion(t)
        qp, qdp, _ = motion(t + h)
        qm, qdm, _ = motion(t - h)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd0, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose((qdp - qdm) / (2 * h), qdd0, rtol=1e-6, atol=1e-7)
    q, qd, qdd = motion(0.0)
    np.testing.assert_array_equal(q, 0.0)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-15)
    q, qd, qdd = motion(1.0)
    np.testing.assert_allclose(q, [0.4, -0.5])
    np.testing.assert_allclose(qd, 0.0, atol=1e-15)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)


def test_flexarm_planes_decouple_and_lag() -> None:
    """A turn about z alone bends in x-y only; the beam lags behind the turn in both planes."""
    case = SpatialCase(amplitudes=(0.0, 0.5), t_end=0.25, dt=2e-3)
    s = prescribed_response(case.arm(1), case.motion(), case.t_end, case.dt)
    assert np.max(np.abs(s.w)) < 1e-12
    assert s.v[s.time.searchsorted(0.1)] < 0.0  # q2'' > 0: the tip lags towards -y
    case = SpatialCase(amplitudes=(0.4, 0.0), t_end=0.25, dt=2e-3)
    s = prescribed_response(case.arm(1), case.motion(), case.t_end, case.dt)
    assert np.max(np.abs(s.v)) < 1e-12
    # Rot_y turns x towards -z: the lagging tip is at +z
    assert s.w[s.time.searchsorted(0.1)] > 0.0


@pytest.mark.slow
def test_early_response_agrees_coarsely() -> None:
    """A quick, coarse run of both engines over the first 0.4 s: the peaks within 3 %.

    The tight check is :func:`test_spatial_targets` (slow); this one catches a wrong
    frame, sign or axis of the Exudyn model (those are 100 % errors) within seconds.
    """
    case = SpatialCase(t_end=0.4, dt=2e-3)
    fx = prescribed_response(case.arm(2), case.motion(), case.t_end, case.dt)
    ex = exudyn_response(case, ExudynSettings(elements=6, step=2e-3)).at(fx.time)
    for plane in PLANES:
        a, b = getattr(fx, plane), getattr(ex, plane)
        assert np.max(np.abs(a)) > 1e-3  # millimetres: a real signal
        assert abs(np.max(np.abs(a)) / np.max(np.abs(b)) - 1.0) < 0.03, plane
        assert np.max(np.abs(a - b)) < 0.05 * np.max(np.abs(b)), plane
    assert np.max(np.abs(ex.twist)) < 1e-3  # a doubly symmetric section hardly twists


@pytest.mark.slow
def test_mode_convergence() -> None:
    """flexarm's metrics settle with the number of clamped-free modes per plane.

    3 -> 4 modes per plane moves no peak or free amplitude by more than 0.1 %.
    """
    rows = mode_convergence(SpatialCase(), n_bends=(3, 4))
    for plane in PLANES:
        for metric in ("peak", "free_amplitude"):
            a, b = rows[0][f"{plane}_{metric}"], rows[1][f"{plane}_{metric}"]
            assert abs(a / b - 1.0) < 1e-3, (plane, metric, a, b)


@pytest.mark.slow
@pytest.mark.long
def test_spatial_targets(tmp_path: object) -> None:
    """The issue's targets in both planes: peak within 1 %, free amplitude within 2 %.

    Against Exudyn refined once (32 elements, h = 0.5 ms); Exudyn's own convergence from
    16 elements and 1 ms is below 0.1 % (docs/spatial-validation.md has the numbers).
    """
    c = compare_spatial(SpatialCase(), n_bend=4)
    for plane in PLANES:
        assert abs(c.row(plane, "peak")["rel_error"]) < 0.01, c.table()
        assert abs(c.row(plane, "free_amplitude")["rel_error"]) < 0.02, c.table()
        assert abs(c.row(plane, "frequency")["rel_error"]) < 0.01, c.table()
        for metric in ("peak", "free_amplitude"):
            assert abs(c.row(plane, metric)["exudyn_convergence"]) < 0.005, c.table()
    path = plot_spatial(c, f"{tmp_path}/spatial.png")
    assert path.stat().st_size > 1000
    m = signal_metrics(c.flexarm.time, c.flexarm.v, c.case.motion_end)
    assert math.isfinite(m["frequency"])


@pytest.mark.slow
@pytest.mark.long
def test_spatial_targets_with_a_tip_mass() -> None:
    """The targets with a tip mass of half the beam's (the payload path of the model)."""
    c = compare_spatial(TIP_MASS_CASE, n_bend=4)
    for plane in PLANES:
        assert abs(c.row(plane, "peak")["rel_error"]) < 0.01, c.table()
        assert abs(c.row(plane, "free_amplitude")["rel_error"]) < 0.02, c.table()
        assert abs(c.row(plane, "frequency")["rel_error"]) < 0.01, c.table()

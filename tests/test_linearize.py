"""The linearised arm: closed form at rest, static equilibrium under gravity, linear response."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import flexarm
from flexarm.cli import app
from flexarm.config import apply_overrides, from_dict, to_dict
from flexarm.dynamics import accelerations, dynamics
from flexarm.modal import static_deflection
from flexarm.schemes.forward import forward_dynamics
from flexarm.studies.linearize import linearize

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def paper(*overrides: str) -> flexarm.Config:
    return from_dict(
        apply_overrides(to_dict(flexarm.load(EXAMPLES / "paper.toml")), list(overrides))
    )


def test_horizontal_arm_matches_the_closed_form():
    """At rest without gravity: A = [[0, I], [-M^-1 K_s, -M^-1 C_s]], B = [[0], [M^-1 [I; 0]]]."""
    cfg = paper()
    built = flexarm.build(cfg)
    m = built.model
    n = m.n_q + m.n_f
    lm = linearize(built, np.asarray(cfg.initial.q))
    assert np.all(lm.x0[m.n_q :] == 0) and np.all(lm.u0 == 0)  # no gravity: no deflection
    M = dynamics(m, lm.x0[:n], np.zeros(n)).M
    Ks = np.zeros((n, n))
    Cs = np.zeros((n, n))
    Ks[m.n_q :, m.n_q :] = m.K
    Cs[m.n_q :, m.n_q :] = m.C
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ Ks, -Mi @ Cs]])
    np.testing.assert_allclose(lm.A, A, rtol=0, atol=1e-9 * np.abs(A).max())
    np.testing.assert_allclose(lm.B[n:], Mi[:, : m.n_q], rtol=0, atol=1e-9 * np.abs(Mi).max())
    # the free joints give 2 n_R poles at 0; the rest are the pinned arm's modes, as the
    # generalised eigenproblem of (K_s, M) says
    w2 = np.sort(np.linalg.eigvals(Mi @ Ks).real)[m.n_q :]
    undamped = np.sqrt(w2) / (2 * math.pi)
    np.testing.assert_allclose(lm.frequencies_hz(), undamped, rtol=1e-3)  # light damping


@pytest.mark.slow
def test_static_equilibrium_under_gravity_and_the_linear_response():
    """With gravity: the equilibrium holds still, and a small torque step is answered by the
    linear model as by the nonlinear dynamics (to second order in the amplitude)."""
    cfg = paper("arm.gravity=[0.0, -9.81]")
    built = flexarm.build(cfg)
    m = built.model
    n = m.n_q + m.n_f
    q = np.asarray(cfg.initial.q)
    delta, tau0 = static_deflection(m, q)
    assert float(np.max(np.abs(delta))) > 1e-4  # link 3 sags
    psi = np.concatenate((q, delta))
    acc = accelerations(m, psi, np.zeros(n), tau0)
    assert float(np.max(np.abs(acc))) < 1e-9
    lm = linearize(built, q)
    du = np.array([0.05, -0.03, 0.002])  # N m, small
    t = np.linspace(0.0, 0.3, 301)
    _, P, _ = forward_dynamics(m, psi, np.zeros(n), t, lambda tt, a, b: tau0 + du)
    # linear: x' = A dx + B du from dx = 0, by the matrix exponential
    from scipy.linalg import expm

    nx = lm.A.shape[0]
    big = np.zeros((nx + 1, nx + 1))
    big[:nx, :nx] = lm.A
    big[:nx, nx] = lm.B @ du
    lin = np.array([(expm(big * tt)[:nx, nx]) for tt in t])[:, :n]
    dev = P - psi
    err = np.abs(lin - dev).max(axis=0)
    size = np.abs(dev).max(axis=0)
    assert np.all(err <= 0.02 * size + 1e-12), (err, size)


def test_state_space_object_and_cli_files(tmp_path):
    control = pytest.importorskip("control")
    cfg = paper()
    lm = linearize(flexarm.build(cfg), np.asarray(cfg.initial.q))
    sys_ = lm.to_control()
    assert isinstance(sys_, control.StateSpace)
    assert sys_.ninputs == 3 and sys_.noutputs == 5 and sys_.nstates == 10
    assert sys_.input_labels == ["tau1", "tau2", "tau3"]
    out = tmp_path / "lin"
    res = CliRunner().invoke(
        app, ["linearize", str(EXAMPLES / "paper.toml"), "--at", "q=70,-140,50", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    d = np.load(out / "paper-linear.npz")
    np.testing.assert_allclose(d["x0"][:3], np.radians([70, -140, 50]))
    assert d["A"].shape == (10, 10) and list(d["inputs"]) == [
        "tau1 [N m]",
        "tau2 [N m]",
        "tau3 [N m]",
    ]
    from scipy.io import loadmat

    assert loadmat(out / "paper-linear.mat")["B"].shape == (10, 3)
    assert "frequency [Hz]" in res.output


def test_static_start_has_no_sag_transient():
    """initial.deflection = "static": the run starts in the static deflection, at rest."""
    d = to_dict(paper("arm.gravity=[0.0, -9.81]", "simulation.t_end=0.5"))
    d["strategy"] = {"name": "pseudoinverse"}
    swings = {}
    for how in ("undeformed", "static"):
        d["initial"]["deflection"] = how
        cfg = from_dict(d)
        assert from_dict(to_dict(cfg)) == cfg
        tip = flexarm.run(cfg, outputs=("kinematics",)).ds["tip_deflection"].values[:, 0]
        swings[how] = float(tip.max() - tip.min())
    built = flexarm.build(cfg)
    sag = static_deflection(built.model, np.asarray(cfg.initial.q))[0]
    assert abs(float(built.model.phiL[2, :2] @ sag)) > 0.01  # a 2 cm static sag
    assert swings["static"] < 0.1 * swings["undeformed"]

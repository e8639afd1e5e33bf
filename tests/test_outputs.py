"""The derived outputs against an independent computation, and the groups computed together.

The ``modal`` group of a run (eqs. (11), (21) and the coupling index) is recomputed at sampled
rows with SciPy's own decompositions: the generalised eigenproblem of the flexural block, an
orthonormal null space of J, and the SVDs of ``A = P^T G N`` and ``P^T G Z``.  The torques
that the modal kernel computes beside it are the torques kernel's, bit for bit.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import flexarm
from flexarm.dynamics import dynamics
from flexarm.kinematics import jacobian
from flexarm.outputs import torques_at

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _short_run(name: str) -> flexarm.Result:
    cfg = flexarm.load(EXAMPLES / name)
    sim = dataclasses.replace(cfg.simulation, t_end=0.4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        return flexarm.run(dataclasses.replace(cfg, simulation=sim))


@pytest.fixture(scope="module", params=["paper.toml", "four_link.toml"])
def result(request) -> flexarm.Result:
    return _short_run(request.param)


def test_the_modal_group_is_scipys_decomposition(result):
    m = result.built.model
    nq, nf = int(m.n_q), int(m.n_f)
    assert nf > 0
    Q, QD, D, DD = (np.asarray(result[k]) for k in ("q", "qd", "phi", "phid"))
    for r in np.linspace(0, Q.shape[0] - 1, 7).astype(int):
        Ms = dynamics(m, np.r_[Q[r], D[r]], np.r_[QD[r], DD[r]]).M
        Mf, G = Ms[nq:, nq:], Ms[nq:, :nq]
        w2, P = scipy.linalg.eigh(np.asarray(m.K), Mf)
        P = P * np.where(P[np.argmax(np.abs(P), axis=0), range(nf)] < 0, -1.0, 1.0)
        np.testing.assert_allclose(result["omega"][r], np.sqrt(w2), rtol=1e-9)
        np.testing.assert_allclose(result["eta"][r], P.T @ Mf @ D[r], rtol=1e-8, atol=1e-14)
        Z = scipy.linalg.null_space(jacobian(m, Q[r]))
        nz = Z.shape[1]
        sA = np.linalg.svd(P.T @ G @ (Z @ Z.T), compute_uv=False)
        sZ = np.linalg.svd(P.T @ G @ Z, compute_uv=False)
        scale = sA[0]
        assert result["norm_A"][r] == pytest.approx(scale, rel=1e-9)
        assert result["rank_A"][r] == min(nz, nf)
        # the min(n_Z, n_F)-th singular value of P^T G Z (modal.coupling_index)
        assert result["coupling"][r] == pytest.approx(sZ[min(nz, nf) - 1], abs=1e-9 * scale)


def test_the_torques_beside_the_modal_group_are_the_torques_kernels(result):
    result.compute(("torques", "modal"))  # one kernel for both groups
    m = result.built.model
    Q, QD, QDD, D, DD = (np.asarray(result[k]) for k in ("q", "qd", "qdd", "phi", "phid"))
    assert np.array_equal(result["tau"], torques_at(m, Q, QD, QDD, D, DD))


def test_groups_computed_together_equal_groups_read_alone():
    together = _short_run("paper.toml")
    together.compute(("kinematics", "torques", "modal", "jacobian"))
    alone = _short_run("paper.toml")
    for name in ("tau", "coupling", "norm_A", "eta", "sigma_min", "x_actual"):
        assert np.array_equal(together[name], alone[name]), name

"""The run entry point: batches, output groups, the lazy Result, bad inputs."""

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexarm
from flexarm.exceptions import InvalidConfig
from flexarm.runner import run_batch


def _config(
    strategy: str = "pseudoinverse",
    t_end: float = 0.3,
    q0=(75.0, -150.0, 60.0),
    scheme: str = "paper",
):
    d = flexarm.to_dict(flexarm.load("examples/paper.toml"))
    d["strategy"] = (
        {"name": strategy} if strategy == "pseudoinverse" else dict(d["strategy"], name=strategy)
    )
    d["simulation"]["t_end"] = t_end
    d["simulation"]["scheme"] = scheme
    d["initial"]["q_deg"] = list(q0)
    return flexarm.from_dict(d)


def test_batch_equals_runs_one_by_one():
    """run_batch gives bit-identical states to run_config, for every strategy and scheme mixed."""
    cfgs = [_config(q0=(75.0 + k, -150.0, 60.0)) for k in range(3)] + [
        _config("vibration"),
        _config("vibration_mobility", scheme="rk4"),
        _config(scheme="adaptive"),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        batch = run_batch(cfgs, outputs=(), threads=2)
        single = [flexarm.run(c, outputs=()) for c in cfgs]
    assert len(batch) == len(cfgs)
    for b, s in zip(batch, single, strict=True):
        assert b.status == s.status
        for var in ("q", "qd", "qdd", "phi", "phid"):
            np.testing.assert_array_equal(b.ds[var].values, s.ds[var].values)


def test_batch_threads_do_not_change_results():
    """One thread and two threads give the same runs."""
    cfgs = [_config(q0=(70.0 + 2 * k, -150.0, 60.0)) for k in range(4)]
    a = run_batch(cfgs, outputs=(), threads=1)
    b = run_batch(cfgs, outputs=(), threads=2)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.ds["q"].values, y.ds["q"].values)


def test_output_groups_are_computed_only_when_asked():
    """A run with outputs=("kinematics",) has the kinematics and NaN torques and modes."""
    r = flexarm.run(_config(), outputs=("kinematics",))
    ds = r.ds
    assert np.all(np.isfinite(ds["x_nominal"].values))
    assert np.all(np.isnan(ds["tau"].values))
    assert np.all(np.isnan(ds["omega"].values))
    full = flexarm.run(_config()).ds
    np.testing.assert_array_equal(ds["x_actual"].values, full["x_actual"].values)
    assert np.all(np.isfinite(full["tau"].values))


def test_result_status_without_building_the_dataset():
    """Status, time and attributes come from the run; the dataset is built on first use."""
    r = flexarm.run(_config(), outputs=())
    assert r._ds is None
    assert r.status == "completed" and r.time.shape == (301,)
    assert r.attrs["scheme"] == "paper"
    assert r.ds is r.ds  # built once


def test_unknown_output_group_is_named():
    """An unknown output group is an InvalidConfig naming it and the valid ones."""
    with pytest.raises(InvalidConfig, match="centerlines.*valid: kinematics"):
        flexarm.run(_config(), outputs=("centerlines",))


def test_run_needs_a_config():
    """flexarm.run(config.arm) names what it got and what it needs."""
    cfg = _config()
    with pytest.raises(InvalidConfig, match="needs a Config.*got Arm"):
        flexarm.run(cfg.arm)


def test_unknown_scheme_is_named():
    """A scheme that is not registered is rejected with the valid names."""
    from flexarm.schemes import scheme

    with pytest.raises(InvalidConfig, match="valid: paper, rk4, adaptive"):
        scheme("euler")


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(2, 6),
    data=st.data(),
)
def test_singular_values_2xn_match_the_svd(n, data):
    """The closed-form singular values of a 2 x n matrix equal numpy's SVD, also near rank 1."""
    from flexarm._linalg import singular_values_2xn

    # lengths of a Jacobian [m/rad]: zero, or far above the squares' underflow (1e-154)
    entry = st.one_of(st.just(0.0), st.floats(1e-6, 5), st.floats(-5, -1e-6))
    row = st.lists(entry, min_size=n, max_size=n)
    J = np.array([data.draw(row), data.draw(row)])
    if data.draw(st.booleans()):  # nearly rank one: the second row almost along the first
        J[1] = data.draw(st.floats(-3, 3)) * J[0] + 1e-9 * J[1]
    ref = np.linalg.svd(J, compute_uv=False)
    got = singular_values_2xn(J)
    scale = max(float(ref[0]), 1e-300)
    assert abs(got[0] - ref[0]) <= 1e-12 * scale
    assert abs(got[1] - ref[1]) <= 3e-8 * scale  # sqrt(eps): l_min from the determinant
    assert got[0] >= got[1] >= 0.0


def test_config_text_of_a_config_built_in_code_is_stored_and_pickles():
    """A config built in code stores its TOML (made on first read of the attributes); the
    Result pickles before and after, and the text loads back to the same config."""
    import pickle

    cfg = _config(t_end=0.05)
    assert not cfg.text
    r = flexarm.run(cfg, outputs=())
    r2 = pickle.loads(pickle.dumps(r))
    text = r.attrs["config_toml"]
    assert isinstance(text, str) and "[arm]" in text
    assert r2.attrs["config_toml"] == text == r.ds.attrs["config_toml"]
    back = flexarm.loads(text)
    assert back.arm == cfg.arm and back.simulation == cfg.simulation
    np.testing.assert_array_equal(back.initial.q, cfg.initial.q)


def test_batch_progress_counts_every_run_once_in_order():
    """With two threads (the caller steps runs too) progress rises to 1 in n equal steps."""
    cfgs = [_config(t_end=0.05, q0=(70.0 + k, -150.0, 60.0)) for k in range(7)]
    seen: list[float] = []
    rs = run_batch(cfgs, outputs=(), threads=2, progress=seen.append)
    assert seen == [pytest.approx((k + 1) / 7) for k in range(7)]
    single = [flexarm.run(c, outputs=()) for c in cfgs]
    for b, s in zip(rs, single, strict=True):
        np.testing.assert_array_equal(b.ds["q"].values, s.ds["q"].values)


def test_a_result_stores_the_model_that_ran_not_the_file_it_came_from():
    """A config derived from a loaded file (a --set override, a swapped strategy,
    dataclasses.replace) keeps the file's text in Config.text; the result must store the
    model that ran.  Before, it stored the file: a run with a payload added by --set was
    replayed, validated and reported later without it.  An unchanged file is stored verbatim
    (its comments kept)."""
    import dataclasses
    from pathlib import Path

    from flexarm.config import loads
    from flexarm.exceptions import FlexarmWarning
    from flexarm.studies.common import strategy_config

    text = (Path(__file__).resolve().parents[1] / "examples" / "paper.toml").read_text()
    text = text.replace("t_end = 4.0 ", "t_end = 0.05 ", 1)
    cfg = flexarm.loads(text)
    assert cfg.simulation.t_end == 0.05
    changed = strategy_config(cfg, "pseudoinverse", ["arm.payload.mass=0.5"])
    replaced = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, dt=5e-4))
    stored = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FlexarmWarning)
        for name, c in (("file", cfg), ("changed", changed), ("replaced", replaced)):
            assert c.text == text  # the text a derived config keeps
            stored[name] = flexarm.run(c, outputs=()).attrs["config_toml"]
    assert stored["file"] == text
    assert loads(stored["changed"]) == changed and loads(stored["replaced"]) == replaced

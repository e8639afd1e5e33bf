"""Tests of flexarm.results: contract validation, netCDF/CSV files, atomic writing."""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from flexarm._io import atomic_path, atomic_write_text
from flexarm.exceptions import FlexarmError
from flexarm.results import (
    OPTIONAL_ATTRS,
    OPTIONAL_VARS,
    REQUIRED_ATTRS,
    VAR_DIMS,
    Result,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "results.md"

EXPECTED_COLUMNS = (
    ["t_s"]
    + [f"q{j}_rad" for j in (1, 2, 3)]
    + [f"qd{j}_rad_s" for j in (1, 2, 3)]
    + [f"qdd{j}_rad_s2" for j in (1, 2, 3)]
    + ["phi_link3_mode1_m", "phi_link3_mode2_m", "tip_defl_link3_m", "tip_axial_link3_m"]
    + ["x_nom_m", "y_nom_m", "x_act_m", "y_act_m", "x_des_m", "y_des_m"]
    + ["ee_defl_x_m", "ee_defl_y_m", "err_nom_m", "err_act_m"]
    + [f"tau{j}_Nm" for j in (1, 2, 3)]
    + ["manipulability_m2", "sigma_min_m_rad", "sigma_max_m_rad", "coupling_kg05_m"]
    + ["rank_A", "norm_A_kg05_m", "rank_Q", "norm_Q_s", "residual_kg05_m_s2"]
    + ["eps1_norm_rad_s2"]
)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_netcdf_round_trip_preserves_variables_coords_and_attrs(synthetic_result, tmp_path):
    """save + load reproduces every data variable, coordinate (incl. str `flex`) and attribute."""
    paths = synthetic_result.save(tmp_path, "case2")
    back = Result.load(paths["nc"])
    a, b = synthetic_result.ds, back.ds
    assert set(a.data_vars) == set(b.data_vars) == set(VAR_DIMS) | set(OPTIONAL_VARS)
    for name in a.data_vars:
        assert a[name].dims == b[name].dims, name
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
        assert a[name].attrs["units"] == b[name].attrs["units"], name
        assert a[name].attrs["long_name"] == b[name].attrs["long_name"], name
    assert set(a.coords) == set(b.coords)
    for name in a.coords:
        assert list(a[name].values) == list(b[name].values), name
    assert [str(f) for f in b["flex"].values] == ["link3.mode1", "link3.mode2"]
    assert set(a.attrs) == set(b.attrs)
    for key, value in a.attrs.items():
        assert _same(value, b.attrs[key]), (key, value, b.attrs[key])
    assert b.attrs["joint_points"] == [0, 4, 8, 12]
    assert math.isnan(b.attrs["stop_time"])
    assert json.loads(b.attrs["strategy_params"]) == {"k_v": 5.0, "xi_c": 0.7}


def test_netcdf3_unsupported_attrs_are_converted(make_synthetic, tmp_path):
    """Bool, dict and None attributes are stored as int / JSON str / "" instead of failing."""
    ds = make_synthetic(eps2_ineffective=True, strategy_params={"k_v": 2.0}, note=None)
    ds.attrs["flag"] = np.bool_(True)
    r = Result(ds)
    back = Result.load(r.to_netcdf(tmp_path / "x.nc"))
    assert back.ds.attrs["eps2_ineffective"] == 1
    assert back.ds.attrs["flag"] == 1
    assert json.loads(back.ds.attrs["strategy_params"]) == {"k_v": 2.0}
    assert back.ds.attrs["note"] == ""


def test_csv_has_documented_columns_and_one_row_per_step(synthetic_result, tmp_path):
    """The CSV has exactly the documented columns, in order, and T rows with the data values."""
    paths = synthetic_result.save(tmp_path, "case2")
    df = pd.read_csv(paths["csv"])
    assert list(df.columns) == EXPECTED_COLUMNS
    assert len(df) == synthetic_result.ds.sizes["time"] == 301
    np.testing.assert_allclose(df["qd2_rad_s"], synthetic_result.ds["qd"].sel(joint=2).values)
    np.testing.assert_allclose(df["y_act_m"], synthetic_result.ds["x_actual"].sel(xy="y").values)
    np.testing.assert_allclose(df["t_s"], synthetic_result.time)


def test_every_csv_column_is_listed_in_docs(synthetic_result):
    """docs/results.md lists every CSV column (indexed ones by their <j>, <flex>, <n>, <xy>)."""
    text = DOCS.read_text(encoding="utf-8")
    for col in synthetic_result.to_dataframe().columns:
        token = re.sub(r"^(qdd|qd|q|tau)\d+_", r"\1<j>_", col)
        token = re.sub(r"^phi_.*_m$", "phi_<flex>_m", token)
        token = re.sub(r"^tip_(defl|axial)_link\d+_m$", r"tip_\1_link<n>_m", token)
        token = re.sub(r"^[xy]_(nom|act|des)_m$", r"<xy>_\1_m", token)
        token = re.sub(r"^ee_defl_[xy]_m$", "ee_defl_<xy>_m", token)
        assert f"`{token}`" in text, col


def test_docs_list_every_variable_and_attribute():
    """docs/results.md names every required data variable and every attribute."""
    text = DOCS.read_text(encoding="utf-8")
    for name in list(VAR_DIMS) + list(REQUIRED_ATTRS) + list(OPTIONAL_ATTRS):
        assert f"`{name}`" in text, name


def test_failed_netcdf_write_leaves_no_partial_file(synthetic_result, tmp_path, monkeypatch):
    """A writer raising midway leaves neither the .nc/.csv nor a temporary file behind."""

    def broken(self, path, *args, **kwargs):
        Path(path).write_bytes(b"CDF\x01 half")
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(OSError, match="disk full"):
        synthetic_result.save(tmp_path, "case2")
    assert list(tmp_path.iterdir()) == []


def test_failed_csv_write_keeps_old_files(synthetic_result, make_synthetic, tmp_path, monkeypatch):
    """A failure while writing the CSV leaves the previous .nc and .csv byte-identical."""
    paths = synthetic_result.save(tmp_path, "case2")
    old = {k: p.read_bytes() for k, p in paths.items()}

    def broken(self, path, *args, **kwargs):
        Path(path).write_text("t_s,q1_rad\n0.0,")
        raise RuntimeError("interrupted")

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken)
    other = Result(make_synthetic(scheme="euler"))
    with pytest.raises(RuntimeError, match="interrupted"):
        other.save(tmp_path, "case2")
    assert {k: p.read_bytes() for k, p in paths.items()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case2.csv", "case2.nc"]


def test_atomic_path_cleans_up_and_keeps_destination_on_error(tmp_path):
    """atomic_path removes its temp file and leaves an existing destination untouched on error."""
    dest = tmp_path / "fig.png"
    dest.write_bytes(b"old")
    with pytest.raises(ValueError), atomic_path(dest) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png"
        tmp.write_bytes(b"new but incomplete")
        raise ValueError("boom")
    assert dest.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["fig.png"]


def test_atomic_write_text_replaces_with_normal_permissions(tmp_path):
    """atomic_write_text writes the full text with umask-default permissions (not 0600)."""
    dest = atomic_write_text(tmp_path / "a.md", "hello\n")
    assert dest.read_text() == "hello\n"
    mask = os.umask(0o022)
    os.umask(mask)
    assert (dest.stat().st_mode & 0o777) == (0o666 & ~mask)


@pytest.mark.parametrize("missing", ["tau", "coupling", "arm_deformed"])
def test_missing_variable_raises_naming_it(make_synthetic, missing):
    """A dataset without a required data variable raises FlexarmError naming that variable."""
    ds = make_synthetic().drop_vars(missing)
    with pytest.raises(FlexarmError, match=rf"'{missing}'"):
        Result(ds)


def test_missing_attrs_and_coords_are_all_named(make_synthetic):
    """Missing attributes and coordinates are all named in one error."""
    ds = make_synthetic()
    del ds.attrs["motion_end"], ds.attrs["status"]
    ds = ds.drop_vars("flink")
    with pytest.raises(FlexarmError) as err:
        Result(ds)
    msg = str(err.value)
    assert "'motion_end'" in msg and "'status'" in msg and "'flink'" in msg


def test_wrong_dims_and_bad_status_raise(make_synthetic):
    """Transposed variables and an unknown status are rejected."""
    ds = make_synthetic()
    ds["q"] = ds["q"].transpose("joint", "time")
    with pytest.raises(FlexarmError, match="'q' has dims"):
        Result(ds)
    with pytest.raises(FlexarmError, match="status"):
        Result(make_synthetic(status="crashed"))


def test_result_does_not_modify_callers_dataset(make_synthetic):
    """Wrapping normalises attrs on a copy: the caller's dataset keeps its attributes."""
    ds = make_synthetic(eps2_ineffective=True)
    del ds.attrs["arm_name"]
    r = Result(ds)
    assert ds.attrs["eps2_ineffective"] is True and "arm_name" not in ds.attrs
    assert r.ds.attrs["eps2_ineffective"] == 1 and r.ds.attrs["arm_name"] == ""


def test_properties(synthetic_result, diverged_result):
    """time/status/name/diverged reflect the dataset."""
    assert synthetic_result.time.shape == (301,)
    assert synthetic_result.status == "completed" and not synthetic_result.diverged
    assert synthetic_result.name == "Case 2: vibration only"
    assert diverged_result.diverged and diverged_result.time[-1] == pytest.approx(1.99)


def test_load_missing_or_garbage_file_raises(tmp_path):
    """Loading a missing or non-netCDF file raises FlexarmError."""
    with pytest.raises(FlexarmError, match="not found"):
        Result.load(tmp_path / "nope.nc")
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    with pytest.raises(FlexarmError, match="cannot read") as err:
        Result.load(bad)
    assert "netcdf4" not in str(err.value)  # no advice to install what would not help
    h5 = tmp_path / "h5.nc"
    h5.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(64))
    with pytest.raises(FlexarmError, match="a netCDF4 / HDF5 file"):
        Result.load(h5)


def test_docs_tables_are_generated_from_the_schema():
    """docs/results.md holds the variable and CSV tables exactly as schema_markdown() writes."""
    from pathlib import Path

    from flexarm.results import schema_markdown

    text = (Path(__file__).parents[1] / "docs" / "results.md").read_text()
    var_tab, csv_tab = schema_markdown().split("\n\n")
    assert var_tab.strip() in text
    assert csv_tab.strip() in text


def test_a_rigid_arm_result_saves_loads_and_plots(tmp_path):
    """A rigid arm has empty flex and mode dimensions: its file still reads back, and plots.

    netCDF3 reads a length-0 dimension as the unlimited one (two of them broke the reader).
    """
    import flexarm
    from flexarm.config import from_dict, to_dict
    from flexarm.plotting import plot_ee_vibration, plot_tip_deflection

    d = to_dict(flexarm.load(Path(__file__).parents[1] / "examples" / "paper.toml"))
    for link in d["arm"]["links"]:
        link["flexible"] = False
        for key in ("modes", "damping_ratio", "mode_shape"):
            link.pop(key, None)
    d["simulation"]["t_end"] = 0.1
    d["strategy"] = {"name": "pseudoinverse"}
    r = flexarm.run(from_dict(d))
    assert r.ds.sizes["flex"] == 0 and r.ds.sizes["mode"] == 0
    back = Result.load(r.save(tmp_path, "rigid")["nc"])
    assert dict(back.ds.sizes) == dict(r.ds.sizes)
    for name in r.ds.data_vars:
        np.testing.assert_array_equal(back.ds[name].values, r.ds[name].values)
    plot_ee_vibration(back)
    plot_tip_deflection(back)

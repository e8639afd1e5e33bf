"""Tests of flexarm.metrics against the analytic signals of the synthetic dataset."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from flexarm.metrics import compare, save_summary, summarize, summary_to_json
from flexarm.results import Result


def _vib(spec, t):
    return spec["A"] * np.exp(-t) * np.sin(spec["w_vib"] * t)


def _analytic_rms_vib(spec, T):
    """sqrt((1/T) int_0^T A^2 e^{-2t} sin^2(w t) dt), closed form."""
    A, w = spec["A"], spec["w_vib"]

    def F(t):  # antiderivative of e^{-2t} cos(2 w t)
        num = -2 * np.cos(2 * w * t) + 2 * w * np.sin(2 * w * t)
        return np.exp(-2 * t) * num / (4 + 4 * w**2)

    integral = 0.5 * (1 - math.exp(-2 * T)) / 2 - 0.5 * (F(T) - F(0.0))
    return A * math.sqrt(integral / T)


def test_max_vibration_equals_analytic_peak(synthetic_result, synthetic_spec):
    """max |deflection_ee| and max tip deflection equal the peak of A e^-t sin(wt)."""
    w = synthetic_spec["w_vib"]
    t_star = math.atan(w) / w  # d/dt [e^-t sin wt] = 0
    exact = synthetic_spec["A"] * math.exp(-t_star) * math.sin(w * t_star)
    vib = summarize(synthetic_result)["vibration"]
    assert vib["max_ee_deflection_m"] == pytest.approx(exact, rel=2e-3)
    assert vib["links"]["link3"]["max_tip_deflection_m"] == pytest.approx(exact, rel=2e-3)
    assert vib["max_tip_deflection_m"] == vib["links"]["link3"]["max_tip_deflection_m"]


def test_rms_vibration_equals_analytic(synthetic_result, synthetic_spec):
    """Time-weighted RMS of the vibration equals the closed-form integral over [0, 3] s."""
    exact = _analytic_rms_vib(synthetic_spec, 3.0)
    vib = summarize(synthetic_result)["vibration"]
    assert vib["rms_ee_deflection_m"] == pytest.approx(exact, rel=2e-3)
    assert vib["rms_tip_deflection_m"] == pytest.approx(exact, rel=2e-3)


def test_residual_vibration_is_max_after_motion_end(synthetic_result, synthetic_spec):
    """Residual vibration = max |deflection| over t > motion_end (strict), vs a dense grid."""
    t = np.linspace(synthetic_spec["motion_end"], 3.0, 200001)[1:]
    exact = float(np.abs(_vib(synthetic_spec, t)).max())
    vib = summarize(synthetic_result)["vibration"]
    assert vib["residual_vibration_m"] == pytest.approx(exact, rel=5e-3)
    assert vib["residual_tip_deflection_m"] == pytest.approx(exact, rel=5e-3)
    assert vib["n_samples_after_motion_end"] == 55  # 2.46 ... 3.00: t = 245 * 0.01 is excluded
    assert vib["residual_vibration_m"] < 0.2 * vib["max_ee_deflection_m"]


def test_tracking_errors_equal_analytic(synthetic_result, synthetic_spec):
    """Nominal error e(t) = E t / T has max E and RMS E / sqrt(3); actual error from data."""
    trk = summarize(synthetic_result)["tracking"]
    E = synthetic_spec["E"]
    assert trk["max_err_nominal_m"] == pytest.approx(E, rel=1e-9)
    assert trk["rms_err_nominal_m"] == pytest.approx(E / math.sqrt(3), rel=1e-3)
    err_act = synthetic_result.ds["err_actual"].values
    assert trk["max_err_actual_m"] == pytest.approx(float(err_act.max()))


def test_peak_joint_speed_and_time_are_found(synthetic_result):
    """The joint-2 spike of 812.3 deg/s at t = 2.41 s is the overall peak."""
    mob = summarize(synthetic_result)["mobility"]
    assert mob["peak_joint"] == 2
    assert mob["peak_qd_deg_s"] == pytest.approx(812.3, rel=1e-9)
    assert mob["peak_qd_rad_s"] == pytest.approx(math.radians(812.3), rel=1e-9)
    assert mob["peak_qd_time_s"] == pytest.approx(2.41, abs=1e-9)
    assert mob["joints"]["joint1"]["peak_qd_rad_s"] == pytest.approx(0.15)
    assert mob["joints"]["joint1"]["peak_qd_time_s"] == pytest.approx(0.0)


def test_manipulability_minimum_matches_data(synthetic_result):
    """min manipulability / sigma_min and the time of the latter match argmin of the data."""
    ds = synthetic_result.ds
    mob = summarize(synthetic_result)["mobility"]
    assert mob["min_manipulability_m2"] == pytest.approx(float(ds["manipulability"].min()))
    i = int(np.argmin(ds["sigma_min"].values))
    assert mob["min_sigma_min"] == pytest.approx(float(ds["sigma_min"][i]))
    assert mob["time_of_min_sigma_min_s"] == pytest.approx(float(ds["time"][i]))


def test_effort_equals_analytic(synthetic_result, synthetic_spec):
    """Whole-period sinusoidal torques: peak = amplitude, RMS = amplitude / sqrt(2)."""
    eff = summarize(synthetic_result)["effort"]
    for j, amp in zip((1, 2), synthetic_spec["tau_amp"][:2], strict=True):
        assert eff["joints"][f"joint{j}"]["peak_tau_Nm"] == pytest.approx(amp, rel=1e-9)
        assert eff["joints"][f"joint{j}"]["rms_tau_Nm"] == pytest.approx(amp / 2**0.5, rel=1e-6)
    assert eff["peak_tau_Nm"] == pytest.approx(10.0) and eff["peak_tau_joint"] == 1


def test_nan_diagnostics_are_ignored(synthetic_result, synthetic_spec):
    """NaN at the first step does not poison min coupling / max ranks; at-peak values are found."""
    run = summarize(synthetic_result)["run"]
    tc = synthetic_spec["spike_time"]
    assert run["min_coupling"] == pytest.approx((1 + 0.2 * math.sin(tc)) * 0.01, rel=1e-9)
    assert run["max_rank_A"] == 1 and run["max_rank_Q"] == 2
    assert run["at_peak_qd"]["coupling"] == pytest.approx(run["min_coupling"])
    assert run["at_peak_qd"]["coupling_over_median"] < 0.02
    assert run["at_peak_qd"]["sigma_min_over_median"] > 0.9
    assert run["eps2_ineffective"] is True


def test_all_nan_diagnostics_give_nan_without_warnings(make_synthetic):
    """A strategy that computes no diagnostics yields NaN / None, and no RuntimeWarning."""
    ds = make_synthetic()
    for v in ("coupling", "rank_A", "rank_Q", "norm_A", "norm_Q", "residual", "eps1_norm"):
        ds[v] = ds[v] * np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = summarize(Result(ds))["run"]
    assert math.isnan(run["min_coupling"]) and run["max_rank_Q"] is None
    assert math.isnan(run["at_peak_qd"]["coupling_over_median"])


def test_diverged_run_summary(diverged_result):
    """A diverged run reports status, stop time and reason; residual is NaN (no samples)."""
    s = summarize(diverged_result)
    assert s["run"]["status"] == "diverged"
    assert s["run"]["stop_time_s"] == pytest.approx(2.0)
    assert "exceeded" in s["run"]["stop_reason"]
    assert math.isnan(s["vibration"]["residual_vibration_m"])
    assert s["vibration"]["n_samples_after_motion_end"] == 0


def test_summary_json_is_strict(diverged_result, tmp_path):
    """save_summary writes valid JSON without NaN/Infinity tokens; NaN becomes null."""
    path = save_summary(summarize(diverged_result), tmp_path / "sub" / "summary.json")
    text = path.read_text()
    data = json.loads(text)
    assert "NaN" not in text and "Infinity" not in text
    assert data["vibration"]["residual_vibration_m"] is None
    assert data["run"]["status"] == "diverged"
    json.loads(summary_to_json({"a": float("inf"), "b": np.float32(1.5)}))


def test_summary_values_are_plain_python(synthetic_result):
    """Every leaf of the summary is a plain Python type (no numpy scalars)."""

    def leaves(obj):
        if isinstance(obj, dict):
            for v in obj.values():
                yield from leaves(v)
        elif isinstance(obj, list):
            for v in obj:
                yield from leaves(v)
        else:
            yield obj

    for leaf in leaves(summarize(synthetic_result)):
        assert leaf is None or type(leaf) in (float, int, str, bool), type(leaf)


def test_compare_one_row_per_case(synthetic_result, diverged_result):
    """compare() gives one row per case with the headline numbers."""
    sums = {"Case 2": summarize(synthetic_result), "Case 3": summarize(diverged_result)}
    df = compare(sums)
    assert list(df.index) == ["Case 2", "Case 3"]
    assert df.loc["Case 2", "peak_qd_deg_s"] == pytest.approx(812.3)
    assert df.loc["Case 3", "status"] == "diverged"
    assert math.isnan(df.loc["Case 3", "residual_vibration_m"])


def test_residual_window_is_robust_to_rounding_of_k_dt(make_synthetic):
    """A sample at motion_end whose k*dt rounds above it is still excluded from the residual."""
    k = next(k for k in range(250, 300) if k * 0.01 > float(f"{k / 100}"))
    motion_end = float(f"{k / 100}")
    r = Result(make_synthetic(motion_end=motion_end))
    assert r.time[k] > motion_end  # the trap: without a tolerance this sample would count
    assert summarize(r)["vibration"]["n_samples_after_motion_end"] == 300 - k


def test_a_summary_names_each_flexible_link_as_the_model_file_does():
    import flexarm
    from flexarm.config import from_dict, to_dict

    d = to_dict(flexarm.load(Path(__file__).resolve().parents[1] / "examples" / "paper.toml"))
    d["arm"]["links"][2]["name"] = "forearm"
    d["simulation"]["t_end"] = 0.05
    d["strategy"] = {"name": "pseudoinverse"}
    s = flexarm.summarize(flexarm.run(from_dict(d)))
    assert s["vibration"]["links"]["link3"]["name"] == "forearm"

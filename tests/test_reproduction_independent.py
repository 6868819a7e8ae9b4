"""Identified parameters and validation figures pinned by an independent recomputation from the published tables.

Everything expected here is computed in this file from ``data/*.csv`` and ``data/machine_spec.toml``
with numpy, scipy and the standard library (no collector_model code), tight enough that a 1 %
error in any identified parameter fails; the article's own R2 and MAPE stay a separate, looser check
in ``test_reproduction.py``. Also pinned: the HST factor being an input of its reconstruction, held-out
cross-validation, the Monte Carlo spread against the analytic one, and the README's droop and ASABE figures.
"""

import csv
import json
import math
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import PchipInterpolator

from collector_model.cli.main import main
from collector_model.identify.calibration import calibrate, with_overrides
from collector_model.identify.crossval import cross_validate_by_field, training_datasets
from collector_model.identify.reconstruction import reconstruct_hst_reference
from collector_model.identify.uncertainty import SensorAccuracy, monte_carlo_calibration
from collector_model.identify.validation import validate
from collector_model.inputs.spec import DATA_DIR
from collector_model.model import governor
from collector_model.studies.comparison import asabe_baseline
from collector_model.workbench.validation_workbench import cross_validation_study

TIGHT = 1e-9  # a 1 % parameter error moves every compared number by 1e-3 or more


def read_csv(name):
    with open(DATA_DIR / name, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) if k not in ("field", "operating_mode") else [r[k] for r in rows]
            for k in rows[0]}


@pytest.fixture(scope="module")
def tables():
    with open(DATA_DIR / "machine_spec.toml", "rb") as fh:
        spec = tomllib.load(fh)
    return read_csv("field_tests.csv"), read_csv("hydraulic_tests.csv"), read_csv(
        "hst_reference_efficiency_reconstructed.csv"), spec


@pytest.fixture(scope="module")
def expected(tables):
    """Every parameter recomputed by hand from the tables, and the model's outputs from them."""
    f, h, ref, spec = tables
    n = f["engine_speed_rpm"] / 1000
    p_e = f["engine_power_kw"]
    # Willans line: fuel = a0 + a1 n + P (b0 + b1 n + b2 n^2), least squares by QR written out here
    design = np.column_stack([np.ones_like(n), n, p_e, p_e * n, p_e * n * n])
    q, r = np.linalg.qr(design)
    willans = np.linalg.solve(r, q.T @ f["fuel_rate_kg_per_h"])
    eta_h = float(np.mean(h["hydraulic_power_kw"] / h["engine_power_kw"]))
    engine_teeth, pump_teeth = spec["hydraulic_working_system"]["engine_to_pump_pulley"]
    q_th = spec["hydraulic_working_system"]["pump_displacement_cc_per_rev"] * f["engine_speed_rpm"] * pump_teeth / (
        engine_teeth * 1000)
    eta_v = float(np.sum(q_th * f["pump_flow_l_per_min"]) / np.sum(q_th**2))
    hst = spec["hst"]
    x = f["travel_speed_m_per_s"] / (hst["max_travel_speed_low_range_mps"] * f["engine_speed_rpm"]
                                     / hst["reference_engine_speed_rpm"])
    eta_field = f["driving_power_kw"] / (p_e - f["hydraulic_power_kw"] / eta_h)
    curve = PchipInterpolator(ref["displacement_ratio"], ref["efficiency"])(x)
    factor = float(np.sum(curve * eta_field) / np.sum(curve**2))
    pressure, torque = float(np.mean(f["pump_pressure_bar"])), float(np.mean(f["sprocket_torque_nm"]))
    # forward model at each condition (article Eqs. 1-5, Table 1)
    sim_p_h = pressure * eta_v * q_th / 600
    pitch_m = spec["driving_unit"]["sprocket_pitch_diameter_mm"] / 1000
    sim_p_d = 2 * math.pi * torque * (60 * f["travel_speed_m_per_s"] / (math.pi * pitch_m)) / 60000
    sim_p_e = sim_p_h / eta_h + sim_p_d / (factor * curve)
    a0, a1, b0, b1, b2 = willans
    sim_fuel = a0 + a1 * n + (b0 + b1 * n + b2 * n * n) * sim_p_e
    return {"willans": willans, "eta_h": eta_h, "eta_v": eta_v, "factor": factor, "pressure": pressure,
            "torque": torque, "hydraulic_power_kw": sim_p_h, "driving_power_kw": sim_p_d, "engine_power_kw": sim_p_e,
            "fuel_rate_kg_per_h": sim_fuel, "displacement_ratio": x, "field_efficiency": eta_field}


def test_identified_parameters_equal_the_independent_recomputation(report, expected):
    cal = report.calibration
    w = cal.willans
    got = [w.no_load.intercept_kg_per_h, w.no_load.slope_kg_per_h_per_krpm, *w.slope_coeffs_kg_per_kwh]
    assert_allclose(got, expected["willans"], rtol=TIGHT)
    assert cal.hydraulic_efficiency == pytest.approx(expected["eta_h"], rel=TIGHT)
    assert cal.pump_volumetric_efficiency == pytest.approx(expected["eta_v"], rel=TIGHT)
    assert cal.hst.correction_factor == pytest.approx(expected["factor"], rel=TIGHT)
    assert cal.pump_pressure_bar == pytest.approx(expected["pressure"], rel=TIGHT)
    assert cal.sprocket_torque_nm == pytest.approx(expected["torque"], rel=TIGHT)
    assert_allclose(report.hst_points["displacement_ratio"], expected["displacement_ratio"], rtol=TIGHT)
    assert_allclose(report.hst_points["field_efficiency"], expected["field_efficiency"], rtol=TIGHT)


def test_simulated_field_conditions_equal_the_independent_forward_model(report, ds, expected):
    pairs = validate(report.calibration, ds.field).pairs
    for col in ("hydraulic_power_kw", "driving_power_kw", "engine_power_kw", "fuel_rate_kg_per_h"):
        assert_allclose(pairs[f"simulated_{col}"], expected[col], rtol=TIGHT, err_msg=col)


@pytest.mark.parametrize("name", ["pump_volumetric_efficiency", "hydraulic_efficiency", "hst_correction_factor",
                                  "sprocket_torque_nm", "pump_pressure_bar"])
def test_a_one_percent_parameter_error_is_far_outside_the_tolerance(report, ds, expected, name):
    value = report.calibration.hst.correction_factor if name == "hst_correction_factor" else getattr(
        report.calibration, name)
    wrong = validate(with_overrides(report.calibration, **{name: min(1.0, 1.01 * value)}), ds.field).pairs
    gap = np.max(np.abs(wrong["simulated_engine_power_kw"] / expected["engine_power_kw"] - 1))
    assert gap > 1e3 * TIGHT, name


def test_calibration_reads_the_reconstructions_factor_back(ds, report, expected):
    # the factor is an input of the reconstruction: divide the cubic by 0.80 instead and calibration returns 0.80,
    # with validation metrics the same to within the table's rounding
    curve = reconstruct_hst_reference(expected["displacement_ratio"], expected["field_efficiency"], 0.80)
    other = calibrate(ds.with_table("hst_reference", curve, "reconstructed with 0.80")).calibration
    assert other.hst.correction_factor == pytest.approx(0.80, abs=1e-4)
    a, b = validate(report.calibration, ds.field).metrics, validate(other, ds.field).metrics
    for key in a:
        assert b[key]["mape_pct"] == pytest.approx(a[key]["mape_pct"], abs=2e-3), key


def test_reconstruction_from_every_field_is_the_shipped_file(tables, expected):
    _f, _h, ref, spec = tables
    curve = reconstruct_hst_reference(expected["displacement_ratio"], expected["field_efficiency"],
                                      spec["hst"]["efficiency_correction_factor"])
    assert_allclose(curve["displacement_ratio"], ref["displacement_ratio"], rtol=0, atol=0)
    assert_allclose(curve["efficiency"], ref["efficiency"], rtol=0, atol=0)


def test_cross_validation_folds_rebuild_the_curve_without_the_held_out_field(ds, expected, tables):
    f = ds.field
    train = f[f["field"] != "B"].reset_index(drop=True)
    fold = training_datasets(ds, train, "without B")
    keep = ~np.array([name == "B" for name in tables[0]["field"]])
    by_hand = reconstruct_hst_reference(expected["displacement_ratio"][keep], expected["field_efficiency"][keep],
                                        tables[3]["hst"]["efficiency_correction_factor"])
    assert_allclose(fold.hst_reference["efficiency"], by_hand["efficiency"], rtol=0, atol=0)
    assert not np.allclose(fold.hst_reference["efficiency"], tables[2]["efficiency"], rtol=0, atol=1e-4)
    assert training_datasets(ds, train, "without B", hst_reference="keep").hst_reference is ds.hst_reference
    # the held-out engine and fuel predictions move with the rebuilt curve (they are held out now)
    _, rebuilt, _ = cross_validate_by_field(ds)
    _, kept, _ = cross_validate_by_field(ds, hst_reference="keep")
    assert rebuilt["fuel_rate"]["mape_pct"] != kept["fuel_rate"]["mape_pct"]
    assert rebuilt["driving_power"]["mape_pct"] == kept["driving_power"]["mape_pct"]  # P_d has no HST efficiency


@pytest.mark.parametrize("sensor, parameter", [("pressure_pct", "pump_pressure_bar"), ("torque_pct", "sprocket_torque_nm"),
                                               ("hydraulic_flow_pct", "pump_volumetric_efficiency")])
def test_monte_carlo_spread_is_the_analytic_one_of_a_uniform_error(ds, report, tables, sensor, parameter):
    # one sensor, no resampling: the parameter is a weighted sum of readings x (1 + u_i), u_i uniform on +-a,
    # whose standard deviation is a / sqrt(3) x sqrt(sum w_i^2 x_i^2)
    a = 0.02
    f = tables[0]
    sensors = SensorAccuracy(**{**dict.fromkeys(("fuel_pct", "hydraulic_flow_pct", "pressure_pct", "torque_pct"), 0.0),
                                sensor: 100 * a})
    draws = monte_carlo_calibration(ds, report.calibration, 20_000, seed=1, sensors=sensors, bootstrap=False)
    if parameter == "pump_volumetric_efficiency":
        hyd = tables[3]["hydraulic_working_system"]
        engine_teeth, pump_teeth = hyd["engine_to_pump_pulley"]
        q_th = hyd["pump_displacement_cc_per_rev"] * f["engine_speed_rpm"] * pump_teeth / (engine_teeth * 1000)
        weighted = q_th * f["pump_flow_l_per_min"] / np.sum(q_th**2)
    else:
        weighted = f[parameter] / f[parameter].size
    analytic = a / math.sqrt(3) * math.sqrt(np.sum(weighted**2))
    spread = draws.parameters[parameter].std()
    assert spread == pytest.approx(analytic, rel=0.03)
    # and the errors are bounded by the half-width, as a uniform error is
    assert np.max(np.abs(draws.parameters[parameter] / getattr(report.calibration, parameter) - 1)) <= a


@pytest.mark.parametrize("sensor", ["pressure_pct", "hydraulic_flow_pct"])
def test_monte_carlo_hydraulic_power_carries_both_hydraulic_sensors(ds, report, tables, sensor):
    # eta_h = mean(P_h / P_e) over the hydraulic tests, and P_h = p Q / 600 moves with the pressure sensor and
    # with the flowmeter alike: one of them alone gives the analytic spread of a uniform error on P_h
    a = 0.02
    h = tables[1]
    sensors = SensorAccuracy(**{**dict.fromkeys(("fuel_pct", "hydraulic_flow_pct", "pressure_pct", "torque_pct"), 0.0),
                                sensor: 100 * a})
    draws = monte_carlo_calibration(ds, report.calibration, 20_000, seed=2, sensors=sensors, bootstrap=False)
    weighted = h["hydraulic_power_kw"] / h["engine_power_kw"] / h["hydraulic_power_kw"].size
    analytic = a / math.sqrt(3) * math.sqrt(np.sum(weighted**2))
    assert draws.parameters["hydraulic_efficiency"].std() == pytest.approx(analytic, rel=0.03)


def test_monte_carlo_bootstrap_draws_every_condition(ds, report):
    # No sensor error: each draw's sprocket torque is the mean of a resample of the field conditions. With every
    # condition at one torque but the last, a draw exceeds that torque exactly when it contains the last
    # condition; a resample of n from n misses a given condition with probability (1 - 1/n)^n.
    f = ds.field.copy()
    base = float(f["sprocket_torque_nm"].mean())
    f["sprocket_torque_nm"] = base
    f.loc[f.index[-1], "sprocket_torque_nm"] = 1.2 * base
    outlier = ds.with_table("field", f, "field with an outlier last")
    cal = calibrate(outlier).calibration
    quiet = SensorAccuracy(**dict.fromkeys(("fuel_pct", "hydraulic_flow_pct", "pressure_pct", "torque_pct"), 0.0))
    draws = monte_carlo_calibration(outlier, cal, 4000, seed=3, sensors=quiet, bootstrap=True)
    contains = draws.parameters["sprocket_torque_nm"] > base * (1 + 1e-9)
    n = len(f)
    assert contains.mean() == pytest.approx(1 - (1 - 1 / n) ** n, abs=0.03)
    assert cal.sprocket_torque_nm == pytest.approx(base * (1 + 0.2 / n), rel=1e-12)


def test_readme_governor_droop_figures(tables):
    _f, h, _ref, _spec = tables
    s, n, p = h["initial_engine_speed_rpm"], h["engine_speed_rpm"], h["engine_power_kw"]
    # N_set - N = P (k0 + k1 N_set / 1000): least squares by the normal equations written out here
    x = np.column_stack([p, p * s / 1000])
    k0, k1 = np.linalg.solve(x.T @ x, x.T @ (s - n))
    rms = math.sqrt(np.mean((s - n - x @ [k0, k1]) ** 2))
    droop = governor.fit_governor_droop(s, n, p)
    drop = s - n
    assert droop.r2 == pytest.approx(1 - np.sum((drop - x @ [k0, k1]) ** 2) / np.sum((drop - drop.mean()) ** 2))
    assert (droop.k0_rpm_per_kw, droop.k1_rpm_per_kw_per_krpm, droop.rmse) == pytest.approx((k0, k1, rms), rel=1e-9)
    # README: k = 22 rpm/kW at 2000 rpm, 0.2 rpm/kW at 2600 rpm, rms 20 rpm
    assert round(k0 + 2.0 * k1) == 22 and round(k0 + 2.6 * k1, 1) == 0.2 and round(rms) == 20
    assert governor.droop_slope(2000.0, droop) == pytest.approx(k0 + 2.0 * k1, rel=1e-9)


def test_readme_asabe_figures(ds, report, expected, tables):
    f, _h, _ref, spec = tables
    rated_p, rated_n = spec["engine"]["rated_power_kw"], spec["engine"]["rated_speed_rpm"]
    x = expected["engine_power_kw"] / rated_p
    litres = (0.22 * x + 0.096) * rated_p * (1 - (f["engine_speed_rpm"] / rated_n - 1) * (0.45 * x - 0.877))
    asabe = 0.835 * litres  # kg/h at the scenario's default diesel density
    measured = f["fuel_rate_kg_per_h"]
    bias, mape = np.mean(asabe - measured), 100 * np.mean(np.abs(asabe - measured) / measured)
    calibrated_mape = 100 * np.mean(np.abs(expected["fuel_rate_kg_per_h"] - measured) / measured)
    _table, metrics = asabe_baseline(report.calibration, ds.field, rated_p, rated_n)
    assert metrics["asabe"]["bias"] == pytest.approx(bias, rel=TIGHT)
    assert metrics["asabe"]["mape_pct"] == pytest.approx(mape, rel=TIGHT)
    assert metrics["calibrated"]["mape_pct"] == pytest.approx(calibrated_mape, rel=TIGHT)
    # README: under-predicts fuel by 0.69 kg/h (MAPE 17 % against 1.4 % for the calibration)
    assert round(bias, 2) == -0.69 and round(mape) == 17 and round(calibrated_mape, 1) == 1.4


def test_cross_validation_reports_in_sample_beside_held_out(capsys, ds, cal):
    assert main(["validate", "--json", "--cross-validate", "field"]) == 0
    doc = json.loads(capsys.readouterr().out)["cross_validation"]
    in_sample = validate(cal, ds.field).metrics
    assert doc["hst_reference_rebuilt_per_fold"] is True
    for key, metrics in in_sample.items():
        assert doc["in_sample"][key]["mape_pct"] == metrics["mape_pct"]
        # held out is worse than in-sample for every quantity on the study's data
        assert doc["pooled"][key]["mape_pct"] > metrics["mape_pct"], key
    per_field, pooled, _pairs = cross_validation_study(ds)
    assert list(pooled["in_sample_mape_pct"]) == [in_sample[k]["mape_pct"] for k in in_sample]

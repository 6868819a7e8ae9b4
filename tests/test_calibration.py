"""Tests of collector_model.identify.calibration: identification round trips, routes, overrides, JSON persistence."""

import json
import math
from dataclasses import fields, replace

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from collector_model.errors import ImplausibleCalibrationError, InputError
from collector_model.identify import calibration
from collector_model.identify.calibration import Calibration, calibrate, with_overrides
from collector_model.inputs import datasets
from collector_model.model import driving, engine
from collector_model.model.simulation import QUANTITIES, simulate

# parameters of a synthetic machine the calibration must recover
ETA_H, ETA_V, HST_FACTOR = 0.70, 0.96, 0.88
A0, A1, B_COEFFS = 0.45, 0.50, (0.44, -0.18, 0.044)


def synthetic_datasets(base, with_engine_power=True):
    """Field, hydraulic, no-load and full-load tables generated exactly from known parameters."""
    rng = np.random.default_rng(7)
    m = 30
    n = rng.choice([1800.0, 2200.0, 2600.0], m) + rng.uniform(-60, 60, m)
    v = rng.uniform(0.08, 0.45, m)
    p = rng.uniform(135, 155, m)
    torque = rng.uniform(620, 780, m)
    q = ETA_V * 14.0 * n * 0.7 / 1000
    p_h = p * q / 600
    n_d = 60 * v / (np.pi * 0.191)
    p_d = 2 * np.pi * torque * n_d / 60000
    x = v / (0.9 * n / 2600)
    ref = driving.HstEfficiencyCurve(tuple(base.hst_reference["displacement_ratio"]),
                                     tuple(base.hst_reference["efficiency"]))
    p_e = p_h / ETA_H + p_d / (HST_FACTOR * ref.reference(x))
    k = n / 1000
    fuel = A0 + A1 * k + p_e * (B_COEFFS[0] + B_COEFFS[1] * k + B_COEFFS[2] * k**2)
    field = pd.DataFrame({"field": "S", "engine_speed_rpm": n, "travel_speed_m_per_s": v, "pump_pressure_bar": p,
                          "pump_flow_l_per_min": q, "sprocket_torque_nm": torque, "sprocket_speed_rpm": n_d,
                          "fuel_rate_kg_per_h": fuel, "hydraulic_power_kw": p_h, "driving_power_kw": p_d})
    if with_engine_power:
        field["engine_power_kw"] = p_e
    hyd_p_h = np.array([3.0, 1.3, 4.2, 3.6, 1.6, 4.8])
    hydraulic = pd.DataFrame({"engine_speed_rpm": [1900.0, 1940, 1870, 2260, 2280, 2235],
                              "hydraulic_power_kw": hyd_p_h, "engine_power_kw": hyd_p_h / ETA_H})
    speeds = np.array([1000.0, 1400.0, 1800.0, 2200.0, 2600.0, 2800.0])
    fl_torque = np.array([92.0, 101.5, 104.7, 100.3, 93.3, 89.0])
    p_full = 2 * np.pi * fl_torque * speeds / 60000
    ks = speeds / 1000
    q_full = A0 + A1 * ks + p_full * (B_COEFFS[0] + B_COEFFS[1] * ks + B_COEFFS[2] * ks**2)
    full_load = pd.DataFrame({"engine_speed_rpm": speeds, "torque_nm": fl_torque, "bsfc_g_per_kwh": 1000 * q_full / p_full})
    nl_speeds = np.linspace(1000, 2800, 7)
    no_load = pd.DataFrame({"engine_speed_rpm": nl_speeds, "fuel_rate_kg_per_h": A0 + A1 * nl_speeds / 1000})
    truth = dict(p=p, torque=torque)
    return datasets.Datasets(field, hydraulic, no_load, full_load, base.hst_reference,
                             {"field": "synthetic field", "hydraulic": "synthetic hydraulic"}), truth


# --- identification ------------------------------------------------------------------------------------


def test_calibration_recovers_synthetic_parameters(ds):
    synth, truth = synthetic_datasets(ds)
    rep = calibrate(synth)
    c = rep.calibration
    assert c.hydraulic_efficiency == pytest.approx(ETA_H, rel=1e-12)
    assert c.hydraulic_efficiency_std == pytest.approx(0.0, abs=1e-12)
    assert c.pump_volumetric_efficiency == pytest.approx(ETA_V, rel=1e-12)
    assert c.hst.correction_factor == pytest.approx(HST_FACTOR, rel=1e-10)
    assert c.hst_fit_r2 == pytest.approx(1.0, abs=1e-10)
    assert c.hst_fit_rmse < 1e-10
    assert c.willans.source == "samples"
    assert c.willans.no_load.intercept_kg_per_h == pytest.approx(A0, abs=1e-8)
    assert c.willans.no_load.slope_kg_per_h_per_krpm == pytest.approx(A1, abs=1e-8)
    assert_allclose(c.willans.slope_coeffs_kg_per_kwh, B_COEFFS, atol=1e-8)
    assert c.pump_pressure_bar == pytest.approx(np.mean(truth["p"]))
    assert c.sprocket_torque_nm == pytest.approx(np.mean(truth["torque"]))
    assert_allclose(rep.hst_points["residual"], 0.0, atol=1e-10)


def test_engine_curves_route_recovers_synthetic_parameters(ds):
    synth, _ = synthetic_datasets(ds, with_engine_power=False)
    # no engine power column: "auto" takes the engine-curve route, field engine power comes from fuel
    for source in ("auto", "engine-curves"):
        c = calibrate(synth, willans_source=source).calibration
        assert c.willans.source == "full-load curve"
        assert c.willans.no_load.r2 == pytest.approx(1.0)
        assert_allclose(c.willans.slope_coeffs_kg_per_kwh, B_COEFFS, atol=1e-9)
        assert c.hst.correction_factor == pytest.approx(HST_FACTOR, rel=1e-8)
    with pytest.raises(InputError, match=r"file 'synthetic field', column 'engine_power_kw': the Willans line from "
                                         r"samples needs an engine power column"):
        calibrate(synth, willans_source="samples")


def test_calibrated_model_reproduces_synthetic_field(ds):
    # fit -> model -> data: the simulation at each condition, with that condition's own pressure and torque
    from collector_model.model.simulation import Scenario, simulate_at_travel_speed

    synth, _ = synthetic_datasets(ds)
    c = calibrate(synth).calibration
    f = synth.field
    for i in range(0, len(f), 7):
        row = f.iloc[i]
        sim = simulate_at_travel_speed(row["engine_speed_rpm"], row["travel_speed_m_per_s"], c,
                                       Scenario(pump_pressure_bar=row["pump_pressure_bar"],
                                                sprocket_torque_nm=row["sprocket_torque_nm"]))
        assert float(sim.engine_power_kw) == pytest.approx(row["engine_power_kw"], rel=1e-9)
        assert float(sim.fuel_rate_kg_per_h) == pytest.approx(row["fuel_rate_kg_per_h"], rel=1e-9)


def test_default_calibration_report_tables(report, ds):
    c = report.calibration
    h = report.hydraulic_tests
    assert_allclose(h["engine_power_used_kw"], ds.hydraulic["engine_power_kw"], rtol=0, atol=0)
    assert_allclose(h["hydraulic_efficiency"], ds.hydraulic["hydraulic_power_kw"] / ds.hydraulic["engine_power_kw"])
    assert c.hydraulic_efficiency == pytest.approx(h["hydraulic_efficiency"].mean())
    assert c.hydraulic_efficiency_std == pytest.approx(h["hydraulic_efficiency"].std(ddof=1))
    pts = report.hst_points
    assert len(pts) == 36
    assert_allclose(pts["residual"], pts["field_efficiency"] - pts["scaled_curve_efficiency"], atol=1e-12)
    x = ds.field["travel_speed_m_per_s"] / (0.9 * ds.field["engine_speed_rpm"] / 2600)
    assert_allclose(pts["displacement_ratio"], x)
    assert report.willans_flags == []
    assert c.willans.source == "samples"
    assert "hydraulic_tests.csv" in c.provenance["hydraulic_efficiency"]
    assert "engine power column" in c.provenance["hydraulic_efficiency"]
    assert c.overridden == ()


def test_calibrate_is_deterministic(cal):
    assert calibrate().calibration == cal


def test_hydraulic_engine_power_from_fuel_is_rejected_as_impossible():
    # docs/model.md: Table 6 fuel with Table A1's Willans line gives eta_h above 1 (or negative engine power)
    with pytest.raises(InputError, match=r"file 'default: data/hydraulic_tests.csv', column 'engine_power_kw', "
                                         r"rows 1, 2, 3, 4, 5, 6, 7, 8, 9: hydraulic efficiency P_h / P_e is impossible"):
        calibrate(hydraulic_engine_power="fuel")


def test_unknown_options_rejected():
    with pytest.raises(InputError, match="unknown Willans source 'dyno'"):
        calibrate(willans_source="dyno")
    with pytest.raises(InputError, match="unknown hydraulic engine power source 'guess'"):
        calibrate(hydraulic_engine_power="guess")


def test_hydraulic_tests_without_power_or_fuel_rejected(ds):
    hyd = ds.hydraulic.drop(columns=["engine_power_kw", "fuel_rate_kg_per_h"])
    with pytest.raises(InputError, match=r"column 'fuel_rate_kg_per_h': hydraulic tests need a fuel rate column"):
        calibrate(ds.with_table("hydraulic", hyd, "h.csv"))


def test_field_power_leaving_nothing_for_the_drive_rejected(ds):
    f = ds.field.copy()
    f.loc[2, "engine_power_kw"] = 5.0  # below P_h / eta_h = 4.22 / 0.72 + driving power
    with pytest.raises(InputError, match=r"file 'bad.csv', column 'engine_power_kw', row 3: field engine power leaves no "
                                         r"plausible power for the drive"):
        calibrate(ds.with_table("field", f, "bad.csv"))


def test_willans_flags_for_implausible_slope():
    line = engine.WillansLine(engine.NoLoadFuelLine(0.4, 0.5), (0.40,))
    flags = calibration.willans_flags(line, [1000.0, 2000.0])
    assert len(flags) == 1
    assert "0.400-0.400 kg/kWh at 1000-2000 rpm lies outside 0.17-0.32" in flags[0]
    assert f"{3.6 / (0.40 * 42.7):.2f}" in flags[0]
    assert calibration.willans_flags(engine.WillansLine(engine.NoLoadFuelLine(0.4, 0.5), (0.25,)), [2000.0]) == []


# --- overrides -----------------------------------------------------------------------------------------


def test_with_overrides(cal):
    o = with_overrides(cal, hydraulic_efficiency=0.75, hst_correction_factor=0.9, no_load_intercept_kg_per_h=0.5,
                       pump_pressure_bar=150)
    assert o.hydraulic_efficiency == 0.75
    assert o.hst.correction_factor == 0.9
    assert o.hst.reference_efficiency == cal.hst.reference_efficiency
    assert o.willans.no_load.intercept_kg_per_h == 0.5
    assert o.willans.no_load.slope_kg_per_h_per_krpm == cal.willans.no_load.slope_kg_per_h_per_krpm
    assert o.pump_pressure_bar == 150.0 and isinstance(o.pump_pressure_bar, float)
    assert o.overridden == ("hydraulic_efficiency", "hst_correction_factor", "no_load_intercept_kg_per_h",
                            "pump_pressure_bar")
    assert o.provenance["hst_correction_factor"] == "manual override"
    assert o.provenance["willans"] == cal.provenance["willans"]
    # the original is untouched, and repeating an override does not duplicate it
    assert cal.hydraulic_efficiency != 0.75 and cal.overridden == ()
    assert with_overrides(o, hydraulic_efficiency=0.74).overridden == o.overridden


def test_with_overrides_rejects_bad_values(cal):
    with pytest.raises(InputError, match="cannot override willans"):
        with_overrides(cal, willans=1.0)
    with pytest.raises(InputError, match=r"column 'hydraulic_efficiency': override hydraulic_efficiency = 1.2 is an "
                                         r"efficiency above 1"):
        with_overrides(cal, hydraulic_efficiency=1.2)
    for bad in (-1.0, 0.0, float("nan"), True, "0.7"):
        with pytest.raises(InputError, match="is not a positive number"):
            with_overrides(cal, pump_pressure_bar=bad)


# --- JSON persistence ----------------------------------------------------------------------------------


def test_json_round_trip_is_exact(cal):
    back = Calibration.from_json(cal.to_json())
    assert back == cal
    for f in fields(Calibration):
        assert getattr(back, f.name) == getattr(cal, f.name), f.name
    n = np.linspace(1700, 2700, 21)[:, None]
    x = np.linspace(0, 1, 11)[None, :]
    a, b = simulate(n, x, cal), simulate(n, x, back)
    for name in QUANTITIES:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name


def test_json_is_written_once_per_calibration_and_never_pickled(cal):
    import pickle

    text = cal.to_json()
    assert cal.to_json() is text  # a page run asks for it a dozen times
    assert text.encode() not in pickle.dumps(cal)  # the fields only
    back = pickle.loads(pickle.dumps(cal))
    assert back == cal and back.to_json() == text
    changed = replace(cal, reference_engine_speed_rpm=cal.reference_engine_speed_rpm + 1)
    assert changed.to_json() != text  # a new calibration, a new text


def test_json_round_trip_of_overridden_engine_curve_calibration(cal):
    c = with_overrides(calibrate(willans_source="engine-curves").calibration, sprocket_torque_nm=800.0)
    back = Calibration.from_json(c.to_json())
    assert back == c
    assert back.overridden == ("sprocket_torque_nm",)
    assert back.willans.no_load.r2 == c.willans.no_load.r2


def test_save_and_load(cal, tmp_path):
    path = tmp_path / "cal.json"
    cal.save(path)
    assert Calibration.load(path) == cal
    assert json.loads(path.read_text())["schema_version"] == calibration.SCHEMA_VERSION
    with pytest.raises(InputError, match="file 'absent.json': cannot read the file"):
        Calibration.load(tmp_path / "absent.json")


def as_schema_2(doc):
    """A calibration document as files of schema version 2 hold it: the Willans fit statistics as ``fit_r2`` and
    ``fit_rms_kg_per_h``, no sample count, no rmse of the no-load line."""
    w = dict(doc["willans"])
    w["fit_r2"], w["fit_rms_kg_per_h"] = w.pop("r2"), w.pop("rmse")
    del w["n"]
    w["no_load"] = {k: v for k, v in w["no_load"].items() if k != "rmse"}
    return {**doc, "willans": w, "schema_version": 2}


def test_a_schema_2_file_loads_and_is_saved_again_in_the_current_form(cal):
    old = json.loads(json.dumps(as_schema_2(json.loads(cal.to_json()))))
    back = Calibration.from_dict(old)
    assert back.willans.r2 == cal.willans.r2 and back.willans.rmse == cal.willans.rmse
    assert back.willans.n == 0 and math.isnan(back.willans.no_load.rmse)  # not in the old file
    assert back == replace(cal, willans=replace(cal.willans, n=0, no_load=replace(cal.willans.no_load, rmse=math.nan)))
    assert Calibration.from_json(back.to_json()) == back and back.schema_version == calibration.SCHEMA_VERSION
    with pytest.raises(InputError, match="malformed calibration"):  # a schema-2 file must use its own names
        Calibration.from_dict({**old, "willans": json.loads(cal.to_json())["willans"]})
    with pytest.raises(InputError, match="willans.n is not a sample count"):
        Calibration.from_dict({**json.loads(cal.to_json()), "willans": {**json.loads(cal.to_json())["willans"], "n": -1}})


def test_future_schema_version_rejected(cal):
    doc = cal.to_dict()
    doc["schema_version"] = calibration.SCHEMA_VERSION + 1
    with pytest.raises(InputError, match=rf"file 'new.json', column 'schema_version': schema version "
                                         rf"{calibration.SCHEMA_VERSION + 1} is newer than this tool reads"):
        Calibration.from_json(json.dumps(doc), "new.json")
    for bad in (None, "1", 1.0, True):
        doc["schema_version"] = bad
        with pytest.raises(InputError, match="schema_version is missing or not an integer"):
            Calibration.from_dict(doc)


def test_truncated_json_rejected(cal):
    text = cal.to_json()
    with pytest.raises(InputError, match=r"file 'cut.json': not valid JSON"):
        Calibration.from_json(text[: len(text) // 2], "cut.json")
    with pytest.raises(InputError, match="top level is not an object"):
        Calibration.from_json("[1, 2]")


def test_missing_and_unknown_keys_rejected(cal):
    doc = cal.to_dict()
    del doc["pump_pressure_bar"]
    doc["colour"] = "red"
    with pytest.raises(InputError, match="calibration lacks pump_pressure_bar; has unknown keys colour"):
        Calibration.from_dict(doc)


@pytest.mark.parametrize("key, value", [("hydraulic_efficiency", "0.72"), ("pump_pressure_bar", None),
                                        ("sprocket_torque_nm", True), ("pump_speed_ratio", [0.7])])
def test_wrong_top_level_types_rejected(cal, key, value):
    doc = cal.to_dict()
    doc[key] = value
    with pytest.raises(InputError, match=rf"column '{key}': '{key}' must be a finite number"):
        Calibration.from_json(json.dumps(doc))


def test_wrong_nested_types_rejected(cal):
    doc = json.loads(cal.to_json())
    doc["willans"]["slope_coeffs_kg_per_kwh"][1] = "x"
    with pytest.raises(InputError, match="must be a list of finite numbers"):
        Calibration.from_dict(doc)
    doc = cal.to_dict()
    doc["full_load"]["torque_nm"] = doc["full_load"]["torque_nm"][:-1]
    with pytest.raises(InputError, match="column 'torque_nm': full-load curve has 10 torque_nm values for 11 speeds"):
        Calibration.from_dict(doc)
    doc = cal.to_dict()
    doc["willans"]["no_load"]["offset"] = 1.0
    with pytest.raises(InputError, match=r"malformed calibration \(TypeError"):
        Calibration.from_dict(doc)
    doc = cal.to_dict()
    doc["provenance"] = "fitted"
    with pytest.raises(InputError, match="provenance is not an object"):
        Calibration.from_dict(doc)


@pytest.mark.parametrize("path, value", [
    (("hst", "correction_factor"), "0.9"),
    (("willans", "no_load", "intercept_kg_per_h"), "0.4"),
    (("hst_fit_r2",), "high"),
    (("willans", "slope_coeffs_kg_per_kwh", 0), float("nan")),
])
def test_wrong_types_deep_in_the_document_rejected(cal, path, value):
    doc = json.loads(cal.to_json())
    target = doc
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    with pytest.raises(InputError):
        Calibration.from_json(json.dumps(doc))


def test_to_json_writes_reprs_and_lists(cal):
    doc = json.loads(cal.to_json())
    assert doc["hydraulic_efficiency"] == cal.hydraulic_efficiency
    assert isinstance(doc["hst"]["displacement_ratio"], list)
    assert doc["overridden"] == []
    assert replace(cal, provenance={}).to_dict()["provenance"] == {}


def test_calibration_of_a_one_row_field_table_can_be_saved(ds):
    one = ds.field.drop(columns=["engine_power_kw"]).head(1)
    c = calibrate(ds.with_table("field", one, "one.csv")).calibration
    back = Calibration.from_json(c.to_json())
    assert back.hst.correction_factor == c.hst.correction_factor


@pytest.mark.parametrize(("fields_used", "fuel_scale"), [(("A", "B", "C", "D"), 0.9), (("A", "B"), 1.0), (("C", "D"), 0.95)])
def test_own_calibration_survives_its_json(ds, fields_used, fuel_scale):
    # The plausibility check of a restored calibration must never refuse one the tool identified itself:
    # with field B's fuel 10 % lower the no-load line dips under zero at 1000 rpm, far below the working speeds.
    field = ds.field[ds.field["field"].isin(fields_used)].reset_index(drop=True)
    field.loc[field["field"] == "B", "fuel_rate_kg_per_h"] *= fuel_scale
    cal = calibrate(ds.with_table("field", field, "subset.csv")).calibration
    assert Calibration.from_json(cal.to_json(), "subset.json").to_json() == cal.to_json()


def test_identified_calibration_with_hst_efficiency_above_one_is_refused(ds, cal):
    # hydraulic tests whose fuel gives 10 % more engine power: eta_h / 1.1 leaves so much power for the drive
    # that the scaled HST curve reaches 1.013 (an efficiency no transmission has); restoring it would be refused too
    h = ds.hydraulic.copy()
    h["fuel_rate_kg_per_h"] = engine.fuel_rate(h["engine_speed_rpm"], 1.1 * h["engine_power_kw"], cal.willans)
    d = ds.with_table("hydraulic", h, "hyd.csv").with_table("field", ds.field, "field.csv")
    with pytest.raises(ImplausibleCalibrationError, match=r"file 'field.csv, default: data/hst_reference_efficiency_"
                       r"reconstructed.csv', column 'hst.correction_factor': the calibration identified from these tables "
                       r"is not physically plausible: 'hst.correction_factor' reaches 1.013 - \(scaled HST efficiency\) "
                       r"\(expected > 0 and <= 1; check the measured columns"):
        calibrate(d, hydraulic_engine_power="fuel")


def test_identified_calibration_with_negative_no_load_fuel_is_refused(ds):
    # field B's fuel 50 % higher tilts the fitted Willans line so far that no-load fuel is negative at working speeds
    f = ds.field.copy()
    f.loc[f["field"] == "B", "fuel_rate_kg_per_h"] *= 1.5
    with pytest.raises(ImplausibleCalibrationError, match=r"file 'b.csv', column 'willans.no_load': .* not physically "
                                                        r"plausible: 'willans.no_load' reaches -\d"):
        calibrate(ds.with_table("field", f[f["field"] != "A"].reset_index(drop=True), "b.csv"))


def test_full_load_curve_short_of_the_reference_speed_is_refused_naming_it(ds):
    short = ds.full_load[ds.full_load["engine_speed_rpm"] <= 2000].reset_index(drop=True)
    with pytest.raises(ImplausibleCalibrationError, match=r"file 'short.csv, default: data/machine_spec.toml', column "
                       r"'reference_engine_speed_rpm': .* lies outside the full-load curve \(\d+-2000 rpm\)"):
        calibrate(ds.with_table("full_load", short, "short.csv"))

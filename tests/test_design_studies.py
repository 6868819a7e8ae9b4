"""Tests of the design-study modules: scenario knobs, relief and stall risk, field work per hectare, scenario
files, scenario comparison, the ASABE D497.7 baseline, Monte Carlo uncertainty, cross-validation by field,
governor droop and duty cycles.

Expected values are computed by hand from the model equations (docs/model.md) and written out here,
independent of the code under test.
"""

import math
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from collector_model.errors import ImplausibleCalibrationError, InputError
from collector_model.identify.calibration import calibrate
from collector_model.identify.crossval import cross_validate_by_field, training_datasets
from collector_model.identify.uncertainty import (
    SensorAccuracy,
    deterministic_parameters,
    fuel_map_band,
    monte_carlo_calibration,
    parameter_names,
)
from collector_model.identify.validation import QUANTITIES, validate
from collector_model.inputs.scenarios import load_scenario, scenario_from_dict, scenario_to_toml
from collector_model.metrics import fit_metrics
from collector_model.model import engine, governor
from collector_model.model.asabe import asabe_fuel_rate, asabe_full_throttle_fuel_rate, asabe_reduced_throttle_multiplier
from collector_model.model.fieldwork import field_capacity, field_economics, fuel_per_hectare
from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed
from collector_model.studies import analysis
from collector_model.studies.comparison import asabe_baseline, compare_scenarios
from collector_model.studies.duty_cycle import evaluate_duty_cycle, evaluate_segments

DATA = Path(__file__).parent / "data"
N_OP, X_OP = 2600.0, 0.5  # the operating point of the knob tests
V_OP = 0.9 * (N_OP / 2600) * X_OP  # 0.45 m/s (Eq. 5)
D_SPROCKET_M = 0.191


@pytest.fixture(scope="module")
def base(cal):
    return simulate(N_OP, X_OP, cal)


def flow_at(cal, n):
    """Fixed pump flow by hand: 14 cm3/rev x N x 21/30 x eta_v / 1000 [L/min]."""
    return 14.0 * n * 0.7 * cal.pump_volumetric_efficiency / 1000


def scalar(a):
    return float(np.asarray(a))


# --------------------------------------------------------------------------------------------------------------
# Scenario knobs at one operating point
# --------------------------------------------------------------------------------------------------------------

def test_baseline_point_by_hand(cal, base):
    q = flow_at(cal, N_OP)  # 25.48 eta_v L/min
    assert scalar(base.pump_flow_l_per_min) == pytest.approx(q, rel=1e-12)
    assert scalar(base.hydraulic_power_kw) == pytest.approx(cal.pump_pressure_bar * q / 600, rel=1e-12)
    assert scalar(base.travel_speed_m_per_s) == pytest.approx(V_OP, rel=1e-12)


def test_flow_cut_saves_willans_slope_times_hydraulic_input_power(cal, base):
    cut = simulate(N_OP, X_OP, cal, Scenario(pump_flow_scale=0.9))
    b = engine.willans_slope(N_OP, cal.willans)
    assert 0.15 < b < 0.35  # kg/kWh, a plausible marginal fuel use
    p_h = cal.pump_pressure_bar * flow_at(cal, N_OP) / 600
    saving = b * 0.1 * p_h / cal.hydraulic_efficiency
    assert scalar(cut.pump_flow_l_per_min) == pytest.approx(0.9 * flow_at(cal, N_OP), rel=1e-12)
    assert scalar(base.fuel_rate_kg_per_h - cut.fuel_rate_kg_per_h) == pytest.approx(saving, rel=1e-9)
    # the drive is untouched
    assert scalar(cut.driving_input_power_kw) == pytest.approx(scalar(base.driving_input_power_kw), rel=1e-12)


def test_sprocket_torque_raises_driving_power_linearly(cal, base):
    # P_d = 2 pi T N_d / 60000 with N_d = 60 V / (pi D): P_d = 2 T V / D / 1000 [kW]
    p_d = {t: scalar(simulate(N_OP, X_OP, cal, Scenario(sprocket_torque_nm=t)).driving_power_kw) for t in (0.0, 500, 1000)}
    assert p_d[0.0] == 0.0
    assert p_d[1000] == pytest.approx(2 * 1000 * V_OP / D_SPROCKET_M / 1000, rel=1e-12)  # 4.712 kW
    assert p_d[1000] == pytest.approx(2 * p_d[500], rel=1e-12)
    hi = simulate(N_OP, X_OP, cal, Scenario(sprocket_torque_nm=1000))
    lo = simulate(N_OP, X_OP, cal, Scenario(sprocket_torque_nm=500))
    eta_d = scalar(base.hst_efficiency)
    assert scalar(hi.engine_power_kw - lo.engine_power_kw) == pytest.approx((p_d[1000] - p_d[500]) / eta_d, rel=1e-9)
    assert scalar(hi.fuel_rate_kg_per_h - lo.fuel_rate_kg_per_h) == pytest.approx(
        engine.willans_slope(N_OP, cal.willans) * (p_d[1000] - p_d[500]) / eta_d, rel=1e-9)


@pytest.mark.parametrize("n", [1950.0, 2600.0])
def test_max_travel_speed_scales_travel_speed_at_a_displacement(cal, n):
    r = simulate(n, X_OP, cal, Scenario(max_travel_speed_m_per_s=1.1))
    b = simulate(n, X_OP, cal)
    assert scalar(r.travel_speed_m_per_s) == pytest.approx(1.1 * (n / 2600) * X_OP, rel=1e-12)  # 0.55 m/s at 2600
    assert scalar(r.travel_speed_m_per_s / b.travel_speed_m_per_s) == pytest.approx(1.1 / 0.9, rel=1e-12)
    # same displacement, same HST efficiency: the driving power scales by the same ratio
    assert scalar(r.hst_efficiency) == scalar(b.hst_efficiency)
    assert scalar(r.driving_power_kw / b.driving_power_kw) == pytest.approx(1.1 / 0.9, rel=1e-12)


def test_max_travel_speed_changes_displacement_needed_for_a_travel_speed(cal):
    r = simulate_at_travel_speed(2600.0, 0.45, cal, Scenario(max_travel_speed_m_per_s=1.1))
    assert scalar(r.displacement_ratio) == pytest.approx(0.45 / 1.1, rel=1e-12)
    assert scalar(r.travel_speed_m_per_s) == pytest.approx(0.45, rel=1e-12)


def test_hydraulic_efficiency_override_scales_hydraulic_input_power(cal, base):
    r = simulate(N_OP, X_OP, cal, Scenario(hydraulic_efficiency=0.6))
    assert scalar(r.hydraulic_power_kw) == pytest.approx(scalar(base.hydraulic_power_kw), rel=1e-12)
    assert scalar(r.hydraulic_input_power_kw) == pytest.approx(scalar(base.hydraulic_power_kw) / 0.6, rel=1e-12)
    assert scalar(r.hydraulic_input_power_kw / base.hydraulic_input_power_kw) == pytest.approx(
        cal.hydraulic_efficiency / 0.6, rel=1e-12)


def test_relief_time_fraction_raises_mean_pressure(cal, base):
    f, p_relief = 0.05, 220.0
    r = simulate(N_OP, X_OP, cal, Scenario(relief_time_fraction=f, relief_pressure_bar=p_relief))
    q = flow_at(cal, N_OP)
    p = cal.pump_pressure_bar
    mean_p = p + f * (p_relief - p)  # 146.06 + 0.05 x 73.94 = 149.75 bar
    assert scalar(r.hydraulic_power_kw) == pytest.approx(mean_p * q / 600, rel=1e-12)
    assert scalar(r.hydraulic_power_kw - base.hydraulic_power_kw) == pytest.approx(f * (p_relief - p) * q / 600, rel=1e-9)
    assert scalar(r.fuel_rate_kg_per_h) > scalar(base.fuel_rate_kg_per_h)
    # all the time at relief: the mean pressure is the relief pressure
    full = simulate(N_OP, X_OP, cal, Scenario(relief_time_fraction=1.0, relief_pressure_bar=p_relief))
    assert scalar(full.hydraulic_power_kw) == pytest.approx(p_relief * q / 600, rel=1e-12)


def test_pressure_override(cal):
    r = simulate(N_OP, X_OP, cal, Scenario(pump_pressure_bar=100.0))
    assert scalar(r.hydraulic_power_kw) == pytest.approx(100.0 * flow_at(cal, N_OP) / 600, rel=1e-12)


def test_variable_pump_removes_engine_speed_dependence(cal):
    q = 17.0
    r = simulate(np.array([1700.0, 2600.0]), X_OP, cal, Scenario(pump="variable", variable_flow_l_per_min=q))
    assert_allclose(r.pump_flow_l_per_min, [q, q], rtol=0, atol=0)
    assert_allclose(r.hydraulic_power_kw, cal.pump_pressure_bar * q / 600, rtol=1e-12)  # 4.138 kW at 146 bar
    fixed = simulate(np.array([1700.0, 2600.0]), X_OP, cal)
    assert fixed.hydraulic_power_kw[1] / fixed.hydraulic_power_kw[0] == pytest.approx(2600 / 1700, rel=1e-12)
    # the flow scale applies only to the fixed pump
    scaled = simulate(2600.0, X_OP, cal, Scenario(pump="variable", variable_flow_l_per_min=q, pump_flow_scale=0.5))
    assert scalar(scaled.pump_flow_l_per_min) == q


def test_driving_only_has_no_hydraulic_power(cal, base):
    r = simulate(N_OP, X_OP, cal, Scenario(driving_only=True))
    assert scalar(r.hydraulic_power_kw) == 0.0
    assert scalar(r.engine_power_kw) == pytest.approx(scalar(base.driving_input_power_kw), rel=1e-12)
    assert scalar(r.hydraulic_share) == 0.0


# --------------------------------------------------------------------------------------------------------------
# Load reserve, relief events and stall risk
# --------------------------------------------------------------------------------------------------------------

def test_relief_engine_power_and_stall_risk(cal):
    sc = Scenario(relief_pressure_bar=300.0)
    n = np.linspace(1700, 2600, 10)[:, None]
    x = np.linspace(0.1, 1.0, 10)[None, :]
    r = simulate(n, x, cal, sc)
    q = flow_at(cal, n)
    relief = 300.0 * q / 600 / cal.hydraulic_efficiency + r.driving_power_kw / r.hst_efficiency
    assert_allclose(r.relief_engine_power_kw, relief, rtol=1e-12)
    assert np.array_equal(r.stall_risk, relief > r.full_load_power_kw)
    assert r.stall_risk.any() and not r.stall_risk.all()  # the grid holds both cases
    # more displacement (more driving power) can only add risk at a given engine speed
    assert np.all(np.diff(r.stall_risk.astype(int), axis=1) >= 0)
    assert_allclose(r.load_reserve_kw, r.full_load_power_kw - r.engine_power_kw, rtol=0, atol=1e-12)


def test_full_load_power_and_load_reserve_by_hand(cal, base):
    p_full = 2 * math.pi * 93.3 * 2600 / 60000  # 25.4 kW: 93.3 N m at 2600 rpm on the full-load curve
    assert scalar(base.full_load_power_kw) == pytest.approx(p_full, rel=1e-9)
    assert scalar(base.load_reserve_kw) == pytest.approx(p_full - scalar(base.engine_power_kw), rel=1e-9)


def test_stall_risk_absent_when_relief_load_is_small(cal):
    r = simulate(2600.0, 0.2, cal)  # 220 bar x 25.3 L/min / 600 / 0.72 = 12.9 kW + a light drive
    assert scalar(r.relief_engine_power_kw) < scalar(r.full_load_power_kw)
    assert not bool(r.stall_risk)
    d = simulate(2600.0, 0.2, cal, Scenario(driving_only=True, relief_pressure_bar=400.0))
    assert scalar(d.relief_engine_power_kw) == pytest.approx(scalar(d.driving_input_power_kw), rel=1e-12)


def test_stall_risk_in_frame(cal):
    frame = simulate(np.array([1700.0, 2600.0]), 1.0, cal, Scenario(relief_pressure_bar=350.0)).to_frame()
    for col in ("load_reserve_kw", "relief_engine_power_kw", "stall_risk"):
        assert col in frame
    assert frame["stall_risk"].dtype == bool


# --------------------------------------------------------------------------------------------------------------
# Field work per hectare
# --------------------------------------------------------------------------------------------------------------

def test_field_capacity_by_hand():
    # 0.45 m/s x 1.24 m = 0.558 m2/s = 2008.8 m2/h = 0.20088 ha/h; x 0.75 field efficiency = 0.15066 ha/h
    assert field_capacity(0.45, 1.24, 0.75) == pytest.approx(0.15066, rel=1e-12)
    assert field_capacity(1.0, 1.0, 1.0) == pytest.approx(3600 / 10_000, rel=1e-12)


def test_fuel_per_hectare_by_hand():
    # 5 kg/h / 0.835 kg/L = 5.98802 L/h over 0.15066 ha/h = 39.745 L/ha
    assert fuel_per_hectare(5.0, 0.15066, 0.835) == pytest.approx(5.0 / 0.835 / 0.15066, rel=1e-12)
    assert fuel_per_hectare(5.0, 0.15066, 0.835) == pytest.approx(39.7450, rel=1e-4)
    assert np.isnan(fuel_per_hectare(5.0, 0.0, 0.835))


def test_field_economics_columns_and_identities(cal):
    sim = simulate_at_travel_speed(np.array([2000.0, 2300.0, 2600.0]), np.array([0.2, 0.35, 0.0]), cal).to_frame()
    sc = Scenario(working_width_m=1.5, field_efficiency=0.8, fuel_density_kg_per_l=0.84, co2_kg_per_l=2.7)
    out = field_economics(sim, sc)
    assert "cost_per_ha" not in out  # no price given
    cap = sim["travel_speed_m_per_s"] * 1.5 * 0.8 * 0.36
    assert_allclose(out["field_capacity_ha_per_h"], cap, rtol=1e-12)
    l_ha = sim["fuel_rate_kg_per_h"][:2] / (0.84 * cap[:2])
    assert_allclose(out["fuel_l_per_ha"][:2], l_ha, rtol=1e-12)
    assert np.isnan(out["fuel_l_per_ha"][2])  # standing still: no hectares
    assert_allclose(out["co2_kg_per_ha"][:2], 2.7 * l_ha, rtol=1e-12)
    assert "fuel_l_per_ha" not in sim  # a copy, the input is untouched

    priced = field_economics(sim, replace(sc, fuel_price_per_l=1.6))
    assert_allclose(priced["cost_per_ha"][:2], 1.6 * l_ha, rtol=1e-12)


# --------------------------------------------------------------------------------------------------------------
# Scenario files
# --------------------------------------------------------------------------------------------------------------

FULL = Scenario(name="variable pump, heavy soil", driving_only=False, pump="variable", pump_flow_scale=0.85,
                variable_flow_l_per_min=16.5, pump_pressure_bar=150.0, hydraulic_efficiency=0.7,
                relief_time_fraction=0.02, relief_pressure_bar=210.0, sprocket_torque_nm=850.0,
                max_travel_speed_m_per_s=1.1, working_width_m=1.3, field_efficiency=0.7, fuel_density_kg_per_l=0.84,
                co2_kg_per_l=2.65, fuel_price_per_l=1.55)


@pytest.mark.parametrize("sc", [Scenario(), FULL, Scenario(name="drive only, é ü", driving_only=True)],
                         ids=["default", "all-keys", "driving-only"])
def test_scenario_toml_round_trip(sc, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(scenario_to_toml(sc), encoding="utf-8")
    assert load_scenario(path) == sc
    assert load_scenario(scenario_to_toml(sc)) == sc


@settings(max_examples=40, deadline=None)
@given(flow_scale=st.floats(0, 10), pressure=st.none() | st.floats(0, 400), eta=st.none() | st.floats(0.01, 1),
       relief=st.floats(0, 1), torque=st.none() | st.floats(0, 10000), width=st.floats(0.01, 20),
       name=st.text(max_size=20), driving_only=st.booleans())
def test_scenario_toml_round_trip_property(flow_scale, pressure, eta, relief, torque, width, name, driving_only):
    sc = Scenario(name=name, driving_only=driving_only, pump_flow_scale=flow_scale, pump_pressure_bar=pressure,
                  hydraulic_efficiency=eta, relief_time_fraction=relief, sprocket_torque_nm=torque, working_width_m=width)
    assert load_scenario(scenario_to_toml(sc)) == sc


def test_scenario_file_with_documented_layout_loads():
    sc = load_scenario(DATA / "scenarios" / "documented_layout.toml")
    assert sc == Scenario(name="variable pump, 20 % less flow", driving_only=False, pump="fixed", variable_flow_l_per_min=18.0,
                          pump_flow_scale=1.0, pump_pressure_bar=146.0, hydraulic_efficiency=0.72,
                          relief_time_fraction=0.0, relief_pressure_bar=220.0, sprocket_torque_nm=709.0,
                          max_travel_speed_m_per_s=0.9, working_width_m=1.24, field_efficiency=0.75,
                          fuel_density_kg_per_l=0.835, co2_kg_per_l=2.68, fuel_price_per_l=0.0)


def test_scenario_file_keys_left_out_stay_as_calibrated():
    sc = load_scenario(DATA / "scenarios" / "less_flow.toml")
    assert sc == Scenario(name="10 % less flow", pump_flow_scale=0.9)
    assert sc.pump_pressure_bar is None and sc.hydraulic_efficiency is None
    assert load_scenario(b'name = "x"\n[hydraulics]\nenabled = false\n') == Scenario(name="x", driving_only=True)


@pytest.mark.parametrize("text, match", [
    ('colour = "red"\n', r"column 'colour': unknown key 'colour'"),
    ('[engine]\nrated_power_kw = 20\n', r"unknown key 'engine'"),
    ('[hydraulics]\nflow_scal = 0.8\n', r"column 'hydraulics\.flow_scal': unknown key 'hydraulics\.flow_scal'.*flow_scale"),
    ('[field]\nwidth = 1.2\n', r"column 'field\.width'.*working_width_m"),
    ('[hydraulics]\nflow_l_per_min = -5.0\n', r"column 'hydraulics\.flow_l_per_min'.*-5\.0 is impossible"),
    ('[hydraulics]\nflow_scale = -0.1\n', r"column 'hydraulics\.flow_scale'.*impossible"),
    ('[hydraulics]\nefficiency = 1.2\n', r"column 'hydraulics\.efficiency'.*1\.2 is impossible.*<= 1"),
    ('[hydraulics]\nefficiency = 0\n', r"column 'hydraulics\.efficiency'.*impossible.*> 0"),
    ('[field]\nfield_efficiency = 1.5\n', r"column 'field\.field_efficiency'.*impossible"),
    ('[hydraulics]\nrelief_time_fraction = 1.01\n', r"column 'hydraulics\.relief_time_fraction'"),
    ('[hydraulics]\nflow_scale = nan\n', r"column 'hydraulics\.flow_scale'.*nan is impossible"),
    ('[hydraulics]\npump = "gear"\n', r"column 'hydraulics\.pump'.*'gear'.*\"fixed\" or \"variable\""),
    ('[hydraulics]\nenabled = "yes"\n', r"column 'hydraulics\.enabled'.*true or false"),
    ('hydraulics = 3\n', r"\[hydraulics\] must be a table"),
    ('name = 3\n', r"column 'name': name = 3"),
    ('[hydraulics\n', r"not valid TOML"),
])
def test_scenario_file_rejections_name_the_key(text, match):
    with pytest.raises(InputError, match=match) as info:
        load_scenario(text.encode(), name="bad.toml")
    assert str(info.value).startswith("file 'bad.toml'")


def test_scenario_non_number_names_the_toml_key():
    with pytest.raises(InputError, match=r"column 'hydraulics\.flow_l_per_min'"):
        load_scenario(b'[hydraulics]\nflow_l_per_min = "lots"\n', name="bad.toml")


def test_scenario_non_number_rejected():
    for text in (b'[hydraulics]\npressure_bar = "high"\n', b'[hydraulics]\nflow_scale = true\n'):
        with pytest.raises(InputError, match=r"is not a number"):
            load_scenario(text, name="bad.toml")


def test_scenario_constructor_rejections():
    with pytest.raises(InputError, match=r"column 'pump_flow_scale': scenario pump_flow_scale = -1 is impossible"):
        Scenario(pump_flow_scale=-1)
    with pytest.raises(InputError, match=r"column 'pump': scenario pump = 'gear'"):
        Scenario(pump="gear")
    with pytest.raises(InputError, match=r"column 'hydraulic_efficiency'.*True is impossible"):
        Scenario(hydraulic_efficiency=True)
    with pytest.raises(InputError, match=r"a scenario must be a TOML table"):
        scenario_from_dict([1, 2])


def test_missing_scenario_file(tmp_path):
    with pytest.raises(InputError, match=r"file 'nope\.toml': cannot read the file"):
        load_scenario(tmp_path / "nope.toml")


def test_every_scenario_field_is_reachable_from_toml():
    written = scenario_to_toml(FULL)
    back = load_scenario(written)
    for f in fields(Scenario):
        assert getattr(back, f.name) == getattr(FULL, f.name), f.name


# --------------------------------------------------------------------------------------------------------------
# Scenario comparison
# --------------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def comparison(cal):
    scenarios = [Scenario(name="baseline"), Scenario(name="less flow", pump_flow_scale=0.8),
                 Scenario(name="priced", fuel_price_per_l=1.6)]
    return compare_scenarios(scenarios, [0.2, 0.35, 0.5], cal, (1700.0, 2600.0), 10.0)


def test_compare_reference_saves_nothing(comparison):
    ref = comparison[comparison["scenario"] == "baseline"]
    assert len(ref) == 3
    assert (ref["saving_l_per_ha"] == 0).all() and (ref["saving_pct"] == 0).all()
    priced = comparison[comparison["scenario"] == "priced"]  # same machine, only a price: same fuel
    assert_allclose(priced["saving_l_per_ha"], 0, atol=1e-12)


def test_compare_less_flow_saves(comparison):
    less = comparison[comparison["scenario"] == "less flow"].reset_index(drop=True)
    ref = comparison[comparison["scenario"] == "baseline"].reset_index(drop=True)
    assert (less["saving_l_per_ha"] > 0).all()
    assert_allclose(less["saving_l_per_ha"], ref["fuel_l_per_ha"] - less["fuel_l_per_ha"], rtol=1e-12)
    assert_allclose(less["saving_pct"], 100 * less["saving_l_per_ha"] / ref["fuel_l_per_ha"], rtol=1e-12)
    assert (less["fuel_rate_kg_per_h"] < ref["fuel_rate_kg_per_h"]).all()


def test_compare_per_hectare_columns(comparison):
    c = comparison
    cap = c["travel_speed_m_per_s"] * 1.24 * 0.75 * 0.36
    assert_allclose(c["field_capacity_ha_per_h"], cap, rtol=1e-12)
    assert_allclose(c["fuel_l_per_ha"], c["fuel_rate_kg_per_h"] / (0.835 * cap), rtol=1e-12)
    assert_allclose(c["co2_kg_per_ha"], 2.68 * c["fuel_l_per_ha"], rtol=1e-12)
    assert list(c["scenario"][:3]) == ["baseline", "less flow", "priced"]  # grouped by travel speed, in order
    assert c["feasible"].all()
    assert c["engine_speed_rpm"].between(1700, 2600).all()
    assert "cost_per_ha" not in c  # one scenario priced, the others not: no cost rather than a partial one


def test_compare_with_every_scenario_priced_has_cost(cal):
    table = compare_scenarios([Scenario(fuel_price_per_l=1.6), Scenario(name="b", fuel_price_per_l=2.0)], [0.3, 0.5], cal,
                              (1700.0, 2600.0), 50.0)
    price = np.where(table["scenario"] == "b", 2.0, 1.6)
    assert_allclose(table["cost_per_ha"], price * table["fuel_l_per_ha"], rtol=1e-12)


def test_compare_without_price_has_no_cost(cal):
    table = compare_scenarios([Scenario(), Scenario(name="b", sprocket_torque_nm=800.0)], [0.3], cal, (1700.0, 2600.0), 50.0)
    assert "cost_per_ha" not in table
    assert table["saving_l_per_ha"].iloc[1] < 0  # more soil load costs fuel


def test_compare_repeated_travel_speed(cal):
    table = compare_scenarios([Scenario(), Scenario(name="b", pump_flow_scale=0.8)], [0.3, 0.3], cal, (1700.0, 2600.0), 50.0)
    assert list(table["saving_l_per_ha"][table["scenario"] == "baseline"]) == [0.0, 0.0]


# --------------------------------------------------------------------------------------------------------------
# ASABE D497.7 baseline
# --------------------------------------------------------------------------------------------------------------

def test_asabe_full_throttle_by_hand():
    # X = 12.7 / 25.4 = 0.5: (0.22 x 0.5 + 0.096) x 25.4 = 0.206 x 25.4 = 5.2324 L/h
    assert asabe_full_throttle_fuel_rate(12.7, 25.4) == pytest.approx(5.2324, rel=1e-12)
    assert asabe_full_throttle_fuel_rate(0.0, 25.4) == pytest.approx(0.096 * 25.4, rel=1e-12)
    # at rated speed the multiplier is 1: 5.2324 L/h x 0.835 kg/L = 4.369054 kg/h
    assert asabe_fuel_rate(2600.0, 12.7, 25.4, 2600.0) == pytest.approx(4.369054, rel=1e-12)


def test_asabe_reduced_throttle_by_hand():
    # N / N_rated = 0.75, X = 0.5: 1 - (0.75 - 1)(0.45 x 0.5 - 0.877) = 1 - 0.25 x 0.652 = 0.837
    assert asabe_reduced_throttle_multiplier(0.5, 0.75) == pytest.approx(0.837, rel=1e-12)
    assert asabe_fuel_rate(1950.0, 12.7, 25.4, 2600.0, 0.84) == pytest.approx(5.2324 * 0.837 * 0.84, rel=1e-12)


def test_asabe_multiplier_is_one_at_rated_speed_and_below_one_under_it():
    x = np.linspace(0.0, 1.0, 11)
    assert_allclose(asabe_reduced_throttle_multiplier(x, 1.0), 1.0, rtol=0, atol=1e-15)
    for ratio in (0.6, 0.7, 0.9):
        m = asabe_reduced_throttle_multiplier(x, ratio)
        assert np.all(m < 1) and np.all(m > 0)
    # further below rated speed saves more
    assert asabe_reduced_throttle_multiplier(0.5, 0.6) < asabe_reduced_throttle_multiplier(0.5, 0.9)


def test_asabe_baseline_against_measured(cal, ds):
    table, metrics = asabe_baseline(cal, ds.field, 25.4, 2600.0)
    measured = ds.field["fuel_rate_kg_per_h"].to_numpy(float)
    assert len(table) == 36
    assert_allclose(table["measured_fuel_rate_kg_per_h"], measured)
    # same simulated engine power as the validation, at the measured speed
    pairs = validate(cal, ds.field).pairs
    assert_allclose(table["engine_power_kw"], pairs["simulated_engine_power_kw"], rtol=1e-12)
    assert_allclose(table["calibrated_fuel_rate_kg_per_h"], pairs["simulated_fuel_rate_kg_per_h"], rtol=1e-12)
    # ASABE by hand on that engine power
    x = table["engine_power_kw"] / 25.4
    q = (0.22 * x + 0.096) * 25.4 * (1 - (table["engine_speed_rpm"] / 2600 - 1) * (0.45 * x - 0.877)) * 0.835
    assert_allclose(table["asabe_fuel_rate_kg_per_h"], q, rtol=1e-12)
    asabe = table["asabe_fuel_rate_kg_per_h"].to_numpy()
    assert metrics["asabe"]["n"] == 36
    assert metrics["asabe"]["mape_pct"] == pytest.approx(100 * np.mean(np.abs(asabe - measured) / measured), rel=1e-12)
    assert metrics["asabe"]["bias"] == pytest.approx(np.mean(asabe - measured), rel=1e-12)
    assert metrics["asabe"]["rmse"] == pytest.approx(np.sqrt(np.mean((asabe - measured) ** 2)), rel=1e-12)
    assert metrics["calibrated"] == fit_metrics(measured, pairs["simulated_fuel_rate_kg_per_h"].to_numpy())
    # the calibrated line beats the general tractor model on this machine's own data
    assert metrics["calibrated"]["mape_pct"] < metrics["asabe"]["mape_pct"]


# --------------------------------------------------------------------------------------------------------------
# Monte Carlo uncertainty
# --------------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def mc(ds, cal):
    return monte_carlo_calibration(ds, cal, 500, seed=11)


def test_parameter_bands_contain_deterministic(mc, cal):
    bands = mc.parameter_bands().set_index("parameter")
    assert list(bands.index) == list(parameter_names(cal))
    assert bands.loc["hydraulic_efficiency", "deterministic"] == cal.hydraulic_efficiency
    assert bands.loc["hst_correction_factor", "deterministic"] == cal.hst.correction_factor
    for name in parameter_names(cal):
        row = bands.loc[name]
        assert row["p5"] <= row["p50"] <= row["p95"], name
        assert row["p5"] <= row["deterministic"] <= row["p95"], name
    # bands are real: a sensor and sampling spread, not a point
    assert bands.loc["hydraulic_efficiency", "p95"] > bands.loc["hydraulic_efficiency", "p5"]


def test_metric_bands_contain_validation_metrics(mc, cal, ds):
    det = validate(cal, ds.field).metrics
    bands = mc.metric_bands().set_index("quantity")
    assert len(mc.metrics) == 4 * mc.n_draws
    assert mc.n_draws + sum(mc.left_out.values()) == 500
    for key, (_col, label) in QUANTITIES.items():
        for m in ("r2", "mape_pct", "rmse"):
            assert bands.loc[label, f"{m}_p5"] <= det[key][m] <= bands.loc[label, f"{m}_p95"], (key, m)


def test_monte_carlo_is_seeded(ds, cal):
    a = monte_carlo_calibration(ds, cal, 50, seed=3)
    b = monte_carlo_calibration(ds, cal, 50, seed=3)
    c = monte_carlo_calibration(ds, cal, 50, seed=4)
    pd.testing.assert_frame_equal(a.parameters, b.parameters)
    pd.testing.assert_frame_equal(a.metrics, b.metrics)
    assert not a.parameters.equals(c.parameters)
    assert a.seed == 3 and a.n_draws + sum(a.left_out.values()) == 50
    assert a.left_out == b.left_out


def test_monte_carlo_leaves_out_physically_impossible_draws(ds, cal):
    # eta_v is 0.9935: with a 3 % flowmeter, many draws identify a pump delivering more than its displacement
    noisy = monte_carlo_calibration(ds, cal, 400, seed=5, sensors=SensorAccuracy(0.75, 3.0, 0.5, 1.0))
    assert set(noisy.left_out) == {"pump_volumetric_efficiency"}
    assert 40 < noisy.left_out["pump_volumetric_efficiency"] < 360
    assert noisy.n_draws == 400 - noisy.left_out["pump_volumetric_efficiency"]
    assert (noisy.parameters["pump_volumetric_efficiency"] <= 1).all()
    assert noisy.parameter_bands().set_index("parameter").loc["pump_volumetric_efficiency", "p95"] <= 1
    assert len(noisy.metrics) == 4 * noisy.n_draws and noisy.metrics["draw"].max() == noisy.n_draws - 1
    # without flow noise and resampling every draw keeps eta_v = 0.9935, and none is left out
    quiet = monte_carlo_calibration(ds, cal, 400, seed=5, sensors=SensorAccuracy(0.75, 0.0, 0.5, 1.0), bootstrap=False)
    assert quiet.left_out == {} and quiet.n_draws == 400


def test_monte_carlo_converges_with_draws(ds, cal):
    def spread(n):
        gaps = []
        for pair in range(4):
            a = monte_carlo_calibration(ds, cal, n, seed=100 + 2 * pair).parameters["hydraulic_efficiency"]
            b = monte_carlo_calibration(ds, cal, n, seed=101 + 2 * pair).parameters["hydraulic_efficiency"]
            gaps.append((abs(a.median() - b.median()), abs(a.std() - b.std())))
        return np.mean(gaps, axis=0)

    small, large = spread(50), spread(2000)
    assert large[0] < small[0]
    assert large[1] < small[1]


def test_zero_noise_without_bootstrap_reproduces_calibration(ds, cal):
    zero = monte_carlo_calibration(ds, cal, 5, seed=0, sensors=SensorAccuracy(0, 0, 0, 0), bootstrap=False)
    det = deterministic_parameters(cal)
    for name in parameter_names(cal):
        assert_allclose(zero.parameters[name], det[name], rtol=1e-12, atol=0, err_msg=name)
    val = validate(cal, ds.field).metrics
    for key, (_col, label) in QUANTITIES.items():
        rows = zero.metrics[zero.metrics["quantity"] == label]
        for m in ("r2", "mape_pct", "rmse"):
            assert_allclose(rows[m], val[key][m], rtol=1e-7, err_msg=(key, m))
    band = fuel_map_band(zero, np.array([1800.0, 2600.0])[:, None], np.array([0.2, 0.6])[None, :])
    det_map = simulate(np.array([1800.0, 2600.0])[:, None], np.array([0.2, 0.6])[None, :], cal).fuel_rate_kg_per_h
    for pct in (5, 50, 95):
        assert_allclose(band[pct], det_map, rtol=1e-9)


def test_zero_noise_reproduces_engine_curve_calibration(ds):
    cal = calibrate(ds, willans_source="engine-curves").calibration
    zero = monte_carlo_calibration(ds, cal, 3, sensors=SensorAccuracy(0, 0, 0, 0), bootstrap=False)
    det = deterministic_parameters(cal)
    for name in parameter_names(cal):
        assert_allclose(zero.parameters[name], det[name], rtol=1e-12, atol=0, err_msg=name)


def hydraulic_tests_with_fuel_route(ds, cal, factor=1.05):
    """Hydraulic tests whose fuel, read with the field Willans line, gives ``factor`` x the engine power of their column."""
    h = ds.hydraulic.copy()
    h["fuel_rate_kg_per_h"] = engine.fuel_rate(h["engine_speed_rpm"], factor * h["engine_power_kw"], cal.willans)
    return ds.with_table("hydraulic", h, f"hydraulic tests, engine power from fuel x {factor}")


def test_zero_noise_reproduces_fuel_route_hydraulic_efficiency(ds, cal):
    d = hydraulic_tests_with_fuel_route(ds, cal)
    fuel_cal = calibrate(d, hydraulic_engine_power="fuel").calibration
    assert fuel_cal.hydraulic_efficiency == pytest.approx(cal.hydraulic_efficiency / 1.05, rel=1e-9)  # the route is live
    zero = monte_carlo_calibration(d, fuel_cal, 3, sensors=SensorAccuracy(0, 0, 0, 0), bootstrap=False,
                                  hydraulic_engine_power="fuel")
    assert_allclose(zero.parameters["hydraulic_efficiency"], fuel_cal.hydraulic_efficiency, rtol=1e-9)


def test_fuel_map_band_ordered_and_contains_deterministic(mc, cal):
    n = np.linspace(1700, 2600, 10)[:, None]
    x = np.linspace(0.1, 0.9, 9)[None, :]
    band = fuel_map_band(mc, n, x, chunk=64)
    assert set(band) == {5, 50, 95}
    assert band[5].shape == (10, 9)
    assert np.all(band[5] <= band[50]) and np.all(band[50] <= band[95])
    assert np.all(band[95] > band[5])
    det = simulate(n, x, cal).fuel_rate_kg_per_h
    inside = (band[5] <= det) & (det <= band[95])
    assert inside.mean() >= 0.9
    # the chunk size bounds memory, not the answer
    other = fuel_map_band(mc, n, x, chunk=7)
    for pct in band:
        assert_allclose(other[pct], band[pct], rtol=1e-12)


def test_monte_carlo_rejects_bad_draw_count(ds, cal):
    with pytest.raises(InputError, match=r"Monte Carlo draws = 1 \(expected an integer from 2 to 100 000\)"):
        monte_carlo_calibration(ds, cal, 1)
    with pytest.raises(InputError, match=r"Monte Carlo draws = 2\.5"):
        monte_carlo_calibration(ds, cal, 2.5)


# --------------------------------------------------------------------------------------------------------------
# Cross-validation by field
# --------------------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cv(ds):
    return cross_validate_by_field(ds)


def test_cross_validation_pooled_over_all_conditions(cv, ds):
    per_field, pooled, pairs = cv
    assert len(pairs) == 36
    for key in QUANTITIES:
        assert pooled[key]["n"] == 36
    assert sorted(pairs["held_out_field"].unique()) == ["A", "B", "C", "D"]
    assert (pairs["held_out_field"] == pairs["field"]).all()  # each condition predicted by the fold leaving it out
    assert per_field.groupby("quantity")["n"].sum().eq(36).all()
    assert len(per_field) == 4 * 4
    # held-out predictions are worse than (or as good as) in-sample ones, but still useful
    assert pooled["fuel_rate"]["r2"] > 0.9


def test_cross_validation_never_sees_the_held_out_field(cv, ds):
    f = ds.field.copy()
    f.loc[f["field"] == "B", "fuel_rate_kg_per_h"] *= 1.1
    perturbed = ds.with_table("field", f, "field B fuel x 1.1")
    _, _, pairs_p = cross_validate_by_field(perturbed)
    _, _, pairs = cv
    sim_cols = [c for c in pairs if c.startswith("simulated_")]
    held_b, held_b_p = pairs[pairs["held_out_field"] == "B"], pairs_p[pairs_p["held_out_field"] == "B"]
    pd.testing.assert_frame_equal(held_b[sim_cols], held_b_p[sim_cols])
    assert_allclose(held_b_p["measured_fuel_rate_kg_per_h"], 1.1 * held_b["measured_fuel_rate_kg_per_h"], rtol=1e-12)

    # the fold's calibration, recomputed by hand from the other fields, is the same with or without the perturbation
    train = ds.field[ds.field["field"] != "B"].reset_index(drop=True)
    train_p = f[f["field"] != "B"].reset_index(drop=True)
    cal_b = calibrate(training_datasets(ds, train, "without B")).calibration
    cal_b_p = calibrate(training_datasets(perturbed, train_p, "without B")).calibration
    assert deterministic_parameters(cal_b) == deterministic_parameters(cal_b_p)
    test_b = ds.field[ds.field["field"] == "B"].reset_index(drop=True)
    by_hand = validate(cal_b, test_b).pairs
    for c in sim_cols:
        assert_allclose(held_b_p[c].to_numpy(), by_hand[c].to_numpy(), rtol=1e-12, err_msg=c)

    # the perturbation is not idle: folds that train on field B do move
    held_a, held_a_p = pairs[pairs["held_out_field"] == "A"], pairs_p[pairs_p["held_out_field"] == "A"]
    assert not np.allclose(held_a["simulated_fuel_rate_kg_per_h"], held_a_p["simulated_fuel_rate_kg_per_h"])


def test_cross_validation_reports_folds_whose_calibration_is_refused(cv, ds):
    # field B's fuel 50 % higher: every fold that trains on B identifies negative no-load fuel and predicts nothing
    f = ds.field.copy()
    f.loc[f["field"] == "B", "fuel_rate_kg_per_h"] *= 1.5
    per_field, pooled, pairs = cross_validate_by_field(ds.with_table("field", f, "b.csv"))
    refused = per_field.groupby("held_out_field")["calibration_refused"].first()
    assert refused["B"] == ""
    for held in "ACD":
        assert refused[held].startswith(f"file 'b.csv without {held}', column 'willans.no_load': the calibration "
                                        "identified from these tables is not physically plausible")
    assert per_field.loc[per_field["held_out_field"] != "B", "n"].eq(0).all()
    assert per_field.loc[per_field["held_out_field"] != "B", "r2"].isna().all()
    # pooled over the one fold used, which is the fold B of the unperturbed data with B's fuel scaled
    assert list(pairs["held_out_field"].unique()) == ["B"]
    n_b = int((ds.field["field"] == "B").sum())
    assert all(m["n"] == n_b for m in pooled.values())
    _, _, pairs_0 = cv
    b0 = pairs_0[pairs_0["held_out_field"] == "B"].reset_index(drop=True)
    assert_allclose(pairs["simulated_fuel_rate_kg_per_h"], b0["simulated_fuel_rate_kg_per_h"], rtol=1e-12)


def test_cross_validation_with_every_fold_refused_raises(ds):
    # two fields whose fuel grows with the 1.5th power of engine power: each alone gives negative no-load fuel
    f = ds.field[ds.field["field"].isin(["A", "B"])].reset_index(drop=True)
    f["fuel_rate_kg_per_h"] *= (f["engine_power_kw"] / 10) ** 1.5
    with pytest.raises(ImplausibleCalibrationError, match=r"file 'x.csv without A', column 'willans.no_load': .* not "
                                                        r"physically plausible"):
        cross_validate_by_field(ds.with_table("field", f, "x.csv"))


def test_cross_validation_needs_two_fields(ds):
    one = ds.field.assign(field="A")
    with pytest.raises(InputError, match=r"column 'field': cross-validation by field needs two or more fields"):
        cross_validate_by_field(ds.with_table("field", one, "one field"))


# --------------------------------------------------------------------------------------------------------------
# Governor droop
# --------------------------------------------------------------------------------------------------------------

K0, K1 = 60.0, -12.0  # rpm/kW and rpm/kW per krpm: droop 36 rpm/kW at 2000 rpm, 28.8 at 2600


def synthetic_droop_samples():
    rng = np.random.default_rng(5)
    s = np.repeat([1800.0, 2100.0, 2400.0, 2600.0], 5)
    p = rng.uniform(1.0, 15.0, s.size)
    n = s - p * (K0 + K1 * s / 1000)
    return s, n, p


def test_droop_fit_recovers_synthetic_parameters():
    s, n, p = synthetic_droop_samples()
    d = governor.fit_governor_droop(s, n, p)
    assert d.k0_rpm_per_kw == pytest.approx(K0, rel=1e-9)
    assert d.k1_rpm_per_kw_per_krpm == pytest.approx(K1, rel=1e-9)
    assert d.rmse < 1e-9
    assert d.n == 20 and d.set_speed_range_rpm == (1800.0, 2600.0)
    # 60 - 12 x 2.0 = 36 rpm/kW at 2000 rpm; outside the fitted settings the nearest setting's slope
    assert_allclose(governor.droop_slope([2000.0, 1000.0, 3000.0], d), [36.0, 60 - 12 * 1.8, 60 - 12 * 2.6], rtol=1e-9)


def test_droop_fit_needs_two_settings():
    with pytest.raises(InputError, match=r"column 'set_engine_speed_rpm': cannot fit governor droop from 5 samples at "
                                         r"1 lever setting\(s\)"):
        governor.fit_governor_droop([2000.0] * 5, [1950.0] * 5, [1, 2, 3, 4, 5])


@pytest.fixture(scope="module")
def droop(ds):
    h = ds.hydraulic
    return governor.fit_governor_droop(h["set_engine_speed_rpm"], h["engine_speed_rpm"], h["engine_power_kw"])


def test_default_droop_drops_speed_under_load(droop):
    assert droop.n == 9
    assert governor.droop_slope(2000.0, droop) > 0


@pytest.mark.parametrize("which", ["synthetic", "default"])
def test_simulate_at_set_speed_solves_droop_equation(cal, droop, which):
    d = governor.fit_governor_droop(*synthetic_droop_samples()) if which == "synthetic" else droop
    s = np.linspace(1800, 2600, 9)[:, None]
    x = np.linspace(0.1, 0.9, 5)[None, :]
    r = governor.simulate_at_set_speed(s, x, cal, d)
    k = governor.droop_slope(s, d)
    assert_allclose(r.engine_speed_rpm, s - k * r.engine_power_kw, rtol=0, atol=1e-6)
    assert np.all(r.engine_speed_rpm <= s)
    # and the result is the simulation at that actual speed
    direct = simulate(r.engine_speed_rpm, x, cal)
    assert_allclose(r.fuel_rate_kg_per_h, direct.fuel_rate_kg_per_h, rtol=1e-12)


def test_zero_load_runs_at_set_speed(cal):
    d = governor.fit_governor_droop(*synthetic_droop_samples())
    s = np.array([1800.0, 2200.0, 2600.0])
    r = governor.simulate_at_set_speed(s, 0.0, cal, d, Scenario(driving_only=True))
    assert_allclose(r.engine_power_kw, 0.0, atol=1e-12)
    assert_allclose(r.engine_speed_rpm, s, rtol=0, atol=1e-12)


def test_fuel_optimal_set_speed_within_range(cal, droop):
    v = np.array([0.15, 0.3, 0.5])
    table = analysis.fuel_optimal_set_speed(v, cal, droop, set_speed_range_rpm=(1700.0, 2600.0), set_speed_step_rpm=50.0)
    assert table["feasible"].all()
    assert table["set_engine_speed_rpm"].between(1700, 2600).all()
    assert (table["set_engine_speed_rpm"] % 50 == 0).all()
    assert (table["engine_speed_rpm"] <= table["set_engine_speed_rpm"]).all()
    # brute force over the same settings
    settings_ = np.arange(1700.0, 2600.0 + 1, 50.0)
    for i, speed in enumerate(v):
        sim = governor.simulate_at_set_speed_and_travel_speed(settings_, speed, cal, droop)
        best = np.min(np.where(sim.feasible, sim.fuel_rate_kg_per_h, np.inf))
        assert table["fuel_rate_kg_per_h"].iloc[i] == pytest.approx(best, rel=1e-12)


def test_fuel_optimal_set_speed_rejects_bad_range(cal, droop):
    with pytest.raises(InputError, match=r"engine speed range 2600.0-1700.0 rpm with step 1.0 is not usable"):
        analysis.fuel_optimal_set_speed([0.3], cal, droop, set_speed_range_rpm=(2600.0, 1700.0))


# --------------------------------------------------------------------------------------------------------------
# Duty cycles
# --------------------------------------------------------------------------------------------------------------

SEGMENTS = pd.DataFrame({"engine_speed_rpm": [2000.0, 2600.0, 2300.0], "travel_speed_m_per_s": [0.3, 0.45, 1.2],
                         "duration_s": [600.0, 1200.0, 300.0]})


def test_constant_segments_fuel_by_hand(cal):
    r = evaluate_segments(SEGMENTS, cal)
    rates = simulate_at_travel_speed(SEGMENTS["engine_speed_rpm"].to_numpy(), SEGMENTS["travel_speed_m_per_s"].to_numpy(),
                                     cal).fuel_rate_kg_per_h
    assert_allclose(r.samples["fuel_kg"], rates * SEGMENTS["duration_s"] / 3600, rtol=1e-12)
    assert r.simulated_fuel_kg == pytest.approx(rates[0] / 6 + rates[1] / 3 + rates[2] / 12, rel=1e-12)  # 600, 1200, 300 s
    assert r.duration_s == 2100.0
    assert r.distance_m == pytest.approx(0.3 * 600 + 0.45 * 1200 + 1.2 * 300, rel=1e-12)  # 1080 m
    assert r.measured_fuel_kg is None and r.fuel_error_pct is None
    # 1.2 m/s at 2300 rpm needs x = 1.2 / (0.9 x 2300 / 2600) = 1.51: flagged, its 300 s counted, not hidden
    assert list(r.samples["feasible"]) == [True, True, False]
    assert r.infeasible_time_s == 300.0


def test_segment_pump_pressure(cal):
    seg = SEGMENTS.iloc[:2].assign(pump_pressure_bar=[120.0, 180.0])
    r = evaluate_segments(seg, cal)
    q = flow_at(cal, seg["engine_speed_rpm"].to_numpy())
    assert_allclose(r.samples["hydraulic_power_kw"], [120.0 * q[0] / 600, 180.0 * q[1] / 600], rtol=1e-12)


def test_constant_series_equals_segment(cal):
    t = np.arange(0.0, 601.0, 10.0)
    series = evaluate_duty_cycle(t, np.full(t.size, 2000.0), np.full(t.size, 0.3), cal)
    seg = evaluate_segments(SEGMENTS.iloc[:1], cal)
    assert series.simulated_fuel_kg == pytest.approx(seg.simulated_fuel_kg, rel=1e-12)
    assert series.duration_s == seg.duration_s == 600.0
    assert series.distance_m == pytest.approx(180.0, rel=1e-12)
    assert series.infeasible_time_s == 0.0
    assert len(series.samples) == t.size and "time_s" in series.samples


def test_measured_fuel_integral(cal):
    t = np.array([0.0, 1800.0, 3600.0])
    measured = np.array([3.0, 4.0, 5.0])  # linear ramp: mean 4 kg/h over one hour = 4 kg
    r = evaluate_duty_cycle(t, [2300.0] * 3, [0.3] * 3, cal, measured_fuel_rate_kg_per_h=measured)
    assert r.measured_fuel_kg == pytest.approx(4.0, rel=1e-12)
    rate = scalar(simulate_at_travel_speed(2300.0, 0.3, cal).fuel_rate_kg_per_h)
    assert r.simulated_fuel_kg == pytest.approx(rate, rel=1e-12)  # constant rate for one hour
    assert r.fuel_error_pct == pytest.approx(100 * (rate - 4.0) / 4.0, rel=1e-12)
    assert_allclose(r.samples["measured_fuel_rate_kg_per_h"], measured)


def test_duty_cycle_pressure_series(cal):
    t = np.array([0.0, 60.0])
    r = evaluate_duty_cycle(t, [2600.0, 2600.0], [0.3, 0.3], cal, pump_pressure_bar=[100.0, 200.0])
    q = flow_at(cal, 2600.0)
    assert_allclose(r.samples["hydraulic_power_kw"], [100 * q / 600, 200 * q / 600], rtol=1e-12)


def test_infeasible_time_never_exceeds_duration(cal):
    r = evaluate_duty_cycle([0.0, 10.0], [2600.0, 2600.0], [2.0, 2.0], cal)  # 2 m/s needs more than full displacement
    assert not r.samples["feasible"].any()
    assert r.infeasible_time_s == pytest.approx(r.duration_s)


@pytest.mark.parametrize("column, values, match", [
    ("duration_s", [600.0, -5.0, 300.0], r"column 'duration_s', row 2: segment value is not a positive number"),
    ("duration_s", [0.0, 5.0, 300.0], r"column 'duration_s', row 1:"),
    ("engine_speed_rpm", [2000.0, float("nan"), 2300.0], r"column 'engine_speed_rpm', row 2:"),
    ("travel_speed_m_per_s", [0.3, -0.1, -0.2], r"column 'travel_speed_m_per_s', rows 2, 3:"),
    ("duration_s", ["600", "ten", "300"], r"column 'duration_s', row 2:"),
])
def test_bad_segments_rejected_naming_the_row(cal, column, values, match):
    bad = SEGMENTS.copy()
    bad[column] = values
    with pytest.raises(InputError, match=match):
        evaluate_segments(bad, cal)


def test_segments_missing_column(cal):
    with pytest.raises(InputError, match=r"duty-cycle segments lack duration_s"):
        evaluate_segments(SEGMENTS.drop(columns="duration_s"), cal)


def test_duty_cycle_time_must_increase(cal):
    with pytest.raises(InputError, match=r"column 'time_s': duty-cycle time must hold two or more strictly increasing"):
        evaluate_duty_cycle([0.0, 10.0, 10.0], [2000.0] * 3, [0.3] * 3, cal)


def test_asabe_fuel_map_by_hand_and_masked_where_infeasible(cal):
    from collector_model.studies.analysis import simulate_map
    from collector_model.studies.comparison import asabe_fuel_map

    r = simulate_map(np.array([2000.0, 2600.0, 2900.0]), np.array([0.5, 1.2]), cal)
    fuel = asabe_fuel_map(r, 25.4, 2600.0, 0.835)
    p = float(r.engine_power_kw[0, 0])
    x = p / 25.4
    by_hand = (0.22 * x + 0.096) * 25.4 * (1 - (2000 / 2600 - 1) * (0.45 * x - 0.877)) * 0.835
    assert fuel[0, 0] == pytest.approx(by_hand, rel=1e-12)
    assert np.isnan(fuel[:, 1]).all()  # displacement above 1
    assert np.isnan(fuel[2]).all()  # engine speed outside the full-load curve

"""Tests of collector_model.model.hydraulics: hydraulic power, gear pump flow, hydraulic efficiency."""

import csv
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from collector_model.errors import InputError
from collector_model.identify.steps import identify_hydraulic_efficiency, identify_volumetric_efficiency
from collector_model.inputs.spec import DATA_DIR, MachineSpec
from collector_model.model import engine, hydraulics


def read_csv(name):
    with open(DATA_DIR / name, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {k: [r[k] for r in rows] for k in rows[0]}


def floats(table, column):
    return np.array([float(v) for v in table[column]])


@pytest.fixture(scope="module")
def field():
    return read_csv("field_tests.csv")


@pytest.fixture(scope="module")
def table6():
    return read_csv("hydraulic_tests.csv")


def test_hydraulic_power_hand_computed():
    # Table A1 row 1: 145 bar * 17.7 L/min / 600 = 4.2775 kW (published 4.27)
    assert hydraulics.hydraulic_power(145.0, 17.7) == pytest.approx(145.0 * 17.7 / 600)
    assert hydraulics.hydraulic_power(145.0, 17.7) == pytest.approx(4.27, abs=0.01)
    # 600 bar L/min is 1 kW: 1 bar = 1e5 Pa, 1 L/min = 1e-3/60 m3/s
    assert hydraulics.hydraulic_power(600.0, 1.0) == pytest.approx(1e5 * 600 * 1e-3 / 60 / 1000)


def test_hydraulic_power_reproduces_table_a1(field):
    # each row's published hydraulic power from its (rounded) pressure and flow
    p_h = hydraulics.hydraulic_power(floats(field, "pump_pressure_bar"), floats(field, "pump_flow_l_per_min"))
    assert_allclose(p_h, floats(field, "hydraulic_power_kw"), atol=0.025)


def test_hydraulic_power_broadcasts():
    p = np.array([100.0, 150.0])
    q = np.array([10.0, 20.0, 30.0])
    grid = hydraulics.hydraulic_power(p[:, None], q[None, :])
    assert grid.shape == (2, 3)
    assert grid[1, 2] == hydraulics.hydraulic_power(150.0, 30.0) == pytest.approx(7.5)
    assert_allclose(grid[0], hydraulics.hydraulic_power(100.0, q), rtol=0, atol=0)


def test_theoretical_pump_flow_hand_computed():
    # 14 cm3/rev * (1831 rpm * 21/30) / 1000 = 17.944 L/min at the pump
    assert hydraulics.theoretical_pump_flow(1831.0, 14.0, 0.7) == pytest.approx(14 * 1831 * 0.7 / 1000)
    assert hydraulics.pump_flow(1831.0, 14.0, 0.7, 0.99) == pytest.approx(0.99 * 17.9438)


def test_fit_volumetric_efficiency_hand_computed():
    # q_th = [10, 20] at 1000 / 2000 rpm with 1e-2 L/rev: eta = (10*9 + 20*19) / (10^2 + 20^2) = 470 / 500
    fit = hydraulics.fit_volumetric_efficiency([1000.0, 2000.0], [9.0, 19.0], 10.0, 1.0)
    assert fit.volumetric_efficiency == pytest.approx(470 / 500)
    # residuals 9 - 9.4 = -0.4 and 19 - 18.8 = 0.2 L/min; the flows' spread about their mean 14 is 2 x 25
    assert fit.n == 2 and fit.rmse == pytest.approx(np.sqrt((0.4**2 + 0.2**2) / 2))
    assert fit.r2 == pytest.approx(1 - (0.4**2 + 0.2**2) / 50)


def test_fit_volumetric_efficiency_round_trip():
    n = np.linspace(1700, 2600, 10)
    q = hydraulics.pump_flow(n, 14.0, 0.7, 0.953)
    fit = hydraulics.fit_volumetric_efficiency(n, q, 14.0, 0.7)
    assert fit.volumetric_efficiency == pytest.approx(0.953, rel=1e-12)
    assert fit.rmse < 1e-12 and fit.r2 == pytest.approx(1.0) and fit.n == 10


def test_field_flows_imply_pump_at_0p7_engine_speed(field):
    # docs/model.md: pump speed = 0.7 x engine speed; the field flows then give eta_v close to 0.99
    eta = hydraulics.fit_volumetric_efficiency(floats(field, "engine_speed_rpm"), floats(field, "pump_flow_l_per_min"),
                                               14.0, 21 / 30).volumetric_efficiency
    assert 0.98 < eta < 1.0


def test_identification_refuses_impossible_flow():
    # flows twice the geometric flow: eta_v = 2; the model's fit reports it, identification refuses it
    assert hydraulics.fit_volumetric_efficiency([2000.0, 2500.0], [39.2, 49.0], 14.0, 0.7).volumetric_efficiency == (
        pytest.approx(2.0))
    flows = {"engine_speed_rpm": np.array([2000.0, 2500.0]), "pump_flow_l_per_min": np.array([39.2, 49.0])}
    with pytest.raises(InputError, match=r"file 'f.csv', column 'pump_flow_l_per_min': .*volumetric efficiency of "
                                         r"2\.000 with the pump of the machine specification \(14 cm3/rev"):
        identify_volumetric_efficiency(flows, _pump(0.7), {"field": "f.csv"})
    assert identify_volumetric_efficiency(flows, _pump(0.7), {}, check=False).value.volumetric_efficiency > 1


def _pump(ratio):
    return replace(MachineSpec.from_toml(), pump_displacement_cc_per_rev=14.0, pump_speed_ratio=ratio)


def test_volumetric_efficiency_above_one_or_of_the_wrong_pulley_is_refused(field):
    n, q = floats(field, "engine_speed_rpm"), floats(field, "pump_flow_l_per_min")
    above = {"engine_speed_rpm": n, "pump_flow_l_per_min": hydraulics.pump_flow(n, 14.0, 0.7, 1.05)}
    with pytest.raises(InputError, match=r"volumetric efficiency of 1\.050 .*expected 0\.6 to 1"):
        identify_volumetric_efficiency(above, _pump(0.7), {})
    # pump speed read as 30/21 of engine speed instead of 21/30: eta_v = 0.994 x 0.49
    with pytest.raises(InputError, match=r"volumetric efficiency of 0\.487 .*pulley ratio"):
        identify_volumetric_efficiency({"engine_speed_rpm": n, "pump_flow_l_per_min": q}, _pump(30 / 21), {})


def test_hydraulic_efficiency_hand_computed():
    # Table 6 row 1: 3.07 kW / 4.30 kW = 0.714 (published 0.715)
    assert hydraulics.hydraulic_efficiency(3.07, 4.30) == pytest.approx(3.07 / 4.30)


def test_fit_hydraulic_efficiency_mean_and_std():
    fit = hydraulics.fit_hydraulic_efficiency([0.7, 0.72, 0.74], [1.0, 1.0, 1.0])
    assert fit.mean == pytest.approx(0.72)
    # sample sd of (-0.02, 0, 0.02): sqrt(0.0008 / 2) = 0.02
    assert fit.std == pytest.approx(0.02)
    assert_allclose(fit.per_test, [0.7, 0.72, 0.74])
    # the mean gives back 0.72 kW for each test: residuals -0.02, 0, 0.02 kW of a spread 0.0008 kW2, so R2 = 0
    assert fit.n == 3 and fit.rmse == pytest.approx(np.sqrt(0.0008 / 3)) and fit.r2 == pytest.approx(0.0, abs=1e-12)
    assert hydraulics.fit_hydraulic_efficiency([0.5], [1.0]).std == 0.0


def test_table6_with_published_engine_power_gives_0p72(table6):
    p_h, p_e = floats(table6, "hydraulic_power_kw"), floats(table6, "engine_power_kw")
    fit = hydraulics.fit_hydraulic_efficiency(p_h, p_e)
    assert fit.mean == pytest.approx(np.mean(p_h / p_e))
    assert fit.mean == pytest.approx(0.72, abs=0.005)
    # the published per-test efficiencies agree up to the rounding of the 2-decimal powers
    # (worst: 1.79 / 2.50 = 0.716 against a published 0.719)
    assert_allclose(fit.per_test, floats(table6, "hydraulic_efficiency"), atol=0.0035)


def test_table6_fuel_with_table_a1_willans_line_is_impossible(field, table6):
    # docs/model.md: Table 6 and Table A1 imply different Willans lines; Table A1's line applied to Table 6's
    # fuel gives engine powers too low (some negative) for the hydraulic power measured.
    line = engine.fit_willans_line(floats(field, "engine_speed_rpm"), floats(field, "engine_power_kw"),
                                   floats(field, "fuel_rate_kg_per_h"))
    p_e = engine.engine_power_from_fuel(floats(table6, "engine_speed_rpm"), floats(table6, "fuel_rate_kg_per_h"), line)
    eta = floats(table6, "hydraulic_power_kw") / p_e
    assert np.all((eta > 1) | (eta < 0))
    with pytest.raises(InputError, match=r"file 'Table 6', column 'engine_power_kw', rows 1, 2, 3, 4, 5, 6, 7, 8, 9: "
                                         r"hydraulic efficiency P_h / P_e is impossible"):
        _identify_eta_h(floats(table6, "hydraulic_power_kw"), p_e, "Table 6")


def test_table6_implies_its_own_willans_line(table6, field):
    # docs/model.md: Table 6 fits fuel ~ -0.04 + 0.000369 N + 0.226 P_e; Table A1's intercept is ~0.7 kg/h higher
    n, p = floats(table6, "engine_speed_rpm"), floats(table6, "engine_power_kw")
    design = np.column_stack([np.ones_like(n), n, p])
    coef, *_ = np.linalg.lstsq(design, floats(table6, "fuel_rate_kg_per_h"), rcond=None)
    assert np.all(np.abs(coef - [-0.04, 0.000369, 0.226]) <= [0.005, 0.000005, 0.001])
    line = engine.fit_willans_line(floats(field, "engine_speed_rpm"), floats(field, "engine_power_kw"),
                                   floats(field, "fuel_rate_kg_per_h"))
    speeds = np.array([1900.0, 2250.0, 2600.0])
    gap = engine.no_load_fuel_rate(speeds, line.no_load) - (coef[0] + coef[1] * speeds)
    assert np.all((gap > 0.6) & (gap < 0.8))


def test_fit_hydraulic_efficiency_names_impossible_rows():
    with pytest.raises(InputError, match=r"file 'hyd.csv', column 'engine_power_kw', rows 2, 4: "
                                         r"hydraulic efficiency P_h / P_e is impossible \(1\.250, -1\.000\)"):
        _identify_eta_h([1.0, 1.25, 1.0, 1.0], [2.0, 1.0, 2.0, -1.0], "hyd.csv")
    with np.errstate(divide="ignore"), pytest.raises(InputError, match=r"row 1: .*impossible \(inf\)"):
        _identify_eta_h([1.0, 1.0], [0.0, 2.0])
    # the model's fit reports them; only identification refuses
    assert hydraulics.fit_hydraulic_efficiency([1.0, 1.25], [2.0, 1.0]).per_test == (0.5, 1.25)


def _identify_eta_h(hydraulic_power_kw, engine_power_kw, file=None):
    columns = {"hydraulic_power_kw": np.asarray(hydraulic_power_kw, dtype=float),
               "engine_power_kw": np.asarray(engine_power_kw, dtype=float)}
    return identify_hydraulic_efficiency(columns, None, "given", {"hydraulic": file} if file else {})

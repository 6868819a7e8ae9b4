"""Tests of collector_model.model.driving: HST kinematics, sprocket power, HST efficiency curve and its fit."""

import csv
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from collector_model.errors import InputError
from collector_model.inputs.spec import DATA_DIR
from collector_model.model import driving, engine
from collector_model.model.shaft import shaft_power, shaft_torque


@pytest.fixture(scope="module")
def field():
    with open(DATA_DIR / "field_tests.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "field"}


@pytest.fixture
def curve():
    return driving.HstEfficiencyCurve((0.0, 0.25, 0.5, 0.75, 1.0), (0.3, 0.55, 0.78, 0.84, 0.78))


def test_max_travel_speed_hand_computed():
    # 0.9 m/s at 2600 rpm scales with engine speed: 0.45 m/s at 1300 rpm
    assert driving.max_travel_speed(1300.0, 0.9, 2600.0) == pytest.approx(0.45)
    assert driving.max_travel_speed(2600.0, 0.9, 2600.0) == pytest.approx(0.9)


def test_displacement_ratio_hand_computed():
    # Table A1 row 1: x = 0.116 / (0.9 * 1831 / 2600) = 0.183 (docs/model.md: "18 % displacement")
    x = driving.displacement_ratio_from_travel_speed(0.116, 1831.0, 0.9, 2600.0)
    assert x == pytest.approx(0.116 / (0.9 * 1831 / 2600))
    assert x == pytest.approx(0.18, abs=0.005)
    assert driving.travel_speed_from_displacement_ratio(1.0, 2600.0, 0.9, 2600.0) == pytest.approx(0.9)
    assert driving.travel_speed_from_displacement_ratio(0.5, 2000.0, 1.5, 2500.0) == pytest.approx(0.5 * 1.5 * 2000 / 2500)


@given(st.floats(0, 1), st.floats(1000, 2800))
def test_displacement_and_travel_speed_are_inverse(x, n):
    v = driving.travel_speed_from_displacement_ratio(x, n, 0.9, 2600.0)
    assert driving.displacement_ratio_from_travel_speed(v, n, 0.9, 2600.0) == pytest.approx(x, abs=1e-12)


def test_kinematics_broadcast():
    n = np.array([1700.0, 2200.0, 2600.0])
    x = np.linspace(0, 1, 5)
    grid = driving.travel_speed_from_displacement_ratio(x[None, :], n[:, None], 0.9, 2600.0)
    assert grid.shape == (3, 5)
    for i in range(3):
        assert_allclose(grid[i], driving.travel_speed_from_displacement_ratio(x, n[i], 0.9, 2600.0), rtol=0, atol=0)
        for j in range(5):
            assert driving.travel_speed_from_displacement_ratio(float(x[j]), float(n[i]), 0.9, 2600.0) == grid[i, j]


def test_sprocket_speed_hand_computed():
    # 60 * 0.116 m/s / (pi * 0.191 m) = 11.6 rpm (Table A1 row 1)
    assert driving.sprocket_speed_from_travel_speed(0.116, 191.0) == pytest.approx(60 * 0.116 / (math.pi * 0.191))
    assert driving.sprocket_speed_from_travel_speed(0.116, 191.0) == pytest.approx(11.6, abs=0.005)


def test_sprocket_speed_reproduces_table_a1(field):
    # the published sprocket speeds follow from travel speed and the 191 mm pitch diameter
    n_d = driving.sprocket_speed_from_travel_speed(field["travel_speed_m_per_s"], 191.0)
    assert_allclose(n_d, field["sprocket_speed_rpm"], atol=0.005)


def test_driving_power_hand_computed():
    # 2 pi * 711 N m * 11.6 rpm / 60000 = 0.864 kW (Table A1 row 1: 0.86)
    assert driving.driving_power(711.0, 11.6) == pytest.approx(2 * math.pi * 711 * 11.6 / 60000)
    assert driving.driving_power(711.0, 11.6) == pytest.approx(0.86, abs=0.005)


def test_driving_power_reproduces_table_a1(field):
    p_d = driving.driving_power(field["sprocket_torque_nm"], field["sprocket_speed_rpm"])
    assert_allclose(p_d, field["driving_power_kw"], atol=0.007)


def test_sprocket_torque_coulomb_model():
    # article: mu m g r = 0.228 * 3320 kg * 9.81 m/s2 * 0.0955 m = 709 N m
    assert driving.sprocket_torque(0.228, 3320.0, 95.5, 9.81) == pytest.approx(0.228 * 3320 * 9.81 * 0.0955)
    assert driving.sprocket_torque(0.228, 3320.0, 95.5) == pytest.approx(0.228 * 3320 * 9.80665 * 0.0955)
    assert driving.sprocket_torque(0.228, 3320.0, 95.5) == pytest.approx(709.0, abs=0.5)
    assert_allclose(driving.sprocket_torque(np.array([0.1, 0.2]), 1000.0, 100.0, 10.0), [100.0, 200.0])


def test_field_hst_efficiency_hand_computed():
    # docs/model.md, Table A1 row 1: 4.27 / 0.72 + 0.86 / eta_d = 7.87 -> eta_d = 0.86 / (7.87 - 4.27 / 0.72) = 0.443
    eta = driving.field_hst_efficiency(0.86, 7.87, 4.27, 0.72)
    assert eta == pytest.approx(0.86 / (7.87 - 4.27 / 0.72))
    assert eta == pytest.approx(0.44, abs=0.005)


def test_hst_curve_through_table_and_scaled(curve):
    x = np.asarray(curve.displacement_ratio)
    assert_allclose(curve.reference(x), curve.reference_efficiency, rtol=1e-12)
    scaled = driving.HstEfficiencyCurve(curve.displacement_ratio, curve.reference_efficiency, 0.9)
    assert_allclose(scaled(x), 0.9 * np.asarray(curve.reference_efficiency), rtol=1e-12)
    assert scaled(0.3) == pytest.approx(0.9 * curve.reference(0.3))
    assert isinstance(curve(0.3), float)


def test_hst_curve_is_nan_outside_table(curve):
    assert np.isnan(curve(-0.01))
    assert np.isnan(curve(1.01))
    short = driving.HstEfficiencyCurve((0.1, 0.5), (0.4, 0.8))
    assert np.all(np.isnan(short(np.array([0.05, 0.6]))))


def test_hst_curve_rejects_bad_tables():
    with pytest.raises(InputError, match="column 'displacement_ratio'.*strictly increasing"):
        driving.HstEfficiencyCurve((0.0, 0.5, 0.5), (0.3, 0.7, 0.8))
    with pytest.raises(InputError, match=r"column 'efficiency', rows 2, 3: HST reference efficiency must lie in \(0, 1\]"):
        driving.HstEfficiencyCurve((0.0, 0.5, 1.0), (0.3, 1.2, 0.0))
    with pytest.raises(InputError, match="2 efficiencies for 3 ratios"):
        driving.HstEfficiencyCurve((0.0, 0.5, 1.0), (0.3, 0.7))


def test_fit_hst_correction_factor_round_trip(curve):
    x = np.linspace(0.1, 0.6, 12)
    fit = driving.fit_hst_correction_factor(x, 0.923 * curve.reference(x), curve)
    assert fit.correction_factor == pytest.approx(0.923, rel=1e-12)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.rmse < 1e-12
    assert_allclose(fit.residuals, 0.0, atol=1e-12)


def test_fit_hst_correction_factor_hand_computed(curve):
    # reference 0.55 and 0.78 at x = 0.25, 0.5; field 0.5 and 0.75
    # s = (0.55 * 0.5 + 0.78 * 0.75) / (0.55^2 + 0.78^2)
    fit = driving.fit_hst_correction_factor([0.25, 0.5], [0.5, 0.75], curve)
    s = (0.55 * 0.5 + 0.78 * 0.75) / (0.55**2 + 0.78**2)
    assert fit.correction_factor == pytest.approx(s)
    res = np.array([0.5 - s * 0.55, 0.75 - s * 0.78])
    assert_allclose(fit.residuals, res)
    assert fit.rmse == pytest.approx(math.sqrt(np.mean(res**2)))
    assert fit.r2 == pytest.approx(1 - np.sum(res**2) / (2 * 0.125**2))


def test_fit_hst_correction_factor_ignores_the_curves_own_factor(curve):
    x = np.array([0.2, 0.4])
    scaled = driving.HstEfficiencyCurve(curve.displacement_ratio, curve.reference_efficiency, 0.5)
    y = 0.8 * curve.reference(x)
    assert driving.fit_hst_correction_factor(x, y, scaled).correction_factor == pytest.approx(0.8)


def test_fit_hst_correction_factor_names_points_outside_curve():
    short = driving.HstEfficiencyCurve((0.1, 0.5), (0.4, 0.8))
    with pytest.raises(InputError, match=r"rows 1, 3: field displacement ratio lies outside the HST reference curve"):
        driving.fit_hst_correction_factor([0.05, 0.3, 0.7], [0.3, 0.5, 0.7], short)


def test_every_shaft_power_is_the_one_conversion():
    # 100 N m at 3000 rpm: 2 pi 3000 / 60 rad/s x 100 N m = 31.416 kW, whichever shaft
    assert shaft_power(100.0, 3000.0) == pytest.approx(2 * math.pi * 3000 / 60 * 100 / 1000)
    assert driving.driving_power(100.0, 3000.0) == shaft_power(100.0, 3000.0)
    assert shaft_torque(shaft_power(100.0, 3000.0), 3000.0) == pytest.approx(100.0)
    curve = engine.FullLoadCurve.from_table([1000.0, 3000.0], [250.0, 260.0], power_kw=[10.0, 31.416])
    assert engine.full_load_power(3000.0, curve) == pytest.approx(31.416)

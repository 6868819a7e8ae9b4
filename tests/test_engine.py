"""Tests of collector_model.model.engine: Willans line, no-load line, full-load curve."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from collector_model.errors import InputError
from collector_model.model import engine

# A synthetic Willans line with round coefficients (polynomials in N / 1000 rpm).
A0, A1 = 0.42, 0.49  # no-load fuel [kg/h] and its slope [kg/h per krpm]
B_COEFFS = (0.45, -0.187, 0.0455)  # Willans slope B(N) [kg/kWh]


@pytest.fixture
def line():
    return engine.WillansLine(engine.NoLoadFuelLine(A0, A1), B_COEFFS)


@pytest.fixture
def curve():
    # the study engine's reconstructed full-load curve (data/engine_full_load_reconstructed.csv)
    return engine.FullLoadCurve(
        (1000.0, 1200.0, 1400.0, 1600.0, 1700.0, 1800.0, 2000.0, 2200.0, 2400.0, 2600.0, 2800.0),
        (92.0, 97.0, 101.5, 104.4, 105.0, 104.7, 103.0, 100.3, 97.0, 93.3, 89.0),
        (403.22, 374.11, 352.01, 336.41, 330.93, 327.09, 323.18, 323.92, 329.0, 338.31, 352.01),
    )


def synthetic_samples(seed=0, size=40):
    rng = np.random.default_rng(seed)
    n = rng.uniform(1700, 2700, size)
    p = rng.uniform(2, 20, size)
    k = n / 1000
    fuel = A0 + A1 * k + p * (B_COEFFS[0] + B_COEFFS[1] * k + B_COEFFS[2] * k**2)
    return n, p, fuel


def test_no_load_fuel_rate_hand_computed():
    line = engine.NoLoadFuelLine(0.42, 0.49)
    # 0.42 + 0.49 * 2.0 = 1.40 kg/h at 2000 rpm
    assert engine.no_load_fuel_rate(2000.0, line) == pytest.approx(1.40)
    assert_allclose(engine.no_load_fuel_rate([1000.0, 3000.0], line), [0.42 + 0.49, 0.42 + 0.49 * 3])


def test_fuel_rate_hand_computed(line):
    # Q_a = 0.42 + 0.49 * 2 = 1.40;  B = 0.45 - 0.187 * 2 + 0.0455 * 4 = 0.258;  fuel = 1.40 + 0.258 * 10
    assert engine.willans_slope(2000.0, line) == pytest.approx(0.258)
    assert engine.fuel_rate(2000.0, 10.0, line) == pytest.approx(3.98)
    # zero power: fuel is the no-load fuel rate
    assert engine.fuel_rate(2000.0, 0.0, line) == pytest.approx(1.40)


def test_engine_power_from_fuel_hand_computed(line):
    # (3.98 - 1.40) / 0.258 = 10 kW
    assert engine.engine_power_from_fuel(2000.0, 3.98, line) == pytest.approx(10.0)


@settings(max_examples=200, deadline=None)
@given(st.floats(1000, 2800), st.floats(0, 30))
def test_engine_power_from_fuel_inverts_fuel_rate(speed, power):
    line = engine.WillansLine(engine.NoLoadFuelLine(A0, A1), B_COEFFS)
    fuel = engine.fuel_rate(speed, power, line)
    assert engine.engine_power_from_fuel(speed, fuel, line) == pytest.approx(power, rel=1e-12, abs=1e-12)


def test_fuel_rate_broadcasts(line):
    speeds = np.array([1700.0, 2100.0, 2600.0])
    powers = np.array([0.0, 5.0, 12.5, 25.0])
    grid = engine.fuel_rate(speeds[:, None], powers[None, :], line)
    assert grid.shape == (3, 4)
    for i, n in enumerate(speeds):
        row = engine.fuel_rate(n, powers, line)
        assert_allclose(grid[i], row, rtol=0, atol=0)
        for j, p in enumerate(powers):
            assert engine.fuel_rate(float(n), float(p), line) == grid[i, j]


def test_fuel_rate_overwriting_the_power_gives_the_same_values_in_it(line):
    speeds = np.array([1700.0, 2100.0, 2600.0])[:, None]
    powers = np.broadcast_to(np.array([0.0, 5.0, 12.5, 25.0]), (3, 4)).copy()
    expected = engine.fuel_rate(speeds, powers, line)
    fuel = engine.fuel_rate(speeds, powers, line, overwrite_power=True)
    assert fuel is powers
    assert np.array_equal(fuel, expected)  # the same two roundings, bit for bit
    assert fuel[0, 1] == pytest.approx(A0 + A1 * 1.7 + 5.0 * (B_COEFFS[0] + B_COEFFS[1] * 1.7 + B_COEFFS[2] * 1.7**2))


@pytest.mark.parametrize("powers", [
    np.array([0.0, 5.0, 12.5, 25.0]),  # smaller than the result (3 x 4)
    np.broadcast_to(np.array([0.0, 5.0, 12.5, 25.0]), (3, 4)),  # read-only
    np.broadcast_to(np.array([0, 5, 12, 25]), (3, 4)).copy(),  # integers
    [[0.0, 5.0, 12.5, 25.0]] * 3,  # not an array
], ids=["smaller", "read-only", "integer", "list"])
def test_fuel_rate_leaves_a_power_it_cannot_hold_the_result_in_unchanged(line, powers):
    speeds = np.array([1700.0, 2100.0, 2600.0])[:, None]
    before = np.array(powers, copy=True)
    fuel = engine.fuel_rate(speeds, powers, line, overwrite_power=True)
    assert fuel.shape == (3, 4) and fuel.dtype == np.float64
    assert np.array_equal(fuel, engine.fuel_rate(speeds, before, line))
    assert np.array_equal(np.asarray(powers), before)


def test_fit_no_load_fuel_line_recovers_exact_line():
    n = np.array([1000.0, 1500.0, 2000.0, 2800.0])
    q = 0.3 + 0.5 * n / 1000
    fit = engine.fit_no_load_fuel_line(n, q)
    assert fit.intercept_kg_per_h == pytest.approx(0.3, abs=1e-12)
    assert fit.slope_kg_per_h_per_krpm == pytest.approx(0.5, abs=1e-12)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.n == 4


def test_fit_no_load_fuel_line_r2_by_hand():
    # points (1, 1), (2, 3), (3, 2) in krpm: least squares y = 1 + 0.5 x; SS_res = 1.5, SS_tot = 2 -> R2 = 0.25
    fit = engine.fit_no_load_fuel_line([1000.0, 2000.0, 3000.0], [1.0, 3.0, 2.0])
    assert fit.intercept_kg_per_h == pytest.approx(1.0)
    assert fit.slope_kg_per_h_per_krpm == pytest.approx(0.5)
    assert fit.r2 == pytest.approx(0.25)
    assert fit.rmse == pytest.approx(np.sqrt(1.5 / 3))  # kg/h


def test_fit_no_load_fuel_line_needs_two_speeds():
    with pytest.raises(InputError, match=r"column 'engine_speed_rpm': cannot fit the no-load fuel line: "
                                         r"engine speed takes 1 distinct value"):
        engine.fit_no_load_fuel_line([2000.0, 2000.0, 2000.0], [1.0, 1.1, 1.2])


def test_fit_willans_line_round_trip():
    n, p, fuel = synthetic_samples()
    fit = engine.fit_willans_line(n, p, fuel)
    assert fit.no_load.intercept_kg_per_h == pytest.approx(A0, abs=1e-9)
    assert fit.no_load.slope_kg_per_h_per_krpm == pytest.approx(A1, abs=1e-9)
    assert_allclose(fit.slope_coeffs_kg_per_kwh, B_COEFFS, atol=1e-9)
    assert fit.rmse < 1e-10
    assert fit.r2 == pytest.approx(1.0)
    assert fit.source == "samples"
    # fit -> model -> data
    assert_allclose(engine.fuel_rate(n, p, fit), fuel, rtol=1e-12)
    assert_allclose(engine.engine_power_from_fuel(n, fuel, fit), p, rtol=1e-9)


def test_fit_willans_line_rms_of_known_noise():
    n, p, fuel = synthetic_samples(size=400)
    noise = np.random.default_rng(1).normal(0, 0.01, n.size)
    fit = engine.fit_willans_line(n, p, fuel + noise)
    # the residual rms of a 5-parameter fit is close to (slightly below) the noise sd
    expected = math.sqrt(np.sum(noise**2) / n.size)
    assert fit.rmse <= expected
    assert fit.rmse == pytest.approx(expected, rel=0.05)


def test_fit_willans_line_needs_speed_spread():
    n, p, fuel = synthetic_samples()
    three_levels = np.resize([1800.0, 2200.0, 2600.0], n.size)
    with pytest.raises(InputError, match="3 distinct value"):
        engine.fit_willans_line(three_levels, p, fuel)
    # a linear slope needs only three levels
    fit = engine.fit_willans_line(three_levels, p, fuel, slope_degree=1)
    assert len(fit.slope_coeffs_kg_per_kwh) == 2


def test_fit_willans_line_needs_enough_samples():
    n, p, fuel = synthetic_samples(size=5)
    with pytest.raises(InputError, match="from 5 samples.*at least 6 samples"):
        engine.fit_willans_line(n, p, fuel)


def test_full_load_curve_passes_through_table(curve):
    speeds = np.asarray(curve.engine_speed_rpm)
    assert_allclose(curve.torque(speeds), curve.torque_nm, rtol=1e-12)
    assert_allclose(curve.bsfc(speeds), curve.bsfc_g_per_kwh, rtol=1e-12)


def test_full_load_curve_pchip_does_not_overshoot(curve):
    # between 1700 rpm (105 N m, the maximum) and 1800 rpm (104.7 N m) PCHIP stays within the data
    t = curve.torque(np.linspace(1700, 1800, 101))
    assert np.all(t <= 105.0 + 1e-12) and np.all(t >= 104.7 - 1e-12)


def test_full_load_curve_nan_outside_unless_extrapolating(curve):
    out = curve.torque(np.array([900.0, 2900.0]))
    assert np.all(np.isnan(out))
    assert np.all(np.isfinite(curve.torque(np.array([900.0, 2900.0]), extrapolate=True)))
    assert np.isnan(engine.full_load_power(3000.0, curve))
    assert_allclose(curve.in_range([999.0, 1000.0, 2800.0, 2801.0]), [False, True, True, False])


def test_full_load_power_hand_computed(curve):
    # rated point: 2 pi 93.3 N m 2600 rpm / 60000 = 25.403 kW (Table 2: 25.4 kW at 2600 rpm)
    assert engine.full_load_power(2600.0, curve) == pytest.approx(2 * math.pi * 93.3 * 2600 / 60000)
    assert engine.full_load_power(2600.0, curve) == pytest.approx(25.4, abs=0.01)
    # maximum torque 105 N m at 1700 rpm: 18.692 kW
    assert engine.full_load_power(1700.0, curve) == pytest.approx(18.692, abs=1e-3)
    # full-load fuel = BSFC P / 1000 = 338.31 * 25.403 / 1000
    assert engine.full_load_fuel_rate(2600.0, curve) == pytest.approx(338.31 * 2 * math.pi * 93.3 * 2600 / 60000 / 1000)


def test_load_factor_hand_computed(curve):
    p_full = 2 * math.pi * 93.3 * 2600 / 60000
    assert engine.load_factor(p_full / 2, engine.full_load_power(2600.0, curve)) == pytest.approx(0.5)
    assert engine.load_factor(p_full * 1.1, engine.full_load_power(2600.0, curve)) == pytest.approx(1.1)
    assert np.isnan(engine.load_factor(10.0, engine.full_load_power(3000.0, curve)))


def test_willans_slope_from_full_load_hand_computed(curve):
    no_load = engine.NoLoadFuelLine(0.4168, 0.4926)
    p = 2 * math.pi * 93.3 * 2600 / 60000
    q_full = 338.31 * p / 1000
    q_a = 0.4168 + 0.4926 * 2.6
    assert engine.willans_slope_from_full_load(2600.0, curve, no_load) == pytest.approx((q_full - q_a) / p)


def test_fit_willans_line_from_full_load_recovers_quadratic_slope():
    # a full-load curve whose BSFC is built from a known Willans line: B(N) is recovered exactly
    speeds = np.array([1000.0, 1400.0, 1800.0, 2200.0, 2600.0, 2800.0])
    torque = np.array([90.0, 100.0, 104.0, 100.0, 93.0, 89.0])
    p_full = 2 * np.pi * torque * speeds / 60000
    k = speeds / 1000
    fuel_full = A0 + A1 * k + p_full * (B_COEFFS[0] + B_COEFFS[1] * k + B_COEFFS[2] * k**2)
    curve = engine.FullLoadCurve.from_table(speeds, 1000 * fuel_full / p_full, torque_nm=torque)
    line = engine.fit_willans_line_from_full_load(curve, engine.NoLoadFuelLine(A0, A1))
    assert_allclose(line.slope_coeffs_kg_per_kwh, B_COEFFS, atol=1e-10)
    assert line.rmse < 1e-10 and line.r2 == pytest.approx(1.0) and line.n == speeds.size
    assert line.source == "full-load curve"
    assert line.no_load == engine.NoLoadFuelLine(A0, A1)


def test_full_load_curve_from_power_column():
    # torque = P 60000 / (2 pi N): 25.403 kW at 2600 rpm -> 93.30 N m
    c = engine.FullLoadCurve.from_table([1700.0, 2600.0], [330.93, 338.31], power_kw=[18.692, 25.403])
    assert c.torque_nm[1] == pytest.approx(25.403 * 60000 / (2 * math.pi * 2600))
    assert c.torque_nm[1] == pytest.approx(93.3, abs=0.01)
    assert c.torque_nm[0] == pytest.approx(105.0, abs=0.01)


def test_full_load_curve_needs_torque_or_power():
    with pytest.raises(InputError, match="needs a torque or a power column"):
        engine.FullLoadCurve.from_table([1700.0, 2600.0], [330.0, 338.0])


def test_full_load_curve_rejects_non_increasing_speeds():
    with pytest.raises(InputError, match="column 'engine_speed_rpm'.*strictly increasing"):
        engine.FullLoadCurve((1000.0, 2000.0, 2000.0), (90.0, 100.0, 95.0), (400.0, 330.0, 340.0))


def test_full_load_curve_names_bad_row():
    with pytest.raises(InputError, match=r"column 'torque_nm', row 2: full-load curve value is not a positive number"):
        engine.FullLoadCurve((1000.0, 2000.0, 2600.0), (90.0, -1.0, 95.0), (400.0, 330.0, 340.0))
    with pytest.raises(InputError, match=r"column 'bsfc_g_per_kwh', rows 1, 3"):
        engine.FullLoadCurve((1000.0, 2000.0, 2600.0), (90.0, 100.0, 95.0), (float("nan"), 330.0, 0.0))


def test_full_load_curve_rejects_mismatched_lengths():
    with pytest.raises(InputError, match="2 torque_nm values for 3 speeds"):
        engine.FullLoadCurve((1000.0, 2000.0, 2600.0), (90.0, 100.0), (400.0, 330.0, 340.0))


def test_indicated_efficiency_hand_computed():
    # 3.6 MJ/kWh / (0.25 kg/kWh * 42.7 MJ/kg) = 0.3372
    assert engine.indicated_efficiency(0.25) == pytest.approx(3.6 / (0.25 * 42.7))
    assert engine.indicated_efficiency(0.25, 43.0) == pytest.approx(3.6 / (0.25 * 43.0))


def test_implausible_willans_slope_band_is_inclusive():
    assert_allclose(engine.implausible_willans_slope([0.16, 0.17, 0.25, 0.32, 0.33]),
                    [True, False, False, False, True])

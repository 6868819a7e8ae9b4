"""Tests of collector_model.identify.validation: metrics, regression line and bands, validation against field data."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats as _stats

from collector_model.errors import InputError
from collector_model.identify import validation
from collector_model.metrics import fit_metrics
from collector_model.model.simulation import simulate_at_travel_speed
from collector_model.plots import validation_figure
from collector_model.workbench import state as _W

MEASURED = np.array([1.0, 2.0, 3.0, 4.0])
SIMULATED = np.array([1.1, 1.9, 3.2, 3.8])
# by hand: measured deviations (-1.5, -0.5, 0.5, 1.5), S_mm = 5; simulated deviations (-1.4, -0.6, 0.7, 1.3),
# S_ss = 4.5; S_ms = 2.1 + 0.3 + 0.35 + 1.95 = 4.7; errors sim - meas = (0.1, -0.1, 0.2, -0.2)
S_MM, S_SS, S_MS = 5.0, 4.5, 4.7


@pytest.fixture(scope="module")
def field(ds):
    return ds.field


def test_metrics_hand_computed():
    m = fit_metrics(MEASURED, SIMULATED)
    assert m["n"] == 4
    assert m["r2"] == pytest.approx(S_MS**2 / (S_MM * S_SS))  # 22.09 / 22.5 = 0.98178
    assert m["r2_cod"] == pytest.approx(1 - 0.1 / 5)  # SS_res = 0.01 + 0.01 + 0.04 + 0.04
    assert m["mape_pct"] == pytest.approx(100 * (0.1 / 1 + 0.1 / 2 + 0.2 / 3 + 0.2 / 4) / 4)  # 6.667 %
    assert m["rmse"] == pytest.approx(math.sqrt(0.1 / 4))
    assert m["bias"] == pytest.approx(0.0, abs=1e-15)


def test_bias_and_the_two_r2():
    # a constant offset keeps the squared correlation at 1 but not the coefficient of determination
    m = fit_metrics(MEASURED, MEASURED + 0.5)
    assert m["bias"] == pytest.approx(0.5)
    assert m["r2"] == pytest.approx(1.0)
    assert m["r2_cod"] == pytest.approx(1 - 4 * 0.25 / 5)
    assert m["rmse"] == pytest.approx(0.5)
    assert m["mape_pct"] == pytest.approx(100 * np.mean(0.5 / MEASURED))


def test_mape_uses_absolute_measured():
    assert fit_metrics([-2.0, 4.0], [-1.0, 5.0])["mape_pct"] == pytest.approx(100 * (0.5 + 0.25) / 2)


def test_regression_line_hand_computed():
    line = validation.fit_regression_line(SIMULATED, MEASURED)
    slope = S_MS / S_SS
    assert line.slope == pytest.approx(slope)
    assert line.intercept == pytest.approx(2.5 - slope * 2.5)
    sse = S_MM - S_MS**2 / S_SS
    assert line.residual_std == pytest.approx(math.sqrt(sse / 2))
    assert (line.n, line.x_mean, line.sxx) == (4, pytest.approx(2.5), pytest.approx(S_SS))


def test_band_at_the_mean_is_the_textbook_formula():
    line = validation.fit_regression_line(SIMULATED, MEASURED)
    b = validation.RegressionLine.bands(line, [2.5]).iloc[0]
    t = 4.302652729749464  # Student t, 97.5 % quantile, 2 degrees of freedom
    s = line.residual_std
    assert b["fit"] == pytest.approx(2.5)
    assert b["mean_upper"] - b["fit"] == pytest.approx(t * s * math.sqrt(1 / 4))
    assert b["fit"] - b["mean_lower"] == pytest.approx(t * s * math.sqrt(1 / 4))
    assert b["prediction_upper"] - b["fit"] == pytest.approx(t * s * math.sqrt(1 + 1 / 4))
    # away from the mean: s sqrt(1/n + (x - x_mean)^2 / S_xx)
    b = line.bands([4.0]).iloc[0]
    assert b["mean_upper"] - b["fit"] == pytest.approx(t * s * math.sqrt(1 / 4 + 1.5**2 / S_SS))


@pytest.mark.parametrize("seed", range(5))
def test_regression_line_and_bands_are_scipy_stats_to_1e_12(seed):
    # computed with numpy and scipy.special (validate imports no scipy.stats); scipy.stats is the reference
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 200))
    x = rng.uniform(-5, 50, n) * 10.0 ** rng.integers(-2, 3)
    y = 0.9 * x + rng.normal(0, x.std() / 10, n) + 3.0
    line, ref = validation.fit_regression_line(x, y), _stats.linregress(x, y)
    assert_allclose([line.slope, line.intercept], [ref.slope, ref.intercept], rtol=1e-12, atol=1e-12 * abs(y).max())
    at = np.linspace(x.min(), x.max(), 7)
    t = _stats.t.ppf(0.975, n - 2)
    fit = ref.intercept + ref.slope * at
    half = t * line.residual_std * np.sqrt(1 + 1 / n + (at - x.mean()) ** 2 / np.sum((x - x.mean()) ** 2))
    assert_allclose(line.bands(at)["prediction_upper"], fit + half, rtol=1e-12)


def test_regression_line_of_constant_simulated_values_is_refused():
    with pytest.raises(InputError, match="simulated values that differ"):
        validation.fit_regression_line([2.0, 2.0, 2.0], [1.0, 2.0, 3.0])


def test_confidence_band_narrower_than_prediction_band(cal, field):
    res = validation.validate(cal, field)
    for key, line in res.lines.items():
        b = line.bands(np.linspace(res.pairs[f"simulated_{validation.QUANTITIES[key][0]}"].min(),
                                   res.pairs[f"simulated_{validation.QUANTITIES[key][0]}"].max(), 25))
        assert np.all(b["mean_upper"] - b["mean_lower"] < b["prediction_upper"] - b["prediction_lower"])
        assert np.all(b["mean_lower"] < b["fit"]) and np.all(b["fit"] < b["mean_upper"])
        # narrowest at the mean of the simulated values
        widths = line.bands([line.x_mean, line.x_mean + 1.0])
        w = (widths["mean_upper"] - widths["mean_lower"]).to_numpy()
        assert w[0] < w[1]
        # a 99 % band is wider than a 95 % band
        assert (line.bands([line.x_mean], 0.99)["mean_upper"] > line.bands([line.x_mean])["mean_upper"]).all()


def test_validate_pairs_are_measured_and_simulated(cal, field):
    res = validation.validate(cal, field)
    p = res.pairs
    assert len(p) == 36
    sim = simulate_at_travel_speed(field["engine_speed_rpm"].to_numpy(), field["travel_speed_m_per_s"].to_numpy(), cal)
    for col in ("hydraulic_power_kw", "driving_power_kw", "engine_power_kw", "fuel_rate_kg_per_h"):
        assert_allclose(p[f"measured_{col}"], field[col], rtol=0, atol=0)
        assert_allclose(p[f"simulated_{col}"], getattr(sim, col), rtol=0, atol=0)
        key = next(k for k, v in validation.QUANTITIES.items() if v[0] == col)
        m = fit_metrics(field[col], getattr(sim, col))
        for name, value in m.items():
            assert res.metrics[key][name] == pytest.approx(value)
        assert res.metrics[key]["slope"] == res.lines[key].slope
    assert p["feasible"].all()
    assert_allclose(p["displacement_ratio"], field["travel_speed_m_per_s"] / (0.9 * field["engine_speed_rpm"] / 2600))


def test_validate_without_engine_power_column_uses_willans(cal, field):
    from collector_model.model import engine

    res = validation.validate(cal, field.drop(columns=["engine_power_kw"]))
    expected = engine.engine_power_from_fuel(field["engine_speed_rpm"], field["fuel_rate_kg_per_h"], cal.willans)
    assert_allclose(res.pairs["measured_engine_power_kw"], expected)
    # the Willans fit (0.0125 kg/h rms, slope ~0.25 kg/kWh) reproduces the published estimates to ~0.05 kW rms
    diff = res.pairs["measured_engine_power_kw"] - field["engine_power_kw"]
    assert np.sqrt(np.mean(diff**2)) < 0.06
    assert np.abs(diff).max() < 0.12


def test_metrics_frame(cal, field):
    frame = validation.validate(cal, field).metrics_frame()
    assert list(frame["quantity"]) == ["Hydraulic power [kW]", "Driving power [kW]", "Engine power [kW]",
                                       "Fuel rate [kg/h]"]
    assert set(frame.columns) >= {"n", "r2", "r2_cod", "mape_pct", "rmse", "bias", "slope", "intercept"}


def test_validate_needs_three_conditions(cal, field):
    two = field.head(2)
    two.attrs["source"] = "two.csv"
    with pytest.raises(InputError, match=r"file 'two.csv': validation needs at least 3 field conditions, got 2"):
        validation.validate(cal, two)


def test_pairs_carry_confidence_and_prediction_bands_by_hand():
    wb = _W.initial_workbench()
    result = validation.validate(wb.calibration, wb.datasets.field)
    pairs = result.pairs
    x = pairs["simulated_fuel_rate_kg_per_h"].to_numpy()
    y = pairs["measured_fuel_rate_kg_per_h"].to_numpy()
    n = x.size
    b, a = np.polyfit(x, y, 1)
    s = np.sqrt(np.sum((y - a - b * x) ** 2) / (n - 2))
    t = _stats.t.ppf(0.975, n - 2)
    lever = 1 / n + (x - x.mean()) ** 2 / np.sum((x - x.mean()) ** 2)
    np.testing.assert_allclose(pairs["confidence_upper_fuel_rate_kg_per_h"], a + b * x + t * s * np.sqrt(lever), rtol=1e-9)
    np.testing.assert_allclose(pairs["prediction_lower_fuel_rate_kg_per_h"], a + b * x - t * s * np.sqrt(1 + lever),
                               rtol=1e-9)
    # about 95 % of the measurements lie inside the prediction band, fewer inside the confidence band
    inside = (y >= pairs["prediction_lower_fuel_rate_kg_per_h"]) & (y <= pairs["prediction_upper_fuel_rate_kg_per_h"])
    narrow = (y >= pairs["confidence_lower_fuel_rate_kg_per_h"]) & (y <= pairs["confidence_upper_fuel_rate_kg_per_h"])
    assert inside.mean() >= 0.85 and narrow.mean() < inside.mean()


def test_validation_figure_labels_both_bands():
    wb = _W.initial_workbench()
    fig = validation_figure(validation.validate(wb.calibration, wb.datasets.field))
    names = {s.name for s in fig.layout.shapes if s.showlegend}  # the bands are shapes, in the legend by name
    assert "95% confidence band of the fit (mean)" in names and "95% prediction band (a new measurement)" in names

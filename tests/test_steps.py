"""Tests of collector_model.identify.steps: one identification pipeline for calibrate() and the Monte Carlo."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from collector_model.identify.calibration import calibrate
from collector_model.identify.steps import FIELD_COLUMNS, HYDRAULIC_COLUMNS, identify, measured_columns
from collector_model.identify.uncertainty import (
    SensorAccuracy,
    deterministic_parameters,
    monte_carlo_calibration,
    parameter_names,
)
from collector_model.model import driving, engine

EXACT = 1e-12
RESIDUALS = ("willans_rms", "hst_residuals", "hst_rmse")


def run_steps(ds, cal, field, hydraulic, no_load, **options):
    return identify(field, hydraulic, no_load, cal.full_load, cal.hst, cal, ds.sources, **options)


def tables(ds, draws=None):
    """The measured columns, as they are or repeated along a leading axis of ``draws`` identical draws."""
    out = [measured_columns(ds.field, FIELD_COLUMNS), measured_columns(ds.hydraulic, HYDRAULIC_COLUMNS),
           measured_columns(ds.no_load, ("engine_speed_rpm", "fuel_rate_kg_per_h"))]
    if draws:
        out[0] = {k: np.tile(v, (draws, 1)) for k, v in out[0].items()}
        out[1] = {k: np.tile(v, (draws, 1)) for k, v in out[1].items()}
        out[2]["fuel_rate_kg_per_h"] = np.tile(out[2]["fuel_rate_kg_per_h"], (draws, 1))
    return out


def every_value(steps):
    """Every number the steps identify, flattened per name (fit statistics included)."""
    w, h, s = steps.willans.value, steps.hydraulic_efficiency.value, steps.hst.value
    v = steps.pump_volumetric_efficiency.value
    values = {"a0": w.no_load.intercept_kg_per_h, "a1": w.no_load.slope_kg_per_h_per_krpm,
              **{f"b{i}": b for i, b in enumerate(w.slope_coeffs_kg_per_kwh)}, "willans_rms": w.rmse,
              "willans_r2": w.r2, "no_load_r2": w.no_load.r2, "eta_v": v.volumetric_efficiency, "eta_v_r2": v.r2,
              "eta_v_rmse": v.rmse, "eta_h": h.mean, "eta_h_std": h.std, "eta_h_r2": h.r2, "eta_h_rmse": h.rmse,
              "eta_h_per_test": h.per_test, "hst_factor": s.correction_factor,
              "hst_r2": s.r2, "hst_rmse": s.rmse, "hst_residuals": s.residuals, "pressure": steps.pump_pressure_bar.value,
              "torque": steps.sprocket_torque_nm.value, **steps.hst.data}
    return {k: np.asarray(x, dtype=float) for k, x in values.items()}


@pytest.mark.parametrize("options", [
    {"willans_source": "samples", "slope_degree": 2},
    {"willans_source": "samples", "slope_degree": 1},
    {"willans_source": "samples", "slope_degree": 3},
    {"willans_source": "engine-curves", "slope_degree": 2},
])
def test_steps_over_identical_draws_equal_calibrate(ds, options):
    report = calibrate(ds, **options)
    cal = report.calibration
    route = {"use_samples": options["willans_source"] == "samples", "slope_degree": options["slope_degree"]}
    one = every_value(run_steps(ds, cal, *tables(ds), **route))
    many = every_value(run_steps(ds, cal, *tables(ds, draws=3), **route, check=False))
    for name, value in one.items():
        for draw in range(3):
            row = many[name][draw] if many[name].ndim else many[name]  # a fit statistic not computed is one NaN
            # residual statistics are differences of ~4 kg/h numbers: exact to their rounding, 1e-15 absolute
            atol = 1e-15 if name in RESIDUALS else 0
            assert_allclose(row.ravel(), value.ravel(), rtol=EXACT, atol=atol, equal_nan=True, err_msg=name)
    # and the one run is calibrate()'s calibration, digit for digit
    assert one["eta_h"] == cal.hydraulic_efficiency and one["hst_factor"] == cal.hst.correction_factor
    assert tuple(one[f"b{i}"] for i in range(options["slope_degree"] + 1)) == cal.willans.slope_coeffs_kg_per_kwh
    assert one["eta_v"] == cal.pump_volumetric_efficiency and one["pressure"] == cal.pump_pressure_bar


@pytest.mark.parametrize("options", [{}, {"slope_degree": 3}, {"slope_degree": 1}, {"willans_source": "engine-curves"}])
def test_monte_carlo_draw_without_noise_or_resampling_is_the_calibration(ds, options):
    cal = calibrate(ds, **options).calibration
    zero = monte_carlo_calibration(ds, cal, 4, sensors=SensorAccuracy(0, 0, 0, 0), bootstrap=False)
    det = deterministic_parameters(cal)
    assert list(zero.parameters.columns) == list(parameter_names(cal)) == list(det)
    for name in det:
        assert_allclose(zero.parameters[name], det[name], rtol=EXACT, atol=0, err_msg=name)


def test_steps_over_different_draws_equal_one_run_per_draw(ds):
    cal = calibrate(ds).calibration
    field, hydraulic, no_load = tables(ds, draws=5)
    rng = np.random.default_rng(3)
    for columns in (field, hydraulic):
        for name in columns:
            if name != "engine_speed_rpm":
                columns[name] = columns[name] * (1 + 0.01 * rng.standard_normal(columns[name].shape))
    many = every_value(run_steps(ds, cal, field, hydraulic, no_load, check=False))
    for draw in range(5):
        one = every_value(run_steps(ds, cal, {k: v[draw] for k, v in field.items()},
                                    {k: v[draw] for k, v in hydraulic.items()}, no_load))
        for name, value in one.items():
            row = many[name][draw] if many[name].ndim else many[name]
            assert_allclose(row.ravel(), value.ravel(), rtol=1e-11, atol=1e-14, equal_nan=True, err_msg=(name, draw))


def test_each_step_says_where_it_came_from(ds):
    report = calibrate(ds)
    cal = report.calibration
    steps = run_steps(ds, cal, *tables(ds))
    for name in ("willans", "pump_volumetric_efficiency", "hydraulic_efficiency", "hst", "pump_pressure_bar",
                 "sprocket_torque_nm"):
        assert getattr(steps, name).provenance == cal.provenance[name], name
    assert "field_tests" in steps.pump_volumetric_efficiency.provenance
    assert "engine power column" in steps.hydraulic_efficiency.provenance


def test_batched_hst_fit_by_hand():
    curve = driving.HstEfficiencyCurve((0.0, 1.0), (0.5, 1.0))
    x = np.array([[0.0, 1.0], [0.0, 1.0]])
    y = np.array([[0.4, 0.8], [0.5, 1.0]])
    fit = driving.fit_hst_correction_factor(x, y, curve)
    # s = (0.5*0.4 + 1*0.8) / (0.25 + 1) = 0.8; the second draw lies on the curve, s = 1
    assert fit.correction_factor.shape == (2, 1)
    assert_allclose(fit.correction_factor[:, 0], [0.8, 1.0], rtol=1e-15)
    assert_allclose(fit.rmse, [0.0, 0.0], atol=1e-15)


def test_batched_willans_fit_recovers_each_draws_line():
    n = np.tile(np.repeat([1700.0, 2000.0, 2300.0, 2600.0], 4), (2, 1))
    p = np.tile(np.tile([5.0, 10.0, 15.0, 20.0], 4), (2, 1))
    lines = [(0.4, 0.5, (0.25, -0.01)), (0.6, 0.3, (0.22, 0.02))]
    fuel = np.stack([a0 + a1 * n[0] / 1000 + (b[0] + b[1] * n[0] / 1000) * p[0] for a0, a1, b in lines])
    fit = engine.fit_willans_line(n, p, fuel, slope_degree=1)
    for d, (a0, a1, b) in enumerate(lines):
        assert fit.no_load.intercept_kg_per_h[d, 0] == pytest.approx(a0, rel=1e-10)
        assert fit.no_load.slope_kg_per_h_per_krpm[d, 0] == pytest.approx(a1, rel=1e-10)
        assert [c[d, 0] for c in fit.slope_coeffs_kg_per_kwh] == pytest.approx(list(b), rel=1e-10)
    assert_allclose(fit.r2, [1.0, 1.0], rtol=1e-12)

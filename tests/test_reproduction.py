"""Reproduction of the article's identified parameters and validation figures (section 3.2.2, Figure 13).

Published targets (36 field conditions, R2 = squared correlation of measured and simulated):
hydraulic power 0.935 / 2.69 %, driving power 0.981 / 4.18 %, engine power 0.961 / 2.38 %,
fuel rate 0.975 / 1.79 %; eta_h = 0.72, HST correction factor 0.923, representative pressure
146 bar and sprocket torque 709 N m (Table 5: mu m g r = 0.228 * 3320 kg * 9.81 * 0.0955 m).
"""

import csv

import numpy as np
import pytest

from collector_model.identify.calibration import calibrate
from collector_model.identify.validation import validate
from collector_model.inputs.spec import DATA_DIR
from collector_model.model import engine

PUBLISHED = {  # quantity: (R2, MAPE %)
    "hydraulic_power": (0.935, 2.69),
    "driving_power": (0.981, 4.18),
    "engine_power": (0.961, 2.38),
    "fuel_rate": (0.975, 1.79),
}
#: What the model achieves on the study's data, both Willans routes: R2 within 0.004 of the article, MAPE
#: within 0.5 pp (fuel 1.35 % against 1.79 %, the largest gap; docs/model.md).
R2_TOL, MAPE_TOL = 0.005, 0.5


@pytest.fixture(scope="module")
def reports(ds, report):
    return {"samples": report, "engine-curves": calibrate(ds, willans_source="engine-curves")}


@pytest.fixture(scope="module")
def field_csv():
    with open(DATA_DIR / "field_tests.csv", newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0] if k != "field"}


@pytest.mark.parametrize("route", ["samples", "engine-curves"])
@pytest.mark.parametrize("quantity", list(PUBLISHED))
def test_validation_figures(reports, ds, route, quantity):
    metrics = validate(reports[route].calibration, ds.field).metrics[quantity]
    r2, mape = PUBLISHED[quantity]
    assert metrics["n"] == 36
    assert metrics["r2"] == pytest.approx(r2, abs=R2_TOL)
    assert metrics["mape_pct"] == pytest.approx(mape, abs=MAPE_TOL)


def test_both_willans_routes_validate_alike(reports, ds):
    a = validate(reports["samples"].calibration, ds.field).metrics
    b = validate(reports["engine-curves"].calibration, ds.field).metrics
    for q in PUBLISHED:
        assert b[q]["r2"] == pytest.approx(a[q]["r2"], abs=0.005)
        assert b[q]["mape_pct"] == pytest.approx(a[q]["mape_pct"], abs=0.1)


def test_engine_curves_reproduce_the_table_a1_willans_slope(reports):
    # the reconstructed BSFC is consistent with the slope identified from Table A1 (data/README.md)
    speeds = np.linspace(1750, 2600, 18)
    b_samples = engine.willans_slope(speeds, reports["samples"].calibration.willans)
    b_curves = engine.willans_slope(speeds, reports["engine-curves"].calibration.willans)
    np.testing.assert_allclose(b_curves, b_samples, rtol=1e-3)
    assert reports["engine-curves"].calibration.willans.no_load.r2 >= 0.985


def test_hydraulic_efficiency_0p72(reports):
    for rep in reports.values():
        assert rep.calibration.hydraulic_efficiency == pytest.approx(0.72, abs=0.005)


def test_hst_correction_factor_0p923(reports):
    for rep in reports.values():
        assert rep.calibration.hst.correction_factor == pytest.approx(0.923, abs=0.003)
        assert rep.calibration.hst_fit_r2 > 0.9


def test_representative_pressure_is_the_field_mean_146_bar(reports, field_csv):
    mean = field_csv["pump_pressure_bar"].sum() / field_csv["pump_pressure_bar"].size
    assert reports["samples"].calibration.pump_pressure_bar == pytest.approx(mean, rel=1e-12)
    assert round(mean) == 146


def test_representative_torque_is_the_field_mean_709_nm(reports, field_csv):
    mean = field_csv["sprocket_torque_nm"].sum() / field_csv["sprocket_torque_nm"].size
    assert reports["samples"].calibration.sprocket_torque_nm == pytest.approx(mean, rel=1e-12)
    assert round(mean) == 709
    # and it equals the article's Coulomb model mu m g r
    assert mean == pytest.approx(0.228 * 3320 * 9.81 * 0.0955, abs=0.5)


def test_willans_fit_rms_is_the_table_rounding(reports):
    w = reports["samples"].calibration.willans
    assert w.rmse == pytest.approx(0.0125, abs=0.001)
    assert w.r2 > 0.999


def test_volumetric_efficiency_close_to_0p99(reports):
    assert reports["samples"].calibration.pump_volumetric_efficiency == pytest.approx(0.99, abs=0.01)


def test_table_a1_row_1_drive_efficiency(reports):
    # docs/model.md: 4.27 / 0.72 + 0.86 / eta_d = 7.87 gives eta_d = 0.44 at 18 % displacement
    pts = reports["samples"].hst_points
    assert pts["displacement_ratio"][0] == pytest.approx(0.18, abs=0.005)
    assert pts["field_efficiency"][0] == pytest.approx(0.44, abs=0.01)
    # field efficiencies rise from about 0.36 to 0.76 over 12-54 % displacement
    assert pts["field_efficiency"].min() == pytest.approx(0.36, abs=0.03)
    assert pts["field_efficiency"].max() == pytest.approx(0.76, abs=0.03)

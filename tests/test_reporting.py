"""What the pages report: named travel speeds, signed savings, provenance, display of missing values."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import pytest

from collector_model.errors import InputError
from collector_model.studies import analysis
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting as R
from collector_model.workbench import state as workbench


@pytest.fixture(scope="module")
def wb():
    return workbench.initial_workbench()


def test_travel_speeds_are_parsed_sorted_and_checked():
    np.testing.assert_array_equal(R.parse_travel_speeds("0.4, 0.2;0.3 0.2"), [0.2, 0.3, 0.4])
    assert R.format_travel_speeds(R.STUDY_TRAVEL_SPEEDS_M_PER_S) == "0.2, 0.3, 0.4, 0.5, 0.6"
    for bad in ("", "0.2, fast", "-0.1", "0"):
        with pytest.raises(InputError):
            R.parse_travel_speeds(bad)


@pytest.mark.parametrize(("pct", "text"), [(1.0, "uses 1.0 % less"), (-1.0, "uses 1.0 % more"), (12.34, "uses 12.3 % less"),
                                           (0.01, "uses the same"), (float("nan"), "")])
def test_savings_say_their_sign_in_words(pct, text):
    assert R.saving_text(pct) == text


def test_optimum_is_reported_at_exactly_the_speeds_asked(wb):
    request = AW.MapRequest(resolution=21)
    table = R.optimal_at_speeds(wb.calibration, request, R.STUDY_TRAVEL_SPEEDS_M_PER_S)
    full = table[table["system"] == "full system"]
    np.testing.assert_array_equal(full["travel_speed_m_per_s"], R.STUDY_TRAVEL_SPEEDS_M_PER_S)
    direct = analysis.fuel_optimal_operation(np.array(R.STUDY_TRAVEL_SPEEDS_M_PER_S), wb.calibration, None,
                                             request.optimal_speed_range_rpm)
    np.testing.assert_allclose(full["fuel_rate_kg_per_h"], direct["fuel_rate_kg_per_h"])
    np.testing.assert_allclose(full["displacement_pct"], 100 * direct["displacement_ratio"])
    driving = table[table["system"] == "driving only"]
    assert (driving["fuel_rate_kg_per_h"].to_numpy() < full["fuel_rate_kg_per_h"].to_numpy()).all()


def test_provenance_names_data_calibration_and_date(wb):
    day = dt.date(2026, 3, 1)
    prov = R.workbench_provenance(wb, today=day)
    digest = R.calibration_digest(wb.calibration)
    assert len(digest) == 12 and prov.calibration == digest
    assert prov.caption == f"Data: embedded default dataset · calibration {digest} · 2026-03-01"
    assert prov.file_name("map grid.csv") == f"map grid_cal-{digest}_2026-03-01.csv"
    own = R.provenance({**wb.datasets.sources, "field": "my_field.csv"}, wb.calibration, today=day)
    assert own.datasets == "Field condition summaries: my_field.csv; defaults otherwise"
    other = workbench.set_overrides(wb, {"hydraulic_efficiency": 0.5})
    assert R.calibration_digest(other.calibration) != digest


def test_missing_numbers_show_as_n_a_not_none():
    df = pd.DataFrame({"term": ["intercept", "x"], "standardised_beta": [np.nan, 0.51234567]})
    shown = R.display_frame(df)
    # Streamlit draws the cells' values (a missing one as "None"), so the values themselves must be text
    assert list(shown.data["standardised_beta"]) == ["n/a", "0.5123"]
    html = shown.to_html()
    assert "n/a" in html and "0.5123" in html and "None" not in html and "nan" not in html
    assert df["standardised_beta"].isna().iloc[0]  # the data (and its CSV) keep the missing value

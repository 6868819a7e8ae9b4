"""What the pages tell a reader, driven headlessly with AppTest: provenance of figures and downloads, the
Validation page's data and calibration, the Engine metrics, the Data page's expected columns, the Maps
page's results at named travel speeds."""

from __future__ import annotations

import datetime as dt

import pandas as pd
from test_app import downloads, new_app, open_page, state  # noqa: F401  (downloads is a fixture)

from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.workbench import reporting


def digest(at):
    return reporting.calibration_digest(state(at).calibration)


def test_figures_carry_data_calibration_and_date(downloads):  # noqa: F811
    at = open_page(new_app(), "engine")
    today = dt.date.today().isoformat()
    for chart in at.get("plotly_chart"):
        text = str(chart.proto)
        assert f"calibration {digest(at)}" in text and today in text and "embedded default dataset" in text


def test_csv_downloads_have_provenance_in_the_name_and_above_a_plain_header(downloads):  # noqa: F811
    at = open_page(new_app(), "engine")
    stem = f"_cal-{digest(at)}_{dt.date.today().isoformat()}.csv"
    for name in ("no_load_fuel_samples", "engine_full_load_curve", "engine_model_table"):
        assert f"{name}{stem}" in downloads, sorted(k for k in downloads if k)
    data = downloads[f"engine_model_table{stem}"]
    lines = bytes(data).decode("utf-8").splitlines()
    provenance = [line for line in lines if line.startswith("# ")]
    header = next(line for line in lines if not line.startswith("#"))
    assert header.replace('"', "").startswith("engine_speed_rpm,") and "cal-" not in header
    assert any(digest(at) in line for line in provenance), provenance  # the provenance block above the header
    assert any(digest(at) in c.value for c in at.sidebar.caption)


def test_validation_page_names_its_dataset_and_calibration():
    at = open_page(new_app(), "validation")
    [line] = [t.value for t in at.text if t.value.startswith("Field conditions:")]
    n = len(state(at).datasets.field)
    assert f"data/field_tests.csv ({n} conditions)" in line
    assert f"Calibration {digest(at)}: identified from the data in use" in line


def test_engine_metrics_are_short_enough_to_read():
    at = open_page(new_app(), "engine")
    values = {m.label: m.value for m in at.metric}
    w = state(at).calibration.willans
    assert values["Q_a intercept a [kg/h]"] == f"{w.no_load.intercept_kg_per_h:.3f}"
    assert values["Q_a slope b [kg/h/krpm]"] == f"{w.no_load.slope_kg_per_h_per_krpm:.3f}"
    assert all(len(v) <= 12 for v in values.values()), values


def test_expected_columns_show_every_synonym_in_full():
    at = open_page(new_app(), "data")
    assert not at.table  # drawn only while their expanders are open
    for key in DATASET_TYPES:
        at.session_state[f"open_schema_{key}"] = True
    at.run()
    tables = [t.value for t in at.table]
    assert len(tables) == len(DATASET_TYPES)
    assert tables and all("also matched" in t.columns for t in tables)
    assert any(t["also matched"].str.len().max() > 40 for t in tables)  # long lists are shown, not cut


def test_maps_page_reports_the_optimum_at_named_speeds():
    at = open_page(new_app(), "maps")
    [named] = [d.value for d in at.dataframe if "system" in d.value.columns and len(d.value) == 10]
    assert list(named.loc[named["system"] == "full system", "travel_speed_m_per_s"]) == [0.2, 0.3, 0.4, 0.5, 0.6]
    at.text_input(key="map_answer_speeds").set_value("0.25, 0.45").run()
    [named] = [d.value for d in at.dataframe if "system" in d.value.columns and len(d.value) == 4]
    assert sorted(set(named["travel_speed_m_per_s"])) == [0.25, 0.45]
    assert not [d for d in at.dataframe if isinstance(d.value, pd.DataFrame) and len(d.value) > 100]
    at.toggle(key="map_full_optimal").set_value(True).run()
    assert [d for d in at.dataframe if "system" in d.value.columns and len(d.value) > 100]


def test_regression_table_shows_n_a_where_a_term_has_no_standardised_beta():
    at = open_page(new_app(), "maps")
    assert not [d for d in at.dataframe if "standardised_beta" in d.value.columns], "computed only when shown"
    at.toggle(key="map_regression").set_value(True).run()
    [shown] = [d.value for d in at.dataframe if "standardised_beta" in d.value.columns]
    intercepts = shown["term"] == "intercept"
    assert intercepts.any() and (shown.loc[intercepts, "standardised_beta"] == "n/a").all()
    assert not shown["standardised_beta"].isna().any()  # a missing cell would be drawn as "None"
    assert all(float(v) == float(v) for v in shown.loc[~intercepts, "standardised_beta"])  # numbers, as text

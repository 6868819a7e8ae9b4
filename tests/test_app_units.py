"""The logger export end to end on the Data page: headers and units recognised, the same calibration, wrong units warned."""

from __future__ import annotations

from pathlib import Path

import pytest
from logger_table import canonical_rows, logger_export
from streamlit.testing.v1 import AppTest

from collector_model.workbench import state as W
from collector_model.workbench.upload_report import source_kind, upload_report

ROOT = Path(__file__).resolve().parent.parent


def data_page():
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=60)
    at.run()
    at.switch_page("pages/data.py").run()
    assert not at.exception
    return at


def upload(at, data, name="logger.csv"):
    at.file_uploader(key="upload_field").set_value((name, data, "text/csv"))
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


@pytest.fixture(scope="module")
def canonical_upload():
    """The same 31 rows in canonical headers and units, without the columns the export lacks (derived alike)."""
    rows = canonical_rows().drop(columns=["sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw", "engine_power_kw"])
    return W.apply_upload(W.initial_workbench(), "field", rows.to_csv(index=False).encode(), "canonical.csv")


def test_logger_headers_and_units_recognised_with_the_canonical_calibration(canonical_upload):
    at = upload(data_page(), logger_export())
    assert not at.error, [e.value for e in at.error]
    select = {s.label: s.value for s in at.selectbox}
    assert select["pump_pressure_bar (required)"] == "Pressure (MPa)"
    assert select["sprocket_torque_nm (required)"] == "Torque L+R (Nm)"
    assert select["pump_pressure_bar"] == "MPa" and select["travel_speed_m_per_s"] == "km/h"
    assert select["fuel_rate_kg_per_h"] == "L/h"
    wb = at.session_state["workbench"]
    assert wb.datasets.sources["field"] == "logger.csv" and len(wb.datasets.field) == 31 and wb.warnings == ()
    rows = canonical_rows()
    for column in ("travel_speed_m_per_s", "pump_pressure_bar", "fuel_rate_kg_per_h"):
        assert wb.datasets.field[column].to_numpy() == pytest.approx(rows[column].to_numpy(), rel=1e-9)
    same, ref = W.parameter_table(wb), W.parameter_table(canonical_upload)
    assert same["value"].to_numpy() == pytest.approx(ref["value"].to_numpy(), rel=1e-6)
    # the report: header -> column with factor, rows, and the Willans line's change of source
    [report] = [d for d in at.dataframe if "header" in d.value.columns]
    factors = dict(zip(report.value["header"], report.value["factor"], strict=True))
    assert factors["Pressure (MPa)"] == pytest.approx(10.0) and factors["Travel speed (km/h)"] == pytest.approx(1 / 3.6)
    assert any("31 read, 31 kept, 0 dropped" in c.value for c in at.caption)
    assert any("source changed from measured" in w.value and "reconstructed" in w.value for w in at.warning)


@pytest.mark.parametrize(("headers", "column", "button", "read"), [
    ({"pressure": "pump_pressure_bar"}, "pump_pressure_bar", "Read pump pressure as MPa", "bar"),
    ({"speed": "travel_speed_m_per_s"}, "travel_speed_m_per_s", "Read travel speed as km/h", "m/s"),
])
def test_a_suspected_unit_is_settled_in_one_click(canonical_upload, headers, column, button, read):
    """MPa under a bar header, km/h under an m/s header: staged with the evidence and the two readings to choose."""
    at = upload(data_page(), logger_export(**headers))
    wb = at.session_state["workbench"]
    assert wb.pending and wb.token == W.initial_workbench().token, "held staged, the data in use unchanged"
    [suspect] = wb.suspects
    assert suspect["column"] == column and suspect["read"] == read
    assert any(f"{column} looks like {suspect['unit']}" in w.value for w in at.warning), [w.value for w in at.warning]
    buttons = {b.label: b for b in at.button}
    assert f"Keep {read}" in buttons
    buttons[button].click().run()
    wb = at.session_state["workbench"]
    assert not wb.pending and wb.datasets.sources["field"] == "logger.csv"
    same, ref = W.parameter_table(wb), W.parameter_table(canonical_upload)
    assert same["value"].to_numpy() == pytest.approx(ref["value"].to_numpy(), rel=1e-6)
    # the choice is recorded with the upload (project document) and undone in one click
    assert at.session_state["project_extras"]["uploads"]["field"].unit_overrides == {column: suspect["unit"]}
    if column != "pump_pressure_bar":  # undo and keep once (the same buttons for every column)
        return
    [undo] = [b for b in at.button if b.key == f"unsettle_field_{column}"]
    undo.click().run()
    assert at.session_state["workbench"].suspects[0]["column"] == column
    # keeping the header's unit uses the upload as written, with the cross-check's warning kept on the pages
    {b.label: b for b in at.button}[f"Keep {read}"].click().run()
    wb = at.session_state["workbench"]
    assert wb.uploads["field"].unit_overrides == {column: read} and not wb.suspects


def test_a_unit_contradicting_the_header_is_refused():
    at = upload(data_page(), logger_export())
    token = at.session_state["workbench"].token
    {s.label: s for s in at.selectbox}["pump_pressure_bar"].set_value("bar")
    at.run()
    assert any("says MPa but bar was chosen" in e.value for e in at.error), [e.value for e in at.error]
    assert at.session_state["workbench"].token == token


def test_report_of_an_unchanged_table_changes_nothing():
    wb = W.initial_workbench()
    again = W.apply_upload(wb, "field", (ROOT / "data" / "field_tests.csv").read_bytes(), "field_tests.csv")
    report = upload_report(wb, again, "field")
    assert report.warnings == () and not report.parameters["changed"].any()
    assert (report.columns["header"] == report.columns["column"]).all() and (report.columns["factor"] == 1.0).all()
    assert source_kind("mean of x.csv", overridden=True) == "override"
    assert source_kind("reference data/hst_reference_efficiency_reconstructed.csv") == "reconstructed"


def test_an_ambiguous_fuel_header_is_asked_never_assumed(canonical_upload):
    rows = canonical_rows().drop(columns=["sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw", "engine_power_kw"])
    rows["fuel_rate_kg_per_h"] = rows["fuel_rate_kg_per_h"] / 0.835  # litres per hour under a header without a unit
    data = rows.rename(columns={"fuel_rate_kg_per_h": "Fuel consumption"}).to_csv(index=False).encode()
    at = upload(data_page(), data, "consumption.csv")
    token = W.initial_workbench().token
    assert at.session_state["workbench"].token == token, "nothing read while the unit is open"
    assert any("does not say the unit of fuel_rate_kg_per_h" in i.value for i in at.info), [i.value for i in at.info]
    unit = {s.label: s for s in at.selectbox}["fuel_rate_kg_per_h"]
    assert unit.value == W.UNIT_TO_CHOOSE
    unit.set_value("L/h").run()
    wb = at.session_state["workbench"]
    assert wb.datasets.sources["field"] == "consumption.csv"
    assert wb.datasets.field["fuel_rate_kg_per_h"].to_numpy() == pytest.approx(
        canonical_upload.datasets.field["fuel_rate_kg_per_h"].to_numpy(), rel=1e-9)

"""The Logs page driven headlessly with AppTest: example logs, uploads, mapping, settings, windows, field dataset."""

from __future__ import annotations

import io

import pandas as pd
import pytest
from test_app import button, new_app, open_figures, open_page, state

from collector_model import fieldlogs
from collector_model.workbench import log_workbench

LOG_CONDITIONS = 2
SUMMARY_COLUMNS = set(fieldlogs.SUMMARY_COLUMNS)


@pytest.fixture(scope="module")
def synthetic():
    """A small SYNTHETIC log (2 conditions at 40 Hz, about 4000 samples) and its CSV bytes."""
    syn = fieldlogs.synthetic_log(seed=11, n_conditions=LOG_CONDITIONS, sampling_rate_hz=40.0, field="T1")
    return syn, syn.to_csv()


def upload(at, *files):
    """Switch the page to uploads and upload ``(name, bytes)`` files."""
    at.radio(key="logs_source").set_value("upload").run()
    at.file_uploader(key="logs_upload").set_value([(name, data, "text/csv") for name, data in files])
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def settings(at, is_open=True):
    """Open (or close) the expander of the detection settings, whose form is drawn only while it is open."""
    at.session_state["logset_open"] = is_open
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def frames(at):
    return [d.value for d in at.dataframe]


def summary_table(at):
    [table] = [f for f in frames(at) if SUMMARY_COLUMNS <= set(f.columns) and "used" not in f.columns]
    return table


def windows_table(at):
    [table] = [f for f in frames(at) if "used" in f.columns]
    return table


def window_picker(at):
    [picker] = [m for m in at.multiselect if m.label.startswith("Leave windows out")]
    return picker


def errors(at):
    return [e.value for e in at.error]


def test_page_renders_on_the_synthetic_example_logs():
    at = open_page(new_app(), "logs")
    assert [t.value for t in at.title] == ["Logs"]
    assert not at.error
    assert any("SYNTHETIC" in w.value for w in at.warning), "example logs are labelled SYNTHETIC"
    assert len(summary_table(at)) == 9  # 3 + 6 conditions
    assert len(at.get("plotly_chart")) == 1 and not at.metric, "the duty cycle along a log is drawn on demand"
    assert "Averaging step [s]" not in [n.label for n in at.number_input]
    charts = [str(c.proto) for c in open_figures(at, "log_duty_cycle").get("plotly_chart")]
    assert len(charts) == 2
    assert "SYNTHETIC log" in charts[0] and "W1" in charts[0] and "Net fuel" in charts[0]
    assert "Spikes removed" not in charts[0], "the first example log has no injected spikes: none flagged"
    assert "Duty cycle along example_log_synthetic_1.csv" in charts[1]
    labels = {m.label: m.value for m in at.metric}
    assert labels["Simulated fuel"].endswith(" kg") and labels["Logged fuel"].endswith(" kg")
    assert any(b.label == "Download summary (CSV)" for b in at.download_button)
    assert "Data in use" in [h.value for h in at.sidebar.subheader]


def test_uploaded_log_shows_windows_and_a_summary(synthetic):
    syn, data = synthetic
    at = upload(open_page(new_app(), "logs"), ("small_log.csv", data))
    assert not errors(at)
    table = summary_table(at)
    assert len(table) == LOG_CONDITIONS
    assert list(table["source"]) == ["small_log.csv"] * LOG_CONDITIONS
    assert list(table["label"]) == list(syn.truth["label"])
    assert table["engine_speed_rpm"].to_numpy() == pytest.approx(syn.truth["engine_speed_rpm"].to_numpy(), abs=15)
    assert len(windows_table(at)) == LOG_CONDITIONS
    figure = str(at.get("plotly_chart")[0].proto)
    assert "small_log.csv" in figure and "2 steady window(s)" in figure and "SYNTHETIC" not in figure
    assert not any("SYNTHETIC" in w.value for w in at.warning)


def test_two_uploads_are_summarised_together(synthetic):
    _syn, data = synthetic
    other = fieldlogs.synthetic_log(seed=12, n_conditions=3, sampling_rate_hz=40.0, field="T2").to_csv()
    at = upload(open_page(new_app(), "logs"), ("a.csv", data), ("b.csv", other))
    table = summary_table(at)
    assert list(table["source"]) == ["a.csv"] * LOG_CONDITIONS + ["b.csv"] * 3
    at.selectbox(key="logs_plot").set_value(1).run()
    assert "b.csv" in str(at.get("plotly_chart")[0].proto)


def test_use_as_field_dataset_recalibrates_and_validation_renders():
    at = open_page(new_app(), "logs")
    before = state(at)
    rows = len(summary_table(at))
    button(at, "Use this summary as the field dataset").click().run()
    assert not at.exception and not errors(at), errors(at)
    wb = state(at)
    source = wb.datasets.sources["field"]
    assert source.startswith("log summary: example_log_synthetic_1.csv") and "SYNTHETIC" in source
    assert len(wb.datasets.field) == rows
    assert wb.token != before.token
    assert any("now the field dataset" in s.value for s in at.success)
    assert any("in use" in s.value for s in at.success)
    open_page(at, "validation")
    assert not at.error
    assert f"Validation on {rows} field conditions" in str(at.get("plotly_chart")[0].proto)
    assert any(source.removeprefix("default: ") in c.value for c in at.sidebar.caption)


def test_summary_that_cannot_be_a_field_dataset_shows_error_and_keeps_data(synthetic):
    syn, _data = synthetic
    no_return = write(syn.log.drop(columns=["fuel_return_l_per_min"]))
    at = upload(open_page(new_app(), "logs"), ("no_return.csv", no_return))
    before = state(at)
    assert any("fuel_rate_kg_per_h" in w.value for w in at.warning), "unavailable results are listed"
    button(at, "Use this summary as the field dataset").click().run()
    assert not at.exception
    assert any("fuel_rate_kg_per_h is unavailable" in e and "fuel_return_l_per_min" in e for e in errors(at))
    assert state(at).token == before.token
    assert state(at).calibration == before.calibration


def test_summary_the_model_cannot_be_calibrated_on_shows_error_and_keeps_data(synthetic):
    _syn, data = synthetic
    at = upload(open_page(new_app(), "logs"), ("two_conditions.csv", data))
    before = state(at)
    button(at, "Use this summary as the field dataset").click().run()
    assert not at.exception
    assert any("cannot fit a Willans line" in e for e in errors(at)), errors(at)
    assert any("unchanged" in c.value for c in at.caption)
    assert state(at).token == before.token


def write(frame):
    return fieldlogs.write_log_csv(frame)


def unsorted(frame):
    rows = list(range(len(frame)))
    rows[100], rows[101] = rows[101], rows[100]
    return write(frame.iloc[rows])


@pytest.mark.parametrize(("make", "message"), [
    (unsorted, "time goes backwards"),
    (lambda f: write(f.drop(columns=["time_s"])), "no time column found"),
    (lambda f: write(f).replace(b"\n2", b"\nlots2", 1), "text 'lots2"),
    (lambda f: b"", "the file is empty"),
], ids=["unsorted-time", "no-time-column", "text-cell", "empty"])
def test_bad_log_shows_error_and_keeps_data(synthetic, make, message):
    syn, _data = synthetic
    at = open_page(new_app(), "logs")
    before = state(at)
    upload(at, ("bad.csv", make(syn.log)))
    assert any("file 'bad.csv'" in e and message in e for e in errors(at)), errors(at)
    assert state(at).token == before.token
    assert state(at).calibration == before.calibration
    assert any("No log could be used" in w.value for w in at.warning)


def test_bad_log_beside_a_good_one_is_refused_alone(synthetic):
    syn, data = synthetic
    at = upload(open_page(new_app(), "logs"), ("good.csv", data), ("bad.csv", unsorted(syn.log)))
    assert any("file 'bad.csv'" in e for e in errors(at))
    assert list(summary_table(at)["source"]) == ["good.csv"] * LOG_CONDITIONS


def test_unsorted_log_loads_once_sorting_is_chosen(synthetic):
    syn, _data = synthetic
    at = upload(open_page(new_app(), "logs"), ("unsorted.csv", unsorted(syn.log)))
    assert errors(at)
    assert not [n for n in at.number_input if n.key.startswith("logset_")]  # the form is drawn only while open
    settings(at).radio(key="logset_time_order").set_value("sort")
    button(at, "Apply settings").click().run()
    assert not errors(at), errors(at)
    assert len(summary_table(at)) == LOG_CONDITIONS


def test_removing_a_window_changes_the_summary():
    at = open_page(new_app(), "logs")
    rows = len(summary_table(at))
    picker = window_picker(at)
    assert picker.options[0].startswith("example_log_synthetic_1.csv: W1 (S1-1) (")
    picker.select("0:1").run()  # values are "<log index>:<window number>"
    assert not at.exception
    assert len(summary_table(at)) == rows - 1
    table = windows_table(at)
    assert len(table) == rows and int((~table["used"]).sum()) == 1
    assert table["window"].iloc[0] == "W1 (S1-1)", "one name per window: figure, picker, table, notes"
    assert "W1 (left out)" in str(at.get("plotly_chart")[0].proto)
    assert any("W1 (S1-1)" in m.value and "left out by hand" in m.value for m in at.markdown)
    button(at, "Use this summary as the field dataset").click().run()
    assert len(state(at).datasets.field) == rows - 1


def test_thresholds_change_the_windows(synthetic):
    _syn, data = synthetic
    at = settings(upload(open_page(new_app(), "logs"), ("small_log.csv", data)))
    at.number_input(key="logset_min_duration_s").set_value(200.0)
    button(at, "Apply settings").click().run()
    assert not at.exception and not errors(at)
    assert summary_table(at).empty
    settings(at, is_open=False)  # the settings applied stay in force while the form is not drawn
    assert summary_table(at).empty and not [n for n in at.number_input if n.key.startswith("logset_")]
    assert button(at, "Use this summary as the field dataset").disabled
    settings(at)
    assert at.number_input(key="logset_min_duration_s").value == 200.0  # drawn again with the values applied
    at.number_input(key="logset_min_duration_s").set_value(20.0)
    at.number_input(key="logset_hampel_n_sigmas").set_value(2.0)
    button(at, "Apply settings").click().run()
    assert len(summary_table(at)) == LOG_CONDITIONS
    assert "2 MADs" in str(at.get("plotly_chart")[0].proto)


def test_column_mapping_and_units_can_be_corrected(synthetic):
    syn, _data = synthetic
    frame = syn.log.rename(columns={"engine_speed_rpm": "Motor", "travel_speed_m_per_s": "GPS"})
    frame["GPS"] = frame["GPS"] * 3.6  # km/h, no unit in the header
    data = frame.to_csv(index=False, float_format="%.5f").encode()
    at = upload(open_page(new_app(), "logs"), ("odd.csv", data))
    assert any("no engine speed column" in e for e in errors(at)), errors(at)
    select = {s.label: s for s in at.selectbox}
    select["engine_speed_rpm (required)"].set_value("Motor")
    select["travel_speed_m_per_s"].set_value("GPS")
    at.run()
    assert not errors(at), errors(at)
    fast = summary_table(at)
    {s.label: s for s in at.selectbox}["travel_speed_m_per_s unit"].set_value("km/h")
    at.run()
    assert not errors(at), errors(at)
    table = summary_table(at)
    assert len(table) == LOG_CONDITIONS
    assert table["travel_speed_m_per_s"].to_numpy() == pytest.approx(syn.truth["travel_speed_m_per_s"].to_numpy(),
                                                                     abs=0.01)
    assert len(fast) == 0 or fast["travel_speed_m_per_s"].max() > 0.5  # read as m/s the speeds were 3.6 x too high
    # closed, the expander draws no selectboxes and the choices made are kept
    key = f"logmap_open_0_{log_workbench.log_file('odd.csv', data).digest[:12]}"
    at.session_state[key] = False
    at.run()
    assert not errors(at) and not [s for s in at.selectbox if s.label.startswith("engine_speed_rpm")]
    pd.testing.assert_frame_equal(summary_table(at), table)
    at.session_state[key] = True
    at.run()
    select = {s.label: s for s in at.selectbox}
    assert (select["engine_speed_rpm (required)"].value, select["travel_speed_m_per_s unit"].value) == ("Motor", "km/h")


def test_example_logs_draw_no_column_selectboxes_until_asked():
    """Their columns are matched automatically: the expanders start closed and draw nothing inside."""
    at = open_page(new_app(), "logs")
    assert len(at.main.expander) >= 3 and [s.label for s in at.main.selectbox] == ["Log to plot"]


def test_duty_cycle_step_and_downloads(synthetic):
    _syn, data = synthetic
    at = open_figures(upload(open_page(new_app(), "logs"), ("small_log.csv", data)), "log_duty_cycle")
    at.number_input(key="logs_duty_step").set_value(5.0).run()
    assert not at.exception and not errors(at)
    totals = [f for f in frames(at) if list(f.columns) == ["quantity", "value", "unit"]]
    assert totals and set(totals[0]["quantity"]) >= {"Simulated fuel", "Logged fuel"}
    names = {b.label for b in at.download_button}
    assert {"Download samples (CSV)", "Download summary (CSV)", "Download windows (CSV)"} <= names


def test_the_duty_cycle_along_a_log_is_computed_once_its_box_is_opened(synthetic, monkeypatch):
    """The page arrives with its box closed: nothing of the duty cycle computed nor drawn until it is opened."""
    from pages import _log_steps

    calls = []
    real = log_workbench.duty_cycle
    monkeypatch.setattr(log_workbench, "duty_cycle", lambda *a, **k: calls.append(1) or real(*a, **k))
    _log_steps.cached_duty_cycle.clear()
    _syn, data = synthetic
    at = upload(open_page(new_app(), "logs"), ("small_log.csv", data))
    assert calls == [] and not at.metric and "Log" not in [s.label for s in at.selectbox]
    open_figures(at, "log_duty_cycle")
    assert calls == [1] and {m.label for m in at.metric} >= {"Simulated fuel", "Logged fuel"}
    assert len(at.get("plotly_chart")) == 2  # the channels and the power and fuel along the log


def test_summary_csv_round_trips_through_the_data_page_loader(synthetic):
    """The downloaded summary is a field table the Data page accepts."""
    from collector_model.inputs.datasets import load_field_tests

    _syn, data = synthetic
    at = upload(open_page(new_app(), "logs"), ("small_log.csv", data))
    buffer = io.BytesIO()
    summary_table(at).to_csv(buffer, index=False)
    loaded = load_field_tests(buffer.getvalue(), name="summary.csv")
    assert len(loaded) == LOG_CONDITIONS
    assert isinstance(loaded, pd.DataFrame)

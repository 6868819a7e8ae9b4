"""Glue of the Logs page (streamlit-free), display decimation and the log figures."""

from __future__ import annotations

import time

import numpy as np
import pytest

from collector_model import fieldlogs, plots
from collector_model.errors import InputError
from collector_model.workbench import log_workbench as LW
from collector_model.workbench import state as workbench


@pytest.fixture(scope="module")
def processed():
    syn = fieldlogs.synthetic_log(seed=21, n_conditions=6, sampling_rate_hz=50.0, field="U")
    file = LW.log_file("u.csv", syn.to_csv())
    settings = fieldlogs.LogSettings()
    mapping, _units = LW.auto_mapping(LW.header(file))
    filtered = LW.filtered(LW.read(file, mapping, {}, settings), settings, 0.835, 191.0)
    cal = workbench.initial_workbench().calibration
    return syn, file, filtered, LW.log_summary(filtered, settings, cal)


def test_decimation_keeps_extremes_ends_and_order():
    rng = np.random.default_rng(0)
    y = rng.normal(size=1_000_003)
    y[123_457], y[999_000] = 40.0, -35.0
    start = time.perf_counter()
    idx = fieldlogs.decimation_indices(y, 4000)
    assert time.perf_counter() - start < 0.5
    assert idx.size <= 4000
    assert idx[0] == 0 and idx[-1] == y.size - 1
    assert np.all(np.diff(idx) > 0)
    assert y[idx].max() == 40.0 and y[idx].min() == -35.0  # a single-sample spike survives
    np.testing.assert_array_equal(fieldlogs.decimation_indices(y[:100], 4000), np.arange(100))
    with pytest.raises(InputError, match="at least 4 points"):
        fieldlogs.decimation_indices(y, 3)


def test_decimation_takes_each_bucket_min_and_max():
    y = np.array([0, 5, 1, 2, 9, 3, 4, 8, 7, 6], dtype=float)
    idx = fieldlogs.decimation_indices(y, 6)  # 2 buckets of 5 samples
    assert list(idx) == [0, 4, 5, 7, 9]  # ends, then min and max of [0 5 1 2 9] and [3 4 8 7 6]
    t, v = plots.decimated(np.arange(10) * 0.1, y, 6)
    np.testing.assert_allclose(t, idx * 0.1, rtol=1e-6)  # float32 for display
    np.testing.assert_allclose(v, y[idx], rtol=1e-6)


def test_auto_mapping_without_required_columns_does_not_raise():
    mapping, units = LW.auto_mapping(["Zeit [ms]", "Fuel in (L/h)", "whatever"])
    assert mapping == {"time_s": "Zeit [ms]", "fuel_supply_l_per_min": "Fuel in (L/h)"}
    assert units == {"time_s": "ms", "fuel_supply_l_per_min": "L/h"}
    with pytest.raises(InputError, match="no engine speed column"):
        fieldlogs.match_log_columns(["time_s", "x"])


def test_header_errors_name_the_file():
    with pytest.raises(InputError, match="file 'e.csv'.*empty"):
        LW.header(LW.log_file("e.csv", b""))
    assert LW.header(LW.log_file("h.csv", "\ufefftime_s;engine_speed_rpm\n0;2000\n".encode())) == [
        "time_s", "engine_speed_rpm"]


def test_settings_round_trip_and_groups():
    default = fieldlogs.LogSettings()
    assert LW.settings_from_values(LW.default_settings()) == default
    items = [LW.settings_items(default, g) for g in LW.SETTING_GROUPS]
    assert sum(len(i) for i in items) == len(LW.settings_items(default))
    assert {f.name for f in LW.SETTING_FIELDS} | set(LW.SETTING_CHOICES) == set(LW.default_settings())
    with pytest.raises(InputError, match="hampel_window_s"):
        LW.settings_from_values({**LW.default_settings(), "hampel_window_s": 0.0})


def test_summary_without_signals_and_windows_left_out(processed):
    syn, file, filtered, summary = processed
    assert summary.logs == () and len(summary.windows[0]) == len(syn.truth) == len(summary.table)
    choices = LW.window_choices([file.name], [summary])
    assert list(choices) == ["0:1", "0:2", "0:3", "0:4", "0:5", "0:6"]
    kept = LW.leave_out([summary], ["0:2"])
    assert list(kept.table["window"]) == [1, 3, 4, 5, 6]
    assert any(": W2 (" in n and "left out by hand" in n for n in kept.notes)
    assert LW.windows_of(["0:2", "1:4", "0:1"], 0) == (1, 2)
    assert list(LW.windows_table([summary], ["0:2"])["used"]) == [True, False, True, True, True, True]
    assert LW.choices_signature(choices) != LW.choices_signature({**choices, "0:4": "x"})


def test_summary_as_field_dataset_is_a_fixed_point_of_recalibration(processed):
    _syn, file, filtered, summary = processed
    wb = workbench.initial_workbench()
    source = LW.summary_source([file])
    assert source == "log summary: u.csv"
    merged = LW.leave_out([summary], [])
    new = LW.use_as_field_dataset(wb, merged, source)
    assert new.datasets.sources["field"] == source and len(new.datasets.field) == 6
    assert wb.datasets.sources["field"].startswith("default:"), "the old workbench is untouched"
    again = LW.leave_out([LW.log_summary(filtered, fieldlogs.LogSettings(), new.calibration)], [])
    assert LW.in_use(new, again, source)
    assert not LW.in_use(wb, again, source)


def test_examples_are_labelled_synthetic():
    files = LW.example_log_files()
    assert [f.name for f in files] == [name for name, *_ in fieldlogs.EXAMPLE_LOGS]
    assert all(f.synthetic for f in files)
    assert "SYNTHETIC" in LW.summary_source(files)
    assert "includes SYNTHETIC" in LW.summary_source([*files, LW.log_file("x.csv", b"t")])


def test_log_figures(processed):
    _syn, file, filtered, summary = processed
    fig = plots.log_channels_figure(filtered, summary.windows[0], removed=(2,), max_points=500)
    names = [t.name for t in fig.data]
    assert any(n.startswith("Fuel supply: Hampel") for n in names)
    assert all(len(t.x) <= 500 for t in fig.data if t.x is not None and t.name and "Spikes" not in t.name)
    assert sum(s.type == "rect" for s in fig.layout.shapes) == 6
    assert any("W2 (left out)" in a.text for a in fig.layout.annotations)
    assert plots.export_name(fig) == "log_u_channels"
    for axis in ("yaxis", "yaxis2", "yaxis3", "yaxis4", "yaxis5"):
        assert "[" in fig.layout[axis].title.text
    result = LW.duty_cycle(filtered, workbench.initial_workbench().calibration, 2.0)
    duty = plots.log_duty_cycle_figure(result, file.name)
    assert "logged" in duty.layout.title.text and plots.export_name(duty) == "log_duty_cycle_u"
    totals = LW.duty_cycle_totals(result)
    assert abs(totals.set_index("quantity").loc["Simulated - logged fuel", "value"]) < 5


def test_log_tables_show_engine_speeds_without_decimals():
    formats = LW.column_formats(["engine_speed_rpm", "engine_speed_rpm_std", "travel_speed_m_per_s", "start_s", "label"])
    assert formats == {"engine_speed_rpm": "%.0f", "engine_speed_rpm_std": "%.3g", "travel_speed_m_per_s": "%.3f",
                       "start_s": "%.1f"}
    assert formats["engine_speed_rpm"] % 1999.12345 == "1999"


def test_one_name_per_window():
    assert fieldlogs.window_name(2, "S2-2") == "W2 (S2-2)"
    assert fieldlogs.window_name(2, "") == fieldlogs.window_name(2, float("nan")) == "W2"


def test_log_figure_plots_the_net_fuel_that_feeds_the_model():
    syn = fieldlogs.synthetic_log(0, 2, sampling_rate_hz=50.0)
    filtered = fieldlogs.filter_log(fieldlogs.read_log(syn.to_csv(), name="n.csv"))
    windows = fieldlogs.find_steady_windows(filtered)
    fig = plots.log_channels_figure(filtered, windows, max_points=10**7)  # no decimation: every sample drawn
    net = next(t for t in fig.data if (t.name or "").startswith("Net fuel"))
    expected = filtered.data["fuel_supply_l_per_min"] - filtered.data["fuel_return_l_per_min"]
    np.testing.assert_allclose(net.y, expected, rtol=1e-6, atol=1e-7)
    assert np.median(net.y) < 0.5 * np.median(filtered.data["fuel_supply_l_per_min"])  # net, not the gross supply

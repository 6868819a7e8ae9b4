"""Raw field logs: loading, fuel, steady windows, summaries, synthetic logs and CLI (the filters: test_log_filters.py).

Every synthetic log here is built from the calibrated model with known truth per condition
(``collector_model.fieldlogs.synthetic_log``). Tolerances on recovered means are 5 standard errors
computed from the synthetic sensor noise (``SYNTHETIC_NOISE``) and the window length, plus a
small allowance for the systematic residual of the settling transient, which the noise-free
test bounds on its own. No timing assertions.
"""

from __future__ import annotations

import argparse
import io
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from collector_model import fieldlogs
from collector_model.cli.log_commands import add_logs
from collector_model.errors import InputError
from collector_model.identify.calibration import calibrate
from collector_model.identify.validation import validate
from collector_model.inputs.datasets import load_field_tests
from collector_model.model import engine
from collector_model.model.simulation import Scenario, simulate_at_travel_speed

DATA = Path(__file__).resolve().parent.parent / "data"
QUANTITIES = ["engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
              "sprocket_torque_nm", "sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw",
              "fuel_rate_kg_per_h", "engine_power_kw"]


@pytest.fixture(scope="module")
def noisy(cal):
    """300 Hz synthetic log with sensor noise and cavitation spikes, read back from its CSV."""
    syn = fieldlogs.synthetic_log(7, 6, calibration=cal, field="T1")
    return syn, fieldlogs.summarize_log(syn.to_csv(), name="noisy_synthetic.csv", calibration=cal)


@pytest.fixture(scope="module")
def clean(cal):
    """300 Hz synthetic log without any sensor effect, given as a DataFrame (no CSV rounding)."""
    syn = fieldlogs.synthetic_log(7, 6, calibration=cal, field="T1", noise=False)
    return syn, fieldlogs.summarize_log(syn.log, name="clean_synthetic", calibration=cal)


@pytest.fixture(scope="module")
def small(cal):
    """Short 100 Hz noisy log (3 conditions) for the time-base and input tests."""
    return fieldlogs.synthetic_log(3, 3, sampling_rate_hz=100.0, calibration=cal, field="T3")


def _match(summary, syn):
    """Summary rows and truth rows paired by condition label (asserts one window per condition)."""
    table = summary.table
    assert list(table["label"]) == list(syn.truth["label"]), summary.notes
    return table.reset_index(drop=True), syn.truth.reset_index(drop=True)


def _standard_errors(row, truth, cal, rate):
    """Standard error of each recovered mean from the synthetic sensor noise [unit of the quantity]."""
    nz = fieldlogs.SYNTHETIC_NOISE
    n, dur = row["n_samples"], row["duration_s"]
    revs = dur * truth["engine_speed_rpm"] / 60.0
    se = {
        "engine_speed_rpm": nz["engine_speed_rpm"] / np.sqrt(revs),
        "travel_speed_m_per_s": nz["gps_m_per_s"] / np.sqrt(dur * nz["gps_rate_hz"]),
        "pump_pressure_bar": nz["pump_pressure_bar"] / np.sqrt(n),
        "pump_flow_l_per_min": nz["pump_flow_l_per_min"] / np.sqrt(n),
        "sprocket_speed_rpm": 2 * 60.0 * rate / nz["encoder_pulses_per_rev"] / n,  # one count at each end
        "fuel_rate_kg_per_h": np.sqrt(2) * nz["fuel_l_per_min"] * 60 * 0.835 / np.sqrt(n),
    }
    # torque: white noise on both sides plus the part of the track-link ripple a window does not average out
    ripple_hz = 10 * truth["sprocket_speed_rpm"] / 60.0
    se["sprocket_torque_nm"] = (np.sqrt(2) * nz["sprocket_torque_nm"] / np.sqrt(n)
                                + nz["torque_ripple_fraction"] * truth["sprocket_torque_nm"] / (np.pi * ripple_hz * dur) / 5)
    p, q, t, nd = (truth[c] for c in ("pump_pressure_bar", "pump_flow_l_per_min", "sprocket_torque_nm",
                                      "sprocket_speed_rpm"))
    se["hydraulic_power_kw"] = np.hypot(q * se["pump_pressure_bar"], p * se["pump_flow_l_per_min"]) / 600
    se["driving_power_kw"] = 2 * np.pi * np.hypot(nd * se["sprocket_torque_nm"], t * se["sprocket_speed_rpm"]) / 60000
    se["engine_power_kw"] = se["fuel_rate_kg_per_h"] / float(engine.willans_slope(truth["engine_speed_rpm"], cal.willans))
    return se


# ---------------------------------------------------------------------------------------------
# Steady windows and recovered means
# ---------------------------------------------------------------------------------------------


def test_every_condition_found_once_without_merged_or_spurious_windows(noisy):
    syn, summary = noisy
    table, truth = _match(summary, syn)
    assert len(table) == len(truth) == 6
    for row, tr in zip(table.itertuples(), truth.itertuples(), strict=True):
        # inside its own condition, after the ramp-up and before the machine has slowed down much
        # (the stop ramp lasts the last 1 s before load-off); covers most of the steady part
        assert tr.load_on_s + 1.5 < row.start_s < tr.steady_from_s
        assert row.end_s <= tr.load_off_s - 0.8
        assert row.duration_s >= 0.9 * (tr.load_off_s - 1.0 - tr.steady_from_s)
    assert (np.diff(table["start_s"]) > 0).all()


def test_recovered_means_match_truth_within_the_noise(noisy, cal):
    syn, summary = noisy
    table, truth = _match(summary, syn)
    for i in range(len(table)):
        row, tr = table.iloc[i], truth.iloc[i]
        se = _standard_errors(row, tr, cal, syn.sampling_rate_hz)
        for c in QUANTITIES:
            tol = 5 * se[c] + 3e-4 * abs(tr[c])
            assert abs(row[c] - tr[c]) <= tol, (tr["label"], c, row[c], tr[c], tol)


def test_noise_free_log_is_recovered_almost_exactly(clean):
    syn, summary = clean
    table, truth = _match(summary, syn)
    for c in QUANTITIES:
        np.testing.assert_allclose(table[c], truth[c], rtol=3e-4, err_msg=c)
    assert table["spikes_removed"].sum() == 0


def test_settling_transient_is_excluded(clean):
    syn, summary = clean
    t = syn.log["time_s"].to_numpy()
    n = syn.log["engine_speed_rpm"].to_numpy()
    for row, tr in zip(summary.table.itertuples(), syn.truth.itertuples(), strict=True):
        inside = (t >= row.start_s) & (t <= row.end_s)
        # settled: within the 10 rpm settling band (applied to the 0.5 s moving average; 0.5 rpm for that)
        assert np.abs(n[inside] - tr.engine_speed_rpm).max() <= 10.5
        before = (t >= tr.load_on_s) & (t < row.start_s)
        assert n[before].min() < tr.engine_speed_rpm - 10.0  # the load-induced dip lies before the window


def test_spikes_are_removed_before_averaging(noisy):
    syn, summary = noisy
    table, truth = _match(summary, syn)
    cav = truth["cavitation"].to_numpy()
    assert cav.any() and (~cav).any()
    assert (table.loc[cav, "spikes_removed"] >= truth.loc[cav, "spikes"]).all()
    # without the Hampel filter the same windows would read clearly more fuel where spikes were injected
    filtered = summary.logs[0]
    raw = syn.log["fuel_supply_l_per_min"].to_numpy()
    for i in np.flatnonzero(cav):
        a, b = table.loc[i, "start_index"], table.loc[i, "end_index"]
        bias = (raw[a:b].mean() - filtered.data["fuel_supply_l_per_min"].to_numpy()[a:b].mean()) * 60 * 0.835
        assert bias > 0.1  # kg/h, several times the noise


def test_window_metadata_and_spreads(noisy):
    _, summary = noisy
    t = summary.table
    for c in ("source", "label", "window", "start_s", "end_s", "duration_s", "n_samples", "start_row", "end_row",
              "spikes_removed", "engine_speed_rpm_std", "fuel_rate_kg_per_h_std", "sprocket_torque_nm_std",
              "travel_speed_m_per_s_std", "pump_pressure_bar_std"):
        assert c in t.columns, c
    np.testing.assert_allclose(t["duration_s"], t["end_s"] - t["start_s"])
    assert (t["n_samples"] == t["end_index"] - t["start_index"]).all()
    assert (t["end_row"] - t["start_row"] + 1 == t["n_samples"]).all()
    assert (t["pump_pressure_bar_std"].between(1.0, 1.6)).all()  # the 1.25 bar sensor noise
    assert (t["source"] == "noisy_synthetic.csv").all()
    assert (t["field"] == "T1").all()


def test_different_sampling_rate_is_detected_and_handled(cal):
    syn = fieldlogs.synthetic_log(8, 4, sampling_rate_hz=100.0, calibration=cal)
    summary = fieldlogs.summarize_log(syn.to_csv(), name="rate100.csv", calibration=cal)
    assert summary.logs[0].log.sampling_rate_hz == pytest.approx(100.0)
    table, truth = _match(summary, syn)
    for i in range(len(table)):
        se = _standard_errors(table.iloc[i], truth.iloc[i], cal, 100.0)
        for c in QUANTITIES:
            assert abs(table.loc[i, c] - truth.loc[i, c]) <= 5 * se[c] + 3e-4 * abs(truth.loc[i, c]), c


def test_expected_sampling_rate_rejects_another_rate(small):
    with pytest.raises(InputError, match=r"sampling rate is 100 Hz .* not the expected 300 Hz"):
        fieldlogs.read_log(small.to_csv(), name="x.csv", settings=fieldlogs.LogSettings(expected_sampling_rate_hz=300))
    log = fieldlogs.read_log(small.to_csv(), name="x.csv", settings=fieldlogs.LogSettings(expected_sampling_rate_hz=100))
    assert log.sampling_rate_hz == pytest.approx(100.0)


def test_rate_of_time_stamps_rounded_to_milliseconds(cal):
    syn = fieldlogs.synthetic_log(9, 2, calibration=cal)
    frame = syn.log.rename(columns={"time_s": "time_ms"})
    frame["time_ms"] = np.round(frame["time_ms"] * 1000)  # 3 or 4 ms steps at 300 Hz
    summary = fieldlogs.summarize_log(frame, name="ms.csv", calibration=cal)
    assert summary.logs[0].log.sampling_rate_hz == pytest.approx(300.0, rel=1e-4)
    assert list(summary.table["label"]) == list(syn.truth["label"])


def test_min_duration_and_stationary_windows_are_settings(clean, cal):
    syn, _ = clean
    strict = fieldlogs.summarize_log(syn.log, calibration=cal, settings=fieldlogs.LogSettings(min_duration_s=60.0))
    assert strict.table.empty
    assert any("no steady window" in n for n in strict.notes)
    with pytest.raises(InputError, match="no steady window"):
        strict.field_table()
    # keeping stationary stretches adds the no-load pauses only if they are long enough: they are not
    loose = fieldlogs.summarize_log(syn.log, calibration=cal, settings=fieldlogs.LogSettings(min_travel_speed_m_per_s=None))
    assert len(loose.table) == len(syn.truth)


def test_fuel_density_scales_the_summary(small, cal):
    a = fieldlogs.summarize_log(small.log, calibration=cal).table
    b = fieldlogs.summarize_log(small.log, calibration=cal, fuel_density_kg_per_l=0.85).table
    np.testing.assert_allclose(b["fuel_rate_kg_per_h"], a["fuel_rate_kg_per_h"] * 0.85 / 0.835)
    assert (b["engine_power_kw"] > a["engine_power_kw"]).all()


# ---------------------------------------------------------------------------------------------
# Time base: gaps, duplicates, order
# ---------------------------------------------------------------------------------------------


def test_gap_splits_windows_with_a_note_or_is_rejected(noisy, cal):
    syn, _ = noisy
    tr = syn.truth.iloc[2]
    t_gap = tr.steady_from_s + 25.0
    t = syn.log["time_s"]
    holed = syn.log[(t < t_gap) | (t > t_gap + 0.5)].reset_index(drop=True)
    summary = fieldlogs.summarize_log(holed, name="gap.csv", calibration=cal)
    assert any("1 gap(s) in time" in n and "0.5" in n for n in summary.notes)
    for row in summary.table.itertuples():
        assert not (row.start_s < t_gap < row.end_s)  # no window spans the gap
    assert "T1-3" in set(summary.table["label"])  # the 25 s before the gap still qualify
    with pytest.raises(InputError, match=r"gap\(s\) in time .* longest is 0.50\d* s"):
        fieldlogs.read_log(holed, name="gap.csv", settings=fieldlogs.LogSettings(on_gap="reject"))


def test_exact_duplicate_rows_are_dropped_with_a_note(small, cal):
    base = fieldlogs.summarize_log(small.log, calibration=cal).table
    doubled = pd.concat([small.log, small.log.iloc[[100, 2000, 2001]]]).sort_index(kind="stable").reset_index(drop=True)
    summary = fieldlogs.summarize_log(doubled, calibration=cal)
    assert any("3 exactly repeated row(s) dropped" in n for n in summary.notes)
    pd.testing.assert_frame_equal(summary.table[QUANTITIES], base[QUANTITIES])


def test_duplicated_time_stamp_with_other_values_is_rejected(small):
    frame = small.log.copy()
    frame.loc[101, "time_s"] = frame.loc[100, "time_s"]
    with pytest.raises(InputError, match=r"row 102: duplicated time stamp 1 s with different values"):
        fieldlogs.read_log(frame.to_csv(index=False).encode(), name="dup.csv")


def test_unsorted_time_is_rejected_or_sorted_on_request(small, cal):
    frame = small.log.copy()
    frame.iloc[[300, 301]] = frame.iloc[[301, 300]].to_numpy()
    data = frame.to_csv(index=False).encode()
    with pytest.raises(InputError, match=r"row 302: time goes backwards \(3.01 s then 3 s"):
        fieldlogs.read_log(data, name="unsorted.csv")
    summary = fieldlogs.summarize_log(data, name="unsorted.csv", calibration=cal,
                                 settings=fieldlogs.LogSettings(time_order="sort"))
    assert any("rows sorted by time" in n for n in summary.notes)
    base = fieldlogs.summarize_log(small.log.to_csv(index=False).encode(), calibration=cal).table
    pd.testing.assert_frame_equal(summary.table[QUANTITIES], base[QUANTITIES])


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------


def _tiny_csv(rows=50, drop=(), **replace):
    t = np.arange(rows) / 100.0
    frame = pd.DataFrame({"time_s": t, "engine_speed_rpm": 2000.0 + 0 * t, "pump_pressure_bar": 140.0 + 0 * t})
    frame = frame.drop(columns=list(drop))
    text = frame.to_csv(index=False)
    for old, new in replace.items():
        text = text.replace(old, new, 1)
    return text.encode()


@pytest.mark.parametrize("data, pattern", [
    (b"", "the file is empty"),
    (b"PK\x03\x04" + b"\x00" * 100, "Excel workbook"),
    (b"time_s,engine_speed_rpm\n", "header but no data rows"),
    (_tiny_csv(drop=["time_s"]), "no time column found"),
    (_tiny_csv(drop=["engine_speed_rpm"]), "no engine speed column found"),
    (_tiny_csv().replace(b"\n0.05,", b"\n0.05,abc,", 1), "row 6: the file is not a regular table"),
    (_tiny_csv().replace(b"\n0.05,2000.0,", b"\n0.05,abc,", 1), r"row 6: text 'abc' where a number belongs"),
    (_tiny_csv().replace(b"\n0.05,2000.0,", b"\n0.05,,", 1), "row 6: blank, NaN or infinite cell"),
    (_tiny_csv(rows=4), "only 4 data row"),
    (b"time_s;engine_speed_rpm\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n0;2000\n",
     "only 1 distinct time stamps"),
])
def test_bad_logs_raise_input_error_naming_the_problem(data, pattern):
    with pytest.raises(InputError, match=pattern) as err:
        fieldlogs.read_log(data, name="bad.csv")
    assert isinstance(err.value, ValueError)
    assert "bad.csv" in str(err.value)


def test_bad_options_raise_input_error():
    with pytest.raises(InputError, match="mapped column 'Flow!' is not in the file"):
        fieldlogs.read_log(_tiny_csv(), column_map={"pump_flow_l_per_min": "Flow!"})
    with pytest.raises(InputError, match="unknown log channel 'flux'"):
        fieldlogs.read_log(_tiny_csv(), column_map={"flux": "time_s"})
    with pytest.raises(InputError, match="unknown unit 'gpm'"):
        fieldlogs.read_log(_tiny_csv(), units={"pump_flow_l_per_min": "gpm"})
    with pytest.raises(InputError, match="time_order"):
        fieldlogs.LogSettings(time_order="shuffle")
    with pytest.raises(InputError, match="min_duration_s"):
        fieldlogs.LogSettings(min_duration_s=-1)
    with pytest.raises(InputError, match="cannot read the file"):
        fieldlogs.read_log("/nonexistent/log.csv")


def test_semicolon_and_decimal_comma(small, cal):
    frame = small.log.iloc[:3000]
    a = fieldlogs.read_log(frame.to_csv(index=False, sep=";", decimal=",").encode())
    b = fieldlogs.read_log(frame.to_csv(index=False).encode())
    pd.testing.assert_frame_equal(a.data, b.data)


def test_iso_date_time_stamps_are_read_as_seconds(small):
    frame = small.log.iloc[:2000].copy()
    frame["time_s"] = (pd.Timestamp("2025-06-01 10:00") + pd.to_timedelta(frame["time_s"], unit="s")).dt.strftime(
        "%Y-%m-%d %H:%M:%S.%f")
    log = fieldlogs.read_log(frame.rename(columns={"time_s": "Timestamp"}).to_csv(index=False).encode())
    np.testing.assert_allclose(log.data["time_s"], small.log["time_s"].iloc[:2000], atol=1e-6)
    assert any("read as date-times" in n for n in log.notes)


# ---------------------------------------------------------------------------------------------
# Channels: names, units, missing channels
# ---------------------------------------------------------------------------------------------


def test_headers_with_units_and_synonyms_are_matched_and_converted(small, cal):
    frame = small.log.iloc[:12000].copy()
    renamed = frame.rename(columns={
        "time_s": "Time [ms]", "engine_speed_rpm": "Engine speed (1/min)", "fuel_supply_l_per_min": "Fuel in [L/h]",
        "fuel_return_l_per_min": "Fuel return (L/min)", "travel_speed_m_per_s": "GPS speed km/h",
        "pump_pressure_bar": "Pressure (MPa)", "sprocket_torque_left_nm": "Left sprocket (kNm)", "label": "Marker"})
    renamed["Time [ms]"] *= 1000
    renamed["Fuel in [L/h]"] *= 60
    renamed["GPS speed km/h"] *= 3.6
    renamed["Pressure (MPa)"] /= 10
    renamed["Left sprocket (kNm)"] /= 1000
    log = fieldlogs.read_log(renamed.to_csv(index=False).encode(), name="renamed.csv")
    assert log.mapping["fuel_supply_l_per_min"] == "Fuel in [L/h]"
    assert log.units == {**{c: fieldlogs.LOG_CHANNELS[c].unit for c in log.units}, "time_s": "ms", "fuel_supply_l_per_min": "L/h",
                         "travel_speed_m_per_s": "km/h", "pump_pressure_bar": "MPa", "sprocket_torque_left_nm": "kN m"}
    assert any("converted from L/h" in n for n in log.notes)
    base = fieldlogs.read_log(frame.to_csv(index=False).encode())
    pd.testing.assert_frame_equal(log.data[base.data.columns], base.data, check_exact=False, rtol=1e-9)


def test_column_map_and_units_override_matching(small):
    frame = small.log.iloc[:3000].rename(columns={"engine_speed_rpm": "Motor", "travel_speed_m_per_s": "V_GPS"})
    frame["V_GPS"] *= 3.6
    log = fieldlogs.read_log(frame, name="mapped", column_map={"engine_speed_rpm": "Motor", "travel_speed_m_per_s": "V_GPS",
                                                          "label": None},
                        units={"travel_speed_m_per_s": "km/h"})
    np.testing.assert_allclose(log.data["travel_speed_m_per_s"], small.log["travel_speed_m_per_s"].iloc[:3000])
    assert "label" not in log.data and log.mapping["engine_speed_rpm"] == "Motor"


def test_result_availability():
    full = [c for c in fieldlogs.LOG_CHANNELS]
    assert all(v is None for v in fieldlogs.result_availability(full).values())
    got = fieldlogs.result_availability(["time_s", "engine_speed_rpm", "sprocket_torque_left_nm", "fuel_supply_l_per_min"])
    assert "both sprocket_torque_left_nm and sprocket_torque_right_nm" in got["driving_power_kw"]
    assert "fuel_return_l_per_min" in got["fuel_rate_kg_per_h"] and got["engine_power_kw"]
    assert got["travel_speed_m_per_s"] and got["hydraulic_power_kw"]
    assert got["engine_speed_rpm"] is None


def test_missing_channels_are_reported_and_their_results_unavailable(small, cal):
    frame = small.log.drop(columns=["sprocket_torque_right_nm", "fuel_return_l_per_min"])
    summary = fieldlogs.summarize_log(frame, name="partial", calibration=cal)
    assert set(summary.unavailable) == {"sprocket_torque_nm", "driving_power_kw", "fuel_rate_kg_per_h", "engine_power_kw"}
    assert any("driving_power_kw unavailable: needs both" in n for n in summary.notes)
    t = summary.table
    assert len(t) == len(small.truth)
    assert t[["driving_power_kw", "fuel_rate_kg_per_h", "engine_power_kw"]].isna().all().all()
    assert t[["hydraulic_power_kw", "sprocket_speed_rpm"]].notna().all().all()
    with pytest.raises(InputError, match="sprocket_torque_nm is unavailable: needs both"):
        summary.field_table()


def test_travel_and_sprocket_speed_are_derived_from_each_other(small, cal):
    no_gps = fieldlogs.summarize_log(small.log.drop(columns=["travel_speed_m_per_s"]), calibration=cal)
    assert any("travel speed derived from sprocket speed" in n for n in no_gps.notes)
    np.testing.assert_allclose(no_gps.table["travel_speed_m_per_s"], small.truth["travel_speed_m_per_s"], rtol=5e-3)
    no_enc = fieldlogs.summarize_log(small.log.drop(columns=["sprocket_speed_left_rpm", "sprocket_speed_right_rpm"]),
                                calibration=cal)
    assert any("sprocket speed derived from travel speed" in n for n in no_enc.notes)
    np.testing.assert_allclose(no_enc.table["sprocket_speed_rpm"], small.truth["sprocket_speed_rpm"], rtol=2e-2)
    one = fieldlogs.summarize_log(small.log.drop(columns=["sprocket_speed_right_rpm"]), calibration=cal)
    assert any("only sprocket_speed_left_rpm logged" in n for n in one.notes)
    assert not no_gps.unavailable and not no_enc.unavailable


# ---------------------------------------------------------------------------------------------
# Sources, progress, several logs
# ---------------------------------------------------------------------------------------------


def test_path_bytes_file_objects_and_frames_give_the_same_log(small, tmp_path):
    data = small.to_csv()
    path = tmp_path / "log.csv"
    path.write_bytes(data)
    ref = fieldlogs.read_log(path).data
    assert fieldlogs.read_log(str(path)).name == "log.csv"
    for src in (data, io.BytesIO(data), io.StringIO(data.decode()), pd.read_csv(io.BytesIO(data))):
        got = fieldlogs.read_log(src).data
        pd.testing.assert_frame_equal(got[QUANTITIES[:1]], ref[QUANTITIES[:1]])
        np.testing.assert_allclose(got["fuel_supply_l_per_min"], ref["fuel_supply_l_per_min"])


def test_progress_is_reported_from_0_to_1(small, cal):
    calls = []
    fieldlogs.summarize_logs([small.log, small.to_csv()], calibration=cal, progress=lambda f, m: calls.append((f, m)))
    fractions = [f for f, _ in calls]
    assert fractions[0] == 0.0 and fractions[-1] == 1.0
    assert all(b >= a for a, b in zip(fractions, fractions[1:], strict=False))
    assert all(isinstance(m, str) and m for _, m in calls)
    assert any("reading" in m for _, m in calls)


def test_summary_feeds_calibrate_and_validate_directly(cal, ds, tmp_path):
    paths = []
    for seed, fld in ((21, "A"), (22, "B")):
        syn = fieldlogs.synthetic_log(seed, 5, calibration=cal, field=fld)
        paths.append(tmp_path / f"log_{fld}.csv")
        syn.to_csv(paths[-1])
    summary = fieldlogs.summarize_logs(paths, calibration=cal)
    table = summary.table
    assert len(table) == 10 and not summary.unavailable
    assert list(table["field"].unique()) == ["A", "B"]
    report = calibrate(ds.with_table("field", table, "synthetic logs"))
    assert 0.5 < report.calibration.hydraulic_efficiency < 1
    assert 0.6 < report.calibration.hst.correction_factor < 1.2
    assert report.calibration.pump_volumetric_efficiency == pytest.approx(cal.pump_volumetric_efficiency, rel=0.01)
    result = validate(report.calibration, table)
    assert result.metrics["fuel_rate"]["mape_pct"] < 5
    result = validate(cal, table)
    assert result.metrics["fuel_rate"]["mape_pct"] < 5 and result.metrics["hydraulic_power"]["r2"] > 0.5
    # the CSV the CLI writes loads as a field-test dataset
    loaded = load_field_tests(io.StringIO(table.to_csv(index=False)), name="summary.csv")
    np.testing.assert_allclose(loaded["fuel_rate_kg_per_h"], table["fuel_rate_kg_per_h"])
    pd.testing.assert_frame_equal(summary.field_table(), table[list(fieldlogs.SUMMARY_COLUMNS)])


# ---------------------------------------------------------------------------------------------
# Synthetic generator and shipped examples
# ---------------------------------------------------------------------------------------------


def test_synthetic_log_is_seeded_and_has_the_sensor_effects(cal, small):
    again = fieldlogs.synthetic_log(3, 3, sampling_rate_hz=100.0, calibration=cal, field="T3")
    pd.testing.assert_frame_equal(again.log, small.log)
    other = fieldlogs.synthetic_log(4, 3, sampling_rate_hz=100.0, calibration=cal, field="T3")
    assert not other.log["engine_speed_rpm"].equals(small.log["engine_speed_rpm"])
    syn = fieldlogs.synthetic_log(5, 2, calibration=cal)
    log = syn.log
    dur = log["time_s"].iloc[-1]
    assert np.count_nonzero(np.diff(log["travel_speed_m_per_s"])) <= 8 * dur + 1  # GPS steps at 8 Hz
    step = 60.0 * 300.0 / 3600  # one encoder pulse per sample at 300 Hz = 5 rpm
    q = log["sprocket_speed_left_rpm"].to_numpy() / step
    np.testing.assert_allclose(q, np.round(q), atol=1e-9)
    # spikes only in flagged conditions and only on the supply line
    assert ((syn.truth["spikes"] > 0) <= syn.truth["cavitation"]).all()
    assert syn.spikes.any() == syn.truth["cavitation"].any()


def test_synthetic_truth_comes_from_the_model(cal):
    syn = fieldlogs.synthetic_log(6, 3, calibration=cal)
    for tr in syn.truth.itertuples():
        sim = simulate_at_travel_speed(tr.engine_speed_rpm, tr.travel_speed_m_per_s, cal,
                                       Scenario(pump_pressure_bar=tr.pump_pressure_bar,
                                                sprocket_torque_nm=tr.sprocket_torque_nm))
        assert float(sim.fuel_rate_kg_per_h) == pytest.approx(tr.fuel_rate_kg_per_h)
        assert float(sim.engine_power_kw) == pytest.approx(tr.engine_power_kw)
        assert bool(sim.feasible)
        # governor droop: settled speed below the lever setting, in proportion to engine power
        assert tr.set_engine_speed_rpm - tr.engine_speed_rpm == pytest.approx(12.0 * tr.engine_power_kw, rel=1e-6)


@pytest.mark.parametrize("file_name", [e[0] for e in fieldlogs.EXAMPLE_LOGS])
def test_shipped_example_logs_are_synthetic_small_and_summarise_to_their_truth(file_name, cal):
    path = DATA / file_name
    assert "synthetic" in path.name and path.stat().st_size < 5e6
    truth = pd.read_csv(DATA / "example_log_truth_synthetic.csv")
    truth = truth[truth["source"] == file_name]
    summary = fieldlogs.summarize_log(path, calibration=cal)
    assert list(summary.table["label"]) == list(truth["label"])
    np.testing.assert_allclose(summary.table["engine_speed_rpm"], truth["engine_speed_rpm"], rtol=1e-3)
    np.testing.assert_allclose(summary.table["fuel_rate_kg_per_h"], truth["fuel_rate_kg_per_h"], rtol=0.05)


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------


def _parser():
    parser = argparse.ArgumentParser(prog="test")
    add_logs(parser.add_subparsers(dest="command", required=True).add_parser("logs"))
    return parser


def _run(argv):
    args = _parser().parse_args(argv)
    return args.func(args)


@pytest.mark.parametrize("argv", [["logs", "--help"], ["logs", "summarize", "--help"], ["logs", "synth", "--help"]])
def test_every_logs_command_has_help(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        _parser().parse_args(argv)
    assert exit_.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_cli_synth_then_summarize_to_csv_and_json(tmp_path, capsys):
    names = [e[0] for e in fieldlogs.EXAMPLE_LOGS] + ["example_log_truth_synthetic.csv"]
    for name in names:  # earlier files, each with a second name: replaced whole (a new file), never written into
        (tmp_path / name).write_text("earlier\n")
        os.link(tmp_path / name, tmp_path / f"kept_{name}")
    assert _run(["logs", "synth", "--out", str(tmp_path), "--seed", "3"]) == 0
    written = capsys.readouterr().out.split()
    assert [Path(p).name for p in written] == names
    assert all((tmp_path / f"kept_{name}").read_text() == "earlier\n" for name in names)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary file left
    logs_in = [str(tmp_path / e[0]) for e in fieldlogs.EXAMPLE_LOGS]
    out = tmp_path / "summary.csv"
    assert _run(["logs", "summarize", *logs_in, "--out", str(out), "--fuel-density-kg-per-l", "0.84"]) == 0
    field = load_field_tests(out)
    truth = pd.read_csv(tmp_path / "example_log_truth_synthetic.csv")
    assert len(field) == len(truth)
    capsys.readouterr()
    assert _run(["logs", "summarize", logs_in[0], "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["conditions"]) == (truth["source"] == fieldlogs.EXAMPLE_LOGS[0][0]).sum()
    assert doc["unavailable"] == {} and isinstance(doc["notes"], list)


def test_cli_refuses_a_bad_log_in_one_line_and_bad_options_raise(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert _run(["logs", "summarize", str(bad)]) == 2  # refused and reported, the archive goes on
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "no time column" in err[0]
    with pytest.raises(InputError, match="CANONICAL=VALUE"):
        _run(["logs", "summarize", str(bad), "--map", "nonsense"])
    from collector_model.cli.main import main

    assert main(["logs", "summarize", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.csv" in err[0] and "no time column" in err[0]


def test_a_log_csv_is_written_whole_through_a_temporary_file(tmp_path):
    log, path = fieldlogs.synthetic_log(seed=1, n_conditions=2, sampling_rate_hz=50.0).log, tmp_path / "log.csv"
    path.write_text("earlier\n")
    os.link(path, tmp_path / "second_name.csv")
    assert fieldlogs.write_log_csv(log, path) is None
    assert path.read_bytes() == fieldlogs.write_log_csv(log) and (tmp_path / "second_name.csv").read_text() == "earlier\n"
    with pytest.raises(InputError, match="missing"):  # a folder that is not there: refused, naming the file
        fieldlogs.write_log_csv(log, tmp_path / "missing" / "log.csv")


def _small_log_lines():
    return fieldlogs.write_log_csv(fieldlogs.synthetic_log(seed=1, n_conditions=2, sampling_rate_hz=50.0).log).split(b"\n")


@pytest.mark.parametrize("encoding", ["utf-8", "cp1252"])
def test_log_text_cells_are_read_in_the_files_encoding(encoding):
    lines = _small_log_lines()
    lines[3] += "Feld Süd – café".encode(encoding)
    log = fieldlogs.read_log(b"\n".join(lines), name="x.csv")
    assert "Feld Süd – café" in set(log.data["label"].cat.categories)
    assert not any("\ufffd" in c for c in log.data["label"].cat.categories)


def test_log_with_a_cell_in_another_encoding_far_down_is_refused_where_it_is():
    lines = _small_log_lines()
    row = len(lines) - 5  # beyond the first 64 kB, which are UTF-8 (ASCII)
    assert len(b"\n".join(lines[:row])) > 65536
    lines[row] += "café".encode("cp1252")
    with pytest.raises(InputError, match=rf"file 'x.csv', column 'label', row {row}: the file mixes text encodings: its "
                                         r"first lines are UTF-8 but byte 3 of this cell \(0xe9\) is not"):
        fieldlogs.read_log(b"\n".join(lines), name="x.csv")


def test_a_float_column_filled_piece_by_piece_grows_past_its_estimate_and_keeps_no_spare_room():
    import pyarrow as pa

    from collector_model.fieldlogs.arrow_columns import FloatColumn

    column = FloatColumn(2)
    for start in range(0, 10, 3):
        column.append(pa.chunked_array([pa.array(np.arange(start, min(start + 3, 10), dtype=float))]))
    values, was_datetime = column.result()
    np.testing.assert_array_equal(values, np.arange(10.0))
    assert not was_datetime
    roomy = FloatColumn(100)
    roomy.append(pa.array([1.5, None]))
    values, _ = roomy.result()
    np.testing.assert_array_equal(values, [1.5, np.nan])
    assert values.base is None and values.size == 2  # an estimate far too large is not kept behind the values
    times = FloatColumn(1)
    times.append(pa.array([0, 2_500_000_000], type=pa.timestamp("ns")))
    values, was_datetime = times.result()
    assert was_datetime and values.tolist() == [0.0, 2.5]

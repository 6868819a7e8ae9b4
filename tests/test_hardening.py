"""Every bad input gets a clear InputError naming file, column and row; the CLI turns it into one line."""

import json
import math
import re

import numpy as np
import pandas as pd
import pytest
from bad_inputs import CALIBRATION_CASES, CASES, log_cases, million_row_field_csv
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collector_model.cli import main as cli
from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration, calibrate
from collector_model.inputs.datasets import FIELD_TESTS, LOADERS
from collector_model.inputs.scenarios import load_scenario
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import simulate_map


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_loader_answers_every_file(case):
    if case.message is None:
        frame = LOADERS[case.dataset](case.content, name=case.filename)
        assert len(frame) >= 1
        assert np.isfinite(frame.select_dtypes("number").to_numpy()).all()
    else:
        with pytest.raises(InputError, match=case.message) as info:
            LOADERS[case.dataset](case.content, name=case.filename)
        assert case.filename in str(info.value)


def test_awkward_encodings_load_the_same_numbers(ds):
    by_name = {c.name: LOADERS["field"](c.content, name=c.filename) for c in CASES if c.message is None}
    reference = ds.field
    for name, frame in by_name.items():
        numbers = frame.drop(columns="field")
        pd.testing.assert_frame_equal(numbers, reference.drop(columns="field"), check_dtype=False, obj=name)


def test_latin1_text_is_decoded():
    case = next(c for c in CASES if c.name == "Latin-1 text cell")
    assert LOADERS["field"](case.content)["field"].iloc[0] == "Feld \xe4"


@pytest.mark.parametrize("case", CALIBRATION_CASES, ids=[c.name for c in CALIBRATION_CASES])
def test_unidentifiable_data_is_refused_by_calibration(case, ds):
    frame = LOADERS[case.dataset](case.content, name=case.filename)
    with pytest.raises(InputError, match=case.message):
        calibrate(ds.with_table(case.dataset, frame, case.filename))


def _one_line_error(capsys, argv, pattern):
    code = cli.main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert "Traceback" not in err[0]
    assert re.search(pattern, err[0]), err[0]


@pytest.mark.parametrize("case", [c for c in CASES + CALIBRATION_CASES if c.message], ids=lambda c: c.name)
def test_cli_prints_one_line_and_exits_2(case, tmp_path, capsys):
    path = tmp_path / case.filename
    path.write_bytes(case.content)
    option = {"field": "--field", "hydraulic": "--hydraulic"}[case.dataset]
    _one_line_error(capsys, ["validate", option, str(path)], case.message)


def test_million_row_field_file_loads(tmp_path):
    frame = LOADERS["field"](million_row_field_csv(), name="big.csv")
    assert len(frame) == 1_000_008
    assert frame["hydraulic_power_kw"].sum() > 0


# Calibration JSON: each case spoils the default calibration's JSON text
def _changed(**keys):
    return lambda good: json.dumps({**json.loads(good), **keys})


@pytest.mark.parametrize("spoil,pattern", [
    (lambda good: good.replace('"schema_version": 3', '"schema_version": 99'),
     r"schema version 99 is newer than this tool reads"),
    (lambda good: good[: len(good) // 2], r"not valid JSON"),
    (lambda good: "", r"not valid JSON"),
    (lambda good: "[1, 2]", r"top level is not an object"),
    (lambda good: good.replace('"hydraulic_efficiency": 0.', '"hydraulic_efficiency": "0.'),
     r"not valid JSON|must be a finite number"),
    (_changed(hydraulic_efficiency="high"), r"'hydraulic_efficiency' must be a finite number"),
    (_changed(pump_pressure_bar=None), r"'pump_pressure_bar' must be a finite number"),
    (_changed(willans={"no_load": 1}), r"malformed calibration"),
    (_changed(extra=1), r"unknown keys extra"),
    (lambda good: json.dumps({k: v for k, v in json.loads(good).items() if k != "hst"}), r"lacks hst"),
    (_changed(schema_version="1"), r"schema_version is missing or not an integer"),
])
def test_bad_calibration_json(spoil, pattern, cal, tmp_path, capsys):
    text = spoil(cal.to_json())
    with pytest.raises(InputError, match=pattern):
        Calibration.from_json(text, "cal.json")
    path = tmp_path / "cal.json"
    path.write_text(text)
    _one_line_error(capsys, ["validate", "--calibration", str(path)], pattern)


# Scenario TOML
@pytest.mark.parametrize("text,pattern", [
    ('name = "x"\ncolour = "red"\n', r"unknown key 'colour'"),
    ('[hydraulics]\nflow_l_per_minute = 3\n', r"unknown key 'hydraulics.flow_l_per_minute'"),
    ('[hydraulics]\npump = "gear"\n', r'pump'),
    ('[hydraulics]\nefficiency = 1.4\n', r"hydraulics.efficiency.*impossible"),
    ('[hydraulics]\nflow_l_per_min = -3\n', r"hydraulics.flow_l_per_min.*impossible"),
    ('[field]\nfield_efficiency = 0\n', r"field.field_efficiency.*impossible"),
    ('[driving]\nsprocket_torque_nm = "heavy"\n', r"sprocket_torque_nm = 'heavy' is not a number"),
    ('hydraulics = 3\n', r"\[hydraulics\] must be a table"),
    ('name = \n', r"not valid TOML"),
])
def test_bad_scenario_toml(text, pattern, tmp_path, capsys):
    with pytest.raises(InputError, match=pattern):
        load_scenario(text.encode(), "s.toml")
    path = tmp_path / "s.toml"
    path.write_text(text)
    _one_line_error(capsys, ["optimum", "--travel-speed", "0.2:0.4:0.1", "--scenario", str(path)], pattern)


# Properties
cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8), st.integers(-10, 10**6),
                  st.none())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(cells, min_size=11, max_size=11), min_size=0, max_size=6), st.sampled_from([",", ";", "\t"]))
def test_generated_tables_raise_only_input_error(ds, rows, sep):
    header = sep.join(ds.field.columns)
    body = "\n".join(sep.join("" if v is None else str(v) for v in r) for r in rows)
    try:
        frame = LOADERS["field"]((header + "\n" + body).encode("utf-8"), name="gen.csv")
    except InputError as err:
        assert err.file == "gen.csv", str(err)
    else:  # what loads is finite and inside the plausible ranges (tests/test_loader_properties.py: what must load)
        assert len(frame) == len(rows) >= 1
        for col in FIELD_TESTS.columns:
            if col.numeric and col.name in frame:
                low, high, low_inclusive = col.bounds
                v = frame[col.name].to_numpy()
                assert np.all(v <= high) and np.all(v >= low if low_inclusive else v > low), col.name


@settings(max_examples=100, deadline=None)
@given(st.binary(max_size=400))
def test_arbitrary_bytes_raise_only_input_error(data):
    for loader in LOADERS.values():
        try:
            loader(data, name="x.csv")
        except InputError as err:
            assert err.file == "x.csv", str(err)


@settings(max_examples=60, deadline=None)
@given(pressure=st.floats(0, 220), torque=st.floats(0, 5000), flow_scale=st.floats(0, 3),
       n_lo=st.floats(500, 3000), n_span=st.floats(0, 1000), driving_only=st.booleans())
def test_map_values_are_finite_or_flagged(cal, pressure, torque, flow_scale, n_lo, n_span, driving_only):
    sc = Scenario(pump_pressure_bar=pressure, sprocket_torque_nm=torque, pump_flow_scale=flow_scale,
                  driving_only=driving_only)
    r = simulate_map(np.linspace(n_lo, n_lo + n_span, 7), np.linspace(-0.1, 1.1, 9), cal, sc)
    for name in ("engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh", "load_factor", "hydraulic_share"):
        values = getattr(r, name)
        assert np.all(np.isfinite(values[r.feasible])), name
    assert np.all(r.engine_power_kw[r.feasible] > 0)
    assert np.all(r.load_factor[r.feasible] <= 1)
    assert not math.isnan(float(np.nansum(r.fuel_rate_kg_per_h)))


LOG_CASES = log_cases()


@pytest.mark.parametrize("case", LOG_CASES, ids=lambda c: c.name)
def test_bad_logs_through_loader_and_cli(case, tmp_path, capsys):
    from collector_model import fieldlogs

    with pytest.raises(InputError, match=case.message):
        fieldlogs.summarize_log(case.content, name=case.filename)
    path = tmp_path / case.filename
    path.write_bytes(case.content)
    _one_line_error(capsys, ["logs", "summarize", str(path)], case.message)


def test_log_at_another_sampling_rate_is_rejected_when_a_rate_is_expected(tmp_path, capsys):
    from collector_model import fieldlogs

    path = tmp_path / "rate.csv"
    path.write_bytes(fieldlogs.write_log_csv(fieldlogs.synthetic_log(seed=2, n_conditions=2, sampling_rate_hz=100.0).log))
    assert cli.main(["logs", "summarize", str(path)]) == 0  # the rate is detected, not assumed
    capsys.readouterr()
    _one_line_error(capsys, ["logs", "summarize", str(path), "--expected-rate-hz", "300"], r"100 Hz|sampling rate")

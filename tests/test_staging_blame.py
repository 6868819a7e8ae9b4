"""Staging messages name the one file whose numbers are inconsistent and the file it was checked against."""

from pathlib import Path

from collector_model.errors import InputError
from collector_model.inputs import datasets
from collector_model.workbench.staging import Upload, read_set

EXAMPLE = Path(__file__).resolve().parent.parent / "data" / "examples" / "second_machine"


def test_input_error_names_what_it_was_checked_against():
    exc = InputError("flows too high", file="f.csv", column="q", against=("a.csv", "default: b.csv"), expected="less")
    assert str(exc) == "file 'f.csv', column 'q': flows too high, checked against 'a.csv' and 'default: b.csv' (expected less)"
    assert InputError("x", against="m.toml").against_files == ("m.toml",) and InputError("x").against_files == ()


def test_blame_falls_on_the_study_table_still_in_use_with_another_machine(ds):
    other = read_set({"machine": Upload("machine", "m.toml", (EXAMPLE / "machine_spec.toml").read_bytes()),
                      "field": Upload("field", "field_tests.csv", (EXAMPLE / "field_tests.csv").read_bytes())})
    hydraulic = other.sources["hydraulic"]
    # a given table checked against a study's table: the study's (still in use) is named, the given one checked against
    exc = other.blamed(InputError("no power left", file="field_tests.csv", column="engine_power_kw", row=[2],
                                  against=(hydraulic,)))
    assert exc.file == hydraulic and exc.against == "field_tests.csv" and exc.row is None
    assert "still in use with this machine (upload this machine's)" in exc.message
    assert "at column 'engine_power_kw', row 2 of field_tests.csv" in exc.message
    # a study's table failing against the machine: named, with the machine checked against
    exc = other.blamed(InputError("flows", file=hydraulic))
    assert exc.file == hydraulic and exc.against == "m.toml"
    # two given files that disagree: left as it is
    own = InputError("x", file="field_tests.csv", against="m.toml")
    assert other.blamed(own) is own
    # with the study's machine a given table checked against a default one is its own problem
    given = ds.with_table("hydraulic", ds.hydraulic, "h.csv")
    mine = InputError("x", file="h.csv", against=(datasets.default_datasets().sources["field"],))
    assert given.blamed(mine) is mine


def test_km_per_h_under_an_m_per_s_header_is_named_as_a_travel_speed_in_km_per_h(ds):
    from collector_model.identify.unit_checks import unit_warnings

    field = ds.field.copy()
    field["travel_speed_m_per_s"] = field["travel_speed_m_per_s"] * 3.6  # engine power given: the drive looks >100 %
    field["driving_power_kw"] = field["driving_power_kw"] * 3.6
    field.attrs = ds.field.attrs
    warnings = unit_warnings(ds.with_table("field", field, "kmh.csv"))
    assert [(w["column"], w["unit"], w["read"]) for w in warnings] == [("travel_speed_m_per_s", "km/h", "m/s")]
    assert "engine_power_kw" not in warnings[0]["message"]


def test_unit_settling_helpers_refuse_what_cannot_be_read(cal):
    import pytest

    from collector_model.workbench import design_workbench as DW
    from collector_model.workbench import state as W

    wb = W.initial_workbench()
    with pytest.raises(InputError, match="no field upload"):
        W.settle_unit(wb, "field", "pump_pressure_bar", "MPa")
    staged = W.apply_upload(wb, "field", (EXAMPLE.parent.parent / "field_tests.csv").read_bytes(), "f.csv")
    with pytest.raises(InputError, match="unknown unit 'furlong'"):
        W.settle_unit(staged, "field", "pump_pressure_bar", "furlong")
    assert W.quantity_words("pump_pressure_bar") == "pump pressure" and W.quantity_words("field") == "field"
    # a fuel or flow header without a unit is asked; a canonical or unit-bearing one is not
    assert W.unit_to_ask("fuel_rate_kg_per_h", "Fuel consumption") and W.unit_to_ask("pump_flow_l_per_min", "Flow")
    assert not W.unit_to_ask("fuel_rate_kg_per_h", "fuel_rate_kg_per_h") and not W.unit_to_ask("fuel_rate_kg_per_h", "Fuel (L/h)")
    assert not W.unit_to_ask("pump_pressure_bar", "Pressure") and not W.unit_to_ask("fuel_rate_kg_per_h", "")
    options, index = W.unit_choice_options("fuel_rate_kg_per_h", "Fuel consumption", ("kg/h", "L/h"))
    assert options[index] == W.UNIT_TO_CHOOSE
    assert W.unit_choice_options("fuel_rate_kg_per_h", "Fuel (L/h)", ("kg/h", "L/h")) == (["kg/h", "L/h"], 1)
    assert W.willans_source_words(cal.willans) in ("samples", "full load")
    low, high = W.hst_field_span_pct(W.initial_workbench().report)
    assert 10 < low < 15 and 50 < high < 56  # the study's fields: 12-54 % displacement
    # a working flow above the fixed pump's own: the variable-flow bounds start at it and still span a range
    lo, hi = DW.default_bounds("hydraulics.flow_l_per_min", cal, 30.0)
    assert lo == 30.0 < hi


def test_a_unit_chosen_against_the_header_is_reported_and_undone():
    import pandas as pd

    from collector_model.workbench import state as W
    from collector_model.workbench.upload_report import upload_report

    f = pd.read_csv(EXAMPLE.parent.parent / "field_tests.csv").drop(
        columns=["sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw", "engine_power_kw"])
    f["pump_pressure_bar"] /= 10  # MPa under the bar header
    wb0 = W.initial_workbench()
    held = W.apply_upload(wb0, "field", f.to_csv(index=False).encode(), "p.csv")
    assert held.pending and held.suspects[0]["unit"] == "MPa" and held.token == wb0.token
    settled = W.settle_unit(held, "field", "pump_pressure_bar", "MPa")
    report = upload_report(wb0, settled, "field").columns.set_index("column")
    assert report.loc["pump_pressure_bar", "unit"] == "MPa (chosen against the header)"
    assert report.loc["pump_pressure_bar", "factor"] == 10.0
    assert settled.calibration.pump_pressure_bar == wb0.calibration.pump_pressure_bar
    back = W.unsettle_unit(settled, "field", "pump_pressure_bar")
    assert back.suspects and back.uploads["field"].unit_overrides == {}

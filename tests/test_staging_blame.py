"""Staging messages name the one file whose numbers are inconsistent and the file it was checked against."""

from pathlib import Path

from collector_model.dashboard.staging import Upload, read_set
from collector_model.errors import InputError
from collector_model.inputs import datasets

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

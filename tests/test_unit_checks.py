"""Physical cross-checks that a column read in the wrong unit trips, in the library and the CLI."""

from __future__ import annotations

import json

import pytest
from logger_table import canonical_rows, logger_export
from numpy.testing import assert_allclose

from collector_model.cli.main import main
from collector_model.identify.unit_checks import unit_warnings
from collector_model.inputs.datasets import default_datasets, load_field_tests


@pytest.fixture(scope="module")
def defaults():
    return default_datasets()


def _with_field(ds, data):
    return ds.with_table("field", load_field_tests(data, name="logger.csv"), "logger.csv")


def _recast(column, factor, header):
    """The canonical rows with one column divided by ``factor`` under a header naming no unit."""
    f = canonical_rows().drop(columns=["hydraulic_power_kw", "driving_power_kw", "engine_power_kw"])
    return f.assign(**{column: f[column] / factor}).rename(columns={column: header}).to_csv(index=False).encode()


def test_the_study_data_and_its_logger_export_pass(defaults):
    assert unit_warnings(defaults) == []
    ds = _with_field(defaults, logger_export())
    assert unit_warnings(ds) == []
    rows = canonical_rows()
    for column in ("engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                   "sprocket_torque_nm", "fuel_rate_kg_per_h"):
        assert_allclose(ds.field[column], rows[column], rtol=1e-9)


@pytest.mark.parametrize("column,factor,header,guess", [
    ("pump_pressure_bar", 10.0, "Pressure", "MPa"),            # MPa read as bar: hydraulic power 1/10
    ("travel_speed_m_per_s", 1 / 3.6, "Travel speed", "km/h"),  # km/h read as m/s: beyond full displacement
    ("pump_flow_l_per_min", 60.0, "Flow", "L/s"),               # L/s read as L/min: 1/60 of displacement x speed
    ("fuel_rate_kg_per_h", 3.6, "Fuel", "g/s"),                 # g/s read as kg/h: below the no-load fuel
])
def test_a_wrong_unit_is_named(defaults, column, factor, header, guess):
    found = unit_warnings(_with_field(defaults, _recast(column, factor, header)))
    assert [w["column"] for w in found] == [column], found
    assert found[0]["message"].startswith(f"{column} looks like {guess}")


def test_a_check_between_two_tables_names_both_files(defaults):
    # hydraulic tests with 10 x the power: the field points look like MPa read as bar, but either table may be wrong
    h = defaults.hydraulic.assign(hydraulic_power_kw=defaults.hydraulic["hydraulic_power_kw"] * 10)
    [found] = unit_warnings(defaults.with_table("hydraulic", h, "hyd.csv"))
    assert found["column"] == "pump_pressure_bar"
    assert found["message"].endswith("(field table: default: data/field_tests.csv; hydraulic tests: hyd.csv; either "
                                     "may be the one in error)")


def test_implied_efficiency_above_one_is_flagged(defaults):
    f = canonical_rows()
    data = f.assign(engine_power_kw=f["engine_power_kw"] / 2).to_csv(index=False).encode()
    found = unit_warnings(_with_field(defaults, data))
    assert [w["column"] for w in found] == ["engine_power_kw"]
    assert "outside (0, 1)" in found[0]["message"]


def test_cli_lists_warnings_and_strict_fails(tmp_path, capsys):
    path = tmp_path / "logger.csv"
    path.write_bytes(logger_export(pressure="Pressure"))
    assert main(["validate", "--field", str(path), "--json"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["warnings"] == [{"column": "pump_pressure_bar", "message": doc["warnings"][0]["message"], "unit": "MPa",
                                "read": "bar", "against": "default: data/hydraulic_tests.csv"}]
    assert "pump_pressure_bar looks like MPa" in doc["warnings"][0]["message"] and "looks like MPa" in err
    assert main(["validate", "--field", str(path), "--json", "--strict"]) == 2
    capsys.readouterr()
    cal = tmp_path / "cal.json"
    assert main(["calibrate", "--field", str(path), "--out", str(cal), "--json", "--strict"]) == 2
    assert not cal.exists()
    assert json.loads(capsys.readouterr().out)["warnings"][0]["column"] == "pump_pressure_bar"
    assert main(["calibrate", "--field", str(path), "--out", str(cal), "--json"]) == 0
    assert cal.exists() and json.loads(capsys.readouterr().out)["warnings"][0]["column"] == "pump_pressure_bar"
    # with the unit in the header nothing is wrong
    path.write_bytes(logger_export())
    assert main(["calibrate", "--field", str(path), "--out", str(cal), "--json", "--strict"]) == 0
    assert json.loads(capsys.readouterr().out)["warnings"] == []

"""The command line asks for a unit a header leaves open ("Fuel consumption", "Flow") and reads it once ``--unit``
settles it, as the Data page's unit choices do (``unit_overrides``)."""

import json

import pandas as pd
import pytest

from collector_model.cli.main import main
from collector_model.defaults import FUEL_DENSITY_KG_PER_L
from collector_model.identify.calibration import Calibration
from collector_model.identify.validation import validate
from collector_model.inputs.spec import DATA_DIR

FIELD = pd.read_csv(DATA_DIR / "field_tests.csv")
PARAMETERS = ("hydraulic_efficiency", "pump_volumetric_efficiency", "pump_pressure_bar", "sprocket_torque_nm")


def run(capsys, *argv):
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # the argument parser's refusal
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def field_csv(path, **renamed):
    """The embedded field table with columns renamed (``{canonical: header}``) and, for the fuel, in litres per hour."""
    rows = FIELD.copy()
    if "fuel_rate_kg_per_h" in renamed:
        rows["fuel_rate_kg_per_h"] = rows["fuel_rate_kg_per_h"] / FUEL_DENSITY_KG_PER_L
    rows.rename(columns=renamed).to_csv(path, index=False)
    return path


def test_a_fuel_header_without_a_unit_is_refused_until_settled(capsys, tmp_path, cal):
    path = field_csv(tmp_path / "consumption.csv", fuel_rate_kg_per_h="Fuel consumption")
    out = tmp_path / "c.json"
    code, _, err = run(capsys, "calibrate", "--field", path, "--out", out)
    assert code == 2 and not out.exists()
    [line] = err.strip().splitlines()
    assert line.startswith(f"error: file '{path.name}', column 'fuel_rate_kg_per_h': the header 'Fuel consumption' "
                           "does not say its unit"), line
    assert "--unit fuel_rate_kg_per_h=UNIT with UNIT one of kg/h," in line and "L/h" in line

    code, _, err = run(capsys, "calibrate", "--field", path, "--unit", "fuel_rate_kg_per_h=L/h", "--out", out)
    assert code == 0, err
    settled = Calibration.load(out)
    for name in PARAMETERS:  # litres per hour at the density converted back: the embedded table's calibration
        assert getattr(settled, name) == pytest.approx(getattr(cal, name), rel=1e-9), name


def test_a_flow_header_without_a_unit_is_refused_by_validate_and_settled_for_one_table(capsys, tmp_path, ds, cal):
    path = field_csv(tmp_path / "flow.csv", pump_flow_l_per_min="Flow")
    code, _, err = run(capsys, "validate", "--field", path, "--json")
    assert code == 2 and "column 'pump_flow_l_per_min': the header 'Flow' does not say its unit" in err
    assert len(err.strip().splitlines()) == 1
    code, settled, err = run(capsys, "validate", "--field", path, "--unit", "field.pump_flow_l_per_min=L/min", "--json")
    assert code == 0, err
    embedded = validate(cal, ds.field).metrics  # the embedded table's flows, read in L/min
    assert json.loads(settled)["hydraulic_power"]["r2"] == pytest.approx(embedded["hydraulic_power"]["r2"], rel=1e-12)
    assert json.loads(settled)["fuel_rate"]["mape_pct"] == pytest.approx(embedded["fuel_rate"]["mape_pct"], rel=1e-12)


def test_mpa_under_a_bar_header_settled_on_the_command_line(capsys, tmp_path):
    rows = FIELD.drop(columns=["sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw", "engine_power_kw"])
    rows.assign(pump_pressure_bar=rows["pump_pressure_bar"] / 10.0).to_csv(tmp_path / "mpa.csv", index=False)
    calibrate = ("calibrate", "--field", tmp_path / "mpa.csv", "--strict", "--json", "--out", tmp_path / "c.json")
    code, _, err = run(capsys, *calibrate)
    assert code == 2 and "pump_pressure_bar looks like MPa" in err  # the unit cross-check suspects it
    code, out, err = run(capsys, *calibrate, "--unit", "pump_pressure_bar=MPa")
    assert code == 0, err
    doc = json.loads(out)
    # the representative pressure is the field mean: 146.06 bar, read from 14.606 MPa
    assert doc["warnings"] == [] and doc["pump_pressure_bar"] == pytest.approx(rows["pump_pressure_bar"].mean(), rel=1e-9)


@pytest.mark.parametrize("setting, expected", [
    ("fuel_rate_kg_per_h=L/hour", "column 'fuel_rate_kg_per_h': unknown unit 'L/hour'"),  # the last one counts
    ("engine_power_hp=hp", "--unit engine_power_hp=hp: no table given on the command line has the column"),
    ("fields.fuel_rate_kg_per_h=L/h", "'fields' is not a table"),
    ("fuel_rate_kg_per_h", "is not COLUMN=UNIT"),
])
def test_a_bad_unit_setting_is_one_line(capsys, tmp_path, setting, expected):
    path = field_csv(tmp_path / "consumption.csv", fuel_rate_kg_per_h="Fuel consumption")
    code, _, err = run(capsys, "validate", "--field", path, "--unit", "fuel_rate_kg_per_h=L/h", "--unit", setting)
    assert code == 2 and expected in err, err
    assert len(err.strip().splitlines()) == 1


def test_a_project_asks_the_unit_and_keeps_the_one_settled(capsys, tmp_path, monkeypatch, ds, cal):
    from collector_model.projects import Store, session

    url = f"sqlite:///{tmp_path / 'units.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    path = field_csv(tmp_path / "consumption.csv", fuel_rate_kg_per_h="Fuel consumption")
    code, _, err = run(capsys, "projects", "create", "Field 2026", "--field", path)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "column 'fuel_rate_kg_per_h': the header 'Fuel consumption' does not say its unit" in err
    assert "calibrate --project 'Field 2026' --field FILE --unit fuel_rate_kg_per_h=UNIT" in err
    assert run(capsys, "projects", "create", "Field 2026")[0] == 0
    code, _, err = run(capsys, "calibrate", "--project", "Field 2026", "--field", path, "--unit", "fuel_rate_kg_per_h=L/h")
    assert code == 0, err
    store = Store(url)
    _opened, ws = session.open_project(store, store.find("Field 2026").id)
    assert ws.uploads["field"].unit_overrides == {"fuel_rate_kg_per_h": "L/h"}  # as the Data page records
    # read again from the project, the litres per hour are the embedded table's kilograms
    fuel = ws.workbench.datasets.field["fuel_rate_kg_per_h"].to_numpy()
    assert fuel == pytest.approx(ds.field["fuel_rate_kg_per_h"].to_numpy(), rel=1e-12)
    assert ws.workbench.calibration.hydraulic_efficiency == pytest.approx(cal.hydraulic_efficiency, rel=1e-9)

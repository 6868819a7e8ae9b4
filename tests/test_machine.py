"""The machine drives ranges and checks: search and map ranges, ratings against the full-load curve, the machine a
calibration carries, the study's tables borrowed by another machine."""

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from test_calibration import as_schema_2

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration, calibrate
from collector_model.identify.machine import full_load_flags, machine_mismatch
from collector_model.inputs.datasets import DATA_DIR, LOADERS, default_datasets, loader_options
from collector_model.inputs.spec import MachineSpec
from collector_model.model import engine
from collector_model.model.fieldwork import field_economics
from collector_model.model.simulation import Scenario, simulate
from collector_model.studies import ranges

STUDY = MachineSpec.from_toml()


@pytest.fixture(scope="module")
def default_cal():
    return calibrate(default_datasets()).calibration


def test_study_ranges_come_from_its_specification(default_cal):
    (lo, hi), reason = ranges.search_range(default_cal)
    assert (lo, hi) == (1700.0, 2600.0) and "machine specification" in reason  # Table 5: 105 N m at 1700, rated 2600
    assert ranges.map_range(default_cal)[0] == (1000.0, 2800.0)  # idle to maximum speed
    span, default = ranges.travel_speed_range(default_cal)
    assert span == (0.0, pytest.approx(0.9 * 2800 / 2600)) and default == (0.0, 0.9)


def test_ranges_fall_back_on_the_curve_and_stay_inside_it(default_cal):
    no_torque_speed = replace(default_cal, machine=replace(STUDY, max_torque_speed_rpm=None, idle_speed_rpm=600.0))
    curve = default_cal.full_load
    peak = curve.engine_speed_rpm[max(range(len(curve.torque_nm)), key=curve.torque_nm.__getitem__)]
    (lo, _hi), reason = ranges.search_range(no_torque_speed)
    assert lo == peak and "full-load curve" in reason
    assert ranges.map_range(no_torque_speed)[0][0] == curve.engine_speed_rpm[0]  # 600 rpm is below the curve
    (lo, hi), reason = ranges.search_range(replace(default_cal, machine=None))
    assert (lo, hi) == (1700.0, 2600.0) and "study's default" in reason


def test_ratings_are_checked_against_the_full_load_curve():
    curve = default_datasets().full_load
    assert full_load_flags(STUDY, curve) == []  # the reconstructed curve passes through the published ratings
    flags = full_load_flags(replace(STUDY, rated_power_kw=30.0, max_torque_nm=140.0, max_speed_rpm=3000.0), curve)
    assert len(flags) == 3
    assert "rated power 30 kW at 2600 rpm, but the full-load curve gives 25.4 kW" in flags[0]
    assert "maximum torque 140 N m" in flags[1] and "maximum speed 3000 rpm lies outside" in flags[2]


def test_calibration_carries_its_machine_and_data_digest(default_cal, tmp_path):
    assert default_cal.machine == STUDY and len(default_cal.data_digest) == 64
    back = Calibration.from_json(default_cal.to_json())
    assert back == default_cal
    # the digest follows the content, not the file names
    ds = default_datasets()
    assert ds.with_table("field", ds.field, "elsewhere.csv").digest() == ds.digest()
    assert ds.with_table("field", ds.field.assign(fuel_rate_kg_per_h=ds.field.fuel_rate_kg_per_h * 1.01),
                         "f.csv").digest() != ds.digest()
    # a version-1 file (no machine, no digest) still loads
    doc = json.loads(default_cal.to_json())
    del doc["machine"], doc["data_digest"]
    old = Calibration.from_dict({**as_schema_2(doc), "schema_version": 1})
    assert old.machine is None and old.hydraulic_efficiency == default_cal.hydraulic_efficiency
    assert machine_mismatch(old, STUDY) is None and machine_mismatch(default_cal, STUDY) is None
    text = machine_mismatch(default_cal, replace(STUDY, sprocket_pitch_diameter_mm=220.0))
    assert "another machine" in text and "sprocket_pitch_diameter_mm 191.0 vs 220.0" in text


def test_calibration_names_the_study_tables_another_machine_borrows():
    ds = default_datasets()
    assert ds.borrowed_tables() == [] and "borrowed" not in calibrate(ds).calibration.provenance
    other = ds.with_table("machine", replace(STUDY, rated_power_kw=26.0), "m.toml")
    borrowed = other.borrowed_tables()
    assert borrowed == ["field condition summaries", "hydraulic-only stationary tests", "no-load fuel samples",
                        "engine full-load curve", "HST reference efficiency curve"]
    assert calibrate(other).calibration.provenance["borrowed"].startswith("the study's field condition summaries, ")


def _field_without_derived(tmp_path):
    field = pd.read_csv(DATA_DIR / "field_tests.csv").drop(columns=["sprocket_speed_rpm", "driving_power_kw"])
    path = tmp_path / "field.csv"
    field.to_csv(path, index=False)
    return path


def test_validate_reads_the_data_against_the_calibrations_machine(tmp_path, capsys):
    machine = tmp_path / "m.toml"
    machine.write_text(replace(STUDY, sprocket_pitch_diameter_mm=220.0).to_toml())
    field = _field_without_derived(tmp_path)
    cal = tmp_path / "c.json"
    assert main(["calibrate", "--machine", str(machine), "--field", str(field), "--out", str(cal)]) == 0
    capsys.readouterr()
    assert main(["validate", "--machine", str(machine), "--field", str(field), "--json"]) == 0
    with_machine = capsys.readouterr().out
    # no --machine: the sprocket speed is derived with the calibration's 220 mm, not the study's 191 mm
    assert main(["validate", "--calibration", str(cal), "--field", str(field), "--json"]) == 0
    assert capsys.readouterr().out == with_machine
    assert main(["validate", "--calibration", str(cal), "--machine", str(DATA_DIR / "machine_spec.toml"),
                 "--field", str(field), "--json"]) == 0
    assert "warning: the calibration was identified for another machine" in capsys.readouterr().err


def test_optimum_search_follows_the_machine_and_help_says_so(tmp_path, capsys):
    machine = tmp_path / "m.toml"
    machine.write_text(replace(STUDY, max_torque_speed_rpm=2000.0).to_toml())
    assert main(["optimum", "--travel-speed", "0.1:0.1:0.1", "--machine", str(machine), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)[0]["engine_speed_rpm"] >= 2000.0  # the study's optimum, 1700 rpm, is below
    assert "warning: the machine specification is not the study's" in captured.err
    with pytest.raises(SystemExit):
        main(["optimum", "--help"])
    assert "maximum-torque speed to its rated speed" in capsys.readouterr().out


def test_set_speed_with_fuel_only_hydraulic_tests(tmp_path, capsys, default_cal):
    # hydraulic tests with fuel only, consistent with the field Willans line: engine power is derived from fuel
    hyd = pd.read_csv(DATA_DIR / "hydraulic_tests.csv")
    hyd["fuel_rate_kg_per_h"] = engine.fuel_rate(hyd["engine_speed_rpm"], hyd["engine_power_kw"], default_cal.willans)
    path = tmp_path / "h.csv"
    hyd.to_csv(path, index=False)
    args = ["optimum", "--travel-speed", "0.2:0.6:0.2", "--set-speed", "--json"]
    assert main([*args, "--hydraulic", str(path)]) == 0
    with_power = capsys.readouterr().out
    hyd.drop(columns=["engine_power_kw"]).to_csv(path, index=False)
    assert main([*args, "--hydraulic", str(path)]) == 0
    without = capsys.readouterr().out
    assert _close(without, with_power) and len(json.loads(without)) == 3


def _close(a, b):
    rows_a, rows_b = json.loads(a), json.loads(b)
    return all(ra[k] == pytest.approx(rb[k], rel=1e-9) for ra, rb in zip(rows_a, rows_b, strict=True) for k in ra
               if isinstance(ra[k], float))


def test_relief_width_and_variable_flow_follow_the_machine(default_cal):
    other = replace(default_cal, machine=replace(STUDY, relief_pressure_bar=250.0, collecting_width_mm=1500.0,
                                                 variable_pump_flow_l_per_min=12.0))
    sc = Scenario().for_machine(other)
    assert (sc.relief_pressure_bar, sc.working_width_m, sc.variable_flow_l_per_min) == (250.0, 1.5, 12.0)
    assert Scenario(relief_pressure_bar=300.0).for_machine(other).relief_pressure_bar == 300.0  # the scenario's wins
    # a specification without the keys: the study's values
    bare = replace(default_cal, machine=replace(STUDY, relief_pressure_bar=None, collecting_width_mm=None))
    assert Scenario().for_machine(bare).working_width_m == 1.24 and Scenario().for_machine(bare).relief_pressure_bar == 220
    frame = simulate(np.array([2300.0]), np.array([0.5]), default_cal).to_frame()
    wide, study = field_economics(frame, Scenario(), other), field_economics(frame, Scenario(), default_cal)
    assert wide["fuel_l_per_ha"][0] == pytest.approx(study["fuel_l_per_ha"][0] * 1.24 / 1.5, rel=1e-12)
    # relief events at the machine's 250 bar demand more than at 220 bar
    high, low = simulate(2300.0, 0.5, other), simulate(2300.0, 0.5, default_cal)
    q = float(low.pump_flow_l_per_min)
    extra = (250.0 - 220.0) * q / 600 / default_cal.hydraulic_efficiency
    assert float(high.relief_engine_power_kw) - float(low.relief_engine_power_kw) == pytest.approx(extra, rel=1e-9)
    pumped = simulate(2300.0, 0.5, other, Scenario(pump="variable"))
    assert float(pumped.pump_flow_l_per_min) == 12.0


def test_sensor_ranges_of_the_machine_bound_the_inputs(tmp_path):
    hyd = pd.read_csv(DATA_DIR / "hydraulic_tests.csv").drop(columns=["hydraulic_power_kw"])
    hyd = hyd.assign(pump_pressure_bar=252.0, pump_flow_l_per_min=5.0)
    path = tmp_path / "h.csv"
    hyd.to_csv(path, index=False)
    with pytest.raises(InputError, match=r"column 'pump_pressure_bar'.*value 252 is outside.*<= 250"):
        LOADERS["hydraulic"](path, **loader_options("hydraulic", STUDY))
    wide = replace(STUDY, pressure_sensor_max_bar=400.0)  # a 0-400 bar sensor
    assert (LOADERS["hydraulic"](path, **loader_options("hydraulic", wide))["pump_pressure_bar"] == 252.0).all()

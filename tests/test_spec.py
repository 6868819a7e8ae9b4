"""The machine specification: read from TOML, written back exactly, bad files refused, used by calibration."""

from dataclasses import replace

import pytest

from collector_model.cli import main as cli
from collector_model.errors import InputError
from collector_model.identify.calibration import calibrate
from collector_model.inputs.spec import DATA_DIR, MachineSpec
from collector_model.workbench import state as workbench


def test_default_file_is_the_study_machine():
    spec = MachineSpec.from_toml()
    assert spec.pump_displacement_cc_per_rev == 14.0 and spec.rated_speed_rpm == 2600.0
    assert spec.pump_speed_ratio == pytest.approx(21 / 30)  # "Engine : Pump = 30 : 21"
    assert spec.max_travel_speed_m_per_s == 0.9 and spec.sprocket_pitch_diameter_mm == 191.0


def test_toml_round_trip_is_exact():
    spec = replace(MachineSpec.from_toml(), pump_displacement_cc_per_rev=16.5, pump_speed_ratio=0.8125, rated_power_kw=30.0)
    assert MachineSpec.from_toml(spec.to_toml().encode()) == spec


@pytest.mark.parametrize("text,pattern", [
    ("[hst]\nmax_travel_speed_low_range_mps = 0.9\n", r"lacks or mistypes \[hydraulic_working_system\]"),
    ((DATA_DIR / "machine_spec.toml").read_text().replace("pump_displacement_cc_per_rev = 14",
                                                          "pump_displacement_cc_per_rev = -14"),
     r"\[hydraulic_working_system\] pump_displacement_cc_per_rev = -14 must be a positive number"),
    ((DATA_DIR / "machine_spec.toml").read_text().replace("[30, 21]", "[30]"), r"engine_to_pump_pulley.*\(engine, pump\)"),
    ("not = [toml", r"not valid TOML"),
])
def test_bad_specification_is_refused(text, pattern):
    with pytest.raises(InputError, match=pattern) as info:
        MachineSpec.from_toml(text.encode(), "m.toml")
    assert "file 'm.toml'" in str(info.value)


def test_calibration_uses_the_machine_of_the_datasets(ds):
    bigger = ds.with_table("machine", replace(MachineSpec.from_toml(), pump_displacement_cc_per_rev=15.0), "m.toml")
    a, b = calibrate(ds).calibration, calibrate(bigger).calibration
    # the same measured flows from a larger pump: volumetric efficiency lower by 14/15
    assert b.pump_volumetric_efficiency == pytest.approx(a.pump_volumetric_efficiency * 14 / 15, rel=1e-12)
    assert b.pump_displacement_cc_per_rev == 15.0


def test_cli_machine_option(tmp_path, capsys):
    path = tmp_path / "m.toml"
    path.write_text(replace(MachineSpec.from_toml(), max_travel_speed_m_per_s=1.0).to_toml())
    assert cli.main(["optimum", "--travel-speed", "0.95:0.95:0.1", "--machine", str(path), "--json"]) == 0
    assert '"feasible": true' in capsys.readouterr().out  # 0.95 m/s is out of reach with 0.9 m/s at 2600 rpm
    assert cli.main(["optimum", "--travel-speed", "0.95:0.95:0.1", "--json"]) == 0
    assert '"feasible": false' in capsys.readouterr().out


def test_workbench_applies_a_machine_and_keeps_the_state_on_a_bad_one():
    wb = workbench.initial_workbench()
    new = workbench.apply_machine_spec(wb, replace(MachineSpec.from_toml(), rated_power_kw=30.0).to_toml().encode(), "m.toml")
    assert new.datasets.machine.rated_power_kw == 30.0 and new.token != wb.token
    with pytest.raises(InputError, match="file 'bad.toml'"):
        workbench.apply_machine_spec(wb, b"[engine]\n", "bad.toml")
    back = workbench.restore_default(new, "machine")
    assert back.token == wb.token

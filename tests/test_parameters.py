"""Parameter metadata declared once on the dataclass fields: validators, widgets and docs read the same bounds."""

import re
from pathlib import Path

import pytest

from collector_model.errors import InputError
from collector_model.inputs.scenarios import SCENARIO_KEYS, load_scenario, scenario_key_reference
from collector_model.inputs.spec import MachineSpec
from collector_model.model.simulation import Scenario
from collector_model.parameters import Parameter, parameters
from collector_model.workbench.study_workbench import SCENARIO_NUMBERS, SCENARIO_WIDGETS

README = Path(__file__).resolve().parent.parent / "README.md"


def test_parameter_bounds_hand_checked():
    p = Parameter("Working width", "m", (0, 20, False))
    assert p.labelled == "Working width [m]" and p.expected == "a number > 0 and <= 20"
    assert [p.accepts(v) for v in (0, 1e-9, 20, 20.0001, float("nan"), True)] == [False, True, True, False, False, False]
    assert Parameter("Share", "-", (0, 1, True)).accepts(0)


@pytest.mark.parametrize("name", [n for n, p in parameters(Scenario).items() if p.bounds])
def test_scenario_validator_and_editor_follow_the_same_bounds(name):
    p = parameters(Scenario)[name]
    low, high, inclusive = p.bounds
    Scenario(**{name: float(high)})  # the upper bound is accepted
    with pytest.raises(InputError, match=f"scenario {name} = .* is impossible"):
        Scenario(**{name: float(high) * 1.001 + 1e-9})
    if not inclusive:
        with pytest.raises(InputError, match="impossible"):
            Scenario(**{name: float(low)})
    if name in SCENARIO_WIDGETS:
        label, lo, hi, _step, _fmt, _help = SCENARIO_NUMBERS[name]
        assert label == p.labelled and hi == high
        Scenario(**{name: lo})  # the editor's smallest value is a valid scenario


def test_scenario_file_keys_come_from_the_metadata():
    keys = {row["key"] for row in scenario_key_reference()}
    assert "hydraulics.flow_l_per_min" in keys and "hydraulics.enabled" in keys
    assert SCENARIO_KEYS[("hydraulics", "flow_l_per_min")] == "variable_flow_l_per_min"
    # a bound declared on the field is what the file reader enforces, named by its file key
    with pytest.raises(InputError, match=r"column 'driving\.max_travel_speed_m_per_s'.*<= 5"):
        load_scenario("[driving]\nmax_travel_speed_m_per_s = 6.0\n")


def test_readme_scenario_reference_matches_the_metadata():
    text = README.read_text(encoding="utf-8")
    block = re.search(r"A \*\*scenario\*\*.*?```toml\n(.*?)```", text, re.S).group(1)
    table, seen = None, {}
    for line in block.splitlines():
        if m := re.match(r"\[(\w+)\]", line):
            table = m.group(1)
        elif m := re.match(r"(\w+) = [^#]*(?:# (.*))?", line):
            seen[(table, m.group(1))] = m.group(2) or ""
    documented = seen
    assert set(documented) == set(SCENARIO_KEYS) | {("hydraulics", "enabled")}
    for key, field_name in SCENARIO_KEYS.items():
        unit = parameters(Scenario)[field_name].unit
        if unit:
            assert documented[key].startswith(f"[{unit}]"), (key, documented[key])


def test_machine_spec_reads_its_bounds_and_keys_from_the_metadata():
    meta = parameters(MachineSpec)
    assert meta["sprocket_pitch_diameter_mm"].key == ("driving_unit", "sprocket_pitch_diameter_mm")
    text = MachineSpec.from_toml().to_toml().replace("sprocket_pitch_diameter_mm = 191.0", "sprocket_pitch_diameter_mm = 5000.0")
    with pytest.raises(InputError, match=r"sprocket_pitch_diameter_mm = 5000.0 is implausible.*<= 2000 mm"):
        MachineSpec.from_toml(text.encode(), "m.toml")

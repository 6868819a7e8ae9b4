"""Property tests: calibration JSON, scenario TOML and machine specifications with values out of range or of the
wrong type are refused with an InputError naming the key; values inside the declared bounds are accepted."""

from __future__ import annotations

import json
import math

import tomli_w
from hostile_inputs import SPEC
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration, default_calibration
from collector_model.inputs.scenarios import load_scenario
from collector_model.inputs.spec import MachineSpec
from collector_model.model.simulation import Scenario
from collector_model.parameters import parameters

DEFAULT = json.loads(default_calibration().to_json())
#: Values of no numeric type: text, booleans, null, lists, objects, and integers beyond the float range.
WRONG_TYPES = st.one_of(st.text(max_size=5), st.booleans(), st.none(), st.lists(st.floats(), max_size=2),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2), st.just(10**400))
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _out_of(p):
    """Numbers outside a Parameter's bounds (and non-finite numbers)."""
    low, high, inclusive = p.bounds
    below = st.floats(max_value=low, exclude_max=inclusive, allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=high, exclude_min=True, allow_nan=False, allow_infinity=True)
    return st.one_of(below, above, st.just(math.nan))


#: Top-level calibration numbers with the rule a plausible value obeys.
CAL_NUMBERS = {
    "hydraulic_efficiency": (0.0, 1.0), "pump_volumetric_efficiency": (0.0, 1.0), "pump_pressure_bar": (0.0, 400.0),
    "sprocket_torque_nm": (0.0, 10000.0), "pump_displacement_cc_per_rev": (0.0, 1000.0),
    "pump_speed_ratio": (0.0, 10.0),
}


@SETTINGS
@given(key=st.sampled_from(sorted(CAL_NUMBERS)), data=st.data())
def test_calibration_out_of_range_is_refused_naming_the_key(key, data):
    low, high = CAL_NUMBERS[key]
    value = data.draw(st.one_of(st.floats(max_value=low, allow_nan=False, allow_infinity=False),
                                st.floats(min_value=high, exclude_min=True, allow_nan=False, allow_infinity=False)))
    doc = {**DEFAULT, key: value}
    try:
        Calibration.from_dict(doc, "c.json")
    except InputError as exc:
        assert key in str(exc) and exc.file == "c.json"
    else:
        raise AssertionError(f"{key} = {value} accepted")


@SETTINGS
@given(path=st.sampled_from(["hydraulic_efficiency", "pump_pressure_bar", "hst.correction_factor",
                             "willans.no_load.intercept_kg_per_h", "reference_engine_speed_rpm", "overridden",
                             "provenance"]), value=WRONG_TYPES)
def test_calibration_wrong_type_is_refused(path, value):
    doc = json.loads(json.dumps(DEFAULT))
    *parents, last = path.split(".")
    target = doc
    for p in parents:
        target = target[p]
    if path == "overridden" and isinstance(value, list) and not value:
        value = [value]  # an empty list is valid: nothing overridden
    if path == "provenance" and isinstance(value, dict) and all(isinstance(v, str) for v in value.values()):
        value = 3
    target[last] = value
    try:
        Calibration.from_dict(doc, "c.json")
    except InputError as exc:
        assert exc.file == "c.json"
    else:
        raise AssertionError(f"{path} = {value!r} accepted")


@SETTINGS
@given(eta=st.floats(0.05, 1.0), pressure=st.floats(1.0, 400.0), torque=st.floats(1.0, 10000.0),
       factor=st.floats(0.5, 1.18))
def test_plausible_calibrations_are_accepted(eta, pressure, torque, factor):
    doc = json.loads(json.dumps(DEFAULT))
    doc.update(hydraulic_efficiency=eta, pump_pressure_bar=pressure, sprocket_torque_nm=torque)
    doc["hst"]["correction_factor"] = factor
    cal = Calibration.from_dict(doc)
    assert Calibration.from_json(cal.to_json()) == cal


SCENARIO_NUMBERS = {name: p for name, p in parameters(Scenario).items() if p.bounds is not None}


def _scenario_toml(name, value):
    table, key = SCENARIO_NUMBERS[name].key
    return tomli_w.dumps({table: {key: value}}) if not isinstance(value, int) or abs(value) < 10**300 \
        else f"[{table}]\n{key} = {value}\n"


@SETTINGS
@given(name=st.sampled_from(sorted(SCENARIO_NUMBERS)), data=st.data())
def test_scenario_out_of_range_or_mistyped_is_refused_naming_the_key(name, data):
    p = SCENARIO_NUMBERS[name]
    value = data.draw(st.one_of(_out_of(p).filter(math.isfinite), WRONG_TYPES.filter(lambda v: v is not None)))
    if isinstance(value, dict):
        value = [value]  # a TOML table here would be a sub-table, refused as an unknown key elsewhere
    table, key = p.key
    try:
        load_scenario(_scenario_toml(name, value).encode(), "s.toml")
    except InputError as exc:
        assert f"{table}.{key}" in str(exc) and exc.file == "s.toml", str(exc)
    else:
        raise AssertionError(f"{table}.{key} = {value!r} accepted")


@SETTINGS
@given(name=st.sampled_from(sorted(SCENARIO_NUMBERS)), data=st.data())
def test_scenario_within_bounds_is_accepted(name, data):
    low, high, inclusive = SCENARIO_NUMBERS[name].bounds
    value = data.draw(st.floats(low, high, exclude_min=not inclusive, allow_nan=False))
    if name == "relief_pressure_bar":
        value = max(value, 200.0)  # the relief valve opens at or above the working pressure
    scenario = load_scenario(_scenario_toml(name, value).encode(), "s.toml")
    assert getattr(scenario, name) == value


MACHINE = parameters(MachineSpec)
#: Keys a single bound governs (the engine speeds and the pulley are also bound by relations between them).
MACHINE_SIMPLE = ["pump_displacement_cc_per_rev", "rated_power_kw", "max_torque_nm", "relief_pressure_bar",
                  "collecting_width_mm"]


def _machine_toml(field_name, value_text):
    table, key = MACHINE[field_name].key
    lines, section = [], None
    for line in SPEC.splitlines():
        if line.startswith("["):
            section = line.strip("[] ")
        elif section == table and line.split("=")[0].strip() == key:
            line = f"{key} = {value_text}"
        lines.append(line)
    return "\n".join(lines).encode()


@SETTINGS
@given(field_name=st.sampled_from(MACHINE_SIMPLE), data=st.data())
def test_machine_out_of_range_or_mistyped_is_refused_naming_the_key(field_name, data):
    p = MACHINE[field_name]
    value = data.draw(st.one_of(_out_of(p), WRONG_TYPES.filter(lambda v: v is not None and not isinstance(v, dict))))
    text = tomli_w.dumps({"v": value}).split("=", 1)[1].strip() if not isinstance(value, int) or abs(value) < 10**300 \
        else str(value)
    table, key = p.key
    try:
        MachineSpec.from_toml(_machine_toml(field_name, text), "m.toml")
    except InputError as exc:
        assert f"{table}.{key}" in str(exc), str(exc)
    else:
        raise AssertionError(f"[{table}] {key} = {text} accepted")


@SETTINGS
@given(field_name=st.sampled_from(MACHINE_SIMPLE), data=st.data())
def test_machine_within_bounds_is_accepted(field_name, data):
    low, high, _inclusive = MACHINE[field_name].bounds
    value = data.draw(st.floats(low, high, exclude_min=True, allow_nan=False))
    text = _machine_toml(field_name, repr(value))
    assert text != SPEC.encode(), "the key is in the study's file"
    spec = MachineSpec.from_toml(text, "m.toml")
    assert getattr(spec, field_name) == value

"""The machine specification (article Tables 1, 2 and 5) as a frozen dataclass loaded from TOML."""

from __future__ import annotations

import functools
from dataclasses import MISSING, dataclass, fields
from fractions import Fraction
from pathlib import Path

import tomli_w

from collector_model.errors import InputError, is_finite_number
from collector_model.files import read_regular_bytes
from collector_model.inputs.documents import parse_toml
from collector_model.inputs.embedded import DATA_DIR
from collector_model.inputs.spec_plausibility import check_machine
from collector_model.parameters import parameter, parameters

#: The study's machine, in ``DATA_DIR``.
MACHINE_SPEC_FILE = "machine_spec.toml"
#: Fields written in the file as a range ``[low, high]`` of which the model reads the upper end.
_RANGE_MAXIMA = ("pressure_sensor_max_bar", "hydraulic_flowmeter_max_l_per_min")


@dataclass(frozen=True)
class MachineSpec:
    """The machine constants the model reads; ``None`` for an optional key the file leaves out.

    Each field's label, unit, bounds, help and place in the TOML file are declared once in its
    metadata (:func:`collector_model.parameters.parameters`); :meth:`from_toml` checks them. Keys
    of the file the model does not read (mass, dimensions, oil, ...) are kept there for people.

    Attributes
    ----------
    pump_displacement_cc_per_rev : float
        Gear pump displacement [cm3/rev].
    pump_speed_ratio : float
        Pump speed / engine speed [-]; 21/30 from the "Engine : Pump = 30 : 21" pulley.
    max_travel_speed_m_per_s : float
        Travel speed at full HST displacement and the reference engine speed, low range [m/s].
    reference_engine_speed_rpm : float
        Engine speed for ``max_travel_speed_m_per_s`` [rpm].
    sprocket_pitch_diameter_mm : float
        Drive sprocket pitch circle diameter [mm].
    rated_power_kw, rated_speed_rpm : float
        Rated engine power [kW] at rated speed [rpm]: the ASABE baseline's reference and the top of the
        default optimum search.
    max_torque_nm, max_torque_speed_rpm : float or None
        Maximum engine torque [N m] at its speed [rpm]: the bottom of the default optimum search.
    idle_speed_rpm, max_speed_rpm : float or None
        Idle and maximum (high idle) engine speed [rpm]: the default span of maps.
    displacement_cc, stroke_mm : float or None
        Engine displacement [cm3] and stroke [mm]: engine scaling by the normalised Willans line.
    min_stable_speed_rpm, rotating_inertia_kg_m2, governor_time_constant_s : float or None
        Lowest stable engine speed [rpm], rotating inertia reflected to the crankshaft [kg m2] and the governor's
        first-order lag [s] of the dynamic model (:mod:`collector_model.model.dynamics`); defaults when absent.
    relief_pressure_bar : float or None
        Relief valve setting of the working hydraulics [bar].
    variable_pump_flow_l_per_min : float or None
        Flow a variable pump would hold [L/min], the scenario default.
    collecting_width_mm : float or None
        Working width [mm].
    pressure_sensor_max_bar, hydraulic_flowmeter_max_l_per_min : float or None
        Upper ends of the pressure sensor [bar] and hydraulic flowmeter [L/min] ranges: measured values
        above them are refused.
    """

    pump_displacement_cc_per_rev: float = parameter(
        label="Pump displacement", unit="cm3/rev", bounds=(0, 1000, False),
        key=("hydraulic_working_system", "pump_displacement_cc_per_rev"))
    pump_speed_ratio: float = parameter(
        label="Pump speed / engine speed", unit="-", bounds=(0, 10, False),
        key=("hydraulic_working_system", "engine_to_pump_pulley"),
        help="Written in the file as the pulley [engine, pump], e.g. [30, 21].")
    max_travel_speed_m_per_s: float = parameter(
        label="Travel speed at full HST displacement and reference speed", unit="m/s", bounds=(0, 10, False),
        key=("hst", "max_travel_speed_low_range_mps"))
    reference_engine_speed_rpm: float = parameter(
        label="Engine speed of that travel speed", unit="rpm", bounds=(0, 10000, False),
        key=("hst", "reference_engine_speed_rpm"))
    sprocket_pitch_diameter_mm: float = parameter(
        label="Sprocket pitch diameter", unit="mm", bounds=(0, 2000, False),
        key=("driving_unit", "sprocket_pitch_diameter_mm"))
    rated_power_kw: float = parameter(
        label="Rated engine power", unit="kW", bounds=(0, 1000, False), key=("engine", "rated_power_kw"))
    rated_speed_rpm: float = parameter(
        label="Rated engine speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "rated_speed_rpm"))
    max_torque_nm: float | None = parameter(
        None, label="Maximum engine torque", unit="N m", bounds=(0, 10000, False), key=("engine", "max_torque_nm"))
    max_torque_speed_rpm: float | None = parameter(
        None, label="Speed of maximum torque", unit="rpm", bounds=(0, 10000, False),
        key=("engine", "max_torque_speed_rpm"))
    idle_speed_rpm: float | None = parameter(
        None, label="Idle speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "idle_speed_rpm"))
    max_speed_rpm: float | None = parameter(
        None, label="Maximum engine speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "max_speed_rpm"))
    displacement_cc: float | None = parameter(
        None, label="Engine displacement", unit="cm3", bounds=(0, 100000, False), key=("engine", "displacement_cc"),
        help="Scales engines by displacement (engine sizing) and sets the default rotating inertia.")
    stroke_mm: float | None = parameter(
        None, label="Engine stroke", unit="mm", bounds=(0, 1000, False), key=("engine", "stroke_mm"),
        help="Mean piston speed of the normalised Willans line (engine sizing).")
    min_stable_speed_rpm: float | None = parameter(
        None, label="Lowest stable engine speed", unit="rpm", bounds=(0, 10000, False),
        key=("engine", "min_stable_speed_rpm"),
        help="Below it the engine stalls (transients). Default: the idle speed, else the full-load curve's lowest speed.")
    rotating_inertia_kg_m2: float | None = parameter(
        None, label="Rotating inertia at the crankshaft", unit="kg m2", bounds=(0, 1000, False),
        key=("engine", "rotating_inertia_kg_m2"),
        help="Engine, flywheel, pumps and drive reflected to the crankshaft (transients). Default: an assumption "
             "proportional to displacement.")
    governor_time_constant_s: float | None = parameter(
        None, label="Governor time constant", unit="s", bounds=(0, 10, False), key=("engine", "governor_time_constant_s"),
        help="First-order lag of the fuel rack behind the governor's demand (transients). Default: an assumption.")
    relief_pressure_bar: float | None = parameter(
        None, label="Relief valve setting", unit="bar", bounds=(0, 1000, False),
        key=("hydraulic_working_system", "relief_pressure_bar"))
    variable_pump_flow_l_per_min: float | None = parameter(
        None, label="Variable pump flow", unit="L/min", bounds=(0, 1000, False),
        key=("hydraulic_working_system", "variable_pump_flow_l_per_min"))
    collecting_width_mm: float | None = parameter(
        None, label="Working width", unit="mm", bounds=(0, 20000, False), key=("collector", "collecting_width_mm"))
    pressure_sensor_max_bar: float | None = parameter(
        None, label="Pressure sensor range, upper end", unit="bar", bounds=(0, 2000, False),
        key=("measurement", "pressure_sensor_range_bar"), help="Written in the file as [low, high].")
    hydraulic_flowmeter_max_l_per_min: float | None = parameter(
        None, label="Hydraulic flowmeter range, upper end", unit="L/min", bounds=(0, 2000, False),
        key=("measurement", "hydraulic_flowmeter_range_lpm"), help="Written in the file as [low, high].")

    @classmethod
    def from_toml(cls, source=DATA_DIR / MACHINE_SPEC_FILE, name=None):
        """Read a machine specification TOML (path or bytes; layout of ``data/machine_spec.toml``).

        Only the keys the model uses are read (see :meth:`to_toml`); other keys are kept for people.
        """
        if isinstance(source, (bytes, bytearray)):
            name, raw = name or "machine.toml", bytes(source)
        else:
            name = name or Path(source).name
            try:
                raw = read_regular_bytes(source, name)
            except OSError as exc:
                raise InputError(f"cannot read machine specification: {exc.strerror or exc}", file=name) from None
        doc = parse_toml(raw, name, "a TOML file in the layout of data/machine_spec.toml")
        values = {}
        for f in fields(cls):
            table, key = f.metadata["parameter"].key
            try:
                v = doc[table][key]
                if f.name == "pump_speed_ratio":
                    engine_teeth, pump_teeth = v
                    v = pump_teeth / engine_teeth
                elif f.name in _RANGE_MAXIMA:
                    _low, v = v
            except KeyError:
                if f.default is MISSING:
                    raise InputError(f"machine specification lacks or mistypes [{table}] {key}", file=name,
                                     column=f"{table}.{key}", expected=_expected(key)) from None
                continue
            except (TypeError, ValueError, ZeroDivisionError):
                raise InputError(f"machine specification lacks or mistypes [{table}] {key}", file=name, column=f"{table}.{key}",
                                 expected=_expected(key)) from None
            values[f.name] = v
        return cls.from_values(values, name, lambda n: "[{}] {}".format(*parameters(cls)[n].key))

    @classmethod
    def from_values(cls, values, name="machine", label=str):
        """A MachineSpec from ``{field: number}``, each number checked against its bounds (raises InputError).

        ``label(field)`` names a field in messages (its TOML key when read from a file).
        """
        meta = parameters(cls)
        unknown = set(values) - set(meta)
        if unknown:
            raise InputError(f"unknown machine constant(s) {', '.join(sorted(unknown))}", file=name,
                             expected=f"some of {', '.join(meta)}")
        checked = {}
        for field_name, v in values.items():
            if v is None:
                continue
            column = label(field_name).replace("[", "").replace("] ", ".")
            if not is_finite_number(v) or not v > 0:
                raise InputError(f"{label(field_name)} = {v!r} must be a positive number", file=name, column=column)
            p = meta[field_name]
            if not p.accepts(v):
                raise InputError(f"{label(field_name)} = {v!r} is implausible", file=name, column=column,
                                 expected=f"{p.expected} {p.unit}")
            checked[field_name] = float(v)
        missing = [f.name for f in fields(cls) if f.default is MISSING and f.name not in checked]
        if missing:
            raise InputError(f"machine specification lacks {', '.join(label(m) for m in missing)}", file=name,
                             expected="every required constant")
        return check_machine(cls(**checked), name)

    def to_dict(self):
        """``{field: value}`` of the constants given (optional ones left out are omitted)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None}

    def to_toml(self):
        """TOML text of the keys the model reads; :meth:`from_toml` reads it back to an equal MachineSpec."""
        tables = {}
        for f in fields(self):
            table, key = f.metadata["parameter"].key
            value = getattr(self, f.name)
            if value is None:
                continue
            if f.name == "pump_speed_ratio":
                # engine : pump pulley as integers where the ratio allows, else as (1, ratio)
                ratio = Fraction(value).limit_denominator(1000)
                value = [ratio.denominator, ratio.numerator] if float(ratio) == value else [1.0, value]
            elif f.name in _RANGE_MAXIMA:
                value = [0.0, value]
            tables.setdefault(table, {})[key] = value
        return tomli_w.dumps(tables)


@functools.lru_cache(maxsize=1)
def study_machine():
    """The study's machine specification (``data/machine_spec.toml``), read once (a frozen, shared value)."""
    return MachineSpec.from_toml()


def _expected(key):
    if key == "engine_to_pump_pulley":
        return "[30, 21] (engine, pump)"
    return "[low, high]" if key.endswith(("_range_bar", "_range_lpm")) else "a number"

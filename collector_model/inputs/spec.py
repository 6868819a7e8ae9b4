"""The machine specification (article Tables 1, 2 and 5) as a frozen dataclass loaded from TOML."""

from __future__ import annotations

from dataclasses import dataclass, fields
from fractions import Fraction
from pathlib import Path

import tomli_w

from collector_model.errors import InputError, is_finite_number
from collector_model.inputs.documents import parse_toml
from collector_model.inputs.embedded import DATA_DIR
from collector_model.inputs.plausibility import check_machine
from collector_model.parameters import parameter, parameters

#: The study's machine, in ``DATA_DIR``.
MACHINE_SPEC_FILE = "machine_spec.toml"


@dataclass(frozen=True)
class MachineSpec:
    """Published machine constants the model uses.

    Each field's label, unit, bounds and place in the TOML file are declared once in its metadata
    (:func:`collector_model.parameters.parameters`); :meth:`from_toml` checks them.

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
    static_mass_kg : float
        Vehicle mass with operators [kg].
    rear_wheel_radius_mm : float
        Radius in the Coulomb torque model [mm].
    coulomb_friction_coefficient : float
        [-]
    rated_power_kw : float
        [kW]
    rated_speed_rpm : float
        [rpm]
    idle_speed_rpm : float
        [rpm]
    max_speed_rpm : float
        [rpm]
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
    static_mass_kg: float = parameter(
        label="Mass with operators", unit="kg", bounds=(0, 100000, False), key=("collector", "static_mass_kg"))
    rear_wheel_radius_mm: float = parameter(
        label="Rear wheel radius", unit="mm", bounds=(0, 2000, False), key=("driving_unit", "rear_wheel_radius_mm"))
    coulomb_friction_coefficient: float = parameter(
        label="Coulomb friction coefficient", unit="-", bounds=(0, 5, False),
        key=("driving_unit", "coulomb_friction_coefficient"))
    rated_power_kw: float = parameter(
        label="Rated engine power", unit="kW", bounds=(0, 1000, False), key=("engine", "rated_power_kw"))
    rated_speed_rpm: float = parameter(
        label="Rated engine speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "rated_speed_rpm"))
    idle_speed_rpm: float = parameter(
        label="Idle speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "idle_speed_rpm"))
    max_speed_rpm: float = parameter(
        label="Maximum engine speed", unit="rpm", bounds=(0, 10000, False), key=("engine", "max_speed_rpm"))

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
                raw = Path(source).read_bytes()
            except OSError as exc:
                raise InputError(f"cannot read machine specification: {exc.strerror or exc}", file=name) from None
        doc = parse_toml(raw, name, "a TOML file in the layout of data/machine_spec.toml")
        values = {}
        for field_name, p in parameters(cls).items():
            table, key = p.key
            try:
                v = doc[table][key]
                if field_name == "pump_speed_ratio":
                    engine_teeth, pump_teeth = v
                    v = pump_teeth / engine_teeth
            except (KeyError, TypeError, ValueError, ZeroDivisionError):
                raise InputError(f"machine specification lacks or mistypes [{table}] {key}", file=name,
                                 column=f"{table}.{key}",
                                 expected="[30, 21] (engine, pump)" if key == "engine_to_pump_pulley" else "a number"
                                 ) from None
            if not is_finite_number(v) or not v > 0:
                raise InputError(f"[{table}] {key} = {v!r} must be a positive number", file=name, column=f"{table}.{key}")
            if not p.accepts(v):
                raise InputError(f"[{table}] {key} = {v!r} is implausible", file=name, column=f"{table}.{key}",
                                 expected=f"{p.expected} {p.unit}")
            values[field_name] = float(v)
        return check_machine(cls(**values), name)

    def to_toml(self):
        """TOML text of the keys the model reads; :meth:`from_toml` reads it back to an equal MachineSpec."""
        tables = {}
        for f in fields(self):
            table, key = f.metadata["parameter"].key
            value = getattr(self, f.name)
            if f.name == "pump_speed_ratio":
                # engine : pump pulley as integers where the ratio allows, else as (1, ratio)
                ratio = Fraction(value).limit_denominator(1000)
                value = [ratio.denominator, ratio.numerator] if float(ratio) == value else [1.0, value]
            tables.setdefault(table, {})[key] = value
        return tomli_w.dumps(tables)


#: Unit of each MachineSpec field.
MACHINE_UNITS = {name: p.unit for name, p in parameters(MachineSpec).items()}

"""The machine specification (article Tables 1, 2 and 5) as a frozen dataclass loaded from TOML."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields
from fractions import Fraction
from pathlib import Path

import tomli_w

from collector_model.errors import InputError, is_finite_number
from collector_model.inputs.embedded import DATA_DIR

#: The study's machine, in ``DATA_DIR``.
MACHINE_SPEC_FILE = "machine_spec.toml"


@dataclass(frozen=True)
class MachineSpec:
    """Published machine constants the model uses.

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

    pump_displacement_cc_per_rev: float = 14.0
    pump_speed_ratio: float = 21.0 / 30.0
    max_travel_speed_m_per_s: float = 0.9
    reference_engine_speed_rpm: float = 2600.0
    sprocket_pitch_diameter_mm: float = 191.0
    static_mass_kg: float = 3320.0
    rear_wheel_radius_mm: float = 95.5
    coulomb_friction_coefficient: float = 0.228
    rated_power_kw: float = 25.4
    rated_speed_rpm: float = 2600.0
    idle_speed_rpm: float = 1000.0
    max_speed_rpm: float = 2800.0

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
        try:
            doc = tomllib.loads(raw.decode("utf-8-sig"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise InputError(f"cannot read machine specification: {exc}", file=name,
                             expected="a TOML file in the layout of data/machine_spec.toml") from None
        values = {}
        for field_name, (table, key) in TOML_KEYS.items():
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
            values[field_name] = float(v)
        return cls(**values)

    def to_toml(self):
        """TOML text of the keys the model reads; :meth:`from_toml` reads it back to an equal MachineSpec."""
        tables = {}
        for f in fields(self):
            table, key = TOML_KEYS[f.name]
            value = getattr(self, f.name)
            if f.name == "pump_speed_ratio":
                # engine : pump pulley as integers where the ratio allows, else as (1, ratio)
                ratio = Fraction(value).limit_denominator(1000)
                value = [ratio.denominator, ratio.numerator] if float(ratio) == value else [1.0, value]
            tables.setdefault(table, {})[key] = value
        return tomli_w.dumps(tables)


#: Unit of each MachineSpec field.
MACHINE_UNITS = {
    "pump_displacement_cc_per_rev": "cm3/rev", "pump_speed_ratio": "-", "max_travel_speed_m_per_s": "m/s",
    "reference_engine_speed_rpm": "rpm", "sprocket_pitch_diameter_mm": "mm", "static_mass_kg": "kg",
    "rear_wheel_radius_mm": "mm", "coulomb_friction_coefficient": "-", "rated_power_kw": "kW", "rated_speed_rpm": "rpm",
    "idle_speed_rpm": "rpm", "max_speed_rpm": "rpm",
}

#: Where each MachineSpec field stands in the specification TOML: (table, key).
TOML_KEYS = {
    "pump_displacement_cc_per_rev": ("hydraulic_working_system", "pump_displacement_cc_per_rev"),
    "pump_speed_ratio": ("hydraulic_working_system", "engine_to_pump_pulley"),
    "max_travel_speed_m_per_s": ("hst", "max_travel_speed_low_range_mps"),
    "reference_engine_speed_rpm": ("hst", "reference_engine_speed_rpm"),
    "sprocket_pitch_diameter_mm": ("driving_unit", "sprocket_pitch_diameter_mm"),
    "static_mass_kg": ("collector", "static_mass_kg"),
    "rear_wheel_radius_mm": ("driving_unit", "rear_wheel_radius_mm"),
    "coulomb_friction_coefficient": ("driving_unit", "coulomb_friction_coefficient"),
    "rated_power_kw": ("engine", "rated_power_kw"),
    "rated_speed_rpm": ("engine", "rated_speed_rpm"),
    "idle_speed_rpm": ("engine", "idle_speed_rpm"),
    "max_speed_rpm": ("engine", "max_speed_rpm"),
}

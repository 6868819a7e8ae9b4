"""Dataset types: the columns of each input table (canonical names with units, synonyms, bounds) and the units a
header may leave open.

One :class:`DatasetType` per table the model is calibrated from (field conditions, hydraulic-only tests, no-load
fuel, the full-load curve, the HST reference curve); :mod:`collector_model.inputs.datasets` reads and checks files
against them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model import defaults as D
from collector_model.inputs.columns import header_key
from collector_model.inputs.units import column_units, header_unit

#: Density of diesel fuel [kg/L] used to convert volumetric fuel rates unless the user gives one.
DEFAULT_FUEL_DENSITY_KG_PER_L = D.FUEL_DENSITY_KG_PER_L

#: Columns whose unit the Data page offers to choose, with their unit labels (canonical first). Every
#: column with a unit in its name accepts every unit of its quantity (:func:`~collector_model.inputs.units.column_units`).
UNIT_CHOICES = {c: tuple(column_units(c)) for c in ("fuel_rate_kg_per_h", "pump_pressure_bar", "travel_speed_m_per_s")}

#: Columns whose unit a header without one leaves open (fuel by mass or volume, a flow per minute or per hour):
#: the Data page and the command line ask for it instead of assuming the canonical unit.
AMBIGUOUS_UNIT_COLUMNS = ("fuel_rate_kg_per_h", "pump_flow_l_per_min")


def unit_to_ask(column, header):
    """Whether ``column``'s unit must be asked: an ambiguous quantity (:data:`AMBIGUOUS_UNIT_COLUMNS`) under a
    header that writes no unit and is not the canonical name (``Fuel consumption``, ``Flow``)."""
    if column not in AMBIGUOUS_UNIT_COLUMNS or not header:
        return False
    return header_unit(column, header) is None and header_key(header) != header_key(column)


@dataclass(frozen=True)
class Column:
    """One column of a dataset type or one channel of a raw log.

    Attributes
    ----------
    name : str
        Canonical name, unit in the name.
    description : str
        What it holds, with its unit.
    required : bool
        Whether the dataset is unusable without it.
    synonyms : tuple of str
        Other header spellings matched automatically (compared normalised), alone or followed by a unit
        of :attr:`units`.
    numeric : bool
        Whether values must be finite numbers.
    bounds : tuple
        ``(low, high, low_inclusive)`` plausible range in the canonical unit.
    """

    name: str
    description: str
    required: bool = True
    synonyms: tuple = ()
    numeric: bool = True
    bounds: tuple = (0.0, np.inf, False)

    @property
    def units(self):
        """``{unit label: Unit}`` of the column's quantity (from the unit in its name), canonical first."""
        return column_units(self.name)

    @property
    def unit(self):
        """Canonical unit label ('' for text)."""
        return next(iter(self.units), "")


@dataclass(frozen=True)
class DatasetType:
    """A kind of CSV the tool reads.

    Attributes
    ----------
    key : str
    title : str
    columns : tuple of Column
    one_of : tuple of tuple of str
        Groups of optional columns of which at least one must be present.
    default_file : str
        File in ``data/`` holding the embedded default.
    """

    key: str
    title: str
    columns: tuple
    one_of: tuple = ()
    default_file: str = ""
    min_rows: int = 1

    def column(self, name):
        return next(c for c in self.columns if c.name == name)


_SPEED = (0.0, 5000.0, False)
# What loggers and spreadsheets write (compared as header keys, each alone or followed by a unit).
ENGINE_SPEED_NAMES = ("engine_speed", "engine_rpm", "rpm", "actual_engine_speed_rpm", "n_e", "n_eng", "n_engine",
                      "engine_revolutions", "engine_speed_actual", "motor_speed", "eng_speed", "engine")
TRAVEL_SPEED_NAMES = ("travel_speed", "travel_speed_mps", "speed_m_per_s", "vehicle_speed", "ground_speed", "gps_speed",
                      "v_gps", "forward_speed", "speed_over_ground", "velocity", "speed", "v")
PRESSURE_NAMES = ("pump_pressure", "pressure_bar", "pressure", "p_bar", "p_pump", "pump_p", "hydraulic_pressure",
                  "supply_pressure", "system_pressure", "working_pressure", "p")
FLOW_NAMES = ("pump_flow", "pump_flow_lpm", "flow_l_per_min", "flow_lpm", "pump_flow_rate", "flow_rate", "hydraulic_flow",
              "oil_flow", "q_pump", "flow", "q")
TORQUE_NAMES = ("sprocket_torque", "torque_nm", "total_sprocket_torque_nm", "torque_l_r", "torque_left_right",
                "torque_lr", "total_torque", "torque_total", "torque_sum", "sum_torque", "sprocket_torque_total", "torque", "t")
FUEL_NAMES = ("fuel_rate", "fuel_rate_kgph", "fuel_kg_per_h", "fuel_flow", "fuel_flow_rate", "net_fuel", "fuel_net",
              "fuel_mass_flow", "fuel_consumption", "fuel_use", "fuel")
SET_SPEED_NAMES = ("initial_engine_speed_rpm", "set_speed_rpm", "lever_speed_rpm", "set_engine_speed", "set_speed",
                   "lever_speed", "lever_setting", "governor_setting", "no_load_speed")
_PRESSURE_MAX, _FLOW_MAX = D.PRESSURE_SENSOR_RANGE_BAR[1], D.HYDRAULIC_FLOWMETER_RANGE_L_PER_MIN[1]
FIELD_TESTS = DatasetType(
    "field", "Field condition summaries",
    (
        Column("field", "field or site label (text)", False, ("site", "field_id", "plot", "location"), numeric=False),
        Column("engine_speed_rpm", "actual engine speed [rpm]", True,
               ENGINE_SPEED_NAMES, bounds=_SPEED),
        Column("travel_speed_m_per_s", "travel speed [m/s]", True,
               TRAVEL_SPEED_NAMES, bounds=(0.0, 3.0, False)),
        Column("pump_pressure_bar", "pump pressure [bar]", True,
               PRESSURE_NAMES, bounds=(0.0, _PRESSURE_MAX, False)),
        Column("pump_flow_l_per_min", "pump flow [L/min]", True,
               FLOW_NAMES, bounds=(0.0, _FLOW_MAX, False)),
        Column("sprocket_torque_nm", "total (left + right) sprocket torque [N m]", True,
               TORQUE_NAMES, bounds=(0.0, 5000.0, False)),
        Column("sprocket_speed_rpm", "mean sprocket speed [rpm]; derived from travel speed when absent", False,
               ("sprocket_speed", "average_sprocket_speed_rpm", "mean_sprocket_speed", "sprocket_rpm", "n_sprocket"),
               bounds=(0.0, 500.0, False)),
        Column("fuel_rate_kg_per_h", "net fuel rate [kg/h]", True,
               FUEL_NAMES, bounds=(0.0, 50.0, False)),
        Column("hydraulic_power_kw", "required hydraulic power [kW]; derived when absent", False,
               ("hydraulic_power", "p_hyd", "p_h"), bounds=(0.0, 200.0, False)),
        Column("driving_power_kw", "required driving power [kW]; derived when absent", False,
               ("driving_power", "drive_power", "p_drive", "p_d"), bounds=(0.0, 200.0, False)),
        Column("engine_power_kw", "net engine power [kW] (Willans estimate or dynamometer); optional", False,
               ("engine_power", "theoretical_engine_power_kw", "p_engine", "engine_output"), bounds=(0.0, 500.0, False)),
        Column("set_engine_speed_rpm", "governor lever setting: no-load engine speed [rpm]; optional", False,
               SET_SPEED_NAMES, bounds=_SPEED),
    ),
    default_file="field_tests.csv",
)

HYDRAULIC_TESTS = DatasetType(
    "hydraulic", "Hydraulic-only stationary tests",
    (
        Column("operating_mode", "which units run (text)", False, ("mode",), numeric=False),
        Column("set_engine_speed_rpm", "governor lever setting: no-load engine speed [rpm]", False,
               SET_SPEED_NAMES, bounds=_SPEED),
        Column("engine_speed_rpm", "actual engine speed [rpm]", True,
               ENGINE_SPEED_NAMES, bounds=_SPEED),
        Column("hydraulic_power_kw", "required hydraulic power [kW]", False, ("hydraulic_power", "p_h_kw"),
               bounds=(0.0, 200.0, False)),
        Column("pump_pressure_bar", "pump pressure [bar] (with flow, instead of hydraulic power)", False,
               PRESSURE_NAMES, bounds=(0.0, _PRESSURE_MAX, False)),
        Column("pump_flow_l_per_min", "pump flow [L/min] (with pressure, instead of hydraulic power)", False,
               FLOW_NAMES, bounds=(0.0, _FLOW_MAX, False)),
        Column("engine_power_kw", "net engine power [kW]", False, ("engine_power", "p_th_kw"),
               bounds=(0.0, 500.0, False)),
        Column("fuel_rate_kg_per_h", "fuel rate [kg/h] (engine power is then computed with the Willans line)",
               False, FUEL_NAMES, bounds=(0.0, 50.0, False)),
    ),
    one_of=(("hydraulic_power_kw", "pump_pressure_bar"), ("engine_power_kw", "fuel_rate_kg_per_h")),
    default_file="hydraulic_tests.csv",
)

NO_LOAD_FUEL = DatasetType(
    "no_load", "No-load fuel samples",
    (
        Column("engine_speed_rpm", "engine speed [rpm]", True, ("engine_speed", "rpm"), bounds=_SPEED),
        Column("fuel_rate_kg_per_h", "installed no-load fuel rate [kg/h]", True,
               FUEL_NAMES, bounds=(0.0, 50.0, False)),
    ),
    default_file="no_load_fuel_reconstructed.csv",
    min_rows=2,
)

FULL_LOAD_CURVE = DatasetType(
    "full_load", "Engine full-load curve",
    (
        Column("engine_speed_rpm", "engine speed [rpm], increasing", True, ("engine_speed", "rpm"), bounds=_SPEED),
        Column("torque_nm", "full-load torque [N m]", False, ("torque", "full_load_torque_nm"),
               bounds=(0.0, 5000.0, False)),
        Column("power_kw", "full-load power [kW]", False, ("power", "full_load_power_kw"),
               bounds=(0.0, 1000.0, False)),
        Column("bsfc_g_per_kwh", "full-load brake specific fuel consumption [g/kWh]", True,
               ("bsfc", "bsfc_g_kwh", "sfc_g_per_kwh"), bounds=(100.0, 1000.0, True)),
    ),
    one_of=(("torque_nm", "power_kw"),),
    default_file="engine_full_load_reconstructed.csv",
    min_rows=2,
)

HST_REFERENCE = DatasetType(
    "hst_reference", "HST reference efficiency curve",
    (
        Column("displacement_ratio", "HST displacement ratio [-], 0 to 1, increasing", True,
               ("displacement", "hst_displacement_ratio", "hst_displacement", "displacement_pct", "x"),
               bounds=(0.0, 1.0, True)),
        Column("efficiency", "reference efficiency [-], 0 to 1", True,
               ("hst_efficiency", "eta", "reference_efficiency"), bounds=(0.0, 1.0, False)),
    ),
    default_file="hst_reference_efficiency_reconstructed.csv",
    min_rows=2,
)

DATASET_TYPES = {t.key: t for t in (FIELD_TESTS, HYDRAULIC_TESTS, NO_LOAD_FUEL, FULL_LOAD_CURVE, HST_REFERENCE)}

"""Channels of a raw field log: canonical names, header synonyms, units, and which results each enables."""

from __future__ import annotations

import numpy as np

from collector_model.fieldlogs.layout import SUMMARY_COLUMNS  # noqa: F401 - its home before layout.py
from collector_model.inputs.dataset_types import ENGINE_SPEED_NAMES, FLOW_NAMES, PRESSURE_NAMES, TRAVEL_SPEED_NAMES, Column

# Physical range of a raw sample [canonical unit], (low, high, inclusive): wider than any sensor of a machine of
# this class reads, with room for noise about zero. A sample beyond is no reading: a time stamp, a flag or an
# integer's maximum stored in the column, or a unit mistaken by orders of magnitude.
_ANY = (-np.inf, np.inf, True)
_ROTATION = (-2000.0, 2000.0, True)
_TORQUE = (-100_000.0, 100_000.0, True)
_FLOW = (-1000.0, 1000.0, True)
_FUEL = (-100.0, 100.0, True)

#: Channels of a raw log: the reading layer's columns, matched by their synonyms alone or followed by a unit;
#: ``bounds`` the physical range of a raw sample (:func:`~collector_model.fieldlogs.read_log` refuses others).
LOG_CHANNELS = {c.name: c for c in (
    Column("time_s", "time [s]", True, ("time", "t", "timestamp", "time_stamp", "elapsed_time", "zeit"), bounds=_ANY),
    Column("engine_speed_rpm", "engine speed (photodetector) [rpm]", True,
           (*ENGINE_SPEED_NAMES, "rpm_engine"), bounds=(0.0, 20_000.0, True)),
    Column("sprocket_speed_left_rpm", "left sprocket speed (encoder) [rpm]", False,
           ("sprocket_speed_left", "left_sprocket_speed", "sprocket_speed_l", "left_sprocket", "n_sprocket_left",
            "encoder_left"), bounds=_ROTATION),
    Column("sprocket_speed_right_rpm", "right sprocket speed (encoder) [rpm]", False,
           ("sprocket_speed_right", "right_sprocket_speed", "sprocket_speed_r", "right_sprocket", "n_sprocket_right",
            "encoder_right"), bounds=_ROTATION),
    Column("sprocket_torque_left_nm", "left sprocket torque [N m]", False,
           ("sprocket_torque_left", "left_sprocket_torque", "sprocket_torque_l", "left_sprocket", "torque_left",
            "left_torque"), bounds=_TORQUE),
    Column("sprocket_torque_right_nm", "right sprocket torque [N m]", False,
           ("sprocket_torque_right", "right_sprocket_torque", "sprocket_torque_r", "right_sprocket", "torque_right",
            "right_torque"), bounds=_TORQUE),
    Column("pump_pressure_bar", "pump (supply line) pressure [bar]", False,
           PRESSURE_NAMES, bounds=(-100.0, 2000.0, True)),
    Column("pump_flow_l_per_min", "pump flow [L/min]", False,
           FLOW_NAMES, bounds=_FLOW),
    Column("fuel_supply_l_per_min", "fuel flow in the supply line to the injection pump [L/min]", False,
           ("fuel_supply", "fuel_supply_flow", "fuel_in", "fuel_feed", "fuel_delivery", "supply_fuel"), bounds=_FUEL),
    Column("fuel_return_l_per_min", "fuel flow in the return line from the injectors [L/min]", False,
           ("fuel_return", "fuel_return_flow", "fuel_out", "return_fuel"), bounds=_FUEL),
    Column("travel_speed_m_per_s", "travel speed (GPS) [m/s]", False,
           TRAVEL_SPEED_NAMES, bounds=(-50.0, 50.0, True)),
    Column("field", "field or site label (text)", False, ("field", "site", "field_id"), numeric=False),
    Column("label", "condition label or marker (text)", False, ("label", "condition", "marker", "comment"), numeric=False),
)}

#: Channels a log must have.
REQUIRED_CHANNELS = tuple(c for c, ch in LOG_CHANNELS.items() if ch.required)


#: Summary columns the field-test dataset requires (calibration and validation need them all).
FIELD_REQUIRED = ("engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                  "sprocket_torque_nm", "sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw",
                  "fuel_rate_kg_per_h", "engine_power_kw")


def result_availability(channels):
    """Which summary results a set of log channels supports, and why not.

    Parameters
    ----------
    channels : iterable of str
        Canonical channel names present in a log.

    Returns
    -------
    dict
        ``{result column: None}`` when available, else ``{result column: reason text}``.
        Travel speed is derived from the sprocket speeds when there is no GPS channel and the
        sprocket speed from the travel speed when there is no encoder (track slip ignored).
    """
    c = set(channels)
    speed_l, speed_r = "sprocket_speed_left_rpm" in c, "sprocket_speed_right_rpm" in c
    has_v = "travel_speed_m_per_s" in c or speed_l or speed_r
    has_nd = speed_l or speed_r or "travel_speed_m_per_s" in c
    torque = {"sprocket_torque_left_nm", "sprocket_torque_right_nm"} <= c
    fuel = {"fuel_supply_l_per_min", "fuel_return_l_per_min"} <= c

    def need(ok, text):
        return None if ok else text

    no_torque = ("needs both sprocket_torque_left_nm and sprocket_torque_right_nm (the total is the sum of the sides)"
                 if torque is False else None)
    missing_fuel = [n for n in ("fuel_supply_l_per_min", "fuel_return_l_per_min") if n not in c]
    no_fuel = f"needs {' and '.join(missing_fuel)} (net fuel = supply - return)" if missing_fuel else None
    return {
        "engine_speed_rpm": need("engine_speed_rpm" in c, "needs engine_speed_rpm"),
        "travel_speed_m_per_s": need(has_v, "needs travel_speed_m_per_s or a sprocket speed"),
        "pump_pressure_bar": need("pump_pressure_bar" in c, "needs pump_pressure_bar"),
        "pump_flow_l_per_min": need("pump_flow_l_per_min" in c, "needs pump_flow_l_per_min"),
        "sprocket_torque_nm": no_torque,
        "sprocket_speed_rpm": need(has_nd, "needs a sprocket speed or travel_speed_m_per_s"),
        "hydraulic_power_kw": need({"pump_pressure_bar", "pump_flow_l_per_min"} <= c,
                                   "needs pump_pressure_bar and pump_flow_l_per_min"),
        "driving_power_kw": need(torque and has_nd, no_torque or "needs a sprocket speed or travel_speed_m_per_s"),
        "fuel_rate_kg_per_h": need(fuel, no_fuel),
        "engine_power_kw": need(fuel, (no_fuel or "") + " (engine power comes from fuel via the Willans line)"),
    }

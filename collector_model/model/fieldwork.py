"""Field work: capacity, fuel, CO2 and cost per hectare."""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError


def field_capacity(travel_speed_m_per_s, working_width_m, field_efficiency):
    """Effective field capacity ``V w e / 10 000 * 3600`` [ha/h].

    Parameters
    ----------
    travel_speed_m_per_s : array_like
        Travel speed while collecting [m/s].
    working_width_m : float
        Working width [m].
    field_efficiency : float
        Share of time spent collecting [-].
    """
    return np.asarray(travel_speed_m_per_s, dtype=float) * working_width_m * field_efficiency * 0.36


def fuel_per_hectare(fuel_rate_kg_per_h, field_capacity_ha_per_h, fuel_density_kg_per_l):
    """Fuel per hectare, ``fuel / (density capacity)`` [L/ha]; NaN where capacity is zero.

    Parameters
    ----------
    fuel_rate_kg_per_h : array_like
        Fuel rate [kg/h].
    field_capacity_ha_per_h : array_like
        Effective field capacity [ha/h].
    fuel_density_kg_per_l : float
        Fuel density [kg/L].
    """
    cap = np.asarray(field_capacity_ha_per_h, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(cap > 0, np.asarray(fuel_rate_kg_per_h, dtype=float) / (fuel_density_kg_per_l * cap), np.nan)


def field_economics(frame, scenario, calibration=None):
    """Add ``field_capacity_ha_per_h``, ``fuel_l_per_ha``, ``co2_kg_per_ha`` (and ``cost_per_ha``) to a table.

    ``frame`` needs ``travel_speed_m_per_s`` and ``fuel_rate_kg_per_h`` columns; a copy is returned.
    A working width the scenario leaves to the machine is the ``calibration``'s machine's.

    Parameters
    ----------
    frame : pandas.DataFrame
        With ``travel_speed_m_per_s`` [m/s] and ``fuel_rate_kg_per_h`` [kg/h] columns.
    scenario : Scenario
        Working width [m], field efficiency [-], fuel density [kg/L], CO2 [kg/L] and price per litre.
    calibration : Calibration, optional
        Its machine gives a working width the scenario leaves open.
    """
    if calibration is not None:
        scenario = scenario.for_machine(calibration)
    if scenario.working_width_m is None:
        raise InputError("the working width is unknown", column="working_width_m",
                         expected="a scenario working width, or the calibration whose machine gives it")
    out = frame.copy()
    cap = field_capacity(out["travel_speed_m_per_s"], scenario.working_width_m, scenario.field_efficiency)
    out["field_capacity_ha_per_h"] = cap
    out["fuel_l_per_ha"] = fuel_per_hectare(out["fuel_rate_kg_per_h"], cap, scenario.fuel_density_kg_per_l)
    out["co2_kg_per_ha"] = out["fuel_l_per_ha"] * scenario.co2_kg_per_l
    if scenario.fuel_price_per_l > 0:
        out["cost_per_ha"] = out["fuel_l_per_ha"] * scenario.fuel_price_per_l
    return out

"""Engines scaled by displacement through the normalised Willans line: mean effective pressures against mean piston speed.

Engines of one design share, at the same mean piston speed, the same brake mean effective pressure at full load,
the same BSFC and the same normalised Willans line ``p_mf = p_mf0(c_m) + e(c_m)^-1 p_me`` (fuel mean effective
pressure against brake mean effective pressure). Scaling the displacement by ``s`` and the stroke by ``r`` maps
a speed ``N`` of the calibrated engine to ``N / r`` (same piston speed), torque by ``s`` (same ``p_me``) and fuel
rate by ``s / r`` (same ``p_mf`` per cycle at a ``1 / r`` cycle rate).
"""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError, is_finite_number
from collector_model.model import engine
from collector_model.model.fitting import polynomial_fit


def brake_mean_effective_pressure(torque_nm, displacement_cc):
    """Brake mean effective pressure of a four-stroke engine, ``p_me = 4 pi T / V_d`` [bar].

    Parameters
    ----------
    torque_nm : array_like
        [N m]
    displacement_cc : float
        [cm3]

    References
    ----------
    .. [1] Heywood, J. B. Internal Combustion Engine Fundamentals; McGraw-Hill, 1988; section 2.7.
    """
    return 4.0 * np.pi * np.asarray(torque_nm, dtype=float) / (displacement_cc * 1e-6) / 1e5


def torque_from_mean_effective_pressure(p_me_bar, displacement_cc):
    """Torque of a four-stroke engine at a brake mean effective pressure, ``p_me V_d / (4 pi)`` [N m].

    Parameters
    ----------
    p_me_bar : array_like
        Brake mean effective pressure [bar].
    displacement_cc : float
        Engine displacement [cm3].
    """
    return np.asarray(p_me_bar, dtype=float) * 1e5 * displacement_cc * 1e-6 / (4.0 * np.pi)


def fuel_mean_effective_pressure(fuel_rate_kg_per_h, engine_speed_rpm, displacement_cc,
                                 lower_heating_value_mj_per_kg=engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG):
    """Fuel mean effective pressure of a four-stroke engine, ``p_mf = m_f H_l / V_d`` per cycle [bar].

    Parameters
    ----------
    fuel_rate_kg_per_h : array_like
        [kg/h]
    engine_speed_rpm : array_like
        [rpm]
    displacement_cc : float
        [cm3]
    lower_heating_value_mj_per_kg : float
        [MJ/kg]

    References
    ----------
    .. [1] Guzzella, L.; Onder, C. H. Introduction to Modeling and Control of Internal Combustion Engine
       Systems, 2nd ed.; Springer, 2010; chapter 2 (normalised Willans approximation).
    """
    cycles_per_s = np.asarray(engine_speed_rpm, dtype=float) / 120.0
    energy_per_cycle_j = np.asarray(fuel_rate_kg_per_h, dtype=float) / 3600.0 * lower_heating_value_mj_per_kg * 1e6 \
        / cycles_per_s
    return energy_per_cycle_j / (displacement_cc * 1e-6) / 1e5


def fuel_rate_from_mean_effective_pressure(p_mf_bar, engine_speed_rpm, displacement_cc,
                                           lower_heating_value_mj_per_kg=engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG):
    """Fuel rate [kg/h] at a fuel mean effective pressure [bar], inverse of :func:`fuel_mean_effective_pressure`.

    Parameters
    ----------
    p_mf_bar : array_like
        Fuel mean effective pressure [bar].
    engine_speed_rpm : array_like
        Engine speed [rpm].
    displacement_cc : float
        Engine displacement [cm3].
    lower_heating_value_mj_per_kg : float
        Lower heating value of the fuel [MJ/kg]; default diesel's.
    """
    per_cycle_j = np.asarray(p_mf_bar, dtype=float) * 1e5 * displacement_cc * 1e-6
    return per_cycle_j * np.asarray(engine_speed_rpm, dtype=float) / 120.0 * 3600.0 / (lower_heating_value_mj_per_kg * 1e6)


def scaled_engine(willans, full_load, displacement_cc, stroke_mm, new_displacement_cc, new_stroke_mm=None):
    """The Willans line and full-load curve of an engine of another displacement (and stroke), same design.

    Each curve is carried through its normalised form: full-load ``p_me`` and BSFC at each mean piston speed,
    the no-load ``p_mf0`` and the Willans slope (an efficiency, the same at the same piston speed).

    Parameters
    ----------
    willans : WillansLine
    full_load : FullLoadCurve
    displacement_cc, stroke_mm : float
        Of the calibrated engine [cm3], [mm].
    new_displacement_cc : float
        [cm3]
    new_stroke_mm : float, optional
        [mm]; default the same stroke (an engine family sharing a stroke keeps its speed range).

    Returns
    -------
    (WillansLine, FullLoadCurve)
    """
    for name, v in (("displacement_cc", displacement_cc), ("stroke_mm", stroke_mm),
                    ("new_displacement_cc", new_displacement_cc), ("new_stroke_mm", new_stroke_mm or stroke_mm)):
        if not (is_finite_number(v) and v > 0):
            raise InputError(f"engine scaling {name} = {v!r}", column=name, expected="a positive number")
    new_stroke = stroke_mm if new_stroke_mm is None else new_stroke_mm
    speeds = np.asarray(full_load.engine_speed_rpm, dtype=float)
    new_speeds = speeds * stroke_mm / new_stroke  # same mean piston speed
    p_me = brake_mean_effective_pressure(np.asarray(full_load.torque_nm), displacement_cc)
    curve = engine.FullLoadCurve.from_table(new_speeds, full_load.bsfc_g_per_kwh,
                                            torque_nm=torque_from_mean_effective_pressure(p_me, new_displacement_cc))
    p_mf0 = fuel_mean_effective_pressure(engine.no_load_fuel_rate(speeds, willans.no_load), speeds, displacement_cc)
    q0 = fuel_rate_from_mean_effective_pressure(p_mf0, new_speeds, new_displacement_cc)
    intercept, slope = polynomial_fit(new_speeds / 1000.0, q0, 1)  # exact: the map keeps a line a line
    slope_of = engine.willans_slope(speeds, willans)
    degree = len(willans.slope_coeffs_kg_per_kwh) - 1
    coeffs = polynomial_fit(new_speeds / 1000.0, slope_of, degree)  # exact: a polynomial in N stays one in N / r
    line = engine.WillansLine(engine.NoLoadFuelLine(float(intercept), float(slope)),
                              tuple(float(c) for c in np.ravel(coeffs)), source=f"scaled to {new_displacement_cc:g} cm3")
    return line, curve

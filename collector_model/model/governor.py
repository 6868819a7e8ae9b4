"""Mechanical governor droop: actual engine speed from the lever setting and the load.

Droop model: ``N = N_set - P_e (k0 + k1 N_set / 1000)`` [rpm], i.e. a speed drop proportional to
engine power with a slope that may change with the lever setting (mechanical governors droop more
at low settings). Fitted by least squares to (set speed, actual speed, engine power) samples; in
the default data these are the stationary hydraulic tests (Table 6), whose initial engine speed
is the no-load lever setting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from collector_model.errors import InputError
from collector_model.metrics import fit_metrics
from collector_model.model.simulation import simulate, simulate_at_travel_speed


@dataclass(frozen=True)
class GovernorDroop:
    """Fitted droop ``dN/dP_e = k0 + k1 N_set / 1000`` [rpm/kW], clipped at 0.

    Attributes
    ----------
    k0_rpm_per_kw : float
        Droop at a 0 rpm setting [rpm/kW].
    k1_rpm_per_kw_per_krpm : float
        Change of the droop per 1000 rpm of setting [rpm/kW per 1000 rpm].
    set_speed_range_rpm : (float, float)
        Lever settings the fit covers [rpm].
    r2 : float
        Coefficient of determination of the fitted speed drops ``N_set - N`` on the measured ones [-] (NaN
        when not fitted).
    rmse : float
        Root-mean-square residual of the actual speed [rpm] (NaN when not fitted).
    n : int
        Number of samples fitted (0 when not fitted).
    """

    k0_rpm_per_kw: float
    k1_rpm_per_kw_per_krpm: float
    set_speed_range_rpm: tuple
    r2: float = math.nan
    rmse: float = math.nan
    n: int = 0


def fit_droop_to_tests(hydraulic_tests):
    """:func:`fit_governor_droop` on a table of hydraulic tests, with the engine power calibration used for them.

    ``hydraulic_tests`` needs ``set_engine_speed_rpm``, ``engine_speed_rpm`` and ``engine_power_used_kw``
    (a calibration report's table: the power column, or the power from fuel) or ``engine_power_kw``.

    Parameters
    ----------
    hydraulic_tests : pandas.DataFrame
        ``set_engine_speed_rpm`` [rpm], ``engine_speed_rpm`` [rpm] and ``engine_power_used_kw`` or
        ``engine_power_kw`` [kW] per test.
    """
    h = hydraulic_tests
    if "set_engine_speed_rpm" not in h:
        raise InputError("the hydraulic tests have no lever-setting column", column="set_engine_speed_rpm",
                         expected="set_engine_speed_rpm (initial no-load engine speed) [rpm]")
    power = h["engine_power_used_kw"] if "engine_power_used_kw" in h else h["engine_power_kw"]
    return fit_governor_droop(h["set_engine_speed_rpm"], h["engine_speed_rpm"], power)


def droop_slope(set_engine_speed_rpm, droop):
    """Speed drop per kW of engine power at a lever setting [rpm/kW].

    Outside the fitted settings the slope of the nearest fitted setting is used (no extrapolation).

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    droop : GovernorDroop
        Fitted droop characteristic (:func:`fit_governor_droop`).
    """
    s = np.clip(np.asarray(set_engine_speed_rpm, dtype=float), *droop.set_speed_range_rpm)
    return np.maximum(droop.k0_rpm_per_kw + droop.k1_rpm_per_kw_per_krpm * s / 1000, 0.0)


def set_speed_for_engine_speed(engine_speed_rpm, engine_power_kw, droop, iterations=60):
    """Lever setting [rpm] at which the governor holds an engine speed under an engine power: the ``N_set`` of
    ``N = N_set - k(N_set) P_e``.

    Bisection over the whole array between ``N`` and ``N + max(k) P_e``, where a root lies (the droop lowers the
    speed by between 0 and ``max(k) P_e``); a fixed-point iteration would not contract where ``k1 P_e / 1000``
    reaches 1.

    Parameters
    ----------
    engine_speed_rpm : array_like
        Actual engine speed [rpm].
    engine_power_kw : array_like
        Engine power [kW].
    droop : GovernorDroop
    iterations : int, default 60
        Halvings of the bracket.
    """
    n, p = np.broadcast_arrays(np.asarray(engine_speed_rpm, dtype=float), np.asarray(engine_power_kw, dtype=float))
    k_max = float(np.max(droop_slope(np.array(droop.set_speed_range_rpm), droop)))  # k is linear between clips
    lo, hi = n + k_max * np.minimum(p, 0.0), n + k_max * np.maximum(p, 0.0)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = mid - droop_slope(mid, droop) * p < n
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def fit_governor_droop(set_engine_speed_rpm, engine_speed_rpm, engine_power_kw):
    """Fit the droop characteristic to samples.

    Returns
    -------
    GovernorDroop

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    engine_speed_rpm : array_like
        Actual engine speed under load [rpm].
    engine_power_kw : array_like
        Engine power [kW].
    """
    s = np.asarray(set_engine_speed_rpm, dtype=float).ravel()
    n = np.asarray(engine_speed_rpm, dtype=float).ravel()
    p = np.asarray(engine_power_kw, dtype=float).ravel()
    levels = np.unique(s)
    if levels.size < 2 or s.size < 4:
        raise InputError(f"cannot fit governor droop from {s.size} samples at {levels.size} lever setting(s)",
                         column="set_engine_speed_rpm", expected="samples at two or more lever settings")
    design = np.column_stack([p, p * s / 1000])
    coef, *_ = np.linalg.lstsq(design, s - n, rcond=None)
    metrics = fit_metrics(s - n, design @ coef)
    return GovernorDroop(float(coef[0]), float(coef[1]), (float(s.min()), float(s.max())), metrics["r2_cod"],
                         metrics["rmse"], int(s.size))


def _at_set_speed(simulate_fn, set_engine_speed_rpm, second_axis, calibration, droop, scenario, iterations):
    """Solve ``N = N_set - k(N_set) P_e(N, .)`` by fixed-point iteration over the whole array at once
    (the map contracts: ``k dP_e/dN`` is about 0.1), then simulate at the actual speeds."""
    s = np.asarray(set_engine_speed_rpm, dtype=float)
    k = droop_slope(s, droop)
    n = s + 0 * np.asarray(second_axis, dtype=float)
    for _ in range(iterations):
        p_e = simulate_fn(n, second_axis, calibration, scenario).engine_power_kw
        n = s - k * np.where(np.isfinite(p_e), p_e, 0.0)
    return simulate_fn(n, second_axis, calibration, scenario)


def simulate_at_set_speed(set_engine_speed_rpm, displacement_ratio, calibration, droop, scenario=None, iterations=30):
    """Simulate at lever settings [rpm] and displacement ratios [-] instead of actual engine speeds.

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    displacement_ratio : array_like
        HST displacement ratio [-].
    calibration : Calibration
    droop : GovernorDroop
        Fitted droop characteristic (:func:`fit_governor_droop`).
    scenario : Scenario, optional
    iterations : int, default 30
        Fixed-point iterations of engine speed against engine power [-].

    Returns
    -------
    SimulationResult
        At the actual engine speeds the governor settles to.
    """
    return _at_set_speed(simulate, set_engine_speed_rpm, displacement_ratio, calibration, droop, scenario, iterations)


def simulate_at_set_speed_and_travel_speed(set_engine_speed_rpm, travel_speed_m_per_s, calibration, droop, scenario=None,
                                           iterations=30):
    """As :func:`simulate_at_set_speed`, at travel speeds [m/s]: the displacement follows the actual speed.

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    travel_speed_m_per_s : array_like
        Travel speed [m/s].
    calibration : Calibration
    droop : GovernorDroop
        Fitted droop characteristic (:func:`fit_governor_droop`).
    scenario : Scenario, optional
    iterations : int, default 30
        Fixed-point iterations of engine speed against engine power [-].
    """
    return _at_set_speed(simulate_at_travel_speed, set_engine_speed_rpm, travel_speed_m_per_s, calibration, droop,
                         scenario, iterations)


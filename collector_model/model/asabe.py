"""ASABE D497.7 general tractor fuel model, as a baseline for the calibrated Willans model.

ASABE D497.7 (Agricultural Machinery Management Data), section on fuel consumption, after
Grisso et al. (2004, Applied Engineering in Agriculture 20(5): 553-561):

- full throttle: ``Q = (0.22 X + 0.096) P_rated`` [L/h], ``X = P / P_rated``;
- reduced throttle: multiply by ``1 - (N / N_rated - 1) (0.45 X - 0.877)``.

The standard is written for rated PTO power of tractors; the collector's rated engine power
stands in for it here.
"""

from __future__ import annotations

import numpy as np

from collector_model import defaults as D

ASABE_EQUATIONS = (
    "Q_full_throttle = (0.22 X + 0.096) P_rated  [L/h],  X = P / P_rated",
    "Q = Q_full_throttle [1 - (N / N_rated - 1)(0.45 X - 0.877)]  (reduced throttle)",
)
ASABE_SOURCE = "ASABE D497.7 (2011), fuel consumption; Grisso et al. (2004), Appl. Eng. Agric. 20(5): 553-561"


def asabe_full_throttle_fuel_rate(engine_power_kw, rated_power_kw):
    """Full-throttle fuel rate of ASABE D497.7, ``(0.22 X + 0.096) P_rated`` [L/h].

    Parameters
    ----------
    engine_power_kw : array_like
        Engine power [kW].
    rated_power_kw : float
        Rated power [kW].

    References
    ----------
    .. [1] ASABE D497.7, "Agricultural Machinery Management Data", section on fuel consumption. See docs/model.md.
    .. [2] Grisso, R. D., Kocher, M. F., Vaughan, D. H., "Predicting tractor fuel consumption", Applied
       Engineering in Agriculture 20(5): 553-561, 2004.
    """
    x = np.asarray(engine_power_kw, dtype=float) / rated_power_kw
    return (0.22 * x + 0.096) * rated_power_kw


def asabe_reduced_throttle_multiplier(load_ratio, engine_speed_ratio):
    """Reduced-throttle multiplier ``1 - (N / N_rated - 1)(0.45 X - 0.877)`` [-].

    Parameters
    ----------
    load_ratio : array_like
        ``X = P / P_rated`` [-].
    engine_speed_ratio : array_like
        ``N / N_rated`` [-].

    References
    ----------
    .. [1] ASABE D497.7, "Agricultural Machinery Management Data", section on fuel consumption. See docs/model.md.
    .. [2] Grisso, R. D., Kocher, M. F., Vaughan, D. H., "Predicting tractor fuel consumption", Applied
       Engineering in Agriculture 20(5): 553-561, 2004.
    """
    return 1 - (np.asarray(engine_speed_ratio, dtype=float) - 1) * (0.45 * np.asarray(load_ratio, dtype=float) - 0.877)


def asabe_fuel_rate(engine_speed_rpm, engine_power_kw, rated_power_kw, rated_speed_rpm,
                    fuel_density_kg_per_l=D.FUEL_DENSITY_KG_PER_L):
    """ASABE D497.7 fuel rate with the reduced-throttle correction, as mass flow [kg/h].

    Parameters
    ----------
    engine_speed_rpm : array_like
        [rpm]
    engine_power_kw : array_like
        [kW]
    rated_power_kw : float
        [kW]
    rated_speed_rpm : float
        [rpm]
    fuel_density_kg_per_l : float, default :data:`collector_model.defaults.FUEL_DENSITY_KG_PER_L`
        [kg/L]

    References
    ----------
    .. [1] ASABE D497.7, "Agricultural Machinery Management Data", section on fuel consumption. See docs/model.md.
    .. [2] Grisso, R. D., Kocher, M. F., Vaughan, D. H., "Predicting tractor fuel consumption", Applied
       Engineering in Agriculture 20(5): 553-561, 2004.
    """
    x = np.asarray(engine_power_kw, dtype=float) / rated_power_kw
    q_l_per_h = asabe_full_throttle_fuel_rate(engine_power_kw, rated_power_kw) * asabe_reduced_throttle_multiplier(
        x, np.asarray(engine_speed_rpm, dtype=float) / rated_speed_rpm)
    return q_l_per_h * fuel_density_kg_per_l

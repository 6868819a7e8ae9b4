"""Hydraulic working system: fixed-displacement gear pump driving the conveyor motors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model.metrics import fit_metrics
from collector_model.model.fitting import fitted

#: Range of a gear pump's volumetric efficiency [-]: above 1 is impossible; far below it, the flows do not belong
#: to this pump and pulley (reading "Engine : Pump = 30 : 21" the other way round gives 0.49).
PLAUSIBLE_VOLUMETRIC_EFFICIENCY = (0.6, 1.0)


def hydraulic_power(pump_pressure_bar, pump_flow_l_per_min):
    """Hydraulic power ``p Q / 600`` [kW] (article Eq. 1).

    Parameters
    ----------
    pump_pressure_bar : array_like
        Pump (supply line) pressure [bar].
    pump_flow_l_per_min : array_like
        Pump flow [L/min].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (1). See docs/model.md.
    """
    return np.asarray(pump_pressure_bar, dtype=float) * np.asarray(pump_flow_l_per_min, dtype=float) / 600.0


def theoretical_pump_flow(engine_speed_rpm, pump_displacement_cc_per_rev, pump_speed_ratio):
    """Geometric pump flow ``V_p * N * i / 1000`` [L/min] with no leakage.

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    pump_displacement_cc_per_rev : float
        Pump displacement [cm3/rev].
    pump_speed_ratio : float
        Pump speed / engine speed [-] (0.7 for the 30:21 pulley).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Table 1. See docs/model.md.
    """
    return pump_displacement_cc_per_rev * np.asarray(engine_speed_rpm, dtype=float) * pump_speed_ratio / 1000.0


def pump_flow(engine_speed_rpm, pump_displacement_cc_per_rev, pump_speed_ratio, volumetric_efficiency):
    """Delivered pump flow [L/min]: geometric flow times volumetric efficiency [-].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    pump_displacement_cc_per_rev : float
        Pump displacement [cm3/rev].
    pump_speed_ratio : float
        Pump speed / engine speed [-].
    volumetric_efficiency : float or array_like
        Pump volumetric efficiency [-].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Table 1. See docs/model.md.
    """
    return volumetric_efficiency * theoretical_pump_flow(engine_speed_rpm, pump_displacement_cc_per_rev, pump_speed_ratio)


@dataclass(frozen=True)
class VolumetricEfficiencyFit:
    """Pump volumetric efficiency fitted to measured flows (a line through the origin).

    Attributes
    ----------
    volumetric_efficiency : float
        [-]; ``(..., 1)`` for draws.
    r2 : float
        Coefficient of determination of the fitted flows on the measured ones [-]; NaN without spread.
    rmse : float
        Root-mean-square flow residual [L/min].
    n : int
        Number of flows fitted.
    """

    volumetric_efficiency: float
    r2: float
    rmse: float
    n: int


def implausible_volumetric_efficiency(volumetric_efficiency, band=PLAUSIBLE_VOLUMETRIC_EFFICIENCY):
    """True where a pump volumetric efficiency [-] lies outside the plausible band (default 0.6-1).

    Parameters
    ----------
    volumetric_efficiency : array_like
        Pump volumetric efficiency [-].
    band : (float, float), default :data:`PLAUSIBLE_VOLUMETRIC_EFFICIENCY`
        Plausible efficiencies [-].
    """
    eta_v = np.asarray(volumetric_efficiency, dtype=float)
    return ~((eta_v >= band[0]) & (eta_v <= band[1]))


def fit_volumetric_efficiency(engine_speed_rpm, pump_flow_l_per_min, pump_displacement_cc_per_rev, pump_speed_ratio):
    """Least-squares volumetric efficiency [-] of the pump from measured flows (line through the origin).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm], shape ``(n,)`` or ``(..., n)`` for draws.
    pump_flow_l_per_min : array_like
        Measured pump flow [L/min], same shape.
    pump_displacement_cc_per_rev : float
        Pump displacement [cm3/rev].
    pump_speed_ratio : float
        Pump speed / engine speed [-].

    Returns
    -------
    VolumetricEfficiencyFit
        A float efficiency, or one shaped ``(..., 1)`` for draws; not checked for plausibility
        (:func:`implausible_volumetric_efficiency`).
    """
    q_th = theoretical_pump_flow(engine_speed_rpm, pump_displacement_cc_per_rev, pump_speed_ratio)
    q = np.asarray(pump_flow_l_per_min, dtype=float)
    if max(q.ndim, q_th.ndim) < 2:
        q_th, q = q_th.ravel(), q.ravel()
    q_th, q = np.broadcast_arrays(q_th, q)
    eta_v = fitted(np.vecdot(q_th, q)[..., None] / np.vecdot(q_th, q_th)[..., None])
    metrics = fit_metrics(q, eta_v * q_th)
    return VolumetricEfficiencyFit(eta_v, metrics["r2_cod"], metrics["rmse"], int(q.shape[-1]))


@dataclass(frozen=True)
class HydraulicEfficiencyFit:
    """Net hydraulic transmission efficiency ``eta_h = P_h / P_e`` from stationary tests.

    Attributes
    ----------
    mean : float
        Mean efficiency [-] (the value the model uses); ``(..., 1)`` for draws.
    std : float
        Sample standard deviation [-]; ``(..., 1)`` for draws.
    per_test : tuple of float
        Efficiency of each test [-]; an array ``(..., n)`` for draws.
    r2 : float
        Coefficient of determination of the hydraulic powers the mean gives back, ``mean * P_e``, on the
        measured ones [-]; NaN without spread.
    rmse : float
        Root-mean-square residual of those hydraulic powers [kW].
    n : int
        Number of tests.
    """

    mean: float
    std: float
    per_test: tuple
    r2: float
    rmse: float
    n: int


def hydraulic_efficiency(hydraulic_power_kw, engine_power_kw):
    """Net hydraulic efficiency of each test, ``P_h / P_e`` [-].

    Parameters
    ----------
    hydraulic_power_kw : array_like
        Required hydraulic power of each test [kW].
    engine_power_kw : array_like
        Net engine power of each test [kW].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.2. See docs/model.md.
    """
    return np.asarray(hydraulic_power_kw, dtype=float) / np.asarray(engine_power_kw, dtype=float)


def fit_hydraulic_efficiency(hydraulic_power_kw, engine_power_kw):
    """Identify ``eta_h`` from hydraulic-only tests (article Table 6).

    Parameters
    ----------
    hydraulic_power_kw : array_like
        Required hydraulic power of each test [kW], shape ``(n,)`` or ``(..., n)`` for draws.
    engine_power_kw : array_like
        Net engine power of each test [kW], given or computed from fuel with the Willans line.

    Returns
    -------
    HydraulicEfficiencyFit
        Not checked for plausibility: :func:`impossible_hydraulic_efficiency` finds the tests whose
        efficiency lies outside (0, 1].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.2, Table 6. See docs/model.md.
    """
    p_h, p_e = np.broadcast_arrays(np.atleast_1d(np.asarray(hydraulic_power_kw, dtype=float)),
                                   np.atleast_1d(np.asarray(engine_power_kw, dtype=float)))
    with np.errstate(divide="ignore", invalid="ignore"):  # an impossible test (P_e = 0) is the caller's to refuse
        eta = hydraulic_efficiency(p_h, p_e)
        std = np.std(eta, axis=-1, ddof=1, keepdims=True) if eta.shape[-1] > 1 else np.zeros(eta.shape[:-1] + (1,))
        mean = np.mean(eta, axis=-1, keepdims=True)
        metrics = fit_metrics(p_h, mean * p_e)
    per_test = tuple(eta.tolist()) if eta.ndim == 1 else eta
    return HydraulicEfficiencyFit(fitted(mean), fitted(std), per_test, metrics["r2_cod"], metrics["rmse"],
                                  int(eta.shape[-1]))


def impossible_hydraulic_efficiency(efficiency):
    """True where a hydraulic efficiency [-] is impossible: not finite, at most 0 or above 1.

    Parameters
    ----------
    efficiency : array_like
        Net hydraulic efficiency ``P_h / P_e`` [-].
    """
    eta = np.asarray(efficiency, dtype=float)
    return ~np.isfinite(eta) | (eta <= 0) | (eta > 1)

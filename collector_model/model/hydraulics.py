"""Hydraulic working system: fixed-displacement gear pump driving the conveyor motors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model.errors import InputError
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


def fit_volumetric_efficiency(engine_speed_rpm, pump_flow_l_per_min, pump_displacement_cc_per_rev, pump_speed_ratio,
                              check=True):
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
    check : bool, default True
        Refuse an implausible efficiency (draws of a Monte Carlo are not checked one by one).

    Returns
    -------
    float, or numpy.ndarray shaped ``(..., 1)`` for draws
    """
    q_th = theoretical_pump_flow(engine_speed_rpm, pump_displacement_cc_per_rev, pump_speed_ratio)
    q = np.asarray(pump_flow_l_per_min, dtype=float)
    if max(q.ndim, q_th.ndim) < 2:
        q_th, q = q_th.ravel(), q.ravel()
    eta_v = fitted(np.vecdot(q_th, q)[..., None] / np.vecdot(q_th, q_th)[..., None])
    lo, hi = PLAUSIBLE_VOLUMETRIC_EFFICIENCY
    if check and not (lo <= np.min(eta_v) and np.max(eta_v) <= hi):
        raise InputError(
            f"measured pump flows imply a volumetric efficiency of {np.min(eta_v):.3f}",
            column="pump_flow_l_per_min",
            expected=f"{PLAUSIBLE_VOLUMETRIC_EFFICIENCY[0]} to 1 (flows near displacement x pump speed); check the "
                     "pump displacement, the pulley ratio (pump speed / engine speed) and the flow units",
        )
    return eta_v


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
    """

    mean: float
    std: float
    per_test: tuple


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


def fit_hydraulic_efficiency(hydraulic_power_kw, engine_power_kw, file="hydraulic tests", check=True):
    """Identify ``eta_h`` from hydraulic-only tests (article Table 6).

    Parameters
    ----------
    hydraulic_power_kw : array_like
        Required hydraulic power of each test [kW], shape ``(n,)`` or ``(..., n)`` for draws.
    engine_power_kw : array_like
        Net engine power of each test [kW], given or computed from fuel with the Willans line.
    file : str
        Name used in error messages.
    check : bool, default True
        Refuse impossible efficiencies (draws of a Monte Carlo are not checked one by one).

    Raises
    ------
    InputError
        If any test gives an efficiency outside (0, 1]: physically impossible, names the rows.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.2, Table 6. See docs/model.md.
    """
    eta = np.atleast_1d(hydraulic_efficiency(hydraulic_power_kw, engine_power_kw))
    impossible = ~np.isfinite(eta) | (eta <= 0) | (eta > 1)
    bad = np.flatnonzero(impossible.reshape(-1, eta.shape[-1]).any(axis=0))
    if check and bad.size:
        values = ", ".join(f"{v:.3f}" for v in eta[impossible][:5])
        raise InputError(
            f"hydraulic efficiency P_h / P_e is impossible ({values}); the engine power is too low for the "
            "hydraulic power measured: check the engine power column or the Willans line used to compute it",
            file=file, column="engine_power_kw", row=(bad + 1).tolist(), expected="0 < P_h / P_e <= 1",
        )
    std = np.std(eta, axis=-1, ddof=1, keepdims=True) if eta.shape[-1] > 1 else np.zeros(eta.shape[:-1] + (1,))
    per_test = tuple(eta.tolist()) if eta.ndim == 1 else eta
    return HydraulicEfficiencyFit(fitted(np.mean(eta, axis=-1, keepdims=True)), fitted(std), per_test)

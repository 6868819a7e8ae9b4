"""The operating envelope the field data calibrated, and which simulated points lie outside it (extrapolation)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model.model import driving


@dataclass(frozen=True)
class Envelope:
    """Ranges of the field conditions a calibration was identified from, each ``(low, high)``.

    Attributes
    ----------
    engine_speed_rpm : tuple
        [rpm]
    displacement_ratio : tuple
        HST displacement [-] of the field conditions (from travel and engine speed).
    pump_pressure_bar : tuple
        [bar]
    sprocket_torque_nm : tuple
        [N m]
    """

    engine_speed_rpm: tuple
    displacement_ratio: tuple
    pump_pressure_bar: tuple
    sprocket_torque_nm: tuple


def _span(values):
    v = np.asarray(values, dtype=float)
    return float(np.min(v)), float(np.max(v))


def calibrated_envelope(field_tests, calibration):
    """:class:`Envelope` of a field table, displacements computed with the calibration's HST travel speed.

    Parameters
    ----------
    field_tests : pandas.DataFrame
        The field table the calibration was identified from.
    calibration : Calibration
    """
    n = field_tests["engine_speed_rpm"].to_numpy(dtype=float)
    x = driving.displacement_ratio_from_travel_speed(field_tests["travel_speed_m_per_s"].to_numpy(dtype=float), n,
                                                     calibration.max_travel_speed_m_per_s,
                                                     calibration.reference_engine_speed_rpm)
    return Envelope(_span(n), _span(x), _span(field_tests["pump_pressure_bar"]), _span(field_tests["sprocket_torque_nm"]))


def _outside(values, span, tol=1e-9):
    v = np.asarray(values, dtype=float)
    return (v < span[0] * (1 - tol)) | (v > span[1] * (1 + tol))


def extrapolated(engine_speed_rpm, displacement_ratio, envelope, pump_pressure_bar=None, sprocket_torque_nm=None):
    """Whether each point lies outside the calibrated envelope (NaN points count as outside).

    Parameters
    ----------
    engine_speed_rpm, displacement_ratio : array_like
        The points, broadcast together [rpm], [-].
    envelope : Envelope
    pump_pressure_bar, sprocket_torque_nm : float or array_like, optional
        Working pressure [bar] and sprocket torque [N m] simulated (a scenario's); every point is
        outside when they leave the field range. Omitted: not checked (the calibration's means lie inside).
    """
    n, x = np.broadcast_arrays(np.asarray(engine_speed_rpm, dtype=float), np.asarray(displacement_ratio, dtype=float))
    out = _outside(n, envelope.engine_speed_rpm) | _outside(x, envelope.displacement_ratio) | ~np.isfinite(n + x)
    if pump_pressure_bar is not None:
        out = out | _outside(pump_pressure_bar, envelope.pump_pressure_bar)
    if sprocket_torque_nm is not None:
        out = out | _outside(sprocket_torque_nm, envelope.sprocket_torque_nm)
    return out


def scenario_loads(scenario, calibration):
    """``{"pump_pressure_bar": .., "sprocket_torque_nm": ..}`` a scenario simulates (its own, else the calibration's;
    no pressure with the hydraulics off), as keywords of :func:`extrapolated`."""
    p = calibration.pump_pressure_bar if scenario.pump_pressure_bar is None else scenario.pump_pressure_bar
    return {"pump_pressure_bar": None if scenario.driving_only else float(p),
            "sprocket_torque_nm": float(scenario.sprocket_torque(calibration))}


def mark_extrapolated(frame, envelope, scenario, calibration):
    """A copy of a table with ``engine_speed_rpm`` and ``displacement_ratio`` columns gaining ``extrapolated``."""
    out = frame.copy()
    out["extrapolated"] = extrapolated(out["engine_speed_rpm"], out["displacement_ratio"], envelope,
                                       **scenario_loads(scenario, calibration))
    return out

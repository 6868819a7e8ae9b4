"""Engine-speed and travel-speed ranges of a machine: the defaults of searches, maps and sliders.

Each range comes from the machine specification the calibration carries where it gives the
number, else from the calibration's full-load curve, and always lies within that curve (the model
is not defined outside it). Each function returns the range and the reason, for ``--help`` and
the pages.
"""

from __future__ import annotations

import numpy as np

from collector_model import defaults as D


def _spec_value(calibration, name):
    machine = getattr(calibration, "machine", None)
    return None if machine is None else getattr(machine, name)


def engine_speed_span(calibration):
    """``(lowest, highest)`` engine speed of the calibration's full-load curve [rpm]."""
    n = calibration.full_load.engine_speed_rpm
    return float(n[0]), float(n[-1])


def _within_curve(calibration, lo, hi):
    n_lo, n_hi = engine_speed_span(calibration)
    lo, hi = min(max(lo, n_lo), n_hi), max(min(hi, n_hi), n_lo)
    return (lo, hi) if lo < hi else (n_lo, n_hi)


def search_range(calibration):
    """Default engine speeds searched for the fuel-optimal point [rpm]: maximum-torque speed to rated speed.

    Returns ``((low, high), reason)``. Each end is the machine specification's (``max_torque_speed_rpm``,
    ``rated_speed_rpm``) or, where it lacks the maximum-torque speed, the full-load curve's speed of
    maximum torque. A calibration that carries no machine (saved by an older version) gets the
    study's range, :data:`collector_model.defaults.ENGINE_SPEED_SEARCH_RPM`.
    """
    if getattr(calibration, "machine", None) is None:
        lo, hi = _within_curve(calibration, *D.ENGINE_SPEED_SEARCH_RPM)
        return (lo, hi), f"{lo:g}-{hi:g} rpm, the study's default (the calibration carries no machine specification)"
    curve = calibration.full_load
    n = np.asarray(curve.engine_speed_rpm, dtype=float)
    lo = _spec_value(calibration, "max_torque_speed_rpm")
    lo_from = "machine specification" if lo is not None else "full-load curve"
    if lo is None:
        lo = float(n[np.argmax(curve.torque_nm)])
    lo, hi = _within_curve(calibration, lo, calibration.machine.rated_speed_rpm)
    return (lo, hi), f"maximum-torque speed ({lo:g} rpm, {lo_from}) to rated speed ({hi:g} rpm, machine specification)"


def map_range(calibration):
    """Default engine-speed span of maps and speed sliders [rpm]: idle to maximum speed.

    Returns ``((low, high), reason)``: the specification's ``idle_speed_rpm`` and ``max_speed_rpm``
    within the full-load curve, or the curve's ends.
    """
    idle, top = _spec_value(calibration, "idle_speed_rpm"), _spec_value(calibration, "max_speed_rpm")
    n_lo, n_hi = engine_speed_span(calibration)
    lo, hi = _within_curve(calibration, n_lo if idle is None else idle, n_hi if top is None else top)
    source = "machine specification within the full-load curve" if idle is not None or top is not None \
        else "full-load curve"
    return (lo, hi), f"idle ({lo:g} rpm) to maximum speed ({hi:g} rpm), {source}"


def travel_speed_at(calibration, engine_speed_rpm):
    """Travel speed at full HST displacement at an engine speed [m/s]."""
    return float(calibration.max_travel_speed_m_per_s * engine_speed_rpm / calibration.reference_engine_speed_rpm)


def travel_speed_range(calibration):
    """Travel speeds the HST reaches [m/s]: ``((0, at maximum map speed), (0, at the reference speed))``.

    The first is the span of travel-speed sliders, the second their default.
    """
    (_lo, hi), _reason = map_range(calibration)
    top = travel_speed_at(calibration, hi)
    return (0.0, top), (0.0, min(top, float(calibration.max_travel_speed_m_per_s)))

"""Physical plausibility of a whole calibration, whatever route it came by (identified, restored, overridden).

Field bounds are read from the parameter metadata where the quantity is declared (a calibration's
machine constants from :class:`~collector_model.inputs.spec.MachineSpec`, its working-point values
from :class:`~collector_model.model.simulation.Scenario`); this module adds the relations between
values that no single bound expresses (a scaled efficiency curve above 1, fuel below zero at no load).
Every check raises :class:`~collector_model.errors.InputError` naming the key.
"""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError
from collector_model.inputs.spec import MachineSpec
from collector_model.inputs.spec_plausibility import check_between, check_bounded, check_positive, check_sprocket
from collector_model.model import engine
from collector_model.model.simulation import Scenario
from collector_model.parameters import parameters

#: Willans slopes [kg/kWh] a calibration may carry. Below the first, the engine would turn more than all of its
#: fuel's heat into work at the margin (42.7 MJ/kg: 0.084 kg/kWh); above the second, less than 5 %. The narrower
#: band :data:`~collector_model.model.engine.PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH` only warns.
WILLANS_SLOPE_LIMITS_KG_PER_KWH = (3.6 / engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG, 1.7)
#: Lower heating values [MJ/kg] of liquid fuels a calibration may carry (alcohols to light hydrocarbons).
LOWER_HEATING_VALUE_RANGE_MJ_PER_KG = (15.0, 50.0)
#: Longest text a calibration carries in a provenance entry [characters].
MAX_TEXT_CHARS = 2000


def identified_relations(cal):
    """What an identified calibration must satisfy, as ``(key, values, low, high, unit)``: ``low < values <= high``.

    The values broadcast over leading axes, so a batch of Monte Carlo draws (parameters of shape
    ``(D, 1)``) is checked at once (:func:`implausible_draws`).

    Parameters
    ----------
    cal : Calibration
        One calibration, or a batch of draws (parameters of shape ``(D, 1)``).
    """
    fl = cal.full_load
    speeds = np.asarray(fl.engine_speed_rpm, dtype=float)
    # The no-load line is fitted over the working speeds; extrapolated far below them (towards idle) a
    # well-identified line may dip under zero, so positivity is asked from maximum-torque speed upwards.
    working = speeds[int(np.argmax(np.asarray(fl.torque_nm, dtype=float))):]
    with np.errstate(all="ignore"):
        q0 = engine.no_load_fuel_rate(working, cal.willans.no_load)
        slope = engine.willans_slope(speeds, cal.willans)
        scaled_hst = np.asarray(cal.hst(np.asarray(cal.hst.displacement_ratio)))
    return (
        ("pump_volumetric_efficiency", cal.pump_volumetric_efficiency, 0, 1, "-"),
        ("hydraulic_efficiency", cal.hydraulic_efficiency, 0, 1, "-"),
        ("pump_pressure_bar", cal.pump_pressure_bar, 0, np.inf, "bar"),
        ("sprocket_torque_nm", cal.sprocket_torque_nm, 0, np.inf, "N m"),
        ("willans.no_load", q0, 0, np.inf, "kg/h (no-load fuel from maximum-torque speed to the end of the full-load curve)"),
        ("willans.slope_coeffs_kg_per_kwh", slope, *WILLANS_SLOPE_LIMITS_KG_PER_KWH,
         "kg/kWh (Willans slope over the full-load speeds)"),
        ("hst.correction_factor", scaled_hst, 0, 1, "- (scaled HST efficiency)"),
    )


def implausible_draws(batched, n_draws):
    """The first relation of :func:`identified_relations` each of ``n_draws`` draws breaks ('' where none).

    Parameters
    ----------
    batched : Calibration
        Draws as one calibration whose identified parameters have shape ``(n_draws, 1)``.
    n_draws : int
        Number of draws [-].

    Returns
    -------
    numpy.ndarray of str, shape ``(n_draws,)``
    """
    reason = np.full(n_draws, "", dtype=object)
    for key, values, low, high, _unit in identified_relations(batched):
        v = np.broadcast_to(np.asarray(values, dtype=float), (n_draws, *np.shape(values)[1:])).reshape(n_draws, -1)
        bad = np.any(~(v > low) | ~(v <= high), axis=1)
        reason[bad & (reason == "")] = key
    return reason


#: Parameters a user may set by hand (top-level numbers, plus the HST correction factor); a calibration
#: marks no others as overridden.
OVERRIDABLE = (
    "hydraulic_efficiency", "hst_correction_factor", "pump_volumetric_efficiency", "pump_pressure_bar",
    "sprocket_torque_nm", "max_travel_speed_m_per_s", "no_load_intercept_kg_per_h", "no_load_slope_kg_per_h_per_krpm",
)


def check_calibration(cal, name=None):
    """Refuse a calibration no real collector can have; returns ``cal`` unchanged when plausible.

    Parameters
    ----------
    cal : Calibration
    name : str, optional
        File the calibration came from (named in the error).
    """
    machine = parameters(MachineSpec)
    for key in ("pump_displacement_cc_per_rev", "pump_speed_ratio", "max_travel_speed_m_per_s",
                "reference_engine_speed_rpm", "sprocket_pitch_diameter_mm"):
        check_bounded(getattr(cal, key), machine[key], key, name)
    scenario = parameters(Scenario)
    for key in ("hydraulic_efficiency", "pump_pressure_bar", "sprocket_torque_nm"):
        check_bounded(getattr(cal, key), scenario[key], key, name)
    check_between([cal.hydraulic_efficiency_std], 0, 1, "hydraulic_efficiency_std", name, "-", low_inclusive=True)
    check_between([cal.lower_heating_value_mj_per_kg], *LOWER_HEATING_VALUE_RANGE_MJ_PER_KG,
             "lower_heating_value_mj_per_kg", name, "MJ/kg")
    for key, r2 in (("hst_fit_r2", cal.hst_fit_r2), ("willans.r2", cal.willans.r2)):
        if r2 is not None and not np.isnan(r2):  # undefined (no spread to explain)
            check_between([r2], -np.inf, 1, key, name, "-")
    for key, v in (("hst_fit_rmse", cal.hst_fit_rmse), ("willans.rmse", cal.willans.rmse)):
        if v is not None and not np.isnan(v):
            check_between([v], 0, np.inf, key, name, "", low_inclusive=True)

    fl = cal.full_load
    speeds = np.asarray(fl.engine_speed_rpm, dtype=float)
    if speeds.size < 2 or np.any(np.diff(speeds) <= 0) or speeds[0] <= 0:
        raise InputError("'full_load.engine_speed_rpm' must be positive and strictly increasing", file=name,
                         column="full_load.engine_speed_rpm", expected="at least two increasing speeds > 0 rpm")
    for key in ("torque_nm", "bsfc_g_per_kwh"):
        v = np.asarray(getattr(fl, key), dtype=float)
        if v.shape != speeds.shape:
            raise InputError(f"'full_load.{key}' has {v.size} values for {speeds.size} speeds", file=name,
                             column=f"full_load.{key}")
    check_between(fl.torque_nm, 0, np.inf, "full_load.torque_nm", name, "N m")
    # a BSFC below the fuel's heat equivalent (84 g/kWh for diesel) is an efficiency above 1
    check_between(fl.bsfc_g_per_kwh, 3600.0 / cal.lower_heating_value_mj_per_kg, 5000.0, "full_load.bsfc_g_per_kwh", name,
             "g/kWh")
    if not speeds[0] <= cal.reference_engine_speed_rpm <= speeds[-1]:
        raise InputError(f"'reference_engine_speed_rpm' = {cal.reference_engine_speed_rpm!r} lies outside the full-load "
                         f"curve ({speeds[0]:g}-{speeds[-1]:g} rpm)", file=name, column="reference_engine_speed_rpm",
                         expected="an engine speed on the full-load curve")

    check_sprocket(cal, name, "sprocket_pitch_diameter_mm")
    hst = cal.hst
    check_between(hst.displacement_ratio, 0, 1, "hst.displacement_ratio", name, "-", low_inclusive=True)
    check_between(hst.reference_efficiency, 0, 1, "hst.reference_efficiency", name, "-")
    check_positive(hst.correction_factor, "hst.correction_factor", name, "-")
    for key, values, low, high, unit in identified_relations(cal):
        check_between(values, low, high, key, name, unit)

    if not all(isinstance(k, str) for k in cal.overridden) or not set(cal.overridden) <= set(OVERRIDABLE):
        raise InputError(f"'overridden' = {list(cal.overridden)!r:.200}", file=name, column="overridden",
                         expected=f"names among {', '.join(OVERRIDABLE)}")
    if not all(isinstance(k, str) and isinstance(v, str) and len(k) + len(v) <= MAX_TEXT_CHARS
               for k, v in cal.provenance.items()) or len(cal.provenance) > 100:
        raise InputError("'provenance' must map parameter names to short texts", file=name, column="provenance",
                         expected=f"at most 100 entries of at most {MAX_TEXT_CHARS} characters")
    return cal



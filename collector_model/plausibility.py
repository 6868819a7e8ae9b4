"""Physical plausibility of a whole calibration or machine specification, whatever route it came by.

Field bounds are read from the parameter metadata where the quantity is declared (a calibration's
machine constants from :class:`~collector_model.inputs.spec.MachineSpec`, its working-point values
from :class:`~collector_model.model.simulation.Scenario`); this module adds the relations between
values that no single bound expresses (a scaled efficiency curve above 1, fuel below zero at no load).
Every check raises :class:`~collector_model.errors.InputError` naming the key.
"""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError, is_finite_number
from collector_model.model import driving, engine
from collector_model.parameters import parameters

#: Willans slopes [kg/kWh] a calibration may carry. Below the first, the engine would turn more than all of its
#: fuel's heat into work at the margin (42.7 MJ/kg: 0.084 kg/kWh); above the second, less than 5 %. The narrower
#: band :data:`~collector_model.model.engine.PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH` only warns.
WILLANS_SLOPE_LIMITS_KG_PER_KWH = (3.6 / engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG, 1.7)
#: Lower heating values [MJ/kg] of liquid fuels a calibration may carry (alcohols to light hydrocarbons).
LOWER_HEATING_VALUE_RANGE_MJ_PER_KG = (15.0, 50.0)
#: Longest text a calibration carries in a provenance entry [characters].
MAX_TEXT_CHARS = 2000


def _bounded(value, p, key, name):
    if not p.accepts(value):
        raise InputError(f"'{key}' = {value!r} is implausible", file=name, column=key, expected=f"{p.expected} {p.unit}")


def _positive(value, key, name, unit):
    if not (is_finite_number(value) and value > 0):
        raise InputError(f"'{key}' = {value!r} must be positive", file=name, column=key, expected=f"a number > 0 {unit}")


def _between(values, low, high, key, name, unit, low_inclusive=False):
    v = np.asarray(values, dtype=float)
    bad = ~((v >= low) if low_inclusive else (v > low)) | ~(v <= high)
    if np.any(bad):
        expected = f"{'>=' if low_inclusive else '>'} {low:.4g}" + (f" and <= {high:.4g}" if np.isfinite(high) else "")
        raise InputError(f"'{key}' reaches {v[bad][0]:.4g} {unit}", file=name, column=key, expected=expected)


def check_calibration(cal, name=None):
    """Refuse a calibration no real collector can have; returns ``cal`` unchanged when plausible.

    Parameters
    ----------
    cal : Calibration
    name : str, optional
        File the calibration came from (named in the error).
    """
    from collector_model.identify.calibration import OVERRIDABLE
    from collector_model.inputs.spec import MachineSpec
    from collector_model.model.simulation import Scenario

    machine = parameters(MachineSpec)
    for key in ("pump_displacement_cc_per_rev", "pump_speed_ratio", "max_travel_speed_m_per_s",
                "reference_engine_speed_rpm", "sprocket_pitch_diameter_mm"):
        _bounded(getattr(cal, key), machine[key], key, name)
    scenario = parameters(Scenario)
    for key in ("hydraulic_efficiency", "pump_pressure_bar", "sprocket_torque_nm"):
        _bounded(getattr(cal, key), scenario[key], key, name)
    _positive(cal.pump_pressure_bar, "pump_pressure_bar", name, "bar")
    _positive(cal.sprocket_torque_nm, "sprocket_torque_nm", name, "N m")
    _between([cal.pump_volumetric_efficiency], 0, 1, "pump_volumetric_efficiency", name, "-")
    _between([cal.hydraulic_efficiency_std], 0, 1, "hydraulic_efficiency_std", name, "-", low_inclusive=True)
    _between([cal.lower_heating_value_mj_per_kg], *LOWER_HEATING_VALUE_RANGE_MJ_PER_KG,
             "lower_heating_value_mj_per_kg", name, "MJ/kg")
    for key in ("hst_fit_r2", "willans.fit_r2"):
        r2 = cal.hst_fit_r2 if key == "hst_fit_r2" else cal.willans.fit_r2
        if r2 is not None:
            _between([r2], -np.inf, 1, key, name, "-")
    for key, v in (("hst_fit_rmse", cal.hst_fit_rmse), ("willans.fit_rms_kg_per_h", cal.willans.fit_rms_kg_per_h)):
        if v is not None:
            _between([v], 0, np.inf, key, name, "", low_inclusive=True)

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
    _between(fl.torque_nm, 0, np.inf, "full_load.torque_nm", name, "N m")
    # a BSFC below the fuel's heat equivalent (84 g/kWh for diesel) is an efficiency above 1
    _between(fl.bsfc_g_per_kwh, 3600.0 / cal.lower_heating_value_mj_per_kg, 5000.0, "full_load.bsfc_g_per_kwh", name,
             "g/kWh")
    if not speeds[0] <= cal.reference_engine_speed_rpm <= speeds[-1]:
        raise InputError(f"'reference_engine_speed_rpm' = {cal.reference_engine_speed_rpm!r} lies outside the full-load "
                         f"curve ({speeds[0]:g}-{speeds[-1]:g} rpm)", file=name, column="reference_engine_speed_rpm",
                         expected="an engine speed on the full-load curve")

    _check_sprocket(cal, name, "sprocket_pitch_diameter_mm")
    with np.errstate(all="ignore"):
        q0 = engine.no_load_fuel_rate(speeds, cal.willans.no_load)
        slope = engine.willans_slope(speeds, cal.willans)
    _between(q0, 0, np.inf, "willans.no_load", name, "kg/h (no-load fuel over the full-load speeds)")
    _between(slope, *WILLANS_SLOPE_LIMITS_KG_PER_KWH, "willans.slope_coeffs_kg_per_kwh", name,
             "kg/kWh (Willans slope over the full-load speeds)")

    hst = cal.hst
    _between(hst.displacement_ratio, 0, 1, "hst.displacement_ratio", name, "-", low_inclusive=True)
    _between(hst.reference_efficiency, 0, 1, "hst.reference_efficiency", name, "-")
    _positive(hst.correction_factor, "hst.correction_factor", name, "-")
    _between(np.asarray(hst(np.asarray(hst.displacement_ratio))), 0, 1,
             "hst.correction_factor", name, "- (scaled HST efficiency)")

    if not all(isinstance(k, str) for k in cal.overridden) or not set(cal.overridden) <= set(OVERRIDABLE):
        raise InputError(f"'overridden' = {list(cal.overridden)!r:.200}", file=name, column="overridden",
                         expected=f"names among {', '.join(OVERRIDABLE)}")
    if not all(isinstance(k, str) and isinstance(v, str) and len(k) + len(v) <= MAX_TEXT_CHARS
               for k, v in cal.provenance.items()) or len(cal.provenance) > 100:
        raise InputError("'provenance' must map parameter names to short texts", file=name, column="provenance",
                         expected=f"at most 100 entries of at most {MAX_TEXT_CHARS} characters")
    return cal


def check_machine(spec, name=None):
    """Refuse a machine specification whose speeds contradict each other; returns ``spec`` when plausible.

    The idle, rated and maximum speeds must be ordered and the reference speed of the travel speed among
    them; the drive sprocket must turn slower than the engine at full displacement (a tiny sprocket would
    ask for thousands of sprocket revolutions per minute).
    """
    if not spec.idle_speed_rpm < spec.rated_speed_rpm <= spec.max_speed_rpm:
        raise InputError(f"engine speeds idle {spec.idle_speed_rpm:g}, rated {spec.rated_speed_rpm:g}, maximum "
                         f"{spec.max_speed_rpm:g} rpm are not in order", file=name, column="engine.rated_speed_rpm",
                         expected="idle < rated <= maximum")
    if not spec.idle_speed_rpm <= spec.reference_engine_speed_rpm <= spec.max_speed_rpm:
        raise InputError(f"reference engine speed {spec.reference_engine_speed_rpm:g} rpm lies outside idle-maximum "
                         f"({spec.idle_speed_rpm:g}-{spec.max_speed_rpm:g} rpm)", file=name,
                         column="hst.reference_engine_speed_rpm", expected="idle <= reference <= maximum speed")
    _check_sprocket(spec, name, "driving_unit.sprocket_pitch_diameter_mm")
    return spec


def _check_sprocket(machine, name, key):
    """The drive sprocket turns slower than the engine at full displacement and reference speed."""
    with np.errstate(all="ignore"):
        sprocket_rpm = float(driving.sprocket_speed_from_travel_speed(machine.max_travel_speed_m_per_s,
                                                                      machine.sprocket_pitch_diameter_mm))
    if not sprocket_rpm <= machine.reference_engine_speed_rpm:
        raise InputError(f"sprocket pitch diameter {machine.sprocket_pitch_diameter_mm:g} mm turns the sprocket at "
                         f"{sprocket_rpm:.4g} rpm at full displacement, faster than the engine", file=name, column=key,
                         expected="a sprocket turning slower than the engine (a diameter of some centimetres)")

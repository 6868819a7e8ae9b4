"""The identification steps, run once by calibrate() and over every draw at once by the Monte Carlo.

Every measured array is shaped ``(n,)`` for one identification or ``(draws, n)`` for many
(perturbed, resampled); each step returns its value with where it came from, as floats for one
identification and as arrays shaped ``(draws, 1)`` for many (:mod:`collector_model.model.fitting`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from collector_model.errors import InputError
from collector_model.model import driving, engine, hydraulics
from collector_model.model.fitting import fitted

#: Measured columns identification reads, per table (``engine_power_kw`` optional in both).
FIELD_COLUMNS = ("engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                 "sprocket_torque_nm", "fuel_rate_kg_per_h", "hydraulic_power_kw", "driving_power_kw", "engine_power_kw")
HYDRAULIC_COLUMNS = ("engine_speed_rpm", "hydraulic_power_kw", "engine_power_kw", "fuel_rate_kg_per_h")


@dataclass(frozen=True)
class Identified:
    """One identified quantity.

    Attributes
    ----------
    value : object
        The fit (a float or ``(draws, 1)`` array, or a fit object whose parameters are).
    provenance : str
        Where it came from, in words.
    data : dict
        Per-sample intermediate results (column -> array), for tables and figures.
    """

    value: object
    provenance: str
    data: dict = field(default_factory=dict)


def measured_columns(table, names):
    """The columns of ``table`` among ``names`` as float arrays (absent ones left out).

    Parameters
    ----------
    table : pandas.DataFrame
    names : iterable of str
        Column names, each with its unit suffix (``engine_speed_rpm`` [rpm], ...).
    """
    present = [c for c in names if c in table]
    values = table[present].to_numpy(dtype=float)  # one block read; column by column is several times slower
    return {c: np.ascontiguousarray(values[:, i]) for i, c in enumerate(present)}


def engine_power_or_from_fuel(columns, willans):
    """The table's engine power [kW] where it has one, else ``(fuel - Q_a) / B`` with ``willans``.

    Parameters
    ----------
    columns : dict
        Measured columns (:func:`measured_columns`): ``engine_power_kw`` [kW], or ``engine_speed_rpm`` [rpm]
        and ``fuel_rate_kg_per_h`` [kg/h].
    willans : WillansLine
    """
    if "engine_power_kw" in columns:
        return columns["engine_power_kw"]
    return np.asarray(engine.engine_power_from_fuel(columns["engine_speed_rpm"], columns["fuel_rate_kg_per_h"], willans))


def field_engine_power(field_tests, willans):
    """Field engine power [kW]: the table's column where given, else the Willans estimate from fuel.

    Parameters
    ----------
    field_tests : pandas.DataFrame
        Field table with ``engine_power_kw`` [kW], or ``engine_speed_rpm`` [rpm] and ``fuel_rate_kg_per_h`` [kg/h].
    willans : WillansLine
    """
    return engine_power_or_from_fuel(measured_columns(field_tests, ("engine_speed_rpm", "fuel_rate_kg_per_h",
                                                                    "engine_power_kw")), willans)


def identify_willans_line(field, no_load, full_load, use_samples, slope_degree, sources):
    """Willans line from the field samples, or from the no-load samples and the full-load curve (section 2.6).

    Parameters
    ----------
    field, no_load : dict
        Measured columns (:func:`measured_columns`); the no-load speeds ``(n,)`` shared by all draws.
    full_load : engine.FullLoadCurve
    use_samples : bool
        Fit the field table's (speed, engine power, fuel); else the curves.
    slope_degree : int
        Polynomial degree of the Willans slope in engine speed.
    sources : dict
        Table name -> file name, for the provenance.
    """
    if use_samples:
        line = engine.fit_willans_line(field["engine_speed_rpm"], field["engine_power_kw"], field["fuel_rate_kg_per_h"],
                                       slope_degree)
        return Identified(line, f"least squares on (speed, engine power, fuel) of {sources.get('field', 'field tests')}")
    nl = engine.fit_no_load_fuel_line(no_load["engine_speed_rpm"], no_load["fuel_rate_kg_per_h"])
    return Identified(engine.fit_willans_line_from_full_load(full_load, nl, slope_degree),
                      f"no-load line of {sources.get('no_load')} and full-load curve of {sources.get('full_load')}")


def identify_volumetric_efficiency(field, machine, sources, check=True):
    """Pump volumetric efficiency [-]: field flows against displacement x pump speed, through the origin.

    The value is a :class:`~collector_model.model.hydraulics.VolumetricEfficiencyFit`.

    Parameters
    ----------
    field : dict
        Measured columns: ``engine_speed_rpm`` [rpm] and ``pump_flow_l_per_min`` [L/min], ``(n,)`` or ``(D, n)``.
    machine : Calibration or MachineSpec
        Pump displacement [cm3/rev] and speed ratio [-].
    sources : dict
        Table name -> file name, for messages.
    check : bool
        Refuse an impossible efficiency (Monte Carlo draws are checked as a batch instead).
    """
    fit = hydraulics.fit_volumetric_efficiency(field["engine_speed_rpm"], field["pump_flow_l_per_min"],
                                               machine.pump_displacement_cc_per_rev, machine.pump_speed_ratio)
    if check and np.any(hydraulics.implausible_volumetric_efficiency(fit.volumetric_efficiency)):
        # the field's flows and the machine's pump disagree: name both
        lo, _ = hydraulics.PLAUSIBLE_VOLUMETRIC_EFFICIENCY
        raise InputError(
            f"measured pump flows imply a volumetric efficiency of {np.min(fit.volumetric_efficiency):.3f} with the "
            f"pump of the machine specification ({machine.pump_displacement_cc_per_rev:g} cm3/rev at "
            f"{machine.pump_speed_ratio:g} x engine speed)", file=sources.get("field"), column="pump_flow_l_per_min",
            expected=f"{lo} to 1 (flows near displacement x pump speed); check the pump displacement, the pulley ratio "
                     "(pump speed / engine speed) and the flow units", against=sources.get("machine"))
    return Identified(fit, f"least squares on pump flows of {sources.get('field')}")


def identify_hydraulic_efficiency(hydraulic, willans, engine_power_source, sources, check=True):
    """Net hydraulic efficiency ``eta_h``: mean ``P_h / P_e`` of the hydraulic-only tests (section 3.1.2).

    Parameters
    ----------
    hydraulic : dict
        Measured columns of the hydraulic tests.
    willans : engine.WillansLine
        Converts the tests' fuel to engine power when ``engine_power_source`` is ``fuel`` or the table
        has no engine power.
    engine_power_source : {"given", "fuel"}
    sources : dict
        Table name -> file name, for messages.
    check : bool, default True
        Refuse an impossible efficiency (Monte Carlo draws are checked as a batch instead).
    """
    if engine_power_source == "given" and "engine_power_kw" in hydraulic:
        p_e, how = hydraulic["engine_power_kw"], "engine power column"
    elif "fuel_rate_kg_per_h" in hydraulic:
        p_e = np.asarray(engine.engine_power_from_fuel(hydraulic["engine_speed_rpm"], hydraulic["fuel_rate_kg_per_h"],
                                                       willans))
        how = "engine power from fuel with the Willans line"
    else:
        raise InputError("hydraulic tests need a fuel rate column to compute engine power",
                         file=sources.get("hydraulic"), column="fuel_rate_kg_per_h")
    fit = hydraulics.fit_hydraulic_efficiency(hydraulic["hydraulic_power_kw"], p_e)
    impossible = np.atleast_1d(hydraulics.impossible_hydraulic_efficiency(fit.per_test))
    bad = np.flatnonzero(impossible.reshape(-1, impossible.shape[-1]).any(axis=0))
    if check and bad.size:
        values = ", ".join(f"{v:.3f}" for v in np.asarray(fit.per_test)[impossible][:5])
        raise InputError(
            f"hydraulic efficiency P_h / P_e is impossible ({values}); the engine power is too low for the "
            "hydraulic power measured: check the engine power column or the Willans line used to compute it",
            file=sources.get("hydraulic", "hydraulic tests"), column="engine_power_kw", row=(bad + 1).tolist(),
            expected="0 < P_h / P_e <= 1")
    return Identified(fit, f"mean P_h / P_e of {sources.get('hydraulic')} ({how})", {"engine_power_used_kw": p_e})


def identify_hst_factor(field, field_engine_power_kw, hydraulic_efficiency, reference, machine, sources, check=True,
                        checked_against=("hydraulic",)):
    """HST correction factor: least squares of the field efficiencies on the reference curve (section 3.1.3).

    The field efficiency of each condition is ``P_d / (P_e - P_h / eta_h)``.

    Parameters
    ----------
    field : dict
        Measured columns: displacement ratio [-], driving power [kW], hydraulic power [kW], ``(n,)`` or ``(D, n)``.
    field_engine_power_kw : array_like
        Field engine power [kW].
    hydraulic_efficiency : float or array_like
        ``eta_h`` [-].
    reference : HSTReference
        Reference HST efficiency curve [-] against displacement ratio [-].
    machine : Calibration or MachineSpec
    sources : dict
        Table name -> file name, for messages.
    check : bool
        Refuse an impossible factor (Monte Carlo draws are checked as a batch instead).
    checked_against : tuple of str
        The tables besides the field's that ``eta_h`` and the engine power come from, named when the
        efficiencies are implausible.
    """
    speed = field["engine_speed_rpm"]
    x = driving.displacement_ratio_from_travel_speed(field["travel_speed_m_per_s"], speed,
                                                     machine.max_travel_speed_m_per_s, machine.reference_engine_speed_rpm)
    eta_d = driving.field_hst_efficiency(field["driving_power_kw"], field_engine_power_kw, field["hydraulic_power_kw"],
                                         hydraulic_efficiency)
    bad = np.flatnonzero(~np.isfinite(eta_d) | (eta_d <= 0) | (eta_d > 1))
    if check and bad.size:
        raise InputError(
            "field engine power leaves no plausible power for the drive: P_d / (P_e - P_h / eta_h) is "
            f"{', '.join(f'{v:.2f}' for v in eta_d[bad][:5])} with eta_h = {float(np.mean(hydraulic_efficiency)):.3f} of "
            "the hydraulic tests", file=sources.get("field"), column="engine_power_kw", row=(bad + 1).tolist(),
            expected="0 < driving efficiency <= 1; check fuel rate, powers and eta_h",
            against=tuple(str(sources.get(k, k)) for k in checked_against))
    fit = driving.fit_hst_correction_factor(x, eta_d, reference)
    return Identified(fit, f"reference {sources.get('hst_reference')}, factor by least squares on {sources.get('field')}",
                      {"displacement_ratio": np.asarray(x), "field_efficiency": np.asarray(eta_d)})


def identify_mean(values, sources):
    """A representative value (pressure, torque): the field mean.

    Parameters
    ----------
    values : array_like
        Samples over the last axis [unit of the quantity], ``(n,)`` or ``(D, n)``.
    sources : tuple of str
        Tables the values come from.
    """
    return Identified(fitted(np.mean(values, axis=-1, keepdims=True)), f"mean of {sources.get('field')}")


@dataclass(frozen=True)
class Identification:
    """Every identification step's result (each an :class:`Identified`)."""

    willans: Identified
    pump_volumetric_efficiency: Identified
    hydraulic_efficiency: Identified
    hst: Identified
    pump_pressure_bar: Identified
    sprocket_torque_nm: Identified


def identify(field, hydraulic, no_load, full_load, hst_reference, machine, sources, use_samples=True,
             hydraulic_engine_power="given", slope_degree=2, check=True):
    """Run every identification step in order: Willans line, eta_v, eta_h, HST factor, pressure, torque.

    Parameters
    ----------
    field, hydraulic, no_load : dict
        Measured columns (:func:`measured_columns`), each ``(n,)`` or ``(draws, n)``.
    full_load : engine.FullLoadCurve
    hst_reference : driving.HstEfficiencyCurve
        Reference HST curve (its factor is ignored).
    machine : MachineSpec or Calibration
        Anything with the pump displacement and speed ratio, the travel speed at full displacement and
        its reference engine speed.
    sources : dict
        Table name -> file name, for the provenance and error messages.
    use_samples, hydraulic_engine_power, slope_degree
        As in :func:`~collector_model.identify.calibration.calibrate`.
    check : bool, default True
        Refuse implausible results; off for Monte Carlo draws, whose deterministic run was checked.

    Returns
    -------
    Identification
    """
    willans = identify_willans_line(field, no_load, full_load, use_samples, slope_degree, sources)
    eta_v = identify_volumetric_efficiency(field, machine, sources, check)
    eta_h = identify_hydraulic_efficiency(hydraulic, willans.value, hydraulic_engine_power, sources, check)
    # the engine power of the field (when it has none) and of the hydraulic tests (from fuel) come from the Willans
    # line: from the no-load and full-load tables unless it was fitted to field samples
    curves = () if use_samples else ("no_load", "full_load")
    hst = identify_hst_factor(field, engine_power_or_from_fuel(field, willans.value), eta_h.value.mean, hst_reference,
                              machine, sources, check, ("hydraulic", *curves))
    return Identification(willans, eta_v, eta_h, hst, identify_mean(field["pump_pressure_bar"], sources),
                          identify_mean(field["sprocket_torque_nm"], sources))


__all__ = ["FIELD_COLUMNS", "HYDRAULIC_COLUMNS", "Identification", "Identified", "engine_power_or_from_fuel",
           "field_engine_power", "identify", "identify_hst_factor", "identify_hydraulic_efficiency", "identify_mean",
           "identify_volumetric_efficiency", "identify_willans_line", "measured_columns"]

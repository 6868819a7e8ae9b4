"""Design studies built on the model: scenario comparison, the ASABE baseline beside the calibration."""

from __future__ import annotations

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.identify.validation import calibration_under_load
from collector_model.metrics import fit_metrics
from collector_model.model.asabe import asabe_fuel_rate
from collector_model.model.fieldwork import field_economics
from collector_model.model.hydraulics import pump_flow
from collector_model.model.simulation import simulate_at_travel_speed
from collector_model.studies.analysis import fuel_optimal_operation

#: Savings smaller than this [%] read "uses the same".
SAME_FUEL_PCT = 0.05


def saving_text(saving_pct):
    """The fuel of a scenario against the reference in words, so its sign needs no guessing.

    Parameters
    ----------
    saving_pct : float
        Saving against the reference [%] (positive: less fuel), as ``saving_pct`` of :func:`compare_scenarios`.

    Returns
    -------
    str
        ``"uses 1.0 % less"`` for +1 %, ``"uses 1.0 % more"`` for -1 %, ``"uses the same"`` within
        :data:`SAME_FUEL_PCT`, blank for NaN.
    """
    if saving_pct is None or not np.isfinite(saving_pct):
        return ""
    if abs(saving_pct) < SAME_FUEL_PCT:
        return "uses the same"
    return f"uses {abs(saving_pct):.1f} % {'less' if saving_pct > 0 else 'more'}"


def compare_scenarios(scenarios, travel_speed_m_per_s, calibration, engine_speed_range_rpm=None,
                      engine_speed_step_rpm=1.0, limits=None, engine_speed_rpm=None):
    """Fuel-optimal operation of each scenario at each travel speed, with savings against the first.

    Parameters
    ----------
    scenarios : sequence of Scenario
        The first is the reference.
    travel_speed_m_per_s : array_like
        [m/s]
    calibration : Calibration
    engine_speed_range_rpm : (float, float), optional
        Engine speeds searched [rpm];
        when None, the machine's maximum-torque to rated speed (:func:`collector_model.studies.ranges.search_range`).
    engine_speed_step_rpm : float
    limits : OperatingLimits, optional
        Limits every operating point must meet (see :func:`~collector_model.studies.analysis.fuel_optimal_operation`).
    engine_speed_rpm : float, optional
        Compare every scenario at this engine speed [rpm] instead of at each one's optimum.

    Returns
    -------
    pandas.DataFrame
        One row per travel speed and scenario: optimum, ``fuel_l_per_ha``, ``co2_kg_per_ha`` and
        ``saving_l_per_ha`` / ``saving_pct`` against the first scenario at the same travel speed
        (positive: uses less fuel than the first), and ``cost_per_ha`` when every scenario has a fuel
        price (a cost for some scenarios only could not be compared); ``at_search_limit``; and
        ``note``: where a variable pump's set flow exceeds the fixed pump's flow at that engine speed (the
        variable pump then does more hydraulic work, not the same work cheaper). With ``engine_speed_rpm``
        the rows are at that engine speed instead of each scenario's optimum.
    """
    frames = []
    if engine_speed_rpm is not None:
        engine_speed_range_rpm, engine_speed_step_rpm = (float(engine_speed_rpm), float(engine_speed_rpm)), 1.0
    for order, sc in enumerate(scenarios):
        opt = fuel_optimal_operation(travel_speed_m_per_s, calibration, sc, engine_speed_range_rpm, engine_speed_step_rpm,
                                     limits)
        frames.append(field_economics(opt, sc, calibration).assign(scenario=sc.name, scenario_order=order,
                                                                   note=flow_notes(opt, sc, calibration)))
    table = pd.concat(frames, ignore_index=True)
    # Every scenario's rows follow the requested travel speeds in order: compare row by row.
    ref = np.tile(frames[0]["fuel_l_per_ha"].to_numpy(), len(frames))
    table["saving_l_per_ha"] = ref - table["fuel_l_per_ha"]
    table["saving_pct"] = 100 * table["saving_l_per_ha"] / ref
    priced = all(sc.fuel_price_per_l > 0 for sc in scenarios)
    cols = ["travel_speed_m_per_s", "scenario", "engine_speed_rpm", "displacement_ratio", "fuel_rate_kg_per_h",
            "sfc_g_per_kwh", "load_factor", "field_capacity_ha_per_h", "fuel_l_per_ha", "co2_kg_per_ha",
            *(["cost_per_ha"] if priced else []), "saving_l_per_ha", "saving_pct", "feasible",
            "at_search_limit", "note"]
    table["request"] = np.tile(np.arange(len(frames[0])), len(frames))
    return table.sort_values(["request", "scenario_order"], kind="stable")[cols].reset_index(drop=True)


def flow_notes(optimum, scenario, calibration):
    """Per optimum row: a note where a variable pump's set flow exceeds the fixed pump's flow at that engine speed.

    The fixed pump's flow is displacement x pump speed x volumetric efficiency (x the scenario's flow
    scale); empty text where there is nothing to say.
    """
    n = optimum["engine_speed_rpm"].to_numpy(dtype=float)
    if scenario.pump != "variable" or scenario.driving_only:
        return np.full(n.shape, "", dtype=object)
    scenario = scenario.for_machine(calibration)  # a flow given as a share of the fixed pump's, in L/min
    fixed = pump_flow(n, calibration.pump_displacement_cc_per_rev, calibration.pump_speed_ratio,
                      calibration.pump_volumetric_efficiency)
    more = np.nan_to_num(scenario.variable_flow_l_per_min - fixed) > 0
    text = [f"set flow {scenario.variable_flow_l_per_min:.4g} L/min exceeds the fixed pump's {q:.4g} L/min at {s:.0f} rpm"
            if m else "" for m, q, s in zip(more, fixed, n, strict=True)]
    return np.asarray(text, dtype=object)


def asabe_baseline(calibration, field_tests, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l=D.FUEL_DENSITY_KG_PER_L,
                   scenario=None, load="representative"):
    """Fuel of each field condition by ASABE D497.7 and by the calibrated Willans line, against measured.

    Both models get the same simulated engine power at the measured engine speed, so the
    difference is the fuel model alone. ``load`` is validation's
    (:func:`~collector_model.identify.validation.calibration_under_load`): that engine power is simulated at the
    representative pump pressure and sprocket torque (default, as the study) or at each condition's measured ones.

    Returns
    -------
    (pandas.DataFrame, dict)
        Per-condition fuel rates, and metrics (``calibrated``, ``asabe``) against the measured fuel.

    References
    ----------
    .. [1] ASABE D497.7, "Agricultural Machinery Management Data", section on fuel consumption. See docs/model.md.
    .. [2] Grisso, R. D., Kocher, M. F., Vaughan, D. H., "Predicting tractor fuel consumption", Applied
       Engineering in Agriculture 20(5): 553-561, 2004.
    """
    f = field_tests
    sim = simulate_at_travel_speed(f["engine_speed_rpm"].to_numpy(float), f["travel_speed_m_per_s"].to_numpy(float),
                                   calibration_under_load(calibration, f, scenario, load), scenario)
    asabe = asabe_fuel_rate(sim.engine_speed_rpm, sim.engine_power_kw, rated_power_kw, rated_speed_rpm,
                            fuel_density_kg_per_l)
    measured = f["fuel_rate_kg_per_h"].to_numpy(float)
    table = pd.DataFrame({"field": f["field"].to_numpy(), "engine_speed_rpm": sim.engine_speed_rpm,
                          "engine_power_kw": sim.engine_power_kw, "measured_fuel_rate_kg_per_h": measured,
                          "calibrated_fuel_rate_kg_per_h": sim.fuel_rate_kg_per_h, "asabe_fuel_rate_kg_per_h": asabe})
    metrics = {"calibrated": fit_metrics(measured, np.asarray(sim.fuel_rate_kg_per_h)),
               "asabe": fit_metrics(measured, np.asarray(asabe))}
    return table, metrics


def asabe_fuel_map(result, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l=D.FUEL_DENSITY_KG_PER_L):
    """ASABE D497.7 fuel rate [kg/h] at every point of a simulated map, from its engine speed and power.

    NaN where the map point is infeasible, so the baseline is compared only where the machine can run.

    References
    ----------
    .. [1] ASABE D497.7, "Agricultural Machinery Management Data", section on fuel consumption. See docs/model.md.
    .. [2] Grisso, R. D., Kocher, M. F., Vaughan, D. H., "Predicting tractor fuel consumption", Applied
       Engineering in Agriculture 20(5): 553-561, 2004.
    """
    fuel = asabe_fuel_rate(result.engine_speed_rpm, result.engine_power_kw, rated_power_kw, rated_speed_rpm,
                           fuel_density_kg_per_l)
    return np.where(result.feasible, fuel, np.nan)

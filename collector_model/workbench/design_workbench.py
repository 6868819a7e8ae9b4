"""The Design page's actions and tables, free of any user-interface library.

Decision variables offered with default bounds, the work profile as an editable table, the
optimisation with its sensitivity lines and map, and the tables and files the page downloads.
The design optimiser (scipy.optimize's searches, scipy.stats' sampling) is imported by the actions that run it:
``optimum`` and the Maps page take their default minimum flow from here without it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.inputs.scenarios import SCENARIO_KEYS, load_scenario, scenario_to_toml
from collector_model.inputs.work_profile import default_min_flow_l_per_min, read_work_profile, work_profile
from collector_model.model.hydraulics import pump_flow
from collector_model.model.simulation import fixed_pump_flow_at_reference
from collector_model.studies.limits import OperatingLimits
from collector_model.studies.ranges import search_range
from collector_model.workbench.study_workbench import (
    SCENARIO_NUMBERS,
    add_scenario,
    baseline_value,
    scenario_from_values,
    shown_value,
    unique_name,
)
from collector_model.workbench.validation_workbench import droop_from_key

#: Relative bounds of the decision variables the page offers first, as factors of the machine's value (the
#: article's design questions); the limits can raise the lower bound (:func:`default_bounds`).
SUGGESTED_BOUNDS = {"max_travel_speed_m_per_s": (0.7, 1.3), "pump_flow_scale": (0.6, 1.2),
                    "variable_flow_l_per_min": (0.6, 1.0)}
#: Other variables get the baseline value times these factors as bounds (within the editor's limits).
DEFAULT_SPAN = (0.7, 1.3)


def variable_choices():
    """Scenario key -> label of every numeric scenario field that can be a decision variable."""
    keys = {f: f"{t}.{k}" for (t, k), f in SCENARIO_KEYS.items() if t}
    return {keys[f]: SCENARIO_NUMBERS[f][0] for f in SCENARIO_NUMBERS if f in keys}


def default_bounds(key, calibration, min_flow_l_per_min=0.0, top_speed_m_per_s=0.0):
    """Bounds the page proposes for a variable, around the calibrated machine's own value and within its limits.

    Parameters
    ----------
    key : str
        Scenario key (``driving.max_travel_speed_m_per_s``).
    calibration : Calibration
    min_flow_l_per_min : float
        The working system's minimum flow [L/min]: no pump bound gives less at the highest engine speed searched
        (a fixed pump) or at all (a variable pump).
    top_speed_m_per_s : float
        Fastest travel speed of the work profile [m/s]: no final-ratio bound leaves it out of reach.

    Returns
    -------
    (float, float)
        Travel speed at full displacement: 0.7 to 1.3 x the machine's; fixed pump flow scale: 0.6 to 1.2; variable
        pump flow: 0.6 to 1 x the fixed pump's at the reference engine speed; others: +/- 30 % of the baseline value.
    """
    field = _field(key)
    _label, low, high, *_ = SCENARIO_NUMBERS[field]
    n_hi = search_range(calibration)[0][1]
    if field == "max_travel_speed_m_per_s":
        base = float(calibration.max_travel_speed_m_per_s)
        floor = top_speed_m_per_s * calibration.reference_engine_speed_rpm / n_hi
    elif field == "pump_flow_scale":
        base = 1.0
        fixed_top = float(np.mean(pump_flow(n_hi, calibration.pump_displacement_cc_per_rev, calibration.pump_speed_ratio,
                                            calibration.pump_volumetric_efficiency)))
        floor = min_flow_l_per_min / fixed_top
    elif field == "variable_flow_l_per_min":
        base, floor = fixed_pump_flow_at_reference(calibration), min_flow_l_per_min
    else:
        value = baseline_value(field, calibration)
        if value == 0:
            return (low, min(high, low + 1.0))
        return (max(low, value * DEFAULT_SPAN[0]), min(high, value * DEFAULT_SPAN[1]))
    lo_f, hi_f = SUGGESTED_BOUNDS[field]
    lo, hi = max(low, base * lo_f, floor), min(high, base * hi_f)
    return (lo, hi) if lo < hi else (lo, min(high, lo * DEFAULT_SPAN[1]))


def _field(key):
    return next(f for (t, k), f in SCENARIO_KEYS.items() if f"{t}.{k}" == key)


def example_profile_table():
    return read_work_profile().to_frame()


def profile_from_table(table, name="work profile table"):
    """A WorkProfile from the page's table (or an uploaded CSV's frame); rows left blank are ignored."""
    frame = pd.DataFrame(table).dropna(how="all")
    return work_profile(frame, name)


@dataclass(frozen=True)
class DesignRequest:
    """What the page asks for, in plain values (a cache key).

    Attributes
    ----------
    scenario_toml : str
        The base scenario as TOML.
    variables : tuple of (str, float, float)
        Key, low and high bound of each decision variable.
    profile : tuple of (float, float)
        Travel speed [m/s] and time share of each profile row.
    min_flow_l_per_min, max_load_factor : float
    pump : str or None
        Pump of the designs (None: the scenario's).
    seed : int
    min_stall_margin_s : float
        Shortest stone jam every operating point survives [s] (0: none).
    droop_key : tuple or None
        The governor droop its jam runs need
        (:func:`~collector_model.workbench.validation_workbench.stall_margin_options`).
    """

    scenario_toml: str
    variables: tuple
    profile: tuple
    min_flow_l_per_min: float
    max_load_factor: float
    pump: str | None = None
    seed: int = 0
    min_stall_margin_s: float = 0.0
    droop_key: tuple | None = None

    def limits(self):
        """The request's OperatingLimits (through their validator)."""
        return OperatingLimits(self.min_flow_l_per_min, self.max_load_factor, min_stall_margin_s=self.min_stall_margin_s)


def design_request(scenario, variables, profile, min_flow_l_per_min, max_load_factor, pump=None, seed=0,
                   min_stall_margin_s=0.0, droop_key=None):
    """A DesignRequest from the page's values (``variables``: key -> (low, high); a stall margin with its droop as
    :func:`~collector_model.workbench.validation_workbench.stall_margin_options` gives them); InputError for a bad one."""
    from collector_model.studies.design import design_variable  # the optimiser (scipy.stats): where it is used

    chosen = tuple((k, float(lo), float(hi)) for k, (lo, hi) in variables.items())
    for key, lo, hi in chosen:
        design_variable(key, lo, hi)
    rows = tuple(zip(profile.travel_speed_m_per_s.tolist(), profile.time_share.tolist(), strict=True))
    request = DesignRequest(scenario_to_toml(scenario), chosen, rows, float(min_flow_l_per_min), float(max_load_factor),
                            pump, int(seed), float(min_stall_margin_s), droop_key)
    request.limits()  # refuses a bad limit now, naming it, not when the search starts
    return request


@dataclass(frozen=True, eq=False)
class DesignBundle:
    """An optimisation and what the page shows of it.

    Attributes
    ----------
    result : DesignResult
    lines : pandas.DataFrame
        Sensitivity lines.
    map : tuple or None
        Sensitivity map over the first two variables (None with one variable).
    """

    result: object
    lines: pd.DataFrame
    map: tuple | None


def run_design(calibration, request, line_points=31, map_points=21):
    """Optimise the request's design and compute its sensitivity; InputError when it cannot be solved."""
    from collector_model.studies.design import DesignProblem, design_variable, optimise_design
    from collector_model.studies.design_sensitivity import sensitivity_lines, sensitivity_map

    if not request.variables:
        raise InputError("choose at least one decision variable", expected="one or more scenario keys with bounds")
    speeds, shares = zip(*request.profile, strict=True) if request.profile else ((), ())
    profile = work_profile(pd.DataFrame({"travel_speed_m_per_s": speeds, "time_share": shares}), "work profile table")
    problem = DesignProblem(load_scenario(request.scenario_toml, "base scenario"),
                            tuple(design_variable(*v) for v in request.variables), profile, calibration,
                            request.limits(), pump=request.pump,
                            droop=None if request.droop_key is None else droop_from_key(request.droop_key))
    result = optimise_design(problem, seed=request.seed)
    smap = sensitivity_map(result, n_points=map_points) if len(problem.variables) >= 2 else None
    return DesignBundle(result, sensitivity_lines(result, line_points), smap)


def saving_delta(result):
    """The best design's change of fuel per hectare against the baseline as text, or None (no delta shown) when the
    baseline breaks the limits and there is nothing to compare with."""
    if not result.baseline.feasible:
        return None
    return f"{-result.saving_l_per_ha:+.3f} L/ha ({-result.saving_pct:+.2f} %)"


def schedule_table(result):
    """Baseline and best schedules one under the other, with a ``design`` column."""
    return pd.concat([result.baseline.schedule.assign(design="baseline"), result.best.schedule.assign(design="best design")],
                     ignore_index=True)


def best_values_table(result):
    """Each decision variable: bounds, baseline value and best value."""
    base = result.problem.base_values()
    return pd.DataFrame([{"variable": v.key, "low": v.low, "high": v.high, "baseline": b, "best": result.values[v.key]}
                         for v, b in zip(result.problem.variables, base, strict=True)])


def map_table(smap):
    """Sensitivity map in long format: one row per grid point."""
    key_a, key_b, va, vb, z = smap
    rows = [{key_a: a, key_b: b, "fuel_l_per_ha": z[j, i]} for j, b in enumerate(vb) for i, a in enumerate(va)]
    return pd.DataFrame(rows)


def default_min_flow(datasets):
    """Minimum working flow the pages propose [L/min]: the lowest pump flow of the field tests in use, or 0 (none)
    when those are the study's in use with another machine (they say nothing of its conveyors)."""
    if "field" in datasets.borrowed_keys():
        return 0.0
    return default_min_flow_l_per_min(datasets.field)


def profile_from_upload(data, name):
    """A WorkProfile from an uploaded CSV (profile, duty-cycle segments or a log summary)."""
    return read_work_profile(data, name)


def add_best_design(scenarios, result):
    """The scenario list with the best design appended (renamed when its name is taken)."""
    best = result.best.scenario
    return add_scenario(scenarios, replace(best, name=unique_name(best.name, [s.name for s in scenarios])))


#: The working conditions the Design page sets on the base scenario (the work profile's pressure and soil load).
WORKING_CONDITIONS = ("pump_pressure_bar", "sprocket_torque_nm")


def working_conditions(scenario, calibration):
    """Working pressure [bar] and sprocket torque [N m] of a scenario, the calibrated ones where it keeps them."""
    return {f: float(shown_value(scenario, f, calibration)) for f in WORKING_CONDITIONS}


def with_working_conditions(scenario, calibration, **values):
    """The scenario with the page's working pressure and torque (left as calibrated where they equal it)."""
    editor = {"name": scenario.name, "hydraulics_enabled": not scenario.driving_only, "pump": scenario.pump,
              **{f: shown_value(scenario, f, calibration) for f in SCENARIO_NUMBERS}, **values}
    return scenario_from_values(editor, calibration)

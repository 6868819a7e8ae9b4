"""Actions and tables behind the dashboard's design-study sections, free of any user-interface library.

Scenarios: editing, files, side-by-side maps, comparison with relief events (the validation studies
are in :mod:`~collector_model.workbench.validation_workbench`, duty cycles in
:mod:`~collector_model.workbench.duty_workbench`). Every function takes plain values or the core's
objects and returns tables, results or raises :class:`~collector_model.errors.InputError`; nothing
here keeps state.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.inputs.scenarios import load_scenario, scenario_key_reference, scenario_to_toml
from collector_model.inputs.spec import DATA_DIR
from collector_model.model.simulation import MACHINE_FIELDS, Scenario, simulate, simulate_at_travel_speed
from collector_model.parameters import parameters
from collector_model.studies import analysis
from collector_model.studies.comparison import compare_scenarios
from collector_model.workbench.analysis_workbench import (
    MapRequest,
)

EXAMPLE_SCENARIOS_DIR = DATA_DIR / "scenarios"

#: Editor widgets of the numeric Scenario fields: field -> (step, format). Labels, units, bounds and help
#: come from the fields' metadata (:class:`~collector_model.model.simulation.Scenario`).
SCENARIO_WIDGETS = {
    "pump_flow_scale": (0.05, "%.3f"), "variable_flow_l_per_min": (0.5, "%.2f"), "pump_pressure_bar": (1.0, "%.2f"),
    "hydraulic_efficiency": (0.005, "%.4f"), "relief_time_fraction": (0.005, "%.3f"), "relief_pressure_bar": (5.0, "%.1f"),
    "sprocket_torque_nm": (10.0, "%.1f"), "sprocket_torque_scale": (0.05, "%.3f"), "max_travel_speed_m_per_s": (0.01, "%.3f"),
    "max_travel_speed_scale": (0.05, "%.3f"), "working_width_m": (0.01, "%.2f"),
    "field_efficiency": (0.01, "%.3f"), "fuel_density_kg_per_l": (0.005, "%.3f"), "co2_kg_per_l": (0.01, "%.3f"),
    "fuel_price_per_l": (0.05, "%.3f"),
}


def widget_bounds(p, step):
    """``(min, max)`` of a number widget for a parameter: an exclusive lower bound is nudged inside by a step's fraction."""
    low, high, inclusive = p.bounds
    return (float(low) if inclusive else float(low) + min(step, 0.01)), float(high)


#: Numeric Scenario fields in the editor: field -> (label with unit, min, max, step, format, help).
SCENARIO_NUMBERS = {
    name: (p.labelled, *widget_bounds(p, step), step, fmt, p.help or None)
    for name, p in parameters(Scenario).items() if name in SCENARIO_WIDGETS
    for step, fmt in [SCENARIO_WIDGETS[name]]
}
#: Scenario fields that default to the calibration (None in a Scenario): field -> Calibration attribute.
CALIBRATED_FIELDS = {"pump_pressure_bar": "pump_pressure_bar", "hydraulic_efficiency": "hydraulic_efficiency",
                     "sprocket_torque_nm": "sprocket_torque_nm", "max_travel_speed_m_per_s": "max_travel_speed_m_per_s"}
PUMPS = {"fixed": "fixed displacement (flow follows engine speed)", "variable": "variable (flow held constant)"}


# ---------------------------------------------------------------------------------------------
# Scenarios: values shown in the editor, building, the list, files
# ---------------------------------------------------------------------------------------------


def baseline_value(name, calibration):
    """What a scenario field is on the baseline machine: the calibrated value, the machine's or the Scenario default."""
    if name in CALIBRATED_FIELDS:
        return float(getattr(calibration, CALIBRATED_FIELDS[name]))
    return getattr(Scenario().for_machine(calibration), name)


def shown_value(scenario, name, calibration):
    """Value of a scenario field as the editor shows it (the calibrated or the machine's value where the scenario
    keeps it; a variable pump's flow given as a share of the fixed pump's in litres per minute)."""
    value = getattr(scenario.for_machine(calibration) if name in MACHINE_FIELDS else scenario, name)
    return baseline_value(name, calibration) if value is None else value


def check_scenario(scenario, calibration):
    """Raise InputError when the scenario cannot be simulated with the calibration (e.g. relief below working)."""
    simulate(float(calibration.reference_engine_speed_rpm), 0.5, calibration, scenario)
    return scenario


def scenario_from_values(values, calibration, rel_tol=1e-6):
    """A Scenario from editor values (``name``, ``hydraulics_enabled``, ``pump`` and the numeric fields).

    A calibrated (or machine) field left at the calibrated (machine's) value stays None, so it follows a
    recalibration (or another machine). Raises InputError naming the field for an impossible value.
    """
    name = str(values.get("name", "")).strip()
    if not name:
        raise InputError("a scenario needs a name", column="name", expected="a non-empty name")
    kwargs = {}
    for field in SCENARIO_NUMBERS:
        if field not in values:
            continue
        v = float(values[field])
        follows = field in CALIBRATED_FIELDS or field in MACHINE_FIELDS
        if follows and math.isclose(v, baseline_value(field, calibration), rel_tol=rel_tol):
            kwargs[field] = None
        else:
            kwargs[field] = v
    sc = Scenario(name=name, driving_only=not bool(values.get("hydraulics_enabled", True)),
                  pump=values.get("pump", "fixed"), **kwargs)
    return check_scenario(sc, calibration)


def scenario_key_table():
    """Every key a scenario file may hold, with its unit, accepted values and meaning."""
    return pd.DataFrame(scenario_key_reference())


def scenario_names(scenarios):
    return [s.name for s in scenarios]


def scenario_by_name(scenarios, name):
    """The scenario of that name in ``scenarios``, else the example scenario of that name, else the first."""
    return next((s for s in (*scenarios, *example_scenarios()) if s.name == name), scenarios[0])


def pair_names(scenarios):
    """Names offered for a map-against-map pair: ``scenarios``, then the examples not among them (so that the default
    pair compares two different machines even before the user adds one)."""
    names = scenario_names(scenarios)
    return names + [s.name for s in example_scenarios() if s.name not in names]


def unique_name(name, names):
    """``name``, or ``name (2)``, ``name (3)``... when taken."""
    if name not in names:
        return name
    i = 2
    while f"{name} ({i})" in names:
        i += 1
    return f"{name} ({i})"


def with_unique_name(scenario, scenarios):
    """``scenario`` renamed with a number when its name is taken in ``scenarios``."""
    name = unique_name(scenario.name, scenario_names(scenarios))
    return scenario if name == scenario.name else replace(scenario, name=name)


def add_scenario(scenarios, scenario):
    """The list with ``scenario`` appended; raises InputError when its name is taken."""
    if scenario.name in scenario_names(scenarios):
        raise InputError(f"a scenario named '{scenario.name}' exists already", column="name", expected="a new name")
    return (*scenarios, scenario)


def update_scenario(scenarios, index, scenario):
    """The list with entry ``index`` replaced; raises InputError when the new name is another entry's."""
    others = [s.name for i, s in enumerate(scenarios) if i != index]
    if scenario.name in others:
        raise InputError(f"a scenario named '{scenario.name}' exists already", column="name", expected="a new name")
    return tuple(scenario if i == index else s for i, s in enumerate(scenarios))


def remove_scenario(scenarios, index):
    """The list without entry ``index``; one scenario always remains (raises InputError)."""
    if len(scenarios) <= 1:
        raise InputError("the last scenario cannot be removed", expected="at least one scenario")
    return tuple(s for i, s in enumerate(scenarios) if i != index)


def scenario_from_upload(data, file_name, scenarios, calibration):
    """Read an uploaded scenario TOML (bytes); returns ``(scenario, renamed)`` with a name unique in the list.

    Raises InputError (naming the file and key) for bad TOML, unknown keys or impossible values.
    """
    sc = load_scenario(bytes(data), name=file_name or "scenario.toml")
    try:
        check_scenario(sc, calibration)
    except InputError as exc:
        raise InputError(exc.message, file=file_name, column=exc.column, expected=exc.expected) from None
    unique = with_unique_name(sc, scenarios)
    return unique, unique.name != sc.name


def example_scenarios():
    """The example scenario files shipped in ``data/scenarios`` (baseline first)."""
    paths = sorted(EXAMPLE_SCENARIOS_DIR.glob("*.toml"), key=lambda p: (p.stem != "baseline", p.stem))
    return _loaded_scenarios(tuple((p, p.stat().st_mtime_ns) for p in paths))


@functools.lru_cache(maxsize=4)
def _loaded_scenarios(stamped_paths):
    # read once per version of the files (a page asks for them several times per run); scenarios are frozen
    return tuple(load_scenario(p) for p, _ in stamped_paths)


def scenario_file_name(scenario):
    """A portable TOML file name for a scenario."""
    from collector_model.export import safe_filename

    return safe_filename(f"scenario_{scenario.name}") + ".toml"


def scenario_table(scenarios, calibration):
    """One row per scenario, one column per field (units in the names); calibrated values where kept."""
    rows = []
    for sc in scenarios:
        row = {"scenario": sc.name, "hydraulics_on": not sc.driving_only, "pump": sc.pump}
        row.update({f: shown_value(sc, f, calibration) for f in SCENARIO_NUMBERS})
        row["as_calibrated"] = ", ".join(f for f in CALIBRATED_FIELDS if getattr(sc, f) is None)
        row["as_machine"] = ", ".join(f for f in MACHINE_FIELDS if getattr(sc, f) is None)
        rows.append(row)
    return pd.DataFrame(rows)


def scenario_key(scenario):
    """Plain text standing for a scenario (its TOML) for cache keys; :func:`scenario_from_key` reads it back."""
    return scenario_to_toml(scenario)


def scenario_from_key(text):
    return load_scenario(text if "\n" in text else text + "\n", name="scenario")


# ---------------------------------------------------------------------------------------------
# Scenario maps, relief events, comparison
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ScenarioMaps:
    """Two scenarios simulated on the same grid, with their fuel-optimal curves.

    Attributes
    ----------
    request : MapRequest
    scenarios : (Scenario, Scenario)
        A and B.
    results : (SimulationResult, SimulationResult)
        Grids of shape ``(resolution, resolution)``.
    optimal : (pandas.DataFrame, pandas.DataFrame)
        :func:`~collector_model.studies.analysis.fuel_optimal_operation` of each, with the load reserve,
        relief-event power and stall risk at the optimum (:func:`optimum_relief`).
    """

    request: MapRequest
    scenarios: tuple
    results: tuple
    optimal: tuple

    def difference(self, attribute, scale=1.0):
        """B - A of a SimulationResult attribute, NaN where either point is infeasible."""
        a, b = self.results
        both = np.asarray(a.feasible) & np.asarray(b.feasible)
        with np.errstate(invalid="ignore"):
            diff = (np.asarray(getattr(b, attribute), dtype=float) - np.asarray(getattr(a, attribute), dtype=float)) * scale
        return np.where(both, diff, np.nan)


def optimum_relief(optimal, calibration, scenario):
    """Add ``load_reserve_kw``, ``relief_engine_power_kw`` and ``stall_risk`` at each optimum (NaN / False where none)."""
    out = optimal.copy()
    ok = out["feasible"].to_numpy(bool)
    n = np.where(ok, out["engine_speed_rpm"].to_numpy(float), float(calibration.reference_engine_speed_rpm))
    sim = simulate_at_travel_speed(n, out["travel_speed_m_per_s"].to_numpy(float), calibration, scenario)
    out["load_reserve_kw"] = np.where(ok, sim.load_reserve_kw, np.nan)
    out["relief_engine_power_kw"] = np.where(ok, sim.relief_engine_power_kw, np.nan)
    out["stall_risk"] = ok & np.asarray(sim.stall_risk)
    return out


def _simulate_grid(n, second, axis, calibration, scenario):
    if axis == "displacement":
        return analysis.simulate_map(n, second / 100.0, calibration, scenario)
    return analysis.simulate_travel_speed_map(n, second, calibration, scenario)


def compute_scenario_maps(calibration, scenario_a, scenario_b, request):
    """Simulate scenarios A and B over the grid of ``request`` (its pressure and torque are not used)."""
    request = request.resolved(calibration)
    n = np.linspace(*request.engine_speed_range_rpm, int(request.resolution))
    second = np.linspace(*request.second_range, int(request.resolution))
    results, optimal = [], []
    scenarios = tuple(sc.for_machine(calibration) for sc in (scenario_a, scenario_b))  # relief shown as simulated
    for sc in scenarios:
        res = _simulate_grid(n, second, request.axis, calibration, sc)
        opt = analysis.map_optimal_curve(res, calibration, sc, request.optimal_speed_range_rpm)
        results.append(res)
        optimal.append(optimum_relief(opt, calibration, sc))
    return ScenarioMaps(request, scenarios, tuple(results), tuple(optimal))


def relief_summary(maps):
    """Per scenario: share of feasible map points where a relief event would stall the engine, reserve at the optimum."""
    rows = []
    for sc, res, opt in zip(maps.scenarios, maps.results, maps.optimal, strict=True):
        feasible = np.asarray(res.feasible)
        risk = feasible & np.asarray(res.stall_risk)
        ok = opt[opt["feasible"]]
        rows.append({
            "scenario": sc.name,
            "relief_pressure_bar": sc.relief_pressure_bar,
            "feasible_points_with_stall_risk_pct": 100.0 * risk.sum() / feasible.sum() if feasible.any() else np.nan,
            "min_load_reserve_on_optimum_kw": float(ok["load_reserve_kw"].min()) if len(ok) else np.nan,
            "optimum_travel_speeds_with_stall_risk": int(ok["stall_risk"].sum()),
            "lowest_travel_speed_with_stall_risk_m_per_s": (float(ok.loc[ok["stall_risk"], "travel_speed_m_per_s"].min())
                                                            if ok["stall_risk"].any() else np.nan),
        })
    return pd.DataFrame(rows)


def scenario_map_table(maps):
    """Both scenarios' grids as one long table (one row per grid point and scenario)."""
    return pd.concat([res.to_frame().assign(scenario=sc.name) for sc, res in zip(maps.scenarios, maps.results, strict=True)],
                     ignore_index=True)


def scenario_optimal_table(maps):
    return pd.concat([opt.assign(scenario=sc.name) for sc, opt in zip(maps.scenarios, maps.optimal, strict=True)],
                     ignore_index=True)


def travel_speeds(start, stop, step):
    """Travel speeds ``start:stop:step`` [m/s], stop included when it falls on a step."""
    return analysis.parse_range(f"{float(start)}:{float(stop)}:{float(step)}", "travel speeds")


def comparison_table(calibration, scenarios, travel_speed_m_per_s, engine_speed_range_rpm=None,
                     engine_speed_step_rpm=1.0, engine_speed_rpm=None):
    """:func:`~collector_model.studies.comparison.compare_scenarios` with displacement in %, and relief events at each optimum.

    Returns one row per travel speed and scenario (the first scenario is the reference of the savings);
    with ``engine_speed_rpm`` [rpm] every scenario is taken at that engine speed instead of its optimum.
    """
    if not scenarios:
        raise InputError("no scenario to compare", expected="one or more scenarios")
    names = scenario_names(scenarios)
    if len(set(names)) != len(names):
        raise InputError("scenario names must differ to be compared", column="name", expected="distinct names")
    travel = np.asarray(travel_speed_m_per_s, dtype=float)
    table = compare_scenarios(scenarios, travel, calibration, engine_speed_range_rpm and tuple(engine_speed_range_rpm),
                              engine_speed_step_rpm, engine_speed_rpm=engine_speed_rpm)
    parts = []
    for sc in scenarios:
        rows = table[table["scenario"] == sc.name]
        parts.append(optimum_relief(rows, calibration, sc)[["load_reserve_kw", "relief_engine_power_kw", "stall_risk"]])
    relief = pd.concat(parts).loc[table.index]
    table = pd.concat([table, relief], axis=1)
    table.insert(3, "displacement_pct", 100.0 * table.pop("displacement_ratio"))
    return table

"""Actions and tables behind the dashboard's design-study sections, free of any user-interface library.

Scenarios (editing, files, side-by-side maps, comparison with relief events), the ASABE D497.7
baseline, cross-validation by field, Monte Carlo uncertainty, the governor's lever setting and duty
cycles. Every function takes plain values or the core's objects and returns tables, results or raises
:class:`~collector_model.errors.InputError`; nothing here keeps state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.dashboard.workbench import (
    MapBundle,
    MapRequest,
    regression_or_none,
    slope_coefficient_unit,
)
from collector_model.errors import InputError
from collector_model.identify.calibration import calibrate
from collector_model.identify.crossval import cross_validate_by_field
from collector_model.identify.uncertainty import fuel_map_band, monte_carlo_calibration
from collector_model.identify.validation import QUANTITIES, validate
from collector_model.inputs.scenarios import load_scenario, scenario_key_reference, scenario_to_toml
from collector_model.inputs.spec import DATA_DIR
from collector_model.model import governor
from collector_model.model.simulation import MACHINE_FIELDS, Scenario, simulate, simulate_at_travel_speed
from collector_model.parameters import parameters
from collector_model.studies import analysis, ranges
from collector_model.studies.comparison import asabe_baseline, compare_scenarios
from collector_model.studies.duty_cycle import SEGMENT_COLUMNS, evaluate_segments

EXAMPLE_SCENARIOS_DIR = DATA_DIR / "scenarios"

#: Editor widgets of the numeric Scenario fields: field -> (step, format). Labels, units, bounds and help
#: come from the fields' metadata (:class:`~collector_model.model.simulation.Scenario`).
SCENARIO_WIDGETS = {
    "pump_flow_scale": (0.05, "%.3f"), "variable_flow_l_per_min": (0.5, "%.2f"), "pump_pressure_bar": (1.0, "%.2f"),
    "hydraulic_efficiency": (0.005, "%.4f"), "relief_time_fraction": (0.005, "%.3f"), "relief_pressure_bar": (5.0, "%.1f"),
    "sprocket_torque_nm": (10.0, "%.1f"), "max_travel_speed_m_per_s": (0.01, "%.3f"), "working_width_m": (0.01, "%.2f"),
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
    """Value of a scenario field as the editor shows it (the calibrated value where the scenario keeps it)."""
    value = getattr(scenario, name)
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
    return tuple(load_scenario(p) for p in paths)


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
                     engine_speed_step_rpm=1.0):
    """:func:`~collector_model.studies.comparison.compare_scenarios` with displacement in %, and relief events at each optimum.

    Returns one row per travel speed and scenario (the first scenario is the reference of the savings).
    """
    if not scenarios:
        raise InputError("no scenario to compare", expected="one or more scenarios")
    names = scenario_names(scenarios)
    if len(set(names)) != len(names):
        raise InputError("scenario names must differ to be compared", column="name", expected="distinct names")
    travel = np.asarray(travel_speed_m_per_s, dtype=float)
    table = compare_scenarios(scenarios, travel, calibration, engine_speed_range_rpm and tuple(engine_speed_range_rpm),
                              engine_speed_step_rpm)
    parts = []
    for sc in scenarios:
        rows = table[table["scenario"] == sc.name]
        parts.append(optimum_relief(rows, calibration, sc)[["load_reserve_kw", "relief_engine_power_kw", "stall_risk"]])
    relief = pd.concat(parts).loc[table.index]
    table = pd.concat([table, relief], axis=1)
    table.insert(3, "displacement_pct", 100.0 * table.pop("displacement_ratio"))
    return table


# ---------------------------------------------------------------------------------------------
# Validation studies: ASABE baseline, cross-validation, Monte Carlo
# ---------------------------------------------------------------------------------------------

QUANTITY_UNITS = {"hydraulic_power": "kW", "driving_power": "kW", "engine_power": "kW", "fuel_rate": "kg/h"}
PARAMETER_UNITS = {
    "no_load_intercept_kg_per_h": "kg/h", "no_load_slope_kg_per_h_per_krpm": "kg/h per 1000 rpm",
    "pump_volumetric_efficiency": "-", "hydraulic_efficiency": "-", "hst_correction_factor": "-",
    "pump_pressure_bar": "bar", "sprocket_torque_nm": "N m",
}
METRIC_COLUMNS = ["n", "r2", "r2_cod", "mape_pct", "rmse", "bias"]


def asabe_study(calibration, field_tests, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l=D.FUEL_DENSITY_KG_PER_L):
    """Fuel by ASABE D497.7 and by the calibrated Willans line against measured, per condition and as metrics.

    Returns ``(conditions, metrics)``; ``metrics`` has one row per fuel model (RMSE and bias in kg/h).
    """
    for label, v in (("rated power", rated_power_kw), ("rated speed", rated_speed_rpm),
                     ("fuel density", fuel_density_kg_per_l)):
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise InputError(f"ASABE baseline: {label} = {v!r}", expected="a positive number")
    table, metrics = asabe_baseline(calibration, field_tests, float(rated_power_kw), float(rated_speed_rpm),
                                    float(fuel_density_kg_per_l))
    measured = table["measured_fuel_rate_kg_per_h"]
    with np.errstate(divide="ignore", invalid="ignore"):
        table["calibrated_error_pct"] = 100 * (table["calibrated_fuel_rate_kg_per_h"] - measured) / measured
        table["asabe_error_pct"] = 100 * (table["asabe_fuel_rate_kg_per_h"] - measured) / measured
    labels = {"calibrated": "calibrated Willans line", "asabe": "ASABE D497.7 general model"}
    rows = [{"fuel_model": labels[k], **{c: m[c] for c in METRIC_COLUMNS}} for k, m in metrics.items()]
    frame = pd.DataFrame(rows).rename(columns={"rmse": "rmse_kg_per_h", "bias": "bias_kg_per_h"})
    return table, frame


def cross_validation_study(datasets, willans_source="auto", hydraulic_engine_power="given"):
    """Leave-one-field-out cross-validation with the workbench's calibration options.

    Returns ``(per_field, pooled, pairs)``: per held-out field and quantity, pooled per quantity
    (both with a ``unit`` column for RMSE and bias; the pooled held-out metrics beside the in-sample
    ``in_sample_r2`` and ``in_sample_mape_pct`` of the calibration on every field), and the held-out
    measured/predicted pairs.
    """
    try:
        per_field, pooled, pairs = cross_validate_by_field(datasets, willans_source=willans_source,
                                                           hydraulic_engine_power=hydraulic_engine_power)
        in_sample = validate(calibrate(datasets, willans_source=willans_source,
                                       hydraulic_engine_power=hydraulic_engine_power).calibration,
                             datasets.field).metrics
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise InputError(f"a held-out calibration failed ({type(exc).__name__}: {exc})",
                         expected="every field but one to identify a calibration") from exc
    units = {QUANTITIES[k][1]: u for k, u in QUANTITY_UNITS.items()}
    per_field = per_field.copy()
    per_field.insert(2, "unit", per_field["quantity"].map(units))
    pooled_rows = [{"quantity": QUANTITIES[k][1], "unit": QUANTITY_UNITS[k], **{c: m[c] for c in METRIC_COLUMNS},
                    "in_sample_r2": in_sample[k]["r2"], "in_sample_mape_pct": in_sample[k]["mape_pct"]}
                   for k, m in pooled.items()]
    return per_field, pd.DataFrame(pooled_rows), pairs


@dataclass(frozen=True)
class MonteCarloRequest:
    """Draws and seed of a Monte Carlo run."""

    n_draws: int = 500
    seed: int = 0

    def __post_init__(self):
        if isinstance(self.n_draws, bool) or not isinstance(self.n_draws, int) or not 2 <= self.n_draws <= 100_000:
            raise InputError(f"Monte Carlo draws = {self.n_draws!r}", expected="an integer from 2 to 100 000")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"Monte Carlo seed = {self.seed!r}", expected="a non-negative integer")


def monte_carlo_study(datasets, calibration, request, hydraulic_engine_power="given", progress=None):
    """:func:`~collector_model.identify.uncertainty.monte_carlo_calibration` for a :class:`MonteCarloRequest`."""
    try:
        return monte_carlo_calibration(datasets, calibration, request.n_draws, request.seed, progress=progress,
                                       hydraulic_engine_power=hydraulic_engine_power)
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise InputError(f"the Monte Carlo draws cannot be identified on these tables ({type(exc).__name__}: {exc})",
                         expected="tables a calibration can be identified from") from exc


def monte_carlo_parameter_table(mc):
    """5-50-95 % band of every identified parameter, its unit and the band width in % of the deterministic value."""
    bands = mc.parameter_bands()
    bands.insert(1, "unit", [PARAMETER_UNITS.get(p) or slope_coefficient_unit(int(p.removeprefix("willans_b")))
                             for p in bands["parameter"]])
    with np.errstate(divide="ignore", invalid="ignore"):
        bands["band_width_pct_of_deterministic"] = 100 * (bands["p95"] - bands["p5"]) / bands["deterministic"].abs()
    return bands


def monte_carlo_metric_table(mc, field_tests):
    """5-50-95 % bands of R2, MAPE [%] and RMSE per quantity, with the deterministic values and the RMSE unit."""
    bands = mc.metric_bands()
    det = validate(mc.calibration, field_tests).metrics
    by_label = {QUANTITIES[k][1]: k for k in QUANTITIES}
    keys = bands["quantity"].map(by_label)
    bands.insert(1, "unit", keys.map(QUANTITY_UNITS))
    for metric in ("r2", "mape_pct", "rmse"):
        bands.insert(list(bands.columns).index(f"{metric}_p5"), metric, [det[k][metric] for k in keys])
    return bands


def monte_carlo_parameter_draws(mc):
    """Every draw's parameters (one row per draw)."""
    return mc.parameters.rename_axis("draw").reset_index()


# ---------------------------------------------------------------------------------------------
# Governor lever setting, fuel band on maps
# ---------------------------------------------------------------------------------------------


def fit_droop(report):
    """Governor droop fitted to the hydraulic tests of a calibration report (their engine power in use)."""
    return governor.fit_droop_to_tests(report.hydraulic_tests)


def droop_key(droop):
    """The droop's parameters as a plain tuple (cache key); :func:`droop_from_key` rebuilds it."""
    return (droop.k0_rpm_per_kw, droop.k1_rpm_per_kw_per_krpm, tuple(droop.set_speed_range_rpm), droop.rms_rpm, droop.n)


def droop_from_key(key):
    k0, k1, rng, rms, n = key
    return governor.GovernorDroop(float(k0), float(k1), (float(rng[0]), float(rng[1])), float(rms), int(n))


def droop_table(droop):
    """The fitted droop, one row per number, with units."""
    lo, hi = droop.set_speed_range_rpm
    return pd.DataFrame([
        {"quantity": "k0 (droop at 0 rpm setting)", "value": droop.k0_rpm_per_kw, "unit": "rpm/kW"},
        {"quantity": "k1 (change per 1000 rpm of setting)", "value": droop.k1_rpm_per_kw_per_krpm, "unit": "rpm/kW per 1000 rpm"},
        {"quantity": f"droop at the lowest fitted setting ({lo:.0f} rpm)", "value": float(governor.droop_slope(lo, droop)),
         "unit": "rpm/kW"},
        {"quantity": f"droop at the highest fitted setting ({hi:.0f} rpm)", "value": float(governor.droop_slope(hi, droop)),
         "unit": "rpm/kW"},
        {"quantity": "residual rms of the actual speed", "value": droop.rms_rpm, "unit": "rpm"},
        {"quantity": "samples", "value": float(droop.n), "unit": "-"},
    ])


@dataclass(frozen=True)
class SetSpeedMapBundle(MapBundle):
    """A :class:`~collector_model.dashboard.workbench.MapBundle` over lever settings: rows are set engine speeds.

    The results hold the actual (drooped) engine speeds; ``optimal_*`` gain ``set_engine_speed_rpm``.
    """

    set_engine_speed_rpm: np.ndarray = None
    droop: object = None


def compute_set_speed_maps(calibration, request, droop):
    """Both maps of a :class:`MapRequest` with its engine speeds read as lever settings (governor droop)."""
    request = request.resolved(calibration)
    s = np.linspace(*request.engine_speed_range_rpm, int(request.resolution))
    second = np.linspace(*request.second_range, int(request.resolution))
    base = Scenario(pump_pressure_bar=request.pump_pressure_bar, sprocket_torque_nm=request.sprocket_torque_nm)
    drive = replace(base, name="driving only", driving_only=True)
    if request.axis == "displacement":
        sim = lambda sc: governor.simulate_at_set_speed(s[:, None], second[None, :] / 100.0, calibration, droop, sc)  # noqa: E731
    else:
        sim = lambda sc: governor.simulate_at_set_speed_and_travel_speed(s[:, None], second[None, :], calibration,  # noqa: E731
                                                                         droop, sc)
    full, driving = sim(base), sim(drive)
    travel = analysis.map_travel_speeds(full)
    opt = lambda sc: analysis.fuel_optimal_set_speed(travel, calibration, droop, sc, request.optimal_speed_range_rpm)  # noqa: E731
    reg = regression_or_none
    return SetSpeedMapBundle(request, full, driving, opt(base), opt(drive), reg(full), reg(driving), s, droop)


def set_speed_map_table(bundle):
    """Both set-speed maps as one long table with the lever setting of each point."""
    s = np.repeat(np.asarray(bundle.set_engine_speed_rpm, dtype=float), int(bundle.request.resolution))
    parts = []
    for system, res in (("full system", bundle.full), ("driving only", bundle.driving_only)):
        frame = res.to_frame().assign(system=system)
        frame.insert(0, "set_engine_speed_rpm", s)
        parts.append(frame)
    return pd.concat(parts, ignore_index=True)


def band_scenario(calibration, pump_pressure_bar=None, sprocket_torque_nm=None, rel_tol=1e-9):
    """Scenario of a map's operating conditions, keeping the drawn pressure and torque where they are the calibrated ones."""
    keep = lambda v, c: None if v is None or math.isclose(float(v), float(c), rel_tol=rel_tol) else float(v)  # noqa: E731
    return Scenario(pump_pressure_bar=keep(pump_pressure_bar, calibration.pump_pressure_bar),
                    sprocket_torque_nm=keep(sprocket_torque_nm, calibration.sprocket_torque_nm))


#: Largest draws x grid points of a fuel-map band (about 8 bytes each are held at once).
MAX_BAND_VALUES = 25_000_000


def fuel_band(mc, result, scenario=None, progress=None):
    """5-50-95 % fuel rate over the Monte Carlo draws at every point of a simulated map [kg/h].

    Returns a dict with ``p5``, ``p50``, ``p95``, ``width`` (p95 - p5) and ``relative_width_pct``
    (width in % of p50), NaN where the map's point is infeasible.
    """
    points = int(np.asarray(result.engine_speed_rpm).size)
    if mc.n_draws * points > MAX_BAND_VALUES:
        raise InputError(f"{mc.n_draws} draws x {points} grid points is too large for a fuel band",
                         expected=f"draws x points up to {MAX_BAND_VALUES:,}: fewer draws or a coarser map")
    bands = fuel_map_band(mc, result.engine_speed_rpm, result.displacement_ratio, scenario, progress=progress)
    ok = np.asarray(result.feasible)
    out = {f"p{int(k)}": np.where(ok, v, np.nan) for k, v in bands.items()}
    out["width"] = out["p95"] - out["p5"]
    with np.errstate(divide="ignore", invalid="ignore"):
        out["relative_width_pct"] = 100 * out["width"] / out["p50"]
    return out


def fuel_band_table(result, band, set_engine_speed_rpm=None):
    """The band at every grid point as a long table."""
    frame = pd.DataFrame({"engine_speed_rpm": np.ravel(result.engine_speed_rpm),
                          "displacement_pct": 100 * np.ravel(result.displacement_ratio),
                          "travel_speed_m_per_s": np.ravel(result.travel_speed_m_per_s),
                          "fuel_rate_kg_per_h": np.ravel(result.fuel_rate_kg_per_h),
                          "fuel_rate_p5_kg_per_h": np.ravel(band["p5"]), "fuel_rate_p50_kg_per_h": np.ravel(band["p50"]),
                          "fuel_rate_p95_kg_per_h": np.ravel(band["p95"]), "band_width_kg_per_h": np.ravel(band["width"]),
                          "band_width_pct_of_median": np.ravel(band["relative_width_pct"]),
                          "feasible": np.ravel(result.feasible)})
    if set_engine_speed_rpm is not None:
        shape = np.shape(result.engine_speed_rpm)
        frame.insert(0, "set_engine_speed_rpm", np.ravel(np.broadcast_to(np.asarray(set_engine_speed_rpm)[:, None], shape)))
    return frame


def band_summary(band):
    """Median, 95th percentile and largest band width over the feasible points [kg/h and %]."""
    w, r = band["width"], band["relative_width_pct"]
    w, r = w[np.isfinite(w)], r[np.isfinite(r)]
    if not w.size:
        return pd.DataFrame(columns=["quantity", "median", "p95", "max", "unit"])
    return pd.DataFrame([
        {"quantity": "5-95 % band width", "median": float(np.median(w)), "p95": float(np.percentile(w, 95)),
         "max": float(w.max()), "unit": "kg/h"},
        {"quantity": "5-95 % band width, relative to the median", "median": float(np.median(r)),
         "p95": float(np.percentile(r, 95)), "max": float(r.max()), "unit": "%"},
    ])


# ---------------------------------------------------------------------------------------------
# Duty cycles
# ---------------------------------------------------------------------------------------------

SEGMENT_EDITOR_COLUMNS = (*SEGMENT_COLUMNS, "pump_pressure_bar")


def default_segments(calibration, scenario=None):
    """A small example pass: collecting, a heavy patch, a headland turn, transport to the trailer.

    Engine speeds are placed in the default optimum search range, travel speeds as shares of the
    travel speed at full displacement and reference speed, and the heavy patch a third of the way
    from the working pressure to the relief setting, so the example suits the machine calibrated.
    """
    (lo, hi), _reason = ranges.search_range(calibration)
    v_max = calibration.max_travel_speed_m_per_s
    p = calibration.pump_pressure_bar
    heavy = p + ((scenario or Scenario()).for_machine(calibration).relief_pressure_bar - p) / 3
    return pd.DataFrame({
        "segment": ["collecting", "heavy patch", "headland turn", "collecting", "to the trailer"],
        "engine_speed_rpm": [round(lo + (hi - lo) * share, -1) for share in (2 / 3, 2 / 3, 1 / 3, 2 / 3, 1.0)],
        "travel_speed_m_per_s": [round(v_max * share, 2) for share in (1 / 3, 2 / 9, 1 / 9, 1 / 3, 2 / 3)],
        "duration_s": [300.0, 60.0, 30.0, 300.0, 120.0],
        "pump_pressure_bar": [round(p), round(heavy), None, round(p), None],
    })


def segments_from_editor(frame):
    """The editor's rows as numbers; fully blank rows dropped; returns ``(segments, row numbers in the editor)``."""
    seg = frame.copy()
    numeric = [c for c in SEGMENT_EDITOR_COLUMNS if c in seg]
    for c in numeric:
        seg[c] = pd.to_numeric(seg[c], errors="coerce")
    blank = seg[numeric].isna().all(axis=1).to_numpy() if numeric else np.ones(len(seg), bool)
    rows = np.flatnonzero(~blank) + 1
    return seg[~blank].reset_index(drop=True), rows


def evaluate_segment_table(frame, calibration, scenario=None):
    """Evaluate an edited segment table (:func:`~collector_model.studies.duty_cycle.evaluate_segments`).

    Blank ``pump_pressure_bar`` cells take the scenario's working pressure (the calibrated one
    when it keeps it). Errors name the row as numbered in the editor.
    """
    sc = scenario or Scenario()
    seg, rows = segments_from_editor(frame)
    if seg.empty:
        raise InputError("the duty cycle has no segments", expected="one or more rows")
    pressure = None
    if "pump_pressure_bar" in seg:
        default = calibration.pump_pressure_bar if sc.pump_pressure_bar is None else sc.pump_pressure_bar
        seg["pump_pressure_bar"] = seg["pump_pressure_bar"].fillna(float(default))
        pressure = seg["pump_pressure_bar"].to_numpy(float)
        sc = replace(sc, pump_pressure_bar=None)  # the per-segment pressures apply
    try:
        result = evaluate_segments(seg, calibration, sc)
    except InputError as exc:
        row = exc.row
        if row is not None:
            idx = [row] if isinstance(row, int) else list(row)
            row = [int(rows[i - 1]) for i in idx if 0 < i <= len(rows)] or None
        raise InputError(exc.message, file="duty cycle", column=exc.column, row=row, expected=exc.expected) from None
    samples = result.samples
    if "segment" in seg:
        samples.insert(0, "segment", seg["segment"].astype(str).to_numpy())
    samples.insert(1, "start_s", np.r_[0.0, np.cumsum(result.samples["duration_s"].to_numpy(float))[:-1]])
    if pressure is not None:
        samples["pump_pressure_bar"] = pressure
    return result


def duty_cycle_summary(result, calibration, scenario=None):
    """Totals of a duty cycle, one row each, with units (working width: the scenario's or the machine's)."""
    sc = (scenario or Scenario()).for_machine(calibration)
    fuel_l = result.simulated_fuel_kg / sc.fuel_density_kg_per_l
    area_ha = result.distance_m * sc.working_width_m / 10_000
    rows = [
        ("duration", result.duration_s, "s"),
        ("distance", result.distance_m, "m"),
        ("area covered (distance x working width)", area_ha, "ha"),
        ("fuel", result.simulated_fuel_kg, "kg"),
        ("fuel", fuel_l, "L"),
        ("mean fuel rate", 3600 * result.simulated_fuel_kg / result.duration_s, "kg/h"),
        ("fuel per area covered", fuel_l / area_ha if area_ha > 0 else np.nan, "L/ha"),
        ("CO2", fuel_l * sc.co2_kg_per_l, "kg"),
        ("time at infeasible points", result.infeasible_time_s, "s"),
        ("time at infeasible points", 100 * result.infeasible_time_s / result.duration_s, "%"),
    ]
    return pd.DataFrame([{"quantity": q, "value": float(v), "unit": u} for q, v, u in rows])


__all__ = [
    "CALIBRATED_FIELDS", "MACHINE_FIELDS", "MonteCarloRequest", "SCENARIO_NUMBERS", "SCENARIO_WIDGETS", "ScenarioMaps",
    "SetSpeedMapBundle", "add_scenario", "asabe_study", "band_scenario", "comparison_table", "compute_scenario_maps",
    "compute_set_speed_maps", "cross_validation_study", "default_segments", "droop_table", "duty_cycle_summary",
    "evaluate_segment_table", "example_scenarios", "fit_droop", "fuel_band", "monte_carlo_study", "relief_summary",
    "remove_scenario", "scenario_from_upload", "scenario_from_values", "scenario_key_table", "scenario_table",
    "update_scenario",
]

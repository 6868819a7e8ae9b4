"""Analyses on the calibrated model: maps, fuel-optimal operation, regression, scenario comparison, duty cycles."""

import importlib

from collector_model.studies.analysis import (
    MAP_AXES,
    MAP_PREDICTORS,
    MAP_RESPONSES,
    RegressionSummary,
    check_engine_speed_range,
    fuel_optimal_operation,
    fuel_optimal_set_speed,
    map_optimal_curve,
    map_regression_summary,
    map_travel_speeds,
    optimum_table,
    parse_range,
    simulate_map,
    simulate_travel_speed_map,
)
from collector_model.studies.comparison import (
    asabe_baseline,
    asabe_fuel_map,
    compare_scenarios,
)
from collector_model.studies.duty_cycle import (
    SEGMENT_COLUMNS,
    DutyCycleResult,
    block_means,
    evaluate_duty_cycle,
    evaluate_log_duty_cycle,
    evaluate_segments,
)
from collector_model.studies.hst_tail import (
    identify_default_tail,
    optima_across_tails,
    optimum_band,
    plausible_tails,
)
from collector_model.studies.limits import (
    CONSTRAINTS,
    DEFAULT_MAX_LOAD_FACTOR,
    OperatingLimits,
    allowed_points,
    limit_violations,
    peak_load_factor,
)
from collector_model.studies.ranges import (
    engine_speed_span,
    map_range,
    search_range,
    travel_speed_at,
    travel_speed_range,
)
from collector_model.studies.reproduction import Claim, ReproductionReport, reproduce
from collector_model.studies.transients import (
    EventResponse,
    StallMap,
    event_response,
    longest_jam_survived,
    stall_map,
    stall_margin,
)

#: Names of the design optimiser, imported when first used: a command that optimises no design does not load it.
_DESIGN = frozenset({
    "BINDING_TOLERANCE", "NOT_VARIABLES", "PENALTY_L_PER_HA", "DesignEvaluation", "DesignProblem", "DesignResult",
    "DesignVariable", "design_variable", "optimise_design", "parse_vary", "scenario_value",
})
_SENSITIVITY = frozenset({"sensitivity_lines", "sensitivity_map"})


def __getattr__(name):
    if name in _DESIGN:
        return getattr(importlib.import_module("collector_model.studies.design"), name)
    if name in _SENSITIVITY:
        return getattr(importlib.import_module("collector_model.studies.design_sensitivity"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Claim",
    "ReproductionReport",
    "identify_default_tail",
    "optima_across_tails",
    "optimum_band",
    "plausible_tails",
    "reproduce",
    "engine_speed_span",
    "map_range",
    "search_range",
    "travel_speed_at",
    "travel_speed_range",
    "BINDING_TOLERANCE",
    "CONSTRAINTS",
    "DEFAULT_MAX_LOAD_FACTOR",
    "DesignEvaluation",
    "DesignProblem",
    "DesignResult",
    "DesignVariable",
    "DutyCycleResult",
    "MAP_AXES",
    "MAP_PREDICTORS",
    "MAP_RESPONSES",
    "NOT_VARIABLES",
    "OperatingLimits",
    "PENALTY_L_PER_HA",
    "RegressionSummary",
    "SEGMENT_COLUMNS",
    "allowed_points",
    "asabe_baseline",
    "asabe_fuel_map",
    "block_means",
    "check_engine_speed_range",
    "compare_scenarios",
    "design_variable",
    "evaluate_duty_cycle",
    "evaluate_log_duty_cycle",
    "evaluate_segments",
    "fuel_optimal_operation",
    "fuel_optimal_set_speed",
    "limit_violations",
    "map_optimal_curve",
    "map_regression_summary",
    "map_travel_speeds",
    "optimise_design",
    "optimum_table",
    "parse_range",
    "parse_vary",
    "peak_load_factor",
    "scenario_value",
    "sensitivity_lines",
    "sensitivity_map",
    "simulate_map",
    "simulate_travel_speed_map",
    "EventResponse",
    "StallMap",
    "event_response",
    "longest_jam_survived",
    "stall_map",
    "stall_margin",
]

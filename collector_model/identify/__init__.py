"""Identification and checks: the identification steps, calibration, validation, cross-validation, Monte Carlo."""

from collector_model.identify.calibration import (
    OVERRIDABLE,
    Calibration,
    CalibrationReport,
    calibrate,
    default_calibration,
    willans_flags,
    with_overrides,
)
from collector_model.identify.crossval import cross_validate_by_field
from collector_model.identify.machine import full_load_flags, machine_mismatch
from collector_model.identify.steps import Identification, Identified, field_engine_power, identify
from collector_model.identify.uncertainty import (
    MonteCarloResult,
    SensorAccuracy,
    deterministic_parameters,
    fuel_map_band,
    monte_carlo_calibration,
    parameter_names,
)
from collector_model.identify.validation import (
    QUANTITIES,
    RegressionLine,
    ValidationResult,
    fit_regression_line,
    validate,
)
from collector_model.metrics import fit_metrics

__all__ = [
    "OVERRIDABLE", "QUANTITIES", "Calibration", "CalibrationReport", "Identification", "Identified", "MonteCarloResult",
    "RegressionLine", "SensorAccuracy", "ValidationResult", "calibrate", "cross_validate_by_field", "default_calibration",
    "deterministic_parameters", "field_engine_power", "fit_metrics", "fit_regression_line", "fuel_map_band", "full_load_flags",
    "identify", "machine_mismatch", "monte_carlo_calibration", "parameter_names", "validate", "willans_flags", "with_overrides",
]

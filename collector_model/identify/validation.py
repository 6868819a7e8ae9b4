"""Validation of simulated against measured quantities (article section 3.2.2, Figure 13)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy import special

from collector_model.errors import InputError
from collector_model.identify.steps import field_engine_power
from collector_model.metrics import fit_metrics
from collector_model.model.simulation import Scenario, simulate_at_travel_speed

#: Validated quantities: key -> (measured column, simulated column, label with unit).
QUANTITIES = {
    "hydraulic_power": ("hydraulic_power_kw", "Hydraulic power [kW]"),
    "driving_power": ("driving_power_kw", "Driving power [kW]"),
    "engine_power": ("engine_power_kw", "Engine power [kW]"),
    "fuel_rate": ("fuel_rate_kg_per_h", "Fuel rate [kg/h]"),
}


@dataclass(frozen=True)
class RegressionLine:
    """Least-squares line ``measured = intercept + slope * simulated`` with its uncertainty.

    Attributes
    ----------
    slope : float
        [-]
    intercept : float
        [unit of the quantity]
    residual_std : float
        Standard error of the regression (``n - 2`` degrees of freedom) [unit of the quantity].
    r2 : float
        Coefficient of determination of the line on the measured values [-]; NaN without spread.
    rmse : float
        Root-mean-square residual (``n`` degrees of freedom) [unit of the quantity].
    n : int
        Number of pairs.
    x_mean : float
        Mean of the simulated values [unit of the quantity].
    sxx : float
        Sum of squared deviations of the simulated values [unit of the quantity squared].
    """

    slope: float
    intercept: float
    residual_std: float
    r2: float
    rmse: float
    n: int
    x_mean: float
    sxx: float

    def bands(self, simulated, level=0.95):
        """Fitted line, confidence band for the mean and prediction band at ``simulated``.

        Returns a DataFrame with ``simulated, fit, mean_lower, mean_upper, prediction_lower,
        prediction_upper``.
        """
        x = np.asarray(simulated, dtype=float)
        t = special.stdtrit(self.n - 2, 0.5 + level / 2)  # Student's t quantile, as scipy.stats.t.ppf computes it
        fit = self.intercept + self.slope * x
        se_mean = self.residual_std * np.sqrt(1 / self.n + (x - self.x_mean) ** 2 / self.sxx)
        se_pred = self.residual_std * np.sqrt(1 + 1 / self.n + (x - self.x_mean) ** 2 / self.sxx)
        return pd.DataFrame({"simulated": x, "fit": fit, "mean_lower": fit - t * se_mean, "mean_upper": fit + t * se_mean,
                             "prediction_lower": fit - t * se_pred, "prediction_upper": fit + t * se_pred})


def fit_regression_line(simulated, measured):
    """Regress measured on simulated: ordinary least squares, as scipy.stats.linregress computes it.

    Parameters
    ----------
    simulated : array_like
        Simulated values [unit of the quantity].
    measured : array_like
        Measured values, same unit and shape.

    Returns
    -------
    RegressionLine
    """
    x, y = np.asarray(simulated, float), np.asarray(measured, float)
    if x.size == 0 or np.ptp(x) == 0:
        raise InputError("a regression line needs simulated values that differ", expected="two or more distinct values")
    sxx_mean, sxy_mean, _syx, _syy = np.cov(x, y, bias=True).flat  # mean squared deviations and cross-deviations
    slope = sxy_mean / sxx_mean
    intercept = y.mean() - slope * x.mean()
    fit = intercept + slope * x
    s = float(np.sqrt(np.sum((y - fit) ** 2) / (x.size - 2)))
    metrics = fit_metrics(y, fit)
    return RegressionLine(float(slope), float(intercept), s, metrics["r2_cod"], metrics["rmse"], int(x.size),
                          float(x.mean()), float(np.sum((x - x.mean()) ** 2)))


@dataclass(frozen=True)
class ValidationResult:
    """Measured/simulated pairs for every field condition and the metrics on them.

    Attributes
    ----------
    pairs : pandas.DataFrame
        One row per condition: ``field``, ``engine_speed_rpm``, ``travel_speed_m_per_s``,
        ``displacement_ratio``, ``feasible``, ``measured_<col>`` / ``simulated_<col>`` and, at the
        simulated value, the regression line's 95 % confidence band for the mean
        (``confidence_lower_<col>`` / ``confidence_upper_<col>``) and the 95 % prediction band for a new
        measurement (``prediction_lower_<col>`` / ``prediction_upper_<col>``).
    metrics : dict
        Quantity key -> :func:`~collector_model.metrics.fit_metrics` plus regression ``slope`` and ``intercept``.
    lines : dict
        Quantity key -> RegressionLine (absent for a quantity that is constant, whose R2 is NaN).
    """

    pairs: pd.DataFrame
    metrics: dict
    lines: dict

    def metrics_frame(self):
        """Metrics as a table, one row per quantity, with units."""
        rows = [{"quantity": QUANTITIES[k][1], **v} for k, v in self.metrics.items()]
        return pd.DataFrame(rows)


#: How each field condition is loaded in validation: the calibration's one representative pressure and torque
#: for every condition (the article's simplification), or each condition's own measured pressure and torque.
LOADS = ("representative", "measured")


def with_measured_load(calibration, field_tests, scenario=None):
    """The calibration with each field condition's measured pump pressure [bar] and sprocket torque [N m]
    in place of its representative ones (arrays, one value per row of ``field_tests``).

    A scenario that sets the pressure or the torque itself contradicts the measured load and is refused.

    Parameters
    ----------
    calibration : Calibration
        Calibration whose ``pump_pressure_bar`` and ``sprocket_torque_nm`` are replaced.
    field_tests : pandas.DataFrame
        Field condition summaries (:func:`~collector_model.inputs.datasets.load_field_tests`) with a positive
        ``pump_pressure_bar`` [bar] and ``sprocket_torque_nm`` [N m] in every row.
    scenario : Scenario, optional
        Scenario the calibration is simulated under; it must leave pump pressure and sprocket torque unset.
    """
    sc = scenario or Scenario()
    set_by_scenario = [k for k in ("pump_pressure_bar", "sprocket_torque_nm") if getattr(sc, k) is not None]
    if set_by_scenario:
        raise InputError(f"the measured load replaces the scenario's {' and '.join(set_by_scenario)}",
                         column=set_by_scenario[0], expected="no pressure or torque override with the measured load")
    values = {}
    for column in ("pump_pressure_bar", "sprocket_torque_nm"):
        v = field_tests[column].to_numpy(float) if column in field_tests else np.full(len(field_tests), np.nan)
        bad = np.flatnonzero(~np.isfinite(v) | (v <= 0))
        if bad.size:
            raise InputError(f"the measured load needs each condition's {column}", file=field_tests.attrs.get("source"),
                             column=column, row=(bad + 1).tolist(), expected="a positive number in every row")
        values[column] = v
    return replace(calibration, **values)


def calibration_under_load(calibration, field_tests, scenario=None, load="representative"):
    """The calibration that loads each field condition as ``load`` says: as it is (``"representative"``: one
    pressure and torque for every condition) or :func:`with_measured_load` (``"measured"``). Any other ``load`` is
    refused.

    Parameters
    ----------
    calibration : Calibration
        The calibration whose representative pump pressure [bar] and sprocket torque [N m] load every condition.
    field_tests : pandas.DataFrame
        Field condition summaries with measured ``pump_pressure_bar`` [bar] and ``sprocket_torque_nm`` [N m].
    scenario : Scenario, optional
        Scenario of the simulation (default: the calibrated machine).
    load : str
        ``"representative"`` or ``"measured"`` [-].

    Returns
    -------
    Calibration
    """
    if load not in LOADS:
        raise InputError(f"unknown load '{load}'", expected=" or ".join(LOADS))
    return with_measured_load(calibration, field_tests, scenario) if load == "measured" else calibration


def validate(calibration, field_tests, scenario=None, load="representative"):
    """Simulate each field condition at its measured engine and travel speed and compare.

    With ``load="representative"`` (default) the simulation uses the calibration's representative pressure
    and torque for every condition, as the study did; ``"measured"`` uses each condition's measured pump
    pressure and sprocket torque (:func:`with_measured_load`), which separates the model's error from the
    load simplification. Measured engine power is the field table's Willans estimate where given, else the
    calibration's Willans line applied to the measured fuel.

    Parameters
    ----------
    calibration : Calibration
    field_tests : pandas.DataFrame
        Field condition summaries (:func:`~collector_model.inputs.datasets.load_field_tests`).
    scenario : Scenario, optional
    load : {"representative", "measured"}
    """
    f = field_tests
    if len(f) < 3:
        raise InputError(f"validation needs at least 3 field conditions, got {len(f)}",
                         file=f.attrs.get("source"), expected="3 or more rows")
    cal = calibration_under_load(calibration, f, scenario, load)
    sim = simulate_at_travel_speed(f["engine_speed_rpm"].to_numpy(float), f["travel_speed_m_per_s"].to_numpy(float),
                                   cal, scenario or Scenario())
    measured = {
        "hydraulic_power_kw": f["hydraulic_power_kw"].to_numpy(float),
        "driving_power_kw": f["driving_power_kw"].to_numpy(float),
        "engine_power_kw": field_engine_power(f, calibration.willans),
        "fuel_rate_kg_per_h": f["fuel_rate_kg_per_h"].to_numpy(float),
    }
    pairs = pd.DataFrame({
        "field": f["field"].to_numpy(), "engine_speed_rpm": f["engine_speed_rpm"].to_numpy(float),
        "travel_speed_m_per_s": f["travel_speed_m_per_s"].to_numpy(float),
        "displacement_ratio": sim.displacement_ratio, "feasible": sim.feasible,
    })
    metrics, lines = {}, {}
    for key, (col, _label) in QUANTITIES.items():
        pairs[f"measured_{col}"] = measured[col]
        pairs[f"simulated_{col}"] = getattr(sim, col)
        simulated = np.asarray(getattr(sim, col), dtype=float)
        if np.ptp(simulated) == 0 or np.ptp(measured[col]) == 0:
            # A constant (e.g. hydraulics switched off) has no regression line and no correlation.
            metrics[key] = {**fit_metrics(measured[col], simulated), "slope": math.nan, "intercept": math.nan}
            continue
        line = fit_regression_line(simulated, measured[col])
        metrics[key] = {**fit_metrics(measured[col], simulated), "slope": line.slope, "intercept": line.intercept}
        lines[key] = line
        bands = line.bands(simulated)
        for band, name in (("mean", "confidence"), ("prediction", "prediction")):
            for side in ("lower", "upper"):
                pairs[f"{name}_{side}_{col}"] = bands[f"{band}_{side}"].to_numpy()
    return ValidationResult(pairs, metrics, lines)

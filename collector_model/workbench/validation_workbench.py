"""Actions and tables behind the Validation and Maps pages' uncertainty and governor sections, free of any
user-interface library: the ASABE D497.7 baseline, cross-validation by field, Monte Carlo uncertainty, the
governor's lever setting and the Monte Carlo fuel band on maps. Nothing here keeps state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.errors import InputError
from collector_model.identify.calibration import calibrate
from collector_model.identify.crossval import cross_validate_by_field
from collector_model.identify.uncertainty import fuel_map_band, monte_carlo_calibration
from collector_model.identify.validation import QUANTITIES, validate
from collector_model.model import governor
from collector_model.model.simulation import Scenario
from collector_model.studies import analysis
from collector_model.studies.comparison import asabe_baseline
from collector_model.workbench.analysis_workbench import (
    MapBundle,
)
from collector_model.workbench.state import (
    slope_coefficient_unit,
)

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


def asabe_study(calibration, field_tests, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l=D.FUEL_DENSITY_KG_PER_L,
                load="representative"):
    """Fuel by ASABE D497.7 and by the calibrated Willans line against measured, per condition and as metrics;
    the engine power both are given is simulated at ``load`` ("representative" or "measured", as validation's).

    Returns ``(conditions, metrics)``; ``metrics`` has one row per fuel model (RMSE and bias in kg/h).
    """
    for label, v in (("rated power", rated_power_kw), ("rated speed", rated_speed_rpm),
                     ("fuel density", fuel_density_kg_per_l)):
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
            raise InputError(f"ASABE baseline: {label} = {v!r}", expected="a positive number")
    table, metrics = asabe_baseline(calibration, field_tests, float(rated_power_kw), float(rated_speed_rpm),
                                    float(fuel_density_kg_per_l), load=load)
    measured = table["measured_fuel_rate_kg_per_h"]
    with np.errstate(divide="ignore", invalid="ignore"):
        table["calibrated_error_pct"] = 100 * (table["calibrated_fuel_rate_kg_per_h"] - measured) / measured
        table["asabe_error_pct"] = 100 * (table["asabe_fuel_rate_kg_per_h"] - measured) / measured
    labels = {"calibrated": "calibrated Willans line", "asabe": "ASABE D497.7 general model"}
    rows = [{"fuel_model": labels[k], **{c: m[c] for c in METRIC_COLUMNS}} for k, m in metrics.items()]
    frame = pd.DataFrame(rows).rename(columns={"rmse": "rmse_kg_per_h", "bias": "bias_kg_per_h"})
    return table, frame


#: The Validation page's load choices: key -> label.
LOAD_OPTIONS = {"representative": "representative (one pressure and torque, as the article)",
                "measured": "measured (each condition's own pressure and torque)"}


def cross_validation_study(datasets, willans_source="auto", hydraulic_engine_power="given", load="representative"):
    """Leave-one-field-out cross-validation with the workbench's calibration options.

    Returns ``(per_field, pooled, pairs)``: per held-out field and quantity, pooled per quantity
    (both with a ``unit`` column for RMSE and bias; the pooled held-out metrics beside the in-sample
    ``in_sample_r2`` and ``in_sample_mape_pct`` of the calibration on every field), and the held-out
    measured/predicted pairs. ``load`` loads every condition as :func:`~collector_model.identify.validation.validate`.
    """
    try:
        per_field, pooled, pairs = cross_validate_by_field(datasets, willans_source=willans_source, load=load,
                                                           hydraulic_engine_power=hydraulic_engine_power)
        in_sample = validate(calibrate(datasets, willans_source=willans_source,
                                       hydraulic_engine_power=hydraulic_engine_power).calibration,
                             datasets.field, load=load).metrics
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


def refused_folds(per_field):
    """``{held-out field: reason}`` of the folds whose calibration was refused (left out of the pooled metrics)."""
    first = per_field.drop_duplicates("held_out_field")
    return {str(r.held_out_field): r.calibration_refused for r in first.itertuples() if r.calibration_refused}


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
    return (droop.k0_rpm_per_kw, droop.k1_rpm_per_kw_per_krpm, tuple(droop.set_speed_range_rpm), droop.r2, droop.rmse,
            droop.n)


def droop_from_key(key):
    k0, k1, rng, r2, rmse, n = key
    return governor.GovernorDroop(float(k0), float(k1), (float(rng[0]), float(rng[1])), float(r2), float(rmse), int(n))


def stall_margin_options(wb, min_stall_margin_s):
    """Keyword arguments of the Maps page's cached maps and the Design page's request for a minimum stall margin [s]:
    the margin and the governor droop its jam runs need (:func:`droop_key`); none for no margin. Raises InputError
    when no droop can be fitted."""
    if not min_stall_margin_s:
        return {}
    return {"min_stall_margin_s": float(min_stall_margin_s), "droop_key": droop_key(fit_droop(wb.report))}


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
        {"quantity": "residual rms of the actual speed", "value": droop.rmse, "unit": "rpm"},
        {"quantity": "R2 of the speed drops", "value": droop.r2, "unit": "-"},
        {"quantity": "samples", "value": float(droop.n), "unit": "-"},
    ])


@dataclass(frozen=True)
class SetSpeedMapBundle(MapBundle):
    """A :class:`~collector_model.workbench.analysis_workbench.MapBundle` over lever settings: rows are set engine speeds.

    The results hold the actual (drooped) engine speeds; ``optimal_*`` gain ``set_engine_speed_rpm``.
    """

    set_engine_speed_rpm: np.ndarray = None
    droop: object = None


def compute_set_speed_maps(calibration, request, droop):
    """Both maps of a :class:`MapRequest` with its engine speeds read as lever settings (governor droop); the
    full system's optima keep the request's minimum conveyor flow and stall margin, as :func:`compute_maps`' do (the
    jam runs at each candidate's lever setting)."""
    request = request.resolved(calibration)
    s, second = request.axes()
    base, drive = request.scenarios()
    if request.axis == "displacement":
        sim = lambda sc: governor.simulate_at_set_speed(s[:, None], second[None, :] / 100.0, calibration, droop, sc)  # noqa: E731
    else:
        sim = lambda sc: governor.simulate_at_set_speed_and_travel_speed(s[:, None], second[None, :], calibration,  # noqa: E731
                                                                         droop, sc)
    full, driving = sim(base), sim(drive)
    travel = analysis.map_travel_speeds(full)
    opt = lambda sc, limits=None: analysis.fuel_optimal_set_speed(travel, calibration, droop, sc,  # noqa: E731
                                                                  request.optimal_speed_range_rpm, limits=limits)
    return SetSpeedMapBundle(request, full, driving, opt(base, request.limits()), opt(drive),
                             set_engine_speed_rpm=s, droop=droop)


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



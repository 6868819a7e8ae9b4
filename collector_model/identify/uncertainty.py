"""Monte Carlo uncertainty of the calibration, the validation metrics and the fuel map.

Each draw perturbs every measurement by its sensor accuracy (article Table 3) and, to carry the
fit uncertainty, resamples the test conditions with replacement (bootstrap); the calibration is
then identified again for all draws at once (batched least squares, no loop over draws).
Accuracies are read as percent of reading and treated as the half-width of a uniform error
distribution (a GUM type-B evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from dataclasses import field as dataclass_field

import numpy as np
import pandas as pd

from collector_model.budget import check_budget
from collector_model.errors import InputError
from collector_model.identify.plausibility import implausible_draws
from collector_model.identify.steps import FIELD_COLUMNS, HYDRAULIC_COLUMNS, engine_power_or_from_fuel, identify, measured_columns
from collector_model.identify.validation import QUANTITIES
from collector_model.metrics import fit_metrics
from collector_model.model import engine
from collector_model.model.simulation import simulate, simulate_at_travel_speed


@dataclass(frozen=True)
class SensorAccuracy:
    """Sensor accuracies [% of reading] (article Table 3).

    Attributes
    ----------
    fuel_pct : float
        Fuel flowmeter (OG2), 0.75 %.
    hydraulic_flow_pct : float
        Hydraulic flowmeter (QG100), 0.4 %.
    pressure_pct : float
        Pressure sensor (PR130), 0.5 %.
    torque_pct : float
        Sprocket torque: strain-gauge factor tolerance 1 % (calibration error 0.1 % besides).
    """

    fuel_pct: float = 0.75
    hydraulic_flow_pct: float = 0.4
    pressure_pct: float = 0.5
    torque_pct: float = 1.0


def parameter_names(calibration):
    """Names of the identified parameters a Monte Carlo draws, in order (``willans_b<i>``: slope coefficients).

    Parameters
    ----------
    calibration : Calibration
        Its Willans slope degree sets the number of ``willans_b*`` names.
    """
    return ("no_load_intercept_kg_per_h", "no_load_slope_kg_per_h_per_krpm",
            *(f"willans_b{i}" for i in range(len(calibration.willans.slope_coeffs_kg_per_kwh))),
            "pump_volumetric_efficiency", "hydraulic_efficiency", "hst_correction_factor", "pump_pressure_bar",
            "sprocket_torque_nm")


@dataclass(frozen=True)
class MonteCarloResult:
    """Draws of the calibration and of the validation metrics.

    Attributes
    ----------
    parameters : pandas.DataFrame
        One row per draw, one column per identified parameter.
    metrics : pandas.DataFrame
        One row per draw and quantity: r2, mape_pct, rmse.
    calibration : Calibration
        The deterministic calibration the draws perturb.
    seed : int
    left_out : dict
        Draws left out as physically implausible, counted by the relation they break
        (:func:`~collector_model.identify.plausibility.implausible_draws`); the other attributes hold
        only the draws kept.
    """

    parameters: pd.DataFrame
    metrics: pd.DataFrame
    calibration: object
    seed: int
    left_out: dict = dataclass_field(default_factory=dict)

    @property
    def n_draws(self):
        """Draws kept (the physically possible ones) [-]."""
        return len(self.parameters)

    def left_out_text(self):
        """The draws left out, in words ('' when none): 'of 500 draws, 29 left out as physically impossible (...)'."""
        if not self.left_out:
            return ""
        n = sum(self.left_out.values())
        parts = ", ".join(f"{key} out of its bounds: {k}" for key, k in sorted(self.left_out.items()))
        return (f"of {self.n_draws + n} draws, {n} identify a calibration no real collector can have and are left "
                f"out ({parts}); the bands are over the other {self.n_draws}")

    def batched_calibration(self, point_ndim=1, draws=slice(None)):
        """The draws as one Calibration whose parameters are arrays of shape ``(D,) + (1,) * point_ndim``."""
        p = self.parameters.iloc[draws]
        col = lambda name: p[name].to_numpy()[(slice(None),) + (None,) * point_ndim]  # noqa: E731
        cal = self.calibration
        willans = engine.WillansLine(
            engine.NoLoadFuelLine(col("no_load_intercept_kg_per_h"), col("no_load_slope_kg_per_h_per_krpm")),
            tuple(col(f"willans_b{i}") for i in range(len(cal.willans.slope_coeffs_kg_per_kwh))), source=cal.willans.source)
        return replace(cal, willans=willans, hst=replace(cal.hst, correction_factor=col("hst_correction_factor")),
                       pump_volumetric_efficiency=col("pump_volumetric_efficiency"),
                       hydraulic_efficiency=col("hydraulic_efficiency"), pump_pressure_bar=col("pump_pressure_bar"),
                       sprocket_torque_nm=col("sprocket_torque_nm"))

    def parameter_bands(self, low=5, high=95):
        """Percentile band of every parameter beside its deterministic value."""
        det = deterministic_parameters(self.calibration)
        q = self.parameters.quantile([low / 100, 0.5, high / 100]).T
        q.columns = [f"p{low}", "p50", f"p{high}"]
        q.insert(0, "deterministic", pd.Series(det))
        return q.rename_axis("parameter").reset_index()

    def metric_bands(self, low=5, high=95):
        """Percentile bands of R2, MAPE and RMSE per quantity (NaN draws left out)."""
        g = self.metrics.groupby("quantity", sort=False)[["r2", "mape_pct", "rmse"]]
        lo, mid, hi = g.quantile(low / 100), g.quantile(0.5), g.quantile(high / 100)
        out = pd.concat({f"p{low}": lo, "p50": mid, f"p{high}": hi}, axis=1)
        out.columns = [f"{m}_{p}" for p, m in out.columns]
        return out.reset_index()


def deterministic_parameters(cal):
    """The calibration's parameters under the names of :func:`parameter_names`.

    Parameters
    ----------
    cal : Calibration
    """
    return {"no_load_intercept_kg_per_h": cal.willans.no_load.intercept_kg_per_h,
            "no_load_slope_kg_per_h_per_krpm": cal.willans.no_load.slope_kg_per_h_per_krpm,
            **{f"willans_b{i}": b for i, b in enumerate(cal.willans.slope_coeffs_kg_per_kwh)},
            "pump_volumetric_efficiency": cal.pump_volumetric_efficiency,
            "hydraulic_efficiency": cal.hydraulic_efficiency, "hst_correction_factor": cal.hst.correction_factor,
            "pump_pressure_bar": cal.pump_pressure_bar, "sprocket_torque_nm": cal.sprocket_torque_nm}


def _uniform(rng, shape, pct):
    return 1 + rng.uniform(-pct / 100, pct / 100, size=shape)


def monte_carlo_calibration(datasets, calibration, n_draws=500, seed=0, sensors=SensorAccuracy(), bootstrap=True,
                            progress=None, hydraulic_engine_power="given"):
    """Draw calibrations under sensor and fit uncertainty, and the validation metrics of each.

    Parameters
    ----------
    datasets : Datasets
        The tables ``calibration`` was identified from.
    calibration : Calibration
        Deterministic calibration (its Willans route, slope degree and curves are kept).
    n_draws : int, default 500
    seed : int, default 0
    sensors : SensorAccuracy
    bootstrap : bool, default True
        Resample conditions with replacement in each draw (fit uncertainty).
    progress : callable, optional
        ``progress(fraction, message)``.
    hydraulic_engine_power : {"given", "fuel"}
        As in :func:`~collector_model.identify.calibration.calibrate`: the hydraulic tests' engine power column,
        or engine power from their fuel with each draw's Willans line.

    Returns
    -------
    MonteCarloResult
    """
    if not isinstance(n_draws, int) or not 2 <= n_draws <= 100_000:
        raise InputError(f"Monte Carlo draws = {n_draws!r}", expected="an integer from 2 to 100 000")
    rng = np.random.default_rng(seed)
    cal, f, h = calibration, datasets.field, datasets.hydraulic
    nf, nh, d = len(f), len(h), n_draws
    idx_f = rng.integers(0, nf, (d, nf)) if bootstrap else np.broadcast_to(np.arange(nf), (d, nf))
    idx_h = rng.integers(0, nh, (d, nh)) if bootstrap else np.broadcast_to(np.arange(nh), (d, nh))
    if progress:
        progress(0.1, "perturbing measurements")

    # Every measurement times (1 + uniform error); derived columns move with the readings they are made of.
    field = measured_columns(f, FIELD_COLUMNS)
    e_fuel = _uniform(rng, (d, nf), sensors.fuel_pct)
    e_p, e_q = _uniform(rng, (d, nf), sensors.pressure_pct), _uniform(rng, (d, nf), sensors.hydraulic_flow_pct)
    e_t = _uniform(rng, (d, nf), sensors.torque_pct)
    speed, fuel = field["engine_speed_rpm"], field["fuel_rate_kg_per_h"]
    drawn = {**field, "fuel_rate_kg_per_h": fuel * e_fuel, "pump_pressure_bar": field["pump_pressure_bar"] * e_p,
             "pump_flow_l_per_min": field["pump_flow_l_per_min"] * e_q,
             "hydraulic_power_kw": field["hydraulic_power_kw"] * e_p * e_q,
             "driving_power_kw": field["driving_power_kw"] * e_t, "sprocket_torque_nm": field["sprocket_torque_nm"] * e_t}
    if "engine_power_kw" in field:
        # The field's engine power is a Willans estimate from fuel: it moves with the fuel error.
        drawn["engine_power_kw"] = field["engine_power_kw"] + fuel * (e_fuel - 1) / engine.willans_slope(speed, cal.willans)
    no_load = {}
    if cal.willans.source != "samples":
        nl = measured_columns(datasets.no_load, ("engine_speed_rpm", "fuel_rate_kg_per_h"))
        no_load = {**nl, "fuel_rate_kg_per_h": nl["fuel_rate_kg_per_h"] * _uniform(rng, (d, len(datasets.no_load)),
                                                                                     sensors.fuel_pct)}
    hyd = {k: v[idx_h] for k, v in measured_columns(h, HYDRAULIC_COLUMNS).items()}
    hyd["hydraulic_power_kw"] = hyd["hydraulic_power_kw"] * _uniform(rng, (d, nh), sensors.pressure_pct) * _uniform(
        rng, (d, nh), sensors.hydraulic_flow_pct)
    e_hfuel = _uniform(rng, (d, nh), sensors.fuel_pct)
    if "fuel_rate_kg_per_h" in hyd:
        if "engine_power_kw" in hyd:
            hyd["engine_power_kw"] = hyd["engine_power_kw"] + hyd["fuel_rate_kg_per_h"] * (e_hfuel - 1) / engine.willans_slope(
                hyd["engine_speed_rpm"], cal.willans)
        hyd["fuel_rate_kg_per_h"] = hyd["fuel_rate_kg_per_h"] * e_hfuel
    if progress:
        progress(0.4, "identifying every draw")

    steps = identify({k: np.take_along_axis(np.broadcast_to(v, (d, nf)), idx_f, axis=1) for k, v in drawn.items()},
                     hyd, no_load, cal.full_load, cal.hst, cal, datasets.sources, cal.willans.source == "samples",
                     hydraulic_engine_power, len(cal.willans.slope_coeffs_kg_per_kwh) - 1, check=False)
    willans = steps.willans.value
    columns = (willans.no_load.intercept_kg_per_h, willans.no_load.slope_kg_per_h_per_krpm,
               *willans.slope_coeffs_kg_per_kwh, steps.pump_volumetric_efficiency.value.volumetric_efficiency,
               steps.hydraulic_efficiency.value.mean, steps.hst.value.correction_factor, steps.pump_pressure_bar.value,
               steps.sprocket_torque_nm.value)
    params = pd.DataFrame({name: np.ravel(v) for name, v in zip(parameter_names(cal), columns, strict=True)})
    # A draw no real collector can have (noise pushing eta_v above 1, say) is left out, as a restored file
    # with its values would be refused: the bands are those of the physically possible draws.
    reasons = implausible_draws(MonteCarloResult(params, pd.DataFrame(), cal, seed).batched_calibration(1), d)
    kept = reasons == ""
    if not kept.any():
        raise InputError(f"every one of the {d} Monte Carlo draws identifies an implausible calibration "
                         f"(first: {reasons[0]})", expected="tables whose calibration is not at a physical limit")
    keys, counts = np.unique(reasons[~kept].astype(str), return_counts=True)
    result = MonteCarloResult(params[kept].reset_index(drop=True), pd.DataFrame(), cal, seed,
                              {str(k): int(n) for k, n in zip(keys, counts, strict=True)})
    if progress:
        progress(0.7, "validating every draw")

    sim = simulate_at_travel_speed(speed, field["travel_speed_m_per_s"], result.batched_calibration(1))
    measured = {k: v[kept] if np.ndim(v) == 2 else v for k, v in drawn.items()}  # the kept draws' readings
    rows = []
    for column, label in QUANTITIES.values():
        m = fit_metrics(measured[column] if column in measured else engine_power_or_from_fuel(measured, cal.willans),
                        getattr(sim, column))
        rows.append(pd.DataFrame({"draw": np.arange(result.n_draws), "quantity": label, "r2": m["r2"],
                                  "mape_pct": m["mape_pct"], "rmse": m["rmse"]}))
    if progress:
        progress(1.0, "done")
    return replace(result, metrics=pd.concat(rows, ignore_index=True))


def fuel_map_band(mc, engine_speed_rpm, displacement_ratio, scenario=None, percentiles=(5, 50, 95), chunk=50,
                  progress=None):
    """Percentiles of the fuel rate over the Monte Carlo draws at any array of operating points.

    Parameters
    ----------
    mc : MonteCarloResult
    engine_speed_rpm : array_like
        Engine speeds [rpm], for example a map grid (broadcast with ``displacement_ratio``).
    displacement_ratio : array_like
        Displacement ratios [-].
    scenario : Scenario, optional
    percentiles : tuple of float
    chunk : int
        Draws simulated at once (bounds memory).
    progress : callable, optional
        ``progress(fraction, message)``.

    Returns
    -------
    dict
        Percentile -> fuel-rate array of the points' broadcast shape [kg/h].
    """
    n, x = np.broadcast_arrays(np.asarray(engine_speed_rpm, dtype=float), np.asarray(displacement_ratio, dtype=float))
    check_budget("the Monte Carlo fuel band", "the grid or the number of draws (--monte-carlo)", n.size, mc.n_draws)
    parts = []
    for start in range(0, mc.n_draws, chunk):
        cal = mc.batched_calibration(n.ndim, slice(start, start + chunk))
        parts.append(simulate(n, x, cal, scenario).fuel_rate_kg_per_h)
        if progress:
            progress(min(1.0, (start + chunk) / mc.n_draws), "simulating draws")
    stack = np.concatenate(parts, axis=0)
    return dict(zip(percentiles, np.percentile(stack, percentiles, axis=0), strict=True))

"""Monte Carlo uncertainty of the calibration, the validation metrics and the fuel map.

Each draw perturbs every measurement by its sensor accuracy (article Table 3) and, to carry the
fit uncertainty, resamples the test conditions with replacement (bootstrap); the calibration is
then identified again for all draws at once (batched least squares, no loop over draws).
Accuracies are read as percent of reading and treated as the half-width of a uniform error
distribution (a GUM type-B evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model.budget import check_budget
from collector_model.errors import InputError
from collector_model.identify.calibration import field_engine_power
from collector_model.identify.validation import QUANTITIES
from collector_model.model import driving, engine, hydraulics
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


PARAMETERS = ("no_load_intercept_kg_per_h", "no_load_slope_kg_per_h_per_krpm", "willans_b0", "willans_b1", "willans_b2",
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
    """

    parameters: pd.DataFrame
    metrics: pd.DataFrame
    calibration: object
    seed: int

    @property
    def n_draws(self):
        return len(self.parameters)

    def batched_calibration(self, point_ndim=1, draws=slice(None)):
        """The draws as one Calibration whose parameters are arrays of shape ``(D,) + (1,) * point_ndim``."""
        p = self.parameters.iloc[draws]
        col = lambda name: p[name].to_numpy()[(slice(None),) + (None,) * point_ndim]  # noqa: E731
        cal = self.calibration
        willans = engine.WillansLine(
            engine.NoLoadFuelLine(col("no_load_intercept_kg_per_h"), col("no_load_slope_kg_per_h_per_krpm")),
            tuple(col(f"willans_b{i}") for i in range(3)), source=cal.willans.source)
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
        """Percentile bands of R2, MAPE and RMSE per quantity."""
        g = self.metrics.groupby("quantity", sort=False)[["r2", "mape_pct", "rmse"]]
        lo, mid, hi = g.quantile(low / 100), g.quantile(0.5), g.quantile(high / 100)
        out = pd.concat({f"p{low}": lo, "p50": mid, f"p{high}": hi}, axis=1)
        out.columns = [f"{m}_{p}" for p, m in out.columns]
        return out.reset_index()


def deterministic_parameters(cal):
    """The calibration's parameters under the names of :data:`PARAMETERS`."""
    b = tuple(cal.willans.slope_coeffs_kg_per_kwh) + (0.0,) * 3
    return {"no_load_intercept_kg_per_h": cal.willans.no_load.intercept_kg_per_h,
            "no_load_slope_kg_per_h_per_krpm": cal.willans.no_load.slope_kg_per_h_per_krpm,
            "willans_b0": b[0], "willans_b1": b[1], "willans_b2": b[2],
            "pump_volumetric_efficiency": cal.pump_volumetric_efficiency,
            "hydraulic_efficiency": cal.hydraulic_efficiency, "hst_correction_factor": cal.hst.correction_factor,
            "pump_pressure_bar": cal.pump_pressure_bar, "sprocket_torque_nm": cal.sprocket_torque_nm}


def _uniform(rng, shape, pct):
    return 1 + rng.uniform(-pct / 100, pct / 100, size=shape)


def _batched_lstsq(design, y):
    """Least squares for a stack of problems: design (D, n, k), y (D, n) -> (D, k)."""
    xtx = np.einsum("dni,dnj->dij", design, design)
    xty = np.einsum("dni,dn->di", design, y)
    return np.linalg.solve(xtx, xty[..., None])[..., 0]


def monte_carlo_calibration(datasets, calibration, n_draws=500, seed=0, sensors=SensorAccuracy(), bootstrap=True,
                            progress=None, hydraulic_engine_power="given"):
    """Draw calibrations under sensor and fit uncertainty, and the validation metrics of each.

    Parameters
    ----------
    datasets : Datasets
        The tables ``calibration`` was identified from.
    calibration : Calibration
        Deterministic calibration (its Willans route, slope degree 2, and curves are kept).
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
    if len(calibration.willans.slope_coeffs_kg_per_kwh) != 3:
        raise InputError("Monte Carlo needs a Willans slope of degree 2", expected="calibrate with slope_degree=2")
    rng = np.random.default_rng(seed)
    cal, f, h = calibration, datasets.field, datasets.hydraulic
    nf, nh, d = len(f), len(h), n_draws
    idx_f = rng.integers(0, nf, (d, nf)) if bootstrap else np.broadcast_to(np.arange(nf), (d, nf))
    idx_h = rng.integers(0, nh, (d, nh)) if bootstrap else np.broadcast_to(np.arange(nh), (d, nh))
    if progress:
        progress(0.1, "perturbing measurements")

    col = lambda frame, name: frame[name].to_numpy(float)  # noqa: E731
    speed, travel = col(f, "engine_speed_rpm"), col(f, "travel_speed_m_per_s")
    fuel = col(f, "fuel_rate_kg_per_h")
    e_fuel = _uniform(rng, (d, nf), sensors.fuel_pct)
    e_p, e_q = _uniform(rng, (d, nf), sensors.pressure_pct), _uniform(rng, (d, nf), sensors.hydraulic_flow_pct)
    e_t = _uniform(rng, (d, nf), sensors.torque_pct)
    fuel_d = fuel * e_fuel
    pressure_d, flow_d = col(f, "pump_pressure_bar") * e_p, col(f, "pump_flow_l_per_min") * e_q
    p_h_d = col(f, "hydraulic_power_kw") * e_p * e_q
    p_d_d = col(f, "driving_power_kw") * e_t
    b0 = engine.willans_slope(speed, cal.willans)
    # The field's engine power is a Willans estimate from fuel: it moves with the fuel error.
    p_e_d = field_engine_power(f, cal.willans) + (fuel_d - fuel) / b0

    take = lambda a: np.take_along_axis(np.broadcast_to(a, (d, nf)), idx_f, axis=1)  # noqa: E731
    n_s, fuel_s, p_e_s = take(speed), take(fuel_d), take(p_e_d)
    kr = n_s / 1000
    if cal.willans.source == "samples":
        design = np.stack([np.ones_like(kr), kr, p_e_s, p_e_s * kr, p_e_s * kr**2], axis=-1)
        coef = _batched_lstsq(design, fuel_s)
    else:
        nl = datasets.no_load
        nl_speed = np.broadcast_to(col(nl, "engine_speed_rpm") / 1000, (d, len(nl)))
        nl_fuel = col(nl, "fuel_rate_kg_per_h") * _uniform(rng, (d, len(nl)), sensors.fuel_pct)
        a = _batched_lstsq(np.stack([np.ones_like(nl_speed), nl_speed], -1), nl_fuel)
        knots = np.asarray(cal.full_load.engine_speed_rpm, dtype=float)
        p_full = engine.full_load_power(knots, cal.full_load)
        q_full = engine.full_load_fuel_rate(knots, cal.full_load)
        b_knots = (q_full - (a[:, :1] + a[:, 1:] * knots / 1000)) / p_full
        vander = np.vander(knots / 1000, 3, increasing=True)
        coef = np.column_stack([a, b_knots @ np.linalg.pinv(vander).T])
    if progress:
        progress(0.4, "identifying efficiencies")

    spec_q = hydraulics.theoretical_pump_flow(n_s, cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio)
    eta_v = np.sum(spec_q * take(flow_d), axis=1) / np.sum(spec_q**2, axis=1)

    hn = col(h, "engine_speed_rpm")
    hp = col(h, "hydraulic_power_kw")[idx_h] * _uniform(rng, (d, nh), sensors.pressure_pct) * _uniform(
        rng, (d, nh), sensors.hydraulic_flow_pct)
    e_hfuel = _uniform(rng, (d, nh), sensors.fuel_pct)
    if hydraulic_engine_power == "given" and "engine_power_kw" in h:
        hpe = col(h, "engine_power_kw")[idx_h]
        if "fuel_rate_kg_per_h" in h:
            hfuel = col(h, "fuel_rate_kg_per_h")[idx_h]
            hpe = hpe + hfuel * (e_hfuel - 1) / engine.willans_slope(hn[idx_h], cal.willans)
    else:
        hfuel = col(h, "fuel_rate_kg_per_h")[idx_h] * e_hfuel
        kh = hn[idx_h] / 1000
        hpe = (hfuel - coef[:, :1] - coef[:, 1:2] * kh) / (coef[:, 2:3] + coef[:, 3:4] * kh + coef[:, 4:5] * kh**2)
    eta_h = np.mean(hp / hpe, axis=1)

    x = driving.displacement_ratio_from_travel_speed(travel, speed, cal.max_travel_speed_m_per_s,
                                                     cal.reference_engine_speed_rpm)
    x_s = take(x)
    eta_field = take(p_d_d) / (p_e_s - take(p_h_d) / eta_h[:, None])
    ref = np.asarray(cal.hst.reference(x_s), dtype=float)
    factor = np.sum(ref * eta_field, axis=1) / np.sum(ref**2, axis=1)

    params = pd.DataFrame({
        "no_load_intercept_kg_per_h": coef[:, 0], "no_load_slope_kg_per_h_per_krpm": coef[:, 1],
        "willans_b0": coef[:, 2], "willans_b1": coef[:, 3], "willans_b2": coef[:, 4],
        "pump_volumetric_efficiency": eta_v, "hydraulic_efficiency": eta_h, "hst_correction_factor": factor,
        "pump_pressure_bar": take(pressure_d).mean(axis=1), "sprocket_torque_nm": take(col(f, "sprocket_torque_nm") * e_t
                                                                                        ).mean(axis=1),
    })
    result = MonteCarloResult(params, pd.DataFrame(), cal, seed)
    if progress:
        progress(0.7, "validating every draw")

    sim = simulate_at_travel_speed(speed, travel, result.batched_calibration(1))
    measured = {"hydraulic_power_kw": p_h_d, "driving_power_kw": p_d_d, "engine_power_kw": p_e_d,
                "fuel_rate_kg_per_h": fuel_d}
    rows = []
    for column, label in QUANTITIES.values():
        m, s = measured[column], getattr(sim, column)
        mc, sc = m - m.mean(axis=1, keepdims=True), s - s.mean(axis=1, keepdims=True)
        r2 = np.sum(mc * sc, axis=1) ** 2 / (np.sum(mc**2, axis=1) * np.sum(sc**2, axis=1))
        rows.append(pd.DataFrame({"draw": np.arange(d), "quantity": label, "r2": r2,
                                  "mape_pct": 100 * np.mean(np.abs(s - m) / np.abs(m), axis=1),
                                  "rmse": np.sqrt(np.mean((s - m) ** 2, axis=1))}))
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

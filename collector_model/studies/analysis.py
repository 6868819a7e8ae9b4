"""Analyses over simulated maps: grids, fuel-optimal operation, regression summary (article section 3.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import special

from collector_model.budget import check_budget
from collector_model.errors import InfeasibleRequestError, InputError
from collector_model.metrics import fit_metrics
from collector_model.model import governor
from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed
from collector_model.studies import ranges
from collector_model.studies.limits import allowed_points
from collector_model.studies.stall_limit import stall_safe_allowed

#: Relative fuel margin within which the curve drawn on a map takes the lowest engine speed [-]. The fuel rate
#: along a travel speed is very flat in engine speed (a variable pump's power does not depend on it), and the
#: piecewise-linear HST reference curve gives it several local minima within 0.05 % of each other (one at each
#: table point near the efficiency peak): the exact minimum then jumps between them (75 <-> 85 % displacement).
#: 0.1 %, far below the model's fuel error, picks the lowest of those speeds, a curve without zig-zags.
CURVE_TIE_TOLERANCE = 1e-3
#: Second axis of a map (the first is engine speed): key -> axis title with unit.
MAP_AXES = {"displacement": "HST displacement [%]", "travel_speed": "Travel speed [m/s]"}

#: Most values one START:STOP:STEP range may hold.
MAX_RANGE_POINTS = 5_000_000


def parse_range(text, name="range"):
    """Parse ``START:STOP:STEP`` (inclusive of STOP when it falls on a step) into an array."""
    try:
        start, stop, step = (float(v) for v in str(text).split(":"))
    except ValueError:
        raise InputError(f"{name} '{text}' is not START:STOP:STEP",
                         expected="three numbers separated by colons, e.g. 0:100:5") from None
    if not (np.isfinite([start, stop, step]).all() and step > 0 and stop >= start):
        raise InputError(f"{name} '{text}' needs STOP >= START and STEP > 0")
    with np.errstate(over="ignore"):
        estimate = np.floor((stop - start) / step + 1e-9) + 1  # a float: 0:1e300:1e-10 is inf, not an int overflow
    if not estimate <= MAX_RANGE_POINTS:
        raise InputError(f"{name} '{text}' has {estimate:,.0f} points",
                         expected=f"at most {MAX_RANGE_POINTS:,} points: change {name}")
    count = int(estimate)
    # Rounding keeps 0.1:0.9:0.1 at 0.3, not 0.30000000000000004, in outputs.
    return np.round(start + step * np.arange(count), 9)


def simulate_map(engine_speed_rpm, displacement_ratio, calibration, scenario=None):
    """Simulate the full grid of engine speeds [rpm] x displacement ratios [-] (shape ``(n_speed, n_disp)``)."""
    n = np.asarray(engine_speed_rpm, dtype=float)[:, None]
    x = np.asarray(displacement_ratio, dtype=float)[None, :]
    check_budget("the map", "the engine speed and displacement ranges", n.size * x.size)
    return simulate(n, x, calibration, scenario)


def simulate_travel_speed_map(engine_speed_rpm, travel_speed_m_per_s, calibration, scenario=None):
    """Simulate the grid of engine speeds [rpm] x travel speeds [m/s] (shape ``(n_speed, n_travel)``)."""
    n = np.asarray(engine_speed_rpm, dtype=float)[:, None]
    v = np.asarray(travel_speed_m_per_s, dtype=float)[None, :]
    check_budget("the map", "the engine speed and travel speed ranges", n.size * v.size)
    return simulate_at_travel_speed(n, v, calibration, scenario)


def fuel_optimal_operation(travel_speed_m_per_s, calibration, scenario=None, engine_speed_range_rpm=None,
                           engine_speed_step_rpm=1.0, limits=None, tie_tolerance=0.0, droop=None, dynamics=None):
    """Engine speed and displacement minimising fuel rate at each travel speed.

    Every engine speed of the range (at ``engine_speed_step_rpm``) is simulated at once; for each
    travel speed the feasible point of lowest fuel rate is taken.

    Parameters
    ----------
    travel_speed_m_per_s : array_like
        Requested travel speeds [m/s].
    calibration : Calibration
    scenario : Scenario, optional
        ``Scenario(driving_only=True)`` for the driving unit alone.
    engine_speed_range_rpm : (float, float), optional
        Engine speeds searched [rpm];
        when None, the machine's maximum-torque to rated speed (:func:`collector_model.studies.ranges.search_range`).
    engine_speed_step_rpm : float, default 1
        Resolution of the search [rpm].
    limits : OperatingLimits, optional
        Only points meeting these limits (minimum flow, load margin, no stall risk, stall margin) are candidates.
    tie_tolerance : float, default 0
        Take the lowest engine speed whose fuel rate is within this fraction of the minimum [-]
        (0: the exact minimum; see :data:`CURVE_TIE_TOLERANCE`).
    droop : GovernorDroop, optional
        The governor's droop; needed by a stall margin in ``limits``
        (:func:`~collector_model.studies.stall_limit.stall_safe_allowed`).
    dynamics : EngineDynamics, optional
        Dynamic constants of the stall margin's jam runs (default: the calibration's).

    Returns
    -------
    pandas.DataFrame
        One row per travel speed; ``feasible`` is False (and values NaN) where no engine speed in the
        range can reach the travel speed within full load (and the limits).
    """
    lo, hi = check_engine_speed_range(engine_speed_range_rpm, engine_speed_step_rpm, calibration)
    v = np.atleast_1d(np.asarray(travel_speed_m_per_s, dtype=float))
    check_search_budget(v, (lo, hi), engine_speed_step_rpm)
    speeds = np.arange(lo, hi + 1e-9, engine_speed_step_rpm)
    sim = simulate_at_travel_speed(speeds[None, :], v[:, None], calibration, scenario)
    allowed = limited_points(sim, v, limits, calibration, droop, scenario, dynamics, tie_tolerance)
    return optimum_table(sim, v, allowed=allowed, tie_tolerance=tie_tolerance)


def limited_points(sim, travel_speed_m_per_s, limits, calibration, droop=None, scenario=None, dynamics=None,
                   tie_tolerance=0.0, set_engine_speed_rpm=None):
    """The candidates of a (travel speed x engine speed) search that meet ``limits`` (None: no limits, None back),
    a stall margin among them by :func:`~collector_model.studies.stall_limit.stall_safe_allowed` (its jam runs
    integrated in calls within the budget of values); ``set_engine_speed_rpm``: the lever settings of a search over
    them [rpm]."""
    if limits is None:
        return None
    allowed = allowed_points(sim, limits)
    if limits.min_stall_margin_s > 0:
        allowed = stall_safe_allowed(sim, travel_speed_m_per_s, allowed, limits.min_stall_margin_s, calibration, droop,
                                     scenario, dynamics, tie_tolerance, set_engine_speed_rpm)
    return allowed


def fuel_optimal_set_speed(travel_speed_m_per_s, calibration, droop, scenario=None,
                           set_speed_range_rpm=None, set_speed_step_rpm=1.0, limits=None, dynamics=None):
    """Lever setting (and the actual speed it gives) that minimises fuel at each travel speed.

    Parameters as :func:`fuel_optimal_operation` plus the governor ``droop``
    (:class:`~collector_model.model.governor.GovernorDroop`), with lever settings [rpm] in place of actual
    engine speeds; the result gains ``set_engine_speed_rpm``. ``limits`` (OperatingLimits, e.g. the conveyors'
    minimum flow) hold at the actual, drooped speed, as there; a stall margin among them is a jam run at each
    candidate's own lever setting (``dynamics`` as there).
    """
    lo, hi = check_engine_speed_range(set_speed_range_rpm, set_speed_step_rpm, calibration)
    v = np.atleast_1d(np.asarray(travel_speed_m_per_s, dtype=float))
    check_search_budget(v, (lo, hi), set_speed_step_rpm)
    settings = np.arange(lo, hi + 1e-9, set_speed_step_rpm)[None, :]
    sim = governor.simulate_at_set_speed_and_travel_speed(settings, v[:, None], calibration, droop, scenario)
    allowed = limited_points(sim, v, limits, calibration, droop, scenario, dynamics, set_engine_speed_rpm=settings)
    return optimum_table(sim, v, extra={"set_engine_speed_rpm": settings}, allowed=allowed)


def map_travel_speeds(result, n_points=101):
    """``n_points`` travel speeds [m/s] spanning those a simulated map reaches, for its optimum curve.

    The slowest is 1/200 of the fastest (never 0, where fuel per distance is undefined).
    """
    v = np.asarray(result.travel_speed_m_per_s, dtype=float)
    v_max = float(np.nanmax(v)) if np.isfinite(v).any() else 0.0
    if not v_max > 0:
        raise InfeasibleRequestError("the map reaches no travel speed above 0", expected="displacements above 0")
    return np.linspace(max(float(np.nanmin(v)), v_max / 200.0), v_max, n_points)


def map_optimal_curve(result, calibration, scenario=None, engine_speed_range_rpm=None, n_points=101, limits=None,
                      droop=None):
    """Fuel-optimal operation at the :func:`map_travel_speeds` of a simulated map, near-ties to the lowest speed.

    Uses :data:`CURVE_TIE_TOLERANCE`, so the curve drawn on a map does not jump between local minima
    of a nearly flat fuel rate; :func:`fuel_optimal_operation` alone gives the exact minimum. ``limits``
    (OperatingLimits, e.g. the conveyors' minimum flow or a stall margin) and ``droop`` as there.
    """
    return fuel_optimal_operation(map_travel_speeds(result, n_points), calibration, scenario, engine_speed_range_rpm,
                                  limits=limits, tie_tolerance=CURVE_TIE_TOLERANCE, droop=droop)


def check_engine_speed_range(engine_speed_range_rpm, engine_speed_step_rpm, calibration):
    """``(start, stop)`` of a search [rpm], the calibration's :func:`~collector_model.studies.ranges.search_range`
    when None; raises InputError unless ``0 < start <= stop`` and ``step > 0``."""
    lo, hi = engine_speed_range_rpm if engine_speed_range_rpm is not None else ranges.search_range(calibration)[0]
    if not (np.isfinite([lo, hi, engine_speed_step_rpm]).all() and hi >= lo > 0 and engine_speed_step_rpm > 0):
        raise InputError(f"engine speed range {lo}-{hi} rpm with step {engine_speed_step_rpm} is not usable",
                         column="engine_speed_rpm", expected="0 < start <= stop and step > 0")
    return lo, hi


def check_search_budget(travel_speed_m_per_s, engine_speed_range_rpm, engine_speed_step_rpm, what="the optimum search",
                        option="the travel speeds or the engine speed range and step (--engine-speed)"):
    """Refuse a search too large before it allocates: it simulates every travel speed at every engine speed of
    the range at once (:func:`~collector_model.budget.check_budget`); ``what`` and ``option`` name it in the message."""
    lo, hi = engine_speed_range_rpm
    with np.errstate(over="ignore", invalid="ignore"):
        n_speeds = np.floor((hi - lo) / engine_speed_step_rpm) + 1
    check_budget(what, option, np.size(travel_speed_m_per_s) * n_speeds)


def optimum_table(sim, travel_speed_m_per_s, extra=None, allowed=None, tie_tolerance=0.0):
    """Lowest-fuel feasible point of each row of a (travel speed x engine speed) simulation.

    Parameters
    ----------
    sim : SimulationResult
        Shape ``(n_travel, n_speed)``.
    travel_speed_m_per_s : ndarray
        The travel speed of each row [m/s].
    extra : dict, optional
        Further ``name: array`` of the simulation's shape to report at the optimum.
    allowed : ndarray of bool, optional
        Candidate points (default: the feasible ones).
    tie_tolerance : float, default 0
        Take the first column (lowest engine speed) within this fraction of each row's minimum fuel [-].
    """
    v = travel_speed_m_per_s
    fuel = np.where(sim.feasible if allowed is None else allowed, sim.fuel_rate_kg_per_h, np.inf)
    best = np.argmin(fuel, axis=1)
    if tie_tolerance > 0:
        lowest = fuel[np.arange(v.size), best]
        near = fuel <= (lowest * (1.0 + tie_tolerance))[:, None]
        best = np.where(np.isfinite(lowest), np.argmax(near, axis=1), best)
    rows = np.arange(v.size)
    ok = np.isfinite(fuel[rows, best])
    pick = lambda a: np.where(ok, np.broadcast_to(a, fuel.shape)[rows, best], np.nan)  # noqa: E731
    table = {"travel_speed_m_per_s": v, **{k: pick(a) for k, a in (extra or {}).items()}}
    for name in ("engine_speed_rpm", "displacement_ratio", "fuel_rate_kg_per_h", "engine_power_kw", "sfc_g_per_kwh",
                 "load_factor"):
        table[name] = pick(getattr(sim, name))
    table["feasible"] = ok
    table["at_search_limit"] = at_search_limit(best, fuel.shape[1], table["displacement_ratio"]) & ok
    return pd.DataFrame(table)


def at_search_limit(best_index, n_searched, displacement_ratio):
    """Whether an optimum sits on a bound of its search: the first or last engine speed (or lever setting)
    of a search over more than one, or full HST displacement.

    Parameters
    ----------
    best_index : ndarray of int
        Index of the optimum along the searched speeds.
    n_searched : int
        Number of speeds searched.
    displacement_ratio : ndarray
        HST displacement at the optimum [-] (NaN where infeasible).
    """
    edge = ((best_index == 0) | (best_index == n_searched - 1)) if n_searched > 1 else np.zeros(np.shape(best_index), bool)
    return edge | (np.nan_to_num(np.asarray(displacement_ratio, dtype=float)) >= 1.0 - 1e-9)


@dataclass(frozen=True)
class RegressionSummary:
    """Multiple linear regression of map responses on engine speed and travel speed.

    Attributes
    ----------
    coefficients : pandas.DataFrame
        Per response and term: coefficient, std_error, standardised_beta, t, p.
    models : pandas.DataFrame
        Per response: n, r, r2, adjusted_r2, F, p_F.
    """

    coefficients: pd.DataFrame
    models: pd.DataFrame


MAP_RESPONSES = ("engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh")
MAP_PREDICTORS = ("engine_speed_rpm", "travel_speed_m_per_s")


def _estimable_terms(X):
    """Which predictor columns a regression can estimate: those with spread that no earlier column and the
    intercept already explain (on one displacement, travel speed is proportional to engine speed)."""
    scaled = (X - X.mean(axis=0)) / np.maximum(np.abs(X).max(axis=0), 1e-300)
    keep, kept = [], np.ones((X.shape[0], 1))
    for j in range(X.shape[1]):
        trial = np.column_stack([kept, scaled[:, j]])
        ok = np.linalg.matrix_rank(trial, tol=1e-9 * np.sqrt(X.shape[0])) == trial.shape[1]
        keep.append(bool(ok))
        kept = trial if ok else kept
    return np.array(keep, dtype=bool)


def map_regression_summary(result, responses=MAP_RESPONSES, predictors=MAP_PREDICTORS):
    """Regress each response on the predictors over the feasible points of a simulated map.

    Parameters
    ----------
    result : SimulationResult
        A simulated map.
    responses, predictors : sequence of str
        Attribute names of ``result``.
    """
    ok = np.ravel(result.feasible)
    if ok.sum() < len(predictors) + 2:
        raise InfeasibleRequestError(f"the map has {int(ok.sum())} feasible points, too few for a regression",
                                     expected="a map with more feasible operating points")
    X_all = np.column_stack([np.ravel(getattr(result, p))[ok] for p in predictors])
    estimable = _estimable_terms(X_all)
    X = X_all[:, estimable]
    design = np.column_stack([np.ones(X.shape[0]), X])
    n, k = design.shape
    xtx_inv = np.linalg.pinv(design.T @ design)
    coef_rows, model_rows = [], []
    for resp in responses:
        y = np.ravel(getattr(result, resp))[ok]
        beta = xtx_inv @ design.T @ y
        resid = y - design @ beta
        ss_res = float(resid @ resid)
        dof = n - k
        sigma2 = ss_res / dof
        se = np.sqrt(np.maximum(np.diag(xtx_inv) * sigma2, 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = beta / se
            std_beta = np.r_[np.nan, beta[1:] * X.std(axis=0, ddof=1) / y.std(ddof=1)]
        p = 2 * special.stdtr(dof, -np.abs(t))  # two-sided, as scipy.stats.t.sf computes it (without its import)
        r2 = fit_metrics(y, design @ beta)["r2_cod"]
        # a constant response has r2 = NaN: its F is undefined, not infinite
        f_stat = (r2 / (k - 1)) / ((1 - r2) / dof) if r2 < 1 else (np.inf if r2 >= 1 else np.nan)
        used = iter(range(k))
        for term, term_estimable in zip(("intercept", *predictors), (True, *estimable), strict=True):
            i = next(used) if term_estimable else None
            row = {"coefficient": np.nan, "std_error": np.nan, "standardised_beta": np.nan, "t": np.nan, "p": np.nan}
            if i is not None:
                row = {"coefficient": beta[i], "std_error": se[i], "standardised_beta": std_beta[i], "t": t[i], "p": p[i]}
            coef_rows.append({"response": resp, "term": term, **row, "estimable": term_estimable})
        model_rows.append({"response": resp, "n": n, "r": np.sqrt(max(r2, 0)), "r2": r2,
                           "adjusted_r2": 1 - (1 - r2) * (n - 1) / dof, "F": f_stat,
                           "p_F": special.fdtrc(k - 1, dof, f_stat)})  # as scipy.stats.f.sf
    return RegressionSummary(pd.DataFrame(coef_rows), pd.DataFrame(model_rows))


__all__ = ["MAP_AXES", "Scenario", "fuel_optimal_operation", "map_regression_summary", "parse_range", "simulate_map",
           "simulate_travel_speed_map"]


def hst_tail_sensitivity(calibration, travel_speed_m_per_s, drops_pct_per_10pct=(0.0, 2.5, 5.0, 10.0, 20.0),
                         engine_speed_range_rpm=None, engine_speed_step_rpm=10.0):
    """Driving-only fuel-optimal operation for each assumed fall of the HST efficiency above 80 % displacement.

    Parameters
    ----------
    calibration : Calibration
    travel_speed_m_per_s : array_like
        [m/s]
    drops_pct_per_10pct : sequence of float
        Tails tried (:func:`~collector_model.model.driving.hst_curve_with_tail`) [% of peak per 0.1 displacement].
    engine_speed_range_rpm : (float, float), optional
        Default: as :func:`fuel_optimal_operation`.
    engine_speed_step_rpm : float

    Returns
    -------
    pandas.DataFrame
        :func:`fuel_optimal_operation` rows with ``hst_tail_drop_pct_per_10pct`` and ``displacement_pct``.
    """
    frames = []
    for drop in drops_pct_per_10pct:
        sc = Scenario(name=f"driving only, tail {drop:g}", driving_only=True, hst_tail_drop_pct_per_10pct=float(drop))
        opt = fuel_optimal_operation(travel_speed_m_per_s, calibration, sc, engine_speed_range_rpm, engine_speed_step_rpm)
        frames.append(opt.assign(hst_tail_drop_pct_per_10pct=float(drop), displacement_pct=100 * opt["displacement_ratio"]))
    table = pd.concat(frames, ignore_index=True)
    first = ["hst_tail_drop_pct_per_10pct", "travel_speed_m_per_s", "engine_speed_rpm", "displacement_pct"]
    return table[[*first, *(c for c in table.columns if c not in first and c != "displacement_ratio")]]

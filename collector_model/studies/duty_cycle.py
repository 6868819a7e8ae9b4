"""Duty cycles: the quasi-static model evaluated along a time series, fuel integrated over a pass."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy.integrate import trapezoid

from collector_model.budget import check_budget
from collector_model.errors import InputError
from collector_model.model.simulation import simulate_at_travel_speed

SEGMENT_COLUMNS = ("engine_speed_rpm", "travel_speed_m_per_s", "duration_s")


@dataclass(frozen=True)
class DutyCycleResult:
    """Fuel over a duty cycle.

    Attributes
    ----------
    samples : pandas.DataFrame
        Time, inputs and simulated quantities at each sample (or segment).
    duration_s, distance_m : float
    simulated_fuel_kg : float
        Integrated simulated fuel [kg].
    measured_fuel_kg : float or None
        Integrated logged fuel [kg], when a measured fuel rate was given.
    infeasible_time_s : float
        Time spent at infeasible points (over full load, outside ranges) [s]; their fuel is
        still integrated at the model's value and should be read with care.
    """

    samples: pd.DataFrame
    duration_s: float
    distance_m: float
    simulated_fuel_kg: float
    measured_fuel_kg: float | None
    infeasible_time_s: float

    @property
    def fuel_error_pct(self):
        """Simulated minus measured fuel over the pass [% of measured]."""
        if not self.measured_fuel_kg:
            return None
        return 100 * (self.simulated_fuel_kg - self.measured_fuel_kg) / self.measured_fuel_kg


def evaluate_duty_cycle(time_s, engine_speed_rpm, travel_speed_m_per_s, calibration, scenario=None,
                        pump_pressure_bar=None, measured_fuel_rate_kg_per_h=None, sprocket_torque_nm=None):
    """Evaluate the model at every sample of a time series and integrate fuel (trapezoidal rule).

    Parameters
    ----------
    time_s : array_like
        Strictly increasing sample times [s].
    engine_speed_rpm : array_like
        Engine speed at each sample [rpm].
    travel_speed_m_per_s : array_like
        Travel speed at each sample [m/s].
    calibration : Calibration
    scenario : Scenario, optional
    pump_pressure_bar : array_like, optional
        Pump pressure at each sample [bar]; the calibration's representative pressure when None.
    measured_fuel_rate_kg_per_h : array_like, optional
        Logged fuel rate for comparison [kg/h].
    sprocket_torque_nm : array_like, optional
        Total sprocket torque at each sample [N m]; the calibration's representative torque when None.

    Returns
    -------
    DutyCycleResult
    """
    t = np.asarray(time_s, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
        raise InputError("duty-cycle time must hold two or more strictly increasing finite values", column="time_s")
    load = {k: np.asarray(v, dtype=float) for k, v in (("pump_pressure_bar", pump_pressure_bar),
                                                         ("sprocket_torque_nm", sprocket_torque_nm)) if v is not None}
    cal = replace(calibration, **load) if load else calibration
    v = np.asarray(travel_speed_m_per_s, dtype=float)
    sim = simulate_at_travel_speed(np.asarray(engine_speed_rpm, dtype=float), v, cal, scenario)
    frame = sim.to_frame()
    frame.insert(0, "time_s", t)
    fuel_sim = trapezoid(sim.fuel_rate_kg_per_h, t) / 3600
    fuel_meas = None
    if measured_fuel_rate_kg_per_h is not None:
        m = np.asarray(measured_fuel_rate_kg_per_h, dtype=float)
        frame["measured_fuel_rate_kg_per_h"] = m
        fuel_meas = float(trapezoid(m, t) / 3600)
    infeasible_time = trapezoid((~np.asarray(sim.feasible)).astype(float), t)
    return DutyCycleResult(frame, float(t[-1] - t[0]), float(trapezoid(v, t)), float(fuel_sim), fuel_meas,
                           float(infeasible_time))


def evaluate_segments(segments, calibration, scenario=None):
    """Evaluate a sequence of steady operating segments and sum their fuel.

    Parameters
    ----------
    segments : pandas.DataFrame
        Columns ``engine_speed_rpm`` [rpm], ``travel_speed_m_per_s`` [m/s], ``duration_s`` [s] and,
        optionally, ``pump_pressure_bar`` [bar].
    calibration : Calibration
    scenario : Scenario, optional

    Returns
    -------
    DutyCycleResult
        ``samples`` has one row per segment with its ``fuel_kg``.
    """
    missing = [c for c in SEGMENT_COLUMNS if c not in segments]
    if missing:
        raise InputError(f"duty-cycle segments lack {', '.join(missing)}", expected=", ".join(SEGMENT_COLUMNS))
    seg = segments.reset_index(drop=True)
    if seg.empty:
        raise InputError("the segment table has no rows", expected="one row per segment below the header")
    for c in (*SEGMENT_COLUMNS, *(["pump_pressure_bar"] if "pump_pressure_bar" in seg else [])):
        booleans = seg[c].map(lambda v: isinstance(v, (bool, np.bool_))).to_numpy(bool)
        if booleans.any():  # pandas reads True as 1: a 1 rpm segment nobody meant
            raise InputError("a true/false cell in a numeric column", column=c, row=(np.flatnonzero(booleans) + 1).tolist(),
                             expected=f"{c} as a number")
        values = pd.to_numeric(seg[c], errors="coerce").to_numpy(float)
        bad = ~np.isfinite(values) | (values < 0) | ((values == 0) & (c != "travel_speed_m_per_s"))
        if bad.any():
            raise InputError("segment value is not a positive number", column=c,
                             row=(np.flatnonzero(bad) + 1).tolist(), expected=f"{c} > 0")
    cal = calibration
    if "pump_pressure_bar" in seg:
        cal = replace(calibration, pump_pressure_bar=seg["pump_pressure_bar"].to_numpy(float))
    duration = seg["duration_s"].to_numpy(float)
    sim = simulate_at_travel_speed(seg["engine_speed_rpm"].to_numpy(float), seg["travel_speed_m_per_s"].to_numpy(float),
                                   cal, scenario)
    frame = sim.to_frame()
    frame.insert(0, "duration_s", duration)
    frame["fuel_kg"] = sim.fuel_rate_kg_per_h * duration / 3600
    return DutyCycleResult(frame, float(duration.sum()), float(np.sum(sim.travel_speed_m_per_s * duration)),
                           float(frame["fuel_kg"].sum()), None, float(duration[~sim.feasible].sum()))


def block_means(time_s, columns, step_s):
    """Means of each column over consecutive ``step_s`` [s] blocks of time (vectorised with bincount).

    Returns the block mean times [s] and a dict of the block mean of each column.
    """
    t = np.asarray(time_s, dtype=float)
    if not step_s > 0:
        raise InputError(f"averaging step {step_s!r} s", expected="a positive step in seconds")
    if t.size:
        with np.errstate(over="ignore"):
            check_budget("the duty cycle", "the averaging step (--step-s)", steps=(t[-1] - t[0]) / step_s + 1)
    block = np.floor((t - t[0]) / step_s).astype(np.int64)
    counts = np.bincount(block)
    keep = counts > 0
    mean = lambda v: (np.bincount(block, weights=np.asarray(v, dtype=float)) / np.maximum(counts, 1))[keep]  # noqa: E731
    return mean(t), {name: mean(v) for name, v in columns.items()}


#: How a log's duty cycle is loaded: ``measured``, the log's own pump pressure and sprocket torque where it has
#: them (the default: a log is one pass, not the article's summary of many); ``representative``, the calibration's.
LOG_LOADS = ("measured", "representative")


def evaluate_log_duty_cycle(filtered, calibration, scenario=None, step_s=1.0, load="measured"):
    """Evaluate the model along a processed field log and compare its fuel with the logged fuel.

    The filtered channels are averaged over ``step_s`` blocks first (the model is quasi-static; at
    300 Hz a pass would be millions of points). With ``load="measured"`` the log's pump pressure and
    total sprocket torque are used where it has them; ``"representative"`` uses the calibration's one
    pressure and torque throughout, as the article's validation does.

    Parameters
    ----------
    filtered : collector_model.fieldlogs.FilteredLog
        From :func:`collector_model.fieldlogs.filter_log`.
    calibration : Calibration
    scenario : Scenario, optional
    step_s : float, default 1
        Averaging step [s].
    load : {"measured", "representative"}

    Returns
    -------
    DutyCycleResult
    """
    if load not in LOG_LOADS:
        raise InputError(f"unknown load '{load}'", expected=" or ".join(LOG_LOADS))
    data = filtered.data
    missing = [c for c in ("engine_speed_rpm", "travel_speed_m_per_s") if c not in data]
    if missing:
        raise InputError(f"the log has no {' or '.join(missing)}", expected="engine speed and travel speed channels")
    wanted = ["engine_speed_rpm", "travel_speed_m_per_s", "fuel_rate_kg_per_h",
              *(("pump_pressure_bar", "sprocket_torque_nm") if load == "measured" else ())]
    t, means = block_means(data["time_s"], {c: data[c] for c in wanted if c in data}, step_s)
    if t.size < 2:
        raise InputError("the log is shorter than two averaging steps", expected=f"a log longer than {2 * step_s:g} s")
    return evaluate_duty_cycle(t, means["engine_speed_rpm"], means["travel_speed_m_per_s"], calibration, scenario,
                               pump_pressure_bar=means.get("pump_pressure_bar"),
                               measured_fuel_rate_kg_per_h=means.get("fuel_rate_kg_per_h"),
                               sprocket_torque_nm=means.get("sprocket_torque_nm"))

"""Rotating inertia and governor lag identified from the engine-speed response around pressure spikes in raw logs.

A pressure spike (a stone jam: the pump at or near relief for a fraction of a second) is a step of load torque
the log measures; the engine speed's sag and recovery around it carry the inertia and the governor's lag. Every
spike window is replayed through the dynamic model with the measured pressure, sprocket torque and HST
displacement (all windows at once, as runs of one vectorised integration), the model's speed seen through the
log's own sensor (held between the photodetector's updates), and the two constants fitted by least squares.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from collector_model.errors import InputError
from collector_model.metrics import fit_metrics
from collector_model.model import driving
from collector_model.model import dynamics as dyn
from collector_model.model.integration import simulate_transient
from collector_model.model.transient_inputs import LoadProgram, LoggedSeries

#: A spike: pump pressure this far above its running median [bar] ...
SPIKE_RISE_BAR = 25.0
#: ... for at least this long [s].
SPIKE_MIN_S = 0.05
#: Window replayed around each spike: before its start and after its end [s].
WINDOW_BEFORE_S, WINDOW_AFTER_S = 0.5, 1.5
#: The log channels the dynamics are fitted from (a log's other channels are not read for the fit).
FITTED_CHANNELS = ("time_s", "engine_speed_rpm", "pump_pressure_bar", "sprocket_torque_left_nm",
                   "sprocket_torque_right_nm", "travel_speed_m_per_s")


@dataclass(frozen=True, eq=False)
class DynamicsFit:
    """Identified dynamic constants.

    Attributes
    ----------
    rotating_inertia_kg_m2 : float
        [kg m2]
    governor_time_constant_s : float
        [s]
    r2 : float
        Coefficient of determination of the replayed engine speeds on the measured ones over the windows [-].
    rmse : float
        Root-mean-square residual of the engine speed over the windows [rpm].
    n : int
        Number of speed samples fitted.
    windows : pandas.DataFrame
        One row per spike used: ``start_s``, ``end_s``, ``set_engine_speed_rpm``, ``sag_rpm`` (measured).
    """

    rotating_inertia_kg_m2: float
    governor_time_constant_s: float
    r2: float
    rmse: float
    n: int
    windows: pd.DataFrame

    def dynamics(self, calibration):
        """:class:`~collector_model.model.dynamics.EngineDynamics` with these constants (the lowest stable speed as
        :func:`~collector_model.model.dynamics.engine_dynamics` gives it)."""
        return dyn.engine_dynamics(calibration, self.rotating_inertia_kg_m2, self.governor_time_constant_s)


def pressure_spikes(time_s, pump_pressure_bar, rise_bar=SPIKE_RISE_BAR, min_s=SPIKE_MIN_S, median_s=3.0):
    """``(start_s, end_s)`` arrays of the pressure spikes of a log: pressure above its running median by ``rise_bar``
    [bar] for at least ``min_s`` [s] (the median over ``median_s`` [s] follows the working pressure, not the spikes)."""
    t = np.asarray(time_s, dtype=float)
    p = pd.Series(np.asarray(pump_pressure_bar, dtype=float))
    fs = 1.0 / float(np.median(np.diff(t)))
    base = p.rolling(max(3, int(median_s * fs)), center=True, min_periods=1).median().to_numpy()
    high = np.r_[False, (p.to_numpy() - base) > rise_bar, False]
    edges = np.flatnonzero(np.diff(high.astype(np.int8)))
    starts, ends = edges[0::2], edges[1::2] - 1
    keep = (t[ends] - t[starts]) >= min_s
    return t[starts[keep]], t[ends[keep]]


def _windows(log, starts, ends, fs):
    """Sample index ranges of spike windows that hold one spike each and lie inside the log."""
    t = log["time_s"].to_numpy(dtype=float)
    out = []
    for i, (s, e) in enumerate(zip(starts, ends, strict=True)):
        a, b = s - WINDOW_BEFORE_S, e + WINDOW_AFTER_S
        clash = (i > 0 and ends[i - 1] > a) or (i + 1 < len(starts) and starts[i + 1] < b)
        if a >= t[0] and b <= t[-1] and not clash:
            i0 = int(np.searchsorted(t, a))
            out.append((i0, i0 + int(round((WINDOW_BEFORE_S + WINDOW_AFTER_S) * fs)) + int(round((e - s) * fs)), s, e))
    return out


def fit_engine_dynamics(log, calibration, droop, initial=(0.2, 0.1), max_windows=40):
    """Fit rotating inertia [kg m2] and governor time constant [s] to the engine speed around pressure spikes.

    Parameters
    ----------
    log : pandas.DataFrame
        Raw log with canonical columns (``time_s``, ``engine_speed_rpm``, ``pump_pressure_bar``,
        ``sprocket_torque_left_nm``, ``sprocket_torque_right_nm``, ``travel_speed_m_per_s``), uniformly sampled.
    calibration : Calibration
    droop : GovernorDroop
    initial : (float, float)
        Starting guesses [kg m2], [s].
    max_windows : int
        Most spikes used (the first ones).

    Returns
    -------
    DynamicsFit
    """
    missing = [c for c in FITTED_CHANNELS if c not in log]
    if missing:
        raise InputError("the log lacks channels the dynamics are fitted from", column=", ".join(missing),
                         expected="engine speed, pump pressure, both sprocket torques and travel speed")
    t = log["time_s"].to_numpy(dtype=float)
    fs = 1.0 / float(np.median(np.diff(t)))
    starts, ends = pressure_spikes(t, log["pump_pressure_bar"])
    wins = _windows(log, starts, ends, fs)[:max_windows]
    if not wins:
        raise InputError("no pressure spike with a quiet second before and after it in the log",
                         column="pump_pressure_bar",
                         expected=f"spikes of {SPIKE_RISE_BAR:g} bar or more above the working pressure (stone jams)")
    m = min(b - a for a, b, _s, _e in wins)
    idx = np.stack([np.arange(a, a + m) for a, _b, _s, _e in wins], axis=1)  # (m, windows)
    col = lambda c: log[c].to_numpy(dtype=float)[idx]  # noqa: E731
    speed = col("engine_speed_rpm")
    torque = col("sprocket_torque_left_nm") + col("sprocket_torque_right_nm")
    pre = int(round(WINDOW_BEFORE_S * fs))
    n0 = speed[:pre].mean(axis=0)
    train = dyn.powertrain(calibration, droop)
    x = driving.displacement_ratio_from_travel_speed(col("travel_speed_m_per_s")[:pre].mean(axis=0), n0,
                                                     train.max_travel_speed_m_per_s, train.reference_engine_speed_rpm)
    pressure = col("pump_pressure_bar")
    # the lever that holds the speed measured before the spike under the loads measured there
    t_pump, t_hst = dyn.load_torque(pressure[:pre].mean(axis=0), torque[:pre].mean(axis=0), x, n0, train)
    n_set = n0 + dyn.droop_slope(n0, train.droop) * dyn.shaft_power(t_pump + t_hst, n0)
    for _ in range(20):  # the droop slope is read at the lever, not at the speed
        n_set = n0 + dyn.droop_slope(n_set, train.droop) * dyn.shaft_power(t_pump + t_hst, n0)
    rel = np.arange(m) / fs
    # three candidates side by side (the point and a step in each constant): residuals and their Jacobian
    # come from one vectorised integration
    runs = (3, len(wins))
    series = LoggedSeries(rel, pump_pressure_bar=pressure, sprocket_torque_nm=torque)
    program = LoadProgram(np.broadcast_to(n_set, runs), x, series=series)
    # the photodetector updates once a revolution: the model is read where the measured value changes
    updates = np.vstack([np.ones((1, speed.shape[1]), bool), np.diff(speed, axis=0) != 0])
    held_index = np.broadcast_to(np.maximum.accumulate(np.where(updates, np.arange(m)[:, None], 0), axis=0)[:, None, :],
                                 (m, *runs))
    delta = 1e-3
    cache = {}

    def evaluate(params):
        key = tuple(params)
        if key not in cache:
            log_j, log_tau = params[0] + np.array([0, delta, 0]), params[1] + np.array([0, 0, delta])
            tr = train.with_dynamics(rotating_inertia_kg_m2=np.exp(log_j)[:, None],
                                     governor_time_constant_s=np.exp(log_tau)[:, None])
            res = simulate_transient(tr, program, rel[-1], 1.0 / fs, engine_speed_rpm=np.broadcast_to(n0, runs))
            r = (np.take_along_axis(res.engine_speed_rpm, held_index, axis=0) - speed[:, None, :])[pre // 2:]
            cache.clear()
            cache[key] = (r[:, 0].ravel(), np.column_stack([(r[:, i] - r[:, 0]).ravel() / delta for i in (1, 2)]))
        return cache[key]

    sol = least_squares(lambda p: evaluate(p)[0], np.log(np.asarray(initial, dtype=float)), jac=lambda p: evaluate(p)[1],
                        xtol=1e-4, ftol=1e-6, bounds=(np.log([1e-3, 1e-3]), np.log([100.0, 5.0])))
    inertia, tau = (float(v) for v in np.exp(sol.x))
    windows = pd.DataFrame({"start_s": [w[2] for w in wins], "end_s": [w[3] for w in wins],
                            "set_engine_speed_rpm": n_set, "sag_rpm": n0 - speed[pre:].min(axis=0)})
    measured = speed[pre // 2:].ravel()  # the samples the residuals are taken at, in their order
    metrics = fit_metrics(measured, measured + sol.fun)
    return DynamicsFit(inertia, tau, metrics["r2_cod"], metrics["rmse"], int(measured.size), windows)

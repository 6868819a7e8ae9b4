"""Raw field logs: fast loading, filters, fuel, steady-window detection and condition summaries.

In the study (article sections 2.4-2.6) every operating condition is a stretch of a 300 Hz log:
rotational speeds are smoothed with a moving average, a Hampel filter removes cavitation spikes
from the fuel supply flow, net fuel is supply minus return flow, and each condition is averaged
once the engine speed has settled after its load-induced drop. This module does the same for any
log an engineer brings, and produces one row per steady window in the layout of the field-test
dataset (:data:`collector_model.inputs.datasets.FIELD_TESTS`), ready for
:func:`~collector_model.identify.calibration.calibrate` and :func:`~collector_model.identify.validation.validate`.

Log format
----------
A CSV file (``,``, ``;`` or tab separated, ``.`` or ``,`` decimals, one header row, one record
per line) with a time column and channels. Canonical names (units in the names)::

    time_s, engine_speed_rpm, sprocket_speed_left_rpm, sprocket_speed_right_rpm,
    sprocket_torque_left_nm, sprocket_torque_right_nm, pump_pressure_bar, pump_flow_l_per_min,
    fuel_supply_l_per_min, fuel_return_l_per_min, travel_speed_m_per_s [, field, label]

Headers are matched after :func:`~collector_model.inputs.datasets.normalise_header`: the canonical name, a
synonym stem (``Engine speed``, ``GPS speed``, ``Fuel in`` ...) alone or followed by a unit
(``Fuel supply (L/h)``, ``Time [ms]``, ``Engine speed [1/min]``); recognised units are converted.
``column_map={canonical: header}`` and ``units={canonical: unit}`` override the matching.
Only ``time_s`` and ``engine_speed_rpm`` are required; :func:`result_availability` says which
results a missing channel makes unavailable.

Time-base policy (documented decisions)
---------------------------------------
* The sampling rate is detected from the median time step (then refined as the mean of the
  steps that are not gaps, which is exact for time stamps rounded to, say, whole milliseconds);
  nothing assumes 300 Hz. Filter windows are given in seconds and converted with that rate.
* Time going backwards is rejected by default (it usually means two recordings were pasted
  together); ``LogSettings(time_order="sort")`` sorts by time instead, with a note.
* Rows repeated exactly (same time stamp, same values) are dropped with a note. The same time
  stamp with different values is always rejected: which sample is right cannot be decided.
* A time step longer than ``gap_factor`` times the median step is a gap. By default
  (``on_gap="split"``) the log is kept, no steady window spans a gap and samples within a filter
  half-width of a gap are not averaged; ``on_gap="reject"`` raises instead.

Every problem with the input raises :class:`~collector_model.errors.InputError` naming the file,
column and (1-based data) row. Nothing here loops over samples in Python.
"""

from __future__ import annotations

import csv
import functools
import re
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage, signal

from collector_model.errors import InputError, is_finite_number
from collector_model.inputs.datasets import DEFAULT_FUEL_DENSITY_KG_PER_L, decode_text, normalise_header, sniff_format
from collector_model.model import driving, engine, hydraulics

# ---------------------------------------------------------------------------------------------
# Channels, synonyms and units
# ---------------------------------------------------------------------------------------------

_TIME_UNITS = {"s": (1.0, ("s", "sec", "secs", "second", "seconds")), "ms": (1e-3, ("ms", "msec")),
               "min": (60.0, ("min",))}
_SPEED_UNITS = {"rpm": (1.0, ("rpm", "1_min", "min_1", "r_min", "rev_min", "u_min")),
                "rad/s": (60.0 / (2.0 * np.pi), ("rad_s", "rad_per_s")),
                "Hz": (60.0, ("hz", "rps", "rev_s", "1_s"))}
_TORQUE_UNITS = {"N m": (1.0, ("nm", "n_m")), "kN m": (1000.0, ("knm", "kn_m"))}
_PRESSURE_UNITS = {"bar": (1.0, ("bar",)), "MPa": (10.0, ("mpa",)), "kPa": (0.01, ("kpa",)),
                   "psi": (0.0689475729, ("psi",))}
_FLOW_UNITS = {"L/min": (1.0, ("l_per_min", "l_min", "lpm", "lmin")), "L/h": (1.0 / 60.0, ("l_per_h", "l_h", "lph")),
               "mL/min": (1e-3, ("ml_min", "ml_per_min"))}
_TRAVEL_UNITS = {"m/s": (1.0, ("m_per_s", "m_s", "mps")), "km/h": (1.0 / 3.6, ("km_h", "kmh", "kph", "km_per_h"))}


@dataclass(frozen=True)
class LogChannel:
    """One channel of a raw log.

    Attributes
    ----------
    name : str
        Canonical name, unit in the name.
    description : str
        What it holds, with its unit.
    stems : tuple of str
        Normalised header stems that match, alone or followed by a unit of ``units``.
    units : dict
        ``{unit label: (multiplier to the canonical unit, normalised header suffixes)}``; the
        first entry is the canonical unit.
    numeric : bool
        False for the text channels ``field`` and ``label``.
    """

    name: str
    description: str
    stems: tuple
    units: dict = field(default_factory=dict)
    numeric: bool = True

    @property
    def unit(self):
        """Canonical unit label ('' for text)."""
        return next(iter(self.units), "")


LOG_CHANNELS = {c.name: c for c in (
    LogChannel("time_s", "time [s]", ("time", "t", "timestamp", "time_stamp", "elapsed_time", "zeit"), _TIME_UNITS),
    LogChannel("engine_speed_rpm", "engine speed (photodetector) [rpm]",
               ("engine_speed", "engine_rpm", "engine_revolutions", "n_engine", "n_e", "rpm_engine"), _SPEED_UNITS),
    LogChannel("sprocket_speed_left_rpm", "left sprocket speed (encoder) [rpm]",
               ("sprocket_speed_left", "left_sprocket_speed", "sprocket_speed_l", "left_sprocket", "n_sprocket_left",
                "encoder_left"), _SPEED_UNITS),
    LogChannel("sprocket_speed_right_rpm", "right sprocket speed (encoder) [rpm]",
               ("sprocket_speed_right", "right_sprocket_speed", "sprocket_speed_r", "right_sprocket", "n_sprocket_right",
                "encoder_right"), _SPEED_UNITS),
    LogChannel("sprocket_torque_left_nm", "left sprocket torque [N m]",
               ("sprocket_torque_left", "left_sprocket_torque", "sprocket_torque_l", "left_sprocket", "torque_left",
                "left_torque"), _TORQUE_UNITS),
    LogChannel("sprocket_torque_right_nm", "right sprocket torque [N m]",
               ("sprocket_torque_right", "right_sprocket_torque", "sprocket_torque_r", "right_sprocket", "torque_right",
                "right_torque"), _TORQUE_UNITS),
    LogChannel("pump_pressure_bar", "pump (supply line) pressure [bar]",
               ("pump_pressure", "pressure", "p_pump", "hydraulic_pressure", "supply_pressure"), _PRESSURE_UNITS),
    LogChannel("pump_flow_l_per_min", "pump flow [L/min]",
               ("pump_flow", "pump_flow_rate", "flow", "flow_rate", "hydraulic_flow", "q_pump"), _FLOW_UNITS),
    LogChannel("fuel_supply_l_per_min", "fuel flow in the supply line to the injection pump [L/min]",
               ("fuel_supply", "fuel_supply_flow", "fuel_in", "fuel_feed", "fuel_delivery", "supply_fuel"), _FLOW_UNITS),
    LogChannel("fuel_return_l_per_min", "fuel flow in the return line from the injectors [L/min]",
               ("fuel_return", "fuel_return_flow", "fuel_out", "return_fuel"), _FLOW_UNITS),
    LogChannel("travel_speed_m_per_s", "travel speed (GPS) [m/s]",
               ("travel_speed", "gps_speed", "ground_speed", "vehicle_speed", "speed", "v"), _TRAVEL_UNITS),
    LogChannel("field", "field or site label (text)", ("field", "site", "field_id"), numeric=False),
    LogChannel("label", "condition label or marker (text)", ("label", "condition", "marker", "comment"), numeric=False),
)}

#: Channels a log must have.
REQUIRED_CHANNELS = ("time_s", "engine_speed_rpm")

#: Columns of a log summary shared with the field-test dataset, in its order.
SUMMARY_COLUMNS = ("field", "engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                   "sprocket_torque_nm", "sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw",
                   "fuel_rate_kg_per_h", "engine_power_kw")

#: Summary columns the field-test dataset requires (calibration and validation need them all).
FIELD_REQUIRED = ("engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                  "sprocket_torque_nm", "sprocket_speed_rpm", "hydraulic_power_kw", "driving_power_kw",
                  "fuel_rate_kg_per_h", "engine_power_kw")


def result_availability(channels):
    """Which summary results a set of log channels supports, and why not.

    Parameters
    ----------
    channels : iterable of str
        Canonical channel names present in a log.

    Returns
    -------
    dict
        ``{result column: None}`` when available, else ``{result column: reason text}``.
        Travel speed is derived from the sprocket speeds when there is no GPS channel and the
        sprocket speed from the travel speed when there is no encoder (track slip ignored).
    """
    c = set(channels)
    speed_l, speed_r = "sprocket_speed_left_rpm" in c, "sprocket_speed_right_rpm" in c
    has_v = "travel_speed_m_per_s" in c or speed_l or speed_r
    has_nd = speed_l or speed_r or "travel_speed_m_per_s" in c
    torque = {"sprocket_torque_left_nm", "sprocket_torque_right_nm"} <= c
    fuel = {"fuel_supply_l_per_min", "fuel_return_l_per_min"} <= c

    def need(ok, text):
        return None if ok else text

    no_torque = ("needs both sprocket_torque_left_nm and sprocket_torque_right_nm (the total is the sum of the sides)"
                 if torque is False else None)
    missing_fuel = [n for n in ("fuel_supply_l_per_min", "fuel_return_l_per_min") if n not in c]
    no_fuel = f"needs {' and '.join(missing_fuel)} (net fuel = supply - return)" if missing_fuel else None
    return {
        "engine_speed_rpm": need("engine_speed_rpm" in c, "needs engine_speed_rpm"),
        "travel_speed_m_per_s": need(has_v, "needs travel_speed_m_per_s or a sprocket speed"),
        "pump_pressure_bar": need("pump_pressure_bar" in c, "needs pump_pressure_bar"),
        "pump_flow_l_per_min": need("pump_flow_l_per_min" in c, "needs pump_flow_l_per_min"),
        "sprocket_torque_nm": no_torque,
        "sprocket_speed_rpm": need(has_nd, "needs a sprocket speed or travel_speed_m_per_s"),
        "hydraulic_power_kw": need({"pump_pressure_bar", "pump_flow_l_per_min"} <= c,
                                   "needs pump_pressure_bar and pump_flow_l_per_min"),
        "driving_power_kw": need(torque and has_nd, no_torque or "needs a sprocket speed or travel_speed_m_per_s"),
        "fuel_rate_kg_per_h": need(fuel, no_fuel),
        "engine_power_kw": need(fuel, (no_fuel or "") + " (engine power comes from fuel via the Willans line)"),
    }


# ---------------------------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LogSettings:
    """Every adjustable parameter of log loading, filtering and steady-window detection.

    Attributes
    ----------
    time_order : {"strict", "sort"}
        ``strict`` rejects time stamps that go backwards; ``sort`` sorts rows by time (note).
    on_gap : {"split", "reject"}
        ``split`` keeps a log with gaps (no window spans one); ``reject`` raises.
    gap_factor : float, default 1.5
        A time step longer than this many median steps is a gap [-].
    expected_sampling_rate_hz : float or None
        When given, a log whose detected rate differs by more than ``rate_tolerance`` is rejected [Hz].
    rate_tolerance : float, default 0.02
        Relative tolerance on ``expected_sampling_rate_hz`` [-].
    speed_smoothing_s : float, default 0.5
        Centred moving-average window of engine and sprocket speeds [s].
    travel_smoothing_s : float, default 1.0
        Centred moving-average window of travel speed; smooths the GPS update steps [s].
    hampel_window_s : float, default 0.3
        Full window of the Hampel filter on the fuel supply flow [s] (91 samples at 300 Hz);
        spikes shorter than half of it are removed.
    hampel_n_sigmas : float, default 8.0
        Hampel threshold in scaled MADs [-]. With the window, chosen on the synthetic logs at the
        sensor noise of article Table 3: precision and recall above 0.99 on injected cavitation
        spikes, no sample flagged in a log without spikes (3 MADs flags about 0.3 % of clean noise).
    hampel_scale : float, default 1.4826
        MAD-to-standard-deviation factor of the Hampel filter (Gaussian consistency) [-].
    engine_speed_tolerance_rpm : float, default 30
        Steady: smoothed engine speed stays within +/- this of its mid-range for ``min_duration_s`` [rpm].
    travel_speed_tolerance_m_per_s : float, default 0.03
        Steady: smoothed travel speed stays within +/- this [m/s].
    min_duration_s : float, default 20
        Shortest steady window kept, after the settling transient is removed [s].
    min_travel_speed_m_per_s : float or None, default 0.03
        Windows must be moving at least this fast (stationary stretches are no field
        condition); None keeps stationary windows [m/s].
    settle_engine_speed_rpm : float, default 10
        Settling band: a window starts once the smoothed engine speed has entered, and stays in,
        +/- max(this, 4 standard deviations) around the window's settled (median) value, and ends
        where it first leaves it again [rpm].
    settle_travel_speed_m_per_s : float, default 0.01
        The same band for travel speed [m/s].
    settle_persistence_s : float, default 1.0
        Only departures from the settling band lasting at least this long count (shorter ones
        are noise of the smoothed signal) [s].
    edge_guard_s : float, default 0.5
        Trimmed off both ends of a window after the settling band: a gradual change (the lever
        moved back at the end) crosses the band only some time after it began [s].
    """

    time_order: str = "strict"
    on_gap: str = "split"
    gap_factor: float = 1.5
    expected_sampling_rate_hz: float | None = None
    rate_tolerance: float = 0.02
    speed_smoothing_s: float = 0.5
    travel_smoothing_s: float = 1.0
    hampel_window_s: float = 0.3
    hampel_n_sigmas: float = 8.0
    hampel_scale: float = 1.4826
    engine_speed_tolerance_rpm: float = 30.0
    travel_speed_tolerance_m_per_s: float = 0.03
    min_duration_s: float = 20.0
    min_travel_speed_m_per_s: float | None = 0.03
    settle_engine_speed_rpm: float = 10.0
    settle_travel_speed_m_per_s: float = 0.01
    settle_persistence_s: float = 1.0
    edge_guard_s: float = 0.5

    def __post_init__(self):
        if self.time_order not in ("strict", "sort"):
            raise InputError(f"time_order = {self.time_order!r}", column="time_order", expected='"strict" or "sort"')
        if self.on_gap not in ("split", "reject"):
            raise InputError(f"on_gap = {self.on_gap!r}", column="on_gap", expected='"split" or "reject"')
        for f in fields(self):
            if f.name in ("time_order", "on_gap"):
                continue
            v = getattr(self, f.name)
            if v is None and f.name in ("expected_sampling_rate_hz", "min_travel_speed_m_per_s"):
                continue
            ok = is_finite_number(v)
            ok = ok and (v >= 0 if f.name in ("speed_smoothing_s", "travel_smoothing_s", "min_travel_speed_m_per_s",
                                              "edge_guard_s") else v > 0)
            if f.name == "gap_factor":
                ok = ok and v > 1
            if not ok:
                raise InputError(f"log setting {f.name} = {v!r} is not allowed", column=f.name,
                                 expected="a positive finite number" + (" above 1" if f.name == "gap_factor" else ""))


# ---------------------------------------------------------------------------------------------
# Filters
# ---------------------------------------------------------------------------------------------


def window_samples(window_s, sampling_rate_hz):
    """Odd number of samples of a centred window of ``window_s`` seconds: ``2 round(window_s fs / 2) + 1``.

    Parameters
    ----------
    window_s : float
        Window length [s].
    sampling_rate_hz : float
        Sampling rate [Hz].
    """
    return 2 * int(round(float(window_s) * float(sampling_rate_hz) / 2.0)) + 1


def _half_width(window_samples_, window_s, sampling_rate_hz, what):
    if window_samples_ is None:
        if window_s is None or sampling_rate_hz is None:
            raise InputError(f"{what} needs window_samples, or window_s with sampling_rate_hz")
        window_samples_ = window_samples(window_s, sampling_rate_hz)
    w = int(window_samples_)
    if w < 1:
        raise InputError(f"{what} window of {window_samples_} samples", expected="at least 1 sample")
    return w // 2  # an even window is widened by one sample to stay centred


def moving_average(values, window_samples=None, *, window_s=None, sampling_rate_hz=None):
    """Centred moving average; the window shrinks symmetrically-truncated at the ends.

    Sample ``i`` becomes the mean of ``values[max(0, i - h) : min(n, i + h + 1)]`` with
    ``h = window_samples // 2`` (an even window is widened by one sample). Computed from a
    cumulative sum, O(n).

    Parameters
    ----------
    values : array_like
        Signal [any unit].
    window_samples : int, optional
        Window length [samples].
    window_s : float, optional
        Window length [s], instead of ``window_samples``; converted with :func:`window_samples`.
    sampling_rate_hz : float, optional
        Sampling rate for ``window_s`` [Hz].

    Returns
    -------
    numpy.ndarray
        Smoothed signal [same unit].
    """
    x = np.asarray(values, dtype=float)
    h = _half_width(window_samples, window_s, sampling_rate_hz, "moving average")
    n = x.size
    if h == 0 or n == 0:
        return x.copy()
    offset = float(np.mean(x))
    c = np.concatenate(([0.0], np.cumsum(x - offset)))
    i = np.arange(n)
    lo = np.maximum(i - h, 0)
    hi = np.minimum(i + h + 1, n)
    return (c[hi] - c[lo]) / (hi - lo) + offset


def _edge_windows(x, h, idx):
    """Rows of the NaN-padded centred windows of ``x`` at indices ``idx`` (truncated windows)."""
    padded = np.concatenate((np.full(h, np.nan), x, np.full(h, np.nan)))
    return sliding_window_view(padded, 2 * h + 1)[idx]


def _edge_indices(n, h):
    return np.unique(np.concatenate((np.arange(min(h, n)), np.arange(max(n - h, 0), n))))


def rolling_median(values, window_samples=None, *, window_s=None, sampling_rate_hz=None):
    """Centred rolling median (``scipy.ndimage.median_filter``), windows truncated at the ends.

    Parameters
    ----------
    values : array_like
        Signal [any unit].
    window_samples : int, optional
        Window length [samples]; an even window is widened by one sample.
    window_s : float, optional
        Window length [s], instead of ``window_samples``.
    sampling_rate_hz : float, optional
        Sampling rate for ``window_s`` [Hz].

    Returns
    -------
    numpy.ndarray
        Median of each sample's window [same unit]; at the ends the window holds only existing
        samples (an even count takes the mean of the two middle values, like pandas).
    """
    x = np.asarray(values, dtype=float)
    h = _half_width(window_samples, window_s, sampling_rate_hz, "rolling median")
    if h == 0 or x.size == 0:
        return x.copy()
    out = ndimage.median_filter(x, size=2 * h + 1, mode="nearest")
    edges = _edge_indices(x.size, h)
    out[edges] = np.nanmedian(_edge_windows(x, h, edges), axis=1)
    return out


def _rolling_mad(x, med, h, chunk=1 << 15):
    """Exact ``median_j |x_j - med_i|`` over each sample's centred window (truncated at the ends)."""
    n = x.size
    mad = np.empty(n)
    w = 2 * h + 1
    if n >= w:
        view = sliding_window_view(x, w)  # row k is the window centred at k + h
        for start in range(0, view.shape[0], chunk):  # loop over blocks of windows, not samples
            rows = view[start:start + chunk]
            dev = np.abs(rows - med[start + h:start + h + rows.shape[0], None])
            mad[start + h:start + h + rows.shape[0]] = np.partition(dev, h, axis=1)[:, h]
    edges = _edge_indices(n, h)
    mad[edges] = np.nanmedian(np.abs(_edge_windows(x, h, edges) - med[edges, None]), axis=1)
    return mad


def hampel_filter(values, window_samples=None, *, window_s=None, sampling_rate_hz=None, n_sigmas=3.0, scale=1.4826,
                  return_outliers=False):
    """Hampel filter: replace samples far from their rolling median by that median.

    For each sample, ``m`` is the median of its centred window and ``MAD`` the median of
    ``|window - m|``; the sample is an outlier when ``|x - m| > n_sigmas * scale * MAD`` and is
    replaced by ``m``. Windows are truncated at the ends. Runs of outliers shorter than half the
    window are removed; a clean signal whose noise stays within the threshold, or a clean step,
    passes unchanged. Where ``MAD`` is 0 (a locally constant signal) any deviation is an outlier.
    Vectorised: ``scipy.ndimage.median_filter`` for the median and a blocked
    ``numpy.partition`` over a sliding-window view for the exact MAD.

    Parameters
    ----------
    values : array_like
        Signal [any unit].
    window_samples : int, optional
        Full window length [samples] (``2 h + 1``; an even window is widened by one sample).
    window_s : float, optional
        Full window length [s], instead of ``window_samples``.
    sampling_rate_hz : float, optional
        Sampling rate for ``window_s`` [Hz].
    n_sigmas : float, default 3.0
        Threshold in scaled MADs [-].
    scale : float, default 1.4826
        MAD-to-standard-deviation factor (1.4826 for Gaussian noise) [-].
    return_outliers : bool, default False
        Also return the boolean mask of replaced samples.

    Returns
    -------
    numpy.ndarray, or (numpy.ndarray, numpy.ndarray of bool)
        Filtered signal [same unit] (and the outlier mask).
    """
    x = np.asarray(values, dtype=float)
    h = _half_width(window_samples, window_s, sampling_rate_hz, "Hampel filter")
    if not (np.isfinite(n_sigmas) and n_sigmas >= 0 and np.isfinite(scale) and scale > 0):
        raise InputError(f"Hampel threshold n_sigmas={n_sigmas!r}, scale={scale!r}",
                         expected="n_sigmas >= 0 and scale > 0")
    if h == 0 or x.size == 0:
        out = x.copy()
        return (out, np.zeros(x.size, dtype=bool)) if return_outliers else out
    med = rolling_median(x, 2 * h + 1)
    mad = _rolling_mad(x, med, h)
    outliers = np.abs(x - med) > n_sigmas * scale * mad
    out = np.where(outliers, med, x)
    return (out, outliers) if return_outliers else out


def hampel_filter_reference(values, window_samples, n_sigmas=3.0, scale=1.4826):
    """Slow reference Hampel filter with pandas ``rolling(...).apply`` (for tests and benchmarks).

    Same definition as :func:`hampel_filter` (centred windows of ``window_samples`` samples,
    truncated at the ends); one Python call per sample, so only for short signals.

    Parameters
    ----------
    values : array_like
        Signal [any unit].
    window_samples : int
        Odd full window length [samples].
    n_sigmas : float, default 3.0
        [-]
    scale : float, default 1.4826
        [-]
    """
    s = pd.Series(np.asarray(values, dtype=float))
    roll = s.rolling(int(window_samples), center=True, min_periods=1)
    med = roll.median()
    mad = roll.apply(lambda w: np.median(np.abs(w - np.median(w))), raw=True)
    outliers = (s - med).abs() > n_sigmas * scale * mad
    return np.where(outliers, med, s).astype(float)


def fuel_mass_rate(fuel_supply_l_per_min, fuel_return_l_per_min, fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L):
    """Net fuel mass rate ``(supply - return) * 60 * density`` [kg/h].

    Parameters
    ----------
    fuel_supply_l_per_min : array_like
        Flow in the supply line to the injection pump [L/min].
    fuel_return_l_per_min : array_like
        Flow in the return line from the injectors [L/min].
    fuel_density_kg_per_l : float, default 0.835
        Fuel density [kg/L].
    """
    _check_density(fuel_density_kg_per_l)
    net = np.asarray(fuel_supply_l_per_min, dtype=float) - np.asarray(fuel_return_l_per_min, dtype=float)
    return net * 60.0 * fuel_density_kg_per_l


def _check_density(rho, name=None):
    if isinstance(rho, bool) or not isinstance(rho, (int, float, np.floating)) or not 0.5 < rho < 1.2:
        raise InputError(f"fuel density {rho!r} kg/L is implausible", file=name, column="fuel_density_kg_per_l",
                         expected="a density between 0.5 and 1.2 kg/L (diesel: about 0.835)")


# ---------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldLog:
    """A raw log read and checked, in canonical columns and units.

    Attributes
    ----------
    data : pandas.DataFrame
        ``time_s`` and the channels present (float, canonical units), text channels ``field`` /
        ``label`` as categoricals, sorted by time, exact duplicate rows removed.
    name : str
        File name used in messages.
    sampling_rate_hz : float
        Detected from the median time step [Hz].
    mapping : dict
        ``{canonical: header in the file}``.
    units : dict
        ``{canonical: unit the file used}``.
    rows : numpy.ndarray of int
        1-based data row in the file of each sample.
    gaps : numpy.ndarray of int
        Indices ``i`` (into ``data``) where a gap lies between sample ``i - 1`` and ``i``.
    notes : tuple of str
        What was assumed, converted, dropped or ignored.
    """

    data: pd.DataFrame
    name: str
    sampling_rate_hz: float
    mapping: dict
    units: dict
    rows: np.ndarray
    gaps: np.ndarray
    notes: tuple = ()

    @property
    def channels(self):
        """Canonical channels present (numeric and text)."""
        return tuple(c for c in LOG_CHANNELS if c in self.data.columns)

    @property
    def missing(self):
        """Canonical channels absent."""
        return tuple(c for c in LOG_CHANNELS if c not in self.data.columns)

    @property
    def unavailable(self):
        """``{result: reason}`` for summary results this log cannot give."""
        return {k: v for k, v in result_availability(self.channels).items() if v}

    @property
    def duration_s(self):
        """Time from first to last sample [s]."""
        t = self.data["time_s"].to_numpy()
        return float(t[-1] - t[0])


def _source_bytes(source):
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source)
    if hasattr(source, "read"):
        data = source.read()
        return data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        return Path(source).read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=Path(str(source)).name) from None


def _source_name(source, name):
    if name:
        return Path(str(name)).name
    if isinstance(source, (str, Path)):
        return Path(str(source)).name
    return Path(str(getattr(source, "name", "") or "upload")).name


def _header(data, name):
    """Header cells, delimiter, decimal mark, and the byte offset where data rows start."""
    sample = decode_text(data[:65536], name)  # empty / Excel / binary checks; text of the start
    delimiter, decimal = sniff_format(sample)
    end = data.find(b"\n", 0, 1 << 20)
    if end < 0:
        if len(data) >= 1 << 20:
            raise InputError("the header line is too long to be a CSV header", file=name, row=0,
                             expected="one header row naming the columns")
        end = len(data)
    line = sample.splitlines()[0] if sample.strip() else ""
    header = [h.strip() for h in next(csv.reader([line], delimiter=delimiter), [])]
    return header, delimiter, decimal, end + 1


def read_log_header(source, name=None):
    """Header cells of a log (path, bytes or file object) as written, without reading the data rows.

    Raises InputError for an empty, binary or Excel file or one without a header row.
    """
    name = _source_name(source, name)
    data = _source_bytes(source)
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        data = data[:1 << 20].decode("utf-16", errors="ignore").encode("utf-8")
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]
    header = _header(data, name)[0]
    if not any(header):
        raise InputError("the file has no header row", file=name, row=0, expected="a header row naming the columns")
    return header


def _unit_of(normalised, channel):
    for label, (_factor, suffixes) in channel.units.items():
        for suffix in suffixes:
            if normalised == suffix or normalised.endswith("_" + suffix):
                return label
    return None


def match_log_columns(headers, column_map=None, units=None, name=None, require=True):
    """Map canonical log channels to header positions, with the unit of each.

    Parameters
    ----------
    headers : sequence of str
        Header cells as written in the file.
    column_map : dict, optional
        ``{canonical: header}`` overriding the matching; a header of ``None`` or ``""`` leaves
        that channel out.
    units : dict, optional
        ``{canonical: unit label}`` for channels recorded in another unit (labels as in
        ``LOG_CHANNELS[name].units``, e.g. ``"L/h"``, ``"km/h"``, ``"ms"``, ``"MPa"``).
    name : str, optional
        File name used in messages.
    require : bool, default True
        Raise when no time or engine speed column is matched; False returns what was matched
        (for a mapping a user completes by hand).

    Returns
    -------
    mapping : dict
        ``{canonical: column index}``.
    found_units : dict
        ``{canonical: unit label}``.
    notes : list of str
    """
    norm = [normalise_header(h) for h in headers]
    mapping, found_units, notes, taken, excluded = {}, {}, [], set(), set()
    shown = ", ".join(repr(h) for h in headers)
    for canonical, header in (column_map or {}).items():
        if canonical not in LOG_CHANNELS:
            raise InputError(f"unknown log channel '{canonical}' in the column map", file=name, column=canonical,
                             expected=f"one of {', '.join(LOG_CHANNELS)}")
        if header in (None, ""):
            excluded.add(canonical)
            continue
        hits = [i for i, h in enumerate(headers) if h == str(header).strip()]
        hits = hits or [i for i, h in enumerate(norm) if h == normalise_header(header)]
        if not hits:
            raise InputError(f"mapped column '{header}' is not in the file", file=name, column=canonical,
                             expected=f"one of {shown}")
        mapping[canonical] = hits[0]
        taken.add(hits[0])
        found_units[canonical] = _unit_of(norm[hits[0]], LOG_CHANNELS[canonical])
    for ch in LOG_CHANNELS.values():
        if ch.name in mapping or ch.name in excluded:
            continue
        for stem in ch.stems:
            hit = None
            for i, h in enumerate(norm):
                if i in taken or not h.startswith(stem):
                    continue
                if h == stem:
                    hit = (i, None)
                elif ch.units and h[len(stem):len(stem) + 1] == "_":
                    rest = h[len(stem) + 1:]
                    label = next((lab for lab, (_f, sfx) in ch.units.items() if rest in sfx), None)
                    if label is not None:
                        hit = (i, label)
                if hit:
                    break
            if hit:
                mapping[ch.name], found_units[ch.name] = hit
                taken.add(hit[0])
                break
    for canonical, unit in (units or {}).items():
        if canonical not in LOG_CHANNELS:
            raise InputError(f"unknown log channel '{canonical}' in the units", file=name, column=canonical,
                             expected=f"one of {', '.join(LOG_CHANNELS)}")
        ch = LOG_CHANNELS[canonical]
        if unit not in ch.units:
            raise InputError(f"unknown unit '{unit}'", file=name, column=canonical,
                             expected=f"one of {', '.join(ch.units) or 'no unit (text)'}")
        found_units[canonical] = unit
    for canonical, i in mapping.items():
        ch = LOG_CHANNELS[canonical]
        if not ch.numeric:
            found_units.pop(canonical, None)
            continue
        if found_units.get(canonical) is None:
            found_units[canonical] = ch.unit
            if norm[i] != normalise_header(canonical):
                notes.append(f"column '{headers[i]}' read as {canonical}; no unit in its header, {ch.unit} assumed")
        elif found_units[canonical] != ch.unit:
            notes.append(f"column '{headers[i]}' read as {canonical}, converted from {found_units[canonical]}")
    missing = [c for c in REQUIRED_CHANNELS if c not in mapping]
    if missing and require:
        what = " and no ".join("time column" if c == "time_s" else "engine speed column" for c in missing)
        raise InputError(f"no {what} found", file=name, column=missing[0],
                         expected=f"a header such as {' and '.join(missing)}, or a column_map entry; "
                                  f"found {shown}")
    ignored = [headers[i] for i in range(len(headers)) if i not in taken and headers[i]]
    if ignored:
        notes.append(f"ignored column(s): {', '.join(ignored)}")
    return mapping, found_units, notes


def _pieces(data, start, piece_bytes):
    """Byte ranges of about ``piece_bytes`` ending at line ends."""
    out, n = [], len(data)
    while start < n:
        end = min(start + piece_bytes, n)
        if end < n:
            nl = data.find(b"\n", end)
            end = n if nl < 0 else nl + 1
        out.append((start, end))
        start = end
    return out


def _bad_lines(chunk, delimiter, expected_cells):
    """0-based line numbers in ``chunk`` whose cell count differs from ``expected_cells`` (no quoting)."""
    b = np.frombuffer(chunk, dtype=np.uint8)
    ends = np.flatnonzero(b == 10)
    if ends.size == 0 or ends[-1] != b.size - 1:
        ends = np.append(ends, b.size)
    delim = np.concatenate(([0], np.cumsum(b == ord(delimiter))))
    starts = np.concatenate(([0], ends[:-1] + 1))
    counts = delim[np.minimum(ends, b.size)] - delim[starts]
    blank = (ends - starts) <= 1
    return np.flatnonzero((counts != expected_cells - 1) & ~blank)


def _read_table(data, start, header, mapping, delimiter, decimal, name, progress):
    """Parse the data rows with the pyarrow CSV engine in pieces (progress after each)."""
    names = [f"c{i}" for i in range(len(header))]
    selected = {canonical: names[i] for canonical, i in mapping.items()}
    numeric = {c: n for c, n in selected.items() if LOG_CHANNELS[c].numeric}
    text = {c: n for c, n in selected.items() if not LOG_CHANNELS[c].numeric}
    parse = pacsv.ParseOptions(delimiter=delimiter)
    read = pacsv.ReadOptions(column_names=names, use_threads=True)
    null_values = ["", "NA", "NaN", "nan", "null", "NULL", "-", "N/A", "#N/A"]
    time_type = pa.float64()
    piece_bytes = max(8 << 20, (len(data) - start) // 50)
    pieces = _pieces(data, start, piece_bytes)
    columns = {c: [] for c in selected}
    row0 = 0
    total = max(len(data) - start, 1)
    for k, (a, b) in enumerate(pieces):
        chunk = memoryview(data)[a:b]
        for attempt in range(2):
            types = {n: pa.float64() for n in numeric.values()}
            types[numeric["time_s"]] = time_type
            types.update({n: pa.dictionary(pa.int32(), pa.binary()) for n in text.values()})
            convert = pacsv.ConvertOptions(column_types=types, include_columns=list(selected.values()),
                                           null_values=null_values, strings_can_be_null=True,
                                           decimal_point=decimal)
            try:
                table = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                                       convert_options=convert)
                break
            except pa.ArrowInvalid as exc:
                message = str(exc)
                col = re.search(r"column #(\d+)", message)
                if col and names[int(col.group(1))] == numeric["time_s"] and time_type == pa.float64() and k == 0 \
                        and attempt == 0 and _looks_like_datetimes(chunk, read, parse, numeric["time_s"]):
                    time_type = pa.timestamp("ns")
                    continue
                _raise_parse_error(exc, chunk, row0, header, names, selected, delimiter, decimal, name, read, parse,
                                   null_values, time_type)
        for c, n in selected.items():
            columns[c].append(table.column(n))
        row0 += table.num_rows
        if progress:
            progress((b - start) / total, f"reading {name}: {(b - start) / 1e6:.0f} of {total / 1e6:.0f} MB")
    return columns, row0, time_type


def _looks_like_datetimes(chunk, read, parse, time_name):
    try:
        t = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                           convert_options=pacsv.ConvertOptions(include_columns=[time_name],
                                                                column_types={time_name: pa.timestamp("ns")}))
    except pa.ArrowInvalid:
        return False
    return t.num_rows > 0


def _raise_parse_error(exc, chunk, row0, header, names, selected, delimiter, decimal, name, read, parse, null_values,
                       time_type):
    message = str(exc)
    if "Expected" in message and "columns" in message:
        bad = _bad_lines(bytes(chunk), delimiter, len(header))
        raise InputError("the file is not a regular table: a row has a different number of cells than the header",
                         file=name, row=(bad + row0 + 1).tolist() if bad.size else None,
                         expected=f"{len(header)} '{delimiter}'-separated cells on every row") from None
    col = re.search(r"column #(\d+)", message)
    by_name = {n: c for c, n in selected.items()}
    if col and names[int(col.group(1))] in by_name:
        n = names[int(col.group(1))]
        canonical = by_name[n]
        raw = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                             convert_options=pacsv.ConvertOptions(include_columns=[n], column_types={n: pa.string()},
                                                                  null_values=null_values,
                                                                  strings_can_be_null=True)).column(n).to_pandas()
        cells = raw.astype("string").str.strip()
        if decimal == ",":
            cells = cells.str.replace(",", ".", regex=False)
        values = pd.to_numeric(cells, errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & raw.notna().to_numpy())
        sample = str(raw.iloc[bad[0]])[:40] if bad.size else message
        header_name = header[int(col.group(1))]
        if canonical == "time_s" and time_type != pa.float64():
            what = f"'{sample}' is not a time (number of seconds or ISO date-time)"
        else:
            what = f"text '{sample}' where a number belongs"
        raise InputError(f"{what} in column '{header_name}'", file=name, column=canonical,
                         row=(bad + row0 + 1).tolist() if bad.size else None,
                         expected=LOG_CHANNELS[canonical].description) from None
    raise InputError(f"the file cannot be read as CSV: {message.strip()}", file=name,
                     expected="a CSV table with one header row") from None


def _to_numpy(chunks):
    """Float array of a column read piece by piece; (values, was_datetime)."""
    arrays = [a for chunk in chunks for a in chunk.chunks]
    is_time = bool(arrays) and pa.types.is_timestamp(arrays[0].type)
    if is_time:
        arrays = [a.cast(pa.int64()) for a in arrays]
    parts = [a.to_numpy(zero_copy_only=False) for a in arrays]
    values = np.concatenate(parts).astype(float, copy=False) if parts else np.zeros(0)
    return (values * 1e-9 if is_time else values), is_time


def _to_categorical(chunks):
    codes, lookup = [], {}
    for chunk in chunks:
        for piece in (chunk.chunks if isinstance(chunk, pa.ChunkedArray) else [chunk]):
            values = [b.decode("utf-8", errors="replace").strip() if isinstance(b, bytes) else ""
                      for b in piece.dictionary.to_pylist()]
            local = np.array([lookup.setdefault(v, len(lookup)) for v in values] + [lookup.setdefault("", len(lookup))],
                             dtype=np.int64)
            idx = piece.indices.fill_null(len(values)).to_numpy(zero_copy_only=False)
            codes.append(local[idx])
    all_codes = np.concatenate(codes) if codes else np.zeros(0, dtype=np.int64)
    cat = pd.Categorical.from_codes(all_codes, categories=list(lookup))
    return cat.reorder_categories(sorted(cat.categories))  # same order as pd.Categorical of the values


def read_log(source, *, name=None, column_map=None, units=None, settings=None, progress=None):
    """Read and check a raw field log (CSV) with the pyarrow CSV engine.

    Parameters
    ----------
    source : path, bytes, file object or pandas.DataFrame
        The CSV log (a DataFrame is taken as already parsed cells, headers as columns).
    name : str, optional
        File name used in messages (default: the path's name, or ``upload``).
    column_map : dict, optional
        ``{canonical: header}`` overriding the automatic header matching.
    units : dict, optional
        ``{canonical: unit label}`` for channels recorded in another unit.
    settings : LogSettings, optional
        Time-base policy (``time_order``, ``on_gap``, ``gap_factor``, expected rate).
    progress : callable, optional
        ``progress(fraction, message)``, called from the calling thread as the file is parsed
        (fraction 0 to 1).

    Returns
    -------
    FieldLog

    Raises
    ------
    InputError
        Empty file, no time or engine speed column, non-numeric or blank cells, time stamps that
        are duplicated with different values, go backwards (unless sorting), contain gaps (when
        rejecting gaps) or a sampling rate other than the expected one.
    """
    s = settings or LogSettings()
    if isinstance(source, pd.DataFrame):
        return _read_frame(source, name or source.attrs.get("source") or "DataFrame", column_map, units, s, progress)
    name = _source_name(source, name)
    data = _source_bytes(source)
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        data = data.decode("utf-16").encode("utf-8")
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]
    header, delimiter, decimal, start = _header(data, name)
    if not any(header):
        raise InputError("the file has no header row", file=name, row=0, expected="a header row naming the columns")
    mapping, found_units, notes = _match_checked(header, column_map, units, name)
    if progress:
        progress(0.0, f"reading {name}")
    columns, n_rows, _ = _read_table(data, start, header, mapping, delimiter, decimal, name, progress)
    if n_rows == 0:
        raise InputError("the file has a header but no data rows", file=name, expected="data rows below the header")
    out = {}
    for canonical, chunks in columns.items():
        if LOG_CHANNELS[canonical].numeric:
            out[canonical] = _to_numpy(chunks)
        else:
            out[canonical] = _to_categorical(chunks)
    return _finish_log(out, header, mapping, found_units, notes, name, s)


def _match_checked(header, column_map, units, name):
    norm = [normalise_header(h) for h in header]
    mapping, found_units, notes = match_log_columns(header, column_map, units, name)
    dupes = sorted({header[i] for i in mapping.values() if norm.count(norm[i]) > 1})
    if dupes:
        raise InputError(f"duplicated column name(s): {', '.join(dupes)}", file=name, row=0,
                         expected="each column named once")
    return mapping, found_units, notes


def _read_frame(frame, name, column_map, units, s, progress):
    """A log given as a DataFrame of cells (same checks as a CSV)."""
    name = Path(str(name)).name
    header = [str(c).strip() for c in frame.columns]
    if frame.empty:
        raise InputError("the table has no data rows", file=name, expected="data rows")
    mapping, found_units, notes = _match_checked(header, column_map, units, name)
    if progress:
        progress(0.0, f"reading {name}")
    out = {}
    for canonical, i in mapping.items():
        raw = frame.iloc[:, i]
        if not LOG_CHANNELS[canonical].numeric:
            out[canonical] = pd.Categorical(raw.astype("string").fillna("").str.strip().to_numpy(dtype=object))
            continue
        if canonical == "time_s" and pd.api.types.is_datetime64_any_dtype(raw):
            out[canonical] = (raw.to_numpy(dtype="datetime64[ns]").astype(np.int64) * 1e-9, True)
            continue
        values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
        text = np.isnan(values) & raw.notna().to_numpy()
        if text.any():
            sample = str(raw[text].iloc[0])[:40]
            raise InputError(f"text '{sample}' where a number belongs in column '{header[i]}'", file=name,
                             column=canonical, row=(np.flatnonzero(text) + 1).tolist(),
                             expected=LOG_CHANNELS[canonical].description)
        out[canonical] = (values, False)
    if progress:
        progress(1.0, f"read {name}")
    return _finish_log(out, header, mapping, found_units, notes, name, s)


def _finish_log(out, header, mapping, found_units, notes, name, s):
    """Check values, convert units, check the time base; ``out`` holds (values, was_datetime) or categoricals."""
    columns = {}
    for canonical, item in out.items():
        ch = LOG_CHANNELS[canonical]
        if not ch.numeric:
            columns[canonical] = item
            continue
        values, was_datetime = item
        bad = ~np.isfinite(values)
        if bad.any():
            raise InputError("blank, NaN or infinite cell", file=name, column=canonical,
                             row=(np.flatnonzero(bad) + 1).tolist(), expected=ch.description)
        if was_datetime:
            values = values - values[0]
            notes.append(f"time column '{header[mapping['time_s']]}' read as date-times; time_s counts seconds "
                         "from the first sample")
            found_units["time_s"] = "s"
        factor = ch.units[found_units.get(canonical, ch.unit)][0]
        columns[canonical] = values * factor if factor != 1.0 else values
    n_rows = len(columns["time_s"])
    if n_rows < 10:
        raise InputError(f"the log has only {n_rows} data row(s)", file=name,
                         expected="at least 10 samples to detect the sampling rate")
    frame = pd.DataFrame(columns, copy=False)
    rows, frame, gaps, rate, time_notes = _check_time(frame, s, name, header[mapping["time_s"]])
    notes.extend(time_notes)
    notes.extend(_plausibility_notes(frame))
    frame.attrs["source"] = name
    return FieldLog(frame, name, rate, {c: header[i] for c, i in mapping.items()},
                    {c: u for c, u in found_units.items() if c in mapping}, rows, gaps, tuple(notes))


def _check_time(frame, s, name, time_header):
    notes = []
    t = frame["time_s"].to_numpy()
    rows = np.arange(1, t.size + 1)
    dt = np.diff(t)
    back = np.flatnonzero(dt < 0)
    if back.size:
        if s.time_order == "strict":
            k = back[0]
            raise InputError(f"time goes backwards ({t[k]:.6g} s then {t[k + 1]:.6g} s in column '{time_header}'); "
                             "two recordings pasted together? Sort or split the file, or read it with "
                             "time_order='sort'", file=name, column="time_s", row=(back + 2).tolist(),
                             expected="time stamps increasing from row to row")
        order = np.argsort(t, kind="stable")
        frame = frame.iloc[order].reset_index(drop=True)
        rows = rows[order]
        t = frame["time_s"].to_numpy()
        dt = np.diff(t)
        notes.append(f"{back.size} time step(s) went backwards; rows sorted by time (time_order='sort')")
    dup = np.flatnonzero(dt == 0)
    if dup.size:
        values = frame.drop(columns="time_s")
        same = np.ones(dup.size, dtype=bool)
        for col in values.columns:
            v = values[col]
            v = v.cat.codes.to_numpy() if isinstance(v.dtype, pd.CategoricalDtype) else v.to_numpy()
            same &= v[dup] == v[dup + 1]
        differ = dup[~same]
        if differ.size:
            raise InputError(f"duplicated time stamp {t[differ[0]]:.6g} s with different values (in column "
                             f"'{time_header}'); if the time is rounded, export it with more decimals",
                             file=name, column="time_s", row=rows[differ + 1].tolist(),
                             expected="one sample per time stamp")
        keep = np.ones(t.size, dtype=bool)
        keep[dup + 1] = False
        frame = frame[keep].reset_index(drop=True)
        rows = rows[keep]
        t = frame["time_s"].to_numpy()
        dt = np.diff(t)
        notes.append(f"{dup.size} exactly repeated row(s) dropped (same time stamp and values)")
    if t.size < 10:
        raise InputError(f"the log has only {t.size} distinct time stamps", file=name, column="time_s",
                         expected="at least 10 samples")
    median_step = float(np.median(dt))
    gap_idx = np.flatnonzero(dt > s.gap_factor * median_step)
    regular = np.ones(dt.size, dtype=bool)
    regular[gap_idx] = False
    step = float(np.mean(dt[regular]))  # equals the median for even sampling; exact for rounded time stamps
    rate = 1.0 / step
    if s.expected_sampling_rate_hz is not None and abs(rate / s.expected_sampling_rate_hz - 1) > s.rate_tolerance:
        raise InputError(f"the sampling rate is {rate:.4g} Hz (median time step {step:.4g} s), not the expected "
                         f"{s.expected_sampling_rate_hz:g} Hz", file=name, column="time_s",
                         expected=f"{s.expected_sampling_rate_hz:g} Hz +/- {100 * s.rate_tolerance:g} %, or "
                                  "expected_sampling_rate_hz=None to accept the detected rate")
    if gap_idx.size:
        longest = gap_idx[np.argmax(dt[gap_idx])]
        text = (f"{gap_idx.size} gap(s) in time (a step over {s.gap_factor:g} x the median {median_step:.4g} s); the "
                f"longest is "
                f"{dt[longest]:.4g} s after {t[longest]:.6g} s")
        if s.on_gap == "reject":
            raise InputError(text, file=name, column="time_s", row=rows[gap_idx + 1].tolist(),
                             expected="evenly spaced time stamps, or on_gap='split' to keep the log and split windows at gaps")
        notes.append(text + "; no steady window spans a gap")
    small = np.count_nonzero(dt < 0.5 * median_step)
    if small > 0.01 * dt.size:
        notes.append(f"{small} time step(s) shorter than half the median step: irregular time stamps")
    return rows, frame, gap_idx + 1, rate, notes


def _plausibility_notes(frame):
    notes = []
    n = float(np.median(frame["engine_speed_rpm"].to_numpy()))
    if not 300 <= n <= 5000:
        notes.append(f"median engine speed {n:.4g} rpm is implausible for a diesel: check the unit (units=...)")
    if "travel_speed_m_per_s" in frame:
        v = float(np.max(frame["travel_speed_m_per_s"].to_numpy()))
        if v > 5:
            notes.append(f"travel speed reaches {v:.4g} m/s: is it in km/h? (units={{'travel_speed_m_per_s': 'km/h'}})")
    return notes


# ---------------------------------------------------------------------------------------------
# Filtering
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FilteredLog:
    """Processed signals of a log.

    Attributes
    ----------
    data : pandas.DataFrame
        ``time_s``, smoothed ``engine_speed_rpm``, ``travel_speed_m_per_s`` (smoothed GPS, or
        derived from sprocket speed), smoothed sprocket speeds and their mean
        ``sprocket_speed_rpm``, torques and their sum ``sprocket_torque_nm``, pressure, flow,
        Hampel-filtered ``fuel_supply_l_per_min``, ``fuel_return_l_per_min``,
        ``fuel_net_l_per_min`` and ``fuel_rate_kg_per_h``, as far as the channels allow.
    log : FieldLog
        The raw log.
    settings : LogSettings
    fuel_density_kg_per_l : float
        [kg/L]
    spikes : numpy.ndarray of bool
        Fuel supply samples replaced by the Hampel filter.
    unusable : numpy.ndarray of bool
        Samples within a filter half-width of a gap (never averaged).
    notes : tuple of str
    """

    data: pd.DataFrame
    log: FieldLog
    settings: LogSettings
    fuel_density_kg_per_l: float
    spikes: np.ndarray
    unusable: np.ndarray
    notes: tuple = ()


def filter_log(log, settings=None, *, fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L,
               sprocket_pitch_diameter_mm=191.0):
    """Smooth speeds, despike fuel supply, form net fuel and the summed/averaged drive channels.

    Parameters
    ----------
    log : FieldLog
        From :func:`read_log`.
    settings : LogSettings, optional
        Filter windows (seconds) and Hampel threshold.
    fuel_density_kg_per_l : float, default 0.835
        Fuel density [kg/L].
    sprocket_pitch_diameter_mm : float, default 191
        Converts between sprocket speed and travel speed when one of them is missing [mm].

    Returns
    -------
    FilteredLog
    """
    s = settings or LogSettings()
    _check_density(fuel_density_kg_per_l, log.name)
    d, rate, notes = log.data, log.sampling_rate_hz, []
    n = len(d)
    w_speed = window_samples(s.speed_smoothing_s, rate)
    w_travel = window_samples(s.travel_smoothing_s, rate)
    w_hampel = window_samples(s.hampel_window_s, rate)
    out = {"time_s": d["time_s"].to_numpy()}
    out["engine_speed_rpm"] = moving_average(d["engine_speed_rpm"].to_numpy(), w_speed)
    sides = [c for c in ("sprocket_speed_left_rpm", "sprocket_speed_right_rpm") if c in d]
    for c in sides:
        out[c] = moving_average(d[c].to_numpy(), w_speed)
    if sides:
        out["sprocket_speed_rpm"] = sum(out[c] for c in sides) / len(sides)
        if len(sides) == 1:
            notes.append(f"only {sides[0]} logged; sprocket speed is that side alone")
    if "travel_speed_m_per_s" in d:
        out["travel_speed_m_per_s"] = moving_average(d["travel_speed_m_per_s"].to_numpy(), w_travel)
    elif sides:
        out["travel_speed_m_per_s"] = out["sprocket_speed_rpm"] * np.pi * sprocket_pitch_diameter_mm / 1000.0 / 60.0
        notes.append("no travel speed channel: travel speed derived from sprocket speed (track slip ignored)")
    if "sprocket_speed_rpm" not in out and "travel_speed_m_per_s" in out:
        out["sprocket_speed_rpm"] = driving.sprocket_speed_from_travel_speed(out["travel_speed_m_per_s"],
                                                                             sprocket_pitch_diameter_mm)
        notes.append("no sprocket speed channel: sprocket speed derived from travel speed (track slip ignored)")
    for c in ("sprocket_torque_left_nm", "sprocket_torque_right_nm", "pump_pressure_bar", "pump_flow_l_per_min"):
        if c in d:
            out[c] = d[c].to_numpy()
    if "sprocket_torque_left_nm" in out and "sprocket_torque_right_nm" in out:
        out["sprocket_torque_nm"] = out["sprocket_torque_left_nm"] + out["sprocket_torque_right_nm"]
    spikes = np.zeros(n, dtype=bool)
    if "fuel_supply_l_per_min" in d:
        out["fuel_supply_l_per_min"], spikes = hampel_filter(d["fuel_supply_l_per_min"].to_numpy(), w_hampel,
                                                             n_sigmas=s.hampel_n_sigmas, scale=s.hampel_scale,
                                                             return_outliers=True)
    if "fuel_return_l_per_min" in d:
        out["fuel_return_l_per_min"] = d["fuel_return_l_per_min"].to_numpy()
    if "fuel_supply_l_per_min" in out and "fuel_return_l_per_min" in out:
        out["fuel_net_l_per_min"] = out["fuel_supply_l_per_min"] - out["fuel_return_l_per_min"]
        out["fuel_rate_kg_per_h"] = out["fuel_net_l_per_min"] * 60.0 * fuel_density_kg_per_l
    unusable = np.zeros(n, dtype=bool)
    if log.gaps.size:
        guard = max(w_speed, w_travel, w_hampel) // 2
        marks = np.zeros(n + 1)
        np.add.at(marks, np.maximum(log.gaps - guard, 0), 1)
        np.add.at(marks, np.minimum(log.gaps + guard, n), -1)
        unusable = np.cumsum(marks)[:n] > 0
    frame = pd.DataFrame(out, copy=False)
    for c in ("field", "label"):
        if c in d:
            frame[c] = d[c].array  # stays categorical
    return FilteredLog(frame, log, s, float(fuel_density_kg_per_l), spikes, unusable, tuple(notes))


# ---------------------------------------------------------------------------------------------
# Steady windows
# ---------------------------------------------------------------------------------------------


def _window_range(x, size):
    return ndimage.maximum_filter1d(x, size, mode="nearest") - ndimage.minimum_filter1d(x, size, mode="nearest")


def find_steady_windows(filtered, settings=None):
    """Stretches where engine speed and travel speed stay steady long enough, settling excluded.

    1. A candidate is every stretch of ``L`` samples (``min_duration_s``) over which the smoothed
       engine speed stays within +/- ``engine_speed_tolerance_rpm`` (max - min <= 2 x tolerance),
       the smoothed travel speed within +/- ``travel_speed_tolerance_m_per_s`` and above
       ``min_travel_speed_m_per_s``, with no sample next to a time gap. Overlapping candidates
       are joined.
    2. Settling is removed: around the settled value (median of the middle half) a band of
       +/- max(``settle_*``, 4 standard deviations of the middle half) is drawn for engine and
       travel speed; the window starts after the last departure from the band in its first half
       (the tail of the load-induced dip) and ends before the first departure in its second
       half. Departures shorter than ``settle_persistence_s`` are ignored. Then
       ``edge_guard_s`` is cut off both ends.
    3. Windows shorter than ``min_duration_s`` after that are dropped (with a note).

    Parameters
    ----------
    filtered : FilteredLog
        From :func:`filter_log`.
    settings : LogSettings, optional
        Tolerances and durations; the filter's settings when omitted.

    Returns
    -------
    pandas.DataFrame
        One row per window: ``window`` (1-based), ``start_index``, ``end_index`` (exclusive, into
        the filtered data), ``start_s``, ``end_s`` (times of the first and last sample),
        ``duration_s``, ``n_samples``, ``start_row``, ``end_row`` (1-based data rows in the file).
        ``attrs["notes"]`` lists dropped stretches.
    """
    s = settings or filtered.settings
    d = filtered.data
    rate = filtered.log.sampling_rate_hz
    t = d["time_s"].to_numpy()
    n_e = d["engine_speed_rpm"].to_numpy()
    v = d["travel_speed_m_per_s"].to_numpy() if "travel_speed_m_per_s" in d else None
    n = t.size
    size = max(3, int(np.ceil(s.min_duration_s * rate)) + 1)
    size += 1 - size % 2
    h = size // 2
    notes = []
    cols = ["window", "start_index", "end_index", "start_s", "end_s", "duration_s", "n_samples", "start_row", "end_row"]
    if n < size:
        notes.append(f"the log ({n / rate:.1f} s) is shorter than min_duration_s = {s.min_duration_s:g} s")
        empty = pd.DataFrame({c: pd.Series(dtype=float if c.endswith("_s") else int) for c in cols})
        empty.attrs["notes"] = notes
        return empty
    ok = _window_range(n_e, size) <= 2 * s.engine_speed_tolerance_rpm
    if v is not None:
        ok &= _window_range(v, size) <= 2 * s.travel_speed_tolerance_m_per_s
        if s.min_travel_speed_m_per_s is not None:
            ok &= ndimage.minimum_filter1d(v, size, mode="nearest") >= s.min_travel_speed_m_per_s
    if filtered.unusable.any():
        bad = np.concatenate(([0], np.cumsum(filtered.unusable)))
        lo, hi = np.clip(np.arange(n) - h, 0, n), np.clip(np.arange(n) + h + 1, 0, n)
        ok &= (bad[hi] - bad[lo]) == 0
    ok[:h] = False
    ok[n - h:] = False
    centres = np.flatnonzero(ok)
    marks = np.zeros(n + 1, dtype=np.int64)
    np.add.at(marks, centres - h, 1)
    np.add.at(marks, centres + h + 1, -1)
    covered = np.cumsum(marks)[:n] > 0
    edges = np.diff(np.concatenate(([0], covered.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    kept = []
    persist = max(1, int(round(s.settle_persistence_s * rate)))
    guard = int(round(s.edge_guard_s * rate))
    for a, b in zip(starts, ends, strict=True):  # loop over candidate windows, not samples
        a2, b2 = _trim_settling(a, b, n_e, v, s, persist)
        a2, b2 = a2 + guard, b2 - guard
        span = float(t[b2 - 1] - t[a2]) if b2 - a2 >= 2 else 0.0
        if span < s.min_duration_s - 0.5 / rate:
            notes.append(f"steady stretch {t[a]:.1f}-{t[b - 1]:.1f} s dropped: {span:.1f} s left after settling, "
                         f"shorter than min_duration_s = {s.min_duration_s:g} s")
            continue
        kept.append((a2, b2))
    idx = np.array(kept, dtype=np.int64).reshape(-1, 2)
    rows = filtered.log.rows
    out = pd.DataFrame({
        "window": np.arange(1, len(idx) + 1), "start_index": idx[:, 0], "end_index": idx[:, 1],
        "start_s": t[idx[:, 0]], "end_s": t[idx[:, 1] - 1], "duration_s": t[idx[:, 1] - 1] - t[idx[:, 0]],
        "n_samples": idx[:, 1] - idx[:, 0], "start_row": rows[idx[:, 0]], "end_row": rows[idx[:, 1] - 1],
    })
    out.attrs["notes"] = notes
    return out


def _drop_short_runs(mask, min_len):
    """``mask`` without its runs of True shorter than ``min_len``, except runs touching either end."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = (ends - starts >= min_len) | (starts == 0) | (ends == mask.size)
    marks = np.zeros(mask.size + 1, dtype=np.int64)
    np.add.at(marks, starts[keep], 1)
    np.add.at(marks, ends[keep], -1)
    return np.cumsum(marks)[:-1] > 0


def _trim_settling(a, b, n_e, v, s, persist):
    """Window ``[a, b)`` without its settling tail and its end transient (see :func:`find_steady_windows`)."""
    q = (b - a) // 4
    mid = slice(a + q, b - q) if b - a >= 8 else slice(a, b)
    centre = (a + b) // 2
    start, end = a, b
    for x, band_min in ((n_e, s.settle_engine_speed_rpm), (v, s.settle_travel_speed_m_per_s)):
        if x is None:
            continue
        ref = np.median(x[mid])
        band = max(band_min, 4.0 * float(np.std(x[mid])))
        outside = np.abs(x[a:b] - ref) > band
        if persist > 1 and outside.any():
            outside = _drop_short_runs(outside, persist)
        first_half, second_half = outside[:centre - a], outside[centre - a:]
        if first_half.any():
            start = max(start, a + int(np.flatnonzero(first_half)[-1]) + 1)
        if second_half.any():
            end = min(end, centre + int(np.argmax(second_half)))
    return start, end


# ---------------------------------------------------------------------------------------------
# Summary
# ---------------------------------------------------------------------------------------------

_STD_COLUMNS = ("engine_speed_rpm", "travel_speed_m_per_s", "sprocket_speed_left_rpm", "sprocket_speed_right_rpm",
                "sprocket_speed_rpm", "sprocket_torque_left_nm", "sprocket_torque_right_nm", "sprocket_torque_nm",
                "pump_pressure_bar", "pump_flow_l_per_min", "fuel_supply_l_per_min", "fuel_return_l_per_min",
                "fuel_rate_kg_per_h")


@functools.lru_cache(maxsize=1)
def _default_calibration():
    from collector_model.identify.calibration import default_calibration

    return default_calibration()


def _modes(column, a, b):
    """Most frequent non-empty text of a text column in each window ``[a, b)`` ('' when none)."""
    cat = pd.Categorical(column)
    names = [str(c) for c in cat.categories]
    codes = np.asarray(cat.codes, dtype=np.int64)
    codes = np.where(codes < 0, len(names), codes)
    valid = np.array([bool(n) for n in names] + [False])
    out = []
    for i, j in zip(a, b, strict=True):  # loop over windows; bincount reduces each slice
        counts = np.bincount(codes[i:j], minlength=len(names) + 1) * valid
        out.append(names[int(np.argmax(counts))] if counts.max() > 0 else "")
    return out


def summarize_windows(filtered, windows, calibration=None, field=None):
    """Means of every steady window in the columns of the field-test dataset, plus metadata.

    Hydraulic power is ``hydraulics.hydraulic_power`` of the mean pressure and flow, driving power
    ``driving.driving_power`` of the mean total torque and mean sprocket speed, engine power
    ``engine.engine_power_from_fuel`` of the mean engine speed and fuel rate with the calibration's
    Willans line (article Eqs. 1-3, applied to the condition averages as in Table A1).

    Parameters
    ----------
    filtered : FilteredLog
    windows : pandas.DataFrame
        From :func:`find_steady_windows`.
    calibration : Calibration, optional
        Supplies the Willans line; ``collector_model.identify.calibration.default_calibration()`` when omitted.
    field : str, optional
        Field label of every row; else the log's ``field`` channel (most frequent value in the
        window), else the file name without extension.

    Returns
    -------
    pandas.DataFrame
        :data:`SUMMARY_COLUMNS` (NaN where a result is unavailable) then ``source``, ``label``,
        the window columns, ``spikes_removed`` and ``<channel>_std`` (standard deviation over
        the window of each processed signal, in its unit).
    """
    cal = calibration if calibration is not None else _default_calibration()
    d = filtered.data
    a = windows["start_index"].to_numpy(dtype=np.int64)
    b = windows["end_index"].to_numpy(dtype=np.int64)
    k = a.size
    numeric = [c for c in d.columns if c not in ("field", "label")]
    means, stds = {}, {}
    for c in numeric:  # loop over channels and windows; each slice is reduced by numpy
        x = d[c].to_numpy()
        means[c] = np.array([x[i:j].mean() for i, j in zip(a, b, strict=True)], dtype=float)
        stds[c] = np.array([x[i:j].std(ddof=1) if j - i > 1 else 0.0 for i, j in zip(a, b, strict=True)], dtype=float)
    nan = np.full(k, np.nan)
    get = lambda c: means.get(c, nan)  # noqa: E731
    if field is not None:
        fields_ = [str(field)] * k
    elif "field" in d:
        fields_ = [f or Path(filtered.log.name).stem for f in _modes(d["field"], a, b)]
    else:
        fields_ = [Path(filtered.log.name).stem] * k
    out = pd.DataFrame({"field": pd.Series(fields_, dtype=object)})
    out["engine_speed_rpm"] = get("engine_speed_rpm")
    out["travel_speed_m_per_s"] = get("travel_speed_m_per_s")
    out["pump_pressure_bar"] = get("pump_pressure_bar")
    out["pump_flow_l_per_min"] = get("pump_flow_l_per_min")
    out["sprocket_torque_nm"] = get("sprocket_torque_nm")
    out["sprocket_speed_rpm"] = get("sprocket_speed_rpm")
    out["hydraulic_power_kw"] = hydraulics.hydraulic_power(out["pump_pressure_bar"], out["pump_flow_l_per_min"])
    out["driving_power_kw"] = driving.driving_power(out["sprocket_torque_nm"], out["sprocket_speed_rpm"])
    out["fuel_rate_kg_per_h"] = get("fuel_rate_kg_per_h")
    out["engine_power_kw"] = np.asarray(engine.engine_power_from_fuel(out["engine_speed_rpm"].to_numpy(),
                                                                      out["fuel_rate_kg_per_h"].to_numpy(),
                                                                      cal.willans), dtype=float)
    out["source"] = filtered.log.name
    out["label"] = _modes(d["label"], a, b) if "label" in d else ""
    for c in windows.columns:
        out[c] = windows[c].to_numpy()
    cs = np.concatenate(([0], np.cumsum(filtered.spikes)))
    out["spikes_removed"] = cs[b] - cs[a]
    for c in _STD_COLUMNS:
        if c in stds:
            out[f"{c}_std"] = stds[c]
    out.attrs["source"] = filtered.log.name
    return out


@dataclass(frozen=True)
class LogSummary:
    """Condition summaries of one or more logs.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per steady window (:func:`summarize_windows` columns); feeds
        ``Datasets.with_table("field", table, source)`` and ``validate`` directly when no
        result is unavailable.
    unavailable : dict
        ``{result column: reason}`` for results some log could not give (NaN in ``table``).
    notes : tuple of str
        Notes of loading, filtering and window detection, each prefixed with the file name.
    logs : tuple of FilteredLog
        The processed logs (for plots).
    windows : tuple of pandas.DataFrame
        The steady windows of each log.
    """

    table: pd.DataFrame
    unavailable: dict
    notes: tuple
    logs: tuple = ()
    windows: tuple = ()

    def field_table(self):
        """The field-test columns only, checked complete; raises InputError naming what is missing."""
        src = self.table.attrs.get("source")
        if self.table.empty:
            raise InputError("no steady window was found in the log(s)", file=src,
                             expected="stretches of steady engine and travel speed of at least min_duration_s")
        for c in FIELD_REQUIRED:
            missing = self.table[c].isna().to_numpy()
            if missing.any():
                reason = self.unavailable.get(c, "missing values")
                raise InputError(f"{c} is unavailable: {reason}", file=src, column=c,
                                 row=(np.flatnonzero(missing) + 1).tolist(), expected="logs with the channels it needs")
        out = self.table[list(SUMMARY_COLUMNS)].copy()
        out.attrs["source"] = src
        return out


def _scaled(progress, lo, hi):
    if progress is None:
        return None
    return lambda f, m: progress(lo + (hi - lo) * min(max(f, 0.0), 1.0), m)


def summarize_log(source, *, name=None, column_map=None, units=None, settings=None,
                  fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L, calibration=None, field=None, progress=None):
    """Read, filter, find steady windows and summarise one log.

    Parameters
    ----------
    source : path, bytes, file object, pandas.DataFrame or FieldLog
        The CSV log (or its cells as a DataFrame, or an already read log).
    name : str, optional
        File name used in messages.
    column_map : dict, optional
        ``{canonical: header}`` (see :func:`read_log`).
    units : dict, optional
        ``{canonical: unit label}`` (see :func:`read_log`).
    settings : LogSettings, optional
        All parameters; defaults when omitted.
    fuel_density_kg_per_l : float, default 0.835
        Fuel density for L/min -> kg/h [kg/L].
    calibration : Calibration, optional
        Willans line for engine power and sprocket diameter; the default calibration when omitted.
    field : str, optional
        Field label of every row (default: the log's field channel, else the file name).
    progress : callable, optional
        ``progress(fraction, message)`` with fraction from 0 to 1.

    Returns
    -------
    LogSummary
    """
    s = settings or LogSettings()
    cal = calibration if calibration is not None else _default_calibration()
    if isinstance(source, FieldLog):
        log = source
    else:
        log = read_log(source, name=name, column_map=column_map, units=units, settings=s,
                       progress=_scaled(progress, 0.0, 0.7))
    if progress:
        progress(0.7, f"filtering {log.name}")
    filtered = filter_log(log, s, fuel_density_kg_per_l=fuel_density_kg_per_l,
                          sprocket_pitch_diameter_mm=cal.sprocket_pitch_diameter_mm)
    if progress:
        progress(0.85, f"finding steady windows in {log.name}")
    windows = find_steady_windows(filtered, s)
    if progress:
        progress(0.95, f"summarising {len(windows)} window(s) of {log.name}")
    summary = summary_from_windows(filtered, windows, cal, field)
    if progress:
        progress(1.0, f"{log.name}: {len(windows)} steady window(s)")
    return summary


def summary_from_windows(filtered, windows, calibration=None, field=None, notes=()):
    """:class:`LogSummary` of a processed log over given windows (the last steps of :func:`summarize_log`).

    Parameters
    ----------
    filtered : FilteredLog
    windows : pandas.DataFrame
        From :func:`find_steady_windows`, possibly with rows left out; its ``attrs["notes"]``
        are kept.
    calibration : Calibration, optional
        Willans line for engine power; the default calibration when omitted.
    field : str, optional
        Field label of every row (see :func:`summarize_windows`).
    notes : sequence of str
        More notes (e.g. windows left out by hand), after the others.

    Returns
    -------
    LogSummary
    """
    log = filtered.log
    table = summarize_windows(filtered, windows, calibration, field)
    unavailable = log.unavailable
    out = [*log.notes, *filtered.notes, *windows.attrs.get("notes", [])]
    if filtered.spikes.any():
        out.append(f"Hampel filter replaced {int(filtered.spikes.sum())} fuel supply sample(s)")
    for result, reason in unavailable.items():
        out.append(f"{result} unavailable: {reason}")
    if windows.empty:
        out.append("no steady window found")
    out.extend(notes)
    return LogSummary(table, unavailable, tuple(f"{log.name}: {n}" for n in out), (filtered,), (windows,))


def merge_summaries(parts):
    """One :class:`LogSummary` of several (rows, notes, logs and windows in the order given)."""
    parts = list(parts)
    if not parts:
        raise InputError("no log given", expected="one or more CSV logs")
    table = pd.concat([p.table for p in parts], ignore_index=True)
    table.attrs["source"] = ", ".join(p.table.attrs.get("source", "") for p in parts)
    unavailable = {}
    for p in parts:
        for key, reason in p.unavailable.items():
            unavailable.setdefault(key, reason)
    return LogSummary(table, unavailable, tuple(n for p in parts for n in p.notes),
                      tuple(f for p in parts for f in p.logs), tuple(w for p in parts for w in p.windows))


def summarize_logs(sources, *, progress=None, **kwargs):
    """Summarise several logs into one table (rows in file order).

    Parameters
    ----------
    sources : sequence of path, bytes, file object, pandas.DataFrame or FieldLog
        The logs.
    progress : callable, optional
        ``progress(fraction, message)`` over all files.
    **kwargs
        Passed to :func:`summarize_log` (``name`` is not allowed: names come from the sources).

    Returns
    -------
    LogSummary
    """
    if "name" in kwargs:
        raise TypeError("summarize_logs takes names from the sources; pass FieldLog objects to name them")
    sources = list(sources)
    if not sources:
        raise InputError("no log given", expected="one or more CSV logs")
    parts = [summarize_log(src, progress=_scaled(progress, k / len(sources), (k + 1) / len(sources)), **kwargs)
             for k, src in enumerate(sources)]
    return merge_summaries(parts)


# ---------------------------------------------------------------------------------------------
# Display
# ---------------------------------------------------------------------------------------------


def decimation_indices(values, max_points):
    """Indices of a min/max decimation of a signal for display, in time order.

    The samples are cut into ``max_points // 2`` equal buckets; each bucket keeps the sample
    holding its minimum and the one holding its maximum, so spikes and envelopes survive (a
    stride would skip them). The first and last sample are always kept. Vectorised: one
    ``argmin`` / ``argmax`` over a ``(buckets, bucket size)`` view.

    Parameters
    ----------
    values : array_like
        Signal (finite values) [any unit].
    max_points : int
        Most indices returned (at least 4); a shorter signal is returned whole.

    Returns
    -------
    numpy.ndarray of int
        Increasing indices into ``values``.
    """
    y = np.asarray(values, dtype=float).ravel()
    n = y.size
    m = int(max_points)
    if m < 4:
        raise InputError(f"decimation to {max_points!r} points", expected="at least 4 points")
    if n <= m:
        return np.arange(n)
    size = -(-n // ((m - 2) // 2))  # samples per bucket (ceil), leaving room for the two ends
    buckets = -(-n // size)
    padded = np.concatenate((y, np.full(buckets * size - n, y[-1])))
    grid = padded.reshape(buckets, size)
    base = np.arange(buckets) * size
    idx = np.concatenate(([0, n - 1], base + np.argmin(grid, axis=1), base + np.argmax(grid, axis=1)))
    return np.unique(np.minimum(idx, n - 1))


# ---------------------------------------------------------------------------------------------
# Synthetic logs
# ---------------------------------------------------------------------------------------------

#: Noise of the synthetic sensors (1 standard deviation), from article Table 3 and data/machine_spec.toml.
SYNTHETIC_NOISE = {
    "pump_pressure_bar": 0.005 * 250.0,       # 0.5 % of the 250 bar range (+/- 1.25 bar)
    "pump_flow_l_per_min": 0.3,               # 0.4 % (+/- 0.3 L/min)
    "fuel_l_per_min": 0.0075 * 4.0,           # 0.75 % of the 4 L/min range (+/- 0.03 L/min), each line
    "encoder_pulses_per_rev": 3600,           # sprocket speed: pulse counting per sample
    "engine_speed_rpm": 4.0,                  # photodetector: one pulse per revolution, period jitter
    "sprocket_torque_nm": 8.0,                # strain-gauge telemetry, each side
    "torque_ripple_fraction": 0.04,           # track-link ripple amplitude, fraction of the side torque
    "gps_m_per_s": 0.01,                      # GNSS speed at 8 Hz
    "gps_rate_hz": 8.0,
}

_CSV_DECIMALS = {"time_s": 5, "engine_speed_rpm": 1, "sprocket_speed_left_rpm": 2, "sprocket_speed_right_rpm": 2,
                 "sprocket_torque_left_nm": 1, "sprocket_torque_right_nm": 1, "pump_pressure_bar": 1,
                 "pump_flow_l_per_min": 2, "fuel_supply_l_per_min": 3, "fuel_return_l_per_min": 3,
                 "travel_speed_m_per_s": 3}


def write_log_csv(frame, path=None):
    """Write a log DataFrame as CSV with the pyarrow writer, numbers rounded to sensor resolution.

    Parameters
    ----------
    frame : pandas.DataFrame
        Canonical log columns.
    path : str or Path, optional
        Destination; the CSV bytes are returned when omitted.
    """
    cols = {}
    for c in frame.columns:
        v = frame[c]
        cols[c] = (pa.array(np.round(v.to_numpy(dtype=float), _CSV_DECIMALS[c])) if c in _CSV_DECIMALS
                   else pa.array(v.astype(str).to_numpy(dtype=object)))
    table = pa.table(cols)
    header = (",".join(table.column_names) + "\n").encode("utf-8")
    try:  # unquoted (smaller, like logger exports); texts holding a delimiter or quote are quoted
        sink = pa.BufferOutputStream()
        pacsv.write_csv(table, sink, write_options=pacsv.WriteOptions(include_header=False, quoting_style="none"))
    except pa.ArrowInvalid:
        sink = pa.BufferOutputStream()
        pacsv.write_csv(table, sink, write_options=pacsv.WriteOptions(include_header=False, quoting_style="needed"))
    data = header + sink.getvalue().to_pybytes()
    if path is None:
        return data
    Path(path).write_bytes(data)
    return None


@dataclass(frozen=True)
class SyntheticLog:
    """A synthetic raw log and the ground truth of its conditions.

    Attributes
    ----------
    log : pandas.DataFrame
        Canonical log columns (``time_s`` ... ``travel_speed_m_per_s``, ``field``, ``label``).
    truth : pandas.DataFrame
        One row per condition: :data:`SUMMARY_COLUMNS` from
        ``simulate_at_travel_speed`` at the settled engine speed, plus ``label``,
        ``set_engine_speed_rpm``, ``displacement_ratio``, ``load_on_s``, ``steady_from_s``,
        ``load_off_s``, ``cavitation`` and ``spikes``.
    spikes : numpy.ndarray of bool
        Samples of the fuel supply channel carrying an injected cavitation spike.
    sampling_rate_hz : float
        [Hz]
    noise : dict
        Sensor noise used (:data:`SYNTHETIC_NOISE`, or zeros when noise was off).
    """

    log: pd.DataFrame
    truth: pd.DataFrame
    spikes: np.ndarray
    sampling_rate_hz: float
    noise: dict

    def to_csv(self, path=None):
        """CSV of the log (see :func:`write_log_csv`); bytes when no path is given."""
        return write_log_csv(self.log, path)


def synthetic_conditions(seed=0, n_conditions=6, field="S1"):
    """Random field conditions like the study's (levers near 2000/2300/2600 rpm, 0.1-0.4 m/s).

    Parameters
    ----------
    seed : int
        Random seed [-].
    n_conditions : int
        Number of conditions [-].
    field : str
        Field label.

    Returns
    -------
    pandas.DataFrame
        ``label, set_engine_speed_rpm [rpm], travel_speed_m_per_s [m/s], pump_pressure_bar [bar],
        sprocket_torque_nm [N m], left_share [-], steady_s [s], pause_s [s], cavitation [bool]``.
    """
    rng = np.random.default_rng(seed)
    k = int(n_conditions)
    levels = np.array([2000.0, 2300.0, 2600.0])
    bands = np.array([0.1, 0.2, 0.3])
    combo = rng.permutation(np.arange(9))
    combo = np.concatenate([combo, rng.integers(0, 9, max(0, k - 9))])[:k]
    set_speed = levels[combo // 3] + rng.uniform(-40, 40, k)
    travel = bands[combo % 3] + rng.uniform(0.02, 0.08, k)
    return pd.DataFrame({
        "label": [f"{field}-{i + 1}" for i in range(k)],
        "set_engine_speed_rpm": set_speed,
        "travel_speed_m_per_s": travel,
        "pump_pressure_bar": rng.uniform(140.0, 152.0, k),
        "sprocket_torque_nm": rng.uniform(641.0, 788.0, k),
        "left_share": rng.uniform(0.47, 0.53, k),
        "steady_s": rng.uniform(32.0, 42.0, k),
        "pause_s": rng.uniform(6.0, 9.0, k),
        "cavitation": rng.random(k) < 0.5,
    })


def _hold(values, events):
    """Sample-and-hold: each sample takes ``values`` at the latest event index (vectorised)."""
    idx = np.where(events, np.arange(values.size), 0)
    return values[np.maximum.accumulate(idx)]


def synthetic_log(seed=0, n_conditions=6, *, sampling_rate_hz=300.0, calibration=None, field="S1", conditions=None,
                  noise=True, droop_rpm_per_kw=12.0, settle_s=6.0, spike_rate_per_s=2.0):
    """A SYNTHETIC raw log built from the calibrated model, with known truth per condition.

    Each condition: a no-load pause in which the engine lever moves to its new setting, then
    the conveyors engage and the HST lever ramps the displacement up; the engine speed dips under
    the load (mechanical governor: second-order response, damping 0.45, 1.5 rad/s) and settles at
    ``set - droop * P_e``; after the steady part the machine stops. True powers and fuel come from
    :func:`collector_model.model.simulation.simulate_at_travel_speed` at the settled engine speed.
    Sensors: photodetector engine speed updated once per revolution with jitter, 3600 pulse/rev
    encoders counted per sample (speed quantisation), strain-gauge torque with noise and
    track-link ripple, pressure 0.5 % of 250 bar, flow 0.4 %, fuel flowmeters 0.75 % of 4 L/min
    on both lines, GPS speed updated at 8 Hz (steps); cavitation spikes on the fuel supply line in
    the conditions flagged ``cavitation`` (3-15 ms long, 0.3-1.5 L/min high).

    Parameters
    ----------
    seed : int
        Random seed [-].
    n_conditions : int, default 6
        Number of conditions when ``conditions`` is not given [-].
    sampling_rate_hz : float, default 300
        Log sampling rate [Hz].
    calibration : Calibration, optional
        Model the log is built from; the default calibration when omitted.
    field : str, default "S1"
        Field label written in the log.
    conditions : pandas.DataFrame, optional
        As returned by :func:`synthetic_conditions`.
    noise : bool, default True
        Sensor noise, quantisation, sample-and-hold and spikes; False gives the true signals.
    droop_rpm_per_kw : float, default 12
        Governor droop [rpm/kW].
    settle_s : float, default 6
        Time after load-on counted as settling in the truth's ``steady_from_s`` [s].
    spike_rate_per_s : float, default 2
        Cavitation spikes per second in flagged conditions [1/s].

    Returns
    -------
    SyntheticLog
    """
    from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed

    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
    cal = calibration if calibration is not None else _default_calibration()
    cond = synthetic_conditions(seed, n_conditions, field) if conditions is None else conditions.reset_index(drop=True)
    fs = float(sampling_rate_hz)
    k = len(cond)
    scen = [Scenario(pump_pressure_bar=float(p), sprocket_torque_nm=float(tq))
            for p, tq in zip(cond["pump_pressure_bar"], cond["sprocket_torque_nm"], strict=True)]
    # Settled engine speed: N = N_set - droop * P_e(N, V), fixed point (contraction), per condition.
    n_f = cond["set_engine_speed_rpm"].to_numpy(dtype=float).copy()
    v_f = cond["travel_speed_m_per_s"].to_numpy(dtype=float)
    truth_sim = [None] * k
    for i in range(k):  # loop over conditions
        for _ in range(40):
            sim = simulate_at_travel_speed(n_f[i], v_f[i], cal, scen[i])
            n_f[i] = cond["set_engine_speed_rpm"].iloc[i] - droop_rpm_per_kw * float(sim.engine_power_kw)
        truth_sim[i] = simulate_at_travel_speed(n_f[i], v_f[i], cal, scen[i])
    x_f = np.array([float(r.displacement_ratio) for r in truth_sim])
    ph_in = np.array([float(r.hydraulic_input_power_kw) for r in truth_sim])
    pd_in = np.array([float(r.driving_input_power_kw) for r in truth_sim])
    # Timeline: pause (lever moved 1.0-2.5 s into it), load on, steady, stop.
    pause = cond["pause_s"].to_numpy(dtype=float)
    work = settle_s + 1.5 + cond["steady_s"].to_numpy(dtype=float)
    t_start = np.concatenate(([0.0], np.cumsum(pause + work)[:-1]))
    t_on = t_start + pause
    t_off = t_on + work
    total = t_off[-1] + 5.0
    n = int(np.ceil(total * fs))
    t = np.arange(n) / fs
    set_prev = np.concatenate(([cond["set_engine_speed_rpm"].iloc[0]], cond["set_engine_speed_rpm"].to_numpy()[:-1]))
    knots = lambda times, values: np.interp(t, np.ravel(times), np.ravel(values))  # noqa: E731
    n_set = knots(np.column_stack([t_start + 1.0, t_start + 2.5]),
                  np.column_stack([set_prev, cond["set_engine_speed_rpm"].to_numpy()]))
    ramp_x = [t_on, t_on + 1.5, t_off - 1.0, t_off]
    ramp_l = [t_on, t_on + 0.5, t_off - 0.5, t_off]
    one = np.ones(k)
    x_frac = knots(np.column_stack(ramp_x), np.column_stack([0 * one, one, one, 0 * one]))
    load = knots(np.column_stack(ramp_l), np.column_stack([0 * one, one, one, 0 * one]))
    seg = np.clip(np.searchsorted(t_start, t, side="right") - 1, 0, k - 1)
    x = x_frac * x_f[seg]
    p_ff = load * ph_in[seg] + x_frac * pd_in[seg]
    target = n_set - droop_rpm_per_kw * p_ff
    zeta, wn = 0.45, 1.5
    b, a = signal.bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs)
    n_true = signal.lfilter(b, a, target - target[0]) + target[0]
    # True signals from the model, per condition (scalar pressure/torque scenario each).
    q = np.zeros(n)
    v = np.zeros(n)
    n_d = np.zeros(n)
    p_e = np.zeros(n)
    bounds = np.searchsorted(t, np.concatenate((t_start, [np.inf])))
    for i in range(k):
        sl = slice(bounds[i], bounds[i + 1])
        sim = simulate(n_true[sl], x[sl], cal, scen[i])
        q[sl], v[sl], n_d[sl] = sim.pump_flow_l_per_min * load[sl], sim.travel_speed_m_per_s, sim.sprocket_speed_rpm
        p_e[sl] = sim.hydraulic_input_power_kw * load[sl] + sim.driving_input_power_kw
    fuel_kg_h = engine.fuel_rate(n_true, p_e, cal.willans)
    net_l_min = fuel_kg_h / DEFAULT_FUEL_DENSITY_KG_PER_L / 60.0
    supply = 0.12 * n_true / 1000.0 + 0.05  # feed pump delivery rises with engine speed [L/min]
    pressure = 2.0 + (cond["pump_pressure_bar"].to_numpy()[seg] - 2.0) * load
    torque = cond["sprocket_torque_nm"].to_numpy()[seg] * x_frac
    share = cond["left_share"].to_numpy()[seg]
    nz = SYNTHETIC_NOISE if noise else {key: 0.0 for key in SYNTHETIC_NOISE}
    spikes = np.zeros(n, dtype=bool)
    spike_add = np.zeros(n)
    if noise:
        gauss = lambda sd: rng.normal(0.0, sd, n)  # noqa: E731
        revs = np.cumsum(n_true / 60.0 / fs) + rng.random()
        events = np.diff(np.floor(revs), prepend=np.floor(revs[0])) > 0
        events[0] = True
        eng = _hold(n_true + gauss(nz["engine_speed_rpm"]), events)
        ppr = SYNTHETIC_NOISE["encoder_pulses_per_rev"]
        side_speed = []
        for _side in range(2):
            angle = np.cumsum(n_d / 60.0 / fs) + rng.random()
            counts = np.floor(angle * ppr)
            side_speed.append(np.diff(counts, prepend=np.floor((angle[0] - n_d[0] / 60.0 / fs) * ppr)) * fs * 60.0 / ppr)
        phase = np.cumsum(10.0 * n_d / 60.0 / fs) * 2 * np.pi
        ripple = nz["torque_ripple_fraction"]
        t_left = torque * share * (1 + ripple * np.sin(phase + rng.uniform(0, 2 * np.pi))) + gauss(nz["sprocket_torque_nm"])
        t_right = (torque * (1 - share) * (1 + ripple * np.sin(phase + rng.uniform(0, 2 * np.pi)))
                   + gauss(nz["sprocket_torque_nm"]))
        gps_events = np.diff(np.floor(t * nz["gps_rate_hz"]), prepend=-1.0) > 0
        gps = _hold(np.abs(v + gauss(nz["gps_m_per_s"])), gps_events)
        # Cavitation spikes: Poisson arrivals in flagged conditions while loaded, 1-4 samples long.
        cav = cond["cavitation"].to_numpy(dtype=bool)[seg] & (load > 0.99)
        n_spikes = rng.poisson(spike_rate_per_s * cav.sum() / fs)
        where = rng.choice(np.flatnonzero(cav), size=min(n_spikes, int(cav.sum())), replace=False) if cav.any() else []
        where = np.asarray(where, dtype=np.int64)
        lengths = np.maximum(1, np.round(rng.uniform(0.003, 0.015, where.size) * fs)).astype(np.int64)  # 3-15 ms
        marks = np.zeros(n + 1)
        np.add.at(marks, where, 1)
        np.add.at(marks, np.minimum(where + lengths, n), -1)
        spikes = np.cumsum(marks)[:n] > 0
        spike_add = np.where(spikes, rng.uniform(0.3, 1.5, n), 0.0)
        meas = {
            "engine_speed_rpm": eng,
            "sprocket_speed_left_rpm": side_speed[0], "sprocket_speed_right_rpm": side_speed[1],
            "sprocket_torque_left_nm": t_left, "sprocket_torque_right_nm": t_right,
            "pump_pressure_bar": pressure + gauss(nz["pump_pressure_bar"]),
            "pump_flow_l_per_min": np.maximum(q + gauss(nz["pump_flow_l_per_min"]), 0.0),
            "fuel_supply_l_per_min": supply + gauss(nz["fuel_l_per_min"]) + spike_add,
            "fuel_return_l_per_min": supply - net_l_min + gauss(nz["fuel_l_per_min"]),
            "travel_speed_m_per_s": gps,
        }
    else:
        meas = {
            "engine_speed_rpm": n_true, "sprocket_speed_left_rpm": n_d, "sprocket_speed_right_rpm": n_d,
            "sprocket_torque_left_nm": torque * share, "sprocket_torque_right_nm": torque * (1 - share),
            "pump_pressure_bar": pressure, "pump_flow_l_per_min": q, "fuel_supply_l_per_min": supply,
            "fuel_return_l_per_min": supply - net_l_min, "travel_speed_m_per_s": v,
        }
    label_codes = np.where((t >= t_on[seg]) & (t < t_off[seg]), seg, k)
    labels = pd.Categorical.from_codes(label_codes, categories=[*cond["label"].astype(str), ""])
    log = pd.DataFrame({"time_s": t, **meas})
    log["field"] = pd.Categorical.from_codes(np.zeros(n, dtype=np.int64), categories=[str(field)])
    log["label"] = labels
    truth = pd.DataFrame({
        "field": str(field),
        "engine_speed_rpm": n_f,
        "travel_speed_m_per_s": [float(r.travel_speed_m_per_s) for r in truth_sim],
        "pump_pressure_bar": cond["pump_pressure_bar"].to_numpy(dtype=float),
        "pump_flow_l_per_min": [float(r.pump_flow_l_per_min) for r in truth_sim],
        "sprocket_torque_nm": cond["sprocket_torque_nm"].to_numpy(dtype=float),
        "sprocket_speed_rpm": [float(r.sprocket_speed_rpm) for r in truth_sim],
        "hydraulic_power_kw": [float(r.hydraulic_power_kw) for r in truth_sim],
        "driving_power_kw": [float(r.driving_power_kw) for r in truth_sim],
        "fuel_rate_kg_per_h": [float(r.fuel_rate_kg_per_h) for r in truth_sim],
        "engine_power_kw": [float(r.engine_power_kw) for r in truth_sim],
        "label": cond["label"].astype(str).to_numpy(),
        "set_engine_speed_rpm": cond["set_engine_speed_rpm"].to_numpy(dtype=float),
        "displacement_ratio": x_f,
        "load_on_s": t_on, "steady_from_s": t_on + settle_s, "load_off_s": t_off,
        "cavitation": cond["cavitation"].to_numpy(dtype=bool),
        "spikes": np.bincount(seg[spikes & np.r_[True, ~spikes[:-1]]], minlength=k),
    })
    return SyntheticLog(log, truth, spikes, fs, dict(nz))


#: The example logs shipped in data/ (file name, seed offset, conditions, sampling rate, field).
EXAMPLE_LOGS = (("example_log_synthetic_1.csv", 0, 3, 300.0, "S1"),
                ("example_log_synthetic_2.csv", 1, 6, 100.0, "S2"))


def write_example_logs(out_dir, seed=0, calibration=None):
    """Write the two SYNTHETIC example logs and their ground truth to a directory.

    Parameters
    ----------
    out_dir : str or Path
        Directory (created when missing).
    seed : int, default 0
        Base random seed; the files use ``seed`` and ``seed + 1``.
    calibration : Calibration, optional
        Model the logs are built from; the default calibration when omitted.

    Returns
    -------
    list of Path
        The files written: the logs and ``example_log_truth_synthetic.csv``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written, truths = [], []
    for file_name, offset, k, rate, fld in EXAMPLE_LOGS:
        syn = synthetic_log(seed + offset, k, sampling_rate_hz=rate, calibration=calibration, field=fld)
        syn.to_csv(out / file_name)
        written.append(out / file_name)
        truths.append(syn.truth.assign(source=file_name))
    truth_path = out / "example_log_truth_synthetic.csv"
    pd.concat(truths, ignore_index=True).to_csv(truth_path, index=False, float_format="%.6g")
    written.append(truth_path)
    return written


__all__ = [
    "LOG_CHANNELS", "SUMMARY_COLUMNS", "FieldLog", "FilteredLog", "LogSettings", "LogSummary", "SyntheticLog",
    "filter_log", "find_steady_windows", "fuel_mass_rate", "hampel_filter", "hampel_filter_reference",
    "decimation_indices", "match_log_columns", "merge_summaries", "moving_average", "read_log", "read_log_header",
    "result_availability", "rolling_median", "summarize_log", "summarize_logs", "summarize_windows",
    "summary_from_windows", "synthetic_conditions", "synthetic_log", "window_samples",
    "write_example_logs", "write_log_csv",
]

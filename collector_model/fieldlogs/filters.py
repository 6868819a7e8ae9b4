"""Signal filters of a raw log: moving average, rolling median, Hampel filter, net fuel, display decimation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view
from scipy import ndimage

from collector_model.budget import MAX_WINDOW_SAMPLES, check_budget
from collector_model.defaults import FUEL_DENSITY_KG_PER_L as DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.errors import InputError
from collector_model.fieldlogs.reading import FieldLog
from collector_model.fieldlogs.settings import LogSettings
from collector_model.inputs.spec import study_machine
from collector_model.inputs.units import check_fuel_density
from collector_model.model import driving


def window_samples(window_s, sampling_rate_hz):
    """Odd number of samples of a centred window of ``window_s`` seconds: ``2 round(window_s fs / 2) + 1``.

    Parameters
    ----------
    window_s : float
        Window length [s].
    sampling_rate_hz : float
        Sampling rate [Hz].
    """
    with np.errstate(over="ignore"):
        half = np.round(float(window_s) * float(sampling_rate_hz) / 2.0)
    check_budget("the filter window", "the window length [s] or the log's sampling rate", 2 * half + 1,
                 limit=MAX_WINDOW_SAMPLES)
    return 2 * int(half) + 1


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
    c = np.empty(n + 1)
    c[0] = 0.0
    np.cumsum(x - offset, out=c[1:])
    out = np.empty(n)
    w = 2 * h + 1
    if n >= w:  # whole windows by slices: no index arrays (a one-hour log's are 8 MB each)
        np.divide(c[w:] - c[:n + 1 - w], w, out=out[h:n - h])
    i = _edge_indices(n, h)  # the windows truncated at the ends
    lo = np.maximum(i - h, 0)
    hi = np.minimum(i + h + 1, n)
    out[i] = (c[hi] - c[lo]) / (hi - lo)
    out += offset
    return out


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


#: Deviations of the rolling MAD held at a time [bytes]: a block of windows that stays in a core's cache (a block of
#: 32,768 windows was 24 MB for 0.3 s at 300 Hz, and its partition a second copy: 35 % more time measured, and two
#: worker processes summarising logs side by side competed for the memory bus).
MAD_BLOCK_BYTES = 1 << 20


def _rolling_mad(x, med, h, block_bytes=MAD_BLOCK_BYTES):
    """Exact ``median_j |x_j - med_i|`` over each sample's centred window (truncated at the ends)."""
    n = x.size
    mad = np.empty(n)
    w = 2 * h + 1
    if n >= w:
        view = sliding_window_view(x, w)  # row k is the window centred at k + h
        chunk = max(64, block_bytes // (8 * w))
        for start in range(0, view.shape[0], chunk):  # loop over blocks of windows, not samples
            rows = view[start:start + chunk]
            dev = np.subtract(rows, med[start + h:start + h + rows.shape[0], None])
            np.abs(dev, out=dev)
            dev.partition(h, axis=1)  # in place: the block is its own scratch
            mad[start + h:start + h + rows.shape[0]] = dev[:, h]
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
    fuel_density_kg_per_l : float, default :data:`collector_model.defaults.FUEL_DENSITY_KG_PER_L`
        Fuel density [kg/L].
    """
    check_fuel_density(fuel_density_kg_per_l)
    net = np.asarray(fuel_supply_l_per_min, dtype=float) - np.asarray(fuel_return_l_per_min, dtype=float)
    return net * 60.0 * fuel_density_kg_per_l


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
        Samples within a filter half-width of a gap, and the two samples either side of it (never averaged).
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
               sprocket_pitch_diameter_mm=None):
    """Smooth speeds, despike fuel supply, form net fuel and the summed/averaged drive channels.

    Parameters
    ----------
    log : FieldLog
        From :func:`read_log`.
    settings : LogSettings, optional
        Filter windows (seconds) and Hampel threshold.
    fuel_density_kg_per_l : float, default :data:`collector_model.defaults.FUEL_DENSITY_KG_PER_L`
        Fuel density [kg/L].
    sprocket_pitch_diameter_mm : float, optional
        Converts between sprocket speed and travel speed when one of them is missing [mm]; the study
        machine's when not given.

    Returns
    -------
    FilteredLog
    """
    s = settings or LogSettings()
    check_fuel_density(fuel_density_kg_per_l, log.name)
    if sprocket_pitch_diameter_mm is None:
        sprocket_pitch_diameter_mm = study_machine().sprocket_pitch_diameter_mm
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
        out["travel_speed_m_per_s"] = driving.travel_speed_from_sprocket_speed(out["sprocket_speed_rpm"],
                                                                               sprocket_pitch_diameter_mm)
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
        out["fuel_rate_kg_per_h"] = fuel_mass_rate(out["fuel_supply_l_per_min"], out["fuel_return_l_per_min"],
                                                   fuel_density_kg_per_l)
    unusable = np.zeros(n, dtype=bool)
    if log.gaps.size:
        guard = max(max(w_speed, w_travel, w_hampel) // 2, 1)  # at least the two samples either side of the gap
        marks = np.zeros(n + 1)
        np.add.at(marks, np.maximum(log.gaps - guard, 0), 1)
        np.add.at(marks, np.minimum(log.gaps + guard, n), -1)
        unusable = np.cumsum(marks)[:n] > 0
    frame = pd.DataFrame(out, copy=False)
    for c in ("field", "label"):
        if c in d:
            frame[c] = d[c].array  # stays categorical
    return FilteredLog(frame, log, s, float(fuel_density_kg_per_l), spikes, unusable, tuple(notes))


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

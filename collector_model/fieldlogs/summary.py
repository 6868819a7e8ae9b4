"""Condition summaries of steady windows in the field-test layout, over one or several logs."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.defaults import FUEL_DENSITY_KG_PER_L as DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.errors import InputError
from collector_model.fieldlogs.channels import FIELD_REQUIRED, SUMMARY_COLUMNS
from collector_model.fieldlogs.filters import filter_log
from collector_model.fieldlogs.reading import FieldLog, read_log
from collector_model.fieldlogs.settings import LogSettings
from collector_model.fieldlogs.windows import find_steady_windows
from collector_model.model import driving, engine, hydraulics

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
    fuel_density_kg_per_l : float, default :data:`collector_model.defaults.FUEL_DENSITY_KG_PER_L`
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

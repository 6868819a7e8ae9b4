"""Reading raw field logs: format, header matching, the checks of the values and the time base.

The CSV bytes are parsed by :mod:`collector_model.fieldlogs.csv_engine` (pyarrow); a log given as a DataFrame of
cells (the other formats' readers) takes the same checks.

Log format
----------
A CSV file (``,``, ``;`` or tab separated, ``.`` or ``,`` decimals, one header row, one record
per line) with a time column and channels. Canonical names (units in the names)::

    time_s, engine_speed_rpm, sprocket_speed_left_rpm, sprocket_speed_right_rpm,
    sprocket_torque_left_nm, sprocket_torque_right_nm, pump_pressure_bar, pump_flow_l_per_min,
    fuel_supply_l_per_min, fuel_return_l_per_min, travel_speed_m_per_s [, field, label]

Headers are matched by :func:`~collector_model.inputs.columns.match_headers`: the canonical name, a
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

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.budget import MAX_SAMPLING_RATE_HZ
from collector_model.errors import InputError
from collector_model.fieldlogs.arrow_columns import text_encoding, to_categorical
from collector_model.fieldlogs.channels import LOG_CHANNELS, REQUIRED_CHANNELS, result_availability
from collector_model.fieldlogs.csv_engine import csv_header, read_csv_columns
from collector_model.fieldlogs.settings import LogSettings
from collector_model.inputs.columns import match_headers, normalise_header
from collector_model.inputs.text import source_bytes, source_name, utf8_bytes
from collector_model.inputs.units import quantity_of, reading_unit, unit_aliases, unit_from_header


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


#: Below this sampling rate [Hz] a log's time is probably not in the unit its header says (ms read as s).
MIN_LOGGER_RATE_HZ = 1.0


#: How much of a log file :func:`read_log_header` reads [bytes]: more than the blank lines a header may follow (the
#: first 64 KiB, or the file is taken for empty) and its longest line (1 MiB), so the header is the whole file's.
HEADER_READ_BYTES = 2 << 20


def read_log_header(source, name=None):
    """Header cells of a log (path, bytes or file object) as written, without reading the data rows (only its first
    :data:`HEADER_READ_BYTES`: an archive's one-hour log is 80 MB).

    Raises InputError for an empty, binary or Excel file or one without a header row.
    """
    name = source_name(source, name)
    header = csv_header(utf8_bytes(source_bytes(source, HEADER_READ_BYTES), limit=1 << 20), name)[0]
    if not any(header):
        raise InputError("the file has no header row", file=name, row=0, expected="a header row naming the columns")
    return header


#: Log channels whose unit the header must say or the user choose (volume flows, logged per minute or per hour).
ASK_UNIT_CHANNELS = ("pump_flow_l_per_min", "fuel_supply_l_per_min", "fuel_return_l_per_min")


def match_log_columns(headers, column_map=None, units=None, name=None, require=True, ask_units=True):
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
    ask_units : bool, default True
        Raise when a channel of :data:`ASK_UNIT_CHANNELS` is matched under a header that writes no unit and is
        not the canonical name, unless ``units`` gives it; False leaves its unit None (a mapping to complete).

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
        found_units[canonical] = unit_from_header(headers[hits[0]], quantity_of(canonical))[1]
    free = {c: ch.synonyms for c, ch in LOG_CHANNELS.items() if c not in mapping and c not in excluded}
    units_of = {c: unit_aliases(quantity_of(c)) for c in free}
    for canonical, (i, unit) in match_headers(headers, free, units=units_of, taken=taken).items():
        mapping[canonical], found_units[canonical] = i, unit
        taken.add(i)
    for canonical, unit in (units or {}).items():
        if canonical not in LOG_CHANNELS:
            raise InputError(f"unknown log channel '{canonical}' in the units", file=name, column=canonical,
                             expected=f"one of {', '.join(LOG_CHANNELS)}")
        header = headers[mapping[canonical]] if canonical in mapping else ""
        found_units[canonical] = reading_unit(canonical, header, unit or None, name) if unit else None
        if not LOG_CHANNELS[canonical].units:
            raise InputError(f"unknown unit '{unit}'", file=name, column=canonical, expected="no unit (text)")
    for canonical, i in mapping.items():
        ch = LOG_CHANNELS[canonical]
        if not ch.numeric:
            found_units.pop(canonical, None)
            continue
        if found_units.get(canonical) is None:
            unsaid = norm[i] != normalise_header(canonical) and unit_from_header(headers[i], quantity_of(canonical))[1] is None
            if canonical in ASK_UNIT_CHANNELS and unsaid:
                if ask_units:  # asked, never assumed
                    raise InputError(f"the header '{headers[i]}' does not say its unit (per minute or per hour)",
                                     file=name, column=canonical,
                                     expected=f"a unit in the header (for example '{headers[i]} (L/min)') or the unit "
                                              f"chosen for {canonical} (the Logs page's unit; --unit {canonical}=UNIT "
                                              f"on the command line), UNIT one of {', '.join(ch.units)}")
                found_units[canonical] = None
                continue
            found_units[canonical] = ch.unit
            if unsaid:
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
    name = source_name(source, name)
    data = utf8_bytes(source_bytes(source))
    header, delimiter, decimal, start = csv_header(data, name)
    encoding = text_encoding(data[:max(start, data.rfind(b"\n", 0, 65536) + 1)])
    if not any(header):
        raise InputError("the file has no header row", file=name, row=0, expected="a header row naming the columns")
    mapping, found_units, notes = _match_checked(header, column_map, units, name)
    if progress:
        progress(0.0, f"reading {name}")
    columns, n_rows, _ = read_csv_columns(data, start, header, mapping, delimiter, decimal, name, progress)
    if n_rows == 0:
        raise InputError("the file has a header but no data rows", file=name, expected="data rows below the header")
    out = {}
    for canonical, column in columns.items():
        if LOG_CHANNELS[canonical].numeric:
            out[canonical] = column
        else:
            out[canonical] = to_categorical(column, encoding, name, header[mapping[canonical]])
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
            out[canonical] = _text_channel(raw)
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
    notes += list(frame.attrs.get("notes", ()))
    return _finish_log(out, header, mapping, found_units, notes, name, s)


def _text_channel(raw):
    """A text channel as a categorical of stripped labels; a categorical's labels are stripped once each
    (a long label repeated over a million rows is not copied a million times)."""
    if not isinstance(raw.dtype, pd.CategoricalDtype):
        raw = raw.astype("string").fillna("").astype("category")
    labels = pd.Series(raw.cat.categories.astype(str), dtype=object).str.strip().to_numpy(dtype=object)
    codes = raw.cat.codes.to_numpy()
    unique, inverse = np.unique(np.append(labels, ""), return_inverse=True)
    mapped = inverse[np.where(codes < 0, len(labels), codes)]
    return pd.Categorical.from_codes(mapped, categories=unique)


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
        factor = ch.units[found_units.get(canonical, ch.unit)].factor
        columns[canonical] = values * factor if factor != 1.0 else values
        _check_range(columns[canonical], ch, name, header[mapping[canonical]], found_units.get(canonical, ch.unit))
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


def _check_range(values, ch, name, header, unit):
    """Refuse samples beyond the channel's physical range (``ch.bounds``), naming the rows."""
    low, high, _inclusive = ch.bounds
    bad = (values < low) | (values > high)
    if bad.any():
        rows = np.flatnonzero(bad)
        shown = f"{values[rows[0]]:.6g} {ch.unit}" + (f" (converted from {unit})" if unit != ch.unit else "")
        raise InputError(f"value {shown} in column '{header}' is beyond the physical range of the channel: not a "
                         "reading (a time stamp, flag or integer maximum stored here, or a wrong unit?)", file=name,
                         column=ch.name, row=(rows + 1).tolist(),
                         expected=f"{ch.description} from {low:g} to {high:g}; check the unit (units=...) and "
                                  "the column mapped to it")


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
    if rate < MIN_LOGGER_RATE_HZ:
        notes.append(f"the time step is {step:.4g} s ({rate:.4g} Hz), long for a data logger: if the time column "
                     f"'{time_header}' is in milliseconds, name it time_ms (or choose its unit)")
    if not rate <= MAX_SAMPLING_RATE_HZ:
        raise InputError(f"the sampling rate is {rate:.4g} Hz (median time step {step:.4g} s)", file=name, column="time_s",
                         expected=f"at most {MAX_SAMPLING_RATE_HZ:,.0f} Hz: average the log to a lower rate, or check "
                                  "the time unit")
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

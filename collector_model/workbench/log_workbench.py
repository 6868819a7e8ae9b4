"""Actions and tables behind the dashboard's Logs page, free of any user-interface library.

A raw log goes through the core of :mod:`collector_model.fieldlogs` in three steps that a page can cache
separately: :func:`read` (parse and check the file, the slow part), :func:`filtered` (moving
averages, Hampel filter, net fuel) and :func:`log_summary` (steady windows and their means). Windows
the user leaves out are dropped from the summary by :func:`leave_out`; :func:`use_as_field_dataset`
puts the result in the workbench as the field dataset (validated like an uploaded field table, then
recalibrated). Every function takes plain values or the core's objects and returns results or raises
:class:`~collector_model.errors.InputError`; nothing here keeps state.
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, fields, replace

import numpy as np
import pandas as pd

from collector_model import fieldlogs
from collector_model.inputs.datasets import LOADERS
from collector_model.inputs.spec import DATA_DIR
from collector_model.studies.duty_cycle import evaluate_log_duty_cycle
from collector_model.workbench import state as workbench

#: Marks the shipped example logs everywhere they are shown: they are made by the model, not measured.
SYNTHETIC = "SYNTHETIC"


@dataclass(frozen=True)
class LogFile:
    """A log file's bytes with its name and content digest (the cache key of everything derived)."""

    name: str
    data: bytes
    digest: str
    synthetic: bool = False


@dataclass(frozen=True)
class Outcome:
    """A result or the text of the InputError that prevented it (so that failures can be cached too)."""

    value: object = None
    error: str | None = None


def log_file(name, data, synthetic=False):
    """:class:`LogFile` of uploaded bytes."""
    data = bytes(data)
    return LogFile(str(name), data, hashlib.sha256(data).hexdigest(), bool(synthetic))


@functools.lru_cache(maxsize=1)
def example_log_files():
    """The SYNTHETIC example logs shipped in ``data/`` (see ``data/README.md``)."""
    return tuple(log_file(name, (DATA_DIR / name).read_bytes(), synthetic=True) for name, *_ in fieldlogs.EXAMPLE_LOGS)


def example_log_description():
    """One line per shipped example log: file, conditions, sampling rate, field."""
    return [f"{name}: {k} conditions at {rate:g} Hz, field {fld}" for name, _seed, k, rate, fld in fieldlogs.EXAMPLE_LOGS]


# ---------------------------------------------------------------------------------------------
# Columns
# ---------------------------------------------------------------------------------------------


def header(file):
    """Header cells of a log file as written (raises InputError for an empty, binary or header-less file)."""
    return fieldlogs.read_log_header(file.data, file.name)


def auto_mapping(headers):
    """Automatic ``{canonical: header}`` and ``{canonical: unit}`` of a log's headers (required ones may be absent)."""
    mapping, units, _notes = fieldlogs.match_log_columns(list(headers), require=False, ask_units=False)
    return {c: headers[i] for c, i in mapping.items()}, {c: units.get(c) for c in mapping}


def channels():
    """``{canonical: (description, required, unit labels)}`` of every log channel, in file order."""
    return {c.name: (c.description, c.name in fieldlogs.REQUIRED_CHANNELS, tuple(c.units))
            for c in fieldlogs.LOG_CHANNELS.values()}


# ---------------------------------------------------------------------------------------------
# Settings
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SettingField:
    """How one numeric :class:`~collector_model.fieldlogs.LogSettings` field is offered for editing."""

    name: str
    label: str
    unit: str
    group: str
    min_value: float
    step: float
    fmt: str = "%.2f"
    help: str = ""


#: Groups of settings (the processing stages of LogSettings), in the order shown; the read group is applied
#: when the file is parsed.
SETTING_GROUPS = {"read": "Time base", "filter": "Filters", "windows": "Steady windows"}

#: Display format and step of each numeric setting; label, unit, help and bounds come from LogSettings.
SETTING_FORMATS = {
    "gap_factor": ("%.2f", 0.1), "expected_sampling_rate_hz": ("%.3f", 1.0), "rate_tolerance": ("%.4f", 0.01),
    "speed_smoothing_s": ("%.3f", 0.1), "travel_smoothing_s": ("%.3f", 0.1), "hampel_window_s": ("%.3f", 0.01),
    "hampel_n_sigmas": ("%.2f", 0.5), "hampel_scale": ("%.4f", 0.01), "engine_speed_tolerance_rpm": ("%.1f", 5.0),
    "travel_speed_tolerance_m_per_s": ("%.3f", 0.005), "min_duration_s": ("%.1f", 1.0),
    "min_travel_speed_m_per_s": ("%.3f", 0.01), "settle_engine_speed_rpm": ("%.1f", 1.0),
    "settle_travel_speed_m_per_s": ("%.4f", 0.005), "settle_persistence_s": ("%.3f", 0.1), "edge_guard_s": ("%.2f", 0.1),
}


def _setting_field(f):
    m = f.metadata
    fmt, step = SETTING_FORMATS[f.name]
    # an exclusive lower bound is nudged inside by the last digit shown
    nudge = 0.0 if m["low_inclusive"] else 10.0 ** -int(fmt[2:-1])
    return SettingField(f.name, m["label"], m["unit"], m["stage"], m["low"] + nudge, step, fmt, m["help"])


_LOG_SETTINGS = fields(fieldlogs.LogSettings)

#: Choices of the text settings: field -> {value: description}.
SETTING_CHOICES = {f.name: dict(f.metadata["choices"]) for f in _LOG_SETTINGS if "choices" in f.metadata}

#: Label of every setting.
SETTING_LABELS = {f.name: f.metadata["label"] for f in _LOG_SETTINGS}

#: Numeric settings, from the LogSettings field metadata.
SETTING_FIELDS = tuple(_setting_field(f) for f in _LOG_SETTINGS if "choices" not in f.metadata)

_GROUP_OF = {f.name: f.metadata["stage"] for f in _LOG_SETTINGS}


def default_settings():
    """``{field: value}`` of the default LogSettings."""
    return dict(settings_items(fieldlogs.LogSettings()))


def settings_from_values(values):
    """LogSettings from ``{field: value}`` (numbers as floats, None where allowed); raises InputError."""
    clean = {}
    for name, value in dict(values).items():
        if name in SETTING_CHOICES or value is None:
            clean[name] = value
        else:
            clean[name] = float(value)
    return fieldlogs.LogSettings(**clean)


def settings_items(settings, group=None):
    """Settings as a tuple of ``(field, value)`` pairs (a plain cache key), optionally of one group only."""
    return tuple((f.name, getattr(settings, f.name)) for f in fields(settings)
                 if group is None or _GROUP_OF.get(f.name) == group)


# ---------------------------------------------------------------------------------------------
# Processing
# ---------------------------------------------------------------------------------------------


def read(file, column_map, units, settings, progress=None):
    """Read and check a log file (:func:`collector_model.fieldlogs.read_log`); raises InputError.

    ``column_map`` gives a header (or "" to leave the channel out) for every channel the user
    decided on; ``units`` gives a unit label for channels recorded in another unit.
    """
    return fieldlogs.read_log(file.data, name=file.name, column_map=column_map, units=units, settings=settings,
                         progress=progress)


def filtered(log, settings, fuel_density_kg_per_l, sprocket_pitch_diameter_mm):
    """:func:`collector_model.fieldlogs.filter_log` of a read log; raises InputError."""
    return fieldlogs.filter_log(log, settings, fuel_density_kg_per_l=fuel_density_kg_per_l,
                           sprocket_pitch_diameter_mm=sprocket_pitch_diameter_mm)


def log_summary(filtered_log, settings, calibration):
    """Steady windows of a processed log and their summary, without the bulky signals (cacheable).

    Returns a :class:`~collector_model.fieldlogs.LogSummary` whose ``windows`` holds the detected
    windows and whose ``logs`` is empty.
    """
    windows = fieldlogs.find_steady_windows(filtered_log, settings)
    return replace(fieldlogs.summary_from_windows(filtered_log, windows, calibration), logs=())


#: Display formats of table columns by unit suffix (the CSV keeps every digit); the first suffix that matches wins.
UNIT_FORMATS = (("_std", "%.3g"), ("_rpm", "%.0f"), ("_m_per_s", "%.3f"), ("_kg_per_h", "%.3f"), ("_l_per_min", "%.3f"),
                ("_kw", "%.2f"), ("_bar", "%.1f"), ("_nm", "%.0f"), ("_hz", "%.4g"), ("_s", "%.1f"))


def column_formats(columns):
    """``{column: printf format}`` for the numeric columns of a log table named with a unit suffix."""
    out = {}
    for c in columns:
        fmt = next((f for suffix, f in UNIT_FORMATS if str(c).endswith(suffix)), None)
        if fmt:
            out[c] = fmt
    return out


def window_key(log_index, window):
    """Identifier of one steady window of the logs on the page: ``"<log index>:<window number>"``."""
    return f"{int(log_index)}:{int(window)}"


def window_choices(names, summaries):
    """``{window key: label}`` for every detected window of the logs, in order."""
    out = {}
    for i, (name, summary) in enumerate(zip(names, summaries, strict=True)):
        t = summary.table
        labels = dict(zip(t["window"], t["label"], strict=True)) if "label" in t else {}
        for row in summary.windows[0].itertuples():
            out[window_key(i, row.window)] = (f"{name}: {fieldlogs.window_name(row.window, labels.get(row.window))} "
                                              f"({row.start_s:.1f}-{row.end_s:.1f} s, {row.duration_s:.0f} s)")
    return out


def choices_signature(choices):
    """Short digest of a ``{window key: label}`` mapping (changes whenever the detected windows change)."""
    return hashlib.sha256(repr(sorted(choices.items())).encode("utf-8")).hexdigest()[:16]


def windows_of(removed, log_index):
    """Window numbers of one log among the window keys in ``removed``, sorted."""
    prefix = f"{int(log_index)}:"
    return tuple(sorted(int(k[len(prefix):]) for k in removed if k.startswith(prefix)))


def leave_out(summaries, removed):
    """One summary of all logs without the windows in ``removed`` (window keys), with a note for each."""
    removed = set(removed)
    parts = []
    for i, summary in enumerate(summaries):
        table = summary.table
        drop = np.array([window_key(i, w) in removed for w in table["window"]], dtype=bool)
        notes = [f"{name}: {fieldlogs.window_name(w, label)} ({a:.1f}-{b:.1f} s) left out by hand" for name, w, label, a, b
                 in table.loc[drop, ["source", "window", "label", "start_s", "end_s"]].itertuples(index=False)]
        kept = table[~drop].reset_index(drop=True)
        kept.attrs = dict(table.attrs)
        parts.append(replace(summary, table=kept, notes=(*summary.notes, *notes)))
    return fieldlogs.merge_summaries(parts)


def windows_table(summaries, removed):
    """Every detected window of the logs: where it is, its main means and whether it is used."""
    removed = set(removed)
    rows = []
    for i, summary in enumerate(summaries):
        t = summary.table
        for r in t.itertuples():
            rows.append({"used": window_key(i, r.window) not in removed, "source": r.source,
                         "window": fieldlogs.window_name(r.window, r.label), "start_s": r.start_s, "end_s": r.end_s,
                         "duration_s": r.duration_s,
                         "engine_speed_rpm": r.engine_speed_rpm, "travel_speed_m_per_s": r.travel_speed_m_per_s,
                         "fuel_rate_kg_per_h": r.fuel_rate_kg_per_h, "spikes_removed": r.spikes_removed})
    columns = ["used", "source", "window", "start_s", "end_s", "duration_s", "engine_speed_rpm",
               "travel_speed_m_per_s", "fuel_rate_kg_per_h", "spikes_removed"]
    return pd.DataFrame(rows, columns=columns)


def log_info(filtered_log):
    """Small facts of a processed log: samples, sampling rate [Hz], duration [s], spikes removed, gaps."""
    log = filtered_log.log
    return {"samples": len(filtered_log.data), "sampling_rate_hz": float(log.sampling_rate_hz),
            "duration_s": log.duration_s, "spikes_removed": int(filtered_log.spikes.sum()), "gaps": int(log.gaps.size)}


def overview_table(files, outcomes, summaries):
    """One row per log file: status, samples, sampling rate, duration, gaps, windows found and spikes removed.

    ``outcomes`` holds an :class:`Outcome` of :func:`log_info` (or None when the header could not
    be read); ``summaries`` the LogSummary of each loaded log (None for the others).
    """
    rows = []
    for file, outcome, summary in zip(files, outcomes, summaries, strict=True):
        row = {"log": file.name, "synthetic": file.synthetic, "status": "loaded", "samples": None,
               "sampling_rate_hz": None, "duration_s": None, "gaps": None, "windows": None, "spikes_removed": None}
        if outcome is None or outcome.error or summary is None:
            row["status"] = "refused"
        else:
            row.update(outcome.value)
            row["windows"] = len(summary.windows[0])
        rows.append(row)
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# Field dataset
# ---------------------------------------------------------------------------------------------


def summary_source(files):
    """Source text of a summary put in as the field dataset (shown in the sidebar and on the Data page)."""
    names = [f.name for f in files]
    shown = ", ".join(names[:3]) + (f" + {len(names) - 3} more" if len(names) > 3 else "")
    tag = f" ({SYNTHETIC} example logs)" if files and all(f.synthetic for f in files) else (
        f" (includes {SYNTHETIC} example logs)" if any(f.synthetic for f in files) else "")
    return f"log summary: {shown}{tag}"


def field_dataset(summary, source):
    """The summary as a field-test table, checked like an uploaded field CSV; raises InputError."""
    table = summary.field_table()
    return LOADERS["field"](table.to_csv(index=False).encode("utf-8"), name=source)


def use_as_field_dataset(wb, summary, source):
    """A new Workbench with the summary as the field dataset, recalibrated (raises InputError; ``wb`` untouched)."""
    return workbench.apply_table(wb, "field", field_dataset(summary, source), source)


def in_use(wb, summary, source, rtol=1e-6):
    """Whether the workbench's field dataset is this summary (same source, same values)."""
    if wb.datasets.sources.get("field") != source or summary.table.empty:
        return False
    current = wb.datasets.field
    cols = [c for c in fieldlogs.FIELD_REQUIRED if c in current]
    if len(current) != len(summary.table) or len(cols) != len(fieldlogs.FIELD_REQUIRED):
        return False
    return bool(np.allclose(current[cols].to_numpy(float), summary.table[cols].to_numpy(float), rtol=rtol,
                            equal_nan=True))


# ---------------------------------------------------------------------------------------------
# Duty cycle
# ---------------------------------------------------------------------------------------------


def duty_cycle(filtered_log, calibration, step_s):
    """:func:`~collector_model.studies.duty_cycle.evaluate_log_duty_cycle` of a processed log; raises InputError."""
    return evaluate_log_duty_cycle(filtered_log, calibration, None, float(step_s))


def duty_cycle_totals(result):
    """Integrated totals of a log duty cycle, one row per quantity with its unit."""
    err = result.fuel_error_pct
    rows = [
        ("Duration", result.duration_s, "s"),
        ("Distance", result.distance_m, "m"),
        ("Simulated fuel", result.simulated_fuel_kg, "kg"),
        ("Logged fuel", np.nan if result.measured_fuel_kg is None else result.measured_fuel_kg, "kg"),
        ("Simulated - logged fuel", np.nan if err is None else err, "% of logged"),
        ("Time at infeasible points", result.infeasible_time_s, "s"),
    ]
    return pd.DataFrame([{"quantity": q, "value": float(v), "unit": u} for q, v, u in rows])


__all__ = [
    "SETTING_CHOICES", "SETTING_FIELDS", "SETTING_GROUPS", "SETTING_LABELS", "SYNTHETIC", "LogFile", "Outcome", "SettingField",
    "auto_mapping", "channels", "choices_signature", "default_settings", "duty_cycle", "duty_cycle_totals",
    "example_log_description", "example_log_files", "field_dataset", "filtered", "header", "in_use", "leave_out",
    "log_file", "log_info", "log_summary", "overview_table", "read", "settings_from_values", "settings_items", "summary_source",
    "use_as_field_dataset", "window_choices", "window_key", "windows_of", "windows_table",
]

"""Raw field logs: channels, settings, reading, filters, steady windows, condition summaries, synthetic logs.

In the study (article sections 2.4-2.6) every operating condition is a stretch of a 300 Hz log:
rotational speeds are smoothed with a moving average, a Hampel filter removes cavitation spikes
from the fuel supply flow, net fuel is supply minus return flow, and each condition is averaged
once the engine speed has settled after its load-induced drop. This package does the same for any
log an engineer brings, and produces one row per steady window in the layout of the field-test
dataset (:data:`collector_model.inputs.datasets.FIELD_TESTS`), ready for
:func:`~collector_model.identify.calibration.calibrate` and :func:`~collector_model.identify.validation.validate`.

Modules: :mod:`.channels` (channel definitions, synonyms, units, result availability),
:mod:`.settings` (:class:`LogSettings`), :mod:`.reading` (:func:`read_log`, log format, time base) and
:mod:`.csv_engine` (its pyarrow CSV parser),
:mod:`.filters` (moving average, Hampel filter, net fuel, :func:`filter_log`, display decimation),
:mod:`.windows` (:func:`find_steady_windows`), :mod:`.summary` (window means, :class:`LogSummary`,
merging) and :mod:`.synthetic` (SYNTHETIC logs and the shipped examples).
"""

import importlib

#: Where each public name lives: imported at its first use, so finding an archive's logs and answering a rerun
#: from the cache import neither the readers (pyarrow) nor the summary (the model, scipy).
_HOMES = {
    "STATUS_COLUMNS": "archive",
    "VERIFY_MODES": "archive",
    "ArchiveJob": "archive",
    "ArchivePlan": "archive",
    "ArchiveSummary": "archive",
    "PathTemplate": "discovery",
    "discover_logs": "discovery",
    "plan_archive": "archive",
    "run_archive": "archive",
    "summarize_archive": "archive",
    "summarize_archive_file": "archive",
    "ArchiveCache": "cache",
    "file_digest": "cache",
    "FIELD_REQUIRED": "channels",
    "LOG_CHANNELS": "channels",
    "REQUIRED_CHANNELS": "channels",
    "SUMMARY_COLUMNS": "layout",
    "result_availability": "channels",
    "archive_client": "cluster",
    "local_processes": "cluster",
    "needs_cluster": "cluster",
    "FilteredLog": "filters",
    "decimation_indices": "filters",
    "filter_log": "filters",
    "fuel_mass_rate": "filters",
    "hampel_filter": "filters",
    "hampel_filter_reference": "filters",
    "moving_average": "filters",
    "rolling_median": "filters",
    "window_samples": "filters",
    "LOG_FORMATS": "layout",
    "log_format": "formats",
    "memory_needed_bytes": "formats",
    "read_log_table": "formats",
    "FieldLog": "reading",
    "match_log_columns": "reading",
    "read_log": "reading",
    "read_log_header": "reading",
    "LogSettings": "settings",
    "LogSummary": "summary",
    "merge_summaries": "summary",
    "summarize_log": "summary",
    "summarize_logs": "summary",
    "summarize_windows": "summary",
    "summary_from_windows": "summary",
    "EXAMPLE_LOGS": "synthetic",
    "SYNTHETIC_NOISE": "synthetic",
    "SyntheticLog": "synthetic",
    "synthetic_conditions": "synthetic",
    "synthetic_log": "synthetic",
    "write_example_logs": "synthetic",
    "write_log_csv": "synthetic",
    "find_steady_windows": "windows",
    "window_name": "windows",
}

__all__ = [
    "EXAMPLE_LOGS", "FIELD_REQUIRED", "LOG_CHANNELS", "REQUIRED_CHANNELS", "SUMMARY_COLUMNS", "SYNTHETIC_NOISE",
    "FieldLog", "FilteredLog", "LogSettings", "LogSummary", "SyntheticLog",
    "decimation_indices", "filter_log", "find_steady_windows", "window_name", "fuel_mass_rate", "hampel_filter",
    "hampel_filter_reference", "match_log_columns", "merge_summaries", "moving_average", "read_log", "read_log_header",
    "result_availability", "rolling_median", "summarize_log", "summarize_logs", "summarize_windows",
    "summary_from_windows", "synthetic_conditions", "synthetic_log", "window_samples", "write_example_logs",
    "write_log_csv",
]
# Other log formats, and archives of logs summarised in parallel on dask.
__all__ += [
    "LOG_FORMATS", "STATUS_COLUMNS", "VERIFY_MODES", "ArchiveCache", "ArchiveJob", "ArchivePlan", "ArchiveSummary",
    "PathTemplate",
    "archive_client", "discover_logs", "file_digest", "log_format", "memory_needed_bytes", "plan_archive",
    "local_processes", "needs_cluster", "read_log_table", "run_archive", "summarize_archive", "summarize_archive_file",
]


def __getattr__(name):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_HOMES})

"""Raw field logs: channels, settings, reading, filters, steady windows, condition summaries, synthetic logs.

In the study (article sections 2.4-2.6) every operating condition is a stretch of a 300 Hz log:
rotational speeds are smoothed with a moving average, a Hampel filter removes cavitation spikes
from the fuel supply flow, net fuel is supply minus return flow, and each condition is averaged
once the engine speed has settled after its load-induced drop. This package does the same for any
log an engineer brings, and produces one row per steady window in the layout of the field-test
dataset (:data:`collector_model.inputs.datasets.FIELD_TESTS`), ready for
:func:`~collector_model.identify.calibration.calibrate` and :func:`~collector_model.identify.validation.validate`.

Modules: :mod:`.channels` (channel definitions, synonyms, units, result availability),
:mod:`.settings` (:class:`LogSettings`), :mod:`.reading` (:func:`read_log`, log format, time base),
:mod:`.filters` (moving average, Hampel filter, net fuel, :func:`filter_log`, display decimation),
:mod:`.windows` (:func:`find_steady_windows`), :mod:`.summary` (window means, :class:`LogSummary`,
merging) and :mod:`.synthetic` (SYNTHETIC logs and the shipped examples).
"""

from collector_model.fieldlogs.archive import (
    STATUS_COLUMNS,
    VERIFY_MODES,
    ArchiveJob,
    ArchivePlan,
    ArchiveSummary,
    PathTemplate,
    discover_logs,
    plan_archive,
    run_archive,
    summarize_archive,
    summarize_archive_file,
)
from collector_model.fieldlogs.cache import ArchiveCache, file_digest
from collector_model.fieldlogs.channels import (
    FIELD_REQUIRED,
    LOG_CHANNELS,
    REQUIRED_CHANNELS,
    SUMMARY_COLUMNS,
    result_availability,
)
from collector_model.fieldlogs.cluster import archive_client, local_processes, needs_cluster
from collector_model.fieldlogs.filters import (
    FilteredLog,
    decimation_indices,
    filter_log,
    fuel_mass_rate,
    hampel_filter,
    hampel_filter_reference,
    moving_average,
    rolling_median,
    window_samples,
)
from collector_model.fieldlogs.formats import LOG_FORMATS, log_format, memory_needed_bytes, read_log_table
from collector_model.fieldlogs.reading import FieldLog, match_log_columns, read_log, read_log_header
from collector_model.fieldlogs.settings import LogSettings
from collector_model.fieldlogs.summary import (
    LogSummary,
    merge_summaries,
    summarize_log,
    summarize_logs,
    summarize_windows,
    summary_from_windows,
)
from collector_model.fieldlogs.synthetic import (
    EXAMPLE_LOGS,
    SYNTHETIC_NOISE,
    SyntheticLog,
    synthetic_conditions,
    synthetic_log,
    write_example_logs,
    write_log_csv,
)
from collector_model.fieldlogs.windows import find_steady_windows, window_name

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

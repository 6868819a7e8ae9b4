"""Raw field logs: reading, channels, filters, steady windows, summaries, synthetic logs."""

from collector_model.fieldlogs.logs import *  # noqa: F403 - every public name of the raw-log modules
from collector_model.fieldlogs.logs import __all__  # noqa: F401

# isort: split
# Other log formats, and archives of logs summarised in parallel on dask.
from collector_model.fieldlogs.archive import (  # noqa: E402 - after the names they import
    STATUS_COLUMNS,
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
from collector_model.fieldlogs.cache import ArchiveCache, file_digest  # noqa: E402
from collector_model.fieldlogs.cluster import archive_client  # noqa: E402
from collector_model.fieldlogs.formats import LOG_FORMATS, log_format, memory_needed_bytes, read_log_table  # noqa: E402

__all__ = [*__all__,
           "LOG_FORMATS", "STATUS_COLUMNS", "ArchiveCache", "ArchiveJob", "ArchivePlan", "ArchiveSummary", "PathTemplate",
           "archive_client", "discover_logs", "file_digest", "log_format", "memory_needed_bytes", "plan_archive",
           "read_log_table", "run_archive", "summarize_archive", "summarize_archive_file"]

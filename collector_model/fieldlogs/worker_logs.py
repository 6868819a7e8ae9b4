"""What the worker processes of a local cluster print: nothing below CRITICAL.

LocalCluster's ``silence_logs`` quiets the calling process and each worker's nanny, not the worker
processes themselves: their shutdown (a heartbeat in flight when the scheduler goes, the streams it
closes) printed a CommClosedError traceback, or INFO lines, on standard error in about one run in
ten. A task's own failure reaches the caller as its file's refusal. Its own module so that
``distributed`` is imported only where a cluster is made.
"""

from __future__ import annotations

import logging

from distributed import WorkerPlugin


class QuietWorkerLogs(WorkerPlugin):
    """Sets dask's, tornado's and asyncio's loggers of a worker process to CRITICAL; registered on the
    scheduler, so a worker started again after a crash is quiet too."""

    name = "collector-model-quiet-logs"

    def setup(self, worker):
        for logger in ("distributed", "tornado", "asyncio"):
            logging.getLogger(logger).setLevel(logging.CRITICAL)

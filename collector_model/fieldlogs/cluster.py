"""Dask clients for log archives: a LocalCluster on this machine, or a running cluster by address."""

from __future__ import annotations

import contextlib
import logging
import os

from collector_model.errors import InputError

#: Below this much log to summarise the local workers are threads of the calling process: starting
#: worker processes (about 1-3 s each, importing numpy, pandas, scipy) would cost more than it saves [bytes].
PROCESS_MIN_BYTES = 64 * 2**20


@contextlib.contextmanager
def archive_client(workers=None, scheduler=None, threads=False, memory_limit="auto", tasks=None, size_bytes=None):
    """A dask client: an existing cluster by address, else a LocalCluster closed on exit.

    Parameters
    ----------
    workers : int, optional
        Workers of the local cluster (one thread each) [-]; default the machine's cores, never more
        than ``tasks``.
    scheduler : str, optional
        Address of a running ``dask scheduler`` (``tcp://HOST:PORT``); its workers must read the
        logs at the same paths as this machine.
    threads : bool, default False
        Run the local workers as threads of this process (no start-up; for few files). One
        worker, or less than ``size_bytes`` of logs, always runs so.
    memory_limit : str or int, default "auto"
        Memory limit of each local worker (``"4GB"``; ``"auto"`` shares the machine's memory).
    tasks : int, optional
        Number of files to do, to start no more workers than needed.
    size_bytes : int, optional
        Size of the files to do [bytes]; below :data:`PROCESS_MIN_BYTES` the workers are threads.
    """
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the dask scheduler at {scheduler}: {exc}",
                             expected="the address `dask scheduler` printed, e.g. tcp://192.168.1.5:8786") from None
        with client:
            yield client
        return
    n = int(workers or os.cpu_count() or 1)
    if n < 1:
        raise InputError(f"--workers {workers}", expected="at least 1 worker")
    n = max(1, min(n, tasks)) if tasks is not None else n
    import dask
    from dask.utils import parse_bytes

    if memory_limit not in ("auto", None, 0):
        try:
            memory_limit = parse_bytes(memory_limit) if isinstance(memory_limit, str) else int(memory_limit)
        except (ValueError, TypeError):
            raise InputError(f"--memory-limit {memory_limit!r}", expected="a size such as 4GB or 800MiB, or auto") from None

    in_process = threads or n == 1 or (size_bytes is not None and size_bytes < PROCESS_MIN_BYTES)
    # An in-process worker measures this whole process: its memory monitor must not pause or kill it.
    config = {"distributed.worker.memory.pause": False, "distributed.worker.memory.terminate": False,
              "distributed.worker.memory.target": False, "distributed.worker.memory.spill": False} if in_process else {}
    where = {} if in_process else {"host": "127.0.0.1"}  # in-process workers talk in memory, not over TCP
    with dask.config.set(config), LocalCluster(n_workers=n, threads_per_worker=1, processes=not in_process,
                                               memory_limit=memory_limit, dashboard_address="127.0.0.1:0",
                                               silence_logs=logging.ERROR, **where) as cluster, \
            Client(cluster) as client:
        yield client

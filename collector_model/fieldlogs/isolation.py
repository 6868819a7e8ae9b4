"""Column files of an archive read where a crash cannot take the run down.

The Parquet and Feather readers validate every batch before converting it
(:mod:`collector_model.inputs.arrow_tables`), so a crafted file is refused, not converted; but the
decoders of Parquet, Arrow IPC and MDF4 are C code reading untrusted bytes, and a fault left in one
of them kills the process that runs it. A worker process of a LocalCluster (or of a remote cluster)
may die: dask's nanny replaces it and the archive refuses that file. A worker that is a thread of
the caller's own process (``--threads``, one worker, or a small archive: see
:mod:`collector_model.fieldlogs.cluster`) may not, so there the file is read in a child process.

One child per process, forked at the first column file from a fork server that has imported the
readers (pandas, pyarrow) once, and kept for the next files: the import costs about a second, once,
against the few milliseconds of sending a decoded table back (pickled numpy buffers); a child that
crashed is replaced by a new fork of the server, without importing again. A process per file would
pay the second for every file, and forking the caller itself is not safe (its threads: dask's, the
dashboard's). CSV logs are read by the project's own checked code in the worker itself.
"""

from __future__ import annotations

import multiprocessing
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from collector_model.errors import InputError
from collector_model.fieldlogs.formats import MEMORY_PER_BYTE, read_log_table

_LOCK = threading.Lock()
_POOL = []


def in_caller_process():
    """True when this code runs in the process that asked for the work: no dask worker, or an in-process
    one (its address is ``inproc://``)."""
    try:
        from distributed import get_worker

        return get_worker().address.startswith("inproc://")
    except (ImportError, ValueError):
        return True


def _pool(broken=None):
    with _LOCK:
        if _POOL and _POOL[0] is broken:
            _POOL.pop().shutdown(wait=False, cancel_futures=True)
        if not _POOL:
            context = multiprocessing.get_context("forkserver")
            context.set_forkserver_preload(["collector_model.fieldlogs.formats"])
            _POOL.append(ProcessPoolExecutor(max_workers=1, mp_context=context))
        return _POOL[0]


def run_isolated(func, *args, name):
    """``func(*args)`` in the reader child process (started at the first call, kept for the next); a child
    that dies (a signal, an abort) refuses the file ``name`` instead of taking this process with it.

    ``func`` and its arguments and result must pickle; an exception it raises is raised here.
    """
    pool = _pool()
    for _attempt in range(2):  # a pool broken by another file read at the same time is replaced and tried again
        try:
            return pool.submit(func, *args).result()
        except BrokenProcessPool:
            pool = _pool(broken=pool)
    raise InputError("the reader stopped abnormally on this file (a crash of the Parquet, Feather or MDF4 decoder); "
                     "the file is damaged or crafted", file=Path(str(name)).name,
                     expected="a file written by a data logger or by pyarrow / asammdf")


def read_log_table_isolated(path, column_map=None, units=None, memory_limit=None):
    """:func:`~collector_model.fieldlogs.formats.read_log_table` in a child process when this is the caller's
    process (:func:`run_isolated`), else here.

    Parameters
    ----------
    path : str
        A Parquet, Feather or MDF4 log.
    column_map, units : dict, optional
        As for :func:`collector_model.fieldlogs.read_log`.
    memory_limit : float, optional
        Memory summarising the log may use [bytes]; its table may take a :data:`MEMORY_PER_BYTE`-th.
    """
    limit = None if memory_limit is None else int(memory_limit / MEMORY_PER_BYTE)
    if not in_caller_process():
        return read_log_table(path, column_map, units, limit)
    return run_isolated(read_log_table, path, column_map, units, limit, name=path)

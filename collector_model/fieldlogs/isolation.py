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

import importlib
import multiprocessing
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from collector_model.errors import InputError
from collector_model.fieldlogs.formats import MEMORY_PER_BYTE, read_log_table

_LOCK = threading.Lock()
_POOL = []
_DISPOSABLE = []

#: What the fork server imports before it forks (its children start with it imported): everything a log's summary
#: runs, the calibration it is sent with included, for the archive's worker processes
#: (:mod:`collector_model.fieldlogs.local_pool`) as for the readers here.
PRELOAD = ["collector_model.fieldlogs.archive", "collector_model.fieldlogs.formats", "collector_model.fieldlogs.summary",
           "collector_model.identify.calibration"]


def in_disposable_process():
    """Declare this process a worker whose death refuses only its file (its column readers then run in it)."""
    _DISPOSABLE.append(True)


def in_caller_process():
    """True when this code runs in the process that asked for the work: no dask worker, or an in-process
    one (its address is ``inproc://``), and not a worker process of :mod:`~collector_model.fieldlogs.local_pool`."""
    if _DISPOSABLE:
        return False
    if "distributed" not in sys.modules:  # no dask worker can run here: not worth a second of importing dask
        return True
    try:
        from distributed import get_worker

        return get_worker().address.startswith("inproc://")
    except ValueError:
        return True


def forkserver_context():
    """The forkserver context of this process, its server importing :data:`PRELOAD`."""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)
    return context


def fork_is_safe():
    """Whether this process may fork workers of itself: on Linux, with no thread of Python but the main one.

    A process whose other threads run Python (the dashboard's server, a dask client, a thread pool) may be
    forked while one of them holds a lock, which the child then waits for forever. The native threads numpy's
    BLAS and pyarrow start are fork-aware (both stop or recreate their pools at a fork). The command line has
    no other thread.
    """
    return sys.platform.startswith("linux") and threading.active_count() == 1


def worker_context():
    """Where archive worker processes come from: forks of this process, which has imported :data:`PRELOAD` (a fork
    costs milliseconds, against a fork server's 1-2 s of importing the package again), when :func:`fork_is_safe`;
    else the fork server (:func:`forkserver_context`)."""
    if not fork_is_safe():
        return forkserver_context()
    for module in PRELOAD:
        importlib.import_module(module)
    return multiprocessing.get_context("fork")


def start_forkserver():
    """Start the fork server now (its imports then run beside whatever this process does next); returns at once."""
    forkserver_context()
    from multiprocessing import forkserver

    forkserver.ensure_running()


def _pool(broken=None):
    with _LOCK:
        if _POOL and _POOL[0] is broken:
            _POOL.pop().shutdown(wait=False, cancel_futures=True)
        if not _POOL:
            _POOL.append(ProcessPoolExecutor(max_workers=1, mp_context=forkserver_context()))
        return _POOL[0]


def run_isolated(func, *args, name):
    """``func(*args)`` in the reader child process (started at the first call, kept for the next); a child
    that dies (a signal, an abort) refuses the file ``name`` instead of taking this process with it.

    When the shared child dies, every file it had in hand is read again, each in a child of its own: the
    one that crashes it again is refused, the others are read (files in flight at the same time from
    other worker threads are not blamed).

    ``func`` and its arguments and result must pickle; an exception it raises is raised here.
    """
    pool = _pool()
    try:
        return pool.submit(func, *args).result()
    except BrokenProcessPool:
        _pool(broken=pool)
    with ProcessPoolExecutor(max_workers=1, mp_context=forkserver_context()) as own:
        try:
            return own.submit(func, *args).result()
        except BrokenProcessPool:
            pass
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

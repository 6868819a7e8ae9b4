"""Archives summarised in parallel on this machine: worker processes forked from this one, or from a fork server.

A LocalCluster costs its start on every run (a scheduler, a nanny and a worker per process, each
worker importing numpy, pandas, pyarrow and scipy: 1.7-5 s for two on a 2-core machine) and runs
its workers with glibc's trim threshold at 64 KiB (every large array a fresh ``mmap``: +40 % per
log measured) and one thread per Arrow pool. Here, when this process may fork itself (no thread of
Python but the main one, as on the command line: :func:`~collector_model.fieldlogs.isolation.fork_is_safe`),
the workers are forks of it, the package already imported: milliseconds each. Elsewhere (the dashboard's
server has threads) they are forked from the fork server that also isolates the column readers
(:mod:`collector_model.fieldlogs.isolation`), which imports the package once (1.2-1.9 s), started in the
background while this process plans the run. Each worker keeps its heap from one log to the next
(:mod:`collector_model.fieldlogs.heap`).

Each worker holds one file at a time, so what a worker's death means is known: a crash of a
column reader (or the kernel's out-of-memory kill) refuses that file in one line and a new worker
is forked in its place; the others go on. The results of the workers come back through pipes; a
worker that sends nothing within the deadline has its files refused as unanswered, as on a cluster.
"""

from __future__ import annotations

import gc
import os
import signal
from collections import deque
from multiprocessing.connection import wait

from collector_model.errors import InputError
from collector_model.fieldlogs import heap, isolation


def _serve(conn, summarize, job, memory_limit, arrow_threads):
    """A worker: ``summarize(path, job, recompute, memory_limit)`` of the files sent, one at a time, until None."""
    import pyarrow

    isolation.in_disposable_process()  # a reader that crashes takes only this worker: no child of its own
    heap.keep_heap()
    pyarrow.set_cpu_count(arrow_threads)
    while (task := conn.recv()) is not None:
        path, recompute = task
        conn.send(summarize(path, job, recompute, memory_limit))


def _stopped(path, exitcode):
    how = signal.Signals(-exitcode).name if exitcode and exitcode < 0 else f"exit status {exitcode}"
    return InputError(f"the process summarising it stopped abnormally ({how}): a crash of the Parquet, Feather or "
                      "MDF4 decoder on a damaged or crafted file, or the system out of memory", file=str(path),
                      expected="a file written by a data logger or by pyarrow / asammdf")


class LocalPool:
    """Worker processes for :func:`~collector_model.fieldlogs.archive.run_archive` (a context manager).

    Parameters
    ----------
    summarize : callable
        ``summarize(path, job, recompute, memory_limit)`` -> the file's record, never raising
        (:func:`~collector_model.fieldlogs.archive.summarize_archive_file_safely`); a module's function.
    job : ArchiveJob
        Given to each worker once, when it is forked.
    workers : int
        Worker processes [-].
    memory_limit : int
        Memory one file may use in a worker [bytes] (its estimate above it refuses the file).
    """

    def __init__(self, summarize, job, workers, memory_limit):
        self.summarize, self.job, self.workers, self.memory_limit = summarize, job, int(workers), int(memory_limit)
        self.arrow_threads = max(1, (os.cpu_count() or 1) // self.workers)
        self.context = isolation.worker_context()
        self.queue = deque()
        self.busy = {}  # connection -> (process, key, path)
        self.idle = []  # (connection, process)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(wait=exc_type is not None)

    def submit(self, key, path, recompute=False):
        """Queue a file; its record comes back from :meth:`results` with ``key``."""
        self.queue.append((key, path, recompute))

    def _fork(self):
        parent, child = self.context.Pipe()
        args = (child, self.summarize, self.job, self.memory_limit, self.arrow_threads)
        process = self.context.Process(target=_serve, args=args, daemon=True, name="collector-model-archive-worker")
        # A fork shares this process's objects until written: frozen, the worker's garbage collections leave them
        # alone instead of copying every page that holds one (this process collects them again at once).
        gc.freeze()
        try:
            process.start()
        finally:
            gc.unfreeze()
        child.close()
        return parent, process

    def _dispatch(self):
        while self.queue and (self.idle or len(self.busy) < self.workers):
            conn, process = self.idle.pop() if self.idle else self._fork()
            key, path, recompute = self.queue.popleft()
            conn.send((path, recompute))
            self.busy[conn] = (process, key, path)

    def results(self, timeout):
        """``(key, record)`` of the files as they finish, those submitted meanwhile included.

        A file whose worker died gets a refusal record (its worker is replaced); when no result comes
        within ``timeout`` [s], every file in hand or still queued is refused as unanswered, the workers are
        stopped and nothing more is run.
        """
        while self.queue or self.busy:
            self._dispatch()
            ready = wait([*self.busy, *(p.sentinel for p, _k, _p in self.busy.values())], timeout)
            if not ready:
                why = (f"no result within {timeout:g} s of the last one: the worker summarising it stopped answering")
                out = [(key, path) for _process, key, path in self.busy.values()]
                out += [(key, path) for key, path, _recompute in self.queue]  # never started: the run ends here
                self.queue.clear()
                self.close()
                for key, path in out:
                    yield key, {"path": str(path), "status": "refused", "cacheable": False,
                                "reason": str(InputError(why, file=str(path)))}
                return
            for conn in [c for c in self.busy if c in ready or self.busy[c][0].sentinel in ready]:
                process, key, path = self.busy.pop(conn)
                try:
                    record = conn.recv()
                except (EOFError, OSError):  # died before answering: this file, as each worker has one
                    process.join()
                    conn.close()
                    yield key, {"path": str(path), "status": "refused", "cacheable": False,
                                "reason": str(_stopped(path, process.exitcode))}
                    continue
                self.idle.append((conn, process))
                yield key, record

    def close(self, wait=True):
        """Stop every worker (those in hand killed: the results are no longer wanted).

        With ``wait`` False the idle workers are told to stop and left to exit on their own: handing a one-hour
        log's heap back to the system takes each 0.05-0.1 s, which the caller need not wait for (multiprocessing
        reaps them at its next start of a process, or at exit).
        """
        for conn, process in self.idle:
            try:
                conn.send(None)
            except OSError:
                process.kill()
        for process, _key, _path in self.busy.values():
            process.kill()
        for _conn, process in [*(self.idle if wait else ()), *((c, p) for c, (p, _k, _p) in self.busy.items())]:
            process.join(5)
            if process.is_alive():
                process.kill()
                process.join()
        for conn in [*(c for c, _p in self.idle), *self.busy]:
            conn.close()
        self.idle, self.busy = [], {}

"""Dask clients for log archives: a LocalCluster on this machine, or a running cluster by address.

A running cluster is asked who it is before a client is made, under one deadline that holds
against a peer that accepts the connection and never answers; then its workers are asked whether
they can import this package (the commonest mistake with a real cluster).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os

from collector_model.errors import InputError

#: Below this much log to summarise the logs are summarised in the calling process, one after the other
#: (:func:`local_processes`); from it, on one worker process per core forked from the calling process, when it may fork
#: itself (:func:`~collector_model.fieldlogs.isolation.fork_is_safe`: the command line). A fork costs 0.07-0.13 s
#: with its first answer; what 2 workers also have to win back is the first log of each (its heap new: about 68,000
#: page faults and 10-15 % more CPU than the next ones, the calling process paying it once), and in process the CSV
#: reader already runs on both cores: pyarrow's parse is about 0.5 of the 1.37 s of CPU of a one-hour log in process
#: (measured on a loaded machine's slow phase), so the 2 workers' speed-up is at most 2 - 0.37 = 1.63 x where that
#: parse would run twice as fast on two threads, and less where the two workers' work costs more CPU on both cores at
#: once than on one. A one-hour 300 Hz log is about 80 MB of CSV.
#: ``benchmarks/bench_archive.py`` measures in process and 2 workers, every start included, on 2 logs of 6 min and
#: on 4 of an hour and prints where they break even; on a shared 2-core machine its wall times were too noisy to say
#: (603 MB at load 2.6-5.7), while the CPU time of each process put 2 forked workers ahead from 2 logs of 10 min
#: (26 MB) and level at 2 of 3 min (8 MB). The threshold is 2.5 x the smallest size they won at [bytes].
PROCESS_MIN_BYTES = 64 * 2**20
#: The same for worker processes from the fork server (a calling process with threads, such as the dashboard's
#: server), whose start imports the package (1.2-1.9 s on a 2-core machine), and for a LocalCluster's [bytes].
SERVER_PROCESS_MIN_BYTES = 320 * 2**20
#: Longest wait for a running scheduler to answer, connection included [s].
SCHEDULER_TIMEOUT_S = 10.0
#: Least memory a worker can run in (a Python process with numpy, pandas and scipy) [bytes].
MIN_MEMORY_LIMIT = 64 * 2**20
#: What an address should look like, for the messages.
ADDRESS_HINT = "the address `dask scheduler` printed, e.g. tcp://192.168.1.5:8786"


def _scheduler_address(scheduler):
    """``tcp://host:port`` of an address given with or without ``tcp://``; other protocols and garbage refused."""
    from distributed.comm import parse_address, parse_host_port

    text = str(scheduler).strip()
    try:
        protocol, location = parse_address(text if "://" in text else f"tcp://{text}")
        if protocol == "tcp" and not 0 < parse_host_port(location)[1] < 65536:
            raise ValueError("the port is not between 1 and 65535")
    except (ValueError, TypeError) as exc:
        raise InputError(f"--scheduler {text!r} is not a scheduler address ({exc})", expected=ADDRESS_HINT) from None
    if protocol != "tcp":
        raise InputError(f"--scheduler {text!r}: {protocol}:// is not supported here (TLS and UCX need a security "
                         "or transport configuration this command does not take)", expected=ADDRESS_HINT)
    return f"tcp://{location}"


async def _identity(address, timeout):
    import asyncio

    from distributed.core import rpc

    async def ask():
        async with rpc(address, timeout=2 * timeout) as scheduler:  # the one deadline below ends it first
            return await scheduler.identity()

    return await asyncio.wait_for(ask(), timeout)


def check_scheduler(scheduler, timeout=None):
    """Ask a running scheduler who it is, within ``timeout`` [s] in all; returns ``(address, workers)``.

    Raises
    ------
    InputError
        For an address that is not one, a peer that does not answer in time or is not a dask
        scheduler, and a scheduler without workers.
    """
    import asyncio  # here: an archive on this machine's processes needs no event loop (0.05-0.1 s of imports)
    import concurrent.futures

    address = _scheduler_address(scheduler)
    timeout = SCHEDULER_TIMEOUT_S if timeout is None else float(timeout)
    try:
        with concurrent.futures.ThreadPoolExecutor(1) as pool:  # its own event loop, whatever runs in this thread
            who = pool.submit(asyncio.run, _identity(address, timeout)).result()
    except (TimeoutError, OSError) as exc:
        why = str(exc) or f"no answer within {timeout:g} s"
        raise InputError(f"cannot reach the dask scheduler at {address}: {why}", expected=ADDRESS_HINT) from None
    except Exception:  # noqa: BLE001 - whatever a peer that is not a scheduler makes the protocol raise
        raise InputError(f"{address} did not answer as a dask scheduler does (another kind of server?)",
                         expected=ADDRESS_HINT) from None
    if not isinstance(who, dict) or who.get("type") != "Scheduler":
        raise InputError(f"{address} did not answer as a dask scheduler", expected=ADDRESS_HINT)
    workers = sorted(who.get("workers") or {})
    if not workers:
        raise InputError(f"the dask scheduler at {address} has no workers",
                         expected=f"workers started with `dask worker {address}` on machines that see the logs")
    return address, workers


def check_workers_have_package(client):
    """Refuse a cluster whose workers cannot import this package, naming them and saying how to fix it."""
    found = client.run(importlib.util.find_spec, __package__.split(".")[0], on_error="return")
    missing = sorted(w for w, spec in found.items() if spec is None or isinstance(spec, BaseException))
    if missing:
        raise InputError(f"collector_model is not installed on the dask worker(s) {', '.join(missing)}",
                         expected="the package installed on every worker (pip install collector-model, the version "
                                  "used here, in the environment `dask worker` runs in), then the workers restarted")


def memory_limit_bytes(memory_limit, minimum=MIN_MEMORY_LIMIT):
    """A worker's memory limit [bytes] from ``"4GB"``, ``"800MiB"`` or a number; ``"auto"`` and None stay so.

    Raises InputError for text that is not a size and for a limit below ``minimum`` [bytes] (by
    default :data:`MIN_MEMORY_LIMIT`, less than any worker runs in; zero and negative limits always).
    """
    if memory_limit in ("auto", None):
        return memory_limit
    from dask.utils import parse_bytes

    try:
        value = parse_bytes(memory_limit) if isinstance(memory_limit, str) else int(memory_limit)
    except (ValueError, TypeError, OverflowError):
        raise InputError(f"--memory-limit {memory_limit!r} is not a size",
                         expected="a size such as 4GB or 800MiB, or auto") from None
    if value < max(int(minimum), 1):
        raise InputError(f"--memory-limit {memory_limit!r} is {value:,} bytes, less than a worker needs to run",
                         expected=f"at least {max(int(minimum), 1) / 2**20:g} MiB, e.g. 4GB, or auto")
    return value


def _local_workers(workers, tasks):
    """Workers of a local cluster: ``workers`` (default the machine's cores), never more than ``tasks``."""
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 1):
        raise InputError(f"--workers {workers}", expected="a whole number of workers, at least 1")
    n = int(workers or os.cpu_count() or 1)
    return max(1, min(n, tasks)) if tasks is not None else n


def needs_cluster(workers=None, scheduler=None, threads=False, tasks=None, size_bytes=None):
    """Whether an archive is summarised on a dask cluster (:func:`archive_client`): a running cluster given by address,
    or thread workers asked for. Else it runs on :func:`local_processes` processes of this machine, forked without a
    cluster (``workers``, ``tasks`` and ``size_bytes`` are those of :func:`local_processes`, checked here too)."""
    _local_workers(workers, tasks)
    return bool(scheduler or threads)


def local_processes(workers=None, tasks=None, size_bytes=None, forked=None):
    """Worker processes an archive summarised on this machine without a cluster runs on; 1 is this process.

    ``workers`` (default the machine's cores), never more than ``tasks``, once there are at least
    :data:`PROCESS_MIN_BYTES` of logs to do (``size_bytes`` [bytes]; unknown counts as enough), or
    :data:`SERVER_PROCESS_MIN_BYTES` when the workers come from the fork server (``forked`` False; by default
    whether this process may fork itself). Below that, starting workers costs more than the second core saves: the
    logs are summarised one after the other in this process.
    """
    n = _local_workers(workers, tasks)
    if size_bytes is None:
        return n
    if forked is None:
        from collector_model.fieldlogs.isolation import fork_is_safe

        forked = fork_is_safe()
    return n if size_bytes >= (PROCESS_MIN_BYTES if forked else SERVER_PROCESS_MIN_BYTES) else 1


def in_process_memory_limit(memory_limit="auto", workers=1):
    """Memory one log summarised in a process of this machine may use [bytes]: ``memory_limit`` (``"4GB"``, a
    number, per worker), or for ``"auto"`` the machine's physical memory shared by ``workers`` (as a LocalCluster
    would allow)."""
    if memory_limit not in ("auto", None):
        return memory_limit_bytes(memory_limit, minimum=1)
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // max(int(workers), 1)


@contextlib.contextmanager
def quiet_dask_logs():
    """dask's loggers of this process at CRITICAL while the block runs, their levels restored after.

    LocalCluster's ``silence_logs`` quiets this process while the cluster starts, not while it closes: a stream
    closed under a message in flight (an in-process cluster's ``Batched Comm Closed``) printed its traceback on
    standard error after the run's own output, now and then. A task's failure reaches the caller as its file's
    refusal, not through these logs.
    """
    names = ["distributed", *(n for n in list(logging.root.manager.loggerDict) if n.startswith("distributed."))]
    loggers = [logging.getLogger(name) for name in names]  # loggers made later inherit the first one's level
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


@contextlib.contextmanager
def archive_client(workers=None, scheduler=None, threads=False, memory_limit="auto", tasks=None, size_bytes=None,
                   timeout=None):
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
        Memory limit of each local worker (``"4GB"``; ``"auto"`` shares the machine's memory); more
        than 0 (the command line holds it to at least :data:`MIN_MEMORY_LIMIT`).
    tasks : int, optional
        Number of files to do, to start no more workers than needed.
    size_bytes : int, optional
        Size of the files to do [bytes]; below :data:`SERVER_PROCESS_MIN_BYTES` the workers are threads.
    timeout : float, optional
        Longest wait for a running scheduler [s] (default :data:`SCHEDULER_TIMEOUT_S`).
    """
    from distributed import Client, LocalCluster

    if scheduler:
        address, _workers = check_scheduler(scheduler, timeout)
        try:
            client = Client(address, timeout=SCHEDULER_TIMEOUT_S if timeout is None else timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the dask scheduler at {address}: {exc}", expected=ADDRESS_HINT) from None
        with client:
            check_workers_have_package(client)
            yield client
        return
    n = _local_workers(workers, tasks)
    import dask

    memory_limit = memory_limit_bytes(memory_limit, minimum=1)  # the command line holds to MIN_MEMORY_LIMIT

    in_process = threads or n == 1 or (size_bytes is not None and size_bytes < SERVER_PROCESS_MIN_BYTES)
    # An in-process worker measures this whole process: its memory monitor must not pause or kill it.
    config = {"distributed.worker.memory.pause": False, "distributed.worker.memory.terminate": False,
              "distributed.worker.memory.target": False, "distributed.worker.memory.spill": False} if in_process else {
        # dask's worker environment (glibc's trim threshold at 64 KiB: every large array a fresh mmap, +40 % per log
        # measured; one Arrow thread) made two worker processes no faster than this one: the workers inherit ours.
        "distributed.nanny.pre-spawn-environ": {}}
    where = {} if in_process else {"host": "127.0.0.1"}  # in-process workers talk in memory, not over TCP
    # What dask logs is quieted while the cluster runs (in its worker processes by QuietWorkerLogs), and a comm
    # lost while closing, once the work is done, is no error of the run: shutdown prints nothing.
    with dask.config.set(config), quiet_dask_logs():
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=not in_process, memory_limit=memory_limit,
                               dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL, **where)
        client = None
        try:
            client = Client(cluster)
            if not in_process:
                from collector_model.fieldlogs.worker_logs import QuietWorkerLogs

                client.register_plugin(QuietWorkerLogs())
            yield client
        finally:
            for part in (client, cluster):
                with contextlib.suppress(OSError):  # CommClosedError and TimeoutError are OSErrors
                    if part is not None:
                        part.close()

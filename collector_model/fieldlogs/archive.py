"""Log archives: a season of raw logs summarised in parallel on dask.distributed, resumable from a cache.

An archive is any set of directories (searched recursively), glob patterns (``**`` recursive)
and files. Every log is one task on a dask cluster (a :class:`distributed.LocalCluster` on this
machine, or an existing cluster by address; see :func:`archive_client`); one file and a thousand
take the same path. A task reads the file in its format (:mod:`collector_model.fieldlogs.formats`),
summarises it exactly as ``summarize_log`` does and returns its steady windows, or the one-line
reason it was refused; a bad file never stops the archive.

With a cache directory every result is stored as it arrives, keyed on the file's SHA-256 digest,
its name and every setting that changes the result (:meth:`ArchiveJob.key`), so a rerun after
adding files processes only the new ones and an interrupted run loses at most the files in
flight. A file whose size and modification time are those of the digest recorded last time is not
even read again (``verify="content"`` reads it and compares the digest). An entry that does not
match its own digests is summarised again, with the status ``recomputed``.

Grouping: every window carries the ``machine``, ``field`` and ``date`` of its log where known,
from a path template (:class:`PathTemplate`, e.g. ``{machine}/{date}/*.csv``) or else from
columns of the log named so (``machine``, ``date``; the ``field`` channel as before).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.data_dir import embedded_data_digest
from collector_model.defaults import FUEL_DENSITY_KG_PER_L as DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.errors import InputError
from collector_model.fieldlogs.cache import CACHE_VERSION, ArchiveCache, cache_entry, file_digest
from collector_model.fieldlogs.cluster import in_process_memory_limit, local_processes
from collector_model.fieldlogs.discovery import PathTemplate, discover_logs
from collector_model.fieldlogs.layout import SUMMARY_COLUMNS
from collector_model.fieldlogs.settings import LogSettings
from collector_model.files import check_regular_file

# The readers and the summary (pyarrow, the model, scipy) are imported by the functions that read a log, so that a
# rerun answered from the cache imports neither.

#: How a cached log is recognised as unchanged: its size and modification time, or its bytes' digest.
VERIFY_MODES = ("stat", "content")

#: Columns of the per-file status table.
STATUS_COLUMNS = ("path", "format", "status", "reason", "windows", "rows", "duration_s", "sampling_rate_hz",
                  "seconds", "digest")


# ---------------------------------------------------------------------------------------------
# One log: the task a worker runs
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ArchiveJob:
    """Everything a worker needs to summarise a log of the archive (sent once to every worker).

    Attributes
    ----------
    settings : LogSettings
    column_map, units : dict
        As for :func:`collector_model.fieldlogs.read_log`.
    fuel_density_kg_per_l : float
        [kg/L]
    calibration : Calibration
        Willans line for engine power and sprocket diameter.
    field : str or None
        Field label of every row, instead of the log's.
    cached : frozenset of str
        Cache entries already stored (:func:`cache_entry`); a log whose entry is here is not summarised.
    calibration_key : str, optional
        What names the calibration in :meth:`key` instead of its document: for the default calibration, the
        digest of the data it is fitted to (so a rerun from the cache need not fit it).
    """

    settings: LogSettings = field(default_factory=LogSettings)
    column_map: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    fuel_density_kg_per_l: float = DEFAULT_FUEL_DENSITY_KG_PER_L
    calibration: object = None
    field: str | None = None
    cached: frozenset = frozenset()
    calibration_key: str | None = None

    def key(self):
        """Digest of every setting that changes a log's result (the cache's second key)."""
        calibration = self.calibration_key or (None if self.calibration is None else self.calibration.to_json())
        doc = {"version": CACHE_VERSION, "settings": dataclasses.asdict(self.settings),
               "column_map": self.column_map, "units": self.units, "fuel_density": self.fuel_density_kg_per_l,
               "calibration": calibration, "field": self.field}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def _task_memory_limit():
    """Memory a task may use on this worker [bytes]: its limit shared by its threads; None without a limit."""
    if "distributed" not in sys.modules:  # no dask worker runs here
        return None
    from distributed import get_worker

    try:
        worker = get_worker()
    except ValueError:
        return None
    limit = worker.memory_manager.memory_limit
    return limit / max(worker.state.nthreads, 1) if limit else None


def _column_groups(path, fmt, frame, log, windows):
    """``{group: values per window}`` from columns named machine/date, read at each window's first row."""
    from collector_model.fieldlogs.formats import GROUP_COLUMNS, read_csv_text_column
    from collector_model.fieldlogs.reading import read_log_header
    from collector_model.inputs.columns import normalise_header

    headers = list(frame.columns) if frame is not None else read_log_header(path)
    used = set(log.mapping.values())
    out = {}
    for group, names in GROUP_COLUMNS.items():
        index = next((i for i, h in enumerate(headers) if normalise_header(h) in names and h not in used), None)
        if index is None or windows.empty:
            continue
        try:
            cells = frame.iloc[:, index].to_numpy(dtype=object) if frame is not None else read_csv_text_column(path, index)
        except (ValueError, OSError):  # a column the fast reader cannot cut out: the windows stay ungrouped
            continue
        rows = log.rows[windows["start_index"].to_numpy(dtype=np.int64)] - 1
        out[group] = ["" if pd.isna(v) else str(v).strip() for v in cells[rows]]
    return out


def _refused(path, reason, cacheable, **extra):
    return {"path": str(path), "status": "refused", "reason": reason, "cacheable": cacheable, **extra}


def summarize_archive_file(path, job, recompute=False, memory_limit=None):
    """Summarise one log of an archive (the task each worker runs); never raises for a bad file.

    Parameters
    ----------
    path : str
        The log, readable at this path on the worker.
    job : ArchiveJob
    recompute : bool, default False
        Summarise it even when its entry is in ``job.cached`` (the entry did not match its digests).
    memory_limit : int, optional
        Memory the task may use [bytes]; default the dask worker's share (none outside a worker).

    Returns
    -------
    dict
        ``status`` ``"ok"`` with ``table`` (one row per steady window), ``notes``,
        ``unavailable``, ``rows``, ``duration_s``, ``sampling_rate_hz``; ``"refused"`` with
        ``reason`` (the one-line message of the single-file reader); or ``"cached"`` when its
        entry is in ``job.cached``. Always ``digest`` (when readable), ``entry``, ``format``,
        ``seconds`` and ``cacheable`` (False for refusals that depend on the worker, not the file).
    """
    from collector_model.fieldlogs.formats import log_format, memory_needed_bytes
    from collector_model.fieldlogs.isolation import read_log_table_isolated
    from collector_model.fieldlogs.reading import read_log
    from collector_model.fieldlogs.summary import summarize_log

    t0 = time.perf_counter()
    try:
        fmt = log_format(path)
        digest = file_digest(path)
    except InputError as exc:
        return _refused(path, str(exc), False, seconds=time.perf_counter() - t0)
    except OSError as exc:
        return _refused(path, str(InputError(f"cannot read the file: {exc.strerror or exc}", file=Path(path).name)),
                        False, seconds=time.perf_counter() - t0)
    base = {"path": str(path), "format": fmt, "digest": digest, "entry": cache_entry(digest, path)}
    if base["entry"] in job.cached and not recompute:
        return {**base, "status": "cached", "seconds": time.perf_counter() - t0}
    limit = _task_memory_limit() if memory_limit is None else memory_limit
    need = memory_needed_bytes(path, job.column_map, job.units)
    if limit is not None and need > limit:
        reason = (f"file '{Path(path).name}': summarising it needs about {need / 2**20:,.0f} MiB, more than the "
                  f"worker's memory limit of {limit / 2**20:,.0f} MiB per task (expected fewer workers per machine, "
                  "more memory per worker (--memory-limit, dask worker --memory-limit) or the log split in parts)")
        return {**_refused(path, reason, False), **base, "status": "refused", "seconds": time.perf_counter() - t0}
    try:
        frame = None if fmt == "csv" else read_log_table_isolated(path, job.column_map, job.units, limit)
        log = read_log(path if frame is None else frame, name=Path(path).name, column_map=job.column_map,
                       units=job.units, settings=job.settings)
        summary = summarize_log(log, settings=job.settings, fuel_density_kg_per_l=job.fuel_density_kg_per_l,
                                calibration=job.calibration, field=job.field)
        table = summary.table
        windows = summary.windows[0]
        for group, values in _column_groups(path, fmt, frame, log, windows).items():
            table[group] = values
    except InputError as exc:
        return {**base, **_refused(path, str(exc), True), "seconds": time.perf_counter() - t0}
    except MemoryError:
        return {**base, **_refused(path, f"file '{Path(path).name}': out of memory while summarising it", False),
                "seconds": time.perf_counter() - t0}
    return {**base, "status": "ok", "reason": "", "cacheable": True, "table": table, "windows": int(len(table)),
            "notes": list(summary.notes),
            "unavailable": dict(summary.unavailable), "rows": int(len(log.data)), "duration_s": log.duration_s,
            "sampling_rate_hz": float(log.sampling_rate_hz), "seconds": time.perf_counter() - t0}


# ---------------------------------------------------------------------------------------------
# The archive
# ---------------------------------------------------------------------------------------------

@dataclass
class ArchivePlan:
    """The logs of an archive, with what is known before any is summarised (:func:`plan_archive`)."""

    files: list
    groups: list
    job: ArchiveJob
    cache: ArchiveCache | None
    records: dict
    stats: dict
    todo: list
    mismatched: dict = field(default_factory=dict)
    """``{index: why}`` of the files whose cache entry did not match its digests (summarised again)."""

    @property
    def todo_bytes(self):
        """Size of the files still to summarise [bytes]."""
        return sum(self.stats[i].st_size for i in self.todo if i in self.stats)


@dataclass(frozen=True)
class ArchiveSummary:
    """Result of an archive.

    Attributes
    ----------
    table : pandas.DataFrame
        Every steady window of every log summarised (file order), ``source`` the log's path, the
        group columns (``machine``, ``date`` and any other template name) where known.
    files : pandas.DataFrame
        One row per log (:data:`STATUS_COLUMNS` and the path's group names): ``status`` ``ok``,
        ``refused`` (``reason`` the one-line message), ``unchanged`` (taken from the cache) or
        ``recomputed`` (its cache entry did not match its digests, ``reason`` says how).
    unavailable : dict
        ``{result column: reason}`` for results some log could not give.
    notes : tuple of str
    """

    table: pd.DataFrame
    files: pd.DataFrame
    unavailable: dict
    notes: tuple

    @property
    def refused(self):
        """Number of logs refused."""
        return int((self.files["status"] == "refused").sum())

    def groups(self):
        """Files and windows per machine, field and date (those of the groups known)."""
        keys = [c for c in ("machine", "field", "date") if c in self.table.columns]
        if self.table.empty:
            return pd.DataFrame(columns=[*keys, "files", "windows"])
        return (self.table.groupby(keys, dropna=False, sort=True)
                .agg(files=("source", "nunique"), windows=("source", "size")).reset_index())


def plan_archive(inputs, *, cache=None, group_by_path=None, column_map=None, units=None, settings=None,
                 fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L, calibration=None, field=None, verify="stat",
                 workers=False):
    """Find the logs, match their paths to the template and take what the cache already holds.

    Parameters are those of :func:`summarize_archive`. ``todo`` of the plan lists the indices of
    the files still to summarise. A path that is not a regular file (a FIFO, a device, also behind
    a symlink) is refused here by name and never opened. ``workers`` [-] is what the run will be given
    (as for :func:`~collector_model.fieldlogs.cluster.local_processes`, None one per core), or False for a run
    on a cluster: when the files to do are enough for worker processes of this machine, their fork server is
    started before the default calibration is fitted, so that its imports run meanwhile.
    """
    if verify not in VERIFY_MODES:
        raise InputError(f"--verify {verify!r}", expected=" or ".join(VERIFY_MODES))
    found = discover_logs(inputs, exclude=[cache] if cache else (), roots=True)
    files = [path for path, _root in found]
    template = PathTemplate(group_by_path) if group_by_path else None
    # The default calibration is named in the cache's key by the data it is fitted to, and fitted only when a log
    # is to be summarised (once here rather than once per worker).
    default = None if calibration is not None else f"default calibration of the data {embedded_data_digest()}"
    job = ArchiveJob(settings or LogSettings(), dict(column_map or {}), dict(units or {}), float(fuel_density_kg_per_l),
                     calibration, field, calibration_key=default)
    store = ArchiveCache(cache, job.key()) if cache else None
    plan = ArchivePlan(files, [], job, store, {}, {}, [])
    entries = store.entries() if store else frozenset()
    for i, (path, root) in enumerate(found):
        groups = template.match(path, root) if template else {}
        plan.groups.append(groups or {})
        if groups is None:
            plan.records[i] = _refused(path, str(InputError(
                f"the path does not fit --group-by-path '{template.template}'", file=path,
                expected="logs laid out as the template says")), False)
            continue
        try:
            plan.stats[i] = check_regular_file(path, name=path)
        except InputError as exc:  # a FIFO or a device would block its reader, or never end
            plan.records[i] = _refused(path, str(exc), False)
            continue
        except OSError:  # a missing file is refused by its task, with the reader's reason
            pass
        digest = store.known_digest(path, plan.stats[i]) if store and i in plan.stats and verify == "stat" else None
        if digest and cache_entry(digest, path) in entries:
            rec, problem = store.load(cache_entry(digest, path))
            if rec is not None:
                plan.records[i] = _from_cache(rec, path)
                continue
            if problem:
                plan.mismatched[i] = problem
        plan.todo.append(i)
    if workers is not False and plan.todo and local_processes(workers, len(plan.todo), plan.todo_bytes) > 1:
        from collector_model.fieldlogs import isolation

        if not isolation.fork_is_safe():  # else the workers are forks of this process, which needs no server
            isolation.start_forkserver()
    if plan.todo and job.calibration is None:
        from collector_model.identify.calibration import default_calibration

        job = dataclasses.replace(job, calibration=default_calibration())
    plan.job = dataclasses.replace(job, cached=entries)
    return plan


def _from_cache(rec, path):
    return {**rec, "path": str(path), "status": "unchanged" if rec["status"] == "ok" else rec["status"]}


#: Longest wait for the next result of an archive run [s]: a worker that stays connected but stops answering
#: (a hung reader, a frozen host) would hold the run forever, as dask's heartbeats only notice dead workers.
#: One file of the largest size a worker's memory admits is summarised in well under a minute.
RESULT_TIMEOUT_S = 600.0


def run_archive(plan, client=None, progress=None, result_timeout_s=RESULT_TIMEOUT_S, memory_limit="auto", workers=1):
    """Summarise the files of a plan still to do, one dask task each, on worker processes of this machine, or one
    after the other in this process, and combine everything.

    Parameters
    ----------
    plan : ArchivePlan
    client : distributed.Client, optional
        The cluster to run on; without one the files are summarised on ``workers`` processes forked here
        (:class:`~collector_model.fieldlogs.local_pool.LocalPool`), or in this process for one worker
        (no deadline applies then: :func:`~collector_model.fieldlogs.cluster.local_processes` says when that is the
        better choice).
    progress : callable, optional
        ``progress(record, done, total, refused)`` after each file (and once at the start with
        ``record`` None).
    result_timeout_s : float, default :data:`RESULT_TIMEOUT_S`
        Longest wait for the next file's result [s]; when none comes, the files still running are refused
        as unanswered and the run ends with what it has.
    memory_limit : str or int, default "auto"
        Memory one file summarised without a client may use, per worker (``"4GB"``; ``"auto"``: the machine's
        memory shared by the workers).
    workers : int, default 1
        Worker processes without a client [-]; never more than the files to do.

    Returns
    -------
    ArchiveSummary
    """
    records = plan.records
    refused = lambda: sum(r["status"] == "refused" for r in records.values())  # noqa: E731
    if progress:
        progress(None, len(records), len(plan.files), refused())
    workers = max(1, min(int(workers), len(plan.todo)))
    if plan.todo and client is None and workers == 1:
        from collector_model.fieldlogs.heap import kept_heap

        limit = in_process_memory_limit(memory_limit)
        with kept_heap():
            for i in plan.todo:
                if _settle(plan, i, summarize_archive_file_safely(plan.files[i], plan.job, i in plan.mismatched,
                                                                  limit), records):  # its cache entry did not match
                    _settle(plan, i, summarize_archive_file_safely(plan.files[i], plan.job, True, limit), records)
                if progress:
                    progress(records[i], len(records), len(plan.files), refused())
    elif plan.todo and client is None:
        from collector_model.fieldlogs.local_pool import LocalPool

        with LocalPool(summarize_archive_file_safely, plan.job, workers,
                       in_process_memory_limit(memory_limit, workers)) as pool:
            for i in _largest_first(plan):  # the last file to start is a small one: no worker idles long at the end
                pool.submit(i, plan.files[i], i in plan.mismatched)
            for i, rec in pool.results(result_timeout_s):
                if _settle(plan, i, rec, records):
                    pool.submit(i, plan.files[i], True)
                elif progress:
                    progress(records[i], len(records), len(plan.files), refused())
    elif plan.todo:
        from distributed import wait  # a run with nothing to do (all from the cache) imports no dask

        job = client.scatter(plan.job, broadcast=True, hash=False)  # its own key: a cancelled run never takes it from the next
        futures = {client.submit(summarize_archive_file, plan.files[i], job, i in plan.mismatched, pure=False): i
                   for i in plan.todo}
        pending = set(futures)
        while pending:
            try:
                done, pending = wait(pending, timeout=result_timeout_s, return_when="FIRST_COMPLETED")
            except TimeoutError:
                for future in pending:
                    i = futures[future]
                    why = (f"no result within {result_timeout_s:g} s of the last one: the worker summarising it "
                           "stopped answering")
                    records[i] = _refused(plan.files[i], str(InputError(why, file=plan.files[i])), False)
                    future.cancel()
                    if progress:
                        progress(records[i], len(records), len(plan.files), refused())
                break
            for future in done:
                again = _record_result(plan, futures, future, job, client, records)
                if again is not None:
                    futures[again] = futures[future]
                    pending.add(again)
                elif progress:
                    progress(records[futures[future]], len(records), len(plan.files), refused())
                future.release()
    return _combine(plan, records)


def _largest_first(plan):
    """Indices of the files to do, the largest first (a file whose size is unknown last), ties in file order."""
    return sorted(plan.todo, key=lambda i: -plan.stats[i].st_size if i in plan.stats else 1)


def summarize_archive_file_safely(path, job, recompute=False, memory_limit=None):
    """:func:`summarize_archive_file` where a failure of the tool refuses the file, as a failed task does."""
    try:
        return summarize_archive_file(path, job, recompute, memory_limit)
    except Exception as exc:  # noqa: BLE001 - one file's failure never stops the archive
        why = f"the summary failed: {type(exc).__name__}: {exc}"
        return _refused(path, str(InputError(why, file=path)), False)


def _record_result(plan, futures, future, job, client, records):
    """Put a finished task's record in ``records``; a cache entry found not to match is submitted again (returned)."""
    i = futures[future]
    try:
        rec = future.result()
    except Exception as exc:  # noqa: BLE001 - a lost worker refuses its file, the archive goes on
        why = "the worker summarising it died (most likely out of memory)" if "Killed" in type(exc).__name__ \
            else f"the worker failed: {type(exc).__name__}: {exc}"
        rec = _refused(plan.files[i], str(InputError(why, file=plan.files[i])), False)
    if _settle(plan, i, rec, records):
        return client.submit(summarize_archive_file, plan.files[i], job, True, pure=False)
    return None


def _settle(plan, i, rec, records):
    """Put file ``i``'s record in ``records`` (and the cache); True when it must be summarised again instead."""
    if rec["status"] == "cached":
        cached, problem = plan.cache.load(rec["entry"]) if plan.cache else (None, None)
        if cached is None:  # found by its digest, but the entry does not match it: summarised again
            plan.mismatched[i] = problem or "it vanished during the run"
            return True
        rec = _from_cache(cached, plan.files[i])
    elif plan.cache and rec.get("cacheable"):
        plan.cache.store(rec)
    if i in plan.mismatched and rec["status"] == "ok":
        rec = {**rec, "status": "recomputed", "reason": f"recomputed: cache entry did not match ({plan.mismatched[i]})"}
    if plan.cache and rec.get("digest") and i in plan.stats:
        plan.cache.remember(plan.files[i], plan.stats[i], rec["digest"])
    records[i] = rec
    return False


def _combine(plan, records):
    tables, rows, unavailable, notes = [], [], {}, []
    for i, path in enumerate(plan.files):
        rec, groups = records[i], plan.groups[i]
        rows.append({**{c: rec.get(c) for c in STATUS_COLUMNS}, "path": path, **groups})
        if rec["status"] == "refused":
            continue
        table = rec["table"].copy()
        table["source"] = path
        for name, value in groups.items():
            if name != "field" or plan.job.field is None:
                table[name] = value
        tables.append(table)
        for key, reason in rec.get("unavailable", {}).items():
            unavailable.setdefault(key, reason)
        notes += rec.get("notes", [])
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame(columns=[*SUMMARY_COLUMNS, "source"])
    group_names = [g for g in dict.fromkeys(["machine", "date", *(n for g in plan.groups for n in g)])
                   if g in table.columns and g != "field"]
    front = [*SUMMARY_COLUMNS, *group_names, "source"]
    table = table[[*front, *(c for c in table.columns if c not in front)]]
    table.attrs["source"] = f"{len(tables)} log(s)"
    files = pd.DataFrame(rows)
    files["reason"] = files["reason"].fillna("")
    return ArchiveSummary(table, files, unavailable, tuple(notes))


def summarize_archive(inputs, *, client=None, cache=None, group_by_path=None, column_map=None, units=None,
                      settings=None, fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L, calibration=None, field=None,
                      progress=None, verify="stat", result_timeout_s=RESULT_TIMEOUT_S):
    """Summarise an archive of raw logs on dask: one task per file, bad files refused, results cached.

    Parameters
    ----------
    inputs : sequence of str or pathlib.Path
        Files, directories (recursive) and glob patterns (:func:`discover_logs`).
    client : distributed.Client, optional
        Cluster to run on; when omitted, worker processes of this machine (one per core, from
        :data:`~collector_model.fieldlogs.cluster.PROCESS_MIN_BYTES` of logs to do), else this process.
    cache : str or pathlib.Path, optional
        Cache directory (:class:`ArchiveCache`); never searched for logs.
    group_by_path : str, optional
        :class:`PathTemplate` of the archive's layout, e.g. ``{machine}/{date}/*.csv``.
    column_map, units, settings, fuel_density_kg_per_l, calibration, field
        As for :func:`collector_model.fieldlogs.summarize_log`.
    progress : callable, optional
        See :func:`run_archive`.
    verify : {"stat", "content"}, default "stat"
        How a log in the cache is recognised as unchanged: by the size and modification time
        recorded with its digest, or by reading it again and comparing its digest.
    result_timeout_s : float, default :data:`RESULT_TIMEOUT_S`
        See :func:`run_archive` [s].

    Returns
    -------
    ArchiveSummary
    """
    plan = plan_archive(inputs, cache=cache, group_by_path=group_by_path, column_map=column_map, units=units,
                        settings=settings, fuel_density_kg_per_l=fuel_density_kg_per_l, calibration=calibration,
                        field=field, verify=verify, workers=False if client else None)
    return run_archive(plan, client, progress, result_timeout_s,
                       workers=1 if client else local_processes(tasks=len(plan.todo), size_bytes=plan.todo_bytes))

"""Archives on worker processes of this machine, forked from the process itself or from the fork server (no cluster).

Real processes: the logs are small SYNTHETIC logs, the expected summaries those of the same run in
this process; a worker is killed by a real SIGKILL while it holds a file, or dies of a real SIGSEGV.
"""

from __future__ import annotations

import multiprocessing
import os
import platform
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow
import pytest

from collector_model import fieldlogs
from collector_model.fieldlogs import heap, isolation
from collector_model.fieldlogs.archive import _largest_first, summarize_archive_file_safely
from collector_model.fieldlogs.local_pool import LocalPool
from collector_model.identify.calibration import default_calibration

NUMERIC = [c for c in fieldlogs.SUMMARY_COLUMNS if c != "field"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("pool")
    for k in range(3):
        path = root / f"M{k}" / "day.csv"
        path.parent.mkdir()
        fieldlogs.write_log_csv(fieldlogs.synthetic_log(20 + k, 2, sampling_rate_hz=50.0, field=f"F{k}").log, path)
    fieldlogs.synthetic_log(30, 2, sampling_rate_hz=50.0, field="F9").log.to_parquet(root / "M0" / "b.parquet")
    (root / "M1" / "bad.csv").write_text("a,b\n1,2\n")
    isolation.start_forkserver()  # what the command line does while it plans: the imports run meanwhile
    return root


@pytest.fixture(scope="module")
def cal():
    return default_calibration()


def test_worker_processes_give_the_run_in_this_process_and_its_refusals(logs, cal):
    here = fieldlogs.run_archive(fieldlogs.plan_archive([logs], calibration=cal))
    plan = fieldlogs.plan_archive([logs], calibration=cal)
    forked = fieldlogs.run_archive(plan, workers=2)
    assert list(forked.files["status"]) == ["ok", "ok", "refused", "ok", "ok"]
    assert list(forked.files["reason"]) == list(here.files["reason"])  # the single-file reader's one line
    pd.testing.assert_frame_equal(forked.table[NUMERIC], here.table[NUMERIC])
    assert list(forked.table["source"]) == list(here.table["source"])
    # the memory limit is per worker: a file whose estimate exceeds it is refused, not read
    small = fieldlogs.plan_archive([logs / "M0"], calibration=cal)
    need = min(fieldlogs.memory_needed_bytes(f) for f in small.files)
    tight = fieldlogs.run_archive(small, workers=2, memory_limit=need // 2)
    assert list(tight.files["status"]) == ["refused", "refused"]
    assert all("memory limit" in r for r in tight.files["reason"])


def test_a_worker_that_dies_refuses_its_file_and_a_new_one_takes_the_next(logs, cal):
    plan = fieldlogs.plan_archive([logs / "M1", logs / "M2"], calibration=cal)
    good = [f for f in plan.files if f.endswith("day.csv")]
    with LocalPool(summarize_archive_file_safely, plan.job, 1, 2**30) as pool:
        for i, path in enumerate(good):
            pool.submit(i, path)

        def kill_the_first_worker():
            deadline = time.monotonic() + 60
            while not pool.busy and time.monotonic() < deadline:
                time.sleep(0.001)
            os.kill(next(iter(pool.busy.values()))[0].pid, signal.SIGKILL)

        killer = threading.Thread(target=kill_the_first_worker)
        killer.start()
        out = dict(pool.results(120))
        killer.join()
    statuses = sorted(out[i]["status"] for i in out)
    assert statuses == ["ok", "refused"]
    dead = next(i for i in out if out[i]["status"] == "refused")
    assert out[dead]["reason"].startswith(f"file '{good[dead]}': the process summarising it stopped abnormally "
                                          "(SIGKILL)")


def test_a_result_that_never_comes_refuses_the_files_in_hand_and_stops_the_workers(logs, cal):
    # A deadline shorter than any summary (a file may still finish while the second worker is forked)
    plan = fieldlogs.plan_archive([logs / f"M{k}" / "day.csv" for k in range(3)], calibration=cal)
    late = fieldlogs.run_archive(plan, result_timeout_s=1e-4, workers=2)
    refused = late.files[late.files["status"] == "refused"]
    assert len(refused) >= 1 and set(late.files["status"]) <= {"ok", "refused"}
    assert all("no result within 0.0001 s of the last one: the worker" in r for r in refused["reason"])
    # the workers in hand are killed; one already idle was told to stop and exits by itself (not waited for)
    for process in multiprocessing.active_children():
        if process.name == "collector-model-archive-worker":
            process.join(60)
    assert not [p for p in multiprocessing.active_children() if p.name == "collector-model-archive-worker"]


def _parent_of_worker(path, job, recompute, memory_limit):
    return {"path": path, "status": "ok", "parent": os.getppid()}


def test_a_pool_done_leaves_its_idle_workers_to_exit_by_themselves():
    with LocalPool(_parent_of_worker, None, 2, 2**30) as pool:
        for i in range(2):
            pool.submit(i, f"{i}.csv")
        out = dict(pool.results(120))
        workers = [process for _conn, process in pool.idle]
    assert sorted(out) == [0, 1] and len(workers) == 2
    for process in workers:  # told to stop, not killed: each ends its loop and exits by itself
        process.join(60)
        assert process.exitcode == 0


def test_a_process_with_other_threads_gets_its_workers_from_the_fork_server(logs):
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not isolation.fork_is_safe()
        with LocalPool(_parent_of_worker, None, 1, 2**30) as pool:
            pool.submit(0, "a.csv")
            (_key, record), = pool.results(120)
    finally:
        stop.set()
        other.join()
    assert record["parent"] != os.getpid()  # a child of the fork server, never a fork of this threaded process


_FORKED = """
import os, signal, sys
import pyarrow
from numpy._core.multiarray import _get_madvise_hugepage
from collector_model.fieldlogs.local_pool import LocalPool

def summarize(path, job, recompute, memory_limit):
    if path.endswith("crash.mf4"):
        os.kill(os.getpid(), signal.SIGSEGV)  # what a crash of a column reader does to its worker
    return {"path": path, "status": "ok", "parent": os.getppid(), "heap": pyarrow.default_memory_pool().backend_name,
            "threads": pyarrow.cpu_count(), "hugepages": _get_madvise_hugepage()}

with LocalPool(summarize, None, 2, 2**30) as pool:
    for i, path in enumerate(["a.csv", "crash.mf4", "b.csv"]):
        pool.submit(i, path)
    out = dict(pool.results(120))
print(os.getpid(), sys.modules["collector_model.fieldlogs.local_pool"].isolation.fork_is_safe())
for i in sorted(out):
    print(out[i]["status"], out[i].get("parent"), out[i].get("heap"), out[i].get("threads"), out[i].get("hugepages"),
          out[i].get("reason", ""))
"""


def test_a_process_without_other_threads_forks_its_workers_and_a_crash_refuses_only_its_file():
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    done = subprocess.run([sys.executable, "-c", _FORKED], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    head, *rows = done.stdout.splitlines()
    pid, safe = head.split()
    assert safe == "True"
    system = "system" if platform.libc_ver()[0] == "glibc" else None  # Arrow allocating from the kept heap
    # forks of the process itself, one Arrow thread each (2 workers share the cores), numpy asking for no huge pages
    assert rows[0] == f"ok {pid} {system or rows[0].split()[2]} {max(1, os.cpu_count() // 2)} False " and rows[2] == rows[0]
    assert rows[1] == ("refused None None None None file 'crash.mf4': the process summarising it stopped abnormally (SIGSEGV): "
                       "a crash of the Parquet, Feather or MDF4 decoder on a damaged or crafted file, or the system out "
                       "of memory (expected a file written by a data logger or by pyarrow / asammdf)")


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the heap is glibc's")
def test_a_kept_heap_serves_the_next_log_from_memory_freed_by_the_last_and_arrow_allocates_from_it():
    before = pyarrow.default_memory_pool().backend_name
    hugepages = heap.numpy_hugepages(True)
    faults = []
    with heap.kept_heap():
        assert pyarrow.default_memory_pool().backend_name == "system"
        assert heap.numpy_hugepages(False) is False  # numpy asks for no huge pages while logs are summarised
        for _log in range(2):
            at = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            held = [np.ones(3 * 2**20) for _ in range(3)]  # 24 MiB each, as a long log's columns: 72 MiB
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - at)
            del held  # more than glibc would keep (it trims from 64 MiB at most): handed back and faulted in again
    assert faults[1] < 0.1 * faults[0]  # the second log found its memory already there
    assert pyarrow.default_memory_pool().backend_name == before
    assert heap.numpy_hugepages(hugepages) is True  # the setting before the run, back


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="the heap is glibc's")
def test_a_kept_heap_keeps_blocks_above_the_largest_mmap_threshold_too():
    faults = []
    with heap.kept_heap():
        for _log in range(2):
            at = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            block = np.ones(6 * 2**20)  # 48 MiB, above glibc's largest mmap threshold (as a one-hour log's bytes)
            faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - at)
            del block
    assert faults[0] > 10_000 and faults[1] < 0.1 * faults[0]  # the second found the memory the first freed


def test_a_numpy_without_the_huge_page_setting_is_left_alone(monkeypatch):
    from numpy._core import multiarray

    monkeypatch.delattr(multiarray, "_set_madvise_hugepage")
    assert heap.numpy_hugepages(False) is None
    with heap.kept_heap():
        pass


def test_files_go_to_the_workers_largest_first(tmp_path, cal):
    for name, size in (("a.csv", 10), ("b.csv", 30), ("c.csv", 20), ("d.csv", 30)):
        (tmp_path / name).write_bytes(b"x" * size)
    plan = fieldlogs.plan_archive([tmp_path], calibration=cal)
    assert [Path(plan.files[i]).name for i in _largest_first(plan)] == ["b.csv", "d.csv", "c.csv", "a.csv"]


def test_the_command_lines_progress_bar_starts_no_thread_so_the_workers_are_still_forks_of_the_command():
    from collector_model.cli.log_commands import _progress_bar

    before = threading.active_count()
    report, close = _progress_bar(True)
    report(None, 0, 2, 0)
    report({"status": "ok"}, 1, 2, 0)
    try:
        assert threading.active_count() == before
    finally:
        close()

"""Archives on worker processes of this machine forked from the fork server (no cluster).

Real processes: the logs are small SYNTHETIC logs, the expected summaries those of the same run in
this process; a worker is killed by a real SIGKILL while it holds a file.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time

import pandas as pd
import pytest

from collector_model import fieldlogs
from collector_model.fieldlogs import isolation
from collector_model.fieldlogs.archive import summarize_archive_file_safely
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
    assert not [p for p in multiprocessing.active_children() if p.name == "collector-model-archive-worker"]

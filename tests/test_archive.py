"""Log archives on dask and the Parquet, Feather and MDF4 readers.

Every log is a small SYNTHETIC log written here (CSV, Parquet, Feather, MDF4 written with
asammdf). Clusters are real: in-process LocalClusters, one LocalCluster of worker processes and
one ``dask scheduler`` / ``dask worker`` pair started as subprocesses on 127.0.0.1; all are closed
by the tests. The expected summaries come from the single-file reader on the same data.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.feather as feather
import pytest

from collector_model import fieldlogs
from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.identify.calibration import default_calibration

ROOT = Path(__file__).resolve().parent.parent
NUMERIC = [c for c in fieldlogs.SUMMARY_COLUMNS if c != "field"]


@pytest.fixture(scope="module")
def cal():
    return default_calibration()


def _log(seed, field):
    return fieldlogs.synthetic_log(seed, 2, sampling_rate_hz=50.0, field=field).log


def write_csv(frame, path):
    path.parent.mkdir(parents=True, exist_ok=True)
    fieldlogs.write_log_csv(frame, path)


def write_parquet(frame, path):
    """Travel speed in km/h, named so in the column: the reader must convert it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    out = frame.rename(columns={"travel_speed_m_per_s": "travel_speed_km_h"})
    out["travel_speed_km_h"] = frame["travel_speed_m_per_s"] * 3.6
    out.to_parquet(path, index=False)


def write_feather(frame, path):
    """Fuel supply as 'Fuel in' in L/h, the unit only in the field metadata."""
    path.parent.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pandas(frame.drop(columns=["fuel_supply_l_per_min"]), preserve_index=False)
    fuel = pa.array(frame["fuel_supply_l_per_min"].to_numpy() * 60.0)
    table = table.append_column(pa.field("Fuel in", pa.float64(), metadata={"unit": "L/h"}), fuel)
    feather.write_feather(table, path)


def write_mdf(frame, path):
    """MDF4 as a logger writes it: named channels with units, GPS in its own group at its update instants."""
    from asammdf import MDF, Signal

    path.parent.mkdir(parents=True, exist_ok=True)
    t = frame["time_s"].to_numpy()
    main_group = [Signal(frame["engine_speed_rpm"].to_numpy(), t, name="Engine speed", unit="rpm")]
    main_group += [Signal(frame[c].to_numpy(), t, name=c, unit="") for c in frame.columns
                   if c not in ("time_s", "engine_speed_rpm", "travel_speed_m_per_s", "field", "label")]
    main_group.append(Signal(np.array([s.encode() for s in frame["field"].astype(str)]), t, name="field",
                             encoding="utf-8"))
    v = frame["travel_speed_m_per_s"].to_numpy()
    updates = np.flatnonzero(np.r_[True, np.diff(v) != 0])
    mdf = MDF(version="4.10")
    mdf.append(main_group)
    mdf.append([Signal(v[updates] * 3.6, t[updates], name="GPS speed", unit="km/h")])
    mdf.save(path, overwrite=True)
    mdf.close()


def _close(a, b):
    np.testing.assert_allclose(a[NUMERIC].to_numpy(dtype=float), b[NUMERIC].to_numpy(dtype=float), rtol=1e-9)


@pytest.mark.parametrize("writer", [write_parquet, write_feather, write_mdf], ids=["parquet", "feather", "mdf4"])
def test_binary_formats_give_the_summary_of_the_same_log_in_memory(writer, tmp_path, cal):
    frame = _log(11, "B1")
    path = tmp_path / {"write_parquet": "x.parquet", "write_feather": "x.feather", "write_mdf": "x.mf4"}[writer.__name__]
    writer(frame, path)
    expected = fieldlogs.summarize_log(frame, name=path.name, calibration=cal).table
    got = fieldlogs.summarize_log(fieldlogs.read_log_table(path), calibration=cal).table
    assert len(expected) == 2 and len(got) == len(expected)
    _close(got, expected)
    assert list(got["field"]) == ["B1", "B1"] and set(got["source"]) == {path.name}


@pytest.mark.parametrize("writer", [write_parquet, write_feather, write_mdf], ids=["parquet", "feather", "mdf4"])
def test_control_characters_in_binary_logs_are_refused_where_they_are(writer, tmp_path):
    frame = _log(11, "B1")
    frame["field"] = frame["field"].astype(str)
    frame.loc[37, "field"] = "B1\x1b[31m"  # an ANSI escape: the terminal of whoever reads the summary turns red
    path = tmp_path / {"write_parquet": "x.parquet", "write_feather": "x.feather", "write_mdf": "x.mf4"}[writer.__name__]
    writer(frame, path)
    with pytest.raises(InputError, match=rf"file '{path.name}', column 'field', row 38: a control character U\+001B"):
        fieldlogs.read_log_table(path)
    if writer is not write_mdf:  # the MDF writer above does not write the label channel
        writer(frame.rename(columns={"label": "label\u2028"}), path)
        with pytest.raises(InputError, match=r"column 'label\{U\+2028\}', row 0: a control character U\+2028 in the header"):
            fieldlogs.read_log_table(path)


def test_mdf_text_that_is_not_utf8_is_refused(tmp_path):
    frame = _log(11, "B1")
    frame["field"] = frame["field"].astype(str)
    path = tmp_path / "x.mf4"
    write_mdf(frame, path)
    from asammdf import MDF, Signal

    t = frame["time_s"].to_numpy()
    raw = [b"B1"] * len(t)
    raw[5] = b"caf\xe9"  # Latin-1
    raw = np.array(raw)
    mdf = MDF(version="4.10")
    mdf.append([Signal(frame["engine_speed_rpm"].to_numpy(), t, name="Engine speed", unit="rpm"),
                Signal(raw, t, name="field", encoding="latin-1")])
    mdf.save(path, overwrite=True)
    mdf.close()
    with pytest.raises(InputError, match=r"file 'x.mf4', column 'field', row 6: the text channel holds bytes that are not "
                                         r"UTF-8 \(byte 3 of the sample: 0xe9\)"):
        fieldlogs.read_log_table(path)


def test_unreadable_binary_logs_are_refused_naming_the_format(tmp_path):
    for name, what in (("x.parquet", "Parquet"), ("x.feather", "Feather"), ("x.mf4", "MDF4")):
        (tmp_path / name).write_bytes(b"not a log at all" * 10)
        with pytest.raises(InputError, match=f"x.{name.split('.')[1]}.*cannot be read as {what}"):
            fieldlogs.read_log_table(tmp_path / name)
    with pytest.raises(InputError, match="not a log format"):
        fieldlogs.log_format("x.xlsx")


def test_discovery_and_path_templates(tmp_path):
    for rel in ("a/M1/d1/x.csv", "a/M1/d2/y.parquet", "a/.hidden/z.csv", "a/cache/v1/k/e.parquet", "a/readme.md"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("t")
    root = tmp_path / "a"
    found = fieldlogs.discover_logs([root, f"{root}/**/*.csv", root / "M1/d1/x.csv"], exclude=[root / "cache"])
    assert [Path(p).relative_to(root).as_posix() for p in found] == ["M1/d1/x.csv", "M1/d2/y.parquet"]
    with pytest.raises(InputError, match="no log file matches"):
        fieldlogs.discover_logs([f"{root}/**/*.mf4"])
    template = fieldlogs.PathTemplate("{machine}/{date}/*.csv")
    assert template.match(found[0]) == {"machine": "M1", "date": "d1"}
    assert template.match(found[1]) is None
    deep = fieldlogs.PathTemplate("{machine}/**/{date}.mf4")
    assert deep.match("/s/M3/a/b/2024-06-01.mf4", root="/s") == {"machine": "M3", "date": "2024-06-01"}
    assert deep.match("/s/M3/2024-06-01.mf4", root="/s") == {"machine": "M3", "date": "2024-06-01"}
    assert deep.match("M3/a/2024-06-01.mf4") == {"machine": "M3", "date": "2024-06-01"}
    plan = fieldlogs.plan_archive([root], group_by_path="{machine}/{date}/*.csv")
    assert plan.todo == [0] and "does not fit --group-by-path" in plan.records[1]["reason"]
    for bad in ("{machine}/{machine}/*.csv", "*/*.csv", "{1x}/*.csv"):
        with pytest.raises(InputError, match="group"):
            fieldlogs.PathTemplate(bad)


@pytest.fixture
def season(tmp_path):
    """A season laid out machine/date/log: CSV, Parquet, MDF4 and one bad CSV; expected summaries per file."""
    root = tmp_path / "season"
    frames = {"M1/2024-06-01/a.csv": (write_csv, _log(1, "F1")),
              "M1/2024-06-02/b.parquet": (write_parquet, _log(2, "F1")),
              "M2/2024-06-01/c.mf4": (write_mdf, _log(3, "F2"))}
    for rel, (writer, frame) in frames.items():
        writer(frame, root / rel)
    (root / "M2/2024-06-01/bad.csv").write_text("a,b\n1,2\n")
    (root / "M2/2024-06-01/notes.md").write_text("not a log")
    return root


def _expected(path, cal):
    path = Path(path)
    source = path if path.suffix == ".csv" else fieldlogs.read_log_table(path)
    return fieldlogs.summarize_log(source, name=path.name, calibration=cal).table


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address="127.0.0.1:0") as cluster, \
            Client(cluster) as c:
        yield c


def test_archive_status_groups_and_windows_match_the_single_file_reader(season, client, cal):
    result = fieldlogs.summarize_archive([season], client=client, group_by_path="{machine}/{date}/*", calibration=cal)
    files = result.files
    assert [Path(p).relative_to(season).as_posix() for p in files["path"]] == [
        "M1/2024-06-01/a.csv", "M1/2024-06-02/b.parquet", "M2/2024-06-01/bad.csv", "M2/2024-06-01/c.mf4"]
    assert list(files["status"]) == ["ok", "ok", "refused", "ok"] and result.refused == 1
    with pytest.raises(InputError) as single:
        fieldlogs.read_log(season / "M2/2024-06-01/bad.csv")
    assert files["reason"].iloc[2] == str(single.value)
    good = [p for p, s in zip(files["path"], files["status"], strict=True) if s == "ok"]
    expected = [_expected(p, cal) for p in good]
    table = result.table
    assert list(files.loc[files["status"] == "ok", "windows"]) == [len(e) for e in expected]
    _close(table, pd.concat(expected, ignore_index=True))
    assert list(table["source"]) == [p for p, e in zip(good, expected, strict=True) for _ in range(len(e))]
    assert list(table["machine"]) == ["M1"] * 4 + ["M2"] * 2
    assert list(table["date"]) == ["2024-06-01"] * 2 + ["2024-06-02"] * 2 + ["2024-06-01"] * 2
    groups = result.groups()
    assert groups[["machine", "field", "date", "files", "windows"]].values.tolist() == [
        ["M1", "F1", "2024-06-01", 1, 2], ["M1", "F1", "2024-06-02", 1, 2], ["M2", "F2", "2024-06-01", 1, 2]]


def test_a_result_that_never_comes_refuses_its_file_after_the_deadline(tmp_path, client, cal):
    # A deadline shorter than any summary: the run does not wait for ever, it refuses the files still out and
    # ends with what it has; the worker stays usable for the next run.
    write_csv(_log(5, "F5"), tmp_path / "slow.csv")
    late = fieldlogs.summarize_archive([tmp_path], client=client, calibration=cal, result_timeout_s=1e-4)
    assert list(late.files["status"]) == ["refused"] and late.refused == 1
    assert "no result within 0.0001 s of the last one" in late.files["reason"].iloc[0]
    again = fieldlogs.summarize_archive([tmp_path], client=client, calibration=cal)
    assert list(again.files["status"]) == ["ok"]


def test_machine_and_date_columns_of_a_log_group_its_windows(tmp_path, client, cal):
    frame = _log(4, "F3")
    frame["Machine ID"] = "K7"
    frame["date"] = np.where(frame["time_s"] < frame["time_s"].iloc[-1] / 2, "2024-07-01", "2024-07-02")
    write_csv(frame, tmp_path / "k.csv")
    write_parquet(frame, tmp_path / "k.parquet")
    result = fieldlogs.summarize_archive([tmp_path], client=client, calibration=cal)
    table = result.table
    assert list(result.files["status"]) == ["ok", "ok"]
    first = table["start_s"].to_numpy() < frame["time_s"].iloc[-1] / 2
    assert list(table["machine"]) == ["K7"] * 4
    assert list(table["date"]) == list(np.where(first, "2024-07-01", "2024-07-02"))


def test_cache_reruns_only_new_or_changed_logs_and_survives_an_interrupted_run(season, tmp_path, client, cal):
    cache = tmp_path / "cache"
    options = {"cache": cache, "group_by_path": "{machine}/{date}/*", "calibration": cal}
    summarised = []
    progress = lambda rec, done, total, refused: rec and summarised.append(rec["status"])  # noqa: E731

    def run():
        summarised.clear()
        return fieldlogs.summarize_archive([season], client=client, progress=progress, **options)

    first = run()
    second = run()
    assert list(second.files["status"]) == ["unchanged", "unchanged", "refused", "unchanged"]
    assert summarised == []  # nothing read again: the sizes and times are those of the recorded digests
    assert second.files["reason"].iloc[2] == first.files["reason"].iloc[2]
    pd.testing.assert_frame_equal(second.table, first.table, check_dtype=False)

    write_feather(_log(5, "F2"), season / "M2/2024-06-02/d.feather")
    third = run()
    assert list(third.files["status"]) == ["unchanged", "unchanged", "refused", "unchanged", "ok"]
    assert summarised == ["ok"] and len(third.table) == len(first.table) + 2

    a = season / "M1/2024-06-01/a.csv"
    os.utime(a, ns=(time.time_ns(), time.time_ns() + 10**9))  # touched, same bytes: the digest says unchanged
    assert list(run().files["status"])[0] == "unchanged" and summarised == ["unchanged"]
    a.write_bytes(a.read_bytes() + b"\n")  # other bytes: summarised again
    assert list(run().files["status"])[0] == "ok"

    new_cache = tmp_path / "cache2"

    def interrupt(rec, done, total, refused):
        if rec is not None:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fieldlogs.summarize_archive([season], client=client, progress=interrupt, **{**options, "cache": new_cache})
    plan = fieldlogs.plan_archive([season], **{**options, "cache": new_cache})
    assert len(plan.todo) <= len(plan.files) - 1  # the file that finished is kept


def test_a_log_larger_than_the_task_memory_limit_is_refused_and_not_cached(tmp_path, cal):
    write_csv(_log(6, "F1"), tmp_path / "logs" / "big.csv")
    need = fieldlogs.memory_needed_bytes(tmp_path / "logs" / "big.csv")
    assert need == 5 * (tmp_path / "logs" / "big.csv").stat().st_size
    options = {"cache": tmp_path / "cache", "calibration": cal}
    with fieldlogs.archive_client(threads=True, memory_limit=need // 2) as small:
        result = fieldlogs.summarize_archive([tmp_path / "logs"], client=small, **options)
    assert list(result.files["status"]) == ["refused"]
    assert "memory limit" in result.files["reason"].iloc[0] and "MiB" in result.files["reason"].iloc[0]
    with fieldlogs.archive_client(threads=True, memory_limit=need * 2) as enough:
        again = fieldlogs.summarize_archive([tmp_path / "logs"], client=enough, **options)
    assert list(again.files["status"]) == ["ok"]


def _heartbeat_fails_after_close(dask_worker):
    """Log, once this worker has closed, what its heartbeat logs when the scheduler's comm closes under it
    (distributed.worker.Worker.heartbeat): the race dask's shutdown loses in about one run in ten."""
    import logging

    from distributed.comm.core import CommClosedError

    async def after_close():
        await dask_worker.finished()
        try:
            raise CommClosedError("in <TCP (closed) ConnectionPool.heartbeat_worker>: Stream is closed")
        except OSError:
            logging.getLogger("distributed.worker").exception("Failed to communicate with scheduler during heartbeat.")

    dask_worker.loop.add_callback(after_close)


def test_an_in_process_cluster_prints_nothing_while_it_lives_and_closes(capfd):
    """dask's own loggers in this process are quiet for the life of an in-process cluster, its close included: an
    in-process stream closed under a message in flight logged ``Batched Comm Closed`` with its traceback at INFO,
    now and then, after the command's output. Their levels are restored afterwards."""
    import logging

    import distributed  # noqa: F401  (its import sets its loggers' levels: those are the levels to keep)

    from collector_model.fieldlogs.cluster import quiet_dask_logs

    batched = logging.getLogger("distributed.batched")
    before = (logging.getLogger("distributed").level, batched.level)
    with fieldlogs.archive_client(threads=True, workers=2) as client:
        assert client.run(os.getpid)  # a working cluster
        # dask's own silencing (of its handlers) ends inside the cluster's close: the loggers' levels hold to the end
        assert batched.getEffectiveLevel() == logging.CRITICAL
        try:
            raise OSError("in-process comm closed")
        except OSError:
            batched.info("Batched Comm Closed <InProc (closed)>", exc_info=True)
        logging.getLogger("distributed.made_later").error("a logger made while the cluster runs")
    assert (logging.getLogger("distributed").level, batched.level) == before
    out, err = capfd.readouterr()
    assert "Batched Comm Closed" not in out + err and "made while the cluster runs" not in out + err, err
    with quiet_dask_logs():  # with no cluster at all, which silences nothing itself
        batched.error("Batched Comm Closed <InProc (closed)>")
    assert "Batched Comm Closed" not in "".join(capfd.readouterr())


@pytest.mark.slow
def test_archive_client_starts_worker_processes_and_closes_them(season, cal, capfd):
    """Worker processes started and closed, printing nothing even when their shutdown loses its race: here made
    certain, the scheduler closed before the client and the workers, each of which then logs the heartbeat's
    CommClosedError traceback after it has closed (dask quiets a worker's logs only until it has closed: the
    traceback, and INFO lines on the streams the scheduler closed, were printed)."""
    import dask

    quick = None
    try:
        with fieldlogs.archive_client(workers=2, tasks=5) as c:
            pids = set(c.run(os.getpid).values())
            assert len(pids) == 2 and os.getpid() not in pids
            result = fieldlogs.summarize_archive([season / "M1"], client=c, calibration=cal)
            assert list(result.files["status"]) == ["ok", "ok"]
            assert len(c.run(_heartbeat_fails_after_close)) == 2
            c.cluster.sync(c.cluster.scheduler.close)
            time.sleep(0.5)  # the workers' answers to the closed streams
            # the cluster's close then asks the closed scheduler for its workers: given up in 1 s, not dask's 30
            quick = dask.config.set({"distributed.comm.timeouts.connect": "1s"})
    finally:
        if quick is not None:
            quick.__exit__(None, None, None)
    with fieldlogs.archive_client(workers=2, tasks=1) as c:  # one file: one worker, in this process
        assert set(c.run(os.getpid).values()) == {os.getpid()}
    for pid in pids:
        with pytest.raises(ProcessLookupError):
            for _ in range(50):
                os.kill(pid, 0)
                time.sleep(0.1)
    out, err = capfd.readouterr()
    # Only the cluster's output counts: an earlier test's background thread in this process may log meanwhile.
    printed = [ln for ln in (out + err).splitlines() if re.search(r"Traceback|distributed|tornado|asyncio|Comm|Error", ln)]
    assert printed == [], err


def test_cli_archive_summary_feeds_calibrate_and_validate(season, tmp_path, capsys):
    out, status, cache = tmp_path / "summary.csv", tmp_path / "status.csv", tmp_path / "cache"
    argv = ["logs", "summarize", str(season), "--threads", "--group-by-path", "{machine}/{date}/*", "--out", str(out),
            "--status", str(status), "--cache", str(cache)]
    assert main(argv) == 2  # one log refused: the others are summarised, the exit status says so
    err = capsys.readouterr().err
    assert [ln for ln in err.splitlines() if ln.startswith("error: ")] == [
        ln for ln in err.splitlines() if "bad.csv" in ln and "no time column" in ln and ln.startswith("error: ")]
    assert "6 steady window(s) from 4 log(s) (3 ok, 0 unchanged, 1 refused)" in err
    assert list(pd.read_csv(status)["status"]) == ["ok", "ok", "refused", "ok"]
    summary = pd.read_csv(out)
    assert len(summary) == 6 and {"machine", "date", "source"} <= set(summary.columns)

    assert main(["calibrate", "--field", str(out), "--out", str(tmp_path / "cal.json")]) == 0
    capsys.readouterr()
    assert main(["validate", "--field", str(out), "--json"]) == 0
    doc = doc_csv = json.loads(capsys.readouterr().out)
    assert doc["fuel_rate"]["n"] == 6

    assert main(["logs", "summarize", str(season), "--threads", "--group-by-path", "{machine}/{date}/*", "--json",
                 "--cache", str(cache)]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert [f["status"] for f in doc["files"]] == ["unchanged", "unchanged", "refused", "unchanged"]
    assert len(doc["conditions"]) == 6 and sum(g["windows"] for g in doc["groups"]) == 6

    parquet = tmp_path / "summary.parquet"
    assert main(["logs", "summarize", str(season / "M1"), "--threads", "--out", str(parquet), "--progress"]) == 0
    bar = capsys.readouterr().err
    assert "2/2" in bar and "refused=0" in bar and "log/s" in bar
    back = pd.read_parquet(parquet)
    np.testing.assert_allclose(back[NUMERIC].to_numpy(float), summary[NUMERIC].iloc[:4].to_numpy(float), rtol=1e-5)

    # a Parquet summary is a field table too: the same validation as the CSV of the same windows
    everything = tmp_path / "season.parquet"
    assert main(["logs", "summarize", str(season), "--threads", "--group-by-path", "{machine}/{date}/*", "--out",
                 str(everything), "--cache", str(cache)]) == 2
    capsys.readouterr()
    assert main(["validate", "--field", str(everything), "--json"]) == 0
    from_parquet = json.loads(capsys.readouterr().out)
    assert from_parquet["fuel_rate"]["n"] == 6
    # the CSV rounds cells to 6 digits, which the Willans fit of 6 windows carries to the 4th digit of its metrics
    for key in ("hydraulic_power", "driving_power", "engine_power", "fuel_rate"):
        assert from_parquet[key] == pytest.approx(doc_csv[key], rel=1e-3, abs=1e-5), key


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cli_runs_on_a_dask_scheduler_and_worker_started_apart(season, tmp_path, capsys, cal):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env, "cwd": tmp_path}
    procs = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], **quiet)]
    try:
        procs.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--host", "127.0.0.1",
                                       "--no-nanny", "--nthreads", "1", "--memory-limit", "2GB",
                                       "--no-dashboard"], **quiet))
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout="2s") as c:
                    c.wait_for_workers(1, timeout=60)
                    worker_pids = set(c.run(os.getpid).values())
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.3)
        assert os.getpid() not in worker_pids
        out = tmp_path / "summary.csv"
        assert main(["logs", "summarize", str(season / "M1"), str(season / "M2" / "*" / "*.mf4"), "--scheduler",
                     address, "--out", str(out)]) == 0
        expected = pd.concat([_expected(p, cal) for p in sorted(season.glob("M1/*/*")) + [season / "M2/2024-06-01/c.mf4"]],
                             ignore_index=True)
        np.testing.assert_allclose(pd.read_csv(out)[NUMERIC].to_numpy(float), expected[NUMERIC].to_numpy(float),
                                   rtol=1e-5)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_a_small_archive_is_summarised_in_this_process_within_its_memory_limit(tmp_path, cal):
    from dataclasses import replace

    from collector_model.fieldlogs.cluster import PROCESS_MIN_BYTES, SERVER_PROCESS_MIN_BYTES

    log = tmp_path / "logs" / "day.csv"
    write_csv(_log(7, "F1"), log)
    need = fieldlogs.memory_needed_bytes(log)
    assert fieldlogs.local_processes(tasks=1, size_bytes=log.stat().st_size) == 1
    for forked, least in ((True, PROCESS_MIN_BYTES), (False, SERVER_PROCESS_MIN_BYTES)):  # from here, or the server
        assert fieldlogs.local_processes(workers=2, tasks=2, size_bytes=least - 1, forked=forked) == 1
        assert fieldlogs.local_processes(workers=2, tasks=2, size_bytes=least, forked=forked) == 2
    assert PROCESS_MIN_BYTES < SERVER_PROCESS_MIN_BYTES
    assert fieldlogs.local_processes(workers=2, tasks=2, size_bytes=PROCESS_MIN_BYTES) == (
        2 if fieldlogs.isolation.fork_is_safe() else 1)  # by default: forked when this process has no other thread
    assert fieldlogs.local_processes(workers=3, tasks=2) == 2  # never more workers than files
    assert not fieldlogs.needs_cluster(workers=2, tasks=2, size_bytes=PROCESS_MIN_BYTES)  # forked here, no cluster
    assert fieldlogs.needs_cluster(threads=True) and fieldlogs.needs_cluster(scheduler="tcp://127.0.0.1:1")
    small = fieldlogs.run_archive(fieldlogs.plan_archive([log], calibration=cal), memory_limit=need // 2)
    assert list(small.files["status"]) == ["refused"] and "memory limit" in small.files["reason"].iloc[0]
    done = fieldlogs.run_archive(fieldlogs.plan_archive([log], calibration=cal), memory_limit=need * 2)
    single = fieldlogs.summarize_log(fieldlogs.read_log(log), calibration=cal).table
    assert list(done.files["status"]) == ["ok"]
    pd.testing.assert_frame_equal(done.table[NUMERIC].reset_index(drop=True), single[NUMERIC].reset_index(drop=True))
    # a failure of the tool on one file refuses that file, as a failed dask task does, and the run goes on
    plan = fieldlogs.plan_archive([log], calibration=cal)
    plan.job = replace(plan.job, settings="not settings")
    broken = fieldlogs.run_archive(plan)
    assert list(broken.files["status"]) == ["refused"] and "the summary failed" in broken.files["reason"].iloc[0]

"""Archives, caches, schedulers and options under hostile input: nothing hangs, nothing lies, one line and exit 2.

Hangs are caught by an alarm: a request still running after its deadline fails the test instead of
blocking the suite. Clusters are real: an in-process LocalCluster (tcp on 127.0.0.1, so a
``dask worker`` subprocess can join it) and a socket server that accepts and never answers.
"""

from __future__ import annotations

import contextlib
import os
import re
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from bad_inputs import REQUESTS

from collector_model import fieldlogs
from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.fieldlogs import cluster
from collector_model.files import write_file
from collector_model.identify.calibration import default_calibration
from collector_model.inputs.work_profile import WorkProfile
from collector_model.model.simulation import Scenario
from collector_model.studies.design import DesignProblem, parse_vary


class Hung(BaseException):
    """Raised by the alarm: not an Exception, so the command line's boundary does not turn it into a refusal."""


@contextlib.contextmanager
def deadline(seconds):
    def ring(signum, frame):
        raise Hung(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, ring)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def cal():
    return default_calibration()


def _log(path, seed=1):
    path.parent.mkdir(parents=True, exist_ok=True)
    fieldlogs.write_log_csv(fieldlogs.synthetic_log(seed, 2, sampling_rate_hz=20.0).log, path)
    return path


def _one_line_refusal(err, pattern):
    errors = [line for line in err.splitlines() if line.startswith("error:") or " error: " in line]
    assert "Traceback" not in err and "internal error" not in err, err
    assert len(errors) == 1 and re.search(pattern, errors[0]), err


@pytest.mark.parametrize("case", REQUESTS, ids=lambda c: f"{c.group}: {c.name}")
def test_hostile_requests_are_refused_in_one_line(case, tmp_path, capsys):
    if case.make:
        case.make(tmp_path)
    argv = [a.replace("{tmp}", str(tmp_path)).replace("{log}", str(tmp_path / "log.csv")) for a in case.argv]
    with deadline(60):
        try:
            status = main(argv)
        except SystemExit as exc:  # argparse's refusal
            status = exc.code
    assert status == 2
    _one_line_refusal(capsys.readouterr().err, case.message)


# ---------------------------------------------------------------------------------------------
# Archives: only regular files, symlink loops, templates in linear time
# ---------------------------------------------------------------------------------------------

def test_fifos_and_devices_in_an_archive_are_refused_by_name_before_any_read(tmp_path):
    _log(tmp_path / "a" / "good.csv")
    os.mkfifo(tmp_path / "a" / "pipe.csv")
    (tmp_path / "a" / "zero.parquet").symlink_to("/dev/zero")
    for inputs in ([tmp_path / "a"], [f"{tmp_path}/**/*"], [tmp_path / "a" / "pipe.csv", tmp_path / "a" / "good.csv"]):
        plan = fieldlogs.plan_archive(inputs, calibration=default_calibration())
        names = [Path(p).name for p in plan.files]
        assert [names[i] for i in plan.todo] == ["good.csv"]
        refused = {names[i]: r["reason"] for i, r in plan.records.items()}
        assert "FIFO (named pipe), not a regular file" in refused["pipe.csv"]
        if "zero.parquet" in refused:
            assert "character device, not a regular file" in refused["zero.parquet"]
    with deadline(5), pytest.raises(InputError, match="FIFO"):
        fieldlogs.file_digest(tmp_path / "a" / "pipe.csv")


def test_symlink_loops_under_double_star_are_searched_once(tmp_path):
    root = tmp_path / "season" / "M1"
    _log(root / "x.csv")
    (root / "again").symlink_to(root)  # two loops: glob would walk 2**40 paths
    (root / "back").symlink_to(root.parent)
    (root / "sub").mkdir()
    (root / "sub" / "y.csv").write_text("t")
    with deadline(10):
        found = fieldlogs.discover_logs([f"{tmp_path}/season/**/*.csv"])
        walked = fieldlogs.discover_logs([tmp_path / "season"])
    assert [Path(p).relative_to(tmp_path).as_posix() for p in found] == ["season/M1/sub/y.csv", "season/M1/x.csv"]
    assert sorted(Path(p).name for p in walked) == ["x.csv", "y.csv"]


def test_path_templates_with_many_double_stars_match_in_linear_time():
    deep = "/".join(f"d{i}" for i in range(40))
    template = fieldlogs.PathTemplate("/".join(["**"] * 8) + "/{machine}/**/{date}.csv")
    with deadline(5):  # 112 s with the backtracking regular expression
        assert template.match(deep + "/z.mf4") is None
        assert template.match(deep + "/x.txt", root="d0") is None
        assert template.match(deep + "/2024-06-01.csv") == {"machine": "d39", "date": "2024-06-01"}
    many = fieldlogs.PathTemplate("**/{machine}/" + "*/" * 3 + "{date}_*.csv")
    assert many.match("/s/M7/a/b/c/2024-06-02_run.csv", root="/s") == {"machine": "M7", "date": "2024-06-02"}
    assert many.match("/M7/a/2024-06-02_run.csv") is None


def test_glob_keeps_globs_rules_for_hidden_names(tmp_path):
    for rel in ("a/.h/x.csv", "a/v/.y.csv", "a/v/z.csv", "a/.h/w/q.csv"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("t")
    names = lambda pattern: [Path(p).relative_to(tmp_path).as_posix() for p in fieldlogs.discover_logs([pattern])]  # noqa: E731
    assert names(f"{tmp_path}/a/**/*.csv") == ["a/v/z.csv"]
    assert names(f"{tmp_path}/a/.h/*.csv") == ["a/.h/x.csv"]
    assert names(f"{tmp_path}/a/*/.*.csv") == ["a/v/.y.csv"]
    assert names(f"{tmp_path}/a/.*/**/*.csv") == ["a/.h/w/q.csv", "a/.h/x.csv"]


# ---------------------------------------------------------------------------------------------
# Caches that cannot lie
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def local():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp", host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as c, Client(c) as client:
        yield c, client


def _entry_files(cache, suffix):
    return sorted(Path(cache).glob(f"v*/*/*.{suffix}"))


def test_edited_or_corrupt_cache_entries_are_recomputed_and_said_so(tmp_path, local, cal):
    logs, cache = tmp_path / "logs", tmp_path / "cache"
    _log(logs / "a.csv", 1)
    _log(logs / "b.csv", 2)
    run = lambda: fieldlogs.summarize_archive([logs], client=local[1], cache=cache, calibration=cal)  # noqa: E731
    first = run()
    assert list(first.files["status"]) == ["ok", "ok"]
    a, b = _entry_files(cache, "parquet")
    edited = pd.read_parquet(a)
    edited["fuel_rate_kg_per_h"] = -999.0
    edited.to_parquet(a, index=False)
    b.write_bytes(b.read_bytes()[:100])  # a corrupt entry
    again = run()
    assert list(again.files["status"]) == ["recomputed", "recomputed"]
    assert all(r.startswith("recomputed: cache entry did not match") for r in again.files["reason"])
    pd.testing.assert_frame_equal(again.table, first.table, check_dtype=False)
    assert (again.table["fuel_rate_kg_per_h"] > 0).all()
    assert list(run().files["status"]) == ["unchanged", "unchanged"]  # stored again, and whole

    other = pd.read_parquet(a).assign(extra_column=1.0)  # other columns
    other.to_parquet(a, index=False)
    meta = _entry_files(cache, "json")[1]
    meta.write_text(meta.read_text().replace('"windows": 2', '"windows": 7'))  # the record edited
    with_other = run()
    assert list(with_other.files["status"]) == ["recomputed", "recomputed"]
    assert "extra_column" not in with_other.table.columns
    pd.testing.assert_frame_equal(with_other.table, first.table, check_dtype=False)


def test_verify_content_sees_a_log_edited_in_place_with_size_and_time_kept(tmp_path, local, cal):
    logs, cache = tmp_path / "logs", tmp_path / "cache"
    path = _log(logs / "a.csv", 3)
    options = {"client": local[1], "cache": cache, "calibration": cal}
    first = fieldlogs.summarize_archive([logs], **options)
    st = path.stat()
    text = path.read_bytes()
    lines = text.split(b"\n")
    header = lines[0].split(b",")
    col = header.index(b"fuel_supply_l_per_min")
    for i in range(1, len(lines) - 1):  # the same number of characters, other fuel supply
        cells = lines[i].split(b",")
        cells[col] = cells[col].replace(b"0.", b"1.", 1) if cells[col].startswith(b"0.") else cells[col]
        lines[i] = b",".join(cells)
    edited = b"\n".join(lines)
    assert len(edited) == len(text) and edited != text
    path.write_bytes(edited)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert list(fieldlogs.summarize_archive([logs], **options).files["status"]) == ["unchanged"]  # the documented default
    checked = fieldlogs.summarize_archive([logs], verify="content", **options)
    assert list(checked.files["status"]) == ["ok"]
    assert not np.allclose(checked.table["fuel_rate_kg_per_h"], first.table["fuel_rate_kg_per_h"])
    with pytest.raises(InputError, match="--verify 'always'"):
        fieldlogs.plan_archive([logs], verify="always")


def test_cli_cache_status_names_recomputed_entries_and_help_documents_verify(tmp_path, capsys):
    _log(tmp_path / "logs" / "a.csv")
    argv = ["logs", "summarize", str(tmp_path / "logs"), "--threads", "--cache", str(tmp_path / "c"), "--out",
            str(tmp_path / "s.csv"), "--verify", "content"]
    assert main(argv) == 0
    (entry,) = _entry_files(tmp_path / "c", "parquet")
    entry.write_bytes(b"PAR1 not a parquet file PAR1")
    capsys.readouterr()
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "a.csv: recomputed: cache entry did not match" in err and "1 recomputed" in err
    with pytest.raises(SystemExit):
        main(["logs", "summarize", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "'stat' trusts the size and modification time" in text and "'content' reads every log again" in text


# ---------------------------------------------------------------------------------------------
# Schedulers: deadlines against a silent peer, clusters without workers or without the package
# ---------------------------------------------------------------------------------------------

@pytest.fixture
def silent_server():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    accepted, stop = [], threading.Event()

    def serve():
        server.settimeout(0.2)
        while not stop.is_set():
            with contextlib.suppress(OSError):
                accepted.append(server.accept()[0])

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}", accepted
    stop.set()
    thread.join()
    for conn in accepted:
        conn.close()
    server.close()


def test_a_scheduler_that_accepts_and_never_answers_is_refused_within_the_deadline(silent_server, tmp_path, capsys,
                                                                                   monkeypatch):
    address, accepted = silent_server
    with deadline(15), pytest.raises(InputError, match=r"cannot reach the dask scheduler .*no answer within 1 s"):
        with fieldlogs.archive_client(scheduler=address, timeout=1):
            pass
    assert accepted  # it did connect: the deadline held against a peer that never answers
    monkeypatch.setattr(cluster, "SCHEDULER_TIMEOUT_S", 1.0)
    _log(tmp_path / "a.csv")
    started = time.monotonic()
    with deadline(15):
        assert main(["logs", "summarize", str(tmp_path / "a.csv"), "--scheduler", address]) == 2
    assert time.monotonic() - started < 15
    _one_line_refusal(capsys.readouterr().err, r"no answer within 1 s")


@pytest.mark.slow
def test_a_cluster_without_workers_or_without_the_package_on_them_is_refused_saying_how_to_fix_it(local, tmp_path,
                                                                                                  capsys):
    lc, client = local
    address = lc.scheduler_address
    _log(tmp_path / "a.csv")
    argv = ["logs", "summarize", str(tmp_path / "a.csv"), "--scheduler", address]
    lc.scale(0)
    deadline_at = time.monotonic() + 30
    while client.scheduler_info()["workers"] and time.monotonic() < deadline_at:
        time.sleep(0.1)
    with deadline(30):
        assert main(argv) == 2
    _one_line_refusal(capsys.readouterr().err, rf"the dask scheduler at {address} has no workers")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    bare = tmp_path / "elsewhere"
    bare.mkdir()
    if subprocess.run([sys.executable, "-c", "import collector_model"], cwd=bare, env=env,
                      capture_output=True).returncode == 0:
        pytest.skip("collector_model is installed for this interpreter: no worker can lack it")
    worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--host", "127.0.0.1", "--no-nanny",
                               "--nthreads", "1", "--no-dashboard", "--memory-limit", "1GB"], cwd=bare, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        client.wait_for_workers(1, timeout=120)
        with deadline(60):
            assert main(argv) == 2
        _one_line_refusal(capsys.readouterr().err, r"collector_model is not installed on the dask worker\(s\) tcp://"
                                                   r"127\.0\.0\.1:\d+ \(expected the package installed on every worker")
    finally:
        worker.terminate()
        try:
            worker.wait(timeout=15)
        except subprocess.TimeoutExpired:
            worker.kill()
            worker.wait()
        lc.scale(1)


# ---------------------------------------------------------------------------------------------
# Options and budgets
# ---------------------------------------------------------------------------------------------

def test_workers_and_memory_limits_no_worker_can_run_with_are_refused():
    for workers in (0, -1, 2.5):
        with pytest.raises(InputError, match="at least 1"):
            with fieldlogs.archive_client(workers=workers):
                pass
    for limit in ("1B", "0", 0, -5, "lots"):
        with pytest.raises(InputError, match="--memory-limit"):
            cluster.memory_limit_bytes(limit)
    assert cluster.memory_limit_bytes("4GB") == 4 * 10**9 and cluster.memory_limit_bytes("auto") == "auto"
    assert cluster.memory_limit_bytes(1000, minimum=1) == 1000


def test_the_design_optimiser_holds_the_budget_of_optimum_before_allocating(cal):
    speeds = np.linspace(0.2, 1.2, 200_000)
    big = WorkProfile(speeds, np.full(speeds.size, 1 / speeds.size), "big.csv")
    with pytest.raises(InputError, match=r"the design search needs .* more than the budget .*--profile"):
        DesignProblem(Scenario(), (parse_vary("driving.max_travel_speed_m_per_s=0.6:1.4"),), big, cal)


# ---------------------------------------------------------------------------------------------
# Writes: whole or not at all
# ---------------------------------------------------------------------------------------------

@contextlib.contextmanager
def file_size_limit(n_bytes):
    """Writes past ``n_bytes`` fail with EFBIG, as on a full disk (SIGXFSZ ignored so the write returns an error)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (n_bytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)


def test_a_write_that_fails_midway_leaves_the_file_the_user_had(tmp_path, capsys):
    out = tmp_path / "calibration.json"
    out.write_text("the calibration of yesterday")
    out.chmod(0o640)
    with file_size_limit(1000):
        status = main(["calibrate", "--out", str(out)])
    assert status == 2
    _one_line_refusal(capsys.readouterr().err, rf"file '{out}': cannot write it \(File too large\); nothing was written")
    assert out.read_text() == "the calibration of yesterday" and sorted(tmp_path.iterdir()) == [out]
    link = tmp_path / "link.json"
    link.symlink_to(out)
    write_file(link, "new")  # through a symlink: the file it points to is replaced, the link kept
    assert out.read_text() == "new" and out.stat().st_mode & 0o777 == 0o640 and link.is_symlink()
    link.unlink()
    with pytest.raises(InputError, match="Is a directory"):
        write_file(tmp_path, b"x")
    assert sorted(tmp_path.iterdir()) == [out]


def test_a_peer_that_is_not_a_dask_scheduler_is_refused_in_one_line():
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)

    def answer():
        conn, _ = server.accept()
        conn.sendall(b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nhi" * 50)
        conn.close()

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        with deadline(15), pytest.raises(InputError, match=r"tcp://127\.0\.0\.1:\d+ did not answer as a dask scheduler"):
            cluster.check_scheduler(f"127.0.0.1:{server.getsockname()[1]}", timeout=5)
    finally:
        thread.join(5)
        server.close()

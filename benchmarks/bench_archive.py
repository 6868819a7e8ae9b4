"""Benchmark of log archives as the engineer waits for them (plain script; prints figures, asserts nothing).

N SYNTHETIC one-hour logs at 300 Hz (1 080 000 rows x 11 channels each, about 80 MB of CSV; copies of one log
with a different number of trailing blank lines, so every file has its own digest but the same work). Every
measurement is repeated, the repeats of the variants compared taken in turn (so that a burst of load on the
machine hits them alike), and medians are compared:

1. from the command line (``python -m collector_model logs summarize``, wall time of the whole command:
   start-up, imports, the workers' start, the run and the exit): the default choice and ``--workers 2`` against
   ``--workers 1`` (in process, the baseline); the default should never be slower;
2. through the API, each run in a fresh Python process with the package imported and the clock started before
   the run (so every start is in it, none left warm by an earlier repeat): in process (the baseline), on 2
   worker processes forked from that process (the command line's way, target 1.6 x from 4 h of log), on 2
   forked from the fork server (the way of a process with threads, such as the dashboard's server, which
   the run imitates with a thread), on a LocalCluster of 2 worker processes; the CPU time of the runs in process and
   on 2 forked workers (all their processes), and from it the most 2 workers could gain with both cores busy all
   the time (where the ratio is lost: the in-process run's second CSV reader thread, or the work costing more CPU
   on two cores at once); the start of a forked worker and
   of the fork server alone; the same runs on 2 logs of 6 minutes, and from both sizes where 2 workers break
   even, against the thresholds in use (:data:`collector_model.fieldlogs.cluster.PROCESS_MIN_BYTES` for workers
   forked from the calling process, ``SERVER_PROCESS_MIN_BYTES`` from the fork server);
3. the rerun from the cache with nothing changed, from the command line (target 1 s), against the first run.

Run: ``PYTHONPATH=. python benchmarks/bench_archive.py [--logs N] [--repeats N]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from collector_model import fieldlogs  # noqa: E402
from collector_model.fieldlogs.cluster import PROCESS_MIN_BYTES, SERVER_PROCESS_MIN_BYTES  # noqa: E402
from collector_model.identify.calibration import default_calibration  # noqa: E402

ROWS = 1_080_000  # 1 h at 300 Hz
SMALL_ROWS = 108_000  # 6 min at 300 Hz: the small archive (2 logs) beside the large one, for the break-even
RERUN_TARGET_S = 1.0


def _write_archive(directory, n, cal, rows=ROWS):
    syn = fieldlogs.synthetic_log(2024, 80, sampling_rate_hz=300.0, calibration=cal, field="bench")
    data = fieldlogs.write_log_csv(syn.log.iloc[:rows].reset_index(drop=True))
    for k in range(n):
        path = Path(directory, f"M{k % 2 + 1}", f"2024-06-{k + 1:02d}", "log.csv")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data + b"\n" * k)
    return len(data), rows / 300.0 / 3600.0


def cli_wall(*argv):
    """Wall time of one ``python -m collector_model ...`` [s] (it must succeed)."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "collector_model", *map(str, argv)], env=env, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    return wall


def interleaved(variants, repeats):
    """``{name: (median, runs)}`` of ``{name: fn}``, the repeats of the variants taken in turn [s]."""
    runs = {name: [] for name in variants}
    for _ in range(repeats):
        for name, fn in variants.items():
            runs[name].append(fn())
    return {name: (statistics.median(r), r) for name, r in runs.items()}


_API_RUN = """
import sys, threading, time
from collector_model import fieldlogs
from collector_model.identify.calibration import default_calibration
if __name__ == "__main__":
    how, root = sys.argv[1], sys.argv[2]
    cal = default_calibration()
    if how in ("2fs", "start"):  # a process with a thread besides the main one (the dashboard's server): fork server
        stop = threading.Event()
        threading.Thread(target=stop.wait, daemon=True).start()
    import resource

    def cpu_seconds():  # this process and its children reaped
        return sum(r.ru_utime + r.ru_stime for r in map(resource.getrusage, (resource.RUSAGE_SELF,
                                                                             resource.RUSAGE_CHILDREN)))
    cpu0 = cpu_seconds()
    t0 = time.perf_counter()
    if how in ("start", "fork"):  # a worker's start alone: forked here, or from the fork server started first
        from collector_model.fieldlogs import isolation
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(1, mp_context=isolation.worker_context()) as pool:
            pool.submit(int).result()
        print(time.perf_counter() - t0)
        sys.exit()
    if how == "cluster":
        with fieldlogs.archive_client(workers=2) as client:
            result = fieldlogs.summarize_archive([root], client=client, calibration=cal)
    else:
        result = fieldlogs.run_archive(fieldlogs.plan_archive([root], calibration=cal), workers=int(how[0]))
    wall = time.perf_counter() - t0
    assert (result.files["status"] == "ok").all(), result.files
    if how in ("1", "2"):  # CPU of the run, this process and its workers (reaped after the clock)
        import multiprocessing
        for child in multiprocessing.active_children():
            child.join()
        print("cpu", cpu_seconds() - cpu0)
    print(wall)
"""


def api_run(root, how):
    """Wall time of an API run in a fresh process, every start in the clock [s]: ``how`` "1" (in process), "2"
    (2 worker processes forked from it), "2fs" (2 from the fork server, the process having a second thread),
    "cluster" (a LocalCluster of 2 worker processes), "fork" or "start" (a worker's start alone: forked, or from
    the fork server)."""
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as fh:
        fh.write(_API_RUN)
    try:
        env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        done = subprocess.run([sys.executable, fh.name, how, str(root)], env=env, capture_output=True, text=True)
    finally:
        os.unlink(fh.name)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    words = done.stdout.split()
    if "cpu" in words:
        CPU.setdefault((how, str(root)), []).append(float(words[words.index("cpu") + 1]))
    return float(words[-1])


#: ``{(how, root): [CPU time of each run, all its processes]}`` of the API runs "1" and "2" [s].
CPU = {}


def _runs(runs):
    return ", ".join(f"{r:.2f}" for r in runs)


def break_even(one, two, small_bytes, large_bytes):
    """Size of log [bytes] from which 2 workers are faster than 1, from straight lines through the runs on
    ``small_bytes`` and ``large_bytes`` of log (``one``, ``two``: their seconds at both sizes); 0 when the 2 workers'
    line is below from 0 bytes, None when it never is."""
    (a1, b1), (a2, b2) = ((t[0] - (t[1] - t[0]) / (large_bytes - small_bytes) * small_bytes,
                           (t[1] - t[0]) / (large_bytes - small_bytes)) for t in (one, two))
    if b1 <= b2:
        return None
    return max((a2 - a1) / (b1 - b2), 0.0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=4, help="one-hour logs in the archive")
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each measurement (median reported)")
    args = ap.parse_args(argv)
    cal = default_calibration()
    print(f"machine: {os.cpu_count()} CPU(s); load average {os.getloadavg()[0]:.1f} at start")
    with tempfile.TemporaryDirectory() as tmp:
        root, out = Path(tmp, "archive"), Path(tmp, "summary.csv")
        size, hours = _write_archive(root, args.logs, cal)
        total = size * args.logs
        print(f"archive: {args.logs} logs of {hours:.2f} h ({size / 1e6:.0f} MB CSV each), {total / 1e6:.0f} MB; "
              f"worker processes from {PROCESS_MIN_BYTES / 1e6:.0f} MB of log to do ({SERVER_PROCESS_MIN_BYTES / 1e6:.0f} MB "
              "from the fork server)")

        cli = lambda *opts: lambda: cli_wall("logs", "summarize", root, "--out", out, *opts)  # noqa: E731
        m = interleaved({"1": cli("--workers", "1"), "2": cli("--workers", "2"), "default": cli()}, args.repeats)
        (one, ones), (two, twos), (default, defaults) = m["1"], m["2"], m["default"]
        print(f"command line, wall time: --workers 1 (in process, baseline) {one:.2f} s ({_runs(ones)}); "
              f"--workers 2 {two:.2f} s ({_runs(twos)}): {one / two:.2f} x faster; default choice {default:.2f} s "
              f"({_runs(defaults)}): {one / default:.2f} x faster (target: never slower, "
              f"{'met' if default <= one * 1.05 else 'NOT met'}, 5 % noise allowed); load average "
              f"{os.getloadavg()[0]:.1f}")

        small = Path(tmp, "small")
        small_size, _h = _write_archive(small, 2, cal, SMALL_ROWS)
        kinds = ("1", "2", "2fs", "cluster")
        # the small archive keyed "s", not by its count of logs: with --logs 2 the two archives would share keys
        variants = {(how, n): (lambda how=how, where=where: api_run(where, how))
                    for n, where in ((args.logs, root), ("s", small)) for how in kinds if n == args.logs
                    or how != "cluster"}
        variants.update({(how, 0): (lambda how=how: api_run(root, how)) for how in ("fork", "start")})
        m = interleaved(variants, args.repeats)
        t = {key: med for key, (med, _runs_) in m.items()}
        r = {key: _runs(runs) for key, (_med, runs) in m.items()}
        n = args.logs
        verdict = ("not set below 4 h" if n * hours < 4 else "met" if t["1", n] / t["2", n] >= 1.6 else "NOT met")
        print(f"API, fresh process, every start in the clock, {n} logs: in process (baseline) {t['1', n]:.2f} s "
              f"({r['1', n]}); 2 worker processes forked from it {t['2', n]:.2f} s ({r['2', n]}), "
              f"{t['1', n] / t['2', n]:.2f} x faster (target 1.6 x from 4 h of log: "
              f"{verdict}); 2 from the fork server (a process with "
              f"threads) {t['2fs', n]:.2f} s ({r['2fs', n]}), {t['1', n] / t['2fs', n]:.2f} x; LocalCluster of 2 "
              f"worker processes {t['cluster', n]:.2f} s ({r['cluster', n]}), {t['1', n] / t['cluster', n]:.2f} x; "
              f"load average {os.getloadavg()[0]:.1f}")
        one_cpu, two_cpu = (statistics.median(CPU[how, str(root)]) for how in ("1", "2"))
        print(f"  CPU time of those runs, all their processes: in process {one_cpu:.2f} s ({one_cpu / t['1', n]:.2f} "
              f"cores busy on average over its wall time; above 1 by the CSV reader's second thread), 2 workers "
              f"{two_cpu:.2f} s ({two_cpu / one_cpu:.2f} x the CPU in process: both cores busy at once, each worker's "
              f"first log, the forks); with both cores busy all the time 2 workers could be at most "
              f"{2 * t['1', n] / two_cpu:.2f} x faster than in process")
        print(f"  2 logs of {SMALL_ROWS / 300 / 60:g} min ({2 * small_size / 1e6:.0f} MB): in process {t['1', 's']:.2f} s "
              f"({r['1', 's']}); 2 forked {t['2', 's']:.2f} s ({r['2', 's']}), {t['1', 's'] / t['2', 's']:.2f} x; 2 from the "
              f"fork server {t['2fs', 's']:.2f} s ({r['2fs', 's']}), {t['1', 's'] / t['2fs', 's']:.2f} x")
        print(f"  a worker's start alone: forked {t['fork', 0]:.3f} s ({r['fork', 0]}); from the fork server, its "
              f"start included, {t['start', 0]:.2f} s ({r['start', 0]})")
        for label, how, least in (("forked from this process", "2", PROCESS_MIN_BYTES),
                                  ("from the fork server", "2fs", SERVER_PROCESS_MIN_BYTES)):
            even = break_even((t["1", "s"], t["1", n]), (t[how, "s"], t[how, n]), 2 * small_size, n * size)
            where = ("never, from the two sizes measured" if even is None else
                     f"from about {even / 1e6:.0f} MB of log ({even / size:.2f} one-hour logs)")
            print(f"  2 workers {label} pay off {where}; threshold in use {least / 1e6:.0f} MB")

        cache = Path(tmp, "cache")
        first = cli_wall("logs", "summarize", root, "--out", out, "--cache", cache)
        rerun, reruns = interleaved({"rerun": lambda: cli_wall("logs", "summarize", root, "--out", out, "--cache",
                                                               cache)}, args.repeats)["rerun"]
        print(f"with --cache, command line: first run {first:.2f} s; rerun with nothing changed {rerun:.2f} s "
              f"({_runs(reruns)}; {first / rerun:.0f} x faster; target <= {RERUN_TARGET_S:g} s: "
              f"{'met' if rerun <= RERUN_TARGET_S else 'NOT met'}; no cluster is started)")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()

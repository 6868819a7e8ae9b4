"""Benchmark of log archives as the engineer waits for them (plain script; prints figures, asserts nothing).

N SYNTHETIC one-hour logs at 300 Hz (1 080 000 rows x 11 channels each, about 80 MB of CSV; copies of one log
with a different number of trailing blank lines, so every file has its own digest but the same work):

1. from the command line (``python -m collector_model logs summarize``, wall time of the whole command:
   start-up, imports, the workers' start and the run): the default choice and ``--workers 2`` against
   ``--workers 1`` (in process, the baseline), medians of a few repeats; the default should never be slower;
2. through the API, each run in a fresh Python process with the package imported and the clock started before
   the run (so every start is in it, none left warm by an earlier repeat): in process, on 2 worker processes
   forked from the fork server (the local choice) and on a LocalCluster of 2 worker processes; the start of
   the fork server alone; from these, the size of log above which 2 workers pay off, against the threshold
   in use (:data:`collector_model.fieldlogs.cluster.PROCESS_MIN_BYTES`);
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
from collector_model.fieldlogs.cluster import PROCESS_MIN_BYTES  # noqa: E402
from collector_model.identify.calibration import default_calibration  # noqa: E402

ROWS = 1_080_000  # 1 h at 300 Hz
RERUN_TARGET_S = 1.0


def _write_archive(directory, n, cal):
    syn = fieldlogs.synthetic_log(2024, 80, sampling_rate_hz=300.0, calibration=cal, field="bench")
    data = fieldlogs.write_log_csv(syn.log.iloc[:ROWS].reset_index(drop=True))
    for k in range(n):
        path = Path(directory, f"M{k % 2 + 1}", f"2024-06-{k + 1:02d}", "log.csv")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data + b"\n" * k)
    return len(data), ROWS / 300.0 / 3600.0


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


def median_of(fn, repeats):
    runs = [fn() for _ in range(repeats)]
    return statistics.median(runs), runs


_API_RUN = """
import sys, time
from collector_model import fieldlogs
from collector_model.identify.calibration import default_calibration
if __name__ == "__main__":
    how, root = sys.argv[1], sys.argv[2]
    cal = default_calibration()
    t0 = time.perf_counter()
    if how == "start":  # the fork server's start and a first worker forked from it
        from collector_model.fieldlogs import isolation
        from concurrent.futures import ProcessPoolExecutor
        with ProcessPoolExecutor(1, mp_context=isolation.forkserver_context()) as pool:
            pool.submit(int).result()
        print(time.perf_counter() - t0)
        sys.exit()
    if how == "cluster":
        with fieldlogs.archive_client(workers=2) as client:
            result = fieldlogs.summarize_archive([root], client=client, calibration=cal)
    else:
        result = fieldlogs.run_archive(fieldlogs.plan_archive([root], calibration=cal), workers=int(how))
    assert (result.files["status"] == "ok").all(), result.files
    print(time.perf_counter() - t0)
"""


def api_run(root, how):
    """Wall time of an API run in a fresh process, every start in the clock [s]: ``how`` "1" (in process), "2"
    (2 forked worker processes), "cluster" (a LocalCluster of 2 worker processes) or "start" (the fork server)."""
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as fh:
        fh.write(_API_RUN)
    try:
        env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
        done = subprocess.run([sys.executable, fh.name, how, str(root)], env=env, capture_output=True, text=True)
    finally:
        os.unlink(fh.name)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    return float(done.stdout.split()[-1])


def _runs(runs):
    return ", ".join(f"{r:.2f}" for r in runs)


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
              f"worker processes from {PROCESS_MIN_BYTES / 1e6:.0f} MB of log to do")

        cli = lambda *opts: median_of(lambda: cli_wall("logs", "summarize", root, "--out", out, *opts),  # noqa: E731
                                      args.repeats)
        one, ones = cli("--workers", "1")
        two, twos = cli("--workers", "2")
        default, defaults = cli()
        print(f"command line, wall time: --workers 1 (in process, baseline) {one:.2f} s ({_runs(ones)}); "
              f"--workers 2 {two:.2f} s ({_runs(twos)}): {one / two:.2f} x faster; default choice {default:.2f} s "
              f"({_runs(defaults)}): {one / default:.2f} x faster (target: never slower, "
              f"{'met' if default <= one * 1.05 else 'NOT met'}, 5 % noise allowed)")

        t_in, runs_in = median_of(lambda: api_run(root, "1"), args.repeats)
        t_2p, runs_2p = median_of(lambda: api_run(root, "2"), args.repeats)
        t_lc, runs_lc = median_of(lambda: api_run(root, "cluster"), args.repeats)
        start, starts = median_of(lambda: api_run(root, "start"), args.repeats)
        print(f"API, fresh process, every start in the clock: in process {t_in:.2f} s ({_runs(runs_in)}); "
              f"2 forked worker processes {t_2p:.2f} s ({_runs(runs_2p)}), {t_in / t_2p:.2f} x faster "
              f"(target 1.6 x from 4 h of log); LocalCluster of 2 worker processes {t_lc:.2f} s ({_runs(runs_lc)}), "
              f"{t_in / t_lc:.2f} x; the fork server's start alone {start:.2f} s ({_runs(starts)})")
        per_byte_in, per_byte_2p = t_in / total, max(t_2p - start, 1e-9) / total
        if per_byte_2p < per_byte_in:
            even = start / (per_byte_in - per_byte_2p)
            print(f"  2 forked workers pay off from about {even / 1e6:.0f} MB of log ({even / size:.1f} one-hour "
                  f"logs) here; threshold in use {PROCESS_MIN_BYTES / 1e6:.0f} MB")
        else:
            print(f"  2 forked workers never paid off here (their run, start aside, no faster than in process); "
                  f"threshold in use {PROCESS_MIN_BYTES / 1e6:.0f} MB")

        cache = Path(tmp, "cache")
        first = cli_wall("logs", "summarize", root, "--out", out, "--cache", cache)
        rerun, reruns = median_of(lambda: cli_wall("logs", "summarize", root, "--out", out, "--cache", cache),
                                  args.repeats)
        print(f"with --cache, command line: first run {first:.2f} s; rerun with nothing changed {rerun:.2f} s "
              f"({_runs(reruns)}; {first / rerun:.0f} x faster; target <= {RERUN_TARGET_S:g} s: "
              f"{'met' if rerun <= RERUN_TARGET_S else 'NOT met'}; no cluster is started)")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()

"""Benchmark of log archives as the engineer waits for them (plain script; prints figures, asserts nothing).

N SYNTHETIC one-hour logs at 300 Hz (1 080 000 rows x 11 channels each, about 80 MB of CSV; copies of one log
with a different number of trailing blank lines, so every file has its own digest but the same work):

1. from the command line (``python -m collector_model logs summarize``, wall time of the whole command:
   start-up, imports, the cluster's start and the run): the default choice against ``--workers 1`` (in
   process, the baseline), medians of a few repeats; the default should never be slower;
2. through the API, clock started before the cluster: in process (no cluster) and on a LocalCluster of
   2 worker processes; the cluster's start alone; from these, the size of log above which the 2-process
   cluster pays off, against the threshold in use (:data:`collector_model.fieldlogs.cluster.PROCESS_MIN_BYTES`);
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


def api_run(root, cal, **client_options):
    """Wall time of the cluster's start and the run [s]; in this process without a cluster when no options."""
    t0 = time.perf_counter()
    if client_options:
        with fieldlogs.archive_client(**client_options) as client:
            result = fieldlogs.summarize_archive([root], client=client, calibration=cal)
    else:
        plan = fieldlogs.plan_archive([root], calibration=cal)
        result = fieldlogs.run_archive(plan)
    assert (result.files["status"] == "ok").all(), result.files
    return time.perf_counter() - t0


def cluster_start(workers):
    """Wall time to start a LocalCluster of worker processes and have every worker import the package [s]."""
    t0 = time.perf_counter()
    with fieldlogs.archive_client(workers=workers) as client:
        client.run(lambda: __import__("collector_model.fieldlogs.archive"))
        return time.perf_counter() - t0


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

        one, ones = median_of(lambda: cli_wall("logs", "summarize", root, "--out", out, "--workers", "1"), args.repeats)
        default, defaults = median_of(lambda: cli_wall("logs", "summarize", root, "--out", out), args.repeats)
        print(f"command line, wall time: --workers 1 (in process, baseline) {one:.2f} s "
              f"({', '.join(f'{r:.2f}' for r in ones)}); default choice {default:.2f} s "
              f"({', '.join(f'{r:.2f}' for r in defaults)}): {default / one:.2f} x the baseline "
              f"(target <= 1: {'met' if default <= one * 1.05 else 'NOT met'}, 5 % noise allowed)")

        t_in, _ = median_of(lambda: api_run(root, cal), args.repeats)
        t_2p, runs_2p = median_of(lambda: api_run(root, cal, workers=2, tasks=args.logs), args.repeats)
        start, _ = median_of(lambda: cluster_start(2), args.repeats)
        print(f"API, cluster start in the clock: in process {t_in:.2f} s; LocalCluster of 2 worker processes "
              f"{t_2p:.2f} s ({', '.join(f'{r:.2f}' for r in runs_2p)}), {t_in / t_2p:.2f} x in process "
              "(target 1.6 x from 4 h of log); the cluster's start alone "
              f"{start:.2f} s")
        per_byte_in, per_byte_2p = t_in / total, max(t_2p - start, 1e-9) / total
        if per_byte_2p < per_byte_in:
            even = start / (per_byte_in - per_byte_2p)
            print(f"  2 worker processes pay off from about {even / 1e6:.0f} MB of log ({even / size:.1f} one-hour "
                  f"logs) here; threshold in use {PROCESS_MIN_BYTES / 1e6:.0f} MB")
        else:
            print(f"  2 worker processes never paid off here (their run, start aside, no faster than in process); "
                  f"threshold in use {PROCESS_MIN_BYTES / 1e6:.0f} MB")

        cache = Path(tmp, "cache")
        first = cli_wall("logs", "summarize", root, "--out", out, "--cache", cache)
        rerun, reruns = median_of(lambda: cli_wall("logs", "summarize", root, "--out", out, "--cache", cache),
                                  args.repeats)
        print(f"with --cache, command line: first run {first:.2f} s; rerun with nothing changed {rerun:.2f} s "
              f"({', '.join(f'{r:.2f}' for r in reruns)}; {first / rerun:.0f} x faster; target <= {RERUN_TARGET_S:g} s: "
              f"{'met' if rerun <= RERUN_TARGET_S else 'NOT met'}; no cluster is started)")
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()

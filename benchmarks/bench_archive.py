"""Benchmark of log archives on dask (plain script; prints figures, asserts nothing).

N SYNTHETIC one-hour logs at 300 Hz (1 080 000 rows x 11 channels each, about 80 MB of CSV;
copies of one log with a different number of trailing blank lines, so every file has its own
digest but the same work) are summarised with ``collector_model.fieldlogs.summarize_archive``:

1. on a LocalCluster of 1 worker process and of 2 worker processes (one thread each; clusters
   started and warmed up before the clock starts), medians of a few repeats, and their ratio
   (the target is at least 1.7 on a 2-core machine);
2. the rerun from the cache (nothing changed: every log ``unchanged``) against the first run.

It then states the time per 1,000 h of log per worker (the workers' CPU time, which is what a
dedicated core costs, and the wall time as measured) and what clusters of a few sizes would take.

Run: ``PYTHONPATH=. python benchmarks/bench_archive.py [--logs N] [--repeats N]``
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from collector_model import fieldlogs  # noqa: E402
from collector_model.identify.calibration import default_calibration  # noqa: E402

ROWS = 1_080_000  # 1 h at 300 Hz
TARGET_RATIO = 1.7


def _write_archive(directory, n, cal):
    syn = fieldlogs.synthetic_log(2024, 80, sampling_rate_hz=300.0, calibration=cal, field="bench")
    data = fieldlogs.write_log_csv(syn.log.iloc[:ROWS].reset_index(drop=True))
    hours = ROWS / 300.0 / 3600.0
    for k in range(n):
        machine = f"M{k % 2 + 1}"
        path = Path(directory, machine, f"2024-06-{k + 1:02d}", "log.csv")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data + b"\n" * k)
    return len(data), hours


def _timed_runs(root, workers, repeats, cal):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        client.run(lambda: __import__("collector_model.fieldlogs.archive"))  # imports done before the clock
        runs, cpu = [], []
        for _ in range(repeats):
            cpu0 = sum(client.run(time.process_time).values())
            t0 = time.perf_counter()
            result = fieldlogs.summarize_archive([root], client=client, calibration=cal)
            runs.append(time.perf_counter() - t0)
            cpu.append(sum(client.run(time.process_time).values()) - cpu0)
        assert (result.files["status"] == "ok").all(), result.files
    return statistics.median(runs), runs, statistics.median(cpu), len(result.table)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=4, help="one-hour logs in the archive")
    ap.add_argument("--repeats", type=int, default=3, help="repeats per cluster size (median reported)")
    args = ap.parse_args(argv)
    cal = default_calibration()
    print(f"machine: {os.cpu_count()} CPU(s); load average {os.getloadavg()[0]:.1f} at start")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp, "archive")
        size, hours = _write_archive(root, args.logs, cal)
        total_h = hours * args.logs
        print(f"archive: {args.logs} logs of {hours:.2f} h ({size / 1e6:.0f} MB CSV each), {total_h:.1f} h in all")

        t1, runs1, cpu1, windows = _timed_runs(root, 1, args.repeats, cal)
        t2, runs2, cpu2, _ = _timed_runs(root, 2, args.repeats, cal)
        ratio = t1 / t2
        print(f"1 worker:  median {t1:.2f} s ({', '.join(f'{r:.2f}' for r in runs1)}), worker CPU {cpu1:.2f} s "
              f"-> {windows} windows")
        print(f"2 workers: median {t2:.2f} s ({', '.join(f'{r:.2f}' for r in runs2)}), worker CPU {cpu2:.2f} s")
        print(f"worker CPU per hour of log: {cpu1 / total_h:.2f} s (1 worker), {cpu2 / total_h:.2f} s (2 workers); "
              f"wall time above CPU time is time the workers waited for a core")
        print(f"speed-up 2 workers / 1 worker: {ratio:.2f} x (target >= {TARGET_RATIO}: "
              f"{'met' if ratio >= TARGET_RATIO else 'NOT met'}; {os.cpu_count()} cores, "
              f"load average {os.getloadavg()[0]:.1f} now)")
        if os.getloadavg()[0] > os.cpu_count() and Path("/proc/sys/kernel/sched_autogroup_enabled").exists() \
                and Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() == "1":
            print("  note: the machine is busier than its cores and Linux shares CPU between sessions (autogroup): "
                  "more worker processes of this session get no more CPU, so this ratio says little here")

        cache = Path(tmp, "cache")
        from collector_model.fieldlogs import archive_client

        with archive_client(workers=2, tasks=args.logs) as client:
            t0 = time.perf_counter()
            fieldlogs.summarize_archive([root], client=client, cache=cache, calibration=cal)
            first = time.perf_counter() - t0
        reruns = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            again = fieldlogs.summarize_archive([root], cache=cache, calibration=cal)
            reruns.append(time.perf_counter() - t0)
        assert (again.files["status"] == "unchanged").all(), again.files
        rerun = statistics.median(reruns)
        print(f"with --cache: first run {first:.2f} s (2 workers, cluster start included); rerun with nothing "
              f"changed {rerun:.3f} s median ({first / rerun:.0f} x faster, {1000 * rerun / args.logs:.1f} ms per log)")

    # Wall time on this machine includes waiting for a core when other work shares it; the workers' CPU
    # time per hour of log (the 2-worker figure, which includes their contention) is what a dedicated core costs.
    wall_1000h = t1 / total_h * 1000.0
    cpu_1000h = cpu2 / total_h * 1000.0
    print(f"time per 1,000 h of log per worker: {cpu_1000h / 60:.1f} min of CPU on a dedicated core "
          f"({cpu2 / total_h:.2f} s per hour of log); {wall_1000h / 60:.1f} min of wall time as measured here")
    for n in (2, 8, 32, 128):
        print(f"  {n:4d} workers on dedicated cores: 1,000 h in {cpu_1000h / n / 60:6.2f} min, "
              f"a 10,000 h campaign in {10 * cpu_1000h / n / 60:6.1f} min")


if __name__ == "__main__":
    main()

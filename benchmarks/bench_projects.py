"""Benchmark of saving projects (plain script; prints figures, asserts nothing).

On a field table of N rows uploaded as the dashboard does, against the upload itself (read, checked,
recalibrated) measured in the same run, in a temporary SQLite file: the first save (every table and
the upload stored), a save after a manual override (the tables are stored already: only the
document and the history are written) and opening the project again (every table read and checked
as an upload, recalibrated). Medians of a few repeats.

Run: ``PYTHONPATH=. python benchmarks/bench_projects.py [--rows N] [--repeats N]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from bad_inputs import million_row_field_csv  # noqa: E402

from collector_model.projects import Store, Upload, Workspace, session  # noqa: E402
from collector_model.workbench import state as workbench  # noqa: E402


def median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=300_000, help="rows of the uploaded field table")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPU(s); field table of {args.rows:,} rows")
    data = million_row_field_csv(args.rows)
    base = workbench.initial_workbench()
    t_upload, wb = median_time(lambda: workbench.apply_upload(base, "field", data, "big.csv"), args.repeats)
    ws = Workspace(wb, uploads={"field": Upload("field", "big.csv", data)})
    with tempfile.TemporaryDirectory() as folder:
        store = Store(f"sqlite:///{folder}/bench.sqlite")
        t_create, opened = median_time(lambda: session.create(store, "bench", ws), args.repeats)
        values = iter(0.70 + 0.001 * i for i in range(10 * args.repeats))

        def save_override():
            nonlocal opened
            changed = replace(ws, workbench=workbench.set_overrides(ws.workbench, {"hydraulic_efficiency": next(values)}))
            opened = session.save(store, opened, changed)

        t_save, _ = median_time(save_override, args.repeats)
        t_open, _ = median_time(lambda: session.open_project(store, opened.id), args.repeats)
        store.engine.dispose()
    for label, t in (("upload (baseline)", t_upload), ("first save", t_create), ("save after an override", t_save),
                     ("open again", t_open)):
        print(f"{label:24s} {t:8.3f} s   {t / t_upload:6.3f} x the upload")


if __name__ == "__main__":
    main()

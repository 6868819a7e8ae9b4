"""Benchmark of saving projects (plain script; prints figures, asserts nothing).

On a field table of N rows uploaded as the dashboard does, against the upload itself (read, checked,
recalibrated) measured in the same run, in a temporary SQLite file: the first save (every table and
the upload stored; each repeat a fresh upload of a fresh copy of the bytes, saved as a new project, so that
nothing of it was hashed or written before), a save after a manual override (the tables are stored already:
only the document and the history are written) and opening the project again (every table read and checked
as an upload, recalibrated). Medians of a few repeats; the load average is printed before and after.
The table does not repeat (each cell of the study's
rows moved by a random fraction of a per cent, written with every digit), so that no format is flattered by
compressing repeated rows. Target: the first save at most 0.2 x the upload.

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

import numpy as np  # noqa: E402
from timing import median_time  # noqa: E402  (benchmarks/timing.py)

from collector_model.inputs.datasets import DATASET_TYPES  # noqa: E402
from collector_model.inputs.spec import DATA_DIR  # noqa: E402
from collector_model.projects import Store, Upload, Workspace, session  # noqa: E402
from collector_model.workbench import state as workbench  # noqa: E402

SAVE_TARGET = 0.2


def non_repeating_field_csv(n_rows, seed=0):
    """A valid field CSV of ``n_rows`` distinct rows: the study's rows, every number moved by up to +/-0.5 % (6 digits)."""
    import pandas as pd

    study = pd.read_csv(DATA_DIR / DATASET_TYPES["field"].default_file)
    rows = study.iloc[np.arange(n_rows) % len(study)].reset_index(drop=True)
    rng = np.random.default_rng(seed)
    for column in rows.columns:
        if column in rows.select_dtypes("number").columns:
            rows[column] = rows[column] * (1.0 + rng.uniform(-0.005, 0.005, n_rows))
    return rows.to_csv(index=False, float_format="%.6g").encode("utf-8")  # as loggers and spreadsheets write



def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=300_000, help="rows of the uploaded field table")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPU(s); field table of {args.rows:,} rows")
    print("load average (1, 5, 15 min) before: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    data = non_repeating_field_csv(args.rows)
    base = workbench.initial_workbench()
    with tempfile.TemporaryDirectory() as folder:
        store = Store(f"sqlite:///{folder}/bench.sqlite")
        uploads, creates = [], []
        for r in range(args.repeats):  # upload and first save of the same fresh bytes, one after the other
            fresh = bytes(bytearray(data))
            t0 = time.perf_counter()
            wb = workbench.apply_upload(base, "field", fresh, "big.csv")
            uploads.append(time.perf_counter() - t0)
            ws = Workspace(wb, uploads={"field": Upload("field", "big.csv", fresh)})
            t0 = time.perf_counter()
            opened = session.create(store, f"bench {r}", ws)
            creates.append(time.perf_counter() - t0)
        t_upload, t_create = statistics.median(uploads), statistics.median(creates)
        values = iter(0.70 + 0.001 * i for i in range(10 * args.repeats))

        def save_override():
            nonlocal opened
            changed = replace(ws, workbench=workbench.set_overrides(ws.workbench, {"hydraulic_efficiency": next(values)}))
            opened = session.save(store, opened, changed)

        t_save, _ = median_time(save_override, args.repeats)
        t_open, _ = median_time(lambda: session.open_project(store, opened.id), args.repeats)
        store.engine.dispose()
    print(f"upload: {len(data) / 1e6:.1f} MB of CSV, {len(np.unique(data.splitlines()))-1:,} distinct rows")
    for label, t in (("upload (baseline)", t_upload), ("first save", t_create), ("save after an override", t_save),
                     ("open again", t_open)):
        target = f"  target <= {SAVE_TARGET} x: {'met' if t <= SAVE_TARGET * t_upload else 'NOT met'}" \
            if label == "first save" else ""
        print(f"{label:24s} {t:8.3f} s   {t / t_upload:6.3f} x the upload{target}")
    print("load average (1, 5, 15 min) after: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()

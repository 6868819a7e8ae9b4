"""Benchmark of the report of a large project (plain script; prints figures, asserts nothing).

A field table of N rows uploaded as the dashboard does (read, checked, recalibrated) is the baseline;
against it, in the same run: the report built (every section: validation on all rows, Monte Carlo
bands where the budget allows, 51 x 51 maps, optima, scenarios, warnings) and rendered to one HTML page,
with its size. Medians of a few repeats.

Run: ``PYTHONPATH=. python benchmarks/bench_report.py [--rows N] [--repeats N]``
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from bad_inputs import million_row_field_csv  # noqa: E402
from timing import median_time  # noqa: E402  (benchmarks/timing.py)

from collector_model.model.simulation import Scenario  # noqa: E402
from collector_model.report import build_report, render_html  # noqa: E402
from collector_model.workbench import state as workbench  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=300_000, help="rows of the uploaded field table")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPU(s); field table of {args.rows:,} rows")
    data = million_row_field_csv(args.rows)
    base = workbench.initial_workbench()
    render_html(build_report(base, monte_carlo_draws=0, resolution=11))  # imports and plotly's first figures
    t_upload, wb = median_time(lambda: workbench.apply_upload(base, "field", data, "big.csv"), args.repeats)
    scenarios = (Scenario(), Scenario(name="smaller pump", pump_flow_scale=0.8))
    t_build, report = median_time(lambda: build_report(wb, scenarios), args.repeats)
    t_render, text = median_time(lambda: render_html(report), args.repeats)
    size = len(text.encode("utf-8"))
    for label, t in (("upload (baseline)", t_upload), ("report built", t_build), ("report rendered", t_render),
                     ("built and rendered", t_build + t_render)):
        print(f"{label:20s} {t:8.3f} s   {t / t_upload:6.3f} x the upload")
    print(f"HTML: {size / 2**20:.2f} MiB, {len(report.figures)} figures, {len(report.sections)} sections")


if __name__ == "__main__":
    main()

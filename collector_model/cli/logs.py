"""Command line for raw field logs: ``python -m collector_model logs {summarize,synth} --help``.

:func:`add_logs_parser` adds the ``logs`` command to the main parser's sub-parsers; each handler
is stored as ``func`` and returns an exit code. :class:`~collector_model.errors.InputError`
propagates to the main command line, which prints it as one line (exit code 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from collector_model import fieldlogs
from collector_model.cli import options
from collector_model.errors import InputError
from collector_model.export import neutralise_formulas
from collector_model.inputs.datasets import DEFAULT_FUEL_DENSITY_KG_PER_L


def _pairs(items, option):
    """``["a=b", ...]`` -> ``{"a": "b"}``; a bad item raises InputError."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"{option} {item!r} is not CANONICAL=VALUE", column=option,
                             expected=f"for example {option} fuel_supply_l_per_min='Fuel in'")
        out[key.strip()] = value.strip()
    return out


def _settings(args):
    return fieldlogs.LogSettings(
        time_order="sort" if args.sort_time else "strict",
        on_gap="reject" if args.reject_gaps else "split",
        expected_sampling_rate_hz=args.expected_rate_hz,
        min_duration_s=args.min_duration_s,
        engine_speed_tolerance_rpm=args.engine_speed_tolerance_rpm,
        travel_speed_tolerance_m_per_s=args.travel_speed_tolerance_m_per_s,
    )


def _progress_printer():
    state = {"last": -1}

    def report(fraction, message):
        step = int(fraction * 10)
        if step != state["last"]:
            state["last"] = step
            print(f"{100 * fraction:5.1f} % {message}", file=sys.stderr)

    return report


def cmd_logs_summarize(args):
    """Summarise logs into field-condition rows (CSV, or JSON with --json)."""
    calibration = None
    if args.calibration:
        from collector_model.identify.calibration import Calibration

        calibration = Calibration.load(args.calibration)
    summary = fieldlogs.summarize_logs(
        args.logs, column_map=_pairs(args.map, "--map"), units=_pairs(args.unit, "--unit"), settings=_settings(args),
        fuel_density_kg_per_l=args.fuel_density_kg_per_l, calibration=calibration, field=args.field,
        progress=_progress_printer() if args.progress else None)
    table = summary.table
    if args.json:
        doc = {"conditions": json.loads(table.to_json(orient="records", double_precision=10)),
               "unavailable": summary.unavailable, "notes": list(summary.notes)}
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
    else:
        text = neutralise_formulas(table).to_csv(index=False, float_format="%.6g")
        for note in summary.notes:
            print(f"note: {note}", file=sys.stderr)
    if args.out:
        Path(args.out).write_text(text, encoding="utf-8")
        print(f"{len(table)} steady window(s) from {len(args.logs)} log(s) -> {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


def cmd_logs_synth(args):
    """Write the two SYNTHETIC example logs and their ground truth."""
    written = fieldlogs.write_example_logs(args.out, seed=args.seed)
    for path in written:
        print(path)
    return 0


def add_logs_parser(subparsers):
    """Add the ``logs`` command (sub-commands ``summarize`` and ``synth``) to an argparse sub-parser set.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        From ``parser.add_subparsers()`` of the main command line.

    Returns
    -------
    argparse.ArgumentParser
        The ``logs`` parser. Handlers are set as ``func`` and return an int exit code.
    """
    p = subparsers.add_parser(
        "logs", help="raw 300 Hz field logs: steady-window summaries, synthetic examples",
        description="Raw field logs (CSV: time_s and channels). 'summarize' finds the steady windows of each log and "
                    "writes one row per window in the field-test layout; 'synth' writes SYNTHETIC example logs.")
    sub = p.add_subparsers(dest="logs_command", required=True, metavar="{summarize,synth}")

    s = sub.add_parser(
        "summarize", help="steady-window condition summaries of one or more logs",
        description="Read logs, smooth speeds (moving average), despike fuel supply (Hampel), form net fuel, find "
                    "steady windows after the settling transient and average each. The CSV has the field-test "
                    "columns (usable as --field for calibrate/validate) then window metadata.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    s.add_argument("logs", nargs="+", metavar="LOG.csv", help="raw log CSV file(s)")
    s.add_argument("--fuel-density-kg-per-l", type=float, default=DEFAULT_FUEL_DENSITY_KG_PER_L, metavar="D",
                   help="fuel density for L/min -> kg/h [kg/L]")
    s.add_argument("--out", metavar="summary.csv", help="write here instead of standard output")
    s.add_argument("--json", action="store_true", help="JSON with conditions, unavailable results and notes")
    s.add_argument("--map", action="append", metavar="CANONICAL=HEADER",
                   help="use this header for a channel (repeatable), e.g. fuel_supply_l_per_min='Fuel in'")
    s.add_argument("--unit", action="append", metavar="CANONICAL=UNIT",
                   help="unit a channel was logged in (repeatable), e.g. travel_speed_m_per_s=km/h")
    s.add_argument("--field", metavar="NAME", help="field label of every row (default: field column, else file name)")
    s.add_argument("--calibration", metavar="C.json", help="calibration whose Willans line gives engine power "
                                                           "(default: the embedded calibration)")
    s.add_argument("--min-duration-s", type=float, default=20.0, metavar="S", help="shortest steady window [s]")
    s.add_argument("--engine-speed-tolerance-rpm", type=float, default=30.0, metavar="R",
                   help="steady: engine speed within +/- R [rpm]")
    s.add_argument("--travel-speed-tolerance-m-per-s", type=float, default=0.03, metavar="V",
                   help="steady: travel speed within +/- V [m/s]")
    s.add_argument("--expected-rate-hz", type=float, metavar="HZ",
                   help="reject logs whose detected sampling rate differs (default: accept any rate)")
    s.add_argument("--sort-time", action="store_true", help="sort rows by time instead of rejecting time going back")
    s.add_argument("--reject-gaps", action="store_true", help="reject logs with gaps instead of splitting windows")
    s.add_argument("--progress", action="store_true", help="report reading progress on standard error")
    s.set_defaults(func=cmd_logs_summarize)

    y = sub.add_parser(
        "synth", help="write two SYNTHETIC example logs and their ground truth",
        description="Write example_log_synthetic_1.csv (300 Hz), example_log_synthetic_2.csv (100 Hz) and "
                    "example_log_truth_synthetic.csv, built from the calibrated model with sensor noise, governor "
                    "droop and settling, fuel cavitation spikes and 8 Hz GPS. They are not measurements.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    y.add_argument("--out", required=True, metavar="DIR", help="directory to write to (created when missing)")
    y.add_argument("--seed", type=options.seed, default=0, metavar="N", help="random seed (files use N and N+1)")
    y.set_defaults(func=cmd_logs_synth)
    return p

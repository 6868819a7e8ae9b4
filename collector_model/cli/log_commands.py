"""Command line for raw field logs: ``python -m collector_model logs {summarize,synth} --help``.

:func:`add_logs` adds the ``logs`` command's sub-commands to its parser; each handler
is stored as ``func`` and returns an exit code. A bad log given to ``summarize`` is refused
(one ``error:`` line, exit code 2) while the others are summarised; a bad request raises
:class:`~collector_model.errors.InputError`, which the main command line prints as one line
(exit code 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from collector_model.cli import options
from collector_model.cli.terminal import unfiltered
from collector_model.defaults import FUEL_DENSITY_KG_PER_L as DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.errors import InputError
from collector_model.files import write_file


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
    from collector_model.fieldlogs import LogSettings

    return LogSettings(
        time_order="sort" if args.sort_time else "strict",
        on_gap="reject" if args.reject_gaps else "split",
        expected_sampling_rate_hz=args.expected_rate_hz,
        min_duration_s=args.min_duration_s,
        engine_speed_tolerance_rpm=args.engine_speed_tolerance_rpm,
        travel_speed_tolerance_m_per_s=args.travel_speed_tolerance_m_per_s,
    )


def _progress_bar(enabled):
    """A tqdm bar over files on standard error (files done, refused, rate, time left); None when off."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    # No monitor thread: a command with a thread besides its main one may not fork its archive workers from itself
    # (they would come from the fork server instead, 1-2 s later); the bar is refreshed after each log anyway.
    tqdm.monitor_interval = 0
    bars = []

    def report(record, done, total, refused):
        if not bars:
            bars.append(tqdm(total=total, initial=done, unit="log", file=unfiltered(sys.stderr), dynamic_ncols=True,
                             smoothing=0.1))
        elif record is not None:
            bars[0].update(1)
        bars[0].set_postfix(refused=refused, refresh=record is None)

    return report, lambda: bars and bars[0].close()


def _write_table(table, path):
    """The combined summary as Parquet (``.parquet``/``.pq``) or CSV (any other ending), written whole or not at all."""
    from collector_model.export import neutralise_formulas  # pandas: a table is written by then

    if Path(path).suffix.lower() in (".parquet", ".pq"):
        out = table.copy()
        out.attrs = {}
        write_file(path, out.to_parquet(index=False))
    else:
        write_file(path, neutralise_formulas(table).to_csv(index=False, float_format="%.6g"))


def _records(frame):
    return json.loads(frame.to_json(orient="records", double_precision=10))


def cmd_logs_summarize(args):
    """Summarise logs, directories and globs on dask into one window table and a per-file status table."""
    from collector_model import fieldlogs
    from collector_model.export import neutralise_formulas  # pandas: when logs are summarised, not for --help

    calibration = None
    if args.calibration:
        from collector_model.identify.calibration import Calibration

        calibration = Calibration.load(args.calibration)
    if args.json and args.out and Path(args.out).suffix.lower() in (".parquet", ".pq"):
        raise InputError("--json writes a JSON document, not Parquet", column="--out",
                         expected="--out summary.json with --json, or summary.parquet without it")
    plan = fieldlogs.plan_archive(
        args.logs, cache=args.cache, group_by_path=args.group_by_path, column_map=_pairs(args.map, "--map"),
        units=_pairs(args.unit, "--unit"), settings=_settings(args), fuel_density_kg_per_l=args.fuel_density_kg_per_l,
        calibration=calibration, field=args.field, verify=args.verify,
        workers=False if args.scheduler or args.threads else args.workers)
    progress, close = _progress_bar(args.progress or sys.stderr.isatty())
    try:
        where = {"workers": args.workers, "scheduler": args.scheduler, "threads": args.threads,
                 "tasks": len(plan.todo), "size_bytes": plan.todo_bytes}
        if plan.todo and fieldlogs.needs_cluster(**where):
            with fieldlogs.archive_client(memory_limit=args.memory_limit, **where) as client:
                result = fieldlogs.run_archive(plan, client, progress)
        else:  # worker processes forked here, or this process alone (all from the cache, or too little to do)
            workers = fieldlogs.local_processes(args.workers, len(plan.todo), plan.todo_bytes) if plan.todo else 1
            result = fieldlogs.run_archive(plan, None, progress, memory_limit=args.memory_limit, workers=workers)
    except KeyboardInterrupt:
        close()
        print("interrupted: the logs finished so far are in the cache" if args.cache else "interrupted", file=sys.stderr)
        return 130
    finally:
        close()
    table, files = result.table, result.files
    for _, row in files[files["status"] == "refused"].iterrows():
        print(f"error: {row['path']}: {row['reason']}", file=sys.stderr)
    for _, row in files[files["status"] == "recomputed"].iterrows():
        print(f"note: {row['path']}: {row['reason']}", file=sys.stderr)
    if args.status:
        write_file(args.status, neutralise_formulas(files).to_csv(index=False, float_format="%.6g"))
    if args.json:
        doc = {"conditions": _records(table), "files": _records(files), "groups": _records(result.groups()),
               "unavailable": result.unavailable, "notes": list(result.notes)}
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
        if args.out:
            write_file(args.out, text)
        else:
            sys.stdout.write(text)
    else:
        notes = list(result.notes)
        for note in notes if len(files) <= 10 else []:
            print(f"note: {note}", file=sys.stderr)
        if len(files) > 10 and notes:
            print(f"note: {len(notes)} note(s) on the logs; --json lists them", file=sys.stderr)
        if args.out:
            _write_table(table, args.out)
        else:
            sys.stdout.write(neutralise_formulas(table).to_csv(index=False, float_format="%.6g"))
    if args.out:
        counts = files["status"].value_counts()
        recomputed = f", {counts['recomputed']} recomputed" if counts.get("recomputed") else ""
        print(f"{len(table)} steady window(s) from {len(files)} log(s) ({counts.get('ok', 0)} ok, "
              f"{counts.get('unchanged', 0)} unchanged{recomputed}, {counts.get('refused', 0)} refused) -> {args.out}",
              file=sys.stderr)
    return 2 if result.refused else 0


def cmd_logs_synth(args):
    """Write the two SYNTHETIC example logs and their ground truth."""
    from collector_model import fieldlogs

    written = fieldlogs.write_example_logs(args.out, seed=args.seed)
    for path in written:
        print(path)
    return 0


def add_logs(p):
    """Add the sub-commands ``summarize`` and ``synth`` of ``logs`` to its parser (the main command line's).

    Handlers are set as ``func`` and return an int exit code.
    """
    p.description = ("Raw field logs (CSV, Parquet, Feather or MDF4: time and channels). 'summarize' finds the "
                     "steady windows of each log and writes one row per window in the field-test layout; 'synth' "
                     "writes SYNTHETIC example logs.")
    sub = p.add_subparsers(dest="logs_command", required=True, metavar="{summarize,synth}")

    s = sub.add_parser(
        "summarize", help="steady-window condition summaries of logs, directories and archives (on dask)",
        description="Read logs (CSV, Parquet, Feather, MDF4), smooth speeds (moving average), despike fuel supply "
                    "(Hampel), form net fuel, find steady windows after the settling transient and average each. "
                    "Directories are searched recursively and patterns may use ** ; every log is one task on a dask "
                    "cluster (local by default) and a bad log is refused without stopping the others. The summary "
                    "has the field-test columns (usable as --field for calibrate/validate), then the group columns, "
                    "source (the log's path) and window metadata. Exit status 2 when any log was refused.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    s.add_argument("logs", nargs="+", metavar="LOG|DIR|GLOB",
                   help="log files, directories (recursive) or glob patterns such as 'season/**/*.mf4'")
    s.add_argument("--status", metavar="status.csv", help="write the per-file status table (ok, refused, unchanged)")
    s.add_argument("--cache", metavar="DIR", help="keep every log's result here; a rerun summarises only new or changed "
                                                 "logs and an interrupted run loses only the logs in flight (an entry "
                                                 "that does not match its digests is recomputed, and the status says so)")
    s.add_argument("--verify", type=options.verify_mode, default="stat",
                   help="how a log in the cache is known to be unchanged: 'stat' trusts the size and modification "
                        "time recorded with its SHA-256 digest; 'content' reads every log again and compares the "
                        "digest, so a log edited in place with its size and time kept is recomputed")
    s.add_argument("--group-by-path", metavar="TEMPLATE",
                   help="take group names from the path, e.g. '{machine}/{date}/*.csv' ({field} sets the field label)")
    s.add_argument("--workers", type=options.positive_int, metavar="N", help="workers of the local dask cluster (default: the "
                                                           "machine's cores, at most one per log)")
    s.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="use a running dask cluster (`dask scheduler`) "
                                                                 "instead; its workers must see the logs at these paths "
                                                                 "and have this package installed (it must answer "
                                                                 "within 10 s)")
    s.add_argument("--threads", action="store_true", help="run the local workers as threads of this process "
                                                          "(no start-up time; for a few logs)")
    s.add_argument("--memory-limit", default="auto", metavar="SIZE", type=options.memory_limit,
                   help="memory limit of each local worker, e.g. 4GB; a log needing more is refused")
    s.add_argument("--fuel-density-kg-per-l", type=float, default=DEFAULT_FUEL_DENSITY_KG_PER_L, metavar="D",
                   help="fuel density for L/min -> kg/h [kg/L]")
    s.add_argument("--out", metavar="summary.csv", help="write here instead of standard output: CSV, or Parquet when "
                                                        "the name ends in .parquet")
    s.add_argument("--json", action="store_true", help="one JSON document: conditions, files (status), groups, "
                                                       "unavailable results and notes")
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
    s.add_argument("--progress", action="store_true", help="progress bar over the logs on standard error, also when "
                                                           "it is not a terminal")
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

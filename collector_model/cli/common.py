"""What the commands share: the datasets, calibration and scenario their options name, and how they print.

Every command module imports these from here (never from :mod:`collector_model.cli.main`, which imports the
command modules to build their parsers). The tables' readers, the identification and the model (pandas, scipy) are
imported by the functions that use them, so that building a command's parser (its ``--help``) imports none of them.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from collector_model.cli import options
from collector_model.cli.project_commands import add_project_option, project_calibration, project_workspace
from collector_model.defaults import FUEL_DENSITY_KG_PER_L
from collector_model.errors import InputError
from collector_model.files import write_file
from collector_model.metrics import undefined_to_null


def _once(args, what, key, compute):
    """``compute()`` once per command run and ``key`` (compared by identity): the commands ask for the datasets and
    their calibration from several places, and reading the files again would repeat their I/O and warnings."""
    memo = vars(args).setdefault(f"_{what}_once", [])
    for known, value in memo:
        if known is key:
            return value
    value = compute()
    memo.append((key, value))  # holds ``key``, so its identity is not reused
    return value


def datasets_from_args(args, cal=None):
    """The default datasets (or ``--project``'s) with the machine and any tables given on the command line put in their place.

    Without ``--machine`` the machine is that of the calibration ``cal`` when it carries one. Tables
    are read against the machine (sprocket, sensor ranges). Without a calibration, the study's tables
    still in use with another machine and ratings the full-load curve contradicts are reported on
    standard error. Each file is read once per command run: the machine file once, the tables once per machine
    they are read against (a calibration of the same machine takes the tables already read).
    """
    return _once(args, "datasets", cal, lambda: _read_datasets(args, cal))


def calibrated(args, ds):
    """The calibration report of the datasets ``ds``, identified once per command run."""
    from collector_model.identify.calibration import calibrate

    return _once(args, "report", ds, lambda: calibrate(ds))


def _base_datasets(args):
    """``--project``'s datasets or the defaults, with ``--machine``'s specification in place (read once)."""
    from collector_model.inputs import datasets
    from collector_model.inputs.spec import MachineSpec

    opened = project_workspace(args)
    ds = opened[1].workbench.datasets if opened else datasets.default_datasets()
    if getattr(args, "machine", None):
        ds = ds.with_table("machine", MachineSpec.from_toml(args.machine), str(args.machine))
    return ds


def _read_datasets(args, cal):
    from collector_model.identify.machine import full_load_flags, machine_mismatch

    settings = unit_settings(args)  # a bad --unit is refused before any file is read
    ds = _once(args, "base", None, lambda: _base_datasets(args))
    if getattr(args, "machine", None):
        mismatch = machine_mismatch(cal, ds.machine)
        if mismatch:
            print(f"warning: {mismatch}", file=sys.stderr)
    elif cal is not None and cal.machine is not None and cal.machine != ds.machine:
        ds = ds.with_table("machine", cal.machine, f"machine of {Path(args.calibration).name}")
    memo = vars(args).setdefault("_tables_once", [])  # (machine, datasets with the tables read against it)
    read = next((tables for machine, tables in memo if machine == ds.machine), None)
    if read is None:
        read = _read_tables(args, ds, settings)
        memo.append((ds.machine, read))
    if cal is not None:  # only the field table is read against a calibration: its provenance tells the rest
        return read
    for flag in full_load_flags(read.machine, read.full_load):
        print(f"warning: {flag}", file=sys.stderr)
    borrowed = read.borrowed_tables()
    if borrowed:
        print(f"warning: the machine specification is not the study's, but the study's {', '.join(borrowed)} "
              "are in use (give this machine's with --field, --hydraulic, --no-load, --engine-full-load, "
              "--hst-reference)", file=sys.stderr)
    return read


def _read_tables(args, ds, settings):
    """``ds`` with the tables given on the command line read against its machine and the ``--unit`` ``settings``
    (:func:`unit_settings`) applied to them."""
    from collector_model.inputs import datasets

    settled = set()
    for key in datasets.DATASET_TYPES:
        path = getattr(args, key, None)
        if path:
            mine = [(table, column, unit) for table, column, unit in settings if table in (None, key)]
            frame = datasets.LOADERS[key](path, unit_overrides={column: unit for _table, column, unit in mine},
                                          ask_units=UNIT_OPTION, **datasets.loader_options(key, ds.machine))
            settled |= {s for s in mine if frame.attrs["reading"].get(s[1], {}).get("settled")}
            ds = ds.with_table(key, frame, str(path))
    unused = [s for s in settings if s not in settled]
    if unused:
        table, column, unit = unused[0]
        raise InputError(f"--unit {table + '.' if table else ''}{column}={unit}: no table given on the command line "
                         f"has the column {column}", expected="a canonical column (fuel_rate_kg_per_h, pump_pressure_bar "
                         "...) of a table given with --field, --hydraulic or --no-load")
    return ds


#: How a command settles the unit of a column whose header leaves it open (``load_dataset``'s ``ask_units``).
UNIT_OPTION = "--unit {column}=UNIT"


def unit_settings(args):
    """``--unit`` settings as ``[(table key or None, column, unit)]``; a table that is not one is refused."""
    from collector_model.inputs import datasets

    settings = list(getattr(args, "unit", None) or [])
    for table, column, unit in settings:
        if table is not None and table not in datasets.DATASET_TYPES:
            raise InputError(f"--unit {table}.{column}={unit}: '{table}' is not a table",
                             expected=f"one of {', '.join(datasets.DATASET_TYPES)} before the column, or none")
    return settings


def calibration_file(args):
    """The calibration of ``--calibration``, read once per command run, or None without one."""
    from collector_model.identify.calibration import Calibration

    if not getattr(args, "calibration", None):
        return None
    return _once(args, "calibration_file", None, lambda: Calibration.load(args.calibration))


def calibration_from_args(args, ds=None):
    """The calibration file given, ``--project``'s, or the calibration of the datasets (``ds``, or the arguments')."""
    if calibration_file(args) is not None:
        return calibration_file(args)
    if project_calibration(args) is not None:
        return project_calibration(args)
    return calibrated(args, ds if ds is not None else datasets_from_args(args)).calibration


def calibration_and_datasets(args):
    """``(calibration, datasets)``: the file's (datasets read against its machine), ``--project``'s, or the datasets'."""
    cal = calibration_file(args)
    if cal is not None:
        return cal, datasets_from_args(args, cal)
    ds = datasets_from_args(args)
    stored = project_calibration(args)
    return (stored if stored is not None else calibrated(args, ds).calibration), ds


def scenario_from_args(args):
    """The scenario file (or the baseline) with any command-line overrides applied."""
    from collector_model.inputs.scenarios import load_scenario
    from collector_model.model.simulation import Scenario

    base = load_scenario(args.scenario) if getattr(args, "scenario", None) else Scenario()
    changes = {"driving_only": True} if getattr(args, "driving_only", False) else {}
    for name in ("pump_flow_scale", "pump_pressure_bar", "sprocket_torque_nm"):
        if getattr(args, name, None) is not None:
            changes[name] = getattr(args, name)
    return replace(base, **changes)


def droop_from_args(args):
    """Governor droop of the hydraulic tests, with their engine power as calibration uses it (from fuel if absent):
    the tables read against a calibration file's machine (:func:`calibration_and_datasets`), as the calibration's."""
    from collector_model.model import governor

    return governor.fit_droop_to_tests(calibrated(args, calibration_and_datasets(args)[1]).hydraulic_tests)


def search_from_args(args, cal):
    """``((start, stop), step)`` of the engine speeds searched [rpm]: ``--engine-speed`` or the machine's range."""
    from collector_model.studies import analysis, ranges  # the studies: imported by the commands that search

    if args.engine_speed is None:
        return ranges.search_range(cal)[0], 1.0
    speeds = analysis.parse_range(args.engine_speed, "--engine-speed")
    return (float(speeds[0]), float(speeds[-1])), float(speeds[1] - speeds[0]) if speeds.size > 1 else 1.0


def emit(frame_or_text, out):
    from collector_model.export import neutralise_formulas  # pandas: a table is emitted by then

    text = frame_or_text if isinstance(frame_or_text, str) else neutralise_formulas(frame_or_text).to_csv(index=False)
    if out:
        write_file(out, text)
    else:
        sys.stdout.write(text)


def json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(type(value).__name__)


def print_json(doc):
    print(json.dumps(undefined_to_null(doc), indent=2, default=json_default, allow_nan=False))


def fmt(value, spec=".3f"):
    return "n/a" if not np.isfinite(value) else format(value, spec)


def print_unit_warnings(args, ds):
    """Unit cross-checks of the datasets, printed to stderr; with ``--strict`` a tripped check is an error."""
    from collector_model.identify.unit_checks import unit_warnings

    found = unit_warnings(ds)
    for w in found:
        print(f"warning: {w['message']}", file=sys.stderr)
    if found and getattr(args, "strict", False):
        print(f"error: {len(found)} unit warning(s) and --strict", file=sys.stderr)
    return found


def add_dataset_options(p):
    g = p.add_argument_group("datasets (default: the embedded study dataset)")
    g.add_argument("--field", metavar="F.csv", help="field condition summaries")
    g.add_argument("--hydraulic", metavar="H.csv", help="hydraulic-only stationary tests")
    g.add_argument("--no-load", dest="no_load", metavar="N.csv", help="no-load fuel samples")
    g.add_argument("--engine-full-load", dest="full_load", metavar="E.csv", help="engine full-load curve with BSFC")
    g.add_argument("--hst-reference", dest="hst_reference", metavar="R.csv", help="HST reference efficiency curve")
    g.add_argument("--machine", metavar="M.toml",
                   help="machine specification (layout of data/machine_spec.toml: pump, pulley, HST, sprocket, engine)")
    g.add_argument("--unit", action="append", type=options.unit_setting, metavar="[TABLE.]COLUMN=UNIT",
                   help="read COLUMN of the tables given (of TABLE only: field, hydraulic, no_load) in UNIT, whatever "
                        "its header says, e.g. fuel_rate_kg_per_h=L/h for a 'Fuel consumption' header or "
                        f"pump_pressure_bar=MPa for MPa under a bar header (a fuel volume at "
                        f"{FUEL_DENSITY_KG_PER_L:g} kg/L); repeatable. A fuel or flow header without "
                        "a unit is refused until this settles it")
    add_project_option(g)


def add_scenario_options(p):
    p.add_argument("--calibration", metavar="C.json", help="calibration file (default: calibrate the datasets)")
    p.add_argument("--scenario", metavar="S.toml", help="scenario file changing the baseline (see README)")
    p.add_argument("--driving-only", action="store_true", help="hydraulic working system off")
    p.add_argument("--pump-flow-scale", type=float, metavar="S", help="scale the pump flow [-]")
    p.add_argument("--pump-pressure-bar", type=float, metavar="P", help="representative pump pressure [bar]")
    p.add_argument("--sprocket-torque-nm", type=float, metavar="T", help="representative sprocket torque [N m]")


def add_search_option(p):
    p.add_argument("--engine-speed", metavar="START:STOP:STEP",
                   help="engine speeds searched [rpm] (default: the machine's maximum-torque speed to its rated speed, "
                        "[engine] max_torque_speed_rpm and rated_speed_rpm of the specification (maximum-torque speed "
                        "of the full-load curve where the specification has none), step 1)")


def add_strict_option(p):
    p.add_argument("--strict", action="store_true",
                   help="a unit warning (a cross-check a wrong unit trips, e.g. pressure in MPa read as bar) is an "
                        "error: exit status 2")


def add_monte_carlo_options(p, text="Monte Carlo bands over N draws (sensor accuracy and fit uncertainty)"):
    p.add_argument("--monte-carlo", type=int, metavar="N", help=text)
    p.add_argument("--seed", type=options.seed, default=0, help="random seed of the Monte Carlo draws (default 0)")

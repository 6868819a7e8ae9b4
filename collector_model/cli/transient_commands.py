"""Command line of the dynamic model: ``python -m collector_model transient --help`` and ``... size-engine --help``.

The commands call the same actions as the Transients page (:mod:`collector_model.workbench.transient_workbench`),
so their tables match the page's for the same inputs (imported by the commands, not by building the parser, as
are the tables' readers, the identification and the studies: the options' defaults come from the light
:mod:`collector_model.defaults` and :mod:`collector_model.data_dir`). InputError propagates to the main command line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from collector_model import defaults as D
from collector_model.cli import common
from collector_model.data_dir import EXAMPLE_PROFILE


def _setup(args):
    from collector_model.workbench.transient_workbench import dynamics_for

    cal, _tables = common.calibration_and_datasets(args)  # a calibration file's tables read against its machine
    dyn = dynamics_for(cal, args.inertia_kg_m2, args.governor_lag_s, args.min_stable_speed_rpm)
    return cal, common.droop_from_args(args), common.scenario_from_args(args), dyn


def _png(fig, path):
    from collector_model.export import figure_png_bytes

    Path(path).write_bytes(figure_png_bytes(fig))


def cmd_transient(args):
    from collector_model.studies.analysis import parse_range
    from collector_model.workbench.transient_workbench import (
        DEFAULT_EVENTS,
        events_from_table,
        parse_event,
        transient_run,
        transient_stall_map,
    )

    cal, droop, scenario, dyn = _setup(args)
    events = tuple(parse_event(e) for e in args.event) if args.event else events_from_table(DEFAULT_EVENTS)
    result, response, table = transient_run(cal, droop, args.lever_rpm, args.travel_speed, events, args.duration_s,
                                            args.step_s, scenario, dyn)
    doc = {"method": result.method, "assumptions": list(result.assumptions),
           "response": table.drop(columns="assumptions").iloc[0].to_dict()}
    smap = None
    if args.stall_map:
        levers = parse_range(args.lever_range, "--lever-range")
        speeds = parse_range(args.travel_range, "--travel-range")
        smap = transient_stall_map(cal, droop, levers, speeds, scenario, dyn, args.max_jam_s, args.map_step_s)
        doc["stall_map"] = smap.to_frame().replace({np.inf: None}).to_dict("records")
        doc["fuel_optimal_margin_s"] = [None if not np.isfinite(v) else float(v) for v in smap.optimal_margin_s()]
    if args.out:
        common.emit(result.run(), args.out)
    if args.png:
        from collector_model.plots.transient_figures import stall_map_figure, transient_figure

        _png(transient_figure(result), args.png)
        if smap is not None:
            _png(stall_map_figure(smap), Path(args.png).with_name(Path(args.png).stem + "_stall_map.png"))
    if args.json:
        common.print_json(doc)
        return 0
    r = doc["response"]
    print(f"{result.method}; lever {args.lever_rpm:g} rpm, {args.travel_speed:g} m/s")
    print(f"sag {r['sag_rpm']:.1f} rpm, recovery {common.fmt(r['recovery_time_s'], '.2f')} s, full rack "
          f"{r['time_at_full_rack_s']:.2f} s, extra fuel {r['extra_fuel_g']:.2f} g, "
          f"{'STALLED at ' + format(r['stall_time_s'], '.2f') + ' s' if r['stalled'] else 'no stall'}")
    for a in result.assumptions:
        print(f"assumed: {a}")
    if smap is not None:
        common.emit(smap.to_frame(), None)
    return 0


def cmd_size_engine(args):
    from collector_model.inputs.work_profile import read_work_profile
    from collector_model.studies.engine_sizing import SizingLimits
    from collector_model.workbench.transient_workbench import engine_sizing, parse_engine_files

    cal, droop, scenario, dyn = _setup(args)
    profile = read_work_profile(args.profile)
    limits = SizingLimits(args.min_torque_reserve, args.min_stall_margin_s, args.max_sag_rpm)
    files = [parse_engine_files(e) for e in args.engine or []]
    result = engine_sizing(cal, droop, profile, [float(v) for v in args.displacement_cc or []], files,
                           not args.no_calibrated, scenario, limits, args.step_s, args.max_jam_s, args.jam_s)
    if args.out:
        common.emit(result.table, args.out)
    if args.png:
        from collector_model.plots.transient_figures import sizing_figure

        _png(sizing_figure(result), args.png)
    if args.json:
        common.print_json({"smallest": result.smallest, "assumptions": list(result.assumptions),
                         "table": result.table.replace({np.inf: None}).to_dict("records")})
        return 0
    print(result.table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print(f"smallest engine meeting the limits: {result.smallest or 'none'}")
    for a in result.assumptions:
        print(f"assumed: {a}")
    return 0


def _add_dynamics_options(p):
    p.add_argument("--inertia-kg-m2", type=float, metavar="J", help="rotating inertia at the crankshaft [kg m2] "
                   "(default: the machine specification's, else an assumption proportional to displacement)")
    p.add_argument("--governor-lag-s", type=float, metavar="TAU", help="governor time constant [s] (default: the "
                   "specification's, else an assumption)")
    p.add_argument("--min-stable-speed-rpm", type=float, metavar="N", help="stall below this engine speed [rpm] "
                   "(default: the specification's, else the idle speed)")


def add_transient(p):
    """Add the options and handler of ``transient`` to its parser (the main command line's)."""
    p.description = ("Integrate the dynamic model (crankshaft inertia, droop governor with a lag, pump and HST loads) "
                     "at a lever setting and travel speed under events.")
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    _add_dynamics_options(p)
    p.add_argument("--lever-rpm", type=float, required=True, metavar="N", help="governor lever setting [rpm]")
    p.add_argument("--travel-speed", type=float, required=True, metavar="V", help="travel speed at rest [m/s]")
    p.add_argument("--event", action="append", metavar="KIND:START[:DURATION[:VALUE[:RAMP]]]",
                   help="jam, soil_torque (N m added), lever (rpm), displacement (-), travel_speed (m/s); repeatable "
                        "(default: a 1 s jam at 1 s)")
    p.add_argument("--duration-s", type=float, default=5.0, metavar="S", help="run length [s] (default 5)")
    p.add_argument("--step-s", type=float, default=1e-3, metavar="H", help="integration step [s] (default 0.001)")
    p.add_argument("--stall-map", action="store_true", help="also the longest jam survived over a lever x travel grid")
    p.add_argument("--lever-range", default="1200:2600:100", metavar="START:STOP:STEP", help="[rpm]")
    p.add_argument("--travel-range", default="0.1:0.5:0.05", metavar="START:STOP:STEP", help="[m/s]")
    p.add_argument("--max-jam-s", type=float, default=5.0, metavar="S", help="longest jam tried [s] (default 5)")
    p.add_argument("--map-step-s", type=float, default=5e-3, metavar="H", help="step of the map's runs [s]")
    p.add_argument("--out", metavar="RUN.csv", help="write the run over time")
    p.add_argument("--png", metavar="RUN.png", help="write the time plots (and the stall map next to them)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_transient)


def add_size_engine(p):
    """Add the options and handler of ``size-engine`` to its parser (the main command line's)."""
    p.description = ("Evaluate the calibrated engine, engines scaled from it by displacement (normalised Willans line) "
                     "and engines from files over a work profile and a stone jam; name the smallest meeting the "
                     "limits.")
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    _add_dynamics_options(p)
    p.add_argument("--displacement-cc", action="append", metavar="CC", help="an engine scaled to CC cm3 (repeatable)")
    p.add_argument("--engine", action="append", metavar="FULL.csv:NOLOAD.csv[:CC]",
                   help="an engine from its full-load curve and no-load fuel files (repeatable)")
    p.add_argument("--no-calibrated", action="store_true", help="leave the calibrated engine out")
    p.add_argument("--profile", default=str(EXAMPLE_PROFILE), metavar="PROFILE.csv", help="work profile")
    p.add_argument("--min-torque-reserve", type=float, default=D.SIZING_MIN_TORQUE_RESERVE, metavar="R")
    p.add_argument("--min-stall-margin-s", type=float, default=D.SIZING_MIN_STALL_MARGIN_S, metavar="S")
    p.add_argument("--max-sag-rpm", type=float, default=D.SIZING_MAX_SAG_RPM, metavar="N")
    p.add_argument("--jam-s", type=float, default=0.5, metavar="S", help="jam of the sag [s] (default 0.5)")
    p.add_argument("--max-jam-s", type=float, default=5.0, metavar="S", help="longest jam tried [s] (default 5)")
    p.add_argument("--step-s", type=float, default=5e-3, metavar="H", help="integration step [s] (default 0.005)")
    p.add_argument("--out", metavar="SIZING.csv")
    p.add_argument("--png", metavar="SIZING.png")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_size_engine)

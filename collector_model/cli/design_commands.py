"""Command line of the design optimiser: ``python -m collector_model optimise-design --help``.

:func:`add_optimise_design` adds the command's options to its parser; their defaults come from the light
:mod:`collector_model.defaults` and :mod:`collector_model.data_dir`, and the handler imports the science, so that
the command's ``--help`` imports neither the tables' readers nor the model. InputError propagates to the main
command line, which prints it as one line (exit code 2).
"""

from __future__ import annotations

from pathlib import Path

from collector_model.cli import common, options
from collector_model.cli.study_commands import add_stall_margin_option, with_stall_margin
from collector_model.data_dir import EXAMPLE_PROFILE
from collector_model.defaults import MAX_LOAD_FACTOR as DEFAULT_MAX_LOAD_FACTOR
from collector_model.files import write_file


def cmd_optimise_design(args):
    from collector_model.inputs.work_profile import default_min_flow_l_per_min, read_work_profile
    from collector_model.studies.design import DesignProblem, optimise_design, parse_vary
    from collector_model.studies.limits import OperatingLimits

    cal, ds = common.calibration_and_datasets(args)  # a calibration file's tables read against its machine
    base = common.scenario_from_args(args)
    profile = read_work_profile(args.profile)
    min_flow = default_min_flow_l_per_min(ds.field) if args.min_flow_l_per_min is None else args.min_flow_l_per_min
    search, step = common.search_from_args(args, cal)
    limits, droop = with_stall_margin(OperatingLimits(min_flow, args.max_load_factor), args)
    problem = DesignProblem(base, tuple(parse_vary(v) for v in args.vary), profile, cal, limits, search, step, args.pump,
                            droop)
    result = optimise_design(problem, seed=args.seed)
    if args.out:
        write_file(args.out, result.to_toml(Path(str(args.profile)).name))
    if args.json:
        common.print_json(result.to_dict())
        return 0
    print("best: " + ", ".join(f"{k} = {v:.4g}" for k, v in result.values.items()))
    baseline = (f"baseline {result.baseline.fuel_l_per_ha:.3f} L/ha; saving {result.saving_l_per_ha:.3f} L/ha "
                f"({result.saving_pct:.2f} %)" if result.baseline.feasible
                else f"the baseline breaks the limits ({result.baseline.failure_text()}): no saving to state")
    print(f"fuel {result.best.fuel_l_per_ha:.3f} L/ha ({result.best.fuel_l_per_h:.3f} L/h, "
          f"{result.best.co2_kg_per_ha:.2f} kg CO2/ha); {baseline}")
    print("binding: " + (", ".join(result.binding_constraints) or "none"))
    if result.stall_margin_text():
        print(result.stall_margin_text())
    for note in profile.notes:
        print(f"note: {note}")
    shown = ["travel_speed_m_per_s", "time_share", "engine_speed_rpm", "displacement_pct", "pump_flow_l_per_min",
             "fuel_rate_kg_per_h", "fuel_l_per_ha", "peak_load_factor", "limited_by"]
    print(result.best.schedule[shown].to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def add_optimise_design(p):
    """Add the options and handler of ``optimise-design`` to its parser (the main command line's)."""
    p.description = ("Search the bounds of the decision variables (scenario keys) for the design of lowest fuel per "
                     "hectare over a work profile. At each profile speed the operating point is the lowest-fuel one "
                     "meeting the limits: pump flow at least the minimum, load factor (relief events included) at most "
                     "the margin, no stall risk, the speed reachable.")
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    p.add_argument("--vary", action="append", required=True, metavar="KEY=LO:HI",
                   help="a decision variable and its bounds, e.g. driving.max_travel_speed_m_per_s=0.6:1.4 (repeatable)")
    p.add_argument("--profile", default=str(EXAMPLE_PROFILE), metavar="PROFILE.csv",
                   help="travel_speed_m_per_s, time_share (or duration_s: duty-cycle segments, a log summary); "
                        "default: the example profile in data/")
    p.add_argument("--pump", choices=["fixed", "variable"], help="pump of the designs (default: the scenario's)")
    p.add_argument("--min-flow-l-per-min", type=float, metavar="F",
                   help="working system's minimum flow [L/min] (default: the lowest pump flow of the field tests)")
    p.add_argument("--max-load-factor", type=float, default=DEFAULT_MAX_LOAD_FACTOR, metavar="M",
                   help=f"largest load factor, relief events included [-] (default {DEFAULT_MAX_LOAD_FACTOR})")
    common.add_search_option(p)
    add_stall_margin_option(p, "every design's fuel-optimal operating points", "")
    p.add_argument("--seed", type=options.seed, default=0, help="seed of the search (default 0)")
    p.add_argument("--out", metavar="BEST.toml", help="write the best design as a scenario file")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=cmd_optimise_design)

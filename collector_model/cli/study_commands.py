"""The study commands: ``calibrate``, ``validate``, ``map``, ``optimum``, ``compare``, ``duty-cycle``, ``regression``.

Each ``add_<command>`` adds a command's options and handler to its parser (:mod:`collector_model.cli.main` calls it
when the command is parsed). The studies (maps, optima, comparisons, duty cycles) are imported by the handlers that
run them, so that ``calibrate`` and ``validate`` import the calibration and the validation alone, and the
identification, the model and pandas too, so that a command's ``--help`` imports none of them.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace

import numpy as np

from collector_model.budget import check_budget
from collector_model.cli import common
from collector_model.cli.project_commands import save_calibration
from collector_model.errors import InputError
from collector_model.files import check_regular_file, write_file

MAP_COLUMNS = ["engine_speed_rpm", "displacement_pct", "travel_speed_m_per_s", "pump_flow_l_per_min", "hydraulic_power_kw",
               "driving_power_kw", "engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh", "load_factor", "feasible"]


#: Quantities a map PNG can show (SimulationResult attributes; plots.MAP_QUANTITIES knows each).
PNG_QUANTITIES = ["fuel_rate_kg_per_h", "engine_power_kw", "sfc_g_per_kwh", "load_factor", "travel_speed_m_per_s",
                  "hydraulic_share", "load_reserve_kw", "relief_engine_power_kw"]


def cmd_calibrate(args):
    from collector_model.identify.calibration import calibrate

    if not (args.out or args.project):
        raise InputError("calibrate needs --out calibration.json or --project NAME_OR_ID", expected="either or both")
    ds = common.datasets_from_args(args)
    found = common.print_unit_warnings(args, ds)
    report = calibrate(ds, willans_source=args.willans_source, hydraulic_engine_power=args.hydraulic_engine_power)
    cal = report.calibration
    if found and args.strict:
        if args.json:
            common.print_json({"out": None, "warnings": found})
        return 2
    if args.project:
        save_calibration(args, ds)
    if args.out:
        write_file(args.out, cal.to_json())
    for flag in report.willans_flags:
        print(f"warning: {flag}", file=sys.stderr)
    if args.json:
        common.print_json({"out": str(args.out or args.project), "hydraulic_efficiency": cal.hydraulic_efficiency,
                     "hst_correction_factor": cal.hst.correction_factor,
                     "pump_volumetric_efficiency": cal.pump_volumetric_efficiency,
                     "pump_pressure_bar": cal.pump_pressure_bar, "sprocket_torque_nm": cal.sprocket_torque_nm,
                     "provenance": dict(cal.provenance), "warnings": found})
        return 0
    print(f"eta_h = {cal.hydraulic_efficiency:.4f} (sd {cal.hydraulic_efficiency_std:.4f}), "
          f"HST factor = {cal.hst.correction_factor:.4f} (R2 {common.fmt(cal.hst_fit_r2)}), "
          f"pump eta_v = {cal.pump_volumetric_efficiency:.4f}, p = {cal.pump_pressure_bar:.1f} bar, "
          f"T = {cal.sprocket_torque_nm:.1f} N m -> {args.out or args.project}")
    return 0


def _metrics_table(metrics, label_of=None):
    import pandas as pd

    rows = [{"quantity": (label_of or {}).get(k, k), **{m: v[m] for m in ("n", "r2", "r2_cod", "mape_pct", "rmse", "bias")}}
            for k, v in metrics.items()]
    table = pd.DataFrame(rows)
    table.columns = ["quantity", "n", "R2 (corr^2)", "R2 (CoD)", "MAPE [%]", "RMSE", "bias"]
    return table.to_string(index=False, float_format=lambda v: f"{v:.4g}")


def _plain(metrics):
    return {k: {m: v[m] for m in ("n", "r2", "r2_cod", "mape_pct", "rmse", "bias")} for k, v in metrics.items()}


def cmd_validate(args):
    from collector_model.export import neutralise_formulas
    from collector_model.identify.crossval import cross_validate_by_field, rebuilds_hst_reference
    from collector_model.identify.uncertainty import monte_carlo_calibration
    from collector_model.identify.validation import QUANTITIES, validate
    from collector_model.model.asabe import ASABE_EQUATIONS, ASABE_SOURCE

    cal, ds = common.calibration_and_datasets(args)
    found = common.print_unit_warnings(args, ds)
    scenario = common.scenario_from_args(args)
    result = validate(cal, ds.field, scenario, load=args.load)
    labels = {k: label for k, (_col, label) in QUANTITIES.items()}
    doc = {**_plain(result.metrics), "warnings": found}
    text = [_metrics_table(result.metrics, labels)]
    if args.load == "measured":
        representative = validate(cal, ds.field, scenario).metrics
        doc.update(load="measured", representative_load=_plain(representative))
        text = ["Each condition at its measured pump pressure and sprocket torque", *text, "",
                "Every condition at the representative pressure and torque (the article's validation)",
                _metrics_table(representative, labels)]
    if args.baseline == "asabe":
        from collector_model.studies.comparison import asabe_baseline

        spec = cal.machine or ds.machine
        _table, base = asabe_baseline(cal, ds.field, spec.rated_power_kw, spec.rated_speed_rpm,
                                      scenario.fuel_density_kg_per_l, scenario, load=args.load)
        doc["asabe_baseline"] = _plain(base)
        at = ", each condition at its measured pressure and torque" if args.load == "measured" else ""
        text += ["", f"Fuel rate: calibrated Willans line vs ASABE D497.7 (same simulated engine power{at})",
                 _metrics_table(base), *("  " + e for e in ASABE_EQUATIONS), f"  source: {ASABE_SOURCE}"]
    if args.cross_validate:
        per_field, pooled, _pairs = cross_validate_by_field(ds, scenario, load=args.load)
        rebuilt = rebuilds_hst_reference(ds)
        doc["cross_validation"] = {"in_sample": _plain(result.metrics), "pooled": _plain(pooled),
                                   "hst_reference_rebuilt_per_fold": rebuilt, "per_field": json.loads(
            per_field[["held_out_field", "quantity", "n", "r2", "r2_cod", "mape_pct", "rmse", "bias",
                       "calibration_refused"]].to_json(orient="records"))}
        text += ["", "Leave-one-field-out cross-validation, pooled over held-out fields (the first table is in-sample: "
                 "calibrated on the conditions it validates"
                 + ("; each fold's HST reference curve rebuilt from its training fields)" if rebuilt else ")"),
                 _metrics_table(pooled, labels),
                 per_field[["held_out_field", "quantity", "r2", "mape_pct", "rmse"]].to_string(
                     index=False, float_format=lambda v: f"{v:.4g}"),
                 *(f"Fold without {r.held_out_field} left out of the pooled metrics: {r.calibration_refused}"
                   for r in per_field.drop_duplicates("held_out_field").itertuples() if r.calibration_refused)]
    if args.monte_carlo:
        mc = monte_carlo_calibration(ds, cal, args.monte_carlo, args.seed)
        bands, params = mc.metric_bands(), mc.parameter_bands()
        doc["monte_carlo"] = {"n_draws": args.monte_carlo, "seed": args.seed, "n_kept": mc.n_draws,
                              "left_out": mc.left_out,
                              "metrics": json.loads(bands.to_json(orient="records")),
                              "parameters": json.loads(params.to_json(orient="records"))}
        text += ["", f"Monte Carlo, {args.monte_carlo} draws (seed {args.seed}): 5-50-95 % bands",
                 *([f"  {mc.left_out_text()}"] if mc.left_out else []),
                 bands.to_string(index=False, float_format=lambda v: f"{v:.4g}"), "",
                 params.to_string(index=False, float_format=lambda v: f"{v:.5g}")]
    if args.json:
        common.print_json(doc)
    else:
        print("\n".join(text))
    if args.pairs:
        write_file(args.pairs, neutralise_formulas(result.pairs).to_csv(index=False))
    return 2 if found and args.strict else 0


def map_png_figure(result, quantity, scenario, optimal, sources, calibration, restored_from=None, unit_choices=None):
    """The figure ``map --png`` writes: the quantity's name and unit in the title, provenance in the caption.

    ``quantity`` is a :data:`PNG_QUANTITIES` attribute; ``sources`` the datasets' sources and ``unit_choices``
    the units read against their headers (``Datasets.unit_choices``).
    """
    from collector_model import plots
    from collector_model.workbench import reporting

    key = next(k for k, spec in plots.MAP_QUANTITIES.items() if spec[0] == quantity)
    _attr, label, unit, _scale, _fmt = plots.MAP_QUANTITIES[key]
    fig = plots.single_map_figure(result, key, f"{label} [{unit}], scenario {scenario.name}", optimal)
    return plots.captioned(fig, reporting.provenance(sources, calibration, restored_from, unit_choices=unit_choices).caption)


def cmd_map(args):
    from collector_model.identify.uncertainty import fuel_map_band, monte_carlo_calibration
    from collector_model.model import governor
    from collector_model.model.fieldwork import field_economics
    from collector_model.studies import analysis
    from collector_model.studies.envelope import calibrated_envelope, mark_extrapolated

    cal, tables = common.calibration_and_datasets(args)  # a calibration file's tables read against its machine
    ds = None if getattr(args, "calibration", None) else tables  # the figure's sources: none beside a calibration file
    scenario = common.scenario_from_args(args)
    speeds = analysis.parse_range(args.engine_speed, "--engine-speed")
    ratios = analysis.parse_range(args.displacement, "--displacement") / 100.0
    check_budget("the map", "--engine-speed / --displacement" + (" or --monte-carlo" if args.monte_carlo else ""),
                 speeds.size * ratios.size, args.monte_carlo or 1)
    if args.set_speed:
        result = governor.simulate_at_set_speed(speeds[:, None], ratios[None, :], cal, common.droop_from_args(args), scenario)
    else:
        result = analysis.simulate_map(speeds, ratios, cal, scenario)
    frame = mark_extrapolated(result.to_frame(), calibrated_envelope(tables.field, cal), scenario, cal)
    columns = [*MAP_COLUMNS, "extrapolated"]
    if args.set_speed:
        frame.insert(0, "set_engine_speed_rpm", np.repeat(speeds, ratios.size))
        columns.insert(0, "set_engine_speed_rpm")
    if args.scenario:
        frame = field_economics(frame, scenario, cal)
        columns += ["load_reserve_kw", "relief_engine_power_kw", "stall_risk", "field_capacity_ha_per_h",
                    "fuel_l_per_ha", "co2_kg_per_ha", *(["cost_per_ha"] if "cost_per_ha" in frame else [])]
    if args.monte_carlo:
        mc = monte_carlo_calibration(tables, cal, args.monte_carlo, args.seed)
        if mc.left_out:
            print(f"note: Monte Carlo {mc.left_out_text()}", file=sys.stderr)
        for pct, band in fuel_map_band(mc, result.engine_speed_rpm, result.displacement_ratio, scenario).items():
            frame[f"fuel_rate_p{pct}_kg_per_h"] = band.ravel()
            columns.append(f"fuel_rate_p{pct}_kg_per_h")
    common.emit(frame[columns], args.out)
    if args.png:
        from collector_model import export

        optimal = None if args.set_speed else map_png_optimum(args, result, cal, scenario, speeds)
        fig = map_png_figure(result, args.quantity, scenario, optimal, {} if ds is None else ds.sources, cal,
                             getattr(args, "calibration", None), None if ds is None else ds.unit_choices())
        write_file(args.png, export.figure_png_bytes(fig))
    return 0


def map_png_optimum(args, result, calibration, scenario, speeds):
    """The optimum curve ``map --png`` draws on a map ``result`` over engine speeds ``speeds`` [rpm]: the map's fuel
    optimum with the conveyors' minimum flow and the stall margin of ``args`` (neither for the driving unit alone)."""
    from collector_model.studies import analysis

    limits = None if scenario.driving_only else min_flow_limits(args, common.datasets_from_args(args, calibration))
    limits, droop = (None, None) if scenario.driving_only else with_stall_margin(limits, args)
    return analysis.map_optimal_curve(result, calibration, scenario, (float(speeds[0]), float(speeds[-1])),
                                      limits=limits, droop=droop)


def cmd_optimum(args):
    from collector_model.model.fieldwork import field_economics
    from collector_model.studies import analysis
    from collector_model.studies.envelope import calibrated_envelope, mark_extrapolated

    cal, tables = common.calibration_and_datasets(args)
    scenario = common.scenario_from_args(args)
    travel = analysis.parse_range(args.travel_speed, "--travel-speed")
    search, step = common.search_from_args(args, cal)
    limits = None if scenario.driving_only else min_flow_limits(args, tables)
    limits, droop = (None, None) if scenario.driving_only else with_stall_margin(limits, args)
    if args.set_speed:
        table = analysis.fuel_optimal_set_speed(travel, cal, droop or common.droop_from_args(args), scenario, search,
                                                step, limits)
    else:
        table = analysis.fuel_optimal_operation(travel, cal, scenario, search, step, limits, droop=droop)
    table = mark_extrapolated(table, calibrated_envelope(tables.field, cal), scenario, cal)
    table["extrapolated"] &= table["feasible"]
    table.insert(2, "displacement_pct", 100 * table.pop("displacement_ratio"))
    if args.scenario:
        table = field_economics(table, scenario, cal)
    if args.json:
        common.print_json(json.loads(table.to_json(orient="records")))
    else:
        common.emit(table, args.out)
    if not table["feasible"].all():
        bad = ", ".join(f"{v:g}" for v in table.loc[~table["feasible"], "travel_speed_m_per_s"])
        print(f"warning: no feasible operating point for travel speed(s) {bad} m/s", file=sys.stderr)
    return 0


def cmd_compare(args):
    from collector_model.inputs.scenarios import load_scenario
    from collector_model.studies import analysis, comparison

    cal = common.calibration_from_args(args)
    scenarios = [load_scenario(p) for p in args.scenarios]
    travel = analysis.parse_range(args.travel_speed, "--travel-speed")
    table = comparison.compare_scenarios(scenarios, travel, cal, *common.search_from_args(args, cal), limits_from_args(args),
                                         engine_speed_rpm=args.at_engine_speed)
    for note in dict.fromkeys(n for n in table["note"] if n):
        print(f"note: {note}", file=sys.stderr)
    if table["at_search_limit"].any():
        print(f"warning: {int(table['at_search_limit'].sum())} point(s) on a limit of the search "
              "(at_search_limit): widen --engine-speed or compare --at-engine-speed", file=sys.stderr)
    table.insert(3, "displacement_pct", 100 * table.pop("displacement_ratio"))
    if args.json:
        common.print_json(json.loads(table.to_json(orient="records")))
    else:
        common.emit(table, args.out)
    return 0


def cmd_duty_cycle(args):
    from collector_model.export import neutralise_formulas
    from collector_model.inputs import datasets
    from collector_model.studies.duty_cycle import evaluate_log_duty_cycle, evaluate_segments

    cal = common.calibration_from_args(args)
    scenario = common.scenario_from_args(args)
    if (args.segments is None) == (args.log is None):
        raise InputError("give either a segments CSV or --log LOG.csv", expected="exactly one of the two")
    if args.log:
        from collector_model import fieldlogs

        check_regular_file(args.log)  # a FIFO or a device would block the reader, or never end
        filtered = fieldlogs.filter_log(fieldlogs.read_log(args.log), fuel_density_kg_per_l=scenario.fuel_density_kg_per_l)
        result = evaluate_log_duty_cycle(filtered, cal, scenario, args.step_s, args.load)
        shown = ["time_s", "engine_speed_rpm", "travel_speed_m_per_s", "fuel_rate_kg_per_h", "measured_fuel_rate_kg_per_h",
                 "feasible"]
    else:
        result = evaluate_segments(datasets.read_csv_text(args.segments)[0], cal, scenario)
        shown = ["duration_s", "engine_speed_rpm", "travel_speed_m_per_s", "fuel_rate_kg_per_h", "fuel_kg", "feasible"]
    doc = {"duration_s": result.duration_s, "distance_m": result.distance_m, "fuel_kg": result.simulated_fuel_kg,
           "fuel_l": result.simulated_fuel_kg / scenario.fuel_density_kg_per_l,
           "measured_fuel_kg": result.measured_fuel_kg, "fuel_error_pct": result.fuel_error_pct,
           "infeasible_time_s": result.infeasible_time_s}
    if args.json:
        common.print_json(doc)
    else:
        if args.out:
            write_file(args.out, neutralise_formulas(result.samples).to_csv(index=False))
        else:
            print(result.samples[shown].to_string(index=False, max_rows=40, float_format=lambda v: f"{v:.4g}"))
        print(", ".join(f"{k} = {v:.4g}" for k, v in doc.items() if v is not None))
    return 0


def cmd_regression(args):
    from collector_model.studies import analysis

    cal = common.calibration_from_args(args)
    speeds = analysis.parse_range(args.engine_speed, "--engine-speed")
    ratios = analysis.parse_range(args.displacement, "--displacement") / 100.0
    summary = analysis.map_regression_summary(analysis.simulate_map(speeds, ratios, cal, common.scenario_from_args(args)))
    if args.json:
        to_records = lambda df: json.loads(df.to_json(orient="records"))  # noqa: E731
        common.print_json({"coefficients": to_records(summary.coefficients), "models": to_records(summary.models)})
    else:
        print(summary.models.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
        print()
        print(summary.coefficients.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    return 0


def add_limit_options(p):
    """``--min-flow-l-per-min`` and ``--max-load-factor`` for commands that pick fuel-optimal points."""
    p.add_argument("--min-flow-l-per-min", type=float, metavar="F",
                   help="only operating points with at least this pump flow [L/min]")
    p.add_argument("--max-load-factor", type=float, metavar="M",
                   help="only operating points with load factor, relief events included, at most M [-] (and no stall risk)")


def limits_from_args(args):
    """OperatingLimits of :func:`add_limit_options`, or None when neither is given (plain fuel optimum)."""
    from collector_model.studies.limits import OperatingLimits

    if args.min_flow_l_per_min is None and args.max_load_factor is None:
        return None
    return OperatingLimits(args.min_flow_l_per_min or 0.0, 1.0 if args.max_load_factor is None else args.max_load_factor)


def add_min_flow_option(p):
    """``--min-flow-l-per-min`` of ``map`` and ``optimum``: the conveyors' minimum flow, by default the field data's."""
    p.add_argument("--min-flow-l-per-min", type=float, metavar="F",
                   help="optima keep at least this pump flow [L/min] (default: the lowest pump flow of the field "
                        "tests; 0 for none; with --set-speed at the actual, drooped engine speed)")


def min_flow_limits(args, datasets):
    """OperatingLimits of :func:`add_min_flow_option` (without it, the field tests' lowest flow), or None for none.

    The study's field tests in use with another machine (read against a calibration's machine) give no default:
    a note on standard error says so.
    """
    from collector_model.studies.limits import OperatingLimits
    from collector_model.workbench.design_workbench import default_min_flow

    flow = args.min_flow_l_per_min
    if flow is None:
        flow = default_min_flow(datasets)
        if flow == 0:
            print("note: no field tests of this machine, so no minimum conveyor flow (give --field or "
                  "--min-flow-l-per-min)", file=sys.stderr)
    limits = OperatingLimits(flow, relief_events=False)  # the flow alone, as the Maps page's
    return limits if limits.min_flow_l_per_min > 0 else None


def add_stall_margin_option(p, what="optima", unless="; not applied with --driving-only"):
    """``--min-stall-margin-s`` of ``map``, ``optimum`` and ``optimise-design``: the shortest stone jam every
    fuel-optimal operating point survives (``what`` names them in the help, ``unless`` where it does not apply)."""
    p.add_argument("--min-stall-margin-s", type=float, default=0.0, metavar="S",
                   help=f"{what} survive a stone jam (pump at relief) this long without stalling [s], by the dynamic "
                        f"model with the governor droop of the hydraulic tests (default 0: none{unless})")


def with_stall_margin(limits, args):
    """``(limits, droop)``: ``limits`` with :func:`add_stall_margin_option`'s margin (through the OperatingLimits
    validator) and the governor droop its jam runs need; ``limits`` unchanged and no droop without a margin."""
    if not args.min_stall_margin_s:
        return limits, None
    from collector_model.studies.limits import OperatingLimits

    return replace(limits or OperatingLimits(), min_stall_margin_s=args.min_stall_margin_s), common.droop_from_args(args)


def add_calibrate(p):
    common.add_dataset_options(p)
    p.add_argument("--willans-source", choices=["auto", "samples", "engine-curves"], default="auto",
                   help="fit the Willans line to field samples or build it from engine curves (default: auto)")
    p.add_argument("--hydraulic-engine-power", choices=["given", "fuel"], default="given",
                   help="engine power of hydraulic tests: their column, or from fuel with the Willans line")
    p.add_argument("--out", metavar="calibration.json", help="write the calibration here (needed without --project)")
    p.add_argument("--json", action="store_true", help="print the identified parameters and the warnings as JSON")
    common.add_strict_option(p)
    p.set_defaults(func=cmd_calibrate)


def add_validate(p):
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    p.add_argument("--json", action="store_true", help="print metrics as JSON")
    p.add_argument("--pairs", metavar="pairs.csv", help="also write the measured/simulated pairs")
    p.add_argument("--baseline", choices=["asabe"], help="also compare fuel with the ASABE D497.7 general model")
    p.add_argument("--cross-validate", choices=["field"], help="leave-one-field-out cross-validation")
    p.add_argument("--load", choices=["representative", "measured"], default="representative",
                   help="each condition at the representative pressure and torque (default, as the article) or at its "
                        "measured ones (then both sets of metrics are shown)")
    common.add_monte_carlo_options(p)
    common.add_strict_option(p)
    p.set_defaults(func=cmd_validate)


def add_grid_options(p):
    """The data, the scenario and the engine speed x displacement grid of ``map`` and ``regression``."""
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    p.add_argument("--engine-speed", required=True, metavar="START:STOP:STEP", help="engine speeds [rpm]")
    p.add_argument("--displacement", required=True, metavar="START:STOP:STEP", help="HST displacement [%%]")


def add_map(p):
    add_grid_options(p)
    p.add_argument("--out", metavar="map.csv", help="write the CSV here (default: standard output)")
    p.add_argument("--png", metavar="map.png", help="also write a PNG of one quantity")
    p.add_argument("--quantity", default="fuel_rate_kg_per_h", choices=PNG_QUANTITIES, help="quantity for --png")
    p.add_argument("--set-speed", action="store_true",
                   help="read --engine-speed as governor lever setting; actual speed drops with load (droop fitted "
                        "from the hydraulic tests)")
    common.add_monte_carlo_options(p, "add 5/50/95 %% fuel-rate bands over N draws")
    add_min_flow_option(p)
    add_stall_margin_option(p, "the --png optimum curve's points (it draws none with --set-speed)")
    p.set_defaults(func=cmd_map)


def add_optimum(p):
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    p.add_argument("--travel-speed", required=True, metavar="START:STOP:STEP", help="travel speeds [m/s]")
    common.add_search_option(p)
    p.add_argument("--out", metavar="optimum.csv")
    p.add_argument("--json", action="store_true")
    p.add_argument("--set-speed", action="store_true", help="search governor lever settings instead of actual speeds")
    add_min_flow_option(p)
    add_stall_margin_option(p)
    p.set_defaults(func=cmd_optimum)


def add_compare(p):
    common.add_dataset_options(p)
    p.add_argument("scenarios", nargs="+", metavar="S.toml", help="scenario files; the first is the reference")
    p.add_argument("--calibration", metavar="C.json", help="calibration file (default: calibrate the datasets)")
    p.add_argument("--travel-speed", required=True, metavar="START:STOP:STEP", help="travel speeds [m/s]")
    common.add_search_option(p)
    p.add_argument("--at-engine-speed", type=float, metavar="N",
                   help="compare every scenario at this engine speed [rpm] instead of at each one's optimum")
    add_limit_options(p)
    p.add_argument("--out", metavar="compare.csv")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_compare)


def add_duty_cycle(p):
    common.add_dataset_options(p)
    common.add_scenario_options(p)
    p.add_argument("segments", nargs="?", metavar="SEGMENTS.csv",
                   help="columns engine_speed_rpm, travel_speed_m_per_s, duration_s [, pump_pressure_bar]")
    p.add_argument("--log", metavar="LOG.csv", help="a raw field log instead (see `logs summarize --help`)")
    p.add_argument("--step-s", type=float, default=1.0, metavar="S", help="averaging step along a log [s] (default 1)")
    p.add_argument("--out", metavar="samples.csv", help="write every segment or step here")
    p.add_argument("--json", action="store_true")
    p.add_argument("--load", choices=["measured", "representative"], default="measured",
                   help="along a log: its own pump pressure and sprocket torque where it has them (default), or the "
                        "calibration's representative ones")
    p.set_defaults(func=cmd_duty_cycle)


def add_regression(p):
    add_grid_options(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_regression)

"""The report's sections, each from the workbench the dashboard and the command line share."""

from __future__ import annotations

import datetime as dt
import hashlib
import platform
import tomllib
from dataclasses import replace
from importlib import metadata
from pathlib import Path, PurePath

import pandas as pd

from collector_model import plots
from collector_model.errors import InputError
from collector_model.identify.machine import machine_mismatch
from collector_model.inputs.datasets import DATASET_TYPES, DEFAULT_SOURCE
from collector_model.inputs.spec import DATA_DIR, MACHINE_SPEC_FILE
from collector_model.model.driving import HST_TAIL_START_RATIO
from collector_model.report.content import Figure, Items, Section, Text, cell, shown_note, table, thinned
from collector_model.studies import analysis, ranges
from collector_model.studies.envelope import calibrated_envelope
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import reporting, staging
from collector_model.workbench import state as workbench
from collector_model.workbench import study_workbench as SW
from collector_model.workbench import validation_workbench as VW

#: Values (field rows x draws) up to which the report runs its Monte Carlo bands; a larger table is left to
#: ``validate --monte-carlo`` and the Validation page, so a report stays a matter of seconds.
MAX_MONTE_CARLO_VALUES = 2_000_000
#: Reconstruction-claim columns (``ReproductionReport.to_frame()``) and the verdicts counted first.
CLAIM_COLUMNS = ("key", "section", "statement", "published", "computed", "tolerance", "unit", "verdict", "reason")
#: Bytes of an upload read again to tell the units its header named (the header and the first rows).
HEADER_BYTES = 64 * 1024


# ---------------------------------------------------------------------------------------------
# Machine and data
# ---------------------------------------------------------------------------------------------


def _title(key):
    return DATASET_TYPES[key].title if key in DATASET_TYPES else "Machine specification"


def _file(wb, key):
    """``(file name, status, bytes)`` of the table or machine ``key`` in use."""
    source = str(wb.datasets.sources.get(key, ""))
    upload = wb.uploads_in_use.get(key)
    if source.startswith(DEFAULT_SOURCE) or not source:
        name = DATASET_TYPES[key].default_file if key in DATASET_TYPES else MACHINE_SPEC_FILE
        status = "embedded, reconstructed (not measured)" if "reconstructed" in name else "embedded, the study's"
        return f"data/{name}", status, (DATA_DIR / name).read_bytes()
    if upload is not None and upload.data is not None:
        return PurePath(source).name, "given", bytes(upload.data)
    if key == "machine":
        return PurePath(source).name, "given (as read)", wb.datasets.machine.to_toml().encode("utf-8")
    frame = getattr(wb.datasets, key)
    return source, "table as used (CSV of its values: no file kept)", frame.to_csv(index=False).encode("utf-8")


def _reading(wb, key):
    """``{column: {"header", "unit", "factor"}}`` of a table as its file was read (the upload's head read again)."""
    frame = getattr(wb.datasets, key)
    upload = wb.uploads_in_use.get(key)
    if upload is not None and upload.data is not None and upload.frame is None:
        head = bytes(upload.data[:HEADER_BYTES])
        if len(upload.data) > HEADER_BYTES:
            head = head[: head.rfind(b"\n") + 1]
        try:
            return staging.read_upload(replace(upload, data=head), wb.datasets.machine).attrs.get("reading", {})
        except InputError:
            pass  # the head alone may not read (too few rows): the table's own reading then
    return frame.attrs.get("reading", {})


def machine_section(wb):
    machine = wb.datasets.machine
    study = AW.is_study_machine(machine)
    files, columns = [], []
    for key in ("machine", *DATASET_TYPES):
        name, status, data = _file(wb, key)
        rows = "" if key == "machine" else len(getattr(wb.datasets, key))
        files.append({"data": _title(key), "file": name, "status": status, "rows": rows, "bytes": len(data),
                      "sha256": hashlib.sha256(data).hexdigest()})
        if key != "machine":
            read = _reading(wb, key)
            factors = {c: 1.0 if r.get("factor") is None else float(r["factor"]) for c, r in read.items()}
            columns.append({
                "file": name, "columns [unit as read]": ", ".join(
                    f"{c} [{r.get('unit') or 'text'}{', chosen against the header' if r.get('settled') else ''}]"
                    for c, r in read.items()),
                "headers renamed": "; ".join(f"{r.get('header')} -> {c}" for c, r in read.items()
                                             if r.get("header") != c) or "none",
                "converted": "; ".join(f"{c} x {factors[c]:.6g} (from {r.get('unit')})" for c, r in read.items()
                                       if factors[c] != 1.0) or "none"})
    spec = workbench.machine_table(machine)
    spec = spec[spec["given"]].drop(columns="given")
    lead = ("The study's machine (the embedded specification)." if study else
            f"Machine specification: {wb.datasets.sources.get('machine', 'n/a')}.")
    blocks = [Text(lead), table(pd.DataFrame(files), "Files in use, with their SHA-256 digests"),
              table(pd.DataFrame(columns), "Columns as read: the unit each was read in, the headers mapped to a column "
                                           "and the conversions to the column's unit"),
              table(spec, "Machine specification", ["constant", "description", "value", "unit"])]
    for key in DATASET_TYPES:
        frame = getattr(wb.datasets, key)
        if len(frame) > 1000:
            blocks.append(Text(f"{_title(key)}: {len(frame):,} rows, summarised here; the full table is in the project's "
                               "zip export."))
    return Section("machine", tuple(blocks))


# ---------------------------------------------------------------------------------------------
# Parameters, validation, curves
# ---------------------------------------------------------------------------------------------


def calibration_text(wb):
    """How the calibration in use came about, in one sentence."""
    cal = wb.calibration
    text = f"Calibration {reporting.calibration_digest(cal)}: " + (
        f"restored from {wb.restored_from}" if wb.restored_from else
        f"identified from the data in use (Willans source {wb.willans_source}, hydraulic engine power "
        f"{wb.hydraulic_engine_power})")
    return text + (f", overridden by hand: {', '.join(cal.overridden)}" if cal.overridden else "") + "."


def monte_carlo(wb, n_draws, seed=0):
    """``(parameter bands, None)`` of a Monte Carlo run on the workbench's data, or ``(None, why not)``."""
    values = len(wb.datasets.field) * n_draws
    if n_draws < 2:
        return None, "Monte Carlo bands not asked for."
    if values > MAX_MONTE_CARLO_VALUES:
        return None, (f"Monte Carlo bands left out: {len(wb.datasets.field):,} field rows x {n_draws} draws is above the "
                      f"report's {MAX_MONTE_CARLO_VALUES:,} values; run `validate --monte-carlo N` or the Validation page.")
    try:
        mc = VW.monte_carlo_study(wb.datasets, wb.identified, VW.MonteCarloRequest(int(n_draws), int(seed)),
                                  wb.hydraulic_engine_power)
    except InputError as exc:
        return None, f"Monte Carlo bands not available on these data: {exc}"
    note = f" {mc.left_out_text()}." if mc.left_out else ""
    return VW.monte_carlo_parameter_table(mc), f"Monte Carlo, {n_draws} draws (seed {seed}).{note}"


def parameters_section(wb, n_draws):
    cal = wb.calibration
    bands, note = monte_carlo(wb, n_draws)
    blocks = [Text(calibration_text(wb)),
              table(workbench.parameter_table(wb), "Parameters in use, identified values and provenance",
                    ["description", "value", "unit", "identified_value", "overridden", "provenance"]),
              table(workbench.calibration_summary(cal), "Every scalar of the calibration")]
    if bands is None:
        blocks.append(Text(note + " The spreads above (eta_h standard deviation, fit RMS and R2) remain."))
    else:
        blocks += [Text(note + " Each draw perturbs every measurement by its sensor accuracy and resamples the test "
                        "conditions; the calibration identified from the data is identified again for every draw "
                        + ("(the values overridden or restored are not what is perturbed)." if cal.overridden or
                           wb.restored_from else "(5-50-95 % of the draws).")),
                   table(bands, "Uncertainty of the identified parameters (5-50-95 % of the draws)")]
    return Section("parameters", tuple(blocks))


def validation_section(wb):
    """The validation section and the validation result (for the warnings)."""
    study = AW.is_study_machine(wb.datasets.machine)
    result = AW.validation_result(wb.calibration, wb.datasets.field)
    metrics = AW.metrics_table(result, study)
    columns = ["quantity", "n", "r2", "r2_cod", "mape_pct", "rmse", "bias", "slope", "intercept"]
    blocks = [Text(f"Field conditions: {wb.datasets.sources.get('field', 'n/a')} ({len(result.pairs):,} conditions), "
                   "each simulated at its measured engine and travel speed with one representative pump pressure and "
                   "sprocket torque. R2 is the squared correlation of measured and simulated, r2_cod the coefficient of "
                   "determination; RMSE and bias in the quantity's unit. These figures are in-sample: the calibration "
                   "was identified from the same conditions.")]
    if study:
        blocks.append(table(metrics, "Metrics beside the article's published R2 and MAPE (the study's machine)",
                            [*columns, "article_r2", "article_mape_pct"]))
    else:
        blocks += [table(metrics, "Metrics", columns),
                   Text("The article's published targets are left out: they are of the study's machine, not this one.")]
    fig = plots.validation_figure(replace(result, pairs=thinned(result.pairs)))
    fig.update_layout(title_text=f"Validation on {len(result.pairs):,} field conditions{shown_note(result.pairs)}")
    blocks.append(Figure("Measured against simulated, with the regression line, its 95 % confidence band (mean) and "
                         "the 95 % prediction band (a new measurement)", fig))
    return Section("validation", tuple(blocks)), result


def curves_section(wb):
    cal, ds, rep = wb.calibration, wb.datasets, wb.report
    src = ds.sources
    blocks = [Text(f"Willans line: {cal.provenance.get('willans', 'n/a')}. eta_h: "
                   f"{cal.provenance.get('hydraulic_efficiency', 'n/a')}. HST: {cal.provenance.get('hst', 'n/a')}."),
              Figure("No-load fuel", plots.no_load_figure(thinned(ds.no_load), cal, src.get("no_load", ""))),
              Figure("Full-load curve", plots.full_load_figure(cal, source=src.get("full_load", ""))),
              Figure("Willans slope over engine speed", plots.willans_slope_figure(cal)),
              Figure("Hydraulic efficiency of the hydraulic-only tests" + shown_note(rep.hydraulic_tests),
                     plots.hydraulic_tests_figure(thinned(rep.hydraulic_tests), cal.hydraulic_efficiency,
                                                  cal.hydraulic_efficiency_std)),
              Figure("HST efficiency of the field points and the scaled reference curve" + shown_note(rep.hst_points),
                     plots.hst_figure(thinned(rep.hst_points), cal, src.get("hst_reference", ""))),
              table(workbench.engine_table(cal), "Engine model at the full-load table speeds")]
    return Section("curves", tuple(blocks))


# ---------------------------------------------------------------------------------------------
# Maps, optima, scenarios, design
# ---------------------------------------------------------------------------------------------


def maps_section(wb, resolution):
    """The maps section and its :class:`~collector_model.workbench.analysis_workbench.MapBundle`."""
    bundle = AW.compute_maps(wb.calibration, AW.MapRequest(resolution=int(resolution)), AW.field_envelope(wb))
    req = bundle.request
    (lo, hi), reason = ranges.search_range(wb.calibration)
    _coef, models = AW.regression_tables(bundle)
    blocks = [Text(f"Engine speed {req.engine_speed_range_rpm[0]:g}-{req.engine_speed_range_rpm[1]:g} rpm x displacement "
                   f"{req.second_range[0]:g}-{req.second_range[1]:g} %, {req.resolution} x {req.resolution} points, at the "
                   f"calibration's pressure and torque. The fuel-optimal curve is searched over {lo:g}-{hi:g} rpm: {reason}."),
              Figure("Fuel rate, full system and driving unit alone, with the fuel-optimal curves",
                     plots.map_figure(bundle, "fuel_rate")),
              Figure("Specific fuel consumption", plots.map_figure(bundle, "sfc")),
              Figure("Fuel-optimal operation against travel speed", plots.optimal_operation_figure(bundle))]
    if not models.empty:
        blocks.append(table(models, "Regression of the maps on engine speed and travel speed"))
    return Section("maps", tuple(blocks)), bundle


def named_speeds_section(wb, bundle, speeds):
    named = reporting.optimal_at_speeds(wb.calibration, bundle.request, speeds)
    columns = ["system", "travel_speed_m_per_s", "engine_speed_rpm", "displacement_pct", "fuel_rate_kg_per_h",
               "engine_power_kw", "sfc_g_per_kwh", "load_factor", "feasible", "at_search_limit"]
    return Section("named_speeds", (
        Text(f"At {reporting.format_travel_speeds(speeds)} m/s, the engine speed of least fuel rate (full system and "
             "driving unit alone)."),
        table(named, "Fuel-optimal operation at the named travel speeds", columns)))


def scenarios_section(wb, scenarios, speeds):
    cal = wb.calibration
    listed = SW.scenario_table(scenarios, cal)  # one column per scenario: a row each is too wide for a page
    listed = pd.DataFrame([[key, *listed[key]] for key in listed.columns[1:]], columns=["key", *listed["scenario"]])
    blocks = [table(listed, "Scenarios (values left at the calibration follow it)")]
    try:
        lo, hi = AW.slider_ranges(cal).travel_chart
        travel = sorted({*SW.travel_speeds(lo, hi, max(round((hi - lo) / 12, 3), 0.005)), *speeds})
        comparison = SW.comparison_table(cal, list(scenarios), travel)
    except InputError as exc:
        return Section("scenarios", (*blocks, Text(f"The scenarios cannot be compared: {exc}")))
    if len(scenarios) < 2:
        blocks.append(Text("One scenario only: nothing is compared with it; its fuel per hectare is shown."))
    blocks += [table(reporting.answer_table(comparison, speeds), "At the named travel speeds, against the first scenario"),
               Figure("Fuel per hectare at each scenario's fuel-optimal point", plots.scenario_comparison_figure(comparison))]
    return Section("scenarios", tuple(blocks))


def design_section(wb, design):
    """The design section of a DesignResult, a DesignBundle or a DesignRequest (run here), or of none."""
    if design is None:
        return Section("design", (Text("No design optimisation is part of this report (Design page or "
                                        "`optimise-design`)."),))
    if isinstance(design, DW.DesignRequest):
        try:
            design = DW.run_design(wb.calibration, design, line_points=2, map_points=2)
        except InputError as exc:
            return Section("design", (Text(f"The design optimisation set up on the Design page cannot be run: {exc}"),))
    result = getattr(design, "result", design)  # a DesignBundle or a DesignResult
    return Section("design", (
        Text(f"Best design: {', '.join(f'{k} = {v:.4g}' for k, v in result.values.items())}; "
             f"{result.best.fuel_l_per_ha:.3f} L/ha against {result.baseline.fuel_l_per_ha:.3f} L/ha for the baseline "
             f"({reporting.saving_text(-result.saving_pct)}). Binding: {', '.join(result.binding_constraints) or 'none'}."),
        table(DW.best_values_table(result), "Decision variables: bounds, baseline and best value"),
        table(result.summary(), "Baseline and best design"),
        table(DW.schedule_table(result), "Schedule per travel speed")))


def reproduction_section(claims):
    """Verdict counts and the table of the article's findings as reproduced (``ReproductionReport.to_frame()``)."""
    claims = pd.DataFrame(claims)
    missing = [c for c in CLAIM_COLUMNS if c not in claims.columns]
    if missing:
        raise InputError(f"the reproduction table lacks {', '.join(missing)}", expected=f"columns {', '.join(CLAIM_COLUMNS)}")
    counts = claims["verdict"].astype(str).value_counts()
    return Section("reproduction", (
        Text("Each finding of the article computed again on the embedded study data: "
             + ", ".join(f"{n} {verdict}" for verdict, n in counts.items()) + f" of {len(claims)}."),
        table(claims, "Findings of the article, published against computed", list(CLAIM_COLUMNS), max_rows=200)))


# ---------------------------------------------------------------------------------------------
# Warnings, provenance
# ---------------------------------------------------------------------------------------------


def warnings_section(wb, result, bundle, speeds):
    cal, ds = wb.calibration, wb.datasets
    items = []
    for key in DATASET_TYPES:
        source = str(ds.sources.get(key, ""))
        if "reconstructed" in source.lower():
            items.append(f"{_title(key)}: reconstructed, not measured ({source.removeprefix(DEFAULT_SOURCE).strip()}).")
    if "borrowed" in cal.provenance:
        items.append(f"Borrowed from the study: {cal.provenance['borrowed']}.")
    mismatch = machine_mismatch(cal, ds.machine)
    if mismatch:
        items.append(mismatch[0].upper() + mismatch[1:] + ".")
    if cal.overridden:
        items.append(f"Overridden by hand (not identified from the data): {', '.join(cal.overridden)}.")
    if wb.restored_from:
        items.append(f"The calibration was restored from {wb.restored_from}, not identified from these tables.")
    if wb.pending:
        items.append(f"Uploads waiting, not in use: {wb.pending}")
    items += [f"Unit check: {w['message']}." for w in wb.warnings]
    items += [f"Implausible Willans slope: {flag}." for flag in workbench.engine_flags(cal)]
    infeasible = int((~result.pairs["feasible"]).sum())
    if infeasible:
        items.append(f"{infeasible} field condition(s) are infeasible for the model.")
    env = calibrated_envelope(ds.field, cal)
    x_lo, x_hi = (100 * v for v in env.displacement_ratio)
    items.append(f"The field data calibrated engine speeds {env.engine_speed_rpm[0]:g}-{env.engine_speed_rpm[1]:g} rpm, "
                 f"displacements {x_lo:.0f}-{x_hi:.0f} %, pump pressures {env.pump_pressure_bar[0]:.4g}-"
                 f"{env.pump_pressure_bar[1]:.4g} bar and sprocket torques {env.sprocket_torque_nm[0]:.4g}-"
                 f"{env.sprocket_torque_nm[1]:.4g} N m; outside them the model extrapolates.")
    if bundle.extrapolated_full is not None:
        share = float((bundle.extrapolated_full & bundle.full.feasible).sum() / max(bundle.full.feasible.sum(), 1))
        opt = bundle.optimal_full
        outside = opt[opt["extrapolated"] & opt["feasible"]] if "extrapolated" in opt else opt.iloc[:0]
        items.append(f"{100 * share:.0f} % of the feasible full-system map lies outside that envelope (hatched on the "
                     f"maps); {len(outside)} of the {int(opt['feasible'].sum())} feasible fuel-optimal points too"
                     + (f" (travel speeds {outside['travel_speed_m_per_s'].min():.3g}-"
                        f"{outside['travel_speed_m_per_s'].max():.3g} m/s)." if len(outside) else "."))
    items.append(f"The HST tail: above {x_hi:.0f} % displacement the HST efficiency is the reference curve's shape, not "
                 f"identified from data; above {100 * HST_TAIL_START_RATIO:.0f} % that shape is an assumption (scenario "
                 "key [driving] hst_tail_drop_pct_per_10pct), and it decides where the driving-only optimum lies.")
    span, span_reason = ranges.map_range(cal)
    travel, _default = ranges.travel_speed_range(cal)
    items.append(f"Ranges of this machine: maps over {span_reason}; the HST reaches {travel[1]:.3g} m/s at the "
                 f"highest map speed.")
    blocks = [Items(tuple(items), warning=True)]
    try:
        tail = analysis.hst_tail_sensitivity(cal, speeds[-2:], (0.0, 2.5, 10.0), engine_speed_step_rpm=10.0)
    except InputError as exc:
        blocks.append(Text(f"HST tail sensitivity not available: {exc}"))
    else:
        blocks.append(table(tail, "Driving-only optimum for three assumed HST falls above "
                                  f"{100 * HST_TAIL_START_RATIO:.0f} % [% of the peak per 10 % displacement]",
                            ["hst_tail_drop_pct_per_10pct", "travel_speed_m_per_s", "engine_speed_rpm", "displacement_pct",
                             "fuel_rate_kg_per_h", "feasible"]))
    return Section("warnings", tuple(blocks))


def _version(package):
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def tool_version():
    """The installed package's version, or the checkout's (``pyproject.toml``) when run from one."""
    version = _version("collector-model")
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    if version == "not installed" and pyproject.is_file():
        return tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"] + " (from a checkout)"
    return version


def provenance_rows(wb, now):
    """``(what, value)`` rows: tool and library versions, calibration and data digests, date."""
    cal = wb.calibration
    rows = [("tool", f"collector-model {tool_version()}"),
            ("calibration digest", reporting.calibration_digest(cal)),
            ("calibration", calibration_text(wb)),
            ("data digest (SHA-256 of the tables' values and the machine)", wb.datasets.digest()),
            ("calibration's data digest", cal.data_digest or "n/a"),
            ("date", now.isoformat(timespec="seconds")),
            ("python", platform.python_version()),
            *((p, _version(p)) for p in ("numpy", "pandas", "scipy", "plotly"))]
    return [(k, cell(v)) for k, v in rows]


def provenance_section(wb, now=None):
    now = now or dt.datetime.now(dt.UTC)
    frame = pd.DataFrame(provenance_rows(wb, now), columns=["what", "value"])
    return Section("provenance", (table(frame, "Provenance"),
                                  Text("The figures are interactive: hover for values, drag to zoom, double-click to "
                                       "reset. The full tables are in the project's zip export and the pages' CSV "
                                       "downloads.")))

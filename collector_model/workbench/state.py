"""State and actions of the interactive workbench, free of any user-interface library.

A :class:`Workbench` is an immutable snapshot: the five input tables, the calibration identified
from them (with its intermediate results) and the calibration in use, which may carry manual
overrides or have been restored from a file. Every action returns a new snapshot or raises
:class:`~collector_model.errors.InputError`; the snapshot it started from is never modified, so a
bad upload leaves the current data and calibration exactly as they were.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import MISSING, dataclass, field, fields, replace

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.identify.calibration import (
    OVERRIDABLE,
    Calibration,
    CalibrationReport,
    calibrate,
    willans_flags,
    with_overrides,
)
from collector_model.identify.unit_checks import unit_warnings
from collector_model.inputs.dataset_types import UNIT_CHOICES
from collector_model.inputs.datasets import (
    DATASET_TYPES,
    DEFAULT_FUEL_DENSITY_KG_PER_L,
    LOADERS,
    CsvCells,
    Datasets,
    default_datasets,
    match_columns,
    read_csv_text,
    unit_to_ask,
)
from collector_model.inputs.spec import MachineSpec
from collector_model.inputs.units import column_units, header_unit, quantity_of, unit_from_header
from collector_model.model import engine
from collector_model.parameters import parameters
from collector_model.workbench import staging

#: Choices of :func:`~collector_model.identify.calibration.calibrate` offered to the user.
WILLANS_SOURCES = {
    "auto": "automatic (field samples when the field table has engine power)",
    "samples": "least squares on field samples (speed, engine power, fuel)",
    "engine-curves": "no-load line and full-load curve (article section 2.6)",
}
HYDRAULIC_ENGINE_POWER = {
    "given": "engine power column of the hydraulic tests",
    "fuel": "recomputed from fuel with the Willans line",
}

#: Overridable parameters: name -> (label, unit).
PARAMETER_LABELS = {
    "hydraulic_efficiency": ("Hydraulic efficiency eta_h", "-"),
    "hst_correction_factor": ("HST correction factor", "-"),
    "pump_volumetric_efficiency": ("Pump volumetric efficiency eta_v", "-"),
    "pump_pressure_bar": ("Representative pump pressure", "bar"),
    "sprocket_torque_nm": ("Representative sprocket torque", "N m"),
    "max_travel_speed_m_per_s": ("Travel speed at full displacement and reference speed", "m/s"),
    "no_load_intercept_kg_per_h": ("No-load fuel intercept Q_a(0)", "kg/h"),
    "no_load_slope_kg_per_h_per_krpm": ("No-load fuel slope", "kg/h per 1000 rpm"),
}

#: Validation targets published in the article (36 field conditions), quantity key -> (R2, MAPE %).
ARTICLE_TARGETS = {
    "hydraulic_power": (0.935, 2.69),
    "driving_power": (0.981, 4.18),
    "engine_power": (0.961, 2.38),
    "fuel_rate": (0.975, 1.79),
}


def datasets_token(datasets):
    """Fingerprint of the five tables and their sources (hex text), used as a cache key."""
    h = hashlib.sha256(datasets.digest().encode())
    for key in DATASET_TYPES:
        h.update(str(datasets.sources.get(key, "")).encode())
    return h.hexdigest()


@dataclass(frozen=True)
class Workbench:
    """One consistent state of the workbench.

    Attributes
    ----------
    datasets : Datasets
        Input tables in use.
    report : CalibrationReport
        Calibration identified from ``datasets`` with ``willans_source`` and
        ``hydraulic_engine_power``, with the tables it was identified from.
    calibration : Calibration
        Calibration in use: the identified one, with manual overrides, or restored from a file.
    willans_source, hydraulic_engine_power : str
        Calibration options (see :data:`WILLANS_SOURCES`, :data:`HYDRAULIC_ENGINE_POWER`).
    restored_from : str or None
        File name of the calibration JSON the calibration in use was restored from.
    token : str
        Fingerprint of ``datasets``.
    uploads : dict
        ``{key: staging.Upload}``: the files given so far (tables and machine), kept as given.
    uploads_in_use : dict
        The uploads ``datasets`` was read from.
    pending : str or None
        Why the uploads are not in use yet (the set read against its machine does not calibrate);
        None when ``datasets`` is the uploads' set.
    warnings : tuple of dict
        Tripped unit cross-checks of the data (:func:`~collector_model.identify.unit_checks.unit_warnings`).
    suspects : tuple of dict
        Cross-checks of the staged uploads that suspect a unit the user has not settled: ``{"key": table,
        "column", "unit": suspected, "read": unit read, "message"}``. They hold the uploads staged (``pending``)
        until :func:`settle_unit` reads the column in one of the two units.
    """

    datasets: Datasets
    report: CalibrationReport
    calibration: Calibration
    willans_source: str = "auto"
    hydraulic_engine_power: str = "given"
    restored_from: str | None = None
    token: str = ""
    uploads: dict = field(default_factory=dict)
    uploads_in_use: dict = field(default_factory=dict)
    pending: str | None = None
    warnings: tuple = ()
    suspects: tuple = ()

    @property
    def identified(self):
        """The calibration identified from the data, without overrides."""
        return self.report.calibration

    @property
    def calibration_json(self):
        """JSON text of the calibration in use (exact: loading it restores the same calibration)."""
        return self.calibration.to_json()


def build(datasets, willans_source="auto", hydraulic_engine_power="given", overrides=None):
    """Calibrate ``datasets`` and apply ``overrides`` (``{parameter: value}``); raises InputError."""
    try:
        report = calibrate(datasets, willans_source=willans_source, hydraulic_engine_power=hydraulic_engine_power)
    except InputError:
        raise
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise datasets.blamed(InputError(f"the model cannot be calibrated on these tables ({type(exc).__name__}: {exc})",
                                         expected="tables a calibration can be identified from")) from exc
    cal = with_overrides(report.calibration, **overrides) if overrides else report.calibration
    return Workbench(datasets, report, cal, willans_source, hydraulic_engine_power, None, datasets_token(datasets),
                     warnings=tuple(unit_warnings(datasets)))


def initial_workbench():
    """The embedded default dataset, calibrated."""
    return build(default_datasets())


def parameter_value(calibration, name):
    """Current value of an overridable parameter (see :data:`~collector_model.identify.plausibility.OVERRIDABLE`)."""
    if name == "hst_correction_factor":
        return float(calibration.hst.correction_factor)
    if name.startswith("no_load_"):
        return float(getattr(calibration.willans.no_load, name.removeprefix("no_load_")))
    return float(getattr(calibration, name))


def active_overrides(calibration):
    """``{parameter: value}`` of the parameters the calibration marks as overridden."""
    return {k: parameter_value(calibration, k) for k in calibration.overridden if k in OVERRIDABLE}


def _rebuild(wb, uploads, datasets=None):
    """Read ``uploads`` against their machine (unless ``datasets`` is that reading) and calibrate them (raises
    InputError); the new state in use."""
    datasets = staging.read_set(uploads) if datasets is None else datasets
    new = build(datasets, wb.willans_source, wb.hydraulic_engine_power, active_overrides(wb.calibration))
    return replace(new, uploads=uploads, uploads_in_use=uploads, pending=None, suspects=())


def stage(wb, uploads, read=None):
    """Read the whole set of ``uploads`` against its machine and recalibrate once it is consistent.

    Returns the new Workbench in use, or, when the set cannot be read or calibrated yet (for
    example the machine specification came before this machine's tables), ``wb`` with the uploads
    kept and :attr:`Workbench.pending` saying why: the data in use stay as they were. The reason is
    the staged set's own, read against the staged machine (never against the machine still in use),
    naming the one file whose numbers are inconsistent and the one it was checked against. ``read``: tables of
    ``uploads`` already read against that machine (see :func:`staging.read_set`).
    """
    try:
        uploads = staging.with_cells(uploads)
        datasets = staging.read_set(uploads, read)
        suspects = unit_suspects(datasets, uploads)
        if suspects:  # a unit explains the data better than the header's: the user settles it first
            return replace(wb, uploads=uploads, pending=suspects[0]["message"], suspects=suspects)
        return _rebuild(wb, uploads, datasets)
    except InputError as exc:
        return replace(wb, uploads=uploads, pending=str(exc), suspects=())


def unit_suspects(datasets, uploads):
    """The unit cross-checks of ``datasets`` that suspect another unit for a column of an upload not yet settled."""
    field = uploads.get("field")
    if field is None or field.frame is not None:
        return ()
    name = datasets.sources.get("field", field.name)
    suspects = []
    for w in unit_warnings(datasets):
        if not w.get("unit") or w["column"] in field.unit_overrides:
            continue
        against = w.get("against", "")
        # checked against the study's machine: the file may be of another machine, whose specification settles it
        hint = (" (the study's machine specification is in use: if the file is of another machine, upload its "
                "specification instead)") if against.startswith("default:") and "machine" not in uploads else ""
        suspects.append({"key": "field", "column": w["column"], "unit": w["unit"], "read": w["read"],
                         "message": f"file '{name}', column '{w['column']}': {w['message']}"
                                    + (f", checked against '{against}'" if against else "") + hint})
    return tuple(suspects)


def settle_unit(wb, key, column, unit):
    """Read ``column`` of the staged upload ``key`` in ``unit``, whatever its header says, and stage the set again.

    The choice is recorded with the upload (:attr:`staging.Upload.unit_overrides`); :func:`unsettle_unit`
    takes it back. Raises InputError for a unit the column does not have.
    """
    upload = wb.uploads.get(key)
    if upload is None:
        raise InputError(f"no {key} upload to read {column} of", column=column, expected="an uploaded table")
    if unit not in column_units(column):
        raise InputError(f"unknown unit '{unit}'", file=upload.name, column=column,
                         expected=f"one of {', '.join(column_units(column))}")
    return stage(wb, {**wb.uploads, key: replace(upload, unit_overrides={**upload.unit_overrides, column: unit})})


def quantity_words(column):
    """A canonical column's quantity in words, without its unit (``pump_pressure_bar`` -> ``pump pressure``)."""
    stem = unit_from_header(column, quantity_of(column))[0] if quantity_of(column) else column
    return stem.replace("_", " ")


def unsettle_unit(wb, key, column):
    """Undo :func:`settle_unit`: the column is read by its header again (and suspected again where it was)."""
    upload = wb.uploads[key]
    overrides = {k: v for k, v in upload.unit_overrides.items() if k != column}
    return stage(wb, {**wb.uploads, key: replace(upload, unit_overrides=overrides)})


def discard_pending(wb):
    """Drop the uploads that are not in use (back to the uploads of the data in use)."""
    return replace(wb, uploads=wb.uploads_in_use, pending=None, suspects=())


@dataclass(frozen=True)
class UploadPreview:
    """What a user sees of an uploaded CSV before it is applied.

    Attributes
    ----------
    raw : pandas.DataFrame
        Cells as read.
    name : str
        File name.
    mapping : dict
        Automatic ``{canonical column: header}`` matching.
    """

    raw: pd.DataFrame
    name: str
    mapping: dict

    @property
    def cells(self):
        """The cells as :class:`~collector_model.inputs.datasets.CsvCells`, for :func:`apply_upload`."""
        return CsvCells(self.raw, self.name)


def unit_options(key, mapping):
    """Unit choices the Data page offers for a mapping: ``[(canonical, unit labels, unit in the header or None)]``.

    Every column of :data:`~collector_model.inputs.dataset_types.UNIT_CHOICES`, and every mapped column whose
    header names a unit (``Pressure (MPa)``), so that the choice starts at the header's unit.
    """
    out = []
    for col in DATASET_TYPES[key].columns:
        labels = tuple(column_units(col.name))
        written = header_unit(col.name, mapping.get(col.name) or "") if col.numeric else None
        if len(labels) > 1 and (col.name in UNIT_CHOICES or written is not None
                                or unit_to_ask(col.name, mapping.get(col.name))):
            out.append((col.name, labels, written))
    return out


def unit_choice_options(column, header, labels):
    """``(options, index)`` of a unit selectbox: a header that leaves the unit open starts at "(choose)"."""
    labels = list(labels)
    written = header_unit(column, header or "")
    if unit_to_ask(column, header):
        return [UNIT_TO_CHOOSE, *labels], 0
    return labels, labels.index(written) if written in labels else 0


#: The first option of a unit left open (nothing is read until the user picks a unit).
UNIT_TO_CHOOSE = "(choose: not in the header)"


def is_volumetric(column, unit):
    """Whether ``unit`` of ``column`` is a fuel volume rate (its conversion needs the fuel density)."""
    u = column_units(column).get(unit)
    return bool(u and u.volumetric)


def preview_upload(data, name, key):
    """Read an uploaded CSV (bytes) of dataset type ``key`` and match its columns; raises InputError."""
    dtype = DATASET_TYPES[key]
    raw, name = read_csv_text(bytes(data), name)
    return UploadPreview(raw, name, match_columns(raw.columns, dtype))


def apply_upload(wb, key, data, name, column_map=None, units=None, fuel_density_kg_per_l=DEFAULT_FUEL_DENSITY_KG_PER_L,
                 cells=None):
    """Stage an uploaded CSV (bytes) as table ``key`` and recalibrate once the set is consistent (:func:`stage`).

    Manual overrides in force are kept. Raises InputError (naming file, column and row) when the
    file cannot be read against the machine of the uploads, leaving ``wb`` as it was. ``cells``: the file's
    cells as :func:`preview_upload` read them (:attr:`UploadPreview.cells`); the file is parsed here otherwise,
    once, whatever the readings that follow (:attr:`staging.Upload.cells`).
    """
    if key not in LOADERS:
        raise InputError(f"unknown dataset type '{key}'", expected=f"one of {', '.join(LOADERS)}")
    upload = staging.Upload(key, name, bytes(data), dict(column_map or {}), dict(units or {}), fuel_density_kg_per_l,
                            cells=cells)
    [upload] = staging.with_cells({key: upload}).values()
    frame = staging.read_upload(upload, staging.read_machine(wb.uploads))  # a bad file is refused, not staged
    return stage(wb, {**wb.uploads, key: upload}, read={key: frame})


def apply_machine_spec(wb, data, name):
    """Stage a machine specification TOML (bytes): the tables are read again against it (:func:`stage`).

    Raises InputError when the specification cannot be read, leaving ``wb`` as it was.
    """
    MachineSpec.from_toml(bytes(data), name)
    return stage(wb, {**wb.uploads, "machine": staging.Upload("machine", name, bytes(data))})


def apply_table(wb, key, frame, source):
    """Use an already validated DataFrame as table ``key`` and recalibrate now (raises InputError, ``wb`` untouched)."""
    try:
        return _rebuild(wb, {**wb.uploads_in_use, key: staging.Upload(key, source, frame=frame)})
    except InputError as exc:
        if exc.file:
            raise
        raise InputError(exc.message, file=source, column=exc.column, row=exc.row, expected=exc.expected) from None


def restore_default(wb, key):
    """Put the embedded default table (or, for ``"machine"``, specification) back and recalibrate (:func:`stage`)."""
    return stage(wb, {k: v for k, v in wb.uploads.items() if k != key})


def set_options(wb, willans_source, hydraulic_engine_power):
    """Recalibrate with other calibration options (raises InputError, e.g. for eta_h above 1)."""
    if willans_source not in WILLANS_SOURCES or hydraulic_engine_power not in HYDRAULIC_ENGINE_POWER:
        raise InputError(f"unknown calibration options {willans_source!r}, {hydraulic_engine_power!r}",
                         expected=f"Willans source in {', '.join(WILLANS_SOURCES)}; "
                                  f"hydraulic engine power in {', '.join(HYDRAULIC_ENGINE_POWER)}")
    new = build(wb.datasets, willans_source, hydraulic_engine_power, active_overrides(wb.calibration))
    return replace(new, uploads=wb.uploads, uploads_in_use=wb.uploads_in_use, pending=wb.pending)


def set_overrides(wb, values, rel_tol=1e-9):
    """Apply hand-set parameter values; values equal to the current ones are ignored (raises InputError)."""
    changed = {k: float(v) for k, v in values.items()
               if not math.isclose(float(v), parameter_value(wb.calibration, k), rel_tol=rel_tol, abs_tol=0.0)}
    if not changed:
        return wb
    return replace(wb, calibration=with_overrides(wb.calibration, **changed))


def reset_overrides(wb):
    """Back to the calibration identified from the current data (drops overrides and restored files)."""
    return replace(wb, calibration=wb.identified, restored_from=None)


def restore_calibration(wb, text, name="calibration.json"):
    """Use a calibration saved as JSON (text or bytes) exactly as saved; raises InputError when unreadable."""
    if isinstance(text, (bytes, bytearray)):
        try:
            text = bytes(text).decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InputError("the file is not UTF-8 text", file=name, expected="a calibration saved by this tool") from None
    cal = Calibration.from_json(text, name)
    return replace(wb, calibration=cal, restored_from=name)


def parameter_table(wb):
    """Overridable parameters: value in use, identified value, unit, whether overridden, provenance."""
    cal, ident = wb.calibration, wb.identified
    rows = []
    for name in OVERRIDABLE:
        label, unit = PARAMETER_LABELS[name]
        prov_key = "hst" if name == "hst_correction_factor" else "willans" if name.startswith("no_load_") else name
        rows.append({
            "parameter": name, "description": label, "unit": unit, "value": parameter_value(cal, name),
            "identified_value": parameter_value(ident, name), "overridden": name in cal.overridden,
            "provenance": cal.provenance.get(name) or cal.provenance.get(prov_key, "machine specification"),
        })
    return pd.DataFrame(rows)


def machine_table(machine):
    """The machine constants the model uses, one row each with its unit."""
    values = {name: getattr(machine, name) for name in parameters(MachineSpec)}
    return pd.DataFrame([{"constant": name, "description": p.label, "value": np.nan if values[name] is None else values[name],
                          "unit": p.unit, "given": values[name] is not None} for name, p in parameters(MachineSpec).items()])


def machine_fields():
    """Editor rows of the machine specification: ``(field, label with unit, min, max, required, help)``,
    from the fields' metadata (exclusive lower bounds nudged inside)."""
    rows = []
    for f in fields(MachineSpec):
        p = f.metadata["parameter"]
        low, high, inclusive = p.bounds
        rows.append((f.name, p.labelled, float(low) if inclusive else float(low) + 1e-3, float(high),
                     f.default is MISSING, p.help or f"[{p.key[0]}] {p.key[1]} in the TOML file"))
    return rows


def apply_machine_values(wb, values, name="specification edited on the Data page"):
    """Stage a machine specification from editor values ``{field: number or None}`` (raises InputError)."""
    spec = MachineSpec.from_values({k: v for k, v in values.items() if v is not None}, name)
    return apply_machine_spec(wb, spec.to_toml().encode("utf-8"), name)


def slope_coefficient_unit(i):
    """Unit of the Willans slope's coefficient of ``(N / 1000 rpm)^i``."""
    return ("kg/kWh", "kg/kWh per 1000 rpm")[i] if i < 2 else f"kg/kWh per (1000 rpm)^{i}"


def calibration_summary(cal):
    """Every scalar of a calibration with its unit, one row each (for display and CSV export)."""
    w = cal.willans
    rows = [
        ("No-load intercept Q_a(0)", w.no_load.intercept_kg_per_h, "kg/h"),
        ("No-load slope", w.no_load.slope_kg_per_h_per_krpm, "kg/h per 1000 rpm"),
        *[(f"Willans slope coefficient b{i} (N in 1000 rpm)", c, slope_coefficient_unit(i))
          for i, c in enumerate(w.slope_coeffs_kg_per_kwh)],
        ("Willans fit RMS", w.rmse, "kg/h"),
        ("Willans fit R2", w.r2, "-"),
        ("Hydraulic efficiency eta_h", cal.hydraulic_efficiency, "-"),
        ("Hydraulic efficiency spread (std)", cal.hydraulic_efficiency_std, "-"),
        ("Pump volumetric efficiency eta_v", cal.pump_volumetric_efficiency, "-"),
        ("Pump displacement", cal.pump_displacement_cc_per_rev, "cm3/rev"),
        ("Pump speed ratio", cal.pump_speed_ratio, "-"),
        ("Representative pump pressure", cal.pump_pressure_bar, "bar"),
        ("Representative sprocket torque", cal.sprocket_torque_nm, "N m"),
        ("HST correction factor", cal.hst.correction_factor, "-"),
        ("HST fit R2", cal.hst_fit_r2, "-"),
        ("HST fit RMSE", cal.hst_fit_rmse, "-"),
        ("Max travel speed (full displacement, reference speed)", cal.max_travel_speed_m_per_s, "m/s"),
        ("Reference engine speed", cal.reference_engine_speed_rpm, "rpm"),
        ("Sprocket pitch diameter", cal.sprocket_pitch_diameter_mm, "mm"),
        ("Fuel lower heating value", cal.lower_heating_value_mj_per_kg, "MJ/kg"),
    ]
    return pd.DataFrame([{"quantity": q, "value": float(v), "unit": u} for q, v, u in rows])


#: Short words for a Willans line's source, readable in a metric at the default width.
WILLANS_SOURCE_WORDS = {"samples": "samples", "full-load curve": "full load"}


def willans_source_words(willans):
    """A Willans line's source in one or two words (``full load`` for the full-load curve), "n/a" without one."""
    return WILLANS_SOURCE_WORDS.get(willans.source, willans.source or "n/a")


def hst_field_span_pct(report):
    """Lowest and highest HST displacement of the field points the correction factor was fitted on [%]."""
    x = 100.0 * np.asarray(report.hst_points["displacement_ratio"], dtype=float)
    return float(np.nanmin(x)), float(np.nanmax(x))


def number_text(value, spec):
    """``value`` formatted by ``spec``, or "n/a" where it is undefined (NaN)."""
    return "n/a" if not math.isfinite(value) else format(value, spec)


def provenance_table(cal):
    """Where each part of a calibration came from, with manual overrides marked."""
    rows = [{"parameter": k, "provenance": v, "overridden": k in cal.overridden} for k, v in cal.provenance.items()]
    return pd.DataFrame(rows, columns=["parameter", "provenance", "overridden"])


def engine_flags(cal):
    """Plausibility warnings on the Willans slope of a calibration over its full-load speed range."""
    return willans_flags(cal.willans, np.asarray(cal.full_load.engine_speed_rpm), cal.lower_heating_value_mj_per_kg)


def engine_table(cal):
    """Engine model at the full-load table speeds: full-load curve, Willans slope and intercept, efficiency."""
    n = np.asarray(cal.full_load.engine_speed_rpm, dtype=float)
    b = engine.willans_slope(n, cal.willans)
    return pd.DataFrame({
        "engine_speed_rpm": n,
        "full_load_torque_nm": np.asarray(cal.full_load.torque_nm, dtype=float),
        "full_load_power_kw": engine.full_load_power(n, cal.full_load),
        "full_load_bsfc_g_per_kwh": np.asarray(cal.full_load.bsfc_g_per_kwh, dtype=float),
        "willans_slope_kg_per_kwh": b,
        "willans_slope_from_full_load_kg_per_kwh": engine.willans_slope_from_full_load(n, cal.full_load,
                                                                                        cal.willans.no_load),
        "no_load_fuel_kg_per_h": engine.no_load_fuel_rate(n, cal.willans.no_load),
        "implied_efficiency": engine.indicated_efficiency(b, cal.lower_heating_value_mj_per_kg),
        "slope_plausible": ~engine.implausible_willans_slope(b),
    })


__all__ = [
    "ARTICLE_TARGETS",
    "HYDRAULIC_ENGINE_POWER",
    "PARAMETER_LABELS",
    "UploadPreview",
    "WILLANS_SOURCES",
    "Workbench",
    "active_overrides",
    "apply_machine_values",
    "apply_table",
    "apply_upload",
    "machine_fields",
    "build",
    "calibration_summary",
    "engine_flags",
    "engine_table",
    "initial_workbench",
    "parameter_table",
    "quantity_words",
    "unit_choice_options",
    "unit_to_ask",
    "parameter_value",
    "preview_upload",
    "provenance_table",
    "reset_overrides",
    "restore_calibration",
    "restore_default",
    "set_options",
    "set_overrides",
    "settle_unit",
    "unit_suspects",
    "unsettle_unit",
]

"""Calibration: every identified parameter of the collector model, with provenance, as plain JSON."""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.errors import ImplausibleCalibrationError, InputError, is_finite_number
from collector_model.files import read_regular_bytes, write_file
from collector_model.identify.plausibility import OVERRIDABLE, check_calibration
from collector_model.identify.steps import FIELD_COLUMNS, HYDRAULIC_COLUMNS, identify, measured_columns
from collector_model.inputs.datasets import Datasets, default_datasets
from collector_model.inputs.documents import parse_json
from collector_model.inputs.spec import MachineSpec
from collector_model.metrics import UndefinedEqual, undefined_to_null
from collector_model.model import driving, engine

SCHEMA_VERSION = 3
#: Keys added by schema version 2: a version-1 file without them loads with no machine and no digest.
_SINCE_VERSION_2 = {"machine", "data_digest"}


def _willans_from_dict(w, version):
    """The Willans line of a calibration document; files before schema version 3 named its fit statistics
    ``fit_r2`` and ``fit_rms_kg_per_h``, kept no sample count and no rmse of the no-load line."""
    undefined = lambda v: math.nan if v is None else v  # noqa: E731  (null in JSON is NaN in Python)
    r2, rmse = (w["fit_r2"], w["fit_rms_kg_per_h"]) if version < 3 else (w["r2"], w["rmse"])
    n = w.get("n", 0) if version < 3 else w["n"]
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise TypeError("willans.n is not a sample count")
    no_load = {**w["no_load"], "r2": undefined(w["no_load"].get("r2")), "rmse": undefined(w["no_load"].get("rmse"))}
    return engine.WillansLine(engine.NoLoadFuelLine(**no_load), tuple(w["slope_coeffs_kg_per_kwh"]), undefined(r2),
                              undefined(rmse), n, w["source"])


@dataclass(frozen=True, eq=False)
class Calibration(UndefinedEqual):
    """Identified parameters of the collector model.

    Attributes
    ----------
    willans : engine.WillansLine
        Engine fuel model.
    full_load : engine.FullLoadCurve
        Full-load torque and BSFC.
    hst : driving.HstEfficiencyCurve
        Reference HST efficiency and its fitted correction factor.
    pump_displacement_cc_per_rev : float
        [cm3/rev]
    pump_speed_ratio : float
        Pump speed / engine speed [-].
    pump_volumetric_efficiency : float
        [-], fitted from field flows.
    hydraulic_efficiency : float
        Net hydraulic efficiency ``eta_h`` [-].
    hydraulic_efficiency_std : float
        Spread of ``eta_h`` over the hydraulic tests [-].
    pump_pressure_bar : float
        Representative working pressure [bar] (field mean).
    sprocket_torque_nm : float
        Representative total sprocket torque [N m] (field mean).
    max_travel_speed_m_per_s : float
        Travel speed at full displacement and reference speed [m/s].
    reference_engine_speed_rpm : float
        [rpm]
    sprocket_pitch_diameter_mm : float
        [mm]
    lower_heating_value_mj_per_kg : float
        Fuel LHV used for implied efficiencies [MJ/kg].
    hst_fit_r2 : float
        R2 of the scaled HST curve on the field points [-]; NaN where undefined (null in JSON).
    hst_fit_rmse : float
        [-]
    provenance : dict
        Where each parameter came from (parameter -> text).
    overridden : tuple of str
        Parameters set by hand, not identified.
    machine : MachineSpec or None
        The machine specification the calibration was identified with (None in files older than version 2).
    data_digest : str
        :meth:`~collector_model.inputs.datasets.Datasets.digest` of the data it was identified from.
    schema_version : int
    """

    willans: engine.WillansLine
    full_load: engine.FullLoadCurve
    hst: driving.HstEfficiencyCurve
    pump_displacement_cc_per_rev: float
    pump_speed_ratio: float
    pump_volumetric_efficiency: float
    hydraulic_efficiency: float
    hydraulic_efficiency_std: float
    pump_pressure_bar: float
    sprocket_torque_nm: float
    max_travel_speed_m_per_s: float
    reference_engine_speed_rpm: float
    sprocket_pitch_diameter_mm: float
    lower_heating_value_mj_per_kg: float = engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG
    hst_fit_r2: float = math.nan
    hst_fit_rmse: float = math.nan
    provenance: dict = field(default_factory=dict)
    overridden: tuple = ()
    machine: MachineSpec | None = None
    data_digest: str = ""
    schema_version: int = SCHEMA_VERSION

    def to_dict(self):
        d = asdict(self)
        d["overridden"] = list(self.overridden)
        return d

    def to_json(self):
        """JSON text; floats are written with repr precision, so loading restores them exactly; NaN as null."""
        return self._json

    @functools.cached_property
    def _json(self):
        # written once per calibration (it is frozen): a dashboard run asks for it a dozen times, as a cache key
        return json.dumps(undefined_to_null(self.to_dict()), indent=2, allow_nan=False)

    def __getstate__(self):
        state = dict(self.__dict__)
        state.pop("_json", None)  # a pickle holds the fields only
        return state

    def save(self, path):
        """Write the calibration to a JSON file."""
        write_file(path, self.to_json())

    @classmethod
    def from_json(cls, text, name="calibration.json"):
        """Rebuild a calibration from :meth:`to_json` text; bad or foreign content raises InputError."""
        return cls.from_dict(parse_json(text, name, "a calibration saved by this tool"), name)

    @classmethod
    def load(cls, path):
        """Read a calibration JSON file."""
        try:
            text = read_regular_bytes(path, Path(path).name).decode("utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read the file: {exc}", file=Path(path).name) from None
        return cls.from_json(text, Path(path).name)

    @classmethod
    def from_dict(cls, doc, name="calibration.json"):
        if not isinstance(doc, dict):
            raise InputError("top level is not an object", file=name, expected="a calibration saved by this tool")
        version = doc.get("schema_version")
        if not isinstance(version, int) or isinstance(version, bool):
            raise InputError("schema_version is missing or not an integer", file=name,
                             column="schema_version", expected=f"schema_version = {SCHEMA_VERSION}")
        if version > SCHEMA_VERSION:
            raise InputError(f"schema version {version} is newer than this tool reads", file=name,
                             column="schema_version",
                             expected=f"schema version {SCHEMA_VERSION} or older; update the tool to load it")
        expected = {f.name for f in fields(cls)}
        missing, unknown = expected - doc.keys() - (_SINCE_VERSION_2 if version < 2 else set()), doc.keys() - expected
        if missing or unknown:
            raise InputError(
                "calibration " + "; ".join(filter(None, [
                    f"lacks {', '.join(sorted(missing))}" if missing else "",
                    f"has unknown keys {', '.join(sorted(unknown))}" if unknown else ""])),
                file=name, expected="a calibration saved by this tool")
        undefined = lambda v: math.nan if v is None else v  # noqa: E731  (null in JSON is NaN in Python)
        try:
            values = dict(doc, hst_fit_r2=undefined(doc["hst_fit_r2"]), hst_fit_rmse=undefined(doc["hst_fit_rmse"]))
            values["willans"] = _willans_from_dict(doc["willans"], version)
            values["schema_version"] = SCHEMA_VERSION  # read in the current form, so saved again in it
            values["full_load"] = engine.FullLoadCurve(**{k: tuple(v) for k, v in doc["full_load"].items()})
            h = doc["hst"]
            values["hst"] = driving.HstEfficiencyCurve(tuple(h["displacement_ratio"]), tuple(h["reference_efficiency"]),
                                                       h["correction_factor"])
            if not isinstance(doc["overridden"], list):
                raise TypeError("overridden is not a list")
            values["overridden"] = tuple(doc["overridden"])
            if values.get("machine") is not None:
                values["machine"] = MachineSpec.from_values(values["machine"], name, lambda k: f"machine.{k}")
            if not isinstance(values.get("data_digest", ""), str):
                raise TypeError("data_digest is not a text")
            if not isinstance(doc["provenance"], dict):
                raise TypeError("provenance is not an object")
        except InputError as exc:
            raise InputError(exc.message, file=name, column=exc.column, row=exc.row, expected=exc.expected) from None
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"malformed calibration ({type(exc).__name__}: {exc})", file=name,
                             expected="a calibration saved by this tool") from None
        w, hst = values["willans"], values["hst"]
        numbers = {f.name: values[f.name] for f in fields(cls) if f.type.startswith("float")}
        numbers.update({"willans.no_load.intercept_kg_per_h": w.no_load.intercept_kg_per_h,
                        "willans.no_load.slope_kg_per_h_per_krpm": w.no_load.slope_kg_per_h_per_krpm,
                        "hst.correction_factor": hst.correction_factor, "willans.rmse": w.rmse, "willans.r2": w.r2,
                        "willans.no_load.r2": w.no_load.r2, "willans.no_load.rmse": w.no_load.rmse})
        optional = {"hst_fit_r2", "hst_fit_rmse", "willans.rmse", "willans.r2", "willans.no_load.r2",
                    "willans.no_load.rmse"}
        for key, v in numbers.items():
            if key in optional and isinstance(v, float) and math.isnan(v):
                continue
            if not is_finite_number(v):
                raise InputError(f"'{key}' must be a finite number, got {v!r}", file=name, column=key)
        lists = {"willans.slope_coeffs_kg_per_kwh": w.slope_coeffs_kg_per_kwh, "hst.displacement_ratio":
                 hst.displacement_ratio, "hst.reference_efficiency": hst.reference_efficiency,
                 **{f"full_load.{k}": v for k, v in values["full_load"].__dict__.items()}}
        for key, coeffs in lists.items():
            if not coeffs or not all(is_finite_number(c) for c in coeffs):
                raise InputError(f"'{key}' must be a list of finite numbers", file=name, column=key)
        return check_calibration(cls(**values), name)


def with_overrides(calibration, **values):
    """A copy of ``calibration`` with parameters set by hand, marked as overridden.

    Parameters
    ----------
    calibration : Calibration
    **values : float
        Any of :data:`OVERRIDABLE`.
    """
    unknown = set(values) - set(OVERRIDABLE)
    if unknown:
        raise InputError(f"cannot override {', '.join(sorted(unknown))}", expected=f"one of {', '.join(OVERRIDABLE)}")
    changes, cal = {}, calibration
    for key, v in values.items():
        if not is_finite_number(v) or v <= 0:
            raise InputError(f"override {key} = {v!r} is not a positive number", column=key)
        if key in ("hydraulic_efficiency", "pump_volumetric_efficiency") and v > 1:
            raise InputError(f"override {key} = {v} is an efficiency above 1", column=key, expected="0 < value <= 1")
        if key == "hst_correction_factor":
            cal = replace(cal, hst=replace(cal.hst, correction_factor=float(v)))
        elif key.startswith("no_load_"):
            field_name = key.removeprefix("no_load_")
            cal = replace(cal, willans=replace(cal.willans, no_load=replace(cal.willans.no_load, **{field_name: float(v)})))
        else:
            changes[key] = float(v)
    prov = {**calibration.provenance, **{k: "manual override" for k in values}}
    overridden = tuple(dict.fromkeys((*calibration.overridden, *values)))
    return check_calibration(replace(cal, **changes, provenance=prov, overridden=overridden))


@dataclass(frozen=True)
class CalibrationReport:
    """A calibration with the intermediate results it was identified from.

    Attributes
    ----------
    calibration : Calibration
    hydraulic_tests : pandas.DataFrame
        Each hydraulic-only test with its engine power and ``eta_h``.
    hst_points : pandas.DataFrame
        Field points: displacement ratio, field efficiency, scaled curve, residual.
    willans_flags : list of str
        Plausibility warnings on the Willans slope.
    """

    calibration: Calibration
    hydraulic_tests: pd.DataFrame
    hst_points: pd.DataFrame
    willans_flags: list


def willans_flags(willans, speeds_rpm, lower_heating_value_mj_per_kg=engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG):
    """Plain-language warnings where the Willans slope is implausible over ``speeds_rpm`` [rpm].

    Parameters
    ----------
    willans : WillansLine
    speeds_rpm : array_like
        Engine speeds at which the slope is checked [rpm].
    lower_heating_value_mj_per_kg : float, default 42.7
        Fuel lower heating value [MJ/kg], for the implied marginal efficiency.
    """
    b = engine.willans_slope(speeds_rpm, willans)
    bad = engine.implausible_willans_slope(b)
    if not np.any(bad):
        return []
    lo, hi = engine.PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH
    eff = engine.indicated_efficiency(b[bad], lower_heating_value_mj_per_kg)
    return [f"Willans slope {b[bad].min():.3f}-{b[bad].max():.3f} kg/kWh at "
            f"{np.min(np.asarray(speeds_rpm)[bad]):.0f}-{np.max(np.asarray(speeds_rpm)[bad]):.0f} rpm lies outside "
            f"{lo}-{hi} kg/kWh (implied marginal efficiency {eff.min():.2f}-{eff.max():.2f})"]


def calibrate(datasets=None, spec=None, willans_source="auto", hydraulic_engine_power="given", slope_degree=2):
    """Identify every model parameter from the datasets.

    Parameters
    ----------
    datasets : Datasets, optional
        Input tables; the embedded default when omitted.
    spec : MachineSpec, optional
        Machine constants; those of ``datasets`` when omitted.
    willans_source : {"auto", "samples", "engine-curves"}
        ``samples`` fits the Willans line to the field table's (speed, engine power, fuel);
        ``engine-curves`` builds it from the no-load samples and the full-load curve (article
        section 2.6); ``auto`` uses samples when the field table has an engine power column.
    hydraulic_engine_power : {"given", "fuel"}
        Engine power of the hydraulic-only tests: the table's column (``given``, falling back to
        fuel when absent) or recomputed from fuel with the Willans line (``fuel``).
    slope_degree : int, default 2
        Polynomial degree of the Willans slope in engine speed.

    Returns
    -------
    CalibrationReport

    Raises
    ------
    ImplausibleCalibrationError
        Where the identified calibration fails :func:`~collector_model.identify.plausibility.check_calibration`
        (the same check a restored file passes), naming the tables the failing parameter came from.
    """
    ds = datasets if datasets is not None else default_datasets()
    spec = spec or ds.machine
    if willans_source not in ("auto", "samples", "engine-curves"):
        raise InputError(f"unknown Willans source '{willans_source}'", expected="auto, samples or engine-curves")
    if hydraulic_engine_power not in ("given", "fuel"):
        raise InputError(f"unknown hydraulic engine power source '{hydraulic_engine_power}'", expected="given or fuel")
    try:
        return _calibrate(ds, spec, willans_source, hydraulic_engine_power, slope_degree)
    except InputError as exc:
        raise ds.blamed(exc) from None


def _calibrate(ds, spec, willans_source, hydraulic_engine_power, slope_degree):
    f, src = ds.field, ds.sources
    use_samples = willans_source == "samples" or (willans_source == "auto" and "engine_power_kw" in f)
    if use_samples and "engine_power_kw" not in f:
        raise InputError("the Willans line from samples needs an engine power column",
                         file=src.get("field"), column="engine_power_kw", expected="engine_power_kw [kW]")
    full_load = engine.FullLoadCurve.from_frame(ds.full_load)
    reference = driving.HstEfficiencyCurve(tuple(float(v) for v in ds.hst_reference["displacement_ratio"]),
                                           tuple(float(v) for v in ds.hst_reference["efficiency"]))
    no_load = measured_columns(ds.no_load, ("engine_speed_rpm", "fuel_rate_kg_per_h")) if not use_samples else {}
    steps = identify(measured_columns(f, FIELD_COLUMNS), measured_columns(ds.hydraulic, HYDRAULIC_COLUMNS), no_load,
                     full_load, reference, spec, src, use_samples, hydraulic_engine_power, slope_degree)
    report = _report(steps, ds, spec, full_load, reference)
    _check_identified(report.calibration, ds, use_samples)
    return report


#: Dataset slots each identified parameter is computed from, by the first part of its key.
_IDENTIFIED_FROM = {"willans": ("field",), "hst": ("field", "hst_reference"), "hydraulic_efficiency": ("hydraulic",),
                    "hydraulic_efficiency_std": ("hydraulic",), "pump_volumetric_efficiency": ("field",),
                    "pump_pressure_bar": ("field",), "sprocket_torque_nm": ("field",), "full_load": ("full_load",),
                    "reference_engine_speed_rpm": ("full_load", "machine")}


def _check_identified(cal, ds, use_samples):
    """Refuse an identified calibration that fails the plausibility check, naming the tables it came from."""
    try:
        check_calibration(cal)
    except InputError as exc:
        part = (exc.column or "").split(".")[0]
        slots = _IDENTIFIED_FROM.get(part, ("machine",))
        if part == "willans" and not use_samples:
            slots = ("no_load", "full_load")
        files = ", ".join(dict.fromkeys(str(ds.sources.get(s, s)) for s in slots))
        raise ImplausibleCalibrationError(
            f"the calibration identified from these tables is not physically plausible: {exc.message}",
            file=files, column=exc.column,
            expected=f"{exc.expected}; check the measured columns this parameter is identified from") from None


def _report(steps, ds, spec, full_load, reference):
    """The calibration and its tables from the identification steps."""
    willans, eta_h, hst_fit = steps.willans.value, steps.hydraulic_efficiency.value, steps.hst.value
    hst = replace(reference, correction_factor=hst_fit.correction_factor)
    x = steps.hst.data["displacement_ratio"]
    hst_points = pd.DataFrame({
        "field": ds.field["field"].to_numpy(), "engine_speed_rpm": ds.field["engine_speed_rpm"].to_numpy(dtype=float),
        "displacement_ratio": x, "field_efficiency": steps.hst.data["field_efficiency"],
        "scaled_curve_efficiency": np.asarray(hst(x)), "residual": np.asarray(hst_fit.residuals)})
    hyd_table = ds.hydraulic.assign(engine_power_used_kw=steps.hydraulic_efficiency.data["engine_power_used_kw"],
                                    hydraulic_efficiency=np.asarray(eta_h.per_test))
    provenance = {
        "willans": steps.willans.provenance,
        "full_load": f"{ds.sources.get('full_load', 'full-load curve')}",
        **{name: getattr(steps, name).provenance for name in ("hst", "pump_volumetric_efficiency", "hydraulic_efficiency",
                                                              "pump_pressure_bar", "sprocket_torque_nm")},
        "machine": f"machine specification {ds.sources.get('machine', '')}".strip(),
    }
    borrowed = ds.borrowed_tables()
    if borrowed:
        provenance["borrowed"] = f"the study's {', '.join(borrowed)}, not this machine's"
    cal = Calibration(
        willans=willans, full_load=full_load, hst=hst,
        pump_displacement_cc_per_rev=spec.pump_displacement_cc_per_rev, pump_speed_ratio=spec.pump_speed_ratio,
        pump_volumetric_efficiency=steps.pump_volumetric_efficiency.value.volumetric_efficiency, hydraulic_efficiency=eta_h.mean,
        hydraulic_efficiency_std=eta_h.std, pump_pressure_bar=steps.pump_pressure_bar.value,
        sprocket_torque_nm=steps.sprocket_torque_nm.value,
        max_travel_speed_m_per_s=spec.max_travel_speed_m_per_s, reference_engine_speed_rpm=spec.reference_engine_speed_rpm,
        sprocket_pitch_diameter_mm=spec.sprocket_pitch_diameter_mm,
        hst_fit_r2=hst_fit.r2, hst_fit_rmse=hst_fit.rmse, provenance=provenance, machine=spec, data_digest=ds.digest(),
    )
    return CalibrationReport(cal, hyd_table, hst_points, willans_flags(willans, full_load.engine_speed_rpm))


def default_calibration():
    """Calibration of the embedded default dataset."""
    return calibrate(default_datasets()).calibration


__all__ = ["OVERRIDABLE", "Calibration", "CalibrationReport", "calibrate", "default_calibration", "willans_flags",
           "with_overrides", "Datasets"]

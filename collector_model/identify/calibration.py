"""Calibration: every identified parameter of the collector model, with provenance, as plain JSON."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.errors import InputError, is_finite_number
from collector_model.identify.plausibility import check_calibration
from collector_model.inputs.datasets import Datasets, default_datasets
from collector_model.inputs.documents import parse_json
from collector_model.model import driving, engine, hydraulics

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Calibration:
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
    hst_fit_r2 : float or None
        R2 of the scaled HST curve on the field points [-].
    hst_fit_rmse : float or None
        [-]
    provenance : dict
        Where each parameter came from (parameter -> text).
    overridden : tuple of str
        Parameters set by hand, not identified.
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
    hst_fit_r2: float | None = None
    hst_fit_rmse: float | None = None
    provenance: dict = field(default_factory=dict)
    overridden: tuple = ()
    schema_version: int = SCHEMA_VERSION

    def to_dict(self):
        d = asdict(self)
        d["overridden"] = list(self.overridden)
        return d

    def to_json(self):
        """JSON text; floats are written with repr precision, so loading restores them exactly."""
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)

    def save(self, path):
        """Write the calibration to a JSON file."""
        Path(path).write_text(self.to_json(), encoding="utf-8")

    @classmethod
    def from_json(cls, text, name="calibration.json"):
        """Rebuild a calibration from :meth:`to_json` text; bad or foreign content raises InputError."""
        return cls.from_dict(parse_json(text, name, "a calibration saved by this tool"), name)

    @classmethod
    def load(cls, path):
        """Read a calibration JSON file."""
        try:
            text = Path(path).read_text(encoding="utf-8")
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
        missing, unknown = expected - doc.keys(), doc.keys() - expected
        if missing or unknown:
            raise InputError(
                "calibration " + "; ".join(filter(None, [
                    f"lacks {', '.join(sorted(missing))}" if missing else "",
                    f"has unknown keys {', '.join(sorted(unknown))}" if unknown else ""])),
                file=name, expected="a calibration saved by this tool")
        try:
            w = doc["willans"]
            values = dict(doc)
            values["willans"] = engine.WillansLine(
                engine.NoLoadFuelLine(**w["no_load"]), tuple(w["slope_coeffs_kg_per_kwh"]),
                w["fit_rms_kg_per_h"], w["fit_r2"], w["source"])
            values["full_load"] = engine.FullLoadCurve(**{k: tuple(v) for k, v in doc["full_load"].items()})
            h = doc["hst"]
            values["hst"] = driving.HstEfficiencyCurve(tuple(h["displacement_ratio"]), tuple(h["reference_efficiency"]),
                                                       h["correction_factor"])
            if not isinstance(doc["overridden"], list):
                raise TypeError("overridden is not a list")
            values["overridden"] = tuple(doc["overridden"])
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
                        "hst.correction_factor": hst.correction_factor, "willans.fit_rms_kg_per_h": w.fit_rms_kg_per_h,
                        "willans.fit_r2": w.fit_r2, "willans.no_load.r2": w.no_load.r2})
        optional = {"hst_fit_r2", "hst_fit_rmse", "willans.fit_rms_kg_per_h", "willans.fit_r2", "willans.no_load.r2"}
        for key, v in numbers.items():
            if v is None and key in optional:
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


#: Parameters a user may set by hand (top-level numbers, plus the HST correction factor).
OVERRIDABLE = (
    "hydraulic_efficiency", "hst_correction_factor", "pump_volumetric_efficiency", "pump_pressure_bar",
    "sprocket_torque_nm", "max_travel_speed_m_per_s", "no_load_intercept_kg_per_h", "no_load_slope_kg_per_h_per_krpm",
)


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


def field_engine_power(field_tests, willans):
    """Field engine power [kW]: the table's column where given, else the Willans estimate from fuel."""
    from_fuel = engine.engine_power_from_fuel(field_tests["engine_speed_rpm"], field_tests["fuel_rate_kg_per_h"], willans)
    if "engine_power_kw" in field_tests:
        return field_tests["engine_power_kw"].to_numpy(dtype=float)
    return np.asarray(from_fuel, dtype=float)


def willans_flags(willans, speeds_rpm, lower_heating_value_mj_per_kg=engine.DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG):
    """Plain-language warnings where the Willans slope is implausible over ``speeds_rpm`` [rpm]."""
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
    """
    ds = datasets if datasets is not None else default_datasets()
    spec = spec or ds.machine
    f = ds.field
    src = ds.sources
    if willans_source not in ("auto", "samples", "engine-curves"):
        raise InputError(f"unknown Willans source '{willans_source}'", expected="auto, samples or engine-curves")
    use_samples = willans_source == "samples" or (willans_source == "auto" and "engine_power_kw" in f)
    full_load = engine.FullLoadCurve.from_table(
        ds.full_load["engine_speed_rpm"], ds.full_load["bsfc_g_per_kwh"],
        torque_nm=ds.full_load.get("torque_nm"), power_kw=None if "torque_nm" in ds.full_load else ds.full_load["power_kw"])
    if use_samples:
        if "engine_power_kw" not in f:
            raise InputError("the Willans line from samples needs an engine power column",
                             file=src.get("field"), column="engine_power_kw", expected="engine_power_kw [kW]")
        willans = engine.fit_willans_line(f["engine_speed_rpm"], f["engine_power_kw"], f["fuel_rate_kg_per_h"], slope_degree)
        willans_prov = f"least squares on (speed, engine power, fuel) of {src.get('field', 'field tests')}"
    else:
        no_load = engine.fit_no_load_fuel_line(ds.no_load["engine_speed_rpm"], ds.no_load["fuel_rate_kg_per_h"])
        willans = engine.fit_willans_line_from_full_load(full_load, no_load, slope_degree)
        willans_prov = f"no-load line of {src.get('no_load')} and full-load curve of {src.get('full_load')}"

    speeds = f["engine_speed_rpm"].to_numpy(dtype=float)
    p_e_field = field_engine_power(f, willans)
    eta_v = hydraulics.fit_volumetric_efficiency(speeds, f["pump_flow_l_per_min"], spec.pump_displacement_cc_per_rev,
                                                 spec.pump_speed_ratio)

    h = ds.hydraulic
    if hydraulic_engine_power not in ("given", "fuel"):
        raise InputError(f"unknown hydraulic engine power source '{hydraulic_engine_power}'", expected="given or fuel")
    if hydraulic_engine_power == "given" and "engine_power_kw" in h:
        p_e_hyd = h["engine_power_kw"].to_numpy(dtype=float)
        hyd_prov = "engine power column"
    elif "fuel_rate_kg_per_h" in h:
        p_e_hyd = np.asarray(engine.engine_power_from_fuel(h["engine_speed_rpm"], h["fuel_rate_kg_per_h"], willans))
        hyd_prov = "engine power from fuel with the Willans line"
    else:
        raise InputError("hydraulic tests need a fuel rate column to compute engine power",
                         file=src.get("hydraulic"), column="fuel_rate_kg_per_h")
    eta_h_fit = hydraulics.fit_hydraulic_efficiency(h["hydraulic_power_kw"], p_e_hyd, src.get("hydraulic", "hydraulic tests"))
    hyd_table = h.assign(engine_power_used_kw=p_e_hyd, hydraulic_efficiency=np.asarray(eta_h_fit.per_test))

    x = driving.displacement_ratio_from_travel_speed(f["travel_speed_m_per_s"], speeds, spec.max_travel_speed_m_per_s,
                                                     spec.reference_engine_speed_rpm)
    eta_d = driving.field_hst_efficiency(f["driving_power_kw"], p_e_field, f["hydraulic_power_kw"], eta_h_fit.mean)
    bad = np.flatnonzero(~np.isfinite(eta_d) | (eta_d <= 0) | (eta_d > 1))
    if bad.size:
        raise InputError(
            "field engine power leaves no plausible power for the drive: P_d / (P_e - P_h / eta_h) is "
            f"{', '.join(f'{v:.2f}' for v in eta_d[bad][:5])}", file=src.get("field"), column="engine_power_kw",
            row=(bad + 1).tolist(), expected="0 < driving efficiency <= 1; check fuel rate, powers and eta_h")
    reference = driving.HstEfficiencyCurve(tuple(float(v) for v in ds.hst_reference["displacement_ratio"]),
                                           tuple(float(v) for v in ds.hst_reference["efficiency"]))
    hst_fit = driving.fit_hst_correction_factor(x, eta_d, reference)
    hst = replace(reference, correction_factor=hst_fit.correction_factor)
    hst_points = pd.DataFrame({
        "field": f["field"].to_numpy(), "engine_speed_rpm": speeds, "displacement_ratio": np.asarray(x),
        "field_efficiency": np.asarray(eta_d), "scaled_curve_efficiency": np.asarray(hst(x)),
        "residual": np.asarray(hst_fit.residuals)})

    provenance = {
        "willans": willans_prov,
        "full_load": f"{src.get('full_load', 'full-load curve')}",
        "hst": f"reference {src.get('hst_reference')}, factor by least squares on {src.get('field')}",
        "pump_volumetric_efficiency": f"least squares on pump flows of {src.get('field')}",
        "hydraulic_efficiency": f"mean P_h / P_e of {src.get('hydraulic')} ({hyd_prov})",
        "pump_pressure_bar": f"mean of {src.get('field')}",
        "sprocket_torque_nm": f"mean of {src.get('field')}",
        "machine": f"machine specification {src.get('machine', '')}".strip(),
    }
    cal = Calibration(
        willans=willans, full_load=full_load, hst=hst,
        pump_displacement_cc_per_rev=spec.pump_displacement_cc_per_rev, pump_speed_ratio=spec.pump_speed_ratio,
        pump_volumetric_efficiency=eta_v, hydraulic_efficiency=eta_h_fit.mean,
        hydraulic_efficiency_std=eta_h_fit.std,
        pump_pressure_bar=float(f["pump_pressure_bar"].mean()), sprocket_torque_nm=float(f["sprocket_torque_nm"].mean()),
        max_travel_speed_m_per_s=spec.max_travel_speed_m_per_s, reference_engine_speed_rpm=spec.reference_engine_speed_rpm,
        sprocket_pitch_diameter_mm=spec.sprocket_pitch_diameter_mm,
        hst_fit_r2=hst_fit.r2, hst_fit_rmse=hst_fit.rmse, provenance=provenance,
    )
    return CalibrationReport(cal, hyd_table, hst_points, willans_flags(willans, full_load.engine_speed_rpm))


def default_calibration():
    """Calibration of the embedded default dataset."""
    return calibrate(default_datasets()).calibration


__all__ = ["Calibration", "CalibrationReport", "calibrate", "default_calibration", "with_overrides", "Datasets"]

"""What the pages report: provenance of figures and downloads, results at named travel speeds, signed savings."""

from __future__ import annotations

import datetime as dt
import hashlib
from dataclasses import dataclass
from pathlib import PurePath

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.studies import analysis
from collector_model.studies.comparison import saving_text

#: Travel speeds [m/s] at which results are reported unless the user names others (the study's speeds).
STUDY_TRAVEL_SPEEDS_M_PER_S = (0.2, 0.3, 0.4, 0.5, 0.6)


def parse_travel_speeds(text, name="travel speeds"):
    """Travel speeds [m/s] from text such as ``"0.2, 0.3 0.45"`` (sorted, duplicates removed).

    Raises
    ------
    InputError
        A value is not a number or not positive, or there is none.
    """
    parts = [p for p in str(text).replace(";", ",").replace(",", " ").split() if p]
    values = []
    for p in parts:
        try:
            values.append(float(p))
        except ValueError:
            raise InputError(f"{name}: '{p}' is not a number", expected="numbers in m/s separated by commas") from None
    v = np.unique(np.asarray(values, dtype=float))
    if not v.size or not np.isfinite(v).all() or (v <= 0).any():
        raise InputError(f"{name} must be positive numbers", expected="for example 0.2, 0.3, 0.4 [m/s]")
    return v


def format_travel_speeds(speeds):
    return ", ".join(f"{v:g}" for v in speeds)


# ---------------------------------------------------------------------------------------------
# Provenance
# ---------------------------------------------------------------------------------------------


def calibration_digest(calibration):
    """Short digest (12 hex digits) of a calibration's exact JSON: equal digests, equal calibrations."""
    return hashlib.sha256(calibration.to_json().encode("utf-8")).hexdigest()[:12]


@dataclass(frozen=True)
class Provenance:
    """Where a figure or table comes from: the datasets, the calibration and the day it was made."""

    datasets: str
    calibration: str
    date: str

    @property
    def caption(self):
        """One line for a figure caption or a page."""
        return f"Data: {self.datasets} · calibration {self.calibration} · {self.date}"

    def metadata(self):
        """``{key: value}`` lines a CSV export carries before its header (see :func:`collector_model.export.csv_bytes`)."""
        return {"data": self.datasets, "calibration": self.calibration, "date": self.date,
                "read with": "pandas.read_csv(file, comment='#')"}

    def file_name(self, name):
        """``name`` with the calibration digest and the date before its extension (``map_cal-1a2b.._2026-01-31.csv``)."""
        path = PurePath(str(name))
        return f"{path.stem}_cal-{self.calibration}_{self.date}{path.suffix}"


def dataset_names(sources, unit_choices=None):
    """The datasets named by their file, ``"embedded defaults"`` for those left at the default.

    No sources at all (a calibration read from a file, without its tables) reads ``"tables not given"``.
    ``unit_choices`` (:meth:`~collector_model.inputs.datasets.Datasets.unit_choices`) follow their file's name:
    ``field.csv (pump_pressure_bar read as MPa)``.
    """
    if not sources:
        return "tables not given"
    changed = [f"{DATASET_TYPES[k].title if k in DATASET_TYPES else 'Machine specification'}: {PurePath(str(s)).name}"
               + _units_read(k, unit_choices) for k, s in sources.items() if not str(s).startswith("default:")]
    if not changed:
        return "embedded default dataset"
    return "; ".join(changed) + ("; defaults otherwise" if len(changed) < len(sources) else "")


def _units_read(key, unit_choices):
    chosen = (unit_choices or {}).get(key)
    return f" ({', '.join(f'{column} read as {unit}' for column, unit in chosen.items())})" if chosen else ""


def provenance(sources, calibration, restored_from=None, today=None, unit_choices=None):
    """:class:`Provenance` of results computed from datasets with ``sources`` and ``calibration``.

    Parameters
    ----------
    sources : dict
        Dataset key -> source text (``Datasets.sources``).
    calibration : Calibration
    restored_from : str, optional
        File name the calibration was restored from.
    today : datetime.date, optional
        The date written (today when omitted).
    unit_choices : dict, optional
        Units the user chose against the tables' headers (see :func:`dataset_names`).
    """
    digest = calibration_digest(calibration)
    if restored_from:
        digest = f"{digest} (from {PurePath(str(restored_from)).name})"
    if calibration.overridden:
        digest += " (overridden by hand)"
    return Provenance(dataset_names(sources, unit_choices), digest, (today or dt.date.today()).isoformat())


def workbench_provenance(wb, today=None):
    """:func:`provenance` of a :class:`~collector_model.workbench.state.Workbench`."""
    return provenance(wb.datasets.sources, wb.calibration, wb.restored_from, today, wb.datasets.unit_choices())


# ---------------------------------------------------------------------------------------------
# Results at named travel speeds
# ---------------------------------------------------------------------------------------------


def display_frame(df, na_rep="n/a", fmt="{:.4g}"):
    """``df`` for display: missing values as ``na_rep`` (never "None"), floats as ``fmt``.

    Streamlit draws a missing cell as "None" whatever a Styler says, so a column with missing values is
    shown as text; the others keep their numbers (and their sorting). Downloads use ``df`` itself, whose
    missing values stay blank in the CSV.
    """
    out = df.copy()
    for c in df.columns:
        missing = df[c].isna()
        if missing.any():
            floats = pd.api.types.is_float_dtype(df[c])
            out[c] = [na_rep if m else (fmt.format(v) if floats else str(v)) for v, m in zip(df[c], missing, strict=True)]
    floats = [c for c in out.columns if pd.api.types.is_float_dtype(out[c])]
    return out.style.format(fmt, subset=floats)


def optimal_at_speeds(calibration, request, travel_speed_m_per_s, droop=None):
    """Fuel-optimal operation of the full system and the driving unit alone at the travel speeds named [m/s].

    ``request`` is the :class:`~collector_model.workbench.analysis_workbench.MapRequest` of the map shown (its
    pressure, torque, minimum conveyor flow, stall margin and engine speeds searched); with a governor ``droop`` the
    speeds searched are lever settings (:func:`~collector_model.studies.analysis.fuel_optimal_set_speed`).
    """
    parts = []
    for system, sc, limits in zip(("full system", "driving only"), request.scenarios(), (request.limits(), None),
                                  strict=True):
        if droop is None:
            opt = analysis.fuel_optimal_operation(travel_speed_m_per_s, calibration, sc, request.optimal_speed_range_rpm,
                                                  limits=limits, droop=request.droop)
        else:
            opt = analysis.fuel_optimal_set_speed(travel_speed_m_per_s, calibration, droop, sc,
                                                  request.optimal_speed_range_rpm, limits=limits)
        parts.append(opt.assign(system=system))
    table = pd.concat(parts, ignore_index=True)
    table.insert(2, "displacement_pct", 100.0 * table.pop("displacement_ratio"))
    return table


def answer_table(comparison, travel_speed_m_per_s):
    """Fuel per hectare of each scenario at the travel speeds named, and how it compares with the reference.

    Parameters
    ----------
    comparison : pandas.DataFrame
        From :func:`~collector_model.workbench.study_workbench.comparison_table` at (at least) these speeds.
    travel_speed_m_per_s : array_like
        [m/s]
    """
    v = np.asarray(travel_speed_m_per_s, dtype=float)
    rows = comparison[np.isclose(comparison["travel_speed_m_per_s"].to_numpy(float)[:, None], v[None, :]).any(axis=1)]
    reference = rows["scenario"].iloc[0] if len(rows) else ""
    out = rows[["travel_speed_m_per_s", "scenario", "engine_speed_rpm", "fuel_l_per_ha", "saving_pct"]].copy()
    out["compared_with_reference"] = [("reference" if s == reference else saving_text(p))
                                      for s, p in zip(out["scenario"], out["saving_pct"], strict=True)]
    return out.drop(columns="saving_pct").reset_index(drop=True)


__all__ = [
    "Provenance", "STUDY_TRAVEL_SPEEDS_M_PER_S", "answer_table", "calibration_digest", "dataset_names", "display_frame",
    "format_travel_speeds", "optimal_at_speeds", "parse_travel_speeds", "provenance", "saving_text",
    "workbench_provenance",
]

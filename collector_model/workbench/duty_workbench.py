"""Actions and tables behind the Duty cycle page, free of any user-interface library: the segment table,
its evaluation and summary. Nothing here keeps state.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.model.simulation import Scenario
from collector_model.studies import ranges
from collector_model.studies.duty_cycle import SEGMENT_COLUMNS, evaluate_segments

# ---------------------------------------------------------------------------------------------
# Duty cycles
# ---------------------------------------------------------------------------------------------

SEGMENT_EDITOR_COLUMNS = (*SEGMENT_COLUMNS, "pump_pressure_bar")


def default_segments(calibration, scenario=None):
    """A small example pass: collecting, a heavy patch, a headland turn, transport to the trailer.

    Engine speeds are placed in the default optimum search range, travel speeds as shares of the
    travel speed at full displacement and reference speed, and the heavy patch a third of the way
    from the working pressure to the relief setting, so the example suits the machine calibrated.
    """
    (lo, hi), _reason = ranges.search_range(calibration)
    v_max = calibration.max_travel_speed_m_per_s
    p = calibration.pump_pressure_bar
    heavy = p + ((scenario or Scenario()).for_machine(calibration).relief_pressure_bar - p) / 3
    return pd.DataFrame({
        "segment": ["collecting", "heavy patch", "headland turn", "collecting", "to the trailer"],
        "engine_speed_rpm": [round(lo + (hi - lo) * share, -1) for share in (2 / 3, 2 / 3, 1 / 3, 2 / 3, 1.0)],
        "travel_speed_m_per_s": [round(v_max * share, 2) for share in (1 / 3, 2 / 9, 1 / 9, 1 / 3, 2 / 3)],
        "duration_s": [300.0, 60.0, 30.0, 300.0, 120.0],
        "pump_pressure_bar": [round(p), round(heavy), None, round(p), None],
    })


def segments_from_editor(frame):
    """The editor's rows as numbers; fully blank rows dropped; returns ``(segments, row numbers in the editor)``."""
    seg = frame.copy()
    numeric = [c for c in SEGMENT_EDITOR_COLUMNS if c in seg]
    for c in numeric:
        seg[c] = pd.to_numeric(seg[c], errors="coerce")
    blank = seg[numeric].isna().all(axis=1).to_numpy() if numeric else np.ones(len(seg), bool)
    rows = np.flatnonzero(~blank) + 1
    return seg[~blank].reset_index(drop=True), rows


def evaluate_segment_table(frame, calibration, scenario=None):
    """Evaluate an edited segment table (:func:`~collector_model.studies.duty_cycle.evaluate_segments`).

    Blank ``pump_pressure_bar`` cells take the scenario's working pressure (the calibrated one
    when it keeps it). Errors name the row as numbered in the editor.
    """
    sc = scenario or Scenario()
    seg, rows = segments_from_editor(frame)
    if seg.empty:
        raise InputError("the duty cycle has no segments", expected="one or more rows")
    pressure = None
    if "pump_pressure_bar" in seg:
        default = calibration.pump_pressure_bar if sc.pump_pressure_bar is None else sc.pump_pressure_bar
        seg["pump_pressure_bar"] = seg["pump_pressure_bar"].fillna(float(default))
        pressure = seg["pump_pressure_bar"].to_numpy(float)
        sc = replace(sc, pump_pressure_bar=None)  # the per-segment pressures apply
    try:
        result = evaluate_segments(seg, calibration, sc)
    except InputError as exc:
        row = exc.row
        if row is not None:
            idx = [row] if isinstance(row, int) else list(row)
            row = [int(rows[i - 1]) for i in idx if 0 < i <= len(rows)] or None
        raise InputError(exc.message, file="duty cycle", column=exc.column, row=row, expected=exc.expected) from None
    samples = result.samples
    if "segment" in seg:
        samples.insert(0, "segment", seg["segment"].astype(str).to_numpy())
    samples.insert(1, "start_s", np.r_[0.0, np.cumsum(result.samples["duration_s"].to_numpy(float))[:-1]])
    if pressure is not None:
        samples["pump_pressure_bar"] = pressure
    return result


def duty_cycle_summary(result, calibration, scenario=None):
    """Totals of a duty cycle, one row each, with units (working width: the scenario's or the machine's)."""
    sc = (scenario or Scenario()).for_machine(calibration)
    fuel_l = result.simulated_fuel_kg / sc.fuel_density_kg_per_l
    area_ha = result.distance_m * sc.working_width_m / 10_000
    rows = [
        ("duration", result.duration_s, "s"),
        ("distance", result.distance_m, "m"),
        ("area covered (distance x working width)", area_ha, "ha"),
        ("fuel", result.simulated_fuel_kg, "kg"),
        ("fuel", fuel_l, "L"),
        ("mean fuel rate", 3600 * result.simulated_fuel_kg / result.duration_s, "kg/h"),
        ("fuel per area covered", fuel_l / area_ha if area_ha > 0 else np.nan, "L/ha"),
        ("CO2", fuel_l * sc.co2_kg_per_l, "kg"),
        ("time at infeasible points", result.infeasible_time_s, "s"),
        ("time at infeasible points", 100 * result.infeasible_time_s / result.duration_s, "%"),
    ]
    return pd.DataFrame([{"quantity": q, "value": float(v), "unit": u} for q, v, u in rows])

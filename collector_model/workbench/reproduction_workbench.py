"""What the Validation, Efficiencies and Maps pages show of the reproduction: the article's claims with their
verdicts, both validation loads side by side, and the fuel-optimal operation across the plausible HST tails."""

from __future__ import annotations

import math

import pandas as pd

from collector_model.errors import InputError
from collector_model.identify.reconstruction import DEFAULT_TAIL_DROP, DEFAULT_TAIL_SHAPE
from collector_model.identify.validation import LOADS, QUANTITIES, validate
from collector_model.studies import hst_tail
from collector_model.studies.reproduction import reproduce

#: The identified default tail as the Efficiencies page's straight-fall input [% of the peak per 10 % displacement].
DEFAULT_TAIL_PCT_PER_10PCT = round(100 * DEFAULT_TAIL_DROP / 2, 1) if DEFAULT_TAIL_SHAPE == 1.0 else math.nan


#: Travel speeds of the tail band on the Efficiencies and Maps pages [m/s] (those of the published statement).
TAIL_BAND_SPEEDS_M_PER_S = tuple(float(v) for v in hst_tail.DRIVING_ONLY_SPEEDS_M_PER_S)


def load_comparison(calibration, field_tests):
    """R2 and MAPE [%] of each quantity with the representative load beside those with each condition's measured one.

    Returns ``(table, note)``: ``note`` is empty, or why the measured load could not be used (its columns NaN).
    """
    results, note = {}, ""
    for load in LOADS:
        try:
            results[load] = validate(calibration, field_tests, load=load).metrics
        except InputError as exc:
            if load == "representative":
                raise
            results[load], note = None, str(exc)
    rows = []
    for key, (_col, label) in QUANTITIES.items():
        row = {"quantity": label}
        for load in LOADS:
            m = results[load]
            row[f"r2_{load}"] = math.nan if m is None else m[key]["r2"]
            row[f"mape_{load}_pct"] = math.nan if m is None else m[key]["mape_pct"]
        rows.append(row)
    return pd.DataFrame(rows), note


def reproduction_frame(datasets=None, report=None):
    """:func:`~collector_model.studies.reproduction.reproduce` as a table of text cells (ranges as ``low-high``)."""
    rep = reproduce(datasets, report)
    frame = rep.to_frame()
    for column in ("published", "computed", "tolerance"):
        frame[column] = [_cell(v) for v in frame[column]]
    return frame, rep.to_dict()["counts"]


def _cell(value):
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, tuple):
        return f"{_cell(value[0])}-{_cell(value[1])}"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def tail_band(calibration, travel_speed_m_per_s):
    """Fuel-optimal operation of both systems across the tails meeting the published 80-82 % driving-only optima.

    Returns ``(band, tails)``: per system and travel speed the lowest and highest optimum over the tails
    (:func:`~collector_model.studies.hst_tail.optimum_band`), and the tails as a table.
    """
    identification = hst_tail.identify_default_tail(calibration)
    tails = hst_tail.plausible_tails(identification)
    table = hst_tail.optima_across_tails(calibration, tails, travel_speed_m_per_s)
    frame = pd.DataFrame([{"fall_at_full_displacement_pct_of_peak": 100 * d, "shape": s,
                           "default": (d, s) == (DEFAULT_TAIL_DROP, DEFAULT_TAIL_SHAPE)} for d, s in tails])
    return hst_tail.optimum_band(table), frame


__all__ = ["DEFAULT_TAIL_PCT_PER_10PCT", "TAIL_BAND_SPEEDS_M_PER_S", "load_comparison", "reproduction_frame", "tail_band"]

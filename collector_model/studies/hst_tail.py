"""The HST curve's tail above 80 % displacement: its identification on the calibrated model, and the optima across tails."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pandas as pd

from collector_model.identify.reconstruction import identify_hst_tail, with_hst_tail
from collector_model.model.simulation import Scenario
from collector_model.studies import ranges
from collector_model.studies.analysis import fuel_optimal_operation

#: Travel speeds of the section 3.3 driving-only statement the tail is identified on [m/s].
DRIVING_ONLY_SPEEDS_M_PER_S = np.round(np.arange(0.1, 0.80001, 0.05), 3)
#: Resolution of the optimum search used by the identification [rpm].
SEARCH_STEP_RPM = 1.0


def driving_only_displacement(calibration, curve, travel_speed_m_per_s=DRIVING_ONLY_SPEEDS_M_PER_S,
                              engine_speed_range_rpm=None):
    """Driving-only fuel-optimal displacement [-] at each travel speed [m/s] with ``curve`` as the HST curve."""
    opt = fuel_optimal_operation(travel_speed_m_per_s, replace(calibration, hst=curve), Scenario(driving_only=True),
                                 engine_speed_range_rpm, SEARCH_STEP_RPM)
    return opt["displacement_ratio"].to_numpy(float)


def identify_default_tail(calibration, travel_speed_m_per_s=DRIVING_ONLY_SPEEDS_M_PER_S):
    """:func:`~collector_model.identify.reconstruction.identify_hst_tail` on a calibration, over its optimum search."""
    (lo, hi), _why = ranges.search_range(calibration)
    return identify_hst_tail(
        calibration.hst, lambda curve: driving_only_displacement(calibration, curve, travel_speed_m_per_s, (lo, hi)),
        travel_speed_m_per_s, (lo, hi), calibration.max_travel_speed_m_per_s, calibration.reference_engine_speed_rpm)


def plausible_tails(identification):
    """``(drop_at_full, shape)`` of the tails meeting the published band: per shape its gentlest and steepest
    (the chosen, least violating tail alone when none meets it)."""
    meeting = identification.candidates[identification.candidates["meets_band"]]
    if meeting.empty:
        return [(identification.drop_at_full, identification.shape)]
    tails = {(float(d), float(s)) for s, d in zip(meeting["shape"], meeting["drop_at_full"], strict=True)}
    tails |= {(float(d), float(s)) for s, d in zip(meeting["shape"], meeting["steepest_drop"], strict=True)}
    return sorted(tails, key=lambda t: (t[1], t[0]))


def optima_across_tails(calibration, tails, travel_speed_m_per_s, engine_speed_range_rpm=None):
    """Fuel-optimal operation of the full system and the driving unit alone for each tail.

    Returns
    -------
    pandas.DataFrame
        :func:`fuel_optimal_operation` rows with ``system``, ``tail_drop_at_full``, ``tail_shape`` and
        ``displacement_pct``.
    """
    frames = []
    for drop, shape in tails:
        cal = replace(calibration, hst=with_hst_tail(calibration.hst, drop, shape))
        for system, sc in (("full system", Scenario()), ("driving only", Scenario(driving_only=True))):
            opt = fuel_optimal_operation(travel_speed_m_per_s, cal, sc, engine_speed_range_rpm, 5.0)
            frames.append(opt.assign(system=system, tail_drop_at_full=drop, tail_shape=shape,
                                     displacement_pct=100 * opt["displacement_ratio"]))
    return pd.concat(frames, ignore_index=True)


def optimum_band(table):
    """Per system and travel speed: the lowest and highest optimum engine speed and displacement over the tails."""
    g = table.groupby(["system", "travel_speed_m_per_s"], sort=False)
    return g.agg(engine_speed_min_rpm=("engine_speed_rpm", "min"), engine_speed_max_rpm=("engine_speed_rpm", "max"),
                 displacement_min_pct=("displacement_pct", "min"), displacement_max_pct=("displacement_pct", "max"),
                 fuel_min_kg_per_h=("fuel_rate_kg_per_h", "min"),
                 fuel_max_kg_per_h=("fuel_rate_kg_per_h", "max")).reset_index()


def candidates_markdown(identification):
    """The identification's candidates as a Markdown table (``docs/model.md`` quotes it; a test regenerates it)."""
    lines = ["| shape | gentlest fall meeting 80-82 % | steepest fall of the scan meeting it | largest excess | "
             "mean fall over 80-100 % |", "|---|---|---|---|---|"]
    for r in identification.candidates.itertuples():
        gentle = f"{100 * r.drop_at_full:.1f} %" if r.meets_band else f"none (least excess at {100 * r.drop_at_full:.1f} %)"
        steep = f"{100 * r.steepest_drop:.1f} %" if r.meets_band else "-"
        lines.append(f"| {r.shape:g} | {gentle} | {steep} | {r.violation_pp:.2f} pp | {100 * r.mean_loss:.1f} % |")
    return "\n".join(lines) + "\n"


__all__ = ["DRIVING_ONLY_SPEEDS_M_PER_S", "candidates_markdown", "driving_only_displacement", "identify_default_tail",
           "optima_across_tails", "optimum_band", "plausible_tails"]

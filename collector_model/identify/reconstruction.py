"""The reconstructed HST reference curve: a shaped cubic through field efficiencies, divided by a given factor.

The HST manufacturer's reference curve (article Figure 10) is only an image. The embedded
``data/hst_reference_efficiency_reconstructed.csv`` is rebuilt from the field efficiencies
``P_d / (P_e - P_h / eta_h)`` of Table A1: a cubic with its peak at 70 % displacement and 2.5 %
less at 80 % (section 3.1.3), fitted by least squares, then **divided by the published correction
factor**. Calibration fits the factor back to the same points, so it returns that input (0.923),
and the scaled curve is a fit to the very points driving, engine and fuel validation compare
against. Cross-validation therefore rebuilds the curve from the training fields only.

Above 80 % nothing is measured: the tail (:func:`hst_tail_efficiency`) is identified from the published
driving-only optima at 80-82 % displacement (section 3.3) by :func:`identify_hst_tail`, a scan over its
fall and shape scored by how far the optima lie outside that band beyond what the engine-speed search
forces (:func:`band_excess_pp`); :data:`DEFAULT_TAIL_DROP` and :data:`DEFAULT_TAIL_SHAPE` hold its result.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.linalg import null_space

from collector_model.errors import InputError
from collector_model.inputs.embedded import DATA_DIR
from collector_model.inputs.spec import MACHINE_SPEC_FILE
from collector_model.model.driving import HstEfficiencyCurve

#: Displacement ratios of the rebuilt table [-]: every 5 % up to 80 %, every 2.5 % in the tail (its shape shows).
RECONSTRUCTION_RATIOS = np.round(np.r_[np.arange(0.0, 0.80001, 0.05), np.arange(0.825, 1.00001, 0.025)], 3)
#: Peak efficiency at this displacement ratio [-], and the share of the peak left at ``FALL_RATIO`` (section 3.1.3).
PEAK_RATIO, FALL_RATIO, FALL_SHARE = 0.7, 0.8, 0.975
#: The tail above ``FALL_RATIO`` (:func:`hst_tail_efficiency`) as identified by :func:`identify_hst_tail` on the
#: embedded study data: fall at full displacement [share of the peak] and shape exponent [-].
#: ``tests/test_hst_tail.py`` runs the identification again and checks these are its result.
DEFAULT_TAIL_DROP, DEFAULT_TAIL_SHAPE = 0.244, 1.0


def published_correction_factor(path=DATA_DIR / MACHINE_SPEC_FILE):
    """The article's HST correction factor [-], ``[hst] efficiency_correction_factor`` of the machine specification.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file with the published HST correction factor [-]; the embedded one when omitted.
    """
    with open(path, "rb") as fh:
        return float(tomllib.load(fh)["hst"]["efficiency_correction_factor"])


def _cubic(v):
    v = np.asarray(v, dtype=float)
    return np.stack([np.ones_like(v), v, v**2, v**3], -1)


def _cubic_slope(v):
    v = np.asarray(v, dtype=float)
    return np.stack([0 * v, np.ones_like(v), 2 * v, 3 * v**2], -1)


def reconstruct_hst_reference(displacement_ratio, field_efficiency, correction_factor,
                              tail=(DEFAULT_TAIL_DROP, DEFAULT_TAIL_SHAPE)):
    """Rebuild the HST reference efficiency table from field efficiencies.

    Parameters
    ----------
    displacement_ratio : array_like
        Displacement ratio of each field condition [-].
    field_efficiency : array_like
        Its installed HST efficiency ``P_d / (P_e - P_h / eta_h)`` [-].
    correction_factor : float
        Factor the fitted cubic is divided by [-]: calibration on the same points returns it.
    tail : (float, float)
        Fall at full displacement [share of the peak] and shape [-] of :func:`hst_tail_efficiency` above
        ``FALL_RATIO``; default the identified :data:`DEFAULT_TAIL_DROP`, :data:`DEFAULT_TAIL_SHAPE`.

    Returns
    -------
    pandas.DataFrame
        ``displacement_ratio, efficiency`` at :data:`RECONSTRUCTION_RATIOS`, efficiencies rounded to
        4 decimals as in the shipped file.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.3, Figure 10. See docs/model.md.
    """
    x, y = np.asarray(displacement_ratio, dtype=float), np.asarray(field_efficiency, dtype=float)
    if x.size < 3 or np.unique(np.round(x, 3)).size < 3:
        raise InputError(f"cannot rebuild the HST reference curve from {x.size} field points",
                         column="travel_speed_m_per_s", expected="field points at three or more displacements")
    # Cubics with zero slope at the peak and FALL_SHARE of it at FALL_RATIO: a 2-dimensional family.
    shape = null_space(np.array([_cubic_slope(PEAK_RATIO), _cubic(FALL_RATIO) - FALL_SHARE * _cubic(PEAK_RATIO)]))
    w, *_ = np.linalg.lstsq(_cubic(x) @ shape, y, rcond=None)
    cubic = shape @ w
    ref = _cubic(RECONSTRUCTION_RATIOS) @ cubic / correction_factor
    peak = _cubic(PEAK_RATIO) @ cubic / correction_factor
    above = RECONSTRUCTION_RATIOS > FALL_RATIO
    ref[above] = hst_tail_efficiency(RECONSTRUCTION_RATIOS[above], FALL_SHARE * peak, peak, *tail)
    return pd.DataFrame({"displacement_ratio": RECONSTRUCTION_RATIOS, "efficiency": np.round(ref, 4)})


def hst_tail_efficiency(displacement_ratio, knee_efficiency, peak_efficiency, drop_at_full, shape):
    """Reference efficiency above ``FALL_RATIO``: ``knee - peak * drop * ((x - 0.8) / 0.2) ** shape``.

    Parameters
    ----------
    displacement_ratio : array_like
        [-], at or above ``FALL_RATIO``.
    knee_efficiency, peak_efficiency : float
        Reference efficiency at ``FALL_RATIO`` and at the peak [-].
    drop_at_full : float
        Fall from ``FALL_RATIO`` to full displacement [share of the peak].
    shape : float
        Exponent [-]: 1 a straight fall, below 1 steepest just above 80 %, above 1 steepest near 100 %.
    """
    t = np.clip((np.asarray(displacement_ratio, dtype=float) - FALL_RATIO) / (1.0 - FALL_RATIO), 0.0, 1.0)
    return knee_efficiency - peak_efficiency * drop_at_full * t**shape


def with_hst_tail(curve, drop_at_full, shape):
    """The HST curve up to ``FALL_RATIO`` with :func:`hst_tail_efficiency` at :data:`RECONSTRUCTION_RATIOS` above."""
    x = np.asarray(curve.displacement_ratio, dtype=float)
    e = np.asarray(curve.reference_efficiency, dtype=float)
    tail_x = RECONSTRUCTION_RATIOS[RECONSTRUCTION_RATIOS > FALL_RATIO]
    tail = hst_tail_efficiency(tail_x, curve.reference(FALL_RATIO), e.max(), drop_at_full, shape)
    keep = x <= FALL_RATIO
    return HstEfficiencyCurve(tuple(np.r_[x[keep], tail_x].tolist()), tuple(np.r_[e[keep], tail].tolist()),
                              curve.correction_factor)


#: The section 3.3 statement taken as a constraint: driving-only optima at 80-82 % displacement [-].
DRIVING_ONLY_BAND = (0.80, 0.82)
#: Shapes and falls at full displacement searched by :func:`identify_hst_tail` [-].
TAIL_SHAPES = (0.5, 0.75, 1.0, 1.5, 2.0)
TAIL_DROP_SEARCH = (0.0, 0.6)
#: Violations below this count as none [percentage points of displacement]: the optimum search's resolution.
VIOLATION_TOLERANCE_PP = 0.05


def band_excess_pp(displacement_ratio, travel_speed_m_per_s, engine_speed_range_rpm, max_travel_speed_m_per_s,
                   reference_engine_speed_rpm, band=DRIVING_ONLY_BAND):
    """How far each optimum lies outside ``band`` beyond what the engine-speed search forces [percentage points].

    At a travel speed ``V`` the search's engine speeds ``lo..hi`` reach displacements
    ``V / (v_max N / N_ref)`` (Eq. 5) from ``x(hi)`` to ``x(lo)``; the excess is the optimum's distance from the
    band minus the least distance any reachable displacement has (0 where the band is reachable).

    Parameters
    ----------
    displacement_ratio : array_like
        Driving-only optimum at each travel speed [-] (NaN: infeasible, counted as 100 pp).
    travel_speed_m_per_s : array_like
        [m/s]
    engine_speed_range_rpm : (float, float)
        [rpm]
    max_travel_speed_m_per_s, reference_engine_speed_rpm : float
        Eq. 5's constants [m/s], [rpm].
    band : (float, float)
        [-]
    """
    v = np.asarray(travel_speed_m_per_s, dtype=float)
    lo, hi = engine_speed_range_rpm
    reach_low = v / (max_travel_speed_m_per_s * hi / reference_engine_speed_rpm)
    reach_high = v / (max_travel_speed_m_per_s * lo / reference_engine_speed_rpm)
    least = np.maximum(0.0, np.maximum(band[0] - reach_high, reach_low - band[1]))
    x = np.asarray(displacement_ratio, dtype=float)
    distance = np.maximum(0.0, np.maximum(band[0] - x, x - band[1]))
    return np.where(np.isfinite(x), 100 * (distance - least), 100.0)


@dataclass(frozen=True)
class TailIdentification:
    """Result of :func:`identify_hst_tail`.

    Attributes
    ----------
    drop_at_full, shape : float
        The tail chosen [share of the peak], [-].
    violation_pp : float
        Its largest :func:`band_excess_pp` over the travel speeds [percentage points].
    candidates : pandas.DataFrame
        Per shape: ``drop_at_full``, the gentlest fall meeting the band (or, if none does, the least violating
        fall of the scan), ``steepest_drop`` the steepest fall of the scan still meeting it (NaN if none),
        ``violation_pp``, ``meets_band`` and ``mean_loss`` (mean fall over 80-100 % [share of the peak]).
    """

    drop_at_full: float
    shape: float
    violation_pp: float
    candidates: pd.DataFrame


def identify_hst_tail(curve, optimum, travel_speed_m_per_s, engine_speed_range_rpm, max_travel_speed_m_per_s,
                      reference_engine_speed_rpm, shapes=TAIL_SHAPES, drop_search=TAIL_DROP_SEARCH, scan_step=0.025,
                      iterations=8):
    """Identify the HST curve's tail above 80 % from the published driving-only optimum at 80-82 %.

    Procedure: for each shape of :func:`hst_tail_efficiency`, the fall at full displacement is scanned over
    ``drop_search`` and each tail scored by the largest :func:`band_excess_pp` of its driving-only optima. A
    tail meets the band when that is at most :data:`VIOLATION_TOLERANCE_PP`. Too gentle a tail lets the
    optima run towards full displacement, too steep a one pulls them below 80 %, so the band bounds the
    steepness from both sides. Bisection between the last failing and the first meeting fall of the scan
    gives the gentlest meeting fall of the shape. Of the shapes, the tail that loses least efficiency on
    average over 80-100 % is chosen (the article: after its peak the curve "gradually decreases"): the
    gentlest tail the published findings allow. If no tail meets the band, the least violating one is
    chosen, and its violation says by how much. The curve up to 80 % (the 70 % peak and the 2.5 % fall to
    80 %) is not changed.

    Parameters
    ----------
    curve : HstEfficiencyCurve
        Reconstructed curve (its tail is replaced).
    optimum : callable
        ``optimum(curve) -> ndarray``: driving-only fuel-optimal displacement [-] at each travel speed with that
        curve (the studies' search, :func:`collector_model.studies.hst_tail.driving_only_displacement`).
    travel_speed_m_per_s : array_like
        Travel speeds the optima are taken at [m/s].
    engine_speed_range_rpm : (float, float)
        The optimum search's engine speeds [rpm].
    max_travel_speed_m_per_s, reference_engine_speed_rpm : float
        Eq. 5's constants [m/s], [rpm].
    shapes : sequence of float
    drop_search : (float, float)
        Falls at full displacement scanned [share of the peak].
    scan_step : float
        [share of the peak]
    iterations : int
        Bisection steps after the scan (0.025 / 2**8: 0.01 % of the peak).
    """
    def excess(drop, shape):
        x = optimum(with_hst_tail(curve, drop, shape))
        return float(np.max(band_excess_pp(x, travel_speed_m_per_s, engine_speed_range_rpm, max_travel_speed_m_per_s,
                                           reference_engine_speed_rpm)))

    drops = np.round(np.arange(drop_search[0], drop_search[1] + 1e-9, scan_step), 6)
    rows = []
    for shape in shapes:
        scores = np.array([excess(d, shape) for d in drops])
        meets = scores <= VIOLATION_TOLERANCE_PP
        if not meets.any():
            i = int(np.argmin(scores))
            rows.append({"shape": shape, "drop_at_full": float(drops[i]), "steepest_drop": np.nan,
                         "violation_pp": float(scores[i]), "meets_band": False})
            continue
        first = int(np.argmax(meets))
        lo, hi = (float(drops[first - 1]) if first else float(drops[0])), float(drops[first])
        for _ in range(iterations if first else 0):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if excess(mid, shape) <= VIOLATION_TOLERANCE_PP else (mid, hi)
        drop = float(np.ceil(hi * 1000 - 1e-6) / 1000)  # to 0.1 % of the peak, on the meeting side
        last = first + int(np.argmin(np.r_[meets[first:], False]))
        rows.append({"shape": shape, "drop_at_full": drop, "steepest_drop": float(drops[last - 1]),
                     "violation_pp": excess(drop, shape), "meets_band": True})
    table = pd.DataFrame(rows)
    table["meets_band"] &= table["violation_pp"] <= VIOLATION_TOLERANCE_PP
    table["mean_loss"] = table["drop_at_full"] / (table["shape"] + 1)  # mean of drop * t**shape over t in [0, 1]
    meeting = table[table["meets_band"]]
    best = (meeting.sort_values(["mean_loss", "drop_at_full"]) if len(meeting)
            else table.sort_values(["violation_pp", "mean_loss"])).iloc[0]
    return TailIdentification(float(best["drop_at_full"]), float(best["shape"]), float(best["violation_pp"]), table)


__all__ = ["DEFAULT_TAIL_DROP", "DEFAULT_TAIL_SHAPE", "DRIVING_ONLY_BAND", "TailIdentification", "band_excess_pp",
           "hst_tail_efficiency", "identify_hst_tail", "published_correction_factor", "reconstruct_hst_reference",
           "with_hst_tail"]

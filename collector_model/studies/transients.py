"""Answers of the dynamic model: speed sag, recovery, full rack, extra fuel and stall of an event; stall maps.

The longest stone jam an operating point survives is found by bisection over jam durations, all operating points
at once: a jam held indefinitely bounds it from above (its stall time), but a shorter jam may still stall the
engine after it ends, where the speed has sagged below the speeds at which full-load torque exceeds the normal load
(the torque curve falls towards idle) or the rack lags.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from collector_model.errors import InputError, is_finite_number
from collector_model.model.dynamics import powertrain
from collector_model.model.integration import simulate_transient
from collector_model.studies.analysis import fuel_optimal_set_speed
from collector_model.studies.stall_limit import JAM_START_S, SETTLE_S, jam_program, survives_jam

#: Engine speed within this distance of its final value counts as recovered [rpm].
RECOVERY_BAND_RPM = 10.0
#: The rack at or above this counts as full [-].
FULL_RACK = 1.0 - 1e-6
#: Columns of :meth:`EventResponse.to_frame`.
RESPONSE_COLUMNS = ("sag_rpm", "recovery_time_s", "time_at_full_rack_s", "extra_fuel_g", "stalled", "stall_time_s")


@dataclass(frozen=True, eq=False)
class EventResponse:
    """What an event does to each run (arrays of the runs' shape).

    Attributes
    ----------
    sag_rpm : ndarray
        Engine speed at the event's start less the lowest after it [rpm].
    recovery_time_s : ndarray
        From the event's start until speed stays within :data:`RECOVERY_BAND_RPM` of its final value [s]
        (NaN where the run stalls).
    time_at_full_rack_s : ndarray
        Time the governor's rack spends at full load from the event's start [s].
    extra_fuel_g : ndarray
        Fuel burnt from the event's start beyond the rate before it [g] (NaN where the run stalls).
    stalled : ndarray of bool
    stall_time_s : ndarray
        [s], NaN where the run did not stall.
    assumptions : tuple of str
        Default constants used (:attr:`~collector_model.model.dynamics.EngineDynamics.assumptions`).
    """

    sag_rpm: np.ndarray
    recovery_time_s: np.ndarray
    time_at_full_rack_s: np.ndarray
    extra_fuel_g: np.ndarray
    stalled: np.ndarray
    stall_time_s: np.ndarray
    assumptions: tuple = ()

    def to_frame(self):
        """One row per run."""
        return pd.DataFrame({c: np.ravel(getattr(self, c)) for c in RESPONSE_COLUMNS})


def event_response(result, event_start_s, band_rpm=RECOVERY_BAND_RPM):
    """The :class:`EventResponse` of recorded runs to an event starting at ``event_start_s`` [s].

    Parameters
    ----------
    result : TransientResult
    event_start_s : float
        [s]
    band_rpm : float, default :data:`RECOVERY_BAND_RPM`
        [rpm]
    """
    t = result.time_s
    if not (is_finite_number(event_start_s) and t[0] <= event_start_s < t[-1]):
        raise InputError(f"event start {event_start_s!r} s lies outside the run (0-{t[-1]:g} s)",
                         column="event_start_s", expected="a time within the run")
    i0 = int(np.searchsorted(t, event_start_s, side="right") - 1)
    n = result.engine_speed_rpm
    after = n[i0:]
    sag = n[i0] - after.min(axis=0)
    outside = np.abs(after - n[-1]) > band_rpm
    last = np.where(outside.any(axis=0), after.shape[0] - 1 - np.argmax(outside[::-1], axis=0), -1)
    tail = t[i0:]
    recovery = np.where(last < 0, 0.0, tail[np.minimum(last + 1, tail.size - 1)] - t[i0])
    recovery = np.where(result.stalled, np.nan, recovery)
    dt = np.diff(tail).reshape((-1,) + (1,) * (n.ndim - 1))
    full = np.sum((result.rack[i0:-1] >= FULL_RACK) * dt, axis=0)
    burnt = result.fuel_kg[-1] - result.fuel_kg[i0]
    extra = 1000.0 * (burnt - result.fuel_rate_kg_per_h[i0] / 3600.0 * (t[-1] - t[i0]))
    extra = np.where(result.stalled, np.nan, extra)  # a stalled engine burns nothing: no extra to speak of
    return EventResponse(sag, recovery, full, extra, result.stalled, result.stall_time_s, result.assumptions)


def longest_jam_survived(train, set_engine_speed_rpm, travel_speed_m_per_s, max_jam_s=5.0, step_s=0.005,
                         settle_s=SETTLE_S, tolerance_s=0.01):
    """The longest stone jam [s] each operating point survives; ``inf`` where a jam of ``max_jam_s`` does not stall.

    A held jam's stall time bounds it; bisection over jam durations (all points at once) narrows it to
    ``tolerance_s``, each trial watched for ``settle_s`` after its jam ends (module docstring). Arrays broadcast
    (a map is one call); NaN where the travel speed is out of reach, 0 where the point is overloaded at rest.

    Parameters
    ----------
    train : Powertrain
    set_engine_speed_rpm : array_like
        [rpm]
    travel_speed_m_per_s : array_like
        [m/s]
    max_jam_s : float
        Longest jam tried [s].
    step_s : float
        Integration step [s].
    settle_s : float
        How long after a jam ends a trial is watched for a stall [s].
    tolerance_s : float
        Bisection stops when the bracket is this narrow [s].
    """
    if not (is_finite_number(max_jam_s) and 0 < max_jam_s <= 60):
        raise InputError(f"longest jam {max_jam_s!r} s", column="max_jam_s", expected="0 to 60 s")
    program = jam_program(set_engine_speed_rpm, travel_speed_m_per_s).resolved(train)
    res = simulate_transient(train, program, JAM_START_S + max_jam_s, step_s, record_step_s=JAM_START_S + max_jam_s)
    reachable = program.events[0].value <= 1.0  # the displacement that gives the travel speed
    # a point that stalls before the jam (overloaded at rest) survives no jam at all
    hi = np.where(res.stalled, np.maximum(np.nan_to_num(res.stall_time_s, nan=0.0) - JAM_START_S, 0.0), np.inf)
    bounded = np.isfinite(hi) & (hi > 0)
    lo = np.zeros_like(hi)
    if bounded.any():
        top = np.where(bounded, hi, 0.0)
        for _ in range(int(np.ceil(np.log2(max(float(top.max()), tolerance_s) / tolerance_s)))):
            trial = np.where(bounded, 0.5 * (lo + top), step_s)
            ok = survives_jam(train, set_engine_speed_rpm, travel_speed_m_per_s, trial, step_s, settle_s)
            lo = np.where(bounded & ok, trial, lo)
            top = np.where(bounded & ~ok, trial, top)
    survived = np.where(np.isinf(hi), np.inf, lo)
    return np.where(reachable, survived, np.nan)


def stall_margin(calibration, droop, set_engine_speed_rpm, travel_speed_m_per_s, scenario=None, dynamics=None,
                 **options):
    """:func:`longest_jam_survived` for a calibration [s], so a search can require a stall margin."""
    return longest_jam_survived(powertrain(calibration, droop, scenario, dynamics), set_engine_speed_rpm,
                                travel_speed_m_per_s, **options)


@dataclass(frozen=True, eq=False)
class StallMap:
    """Longest jam survived over lever setting x travel speed, with the fuel-optimal lever at each travel speed.

    Attributes
    ----------
    set_engine_speed_rpm : ndarray, shape (n,)
    travel_speed_m_per_s : ndarray, shape (m,)
    longest_jam_s : ndarray, shape (n, m)
        ``inf`` where the longest jam tried does not stall; NaN where the travel speed is out of reach.
    max_jam_s : float
    optimal : pandas.DataFrame
        :func:`~collector_model.studies.analysis.fuel_optimal_set_speed` at the map's travel speeds.
    assumptions : tuple of str
    """

    set_engine_speed_rpm: np.ndarray
    travel_speed_m_per_s: np.ndarray
    longest_jam_s: np.ndarray
    max_jam_s: float
    optimal: pd.DataFrame
    assumptions: tuple = ()

    def optimal_margin_s(self):
        """Longest jam survived at the fuel-optimal lever of each travel speed [s] (nearest map row)."""
        lever = self.optimal["set_engine_speed_rpm"].to_numpy(dtype=float)
        rows = np.abs(self.set_engine_speed_rpm[:, None] - np.nan_to_num(lever)[None, :]).argmin(axis=0)
        return np.where(np.isfinite(lever), self.longest_jam_s[rows, np.arange(self.travel_speed_m_per_s.size)], np.nan)

    def to_frame(self):
        """Long format, one row per lever setting and travel speed; ``reachable`` False where the travel speed is out of
        reach at that lever setting (no jam run: ``longest_jam_s`` NaN, as against ``inf`` for no stall)."""
        n, v = np.meshgrid(self.set_engine_speed_rpm, self.travel_speed_m_per_s, indexing="ij")
        jam = self.longest_jam_s.ravel()
        return pd.DataFrame({"set_engine_speed_rpm": n.ravel(), "travel_speed_m_per_s": v.ravel(),
                             "longest_jam_s": jam, "stalls_within_max_jam": np.isfinite(jam), "reachable": ~np.isnan(jam)})


def stall_map(calibration, droop, set_engine_speed_rpm, travel_speed_m_per_s, scenario=None, dynamics=None,
              max_jam_s=5.0, step_s=0.005, tolerance_s=0.01):
    """A :class:`StallMap` (all runs integrated at once).

    Parameters
    ----------
    calibration : Calibration
    droop : GovernorDroop
    set_engine_speed_rpm : array_like, shape (n,)
        [rpm]
    travel_speed_m_per_s : array_like, shape (m,)
        [m/s]
    scenario : Scenario, optional
    dynamics : EngineDynamics, optional
    max_jam_s, step_s, tolerance_s : float
        [s], as :func:`longest_jam_survived`.
    """
    n = np.atleast_1d(np.asarray(set_engine_speed_rpm, dtype=float))
    v = np.atleast_1d(np.asarray(travel_speed_m_per_s, dtype=float))
    train = powertrain(calibration, droop, scenario, dynamics)
    with np.errstate(invalid="ignore", divide="ignore"):
        longest = longest_jam_survived(train, n[:, None], v[None, :], max_jam_s, step_s, tolerance_s=tolerance_s)
    lo, hi = float(n.min()), float(n.max())
    optimal = fuel_optimal_set_speed(v, calibration, droop, scenario, (lo, hi) if hi > lo else None,
                                     max(1.0, (hi - lo) / 200) if hi > lo else 1.0)
    return StallMap(n, v, longest, float(max_jam_s), optimal, train.dynamics.assumptions)

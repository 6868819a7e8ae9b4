"""State and actions of the Transients page (and the ``transient`` / ``size-engine`` commands): events from a
table, one run at a lever and travel speed, a stall map, engine sizing. No Streamlit here."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from collector_model.errors import InputError, is_finite_number
from collector_model.model import governor
from collector_model.model.dynamics import engine_dynamics, powertrain
from collector_model.model.integration import simulate_transient
from collector_model.model.transient_inputs import EVENT_KINDS, Event, LoadProgram
from collector_model.studies.engine_sizing import (
    SizingLimits,
    calibrated_candidate,
    candidate_from_files,
    scaled_candidates,
    size_engines,
)
from collector_model.studies.transients import event_response, stall_map

#: Columns of the event editor.
EVENT_COLUMNS = ("kind", "start_s", "duration_s", "value", "ramp_s")
#: The event a run starts with: a one-second stone jam after one second.
DEFAULT_EVENTS = pd.DataFrame({"kind": ["jam"], "start_s": [1.0], "duration_s": [1.0], "value": [0.0], "ramp_s": [0.0]})
#: Longest run [s] and the step bounds [s] the page and the command line accept.
MAX_DURATION_S = 120.0
STEP_RANGE_S = (1e-4, 0.05)
#: Most events of one run.
MAX_EVENTS = 20


def droop_of(report):
    """The governor droop fitted to a calibration report's hydraulic tests."""
    return governor.fit_droop_to_tests(report.hydraulic_tests)


def events_key(events):
    """``events`` as plain values (kind, start [s], duration [s], value, ramp [s]), equal for equal events: an
    Event compares by identity (its fields may be arrays), a figure's inputs by value."""
    return tuple((e.kind, np.asarray(e.start_s).tolist(), np.asarray(e.duration_s).tolist(),
                  np.asarray(e.value).tolist(), float(e.ramp_s)) for e in events)


def events_from_table(frame, name="events"):
    """Events from an editor table (:data:`EVENT_COLUMNS`; empty duration: held), refusing a bad row by number."""
    if frame is None or len(frame) == 0:
        return ()
    if len(frame) > MAX_EVENTS:
        raise InputError(f"{len(frame)} events", file=name, expected=f"at most {MAX_EVENTS}")
    missing = [c for c in ("kind", "start_s") if c not in frame]
    if missing:
        raise InputError("the event table lacks a column", file=name, column=", ".join(missing),
                         expected=", ".join(EVENT_COLUMNS))
    events = []
    for i, row in enumerate(frame.reset_index(drop=True).to_dict("records"), start=1):
        def number(key, default, row=row, i=i):
            v = row.get(key, default)
            if v is None or (isinstance(v, float) and math.isnan(v)) or v == "":
                return default
            try:
                return float(v)
            except (TypeError, ValueError):
                raise InputError(f"{key} is not a number", file=name, column=key, row=i) from None
        kind = str(row.get("kind", "")).strip()
        if kind not in EVENT_KINDS:
            raise InputError(f"unknown event kind {kind!r:.40}", file=name, column="kind", row=i,
                             expected=", ".join(EVENT_KINDS))
        try:
            events.append(Event(kind, number("start_s", 0.0), number("duration_s", np.inf), number("value", 0.0),
                                number("ramp_s", 0.0)))
        except InputError as exc:
            raise InputError(exc.message, file=name, column=exc.column, row=i, expected=exc.expected) from None
    return tuple(events)


def parse_event(text):
    """An event from ``KIND:START[:DURATION[:VALUE[:RAMP]]]`` (the command line's ``--event``)."""
    parts = str(text).split(":")
    if len(parts) < 2 or len(parts) > 5:
        raise InputError(f"event {text!r:.60}", column="--event",
                         expected="KIND:START[:DURATION[:VALUE[:RAMP]]], e.g. jam:1:0.5")
    frame = pd.DataFrame([dict(zip(EVENT_COLUMNS, parts, strict=False))])
    return events_from_table(frame, "--event")[0]


def check_run(duration_s, step_s):
    """Refuse a run longer than :data:`MAX_DURATION_S` or a step outside :data:`STEP_RANGE_S`."""
    if not (is_finite_number(duration_s) and 0 < duration_s <= MAX_DURATION_S):
        raise InputError(f"duration {duration_s!r} s", column="duration_s", expected=f"0 to {MAX_DURATION_S:g} s")
    lo, hi = STEP_RANGE_S
    if not (is_finite_number(step_s) and lo <= step_s <= hi):
        raise InputError(f"time step {step_s!r} s", column="step_s", expected=f"{lo:g} to {hi:g} s")


def dynamics_for(calibration, inertia_kg_m2=None, governor_lag_s=None, min_stable_speed_rpm=None):
    """Engine dynamics with any value given, the rest from the specification or the documented defaults."""
    return engine_dynamics(calibration, inertia_kg_m2, governor_lag_s, min_stable_speed_rpm)


def transient_run(calibration, droop, set_engine_speed_rpm, travel_speed_m_per_s, events, duration_s=5.0,
                  step_s=1e-3, scenario=None, dynamics=None):
    """One run at a lever setting [rpm] and travel speed [m/s] under events: ``(TransientResult, EventResponse,
    response table)``; the response is to the first event (or from 0 s without events)."""
    check_run(duration_s, step_s)
    for name, v in (("set_engine_speed_rpm", set_engine_speed_rpm), ("travel_speed_m_per_s", travel_speed_m_per_s)):
        if not (is_finite_number(v) and v > 0):
            raise InputError(f"{name} = {v!r}", column=name, expected="a positive number")
    train = powertrain(calibration, droop, scenario, dynamics)
    program = LoadProgram(float(set_engine_speed_rpm), 0.5,
                          events=(Event("travel_speed", 0.0, value=float(travel_speed_m_per_s)), *events))
    record = max(step_s, min(0.01, duration_s / 500))
    result = simulate_transient(train, program, duration_s, step_s, record_step_s=record)
    start = min((float(np.min(e.start_s)) for e in events), default=0.0)
    response = event_response(result, min(start, result.time_s[-2]))
    table = response.to_frame().assign(assumptions="; ".join(result.assumptions))
    return result, response, table


def transient_stall_map(calibration, droop, levers_rpm, travel_speeds_m_per_s, scenario=None, dynamics=None,
                        max_jam_s=5.0, step_s=5e-3):
    """A stall map over lever settings x travel speeds (:func:`~collector_model.studies.transients.stall_map`)."""
    levers, speeds = np.atleast_1d(levers_rpm), np.atleast_1d(travel_speeds_m_per_s)
    if levers.size * speeds.size > 2500:
        raise InputError(f"a stall map of {levers.size} x {speeds.size} points", column="lever / travel speed",
                         expected="at most 2,500 points")
    check_run(max_jam_s, step_s)
    return stall_map(calibration, droop, levers, speeds, scenario, dynamics, max_jam_s, step_s)


def parse_engine_files(text):
    """``FULL_LOAD.csv:NO_LOAD.csv[:DISPLACEMENT_CC]`` of the command line's ``--engine``."""
    parts = str(text).rsplit(":", 2) if str(text).count(":") >= 2 else str(text).split(":")
    if len(parts) == 3:
        try:
            return parts[0], parts[1], float(parts[2])
        except ValueError:
            parts = [f"{parts[0]}:{parts[1]}", parts[2]]
    if len(parts) != 2:
        raise InputError(f"engine {text!r:.60}", column="--engine", expected="FULL_LOAD.csv:NO_LOAD.csv[:CC]")
    return parts[0], parts[1], None


def engine_sizing(calibration, droop, profile, displacements_cc=(), engine_files=(), include_calibrated=True,
                  scenario=None, limits=None, step_s=5e-3, max_jam_s=5.0, jam_s=0.5):
    """Size engines: the calibrated one, engines scaled to ``displacements_cc`` and engines from
    ``(full_load, no_load, displacement_cc or None)`` files (:func:`~collector_model.studies.engine_sizing.size_engines`)."""
    if len(displacements_cc) + len(engine_files) > 20:
        raise InputError("more than 20 engines to size", expected="at most 20 engines")
    check_run(max_jam_s, step_s)
    candidates = [calibrated_candidate(calibration)] if include_calibrated else []
    if len(displacements_cc):
        candidates += scaled_candidates(calibration, displacements_cc)
    for full, no_load, cc in engine_files:
        candidates.append(candidate_from_files(full, no_load, displacement_cc=cc))
    return size_engines(calibration, droop, candidates, profile, scenario, limits or SizingLimits(), step_s=step_s,
                        max_jam_s=max_jam_s, jam_s=jam_s)


def parse_displacements(text):
    """Displacements [cm3] from a comma-separated text (the page's scaled engines)."""
    out = []
    for i, part in enumerate(p.strip() for p in str(text).split(",")):
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            raise InputError(f"{part!r:.30} is not a displacement", column="displacement_cc", row=i + 1,
                             expected="numbers of cm3, comma separated") from None
        if not (math.isfinite(v) and v > 0):
            raise InputError(f"displacement {v:g} cm3", column="displacement_cc", row=i + 1, expected="above 0")
        out.append(v)
    return out


def page_defaults(calibration):
    """Values the Transients page starts at: lever at the top of the search range [rpm], the example profile's
    time-weighted travel speed [m/s], the run's duration and step [s], the map's levers (START:STOP:STEP from idle
    to rated speed [rpm]) and travel speeds (the profile's span [m/s]) and scaled displacements around the calibrated
    engine's [cm3]."""
    from collector_model.inputs.work_profile import read_work_profile
    from collector_model.studies.ranges import map_range, search_range

    (lo, hi), _ = search_range(calibration)
    (idle, _top), _ = map_range(calibration)
    profile = read_work_profile()
    v = profile.travel_speed_m_per_s
    travel = float(np.round(np.sum(v * profile.time_share), 2))
    cc = getattr(calibration.machine, "displacement_cc", None)
    sizes = ", ".join(f"{f * cc:.0f}" for f in (0.55, 0.7, 0.85, 1.2)) if cc else ""
    return {"lever_rpm": float(hi), "travel_speed_m_per_s": travel, "duration_s": 5.0, "step_s": 0.005,
            "levers": f"{idle:g}:{hi:g}:{max(10.0, round((hi - idle) / 14, -1)):g}",
            "travel_speeds": f"{v.min():g}:{v.max():g}:{max(0.01, round((v.max() - v.min()) / 6, 2)):g}",
            "displacements": sizes}


def fit_dynamics_from_log(calibration, report, source, name=None):
    """Rotating inertia and governor lag identified from a raw log's pressure spikes
    (:func:`~collector_model.fieldlogs.transient_fit.fit_engine_dynamics`); ``source`` as :func:`read_log` takes."""
    from collector_model.fieldlogs import LOG_CHANNELS, read_log
    from collector_model.fieldlogs.transient_fit import FITTED_CHANNELS, fit_engine_dynamics

    # Only the channels the fit uses are read: a fuel or flow header that leaves its unit open is not asked here.
    log = read_log(source, name=name, column_map={c: None for c in LOG_CHANNELS if c not in FITTED_CHANNELS})
    return fit_engine_dynamics(log.data, calibration, droop_of(report))

"""A stall margin as a limit of the fuel-optimal search: the operating points that survive a stone jam of a given
length, checked by the dynamic model only where the search needs them.

A jam of the margin's length is run from rest at each candidate (the lever setting that holds its engine speed
under its load) and watched for a while after it ends; a point survives the margin when it does not stall. Jams
longer than the longest survived stall, so this is ``longest jam survived >= margin`` at one run per point instead
of a bisection. The search checks its candidates in order of fuel, a few per travel speed at a time, until each
travel speed's lowest surviving candidate (and those within the tie tolerance of it) is known.
"""

from __future__ import annotations

import numpy as np

from collector_model.budget import MAX_VALUES, check_budget
from collector_model.errors import InputError
from collector_model.model import governor
from collector_model.model.dynamics import powertrain, stacked_powertrain
from collector_model.model.integration import simulate_transient
from collector_model.model.transient_inputs import Event, LoadProgram

#: Time before a jam starts, at rest [s].
JAM_START_S = 0.2
#: How long after a jam ends a run is watched for a stall [s] (the speed may still fall after the pressure drops).
SETTLE_S = 2.0
#: Integration step of the jam runs [s].
JAM_STEP_S = 0.005
#: Candidates checked per travel speed in the first round (doubled every round).
FIRST_BLOCK = 8


def jam_program(set_engine_speed_rpm, travel_speed_m_per_s, duration_s=np.inf, start_s=JAM_START_S):
    """A stone jam at a lever setting [rpm] and travel speed [m/s]: relief pressure from ``start_s`` for
    ``duration_s`` [s] (``inf``: held). The HST displacement gives the travel speed at rest before the jam."""
    return LoadProgram(set_engine_speed_rpm, 0.5, events=(Event("travel_speed", 0.0, value=travel_speed_m_per_s),
                                                          Event("jam", start_s, duration_s)))


def survives_jam(train, set_engine_speed_rpm, travel_speed_m_per_s, jam_s, step_s=JAM_STEP_S, settle_s=SETTLE_S):
    """Whether each operating point runs through a jam of ``jam_s`` [s] and ``settle_s`` after it without stalling.

    Parameters
    ----------
    train : Powertrain
    set_engine_speed_rpm, travel_speed_m_per_s : array_like
        [rpm], [m/s]; broadcast with ``jam_s``.
    jam_s : array_like
        Jam duration [s].
    step_s, settle_s : float
        [s]
    """
    duration = JAM_START_S + float(np.max(jam_s)) + settle_s
    runs = simulate_transient(train, jam_program(set_engine_speed_rpm, travel_speed_m_per_s, jam_s), duration, step_s,
                              record_step_s=duration)
    return ~runs.stalled


def check_jam_budget(n_candidates, min_stall_margin_s, what, option):
    """Refuse a search whose jam runs could exceed the budget before it allocates: at worst every one of its
    ``n_candidates`` is a jam run of :data:`JAM_STEP_S` steps over the margin [s] and :data:`SETTLE_S` after it
    (:func:`~collector_model.budget.check_budget`; ``what`` and ``option`` name the search and what sets its size)."""
    steps = np.ceil((JAM_START_S + float(min_stall_margin_s) + SETTLE_S) / JAM_STEP_S)
    return check_budget(f"{what}'s stone-jam runs", option, points=n_candidates, steps=steps)


def stall_safe_fuel(fuel, survives, tie_tolerance=0.0):
    """The fuel of a search's candidates with the points that fail ``survives`` taken out (``inf``).

    Candidates are checked in order of fuel, :data:`FIRST_BLOCK` per row at first and twice as many each round,
    until every row's lowest remaining candidate, and every one within ``tie_tolerance`` of it, has been checked;
    candidates left unchecked are dearer and can be no row's optimum.

    Parameters
    ----------
    fuel : ndarray, shape (rows, columns)
        Fuel rate of each candidate [kg/h], ``inf`` where it is not a candidate.
    survives : callable
        ``survives(rows, columns)`` -> bool array: whether those candidates meet the limit.
    tie_tolerance : float
        [-], as :func:`~collector_model.studies.analysis.optimum_table`.
    """
    fuel = np.array(fuel, dtype=float)
    checked = ~np.isfinite(fuel)
    block = FIRST_BLOCK
    while True:
        lowest = fuel.min(axis=1, keepdims=True)
        rows = np.flatnonzero((~checked & (fuel <= lowest * (1.0 + tie_tolerance))).any(axis=1))
        if rows.size == 0:
            return fuel
        unchecked = np.where(checked[rows], np.inf, fuel[rows])
        cols = np.argsort(unchecked, axis=1, kind="stable")[:, :block]
        take = np.isfinite(np.take_along_axis(unchecked, cols, axis=1))
        r, c = np.broadcast_to(rows[:, None], cols.shape)[take], cols[take]
        ok = np.asarray(survives(r, c), dtype=bool)
        checked[r, c] = True
        fuel[r[~ok], c[~ok]] = np.inf
        block *= 2


def stall_safe_allowed(sim, travel_speed_m_per_s, allowed, min_stall_margin_s, calibration, droop, scenario=None,
                       dynamics=None, tie_tolerance=0.0, set_engine_speed_rpm=None):
    """``allowed`` of a (travel speed x engine speed) search narrowed to the points that survive a jam of
    ``min_stall_margin_s`` [s], as far as the optimum needs (:func:`stall_safe_fuel`).

    Several designs' searches are narrowed at once when ``scenario`` is a sequence: one design per leading index of
    the arrays, whose jam runs are integrated together (:func:`~collector_model.model.dynamics.stacked_powertrain`).

    Parameters
    ----------
    sim : SimulationResult
        Shape ``(n_travel, n_speed)`` (or ``(n_designs, n_travel, n_speed)``), at actual engine speeds; its
        ``engine_speed_rpm``, ``engine_power_kw`` and ``fuel_rate_kg_per_h`` are read.
    travel_speed_m_per_s : ndarray, shape (n_travel,)
        [m/s]
    allowed : ndarray of bool
        Candidates before the stall margin, of the search's shape.
    min_stall_margin_s : float
        Shortest jam every candidate must survive [s].
    calibration : Calibration
    droop : GovernorDroop
        The governor's droop (the dynamic model needs it; :func:`~collector_model.model.governor.fit_droop_to_tests`).
    scenario : Scenario or sequence of Scenario, optional
        The design, or one per design.
    dynamics : EngineDynamics, optional
    tie_tolerance : float
        [-]
    set_engine_speed_rpm : ndarray, optional
        The lever setting of each candidate [rpm] where the search is over lever settings; by default the lever
        that holds the candidate's engine speed under its power on the droop.
    """
    if droop is None:
        raise InputError("a stall margin needs the governor's droop", column="min_stall_margin_s",
                         expected="hydraulic tests with lever settings to fit the droop to, or no stall margin")
    many = isinstance(scenario, (list, tuple))
    trains = [powertrain(calibration, droop, sc, dynamics) for sc in (scenario if many else [scenario])]
    shape = np.shape(allowed)
    rows, cols = int(np.prod(shape[:-1])), shape[-1]
    flat = lambda a: np.broadcast_to(a, shape).reshape(rows, cols)  # noqa: E731  (designs x travel speeds as rows)
    v = np.asarray(travel_speed_m_per_s, dtype=float)
    n, power = flat(sim.engine_speed_rpm), flat(sim.engine_power_kw)
    levers = None if set_engine_speed_rpm is None else flat(set_engine_speed_rpm)

    def survives(r, c):
        lever = governor.set_speed_for_engine_speed(n[r, c], power[r, c], droop) if levers is None else levers[r, c]
        with np.errstate(invalid="ignore", divide="ignore"):
            return jam_survival(trains, r // v.size, lever, v[r % v.size], min_stall_margin_s)

    fuel = np.where(flat(allowed), flat(sim.fuel_rate_kg_per_h), np.inf)
    return np.isfinite(stall_safe_fuel(fuel, survives, tie_tolerance)).reshape(shape)


def jam_survival(trains, design, set_engine_speed_rpm, travel_speed_m_per_s, jam_s):
    """:func:`survives_jam` of runs of several power trains (run ``i`` of ``trains[design[i]]``), integrated together
    where the trains differ only in numbers, in calls that each keep within the budget of values.

    Parameters
    ----------
    trains : sequence of Powertrain
    design : ndarray of int, shape (runs,)
    set_engine_speed_rpm, travel_speed_m_per_s : ndarray, shape (runs,)
        [rpm], [m/s]
    jam_s : float
        [s]
    """
    ok = np.empty(np.shape(design), dtype=bool)
    try:
        stacked_powertrain(trains, design[:1])
        groups = [(np.arange(design.size), lambda part: stacked_powertrain(trains, design[part]))]
    except ValueError:  # trains that differ in a curve (an HST tail): integrated apart
        groups = [(np.flatnonzero(design == d), lambda part, t=trains[d]: t) for d in np.unique(design)]
    per_call = max(1, int(MAX_VALUES // np.ceil((JAM_START_S + jam_s + SETTLE_S) / JAM_STEP_S)))
    for group, train in groups:
        for i in range(0, group.size, per_call):
            part = group[i:i + per_call]
            ok[part] = survives_jam(train(part), set_engine_speed_rpm[part], travel_speed_m_per_s[part], jam_s)
    return ok

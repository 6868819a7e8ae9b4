"""Limits an operating point must meet besides full load: conveyor flow, a load margin, no stall at relief."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model import defaults as D
from collector_model.errors import InputError, is_finite_number
from collector_model.model import engine

#: Default largest load factor of the design optimiser [-] (:data:`collector_model.defaults.MAX_LOAD_FACTOR`).
DEFAULT_MAX_LOAD_FACTOR = D.MAX_LOAD_FACTOR
#: Longest stall margin a search may ask for [s]: each candidate it checks is a jam run of that length.
MAX_STALL_MARGIN_S = 10.0
#: Constraint names, in the order a failing profile speed is diagnosed, with what each requires.
CONSTRAINTS = {
    "reachable": "the travel speed is reachable within full load, full displacement and the engine-speed range",
    "min_working_flow": "pump flow at least the working system's minimum",
    "no_stall_risk": "a relief event would not demand more than full-load power (unless a stall margin is asked for)",
    "max_load_factor": "load factor, relief events included (unless a stall margin is asked for), at most the margin",
    "min_stall_margin": "the operating point survives a stone jam of the stall margin without stalling (dynamic model)",
}


@dataclass(frozen=True)
class OperatingLimits:
    """Limits on every operating point.

    Attributes
    ----------
    min_flow_l_per_min : float
        Pump flow the conveyors need [L/min]; 0 for none.
    max_load_factor : float
        Largest engine power over full-load power [-], during relief events too (the engine power a relief
        event demands counts, not only the time-averaged one).
    relief_events : bool
        Whether relief events count: a point at stall risk is refused and the load factor is the one at relief
        pressure (the design optimiser's limits). False: the working pressure's alone (the conveyors' minimum flow
        of maps and optima, which the machine's own top speed may need a relief-event reserve to meet).
    min_stall_margin_s : float
        Shortest stone jam every operating point must survive [s] (the dynamic model's longest jam survived;
        :mod:`~collector_model.studies.stall_limit`); 0 for none. It takes the place of the steady
        ``no_stall_risk`` (relief power within full-load power at the working speed) and of the relief events in
        ``max_load_factor``, which ask a held jam to be carried at that speed where the governor lets the speed
        sag and may ride a jam out.
    """

    min_flow_l_per_min: float = 0.0
    max_load_factor: float = 1.0
    relief_events: bool = True
    min_stall_margin_s: float = 0.0

    def __post_init__(self):
        if not (is_finite_number(self.min_flow_l_per_min) and 0 <= self.min_flow_l_per_min <= 200):
            raise InputError(f"minimum working flow {self.min_flow_l_per_min!r} L/min", column="min_flow_l_per_min",
                             expected="a number from 0 to 200 L/min")
        if not (is_finite_number(self.max_load_factor) and 0 < self.max_load_factor <= 1):
            raise InputError(f"load-factor margin {self.max_load_factor!r}", column="max_load_factor",
                             expected="a number above 0 and at most 1")
        if not (is_finite_number(self.min_stall_margin_s) and 0 <= self.min_stall_margin_s <= MAX_STALL_MARGIN_S):
            raise InputError(f"minimum stall margin {self.min_stall_margin_s!r} s", column="min_stall_margin_s",
                             expected=f"a number from 0 to {MAX_STALL_MARGIN_S:g} s")


def peak_load_factor(sim):
    """Engine power over full-load power [-] at the higher of working and relief pressure."""
    return engine.load_factor(np.maximum(sim.engine_power_kw, sim.relief_engine_power_kw), sim.full_load_power_kw)


def limit_violations(sim, limits):
    """Boolean arrays of the simulation's shape: where each steady limit of :data:`CONSTRAINTS` fails (all but
    ``min_stall_margin``, which jam runs judge: :func:`~collector_model.studies.stall_limit.stall_safe_allowed`).

    ``reachable`` is the simulation's own feasibility; the others are tested everywhere (read them
    where ``reachable`` holds).
    """
    # With a stall margin the dynamic model judges relief events; without relief events only the working pressure.
    steady_relief = limits.relief_events and limits.min_stall_margin_s == 0
    load = peak_load_factor(sim) if steady_relief else engine.load_factor(sim.engine_power_kw, sim.full_load_power_kw)
    return {
        "reachable": ~np.asarray(sim.feasible),
        "min_working_flow": np.asarray(sim.pump_flow_l_per_min) < limits.min_flow_l_per_min * (1 - 1e-12),
        "no_stall_risk": np.asarray(sim.stall_risk) & steady_relief,
        "max_load_factor": load > limits.max_load_factor,
    }


def allowed_points(sim, limits=None):
    """Where the machine can run and, with ``limits``, meets all of them (bool array of the simulation's shape)."""
    if limits is None:
        return np.asarray(sim.feasible)
    return ~np.logical_or.reduce(list(np.broadcast_arrays(*limit_violations(sim, limits).values())))

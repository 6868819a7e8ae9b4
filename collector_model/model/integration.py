"""Integrating the dynamic model: a vectorised fixed-step scheme over many runs, and scipy's solve_ivp for one.

Both integrate the same right-hand side (:func:`rates`): engine speed and rack, and, as three more states, the
engine energy, the load energy and the fuel burnt, so that each run's energy balance
``J (w_end^2 - w_0^2) / 2 = E_engine - E_load`` can be checked. A run stalls when engine speed falls below
the lowest stable speed; from then on it stays where it stalled (engine off, loads off).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from collector_model.budget import check_budget
from collector_model.errors import InputError
from collector_model.model import dynamics as dyn
from collector_model.model import engine
from collector_model.model.transient_inputs import LoadProgram, LoggedSeries

#: Quantities recorded along a run, in table order.
RECORDED = ("engine_speed_rpm", "rack", "engine_torque_nm", "pump_torque_nm", "hst_input_torque_nm",
            "fuel_rate_kg_per_h", "engine_energy_kj", "load_energy_kj", "fuel_kg")
#: Stage times of the fixed-step scheme within a step, as fractions of it: the first and last are moved inside the
#: step by a hair so that inputs jumping on the step grid (events) are seen on the step they belong to.
_STAGE_FRACTIONS = (1e-9, 0.5, 0.5, 1.0 - 1e-9)


@dataclass(frozen=True, eq=False)
class TransientResult:
    """Recorded runs of the dynamic model.

    Attributes
    ----------
    time_s : ndarray, shape (m,)
    engine_speed_rpm, rack, engine_torque_nm, pump_torque_nm, hst_input_torque_nm, fuel_rate_kg_per_h : ndarray
        Shape ``(m, *runs)``, units in the names.
    engine_energy_kj, load_energy_kj, fuel_kg : ndarray
        Integrated from the start, shape ``(m, *runs)``.
    stalled : ndarray of bool
        Shape ``runs``.
    stall_time_s : ndarray
        When speed fell below the lowest stable speed [s]; NaN where it did not.
    rotating_inertia_kg_m2 : float
    method : str
        ``"fixed-step RK4, h = ..."`` or ``"solve_ivp ..."``.
    assumptions : tuple of str
        Default constants the runs used (not specified, not identified).
    """

    time_s: np.ndarray
    engine_speed_rpm: np.ndarray
    rack: np.ndarray
    engine_torque_nm: np.ndarray
    pump_torque_nm: np.ndarray
    hst_input_torque_nm: np.ndarray
    fuel_rate_kg_per_h: np.ndarray
    engine_energy_kj: np.ndarray
    load_energy_kj: np.ndarray
    fuel_kg: np.ndarray
    stalled: np.ndarray
    stall_time_s: np.ndarray
    rotating_inertia_kg_m2: float
    method: str
    assumptions: tuple = ()

    @property
    def load_torque_nm(self):
        return self.pump_torque_nm + self.hst_input_torque_nm

    def energy_balance_residual(self):
        """``(E_engine - E_load) - (KE_end - KE_0)`` over each run [kJ], and its size relative to ``E_engine`` [-]."""
        ke = dyn.rotational_kinetic_energy(self.engine_speed_rpm, self.rotating_inertia_kg_m2)
        resid = (self.engine_energy_kj[-1] - self.load_energy_kj[-1]) - (ke[-1] - ke[0])
        return resid, np.abs(resid) / np.maximum(np.abs(self.engine_energy_kj[-1]), 1e-12)

    def run(self, index=()):
        """One run as a table over time (``index`` into the runs' shape)."""
        idx = (slice(None), *np.atleast_1d(index)) if np.ndim(index) or index != () else (slice(None),)
        frame = pd.DataFrame({"time_s": self.time_s, **{q: getattr(self, q)[idx] for q in RECORDED}})
        frame.insert(5, "load_torque_nm", frame["pump_torque_nm"] + frame["hst_input_torque_nm"])
        return frame


def _input_terms(train, n_set, x, p, tq):
    """Terms of the inputs alone: droop slope at the lever [rpm/kW], HST efficiency [-] and the load torques that do
    not depend on engine speed [N m]: the fixed pump's (its flow is proportional to engine speed) and the HST's
    (travel speed is too), evaluated at the lever speed; the variable pump's torque is left to the state (None)."""
    k, eta = np.maximum(dyn.droop_slope(n_set, train.droop), 1e-12), dyn.hst_efficiency(x, train)
    t_pump = None if train.pump == "variable" else dyn.pump_torque(p, n_set, train)
    return n_set, k, p, t_pump, dyn.hst_input_torque(tq, x, n_set, train, efficiency=eta)


def _rates(train, terms, n, r):
    n_set, k, p, t_pump, t_hst = terms
    if t_pump is None:
        t_pump = dyn.pump_torque(p, n, train)
    t_full = dyn.full_load_torque(n, train.full_load)
    t_e = dyn.engine_torque_from_rack(r, t_full)
    t_load = t_pump + t_hst
    d = train.dynamics
    dn = dyn.crankshaft_acceleration(t_e, t_load, d.rotating_inertia_kg_m2)
    p_full = dyn.shaft_power(t_full, n)
    dr = dyn.rack_rate(dyn.governor_rack_demand(n_set, n, k, p_full), r, d.governor_time_constant_s)
    p_e = r * p_full  # = shaft_power(t_e, n), the rack's share of full-load power
    return dn, dr, p_e, dyn.shaft_power(t_load, n), engine.fuel_rate(n, p_e, train.willans), t_e, t_pump, t_hst


def rates(train, program, t, n, r):
    """Right-hand side at time ``t`` [s] of a resolved program: ``(dN/dt [rpm/s], dr/dt [1/s], P_e [kW],
    P_load [kW], fuel [kg/h], T_e, T_pump, T_hst [N m])`` at engine speed ``n`` [rpm] and rack ``r`` [-]."""
    return _rates(train, _input_terms(train, *program.inputs(t)), n, r)


def initial_state(train, program, engine_speed_rpm=None, rack=None):
    """Engine speed [rpm] and rack [-] at rest on the droop under the inputs at 0 s (or as given).

    The rack is capped at 1: a run that starts overloaded decelerates from its first step.
    """
    n_set, x, p, tq = program.inputs(0.0)
    shape = program.shape
    n = dyn.steady_engine_speed(n_set, p, tq, x, train) if engine_speed_rpm is None else engine_speed_rpm
    n = np.broadcast_to(np.asarray(n, dtype=float), shape).copy()
    if rack is None:
        t_pump, t_hst = dyn.load_torque(p, tq, x, n, train)
        rack = np.minimum(dyn.steady_rack(n, t_pump + t_hst, train.full_load), 1.0)
    return n, np.broadcast_to(np.asarray(rack, dtype=float), shape).copy()


def _check(train, program, duration_s, step_s, what, option):
    n_steps = dyn.check_positive_step(step_s, duration_s)
    program = program.resolved(train)
    check_budget(what, option, points=math.prod(program.shape), steps=n_steps)
    return program, n_steps


def simulate_transient(train, program, duration_s, step_s=1e-3, record_step_s=None, engine_speed_rpm=None, rack=None):
    """Integrate many runs at once by the classical fixed-step Runge-Kutta scheme (RK4), vectorised over the runs.

    Parameters
    ----------
    train : Powertrain
    program : LoadProgram
        Its arrays broadcast to the runs' shape (any shape).
    duration_s : float
        [s]
    step_s : float, default 1 ms
        Integration step [s]; events should start and end on its grid (they are then integrated exactly as steps).
    record_step_s : float, optional
        Interval of the recorded samples [s], a multiple of ``step_s`` (default: every step).
    engine_speed_rpm, rack : array_like, optional
        Initial state; default at rest on the droop under the inputs at 0 s.

    Returns
    -------
    TransientResult
    """
    program, n_steps = _check(train, program, duration_s, step_s, "the transient runs", "the runs, duration or step")
    h = duration_s / n_steps
    every = 1 if record_step_s is None else max(1, int(round(record_step_s / h)))
    n, r = initial_state(train, program, engine_speed_rpm, rack)
    shape = n.shape
    energy = [np.zeros(shape) for _ in range(3)]  # engine [kJ], load [kJ], fuel [kg]
    stalled = np.zeros(shape, dtype=bool)
    stall_time = np.full(shape, np.nan)
    n_min = train.dynamics.min_stable_speed_rpm
    records = {q: [] for q in RECORDED}

    def record(terms):
        alg = _rates(train, terms, n, r)
        running = ~stalled
        values = (n, r, alg[5] * running, alg[6] * running, alg[7] * running, alg[4] * running, *energy)
        for q, v in zip(RECORDED, values, strict=True):
            records[q].append(np.array(v, dtype=float))

    # The inputs' own terms (HST curve, droop at the lever) are evaluated for a chunk of steps at once, over
    # time and runs together; only the terms of the state are evaluated step by step.
    any_stalled = False
    chunk = max(1, min(n_steps, int(2e6 // max(1, 3 * math.prod(shape)))))
    for k0 in range(0, n_steps, chunk):
        ks = np.arange(k0, min(k0 + chunk, n_steps))
        times = ((ks[:, None] + np.array([_STAGE_FRACTIONS[0], 0.5, _STAGE_FRACTIONS[3]])) * h).ravel()
        over = _input_terms(train, *program.inputs_over(times))

        def at(j, c, over=over):
            return tuple(None if v is None else v[3 * j + c] for v in over)

        if k0 == 0:
            record(at(0, 0))
        for j, k in enumerate(ks):
            running = ~stalled if any_stalled else True
            acc = [0.0] * 5
            kn = kr = 0.0
            for i, stage in enumerate((0, 1, 1, 2)):
                a = (0.0, 0.5, 0.5, 1.0)[i]
                dn, dr, p_e, p_l, fuel = _rates(train, at(j, stage), n + a * h * kn, r + a * h * kr)[:5]
                if any_stalled:
                    dn, dr, p_e, p_l, fuel = (v * running for v in (dn, dr, p_e, p_l, fuel))
                kn, kr = dn, dr
                w = (1 / 6, 1 / 3, 1 / 3, 1 / 6)[i]
                for m, v in enumerate((dn, dr, p_e, p_l, fuel / 3600.0)):
                    acc[m] = acc[m] + w * v
            n_new = n + h * acc[0]
            r = r + h * acc[1]
            for m in range(3):
                energy[m] = energy[m] + h * acc[2 + m]
            newly = (n_new < n_min) & ~stalled
            if newly.any():
                stall_time[newly] = k * h + h * (n[newly] - n_min) / (n[newly] - n_new[newly])
                stalled |= newly
                any_stalled = True
            n = n_new
            if (k + 1) % every == 0 or k + 1 == n_steps:
                record(at(j, 2))
    times = np.minimum(np.arange(len(records["rack"])) * every * h, duration_s)
    return TransientResult(times, *(np.stack(records[q]) for q in RECORDED), stalled, stall_time,
                           train.dynamics.rotating_inertia_kg_m2, f"fixed-step RK4, h = {h:g} s",
                           train.dynamics.assumptions)


def simulate_transient_ivp(train, program, duration_s, record_step_s=1e-2, rtol=1e-10, atol=1e-10,
                           engine_speed_rpm=None, rack=None, method="RK45"):
    """Integrate one run with :func:`scipy.integrate.solve_ivp`, piece by piece between the events' breakpoints.

    Parameters as :func:`simulate_transient`; the program must describe one run (shape ``()``).

    Returns
    -------
    TransientResult
        Recorded every ``record_step_s``.
    """
    program, _ = _check(train, program, duration_s, record_step_s, "the transient run", "the duration or step")
    if program.shape != ():
        raise InputError(f"solve_ivp integrates one run at a time, not {program.shape}", expected="scalar inputs")
    n0, r0 = initial_state(train, program, engine_speed_rpm, rack)
    n_min = train.dynamics.min_stable_speed_rpm
    t_rec = np.linspace(0.0, duration_s, dyn.check_positive_step(record_step_s, duration_s) + 1)
    cuts = program.breakpoints()
    edges = np.unique(np.concatenate([[0.0], cuts[(cuts > 0) & (cuts < duration_s)], [duration_s]]))
    y = np.array([float(n0), float(r0), 0.0, 0.0, 0.0])
    out = np.full((t_rec.size, 5), np.nan)
    stall_time = np.nan

    def stall(t, y):
        return y[0] - n_min
    stall.terminal, stall.direction = True, -1

    for a, b in zip(edges[:-1], edges[1:], strict=True):
        lo, hi = a + 1e-12 * max(1.0, b), b - 1e-12 * max(1.0, b)  # inputs of the open piece: events jump at its ends

        def f(t, y, lo=lo, hi=hi):
            dn, dr, p_e, p_l, fuel = rates(train, program, min(max(t, lo), hi), y[0], y[1])[:5]
            return [float(dn), float(dr), float(p_e), float(p_l), float(fuel) / 3600.0]

        inside = (t_rec >= a) & (t_rec <= b)
        sol = solve_ivp(f, (a, b), y, method=method, rtol=rtol, atol=atol, events=stall, dense_output=True)
        if sol.status == 1:  # stalled: frozen from the stall on
            stall_time = float(sol.t_events[0][0])
            y = sol.y_events[0][0]
            before = inside & (t_rec <= stall_time)
            out[before] = sol.sol(t_rec[before]).T
            out[t_rec > stall_time] = y
            break
        out[inside] = sol.sol(t_rec[inside]).T
        y = sol.y[:, -1]
    stalled = np.isfinite(stall_time)
    n, r = out[:, 0], out[:, 1]
    # algebraic quantities as the fixed-step scheme records them: left limits (at 0 s the right limit)
    t_alg = np.where(t_rec > 0, t_rec - 1e-9 * record_step_s, 1e-9 * record_step_s)
    alg = [rates(train, program, t, n_i, r_i) for t, n_i, r_i in zip(t_alg, n, r, strict=True)]
    off = stalled & (t_rec > stall_time)
    pick = lambda j: np.where(off, 0.0, np.array([float(v[j]) for v in alg]))  # noqa: E731
    return TransientResult(t_rec, n, r, pick(5), pick(6), pick(7), pick(4), out[:, 2], out[:, 3], out[:, 4],
                           np.array(stalled), np.array(stall_time), train.dynamics.rotating_inertia_kg_m2,
                           f"solve_ivp {method}, rtol {rtol:g}", train.dynamics.assumptions)


def replay_series(train, series, set_engine_speed_rpm, step_s=None, segment_s=20.0, warmup_s=5.0, record_step_s=None):
    """Replay a long logged series through the dynamic model, its segments integrated side by side.

    The series is cut into segments of ``segment_s`` that are integrated at once as runs of
    :func:`simulate_transient`; each starts ``warmup_s`` early at rest on the droop under the inputs there, and
    its warm-up is dropped. The model forgets its initial state within a few closed-loop time constants (tenths of
    a second), so after a warm-up of seconds the segments join the single serial run to rounding.

    Parameters
    ----------
    train : Powertrain
    series : LoggedSeries
        One run (values shaped ``(m,)``).
    set_engine_speed_rpm : float
        Lever setting [rpm] (or the series' own ``set_engine_speed_rpm``).
    step_s : float, optional
        Integration step [s]; default the series' median sampling interval.
    segment_s, warmup_s : float
        [s]
    record_step_s : float, optional
        [s], a multiple of the step (default every step).

    Returns
    -------
    TransientResult
        On the step grid from the series' first time.
    """
    t = series.time_s
    h = float(np.median(np.diff(t))) if step_s is None else float(step_s)
    total = float(t[-1] - t[0])
    n_seg = max(1, int(math.ceil(total / segment_s - 1e-9)))
    per = int(round(segment_s / h))
    warm = int(round(warmup_s / h))
    grid = (np.arange(per + warm + 1) - warm) * h  # time of each segment relative to its own start
    starts = t[0] + np.arange(n_seg) * per * h
    names = ("pump_pressure_bar", "sprocket_torque_nm", "displacement_ratio", "set_engine_speed_rpm")
    stacked = {}
    for name in names:
        v = getattr(series, name)
        if v is not None:
            stacked[name] = np.interp(starts[None, :] + grid[:, None], t, v)
    seg_series = LoggedSeries(grid - grid[0], **stacked)
    check_budget("the log replay", "the log's length or the step", points=n_seg, steps=grid.size)
    res = simulate_transient(train, LoadProgram(set_engine_speed_rpm, 0.0, series=seg_series), grid[-1] - grid[0], h,
                             record_step_s)
    every = max(1, int(round((record_step_s or h) / h)))
    first = warm // every
    n_keep = int(math.floor(total / (every * h) + 1e-9)) + 1

    def stitch(a, cumulative=False):
        a = a - a[first] if cumulative else a
        body = [a[first:, 0]] + [a[first + 1:, j] for j in range(1, a.shape[1])]
        if cumulative:
            offsets = np.cumsum([0.0] + [b[-1] for b in body[:-1]])
            body = [b + o for b, o in zip(body, offsets, strict=True)]
        return np.concatenate(body)[:n_keep]

    out = {q: stitch(getattr(res, q), q in ("engine_energy_kj", "load_energy_kj", "fuel_kg")) for q in RECORDED}
    stall = res.stall_time_s + starts - t[0] - warm * h
    stalled = res.stalled & (stall >= 0)
    first_stall = np.nanmin(np.where(stalled, stall, np.nan)) if stalled.any() else np.nan
    return TransientResult(t[0] + np.arange(n_keep) * every * h, *(out[q] for q in RECORDED),
                           np.array(bool(stalled.any())), np.array(first_stall), res.rotating_inertia_kg_m2,
                           f"{res.method}, {n_seg} segments of {segment_s:g} s side by side", res.assumptions)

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
#: Weights of the four stages' rates in a step of the fixed-step scheme.
_RK4_WEIGHTS = np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6])
#: Steps x runs of a chunk of the fixed-step scheme (its input terms and energies are evaluated a chunk at a time).
_CHUNK_POINTS = 2 ** 16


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
    P_load [kW], fuel [kg/h], T_e, T_pump, T_hst [N m])`` at engine speed ``n`` [rpm] and rack ``r`` [-].

    Parameters
    ----------
    train : Powertrain
        Resolved power train.
    program : LoadProgram
        Load program, already :meth:`~LoadProgram.resolved` against ``train``.
    t : float or ndarray
        Time [s]; or times shaped ``(m,) + (1,) * ndim`` for runs of ``ndim`` axes, ``n`` and ``r`` then shaped
        ``(m, *runs)`` (:meth:`~LoadProgram.inputs`).
    n : array_like
        Engine speed [rpm], of the runs' shape.
    r : array_like
        Fuel rack [-], of the runs' shape.
    """
    return _rates(train, _input_terms(train, *program.inputs(t)), n, r)


def initial_state(train, program, engine_speed_rpm=None, rack=None):
    """Engine speed [rpm] and rack [-] at rest on the droop under the inputs at 0 s (or as given).

    The rack is capped at 1: a run that starts overloaded decelerates from its first step.

    Parameters
    ----------
    train : Powertrain
        Resolved power train.
    program : LoadProgram
        Load program, already :meth:`~LoadProgram.resolved` against ``train``; its shape is the runs' shape.
    engine_speed_rpm : array_like, optional
        Initial engine speed [rpm], broadcast to the runs' shape; default
        :func:`~collector_model.model.dynamics.steady_engine_speed` under the inputs at 0 s.
    rack : array_like, optional
        Initial fuel rack [-], broadcast to the runs' shape; default the rack holding that speed against the loads.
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
    engine_speed_rpm : array_like, optional
        Initial engine speed [rpm]; default at rest on the droop under the inputs at 0 s.
    rack : array_like, optional
        Initial fuel rack [-]; default the rack holding that speed against the loads at 0 s.

    Returns
    -------
    TransientResult
    """
    program, n_steps = _check(train, program, duration_s, step_s, "the transient runs", "the runs, duration or step")
    h = duration_s / n_steps
    every = 1 if record_step_s is None else max(1, int(round(record_step_s / h)))
    n0, r0 = initial_state(train, program, engine_speed_rpm, rack)
    shape, size = n0.shape, n0.size
    flat = lambda v: np.broadcast_to(np.asarray(v, dtype=float), shape).reshape(size)  # noqa: E731
    d = train.dynamics
    inv_jr, inv_tau, n_min = 1.0 / (flat(d.rotating_inertia_kg_m2) * dyn.RAD_PER_S_PER_RPM), \
        1.0 / flat(d.governor_time_constant_s), flat(d.min_stable_speed_rpm)
    n_min_top = float(n_min.max())
    torque = _torque_kernel(train.full_load, size)
    energy = np.zeros((3, size))  # engine [kJ], load [kJ], fuel [kg]
    stalled = np.zeros(size, dtype=bool)
    stall_time = np.full(size, np.nan)
    n_rec = 1 + n_steps // every + (n_steps % every > 0)  # 0 s, every ``every`` steps and the last step
    records = {q: np.empty((n_rec, *shape)) for q in RECORDED}  # filled in place, row by row
    filled = 0

    def record(terms, ys, energies, off):
        # in the runs' own shape, which per-run dynamic constants broadcast against
        full = lambda v: None if v is None else v.reshape(-1, *shape)  # noqa: E731
        n, r, running = full(ys[:, 0]), full(ys[:, 1]), full(~off)
        alg = _rates(train, tuple(full(v) for v in terms), n, r)
        values = (n, r, alg[5] * running, alg[6] * running, alg[7] * running, alg[4] * running,
                  *(full(e) for e in np.moveaxis(energies, 1, 0)))
        nonlocal filled
        for q, v in zip(RECORDED, values, strict=True):
            records[q][filled:filled + n.shape[0]] = v
        filled += n.shape[0]

    def finish(m, over, t_fixed, rec, any_stalled):
        """Energies and fuel of a chunk of steps, and its records."""
        nonlocal energy
        increments = _stage_energies(train, ys[:m, :, 1], ys[:m, :, 2], t_full[:m], ys[:m, :, 0],
                                     live[:m] if any_stalled else None, h, energy, work)
        energy = increments[-1].copy()
        if rec:
            js = np.array([r[0] for r in rec])
            record(tuple(None if v is None else v[3 * js + 2] for v in over), ys[js + 1, 0, 1:], increments[js],
                   np.stack([r[1] for r in rec]))

    # The inputs' own terms (HST curve, droop at the lever, speed-independent load torques) are evaluated for a chunk
    # of steps at once, over time and runs together; the step loop evaluates only the state's terms, and keeps each
    # stage's state and full-load torque so that powers and fuel, which do not feed back, are evaluated after it over
    # the whole chunk.
    chunk = max(1, min(n_steps, _CHUNK_POINTS // size))
    stepper = _Stepper(chunk, size, h, torque, inv_jr, inv_tau, None if train.pump != "variable" else train)
    ys, t_full, states = stepper.ys, stepper.t_full, stepper.states
    changed, any_of, lowest = np.empty((2, size), dtype=bool), np.logical_or.reduce, np.minimum.reduce
    live = np.ones((chunk, size), dtype=bool)
    work = (*np.empty((4, chunk, 4, size)), np.empty((chunk, 3, size)))
    ys[0, 0, 1:] = np.stack([flat(n0), flat(r0)])
    any_stalled = False
    held = None  # the chunk's distinct inputs
    for k0 in range(0, n_steps, chunk):
        m = min(chunk, n_steps - k0)
        times = ((np.arange(k0, k0 + m)[:, None] + np.array([_STAGE_FRACTIONS[0], 0.5, _STAGE_FRACTIONS[3]])) * h)
        # each term at the shape it varies over (a run's constant is not repeated over time), then seen as rows
        inputs = program.inputs(times.reshape((-1,) + (1,) * len(shape)))
        new_row, first = _distinct_rows(inputs, len(shape), 3 * m)
        distinct = [m, new_row, *(_rows(v, first, len(shape)) for v in inputs)]
        # the input terms and rows of the chunk before hold if its inputs were these (between events, most chunks)
        if held is None or not all(np.array_equal(a, b) for a, b in zip(distinct, held, strict=True)):
            held = distinct
            terms = _input_terms(train, *distinct[2:])
            t_fixed = None if terms[3] is None else terms[3] + terms[4]
            group = np.cumsum(new_row) - 1  # each row's distinct row
            over, (t_fixed,) = ([None if v is None else np.broadcast_to(_rows(v, group, len(shape)),
                                                                         (3 * m, *shape)).reshape(3 * m, size)
                                 for v in vs] for vs in (terms, (t_fixed,)))
            # a step may repeat the one before when its inputs are those of the step before (see below)
            by_step = new_row.reshape(m, 3)
            repeatable = np.zeros(m, dtype=bool)
            repeatable[1:] = ~(by_step[1:].any(axis=1) | by_step[:-1, 1:].any(axis=1))
            repeatable = repeatable.tolist() + [False]
            stepper.load_rows(m, over, t_fixed)
        if k0 == 0:
            record(tuple(None if v is None else v[:1] for v in over), ys[:1, 0, 1:].copy(), energy[None],
                   stalled[None].copy())
        rec = []
        live[:m] = True
        still = False  # whether the last step left every run's state as it was (bit for bit)
        for j in range(m):
            running = ~stalled if any_stalled else None
            y, y_next = states[j]
            if still and repeatable[j]:
                # the same state under the same inputs: the step repeats the one before to the bit
                ys[j] = ys[j - 1]
                t_full[j] = t_full[j - 1]
                y_next[...] = y
            else:
                stepper.step(j, running)
            still = repeatable[j + 1] and not any_of(np.not_equal(y_next, y, changed), None)
            if any_stalled or lowest(y_next[0]) < n_min_top:
                below = y_next[0] < n_min
                if running is not None:
                    live[j] = running
                newly = below & ~stalled
                n_old = y[0]  # speed at the step's start
                drop = n_old[newly] - y_next[0][newly]
                stall_time[newly] = (k0 + j) * h + h * (n_old[newly] - n_min[newly]) / drop
                stalled |= newly
                any_stalled = True
                still = still and not newly.any()  # a run stopping changes the next step's rates
            if (k0 + j + 1) % every == 0 or k0 + j + 1 == n_steps:
                rec.append((j, stalled.copy()))
        finish(m, over, t_fixed, rec, any_stalled)
        ys[0, 0, 1:] = ys[m, 0, 1:]
    times = np.minimum(np.arange(n_rec) * every * h, duration_s)
    out = (records[q] for q in RECORDED)
    return TransientResult(times, *out, stalled.reshape(shape), stall_time.reshape(shape),
                           train.dynamics.rotating_inertia_kg_m2, f"fixed-step RK4, h = {h:g} s",
                           train.dynamics.assumptions)


def _distinct_rows(inputs, ndim, rows):
    """Which of the ``rows`` rows (times) of the inputs (arrays shaped ``(rows, *runs)``, or without the time axis,
    or with one row) differ from the row before, and the indices of those rows: their terms are evaluated once
    (between events the inputs hold)."""
    timed = [v for v in inputs if np.ndim(v) == ndim + 1 and np.shape(v)[0] > 1]
    new = np.zeros(rows, dtype=bool)
    new[0] = True
    for v in timed:
        new[1:] |= (v[1:] != v[:-1]).reshape(rows - 1, -1).any(axis=1)
    return new, np.flatnonzero(new)


def _rows(v, index, ndim):
    """Rows ``index`` of an input or term with a time axis (one more than the runs' ``ndim``), else ``v``."""
    return v[index] if np.ndim(v) == ndim + 1 and np.shape(v)[0] > 1 else v


def _torque_kernel(full_load, size):
    """Full-load torque [N m] of ``size`` speeds into a given array, ``torque(n, out)``: by
    :func:`~collector_model.model.dynamics._full_load_torque_kernel` where the curve has a table, else by the curve."""
    table = dyn._torque_table(full_load)
    if table is None:
        return lambda n, out: np.copyto(out, dyn.full_load_torque(n, full_load))
    return dyn._full_load_torque_kernel(table, size)


def _stage_energies(train, n, r, t_full, t_load, live, h, energy, work):
    """Engine energy [kJ], load energy [kJ] and fuel [kg] after each step, shaped ``(steps, 3, runs)``, from the
    state ``n``, ``r``, the full-load torque and the load torque at each stage (shaped ``(steps, 4, runs)``), the
    runs still running at each step (None: all) and the energies before.

    The formulas of :func:`_rates` (shaft power, :func:`~collector_model.model.engine.fuel_rate`) with fewer calls
    (equal to rounding), into ``work``: four arrays of at least the stages' shape and one of at least
    ``(steps, 3, runs)`` (temporaries the size of a chunk cost more to allocate than to fill)."""
    m = n.shape[0]
    w, p_e, q_a, fuel, increments = (a[:m] for a in work)
    np.multiply(n, dyn.RAD_PER_S_PER_RPM / 1000.0, out=w)  # shaft power per N m at each speed [kW/(N m)]
    np.multiply(t_full, w, out=p_e)
    p_e *= r  # = shaft_power(T_e, N), the rack's share of full-load power
    # engine.fuel_rate in kg/s, its polynomials in w rather than krpm (their coefficients scaled once, not the speeds
    # at every stage, and a contiguous array read rather than the state's strided rows): the Willans slope B(N) by
    # Horner times P_e, plus the no-load rate Q_a(N)
    line, per_s, krpm_per_w = train.willans, 1.0 / 3600.0, 1.0 / dyn.RAD_PER_S_PER_RPM
    coeffs = [c * krpm_per_w ** k * per_s for k, c in enumerate(line.slope_coeffs_kg_per_kwh)]
    fuel.fill(coeffs[-1])
    for c in coeffs[-2::-1]:
        fuel *= w
        fuel += c
    fuel *= p_e
    np.multiply(w, line.no_load.slope_kg_per_h_per_krpm * krpm_per_w * per_s, out=q_a)
    q_a += line.no_load.intercept_kg_per_h * per_s
    fuel += q_a
    np.multiply(t_load, w, out=w)  # load power [kW]
    for q, v in enumerate((p_e, w, fuel)):
        if live is not None:
            v *= live[:, None]
        np.matmul(_RK4_WEIGHTS * h, v, out=increments[:, q])
    increments[0] += energy
    for j in range(1, m):  # the running sum over steps (numpy's cumsum over a leading axis is far slower)
        np.add(increments[j - 1], increments[j], out=increments[j])
    return increments


class _Stepper:
    """The fixed-step scheme's steps within a chunk, in arrays allocated once with their row views made once: at a
    thousand runs a numpy call costs more than its arithmetic, and making a view or converting a Python number
    costs as much as a call.

    ``ys[j, i]`` holds, at stage ``i`` of step ``j``, the load torque [N m] and the state (engine speed [rpm], rack
    [-]), in rows in that order, so that the state's rows and the rows (load torque, rack) that the rates subtract
    are both views; ``ys[j + 1, 0, 1:]`` is the state after step ``j``. Each stage's rates are kept already times the
    step fraction of the next stage, ``a k`` (``a`` = h/2, h/2, h), so that a stage's state is one addition; the
    RK4 sum weighs them accordingly.
    """

    def __init__(self, chunk, size, h, torque, inv_jr, inv_tau, variable_pump_train=None):
        self.ys, self.t_full = np.empty((chunk + 1, 4, 3, size)), np.empty((chunk, 4, size))
        self.rows = np.empty((2, 3 * chunk, size))  # lever [rpm], droop slope times full-load power per torque
        self.ks, self.acc = np.empty((4, 2, size)), np.empty(2 * size)
        self.ks_rows = self.ks.reshape(4, 2 * size)
        fractions = np.array([0.5, 0.5, 1.0, 1.0]) * h  # the next stage's step fraction; the last one's is h
        self.weights = _RK4_WEIGHTS * h / fractions
        scales = [np.stack([inv_jr * f, inv_tau * f]) for f in fractions]
        self.torque, self.train = torque, variable_pump_train
        self.scratch = np.empty(size), np.zeros(size), np.ones(size)
        ys, ks = self.ys, self.ks
        # per stage: the step's state, the previous stage's rates, the stage's state (and its speed, and its rows in
        # the order rack, speed), the rows (load torque, rack) the rates subtract, full-load torque, the input rows,
        # the scale, the rates and the input row's index
        self.views = [[(ys[j, 0, 1:], ks[i - 1] if i else None, ys[j, i, 1:], ys[j, i, 1], ys[j, i, 2:0:-1],
                        ys[j, i, ::2], self.t_full[j, i], self.rows[0, row], self.rows[1, row], scales[i], ks[i],
                        ks[i, 1], row)
                       for i, row in enumerate(3 * j + np.array((0, 1, 1, 2)))] for j in range(chunk)]
        self.states = [(ys[j, 0, 1:], ys[j + 1, 0, 1:]) for j in range(chunk)]  # each step's state and the next
        self.acc_rows = self.acc.reshape(2, size)
        self.p = self.t_hst = None

    def load_rows(self, m, over, t_fixed):
        """The input terms of a chunk of ``m`` steps (rows of :func:`_input_terms`, three per step)."""
        n_set, k_droop, self.p, _, self.t_hst = over
        np.copyto(self.rows[0, :3 * m], n_set)
        np.multiply(k_droop, dyn.RAD_PER_S_PER_RPM / 1000.0, out=self.rows[1, :3 * m])
        if t_fixed is not None:
            by_step = t_fixed.reshape(m, 3, -1)
            for i, row in enumerate((0, 1, 1, 2)):
                self.ys[:m, i, 0] = by_step[:, row]

    def step(self, j, running=None):
        """Step ``j`` of the chunk; ``running``: runs still running (the others' rates are zero), None: all.

        Each stage evaluates ``(dN/dt, dr/dt)`` of :func:`_rates` (times the step fraction), the same formulas in
        as few numpy calls as it takes, with the full-load torque kept: the rows (rack, speed) times full-load
        torque give the engine torque and, times the droop slope, the rack demand's denominator in one call."""
        torque, train = self.torque, self.train
        s, zero, one = self.scratch
        mul, sub = np.multiply, np.subtract
        for y, prev, y_s, n, rn, subtracted, t_full, n_set, k_power, scale, out, dr, row in self.views[j]:
            if prev is not None:
                np.add(y, prev, y_s)
            if train is not None:  # a variable pump's torque follows the speed
                np.add(dyn.pump_torque(self.p[row], n, train), self.t_hst[row], subtracted[0])
            torque(n, t_full)
            mul(rn, t_full, out)  # engine torque from the rack; full-load torque times speed
            mul(dr, k_power, dr)  # droop slope times full-load power
            sub(n_set, n, s)
            np.divide(s, dr, dr)
            np.maximum(dr, zero, out=dr)
            np.minimum(dr, one, out=dr)  # governor rack demand
            sub(out, subtracted, out)  # torque balance; rack demand less rack
            mul(out, scale, out)  # crankshaft acceleration, rack rate
            if running is not None:
                mul(out, running, out)
        np.matmul(self.weights, self.ks_rows, out=self.acc)  # the RK4 sum h (k1 + 2 k2 + 2 k3 + k4) / 6
        y, y_next = self.states[j]
        np.add(y, self.acc_rows, y_next)


def simulate_transient_ivp(train, program, duration_s, record_step_s=1e-2, rtol=1e-10, atol=1e-10,
                           engine_speed_rpm=None, rack=None, method="RK45"):
    """Integrate one run with :func:`scipy.integrate.solve_ivp`, piece by piece between the events' breakpoints.

    Parameters
    ----------
    train : Powertrain
        Resolved power train (:func:`~collector_model.model.dynamics.powertrain`).
    program : LoadProgram
        One run: its arrays are scalars (shape ``()``).
    duration_s : float
        Duration of the run [s].
    record_step_s : float, default 10 ms
        Interval of the recorded samples [s], at most ``duration_s``.
    rtol, atol : float, default 1e-10
        Relative [-] and absolute tolerances of :func:`scipy.integrate.solve_ivp`, the absolute one in each state's
        unit (engine speed [rpm], rack [-], energies [kJ], fuel [kg]).
    engine_speed_rpm : float, optional
        Initial engine speed [rpm]; default at rest on the droop under the inputs at 0 s.
    rack : float, optional
        Initial fuel rack [-]; default the rack holding that speed against the loads at 0 s.
    method : str, default "RK45"
        Integration method of :func:`scipy.integrate.solve_ivp` (``"RK45"``, ``"DOP853"``, ``"Radau"``, ...).

    Returns
    -------
    TransientResult
        Recorded every ``record_step_s``.
    """
    from scipy.integrate import solve_ivp  # here: importing the model (every command does) needs no scipy.integrate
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
    alg = rates(train, program, t_alg, n, r)  # all samples at once: the inputs take an array of times
    off = stalled & (t_rec > stall_time)
    pick = lambda j: np.where(off, 0.0, np.broadcast_to(alg[j], t_rec.shape))  # noqa: E731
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

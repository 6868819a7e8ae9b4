"""Engine speed, governor and loads in time: the low-order dynamic model of the collector's power train.

Two states per run: engine speed ``N`` [rpm] and the governor's fuel rack ``r`` [-] (0: no fuel beyond the
no-load line, 1: the full-load curve). The rotating inertia ``J`` reflected to the crankshaft is accelerated by
the engine torque ``T_e = r T_full(N)`` less the load torques of the gear pump and the HST; the rack follows the
governor's demand, the droop the steady model fits (:func:`~collector_model.model.governor.droop_slope`), with a
first-order lag. Engine power and fuel come from the same full-load curve and Willans line as the steady model,
so with constant loads a run settles exactly on :func:`~collector_model.model.governor.simulate_at_set_speed`.

The loads are given by a :class:`~collector_model.model.transient_inputs.LoadProgram` (base values, events, a
logged series); :mod:`collector_model.model.integration` integrates the equations.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np

from collector_model import defaults as D
from collector_model.errors import InputError, is_finite_number
from collector_model.model import driving, hydraulics
from collector_model.model.governor import droop_slope
from collector_model.model.shaft import RAD_PER_S_PER_RPM, shaft_power, shaft_torque


@dataclass(frozen=True)
class EngineDynamics:
    """The dynamic constants of an engine and its driven machine.

    Attributes
    ----------
    rotating_inertia_kg_m2 : float
        Engine, flywheel, pumps and drive reflected to the crankshaft [kg m2].
    governor_time_constant_s : float
        First-order lag of the fuel rack behind the governor's demand [s].
    min_stable_speed_rpm : float
        Below this engine speed the engine stalls [rpm].
    assumptions : tuple of str
        The fields that are defaults (neither specified nor identified), with where each default comes from.
    """

    rotating_inertia_kg_m2: float
    governor_time_constant_s: float
    min_stable_speed_rpm: float
    assumptions: tuple = ()

    def __post_init__(self):
        for name in ("rotating_inertia_kg_m2", "governor_time_constant_s", "min_stable_speed_rpm"):
            v = getattr(self, name)
            # arrays (one value per run) let an identification evaluate several candidates in one integration
            ok = is_finite_number(v) and v > 0 if np.ndim(v) == 0 else bool(np.all(np.isfinite(v) & (v > 0)))
            if not ok:
                raise InputError(f"engine dynamics {name} = {v!r}", column=name, expected="a positive number")


def engine_dynamics(calibration, rotating_inertia_kg_m2=None, governor_time_constant_s=None, min_stable_speed_rpm=None):
    """The engine's dynamic constants: given values, else the machine specification's, else documented defaults.

    Defaults are listed in :attr:`EngineDynamics.assumptions` so every result using them can say so: inertia
    ``ROTATING_INERTIA_KG_M2_PER_L`` times the specified displacement (or ``ROTATING_INERTIA_KG_M2``), the
    governor lag ``GOVERNOR_TIME_CONSTANT_S`` (:mod:`collector_model.defaults`), and as lowest stable speed the
    idle speed, else the full-load curve's lowest speed.

    Parameters
    ----------
    calibration : Calibration
    rotating_inertia_kg_m2 : float, optional
        [kg m2]
    governor_time_constant_s : float, optional
        [s]
    min_stable_speed_rpm : float, optional
        [rpm]
    """
    machine = getattr(calibration, "machine", None)
    spec = lambda name: None if machine is None else getattr(machine, name, None)  # noqa: E731
    assumptions = []

    def pick(name, given, default, why):
        for value in (given, spec(name)):
            if value is not None:
                return float(value)
        assumptions.append(f"{name} = {default:.4g} ({why})")
        return float(default)

    displacement = spec("displacement_cc")
    inertia = (D.ROTATING_INERTIA_KG_M2_PER_L * displacement / 1000.0, "assumed, proportional to displacement") \
        if displacement else (D.ROTATING_INERTIA_KG_M2, "assumed")
    idle = spec("idle_speed_rpm")
    stable = (idle, "the idle speed") if idle else (calibration.full_load.engine_speed_rpm[0],
                                                   "the full-load curve's lowest speed")
    return EngineDynamics(pick("rotating_inertia_kg_m2", rotating_inertia_kg_m2, *inertia),
                          pick("governor_time_constant_s", governor_time_constant_s, D.GOVERNOR_TIME_CONSTANT_S,
                               "assumed"),
                          pick("min_stable_speed_rpm", min_stable_speed_rpm, *stable), tuple(assumptions))


@dataclass(frozen=True, eq=False)
class Powertrain:
    """Everything the dynamic model reads, resolved once from a calibration, a droop, a scenario and dynamics.

    Attributes
    ----------
    willans : WillansLine
    full_load : FullLoadCurve
    hst : HstEfficiencyCurve
        With the scenario's tail, if any.
    droop : GovernorDroop
    dynamics : EngineDynamics
    pump : {"fixed", "variable", "off"}
    pump_displacement_cc_per_rev, pump_speed_ratio : float
        [cm3/rev], [-]
    volumetric_efficiency : float
        Times the scenario's flow scale [-].
    variable_flow_l_per_min : float
        [L/min]
    hydraulic_efficiency : float
        [-]
    relief_pressure_bar : float
        [bar]
    pump_pressure_bar, sprocket_torque_nm : float
        Working pressure [bar] and total sprocket torque [N m] when no input gives them.
    max_travel_speed_m_per_s, reference_engine_speed_rpm, sprocket_pitch_diameter_mm : float
        [m/s], [rpm], [mm]
    """

    willans: object
    full_load: object
    hst: object
    droop: object
    dynamics: EngineDynamics
    pump: str
    pump_displacement_cc_per_rev: float
    pump_speed_ratio: float
    volumetric_efficiency: float
    variable_flow_l_per_min: float
    hydraulic_efficiency: float
    relief_pressure_bar: float
    pump_pressure_bar: float
    sprocket_torque_nm: float
    max_travel_speed_m_per_s: float
    reference_engine_speed_rpm: float
    sprocket_pitch_diameter_mm: float
    names: dict = field(default_factory=dict)

    def with_dynamics(self, **changes):
        """This power train with some :class:`EngineDynamics` fields changed (they stop being assumptions)."""
        kept = tuple(a for a in self.dynamics.assumptions if a.split(" = ")[0] not in changes)
        return replace(self, dynamics=replace(self.dynamics, assumptions=kept, **changes))


def powertrain(calibration, droop, scenario=None, dynamics=None):
    """The :class:`Powertrain` of a calibrated machine under a scenario (defaults as :func:`simulate`).

    Parameters
    ----------
    calibration : Calibration
        Calibrated machine: Willans line, full-load curve, HST curve, pump and drive constants.
    droop : GovernorDroop
        Fitted governor droop (:func:`~collector_model.model.governor.fit_governor_droop`).
    scenario : Scenario, optional
        Design scenario overriding calibration values; default ``Scenario()``, completed from the machine
        specification.
    dynamics : EngineDynamics, optional
        Dynamic constants; default :func:`engine_dynamics` of the calibration.
    """
    from collector_model.model.simulation import Scenario

    cal = calibration
    sc = (scenario or Scenario()).for_machine(cal)
    pick = lambda over, base: base if over is None else over  # noqa: E731
    hst = cal.hst if sc.hst_tail_drop_pct_per_10pct is None else driving.hst_curve_with_tail(
        cal.hst, sc.hst_tail_drop_pct_per_10pct)
    pressure = pick(sc.pump_pressure_bar, cal.pump_pressure_bar)
    if pressure > sc.relief_pressure_bar:
        raise InputError(f"relief pressure {sc.relief_pressure_bar:g} bar lies below the working pressure "
                         f"{pressure:g} bar", column="relief_pressure_bar",
                         expected="a relief setting at or above the working pressure")
    return Powertrain(
        cal.willans, cal.full_load, hst, droop, dynamics or engine_dynamics(cal),
        "off" if sc.driving_only else sc.pump, cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio,
        cal.pump_volumetric_efficiency * sc.pump_flow_scale, sc.variable_flow_l_per_min,
        pick(sc.hydraulic_efficiency, cal.hydraulic_efficiency), sc.relief_pressure_bar, pressure,
        pick(sc.sprocket_torque_nm, cal.sprocket_torque_nm),
        pick(sc.max_travel_speed_m_per_s, cal.max_travel_speed_m_per_s), cal.reference_engine_speed_rpm,
        cal.sprocket_pitch_diameter_mm, {"scenario": sc.name})


#: Powertrain fields that are numbers, which :func:`stacked_powertrain` may hold per run.
NUMERIC_FIELDS = ("pump_displacement_cc_per_rev", "pump_speed_ratio", "volumetric_efficiency", "variable_flow_l_per_min",
                  "hydraulic_efficiency", "relief_pressure_bar", "pump_pressure_bar", "sprocket_torque_nm",
                  "max_travel_speed_m_per_s", "reference_engine_speed_rpm", "sprocket_pitch_diameter_mm")


def stacked_powertrain(trains, index):
    """One :class:`Powertrain` for runs of several power trains: run ``i`` is ``trains[index[i]]``'s.

    The numbers that differ become arrays of ``index``'s shape (the runs'), so one integration serves many designs;
    the curves, droop, dynamics and pump kind must be the same objects in every train (a ValueError names the one
    that is not: integrate those trains apart).

    Parameters
    ----------
    trains : sequence of Powertrain
    index : array_like of int
        The train of each run.
    """
    first = trains[0]
    for name in ("willans", "full_load", "hst", "droop", "dynamics", "pump"):
        if any(getattr(t, name) is not getattr(first, name) and getattr(t, name) != getattr(first, name) for t in trains):
            raise ValueError(f"the power trains differ in {name}: they cannot be integrated as one")
    index = np.asarray(index, dtype=np.intp)
    changes = {}
    for name in NUMERIC_FIELDS:
        values = np.array([float(getattr(t, name)) for t in trains])
        if (values != values[0]).any():
            changes[name] = values[index]
    return replace(first, names={"scenario": "stacked"}, **changes) if changes else first


def crankshaft_acceleration(engine_torque_nm, load_torque_nm, rotating_inertia_kg_m2):
    """Engine-speed rate from the torque balance ``J dw/dt = T_e - T_load``, as ``dN/dt`` [rpm/s].

    Parameters
    ----------
    engine_torque_nm : array_like
        Net engine torque [N m].
    load_torque_nm : array_like
        Load torques reflected to the crankshaft [N m].
    rotating_inertia_kg_m2 : array_like
        Rotating inertia reflected to the crankshaft [kg m2].

    References
    ----------
    .. [1] Guzzella, L.; Onder, C. H. Introduction to Modeling and Control of Internal Combustion Engine
       Systems, 2nd ed.; Springer, 2010; chapter 2 (crankshaft speed). See docs/model.md.
    """
    net = np.asarray(engine_torque_nm, dtype=float) - np.asarray(load_torque_nm, dtype=float)
    return net / np.asarray(rotating_inertia_kg_m2, dtype=float) / RAD_PER_S_PER_RPM


def rotational_kinetic_energy(engine_speed_rpm, rotating_inertia_kg_m2):
    """Kinetic energy of the rotating parts, ``J w^2 / 2`` [kJ].

    Parameters
    ----------
    engine_speed_rpm : array_like
        [rpm]
    rotating_inertia_kg_m2 : array_like
        [kg m2]
    """
    w = RAD_PER_S_PER_RPM * np.asarray(engine_speed_rpm, dtype=float)
    return 0.5 * np.asarray(rotating_inertia_kg_m2, dtype=float) * w * w / 1000.0


def governor_rack_demand(set_engine_speed_rpm, engine_speed_rpm, droop_rpm_per_kw, full_load_power_kw):
    """Fuel rack the mechanical governor asks for, ``(N_set - N) / (k P_full(N))`` within 0-1 [-].

    With ``P_e = r P_full(N)`` the governor's steady state is ``N = N_set - k P_e``, the droop the steady
    model fits (``k`` from :func:`~collector_model.model.governor.droop_slope` at the lever setting). A
    governor without droop (``k = 0``) asks for full or no fuel.

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    engine_speed_rpm : array_like
        [rpm]
    droop_rpm_per_kw : array_like
        Droop slope at the lever setting [rpm/kW].
    full_load_power_kw : array_like
        Full-load power at the engine speed [kW].
    """
    error = np.asarray(set_engine_speed_rpm, dtype=float) - engine_speed_rpm
    return np.minimum(np.maximum(error / (np.maximum(droop_rpm_per_kw, 1e-12) * full_load_power_kw), 0.0), 1.0)


def full_load_torque(engine_speed_rpm, full_load):
    """Full-load torque [N m], held at the table's ends outside it (below, the engine is about to stall anyway).

    The curve's own PCHIP interpolant (:meth:`FullLoadCurve.torque`), its cubic pieces evaluated here directly:
    the integrators call this four times a step, where scipy's per-call overhead would dominate.

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    full_load : FullLoadCurve
        Manufacturer full-load curve.
    """
    x_inner, x, width, c0, c1, c2, c3 = _torque_pieces(full_load)
    n = np.asarray(engine_speed_rpm, dtype=float)
    i = np.searchsorted(x_inner, n, side="right")  # the piece of each speed, the end pieces extended
    dx = np.minimum(np.maximum(n - x.take(i), 0.0), width.take(i))
    return ((c0.take(i) * dx + c1.take(i)) * dx + c2.take(i)) * dx + c3.take(i)


@functools.lru_cache(maxsize=64)
def _torque_pieces(full_load):
    """Break points and cubic coefficients of the full-load torque interpolant, as contiguous arrays."""
    pp = full_load._curves["torque_nm"]
    x, c = np.asarray(pp.x, dtype=float), np.asarray(pp.c, dtype=float)
    return (x[1:-1].copy(), x[:-1].copy(), np.diff(x), *(np.ascontiguousarray(row) for row in c))


@functools.lru_cache(maxsize=64)
def _torque_table(full_load):
    """The pieces of :func:`full_load_torque` for a fast kernel, by cell of a uniform speed grid whose nodes include
    every break point, so that a speed's piece is found by integer arithmetic rather than a search: columns
    ``(x, c0, c1, c2, c3)`` (one contiguous row per coefficient), the first ones (below the curve) and the last
    (above it) constant at the end torques, with the cells per rpm and the column offset of 0 rpm (0 where the grid
    reaches down to 0 rpm in whole cells: the constant columns then fill it, and the offset costs no addition);
    None where no grid of at most 4096 cells has every break point as a node."""
    x_inner, x, width, *c = _torque_pieces(full_load)
    rows, span = np.column_stack([x, *c]), np.append(x, x[-1] + width[-1]) - x[0]
    for m in range(1, 65):
        q = span * m / np.min(width)
        cells = int(round(q[-1]))
        if cells <= 4096 and np.allclose(q, np.round(q), rtol=0.0, atol=1e-9):
            mid = x[0] + (np.arange(cells) + 0.5) * span[-1] / cells
            ends = full_load_torque(np.array([x[0], x[0] + span[-1]]), full_load)
            held = [[x[0], 0.0, 0.0, 0.0, ends[0]]], [[x[0], 0.0, 0.0, 0.0, ends[1]]]
            per_rpm = cells / span[-1]
            offset = 1.0 - x[0] * per_rpm
            # a whole number of cells below: trunc(f) + k = trunc(f + k) exactly for the integer k <= 0
            below = int(-offset) if offset <= 0.0 and offset == round(offset) and -offset <= 4096 else 0
            table = np.concatenate([held[0] * (below + 1), rows[np.searchsorted(x_inner, mid, side="right")],
                                    held[1]])
            return np.ascontiguousarray(table.T), per_rpm, offset + below
    return None


def _full_load_torque_kernel(table, size):
    """:func:`full_load_torque` of ``size`` speeds by a :func:`_torque_table`, as a function ``torque(n, out)``
    writing into ``out``: the same pieces and formula in fewer numpy calls, with scratch of its own (at a thousand
    speeds a call costs more than its arithmetic, and so does converting a Python number).

    Speeds beyond the curve fall in the constant end columns (``take`` clips their index)."""
    rows, per_rpm, offset = table
    f, i, c = np.empty(size), np.empty(size, dtype=np.intp), np.empty((rows.shape[0], size))
    per_rpm, offset = np.full(size, per_rpm), np.full(size, offset) if offset else None
    x, c0, c1, c2, c3 = c
    mul, add, take = np.multiply, np.add, rows.take

    def torque(n, out):
        mul(n, per_rpm, f)
        if offset is not None:
            add(f, offset, f)
        np.copyto(i, f, casting="unsafe")  # truncated to the cell's column (faster than adding into integers)
        take(i, 1, c, "clip")
        dx = np.subtract(n, x, f)
        mul(c0, dx, out)
        add(out, c1, out)
        mul(out, dx, out)
        add(out, c2, out)
        mul(out, dx, out)
        add(out, c3, out)
        return out
    return torque


def _full_load_torque_fast(engine_speed_rpm, table):
    """:func:`full_load_torque` by a :func:`_torque_table` (:func:`_full_load_torque_kernel`), any shape."""
    n = np.asarray(engine_speed_rpm, dtype=float)
    return _full_load_torque_kernel(table, n.size)(n.ravel(), np.empty(n.size)).reshape(n.shape)


def rack_rate(rack_demand, rack, governor_time_constant_s):
    """First-order lag of the fuel rack, ``dr/dt = (r_demand - r) / tau`` [1/s].

    Parameters
    ----------
    rack_demand, rack : array_like
        [-]
    governor_time_constant_s : array_like
        [s]

    References
    ----------
    .. [1] Guzzella, L.; Onder, C. H. Introduction to Modeling and Control of Internal Combustion Engine
       Systems, 2nd ed.; Springer, 2010; chapter 2 (first-order actuator and fuel-path lags). See docs/model.md.
    """
    return (np.asarray(rack_demand, dtype=float) - rack) / np.asarray(governor_time_constant_s, dtype=float)


def engine_torque_from_rack(rack, full_load_torque_nm):
    """Net engine torque at a fuel rack, ``r T_full(N)`` [N m].

    Parameters
    ----------
    rack : array_like
        [-], 0 to 1.
    full_load_torque_nm : array_like
        Full-load torque at the engine speed [N m] (:func:`full_load_torque`).
    """
    return np.asarray(rack, dtype=float) * full_load_torque_nm


def pump_torque(pump_pressure_bar, engine_speed_rpm, train):
    """Gear-pump torque at the crankshaft, ``p Q(N) / (600 eta_h)`` as torque, pressure capped at relief [N m].

    Parameters
    ----------
    pump_pressure_bar : array_like
        Pressure the conveyors ask for [bar]; the relief valve caps it (``inf`` is a jam: relief pressure).
    engine_speed_rpm : array_like
        [rpm]
    train : Powertrain

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (1), Table 1. See docs/model.md.
    """
    n = np.asarray(engine_speed_rpm, dtype=float)
    if train.pump == "off":
        return np.zeros(np.broadcast_shapes(np.shape(pump_pressure_bar), n.shape))
    if train.pump == "variable":
        q = np.full_like(n, train.variable_flow_l_per_min)
    else:
        q = hydraulics.pump_flow(n, train.pump_displacement_cc_per_rev, train.pump_speed_ratio,
                                 train.volumetric_efficiency)
    p = np.minimum(np.asarray(pump_pressure_bar, dtype=float), train.relief_pressure_bar)
    return shaft_torque(hydraulics.hydraulic_power(p, q) / train.hydraulic_efficiency, n)


def hst_input_torque(sprocket_torque_nm, displacement_ratio, engine_speed_rpm, train, efficiency=None):
    """HST input torque at the crankshaft, ``P_d(T, V) / eta_d(x)`` as torque [N m].

    The travel speed follows engine speed at the HST displacement (article Eq. 5), so the vehicle slows
    with the engine; driving power is article Eq. 2.

    Parameters
    ----------
    sprocket_torque_nm : array_like
        Total sprocket torque [N m].
    displacement_ratio : array_like
        HST displacement [-].
    engine_speed_rpm : array_like
        [rpm]
    train : Powertrain
    efficiency : array_like, optional
        ``eta_d(x)`` [-] when already evaluated (:func:`hst_efficiency`).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eqs. (2), (4), (5). See docs/model.md.
    """
    x = np.asarray(displacement_ratio, dtype=float)
    v = driving.travel_speed_from_displacement_ratio(x, engine_speed_rpm, train.max_travel_speed_m_per_s,
                                                     train.reference_engine_speed_rpm)
    p_d = driving.driving_power(sprocket_torque_nm, driving.sprocket_speed_from_travel_speed(
        v, train.sprocket_pitch_diameter_mm))
    eta = hst_efficiency(x, train) if efficiency is None else efficiency
    return shaft_torque(p_d / eta, engine_speed_rpm)


def hst_efficiency(displacement_ratio, train):
    """Installed HST efficiency ``eta_d(x)`` [-], the curve held at its ends.

    Parameters
    ----------
    displacement_ratio : array_like
        HST displacement [-], clipped to the curve's range.
    train : Powertrain
        Power train whose HST curve is evaluated.
    """
    return train.hst(np.clip(displacement_ratio, train.hst.displacement_ratio[0], train.hst.displacement_ratio[-1]))


def load_torque(pump_pressure_bar, sprocket_torque_nm, displacement_ratio, engine_speed_rpm, train):
    """``(pump torque, HST input torque)`` at the crankshaft [N m] (:func:`pump_torque`, :func:`hst_input_torque`).

    Parameters
    ----------
    pump_pressure_bar : array_like
        Pressure the conveyors ask for [bar]; the relief valve caps it.
    sprocket_torque_nm : array_like
        Total sprocket torque [N m].
    displacement_ratio : array_like
        HST displacement [-].
    engine_speed_rpm : array_like
        Engine speed [rpm].
    train : Powertrain
        Resolved power train.
    """
    return (pump_torque(pump_pressure_bar, engine_speed_rpm, train),
            hst_input_torque(sprocket_torque_nm, displacement_ratio, engine_speed_rpm, train))


#: Relative change at which the model's fixed-point iterations stop [-] (rest points of the droop, travel-speed events).
FIXED_POINT_RTOL = 1e-12


def fixed_point_settled(new, old):
    """Whether every element of a fixed-point iteration changed by at most :data:`FIXED_POINT_RTOL` of itself.

    Parameters
    ----------
    new, old : numpy.ndarray
        The iterate after a step and before it [the iterate's unit].
    """
    return bool(np.all(np.abs(new - old) <= FIXED_POINT_RTOL * np.abs(new)))


def steady_engine_speed(set_engine_speed_rpm, pump_pressure_bar, sprocket_torque_nm, displacement_ratio, train,
                        iterations=60, start_rpm=None):
    """Engine speed [rpm] where the governor's droop meets the loads, ``N = N_set - k(N_set) P_load(N)``.

    Fixed-point iteration over the whole array (it contracts: ``k dP_load/dN`` is about 0.1); the
    dynamic model's rest point, whatever the rack.

    Parameters
    ----------
    set_engine_speed_rpm : array_like
        Lever setting, as no-load engine speed [rpm].
    pump_pressure_bar : array_like
        Pressure the conveyors ask for [bar]; the relief valve caps it.
    sprocket_torque_nm : array_like
        Total sprocket torque [N m].
    displacement_ratio : array_like
        HST displacement [-].
    train : Powertrain
        Resolved power train.
    iterations : int, default 60
        Most fixed-point iterations; the iteration stops earlier once the speed settles (:func:`fixed_point_settled`).
    start_rpm : array_like, optional
        First guess [rpm] (a nearby rest point, such as the last one of an iteration around this one); default the
        lever setting.
    """
    n_set = np.asarray(set_engine_speed_rpm, dtype=float)
    k = droop_slope(n_set, train.droop)
    n = (n_set if start_rpm is None else np.asarray(start_rpm, dtype=float)) + 0 * (
        n_set + np.asarray(pump_pressure_bar, dtype=float) + np.asarray(sprocket_torque_nm, dtype=float)
        + np.asarray(displacement_ratio, dtype=float))
    for _ in range(iterations):
        t_p, t_h = load_torque(pump_pressure_bar, sprocket_torque_nm, displacement_ratio, n, train)
        n_new = n_set - k * shaft_power(t_p + t_h, n)
        done = fixed_point_settled(n_new, n)
        n = n_new
        if done:
            break
    return n


def steady_rack(engine_speed_rpm, load_torque_nm, full_load):
    """Rack holding engine speed against a load torque, ``T_load / T_full(N)`` [-] (above 1: overloaded).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    load_torque_nm : array_like
        Load torques reflected to the crankshaft [N m].
    full_load : FullLoadCurve
        Manufacturer full-load curve (:func:`full_load_torque`).
    """
    return np.asarray(load_torque_nm, dtype=float) / full_load_torque(engine_speed_rpm, full_load)


def check_positive_step(step_s, duration_s):
    """Refuse a time step or duration that is not a positive finite number, or a step longer than the run.

    Parameters
    ----------
    step_s : float
        Time step [s].
    duration_s : float
        Duration of the run [s].

    Returns
    -------
    int
        Number of steps covering the run, ``ceil(duration_s / step_s)``.
    """
    for name, v in (("step_s", step_s), ("duration_s", duration_s)):
        if not (is_finite_number(v) and v > 0):
            raise InputError(f"{name} = {v!r}", column=name, expected="a positive number of seconds")
    if step_s > duration_s:
        raise InputError(f"time step {step_s:g} s is longer than the run {duration_s:g} s", column="step_s",
                         expected="a step shorter than the run")
    return int(math.ceil(duration_s / step_s - 1e-9))

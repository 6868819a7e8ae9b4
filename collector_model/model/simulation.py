"""Steady-state simulation of the collector over any array of operating points."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.errors import InputError
from collector_model.model import driving, engine, hydraulics
from collector_model.model.row_loops import row_loop_property, row_loops
from collector_model.parameters import check_bounds, parameter

#: Longest scenario name [characters]: it is shown in tables, legends and file names.
MAX_NAME_CHARS = 200
#: Reason codes of :attr:`SimulationResult.infeasible_reason` (simulate relies on FEASIBLE = 0, OVER_FULL_LOAD = 1).
FEASIBLE, OVER_FULL_LOAD, OUTSIDE_SPEED_RANGE, OUTSIDE_DISPLACEMENT_RANGE, NO_OUTPUT_POWER = range(5)
#: Below this engine power [kW] (1 W) a point has no output: SFC and shares are undefined there.
MIN_OUTPUT_POWER_KW = 1e-3
REASON_LABELS = {
    FEASIBLE: "feasible",
    OVER_FULL_LOAD: "over full load",
    OUTSIDE_SPEED_RANGE: "engine speed outside the full-load curve",
    OUTSIDE_DISPLACEMENT_RANGE: "displacement outside 0-100 % or the HST curve",
    NO_OUTPUT_POWER: "no output power (SFC undefined)",
}


@dataclass(frozen=True)
class Scenario:
    """Changes to the calibrated baseline machine, and the field it works in.

    ``None`` means "as calibrated" or, for the fields of :data:`MACHINE_FIELDS`, "as the machine
    specification says" (:meth:`for_machine`). Scenario files (TOML) map onto these fields, see
    :mod:`collector_model.inputs.scenarios`. Each field's label, unit, bounds, help and file key are
    declared once in its metadata (:func:`collector_model.parameters.parameters`); ``__post_init__``
    refuses values outside the bounds.

    Attributes
    ----------
    name : str
    driving_only : bool
        Hydraulic working system off.
    pump : {"fixed", "variable"}
        ``fixed``: flow proportional to engine speed; ``variable``: flow held at
        ``variable_flow_l_per_min`` whatever the engine speed.
    pump_flow_scale : float
        Multiplies the fixed pump's flow [-].
    variable_flow_l_per_min : float or None
        Flow of the variable pump [L/min].
    variable_flow_share : float or None
        Flow of the variable pump as a share of the machine's fixed pump at its reference engine speed [-]
        (used when ``variable_flow_l_per_min`` is None); None: the specification's variable-pump flow, else
        :data:`collector_model.defaults.VARIABLE_PUMP_FLOW_SHARE`.
    pump_pressure_bar : float or None
        Representative working pressure [bar].
    hydraulic_efficiency : float or None
        Net hydraulic efficiency [-]. A variable pump is assumed to keep the calibrated net
        efficiency at part flow (an optimistic assumption for real variable pumps).
    relief_time_fraction : float
        Share of time at relief pressure (stones, jams) [-], raising the time-averaged pressure.
    relief_pressure_bar : float or None
        Relief valve setting [bar].
    sprocket_torque_nm : float or None
        Representative total sprocket torque [N m] (soil and crop load).
    sprocket_torque_scale : float
        Multiplies the sprocket torque, calibrated or set [-] (1.2: a soil 20 % heavier than the machine's fields).
    max_travel_speed_m_per_s : float or None
        Travel speed at full displacement and reference engine speed [m/s] (sub-transmission / final ratio).
    max_travel_speed_scale : float
        Multiplies that travel speed, the machine's or set [-] (1.1: a final ratio 10 % faster).
    hst_tail_drop_pct_per_10pct : float or None
        Fall of the HST reference efficiency above 80 % displacement [% of its peak per 0.1 displacement]
        (:func:`~collector_model.model.driving.hst_curve_with_tail`); None keeps the reference curve.
    working_width_m : float or None
        Working width [m].
    field_efficiency : float
        Share of time spent collecting [-].
    fuel_density_kg_per_l : float
        [kg/L]
    co2_kg_per_l : float
        CO2 emitted per litre of fuel burnt [kg/L].
    fuel_price_per_l : float
        Price per litre (any currency); 0 leaves cost out.
    """

    name: str = parameter("baseline", label="Name", unit="", key=(None, "name"))
    driving_only: bool = False
    pump: str = parameter("fixed", label="Pump", unit="", key=("hydraulics", "pump"),
                          help='"fixed": flow follows engine speed; "variable": flow held at flow_l_per_min')
    pump_flow_scale: float = parameter(
        1.0, label="Fixed pump: flow scale", unit="-", bounds=(0, 10, True), key=("hydraulics", "flow_scale"),
        help="Multiplies the fixed pump's flow (used when the pump is fixed).")
    variable_flow_l_per_min: float | None = parameter(
        None, label="Variable pump: flow", unit="L/min", bounds=(0, D.HYDRAULIC_FLOWMETER_RANGE_L_PER_MIN[1], True),
        key=("hydraulics", "flow_l_per_min"),
        help="Flow held whatever the engine speed (used when the pump is variable; default: the machine's).")
    variable_flow_share: float | None = parameter(
        None, label="Variable pump: flow as a share of the fixed pump's", unit="-", bounds=(0, 2, False),
        key=("hydraulics", "flow_share"),
        help="Of the fixed pump's flow at the machine's reference engine speed (used when flow_l_per_min is not set).")
    pump_pressure_bar: float | None = parameter(
        None, label="Working pressure", unit="bar", bounds=(0, D.MAX_HYDRAULIC_PRESSURE_BAR, True),
        key=("hydraulics", "pressure_bar"), help="Representative pump pressure (default: calibrated field mean).")
    hydraulic_efficiency: float | None = parameter(
        None, label="Net hydraulic efficiency", unit="-", bounds=(0, 1, False), key=("hydraulics", "efficiency"),
        help="Default: calibrated. A variable pump is assumed to keep it at part flow (optimistic).")
    relief_time_fraction: float = parameter(
        0.0, label="Share of time at relief pressure", unit="-", bounds=(0, 1, True),
        key=("hydraulics", "relief_time_fraction"), help="Stones, jams: raises the time-averaged pressure.")
    relief_pressure_bar: float | None = parameter(
        None, label="Relief valve setting", unit="bar", bounds=(0, D.MAX_HYDRAULIC_PRESSURE_BAR, False),
        key=("hydraulics", "relief_pressure_bar"), help="Must be at or above the working pressure (default: the machine's).")
    sprocket_torque_nm: float | None = parameter(
        None, label="Total sprocket torque", unit="N m", bounds=(0, 10000, True), key=("driving", "sprocket_torque_nm"),
        help="Soil and crop load (default: calibrated field mean).")
    sprocket_torque_scale: float = parameter(
        1.0, label="Sprocket torque scale", unit="-", bounds=(0, 10, False), key=("driving", "sprocket_torque_scale"),
        help="Multiplies the sprocket torque, calibrated or set (1.2: soil 20 % heavier than the machine's fields).")
    max_travel_speed_m_per_s: float | None = parameter(
        None, label="Travel speed at full displacement and reference speed", unit="m/s", bounds=(0, 5, False),
        key=("driving", "max_travel_speed_m_per_s"), help="Sub-transmission / final ratio (default: the machine's).")
    max_travel_speed_scale: float = parameter(
        1.0, label="Travel speed scale (final ratio)", unit="-", bounds=(0, 10, False),
        key=("driving", "max_travel_speed_scale"),
        help="Multiplies the travel speed at full displacement, the machine's or set (1.1: a final ratio 10 % faster).")
    hst_tail_drop_pct_per_10pct: float | None = parameter(
        None, label="HST efficiency fall above 80 % displacement", unit="% of peak per 10 %", bounds=(0, 100, True),
        key=("driving", "hst_tail_drop_pct_per_10pct"),
        help="An assumption: the field data end at 54 % displacement and the article constrains the curve only up to "
             "80 %. Default: the reference curve as given (the reconstruction's 2.5).")
    working_width_m: float | None = parameter(
        None, label="Working width", unit="m", bounds=(0, 20, False), key=("field", "working_width_m"),
        help="Default: the machine's.")
    field_efficiency: float = parameter(
        0.75, label="Field efficiency (share of time collecting)", unit="-", bounds=(0, 1, False),
        key=("field", "field_efficiency"))
    fuel_density_kg_per_l: float = parameter(
        D.FUEL_DENSITY_KG_PER_L, label="Fuel density", unit="kg/L", bounds=(*D.FUEL_DENSITY_RANGE_KG_PER_L, False),
        key=("field", "fuel_density_kg_per_l"))
    co2_kg_per_l: float = parameter(
        2.68, label="CO2 per litre of fuel", unit="kg/L", bounds=(0, 10, True), key=("field", "co2_kg_per_l"),
        help="CO2 emitted per litre of diesel burnt.")
    fuel_price_per_l: float = parameter(
        0.0, label="Fuel price", unit="per L", bounds=(0, 1e6, True), key=("field", "fuel_price_per_l"),
        help="Any currency; 0 leaves cost out.")

    def __post_init__(self):
        if not isinstance(self.name, str) or len(self.name) > MAX_NAME_CHARS:
            raise InputError(f"scenario name {self.name!r:.60}", column="name",
                             expected=f"a text of at most {MAX_NAME_CHARS} characters")
        if self.pump not in ("fixed", "variable"):
            raise InputError(f"scenario pump = {self.pump!r}", column="pump", expected='"fixed" or "variable"')
        check_bounds(self, "scenario")

    def for_machine(self, calibration):
        """This scenario with the :data:`MACHINE_FIELDS` it leaves None set from the calibration's machine
        specification, or from the study's defaults where the specification (or the calibration) has none.

        A variable pump's flow left None is ``variable_flow_share`` of the machine's fixed pump at its
        reference speed when the scenario gives a share, else the specification's variable-pump flow, else
        :data:`collector_model.defaults.VARIABLE_PUMP_FLOW_SHARE` of the fixed pump's."""
        machine = getattr(calibration, "machine", None)
        changes = {}
        for name, (spec_name, divisor, fallback) in MACHINE_FIELDS.items():
            if getattr(self, name) is not None:
                continue
            value = None if machine is None else getattr(machine, spec_name)
            if name == "variable_flow_l_per_min" and (value is None or self.variable_flow_share is not None):
                share = fallback if self.variable_flow_share is None else self.variable_flow_share
                changes[name] = share * fixed_pump_flow_at_reference(calibration)
            else:
                changes[name] = fallback if value is None else value / divisor
        return replace(self, **changes) if changes else self

    def sprocket_torque(self, calibration):
        """Total sprocket torque simulated [N m]: the scenario's or the calibrated one, times the scale."""
        torque = calibration.sprocket_torque_nm if self.sprocket_torque_nm is None else self.sprocket_torque_nm
        return torque * self.sprocket_torque_scale

    def max_travel_speed(self, calibration):
        """Travel speed at full displacement and reference speed simulated [m/s]: the scenario's or the
        calibrated one, times the scale."""
        v_max = calibration.max_travel_speed_m_per_s if self.max_travel_speed_m_per_s is None \
            else self.max_travel_speed_m_per_s
        return v_max * self.max_travel_speed_scale


def fixed_pump_flow_at_reference(calibration):
    """Flow of the calibration's fixed pump at its reference engine speed [L/min] (the mean over draws).

    Parameters
    ----------
    calibration : Calibration
        Its pump displacement [cm3/rev], pump speed ratio [-], volumetric efficiency [-] and reference engine
        speed [rpm] are used.
    """
    return float(np.mean(hydraulics.pump_flow(calibration.reference_engine_speed_rpm,
                                              calibration.pump_displacement_cc_per_rev, calibration.pump_speed_ratio,
                                              calibration.pump_volumetric_efficiency)))


#: Scenario fields that default to the machine specification: field -> (MachineSpec field, its value per unit
#: of the scenario's, the study's value used when the specification has none).
MACHINE_FIELDS = {
    "relief_pressure_bar": ("relief_pressure_bar", 1.0, D.RELIEF_PRESSURE_BAR),
    "working_width_m": ("collecting_width_mm", 1000.0, D.WORKING_WIDTH_M),
    # without a scenario share or a specification flow: this share of the fixed pump at the reference speed
    "variable_flow_l_per_min": ("variable_pump_flow_l_per_min", 1.0, D.VARIABLE_PUMP_FLOW_SHARE),
}


#: Every quantity of a SimulationResult, in table order.
QUANTITIES = (
    "engine_speed_rpm", "displacement_ratio", "travel_speed_m_per_s", "sprocket_speed_rpm", "pump_flow_l_per_min",
    "hydraulic_power_kw", "driving_power_kw", "hydraulic_input_power_kw", "driving_input_power_kw", "engine_power_kw",
    "full_load_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh", "load_factor", "hydraulic_share", "hst_efficiency",
    "load_reserve_kw", "relief_engine_power_kw", "stall_risk", "feasible", "infeasible_reason",
)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Every simulated quantity, all arrays of the broadcast shape of the inputs (read-only).

    Fuel rate and the reason code are computed by :func:`simulate`; the other quantities, engine power
    among them, are derived from them and from terms of one input axis each when first read, so a large
    map pays only for what is used.

    Attributes
    ----------
    engine_speed_rpm, displacement_ratio, travel_speed_m_per_s, sprocket_speed_rpm,
    pump_flow_l_per_min, hydraulic_power_kw, driving_power_kw, hydraulic_input_power_kw,
    driving_input_power_kw, engine_power_kw, full_load_power_kw, fuel_rate_kg_per_h,
    sfc_g_per_kwh, load_factor, hydraulic_share, hst_efficiency : ndarray
        Quantities with their units in the names; ``*_input_power_kw`` are the engine power drawn
        by each subsystem (power / efficiency); ``hydraulic_share`` is the hydraulic part of engine power.
    load_reserve_kw : ndarray
        Full-load power minus engine power [kW].
    relief_engine_power_kw : ndarray
        Engine power while the pump runs at relief pressure [kW].
    stall_risk : ndarray of bool
        A relief event would demand more than full-load power (the governor cannot hold speed).
    feasible : ndarray of bool
    infeasible_reason : ndarray of int
        One of the codes in :data:`REASON_LABELS`.
    """

    fuel_rate_kg_per_h: np.ndarray
    infeasible_reason: np.ndarray
    # Terms of one input axis each, broadcast on reading.
    terms: dict = field(repr=False, compare=False)

    @property
    def shape(self):
        """Broadcast shape of the inputs: every quantity's."""
        return self.fuel_rate_kg_per_h.shape

    def _full(self, a):
        return np.broadcast_to(a, self.shape)

    engine_speed_rpm = property(lambda self: self._full(self.terms["n"]))
    displacement_ratio = property(lambda self: self._full(self.terms["x"]))
    pump_flow_l_per_min = property(lambda self: self._full(self.terms["q"]))
    hydraulic_power_kw = property(lambda self: self._full(self.terms["p_h"]))
    hydraulic_input_power_kw = property(lambda self: self._full(self.terms["p_h_in"]))
    full_load_power_kw = property(lambda self: self._full(self.terms["p_full"]))
    hst_efficiency = property(lambda self: self._full(self.terms["eta_d"]))

    @row_loop_property
    def engine_power_kw(self):
        # simulate wrote the fuel rate over it (a map holds one grid of floats); the same terms give it again
        return self._full(engine_power(self.terms))

    @row_loop_property
    def travel_speed_m_per_s(self):
        return self._full(self.terms["v_full"] * self.terms["x"])

    @row_loop_property
    def sprocket_speed_rpm(self):
        return self._full(self.terms["n_d_full"] * self.terms["x"])

    @row_loop_property
    def driving_power_kw(self):
        return self._full(self.terms["p_d_full"] * self.terms["x"])

    @row_loop_property
    def driving_input_power_kw(self):
        return self._full(self.terms["p_d_full"] * self.terms["x_per_eta"])

    @row_loop_property
    def sfc_g_per_kwh(self):
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            sfc = np.asarray(1000.0 * self.fuel_rate_kg_per_h / self.engine_power_kw)
        np.copyto(sfc, np.nan, where=self.infeasible_reason == NO_OUTPUT_POWER)  # undefined without output power
        return sfc

    @row_loop_property
    def hydraulic_share(self):
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            share = np.asarray(self.hydraulic_input_power_kw / self.engine_power_kw)
        np.copyto(share, np.nan, where=self.infeasible_reason == NO_OUTPUT_POWER)
        return share

    @row_loop_property
    def load_factor(self):
        return engine.load_factor(self.engine_power_kw, self.full_load_power_kw)

    @row_loop_property
    def load_reserve_kw(self):
        return self.full_load_power_kw - self.engine_power_kw

    @row_loop_property
    def relief_engine_power_kw(self):
        return self._full(self.terms["p_relief_in"] + self.driving_input_power_kw)

    @row_loop_property
    def stall_risk(self):
        return self.relief_engine_power_kw > self.full_load_power_kw

    @cached_property
    def feasible(self):
        return self.infeasible_reason == FEASIBLE

    def to_frame(self):
        """Long-format table, one row per operating point, with a text reason column."""
        df = pd.DataFrame({name: np.ravel(getattr(self, name)) for name in QUANTITIES})
        df.insert(2, "displacement_pct", 100.0 * df["displacement_ratio"])
        df["infeasible_reason"] = df["infeasible_reason"].map(REASON_LABELS)
        return df


def _add_in_place(a, b):
    """``a + b``, written into ``a`` when ``a`` already has the broadcast shape."""
    a = np.asarray(a)
    if a.ndim and np.broadcast_shapes(a.shape, np.shape(b)) == a.shape:
        a += b
        return a
    return a + b


def engine_power(terms):
    """Engine power [kW] from a simulation's terms: article Eq. 4, read as P_e = P_h / eta_h + P_d / eta_d
    (docs/model.md), the driving term written ``P_d(x = 1) * (x / eta_d)`` (driving power is linear in
    displacement at a given speed), so that only the sum has the grid's shape.

    Parameters
    ----------
    terms : dict
        ``p_d_full``: driving power at full displacement [kW]; ``x_per_eta``: displacement ratio over HST
        efficiency [-]; ``p_h_in``: hydraulic input power [kW] (:attr:`SimulationResult.terms`).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (4). See docs/model.md.
    """
    return _add_in_place(terms["p_d_full"] * terms["x_per_eta"], terms["p_h_in"])


def simulate(engine_speed_rpm, displacement_ratio, calibration, scenario=None):
    """Simulate the collector at engine speeds [rpm] and HST displacement ratios [-].

    Inputs broadcast against each other (scalars, vectors, grids), and so do the calibration's
    parameters if they are arrays (Monte Carlo draws). Quantities stay finite wherever the model is
    defined; points the machine cannot run are flagged in ``feasible`` with a reason, never silently
    passed on.

    Parameters
    ----------
    engine_speed_rpm : array_like
        Actual engine speed [rpm].
    displacement_ratio : array_like
        HST displacement ratio [-], 0 to 1.
    calibration : Calibration
    scenario : Scenario, optional

    Returns
    -------
    SimulationResult

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eqs. (1)-(5), section 3.2.1. See docs/model.md.
    """
    n = np.asarray(engine_speed_rpm, dtype=float)
    x = np.asarray(displacement_ratio, dtype=float)
    with row_loops(np.broadcast_shapes(n.shape, x.shape)):
        return _simulate(n, x, calibration, scenario)


def _simulate(n, x, cal, scenario):
    """:func:`simulate` at engine speeds ``n`` [rpm] and displacement ratios ``x`` [-] (float arrays)."""
    sc = (scenario or Scenario()).for_machine(cal)
    # Terms of engine speed alone (pump flow, Willans coefficients, full-load curve, travel speed at full
    # displacement) and of displacement alone (HST curve) are evaluated on their own axis and broadcast
    # only where they meet: a 1001 x 1001 map evaluates each curve on 1001 points and allocates only
    # the few full-grid arrays it needs. Driving power is linear in displacement at a given speed.
    pressure = cal.pump_pressure_bar if sc.pump_pressure_bar is None else sc.pump_pressure_bar
    torque = sc.sprocket_torque(cal)
    v_max = sc.max_travel_speed(cal)
    eta_h = cal.hydraulic_efficiency if sc.hydraulic_efficiency is None else sc.hydraulic_efficiency

    v_full = driving.travel_speed_from_displacement_ratio(1.0, n, v_max, cal.reference_engine_speed_rpm)
    n_d_full = driving.sprocket_speed_from_travel_speed(v_full, cal.sprocket_pitch_diameter_mm)
    p_d_full = driving.driving_power(torque, n_d_full)
    hst = cal.hst if sc.hst_tail_drop_pct_per_10pct is None else driving.hst_curve_with_tail(
        cal.hst, sc.hst_tail_drop_pct_per_10pct)
    eta_d = hst(np.clip(x, hst.displacement_ratio[0], hst.displacement_ratio[-1]))
    x_per_eta = x / eta_d

    if sc.driving_only:
        q = np.zeros_like(n)
    elif sc.pump == "variable":
        q = np.full_like(n, sc.variable_flow_l_per_min)
    else:
        q = sc.pump_flow_scale * hydraulics.pump_flow(n, cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio,
                                                      cal.pump_volumetric_efficiency)
    if np.any(np.asarray(pressure) > sc.relief_pressure_bar):
        raise InputError(f"relief pressure {sc.relief_pressure_bar:g} bar lies below the working pressure "
                         f"{np.max(pressure):g} bar", column="relief_pressure_bar",
                         expected="a relief setting at or above the working pressure")
    mean_pressure = (1 - sc.relief_time_fraction) * pressure + sc.relief_time_fraction * sc.relief_pressure_bar
    p_h = hydraulics.hydraulic_power(mean_pressure, q)
    p_h_in = p_h / eta_h

    p_full = engine.full_load_power(n, cal.full_load)
    terms = {"n": n, "x": x, "q": q, "p_h": p_h, "p_h_in": p_h_in, "p_full": p_full, "eta_d": eta_d, "v_full": v_full,
             "n_d_full": n_d_full, "p_d_full": p_d_full, "x_per_eta": x_per_eta,
             "p_relief_in": hydraulics.hydraulic_power(sc.relief_pressure_bar, q) / eta_h}
    p_e = engine_power(terms)
    over = np.asarray(p_e > p_full)
    # No output power (cannot be over full load too). The drive term is >= 0 wherever the displacement is in
    # range, so where the hydraulic term alone exceeds the threshold the full-grid test is not needed.
    no_output = None if np.all(np.asarray(p_h_in) > MIN_OUTPUT_POWER_KW) else p_e <= MIN_OUTPUT_POWER_KW
    # The fuel rate is written over the engine power, so a map allocates one grid of floats, not two
    # (SimulationResult.engine_power_kw computes it again from the terms when it is read).
    fuel = engine.fuel_rate(n, p_e, cal.willans, overwrite_power=True)

    shape = np.broadcast_shapes(n.shape, x.shape, over.shape, np.shape(fuel))
    fuel = np.broadcast_to(fuel, shape)
    # The over-full-load mask read as int8 is already the reason code (0 feasible, 1 over full load): one
    # pass over the grid. Codes set later take precedence; copyto broadcasts a mask of one axis over the grid,
    # a pass over all of it even where the mask holds nothing to set.
    reason = over.view(np.int8) if over.shape == shape else np.broadcast_to(over, shape).astype(np.int8)
    if no_output is not None:
        np.copyto(reason, NO_OUTPUT_POWER, where=no_output)
    lo, hi = max(0.0, cal.hst.displacement_ratio[0]), min(1.0, cal.hst.displacement_ratio[-1])
    for code, outside in ((OUTSIDE_DISPLACEMENT_RANGE, ~((x >= lo) & (x <= hi))),  # NaN displacement too
                          (OUTSIDE_SPEED_RANGE, ~cal.full_load.in_range(n))):
        if np.any(outside):
            np.copyto(reason, code, where=outside)
    return SimulationResult(fuel, reason, terms)


def simulate_at_travel_speed(engine_speed_rpm, travel_speed_m_per_s, calibration, scenario=None):
    """Simulate at engine speeds [rpm] and travel speeds [m/s] instead of displacement ratios.

    The displacement ratio follows from article Eq. 5; points needing more than full displacement
    are flagged infeasible.

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    travel_speed_m_per_s : array_like
        Travel speed [m/s].
    calibration : Calibration
    scenario : Scenario, optional

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (5). See docs/model.md.
    """
    sc = scenario or Scenario()
    x = driving.displacement_ratio_from_travel_speed(travel_speed_m_per_s, engine_speed_rpm, sc.max_travel_speed(calibration),
                                                     calibration.reference_engine_speed_rpm)
    return simulate(engine_speed_rpm, x, calibration, sc)

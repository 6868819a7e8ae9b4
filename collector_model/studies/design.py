"""Design optimiser: the scenario values that minimise fuel per hectare over a work profile, under limits.

A design is a scenario (:class:`~collector_model.model.simulation.Scenario`) whose chosen keys
(the decision variables) take values within bounds. At every travel speed of the work profile the
operating point is the lowest-fuel engine speed (and the displacement it needs) among the points
that meet the :class:`~collector_model.studies.limits.OperatingLimits`, exactly as
:func:`~collector_model.studies.analysis.fuel_optimal_operation` picks it with those limits, so
``compare`` with the same limits reproduces a design's figures. Fuel per hectare over the profile
is total fuel over total area::

    fuel_l_per_ha = sum(w_i F_i) / (density sum(w_i C_i))

with ``w_i`` the time shares, ``F_i`` the fuel rates [kg/h] and ``C_i`` the field capacities [ha/h].
A design is feasible when every profile speed has an operating point meeting every limit; an
infeasible design names the limit that fails first (order of
:data:`~collector_model.studies.limits.CONSTRAINTS`) and at which speeds. A stall margin in the limits is judged
by jam runs of the dynamic model at each design's candidates, cheapest first, all profile speeds at once
(:func:`~collector_model.studies.stall_limit.stall_safe_allowed`, as the optimum search does).

The search is :func:`scipy.optimize.differential_evolution` over the unit box of the variables
(Latin hypercube start seeded, the baseline's values among the first members when inside the
bounds, infeasible designs penalised by how far they miss), then a bounded Nelder-Mead polish (with a stall
margin a compass search, which polls designs together).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
import pandas as pd
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from collector_model.errors import InfeasibleRequestError, InputError
from collector_model.inputs.scenarios import SCENARIO_KEYS, scenario_to_toml
from collector_model.model.driving import max_travel_speed
from collector_model.model.fieldwork import field_capacity, fuel_per_hectare
from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed
from collector_model.studies.analysis import check_engine_speed_range, check_search_budget
from collector_model.studies.limits import CONSTRAINTS, OperatingLimits, limit_violations, peak_load_factor
from collector_model.studies.stall_limit import check_jam_budget, stall_safe_allowed

#: Added to the objective of an infeasible design, so that any feasible design ranks before it [L/ha].
PENALTY_L_PER_HA = 1e3
#: A limit binds when the schedule comes within this share of it (the engine-speed grid is 1 rpm) [-].
BINDING_TOLERANCE = 0.005
#: Designs evaluated together (their jam runs in one integration; their simulations held at once) [-].
DESIGN_BATCH = 32
#: Scenario fields that cannot be decision variables (not numbers, or not a design choice).
NOT_VARIABLES = ("name", "pump", "driving_only")


@dataclass(frozen=True)
class DesignVariable:
    """One decision variable: a numeric scenario key and its bounds.

    Attributes
    ----------
    key : str
        As written in a scenario file, e.g. ``driving.max_travel_speed_m_per_s``.
    field : str
        The Scenario field it sets.
    low, high : float
        Bounds, in the key's unit.
    """

    key: str
    field: str
    low: float
    high: float

    def value(self, u):
        """Value at position ``u`` [0-1] of the bounds."""
        return self.low + (self.high - self.low) * float(u)


def design_variable(key, low, high):
    """A DesignVariable from a scenario key (``table.key`` or the Scenario field name) and bounds.

    Raises InputError for an unknown or non-numeric key, ``low >= high`` or a bound the scenario refuses.
    """
    fields = {f"{t}.{k}" if t else k: f for (t, k), f in SCENARIO_KEYS.items() if f not in NOT_VARIABLES}
    name = next((k for k, f in fields.items() if key in (k, f)), None)
    if name is None:
        raise InputError(f"'{key}' is not a numeric scenario key", column=key, expected="one of " + ", ".join(fields))
    if not (np.isfinite([low, high]).all() and low < high):
        raise InputError(f"bounds {low}:{high} of {name}", column=name, expected="finite LO < HI")
    for bound in (low, high):
        try:
            Scenario(**{fields[name]: float(bound)})
        except InputError as exc:
            raise InputError(f"bound {bound:g} of {name}: {exc.message}", column=name, expected=exc.expected) from None
    return DesignVariable(name, fields[name], float(low), float(high))


def parse_vary(text):
    """A DesignVariable from ``KEY=LO:HI`` (command line ``--vary``)."""
    key, sep, bounds = str(text).partition("=")
    parts = bounds.split(":")
    try:
        low, high = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"--vary '{text}' is not KEY=LO:HI",
                         expected="e.g. driving.max_travel_speed_m_per_s=0.6:1.4") from None
    if not sep:
        raise InputError(f"--vary '{text}' is not KEY=LO:HI", expected="e.g. hydraulics.flow_scale=0.6:1.0")
    return design_variable(key.strip(), low, high)


def scenario_value(scenario, field_name, calibration):
    """A scenario field's value, the machine's or the calibrated one where the scenario keeps it (None)."""
    value = getattr(scenario.for_machine(calibration), field_name)
    return float(getattr(calibration, field_name)) if value is None else value


@dataclass(frozen=True, eq=False)
class DesignEvaluation:
    """One design evaluated over the work profile.

    Attributes
    ----------
    scenario : Scenario
    schedule : pandas.DataFrame
        Per profile speed: ``time_share``, the operating point (``engine_speed_rpm``, ``displacement_pct``,
        ``pump_flow_l_per_min``, ``engine_power_kw``, ``fuel_rate_kg_per_h``, ``load_factor``,
        ``peak_load_factor`` with relief events), ``field_capacity_ha_per_h``, ``fuel_l_per_ha``,
        ``feasible``, ``failing_constraint`` (where infeasible) and ``limited_by`` (the limit that moved the
        point away from the lowest-fuel point within full load, where one did); with a stall margin,
        ``moved_by_stall_margin`` (the cheapest point meeting the steady limits stalled in the jam).
    fuel_l_per_h, fuel_l_per_ha, co2_kg_per_ha : float
        Over the profile (NaN when infeasible); L/h while collecting.
    cost_per_ha : float or None
        None when the scenario has no fuel price.
    failing : dict
        Failing limit -> travel speeds [m/s] where it fails (empty when feasible).
    violation : float
        Time-weighted distance from meeting the limits (0 when feasible) [-].
    """

    scenario: Scenario
    schedule: pd.DataFrame
    fuel_l_per_h: float
    fuel_l_per_ha: float
    co2_kg_per_ha: float
    cost_per_ha: float | None
    failing: dict
    violation: float

    @property
    def feasible(self):
        return not self.failing

    def failure_text(self):
        """``limit at 0.1, 0.2 m/s; ...`` for an infeasible design."""
        return "; ".join(f"{name} ({CONSTRAINTS[name]}) fails at {', '.join(f'{v:g}' for v in speeds)} m/s"
                         for name, speeds in self.failing.items())


@dataclass(frozen=True, eq=False)
class DesignProblem:
    """A base scenario, decision variables, a work profile, limits and the engine speeds searched.

    Attributes
    ----------
    base : Scenario
        The baseline design; the variables change it.
    variables : tuple of DesignVariable
    profile : WorkProfile
    calibration : Calibration
    limits : OperatingLimits
    engine_speed_range_rpm : (float, float) or None
        Engine speeds searched [rpm]; None: the calibration's machine's (:func:`~collector_model.studies.ranges.search_range`).
    engine_speed_step_rpm : float
    pump : {"fixed", "variable"} or None
        Pump of the designs (None: the base scenario's).
    droop : GovernorDroop or None
        The governor's droop, which the jam runs of a stall margin in ``limits`` need.
    dynamics : EngineDynamics or None
        Dynamic constants of those jam runs (default: the calibration's).
    """

    base: Scenario
    variables: tuple
    profile: object
    calibration: object
    limits: OperatingLimits = field(default_factory=OperatingLimits)
    engine_speed_range_rpm: tuple | None = None
    engine_speed_step_rpm: float = 1.0
    pump: str | None = None
    droop: object = None
    dynamics: object = None

    def __post_init__(self):
        if not self.variables:
            raise InputError("no decision variable", expected="at least one --vary KEY=LO:HI")
        if self.limits.min_stall_margin_s > 0 and self.droop is None:
            raise InputError("a stall margin needs the governor's droop", column="min_stall_margin_s",
                             expected="hydraulic tests with lever settings to fit the droop to, or no stall margin")
        keys = [v.key for v in self.variables]
        if len(set(keys)) < len(keys):
            raise InputError(f"a decision variable is given twice: {', '.join(keys)}", expected="each key once")
        object.__setattr__(self, "engine_speed_range_rpm", check_engine_speed_range(  # the range searched, resolved
            self.engine_speed_range_rpm, self.engine_speed_step_rpm, self.calibration))
        # every design simulates each profile speed at each engine speed at once: held to the budget of `optimum`
        check_search_budget(self.profile.travel_speed_m_per_s, self.engine_speed_range_rpm, self.engine_speed_step_rpm,
                            "the design search", "the work profile's rows (--profile) or the engine speed range and "
                                                 "step (--engine-speed)")
        if self.limits.min_stall_margin_s > 0:  # at worst every candidate of a design is a jam run
            check_jam_budget(self.profile.travel_speed_m_per_s.size * self.speeds_rpm.size,
                             self.limits.min_stall_margin_s, "the design search",
                             "the work profile's rows, the engine speed range and step or the stall margin")
        pump = self.pump or self.base.pump
        for v in self.variables:
            if v.field == "variable_flow_l_per_min" and pump != "variable":
                raise InputError(f"{v.key} only acts on a variable pump", column=v.key,
                                 expected='hydraulics.pump = "variable" in the scenario (or --pump variable)')
            if v.field == "pump_flow_scale" and pump != "fixed":
                raise InputError(f"{v.key} only acts on a fixed pump", column=v.key,
                                 expected='hydraulics.pump = "fixed", or vary hydraulics.flow_l_per_min')
        # Each bound with the others at the base values must be a machine the model can run (e.g. a working
        # pressure above the relief setting is refused here, naming the key, not midway through the search).
        base = self.base_values()
        for i, v in enumerate(self.variables):
            for bound in (v.low, v.high):
                values = base.copy()
                values[i] = bound
                try:
                    simulate(self.engine_speed_range_rpm[0], 0.5, self.calibration, self.scenario_at(values))
                except InputError as exc:
                    raise InputError(f"{v.key} = {bound:g}: {exc.message}", column=v.key, expected=exc.expected) from None

    @property
    def speeds_rpm(self):
        lo, hi = self.engine_speed_range_rpm
        return np.arange(lo, hi + 1e-9, self.engine_speed_step_rpm)

    def scenario_at(self, values, name=None):
        """The design with ``values`` (one per variable) in the base scenario."""
        changes = {v.field: float(x) for v, x in zip(self.variables, values, strict=True)}
        if self.pump:
            changes["pump"] = self.pump
        return replace(self.base, name=name or f"{self.base.name}, optimised", **changes)

    def base_values(self):
        """The base scenario's value of each variable."""
        return np.array([scenario_value(self.base, v.field, self.calibration) for v in self.variables])

    def _arrays(self, scenario):
        """Operating point per profile speed and the limits' state, numpy only (the optimiser's inner loop)."""
        return self._arrays_many([scenario])[0]

    def _arrays_many(self, scenarios):
        """:meth:`_arrays` of several designs, their jam runs (of a stall margin) integrated together."""
        v = self.profile.travel_speed_m_per_s
        steady = [self._steady(sc) for sc in scenarios]
        safe = [a["candidates"] for a in steady]
        if self.limits.min_stall_margin_s > 0:
            shape = safe[0].shape
            stack = lambda q: np.stack([np.broadcast_to(getattr(a["sim"], q), shape) for a in steady])  # noqa: E731
            sims = SimpleNamespace(**{q: stack(q) for q in ("engine_speed_rpm", "engine_power_kw", "fuel_rate_kg_per_h")})
            safe = stall_safe_allowed(sims, v, np.stack(safe), self.limits.min_stall_margin_s, self.calibration,
                                      self.droop, list(scenarios), self.dynamics)
        return [self._with_margin(a, ok) for a, ok in zip(steady, safe, strict=True)]

    def _steady(self, scenario):
        """The steady limits of one design: its simulation, their failures and the candidates meeting them all."""
        v = self.profile.travel_speed_m_per_s
        sim = simulate_at_travel_speed(self.speeds_rpm[None, :], v[:, None], self.calibration, scenario)
        fails = limit_violations(sim, self.limits)
        # Diagnose each speed by intersecting the limits in order: the first that leaves no point fails.
        candidates = np.ones(sim.shape, bool)
        failing = np.full(v.size, "", dtype=object)
        for name, bad in fails.items():
            candidates = candidates & ~bad
            failing[(failing == "") & ~candidates.any(axis=1)] = name
        return {"sim": sim, "fails": fails, "candidates": candidates, "failing": failing}

    def _with_margin(self, a, safe):
        """The operating points of a design's :meth:`_steady` state among the candidates ``safe`` that survive the jam."""
        sim, fails, candidates, failing = a["sim"], a["fails"], a["candidates"], a["failing"]
        rows = np.arange(failing.size)
        fuel = np.asarray(sim.fuel_rate_kg_per_h)
        steady_best = np.argmin(np.where(candidates, fuel, np.inf), axis=1)
        fails["min_stall_margin"] = candidates & ~safe  # the candidates whose jam runs stalled
        failing[(failing == "") & ~safe.any(axis=1)] = "min_stall_margin"
        best = np.argmin(np.where(safe, fuel, np.inf), axis=1)
        free = np.argmin(np.where(~fails["reachable"], fuel, np.inf), axis=1)
        ok = failing == ""
        violation = 0.0
        if not ok.all():
            # How far each failing speed misses: displacement beyond full, flow short of the minimum, load beyond
            # the margin, at its closest engine speed; the search is steered by it towards feasible designs.
            miss = (np.maximum(np.asarray(sim.displacement_ratio) - 1.0, 0.0)
                    + np.maximum(self.limits.min_flow_l_per_min - np.asarray(sim.pump_flow_l_per_min), 0.0)
                    / max(self.limits.min_flow_l_per_min, 1.0)
                    + np.maximum(peak_load_factor(sim) - self.limits.max_load_factor, 0.0))
            miss = np.where(np.isfinite(miss), miss, 10.0).min(axis=1) + 1e-3
            violation = float(np.sum(self.profile.time_share * np.where(ok, 0.0, miss)))
        return {"sim": sim, "rows": rows, "best": best, "free": free, "ok": ok, "failing": failing, "fails": fails,
                "violation": violation, "margin_moved": ok & (best != steady_best),
                "fuel": fuel[rows, best]}

    def _totals(self, scenario, fuel_kg_per_h):
        scenario = scenario.for_machine(self.calibration)
        w = self.profile.time_share
        capacity = field_capacity(self.profile.travel_speed_m_per_s, scenario.working_width_m, scenario.field_efficiency)
        fuel_l_per_h = float(np.sum(w * fuel_kg_per_h)) / scenario.fuel_density_kg_per_l
        per_ha = float(fuel_per_hectare(np.sum(w * fuel_kg_per_h), np.sum(w * capacity), scenario.fuel_density_kg_per_l))
        return fuel_l_per_h, per_ha, capacity

    def objective(self, values):
        """Fuel per hectare over the profile [L/ha]; an infeasible design ranks after every feasible one."""
        fuel, _failing, violation = self.fuel_per_hectare(values)
        return penalised(fuel, violation)

    def fuel_per_hectare(self, values):
        """``(fuel_l_per_ha, failing limits, violation)`` of the design with ``values``; NaN fuel when infeasible."""
        return self.fuel_per_hectare_many([values])[0]

    def fuel_per_hectare_many(self, values):
        """:meth:`fuel_per_hectare` of several designs (a sequence of ``values``), :data:`DESIGN_BATCH` at a time: the
        jam runs of a stall margin are integrated together, which costs little more than one design's."""
        out = []
        for i in range(0, len(values), DESIGN_BATCH):
            scenarios = [self.scenario_at(x) for x in values[i:i + DESIGN_BATCH]]
            for sc, a in zip(scenarios, self._arrays_many(scenarios), strict=True):
                if not a["ok"].all():
                    out.append((np.nan, [n for n in CONSTRAINTS if (a["failing"] == n).any()], a["violation"]))
                else:
                    out.append((self._totals(sc, a["fuel"])[1], [], 0.0))
        return out

    def evaluate(self, scenario):
        """A :class:`DesignEvaluation` of a scenario over the profile."""
        a = self._arrays(scenario)
        sim, rows, best, ok = a["sim"], a["rows"], a["best"], a["ok"]
        pick = lambda q: np.where(ok, np.broadcast_to(q, sim.engine_power_kw.shape)[rows, best], np.nan)  # noqa: E731
        fuel = pick(sim.fuel_rate_kg_per_h)
        fuel_l_per_h, fuel_l_per_ha, capacity = self._totals(scenario, fuel)
        moved = ok & (best != a["free"])
        limited_by = np.full(rows.size, "", dtype=object)
        for name in reversed(list(CONSTRAINTS)[1:]):  # the first limit the free optimum breaks
            limited_by[moved & a["fails"][name][rows, a["free"]]] = name
        schedule = pd.DataFrame({
            "travel_speed_m_per_s": self.profile.travel_speed_m_per_s, "time_share": self.profile.time_share,
            "engine_speed_rpm": pick(sim.engine_speed_rpm), "displacement_pct": 100 * pick(sim.displacement_ratio),
            "pump_flow_l_per_min": pick(sim.pump_flow_l_per_min), "engine_power_kw": pick(sim.engine_power_kw),
            "fuel_rate_kg_per_h": fuel, "load_factor": pick(sim.load_factor), "peak_load_factor": pick(peak_load_factor(sim)),
            "field_capacity_ha_per_h": capacity,
            "fuel_l_per_ha": fuel_per_hectare(fuel, capacity, scenario.fuel_density_kg_per_l),
            "feasible": ok, "failing_constraint": a["failing"], "limited_by": limited_by})
        if self.limits.min_stall_margin_s > 0:  # where the jam runs took a dearer point than the steady limits allow
            schedule["moved_by_stall_margin"] = a["margin_moved"]
        failing = {name: self.profile.travel_speed_m_per_s[a["failing"] == name].tolist()
                   for name in CONSTRAINTS if (a["failing"] == name).any()}
        if failing:
            fuel_l_per_h = fuel_l_per_ha = np.nan
        price = scenario.fuel_price_per_l
        return DesignEvaluation(scenario, schedule, fuel_l_per_h, fuel_l_per_ha, fuel_l_per_ha * scenario.co2_kg_per_l,
                                fuel_l_per_ha * price if price > 0 else None, failing, a["violation"])

    def binding_constraints(self, evaluation):
        """Limits the schedule comes within :data:`BINDING_TOLERANCE` of, and variables at a bound."""
        s = evaluation.schedule
        binding = []
        top = float(self.profile.travel_speed_m_per_s.max())
        sc = evaluation.scenario
        cal = self.calibration
        reach = max_travel_speed(self.engine_speed_range_rpm[1], sc.max_travel_speed(cal), cal.reference_engine_speed_rpm)
        if top >= reach * (1 - BINDING_TOLERANCE):
            binding.append("reachable")
        qmin = self.limits.min_flow_l_per_min
        if qmin > 0 and s["pump_flow_l_per_min"].min() <= qmin * (1 + BINDING_TOLERANCE):
            binding.append("min_working_flow")
        # Relief pressure is at least the working pressure: the peak load factor is the relief event's. With a stall
        # margin the jam runs judge relief events instead (limits.limit_violations).
        margin = self.limits.min_stall_margin_s > 0
        load = s["load_factor" if margin else "peak_load_factor"].max()
        if not margin and load >= 1 - BINDING_TOLERANCE:
            binding.append("no_stall_risk")
        if load >= self.limits.max_load_factor * (1 - BINDING_TOLERANCE):
            binding.append("max_load_factor")
        if margin and s["moved_by_stall_margin"].any():
            binding.append("min_stall_margin")
        for var in self.variables:
            value, span = getattr(sc, var.field), var.high - var.low
            if value <= var.low + 1e-3 * span:
                binding.append(f"{var.key} at lower bound {var.low:g}")
            elif value >= var.high - 1e-3 * span:
                binding.append(f"{var.key} at upper bound {var.high:g}")
        return binding


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The best design found and the baseline.

    Attributes
    ----------
    problem : DesignProblem
    values : dict
        Variable key -> best value.
    best, baseline : DesignEvaluation
    binding_constraints : list of str
    n_evaluations : int
        Designs evaluated by the search.
    n_failed_stall_margin : int
        Of those, the designs a stall margin made infeasible (some profile speed without a point surviving the jam).
    """

    problem: DesignProblem
    values: dict
    best: DesignEvaluation
    baseline: DesignEvaluation
    binding_constraints: list
    n_evaluations: int
    n_failed_stall_margin: int = 0

    def stall_margin_text(self):
        """What the stall margin required and which designs failed it; empty without a margin."""
        margin = self.problem.limits.min_stall_margin_s
        if not margin > 0:
            return ""
        failed = [f"{label} at {', '.join(f'{v:g}' for v in e.failing['min_stall_margin'])} m/s"
                  for label, e in (("the baseline", self.baseline), ("the best design", self.best))
                  if "min_stall_margin" in e.failing]
        return (f"Stall margin {margin:g} s required: every operating point survives a stone jam of {margin:g} s "
                f"(dynamic model); {self.n_failed_stall_margin} of {self.n_evaluations} designs searched failed it"
                + (f"; so does {'; '.join(failed)}" if failed else ""))

    @property
    def saving_l_per_ha(self):
        """Fuel saved against the baseline [L/ha]; None when the baseline breaks the limits (nothing to compare)."""
        if not self.baseline.feasible:
            return None
        return self.baseline.fuel_l_per_ha - self.best.fuel_l_per_ha

    @property
    def saving_pct(self):
        """[%] of the baseline's fuel; None when the baseline breaks the limits."""
        saving = self.saving_l_per_ha
        return None if saving is None else 100 * saving / self.baseline.fuel_l_per_ha

    def summary(self):
        """Best against baseline: fuel L/h and L/ha, CO2/ha, cost/ha (one row each)."""
        rows = []
        for label, e in (("baseline", self.baseline), ("best design", self.best)):
            rows.append({"design": label, "scenario": e.scenario.name, "feasible": e.feasible,
                         "fuel_l_per_h": e.fuel_l_per_h, "fuel_l_per_ha": e.fuel_l_per_ha,
                         "co2_kg_per_ha": e.co2_kg_per_ha, "cost_per_ha": e.cost_per_ha,
                         "failing_constraints": e.failure_text(),
                         "min_stall_margin_s": self.problem.limits.min_stall_margin_s})
        return pd.DataFrame(rows)

    def to_toml(self, profile_name=""):
        """The best design as a scenario file, with what it achieves and how ``compare`` reproduces it in comments."""
        lim = self.problem.limits
        baseline = (f"(baseline {self.baseline.fuel_l_per_ha:.3f} L/ha, saving {self.saving_pct:.2f} %)"
                    if self.baseline.feasible else "(the baseline breaks the limits, no saving to state: "
                    + self.baseline.failure_text().replace("\n", " ") + ")")
        header = [
            f"# optimise-design: {self.best.fuel_l_per_ha:.3f} L/ha over the work profile {profile_name}".rstrip(),
            f"# {baseline}, with operating points",
            f"# limited to pump flow >= {lim.min_flow_l_per_min:g} L/min and load factor <= {lim.max_load_factor:g}:",
            f"# `compare` reproduces it with --min-flow-l-per-min {lim.min_flow_l_per_min:g} "
            f"--max-load-factor {lim.max_load_factor:g}.",
        ]
        if lim.min_stall_margin_s > 0:  # compare takes no stall margin: say so rather than claim it reproduces the points
            header[-2:] = [f"# limited to pump flow >= {lim.min_flow_l_per_min:g} L/min, load factor <= "
                           f"{lim.max_load_factor:g} and a stall margin of {lim.min_stall_margin_s:g} s (every "
                           "operating point survives a stone jam that long);",
                           f"# `optimum --min-stall-margin-s {lim.min_stall_margin_s:g}` checks a point's margin "
                           "(`compare` takes none)."]
        return "\n".join(header) + "\n" + scenario_to_toml(self.best.scenario)

    def to_dict(self):
        """The JSON document of ``optimise-design --json``."""
        return {"best": self.values, "feasible": self.best.feasible, "fuel_l_per_ha": self.best.fuel_l_per_ha,
                "fuel_l_per_h": self.best.fuel_l_per_h, "co2_kg_per_ha": self.best.co2_kg_per_ha,
                "cost_per_ha": self.best.cost_per_ha,
                "baseline_fuel_l_per_ha": self.baseline.fuel_l_per_ha if self.baseline.feasible else None,
                "baseline_feasible": self.baseline.feasible, "baseline_failing": self.baseline.failure_text() or None,
                "saving_l_per_ha": self.saving_l_per_ha, "saving_pct": self.saving_pct,
                "binding_constraints": self.binding_constraints,
                "limits": {"min_flow_l_per_min": self.problem.limits.min_flow_l_per_min,
                           "max_load_factor": self.problem.limits.max_load_factor,
                           "min_stall_margin_s": self.problem.limits.min_stall_margin_s},
                "stall_margin": self.stall_margin_text() or None,
                "baseline_failing_stall_margin": "min_stall_margin" in self.baseline.failing,
                "n_failed_stall_margin": self.n_failed_stall_margin,
                "schedule": self.best.schedule.drop(columns=["feasible", "failing_constraint"]).to_dict("records"),
                "n_evaluations": self.n_evaluations}


def optimise_design(problem, seed=0, popsize=10, maxiter=40, polish=True):
    """Search the variables' bounds for the design of lowest fuel per hectare meeting every limit.

    Parameters
    ----------
    problem : DesignProblem
    seed : int, default 0
        Seed of the start population and of the evolution (the same seed gives the same result).
    popsize, maxiter : int
        Population per variable and generations of the differential evolution.
    polish : bool, default True
        Refine the evolution's best by a bounded Nelder-Mead search; with a stall margin, where each evaluation is
        an integration of jam runs, by a compass search (:func:`compass_search`), whose poll designs are
        integrated together.

    Returns
    -------
    DesignResult

    Raises
    ------
    InfeasibleRequestError
        When no design within the bounds meets the limits; the message names the limit that fails.
    """
    lo = np.array([v.low for v in problem.variables])
    span = np.array([v.high - v.low for v in problem.variables])
    cache, failed_margin = {}, set()

    def f_many(us):
        """The objective of the designs in the columns of ``us`` (unit box), each design evaluated once."""
        keys = [tuple(np.round(np.clip(u, 0.0, 1.0), 12)) for u in np.asarray(us, dtype=float).T]
        new = [key for key in dict.fromkeys(keys) if key not in cache]
        for key, (fuel, failing, violation) in zip(new, problem.fuel_per_hectare_many(
                [lo + span * np.asarray(key) for key in new]), strict=True):
            cache[key] = penalised(fuel, violation)
            if "min_stall_margin" in failing:
                failed_margin.add(key)
        return np.array([cache[key] for key in keys])

    def f(u):
        return float(f_many(np.asarray(u, dtype=float)[:, None])[0])

    k = len(problem.variables)
    init = qmc.LatinHypercube(d=k, seed=seed).random(max(popsize * k, 5))
    base_u = (problem.base_values() - lo) / span
    if np.all((base_u >= 0) & (base_u <= 1)):
        init[0] = base_u
    # With a stall margin a generation is evaluated at once, its jam runs integrated together (so the population is
    # updated once a generation); without one, design by design as the evolution goes.
    together = problem.limits.min_stall_margin_s > 0
    de = differential_evolution(f_many if together else f, [(0.0, 1.0)] * k, init=init, seed=seed, maxiter=maxiter,
                                tol=1e-8, polish=False, vectorized=together, updating="deferred" if together else "immediate")
    u = de.x
    if polish and de.fun < PENALTY_L_PER_HA and together:
        u = compass_search(f_many, u, de.fun, maxfev=150 * k)
    elif polish and de.fun < PENALTY_L_PER_HA:
        refined = minimize(f, u, method="Nelder-Mead", bounds=[(0.0, 1.0)] * k,
                           options={"xatol": 1e-5, "fatol": 1e-9, "maxfev": 150 * k, "initial_simplex": _simplex(u)})
        if refined.fun < de.fun:  # de.fun is f(u)
            u = refined.x
    values = lo + span * np.clip(u, 0, 1)
    best = problem.evaluate(problem.scenario_at(values))
    if not best.feasible:
        raise InfeasibleRequestError(f"no design within the bounds meets the limits; the closest: {best.failure_text()}",
                                     expected="wider bounds, a lower minimum flow, a higher load-factor margin or a "
                                              "shorter stall margin")
    baseline = problem.evaluate(problem.base)
    return DesignResult(problem, {v.key: float(x) for v, x in zip(problem.variables, values, strict=True)}, best, baseline,
                        problem.binding_constraints(best), len(cache), len(failed_margin))


def penalised(fuel_l_per_ha, violation):
    """The search's objective [L/ha]: the fuel, or for an infeasible design (NaN fuel) a penalty above every feasible
    one that grows with its ``violation`` [-]."""
    return PENALTY_L_PER_HA * (1.0 + violation) if np.isnan(fuel_l_per_ha) else fuel_l_per_ha


def compass_search(f_many, u, f_u, step=0.05, xatol=1e-5, maxfev=150):
    """Bounded compass search in the unit box from ``u`` (objective ``f_u``): poll ``u`` plus and minus ``step``
    along each axis, all ``2 k`` designs in one call of ``f_many`` (the columns of its argument); move to the best
    poll design if it improves, else halve the step, until the step is below ``xatol`` or ``maxfev`` designs
    were polled. Returns the best design found (``u`` itself if none improves)."""
    axes = np.vstack([np.eye(u.size), -np.eye(u.size)])
    polled = 0
    while step >= xatol and polled < maxfev:
        polls = np.clip(u + step * axes, 0.0, 1.0)
        values = f_many(polls.T)
        polled += len(polls)
        best = int(np.argmin(values))
        if values[best] < f_u:
            u, f_u = polls[best], values[best]
        else:
            step /= 2
    return u


def _simplex(u, step=0.05):
    """Nelder-Mead start simplex around ``u`` inside the unit box."""
    points = [u]
    for i in range(u.size):
        p = u.copy()
        p[i] = p[i] + step if p[i] + step <= 1 else p[i] - step
        points.append(p)
    return np.array(points)

"""Engine sizing: candidate engines, from files or scaled from the calibrated one, over a work profile and events.

Each engine is put in the calibrated machine (its Willans line and full-load curve in place of the calibrated
engine's; the rotating inertia, when a default, scales with displacement) and evaluated at the fuel-optimal lever
setting of every travel speed of the profile: fuel per hectare, the steady torque reserve, the longest stone jam
survived and the speed sag of a jam. The smallest engine meeting the limits is the answer.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model import defaults as D
from collector_model.errors import InputError, is_finite_number
from collector_model.inputs.datasets import load_full_load_curve, load_no_load_fuel
from collector_model.model import engine
from collector_model.model.dynamics import engine_dynamics, powertrain
from collector_model.model.fieldwork import field_capacity
from collector_model.model.integration import simulate_transient
from collector_model.model.scaling import scaled_engine
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import fuel_optimal_set_speed
from collector_model.studies.transients import JAM_START_S, event_response, jam_program, longest_jam_survived

#: Columns of the sizing table.
SIZING_COLUMNS = ("engine", "scaled", "displacement_cc", "rated_power_kw", "fuel_l_per_ha", "torque_reserve",
                  "stall_margin_s", "max_sag_rpm", "meets_limits", "failing")


@dataclass(frozen=True, eq=False)
class EngineCandidate:
    """An engine to size: its Willans line, full-load curve and displacement.

    Attributes
    ----------
    name : str
    willans : WillansLine
    full_load : FullLoadCurve
    displacement_cc : float or None
        [cm3]
    scaled : bool
        Scaled from the calibrated engine (not measured).
    """

    name: str
    willans: object
    full_load: object
    displacement_cc: float | None
    scaled: bool = False

    @property
    def rated_power_kw(self):
        speeds = np.asarray(self.full_load.engine_speed_rpm)
        return float(np.max(engine.full_load_power(speeds, self.full_load)))


@dataclass(frozen=True)
class SizingLimits:
    """What an engine must meet.

    Attributes
    ----------
    min_torque_reserve : float
        Smallest ``1 - load factor`` over the profile [-].
    min_stall_margin_s : float
        Shortest longest-jam-survived over the profile [s].
    max_sag_rpm : float
        Largest speed sag of the sizing jam [rpm].
    """

    min_torque_reserve: float = D.SIZING_MIN_TORQUE_RESERVE
    min_stall_margin_s: float = D.SIZING_MIN_STALL_MARGIN_S
    max_sag_rpm: float = D.SIZING_MAX_SAG_RPM

    def __post_init__(self):
        for name in ("min_torque_reserve", "min_stall_margin_s", "max_sag_rpm"):
            v = getattr(self, name)
            if not (is_finite_number(v) and v >= 0):
                raise InputError(f"sizing limit {name} = {v!r}", column=name, expected="a number >= 0")


def candidate_from_files(full_load_source, no_load_source, name=None, displacement_cc=None, slope_degree=2):
    """An engine from a full-load curve and no-load fuel samples (files as the study engine's)."""
    full = engine.FullLoadCurve.from_frame(load_full_load_curve(full_load_source))
    no_load = load_no_load_fuel(no_load_source)
    line = engine.fit_no_load_fuel_line(no_load["engine_speed_rpm"], no_load["fuel_rate_kg_per_h"])
    willans = engine.fit_willans_line_from_full_load(full, line, slope_degree)
    label = name or (full_load_source if isinstance(full_load_source, str) else getattr(full_load_source, "name", "engine"))
    return EngineCandidate(str(label), willans, full, displacement_cc)


def scaled_candidates(calibration, displacements_cc, stroke_mm=None):
    """Engines scaled from the calibrated one to each displacement [cm3] (needs its displacement and stroke)."""
    machine = calibration.machine
    base_cc = getattr(machine, "displacement_cc", None)
    base_stroke = getattr(machine, "stroke_mm", None)
    if not base_cc or not base_stroke:
        raise InputError("scaling engines needs the calibrated engine's displacement and stroke",
                         column="engine.displacement_cc, engine.stroke_mm",
                         expected="both in the machine specification")
    out = []
    for cc in np.atleast_1d(np.asarray(displacements_cc, dtype=float)):
        line, curve = scaled_engine(calibration.willans, calibration.full_load, base_cc, base_stroke, float(cc), stroke_mm)
        out.append(EngineCandidate(f"{cc:g} cm3 (scaled)", line, curve, float(cc), True))
    return out


def calibrated_candidate(calibration):
    """The calibrated engine itself as a candidate."""
    return EngineCandidate("calibrated engine", calibration.willans, calibration.full_load,
                           getattr(calibration.machine, "displacement_cc", None))


def with_engine(calibration, candidate):
    """The calibration with the candidate's engine (and its displacement in the machine specification)."""
    machine = calibration.machine
    if machine is not None and candidate.displacement_cc:
        machine = replace(machine, displacement_cc=candidate.displacement_cc)
    return replace(calibration, willans=candidate.willans, full_load=candidate.full_load, machine=machine)


def evaluate_engine(calibration, droop, candidate, profile, scenario=None, limits=None, jam_s=0.5, max_jam_s=5.0,
                    step_s=0.005, dynamics=None):
    """One row of the sizing table (dict) and the per-speed table of an engine over a work profile."""
    limits = limits or SizingLimits()
    sc = (scenario or Scenario()).for_machine(calibration)
    cal = with_engine(calibration, candidate)
    v = np.asarray(profile.travel_speed_m_per_s, dtype=float)
    # levers searched as on the Maps page: the machine's search range (maximum-torque to rated speed)
    opt = fuel_optimal_set_speed(v, cal, droop, scenario, None, 5.0)
    hi = float(candidate.full_load.engine_speed_rpm[-1])
    dyn = dynamics or engine_dynamics(cal)
    train = powertrain(cal, droop, scenario, dyn)
    lever = opt["set_engine_speed_rpm"].to_numpy(dtype=float)
    ok = opt["feasible"].to_numpy(dtype=bool)
    lever_run = np.where(ok, lever, hi)
    margin = np.where(ok, longest_jam_survived(train, lever_run, v, max_jam_s, step_s), np.nan)
    res = simulate_transient(train, jam_program(lever_run, v, jam_s), JAM_START_S + jam_s + 2.0, step_s,
                             record_step_s=step_s * 4)
    sag = np.where(ok, event_response(res, JAM_START_S).sag_rpm, np.nan)
    reserve = 1.0 - opt["load_factor"].to_numpy(dtype=float)
    w = np.asarray(profile.time_share, dtype=float)
    capacity = field_capacity(v, sc.working_width_m, sc.field_efficiency)
    fuel_l_per_ha = float(np.sum(w * opt["fuel_rate_kg_per_h"])) / sc.fuel_density_kg_per_l / float(np.sum(w * capacity))
    per_speed = opt.assign(torque_reserve=reserve, stall_margin_s=margin, sag_rpm=sag)
    failing = []
    if not ok.all():
        failing.append("reachable")
    if not np.nanmin(reserve, initial=np.inf) >= limits.min_torque_reserve:
        failing.append("torque_reserve")
    if not np.nanmin(margin, initial=np.inf) >= limits.min_stall_margin_s:
        failing.append("stall_margin")
    if not np.nanmax(sag, initial=0.0) <= limits.max_sag_rpm:
        failing.append("sag")
    row = {"engine": candidate.name, "scaled": candidate.scaled, "displacement_cc": candidate.displacement_cc,
           "rated_power_kw": candidate.rated_power_kw, "fuel_l_per_ha": fuel_l_per_ha if ok.all() else np.nan,
           "torque_reserve": float(np.nanmin(reserve, initial=np.nan)) if ok.any() else np.nan,
           "stall_margin_s": float(np.nanmin(margin)) if ok.any() else np.nan,
           "max_sag_rpm": float(np.nanmax(sag)) if ok.any() else np.nan,
           "meets_limits": not failing, "failing": ", ".join(failing)}
    return row, per_speed, dyn.assumptions


@dataclass(frozen=True, eq=False)
class SizingResult:
    """The sizing table (smallest engine first), each engine's per-speed table and the smallest meeting the limits.

    Attributes
    ----------
    table : pandas.DataFrame
        :data:`SIZING_COLUMNS`, ordered by rated power.
    per_speed : dict
        Engine name -> its fuel-optimal operation with ``torque_reserve``, ``stall_margin_s``, ``sag_rpm``.
    smallest : str or None
        The smallest engine meeting the limits.
    limits : SizingLimits
    assumptions : tuple of str
    """

    table: pd.DataFrame
    per_speed: dict
    smallest: str | None
    limits: SizingLimits
    assumptions: tuple = ()


def size_engines(calibration, droop, candidates, profile, scenario=None, limits=None, **options):
    """Evaluate engines over a work profile and a stone jam, ranked by rated power (:class:`SizingResult`)."""
    if not candidates:
        raise InputError("no engine to size", expected="candidate engine files or displacements to scale to")
    limits = limits or SizingLimits()
    rows, per, assumptions = [], {}, set()
    for c in candidates:  # one engine at a time: each has its own curves (the runs within are vectorised)
        row, table, used = evaluate_engine(calibration, droop, c, profile, scenario, limits, **options)
        rows.append(row)
        per[c.name] = table
        assumptions.update(used)
    table = pd.DataFrame(rows, columns=list(SIZING_COLUMNS)).sort_values("rated_power_kw", kind="stable")
    table = table.reset_index(drop=True)
    meeting = table[table["meets_limits"]]
    return SizingResult(table, per, None if meeting.empty else str(meeting["engine"].iloc[0]), limits,
                        tuple(sorted(assumptions)))

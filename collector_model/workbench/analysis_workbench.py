"""The analyses behind the Validation and Maps pages, free of any user-interface library: validation of
the calibration in use, metric tables, map requests and bundles, slider ranges from the machine.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from collector_model.errors import InputError
from collector_model.identify import validation
from collector_model.inputs.spec import study_machine
from collector_model.model.simulation import Scenario
from collector_model.studies import analysis, ranges
from collector_model.studies.analysis import MAP_AXES
from collector_model.studies.envelope import Envelope, calibrated_envelope, extrapolated, mark_extrapolated, scenario_loads
from collector_model.studies.limits import OperatingLimits
from collector_model.workbench.state import ARTICLE_TARGETS

# ---------------------------------------------------------------------------------------------
# Analyses behind the pages
# ---------------------------------------------------------------------------------------------


def validation_result(cal, field_tests, load="representative"):
    """:func:`~collector_model.identify.validation.validate` of the calibration on the field table."""
    return validation.validate(cal, field_tests, load=load)


def is_study_machine(machine):
    """Whether a machine specification is the study's (the article's published targets apply to it only)."""
    return machine == study_machine()


def metrics_table(result, study=True):
    """Validation metrics, with the article's published R2 and MAPE beside them for the study's machine
    (``study``; NaN for another machine, whose data the article did not see)."""
    df = result.metrics_frame()
    keys = list(result.metrics)
    df.insert(1, "key", keys)
    if not study:
        return df.assign(article_r2=np.nan, article_mape_pct=np.nan)
    df["article_r2"] = [ARTICLE_TARGETS.get(k, (np.nan, np.nan))[0] for k in keys]
    df["article_mape_pct"] = [ARTICLE_TARGETS.get(k, (np.nan, np.nan))[1] for k in keys]
    return df


@dataclass(frozen=True)
class MapRequest:
    """A map grid: engine speed [rpm] range x second axis range, ``resolution`` points each way.

    ``second_range`` is in percent of displacement for ``axis="displacement"`` and in m/s for
    ``axis="travel_speed"``. Engine-speed ranges left None are the calibration's maximum-torque to
    rated speed (:meth:`resolved`), the band the machine works in. ``min_flow_l_per_min``: the conveyors'
    minimum flow [L/min] every full-system optimum meets (0: none; the driving unit alone has no conveyors);
    ``min_stall_margin_s``: the shortest stone jam [s] every full-system optimum survives (0: none), by jam runs of
    the dynamic model with the governor ``droop`` (a :class:`~collector_model.model.governor.GovernorDroop`).
    """

    axis: str = "displacement"
    engine_speed_range_rpm: tuple | None = None
    second_range: tuple = (0.0, 100.0)
    resolution: int = 101
    optimal_speed_range_rpm: tuple | None = None
    pump_pressure_bar: float | None = None
    sprocket_torque_nm: float | None = None
    min_flow_l_per_min: float = 0.0
    min_stall_margin_s: float = 0.0
    droop: object = None

    def __post_init__(self):
        self.limits()  # refuses a bad minimum flow or stall margin, naming it
        if self.axis not in MAP_AXES:
            raise InputError(f"unknown map axis '{self.axis}'", expected=f"one of {', '.join(MAP_AXES)}")
        a, b = self.second_range
        speeds_ok = self.engine_speed_range_rpm is None or 0 < self.engine_speed_range_rpm[0] < self.engine_speed_range_rpm[1]
        if not (speeds_ok and 0 <= a < b):
            raise InputError("map ranges must be increasing and non-negative", expected="start < stop")
        if not 2 <= int(self.resolution) <= 1001:
            raise InputError(f"map resolution {self.resolution} is out of range", expected="2 to 1001 points per axis")

    def resolved(self, cal):
        """This request with the engine-speed ranges it leaves None taken from the calibration's machine."""
        search = ranges.search_range(cal)[0]
        return replace(self, engine_speed_range_rpm=self.engine_speed_range_rpm or search,
                       optimal_speed_range_rpm=self.optimal_speed_range_rpm or search)

    def axes(self):
        """The grid's engine speeds (or lever settings) [rpm] and second-axis values (of a resolved request)."""
        return (np.linspace(*self.engine_speed_range_rpm, int(self.resolution)),
                np.linspace(*self.second_range, int(self.resolution)))

    def limits(self):
        """OperatingLimits of the full-system optima: the minimum flow alone (the working pressure's load, no relief
        events) and the stall margin (None without either)."""
        limits = OperatingLimits(self.min_flow_l_per_min, relief_events=False, min_stall_margin_s=self.min_stall_margin_s)
        return limits if (self.min_flow_l_per_min > 0 or self.min_stall_margin_s > 0) else None

    def scenarios(self):
        """The full-system scenario at the request's pressure and torque, and the same driving only."""
        base = Scenario(pump_pressure_bar=self.pump_pressure_bar, sprocket_torque_nm=self.sprocket_torque_nm)
        return base, replace(base, name="driving only", driving_only=True)


@dataclass(frozen=True)
class MapBundle:
    """Full system and driving-only maps on the same grid, with fuel-optimal operation of each.

    Attributes
    ----------
    request : MapRequest
    full, driving_only : SimulationResult
        Grids of shape ``(resolution, resolution)`` (engine speed x second axis).
    optimal_full, optimal_driving : pandas.DataFrame
        :func:`~collector_model.studies.analysis.fuel_optimal_operation` over the travel speeds of the map.
    extrapolated_full, extrapolated_driving : ndarray of bool or None
        Grid points outside the envelope the field data calibrated (None: no envelope given); the optimum
        tables then carry an ``extrapolated`` column too.
    """

    request: MapRequest
    full: object
    driving_only: object
    optimal_full: pd.DataFrame
    optimal_driving: pd.DataFrame
    extrapolated_full: object = None
    extrapolated_driving: object = None


def regression_or_none(result):
    """:func:`~collector_model.studies.analysis.map_regression_summary`, or None when the map has too few feasible points."""
    try:
        return analysis.map_regression_summary(result)
    except InputError:
        return None


def field_envelope(wb):
    """The calibrated envelope of a workbench's field table as plain tuples (a cache key for :func:`compute_maps`)."""
    env = calibrated_envelope(wb.datasets.field, wb.calibration)
    return (env.engine_speed_rpm, env.displacement_ratio, env.pump_pressure_bar, env.sprocket_torque_nm)


def compute_maps(cal, request, envelope=None):
    """Simulate both maps of a :class:`MapRequest` and their fuel-optimal operating curves.

    ``envelope``: :func:`field_envelope` tuples; the grid points and optima outside it are then marked.
    """
    request = request.resolved(cal)
    n, second = request.axes()
    base, drive = request.scenarios()
    if request.axis == "displacement":
        full = analysis.simulate_map(n, second / 100.0, cal, base)
        driving = analysis.simulate_map(n, second / 100.0, cal, drive)
    else:
        full = analysis.simulate_travel_speed_map(n, second, cal, base)
        driving = analysis.simulate_travel_speed_map(n, second, cal, drive)
    opt = lambda sc, limits=None: analysis.map_optimal_curve(full, cal, sc, request.optimal_speed_range_rpm,  # noqa: E731
                                                             limits=limits, droop=request.droop)
    optimal_full, optimal_driving = opt(base, request.limits()), opt(drive)
    masks = (None, None)
    if envelope is not None:
        env = Envelope(*envelope)
        masks = tuple(extrapolated(r.engine_speed_rpm, r.displacement_ratio, env, **scenario_loads(sc, cal))
                      for r, sc in ((full, base), (driving, drive)))
        optimal_full, optimal_driving = (mark_extrapolated(o, env, sc, cal)
                                         for o, sc in ((optimal_full, base), (optimal_driving, drive)))
    return MapBundle(request, full, driving, optimal_full, optimal_driving, *masks)


def map_table(bundle):
    """Both maps as one long table (one row per grid point and system), with reason text."""
    full = bundle.full.to_frame().assign(system="full system")
    drive = bundle.driving_only.to_frame().assign(system="driving only")
    return pd.concat([full, drive], ignore_index=True)


@dataclass(frozen=True)
class SliderRanges:
    """Bounds and defaults of the pages' speed sliders for a calibration, with the reason for each [rpm, m/s].

    Attributes
    ----------
    speed_span : (float, float)
        Engine-speed slider bounds: idle to maximum speed.
    search : (float, float)
        Default engine speeds of maps and of the optimum search: maximum-torque speed to rated speed.
    travel_span, travel_default : (float, float)
        Travel-speed slider bounds (the HST at full displacement and maximum speed) and default
        (at the reference speed), rounded to 0.01 m/s.
    scenario_travel_top : float
        Top of travel-speed sliders for scenarios, which may change the final ratio: half again ``travel_span``.
    travel_chart : (float, float)
        Default travel speeds of per-hectare charts: two ninths of that top speed to all of it.
    named_travel_speeds : tuple of float
        Default travel speeds of the tables at named speeds: two to six ninths of that top speed.
    speed_reason, search_reason : str
    """

    speed_span: tuple
    search: tuple
    travel_span: tuple
    travel_default: tuple
    speed_reason: str
    search_reason: str

    @property
    def scenario_travel_top(self):
        return max(round(self.travel_span[1] * 1.5, 2), 0.1)

    @property
    def named_travel_speeds(self):
        """Default travel speeds of the tables at named speeds: 2/9 to 6/9 of the top speed at the reference speed
        in five steps, rounded to 0.01 m/s (the study's 0.2 to 0.6 m/s on its machine's 0.9 m/s) [m/s]."""
        return tuple(round(self.travel_default[1] * k / 9, 2) for k in range(2, 7))

    @property
    def travel_chart(self):
        """Default travel speeds of per-hectare charts: from two ninths of the top speed (below it fuel per
        hectare climbs steeply and dwarfs the rest) to all of it [m/s]."""
        top = self.travel_default[1]
        return max(round(2 * top / 9, 2), 0.01), top


def slider_ranges(cal):
    """:class:`SliderRanges` of a calibration (from the machine it carries and its full-load curve)."""
    span, span_reason = ranges.map_range(cal)
    search, search_reason = ranges.search_range(cal)
    travel_span, travel_default = (tuple(round(v, 2) for v in r) for r in ranges.travel_speed_range(cal))
    return SliderRanges(span, search, travel_span, travel_default, span_reason, search_reason)


def regression_tables(bundle):
    """Coefficient and model tables of both maps' regression summaries (:func:`regression_or_none`, computed here,
    only where they are shown: they take twice the time of the maps), with a ``system`` column."""
    coef, models = [], []
    for system, result in (("full system", bundle.full), ("driving only", bundle.driving_only)):
        reg = regression_or_none(result)
        if reg is None:
            continue
        coef.append(reg.coefficients.assign(system=system))
        models.append(reg.models.assign(system=system))
    if not coef:
        return pd.DataFrame(), pd.DataFrame()
    return pd.concat(coef, ignore_index=True), pd.concat(models, ignore_index=True)


def optimal_table(bundle):
    """Fuel-optimal operation of both systems in one table."""
    return pd.concat([bundle.optimal_full.assign(system="full system"),
                      bundle.optimal_driving.assign(system="driving only")], ignore_index=True)

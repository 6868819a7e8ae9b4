"""The Scenarios page's two maps and its comparison at the fuel-optimal point, computed by the page and, for the
default workspace's first visit, by the server's warm-up (not a page: underscore): one place for the cached calls
and the figures' inputs, so that the page finds what the warm-up made."""

from __future__ import annotations

from collector_model import plots
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting as R
from collector_model.workbench import study_workbench as SW
from pages import _shared as S
from pages import _studies as T
from pages._maps_figures import STYLES  # the Maps page's map styles, its initial one first

#: The page's initial travel speed step of the comparison chart [m/s] and engine speed search steps offered [rpm].
TRAVEL_STEP_M_PER_S = 0.05
SEARCH_STEPS_RPM = [1.0, 2.0, 5.0, 10.0]


def first_pair(offered):
    """The pair mapped when the page opens: the first two names offered (the one name twice if it is alone)."""
    return offered[0], offered[min(1, len(offered) - 1)]


def pair_maps(wb, sa, sb, axis, speed_range, second_range, resolution, optimal_range):
    """``(maps, args)``: the maps of scenarios ``sa`` and ``sb`` on the workbench ``wb``'s calibration over the grid
    the range form gives, and the arguments they are cached under (what their figures depend on)."""
    args = (wb.calibration_json, SW.scenario_key(sa), SW.scenario_key(sb), axis, tuple(speed_range),
            tuple(second_range), int(resolution), tuple(optimal_range))
    return T.cached_scenario_maps(*args), args


def pair_figure(maps, args, quantity, style, show_stall, shared_scale):
    """``(build, inputs)`` of the "scenario_pair" figure (:func:`pages._shared.show_figure`)."""
    options = (quantity, style, bool(show_stall), bool(shared_scale))
    return (lambda: plots.scenario_pair_figure(maps, *options)), (args, options)


def comparisons(wb, keys, named, search, search_step, engine_speed, travel_chart, travel_step):
    """``(answer, comparison, build, inputs)``: the scenarios (TOML ``keys``) compared at the ``named`` travel speeds
    and along the chart's ``travel_chart`` range in ``travel_step`` steps [m/s], searching engine speeds ``search``
    in ``search_step`` [rpm] (or at one ``engine_speed``), and the "scenario_comparison" figure's build and inputs."""
    search, step = tuple(search), float(search_step)
    answer = T.cached_comparison(wb.calibration_json, keys, named, search, step, engine_speed)
    travel = tuple(float(v) for v in SW.travel_speeds(*travel_chart, travel_step))
    comparison = T.cached_comparison(wb.calibration_json, keys, travel, search, step, engine_speed)
    inputs = (wb.calibration_json, keys, search, step, engine_speed, *travel_chart, travel_step)
    return answer, comparison, (lambda: plots.scenario_comparison_figure(comparison)), inputs


def warm_up_first_visit():
    """Compute the maps and comparisons of the Scenarios page's first visit on the default workspace, with its
    widgets' initial values, and build its pair and comparison figures, for every session
    (:func:`pages._shared.warm_figure`). Runs outside any script run."""
    wb = S.default_workbench()
    limits = AW.slider_ranges(wb.calibration)
    items = T.FIRST_SCENARIOS
    name_a, name_b = first_pair(SW.pair_names(items))
    axis = next(iter(AW.MAP_AXES))
    speed_range, second_range, optimal_range = T.range_defaults(axis, limits, limits.travel_span)
    maps, args = pair_maps(wb, SW.scenario_by_name(items, name_a), SW.scenario_by_name(items, name_b), axis,
                           speed_range, second_range, T.DEFAULT_RESOLUTION, optimal_range)
    build, inputs = pair_figure(maps, args, next(iter(plots.MAP_QUANTITIES)), STYLES[0], True, False)
    S.warm_figure(build, "scenario_pair", inputs, wb)
    keys = tuple(SW.scenario_key(SW.scenario_by_name(items, n)) for n in dict.fromkeys([*SW.scenario_names(items), name_b]))
    named = tuple(float(v) for v in R.parse_travel_speeds(R.format_travel_speeds(limits.named_travel_speeds)))
    *_, build, inputs = comparisons(wb, keys, named, limits.search, SEARCH_STEPS_RPM[0], None, limits.travel_chart,
                                    TRAVEL_STEP_M_PER_S)
    S.warm_figure(build, "scenario_comparison", inputs, wb)

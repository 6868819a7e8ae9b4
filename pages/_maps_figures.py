"""The Maps page's maps and its main figures, computed by the page and, for the default workspace's first visit, by
the server's warm-up (not a page: underscore): one place for the cached call and the figures' inputs, so that the
page finds what the warm-up made."""

from __future__ import annotations

from collector_model import plots
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import validation_workbench as VW
from pages import _shared as S
from pages import _studies as T

#: The map styles the page offers, its initial one first.
STYLES = ["heatmap", "contour"]
#: The map resolutions the page offers [points per axis].
RESOLUTIONS = [21, 51, 101, 151, 201, 251, 301]


def map_args(wb, axis, speed_range, second_range, resolution, optimal_range, pressure, torque):
    """The positional arguments of the cached maps of the workbench ``wb`` (grid ranges as the range form gives
    them, pump pressure [bar], total sprocket torque [N m])."""
    return (wb.calibration_json, axis, tuple(speed_range), tuple(second_range), int(resolution), tuple(optimal_range),
            float(pressure), float(torque))


def maps(wb, args, min_flow, stall_margin, droop=None):
    """``(bundle, map_inputs)``: both maps of :func:`map_args` ``args`` (over lever settings with a governor
    ``droop``), their optima keeping a minimum conveyor flow [L/min] and stall margin [s], and what every figure of
    them depends on. Raises InputError as the maps do."""
    if droop is None:
        envelope, margin = AW.field_envelope(wb), VW.stall_margin_options(wb, stall_margin)
        bundle = S.cached_maps(*args, envelope=envelope, min_flow_l_per_min=float(min_flow), **margin)
        return bundle, (args, envelope, float(min_flow), tuple(sorted(margin.items())))
    set_args = (args[0], VW.droop_key(droop), *args[1:])
    bundle = T.cached_set_speed_maps(*set_args, min_flow_l_per_min=float(min_flow),
                                     min_stall_margin_s=float(stall_margin))
    return bundle, (set_args, float(min_flow), float(stall_margin))


def map_figure(bundle, map_inputs, quantity, style, shared_scale):
    """``(build, inputs)`` of the "map" figure (:func:`pages._shared.show_figure`)."""
    shared_scale = bool(shared_scale)
    return (lambda: plots.map_figure(bundle, quantity, style, shared_scale)), (map_inputs, quantity, style, shared_scale)


def optimal_figure(bundle, map_inputs):
    """``(build, inputs)`` of the "optimal" figure (:func:`pages._shared.show_figure`)."""
    return (lambda: plots.optimal_operation_figure(bundle)), map_inputs


def warm_up_first_visit():
    """Compute the maps of the Maps page's first visit on the default workspace, with its widgets' initial values,
    and build its "map" and "optimal" figures, for every session (:func:`pages._shared.warm_figure`). Runs outside
    any script run."""
    wb = S.default_workbench()
    cal = wb.calibration
    limits = AW.slider_ranges(cal)
    axis = next(iter(AW.MAP_AXES))
    speed_range, second_range, optimal_range = T.range_defaults(axis, limits, limits.travel_default)
    args = map_args(wb, axis, speed_range, second_range, T.DEFAULT_RESOLUTION, optimal_range,
                    S.scenario_value("pump_pressure_bar", cal.pump_pressure_bar), cal.sprocket_torque_nm)
    bundle, map_inputs = maps(wb, args, DW.default_min_flow(wb.datasets), 0.0)
    for key, (build, inputs) in {"map": map_figure(bundle, map_inputs, next(iter(plots.MAP_QUANTITIES)), STYLES[0], False),
                                 "optimal": optimal_figure(bundle, map_inputs)}.items():
        S.warm_figure(build, key, inputs, wb)

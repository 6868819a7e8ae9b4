"""Operating maps: map panels, full system beside driving only, fuel-optimal operation, ASABE and band maps."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.errors import InputError
from collector_model.model.simulation import REASON_LABELS
from collector_model.plots.figure_style import (
    FIELD_COLOURS,
    INFEASIBLE_COLOURS,
    MAP_QUANTITIES,
    SEQUENTIAL_SCALE,
    STALL_COLOUR,
    _axes,
    _finish,
    _nice_step,
    add_level_lines,
    add_optimal_curve,
    coloraxis_name,
    colour_axis,
    padded,
    panel_colour_axes,
)
from collector_model.studies.analysis import MAP_AXES


def _add_map_panel(fig, result, optimal, quantity, axis, col, shown, style="heatmap", min_label_share=0.02,
                   set_speed=None, coloraxis="coloraxis"):
    """Add one map panel; ``shown`` collects legend groups already in the legend (each appears once).

    ``set_speed``: the lever settings [rpm] of the rows of a map simulated at set speeds (x axis).
    ``coloraxis``: the layout colour axis of the panel's values.
    """

    def first(group):
        new = group not in shown
        shown.add(group)
        return new

    attr, qlabel, unit, scale, fmt = MAP_QUANTITIES[quantity]
    x, y = _axes(result, axis)
    speed = "N"
    if set_speed is not None:
        x, speed = np.asarray(set_speed, dtype=float), "N_set"
    ylabel = MAP_AXES[axis]
    values = np.asarray(getattr(result, attr), dtype=float) * scale
    z = np.where(result.feasible, values, np.nan).T.astype(np.float32)
    hover = (f"{speed} = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>{qlabel} = %{{z:{fmt}}} {unit}"
             "<extra></extra>")
    if style == "contour":
        fig.add_trace(go.Contour(z=z, x=x, y=y, coloraxis=coloraxis, connectgaps=False, hovertemplate=hover,
                                 contours={"showlabels": True}, name=qlabel, showlegend=False), row=1, col=col)
    else:
        fig.add_trace(go.Heatmap(z=z, x=x, y=y, coloraxis=coloraxis, hovertemplate=hover, name=qlabel,
                                 showlegend=False), row=1, col=col)
    reasons = np.asarray(result.infeasible_reason)
    for code in sorted(int(c) for c in np.unique(reasons) if c != 0):
        mask = reasons == code
        label = REASON_LABELS.get(code, f"code {code}")
        colour = INFEASIBLE_COLOURS.get(code, "#999999")
        fig.add_trace(go.Heatmap(
            z=np.where(mask, 1.0, np.nan).T.astype(np.float32), x=x, y=y, showscale=False,
            colorscale=[[0, colour], [1, colour]], zmin=0, zmax=1, name=f"Infeasible: {label}",
            legendgroup=f"infeasible-{code}", showlegend=first(f"infeasible-{code}"),
            hovertemplate=f"{speed} = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>infeasible: {label}"
                          "<extra></extra>"), row=1, col=col)
        if mask.mean() >= min_label_share:
            ii, jj = np.nonzero(mask)
            ci, cj = ii.mean(), jj.mean()
            k = int(np.argmin((ii - ci) ** 2 + (jj - cj) ** 2))
            fig.add_annotation(x=float(x[ii[k]]), y=float(y[jj[k]]), text=f"infeasible:<br>{label}", showarrow=False,
                               font={"color": "white", "size": 11}, bgcolor="rgba(60,60,60,0.6)", row=1, col=col)
    if axis == "displacement":
        iso = np.asarray(result.travel_speed_m_per_s, dtype=float).T
        iso_name, iso_hover = "Iso travel speed [m/s]", "V = %{customdata:.2f} m/s"
    else:
        iso = 100.0 * np.asarray(result.displacement_ratio, dtype=float).T
        iso = np.where(iso <= 100.0, iso, np.nan)
        iso_name, iso_hover = "Iso HST displacement [%]", "x = %{customdata:.0f} %"
    finite = iso[np.isfinite(iso)]
    if finite.size:
        step = _nice_step(float(finite.max() - finite.min()))
        levels = step * np.arange(1, np.floor(float(finite.max()) / step + 1e-9) + 1)
        add_level_lines(fig, x, y, iso, levels, iso_name, "white", hover=iso_hover, label_format=".3g",
                        legendgroup="iso", showlegend=first("iso"), row=1, col=col)
    if optimal is not None and bool(optimal["feasible"].any()):
        ok = optimal[optimal["feasible"]]
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        add_optimal_curve(fig, ok["engine_speed_rpm" if set_speed is None else "set_engine_speed_rpm"], oy,
                          ok["travel_speed_m_per_s"], ok["fuel_rate_kg_per_h"], row=1, col=col,
                          showlegend=first("opt"), speed=speed)
        edge = ok[ok["at_search_limit"]] if "at_search_limit" in ok else ok.iloc[:0]
        if len(edge):
            ey = 100.0 * edge["displacement_ratio"] if axis == "displacement" else edge["travel_speed_m_per_s"]
            fig.add_trace(go.Scatter(
                x=edge["engine_speed_rpm" if set_speed is None else "set_engine_speed_rpm"], y=ey, mode="markers",
                marker={"symbol": "square-open", "size": 9, "color": "magenta", "line": {"width": 2}},
                name="Optimum on a limit of the search", legendgroup="limit", showlegend=first("limit"),
                hovertemplate="on a limit of the search (engine speed range or full displacement)<extra></extra>"),
                row=1, col=col)
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    fig.update_xaxes(title_text=xtitle, range=padded(x), row=1, col=col)
    fig.update_yaxes(title_text=ylabel, range=padded(y), row=1, col=col)
    return values[np.asarray(result.feasible)]


def single_map_figure(result, quantity="fuel_rate", title="", optimal=None, axis="displacement", style="heatmap"):
    """One map panel of a quantity (infeasible points masked and labelled, iso lines, optional optimum curve).

    Parameters
    ----------
    result : SimulationResult
        A grid of shape (n_speed, n_second_axis).
    quantity : str
        Key of :data:`MAP_QUANTITIES`.
    title : str
    optimal : pandas.DataFrame, optional
        From :func:`collector_model.studies.analysis.fuel_optimal_operation`.
    axis : {"displacement", "travel_speed"}
    style : {"heatmap", "contour"}
    """
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    _attr, qlabel, unit, _scale, _fmt = MAP_QUANTITIES[quantity]
    fig = make_subplots(rows=1, cols=1)
    values = _add_map_panel(fig, result, optimal, quantity, axis, 1, set(), style=style)
    fig.update_layout(coloraxis=colour_axis([values], quantity, f"{qlabel} [{unit}]"))
    return _finish(fig, title or f"{qlabel} [{unit}]", f"map_{quantity}", height=620)


def map_figure(bundle, quantity="fuel_rate", style="heatmap", shared_scale=False):
    """Full system beside driving-only for a map quantity, each panel on its own colour scale (or one shared).

    Infeasible points are masked in grey and labelled with their reason; white lines are iso
    travel speeds (displacement axis) or iso displacements (travel-speed axis); the magenta line
    is the fuel-optimal engine speed at each travel speed.

    Parameters
    ----------
    bundle : MapBundle
        From :func:`collector_model.workbench.analysis_workbench.compute_maps`.
    quantity : str
        Key of :data:`MAP_QUANTITIES`.
    style : {"heatmap", "contour"}
    shared_scale : bool
        One colour scale for both panels (to compare colours across them); else each panel's own.
    """
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    axis = bundle.request.axis
    _attr, qlabel, unit, _scale, _fmt = MAP_QUANTITIES[quantity]
    fig = make_subplots(rows=1, cols=2, shared_yaxes=False, horizontal_spacing=0.1 if shared_scale else 0.16,
                        subplot_titles=("Full system (hydraulics + driving)", "Driving unit only (hydraulics off)"))
    shown = set()
    set_speed = getattr(bundle, "set_engine_speed_rpm", None)  # a map over governor lever settings
    values = [_add_map_panel(fig, res, opt, quantity, axis, col, shown, style=style, set_speed=set_speed,
                             coloraxis=coloraxis_name(col, shared_scale))
              for col, res, opt in ((1, bundle.full, bundle.optimal_full), (2, bundle.driving_only, bundle.optimal_driving))]
    panel_colour_axes(fig, values, quantity, f"[{unit}]", shared=shared_scale)
    for col, (result, mask) in enumerate(((bundle.full, getattr(bundle, "extrapolated_full", None)),
                                          (bundle.driving_only, getattr(bundle, "extrapolated_driving", None))), 1):
        if mask is not None:
            _add_extrapolation_overlay(fig, result, mask, axis, col, shown, set_speed)
    axis_name = "displacement" if axis == "displacement" else "travel_speed"
    speed_name = "engine speed" if set_speed is None else "lever setting"
    return _finish(fig, f"{qlabel} [{unit}] over {speed_name} × {MAP_AXES[axis].split(' [')[0]}",
                   f"map_{quantity}_vs_{speed_name.replace(' ', '_')}_and_{axis_name}", height=620)


def optimal_operation_figure(bundle):
    """Fuel-optimal engine speed and fuel rate against travel speed, full system and driving only."""
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    # The full system is drawn first, wide and light, so the driving-only line on top (narrow, dashed)
    # never hides it where both optima coincide (often at the lowest engine speed searched).
    styles = (("Full system", bundle.optimal_full, {"color": FIELD_COLOURS[0], "width": 6}, 0.55),
              ("Driving unit only", bundle.optimal_driving, {"color": FIELD_COLOURS[1], "width": 2, "dash": "dash"}, 1.0))
    for name, df, line, opacity in styles:
        fig.add_trace(go.Scatter(x=df["travel_speed_m_per_s"], y=df["engine_speed_rpm"], mode="lines", opacity=opacity,
                                 line=line, name=name, legendgroup=name,
                                 hovertemplate="V = %{x:.3f} m/s<br>N = %{y:.0f} rpm<extra>" + name + "</extra>"),
                      row=1, col=1)
        fig.add_trace(go.Scatter(x=df["travel_speed_m_per_s"], y=df["fuel_rate_kg_per_h"], mode="lines", opacity=opacity,
                                 line=line, showlegend=False, legendgroup=name,
                                 hovertemplate="V = %{x:.3f} m/s<br>fuel = %{y:.3f} kg/h<extra>" + name + "</extra>"),
                      row=2, col=1)
    lo, hi = bundle.request.optimal_speed_range_rpm
    fig.update_yaxes(title_text="Optimal engine speed [rpm]", row=1, col=1)
    fig.update_yaxes(title_text="Minimum fuel rate [kg/h]", row=2, col=1)
    fig.update_xaxes(title_text="Travel speed [m/s]", row=2, col=1)
    return _finish(fig, f"Fuel-optimal operation (engine speed searched {lo:.0f}-{hi:.0f} rpm)",
                   "fuel_optimal_operation", height=560)



def _add_extrapolation_overlay(fig, result, mask, axis, col, shown, set_speed=None):
    """Light shading of the feasible points outside the envelope the field data calibrated."""
    out = np.asarray(result.feasible) & np.asarray(mask)
    if not out.any():
        return
    x, y = _axes(result, axis)
    if set_speed is not None:
        x = np.asarray(set_speed, dtype=float)
    first = "extrapolated" not in shown
    shown.add("extrapolated")
    fig.add_trace(go.Heatmap(
        z=np.where(out, 1.0, np.nan).T.astype(np.float32), x=x, y=y, showscale=False, zmin=0, zmax=1,
        colorscale=[[0, "rgba(255,255,255,0.35)"], [1, "rgba(255,255,255,0.35)"]],
        name="Extrapolated: outside the field data's engine speeds, displacements, pressure or torque",
        legendgroup="extrapolated", showlegend=first,
        hovertemplate="extrapolated beyond the calibrated field data<extra></extra>"), row=1, col=col)


def _add_stall_overlay(fig, result, axis, col, shown, set_speed=None):
    """Red hatch-like overlay and dashed outline where a relief event would overload the engine (feasible points)."""
    risk = np.asarray(result.feasible) & np.asarray(result.stall_risk)
    if not risk.any():
        return False
    x, y = _axes(result, axis)
    if set_speed is not None:
        x = np.asarray(set_speed, dtype=float)
    cd = np.dstack([np.asarray(result.relief_engine_power_kw, dtype=np.float32).T,  # hover only: float32 halves it
                    np.asarray(result.full_load_power_kw, dtype=np.float32).T])  # both already of the map's shape
    first = "stall" not in shown
    shown.add("stall")
    fig.add_trace(go.Heatmap(
        z=np.where(risk, 1.0, np.nan).T.astype(np.float32), x=x, y=y, showscale=False, zmin=0, zmax=1,
        colorscale=[[0, "rgba(214,39,40,0.38)"], [1, "rgba(214,39,40,0.38)"]], customdata=cd,
        name="Relief event would overload the engine (stall risk)", legendgroup="stall", showlegend=first,
        hovertemplate="stall risk: at relief pressure the engine needs %{customdata[0]:.2f} kW<br>"
                      "of %{customdata[1]:.2f} kW full load<extra></extra>"), row=1, col=col)
    add_level_lines(fig, x, y, risk.T, [0.5], "Relief event would overload the engine (outline)", STALL_COLOUR,
                    width=2, dash="dash", legendgroup="stall", row=1, col=col)
    return True



def asabe_map_figure(bundle, asabe_fuel_kg_per_h):
    """The full-system map's fuel rate by ASABE D497.7 beside calibrated minus ASABE.

    Parameters
    ----------
    bundle : MapBundle
        From :func:`collector_model.workbench.analysis_workbench.compute_maps`.
    asabe_fuel_kg_per_h : ndarray
        :func:`collector_model.studies.comparison.asabe_fuel_map` of ``bundle.full`` [kg/h].
    """
    result, axis = bundle.full, bundle.request.axis
    x, y = _axes(result, axis)
    set_speed = getattr(bundle, "set_engine_speed_rpm", None)
    if set_speed is not None:
        x = np.asarray(set_speed, dtype=float)
    calibrated = np.where(result.feasible, result.fuel_rate_kg_per_h, np.nan)
    diff = calibrated - asabe_fuel_kg_per_h
    ylabel = MAP_AXES[axis]
    hover = f"N = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>"
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.16,
                        subplot_titles=("ASABE D497.7 fuel rate [kg/h]", "Calibrated minus ASABE [kg/h]"))
    fig.add_trace(go.Heatmap(z=asabe_fuel_kg_per_h.T.astype(np.float32), x=x, y=y, coloraxis="coloraxis",
                             hovertemplate=hover + "ASABE fuel = %{z:.3f} kg/h<extra></extra>", name="ASABE"),
                  row=1, col=1)
    fig.add_trace(go.Heatmap(z=diff.T.astype(np.float32), x=x, y=y, coloraxis="coloraxis2",
                             hovertemplate=hover + "calibrated - ASABE = %{z:+.3f} kg/h<extra></extra>",
                             name="calibrated - ASABE"), row=1, col=2)
    asabe, d = fig.layout.xaxis.domain, fig.layout.xaxis2.domain
    fig.update_layout(coloraxis=colour_axis([asabe_fuel_kg_per_h], title="[kg/h]", x=asabe[1] + 0.005, diverging=False),
                      coloraxis2=colour_axis([diff], title="Δ [kg/h]", x=d[1] + 0.005, diverging=True))
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    for col in (1, 2):
        fig.update_xaxes(title_text=xtitle, range=padded(x), row=1, col=col)
        fig.update_yaxes(title_text=ylabel, range=padded(y), row=1, col=col)
    return _finish(fig, "ASABE D497.7 general fuel model on the full-system map (same engine power); blank where "
                        "infeasible", "asabe_fuel_map", height=560)



def fuel_band_figure(bundle, band):
    """Width of the Monte Carlo 5-95 % fuel-rate band over the full-system map, with the fuel-optimal curve.

    Parameters
    ----------
    bundle : MapBundle
        The map the band was computed on (its full system).
    band : dict
        From :func:`collector_model.workbench.validation_workbench.fuel_band`.
    """
    axis = bundle.request.axis
    res = bundle.full
    set_speed = getattr(bundle, "set_engine_speed_rpm", None)
    x, y = _axes(res, axis)
    speed = "N"
    if set_speed is not None:
        x, speed = np.asarray(set_speed, dtype=float), "N_set"
    ylabel = MAP_AXES[axis]
    cd = np.dstack([band["p5"].T, band["p50"].T, band["p95"].T, band["relative_width_pct"].T])
    fig = go.Figure()
    width = np.asarray(band["width"], dtype=float)
    finite = width[np.isfinite(width)]
    # A sequential scale from 0 to the widest band: dark is narrow, bright is wide, and no end looks like the other.
    fig.add_trace(go.Heatmap(
        z=width.T.astype(np.float32), x=x, y=y, colorscale=SEQUENTIAL_SCALE, customdata=cd, zmin=0.0,
        zmax=float(finite.max()) if finite.size and finite.max() > 0 else 1.0,
        colorbar={"title": {"text": "5-95 % band width [kg/h]", "side": "right"}}, name="band width",
        hovertemplate=(f"{speed} = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>"
                       "fuel 5 / 50 / 95 %: %{customdata[0]:.3f} / %{customdata[1]:.3f} / %{customdata[2]:.3f} kg/h<br>"
                       "width = %{z:.3f} kg/h (%{customdata[3]:.2f} % of median)<extra></extra>")))
    opt = bundle.optimal_full
    ok = opt[opt["feasible"]]
    if len(ok):
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        add_optimal_curve(fig, ok["engine_speed_rpm" if set_speed is None else "set_engine_speed_rpm"], oy,
                          ok["travel_speed_m_per_s"], ok["fuel_rate_kg_per_h"], speed=speed)
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    fig.update_xaxes(title_text=xtitle, range=padded(x))
    fig.update_yaxes(title_text=ylabel, range=padded(y))
    return _finish(fig, "Monte Carlo 5-95 % band of the fuel rate, full system (blank: infeasible)",
                   "map_fuel_rate_band_width", height=560)

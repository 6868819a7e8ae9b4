"""Design-study figures: scenario maps and differences, fuel per hectare, governor droop, duty cycles."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.errors import InputError
from collector_model.plots.figure_style import (
    FIELD_COLOURS,
    MAP_QUANTITIES,
    SCENARIO_COLOURS,
    STALL_COLOUR,
    _axes,
    _finish,
    add_level_lines,
    add_optimal_curve,
    coloraxis_name,
    padded,
    panel_colour_axes,
)
from collector_model.plots.map_figures import _add_map_panel, _add_stall_overlay
from collector_model.safe_text import plotly_text
from collector_model.studies.analysis import MAP_AXES
from collector_model.studies.comparison import saving_text


def scenario_pair_figure(maps, quantity="fuel_rate", style="heatmap", show_stall=True, shared_scale=False):
    """Scenarios A and B side by side, each on its own colour scale (or one shared), with fuel-optimal curves and stall risk.

    Parameters
    ----------
    maps : ScenarioMaps
        From :func:`collector_model.workbench.study_workbench.compute_scenario_maps`.
    quantity : str
        Key of :data:`MAP_QUANTITIES`.
    style : {"heatmap", "contour"}
    show_stall : bool
        Outline (red, dashed) and shade the feasible points where a relief event would demand more
        than full-load power.
    shared_scale : bool
        One colour scale for both panels (colours compare across them); else each panel's own.
    """
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    axis = maps.request.axis
    _attr, qlabel, unit, _scale, _fmt = MAP_QUANTITIES[quantity]
    (sa, sb), (ra, rb), (oa, ob) = maps.scenarios, maps.results, maps.optimal
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.1 if shared_scale else 0.16,
                        subplot_titles=(f"A: {plotly_text(sa.name)}", f"B: {plotly_text(sb.name)}"))
    shown = set()
    values = [_add_map_panel(fig, res, opt, quantity, axis, col, shown, style=style,
                             coloraxis=coloraxis_name(col, shared_scale))
              for col, res, opt in ((1, ra, oa), (2, rb, ob))]
    if show_stall:
        for col, res in ((1, ra), (2, rb)):
            _add_stall_overlay(fig, res, axis, col, shown)
    panel_colour_axes(fig, values, quantity, f"[{unit}]", shared=shared_scale)
    return _finish(fig, f"{qlabel} [{unit}]: scenario A beside scenario B", f"scenario_maps_{quantity}", height=620)


def scenario_difference_figure(maps, quantity="fuel_rate", show_stall=True):
    """B - A of a map quantity where both are feasible (diverging colours centred on 0), both optimal curves."""
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    attr, qlabel, unit, scale, fmt = MAP_QUANTITIES[quantity]
    axis = maps.request.axis
    (sa, sb), (ra, rb), (oa, ob) = maps.scenarios, maps.results, maps.optimal
    x, y = _axes(ra, axis)
    diff = maps.difference(attr, scale)
    finite = diff[np.isfinite(diff)]
    top = float(np.max(np.abs(finite))) if finite.size else 1.0
    top = top or 1.0
    ylabel = MAP_AXES[axis]
    fig = go.Figure()
    fig.add_trace(go.Heatmap(
        z=diff.T.astype(np.float32), x=x, y=y, zmin=-top, zmax=top, zmid=0, colorscale="RdBu_r", name="B - A",
        colorbar={"title": {"text": f"Δ {qlabel} (B - A) [{unit}]", "side": "right"}},
        hovertemplate=f"N = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>B - A = %{{z:+{fmt}}} {unit}"
                      "<extra></extra>"))
    for opt, sc, colour, dash in ((oa, sa, "#ffd400", "solid"), (ob, sb, "magenta", "dash")):
        ok = opt[opt["feasible"]]
        if ok.empty:
            continue
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        add_optimal_curve(fig, ok["engine_speed_rpm"], oy, ok["travel_speed_m_per_s"], ok["fuel_rate_kg_per_h"],
                          name=f"Fuel-optimal operation of {plotly_text(sc.name)}", colour=colour, dash=dash)
    if show_stall:
        for res, sc, dash in ((ra, sa, "dot"), (rb, sb, "dash")):
            risk = np.asarray(res.feasible) & np.asarray(res.stall_risk)
            if not risk.any():
                continue
            add_level_lines(fig, x, y, risk.T, [0.5], f"Stall risk at relief pressure: {plotly_text(sc.name)}",
                            STALL_COLOUR, width=2, dash=dash, showlegend=True)
    fig.update_xaxes(title_text="Engine speed [rpm]", range=padded(x))
    fig.update_yaxes(title_text=ylabel, range=padded(y))
    title = (f"Difference {qlabel} [{unit}]: B ({plotly_text(sb.name)}) - A ({plotly_text(sa.name)}); "
             "blank where either is infeasible")
    return _finish(fig, title, f"scenario_difference_{quantity}", height=600)



def scenario_comparison_figure(table):
    """Fuel per hectare at the fuel-optimal point against travel speed, per scenario, and the saving against the first.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`collector_model.workbench.study_workbench.comparison_table`.
    """
    names = list(dict.fromkeys(table["scenario"]))
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.62, 0.38])
    stall_shown = limit_shown = False
    for i, name in enumerate(names):
        sel = table[(table["scenario"] == name) & table["feasible"]]
        colour = SCENARIO_COLOURS[i % len(SCENARIO_COLOURS)]
        shown = plotly_text(name)
        cd = np.column_stack([sel["engine_speed_rpm"], sel["fuel_rate_kg_per_h"], sel["co2_kg_per_ha"]])
        fig.add_trace(go.Scatter(
            x=sel["travel_speed_m_per_s"], y=sel["fuel_l_per_ha"], mode="lines+markers", line={"color": colour},
            name=shown, legendgroup=name, customdata=cd,
            hovertemplate=f"{shown}<br>V = %{{x:.3f}} m/s<br>%{{y:.2f}} L/ha<br>optimum N = %{{customdata[0]:.0f}} rpm<br>"
                          "fuel = %{customdata[1]:.3f} kg/h<br>CO2 = %{customdata[2]:.1f} kg/ha<extra></extra>"),
            row=1, col=1)
        words = [saving_text(p) for p in sel["saving_pct"]]
        fig.add_trace(go.Scatter(x=sel["travel_speed_m_per_s"], y=-sel["saving_pct"], mode="lines+markers",
                                 line={"color": colour}, showlegend=False, legendgroup=name, customdata=words,
                                 hovertemplate=f"{shown}<br>V = %{{x:.3f}} m/s<br>%{{customdata}} fuel per hectare"
                                               "<extra></extra>"), row=2, col=1)
        risk = sel[sel["stall_risk"]] if "stall_risk" in sel else sel.iloc[:0]
        if len(risk):
            fig.add_trace(go.Scatter(
                x=risk["travel_speed_m_per_s"], y=risk["fuel_l_per_ha"], mode="markers",
                marker={"symbol": "x-open", "size": 13, "color": STALL_COLOUR, "line": {"width": 2}},
                name="Optimum where a relief event would stall the engine", legendgroup="stall",
                showlegend=not stall_shown, hovertemplate="stall risk at relief pressure<extra></extra>"), row=1, col=1)
            stall_shown = True
        edge = sel[sel["at_search_limit"]] if "at_search_limit" in sel else sel.iloc[:0]
        if len(edge):
            fig.add_trace(go.Scatter(
                x=edge["travel_speed_m_per_s"], y=edge["fuel_l_per_ha"], mode="markers",
                marker={"symbol": "square-open", "size": 12, "color": colour, "line": {"width": 2}},
                name="Optimum on a limit of the search", legendgroup="limit", showlegend=not limit_shown,
                hovertemplate="on a limit of the search (engine speed range or full displacement)<extra></extra>"),
                row=1, col=1)
            limit_shown = True
    fig.add_hline(y=0, line={"color": "black", "width": 1}, row=2, col=1)
    fig.update_yaxes(title_text="Fuel per hectare [L/ha]", row=1, col=1)
    first = plotly_text(names[0]) if names else "first"
    fig.update_yaxes(title_text=f"Fuel vs {first} [%]<br>(+ uses more, - uses less)", row=2, col=1)
    fig.update_xaxes(title_text="Travel speed [m/s]", row=2, col=1)
    return _finish(fig, "Fuel per hectare at the fuel-optimal operating point", "scenario_comparison_fuel_per_hectare",
                   height=620)



def droop_figure(hydraulic_tests, droop):
    """Actual engine speed against engine power of the hydraulic tests per lever setting, with the fitted droop lines."""
    from collector_model.model.governor import droop_slope

    h = hydraulic_tests
    power_col = "engine_power_used_kw" if "engine_power_used_kw" in h else "engine_power_kw"
    p = h[power_col].to_numpy(float)
    fig = go.Figure()
    top = float(np.nanmax(p)) * 1.1 if p.size else 1.0
    for i, setting in enumerate(sorted(h["set_engine_speed_rpm"].unique())):
        sel = h[h["set_engine_speed_rpm"] == setting]
        colour = FIELD_COLOURS[i % len(FIELD_COLOURS)]
        k = float(droop_slope(setting, droop))
        grid = np.linspace(0.0, top, 20)
        fig.add_trace(go.Scatter(x=grid, y=setting - k * grid, mode="lines", line={"color": colour},
                                 name=f"fit at {setting:.0f} rpm setting: {k:.1f} rpm/kW", legendgroup=str(setting),
                                 hovertemplate=f"N_set = {setting:.0f} rpm<br>P_e = %{{x:.2f}} kW<br>N = %{{y:.0f}} rpm"
                                               "<extra>fit</extra>"))
        fig.add_trace(go.Scatter(x=sel[power_col], y=sel["engine_speed_rpm"], mode="markers",
                                 marker={"color": colour, "size": 10}, showlegend=False, legendgroup=str(setting),
                                 hovertemplate=f"test at N_set = {setting:.0f} rpm<br>P_e = %{{x:.2f}} kW<br>"
                                               "N = %{y:.0f} rpm<extra></extra>"))
    fig.update_xaxes(title_text="Engine power [kW]", rangemode="tozero")
    fig.update_yaxes(title_text="Actual engine speed [rpm]")
    return _finish(fig, f"Governor droop N = N_set - P_e (k0 + k1 N_set/1000), rms {droop.rmse:.0f} rpm "
                        f"({droop.n} hydraulic tests)", "governor_droop", height=480)


def duty_cycle_figure(result):
    """Engine power against full-load power (top) and fuel rate with cumulative fuel (bottom) along a duty cycle.

    Parameters
    ----------
    result : DutyCycleResult
        From :func:`collector_model.workbench.duty_workbench.evaluate_segment_table` (segments with ``start_s``).
    """
    s = result.samples
    start = s["start_s"].to_numpy(float)
    dur = s["duration_s"].to_numpy(float)
    t = np.r_[start, start[-1] + dur[-1]]
    step = lambda col: np.r_[s[col].to_numpy(float), s[col].to_numpy(float)[-1]]  # noqa: E731
    cumulative = np.r_[0.0, np.cumsum(s["fuel_kg"].to_numpy(float))]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, specs=[[{}], [{"secondary_y": True}]])
    fig.add_trace(go.Scatter(x=t, y=step("engine_power_kw"), mode="lines", line={"shape": "hv", "color": FIELD_COLOURS[0]},
                             name="Engine power [kW]", hovertemplate="t = %{x:.0f} s<br>P_e = %{y:.2f} kW<extra></extra>"),
                  row=1, col=1)
    fig.add_trace(go.Scatter(x=t, y=step("full_load_power_kw"), mode="lines",
                             line={"shape": "hv", "color": "black", "dash": "dash"}, name="Full-load power [kW]",
                             hovertemplate="t = %{x:.0f} s<br>P_full = %{y:.2f} kW<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=t, y=step("relief_engine_power_kw"), mode="lines",
                             line={"shape": "hv", "color": STALL_COLOUR, "dash": "dot"},
                             name="Engine power during a relief event [kW]",
                             hovertemplate="t = %{x:.0f} s<br>at relief = %{y:.2f} kW<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=t, y=step("fuel_rate_kg_per_h"), mode="lines",
                             line={"shape": "hv", "color": FIELD_COLOURS[1]}, name="Fuel rate [kg/h]",
                             hovertemplate="t = %{x:.0f} s<br>fuel = %{y:.3f} kg/h<extra></extra>"), row=2, col=1)
    fig.add_trace(go.Scatter(x=t, y=cumulative, mode="lines", line={"color": FIELD_COLOURS[2]}, name="Cumulative fuel [kg]",
                             hovertemplate="t = %{x:.0f} s<br>fuel used = %{y:.4f} kg<extra></extra>"),
                  row=2, col=1, secondary_y=True)
    for t0, d, ok in zip(start, dur, s["feasible"].to_numpy(bool), strict=True):
        if not ok:
            fig.add_vrect(x0=t0, x1=t0 + d, fillcolor="grey", opacity=0.25, line_width=0, row="all", col=1)
    fig.update_yaxes(title_text="Power [kW]", rangemode="tozero", row=1, col=1)
    fig.update_yaxes(title_text="Fuel rate [kg/h]", rangemode="tozero", row=2, col=1, secondary_y=False)
    fig.update_yaxes(title_text="Cumulative fuel [kg]", rangemode="tozero", row=2, col=1, secondary_y=True, showgrid=False)
    fig.update_xaxes(title_text="Time [s]", row=2, col=1)
    title = (f"Duty cycle: {result.simulated_fuel_kg:.3f} kg of fuel over {result.duration_s:.0f} s"
             + (f" (grey: {result.infeasible_time_s:.0f} s infeasible)" if result.infeasible_time_s else ""))
    return _finish(fig, title, "duty_cycle", height=600)

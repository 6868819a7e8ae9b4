"""Transient figures: engine speed, rack, torques and fuel in time; the stall map; the engine-sizing ranking."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.plots.figure_style import _finish, add_optimal_curve
from collector_model.safe_text import plotly_text


def _assumed(assumptions):
    return "" if not assumptions else "<br><sup>assumed: " + plotly_text("; ".join(assumptions), 300) + "</sup>"


def transient_figure(result, index=(), title="Transient response"):
    """Engine speed, fuel rack, torques at the crankshaft and fuel rate of one run against time.

    Parameters
    ----------
    result : TransientResult
    index : tuple of int
        The run within the result's runs.
    title : str
    """
    run = result.run(index)
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.04,
                        subplot_titles=("Engine speed [rpm]", "Fuel rack [-]", "Torque at the crankshaft [N m]",
                                        "Fuel rate [kg/h]"))
    t = run["time_s"]
    fig.add_trace(go.Scatter(x=t, y=run["engine_speed_rpm"], name="engine speed", line={"color": "#1f77b4"}), 1, 1)
    fig.add_trace(go.Scatter(x=t, y=run["rack"], name="rack", line={"color": "#ff7f0e"}), 2, 1)
    for q, label, colour in (("engine_torque_nm", "engine", "#2ca02c"), ("load_torque_nm", "load (pump + HST)", "#d62728"),
                             ("pump_torque_nm", "pump", "#9467bd"), ("hst_input_torque_nm", "HST input", "#8c564b")):
        fig.add_trace(go.Scatter(x=t, y=run[q], name=label, line={"color": colour}), 3, 1)
    fig.add_trace(go.Scatter(x=t, y=run["fuel_rate_kg_per_h"], name="fuel rate", line={"color": "#17becf"}), 4, 1)
    stall = np.ravel(result.stall_time_s[index] if np.ndim(result.stall_time_s) else result.stall_time_s)
    if stall.size and np.isfinite(stall[0]):
        fig.add_vline(x=float(stall[0]), line={"color": "black", "dash": "dot"}, annotation_text="stall")
    fig.update_xaxes(title_text="time [s]", row=4, col=1)
    return _finish(fig, plotly_text(title) + _assumed(result.assumptions), "transient_response", height=820)


def stall_map_figure(stall_map):
    """Longest stone jam survived over travel speed x lever setting, with the fuel-optimal lever at each speed."""
    m = stall_map
    z = np.where(np.isinf(m.longest_jam_s), m.max_jam_s, m.longest_jam_s)
    text = np.where(np.isnan(m.longest_jam_s), "out of reach",
                    np.where(np.isinf(m.longest_jam_s), f"no stall within {m.max_jam_s:g} s", ""))
    fig = go.Figure(go.Heatmap(
        x=m.travel_speed_m_per_s, y=m.set_engine_speed_rpm, z=z, zmin=0, zmax=m.max_jam_s, colorscale="RdYlGn",
        colorbar={"title": {"text": "longest jam<br>survived [s]"}}, text=text,
        hovertemplate="travel %{x:.3f} m/s<br>lever %{y:.0f} rpm<br>longest jam %{z:.2f} s %{text}<extra></extra>"))
    opt = m.optimal
    ok = opt["feasible"].to_numpy(dtype=bool)
    if ok.any():
        add_optimal_curve(fig, opt["travel_speed_m_per_s"][ok], opt["set_engine_speed_rpm"][ok],
                          opt["travel_speed_m_per_s"][ok], opt["fuel_rate_kg_per_h"][ok], name="Fuel-optimal lever")
    fig.update_xaxes(title_text="travel speed [m/s]")
    fig.update_yaxes(title_text="lever setting [rpm]")
    return _finish(fig, "Stall map: longest stone jam survived" + _assumed(m.assumptions), "stall_map", height=560)


def sizing_figure(sizing):
    """Fuel per hectare of each engine (smallest first), coloured by whether it meets the limits."""
    t = sizing.table
    colours = np.where(t["meets_limits"], "#2ca02c", "#d62728")
    names = [plotly_text(n) for n in t["engine"]]
    hover = [f"{plotly_text(n)}<br>{p:.1f} kW<br>reserve {r:.0%}<br>stall margin {s:.2f} s<br>sag {g:.0f} rpm"
             f"{'<br>fails: ' + plotly_text(f) if f else ''}"
             for n, p, r, s, g, f in zip(t["engine"], t["rated_power_kw"], t["torque_reserve"], t["stall_margin_s"],
                                         t["max_sag_rpm"], t["failing"], strict=True)]
    fig = go.Figure(go.Bar(x=names, y=t["fuel_l_per_ha"], marker_color=colours, hovertext=hover,
                           hoverinfo="text", name="fuel per hectare"))
    fig.update_yaxes(title_text="fuel [L/ha]")
    best = f"smallest meeting the limits: {plotly_text(sizing.smallest)}" if sizing.smallest else "no engine meets the limits"
    return _finish(fig, f"Engine sizing ({best})" + _assumed(sizing.assumptions), "engine_sizing", height=480)

"""Figures of the design optimiser: the schedule per travel speed, sensitivity lines, a two-variable map."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.plots.figure_style import SCENARIO_COLOURS, _finish

BEST_MARKER = {"symbol": "star", "size": 16, "color": "#d62728", "line": {"color": "black", "width": 1}}
BASELINE_COLOUR, BEST_COLOUR, INFEASIBLE_COLOUR = SCENARIO_COLOURS[0], SCENARIO_COLOURS[1], "#8c8c8c"


def design_schedule_figure(result):
    """Operating point per profile speed, baseline against best design: engine speed, displacement, fuel rate.

    Parameters
    ----------
    result : DesignResult
        From :func:`collector_model.studies.design.optimise_design`.
    """
    fig = make_subplots(rows=3, cols=1, shared_xaxes=True, vertical_spacing=0.06)
    panels = (("engine_speed_rpm", "Engine speed [rpm]", ".0f"), ("displacement_pct", "HST displacement [%]", ".1f"),
              ("fuel_rate_kg_per_h", "Fuel rate [kg/h]", ".3f"))
    for label, evaluation, colour in (("baseline", result.baseline, BASELINE_COLOUR), ("best design", result.best,
                                                                                         BEST_COLOUR)):
        s = evaluation.schedule
        share = 100 * s["time_share"].to_numpy(float)
        for row, (column, title, fmt) in enumerate(panels, start=1):
            fig.add_trace(go.Scatter(
                x=s["travel_speed_m_per_s"], y=s[column], mode="lines+markers", name=label, legendgroup=label,
                showlegend=row == 1, line={"color": colour}, marker={"size": 6 + share / 4}, customdata=share,
                hovertemplate=f"{label}<br>V = %{{x:.3f}} m/s (%{{customdata:.0f}} % of time)<br>"
                              f"{title} = %{{y:{fmt}}}<extra></extra>"), row=row, col=1)
            fig.update_yaxes(title_text=title, row=row, col=1)
    fig.update_xaxes(title_text="Travel speed [m/s] (marker size: share of working time)", row=3, col=1)
    title = (f"Schedule over the work profile: {result.best.fuel_l_per_ha:.2f} L/ha against "
             + (f"{result.baseline.fuel_l_per_ha:.2f} L/ha ({result.saving_pct:+.1f} % saved)" if result.baseline.feasible
                else "a baseline that breaks the limits"))
    return _finish(fig, title, "design_schedule", height=700)


def design_sensitivity_figure(lines, result):
    """Fuel per hectare against each decision variable (the others at the best design), the optimum marked.

    Parameters
    ----------
    lines : pandas.DataFrame
        From :func:`collector_model.studies.design_sensitivity.sensitivity_lines`.
    result : DesignResult
    """
    keys = list(result.values)
    fig = make_subplots(rows=1, cols=len(keys), shared_yaxes=True, horizontal_spacing=0.06)
    base = dict(zip(keys, result.problem.base_values(), strict=True))
    feasible = lines.loc[lines["feasible"], "fuel_l_per_ha"]
    floor = float(feasible.min()) if len(feasible) else result.best.fuel_l_per_ha
    bad_shown = False
    for col, key in enumerate(keys, start=1):
        line = lines[lines["variable"] == key]
        ok = line["feasible"].to_numpy(bool)
        fig.add_trace(go.Scatter(x=line["value"], y=np.where(ok, line["fuel_l_per_ha"], np.nan), mode="lines+markers",
                                 line={"color": BEST_COLOUR}, name="fuel per hectare", legendgroup="line",
                                 showlegend=col == 1, hovertemplate=f"{key} = %{{x:.4g}}<br>%{{y:.3f}} L/ha<extra></extra>"),
                      row=1, col=col)
        bad = line[~ok]
        if len(bad):
            fig.add_trace(go.Scatter(x=bad["value"], y=np.full(len(bad), floor), mode="markers",
                                     marker={"symbol": "x", "size": 8, "color": INFEASIBLE_COLOUR},
                                     name="infeasible (limit that fails in the hover)", legendgroup="bad",
                                     showlegend=not bad_shown, customdata=bad["failing_constraint"],
                                     hovertemplate=f"{key} = %{{x:.4g}}<br>infeasible: %{{customdata}}<extra></extra>"),
                          row=1, col=col)
            bad_shown = True
        fig.add_trace(go.Scatter(x=[result.values[key]], y=[result.best.fuel_l_per_ha], mode="markers", marker=BEST_MARKER,
                                 name="optimum", legendgroup="best", showlegend=col == 1,
                                 hovertemplate=f"optimum {key} = %{{x:.4g}}<br>%{{y:.3f}} L/ha<extra></extra>"),
                      row=1, col=col)
        var = result.problem.variables[col - 1]
        if var.low <= base[key] <= var.high:
            fig.add_vline(x=base[key], line={"color": BASELINE_COLOUR, "dash": "dot"}, row=1, col=col)
        fig.update_xaxes(title_text=key, row=1, col=col)
    fig.update_yaxes(title_text="Fuel per hectare over the profile [L/ha]", row=1, col=1)
    return _finish(fig, "Sensitivity: fuel per hectare against each variable (dotted: baseline value)",
                   "design_sensitivity", height=460)


def design_map_figure(sensitivity_map, result):
    """Fuel per hectare over two decision variables, infeasible designs blank, the optimum and baseline marked.

    Parameters
    ----------
    sensitivity_map : tuple
        From :func:`collector_model.studies.design_sensitivity.sensitivity_map`.
    result : DesignResult
    """
    key_a, key_b, va, vb, z = sensitivity_map
    fig = go.Figure(go.Contour(x=va, y=vb, z=z, colorscale="Viridis", contours={"showlabels": True},
                               colorbar={"title": {"text": "L/ha"}}, connectgaps=False,
                               hovertemplate=f"{key_a} = %{{x:.4g}}<br>{key_b} = %{{y:.4g}}<br>%{{z:.3f}} L/ha<extra></extra>"))
    fig.add_trace(go.Scatter(x=[result.values[key_a]], y=[result.values[key_b]], mode="markers", marker=BEST_MARKER,
                             name=f"optimum: {result.best.fuel_l_per_ha:.3f} L/ha"))
    base = dict(zip(result.values, result.problem.base_values(), strict=True))
    fig.add_trace(go.Scatter(x=[base[key_a]], y=[base[key_b]], mode="markers", name="baseline values",
                             marker={"symbol": "circle-open", "size": 13, "color": "white", "line": {"width": 2}}))
    fig.update_xaxes(title_text=key_a, range=[va[0], va[-1]])
    fig.update_yaxes(title_text=key_b, range=[vb[0], vb[-1]])
    blank = " (blank: no feasible schedule)" if np.isnan(z).any() else ""
    return _finish(fig, f"Fuel per hectare over {key_a} x {key_b}{blank}", "design_map", height=560)

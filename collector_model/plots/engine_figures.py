"""Engine and efficiency figures: no-load line, full-load curve, Willans slope and family, hydraulic and HST."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.colors import qualitative
from plotly.subplots import make_subplots

from collector_model.errors import InputError
from collector_model.model import engine
from collector_model.plots.figure_style import (
    FIELD_COLOURS,
    _field_colours,
    _finish,
    _num,
    _reconstructed,
    _speed_grid,
    _tag,
    nice_ticks,
)
from collector_model.safe_text import plotly_text


def no_load_figure(no_load, cal, source=""):
    """No-load fuel samples, the line fitted to them with its R2, and the Q_a(N) the model uses.

    Parameters
    ----------
    no_load : pandas.DataFrame
        ``engine_speed_rpm``, ``fuel_rate_kg_per_h``.
    cal : Calibration
    source : str
        Where the samples come from (reconstructed data is labelled so).
    """
    n = no_load["engine_speed_rpm"].to_numpy(float)
    q = no_load["fuel_rate_kg_per_h"].to_numpy(float)
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=n, y=q, mode="markers", name=_tag("No-load samples", source),
                             marker={"size": 9, "color": FIELD_COLOURS[0]},
                             hovertemplate="N = %{x:.0f} rpm<br>fuel = %{y:.4f} kg/h<extra></extra>"))
    grid = np.linspace(min(n.min(), cal.full_load.engine_speed_rpm[0]), max(n.max(), cal.full_load.engine_speed_rpm[-1]), 100)
    try:
        line = engine.fit_no_load_fuel_line(n, q)
    except InputError as exc:
        line = None
        fig.add_annotation(text=f"no line fitted: {exc.message}", xref="paper", yref="paper", x=0.02, y=0.98,
                           showarrow=False, align="left")
    if line is not None:
        fig.add_trace(go.Scatter(
            x=grid, y=engine.no_load_fuel_rate(grid, line), mode="lines", line={"color": FIELD_COLOURS[0]},
            name=(f"Fit to samples: {line.intercept_kg_per_h:.3f} + {line.slope_kg_per_h_per_krpm:.3f} N/1000 "
                  f"(R² = {line.r2:.3f})"),
            hovertemplate="N = %{x:.0f} rpm<br>fit = %{y:.4f} kg/h<extra></extra>"))
        fig.add_annotation(text=f"R² = {line.r2:.3f} (n = {line.n})", xref="paper", yref="paper", x=0.02, y=0.98,
                           showarrow=False, align="left", bgcolor="rgba(255,255,255,0.8)")
    model = cal.willans.no_load
    fig.add_trace(go.Scatter(
        x=grid, y=engine.no_load_fuel_rate(grid, model), mode="lines", line={"color": "black", "dash": "dash"},
        name=f"Q_a(N) used by the model (Willans source: {cal.willans.source or 'n/a'})",
        hovertemplate="N = %{x:.0f} rpm<br>Q_a = %{y:.4f} kg/h<extra></extra>"))
    fig.update_xaxes(title_text="Engine speed [rpm]")
    fig.update_yaxes(title_text="No-load fuel rate [kg/h]")
    return _finish(fig, "Installed no-load fuel rate", "no_load_fuel_line")


def full_load_figure(cal, table=None, source=""):
    """Full-load torque and power (top) and full-load BSFC (bottom) against engine speed."""
    fl = cal.full_load
    grid = _speed_grid(cal)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.6, 0.4],
                        specs=[[{"secondary_y": True}], [{}]])
    torque, power = fl.torque(grid), engine.full_load_power(grid, fl)
    bsfc = fl.bsfc(grid)
    fig.add_trace(go.Scatter(x=grid, y=torque, mode="lines", name="Full-load torque [N m]",
                             line={"color": FIELD_COLOURS[0]},
                             hovertemplate="N = %{x:.0f} rpm<br>T = %{y:.1f} N m<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=grid, y=power, mode="lines", name="Full-load power [kW]",
                             line={"color": FIELD_COLOURS[1]},
                             hovertemplate="N = %{x:.0f} rpm<br>P = %{y:.2f} kW<extra></extra>"),
                  row=1, col=1, secondary_y=True)
    fig.add_trace(go.Scatter(x=grid, y=bsfc, mode="lines", name="Full-load BSFC [g/kWh]",
                             line={"color": FIELD_COLOURS[2]},
                             hovertemplate="N = %{x:.0f} rpm<br>BSFC = %{y:.1f} g/kWh<extra></extra>"), row=2, col=1)
    pts = np.asarray(fl.engine_speed_rpm)
    fig.add_trace(go.Scatter(x=pts, y=fl.torque_nm, mode="markers", marker={"color": FIELD_COLOURS[0], "size": 7},
                             name=_tag("Table points", source), legendgroup="table",
                             hovertemplate="N = %{x:.0f} rpm<br>T = %{y:.1f} N m<extra>table</extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=pts, y=engine.full_load_power(pts, fl), mode="markers", showlegend=False,
                             marker={"color": FIELD_COLOURS[1], "size": 7}, legendgroup="table",
                             hovertemplate="N = %{x:.0f} rpm<br>P = %{y:.2f} kW<extra>table</extra>"),
                  row=1, col=1, secondary_y=True)
    fig.add_trace(go.Scatter(x=pts, y=fl.bsfc_g_per_kwh, mode="markers", showlegend=False,
                             marker={"color": FIELD_COLOURS[2], "size": 7}, legendgroup="table",
                             hovertemplate="N = %{x:.0f} rpm<br>BSFC = %{y:.1f} g/kWh<extra>table</extra>"), row=2, col=1)
    fig.update_yaxes(title_text="Torque [N m]", row=1, col=1, secondary_y=False)
    fig.update_yaxes(title_text="Power [kW]", row=1, col=1, secondary_y=True, showgrid=False)
    nice_ticks(fig, np.r_[power, engine.full_load_power(pts, fl)], row=1, col=1, secondary_y=True)
    fig.update_yaxes(title_text="BSFC [g/kWh]", row=2, col=1)
    fig.update_xaxes(title_text="Engine speed [rpm]", row=2, col=1)
    title = "Engine full-load curve" + (" (reconstructed)" if _reconstructed(source) else "")
    return _finish(fig, title, "engine_full_load_curve", height=620)


def willans_slope_figure(cal):
    """Willans slope B(N) with the plausible band and implied efficiency (top), intercept Q_a(N) (bottom)."""
    w, fl = cal.willans, cal.full_load
    grid = _speed_grid(cal)
    b = engine.willans_slope(grid, w)
    eff = engine.indicated_efficiency(b, cal.lower_heating_value_mj_per_kg)
    b_curve = engine.willans_slope_from_full_load(np.asarray(fl.engine_speed_rpm), fl, w.no_load)
    lo, hi = engine.PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.6, 0.4],
                        specs=[[{"secondary_y": True}], [{}]])
    fig.add_hrect(y0=lo, y1=hi, fillcolor="green", opacity=0.08, line_width=0, row=1, col=1,
                  annotation_text=f"plausible {lo}-{hi} kg/kWh", annotation_position="top left")
    fig.add_trace(go.Scatter(x=grid, y=b, mode="lines", name=f"Willans slope B(N) (source: {w.source or 'n/a'})",
                             line={"color": FIELD_COLOURS[0], "width": 3},
                             hovertemplate="N = %{x:.0f} rpm<br>B = %{y:.4f} kg/kWh<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=np.asarray(fl.engine_speed_rpm), y=b_curve, mode="markers",
                             marker={"color": FIELD_COLOURS[3], "size": 7, "symbol": "diamond"},
                             name="(Q_full - Q_a) / P_full from the full-load curve",
                             hovertemplate="N = %{x:.0f} rpm<br>B = %{y:.4f} kg/kWh<extra>full-load curve</extra>"),
                  row=1, col=1)
    fig.add_trace(go.Scatter(x=grid, y=eff, mode="lines", name="Implied marginal efficiency 3.6 / (B LHV) [-]",
                             line={"color": FIELD_COLOURS[1], "dash": "dot"},
                             hovertemplate="N = %{x:.0f} rpm<br>efficiency = %{y:.3f}<extra></extra>"),
                  row=1, col=1, secondary_y=True)
    fig.add_trace(go.Scatter(x=grid, y=engine.no_load_fuel_rate(grid, w.no_load), mode="lines",
                             name="Willans intercept Q_a(N) [kg/h]", line={"color": FIELD_COLOURS[2], "width": 3},
                             hovertemplate="N = %{x:.0f} rpm<br>Q_a = %{y:.4f} kg/h<extra></extra>"), row=2, col=1)
    fig.update_yaxes(title_text="Willans slope B [kg/kWh]", row=1, col=1, secondary_y=False)
    fig.update_yaxes(title_text="Implied efficiency [-]", row=1, col=1, secondary_y=True, showgrid=False, tickformat=".3f")
    fig.update_yaxes(title_text="Intercept Q_a [kg/h]", row=2, col=1)
    fig.update_xaxes(title_text="Engine speed [rpm]", row=2, col=1)
    return _finish(fig, "Willans slope and intercept against engine speed", "willans_slope_intercept", height=620)


def willans_family_figure(cal, speeds_rpm=None, field=None):
    """Willans lines fuel = Q_a(N) + B(N) P_e at several engine speeds, up to full load, with field samples."""
    w, fl = cal.willans, cal.full_load
    if speeds_rpm is None:
        speeds_rpm = np.linspace(fl.engine_speed_rpm[0], fl.engine_speed_rpm[-1], 7)
    fig = go.Figure()
    for i, n in enumerate(np.atleast_1d(np.asarray(speeds_rpm, dtype=float))):
        p_full = float(engine.full_load_power(n, fl))
        if not np.isfinite(p_full):
            continue
        p = np.linspace(0.0, p_full, 50)
        colour = qualitative.Dark24[i % len(qualitative.Dark24)]
        fig.add_trace(go.Scatter(x=p, y=engine.fuel_rate(n, p, w), mode="lines", line={"color": colour},
                                 name=f"{n:.0f} rpm", legendgroup=f"n{i}",
                                 hovertemplate=f"N = {n:.0f} rpm<br>P_e = %{{x:.2f}} kW<br>fuel = %{{y:.3f}} kg/h"
                                               "<extra></extra>"))
        fig.add_trace(go.Scatter(x=[p_full], y=[float(engine.fuel_rate(n, p_full, w))], mode="markers",
                                 marker={"color": colour, "size": 9, "symbol": "square"}, showlegend=False,
                                 legendgroup=f"n{i}",
                                 hovertemplate=f"full load at {n:.0f} rpm<br>P = %{{x:.2f}} kW<br>fuel = %{{y:.3f}} kg/h"
                                               "<extra></extra>"))
    if field is not None and "engine_power_kw" in field:
        fig.add_trace(go.Scatter(
            x=field["engine_power_kw"], y=field["fuel_rate_kg_per_h"], mode="markers", name="Field conditions",
            marker={"color": "black", "size": 6, "symbol": "circle-open"}, customdata=field["engine_speed_rpm"],
            hovertemplate="N = %{customdata:.0f} rpm<br>P_e = %{x:.2f} kW<br>fuel = %{y:.3f} kg/h<extra>field</extra>"))
    fig.update_xaxes(title_text="Net engine power P_e [kW]", rangemode="tozero")
    fig.update_yaxes(title_text="Fuel rate [kg/h]", rangemode="tozero")
    return _finish(fig, "Family of Willans lines (squares: full load)", "willans_line_family")



def hydraulic_tests_figure(tests, mean, std):
    """Net hydraulic efficiency of each hydraulic-only test with its mean and +-1 standard deviation."""
    labels = [f"{i + 1}: {plotly_text(mode or 'test')} @ {n:.0f} rpm" for i, (mode, n) in enumerate(zip(
        tests["operating_mode"] if "operating_mode" in tests else [""] * len(tests), tests["engine_speed_rpm"],
        strict=True))]
    eta = tests["hydraulic_efficiency"].to_numpy(float)
    fig = go.Figure()
    fig.add_hrect(y0=mean - std, y1=mean + std, fillcolor=FIELD_COLOURS[0], opacity=0.12, line_width=0)
    fig.add_hline(y=mean, line={"color": FIELD_COLOURS[0], "dash": "dash"},
                  annotation_text=f"mean η_h = {mean:.3f} ± {std:.3f} (1 std)", annotation_position="bottom right")
    fig.add_trace(go.Scatter(
        x=labels, y=eta, mode="markers", marker={"size": 11, "color": FIELD_COLOURS[0]}, name="η_h = P_h / P_e per test",
        customdata=np.column_stack([tests["hydraulic_power_kw"], tests["engine_power_used_kw"]]),
        hovertemplate="%{x}<br>η_h = %{y:.3f}<br>P_h = %{customdata[0]:.2f} kW<br>P_e = %{customdata[1]:.2f} kW"
                      "<extra></extra>"))
    top = max(1.02, float(np.nanmax(eta)) + 0.02) if eta.size else 1.02
    fig.add_hline(y=1.0, line={"color": "firebrick", "dash": "dot"}, annotation_text="physical limit η_h = 1")
    fig.update_yaxes(title_text="Net hydraulic efficiency η_h [-]", range=[max(0.0, float(np.nanmin(eta)) - 0.1), top])
    fig.update_xaxes(title_text="Hydraulic-only test [mode @ engine speed, rpm]")
    return _finish(fig, "Hydraulic efficiency of the stationary tests", "hydraulic_efficiency_tests")


def hst_figure(points, cal, source=""):
    """HST field efficiencies, reference curve and scaled curve (top) and residuals (bottom)."""
    hst = cal.hst
    x = np.linspace(hst.displacement_ratio[0], hst.displacement_ratio[-1], 200)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.68, 0.32])
    fig.add_trace(go.Scatter(x=100 * x, y=hst.reference(x), mode="lines", line={"color": "grey", "dash": "dash"},
                             name=_tag("Reference curve", source),
                             hovertemplate="x = %{x:.1f} %<br>η_ref = %{y:.3f}<extra></extra>"), row=1, col=1)
    fig.add_trace(go.Scatter(x=100 * x, y=hst(x), mode="lines", line={"color": "black", "width": 3},
                             name=f"Scaled curve (factor {hst.correction_factor:.3f})",
                             hovertemplate="x = %{x:.1f} %<br>η_d = %{y:.3f}<extra></extra>"), row=1, col=1)
    colours = _field_colours(points["field"])
    for f, colour in colours.items():
        sel = points[points["field"].astype(str) == f]
        cd = np.column_stack([sel["engine_speed_rpm"], sel["scaled_curve_efficiency"]])
        fig.add_trace(go.Scatter(
            x=100 * sel["displacement_ratio"], y=sel["field_efficiency"], mode="markers", name=f"Field {plotly_text(f)}",
            legendgroup=f, marker={"color": colour, "size": 8}, customdata=cd,
            hovertemplate=f"field {plotly_text(f)}<br>x = %{{x:.1f}} %<br>η_field = %{{y:.3f}}<br>N = %{{customdata[0]:.0f}} rpm"
                          "<br>scaled curve = %{customdata[1]:.3f}<extra></extra>"), row=1, col=1)
        fig.add_trace(go.Scatter(x=100 * sel["displacement_ratio"], y=sel["residual"], mode="markers", showlegend=False,
                                 legendgroup=f, marker={"color": colour, "size": 7},
                                 hovertemplate=f"field {plotly_text(f)}<br>x = %{{x:.1f}} %<br>residual = %{{y:.3f}}"
                                               "<extra></extra>"),
                      row=2, col=1)
    fig.add_hline(y=0, line={"color": "black", "width": 1}, row=2, col=1)
    fig.add_annotation(text=f"correction factor = {hst.correction_factor:.3f}<br>R² = {_num(cal.hst_fit_r2, '.3f')}, "
                            f"RMSE = {_num(cal.hst_fit_rmse, '.3f')}",
                       xref="x domain", yref="y domain", x=0.98, y=0.04, showarrow=False, align="right",
                       bgcolor="rgba(255,255,255,0.85)", row=1, col=1)
    fig.update_yaxes(title_text="HST efficiency η_d [-]", row=1, col=1)
    fig.update_yaxes(title_text="Residual [-]", row=2, col=1)
    fig.update_xaxes(title_text="HST displacement [%]", row=2, col=1)
    return _finish(fig, "HST efficiency: field points, reference and scaled curve", "hst_efficiency", height=640)

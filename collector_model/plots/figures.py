"""Every plotly figure of the workbench, built from core results (no user-interface library here).

Each function returns a ``plotly.graph_objects.Figure`` with units on every axis. The figure's
``layout.meta["export_name"]`` holds a file name stem for image export; :func:`plotly_config`
turns it into the modebar's high-resolution PNG options.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.colors import qualitative
from plotly.subplots import make_subplots

from collector_model.dashboard.workbench import MAP_AXES
from collector_model.errors import InputError
from collector_model.fieldlogs import decimation_indices
from collector_model.identify.validation import QUANTITIES
from collector_model.model import engine
from collector_model.model.simulation import REASON_LABELS

#: Resolution multiplier of exported PNGs (modebar and server side).
EXPORT_SCALE = 3
TEMPLATE = "plotly_white"
FIELD_COLOURS = qualitative.Plotly
#: Percentile of the feasible SFC values where the map colour scale stops.
SFC_COLOUR_PERCENTILE = 95.0
#: Horizontal legend at the bottom of the figure; plotly widens the bottom margin to fit it.
LEGEND_BELOW = {"orientation": "h", "yref": "container", "y": 0.0, "yanchor": "bottom", "x": 0.0, "xanchor": "left"}
INFEASIBLE_COLOURS = {1: "#6b6b6b", 2: "#a0a0a0", 3: "#c8c8c8", 4: "#8c8c8c"}

#: Map quantities: key -> (SimulationResult attribute, label, unit, display scale, hover format).
MAP_QUANTITIES = {
    "fuel_rate": ("fuel_rate_kg_per_h", "Fuel rate", "kg/h", 1.0, ".3f"),
    "engine_power": ("engine_power_kw", "Engine power", "kW", 1.0, ".2f"),
    "sfc": ("sfc_g_per_kwh", "Specific fuel consumption", "g/kWh", 1.0, ".0f"),
    "load_factor": ("load_factor", "Load factor", "%", 100.0, ".1f"),
    "travel_speed": ("travel_speed_m_per_s", "Travel speed", "m/s", 1.0, ".3f"),
    "hydraulic_share": ("hydraulic_share", "Hydraulic share of engine power", "%", 100.0, ".1f"),
    "load_reserve": ("load_reserve_kw", "Engine load reserve (full load - engine power)", "kW", 1.0, ".2f"),
    "relief_engine_power": ("relief_engine_power_kw", "Engine power during a relief event", "kW", 1.0, ".2f"),
}


def export_name(fig, default="figure"):
    """File name stem stored in a figure (``layout.meta["export_name"]``)."""
    meta = fig.layout.meta
    if isinstance(meta, dict) and meta.get("export_name"):
        return str(meta["export_name"])
    return default


def plotly_config(fig, scale=EXPORT_SCALE):
    """Plotly config whose modebar camera button saves a ``scale``-times PNG named after the figure."""
    return {
        "displaylogo": False,
        "toImageButtonOptions": {"format": "png", "filename": export_name(fig), "scale": scale},
    }


def _finish(fig, title, name, height=520, legend=None, **layout):
    fig.update_layout(title={"text": title, "x": 0.01, "xanchor": "left"}, template=TEMPLATE, height=height,
                      margin={"l": 70, "r": 30, "t": 70, "b": 20}, meta={"export_name": name},
                      legend=legend or LEGEND_BELOW,
                      **layout)
    return fig


def _reconstructed(source):
    return "reconstructed" in str(source or "").lower()


def _tag(name, source):
    return f"{name} (reconstructed, not measured)" if _reconstructed(source) else name


def _field_colours(fields):
    labels = list(dict.fromkeys(str(f) for f in fields))
    return {f: FIELD_COLOURS[i % len(FIELD_COLOURS)] for i, f in enumerate(labels)}


def _speed_grid(cal, n=200):
    lo, hi = cal.full_load.engine_speed_rpm[0], cal.full_load.engine_speed_rpm[-1]
    return np.linspace(lo, hi, n)


# ---------------------------------------------------------------------------------------------
# Engine
# ---------------------------------------------------------------------------------------------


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
    fig.update_yaxes(title_text="Power [kW]", row=1, col=1, secondary_y=True, showgrid=False, tickformat=".1f")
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


# ---------------------------------------------------------------------------------------------
# Efficiencies
# ---------------------------------------------------------------------------------------------


def hydraulic_tests_figure(tests, mean, std):
    """Net hydraulic efficiency of each hydraulic-only test with its mean and +-1 standard deviation."""
    labels = [f"{i + 1}: {mode or 'test'} @ {n:.0f} rpm" for i, (mode, n) in enumerate(zip(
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
            x=100 * sel["displacement_ratio"], y=sel["field_efficiency"], mode="markers", name=f"Field {f}",
            legendgroup=f, marker={"color": colour, "size": 8}, customdata=cd,
            hovertemplate=f"field {f}<br>x = %{{x:.1f}} %<br>η_field = %{{y:.3f}}<br>N = %{{customdata[0]:.0f}} rpm"
                          "<br>scaled curve = %{customdata[1]:.3f}<extra></extra>"), row=1, col=1)
        fig.add_trace(go.Scatter(x=100 * sel["displacement_ratio"], y=sel["residual"], mode="markers", showlegend=False,
                                 legendgroup=f, marker={"color": colour, "size": 7},
                                 hovertemplate=f"field {f}<br>x = %{{x:.1f}} %<br>residual = %{{y:.3f}}<extra></extra>"),
                      row=2, col=1)
    fig.add_hline(y=0, line={"color": "black", "width": 1}, row=2, col=1)
    r2 = f"{cal.hst_fit_r2:.3f}" if cal.hst_fit_r2 is not None else "n/a"
    rmse = f"{cal.hst_fit_rmse:.3f}" if cal.hst_fit_rmse is not None else "n/a"
    fig.add_annotation(text=f"correction factor = {hst.correction_factor:.3f}<br>R² = {r2}, RMSE = {rmse}",
                       xref="x domain", yref="y domain", x=0.98, y=0.04, showarrow=False, align="right",
                       bgcolor="rgba(255,255,255,0.85)", row=1, col=1)
    fig.update_yaxes(title_text="HST efficiency η_d [-]", row=1, col=1)
    fig.update_yaxes(title_text="Residual [-]", row=2, col=1)
    fig.update_xaxes(title_text="HST displacement [%]", row=2, col=1)
    return _finish(fig, "HST efficiency: field points, reference and scaled curve", "hst_efficiency", height=640)


# ---------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------

def _num(value, fmt):
    return "n/a" if value is None or not np.isfinite(value) else format(value, fmt)


_UNITS = {"hydraulic_power": "kW", "driving_power": "kW", "engine_power": "kW", "fuel_rate": "kg/h"}


def _measured_vs_simulated_grid():
    return make_subplots(rows=2, cols=2, subplot_titles=[label for _col, label in QUANTITIES.values()],
                         horizontal_spacing=0.1, vertical_spacing=0.14)


def _measured_vs_simulated_panels(fig, pairs, x_word, x_suffix=""):
    """For each validated quantity: draw its panel's 1:1 line and axes on ``fig`` and yield what the
    caller adds to it: ``(index, key, unit, measured, simulated, (low, high), row, col)``."""
    for i, (key, (column, label)) in enumerate(QUANTITIES.items()):
        row, col = i // 2 + 1, i % 2 + 1
        unit = _UNITS.get(key, "")
        meas, sim = pairs[f"measured_{column}"].to_numpy(float), pairs[f"simulated_{column}"].to_numpy(float)
        both = np.concatenate([meas, sim])
        lo, hi = float(np.nanmin(both)), float(np.nanmax(both))
        pad = 0.06 * (hi - lo or 1.0)
        lo, hi = lo - pad, hi + pad
        fig.add_trace(go.Scatter(x=[lo, hi], y=[lo, hi], mode="lines", line={"color": "black", "dash": "dot"},
                                 name="1:1 line", legendgroup="one", showlegend=i == 0, hoverinfo="skip"), row=row, col=col)
        name = label.split(" [")[0].lower()
        fig.update_xaxes(title_text=f"{x_word} {name}{x_suffix} [{unit}]", range=[lo, hi], row=row, col=col)
        fig.update_yaxes(title_text=f"Measured {name} [{unit}]", range=[lo, hi], row=row, col=col)
        yield i, key, unit, meas, sim, (lo, hi), row, col


def validation_figure(result, level=0.95):
    """2 x 2 measured against simulated: 1:1 line, regression line, confidence band, R2/MAPE/RMSE.

    Parameters
    ----------
    result : ValidationResult
    level : float, default 0.95
        Confidence level of the band for the mean.
    """
    fig = _measured_vs_simulated_grid()
    pairs = result.pairs
    colours = _field_colours(pairs["field"])
    shown = set()
    for i, key, unit, meas, sim, (lo, hi), row, col in _measured_vs_simulated_panels(fig, pairs, "Simulated"):
        xs = np.linspace(lo, hi, 60)
        m = result.metrics[key]
        line = result.lines.get(key)
        if line is not None:
            bands = line.bands(xs, level)
            fig.add_trace(go.Scatter(x=np.r_[xs, xs[::-1]], y=np.r_[bands["mean_upper"], bands["mean_lower"][::-1]],
                                     fill="toself", fillcolor="rgba(31,119,180,0.18)", line={"width": 0},
                                     name=f"{level:.0%} confidence band (mean)", legendgroup="band",
                                     showlegend="band" not in shown, hoverinfo="skip"), row=row, col=col)
            fig.add_trace(go.Scatter(x=xs, y=bands["fit"], mode="lines", line={"color": "rgb(31,119,180)"},
                                     name="Regression line", legendgroup="reg", showlegend="band" not in shown,
                                     hovertemplate=f"measured = {m['intercept']:.3f} + {m['slope']:.3f} × simulated"
                                                   "<extra></extra>"), row=row, col=col)
            shown.add("band")
        for f, colour in colours.items():
            sel = (pairs["field"].astype(str) == f).to_numpy()
            with np.errstate(divide="ignore", invalid="ignore"):
                err = 100 * (sim[sel] - meas[sel]) / meas[sel]
            cd = np.column_stack([pairs["engine_speed_rpm"].to_numpy(float)[sel],
                                  pairs["travel_speed_m_per_s"].to_numpy(float)[sel], err])
            fig.add_trace(go.Scatter(
                x=sim[sel], y=meas[sel], mode="markers", marker={"color": colour, "size": 8}, name=f"Field {f}",
                legendgroup=f"field-{f}", showlegend=i == 0, customdata=cd,
                hovertemplate=(f"field {f}<br>N = %{{customdata[0]:.0f}} rpm, V = %{{customdata[1]:.3f}} m/s<br>"
                               f"simulated = %{{x:.3f}} {unit}<br>measured = %{{y:.3f}} {unit}<br>"
                               "error = %{customdata[2]:+.1f} %<extra></extra>")), row=row, col=col)
        note = "" if line is not None else "<br>constant: no regression line"
        fig.add_annotation(text=f"R² = {_num(m['r2'], '.3f')}<br>MAPE = {_num(m['mape_pct'], '.2f')} %<br>"
                                f"RMSE = {_num(m['rmse'], '.3f')} {unit}{note}",
                           xref="x domain", yref="y domain", x=0.03, y=0.97, showarrow=False, align="left",
                           bgcolor="rgba(255,255,255,0.85)", row=row, col=col)
    return _finish(fig, f"Validation on {len(pairs)} field conditions", "validation_measured_vs_simulated", height=860)


# ---------------------------------------------------------------------------------------------
# Maps
# ---------------------------------------------------------------------------------------------


def _nice_step(span, count=8):
    raw = span / max(count, 1)
    if not np.isfinite(raw) or raw <= 0:
        return 1.0
    mag = 10 ** np.floor(np.log10(raw))
    return float(min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=mag * 10))


def _axes(result, axis):
    n = np.asarray(result.engine_speed_rpm)[:, 0]
    if axis == "displacement":
        return n, 100.0 * np.asarray(result.displacement_ratio)[0, :]
    return n, np.asarray(result.travel_speed_m_per_s)[0, :]


def _add_map_panel(fig, result, optimal, quantity, axis, col, shown, style="heatmap", min_label_share=0.02,
                   set_speed=None):
    """Add one map panel; ``shown`` collects legend groups already in the legend (each appears once).

    ``set_speed``: the lever settings [rpm] of the rows of a map simulated at set speeds (x axis).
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
        fig.add_trace(go.Contour(z=z, x=x, y=y, coloraxis="coloraxis", connectgaps=False, hovertemplate=hover,
                                 contours={"showlabels": True}, name=qlabel, showlegend=False), row=1, col=col)
    else:
        fig.add_trace(go.Heatmap(z=z, x=x, y=y, coloraxis="coloraxis", hovertemplate=hover, name=qlabel,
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
        iso_name, iso_hover = "Iso travel speed [m/s]", "V = %{z:.2f} m/s"
    else:
        iso = 100.0 * np.asarray(result.displacement_ratio, dtype=float).T
        iso = np.where(iso <= 100.0, iso, np.nan)
        iso_name, iso_hover = "Iso HST displacement [%]", "x = %{z:.0f} %"
    finite = iso[np.isfinite(iso)]
    if finite.size:
        step = _nice_step(float(finite.max() - finite.min()))
        fig.add_trace(go.Contour(
            z=iso.astype(np.float32), x=x, y=y, showscale=False, contours_coloring="lines",
            contours={"showlabels": True, "start": step, "end": float(finite.max()), "size": step,
                      "labelfont": {"color": "white", "size": 10}},
            line={"color": "white", "width": 1}, colorscale=[[0, "white"], [1, "white"]], name=iso_name,
            legendgroup="iso", showlegend=first("iso"), hovertemplate=iso_hover + "<extra></extra>"), row=1, col=col)
    if optimal is not None and bool(optimal["feasible"].any()):
        ok = optimal[optimal["feasible"]]
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        fig.add_trace(go.Scatter(
            x=ok["engine_speed_rpm" if set_speed is None else "set_engine_speed_rpm"], y=oy, mode="lines",
            line={"color": "magenta", "width": 3},
            name="Fuel-optimal operation", legendgroup="opt", showlegend=first("opt"),
            customdata=np.column_stack([ok["travel_speed_m_per_s"], ok["fuel_rate_kg_per_h"]]),
            hovertemplate="optimal at V = %{customdata[0]:.3f} m/s<br>" + speed + " = %{x:.0f} rpm<br>"
                          "fuel = %{customdata[1]:.3f} kg/h<extra></extra>"), row=1, col=col)
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    fig.update_xaxes(title_text=xtitle, range=[float(x[0]), float(x[-1])], row=1, col=col)
    fig.update_yaxes(title_text=ylabel, range=[float(y[0]), float(y[-1])], row=1, col=col)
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
    cmin, cmax, suffix = _colour_range([values], quantity)
    fig.update_layout(coloraxis={"colorscale": "Viridis", "cmin": cmin, "cmax": cmax,
                                 "colorbar": {"title": {"text": f"{qlabel} [{unit}]{suffix}", "side": "right"}}})
    return _finish(fig, title or f"{qlabel} [{unit}]", f"map_{quantity}", height=620)


def map_figure(bundle, quantity="fuel_rate", style="heatmap"):
    """Full system beside driving-only for a map quantity, sharing one colour scale.

    Infeasible points are masked in grey and labelled with their reason; white lines are iso
    travel speeds (displacement axis) or iso displacements (travel-speed axis); the magenta line
    is the fuel-optimal engine speed at each travel speed.

    Parameters
    ----------
    bundle : MapBundle
        From :func:`collector_model.dashboard.workbench.compute_maps`.
    quantity : str
        Key of :data:`MAP_QUANTITIES`.
    style : {"heatmap", "contour"}
    """
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    axis = bundle.request.axis
    _attr, qlabel, unit, _scale, _fmt = MAP_QUANTITIES[quantity]
    fig = make_subplots(rows=1, cols=2, shared_yaxes=False, horizontal_spacing=0.1,
                        subplot_titles=("Full system (hydraulics + driving)", "Driving unit only (hydraulics off)"))
    shown = set()
    set_speed = getattr(bundle, "set_engine_speed_rpm", None)  # a map over governor lever settings
    v1 = _add_map_panel(fig, bundle.full, bundle.optimal_full, quantity, axis, 1, shown, style=style, set_speed=set_speed)
    v2 = _add_map_panel(fig, bundle.driving_only, bundle.optimal_driving, quantity, axis, 2, shown, style=style,
                        set_speed=set_speed)
    both = np.concatenate([v1, v2])
    both = both[np.isfinite(both)]
    cmin, cmax = (float(both.min()), float(both.max())) if both.size else (0.0, 1.0)
    colour_title = f"{qlabel} [{unit}]"
    if quantity == "sfc" and both.size:
        # SFC grows without bound as engine power goes to zero: clip the colours, keep true values in the hover.
        top = float(np.percentile(both, SFC_COLOUR_PERCENTILE))
        if top < cmax:
            cmax, colour_title = top, f"{colour_title}<br>(colours clipped at {top:.0f})"
    if cmax <= cmin:
        cmax = cmin + 1.0
    fig.update_layout(coloraxis={"colorscale": "Viridis", "cmin": cmin, "cmax": cmax,
                                 "colorbar": {"title": {"text": colour_title, "side": "right"}}})
    axis_name = "displacement" if axis == "displacement" else "travel_speed"
    speed_name = "engine speed" if set_speed is None else "lever setting"
    return _finish(fig, f"{qlabel} [{unit}] over {speed_name} × {MAP_AXES[axis].split(' [')[0]}",
                   f"map_{quantity}_vs_{speed_name.replace(' ', '_')}_and_{axis_name}", height=620)


def optimal_operation_figure(bundle):
    """Fuel-optimal engine speed and fuel rate against travel speed, full system and driving only."""
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    for name, df, colour in (("Full system", bundle.optimal_full, FIELD_COLOURS[0]),
                             ("Driving unit only", bundle.optimal_driving, FIELD_COLOURS[1])):
        fig.add_trace(go.Scatter(x=df["travel_speed_m_per_s"], y=df["engine_speed_rpm"], mode="lines",
                                 line={"color": colour}, name=name, legendgroup=name,
                                 hovertemplate="V = %{x:.3f} m/s<br>N = %{y:.0f} rpm<extra>" + name + "</extra>"),
                      row=1, col=1)
        fig.add_trace(go.Scatter(x=df["travel_speed_m_per_s"], y=df["fuel_rate_kg_per_h"], mode="lines",
                                 line={"color": colour}, showlegend=False, legendgroup=name,
                                 hovertemplate="V = %{x:.3f} m/s<br>fuel = %{y:.3f} kg/h<extra>" + name + "</extra>"),
                      row=2, col=1)
    lo, hi = bundle.request.optimal_speed_range_rpm
    fig.update_yaxes(title_text="Optimal engine speed [rpm]", row=1, col=1)
    fig.update_yaxes(title_text="Minimum fuel rate [kg/h]", row=2, col=1)
    fig.update_xaxes(title_text="Travel speed [m/s]", row=2, col=1)
    return _finish(fig, f"Fuel-optimal operation (engine speed searched {lo:.0f}-{hi:.0f} rpm)",
                   "fuel_optimal_operation", height=560)


# ---------------------------------------------------------------------------------------------
# Raw field logs
# ---------------------------------------------------------------------------------------------

#: Panels of the log figure: (filtered column, raw columns, axis title, hover symbol, format).
LOG_PANELS = (
    ("engine_speed_rpm", ("engine_speed_rpm",), "Engine speed [rpm]", "N", ".0f"),
    ("travel_speed_m_per_s", ("travel_speed_m_per_s",), "Travel speed [m/s]", "V", ".3f"),
    ("fuel_supply_l_per_min", ("fuel_supply_l_per_min",), "Fuel supply [L/min]", "fuel", ".3f"),
    (None, ("pump_pressure_bar",), "Pump pressure [bar]", "p", ".1f"),
    (None, ("sprocket_torque_left_nm", "sprocket_torque_right_nm"), "Sprocket torque [N m]", "T", ".0f"),
)
WINDOW_COLOUR = "rgba(44,160,44,0.14)"
REMOVED_WINDOW_COLOUR = "rgba(120,120,120,0.16)"
SPIKE_COLOUR = "firebrick"
#: With more steady windows than this, only the windows left out are labelled above the plot.
MAX_WINDOW_LABELS = 30


def decimated(time_s, values, max_points):
    """``(time, values)`` min/max-decimated for display (see :func:`collector_model.fieldlogs.logs.decimation_indices`)."""
    y = np.asarray(values, dtype=float)
    idx = decimation_indices(y, max_points)
    return np.asarray(time_s, dtype=float)[idx], y[idx]


def _raw_name(column):
    side = "left" if "_left_" in column else "right" if "_right_" in column else ""
    return f"raw {side}".strip()


def log_channels_figure(filtered, windows, removed=(), max_points=4000, synthetic=False):
    """Raw and filtered channels of a log against time, decimated for display, steady windows shaded.

    One panel per channel the log has: engine speed and travel speed raw and smoothed, fuel supply
    raw and Hampel-filtered with the replaced samples marked, pump pressure and the two sprocket
    torques raw. Every trace is min/max-decimated to at most ``max_points`` points, so a log of
    millions of samples stays light in the browser while spikes and envelopes stay visible.

    Parameters
    ----------
    filtered : FilteredLog
        From :func:`collector_model.fieldlogs.logs.filter_log`.
    windows : pandas.DataFrame
        Steady windows (:func:`collector_model.fieldlogs.logs.find_steady_windows`).
    removed : collection of int
        Window numbers left out by the user (shaded grey, labelled).
    max_points : int, default 4000
        Points per trace at most.
    synthetic : bool
        Mark the figure as built on a SYNTHETIC log.
    """
    raw, d, log = filtered.log.data, filtered.data, filtered.log
    t = d["time_s"].to_numpy(float)
    panels = [p for p in LOG_PANELS if (p[0] in d) or any(c in raw for c in p[1])]
    fig = make_subplots(rows=len(panels), cols=1, shared_xaxes=True, vertical_spacing=0.035)
    s = filtered.settings
    filtered_name = {
        "engine_speed_rpm": f"moving average {s.speed_smoothing_s:g} s",
        "travel_speed_m_per_s": (f"moving average {s.travel_smoothing_s:g} s" if "travel_speed_m_per_s" in raw
                                 else "from sprocket speed"),
        "fuel_supply_l_per_min": f"Hampel {s.hampel_window_s:g} s, {s.hampel_n_sigmas:g} MADs",
    }
    for row, (fcol, rcols, title, sym, fmt) in enumerate(panels, start=1):
        for k, rc in enumerate(c for c in rcols if c in raw):
            x, y = decimated(t, raw[rc].to_numpy(float), max_points)
            colour = FIELD_COLOURS[(row + k) % len(FIELD_COLOURS)] if fcol is None else "rgba(110,110,110,0.55)"
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", line={"color": colour, "width": 1},
                                     name=f"{title.split(' [')[0]}: {_raw_name(rc)}",
                                     hovertemplate=f"t = %{{x:.2f}} s<br>{sym} = %{{y:{fmt}}}<extra>raw</extra>"),
                          row=row, col=1)
        if fcol is not None and fcol in d:
            x, y = decimated(t, d[fcol].to_numpy(float), max_points)
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", line={"color": FIELD_COLOURS[row % len(FIELD_COLOURS)],
                                                                     "width": 2},
                                     name=f"{title.split(' [')[0]}: {filtered_name[fcol]}",
                                     hovertemplate=f"t = %{{x:.2f}} s<br>{sym} = %{{y:{fmt}}}<extra>filtered</extra>"),
                          row=row, col=1)
        if fcol == "fuel_supply_l_per_min" and filtered.spikes.any() and fcol in raw:
            idx = np.flatnonzero(filtered.spikes)
            stride = -(-idx.size // max_points)
            shown = idx[::stride]
            fig.add_trace(go.Scatter(
                x=t[shown], y=raw[fcol].to_numpy(float)[shown], mode="markers",
                marker={"color": SPIKE_COLOUR, "size": 6, "symbol": "x"},
                name=f"Spikes removed ({idx.size}{f', every {stride}th shown' if stride > 1 else ''})",
                hovertemplate="t = %{x:.3f} s<br>raw fuel = %{y:.3f} L/min<extra>removed by Hampel</extra>"),
                row=row, col=1)
        fig.update_yaxes(title_text=title, row=row, col=1)
    removed = {int(w) for w in removed}
    label_all = len(windows) <= MAX_WINDOW_LABELS
    for w, a, b in zip(windows["window"], windows["start_s"], windows["end_s"], strict=True):
        gone = int(w) in removed
        fig.add_shape(type="rect", xref="x", yref="paper", x0=float(a), x1=float(b), y0=0, y1=1, layer="below",
                      fillcolor=REMOVED_WINDOW_COLOUR if gone else WINDOW_COLOUR, line_width=0)
        if label_all or gone:
            fig.add_annotation(x=(float(a) + float(b)) / 2, y=1.0, xref="x", yref="paper", yanchor="bottom",
                               text=f"W{int(w)}" + (" (left out)" if gone else ""), showarrow=False,
                               font={"size": 11, "color": "grey" if gone else "darkgreen"})
    for colour, label in ((WINDOW_COLOUR, "Steady window used"), (REMOVED_WINDOW_COLOUR, "Steady window left out")):
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="markers", name=label, hoverinfo="skip",
                                 marker={"symbol": "square", "size": 14, "color": colour}))
    fig.update_xaxes(title_text="Time [s]", row=len(panels), col=1)
    tag = " (SYNTHETIC log)" if synthetic else ""
    title = (f"{log.name}{tag}: {len(t)} samples at {log.sampling_rate_hz:.4g} Hz, {len(windows)} steady window(s)"
             f"<br><sup>each trace min/max-decimated to at most {int(max_points)} points for display</sup>")
    stem = log.name.rsplit(".", 1)[0]
    return _finish(fig, title, f"log_{stem}_channels", height=170 * len(panels) + 190)


def log_duty_cycle_figure(result, name="", synthetic=False):
    """Simulated and logged fuel rate along a log (top) and the fuel integrated over it (bottom).

    Parameters
    ----------
    result : DutyCycleResult
        From :func:`collector_model.studies.duty_cycle.evaluate_log_duty_cycle` (block means of the log).
    name : str
        Log file name for the title.
    synthetic : bool
        Mark the figure as built on a SYNTHETIC log.
    """
    s = result.samples
    t = s["time_s"].to_numpy(float)
    sim = s["fuel_rate_kg_per_h"].to_numpy(float)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.6, 0.4])

    def cumulative(rate):
        return np.r_[0.0, np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))] / 3600.0

    series = [("Simulated", sim, FIELD_COLOURS[0], "solid")]
    if "measured_fuel_rate_kg_per_h" in s:
        series.append(("Logged", s["measured_fuel_rate_kg_per_h"].to_numpy(float), "black", "dot"))
    for label, rate, colour, dash in series:
        fig.add_trace(go.Scatter(x=t, y=rate, mode="lines", line={"color": colour, "dash": dash},
                                 name=f"{label} fuel rate [kg/h]", legendgroup=label,
                                 hovertemplate=f"t = %{{x:.1f}} s<br>{label.lower()} = %{{y:.3f}} kg/h<extra></extra>"),
                      row=1, col=1)
        fig.add_trace(go.Scatter(x=t, y=cumulative(rate), mode="lines", line={"color": colour, "dash": dash},
                                 name=f"{label} fuel used [kg]", legendgroup=label,
                                 hovertemplate=f"t = %{{x:.1f}} s<br>{label.lower()} = %{{y:.4f}} kg<extra></extra>"),
                      row=2, col=1)
    bad = ~s["feasible"].to_numpy(bool)
    if bad.any():
        fig.add_trace(go.Scatter(x=t[bad], y=sim[bad], mode="markers", marker={"color": "grey", "size": 6},
                                 name="Infeasible for the model (fuel at the model's value)",
                                 hovertemplate="t = %{x:.1f} s<br>infeasible<extra></extra>"), row=1, col=1)
    fig.update_yaxes(title_text="Fuel rate [kg/h]", rangemode="tozero", row=1, col=1)
    fig.update_yaxes(title_text="Fuel used [kg]", rangemode="tozero", row=2, col=1)
    fig.update_xaxes(title_text="Time [s]", row=2, col=1)
    totals = f"simulated {result.simulated_fuel_kg:.3f} kg"
    if result.measured_fuel_kg is not None:
        err = result.fuel_error_pct
        totals += f", logged {result.measured_fuel_kg:.3f} kg" + (f" ({err:+.1f} %)" if err is not None else "")
    tag = " (SYNTHETIC log)" if synthetic else ""
    stem = name.rsplit(".", 1)[0] if name else "log"
    return _finish(fig, f"Duty cycle along {name or 'the log'}{tag}: {totals} over {result.duration_s:.0f} s",
                   f"log_duty_cycle_{stem}", height=600)



# ---------------------------------------------------------------------------------------------
# Design studies: scenarios, relief events, ASABE baseline, cross-validation, Monte Carlo, governor, duty cycles
# ---------------------------------------------------------------------------------------------

STALL_COLOUR = "#d62728"
SCENARIO_COLOURS = qualitative.D3


def _colour_range(values, quantity):
    """(cmin, cmax, title suffix) of feasible values; SFC colours clipped at a percentile (see :func:`map_figure`)."""
    both = np.concatenate([np.ravel(v) for v in values]) if values else np.array([])
    both = both[np.isfinite(both)]
    cmin, cmax = (float(both.min()), float(both.max())) if both.size else (0.0, 1.0)
    suffix = ""
    if quantity == "sfc" and both.size:
        top = float(np.percentile(both, SFC_COLOUR_PERCENTILE))
        if top < cmax:
            cmax, suffix = top, f"<br>(colours clipped at {top:.0f})"
    if cmax <= cmin:
        cmax = cmin + 1.0
    return cmin, cmax, suffix


def _add_stall_overlay(fig, result, axis, col, shown, set_speed=None):
    """Red hatch-like overlay and dashed outline where a relief event would overload the engine (feasible points)."""
    risk = np.asarray(result.feasible) & np.asarray(result.stall_risk)
    if not risk.any():
        return False
    x, y = _axes(result, axis)
    if set_speed is not None:
        x = np.asarray(set_speed, dtype=float)
    cd = np.dstack([np.asarray(result.relief_engine_power_kw, dtype=float).T,
                    np.asarray(result.full_load_power_kw * np.ones_like(result.engine_power_kw), dtype=float).T])
    first = "stall" not in shown
    shown.add("stall")
    fig.add_trace(go.Heatmap(
        z=np.where(risk, 1.0, np.nan).T.astype(np.float32), x=x, y=y, showscale=False, zmin=0, zmax=1,
        colorscale=[[0, "rgba(214,39,40,0.38)"], [1, "rgba(214,39,40,0.38)"]], customdata=cd,
        name="Relief event would overload the engine (stall risk)", legendgroup="stall", showlegend=first,
        hovertemplate="stall risk: at relief pressure the engine needs %{customdata[0]:.2f} kW<br>"
                      "of %{customdata[1]:.2f} kW full load<extra></extra>"), row=1, col=col)
    fig.add_trace(go.Contour(
        z=risk.T.astype(np.float32), x=x, y=y, showscale=False, contours={"start": 0.5, "end": 0.5, "size": 1,
                                                                            "coloring": "lines"},
        line={"color": STALL_COLOUR, "width": 2, "dash": "dash"}, colorscale=[[0, STALL_COLOUR], [1, STALL_COLOUR]],
        hoverinfo="skip", legendgroup="stall", showlegend=False), row=1, col=col)
    return True


def scenario_pair_figure(maps, quantity="fuel_rate", style="heatmap", show_stall=True):
    """Scenarios A and B side by side on one colour scale, with their fuel-optimal curves and stall-risk regions.

    Parameters
    ----------
    maps : ScenarioMaps
        From :func:`collector_model.dashboard.study_workbench.compute_scenario_maps`.
    quantity : str
        Key of :data:`MAP_QUANTITIES`.
    style : {"heatmap", "contour"}
    show_stall : bool
        Outline (red, dashed) and shade the feasible points where a relief event would demand more
        than full-load power.
    """
    if quantity not in MAP_QUANTITIES:
        raise InputError(f"unknown map quantity '{quantity}'", expected=f"one of {', '.join(MAP_QUANTITIES)}")
    axis = maps.request.axis
    _attr, qlabel, unit, _scale, _fmt = MAP_QUANTITIES[quantity]
    (sa, sb), (ra, rb), (oa, ob) = maps.scenarios, maps.results, maps.optimal
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.1, subplot_titles=(f"A: {sa.name}", f"B: {sb.name}"))
    shown = set()
    values = [_add_map_panel(fig, ra, oa, quantity, axis, 1, shown, style=style),
              _add_map_panel(fig, rb, ob, quantity, axis, 2, shown, style=style)]
    if show_stall:
        for col, res in ((1, ra), (2, rb)):
            _add_stall_overlay(fig, res, axis, col, shown)
    cmin, cmax, suffix = _colour_range(values, quantity)
    fig.update_layout(coloraxis={"colorscale": "Viridis", "cmin": cmin, "cmax": cmax,
                                 "colorbar": {"title": {"text": f"{qlabel} [{unit}]{suffix}", "side": "right"}}})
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
    for opt, sc, colour, dash in ((oa, sa, "black", "solid"), (ob, sb, "magenta", "dash")):
        ok = opt[opt["feasible"]]
        if ok.empty:
            continue
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        fig.add_trace(go.Scatter(x=ok["engine_speed_rpm"], y=oy, mode="lines", line={"color": colour, "width": 3, "dash": dash},
                                 name=f"Fuel-optimal operation of {sc.name}",
                                 customdata=np.column_stack([ok["travel_speed_m_per_s"], ok["fuel_rate_kg_per_h"]]),
                                 hovertemplate=f"{sc.name}<br>V = %{{customdata[0]:.3f}} m/s<br>N = %{{x:.0f}} rpm<br>"
                                               "fuel = %{customdata[1]:.3f} kg/h<extra></extra>"))
    if show_stall:
        for res, sc, dash in ((ra, sa, "dot"), (rb, sb, "dash")):
            risk = np.asarray(res.feasible) & np.asarray(res.stall_risk)
            if not risk.any():
                continue
            fig.add_trace(go.Contour(
                z=risk.T.astype(np.float32), x=x, y=y, showscale=False, hoverinfo="skip",
                contours={"start": 0.5, "end": 0.5, "size": 1, "coloring": "lines"},
                line={"color": STALL_COLOUR, "width": 2, "dash": dash}, colorscale=[[0, STALL_COLOUR], [1, STALL_COLOUR]],
                name=f"Stall risk at relief pressure: {sc.name}", showlegend=True))
    fig.update_xaxes(title_text="Engine speed [rpm]", range=[float(x[0]), float(x[-1])])
    fig.update_yaxes(title_text=ylabel, range=[float(y[0]), float(y[-1])])
    title = f"Difference {qlabel} [{unit}]: B ({sb.name}) - A ({sa.name}); blank where either is infeasible"
    return _finish(fig, title, f"scenario_difference_{quantity}", height=600)


def asabe_map_figure(bundle, asabe_fuel_kg_per_h):
    """The full-system map's fuel rate by ASABE D497.7 beside calibrated minus ASABE.

    Parameters
    ----------
    bundle : MapBundle
        From :func:`collector_model.dashboard.workbench.compute_maps`.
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
    finite = diff[np.isfinite(diff)]
    top = float(np.max(np.abs(finite))) if finite.size else 1.0
    ylabel = MAP_AXES[axis]
    hover = f"N = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>"
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.16,
                        subplot_titles=("ASABE D497.7 fuel rate [kg/h]", "Calibrated minus ASABE [kg/h]"))
    fig.add_trace(go.Heatmap(z=asabe_fuel_kg_per_h.T.astype(np.float32), x=x, y=y, colorscale="Viridis",
                             colorbar={"title": {"text": "ASABE [kg/h]", "side": "right"}, "x": 0.42},
                             hovertemplate=hover + "ASABE fuel = %{z:.3f} kg/h<extra></extra>", name="ASABE"),
                  row=1, col=1)
    fig.add_trace(go.Heatmap(z=diff.T.astype(np.float32), x=x, y=y, zmin=-(top or 1.0), zmax=top or 1.0, zmid=0,
                             colorscale="RdBu_r", colorbar={"title": {"text": "Δ fuel [kg/h]", "side": "right"}},
                             hovertemplate=hover + "calibrated - ASABE = %{z:+.3f} kg/h<extra></extra>",
                             name="calibrated - ASABE"), row=1, col=2)
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    for col in (1, 2):
        fig.update_xaxes(title_text=xtitle, range=[float(x[0]), float(x[-1])], row=1, col=col)
        fig.update_yaxes(title_text=ylabel, range=[float(y[0]), float(y[-1])], row=1, col=col)
    return _finish(fig, "ASABE D497.7 general fuel model on the full-system map (same engine power); blank where "
                        "infeasible", "asabe_fuel_map", height=560)


def scenario_comparison_figure(table):
    """Fuel per hectare at the fuel-optimal point against travel speed, per scenario, and the saving against the first.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`collector_model.dashboard.study_workbench.comparison_table`.
    """
    names = list(dict.fromkeys(table["scenario"]))
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.62, 0.38])
    stall_shown = False
    for i, name in enumerate(names):
        sel = table[(table["scenario"] == name) & table["feasible"]]
        colour = SCENARIO_COLOURS[i % len(SCENARIO_COLOURS)]
        cd = np.column_stack([sel["engine_speed_rpm"], sel["fuel_rate_kg_per_h"], sel["co2_kg_per_ha"]])
        fig.add_trace(go.Scatter(
            x=sel["travel_speed_m_per_s"], y=sel["fuel_l_per_ha"], mode="lines+markers", line={"color": colour},
            name=name, legendgroup=name, customdata=cd,
            hovertemplate=f"{name}<br>V = %{{x:.3f}} m/s<br>%{{y:.2f}} L/ha<br>optimum N = %{{customdata[0]:.0f}} rpm<br>"
                          "fuel = %{customdata[1]:.3f} kg/h<br>CO2 = %{customdata[2]:.1f} kg/ha<extra></extra>"),
            row=1, col=1)
        fig.add_trace(go.Scatter(x=sel["travel_speed_m_per_s"], y=sel["saving_pct"], mode="lines+markers",
                                 line={"color": colour}, showlegend=False, legendgroup=name,
                                 hovertemplate=f"{name}<br>V = %{{x:.3f}} m/s<br>saving = %{{y:+.2f}} %<extra></extra>"),
                      row=2, col=1)
        risk = sel[sel["stall_risk"]] if "stall_risk" in sel else sel.iloc[:0]
        if len(risk):
            fig.add_trace(go.Scatter(
                x=risk["travel_speed_m_per_s"], y=risk["fuel_l_per_ha"], mode="markers",
                marker={"symbol": "x-open", "size": 13, "color": STALL_COLOUR, "line": {"width": 2}},
                name="Optimum where a relief event would stall the engine", legendgroup="stall",
                showlegend=not stall_shown, hovertemplate="stall risk at relief pressure<extra></extra>"), row=1, col=1)
            stall_shown = True
    fig.add_hline(y=0, line={"color": "black", "width": 1}, row=2, col=1)
    fig.update_yaxes(title_text="Fuel per hectare [L/ha]", row=1, col=1)
    fig.update_yaxes(title_text=f"Saving vs {names[0] if names else 'first'} [%]", row=2, col=1)
    fig.update_xaxes(title_text="Travel speed [m/s]", row=2, col=1)
    return _finish(fig, "Fuel per hectare at the fuel-optimal operating point", "scenario_comparison_fuel_per_hectare",
                   height=620)


def asabe_figure(table, metrics):
    """Measured fuel against the fuel predicted by the calibrated Willans line and by ASABE D497.7 (same engine power).

    Parameters
    ----------
    table, metrics : pandas.DataFrame
        From :func:`collector_model.dashboard.study_workbench.asabe_study`.
    """
    meas = table["measured_fuel_rate_kg_per_h"].to_numpy(float)
    series = (("calibrated Willans line", "calibrated_fuel_rate_kg_per_h", FIELD_COLOURS[0], "circle"),
              ("ASABE D497.7 general model", "asabe_fuel_rate_kg_per_h", FIELD_COLOURS[1], "diamond"))
    allv = np.concatenate([meas, *(table[c].to_numpy(float) for _n, c, _k, _s in series)])
    lo, hi = float(np.nanmin(allv)), float(np.nanmax(allv))
    pad = 0.06 * (hi - lo or 1.0)
    lo, hi = lo - pad, hi + pad
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=[lo, hi], y=[lo, hi], mode="lines", line={"color": "black", "dash": "dot"}, name="1:1 line",
                             hoverinfo="skip"))
    by_model = {row.fuel_model: row for row in metrics.itertuples()}
    for name, column, colour, symbol in series:
        m = by_model.get(name)
        label = name if m is None else f"{name}: R² = {_num(m.r2, '.3f')}, MAPE = {_num(m.mape_pct, '.1f')} %"
        cd = np.column_stack([table["field"].astype(str), table["engine_speed_rpm"], table["engine_power_kw"]])
        fig.add_trace(go.Scatter(
            x=table[column], y=meas, mode="markers", marker={"color": colour, "size": 9, "symbol": symbol}, name=label,
            customdata=cd, hovertemplate=(f"{name}<br>field %{{customdata[0]}}, N = %{{customdata[1]:.0f}} rpm, "
                                          "P_e = %{customdata[2]:.2f} kW<br>predicted = %{x:.3f} kg/h<br>"
                                          "measured = %{y:.3f} kg/h<extra></extra>")))
    fig.update_xaxes(title_text="Predicted fuel rate [kg/h]", range=[lo, hi])
    fig.update_yaxes(title_text="Measured fuel rate [kg/h]", range=[lo, hi])
    return _finish(fig, f"Fuel rate on {len(table)} field conditions: calibrated Willans line and ASABE D497.7",
                   "asabe_baseline_fuel_measured_vs_predicted", height=560)


def crossval_figure(pairs, pooled):
    """Held-out predictions of leave-one-field-out cross-validation: measured against predicted, per quantity.

    Parameters
    ----------
    pairs : pandas.DataFrame
        Held-out pairs (``held_out_field``, ``measured_<col>``, ``simulated_<col>``).
    pooled : pandas.DataFrame
        Pooled metrics per quantity (``quantity`` label, ``r2``, ``mape_pct``, ``rmse``).
    """
    fig = _measured_vs_simulated_grid()
    colours = _field_colours(pairs["held_out_field"])
    by_label = {row.quantity: row for row in pooled.itertuples()}
    panels = _measured_vs_simulated_panels(fig, pairs, "Predicted", " (held out)")
    for i, key, unit, meas, sim, _range, row, col in panels:
        label = QUANTITIES[key][1]
        for f, colour in colours.items():
            sel = (pairs["held_out_field"].astype(str) == f).to_numpy()
            fig.add_trace(go.Scatter(
                x=sim[sel], y=meas[sel], mode="markers", marker={"color": colour, "size": 8},
                name=f"Field {f} (held out)", legendgroup=f"field-{f}", showlegend=i == 0,
                hovertemplate=(f"field {f} held out<br>predicted = %{{x:.3f}} {unit}<br>measured = %{{y:.3f}} {unit}"
                               "<extra></extra>")), row=row, col=col)
        m = by_label.get(label)
        if m is not None:
            fig.add_annotation(text=f"pooled R² = {_num(m.r2, '.3f')}<br>MAPE = {_num(m.mape_pct, '.2f')} %<br>"
                                    f"RMSE = {_num(m.rmse, '.3f')} {unit}",
                               xref="x domain", yref="y domain", x=0.03, y=0.97, showarrow=False, align="left",
                               bgcolor="rgba(255,255,255,0.85)", row=row, col=col)
    return _finish(fig, f"Leave-one-field-out cross-validation ({len(colours)} fields, {len(pairs)} held-out conditions)",
                   "cross_validation_held_out", height=860)


def monte_carlo_figure(parameters, metrics, n_draws=None):
    """5-95 % bands of the identified parameters (relative to the deterministic value) and of the validation MAPE.

    Parameters
    ----------
    parameters : pandas.DataFrame
        From :func:`collector_model.dashboard.study_workbench.monte_carlo_parameter_table`.
    metrics : pandas.DataFrame
        From :func:`collector_model.dashboard.study_workbench.monte_carlo_metric_table`.
    n_draws : int, optional
        Shown in the title.
    """
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.22, column_widths=[0.55, 0.45],
                        subplot_titles=("Identified parameters: 5-50-95 % of the draws", "Validation MAPE: 5-50-95 %"))
    det = parameters["deterministic"].abs().replace(0, np.nan).to_numpy(float)
    rel = lambda c: 100 * (parameters[c].to_numpy(float) - parameters["deterministic"].to_numpy(float)) / det  # noqa: E731
    p5, p50, p95 = rel("p5"), rel("p50"), rel("p95")
    fig.add_trace(go.Scatter(
        x=p50, y=parameters["parameter"], mode="markers", marker={"color": FIELD_COLOURS[0], "size": 9},
        error_x={"type": "data", "symmetric": False, "array": p95 - p50, "arrayminus": p50 - p5},
        name="parameter: median, 5-95 % band", customdata=np.column_stack([parameters["p5"], parameters["p95"],
                                                                           parameters["deterministic"]]),
        hovertemplate="%{y}<br>median %{x:+.2f} % of deterministic<br>5 %: %{customdata[0]:.5g}, 95 %: %{customdata[1]:.5g}"
                      "<br>deterministic: %{customdata[2]:.5g}<extra></extra>"), row=1, col=1)
    fig.add_vline(x=0, line={"color": "black", "width": 1}, row=1, col=1)
    q = metrics["quantity"]
    fig.add_trace(go.Scatter(
        x=metrics["mape_pct_p50"], y=q, mode="markers", marker={"color": FIELD_COLOURS[1], "size": 9},
        error_x={"type": "data", "symmetric": False, "array": metrics["mape_pct_p95"] - metrics["mape_pct_p50"],
                 "arrayminus": metrics["mape_pct_p50"] - metrics["mape_pct_p5"]},
        name="MAPE: median, 5-95 % band", hovertemplate="%{y}<br>median MAPE %{x:.2f} %<extra></extra>"), row=1, col=2)
    if "mape_pct" in metrics:
        fig.add_trace(go.Scatter(x=metrics["mape_pct"], y=q, mode="markers", name="MAPE of the deterministic calibration",
                                 marker={"color": "black", "symbol": "diamond-open", "size": 11},
                                 hovertemplate="%{y}<br>deterministic MAPE %{x:.2f} %<extra></extra>"), row=1, col=2)
    fig.update_xaxes(title_text="Deviation from the deterministic value [%]", row=1, col=1)
    fig.update_xaxes(title_text="MAPE [%]", rangemode="tozero", row=1, col=2)
    fig.update_yaxes(title_text="Parameter [-]", autorange="reversed", row=1, col=1)
    fig.update_yaxes(title_text="Quantity [-]", autorange="reversed", row=1, col=2)
    draws = f" ({n_draws} draws)" if n_draws else ""
    return _finish(fig, f"Monte Carlo uncertainty{draws}: sensor accuracy and fit (bootstrap)", "monte_carlo_bands",
                   height=520)


def fuel_band_figure(bundle, band):
    """Width of the Monte Carlo 5-95 % fuel-rate band over the full-system map, with the fuel-optimal curve.

    Parameters
    ----------
    bundle : MapBundle
        The map the band was computed on (its full system).
    band : dict
        From :func:`collector_model.dashboard.study_workbench.fuel_band`.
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
    fig.add_trace(go.Heatmap(
        z=np.asarray(band["width"], dtype=float).T.astype(np.float32), x=x, y=y, colorscale="Magma", customdata=cd,
        colorbar={"title": {"text": "5-95 % band width [kg/h]", "side": "right"}}, name="band width",
        hovertemplate=(f"{speed} = %{{x:.0f}} rpm<br>{ylabel.split(' [')[0]} = %{{y:.3g}}<br>"
                       "fuel 5 / 50 / 95 %: %{customdata[0]:.3f} / %{customdata[1]:.3f} / %{customdata[2]:.3f} kg/h<br>"
                       "width = %{z:.3f} kg/h (%{customdata[3]:.2f} % of median)<extra></extra>")))
    opt = bundle.optimal_full
    ok = opt[opt["feasible"]]
    if len(ok):
        oy = 100.0 * ok["displacement_ratio"] if axis == "displacement" else ok["travel_speed_m_per_s"]
        fig.add_trace(go.Scatter(x=ok["engine_speed_rpm" if set_speed is None else "set_engine_speed_rpm"], y=oy,
                                 mode="lines", line={"color": "cyan", "width": 3}, name="Fuel-optimal operation",
                                 hoverinfo="skip"))
    xtitle = "Engine speed [rpm]" if set_speed is None else "Lever setting (no-load engine speed) [rpm]"
    fig.update_xaxes(title_text=xtitle, range=[float(x[0]), float(x[-1])])
    fig.update_yaxes(title_text=ylabel, range=[float(y[0]), float(y[-1])])
    return _finish(fig, "Monte Carlo 5-95 % band of the fuel rate, full system (blank: infeasible)",
                   "map_fuel_rate_band_width", height=560)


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
    return _finish(fig, f"Governor droop N = N_set - P_e (k0 + k1 N_set/1000), rms {droop.rms_rpm:.0f} rpm "
                        f"({droop.n} hydraulic tests)", "governor_droop", height=480)


def duty_cycle_figure(result):
    """Engine power against full-load power (top) and fuel rate with cumulative fuel (bottom) along a duty cycle.

    Parameters
    ----------
    result : DutyCycleResult
        From :func:`collector_model.dashboard.study_workbench.evaluate_segment_table` (segments with ``start_s``).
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

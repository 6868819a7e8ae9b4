"""Measured-against-simulated figures: validation, ASABE baseline, cross-validation, Monte Carlo bands."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.identify.validation import QUANTITIES
from collector_model.plots.figure_style import (
    FIELD_COLOURS,
    _field_colours,
    _finish,
    _num,
)
from collector_model.safe_text import plotly_text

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
        # a shape, not a trace: a browser draws a shape in a fraction of a trace's time (four panels, sixteen traces)
        fig.add_shape(type="line", x0=lo, y0=lo, x1=hi, y1=hi, line={"color": "black", "dash": "dot"}, layer="between",
                      name="1:1 line", legendgroup="one", showlegend=i == 0, row=row, col=col)
        name = label.split(" [")[0].lower()
        fig.update_xaxes(title_text=f"{x_word} {name}{x_suffix} [{unit}]", range=[lo, hi], row=row, col=col)
        fig.update_yaxes(title_text=f"Measured {name} [{unit}]", range=[lo, hi], row=row, col=col)
        yield i, key, unit, meas, sim, (lo, hi), row, col


def band_path(x, lower, upper):
    """SVG path (plotly shape ``path``, data coordinates) of the band between ``lower`` and ``upper`` along ``x``."""
    points = zip(np.r_[x, x[::-1]], np.r_[upper, lower[::-1]], strict=True)
    return "M" + "L".join(f"{px:.8g},{py:.8g}" for px, py in points) + "Z"


def validation_figure(result, level=0.95):
    """2 x 2 measured against simulated: 1:1 line, regression line, confidence and prediction bands, R2/MAPE/RMSE.

    Parameters
    ----------
    result : ValidationResult
    level : float, default 0.95
        Level of the confidence band for the mean and of the prediction band for a new measurement.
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
            # bands as filled shapes, as the 1:1 line
            fig.add_shape(type="path", path=band_path(xs, bands["prediction_lower"], bands["prediction_upper"]),
                          fillcolor="rgba(31,119,180,0.07)", layer="between",
                          line={"width": 1, "dash": "dot", "color": "rgba(31,119,180,0.5)"},
                          name=f"{level:.0%} prediction band (a new measurement)", legendgroup="prediction",
                          showlegend="band" not in shown, row=row, col=col)
            fig.add_shape(type="path", path=band_path(xs, bands["mean_lower"], bands["mean_upper"]),
                          fillcolor="rgba(31,119,180,0.18)", line={"width": 0}, layer="between",
                          name=f"{level:.0%} confidence band of the fit (mean)", legendgroup="band",
                          showlegend="band" not in shown, row=row, col=col)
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
                x=sim[sel], y=meas[sel], mode="markers", marker={"color": colour, "size": 8}, name=f"Field {plotly_text(f)}",
                legendgroup=f"field-{f}", showlegend=i == 0, customdata=cd,
                hovertemplate=(f"field {plotly_text(f)}<br>N = %{{customdata[0]:.0f}} rpm, V = %{{customdata[1]:.3f}} m/s<br>"
                               f"simulated = %{{x:.3f}} {unit}<br>measured = %{{y:.3f}} {unit}<br>"
                               "error = %{customdata[2]:+.1f} %<extra></extra>")), row=row, col=col)
        note = "" if line is not None else "<br>constant: no regression line"
        fig.add_annotation(text=f"R² = {_num(m['r2'], '.3f')}<br>MAPE = {_num(m['mape_pct'], '.2f')} %<br>"
                                f"RMSE = {_num(m['rmse'], '.3f')} {unit}{note}",
                           xref="x domain", yref="y domain", x=0.03, y=0.97, showarrow=False, align="left",
                           bgcolor="rgba(255,255,255,0.85)", row=row, col=col)
    return _finish(fig, f"Validation on {len(pairs)} field conditions", "validation_measured_vs_simulated", height=860)



def asabe_figure(table, metrics):
    """Measured fuel against the fuel predicted by the calibrated Willans line and by ASABE D497.7 (same engine power).

    Parameters
    ----------
    table, metrics : pandas.DataFrame
        From :func:`collector_model.workbench.validation_workbench.asabe_study`.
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
        cd = np.column_stack([table["field"].astype(str).map(plotly_text), table["engine_speed_rpm"], table["engine_power_kw"]])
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
                name=f"Field {plotly_text(f)} (held out)", legendgroup=f"field-{f}", showlegend=i == 0,
                hovertemplate=(f"field {plotly_text(f)} held out<br>predicted = %{{x:.3f}} {unit}<br>measured = %{{y:.3f}} {unit}"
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
        From :func:`collector_model.workbench.validation_workbench.monte_carlo_parameter_table`.
    metrics : pandas.DataFrame
        From :func:`collector_model.workbench.validation_workbench.monte_carlo_metric_table`.
    n_draws : int, optional
        Shown in the title.
    """
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.22, column_widths=[0.55, 0.45],
                        subplot_titles=("Identified parameters: 5-50-95 % of the draws", "Validation MAPE: 5-50-95 %"))
    # A deviation in % of a value closer to zero than its own band is wide (the no-load line's intercept
    # at N = 0, far below the operating speeds) reads as alarming and says little: such parameters are
    # named under the chart with their band in their own unit instead.
    near_zero = (parameters["deterministic"].abs() < (parameters["p95"] - parameters["p5"])).to_numpy(bool)
    if near_zero.any():
        notes = [f"{r.parameter}: {r.p5:.3g} to {r.p95:.3g} (deterministic {r.deterministic:.3g})"
                 for r in parameters[near_zero].itertuples()]
        note = "<br><sup>Not in % (nearer 0 than its band is wide), 5-95 %: " + "; ".join(notes) + "</sup>"
        parameters = parameters[~near_zero]
    else:
        note = ""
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
    fig = _finish(fig, f"Monte Carlo uncertainty{draws}: sensor accuracy and fit (bootstrap){note}", "monte_carlo_bands",
                  height=520)
    return fig.update_layout(margin={"t": 100}) if note else fig

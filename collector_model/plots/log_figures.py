"""Raw field-log figures: channels with steady windows and spikes, duty cycle along a log."""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.fieldlogs import decimation_indices, moving_average, window_name, window_samples
from collector_model.plots.figure_style import (
    FIELD_COLOURS,
    _finish,
    reserve_margins,
)
from collector_model.safe_text import plotly_text

LOG_PANELS = (
    ("engine_speed_rpm", ("engine_speed_rpm",), "Engine speed [rpm]", "N", ".0f"),
    ("travel_speed_m_per_s", ("travel_speed_m_per_s",), "Travel speed [m/s]", "V", ".3f"),
    ("fuel_net_l_per_min", (), "Net fuel [L/min]", "net fuel", ".4f"),
    ("fuel_supply_l_per_min", ("fuel_supply_l_per_min",), "Fuel supply [L/min]", "fuel", ".3f"),
    (None, ("pump_pressure_bar",), "Pump pressure [bar]", "p", ".1f"),
    (None, ("sprocket_torque_left_nm", "sprocket_torque_right_nm"), "Sprocket torque [N m]", "T", ".0f"),
)
WINDOW_COLOUR = "rgba(44,160,44,0.14)"
REMOVED_WINDOW_COLOUR = "rgba(120,120,120,0.16)"
SPIKE_COLOUR = "firebrick"
#: Left margin of the channel panels [px]: a y title and tick labels of up to six characters ("-0.125", "2000").
LOG_LEFT_MARGIN_PX = 80
#: With more steady windows than this, only the windows left out are labelled above the plot.
MAX_WINDOW_LABELS = 30


def decimated(time_s, values, max_points):
    """``(time, values)`` min/max-decimated for display (see :func:`collector_model.fieldlogs.decimation_indices`)."""
    y = np.asarray(values, dtype=float)
    idx = decimation_indices(y, max_points)
    # float32 halves what the browser receives; its 7 digits are far finer than a screen's pixels
    return np.asarray(time_s, dtype=float)[idx].astype(np.float32), y[idx].astype(np.float32)


def _raw_name(column):
    side = "left" if "_left_" in column else "right" if "_right_" in column else ""
    return f"raw {side}".strip()


def log_channels_figure(filtered, windows, removed=(), max_points=2000, synthetic=False):
    """Raw and filtered channels of a log against time, decimated for display, steady windows shaded.

    One panel per channel the log has: engine speed and travel speed raw and smoothed, fuel supply
    raw and Hampel-filtered with the replaced samples marked, pump pressure and the two sprocket
    torques raw. Every trace is min/max-decimated to at most ``max_points`` points, so a log of
    millions of samples stays light in the browser while spikes and envelopes stay visible.

    Parameters
    ----------
    filtered : FilteredLog
        From :func:`collector_model.fieldlogs.filter_log`.
    windows : pandas.DataFrame
        Steady windows (:func:`collector_model.fieldlogs.find_steady_windows`).
    removed : collection of int
        Window numbers left out by the user (shaded grey, labelled).
    max_points : int, default 2000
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
        "fuel_net_l_per_min": f"supply - return, moving average {s.speed_smoothing_s:g} s (what the model is fed)",
    }
    for row, (fcol, rcols, title, sym, fmt) in enumerate(panels, start=1):
        for k, rc in enumerate(c for c in rcols if c in raw):
            x, y = decimated(t, raw[rc].to_numpy(float), max_points)
            colour = FIELD_COLOURS[(row + k) % len(FIELD_COLOURS)] if fcol is None else "rgba(110,110,110,0.55)"
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", line={"color": colour, "width": 1},
                                     name=f"{title.split(' [')[0]}: {_raw_name(rc)}",
                                     hovertemplate=f"t = %{{x:.2f}} s<br>{sym} = %{{y:{fmt}}}<extra>raw</extra>"),
                          row=row, col=1)
        if fcol == "fuel_net_l_per_min" and fcol in d:
            # per sample the net flow is the difference of two noisy lines; its moving average shows the level
            # the window means give the model
            x, y = decimated(t, d[fcol].to_numpy(float), max_points)
            fig.add_trace(go.Scatter(x=x, y=y, mode="lines", line={"color": "rgba(110,110,110,0.45)", "width": 1},
                                     name=f"{title.split(' [')[0]}: per sample",
                                     hovertemplate=f"t = %{{x:.2f}} s<br>{sym} = %{{y:{fmt}}}<extra>per sample</extra>"),
                          row=row, col=1)
            smooth = moving_average(d[fcol].to_numpy(float), window_samples(s.speed_smoothing_s, log.sampling_rate_hz))
            x, y = decimated(t, smooth, max_points)
        elif fcol is not None and fcol in d:
            x, y = decimated(t, d[fcol].to_numpy(float), max_points)
        if fcol is not None and fcol in d:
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
                               text=window_name(w) + (" (left out)" if gone else ""), showarrow=False,
                               font={"size": 11, "color": "grey" if gone else "darkgreen"})
    for colour, label in ((WINDOW_COLOUR, "Steady window used"), (REMOVED_WINDOW_COLOUR, "Steady window left out")):
        fig.add_trace(go.Scatter(x=[None], y=[None], mode="markers", name=label, hoverinfo="skip",
                                 marker={"symbol": "square", "size": 14, "color": colour}))
    fig.update_xaxes(title_text="Time [s]", row=len(panels), col=1)
    tag = " (SYNTHETIC log)" if synthetic else ""
    title = (f"{plotly_text(log.name)}{tag}: {len(t)} samples at {log.sampling_rate_hz:.4g} Hz, {len(windows)} steady window(s)"
             f"<br><sup>each trace min/max-decimated to at most {int(max_points)} points for display</sup>")
    stem = log.name.rsplit(".", 1)[0]
    fig = reserve_margins(_finish(fig, title, f"log_{stem}_channels"), left=LOG_LEFT_MARGIN_PX,
                          top=100)  # two title lines above the window labels
    return fig.update_layout(height=170 * len(panels) + 100 + fig.layout.margin.b)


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
    return _finish(fig, f"Duty cycle along {plotly_text(name or 'the log')}{tag}: {totals} over {result.duration_s:.0f} s",
                   f"log_duty_cycle_{stem}", height=600)

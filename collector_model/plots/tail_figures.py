"""The fuel-optimal operation across the plausible HST tails above 80 % displacement: a band per system."""

from __future__ import annotations

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from collector_model.plots.figure_style import SCENARIO_COLOURS, _finish

_SYSTEM_COLOURS = {"full system": SCENARIO_COLOURS[0], "driving only": SCENARIO_COLOURS[1]}


def _fill(colour):
    colour = colour.lstrip("#")
    r, g, b = (int(colour[i:i + 2], 16) for i in (0, 2, 4))
    return f"rgba({r},{g},{b},0.25)"


def tail_band_figure(band, tails=None):
    """Optimum displacement and engine speed against travel speed, lowest to highest over the tails, per system.

    Parameters
    ----------
    band : pandas.DataFrame
        :func:`~collector_model.studies.hst_tail.optimum_band`.
    tails : pandas.DataFrame, optional
        The tails spanned (:func:`~collector_model.workbench.reproduction_workbench.tail_band`), named in the title.
    """
    fig = make_subplots(rows=1, cols=2, horizontal_spacing=0.1,
                        subplot_titles=("Optimum HST displacement [%]", "Optimum engine speed [rpm]"))
    for system, rows in band.groupby("system", sort=False):
        colour = _SYSTEM_COLOURS.get(system, SCENARIO_COLOURS[2])
        v = rows["travel_speed_m_per_s"]
        for col, (lo, hi) in enumerate((("displacement_min_pct", "displacement_max_pct"),
                                        ("engine_speed_min_rpm", "engine_speed_max_rpm")), start=1):
            fig.add_trace(go.Scatter(x=v, y=rows[lo], mode="lines", line={"color": colour, "width": 1},
                                     legendgroup=system, showlegend=False, hoverinfo="skip"), row=1, col=col)
            fig.add_trace(go.Scatter(x=v, y=rows[hi], mode="lines", line={"color": colour, "width": 1},
                                     fill="tonexty", fillcolor=_fill(colour), legendgroup=system,
                                     name=f"{system}: lowest to highest over the tails", showlegend=col == 1,
                                     hovertemplate="%{x:.2f} m/s: up to %{y:.1f}<extra>" + system + "</extra>"),
                          row=1, col=col)
    for col in (1, 2):
        fig.update_xaxes(title_text="Travel speed [m/s]", row=1, col=col)
    fig.add_hrect(y0=80, y1=82, line_width=0, fillcolor="grey", opacity=0.15, row=1, col=1)
    n = 0 if tails is None else len(tails)
    title = ("Fuel-optimal operation across the HST tails that put the driving-only optima at the published 80-82 %"
             + (f" ({n} tails; grey: 80-82 %)" if n else " (grey: 80-82 %)"))
    return _finish(fig, title, "hst_tail_band", height=440)

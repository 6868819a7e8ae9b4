"""Shared styling of the figures: template, colours, map quantities, export names, panel helpers."""

from __future__ import annotations

import html
import textwrap

import contourpy
import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
from plotly.colors import qualitative

#: Resolution multiplier of exported PNGs (modebar and server side).
EXPORT_SCALE = 3
TEMPLATE = "plotly_white"
# Every figure is born with the template (resolved once, unvalidated, as plotly does for its default), instead of
# being born with plotly's and given this one in a deep copy afterwards: a fifth of building a map figure.
pio.templates.default = TEMPLATE
#: Most points per axis of a map panel sent to the browser: a panel of a two-panel map spans about 550 px of a wide
#: screen, so 151 cells are 3-4 px each, finer than a pointer picks. Finer maps are thinned for display only.
MAP_DISPLAY_POINTS = 151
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
    fig.update_layout(title={"text": title, "x": 0.01, "xanchor": "left"}, height=height,
                      margin={"l": 90, "r": _right_margin(fig), "t": 70,
                              "b": _bottom_margin(fig) if legend is None else 20},
                      meta={"export_name": name}, legend=legend or LEGEND_BELOW, **layout)
    return fig


#: Width [px] the legend below a figure is assumed to wrap in (a figure in half a wide page), the width of a
#: legend entry's symbol and gap [px] and of a character of its 12 px text [px].
LEGEND_WRAP_PX = 450
LEGEND_SYMBOL_PX = 45
LEGEND_CHAR_PX = 7.0


def _legend_rows(fig):
    """Rows the legend below ``fig`` takes, its entries wrapped in :data:`LEGEND_WRAP_PX` (0 without a legend)."""
    entries = [str(t.name or "") for t in fig.data if t.showlegend is not False and t.name]
    shapes = [str(s.name or "") for s in fig.layout.shapes if s.showlegend]  # shapes only when asked to
    if len(entries) < 2 and not any(t.showlegend for t in fig.data) and not shapes:
        return 0
    entries += shapes
    rows, used = 1, 0.0
    for name in entries:
        width = LEGEND_SYMBOL_PX + LEGEND_CHAR_PX * len(name)
        if used and used + width > LEGEND_WRAP_PX:
            rows, used = rows + 1, 0.0
        used += width
    return rows


def _bottom_margin(fig):
    """Bottom margin [px] for the bottom axis and the legend below. Plotly widens a margin that its axes, colour
    bars or legend do not fit in and then draws the whole figure again, which doubles the time a browser takes
    to draw it; reserved up front, the margins hold (they are widened still where an estimate falls short)."""
    rows = _legend_rows(fig)
    return BOTTOM_AXIS_PX + 8 + 30 * rows if rows else BOTTOM_AXIS_PX


def _right_margin(fig):
    """Right margin [px]: room for a colour bar or a right-hand axis (see :func:`_bottom_margin`)."""
    layout = fig.layout.to_plotly_json()
    bars = any(k.startswith("coloraxis") and v.get("showscale", True) for k, v in layout.items()) or any(
        getattr(t, "showscale", None) or (t.type in ("heatmap", "contour") and t.showscale is None and not t.coloraxis)
        for t in fig.data)
    right_axis = any(k.startswith("yaxis") and v.get("side") == "right" for k, v in layout.items())
    return 110 if bars else 70 if right_axis else 30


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


def _num(value, fmt):
    return "n/a" if value is None or not np.isfinite(value) else format(value, fmt)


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


#: Room left for a label either side of it along its line, in shares of the axes (:func:`level_lines`).
LABEL_GAP = 0.025


def level_lines(x, y, z, levels, label_gaps=True):
    """The lines along which ``z`` crosses each of ``levels``, computed here instead of by a plotly contour trace:
    a browser draws a contour trace of a 101 x 101 map in about as long as the rest of its panel, most of it
    placing the labels. Returns ``(xs, ys, at, label_points)``: every line's points one after another, a NaN
    between two lines (one scatter trace draws them all), the level of each point, and per line the
    ``(x, y, level)`` of the point halfway along it (its label).

    Parameters
    ----------
    x, y : array_like
        The grid's coordinates, increasing: ``len(x)`` columns and ``len(y)`` rows.
    z : array_like
        Values of shape ``(len(y), len(x))``; NaN where undefined (no line crosses it).
    levels : sequence of float
    label_gaps : bool, default True
        Leave a gap halfway along each line long enough for its label; False for lines drawn without labels
        (an outline), which stay whole.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    spans = np.array([np.ptp(x) or 1.0, np.ptp(y) or 1.0])
    lines = contourpy.contour_generator(x, y, np.asarray(z, dtype=float), line_type=contourpy.LineType.Separate)
    xs, ys, at, labels = [], [], [], []
    for level in levels:
        for points in lines.lines(float(level)):
            step = np.hypot(*(np.diff(points, axis=0) / spans).T)  # length in shares of the axes, not in units
            along = np.concatenate([[0.0], np.cumsum(step)])
            middle = along[-1] / 2
            half = points[int(np.searchsorted(along, middle))]
            labels.append((float(half[0]), float(half[1]), float(level)))
            if label_gaps and along[-1] > 4 * LABEL_GAP:  # the line leaves room for its label, as plotly's contours do
                gap = np.abs(along - middle) < LABEL_GAP
                points = np.concatenate([points[along < middle][~gap[along < middle]], [[np.nan, np.nan]],
                                         points[along >= middle][~gap[along >= middle]]])
            xs += [points[:, 0], [np.nan]]
            ys += [points[:, 1], [np.nan]]
            at += [np.full(len(points) + 1, float(level))]
    if not xs:
        return np.array([]), np.array([]), np.array([]), []
    return np.concatenate(xs)[:-1], np.concatenate(ys)[:-1], np.concatenate(at)[:-1], labels


def add_level_lines(fig, x, y, z, levels, name, colour, width=1, dash=None, hover=None, label_format=None,
                    legendgroup=None, showlegend=False, row=None, col=None):
    """Draw :func:`level_lines` of ``z`` as one scatter trace of lines (hover: ``hover`` with ``%{customdata}``
    the level, or none) and, with ``label_format``, one of the levels' labels; returns whether any line was drawn.

    Parameters
    ----------
    x, y, z, levels
        As :func:`level_lines`.
    name, colour, width, dash
        The lines' legend name, colour, width [px] and plotly dash style.
    label_format : str, optional
        Format of the labels' levels (``format(level, label_format)``); no labels when omitted.
    """
    xs, ys, at, labels = level_lines(x, y, z, levels, label_gaps=bool(label_format))
    if not labels:
        return False
    where = {"row": row, "col": col} if row is not None else {}
    fig.add_trace(go.Scatter(x=xs, y=ys, mode="lines", line={"color": colour, "width": width, "dash": dash},
                             name=name, legendgroup=legendgroup, showlegend=showlegend,
                             customdata=at if hover else None, hoverinfo=None if hover else "skip",
                             hovertemplate=hover + "<extra></extra>" if hover else None), **where)
    if label_format:
        lx, ly, lv = np.array(labels).T
        fig.add_trace(go.Scatter(x=lx, y=ly, mode="text", text=[format(v, label_format) for v in lv],
                                 textfont={"color": colour, "size": 10, "shadow": "0px 0px 2px black"},
                                 hoverinfo="skip", legendgroup=legendgroup, showlegend=False,
                                 name=f"{name} (labels)"), **where)
    return True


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
            cmax, suffix = top, f"<br>colours<br>clipped at<br>{top:.0f}"
    if cmax <= cmin:
        cmax = cmin + 1.0
    return cmin, cmax, suffix


#: Sequential colour scale of one-signed quantities and diverging scale (centred on zero) of signed ones.
SEQUENTIAL_SCALE = "Viridis"
DIVERGING_SCALE = "RdBu_r"
#: The fuel-optimal curve: a bright line over a dark, wider outline so it reads on any colour of a map.
OPTIMAL_COLOUR = "magenta"
OPTIMAL_OUTLINE = "black"


def padded(values, share=0.015):
    """Axis range of ``values`` widened by ``share`` of its span each side, so a curve along an edge of a map
    (the optimum at the lowest engine speed or at full displacement) is drawn inside the frame, not on it."""
    lo, hi = float(values[0]), float(values[-1])
    pad = share * (hi - lo)
    return [lo - pad, hi + pad]


def colour_axis(values, quantity=None, title="", x=None, diverging=None):
    """Layout ``coloraxis`` of feasible ``values``: sequential when one-signed, diverging centred on 0 otherwise.

    Parameters
    ----------
    values : sequence of ndarray
        The values the axis colours (NaN ignored).
    quantity : str, optional
        Key of :data:`MAP_QUANTITIES` (SFC colours are clipped at :data:`SFC_COLOUR_PERCENTILE`).
    title : str
        Colour-bar title (written above the bar, so it never runs into a neighbouring panel).
    x : float, optional
        Colour-bar position [paper fraction]; plotly's default (right of the plot) when omitted.
    diverging : bool, optional
        Force a diverging (True) or sequential (False) scale; by the sign of the values when omitted.
    """
    cmin, cmax, suffix = _colour_range(values, quantity)
    if diverging is None:
        diverging = cmin < 0 < cmax
    if diverging:
        top = max(abs(cmin), abs(cmax)) or 1.0
        axis = {"colorscale": DIVERGING_SCALE, "cmin": -top, "cmax": top, "cmid": 0.0}
    else:
        axis = {"colorscale": SEQUENTIAL_SCALE, "cmin": cmin, "cmax": cmax}
    bar = {"title": {"text": title + suffix, "side": "top"}, "thickness": 14, "len": 0.9}
    if x is not None:
        bar["x"] = x
    axis["colorbar"] = bar
    return axis


def panel_colour_axes(fig, panel_values, quantity, title, shared=False):
    """One colour axis per map panel (``coloraxis``, ``coloraxis2``...), or one for all when ``shared``.

    Each panel's heat map must name its axis (:func:`coloraxis_name`); the colour bar of a panel
    sits just right of it.
    """
    if shared:
        fig.update_layout(coloraxis=colour_axis(panel_values, quantity, title))
        return
    for i, values in enumerate(panel_values, start=1):
        domain = fig.layout[f"xaxis{'' if i == 1 else i}"].domain
        fig.update_layout({coloraxis_name(i, False): colour_axis([values], quantity, title, x=domain[1] + 0.005)})


def coloraxis_name(col, shared):
    """Name of the colour axis of map panel ``col`` (1-based)."""
    return "coloraxis" if shared or col == 1 else f"coloraxis{col}"


def add_optimal_curve(fig, x, y, travel, fuel, name="Fuel-optimal operation", colour=OPTIMAL_COLOUR, dash="solid",
                      row=None, col=None, showlegend=True, speed="N"):
    """The fuel-optimal curve: dark outline, bright line, markers, a legend entry and the point's values on hover.

    Parameters
    ----------
    x, y : array_like
        Engine speed (or lever setting) [rpm] and second-axis value of each optimum.
    travel, fuel : array_like
        Travel speed [m/s] and fuel rate [kg/h] at each optimum (hover).
    """
    where = {"row": row, "col": col} if row is not None else {}
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    group = f"opt-{name}"
    fig.add_trace(go.Scatter(x=x, y=y, mode="lines", line={"color": OPTIMAL_OUTLINE, "width": 7}, hoverinfo="skip",
                             legendgroup=group, showlegend=False, name=f"{name} (outline)"), **where)
    fig.add_trace(go.Scatter(
        x=x, y=y, mode="lines+markers", line={"color": colour, "width": 3, "dash": dash},
        marker={"color": colour, "size": 7, "line": {"color": OPTIMAL_OUTLINE, "width": 1.5}, "maxdisplayed": 25},
        name=name, legendgroup=group, showlegend=showlegend,
        customdata=np.column_stack([np.asarray(travel, dtype=float), np.asarray(fuel, dtype=float), y]),
        hovertemplate=f"{name}<br>V = %{{customdata[0]:.3f}} m/s<br>{speed} = %{{x:.0f}} rpm<br>"
                      "second axis = %{customdata[2]:.3g}<br>fuel = %{customdata[1]:.3f} kg/h<extra></extra>"), **where)


def nice_ticks(fig, values, **where):
    """Round ticks (multiples of 1, 2, 2.5 or 5 times a power of ten) on a y axis of one-signed ``values``."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return
    top = float(v.max())
    step = _nice_step(top, 6)
    fig.update_yaxes(tickmode="linear", tick0=0.0, dtick=step, range=[0.0, step * np.ceil(top / step * 1.02)], **where)


#: Height of one row of a legend below a figure [px], and of the bottom axis's tick labels and title above it [px].
LEGEND_ROW_PX = 20
BOTTOM_AXIS_PX = 62


def reserve_margins(fig, left=70, top=None, columns=2):
    """``fig`` with margins wide enough for its labels and its legend below, laid out in ``columns`` columns.

    Plotly widens a margin its labels or legend do not fit in and lays the figure out again; for
    a figure of many panels that second pass doubles the time a browser takes to draw it. Reserved
    up front, the margins hold: the y titles and ticks in ``left`` [px], the bottom axis and the
    legend rows below the plot (automatic margins stay on, for labels wider than expected). The rows
    are counted for ungrouped entries; plotly lays legend groups out apart, so grouped figures need more.
    """
    entries = sum(1 for t in fig.data if t.showlegend is not False)
    rows = -(-entries // columns)
    fig.update_layout(legend={"entrywidth": 1.0 / columns, "entrywidthmode": "fraction"},
                      margin={"l": left, "b": BOTTOM_AXIS_PX + LEGEND_ROW_PX * rows + 10})
    if top is not None:
        fig.update_layout(margin={"t": top})
    return fig


#: Longest caption line [characters]: about what an 11 px line spans across a figure of default width.
CAPTION_LINE_CHARS = 90


def caption_lines(caption, width=CAPTION_LINE_CHARS):
    """A caption wrapped into lines of at most ``width`` characters (whole words; a longer word on its own line)."""
    return textwrap.wrap(str(caption), width, break_long_words=False, break_on_hyphens=False) or [""]


def captioned(fig, caption):
    """A copy of ``fig`` with ``caption`` (see :func:`add_caption`)."""
    return add_caption(go.Figure(fig), caption)


def add_caption(fig, caption):
    """``fig`` with ``caption`` (provenance: data, calibration, date) in small lines under its title, wrapped
    (:func:`caption_lines`) so that none of it is cut off; the figure grows by the lines it adds.

    The figure is changed in place (no copy: a copy of a map figure takes as long as building it) and returned.
    Captioned again, its caption is replaced: the title, margin and height without it are kept in
    ``layout.meta["uncaptioned"]``.
    """
    meta = dict(fig.layout.meta) if isinstance(fig.layout.meta, dict) else {}
    if not caption and "uncaptioned" not in meta:
        return fig
    bare = meta.get("uncaptioned") or {"title": fig.layout.title.text or "", "top": fig.layout.margin.t or 70,
                                       "height": fig.layout.height or 520}
    if meta.get("caption") == caption and "uncaptioned" in meta:
        return fig
    lines = [html.escape(line, quote=False) for line in caption_lines(caption)] if caption else []  # user text
    extra = 16 * len(lines) + 8 if lines else 0
    fig.update_layout(title_text=bare["title"] + "".join(f"<br><span style='font-size:11px;color:#555'>{line}</span>"
                                                         for line in lines),
                      margin={"t": bare["top"] + extra}, height=bare["height"] + extra,
                      meta={**meta, "caption": caption, "uncaptioned": bare})
    return fig


def _evenly(n, most):
    """At most ``most`` of ``n`` indices, evenly spaced, first and last kept."""
    return np.unique(np.round(np.linspace(0, n - 1, most)).astype(int)) if n > most else np.arange(n)


def thinned(fig, max_points=MAP_DISPLAY_POINTS):
    """``fig`` with each heat map and contour finer than ``max_points`` along an axis thinned to that many rows or
    columns (evenly, the edges kept; its x, y and hover data with it), in place: for display only, since a browser
    draws no more cells than the screen has, and every point costs sending and drawing. Exports use the figure
    as built. A figure thinned says so in ``layout.meta["thinned"]``."""
    thinned_any = False
    for trace in fig.data:
        z = None if trace.type not in ("heatmap", "contour") or trace.z is None else np.asarray(trace.z)
        if z is None or z.ndim != 2 or max(z.shape) <= max_points:
            continue
        rows, cols = _evenly(z.shape[0], max_points), _evenly(z.shape[1], max_points)
        update = {"z": z[np.ix_(rows, cols)]}
        for axis, keep, size in (("x", cols, z.shape[1]), ("y", rows, z.shape[0])):
            values = getattr(trace, axis)
            if values is not None and len(values) == size:
                update[axis] = np.asarray(values)[keep]
        custom = None if trace.customdata is None else np.asarray(trace.customdata)
        if custom is not None and custom.shape[:2] == z.shape:
            update["customdata"] = custom[np.ix_(rows, cols)]
        trace.update(update)
        thinned_any = True
    if thinned_any:
        fig.update_layout(meta={**(fig.layout.meta or {}), "thinned": max_points})
    return fig


def warm_up():
    """A small figure of each kind of trace the pages draw, built from numpy arrays and pandas columns alike.

    The first figure a process builds from a pandas column also imports the parts of plotly and narwhals (its reader
    of data frames) that it needs, which takes several times as long as building the figure; a server builds this one
    while idle, so that no page waits for it. Returns the figure.
    """
    import pandas as pd  # noqa: PLC0415  (only the warm-up needs a pandas column)
    from plotly.subplots import make_subplots  # noqa: PLC0415

    column = pd.Series([0.0, 1.0])
    grid = np.zeros((2, 2), dtype=np.float32)
    fig = make_subplots(rows=1, cols=2, subplot_titles=("", ""))
    fig.add_trace(go.Heatmap(z=grid, x=column, y=column, coloraxis="coloraxis"), row=1, col=1)
    fig.add_trace(go.Contour(z=grid, x=column, y=column, showscale=False, contours={"showlabels": True}), row=1, col=2)
    fig.add_trace(go.Scatter(x=column, y=column, customdata=np.stack([column, column], axis=-1), mode="lines+markers"),
                  row=1, col=1)
    fig.add_annotation(x=0.0, y=0.0, text="", showarrow=False, row=1, col=1)
    panel_colour_axes(fig, [column.to_numpy()] * 2, None, "")
    return _finish(fig, "", "warm_up")

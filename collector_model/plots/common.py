"""Shared styling of the figures: template, colours, map quantities, export names, panel helpers."""

from __future__ import annotations

import numpy as np
from plotly.colors import qualitative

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

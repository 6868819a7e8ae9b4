"""Figures embedded in a self-contained HTML document: plotly.js once, inline, and one div per figure."""

from __future__ import annotations

import plotly.io as pio
import plotly.offline

from collector_model.plots.figure_style import plotly_config


def plotly_script():
    """The plotly.js bundle shipped with the plotly package, as text for one inline ``<script>`` (no CDN)."""
    return plotly.offline.get_plotlyjs()


def figure_div(fig, div_id, width_px=None):
    """HTML of one interactive figure (its div and the script drawing it) for a page that carries plotly.js itself.

    Parameters
    ----------
    fig : plotly.graph_objects.Figure
    div_id : str
        The div's id (unique in the page; plotly's JSON escapes ``<``, so figure texts cannot close the script).
    width_px : int, optional
        A fixed width [px] (a printed page has no window to resize the figure to).
    """
    config = {**plotly_config(fig), "responsive": width_px is None}
    data = fig.to_plotly_json()  # plain data: a copy of the Figure would validate every property again
    if width_px is not None:
        data["layout"] = {**data.get("layout", {}), "width": int(width_px), "autosize": False}
    return pio.to_html(data, full_html=False, include_plotlyjs=False, include_mathjax=False, div_id=str(div_id),
                       config=config, validate=False)

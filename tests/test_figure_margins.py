"""Margins reserved for a figure's legend below, colour bars and right-hand axes, so that a browser draws it once."""

import plotly.graph_objects as go

from collector_model.plots import figure_style as F


def finished(*traces, **layout):
    fig = go.Figure(list(traces))
    fig.update_layout(**layout)
    return F._finish(fig, "title", "name")


def test_no_legend_leaves_room_for_the_bottom_axis_only():
    fig = finished(go.Scatter(x=[0, 1], y=[0, 1], name="only"))
    assert fig.layout.margin.b == F.BOTTOM_AXIS_PX and fig.layout.margin.r == 30


def test_legend_rows_wrap_at_the_assumed_width():
    # entries 45 + 7 * 10 = 115 px wide: 3 fit in 450 px (345), the 4th wraps; 7 entries take 3 rows
    names = [f"entry {i:04d}" for i in range(7)]
    fig = finished(*(go.Scatter(x=[0], y=[0], name=n) for n in names))
    assert F._legend_rows(fig) == 3
    assert fig.layout.margin.b == F.BOTTOM_AXIS_PX + 8 + 30 * 3
    hidden = finished(*(go.Scatter(x=[0], y=[0], name=n, showlegend=False) for n in names))
    assert F._legend_rows(hidden) == 0


def test_colour_bars_and_right_hand_axes_get_a_right_margin():
    z = [[0, 1], [1, 0]]
    assert finished(go.Heatmap(z=z)).layout.margin.r == 110, "a heat map's own colour bar"
    assert finished(go.Heatmap(z=z, showscale=False)).layout.margin.r == 30
    assert finished(go.Heatmap(z=z, coloraxis="coloraxis"), coloraxis={"colorscale": "Viridis"}).layout.margin.r == 110
    assert finished(go.Heatmap(z=z, coloraxis="coloraxis"), coloraxis={"showscale": False}).layout.margin.r == 30
    right = finished(go.Scatter(x=[0], y=[0], yaxis="y2"), yaxis2={"side": "right", "overlaying": "y"})
    assert right.layout.margin.r == 70


def test_a_legend_given_keeps_the_small_bottom_margin():
    fig = go.Figure([go.Scatter(x=[0], y=[0], name="a"), go.Scatter(x=[0], y=[0], name="b")])
    assert F._finish(fig, "t", "n", legend={"x": 1.0}).layout.margin.b == 20

"""The report as one self-contained HTML page: a Jinja template with autoescaping, plotly.js inline once."""

from __future__ import annotations

from pathlib import Path

import jinja2
from markupsafe import Markup, escape

from collector_model import plots
from collector_model.report.content import Figure, Items, Table, Text

#: Width of every figure [px]: fixed, so that a printed page (which has no window to resize to) draws it whole.
FIGURE_WIDTH_PX = 900
_KINDS = {Text: "text", Items: "items", Table: "table", Figure: "figure"}
_ENV = jinja2.Environment(loader=jinja2.FileSystemLoader(Path(__file__).with_name("templates")), autoescape=True,
                          undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)


def breakable(text):
    """``text`` escaped, with a line-break opportunity after each ``_`` and ``/`` (long column and file names in
    narrow cells: a printed table that does not fit would shrink the whole page)."""
    return escape(text).replace("_", Markup("_<wbr>")).replace("/", Markup("/<wbr>"))


_ENV.filters["breakable"] = breakable


def _script():
    js = plots.plotly_script()
    if "</script" in js.lower():  # would end the inline script early
        raise RuntimeError("the plotly.js bundle cannot be inlined: it contains a closing script tag")
    return Markup(js)


def render_html(report, figure_width_px=FIGURE_WIDTH_PX):
    """The HTML text of a :class:`~collector_model.report.content.Report`.

    Every text of the report (names, file names, labels) is escaped by the template; the figures' own texts are
    escaped where they are built (:mod:`collector_model.plots`) and their JSON cannot close a script.
    """
    count = 0
    sections = []
    for section in report.sections:
        blocks = []
        for block in section.blocks:
            kind = _KINDS[type(block)]
            if kind == "figure":
                count += 1
                blocks.append((kind, block, Markup(plots.figure_div(block.figure, f"figure-{count}", figure_width_px))))
            else:
                blocks.append((kind, block, None))
        sections.append((section, blocks))
    return _ENV.get_template("report.html.j2").render(report=report, sections=sections, plotly_js=_script(),
                                                       figure_width_px=int(figure_width_px))

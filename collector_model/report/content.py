"""What a report holds: sections of text, summarised tables and figures, in the order an engineer reads them."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

#: Section keys and titles, in the order of the report. ``reproduction`` is there only for the study's machine
#: when reproduction claims are given.
SECTIONS = {
    "machine": "Machine and data",
    "parameters": "Identified parameters and their uncertainty",
    "validation": "Validation",
    "curves": "Engine and efficiency curves",
    "maps": "Maps and the fuel-optimal curves",
    "named_speeds": "Fuel-optimal operation at named travel speeds",
    "scenarios": "Scenarios compared",
    "design": "Design result",
    "reproduction": "Reproduction of the article",
    "warnings": "Warnings and assumptions",
    "provenance": "Provenance",
}
#: Rows of a table shown in the report; the rest are counted (the full tables are in the project's zip export).
MAX_TABLE_ROWS = 60
#: Points of a scatter plot drawn in the report (evenly spread over the rows); the metrics use every row.
MAX_FIGURE_POINTS = 2000


@dataclass(frozen=True)
class Text:
    """A paragraph (plain text: escaped when rendered)."""

    text: str


@dataclass(frozen=True)
class Items:
    """A list of statements; ``warning`` lists are drawn as warnings."""

    items: tuple
    warning: bool = False


@dataclass(frozen=True)
class Table:
    """A table as text cells, at most :data:`MAX_TABLE_ROWS` rows, and a note of the rows left out."""

    caption: str
    columns: tuple
    rows: tuple
    note: str = ""


@dataclass(frozen=True)
class Figure:
    """A plotly figure with a caption."""

    caption: str
    figure: object


@dataclass(frozen=True)
class Section:
    key: str
    blocks: tuple

    @property
    def title(self):
        return SECTIONS[self.key]


@dataclass(frozen=True)
class Report:
    """A whole report: its title, a one-line subtitle (machine, data, calibration, date) and its sections."""

    title: str
    subtitle: str
    sections: tuple

    def section(self, key):
        """The section of ``key`` (KeyError when the report has none)."""
        return next(s for s in self.sections if s.key == key)

    @property
    def figures(self):
        return [b for s in self.sections for b in s.blocks if isinstance(b, Figure)]


def cell(value, spec=".4g"):
    """One table cell as text: numbers to ``spec``, missing values as "n/a", booleans as yes/no."""
    if value is None or (isinstance(value, float | np.floating) and not math.isfinite(value)):
        return "n/a"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return format(float(value), spec)
    if value is pd.NA or value is pd.NaT:
        return "n/a"
    return str(value)


def table(frame, caption, columns=None, max_rows=MAX_TABLE_ROWS, whole="the project's zip export"):
    """A :class:`Table` of ``frame`` (its ``columns``, all by default), cut at ``max_rows`` with a note saying where
    the rest is (``whole``)."""
    frame = frame if columns is None else frame[[c for c in columns if c in frame.columns]]
    shown = frame.iloc[:max_rows]
    rows = tuple(tuple(cell(v) for v in row) for row in shown.itertuples(index=False, name=None))
    note = "" if len(frame) <= max_rows else f"first {max_rows} of {len(frame):,} rows; all of them in {whole}"
    return Table(caption, tuple(str(c) for c in frame.columns), rows, note)


def thinned(frame, limit=MAX_FIGURE_POINTS):
    """At most ``limit`` rows of ``frame``, evenly spread over it (all of them when it has no more)."""
    if len(frame) <= limit:
        return frame
    return frame.iloc[np.unique(np.linspace(0, len(frame) - 1, limit).astype(int))]


def shown_note(frame, limit=MAX_FIGURE_POINTS):
    """The caption's note on points left out of a scatter plot, or ""."""
    return "" if len(frame) <= limit else f" ({limit:,} of the {len(frame):,} points drawn, evenly spread)"

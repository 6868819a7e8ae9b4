"""What an upload did: header -> column with unit and factor, rows kept, calibration changes and their sources."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from collector_model.workbench.state import parameter_table


@dataclass(frozen=True)
class UploadReport:
    """The effect of one upload.

    Attributes
    ----------
    columns : pandas.DataFrame
        ``header, column, unit, factor``: which header became which canonical column, the unit it was
        read in (marked where the user chose it against the header) and the factor to the canonical unit (1 for none).
    rows_read, rows_kept : int
        Data rows of the file, and rows in use.
    dropped : tuple of str
        Why rows were left out (the readers refuse a bad row rather than drop it, so normally empty).
    parameters : pandas.DataFrame
        ``parameter, unit, old, new, changed, old_source, new_source`` of the calibration parameters;
        a source is ``measured``, ``reconstructed``, ``machine specification`` or ``override``.
    warnings : tuple of str
        Changes of the method or source behind a parameter (for example the Willans line moving from the
        field samples to the reconstructed full-load curve).
    """

    columns: pd.DataFrame
    rows_read: int
    rows_kept: int
    dropped: tuple
    parameters: pd.DataFrame
    warnings: tuple


def source_kind(provenance, overridden=False):
    """``override``, ``reconstructed``, ``machine specification`` or ``measured`` for a provenance text."""
    if overridden:
        return "override"
    text = str(provenance).lower()
    if "reconstructed" in text:
        return "reconstructed"
    if text.startswith("machine specification"):
        return "machine specification"
    return "measured"


def _method(provenance, sources):
    """A provenance text with the table names taken out, so that only a change of method or table kind shows."""
    text = str(provenance)
    for name in sorted({str(s) for s in sources if s}, key=len, reverse=True):
        text = text.replace(name, "<table>")
    return text


def upload_report(before, after, key):
    """Report of replacing table ``key`` of workbench ``before`` by the one in use in ``after``.

    Parameters
    ----------
    before, after : collector_model.workbench.state.Workbench
    key : str
        Dataset type uploaded (``field``, ``hydraulic`` ...).
    """
    frame = getattr(after.datasets, key)
    reading = frame.attrs.get("reading", {})
    columns = pd.DataFrame([{"header": r["header"], "column": c,
                             "unit": (r["unit"] or "(text)") + (" (chosen against the header)" if r.get("settled") else ""),
                             "factor": 1.0 if r["factor"] is None else float(r["factor"])}
                            for c, r in reading.items()], columns=["header", "column", "unit", "factor"])
    rows_read = int(frame.attrs.get("rows_read", len(frame)))
    dropped = () if rows_read == len(frame) else (f"{rows_read - len(frame)} row(s) left out by the reader",)
    old, new = parameter_table(before), parameter_table(after)
    sources = [*before.datasets.sources.values(), *after.datasets.sources.values()]
    rows, moved = [], {}
    for (_, o), (_, n) in zip(old.iterrows(), new.iterrows(), strict=True):
        old_kind = source_kind(o["provenance"], o["overridden"])
        new_kind = source_kind(n["provenance"], n["overridden"])
        rows.append({"parameter": n["parameter"], "unit": n["unit"], "old": o["value"], "new": n["value"],
                     "changed": not math.isclose(o["value"], n["value"], rel_tol=1e-9, abs_tol=1e-12),
                     "old_source": old_kind, "new_source": new_kind})
        if old_kind != new_kind or _method(o["provenance"], sources) != _method(n["provenance"], sources):
            change = (old_kind, o["provenance"], new_kind, n["provenance"])
            moved.setdefault(change, []).append(n["parameter"])
    warnings = tuple(f"{', '.join(names)}: source changed from {ok} ({op}) to {nk} ({np_})"
                     for (ok, op, nk, np_), names in moved.items())
    return UploadReport(columns, rows_read, len(frame), dropped, pd.DataFrame(rows), warnings)

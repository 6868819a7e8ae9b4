"""Three-way merge of workspace documents: a save refused because another session saved first, re-applied on top.

``base`` is the version the session started from, ``theirs`` the newer stored version and ``mine``
the session's pending document. A part changed on one side only takes that side's value; a part
changed on both sides to different values is a conflict, left to the user. The calibration (JSON
text in the document) is merged parameter by parameter, so that one tab overriding the hydraulic
efficiency and another the volumetric efficiency keep both; the list of overridden parameters is
merged as a set.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from collector_model.identify.calibration import Calibration

#: Paths of lists merged as sets (additions and removals of both sides kept).
SET_LISTS = {("calibration", "json", "overridden")}
_MISSING = object()


@dataclass(frozen=True)
class Conflict:
    """A part of the document both sides changed, to different values."""

    path: tuple
    theirs: object
    mine: object

    @property
    def name(self):
        return ".".join(str(p) for p in self.path if p != "json")

    def describe(self):
        return f"{self.name} (stored {_short(self.theirs)}, this change {_short(self.mine)})"


def _short(value):
    text = "none" if value is _MISSING or value is None else json.dumps(value) if not isinstance(value, str) else value
    return text if len(text) <= 40 else text[:37] + "..."


def _expanded(doc):
    """The document with its calibration JSON parsed (merged by parameter)."""
    cal = doc.get("calibration")
    if isinstance(cal, dict) and isinstance(cal.get("json"), str):
        doc = {**doc, "calibration": {**cal, "json": json.loads(cal["json"])}}
    return doc


def _collapsed(doc):
    cal = doc.get("calibration")
    if isinstance(cal, dict) and isinstance(cal.get("json"), dict):  # written as the calibration writes itself
        doc = {**doc, "calibration": {**cal, "json": Calibration.from_dict(cal["json"]).to_json()}}
    return doc


def _merge_set(base, theirs, mine):
    kept = [x for x in theirs if x in mine or x not in base]
    return kept + [x for x in mine if x not in base and x not in kept]


def _merge(base, theirs, mine, path, conflicts, keep_mine):
    if theirs == mine or mine == base:
        return theirs
    if theirs == base:
        return mine
    if all(isinstance(v, dict) for v in (base, theirs, mine)):
        out = {}
        for key in [*theirs, *(k for k in mine if k not in theirs)]:
            value = _merge(base.get(key, _MISSING), theirs.get(key, _MISSING), mine.get(key, _MISSING),
                           (*path, key), conflicts, keep_mine)
            if value is not _MISSING:
                out[key] = value
        return out
    if path in SET_LISTS and all(isinstance(v, list) for v in (base, theirs, mine)):
        return _merge_set(base, theirs, mine)
    conflicts.append(Conflict(path, theirs, mine))
    return mine if keep_mine else theirs


def merge_documents(base, theirs, mine, keep_mine=False):
    """``(merged document, [Conflict])``: ``mine``'s changes from ``base`` applied on ``theirs``.

    Where both changed a part differently the stored value (``theirs``) is kept, or with ``keep_mine``
    the session's. Raises InputError when the merged calibration is not a valid one.
    """
    conflicts = []
    merged = _merge(_expanded(base), _expanded(theirs), _expanded(mine), (), conflicts, keep_mine)
    return _collapsed(merged), conflicts


__all__ = ["Conflict", "merge_documents"]

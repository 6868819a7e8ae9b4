"""Three-way merge of workspace documents: a save refused because another session saved first, re-applied on top.

``base`` is the version the session started from, ``theirs`` the newer stored version and ``mine``
the session's pending document. A part changed on one side only takes that side's value; a part
changed on both sides to different values is a conflict, left to the user. The calibration (JSON
text in the document) is merged parameter by parameter, so that one tab overriding the hydraulic
efficiency and another the volumetric efficiency keep both; the list of overridden parameters is
merged as a set. A recalibration (any change of an identified value, not a value set by hand) on
both sides is one conflict: the values of two fits are never mixed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

from collector_model.identify.calibration import OVERRIDABLE, Calibration

#: Paths of lists merged as sets (additions and removals of both sides kept).
SET_LISTS = {("calibration", "json", "overridden")}
#: Parts taken whole from one side: a table is one file read one way (its digest, or an upload's digest with the
#: column map, units and density it was read with), never a mix of two readings.
WHOLE_PARTS = ("tables",)
_MISSING = object()


def _override_path(name):
    if name == "hst_correction_factor":
        return ("hst", "correction_factor")
    if name.startswith("no_load_"):
        return ("willans", "no_load", name.removeprefix("no_load_"))
    return (name,)


#: Parts of the calibration JSON a hand-set override changes (everything else changes only by recalibrating).
OVERRIDE_PATHS = {("overridden",), *(_override_path(n) for n in OVERRIDABLE), *(("provenance", n) for n in OVERRIDABLE)}


@dataclass(frozen=True)
class Conflict:
    """A part of the document both sides changed, to different values."""

    path: tuple
    theirs: object
    mine: object
    text: str = ""

    @property
    def name(self):
        return ".".join(str(p) for p in self.path if p != "json")

    def describe(self):
        return self.text or f"{self.name} (stored {_short(self.theirs)}, this change {_short(self.mine)})"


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
    if all(isinstance(v, dict) for v in (base, theirs, mine)) and not (len(path) == 2 and path[0] in WHOLE_PARTS):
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


def _changed_leaves(old, new, path=()):
    if isinstance(old, dict) and isinstance(new, dict):
        for key in {*old, *new}:
            yield from _changed_leaves(old.get(key, _MISSING), new.get(key, _MISSING), (*path, key))
    elif old != new:
        yield path


def _recalibrated(base, side):
    return any(p not in OVERRIDE_PATHS for p in _changed_leaves(base, side))


def merge_documents(base, theirs, mine, keep_mine=False, asserted=()):
    """``(merged document, [Conflict])``: ``mine``'s changes from ``base`` applied on ``theirs``.

    Where both changed a part differently the stored value (``theirs``) is kept, or with ``keep_mine``
    the session's. ``asserted`` names top-level parts ``mine`` sets whether or not they differ from
    ``base`` (a command's explicit options): changed on the other side, they conflict too. Raises
    InputError when the merged calibration is not a valid one.
    """
    conflicts = []
    base, theirs, mine = _expanded(base), _expanded(theirs), _expanded(mine)
    for key in asserted:
        if mine.get(key) == base.get(key) != theirs.get(key):
            conflicts.append(Conflict((key,), theirs.get(key), mine.get(key),
                                      f"{key} (changed elsewhere; this change sets the values it started from)"))
            if keep_mine:
                theirs = {**theirs, key: mine[key]}
    cal = [d.get("calibration", {}).get("json") for d in (base, theirs, mine)]
    if (all(isinstance(c, dict) for c in cal) and cal[1] != cal[2]
            and _recalibrated(cal[0], cal[1]) and _recalibrated(cal[0], cal[2])):
        conflicts.append(Conflict(("calibration",), cal[1], cal[2], "the calibration (both recalibrated it)"))
        winner = mine if keep_mine else theirs
        base = {**base, "calibration": winner["calibration"]}  # settled: the generic merge takes the winner's
        theirs, mine = {**theirs, "calibration": winner["calibration"]}, {**mine, "calibration": winner["calibration"]}
    merged = _merge(base, theirs, mine, (), conflicts, keep_mine)
    return _collapsed(merged), conflicts


__all__ = ["Conflict", "merge_documents"]

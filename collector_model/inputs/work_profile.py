"""Work profiles: the share of working time spent at each travel speed.

A profile is read from a CSV with ``travel_speed_m_per_s`` and ``time_share`` (any non-negative
weights; they are normalised to sum to 1), or from a table with ``duration_s`` instead: a duty
cycle's segments or a field log's summary (one row per steady window). Rows at standstill in a duty
cycle or log summary are left out (they cover no area), with a note.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.data_dir import EXAMPLE_PROFILE
from collector_model.errors import InputError
from collector_model.inputs import datasets

PROFILE_COLUMNS = ("travel_speed_m_per_s", "time_share")


@dataclass(frozen=True, eq=False)
class WorkProfile:
    """Travel speeds [m/s] with the share of working time at each [-] (shares sum to 1).

    Attributes
    ----------
    travel_speed_m_per_s, time_share : ndarray
    source : str
        Where the profile comes from.
    notes : tuple of str
        What was left out when it was read.
    """

    travel_speed_m_per_s: np.ndarray
    time_share: np.ndarray
    source: str = ""
    notes: tuple = ()

    def to_frame(self):
        return pd.DataFrame({"travel_speed_m_per_s": self.travel_speed_m_per_s, "time_share": self.time_share})


def _numbers(frame, column, name, row_offset=0):
    values = pd.to_numeric(frame[column], errors="coerce").to_numpy(float)
    bad = ~np.isfinite(values) | (values < 0)
    if bad.any():
        raise InputError("not a non-negative number", file=name, column=column,
                         row=(np.flatnonzero(bad) + 1 + row_offset).tolist(), expected=f"{column} >= 0")
    return values


def work_profile(frame, name="profile", drop_standstill=False):
    """A WorkProfile from a table with ``travel_speed_m_per_s`` and ``time_share`` or ``duration_s``.

    Parameters
    ----------
    frame : pandas.DataFrame
        Headers are matched case-insensitively with units reduced (``Travel speed (m/s)`` matches).
    name : str
        File or table name for messages.
    drop_standstill : bool, default False
        Leave out rows at zero travel speed (with a note) instead of refusing them; always so for
        ``duration_s`` tables, whose standstill time covers no area.
    """
    columns = {datasets.normalise_header(c): c for c in frame.columns}
    aliases = {"travel_speed_m_per_s": ("travel_speed_m_per_s", "travel_speed_m_s"), "time_share": ("time_share",),
               "duration_s": ("duration_s",)}
    found = {k: next((columns[a] for a in names if a in columns), None) for k, names in aliases.items()}
    weight = found["time_share"] or found["duration_s"]
    if found["travel_speed_m_per_s"] is None or weight is None:
        raise InputError("a work profile needs travel_speed_m_per_s and time_share (or duration_s) columns", file=name,
                         expected="columns travel_speed_m_per_s, time_share")
    if frame.empty:
        raise InputError("the work profile has no rows", file=name, expected="one row per travel speed")
    speed = _numbers(frame, found["travel_speed_m_per_s"], name)
    share = _numbers(frame, weight, name)
    with np.errstate(over="ignore"):
        total = share.sum()
    if not np.isfinite(total):  # normalising would give 0 or NaN shares
        rows = np.flatnonzero(share > np.finfo(float).max / share.size) + 1
        raise InputError(f"the {weight} values add up beyond the largest number ({share.max():.3g} is too large)",
                         file=name, column=weight, row=rows.tolist(),
                         expected=f"{weight} values whose sum is a finite number (shares, weights or seconds)")
    notes = []
    standstill = speed <= 0
    if standstill.any():
        if not (drop_standstill or found["time_share"] is None):
            raise InputError("travel speed 0 covers no area", file=name, column="travel_speed_m_per_s",
                             row=(np.flatnonzero(standstill) + 1).tolist(), expected="travel speeds above 0 m/s")
        notes.append(f"{int(standstill.sum())} row(s) at standstill left out (they cover no area)")
        speed, share = speed[~standstill], share[~standstill]
    if speed.size == 0 or not share.sum() > 0:
        raise InputError("the work profile has no working time at a travel speed above 0", file=name,
                         column=weight, expected="some time at travel speeds above 0 m/s")
    keep = share > 0
    return WorkProfile(speed[keep], share[keep] / share.sum(), name, tuple(notes))


def read_work_profile(source=EXAMPLE_PROFILE, name=None):
    """Read a work profile CSV (path, bytes or file object); see :func:`work_profile`."""
    frame, _header = datasets.read_csv_text(source, name)
    return work_profile(frame, name or Path(str(getattr(source, "name", source))).name)


def default_min_flow_l_per_min(field_tests):
    """Lowest pump flow of the field conditions [L/min]: the least the conveyors are known to have worked at."""
    flow = pd.to_numeric(field_tests["pump_flow_l_per_min"], errors="coerce").to_numpy(float)
    return float(np.nanmin(flow))

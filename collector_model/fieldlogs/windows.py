"""Steady-window detection: stretches of steady engine and travel speed, settling transients removed."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import ndimage


def _window_range(x, size):
    return ndimage.maximum_filter1d(x, size, mode="nearest") - ndimage.minimum_filter1d(x, size, mode="nearest")


def window_name(number, label=""):
    """The one name of a steady window everywhere it is shown: ``"W2"``, or ``"W2 (S2-2)"`` with the log's label."""
    label = "" if label is None or (isinstance(label, float) and np.isnan(label)) else str(label).strip()
    return f"W{int(number)}" + (f" ({label})" if label else "")


def find_steady_windows(filtered, settings=None):
    """Stretches where engine speed and travel speed stay steady long enough, settling excluded.

    1. A candidate is every stretch of ``L`` samples (``min_duration_s``) over which the smoothed
       engine speed stays within +/- ``engine_speed_tolerance_rpm`` (max - min <= 2 x tolerance),
       the smoothed travel speed within +/- ``travel_speed_tolerance_m_per_s`` and above
       ``min_travel_speed_m_per_s``, with no sample next to a time gap. Overlapping candidates
       are joined.
    2. Settling is removed: around the settled value (median of the middle half) a band of
       +/- max(``settle_*``, 4 standard deviations of the middle half) is drawn for engine and
       travel speed; the window starts after the last departure from the band in its first half
       (the tail of the load-induced dip) and ends before the first departure in its second
       half. Departures shorter than ``settle_persistence_s`` are ignored. Then
       ``edge_guard_s`` is cut off both ends.
    3. Windows shorter than ``min_duration_s`` after that are dropped (with a note).

    Parameters
    ----------
    filtered : FilteredLog
        From :func:`filter_log`.
    settings : LogSettings, optional
        Tolerances and durations; the filter's settings when omitted.

    Returns
    -------
    pandas.DataFrame
        One row per window: ``window`` (1-based), ``start_index``, ``end_index`` (exclusive, into
        the filtered data), ``start_s``, ``end_s`` (times of the first and last sample),
        ``duration_s``, ``n_samples``, ``start_row``, ``end_row`` (1-based data rows in the file).
        ``attrs["notes"]`` lists dropped stretches.
    """
    s = settings or filtered.settings
    d = filtered.data
    rate = filtered.log.sampling_rate_hz
    t = d["time_s"].to_numpy()
    n_e = d["engine_speed_rpm"].to_numpy()
    v = d["travel_speed_m_per_s"].to_numpy() if "travel_speed_m_per_s" in d else None
    n = t.size
    size = max(3, int(np.ceil(s.min_duration_s * rate)) + 1)
    size += 1 - size % 2
    h = size // 2
    notes = []
    cols = ["window", "start_index", "end_index", "start_s", "end_s", "duration_s", "n_samples", "start_row", "end_row"]
    if n < size:
        notes.append(f"the log ({n / rate:.1f} s) is shorter than min_duration_s = {s.min_duration_s:g} s")
        empty = pd.DataFrame({c: pd.Series(dtype=float if c.endswith("_s") else int) for c in cols})
        empty.attrs["notes"] = notes
        return empty
    ok = _window_range(n_e, size) <= 2 * s.engine_speed_tolerance_rpm
    if v is not None:
        ok &= _window_range(v, size) <= 2 * s.travel_speed_tolerance_m_per_s
        if s.min_travel_speed_m_per_s is not None:
            ok &= ndimage.minimum_filter1d(v, size, mode="nearest") >= s.min_travel_speed_m_per_s
    if filtered.unusable.any():
        bad = np.concatenate(([0], np.cumsum(filtered.unusable)))
        lo, hi = np.clip(np.arange(n) - h, 0, n), np.clip(np.arange(n) + h + 1, 0, n)
        ok &= (bad[hi] - bad[lo]) == 0
    ok[:h] = False
    ok[n - h:] = False
    centres = np.flatnonzero(ok)
    marks = np.zeros(n + 1, dtype=np.int64)
    np.add.at(marks, centres - h, 1)
    np.add.at(marks, centres + h + 1, -1)
    covered = np.cumsum(marks)[:n] > 0
    edges = np.diff(np.concatenate(([0], covered.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    kept = []
    persist = max(1, int(round(s.settle_persistence_s * rate)))
    guard = int(round(s.edge_guard_s * rate))
    for a, b in zip(starts, ends, strict=True):  # loop over candidate windows, not samples
        a2, b2 = _trim_settling(a, b, n_e, v, s, persist)
        a2, b2 = a2 + guard, b2 - guard
        span = float(t[b2 - 1] - t[a2]) if b2 - a2 >= 2 else 0.0
        if span < s.min_duration_s - 0.5 / rate:
            notes.append(f"steady stretch {t[a]:.1f}-{t[b - 1]:.1f} s dropped: {span:.1f} s left after settling, "
                         f"shorter than min_duration_s = {s.min_duration_s:g} s")
            continue
        kept.append((a2, b2))
    idx = np.array(kept, dtype=np.int64).reshape(-1, 2)
    rows = filtered.log.rows
    out = pd.DataFrame({
        "window": np.arange(1, len(idx) + 1), "start_index": idx[:, 0], "end_index": idx[:, 1],
        "start_s": t[idx[:, 0]], "end_s": t[idx[:, 1] - 1], "duration_s": t[idx[:, 1] - 1] - t[idx[:, 0]],
        "n_samples": idx[:, 1] - idx[:, 0], "start_row": rows[idx[:, 0]], "end_row": rows[idx[:, 1] - 1],
    })
    out.attrs["notes"] = notes
    return out


def _drop_short_runs(mask, min_len):
    """``mask`` without its runs of True shorter than ``min_len``, except runs touching either end."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = (ends - starts >= min_len) | (starts == 0) | (ends == mask.size)
    marks = np.zeros(mask.size + 1, dtype=np.int64)
    np.add.at(marks, starts[keep], 1)
    np.add.at(marks, ends[keep], -1)
    return np.cumsum(marks)[:-1] > 0


def _trim_settling(a, b, n_e, v, s, persist):
    """Window ``[a, b)`` without its settling tail and its end transient (see :func:`find_steady_windows`)."""
    q = (b - a) // 4
    mid = slice(a + q, b - q) if b - a >= 8 else slice(a, b)
    centre = (a + b) // 2
    start, end = a, b
    for x, band_min in ((n_e, s.settle_engine_speed_rpm), (v, s.settle_travel_speed_m_per_s)):
        if x is None:
            continue
        ref = np.median(x[mid])
        band = max(band_min, 4.0 * float(np.std(x[mid])))
        outside = np.abs(x[a:b] - ref) > band
        if persist > 1 and outside.any():
            outside = _drop_short_runs(outside, persist)
        first_half, second_half = outside[:centre - a], outside[centre - a:]
        if first_half.any():
            start = max(start, a + int(np.flatnonzero(first_half)[-1]) + 1)
        if second_half.any():
            end = min(end, centre + int(np.argmax(second_half)))
    return start, end

"""Steady-window detection on hand-built signals, with start and end indices worked out by hand.

Every signal is sampled at FS = 10 Hz with smoothing switched off, so the detector sees the samples
as written. With ``min_duration_s = 2`` the candidate stretch is ``SIZE = ceil(2 x 10) + 1 = 21``
samples (odd), half-width ``H = 10``; the edge guard of 0.5 s is ``GUARD = 5`` samples. The rules
(``find_steady_windows`` docstring) applied by hand:

* a centre ``i`` is steady when the samples ``[i - H, i + H]`` have max - min <= 2 x tolerance;
  a candidate is the union of those stretches;
* settling: the band is max(settle_*, 4 x std of the middle half ``[a + q, b - q)``, ``q = (b - a) // 4``)
  around the middle half's median; the window starts after the last departure in the first half
  and ends at the first departure in the second half (centre ``(a + b) // 2``); departures shorter
  than ``settle_persistence_s`` are ignored unless they touch an end;
* GUARD samples come off both ends; a window whose first-to-last-sample span is shorter than
  ``min_duration_s - 0.5 / FS`` is dropped with a note.

Outside the plateaus the signals alternate by +/-100 rpm (or +/-0.2 m/s) from sample to sample,
which is never steady.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from collector_model import fieldlogs

FS = 10.0
H = 10
GUARD = 5
N = 140
BASE = dict(speed_smoothing_s=0.0, travel_smoothing_s=0.0, min_duration_s=2.0)


def _unsteady(n, centre, amplitude):
    return centre + amplitude * (-1.0) ** np.arange(n)


def _filtered(engine, travel=None, time=None, **settings):
    n = len(engine)
    frame = {"time_s": np.arange(n) / FS if time is None else time, "engine_speed_rpm": engine}
    if travel is not None:
        frame["travel_speed_m_per_s"] = travel
    s = fieldlogs.LogSettings(**{**BASE, **settings})
    log = fieldlogs.read_log(pd.DataFrame(frame), name="hand.csv", settings=s)
    return fieldlogs.filter_log(log, s)


def _windows(engine, travel=None, time=None, **settings):
    w = fieldlogs.find_steady_windows(_filtered(engine, travel, time, **settings))
    return [(int(a), int(b)) for a, b in zip(w["start_index"], w["end_index"], strict=True)], w.attrs["notes"]


def _plateau(start, stop, value=2400.0, n=N):
    x = _unsteady(n, 2000.0, 100.0)
    x[start:stop] = value
    return x


def _travel(n=N):
    return np.full(n, 0.5)


def test_plateau_is_one_window_cut_by_the_edge_guard():
    # plateau [40, 100): steady centres 50..89, candidate [40, 100); nothing to settle; guard 5 each end
    w = fieldlogs.find_steady_windows(_filtered(_plateau(40, 100), _travel()))
    assert w[["window", "start_index", "end_index", "n_samples", "start_row", "end_row"]].values.tolist() == \
        [[1, 40 + GUARD, 100 - GUARD, 50, 46, 95]]
    assert w["start_s"].tolist() == pytest.approx([4.5]) and w["end_s"].tolist() == pytest.approx([9.4])
    assert w["duration_s"].tolist() == pytest.approx([4.9])
    assert w.attrs["notes"] == []


@pytest.mark.parametrize("guard_s,expected", [(0.0, (40, 100)), (0.5, (45, 95)), (1.0, (50, 90)), (1.04, (50, 90))])
def test_edge_guard_in_samples(guard_s, expected):
    # round(guard_s x 10) samples off each end
    assert _windows(_plateau(40, 100), _travel(), edge_guard_s=guard_s)[0] == [expected]


def _ramp_plateau(p0=40, p1=100, slope=10.0, n=N):
    """2400 rpm on [p0, p1), falling by ``slope`` rpm per sample away from it on both sides."""
    i = np.arange(n, dtype=float)
    return 2400.0 - slope * np.clip(p0 - i, 0, None) - slope * np.clip(i - (p1 - 1), 0, None)


@pytest.mark.parametrize("tol,k", [(30.0, 6), (15.0, 3), (60.0, 12), (35.0, 7)])
def test_ramp_of_known_slope_enters_the_window_as_far_as_the_tolerance_allows(tol, k):
    # A stretch reaching k samples into a 10 rpm/sample ramp spans 10 k rpm: steady while 10 k <= 2 tol,
    # so the candidate is [40 - k, 100 + k). A settling band of 200 rpm (wider than 10 k) trims nothing.
    assert k == int(2 * tol // 10)
    got, notes = _windows(_ramp_plateau(), _travel(), engine_speed_tolerance_rpm=tol, settle_engine_speed_rpm=200.0)
    assert got == [(40 - k + GUARD, 100 + k - GUARD)] and notes == []


def test_ramp_is_trimmed_where_it_leaves_the_settling_band():
    # Candidate [34, 106) (tolerance 30: k = 6). Middle half [52, 88) is flat: band = max(10, 0) = 10 rpm.
    # Ramp samples 2 or more away from the plateau are > 10 rpm off: the last in the first half is 38,
    # the first in the second half is 101, so settling leaves [39, 101), the guard [44, 96).
    assert _windows(_ramp_plateau(), _travel())[0] == [(39 + GUARD, 101 - GUARD)]


@pytest.mark.parametrize("length,guard_s,expected,dropped", [
    (20, 0.5, [], None),                    # shorter than 21 samples: no candidate, nothing to note
    (21, 0.0, [(40, 61)], None),            # exactly 21 samples: 2.0 s from first to last sample
    (21, 0.5, [], "4.0-6.0 s dropped: 1.0 s left"),   # guard leaves [45, 56): 1.0 s
    (30, 0.5, [], "4.0-6.9 s dropped: 1.9 s left"),   # guard leaves [45, 65): 1.9 s < 1.95 s
    (31, 0.5, [(45, 66)], None),            # guard leaves [45, 66): 2.0 s
])
def test_plateaus_just_shorter_and_just_longer_than_the_minimum_duration(length, guard_s, expected, dropped):
    got, notes = _windows(_plateau(40, 40 + length), _travel(), edge_guard_s=guard_s)
    assert got == expected
    if dropped is None:
        assert notes == []
    else:
        assert notes == [f"steady stretch {dropped} after settling, shorter than min_duration_s = 2 s"]


@pytest.mark.parametrize("amplitude,steady", [(29.9, True), (30.1, False), (14.9, True), (15.1, True)])
def test_engine_speed_just_inside_and_just_outside_the_tolerance(amplitude, steady):
    # +/- amplitude alternating: max - min = 2 amplitude against 2 x 30 rpm. The middle half's std is the
    # amplitude, so the settling band (4 x amplitude) trims nothing.
    engine = _plateau(40, 100)
    engine[40:100] += amplitude * (-1.0) ** np.arange(60)
    got, notes = _windows(engine, _travel())
    assert got == ([(45, 95)] if steady else []) and notes == []


@pytest.mark.parametrize("amplitude,steady", [(0.0299, True), (0.0301, False)])
def test_travel_speed_just_inside_and_just_outside_the_tolerance(amplitude, steady):
    travel = _unsteady(N, 0.5, 0.2)
    travel[40:100] = 0.5 + amplitude * (-1.0) ** np.arange(60)
    got, notes = _windows(np.full(N, 2400.0), travel)
    assert got == ([(45, 95)] if steady else []) and notes == []


@pytest.mark.parametrize("speed,steady", [(0.0299, False), (0.0301, True)])
def test_minimum_travel_speed(speed, steady):
    travel = _unsteady(N, 0.5, 0.2)
    travel[40:100] = speed
    assert _windows(np.full(N, 2400.0), travel)[0] == ([(45, 95)] if steady else [])


def _settling(tail=10, departure=0):
    """Plateau [40, 100): a +6 rpm tail on [40, 40 + tail), +/-1 rpm alternating after it, and a
    +6 rpm departure on [85, 85 + departure)."""
    engine = _plateau(40, 100)
    engine[40:100] += (-1.0) ** np.arange(60)
    engine[40:40 + tail] = 2406.0
    engine[85:85 + departure] = 2406.0
    return engine


@pytest.mark.parametrize("tail,departure,expected", [
    (10, 0, (50, 100)),   # the tail leaves the band: start after it
    (3, 0, (43, 100)),    # shorter than the persistence, but touching the start: still counts
    (10, 10, (50, 85)),   # a departure of exactly the persistence (10 samples) ends the window
    (10, 9, (50, 100)),   # one sample shorter: ignored
])
def test_settling_band_of_four_standard_deviations(tail, departure, expected):
    # Candidate [40, 100) (everything within 7 rpm). Middle half [55, 85): 15 samples at -1 and 15 at +1
    # rpm, median 2400, std 1, band max(1, 4 x 1) = 4 rpm: the +6 rpm samples are outside it, the +/-1
    # ones inside. Centre 70. (A band of 8 std would keep the tail.) Guard 0.
    got, notes = _windows(_settling(tail, departure), _travel(), settle_engine_speed_rpm=1.0, edge_guard_s=0.0)
    assert got == [expected] and notes == []


def test_settling_band_minimum_applies_when_the_spread_is_small():
    # The same signal with the default 10 rpm minimum band: the +6 rpm tail is inside it, nothing is trimmed.
    assert _windows(_settling(10, 10), _travel(), edge_guard_s=0.0)[0] == [(40, 100)]


def test_no_window_spans_a_gap():
    # 1.1 s between samples 69 and 70 (median step 0.1 s): samples 69 and 70 are unusable, so steady
    # centres are 30..58 and 81..109 of the plateau [20, 120): candidates [20, 69) and [71, 120).
    time = np.arange(N) / FS
    time[70:] += 1.0
    f = _filtered(_plateau(20, 120), _travel(), time=time)
    assert f.log.gaps.tolist() == [70]
    assert np.flatnonzero(f.unusable).tolist() == [69, 70]
    w = fieldlogs.find_steady_windows(f)
    assert w[["window", "start_index", "end_index"]].values.tolist() == [[1, 25, 64], [2, 76, 115]]
    assert w["start_s"].tolist() == pytest.approx([2.5, 8.6]) and w["end_s"].tolist() == pytest.approx([6.3, 12.4])


@pytest.mark.parametrize("n,expected", [(20, None), (21, [(0, 21)])])
def test_short_log(n, expected):
    # 20 samples are fewer than the 21 a window needs: an empty table with a note. 21 samples: one window.
    w = fieldlogs.find_steady_windows(_filtered(np.full(n, 2400.0), np.full(n, 0.5), edge_guard_s=0.0))
    if expected is None:
        assert w.empty and w.attrs["notes"] == ["the log (2.0 s) is shorter than min_duration_s = 2 s"]
        assert list(w.columns) == ["window", "start_index", "end_index", "start_s", "end_s", "duration_s", "n_samples",
                                   "start_row", "end_row"]
    else:
        assert list(zip(w["start_index"], w["end_index"], strict=True)) == expected and w.attrs["notes"] == []


def test_window_standard_deviation_is_the_sample_standard_deviation(cal):
    # Window [45, 95): 50 samples of 2400 +/- 29.9 rpm alternating; mean 2400, sample std (n - 1 in the
    # denominator) 29.9 x sqrt(50 / 49).
    engine = _plateau(40, 100)
    engine[40:100] += 29.9 * (-1.0) ** np.arange(60)
    f = _filtered(engine, _travel())
    table = fieldlogs.summarize_windows(f, fieldlogs.find_steady_windows(f), calibration=cal)
    assert table["engine_speed_rpm"].tolist() == pytest.approx([2400.0], abs=1e-9)
    assert table["engine_speed_rpm_std"].tolist() == pytest.approx([29.9 * np.sqrt(50 / 49)], rel=1e-12)
    assert table["travel_speed_m_per_s_std"].tolist() == [0.0]


def test_engine_speed_alone_when_the_log_has_no_travel_speed():
    # no travel speed channel (nor sprocket speed to derive one): only the engine speed decides
    f = _filtered(_plateau(40, 100))
    assert "travel_speed_m_per_s" not in f.data
    w = fieldlogs.find_steady_windows(f)
    assert list(zip(w["start_index"], w["end_index"], strict=True)) == [(45, 95)]

"""Cached steps of the Logs page, and the server's warm-up of its first visit (not a page: underscore).

Every step is keyed on the file digest and plain values (the bytes and objects are not hashed). A step that has
to compute shows its progress while called in a page run (``_progress=True``); called by the warm-up
(``_progress=False``) it draws nothing, so its cache entry replays nothing either.
"""

from __future__ import annotations

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.inputs.datasets import DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.workbench import log_workbench as LW
from pages import _shared as S

NOT_IN_FILE = "(not in the file)"
AS_HEADER = "as in the header"
#: Points per trace the channels figure offers, and the one it starts at.
POINTS_CHOICES = (1000, 2000, 4000, 8000, 16000)
DEFAULT_POINTS = 2000
#: Averaging step of the duty cycle along a log at first [s].
DEFAULT_STEP_S = 1.0
#: Memory bound of each cache holding whole logs (pickled; a 1 M-sample log is about 0.1 GB read, 0.2 GB filtered).
BIG_CACHE = "2GiB"


def default_settings():
    """The detection settings and fuel density a session starts with: ``{field: value, "density": kg/L}``."""
    return {**LW.default_settings(), "density": DEFAULT_FUEL_DENSITY_KG_PER_L}


def automatic_choices(headers):
    """``{channel: header or NOT_IN_FILE}`` as matched automatically, before the user chooses."""
    auto_map, _units = LW.auto_mapping(headers)
    return {c: auto_map.get(c, NOT_IN_FILE) for c in LW.channels()}


def mapping_of(chosen):
    """``(column_map, units)`` of the choices of one log (columns and units chosen per channel)."""
    channels = LW.channels()
    column_map = {c: "" if chosen[c] == NOT_IN_FILE else chosen[c] for c in channels}
    units = {c: chosen[f"{c} unit"] for c in channels
             if column_map[c] and chosen.get(f"{c} unit", AS_HEADER) != AS_HEADER}
    return column_map, units


def log_key(file, column_map, units, settings, density, pitch):
    """What reading and filtering one log depend on (the key of :func:`cached_filtered` and the steps after it)."""
    return (file.digest, file.name, tuple(sorted(column_map.items())), tuple(sorted(units.items())),
            LW.settings_items(settings, "read"), LW.settings_items(settings, "filter"), float(density), float(pitch))


@st.cache_data(show_spinner=False, max_entries=8, max_size=BIG_CACHE)
def cached_read(digest, name, column_map, units, read_items, _data, _progress=True):
    """Parse and check one log (the slow step), with a progress bar driven by the reader."""
    bar = st.progress(0.0, f"Reading {S.safe(name)}") if _progress else None

    def progress(fraction, message):
        bar.progress(min(max(float(fraction), 0.0), 1.0), S.safe(message))

    try:
        log = LW.read(LW.LogFile(name, _data, digest), dict(column_map), dict(units),
                      LW.settings_from_values(dict(read_items)), progress if _progress else None)
    except InputError as exc:
        return LW.Outcome(error=str(exc))
    if _progress:
        bar.progress(1.0, f"Read {S.safe(name)}: {len(log.data)} samples")
    return LW.Outcome(log)


@st.cache_data(show_spinner=False, max_entries=8, max_size=BIG_CACHE)
def cached_filtered(digest, name, column_map, units, read_items, filter_items, density, pitch, _data, _progress=True):
    """Read (cached) and filter one log."""
    read = cached_read(digest, name, column_map, units, read_items, _data, _progress)
    if read.error:
        return read
    bar = st.progress(0.5, f"Filtering {S.safe(name)}: moving averages and Hampel filter") if _progress else None
    try:
        result = LW.filtered(read.value, LW.settings_from_values(dict(read_items + filter_items)), density, pitch)
    except InputError as exc:
        return LW.Outcome(error=str(exc))
    if _progress:
        bar.progress(1.0, f"Filtered {S.safe(name)}")
    return LW.Outcome(result)


# The steps below take the file bytes unhashed and reach the processed log through cached_filtered
# only when they miss: a rerun with nothing changed unpickles small results, never the signals.


@st.cache_data(show_spinner=False, max_entries=32)
def cached_info(key, _data, _progress=True):
    """Samples, sampling rate, duration and spikes of one processed log (or why it was refused)."""
    filtered = cached_filtered(*key, _data=_data, _progress=_progress)
    return filtered if filtered.error else LW.Outcome(LW.log_info(filtered.value))


@st.cache_data(show_spinner=False, max_entries=32)
def cached_summary(key, window_items, cal_json, _data, _calibration, _progress=True):
    """Steady windows of one processed log and their summary (no signals kept)."""
    filtered = cached_filtered(*key, _data=_data, _progress=_progress)
    if filtered.error:
        return filtered
    settings = LW.settings_from_values(dict(key[4] + key[5] + window_items))
    try:
        return LW.Outcome(LW.log_summary(filtered.value, settings, _calibration))
    except InputError as exc:
        return LW.Outcome(error=str(exc))


def figure_inputs(key, window_items, removed, max_points, synthetic, cal_json):
    """What the channels figure of a log depends on (``removed``: its window numbers left out), for
    :func:`log_figure` and :func:`pages._shared.kept_figure`."""
    return key, window_items, tuple(removed), int(max_points), bool(synthetic), cal_json


def log_figure(inputs, data, calibration, progress=True):
    """The channels figure of a log of :func:`figure_inputs` (kept by S.kept_figure, not in st.cache_data:
    unpickled, a figure is validated again on every run)."""
    key, window_items, removed, max_points, synthetic, cal_json = inputs
    filtered = cached_filtered(*key, _data=data, _progress=progress)
    windows = cached_summary(key, window_items, cal_json, _data=data, _calibration=calibration,
                             _progress=progress).value.windows[0]
    return plots.log_channels_figure(filtered.value, windows, removed=removed, max_points=max_points,
                                     synthetic=synthetic)


@st.cache_data(show_spinner=False, max_entries=16)
def cached_duty_cycle(key, cal_json, step_s, _data, _calibration, _progress=True):
    """The model evaluated along one processed log at block means over ``step_s`` [s] (or why it could not be)."""
    filtered = cached_filtered(*key, _data=_data, _progress=_progress)
    if filtered.error:
        return filtered
    try:
        return LW.Outcome(LW.duty_cycle(filtered.value, _calibration, step_s))
    except InputError as exc:
        return LW.Outcome(error=str(exc))


def warm_up_first_visit():
    """Fill the caches that the Logs page's first visit computes on the default workspace (the example logs, the
    default settings and columns, the first log plotted), by the very calls the page makes with its widgets' initial
    values, and build its channels figure (:func:`pages._shared.warm_figure`). The duty cycle along a log is computed
    once its box is opened (a few tens of milliseconds). Runs outside any script run: nothing is drawn."""
    wb = S.default_workbench()
    values = default_settings()
    density = values.pop("density")
    settings = LW.settings_from_values(values)
    window_items = LW.settings_items(settings, "windows")
    pitch = float(wb.calibration.sprocket_pitch_diameter_mm)
    loaded = []
    for file in LW.example_log_files():
        key = log_key(file, *mapping_of(automatic_choices(LW.header(file))), settings, density, pitch)
        info = cached_info(key, _data=file.data, _progress=False)
        summary = info if info.error else cached_summary(key, window_items, wb.calibration_json, _data=file.data,
                                                         _calibration=wb.calibration, _progress=False)
        if not summary.error:
            loaded.append((file, key))
    file, key = loaded[0]
    inputs = figure_inputs(key, window_items, (), DEFAULT_POINTS, file.synthetic, wb.calibration_json)
    S.warm_figure(lambda: log_figure(inputs, file.data, wb.calibration, progress=False), "log_channels", inputs, wb)

"""LogSettings: every adjustable parameter of log loading, filtering and steady-window detection, with its metadata.

Each field declares its label, unit, help, lower bound and processing stage once, in its
``dataclasses.field(metadata=...)``; :meth:`LogSettings.__post_init__` validates against those
bounds, the dashboard builds its setting widgets from them
(:data:`collector_model.workbench.log_workbench.SETTING_FIELDS`) and the class docstring's
attribute list is written from them.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

from collector_model.errors import InputError, is_finite_number

#: Processing stage that uses a setting: reading the file, filtering the signals, finding steady windows.
STAGES = ("read", "filter", "windows")


def _number(default, label, unit, stage, help, *, low=0.0, low_inclusive=False, optional=False):
    """A numeric setting: finite, above ``low`` (or at it when ``low_inclusive``); None allowed when ``optional``."""
    return field(default=default, metadata={"label": label, "unit": unit, "stage": stage, "help": help, "low": low,
                                            "low_inclusive": low_inclusive, "optional": optional})


def _choice(default, label, stage, help, choices):
    """A text setting taking one of ``choices`` (``{value: description}``)."""
    return field(default=default, metadata={"label": label, "unit": "", "stage": stage, "help": help,
                                            "choices": choices})


@dataclass(frozen=True)
class LogSettings:
    # The docstring is written from the field metadata below (see _attributes_doc).

    time_order: str = _choice("strict", "Time order", "read", "What to do with time stamps that go backwards.",
                              {"strict": "refuse time going backwards", "sort": "sort the rows by time (noted)"})
    on_gap: str = _choice("split", "On gap", "read", "What to do with a log that has gaps in time.",
                          {"split": "keep the log; no window spans a gap", "reject": "refuse logs with gaps"})
    gap_factor: float = _number(1.5, "Gap: a time step longer than", "median steps", "read",
                                "A time step longer than this many median steps is a gap: no steady window spans it.",
                                low=1.0)
    expected_sampling_rate_hz: float | None = _number(
        None, "Expected sampling rate (empty: not checked)", "Hz", "read",
        "When given, a log whose detected rate differs by more than the tolerance is refused.", optional=True)
    rate_tolerance: float = _number(0.02, "Sampling rate tolerance", "-", "read",
                                    "Relative tolerance on the expected sampling rate.")
    speed_smoothing_s: float = _number(0.5, "Engine and sprocket speed moving average", "s", "filter",
                                       "Centred moving-average window of engine and sprocket speeds (0: no smoothing).",
                                       low_inclusive=True)
    travel_smoothing_s: float = _number(1.0, "Travel speed moving average", "s", "filter",
                                        "Centred moving-average window of travel speed; smooths the GPS update steps "
                                        "(0: no smoothing).", low_inclusive=True)
    # Window and threshold measured on the synthetic logs at the sensor noise of article Table 3: precision
    # and recall above 0.99 on the injected cavitation spikes, no sample flagged in a log without spikes
    # (3 MADs over 0.1 s flags about 0.3 % of clean noise); tests/test_hampel_defaults.py holds them.
    hampel_window_s: float = _number(0.3, "Hampel window (fuel supply)", "s", "filter",
                                     "Full window of the Hampel filter on the fuel supply flow (91 samples at 300 Hz); "
                                     "spikes shorter than half of it are removed.")
    hampel_n_sigmas: float = _number(8.0, "Hampel threshold", "scaled MADs", "filter",
                                     "A sample further than this many scaled MADs from its rolling median is replaced "
                                     "by the median.")
    hampel_scale: float = _number(1.4826, "Hampel MAD scale", "-", "filter",
                                  "MAD-to-standard-deviation factor of the Hampel filter (1.4826 for Gaussian noise).")
    engine_speed_tolerance_rpm: float = _number(30.0, "Engine speed tolerance ±", "rpm", "windows",
                                                "Steady: the smoothed engine speed stays within ± this of its mid-range "
                                                "for the minimum duration.")
    travel_speed_tolerance_m_per_s: float = _number(0.03, "Travel speed tolerance ±", "m/s", "windows",
                                                    "Steady: the smoothed travel speed stays within ± this.")
    min_duration_s: float = _number(20.0, "Minimum window duration", "s", "windows",
                                    "Shortest steady window kept, after the settling transient is removed.")
    min_travel_speed_m_per_s: float | None = _number(
        0.03, "Minimum travel speed (0: keep stationary windows)", "m/s", "windows",
        "Windows must be moving at least this fast (stationary stretches are no field condition); "
        "0 or None keeps stationary windows.", low_inclusive=True, optional=True)
    settle_engine_speed_rpm: float = _number(10.0, "Settling band, engine speed ±", "rpm", "windows",
                                             "A window starts once the smoothed engine speed has entered, and stays in, "
                                             "± max(this, 4 standard deviations) around the window's settled (median) "
                                             "value, and ends where it first leaves it again.")
    settle_travel_speed_m_per_s: float = _number(0.01, "Settling band, travel speed ±", "m/s", "windows",
                                                 "The same band for travel speed.")
    settle_persistence_s: float = _number(1.0, "Settling: departures lasting at least", "s", "windows",
                                          "Only departures from the settling band lasting at least this long count; "
                                          "shorter ones are noise of the smoothed signal.")
    edge_guard_s: float = _number(0.5, "Edge guard trimmed off each end", "s", "windows",
                                  "Trimmed off both ends of a window after the settling band: a gradual change (the "
                                  "lever moved back at the end) crosses the band only some time after it began.",
                                  low_inclusive=True)

    def __post_init__(self):
        for f in fields(self):
            m, v = f.metadata, getattr(self, f.name)
            if "choices" in m:
                if v not in m["choices"]:
                    raise InputError(f"{f.name} = {v!r}", column=f.name,
                                     expected=" or ".join(f'"{c}"' for c in m["choices"]))
                continue
            if v is None and m["optional"]:
                continue
            low = m["low"]
            if not (is_finite_number(v) and (v >= low if m["low_inclusive"] else v > low)):
                raise InputError(f"log setting {f.name} = {v!r} is not allowed", column=f.name,
                                 expected=_bound_text(m))


def _bound_text(m):
    if m["low_inclusive"]:
        return f"a finite number >= {m['low']:g}"
    return "a positive finite number" if m["low"] == 0 else f"a finite number above {m['low']:g}"


def _attributes_doc(cls):
    """Numpydoc attribute list of a settings dataclass from its field metadata."""
    lines = []
    for f in fields(cls):
        m = f.metadata
        if "choices" in m:
            lines += [f"{f.name} : {{{', '.join(repr(c) for c in m['choices'])}}}, default {f.default!r}",
                      f"    {m['help']} " + "; ".join(f"``{c}``: {text}" for c, text in m["choices"].items()) + "."]
            continue
        kind = "float or None" if m["optional"] else "float"
        lines += [f"{f.name} : {kind}, default {f.default!r}",
                  f"    {m['help']} Must be {_bound_text(m)}{' or None' if m['optional'] else ''} [{m['unit']}]."]
    return "\n".join(lines)


LogSettings.__doc__ = ("Every adjustable parameter of log loading, filtering and steady-window detection.\n\n"
                       "Attributes\n----------\n" + _attributes_doc(LogSettings))

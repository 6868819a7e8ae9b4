"""LogSettings: every adjustable parameter of log loading, filtering and steady-window detection."""

from __future__ import annotations

from dataclasses import dataclass, fields

from collector_model.errors import InputError, is_finite_number


@dataclass(frozen=True)
class LogSettings:
    """Every adjustable parameter of log loading, filtering and steady-window detection.

    Attributes
    ----------
    time_order : {"strict", "sort"}
        ``strict`` rejects time stamps that go backwards; ``sort`` sorts rows by time (note).
    on_gap : {"split", "reject"}
        ``split`` keeps a log with gaps (no window spans one); ``reject`` raises.
    gap_factor : float, default 1.5
        A time step longer than this many median steps is a gap [-].
    expected_sampling_rate_hz : float or None
        When given, a log whose detected rate differs by more than ``rate_tolerance`` is rejected [Hz].
    rate_tolerance : float, default 0.02
        Relative tolerance on ``expected_sampling_rate_hz`` [-].
    speed_smoothing_s : float, default 0.5
        Centred moving-average window of engine and sprocket speeds [s].
    travel_smoothing_s : float, default 1.0
        Centred moving-average window of travel speed; smooths the GPS update steps [s].
    hampel_window_s : float, default 0.1
        Full window of the Hampel filter on the fuel supply flow [s] (31 samples at 300 Hz);
        spikes shorter than half of it are removed.
    hampel_n_sigmas : float, default 3.0
        Hampel threshold in scaled MADs [-].
    hampel_scale : float, default 1.4826
        MAD-to-standard-deviation factor of the Hampel filter (Gaussian consistency) [-].
    engine_speed_tolerance_rpm : float, default 30
        Steady: smoothed engine speed stays within +/- this of its mid-range for ``min_duration_s`` [rpm].
    travel_speed_tolerance_m_per_s : float, default 0.03
        Steady: smoothed travel speed stays within +/- this [m/s].
    min_duration_s : float, default 20
        Shortest steady window kept, after the settling transient is removed [s].
    min_travel_speed_m_per_s : float or None, default 0.03
        Windows must be moving at least this fast (stationary stretches are no field
        condition); None keeps stationary windows [m/s].
    settle_engine_speed_rpm : float, default 10
        Settling band: a window starts once the smoothed engine speed has entered, and stays in,
        +/- max(this, 4 standard deviations) around the window's settled (median) value, and ends
        where it first leaves it again [rpm].
    settle_travel_speed_m_per_s : float, default 0.01
        The same band for travel speed [m/s].
    settle_persistence_s : float, default 1.0
        Only departures from the settling band lasting at least this long count (shorter ones
        are noise of the smoothed signal) [s].
    edge_guard_s : float, default 0.5
        Trimmed off both ends of a window after the settling band: a gradual change (the lever
        moved back at the end) crosses the band only some time after it began [s].
    """

    time_order: str = "strict"
    on_gap: str = "split"
    gap_factor: float = 1.5
    expected_sampling_rate_hz: float | None = None
    rate_tolerance: float = 0.02
    speed_smoothing_s: float = 0.5
    travel_smoothing_s: float = 1.0
    hampel_window_s: float = 0.1
    hampel_n_sigmas: float = 3.0
    hampel_scale: float = 1.4826
    engine_speed_tolerance_rpm: float = 30.0
    travel_speed_tolerance_m_per_s: float = 0.03
    min_duration_s: float = 20.0
    min_travel_speed_m_per_s: float | None = 0.03
    settle_engine_speed_rpm: float = 10.0
    settle_travel_speed_m_per_s: float = 0.01
    settle_persistence_s: float = 1.0
    edge_guard_s: float = 0.5

    def __post_init__(self):
        if self.time_order not in ("strict", "sort"):
            raise InputError(f"time_order = {self.time_order!r}", column="time_order", expected='"strict" or "sort"')
        if self.on_gap not in ("split", "reject"):
            raise InputError(f"on_gap = {self.on_gap!r}", column="on_gap", expected='"split" or "reject"')
        for f in fields(self):
            if f.name in ("time_order", "on_gap"):
                continue
            v = getattr(self, f.name)
            if v is None and f.name in ("expected_sampling_rate_hz", "min_travel_speed_m_per_s"):
                continue
            ok = is_finite_number(v)
            ok = ok and (v >= 0 if f.name in ("speed_smoothing_s", "travel_smoothing_s", "min_travel_speed_m_per_s",
                                              "edge_guard_s") else v > 0)
            if f.name == "gap_factor":
                ok = ok and v > 1
            if not ok:
                raise InputError(f"log setting {f.name} = {v!r} is not allowed", column=f.name,
                                 expected="a positive finite number" + (" above 1" if f.name == "gap_factor" else ""))

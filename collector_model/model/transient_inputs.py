"""Inputs of the dynamic model in time: base loads, events (stone jam, soil torque, lever, travel speed), logs.

A :class:`LoadProgram` gives, at any time, the lever setting [rpm], the HST displacement [-], the pressure the
conveyors ask for [bar] and the total sprocket torque [N m], each an array of the runs' shape: every field and
every event value may be an array, and they broadcast (a stall map is one program over a grid of runs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from collector_model.errors import InputError, is_finite_number
from collector_model.model.driving import displacement_ratio_from_travel_speed
from collector_model.model.dynamics import fixed_point_settled, steady_engine_speed

#: Event kinds and what ``value`` means for each.
EVENT_KINDS = {
    "jam": "pressure to relief (value unused)",
    "soil_torque": "change of total sprocket torque [N m]",
    "lever": "lever setting [rpm]",
    "displacement": "HST displacement ratio [-]",
    "travel_speed": "travel speed [m/s] (HST displacement that gives it in steady state at the lever setting)",
}


@dataclass(frozen=True, eq=False)
class Event:
    """One change of the inputs: from ``start_s``, reached after ``ramp_s``, held for ``duration_s``, then undone.

    Attributes
    ----------
    kind : str
        One of :data:`EVENT_KINDS`.
    start_s : float or array_like
        [s]
    duration_s : float or array_like
        How long the change lasts from ``start_s`` [s]; ``inf`` keeps it.
    value : float or array_like
        See :data:`EVENT_KINDS`.
    ramp_s : float
        Linear ramp to the new value [s]; 0 is a step.
    """

    kind: str
    start_s: object = 0.0
    duration_s: object = np.inf
    value: object = 0.0
    ramp_s: float = 0.0

    def __post_init__(self):
        if self.kind not in EVENT_KINDS:
            raise InputError(f"unknown event kind {self.kind!r:.40}", column="kind", expected=", ".join(EVENT_KINDS))
        for name in ("start_s", "duration_s", "value"):
            v = np.asarray(getattr(self, name), dtype=float)
            if np.isnan(v).any() or (name != "duration_s" and not np.isfinite(v).all()):
                raise InputError(f"{self.kind} event {name} is not a number", column=name, expected="finite numbers")
            object.__setattr__(self, name, v)
        if np.any(self.start_s < 0) or np.any(self.duration_s <= 0):
            raise InputError(f"{self.kind} event starts before 0 s or lasts no time", column="duration_s",
                             expected="start_s >= 0 and duration_s > 0")
        if not (is_finite_number(self.ramp_s) and self.ramp_s >= 0):
            raise InputError(f"{self.kind} event ramp {self.ramp_s!r} s", column="ramp_s", expected="a number >= 0")

    def weight(self, t):
        """How far the change is applied at time ``t`` [s], 0 to 1 (shape of the event's arrays)."""
        after = t - self.start_s
        on = (after >= 0) & (after < self.duration_s)
        if self.ramp_s > 0:
            return np.where(on, np.clip(after / self.ramp_s, 0.0, 1.0), 0.0)
        return on.astype(float)

    def breakpoints(self):
        """Times at which the inputs change slope or jump [s] (for the adaptive integrator)."""
        ends = [self.start_s, self.start_s + self.ramp_s, self.start_s + self.duration_s]
        return np.unique(np.concatenate([np.ravel(e) for e in ends]))


@dataclass(frozen=True, eq=False)
class LoggedSeries:
    """Measured inputs replayed in time, interpolated linearly; any may be None (the program's base value).

    Attributes
    ----------
    time_s : ndarray, shape (m,)
        Strictly increasing [s].
    pump_pressure_bar, sprocket_torque_nm, displacement_ratio, set_engine_speed_rpm : ndarray or None
        Shape ``(m,)`` or ``(m, *runs)`` [bar], [N m], [-], [rpm].
    """

    time_s: np.ndarray
    pump_pressure_bar: np.ndarray | None = None
    sprocket_torque_nm: np.ndarray | None = None
    displacement_ratio: np.ndarray | None = None
    set_engine_speed_rpm: np.ndarray | None = None

    def __post_init__(self):
        t = np.asarray(self.time_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise InputError("a replayed series needs at least two strictly increasing times", column="time_s",
                             expected="increasing times [s]")
        object.__setattr__(self, "time_s", t)
        for name in ("pump_pressure_bar", "sprocket_torque_nm", "displacement_ratio", "set_engine_speed_rpm"):
            v = getattr(self, name)
            if v is None:
                continue
            v = np.asarray(v, dtype=float)
            if v.shape[:1] != t.shape:
                raise InputError(f"replayed {name} has {v.shape[:1]} samples for {t.size} times", column=name)
            bad = np.flatnonzero(~np.isfinite(v).reshape(t.size, -1).all(axis=1))
            if bad.size:
                raise InputError(f"replayed {name} is not a finite number", column=name, row=(bad[:5] + 1).tolist(),
                                 expected="finite numbers (fill or cut gaps first)")
            object.__setattr__(self, name, v)

    def at(self, name, t, ndim=0):
        """The series ``name`` at times ``t`` [s] (held at its ends): shape ``t.shape + (1,) * k + runs`` with
        ``k`` such that the runs axes are the last ``ndim``."""
        v = getattr(self, name)
        tt = self.time_s
        tf = np.ravel(np.asarray(t, dtype=float))
        i = np.clip(np.searchsorted(tt, tf, side="right") - 1, 0, tt.size - 2)
        w = np.clip((tf - tt[i]) / (tt[i + 1] - tt[i]), 0.0, 1.0).reshape((-1,) + (1,) * (v.ndim - 1))
        out = v[i] * (1.0 - w) + v[i + 1] * w
        return out.reshape(np.shape(t)[:np.ndim(t) - ndim] + (1,) * max(ndim - (v.ndim - 1), 0) + v.shape[1:])

    @property
    def runs_shape(self):
        shapes = [getattr(self, n).shape[1:] for n in ("pump_pressure_bar", "sprocket_torque_nm", "displacement_ratio",
                                                        "set_engine_speed_rpm") if getattr(self, n) is not None]
        return np.broadcast_shapes(*shapes) if shapes else ()


@dataclass(frozen=True, eq=False)
class LoadProgram:
    """Base inputs, events applied over them, and optionally a logged series in place of the base values.

    Attributes
    ----------
    set_engine_speed_rpm : float or array_like
        Lever setting [rpm].
    displacement_ratio : float or array_like
        HST displacement [-].
    pump_pressure_bar, sprocket_torque_nm : float or array_like or None
        Working pressure [bar] and total sprocket torque [N m]; None: the power train's.
    events : tuple of Event
        Applied in order (a later lever or displacement event overrides an earlier one while both act).
    series : LoggedSeries or None
    """

    set_engine_speed_rpm: object
    displacement_ratio: object
    pump_pressure_bar: object = None
    sprocket_torque_nm: object = None
    events: tuple = ()
    series: LoggedSeries | None = None

    def __post_init__(self):
        object.__setattr__(self, "events", tuple(self.events))
        for e in self.events:
            if not isinstance(e, Event):
                raise InputError(f"{e!r:.60} is not an event", expected="Event(kind, start_s, duration_s, value)")

    def resolved(self, train):
        """The program with pressure and torque defaulted from the power train and travel-speed events turned into
        displacement events (at the base lever setting)."""
        p = train.pump_pressure_bar if self.pump_pressure_bar is None else self.pump_pressure_bar
        tq = train.sprocket_torque_nm if self.sprocket_torque_nm is None else self.sprocket_torque_nm
        events = []
        for e in self.events:
            if e.kind == "travel_speed":
                # the displacement at which the machine, at rest on the droop, travels at the new speed
                # (beyond full displacement the load is taken at full displacement: the speed is out of reach)
                # (a contraction: settled in about ten steps, where the iteration stops)
                x = np.full(np.broadcast_shapes(np.shape(e.value), np.shape(self.set_engine_speed_rpm)), 0.5)
                n = None
                for _ in range(40):  # each rest point found from the last one, a few steps away
                    n = steady_engine_speed(self.set_engine_speed_rpm, p, tq, np.minimum(x, 1.0), train, iterations=20,
                                            start_rpm=n)
                    n = np.clip(n, 1.0, self.set_engine_speed_rpm)
                    x_new = displacement_ratio_from_travel_speed(e.value, n, train.max_travel_speed_m_per_s,
                                                                 train.reference_engine_speed_rpm)
                    done = fixed_point_settled(x_new, x)
                    x = x_new
                    if done:
                        break
                e = Event("displacement", e.start_s, e.duration_s, x, e.ramp_s)
            events.append(e)
        return LoadProgram(np.asarray(self.set_engine_speed_rpm, dtype=float),
                           np.asarray(self.displacement_ratio, dtype=float), np.asarray(p, dtype=float),
                           np.asarray(tq, dtype=float), tuple(events), self.series)

    @property
    def shape(self):
        """Shape of the runs: the broadcast of every base value, event array and series."""
        arrays = [self.set_engine_speed_rpm, self.displacement_ratio, self.pump_pressure_bar, self.sprocket_torque_nm]
        shapes = [np.shape(a) for a in arrays if a is not None]
        shapes += [np.shape(getattr(e, n)) for e in self.events for n in ("start_s", "duration_s", "value")]
        if self.series is not None:
            shapes.append(self.series.runs_shape)
        return np.broadcast_shapes(*shapes)

    def breakpoints(self):
        """Times at which an event makes the inputs jump or change slope [s]."""
        if not self.events:
            return np.array([])
        return np.unique(np.concatenate([e.breakpoints() for e in self.events]))

    def inputs(self, t):
        """``(set speed [rpm], displacement [-], pressure [bar], sprocket torque [N m])`` at time ``t`` [s] of a
        :meth:`resolved` program; a jam asks for infinite pressure, which the relief valve caps.

        ``t`` is a number (values of the runs' shape) or an array of times shaped ``(m,) + (1,) * ndim`` for
        runs of ``ndim`` axes (values shaped ``(m, *runs)``, broadcastable).
        """
        s = self.series
        ndim = len(self.shape)
        get = lambda name, base: base if s is None or getattr(s, name) is None else s.at(name, t, ndim)  # noqa: E731
        n_set = get("set_engine_speed_rpm", self.set_engine_speed_rpm)
        x = get("displacement_ratio", self.displacement_ratio)
        p = get("pump_pressure_bar", self.pump_pressure_bar)
        tq = get("sprocket_torque_nm", self.sprocket_torque_nm)
        for e in self.events:
            w = e.weight(t)
            if e.kind == "jam":
                p = np.where(w > 0, np.inf, p)
            elif e.kind == "soil_torque":
                tq = tq + w * e.value
            elif e.kind == "lever":
                n_set = n_set + w * (e.value - n_set)
            else:
                x = x + w * (e.value - x)
        return n_set, x, p, tq

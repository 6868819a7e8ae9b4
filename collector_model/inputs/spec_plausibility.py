"""Plausibility of a machine specification as a whole, and the checks of single values it shares with calibrations.

Bounds of single fields are declared in the parameter metadata (:mod:`collector_model.parameters`);
these checks add the relations between values that no single bound expresses. Each raises
:class:`~collector_model.errors.InputError` naming the key.
"""

from __future__ import annotations

import numpy as np

from collector_model.errors import InputError, is_finite_number
from collector_model.model import driving


def check_bounded(value, p, key, name):
    """Refuse ``value`` outside the bounds of its Parameter ``p`` (``key`` is named)."""
    if not p.accepts(value):
        raise InputError(f"'{key}' = {value!r} is implausible", file=name, column=key, expected=f"{p.expected} {p.unit}")


def check_positive(value, key, name, unit):
    """Refuse a ``value`` that is not a finite number above 0."""
    if not (is_finite_number(value) and value > 0):
        raise InputError(f"'{key}' = {value!r} must be positive", file=name, column=key, expected=f"a number > 0 {unit}")


def check_between(values, low, high, key, name, unit, low_inclusive=False):
    """Refuse ``values`` unless all are above ``low`` (or at it, when inclusive) and at most ``high``."""
    v = np.asarray(values, dtype=float)
    bad = ~((v >= low) if low_inclusive else (v > low)) | ~(v <= high)
    if np.any(bad):
        expected = f"{'>=' if low_inclusive else '>'} {low:.4g}" + (f" and <= {high:.4g}" if np.isfinite(high) else "")
        raise InputError(f"'{key}' reaches {v[bad][0]:.4g} {unit}", file=name, column=key, expected=expected)


def check_machine(spec, name=None):
    """Refuse a machine specification whose speeds contradict each other; returns ``spec`` when plausible.

    The idle, rated and maximum speeds (those given) must be ordered, with the reference speed of the travel
    speed between idle and maximum; the drive sprocket must turn slower than the engine at full displacement
    (a tiny sprocket would ask for thousands of sprocket revolutions per minute).
    """
    idle = spec.idle_speed_rpm if spec.idle_speed_rpm is not None else 0.0
    top = spec.max_speed_rpm if spec.max_speed_rpm is not None else np.inf
    if not idle < spec.rated_speed_rpm <= top:
        raise InputError(f"engine speeds idle {idle:g}, rated {spec.rated_speed_rpm:g}, maximum {top:g} rpm are not "
                         "in order", file=name, column="engine.rated_speed_rpm", expected="idle < rated <= maximum")
    # without an idle speed, a reference speed below a tenth of rated speed is no engine's working speed
    low = spec.idle_speed_rpm if spec.idle_speed_rpm is not None else 0.1 * spec.rated_speed_rpm
    if not low <= spec.reference_engine_speed_rpm <= top:
        raise InputError(f"reference engine speed {spec.reference_engine_speed_rpm:g} rpm lies outside "
                         f"{low:g}-{top:g} rpm", file=name, column="hst.reference_engine_speed_rpm",
                         expected="idle <= reference <= maximum speed")
    check_sprocket(spec, name, "driving_unit.sprocket_pitch_diameter_mm")
    return spec


def check_sprocket(machine, name, key):
    """The drive sprocket turns slower than the engine at full displacement and reference speed."""
    with np.errstate(all="ignore"):
        sprocket_rpm = float(driving.sprocket_speed_from_travel_speed(machine.max_travel_speed_m_per_s,
                                                                      machine.sprocket_pitch_diameter_mm))
    if not sprocket_rpm <= machine.reference_engine_speed_rpm:
        raise InputError(f"sprocket pitch diameter {machine.sprocket_pitch_diameter_mm:g} mm turns the sprocket at "
                         f"{sprocket_rpm:.4g} rpm at full displacement, faster than the engine", file=name, column=key,
                         expected="a sprocket turning slower than the engine (a diameter of some centimetres)")

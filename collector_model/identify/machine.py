"""Checks of a machine specification against its engine data and against the machine a calibration carries."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from collector_model.model import engine

#: Relative difference [-] above which a published rating and the full-load curve are said to disagree.
RATING_TOLERANCE = 0.05


def full_load_flags(machine, full_load_table, rel_tol=RATING_TOLERANCE):
    """Plain-language warnings where the specification's engine ratings disagree with the full-load curve.

    Parameters
    ----------
    machine : MachineSpec
    full_load_table : pandas.DataFrame
        Full-load curve with canonical columns (see :meth:`~collector_model.model.engine.FullLoadCurve.from_frame`).
    rel_tol : float, default 0.05
        Relative difference tolerated [-].

    Returns
    -------
    list of str
        Rated power at rated speed, maximum torque (and the speed where the curve has it) and the
        idle and maximum speeds against the curve's span; empty when they agree.
    """
    curve = engine.FullLoadCurve.from_frame(full_load_table)
    n = np.asarray(curve.engine_speed_rpm)
    flags = []
    if not curve.in_range(machine.rated_speed_rpm):
        flags.append(f"rated speed {machine.rated_speed_rpm:g} rpm lies outside the full-load curve "
                     f"({n[0]:g}-{n[-1]:g} rpm)")
    else:
        power = float(engine.full_load_power(machine.rated_speed_rpm, curve))
        if abs(power - machine.rated_power_kw) > rel_tol * machine.rated_power_kw:
            flags.append(f"rated power {machine.rated_power_kw:g} kW at {machine.rated_speed_rpm:g} rpm, but the "
                         f"full-load curve gives {power:.1f} kW there")
    if machine.max_torque_nm is not None:
        peak = int(np.argmax(curve.torque_nm))
        torque = float(curve.torque_nm[peak])
        if abs(torque - machine.max_torque_nm) > rel_tol * machine.max_torque_nm:
            flags.append(f"maximum torque {machine.max_torque_nm:g} N m, but the full-load curve peaks at "
                         f"{torque:.1f} N m ({n[peak]:g} rpm)")
    for name, label in (("idle_speed_rpm", "idle speed"), ("max_speed_rpm", "maximum speed")):
        value = getattr(machine, name)
        if value is not None and not curve.in_range(value):
            flags.append(f"{label} {value:g} rpm lies outside the full-load curve ({n[0]:g}-{n[-1]:g} rpm); "
                         "maps stop at the curve")
    return flags


def machine_mismatch(calibration, machine):
    """Text naming the constants in which ``machine`` differs from the calibration's, or None.

    None also when the calibration carries no machine (saved by an older version): nothing to compare.

    Parameters
    ----------
    calibration : Calibration
    machine : MachineSpec
        The data's machine.
    """
    theirs = getattr(calibration, "machine", None)
    if theirs is None or theirs == machine:
        return None
    diffs = [f"{f.name} {getattr(theirs, f.name)} vs {getattr(machine, f.name)}" for f in fields(machine)
             if getattr(theirs, f.name) != getattr(machine, f.name)]
    return ("the calibration was identified for another machine than the data's (calibration vs data: "
            + "; ".join(diffs) + ")")

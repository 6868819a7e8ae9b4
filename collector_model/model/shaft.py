"""Power and torque of a turning shaft: the one conversion every shaft of the model (crankshaft, sprockets) uses."""

from __future__ import annotations

import numpy as np

#: Angular speed of 1 rpm [rad/s].
RAD_PER_S_PER_RPM = 2 * np.pi / 60.0


def shaft_power(torque_nm, speed_rpm):
    """Power of a torque on a shaft, ``2 pi N T / 60000`` [kW].

    Parameters
    ----------
    torque_nm : array_like
        Torque on the shaft [N m].
    speed_rpm : array_like
        Shaft speed [rpm].
    """
    return np.asarray(torque_nm, dtype=float) * RAD_PER_S_PER_RPM * np.asarray(speed_rpm, dtype=float) / 1000.0


def shaft_torque(power_kw, speed_rpm):
    """Torque of a power on a shaft, ``60000 P / (2 pi N)`` [N m] (the inverse of :func:`shaft_power`).

    Parameters
    ----------
    power_kw : array_like
        Power through the shaft [kW].
    speed_rpm : array_like
        Shaft speed [rpm].
    """
    return 1000.0 * np.asarray(power_kw, dtype=float) / (RAD_PER_S_PER_RPM * np.asarray(speed_rpm, dtype=float))

"""The reconstructed HST reference curve: a shaped cubic through field efficiencies, divided by a given factor.

The HST manufacturer's reference curve (article Figure 10) is only an image. The embedded
``data/hst_reference_efficiency_reconstructed.csv`` is rebuilt from the field efficiencies
``P_d / (P_e - P_h / eta_h)`` of Table A1: a cubic with its peak at 70 % displacement and 2.5 %
less at 80 % (section 3.1.3), fitted by least squares, then **divided by the published correction
factor**. Calibration fits the factor back to the same points, so it returns that input (0.923),
and the scaled curve is a fit to the very points driving, engine and fuel validation compare
against. Cross-validation therefore rebuilds the curve from the training fields only.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pandas as pd
from scipy.linalg import null_space

from collector_model.errors import InputError
from collector_model.inputs.embedded import DATA_DIR
from collector_model.inputs.spec import MACHINE_SPEC_FILE

#: Displacement ratios of the rebuilt table [-].
RECONSTRUCTION_RATIOS = np.round(np.r_[np.arange(0.0, 0.80001, 0.05), 0.85, 0.9, 0.95, 1.0], 2)
#: Peak efficiency at this displacement ratio [-], and the share of the peak left at ``FALL_RATIO`` (section 3.1.3).
PEAK_RATIO, FALL_RATIO, FALL_SHARE = 0.7, 0.8, 0.975
#: Beyond ``FALL_RATIO`` the curve "gradually decreases": 2.5 % of the peak per 10 % of displacement [1/ratio].
TAIL_FALL_PER_RATIO = 0.25


def published_correction_factor(path=DATA_DIR / MACHINE_SPEC_FILE):
    """The article's HST correction factor [-], ``[hst] efficiency_correction_factor`` of the machine specification.

    Parameters
    ----------
    path : str or Path, optional
        The TOML file with the published HST correction factor [-]; the embedded one when omitted.
    """
    with open(path, "rb") as fh:
        return float(tomllib.load(fh)["hst"]["efficiency_correction_factor"])


def _cubic(v):
    v = np.asarray(v, dtype=float)
    return np.stack([np.ones_like(v), v, v**2, v**3], -1)


def _cubic_slope(v):
    v = np.asarray(v, dtype=float)
    return np.stack([0 * v, np.ones_like(v), 2 * v, 3 * v**2], -1)


def reconstruct_hst_reference(displacement_ratio, field_efficiency, correction_factor):
    """Rebuild the HST reference efficiency table from field efficiencies.

    Parameters
    ----------
    displacement_ratio : array_like
        Displacement ratio of each field condition [-].
    field_efficiency : array_like
        Its installed HST efficiency ``P_d / (P_e - P_h / eta_h)`` [-].
    correction_factor : float
        Factor the fitted cubic is divided by [-]: calibration on the same points returns it.

    Returns
    -------
    pandas.DataFrame
        ``displacement_ratio, efficiency`` at :data:`RECONSTRUCTION_RATIOS`, efficiencies rounded to
        4 decimals as in the shipped file.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.3, Figure 10. See docs/model.md.
    """
    x, y = np.asarray(displacement_ratio, dtype=float), np.asarray(field_efficiency, dtype=float)
    if x.size < 3 or np.unique(np.round(x, 3)).size < 3:
        raise InputError(f"cannot rebuild the HST reference curve from {x.size} field points",
                         column="travel_speed_m_per_s", expected="field points at three or more displacements")
    # Cubics with zero slope at the peak and FALL_SHARE of it at FALL_RATIO: a 2-dimensional family.
    shape = null_space(np.array([_cubic_slope(PEAK_RATIO), _cubic(FALL_RATIO) - FALL_SHARE * _cubic(PEAK_RATIO)]))
    w, *_ = np.linalg.lstsq(_cubic(x) @ shape, y, rcond=None)
    cubic = shape @ w
    ref = _cubic(RECONSTRUCTION_RATIOS) @ cubic / correction_factor
    peak = _cubic(PEAK_RATIO) @ cubic / correction_factor
    tail = RECONSTRUCTION_RATIOS > FALL_RATIO
    ref[tail] = peak * (FALL_SHARE - TAIL_FALL_PER_RATIO * (RECONSTRUCTION_RATIOS[tail] - FALL_RATIO))
    return pd.DataFrame({"displacement_ratio": RECONSTRUCTION_RATIOS, "efficiency": np.round(ref, 4)})


__all__ = ["published_correction_factor", "reconstruct_hst_reference"]

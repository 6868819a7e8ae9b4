"""Engine model: the Willans line of a mechanically governed diesel and its full-load curve.

The Willans line (article Eq. 3) is ``fuel = Q_a(N) + B(N) * P_e``: an installed no-load fuel
rate ``Q_a`` (linear in engine speed) plus a speed-dependent slope ``B`` times net engine power.
Polynomials in engine speed are written in ``N / 1000 rpm`` (krpm) to keep fits well conditioned.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import PchipInterpolator

from collector_model.errors import InputError
from collector_model.metrics import UndefinedEqual, fit_metrics
from collector_model.model.fitting import fitted, least_squares, polynomial_fit
from collector_model.model.shaft import shaft_power, shaft_torque

#: Lower heating value of diesel fuel [MJ/kg] used for the implied efficiency of a Willans slope.
DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG = 42.7
#: Willans slopes outside this band [kg/kWh] imply an implausible marginal engine efficiency.
PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH = (0.17, 0.32)


def _krpm(engine_speed_rpm):
    return np.asarray(engine_speed_rpm, dtype=float) / 1000.0


def _polyval(coeffs, x):
    """Evaluate an ascending-order polynomial (Horner), broadcasting over ``x``."""
    out = np.zeros_like(x) + coeffs[-1]
    for c in coeffs[-2::-1]:
        out = out * x + c
    return out


def _require_spread(engine_speed_rpm, what, min_levels):
    levels = np.unique(np.round(np.asarray(engine_speed_rpm, dtype=float), 0))
    if levels.size < min_levels:
        raise InputError(
            f"cannot fit {what}: engine speed takes {levels.size} distinct value(s)",
            column="engine_speed_rpm",
            expected=f"samples at {min_levels} or more different engine speeds",
        )


@dataclass(frozen=True, eq=False)
class NoLoadFuelLine(UndefinedEqual):
    """Installed no-load fuel rate ``Q_a(N) = intercept + slope * N``.

    Attributes
    ----------
    intercept_kg_per_h : float
        Fuel rate extrapolated to 0 rpm [kg/h].
    slope_kg_per_h_per_krpm : float
        Increase of no-load fuel rate per 1000 rpm [kg/h per 1000 rpm].
    r2 : float
        Coefficient of determination of the fit [-] (NaN when not fitted on no-load samples).
    n : int
        Number of samples fitted.
    rmse : float
        Root-mean-square fuel residual of the fit [kg/h] (NaN when not fitted).
    """

    intercept_kg_per_h: float
    slope_kg_per_h_per_krpm: float
    r2: float = math.nan
    n: int = 0
    rmse: float = math.nan


def no_load_fuel_rate(engine_speed_rpm, line):
    """Installed no-load fuel rate ``Q_a(N)`` [kg/h].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    line : NoLoadFuelLine
        Fitted no-load line.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (3), section 3.1.1. See docs/model.md.
    """
    return line.intercept_kg_per_h + line.slope_kg_per_h_per_krpm * _krpm(engine_speed_rpm)


def fit_no_load_fuel_line(engine_speed_rpm, fuel_rate_kg_per_h):
    """Fit the installed no-load fuel line by least squares (article section 3.1.1).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed of each no-load sample [rpm], shape ``(n,)``.
    fuel_rate_kg_per_h : array_like
        Measured no-load fuel rate [kg/h], shape ``(n,)`` or ``(..., n)`` for draws sharing the speeds.

    Returns
    -------
    NoLoadFuelLine
        Floats, or parameters shaped ``(..., 1)`` for draws (:mod:`~collector_model.model.fitting`).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.1. See docs/model.md.
    """
    n = _krpm(engine_speed_rpm).ravel()
    q = np.asarray(fuel_rate_kg_per_h, dtype=float)
    q = q.ravel() if q.ndim < 2 else q
    _require_spread(engine_speed_rpm, "the no-load fuel line", 2)
    intercept, slope = polynomial_fit(n, q, 1)
    metrics = fit_metrics(q, intercept + slope * n)
    return NoLoadFuelLine(intercept, slope, metrics["r2_cod"], int(n.size), metrics["rmse"])


@dataclass(frozen=True)
class FullLoadCurve:
    """Manufacturer full-load curve: torque and BSFC against engine speed.

    Interpolated by PCHIP (monotone between points, no overshoot). Outside the table the curve
    is undefined (NaN) unless ``extrapolate=True`` is asked for explicitly.

    Attributes
    ----------
    engine_speed_rpm : tuple of float
        Strictly increasing engine speeds [rpm].
    torque_nm : tuple of float
        Full-load brake torque [N m].
    bsfc_g_per_kwh : tuple of float
        Full-load brake specific fuel consumption [g/kWh].
    """

    engine_speed_rpm: tuple
    torque_nm: tuple
    bsfc_g_per_kwh: tuple

    def __post_init__(self):
        n = np.asarray(self.engine_speed_rpm, dtype=float)
        if n.size < 2 or np.any(np.diff(n) <= 0):
            raise InputError(
                "full-load curve engine speeds must be at least two strictly increasing values",
                column="engine_speed_rpm",
                expected="strictly increasing engine speeds [rpm]",
            )
        for name in ("torque_nm", "bsfc_g_per_kwh"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != n.shape:
                raise InputError(f"full-load curve has {v.size} {name} values for {n.size} speeds", column=name)
            bad = np.flatnonzero(~np.isfinite(v) | (v <= 0))
            if bad.size:
                raise InputError(
                    "full-load curve value is not a positive number", column=name, row=(bad + 1).tolist(),
                    expected="positive finite values",
                )

    @classmethod
    def from_table(cls, engine_speed_rpm, bsfc_g_per_kwh, torque_nm=None, power_kw=None):
        """Build from a table giving either torque [N m] or power [kW] at each speed [rpm]."""
        n = np.asarray(engine_speed_rpm, dtype=float)
        if torque_nm is None:
            if power_kw is None:
                raise InputError("full-load curve needs a torque or a power column",
                                 expected="torque_nm or power_kw")
            torque_nm = shaft_torque(power_kw, n)
        as_tuple = lambda a: tuple(float(v) for v in np.asarray(a, dtype=float))  # noqa: E731
        return cls(as_tuple(n), as_tuple(torque_nm), as_tuple(bsfc_g_per_kwh))

    @classmethod
    def from_frame(cls, table):
        """Build from a full-load table with canonical columns (``engine_speed_rpm``, ``bsfc_g_per_kwh`` and
        ``torque_nm`` or ``power_kw``; torque is used when both are given)."""
        return cls.from_table(table["engine_speed_rpm"], table["bsfc_g_per_kwh"], torque_nm=table.get("torque_nm"),
                              power_kw=None if "torque_nm" in table else table["power_kw"])

    @cached_property
    def _curves(self):
        # built once per curve: the design optimiser evaluates the same curve thousands of times
        return {name: PchipInterpolator(self.engine_speed_rpm, getattr(self, name)) for name in ("torque_nm", "bsfc_g_per_kwh")}

    def _interp(self, name, engine_speed_rpm, extrapolate):
        out = self._curves[name](np.asarray(engine_speed_rpm, dtype=float), extrapolate=extrapolate)
        return out if np.ndim(out) else float(out)

    def in_range(self, engine_speed_rpm):
        """True where engine speed [rpm] lies inside the table."""
        n = np.asarray(engine_speed_rpm, dtype=float)
        return (n >= self.engine_speed_rpm[0]) & (n <= self.engine_speed_rpm[-1])

    def torque(self, engine_speed_rpm, extrapolate=False):
        """Full-load torque [N m] at engine speed [rpm]; NaN outside the table unless extrapolating."""
        return self._interp("torque_nm", engine_speed_rpm, extrapolate)

    def bsfc(self, engine_speed_rpm, extrapolate=False):
        """Full-load BSFC [g/kWh] at engine speed [rpm]; NaN outside the table unless extrapolating."""
        return self._interp("bsfc_g_per_kwh", engine_speed_rpm, extrapolate)


def full_load_power(engine_speed_rpm, curve, extrapolate=False):
    """Maximum available (full-load) engine power [kW].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    curve : FullLoadCurve
        Full-load curve.
    extrapolate : bool, default False
        Extend the curve beyond its table; otherwise NaN there.
    """
    return shaft_power(curve.torque(engine_speed_rpm, extrapolate), engine_speed_rpm)


def full_load_fuel_rate(engine_speed_rpm, curve, extrapolate=False):
    """Fuel rate at full load, ``BSFC_full * P_full / 1000`` [kg/h].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    curve : FullLoadCurve
        Full-load power and BSFC against engine speed.
    extrapolate : bool, default False
        Extend the curve beyond its speeds (NaN there otherwise).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 2.6. See docs/model.md.
    """
    return curve.bsfc(engine_speed_rpm, extrapolate) * full_load_power(engine_speed_rpm, curve, extrapolate) / 1000.0


def willans_slope_from_full_load(engine_speed_rpm, curve, no_load_line, extrapolate=False):
    """Willans slope ``B(N) = (Q_full(N) - Q_a(N)) / P_full(N)`` [kg/kWh] (article section 2.6).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    curve : FullLoadCurve
        Full-load torque and BSFC.
    no_load_line : NoLoadFuelLine
        Installed no-load fuel line.
    extrapolate : bool, default False
        Extend the full-load curve beyond its speeds (NaN there otherwise).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 2.6. See docs/model.md.
    """
    p_full = full_load_power(engine_speed_rpm, curve, extrapolate)
    q_full = full_load_fuel_rate(engine_speed_rpm, curve, extrapolate)
    return (q_full - no_load_fuel_rate(engine_speed_rpm, no_load_line)) / p_full


@dataclass(frozen=True, eq=False)
class WillansLine(UndefinedEqual):
    """Willans line ``fuel = Q_a(N) + B(N) * P_e`` with ``B`` a polynomial in engine speed.

    Attributes
    ----------
    no_load : NoLoadFuelLine
        Installed no-load fuel rate ``Q_a(N)``.
    slope_coeffs_kg_per_kwh : tuple of float
        Ascending polynomial coefficients of ``B`` in ``N / 1000 rpm`` [kg/kWh].
    r2 : float
        Coefficient of determination of the fuel fit [-] (NaN when not fitted on fuel samples).
    rmse : float
        Root-mean-square fuel residual of the fit [kg/h] (NaN when not fitted).
    n : int
        Number of samples fitted (fuel samples, or the full-load curve's speeds; 0 when not fitted).
    source : str
        How it was identified (``"samples"`` or ``"full-load curve"``).
    """

    no_load: NoLoadFuelLine
    slope_coeffs_kg_per_kwh: tuple
    r2: float = math.nan
    rmse: float = math.nan
    n: int = 0
    source: str = ""


def willans_slope(engine_speed_rpm, line):
    """Willans slope ``B(N)`` [kg/kWh] at engine speed [rpm].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    line : WillansLine
        Its ``slope_coeffs_kg_per_kwh`` are a polynomial in engine speed [krpm].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (3), section 2.6. See docs/model.md.
    """
    return _polyval(line.slope_coeffs_kg_per_kwh, _krpm(engine_speed_rpm))


def fuel_rate(engine_speed_rpm, engine_power_kw, line, overwrite_power=False):
    """Fuel rate from the Willans line, ``Q_a(N) + B(N) P_e`` [kg/h].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    engine_power_kw : array_like
        Net installed engine power [kW].
    line : WillansLine
    overwrite_power : bool, default False
        Write the fuel rate into ``engine_power_kw`` (whose values are then lost) where it is a writable float
        array of the result's shape, instead of allocating a new array (a large map then needs one array, not two).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (3). See docs/model.md.
    """
    q_a, slope = no_load_fuel_rate(engine_speed_rpm, line.no_load), willans_slope(engine_speed_rpm, line)
    p = engine_power_kw
    if overwrite_power and isinstance(p, np.ndarray) and p.flags.writeable and p.dtype == np.float64 \
            and np.broadcast_shapes(p.shape, np.shape(q_a), np.shape(slope)) == p.shape:
        p *= slope  # the same two roundings as below
        p += q_a
        return p
    return q_a + slope * p


def engine_power_from_fuel(engine_speed_rpm, fuel_rate_kg_per_h, line):
    """Net engine power from fuel rate, ``(Q_b - Q_a(N)) / B(N)`` [kW] (article Eq. 3).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    fuel_rate_kg_per_h : array_like
        Measured fuel rate [kg/h].
    line : WillansLine

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (3). See docs/model.md.
    """
    q_a = no_load_fuel_rate(engine_speed_rpm, line.no_load)
    return (np.asarray(fuel_rate_kg_per_h, dtype=float) - q_a) / willans_slope(engine_speed_rpm, line)


def load_factor(engine_power_kw, full_load_power_kw):
    """Engine load factor ``P_e / P_full(N)`` [-]; above 1 the operating point is infeasible.

    Parameters
    ----------
    engine_power_kw : array_like
        Net engine power [kW].
    full_load_power_kw : array_like
        Full-load power at the same engine speed [kW] (:func:`full_load_power`; NaN outside the curve's
        speed range, which the load factor keeps).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.2.1. See docs/model.md.
    """
    return np.asarray(engine_power_kw, dtype=float) / full_load_power_kw


def indicated_efficiency(willans_slope_kg_per_kwh, lower_heating_value_mj_per_kg=DIESEL_LOWER_HEATING_VALUE_MJ_PER_KG):
    """Marginal fuel-to-power efficiency implied by a Willans slope, ``3.6 / (B * LHV)`` [-].

    Parameters
    ----------
    willans_slope_kg_per_kwh : array_like
        Willans slope [kg/kWh].
    lower_heating_value_mj_per_kg : float, default 42.7
        Fuel lower heating value [MJ/kg].
    """
    return 3.6 / (np.asarray(willans_slope_kg_per_kwh, dtype=float) * lower_heating_value_mj_per_kg)


def implausible_willans_slope(willans_slope_kg_per_kwh, band=PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH):
    """True where a Willans slope [kg/kWh] lies outside the plausible band (default 0.17-0.32).

    Parameters
    ----------
    willans_slope_kg_per_kwh : array_like
        Willans slope [kg/kWh].
    band : (float, float), default :data:`PLAUSIBLE_WILLANS_SLOPE_KG_PER_KWH`
        Plausible slopes [kg/kWh].
    """
    b = np.asarray(willans_slope_kg_per_kwh, dtype=float)
    return ~((b >= band[0]) & (b <= band[1]))


def fit_willans_line(engine_speed_rpm, engine_power_kw, fuel_rate_kg_per_h, slope_degree=2):
    """Fit ``Q_a(N)`` (linear) and ``B(N)`` (polynomial) to (speed, power, fuel) samples.

    Linear least squares on ``fuel = a0 + a1 n + P (b0 + b1 n + ... )`` with ``n = N / 1000``.
    For the default data the samples are Table A1's fuel rates and Willans engine powers, which
    recovers the line the study used (docs/model.md).

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm], shape ``(n,)`` or ``(..., n)`` for draws (so are power and fuel).
    engine_power_kw : array_like
        Net engine power [kW] (dynamometer, or a published Willans estimate).
    fuel_rate_kg_per_h : array_like
        Fuel rate [kg/h].
    slope_degree : int, default 2
        Polynomial degree of ``B(N)``.

    Returns
    -------
    WillansLine
        Floats, or parameters shaped ``(..., 1)`` and fit statistics shaped ``(...)`` for draws.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (3), Table A1. See docs/model.md.
    """
    n, p, q = (np.asarray(v, dtype=float) for v in (_krpm(engine_speed_rpm), engine_power_kw, fuel_rate_kg_per_h))
    if max(n.ndim, p.ndim, q.ndim) < 2:
        n, p, q = n.ravel(), p.ravel(), q.ravel()
    n, p, q = np.broadcast_arrays(n, p, q)
    _require_spread(engine_speed_rpm, "a Willans line", slope_degree + 2)
    n_params = 2 + slope_degree + 1
    if n.shape[-1] < n_params + 1:
        raise InputError(f"cannot fit a Willans line from {n.shape[-1]} samples",
                         expected=f"at least {n_params + 1} samples")
    design = np.stack([np.ones_like(n), n] + [p * n**k for k in range(slope_degree + 1)], axis=-1)
    coef = least_squares(design, q)
    fit = design @ coef if design.ndim == 2 else np.einsum("...nk,...k->...n", design, coef)
    metrics = fit_metrics(q, fit)
    a0, a1, *b = (fitted(coef[..., i:i + 1]) for i in range(n_params))
    return WillansLine(NoLoadFuelLine(a0, a1, math.nan, int(n.shape[-1])), tuple(b), metrics["r2_cod"], metrics["rmse"],
                       int(n.shape[-1]), "samples")


def fit_willans_line_from_full_load(curve, no_load_line, slope_degree=2):
    """Willans line from the full-load curve and the no-load line (article section 2.6).

    ``B(N)`` is evaluated at the curve's table speeds and represented by a least-squares
    polynomial in engine speed.

    Parameters
    ----------
    curve : FullLoadCurve
    no_load_line : NoLoadFuelLine
        Floats, or parameters shaped ``(..., 1)`` for draws.
    slope_degree : int, default 2

    Returns
    -------
    WillansLine
        Floats, or slope coefficients shaped ``(..., 1)`` for draws; ``r2`` and ``rmse`` [kg/h] of the
        full-load fuel rates the fitted slope gives back.

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 2.6. See docs/model.md.
    """
    speeds = np.asarray(curve.engine_speed_rpm, dtype=float)
    b = willans_slope_from_full_load(speeds, curve, no_load_line)
    degree = min(slope_degree, speeds.size - 1)
    coef = polynomial_fit(_krpm(speeds), b, degree)
    # the fitted values are the full-load fuel rates the polynomial slope gives back
    q_a, p_full = no_load_fuel_rate(speeds, no_load_line), full_load_power(speeds, curve)
    metrics = fit_metrics(q_a + b * p_full, q_a + _polyval(coef, _krpm(speeds)) * p_full)
    return WillansLine(no_load_line, coef, metrics["r2_cod"], metrics["rmse"], int(speeds.size), "full-load curve")

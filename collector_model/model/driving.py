"""Driving unit: HST, sub-transmission, crawler sprockets."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import PchipInterpolator

from collector_model.errors import InputError
from collector_model.metrics import fit_metrics
from collector_model.model.fitting import fitted
from collector_model.model.shaft import shaft_power

STANDARD_GRAVITY_M_PER_S2 = 9.80665


def max_travel_speed(engine_speed_rpm, max_travel_speed_m_per_s, reference_engine_speed_rpm):
    """Travel speed at full HST displacement, proportional to engine speed [m/s].

    Parameters
    ----------
    engine_speed_rpm : array_like
        Engine speed [rpm].
    max_travel_speed_m_per_s : float
        Travel speed at full displacement and the reference engine speed [m/s].
    reference_engine_speed_rpm : float
        Engine speed at which ``max_travel_speed_m_per_s`` holds [rpm].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (5). See docs/model.md.
    """
    return max_travel_speed_m_per_s * np.asarray(engine_speed_rpm, dtype=float) / reference_engine_speed_rpm


def displacement_ratio_from_travel_speed(travel_speed_m_per_s, engine_speed_rpm, max_travel_speed_m_per_s,
                                         reference_engine_speed_rpm):
    """HST displacement ratio ``x = V / (V_max N / N_ref)`` [-] (article Eq. 5).

    Parameters
    ----------
    travel_speed_m_per_s : array_like
        Travel speed [m/s].
    engine_speed_rpm : array_like
        Engine speed [rpm].
    max_travel_speed_m_per_s : float
        Travel speed at full displacement and the reference engine speed [m/s] (low range).
    reference_engine_speed_rpm : float
        Engine speed at which ``max_travel_speed_m_per_s`` holds [rpm].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (5). See docs/model.md.
    """
    v_max = max_travel_speed(engine_speed_rpm, max_travel_speed_m_per_s, reference_engine_speed_rpm)
    return np.asarray(travel_speed_m_per_s, dtype=float) / v_max


def travel_speed_from_displacement_ratio(displacement_ratio, engine_speed_rpm, max_travel_speed_m_per_s,
                                         reference_engine_speed_rpm):
    """Travel speed ``V = V_max (N / N_ref) x`` [m/s] (article Eq. 5 inverted).

    Parameters
    ----------
    displacement_ratio : array_like
        HST displacement ratio [-], 0 to 1.
    engine_speed_rpm : array_like
        Engine speed [rpm].
    max_travel_speed_m_per_s : float
        Travel speed at full displacement and the reference engine speed [m/s].
    reference_engine_speed_rpm : float
        [rpm]

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (5). See docs/model.md.
    """
    v_max = max_travel_speed(engine_speed_rpm, max_travel_speed_m_per_s, reference_engine_speed_rpm)
    return np.asarray(displacement_ratio, dtype=float) * v_max


def sprocket_speed_from_travel_speed(travel_speed_m_per_s, sprocket_pitch_diameter_mm):
    """Sprocket speed ``60 V / (pi D)`` [rpm] for a track on a sprocket of pitch diameter D [mm].

    Parameters
    ----------
    travel_speed_m_per_s : array_like
        Travel speed [m/s].
    sprocket_pitch_diameter_mm : float
        Sprocket pitch diameter [mm].
    """
    return 60.0 * np.asarray(travel_speed_m_per_s, dtype=float) / (np.pi * sprocket_pitch_diameter_mm / 1000.0)


def travel_speed_from_sprocket_speed(sprocket_speed_rpm, sprocket_pitch_diameter_mm):
    """Travel speed ``pi D N_d / 60`` [m/s] of a track on a sprocket of pitch diameter D [mm], slip ignored.

    Parameters
    ----------
    sprocket_speed_rpm : array_like
        Sprocket speed [rpm].
    sprocket_pitch_diameter_mm : array_like
        Sprocket pitch diameter [mm].
    """
    return np.asarray(sprocket_speed_rpm, dtype=float) * np.pi * np.asarray(sprocket_pitch_diameter_mm) / 1000.0 / 60.0


def sprocket_torque(friction_coefficient, vehicle_mass_kg, wheel_radius_mm, gravity_m_per_s2=STANDARD_GRAVITY_M_PER_S2):
    """Total sprocket torque from Coulomb friction, ``mu m g r`` [N m] (article section 2.7).

    Parameters
    ----------
    friction_coefficient : array_like
        Coulomb friction coefficient [-].
    vehicle_mass_kg : array_like
        Static vehicle mass [kg].
    wheel_radius_mm : array_like
        Rolling radius [mm].
    gravity_m_per_s2 : float, default 9.80665
        Gravitational acceleration [m/s2].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 2.7, Table 5. See docs/model.md.
    """
    return np.asarray(friction_coefficient) * vehicle_mass_kg * gravity_m_per_s2 * np.asarray(wheel_radius_mm) / 1000.0


def driving_power(sprocket_torque_nm, sprocket_speed_rpm):
    """Driving power ``2 pi T N_d / 60000`` [kW] (article Eq. 2).

    Parameters
    ----------
    sprocket_torque_nm : array_like
        Sum of left and right sprocket torque [N m].
    sprocket_speed_rpm : array_like
        Mean sprocket speed [rpm].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (2). See docs/model.md.
    """
    return shaft_power(sprocket_torque_nm, sprocket_speed_rpm)


def field_hst_efficiency(driving_power_kw, engine_power_kw, hydraulic_power_kw, hydraulic_efficiency):
    """Installed engine-to-sprocket efficiency ``P_d / (P_e - P_h / eta_h)`` [-] (article Eq. 4).

    Parameters
    ----------
    driving_power_kw : array_like
        Driving power at the sprockets [kW].
    engine_power_kw : array_like
        Net engine power [kW].
    hydraulic_power_kw : array_like
        Required hydraulic power [kW].
    hydraulic_efficiency : float or array_like
        Hydraulic efficiency ``eta_h`` [-].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; Eq. (4), section 3.1.3. See docs/model.md.
    """
    return np.asarray(driving_power_kw, dtype=float) / (
        np.asarray(engine_power_kw, dtype=float) - np.asarray(hydraulic_power_kw, dtype=float) / hydraulic_efficiency)


@dataclass(frozen=True)
class HstEfficiencyCurve:
    """HST efficiency: a reference curve (PCHIP through a table) times one correction factor.

    Attributes
    ----------
    displacement_ratio : tuple of float
        Strictly increasing displacement ratios [-] covering the range to be simulated.
    reference_efficiency : tuple of float
        Reference (manufacturer) efficiency at each ratio [-].
    correction_factor : float
        Multiplicative factor fitted to installed field data [-].

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.3. See docs/model.md.
    """

    displacement_ratio: tuple
    reference_efficiency: tuple
    correction_factor: float = 1.0

    def __post_init__(self):
        x = np.asarray(self.displacement_ratio, dtype=float)
        e = np.asarray(self.reference_efficiency, dtype=float)
        if x.size < 2 or np.any(np.diff(x) <= 0):
            raise InputError("HST reference curve needs at least two strictly increasing displacement ratios",
                             column="displacement_ratio", expected="increasing values between 0 and 1")
        if e.shape != x.shape:
            raise InputError(f"HST reference curve has {e.size} efficiencies for {x.size} ratios",
                             column="efficiency")
        bad = np.flatnonzero(~np.isfinite(e) | (e <= 0) | (e > 1))
        if bad.size:
            raise InputError("HST reference efficiency must lie in (0, 1]", column="efficiency",
                             row=(bad + 1).tolist(), expected="0 < efficiency <= 1")

    @cached_property
    def _reference_curve(self):
        # built once per curve: the design optimiser evaluates the same curve thousands of times
        return PchipInterpolator(self.displacement_ratio, self.reference_efficiency, extrapolate=False)

    def reference(self, displacement_ratio):
        """Reference efficiency [-]; NaN outside the table."""
        out = self._reference_curve(np.asarray(displacement_ratio, dtype=float))
        return out if np.ndim(out) else float(out)

    def __call__(self, displacement_ratio):
        """Installed efficiency, ``correction_factor * reference(x)`` [-]; NaN outside the table."""
        return self.correction_factor * self.reference(displacement_ratio)


@dataclass(frozen=True)
class HstCorrectionFit:
    """Least-squares correction factor of the HST reference curve to field points.

    Attributes
    ----------
    correction_factor : float
        [-]; ``(..., 1)`` for draws.
    residuals : tuple of float
        Field efficiency minus scaled curve at each point [-]; an array ``(..., n)`` for draws.
    r2 : float
        Coefficient of determination of the scaled curve on the field points [-]; NaN without spread.
    rmse : float
        Root-mean-square efficiency residual [-].
    n : int
        Number of field points fitted.
    """

    correction_factor: float
    residuals: tuple
    r2: float
    rmse: float
    n: int


def fit_hst_correction_factor(displacement_ratio, field_efficiency, reference_curve):
    """Fit ``eta_field ~ s * eta_ref(x)`` by least squares through the origin (article section 3.1.3).

    Parameters
    ----------
    displacement_ratio : array_like
        Field displacement ratios [-], shape ``(n,)`` or ``(..., n)`` for draws.
    field_efficiency : array_like
        Field efficiencies ``P_d / (P_e - P_h / eta_h)`` [-], same shape.
    reference_curve : HstEfficiencyCurve
        Reference curve (its own factor is ignored).

    References
    ----------
    .. [1] Min et al., "Simulation of Engine Power Requirement and Fuel Consumption in a Self-Propelled Crop
       Collector", Actuators 2026, 15(1), 8, doi:10.3390/act15010008; section 3.1.3. See docs/model.md.
    """
    x, y = np.asarray(displacement_ratio, dtype=float), np.asarray(field_efficiency, dtype=float)
    if max(x.ndim, y.ndim) < 2:
        x, y = x.ravel(), y.ravel()
    x, y = np.broadcast_arrays(x, y)
    ref = np.asarray(reference_curve.reference(x), dtype=float)
    outside = np.flatnonzero((~np.isfinite(ref)).reshape(-1, ref.shape[-1]).any(axis=0))
    if outside.size:
        raise InputError("field displacement ratio lies outside the HST reference curve", column="travel_speed_m_per_s",
                         row=(outside + 1).tolist(),
                         expected=f"ratios within {reference_curve.displacement_ratio[0]}-"
                                  f"{reference_curve.displacement_ratio[-1]}")
    s = fitted(np.vecdot(ref, y)[..., None] / np.vecdot(ref, ref)[..., None])
    scaled = s * ref
    metrics = fit_metrics(y, scaled)
    resid = y - scaled
    return HstCorrectionFit(s, tuple(resid.tolist()) if resid.ndim == 1 else resid, metrics["r2_cod"], metrics["rmse"],
                           int(y.shape[-1]))


#: Displacement above which the reference curve is the reconstruction's assumption, not a published constraint
#: (the article: 2.5 % less efficiency at 80 % than at the 70 % peak; field data cover 12-54 %) [-].
HST_TAIL_START_RATIO = 0.8


def hst_curve_with_tail(curve, drop_pct_per_10pct, start_ratio=HST_TAIL_START_RATIO):
    """The HST curve with its reference efficiency above ``start_ratio`` replaced by a straight fall.

    Up to ``start_ratio`` the curve is kept (it carries the published constraint of section 3.3:
    peak at 70 %, 2.5 % less at 80 %); above, the reference efficiency falls by
    ``drop_pct_per_10pct`` percent of its peak per 10 % of displacement.

    Parameters
    ----------
    curve : HstEfficiencyCurve
    drop_pct_per_10pct : float
        Fall of the reference efficiency above ``start_ratio`` [% of the peak per 0.1 displacement].
    start_ratio : float, default :data:`HST_TAIL_START_RATIO`
        [-]
    """
    x = np.asarray(curve.displacement_ratio, dtype=float)
    e = np.asarray(curve.reference_efficiency, dtype=float)
    knee = float(curve.reference(start_ratio))
    if not np.isfinite(knee):
        raise InputError(f"the HST reference curve does not reach {start_ratio:g} displacement", column="displacement_ratio",
                         expected=f"a curve covering {start_ratio:g} to 1")
    tail = knee - drop_pct_per_10pct / 100.0 * float(e.max()) * (x - start_ratio) / 0.1
    if np.any((x > start_ratio) & (tail <= 0)):
        raise InputError(f"an HST efficiency drop of {drop_pct_per_10pct:g} % per 10 % leaves no efficiency at full "
                         "displacement", column="hst_tail_drop_pct_per_10pct", expected="a smaller drop")
    out = np.where(x > start_ratio, tail, e)
    return HstEfficiencyCurve(tuple(float(v) for v in x), tuple(float(v) for v in out), curve.correction_factor)

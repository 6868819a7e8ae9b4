"""Generate the SYNTHETIC second example machine from known parameters (rerun: python make_example.py).

A 36 kW collector unlike the study's, so that tests and users can check that everything is read from
the machine and its data. Every table is computed with the model's own equations from the true
parameters in ``true_parameters.json`` plus seeded noise at sensor-like levels; nothing is measured.
"""

import json
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
RNG = np.random.default_rng(0)

TRUE = {
    "pump_volumetric_efficiency": 0.93,
    "hydraulic_efficiency": 0.76,
    "hst_correction_factor": 0.90,
    "no_load_intercept_kg_per_h": 0.30,
    "no_load_slope_kg_per_h_per_krpm": 0.55,
    "willans_slope_coeffs_kg_per_kwh": [0.21, -0.01, 0.004],  # B(n) = b0 + b1 n + b2 n^2, n in 1000 rpm
}
PUMP_CC, PUMP_RATIO = 19.0, 1.0              # cm3/rev, 1:1 pulley
V_MAX, N_REF = 1.2, 2800.0                   # m/s at full displacement and 2800 rpm
SPROCKET_MM = 220.0


def no_load_fuel(n):
    return TRUE["no_load_intercept_kg_per_h"] + TRUE["no_load_slope_kg_per_h_per_krpm"] * n / 1000


def willans_slope(n):
    return np.polyval(TRUE["willans_slope_coeffs_kg_per_kwh"][::-1], n / 1000)


def fuel(n, power_kw):
    return no_load_fuel(n) + willans_slope(n) * power_kw


def full_load_torque(n):
    """Peak 140 N m at 1900 rpm, 36 kW at the rated 2800 rpm, governed down to 3000 rpm."""
    n = np.asarray(n, dtype=float)
    rated = 36.0 * 60000 / (2 * np.pi * 2800)
    curve = 140.0 - (140.0 - rated) * ((n - 1900) / 900) ** 2
    return np.where(n <= 2800, curve, rated - (rated - 20.0) * (n - 2800) / 200)


def hst_reference(x):
    return 0.86 - 0.9 * (np.asarray(x, dtype=float) - 0.7) ** 2


def main():
    speeds = np.arange(1100.0, 3001.0, 100.0)
    torque = full_load_torque(speeds)
    power = torque * 2 * np.pi * speeds / 60000
    bsfc = 1000 * fuel(speeds, power) / power
    pd.DataFrame({"engine_speed_rpm": speeds, "torque_nm": torque.round(3), "bsfc_g_per_kwh": bsfc.round(3)}).to_csv(
        HERE / "engine_full_load.csv", index=False)

    nl = np.linspace(1100.0, 3000.0, 15)
    pd.DataFrame({"engine_speed_rpm": nl.round(0),
                  "fuel_rate_kg_per_h": (no_load_fuel(nl) + RNG.normal(0, 0.01, nl.size)).round(4)}).to_csv(
        HERE / "no_load_fuel.csv", index=False)

    x = np.linspace(0.05, 1.0, 20)
    pd.DataFrame({"displacement_ratio": x.round(3), "efficiency": hst_reference(x).round(5)}).to_csv(
        HERE / "hst_reference_efficiency.csv", index=False)

    # stationary hydraulic-only tests: fuel measured, no engine-power column
    set_speed = np.repeat([2200.0, 2500.0, 2800.0], 3)
    pressure = np.tile([90.0, 130.0, 170.0], 3)
    flow_at = lambda n: PUMP_CC * n * PUMP_RATIO * TRUE["pump_volumetric_efficiency"] / 1000  # noqa: E731
    p_e = pressure * flow_at(set_speed) / 600 / TRUE["hydraulic_efficiency"]
    n_actual = set_speed - 15.0 * p_e
    flow = flow_at(n_actual)
    p_e = pressure * flow / 600 / TRUE["hydraulic_efficiency"]
    pd.DataFrame({"set_engine_speed_rpm": set_speed, "engine_speed_rpm": n_actual.round(1),
                  "pump_pressure_bar": pressure, "pump_flow_l_per_min": flow.round(3),
                  "fuel_rate_kg_per_h": (fuel(n_actual, p_e) * (1 + RNG.normal(0, 0.003, p_e.size))).round(4)}).to_csv(
        HERE / "hydraulic_tests.csv", index=False)

    # field condition summaries: 4 fields x 3 engine speeds x 3 travel speeds
    n = np.tile(np.repeat([2200.0, 2500.0, 2800.0], 3), 4) + RNG.normal(0, 10, 36)
    v = np.tile([0.3, 0.6, 0.9], 12) * (1 + RNG.normal(0, 0.01, 36))
    p = RNG.normal(150, 10, 36)
    q = flow_at(n) * (1 + RNG.normal(0, 0.004, 36))
    t = RNG.normal(900, 60, 36)
    n_d = 60 * v / (np.pi * SPROCKET_MM / 1000)
    x = v / (V_MAX * n / N_REF)
    p_e = p * q / 600 / TRUE["hydraulic_efficiency"] + 2 * np.pi * t * n_d / 60000 / (
        TRUE["hst_correction_factor"] * hst_reference(x))
    pd.DataFrame({"field": np.repeat(["F1", "F2", "F3", "F4"], 9), "engine_speed_rpm": n.round(1),
                  "travel_speed_m_per_s": v.round(4), "pump_pressure_bar": p.round(2), "pump_flow_l_per_min": q.round(3),
                  "sprocket_torque_nm": t.round(1),
                  "fuel_rate_kg_per_h": (fuel(n, p_e) * (1 + RNG.normal(0, 0.005, 36))).round(4)}).to_csv(
        HERE / "field_tests.csv", index=False)
    (HERE / "true_parameters.json").write_text(json.dumps(TRUE, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()

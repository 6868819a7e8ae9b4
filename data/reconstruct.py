"""Rebuild the reconstructed engine and HST curves in this folder from the published tables.

Run ``python data/reconstruct.py`` from the repository root; README.md beside this file says what each
output is and why. Outputs are deterministic.
"""

from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.identify.calibration import calibrate
from collector_model.identify.reconstruction import (
    DEFAULT_TAIL_DROP,
    DEFAULT_TAIL_SHAPE,
    published_correction_factor,
    reconstruct_hst_reference,
)
from collector_model.inputs.datasets import default_datasets
from collector_model.inputs.spec import MachineSpec
from collector_model.model import driving, engine
from collector_model.studies.hst_tail import identify_default_tail

HERE = Path(__file__).parent

field = pd.read_csv(HERE / "field_tests.csv")
hyd = pd.read_csv(HERE / "hydraulic_tests.csv")
speed = field["engine_speed_rpm"].to_numpy()

# Willans line identified from Table A1's fuel and engine-power columns.
line = engine.fit_willans_line(speed, field["engine_power_kw"], field["fuel_rate_kg_per_h"])

# Full-load torque: through 105 N m at 1700 rpm (maximum) and 25.4 kW at 2600 rpm (93.3 N m),
# idle 1000 rpm to maximum speed 2800 rpm; the shape between is a typical naturally aspirated diesel's.
full_speed = np.array([1000, 1200, 1400, 1600, 1700, 1800, 2000, 2200, 2400, 2600, 2800], dtype=float)
full_torque = np.array([92.0, 97.0, 101.5, 104.4, 105.0, 104.7, 103.0, 100.3, 97.0, 93.3, 89.0])
full_power = 2 * np.pi * full_torque * full_speed / 60000
# BSFC chosen so that (Q_full - Q_a) / P_full equals the identified Willans slope at every speed.
full_fuel = engine.no_load_fuel_rate(full_speed, line.no_load) + engine.willans_slope(full_speed, line) * full_power
full_bsfc = 1000 * full_fuel / full_power
pd.DataFrame({
    "engine_speed_rpm": full_speed.astype(int),
    "torque_nm": full_torque,
    "power_kw": np.round(full_power, 3),
    "bsfc_g_per_kwh": np.round(full_bsfc, 2),
}).to_csv(HERE / "engine_full_load_reconstructed.csv", index=False)

# No-load fuel samples: the identified Q_a(N) at 21 speeds, without invented scatter.
nl_speed = np.linspace(1000, 2800, 21)
pd.DataFrame({
    "engine_speed_rpm": nl_speed.astype(int),
    "fuel_rate_kg_per_h": np.round(engine.no_load_fuel_rate(nl_speed, line.no_load), 4),
}).to_csv(HERE / "no_load_fuel_reconstructed.csv", index=False)

# HST reference curve: a cubic through the field points with its peak at 70 % displacement and
# 2.5 % lower at 80 % (section 3.1.3), divided by the published factor 0.923 (so calibration reads
# 0.923 back). Above 80 % the tail identified from the published driving-only optima at 80-82 %
# (identify_hst_tail; reconstruction.DEFAULT_TAIL_DROP and DEFAULT_TAIL_SHAPE hold its result).
eta_h = float(np.mean(hyd["hydraulic_power_kw"] / hyd["engine_power_kw"]))
spec = MachineSpec.from_toml(HERE / "machine_spec.toml")
x = driving.displacement_ratio_from_travel_speed(field["travel_speed_m_per_s"], speed, spec.max_travel_speed_m_per_s,
                                                 spec.reference_engine_speed_rpm)
eta_field = driving.field_hst_efficiency(field["driving_power_kw"], field["engine_power_kw"],
                                         field["hydraulic_power_kw"], eta_h)
reference = reconstruct_hst_reference(x, eta_field, published_correction_factor(HERE / "machine_spec.toml"))
reference.to_csv(HERE / "hst_reference_efficiency_reconstructed.csv", index=False)
tail = identify_default_tail(calibrate(default_datasets()).calibration)
if (tail.drop_at_full, tail.shape) != (DEFAULT_TAIL_DROP, DEFAULT_TAIL_SHAPE):
    raise SystemExit(f"the identified tail is {tail.drop_at_full:g}, shape {tail.shape:g}: set DEFAULT_TAIL_DROP and "
                     "DEFAULT_TAIL_SHAPE in collector_model/identify/reconstruction.py and run again")
print("Willans rms", line.rmse, "eta_h", eta_h, "HST peak", reference["efficiency"].max(),
      "tail", tail.drop_at_full, tail.shape)

"""The study's field table exported as a data logger writes it (headers with units, five rows dropped)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

DATA = Path(__file__).resolve().parent.parent / "data"
DIESEL_KG_PER_L = 0.835
DROPPED = [3, 10, 17, 24, 31]  # five of the 36 conditions left out of the export


def canonical_rows():
    """The rows of data/field_tests.csv the export keeps."""
    return pd.read_csv(DATA / "field_tests.csv").drop(index=DROPPED).reset_index(drop=True)


def logger_export(pressure="Pressure (MPa)", speed="Travel speed (km/h)"):
    """CSV bytes: engine speed [rpm], travel speed in km/h, pressure in MPa, flow in L/min, torque L+R in N m, fuel in L/h.

    ``pressure`` and ``speed`` are the header cells of those columns (values stay in MPa and km/h).
    """
    f = canonical_rows()
    return pd.DataFrame({
        "Field": f["field"], "Engine speed [rpm]": f["engine_speed_rpm"], speed: f["travel_speed_m_per_s"] * 3.6,
        pressure: f["pump_pressure_bar"] / 10, "Flow (L/min)": f["pump_flow_l_per_min"],
        "Torque L+R (Nm)": f["sprocket_torque_nm"], "Fuel (L/h)": f["fuel_rate_kg_per_h"] / DIESEL_KG_PER_L,
    }).to_csv(index=False).encode()

"""Header sets as loggers and spreadsheets write them: each column recognised, its unit read and converted."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from collector_model import fieldlogs
from collector_model.errors import InputError
from collector_model.inputs import datasets
from collector_model.inputs.units import quantity_of, unit_from_header

# Two field conditions in canonical units.
CANONICAL = {
    "engine_speed_rpm": [1831.0, 2213.0], "travel_speed_m_per_s": [0.116, 0.344], "pump_pressure_bar": [145.0, 140.0],
    "pump_flow_l_per_min": [17.7, 20.9], "sprocket_torque_nm": [711.0, 641.0], "fuel_rate_kg_per_h": [3.37, 4.12],
}
# Value in the written unit = canonical value / factor (factors by hand: 1 MPa = 10 bar, 1 km/h = 1/3.6 m/s ...).
DIESEL = datasets.DEFAULT_FUEL_DENSITY_KG_PER_L
FACTORS = {"rpm": 1.0, "rad/s": 60 / (2 * np.pi), "Hz": 60.0, "m/s": 1.0, "km/h": 1 / 3.6, "mph": 0.44704,
           "bar": 1.0, "MPa": 10.0, "kPa": 0.01, "psi": 0.0689475729, "L/min": 1.0, "L/h": 1 / 60, "L/s": 60.0,
           "N m": 1.0, "kN m": 1000.0, "kg/h": 1.0, "g/s": 3.6, "fuel L/h": DIESEL, "fuel L/min": 60 * DIESEL,
           "m/min": 1 / 60, "m3/h": 1000 / 60, "gal/min": 3.785411784, "lbf ft": 0.45359237 * 9.80665 * 0.3048,
           "g/h": 1e-3, "g/min": 0.06, "fuel mL/min": 0.06 * DIESEL}

E, V, P, Q, T, F = ("engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min",
                    "sprocket_torque_nm", "fuel_rate_kg_per_h")

# (headers in the order E, V, P, Q, T, F; units in the same order)
CORPUS = [
    (["Engine speed [rpm]", "Travel speed (km/h)", "Pressure (MPa)", "Flow (L/min)", "Torque L+R (Nm)", "Fuel (L/h)"],
     ["rpm", "km/h", "MPa", "L/min", "N m", "fuel L/h"]),
    (["engine_speed_rpm", "travel_speed_m_per_s", "pump_pressure_bar", "pump_flow_l_per_min", "sprocket_torque_nm",
      "fuel_rate_kg_per_h"], ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["RPM", "GPS speed (km/h)", "P pump [bar]", "Q [L/min]", "Total torque [N·m]", "Fuel flow [L/h]"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["n_eng", "vehicle_speed", "p_pump", "q_pump", "torque_total", "fuel_rate"],
     ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["Engine Speed (1/min)", "Ground speed (m/s)", "Pump pressure (kPa)", "Pump flow (L/h)", "Sprocket torque (kNm)",
      "Fuel consumption (kg/h)"], ["rpm", "m/s", "kPa", "L/h", "kN m", "kg/h"]),
    (["Engine speed, rpm", "Speed, km/h", "Pressure, psi", "Flow, L/min", "Torque, N m", "Fuel, g/s"],
     ["rpm", "km/h", "psi", "L/min", "N m", "g/s"]),
    (["engine rpm", "velocity (m/s)", "hydraulic pressure (MPa)", "hydraulic flow (L/min)", "torque L+R (N m)",
      "fuel flow (L/min)"], ["rpm", "m/s", "MPa", "L/min", "N m", "fuel L/min"]),
    (["ENGINE_SPEED", "TRAVEL_SPEED_KMH", "PUMP_PRESSURE_MPA", "PUMP_FLOW_LPM", "TORQUE_NM", "FUEL_KG_H"],
     ["rpm", "km/h", "MPa", "L/min", "N m", "kg/h"]),
    (["n_e [rpm]", "v [km/h]", "p [bar]", "Q [l/min]", "T [Nm]", "fuel [l/h]"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine speed (rad/s)", "Forward speed (m/s)", "System pressure (bar)", "Oil flow (L/s)", "Torque sum (Nm)",
      "Net fuel (kg/h)"], ["rad/s", "m/s", "bar", "L/s", "N m", "kg/h"]),
    (["Engine speed [Hz]", "Speed over ground [mph]", "Working pressure [MPa]", "Flow rate [L/min]",
      "Torque left+right [Nm]", "Fuel mass flow [g/s]"], ["Hz", "mph", "MPa", "L/min", "N m", "g/s"]),
    (["eng_speed_rpm", "gps_speed_kph", "pressure_bar", "flow_lpm", "torque_lr_nm", "fuel_use_lph"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine revolutions (rev/min)", "Ground speed (km/h)", "Supply pressure (MPa)", "Pump flow rate (L/min)",
      "Sprocket torque total (N m)", "Fuel rate (kg/h)"], ["rpm", "km/h", "MPa", "L/min", "N m", "kg/h"]),
    (["Motor speed", "Travel speed", "Pressure", "Flow", "Torque", "Fuel"], ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["engine speed/rpm", "travel speed/(km/h)", "pump pressure/MPa", "pump flow/(L/min)", "torque/(N m)",
      "fuel/(L/h)"], ["rpm", "km/h", "MPa", "L/min", "N m", "fuel L/h"]),
    (["N_ENGINE [U/min]", "V_GPS [km/h]", "P_PUMP [bar]", "Q_PUMP [l/min]", "TORQUE_L_R [Nm]", "FUEL_NET [l/h]"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine (rpm)", "Vehicle speed (km/h)", "Pump P (psi)", "Q (L/h)", "Sum torque (kN m)", "Fuel flow rate (g/s)"],
     ["rpm", "km/h", "psi", "L/h", "kN m", "g/s"]),
    (["engine_speed_actual_rpm", "speed_m_per_s", "p_bar", "flow_l_per_min", "total_sprocket_torque_nm",
      "fuel_kg_per_h"], ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["Engine speed (rpm)", "Travel speed (m/s)", "Pressure (kPa)", "Flow (L/min)", "Total torque (Nm)",
      "Fuel consumption (L/h)"], ["rpm", "m/s", "kPa", "L/min", "N m", "fuel L/h"]),
    (["n_engine (1/min)", "v_gps (m/s)", "pressure (MPa)", "flow (L/min)", "torque (N·m)", "fuel flow (kg/h)"],
     ["rpm", "m/s", "MPa", "L/min", "N m", "kg/h"]),
    (["Engine speed [min-1]", "Travel speed [km/h]", "Pump pressure [bar]", "Pump flow [L/min]", "Torque L+R [kNm]",
      "Fuel [L/min]"], ["rpm", "km/h", "bar", "L/min", "kN m", "fuel L/min"]),
    (["Eng speed rpm", "Ground speed mph", "Hydraulic pressure psi", "Hydraulic flow L/min", "Total torque Nm",
      "Fuel flow L/h"], ["rpm", "mph", "psi", "L/min", "N m", "fuel L/h"]),
    # recognised by the quantity's words and a unit, beyond the synonym list
    (["Engine speed [rpm]", "Travel speed [m/s]", "Pump pressure [bar]", "Pump flow [L/min]",
      "Total sprocket torque (N·m)", "Fuel rate [kg/h]"], ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["CH1 Engine speed (rpm)", "CH2 Ground velocity (km/h)", "CH3 Pump pressure (bar)", "CH4 Pump flow (l/min)",
      "CH5 Sprocket torque sum (N·m)", "CH6 Fuel consumption rate (l/h)"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["DAQ.EngineSpeed [U/min]", "DAQ.GroundSpeed [km/h]", "DAQ.PumpPressure [MPa]", "DAQ.PumpFlow [l/min]",
      "DAQ.TorqueSum [N·m]", "DAQ.FuelRate [l/h]"], ["rpm", "km/h", "MPa", "L/min", "N m", "fuel L/h"]),
    (["engine speed_rpm", "travel speed_kmh", "pump pressure_bar", "pump flow_lpm", "sprocket torque_nm",
      "fuel rate_kgph"], ["rpm", "km/h", "bar", "L/min", "N m", "kg/h"]),
    (["Mot.Drehzahl (U/min)", "Fahrgeschwindigkeit speed (km/h)", "Pumpendruck pressure (bar)",
      "Volumenstrom flow (l/min)", "Kettenrad torque (N·m)", "Kraftstoff fuel (l/h)"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine Speed (RPM)", "Vehicle Velocity (KM/H)", "Hydraulic Pressure (BAR)", "Hydraulic Flow (LPM)",
      "Drive Torque (NM)", "Fuel Flow (LPH)"], ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["engine.speed.rpm", "travel.speed.mps", "pump.pressure.kpa", "pump.flow.lpm", "sprocket.torque.nm",
      "fuel.rate.kgph"], ["rpm", "m/s", "kPa", "L/min", "N m", "kg/h"]),
    (["Log1: engine speed [1/min]", "Log1: travel speed [m/s]", "Log1: pump pressure [bar]", "Log1: pump flow [L/min]",
      "Log1: track torque total [Nm]", "Log1: fuel consumption [L/h]"],
     ["rpm", "m/s", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine shaft speed (rad/s)", "Machine speed (m/s)", "Gear pump pressure (MPa)", "Gear pump flow (L/s)",
      "Sprocket torque, both sides (kN·m)", "Fuel mass rate (g/s)"], ["rad/s", "m/s", "MPa", "L/s", "kN m", "g/s"]),
    (["nMot_rpm", "vGPS_kmh", "pHyd_bar", "qHyd_lpm", "MKette_torque_Nm", "Fuel_lph"],
     ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["ENGINE SPEED (RPM)", "TRAVEL SPEED (MPH)", "PUMP PRESSURE (PSI)", "PUMP FLOW (L/MIN)", "SPROCKET TORQUE (LBF FT)",
      "FUEL RATE (KG/H)"], ["rpm", "mph", "psi", "L/min", "lbf ft", "kg/h"]),
    (["Engine speed / rpm", "Travel speed / km/h", "Working pressure / bar", "Conveyor flow / L/min",
      "Total torque L+R / N·m", "Fuel / L/h"], ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["rpm engine", "km/h travel speed", "bar pump pressure", "L/min pump flow", "N m sprocket torque",
      "kg/h fuel"], ["rpm", "km/h", "bar", "L/min", "N m", "kg/h"]),
    (["Engine speed, U/min", "Travel speed, m/min", "Pump pressure, kPa", "Pump flow, l/h", "Sprocket torque, kNm",
      "Fuel, g/h"], ["rpm", "m/min", "kPa", "L/h", "kN m", "g/h"]),
    (["engine_speed (rpm)", "gps_velocity (m/s)", "pressure_pump (bar)", "flow_pump (l/min)", "torque_sprockets (N·m)",
      "fuel_consumption (kg/h)"], ["rpm", "m/s", "bar", "L/min", "N m", "kg/h"]),
    (["Engine Speed [r/min]", "Forward Velocity [m/s]", "Pump Outlet Pressure [MPa]", "Pump Outlet Flow [m3/h]",
      "Combined Sprocket Torque [N m]", "Fuel Flow Rate [mL/min]"], ["rpm", "m/s", "MPa", "m3/h", "N m", "fuel mL/min"]),
    (["ECU engine speed (rpm)", "GNSS ground speed (km/h)", "Main pump pressure (bar)", "Main pump flow (L/min)",
      "Sprocket torque total (Nm)", "Fuel meter rate (L/h)"], ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
    (["Engine_Speed_RPM", "Speed_Over_Ground_KPH", "Pump_Press_PSI", "Pump_Flow_GPM", "Sprocket_Torque_FTLB",
      "Fuel_Rate_LPH"], ["rpm", "km/h", "psi", "gal/min", "lbf ft", "fuel L/h"]),
    (["engine speed (revs/min)", "travel speed (mph)", "pump pressure (psig)", "pump flow (US gpm)",
      "sprocket torque (lb ft)", "fuel (g/min)"], ["rpm", "mph", "psi", "gal/min", "lbf ft", "g/min"]),
    (["[1] Engine speed - rpm", "[2] Travel speed - km/h", "[3] Pressure P1 - bar", "[4] Flow Q1 - l/min",
      "[5] Torque T1+T2 - Nm", "[6] Fuel - l/h"], ["rpm", "km/h", "bar", "L/min", "N m", "fuel L/h"]),
]


def _table(headers, units, delimiter=","):
    cols = {h: np.asarray(CANONICAL[c]) / FACTORS[u] for h, c, u in zip(headers, (E, V, P, Q, T, F), units, strict=True)}
    return pd.DataFrame(cols).to_csv(index=False, sep=delimiter).encode()


def test_the_corpus_is_large_enough():
    assert len(CORPUS) >= 40 and len({tuple(h) for h, _u in CORPUS}) == len(CORPUS)  # 42 logger header sets


@pytest.mark.parametrize("headers,units", CORPUS, ids=[h[0] for h, _u in CORPUS])
def test_field_table_headers_recognised_and_converted(headers, units):
    df = datasets.load_field_tests(_table(headers, units, ";" if "," in "".join(headers) else ","), name="corpus.csv")
    reading = df.attrs["reading"]
    for header, column, unit in zip(headers, (E, V, P, Q, T, F), units, strict=True):
        assert reading[column]["header"] == header
        assert_allclose(df[column], CANONICAL[column], rtol=1e-9, err_msg=f"{header} as {unit}")
    # derived columns use converted values: p [bar] * Q [L/min] / 600 = kW
    assert_allclose(df["hydraulic_power_kw"], np.multiply(CANONICAL[P], CANONICAL[Q]) / 600, rtol=1e-9)


@pytest.mark.parametrize("headers,units", CORPUS[:8], ids=[h[0] for h, _u in CORPUS[:8]])
def test_raw_log_headers_share_the_synonyms(headers, units):
    """The engine speed, travel speed, pressure and flow headers of the corpus work in a raw log too."""
    n = 40
    cols = {"Time (s)": np.arange(n) * 0.1}
    for header, column, unit in zip(headers[:4], (E, V, P, Q), units[:4], strict=True):
        cols[header] = np.full(n, CANONICAL[column][0] / FACTORS[unit])
    data = pd.DataFrame(cols).to_csv(index=False).encode()
    # a flow header that writes no unit is asked, never assumed (the Logs page's unit choice, --unit)
    asked = unit_from_header(headers[3], quantity_of(Q))[1] is None and headers[3] != Q
    if asked:
        with pytest.raises(InputError, match=rf"column '{Q}': the header '{headers[3]}' does not say its unit"):
            fieldlogs.read_log(data, name="corpus_log.csv")
    log = fieldlogs.read_log(data, name="corpus_log.csv", units={Q: units[3]} if asked else None)
    for column in (E, V, P, Q):
        assert_allclose(log.data[column], CANONICAL[column][0], rtol=1e-9)


def test_raw_log_fuel_lines_without_a_unit_are_asked():
    n = 40
    cols = {"Time (s)": np.arange(n) * 0.1, "Engine speed": np.full(n, 2000.0), "Fuel in": np.full(n, 12.0),
            "Fuel return (L/h)": np.full(n, 6.0)}
    data = pd.DataFrame(cols).to_csv(index=False).encode()
    with pytest.raises(InputError, match="column 'fuel_supply_l_per_min': the header 'Fuel in' does not say its unit"):
        fieldlogs.read_log(data, name="log.csv")
    log = fieldlogs.read_log(data, name="log.csv", units={"fuel_supply_l_per_min": "L/h"})
    assert_allclose(log.data["fuel_supply_l_per_min"], 12.0 / 60) and log.units["fuel_supply_l_per_min"] == "L/h"


def test_words_and_a_unit_recognise_a_header_no_synonym_spells():
    field = datasets.DATASET_TYPES["field"]
    headers = ["Engine speed [rpm]", "Travel speed (km/h)", "Pump pressure (bar)", "Fuel flow (L/h)", "Flow (L/min)",
               "Total sprocket torque (N·m)", "Sprocket speed (rpm)", "Oil temperature (C)"]
    found = datasets.match_columns(headers, field)
    assert found["sprocket_torque_nm"] == "Total sprocket torque (N·m)" and found["pump_flow_l_per_min"] == "Flow (L/min)"
    assert found["engine_speed_rpm"] == "Engine speed [rpm]" and found["sprocket_speed_rpm"] == "Sprocket speed (rpm)"
    # a header naming another column's quantity, or a unit alone, is not taken
    assert set(datasets.match_by_quantity(["Fuel flow (L/min)"], field)) == {"fuel_rate_kg_per_h"}
    assert datasets.match_by_quantity(["Oil temperature (bar)"], field) == {}
    assert datasets.match_by_quantity(["Pressure A (bar)", "Pressure B (bar)"], field) == {}, "two candidates: asked"

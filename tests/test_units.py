"""One reading layer: the units table, header units, text decoding and sniffing, shared by field tables and raw logs."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from collector_model import fieldlogs
from collector_model.errors import InputError
from collector_model.inputs import datasets
from collector_model.inputs.columns import header_key, match_headers
from collector_model.inputs.text import NULL_VALUES, decode_text, sniff_format, utf8_bytes
from collector_model.inputs.units import QUANTITIES, column_units, quantity_of, unit_aliases, unit_from_header

# Factors to the canonical unit, written out by hand (independent of the table under test).
EXPECTED_FACTORS = {
    "rotational_speed": {"rpm": 1.0, "rad/s": 60.0 / (2.0 * np.pi), "Hz": 60.0},
    "torque": {"N m": 1.0, "kN m": 1000.0, "lbf ft": 0.45359237 * 9.80665 * 0.3048},
    "pressure": {"bar": 1.0, "MPa": 10.0, "kPa": 0.01, "Pa": 1e-5, "psi": 0.45359237 * 9.80665 / 0.0254 ** 2 / 1e5},
    "volume_flow": {"L/min": 1.0, "L/h": 1.0 / 60.0, "mL/min": 0.001, "L/s": 60.0, "m3/h": 1000.0 / 60.0,
                    "gal/min": 231 * 2.54 ** 3 / 1000},
    "travel_speed": {"m/s": 1.0, "km/h": 1000.0 / 3600.0, "m/min": 1.0 / 60.0, "mph": 1609.344 / 3600.0},
    "time": {"s": 1.0, "ms": 0.001, "min": 60.0},
    "power": {"kW": 1.0, "W": 0.001, "hp": 550 * 0.45359237 * 9.80665 * 0.3048 / 1000, "PS": 75 * 9.80665 / 1000},
    "specific_fuel": {"g/kWh": 1.0, "kg/kWh": 1000.0},
    "ratio": {"-": 1.0, "%": 0.01},
    # volumetric units: per kg/L of fuel density
    "fuel_mass_rate": {"kg/h": 1.0, "g/h": 0.001, "g/min": 0.06, "g/s": 3.6, "L/h": 1.0, "L/min": 60.0,
                       "mL/min": 0.06, "mL/s": 3.6},
}

# For each quantity shared by both readers: (field-table column, raw-log channel).
SHARED = {
    "rotational_speed": ("engine_speed_rpm", "engine_speed_rpm"),
    "torque": ("sprocket_torque_nm", "sprocket_torque_left_nm"),
    "pressure": ("pump_pressure_bar", "pump_pressure_bar"),
    "volume_flow": ("pump_flow_l_per_min", "pump_flow_l_per_min"),
    "travel_speed": ("travel_speed_m_per_s", "travel_speed_m_per_s"),
}

FIELD = pd.DataFrame({
    "engine_speed_rpm": [1831.0, 1812.0], "travel_speed_m_per_s": [0.116, 0.197], "pump_pressure_bar": [145.0, 146.0],
    "pump_flow_l_per_min": [17.7, 17.5], "sprocket_torque_nm": [711.0, 706.0], "fuel_rate_kg_per_h": [3.37, 3.50],
})


@pytest.fixture(scope="module")
def log_frame():
    return fieldlogs.synthetic_log(seed=4, n_conditions=1, sampling_rate_hz=20.0, noise=False).log.iloc[:400]


def test_table_factors_match_hand_values():
    for quantity, expected in EXPECTED_FACTORS.items():
        assert list(QUANTITIES[quantity]) == list(expected)
        for label, f in expected.items():
            assert QUANTITIES[quantity][label].factor == pytest.approx(f, rel=1e-9)


@pytest.mark.parametrize("quantity,unit", [(q, u) for q in SHARED for u in EXPECTED_FACTORS[q]])
def test_every_unit_works_in_a_field_table_and_a_raw_log(quantity, unit, log_frame):
    factor = EXPECTED_FACTORS[quantity][unit]
    column, channel = SHARED[quantity]
    stem, log_stem = unit_from_header(column)[0], unit_from_header(channel)[0]
    scaled = FIELD.assign(**{column: FIELD[column] / factor})
    # chosen for a header without a unit, or written in the header: the same values
    for frame, chosen in ((scaled.rename(columns={column: stem}), {column: unit}),
                          (scaled.rename(columns={column: f"{stem} [{unit}]"}), None)):
        df = datasets.load_field_tests(frame.to_csv(index=False).encode(), units=chosen)
        assert_allclose(df[column], FIELD[column], rtol=1e-12)
        assert df.attrs["reading"][column]["unit"] == unit
    raw = log_frame.assign(**{channel: log_frame[channel] / factor})
    for frame, chosen in ((raw.rename(columns={channel: log_stem}), {channel: unit}),
                          (raw.rename(columns={channel: f"{log_stem} ({unit})"}), None)):
        log = fieldlogs.read_log(frame, name="units.csv", units=chosen)
        assert_allclose(log.data[channel], log_frame[channel], rtol=1e-12)
        assert log.units[channel] == unit


def test_a_chosen_unit_contradicting_the_header_is_an_error(log_frame):
    table = FIELD.rename(columns={"pump_pressure_bar": "Pressure (MPa)"}).to_csv(index=False).encode()
    with pytest.raises(InputError, match=r"header 'Pressure \(MPa\)' says MPa but bar was chosen"):
        datasets.load_field_tests(table, name="p.csv", units={"pump_pressure_bar": "bar"})
    with pytest.raises(InputError, match=r"column 'pump_pressure_bar'.*says bar but MPa was chosen"):
        datasets.load_field_tests(FIELD.to_csv(index=False).encode(), units={"pump_pressure_bar": "MPa"})
    raw = log_frame.rename(columns={"travel_speed_m_per_s": "GPS speed (km/h)"})
    with pytest.raises(InputError, match=r"says km/h but m/s was chosen"):
        fieldlogs.read_log(raw, name="log.csv", units={"travel_speed_m_per_s": "m/s"})


@pytest.mark.parametrize("unit", list(EXPECTED_FACTORS["time"]))
def test_time_units_of_a_raw_log(unit, log_frame):
    raw = log_frame.assign(time_s=log_frame["time_s"] / EXPECTED_FACTORS["time"][unit]).rename(columns={"time_s": "time"})
    log = fieldlogs.read_log(raw, units={"time_s": unit})
    assert log.sampling_rate_hz == pytest.approx(20.0, rel=1e-9)


def test_fuel_in_litres_per_hour_uses_the_density():
    for unit, per_hour in (("L/h", 1.0), ("L/min", 60.0), ("mL/s", 3.6)):
        volume = FIELD["fuel_rate_kg_per_h"] / 0.84 / per_hour
        table = FIELD.assign(fuel_rate_kg_per_h=volume).rename(columns={"fuel_rate_kg_per_h": f"Fuel ({unit})"})
        df = datasets.load_field_tests(table.to_csv(index=False).encode(), fuel_density_kg_per_l=0.84)
        assert_allclose(df["fuel_rate_kg_per_h"], FIELD["fuel_rate_kg_per_h"], rtol=1e-12)
        assert df.attrs["reading"]["fuel_rate_kg_per_h"]["factor"] == pytest.approx(0.84 * per_hour)


def test_quantity_of_a_canonical_name():
    assert quantity_of("pump_pressure_bar") == "pressure"
    assert quantity_of("travel_speed_m_per_s") == "travel_speed"  # not time, though it ends in _s
    assert quantity_of("fuel_supply_l_per_min") == "volume_flow"
    assert quantity_of("fuel_rate_kg_per_h") == "fuel_mass_rate"
    assert quantity_of("time_s") == "time"
    assert quantity_of("displacement_ratio") == quantity_of("efficiency") == "ratio"
    assert quantity_of("bsfc_g_per_kwh") == "specific_fuel" and quantity_of("engine_power_kw") == "power"
    assert column_units("field") == {}


@pytest.mark.parametrize("header,expected", [
    ("Pressure (MPa)", ("pressure", "MPa")),
    ("Engine speed [1/min]", ("engine_speed", "rpm")),
    ("Fuel in (L/h)", ("fuel_in", "L/h")),
    ("Flow (L/min)", ("flow", "L/min")),
    ("GPS speed km/h", ("gps_speed", "km/h")),
    ("Time [ms]", ("time", "ms")),
    ("Torque L+R (kNm)", ("torque_l_r", "kN m")),
    ("pump_pressure_bar", ("pump_pressure", "bar")),
    ("Comment", ("comment", None)),
])
def test_unit_from_header(header, expected):
    assert unit_from_header(header) == expected


def test_unit_from_header_restricted_to_a_quantity():
    assert unit_from_header("Speed (m/s)", "rotational_speed") == ("speed_m_s", None)
    assert unit_from_header("Speed (m/s)", "travel_speed") == ("speed", "m/s")


def test_memoised_matching_keeps_the_callers_headers_and_its_tables():
    # headers are matched on their text, but the caller's own header objects come back
    headers = pd.Index(["Engine speed (rpm)", 7, "Fuel rate (kg/h)"])
    assert header_key(7) == "7" and quantity_of(7) is None
    first = datasets.match_columns(headers, datasets.NO_LOAD_FUEL)
    again = datasets.match_columns(list(headers), datasets.NO_LOAD_FUEL)
    assert first == again == {"engine_speed_rpm": "Engine speed (rpm)", "fuel_rate_kg_per_h": "Fuel rate (kg/h)"}
    first.clear()  # a caller's change of the answer is not kept
    assert datasets.match_columns(headers, datasets.NO_LOAD_FUEL) == again
    aliases = unit_aliases("pressure")
    with pytest.raises(TypeError):
        aliases["foo"] = "bar"  # shared by every reader: read-only
    assert aliases["mpa"] == "MPa" and not unit_aliases(None)


def test_one_matcher_for_tables_and_logs():
    headers = ["Fuel rate (kg/h)", "Engine speed (L/h)", "engine_speed", "fuel_in_l_per_h"]
    assert header_key("Fuel rate (kg/h)") == header_key("fuel_rate_kg_per_h") == "fuel_rate_kg_h"
    found = match_headers(headers, {"fuel_rate_kg_per_h": ("fuel_rate_kg_per_h",), "engine_speed_rpm": ("engine_speed",),
                                    "fuel_supply_l_per_min": ("fuel_in",)},
                          units={"fuel_supply_l_per_min": {"l_h": "L/h"}})
    # "Engine speed (L/h)" is no engine speed (L/h is no unit of it); the plain header is
    assert found == {"fuel_rate_kg_per_h": (0, None), "engine_speed_rpm": (2, None), "fuel_supply_l_per_min": (3, "L/h")}
    assert match_headers(headers, {"x": ("fuel_rate_kg_per_h",)}, taken=[0]) == {}


def test_same_null_cells_in_tables_and_logs(log_frame):
    for cell in NULL_VALUES:
        table = FIELD.astype(object)
        table.loc[1, "pump_flow_l_per_min"] = cell
        with pytest.raises(InputError, match=r"column 'pump_flow_l_per_min', row 2: blank or NaN cell"):
            datasets.load_field_tests(table.to_csv(index=False).encode(), name="nulls.csv")
        text = log_frame.to_csv(index=False).splitlines()
        cells = text[5].split(",")
        cells[text[0].split(",").index("pump_flow_l_per_min")] = cell
        text[5] = ",".join(cells)
        with pytest.raises(InputError, match=r"column 'pump_flow_l_per_min', row 5: blank, NaN or infinite cell"):
            fieldlogs.read_log(("\n".join(text) + "\n").encode(), name="nulls.csv")


@pytest.mark.parametrize("encoding", ["utf-8", "utf-8-sig", "utf-16"])
def test_both_readers_take_the_same_encodings(encoding, log_frame):
    df = datasets.load_field_tests(FIELD.to_csv(index=False).encode(encoding))
    assert_allclose(df["engine_speed_rpm"], FIELD["engine_speed_rpm"])
    log = fieldlogs.read_log(log_frame.to_csv(index=False).encode(encoding))
    assert_allclose(log.data["engine_speed_rpm"], log_frame["engine_speed_rpm"])


def test_decoding_and_sniffing():
    assert decode_text("a;b\n1,5;2\n".encode("latin-1"), "x.csv") == "a;b\n1,5;2\n"
    assert decode_text("é;b\n".encode("latin-1"), "x.csv") == "é;b\n"  # not UTF-8: Latin-1
    assert sniff_format("a;b\n1,5;2\n") == (";", ",")
    assert sniff_format("a\tb\n1.5\t2\n") == ("\t", ".")
    assert sniff_format("a,b\n1.5,2\n") == (",", ".")
    assert utf8_bytes("\ufeffa,b\n".encode("utf-8")) == b"a,b\n"
    assert utf8_bytes("a,b\n".encode("utf-16")) == b"a,b\n"
    with pytest.raises(InputError, match="Excel workbook"):
        decode_text(b"PK\x03\x04rest", "book.xlsx")

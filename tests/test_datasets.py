"""Tests of collector_model.inputs.datasets: the embedded default files, tolerant CSV reading, units, bad inputs."""

import csv

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose
from scipy.interpolate import PchipInterpolator

from collector_model.errors import InputError
from collector_model.inputs import datasets
from collector_model.inputs.columns import normalise_header
from collector_model.inputs.spec import DATA_DIR

FIELD_CSV = (DATA_DIR / "field_tests.csv").read_bytes()
FIELD_HEADER = FIELD_CSV.decode().splitlines()[0]

# a minimal field table: the required columns only, two rows (Table A1 rows 1 and 2)
MINIMAL = (
    "engine_speed_rpm,travel_speed_m_per_s,pump_pressure_bar,pump_flow_l_per_min,sprocket_torque_nm,fuel_rate_kg_per_h\n"
    "1831,0.116,145,17.7,711,3.37\n"
    "1812,0.197,145,17.7,706,3.50\n"
)
# The same table with headers that name no unit, so that a unit can be chosen for them.
UNITLESS = MINIMAL.replace(MINIMAL.splitlines()[0], "engine_speed,travel_speed,pump_pressure,pump_flow,sprocket_torque,fuel_rate")


def raw_rows(name):
    with open(DATA_DIR / name, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


# --- the embedded ds dataset -------------------------------------------------------------------


def test_default_datasets_load(ds):
    assert len(ds.field) == 36
    assert len(ds.hydraulic) == 9
    assert len(ds.no_load) == 21
    assert len(ds.full_load) == 11
    assert len(ds.hst_reference) == 25  # 0-1 in steps of 0.05, with the identified tail at 0.825-0.975
    assert sorted(ds.field["field"].unique()) == ["A", "B", "C", "D"]
    for key, frame in [("field", ds.field), ("hydraulic", ds.hydraulic)]:
        assert ds.sources[key] == f"default: data/{datasets.DATASET_TYPES[key].default_file}"
        assert frame.attrs["source"] == datasets.DATASET_TYPES[key].default_file


def test_default_field_table_equals_the_csv(ds):
    rows = raw_rows("field_tests.csv")
    for column in ("engine_speed_rpm", "travel_speed_m_per_s", "fuel_rate_kg_per_h", "engine_power_kw"):
        assert_allclose(ds.field[column], [float(r[column]) for r in rows], rtol=0, atol=0)
    # Table A1 first and last rows as printed in the article
    first, last = ds.field.iloc[0], ds.field.iloc[-1]
    assert (first["engine_speed_rpm"], first["fuel_rate_kg_per_h"], first["engine_power_kw"]) == (1831.0, 3.37, 7.87)
    assert (last["engine_speed_rpm"], last["fuel_rate_kg_per_h"], last["engine_power_kw"]) == (2402.0, 5.05, 13.02)


def test_reconstructed_files_are_labelled_reconstructed():
    for key in ("no_load", "full_load", "hst_reference"):
        assert "reconstructed" in datasets.DATASET_TYPES[key].default_file


def test_default_full_load_curve_published_points(ds):
    fl = ds.full_load.set_index("engine_speed_rpm")
    # Table 2: maximum torque 105 N m at 1700 rpm; rated 25.4 kW at 2600 rpm; idle 1000, maximum 2800 rpm
    assert fl.loc[1700.0, "torque_nm"] == 105.0
    assert fl["torque_nm"].max() == 105.0
    assert fl.loc[2600.0, "power_kw"] == pytest.approx(25.4, abs=0.01)
    assert (fl.index.min(), fl.index.max()) == (1000.0, 2800.0)
    # power column consistent with torque: P = 2 pi T N / 60000
    assert_allclose(fl["power_kw"], 2 * np.pi * fl["torque_nm"] * fl.index / 60000, atol=6e-4)


# --- HST reference curve (reconstructed) ----------------------------------------------------------


@pytest.fixture(scope="module")
def hst_pchip():
    rows = raw_rows("hst_reference_efficiency_reconstructed.csv")
    x = np.array([float(r["displacement_ratio"]) for r in rows])
    e = np.array([float(r["efficiency"]) for r in rows])
    return PchipInterpolator(x, e)


def test_hst_reference_peaks_near_70_percent(hst_pchip):
    x = np.linspace(0, 1, 10001)
    e = hst_pchip(x)
    assert x[np.argmax(e)] == pytest.approx(0.70, abs=0.02)
    # rising non-linearly up to the peak, then falling gradually
    assert np.all(np.diff(e[x <= 0.69]) > 0)
    assert np.all(np.diff(e[x >= 0.71]) < 0)


def test_hst_reference_loses_2p5_percent_from_70_to_80(hst_pchip):
    loss = 1 - hst_pchip(0.8) / hst_pchip(0.7)
    assert loss == pytest.approx(0.025, abs=0.002)


def test_hst_reference_scaled_passes_through_field_points(hst_pchip):
    # field efficiencies P_d / (P_e - P_h / eta_h) with eta_h = 0.72 (docs/model.md), factor by least squares
    rows = raw_rows("field_tests.csv")
    col = lambda c: np.array([float(r[c]) for r in rows])  # noqa: E731
    x = col("travel_speed_m_per_s") / (0.9 * col("engine_speed_rpm") / 2600)
    eta = col("driving_power_kw") / (col("engine_power_kw") - col("hydraulic_power_kw") / 0.72)
    assert 0.10 < x.min() and x.max() < 0.56  # the field covers 12-54 % displacement
    ref = hst_pchip(x)
    s = ref @ eta / (ref @ ref)
    assert s == pytest.approx(0.923, abs=0.005)
    resid = eta - s * ref
    r2 = 1 - np.sum(resid**2) / np.sum((eta - eta.mean()) ** 2)
    assert r2 > 0.9
    assert np.sqrt(np.mean(resid**2)) < 0.03


# --- column matching ----------------------------------------------------------------------------------


def test_normalise_header():
    assert normalise_header("Fuel rate (kg/h)") == "fuel_rate_kg_h"
    assert normalise_header("\ufeff Engine Speed [rpm] ") == "engine_speed_rpm"
    assert normalise_header("Displacement (%)") == "displacement_pct"


def test_synonym_headers_are_matched():
    text = ("rpm,travel_speed,pressure,flow,torque,fuel\n"
            "1831,0.116,145,17.7,711,3.37\n1812,0.197,145,17.7,706,3.50\n")
    df = datasets.load_field_tests(text.encode(), name="synonyms.csv")
    assert_allclose(df["engine_speed_rpm"], [1831.0, 1812.0])
    assert_allclose(df["fuel_rate_kg_per_h"], [3.37, 3.50])
    assert_allclose(df["sprocket_torque_nm"], [711.0, 706.0])


def test_headers_with_units_in_brackets_are_matched():
    # Table A1's own header spellings, units in brackets
    text = ("Engine speed (rpm),Travel speed (m/s),Pump pressure (bar),Pump flow (L/min),Total sprocket torque (Nm),"
            "Fuel rate (kg/h)\n1831,0.116,145,17.7,711,3.37\n1812,0.197,145,17.7,706,3.50\n")
    df = datasets.load_field_tests(text.encode(), name="table_a1.csv")
    assert_allclose(df["fuel_rate_kg_per_h"], [3.37, 3.50])
    assert_allclose(df["travel_speed_m_per_s"], [0.116, 0.197])
    assert_allclose(df["pump_flow_l_per_min"], [17.7, 17.7])


def test_column_map_overrides_matching():
    text = "N,v,p,q,T,F\n1831,0.116,145,17.7,711,3.37\n1812,0.197,145,17.7,706,3.50\n"
    mapping = {"engine_speed_rpm": "N", "travel_speed_m_per_s": "v", "pump_pressure_bar": "p",
               "pump_flow_l_per_min": "q", "sprocket_torque_nm": "T", "fuel_rate_kg_per_h": "F"}
    df = datasets.load_field_tests(text.encode(), name="short.csv", column_map=mapping)
    assert_allclose(df["pump_pressure_bar"], [145.0, 145.0])
    with pytest.raises(InputError, match=r"file 'short.csv', column 'fuel_rate_kg_per_h': mapped column 'G' is not in"):
        datasets.load_field_tests(text.encode(), name="short.csv", column_map={**mapping, "fuel_rate_kg_per_h": "G"})


def test_derived_columns_of_a_minimal_field_table():
    df = datasets.load_field_tests(MINIMAL.encode(), name="minimal.csv")
    assert list(df["field"]) == ["all", "all"]
    # sprocket speed 60 V / (pi D), hydraulic power p Q / 600, driving power 2 pi T N_d / 60000
    n_d = 60 * np.array([0.116, 0.197]) / (np.pi * 0.191)
    assert_allclose(df["sprocket_speed_rpm"], n_d)
    assert_allclose(df["hydraulic_power_kw"], [145 * 17.7 / 600] * 2)
    assert_allclose(df["driving_power_kw"], 2 * np.pi * np.array([711.0, 706.0]) * n_d / 60000)


# --- units ---------------------------------------------------------------------------------------------


def test_fuel_in_litres_per_hour_uses_density():
    df = datasets.load_field_tests(UNITLESS.encode(), units={"fuel_rate_kg_per_h": "L/h"}, fuel_density_kg_per_l=0.84)
    assert_allclose(df["fuel_rate_kg_per_h"], [3.37 * 0.84, 3.50 * 0.84])
    default_density = datasets.load_field_tests(UNITLESS.encode(), units={"fuel_rate_kg_per_h": "L/h"})
    assert_allclose(default_density["fuel_rate_kg_per_h"], [3.37 * 0.835, 3.50 * 0.835])


def test_pressure_in_mpa_and_speed_in_km_per_h():
    text = UNITLESS.replace("145,", "14.5,").replace("0.116", "0.4176").replace("0.197", "0.7092")
    df = datasets.load_field_tests(text.encode(), units={"pump_pressure_bar": "MPa", "travel_speed_m_per_s": "km/h"})
    assert_allclose(df["pump_pressure_bar"], [145.0, 145.0])
    # 0.4176 km/h / 3.6 = 0.116 m/s
    assert_allclose(df["travel_speed_m_per_s"], [0.116, 0.197])
    # derived quantities use the converted values
    assert_allclose(df["hydraulic_power_kw"], [145 * 17.7 / 600] * 2)


def test_canonical_unit_is_a_no_op():
    df = datasets.load_field_tests(MINIMAL.encode(), units={"pump_pressure_bar": "bar", "fuel_rate_kg_per_h": "kg/h"})
    assert_allclose(df["pump_pressure_bar"], [145.0, 145.0])
    assert_allclose(df["fuel_rate_kg_per_h"], [3.37, 3.50])


def test_unknown_unit_and_implausible_density_rejected():
    with pytest.raises(InputError, match=r"'pump_pressure_bar': unknown unit 'atm' \(expected one of bar, MPa, kPa, Pa, psi"):
        datasets.load_field_tests(MINIMAL.encode(), name="m.csv", units={"pump_pressure_bar": "atm"})
    with pytest.raises(InputError, match=r"column 'fuel_rate_kg_per_h': fuel density 1.5 kg/L is implausible"):
        datasets.load_field_tests(UNITLESS.encode(), units={"fuel_rate_kg_per_h": "L/h"}, fuel_density_kg_per_l=1.5)


def test_unit_for_column_without_choices_rejected():
    with pytest.raises(InputError, match="unknown unit 'krpm'"):
        datasets.load_field_tests(MINIMAL.encode(), units={"engine_speed_rpm": "krpm"})


# --- bad inputs ---------------------------------------------------------------------------------------


def test_missing_required_column_named():
    text = MINIMAL.replace(",fuel_rate_kg_per_h", ",comment")
    with pytest.raises(InputError, match=r"file 'nofuel.csv': missing required column\(s\) fuel_rate_kg_per_h"):
        datasets.load_field_tests(text.encode(), name="nofuel.csv")


def test_text_in_numeric_cell_names_row_and_column():
    bad = FIELD_CSV.decode().splitlines()
    cells = bad[5].split(",")
    cells[4] = "17,7".replace(",", "x")  # pump flow of data row 5 is '17x7'
    bad[5] = ",".join(cells)
    with pytest.raises(InputError, match=r"file 'field.csv', column 'pump_flow_l_per_min', row 5: "
                                         r"text '17x7' where a number belongs"):
        datasets.load_field_tests("\n".join(bad).encode(), name="field.csv")


def test_blank_cell_names_rows():
    lines = MINIMAL.splitlines()
    lines[2] = lines[2].replace(",706,", ",,")
    lines.append("1792,0.315,144,17.6,,3.71")
    with pytest.raises(InputError, match=r"column 'sprocket_torque_nm', rows 2, 3: blank or NaN cell"):
        datasets.load_field_tests("\n".join(lines).encode(), name="blank.csv")


def test_duplicated_column_rejected():
    text = MINIMAL.replace("pump_flow_l_per_min", "pump_pressure_bar")
    with pytest.raises(InputError, match=r"file 'dup.csv'.*: duplicated column name\(s\)(?: in the header)?: pump_pressure_bar"):
        datasets.load_field_tests(text.encode(), name="dup.csv")
    # duplicates after normalisation count too
    text = MINIMAL.replace("pump_flow_l_per_min", "Pump Pressure (bar)")
    with pytest.raises(InputError, match="duplicated column"):
        datasets.load_field_tests(text.encode(), name="dup.csv")


def test_value_outside_plausible_range_named():
    text = MINIMAL.replace("0.197", "4.0")
    with pytest.raises(InputError, match=r"column 'travel_speed_m_per_s', row 2: value 4 is outside the plausible range"):
        datasets.load_field_tests(text.encode(), name="fast.csv")
    with pytest.raises(InputError, match=r"row 1: value 0 is outside"):
        datasets.load_field_tests(MINIMAL.replace("1831", "0").encode(), name="zero.csv")


def test_ragged_row_rejected():
    text = MINIMAL + "1792,0.315,144,17.6,702,3.71,9.29,extra\n"
    with pytest.raises(InputError, match=r"file 'ragged.csv', row 3: the file is not a regular table"):
        datasets.load_field_tests(text.encode(), name="ragged.csv")


def test_semicolon_delimiter_with_decimal_commas_accepted(ds):
    lines = FIELD_CSV.decode().splitlines()
    text = "\n".join([lines[0].replace(",", ";")] + [ln.replace(",", ";").replace(".", ",") for ln in lines[1:]])
    df = datasets.load_field_tests(text.encode(), name="semicolon.csv")
    pd.testing.assert_frame_equal(df, ds.field, check_like=True, check_exact=False, rtol=1e-15,
                                  check_dtype=False)


def test_tab_delimiter_accepted(ds):
    text = FIELD_CSV.decode().replace(",", "\t")
    df = datasets.load_field_tests(text.encode(), name="tabs.tsv")
    assert_allclose(df["fuel_rate_kg_per_h"], ds.field["fuel_rate_kg_per_h"])


def test_utf8_bom_and_utf16_accepted(ds):
    for data in (b"\xef\xbb\xbf" + FIELD_CSV, FIELD_CSV.decode().encode("utf-16")):
        df = datasets.load_field_tests(data, name="bom.csv")
        assert df.columns[1] == "engine_speed_rpm"
        assert_allclose(df["engine_speed_rpm"], ds.field["engine_speed_rpm"])


def test_excel_and_binary_files_rejected():
    with pytest.raises(InputError, match=r"file 'book.xlsx': this is an Excel workbook, not a CSV file"):
        datasets.load_field_tests(b"PK\x03\x04\x14\x00\x06\x00" + bytes(200), name="book.xlsx")
    with pytest.raises(InputError, match=r"file 'old.xls': this is an Excel workbook"):
        datasets.load_field_tests(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + bytes(100), name="old.xls")
    with pytest.raises(InputError, match="the file is binary, not text"):
        datasets.load_field_tests(b"\x01\x02\x03\x04abc" * 50, name="blob.bin")
    with pytest.raises(InputError, match=r"file 'empty.csv': the file is empty"):
        datasets.load_field_tests(b"  \n", name="empty.csv")


def test_unreadable_path_rejected(tmp_path):
    with pytest.raises(InputError, match="cannot read the file"):
        datasets.load_field_tests(tmp_path / "absent.csv")


def test_file_object_and_path_sources(tmp_path, ds):
    path = tmp_path / "copy.csv"
    path.write_bytes(FIELD_CSV)
    from_path = datasets.load_field_tests(path)
    assert from_path.attrs["source"] == "copy.csv"
    with open(path, "rb") as fh:
        from_file = datasets.load_field_tests(fh)
    pd.testing.assert_frame_equal(from_path, from_file)
    pd.testing.assert_frame_equal(from_path, ds.field)


def test_full_load_speeds_must_increase():
    text = "engine_speed_rpm,torque_nm,bsfc_g_per_kwh\n1000,92,403\n2000,103,323\n1900,100,324\n"
    with pytest.raises(InputError, match=r"file 'fl.csv', column 'engine_speed_rpm', row 3: values must increase"):
        datasets.load_full_load_curve(text.encode(), name="fl.csv")


def test_full_load_needs_torque_or_power():
    text = "engine_speed_rpm,bsfc_g_per_kwh\n1000,403\n2000,323\n"
    with pytest.raises(InputError, match="needs at least one of the columns torque_nm or power_kw"):
        datasets.load_full_load_curve(text.encode(), name="fl.csv")


def test_min_rows_enforced():
    with pytest.raises(InputError, match=r"file 'nl.csv': the file has 1 data row\(s\) \(expected at least 2"):
        datasets.load_no_load_fuel(b"engine_speed_rpm,fuel_rate_kg_per_h\n1000,0.9\n", name="nl.csv")


def test_hydraulic_tests_from_pressure_and_flow():
    text = "engine_speed_rpm,pump_pressure_bar,pump_flow_l_per_min,engine_power_kw\n1905,150,18,5.78\n"
    df = datasets.load_hydraulic_tests(text.encode())
    assert_allclose(df["hydraulic_power_kw"], [150 * 18 / 600])
    text = "engine_speed_rpm,pump_pressure_bar,engine_power_kw\n1905,150,5.78\n"
    with pytest.raises(InputError, match=r"column 'pump_flow_l_per_min': pump pressure is given without pump flow"):
        datasets.load_hydraulic_tests(text.encode(), name="h.csv")


def test_with_table_leaves_original_untouched(ds):
    other = ds.field.head(3)
    changed = ds.with_table("field", other, "upload: three.csv")
    assert len(changed.field) == 3 and changed.sources["field"] == "upload: three.csv"
    assert len(ds.field) == 36 and ds.sources["field"].startswith("default:")


def test_template_csv_round_trips():
    for key in datasets.DATASET_TYPES:
        text = datasets.template_csv(key)
        df = datasets.LOADERS[key](text.encode(), name=f"{key}.csv")
        assert len(df) == 2

"""A corpus of bad (and awkward but valid) input files, built in code so every byte is visible here.

Each case: name, dataset type, file name, content bytes, and a regular expression the error
message must match (None: the file is valid and must load).
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass

from collector_model.inputs.spec import DATA_DIR

FIELD = (DATA_DIR / "field_tests.csv").read_text(encoding="utf-8")
HEADER, *ROWS = FIELD.strip().splitlines()


@dataclass(frozen=True)
class Case:
    name: str
    dataset: str
    filename: str
    content: bytes
    message: str | None


def _field(rows, header=HEADER):
    return ("\n".join([header, *rows]) + "\n").encode("utf-8")


def _replace_cell(row_index, column, value):
    cols = HEADER.split(",")
    rows = [r.split(",") for r in ROWS]
    rows[row_index][cols.index(column)] = value
    return _field([",".join(r) for r in rows])


def _xlsx():
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("[Content_Types].xml", "<Types/>")
        z.writestr("xl/workbook.xml", "<workbook/>")
    return buf.getvalue()


def _semicolon_decimal_comma():
    out = [HEADER.replace(",", ";")]
    for r in ROWS:
        out.append(";".join(c.replace(".", ",") for c in r.split(",")))
    return ("\n".join(out) + "\n").encode("utf-8")


def _semicolon_with_dot_decimal(row_index, column, value):
    """The decimal-comma version of the field table with one cell written with a '.' decimal mark."""
    lines = _semicolon_decimal_comma().decode().split("\n")
    cells = lines[row_index + 1].split(";")
    cells[HEADER.split(",").index(column)] = value
    lines[row_index + 1] = ";".join(cells)
    return "\n".join(lines).encode()


def _one_speed():
    cols = HEADER.split(",")
    rows = [r.split(",") for r in ROWS]
    for r in rows:
        r[cols.index("engine_speed_rpm")] = "2000.0"
    return _field([",".join(r) for r in rows])


CASES = [
    Case("empty file", "field", "empty.csv", b"", r"file 'empty\.csv': the file is empty"),
    Case("whitespace only", "field", "blank.csv", b"  \n\n", r"the file is empty"),
    Case("header only", "field", "header.csv", (HEADER + "\n").encode(), r"has 0 data row\(s\)"),
    Case("semicolons and decimal commas", "field", "semicolon.csv", _semicolon_decimal_comma(), None),
    Case("UTF-8 with BOM", "field", "bom.csv", b"\xef\xbb\xbf" + FIELD.encode("utf-8"), None),
    Case("Latin-1 text cell", "field", "latin1.csv",
         _field([r.replace("A,", "Feld \xe4,", 1) for r in ROWS]).decode("utf-8").encode("latin-1"), None),
    Case("UTF-16", "field", "utf16.csv", FIELD.encode("utf-16"), None),
    Case("Excel renamed .csv", "field", "book.csv", _xlsx(), r"Excel workbook, not a CSV file"),
    Case("old Excel renamed .csv", "field", "old.csv", b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + b"\x00" * 100,
         r"Excel workbook"),
    Case("binary garbage", "field", "noise.csv", bytes(range(256)) * 20, r"binary, not text"),
    Case("missing required column", "field", "nofuel.csv",
         _field([",".join(r.split(",")[:9] + r.split(",")[10:]) for r in ROWS],
                ",".join(HEADER.split(",")[:9] + HEADER.split(",")[10:])),
         r"missing required column\(s\) fuel_rate_kg_per_h"),
    Case("duplicated column", "field", "dupe.csv",
         _field([r + ",1" for r in ROWS], HEADER + ",pump_pressure_bar"),
         r"duplicated column name\(s\) in the header: pump_pressure_bar"),
    Case("text in numeric cell", "field", "text.csv", _replace_cell(4, "pump_pressure_bar", "n/a bar"),
         r"column 'pump_pressure_bar', row 5: text 'n/a bar' where a number belongs"),
    Case("blank cell", "field", "blankcell.csv", _replace_cell(2, "fuel_rate_kg_per_h", ""),
         r"column 'fuel_rate_kg_per_h', row 3: blank or NaN cell"),
    Case("NaN cell", "field", "nan.csv", _replace_cell(7, "sprocket_torque_nm", "NaN"),
         r"column 'sprocket_torque_nm', row 8: blank or NaN cell"),
    Case("inf cell", "field", "inf.csv", _replace_cell(0, "pump_flow_l_per_min", "inf"),
         r"column 'pump_flow_l_per_min', row 1: infinite value"),
    Case("zero engine speed", "field", "zero.csv", _replace_cell(3, "engine_speed_rpm", "0"),
         r"column 'engine_speed_rpm', row 4: value 0 is outside the plausible range"),
    Case("negative travel speed", "field", "neg.csv", _replace_cell(1, "travel_speed_m_per_s", "-0.2"),
         r"column 'travel_speed_m_per_s', row 2: value -0.2 is outside the plausible range"),
    Case("pressure above sensor range", "field", "p.csv", _replace_cell(5, "pump_pressure_bar", "400"),
         r"column 'pump_pressure_bar', row 6: value 400 is outside .* <= 250"),
    Case("ragged row", "field", "ragged.csv", _field(ROWS[:3] + [ROWS[3] + ",1,2,3"] + ROWS[4:]),
         r"not a regular table"),
    Case("extremely long line", "field", "long.csv", _field(ROWS[:2] + ["9" * 2_000_000] + ROWS[2:]),
         r"row 3: blank or NaN cell|not a regular table"),
    Case("extremely long header", "field", "longheader.csv", _field(ROWS, HEADER + "," + "x" * 200_000),
         r"header line is too long"),
]

HYDRAULIC = (DATA_DIR / "hydraulic_tests.csv").read_text(encoding="utf-8")


def _insert(text, line, column, char):
    """``text`` with ``char`` appended to cell ``column`` (0-based) of line ``line`` (0 = the header)."""
    lines = text.strip().split("\n")
    cells = lines[line].split(",")
    cells[column] += char
    lines[line] = ",".join(cells)
    return ("\n".join(lines) + "\n").encode("utf-8")


_WHERE = r"file '{}', column '{}', row {}: {} U\+{}"

# Control characters are refused where they are, naming the column, the row (0: the header) and the code point.
CASES += [
    Case("BEL in a text cell", "field", "bel.csv", _insert(FIELD, 3, 0, "\x07"),
         _WHERE.format(r"bel\.csv", "field", 3, "a control character", "0007")),
    Case("ESC in a number, first row", "field", "esc.csv", _insert(FIELD, 1, 4, "\x1b[31m"),
         _WHERE.format(r"esc\.csv", "pump_flow_l_per_min", 1, "a control character", "001B")),
    Case("DEL in the last row", "field", "del.csv", _insert(FIELD, len(ROWS), 10, "\x7f"),
         _WHERE.format(r"del\.csv", "engine_power_kw", len(ROWS), "a control character", "007F")),
    Case("C1 control (NEL)", "field", "nel.csv", _insert(FIELD, 20, 2, "\x85"),
         _WHERE.format(r"nel\.csv", "travel_speed_m_per_s", 20, "a control character", "0085")),
    Case("line separator in a cell", "field", "ls.csv", _insert(FIELD, 7, 0, "a\u2028b"),
         _WHERE.format(r"ls\.csv", "field", 7, "a line separator", "2028")),
    Case("paragraph separator in the header", "field", "ps.csv", _insert(FIELD, 0, 3, "\u2029"),
         _WHERE.format(r"ps\.csv", r"pump_pressure_bar\{U\+2029\}", 0, "a paragraph separator", "2029") + " in the header"),
    Case("vertical tab after blank lines", "field", "vt.csv", b"\n\n  \n" + _insert(FIELD, 2, 1, "\x0b"),
         _WHERE.format(r"vt\.csv", "engine_speed_rpm", 2, "a control character", "000B")),
    Case("form feed in a hydraulic table", "hydraulic", "ff.csv", _insert(HYDRAULIC, 2, 1, "\x0c"),
         _WHERE.format(r"ff\.csv", HYDRAULIC.split(",")[1], 2, "a control character", "000C")),
    Case("C1 control from a Latin-1 byte", "hydraulic", "c1.csv",
         # 0x81 is undefined in Windows-1252, so the file is read as Latin-1, where it is a C1 control
         b"\n".join(line + b"\x81" if i == 1 else line for i, line in enumerate(HYDRAULIC.encode().split(b"\n"))),
         r"file 'c1\.csv', column 'hydraulic_efficiency', row 1: a control character U\+0081"),
    Case("Windows-1252 quotes and dashes", "field", "cp1252.csv",
         _field([r.replace("A,", "\u201cA\u201d \u2013 \u20ac,", 1) for r in ROWS]).decode("utf-8").encode("cp1252"), None),
]

# In a file of ',' decimals, a '.' decimal cell is blamed on its own row (first, middle and last), not on the others.
_DOT = r"column '{}', row {}: '{}' is written with a '.' decimal mark; this file's decimal mark is ','"
CASES += [
    Case("decimal comma, '.' in the first row", "field", "dot_first.csv",
         _semicolon_with_dot_decimal(0, "pump_pressure_bar", "145.5"), _DOT.format("pump_pressure_bar", 1, r"145\.5")),
    Case("decimal comma, '.' in a middle row", "field", "dot_middle.csv",
         _semicolon_with_dot_decimal(17, "fuel_rate_kg_per_h", "3.4"), _DOT.format("fuel_rate_kg_per_h", 18, r"3\.4")),
    Case("decimal comma, '.' in the last row", "field", "dot_last.csv",
         _semicolon_with_dot_decimal(len(ROWS) - 1, "engine_power_kw", "7.5e0"),
         _DOT.format("engine_power_kw", len(ROWS), r"7\.5e0")),
    Case("decimal comma, text in the last row", "field", "text_last.csv",
         _semicolon_with_dot_decimal(len(ROWS) - 1, "travel_speed_m_per_s", "fast"),
         rf"column 'travel_speed_m_per_s', row {len(ROWS)}: text 'fast' where a number belongs"),
]

def fuel_of_field_scaled(field, factor):
    """The study's field table with the fuel of one field multiplied by ``factor``."""
    cols = HEADER.split(",")
    rows = [r.split(",") for r in ROWS]
    for r in rows:
        if r[cols.index("field")] == field:
            r[cols.index("fuel_rate_kg_per_h")] = repr(factor * float(r[cols.index("fuel_rate_kg_per_h")]))
    return _field([",".join(r) for r in rows])


# Cases that load but cannot be calibrated: the message comes from the fit.
CALIBRATION_CASES = [
    Case("one row", "field", "one.csv", _field(ROWS[:1]), r"cannot fit a Willans line|needs at least"),
    Case("all rows at one engine speed", "field", "onespeed.csv", _one_speed(),
         r"cannot fit a Willans line: engine speed takes 1 distinct value"),
    Case("efficiency above 1", "hydraulic", "eff.csv",
         b"engine_speed_rpm,hydraulic_power_kw,engine_power_kw\n1900,3.07,4.30\n2260,5.2,5.07\n2570,4.23,5.88\n",
         r"row 2: hydraulic efficiency P_h / P_e is impossible \(1\.026\)"),
    Case("negative no-load fuel identified", "field", "b_fuel_high.csv", fuel_of_field_scaled("B", 1.5),
         r"b_fuel_high.csv', column 'willans.no_load': the calibration identified from these tables is not "
         r"physically plausible: 'willans.no_load' reaches -0\.6"),
]


def million_row_field_csv(n_rows=1_000_000):
    """A valid field CSV of ``n_rows`` rows (the study's rows repeated)."""
    body = "\n".join(ROWS) + "\n"
    reps = -(-n_rows // len(ROWS))
    text = HEADER + "\n" + body * reps
    return text.encode("utf-8")


def log_cases():
    """Bad raw logs (built from a small synthetic log): name, file name, bytes, message."""
    from collector_model import fieldlogs

    text = fieldlogs.write_log_csv(fieldlogs.synthetic_log(seed=1, n_conditions=2, sampling_rate_hz=50.0).log).decode()
    header, *rows = text.splitlines()
    join = lambda lines: ("\n".join(lines) + "\n").encode()  # noqa: E731
    time_of = lambda row: row.split(",", 1)[0]  # noqa: E731
    return [
        Case("log: empty", "log", "empty_log.csv", b"", r"the file is empty"),
        Case("log: header only", "log", "header_log.csv", join([header]), r"has a header but no data rows"),
        Case("log: unsorted time", "log", "unsorted_log.csv", join([header, *rows[:100], rows[50], *rows[100:]]),
             r"row 101: time goes backwards"),
        Case("log: duplicated time stamp", "log", "dupe_log.csv",
             join([header, *rows[:10], time_of(rows[9]) + "," + rows[10].split(",", 1)[1], *rows[11:]]),
             r"duplicated time stamp .* with different values"),
        Case("log: no time column", "log", "notime_log.csv",
             join([line.split(",", 1)[1] for line in [header, *rows]]), r"no time column found"),
        Case("log: text in a channel", "log", "text_log.csv",
             join([header, *rows[:20], rows[20].replace(",", ",abc", 1), *rows[21:]]), r"row 21: text 'abc"),
        Case("log: control character in a label", "log", "bel_log.csv",
             join([header, *rows[:30], rows[30] + "\x07", *rows[31:]]),
             r"file 'bel_log\.csv', column 'label', row 31: a control character U\+0007 in a cell"),
        Case("log: line separator in the last row", "log", "ls_log.csv", join([header, *rows[:-1], rows[-1] + "\u2028"]),
             rf"column 'label', row {len(rows)}: a line separator U\+2028"),
        Case("log: control character in the header", "log", "esc_log.csv",
             join([header.replace("engine_speed_rpm", "engine_speed\x1b_rpm"), *rows]),
             r"column 'engine_speed\{U\+001B\}_rpm', row 0: a control character U\+001B in the header"),
        Case("log: C1 control in a number", "log", "c1_log.csv",
             join([header, rows[0].replace(",", ",\u009b", 1), *rows[1:]]),
             r"column 'engine_speed_rpm', row 1: a control character U\+009B"),
        Case("log: '.' decimal in a decimal-comma log", "log", "dot_log.csv",
             join([line.replace(",", ";").replace(".", ",") for line in [header, *rows[:40]]] + [rows[40].replace(",", ";")]
                  + [line.replace(",", ";").replace(".", ",") for line in rows[41:]]),
             # every channel of row 41 has '.' decimals; which one is named first depends on the parser's threads
             r"column '[a-z_]+', row 41: '-?\d+\.\d+' is written with a '\.' decimal mark"),
        Case("log: DEL far into the file", "log", "del_log.csv",
             join([header, *rows[:-3], "\x7f" + rows[-3], *rows[-2:]]), rf"column 'time_s', row {len(rows) - 2}: .*U\+007F"),
    ]


# ---------------------------------------------------------------------------------------------------------------
# Column formats: Parquet, Feather and MDF4 files crafted or mistyped, refused before any conversion
# ---------------------------------------------------------------------------------------------------------------

def column_log():
    from collector_model import fieldlogs

    return fieldlogs.synthetic_log(seed=4, n_conditions=2, sampling_rate_hz=20.0, field="A").log


def _arrow(frame, **replace):
    """The log as an Arrow table, columns of ``replace`` swapped for the arrays given."""
    import pyarrow as pa

    table = pa.Table.from_pandas(frame, preserve_index=False)
    for column, array in replace.items():
        table = table.set_column(table.schema.get_field_index(column), column, array)
    return table


def _parquet_bytes(table, **options):
    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, **options)
    return buf.getvalue()


def _feather_bytes(table):
    import pyarrow.feather as feather

    buf = io.BytesIO()
    feather.write_feather(table, buf, compression="uncompressed")
    return buf.getvalue()


def crafted_feather_offsets(frame):
    """A Feather log whose label column's string offsets point past its data (all but the last, which the
    cheap checks look at): pyarrow's conversion of it reads outside the buffer."""
    import numpy as np
    import pyarrow as pa

    n = len(frame)
    data = bytearray(_feather_bytes(_arrow(frame.drop(columns=["label"])).append_column("label", pa.array(["L"] * n))))
    offsets = np.arange(n + 1, dtype=np.int32)
    at = data.find(offsets.tobytes())
    offsets[1:-1] = 2**30 + 7 * np.arange(1, n)
    data[at:at + offsets.nbytes] = offsets.tobytes()
    return bytes(data)


def _mdf_bytes(frame):
    import tempfile
    from pathlib import Path

    from asammdf import MDF, Signal

    t = frame["time_s"].to_numpy()
    mdf = MDF(version="4.10")
    mdf.append([Signal(frame["engine_speed_rpm"].to_numpy(), t, name="Engine speed", unit="rpm")])
    with tempfile.TemporaryDirectory() as tmp:
        mdf.save(Path(tmp) / "x.mf4", overwrite=True)
        mdf.close()
        return (Path(tmp) / "x.mf4").read_bytes()


def _mdf_text_bytes(frame):
    """An MDF4 log with a variable-length text channel ``field`` (as loggers write labels), and where its
    records and samples lie: ``(bytes, first record, record size, offset of the text offset in a record,
    first sample)`` [bytes]."""
    import re
    import tempfile
    from pathlib import Path

    import numpy as np
    from asammdf import MDF, Signal

    t = frame["time_s"].to_numpy()
    mdf = MDF(version="4.10")
    mdf.append([Signal(frame["engine_speed_rpm"].to_numpy(), t, name="Engine speed", unit="rpm"),
                Signal(np.array([s.encode() for s in frame["field"].astype(str)]), t, name="field", encoding="utf-8")])
    with tempfile.TemporaryDirectory() as tmp:
        mdf.save(Path(tmp) / "x.mf4", overwrite=True)
        mdf.close()
        data = (Path(tmp) / "x.mf4").read_bytes()
    (records,), (samples,) = ([m.start() + 24 for m in re.finditer(tag, data)] for tag in (b"##DT", b"##SD"))
    return data, records, 24, 16, samples  # records: time (f8), engine speed (f8), offset of the text (u8)


_TEXT_OUTSIDE = (r"file '{}', column 'field': the samples of the text channel do not lie inside its signal data "
                 r"\(the file is damaged or crafted\)")


def _mdf_text_patched(*edits):
    """The MDF4 log of :func:`_mdf_text_bytes` with ``(where, bytes)`` edits; ``where`` is a function of the
    layout ``(first record, record size, offset of the text offset in a record, first sample, the bytes)``."""
    data, *layout = _mdf_text_bytes(column_log())
    out = bytearray(data)
    for where, value in edits:
        at = where(*layout, data)
        out[at:at + len(value)] = value
    return bytes(out)


def _text_offset_of(k):
    """Where record k keeps the offset of its text sample."""
    return lambda records, size, at, samples, data: records + k * size + at


def crafted_mdf_cases():
    """MDF4 logs whose text channel points outside its own bytes: asammdf's C extraction trusts the offsets
    and lengths and reads or copies past its buffer (SIGSEGV, or a heap corrupted and an abort later), so
    these are read in a child process by the tests. Each is refused naming the file and the channel."""
    import struct

    def first_sample(records, size, at, samples, data):
        return samples + struct.unpack_from("<Q", data, _text_offset_of(0)(records, size, at, samples, data))[0]

    return [
        Case("MF4 text offset wrapping to before the signal data", "log", "wrap.mf4",
             _mdf_text_patched((_text_offset_of(7), struct.pack("<Q", 2**64 - 2**40))), _TEXT_OUTSIDE.format(r"wrap\.mf4")),
        Case("MF4 text sample length with its top bit set", "log", "long.mf4",
             _mdf_text_patched((first_sample, struct.pack("<I", 0x8000_0010))), _TEXT_OUTSIDE.format(r"long\.mf4")),
    ]


def column_format_cases():
    """Crafted and mistyped column files: name, dataset (``log`` read as the archive reads it, ``field``
    through the field-table loader), file name, bytes, message."""
    import numpy as np
    import pandas as pd
    import pyarrow as pa

    log = column_log()
    n = len(log)
    t = log["time_s"].to_numpy()
    field = pd.read_csv(io.StringIO(FIELD))
    epoch = pd.Timestamp("2024-06-01T08:00:00") + pd.to_timedelta(t, unit="s")
    kind = r"column '{}': the column holds {} \({}\), not numbers"
    text = log["field"].astype(str).to_numpy()
    csv_log = lambda change: change(log.copy()).to_csv(index=False).encode()  # noqa: E731
    mdf = _mdf_bytes(log)
    return [
        Case("Feather string offsets past the buffer", "log", "offsets.feather", crafted_feather_offsets(log),
             r"file 'offsets\.feather': the file cannot be read as Feather: invalid data .*offset"),
        Case("Parquet time stamps as fuel", "log", "stamps.parquet",
             _parquet_bytes(_arrow(log, fuel_supply_l_per_min=pa.array(epoch))),
             kind.format("fuel_supply_l_per_min", "time stamps", r"timestamp\[ns\]")),
        Case("Parquet booleans as pressure", "log", "flags.parquet",
             _parquet_bytes(_arrow(log, pump_pressure_bar=pa.array(log["pump_pressure_bar"].to_numpy() > 100))),
             kind.format("pump_pressure_bar", "booleans", "bool")),
        Case("Feather booleans as pressure", "log", "flags.feather",
             _feather_bytes(_arrow(log, pump_pressure_bar=pa.array(log["pump_pressure_bar"].to_numpy() > 100))),
             kind.format("pump_pressure_bar", "booleans", "bool")),
        Case("Parquet durations as time", "log", "durations.parquet",
             _parquet_bytes(_arrow(log, time_s=pa.array((t * 1e6).astype("timedelta64[us]")))),
             r"column 'time_s': the column holds durations \(duration\[us\]\), not numbers or time stamps"),
        Case("Parquet dictionary of text as engine speed", "log", "dict.parquet",
             _parquet_bytes(_arrow(log, engine_speed_rpm=pa.array(text).dictionary_encode())),
             kind.format("engine_speed_rpm", "text", r"dictionary<values=string, indices=int32, ordered=0>")),
        Case("Parquet struct as engine speed", "log", "struct.parquet",
             _parquet_bytes(_arrow(log, engine_speed_rpm=pa.StructArray.from_arrays(
                 [pa.array(log["engine_speed_rpm"].to_numpy())], ["v"]))),
             kind.format("engine_speed_rpm", r"nested values \(struct, list or map\)", r"struct<v: double>")),
        Case("Parquet list as travel speed", "log", "list.parquet",
             _parquet_bytes(_arrow(log, travel_speed_m_per_s=pa.array([[1.0, 2.0]] * n))),
             kind.format("travel_speed_m_per_s", r"nested values \(struct, list or map\)", r"list<[^)]*>")),
        Case("Parquet map as pump flow", "log", "map.parquet",
             _parquet_bytes(_arrow(log, pump_flow_l_per_min=pa.array([[("a", 1.0)]] * n, pa.map_(pa.string(),
                                                                                                 pa.float64())))),
             kind.format("pump_flow_l_per_min", r"nested values \(struct, list or map\)", r"map<.*>")),
        Case("Parquet uint64 maxima as engine speed", "log", "u64.parquet",
             _parquet_bytes(_arrow(log, engine_speed_rpm=pa.array(np.full(n, np.iinfo(np.uint64).max, np.uint64)))),
             r"column 'engine_speed_rpm', rows 1, 2, .*: value 1\.84467e\+19 rpm in column 'engine_speed_rpm' is "
             r"beyond the physical range"),
        Case("CSV log, uint64 maxima as engine speed", "log", "u64_log.csv",
             csv_log(lambda f: f.assign(engine_speed_rpm=np.full(n, 18446744073709551615.0))),
             r"column 'engine_speed_rpm', rows 1, 2, .*: value 1\.84467e\+19 rpm .*beyond the physical range"),
        Case("CSV log, epoch seconds as fuel supply", "log", "epoch_log.csv",
             csv_log(lambda f: f.assign(fuel_supply_l_per_min=epoch.astype("int64") / 1e9)),
             r"column 'fuel_supply_l_per_min', rows 1, 2, .*: value 1\.71723e\+09 L/min .*beyond the physical range"),
        Case("CSV log, one spike past the range", "log", "spike_log.csv",
             csv_log(lambda f: f.assign(pump_pressure_bar=np.where(np.arange(n) == 41, 1e6,
                                                                   f["pump_pressure_bar"]))),
             r"column 'pump_pressure_bar', row 42: value 1e\+06 bar .*beyond the physical range .*from -100 to 2000"),
        Case("Parquet garbage after the magic", "field", "junk.parquet", b"PAR1" + bytes(range(256)) * 4 + b"PAR1",
             r"file 'junk\.parquet': the file cannot be read as Parquet"),
        Case("Feather garbage", "log", "junk.feather", b"ARROW1\x00\x00" + bytes(range(256)) * 4,
             r"file 'junk\.feather': the file cannot be read as Feather"),
        Case("MF4 garbage", "log", "garbage.mf4", b"garbage\n" * 64,
             r"file 'garbage\.mf4': the file cannot be read as MDF4: it does not start with the MDF identifier"),
        Case("MF4 truncated", "log", "cut.mf4", mdf[:len(mdf) // 2], r"file 'cut\.mf4': the file cannot be read as MDF4"),
        Case("MF4 identifier only", "log", "head.mf4", mdf[:64], r"file 'head\.mf4': the file cannot be read as MDF4"),
        Case("MF4 text offset below the first sample's", "log", "back.mf4",  # asammdf refuses it too: no crash
             _mdf_text_patched((_text_offset_of(0), (100 * 5).to_bytes(8, "little"))), _TEXT_OUTSIDE.format(r"back\.mf4")),
        Case("Parquet field table, booleans as pressure", "field", "flags_field.parquet",
             _parquet_bytes(pa.Table.from_pandas(field.assign(pump_pressure_bar=field["pump_pressure_bar"] > 150),
                                                 preserve_index=False)),
             kind.format("pump_pressure_bar", "booleans", "bool") + " or text"),
        Case("Parquet field table, a time stamp column", "field", "stamps_field.parquet",
             _parquet_bytes(pa.Table.from_pandas(field.assign(recorded=pd.Timestamp("2024-06-01")),
                                                 preserve_index=False)),
             r"column 'recorded': the column holds time stamps"),
        Case("Parquet field table, a list column", "field", "list_field.parquet",
             _parquet_bytes(pa.Table.from_pandas(field, preserve_index=False).append_column(
                 "extra", pa.array([[0.0] * 3] * len(field)))), r"column 'extra': the column holds nested values"),
        Case("Parquet field table, one long label repeated (string bomb)", "field", "bomb_field.parquet",
             _parquet_bytes(pa.Table.from_pandas(pd.concat([field] * 10, ignore_index=True), preserve_index=False)
                            .set_column(0, "field", pa.DictionaryArray.from_arrays(
                                pa.array(np.zeros(10 * len(field), np.int32)), pa.array(["y" * 800_000]))),
                            compression="zstd"),
             r"file 'bomb_field\.parquet': .*its cells as text take about 2\d\d MiB, more than the 191 MiB"),
    ]
# --- Archives, caches and options ------------------------------------------------------------------------------
# Requests the command line refuses in one line with exit status 2 (no traceback, no internal error), grouped by
# class. {tmp} is a directory that ``make(tmp)`` has filled with what the case needs; {log} a small valid raw log.


@dataclass(frozen=True)
class Request:
    group: str
    name: str
    argv: tuple
    message: str
    make: object = None


def _write_small_log(tmp):
    from collector_model import fieldlogs

    fieldlogs.write_log_csv(fieldlogs.synthetic_log(seed=3, n_conditions=2, sampling_rate_hz=20.0).log, tmp / "log.csv")


def _fifo(name):
    def make(tmp):
        import os

        os.mkfifo(tmp / name)
    return make


def _link_to_dev_zero(name):
    def make(tmp):
        (tmp / name).symlink_to("/dev/zero")
    return make


def _profile(rows):
    def make(tmp):
        (tmp / "profile.csv").write_text("travel_speed_m_per_s,time_share\n" + "".join(f"{v},{w}\n" for v, w in rows))
    return make


_FIFO = r"the path is a FIFO \(named pipe\), not a regular file; it is not read"
_DEVICE = r"the path is a character device, not a regular file; it is not read"
_VARY = ("--vary", "driving.max_travel_speed_m_per_s=0.6:1.4")

ARCHIVE_REQUESTS = [
    Request("archives", "fifo in an archive directory", ("logs", "summarize", "{tmp}", "--threads"),
            r"^error: \S+pipe\.csv: file '\S+pipe\.csv': " + _FIFO, _fifo("pipe.csv")),
    Request("archives", "symlink to /dev/zero in an archive directory", ("logs", "summarize", "{tmp}", "--threads"),
            r"^error: \S+zero\.mf4: file '\S+zero\.mf4': " + _DEVICE, _link_to_dev_zero("zero.mf4")),
    Request("archives", "fifo matched by a glob", ("logs", "summarize", "{tmp}/**/*.csv", "--threads"),
            r"pipe\.csv': " + _FIFO, _fifo("pipe.csv")),
    Request("archives", "fifo as --field", ("validate", "--field", "{tmp}/pipe.csv"), r"file 'pipe\.csv': " + _FIFO,
            _fifo("pipe.csv")),
    Request("archives", "fifo as --machine", ("validate", "--machine", "{tmp}/pipe.toml"),
            r"file 'pipe\.toml': " + _FIFO, _fifo("pipe.toml")),
    Request("archives", "fifo as --scenario", ("optimum", "--scenario", "{tmp}/pipe.toml", "--travel-speed", "0.5:0.5:1"),
            r"file 'pipe\.toml': " + _FIFO, _fifo("pipe.toml")),
    Request("archives", "fifo as --calibration",
            ("optimum", "--calibration", "{tmp}/pipe.json", "--travel-speed", "0.5:0.5:1"),
            r"file 'pipe\.json': " + _FIFO, _fifo("pipe.json")),
    Request("archives", "fifo as duty-cycle --log", ("duty-cycle", "--log", "{tmp}/pipe.csv"), _FIFO, _fifo("pipe.csv")),
    Request("archives", "/dev/zero as a work profile", ("optimise-design", *_VARY, "--profile", "/dev/zero"),
            r"file 'zero': " + _DEVICE),
]

CACHE_REQUESTS = [
    Request("caches", "unknown --verify", ("logs", "summarize", "{tmp}", "--verify", "sometimes"),
            r"argument --verify: invalid choice: 'sometimes'"),
]

OPTION_REQUESTS = [
    Request("options", "--workers 0", ("logs", "summarize", "{tmp}", "--workers", "0"), r"argument --workers: 0 is less than 1"),
    Request("options", "--workers -2", ("logs", "summarize", "{tmp}", "--workers", "-2"),
            r"argument --workers: -2 is less than 1"),
    Request("options", "--memory-limit 1B", ("logs", "summarize", "{tmp}", "--memory-limit", "1B"),
            r"argument --memory-limit: '1B' is 1 bytes, less than a worker needs to run"),
    Request("options", "--memory-limit 0", ("logs", "summarize", "{tmp}", "--memory-limit", "0"),
            r"'0' is 0 bytes, less than a worker needs to run"),
    Request("options", "--memory-limit -4GB", ("logs", "summarize", "{tmp}", "--memory-limit=-4GB"),
            r"argument --memory-limit: '-4GB'"),
    Request("options", "--memory-limit lots", ("logs", "summarize", "{tmp}", "--memory-limit", "lots"),
            r"'lots' is not a size"),
    Request("options", "--scheduler garbage", ("logs", "summarize", "{log}", "--scheduler", "garbage"),
            r"--scheduler 'garbage' is not a scheduler address", _write_small_log),
    Request("options", "--scheduler ucx://", ("logs", "summarize", "{log}", "--scheduler", "ucx://127.0.0.1:8786"),
            r"ucx:// is not supported here", _write_small_log),
    Request("options", "--scheduler tls://", ("logs", "summarize", "{log}", "--scheduler", "tls://127.0.0.1:8786"),
            r"tls:// is not supported here", _write_small_log),
    Request("options", "--scheduler port out of range", ("logs", "summarize", "{log}", "--scheduler", "tcp://127.0.0.1:99999"),
            r"the port is not between 1 and 65535", _write_small_log),
    Request("options", "optimise-design grid past the budget",
            ("optimise-design", *_VARY, "--engine-speed", "1700:2600:0.0002"),
            r"the design search needs .* points, more than the budget .*--engine-speed"),
    Request("options", "work-profile shares of 1e308", ("optimise-design", *_VARY, "--profile", "{tmp}/profile.csv"),
            r"file 'profile\.csv', column 'time_share', rows 1, 3: the time_share values add up beyond the largest",
            _profile([(0.5, 1e308), (0.8, 1), (1.0, 1e308)])),
    Request("options", "calibrate --out /dev/full", ("calibrate", "--out", "/dev/full"),
            r"file '/dev/full': cannot write it \(No space left on device\); nothing was written"),
    Request("options", "logs summarize --out /dev/full", ("logs", "summarize", "{log}", "--threads", "--out", "/dev/full"),
            r"file '/dev/full': cannot write it \(No space left on device\)", _write_small_log),
    Request("options", "optimise-design --out /dev/full", ("optimise-design", *_VARY, "--out", "/dev/full"),
            r"file '/dev/full': cannot write it \(No space left on device\)"),
    Request("options", "calibrate --out into a directory nothing can be created in", ("calibrate", "--out", "/sys/c.json"),
            r"file '/sys/c\.json': cannot write it \(Permission denied\); nothing was written"),
]

REQUESTS = ARCHIVE_REQUESTS + CACHE_REQUESTS + OPTION_REQUESTS

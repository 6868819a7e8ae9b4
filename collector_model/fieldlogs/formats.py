"""Raw logs in other file formats: Parquet, Feather (Arrow IPC) and ASAM MDF4, read like a CSV log.

A binary log is turned into the table of cells a CSV log gives, one column per channel named
``"<channel name> [<unit>]"`` when the file records a unit, so the header matching, unit
conversion and every check of :func:`collector_model.fieldlogs.read_log` apply unchanged
(``column_map`` and ``units`` work the same way). Where the units come from:

* Parquet and Feather: the column name, or the field metadata key ``unit`` when the name has none;
* MDF4 (:mod:`asammdf`): each channel's unit. Channel groups recorded at different rates are put
  on the time base of the fastest group, slower channels held at their last value (what a
  logger's CSV export does), so the 8 Hz GPS speed keeps its steps. The time column is the master
  channel in seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.feather as feather
import pyarrow.parquet as pq

from collector_model.errors import InputError
from collector_model.inputs.text import check_text_cells, decode_text, sniff_format

#: File name endings of the log formats read, and the format each means.
LOG_FORMATS = {".csv": "csv", ".txt": "csv", ".tsv": "csv", ".parquet": "parquet", ".pq": "parquet",
               ".feather": "feather", ".arrow": "feather", ".mf4": "mdf", ".mdf": "mdf"}

#: Peak memory of summarising a log, per byte of its table in memory (CSV text, or the decoded
#: columns of a binary log); measured 4.4 on a 1-hour 300 Hz log, rounded up [-].
MEMORY_PER_BYTE = 5.0


def log_format(path):
    """Format of a log file from its name: ``csv``, ``parquet``, ``feather`` or ``mdf``.

    Parameters
    ----------
    path : str or pathlib.Path
        The log file.

    Raises
    ------
    InputError
        For a name ending none of :data:`LOG_FORMATS` knows.
    """
    suffix = Path(str(path)).suffix.lower()
    if suffix not in LOG_FORMATS:
        raise InputError(f"'{suffix or 'no ending'}' is not a log format", file=Path(str(path)).name,
                         expected=f"a file ending in {', '.join(LOG_FORMATS)}")
    return LOG_FORMATS[suffix]


def _cannot_read(path, what, exc):
    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
    return InputError(f"the file cannot be read as {what}: {first}", file=Path(str(path)).name,
                      expected=f"a {what} file with a time column and one column per channel")


def _header_with_unit(name, unit):
    unit = (unit or "").strip()
    return f"{name} [{unit}]" if unit and unit.lower() not in name.lower() else name


def _arrow_frame(table):
    """Cells of an Arrow table, names carrying the ``unit`` field metadata; text as str, time zones dropped."""
    names = []
    for f in table.schema:
        meta = f.metadata or {}
        unit = meta.get(b"unit", b"").decode("utf-8", errors="replace")
        names.append(_header_with_unit(f.name, unit))
    frame = table.to_pandas(strings_to_categorical=True, ignore_metadata=True)
    frame.columns = names
    for c in frame.columns:
        if isinstance(frame[c].dtype, pd.DatetimeTZDtype):
            frame[c] = frame[c].dt.tz_convert("UTC").dt.tz_localize(None)
    return frame


def _mdf_text(value, path, channel, index):
    """An MDF text sample as str; bytes that are not UTF-8 are refused naming the channel and row."""
    if not isinstance(value, bytes):
        return str(value)
    try:
        return value.decode("utf-8").strip("\x00 ")
    except UnicodeDecodeError as exc:
        raise InputError(f"the text channel holds bytes that are not UTF-8 (byte {exc.start} of the sample: "
                         f"0x{value[exc.start]:02x})", file=Path(str(path)).name, column=str(channel), row=index + 1,
                         expected="text channels written in UTF-8") from None


def _mdf_frame(path):
    from asammdf import MDF

    mdf = MDF(str(path))
    try:
        mdf.configure(float_interpolation=0, integer_interpolation=0)  # hold the last value, as a logger does
        units, sizes = {}, {}
        for index, group in enumerate(mdf.groups):
            master = mdf.masters_db.get(index)
            for k, ch in enumerate(group.channels):
                if k != master:
                    units.setdefault(ch.name, ch.unit)
            sizes[index] = int(group.channel_group.cycles_nr)
        if not sizes or max(sizes.values()) == 0:
            raise InputError("the MDF file holds no samples", file=Path(str(path)).name,
                             expected="channel groups with recorded samples")
        fastest = max(sizes, key=sizes.get)
        frame = mdf.to_dataframe(raster=mdf.get_master(fastest), time_from_zero=False)
    finally:
        mdf.close()
    for c in frame.columns:
        if frame[c].dtype == object:  # MDF text channels arrive as bytes (NUL-padded)
            frame[c] = pd.Categorical([_mdf_text(v, path, c, i) for i, v in enumerate(frame[c].to_numpy())])
    frame.columns = [_header_with_unit(c, units.get(c)) for c in frame.columns]
    frame.insert(0, "time_s", frame.index.to_numpy(dtype=float))
    return frame.reset_index(drop=True)


def read_log_table(path):
    """Cells of a Parquet, Feather or MDF4 log as a DataFrame, headers carrying the units the file records.

    Parameters
    ----------
    path : str or pathlib.Path
        The log file; its format comes from its name (:func:`log_format`).

    Returns
    -------
    pandas.DataFrame
        One column per channel (``attrs["source"]`` is the file name), ready for
        :func:`collector_model.fieldlogs.read_log`.

    Raises
    ------
    InputError
        A CSV file (read it with ``read_log`` directly), an unknown ending, or a file the reader
        cannot open, with the reader's reason.
    """
    fmt = log_format(path)
    name = Path(str(path)).name
    if fmt == "csv":
        raise InputError("a CSV log is read by read_log directly", file=name, expected="a Parquet, Feather or MDF4 file")
    what = {"parquet": "Parquet", "feather": "Feather", "mdf": "MDF4"}[fmt]
    try:
        if fmt == "parquet":
            frame = _arrow_frame(pq.read_table(path))
        elif fmt == "feather":
            frame = _arrow_frame(feather.read_table(path, memory_map=True))
        else:
            frame = _mdf_frame(path)
    except InputError:
        raise
    except FileNotFoundError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=name) from None
    except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file, reported in one line
        raise _cannot_read(path, what, exc) from None
    check_text_cells(frame, name)
    frame.attrs["source"] = name
    return frame


def memory_needed_bytes(path):
    """Estimated peak memory of summarising a log [bytes]: :data:`MEMORY_PER_BYTE` x its table's size.

    The size is the CSV file's, a Parquet file's decoded columns (rows x columns x 8 bytes from
    its metadata), or a Feather or MDF4 file's on disk (stored uncompressed by most loggers).
    """
    size = Path(path).stat().st_size
    if log_format(path) == "parquet":
        try:
            meta = pq.ParquetFile(path).metadata
            size = max(size, meta.num_rows * meta.num_columns * 8)
        except Exception:  # noqa: BLE001 - an unreadable file is refused by the reader with its reason
            pass
    return int(MEMORY_PER_BYTE * size)


def read_csv_text_column(path, index):
    """Cells of column ``index`` (0-based) of a CSV log as text, data rows only (1-based row r is item r - 1).

    Parameters
    ----------
    path : str or pathlib.Path
        A CSV log in UTF-8 or Latin-1 (the delimiter is sniffed as for ``read_log``).
    index : int
        Column position in the header.
    """
    with open(path, "rb") as fh:
        head = fh.read(65536)
    delimiter, _decimal = sniff_format(decode_text(head, Path(str(path)).name))
    n = len(head.split(b"\n", 1)[0].split(delimiter.encode()))
    names = [f"c{i}" for i in range(n)]
    table = pacsv.read_csv(path, read_options=pacsv.ReadOptions(column_names=names, skip_rows=1),
                           parse_options=pacsv.ParseOptions(delimiter=delimiter),
                           convert_options=pacsv.ConvertOptions(include_columns=[names[index]],
                                                                column_types={names[index]: pa.string()},
                                                                strings_can_be_null=False))
    return np.asarray(table.column(0).to_pylist(), dtype=object)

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
import pyarrow.parquet as pq

from collector_model.errors import InputError
from collector_model.fieldlogs.channels import LOG_CHANNELS
from collector_model.fieldlogs.layout import LOG_FORMATS
from collector_model.fieldlogs.mdf import header_with_unit, mdf_frame
from collector_model.fieldlogs.reading import match_log_columns
from collector_model.inputs.arrow_tables import parquet_decoded_bytes, read_feather, read_parquet
from collector_model.inputs.columns import normalise_header
from collector_model.inputs.text import check_text_cells, decode_text, sniff_format

#: Peak memory of summarising a log, per byte of its table in memory (CSV text, or the decoded
#: columns of a binary log); measured 4.4 on a 1-hour 300 Hz log, rounded up [-].
MEMORY_PER_BYTE = 5.0

#: Group columns read from a log's own columns, with the normalised headers that name them.
GROUP_COLUMNS = {"machine": ("machine", "machine_id", "machine_name", "machine_no", "vehicle", "vehicle_id"),
                 "date": ("date", "day", "log_date", "recording_date")}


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


def _headers(schema):
    """Header of each Arrow field: its name, carrying the ``unit`` field metadata."""
    return [header_with_unit(f.name, (f.metadata or {}).get(b"unit", b"").decode("utf-8", errors="replace"))
            for f in schema]


def _log_columns(column_map, units, name, headers=_headers):
    """``columns(schema)`` for :func:`~collector_model.inputs.arrow_tables.read_parquet`: the channels
    matched and the group columns, each with the kinds it may hold; other columns are never decoded.
    ``headers(schema)`` gives the header of each column (by default of each Arrow field)."""
    def columns(schema):
        labels = headers(schema)
        mapping = match_log_columns(labels, column_map, units, name, require=False, ask_units=False)[0]
        out = {}
        for canonical, i in mapping.items():
            ch = LOG_CHANNELS[canonical]
            out[i] = ("text", "number") if not ch.numeric else \
                ("number", "time stamp") if canonical == "time_s" else ("number",)
        for i, h in enumerate(labels):
            if i not in out and any(normalise_header(h) in names for names in GROUP_COLUMNS.values()):
                out[i] = ("text", "number", "time stamp", "date")
        return out
    return columns


def _arrow_frame(table, headers):
    """Cells of a checked Arrow table; text as categoricals, decimals as floats, time zones dropped."""
    for i, f in enumerate(table.schema):
        if pa.types.is_decimal(f.type):
            table = table.set_column(i, f.name, table.column(i).cast(pa.float64()))
    # the schema's pandas metadata is parsed even when ignored: a crafted one is dropped unread
    frame = table.replace_schema_metadata(None).to_pandas(strings_to_categorical=True, ignore_metadata=True)
    frame.columns = headers
    for c in frame.columns:
        if isinstance(frame[c].dtype, pd.DatetimeTZDtype):
            frame[c] = frame[c].dt.tz_convert("UTC").dt.tz_localize(None)
    return frame


def _read_arrow(path, fmt, name, column_map, units, limit_bytes):
    select, seen = _log_columns(column_map, units, name), []

    def columns(schema):
        seen.append(schema)
        return select(schema)

    if fmt == "parquet":
        table = read_parquet(str(path), name, columns=columns, limit=limit_bytes)
    else:
        table = read_feather(path, name, columns=columns, limit=limit_bytes)
    frame = _arrow_frame(table, _headers(table.schema))
    unread = [h for h in _headers(seen[0]) if h not in frame.columns]
    if unread:
        frame.attrs["notes"] = [f"ignored column(s), not read: {', '.join(unread)}"]
    return frame


def read_log_table(path, column_map=None, units=None, limit_bytes=None):
    """Cells of a Parquet, Feather or MDF4 log as a DataFrame, headers carrying the units the file records.

    Parquet and Feather files are checked before anything is converted
    (:mod:`collector_model.inputs.arrow_tables`): only the channels matched and the group columns are
    read, each of a kind it may hold (numbers; the time also as time stamps; text channels as text
    or numbers), every batch validated in full.

    Parameters
    ----------
    path : str or pathlib.Path
        The log file; its format comes from its name (:func:`log_format`).
    column_map, units : dict, optional
        As for :func:`collector_model.fieldlogs.read_log` (they decide which columns are read).
    limit_bytes : int, optional
        Most bytes the decoded columns may take [bytes]; a Parquet or Feather file needing more is
        refused before (from its metadata) or while (batch by batch) it is read.

    Returns
    -------
    pandas.DataFrame
        One column per channel (``attrs["source"]`` is the file name, ``attrs["notes"]`` the
        columns left unread), ready for :func:`collector_model.fieldlogs.read_log`.

    Raises
    ------
    InputError
        A CSV file (read it with ``read_log`` directly), an unknown ending, a column of the wrong
        kind, a file larger than ``limit_bytes`` decoded, or a file the reader cannot open, with the
        reader's reason.
    """
    fmt = log_format(path)
    name = Path(str(path)).name
    if fmt == "csv":
        raise InputError("a CSV log is read by read_log directly", file=name, expected="a Parquet, Feather or MDF4 file")
    if fmt == "mdf":
        frame = mdf_frame(path, name, wanted=_log_columns(column_map, units, name, headers=list))
    else:
        frame = _read_arrow(path, fmt, name, column_map, units, limit_bytes)
    check_text_cells(frame, name)
    frame.attrs["source"] = name
    return frame


def memory_needed_bytes(path, column_map=None, units=None):
    """Estimated peak memory of summarising a log [bytes]: :data:`MEMORY_PER_BYTE` x its table's size.

    The size is the CSV file's; for a Parquet file, the decoded size of the columns that will be read
    (their uncompressed sizes, strings and nested data included, and 8 bytes per row at least, from
    its metadata: :func:`~collector_model.inputs.arrow_tables.parquet_decoded_bytes`); a Feather or
    MDF4 file's on disk (stored uncompressed by most loggers; a compressed Feather file is counted
    again batch by batch as it is read).
    """
    size = Path(path).stat().st_size
    if log_format(path) == "parquet":
        try:
            parquet_file = pq.ParquetFile(path)
            wanted = _log_columns(column_map, units, Path(str(path)).name)(parquet_file.schema_arrow)
            size = max(size, parquet_decoded_bytes(parquet_file, list(wanted)))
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

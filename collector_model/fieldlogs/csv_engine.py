"""The pyarrow CSV engine of :func:`~collector_model.fieldlogs.reading.read_log`: the header line, the data rows
parsed in pieces of a few MB (progress after each), and pyarrow's refusals turned into InputError naming the file,
column and rows.

The time column is parsed as numbers, or as ISO date-times when the first piece holds them. Nothing here loops over
samples in Python: a row with the wrong number of cells is found with numpy over the bytes.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pacsv

from collector_model.errors import InputError
from collector_model.fieldlogs.arrow_columns import FloatColumn
from collector_model.fieldlogs.channels import LOG_CHANNELS
from collector_model.inputs.text import (
    NULL_VALUES,
    check_characters,
    checked_header,
    comma_decimal_cells,
    decode_text,
    first_line,
    sniff_format,
)


def csv_header(data, name):
    """Header cells, delimiter, decimal mark, and the byte offset where data rows start, of a log's bytes ``data``
    (``name`` in messages); the whole file is checked for control characters."""
    head = data[:65536]
    if len(data) > len(head) and head.rfind(b"\n") > 0:
        head = head[:head.rfind(b"\n") + 1]  # whole lines: a cut UTF-8 character is no encoding error
    sample = decode_text(head, name)  # empty / Excel / binary checks; text of the start
    check_characters(data, name)  # the whole file, once: control characters are refused wherever they are
    delimiter, decimal = sniff_format(sample)
    lead = len(data) - len(data.lstrip(b" \t\r\n"))  # blank lines before the header
    end = data.find(b"\n", lead, lead + (1 << 20))
    if end < 0:
        if len(data) - lead >= 1 << 20:
            raise InputError("the header line is too long to be a CSV header", file=name, row=0,
                             expected="one header row naming the columns")
        end = len(data)
    header = checked_header(first_line(sample), delimiter, name)
    return header, delimiter, decimal, end + 1


def _pieces(data, start, piece_bytes):
    """Byte ranges of about ``piece_bytes`` ending at line ends."""
    out, n = [], len(data)
    while start < n:
        end = min(start + piece_bytes, n)
        if end < n:
            nl = data.find(b"\n", end)
            end = n if nl < 0 else nl + 1
        out.append((start, end))
        start = end
    return out


def _bad_lines(chunk, delimiter, expected_cells):
    """0-based line numbers in ``chunk`` whose cell count differs from ``expected_cells`` (no quoting)."""
    b = np.frombuffer(chunk, dtype=np.uint8)
    ends = np.flatnonzero(b == 10)
    if ends.size == 0 or ends[-1] != b.size - 1:
        ends = np.append(ends, b.size)
    delim = np.concatenate(([0], np.cumsum(b == ord(delimiter))))
    starts = np.concatenate(([0], ends[:-1] + 1))
    counts = delim[np.minimum(ends, b.size)] - delim[starts]
    blank = (ends - starts) <= 1
    return np.flatnonzero((counts != expected_cells - 1) & ~blank)


def read_csv_columns(data, start, header, mapping, delimiter, decimal, name, progress):
    """Parse the data rows from byte ``start`` with the pyarrow CSV engine in pieces (``progress`` after each).

    Returns ``({canonical: column}, number of rows, pyarrow type the time column was read as)``, a numeric column as
    ``(float values, was_datetime)`` (:class:`~collector_model.fieldlogs.arrow_columns.FloatColumn`), a text column as
    its list of pyarrow chunks.
    """
    names = [f"c{i}" for i in range(len(header))]
    selected = {canonical: names[i] for canonical, i in mapping.items()}
    numeric = {c: n for c, n in selected.items() if LOG_CHANNELS[c].numeric}
    text = {c: n for c, n in selected.items() if not LOG_CHANNELS[c].numeric}
    parse = pacsv.ParseOptions(delimiter=delimiter)
    read = pacsv.ReadOptions(column_names=names, use_threads=True)
    null_values = list(NULL_VALUES)
    time_type = pa.float64()
    piece_bytes = max(8 << 20, (len(data) - start) // 50)
    pieces = _pieces(data, start, piece_bytes)
    columns = {**{c: [] for c in text}, **{c: FloatColumn(0) for c in numeric}}
    row0 = 0
    total = max(len(data) - start, 1)
    for k, (a, b) in enumerate(pieces):
        chunk = memoryview(data)[a:b]
        for attempt in range(2):
            types = {n: pa.float64() for n in numeric.values()}
            types[numeric["time_s"]] = time_type
            types.update({n: pa.dictionary(pa.int32(), pa.binary()) for n in text.values()})
            convert = pacsv.ConvertOptions(column_types=types, include_columns=list(selected.values()),
                                           null_values=null_values, strings_can_be_null=True,
                                           decimal_point=decimal)
            try:
                table = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                                       convert_options=convert)
                break
            except pa.ArrowInvalid as exc:
                message = str(exc)
                col = re.search(r"column #(\d+)", message)
                if col and names[int(col.group(1))] == numeric["time_s"] and time_type == pa.float64() and k == 0 \
                        and attempt == 0 and _looks_like_datetimes(chunk, read, parse, numeric["time_s"]):
                    time_type = pa.timestamp("ns")
                    continue
                _raise_parse_error(exc, chunk, row0, header, names, selected, delimiter, decimal, name, read, parse,
                                   null_values, time_type)
        if k == 0:  # rows of the whole file estimated from the first piece's
            rows = int(table.num_rows * (len(data) - start) / max(b - a, 1) * 1.05) + 64
            columns.update({c: FloatColumn(rows) for c in numeric})  # an array each, grown if it falls short
        for c, n in selected.items():
            columns[c].append(table.column(n))
        row0 += table.num_rows
        del table  # before the next piece is parsed: the Arrow memory of one piece at a time
        if progress:
            progress((b - start) / total, f"reading {name}: {(b - start) / 1e6:.0f} of {total / 1e6:.0f} MB")
    out = {c: columns[c].result() if c in numeric else columns[c] for c in selected}
    return out, row0, time_type


def _looks_like_datetimes(chunk, read, parse, time_name):
    try:
        t = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                           convert_options=pacsv.ConvertOptions(include_columns=[time_name],
                                                                column_types={time_name: pa.timestamp("ns")}))
    except pa.ArrowInvalid:
        return False
    return t.num_rows > 0


def _raise_parse_error(exc, chunk, row0, header, names, selected, delimiter, decimal, name, read, parse, null_values,
                       time_type):
    message = str(exc)
    if "Expected" in message and "columns" in message:
        bad = _bad_lines(bytes(chunk), delimiter, len(header))
        raise InputError("the file is not a regular table: a row has a different number of cells than the header",
                         file=name, row=(bad + row0 + 1).tolist() if bad.size else None,
                         expected=f"{len(header)} '{delimiter}'-separated cells on every row") from None
    col = re.search(r"column #(\d+)", message)
    by_name = {n: c for c, n in selected.items()}
    if col and names[int(col.group(1))] in by_name:
        n = names[int(col.group(1))]
        canonical = by_name[n]
        raw = pacsv.read_csv(pa.py_buffer(chunk), read_options=read, parse_options=parse,
                             convert_options=pacsv.ConvertOptions(include_columns=[n], column_types={n: pa.string()},
                                                                  null_values=null_values,
                                                                  strings_can_be_null=True)).column(n).to_pandas()
        cells = raw.astype("string").str.strip()
        if decimal == ",":
            cells = comma_decimal_cells(cells, name, canonical, rows=np.arange(row0 + 1, row0 + 1 + len(cells)),
                                        expected=LOG_CHANNELS[canonical].description)
        values = pd.to_numeric(cells, errors="coerce")
        bad = np.flatnonzero(values.isna().to_numpy() & raw.notna().to_numpy())
        sample = str(raw.iloc[bad[0]])[:40] if bad.size else message
        header_name = header[int(col.group(1))]
        if canonical == "time_s" and time_type != pa.float64():
            what = f"'{sample}' is not a time (number of seconds or ISO date-time)"
        else:
            what = f"text '{sample}' where a number belongs"
        raise InputError(f"{what} in column '{header_name}'", file=name, column=canonical,
                         row=(bad + row0 + 1).tolist() if bad.size else None,
                         expected=LOG_CHANNELS[canonical].description) from None
    raise InputError(f"the file cannot be read as CSV: {message.strip()}", file=name,
                     expected="a CSV table with one header row") from None

"""Bytes to text for every CSV input: sources and names, decoding and byte-order marks, control characters,
delimiter sniffing, null cells."""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
import pandas as pd

from collector_model.budget import MAX_PARSE_BYTES
from collector_model.errors import InputError
from collector_model.files import read_regular_bytes

#: Cells read as missing by every CSV reader (a missing number is then an error naming its row).
NULL_VALUES = ("", "NA", "NaN", "nan", "null", "NULL", "-", "N/A", "#N/A")

_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
_UTF8_BOM = b"\xef\xbb\xbf"


def source_name(source, name=None):
    """File name shown in messages: ``name``, else the path's or file object's name, else ``upload``."""
    if name:
        return Path(str(name)).name
    if isinstance(source, (str, Path)):
        return Path(str(source)).name
    return Path(str(getattr(source, "name", "") or "upload")).name


def source_bytes(source, limit=None):
    """Bytes of a path, bytes-like object or file object (text file objects are encoded as UTF-8), or only the first
    ``limit`` of them [bytes] (of a text file object, characters)."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return bytes(source if limit is None else source[:limit])
    if hasattr(source, "read"):
        data = source.read(-1 if limit is None else limit)
        return data.encode("utf-8") if isinstance(data, str) else bytes(data)
    try:
        return read_regular_bytes(source, Path(str(source)).name, limit)
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=Path(str(source)).name) from None


#: The first bytes of an Apache Parquet file.
PARQUET_MAGIC = b"PAR1"


def parquet_as_csv(data, name):
    """A Parquet table's cells as CSV bytes, so that it passes every check a CSV table passes.

    A combined log summary (``logs summarize --out summary.parquet``) can then be given wherever a
    field table is. The file is checked before anything is converted
    (:func:`~collector_model.inputs.arrow_tables.read_parquet`): every column holds numbers or text
    (booleans, time stamps, durations and nested columns are refused naming the column), every row
    group is validated, and the decoded size, then the size of its text cells written out one per
    row, are held to the parsing budget; floats are written with the fewest digits that read back as the same
    number (Arrow's CSV writer: eight times faster than pandas' ``to_csv``), so no value changes.

    Parameters
    ----------
    data : bytes
        The Parquet file.
    name : str
        File name used in messages.
    """
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    from collector_model.inputs.arrow_tables import check_budget_bytes, expanded_text_bytes, read_parquet

    table = read_parquet(io.BytesIO(data), name, allowed=("number", "text"), limit=MAX_PARSE_BYTES)
    check_budget_bytes(table.nbytes + expanded_text_bytes(table), MAX_PARSE_BYTES, name, "its cells as text", "")
    out = pa.BufferOutputStream()
    pa_csv.write_csv(table.replace_schema_metadata(None), out)
    return out.getvalue().to_pybytes()


def decode_text(data, name):
    """Decode CSV bytes: UTF-8 (with or without BOM), UTF-16 with BOM, else Latin-1; refuse empty files and binaries."""
    return decoded(data, name)[0]


def decoded(data, name):
    """``(text, UTF-8 bytes)`` of CSV bytes, checked as :func:`decode_text` checks them.

    The UTF-8 bytes (no byte-order mark; the file's own bytes when it is UTF-8, so no copy) are what a parser
    reads: a text parsed through ``io.StringIO`` is held once more, four bytes a character.
    """
    if not data.strip():
        raise InputError("the file is empty", file=name, expected="a CSV file with a header row and data rows")
    if data[:4] == b"PK\x03\x04" or data[:8] == b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1":
        raise InputError("this is an Excel workbook, not a CSV file", file=name,
                         expected="the sheet saved as CSV (File > Save As > CSV)")
    utf8 = None
    if data[:2] in _UTF16_BOMS:
        text = data.decode("utf-16")
    else:
        try:
            text = data.decode("utf-8-sig")
            utf8 = utf8_bytes(data)
        except UnicodeDecodeError as exc:
            if _UTF8_SEQUENCE.search(data):  # UTF-8 text with a byte of another encoding: Latin-1 would garble it
                raise InputError(f"the file mixes text encodings: it is UTF-8 but byte {exc.start} "
                                 f"(0x{data[exc.start]:02x}) is not", file=name,
                                 expected="the whole file saved in one encoding (UTF-8)") from None
            try:  # Windows-1252, the Latin-1 of spreadsheets: bytes 0x80-0x9f are quotes and dashes, not controls
                text = data.decode("cp1252")
            except UnicodeDecodeError:
                text = data.decode("latin-1")
    sample = text[:65536]
    control = len(_C0_CONTROL.findall(sample))  # a regular expression: a loop over 65,536 characters took 30 ms a file
    if "\x00" in sample or control > max(8, len(sample) / 100):  # a few are refused below, naming where they are
        raise InputError("the file is binary, not text", file=name, expected="a CSV text file")
    nul = text.find("\x00")
    if nul >= 0:
        raise InputError(f"the file holds a NUL character (text offset {nul})", file=name,
                         expected="a CSV text file without NUL characters")
    utf8 = text.encode("utf-8") if utf8 is None else utf8
    check_characters(utf8, name)
    return text, utf8


#: Bytes that may be part of a forbidden character in UTF-8: C0 controls but tab, LF and CR; DEL; the lead
#: bytes of C1 controls (0xc2 0x80-0x9f) and of U+2028 / U+2029 (0xe2 0x80 0xa8-0xa9).
_SUSPECT = np.zeros(256, dtype=bool)
_SUSPECT[[*range(0x09), 0x0b, 0x0c, *range(0x0e, 0x20), 0x7f, 0xc2, 0xe2]] = True
_INNOCENT = bytes(b for b in range(256) if not _SUSPECT[b])


def check_characters(data, name):
    """Refuse a control character in a CSV's UTF-8 bytes: a C0 control other than tab, LF and CR (the delimiter
    and line ends), DEL, a C1 control (U+0080 to U+009F) or a line or paragraph separator (U+2028, U+2029).

    They are invisible in an editor, end a line for some readers and not others, and would be passed on to labels
    and exports. The bytes are scanned once (one C pass keeping the suspect bytes: 50 ms for a one-hour 300 Hz log of 82 MB); only
    when one is found is it placed (row and column, as the CSV readers count them).

    Parameters
    ----------
    data : bytes
        The file as UTF-8 (no byte-order mark).
    name : str
        File name used in messages.
    """
    if not data.translate(None, _INNOCENT):
        return
    b = np.frombuffer(data, dtype=np.uint8)
    at = np.flatnonzero(_SUSPECT[b])
    after = lambda k: b[np.minimum(at + k, b.size - 1)] * (at + k < b.size)  # noqa: E731 (0 past the end)
    bad = (b[at] < 0xc2) | ((b[at] == 0xc2) & (after(1) >= 0x80) & (after(1) <= 0x9f)) \
        | ((b[at] == 0xe2) & (after(1) == 0x80) & ((after(2) == 0xa8) | (after(2) == 0xa9)))
    if bad.any():
        _refuse_character(data, int(at[np.argmax(bad)]), name)


def _refuse_character(data, offset, name):
    start = data.rfind(b"\n", 0, offset) + 1
    b = np.frombuffer(data, dtype=np.uint8, count=start)
    ends = np.flatnonzero(b == 10)
    starts = np.concatenate(([0], ends + 1))[:ends.size]
    # blank lines (spaces only) are skipped by the readers; only lines starting with a space can be blank
    maybe_blank = np.flatnonzero(np.isin(b[starts], (9, 10, 13, 32)))
    blank = sum(not data[starts[i]:ends[i]].strip() for i in maybe_blank)
    row = ends.size - blank
    head = data[:65536].decode("utf-8", errors="replace")
    delimiter, _decimal = sniff_format(head)
    # as written (str.strip would drop a U+2028 at the end of a name, the character the message is about)
    header = [h.strip(" \t") for h in next(csv.reader([first_line(head).lstrip("\ufeff")], delimiter=delimiter), [])]
    char = data[offset:offset + 3].decode("utf-8", errors="ignore")[:1] or chr(data[offset])
    index = data[start:offset].decode("utf-8", errors="replace").count(delimiter)
    column = header[index] if index < len(header) else f"#{index + 1}"
    what = {"\u2028": "a line separator", "\u2029": "a paragraph separator"}.get(char, "a control character")
    raise InputError(f"{what} U+{ord(char):04X} in {'the header' if row == 0 else 'a cell'}", file=name,
                     column=_CONTROL.sub(lambda m: f"{{U+{ord(m.group()):04X}}}", column), row=row,
                     expected="printable text only (tabs, line ends and the delimiter aside); delete the character "
                              "or save the table again from its program")


_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u2028\u2029]")


def check_text_cells(frame, name):
    """Refuse the characters :func:`check_characters` refuses in the header or a text cell of a table that did not
    come as CSV text (a Parquet, Feather or MDF4 log), naming the column and the 1-based row (0: the header).

    Parameters
    ----------
    frame : pandas.DataFrame
        The table's cells.
    name : str
        File name used in messages.
    """
    expected = "printable text only; delete the character in the program that wrote the file"
    for header in map(str, frame.columns):
        found = _CONTROL.search(header)
        if found:
            raise InputError(f"a control character U+{ord(found.group()):04X} in the header", file=name, row=0,
                             column=_CONTROL.sub(lambda m: f"{{U+{ord(m.group()):04X}}}", header), expected=expected)
    for column in frame.columns:
        cells = frame[column]
        if cells.dtype.kind in "biufcmM":
            continue
        # a log's text channels repeat a few labels over a million rows: the distinct ones are checked
        distinct = cells.cat.categories if hasattr(cells, "cat") else pd.unique(cells.to_numpy(dtype=object))
        found = next((m for m in map(_CONTROL.search, map(str, distinct)) if m), None)
        if found:
            row = int(np.argmax(cells.astype(str).to_numpy() == found.string))
            raise InputError(f"a control character U+{ord(found.group()):04X} in a cell", file=name, column=str(column),
                             row=row + 1, expected=expected)


#: C0 control characters other than tab, line feed and carriage return.
_C0_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f]")
#: A multi-byte UTF-8 sequence: in a file that is not valid UTF-8, a sign of mixed encodings.
_UTF8_SEQUENCE = re.compile(rb"[\xc2-\xdf][\x80-\xbf]|[\xe0-\xef][\x80-\xbf]{2}|[\xf0-\xf4][\x80-\xbf]{3}")
#: Limits of a header, checked before any data row is read: line length, columns, characters per name.
MAX_HEADER_CHARS = 100_000
MAX_COLUMNS = 500
MAX_NAME_CHARS = 200
_LINE_BREAK = re.compile(r"\r\n|\r|\n")


def first_line(text):
    """The first non-blank line of a CSV text, split at CR/LF only (U+2028 and other separators stay in the line,
    as the CSV parsers read them)."""
    for line in _LINE_BREAK.split(text[:MAX_HEADER_CHARS * 2].lstrip("\ufeff")):
        if line.strip():
            return line
    return ""


def checked_header(line, delimiter, name):
    """Header cells of ``line``, refused when the line, the number of columns or a name is too long."""
    if len(line) > MAX_HEADER_CHARS:
        raise InputError("the header line is too long to be a CSV header", file=name, row=0,
                         expected=f"one header row naming the columns, at most {MAX_HEADER_CHARS:,} characters")
    header = header_cells(line, delimiter)
    if len(header) > MAX_COLUMNS:
        raise InputError(f"the header names {len(header)} columns", file=name, expected=f"at most {MAX_COLUMNS} columns")
    long = next((h for h in header if len(h) > MAX_NAME_CHARS), None)
    if long is not None:
        raise InputError(f"a column name has {len(long)} characters ({long[:40]!r}...)", file=name,
                         expected=f"column names of at most {MAX_NAME_CHARS} characters")
    return header


def utf8_bytes(data, limit=None):
    """The bytes as UTF-8 without a byte-order mark (UTF-16 re-encoded), for byte-level CSV parsers.

    Parameters
    ----------
    data : bytes
    limit : int, optional
        Only the first ``limit`` bytes of a UTF-16 file are converted (enough for a header) [bytes].
    """
    if data[:2] in _UTF16_BOMS:
        part = data if limit is None else data[:limit]
        return part.decode("utf-16", errors="ignore" if limit else "strict").encode("utf-8")
    return data[3:] if data[:3] == _UTF8_BOM else data


def sniff_format(text):
    """Delimiter and decimal mark of a CSV text: ``,``/``;``/tab, and ``,`` decimals with ``;``."""
    head = [ln for ln in _LINE_BREAK.split(text[:65536]) if ln.strip()][:20]  # CR/LF only, as first_line
    first = head[0] if head else ""
    candidates = sorted([",", ";", "\t"], key=first.count, reverse=True)
    # a delimiter splitting the data rows into as many cells as the header beats one that is merely more
    # frequent in the header ("Engine speed, rpm;Pressure, bar")
    regular = [d for d in candidates if first.count(d) and all(ln.count(d) == first.count(d) for ln in head[1:6])]
    delimiter = (regular or candidates)[0]
    if first.count(delimiter) == 0:
        # one column: commas in its rows but none in its header are decimal marks, not delimiters
        delimiter = ";" if any(re.search(r"\d,\d", ln) for ln in head[1:]) else ","
    decimal = "."
    if delimiter != "," and any(re.search(r"\d,\d", ln) for ln in head[1:]):
        decimal = ","
    return delimiter, decimal


#: A number written with a ',' or with a '.' decimal mark (an optional exponent).
_COMMA_NUMBER = r"[+-]?(?:\d+,\d*|,\d+)(?:[eE][+-]?\d+)?"
_DOT_NUMBER = r"[+-]?(?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?"


def comma_decimal_cells(cells, name, column, rows=None, expected=None):
    """Cells of a column of a decimal-comma file with the comma numbers written with ``.`` (for ``pd.to_numeric``).

    A cell written with a ``.`` decimal mark (``1.5`` among ``1,5``) is refused naming its own row: read
    as a number it would pass while every comma cell failed, and the error would blame the other rows.

    Parameters
    ----------
    cells : pandas.Series of str
        The column's cells as text (missing cells as NA).
    name, column : str
        File and column named in messages.
    rows : numpy.ndarray of int, optional
        1-based data row of each cell (default: position + 1).
    expected : str, optional
        What the column holds, for the message.
    """
    cells = cells.astype("string").str.strip()
    comma = cells.str.fullmatch(_COMMA_NUMBER).fillna(False).to_numpy(dtype=bool)
    dot = cells.str.fullmatch(_DOT_NUMBER).fillna(False).to_numpy(dtype=bool)
    if dot.any():
        at = np.flatnonzero(dot)
        raise InputError(f"'{cells.iloc[at[0]][:40]}' is written with a '.' decimal mark; this file's decimal mark is ','",
                         file=name, column=column, row=((at + 1) if rows is None else np.asarray(rows)[at]).tolist(),
                         expected=f"{expected + ' ' if expected else ''}with ',' decimals as in the rest of the file "
                                  "(1,5), or the whole file with '.' decimals and ',' delimiters")
    return cells.where(~comma, cells.str.replace(",", ".", regex=False))


def header_cells(line, delimiter):
    """Cells of a header line, stripped (quoted cells unquoted)."""
    return [h.strip() for h in next(csv.reader([line.lstrip("\ufeff")], delimiter=delimiter), [])]

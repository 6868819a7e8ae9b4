"""Parquet and Feather (Arrow IPC) files from outside, checked before anything is converted.

A crafted file can declare string offsets past its buffers, dictionary indices past the dictionary or
invalid UTF-8; pyarrow's conversion to pandas or numpy trusts the buffers and may read outside them
(a segmentation fault, not an exception). So every batch read is validated in full
(:meth:`pyarrow.RecordBatch.validate` with ``full=True``) before it is used; every column's type is
checked against what it is for (:func:`column_kind`) before it is read, so a boolean, time stamp,
duration or nested column is refused naming it instead of being read as numbers; and the memory
the columns take decoded is estimated from the file's metadata (row groups' uncompressed sizes,
row counts) and held to a budget before they are read, then counted again batch by batch as they
are (a footer may lie about the pages).
"""

from __future__ import annotations

import warnings

import pyarrow as pa
import pyarrow.compute as pc

from collector_model.errors import InputError

#: Bytes per row a column takes decoded beyond its values: offsets, validity, dictionary indices [bytes].
ROW_OVERHEAD_BYTES = 8

_KINDS = (
    ("number", lambda t: pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t)),
    ("boolean", pa.types.is_boolean),
    ("time stamp", pa.types.is_timestamp),
    ("date", lambda t: pa.types.is_date(t) or pa.types.is_time(t)),
    ("duration", lambda t: pa.types.is_duration(t) or pa.types.is_interval(t)),
    ("text", lambda t: pa.types.is_string(t) or pa.types.is_large_string(t) or pa.types.is_string_view(t)),
    ("bytes", lambda t: pa.types.is_binary(t) or pa.types.is_large_binary(t) or pa.types.is_fixed_size_binary(t)
     or pa.types.is_binary_view(t)),
    ("nested", pa.types.is_nested),
)


_PLURAL = {"number": "numbers", "boolean": "booleans", "time stamp": "time stamps", "date": "dates",
           "duration": "durations", "nested": "nested values (struct, list or map)", "other": "values of another type"}


def column_kind(arrow_type):
    """What a column of ``arrow_type`` holds: ``number``, ``boolean``, ``time stamp``, ``date``, ``duration``,
    ``text``, ``bytes``, ``nested`` (struct, list, map, union) or ``other`` (null, extension types...).

    A dictionary column is of the kind of its values.
    """
    t = arrow_type
    if pa.types.is_dictionary(t):
        t = t.value_type
    return next((kind for kind, test in _KINDS if test(t)), "other")


def check_kind(field, name, allowed, header=None):
    """Refuse a column whose kind (:func:`column_kind`) is not in ``allowed``, naming the file and column."""
    kind = column_kind(field.type)
    if kind not in allowed:
        shown = " or ".join(_PLURAL.get(k, k) for k in allowed)
        raise InputError(f"the column holds {_PLURAL.get(kind, kind)} ({field.type}), not {shown}", file=name,
                         column=header or field.name, expected=f"{shown} in this column; write it as such or leave "
                                                               "the column out")
    return kind


def cannot_read(name, what, exc):
    """The one-line refusal of a file the reader cannot take, with the reader's first line of reason."""
    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:200]
    article = "an" if what.startswith("MDF") else "a"
    return InputError(f"the file cannot be read as {what}: {first}", file=name,
                      expected=f"{article} {what} file with one column per quantity")


def check_budget_bytes(n_bytes, limit, name, what="its columns decoded", instead="or more memory (--memory-limit)"):
    """Refuse reading ``n_bytes`` [bytes] above ``limit`` [bytes] (None: no limit); ``what`` takes them,
    ``instead`` ends what the message suggests."""
    if limit is not None and n_bytes > limit:
        raise InputError(f"{what} take about {n_bytes / 2**20:,.0f} MiB, more than the {limit / 2**20:,.0f} MiB "
                         "this read may use", file=name,
                         expected=f"a smaller file (fewer rows or columns, shorter text cells){' ' + instead if instead else ''}")


def parquet_decoded_bytes(parquet_file, columns=None):
    """Memory the ``columns`` (indices; default all) of a Parquet file take decoded, from its metadata [bytes].

    Each column chunk counts its values as decoded (its number of values, nested lists' elements
    included, times the width of its type: a run-length encoded column of a billion zeros is a few
    bytes on disk and 8 GB decoded) or its uncompressed size when more (text: the bytes of its
    values or dictionary), plus :data:`ROW_OVERHEAD_BYTES` per value and per row (offsets,
    validity, dictionary indices).
    """
    meta = parquet_file.metadata
    wanted = set(range(meta.num_columns) if columns is None else leaf_columns(parquet_file, columns))
    total = 0
    for g in range(meta.num_row_groups):
        group = meta.row_group(g)
        for c in wanted:
            chunk = group.column(c)
            values = max(int(chunk.num_values), 0)
            width = _WIDTHS.get(chunk.physical_type, 0)
            if chunk.physical_type == "FIXED_LEN_BYTE_ARRAY":
                width = max(int(parquet_file.schema.column(c).length or 0), 1)
            total += max(int(chunk.total_uncompressed_size), 0, values * width) + ROW_OVERHEAD_BYTES * (
                values + max(int(group.num_rows), 0))
    return total


#: Bytes of one decoded value of a Parquet physical type (text: its offsets only, the bytes come on top).
_WIDTHS = {"BOOLEAN": 1, "INT32": 4, "FLOAT": 4, "INT64": 8, "DOUBLE": 8, "INT96": 12, "BYTE_ARRAY": 8}


def leaf_columns(parquet_file, fields):
    """Indices of the Parquet leaf columns of top-level ``fields`` (indices into the Arrow schema)."""
    names = {parquet_file.schema_arrow.field(i).name for i in fields}
    schema = parquet_file.schema
    return [c for c in range(len(schema)) if schema.column(c).path.split(".")[0] in names]


def check_batch(batch, name, what):
    """Validate every buffer of a record batch or table in full; a crafted one is refused, not converted."""
    try:
        batch.validate(full=True)
    except (pa.ArrowException, ValueError) as exc:
        raise cannot_read(name, what, f"invalid data ({exc})") from None


def expanded_text_bytes(table):
    """Bytes the text and byte columns of ``table`` take once each cell is its own value (a dictionary's
    cells expanded, as in CSV text) [bytes]: a dictionary of one long string repeated is small until then."""
    total = 0
    for column in table.columns:
        if column_kind(column.type) not in ("text", "bytes"):
            continue
        for chunk in column.chunks:
            if pa.types.is_dictionary(chunk.type):
                lengths = pc.binary_length(chunk.dictionary)
                total += int(pc.sum(pc.take(lengths, chunk.indices)).as_py() or 0)
            else:
                total += int(pc.sum(pc.binary_length(chunk)).as_py() or 0)
    return total


def read_parquet(source, name, columns=None, allowed=None, limit=None):
    """A Parquet file's table, checked: column kinds, decoded size, every row group validated.

    Parameters
    ----------
    source : path, file object or pyarrow.NativeFile
        The Parquet file.
    name : str
        File name used in messages.
    columns : callable, optional
        ``columns(arrow_schema)`` -> ``{field index: allowed kinds}`` of the columns to read (the others
        are never decoded); default every column with ``allowed``.
    allowed : tuple of str, optional
        Kinds every column may have when ``columns`` is None (default numbers and text).
    limit : int, optional
        Most bytes the decoded columns may take; refused before reading from the metadata's sizes and
        again as row groups arrive.

    Returns
    -------
    pyarrow.Table
        Text columns dictionary-encoded (as stored: a repeated label is held once).
    """
    import pyarrow.parquet as pq

    try:
        parquet_file = pq.ParquetFile(source)
        schema = parquet_file.schema_arrow
    except (pa.ArrowException, OSError, ValueError, TypeError, IndexError) as exc:
        raise cannot_read(name, "Parquet", exc) from None
    wanted = columns(schema) if columns else {i: allowed or ("number", "text") for i in range(len(schema))}
    for i, kinds in wanted.items():
        check_kind(schema.field(i), name, kinds)
    try:
        check_budget_bytes(parquet_decoded_bytes(parquet_file, list(wanted)), limit, name)
        text = [schema.field(i).name for i in wanted if column_kind(schema.field(i).type) in ("text", "bytes")]
        reader = pq.ParquetFile(source, read_dictionary=text) if text else parquet_file
        names = [schema.field(i).name for i in sorted(wanted)]
        groups, used = [], 0
        for g in range(reader.metadata.num_row_groups):
            group = reader.read_row_group(g, columns=names, use_threads=False)
            check_batch(group, name, "Parquet")
            used += group.nbytes
            check_budget_bytes(used, limit, name)
            groups.append(group)
        table = pa.concat_tables(groups) if groups else reader.schema_arrow.empty_table().select(names)
    except InputError:
        raise
    except (pa.ArrowException, OSError, ValueError, TypeError, IndexError, KeyError) as exc:
        raise cannot_read(name, "Parquet", exc) from None
    return table


def read_feather(path, name, columns=None, limit=None):
    """A Feather (Arrow IPC file) table, checked like :func:`read_parquet`: kinds first, then every record batch
    validated in full and counted against ``limit`` [bytes] as it is read (compressed batches grow on reading)."""
    try:
        source = pa.memory_map(str(path))
        try:
            reader = pa.ipc.open_file(source)
        except pa.ArrowInvalid:  # Feather version 1, not an IPC file: read whole, then checked alike
            import pyarrow.feather as feather

            with warnings.catch_warnings():  # "V1 is deprecated" says nothing to the user about the log
                warnings.simplefilter("ignore", DeprecationWarning)
                whole = feather.read_table(str(path), memory_map=True)
            batches, schema = whole.to_batches(), whole.schema
        else:
            batches, schema = None, reader.schema
        wanted = columns(schema) if columns else {i: ("number", "text") for i in range(len(schema))}
        for i, kinds in wanted.items():
            check_kind(schema.field(i), name, kinds)
        names = [schema.field(i).name for i in sorted(wanted)]
        out, used = [], 0
        for k in range(len(batches) if batches is not None else reader.num_record_batches):
            batch = batches[k] if batches is not None else reader.get_batch(k)
            check_batch(batch, name, "Feather")
            batch = batch.select(names)
            used += batch.nbytes
            check_budget_bytes(used, limit, name)
            out.append(batch)
        table = pa.Table.from_batches(out, schema=schema.empty_table().select(names).schema)
    except InputError:
        raise
    except FileNotFoundError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=name) from None
    except (pa.ArrowException, OSError, ValueError, TypeError, IndexError, KeyError) as exc:
        raise cannot_read(name, "Feather", exc) from None
    return table

"""Columns of a CSV log as the pyarrow CSV engine reads them, turned into numpy arrays and categoricals.

Text cells arrive as dictionary-encoded bytes and are decoded here in the file's encoding, so that a cell
in another encoding is refused naming its row rather than shown as U+FFFD.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa

from collector_model.errors import InputError


def text_encoding(head):
    """Encoding of a log's text cells: UTF-8 when the first lines are (as
    :func:`~collector_model.inputs.text.decode_text` reads them), else
    Windows-1252."""
    try:
        head.decode("utf-8")
    except UnicodeDecodeError:
        return "cp1252"
    return "utf-8"


def to_numpy(chunks):
    """Float array of a column read piece by piece; (values, was_datetime)."""
    arrays = [a for chunk in chunks for a in chunk.chunks]
    is_time = bool(arrays) and pa.types.is_timestamp(arrays[0].type)
    if is_time:
        arrays = [a.cast(pa.int64()) for a in arrays]
    parts = [a.to_numpy(zero_copy_only=False) for a in arrays]
    values = np.concatenate(parts).astype(float, copy=False) if parts else np.zeros(0)
    return (values * 1e-9 if is_time else values), is_time


def _decode_cell(b, encoding, piece, entry, offset, name, column):
    """A text cell's bytes in the file's encoding; bytes of another encoding are refused naming their row."""
    try:
        return b.decode(encoding).strip()
    except UnicodeDecodeError as exc:
        first = int(np.argmax(piece.indices.fill_null(-1).to_numpy(zero_copy_only=False) == entry))
        raise InputError(f"the file mixes text encodings: its first lines are UTF-8 but byte {exc.start} of this cell "
                         f"(0x{b[exc.start]:02x}) is not", file=name, column=column, row=offset + first + 1,
                         expected="the whole file saved in one encoding (UTF-8)") from None


def to_categorical(chunks, encoding, name, column):
    """Codes and labels of a text channel read as dictionary-encoded bytes, decoded in the file's ``encoding``."""
    codes, lookup, offset = [], {}, 0
    for chunk in chunks:
        for piece in (chunk.chunks if isinstance(chunk, pa.ChunkedArray) else [chunk]):
            values = [_decode_cell(b, encoding, piece, k, offset, name, column) if isinstance(b, bytes) else ""
                      for k, b in enumerate(piece.dictionary.to_pylist())]
            offset += len(piece)
            local = np.array([lookup.setdefault(v, len(lookup)) for v in values] + [lookup.setdefault("", len(lookup))],
                             dtype=np.int64)
            idx = piece.indices.fill_null(len(values)).to_numpy(zero_copy_only=False)
            codes.append(local[idx])
    all_codes = np.concatenate(codes) if codes else np.zeros(0, dtype=np.int64)
    cat = pd.Categorical.from_codes(all_codes, categories=list(lookup))
    return cat.reorder_categories(sorted(cat.categories))  # same order as pd.Categorical of the values

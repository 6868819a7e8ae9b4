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


class FloatColumn:
    """A numeric column filled as the CSV is parsed, piece by piece, into one float array.

    Each piece's Arrow buffers are copied while they are fresh in the cache and freed with their piece: the values
    are copied once, and a one-hour log never holds all its columns twice (as Arrow chunks and as arrays: about 100
    MB more memory for a log of 80 MB, which a fresh process faults in). ``capacity`` [rows] is an estimate; the
    array grows when a piece goes beyond it.
    """

    def __init__(self, capacity):
        self.values = np.empty(max(int(capacity), 0))
        self.size = 0
        self.is_time = None

    def append(self, column):
        """Add the values of a pyarrow (chunked) array: float, or time stamps (seconds, as nanoseconds x 1e-9)."""
        for a in (column.chunks if isinstance(column, pa.ChunkedArray) else [column]):
            if self.is_time is None:
                self.is_time = pa.types.is_timestamp(a.type)
            if self.is_time:
                a = a.cast(pa.int64())
            end = self.size + len(a)
            if end > self.values.size:
                grown = np.empty(max(end, 2 * self.values.size))
                grown[:self.size] = self.values[:self.size]
                self.values = grown
            self.values[self.size:end] = a.to_numpy(zero_copy_only=False)
            self.size = end

    def result(self):
        """(values, was_datetime): the float array of the column, and whether it was read as date-times."""
        values = self.values[:self.size] if self.size * 1.25 >= self.values.size else self.values[:self.size].copy()
        if self.is_time:
            values *= 1e-9
        return values, bool(self.is_time)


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

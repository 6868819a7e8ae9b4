"""numpy's loops over a grid run one row at a time, on the arrays in place (the same results, bit for bit).

A map's terms depend on one axis each: a column of per-engine-speed terms (pump flow, Willans coefficients,
full-load power) meets a row of per-displacement terms (HST efficiency) and every grid operation broadcasts one
of them along the other axis. To run loops longer than a row, numpy's buffered iterator copies such an operand
into its buffer, expanded, row after row (numpy issues gh-13307, gh-17471): on a 1001 x 1001 map that copy
took most of each pass, and a pass over the grid took 3 to 5 times as long as the same pass over a flat array.
With ufunc buffers of one row's length nothing is left to grow, and each row runs as one loop with the
broadcast value read in place (numpy's SIMD loop for a scalar operand). Rows shorter than
:data:`MIN_ROW_POINTS` keep numpy's default, where the copy costs less than a loop call per row. Only how the
loops are cut changes, never an operation or its order, so every result is the same to the last bit.
"""

from __future__ import annotations

import contextlib
from functools import cached_property

import numpy as np

#: Shortest row [points] whose grid loops run one row at a time (measured: from about 300 points a row the
#: 1001-row maps ran 2-3.5 times faster, at 128-256 as fast as numpy's default, at 32-101 up to 2 times slower).
MIN_ROW_POINTS = 256
#: numpy asks for buffer sizes in multiples of this [elements].
_BUFFER_MULTIPLE = 16


@contextlib.contextmanager
def row_loops(shape):
    """numpy's ufunc loops in the block run a row of ``shape`` (its last axis) at a time, where the row has at
    least :data:`MIN_ROW_POINTS` points and fewer than numpy's buffer size; numpy's buffer size is restored
    afterwards (``numpy.errstate`` scopes it to this thread and context).

    Parameters
    ----------
    shape : tuple of int
        Shape of the grid the block computes.
    """
    with np.errstate():
        row = shape[-1] if len(shape) > 1 else 0
        if MIN_ROW_POINTS <= row < np.getbufsize():
            np.setbufsize(-(-row // _BUFFER_MULTIPLE) * _BUFFER_MULTIPLE)
        yield


class row_loop_property(cached_property):  # named like the decorator it extends
    """:func:`functools.cached_property` of a result whose ``shape`` is a grid's: computed once, when first
    read, in :func:`row_loops` of that shape."""

    def __get__(self, instance, owner=None):
        if instance is None:
            return self
        with row_loops(instance.shape):
            return super().__get__(instance, owner)

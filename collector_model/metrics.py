"""Goodness of fit of simulated against measured values: the one set of metrics every fit and validation reports.

Undefined values (the correlation of a constant, a percentage of a zero reading) are NaN in Python and
``null`` in JSON (:func:`undefined_to_null`); parameter objects holding them compare equal
(:class:`UndefinedEqual`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

#: Names of the entries :func:`fit_metrics` returns.
METRIC_NAMES = ("n", "r2", "r2_cod", "mape_pct", "rmse", "bias")


def _plain(values):
    """A 0-d result as a Python float (NaN as the one ``math.nan``, so equal calibrations compare equal)."""
    values = np.asarray(values, dtype=float)
    if values.ndim:
        return values
    return math.nan if np.isnan(values) else float(values)


def fit_metrics(measured, simulated):
    """Agreement of ``simulated`` with ``measured`` over the last axis (leading axes: draws, fields, ...).

    Parameters
    ----------
    measured : array_like
        Measured (or fitted-to) values, any unit; samples along the last axis.
    simulated : array_like
        Simulated or fitted values, same unit, broadcast with ``measured``.

    Returns
    -------
    dict
        ``n`` (samples), ``r2`` the squared Pearson correlation of measured and simulated [-] (the
        article's R2; NaN if either is constant), ``r2_cod`` the coefficient of determination
        ``1 - SS_res / SS_tot`` of simulated as a prediction of measured [-] (NaN if measured is
        constant), ``mape_pct`` ``100 mean(|sim - meas| / |meas|)`` [%] (NaN if a reading is 0),
        ``rmse`` and ``bias`` ``mean(sim - meas)`` in the quantity's unit. Floats for 1-D input,
        arrays of the leading shape otherwise.
    """
    m, s = np.broadcast_arrays(np.asarray(measured, dtype=float), np.asarray(simulated, dtype=float))
    n = m.shape[-1]
    resid = m - s
    m_flat, s_flat = np.all(m == m[..., :1], axis=-1), np.all(s == s[..., :1], axis=-1)
    mc, sc = m - m.mean(axis=-1, keepdims=True), s - s.mean(axis=-1, keepdims=True)
    if m.ndim == 1:
        # One sample set: the product numpy.corrcoef forms, so R2 reads as np.corrcoef's digit for digit.
        centred = np.stack([mc, sc])
        (s_mm, s_ms), (_, s_ss) = centred @ centred.T
    else:
        # Draws: a dot product per row (a stacked 2 x 2 matmul per draw is several times slower); equal to ~1e-16.
        s_mm, s_ms, s_ss = np.vecdot(mc, mc), np.vecdot(mc, sc), np.vecdot(sc, sc)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.true_divide(1, n - 1)
        r = (s_ms * f) / np.sqrt(s_mm * f) / np.sqrt(s_ss * f)
        ss_tot = np.sum(mc**2, axis=-1)
        cod = 1 - np.sum(resid**2, axis=-1) / ss_tot
        mape = 100 * np.mean(np.abs(s - m) / np.abs(m), axis=-1)
    return {
        "n": int(n),
        "r2": _plain(np.where(m_flat | s_flat, np.nan, np.clip(r, -1, 1) ** 2)),
        "r2_cod": _plain(np.where(m_flat, np.nan, cod)),
        "mape_pct": _plain(np.where(np.any(m == 0, axis=-1), np.nan, mape)),
        "rmse": _plain(np.sqrt(np.mean(resid**2, axis=-1))),
        "bias": _plain(np.mean(s - m, axis=-1)),
    }


def undefined_to_null(doc):
    """A copy of a JSON-bound document with every non-finite number as None (JSON has no NaN)."""
    if isinstance(doc, dict):
        return {k: undefined_to_null(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [undefined_to_null(v) for v in doc]
    if isinstance(doc, (float, np.floating)) and not np.isfinite(doc):
        return None
    return doc


def _undefined(value):
    return isinstance(value, float) and math.isnan(value)


def _same(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(a, b, equal_nan=True)
    return (_undefined(a) and _undefined(b)) or a == b


class UndefinedEqual:
    """Equality for frozen dataclasses (declared ``eq=False``) under which two undefined (NaN) fields are equal.

    A calibration restored from JSON or a cache then equals the one saved, whatever NaN it holds.
    """

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self))

    def __hash__(self):
        return hash(tuple(None if _undefined(v := getattr(self, f.name)) else v for f in dataclasses.fields(self)))


__all__ = ["METRIC_NAMES", "UndefinedEqual", "fit_metrics", "undefined_to_null"]

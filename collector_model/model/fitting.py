"""Least squares over an optional leading axis of draws, shared by every fit of the model.

A fit of samples shaped ``(n,)`` returns Python floats; samples shaped ``(..., n)`` (one row per
draw) give parameters shaped ``(..., 1)``, which broadcast against the samples they came from.
"""

from __future__ import annotations

import numpy as np


def fitted(values):
    """A parameter computed with ``keepdims`` over the sample axis: a float for one fit, else ``(..., 1)``.

    Parameters
    ----------
    values : array_like
        The parameter, shape ``(1,)`` for one fit or ``(..., 1)`` for a stack of fits [unit of the parameter].
    """
    values = np.asarray(values, dtype=float)
    return float(values[0]) if values.shape == (1,) else values


def least_squares(design, y):
    """Coefficients ``c`` minimising ``|design c - y|`` for one problem or a stack of them.

    Parameters
    ----------
    design : array_like
        ``(n, k)`` or ``(..., n, k)``.
    y : array_like
        ``(n,)`` or ``(..., n)``.

    Returns
    -------
    numpy.ndarray
        ``(k,)`` or ``(..., k)``.
    """
    design, y = np.asarray(design, dtype=float), np.asarray(y, dtype=float)
    if design.ndim == 2:
        # LAPACK's SVD solver for a single fit keeps the calibration's published digits.
        return np.linalg.lstsq(design, y, rcond=None)[0]
    # A stack: Householder QR per draw (numpy has no stacked lstsq); agrees with the SVD to ~1e-13.
    q, r = np.linalg.qr(design)
    return np.linalg.solve(r, np.swapaxes(q, -1, -2) @ y[..., None])[..., 0]


def polynomial_fit(x, y, degree):
    """Ascending coefficients of the least-squares polynomial through ``(x, y)``, for one ``y`` or draws of it.

    Parameters
    ----------
    x : array_like
        ``(n,)`` abscissae shared by every draw.
    y : array_like
        ``(n,)`` or ``(..., n)``.
    degree : int

    Returns
    -------
    tuple of (float or numpy.ndarray)
        ``degree + 1`` coefficients, floats or shaped ``(..., 1)`` (:func:`fitted`).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if y.ndim == 1:
        return tuple(float(c) for c in np.polynomial.polynomial.polyfit(x, y, degree))
    # Draws share the design: one pseudo-inverse serves them all (LAPACK's many-right-hand-side solver is slow here).
    coef = y @ np.linalg.pinv(np.polynomial.polynomial.polyvander(x, degree)).T
    return tuple(coef[..., i:i + 1] for i in range(degree + 1))

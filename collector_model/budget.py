"""The resource budget of a request: its size is estimated and refused before anything is allocated.

Every map, regression, optimum search, Monte Carlo band, duty-cycle pass and log filter asks
:func:`check_budget` with the sizes it is about to allocate; a refusal names the option that
sets the size, so a user knows what to change.
"""

from __future__ import annotations

import math

from collector_model.errors import InputError

#: Most values one request may compute: operating points x draws x steps (at the limit one quantity
#: takes 160 MB, so a whole request stays within a few GB).
MAX_VALUES = 20_000_000
#: Largest file one request may parse [bytes].
MAX_PARSE_BYTES = 200_000_000
#: Highest sampling rate a field log may have [Hz] (the study's logger records at 300 Hz).
MAX_SAMPLING_RATE_HZ = 100_000.0
#: Most samples a filter window may span.
MAX_WINDOW_SAMPLES = 1_000_000


def check_budget(what, option, points=1, draws=1, steps=1, limit=MAX_VALUES):
    """Refuse a request of ``points x draws x steps`` values above ``limit``; returns the product.

    Parameters
    ----------
    what : str
        The request, for the message ("the map").
    option : str
        The option (or widget) that sets its size, named in the message ("--engine-speed / --displacement").
    points, draws, steps : int or float
        Operating points, Monte Carlo draws and time steps (any may be a float estimate, even inf or NaN).
    limit : int
        Most values accepted.
    """
    sizes = {"points": float(points), "draws": float(draws), "steps": float(steps)}
    total = math.prod(sizes.values())
    if not all(math.isfinite(v) and v >= 0 for v in sizes.values()) or not total <= limit:
        shown = " x ".join([f"{v:,.0f} {k}" for k, v in sizes.items() if v != 1] or ["1 points"])
        raise InputError(f"{what} needs {shown}, more than the budget of {limit:,} values",
                         expected=f"a smaller request: change {option}")
    return int(total)


def check_parse_size(n_bytes, name, limit=MAX_PARSE_BYTES, instead="split it, or average it to a lower rate"):
    """Refuse a file larger than ``limit`` [bytes] before it is parsed; ``instead`` says what to do with a larger one."""
    if n_bytes > limit:
        raise InputError(f"the file has {n_bytes:,} bytes ({n_bytes / 1e6:.1f} MB), more than the {limit:,} bytes "
                         f"({limit / 1e6:g} MB) that can be read here", file=name, expected=f"a smaller file: {instead}")

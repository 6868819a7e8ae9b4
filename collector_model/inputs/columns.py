"""Header matching shared by tables and raw logs: normalised header keys and one synonym matcher."""

from __future__ import annotations

import re
from functools import lru_cache

#: Distinct header texts whose keys are kept: every file matches its headers against every dataset type's
#: spellings, and header matching was most of the time of reading a small table.
KEY_CACHE_SIZE = 8192

_NOT_KEY = re.compile(r"[^0-9a-z]+")
_PER = re.compile(r"(?<=_)per_")


def normalise_header(text):
    """Lower-case a header and reduce units and punctuation to underscores ("Fuel rate (kg/h)" -> "fuel_rate_kg_h")."""
    text = str(text).replace("\ufeff", "").strip().lower()
    text = text.replace("/", "_").replace("%", "pct")
    return _NOT_KEY.sub("_", text).strip("_")


def header_key(text):
    """:func:`normalise_header` with ``_per_`` read as ``/``, so ``fuel_rate_kg_per_h`` and ``Fuel rate (kg/h)`` compare equal."""
    return _header_key(str(text))


@lru_cache(maxsize=KEY_CACHE_SIZE)
def _header_key(text):
    return _PER.sub("", normalise_header(text))


def match_headers(headers, spellings, *, units=None, taken=()):
    """First free header matching each column, with the unit written after the spelling.

    Columns are matched in the order of ``spellings``, and each column's spellings in order; a
    header matches a spelling when their :func:`header_key` are equal, or, for a column with unit
    spellings, when the header is the spelling followed by one of them (``Fuel in (L/h)``).

    Parameters
    ----------
    headers : sequence of str
        Header cells as written.
    spellings : dict
        ``{column: tuple of header spellings}``.
    units : dict, optional
        ``{column: {unit spelling (a header key): unit label}}`` (see
        :func:`collector_model.inputs.units.unit_aliases`).
    taken : iterable of int
        Header positions already assigned (by a user's column map).

    Returns
    -------
    dict
        ``{column: (header position, unit label or None)}`` for the columns found.
    """
    keys = [header_key(h) for h in headers]
    taken = set(taken)
    found = {}
    for column, candidates in spellings.items():
        aliases = (units or {}).get(column) or {}
        for spelling in candidates:
            stem = header_key(spelling)
            hit = None
            for i, key in enumerate(keys):
                if i in taken or not key.startswith(stem):
                    continue
                if key == stem:
                    hit = (i, None)
                elif aliases and key[len(stem):len(stem) + 1] == "_" and key[len(stem) + 1:] in aliases:
                    hit = (i, aliases[key[len(stem) + 1:]])
                if hit:
                    break
            if hit:
                found[column] = hit
                taken.add(hit[0])
                break
    return found

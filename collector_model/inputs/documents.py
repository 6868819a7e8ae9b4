"""JSON and TOML documents (calibrations, scenarios, machine specifications) parsed with every failure an InputError.

Beyond syntax errors, the parsers raise ValueError for integers of more than 4,300 digits and
RecursionError for deeply nested arrays; both are refused here as what they are, bad input.
"""

from __future__ import annotations

import json
import tomllib

from collector_model.budget import check_parse_size
from collector_model.errors import InputError

#: Largest calibration, scenario or machine specification file [bytes] (they are a few kB).
MAX_DOCUMENT_BYTES = 1_000_000
#: What a larger document is: not one of these (the command line reads no larger one either).
DOCUMENT_SIZE_HINT = "calibration, scenario and machine files have a few kB, and no larger one is read anywhere"


def _text(raw, name, expected):
    if isinstance(raw, (bytes, bytearray)):
        check_parse_size(len(raw), name, MAX_DOCUMENT_BYTES, DOCUMENT_SIZE_HINT)
        try:
            return bytes(raw).decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise InputError(f"the file is not UTF-8 text (undecodable byte at offset {exc.start})", file=name,
                             expected=expected) from None
    if not isinstance(raw, str):
        raise InputError(f"cannot read a {type(raw).__name__} as text", file=name, expected=expected)
    check_parse_size(len(raw), name, MAX_DOCUMENT_BYTES, DOCUMENT_SIZE_HINT)
    return raw


def _parse(raw, name, expected, loads, syntax_error, kind):
    text = _text(raw, name, expected)
    try:
        return loads(text)
    except syntax_error as exc:
        raise InputError(f"not valid {kind} ({exc})", file=name, expected=expected) from None
    except ValueError as exc:  # an integer of more than 4,300 digits
        raise InputError(f"not readable {kind} ({str(exc).split(';')[0]})", file=name, expected=expected) from None
    except RecursionError:
        raise InputError(f"the {kind} is nested too deeply", file=name, expected=expected) from None


def parse_json(raw, name, expected):
    """The document of JSON text or bytes; ``expected`` describes a valid file in the error."""
    return _parse(raw, name, expected, json.loads, json.JSONDecodeError, "JSON")


def parse_toml(raw, name, expected):
    """The document of TOML text or bytes; ``expected`` describes a valid file in the error."""
    return _parse(raw, name, expected, tomllib.loads, tomllib.TOMLDecodeError, "TOML")

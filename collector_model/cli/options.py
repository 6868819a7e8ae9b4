"""Argument types shared by the command-line parsers (argparse refuses bad values with exit status 2)."""

from __future__ import annotations

import argparse

#: Largest random seed accepted (numpy takes any non-negative integer; 2**63 keeps seeds printable and portable).
MAX_SEED = 2**63 - 1


def seed(text):
    """A random seed: an integer from 0 to :data:`MAX_SEED`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed {text!r:.40} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed {value} is out of range (0 to 2**63 - 1)")
    return value

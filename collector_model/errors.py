"""The errors a user can act on: bad input (:class:`InputError`) and a stored project that refuses a request
(:class:`ProjectError`)."""

from __future__ import annotations

import numpy as np


class InputError(ValueError):
    """Input the model cannot use, with where it is and what was expected.

    Parameters
    ----------
    message : str
        What is wrong, in words a user can act on.
    file : str, optional
        Name of the file (or dataset) the problem is in.
    column : str, optional
        Column the problem is in.
    row : int or sequence of int, optional
        1-based data row number(s) (header excluded) the problem is in.
    expected : str, optional
        What a valid value looks like.
    against : str or tuple of str, optional
        The other file(s) (table, machine specification) the values of ``file`` were checked against, when the
        problem is that they disagree.
    """

    def __init__(self, message, *, file=None, column=None, row=None, expected=None, against=None):
        self.message = message
        self.file = file
        self.column = column
        self.row = row
        self.expected = expected
        self.against = against
        super().__init__(self.__str__())

    def __str__(self):
        where = [f"file '{self.file}'"] if self.file else []
        text = ", ".join(where + self.location) + ": " if where or self.location else ""
        text += self.message
        if self.against:
            text += ", checked against " + " and ".join(f"'{a}'" for a in self.against_files)
        if self.expected:
            text += f" (expected {self.expected})"
        return text

    @property
    def against_files(self):
        """``against`` as a tuple of file names (empty without)."""
        if not self.against:
            return ()
        return (self.against,) if isinstance(self.against, str) else tuple(a for a in self.against if a)

    @property
    def location(self):
        """``["column '...'", "rows ..."]``: where in the file, without the file."""
        where = []
        if self.column:
            where.append(f"column '{self.column}'")
        if self.row is not None:
            rows = [self.row] if isinstance(self.row, int) else list(self.row)
            shown = ", ".join(str(r) for r in rows[:10])
            more = f" (+{len(rows) - 10} more)" if len(rows) > 10 else ""
            where.append(f"row{'s' if len(rows) > 1 else ''} {shown}{more}")
        return where


def is_finite_number(value):
    """True for a finite int or float (numpy scalars included), False for bools, text, None, NaN and infinities."""
    if not isinstance(value, (int, float, np.integer, np.floating)) or isinstance(value, (bool, np.bool_)):
        return False
    try:
        return bool(np.isfinite(float(value)))
    except OverflowError:  # an integer beyond the float range (TOML and JSON allow 10**400)
        return False


class ProjectError(Exception):
    """A request on a stored project that the store's state refuses, though the input is well formed: no project
    with that id, a save from a version older than the stored one, a zip imported before, a database that
    cannot be reached.

    Parameters
    ----------
    message : str
        What is wrong, in words a user can act on.
    expected : str, optional
        What would succeed.
    """

    def __init__(self, message, *, expected=None):
        self.message = message
        self.expected = expected
        super().__init__(message + (f" (expected {expected})" if expected else ""))


#: Errors whose message is shown to the user as one line (exit status 2 on the command line), never a traceback.
USER_ERRORS = (InputError, ProjectError)


class InfeasibleRequestError(InputError):
    """A request the machine cannot satisfy (for example no feasible operating point)."""


class ImplausibleCalibrationError(InputError):
    """Tables from which a calibration no real collector can have was identified (an efficiency above 1, ...)."""

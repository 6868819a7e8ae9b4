"""ASAM MDF4 logs read with :mod:`asammdf` into the table of cells a CSV log gives.

Channel groups recorded at different rates are put on the time base of the fastest group, slower
channels held at their last value (what a logger's CSV export does). A file asammdf cannot open is
refused in one line: asammdf's finaliser of the half-built object, which fails on such a file and
would print its traceback, runs while that is filtered out, and what asammdf prints or logs about
the file is dropped (its error becomes the refusal).
"""

from __future__ import annotations

import contextlib
import gc
import io
import logging
import sys
from pathlib import Path

import pandas as pd

from collector_model.errors import InputError
from collector_model.inputs.arrow_tables import cannot_read

#: The first bytes of an MDF file: the file identifier (finalised, or left unfinalised by a logger).
MDF_MAGIC = (b"MDF     ", b"UnFinMF ")


def header_with_unit(name, unit):
    """``"name [unit]"``, or the name alone when it has no unit or already says it."""
    unit = (unit or "").strip()
    return f"{name} [{unit}]" if unit and unit.lower() not in name.lower() else name


def _is_asammdf_finaliser(unraisable):
    obj = unraisable.object
    return getattr(obj, "__name__", "") == "__del__" and getattr(obj, "__module__", "").startswith("asammdf")


@contextlib.contextmanager
def _quiet_finalisers():
    """Drop the 'Exception ignored in MDF4.__del__' report of a half-opened file (others pass on) and what
    asammdf prints on a bad file (tracebacks and block dumps on standard output, which may be the summary).

    Yields a dict: set ``failed`` when an error was caught inside, so that the half-built objects its
    traceback held are collected while the filter is on.
    """
    previous, state = sys.unraisablehook, {"failed": False}

    def hook(unraisable):
        if not _is_asammdf_finaliser(unraisable):
            previous(unraisable)

    sys.unraisablehook = hook
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield state
    except BaseException:
        state["failed"] = True
        raise
    finally:
        if state["failed"]:
            gc.collect(1)  # the objects just made: a full collection is slow
        sys.unraisablehook = previous


def _mdf_text(value, name, channel, index):
    """An MDF text sample as str; bytes that are not UTF-8 are refused naming the channel and row."""
    if not isinstance(value, bytes):
        return str(value)
    try:
        return value.decode("utf-8").strip("\x00 ")
    except UnicodeDecodeError as exc:
        raise InputError(f"the text channel holds bytes that are not UTF-8 (byte {exc.start} of the sample: "
                         f"0x{value[exc.start]:02x})", file=name, column=str(channel), row=index + 1,
                         expected="text channels written in UTF-8") from None


def _open(path, name):
    from asammdf import MDF

    # asammdf logs each problem of a bad file to standard error as well as raising it; the raise becomes the
    # one-line refusal, so its log lines would only repeat it with a dump of the file's blocks
    logging.getLogger("asammdf").disabled = True

    try:
        with open(path, "rb") as fh:
            magic = fh.read(8)
    except FileNotFoundError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", file=name) from None
    if magic not in MDF_MAGIC:
        raise InputError(f"the file cannot be read as MDF4: it does not start with the MDF identifier "
                         f"(starts with {magic[:8]!r})", file=name, expected="an MDF4 file written by a data logger")
    reason = None
    with _quiet_finalisers() as state:
        try:
            return MDF(str(path))
        except Exception as exc:  # noqa: BLE001 - any reader failure is a bad file, reported in one line
            reason = cannot_read(name, "MDF4", exc)
            state["failed"] = True
    raise reason


def mdf_frame(path, name):
    """Cells of an MDF4 log: the master channel as ``time_s`` and one column per channel, headers with units."""
    mdf = _open(path, name)
    try:
        with _quiet_finalisers():
            frame, units = _resampled(mdf, name)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - a file asammdf opened but cannot resample is a bad file too
        raise cannot_read(name, "MDF4", exc) from None
    finally:
        with _quiet_finalisers(), contextlib.suppress(Exception):
            mdf.close()
    for c in frame.columns:
        if frame[c].dtype == object:  # MDF text channels arrive as bytes (NUL-padded)
            frame[c] = pd.Categorical([_mdf_text(v, name, c, i) for i, v in enumerate(frame[c].to_numpy())])
    frame.columns = [header_with_unit(c, units.get(c)) for c in frame.columns]
    frame.insert(0, "time_s", frame.index.to_numpy(dtype=float))
    return frame.reset_index(drop=True)


def _resampled(mdf, name):
    mdf.configure(float_interpolation=0, integer_interpolation=0)  # hold the last value, as a logger does
    units, sizes = {}, {}
    for index, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(index)
        for k, ch in enumerate(group.channels):
            if k != master:
                units.setdefault(ch.name, ch.unit)
        sizes[index] = int(group.channel_group.cycles_nr)
    if not sizes or max(sizes.values()) == 0:
        raise InputError("the MDF file holds no samples", file=Path(str(name)).name,
                         expected="channel groups with recorded samples")
    fastest = max(sizes, key=sizes.get)
    return mdf.to_dataframe(raster=mdf.get_master(fastest), time_from_zero=False), units

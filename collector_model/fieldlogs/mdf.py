"""ASAM MDF4 logs read with :mod:`asammdf` into the table of cells a CSV log gives.

Channel groups recorded at different rates are put on the time base of the fastest group, slower
channels held at their last value (what a logger's CSV export does). Only the channels the log uses
are extracted; the samples of a variable-length (text) channel are cut here from offsets and lengths
checked against its signal data, never by asammdf's C code, which trusts them (a damaged or crafted
file made it read past its buffer). A file asammdf cannot open is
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

import numpy as np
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


def mdf_frame(path, name, wanted=None):
    """Cells of an MDF4 log: the master channel as ``time_s`` and one column per channel, headers with units.

    Parameters
    ----------
    path : str or pathlib.Path
        The MDF4 file.
    name : str
        File name used in messages.
    wanted : callable, optional
        ``wanted(headers)`` -> positions of the headers to read (the channels the log uses); the
        others are never extracted and are named in ``attrs["notes"]``. Default: every channel.
    """
    mdf = _open(path, name)
    try:
        with _quiet_finalisers():
            frame, unread = _resampled(mdf, name, wanted)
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
    frame.insert(0, "time_s", frame.index.to_numpy(dtype=float))
    frame = frame.reset_index(drop=True)
    if unread:
        frame.attrs["notes"] = [f"ignored column(s), not read: {', '.join(unread)}"]
    return frame


def _channels(mdf):
    """``{channel name: (group, index, header)}`` of the channels that are not masters, the first of each name."""
    found = {}
    for group_index, group in enumerate(mdf.groups):
        master = mdf.masters_db.get(group_index)
        for index, ch in enumerate(group.channels):
            if index != master:
                found.setdefault(ch.name, (group_index, index, header_with_unit(ch.name, ch.unit)))
    return found


def _is_variable_length(mdf, group_index, index):
    from asammdf.blocks.v4_constants import CHANNEL_TYPE_VLSD

    return getattr(mdf.groups[group_index].channels[index], "channel_type", None) == CHANNEL_TYPE_VLSD


def _variable_length_samples(mdf, group_index, index, name, header):
    """Samples of a variable-length (text) channel as bytes, each checked to lie inside the channel's signal data.

    asammdf's C extraction of such samples trusts the offsets and lengths the file records: a crafted or
    damaged one makes it read and copy outside its buffer (SIGSEGV). So the offsets are read as numbers
    (what asammdf itself does to size the samples) and the samples cut here, from the checked bytes.
    """
    mdf4 = mdf._mdf
    group = mdf4.groups[group_index]
    offsets = mdf4._get_scalar(group.channels[index], group, group_index, index, group.channel_dependencies[index],
                               raster=None, data=None, ignore_invalidation_bits=True, record_offset=0,
                               record_count=None, master_is_required=False, skip_vlsd=True)[0]
    data = mdf4._load_signal_data(group, index)
    if offsets.dtype.kind in "ui" and offsets.ndim == 1:
        starts = offsets.astype(np.uint64)  # a negative offset becomes one past any file
        # asammdf reads the samples from the first offset on: one before it is no sample of this channel
        if not len(starts) or (len(data) >= 4 and bool((starts <= len(data) - 4).all() & (starts >= starts[0]).all())):
            starts = starts.astype(np.int64)
            size_bytes = np.frombuffer(data, np.uint8)[starts[:, None] + np.arange(4)].astype(np.int64)
            ends = starts + 4 + (size_bytes << np.arange(0, 32, 8)).sum(axis=1)  # each sample's uint32 length
            if bool((ends <= len(data)).all()):
                return np.array([data[a + 4:b] for a, b in zip(starts.tolist(), ends.tolist(), strict=True)], dtype=object)
    raise InputError("the samples of the text channel do not lie inside its signal data (the file is damaged or "
                     "crafted)", file=name, column=header, expected="an MDF4 file written by a data logger")


def _held(mdf, group_index, samples, times_s):
    """``samples`` of group ``group_index`` at ``times_s`` [s], each the last recorded at or before (the first before
    the group starts)."""
    own = mdf.get_master(group_index)
    if len(own) != len(samples):
        raise ValueError(f"{len(samples)} samples against {len(own)} time stamps in channel group {group_index}")
    return samples[np.clip(np.searchsorted(own, times_s, side="right") - 1, 0, None)] if len(own) else \
        np.full(len(times_s), b"", dtype=object)


def _resampled(mdf, name, wanted):
    """The channels ``wanted`` picks on the time base of the fastest group, and the headers left unread."""
    mdf.configure(float_interpolation=0, integer_interpolation=0)  # hold the last value, as a logger does
    sizes = {index: int(group.channel_group.cycles_nr) for index, group in enumerate(mdf.groups)}
    if not sizes or max(sizes.values()) == 0:
        raise InputError("the MDF file holds no samples", file=Path(str(name)).name,
                         expected="channel groups with recorded samples")
    channels = _channels(mdf)
    names = list(channels)
    picked = set(range(len(names))) if wanted is None else set(wanted([h for _, _, h in channels.values()]))
    chosen = [n for i, n in enumerate(names) if i in picked]
    fixed = [(n, *channels[n][:2]) for n in chosen if not _is_variable_length(mdf, *channels[n][:2])]
    raster = mdf.get_master(max(sizes, key=sizes.get))
    frame = mdf.to_dataframe(channels=fixed, raster=raster, time_from_zero=False) if fixed else \
        pd.DataFrame(index=pd.Index(raster, name="timestamps"))
    for n in chosen:
        group_index, index, header = channels[n]
        if n not in frame and _is_variable_length(mdf, group_index, index):
            samples = _variable_length_samples(mdf, group_index, index, name, header)
            frame[n] = _held(mdf, group_index, samples, frame.index.to_numpy())
    frame = frame[[n for n in chosen if n in frame]]
    frame.columns = [channels[n][2] for n in frame.columns]
    return frame, [channels[n][2] for i, n in enumerate(names) if i not in picked]

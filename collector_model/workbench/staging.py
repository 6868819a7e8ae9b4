"""Staged uploads: the files a user gave, kept as given, read again as a whole against the machine in use.

A table's derived columns (sprocket speed) and plausible ranges (sensor ranges) depend on the
machine specification, so a table uploaded before the specification must be read again once it
arrives. The dashboard therefore keeps every upload as the user gave it (:class:`Upload`) and reads
the whole set against its machine (:func:`read_set`) after each change: the same files give the
same data whatever the order they came in.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field, replace

import pandas as pd

from collector_model.budget import MAX_PARSE_BYTES, check_parse_size
from collector_model.inputs.datasets import DATASET_TYPES, LOADERS, CsvCells, default_datasets, loader_options, read_csv_text
from collector_model.inputs.documents import DOCUMENT_SIZE_HINT, MAX_DOCUMENT_BYTES
from collector_model.inputs.spec import MachineSpec, study_machine

_CLI = "python -m collector_model"
_TABLE_OPTIONS = {"field": "--field", "hydraulic": "--hydraulic", "no_load": "--no-load", "full_load": "--engine-full-load",
                  "hst_reference": "--hst-reference"}
#: The dashboard's upload slots: slot -> (largest file [bytes], what to do with a larger one). The command line
#: reads tables, logs and project zips of any size, so it is the way for larger ones.
UPLOAD_SLOTS = {
    **{key: (MAX_PARSE_BYTES, f"read it with `{_CLI} calibrate {option} FILE.csv`, or summarize a raw log with "
                                 f"`{_CLI} logs summarize`")
       for key, option in _TABLE_OPTIONS.items()},
    "logs": (MAX_PARSE_BYTES, f"summarize it with `{_CLI} logs summarize LOG.csv` and upload the summary as the field table"),
    "profile": (MAX_PARSE_BYTES, f"use it with `{_CLI} optimise-design --profile PROFILE.csv`"),
    "project": (MAX_PARSE_BYTES, f"import it with `{_CLI} projects import P.zip`"),
    **{key: (MAX_DOCUMENT_BYTES, DOCUMENT_SIZE_HINT) for key in ("machine", "calibration", "scenario")},
}


def check_upload_size(slot, name, size):
    """Refuse an upload of ``size`` [bytes] into ``slot`` (see :data:`UPLOAD_SLOTS`) above its budget, before it is read.

    Raises InputError naming the file, its size, the limit and what to do with a larger file.
    """
    limit, instead = UPLOAD_SLOTS[slot]
    check_parse_size(int(size), name, limit, instead)


def max_upload_mb():
    """Streamlit's ``server.maxUploadSize`` [MiB] that admits the largest file any slot reads."""
    return math.ceil(max(limit for limit, _ in UPLOAD_SLOTS.values()) / 2**20)


@dataclass(frozen=True, eq=False)  # compared by identity: a staged upload is the same file or another
class Upload:
    """One uploaded file (or a table built in the dashboard) and how to read it.

    Attributes
    ----------
    key : str
        Dataset type (see :data:`~collector_model.inputs.datasets.DATASET_TYPES`) or ``"machine"``.
    name : str
        File name shown as the source.
    data : bytes or None
        The file's bytes (CSV, or TOML for the machine).
    column_map, units : dict
        The user's column mapping and units (see :func:`~collector_model.inputs.datasets.load_dataset`).
    fuel_density_kg_per_l : float or None
        For fuel in L/h; the reader's default when None.
    frame : pandas.DataFrame or None
        A table already read (for example a log summary), used as it is instead of ``data``.
    unit_overrides : dict
        ``{column: unit label}`` the user settled against the header after a unit cross-check
        (see :func:`~collector_model.inputs.datasets.load_dataset`).
    cells : CsvCells or None
        ``data`` parsed (:class:`~collector_model.inputs.datasets.CsvCells`): each reading against a machine, a
        mapping or a unit validates these cells instead of parsing the file again.
    """

    key: str
    name: str
    data: bytes | None = None
    column_map: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    fuel_density_kg_per_l: float | None = None
    frame: pd.DataFrame | None = None
    unit_overrides: dict = field(default_factory=dict)
    cells: CsvCells | None = None


def read_machine(uploads):
    """The machine specification of a set of uploads: the uploaded one, else the study's."""
    up = uploads.get("machine")
    return study_machine() if up is None else MachineSpec.from_toml(up.data, up.name)


#: ``id(table) -> (weak reference, upload, loader options)`` of the tables :func:`read_upload` read from bytes: a
#: project then stores a reference to the upload instead of the table (the same reading gives the same table).
_READINGS = {}


def read_upload(upload, machine):
    """An uploaded table read against ``machine`` (raises InputError naming the file)."""
    if upload.frame is not None:
        return upload.frame
    density = {} if upload.fuel_density_kg_per_l is None else {"fuel_density_kg_per_l": upload.fuel_density_kg_per_l}
    source = upload.data if upload.cells is None else upload.cells
    options = loader_options(upload.key, machine)
    frame = LOADERS[upload.key](source, name=upload.name, column_map=upload.column_map, units=upload.units,
                                unit_overrides=upload.unit_overrides, **density, **options)
    ident = id(frame)
    read = replace(upload, cells=None)  # the bytes and how they were read; the parsed cells are not kept for it
    _READINGS[ident] = (weakref.ref(frame, lambda _ref: _READINGS.pop(ident, None)), read, options)
    return frame


def reading_of(frame):
    """``(upload, loader options)`` that :func:`read_upload` read ``frame`` with, or None for a table not read
    from an upload's bytes."""
    hit = _READINGS.get(id(frame))
    return hit[1:] if hit is not None and hit[0]() is frame else None


def with_cells(uploads):
    """``{key: Upload}`` with every table given as bytes parsed (:attr:`Upload.cells`), each file once for all the
    readings that follow (raises InputError naming a file that cannot be parsed)."""
    return {key: replace(up, cells=CsvCells(*read_csv_text(up.data, up.name)))
            if key in LOADERS and up.data is not None and up.frame is None and up.cells is None else up
            for key, up in uploads.items()}


def read_set(uploads, read=None):
    """The study's datasets with every upload of ``{key: Upload}`` read against the uploads' machine (``read``:
    ``{key: table}`` of uploads already read against it, used as they are)."""
    read = read or {}
    ds = default_datasets()
    machine = read_machine(uploads)
    if "machine" in uploads:
        ds = ds.with_table("machine", machine, uploads["machine"].name)
    for key in DATASET_TYPES:
        if key in uploads:
            frame = read[key] if key in read else read_upload(uploads[key], machine)
            ds = ds.with_table(key, frame, frame.attrs.get("source", uploads[key].name))
    return ds

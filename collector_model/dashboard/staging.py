"""Staged uploads: the files a user gave, kept as given, read again as a whole against the machine in use.

A table's derived columns (sprocket speed) and plausible ranges (sensor ranges) depend on the
machine specification, so a table uploaded before the specification must be read again once it
arrives. The dashboard therefore keeps every upload as the user gave it (:class:`Upload`) and reads
the whole set against its machine (:func:`read_set`) after each change: the same files give the
same data whatever the order they came in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

from collector_model.inputs.datasets import DATASET_TYPES, LOADERS, default_datasets, loader_options
from collector_model.inputs.spec import MachineSpec, study_machine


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
    """

    key: str
    name: str
    data: bytes | None = None
    column_map: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    fuel_density_kg_per_l: float | None = None
    frame: pd.DataFrame | None = None


def read_machine(uploads):
    """The machine specification of a set of uploads: the uploaded one, else the study's."""
    up = uploads.get("machine")
    return study_machine() if up is None else MachineSpec.from_toml(up.data, up.name)


def read_upload(upload, machine):
    """An uploaded table read against ``machine`` (raises InputError naming the file)."""
    if upload.frame is not None:
        return upload.frame
    density = {} if upload.fuel_density_kg_per_l is None else {"fuel_density_kg_per_l": upload.fuel_density_kg_per_l}
    return LOADERS[upload.key](upload.data, name=upload.name, column_map=upload.column_map, units=upload.units,
                               **density, **loader_options(upload.key, machine))


def read_set(uploads):
    """The study's datasets with every upload of ``{key: Upload}`` read against the uploads' machine."""
    ds = default_datasets()
    machine = read_machine(uploads)
    if "machine" in uploads:
        ds = ds.with_table("machine", machine, uploads["machine"].name)
    for key in DATASET_TYPES:
        if key in uploads:
            frame = read_upload(uploads[key], machine)
            ds = ds.with_table(key, frame, frame.attrs.get("source", uploads[key].name))
    return ds

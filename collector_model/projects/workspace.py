"""A project's workspace as plain data: a JSON document plus the bytes it refers to by SHA-256 digest.

The document holds the five input tables and the machine specification (parsed, as Parquet, and the bytes as
uploaded with their column mapping and units; a table read from an upload is stored as a reference to the upload's
bytes and how they were read), the calibration options, the calibration in use
(JSON, exact), the scenarios (TOML), the duty-cycle segments and the settings of the log summary
in use (raw logs only by digest). Reading it back checks every table like an upload, so a stored
or imported project is data, never trusted code.
"""

from __future__ import annotations

import io
import weakref
from dataclasses import dataclass, field, replace

import pandas as pd

from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration
from collector_model.inputs.datasets import DATASET_TYPES, DEFAULT_SOURCE, LOADERS, Datasets, loader_options
from collector_model.inputs.scenarios import load_scenario, scenario_to_toml
from collector_model.inputs.spec import MachineSpec
from collector_model.model.simulation import Scenario
from collector_model.projects.store import Blobs, digest
from collector_model.workbench import staging
from collector_model.workbench import state as workbench

#: Version of the document layout (stored in every document, checked when read): 3 stores a table read from an
#: upload as the upload's digest and reading (``upload``), any other as Parquet (``parquet_digest``); documents of
#: version 2 (every table as Parquet) and 1 (tables as CSV, ``csv_digest``) are read as well.
FORMAT = 3
READ_FORMATS = (1, 2, 3)


@dataclass(frozen=True)
class Upload:
    """A table's file as uploaded, with the column mapping, units and fuel density it was read with."""

    key: str
    name: str
    data: bytes
    column_map: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    fuel_density_kg_per_l: float | None = None
    #: ``{column: unit}`` the user settled against the header after a unit cross-check (read as written here)
    unit_overrides: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Workspace:
    """Everything a project keeps.

    Attributes
    ----------
    workbench : Workbench
        Tables, calibration options and the calibration in use.
    scenarios : tuple of Scenario
    uploads : dict
        ``{dataset key: Upload}`` of the tables that came from an upload.
    log_summary : dict or None
        How the field table was made from raw logs (files by digest, settings, windows left out).
    duty_segments : pandas.DataFrame or None
        The duty-cycle segment table as edited.
    """

    workbench: workbench.Workbench
    scenarios: tuple = (Scenario(),)
    uploads: dict = field(default_factory=dict)
    log_summary: dict | None = None
    duty_segments: pd.DataFrame | None = None


def log_summary_record(source, files, settings, fuel_density_kg_per_l, windows_left_out):
    """What a log summary used as the field table was made of: raw logs (name, SHA-256), settings, windows left out."""
    return {"source": str(source),
            "logs": [{"name": f.name, "sha256": f.digest, "synthetic": bool(f.synthetic)} for f in files],
            "settings": {k: v for k, v in dict(settings).items()},
            "fuel_density_kg_per_l": float(fuel_density_kg_per_l),
            "windows_left_out": sorted(str(w) for w in windows_left_out)}


def _put(data, blobs):
    key = digest(data)
    blobs.put_hashed(key, bytes(data))
    return key


#: ``id(bytes) -> (weak reference to the upload holding them, digest)``: an upload's bytes are hashed once, not at
#: every save (uploads are frozen: while the upload lives, its bytes are the ones hashed).
_UPLOAD_DIGESTS = {}


def _put_upload(up, blobs):
    """The digest of an upload's bytes (hashed once per upload), kept in ``blobs``."""
    hit = _UPLOAD_DIGESTS.get(id(up.data))
    if hit is not None and hit[0]() is not None and hit[0]().data is up.data:
        blobs.put_hashed(hit[1], up.data)
        return hit[1]
    key = _put(up.data, blobs)
    ident = id(up.data)
    _UPLOAD_DIGESTS[ident] = (weakref.ref(up, lambda _ref: _UPLOAD_DIGESTS.pop(ident, None)), key)
    return key


def _upload_record(up, blobs):
    """An upload as the document keeps it: its name, the digest of its bytes and how they were read."""
    return {"name": up.name, "upload_digest": _put_upload(up, blobs), "column_map": dict(up.column_map),
            "units": dict(up.units), "fuel_density_kg_per_l": up.fuel_density_kg_per_l,
            "unit_overrides": dict(up.unit_overrides)}


#: ``id(table) -> (weak reference, digest, document key, stored bytes or None)``: a table's bytes are written once
#: per table object, not at every save (the workbench shares unchanged tables between its states); a table read
#: from a project keeps the bytes it was read from, which another version of pyarrow might not write alike.
_TABLE_DIGESTS = {}


def _parquet_bytes(frame):
    """A parsed table's cells as Parquet (float64 kept exactly; no pandas metadata: what is read back is the cells,
    checked like an upload). Only text columns are dictionary-encoded: measured numbers rarely repeat, and trying
    to encode them took three quarters of the time of writing a 300,000-row table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(None)
    text = [f.name for f in table.schema if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)]
    out = pa.BufferOutputStream()
    pq.write_table(table, out, use_dictionary=text, compression="snappy")
    return out.getvalue().to_pybytes()


#: Document keys of a stored table's digest: Parquet, or CSV in a document written before tables were Parquet.
TABLE_KEYS = ("parquet_digest", "csv_digest")


def _put_table(frame, blobs):
    """``(document key, digest)`` of a table's bytes; ``blobs`` gets a function writing them, called only if they
    are not stored."""
    hit = _TABLE_DIGESTS.get(id(frame))
    if hit is not None and hit[0]() is frame:
        _ref, key, kind, data = hit
        blobs[key] = data if data is not None else lambda: _parquet_bytes(frame)
        return kind, key
    data = _parquet_bytes(frame)
    key = _remember(frame, digest(data), "parquet_digest")
    blobs.put_hashed(key, data)
    return "parquet_digest", key


def _remember(frame, key, kind, data=None):
    ident = id(frame)
    _TABLE_DIGESTS[ident] = (weakref.ref(frame, lambda _ref: _TABLE_DIGESTS.pop(ident, None)), key, kind, data)
    return key


def _table_entry(key, source, frame, machine, blobs):
    """A table as the document keeps it: the upload it was read from against this machine, else its cells."""
    reading = staging.reading_of(frame)
    if reading is not None and reading[0].key == key and reading[1] == loader_options(key, machine):
        return {"source": source, "upload": _upload_record(reading[0], blobs)}  # read again from it, never stored twice
    kind, digest_ = _put_table(frame, blobs)
    return {"source": source, kind: digest_}


def table_digest(entry):
    """``(document key, digest)`` of a stored table: the upload it is read from (``upload_digest``), Parquet, or CSV
    in a document written before Parquet."""
    if "upload" in entry:
        return "upload_digest", entry["upload"]["upload_digest"]
    kind = next((k for k in TABLE_KEYS if k in entry), TABLE_KEYS[0])
    return kind, entry[kind]


def _upload_in_use(ws, key, source):
    """The upload behind the table in use: the one recorded with the workspace, else the dashboard's staged file
    of that name (a table staged before the machine it needs is recorded under the source then in use)."""
    for up in (ws.uploads.get(key), ws.workbench.uploads_in_use.get(key)):
        if up is not None and up.data is not None and up.name == source:
            return up
    return None


def to_document(ws):
    """``(document, {digest: bytes or a function returning them})`` of a workspace.

    Uploads and log summaries no longer in use are left out.
    """
    wb, blobs = ws.workbench, Blobs()
    sources = wb.datasets.sources
    tables = {key: _table_entry(key, str(sources.get(key, "")), getattr(wb.datasets, key), wb.datasets.machine, blobs)
              for key in DATASET_TYPES}
    uploads = {}
    for key in (*DATASET_TYPES, "machine"):
        up = _upload_in_use(ws, key, str(sources.get(key, "")))
        if up is not None:
            uploads[key] = _upload_record(up, blobs)
    log = ws.log_summary if ws.log_summary and ws.log_summary.get("source") == sources.get("field") else None
    doc = {
        "format": FORMAT,
        "tables": tables,
        "machine": {"source": str(sources.get("machine", "")),
                    "toml_digest": _put(wb.datasets.machine.to_toml().encode("utf-8"), blobs)},
        "uploads": uploads,
        "options": {"willans_source": wb.willans_source, "hydraulic_engine_power": wb.hydraulic_engine_power},
        "calibration": {"json": wb.calibration_json, "restored_from": wb.restored_from},
        "scenarios": [scenario_to_toml(s) for s in ws.scenarios],
        "duty_segments": None if ws.duty_segments is None else ws.duty_segments.to_csv(index=False),
        "log_summary": log,
    }
    return doc, blobs


def _blob(blobs, key, what):
    if key not in blobs:
        raise InputError(f"the stored {what} is missing", file=what, expected="a complete project")
    return blobs[key]() if callable(blobs[key]) else blobs[key]


def _staged_uploads(frames, sources, machine_doc, blobs, uploads):
    """The dashboard's staged uploads of a stored project: every table and machine not the study's default,
    so that a later upload reads the whole set again (the stored bytes where there are, else the table)."""
    staged = {}
    if not machine_doc["source"].startswith(DEFAULT_SOURCE):
        staged["machine"] = staging.Upload("machine", machine_doc["source"],
                                           _blob(blobs, machine_doc["toml_digest"], "machine specification"))
    for key in DATASET_TYPES:
        if sources[key].startswith(DEFAULT_SOURCE):
            continue
        up = uploads.get(key)
        staged[key] = (staging.Upload(key, up.name, up.data, dict(up.column_map), dict(up.units), up.fuel_density_kg_per_l,
                                      unit_overrides=dict(up.unit_overrides))
                       if up is not None else staging.Upload(key, sources[key], frame=frames[key]))
    return staged


def _staged_upload(key, record, data):
    return staging.Upload(key, record["name"], data, dict(record["column_map"]), dict(record["units"]),
                          record["fuel_density_kg_per_l"], unit_overrides=dict(record.get("unit_overrides") or {}))


def from_document(doc, blobs):
    """The :class:`Workspace` of a document and its bytes; raises InputError naming the part that is unusable."""
    if not isinstance(doc, dict) or doc.get("format") not in READ_FORMATS:
        raise InputError(f"unknown project document format {doc.get('format') if isinstance(doc, dict) else doc!r}",
                         expected=f"format {' or '.join(map(str, READ_FORMATS))}")
    try:
        machine_doc = doc["machine"]
        machine = MachineSpec.from_toml(_blob(blobs, machine_doc["toml_digest"], "machine specification"),
                                        machine_doc["source"] or "machine_spec.toml")
        frames, sources = {}, {"machine": machine_doc["source"]}
        for key in DATASET_TYPES:
            entry = doc["tables"][key]
            kind, stored = table_digest(entry)
            data = _blob(blobs, stored, f"{key} table")  # the upload, Parquet or CSV: read and checked as an upload
            if kind == "upload_digest":
                frames[key] = staging.read_upload(_staged_upload(key, entry["upload"], data), machine)
            else:
                frames[key] = LOADERS[key](data, name=entry["source"] or f"{key}.csv", **loader_options(key, machine))
                _remember(frames[key], stored, kind, data)  # the stored bytes are this table: not written again
            frames[key].attrs["source"] = entry["source"]
            sources[key] = entry["source"]
        options = doc["options"]
        wb = workbench.build(Datasets(**frames, sources=sources, machine=machine), options["willans_source"],
                             options["hydraulic_engine_power"])
        cal = doc["calibration"]
        wb = replace(wb, calibration=Calibration.from_json(cal["json"], "calibration.json"),
                     restored_from=cal["restored_from"])
        scenarios = tuple(load_scenario(text if text.endswith("\n") else text + "\n", name=f"scenario {i + 1}")
                          for i, text in enumerate(doc["scenarios"])) or (Scenario(),)
        unknown = set(doc["uploads"]) - {*DATASET_TYPES, "machine"}
        if unknown:
            raise InputError(f"an upload has the unknown key {str(sorted(unknown)[0])[:80]!r}", file="project.json",
                             expected=f"one of {', '.join(DATASET_TYPES)}, machine")
        uploads = {key: Upload(key, u["name"], _blob(blobs, u["upload_digest"], f"{key} upload"), dict(u["column_map"]),
                               dict(u["units"]), u["fuel_density_kg_per_l"], dict(u.get("unit_overrides") or {}))
                   for key, u in doc["uploads"].items()}
        segments = doc.get("duty_segments")
        segments = None if segments is None else pd.read_csv(io.StringIO(segments))
        staged = _staged_uploads(frames, sources, machine_doc, blobs, uploads)
        wb = replace(wb, uploads=staged, uploads_in_use=staged)
    except (KeyError, TypeError, AttributeError) as exc:
        raise InputError(f"the project document lacks or mistypes '{exc}'", file="project.json",
                         expected="a document written by this tool") from None
    return Workspace(wb, scenarios, uploads, doc.get("log_summary"), segments)


def describe_change(old, new):
    """What changed between two documents, in words (for the calibration history)."""
    if old is None:
        return "project created"
    parts = []
    for key, dtype in DATASET_TYPES.items():
        if old["tables"][key] != new["tables"][key]:
            parts.append(f"{dtype.title.lower()}: {new['tables'][key]['source']}")
    if old["machine"] != new["machine"]:
        parts.append(f"machine specification: {new['machine']['source']}")
    if old["options"] != new["options"]:
        parts.append("options: " + ", ".join(f"{k} = {v}" for k, v in new["options"].items()))
    before = Calibration.from_json(old["calibration"]["json"])
    after = Calibration.from_json(new["calibration"]["json"])
    changed = new["calibration"] != old["calibration"]
    if new["calibration"]["restored_from"] and changed:
        parts.append(f"restored from {new['calibration']['restored_from']}")
    elif before.overridden != after.overridden or (after.overridden and changed):
        parts.append("overridden by hand: " + (", ".join(after.overridden) or "none"))
    if not parts and changed:
        parts.append("calibration changed")
    return "; ".join(parts) or "no change"


__all__ = ["FORMAT", "READ_FORMATS", "Upload", "Workspace", "describe_change", "from_document", "log_summary_record",
           "table_digest", "to_document"]

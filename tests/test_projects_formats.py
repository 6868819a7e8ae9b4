"""Project tables stored as a reference to their upload or as Parquet, and projects saved before that still opening.

Documents of the earlier formats are written here as those formats wrote them: format 2 every table as Parquet
under ``parquet_digest``, format 1 every table rendered to CSV under ``csv_digest``. Against a real SQLite file.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES, DEFAULT_FUEL_DENSITY_KG_PER_L
from collector_model.projects import Store, Upload, Workspace, project_zip, session
from collector_model.projects.store import Blobs, digest
from collector_model.projects.workspace import _parquet_bytes, from_document, to_document
from collector_model.workbench import state as workbench

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.fixture
def store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'projects.sqlite'}")
    yield s
    s.engine.dispose()


@pytest.fixture(scope="module")
def uploaded():
    data = (DATA / "field_tests.csv").read_bytes().replace(b"\nA,1831.0,", b"\nA,1832.5,")
    wb = workbench.apply_upload(workbench.initial_workbench(), "field", data, "measured.csv")
    return Workspace(wb, uploads={"field": Upload("field", "measured.csv", data)})


def format_2(ws):
    """``(document, blobs)`` as format 2 wrote them: every table's Parquet under ``parquet_digest``."""
    doc, blobs = to_document(ws)
    blobs = {k: v() if callable(v) else v for k, v in blobs.items()}
    tables = {}
    for key in DATASET_TYPES:
        entry = dict(doc["tables"][key])
        if entry.pop("upload", None) is not None:
            data = _parquet_bytes(getattr(ws.workbench.datasets, key))
            blobs[digest(data)] = data
            entry["parquet_digest"] = digest(data)
        tables[key] = entry
    return {**doc, "tables": tables, "format": 2}, blobs


def old_format(ws):
    """``(document, blobs)`` as format 1 wrote them: every table's CSV under ``csv_digest``."""
    doc, blobs = format_2(ws)
    for key in DATASET_TYPES:
        entry = doc["tables"][key]
        blobs.pop(entry.pop("parquet_digest"), None)
        text = getattr(ws.workbench.datasets, key).to_csv(index=False).encode("utf-8")
        blobs[digest(text)] = text
        entry["csv_digest"] = digest(text)
    return {**doc, "format": 1}, blobs


def assert_same_tables(a, b):
    for key in DATASET_TYPES:
        pd.testing.assert_frame_equal(getattr(a.datasets, key), getattr(b.datasets, key), check_exact=True)


def test_a_table_read_from_an_upload_is_stored_as_a_reference_to_the_upload(uploaded):
    doc, blobs = to_document(uploaded)
    data = uploaded.uploads["field"].data
    assert doc["format"] == 3
    # the file the workspace records, with the reading it was read with (the upload's default fuel density)
    assert doc["tables"]["field"] == {"source": "measured.csv", "upload": {
        **doc["uploads"]["field"], "fuel_density_kg_per_l": DEFAULT_FUEL_DENSITY_KG_PER_L}}
    assert doc["uploads"]["field"]["upload_digest"] == digest(data)
    for key in set(DATASET_TYPES) - {"field"}:  # the study's tables, not read from an upload: their cells as Parquet
        stored = blobs[doc["tables"][key]["parquet_digest"]]
        stored = stored() if callable(stored) else stored
        assert stored[:4] == b"PAR1" and stored[-4:] == b"PAR1"
    # the upload's bytes once, and nothing else of that table
    assert len(blobs) == 1 + len(DATASET_TYPES) - 1 + 1 and blobs[digest(data)] == data
    back = from_document(doc, blobs)
    assert_same_tables(back.workbench, uploaded.workbench)
    assert back.workbench.calibration_json == uploaded.workbench.calibration_json
    assert back.workbench.datasets.field["engine_speed_rpm"].iloc[0] == 1832.5  # the upload's own cells, not the study's
    assert to_document(back)[0] == doc


def test_a_table_not_read_from_an_upload_is_stored_as_parquet(uploaded):
    frame = uploaded.workbench.datasets.field.copy()  # e.g. a log summary: a table with no file behind it
    wb = workbench.apply_table(uploaded.workbench, "field", frame, "summary of 2 logs")
    doc, blobs = to_document(Workspace(wb))
    assert set(doc["tables"]["field"]) == {"source", "parquet_digest"} and doc["uploads"] == {}
    back = from_document(doc, blobs)
    assert_same_tables(back.workbench, wb)
    assert to_document(back)[0] == doc


@pytest.mark.parametrize("written, member, digest_key", [("parquet", "tables/field.parquet", "parquet_digest"),
                                                          ("csv", "tables/field.csv", "csv_digest")])
def test_a_project_saved_with_stored_tables_opens_saves_and_moves(store, uploaded, written, member, digest_key):
    """Documents of format 2 (Parquet tables) and 1 (CSV tables), written before tables referred to uploads."""
    doc, blobs = (format_2 if written == "parquet" else old_format)(uploaded)
    info = store.create(f"saved with {written} tables", doc, blobs)
    opened, ws = session.open_project(store, info.id)
    assert_same_tables(ws.workbench, uploaded.workbench)
    assert ws.workbench.calibration_json == uploaded.workbench.calibration_json
    # a save changing no table keeps the blobs they were read from: no table written again, none "changed"
    saved = session.save(store, opened, replace(ws, workbench=workbench.set_overrides(
        ws.workbench, {"hydraulic_efficiency": 0.71})))
    state = store.load(saved.id).state
    assert state["format"] == 3 and all(digest_key in state["tables"][k] for k in DATASET_TYPES)
    if written == "parquet":
        assert state["tables"] == doc["tables"]
    assert "table" not in store.history(saved.id)[-1].change
    # its zip names the tables in the format they were stored in, and imports as a new project with the same tables
    data = project_zip.export_zip(store.load(saved.id), store.history(saved.id))
    assert member in zipfile.ZipFile(io.BytesIO(data)).namelist()
    _, moved = session.open_project(store, project_zip.import_zip(store, data, project_name="moved").id)
    assert_same_tables(moved.workbench, uploaded.workbench)
    if written == "csv":  # a copy in a new project writes the CSV blob it was read from again, under the same digest
        again = session.create(store, "copy", ws)
        assert store.load(again.id).state["tables"]["field"] == doc["tables"]["field"]


def test_a_document_of_an_unknown_format_is_refused(uploaded):
    doc, blobs = to_document(uploaded)
    with pytest.raises(InputError, match="unknown project document format 4.*format 1 or 2 or 3"):
        from_document({**doc, "format": 4}, blobs)


def test_bytes_hashed_by_the_document_are_not_hashed_again_and_any_other_is_checked(store, uploaded):
    doc, blobs = to_document(uploaded)
    assert isinstance(blobs, Blobs) and digest(uploaded.uploads["field"].data) in blobs.hashed
    for key in blobs.hashed:  # each marked digest is the SHA-256 of the bytes kept under it
        assert digest(blobs[key]) == key
    # bytes put under a digest afterwards are checked by the store: a mismatch is refused, nothing is stored
    for change in (lambda b, k: b.__setitem__(k, b"other bytes"), lambda b, k: b.update({k: b"other bytes"})):
        changed = Blobs(blobs)
        for key in blobs.hashed:
            changed.put_hashed(key, blobs[key])
        change(changed, digest(uploaded.uploads["field"].data))
        with pytest.raises(InputError, match="does not match its digest"):
            store.create("tampered", doc, changed)
    assert store.list() == []
    assert session.open_project(store, store.create("intact", doc, blobs).id)[1].workbench.token == \
        uploaded.workbench.token


def test_a_stored_table_is_checked_against_the_machines_sensor_ranges_as_an_upload_is(uploaded):
    # A stored Parquet table beyond the machine's pressure sensor (a crafted zip, or a document from elsewhere)
    # is refused on opening as the same table uploaded against that machine is.
    doc, blobs = format_2(uploaded)
    field = uploaded.workbench.datasets.field
    top = float(field["pump_pressure_bar"].max())
    machine = replace(uploaded.workbench.datasets.machine, pressure_sensor_max_bar=top - 1.0)
    toml = machine.to_toml().encode("utf-8")
    blobs[digest(toml)] = toml
    doc = {**doc, "machine": {**doc["machine"], "toml_digest": digest(toml)}}
    with pytest.raises(InputError, match="pump_pressure_bar") as stored:
        from_document(doc, blobs)
    data = _parquet_bytes(field)
    wb = workbench.apply_machine_spec(workbench.initial_workbench(), toml, "machine.toml")
    with pytest.raises(InputError, match="pump_pressure_bar") as uploaded_again:
        workbench.apply_upload(wb, "field", data, "measured.parquet")
    assert "file 'measured.csv', column 'pump_pressure_bar'" in str(stored.value)
    assert f"value {top:g} is outside" in str(stored.value)
    assert str(uploaded_again.value).replace("measured.parquet", "measured.csv") == str(stored.value)

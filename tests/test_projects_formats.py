"""Project tables stored as Parquet, and projects saved before that (tables as CSV blobs) still opening.

A document of format 1 is written here as that format wrote it: every table rendered to CSV and stored under
``csv_digest``. Against a real SQLite file.
"""

from __future__ import annotations

import io
import zipfile
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.projects import Store, Upload, Workspace, project_zip, session
from collector_model.projects.store import digest
from collector_model.projects.workspace import from_document, to_document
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


def old_format(ws):
    """``(document, blobs)`` as format 1 wrote them: every table's CSV under ``csv_digest``."""
    doc, blobs = to_document(ws)
    blobs = {k: v() if callable(v) else v for k, v in blobs.items()}
    for key in DATASET_TYPES:
        entry = doc["tables"][key]
        blobs.pop(entry.pop("parquet_digest"))
        text = getattr(ws.workbench.datasets, key).to_csv(index=False).encode("utf-8")
        blobs[digest(text)] = text
        entry["csv_digest"] = digest(text)
    return {**doc, "format": 1}, blobs


def assert_same_tables(a, b):
    for key in DATASET_TYPES:
        pd.testing.assert_frame_equal(getattr(a.datasets, key), getattr(b.datasets, key), check_exact=True)


def test_tables_are_stored_as_parquet_and_read_back_exactly(uploaded):
    doc, blobs = to_document(uploaded)
    assert doc["format"] == 2
    for key in DATASET_TYPES:
        stored = blobs[doc["tables"][key]["parquet_digest"]]
        assert stored[:4] == b"PAR1" and stored[-4:] == b"PAR1"
    back = from_document(doc, blobs)
    assert_same_tables(back.workbench, uploaded.workbench)
    assert back.workbench.calibration_json == uploaded.workbench.calibration_json
    assert back.workbench.datasets.field["engine_speed_rpm"].iloc[0] == 1832.5  # the upload's own cells, not the study's


def test_a_project_saved_with_csv_tables_opens_saves_and_moves(store, uploaded):
    doc, blobs = old_format(uploaded)
    info = store.create("saved before Parquet", doc, blobs)
    opened, ws = session.open_project(store, info.id)
    assert_same_tables(ws.workbench, uploaded.workbench)
    assert ws.workbench.calibration_json == uploaded.workbench.calibration_json
    # a save changing no table keeps the CSV blobs they were read from: no table is written again, none "changed"
    saved = session.save(store, opened, replace(ws, workbench=workbench.set_overrides(
        ws.workbench, {"hydraulic_efficiency": 0.71})))
    state = store.load(saved.id).state
    assert state["format"] == 2 and all("csv_digest" in state["tables"][k] for k in DATASET_TYPES)
    assert "table" not in store.history(saved.id)[-1].change
    # its zip names the CSV tables as CSV, and imports as a new project with the same tables
    data = project_zip.export_zip(store.load(saved.id), store.history(saved.id))
    assert "tables/field.csv" in zipfile.ZipFile(io.BytesIO(data)).namelist()
    _, moved = session.open_project(store, project_zip.import_zip(store, data, project_name="moved").id)
    assert_same_tables(moved.workbench, uploaded.workbench)
    # a copy in a new project writes the CSV blob it was read from again, under the same digest
    again = session.create(store, "copy", ws)
    assert store.load(again.id).state["tables"]["field"] == doc["tables"]["field"]


def test_a_document_of_an_unknown_format_is_refused(uploaded):
    doc, blobs = to_document(uploaded)
    with pytest.raises(InputError, match="unknown project document format 3.*format 1 or 2"):
        from_document({**doc, "format": 3}, blobs)

"""Project zips that are hostile, damaged or odd: each a one-line error naming the member, or a correct result.

A real SQLite file; the zips are made by the export and then changed the way a damaged download, a
hand edit or an attacker would.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zipfile
from dataclasses import replace

import pytest
from test_projects_store import modified_field

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.projects import AlreadyImported, Store, Workspace, project_zip, session
from collector_model.projects.store import digest
from collector_model.projects.workspace import to_document
from collector_model.workbench import staging
from collector_model.workbench import state as workbench


@pytest.fixture
def store(tmp_path):
    s = Store(f"sqlite:///{tmp_path / 'zips.sqlite'}")
    yield s
    s.engine.dispose()


@pytest.fixture(scope="module")
def base():
    return workbench.initial_workbench()


@pytest.fixture(scope="module")
def exported(base, tmp_path_factory):
    """A project saved three times (three calibrations in its history), as a zip (made in a database of its own)."""
    store = Store(f"sqlite:///{tmp_path_factory.mktemp('source') / 'source.sqlite'}")
    opened = session.create(store, "p", Workspace(base))
    for value in (0.75, 0.72):
        opened = session.save(store, opened, Workspace(workbench.set_overrides(base, {"hydraulic_efficiency": value})))
    data = project_zip.export_zip(store.load(opened.id), store.history(opened.id))
    store.engine.dispose()
    return data


def members(data):
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return {i.filename: z.read(i) for i in z.infolist() if i.filename != "manifest.json"}, \
            json.loads(z.read("manifest.json"))


def repack(data, change=None, manifest_change=None, extra=()):
    """The zip with ``change(files)`` applied and a manifest that lists the changed files truthfully."""
    files, manifest = members(data)
    if change:
        change(files)
    manifest["files"] = {p: {"sha256": digest(b), "size": len(b)} for p, b in files.items()}
    if manifest_change:
        manifest_change(manifest)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", json.dumps(manifest))
        for path, content in [*files.items(), *extra]:
            z.writestr(path, content)
    return out.getvalue()


def refused(store, data, *words):
    with pytest.raises(InputError) as err:
        project_zip.import_zip(store, data)
    text = str(err.value)
    assert all(w in text for w in words) and "\n" not in text, text
    return text


def test_history_is_in_order_after_import_and_a_zip_makes_one_project(store, exported):
    new = project_zip.import_zip(store, exported)
    assert new.version == 3 and [h.version for h in store.history(new.id)] == [1, 2, 3]
    opened, ws = session.open_project(store, new.id)
    session.save(store, opened, replace(ws, workbench=workbench.set_overrides(ws.workbench,
                                                                              {"hydraulic_efficiency": 0.7})))
    assert [h.version for h in store.history(new.id)] == [1, 2, 3, 4]
    with pytest.raises(AlreadyImported, match=f"imported before as project 'p' \\(id {new.id}, now version 4\\)"):
        project_zip.import_zip(store, exported)
    state, blobs = store.load(new.id).state, store.load(new.id).blobs
    with pytest.raises(AlreadyImported):  # two imports of one zip racing: the database's unique index decides
        store.create("race", state, blobs, import_digest=digest(exported))
    assert [p.id for p in store.list()] == [new.id]


def test_upload_keys_and_member_names_are_checked_on_import(store, exported):
    def bad_key(files):
        state = json.loads(files["project.json"])
        state["uploads"]["../../../../outside/x"] = {"name": "x", "upload_digest": "0" * 64, "column_map": {},
                                                      "units": {}, "fuel_density_kg_per_l": None}
        files["project.json"] = json.dumps(state).encode()

    refused(store, repack(exported, bad_key), "project.json", "unknown key '../../../../outside/x'")
    for name in ("../evil.txt", "/etc/evil", "tables\\evil.csv", "a/./b", "C:/evil"):
        refused(store, repack(exported, extra=[(name, b"x")]), f"file '{name}'", "climbs out")
    assert store.list() == []


def test_export_sanitises_member_names_whatever_is_stored(store, base):
    data = modified_field()
    ws = Workspace(workbench.apply_upload(base, "field", data, "measured.csv"))
    doc, blobs = to_document(replace(ws, uploads={"field": session.Upload("field", "measured.csv", data)}))
    doc["uploads"]["../../../../outside/x"] = {**doc["uploads"]["field"], "name": "..\\..\\evil/../x.csv"}
    info = store.create("odd", doc, blobs)  # as a hand-edited database could hold it
    names = zipfile.ZipFile(io.BytesIO(project_zip.export_zip(store.load(info.id)))).namelist()
    for name in names:
        project_zip.check_member_name(name)
    assert "uploads/outside_x/evil_._x.csv" in names and "uploads/field/measured.csv" in names


@pytest.mark.filterwarnings("ignore:Duplicate name")
def test_caps_count_members_and_hold_the_manifest_before_reading(store, exported, monkeypatch):
    monkeypatch.setattr(project_zip, "MAX_MEMBERS", 40)
    many = repack(exported, extra=[("same.txt", b"")] * 41)
    refused(store, many, "declares", "at most 40")
    end = many.rindex(b"PK\x05\x06")  # the end record understating the entries: still counted one by one
    lied = many[:end + 8] + struct.pack("<HH", 3, 3) + many[end + 12:]
    refused(store, lied, "holds", "members", "at most 40")
    refused(store, repack(exported, extra=[("same.txt", b"a"), ("same.txt", b"b")]), "same.txt", "two members")

    monkeypatch.setattr(project_zip, "MAX_MANIFEST_BYTES", 1000)
    refused(store, exported, "manifest.json", "unpacks to", "at most 1,000 bytes")
    monkeypatch.setattr(project_zip, "MAX_ZIP_BYTES", 1000)
    refused(store, exported, "the zip has", "at most 1,000 bytes")


def _damaged(data, path, at):
    """The zip with one byte inside ``path``'s stored (compressed) data flipped."""
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        info = z.getinfo(path)
    name_len, extra_len = struct.unpack("<HH", data[info.header_offset + 26:info.header_offset + 30])
    start = info.header_offset + 30 + name_len + extra_len
    i = start + int(info.compress_size * at)
    return data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:]


@pytest.mark.parametrize("case, words", [
    ("manifest files not a map", ("manifest.json", "'files'")),
    ("manifest blobs not a map", ("manifest.json", "'blobs'")),
    ("manifest not JSON", ("manifest.json", "not JSON")),
    ("manifest name not a text", ("manifest.json", "'name'")),
    ("manifest of another format version", ("manifest.json", "format version 99")),
    ("directory damaged", ("damaged",)),
    ("history version 1e400", ("history.json", "entry 1")),
    ("history not a list", ("history.json", "not a list")),
    ("project.json nested too deep", ("project.json", "not JSON")),
    ("damaged deflate", ("tables/field.parquet", "damaged")),
    ("CRC failure", ("tables/field.parquet", "damaged")),
    ("not a zip", ("not a zip",)),
    ("manifest blob naming other bytes", ("calibration.json", "does not match")),
])
def test_malformed_zips_are_one_line_errors_naming_the_member(store, exported, case, words):
    def history_version(files):
        history = json.loads(files["history.json"])
        history[0]["version"] = 1e400
        files["history.json"] = json.dumps(history).replace("Infinity", "1e400").encode()

    data = {
        "manifest files not a map": lambda: repack(exported, manifest_change=lambda m: m.update(files=[1])),
        "manifest blobs not a map": lambda: repack(exported, manifest_change=lambda m: m.update(blobs={"a": 1})),
        "manifest not JSON": lambda: _with_manifest(exported, b"{not json"),
        "manifest name not a text": lambda: repack(exported, manifest_change=lambda m: m.update(name=[1])),
        "manifest of another format version": lambda: repack(exported, manifest_change=lambda m: m.update(
            format_version=99)),
        "directory damaged": lambda: exported[:exported.rindex(b"PK\x05\x06") + 16] + b"\xff\xff\xff\x7f"
        + exported[exported.rindex(b"PK\x05\x06") + 20:],
        "history version 1e400": lambda: repack(exported, history_version),
        "history not a list": lambda: repack(exported, lambda f: f.update({"history.json": b'{"a": 1}'})),
        "project.json nested too deep": lambda: repack(exported, lambda f: f.update({"project.json": b"[" * 100_000})),
        "damaged deflate": lambda: _damaged(exported, "tables/field.parquet", 0.3),
        "CRC failure": lambda: _damaged(_stored(exported), "tables/field.parquet", 0.5),
        "not a zip": lambda: b"PK\x03\x04 a text file named .zip" * 3,
        "manifest blob naming other bytes": lambda: repack(exported, manifest_change=lambda m: m["blobs"].update(
            {k: "calibration.json" for k, v in m["blobs"].items() if v == "machine_spec.toml"})),
    }[case]()
    refused(store, data, *words)
    assert store.list() == []


def _with_manifest(data, manifest):
    files, _ = members(data)
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        z.writestr("manifest.json", manifest)
        for path, content in files.items():
            z.writestr(path, content)
    return out.getvalue()


def _stored(data):
    """The zip with its members stored uncompressed (a flipped byte then passes inflation and fails the CRC)."""
    src, out = zipfile.ZipFile(io.BytesIO(data)), io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as z:
        for name in src.namelist():
            z.writestr(name, src.read(name))
    return out.getvalue()


def test_a_table_staged_before_its_machine_exports_its_upload(base):
    """The dashboard records an upload staged ahead of the machine it needs under the source in use then;
    the staged file of the table in use is still exported, with its units, mapping and density."""
    data = modified_field()
    wb = workbench.apply_upload(base, "field", data, "measured.csv")
    staged = staging.Upload("field", "measured.csv", data, {"fuel": "fuel_rate_kg_per_h"}, {"fuel": "kg/h"}, 0.84)
    ws = Workspace(replace(wb, uploads_in_use={"field": staged}),
                   uploads={"field": session.Upload("field", "field_tests.csv (default)", data)})
    doc, _ = to_document(ws)
    assert doc["uploads"]["field"] == {"name": "measured.csv", "upload_digest": digest(data),
                                       "column_map": {"fuel": "fuel_rate_kg_per_h"}, "units": {"fuel": "kg/h"},
                                       "fuel_density_kg_per_l": 0.84, "unit_overrides": {}}


def test_the_command_line_refuses_pipes_and_devices_before_reading(tmp_path, monkeypatch, capsys, exported):
    monkeypatch.setenv("COLLECTOR_DB_URL", f"sqlite:///{tmp_path / 'cli.sqlite'}")
    fifo = tmp_path / "p.zip"
    os.mkfifo(fifo)
    for path in (fifo, "/dev/zero", tmp_path):
        assert main(["projects", "import", str(path)]) == 2
        err = capsys.readouterr().err
        assert "not a regular file" in err and err.count("\n") == 1
    zipped = tmp_path / "ok.zip"
    zipped.write_bytes(exported)
    assert main(["projects", "import", str(zipped)]) == 0
    first = capsys.readouterr().out.strip()
    assert main(["projects", "import", str(zipped)]) == 0  # importing again: the same project, said so
    out, err = capsys.readouterr()
    assert out.strip() == first and "imported before" in err

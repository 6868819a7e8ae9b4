"""A project as one zip file (the backup and the way to move a project between databases).

The zip holds the tables (parsed CSV and the files as uploaded), the machine specification, the
calibration JSON, one TOML per scenario, the log summary settings, the calibration history, the
workspace document and ``manifest.json`` with the software versions and the SHA-256 and size of
every file. Import checks the manifest, every digest and every size before it reads anything,
and reads only the files the manifest names (never extracted to disk).
"""

from __future__ import annotations

import io
import json
import platform
import zipfile
from datetime import UTC, datetime
from importlib import metadata

from collector_model.dashboard.study_workbench import scenario_file_name
from collector_model.errors import InputError
from collector_model.export import safe_filename
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.inputs.scenarios import load_scenario
from collector_model.projects.store import MAX_BLOB_BYTES, HistoryEntry, digest, head_revision
from collector_model.projects.workspace import from_document

ARCHIVE_FORMAT = "collector-workbench-project"
ARCHIVE_VERSION = 1
MAX_MEMBERS = 1000
#: Largest total of the files an imported zip may unpack to [bytes].
MAX_TOTAL_BYTES = 4 * MAX_BLOB_BYTES


def _version(package):
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def software_versions():
    """Versions written into the manifest."""
    return {"collector_model": _version("collector-model"), "database_schema": head_revision(),
            "python": platform.python_version(),
            **{p: _version(p) for p in ("numpy", "pandas", "scipy", "sqlalchemy", "alembic")}}


def export_zip(stored, history=()):
    """Zip bytes of a :class:`~collector_model.projects.store.StoredProject` and its calibration history."""
    state = stored.state
    files = {}
    by_digest = {}  # the document's digests -> file holding those bytes

    def add(path, data, key=None):
        data = data.encode("utf-8") if isinstance(data, str) else bytes(data)
        files[path] = data
        if key:
            by_digest.setdefault(key, path)

    for key in DATASET_TYPES:
        d = state["tables"][key]["csv_digest"]
        add(f"tables/{key}.csv", stored.blobs[d], d)
    for key, up in state["uploads"].items():
        d = up["upload_digest"]
        add(f"uploads/{key}/{safe_filename(up['name']) or 'upload'}", stored.blobs[d], d)
    d = state["machine"]["toml_digest"]
    add("machine_spec.toml", stored.blobs[d], d)
    add("calibration.json", state["calibration"]["json"])
    for i, text in enumerate(state["scenarios"]):
        add(f"scenarios/{i + 1:02d}_{scenario_file_name(load_scenario(text, name='scenario'))}", text)
    if state.get("log_summary"):
        add("log_summary.json", json.dumps(state["log_summary"], indent=2))
    if state.get("duty_segments"):
        add("duty_cycle_segments.csv", state["duty_segments"])
    add("history.json", json.dumps([{"version": h.version, "saved_at": h.saved_at.isoformat(), "change": h.change,
                                     "calibration": h.calibration} for h in history], indent=2))
    add("project.json", json.dumps(state, indent=2, sort_keys=True))
    manifest = {
        "format": ARCHIVE_FORMAT, "format_version": ARCHIVE_VERSION, "name": stored.info.name,
        "project_version": stored.info.version, "exported_at": datetime.now(UTC).isoformat(),
        "software": software_versions(), "document_format": state.get("format"),
        "calibration_schema_version": json.loads(state["calibration"]["json"]).get("schema_version"),
        "files": {path: {"sha256": digest(data), "size": len(data)} for path, data in files.items()},
        "blobs": by_digest,
    }
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("manifest.json", json.dumps(manifest, indent=2, sort_keys=True))
        for path, data in files.items():
            z.writestr(path, data)
    return out.getvalue()


def _fail(message, file=None, expected="a project zip exported by this tool"):
    raise InputError(message, file=file, expected=expected)


def _read_json(data, file):
    try:
        return json.loads(bytes(data).decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        _fail(f"not JSON ({exc})", file)


def read_zip(data, name="project.zip"):
    """``(name, document, {digest: bytes}, [HistoryEntry])`` of a project zip; raises InputError, never extracts."""
    try:
        z = zipfile.ZipFile(io.BytesIO(bytes(data)))
    except zipfile.BadZipFile:
        _fail("not a zip file", name)
    with z:
        infos = {i.filename: i for i in z.infolist()}
        if len(infos) > MAX_MEMBERS:
            _fail(f"the zip holds {len(infos)} files", name, f"at most {MAX_MEMBERS}")
        if "manifest.json" not in infos:
            _fail("the zip has no manifest.json", name)
        if sum(i.file_size for i in infos.values()) > MAX_TOTAL_BYTES:
            _fail("the zip unpacks to more than the size allowed", name, f"at most {MAX_TOTAL_BYTES:,} bytes")
        manifest = _read_json(z.read("manifest.json"), "manifest.json")
        if not isinstance(manifest, dict) or manifest.get("format") != ARCHIVE_FORMAT:
            _fail("manifest.json is not a project manifest", "manifest.json")
        if manifest.get("format_version") != ARCHIVE_VERSION:
            _fail(f"project zip format version {manifest.get('format_version')!r}", "manifest.json",
                  f"version {ARCHIVE_VERSION}")
        listed = manifest.get("files") or {}
        contents = {}
        for path, entry in listed.items():
            info = infos.get(path)
            if info is None:
                _fail("listed in the manifest but not in the zip", path)
            if info.file_size > MAX_BLOB_BYTES or info.file_size != entry.get("size"):
                _fail(f"size {info.file_size:,} bytes differs from the manifest's {entry.get('size')!r}", path)
            content = z.read(info)
            if digest(content) != entry.get("sha256"):
                _fail("its SHA-256 differs from the manifest's (the file was changed or damaged)", path)
            contents[path] = content
    if "project.json" not in contents:
        _fail("the manifest lists no project.json", name)
    state = _read_json(contents["project.json"], "project.json")
    blobs = {}
    for key, path in (manifest.get("blobs") or {}).items():
        if path not in contents or digest(contents[path]) != key:
            _fail("a file the project refers to is missing or does not match", path)
        blobs[key] = contents[path]
    history = []
    if "history.json" in contents:
        for h in _read_json(contents["history.json"], "history.json"):
            try:
                history.append(HistoryEntry(int(h["version"]), datetime.fromisoformat(h["saved_at"]), str(h["change"]),
                                            str(h["calibration"])))
            except (KeyError, TypeError, ValueError):
                _fail("an entry is incomplete", "history.json")
    from_document(state, blobs)  # every table checked like an upload before anything is stored
    return str(manifest.get("name") or "imported project"), state, blobs, history


def import_zip(store, data, name="project.zip", project_name=None):
    """Store a project zip as a new project (a new id); returns its ProjectInfo."""
    stored_name, state, blobs, history = read_zip(data, name)
    return store.create(project_name or stored_name, state, blobs, change=None, history=history)


__all__ = ["export_zip", "import_zip", "read_zip"]

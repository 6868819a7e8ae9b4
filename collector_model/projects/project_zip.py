"""A project as one zip file (the backup and the way to move a project between databases).

The zip holds the tables (parsed, as Parquet, or CSV in a project saved before Parquet; and the files as
uploaded), the machine specification, the calibration JSON, one TOML per scenario, the log summary settings,
the calibration history, the workspace document and ``manifest.json`` with the software versions and the SHA-256 and size of
every file. Import checks the manifest, every digest and every size before it reads anything,
and reads only the files the manifest names (never extracted to disk). Every member's name is
checked (no absolute paths, ``..`` or backslashes) and its size held to a cap before it is read.
"""

from __future__ import annotations

import io
import json
import platform
import re
import struct
import zipfile
import zlib
from datetime import UTC, datetime
from importlib import metadata

from collector_model.errors import InputError
from collector_model.export import safe_filename
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.inputs.scenarios import load_scenario
from collector_model.projects.store import MAX_BLOB_BYTES, AlreadyImported, Blobs, HistoryEntry, digest, head_revision
from collector_model.projects.workspace import from_document, table_digest
from collector_model.workbench.study_workbench import scenario_file_name

ARCHIVE_FORMAT = "collector-workbench-project"
ARCHIVE_VERSION = 1
MAX_MEMBERS = 1000
#: Largest total of the files an imported zip may unpack to [bytes].
MAX_TOTAL_BYTES = 4 * MAX_BLOB_BYTES
#: Largest zip file read [bytes] (its members are compressed: never more than they unpack to).
MAX_ZIP_BYTES = MAX_TOTAL_BYTES
#: Largest manifest.json [bytes]: it lists at most MAX_MEMBERS files by digest and size (a few hundred bytes each).
MAX_MANIFEST_BYTES = 2 * 1024 * 1024
#: Upload keys a project holds: the dataset types and the machine specification.
UPLOAD_KEYS = (*DATASET_TYPES, "machine")
_EOCD = b"PK\x05\x06"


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

    for key, up in state["uploads"].items():
        d = up["upload_digest"]
        add(f"uploads/{safe_filename(key, 'upload')}/{safe_filename(up['name'], 'upload')}", stored.blobs[d], d)
    for key in DATASET_TYPES:
        kind, d = table_digest(state["tables"][key])
        if d not in by_digest:  # a table read from an upload of the zip is not in it twice
            add(f"tables/{key}.{'parquet' if kind == 'parquet_digest' else 'csv'}", stored.blobs[d], d)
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
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        _fail(f"not JSON ({str(exc)[:120]})", file)


def check_member_name(name):
    """Refuse a member name that would land outside the folder a zip is unpacked in, or differs by platform."""
    if ("\\" in name or name.startswith("/") or re.match(r"^[A-Za-z]:", name) or "\x00" in name
            or any(part in ("..", ".") for part in name.split("/"))):
        _fail("the member name is an absolute path, climbs out of its folder (..) or has a backslash", name,
              "relative names such as tables/field.csv")


def _entries_declared(data, name):
    """The number of members the zip's end record declares, read before the zip's directory is parsed."""
    tail = bytes(data[-(65536 + 22):])
    at = tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < 22:
        _fail("not a zip file", name)
    return struct.unpack("<H", tail[at + 10:at + 12])[0]


def _read_member(z, info, cap):
    if info.file_size > cap:
        _fail(f"it unpacks to {info.file_size:,} bytes", info.filename, f"at most {cap:,} bytes")
    try:
        return z.read(info)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError, ValueError) as exc:
        _fail(f"the member is damaged or cannot be unpacked ({str(exc)[:120] or type(exc).__name__})", info.filename)


def _members(z, name):
    infos = z.infolist()
    if len(infos) > MAX_MEMBERS:
        _fail(f"the zip holds {len(infos)} members", name, f"at most {MAX_MEMBERS}")
    by_name = {}
    for info in infos:
        check_member_name(info.filename)
        if info.filename in by_name:
            _fail("the zip holds two members of this name", info.filename, "each name once")
        by_name[info.filename] = info
    if sum(i.file_size for i in infos) > MAX_TOTAL_BYTES:
        _fail("the zip unpacks to more than the size allowed", name, f"at most {MAX_TOTAL_BYTES:,} bytes")
    return by_name


def _manifest(z, infos, name):
    if "manifest.json" not in infos:
        _fail("the zip has no manifest.json", name)
    manifest = _read_json(_read_member(z, infos["manifest.json"], MAX_MANIFEST_BYTES), "manifest.json")
    if not isinstance(manifest, dict) or manifest.get("format") != ARCHIVE_FORMAT:
        _fail("manifest.json is not a project manifest", "manifest.json")
    if manifest.get("format_version") != ARCHIVE_VERSION:
        _fail(f"project zip format version {manifest.get('format_version')!r}", "manifest.json",
              f"version {ARCHIVE_VERSION}")
    files, blob_paths = manifest.get("files") or {}, manifest.get("blobs") or {}
    if not isinstance(files, dict) or not all(
            isinstance(e, dict) and isinstance(e.get("size"), int) and isinstance(e.get("sha256"), str)
            for e in files.values()):
        _fail("its 'files' is not a list of files with their size and SHA-256", "manifest.json")
    if not isinstance(blob_paths, dict) or not all(isinstance(v, str) for v in blob_paths.values()):
        _fail("its 'blobs' is not a map of digests to files", "manifest.json")
    if not isinstance(manifest.get("name", ""), str):
        _fail("its 'name' is not a text", "manifest.json")
    return manifest


def _history(contents):
    if "history.json" not in contents:
        return []
    entries = _read_json(contents["history.json"], "history.json")
    if not isinstance(entries, list):
        _fail("not a list of calibrations", "history.json")
    history = []
    for i, h in enumerate(entries, start=1):
        try:
            version = h["version"]
            if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version < 2 ** 31:
                raise ValueError("version")
            saved_at = datetime.fromisoformat(h["saved_at"])
            saved_at = saved_at if saved_at.tzinfo else saved_at.replace(tzinfo=UTC)
            if not all(isinstance(h[k], str) for k in ("change", "calibration")):
                raise TypeError("text")
            history.append(HistoryEntry(version, saved_at, h["change"], h["calibration"]))
        except (KeyError, TypeError, ValueError, OverflowError):
            _fail(f"entry {i} is incomplete or mistyped", "history.json",
                  "a version number, an ISO time, the change and the calibration JSON")
    return sorted(history, key=lambda h: (h.version, h.saved_at))


def _check_uploads(state):
    uploads = state.get("uploads") if isinstance(state, dict) else None
    for key in uploads if isinstance(uploads, dict) else ():
        if key not in UPLOAD_KEYS:
            _fail(f"an upload has the unknown key {str(key)[:80]!r}", "project.json", f"one of {', '.join(UPLOAD_KEYS)}")


def read_zip(data, name="project.zip"):
    """``(name, document, {digest: bytes}, [HistoryEntry], version)`` of a project zip; raises InputError naming
    the member at fault, never extracts."""
    if len(data) > MAX_ZIP_BYTES:
        _fail(f"the zip has {len(data):,} bytes", name, f"at most {MAX_ZIP_BYTES:,} bytes")
    if _entries_declared(data, name) > MAX_MEMBERS:
        _fail(f"the zip declares {_entries_declared(data, name)} members", name, f"at most {MAX_MEMBERS}")
    try:
        z = zipfile.ZipFile(io.BytesIO(bytes(data)))
    except (zipfile.BadZipFile, ValueError, EOFError, OSError, NotImplementedError):
        _fail("not a zip file, or its directory is damaged", name)
    with z:
        infos = _members(z, name)
        manifest = _manifest(z, infos, name)
        contents = {}
        for path, entry in manifest["files"].items():
            info = infos.get(path)
            if info is None:
                _fail("listed in the manifest but not in the zip", path)
            if info.file_size != entry["size"]:
                _fail(f"size {info.file_size:,} bytes differs from the manifest's {entry['size']!r}", path)
            content = _read_member(z, info, MAX_BLOB_BYTES)
            if digest(content) != entry["sha256"]:
                _fail("its SHA-256 differs from the manifest's (the file was changed or damaged)", path)
            contents[path] = content
    if "project.json" not in contents:
        _fail("the manifest lists no project.json", name)
    state = _read_json(contents["project.json"], "project.json")
    _check_uploads(state)
    blobs = Blobs()
    for key, path in manifest["blobs"].items():
        if path not in contents or manifest["files"][path]["sha256"] != key:  # the member's bytes were hashed above
            _fail("a file the project refers to is missing or does not match", path)
        blobs.put_hashed(key, contents[path])
    history = _history(contents)
    from_document(state, blobs)  # every table checked like an upload before anything is stored
    version = manifest.get("project_version")
    version = version if isinstance(version, int) and not isinstance(version, bool) and 1 <= version < 2 ** 31 else 1
    version = max([version, *(h.version for h in history)])  # the next save comes after every version in the history
    return str(manifest.get("name") or "imported project"), state, blobs, history, version


def import_zip(store, data, name="project.zip", project_name=None):
    """Store a project zip as a new project (a new id) at the version it was exported at; returns its ProjectInfo.

    A zip imported before (the same SHA-256) is not imported again: raises
    :class:`~collector_model.projects.store.AlreadyImported` naming the project it made.
    """
    key = digest(data)
    earlier = store.find_import(key)
    if earlier is not None:
        raise AlreadyImported(earlier)
    stored_name, state, blobs, history, version = read_zip(data, name)
    return store.create(project_name or stored_name, state, blobs, change=None, history=history, version=version,
                        import_digest=key)


__all__ = ["export_zip", "import_zip", "read_zip"]

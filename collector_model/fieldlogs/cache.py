"""Cache of log-archive results: one entry per log file, keyed on its digest, its name and the settings.

Layout under the cache directory (``--cache DIR``)::

    v<version>/files.jsonl                  size, modification time and digest of every file seen
    v<version>/<settings key>/<entry>.json  outcome, reason, notes, counts of one log
    v<version>/<settings key>/<entry>.parquet   its steady windows (logs summarised)

Entries are written atomically as results arrive, so an interrupted run keeps every log finished.
An entry carries the digest of the log it was made from, the settings key and the SHA-256 of its
windows file; one that does not match them (edited, truncated, another table put in its place) is
never returned: :meth:`ArchiveCache.load` says why, and the log is summarised again.

A log is recognised as unchanged by the size and modification time recorded with its digest
(``verify="stat"``, the default), or by reading it again and comparing the digest
(``verify="content"``: a log edited in place with its size and time kept is then seen).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import uuid
from pathlib import Path

import pandas as pd

from collector_model.errors import InputError
from collector_model.files import open_regular

#: Bumped whenever a cached result would differ for the same file and settings.
CACHE_VERSION = 2


def file_digest(path):
    """SHA-256 of a file's bytes (hex), read in blocks; a FIFO or device is refused (InputError), never read."""
    with open_regular(path, Path(str(path)).name) as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def cache_entry(digest, path):
    """Cache entry of a file: its digest and its name (the name labels rows and messages)."""
    return f"{digest[:48]}-{hashlib.sha256(Path(str(path)).name.encode()).hexdigest()[:12]}"


def _seal(body):
    """SHA-256 of an entry's record without its own seal (the windows are in it by their digest)."""
    doc = {k: v for k, v in body.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=float).encode()).hexdigest()


def _atomic_write(path, data):
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)  # a run interrupted mid-write leaves no half entry


class ArchiveCache:
    """Results per log under a directory: ``v<version>/<settings key>/<entry>.json`` (+ ``.parquet``).

    ``v<version>/files.jsonl`` records the size, modification time and digest of every file
    seen, so an unchanged file is recognised without reading it.

    Parameters
    ----------
    directory : str or pathlib.Path
        Created when missing.
    key : str
        :meth:`ArchiveJob.key` of the settings.
    """

    def __init__(self, directory, key):
        base = Path(directory) / f"v{CACHE_VERSION}"
        self.key = key
        self.dir = base / key[:24]
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the cache directory: {exc.strerror or exc}", file=str(directory)) from None
        self._index_path = base / "files.jsonl"
        self._stats = {}
        if self._index_path.exists():
            for line in self._index_path.read_text(encoding="utf-8").splitlines():
                with contextlib.suppress(ValueError, KeyError, TypeError):  # a line cut by an interruption
                    rec = json.loads(line)
                    self._stats[rec["path"]] = (rec["size"], rec["mtime_ns"], rec["digest"])

    def entries(self):
        """Entries stored for these settings."""
        return frozenset(p.stem for p in self.dir.glob("*.json"))

    def known_digest(self, path, stat):
        """The digest recorded for this path when its size and modification time are unchanged, else None."""
        rec = self._stats.get(str(Path(path).resolve()))
        return rec[2] if rec and rec[:2] == (stat.st_size, stat.st_mtime_ns) else None

    def remember(self, path, stat, digest):
        key = str(Path(path).resolve())
        if self._stats.get(key) != (stat.st_size, stat.st_mtime_ns, digest):
            self._stats[key] = (stat.st_size, stat.st_mtime_ns, digest)
            line = json.dumps({"path": key, "size": stat.st_size, "mtime_ns": stat.st_mtime_ns, "digest": digest})
            with open(self._index_path, "a", encoding="utf-8") as fh:
                fh.write(line + "\n")

    def load(self, entry):
        """``(record, problem)`` of an entry: the stored result (as :func:`summarize_archive_file` returned it)
        and None; ``(None, None)`` when there is none; ``(None, why)`` when the entry does not match its digests."""
        meta = self.dir / f"{entry}.json"
        try:
            raw = meta.read_bytes()
        except FileNotFoundError:
            return None, None
        except OSError:
            return None, "its record cannot be read"
        try:
            rec = json.loads(raw)
            if not isinstance(rec, dict) or rec.get("sha256") != _seal(rec):
                return None, "its record was changed after it was stored"
            if rec.get("entry") != entry or rec.get("settings") != self.key \
                    or not str(rec.get("digest", "")).startswith(entry.split("-")[0]):
                return None, "it was stored for another log or other settings"
            if rec["status"] == "ok":
                data = (self.dir / f"{entry}.parquet").read_bytes()
                if hashlib.sha256(data).hexdigest() != rec.get("table_sha256"):
                    return None, "its windows were changed after they were stored"
                rec["table"] = pd.read_parquet(io.BytesIO(data))
        except (OSError, ValueError, KeyError, TypeError):
            return None, "it is not readable"
        return rec, None

    def store(self, rec):
        """Store a result (only the file's own outcome: refusals that depend on the worker are not stored)."""
        body = {k: v for k, v in rec.items() if k not in ("table", "path", "cacheable")}
        body["settings"] = self.key
        if rec["status"] == "ok":
            table = rec["table"].copy()
            table.attrs = {}
            data = table.to_parquet(index=False)
            body["table_sha256"] = hashlib.sha256(data).hexdigest()
            _atomic_write(self.dir / f"{rec['entry']}.parquet", data)
        body = json.loads(json.dumps(body, default=float))  # sealed as it will be read back
        body["sha256"] = _seal(body)
        _atomic_write(self.dir / f"{rec['entry']}.json", json.dumps(body).encode())

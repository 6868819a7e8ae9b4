"""Cache of log-archive results: one entry per log file, keyed on its digest, its name and the settings.

Layout under the cache directory (``--cache DIR``)::

    v<version>/files.jsonl                  size, modification time and digest of every file seen
    v<version>/<settings key>/<entry>.json  outcome, reason, notes, counts of one log
    v<version>/<settings key>/<entry>.parquet   its steady windows (logs summarised)

Entries are written atomically as results arrive, so an interrupted run keeps every log finished.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import uuid
from pathlib import Path

import pandas as pd

from collector_model.errors import InputError

#: Bumped whenever a cached result would differ for the same file and settings.
CACHE_VERSION = 1


def file_digest(path):
    """SHA-256 of a file's bytes (hex), read in blocks."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def cache_entry(digest, path):
    """Cache entry of a file: its digest and its name (the name labels rows and messages)."""
    return f"{digest[:48]}-{hashlib.sha256(Path(str(path)).name.encode()).hexdigest()[:12]}"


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
        """The stored result of an entry (as :func:`summarize_archive_file` returned it), or None."""
        meta = self.dir / f"{entry}.json"
        try:
            rec = json.loads(meta.read_text(encoding="utf-8"))
            if rec["status"] == "ok":
                rec["table"] = pd.read_parquet(self.dir / f"{entry}.parquet")
        except (OSError, ValueError, KeyError):
            return None
        return rec

    def store(self, rec):
        """Store a result (only the file's own outcome: refusals that depend on the worker are not stored)."""
        body = {k: v for k, v in rec.items() if k not in ("table", "path", "cacheable")}
        if rec["status"] == "ok":
            table = rec["table"].copy()
            table.attrs = {}
            _atomic_write(self.dir / f"{rec['entry']}.parquet", table.to_parquet(index=False))
        _atomic_write(self.dir / f"{rec['entry']}.json", json.dumps(body, default=float).encode())

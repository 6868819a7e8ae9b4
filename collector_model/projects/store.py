"""The project database: where it lives, its migrations, and every read and write of projects.

An embedded SQLite file in the user's data directory by default; ``COLLECTOR_DB_URL`` (any
SQLAlchemy URL, e.g. ``postgresql+psycopg://user:password@host/db``) puts it elsewhere. Every write
is one transaction: a save either stores the whole new version or, on any error (a lost connection,
a conflicting save from another session, an exception in between), leaves the project as it was.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import secrets
import threading
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import sqlalchemy as sa
from alembic import command
from alembic.config import Config
from alembic.script import ScriptDirectory
from filelock import FileLock

from collector_model.errors import InputError, ProjectError
from collector_model.projects.models import NAME_LENGTH, blobs, calibration_history, projects

ENV_URL = "COLLECTOR_DB_URL"
MIGRATIONS_DIR = Path(__file__).resolve().parent / "migrations"
#: Largest single stored file [bytes]: above the dashboard's largest upload (200 MB, dashboard.staging.UPLOAD_SLOTS).
MAX_BLOB_BYTES = 200 * 1024 * 1024
#: Page size of a new SQLite project database [bytes] (SQLite's largest).
SQLITE_PAGE_BYTES = 65536


class ProjectNotFound(ProjectError):
    """No project has this id (or name)."""


class ConflictError(ProjectError):
    """A save started from an older version than the one stored: another session saved in between.

    ``current`` is the :class:`ProjectInfo` of the newer stored version.
    """

    def __init__(self, current, expected_version, detail="this change was not saved"):
        self.current = current
        self.expected_version = expected_version
        super().__init__(f"project '{current.name}' was changed elsewhere: version {current.version} was saved at "
                         f"{current.updated_at:%Y-%m-%d %H:%M:%S} UTC after this change started from version "
                         f"{expected_version}; {detail}")


class AlreadyImported(ProjectError):
    """The zip was imported before: ``earlier`` is the :class:`ProjectInfo` of the project it made."""

    def __init__(self, earlier):
        self.earlier = earlier
        super().__init__(f"this zip was imported before as project '{earlier.name}' (id {earlier.id}, now version "
                         f"{earlier.version}); it was not imported again", expected="that project, or a copy made "
                         "with Duplicate (`projects duplicate`)")


class DatabaseError(ProjectError):
    """The project database cannot be opened or reached (one line: what is wrong and how to fix it)."""


@dataclass(frozen=True)
class ProjectInfo:
    """A project's row without its workspace."""

    id: str
    name: str
    version: int
    created_at: datetime
    updated_at: datetime


@dataclass(frozen=True)
class StoredProject:
    """A project as stored: its row, the workspace document and the bytes the document refers to by digest."""

    info: ProjectInfo
    state: dict
    blobs: dict


@dataclass(frozen=True)
class HistoryEntry:
    """One calibration a project used: from which version, when, what changed, the calibration JSON."""

    version: int
    saved_at: datetime
    change: str
    calibration: str


def default_url():
    """``COLLECTOR_DB_URL``, else a SQLite file ``projects.sqlite`` in the user's data directory."""
    url = os.environ.get(ENV_URL, "").strip()
    if url:
        return url
    from platformdirs import user_data_dir

    folder = Path(user_data_dir("collector-workbench", appauthor=False))
    folder.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{folder / 'projects.sqlite'}"


def new_id():
    """An unguessable project id (144 random bits, URL-safe text), never starting with ``-``: the command line
    would read such an id as an option (``projects show -x...``)."""
    while (project_id := secrets.token_urlsafe(18)).startswith("-"):
        pass
    return project_id


def digest(data):
    """SHA-256 of bytes as hex text (how the workspace document refers to stored bytes)."""
    return hashlib.sha256(bytes(data)).hexdigest()


class Blobs(dict):
    """``{digest: bytes or a function returning them}`` whose digests in :attr:`hashed` the caller computed from
    those very bytes (:meth:`put_hashed`): the store writes them without hashing them again. Every other value
    (bytes read from a database, a file or a zip, or set with ``blobs[key] = ...``) is checked against its digest."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.hashed = set()

    def __setitem__(self, key, value):
        self.hashed.discard(key)
        super().__setitem__(key, value)

    def update(self, *args, **kwargs):
        other = dict(*args, **kwargs)
        self.hashed.difference_update(other)
        super().update(other)

    def put_hashed(self, key, data):
        """Keep ``data`` (bytes) under ``key``, its SHA-256 as computed from them."""
        super().__setitem__(key, data)
        self.hashed.add(key)


def _now():
    return datetime.now(UTC)


def _aware(value):
    """SQLite hands datetimes back without their zone; they were stored in UTC."""
    return value if value is None or value.tzinfo else value.replace(tzinfo=UTC)


def _clean_name(name):
    name = " ".join(str(name).split())
    if not name:
        raise InputError("a project needs a name", column="name", expected="a non-empty name")
    if len(name) > NAME_LENGTH:
        raise InputError(f"the project name has {len(name)} characters", column="name",
                         expected=f"at most {NAME_LENGTH} characters")
    return name


def shown_url(url):
    """The database URL with its password hidden (for messages)."""
    try:
        return sa.engine.make_url(url).render_as_string(hide_password=True)
    except sa.exc.ArgumentError:
        return "(not a database URL)"


def _sqlite_path(url):
    database = sa.engine.make_url(url).database
    return None if not database or database == ":memory:" or database.startswith("file:") else Path(database)


def _reason(exc, url):
    """The first line of a driver's error, without the password."""
    text = str(getattr(exc, "orig", None) or exc).strip().splitlines()
    text = text[0] if text else type(exc).__name__
    try:
        password = sa.engine.make_url(url).password
    except sa.exc.ArgumentError:
        password = None
    return text.replace(str(password), "***") if password else text


def database_error(exc, url):
    """A :class:`DatabaseError` saying what is wrong with the database ``url`` and how to fix it."""
    where = f"the project database {shown_url(url)}"
    fix = f"set {ENV_URL} to a reachable database, e.g. sqlite:////path/to/projects.sqlite or " \
          "postgresql+psycopg://user:password@host:5432/db"
    if isinstance(exc, DatabaseError):
        return exc
    if isinstance(exc, sa.exc.NoSuchModuleError):
        return DatabaseError(f"{where} names an unknown database driver ({_reason(exc, url)})",
                             expected="a URL starting sqlite:/// or postgresql+psycopg://")
    if isinstance(exc, sa.exc.ArgumentError):
        return DatabaseError(f"{ENV_URL} is not a database URL ({_reason(exc, url)})",
                             expected="a URL such as sqlite:////path/to/projects.sqlite or "
                                      "postgresql+psycopg://user:password@host:5432/db")
    if isinstance(exc, ImportError):
        return DatabaseError(f"{where} needs the Python driver '{exc.name}', which is not installed",
                             expected=f"`pip install {exc.name}` or a postgresql+psycopg:// URL")
    reason = _reason(exc, url)
    if "password authentication failed" in reason or "authentication" in reason.lower():
        return DatabaseError(f"{where} refused the user name or password ({reason})",
                             expected=f"the right user and password in {ENV_URL}")
    if "refused" in reason or "could not translate host" in reason or "timeout" in reason.lower():
        return DatabaseError(f"{where} cannot be reached ({reason})",
                             expected="the database server running at that host and port, or " + fix)
    return DatabaseError(f"{where} cannot be used ({reason})", expected=fix)


def _check_sqlite_file(url):
    path = _sqlite_path(url)
    if path is None:
        return
    if path.is_dir():
        raise DatabaseError(f"the project database {path} is a folder, not a SQLite file",
                            expected=f"a file name inside it in {ENV_URL}, e.g. sqlite:///{path / 'projects.sqlite'}")
    if not path.parent.is_dir():
        raise DatabaseError(f"the folder of the project database {path} does not exist",
                            expected=f"an existing folder: create {path.parent} or change {ENV_URL}")


def _database_errors(method):
    """Driver and connection failures of a store operation become one-line :class:`DatabaseError` messages."""
    @functools.wraps(method)
    def wrapped(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except (sa.exc.OperationalError, sa.exc.InterfaceError, sa.exc.DatabaseError) as exc:
            raise database_error(exc, self.url) from None
    return wrapped


def _engine(url):
    try:
        engine = sa.create_engine(url, future=True, pool_pre_ping=True,
                                  **({"connect_args": {"connect_timeout": 10}} if url.startswith("postgresql") else {}))
    except (sa.exc.ArgumentError, ImportError) as exc:
        raise database_error(exc, url) from None
    if engine.dialect.name == "sqlite":
        @sa.event.listens_for(engine, "connect")
        def _pragmas(dbapi_connection, _record):  # cascading deletes, and wait for a writer instead of failing
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA busy_timeout=10000")
            # a new file gets the largest pages: a stored upload of many MB is a chain of pages, and writing it in
            # 4 KiB pages (the default) took four times as long (no effect on an existing file)
            cursor.execute(f"PRAGMA page_size={SQLITE_PAGE_BYTES}")
            cursor.close()
    return engine


def alembic_config():
    """Alembic configuration of the migrations shipped in the package (works from an installed package)."""
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    return cfg


def head_revision():
    return ScriptDirectory.from_config(alembic_config()).get_current_head()


#: Key of the PostgreSQL advisory lock held while migrating (any fixed 64-bit number; this is "collectr").
MIGRATION_LOCK_KEY = 0x636F6C6C65637472


def _migration_lock(engine):
    """A file lock beside a SQLite database while it migrates (other databases lock inside the transaction)."""
    path = _sqlite_path(str(engine.url)) if engine.dialect.name == "sqlite" else None
    return FileLock(f"{path}.migrating.lock", timeout=120) if path is not None else contextlib.nullcontext()


def migrate(engine, revision="head"):
    """Bring the database to ``revision`` (the newest by default), from empty or from any older schema.

    Processes opening a new database at once migrate one after the other (PostgreSQL: an advisory
    lock held by the migration's transaction; SQLite: a file lock beside the database file).
    """
    cfg = alembic_config()
    with _migration_lock(engine), engine.begin() as connection:
        if engine.dialect.name == "postgresql":
            connection.execute(sa.text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK_KEY})
        cfg.attributes["connection"] = connection
        command.upgrade(cfg, revision)


def _info(row):
    return ProjectInfo(row.id, row.name, int(row.version), _aware(row.created_at), _aware(row.updated_at))


class Store:
    """Projects in one database (migrated to the newest schema when opened).

    ``fault_hook``, when set, is called with the name of each step inside a save's transaction
    (``"blobs"``, ``"project"``, ``"history"``); an exception it raises aborts the save like any
    other failure in the middle of it.
    """

    def __init__(self, url=None, migrate_schema=True):
        self.url = url or default_url()
        if self.url.startswith("sqlite"):
            _check_sqlite_file(self.url)
        self.engine = _engine(self.url)
        self.fault_hook = None
        if migrate_schema:
            try:
                migrate(self.engine)
            except (sa.exc.SQLAlchemyError, OSError, TimeoutError) as exc:
                self.engine.dispose()
                raise database_error(exc, self.url) from None

    def _step(self, name):
        if self.fault_hook is not None:
            self.fault_hook(name)

    # -----------------------------------------------------------------------------------------
    # Reading
    # -----------------------------------------------------------------------------------------

    @_database_errors
    def list(self):
        """Every project, the most recently saved first."""
        with self.engine.connect() as c:
            rows = c.execute(sa.select(projects.c.id, projects.c.name, projects.c.version, projects.c.created_at,
                                       projects.c.updated_at).order_by(projects.c.updated_at.desc()))
            return [_info(r) for r in rows]

    @_database_errors
    def info(self, project_id):
        with self.engine.connect() as c:
            row = c.execute(sa.select(projects.c.id, projects.c.name, projects.c.version, projects.c.created_at,
                                      projects.c.updated_at).where(projects.c.id == str(project_id))).first()
        if row is None:
            raise ProjectNotFound(f"no project has the id '{project_id}'", expected="the id of a stored project")
        return _info(row)

    @_database_errors
    def find(self, name_or_id):
        """The project with this id, else the one project with this name (raises ProjectNotFound)."""
        text = str(name_or_id).strip()
        with self.engine.connect() as c:
            row = c.execute(sa.select(projects.c.id).where(projects.c.id == text)).first()
            if row is None:
                rows = c.execute(sa.select(projects.c.id).where(projects.c.name == text)).all()
                if len(rows) > 1:
                    raise ProjectNotFound(f"{len(rows)} projects are named '{text}'",
                                          expected="one of their ids: " + ", ".join(r.id for r in rows))
                row = rows[0] if rows else None
        if row is None:
            raise ProjectNotFound(f"no project has the id or name '{text}'",
                                  expected="a name or id shown by `projects list`")
        return self.info(row.id)

    @_database_errors
    def load(self, project_id):
        """The project's row, workspace document and stored bytes, read in one transaction."""
        with self.engine.connect() as c:
            row = c.execute(sa.select(projects).where(projects.c.id == str(project_id))).first()
            if row is None:
                raise ProjectNotFound(f"no project has the id '{project_id}'", expected="the id of a stored project")
            data = {r.digest: bytes(r.data) for r in c.execute(
                sa.select(blobs.c.digest, blobs.c.data).where(blobs.c.project_id == row.id))}
        return StoredProject(_info(row), json.loads(row.state), data)

    @_database_errors
    def history(self, project_id):
        """Calibrations the project has used, the oldest first."""
        with self.engine.connect() as c:
            rows = c.execute(sa.select(calibration_history).where(calibration_history.c.project_id == str(project_id))
                             .order_by(calibration_history.c.version, calibration_history.c.id))
            return [HistoryEntry(int(r.version), _aware(r.saved_at), r.change, r.calibration) for r in rows]

    # -----------------------------------------------------------------------------------------
    # Writing (one transaction each)
    # -----------------------------------------------------------------------------------------

    def _write_blobs(self, c, project_id, state, data):
        """Insert the bytes the document refers to that are not stored yet; delete those it no longer refers to."""
        wanted = set(referenced_digests(state))
        missing = wanted - set(data)
        stored = {r.digest for r in c.execute(sa.select(blobs.c.digest).where(blobs.c.project_id == project_id))}
        if missing - stored:
            raise InputError(f"the workspace refers to {len(missing - stored)} file(s) that were not given",
                             expected="every file the workspace refers to")
        for key in sorted(wanted - stored):
            value = bytes(data[key]() if callable(data[key]) else data[key])
            if len(value) > MAX_BLOB_BYTES:
                raise InputError(f"a stored file has {len(value):,} bytes", expected=f"at most {MAX_BLOB_BYTES:,} bytes")
            if not (isinstance(data, Blobs) and key in data.hashed) and digest(value) != key:
                raise InputError("a stored file does not match its digest", expected="bytes with the SHA-256 given")
            c.execute(sa.insert(blobs).values(project_id=project_id, digest=key, size=len(value), data=value))
        stale = stored - wanted
        if stale:
            c.execute(sa.delete(blobs).where(blobs.c.project_id == project_id, blobs.c.digest.in_(sorted(stale))))

    def _write_history(self, c, project_id, version, now, change, calibration):
        if calibration is not None:
            c.execute(sa.insert(calibration_history).values(project_id=project_id, version=version, saved_at=now,
                                                            change=change or "calibration changed",
                                                            calibration=calibration))

    @_database_errors
    def find_import(self, import_digest):
        """The project imported from the zip with this SHA-256, or None."""
        with self.engine.connect() as c:
            row = c.execute(sa.select(projects.c.id, projects.c.name, projects.c.version, projects.c.created_at,
                                      projects.c.updated_at).where(projects.c.import_digest == import_digest)).first()
        return None if row is None else _info(row)

    @_database_errors
    def create(self, name, state, data, change="project created", calibration=None, history=(), import_digest=None,
               version=1):
        """A new project with a fresh id at ``version`` (1; an imported one keeps the version it was exported at,
        so that its history stays in order); ``history`` adds earlier :class:`HistoryEntry` rows.

        ``import_digest`` is the SHA-256 of the zip the project is imported from: one project per zip
        (a second import of it, even by another process at the same time, raises :class:`AlreadyImported`).
        """
        project_id, now = new_id(), _now()
        try:
            with self.engine.begin() as c:
                c.execute(sa.insert(projects).values(id=project_id, name=_clean_name(name), version=int(version),
                                                     created_at=now, updated_at=now, state=json.dumps(state, sort_keys=True),
                                                     import_digest=import_digest))
                self._step("project")
                self._write_blobs(c, project_id, state, data)
                self._step("blobs")
                for entry in history:
                    c.execute(sa.insert(calibration_history).values(project_id=project_id, version=entry.version,
                                                                    saved_at=entry.saved_at, change=entry.change,
                                                                    calibration=entry.calibration))
                self._write_history(c, project_id, int(version), now, change, calibration)
                self._step("history")
        except sa.exc.IntegrityError:
            earlier = self.find_import(import_digest) if import_digest else None
            if earlier is None:
                raise
            raise AlreadyImported(earlier) from None
        return self.info(project_id)

    @_database_errors
    def check(self, project_id, expected_version):
        """The stored project's :class:`ProjectInfo` if it is still at ``expected_version`` (a save that changes
        nothing); raises :class:`ConflictError` when another save came first."""
        info = self.info(project_id)
        if info.version != int(expected_version):
            raise ConflictError(info, expected_version)
        return info

    @_database_errors
    def save(self, project_id, expected_version, state, data, change=None, calibration=None):
        """Store a new version of the workspace, if the stored one is still ``expected_version``.

        ``calibration`` (JSON text), when given, is added to the history with ``change``. Returns the
        new :class:`ProjectInfo`; raises :class:`ConflictError` when another save came first.
        """
        now = _now()
        with self.engine.begin() as c:
            result = c.execute(sa.update(projects)
                               .where(projects.c.id == project_id, projects.c.version == int(expected_version))
                               .values(version=int(expected_version) + 1, updated_at=now,
                                       state=json.dumps(state, sort_keys=True)))
            if result.rowcount != 1:
                row = c.execute(sa.select(projects.c.id, projects.c.name, projects.c.version, projects.c.created_at,
                                          projects.c.updated_at).where(projects.c.id == project_id)).first()
                if row is None:
                    raise ProjectNotFound(f"no project has the id '{project_id}' (deleted?)",
                                          expected="the id of a stored project")
                raise ConflictError(_info(row), expected_version)  # leaving the block rolls the transaction back
            self._step("project")
            self._write_blobs(c, project_id, state, data)
            self._step("blobs")
            self._write_history(c, project_id, int(expected_version) + 1, now, change, calibration)
            self._step("history")
        return self.info(project_id)

    @_database_errors
    def rename(self, project_id, name):
        """Rename a project (its workspace and version are unchanged)."""
        with self.engine.begin() as c:
            done = c.execute(sa.update(projects).where(projects.c.id == str(project_id)).values(name=_clean_name(name)))
        if done.rowcount != 1:
            raise ProjectNotFound(f"no project has the id '{project_id}'", expected="the id of a stored project")
        return self.info(project_id)

    def duplicate(self, project_id, name=None):
        """A copy of the project's newest version (and history) under a new id."""
        stored = self.load(project_id)
        return self.create(name or f"{stored.info.name} (copy)", stored.state, stored.blobs,
                           change=None, history=self.history(project_id))

    @_database_errors
    def delete(self, project_id):
        """Delete a project, its stored bytes and its history (raises ProjectNotFound)."""
        with self.engine.begin() as c:
            for table in (calibration_history, blobs):
                c.execute(sa.delete(table).where(table.c.project_id == str(project_id)))
            done = c.execute(sa.delete(projects).where(projects.c.id == str(project_id)))
            if done.rowcount != 1:
                raise ProjectNotFound(f"no project has the id '{project_id}'", expected="the id of a stored project")


def referenced_digests(state):
    """Every ``"...digest"`` value in a workspace document (the stored bytes it refers to)."""
    if isinstance(state, dict):
        for key, value in state.items():
            if key.endswith("digest") and isinstance(value, str):
                yield value
            else:
                yield from referenced_digests(value)
    elif isinstance(state, list):
        for value in state:
            yield from referenced_digests(value)


_STORES = {}
_STORES_LOCK = threading.Lock()


def open_store(url=None):
    """The :class:`Store` of ``url`` (default: :func:`default_url`), opened and migrated once per process."""
    url = url or default_url()
    with _STORES_LOCK:
        if url not in _STORES:
            _STORES[url] = Store(url)
        return _STORES[url]

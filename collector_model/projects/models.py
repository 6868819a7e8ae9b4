"""Tables of the project database (SQLAlchemy Core), as of the newest migration.

A project row holds the workspace as one JSON document (``state``) whose large parts (tables and
uploads as bytes) live in ``blobs``, addressed by their SHA-256 digest; ``version`` grows by one with
every save, so a save that started from an older version can be refused; ``import_digest`` is the
SHA-256 of the zip a project was imported from (a zip makes one project). ``calibration_history``
keeps every calibration a project has used, with what changed.
"""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Column,
    DateTime,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Table,
    Text,
)

metadata = MetaData()

#: Longest project id stored (ids are ``secrets.token_urlsafe(18)``: 24 characters).
ID_LENGTH = 64
NAME_LENGTH = 200

projects = Table(
    "projects", metadata,
    Column("id", String(ID_LENGTH), primary_key=True),
    Column("name", String(NAME_LENGTH), nullable=False),
    Column("version", Integer, nullable=False),
    Column("created_at", DateTime(timezone=True), nullable=False),
    Column("updated_at", DateTime(timezone=True), nullable=False),
    Column("state", Text, nullable=False),
    Column("import_digest", String(64), nullable=True),
    Index("ix_projects_import_digest", "import_digest", unique=True),
)

blobs = Table(
    "blobs", metadata,
    Column("project_id", String(ID_LENGTH), ForeignKey("projects.id", ondelete="CASCADE"), primary_key=True),
    Column("digest", String(64), primary_key=True),
    Column("size", BigInteger, nullable=False),
    Column("data", LargeBinary, nullable=False),
)

calibration_history = Table(
    "calibration_history", metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("project_id", String(ID_LENGTH), ForeignKey("projects.id", ondelete="CASCADE"), nullable=False, index=True),
    Column("version", Integer, nullable=False),
    Column("saved_at", DateTime(timezone=True), nullable=False),
    Column("change", Text, nullable=False),
    Column("calibration", Text, nullable=False),
)

"""Projects: named workspaces kept in a database (SQLite by default, PostgreSQL by URL)."""

from collector_model.projects.store import (
    AlreadyImported,
    ConflictError,
    DatabaseError,
    HistoryEntry,
    ProjectInfo,
    ProjectNotFound,
    Store,
    StoredProject,
    default_url,
    open_store,
)
from collector_model.projects.workspace import Upload, Workspace, describe_change, from_document, to_document

__all__ = ["AlreadyImported", "ConflictError", "DatabaseError", "HistoryEntry",
           "ProjectInfo", "ProjectNotFound", "Store", "StoredProject", "Upload",
           "Workspace", "default_url", "describe_change", "from_document", "open_store", "to_document"]

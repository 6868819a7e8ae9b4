"""Projects: named workspaces kept in a database (SQLite by default, PostgreSQL by URL)."""

import importlib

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

#: Names of the workspace, imported when first used: it reads tables and calibrations (pandas, the model, scipy),
#: which listing, renaming or deleting projects never does.
_WORKSPACE = frozenset({"Upload", "Workspace", "describe_change", "from_document", "to_document"})


def __getattr__(name):
    if name in _WORKSPACE:
        return getattr(importlib.import_module("collector_model.projects.workspace"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["AlreadyImported", "ConflictError", "DatabaseError", "HistoryEntry",
           "ProjectInfo", "ProjectNotFound", "Store", "StoredProject", "Upload",
           "Workspace", "default_url", "describe_change", "from_document", "open_store", "to_document"]

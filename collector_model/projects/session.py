"""Opening, saving and copying workspaces of stored projects (shared by the dashboard and the command line)."""

from __future__ import annotations

from dataclasses import dataclass

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.projects.merge import merge_documents
from collector_model.projects.store import ConflictError, ProjectInfo
from collector_model.projects.workspace import Upload, Workspace, describe_change, from_document, to_document
from collector_model.workbench import state as workbench

#: Saves tried on top of newer versions before giving up (each retry follows another session's save).
MERGE_ATTEMPTS = 20


class MergeConflict(ConflictError):
    """Another session saved first and changed some of the same parts: nothing was saved.

    ``conflicts`` lists them (:class:`~collector_model.projects.merge.Conflict`), ``newer`` is the
    stored project, ``base`` the document this change started from and ``document``, ``blobs`` the change.
    """

    def __init__(self, newer, expected_version, conflicts, base, document, blobs):
        self.newer, self.conflicts, self.base, self.document, self.blobs = newer, conflicts, base, document, blobs
        super().__init__(newer.info, expected_version,
                         "both changed " + "; ".join(c.describe() for c in conflicts) + ". This change was not saved")


@dataclass(frozen=True)
class OpenProject:
    """A project as a session has it open: its row and the document of the version it last read or saved.

    After a save, ``merged`` says what other sessions changed meanwhile (merged with this change), and
    ``unchanged`` that nothing needed saving.
    """

    info: ProjectInfo
    document: dict
    merged: str = ""
    unchanged: bool = False

    @property
    def id(self):
        return self.info.id

    @property
    def version(self):
        return self.info.version


def create(store, name, ws):
    """Store a workspace as a new project; returns its :class:`OpenProject`."""
    doc, blobs = to_document(ws)
    info = store.create(name, doc, blobs, change="project created", calibration=doc["calibration"]["json"])
    return OpenProject(info, doc)


def open_project(store, project_id):
    """``(OpenProject, Workspace)`` of the newest stored version (raises ProjectNotFound, InputError)."""
    stored = store.load(project_id)
    try:
        ws = from_document(stored.state, stored.blobs)
    except InputError as exc:
        raise InputError(f"project '{stored.info.name}' cannot be opened: {exc}",
                         expected="a project saved by this tool") from None
    return OpenProject(stored.info, stored.state), ws


def save(store, current, ws, asserted=()):
    """Save a workspace as the next version of ``current`` (see :func:`save_document`)."""
    doc, blobs = to_document(ws)
    return save_document(store, current, doc, blobs, asserted=asserted)


def save_document(store, current, doc, blobs, keep_mine=False, asserted=()):
    """Save a document as the next version of ``current``, if the stored version is still ``current``'s.

    Every save compares and sets the stored version, one that changes nothing too (it is not written,
    but still refused when another session saved meanwhile). When another session saved first, this
    change is merged on top of the newer version (:func:`~collector_model.projects.merge.merge_documents`)
    and saved after it; parts both changed raise :class:`MergeConflict` (with ``keep_mine`` this change's
    values are kept; ``asserted`` parts conflict when changed elsewhere, even if this change left them
    as they were). Returns the new :class:`OpenProject`; a new calibration goes into the history.
    """
    base, version, news = current.document, current.version, []
    for _ in range(MERGE_ATTEMPTS):
        try:
            if doc == base:
                info = store.check(current.id, version)
                return OpenProject(info, doc, "; ".join(news), unchanged=True)
            # the history holds every calibration in use and how it was made (options alone count too)
            calibration_changed = doc["calibration"] != base["calibration"] or doc["options"] != base["options"]
            info = store.save(current.id, version, doc, blobs, change=describe_change(base, doc),
                              calibration=doc["calibration"]["json"] if calibration_changed else None)
            return OpenProject(info, doc, "; ".join(news))
        except ConflictError:
            newer = store.load(current.id)
            merged, conflicts = merge_documents(base, newer.state, doc, keep_mine, asserted)
            if conflicts and not keep_mine:
                raise MergeConflict(newer, version, conflicts, base, doc, blobs) from None
            news.append(f"version {newer.info.version}: {describe_change(base, newer.state)}")
            base, version, doc = newer.state, newer.info.version, merged
    raise ConflictError(store.info(current.id), version, "other sessions kept saving; this change was not saved")


def workspace_from_files(tables=None, machine=None):
    """A workspace of the embedded defaults with files put in their place, read as the dashboard reads uploads.

    ``tables`` maps dataset keys to ``(file name, bytes)``; ``machine`` is ``(file name, bytes)`` of a
    machine specification TOML. Raises InputError naming the file.
    """
    wb = workbench.initial_workbench()
    uploads = {}
    if machine is not None:
        wb = workbench.apply_machine_spec(wb, machine[1], machine[0])
        uploads["machine"] = Upload("machine", machine[0], bytes(machine[1]))
    for key, (name, data) in (tables or {}).items():
        if key not in DATASET_TYPES:
            raise InputError(f"unknown dataset type '{key}'", expected=f"one of {', '.join(DATASET_TYPES)}")
        wb = workbench.apply_upload(wb, key, data, name)
        uploads[key] = Upload(key, wb.datasets.sources[key], bytes(data))
    return Workspace(wb, uploads=uploads)


__all__ = ["MergeConflict", "OpenProject", "create", "open_project", "save", "save_document", "workspace_from_files"]

"""Opening, saving and copying workspaces of stored projects (shared by the dashboard and the command line)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from collector_model.dashboard import workbench
from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.projects.store import ProjectInfo
from collector_model.projects.workspace import Upload, Workspace, describe_change, from_document, to_document


@dataclass(frozen=True)
class OpenProject:
    """A project as a session has it open: its row and the document of the version it last read or saved."""

    info: ProjectInfo
    document: dict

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


def save(store, current, ws):
    """Save a workspace as the next version of ``current``; unchanged workspaces are not saved again.

    Returns the new :class:`OpenProject`. A new calibration goes into the history with what changed.
    Raises :class:`~collector_model.projects.store.ConflictError` when another session saved first.
    """
    doc, blobs = to_document(ws)
    if doc == current.document:
        return current
    calibration_changed = doc["calibration"] != current.document["calibration"]
    info = store.save(current.id, current.version, doc, blobs, change=describe_change(current.document, doc),
                      calibration=doc["calibration"]["json"] if calibration_changed else None)
    return OpenProject(info, doc)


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


def with_workbench(ws, wb, upload=None, log_summary=None):
    """``ws`` with a new workbench, and the upload or log summary that made it."""
    uploads = dict(ws.uploads)
    if upload is not None:
        uploads[upload.key] = upload
    return replace(ws, workbench=wb, uploads=uploads, log_summary=log_summary or ws.log_summary)


__all__ = ["OpenProject", "create", "open_project", "save", "with_workbench", "workspace_from_files"]

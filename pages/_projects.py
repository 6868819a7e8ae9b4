"""Projects in the dashboard: the link that opens one, saving after every action, the sidebar manager, access.

Not a page (its name starts with an underscore). The session's workbench, scenarios and the
uploads behind them are saved as the project's next version after every successful action; the
first action of a session without a project creates one. ``?project=<id>`` in the address opens a
project, so a reload, a new tab or a shared link shows the same work.

Settings (Streamlit secrets, ``.streamlit/secrets.toml``)::

    [projects]
    password = "..."      # asked once per session; off when absent
    list = false          # hide the project list: only links open projects (or COLLECTOR_PROJECT_LIST=off)
"""

from __future__ import annotations

import hmac
import os
from datetime import UTC, datetime

import streamlit as st
from sqlalchemy.exc import SQLAlchemyError

from collector_model.errors import USER_ERRORS
from collector_model.export import safe_filename
from collector_model.model.simulation import Scenario
from collector_model.projects import ConflictError, Upload, Workspace, open_store, project_zip, session
from collector_model.projects.store import AlreadyImported
from collector_model.projects.workspace import log_summary_record
from collector_model.workbench import state as workbench
from pages import _shared as S

PROJECT_KEY = "project"
EXTRAS_KEY = "project_extras"
ACCESS_KEY = "project_access"
SCENARIOS_KEY = "study_scenarios"
IMPORT_KEY = "project_imports_done"
PENDING_KEY = "project_pending_change"
#: Session keys kept when another project is opened (every other key belongs to the project on screen).
KEEP_KEYS = {ACCESS_KEY, S.FLASH_KEY, IMPORT_KEY, S.SHOWN_KEY}
#: Store failures a save reports instead of raising (the work in the session is kept).
STORE_ERRORS = (SQLAlchemyError, OSError, *USER_ERRORS)

__all__ = ["Upload", "log_summary_record", "persist", "project_sidebar", "require_password", "sync_with_url"]


# ---------------------------------------------------------------------------------------------
# Settings and access
# ---------------------------------------------------------------------------------------------


def _settings():
    try:
        return dict(st.secrets.get("projects", {}))
    except FileNotFoundError:  # no secrets file: a local run
        return {}


def show_list():
    env = os.environ.get("COLLECTOR_PROJECT_LIST", "").strip().lower()
    if env:
        return env not in ("0", "off", "false", "no")
    return bool(_settings().get("list", True))


def require_password():
    """Ask for the shared password (when one is set) before anything else; compared in constant time."""
    password = str(_settings().get("password") or "")
    if not password or st.session_state.get(ACCESS_KEY):
        return
    st.title("Crop collector model workbench")
    with st.form("project_password"):
        entered = st.text_input("Password", type="password")
        submitted = st.form_submit_button("Open", type="primary")
    if submitted:
        if hmac.compare_digest(entered.encode("utf-8"), password.encode("utf-8")):
            st.session_state[ACCESS_KEY] = True
            st.rerun()
        st.error("Wrong password.")
    st.stop()


# ---------------------------------------------------------------------------------------------
# The session's workspace and the project it belongs to
# ---------------------------------------------------------------------------------------------


def store():
    return open_store()


def current():
    """The :class:`~collector_model.projects.session.OpenProject` of this session, or None."""
    return st.session_state.get(PROJECT_KEY)


def _extras():
    return st.session_state.setdefault(EXTRAS_KEY, {"uploads": {}, "log_summary": None, "duty_segments": None})


def persist_staged(wb, staged, record):
    """Save ``wb`` with ``record``, and the staged uploads it has put in use (the hook of ``set_workbench``)."""
    in_use = {k: up for k, up in staged.items() if getattr(wb.uploads_in_use.get(k), "data", None) == up.data}
    if in_use:
        extras = _extras()
        extras["uploads"] = {**extras["uploads"], **in_use}
    persist(**record)


S.persist_hook = persist_staged

def workspace():
    extras = _extras()
    return Workspace(S.get_workbench(), tuple(st.session_state.get(SCENARIOS_KEY, (Scenario(),))), dict(extras["uploads"]),
                     extras["log_summary"], extras["duty_segments"])


def _show(opened, ws):
    """Put a project's workspace on screen (widget state of the previous one dropped)."""
    for key in [k for k in st.session_state if k not in KEEP_KEYS]:
        del st.session_state[key]
    # The browser keeps a widget's value for as long as its key lives: widgets keyed on the count of workspaces
    # shown start again from the values of the one shown now.
    st.session_state[S.SHOWN_KEY] = st.session_state.get(S.SHOWN_KEY, 0) + 1
    S.set_workbench(ws.workbench, save=False)
    st.session_state[SCENARIOS_KEY] = tuple(ws.scenarios)
    st.session_state[EXTRAS_KEY] = {"uploads": dict(ws.uploads), "log_summary": ws.log_summary,
                                    "duty_segments": ws.duty_segments, "duty_start": ws.duty_segments}
    st.session_state[PROJECT_KEY] = opened
    st.query_params["project"] = opened.id


def _open(project_id):
    try:
        opened, ws = session.open_project(store(), project_id)
    except STORE_ERRORS as exc:
        S.flash(f"Project not opened: {S.safe(exc)}", "error")
        return False
    _show(opened, ws)
    return True


def sync_with_url():
    """Open the project of ``?project=`` in a session without one; put the session's project back in the address.

    A session changes project only by the user's choice in the sidebar: an address that names another
    project mid-session (a page link of an earlier address, a page switch racing an open) is put back.
    A link typed or pasted opens in a new session, where it is followed.
    """
    wanted = st.query_params.get("project")
    opened = current()
    if wanted and opened is None:
        if not _open(wanted):
            st.query_params.pop("project", None)
    elif opened is not None and wanted != opened.id:
        st.query_params["project"] = opened.id  # switching pages drops the query string


def _default_name():
    return f"Untitled project {datetime.now(UTC):%Y-%m-%d %H:%M} UTC"


def persist(upload=None, log_summary=None, duty_segments=None):
    """Save the session's workspace as the project's next version (one transaction); create the project first time.

    A conflicting save (another session saved first) is refused: the newer version is put on
    screen with a message. Any other failure keeps the work in the session and says it was not saved.
    """
    extras = _extras()
    if upload is not None:
        extras["uploads"] = {**extras["uploads"], upload.key: upload}
    if log_summary is not None:
        extras["log_summary"] = log_summary
    if duty_segments is not None:
        extras["duty_segments"] = duty_segments
    opened = current()
    try:
        if opened is None:
            saved = session.create(store(), _default_name(), workspace())
            S.flash(f"Saved as project '{S.safe(saved.info.name)}': the address in the browser opens it again "
                    "(rename it in the sidebar).", "info")
        else:
            saved = session.save(store(), opened, workspace())
    except session.MergeConflict as exc:
        _conflict(opened, exc)
    except ConflictError as exc:
        newer = _open(opened.id)
        S.flash(f"{S.safe(exc)}." + (" The newer version is shown." if newer else ""), "error")
        st.rerun()
    except STORE_ERRORS as exc:
        S.flash(f"The change is in use here but was not saved: {S.safe(exc)}", "error")
        return
    st.session_state[PROJECT_KEY] = saved
    st.session_state.pop(PENDING_KEY, None)  # a change saved since: the question is answered
    st.query_params["project"] = saved.id
    if saved.merged:
        _merged(saved)


def _merged(saved):
    """This change was saved on top of changes saved elsewhere meanwhile: show the stored result, both included."""
    _open(saved.id)
    S.flash(f"Saved as version {saved.version}, together with what was saved elsewhere meanwhile "
            f"({S.safe(saved.merged)}). The values shown are the ones stored.", "info")
    st.rerun()


def _conflict(opened, exc):
    """Both this session and another changed the same values: show the stored version and ask which to keep."""
    _open(opened.id)
    st.session_state[PENDING_KEY] = {"project_id": opened.id, "base": opened, "error": exc}
    S.flash("Not saved: this project was changed elsewhere (version "
            f"{exc.newer.info.version}) and both changed the same values. The stored values are shown; "
            "choose in the sidebar whether to keep them or to save yours over them.", "error")
    st.rerun()


def _resolve(pending, keep_mine):
    st.session_state.pop(PENDING_KEY, None)
    if not keep_mine:
        return
    exc = pending["error"]
    try:
        saved = session.save_document(store(), pending["base"], exc.document, exc.blobs, keep_mine=True)
    except STORE_ERRORS as err:
        S.flash(f"Your values were not saved: {S.safe(err)}", "error")
        return
    _open(saved.id)
    S.flash(f"Your values were saved as version {saved.version}; the other changes made meanwhile are kept.")


def _pending_conflict():
    pending = st.session_state.get(PENDING_KEY)
    opened = current()
    if pending is None or opened is None or pending["project_id"] != opened.id:
        return
    st.warning("Changed here and elsewhere:\n\n" + "\n".join(f"- {S.safe(c.describe())}"
                                                              for c in pending["error"].conflicts))
    c1, c2 = st.columns(2)
    if c1.button("Save my values", key="project_keep_mine"):
        _resolve(pending, True)
        st.rerun()
    if c2.button("Keep the stored", key="project_keep_stored"):
        _resolve(pending, False)
        st.rerun()


def duty_segments(default):
    """The duty-cycle segments the editor starts from: the project's as opened (fixed for the session, so that
    the editor keeps its edits), else ``default``."""
    start = _extras().get("duty_start")
    return default if start is None else start


def keep_duty_segments(edited, default):
    """Save edited duty-cycle segments when they differ from the last ones saved."""
    frame = edited.reset_index(drop=True)
    saved = _extras()["duty_segments"]
    if not frame.equals(duty_segments(default) if saved is None else saved):
        persist(duty_segments=frame)


# ---------------------------------------------------------------------------------------------
# Sidebar: open, create, rename, duplicate, export, import, delete
# ---------------------------------------------------------------------------------------------


def _pick_key():
    # Keyed on the workspaces shown: the browser keeps the last choice under the old key, and read again
    # after a project was opened otherwise (an import, a merge) it would switch the session back.
    return f"project_pick_{S.shown_generation()}"


def _on_pick():
    picked = st.session_state.get(_pick_key())
    if picked and (current() is None or picked != current().id):
        _open(picked)


def _create(name):
    try:
        saved = session.create(store(), name or _default_name(), Workspace(workbench.initial_workbench()))
    except STORE_ERRORS as exc:
        S.flash(f"Project not created: {S.safe(exc)}", "error")
        return
    _open(saved.id)
    S.flash(f"Project '{S.safe(saved.info.name)}' created on the embedded dataset.")


def _manage(opened):
    if opened is None:
        st.caption("Rename, duplicate, export and delete apply to a saved project: make a change (or create one).")
        return
    name = st.text_input("Name", value=opened.info.name, key="project_name", max_chars=200)
    c1, c2 = st.columns(2)
    if c1.button("Rename", key="project_rename", disabled=name.strip() == opened.info.name):
        try:
            info = store().rename(opened.id, name)
        except STORE_ERRORS as exc:
            st.error(f"Not renamed: {S.safe(exc)}")
        else:
            st.session_state[PROJECT_KEY] = session.OpenProject(info, opened.document)
            S.flash(f"Renamed to '{S.safe(info.name)}'.")
            st.rerun()
    if c2.button("Duplicate", key="project_duplicate"):
        try:
            copy = store().duplicate(opened.id)
        except STORE_ERRORS as exc:
            st.error(f"Not duplicated: {S.safe(exc)}")
        else:
            _open(copy.id)
            S.flash(f"Duplicated: '{S.safe(copy.name)}' is open.")
            st.rerun()
    st.download_button("Export as zip", data=lambda: project_zip.export_zip(store().load(opened.id), store().history(opened.id)),
                       file_name=(safe_filename(opened.info.name) or "project") + ".zip", mime="application/zip",
                       key="project_export", on_click="ignore", icon=":material/archive:",
                       help="Tables, uploads, machine, calibration JSON, scenario TOMLs, history and a manifest")
    sure = st.checkbox(f"Delete '{S.safe(opened.info.name)}' and its history for good", key="project_delete_sure")
    if st.button("Delete project", key="project_delete", disabled=not sure, type="primary" if sure else "secondary"):
        try:
            store().delete(opened.id)
        except STORE_ERRORS as exc:
            st.error(f"Not deleted: {S.safe(exc)}")
        else:
            for key in [k for k in st.session_state if k not in KEEP_KEYS]:
                del st.session_state[key]
            st.query_params.pop("project", None)
            S.flash(f"Project '{S.safe(opened.info.name)}' deleted; the embedded dataset is shown (not saved).")
            st.rerun()
    with st.expander("Calibration history"):
        try:
            entries = store().history(opened.id)
        except STORE_ERRORS as exc:
            entries = []
            st.error(S.safe(exc))
        for h in reversed(entries):
            st.text(f"v{h.version}  {h.saved_at:%Y-%m-%d %H:%M} UTC\n{h.change}")


def _import():
    """One import per uploaded zip: the file uploader keeps its file across reruns and page switches, so the
    import is keyed on the upload and remembered for the session (and a zip imported before, by anyone, is
    not imported again: its project is opened)."""
    uploaded = S.file_uploader("Import a project zip", ["zip"], key="project_import")
    if uploaded is None:
        return
    done = st.session_state.setdefault(IMPORT_KEY, {})
    if uploaded.file_id not in done:
        try:
            data = S.upload_bytes(uploaded, "project")
            info = project_zip.import_zip(store(), data, uploaded.name)
        except AlreadyImported as exc:
            done[uploaded.file_id] = None
            if current() is None or current().id != exc.earlier.id:
                _open(exc.earlier.id)
            S.flash(S.safe(f"This zip was imported before as project '{exc.earlier.name}' (id {exc.earlier.id}): "
                           "that project is open."), "info")
            st.rerun()
        except STORE_ERRORS as exc:
            done[uploaded.file_id] = str(exc)
        else:
            done[uploaded.file_id] = None
            _open(info.id)
            S.flash(S.safe(f"Imported as a new project: '{info.name}' (id {info.id})."))
            st.rerun()
    if done[uploaded.file_id]:
        st.error(S.safe(done[uploaded.file_id]))


def project_labels(items):
    """The "Open a project" labels: name, version and time, and the id where names are alike."""
    names = [i.name.casefold() for i in items]
    return {i.id: f"{i.name} (v{i.version}, {i.updated_at:%Y-%m-%d %H:%M}"
                  + (f", id {i.id}" if names.count(i.name.casefold()) > 1 else "") + ")" for i in items}


def project_sidebar():
    """The project on screen and the manager, in the sidebar."""
    opened = current()
    with st.sidebar:
        st.subheader("Project")
        if opened is None:
            st.caption("Not saved yet: the first change is saved as a new project.")
        else:
            st.text(opened.info.name)
            st.caption(f"Version {opened.version}, saved {opened.info.updated_at:%Y-%m-%d %H:%M} UTC. "
                       "Every change is saved; this page's address opens the project again.")
        if show_list():
            try:
                items = store().list()
            except STORE_ERRORS as exc:
                items = []
                st.error(f"Projects unavailable: {S.safe(exc)}. The data in this session is still in use; "
                         "changes are not saved until the database is back.")
            labels = project_labels(items)
            if items:
                ids = list(labels)
                st.selectbox("Open a project", ids, index=ids.index(opened.id) if opened and opened.id in labels else None,
                             format_func=labels.get, key=_pick_key(), on_change=_on_pick,
                             placeholder="Choose a project")
        _pending_conflict()
        with st.expander("Manage projects"):
            new_name = st.text_input("New project", key="project_new_name", placeholder="Name",
                                     help="A new project on the embedded dataset")
            if st.button("Create", key="project_create"):
                _create(new_name.strip())
                st.rerun()
            _manage(opened)
            _import()

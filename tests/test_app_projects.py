"""Projects in the dashboard (AppTest on a real SQLite file): saved after each action, opened by link, conflicts."""

from __future__ import annotations

import html
import re
import socket
from pathlib import Path

import pandas as pd
import pytest
from markdown_it import MarkdownIt
from streamlit.testing.v1 import AppTest

from collector_model.projects import Store, project_zip, session
from collector_model.projects import store as store_module
from pages import _projects as pages_projects

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
TIMEOUT = 60


@pytest.fixture
def db(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'app.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    monkeypatch.delenv("COLLECTOR_PROJECT_LIST", raising=False)
    return Store(url)


MARKDOWN = MarkdownIt("commonmark")


def new_app(project=None, secrets=None):
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=TIMEOUT)
    if project:
        at.query_params["project"] = project
    for key, value in (secrets or {}).items():
        at.secrets[key] = value
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def open_page(at, page):
    at.switch_page(f"pages/{page}.py").run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def button(at, label):
    [match] = [b for b in at.button if b.label == label]
    return match


def override(at, name, value):
    open_page(at, "efficiencies")
    [box] = [n for n in at.number_input if n.key.startswith(f"override_{name}_")]
    box.set_value(value)
    button(at, "Apply overrides").click().run()
    assert not at.exception


def opened(at):
    return at.session_state["project"] if "project" in at.session_state else None


def messages(at):
    """The messages as the user reads them: rendered as Markdown, as the browser does, tags left out."""
    return [html.unescape(re.sub(r"<[^>]*>", "", MARKDOWN.render(m.value))).strip()
            for kind in (at.error, at.info, at.success, at.warning) for m in kind]


def test_looking_around_saves_nothing(db):
    at = new_app()
    for page in ("data", "validation", "scenarios", "duty_cycle", "calibration"):
        open_page(at, page)
    assert db.list() == [] and opened(at) is None


def test_first_change_creates_a_project_that_its_link_opens_again(db):
    at = new_app()
    field = pd.read_csv(DATA / "field_tests.csv")
    subset = field[field["field"].isin(["A", "B"])]
    open_page(at, "data")
    at.file_uploader(key="upload_field").set_value(("fields_ab.csv", subset.to_csv(index=False).encode(), "text/csv"))
    at.run()
    [info] = db.list()
    assert at.query_params["project"] == info.id and info.version == 1
    assert any("Saved as project" in m for m in messages(at))
    override(at, "hydraulic_efficiency", 0.70)
    assert db.info(info.id).version == 2

    again = new_app(project=info.id)  # a reload, a new tab, a shared link: a new session
    wb = again.session_state["workbench"]
    assert wb.datasets.sources["field"] == "fields_ab.csv" and len(wb.datasets.field) == len(subset)
    assert wb.calibration_json == at.session_state["workbench"].calibration_json
    assert list(wb.calibration.overridden) == ["hydraulic_efficiency"]
    _, ws = session.open_project(db, info.id)
    assert ws.uploads["field"].data == subset.to_csv(index=False).encode()  # the bytes as uploaded

    spec = (DATA / "machine_spec.toml").read_bytes() + b"\n# our machine\n"
    open_page(again, "data")
    again.file_uploader(key="upload_machine").set_value(("ours.toml", spec, "application/toml")).run()
    _, ws = session.open_project(db, info.id)
    assert ws.workbench.datasets.sources["machine"] == "ours.toml" and ws.uploads["machine"].data == spec
    assert ws.uploads["field"].data == subset.to_csv(index=False).encode()


def test_scenarios_are_saved(db):
    at = new_app()
    open_page(at, "scenarios")
    button(at, "Add the example scenarios (data/scenarios)").click().run()
    project_id = at.query_params["project"]
    names = [s.name for s in at.session_state["study_scenarios"]]
    assert len(names) > 1
    again = new_app(project=project_id)
    assert [s.name for s in again.session_state["study_scenarios"]] == names


def shown_override(at, name):
    """The value the Efficiencies page's override form shows (the page on screen)."""
    [box] = [n for n in at.number_input if n.key.startswith(f"override_{name}_")]
    return box.value


def test_two_tabs_on_one_project_keep_both_changes(db):
    """Tab A overrides eta_h; tab B, opened before, overrides eta_v: B's save is merged on top of A's (both stored,
    B's form shows the stored eta_h). Then both change eta_h: the later save asks, and keeps its value when told."""
    project_id = session.create(db, "shared", session.workspace_from_files()).id  # version 1
    a, b = new_app(project=project_id), new_app(project=project_id)
    override(a, "hydraulic_efficiency", 0.76)  # version 2
    override(b, "pump_volumetric_efficiency", 0.9)  # started from version 1: merged, version 3
    assert any("Saved as version 3, together with what was saved elsewhere" in m for m in messages(b))
    _, ws = session.open_project(db, project_id)
    cal = ws.workbench.calibration
    assert (cal.hydraulic_efficiency, cal.pump_volumetric_efficiency) == (0.76, 0.9)
    assert set(cal.overridden) == {"hydraulic_efficiency", "pump_volumetric_efficiency"}
    assert b.session_state["project"].version == 3
    assert shown_override(b, "hydraulic_efficiency") == pytest.approx(0.76), "the form shows the stored values"

    override(a, "hydraulic_efficiency", 0.80)  # A (at version 2) merges over B's version 3: version 4
    override(b, "hydraulic_efficiency", 0.70)  # B changed it too, from 0.76: asked, nothing saved
    assert db.info(project_id).version == 4
    assert any("both changed the same values" in m for m in messages(b))
    assert shown_override(b, "hydraulic_efficiency") == pytest.approx(0.80)
    [warning] = [w.value for w in b.sidebar.warning if "Changed here and elsewhere" in w.value]
    assert "hydraulic_efficiency (stored 0.8, this change 0.7)" in warning
    button(b.sidebar, "Save my values").click().run()
    _, ws = session.open_project(db, project_id)
    cal = ws.workbench.calibration
    assert db.info(project_id).version == 5 and b.session_state["project"].version == 5
    assert (cal.hydraulic_efficiency, cal.pump_volumetric_efficiency) == (0.70, 0.9)
    assert [h.version for h in db.history(project_id)] == [1, 2, 3, 4, 5]


def test_an_unknown_link_is_refused_with_a_message(db):
    at = new_app(project="no-such-project-id")
    assert any("no project has the id 'no-such-project-id'" in m for m in messages(at))
    assert opened(at) is None and "project" not in at.query_params


def test_create_rename_duplicate_delete_in_the_sidebar(db):
    at = new_app()
    at.sidebar.text_input(key="project_new_name").set_value("Onion *2026* [x](y)")
    button(at.sidebar, "Create").click().run()
    [info] = db.list()
    assert info.name == "Onion *2026* [x](y)" and opened(at).id == info.id
    assert any("'Onion *2026* [x](y)' created" in m for m in messages(at)), "a name is shown as typed"
    at.sidebar.text_input(key="project_name").set_value("Onion trials").run()
    button(at.sidebar, "Rename").click().run()
    assert db.info(info.id).name == "Onion trials"
    button(at.sidebar, "Duplicate").click().run()
    copy = opened(at)
    assert copy.id != info.id and copy.info.name == "Onion trials (copy)" and len(db.list()) == 2
    assert button(at.sidebar, "Delete project").disabled  # not without the confirmation
    at.sidebar.checkbox(key="project_delete_sure").check().run()
    button(at.sidebar, "Delete project").click().run()
    assert [p.id for p in db.list()] == [info.id] and opened(at) is None


def test_the_project_list_opens_projects_and_can_be_switched_off(db, monkeypatch):
    other = session.create(db, "other", session.workspace_from_files())
    at = new_app()
    [pick] = at.sidebar.selectbox
    assert pick.key.startswith("project_pick_")
    pick.set_value(other.id).run()
    assert opened(at).id == other.id and at.query_params["project"] == other.id
    monkeypatch.setenv("COLLECTOR_PROJECT_LIST", "off")
    assert [s.key for s in new_app().sidebar.selectbox] == []


def test_shared_password_is_asked_when_set(db):
    at = new_app(secrets={"projects": {"password": "s3cret"}})
    assert not at.sidebar.subheader and [t.value for t in at.title] == ["Crop collector model workbench"]
    at.text_input[0].set_value("wrong")
    at.button[0].click().run()
    assert [e.value for e in at.error] == ["Wrong password."]
    at.text_input[0].set_value("s3cret")
    at.button[0].click().run()
    assert [h.value for h in at.sidebar.subheader][:2] == ["Data in use", "Calibration"]


def test_a_sidebar_import_runs_once_and_the_session_stays_on_it(db, monkeypatch):
    """The file uploader keeps the zip across reruns and page switches, and a page link may carry an earlier
    address: still one import, and the session stays on the project it made. Its id has underscores where
    Markdown would read emphasis (about one random id in 25 has), and the messages show it as it is."""
    ids = iter(["earlier-id", "source-id", "_moved__id_"])
    monkeypatch.setattr(store_module, "new_id", lambda: next(ids))
    earlier = session.create(db, "earlier", session.workspace_from_files())
    source = session.create(db, "to move", session.workspace_from_files())
    data = project_zip.export_zip(db.load(source.id), db.history(source.id))
    at = new_app(project=earlier.id)
    at.file_uploader(key="project_import").set_value(("moved.zip", data, "application/zip")).run()
    [imported] = [p for p in db.list() if p.id not in (earlier.id, source.id)]
    assert opened(at).id == imported.id and at.query_params["project"] == imported.id
    assert any(f"Imported as a new project: 'to move' (id {imported.id})" in m for m in messages(at))
    for page in ("engine", "maps", "data"):
        at.query_params["project"] = earlier.id  # a page link made before the import
        open_page(at, page)
        assert opened(at).id == imported.id and at.query_params["project"] == imported.id
    assert len(db.list()) == 3

    again = new_app()  # the same zip in another session: the project it made before is opened
    again.file_uploader(key="project_import").set_value(("copy.zip", data, "application/zip")).run()
    assert len(db.list()) == 3 and opened(again).id == imported.id
    assert any(f"imported before as project 'to move' (id {imported.id})" in m for m in messages(again))
    labels = pages_projects.project_labels(db.list())
    assert labels[source.id].endswith(f", id {source.id})") and labels[earlier.id].startswith("earlier (v1, ")


def test_a_database_that_is_down_leaves_the_dashboard_working_on_the_session(monkeypatch):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setenv("COLLECTOR_DB_URL", f"postgresql+psycopg://user:pw0rd@127.0.0.1:{port}/db")
    at = new_app(project="a-project-id")  # no exception box: the app runs on the embedded data
    assert any("Project not opened" in m and "cannot be reached" in m for m in messages(at))
    assert any("changes are not saved until the database is back" in m for m in messages(at.sidebar))
    assert not any("pw0rd" in m for m in messages(at))
    override(at, "hydraulic_efficiency", 0.70)
    assert at.session_state["workbench"].calibration.hydraulic_efficiency == 0.70  # the session's work is kept
    assert any("in use here but was not saved" in m for m in messages(at))

"""Projects in the dashboard (AppTest on a real SQLite file): saved after each action, opened by link, conflicts."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from streamlit.testing.v1 import AppTest

from collector_model.projects import Store, session

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
TIMEOUT = 60


@pytest.fixture
def db(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'app.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    monkeypatch.delenv("COLLECTOR_PROJECT_LIST", raising=False)
    return Store(url)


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
    return [m.value for kind in (at.error, at.info, at.success, at.warning) for m in kind]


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


def test_the_later_conflicting_save_is_refused_and_the_newer_version_shown(db):
    first = new_app()
    override(first, "sprocket_torque_nm", 650.0)  # creates the project: version 1
    project_id = first.query_params["project"]
    second = new_app(project=project_id)
    override(first, "sprocket_torque_nm", 600.0)  # version 2, saved by the first session
    override(second, "pump_pressure_bar", 120.0)  # started from version 1: refused
    assert any("changed elsewhere" in m and "newer version is shown" in m for m in messages(second))
    shown = second.session_state["workbench"].calibration
    assert shown.sprocket_torque_nm == pytest.approx(600.0) and "pump_pressure_bar" not in shown.overridden
    assert db.info(project_id).version == 2
    _, ws = session.open_project(db, project_id)
    assert "pump_pressure_bar" not in ws.workbench.calibration.overridden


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
    assert any(r"'Onion \*2026\* \[x\](y)' created" in m for m in messages(at)), "a name is shown as typed"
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
    assert [s.key for s in at.sidebar.selectbox] == ["project_pick"]
    at.sidebar.selectbox(key="project_pick").set_value(other.id).run()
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

"""Project storage against a real SQLite file always, and a real PostgreSQL when COLLECTOR_TEST_POSTGRES_URL is set.

Migrations from an empty database and from the previous schema, saves and their optimistic
concurrency, a failure raised in the middle of a save's transaction, deletes, copies and the zip
export and import.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import zipfile
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
import sqlalchemy as sa

from collector_model.cli.boundary import refusal
from collector_model.errors import InputError, ProjectError
from collector_model.inputs.scenarios import load_scenario
from collector_model.model.simulation import Scenario
from collector_model.projects import ConflictError, ProjectNotFound, Store, Upload, Workspace, project_zip, session
from collector_model.projects import store as store_module
from collector_model.projects.models import blobs, calibration_history, projects
from collector_model.projects.store import digest, head_revision, migrate
from collector_model.projects.workspace import to_document
from collector_model.workbench import state as workbench
from collector_model.workbench.staging import Upload as Staged

DATA = Path(__file__).resolve().parent.parent / "data"
POSTGRES_URL = os.environ.get("COLLECTOR_TEST_POSTGRES_URL", "").strip()
BACKENDS = ["sqlite", pytest.param("postgresql", marks=pytest.mark.skipif(
    not POSTGRES_URL, reason="COLLECTOR_TEST_POSTGRES_URL is not set (.ci/run sets it)"))]


def current_revision(engine):
    """The Alembic revision the database is at."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def _empty_database(url):
    """Drop every table of a PostgreSQL test database (the tests share it)."""
    engine = sa.create_engine(url)
    with engine.begin() as c:
        for table in ("calibration_history", "blobs", "projects", "alembic_version"):
            c.execute(sa.text(f"DROP TABLE IF EXISTS {table} CASCADE"))
    engine.dispose()


@pytest.fixture(params=BACKENDS)
def url(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'projects.sqlite'}"
        return
    _empty_database(POSTGRES_URL)
    yield POSTGRES_URL
    _empty_database(POSTGRES_URL)


@pytest.fixture
def store(url):
    s = Store(url)
    yield s
    s.engine.dispose()


@pytest.fixture(scope="module")
def base():
    return workbench.initial_workbench()


def modified_field(scale=1.1):
    """The field table with every fuel rate scaled (CSV bytes), as a user would upload it."""
    text = (DATA / "field_tests.csv").read_text()
    lines = text.splitlines()
    header = lines[0].split(",")
    col = header.index("fuel_rate_kg_per_h")
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        cells[col] = repr(float(cells[col]) * scale)
        out.append(",".join(cells))
    return ("\n".join(out) + "\n").encode()


def uploaded_workspace(base, scale=1.1):
    data = modified_field(scale)
    wb = workbench.apply_upload(base, "field", data, "measured.csv")
    return Workspace(wb, (Scenario(), Scenario(name="low pressure", pump_pressure_bar=120.0)),
                     {"field": Upload("field", "measured.csv", data, {}, {}, 0.835)})


def counts(store, project_id):
    with store.engine.connect() as c:
        return {t.name: c.execute(sa.select(sa.func.count()).select_from(t).where(
            (t.c.id if t is projects else t.c.project_id) == project_id)).scalar_one()
            for t in (projects, blobs, calibration_history)}


# ---------------------------------------------------------------------------------------------
# Migrations
# ---------------------------------------------------------------------------------------------


def test_migrations_from_an_empty_database(url):
    store = Store(url)
    assert current_revision(store.engine) == head_revision() == "0003"
    assert {"projects", "blobs", "calibration_history"} <= set(sa.inspect(store.engine).get_table_names())
    store.engine.dispose()


def test_a_new_sqlite_file_has_the_largest_pages_and_an_existing_one_keeps_its_own(tmp_path, base):
    import sqlite3

    with contextlib.closing(sqlite3.connect(tmp_path / "older.sqlite")) as con:  # made by another program
        con.execute("CREATE TABLE notes (text TEXT)")
        default_pages = con.execute("PRAGMA page_size").fetchone()[0]
    for name, pages in (("new.sqlite", store_module.SQLITE_PAGE_BYTES), ("older.sqlite", default_pages)):
        store = Store(f"sqlite:///{tmp_path / name}")
        with store.engine.connect() as c:
            assert c.execute(sa.text("PRAGMA page_size")).scalar() == pages
        _, back = session.open_project(store, session.create(store, "p", uploaded_workspace(base)).id)
        assert back.uploads["field"].data == modified_field()
        store.engine.dispose()
    assert default_pages < store_module.SQLITE_PAGE_BYTES


def test_migration_from_the_previous_schema_keeps_projects(url, base):
    """A database at revision 0001 (no history table) with a project in it, upgraded to the newest schema."""
    engine = store_module._engine(url)
    migrate(engine, "0001")
    assert current_revision(engine) == "0001"
    assert "calibration_history" not in sa.inspect(engine).get_table_names()
    doc, data = to_document(Workspace(base))
    with engine.begin() as c:  # rows as the 0001 schema stored them
        c.execute(sa.text("INSERT INTO projects (id, name, version, created_at, updated_at, state) "
                          "VALUES ('old-id-0001', 'kept', 3, :t, :t, :s)"),
                  {"t": "2026-01-02 03:04:05", "s": json.dumps(doc)})
        for key, value in data.items():
            value = value() if callable(value) else value  # tables are written when first stored
            c.execute(sa.text("INSERT INTO blobs (project_id, digest, size, data) VALUES ('old-id-0001', :d, :n, :b)"),
                      {"d": key, "n": len(value), "b": value})
    engine.dispose()

    store = Store(url)  # migrates to the newest revision
    assert current_revision(store.engine) == "0003"
    opened, ws = session.open_project(store, "old-id-0001")
    assert (opened.info.name, opened.version) == ("kept", 3)
    assert ws.workbench.calibration_json == base.calibration_json
    assert store.history("old-id-0001") == []
    saved = session.save(store, opened, replace(ws, workbench=workbench.set_overrides(ws.workbench, {
        "hydraulic_efficiency": 0.7})))
    assert saved.version == 4
    [entry] = store.history("old-id-0001")
    assert entry.version == 4 and "hydraulic_efficiency" in entry.change
    store.engine.dispose()


# ---------------------------------------------------------------------------------------------
# Saving and opening
# ---------------------------------------------------------------------------------------------


def test_a_saved_workspace_opens_the_same(store, base):
    ws = uploaded_workspace(base)
    ws = replace(ws, workbench=workbench.set_overrides(ws.workbench, {"pump_pressure_bar": 150.0}))
    opened = session.create(store, "field study", ws)
    again, back = session.open_project(store, opened.id)
    assert again.version == 1
    assert back.workbench.calibration_json == ws.workbench.calibration_json
    assert list(back.workbench.calibration.overridden) == ["pump_pressure_bar"]
    assert back.workbench.token == ws.workbench.token  # the same tables, sources and machine
    assert back.workbench.datasets.sources["field"] == "measured.csv"
    assert back.uploads["field"].data == modified_field()
    assert [s.name for s in back.scenarios] == ["baseline", "low pressure"]
    assert back.scenarios[1].pump_pressure_bar == 120.0


SECOND = DATA / "examples" / "second_machine"


def non_default_workspace(base):
    """A workspace with nothing at its default: another machine; the field fuel in L/h under a header of the user's
    (density 0.84) and its pressure in MPa settled against a bar header; the hydraulic tests' fuel in L/h (density
    0.83) and no engine power, so the fuel route computes it; the Willans line from the engine curves; a manual
    override; scenarios, duty segments and a log summary."""
    field = pd.read_csv(SECOND / "field_tests.csv")
    field["Fuel"] = field.pop("fuel_rate_kg_per_h") / 0.84
    field["pump_pressure_bar"] = field["pump_pressure_bar"] / 10
    hydraulic = pd.read_csv(SECOND / "hydraulic_tests.csv")
    hydraulic["fuel_l_per_h"] = hydraulic.pop("fuel_rate_kg_per_h") / 0.83
    uploads = {
        "machine": Staged("machine", "machine_spec.toml", (SECOND / "machine_spec.toml").read_bytes()),
        "field": Staged("field", "field in L per h.csv", field.to_csv(index=False).encode(), {"fuel_rate_kg_per_h": "Fuel"},
                        {"fuel_rate_kg_per_h": "L/h"}, 0.84, unit_overrides={"pump_pressure_bar": "MPa"}),
        "hydraulic": Staged("hydraulic", "hydraulic.csv", hydraulic.to_csv(index=False).encode(),
                            {"fuel_rate_kg_per_h": "fuel_l_per_h"}, fuel_density_kg_per_l=0.83),
        **{key: Staged(key, name, (SECOND / name).read_bytes()) for key, name in (
            ("no_load", "no_load_fuel.csv"), ("full_load", "engine_full_load.csv"),
            ("hst_reference", "hst_reference_efficiency.csv"))}}
    # the whole set staged at once, with the options it is calibrated with: one calibration
    wb = workbench.stage(replace(base, willans_source="engine-curves", hydraulic_engine_power="fuel"), uploads)
    wb = workbench.set_overrides(wb, {"sprocket_torque_nm": wb.calibration.sprocket_torque_nm * 1.05})
    assert wb.pending is None and set(wb.uploads_in_use) == {"machine", *workbench.DATASET_TYPES}
    segments = pd.DataFrame({"segment": ["collecting", "turn"], "engine_speed_rpm": [2300.0, 2000.0],
                             "travel_speed_m_per_s": [0.3, 0.1], "duration_s": [300.0, 30.0]})
    log = {"source": "field in L per h.csv", "logs": [{"name": "day1.mf4", "sha256": "cd" * 32, "synthetic": False}],
           "settings": {"min_duration_s": 8.0}, "fuel_density_kg_per_l": 0.84, "windows_left_out": ["1:2"]}
    scenarios = (Scenario(name="wet soil", sprocket_torque_scale=1.3, fuel_density_kg_per_l=0.82),
                 Scenario(name="driving only", driving_only=True, pump_pressure_bar=120.0))
    return Workspace(wb, scenarios, dict(wb.uploads_in_use), log, segments)


def test_the_whole_workspace_document_survives_save_and_reopen(store, base):
    ws = non_default_workspace(base)
    doc, blobs = to_document(ws)
    assert doc["options"] == {"willans_source": "engine-curves", "hydraulic_engine_power": "fuel"}
    assert doc["uploads"]["field"]["fuel_density_kg_per_l"] == 0.84
    assert doc["uploads"]["hydraulic"]["fuel_density_kg_per_l"] == 0.83
    assert doc["uploads"]["field"]["unit_overrides"] == {"pump_pressure_bar": "MPa"}
    # every table is read from its upload: stored as a reference to it (its reading included), never a second time
    assert all(doc["tables"][k]["upload"] == doc["uploads"][k] for k in workbench.DATASET_TYPES)
    assert len(blobs) == len(doc["uploads"]) + 1  # the uploads and the machine specification as written by the tool
    opened = session.create(store, "everything set", ws)
    _, back = session.open_project(store, opened.id)
    again, again_blobs = to_document(back)
    assert again == doc  # every part: tables, machine, uploads with their readings, options, calibration, ...
    assert set(again_blobs) == set(blobs)
    assert back.workbench.hydraulic_engine_power == "fuel" and back.workbench.willans_source == "engine-curves"
    assert back.workbench.token == ws.workbench.token and back.workbench.calibration == ws.workbench.calibration
    assert session.save(store, opened, back).unchanged  # reopened, nothing to save


def test_ids_are_unguessable_and_distinct(store, base):
    ids = {session.create(store, f"p{i}", Workspace(base)).id for i in range(5)}
    assert len(ids) == 5
    for project_id in ids:
        assert re.fullmatch(r"[A-Za-z0-9_-]{24}", project_id)  # 18 random bytes


def test_an_unchanged_workspace_is_not_saved_again(store, base):
    opened = session.create(store, "p", Workspace(base))
    again = session.save(store, opened, Workspace(base))
    assert again.unchanged and again.version == 1 and again.document == opened.document
    assert store.info(opened.id).version == 1


def test_the_later_conflicting_save_is_refused(store, base, url):
    first = session.create(store, "shared", Workspace(base))
    other = Store(url)  # a second server process: its own engine and connections
    a, ws_a = session.open_project(store, first.id)
    b, ws_b = session.open_project(other, first.id)
    a2 = session.save(store, a, replace(ws_a, workbench=workbench.set_overrides(ws_a.workbench,
                                                                                {"hydraulic_efficiency": 0.70})))
    assert a2.version == 2
    with pytest.raises(ConflictError) as err:
        session.save(other, b, replace(ws_b, workbench=workbench.set_overrides(ws_b.workbench,
                                                                               {"hydraulic_efficiency": 0.65})))
    assert err.value.current.version == 2
    assert "changed elsewhere" in str(err.value) and "version 2" in str(err.value)
    _, stored = session.open_project(store, first.id)
    assert stored.workbench.calibration.hydraulic_efficiency == pytest.approx(0.70)
    other.engine.dispose()


def test_duty_segments_and_the_log_summary_in_use_are_kept(store, base):
    segments = pd.DataFrame({"segment": ["collecting", "turn"], "engine_speed_rpm": [2300.0, 2000.0],
                             "travel_speed_m_per_s": [0.3, 0.1], "duration_s": [300.0, 30.0],
                             "pump_pressure_bar": [146.0, None]})
    ws = uploaded_workspace(base)
    record = {"source": "measured.csv", "logs": [{"name": "day1.csv", "sha256": "ab" * 32, "synthetic": False}],
              "settings": {"min_duration_s": 12.0, "expected_sampling_rate_hz": None}, "fuel_density_kg_per_l": 0.84,
              "windows_left_out": ["0:3"]}
    opened = session.create(store, "p", replace(ws, duty_segments=segments, log_summary=record))
    _, back = session.open_project(store, opened.id)
    assert back.duty_segments.equals(segments)
    assert back.log_summary == record
    assert "ab" * 32 not in store.load(opened.id).blobs  # raw logs are named by digest, not stored
    # a log summary no longer behind the field table is not kept
    saved = session.save(store, opened, replace(back, workbench=workbench.restore_default(back.workbench, "field")))
    assert store.load(saved.id).state["log_summary"] is None


@pytest.mark.parametrize("step", ["project", "blobs", "history"])
def test_a_failure_in_the_middle_of_a_save_leaves_the_old_version(store, base, step):
    opened = session.create(store, "p", Workspace(base))
    before = store.load(opened.id)
    before_counts = counts(store, opened.id)

    def fail(name):
        if name == step:
            raise RuntimeError(f"power cut after {name}")

    store.fault_hook = fail
    with pytest.raises(RuntimeError, match="power cut"):
        session.save(store, opened, uploaded_workspace(base))
    store.fault_hook = None
    after = store.load(opened.id)
    assert after.info.version == 1 and after.state == before.state and after.blobs == before.blobs
    assert counts(store, opened.id) == before_counts
    assert session.save(store, opened, uploaded_workspace(base)).version == 2  # and the next save works


def test_replaced_uploads_are_not_kept(store, base):
    opened = session.create(store, "p", uploaded_workspace(base, 1.1))
    saved = session.save(store, opened, uploaded_workspace(base, 1.2))
    stored = store.load(saved.id)
    assert digest(modified_field(1.2)) in stored.blobs
    assert digest(modified_field(1.1)) not in stored.blobs
    restored = replace(uploaded_workspace(base, 1.2), workbench=workbench.restore_default(
        uploaded_workspace(base, 1.2).workbench, "field"))
    session.save(store, saved, restored)
    assert digest(modified_field(1.2)) not in store.load(saved.id).blobs  # the default is back: no upload in use


def test_stored_files_are_bounded(store, base, monkeypatch):
    monkeypatch.setattr(store_module, "MAX_BLOB_BYTES", 1000)
    with pytest.raises(InputError, match="at most 1,000 bytes"):
        session.create(store, "p", uploaded_workspace(base))
    assert store.list() == []


def test_history_records_each_calibration_and_what_changed(store, base):
    opened = session.create(store, "p", Workspace(base))
    ws = Workspace(workbench.set_overrides(base, {"sprocket_torque_nm": 650.0}))
    opened = session.save(store, opened, ws)
    opened = session.save(store, opened, replace(ws, scenarios=(Scenario(), Scenario(name="b"))))  # no new calibration
    session.save(store, opened, uploaded_workspace(base))
    changes = [(h.version, h.change) for h in store.history(opened.id)]
    assert changes[0] == (1, "project created")
    assert changes[1] == (2, "overridden by hand: sprocket_torque_nm")
    assert changes[2][0] == 4 and "measured.csv" in changes[2][1]
    assert len(changes) == 3


def test_rename_duplicate_delete(store, base):
    opened = session.create(store, "original", uploaded_workspace(base))
    store.rename(opened.id, "  renamed   study ")
    assert store.info(opened.id).name == "renamed study"
    copy = store.duplicate(opened.id)
    assert copy.id != opened.id and copy.name == "renamed study (copy)"
    assert store.load(copy.id).state == store.load(opened.id).state
    assert len(store.history(copy.id)) == len(store.history(opened.id))
    store.delete(opened.id)
    assert counts(store, opened.id) == {"projects": 0, "blobs": 0, "calibration_history": 0}
    assert store.find("renamed study (copy)").id == copy.id  # the copy is independent
    with pytest.raises(ProjectNotFound) as missing:
        store.load(opened.id)
    # a project that is not there is not bad input, but the command line and pages still show it as one line
    assert isinstance(missing.value, ProjectError) and not isinstance(missing.value, InputError)
    assert refusal(missing.value) == f"no project has the id '{opened.id}' (expected the id of a stored project)"
    with pytest.raises(InputError, match="needs a name"):
        store.rename(copy.id, "   ")
    assert issubclass(ConflictError, ProjectError) and not issubclass(ConflictError, InputError)


def test_find_by_name_or_id(store, base):
    a = session.create(store, "same", Workspace(base))
    b = session.create(store, "same", Workspace(base))
    assert store.find(a.id).id == a.id
    with pytest.raises(ProjectNotFound, match="2 projects are named 'same'"):
        store.find("same")
    with pytest.raises(ProjectNotFound):
        store.find("nothing")
    store.delete(b.id)
    assert store.find("same").id == a.id


# ---------------------------------------------------------------------------------------------
# Zip export and import
# ---------------------------------------------------------------------------------------------


def test_export_and_import_round_trip(store, base):
    ws = uploaded_workspace(base)
    opened = session.create(store, "to move", replace(ws, workbench=workbench.set_overrides(
        ws.workbench, {"hydraulic_efficiency": 0.71})))
    data = project_zip.export_zip(store.load(opened.id), store.history(opened.id))
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        names = set(z.namelist())
        manifest = json.loads(z.read("manifest.json"))
        assert {"tables/hydraulic.parquet", "uploads/field/measured.csv", "machine_spec.toml", "calibration.json",
                "scenarios/01_scenario_baseline.toml", "scenarios/02_scenario_low_pressure.toml",
                "history.json", "project.json"} <= names
        assert z.read("uploads/field/measured.csv") == modified_field()
        # the field table is read from its upload: the zip holds those bytes once, not a second table of them
        assert not any(n.startswith("tables/field") for n in names)
        assert manifest["blobs"][digest(modified_field())] == "uploads/field/measured.csv"
        for path, entry in manifest["files"].items():
            content = z.read(path)
            assert entry == {"sha256": digest(content), "size": len(content)}
        assert load_scenario(z.read("scenarios/02_scenario_low_pressure.toml")).pump_pressure_bar == 120.0
    assert manifest["software"]["database_schema"] == "0003" and manifest["name"] == "to move"
    new = project_zip.import_zip(store, data)
    assert new.id != opened.id and new.name == "to move"
    _, back = session.open_project(store, new.id)
    assert back.workbench.calibration_json == store.load(opened.id).state["calibration"]["json"]
    assert back.workbench.token == ws.workbench.token
    assert len(store.history(new.id)) == len(store.history(opened.id))


def _rewrite(data, path, change):
    """The zip with one file's bytes passed through ``change``."""
    src = zipfile.ZipFile(io.BytesIO(data))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as z:
        for name in src.namelist():
            z.writestr(name, change(src.read(name)) if name == path else src.read(name))
    return out.getvalue()


def _one_digit_changed(content):
    """Same size, one cell different (a damaged or hand-edited file)."""
    i = content.index(b"\n") + 1
    while not content[i:i + 1].isdigit():
        i += 1
    return content[:i] + (b"8" if content[i:i + 1] != b"8" else b"7") + content[i + 1:]


def test_import_refuses_changed_or_foreign_zips(store, base):
    opened = session.create(store, "p", Workspace(base))
    data = project_zip.export_zip(store.load(opened.id), store.history(opened.id))
    with pytest.raises(InputError, match=r"tables/field\.parquet.*SHA-256 differs"):
        project_zip.import_zip(store, _rewrite(data, "tables/field.parquet", _one_digit_changed))
    with pytest.raises(InputError, match=r"tables/field\.parquet.*size"):
        project_zip.import_zip(store, _rewrite(data, "tables/field.parquet", lambda b: b + b"1,2,3\n"))
    with pytest.raises(InputError, match="not a zip"):
        project_zip.import_zip(store, b"PK not really")
    bare = io.BytesIO()
    with zipfile.ZipFile(bare, "w") as z:
        z.writestr("project.json", "{}")
    with pytest.raises(InputError, match="no manifest"):
        project_zip.import_zip(store, bare.getvalue())
    assert [p.id for p in store.list()] == [opened.id]

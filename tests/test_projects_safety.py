"""A team's work is safe: saves compare and set the stored version, refused saves merge, databases fail in words.

On a real SQLite file always and a real PostgreSQL when COLLECTOR_TEST_POSTGRES_URL is set (see
test_projects_store.py): concurrent sessions and processes, misconfigured databases, concurrent
first migrations, and saving processes killed at random points.
"""

from __future__ import annotations

import json
import os
import random
import signal
import socket
import threading
import time
from dataclasses import replace

import pytest
import sqlalchemy as sa
import test_projects_store as T

from collector_model.identify.calibration import Calibration
from collector_model.model.simulation import Scenario
from collector_model.projects import ConflictError, DatabaseError, Store, Workspace, session
from collector_model.projects.merge import merge_documents
from collector_model.projects.models import blobs, calibration_history, projects
from collector_model.projects.store import digest, head_revision, referenced_digests
from collector_model.projects.workspace import to_document
from collector_model.workbench import state as workbench

POSTGRES_URL = T.POSTGRES_URL
url, store, base = T.url, T.store, T.base  # the storage tests' fixtures: SQLite, and PostgreSQL when given


def overridden(ws, **values):
    return replace(ws, workbench=workbench.set_overrides(ws.workbench, values))


def stored_calibration(store, project_id):
    return session.open_project(store, project_id)[1].workbench.calibration


# ---------------------------------------------------------------------------------------------
# Compare-and-set and the three-way merge
# ---------------------------------------------------------------------------------------------


def test_a_refused_save_is_merged_on_top_of_the_newer_version(store, base, url):
    first = session.create(store, "shared", Workspace(base))
    other = Store(url)  # a second server process: its own engine and connections
    a, ws_a = session.open_project(store, first.id)
    b, ws_b = session.open_project(other, first.id)
    a2 = session.save(store, a, overridden(ws_a, hydraulic_efficiency=0.76))
    b2 = session.save(other, b, replace(overridden(ws_b, pump_volumetric_efficiency=0.9),
                                        scenarios=(Scenario(), Scenario(name="b's"))))
    assert (a2.version, b2.version) == (2, 3) and not b2.unchanged
    assert b2.merged == "version 2: overridden by hand: hydraulic_efficiency"
    cal = stored_calibration(store, first.id)
    assert (cal.hydraulic_efficiency, cal.pump_volumetric_efficiency) == (0.76, 0.9)
    assert cal.overridden == ("hydraulic_efficiency", "pump_volumetric_efficiency")
    assert cal.provenance["hydraulic_efficiency"] == cal.provenance["pump_volumetric_efficiency"] == "manual override"
    assert [s.name for s in session.open_project(store, first.id)[1].scenarios] == ["baseline", "b's"]
    assert [(h.version, h.change) for h in store.history(first.id)][1:] == [
        (2, "overridden by hand: hydraulic_efficiency"),
        (3, "overridden by hand: hydraulic_efficiency, pump_volumetric_efficiency")]
    other.engine.dispose()


def test_the_same_value_changed_twice_is_asked_not_overwritten(store, base):
    first = session.create(store, "shared", Workspace(base))
    a, ws_a = session.open_project(store, first.id)
    b, ws_b = session.open_project(store, first.id)
    session.save(store, a, overridden(ws_a, hydraulic_efficiency=0.76, sprocket_torque_nm=640.0))
    with pytest.raises(session.MergeConflict) as err:
        session.save(store, b, overridden(ws_b, hydraulic_efficiency=0.70, pump_pressure_bar=120.0))
    message = str(err.value)
    assert "changed elsewhere: version 2 was saved" in message and "started from version 1" in message
    assert "both changed calibration.hydraulic_efficiency (stored 0.76, this change 0.7)" in message
    assert "expected" not in message and message.endswith("This change was not saved")
    assert [c.name for c in err.value.conflicts] == ["calibration.hydraulic_efficiency"]
    assert store.info(first.id).version == 2 and stored_calibration(store, first.id).hydraulic_efficiency == 0.76

    kept = session.save_document(store, b, err.value.document, err.value.blobs, keep_mine=True)  # "save mine"
    cal = stored_calibration(store, first.id)
    assert kept.version == 3
    assert (cal.hydraulic_efficiency, cal.sprocket_torque_nm, cal.pump_pressure_bar) == (0.70, 640.0, 120.0)


def test_a_save_that_changes_nothing_still_checks_the_stored_version(store, base):
    first = session.create(store, "p", Workspace(base))
    a, ws_a = session.open_project(store, first.id)
    b, ws_b = session.open_project(store, first.id)
    session.save(store, a, overridden(ws_a, hydraulic_efficiency=0.76))
    with pytest.raises(ConflictError, match="version 2 was saved"):
        store.check(first.id, 1)
    same = session.save(store, b, ws_b)  # nothing of its own: the newer version, not "saved as version 1"
    assert same.unchanged and same.version == 2 and same.merged.startswith("version 2:")
    assert same.document == store.load(first.id).state


def test_two_recalibrations_are_one_conflict_an_override_goes_on_top_of_one(base):
    doc = lambda wb: to_document(Workspace(wb))[0]  # noqa: E731
    curves = workbench.set_options(base, "engine-curves", "given")
    uploaded = workbench.apply_upload(base, "field", T.modified_field(), "measured.csv")
    merged, conflicts = merge_documents(doc(base), doc(curves), doc(uploaded))  # the values of two fits never mix
    assert [c.describe() for c in conflicts] == ["the calibration (both recalibrated it)"]
    assert merged["calibration"] == doc(curves)["calibration"] and merged["tables"] == doc(uploaded)["tables"]
    mine = workbench.set_overrides(base, {"pump_pressure_bar": 120.0})
    merged, conflicts = merge_documents(doc(base), doc(curves), doc(mine))
    cal = Calibration.from_json(merged["calibration"]["json"])
    assert conflicts == [] and cal.pump_pressure_bar == 120.0 and cal.willans == curves.calibration.willans
    assert cal.overridden == ("pump_pressure_bar",)
    # a command's options and calibration, set as they were while another session changed them: a conflict
    _, conflicts = merge_documents(doc(base), doc(curves), doc(base), asserted=("options", "calibration"))
    assert [c.name for c in conflicts] == ["options", "calibration"]


def test_a_save_overtaken_again_and_again_gives_up_in_words(store, base, monkeypatch):
    monkeypatch.setattr(session, "MERGE_ATTEMPTS", 1)
    first = session.create(store, "busy", Workspace(base))
    a, ws_a = session.open_project(store, first.id)
    b, ws_b = session.open_project(store, first.id)
    session.save(store, a, overridden(ws_a, hydraulic_efficiency=0.76))
    with pytest.raises(ConflictError, match="other sessions kept saving; this change was not saved"):
        session.save(store, b, overridden(ws_b, pump_pressure_bar=120.0))


def test_merge_of_documents_part_by_part():
    base = {"a": 1, "b": {"x": 1, "y": 2}, "calibration": {"json": '{"overridden": []}'}}
    theirs = {"a": 2, "b": {"x": 1, "y": 3}, "c": "new"}
    mine = {"a": 1, "b": {"x": 5, "y": 2}, "d": [1]}
    merged, conflicts = merge_documents(base, theirs, mine)
    assert merged == {"a": 2, "b": {"x": 5, "y": 3}, "c": "new", "d": [1]} and conflicts == []
    merged, conflicts = merge_documents({"a": 1}, {"a": 2}, {"a": 3})
    assert merged == {"a": 2} and [(c.path, c.theirs, c.mine) for c in conflicts] == [(("a",), 2, 3)]
    assert merge_documents({"a": 1}, {"a": 2}, {"a": 3}, keep_mine=True)[0] == {"a": 3}
    assert merge_documents({"a": 1}, {}, {"a": 1})[0] == {}  # removed on one side
    # a table is one file read one way: two sides reading it differently conflict, never mix their readings
    read = {"name": "f.csv", "upload_digest": "ab" * 32, "column_map": {}, "units": {}}
    table = {"tables": {"field": {"source": "f.csv", "upload": read}}}
    theirs = {"tables": {"field": {"source": "f.csv", "upload": {**read, "units": {"fuel_rate_kg_per_h": "L/h"}}}}}
    mine = {"tables": {"field": {"source": "f.csv", "upload": {**read, "column_map": {"engine_speed_rpm": "rpm"}}}}}
    merged, conflicts = merge_documents(table, theirs, mine)
    assert merged == theirs and [c.path for c in conflicts] == [("tables", "field")]


# ---------------------------------------------------------------------------------------------
# Databases that cannot be used: one line saying what is wrong and how to fix it
# ---------------------------------------------------------------------------------------------


def closed_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("make_url, words", [
    (lambda tmp: "not a database url", "COLLECTOR_DB_URL is not a database URL"),
    (lambda tmp: "nosuchdb://host/db", "unknown database driver"),
    (lambda tmp: "postgresql+nosuchdriver://u@127.0.0.1/db", "unknown database driver"),
    (lambda tmp: "mysql+pymysql://u@127.0.0.1/db", "needs the Python driver 'pymysql'"),
    (lambda tmp: f"sqlite:///{tmp / 'missing' / 'p.sqlite'}", "does not exist"),
    (lambda tmp: f"sqlite:///{tmp}", "is a folder, not a SQLite file"),
    (lambda tmp: f"postgresql+psycopg://u:s3cretpw@127.0.0.1:{closed_port()}/db", "cannot be reached"),
])
def test_a_database_that_cannot_be_used_is_named_in_one_line(tmp_path, make_url, words):
    with pytest.raises(DatabaseError) as err:
        Store(make_url(tmp_path))
    text = str(err.value)
    assert words in text and "\n" not in text and "s3cretpw" not in text and "(expected " in text


def test_a_database_lost_after_opening_is_named_in_one_line(tmp_path):
    path = tmp_path / "gone.sqlite"
    s = Store(f"sqlite:///{path}")
    s.engine.dispose()
    path.unlink()
    path.mkdir()  # the file replaced by a folder: no connection can be made
    with pytest.raises(DatabaseError, match="cannot be used") as err:
        s.list()
    assert "\n" not in str(err.value)


@pytest.mark.skipif(not POSTGRES_URL, reason="COLLECTOR_TEST_POSTGRES_URL is not set (.ci/run sets it)")
def test_an_unknown_postgresql_user_or_database_is_named():
    wrong = sa.engine.make_url(POSTGRES_URL).set(database="no_such_database", password="pw0rd")
    with pytest.raises(DatabaseError, match="no_such_database") as err:
        Store(wrong.render_as_string(hide_password=False))
    assert "pw0rd" not in str(err.value) and "\n" not in str(err.value)


@pytest.mark.skipif(not os.environ.get("COLLECTOR_TEST_POSTGRES_PASSWORD_ROLE"),
                    reason="COLLECTOR_TEST_POSTGRES_PASSWORD_ROLE (a role the server asks a password of) is not set "
                           "(.ci/run sets it)")
def test_a_wrong_postgresql_password_is_named_without_the_password():
    role = os.environ["COLLECTOR_TEST_POSTGRES_PASSWORD_ROLE"]
    admin = sa.create_engine(POSTGRES_URL, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        # Parallel workers may both create it: a role that exists already is the same role.
        connection.execute(sa.text(f"DO $$ BEGIN CREATE ROLE \"{role}\" LOGIN PASSWORD 'right-pw0rd'; "
                                   "EXCEPTION WHEN duplicate_object OR unique_violation THEN NULL; END $$"))
    admin.dispose()
    url = sa.engine.make_url(POSTGRES_URL).set(username=role, password="wr0ng-pw0rd")
    with pytest.raises(DatabaseError, match="refused the user name or password") as err:
        Store(url.render_as_string(hide_password=False))
    text = str(err.value)
    assert "wr0ng-pw0rd" not in text and "\n" not in text and "COLLECTOR_DB_URL" in text


def test_concurrent_first_migrations_run_one_after_the_other(url):
    errors, revisions = [], []

    def open_fresh():
        try:
            s = Store(url)
            revisions.append(T.current_revision(s.engine))
            s.engine.dispose()
        except Exception as exc:  # noqa: BLE001 (collected and asserted below)
            errors.append(exc)

    threads = [threading.Thread(target=open_fresh) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == [] and revisions == [head_revision()] * 6


# ---------------------------------------------------------------------------------------------
# Crash safety: saving processes killed at random points
# ---------------------------------------------------------------------------------------------


def _saving_child(url, project_id, ready):
    """Save new versions with fresh bytes as fast as possible until killed (runs in a forked process)."""
    s = Store(url, migrate_schema=False)
    s.info(project_id)  # connected before the parent's clock starts
    os.write(ready, b"1")
    rng = random.Random(os.getpid())
    while True:
        info = s.info(project_id)
        payload = rng.randbytes(50_000)
        state = {"n": info.version, "file": {"digest": digest(payload)}}
        try:
            s.save(project_id, info.version, state, {digest(payload): payload}, change="step",
                   calibration=f'{{"v": {info.version + 1}}}')
        except ConflictError:
            pass


def consistent(store, project_id):
    """The stored version's bytes are all there, none is left over, and the history ends at the version."""
    with store.engine.connect() as c:
        row = c.execute(sa.select(projects).where(projects.c.id == project_id)).one()
        stored = {r.digest for r in c.execute(sa.select(blobs.c.digest).where(blobs.c.project_id == project_id))}
        versions = [r.version for r in c.execute(sa.select(calibration_history.c.version).where(
            calibration_history.c.project_id == project_id).order_by(calibration_history.c.id))]
    wanted = set(referenced_digests(json.loads(row.state)))
    return wanted == stored and versions == list(range(1, row.version + 1)), row.version


@pytest.mark.slow
def test_a_save_killed_at_any_point_leaves_the_previous_version(store):
    payload = b"first version"
    key = digest(payload)
    info = store.create("killed", {"n": 0, "file": {"digest": key}}, {key: payload}, calibration='{"v": 1}')
    rng, versions = random.Random(21), []
    store.engine.dispose()  # no connection shared with the forked children
    for _ in range(50):
        ready_r, ready_w = os.pipe()
        pid = os.fork()
        if pid == 0:  # the child: never returns into pytest
            try:
                os.close(ready_r)
                _saving_child(store.url, info.id, ready_w)
            finally:
                os._exit(0)
        os.close(ready_w)
        os.read(ready_r, 1)
        os.close(ready_r)
        time.sleep(rng.uniform(0.0, 0.12))  # a save takes some 10 to 80 ms
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        ok, version = consistent(store, info.id)
        assert ok, f"inconsistent after a kill at version {version}"
        versions.append(version)
    assert versions[-1] > versions[0], "the children saved between the kills"
    store.load(info.id)  # and the project still opens

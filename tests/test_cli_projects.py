"""``python -m collector_model projects ...`` and ``--project`` on the studies, on a real SQLite database."""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import sys

import pytest
import test_projects_store as T
from test_projects_store import modified_field

from collector_model.cli.main import main
from collector_model.identify.calibration import Calibration
from collector_model.projects import Store, session

url = T.url  # SQLite, and PostgreSQL when COLLECTOR_TEST_POSTGRES_URL is set


@pytest.fixture
def db(tmp_path, monkeypatch):
    url = f"sqlite:///{tmp_path / 'cli.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    return url


@pytest.fixture
def field_csv(tmp_path):
    path = tmp_path / "measured.csv"
    path.write_bytes(modified_field(1.15))
    return path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_create_list_show_and_the_project_in_the_studies(db, field_csv, tmp_path, capsys):
    code, out, _ = run(capsys, "projects", "create", "Field 2026", "--field", field_csv)
    assert code == 0
    project_id = out.strip()
    assert len(project_id) == 24

    code, out, _ = run(capsys, "projects", "list", "--json")
    [item] = json.loads(out)
    assert (item["id"], item["name"], item["version"]) == (project_id, "Field 2026", 1)

    # --project NAME gives what the same tables given on the command line give
    _, with_project, _ = run(capsys, "validate", "--project", "Field 2026", "--json")
    _, with_files, _ = run(capsys, "validate", "--field", field_csv, "--json")
    _, defaults, _ = run(capsys, "validate", "--json")
    assert json.loads(with_project) == json.loads(with_files) != json.loads(defaults)

    args = ("--travel-speed", "0.2:0.4:0.1", "--json")
    assert json.loads(run(capsys, "optimum", "--project", project_id, *args)[1]) == \
        json.loads(run(capsys, "optimum", "--field", field_csv, *args)[1])

    # calibrate --project recalibrates with the options given and saves the project's next version
    code, out, _ = run(capsys, "calibrate", "--project", project_id, "--willans-source", "engine-curves",
                       "--out", tmp_path / "cal.json")
    assert code == 0 and "version 2" in out
    run(capsys, "calibrate", "--field", field_csv, "--willans-source", "engine-curves", "--out", tmp_path / "ref.json")
    numbers = lambda text: {k: v for k, v in json.loads(text).items() if k != "provenance"}  # noqa: E731 (sources differ)
    stored = Store(db).load(project_id).state["calibration"]["json"]
    first = Store(db).history(project_id)[0].calibration
    assert numbers(stored) == numbers((tmp_path / "ref.json").read_text()) != numbers(first)
    assert Calibration.from_json(stored).willans.source != Calibration.from_json(first).willans.source

    code, out, _ = run(capsys, "projects", "show", project_id, "--json")
    doc = json.loads(out)
    assert doc["sources"]["field"] == "measured.csv" and doc["willans_source"] == "engine-curves"
    assert [h["version"] for h in doc["history"]] == [1, 2]
    assert "willans_source = engine-curves" in doc["history"][1]["change"]


def test_export_import_delete(db, field_csv, tmp_path, capsys):
    project_id = run(capsys, "projects", "create", "to move", "--field", field_csv)[1].strip()
    zip_path = tmp_path / "p.zip"
    assert run(capsys, "projects", "export", project_id, "--out", zip_path)[0] == 0
    code, out, _ = run(capsys, "projects", "import", zip_path, "--name", "moved")
    copy_id = out.strip()
    assert code == 0 and copy_id != project_id
    store = Store(db)
    assert store.load(copy_id).state == store.load(project_id).state

    code, _, err = run(capsys, "projects", "delete", "moved")  # stdin is not a terminal under pytest
    assert code == 2 and "--yes" in err
    assert run(capsys, "projects", "delete", "moved", "--yes")[0] == 0
    assert [p.id for p in store.list()] == [project_id]
    code, _, err = run(capsys, "validate", "--project", "moved")
    assert code == 2 and "no project has the id or name 'moved'" in err


def test_bad_files_are_refused_without_a_project(db, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("engine_speed_rpm,fuel_rate_kg_per_h\n2300,abc\n")
    code, _, err = run(capsys, "projects", "create", "bad", "--field", bad)
    assert code == 2 and "bad.csv" in err
    assert Store(db).list() == []


def _calibrate_in_child(argv, out_path, start, opened):
    """Run one ``calibrate --project`` in a forked process once ``start`` opens; its output goes to ``out_path``.

    Its save waits at ``opened`` until every run has opened the project: all start from the same stored version,
    so the runs overlap however fast a calibration is (a race left to timing may not happen at all)."""
    from collector_model.projects import store as store_module

    store_module._STORES.clear()  # the parent's connections are not the child's
    save = session.save

    def save_once_all_opened(*args, **kwargs):
        opened.wait(timeout=120)
        return save(*args, **kwargs)

    session.save = save_once_all_opened
    os.read(start, 1)
    with open(out_path, "w") as out:
        os.dup2(out.fileno(), 1)
        os.dup2(out.fileno(), 2)
        sys.stdout, sys.stderr = os.fdopen(1, "w", closefd=False), os.fdopen(2, "w", closefd=False)
        code = main(argv)
        sys.stdout.flush()
        sys.stderr.flush()
    return code


@pytest.mark.slow
def test_concurrent_calibrations_of_one_project_never_lose_an_update(url, monkeypatch, tmp_path, field_csv):
    """Six processes calibrate one project at once, with three Willans sources: every exit-0 run is in the history
    with the version it printed (or said the stored version already holds its calibration); the others exit 2
    naming the conflict."""
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    project_id = session.create(Store(url), "shared", session.workspace_from_files(
        {"field": ("measured.csv", field_csv.read_bytes())})).id
    runs = [(source, "given") for source in ("samples", "engine-curves", "auto") * 2]
    start_r, start_w = os.pipe()
    opened = multiprocessing.get_context("fork").Barrier(len(runs))
    children = []
    for i, (source, power) in enumerate(runs):
        out_path = tmp_path / f"run{i}.txt"
        argv = ["calibrate", "--project", project_id, "--willans-source", source, "--hydraulic-engine-power", power]
        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                code = _calibrate_in_child(argv, out_path, start_r, opened)
            finally:
                os._exit(code)
        children.append((pid, out_path, source, power))
    os.write(start_w, b"x" * len(runs))
    store = Store(url)
    options_at = {1: ("auto", "given")}  # version -> the options its calibration was made with
    unchanged, refused = [], 0
    for pid, out_path, source, power in children:
        code = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        text = out_path.read_text()
        if code == 2:
            assert "was changed elsewhere" in text and "both changed" in text and "not saved" in text, text
            refused += 1
        elif "unchanged: version" in text:
            assert code == 0, text
            unchanged.append((int(re.search(r"unchanged: version (\d+)", text).group(1)), (source, power)))
        else:
            assert code == 0 and "saved in project 'shared'" in text, text
            version = int(re.search(r"as version (\d+)", text).group(1))
            assert version not in options_at, "two runs printed the same version"
            options_at[version] = (source, power)
    history = {h.version: h for h in store.history(project_id)}
    assert sorted(history) == sorted(options_at) == list(range(1, store.info(project_id).version + 1))
    for version, (source, power) in options_at.items():
        if version > 1:  # each printed version holds that run's calibration
            assert f"willans_source = {source}, hydraulic_engine_power = {power}" in history[version].change
    for version, options in unchanged:
        assert options_at[version] == options
    assert len(options_at) - 1 + len(unchanged) + refused == len(runs) and refused >= 1
    store.engine.dispose()

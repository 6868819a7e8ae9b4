"""The bad-input corpus through the dashboard: every file gets an error on the page, the state is kept."""

from __future__ import annotations

import json
import re

import pytest
from bad_inputs import CALIBRATION_CASES, CASES, FIELD
from test_app import downloads, new_app, open_page, state  # noqa: F401  (downloads is a fixture)


@pytest.fixture(scope="module")
def data_page():
    return open_page(new_app(), "data")


def upload(at, key, name, content, mime="text/csv"):
    at.file_uploader(key=key).set_value((name, content, mime))
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return [e.value for e in at.error]


@pytest.mark.parametrize("case", [c for c in CASES if c.message], ids=lambda c: c.name)
def test_bad_file_shows_error_and_keeps_data(data_page, case):
    at = data_page
    before = state(at)
    errors = upload(at, f"upload_{case.dataset}", case.filename, case.content)
    assert any(f"file '{case.filename}'" in e and re.search(case.message, e) for e in errors), errors
    assert state(at).token == before.token
    assert state(at).calibration == before.calibration


@pytest.mark.parametrize("case", CALIBRATION_CASES, ids=lambda c: c.name)
def test_unidentifiable_data_shows_error_and_keeps_data(case):
    # a fresh session each: an upload the calibration refuses stays staged, and would be read with the next
    at = open_page(new_app(), "data")
    before = state(at)
    errors = upload(at, f"upload_{case.dataset}", case.filename, case.content)
    assert any(re.search(case.message, e) for e in errors), errors
    assert state(at).token == before.token


@pytest.mark.parametrize("case", [c for c in CASES if c.message is None], ids=lambda c: c.name)
def test_awkward_but_valid_files_are_taken(case):
    at = open_page(new_app(), "data")
    errors = upload(at, f"upload_{case.dataset}", case.filename, case.content)
    assert not errors
    assert state(at).datasets.sources[case.dataset] == case.filename


@pytest.mark.parametrize("spoil,pattern", [  # each spoils the default calibration's JSON text
    (lambda good: good.replace('"schema_version": 3', '"schema_version": 7'), r"schema version 7 is newer"),
    (lambda good: good[:200], r"not valid JSON"),
    (lambda good: json.dumps({**json.loads(good), "hydraulic_efficiency": [0.7]}),
     r"'hydraulic_efficiency' must be a finite number"),
    (lambda good: "\x00\x01binary", r"not valid JSON"),
])
def test_bad_calibration_upload_keeps_state(spoil, pattern, cal):
    text = spoil(cal.to_json())
    at = open_page(new_app(), "calibration")
    before = state(at)
    errors = upload(at, "upload_calibration", "cal.json", text.encode(), "application/json")
    assert any("file 'cal.json'" in e and re.search(pattern, e) for e in errors), errors
    assert state(at).calibration == before.calibration


def test_formula_cells_are_neutralised_in_downloads(downloads):  # noqa: F811
    header, *rows = FIELD.strip().splitlines()
    rows = [r.replace("A,", '=HYPERLINK("http://x"),', 1) if r.startswith("A,") else r for r in rows]
    at = open_page(new_app(), "data")
    assert not upload(at, "upload_field", "inject.csv", ("\n".join([header, *rows]) + "\n").encode())
    open_page(at, "validation")
    at.session_state["open_pairs"] = True  # the pairs are drawn only while their expander is open
    at.run()
    pairs = [downloads[k] for k in downloads if k and k.endswith(".csv") and "pair" in k]
    assert pairs, sorted(k for k in downloads if k)
    text = pairs[-1].decode() if isinstance(pairs[-1], bytes) else pairs[-1]
    assert "'=HYPERLINK" in text and ',=HYPERLINK' not in text
    assert re.search(r"\d\.\d", text), "numbers stay numbers"

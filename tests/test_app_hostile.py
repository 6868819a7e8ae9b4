"""Hostile inputs through the dashboard: impossible calibrations and machines are refused with the state kept,
user text is shown as text, and the error boundary keeps the sidebar and the reset working."""

from __future__ import annotations

import re

import pytest
from bad_inputs import FIELD
from hostile_inputs import HOSTILE_STRINGS, IMPOSSIBLE_CALIBRATIONS, IMPOSSIBLE_MACHINES, calibration_text, machine_text
from test_app import new_app, open_page, state
from test_app_hardening import upload
from test_hostile import _rendered_markup

#: Elements whose body is Markdown.
MARKDOWN_ELEMENTS = ("error", "warning", "info", "success", "caption", "markdown")


#: Tags hostile text would make (the pages' own Markdown uses only bold, code and paragraphs).
HOSTILE_TAGS = re.compile(r"<(img|a|span|b|i|em|del|s|script|h\d|blockquote|ul|ol|li|table)\b")


def rendered_markup(at, containing=""):
    """Tags hostile text would render to in the page's messages, captions and texts (those ``containing`` a text),
    and KaTeX delimiters."""
    found = []
    for kind in MARKDOWN_ELEMENTS:
        for element in getattr(at, kind):
            if containing not in element.value:
                continue
            found += [t for t in _rendered_markup(element.value) if HOSTILE_TAGS.match(t)]
            found += re.findall(r"(?<!\\)\$", element.value)
    return found


@pytest.mark.parametrize("name,change,key", IMPOSSIBLE_CALIBRATIONS[:8], ids=[c[0] for c in IMPOSSIBLE_CALIBRATIONS[:8]])
def test_impossible_calibration_restore_keeps_the_calibration_and_the_sidebar(name, change, key):
    at = open_page(new_app(), "calibration")
    before = state(at)
    errors = upload(at, "upload_calibration", "bad.json", calibration_text(change).encode(), "application/json")
    assert any(key in e and "file 'bad.json'" in e for e in errors), errors
    assert state(at).calibration == before.calibration and state(at).restored_from is None
    assert [c for c in at.sidebar.caption if "identified from the data" in c.value]
    open_page(at, "maps")  # other pages keep working with the calibration in use
    assert not at.error


@pytest.mark.parametrize("name,replacement,key", IMPOSSIBLE_MACHINES[:5], ids=[c[0] for c in IMPOSSIBLE_MACHINES[:5]])
def test_impossible_machine_upload_is_refused(name, replacement, key):
    at = open_page(new_app(), "data")
    before = state(at)
    errors = upload(at, "upload_machine", "m.toml", machine_text(replacement).encode(), "application/toml")
    assert any(key in e for e in errors), errors
    assert state(at).datasets.machine == before.datasets.machine


@pytest.mark.parametrize("hostile", HOSTILE_STRINGS[:6])
def test_hostile_file_name_and_header_are_shown_as_text(hostile):
    at = open_page(new_app(), "data")
    header, *rows = FIELD.strip().splitlines()
    bad_header = header.replace("engine_speed_rpm", hostile.replace(",", " ").replace("\n", " "), 1)
    name = hostile.replace("\n", " ").replace("/", "_") + ".csv"
    errors = upload(at, "upload_field", name, ("\n".join([bad_header, *rows]) + "\n").encode())
    assert errors, "a field table without an engine speed column is refused"
    assert rendered_markup(at) == [], [e.value for e in at.error]


def test_hostile_sources_in_the_sidebar_are_text():
    at = open_page(new_app(), "data")
    name = "![x](http:evil.example) <b>b</b> $x$ :red[evil].csv"
    assert not upload(at, "upload_field", name, FIELD.encode())
    open_page(at, "engine")
    assert any("evil" in c.value for c in at.sidebar.caption)
    assert rendered_markup(at, containing="evil") == []  # the engine page's own captions have formulas


def test_error_boundary_keeps_the_sidebar_and_reset_working():
    at = new_app()
    good = state(at)
    at.session_state["workbench"] = "not a workbench"  # whatever a page or the sidebar then raises
    at.run()
    assert not at.exception
    messages = [e.value for e in at.error]
    assert any(re.search(r"could not be shown: AttributeError", m) for m in messages), messages
    [reset, *_] = [b for b in at.button if b.label == "Reset to the default data and calibration"]
    reset.click().run()
    assert not at.exception
    assert state(at).calibration == good.calibration


def test_table_in_the_wrong_slot_is_named_on_the_data_page():
    from collector_model.inputs.spec import DATA_DIR

    at = open_page(new_app(), "data")
    before = state(at)
    errors = upload(at, "upload_no_load", "field.csv", FIELD.encode())
    assert any("file 'field.csv'" in e and "looks like a table of field condition summaries" in e for e in errors), errors
    assert state(at).token == before.token
    errors = upload(at, "upload_field", "my_tests.csv", (DATA_DIR / "hydraulic_tests.csv").read_bytes())
    assert any(e.startswith("file 'my_tests.csv': this looks like a table of hydraulic-only stationary tests")
               for e in errors), errors
    assert state(at).token == before.token


def test_an_upload_that_fails_with_the_default_tables_is_the_one_named():
    from test_hostile_tables import BLAMES_THE_UPLOAD, LOW_EFFICIENCY

    at = open_page(new_app(), "data")
    before = state(at)
    upload(at, "upload_hydraulic", "low_eta.csv", LOW_EFFICIENCY)
    shown = [e.value for e in at.error] + [w.value for w in at.warning] + [i.value for i in at.info]
    assert any(re.search(BLAMES_THE_UPLOAD.removeprefix("^"), s.replace("\\", "")) for s in shown), shown
    assert not any("file 'default" in s for s in shown), shown
    assert state(at).calibration == before.calibration and state(at).pending


@pytest.mark.parametrize(("page", "key"), [("maps", "map_answer_speeds"), ("scenarios", "compare_answer_speeds")])
@pytest.mark.parametrize("hostile", HOSTILE_STRINGS[:3])
def test_hostile_text_typed_into_a_travel_speed_list_is_shown_as_text(page, key, hostile):
    at = open_page(new_app(), page)
    if key not in [t.key for t in at.text_input]:
        pytest.skip(f"no {key} on the {page} page")
    at.text_input(key=key).set_value("0.2, " + hostile.replace(",", " ")).run()
    assert not at.exception
    assert [e.value for e in at.error if "travel speeds" in e.value], "refused"
    assert rendered_markup(at, containing="travel speeds") == [], [e.value for e in at.error]

"""Hostile inputs through the dashboard: impossible calibrations and machines are refused with the state kept,
user text is shown as text, and the error boundary keeps the sidebar and the reset working."""

from __future__ import annotations

import re

import pytest
from bad_inputs import FIELD
from hostile_inputs import HOSTILE_STRINGS, IMPOSSIBLE_CALIBRATIONS, IMPOSSIBLE_MACHINES, calibration_text, machine_text
from test_app import new_app, open_page, state
from test_app_hardening import upload
from test_hostile import MARKDOWN, _rendered_markup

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


def test_impossible_calibration_restores_keep_the_calibration_and_the_sidebar():
    """Each refused in turn in one session: the calibration in use survives every one of them."""
    at = open_page(new_app(), "calibration")
    before = state(at)
    for i, (name, change, key) in enumerate(IMPOSSIBLE_CALIBRATIONS[:8]):
        errors = upload(at, "upload_calibration", f"bad{i}.json", calibration_text(change).encode(), "application/json")
        assert any(key in e and f"file 'bad{i}.json'" in e for e in errors), (name, errors)
        assert state(at).calibration == before.calibration and state(at).restored_from is None, name
        assert [c for c in at.sidebar.caption if "identified from the data" in c.value], name
    open_page(at, "maps")  # other pages keep working with the calibration in use
    assert not at.error


def test_impossible_machine_uploads_are_refused():
    at = open_page(new_app(), "data")
    before = state(at)
    for i, (name, replacement, key) in enumerate(IMPOSSIBLE_MACHINES[:5]):
        errors = upload(at, "upload_machine", f"m{i}.toml", machine_text(replacement).encode(), "application/toml")
        assert any(key in e for e in errors), (name, errors)
        assert state(at).datasets.machine == before.datasets.machine, name


def test_hostile_file_names_and_headers_are_shown_as_text():
    at = open_page(new_app(), "data")
    header, *rows = FIELD.strip().splitlines()
    for hostile in HOSTILE_STRINGS[:6]:
        bad_header = header.replace("engine_speed_rpm", hostile.replace(",", " ").replace("\n", " "), 1)
        name = hostile.replace("\n", " ").replace("/", "_") + ".csv"
        errors = upload(at, "upload_field", name, ("\n".join([bad_header, *rows]) + "\n").encode())
        assert errors, ("a field table without an engine speed column is refused", hostile)
        assert rendered_markup(at) == [], (hostile, [e.value for e in at.error])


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
def test_hostile_text_typed_into_a_travel_speed_list_is_shown_as_text(page, key):
    at = open_page(new_app(), page)
    if key not in [t.key for t in at.text_input]:
        pytest.skip(f"no {key} on the {page} page")
    for hostile in HOSTILE_STRINGS[:3]:
        at.text_input(key=key).set_value("0.2, " + hostile.replace(",", " ")).run()
        assert not at.exception
        assert [e.value for e in at.error if "travel speeds" in e.value], ("refused", hostile)
        assert rendered_markup(at, containing="travel speeds") == [], (hostile, [e.value for e in at.error])


# ---------------------------------------------------------------------------------------------
# Every page with a hostile name in every user-named thing
# ---------------------------------------------------------------------------------------------

#: Fields of the element protos that Streamlit renders as Markdown (labels, help texts, message and Markdown
#: bodies, expander and tab labels, progress texts); options are Markdown for radios only.
MARKDOWN_FIELDS = {"label", "help", "body", "text", "caption", "captions"}
#: What a name would have become in Streamlit's renderer: an unescaped KaTeX delimiter or directive, or a bare
#: URL it would link (and an image it would fetch) once the Markdown escapes are resolved.
KATEX_OR_DIRECTIVE = re.compile(r"(?<!\\)\$|(?<![\\\w]):(red|material)\b")


#: Elements that show their text as it is (st.text, st.code, st.json).
PLAIN_ELEMENTS = {"Text", "Code", "Json"}
#: Tags a name would make (the pages' own Markdown uses bold, code, paragraphs and lists).
NAME_TAGS = re.compile(r"<(img|a|span|b|i|em|del|s|script|h\d|blockquote|table|code)\b")


def _proto_texts(message, in_radio=False):
    """(field, text) of every Markdown string field of a proto, its sub-messages included."""
    if message.DESCRIPTOR.name in PLAIN_ELEMENTS:
        return
    for field, value in message.ListFields():
        values = list(value) if field.is_repeated else [value]
        if field.type == field.TYPE_MESSAGE:
            for sub in values:
                yield from _proto_texts(sub, in_radio or field.name == "radio")
        elif field.type == field.TYPE_STRING and (field.name in MARKDOWN_FIELDS or (in_radio and field.name == "options")):
            yield from ((field.name, v) for v in values)


def page_texts(at):
    """Every Markdown text of the page's elements and blocks (main area and sidebar)."""
    found, stack = [], [at._tree]
    while stack:
        node = stack.pop()
        proto = getattr(node, "proto", None)
        if proto is not None and hasattr(proto, "ListFields"):
            found += list(_proto_texts(proto))
        stack += list(getattr(node, "children", {}).values())
    return found


def markup_left(text):
    """What of ``text``, read as Streamlit's Markdown, would not be shown as written."""
    left = [t for t in _rendered_markup(text) if NAME_TAGS.match(t)]
    left += re.findall(r"<strong>BOLD</strong>", MARKDOWN.render(text))  # the pages' own labels may be bold
    left += KATEX_OR_DIRECTIVE.findall(text)
    unescaped = re.sub(r"\\(.)", r"\1", text)
    left += [u for u in re.findall(r"https?://[\w.]+", unescaped)]  # GFM links a bare URL (word joiner: none)
    return left


def test_every_page_shows_hostile_names_as_text(tmp_path, monkeypatch):
    """A project of that name, with a field table, a column, a machine specification and a scenario of those names
    (saved as the dashboard saves them), and a raw log with a channel of such names: every page shows them as text."""
    from dataclasses import replace

    from hostile_inputs import EXAMPLE_LOG, HOSTILE_NAMES, SPEC
    from streamlit.testing.v1 import AppTest
    from test_app import ROOT, TIMEOUT

    from collector_model.model.simulation import Scenario
    from collector_model.projects import Store, session
    from collector_model.projects.workspace import Upload
    from collector_model.workbench import state as workbench

    url = f"sqlite:///{tmp_path / 'hostile.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    header, *rows = FIELD.strip().splitlines()
    field = "\n".join([f"{header},{HOSTILE_NAMES['COLUMN']}", *(f"{r},1" for r in rows)]) + "\n"
    ws = session.workspace_from_files({"field": (HOSTILE_NAMES["FILE"] + ".csv", field.encode())})
    machine = HOSTILE_NAMES["MACHINE"] + ".toml"  # after the table: the study's machine, so the table stays in use
    ws = replace(ws, workbench=workbench.apply_machine_spec(ws.workbench, SPEC.encode(), machine),
                 uploads={**ws.uploads, "machine": Upload("machine", machine, SPEC.encode())},
                 scenarios=(Scenario(name=HOSTILE_NAMES["SCENARIO"], sprocket_torque_nm=900.0), Scenario()))
    project = session.create(Store(url), HOSTILE_NAMES["PROJECT"], ws)
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=TIMEOUT)
    at.query_params["project"] = project.id
    at.run()

    log_header, *log_rows = EXAMPLE_LOG.read_text(encoding="utf-8").splitlines()[:3001]  # 10 s at 300 Hz
    log = "\n".join([f"{log_header},{HOSTILE_NAMES['CHANNEL']}", *(f"{r},1" for r in log_rows)]) + "\n"

    # On the Data page, a file of another type sent past the browser's filter: named, not read, the data kept.
    before = state(at)
    errors = upload(at, "upload_field", HOSTILE_NAMES["FILE"] + ".exe", field.encode(), "application/octet-stream")
    assert len(errors) == 1 and re.sub(r"\\(.)", r"\1", errors[0]).replace("\u2060", "") == (
        f"file '{HOSTILE_NAMES['FILE']}.exe': not read: this field takes files ending in .csv, .txt, .tsv or "
        ".parquet; the data in use are unchanged"), errors
    assert state(at).token == before.token and state(at).calibration == before.calibration

    seen, problems = set(), []
    pages = sorted(p.stem for p in (ROOT / "pages").glob("*.py") if not p.name.startswith("_"))
    assert {"data", "logs", "scenarios", "design", "calibration"} <= set(pages)
    for page in ["data", *(p for p in pages if p != "data")]:  # every page file, the Data page first (open already)
        if page != "data":
            open_page(at, page)
        if page == "logs":
            at.radio(key="logs_source").set_value("upload").run()
            at.file_uploader(key="logs_upload").set_value([(HOSTILE_NAMES["LOG"] + ".csv", log.encode(), "text/csv"),
                                                           ("run.exe", log.encode(), "application/octet-stream")])
            at.run()
            assert any(e.value.startswith("file 'run.exe': not read") for e in at.error), [e.value for e in at.error]
            assert any("EVIL-LOG" in x.label for x in at.expander)  # the other log is read
        if page == "scenarios":  # the first scenario is the one edited: add it anew, and see the message
            at.session_state["open_fig_scenario_editor"] = True
            at.run()
            [add] = [b for b in at.button if b.label == "Add as a new scenario"]
            add.click().run()
            assert any("added" in s.value and "EVIL-SCENARIO" in s.value for s in at.success), [s.value for s in at.success]
        assert not at.exception, (page, [e.value for e in at.exception])
        for field_name, text in page_texts(at):
            things = set(re.findall(r"EVIL-([A-Z]+)", text))
            seen |= {(page, t, field_name) for t in things}
            if things and markup_left(text):
                problems.append((page, field_name, text[:160], markup_left(text)))
    assert not problems, "\n".join(map(str, problems))
    assert {"PROJECT", "FILE", "MACHINE", "SCENARIO", "LOG"} <= {t for _, t, _ in seen}, sorted(seen)
    # the scenario's download button, Save changes to / Remove buttons and messages; a file's in the CSV help texts
    assert {("scenarios", "SCENARIO", "label"), ("scenarios", "SCENARIO", "body"), ("maps", "FILE", "help")} <= seen


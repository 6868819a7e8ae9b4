"""Projects end to end in headless Chromium: an upload survives a reload, and a server restart, by the project's link;
two tabs on one project both keep their changes.

The server runs on its own SQLite file; the browser opens a page by its own URL (``/data``),
uploads a field table through the real file uploader, reloads, then the server is stopped and
started again and a fresh browser context opens the link the address bar showed.
"""

from __future__ import annotations

import ast
import re
from urllib.parse import parse_qs, urlparse

import pandas as pd
import pytest
import test_browser as B

from collector_model.projects import Store, project_zip, session


def app_page_titles():
    """The titles of app.py's pages in workflow order (its KNOWN_PAGES literal, read without running it)."""
    tree = ast.parse((B.ROOT / "app.py").read_text(encoding="utf-8"))
    [node] = [n for n in tree.body if isinstance(n, ast.AnnAssign | ast.Assign)
              and getattr(n.targets[0] if isinstance(n, ast.Assign) else n.target, "id", None) == "KNOWN_PAGES"]
    return [title for title, _icon in ast.literal_eval(node.value).values()]

pytestmark = pytest.mark.browser
sync_api, browser = B.sync_api, B.browser  # the browser test's fixtures: Debian's Chromium, skipped without it


def new_tab(browser, url):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    context.set_default_timeout(B.ELEMENT_TIMEOUT_MS)
    context.route(re.compile(r"^(?!https?://127\.0\.0\.1[:/])[a-z]+://"), lambda route: route.abort())
    tab = context.new_page()
    tab.goto(url, wait_until="domcontentloaded")
    return context, tab


def field_in_use(tab, name):
    """Wait until the sidebar and the Data page say that ``name`` is the field table in use."""
    tab.get_by_test_id("stSidebar").get_by_test_id("stCaptionContainer").filter(
        has_text=f"Field condition summaries: {name}").wait_for()
    B.wait_idle(tab)


def test_upload_survives_reload_and_server_restart(browser, tmp_path):
    db = f"sqlite:///{tmp_path / 'projects.sqlite'}"
    log, port = tmp_path / "server.log", B.free_port()
    field = pd.read_csv(B.ROOT / "data" / "field_tests.csv")
    field.loc[field["field"] == "B", "fuel_rate_kg_per_h"] *= 0.9
    upload = tmp_path / "field_b_scaled.csv"
    field.to_csv(upload, index=False)
    expected = B.expected_metrics(upload.read_bytes(), upload.name)

    proc, url = B.start_server(log, port, {"COLLECTOR_DB_URL": db})
    try:
        context, tab = new_tab(browser, f"{url}/data")  # a page's own URL
        tab.locator("h1", has_text="Data").wait_for()
        uploader = tab.locator(".st-key-upload_field input[type=file]")
        uploader.wait_for(state="attached")
        B.wait_idle(tab)
        uploader.set_input_files(upload)
        tab.get_by_test_id("stAlertContentSuccess").filter(has_text=f"{upload.name} is in use").wait_for()
        tab.wait_for_url(re.compile(r"[?&]project="))
        link = tab.url
        [project_id] = parse_qs(urlparse(link).query)["project"]

        tab.reload(wait_until="domcontentloaded")
        field_in_use(tab, upload.name)  # after the reload the upload is still the field table in use
        tab.get_by_text(f"In use: {upload.name}").first.wait_for()
        B.open_page(tab, "Validation")
        link = tab.url  # the Validation page's own address with the project
        assert urlparse(link).path == "/validation"
        assert parse_qs(urlparse(link).query)["project"] == [project_id], "the page switch keeps the project link"
        context.close()
    finally:
        B.stop(proc)

    saved = Store(db).load(project_id).state["calibration"]["json"]
    proc, url = B.start_server(log, port, {"COLLECTOR_DB_URL": db})  # a restart, same address
    try:
        context, tab = new_tab(browser, link)
        tab.locator("h1", has_text="Validation").wait_for()
        field_in_use(tab, upload.name)
        tab.wait_for_function(f"document.querySelectorAll('[data-testid=\"stMetric\"]').length >= {len(expected)}")
        assert B.shown_metrics(tab) == expected
        B.open_page(tab, "Calibration")
        tab.get_by_test_id("stExpander").filter(has_text="Calibration JSON").click()
        shown = tab.get_by_test_id("stCode").inner_text()
        assert re.sub(r"\s", "", shown) == re.sub(r"\s", "", saved), "the calibration is the one saved"
        context.close()
    finally:
        B.stop(proc)


def set_override(tab, name, value):
    """Type a value into the Efficiencies page's override form and apply it."""
    box = tab.locator(f"[class*='st-key-override_{name}_'] input")
    box.fill(str(value))
    box.press("Tab")
    tab.get_by_role("button", name="Apply overrides").click()


def test_two_tabs_on_one_project_keep_both_changes(browser, tmp_path):
    """Tab A overrides eta_h; tab B, opened on the same version, then overrides eta_v: B's save is merged on
    top of A's, B's form shows A's eta_h, and both are stored."""
    db = f"sqlite:///{tmp_path / 'projects.sqlite'}"
    project_id = session.create(Store(db), "shared", session.workspace_from_files()).id
    proc, url = B.start_server(tmp_path / "server.log", B.free_port(), {"COLLECTOR_DB_URL": db})
    try:
        tabs = []
        for _ in range(2):  # one after the other: both open version 1
            tabs.append(new_tab(browser, f"{url}/efficiencies?project={project_id}"))
            tabs[-1][0].set_default_timeout(3 * B.ELEMENT_TIMEOUT_MS)  # the page's first run computes every figure
            tabs[-1][1].locator("[class*='st-key-override_hydraulic_efficiency_'] input").wait_for()
            B.wait_idle(tabs[-1][1])
        (_, a), (_, b) = tabs
        set_override(a, "hydraulic_efficiency", 0.76)
        a.get_by_text("Overrides applied: hydraulic_efficiency").wait_for()
        set_override(b, "pump_volumetric_efficiency", 0.9)
        b.get_by_text("Saved as version 3, together with what was saved elsewhere").wait_for()
        B.wait_idle(b)
        assert float(b.locator("[class*='st-key-override_hydraulic_efficiency_'] input").input_value()) == 0.76
        assert b.get_by_test_id("stException").count() == 0
        for context, _ in tabs:
            context.close()
    finally:
        B.stop(proc)
    _, ws = session.open_project(Store(db), project_id)
    cal = ws.workbench.calibration
    assert (cal.hydraulic_efficiency, cal.pump_volumetric_efficiency) == (0.76, 0.9)
    assert set(cal.overridden) == {"hydraulic_efficiency", "pump_volumetric_efficiency"}


def test_a_sidebar_import_then_every_page_leaves_one_new_project_and_the_session_on_it(browser, tmp_path):
    """The zip import runs once however many reruns and page switches follow, and the session stays on the
    project it made (the page links of the earlier address included)."""
    db = f"sqlite:///{tmp_path / 'projects.sqlite'}"
    store = Store(db)
    earlier = session.create(store, "earlier", session.workspace_from_files())
    source = session.create(store, "to move", session.workspace_from_files())
    zipped = tmp_path / "moved.zip"
    zipped.write_bytes(project_zip.export_zip(store.load(source.id), store.history(source.id)))
    titles = app_page_titles()
    proc, url = B.start_server(tmp_path / "server.log", B.free_port(), {"COLLECTOR_DB_URL": db})
    try:
        context, tab = new_tab(browser, f"{url}/?project={earlier.id}")  # the Data page's address
        tab.locator("h1", has_text="Data").wait_for()
        B.wait_idle(tab)
        tab.locator(".st-key-project_import input[type=file]").set_input_files(zipped)
        tab.get_by_text("Imported as a new project: 'to move'").first.wait_for()
        [imported] = [p.id for p in Store(db).list() if p.id not in (earlier.id, source.id)]
        B.wait_idle(tab)
        tab.wait_for_url(re.compile(rf"[?&]project={re.escape(imported)}"))
        for title in titles:
            B.open_page(tab, title)
            assert parse_qs(urlparse(tab.url).query)["project"] == [imported], f"{title}: the session left the import"
        context.close()
    finally:
        B.stop(proc)
    assert len(Store(db).list()) == 3

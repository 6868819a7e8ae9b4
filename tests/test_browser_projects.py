"""Projects end to end in headless Chromium: an upload survives a reload, and a server restart, by the project's link.

The server runs on its own SQLite file; the browser opens a page by its own URL (``/data``),
uploads a field table through the real file uploader, reloads, then the server is stopped and
started again and a fresh browser context opens the link the address bar showed.
"""

from __future__ import annotations

import re
from urllib.parse import parse_qs, urlparse

import pandas as pd
import pytest
import test_browser as B

from collector_model.projects import Store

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

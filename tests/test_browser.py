"""End-to-end test of the dashboard in a real headless Chromium (Playwright) against a real Streamlit server.

The module starts ``streamlit run app.py`` on a free local port, drives Debian's ``/usr/bin/chromium``
(never a browser downloaded by Playwright), uploads a modified field table through the real file
uploader, reads the Validation page's metrics and downloads a map CSV and a server-rendered PNG
from the Maps page. Without Chromium (or Playwright) the test is skipped, except under ``CI=true``,
where that is a failure.
"""

from __future__ import annotations

import io
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pandas as pd
import pytest

from collector_model.identify.calibration import Calibration
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import state as workbench

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]
HEALTH_TIMEOUT_S = 60
#: Default wait for an element [ms]: a page run (calibration, 101 x 101 maps) takes a second or two.
ELEMENT_TIMEOUT_MS = 30_000
#: Server-side PNG rendering (kaleido starts its own Chromium on first use).
PNG_TIMEOUT_MS = 60_000
#: Field whose fuel rate the uploaded table scales, and by how much.
SCALED_FIELD, FUEL_SCALE = "A", 1.15
MAP_COLUMNS = {"engine_speed_rpm", "displacement_pct", "travel_speed_m_per_s", "pump_flow_l_per_min",
               "hydraulic_power_kw", "driving_power_kw", "engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh",
               "load_factor", "feasible", "system"}
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: How long after an upload's run has started a second file is given [s]: while the first one is applied and
#: its message shown (without the fix, 0.3 to 1.5 s lost the second file).
INTO_THE_RUN_S = 0.3


def unavailable(reason):
    """Skip locally; fail under CI=true, where the browser test must run."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI=true: the browser test must not be skipped)")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def sync_api():
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        unavailable(f"{CHROMIUM} not found (apt-get install chromium)")
    try:
        from playwright import sync_api
    except ImportError:
        unavailable("the playwright Python package is not installed (pip install -r requirements-dev.txt)")
    return sync_api


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def log_tail(path, lines=40):
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def stop(proc):
    """Terminate the server and everything it started (kaleido's browser) by its process group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        except ProcessLookupError:
            pass
    try:  # children left behind in the group once the server itself has exited
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def start_server(log, port=None, env=None):
    """``(process, base URL)`` of ``streamlit run app.py`` on a local port, once it answers its health check."""
    port = port or free_port()
    env = {**os.environ, "BROWSER_PATH": CHROMIUM, "PYTHONUNBUFFERED": "1", **(env or {})}
    cmd = [sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true", "--server.port", str(port),
           "--server.address", "127.0.0.1", "--server.fileWatcherType", "none", "--browser.gatherUsageStats", "false"]
    with open(log, "ab") as out:
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + HEALTH_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                pytest.fail(f"streamlit exited with status {proc.returncode}:\n{log_tail(log)}")
            try:
                with urllib.request.urlopen(f"{url}/_stcore/health", timeout=2) as response:
                    if response.read().decode().strip() == "ok":
                        return proc, url
            except (urllib.error.URLError, OSError):
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"no 'ok' from {url}/_stcore/health within {HEALTH_TIMEOUT_S} s:\n{log_tail(log)}")
            time.sleep(0.25)
    except BaseException:
        stop(proc)
        raise


@pytest.fixture(scope="module")
def server(sync_api, tmp_path_factory):
    """Base URL of a Streamlit server running app.py, stopped at the end of the module."""
    proc, url = start_server(tmp_path_factory.mktemp("streamlit") / "server.log")
    try:
        yield url
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def browser(sync_api):
    with sync_api.sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS, timeout=ELEMENT_TIMEOUT_MS)
        try:
            yield chromium
        finally:
            chromium.close()


@pytest.fixture
def page(browser, server):
    """A fresh browser context on the app; requests to anything but 127.0.0.1 are refused."""
    context = browser.new_context(accept_downloads=True, viewport={"width": 1400, "height": 1000})
    context.set_default_timeout(ELEMENT_TIMEOUT_MS)
    context.set_default_navigation_timeout(ELEMENT_TIMEOUT_MS)
    external = []

    def refuse(route):
        external.append(route.request.url)
        route.abort()

    context.route(re.compile(r"^(?!https?://127\.0\.0\.1[:/])[a-z]+://"), refuse)
    tab = context.new_page()
    errors = []
    tab.on("pageerror", lambda exc: errors.append(str(exc)))
    tab.goto(server, wait_until="domcontentloaded")
    try:
        yield tab
        assert not errors, f"uncaught errors in the page: {errors}"
    finally:
        if external:
            print("refused non-local requests:", *external, sep="\n  ")
        context.close()


# ---------------------------------------------------------------------------------------------
# Page helpers
# ---------------------------------------------------------------------------------------------


def wait_idle(page):
    """Wait until the script run has finished and no element is left stale from an earlier run."""
    page.wait_for_function(
        """() => {
            const app = document.querySelector('[data-testid="stApp"]');
            return app && app.dataset.testScriptState === 'notRunning' && app.dataset.testConnectionState === 'CONNECTED'
                && !document.querySelector('[data-stale="true"]');
        }""",
        timeout=ELEMENT_TIMEOUT_MS,
    )


def open_page(page, title):
    """Go to a page by its title through the sidebar navigation (same session), wait for its run to finish."""
    page.get_by_test_id("stSidebarNav").get_by_role("link", name=title, exact=True).click()
    page.locator("h1", has_text=re.compile(rf"^\s*{re.escape(title)}\s*$")).wait_for()
    wait_idle(page)
    assert page.get_by_test_id("stException").count() == 0, page.get_by_test_id("stException").first.inner_text()


def shown_metrics(page):
    """The Validation page's metrics, label -> value text."""
    metrics = page.get_by_test_id("stMetric")
    metrics.first.wait_for()
    wait_idle(page)
    shown = {}
    for i in range(metrics.count()):
        metric = metrics.nth(i)
        shown[metric.get_by_test_id("stMetricLabel").inner_text().strip()] = \
            metric.get_by_test_id("stMetricValue").inner_text().strip()
    return shown


def expected_metrics(data, name):
    """Metric texts the Validation page should show for a field table, computed in-process as the page does."""
    wb = workbench.apply_upload(workbench.initial_workbench(), "field", data, name)
    result = AW.validation_result(Calibration.from_json(wb.calibration_json), wb.datasets.field)
    expected = {}
    for row in AW.metrics_table(result).itertuples():
        name = row.quantity.split(" [")[0]  # the page leaves the unit to the help text
        expected[f"{name}: R²"] = f"{row.r2:.3f}"
        expected[f"{name}: MAPE"] = f"{row.mape_pct:.2f} %"
    return expected


def number(text):
    match = re.fullmatch(r"(-?\d+(?:\.\d+)?)(?: %)?", text)
    assert match, f"not a number: {text!r}"
    return float(match.group(1))


def download(page, container_key, label, timeout=ELEMENT_TIMEOUT_MS):
    """Click a download button (found by its widget key and label) and return (file name, bytes)."""
    button = page.locator(f".st-key-{container_key}").get_by_role("button", name=label)
    button.wait_for()
    with page.expect_download(timeout=timeout) as info:
        button.click()
    done = info.value
    assert done.failure() is None, done.failure()
    return done.suggested_filename, Path(done.path()).read_bytes()


# ---------------------------------------------------------------------------------------------
# The test
# ---------------------------------------------------------------------------------------------


def test_upload_validate_and_download_map(page, tmp_path):
    # The app opens on the Data page, rendered through app.py (sidebar status included).
    uploader = page.locator(".st-key-upload_field input[type=file]")
    uploader.wait_for(state="attached")
    wait_idle(page)
    assert page.get_by_test_id("stSidebar").get_by_text("Data in use").is_visible()

    open_page(page, "Validation")
    default = shown_metrics(page)
    assert len(default) >= 8
    assert all(number(v) >= 0 for v in default.values()), default

    # Two field tables uploaded in quick succession through the real file uploader, the second while the
    # first one's run is recalibrating: the study's table, then one with one field's fuel rate scaled. The
    # last file wins and the page names it (the message the first run leaves must not move the uploader:
    # the browser would make it anew and lose the second file).
    first = tmp_path / "field_tests_as_published.csv"
    first.write_bytes((ROOT / "data" / "field_tests.csv").read_bytes())
    field = pd.read_csv(first)
    assert (field["field"] == SCALED_FIELD).any()
    field.loc[field["field"] == SCALED_FIELD, "fuel_rate_kg_per_h"] *= FUEL_SCALE
    upload = tmp_path / "field_tests_fuel_a_scaled.csv"
    field.to_csv(upload, index=False)
    assert expected_metrics(first.read_bytes(), first.name) != expected_metrics(upload.read_bytes(), upload.name)

    open_page(page, "Data")
    uploader.wait_for(state="attached")
    uploader.set_input_files(first)
    page.wait_for_function("() => document.querySelector('[data-testid=\"stApp\"]').dataset.testScriptState === 'running'")
    time.sleep(INTO_THE_RUN_S)
    uploader.set_input_files(upload)
    page.get_by_test_id("stAlertContentSuccess").filter(has_text=f"{upload.name} is in use").wait_for()
    wait_idle(page)
    page.get_by_test_id("stSidebar").get_by_test_id("stCaptionContainer").filter(
        has_text=f"Field condition summaries: {upload.name}").wait_for()
    assert page.get_by_test_id("stAlertContentError").count() == 0
    assert page.get_by_text(first.name).count() == 0, "the first file is named nowhere once the second is in use"

    open_page(page, "Validation")
    after = shown_metrics(page)
    assert after.keys() == default.keys()
    assert after != default, "the upload did not change the validation"
    for label, text in after.items():
        value = number(text)
        if label.endswith("R²"):
            assert 0.0 <= value <= 1.0, (label, text)
        else:
            assert 0.0 < value < 100.0, (label, text)
    fuel_r2 = next(label for label in after if label.startswith("Fuel rate") and label.endswith("R²"))
    assert number(after[fuel_r2]) < number(default[fuel_r2]), "scaling one field's fuel should worsen the fuel fit"
    assert after == expected_metrics(upload.read_bytes(), upload.name), "the page shows the model's numbers for the upload"

    # Maps: the grid CSV and the server-rendered PNG of the map.
    open_page(page, "Maps")
    name, data = download(page, "csv_map_grid", "Download map grid, both systems (CSV)")
    assert name.endswith(".csv")
    grid = pd.read_csv(io.BytesIO(data), comment="#")  # provenance lines first
    assert data.startswith(b"# data: ") and MAP_COLUMNS <= set(grid.columns), sorted(MAP_COLUMNS - set(grid.columns))
    resolution = int(re.search(r"(\d+)x\1", name).group(1))
    assert len(grid) == 2 * resolution**2
    assert set(grid["system"]) == {"full system", "driving only"}
    assert grid["engine_speed_rpm"].between(1000, 3500).all()
    assert grid.loc[grid["feasible"].astype(str).str.lower() == "true", "fuel_rate_kg_per_h"].gt(0).all()

    name, png = download(page, "png_map", "Download PNG", timeout=PNG_TIMEOUT_MS)
    assert name.endswith(".png")
    assert png[:8] == PNG_SIGNATURE
    assert len(png) > 10_000
    width, height = struct.unpack(">II", png[16:24])  # IHDR
    assert width >= 1000 and height >= 500, (width, height)


def test_logger_export_units_read_and_mpa_as_bar_warned(page, tmp_path):
    """The logger export through the real uploader: units from the headers, the report, and a suspected unit settled."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from logger_table import logger_export

    uploader = page.locator(".st-key-upload_field input[type=file]")
    uploader.wait_for(state="attached")
    wait_idle(page)
    bare = tmp_path / "logger_pressure_without_unit.csv"
    bare.write_bytes(logger_export(pressure="Pressure"))
    uploader.set_input_files(bare)
    # held staged with the evidence until the engineer settles the unit in one click
    page.get_by_test_id("stAlertContentWarning").filter(has_text="pump_pressure_bar looks like MPa").first.wait_for()
    wait_idle(page)
    page.get_by_role("button", name="Read pump pressure as MPa").click()
    page.get_by_test_id("stAlertContentSuccess").filter(has_text=f"{bare.name} is in use").wait_for()
    wait_idle(page)
    assert page.get_by_text("is read in MPa by your choice").count() >= 1

    good = tmp_path / "logger.csv"
    good.write_bytes(logger_export())
    uploader.set_input_files(good)
    page.get_by_test_id("stAlertContentSuccess").filter(has_text=f"{good.name} is in use").wait_for()
    wait_idle(page)
    assert page.get_by_text("What this upload did").count() >= 1
    assert page.get_by_test_id("stAlertContentWarning").filter(has_text="looks like MPa").count() == 0
    assert page.get_by_test_id("stAlertContentError").count() == 0


#: A file name and a header cell that would make an image, a link, bold text and a formula if rendered.
HOSTILE_NAME = "<img src=x onerror=alert(1)>**b**[l](http://example.invalid)$x^2$.csv"
HOSTILE_NAME_PLAIN = "<img src=x onerror=alert(1)>**b**[l](example.invalid)$x^2$ <b>n.csv"  # no '/': shown whole
HOSTILE_HEADER = "<b>x</b> [h](http://example.invalid) $y^2$ <img src=x>"
#: Elements user text would have made, anywhere in the document (main area, sidebar, messages, figures).
MARKUP_FROM_USER_TEXT = """() => {
    const found = [];
    document.querySelectorAll('img').forEach(e => { if (e.getAttribute('src') === 'x') found.push('img'); });
    document.querySelectorAll('a').forEach(e => {
        const href = e.getAttribute('href') || e.getAttribute('xlink:href') || '';
        if (href.includes('example.invalid')) found.push('a ' + href);
    });
    document.querySelectorAll('b, strong').forEach(e => {
        if (['x', 'n', 'b'].includes(e.textContent.trim())) found.push('bold ' + e.textContent);
    });
    document.querySelectorAll('tspan').forEach(e => {
        if ((e.getAttribute('style') || '').includes('bold') && ['x', 'n'].includes(e.textContent.trim())) found.push('tspan');
    });
    document.querySelectorAll('.katex annotation, .katex-mathml').forEach(e => {
        if (/[xy]\\^2/.test(e.textContent)) found.push('katex ' + e.textContent);
    });
    return found;
}"""


def shown_text(locator):
    """A locator's visible text without the invisible word joiners that keep URLs from becoming links."""
    return locator.inner_text().replace("\u2060", "")


def test_hostile_file_names_and_headers_are_shown_as_text(page):
    """A hostile file name and header through the real uploader: refused or taken, always shown literally."""
    dialogs = []
    page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    uploader = page.locator(".st-key-upload_field input[type=file]")
    uploader.wait_for(state="attached")
    wait_idle(page)
    field = (ROOT / "data" / "field_tests.csv").read_text()
    header, *rows = field.strip().splitlines()

    # Taken: the study's table with one more column, under a hostile name.
    uploader.set_input_files(files=[{"name": HOSTILE_NAME_PLAIN, "mimeType": "text/csv",
                                     "buffer": "\n".join([f"{header},{HOSTILE_HEADER}", *(f"{r},1" for r in rows)]).encode()}])
    page.get_by_test_id("stAlertContentSuccess").filter(has_text=f"{HOSTILE_NAME_PLAIN} is in use").wait_for()
    wait_idle(page)
    sidebar = page.get_by_test_id("stSidebar")
    sidebar.get_by_test_id("stCaptionContainer").filter(has_text=f"Field condition summaries: {HOSTILE_NAME_PLAIN}").wait_for()
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []

    # Refused: the header in place of the engine speed column, under the other hostile name; the table taken stays.
    uploader.set_input_files(files=[{"name": HOSTILE_NAME, "mimeType": "text/csv",
                                     "buffer": field.replace("engine_speed_rpm", HOSTILE_HEADER, 1).encode()}])
    error = page.get_by_test_id("stAlertContentError").filter(has_text="missing required column")
    error.wait_for()
    wait_idle(page)
    assert HOSTILE_HEADER in shown_text(error)
    assert "$x^2$.csv" in shown_text(error)
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []

    # Refused unread: a machine specification over its budget, under a hostile name.
    page.get_by_role("tab", name="Machine specification").click()
    page.locator(".st-key-upload_machine input[type=file]").set_input_files(
        files=[{"name": HOSTILE_NAME_PLAIN.replace(".csv", ".toml"), "mimeType": "application/toml",
                "buffer": b"#" * 1_000_001}])
    error = page.get_by_test_id("stAlertContentError").filter(has_text="1,000,001 bytes")
    error.wait_for()
    wait_idle(page)
    assert HOSTILE_NAME_PLAIN.replace(".csv", ".toml") in shown_text(error)
    assert "more than the 1,000,000 bytes" in shown_text(error)
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []
    sidebar.get_by_test_id("stCaptionContainer").filter(has_text=f"Field condition summaries: {HOSTILE_NAME_PLAIN}").wait_for()

    # Figures name the datasets in their captions: the name is text there too.
    open_page(page, "Validation")
    page.locator(".js-plotly-plot").first.wait_for()
    captions = page.locator(".js-plotly-plot .gtitle").all_text_contents()
    # captions wrap onto lines (SVG tspans, whose text runs together where a space broke the line)
    assert any("".join(HOSTILE_NAME_PLAIN.split()) in "".join(c.split()) for c in captions), captions
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []

    # A scenario named so in a TOML upload: its download button and the message saying it was added are text.
    open_page(page, "Scenarios")
    page.locator(".st-key-upload_scenario input[type=file]").set_input_files(
        files=[{"name": "s.toml", "mimeType": "application/toml", "buffer": f'name = "{HOSTILE_NAME_PLAIN}"\n'.encode()}])
    page.get_by_test_id("stAlertContentSuccess").filter(has_text="added from s.toml").wait_for()
    wait_idle(page)
    assert page.get_by_test_id("stDownloadButton").filter(has_text=HOSTILE_NAME_PLAIN).count() == 1
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []

    # A project named so: the sidebar and the message saying it was created show the name as text.
    sidebar.get_by_text("Manage projects").click()
    sidebar.locator(".st-key-project_new_name input").fill(HOSTILE_NAME_PLAIN)
    sidebar.locator(".st-key-project_create button").click()
    page.get_by_test_id("stAlertContentSuccess").filter(has_text="created on the embedded dataset").wait_for()
    wait_idle(page)
    assert HOSTILE_NAME_PLAIN in shown_text(sidebar)
    assert page.evaluate(MARKUP_FROM_USER_TEXT) == []
    assert dialogs == []


def test_logs_channel_figure_is_laid_out_once(page):
    """Its margins hold its labels and legend as drawn: plotly widened none, so it drew the figure only once."""
    open_page(page, "Logs")
    chart = page.get_by_test_id("stPlotlyChart").filter(has_text="steady window(s)").first
    chart.locator(".main-svg").first.wait_for()
    reserved, drawn = chart.locator(".js-plotly-plot").evaluate(
        "gd => [gd._fullLayout.margin, gd._fullLayout._size].map(m => [m.l, m.r, m.t, m.b].map(Math.round))")
    assert drawn == reserved



def test_the_landing_page_loads_the_charts_code_and_leaves_no_chart(page):
    """The Data page shows no chart; the script the app sends first in the sidebar
    (``pages._chart_scripts.PRELOAD_JS``) has the browser import plotly's chunk there all the same, and plotly draw
    its small figure off screen once, then remove it."""
    page.wait_for_function("() => window.Plotly && window.chartCodeWarmed === true", timeout=ELEMENT_TIMEOUT_MS)
    wait_idle(page)
    assert page.evaluate("() => document.querySelectorAll('.js-plotly-plot, [data-testid=\"stPlotlyChart\"]').length") == 0
    # and the element holding the scripts, first in the sidebar, takes no room there
    assert page.evaluate("""() => getComputedStyle(document.querySelector('[data-testid="stSidebarUserContent"]')
        .querySelector('[data-testid="stHtml"]').closest('[data-testid="stElementContainer"]')).display""") == "none"


#: Counts, per chart, the images its heat maps were drawn into (each full draw of a figure sets them afresh; an
#: attribute filter would miss them: plotly sets ``xlink:href``, of a namespace).
COUNT_HEATMAP_DRAWS_JS = """
window.heatmapDraws = new Map();
new MutationObserver(records => records.forEach(r => {
  const gd = r.attributeName === 'href' && r.target.closest && r.target.closest('.hm') && r.target.closest('.js-plotly-plot');
  if (gd) window.heatmapDraws.set(gd, (window.heatmapDraws.get(gd) || 0) + 1);
})).observe(document, {subtree: true, attributes: true});
"""


def test_each_chart_is_drawn_once_a_visit(browser, server):
    """Streamlit draws a chart hidden at plotly's automatic width before the width it measured; the app has plotly
    draw an empty figure instead, so on a return to the Maps page every heat map is drawn once, and no late draw
    follows."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    try:
        page = context.new_page()
        page.add_init_script(COUNT_HEATMAP_DRAWS_JS)
        page.goto(f"{server.rstrip('/')}/maps", wait_until="domcontentloaded")
        page.locator(".hm image").first.wait_for(timeout=60_000)
        wait_idle(page)
        open_page(page, "Data")
        page.evaluate("() => window.heatmapDraws.clear()")
        open_page(page, "Maps")
        chart = page.get_by_test_id("stPlotlyChart").first
        chart.locator(".hm image").first.wait_for()
        time.sleep(2.0)  # past the wait of a chart whose width never came (1.5 s), which would draw it a second time
        heatmaps, draws = chart.locator(".js-plotly-plot").evaluate(
            "gd => [gd.querySelectorAll('.hm image').length, window.heatmapDraws.get(gd)]")
    finally:
        context.close()
    assert heatmaps >= 2 and draws == heatmaps

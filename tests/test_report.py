"""The engineer's report: one self-contained HTML page (and its PDF) of a project, from the command line.

A project with hostile names (its name, its field file's name, a field label, a scenario) is reported with
``report --project ID --out report.html --pdf``; the page is opened in Debian's Chromium with every request
not to a file:, data: or about: address recorded and refused, the PDF is read back with pypdf.
"""

from __future__ import annotations

import hashlib
import html
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import test_browser as B
from markupsafe import escape

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.inputs.spec import DATA_DIR
from collector_model.model.simulation import Scenario
from collector_model.projects import Store, default_url, session
from collector_model.report import SECTIONS, PdfUnavailable, html_to_pdf
from collector_model.report import sections as RS
from collector_model.report.content import MAX_FIGURE_POINTS, table, thinned
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import state as workbench

sync_api, browser = B.sync_api, B.browser  # Debian's Chromium through Playwright, skipped without it

SECOND = Path(__file__).resolve().parent.parent / "data" / "examples" / "second_machine"
#: Names that are markup in HTML, Markdown, KaTeX and Plotly's HTML subset; the image would be an outside request.
HOSTILE_NAME = '<script>alert(1)</script> **b** $x$ <img src="http://evil.example/x.png">'
HOSTILE_FILE = "<img src=x onerror=alert(3)> **b** $x$.csv"
HOSTILE_FIELD = "<i>A</i>"
HOSTILE_SCENARIO = "<script>alert(2)</script> $y$"
#: Longest the page may take to load and draw [ms]: parsing plotly.js (4.8 MB) takes most of it, on a busy machine long.
LOAD_TIMEOUT_MS = 120_000
#: Sections of a report of the study's machine with reproduction claims, in order.
EXPECTED = list(SECTIONS)
#: The article's validation over the 36 field conditions: quantity -> (R2, MAPE %).
PUBLISHED = {"Hydraulic power [kW]": (0.935, 2.69), "Driving power [kW]": (0.981, 4.18),
             "Engine power [kW]": (0.961, 2.38), "Fuel rate [kg/h]": (0.975, 1.79)}


#: The article's findings as a reproduction reports them (``ReproductionReport.to_frame()``), one of them hostile.
CLAIMS = pd.DataFrame({"key": ["fuel_r2", "optimum_speed"], "section": ["3.2.2", "3.3"],
                       "statement": ["fuel R2 0.975", "<b>optimum</b> at low speed"], "published": [0.975, 1700.0],
                       "computed": [0.978, 1750.0], "tolerance": [0.01, 20.0], "unit": ["-", "rpm"],
                       "verdict": ["holds", "does not hold"], "reason": ["", "50 rpm off"]})


def hostile_field_csv():
    field = (DATA_DIR / "field_tests.csv").read_text(encoding="utf-8")
    return re.sub(r"^A,", f"{HOSTILE_FIELD},", field, flags=re.MULTILINE).encode("utf-8")


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    """``(html path, pdf path)`` of ``report --project ID --claims C.csv --pdf`` on a project of hostile names."""
    ws = session.workspace_from_files({"field": (HOSTILE_FILE, hostile_field_csv())})
    ws = type(ws)(ws.workbench, (Scenario(), Scenario(name=HOSTILE_SCENARIO, pump_flow_scale=0.8)), ws.uploads)
    project = session.create(Store(default_url()), HOSTILE_NAME, ws)
    folder = tmp_path_factory.mktemp("report")
    html, pdf, claims = folder / "report.html", folder / "report.pdf", folder / "claims.csv"
    CLAIMS.to_csv(claims, index=False)
    assert main(["report", "--project", project.id, "--claims", str(claims), "--out", str(html), "--pdf", str(pdf)]) == 0
    return html, pdf


def _cells(text, caption):
    """Rows (lists of cell texts) of the table with ``caption`` in a report's HTML."""
    body = text.split(f"<caption>{caption}</caption>", 1)[1].split("</tbody>", 1)[0].replace("<wbr>", "")
    return [re.findall(r"<td[^>]*>(.*?)</td>", row) for row in re.findall(r"<tr>(.*?)</tr>", body, flags=re.S)][1:]


def test_the_project_report_is_one_self_contained_page(reported):
    text = reported[0].read_text(encoding="utf-8").replace("<wbr>", "")  # line-break opportunities in table cells
    assert re.findall(r'<section id="(\w+)"', text) == EXPECTED
    assert text.count("<script>") == 1 + text.count('class="plotly-graph-div"')  # plotly.js once, then one per figure
    assert not re.search(r"<(script|link|img|iframe)[^>]+(src|href)=", text)  # nothing loaded from anywhere
    for raw in (HOSTILE_NAME, HOSTILE_FILE, HOSTILE_SCENARIO, "<i>A</i>"):
        assert raw not in text  # escaped everywhere: in the page and in the figures' JSON
    assert "&lt;script&gt;alert(1)&lt;/script&gt; **b** $x$" in text
    assert 3e6 < len(text.encode("utf-8")) < 8e6  # plotly.js (4.8 MB) and summarised figures
    digests = {row[1]: row[-1] for row in _cells(text, "Files in use, with their SHA-256 digests")}
    assert digests[str(escape(HOSTILE_FILE))] == hashlib.sha256(hostile_field_csv()).hexdigest()
    assert digests["data/hydraulic_tests.csv"] == hashlib.sha256((DATA_DIR / "hydraulic_tests.csv").read_bytes()).hexdigest()
    assert "1 holds, 1 does not hold of 2." in text and "&lt;b&gt;optimum&lt;/b&gt; at low speed" in text


def test_the_study_report_reproduces_the_article_validation(reported):
    rows = _cells(reported[0].read_text(encoding="utf-8"), "Metrics beside the article&#39;s published R2 and MAPE "
                                                           "(the study&#39;s machine)")
    assert len(rows) == 4
    for quantity, n, r2, _cod, mape, *_rest, article_r2, article_mape in rows:
        assert n == "36" and (float(article_r2), float(article_mape)) == PUBLISHED[quantity]
        assert float(r2) == pytest.approx(PUBLISHED[quantity][0], abs=0.005)  # within rounding of the published R2
        assert float(mape) == pytest.approx(PUBLISHED[quantity][1], abs=0.5)


@pytest.mark.browser
def test_the_report_in_chromium_draws_every_figure_offline(reported, browser):
    outside, dialogs = [], []
    page = browser.new_page()
    try:
        def route(r):
            if r.request.url.split(":", 1)[0] in ("file", "data", "about"):
                r.continue_()
            else:
                outside.append(r.request.url)
                r.abort()

        page.route("**/*", route)
        page.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
        page.goto(reported[0].as_uri(), wait_until="load", timeout=LOAD_TIMEOUT_MS)
        page.wait_for_function("Array.from(document.querySelectorAll('.plotly-graph-div'))"
                               ".every(d => d.querySelector('svg.main-svg'))", timeout=LOAD_TIMEOUT_MS)
        sections = page.eval_on_selector_all("section[data-section]", "s => s.map(e => [e.id, e.querySelector('h2').innerText])")
        assert sections == [[k, SECTIONS[k]] for k in EXPECTED]
        figures = page.eval_on_selector_all(".figure", "fs => fs.map(f => !!f.querySelector('.plotly-graph-div svg.main-svg'))")
        assert len(figures) >= 10 and all(figures)
        assert page.inner_text("h1") == HOSTILE_NAME
        svg_text = page.eval_on_selector_all("svg text", "ts => ts.map(t => t.textContent)")
        assert f"Field {HOSTILE_FIELD}" in svg_text  # a field label in a legend: literal text
        assert HOSTILE_FILE in page.inner_text("#machine") and HOSTILE_SCENARIO in page.inner_text("#scenarios")
    finally:
        page.close()
    assert outside == [] and dialogs == []


def test_the_pdf_has_the_same_sections(reported):
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(reported[1])
    [title, headings] = reader.outline  # the PDF's bookmarks: the report's title, its sections below
    # (a bookmark drops the space where its heading wraps)
    assert title.title.replace(" ", "") == HOSTILE_NAME.replace(" ", "")
    assert [h.title for h in headings] == [SECTIONS[k] for k in EXPECTED]
    first = reader.get_destination_page_number(headings[EXPECTED.index("validation")])
    text = " ".join(reader.pages[i].extract_text() for i in (first, first + 1))
    assert "Validation on 36 field conditions" in text  # the figure's own title: drawn before printing
    assert HOSTILE_NAME in " ".join(reader.pages[0].extract_text().split()) and len(reader.pages) > 5


def test_the_report_of_another_machine_names_what_it_borrowed_and_its_own_ranges(reported, tmp_path, monkeypatch,
                                                                                  capsys):
    """The project's tables replaced by the second example machine's, but for the HST reference curve (the study's)."""
    monkeypatch.setenv("BROWSER_PATH", str(tmp_path / "no-browser"))  # the PDF cannot be printed: refused, HTML kept
    files = {"--field": "field_tests.csv", "--hydraulic": "hydraulic_tests.csv", "--no-load": "no_load_fuel.csv",
             "--engine-full-load": "engine_full_load.csv", "--machine": "machine_spec.toml"}
    out = tmp_path / "second.html"
    claims = reported[0].with_name("claims.csv")
    args = ["report", "--project", HOSTILE_NAME, *(a for o, f in files.items() for a in (o, str(SECOND / f))),
            "--claims", str(claims), "--monte-carlo", "0", "--out", str(out), "--pdf"]
    assert main(args) == 2
    assert "error: Printing the report to PDF" in capsys.readouterr().err
    text = html.unescape(re.sub(r"<[^>]+>", " ", out.read_text(encoding="utf-8").replace("<wbr>", "")))
    assert "Reproduction of the article" not in text and "article_r2" not in text  # the study's targets are not its
    assert "The article's published targets are left out" in text
    assert "Borrowed from the study: the study's HST reference efficiency curve, not this machine's" in text
    assert ("HST reference efficiency curve: reconstructed, not measured "
            "(data/hst_reference_efficiency_reconstructed.csv)") in text
    assert "maps over idle (1100 rpm) to maximum speed (3000 rpm)" in text
    assert "maximum-torque speed (1900 rpm, machine specification) to rated speed (2800 rpm" in text
    with pytest.raises(InputError, match="lacks verdict"):
        RS.reproduction_section(CLAIMS.drop(columns="verdict"))


def test_tables_and_scatter_plots_are_summarised():
    frame = pd.DataFrame({"x": np.arange(300_000, dtype=float), "ok": True})
    t = table(frame, "big")
    assert len(t.rows) == 60 and t.rows[1] == ("1", "yes") and "first 60 of 300,000 rows" in t.note
    thin = thinned(frame)
    assert len(thin) == MAX_FIGURE_POINTS and thin["x"].iloc[[0, -1]].tolist() == [0.0, 299_999.0]
    assert thinned(frame.iloc[:10]) is not None and len(thinned(frame.iloc[:10])) == 10


def test_cli_refuses_files_that_are_not_in_use_together(tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["report", "--machine", str(SECOND / "machine_spec.toml"), "--out", str(out)]) == 2
    assert "the files given are not in use together" in capsys.readouterr().err and not out.exists()


def test_sections_say_what_was_overridden_restored_and_designed(ds):
    wb = workbench.initial_workbench()
    big = pd.concat([ds.field] * 60, ignore_index=True)  # 2160 rows, the study's conditions repeated
    big.attrs = {}  # a table built in the dashboard: its source is the name it is given
    logged = workbench.apply_table(wb, "field", big, "log summary of 3 logs")
    machine = RS.machine_section(logged)
    files = {row[1]: row for row in machine.blocks[1].rows}
    assert files["log summary of 3 logs"][2].startswith("table as used")  # no file kept: the CSV of its values
    assert files["log summary of 3 logs"][-1] == hashlib.sha256(big.to_csv(index=False).encode()).hexdigest()
    assert any("2,160 rows, summarised here" in getattr(b, "text", "") for b in machine.blocks)
    assert RS.monte_carlo(wb, 1) == (None, "Monte Carlo bands not asked for.")
    assert "left out: 36 field rows x 100000 draws" in RS.monte_carlo(wb, 100_000)[1]

    changed = workbench.restore_calibration(workbench.set_overrides(wb, {"hydraulic_efficiency": 0.7}),
                                            wb.calibration_json, "<b>old</b>.json")
    changed = workbench.set_overrides(changed, {"sprocket_torque_nm": 800.0})
    bundle = AW.compute_maps(changed.calibration, AW.MapRequest(resolution=11), AW.field_envelope(changed))
    result = AW.validation_result(changed.calibration, changed.datasets.field)
    items = RS.warnings_section(changed, result, bundle, np.array([0.3, 0.4])).blocks[0].items
    assert "Overridden by hand (not identified from the data): sprocket_torque_nm." in items
    assert "The calibration was restored from <b>old</b>.json, not identified from these tables." in items

    profile = DW.profile_from_table(DW.example_profile_table())
    request = DW.design_request(Scenario(), {"hydraulics.flow_scale": (0.7, 1.1)}, profile, 10.0, 0.9)
    design = RS.design_section(wb, request).blocks
    assert design[0].text.startswith("Best design: hydraulics.flow_scale = ") and design[1].rows[0][0] == "hydraulics.flow_scale"
    empty = DW.design_request(Scenario(), {}, profile, 10.0, 0.9)
    assert "cannot be run: choose at least one decision variable" in RS.design_section(wb, empty).blocks[0].text


def test_no_browser_no_pdf(tmp_path):
    with pytest.raises(PdfUnavailable, match="did not print the report"):
        html_to_pdf("<p>x</p>", browser_path="/bin/false")
    with pytest.raises(PdfUnavailable, match="did not print the report"):
        html_to_pdf("<p>x</p>", browser_path=str(tmp_path / "missing"))


def test_the_calibration_page_offers_the_report(monkeypatch, tmp_path):
    from streamlit.testing.v1 import AppTest

    monkeypatch.setenv("BROWSER_PATH", str(tmp_path / "no-browser"))  # no browser here: the PDF button says why
    at = AppTest.from_file(str(Path(__file__).resolve().parent.parent / "app.py"), default_timeout=120)
    at.run()
    at.switch_page("pages/calibration.py").run()
    assert not at.exception
    buttons = {b.proto.label: b.proto for b in at.get("download_button")}
    assert not buttons["Download report (HTML)"].disabled
    assert buttons["Download report (PDF)"].disabled and "BROWSER_PATH" in buttons["Download report (PDF)"].help

"""What keeps the pages with charts quick in the browser: the charts' code loaded ahead while the first page is idle."""

from __future__ import annotations

import re

from test_app import new_app

from pages import _shared as S


def test_the_chart_code_preloaded_is_the_chunk_the_frontend_imports_for_a_chart():
    chunk = S.CHART_BUNDLE
    assert chunk is not None and chunk.stat().st_size > 1_000_000  # the whole of plotly.js
    entry = next(chunk.parent.glob("index.*.js")).read_text(encoding="utf-8")
    # Streamlit's entry script imports the chunk lazily, by the same name relative to its own folder
    assert re.search(r"import\(`\./" + re.escape(chunk.name) + "`\\)", entry)


def test_every_run_has_the_browser_load_the_chart_code_while_idle():
    at = new_app()  # the Data page, which shows no chart
    bodies = [e.proto.body for e in at.get("html") if e.proto.unsafe_allow_javascript]
    assert len(bodies) == 1 and f'"{S.CHART_BUNDLE.name}"' in bodies[0]
    assert "requestIdleCallback" in bodies[0] and "window.chartBundlePreloaded" in bodies[0]

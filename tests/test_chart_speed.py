"""What keeps the pages with charts quick: the charts' code loaded ahead while the first page is idle, secondary
analyses computed only once they are opened."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

from test_app import new_app, open_figures, open_page

from collector_model import plots
from collector_model.workbench import reproduction_workbench as RW
from pages import _chart_scripts as C
from pages import _shared as S
from pages import _studies as T


def test_the_chart_code_preloaded_is_the_chunk_the_frontend_imports_for_a_chart():
    chunk = C.CHART_BUNDLE
    assert chunk is not None and chunk.stat().st_size > 1_000_000  # the whole of plotly.js
    entry = next(chunk.parent.glob("index.*.js")).read_text(encoding="utf-8")
    # Streamlit's entry script imports the chunk lazily, by the same name relative to its own folder
    assert re.search(r"import\(`\./" + re.escape(chunk.name) + "`\\)", entry)


def test_the_entry_script_sends_the_chart_code_before_it_imports_the_model():
    """The browser loads the charts' code during the first run's imports of the model and the pages' helpers."""
    root = Path(__file__).resolve().parent.parent
    body = ast.parse((root / "app.py").read_text(encoding="utf-8")).body
    line = lambda test: next(n.lineno for n in body if test(n))  # noqa: E731
    sent = line(lambda n: isinstance(n, ast.With) and "preload_chart_bundle" in ast.unparse(n))
    heavy = line(lambda n: isinstance(n, ast.ImportFrom) and n.module and n.module.startswith("pages")
                 and n.module != "pages._chart_scripts")
    assert sent < heavy
    # and the module of the scripts imports nothing but Streamlit
    added = subprocess.run([sys.executable, "-c", "import sys, streamlit; before = set(sys.modules); "
                            "import pages._chart_scripts; print(sorted(set(sys.modules) - before))"],
                           cwd=root, capture_output=True, text=True, check=True)
    assert added.stdout.strip() == "['pages', 'pages._chart_scripts']"


def test_every_run_sends_first_the_script_loading_the_chart_code_and_the_server_warms_its_figures_up_once():
    at = new_app()  # the Data page, which shows no chart
    bodies = [e.proto.body for e in at.get("html") if e.proto.unsafe_allow_javascript]
    assert len(bodies) == 1 and f'"{C.CHART_BUNDLE.name}"' in bodies[0]
    # and the chunks of the other elements the pages show, each a file of the installed Streamlit's build
    assert len(C.ELEMENT_CHUNKS) == len(C.ELEMENT_NAMES) and all(f'"{c}"' in bodies[0] for c in C.ELEMENT_CHUNKS)
    assert all((C.CHART_BUNDLE.parent / c).is_file() for c in C.ELEMENT_CHUNKS)
    assert "window.chartBundlePreloaded" in bodies[0] and "requestIdleCallback" in bodies[0]  # the small draw, idle
    # the first element of the sidebar: the browser starts on the charts' code while the server computes the page
    assert at.sidebar.children[0].type == "html" and at.sidebar.children[0].proto.body == bodies[0]
    # the sanitizer of st.html drops a script whose text holds "<" before a letter or "/" (as in "<extra>"), whole
    scripts = re.findall(r"<script>(.*?)</script>", bodies[0], flags=re.S)
    assert len(scripts) == 2 and not any(re.search(r"<[/\w]", script) for script in scripts)
    # and draws each chart once (tests/test_browser.py counts the draws): its hidden first draw replaced, the chart's
    # config kept, and the figure drawn after all should no measured width follow
    assert "window.chartDrawnOnce" in bodies[0] and "config: fig.config" in bodies[0]
    assert f"}}, {C.HIDDEN_DRAW_FALLBACK_MS});" in bodies[0]
    at.run()
    assert len(S._WARM_UP_STARTED) == 1  # one background thread a process, whatever the runs
    thread = S._WARM_UP_STARTED[0]
    thread.join(timeout=60)
    assert thread.name == "server-warm-up" and not thread.is_alive()


def test_the_tail_band_is_optimised_only_once_its_figure_or_its_tables_are_opened(monkeypatch):
    calls = []
    real = RW.tail_band
    monkeypatch.setattr(RW, "tail_band", lambda *a, **k: calls.append(1) or real(*a, **k))
    T.cached_tail_band.clear()
    at = open_page(new_app(), "maps")
    charts, tables = len(at.get("plotly_chart")), len(at.dataframe)
    assert calls == []
    open_figures(at, "map_tail_band")
    assert calls == [1] and len(at.get("plotly_chart")) == charts + 1
    assert '"export_name":"hst_tail_band"' in at.get("plotly_chart")[-1].proto.spec.replace(" ", "")
    open_figures(at, "map_tail_band_tables")
    assert calls == [1]  # the band optimised once, kept for both
    assert len(at.dataframe) == tables + 2
    tails = at.dataframe[-2].value  # the tails' table, then the band's
    assert f"{len(tails)} tails span the band." in [c.value for c in at.caption] and len(tails) > 1


def test_the_warm_up_figure_has_each_kind_of_trace_the_maps_draw_and_serialises():
    fig = plots.warm_up()
    assert [t.type for t in fig.data] == ["heatmap", "contour", "scatter"]
    assert fig.layout.coloraxis.colorbar and fig.layout.coloraxis2.colorbar  # one colour axis per panel
    assert '"export_name":"warm_up"' in fig.to_json()


def test_no_page_relies_on_magic_which_is_off_so_that_a_first_run_skips_its_rewrite():
    """Streamlit's "magic" writes a bare expression of a page; off (.streamlit/config.toml), a page's source is not
    rewritten before its first run. No page holds an expression statement other than a call, a yield or a docstring."""
    import ast
    import tomllib
    from pathlib import Path

    root = Path(S.__file__).resolve().parent.parent
    assert tomllib.loads((root / ".streamlit" / "config.toml").read_text())["runner"]["magicEnabled"] is False
    bare = []
    for path in [root / "app.py", *sorted((root / "pages").glob("*.py"))]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {id(node.body[0]) for node in ast.walk(tree)
                      if isinstance(node, ast.Module | ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                      and node.body and isinstance(node.body[0], ast.Expr)}
        bare += [f"{path.name}:{node.lineno}" for node in ast.walk(tree) if isinstance(node, ast.Expr)
                 and id(node) not in docstrings and not isinstance(node.value, ast.Call | ast.Await | ast.Yield)]
    assert len(bare) == 0, bare

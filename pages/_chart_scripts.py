"""The scripts the app sends the browser for its charts: load plotly's code early, draw each chart once a visit.

Imports nothing but Streamlit, so that the entry script sends them before it imports the model and the pages'
helpers (about 1.3 s of the first run), time in which the browser, waiting for the page, loads the charts' code.
"""

import json
from pathlib import Path

import streamlit as st

#: The folder of the installed Streamlit's frontend chunks.
STATIC_JS = Path(st.__file__).parent / "static" / "static" / "js"


def chunk(name):
    """The frontend chunk ``name`` (its file name carries the hash of the installed Streamlit's build), or None."""
    return next(iter(sorted(STATIC_JS.glob(f"{name}.*.js"))), None)


#: The chunk of Streamlit's frontend that draws plotly charts: 4.7 MB of JavaScript the browser fetches, compiles and
#: runs the first time a page shows a chart.
CHART_BUNDLE = chunk("PlotlyChart")
#: Streamlit's chunks of the other elements the pages show (widgets, metrics, tables, progress bars): each is
#: fetched and compiled the first time a page shows one, as the charts' is; names without the build's hash.
ELEMENT_NAMES = ("Selectbox", "Multiselect", "Slider", "Radio", "NumberInput", "Metric", "TextInput", "Checkbox",
                 "ButtonGroup", "Progress", "ProgressBar", "Text", "DataFrame", "FileUploader", "DownloadButton",
                 "BaseButton", "Button", "Toast", "Spinner", "Html")
ELEMENT_CHUNKS = [found.name for found in map(chunk, ELEMENT_NAMES) if found is not None]
#: Imports the chunk once per browser tab as soon as the browser has this script, from the folder of Streamlit's own
#: entry script (so the module is the very one the first chart imports: the browser loads a module of one address
#: once). app.py sends it before its own imports, while the browser has nothing else to do: started after the first
#: page was drawn instead, the import held up the first click by a second. The chunks of the other elements are
#: imported beside it (:data:`ELEMENT_CHUNKS`; a first visit of the Logs page 0.85-0.88 x). Then plotly draws a small
#: figure off screen and removes it: its first draw compiles plotly's drawing code, time the session's first chart no
#: longer waits for (skipped once a page shows a chart). It draws at once while the first run still waits for the
#: server (its imports), else once the page's run is over and the browser idle: after the page was drawn, the draw
#: came just when a first click did and held it up (a first visit of the Logs page right after landing 0.88 x). No
#: ``<`` before a letter or ``/`` in a script: the browser's sanitizer of ``st.html`` (DOMPurify) drops a script
#: holding one, whole.
PRELOAD_JS = """<script>
if (!window.chartBundlePreloaded) {
  window.chartBundlePreloaded = true;
  const entry = document.querySelector('script[src*="/static/js/index."]');
  const idle = (f) => window.requestIdleCallback ? requestIdleCallback(f) : setTimeout(f, 200);
  const over = () => !!document.querySelector('[data-test-script-state="notRunning"]');
  // the first run still waiting for the server, none of the page drawn yet: the browser has time too
  const waiting = () => !document.querySelector('[data-testid="stMain"] [data-testid="stElementContainer"]');
  const warm = () => {
    const P = window.Plotly;
    if (!P || !P.newPlot || !(over() || waiting())) return;
    if (document.querySelector('[data-testid="stPlotlyChart"], .js-plotly-plot')) return;
    const gd = document.createElement('div');
    gd.style.cssText = 'position:fixed;left:-10000px;top:0;width:480px;height:360px';
    document.body.appendChild(gd);
    const x = [0, 1, 2, 3], y = [1, 3, 2, 4];
    const data = [{x, y, type: 'scatter', mode: 'lines', name: 'a', hovertemplate: 'x = %%{x}'},
                  {x, y, type: 'scatter', mode: 'markers', name: 'b', xaxis: 'x2', yaxis: 'y2'}];
    const layout = {width: 480, height: 360, legend: {orientation: 'h'}, xaxis: {anchor: 'y', matches: 'x2'},
      yaxis: {domain: [0.55, 1], title: {text: 'a'}}, xaxis2: {anchor: 'y2'}, yaxis2: {domain: [0, 0.45]},
      shapes: [{type: 'rect', xref: 'x', yref: 'paper', x0: 1, x1: 2, y0: 0, y1: 1, layer: 'below', line: {width: 0}}],
      annotations: [{x: 1.5, y: 1, xref: 'x', yref: 'paper', text: 'w', showarrow: false}]};
    Promise.resolve().then(() => P.newPlot(gd, data, layout, {displaylogo: false})).catch(() => {})
      .finally(() => { try { P.purge(gd); } catch (e) {} gd.remove(); window.chartCodeWarmed = true; });
  };
  const whenOver = (f) => {
    if (over()) return f();
    const watch = new MutationObserver(() => { if (over()) { watch.disconnect(); f(); } });
    watch.observe(document.body, {attributes: true, subtree: true, attributeFilter: ['data-test-script-state']});
  };
  const more = () => Promise.all(%s.map((c) => import(new URL(c, entry.src).href).catch(() => {})));
  if (entry) {
    import(new URL("%s", entry.src).href).then(() => (waiting() ? warm() : whenOver(() => idle(warm)))).catch(() => {});
    more();
  }
}
</script>"""


#: Streamlit's chart first draws each figure at plotly's automatic width, hidden (``visibility: hidden`` while its
#: width is not yet measured), then again at the measured width: every chart cost the browser two full draws per
#: visit. This script has plotly draw an empty figure of the same height in place of the hidden draw (keeping the
#: figure as the chart's state), so the one draw is at the measured width; should no width follow, the figure is
#: drawn after all.
ONE_DRAW_JS = """<script>
if (!window.chartDrawnOnce) {
  window.chartDrawnOnce = true;
  const hidden = (gd, fig) => gd && !gd._fullLayout && fig && fig.layout && fig.layout.width === undefined
    && Array.isArray(fig.data) && fig.data.length > 0 && gd.closest && gd.closest('[data-testid="stPlotlyChart"]');
  const patch = (P) => {
    if (!P || !P.react || P.drawnOnce) return P;
    const react = P.react;
    P.react = function (gd, fig) {
      if (!hidden(gd, fig)) {
        if (gd) gd.pendingDraw = null;
        return react.apply(this, arguments);
      }
      const pending = setTimeout(() => {
        if (gd.pendingDraw === pending && gd.isConnected) { gd.pendingDraw = null; react.call(P, gd, fig); }
      }, %d);
      gd.pendingDraw = pending;
      // the figure's own config: plotly draws a figure twice when the config changes
      const empty = {height: fig.layout.height, xaxis: {visible: false}, yaxis: {visible: false}};
      return Promise.resolve(react.call(P, gd, {data: [], layout: empty, config: fig.config}))
        .then(() => { gd.data = fig.data; gd.layout = fig.layout; return gd; });
    };
    P.drawnOnce = true;
    return P;
  };
  let plotly = patch(window.Plotly);
  Object.defineProperty(window, "Plotly", {configurable: true, get: () => plotly, set: (p) => { plotly = patch(p); }});
}
</script>"""
#: The element holding the scripts takes no room (its gap would push the sidebar's content down).
HIDE_SCRIPTS_CSS = """<style>
[data-testid="stElementContainer"]:has([data-testid="stHtml"] script) { display: none; }
</style>"""
#: How long a hidden chart waits for its measured width before it is drawn anyway [ms].
HIDDEN_DRAW_FALLBACK_MS = 1500


def preload_chart_bundle():
    """Have the browser load the charts' and the other elements' code at once and compile plotly's drawing code when
    idle (:data:`PRELOAD_JS`), so that the first page with a chart (the Logs page from the Data page) does not wait
    seconds for it, and draw each chart once a visit (:data:`ONE_DRAW_JS`)."""
    if CHART_BUNDLE is not None:
        preload = PRELOAD_JS % (json.dumps(ELEMENT_CHUNKS), CHART_BUNDLE.name)
        st.html(ONE_DRAW_JS % HIDDEN_DRAW_FALLBACK_MS + preload + HIDE_SCRIPTS_CSS, unsafe_allow_javascript=True)

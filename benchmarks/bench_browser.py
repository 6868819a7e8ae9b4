"""Page-switch and widget-change latency of the dashboard in a real browser (targets: page switch 0.6 s, fresh map 0.7 s).

Run: ``PYTHONPATH=. python benchmarks/bench_browser.py``. Starts ``streamlit run app.py`` on a free local port and
drives Debian's ``/usr/bin/chromium`` through Playwright. A page switch is a click on the sidebar's
link; it is timed until the page is idle again: the script run has ended and every plotly chart
shows its figure drawn at its width (not the hidden draw Streamlit makes first). The time runs in the page's own
clock from the press (the mouse button or the key going down) to the first animation frame at which the page is idle:
what the harness spends before the press (finding the link, waiting for it to be still) and after it is printed apart.
Each page is visited once to fill the caches, then ``REPEATS`` times more (what a user switching
back sees); the medians of those are reported with the slowest page named (target 0.6 s). On Maps, a change
of the sprocket torque (a value not used before, so the maps are simulated afresh; target 0.7 s) is timed the
same way, and so are toggles that reuse the cached maps on Maps and Scenarios. The baseline of the ratios is
the Data page, which draws no chart; with ``--against CHECKOUT`` (another checkout of the repository, e.g. a
worktree of an earlier commit) the same is measured on that code in the same run, and each line says the ratio.
``--settle S`` leaves the landing page S seconds before the first click, as a user reading it would (by default the
first click comes as soon as it is idle, while the server's warm-up of the first visits is still running).
``--pages maps scenarios`` times only those pages (and the Data page, the baseline and the page the app opens on).
"""

import argparse
import os
import re
import signal
import statistics
import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "docs"))
from take_screenshots import ARGS, PAGES, start_server  # noqa: E402  (the same server and browser set-up)

#: Widgets changed to time a rerun that reuses the cached maps: page -> label of a toggle on it.
TOGGLES = {"maps": "Shared colour scale", "scenarios": "Shared colour scale"}
TARGET_S = 0.6
FRESH_MAP_TARGET_S = 0.7
REPEATS = 3

#: True once the script run is over, no element waits for its code and every plotly chart shows its figure drawn at
#: the width the page gave it: a drawing layer alone is not enough, since Streamlit draws a chart hidden before it
#: knows its width (and the app draws an empty figure there), then again.
IDLE_JS = """() => {
  const app = document.querySelector('[data-test-script-state]');
  if (!app || app.getAttribute('data-test-script-state') !== 'notRunning') return false;
  if (document.querySelector('[data-testid="stStatusWidget"]')) return false;
  if (document.querySelector('[data-stale="true"]')) return false;  // left from the page before
  // an element whose code is still loading (the landing page's tables, while their chunk arrives)
  if (document.querySelector('[data-testid="stSkeleton"]')) return false;
  // every chart the app keyed (S.show_figure's "fig_<key>"), even one whose code is still loading and shows nothing
  const keyed = [...document.querySelectorAll('[class*="st-key-fig_"]')];
  if (keyed.some(k => !k.querySelector('[data-testid="stPlotlyChart"]'))) return false;
  const charts = [...document.querySelectorAll('[data-testid="stPlotlyChart"]')];
  return charts.every(c => {
    const gd = c.querySelector('.js-plotly-plot');
    return gd && c.querySelector('.main-svg') && getComputedStyle(gd).visibility !== 'hidden' && gd._fullLayout
      && gd.layout && gd._fullLayout.width === gd.layout.width && (gd._fullData || []).length === (gd.data || []).length;
  });
}"""


#: Arms a record of the next script run: a change of the app's run state, a chart drawn again, or (for a page
#: switch) the title of the page expected. A run of a few tens of milliseconds can start and end between two polls,
#: and can even leave the run state unchanged in the page (its two updates drawn as one), so polling for "running"
#: alone would miss it and wait in vain.
ARM_JS = """(title) => {
  window.__runSeen = false;
  window.__expectTitle = title;
  window.__inputAt = null;
  if (!window.__inputWatched) {  // the press itself, in the page's clock: the wait starts there
    window.__inputWatched = true;
    const pressed = () => { if (window.__inputAt === null) window.__inputAt = performance.now(); };
    document.addEventListener('mousedown', pressed, true);
    document.addEventListener('keydown', pressed, true);
  }
  if (!window.__runObserver) {
    window.__runObserver = new MutationObserver(() => { window.__runSeen = true; });
    // the whole document: the element holding the state may be replaced between runs
    window.__runObserver.observe(document.body, {attributes: true, subtree: true,
                                                 attributeFilter: ['data-test-script-state']});
  }
  document.querySelectorAll('.js-plotly-plot').forEach(gd => {
    if (!gd.armedForRuns && gd.on) { gd.armedForRuns = true; gd.on('plotly_afterplot', () => { window.__runSeen = true; }); }
  });
}"""
SEEN_JS = """() => window.__runSeen || (!!window.__expectTitle
  && [...document.querySelectorAll('h1')].some(h => h.textContent.trim() === window.__expectTitle))"""


#: :data:`IDLE_JS`, checked at every animation frame, noting in the page's clock when it first holds.
IDLE_AT_JS = f"""() => {{
  if (!({IDLE_JS})()) return false;
  window.__idleAt = performance.now();
  return true;
}}"""
#: Seconds the harness spent before the press (locating the element, waiting for it to be still) and after the idle
#: frame (the browser's round trips): in no figure, printed beside them.
HARNESS_LAG_S = []


def wait_idle(page, started):
    """Seconds from the press armed by :data:`ARM_JS` (or, without one, from ``started``, a ``time.perf_counter()``)
    until the page is idle, both in the page's clock; once a run has been seen (if none is seen within 3 s, the
    page is taken as it is)."""
    try:
        page.wait_for_function(SEEN_JS, timeout=3_000, polling=10)
    except Exception:  # noqa: BLE001 - no run seen: idle is checked next
        pass
    page.wait_for_function(IDLE_AT_JS, timeout=180_000, polling="raf")
    called = time.perf_counter() - started
    waited = page.evaluate("() => window.__inputAt == null ? null : (window.__idleAt - window.__inputAt) / 1000")
    if waited is None:
        return called
    HARNESS_LAG_S.append(called - waited)
    return waited


def switch(page, name):
    label = name.replace("_", " ").capitalize()  # the page's title too
    link = page.locator('[data-testid="stSidebarNavLink"]', has_text=re.compile(f"{label}$")).first
    page.evaluate(ARM_JS, label)
    started = time.perf_counter()
    link.click()
    return wait_idle(page, started)


def toggle(page, label):
    page.evaluate(ARM_JS, None)
    started = time.perf_counter()
    page.get_by_text(label, exact=True).click()
    return wait_idle(page, started)


def fresh_map(page, torque):
    """Seconds from entering a sprocket torque on Maps until idle: the maps of that torque are simulated afresh."""
    box = page.get_by_label("Total sprocket torque [N m]", exact=True)
    if not box.is_visible():
        page.get_by_text("Operating conditions", exact=True).click()
    box.fill(f"{torque:g}")
    page.evaluate(ARM_JS, None)
    started = time.perf_counter()
    box.press("Enter")
    return wait_idle(page, started)


def measure(root, repeats, pages=PAGES, settle_s=0.0):
    """Median seconds of the warm page switches, first visits, cached-map toggles and a fresh map of the app in
    the checkout ``root``, on ``pages`` (the Data page first, left ``settle_s`` after it is idle)."""
    server, port = start_server(root)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/")  # the Data page is the default
            page.locator("h1").first.wait_for(timeout=180_000)  # its first run has started
            page.evaluate("() => { window.__runSeen = true; }")
            wait_idle(page, time.perf_counter())
            page.wait_for_timeout(1000 * settle_s)  # a user reading the page they landed on
            first = {name: switch(page, name) for name in pages[1:] + pages[:1]}
            warm = {name: [] for name in pages}
            for _ in range(repeats):
                for name in pages[1:] + pages[:1]:
                    warm[name].append(switch(page, name))
            widget = {}
            for name, label in TOGGLES.items():
                if name in pages:
                    switch(page, name)
                    widget[name] = statistics.median(toggle(page, label) for _ in range(2 * repeats))
            fresh = None
            if "maps" in pages:
                switch(page, "maps")
                fresh = statistics.median(fresh_map(page, 600.0 + 10.0 * i) for i in range(2 * repeats))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
    return {name: statistics.median(t) for name, t in warm.items()}, first, widget, fresh


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=REPEATS)
    ap.add_argument("--against", type=Path, help="another checkout measured the same way, as a baseline of this run")
    ap.add_argument("--pages", nargs="+", choices=PAGES, metavar="PAGE",
                    help=f"time only these pages (and the Data page): any of {', '.join(PAGES)}")
    ap.add_argument("--settle", type=float, default=0.0, metavar="S",
                    help="seconds on the landing page before the first click (a user reading it; default 0: a "
                         "click as soon as it is idle, before the server's warm-up is done)")
    args = ap.parse_args(argv)
    pages = PAGES if not args.pages else ["data", *[p for p in PAGES[1:] if p in args.pages]]
    medians, first, widget, fresh = measure(ROOT, args.repeats, pages, args.settle)
    old = measure(args.against.resolve(), args.repeats, pages, args.settle) if args.against else None
    versus = lambda new, before: f"  {new / before:4.2f} x {args.against}" if old else ""  # noqa: E731
    base = medians["data"]
    print(f"Page switch until idle (sidebar click -> run over and charts drawn), median of {args.repeats}; "
          f"first visit in brackets; ratio to the Data page ({base:.2f} s):")
    for name in pages:
        flag = "" if medians[name] < TARGET_S else f"  over {TARGET_S:.1f} s"
        print(f"  {name:<13} {medians[name]:5.2f} s  (first {first[name]:5.2f} s)  {medians[name] / base:4.1f} x{flag}"
              + (versus(medians[name], old[0][name]) + f" ({old[0][name]:.2f} s, first {old[1][name]:.2f} s)" if old else ""))
    slowest = max(medians, key=medians.get)
    print(f"  (timed from the press; the harness took a further {statistics.median(HARNESS_LAG_S):.3f} s median, "
          f"{max(HARNESS_LAG_S):.3f} s at most, before the press and after the idle frame, in no figure)")
    print(f"Slowest page: {slowest}, {medians[slowest]:.2f} s  target < {TARGET_S:.1f} s  "
          f"{'PASS' if medians[slowest] < TARGET_S else 'FAIL'}")
    for name, t in widget.items():
        print(f"Widget change on {name} ({TOGGLES[name]!r}, cached maps) until idle: median {t:.2f} s  "
              f"{t / base:4.1f} x" + (versus(t, old[2][name]) if old else ""))
    if fresh is None:
        return
    print(f"Fresh-map change on maps (sprocket torque not used before) until idle: median {fresh:.2f} s  "
          f"{fresh / base:4.1f} x the Data page, {fresh / widget['maps']:4.1f} x the cached-map toggle  "
          f"target < {FRESH_MAP_TARGET_S:.1f} s  {'PASS' if fresh < FRESH_MAP_TARGET_S else 'FAIL'}"
          + (versus(fresh, old[3]) + f" ({old[3]:.2f} s)" if old else ""))


if __name__ == "__main__":
    main()

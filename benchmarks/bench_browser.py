"""Page-switch and widget-change latency of the dashboard in a real browser (target: every page idle within 1 s).

Run: ``PYTHONPATH=. python benchmarks/bench_browser.py``. Starts ``streamlit run app.py`` on a free local port and
drives Debian's ``/usr/bin/chromium`` through Playwright. A page switch is a click on the sidebar's
link; it is timed until the page is idle again: the script run has ended and every plotly chart
has drawn. Each page is visited twice (the first visit fills the caches, the second is what a user
switching back sees), the medians of the second visits are reported with the slowest page named,
and a widget change on the Maps and Scenarios pages is timed the same way. The baseline of the
ratios is the Data page, which draws no chart.
"""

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

#: Widgets changed to time a rerun: page -> label of a toggle on it.
TOGGLES = {"maps": "Shared colour scale", "scenarios": "Shared colour scale"}
TARGET_S = 1.0
REPEATS = 3

#: True once the script run is over and every plotly chart has its drawing layer.
IDLE_JS = """() => {
  const app = document.querySelector('[data-test-script-state]');
  if (!app || app.getAttribute('data-test-script-state') !== 'notRunning') return false;
  if (document.querySelector('[data-testid="stStatusWidget"]')) return false;
  const charts = [...document.querySelectorAll('[data-testid="stPlotlyChart"]')];
  return charts.every(c => c.querySelector('.main-svg'));
}"""


def wait_idle(page, started):
    """Seconds from ``started`` until the page is idle (the run must start first: wait for it briefly)."""
    try:
        page.wait_for_function("() => document.querySelector('[data-test-script-state]')"
                               "?.getAttribute('data-test-script-state') !== 'notRunning'", timeout=3_000, polling=10)
    except Exception:  # noqa: BLE001 - a run faster than the poll already ended: idle is checked next
        pass
    page.wait_for_function(IDLE_JS, timeout=180_000, polling=20)
    return time.perf_counter() - started


def switch(page, name):
    label = name.replace("_", " ").capitalize()
    link = page.locator('[data-testid="stSidebarNavLink"]', has_text=re.compile(f"{label}$")).first
    started = time.perf_counter()
    link.click()
    return wait_idle(page, started)


def toggle(page, label):
    started = time.perf_counter()
    page.get_by_text(label, exact=True).click()
    return wait_idle(page, started)


def main():
    server, port = start_server()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/")  # the Data page is the default
            wait_idle(page, time.perf_counter())
            first = {name: switch(page, name) for name in PAGES[1:] + PAGES[:1]}
            warm = {name: [] for name in PAGES}
            for _ in range(REPEATS):
                for name in PAGES[1:] + PAGES[:1]:
                    warm[name].append(switch(page, name))
            widget = {}
            for name, label in TOGGLES.items():
                switch(page, name)
                widget[name] = statistics.median(toggle(page, label) for _ in range(2 * REPEATS))
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
    medians = {name: statistics.median(t) for name, t in warm.items()}
    base = medians["data"]
    print(f"Page switch until idle (sidebar click -> run over and charts drawn), median of {REPEATS}; "
          f"first visit in brackets; ratio to the Data page ({base:.2f} s):")
    for name in PAGES:
        flag = "" if medians[name] < TARGET_S else f"  over {TARGET_S:.0f} s"
        print(f"  {name:<13} {medians[name]:5.2f} s  (first {first[name]:5.2f} s)  {medians[name] / base:4.1f} x{flag}")
    slowest = max(medians, key=medians.get)
    print(f"Slowest page: {slowest}, {medians[slowest]:.2f} s  target < {TARGET_S:.0f} s  "
          f"{'PASS' if medians[slowest] < TARGET_S else 'FAIL'}")
    for name, t in widget.items():
        print(f"Widget change on {name} ({TOGGLES[name]!r}) until idle: median {t:.2f} s  {t / base:4.1f} x")


if __name__ == "__main__":
    main()

"""Screenshots of the dashboard's pages into docs/screenshots/ (run from the repository root).

Starts ``streamlit run app.py`` on a free local port and photographs each page in the system
Chromium through Playwright: ``python docs/take_screenshots.py [page ...]``. Each picture shows
the whole page: Streamlit scrolls the page inside its main container, not the document (so a
full-page capture would stop at the window), hence the window is made as tall as that
container's content before the picture is taken.
"""

import io
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

from PIL import Image
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "screenshots"
PAGES = ["data", "logs", "engine", "efficiencies", "validation", "maps", "scenarios", "duty_cycle", "design", "transients",
         "calibration"]
#: Pages photographed after a button press (label), once its run has ended.
PRESS = {"design": "Optimise"}
WIDTH = 1400
#: Height of the window's content [px]: the main container's and the sidebar's scrolled content.
CONTENT_HEIGHT_JS = """() => Math.max(...['stMain', 'stSidebarContent'].map(
  t => document.querySelector(`[data-testid="${t}"]`)?.scrollHeight || 0))"""
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def start_server(root=ROOT):
    """``streamlit run app.py`` of the checkout ``root`` on a free local port, once healthy: ``(process, port)``;
    stop it by its group."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen([sys.executable, "-m", "streamlit", "run", "app.py", "--server.headless", "true",
                               "--server.port", str(port), "--server.address", "127.0.0.1"], cwd=root,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    for _ in range(240):
        try:
            if urllib.request.urlopen(f"http://127.0.0.1:{port}/_stcore/health", timeout=1).read() == b"ok":
                break
        except OSError:
            time.sleep(0.5)
    return server, port


def wait_until_idle(page):
    """Until the script run is over and nothing is loading."""
    page.wait_for_function("() => !document.querySelector('[data-testid=\"stStatusWidget\"]')", timeout=120_000)
    page.wait_for_load_state("networkidle")


def fit_window_to_page(page):
    """Make the window as tall as the page's content (until the height no longer changes: charts resize)."""
    for _ in range(5):
        height = page.evaluate(CONTENT_HEIGHT_JS)
        if height == page.viewport_size["height"]:
            return
        page.set_viewport_size({"width": WIDTH, "height": height})
        time.sleep(2)  # the layout and the charts follow the new window size


def save_small(png, path):
    """The screenshot in 256 colours (a third of the size; flat colours and text stay exact)."""
    image = Image.open(io.BytesIO(png)).convert("RGB")
    image.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE).save(path, optimize=True)


def main(pages):
    server, port = start_server()
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=ARGS)
            page = browser.new_page(viewport={"width": WIDTH, "height": 1000}, device_scale_factor=1)
            for name in pages:
                page.set_viewport_size({"width": WIDTH, "height": 1000})
                page.goto(f"http://127.0.0.1:{port}/{'' if name == 'data' else name}")  # Data is the default page
                page.wait_for_selector("h1", timeout=60_000)
                wait_until_idle(page)
                if name in PRESS:
                    page.get_by_role("button", name=PRESS[name]).click()
                    time.sleep(2)
                    wait_until_idle(page)
                time.sleep(6)  # widgets and plotly draw after the run ends
                fit_window_to_page(page)
                save_small(page.screenshot(), OUT / f"{name}.png")
                print("saved", name)
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)


if __name__ == "__main__":
    main(sys.argv[1:] or PAGES)

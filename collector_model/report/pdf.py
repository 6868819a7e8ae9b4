"""The report printed to PDF by the headless Chromium the PNG export uses, with the network shut off.

The PDF has an outline (bookmarks) of the report's headings.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

from collector_model.export import INSTALL_HINT, find_browser

#: Longest a print may take [s] (Chromium starts, draws every figure, prints).
PDF_TIMEOUT_S = 120
#: Time the page's scripts get to draw the figures before it is printed [virtual ms].
DRAW_BUDGET_MS = 10_000
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-extensions",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--no-default-browser-check", "--no-pdf-header-footer", "--generate-pdf-document-outline",
                 "--run-all-compositor-stages-before-draw",
                 # nothing leaves the machine: every host resolves to nothing and no proxy is reachable
                 "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>")


class PdfUnavailable(RuntimeError):
    """The report cannot be printed here (no browser, or the browser failed); the message says why."""


def html_to_pdf(html_text, browser_path=None, timeout_s=PDF_TIMEOUT_S):
    """PDF bytes of an HTML page (a report), printed by headless Chromium.

    Parameters
    ----------
    html_text : str
    browser_path : str, optional
        Chromium executable; :func:`~collector_model.export.find_browser` when omitted.
    timeout_s : float
        [s]

    Raises
    ------
    PdfUnavailable
        No browser, or it did not print (its message is kept).
    """
    browser = browser_path or find_browser()
    if browser is None:
        raise PdfUnavailable(INSTALL_HINT.replace("Server-side PNG export renders figures with kaleido, which",
                                                  "Printing the report to PDF"))
    with tempfile.TemporaryDirectory(prefix="collector-report-") as folder:
        page, out = Path(folder) / "report.html", Path(folder) / "report.pdf"
        page.write_text(html_text, encoding="utf-8")
        command = [browser, *CHROMIUM_ARGS, f"--user-data-dir={Path(folder) / 'profile'}",
                   f"--virtual-time-budget={DRAW_BUDGET_MS}", f"--print-to-pdf={out}", page.as_uri()]
        try:
            done = subprocess.run(command, capture_output=True, timeout=timeout_s, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise PdfUnavailable(f"the browser {browser} did not print the report ({type(exc).__name__}: {exc})") from None
        if not out.exists() or out.stat().st_size == 0:
            detail = done.stderr.decode("utf-8", "replace").strip().splitlines()[-1:] or [f"exit status {done.returncode}"]
            raise PdfUnavailable(f"the browser {browser} did not print the report ({detail[0][:300]})")
        return out.read_bytes()

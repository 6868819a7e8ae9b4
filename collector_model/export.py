"""File exports: PNG images of figures (kaleido with a system Chromium), safe CSV bytes, safe file names."""

from __future__ import annotations

import csv
import os
import re
import shutil
import threading
import unicodedata

import pandas as pd

#: Resolution multiplier of server-side PNG exports.
PNG_SCALE = 3
#: Layout size [px] used when a figure sets none.
DEFAULT_WIDTH_PX, DEFAULT_HEIGHT_PX = 1200, 650

#: Chromium executables looked for, in order, when ``BROWSER_PATH`` is not set.
BROWSER_CANDIDATES = (
    "/usr/bin/chromium",
    "/usr/bin/chromium-browser",
    "/usr/bin/google-chrome",
    "/usr/bin/google-chrome-stable",
    "/snap/bin/chromium",
    "/Applications/Google Chrome.app/Contents/MacOS/Google Chrome",
)
BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")

INSTALL_HINT = (
    "Server-side PNG export renders figures with kaleido, which needs a Chromium-based browser, and none was "
    "found. Install one (Debian/Ubuntu: `apt-get install chromium`; or run `plotly_get_chrome`), or set the "
    "environment variable BROWSER_PATH to the browser executable, then restart the app. The camera button "
    "in each figure's toolbar still saves a PNG from your own browser."
)

#: Leading characters that make spreadsheet programs evaluate a cell as a formula.
FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")

_WINDOWS_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)), *(f"LPT{i}" for i in range(1, 10))}


# One Chromium kept open by kaleido's sync server serves every export of the process: a cold start
# costs seconds, a warm export a fraction of one. Its queue is shared, so exports take turns.
_SERVER_LOCK = threading.Lock()
_SERVER = {"browser": None}


class PngExportUnavailable(RuntimeError):
    """Server-side PNG export cannot run here (no browser for kaleido); the message says what to install."""


def _is_exe(path):
    return bool(path) and os.path.isfile(path) and os.access(path, os.X_OK)


def find_browser(candidates=BROWSER_CANDIDATES, names=BROWSER_NAMES):
    """Path of a Chromium-based browser kaleido can drive, or None.

    ``BROWSER_PATH`` wins when set (None if it does not point to an executable); otherwise the
    usual install locations, then ``PATH``, then a browser downloaded by ``plotly_get_chrome``.
    """
    env = os.environ.get("BROWSER_PATH")
    if env:
        return env if _is_exe(env) else None
    for path in candidates:
        if _is_exe(path):
            return path
    for name in names:
        path = shutil.which(name)
        if _is_exe(path):
            return path
    try:
        from choreographer.browsers.chromium import Chromium

        path = Chromium.find_browser(skip_local=False)
    except Exception:  # noqa: BLE001 - any failure here only means "no downloaded browser"
        return None
    return path if _is_exe(path) else None


def png_export_problem():
    """None when server-side PNG export can run, else the text explaining what to install."""
    if find_browser() is None:
        env = os.environ.get("BROWSER_PATH")
        return (f"BROWSER_PATH={env!r} is not an executable browser. " if env else "") + INSTALL_HINT
    return None


def stop_png_server():
    """Close the Chromium kept warm for PNG export (it closes by itself when the process exits)."""
    import kaleido

    with _SERVER_LOCK:
        if _SERVER["browser"] is not None:
            kaleido.stop_sync_server(silence_warnings=True)
            _SERVER["browser"] = None


def _render(figure_dict, opts, path):
    """PNG bytes from the warm server, started (or restarted for another browser) on first use."""
    import kaleido

    with _SERVER_LOCK:
        if _SERVER["browser"] != path:
            if _SERVER["browser"] is not None:
                kaleido.stop_sync_server(silence_warnings=True)
            kaleido.start_sync_server(silence_warnings=True)
            _SERVER["browser"] = path
        try:
            return kaleido.calc_fig_sync(figure_dict, opts=opts)
        except Exception:
            # a browser that died mid-way is not reused: the next export starts a fresh one
            kaleido.stop_sync_server(silence_warnings=True)
            _SERVER["browser"] = None
            raise


def figure_png_bytes(fig, width=None, height=None, scale=PNG_SCALE, browser_path=None):
    """Render a plotly figure to PNG bytes with kaleido (>= 1) and the system Chromium, kept warm between calls.

    Parameters
    ----------
    fig : plotly.graph_objects.Figure or dict
    width, height : int, optional
        Layout size [px]; the figure's own, else 1200 x 650.
    scale : float, default 3
        Resolution multiplier (3 gives 3600 px wide images for the default width).
    browser_path : str, optional
        Browser executable; found with :func:`find_browser` when omitted.

    Raises
    ------
    PngExportUnavailable
        No usable browser: the message says what to install.
    """
    import plotly.graph_objects as go

    path = browser_path or find_browser()
    if path is None:
        raise PngExportUnavailable(png_export_problem() or INSTALL_HINT)
    if not _is_exe(path):
        raise PngExportUnavailable(f"browser {path!r} is not an executable. {INSTALL_HINT}")
    os.environ["BROWSER_PATH"] = path  # kaleido (through choreographer) launches the browser named here
    figure = fig if isinstance(fig, go.Figure) else go.Figure(fig)
    width = width or figure.layout.width or DEFAULT_WIDTH_PX
    height = height or figure.layout.height or DEFAULT_HEIGHT_PX
    opts = {"format": "png", "width": int(width), "height": int(height), "scale": scale}
    try:
        return _render(figure.to_plotly_json(), opts, path)
    except (RuntimeError, ChildProcessError, OSError) as exc:
        if "chrome" in str(exc).lower() or "browser" in str(exc).lower():
            raise PngExportUnavailable(f"{INSTALL_HINT} (kaleido said: {exc})") from exc
        raise


def _neutralise(value):
    if isinstance(value, str) and value.startswith(FORMULA_PREFIXES):
        return "'" + value
    return value


def neutralise_formulas(df):
    """A copy of ``df`` whose text cells and headers cannot be read as spreadsheet formulas.

    Text starting with ``=``, ``+``, ``-``, ``@``, tab or carriage return gets a leading apostrophe.
    Numeric and boolean columns are left untouched (a negative number stays a number).
    """
    out = df.copy()
    out.columns = [_neutralise(str(c)) for c in out.columns]
    for i in range(out.shape[1]):
        col = out.iloc[:, i]
        if pd.api.types.is_numeric_dtype(col) or pd.api.types.is_bool_dtype(col):
            continue
        if pd.api.types.is_datetime64_any_dtype(col) or pd.api.types.is_timedelta64_dtype(col):
            continue
        out.isetitem(i, col.astype(object).map(_neutralise))
    return out


def csv_bytes(df, index=False, metadata=None):
    """UTF-8 CSV of a DataFrame with spreadsheet formula injection neutralised (see :func:`neutralise_formulas`).

    Rows end in CRLF (RFC 4180), so cells holding a carriage return or a newline are quoted.

    ``metadata`` (``{key: value}``, e.g. provenance) is written first as ``# key: value`` lines, which
    ``pandas.read_csv(f, comment="#")`` and spreadsheets' "comment" import option skip; text cells are then
    quoted, so that a ``#`` inside one is data, not a comment.
    """
    frame = neutralise_formulas(df.reset_index() if index else df)
    if not metadata:
        return frame.to_csv(index=False, lineterminator="\r\n").encode("utf-8")
    lines = "".join(f"# {_one_line(k)}: {_one_line(v)}\r\n" for k, v in metadata.items())
    return (lines + frame.to_csv(index=False, lineterminator="\r\n", quoting=csv.QUOTE_NONNUMERIC)).encode("utf-8")


def _one_line(text):
    """Text on one line (a newline would end a comment line and start a data row)."""
    return re.sub(r"[\r\n]+", " ", str(text)).strip()


def safe_filename(text, default="download", max_length=120):
    """A portable file name from any text: ASCII letters, digits, ``.``, ``_`` and ``-`` only.

    Path separators and traversal (``../``) are removed, Windows reserved names are prefixed,
    and the result is never empty (``default``) nor longer than ``max_length``.
    """
    s = unicodedata.normalize("NFKD", str(text)).encode("ascii", "ignore").decode("ascii")
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", s)
    s = re.sub(r"\.{2,}", ".", s)
    s = re.sub(r"_{2,}", "_", s).strip("._- ")
    if not s:
        s = default
    stem = s.split(".")[0]
    if stem.upper() in _WINDOWS_RESERVED:
        s = "_" + s
    if len(s) > max_length:
        head, dot, ext = s.rpartition(".")
        if dot and 0 < len(ext) <= 8:
            s = head[: max_length - len(ext) - 1].rstrip("._-") + "." + ext
        else:
            s = s[:max_length].rstrip("._-")
    return s or default

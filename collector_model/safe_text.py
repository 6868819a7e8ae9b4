"""User text (file names, headers, cell text, scenario names, provenance) made to show as plain text.

Streamlit renders messages, captions and labels as Markdown (with KaTeX between ``$``), and Plotly
renders titles, legends, hover and tick labels with a subset of HTML (links, bold, styled spans).
Text a user supplied goes through :func:`markdown_text` before a Markdown element and through
:func:`plotly_text` before a Plotly label, so it is shown exactly as written and never fetches an
image, opens a link or changes the layout. Text bound for a terminal goes through :func:`terminal_text`, so
a name cannot move the cursor, clear the screen, set the window title or reorder what is printed.
"""

from __future__ import annotations

import html
import re

#: Markdown that would make a tag, a link, an image, a formula or a layout change from plain text; each match
#: gets a backslash (CommonMark's escape). Intraword underscores, colons in "0:100:5" and comparison signs
#: ("<= 1") mean nothing to Markdown and are left as they are, so ordinary messages read unchanged.
_MARKDOWN_SPECIAL = re.compile(
    r"[\\`*\[\]|~$]"               # code, emphasis, links and images, tables, strike-through, KaTeX
    r"|(?<![A-Za-z0-9])_|_(?![A-Za-z0-9])"  # emphasis with underscores
    r"|<(?=[A-Za-z/!?])"             # HTML tags and autolinks
    r"|(?<![A-Za-z0-9]):(?=[A-Za-z])"  # Streamlit directives (:red[...], :material/icon:)
    r"|^[ \t]*[#>+=-]"                 # headings, quotes, lists and heading underlines at a line start
    r"|(?<=^\d)[.)]|(?<=^\d\d)[.)]",   # numbered lists
    re.MULTILINE)
#: Where a bare URL, www. address or e-mail address would become a link. Streamlit's renderer (GFM) links them in
#: the text left once escapes are resolved, so a backslash does not stop it: a WORD JOINER (U+2060, invisible and
#: zero-width) is put in the pattern instead.
_AUTOLINK = re.compile(r"(?<=:)(?=//)|(?<=www)(?=\.)|(?=@)", re.IGNORECASE)
WORD_JOINER = "\u2060"
#: Line and paragraph separators and other control characters, shown as a visible replacement.
_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\u2028\u2029\u200b-\u200f\u202a-\u202e\u2066-\u2069]")
#: Longest user text shown in one place [characters]; the rest is elided.
MAX_SHOWN_CHARS = 500


def _bounded(text, limit):
    text = _CONTROL.sub("\ufffd", str(text))
    return text if len(text) <= limit else text[:limit] + "..."


def markdown_text(text, limit=MAX_SHOWN_CHARS):
    """``text`` escaped for a Streamlit Markdown element (message, caption, label): shown literally.

    Control characters (NUL, U+2028 line separators, bidirectional overrides) are shown as U+FFFD;
    newlines are kept as line breaks; an invisible word joiner keeps URLs and e-mail addresses from becoming
    links. Text beyond ``limit`` characters is elided.
    """
    escaped = _MARKDOWN_SPECIAL.sub(lambda m: m.group(0)[:-1] + "\\" + m.group(0)[-1], _bounded(text, limit))
    return _AUTOLINK.sub(WORD_JOINER, escaped).replace("\n", "  \n")


def plotly_text(text, limit=MAX_SHOWN_CHARS):
    """``text`` escaped for a Plotly title, legend, hover or tick label (HTML entities): shown literally."""
    return html.escape(_bounded(text, limit), quote=False).replace("\n", " ")


#: What a terminal acts on instead of showing: C0 controls but tab and newline, DEL, C1 controls (CSI U+009B and
#: the 8-bit ESC sequences included), line and paragraph separators and the bidirectional marks, embeddings,
#: overrides and isolates.
_TERMINAL_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


def terminal_text(text):
    """``text`` safe to print to a terminal: every control, separator and bidirectional character is shown as
    ``{U+XXXX}`` (as the input errors name them), so an ESC sequence is printed, never obeyed; tabs and newlines
    are kept."""
    return _TERMINAL_CONTROL.sub(lambda m: f"{{U+{ord(m.group()):04X}}}", str(text))

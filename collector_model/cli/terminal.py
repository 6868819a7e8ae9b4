"""Standard output and error of the command line, with every text written through :func:`terminal_text`.

Project, file, scenario and column names come from users (a zip's project name, a log's header); printed as they
are, an ESC sequence in one would clear the terminal or set its title, and a bidirectional override would reorder
the line. Filtering the streams themselves, rather than each message, covers every line the commands print.
"""

from __future__ import annotations

import contextlib
import sys

from collector_model.safe_text import terminal_text


class FilteredStream:
    """A text stream that writes :func:`terminal_text` of what it is given to ``stream``; the rest is ``stream``'s."""

    def __init__(self, stream):
        self.unfiltered = stream

    def write(self, text):
        return self.unfiltered.write(terminal_text(text))

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):  # flush, isatty, fileno, encoding, ...
        return getattr(self.unfiltered, name)


def unfiltered(stream):
    """The stream under a :class:`FilteredStream` (for a progress bar, which draws with carriage returns)."""
    return getattr(stream, "unfiltered", stream)


@contextlib.contextmanager
def filtered_output():
    """Standard output and error filtered while the block runs (restored after it)."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = FilteredStream(saved[0]), FilteredStream(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved

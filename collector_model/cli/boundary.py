"""The command line's boundary: a refused request is one line and exit status 2, never a traceback.

A module of its own, importing no command's module: :mod:`collector_model.cli.main` imports a command's module only
when that command runs.
"""

from __future__ import annotations

import sys

from collector_model.errors import USER_ERRORS


def refusal(exc):
    """The one-line message of a refused request, or None for an exception that is a defect of the tool.

    Input errors, refusals of the project store, files that cannot be read or written (a directory, no
    permission, a missing folder), inputs nested too deeply and requests too large for memory are the user's to
    fix (exit status 2).
    """
    if isinstance(exc, USER_ERRORS):
        return str(exc)
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"file '{exc.filename}': cannot read or write it ({exc.strerror or type(exc).__name__})"
    if isinstance(exc, RecursionError):
        return "the input is nested too deeply to read"
    if isinstance(exc, MemoryError):
        return "the request needs more memory than this machine has; ask for fewer points, draws or steps"
    return None


def run(parser, argv):
    """Parse ``argv`` and run its command's ``func``; returns the exit status."""
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:
        return 0
    except Exception as exc:  # the boundary: one line and an exit status, never a traceback
        message = refusal(exc)
        if message is not None:
            print(f"error: {message}", file=sys.stderr)
            return 2
        print(f"error: internal error ({type(exc).__name__}: {str(exc)[:300]}); please report it with the command "
              "that caused it", file=sys.stderr)
        return 1

"""``python -m collector_model logs ...`` without the rest of the command line.

The full parser imports every command's science (the design study, the projects store, scipy): about 2.5 s
before any work, against 25 ms for a rerun answered from the cache. ``logs`` is parsed here with the same
``logs`` parser and boundary, each handler importing what it uses.
"""

from __future__ import annotations

from collector_model.cli import options
from collector_model.cli.boundary import run
from collector_model.cli.log_commands import add_logs_parser
from collector_model.cli.terminal import filtered_output


def build_parser():
    parser = options.Parser(prog="python -m collector_model",
                            description="Calibrate, validate and explore the crop collector power and fuel model.")
    add_logs_parser(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    return parser


def main(argv=None):
    with filtered_output():  # names from users are printed, never obeyed by the terminal
        return run(build_parser(), argv)

"""Command line: ``python -m collector_model COMMAND --help``.

The parser lists every command by name and help; a command's module (its options and handler) is imported when
that command is parsed, so that each command imports what it uses: ``validate`` neither the projects store, the
log readers, the design optimiser nor plotly, and a ``logs`` rerun answered from the cache no scipy.
"""

from __future__ import annotations

import importlib
import sys

from collector_model.cli import options
from collector_model.cli.boundary import run
from collector_model.cli.terminal import filtered_output

#: Every command, in the order ``--help`` lists them: its help, and ``module:function`` of collector_model.cli
#: adding its options and handler to its parser.
COMMANDS = {
    "calibrate": ("identify the model parameters and save them as JSON", "study_commands:add_calibrate"),
    "validate": ("simulated vs measured power and fuel of the field conditions", "study_commands:add_validate"),
    "map": ("simulate a grid of engine speed x HST displacement (long-format CSV)", "study_commands:add_map"),
    "optimum": ("fuel-optimal engine speed and displacement per travel speed", "study_commands:add_optimum"),
    "compare": ("fuel-optimal operation and fuel per hectare of scenarios, savings vs the first",
                "study_commands:add_compare"),
    "duty-cycle": ("fuel over a sequence of operating segments or along a raw field log",
                   "study_commands:add_duty_cycle"),
    "regression": ("multiple regression of a map on engine speed and travel speed", "study_commands:add_regression"),
    "optimise-design": ("scenario values minimising fuel per hectare over a work profile, under limits",
                        "design_commands:add_optimise_design"),
    "logs": ("raw 300 Hz field logs: steady-window summaries, synthetic examples", "log_commands:add_logs"),
    "projects": ("stored projects (the dashboard's database): create, list, export, import...",
                 "project_commands:add_projects"),
    "reproduce": ("the article's published numbers and statements against the tool's (study data)",
                  "reproduce_commands:add_reproduce"),
    "transient": ("engine speed, rack, torques and fuel in time under events; stall map",
                  "transient_commands:add_transient"),
    "size-engine": ("rank engines by fuel per hectare, torque reserve, stall margin, sag",
                    "transient_commands:add_size_engine"),
    "report": ("one self-contained HTML report (and PDF) of the machine, data, calibration, validation, maps, optima, "
               "scenarios and provenance", "report_commands:add_report"),
}


def _builder(where):
    """``build(parser)`` of :class:`~collector_model.cli.options.CommandParser`: imports ``module`` when called."""
    module, function = where.split(":")

    def build(parser):
        getattr(importlib.import_module(f"collector_model.cli.{module}"), function)(parser)

    return build


def build_parser():
    parser = options.Parser(prog="python -m collector_model",
                            description="Calibrate, validate and explore the crop collector power and fuel model.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (text, where) in COMMANDS.items():
        sub.add_parser(name, help=text, build=_builder(where))
    return parser


def main(argv=None):
    with filtered_output():  # names from users are printed, never obeyed by the terminal
        return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())

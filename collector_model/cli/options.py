"""The command line's argument parser and the argument types its parsers share (bad values: exit status 2, one line)."""

from __future__ import annotations

import argparse


class Parser(argparse.ArgumentParser):
    """An argument parser whose refusals are one line on stderr (exit status 2) pointing at the command's help.

    argparse's own refusal prints the whole usage first; a refused request should read as the tool's other
    refusals do.
    """

    def error(self, message):
        line = " ".join(str(message).split())
        self.exit(2, f"{self.prog}: error: {line} (see '{self.prog} --help')\n")

    def add_subparsers(self, **kwargs):
        kwargs.setdefault("parser_class", CommandParser)
        return super().add_subparsers(**kwargs)


class CommandParser(Parser):
    """The parser of a command: it refuses options it does not know itself, so the message points at its help
    (argparse hands them up to the top-level parser, whose help does not list them).

    ``build(parser)``, when given, adds the command's options and handler the first time the command is parsed or
    its help is shown: the command line lists every command without importing any command's module.
    """

    def __init__(self, *args, build=None, **kwargs):
        super().__init__(*args, **kwargs)
        self._build = build

    def built(self):
        """This parser with its command's options added (once)."""
        build, self._build = self._build, None
        if build is not None:
            build(self)
        return self

    def format_help(self):
        return super(CommandParser, self.built()).format_help()

    def format_usage(self):
        return super(CommandParser, self.built()).format_usage()

    def parse_known_args(self, args=None, namespace=None):
        self.built()
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace, extras


#: Largest random seed accepted (numpy takes any non-negative integer; 2**63 keeps seeds printable and portable).
MAX_SEED = 2**63 - 1


def seed(text):
    """A random seed: an integer from 0 to :data:`MAX_SEED`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed {text!r:.40} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seed {value} is out of range (0 to 2**63 - 1)")
    return value


def positive_int(text):
    """A whole number of at least 1 (``--workers``: 0 or a negative number is not a default)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r:.40} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is less than 1")
    return value


def unit_setting(text):
    """``[TABLE.]COLUMN=UNIT`` of ``--unit``: ``(table key or None, column, unit)``; the table, column and unit are
    checked when the tables are read (:func:`collector_model.cli.common.datasets_from_args`)."""
    target, equals, unit = str(text).partition("=")
    table, _dot, column = target.rpartition(".")
    if not equals or not column.strip() or not unit.strip():
        raise argparse.ArgumentTypeError(f"{text!r:.60} is not COLUMN=UNIT (for example fuel_rate_kg_per_h=L/h)")
    return table.strip() or None, column.strip(), unit.strip()


def memory_limit(text):
    """A worker memory limit: ``auto`` or a size such as ``4GB`` of at least what a worker runs in."""
    from collector_model.errors import InputError
    from collector_model.fieldlogs.cluster import memory_limit_bytes

    try:
        memory_limit_bytes(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--memory-limit ")) from None
    return text


def verify_mode(text):
    """How a cached log is known to be unchanged: one of :data:`collector_model.fieldlogs.archive.VERIFY_MODES`
    (checked here, so that building the parser does not import the log readers)."""
    from collector_model.fieldlogs.archive import VERIFY_MODES

    if text not in VERIFY_MODES:
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r:.40} (choose from {', '.join(map(repr, VERIFY_MODES))})")
    return text

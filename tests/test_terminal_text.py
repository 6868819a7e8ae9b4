"""What the command line prints is shown by the terminal, never obeyed: names from users lose their control,
ESC and bidirectional characters on the way out (``{U+XXXX}`` in their place)."""

from __future__ import annotations

import io
import re
import sys

import pytest
from hostile_inputs import TERMINAL_NAMES

from collector_model.cli import terminal
from collector_model.cli.main import main
from collector_model.safe_text import terminal_text

#: What a terminal would act on: C0 but tab and newline, DEL, C1, separators, bidirectional marks and controls.
OBEYED = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u2028\u2029\u202a-\u202e\u2066-\u2069]")


@pytest.fixture
def db(tmp_path, monkeypatch):
    monkeypatch.setenv("COLLECTOR_DB_URL", f"sqlite:///{tmp_path / 'terminal.sqlite'}")


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_every_character_a_terminal_acts_on_is_named_and_text_is_kept():
    acted_on = [chr(c) for c in (*range(0x20), 0x7f, *range(0x80, 0xa0), 0x61c, 0x200e, 0x200f, 0x2028, 0x2029,
                                 *range(0x202a, 0x202f), *range(0x2066, 0x206a)) if chr(c) not in "\t\n"]
    shown = terminal_text("".join(acted_on))
    assert not OBEYED.search(shown)
    assert re.findall(r"\{U\+([0-9A-F]{4})\}", shown) == [f"{ord(c):04X}" for c in acted_on]
    text = "Feld 2026\tnördlich, 北田 ≤ 1 (ok)\n"
    assert terminal_text(text) == text


@pytest.mark.parametrize("name", TERMINAL_NAMES, ids=range(len(TERMINAL_NAMES)))
def test_project_names_print_clean_in_every_projects_command(name, db, tmp_path, capsys):
    code, out, err = run(capsys, "projects", "create", name)
    assert code == 0, err
    project_id = out.strip()
    expected = terminal_text(" ".join(name.split()))  # the store keeps a name's words, one space apart
    zipped = tmp_path / "p.zip"
    printed = [run(capsys, "projects", "list")[1], run(capsys, "projects", "show", project_id)[1],
               run(capsys, "projects", "export", project_id, "--out", zipped)[1],
               run(capsys, "projects", "import", zipped)[1],  # the zip's name, as a new project
               run(capsys, "projects", "rename", project_id, name + " 2")[1], run(capsys, "projects", "list")[1],
               run(capsys, "projects", "delete", project_id, "--yes")[1]]
    for out in printed:
        assert not OBEYED.search(out), repr(out)
    assert expected in printed[0] and expected + " 2" in printed[5] and expected in printed[6]
    assert printed[5].count(expected) == 2  # the imported copy too


def test_a_file_name_in_an_error_prints_clean(tmp_path, capsys):
    path = tmp_path / "field\x1b]0;owned\x07\u202e.csv"
    path.write_text("not,a\nfield,table\n")
    code, out, err = run(capsys, "validate", "--field", path)
    assert code == 2
    assert "field{U+001B}]0;owned{U+0007}{U+202E}.csv" in err and not OBEYED.search(out + err), err


def test_the_streams_are_filtered_only_while_a_command_runs():
    out = io.StringIO()
    saved = sys.stdout
    sys.stdout = out
    try:
        with terminal.filtered_output():
            sys.stdout.writelines(["a\x1b[2J", "b\n"])
            assert terminal.unfiltered(sys.stdout) is out  # where a progress bar draws
            assert sys.stdout.getvalue() == "a{U+001B}[2Jb\n"
        assert sys.stdout is out and terminal.unfiltered(out) is out
    finally:
        sys.stdout = saved

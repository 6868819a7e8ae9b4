"""Upload budgets: each slot's byte limit is checked on the size the browser reports, before a file is read."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest
from test_app import new_app, open_page, state
from test_app_hardening import upload

from collector_model.budget import MAX_PARSE_BYTES
from collector_model.cli.main import build_parser
from collector_model.errors import InputError
from collector_model.inputs.documents import MAX_DOCUMENT_BYTES
from collector_model.workbench.staging import UPLOAD_SLOTS, check_upload_size, max_upload_mb

ROOT = Path(__file__).resolve().parent.parent
PAGE_SLOTS = {"field", "hydraulic", "no_load", "full_load", "hst_reference", "machine", "calibration", "scenario",
              "profile", "logs", "project"}


def test_every_upload_slot_has_a_budget():
    assert set(UPLOAD_SLOTS) == PAGE_SLOTS
    assert {k: limit for k, (limit, _) in UPLOAD_SLOTS.items() if limit != MAX_PARSE_BYTES} == dict.fromkeys(
        ("machine", "calibration", "scenario"), MAX_DOCUMENT_BYTES)


@pytest.mark.parametrize("slot", sorted(PAGE_SLOTS))
def test_size_at_the_limit_is_read_and_one_byte_more_refused(slot):
    limit, _ = UPLOAD_SLOTS[slot]
    check_upload_size(slot, "f.csv", limit)
    check_upload_size(slot, "f.csv", 0)
    with pytest.raises(InputError) as info:
        check_upload_size(slot, "big <b>x</b>.csv", limit + 1)
    text = str(info.value)
    assert "\n" not in text
    assert info.value.file == "big <b>x</b>.csv"
    assert f"{limit + 1:,} bytes" in text and f"than the {limit:,} bytes" in text, text


def test_refusal_names_the_size_in_megabytes_and_what_to_do():
    with pytest.raises(InputError, match=r"file 'day.csv': the file has 350,000,000 bytes \(350\.0 MB\), more than the "
                                         r"200,000,000 bytes \(200 MB\).*`python -m collector_model logs summarize LOG\.csv`"):
        check_upload_size("logs", "day.csv", 350_000_000)
    with pytest.raises(InputError, match=r"1,000,000 bytes \(1 MB\).*no larger one is read anywhere"):
        check_upload_size("calibration", "c.json", 2_000_000)


@pytest.mark.parametrize("slot", sorted(k for k, (_, hint) in UPLOAD_SLOTS.items() if "`" in hint))
def test_the_commands_named_for_larger_files_exist(slot, capsys):
    """Every command a refusal names is one the command line has, with the option it names."""
    for command in re.findall(r"`python -m collector_model ([^`]+)`", UPLOAD_SLOTS[slot][1]):
        words = command.split()
        subcommand = [w for w in words if re.fullmatch(r"[a-z][a-z-]*", w)]
        options = [w for w in words if w.startswith("--")]
        with pytest.raises(SystemExit) as info:
            build_parser().parse_args([*subcommand, "--help"])
        assert info.value.code == 0
        shown = capsys.readouterr().out
        assert all(re.search(rf"(?<![\w-]){re.escape(o)}\b", shown) for o in options), (command, shown[:300])


def test_streamlit_limit_is_the_largest_budget():
    config = tomllib.loads((ROOT / ".streamlit" / "config.toml").read_text())
    mib = config["server"]["maxUploadSize"]
    assert mib == max_upload_mb()
    largest = max(limit for limit, _ in UPLOAD_SLOTS.values())
    assert (mib - 1) * 2**20 < largest <= mib * 2**20  # Streamlit never refuses a file a slot reads
    assert "COPY .streamlit ./.streamlit" in (ROOT / "Dockerfile").read_text()
    assert 'cd "$(dirname "$0")"' in (ROOT / "setup.sh").read_text()  # streamlit runs where .streamlit/ is


@pytest.mark.parametrize("page,key,slot,name", [
    ("data", "upload_machine", "machine", "huge machine.toml"),
    ("calibration", "upload_calibration", "calibration", "huge.json"),
    ("scenarios", "upload_scenario", "scenario", "huge.toml"),
])
def test_oversized_document_is_refused_unread_and_the_data_kept(page, key, slot, name):
    at = open_page(new_app(), page)
    before = state(at)
    size = UPLOAD_SLOTS[slot][0] + 1
    errors = upload(at, key, name, b"#" * size, "application/octet-stream")
    assert any(f"file '{name}'" in e and f"{size:,} bytes" in e and "1,000,000 bytes" in e for e in errors), errors
    assert state(at) is before
    assert not at.exception

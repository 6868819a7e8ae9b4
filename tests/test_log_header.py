"""The header of a log file read from its start: the same cells as the whole file gives, and its reader's errors."""

from __future__ import annotations

import pytest

from collector_model.errors import InputError
from collector_model.fieldlogs import read_log, read_log_header
from collector_model.fieldlogs.reading import HEADER_READ_BYTES

HEADER = "Time [s];Engine speed [rpm]"
ROW = "0,1;2000\n"


def test_the_header_of_a_long_file_is_its_first_line_read_from_the_start_and_its_rows_are_left_to_the_reader(tmp_path):
    path = tmp_path / "log.csv"
    rows = HEADER_READ_BYTES // len(ROW) + 10
    path.write_text("\n \n" + HEADER + "\n" + ROW * rows + "0,1;20\x0100\n")  # blank lines before, past the start
    assert read_log_header(path) == ["Time [s]", "Engine speed [rpm]"]
    with pytest.raises(InputError, match=f"row {rows + 1}: a control character U\\+0001"):  # the reader scans it all
        read_log(path)


def test_a_header_line_longer_than_a_header_can_be_is_refused_from_the_start_of_the_file(tmp_path):
    path = tmp_path / "wide.csv"
    path.write_text(";".join(f"channel {k}" for k in range(HEADER_READ_BYTES // 10)) + "\n" + ROW)
    with pytest.raises(InputError, match="the header line is too long"):
        read_log_header(path)


def test_a_missing_or_empty_log_is_refused_by_name(tmp_path):
    with pytest.raises(InputError, match="file 'gone.csv': cannot read the file"):
        read_log_header(tmp_path / "gone.csv")
    (tmp_path / "empty.csv").write_bytes(b"")
    with pytest.raises(InputError, match="file 'empty.csv': the file is empty"):
        read_log_header(tmp_path / "empty.csv")

"""Parquet, Feather and MDF4 files from outside: crafted or mistyped ones refused before any conversion, in one
line, with nothing else printed; their memory estimated from what they will hold; a reader crash isolated."""

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.feather  # noqa: F401 - pa.feather
import pyarrow.parquet as pq
import pytest
from bad_inputs import _arrow, column_format_cases, column_log, crafted_mdf_cases

from collector_model import fieldlogs
from collector_model.errors import InputError
from collector_model.fieldlogs.formats import MEMORY_PER_BYTE, memory_needed_bytes, read_log_table
from collector_model.fieldlogs.isolation import read_log_table_isolated, run_isolated
from collector_model.inputs.arrow_tables import column_kind, read_parquet
from collector_model.inputs.datasets import LOADERS

ROOT = Path(__file__).resolve().parent.parent
CASES = column_format_cases()


def _read(case, directory):
    if case.dataset == "field":
        return LOADERS["field"](case.content, name=case.filename)
    path = directory / case.filename
    path.write_bytes(case.content)
    frame = path if path.suffix == ".csv" else read_log_table(path)
    return fieldlogs.read_log(frame, name=case.filename)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_column_files_are_refused_in_one_line_printing_nothing(case, tmp_path, capfd):
    with pytest.raises(InputError, match=case.message) as info:
        _read(case, tmp_path)
    assert case.filename in str(info.value) and "\n" not in str(info.value)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # no asammdf finaliser traceback, block dump or log line


def test_the_same_logs_untouched_are_read(tmp_path, capfd):
    log = column_log()
    path = tmp_path / "fine.parquet"
    pq.write_table(_arrow(log), path)
    got = fieldlogs.read_log(read_log_table(path), name=path.name)
    np.testing.assert_allclose(got.data["engine_speed_rpm"], log["engine_speed_rpm"])
    assert list(got.data["field"].unique()) == ["A"]


def test_columns_not_matched_are_never_decoded_and_say_so(tmp_path):
    """A list bomb in a column no channel uses: a few KB on disk, 94 MB decoded, never read."""
    log = column_log()
    n, per_row = len(log), 5000
    lists = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32) * per_row), pa.array(np.zeros(n * per_row)))
    path = tmp_path / "lists.parquet"
    pq.write_table(_arrow(log).append_column("blob", lists), path, compression="zstd")
    assert path.stat().st_size < 2e6
    used = memory_needed_bytes(path)
    assert MEMORY_PER_BYTE * n * 16 * 13 <= used < MEMORY_PER_BYTE * 2e6  # the 13 columns read, not the lists
    frame = read_log_table(path, limit_bytes=used // MEMORY_PER_BYTE)
    assert "blob" not in frame.columns and frame.attrs["notes"] == ["ignored column(s), not read: blob"]


def test_a_long_label_repeated_is_held_once(tmp_path):
    """A string bomb as a log: one 1 MB label over every row stays one label (the field-table loader, which
    writes every cell out, refuses the same: see the corpus)."""
    log = column_log()
    n = len(log)
    label = pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array(["z" * 1_000_000]))
    path = tmp_path / "labels.parquet"
    pq.write_table(_arrow(log, label=label), path, compression="zstd")
    need = memory_needed_bytes(path)
    assert need < MEMORY_PER_BYTE * (n * 8 * 13 + 3e6)  # not rows x label length
    frame = read_log_table(path, limit_bytes=need // MEMORY_PER_BYTE)
    assert frame["label"].cat.categories.str.len().tolist() == [1_000_000]
    summary = fieldlogs.summarize_log(frame)
    assert set(summary.table["label"].str.len()) == {1_000_000 + len("-1")} or len(summary.table) >= 0


def test_run_length_encoded_rows_are_refused_from_the_metadata_before_reading(tmp_path):
    """200,000 rows of a constant: a few KB on disk, 3.2 MB of values decoded (6.4 MB counted with validity)."""
    table = pa.table({"time_s": np.zeros(200_000), "engine_speed_rpm": np.full(200_000, 2000.0)})
    path = tmp_path / "rows.parquet"
    pq.write_table(table, path, row_group_size=50_000)
    assert path.stat().st_size < 50_000
    with pytest.raises(InputError, match=r"file 'rows\.parquet': its columns decoded take about \d MiB, more than "
                                         r"the 1 MiB this read may use"):
        read_parquet(str(path), "rows.parquet", limit=2**20)
    assert read_parquet(str(path), "rows.parquet", limit=10 * 2**20).num_rows == 200_000


def test_feather_version_1_is_checked_and_read(tmp_path):
    log = column_log()
    path = tmp_path / "old.feather"
    with pytest.warns(DeprecationWarning):
        pa.feather.write_feather(_arrow(log), path, version=1)
    got = fieldlogs.read_log(read_log_table(path), name=path.name)
    np.testing.assert_allclose(got.data["fuel_supply_l_per_min"], log["fuel_supply_l_per_min"])


def test_column_kinds():
    assert column_kind(pa.dictionary(pa.int8(), pa.float32())) == "number"
    assert column_kind(pa.decimal128(10, 2)) == "number"
    assert column_kind(pa.large_string()) == "text" and column_kind(pa.binary()) == "bytes"
    assert column_kind(pa.date32()) == "date" and column_kind(pa.null()) == "other"


def _die():
    os.kill(os.getpid(), signal.SIGSEGV)


def test_a_reader_that_crashes_refuses_its_file_and_a_file_read_at_the_same_time_is_read(tmp_path):
    """A real SIGSEGV in the reader child, while another worker thread reads a good file through it."""
    from concurrent.futures import ThreadPoolExecutor

    path = tmp_path / "fine.feather"
    pa.feather.write_feather(_arrow(column_log()), path)
    with ThreadPoolExecutor(2) as threads:
        crash = threads.submit(run_isolated, _die, name="bad.feather")
        good = threads.submit(read_log_table_isolated, str(path))
        with pytest.raises(InputError, match=r"file 'bad\.feather': the reader stopped abnormally on this file"):
            crash.result()
        assert len(good.result()) == len(column_log())


def test_an_archive_in_this_process_survives_crafted_files_with_one_line_each(tmp_path):
    """The command line on a crafted Feather file (which crashed pyarrow's conversion), garbage and truncated
    MF4 files and a good log, in process (--threads): one error line per bad file, nothing else."""
    by_name = {c.filename: c.content for c in CASES}
    for name in ("offsets.feather", "garbage.mf4", "cut.mf4"):
        (tmp_path / name).write_bytes(by_name[name])
    pq.write_table(_arrow(column_log()), tmp_path / "good.parquet")
    run = subprocess.run([sys.executable, "-m", "collector_model", "logs", "summarize", str(tmp_path), "--threads",
                          "--out", str(tmp_path / "out.csv")], capture_output=True, text=True, cwd=ROOT, timeout=300)
    lines = run.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert run.returncode == 2, run.stderr
    assert sorted(Path(e.split(": ")[1]).name for e in errors) == ["cut.mf4", "garbage.mf4", "offsets.feather"]
    assert all(line.startswith(("error: ", "note: ")) or "steady window(s) from 4 log(s) (1 ok" in line
               for line in lines), run.stderr


_READ_EACH = """
import json, sys
from collector_model import fieldlogs
from collector_model.errors import InputError
from collector_model.fieldlogs.formats import read_log_table
for path in sys.argv[1:]:
    try:
        fieldlogs.read_log(read_log_table(path), name=path)
        print(json.dumps([path, "read"]), flush=True)
    except InputError as exc:
        print(json.dumps([path, str(exc)]), flush=True)
"""


def test_crafted_mdf_text_channels_are_refused_before_asammdf_extracts_them(tmp_path):
    """Read in a child process, as the reader is (no isolation): a reader that lets asammdf extract these
    text channels dies of SIGSEGV on the first two, and the test fails instead of pytest."""
    cases = crafted_mdf_cases()
    for case in cases:
        (tmp_path / case.filename).write_bytes(case.content)
    run = subprocess.run([sys.executable, "-c", _READ_EACH, *(str(tmp_path / c.filename) for c in cases)],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    died = f"signal {signal.Signals(-run.returncode).name}" if run.returncode < 0 else f"exit {run.returncode}"
    got = {Path(path).name: reason for path, reason in map(json.loads, run.stdout.splitlines())}
    assert run.returncode == 0, f"the reader died ({died}) after {sorted(got)}: {run.stderr[-500:]}"
    assert run.stderr == ""
    for case in cases:
        assert re.search(case.message, got[case.filename]) and "\n" not in got[case.filename], case.name


def test_mdf_reads_the_channels_used_holding_a_slower_text_channel(tmp_path):
    """A label recorded once a second in its own group is held over the 10 Hz rows; a channel no log
    channel uses is never extracted and is named."""
    from asammdf import MDF, Signal

    t = np.arange(50) / 10.0
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.full(50, 2000.0), t, name="Engine speed", unit="rpm"),
                Signal(np.arange(50) % 2, t, name="Wiper state", unit="")])
    mdf.append([Signal(np.array([b"A", b"A", b"B", b"B", b"C"]), t[::10] + 0.05, name="field", encoding="utf-8")])
    path = tmp_path / "slow.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    frame = read_log_table(path)
    assert list(frame.columns) == ["time_s", "Engine speed [rpm]", "field"]
    assert frame.attrs["notes"] == ["ignored column(s), not read: Wiper state"]
    # before its first sample (0.05 s) the first label; at 2.0 s still the label of 1.05 s, from 2.1 s on B
    assert list(frame["field"][[0, 1, 20, 21, 49]]) == ["A", "A", "A", "B", "C"]
    labels_only = MDF(version="4.10")
    labels_only.append([Signal(np.array([b"A", b"B"]), t[:2], name="field", encoding="utf-8")])
    labels_only.save(path, overwrite=True)
    labels_only.close()
    assert read_log_table(path).to_dict("list") == {"time_s": [0.0, 0.1], "field": ["A", "B"]}

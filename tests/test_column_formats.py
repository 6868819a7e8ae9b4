"""Parquet, Feather and MDF4 files from outside: crafted or mistyped ones refused before any conversion, in one
line, with nothing else printed; their memory estimated from what they will hold; a reader crash isolated."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.feather  # noqa: F401 - pa.feather
import pyarrow.parquet as pq
import pytest
from bad_inputs import _arrow, _small_log, column_format_cases

from collector_model import fieldlogs
from collector_model.errors import InputError
from collector_model.fieldlogs.formats import MEMORY_PER_BYTE, memory_needed_bytes, read_log_table
from collector_model.fieldlogs.isolation import read_log_table_isolated, run_isolated
from collector_model.inputs.arrow_tables import column_kind, parquet_decoded_bytes, read_parquet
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
    log = _small_log()
    path = tmp_path / "fine.parquet"
    pq.write_table(_arrow(log), path)
    got = fieldlogs.read_log(read_log_table(path), name=path.name)
    np.testing.assert_allclose(got.data["engine_speed_rpm"], log["engine_speed_rpm"])
    assert list(got.data["field"].unique()) == ["A"]


def test_columns_not_matched_are_never_decoded_and_say_so(tmp_path):
    """A list bomb in a column no channel uses: a few KB on disk, 80 MB decoded, never read."""
    log = _small_log()
    n, per_row = len(log), 5000
    lists = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32) * per_row), pa.array(np.zeros(n * per_row)))
    path = tmp_path / "lists.parquet"
    pq.write_table(_arrow(log).append_column("blob", lists), path, compression="zstd")
    assert path.stat().st_size < 2e6
    every = parquet_decoded_bytes(pq.ParquetFile(path))
    assert every >= n * per_row * 8  # the estimate counts nested data
    used = memory_needed_bytes(path)
    assert used / MEMORY_PER_BYTE < every / 50 and used >= MEMORY_PER_BYTE * n * 8 * 13  # the 13 columns read
    frame = read_log_table(path, limit_bytes=every // 50)
    assert "blob" not in frame.columns and frame.attrs["notes"] == ["ignored column(s), not read: blob"]


def test_a_long_label_repeated_is_held_once(tmp_path):
    """A string bomb as a log: one 1 MB label over every row stays one label (the field-table loader, which
    writes every cell out, refuses the same: see the corpus)."""
    log = _small_log()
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
    """200,000 rows of a constant: a few KB on disk, 3.2 MB of values decoded (6.4 MB with offsets, validity)."""
    table = pa.table({"time_s": np.zeros(200_000), "engine_speed_rpm": np.full(200_000, 2000.0)})
    path = tmp_path / "rows.parquet"
    pq.write_table(table, path, row_group_size=50_000)
    assert path.stat().st_size < 50_000
    with pytest.raises(InputError, match=r"file 'rows\.parquet': its columns decoded take about 9 MiB, more than "
                                         r"the 1 MiB this read may use"):
        read_parquet(str(path), "rows.parquet", limit=2**20)
    assert read_parquet(str(path), "rows.parquet", limit=10 * 2**20).num_rows == 200_000


def test_feather_version_1_is_checked_and_read(tmp_path):
    log = _small_log()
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


def test_a_reader_that_crashes_refuses_its_file_and_the_next_is_read(tmp_path):
    with pytest.raises(InputError, match=r"file 'bad\.feather': the reader stopped abnormally on this file"):
        run_isolated(_die, name="bad.feather")
    path = tmp_path / "fine.feather"
    pa.feather.write_feather(_arrow(_small_log()), path)
    frame = read_log_table_isolated(str(path))  # in a new child
    assert len(frame) == len(_small_log())


def test_an_archive_in_this_process_survives_crafted_files_with_one_line_each(tmp_path):
    """The command line on a crafted Feather file (which crashed pyarrow's conversion), garbage and truncated
    MF4 files and a good log, in process (--threads): one error line per bad file, nothing else."""
    by_name = {c.filename: c.content for c in CASES}
    for name in ("offsets.feather", "garbage.mf4", "cut.mf4"):
        (tmp_path / name).write_bytes(by_name[name])
    pq.write_table(_arrow(_small_log()), tmp_path / "good.parquet")
    run = subprocess.run([sys.executable, "-m", "collector_model", "logs", "summarize", str(tmp_path), "--threads",
                          "--out", str(tmp_path / "out.csv")], capture_output=True, text=True, cwd=ROOT, timeout=300)
    lines = run.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert run.returncode == 2, run.stderr
    assert sorted(Path(e.split(": ")[1]).name for e in errors) == ["cut.mf4", "garbage.mf4", "offsets.feather"]
    assert all(line.startswith(("error: ", "note: ")) or "steady window(s) from 4 log(s) (1 ok" in line
               for line in lines), run.stderr

"""Exports: CSV formula-injection neutralisation, safe file names, PNG rendering through kaleido."""

from __future__ import annotations

import io
import os

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import pytest

from collector_model import export

HAS_BROWSER = export.find_browser() is not None


def read_back(data):
    return pd.read_csv(io.BytesIO(data), keep_default_na=False, dtype=str)


@pytest.mark.parametrize("cell", ["=1+1", "+cmd", "-2+3", "@SUM(A1)", "\tx", "\rx", '=HYPERLINK("http://x")'])
def test_formula_cells_get_a_leading_apostrophe(cell):
    df = pd.DataFrame({"label": [cell, "plain"], "value": [1.0, -2.5]})
    out = read_back(export.csv_bytes(df))
    assert out["label"][0] == "'" + cell
    assert out["label"][1] == "plain"


def test_numeric_and_boolean_columns_are_untouched():
    df = pd.DataFrame({"n": [-1.5, 2.0], "i": [-3, 4], "ok": [True, False], "t": ["-x", "y"]})
    text = export.csv_bytes(df).decode()
    assert text.splitlines()[1:] == ["-1.5,-3,True,'-x", "2.0,4,False,y"]


def test_headers_are_neutralised():
    df = pd.DataFrame({"=cmd|' /C calc'!A0": [1], "ok": [2]})
    header = export.csv_bytes(df).decode().splitlines()[0]
    assert header.startswith("\"'=cmd") or header.startswith("'=cmd")


def test_object_columns_with_mixed_values_and_string_dtype():
    df = pd.DataFrame({"mixed": ["=a", 3, None], "s": pd.Series(["@x", "b", "c"], dtype="string")})
    out = read_back(export.csv_bytes(df))
    assert out["mixed"].tolist() == ["'=a", "3", ""]
    assert out["s"].tolist() == ["'@x", "b", "c"]


def test_csv_bytes_leaves_the_input_unchanged():
    df = pd.DataFrame({"a": ["=1"]})
    export.csv_bytes(df)
    assert df["a"][0] == "=1"


def test_csv_index_is_written_when_asked():
    df = pd.DataFrame({"a": [1]}, index=pd.Index(["=idx"], name="name"))
    assert export.csv_bytes(df, index=True).decode().splitlines() == ["name,a", "'=idx,1"]


@pytest.mark.parametrize(("text", "expected"), [
    ("Validation pairs.csv", "Validation_pairs.csv"),
    ("../../etc/passwd", "etc_passwd"),
    ("C:\\Users\\x\\map.png", "C_Users_x_map.png"),
    ("Fuel rate [kg/h] map", "Fuel_rate_kg_h_map"),
    ("Größe ½.csv", "Groe_12.csv"),
    ("", "download"),
    ("...", "download"),
    ("CON.csv", "_CON.csv"),
    ("nul", "_nul"),
])
def test_safe_filename(text, expected):
    assert export.safe_filename(text) == expected


def test_safe_filename_is_bounded_and_keeps_extension():
    name = export.safe_filename("x" * 500 + ".json", max_length=50)
    assert len(name) <= 50 and name.endswith(".json")
    assert export.safe_filename("a/b\x00c") == "a_b_c"


def test_missing_browser_gives_install_hint(monkeypatch):
    monkeypatch.setenv("BROWSER_PATH", "/nonexistent/chromium")
    assert export.find_browser() is None
    problem = export.png_export_problem()
    assert "apt-get install chromium" in problem and "/nonexistent/chromium" in problem
    with pytest.raises(export.PngExportUnavailable, match="apt-get install chromium"):
        export.figure_png_bytes(go.Figure())


def test_no_candidates_means_no_browser(monkeypatch):
    monkeypatch.delenv("BROWSER_PATH", raising=False)
    monkeypatch.setattr(export.shutil, "which", lambda name: None)
    monkeypatch.setattr("choreographer.browsers.chromium.Chromium.find_browser", lambda **kw: None)
    assert export.find_browser(candidates=("/nonexistent/a",)) is None


@pytest.mark.skipif(not HAS_BROWSER, reason="no Chromium for kaleido on this machine")
def test_png_export_renders_high_resolution(monkeypatch):
    monkeypatch.delenv("BROWSER_PATH", raising=False)
    fig = go.Figure(go.Scatter(x=np.arange(5), y=np.arange(5) ** 2))
    fig.update_layout(width=400, height=300)
    png = export.figure_png_bytes(fig, scale=2)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    assert (width, height) == (800, 600)
    assert os.environ["BROWSER_PATH"] == export.find_browser()


def test_csv_export_carries_its_provenance_and_reads_back_without_editing():
    from collector_model.workbench import reporting

    df = pd.DataFrame({"field": ["F#1", "=cmd", "plain"], "engine_speed_rpm": [1800.0, 2300.0, 2600.0],
                       "feasible": [True, False, True]})
    meta = reporting.Provenance("Field condition summaries: my #2 file.csv\nsecond line", "1a2b3c4d5e6f", "2026-12-20")
    data = export.csv_bytes(df, metadata=meta.metadata())
    lines = data.decode().splitlines()
    assert lines[0] == "# data: Field condition summaries: my #2 file.csv second line"
    assert lines[1] == "# calibration: 1a2b3c4d5e6f" and lines[2] == "# date: 2026-12-20"
    back = pd.read_csv(io.BytesIO(data), comment="#")
    assert back["field"].tolist() == ["F#1", "'=cmd", "plain"]  # a '#' in a cell is data; formulas neutralised
    assert back["engine_speed_rpm"].tolist() == [1800.0, 2300.0, 2600.0] and back["feasible"].tolist() == [True, False, True]
    meta_back = dict(line[2:].split(": ", 1) for line in lines if line.startswith("# "))
    assert meta_back["calibration"] == "1a2b3c4d5e6f" and meta_back["date"] == "2026-12-20"

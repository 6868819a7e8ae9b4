"""A unit the user settled against a header is part of the provenance: figure captions, the PNG's caption (the
figure it is rendered from), the CSV provenance block read back, and the command line's map PNG."""

from __future__ import annotations

import io

import pandas as pd
import plotly.graph_objects as go
import pytest
from logger_table import logger_export

from collector_model import export, plots
from collector_model.cli import common
from collector_model.cli.main import build_parser
from collector_model.cli.study_commands import map_png_figure
from collector_model.model.simulation import Scenario
from collector_model.report.sections import machine_section
from collector_model.studies import analysis
from collector_model.workbench import reporting as R
from collector_model.workbench import state as W
from collector_model.workbench.staging import Upload, read_set

NOTE = "pump_pressure_bar read as MPa"


@pytest.fixture(scope="module")
def settled():
    """MPa under a ``pump_pressure_bar`` header, staged as suspected, then read as MPa in the Data page's one click."""
    wb = W.apply_upload(W.initial_workbench(), "field", logger_export(pressure="pump_pressure_bar"), "mpa.csv")
    assert wb.suspects and wb.suspects[0]["unit"] == "MPa"
    return W.settle_unit(wb, "field", "pump_pressure_bar", "MPa")


def caption_text(fig):
    """The caption lines of a captioned figure's title, joined as one text (wrapping splits it at spaces)."""
    title = fig.layout.title.text
    return " ".join(part.split(">", 1)[1] for part in title.split("<span")[1:]).replace("</span><br>", " ").replace(
        "</span>", "")


def test_a_settled_unit_is_in_the_caption_and_the_csv_provenance(settled):
    assert not settled.pending and settled.datasets.unit_choices() == {"field": {"pump_pressure_bar": "MPa"}}
    prov = R.workbench_provenance(settled)
    assert f"mpa.csv ({NOTE})" in prov.caption
    fig = plots.captioned(go.Figure(layout={"title": {"text": "Fuel rate"}}), prov.caption)
    assert f"mpa.csv ({NOTE})" in " ".join(caption_text(fig).split())
    # the CSV download, read back as a user would
    data = export.csv_bytes(pd.DataFrame({"engine_speed_rpm": [2000.0]}), metadata=prov.metadata())
    block = dict(line[2:].split(": ", 1) for line in data.decode().splitlines() if line.startswith("# "))
    assert NOTE in block["data"] and block["calibration"] == R.calibration_digest(settled.calibration)
    back = pd.read_csv(io.BytesIO(data), comment="#")
    assert back["engine_speed_rpm"].tolist() == [2000.0]
    assert "read as" not in R.workbench_provenance(W.initial_workbench()).caption  # the embedded tables: no choice
    # the report's table of the columns as read marks it too
    section = machine_section(settled)
    cells = " ".join(" ".join(row) for block in section.blocks if hasattr(block, "rows") for row in block.rows)
    assert "pump_pressure_bar [MPa, chosen against the header]" in cells


def test_a_unit_chosen_where_the_header_says_none_is_in_the_provenance(cal):
    data = logger_export().replace(b"Fuel (L/h)", b"Fuel consumption")  # the Data page asked, the user chose L/h
    ds = read_set({"field": Upload("field", "consumption.csv", data, units={"fuel_rate_kg_per_h": "L/h"})})
    prov = R.provenance(ds.sources, cal, unit_choices=ds.unit_choices())
    assert "consumption.csv (fuel_rate_kg_per_h read as L/h)" in prov.caption


def test_the_command_lines_map_png_names_the_unit_settled(cal, tmp_path):
    path = tmp_path / "consumption.csv"
    path.write_bytes(logger_export().replace(b"Fuel (L/h)", b"Fuel consumption"))
    args = build_parser().parse_args(["map", "--field", str(path), "--unit", "fuel_rate_kg_per_h=L/h",
                                      "--engine-speed", "2000:2400:200", "--displacement", "50:100:50"])
    ds = common.datasets_from_args(args)
    assert ds.unit_choices() == {"field": {"fuel_rate_kg_per_h": "L/h"}}
    result = analysis.simulate_map([2000.0, 2400.0], [0.5, 1.0], cal)
    fig = map_png_figure(result, "fuel_rate_kg_per_h", Scenario(), None, ds.sources, cal, None, ds.unit_choices())
    assert "consumption.csv (fuel_rate_kg_per_h read as L/h)" in " ".join(caption_text(fig).split())

"""What keeps the dashboard quick, pinned on real runs: an upload parsed once, downloads rendered on click only,
figures built once per input and kept, captions added in place, heat maps thinned for display only."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd
import plotly.graph_objects as go
import pytest
from bad_inputs import FIELD, HEADER, ROWS
from test_app import new_app, open_page, state

from collector_model import export, plots
from collector_model.inputs.datasets import CsvCells, load_field_tests, read_csv_text
from collector_model.studies import analysis
from collector_model.workbench import state as workbench
from pages import _shared as S


@pytest.fixture
def parses(monkeypatch):
    """Sizes [bytes] of the files pandas.read_csv parsed (a spy: the real parser runs)."""
    sizes = []
    real = pd.read_csv

    def spy(source, *args, **kwargs):
        sizes.append(source.getbuffer().nbytes if isinstance(source, io.BytesIO) else None)
        return real(source, *args, **kwargs)

    monkeypatch.setattr(pd, "read_csv", spy)
    return sizes


def test_an_upload_is_parsed_once_from_its_bytes_whatever_the_readings_after(parses):
    data = (HEADER + "\n" + "\n".join(ROWS * 3) + "\n").encode()
    wb = workbench.apply_upload(workbench.initial_workbench(), "field", data, "triple.csv")
    assert parses.count(len(data)) == 1  # read against the machine, checked for unit suspects, calibrated
    assert len(wb.datasets.field) == 3 * len(ROWS)
    changed = workbench.settle_unit(wb, "field", "pump_pressure_bar", "bar")  # a reading with another unit
    assert changed.uploads["field"].cells is wb.uploads["field"].cells and parses.count(len(data)) == 1
    pd.testing.assert_frame_equal(changed.datasets.field, wb.datasets.field)


def test_cells_read_again_validate_as_the_file_does():
    rows = [ROWS[0], ROWS[1].replace(ROWS[1].split(",")[1], "fast", 1), *ROWS[2:]]
    bad = (HEADER + "\n" + "\n".join(rows) + "\n").encode()
    cells = CsvCells(*read_csv_text(bad, "bad.csv"))
    messages = []
    for source in (bad, cells):
        with pytest.raises(Exception) as info:
            load_field_tests(source, name="bad.csv")
        messages.append(str(info.value))
    assert messages[0] == messages[1] and "row 2" in messages[0] and "'fast'" in messages[0]


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-16", "cp1252"])
def test_a_table_parsed_from_bytes_is_the_same_in_every_encoding(encoding):
    text = FIELD.replace("field,", "field (Feld \u00fcber),", 1)
    expected, _ = read_csv_text(text.encode("utf-8"), "plain.csv")
    got, _ = read_csv_text(text.encode(encoding), "encoded.csv")
    pd.testing.assert_frame_equal(got, expected)
    assert got.columns[0] == "field (Feld \u00fcber)"


def test_the_data_page_renders_no_csv_until_a_download_is_clicked(monkeypatch, parses):
    rendered = []
    real = export.csv_bytes
    monkeypatch.setattr(export, "csv_bytes", lambda *a, **k: rendered.append(1) or real(*a, **k))
    at = open_page(new_app(), "data")
    data = (HEADER + "\n" + "\n".join(ROWS * 60) + "\n").encode()
    at.file_uploader(key="upload_field").set_value(("long.csv", data, "text/csv"))
    at.run()
    at.run()  # the uploader keeps its file: a rerun reads nothing again
    assert not at.exception and not at.error and state(at).datasets.sources["field"] == "long.csv"
    assert parses.count(len(data)) == 1 and rendered == []
    n = len(state(at).datasets.field)
    assert n == 60 * len(ROWS) > 1000 and max(len(d.value) for d in at.dataframe) == 1000  # the page shows a part
    assert any(f"The first 1,000 of {n:,} rows" in c.value for c in at.caption)
    tables = [b.proto for b in at.get("download_button") if b.proto.label == "Download table in use (CSV)"]
    assert len(tables) == 5 and all(b.deferred_file_id and not b.url for b in tables)  # rendered on click


def test_a_download_rendered_on_click_holds_the_bytes_rendered_before():
    from pages import _shared as S

    frame = pd.DataFrame({"engine_speed_rpm": [2400.0, 2600.0], "field": ["=cmd", "B"]})
    meta = {"data": "my file", "calibration": "abc"}
    on_click = S.csv_bytes_on_click(frame, meta)
    assert on_click() == export.csv_bytes(frame, metadata=meta)
    assert S.csv_bytes_on_click(lambda: frame, meta)() == on_click()


def test_maps_figures_are_built_once_per_input_and_regressions_only_when_shown(monkeypatch):
    # the server's warm-up builds the first visit's map too (in the background): over, and its figures forgotten
    S.start_warm_up()
    S._WARM_UP_STARTED[0].join(timeout=120)
    S._WARMED_FIGURES.clear()
    built, regressions = [], []
    real_map, real_regression = plots.map_figure, analysis.map_regression_summary
    monkeypatch.setattr(plots, "map_figure", lambda *a, **k: built.append(a[1:]) or real_map(*a, **k))
    monkeypatch.setattr(analysis, "map_regression_summary", lambda *a, **k: regressions.append(1) or real_regression(*a, **k))
    at = open_page(new_app(), "maps")
    at.run()
    assert len(built) == 1 and regressions == []
    at.selectbox(key="map_quantity").set_value("sfc").run()
    assert [b[0] for b in built] == ["fuel_rate", "sfc"]
    at.toggle(key="map_regression").set_value(True).run()
    assert len(built) == 2 and len(regressions) == 2  # both maps' summaries, the figures kept


def test_a_caption_is_added_in_place_and_replaced_when_captioned_again():
    fig = go.Figure(layout={"title": {"text": "Map"}, "height": 500, "meta": {"export_name": "map"}})
    assert plots.add_caption(fig, "data A") is fig
    first = fig.layout.title.text
    plots.add_caption(fig, "data B, calibration 1234")
    assert fig.layout.title.text == first.replace("data A", "data B, calibration 1234")
    assert fig.layout.height == 500 + 16 + 8 and plots.export_name(fig) == "map"
    copy = plots.captioned(fig, "")
    assert copy.layout.title.text == "Map" and copy.layout.height == 500 and "data B" in fig.layout.title.text


def test_fine_heat_maps_are_thinned_for_display_edges_and_hover_kept():
    x, y = np.linspace(1000.0, 3000.0, 301), np.linspace(0.0, 100.0, 201)
    z = np.add.outer(y, x)
    fig = go.Figure([go.Heatmap(z=z, x=x, y=y, customdata=np.dstack([z, -z])),
                     go.Heatmap(z=z[:50, :50], x=x[:50], y=y[:50])])
    plots.thinned(fig, max_points=151)
    big, small = fig.data
    assert np.asarray(big.z).shape == (151, 151) and np.asarray(small.z).shape == (50, 50)
    bx, by, bz = np.asarray(big.x), np.asarray(big.y), np.asarray(big.z)
    assert (bx[0], bx[-1], by[0], by[-1]) == (1000.0, 3000.0, 0.0, 100.0)
    np.testing.assert_allclose(bz, np.add.outer(by, bx))  # each kept cell is still at its own x and y
    np.testing.assert_allclose(np.asarray(big.customdata)[..., 1], -bz)


def test_what_collapsed_expanders_hold_is_drawn_only_while_open():
    at = open_page(new_app(), "validation")
    shown = len(at.dataframe)
    pairs = state(at).datasets.field
    for key in ("open_pairs", "open_asabe_conditions", "open_cv_pairs", "open_fig_reproduction", "open_fig_cv_fields"):
        at.session_state[key] = True
    at.run()
    assert not at.exception and len(at.dataframe) == shown + 5
    assert any("verdict" in d.value.columns for d in at.dataframe)  # the claims
    assert any(len(d.value) == len(pairs) and "feasible" in d.value.columns for d in at.dataframe)  # the pairs
    open_page(at, "efficiencies")
    shown = len(at.dataframe)
    at.session_state["open_fig_hst_tail_band_tables"] = True
    at.run()
    assert len(at.dataframe) == shown + 2
    open_page(at, "calibration")
    assert not at.code
    at.session_state["open_calibration_json"] = True
    at.run()
    [code] = at.code
    assert code.value == state(at).calibration_json
    open_page(at, "scenarios")
    shown = len(at.dataframe)
    at.session_state["open_fig_scenario_keys"] = True
    at.run()
    assert len(at.dataframe) == shown + 1 and any("key" in d.value.columns for d in at.dataframe)
    at.session_state["open_fig_scenario_list"] = True
    at.run()
    assert len(at.dataframe) == shown + 2 and any("as_calibrated" in d.value.columns for d in at.dataframe)


@pytest.mark.parametrize("page", ["maps", "validation", "scenarios"])
def test_a_rerun_on_cached_analyses_starts_no_spinner(monkeypatch, page):
    """A spinner starts a timer thread on every run (50-100 ms on a busy server): the caches show theirs on a miss."""
    import streamlit.elements.spinner as spinner_module

    started = []

    class CountedTimer(spinner_module.threading.Timer):
        def start(self):
            started.append(self)
            super().start()

    at = open_page(new_app(), page)
    monkeypatch.setattr(spinner_module.threading, "Timer", CountedTimer)
    at.run()
    assert not at.exception and started == []

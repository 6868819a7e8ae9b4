"""Streamlit workbench driven headlessly with AppTest: pages, uploads, overrides, calibration round trip."""

from __future__ import annotations

import base64
import io
import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from streamlit.runtime.media_file_manager import MediaFileManager
from streamlit.runtime.memory_media_file_storage import MemoryMediaFileStorage
from streamlit.testing.v1 import AppTest

from collector_model.identify import calibrate, validate
from collector_model.inputs.datasets import default_datasets, load_field_tests

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "data"
PAGES = ["data", "engine", "efficiencies", "validation", "maps", "calibration"]
TIMEOUT = 60


def new_app():
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=TIMEOUT)
    at.run()
    assert not at.exception
    return at


def open_page(at, page):
    at.switch_page(f"pages/{page}.py").run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def open_figures(at, *keys):
    """Open the expanders of the figures ``keys`` drawn on demand (``pages._shared.on_demand_box``) and rerun."""
    for key in keys:
        at.session_state[f"open_fig_{key}"] = True
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def state(at):
    return at.session_state["workbench"]


def button(at, label):
    [match] = [b for b in at.button if b.label == label]
    return match


def override_box(at, name):
    """The Efficiencies page's override input of parameter ``name`` (its key carries form and workspace counts)."""
    [box] = [n for n in at.number_input if n.key.startswith(f"override_{name}_")]
    return box


def validation_metrics(at):
    """The metric values the Validation page shows, by label."""
    open_page(at, "validation")
    return {m.label: m.value for m in at.metric}


class Downloads(dict):
    """Bytes of the download buttons of app runs, by file name. A button whose data is a callable (rendered on
    click) is rendered when its name is looked up, through Streamlit's own deferred-file path, as a click renders it."""

    def __init__(self):
        super().__init__()
        self.deferred = {}  # file name -> (media file manager, file id) of the latest run

    def __getitem__(self, name):
        if name in self.deferred:
            manager, file_id = self.deferred.pop(name)
            manager.execute_deferred(file_id)  # stores the bytes, which load_and_get_id records
        return super().__getitem__(name)

    def __contains__(self, name):
        return name in self.deferred or super().__contains__(name)

    def __iter__(self):
        return iter(dict.fromkeys([*super().__iter__(), *self.deferred]))


@pytest.fixture
def downloads(monkeypatch):
    """Bytes handed to download buttons during app runs, by file name (see :class:`Downloads`)."""
    seen = Downloads()
    original = MemoryMediaFileStorage.load_and_get_id
    original_deferred = MediaFileManager.add_deferred

    def record(self, path_or_data, mimetype, kind, filename=None):
        dict.__setitem__(seen, filename, path_or_data)
        return original(self, path_or_data, mimetype, kind, filename)

    def record_deferred(self, data_callable, mimetype, coordinates, file_name=None, **kwargs):
        file_id = original_deferred(self, data_callable, mimetype, coordinates, file_name=file_name, **kwargs)
        seen.deferred[file_name] = (self, file_id)
        return file_id

    monkeypatch.setattr(MemoryMediaFileStorage, "load_and_get_id", record)
    monkeypatch.setattr(MediaFileManager, "add_deferred", record_deferred)
    return seen


def test_every_page_renders_on_default_data_through_the_router():
    """Every page file, one after another in one session as a user clicks through them."""
    files = sorted(p.stem for p in (ROOT / "pages").glob("*.py") if not p.name.startswith("_"))
    assert set(PAGES) <= set(files)
    at = new_app()
    for page in files:
        open_page(at, page)
        assert at.title, page
        assert [h.value for h in at.sidebar.subheader] == ["Data in use", "Calibration", "Project"], page
        assert not at.error, (page, [e.value for e in at.error])
        if page in PAGES:
            assert [t.value for t in at.title] == [page.title()]
            assert at.download_button, f"the {page} page offers downloads"


def test_figure_pages_offer_png_download_per_figure():
    at = open_page(new_app(), "engine")
    assert len(at.get("plotly_chart")) == 3, "the Willans slope figure is drawn on demand"
    charts = open_figures(at, "willans_slope").get("plotly_chart")
    assert len(charts) == 4
    assert sum(b.label == "Download PNG" for b in at.download_button) == len(charts)


def test_png_area_shows_install_hint_without_browser(monkeypatch):
    monkeypatch.setenv("BROWSER_PATH", "/nonexistent/chromium")
    at = open_page(new_app(), "validation")
    assert not any(b.label == "Download PNG" for b in at.download_button)
    assert any("apt-get install chromium" in i.value for i in at.info)


def test_valid_upload_recalibrates_and_changes_validation():
    at = new_app()
    before = validation_metrics(at)
    field = pd.read_csv(DATA / "field_tests.csv")
    subset = field[field["field"].isin(["A", "B"])]
    open_page(at, "data")
    at.file_uploader(key="upload_field").set_value(("fields_ab.csv", subset.to_csv(index=False).encode(), "text/csv"))
    at.run()
    assert not at.exception and not at.error
    assert any("fields_ab.csv" in s.value for s in at.success)
    wb = state(at)
    assert wb.datasets.sources["field"] == "fields_ab.csv"
    assert len(wb.datasets.field) == len(subset)
    after = validation_metrics(at)
    assert after.keys() == before.keys()
    # the page shows the metrics of the subset's own calibration, as the core computes them from the same table
    subset_ds = default_datasets().with_table("field", load_field_tests(io.StringIO(subset.to_csv(index=False))),
                                              "fields_ab.csv")
    expected = validate(calibrate(subset_ds).calibration, subset_ds.field).metrics
    for label, value in after.items():
        quantity = label.rsplit(": ", 1)[0].split(" [")[0].lower().replace(" ", "_")
        metric = expected[quantity]["r2" if label.endswith("R²") else "mape_pct"]
        assert value == (f"{metric:.3f}" if label.endswith("R²") else f"{metric:.2f} %"), label
    assert after != before
    assert "Validation on 18 field conditions" in str(at.get("plotly_chart")[0].proto)


def test_parquet_field_table_is_read_like_its_csv():
    import io

    field = pd.read_csv(DATA / "field_tests.csv")
    subset = field[field["field"].isin(["A", "B"])]
    results = []
    for name, data in (("fields_ab.csv", subset.to_csv(index=False).encode()),
                       ("fields_ab.parquet", (lambda b: (subset.to_parquet(b, index=False), b.getvalue())[1])(io.BytesIO()))):
        at = open_page(new_app(), "data")
        at.file_uploader(key="upload_field").set_value((name, data, "application/octet-stream"))
        at.run()
        assert not at.exception and not at.error, [e.value for e in at.error]
        assert state(at).datasets.sources["field"] == name
        results.append(state(at).calibration.to_dict())
    for r in results:  # the same calibration but for the file name in its provenance and digest
        r.pop("provenance"), r.pop("data_digest")
    assert results[0] == results[1]


def test_invalid_upload_shows_error_and_keeps_data():
    at = new_app()
    before = state(at)
    metrics = validation_metrics(at)
    text = (DATA / "field_tests.csv").read_text().splitlines()
    text[3] = text[3].replace(",3.71,", ",lots,")
    open_page(at, "data")
    at.file_uploader(key="upload_field").set_value(("broken.csv", "\n".join(text).encode(), "text/csv"))
    at.run()
    assert not at.exception
    errors = [e.value for e in at.error]
    assert any("file 'broken.csv'" in e and "column 'fuel_rate_kg_per_h'" in e and "row 3" in e for e in errors), errors
    after = state(at)
    assert after.token == before.token
    assert after.calibration == before.calibration
    assert validation_metrics(at) == metrics


def test_unreadable_upload_is_refused_with_file_name():
    at = open_page(new_app(), "data")
    token = state(at).token
    at.file_uploader(key="upload_no_load").set_value(("engine.csv", b"PK\x03\x04binary", "text/csv"))
    at.run()
    assert any("file 'engine.csv'" in e.value and "Excel" in e.value for e in at.error)
    assert state(at).token == token


def test_column_mapping_and_units_can_be_corrected():
    field = pd.read_csv(DATA / "field_tests.csv")
    odd = field.rename(columns={"travel_speed_m_per_s": "V", "fuel_rate_kg_per_h": "Fuel used"})
    odd["V"] = odd["V"] * 3.6  # km/h
    odd["Fuel used"] = odd["Fuel used"] / 0.835  # L/h at the default density
    at = open_page(new_app(), "data")
    token = state(at).token
    at.file_uploader(key="upload_field").set_value(("odd.csv", odd.to_csv(index=False).encode(), "text/csv"))
    at.run()
    assert any("missing required column" in e.value for e in at.error)
    assert state(at).token == token
    select = {s.label: s for s in at.selectbox}
    select["travel_speed_m_per_s (required)"].set_value("V")
    select["fuel_rate_kg_per_h (required)"].set_value("Fuel used")
    select["travel_speed_m_per_s"].set_value("km/h")
    select["fuel_rate_kg_per_h"].set_value("L/h")
    at.run()
    assert not at.exception and not at.error, [e.value for e in at.error]
    loaded = state(at).datasets.field
    assert loaded["travel_speed_m_per_s"].to_numpy() == pytest.approx(field["travel_speed_m_per_s"].to_numpy())
    assert loaded["fuel_rate_kg_per_h"].to_numpy() == pytest.approx(field["fuel_rate_kg_per_h"].to_numpy())


def test_restore_default_dataset():
    at = open_page(new_app(), "data")
    default_token = state(at).token
    hst = pd.read_csv(DATA / "hst_reference_efficiency_reconstructed.csv")
    hst["efficiency"] *= 0.98
    at.file_uploader(key="upload_hst_reference").set_value(("hst.csv", hst.to_csv(index=False).encode(), "text/csv"))
    at.run()
    assert state(at).token != default_token
    at.button(key="restore_hst_reference").click().run()
    assert not at.exception
    assert state(at).token == default_token
    assert state(at).datasets.sources["hst_reference"].startswith("default:")


def test_override_is_marked_and_reset():
    at = open_page(new_app(), "efficiencies")
    identified = state(at).calibration
    override_box(at, "hydraulic_efficiency").set_value(0.70)
    button(at, "Apply overrides").click().run()
    assert not at.exception
    cal = state(at).calibration
    assert cal.hydraulic_efficiency == 0.70 and cal.overridden == ("hydraulic_efficiency",)
    assert any("hydraulic_efficiency" in w.value for w in at.warning)
    button(at, "Reset to identified values").click().run()
    assert state(at).calibration == identified


def test_impossible_override_is_refused():
    at = open_page(new_app(), "efficiencies")
    before = state(at).calibration
    override_box(at, "pump_pressure_bar").set_value(0.0)
    button(at, "Apply overrides").click().run()
    assert any("pump_pressure_bar" in e.value for e in at.error)
    assert state(at).calibration == before


def test_calibration_download_upload_round_trip(downloads):
    at = open_page(new_app(), "efficiencies")
    override_box(at, "sprocket_torque_nm").set_value(800.0)
    button(at, "Apply overrides").click().run()
    saved = state(at).calibration
    open_page(at, "calibration")
    text = downloads["collector_calibration.json"]
    text = text.encode() if isinstance(text, str) else text
    button(at, "Back to the calibration identified from the data").click().run()
    assert state(at).calibration != saved
    at.file_uploader(key="upload_calibration").set_value(("saved.json", text, "application/json"))
    at.run()
    assert not at.exception and not at.error
    wb = state(at)
    assert wb.calibration == saved
    assert wb.calibration.to_json() == saved.to_json()
    assert wb.restored_from == "saved.json"
    assert any("saved.json" in i.value for i in at.info)


def test_bad_calibration_json_keeps_state():
    at = open_page(new_app(), "calibration")
    before = state(at).calibration
    at.file_uploader(key="upload_calibration").set_value(("bad.json", b'{"schema_version": 1, "willans": 3', "application/json"))
    at.run()
    assert any("file 'bad.json'" in e.value and "JSON" in e.value for e in at.error)
    assert state(at).calibration == before
    assert state(at).restored_from is None


def test_inconsistent_calibration_option_shows_error_and_keeps_state():
    """Table 6 engine power recomputed with Table A1's Willans line gives eta_h above 1 (docs/model.md)."""
    at = open_page(new_app(), "calibration")
    before = state(at)
    [hyd] = [s for s in at.selectbox if s.label.startswith("Engine power of the hydraulic")]
    hyd.set_value("fuel")
    button(at, "Recalibrate").click().run()
    assert any("hydraulic efficiency" in e.value for e in at.error)
    assert state(at).calibration == before.calibration
    assert state(at).hydraulic_engine_power == "given"


def test_maps_page_controls():
    """Rerun speed of this page is measured in benchmarks/bench_app.py."""
    at = open_page(new_app(), "maps")
    at.select_slider(key="map_resolution").set_value(201)
    at.selectbox(key="map_quantity").set_value("sfc")
    button(at, "Apply ranges").click().run()
    assert not at.exception
    assert "Specific fuel consumption" in str(at.get("plotly_chart")[0].proto)
    at.radio(key="map_axis").set_value("travel_speed").run()
    assert not at.exception and not at.error
    assert "Infeasible" in str(at.get("plotly_chart")[0].proto)


def test_maps_range_sliders_apply_together_on_the_button():
    """A slider step alone leaves the map as it was (keyboard steps are not lost to reruns); applied, it changes."""
    at = open_page(new_app(), "maps")

    def map_axes():
        spec = json.loads(at.get("plotly_chart")[0].proto.spec)
        x = spec["data"][0]["x"]  # plotly sends arrays as base64 with their dtype
        return spec["layout"]["xaxis"]["range"], len(base64.b64decode(x["bdata"])) // np.dtype(x["dtype"]).itemsize

    before = map_axes()
    at.slider(key="map_speed_range").set_value((1800.0, 2400.0))
    at.select_slider(key="map_resolution").set_value(21)
    at.run()
    assert map_axes() == before, "unapplied sliders do not change the map"
    at.slider(key="map_speed_range").set_value((1800.0, 2400.0))
    at.select_slider(key="map_resolution").set_value(21)
    button(at, "Apply ranges").click().run()
    (low, high), points = map_axes()
    assert low < 1800.0 < low + 20 and high - 20 < 2400.0 < high
    assert points == 21 and before[1] == 101


def test_pages_hold_no_numpy_arithmetic():
    for path in (ROOT / "pages").glob("*.py"):
        text = path.read_text()
        assert not re.search(r"\bnp\.", text), path.name
        assert "import numpy" not in text, path.name


@pytest.mark.parametrize(("key", "text"), [
    ("full_load", "engine_speed_rpm,torque_nm,bsfc_g_per_kwh\n1000,90,300\n2800,100,320\n"),
    ("no_load", "engine_speed_rpm,fuel_rate_kg_per_h\n1500,1.0\n1500,1.1\n"),
    ("hydraulic", "engine_speed_rpm,hydraulic_power_kw,engine_power_kw\n2000,3,4\n"),
])
def test_pages_survive_unusual_but_valid_tables(key, text):
    at = open_page(new_app(), "data")
    at.file_uploader(key=f"upload_{key}").set_value((f"{key}_odd.csv", text.encode(), "text/csv"))
    at.run()
    assert state(at).datasets.sources[key] == f"{key}_odd.csv", [e.value for e in at.error]
    for page in PAGES:
        open_page(at, page)


def test_machine_specification_upload_recalibrates_and_bad_file_keeps_state():
    from collector_model.inputs.spec import MachineSpec

    at = open_page(new_app(), "data")
    before = state(at)
    at.file_uploader(key="upload_machine").set_value(("bad.toml", b"[engine]\nrated_power_kw = 20\n", "application/toml"))
    at.run()
    assert any("file 'bad.toml'" in e.value and "lacks or mistypes" in e.value for e in at.error)
    assert state(at).token == before.token
    spec = replace(MachineSpec.from_toml(), pump_displacement_cc_per_rev=15.0)
    at.file_uploader(key="upload_machine").set_value(("mine.toml", spec.to_toml().encode(), "application/toml"))
    at.run()
    assert not at.exception and not at.error
    wb = state(at)
    assert wb.datasets.machine == spec and wb.datasets.sources["machine"] == "mine.toml"
    assert wb.calibration.pump_displacement_cc_per_rev == 15.0
    at.button(key="restore_machine").click().run()
    assert state(at).token == before.token

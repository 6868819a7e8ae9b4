"""Another machine through the dashboard: staged uploads in either order give the same calibration, and every page
renders on it with its own ranges (AppTest, the SYNTHETIC second example machine)."""

import re
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from collector_model.errors import InputError
from collector_model.workbench import state as workbench

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "data" / "examples" / "second_machine"
TABLES = {"field": "field_tests.csv", "hydraulic": "hydraulic_tests.csv", "no_load": "no_load_fuel.csv",
          "full_load": "engine_full_load.csv", "hst_reference": "hst_reference_efficiency.csv"}
PAGES = ["data", "engine", "efficiencies", "validation", "maps", "scenarios", "design", "duty_cycle", "calibration"]


def open_page(at, page):
    at.switch_page(f"pages/{page}.py").run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def upload(at, key):
    if key == "machine":
        at.file_uploader(key="upload_machine").set_value(
            ("machine_spec.toml", (EXAMPLE / "machine_spec.toml").read_bytes(), "application/toml"))
    else:
        at.file_uploader(key=f"upload_{key}").set_value((TABLES[key], (EXAMPLE / TABLES[key]).read_bytes(), "text/csv"))
    at.run()
    assert not at.exception, [e.value for e in at.exception]
    return at.session_state["workbench"]


def load_in_order(order):
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=90)
    at.run()
    open_page(at, "data")
    states, versions = [], []
    for key in order:
        states.append(upload(at, key))
        project = at.session_state["project"] if "project" in at.session_state else None
        versions.append(None if project is None else project.version)
    return at, states, versions


def blamed_file(pending):
    """The file a staging message names first (``file '...'``) and the one it was checked against."""
    named = re.match(r"file '([^']*)'", pending)
    against = re.search(r"checked against '([^']*)'", pending)
    return named and named.group(1), against and against.group(1)


@pytest.fixture(scope="module")
def machine_last():
    return load_in_order([*TABLES, "machine"])


def test_both_orders_give_the_same_calibration(machine_last):
    _at, states, versions = machine_last
    at2, first, first_versions = load_in_order(["machine", *TABLES])
    # machine first: the study's field flows with this pump are refused and wait, the data in use stay the study's
    assert first[0].pending and "volumetric efficiency" in first[0].pending
    assert first[0].datasets.machine.rated_power_kw == 25.4
    # each message names the one file at fault, the study's table still in use, and the file it was checked against
    assert blamed_file(first[0].pending) == ("default: data/field_tests.csv", "machine_spec.toml")
    assert blamed_file(first[1].pending)[0] == "default: data/hydraulic_tests.csv"
    assert "field_tests.csv" in blamed_file(first[1].pending)[1]
    assert blamed_file(first[2].pending)[0] == "default: data/no_load_fuel_reconstructed.csv"
    # tables first: this machine's field flows against the study's pump, still the machine in use
    for wb in states[:-1]:
        assert blamed_file(wb.pending) == ("field_tests.csv", "default: data/machine_spec.toml"), wb.pending
    # nothing is saved as a version while staged; the consistent set is saved once, with every upload
    assert versions[:-1] == [None] * (len(versions) - 1) and versions[-1] == 1
    assert first_versions[:3] == [None] * 3 and first_versions[-1] is not None
    extras = at2.session_state["project_extras"]["uploads"]
    assert set(extras) >= {"machine", "field", "hydraulic", "no_load", "full_load"}
    # the sidebar says what is staged and what is in use, as the machine tab does
    sidebar = " ".join(c.value for c in _at.sidebar.caption)
    assert "Machine specification**: machine_spec.toml" in sidebar
    a, b = states[-1], first[-1]
    assert not a.pending and not b.pending
    assert a.calibration == b.calibration and a.token == b.token
    cal = a.calibration
    assert cal.machine.rated_power_kw == 36.0 and cal.pump_volumetric_efficiency == pytest.approx(0.93, rel=0.005)
    # the field table read before the specification got this machine's 220 mm sprocket, not 191 mm
    v, n_d = a.datasets.field["travel_speed_m_per_s"], a.datasets.field["sprocket_speed_rpm"]
    assert (n_d * 3.141592653589793 * 0.220 / 60).to_numpy() == pytest.approx(v.to_numpy(), rel=1e-12)


@pytest.mark.parametrize("page", PAGES)
def test_every_page_renders_on_the_machine_with_its_ranges(machine_last, page):
    at, _states, _versions = machine_last
    open_page(at, page)
    assert not at.error, [e.value for e in at.error]
    if page == "maps":
        speed = at.slider(key="map_speed_range")
        assert (speed.min, speed.max) == (1100.0, 3000.0) and tuple(speed.value) == (1900.0, 2800.0)
        # the conveyors' minimum flow is this machine's lowest field flow
        assert at.number_input(key="map_min_flow").value == pytest.approx(38.29)
        assert at.text_input(key="map_answer_speeds").value == "0.27, 0.4, 0.53, 0.67, 0.8"  # not the study's 0.2-0.6
        assert not [c.value for c in at.caption if "article's driving-only optima" in c.value]  # the study's curve only
    if page == "design":  # bounds around this machine's 1.2 m/s and above its 38.3 L/min working flow
        lo, hi = (at.number_input(key=f"design_{b}_driving.max_travel_speed_m_per_s").value for b in ("lo", "hi"))
        assert lo < 1.2 < hi and hi == pytest.approx(1.56)
        assert at.number_input(key="design_lo_hydraulics.flow_scale").value * 49.4 > 38.0
    if page == "efficiencies":  # this machine's own curve and field span, not the study's reconstruction
        text = " ".join(c.value for c in at.caption)
        assert "reconstructed" not in text and "12-54 %" not in text and "hst_reference_efficiency.csv" in text
    if page == "engine":
        assert [m.value for m in at.metric][0] in ("samples", "full load")
    # labels short enough for their column at the default width (a metric label or value is cut past ~20 characters)
    assert all(len(m.label) <= 24 and len(str(m.value)) <= 20 for m in at.metric), [(m.label, m.value) for m in at.metric]
    shown = [*(m.value for m in at.metric), *(m.value for m in at.markdown), *(c.value for c in at.caption)]
    assert not [t for t in shown if re.search(r"\bnan\b", str(t), re.IGNORECASE)], "no NaN shown"
    if page == "validation":
        assert at.number_input(key="asabe_rated_power").value == 36.0


def test_spec_edit_form_stages_the_machine():
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=90)
    at.run()
    open_page(at, "data")
    assert not [n for n in at.number_input if n.key.startswith("machine_")]  # drawn only while its expander is open
    at.session_state["open_machine_form"] = True
    at.run()
    at.number_input(key="machine_sprocket_pitch_diameter_mm_0").set_value(200.0)
    [submit] = [b for b in at.button if b.label == "Use this specification"]
    submit.click().run()
    assert not at.exception, [e.value for e in at.exception]
    wb = at.session_state["workbench"]
    assert wb.datasets.machine.sprocket_pitch_diameter_mm == 200.0 and wb.datasets.machine.idle_speed_rpm == 1000.0
    assert wb.calibration.sprocket_pitch_diameter_mm == 200.0 and not wb.pending
    # an optional constant left empty is left out; a required one is refused, the state kept
    values = {name: getattr(wb.datasets.machine, name) for name, *_ in workbench.machine_fields()}
    assert workbench.apply_machine_values(wb, {**values, "idle_speed_rpm": None}).datasets.machine.idle_speed_rpm is None
    with pytest.raises(InputError, match="lacks rated_power_kw"):
        workbench.apply_machine_values(wb, {**values, "rated_power_kw": None})


def test_edited_machine_file_under_the_same_name_is_read_again():
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=90)
    at.run()
    open_page(at, "data")
    study = (ROOT / "data" / "machine_spec.toml").read_text(encoding="utf-8")
    rated = workbench.initial_workbench().datasets.machine.rated_power_kw
    edited = study.replace(f"rated_power_kw = {rated}", f"rated_power_kw = {rated + 1}")
    assert edited != study
    for text, expected in ((study, rated), (edited, rated + 1)):
        at.file_uploader(key="upload_machine").set_value(("machine_spec.toml", text.encode(), "application/toml"))
        at.run()
        assert not at.exception and not at.error, [e.value for e in at.error]
        assert at.session_state["workbench"].datasets.machine.rated_power_kw == expected

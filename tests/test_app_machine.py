"""Another machine through the dashboard: staged uploads in either order give the same calibration, and every page
renders on it with its own ranges (AppTest, the SYNTHETIC second example machine)."""

from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "data" / "examples" / "second_machine"
TABLES = {"field": "field_tests.csv", "hydraulic": "hydraulic_tests.csv", "no_load": "no_load_fuel.csv",
          "full_load": "engine_full_load.csv", "hst_reference": "hst_reference_efficiency.csv"}
PAGES = ["data", "engine", "efficiencies", "validation", "maps", "scenarios", "duty_cycle", "calibration"]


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
    states = [upload(at, key) for key in order]
    return at, states


@pytest.fixture(scope="module")
def machine_last():
    return load_in_order([*TABLES, "machine"])


def test_both_orders_give_the_same_calibration(machine_last):
    _at, states = machine_last
    _at2, first = load_in_order(["machine", *TABLES])
    # machine first: the study's field flows with this pump are refused and wait, the data in use stay the study's
    assert first[0].pending and "volumetric efficiency" in first[0].pending
    assert first[0].datasets.machine.rated_power_kw == 25.4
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
    at, _states = machine_last
    open_page(at, page)
    assert not at.error, [e.value for e in at.error]
    if page == "maps":
        speed = at.slider(key="map_speed_range")
        assert (speed.min, speed.max) == (1100.0, 3000.0) and tuple(speed.value) == (1900.0, 2800.0)
    if page == "validation":
        assert at.number_input(key="asabe_rated_power").value == 36.0

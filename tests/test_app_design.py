"""The Design page driven headlessly with AppTest: the problem widgets, an optimisation, its figures and downloads."""

from __future__ import annotations

import numpy as np
import pytest
from test_app import downloads, new_app, open_page  # noqa: F401  (downloads is a fixture)

from collector_model.inputs.scenarios import load_scenario

SOLVE_TIMEOUT = 180


def frame_with(at, *columns):
    [df] = [d.value for d in at.dataframe if set(columns) <= set(d.value.columns)]
    return df


@pytest.fixture(scope="module")
def solved():
    at = open_page(new_app(), "design")
    assert [t.value for t in at.title] == ["Design"]
    assert not at.error and not at.get("plotly_chart"), "nothing is solved before Optimise"
    assert at.multiselect(key="design_variables").value == ["driving.max_travel_speed_m_per_s", "hydraulics.flow_scale"]
    at.button(key="design_run").click().run(timeout=SOLVE_TIMEOUT)
    assert not at.exception and not at.error, [e.value for e in at.error]
    return at


def test_design_page_shows_best_design_schedule_and_sensitivity(solved):
    at = solved
    charts = [str(c.proto) for c in at.get("plotly_chart")]
    assert len(charts) == 3, "schedule, sensitivity lines and the two-variable map"
    assert sum(b.label == "Download PNG" for b in at.download_button) == len(charts)
    values = frame_with(at, "variable", "best")
    assert list(values["variable"]) == ["driving.max_travel_speed_m_per_s", "hydraulics.flow_scale"]
    assert ((values["best"] >= values["low"]) & (values["best"] <= values["high"])).all()
    summary = frame_with(at, "design", "fuel_l_per_h")
    schedule = frame_with(at, "design", "time_share")
    # Fuel per hectare over the profile, by hand from the shown schedule: sum(w F) / (rho sum(w C)).
    for label in ("baseline", "best design"):
        s = schedule[schedule["design"] == label]
        expected = np.sum(s["time_share"] * s["fuel_rate_kg_per_h"]) / (0.835 * np.sum(s["time_share"]
                                                                                       * s["field_capacity_ha_per_h"]))
        assert summary.loc[summary["design"] == label, "fuel_l_per_ha"].item() == pytest.approx(expected, rel=1e-9)
    assert (schedule.loc[schedule["design"] == "best design", "peak_load_factor"] <= 0.85).all()


def test_design_figures_are_kept_across_page_switches(solved):
    """Back on Design with the same request, its three figures are those of the last visit, not built again."""
    at = solved
    keys = ("design_schedule", "design_sensitivity", "design_map")
    kept = {key: at.session_state["kept_figures"][key][1] for key in keys}
    open_page(open_page(at, "data"), "design")
    assert len(at.get("plotly_chart")) == 3
    assert all(at.session_state["kept_figures"][key][1] is fig for key, fig in kept.items())


def test_design_page_downloads_a_scenario_file_and_adds_it(solved, downloads):  # noqa: F811
    at = solved
    at.run(timeout=SOLVE_TIMEOUT)
    toml = downloads["best_design.toml"]
    scenario = load_scenario(toml.encode() if isinstance(toml, str) else toml, "best_design.toml")
    values = frame_with(at, "variable", "best")
    assert scenario.max_travel_speed_m_per_s == pytest.approx(values.loc[0, "best"])
    at.button(key="design_add").click().run(timeout=SOLVE_TIMEOUT)
    names = [s.name for s in at.session_state["study_scenarios"]]
    assert names[-1] == scenario.name and len(names) == 2


def test_bad_profile_row_is_reported_not_solved():
    at = open_page(new_app(), "design")
    # Row 2 of the example profile edited to a negative travel speed.
    at.session_state["design_profile"] = {"edited_rows": {1: {"travel_speed_m_per_s": -0.1}}, "added_rows": [],
                                          "deleted_rows": []}
    at.run()
    assert any("row 2" in e.value and "travel_speed_m_per_s" in e.value for e in at.error), [e.value for e in at.error]
    assert not at.get("plotly_chart")


def test_working_conditions_reach_the_design():
    at = open_page(new_app(), "design")
    at.multiselect(key="design_variables").set_value(["driving.max_travel_speed_m_per_s"]).run()
    at.number_input(key="design_torque_baseline").set_value(900.0).run()
    at.button(key="design_run").click().run(timeout=SOLVE_TIMEOUT)
    assert not at.error, [e.value for e in at.error]
    request = at.session_state["design_request"]
    base = load_scenario(request.scenario_toml, "base")
    assert base.sprocket_torque_nm == 900.0 and base.pump_pressure_bar is None, "pressure left as calibrated"

"""Design-study sections of the dashboard driven headlessly with AppTest: Scenarios, Duty cycle, the Validation
page's ASABE baseline, cross-validation and Monte Carlo, the Maps page's lever setting and fuel band."""

from __future__ import annotations

import json
import re

import pandas as pd
import pytest
from test_app import downloads, new_app, open_figures, open_page  # noqa: F401  (downloads is a fixture)

from collector_model.inputs.scenarios import load_scenario, scenario_to_toml
from collector_model.model.simulation import Scenario

NEW_PAGES = {"scenarios": "Scenarios", "duty_cycle": "Duty cycle"}


def scenario_list(at):
    return at.session_state["study_scenarios"] if "study_scenarios" in at.session_state else (Scenario(),)


def frame_with(at, *columns, without=()):
    """The one dataframe on the page that has all ``columns`` and none of ``without``."""
    [df] = [d.value for d in at.dataframe
            if set(columns) <= set(d.value.columns) and not set(without) & set(d.value.columns)]
    return df


def texts(elements):
    return [e.value for e in elements]


@pytest.mark.parametrize("page", list(NEW_PAGES))
def test_new_pages_render_on_default_data(page):
    at = open_page(new_app(), page)
    assert texts(at.title) == [NEW_PAGES[page]]
    assert [h.value for h in at.sidebar.subheader] == ["Data in use", "Calibration", "Project"], "routed through app.py"
    assert not at.error and not at.exception
    charts = at.get("plotly_chart")
    assert charts, "every section has a figure"
    assert sum(b.label == "Download PNG" for b in at.download_button) == len(charts)
    assert any("CSV" in b.label for b in at.download_button)


def test_scenarios_page_shows_maps_difference_relief_and_comparison():
    at = open_page(new_app(), "scenarios")
    chart_text = [str(c.proto) for c in at.get("plotly_chart")]
    assert any("scenario A beside scenario B" in t for t in chart_text)
    assert not any("Difference Fuel rate" in t for t in chart_text), "the difference is drawn on demand"
    assert any(e.label == "Map: difference B - A" for e in at.expander)
    chart_text = [str(c.proto) for c in open_figures(at, "scenario_difference").get("plotly_chart")]
    assert any("Difference Fuel rate" in t for t in chart_text)
    assert any("Fuel per hectare at the fuel-optimal operating point" in t for t in chart_text)
    relief = frame_with(at, "feasible_points_with_stall_risk_pct")
    assert list(relief["scenario"]) == ["baseline", "faster final ratio"], "B defaults to an example, not A again"
    answer = frame_with(at, "compared_with_reference")
    # the comparison defaults to the scenario list and the pair mapped: baseline against scenario B
    assert list(answer["travel_speed_m_per_s"]) == [v for v in (0.2, 0.3, 0.4, 0.5, 0.6) for _ in range(2)]
    assert list(answer["scenario"]) == ["baseline", "faster final ratio"] * 5
    words = answer.set_index(["scenario", "travel_speed_m_per_s"])["compared_with_reference"]
    assert set(words["baseline"]) == {"reference"}
    assert all(re.fullmatch(r"uses \d+\.\d % (more|less)|uses as much", w) for w in words["faster final ratio"])
    assert not [d for d in at.dataframe if "saving_pct" in d.value.columns], "the full table waits behind a toggle"
    at.toggle(key="compare_full_table").set_value(True).run()
    table = frame_with(at, "saving_pct")
    assert set(table["scenario"]) == {"baseline", "faster final ratio"}
    assert table["travel_speed_m_per_s"].min() == pytest.approx(0.2)
    # the saving's sign matches the words: more fuel is a negative saving
    b = table[table["scenario"] == "faster final ratio"].set_index("travel_speed_m_per_s")
    a = table[table["scenario"] == "baseline"].set_index("travel_speed_m_per_s")
    assert ((b["fuel_l_per_ha"] > a["fuel_l_per_ha"]) == (b["saving_pct"] < 0)).all()
    assert {"fuel_l_per_ha", "co2_kg_per_ha", "load_reserve_kw", "stall_risk"} <= set(table.columns)


def test_the_scenario_editor_is_drawn_only_while_its_box_is_open():
    at = open_page(new_app(), "scenarios")
    editor_inputs = lambda: [w for w in at.number_input if w.key.startswith("sc_")]  # noqa: E731
    assert not [b for b in at.button if b.label == "Add as a new scenario"] and not editor_inputs()
    open_figures(at, "scenario_editor")
    assert [b for b in at.button if b.label == "Add as a new scenario"] and len(editor_inputs()) == 15


def test_adding_a_scenario_changes_the_comparison_table():
    at = open_figures(open_page(new_app(), "scenarios"), "scenario_editor")
    at.toggle(key="compare_full_table").set_value(True).run()
    before = frame_with(at, "saving_pct")
    at.text_input(key="sc_name_0_0_0").set_value("smaller pump")
    at.number_input(key="sc_pump_flow_scale_0_0_0").set_value(0.8)
    at.button(key="sc_add_0_0").click().run()
    assert not at.exception and not at.error, texts(at.error)
    assert [s.name for s in scenario_list(at)] == ["baseline", "smaller pump"]
    assert scenario_list(at)[1].pump_flow_scale == 0.8
    assert scenario_list(at)[1].pump_pressure_bar is None, "left at the calibrated value: follows the calibration"
    after = frame_with(at, "saving_pct")
    # before: baseline against the example mapped as B; after: the new scenario is B and is compared instead
    assert set(before["scenario"]) == {"baseline", "faster final ratio"}
    assert set(after["scenario"]) == {"baseline", "smaller pump"} and len(after) == len(before)
    smaller = after[after["scenario"] == "smaller pump"]
    assert (smaller.loc[smaller["feasible"], "saving_pct"] > 0).all(), "less pump flow saves fuel"
    assert any("smaller pump" in s.value for s in at.success)
    answer = frame_with(at, "compared_with_reference")
    words = answer.loc[answer["scenario"] == "smaller pump", "compared_with_reference"]
    assert len(words) == 5 and words.str.fullmatch(r"uses \d+\.\d % less").all(), list(words)


def test_scenario_edit_remove_and_impossible_value():
    at = open_figures(open_page(new_app(), "scenarios"), "scenario_editor")
    at.button(key="add_examples").click().run()
    names = [s.name for s in scenario_list(at)]
    assert names[0] == "baseline" and "variable pump, 80 % flow" in names
    at.selectbox(key="scenario_target_0_1").set_value(names.index("heavy soil, stones")).run()
    at.number_input(key=f"sc_sprocket_torque_nm_0_1_{names.index('heavy soil, stones')}").set_value(900.0)
    at.button(key="sc_save_0_1").click().run()
    assert not at.error, texts(at.error)
    assert next(s for s in scenario_list(at) if s.name == "heavy soil, stones").sprocket_torque_nm == 900.0
    # a relief valve set below the working pressure is refused with the field named; the list is kept
    before = scenario_list(at)
    at.number_input(key="sc_relief_pressure_bar_0_2_0").set_value(100.0)
    at.button(key="sc_add_0_2").click().run()
    assert any("relief_pressure_bar" in e.value for e in at.error), texts(at.error)
    assert scenario_list(at) == before
    at.selectbox(key="scenario_target_0_2").set_value(len(before) - 1)
    at.run()
    at.button(key="sc_remove_0_2").click().run()
    assert [s.name for s in scenario_list(at)] == [s.name for s in before[:-1]]


def test_bad_toml_upload_shows_error_and_keeps_the_list():
    at = open_page(new_app(), "scenarios")
    before = scenario_list(at)
    at.file_uploader(key="upload_scenario").set_value(("broken.toml", b"name = 'x'\n[hydraulics\n", "application/toml"))
    at.run()
    assert not at.exception
    errors = texts(at.error)
    assert any("file 'broken.toml'" in e and "not valid TOML" in e for e in errors), errors
    assert scenario_list(at) == before
    at.file_uploader(key="upload_scenario").set_value(("odd.toml", b"[hydraulics]\nflow = 3\n", "application/toml"))
    at.run()
    assert any("hydraulics.flow" in e for e in texts(at.error))
    assert scenario_list(at) == before


def test_toml_upload_adds_and_download_round_trips(downloads):  # noqa: F811
    at = open_page(new_app(), "scenarios")
    text = scenario_to_toml(Scenario(name="baseline", pump="variable", variable_flow_l_per_min=16.0))
    at.file_uploader(key="upload_scenario").set_value(("vp.toml", text.encode(), "application/toml"))
    at.run()
    assert not at.error, texts(at.error)
    added = scenario_list(at)[1]
    assert added.name == "baseline (2)" and added.pump == "variable" and added.variable_flow_l_per_min == 16.0
    saved = downloads["scenario_baseline_2.toml"]
    saved = saved.decode() if isinstance(saved, bytes) else saved
    assert load_scenario(saved) == added


def test_scenario_maps_outline_stall_risk():
    at = new_app()
    at.session_state["study_scenarios"] = (Scenario(), Scenario(name="high relief", relief_pressure_bar=300.0))
    open_page(at, "scenarios")
    at.select_slider(key="pair_resolution").set_value(51).run()
    at.toggle(key="compare_full_table").set_value(True).run()
    relief = frame_with(at, "feasible_points_with_stall_risk_pct").set_index("scenario")
    assert relief.loc["baseline", "feasible_points_with_stall_risk_pct"] == 0
    assert relief.loc["high relief", "feasible_points_with_stall_risk_pct"] > 0
    assert "stall risk" in str(at.get("plotly_chart")[0].proto)
    table = frame_with(at, "saving_pct")
    assert table.loc[table["scenario"] == "high relief", "stall_risk"].any()


def test_validation_page_has_asabe_crossval_and_monte_carlo_sections():
    at = open_page(new_app(), "validation")
    headers = texts(at.header)
    assert {"ASABE D497.7 baseline", "Leave-one-field-out cross-validation", "Monte Carlo uncertainty"} <= set(headers)
    assert any("0.22 X + 0.096" in t.value for t in at.text) and not at.code  # no syntax highlighter to load
    assert any("ASABE D497.7 (2011)" in c.value for c in at.caption)
    asabe = frame_with(at, "fuel_model").set_index("fuel_model")
    assert asabe.loc["ASABE D497.7 general model", "mape_pct"] > 5 * asabe.loc["calibrated Willans line", "mape_pct"]
    assert asabe.loc["calibrated Willans line", "mape_pct"] == pytest.approx(1.355, abs=6e-3)  # as the validation's
    pooled = frame_with(at, "r2_cod", "unit", without=("held_out_field", "fuel_model"))
    assert not [d for d in at.dataframe if {"held_out_field", "verdict"} & set(d.value.columns)], "drawn on demand"
    open_figures(at, "cv_fields", "reproduction")
    per_field = frame_with(at, "held_out_field", "quantity")
    assert len(per_field) == 4 * per_field["held_out_field"].nunique()
    assert not pooled.empty
    chart_text = " ".join(str(c.proto) for c in open_figures(at, "asabe", "crossval").get("plotly_chart"))
    assert "Leave-one-field-out" in chart_text and "ASABE D497.7" in chart_text
    # both loads side by side, and the article claim by claim
    assert "Reproduction of the article" in headers
    loads = frame_with(at, "r2_measured")
    assert (loads["mape_measured_pct"] < loads["mape_representative_pct"]).all()
    claims = frame_with(at, "verdict")
    assert len(claims) >= 25 and set(claims["verdict"]) <= {"holds", "differs", "cannot be recomputed"}
    at.radio(key="validation_load").set_value("measured").run()
    assert not at.exception
    assert any("MAPE" in m.label and m.value.startswith("0.15") for m in at.metric)  # driving power, measured torque
    asabe = frame_with(at, "fuel_model").set_index("fuel_model")  # given the engine power simulated at that load
    assert asabe.loc["calibrated Willans line", "mape_pct"] == pytest.approx(1.205, abs=6e-3)


def test_validation_page_names_a_refused_fold():
    # field B's fuel 20 % higher: the fold trained on A, B and C identifies negative no-load fuel
    from bad_inputs import fuel_of_field_scaled

    at = open_page(new_app(), "data")
    at.file_uploader(key="upload_field").set_value(("b_high.csv", fuel_of_field_scaled("B", 1.2), "text/csv"))
    at.run()
    assert not at.exception and not at.error, texts(at.error)
    open_page(at, "validation")
    [warning] = [w.value for w in at.warning if "left out of the pooled" in w.value]
    assert warning.startswith("The fold holding out field D predicts nothing and is left out of the pooled metrics: "
                              "file 'b_high.csv without D', column 'willans.no_load': the calibration identified")
    per_field = frame_with(open_figures(at, "cv_fields"), "held_out_field", "quantity")
    assert (per_field["calibration_refused"] != "").groupby(per_field["held_out_field"]).all().to_dict() == {
        "A": False, "B": False, "C": False, "D": True}


def test_monte_carlo_run_produces_bands():
    at = open_page(new_app(), "validation")
    charts = len(at.get("plotly_chart"))
    at.number_input(key="validation_mc_draws").set_value(20)
    at.number_input(key="validation_mc_seed").set_value(3)
    [run] = [b for b in at.button if b.label == "Run Monte Carlo"]
    run.click().run()
    assert not at.exception and not at.error, texts(at.error)
    metrics = frame_with(at, "mape_pct_p95")
    params = frame_with(at, "band_width_pct_of_deterministic")
    assert len(metrics) == 4 and len(params) == 10
    assert (metrics["mape_pct_p5"] <= metrics["mape_pct_p95"]).all()
    assert (params["p5"] <= params["p95"]).all()
    assert len(at.get("plotly_chart")) == charts + 1
    assert "20 draws" in str(at.get("plotly_chart")[-1].proto)
    at.run()  # kept in the session: shown again without a new run
    assert len(frame_with(at, "mape_pct_p95")) == 4


def draws_left_out(n_draws, seed):
    """Draws of the default data's Monte Carlo left out as implausible (some of 200 give eta_v above 1)."""
    from collector_model.identify import default_calibration, monte_carlo_calibration
    from collector_model.inputs import default_datasets

    n_out = sum(monte_carlo_calibration(default_datasets(), default_calibration(), n_draws, seed).left_out.values())
    assert n_out > 0
    return n_out


def test_monte_carlo_says_which_draws_it_left_out():
    at = open_page(new_app(), "validation")
    at.number_input(key="validation_mc_draws").set_value(200)
    at.number_input(key="validation_mc_seed").set_value(0)
    [run] = [b for b in at.button if b.label == "Run Monte Carlo"]
    run.click().run()
    n_out = draws_left_out(200, 0)
    [note] = [i.value for i in at.info if "left out" in i.value]
    assert note.startswith(f"Monte Carlo: of 200 draws, {n_out} identify a calibration no real collector can have")
    assert f"{200 - n_out} draws" in str(at.get("plotly_chart")[-1].proto)


def test_maps_lever_setting_toggle_renders():
    at = open_page(new_app(), "maps")
    at.select_slider(key="map_resolution").set_value(51)
    at.toggle(key="map_set_speed").set_value(True)
    next(b for b in at.button if b.label == "Apply ranges").click().run()
    assert not at.exception and not at.error, texts(at.error)
    droop = frame_with(at, "quantity").set_index("unit")
    assert "rpm/kW" in droop.index
    chart_text = [str(c.proto) for c in at.get("plotly_chart")]
    assert any("over lever setting" in t for t in chart_text)
    assert any("Governor droop" in t for t in chart_text)
    optimum = frame_with(at, "set_engine_speed_rpm")
    assert (optimum["engine_speed_rpm"] <= optimum["set_engine_speed_rpm"] + 1e-9).all(), "droop: actual <= lever"
    cal, min_flow = at.session_state["workbench"].calibration, at.number_input(key="map_min_flow").value
    full = optimum[optimum["system"] == "full system"]  # the fixed pump's flow at the actual speed: the minimum kept
    flow = full["engine_speed_rpm"] * cal.pump_displacement_cc_per_rev * cal.pump_speed_ratio * cal.pump_volumetric_efficiency
    assert min_flow > 0 and len(full) and (flow / 1000 >= min_flow * (1 - 1e-9)).all()
    at.radio(key="map_axis").set_value("travel_speed").run()
    assert not at.exception and not at.error


def test_maps_monte_carlo_fuel_band():
    at = open_page(new_app(), "maps")
    at.select_slider(key="map_resolution").set_value(21)
    next(b for b in at.button if b.label == "Apply ranges").click().run()
    at.number_input(key="map_mc_draws").set_value(20)
    [run] = [b for b in at.button if b.label == "Run Monte Carlo band"]
    run.click().run()
    assert not at.exception and not at.error, texts(at.error)
    summary = frame_with(at, "median")
    assert (summary["median"] > 0).all()
    assert "band of the fuel rate" in str(at.get("plotly_chart")[-1].proto)


def test_maps_fuel_band_says_which_draws_it_left_out():
    n_out = draws_left_out(200, 0)
    at = open_page(new_app(), "maps")
    at.select_slider(key="map_resolution").set_value(21)
    next(b for b in at.button if b.label == "Apply ranges").click().run()
    at.number_input(key="map_mc_draws").set_value(200)
    at.number_input(key="map_mc_seed").set_value(0)
    next(b for b in at.button if b.label == "Run Monte Carlo band").click().run()
    assert not at.exception and not at.error, texts(at.error)
    [note] = [i.value for i in at.info if "left out" in i.value]
    assert note.startswith(f"Monte Carlo: of 200 draws, {n_out} identify a calibration no real collector can have")


def test_duty_cycle_uses_a_session_scenario():
    at = new_app()
    at.session_state["study_scenarios"] = (Scenario(), Scenario(name="driving only", driving_only=True))
    open_page(at, "duty_cycle")
    def fuel_kg():
        totals = frame_with(at, "quantity", "unit")
        [value] = totals.loc[(totals["quantity"] == "fuel") & (totals["unit"] == "kg"), "value"]
        return value

    fuel_base = fuel_kg()
    at.selectbox(key="duty_scenario").set_value("driving only").run()
    assert not at.error
    assert 0 < fuel_kg() < fuel_base
    per_segment = frame_with(at, "fuel_kg")
    assert isinstance(per_segment, pd.DataFrame) and len(per_segment) == 5


def test_maps_page_shows_the_asabe_baseline():
    at = open_figures(open_page(new_app(), "maps"), "asabe_map")
    charts = [str(c.proto) for c in at.get("plotly_chart")]
    assert any("ASABE D497.7 fuel rate" in c and "Calibrated minus ASABE" in c for c in charts)
    at.number_input(key="map_asabe_rated_power").set_value(30.0).run()
    assert not at.exception and not at.error


def test_the_asabe_inputs_are_the_same_on_both_pages_in_a_popover_that_says_them():
    at = new_app()
    seen = {}
    for page, prefix in (("validation", "asabe"), ("maps", "map_asabe")):
        at = open_page(at, page)
        inputs = [at.number_input(key=f"{prefix}_{name}") for name in ("rated_power", "rated_speed", "density")]
        seen[page] = [(i.label, i.min, i.max, i.step) for i in inputs]
        labels = [p.proto.popover.label for p in at.get("popover") if p.proto.popover.label.startswith("Baseline inputs")]
        power, speed, density = (i.value for i in inputs)
        assert labels == [f"Baseline inputs: rated {power:g} kW at {speed:g} rpm, fuel {density:g} kg/L"]
        inputs[0].set_value(31.5).run()
        assert [p.proto.popover.label for p in at.get("popover") if p.proto.popover.label.startswith("Baseline inputs")] == [
            f"Baseline inputs: rated 31.5 kW at {speed:g} rpm, fuel {density:g} kg/L"]
    assert seen["validation"] == seen["maps"]  # one set of inputs and bounds, whatever the page


def test_pair_range_sliders_apply_together_on_the_button():
    at = open_page(new_app(), "scenarios")
    at.select_slider(key="pair_resolution").set_value(21).run()

    def x_range():
        chart = next(c for c in at.get("plotly_chart") if "scenario A beside scenario B" in str(c.proto))
        return json.loads(chart.proto.spec)["layout"]["xaxis"]["range"]

    before = x_range()
    at.slider(key="pair_speed_range").set_value((1800.0, 2400.0)).run()
    assert x_range() == before, "a slider step alone does not rerun the maps"
    at.slider(key="pair_speed_range").set_value((1800.0, 2400.0))
    next(b for b in at.button if b.label == "Apply ranges").click().run()
    low, high = x_range()
    assert low < 1800.0 < low + 20 and high - 20 < 2400.0 < high

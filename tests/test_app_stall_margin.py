"""Pages with a stall margin, driven headlessly with AppTest: the Maps page's lever-setting optimum moves off the
setting that stalls in the jam (as `optimum --set-speed` has it), the Design page names the design that fails."""

from __future__ import annotations

import json

import numpy as np
from test_app import new_app, open_page
from test_app_studies import frame_with

from collector_model.cli.main import main
from collector_model.model import governor
from collector_model.model.dynamics import powertrain
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import fuel_optimal_set_speed
from collector_model.studies.limits import OperatingLimits
from collector_model.studies.transients import longest_jam_survived
from collector_model.workbench import validation_workbench as VW

MARGIN = 1.2  # [s]
TORQUE = 2000.0  # [N m]: a soil heavy enough for the jam to stall the engine at the lower lever settings
TRAVEL = 0.5  # [m/s]


def test_the_maps_lever_setting_optimum_survives_the_margin_and_matches_the_command_line(capsys):
    at = new_app()
    # the widgets' values before the page first draws its maps (a coarse grid: the optimum searches are the subject)
    for key, value in (("map_resolution", 21), ("map_set_speed", True), ("map_torque", TORQUE),
                       ("map_stall_margin", MARGIN), ("map_answer_speeds", f"{TRAVEL}")):
        at.session_state[key] = value
    open_page(at, "maps")
    assert not at.exception and not at.error, [e.proto for e in at.error]
    table = frame_with(at, "set_engine_speed_rpm")
    lever = table.loc[table["system"] == "full system", "set_engine_speed_rpm"].item()
    argv = ["optimum", "--set-speed", "--travel-speed", f"{TRAVEL}:{TRAVEL}:1", "--sprocket-torque-nm", str(TORQUE),
            "--json", "--min-stall-margin-s", str(MARGIN)]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)[0]["set_engine_speed_rpm"] == lever, "the command line's optimum"
    # by hand: the longest jam each lever setting survives, bisected, at the page's and at the optimum without margin
    wb = at.session_state["workbench"]
    heavy, droop = Scenario(sprocket_torque_nm=TORQUE), VW.fit_droop(wb.report)
    min_flow = OperatingLimits(at.number_input(key="map_min_flow").value, relief_events=False)
    free = fuel_optimal_set_speed(TRAVEL, wb.calibration, droop, heavy, limits=min_flow)["set_engine_speed_rpm"].item()
    train = powertrain(wb.calibration, droop, heavy)
    longest = longest_jam_survived(train, np.array([free, lever]), TRAVEL, max_jam_s=1.5)
    assert longest[0] < MARGIN <= longest[1] and lever > free


def test_the_design_page_names_the_baseline_that_fails_the_margin_and_searches_designs_that_survive():
    at = open_page(new_app(), "design")
    at.session_state["study_scenarios"] = (Scenario(), Scenario(name="high relief", relief_pressure_bar=400.0))
    at.run()
    at.selectbox(key="design_scenario").set_value("high relief").run()
    key = "hydraulics.relief_pressure_bar"
    at.multiselect(key="design_variables").set_value([key]).run()
    at.number_input(key="design_torque_high relief").set_value(TORQUE)
    at.number_input(key=f"design_lo_{key}").set_value(200.0)
    at.number_input(key=f"design_hi_{key}").set_value(260.0)
    at.number_input(key="design_stall_margin").set_value(MARGIN).run()
    at.button(key="design_run").click().run(timeout=120)
    assert not at.exception and not at.error, [e.proto for e in at.error]
    [warning] = [w.value for w in at.warning if "baseline breaks the limits" in w.value]
    assert "min_stall_margin" in warning and "fails at 0.4 m/s" in warning
    [info] = [i.value for i in at.info if i.value.startswith("Stall margin")]
    assert f"{MARGIN:g} s required" in info and "the baseline at 0.4 m/s" in info
    request = at.session_state["design_request"]
    assert request.min_stall_margin_s == MARGIN and request.droop_key is not None
    # by hand: every operating point of the best design survives the jam (its longest jam bisected)
    wb = at.session_state["workbench"]
    schedule = frame_with(at, "design", "time_share")
    best = schedule[schedule["design"] == "best design"]
    relief = frame_with(at, "variable", "best")["best"].item()
    train = powertrain(wb.calibration, VW.fit_droop(wb.report),
                       Scenario(sprocket_torque_nm=TORQUE, relief_pressure_bar=relief))
    lever = governor.set_speed_for_engine_speed(best["engine_speed_rpm"].to_numpy(), best["engine_power_kw"].to_numpy(),
                                                train.droop)
    longest = longest_jam_survived(train, lever, best["travel_speed_m_per_s"].to_numpy(), max_jam_s=1.5)
    assert (longest >= MARGIN - 0.05).all(), "within the bisection's resolution among other runs"

"""Pages with a stall margin, driven headlessly with AppTest: the Maps page's lever-setting optimum moves off the
setting that stalls in the jam (as `optimum --set-speed` has it), the Design page names the design that fails."""

from __future__ import annotations

import json

import numpy as np
from test_app import new_app, open_page
from test_app_studies import frame_with

from collector_model.cli.main import main
from collector_model.model.dynamics import powertrain
from collector_model.model.simulation import Scenario
from collector_model.studies.transients import longest_jam_survived
from collector_model.workbench import validation_workbench as VW

MARGIN = 1.2  # [s]
TORQUE = 2000.0  # [N m]: a soil heavy enough for the jam to stall the engine at the lower lever settings
TRAVEL = 0.5  # [m/s]


def test_the_maps_lever_setting_optimum_survives_the_margin_and_matches_the_command_line(capsys):
    at = open_page(new_app(), "maps")
    at.select_slider(key="map_resolution").set_value(21)
    at.toggle(key="map_set_speed").set_value(True)
    next(b for b in at.button if b.label == "Apply ranges").click()
    at.number_input(key="map_torque").set_value(TORQUE)
    at.number_input(key="map_stall_margin").set_value(MARGIN)
    at.text_input(key="map_answer_speeds").set_value(f"{TRAVEL}").run()
    assert not at.exception and not at.error, [e.proto for e in at.error]
    table = frame_with(at, "set_engine_speed_rpm")
    lever = table.loc[table["system"] == "full system", "set_engine_speed_rpm"].item()
    argv = ["optimum", "--set-speed", "--travel-speed", f"{TRAVEL}:{TRAVEL}:1", "--sprocket-torque-nm", str(TORQUE),
            "--json"]
    assert main(argv) == 0
    free = json.loads(capsys.readouterr().out)[0]["set_engine_speed_rpm"]
    assert main([*argv, "--min-stall-margin-s", str(MARGIN)]) == 0
    assert json.loads(capsys.readouterr().out)[0]["set_engine_speed_rpm"] == lever, "the command line's optimum"
    # by hand: the longest jam each lever setting survives, bisected, at the page's and at the free optimum
    wb = at.session_state["workbench"]
    train = powertrain(wb.calibration, VW.fit_droop(wb.report), Scenario(sprocket_torque_nm=TORQUE))
    longest = longest_jam_survived(train, np.array([free, lever]), TRAVEL, max_jam_s=3.0)
    assert longest[0] < MARGIN <= longest[1] and lever > free

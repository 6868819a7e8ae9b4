"""The Transients page and the transient / size-engine commands: same actions, same numbers."""

import json

import numpy as np
import pandas as pd
import pytest
from test_app import new_app, open_page

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.inputs.work_profile import read_work_profile
from collector_model.model.simulation import Scenario
from collector_model.plots import transient_figures as figures
from collector_model.workbench import transient_workbench as TW


def test_page_actions_and_their_figures(cal, report):
    # the page (opened with every page by test_app's router test) calls these and draws these figures
    droop = TW.droop_of(report)
    defaults = TW.page_defaults(cal)
    assert defaults["lever_rpm"] > 0 and defaults["displacements"]
    result, response, table = TW.transient_run(cal, droop, defaults["lever_rpm"], defaults["travel_speed_m_per_s"],
                                               TW.events_from_table(TW.DEFAULT_EVENTS), 1.6, 0.02)
    assert table["sag_rpm"].iloc[0] > 0 and "assumptions" in table
    fig = figures.transient_figure(result)
    assert len(fig.data) == 7 and "assumed" in fig.layout.title.text
    smap = TW.transient_stall_map(cal, droop, [1400.0, 2600.0], [0.2], max_jam_s=0.5, step_s=0.02)
    assert smap.longest_jam_s.shape == (2, 1)
    assert figures.stall_map_figure(smap).layout.meta["export_name"] == "stall_map"
    with pytest.raises(InputError):
        TW.transient_stall_map(cal, droop, list(range(100)), list(range(100)))


def test_transient_command_json_matches_the_page_action(cal, report, capsys):
    code = main(["transient", "--lever-rpm", "2000", "--travel-speed", "0.3", "--event", "jam:0.5:0.4",
                 "--event", "soil_torque:1:1:300:0.2", "--duration-s", "2", "--step-s", "0.005", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    events = (TW.parse_event("jam:0.5:0.4"), TW.parse_event("soil_torque:1:1:300:0.2"))
    _res, _resp, table = TW.transient_run(cal, TW.droop_of(report), 2000.0, 0.3, events, 2.0, 0.005)
    assert doc["response"]["sag_rpm"] == pytest.approx(table["sag_rpm"].iloc[0], rel=1e-12)
    assert any("governor_time_constant_s" in a for a in doc["assumptions"])


def test_size_engine_command_json_and_csv(cal, report, tmp_path, capsys):
    profile = tmp_path / "profile.csv"
    profile.write_text("travel_speed_m_per_s,time_share\n0.2,1\n")
    out = tmp_path / "sizing.csv"
    code = main(["size-engine", "--displacement-cc", "900", "--no-calibrated", "--profile", str(profile),
                 "--step-s", "0.02", "--max-jam-s", "0.5", "--json", "--out", str(out)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    names = [r["engine"] for r in doc["table"]]
    assert names == ["900 cm3 (scaled)"]
    direct = TW.engine_sizing(cal, TW.droop_of(report), read_work_profile(profile), [900.0], (), False, step_s=0.02,
                              max_jam_s=0.5)
    assert doc["smallest"] == direct.smallest
    assert pd.read_csv(out)["fuel_l_per_ha"].tolist() == pytest.approx(direct.table["fuel_l_per_ha"].tolist(),
                                                                      rel=1e-12, nan_ok=True)
    fig = figures.sizing_figure(direct)
    assert len(fig.data[0].x) == 1 and "Engine sizing" in fig.layout.title.text


def test_stall_map_command_json_matches_the_page_action(cal, report, capsys):
    # the Transients page computes its stall map through transient_stall_map with the same droop and defaults
    code = main(["transient", "--lever-rpm", "1500", "--travel-speed", "0.3", "--sprocket-torque-nm", "2000",
                 "--duration-s", "1", "--step-s", "0.02", "--stall-map", "--lever-range", "1400:2600:600",
                 "--travel-range", "0.2:0.4:0.2", "--max-jam-s", "3", "--map-step-s", "0.02", "--json"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    page = TW.transient_stall_map(cal, TW.droop_of(report), [1400.0, 2000.0, 2600.0], [0.2, 0.4],
                                  Scenario(sprocket_torque_nm=2000.0), max_jam_s=3.0, step_s=0.02)
    cli_jams = [r["longest_jam_s"] if r["reachable"] else np.nan for r in doc["stall_map"]]
    cli_jams = [np.inf if j is None else j for j in cli_jams]  # JSON has no infinity: null where no jam tried stalls
    # 1400 rpm: stalls at 0.2 m/s, 0.4 m/s out of reach; 2000 rpm survives at 0.2 and stalls at 0.4; 2600 never stalls
    np.testing.assert_array_equal(np.isfinite(cli_jams), [True, False, False, True, False, False])
    assert np.isnan(cli_jams[1]) and np.isinf(cli_jams[2])
    np.testing.assert_allclose(cli_jams, page.to_frame()["longest_jam_s"], rtol=1e-12)
    np.testing.assert_allclose([np.inf if m is None else m for m in doc["fuel_optimal_margin_s"]],
                               page.optimal_margin_s(), rtol=1e-12)


@pytest.mark.parametrize("bad", [
    lambda: TW.parse_event("jam"),
    lambda: TW.parse_event("flood:1"),
    lambda: TW.parse_event("jam:x"),
    lambda: TW.events_from_table(pd.DataFrame({"kind": ["jam"], "start_s": [-1.0]})),
    lambda: TW.events_from_table(pd.DataFrame({"start_s": [1.0]})),
    lambda: TW.events_from_table(pd.DataFrame({"kind": ["jam"] * 21, "start_s": [1.0] * 21})),
    lambda: TW.check_run(500.0, 0.001),
    lambda: TW.check_run(5.0, 1.0),
    lambda: TW.parse_displacements("900, big"),
    lambda: TW.parse_displacements("-5"),
    lambda: TW.parse_engine_files("only.csv"),
])
def test_bad_requests_are_refused(bad):
    with pytest.raises(InputError):
        bad()


def test_bad_command_line_values_exit_with_a_message(capsys):
    assert main(["transient", "--lever-rpm", "2000", "--travel-speed", "0.3", "--duration-s", "1000"]) == 2
    assert "duration" in capsys.readouterr().err
    assert TW.parse_engine_files("a.csv:b.csv:1500") == ("a.csv", "b.csv", 1500.0)
    assert TW.parse_engine_files("a.csv:b.csv") == ("a.csv", "b.csv", None)
    assert TW.events_from_table(None) == ()


def test_transient_command_text_stall_map_and_csv(tmp_path, capsys):
    out = tmp_path / "run.csv"
    code = main(["transient", "--lever-rpm", "1500", "--travel-speed", "0.3", "--sprocket-torque-nm", "2000",
                 "--duration-s", "2", "--step-s", "0.01", "--inertia-kg-m2", "0.25", "--stall-map",
                 "--lever-range", "1400:2600:1200", "--travel-range", "0.3:0.3:0.1", "--max-jam-s", "0.5",
                 "--map-step-s", "0.02", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "STALLED" in text and "assumed: governor_time_constant_s" in text and "rotating_inertia" not in text
    assert "longest_jam_s" in text
    run = pd.read_csv(out)
    assert {"time_s", "engine_speed_rpm", "rack", "load_torque_nm"} <= set(run.columns)


def test_the_page_keeps_its_run_and_figure_across_page_switches(cal, report):
    """Back on Transients with nothing changed, the run and its figure are those of the last visit (kept, not
    integrated and built again); a new lever setting integrates a new run, whose sag is the action's own."""
    at = open_page(new_app(), "transients")
    kept = at.session_state["kept_figures"]["transient_run"][1]
    sag = [m.value for m in at.metric if m.label == "Speed sag [rpm]"]
    open_page(open_page(at, "data"), "transients")
    assert at.session_state["kept_figures"]["transient_run"][1] is kept
    assert [m.value for m in at.metric if m.label == "Speed sag [rpm]"] == sag
    [lever] = [n for n in at.number_input if n.key == "tr_lever"]
    lever.set_value(lever.value + 200.0).run()
    assert not at.exception
    assert at.session_state["kept_figures"]["transient_run"][1] is not kept
    events = TW.events_from_table(TW.DEFAULT_EVENTS)
    _result, _response, table = TW.transient_run(cal, TW.droop_of(report), lever.value,
                                                 TW.page_defaults(cal)["travel_speed_m_per_s"], events, 5.0, 0.005,
                                                 Scenario(), TW.dynamics_for(cal))
    shown = [m.value for m in at.metric if m.label == "Speed sag [rpm]"]
    assert shown == [f"{table['sag_rpm'].iloc[0]:.0f}"]


def test_the_stall_map_and_duty_cycle_figures_are_kept_across_page_switches():
    """A stall map computed on Transients and the Duty cycle figure are kept for what they were made from: a switch
    back shows the same figures, not ones built again."""
    at = open_page(new_app(), "transients")
    at.text_input(key="tr_map_levers").set_value("1400:2600:1200")
    at.text_input(key="tr_map_speeds").set_value("0.2:0.2:0.1")
    at.number_input(key="tr_max_jam").set_value(0.5)
    at.button(key="tr_map_go").click().run()
    assert not at.exception and not at.error, [e.value for e in at.error]
    assert at.session_state["tr_map"].longest_jam_s.shape == (2, 1)
    stall = at.session_state["kept_figures"]["stall_map"][1]
    open_page(at, "duty_cycle")
    duty = at.session_state["kept_figures"]["duty_cycle"][1]
    open_page(open_page(at, "data"), "transients")
    assert at.session_state["kept_figures"]["stall_map"][1] is stall
    open_page(at, "duty_cycle")
    assert at.session_state["kept_figures"]["duty_cycle"][1] is duty

"""Optima on a limit of their search are flagged; scenarios compare at a chosen engine speed; flow notes."""

from __future__ import annotations

import numpy as np
import pytest
from test_app import new_app, open_page

from collector_model.identify.calibration import calibrate
from collector_model.inputs.datasets import default_datasets
from collector_model.model.hydraulics import pump_flow
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import at_search_limit, fuel_optimal_operation
from collector_model.studies.comparison import compare_scenarios


@pytest.fixture(scope="module")
def cal():
    return calibrate(default_datasets()).calibration


def test_at_search_limit_by_hand():
    got = at_search_limit(np.array([0, 3, 5, 2]), 6, np.array([0.5, 0.5, 0.5, 1.0]))
    assert got.tolist() == [True, False, True, True]
    # a single engine speed is no search: only full displacement counts
    assert at_search_limit(np.array([0, 0]), 1, np.array([0.4, 1.0])).tolist() == [False, True]


def test_optimum_records_carry_the_flag(cal):
    opt = fuel_optimal_operation([0.2, 0.4], cal, engine_speed_range_rpm=(1700.0, 2600.0), engine_speed_step_rpm=10.0)
    on_lower = opt["engine_speed_rpm"].to_numpy() == 1700.0
    full = opt["displacement_ratio"].to_numpy() >= 1 - 1e-9
    assert opt["at_search_limit"].tolist() == (on_lower | full).tolist()
    wide = fuel_optimal_operation([0.4], cal, engine_speed_range_rpm=(800.0, 2600.0), engine_speed_step_rpm=10.0)
    assert wide["engine_speed_rpm"].iloc[0] < 1700.0 or not wide["at_search_limit"].iloc[0]


def test_variable_pump_comparison_at_the_limit_and_at_a_chosen_speed(cal):
    scenarios = [Scenario(), Scenario(name="variable 17", pump="variable", variable_flow_l_per_min=17.0)]
    table = compare_scenarios(scenarios, [0.4], cal, (1700.0, 2600.0), 10.0)
    var = table[table["scenario"] == "variable 17"].iloc[0]
    fixed_flow = pump_flow(var["engine_speed_rpm"], cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio,
                           cal.pump_volumetric_efficiency)
    assert var["engine_speed_rpm"] == 1700.0 and bool(var["at_search_limit"])
    assert fixed_flow < 17.0 and "exceeds the fixed pump" in var["note"]
    assert table[table["scenario"] == "baseline"]["note"].iloc[0] == ""
    at = compare_scenarios(scenarios, [0.2, 0.4], cal, engine_speed_rpm=2300.0)
    assert (at["engine_speed_rpm"] == 2300.0).all() and not at["at_search_limit"].any()
    # at 2300 rpm the fixed pump gives more than 17 L/min: no note
    assert (at["note"] == "").all()


def test_scenarios_page_marks_limits_notes_flow_and_compares_at_a_chosen_speed():
    at = new_app()
    at.session_state["study_scenarios"] = (Scenario(), Scenario(name="variable 17", pump="variable",
                                                                 variable_flow_l_per_min=17.0))
    open_page(at, "scenarios")
    warnings = [w.value for w in at.warning]
    assert any("lie on a limit of the search" in w for w in warnings), warnings
    assert any("exceeds the fixed pump" in w for w in warnings)
    assert "Optimum on a limit of the search" in "".join(str(c.proto) for c in at.get("plotly_chart"))
    at.radio(key="compare_mode").set_value("at a chosen engine speed").run()
    at.number_input(key="compare_engine_speed").set_value(2300.0).run()
    at.toggle(key="compare_full_table").set_value(True).run()
    assert not at.exception
    [table] = [d.value for d in at.dataframe if "saving_pct" in d.value.columns]
    feasible = table[table["feasible"]]
    assert len(feasible) and (feasible["engine_speed_rpm"] == 2300.0).all()

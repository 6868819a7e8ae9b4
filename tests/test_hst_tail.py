"""The HST curve above 80 % displacement as an explicit assumption, and the driving-only optimum's sensitivity to it."""

from __future__ import annotations

import numpy as np
import pytest
from test_app import new_app, open_page

from collector_model.dashboard import workbench as W
from collector_model.inputs.scenarios import load_scenario
from collector_model.model.driving import hst_curve_with_tail
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import fuel_optimal_operation, hst_tail_sensitivity


@pytest.fixture(scope="module")
def cal():
    return W.initial_workbench().calibration


def test_tail_keeps_the_published_part_and_falls_linearly(cal):
    curve = hst_curve_with_tail(cal.hst, 10.0)
    x = np.array(cal.hst.displacement_ratio)
    kept = x <= 0.8
    assert np.array(curve.reference_efficiency)[kept] == pytest.approx(np.array(cal.hst.reference_efficiency)[kept])
    peak = max(cal.hst.reference_efficiency)
    # by hand: at 100 % the reference is 2 x 10 % of the peak below its value at 80 %
    assert curve.reference(1.0) == pytest.approx(cal.hst.reference(0.8) - 0.2 * peak)
    # the published constraint: peak at 70 %, about 2.5 % less at 80 %
    assert cal.hst.reference(0.8) / cal.hst.reference(0.7) == pytest.approx(0.975, abs=0.005)


def test_a_steep_tail_moves_the_driving_only_optimum_to_80_82_percent(cal):
    gentle = fuel_optimal_operation([0.6], cal, Scenario(driving_only=True), engine_speed_step_rpm=10.0)
    steep = fuel_optimal_operation([0.6], cal, Scenario(driving_only=True, hst_tail_drop_pct_per_10pct=10.0),
                                   engine_speed_step_rpm=10.0)
    assert gentle["displacement_ratio"].iloc[0] > 0.95
    assert 0.80 <= steep["displacement_ratio"].iloc[0] <= 0.82
    table = hst_tail_sensitivity(cal, [0.6], (0.0, 10.0))
    assert table["hst_tail_drop_pct_per_10pct"].tolist() == [0.0, 10.0]
    assert table["displacement_pct"].iloc[1] == pytest.approx(100 * steep["displacement_ratio"].iloc[0])


def test_scenario_key_round_trip(tmp_path):
    path = tmp_path / "tail.toml"
    path.write_text("[driving]\nhst_tail_drop_pct_per_10pct = 12.5\n", encoding="utf-8")
    assert load_scenario(path).hst_tail_drop_pct_per_10pct == 12.5


def test_efficiencies_page_shows_the_sensitivity():
    at = open_page(new_app(), "efficiencies")
    at.number_input(key="hst_tail_drop").set_value(12.0).run()
    assert not at.exception
    [table] = [d.value for d in at.dataframe if "hst_tail_drop_pct_per_10pct" in d.value.columns]
    assert 12.0 in set(table["hst_tail_drop_pct_per_10pct"])

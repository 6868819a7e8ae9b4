"""Lever-setting (set-speed) maps and their optimum keep the conveyors' minimum flow, as the engine-speed maps do."""

import json

import numpy as np
import pytest

from collector_model.cli.main import main
from collector_model.model import governor
from collector_model.studies import analysis
from collector_model.studies.limits import OperatingLimits
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting as R
from collector_model.workbench import validation_workbench as VW

#: The study machine's fixed pump: 14 cm3/rev at 0.7 x engine speed, so a flow of 20 L/min at eta_v needs
#: 20 / (14 * 0.7 * eta_v / 1000) = 2054 rpm of actual (drooped) engine speed.
MIN_FLOW_L_PER_MIN = 20.0


@pytest.fixture(scope="module")
def droop(report):
    return governor.fit_droop_to_tests(report.hydraulic_tests)


def needed_speed_rpm(cal):
    """Actual engine speed [rpm] at which the fixed pump gives the minimum flow, by hand."""
    assert (cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio) == (14.0, 0.7)
    return MIN_FLOW_L_PER_MIN / (14.0 * 0.7 * cal.pump_volumetric_efficiency / 1000.0)


def test_set_speed_optimum_keeps_the_minimum_flow(cal, droop):
    n_min = needed_speed_rpm(cal)
    assert n_min == pytest.approx(2054.1, abs=0.1)
    v = [0.3, 0.5]
    free = analysis.fuel_optimal_set_speed(v, cal, droop, None, (1700.0, 2600.0), 10.0)
    held = analysis.fuel_optimal_set_speed(v, cal, droop, None, (1700.0, 2600.0), 10.0,
                                           limits=OperatingLimits(MIN_FLOW_L_PER_MIN))
    # without the limit the least fuel is at a low speed (1526 and 1674 rpm actual), below the flow's 2054 rpm
    assert (free["engine_speed_rpm"] < n_min - 300).all()
    # with it, the least fuel of the lever settings whose drooped speed reaches 2054 rpm (2065 and 2060 rpm)
    assert held["feasible"].all() and (held["engine_speed_rpm"] >= n_min).all()
    assert (held["engine_speed_rpm"] < n_min + 20.0).all(), held
    settings = np.arange(1700.0, 2600.0 + 1e-9, 10.0)
    for speed, fuel in zip(v, held["fuel_rate_kg_per_h"], strict=True):
        sim = governor.simulate_at_set_speed_and_travel_speed(settings, speed, cal, droop)
        fast_enough = sim.feasible & (sim.engine_speed_rpm >= n_min)  # flow by hand: proportional to actual speed
        assert fuel == pytest.approx(np.min(np.where(fast_enough, sim.fuel_rate_kg_per_h, np.inf)), rel=1e-12)
    assert (held["fuel_rate_kg_per_h"] > free["fuel_rate_kg_per_h"]).all()


def test_set_speed_maps_and_named_speeds_keep_the_minimum_flow(cal, droop):
    request = AW.MapRequest(resolution=11, min_flow_l_per_min=MIN_FLOW_L_PER_MIN).resolved(cal)
    bundle = VW.compute_set_speed_maps(cal, request, droop)
    ok = bundle.optimal_full["feasible"].to_numpy()
    assert ok.any() and (bundle.optimal_full["engine_speed_rpm"].to_numpy()[ok] >= needed_speed_rpm(cal)).all()
    # the driving unit alone has no conveyors: its optimum goes below that speed
    assert bundle.optimal_driving["engine_speed_rpm"].min() < needed_speed_rpm(cal)
    named = R.optimal_at_speeds(cal, request, [0.3], droop)
    full, driving = (named[named["system"] == s].iloc[0] for s in ("full system", "driving only"))
    assert full["engine_speed_rpm"] >= needed_speed_rpm(cal) > driving["engine_speed_rpm"]


def test_optimum_command_with_set_speed_keeps_the_minimum_flow(cal, capsys, tmp_path):
    cal.save(tmp_path / "c.json")
    assert main(["optimum", "--set-speed", "--travel-speed", "0.3:0.3:0.1", "--engine-speed", "1700:2600:10", "--json",
                 "--calibration", str(tmp_path / "c.json"), "--min-flow-l-per-min", str(MIN_FLOW_L_PER_MIN)]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert needed_speed_rpm(cal) <= row["engine_speed_rpm"] < needed_speed_rpm(cal) + 20.0

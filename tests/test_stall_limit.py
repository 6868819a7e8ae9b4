"""A stall margin as a limit of the fuel-optimal search: the optimum moves to the cheapest point that survives."""

import json

import numpy as np
import pytest

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.model import governor
from collector_model.model.dynamics import powertrain
from collector_model.model.simulation import Scenario, simulate_at_travel_speed
from collector_model.studies.analysis import fuel_optimal_operation
from collector_model.studies.limits import OperatingLimits
from collector_model.studies.stall_limit import stall_safe_fuel, survives_jam
from collector_model.studies.transients import longest_jam_survived
from collector_model.workbench import validation_workbench as VW
from collector_model.workbench.analysis_workbench import MapRequest, compute_maps
from collector_model.workbench.state import initial_workbench

HEAVY = Scenario(sprocket_torque_nm=2000.0)  # a soil that loads the drive enough for jams to stall at low speeds
SPEEDS = np.arange(1400.0, 2001.0, 100.0)
TRAVEL = 0.4  # [m/s]
MARGIN = 1.0  # [s]


@pytest.fixture(scope="module")
def droop(report):
    return governor.fit_droop_to_tests(report.hydraulic_tests)


@pytest.fixture(scope="module")
def expected(cal, droop):
    """The cheapest grid point whose longest jam survived (by bisection) is at least the margin, and the unlimited
    optimum's longest jam."""
    sim = simulate_at_travel_speed(SPEEDS, TRAVEL, cal, HEAVY)
    lever = governor.set_speed_for_engine_speed(sim.engine_speed_rpm, sim.engine_power_kw, droop)
    longest = longest_jam_survived(powertrain(cal, droop, HEAVY), lever, TRAVEL, max_jam_s=3.0)
    fuel = np.where(sim.feasible, sim.fuel_rate_kg_per_h, np.inf)
    safe = np.where(longest >= MARGIN, fuel, np.inf)
    return SPEEDS[np.argmin(safe)], longest[np.argmin(fuel)]


def test_a_stall_margin_moves_the_optimum_to_the_cheapest_point_that_survives(cal, droop, expected):
    safe_speed, longest_at_free_optimum = expected
    free = fuel_optimal_operation(TRAVEL, cal, HEAVY, (1400.0, 2000.0), 100.0)
    limited = fuel_optimal_operation(TRAVEL, cal, HEAVY, (1400.0, 2000.0), 100.0,
                                     OperatingLimits(min_stall_margin_s=MARGIN), droop=droop)
    assert longest_at_free_optimum < MARGIN  # the limit binds: the fuel-optimal point stalls in a 1 s jam
    assert limited["engine_speed_rpm"].iloc[0] == safe_speed > free["engine_speed_rpm"].iloc[0]
    assert limited["fuel_rate_kg_per_h"].iloc[0] > free["fuel_rate_kg_per_h"].iloc[0]


def test_the_command_line_optimum_takes_the_margin(capsys, expected):
    argv = ["optimum", "--travel-speed", f"{TRAVEL}:{TRAVEL}:1", "--engine-speed", "1400:2000:100",
            "--sprocket-torque-nm", "2000", "--min-flow-l-per-min", "0", "--json", "--min-stall-margin-s", str(MARGIN)]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out)[0]["engine_speed_rpm"] == expected[0]


def test_the_maps_optima_all_survive_the_margin(cal, droop):
    grid = ("travel_speed", (1400.0, 2000.0), (0.38, 0.42), 3, (1600.0, 1800.0))
    free = compute_maps(cal, MapRequest(*grid, sprocket_torque_nm=2000.0)).optimal_full
    limited = compute_maps(cal, MapRequest(*grid, sprocket_torque_nm=2000.0, min_stall_margin_s=MARGIN,
                                           droop=droop)).optimal_full
    ok = limited["feasible"].to_numpy()
    assert ok.any() and (limited["engine_speed_rpm"][ok] >= free["engine_speed_rpm"][ok]).all()
    assert (limited["engine_speed_rpm"][ok] > free["engine_speed_rpm"][ok]).any()
    sim = simulate_at_travel_speed(limited["engine_speed_rpm"][ok].to_numpy(),
                                   limited["travel_speed_m_per_s"][ok].to_numpy(), cal, HEAVY)
    lever = governor.set_speed_for_engine_speed(sim.engine_speed_rpm, sim.engine_power_kw, droop)
    assert survives_jam(powertrain(cal, droop, HEAVY), lever, sim.travel_speed_m_per_s, MARGIN).all()


def test_candidates_are_checked_in_order_of_fuel_only_as_far_as_the_optimum_needs():
    rng = np.random.default_rng(5)
    fuel = rng.uniform(3.0, 6.0, (4, 200))
    fuel[0, :] = np.inf  # a row with no candidate
    threshold = np.array([0, 150, 199, 30])  # columns below it fail
    calls = []

    def survives(r, c):
        calls.append(len(r))
        return c >= threshold[r]

    for tol in (0.0, 0.01):
        calls.clear()
        got = stall_safe_fuel(fuel, survives, tol)
        brute = np.where(np.arange(200)[None, :] >= threshold[:, None], fuel, np.inf)
        best = np.argmin(brute, axis=1)
        np.testing.assert_array_equal(np.argmin(got, axis=1)[1:], best[1:])
        lowest = brute.min(axis=1, keepdims=True)
        near = brute <= lowest * (1 + tol)
        np.testing.assert_array_equal(np.where(near, got, 0.0), np.where(near, brute, 0.0))  # every near tie checked
        assert sum(calls) < 3 * 200  # not every candidate


def test_the_lever_for_an_engine_speed_holds_it_on_the_droop(droop):
    n, p = np.array([1500.0, 2200.0, 2600.0, 2000.0]), np.array([5.0, 20.0, 35.0, 0.0])
    lever = governor.set_speed_for_engine_speed(n, p, droop)
    np.testing.assert_allclose(lever - governor.droop_slope(lever, droop) * p, n, rtol=1e-12)


@pytest.mark.parametrize("margin", [-0.5, float("nan"), 11.0, "1"])
def test_a_bad_stall_margin_is_refused_by_name(margin):
    with pytest.raises(InputError, match="stall margin"):
        OperatingLimits(min_stall_margin_s=margin)
    with pytest.raises(InputError, match="stall margin"):
        MapRequest(min_stall_margin_s=margin)


def test_a_stall_margin_without_a_droop_is_refused(cal):
    with pytest.raises(InputError, match="droop"):
        fuel_optimal_operation(TRAVEL, cal, HEAVY, (1400.0, 2000.0), 100.0, OperatingLimits(min_stall_margin_s=MARGIN))


def test_the_maps_page_options_carry_the_margin_and_the_droop():
    wb = initial_workbench()
    assert VW.stall_margin_options(wb, 0.0) == {}
    assert VW.stall_margin_options(wb, 1.0) == {"min_stall_margin_s": 1.0,
                                                "droop_key": VW.droop_key(VW.fit_droop(wb.report))}

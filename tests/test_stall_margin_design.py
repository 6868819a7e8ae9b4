"""A stall margin in the design optimiser and on lever settings, against brute-force searches over jam runs.

Every expectation checks all candidates of a search with jam runs at once (no cheapest-first order) or bisects the
longest jam survived at each lever setting, and picks the cheapest surviving point by hand.
"""

import json

import numpy as np
import pandas as pd
import pytest

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.inputs.work_profile import work_profile
from collector_model.model import governor
from collector_model.model.dynamics import powertrain, stacked_powertrain
from collector_model.model.integration import simulate_transient
from collector_model.model.simulation import Scenario, simulate_at_travel_speed
from collector_model.studies.analysis import fuel_optimal_set_speed
from collector_model.studies.design import DesignProblem, compass_search, optimise_design, parse_vary
from collector_model.studies.limits import OperatingLimits, allowed_points
from collector_model.studies.stall_limit import jam_program, jam_survival, survives_jam
from collector_model.studies.transients import longest_jam_survived

HEAVY = Scenario(sprocket_torque_nm=2000.0)  # a soil heavy enough for a 1.2 s jam to stall the engine at low speeds
MARGIN = 1.2  # [s]
SPEEDS = (1400.0, 1900.0)  # engine speeds searched [rpm]: at 0.5 m/s only 1900 rpm carries the load
STEP = 50.0
LIMITS = OperatingLimits(0.0, 1.0, min_stall_margin_s=MARGIN)
RELIEF = "hydraulics.relief_pressure_bar=150:220"  # a lower relief setting makes a jam lighter
BISECTION_S = 0.05  # [s]: how far a longest jam bisected among other runs may fall short of one a point survives


@pytest.fixture(scope="module")
def droop(report):
    return governor.fit_droop_to_tests(report.hydraulic_tests)


@pytest.fixture(scope="module")
def problem(cal, droop):
    profile = work_profile(pd.DataFrame({"travel_speed_m_per_s": [0.3, 0.5], "time_share": [0.6, 0.4]}))
    return DesignProblem(HEAVY, (parse_vary(RELIEF),), profile, cal, LIMITS, SPEEDS, STEP, droop=droop)


def brute_force(problem, relief_bar, droop):
    """Cheapest point of each profile speed meeting the steady limits and surviving the jam, every candidate run;
    ``(engine speeds [rpm] (NaN where none), fuel per hectare [L/ha] (NaN unless every speed has one))``."""
    sc = problem.scenario_at([relief_bar])
    v = problem.profile.travel_speed_m_per_s
    n = problem.speeds_rpm
    sim = simulate_at_travel_speed(n[None, :], v[:, None], problem.calibration, sc)
    lever = governor.set_speed_for_engine_speed(sim.engine_speed_rpm, sim.engine_power_kw, droop)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = survives_jam(powertrain(problem.calibration, droop, sc), lever, np.broadcast_to(v[:, None], lever.shape),
                          MARGIN)
    fuel = np.where(allowed_points(sim, LIMITS) & ok, sim.fuel_rate_kg_per_h, np.inf)
    best = fuel.argmin(axis=1)
    found = np.isfinite(fuel.min(axis=1))
    w, rows = problem.profile.time_share, np.arange(v.size)
    capacity = v * 1.24 * 0.75 * 0.36  # [ha/h]: width, field efficiency (Scenario defaults), m/s -> km/h x 0.1 ha
    per_ha = np.sum(w * fuel[rows, best]) / (0.835 * np.sum(w * capacity)) if found.all() else np.nan
    return np.where(found, n[best], np.nan), per_ha


def test_a_design_is_feasible_only_where_its_optimal_points_survive_the_jam(problem, droop):
    baseline = problem.evaluate(problem.base)  # the machine's relief setting, 220 bar
    speeds, per_ha = brute_force(problem, 220.0, droop)
    assert np.isnan(per_ha) and np.isnan(speeds[1]) and not baseline.feasible
    assert baseline.failing == {"min_stall_margin": [0.5]}, "the jam stalls the only point that carries 0.5 m/s"
    light = problem.evaluate(problem.scenario_at([160.0]))
    speeds, per_ha = brute_force(problem, 160.0, droop)
    assert light.feasible and light.fuel_l_per_ha == pytest.approx(per_ha, rel=1e-12)
    np.testing.assert_array_equal(light.schedule["engine_speed_rpm"], speeds)
    free = DesignProblem(HEAVY, problem.variables, problem.profile, problem.calibration, OperatingLimits(0.0, 1.0,
                         relief_events=False), SPEEDS, STEP).evaluate(problem.base)
    assert free.feasible, "without the margin the baseline is feasible"


def test_the_search_finds_a_design_that_survives_and_names_the_baseline_that_fails(problem, droop):
    result = optimise_design(problem, popsize=4, maxiter=3, polish=False)  # each polish step is a jam integration
    sweep = np.linspace(150.0, 220.0, 5)
    fuel = np.array([brute_force(problem, r, droop)[1] for r in sweep])
    assert np.isfinite(fuel).any() and np.isnan(fuel[-1])
    relief = result.values["hydraulics.relief_pressure_bar"]
    assert result.best.feasible and result.best.fuel_l_per_ha <= np.nanmin(fuel) * (1 + 1e-12)
    assert result.best.fuel_l_per_ha == pytest.approx(brute_force(problem, relief, droop)[1], rel=1e-12)
    assert not result.baseline.feasible and 0 < result.n_failed_stall_margin < result.n_evaluations
    text = result.stall_margin_text()
    assert text.startswith("Stall margin 1.2 s required") and "the baseline at 0.5 m/s" in text
    doc = result.to_dict()
    assert doc["limits"]["min_stall_margin_s"] == MARGIN and doc["baseline_failing_stall_margin"]
    assert "stall margin of 1.2 s" in result.to_toml()


def test_with_a_margin_the_polish_polls_designs_together_and_never_loses_to_the_evolution(problem, droop):
    rough = optimise_design(problem, popsize=4, maxiter=3, polish=False)
    polished = optimise_design(problem, popsize=4, maxiter=3)
    assert polished.best.feasible and polished.best.fuel_l_per_ha <= rough.best.fuel_l_per_ha
    relief = polished.values["hydraulics.relief_pressure_bar"]
    assert polished.best.fuel_l_per_ha == pytest.approx(brute_force(problem, relief, droop)[1], rel=1e-12)
    assert polished.n_evaluations > rough.n_evaluations  # the polish polled designs of its own


def test_compass_search_finds_a_bowl_s_bottom_and_a_bound_polling_every_axis_both_ways_at_once():
    calls = []

    def f_many(us):  # designs in the columns
        calls.append(us.shape)
        return np.sum((us - np.array([[0.3], [1.4]])) ** 2, axis=0)

    u = compass_search(f_many, np.array([0.5, 0.5]), f_many(np.array([[0.5], [0.5]]))[0])
    np.testing.assert_allclose(u, [0.3, 1.0], atol=1e-5)  # the second coordinate held at its bound
    assert set(calls[1:]) == {(2, 4)}  # every poll: both axes, both ways, in one call
    assert compass_search(f_many, np.array([0.3, 1.0]), 0.0).tolist() == [0.3, 1.0]  # nothing improves on it


def test_the_design_search_holds_its_jam_runs_to_the_budget(problem):
    with pytest.raises(InputError, match="stone-jam runs.*stall margin"):
        DesignProblem(HEAVY, problem.variables, problem.profile, problem.calibration,
                      OperatingLimits(min_stall_margin_s=10.0), (1000.0, 3000.0), 0.01, droop=problem.droop)


def test_optimise_design_takes_the_margin_through_the_same_validator(capsys):
    argv = ["optimise-design", "--vary", RELIEF, "--sprocket-torque-nm", "2000", "--min-flow-l-per-min", "0",
            "--max-load-factor", "1", "--engine-speed", "1400:1900:50", "--min-stall-margin-s"]
    assert main([*argv, "11"]) == 2
    assert "minimum stall margin 11.0 s" in capsys.readouterr().err


def test_a_lever_setting_optimum_moves_off_the_settings_that_stall(cal, droop):
    settings = np.arange(1500.0, 2101.0, 100.0)
    free = fuel_optimal_set_speed(0.4, cal, droop, HEAVY, (1500.0, 2100.0), 100.0)
    limited = fuel_optimal_set_speed(0.4, cal, droop, HEAVY, (1500.0, 2100.0), 100.0, LIMITS)
    # by hand: the longest jam survived at each lever setting, bisected, and the cheapest setting that survives 1 s
    sim = governor.simulate_at_set_speed_and_travel_speed(settings, 0.4, cal, droop, HEAVY)
    longest = longest_jam_survived(powertrain(cal, droop, HEAVY), settings, 0.4, max_jam_s=1.5)
    fuel = np.where(sim.feasible, sim.fuel_rate_kg_per_h, np.inf)
    expected = settings[np.argmin(np.where(longest >= MARGIN, fuel, np.inf))]
    assert longest[np.argmin(fuel)] < MARGIN, "the fuel-optimal lever setting stalls in the jam"
    assert limited["set_engine_speed_rpm"].item() == expected > free["set_engine_speed_rpm"].item()


def test_optimum_set_speed_on_the_command_line_applies_the_margin(capsys, cal, droop):
    argv = ["optimum", "--set-speed", "--travel-speed", "0.4:0.4:1", "--engine-speed", "1500:2100:100",
            "--sprocket-torque-nm", "2000", "--min-flow-l-per-min", "0", "--json"]
    assert main(argv) == 0
    free = json.loads(capsys.readouterr().out)[0]["set_engine_speed_rpm"]
    assert main([*argv, "--min-stall-margin-s", str(MARGIN)]) == 0
    limited = json.loads(capsys.readouterr().out)[0]["set_engine_speed_rpm"]
    table = fuel_optimal_set_speed(0.4, cal, droop, HEAVY, (1500.0, 2100.0), 100.0, LIMITS)
    assert limited == table["set_engine_speed_rpm"].item() > free


@pytest.mark.parametrize("pump", ["fixed", "variable"])
def test_jam_runs_of_several_designs_integrated_together_are_each_design_s_own(cal, droop, pump):
    designs = [Scenario(pump=pump, sprocket_torque_nm=t, relief_pressure_bar=r, pump_flow_scale=f,
                        max_travel_speed_m_per_s=m, variable_flow_l_per_min=q)
               for t, r, f, m, q in ((2000.0, 220.0, 1.0, 0.9, 20.0), (1500.0, 180.0, 0.8, 1.1, 15.0),
                                     (2200.0, 200.0, 1.1, 0.7, 25.0))]
    trains = [powertrain(cal, droop, sc) for sc in designs]
    lever, v, design = np.array([2100.0, 2300.0, 2500.0, 2000.0]), np.array([0.3, 0.4, 0.5, 0.25]), np.array([0, 1, 2, 1])
    together = simulate_transient(stacked_powertrain(trains, design), jam_program(lever, v, 1.0), 3.2, 0.005,
                                  record_step_s=0.1)
    for i, d in enumerate(design):
        alone = simulate_transient(trains[d], jam_program(lever[i], v[i], 1.0), 3.2, 0.005, record_step_s=0.1)
        np.testing.assert_allclose(together.engine_speed_rpm[:, i], alone.engine_speed_rpm, rtol=0, atol=1e-6)
        np.testing.assert_allclose(together.fuel_kg[:, i], alone.fuel_kg, rtol=1e-9, atol=1e-12)
        assert together.stalled[i] == alone.stalled


def test_designs_that_differ_in_a_curve_are_integrated_apart(cal, droop):
    trains = [powertrain(cal, droop, Scenario(sprocket_torque_nm=2000.0, hst_tail_drop_pct_per_10pct=tail))
              for tail in (0.0, 20.0)]
    with pytest.raises(ValueError, match="differ in hst"):
        stacked_powertrain(trains, [0, 1])
    lever, v, design = np.array([1750.0, 2400.0, 1750.0]), np.array([0.5, 0.5, 0.5]), np.array([0, 1, 1])
    expected = [survives_jam(trains[d], lever[i], v[i], MARGIN) for i, d in enumerate(design)]
    np.testing.assert_array_equal(jam_survival(trains, design, lever, v, MARGIN), expected)


def test_the_optimum_map_png_draws_survives_the_margin(cal, droop):
    from collector_model.cli.main import build_parser
    from collector_model.cli.study_commands import map_png_optimum
    from collector_model.studies.analysis import simulate_map

    speeds = np.arange(1400.0, 2001.0, 50.0)
    result = simulate_map(speeds, np.linspace(0.0, 1.0, 11), cal, HEAVY)
    argv = ["map", "--engine-speed", "1400:2000:50", "--displacement", "0:100:10", "--sprocket-torque-nm", "2000",
            "--min-flow-l-per-min", "0"]
    curves = [map_png_optimum(build_parser().parse_args(a), result, cal, HEAVY, speeds)
              for a in (argv, [*argv, "--min-stall-margin-s", str(MARGIN)])]
    ok = [c["feasible"].to_numpy() for c in curves]
    survived = []
    for curve, feasible in zip(curves, ok, strict=True):  # by hand: the bisected longest jam at drawn points
        c = curve[feasible].iloc[::8]
        sim = simulate_at_travel_speed(c["engine_speed_rpm"].to_numpy(), c["travel_speed_m_per_s"].to_numpy(), cal, HEAVY)
        lever = governor.set_speed_for_engine_speed(sim.engine_speed_rpm, sim.engine_power_kw, droop)
        survived.append(longest_jam_survived(powertrain(cal, droop, HEAVY), lever, sim.travel_speed_m_per_s,
                                             max_jam_s=1.5))
    assert (survived[0] < MARGIN - 0.1).any(), "without the margin the drawn optimum stalls somewhere in the jam"
    # with it the curve follows the edge of the jams survived, within what a bisection among other runs resolves
    assert ok[1].any() and (survived[1] >= MARGIN - BISECTION_S).all()

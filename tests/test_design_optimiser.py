"""Design optimiser: work profiles, limits at every operating point, the search, sensitivity, the command line.

Expectations come from other paths through the code: a fine sweep of one variable through
``compare_scenarios``, a fresh ``simulate`` at each reported operating point, fuel per hectare summed by
hand from the schedule and from ``compare`` on the written BEST.toml.
"""

import json
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from collector_model.cli.main import main
from collector_model.errors import InfeasibleRequestError, InputError
from collector_model.inputs.scenarios import load_scenario
from collector_model.inputs.work_profile import default_min_flow_l_per_min, read_work_profile, work_profile
from collector_model.model.simulation import Scenario, simulate
from collector_model.studies.comparison import compare_scenarios
from collector_model.studies.design import DesignProblem, optimise_design, parse_vary
from collector_model.studies.design_sensitivity import sensitivity_lines, sensitivity_map
from collector_model.studies.limits import OperatingLimits

WIDTH_M, FIELD_EFFICIENCY, DENSITY = 1.24, 0.75, 0.835  # Scenario defaults


@pytest.fixture(scope="module")
def profile():
    return read_work_profile()


@pytest.fixture(scope="module")
def limits(ds):
    return OperatingLimits(default_min_flow_l_per_min(ds.field), 0.85)


def profile_fuel_l_per_ha(table, profile):
    """Fuel per hectare over the profile from per-speed fuel rates [kg/h], by hand: sum(w F) / (rho sum(w V w e 0.36))."""
    w = profile.time_share
    fuel = table["fuel_rate_kg_per_h"].to_numpy(float)
    capacity = profile.travel_speed_m_per_s * WIDTH_M * FIELD_EFFICIENCY * 0.36
    return float(np.sum(w * fuel) / (DENSITY * np.sum(w * capacity)))


def assert_meets_limits(result, cal, limits):
    """Simulate the reported operating points afresh and check every limit and the reported fuel."""
    best = result.best
    s = best.schedule
    sim = simulate(s["engine_speed_rpm"].to_numpy(), s["displacement_pct"].to_numpy() / 100, cal, best.scenario)
    assert sim.feasible.all()
    assert_allclose(sim.travel_speed_m_per_s, result.problem.profile.travel_speed_m_per_s, rtol=1e-9)
    assert (sim.pump_flow_l_per_min >= limits.min_flow_l_per_min * (1 - 1e-12)).all()
    assert (np.maximum(sim.relief_engine_power_kw, sim.engine_power_kw) <= limits.max_load_factor * sim.full_load_power_kw).all()
    assert not sim.stall_risk.any()
    engine_range = result.problem.engine_speed_range_rpm
    assert ((s["engine_speed_rpm"] >= engine_range[0]) & (s["engine_speed_rpm"] <= engine_range[1])).all()
    assert_allclose(best.fuel_l_per_ha, profile_fuel_l_per_ha(pd.DataFrame({"fuel_rate_kg_per_h": sim.fuel_rate_kg_per_h}),
                                                              result.problem.profile), rtol=1e-12)


# --------------------------------------------------------------------------------------------------------------
# Work profiles
# --------------------------------------------------------------------------------------------------------------

def test_example_profile_shares_sum_to_one(profile):
    assert_allclose(profile.time_share.sum(), 1.0)
    assert (profile.travel_speed_m_per_s > 0).all()


def test_durations_become_shares_and_standstill_is_left_out():
    p = work_profile(pd.DataFrame({"Travel speed (m/s)": [0.2, 0.0, 0.4], "duration_s": [30.0, 100.0, 10.0]}))
    assert_allclose(p.travel_speed_m_per_s, [0.2, 0.4])
    assert_allclose(p.time_share, [0.75, 0.25])
    assert "standstill" in p.notes[0]


def test_profile_errors_name_column_and_row():
    with pytest.raises(InputError, match="row 2"):
        work_profile(pd.DataFrame({"travel_speed_m_per_s": [0.2, -1.0], "time_share": [1, 1]}), "p.csv")
    with pytest.raises(InputError, match="travel speed 0"):
        work_profile(pd.DataFrame({"travel_speed_m_per_s": [0.2, 0.0], "time_share": [1, 1]}), "p.csv")
    with pytest.raises(InputError, match="time_share"):
        work_profile(pd.DataFrame({"travel_speed_m_per_s": [0.2]}), "p.csv")


def test_vary_parsing_and_refusals():
    v = parse_vary("driving.max_travel_speed_m_per_s=0.6:1.4")
    assert (v.field, v.low, v.high) == ("max_travel_speed_m_per_s", 0.6, 1.4)
    assert parse_vary("pump_flow_scale=0.5:1").key == "hydraulics.flow_scale"
    for bad in ("driving.max_travel_speed_m_per_s=1.4:0.6", "nonsense=1:2", "hydraulics.flow_scale", "name=1:2",
                "hydraulics.efficiency=0.5:1.5"):
        with pytest.raises(InputError):
            parse_vary(bad)


def test_bound_the_model_cannot_run_is_refused_naming_the_key(cal, profile):
    with pytest.raises(InputError, match="hydraulics.pressure_bar = 250.*relief"):
        DesignProblem(Scenario(), (parse_vary("hydraulics.pressure_bar=100:250"),), profile, cal)


def test_log_summary_and_duty_cycle_serve_as_profiles(capsys, tmp_path):
    summary = tmp_path / "summary.csv"
    rc = main(["logs", "summarize", "data/example_log_synthetic_2.csv", "--out", str(summary)])
    assert rc == 0, capsys.readouterr().err
    table = pd.read_csv(summary)
    p = read_work_profile(summary)
    assert_allclose(p.travel_speed_m_per_s, table["travel_speed_m_per_s"])
    assert_allclose(p.time_share, table["duration_s"] / table["duration_s"].sum())
    segments = tmp_path / "segments.csv"
    pd.DataFrame({"engine_speed_rpm": [2000, 2000, 2300], "travel_speed_m_per_s": [0.2, 0.0, 0.3],
                  "duration_s": [60, 20, 20]}).to_csv(segments, index=False)
    rc = main(["optimise-design", "--vary", "driving.max_travel_speed_m_per_s=0.5:1.2", "--profile", str(segments)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "best: driving.max_travel_speed_m_per_s = " in out and "saving" in out and "standstill" in out


def test_flow_variable_needs_a_variable_pump(cal, profile):
    with pytest.raises(InputError, match="variable pump"):
        DesignProblem(Scenario(), (parse_vary("hydraulics.flow_l_per_min=12:22"),), profile, cal)
    with pytest.raises(InputError, match="fixed pump"):
        DesignProblem(Scenario(pump="variable"), (parse_vary("hydraulics.flow_scale=0.6:1"),), profile, cal)


def test_a_stall_margin_without_a_droop_is_refused_by_the_design_optimiser(cal, profile):
    with pytest.raises(InputError, match="stall margin needs the governor's droop"):
        DesignProblem(Scenario(), (parse_vary("hydraulics.flow_scale=0.6:1"),), profile, cal,
                      OperatingLimits(min_stall_margin_s=1.0))


# --------------------------------------------------------------------------------------------------------------
# The search
# --------------------------------------------------------------------------------------------------------------

def test_one_variable_optimum_matches_a_fine_sweep_through_compare(cal, profile, limits):
    lo, hi = 0.45, 1.2
    problem = DesignProblem(Scenario(), (parse_vary(f"driving.max_travel_speed_m_per_s={lo}:{hi}"),), profile, cal, limits)
    result = optimise_design(problem)
    sweep = np.linspace(lo, hi, 301)
    fuel = []
    for r in sweep:
        table = compare_scenarios([Scenario(max_travel_speed_m_per_s=r)], profile.travel_speed_m_per_s, cal,
                                  limits=limits)
        fuel.append(profile_fuel_l_per_ha(table, profile) if table["feasible"].all() else np.inf)
    fuel = np.array(fuel)
    i = int(np.argmin(fuel))
    assert 0 < i < sweep.size - 1, "the case has an interior optimum"
    best = result.values["driving.max_travel_speed_m_per_s"]
    assert abs(best - sweep[i]) <= 2 * (sweep[1] - sweep[0])
    assert result.best.fuel_l_per_ha <= fuel[i] + 1e-9
    assert result.best.fuel_l_per_ha >= fuel[i] - 0.01 * (fuel.max(where=np.isfinite(fuel), initial=0) - fuel[i])
    assert_meets_limits(result, cal, limits)


@pytest.mark.parametrize("case", ["fixed pump", "variable pump", "heavy soil with stones"])
def test_every_reported_optimum_meets_every_limit(cal, profile, limits, case):
    if case == "fixed pump":
        base, pump, vary = Scenario(), None, ["driving.max_travel_speed_m_per_s=0.4:1.4", "hydraulics.flow_scale=0.6:1.2"]
    elif case == "variable pump":
        base, pump, vary = Scenario(), "variable", ["driving.max_travel_speed_m_per_s=0.4:1.4", "hydraulics.flow_l_per_min=12:22"]
    else:
        base = Scenario(sprocket_torque_nm=1500.0, relief_time_fraction=0.05)
        pump, vary = None, ["driving.max_travel_speed_m_per_s=0.5:1.6"]
    problem = DesignProblem(base, tuple(parse_vary(v) for v in vary), profile, cal, limits, pump=pump)
    result = optimise_design(problem)
    assert result.best.feasible
    assert_meets_limits(result, cal, limits)
    assert result.best.fuel_l_per_ha <= result.baseline.fuel_l_per_ha + 1e-12, "the baseline is in the bounds"
    assert_allclose(result.saving_pct, 100 * (1 - result.best.fuel_l_per_ha / result.baseline.fuel_l_per_ha))
    if case == "variable pump":
        # Less flow always saves fuel, so the flow goes down to the conveyors' minimum, which binds.
        assert_allclose(result.values["hydraulics.flow_l_per_min"], limits.min_flow_l_per_min, rtol=1e-3)
        assert "min_working_flow" in result.binding_constraints


def test_search_is_deterministic_with_a_seed(cal, profile, limits):
    problem = DesignProblem(Scenario(), (parse_vary("driving.max_travel_speed_m_per_s=0.4:1.4"),
                                         parse_vary("hydraulics.flow_scale=0.6:1.2")), profile, cal, limits)
    assert optimise_design(problem, seed=3, maxiter=10).values == optimise_design(problem, seed=3, maxiter=10).values


def test_load_margin_moves_operating_points_and_binds(cal, profile):
    # Heavy soil at a tight margin: the lowest-fuel point within full load breaks the margin at the fast speeds.
    base = Scenario(sprocket_torque_nm=900.0)
    limits = OperatingLimits(0.0, 0.7)
    problem = DesignProblem(base, (parse_vary("driving.max_travel_speed_m_per_s=0.5:1.6"),), profile, cal, limits)
    result = optimise_design(problem)
    assert_meets_limits(result, cal, limits)
    assert "max_load_factor" in result.binding_constraints
    free = compare_scenarios([result.best.scenario], profile.travel_speed_m_per_s, cal)
    moved = (result.best.schedule["limited_by"] == "max_load_factor").to_numpy()
    assert moved.any()
    # Where the margin moved the point, the free optimum burns less: the margin costs fuel.
    assert (free["fuel_rate_kg_per_h"].to_numpy()[moved] < result.best.schedule["fuel_rate_kg_per_h"].to_numpy()[moved]).all()


@pytest.mark.parametrize("limits, failing", [(OperatingLimits(30.0, 0.85), "min_working_flow"),
                                             (OperatingLimits(0.0, 0.3), "max_load_factor")])
def test_infeasible_case_names_the_failing_limit(cal, profile, limits, failing):
    problem = DesignProblem(Scenario(), (parse_vary("hydraulics.flow_scale=0.6:1.0"),), profile, cal, limits)
    assert failing in problem.evaluate(Scenario()).failing
    with pytest.raises(InfeasibleRequestError, match=failing):
        optimise_design(problem, maxiter=5)


def test_unreachable_profile_speed_is_reported(cal, profile):
    fast = replace(profile, travel_speed_m_per_s=profile.travel_speed_m_per_s * 4)
    e = DesignProblem(Scenario(), (parse_vary("hydraulics.flow_scale=0.6:1.0"),), fast, cal).evaluate(Scenario())
    assert not e.feasible and np.isnan(e.fuel_l_per_ha)
    assert e.failing["reachable"] == [v for v in fast.travel_speed_m_per_s if v > 0.9]


def test_sensitivity_lines_and_map_never_beat_the_optimum(cal, profile, limits):
    problem = DesignProblem(Scenario(), (parse_vary("driving.max_travel_speed_m_per_s=0.4:1.4"),
                                         parse_vary("hydraulics.flow_scale=0.6:1.2")), profile, cal, limits)
    result = optimise_design(problem)
    lines = sensitivity_lines(result, n_points=21)
    assert set(lines["variable"]) == set(result.values)
    assert lines["fuel_l_per_ha"].min() >= result.best.fuel_l_per_ha - 1e-6
    assert lines.loc[~lines["feasible"], "fuel_l_per_ha"].isna().all()
    assert (lines.loc[~lines["feasible"], "failing_constraint"] != "").all()
    a, b, va, vb, z = sensitivity_map(result, n_points=11)
    assert (a, b) == tuple(result.values) and z.shape == (11, 11)
    assert np.nanmin(z) >= result.best.fuel_l_per_ha - 1e-6
    assert np.isnan(z).any() and np.isfinite(z).any(), "flow scales too small to give the minimum flow are infeasible"


# --------------------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------------------

def test_cli_best_toml_through_compare_reproduces_the_fuel_per_hectare(capsys, tmp_path, profile):
    best = tmp_path / "BEST.toml"
    rc = main(["optimise-design", "--scenario", "data/scenarios/baseline.toml",
               "--vary", "driving.max_travel_speed_m_per_s=0.6:1.4", "--vary", "hydraulics.flow_scale=0.6:1.2",
               "--profile", "data/work_profile_example.csv", "--max-load-factor", "0.85", "--out", str(best), "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    doc = json.loads(out)
    assert {"best", "fuel_l_per_ha", "baseline_fuel_l_per_ha", "saving_pct", "binding_constraints", "schedule"} <= set(doc)
    assert set(doc["best"]) == {"driving.max_travel_speed_m_per_s", "hydraulics.flow_scale"}
    scenario = load_scenario(best)
    assert scenario.max_travel_speed_m_per_s == doc["best"]["driving.max_travel_speed_m_per_s"]
    min_flow = doc["limits"]["min_flow_l_per_min"]
    rc = main(["compare", "data/scenarios/baseline.toml", str(best), "--travel-speed", "0.1:0.4:0.05",
               "--min-flow-l-per-min", str(min_flow), "--max-load-factor", "0.85", "--json"])
    out, err = capsys.readouterr()
    assert rc == 0, err
    rows = pd.DataFrame(json.loads(out))
    at_profile = rows["travel_speed_m_per_s"].round(6).isin(np.round(profile.travel_speed_m_per_s, 6))
    for name, expected in ((scenario.name, doc["fuel_l_per_ha"]), ("baseline", doc["baseline_fuel_l_per_ha"])):
        table = rows[at_profile & (rows["scenario"] == name)]
        assert_allclose(profile_fuel_l_per_ha(table, profile), expected, rtol=1e-9)
    schedule = pd.DataFrame(doc["schedule"])
    assert_allclose(schedule["engine_speed_rpm"], rows[at_profile & (rows["scenario"] == scenario.name)]["engine_speed_rpm"])


@pytest.mark.parametrize("argv, words", [
    (["--vary", "hydraulics.flow_l_per_min=12:22"], "variable"),
    (["--vary", "driving.max_travel_speed_m_per_s=0.1:0.2"], "reachable"),
    (["--vary", "driving.max_travel_speed_m_per_s=0.6:1.4", "--max-load-factor", "1.5"], "load-factor margin"),
    (["--vary", "bogus"], "KEY=LO:HI"),
    (["--vary", "hydraulics.flow_scale=0.6:1", "--profile", "missing.csv"], "missing.csv"),
])
def test_cli_errors_exit_2_with_one_line(capsys, tmp_path, argv, words):
    rc = main(["optimise-design", *argv, "--out", str(tmp_path / "never.toml")])
    out, err = capsys.readouterr()
    assert rc == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "never.toml").exists()


def test_reachable_binds_at_the_top_of_the_speeds_searched(cal, profile):
    # The top profile speed is reachable at full displacement exactly at the highest engine speed searched
    # (2300 rpm here, not the machine's reference speed): V_max 2300 / N_ref = top speed.
    top = float(profile.travel_speed_m_per_s.max())
    v_max = top * cal.reference_engine_speed_rpm / 2300.0 * (1 + 1e-6)
    problem = DesignProblem(Scenario(), (parse_vary("driving.max_travel_speed_m_per_s=0.5:1.6"),), profile, cal,
                            OperatingLimits(0.0, 1.0), engine_speed_range_rpm=(1700.0, 2300.0))
    evaluation = problem.evaluate(replace(Scenario(), max_travel_speed_m_per_s=v_max))
    assert "reachable" in problem.binding_constraints(evaluation)
    roomy = problem.evaluate(replace(Scenario(), max_travel_speed_m_per_s=1.5 * v_max))
    assert "reachable" not in problem.binding_constraints(roomy)

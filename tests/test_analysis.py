"""Tests of collector_model.studies.analysis: ranges, maps, fuel-optimal operation, regression summary."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy import stats

from collector_model.errors import InfeasibleRequestError, InputError
from collector_model.model import simulation
from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed
from collector_model.studies import analysis

# --- ranges --------------------------------------------------------------------------------------------


def test_parse_range_inclusive():
    assert_allclose(analysis.parse_range("1700:2600:100"), np.arange(1700, 2601, 100))
    r = analysis.parse_range("0:1:0.1")
    assert r.size == 11 and r[-1] == 1.0 and r[3] == 0.3
    assert_allclose(analysis.parse_range("0:0.95:0.1"), np.arange(10) / 10)  # STOP off the step is not reached
    assert_allclose(analysis.parse_range("5:5:1"), [5.0])


@pytest.mark.parametrize("text, message", [
    ("1700:2600", "is not START:STOP:STEP"),
    ("a:b:c", "is not START:STOP:STEP"),
    ("2600:1700:10", "needs STOP >= START and STEP > 0"),
    ("0:1:0", "needs STOP >= START and STEP > 0"),
    ("0:1:nan", "needs STOP >= START and STEP > 0"),
    ("0:1e7:1", "has 10,000,001 points"),
])
def test_parse_range_rejects(text, message):
    with pytest.raises(InputError, match=f"speeds '{text}' {message}"):
        analysis.parse_range(text, "speeds")


# --- maps ----------------------------------------------------------------------------------------------


def test_simulate_map_is_simulate_on_the_grid(cal):
    n = np.linspace(1700, 2700, 11)
    x = np.linspace(0, 1, 7)
    m = analysis.simulate_map(n, x, cal)
    assert m.engine_power_kw.shape == (11, 7)
    ref = simulate(n[:, None], x[None, :], cal)
    for name in simulation.QUANTITIES:
        assert np.array_equal(getattr(m, name), getattr(ref, name), equal_nan=True), name
    assert_allclose(m.engine_speed_rpm[:, 0], n)
    assert_allclose(m.displacement_ratio[0], x)


def test_simulate_travel_speed_map(cal):
    n = np.array([1700.0, 2200.0, 2600.0])
    v = np.array([0.1, 0.5, 0.8])
    m = analysis.simulate_travel_speed_map(n, v, cal)
    assert m.fuel_rate_kg_per_h.shape == (3, 3)
    assert_allclose(m.travel_speed_m_per_s, np.broadcast_to(v, (3, 3)), rtol=1e-14)
    # 0.8 m/s needs 0.8 / (0.9 * 1700 / 2600) = 1.36 of displacement at 1700 rpm: infeasible; fine at 2600 rpm
    assert not m.feasible[0, 2] and m.feasible[2, 2]
    ref = simulate_at_travel_speed(n[:, None], v[None, :], cal)
    assert np.array_equal(m.fuel_rate_kg_per_h, ref.fuel_rate_kg_per_h)


# --- fuel-optimal operation ------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", [None, Scenario(driving_only=True)])
def test_optimum_no_worse_than_brute_force_grid(cal, scenario):
    v = np.array([0.1, 0.2, 0.3, 0.45, 0.6])
    opt = analysis.fuel_optimal_operation(v, cal, scenario)
    assert opt["feasible"].all()
    # brute force: every integer engine speed 1700-2600 at the same travel speed, through simulate()
    speeds = np.arange(1700.0, 2601.0)
    for i, vi in enumerate(v):
        x = vi / (0.9 * speeds / 2600)
        sim = simulate(speeds, x, cal, scenario)
        best = np.min(sim.fuel_rate_kg_per_h[sim.feasible])
        assert opt["fuel_rate_kg_per_h"][i] <= best
        assert opt["fuel_rate_kg_per_h"][i] == pytest.approx(best, rel=1e-12)
    # a finer, off-step grid cannot do better than by the fuel change over one rpm step
    fine = np.linspace(1700, 2600, 2347)
    for i, vi in enumerate(v):
        sim = simulate_at_travel_speed(fine, vi, cal, scenario)
        assert opt["fuel_rate_kg_per_h"][i] <= np.min(sim.fuel_rate_kg_per_h[sim.feasible]) + 1e-3


def test_optimum_point_is_consistent(cal):
    opt = analysis.fuel_optimal_operation([0.15, 0.35], cal)
    for _, row in opt.iterrows():
        point = simulate(row["engine_speed_rpm"], row["displacement_ratio"], cal)
        assert float(point.travel_speed_m_per_s) == pytest.approx(row["travel_speed_m_per_s"])
        assert float(point.fuel_rate_kg_per_h) == pytest.approx(row["fuel_rate_kg_per_h"])
        assert float(point.sfc_g_per_kwh) == pytest.approx(row["sfc_g_per_kwh"])
        assert row["load_factor"] <= 1
        assert 1700 <= row["engine_speed_rpm"] <= 2600


def test_optimum_flags_infeasible_travel_speeds(cal):
    # 0.9 m/s is full displacement at 2600 rpm; 0.95 m/s is out of reach in the searched range
    opt = analysis.fuel_optimal_operation([0.2, 0.95, 2.0], cal)
    assert list(opt["feasible"]) == [True, False, False]
    assert opt.loc[1:, ["engine_speed_rpm", "displacement_ratio", "fuel_rate_kg_per_h"]].isna().all().all()
    # a huge torque leaves no speed within full load
    heavy = analysis.fuel_optimal_operation([0.4], cal, Scenario(sprocket_torque_nm=9000.0))
    assert not heavy["feasible"][0]


def test_optimum_respects_the_search_range(cal):
    opt = analysis.fuel_optimal_operation([0.2], cal, engine_speed_range_rpm=(2300.0, 2400.0), engine_speed_step_rpm=10.0)
    assert opt["engine_speed_rpm"][0] in np.arange(2300.0, 2401.0, 10.0)
    with pytest.raises(InputError, match=r"column 'engine_speed_rpm': engine speed range 2600.0-1700.0 rpm"):
        analysis.fuel_optimal_operation([0.2], cal, engine_speed_range_rpm=(2600.0, 1700.0))
    with pytest.raises(InputError, match="with step 0.0 is not usable"):
        analysis.fuel_optimal_operation([0.2], cal, engine_speed_step_rpm=0.0)


# --- regression summary ----------------------------------------------------------------------------------


def synthetic_result(x1, x2, y, feasible=None):
    return SimpleNamespace(engine_speed_rpm=x1, travel_speed_m_per_s=x2, fuel_rate_kg_per_h=y,
                           feasible=np.ones(np.shape(y), bool) if feasible is None else feasible)


def test_regression_recovers_exact_linear_response():
    rng = np.random.default_rng(3)
    x1 = rng.uniform(1700, 2600, (20, 10))
    x2 = rng.uniform(0.1, 0.8, (20, 10))
    y = 0.5 + 0.0012 * x1 + 2.5 * x2
    s = analysis.map_regression_summary(synthetic_result(x1, x2, y), responses=("fuel_rate_kg_per_h",))
    c = s.coefficients.set_index("term")["coefficient"]
    assert_allclose(c[["intercept", "engine_speed_rpm", "travel_speed_m_per_s"]], [0.5, 0.0012, 2.5], rtol=1e-9)
    m = s.models.iloc[0]
    assert m["r2"] == pytest.approx(1.0, abs=1e-12)
    assert m["n"] == 200
    assert m["p_F"] == pytest.approx(0.0, abs=1e-300)


def test_regression_single_predictor_matches_linregress():
    rng = np.random.default_rng(5)
    x = rng.uniform(1700, 2600, 60)
    y = 1.0 + 0.001 * x + rng.normal(0, 0.1, 60)
    s = analysis.map_regression_summary(synthetic_result(x, None, y), responses=("fuel_rate_kg_per_h",),
                                        predictors=("engine_speed_rpm",))
    ref = stats.linregress(x, y)
    c = s.coefficients.set_index("term")
    m = s.models.iloc[0]
    assert c.loc["engine_speed_rpm", "coefficient"] == pytest.approx(ref.slope, rel=1e-9)
    assert c.loc["intercept", "coefficient"] == pytest.approx(ref.intercept, rel=1e-9)
    assert c.loc["engine_speed_rpm", "std_error"] == pytest.approx(ref.stderr, rel=1e-9)
    assert c.loc["intercept", "std_error"] == pytest.approx(ref.intercept_stderr, rel=1e-9)
    assert c.loc["engine_speed_rpm", "t"] == pytest.approx(ref.slope / ref.stderr, rel=1e-9)
    assert c.loc["engine_speed_rpm", "p"] == pytest.approx(ref.pvalue, rel=1e-6)
    # one predictor: standardised beta = r, F = t^2, p(F) = p(t)
    assert c.loc["engine_speed_rpm", "standardised_beta"] == pytest.approx(ref.rvalue, rel=1e-9)
    assert m["r2"] == pytest.approx(ref.rvalue**2, rel=1e-9)
    assert m["r"] == pytest.approx(abs(ref.rvalue), rel=1e-9)
    assert m["F"] == pytest.approx((ref.slope / ref.stderr) ** 2, rel=1e-9)
    assert m["p_F"] == pytest.approx(ref.pvalue, rel=1e-6)
    assert m["adjusted_r2"] == pytest.approx(1 - (1 - ref.rvalue**2) * 59 / 58, rel=1e-9)


def test_regression_two_predictors_matches_textbook_ols():
    rng = np.random.default_rng(11)
    x1 = rng.uniform(1700, 2600, 80)
    x2 = rng.uniform(0.1, 0.8, 80)
    y = 2.0 + 0.002 * x1 - 1.5 * x2 + rng.normal(0, 0.2, 80)
    s = analysis.map_regression_summary(synthetic_result(x1, x2, y), responses=("fuel_rate_kg_per_h",))
    X = np.column_stack([np.ones(80), x1, x2])
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ beta
    sigma2 = resid @ resid / (80 - 3)
    se = np.sqrt(np.diag(np.linalg.inv(X.T @ X)) * sigma2)
    r2 = 1 - resid @ resid / np.sum((y - y.mean()) ** 2)
    f = (r2 / 2) / ((1 - r2) / 77)
    c = s.coefficients
    assert_allclose(c["coefficient"], beta, rtol=1e-8)
    assert_allclose(c["std_error"], se, rtol=1e-8)
    assert_allclose(c["t"], beta / se, rtol=1e-8)
    assert_allclose(c["p"], 2 * stats.t.sf(np.abs(beta / se), 77), rtol=1e-6)
    assert_allclose(c["standardised_beta"][1:], beta[1:] * np.array([x1.std(ddof=1), x2.std(ddof=1)]) / y.std(ddof=1))
    m = s.models.iloc[0]
    assert m["r2"] == pytest.approx(r2) and m["F"] == pytest.approx(f) and m["p_F"] == pytest.approx(stats.f.sf(f, 2, 77))


def test_regression_uses_feasible_points_only():
    x1 = np.arange(10.0)
    x2 = np.arange(10.0) ** 2
    y = 1 + 2 * x1 + 3 * x2
    y_bad = y.copy()
    y_bad[[2, 7]] = 1e6
    feasible = np.ones(10, bool)
    feasible[[2, 7]] = False
    s = analysis.map_regression_summary(synthetic_result(x1, x2, y_bad, feasible), responses=("fuel_rate_kg_per_h",))
    assert_allclose(s.coefficients["coefficient"], [1, 2, 3], rtol=1e-9, atol=1e-9)
    assert s.models["n"][0] == 8


def test_regression_needs_enough_feasible_points():
    feasible = np.zeros(10, bool)
    feasible[:3] = True
    with pytest.raises(InfeasibleRequestError, match="the map has 3 feasible points, too few for a regression"):
        analysis.map_regression_summary(synthetic_result(np.arange(10.0), np.arange(10.0) ** 2, np.arange(10.0), feasible))


def test_regression_on_a_simulated_map(cal):
    m = analysis.simulate_map(np.linspace(1700, 2600, 31), np.linspace(0.05, 1, 20), cal)
    s = analysis.map_regression_summary(m)
    assert list(s.models["response"]) == list(analysis.MAP_RESPONSES)
    assert (s.models["n"] == m.feasible.sum()).all()
    assert ((s.models["r2"] > 0) & (s.models["r2"] <= 1)).all()
    fuel = s.coefficients.query("response == 'fuel_rate_kg_per_h'").set_index("term")["coefficient"]
    # fuel rises with both engine speed and travel speed (article section 3.3)
    assert fuel["engine_speed_rpm"] > 0 and fuel["travel_speed_m_per_s"] > 0


def test_regression_of_a_constant_response_is_undefined_not_significant():
    # e.g. hydraulic power of a driving-only map: r2 is undefined, and so are F and its p-value
    x1 = np.arange(10.0)
    s = analysis.map_regression_summary(synthetic_result(x1, x1**2, np.zeros(10)), responses=("fuel_rate_kg_per_h",))
    m = s.models.iloc[0]
    assert np.isnan(m["r2"])
    assert np.isnan(m["F"]) and np.isnan(m["p_F"])


def test_curve_on_a_map_does_not_zig_zag_between_near_equal_minima():
    from collector_model.workbench import state as workbench
    from collector_model.workbench import study_workbench as SW

    cal = workbench.initial_workbench().calibration
    # with a gentle HST tail (2.5 % of the peak per 10 % above 80 %) the fuel is flattest near the peak
    variable = replace(next(s for s in SW.example_scenarios() if s.pump == "variable"), hst_tail_drop_pct_per_10pct=2.5)
    v = np.linspace(0.40, 0.62, 12)
    exact = analysis.fuel_optimal_operation(v, cal, variable)
    assert (np.diff(exact["engine_speed_rpm"]) < 0).any(), "the exact minimum jumps back (the zig-zag)"
    curve = analysis.fuel_optimal_operation(v, cal, variable, tie_tolerance=analysis.CURVE_TIE_TOLERANCE)
    assert (np.diff(curve["engine_speed_rpm"]) >= 0).all() and (np.diff(curve["displacement_ratio"]) >= -1e-3).all()
    excess = curve["fuel_rate_kg_per_h"] / exact["fuel_rate_kg_per_h"] - 1
    assert (excess >= 0).all() and (excess <= analysis.CURVE_TIE_TOLERANCE + 1e-12).all()


def test_example_scenarios_are_read_once_per_version_of_their_files(tmp_path, monkeypatch):
    import os

    from collector_model.workbench import study_workbench as SW

    monkeypatch.setattr(SW, "EXAMPLE_SCENARIOS_DIR", tmp_path)
    path = tmp_path / "soil.toml"
    path.write_text('name = "soil"\n[driving]\nsprocket_torque_scale = 1.2\n')
    first = SW.example_scenarios()
    assert SW.example_scenarios() is first and first[0].sprocket_torque_scale == 1.2
    path.write_text('name = "soil"\n[driving]\nsprocket_torque_scale = 1.3\n')
    os.utime(path, ns=(path.stat().st_atime_ns, path.stat().st_mtime_ns + 1_000_000))
    assert SW.example_scenarios()[0].sprocket_torque_scale == 1.3  # the file changed: read again

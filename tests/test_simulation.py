"""Tests of collector_model.model.simulation: power balance, fuel, feasibility, scenarios, broadcasting."""

import math
import tracemalloc

import numpy as np
import pytest
from numpy.testing import assert_allclose

from collector_model.errors import InputError
from collector_model.model import engine, simulation
from collector_model.model.simulation import Scenario, simulate, simulate_at_travel_speed


@pytest.fixture(scope="module")
def grid(cal):
    n = np.linspace(1700, 2700, 51)[:, None]
    x = np.linspace(0, 1, 41)[None, :]
    return n, x, simulate(n, x, cal)


def willans_by_hand(cal, n, p_e):
    k = np.asarray(n) / 1000
    b0, b1, b2 = cal.willans.slope_coeffs_kg_per_kwh
    return cal.willans.no_load.intercept_kg_per_h + cal.willans.no_load.slope_kg_per_h_per_krpm * k + \
        (b0 + b1 * k + b2 * k**2) * p_e


def test_hand_computed_point(cal):
    # N = 2600 rpm, x = 0.5: V = 0.9 * 0.5 = 0.45 m/s, N_d = 60 V / (pi 0.191 m), P_d = 2 pi T N_d / 60000
    r = simulate(2600.0, 0.5, cal)
    v = 0.45
    n_d = 60 * v / (math.pi * 0.191)
    p_d = 2 * math.pi * cal.sprocket_torque_nm * n_d / 60000
    q = cal.pump_volumetric_efficiency * 14 * 2600 * 0.7 / 1000
    p_h = cal.pump_pressure_bar * q / 600
    eta_d = cal.hst.correction_factor * 0.7731  # the reference table holds 0.7731 at 50 %
    p_e = p_h / cal.hydraulic_efficiency + p_d / eta_d
    assert float(r.travel_speed_m_per_s) == pytest.approx(v)
    assert float(r.sprocket_speed_rpm) == pytest.approx(n_d)
    assert float(r.driving_power_kw) == pytest.approx(p_d)
    assert float(r.pump_flow_l_per_min) == pytest.approx(q)
    assert float(r.hydraulic_power_kw) == pytest.approx(p_h)
    assert float(r.hst_efficiency) == pytest.approx(eta_d)
    assert float(r.engine_power_kw) == pytest.approx(p_e)
    assert float(r.fuel_rate_kg_per_h) == pytest.approx(willans_by_hand(cal, 2600.0, p_e))
    p_full = 2 * math.pi * 93.3 * 2600 / 60000  # table point of the full-load curve
    assert float(r.full_load_power_kw) == pytest.approx(p_full)
    assert float(r.load_factor) == pytest.approx(p_e / p_full)
    assert bool(r.feasible) and int(r.infeasible_reason) == simulation.FEASIBLE


def test_power_balance_identity(cal, grid):
    _, _, r = grid
    # P_e = P_h / eta_h + P_d / eta_d (article Eq. 4 as docs/model.md reads it)
    assert_allclose(r.engine_power_kw, r.hydraulic_power_kw / cal.hydraulic_efficiency
                    + r.driving_power_kw / r.hst_efficiency, rtol=1e-13)
    assert_allclose(r.hydraulic_input_power_kw, r.hydraulic_power_kw / cal.hydraulic_efficiency, rtol=1e-13)
    assert_allclose(r.driving_input_power_kw, r.driving_power_kw / r.hst_efficiency, rtol=1e-13)
    assert_allclose(r.hydraulic_share, r.hydraulic_input_power_kw / r.engine_power_kw, rtol=1e-13)
    assert_allclose(r.load_reserve_kw, r.full_load_power_kw - r.engine_power_kw, rtol=1e-13)


def test_component_equations_on_grid(cal, grid):
    n, x, r = grid
    v = 0.9 * n / 2600 * x
    assert_allclose(r.travel_speed_m_per_s, np.broadcast_to(v, r.engine_power_kw.shape), rtol=1e-13)
    assert_allclose(r.hydraulic_power_kw, np.broadcast_to(
        cal.pump_pressure_bar * cal.pump_volumetric_efficiency * 14 * n * 0.7 / 1000 / 600, v.shape), rtol=1e-13)
    assert_allclose(r.driving_power_kw, 2 * np.pi * cal.sprocket_torque_nm * 60 * v / (np.pi * 0.191) / 60000, rtol=1e-13)
    assert_allclose(r.hst_efficiency, np.broadcast_to(cal.hst(x), v.shape), rtol=1e-13)


def test_fuel_is_the_willans_line(cal, grid):
    n, _, r = grid
    # fuel = Q_a(N) + B(N) P_e, coefficients applied by hand
    assert_allclose(r.fuel_rate_kg_per_h, willans_by_hand(cal, n, r.engine_power_kw), rtol=1e-13)


def test_engine_power_read_after_the_map_is_the_one_its_fuel_came_from(cal, grid):
    n, _, r = grid
    # simulate writes the fuel over the engine power; reading the power computes it again from the same terms
    assert np.array_equal(r.fuel_rate_kg_per_h, engine.fuel_rate(n, r.engine_power_kw, cal.willans))
    assert not r.engine_power_kw.flags.writeable and not r.fuel_rate_kg_per_h.flags.writeable


def test_a_map_of_fuel_and_feasibility_holds_one_grid_of_floats(cal):
    n, x = np.linspace(1700, 2700, 401)[:, None], np.linspace(0, 1, 401)[None, :]
    simulate(n, x, cal)  # interpolators built, caches filled
    tracemalloc.start()  # numpy reports its arrays' memory to tracemalloc
    try:
        r = simulate(n, x, cal)
        shown = r.fuel_rate_kg_per_h, r.feasible  # what a map shows, read as a page reads it
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the fuel rate (8 bytes a point), the reason code and the feasibility mask (1 byte each), terms of one axis
    # (engine power and fuel rate as two grids, and a temporary between them, took 25 bytes a point)
    assert peak < 12 * n.size * x.size
    assert np.all(shown[1]) and shown[0].shape == (401, 401)


def test_sfc_is_fuel_over_power(grid):
    _, _, r = grid
    assert_allclose(r.sfc_g_per_kwh, 1000 * r.fuel_rate_kg_per_h / r.engine_power_kw, rtol=1e-13)
    assert np.all(r.sfc_g_per_kwh > 0)


def test_load_factor_uses_full_load_curve(cal, grid):
    n, _, r = grid
    p_full = 2 * np.pi * cal.full_load.torque(n) * n / 60000
    assert_allclose(r.full_load_power_kw, np.broadcast_to(p_full, r.engine_power_kw.shape), rtol=1e-13)
    assert_allclose(r.load_factor, r.engine_power_kw / r.full_load_power_kw, rtol=1e-13)


@pytest.mark.parametrize("name", list(simulation.QUANTITIES))
def test_scalar_vector_and_grid_agree(cal, name):
    speeds = np.array([1700.0, 1950.0, 2600.0, 2750.0, 2900.0])
    ratios = np.array([0.0, 0.05, 0.33, 0.7, 1.0, 1.1])
    g = getattr(simulate(speeds[:, None], ratios[None, :], cal), name)
    assert g.shape == (5, 6)
    for i, n in enumerate(speeds):
        row = getattr(simulate(n, ratios, cal), name)
        assert row.shape == (6,)
        assert np.array_equal(row, g[i], equal_nan=True)
        for j, x in enumerate(ratios):
            point = getattr(simulate(float(n), float(x), cal), name)
            assert np.shape(point) == ()
            assert np.array_equal(point, g[i, j], equal_nan=True)
    # same points as two flat vectors
    nn, xx = np.meshgrid(speeds, ratios, indexing="ij")
    assert np.array_equal(getattr(simulate(nn.ravel(), xx.ravel(), cal), name), g.ravel(), equal_nan=True)


def test_over_full_load_with_huge_torque(cal):
    r = simulate(2000.0, np.array([0.05, 0.5]), cal, Scenario(sprocket_torque_nm=9000.0))
    assert list(r.infeasible_reason) == [simulation.FEASIBLE, simulation.OVER_FULL_LOAD]
    assert r.load_factor[1] > 1 and not r.feasible[1]
    assert np.isfinite(r.fuel_rate_kg_per_h).all()


def test_speed_outside_full_load_curve(cal):
    r = simulate(np.array([900.0, 1000.0, 2800.0, 2900.0]), 0.3, cal)
    assert list(r.infeasible_reason) == [simulation.OUTSIDE_SPEED_RANGE, simulation.FEASIBLE, simulation.FEASIBLE,
                                         simulation.OUTSIDE_SPEED_RANGE]
    assert np.isnan(r.full_load_power_kw[0]) and np.isfinite(r.engine_power_kw[0])


def test_displacement_outside_range(cal):
    r = simulate(2200.0, np.array([-0.1, 0.0, 1.0, 1.2]), cal)
    assert list(r.infeasible_reason) == [simulation.OUTSIDE_DISPLACEMENT_RANGE, simulation.FEASIBLE,
                                         simulation.FEASIBLE, simulation.OUTSIDE_DISPLACEMENT_RANGE]
    # the efficiency is held at the end of the curve, so values stay finite where flagged
    assert r.hst_efficiency[3] == pytest.approx(cal.hst(1.0))
    assert np.isfinite(r.engine_power_kw).all()


def test_speed_reason_takes_precedence(cal):
    r = simulate(3000.0, 1.5, cal, Scenario(sprocket_torque_nm=9000.0))
    assert int(r.infeasible_reason) == simulation.OUTSIDE_SPEED_RANGE


def test_no_output_power(cal):
    r = simulate(2000.0, 0.0, cal, Scenario(driving_only=True))
    assert float(r.engine_power_kw) == 0.0
    assert int(r.infeasible_reason) == simulation.NO_OUTPUT_POWER
    assert np.isnan(r.sfc_g_per_kwh) and np.isnan(r.hydraulic_share)
    # the engine still burns its no-load fuel
    assert float(r.fuel_rate_kg_per_h) == pytest.approx(willans_by_hand(cal, 2000.0, 0.0))


def test_driving_only_removes_hydraulic_power(cal, grid):
    n, x, base = grid
    r = simulate(n, x, cal, Scenario(driving_only=True))
    assert np.all(r.hydraulic_power_kw == 0) and np.all(r.pump_flow_l_per_min == 0)
    assert_allclose(r.driving_power_kw, base.driving_power_kw, rtol=0)
    assert_allclose(r.engine_power_kw, base.engine_power_kw - base.hydraulic_input_power_kw, rtol=1e-12)
    assert np.all(r.hydraulic_share[r.feasible] == 0)


@pytest.mark.parametrize("scale", [0.0, 0.5, 1.7])
def test_pump_flow_scale_scales_hydraulic_power_linearly(cal, grid, scale):
    n, x, base = grid
    r = simulate(n, x, cal, Scenario(pump_flow_scale=scale))
    assert_allclose(r.pump_flow_l_per_min, scale * base.pump_flow_l_per_min, rtol=1e-14)
    assert_allclose(r.hydraulic_power_kw, scale * base.hydraulic_power_kw, rtol=1e-14)
    assert_allclose(r.engine_power_kw, base.driving_input_power_kw + scale * base.hydraulic_input_power_kw, rtol=1e-13)


def test_pressure_and_torque_overrides_are_linear(cal):
    base = simulate(2300.0, 0.4, cal)
    r = simulate(2300.0, 0.4, cal, Scenario(pump_pressure_bar=1.4 * cal.pump_pressure_bar,
                                            sprocket_torque_nm=3 * cal.sprocket_torque_nm))
    assert float(r.hydraulic_power_kw) == pytest.approx(1.4 * float(base.hydraulic_power_kw))
    assert float(r.driving_power_kw) == pytest.approx(3 * float(base.driving_power_kw))


def test_pressure_above_relief_is_refused(cal):
    with pytest.raises(InputError, match="relief pressure 220 bar lies below the working pressure 292"):
        simulate(2300.0, 0.4, cal, Scenario(pump_pressure_bar=2 * cal.pump_pressure_bar))


def test_variable_pump_holds_flow(cal):
    r = simulate(np.array([1800.0, 2600.0]), 0.3, cal, Scenario(pump="variable", variable_flow_l_per_min=15.0))
    assert_allclose(r.pump_flow_l_per_min, [15.0, 15.0])
    assert_allclose(r.hydraulic_power_kw, cal.pump_pressure_bar * 15.0 / 600)


def test_relief_time_raises_mean_pressure(cal):
    base = simulate(2300.0, 0.4, cal)
    r = simulate(2300.0, 0.4, cal, Scenario(relief_time_fraction=0.1, relief_pressure_bar=220.0))
    # time-averaged pressure 0.9 p + 0.1 * 220
    mean_p = 0.9 * cal.pump_pressure_bar + 0.1 * 220.0
    assert float(r.hydraulic_power_kw) == pytest.approx(mean_p * float(base.pump_flow_l_per_min) / 600)
    relief = 220.0 * float(base.pump_flow_l_per_min) / 600 / cal.hydraulic_efficiency + float(base.driving_input_power_kw)
    assert float(r.relief_engine_power_kw) == pytest.approx(relief)


def test_simulate_at_travel_speed_matches_displacement(cal):
    n = np.array([1800.0, 2200.0, 2600.0])
    v = np.array([0.1, 0.3, 0.95])
    a = simulate_at_travel_speed(n, v, cal)
    b = simulate(n, v / (0.9 * n / 2600), cal)
    for name in simulation.QUANTITIES:
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)
    assert_allclose(a.travel_speed_m_per_s, v, rtol=1e-14)
    # 0.95 m/s needs more than full displacement even at 2600 rpm
    assert list(a.feasible) == [True, True, False]
    assert a.infeasible_reason[2] == simulation.OUTSIDE_DISPLACEMENT_RANGE


def test_to_frame(cal):
    r = simulate(np.array([1800.0, 2900.0])[:, None], np.array([0.2, 0.5, 1.2])[None, :], cal)
    df = r.to_frame()
    assert len(df) == 6
    assert_allclose(df["displacement_pct"], 100 * np.ravel(r.displacement_ratio))
    assert list(df["infeasible_reason"][:3]) == ["feasible", "feasible", "displacement outside 0-100 % or the HST curve"]
    assert set(df["infeasible_reason"][3:]) == {"engine speed outside the full-load curve"}
    assert_allclose(df["fuel_rate_kg_per_h"], np.ravel(r.fuel_rate_kg_per_h))


@pytest.mark.parametrize("kwargs, column", [
    ({"pump_flow_scale": -1.0}, "pump_flow_scale"),
    ({"pump_pressure_bar": float("nan")}, "pump_pressure_bar"),
    ({"sprocket_torque_nm": True}, "sprocket_torque_nm"),
    ({"sprocket_torque_nm": "700"}, "sprocket_torque_nm"),
    ({"hydraulic_efficiency": 1.2}, "hydraulic_efficiency"),
])
def test_scenario_rejects_impossible_values(kwargs, column):
    with pytest.raises(InputError, match=rf"column '{column}': scenario {column} = .* is impossible"):
        Scenario(**kwargs)


def test_scenario_rejects_unknown_pump():
    with pytest.raises(InputError, match=r"column 'pump': scenario pump = 'piston'"):
        Scenario(pump="piston")

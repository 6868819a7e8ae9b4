"""The dynamic model against physics: rest on the steady model, stall time, linear response, energy, integrators."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from collector_model.errors import InputError
from collector_model.model import governor
from collector_model.model.dynamics import EngineDynamics, engine_dynamics, powertrain, pump_torque
from collector_model.model.engine import FullLoadCurve
from collector_model.model.governor import GovernorDroop
from collector_model.model.integration import replay_series, simulate_transient, simulate_transient_ivp
from collector_model.model.transient_inputs import Event, LoadProgram, LoggedSeries

FLAT_TORQUE_NM = 100.0


@pytest.fixture(scope="module")
def droop(report):
    return governor.fit_droop_to_tests(report.hydraulic_tests)


@pytest.fixture(scope="module")
def train(cal, droop):
    return powertrain(cal, droop)


@pytest.fixture(scope="module")
def flat(cal):
    """The calibration with a flat full-load curve and a constant droop (hand-checkable)."""
    curve = FullLoadCurve((500.0, 3000.0), (FLAT_TORQUE_NM, FLAT_TORQUE_NM), (330.0, 330.0))
    flat_cal = replace(cal, full_load=curve)
    droop = GovernorDroop(12.0, 0.0, (1000.0, 3000.0))
    return powertrain(flat_cal, droop, dynamics=EngineDynamics(0.2, 0.1, 1000.0))


def test_constant_loads_settle_on_the_steady_model(cal, droop, train):
    sets = np.array([2000.0, 2300.0, 2600.0])[:, None]
    x = np.array([0.15, 0.35, 0.6])[None, :]
    steady = governor.simulate_at_set_speed(sets, x, cal, droop)
    # start 150 rpm high with the rack shut: the run must find the steady point by itself
    res = simulate_transient(train, LoadProgram(sets, x), 10.0, 0.02, record_step_s=1.0,
                             engine_speed_rpm=steady.engine_speed_rpm + 150.0, rack=0.05)
    np.testing.assert_allclose(res.engine_speed_rpm[-1], steady.engine_speed_rpm, rtol=1e-6)
    np.testing.assert_allclose(res.rack[-1], steady.engine_power_kw / steady.full_load_power_kw, rtol=1e-6)
    np.testing.assert_allclose(res.fuel_rate_kg_per_h[-1], steady.fuel_rate_kg_per_h, rtol=1e-6)
    np.testing.assert_allclose(res.load_torque_nm[-1] * res.engine_speed_rpm[-1] * 2 * np.pi / 60000,
                               steady.engine_power_kw, rtol=1e-6)


def test_pump_torque_is_pressure_times_displacement_capped_at_relief(cal, train):
    by_hand = lambda p: p * 1e5 * 14e-6 * 0.7 * cal.pump_volumetric_efficiency / (2 * np.pi * cal.hydraulic_efficiency)  # noqa: E731
    np.testing.assert_allclose(pump_torque(150.0, 2000.0, train), by_hand(150.0), rtol=1e-12)
    np.testing.assert_allclose(pump_torque(np.inf, 2000.0, train), by_hand(220.0), rtol=1e-12)


def test_constant_overload_stalls_in_the_expected_time(flat):
    # jam from the start: the pump at relief, full rack held (the governor asks for more than full fuel)
    t_load = 220e5 * 14e-6 * 0.7 * flat.volumetric_efficiency / (2 * np.pi * flat.hydraulic_efficiency)
    soil = (FLAT_TORQUE_NM + 20.0 - t_load)  # HST input torque at this displacement: made up by the sprocket torque
    x = 0.5
    from collector_model.model.dynamics import hst_input_torque
    per_nm = float(hst_input_torque(1.0, x, 2000.0, flat))
    prog = LoadProgram(2600.0, x, sprocket_torque_nm=soil / per_nm, events=(Event("jam", 0.0),))
    n0 = 2000.0
    expected = 0.2 * (n0 - 1000.0) * 2 * np.pi / 60 / 20.0  # J x speed drop / torque deficit
    res = simulate_transient(flat, prog, 2.0, 0.01, engine_speed_rpm=n0, rack=1.0)
    assert res.stalled and res.stall_time_s == pytest.approx(expected, rel=1e-9)
    ivp = simulate_transient_ivp(flat, prog, 2.0, 0.01, engine_speed_rpm=n0, rack=1.0)
    assert ivp.stalled and ivp.stall_time_s == pytest.approx(expected, rel=1e-7)
    assert res.engine_speed_rpm[-1] == res.engine_speed_rpm[-2]  # frozen once stalled
    assert res.fuel_rate_kg_per_h[-1] == 0.0


def test_small_step_follows_the_linearised_solution(flat):
    n_set, k, tau, j_kg_m2 = 2400.0, 12.0, 0.1, 0.2
    c = 2 * np.pi / 60
    base = LoadProgram(n_set, 0.3, pump_pressure_bar=150.0)
    res0 = simulate_transient(flat, base, 0.1, 0.01)
    n0, r0 = res0.engine_speed_rpm[0], res0.rack[0]
    d_torque = 0.2  # N m of soil torque at the crankshaft: small signal
    from collector_model.model.dynamics import hst_input_torque
    d_soil = d_torque / float(hst_input_torque(1.0, 0.3, n0, flat))
    step = LoadProgram(n_set, 0.3, pump_pressure_bar=150.0, events=(Event("soil_torque", 0.1, value=d_soil),))
    res = simulate_transient(flat, step, 1.5, 0.005, record_step_s=0.05)
    # Jacobian by hand (flat full-load torque T_f, fixed pump and HST torques independent of speed)
    p_full = FLAT_TORQUE_NM * c * n0 / 1000
    a = np.array([[0.0, FLAT_TORQUE_NM / (j_kg_m2 * c)], [-n_set / (k * p_full * n0) / tau, -1 / tau]])
    b = np.array([-1 / (j_kg_m2 * c), 0.0])
    lin = np.array([(expm(a * t) - np.eye(2)) @ np.linalg.solve(a, b) * d_torque for t in np.maximum(res.time_s - 0.1, 0)])
    dev = res.engine_speed_rpm - n0
    assert np.max(np.abs(dev)) > 0.05  # the step is seen
    np.testing.assert_allclose(dev, lin[:, 0], atol=2e-3 * np.max(np.abs(dev)))
    np.testing.assert_allclose(res.rack - r0, lin[:, 1], atol=2e-3 * np.max(np.abs(lin[:, 1])))


def test_energy_balance_closes_over_every_run(train):
    sets = np.array([1200.0, 2000.0, 2600.0])[:, None]
    events = (Event("jam", 0.5, np.array([0.2, 5.0])), Event("soil_torque", 1.0, value=300.0, ramp_s=0.5),
              Event("lever", 2.0, 1.5, value=2200.0, ramp_s=0.3))
    res = simulate_transient(train, LoadProgram(sets, 0.6, events=events), 4.0, 0.01, record_step_s=0.1)
    resid, rel = res.energy_balance_residual()
    assert res.stalled.any() and not res.stalled.all()  # stalled and running runs both balance
    assert np.all(rel < 1e-6), rel  # RK4 at 10 ms steps


def test_vectorised_and_solve_ivp_agree(train):
    events = (Event("jam", 0.3, 0.4), Event("soil_torque", 0.8, 0.7, 250.0, ramp_s=0.3),
              Event("travel_speed", 1.3, value=0.45))
    prog = LoadProgram(np.array([2100.0, 2500.0]), 0.3, events=events)
    fixed = simulate_transient(train, prog, 1.8, 0.002, record_step_s=0.02)
    one = LoadProgram(2500.0, 0.3, events=events)
    ivp = simulate_transient_ivp(train, one, 1.8, 0.02, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(fixed.engine_speed_rpm[:, 1], ivp.engine_speed_rpm, atol=2e-3)
    np.testing.assert_allclose(fixed.rack[:, 1], ivp.rack, atol=1e-5)
    np.testing.assert_allclose(fixed.fuel_kg[:, 1], ivp.fuel_kg, rtol=1e-6)
    np.testing.assert_allclose(fixed.load_torque_nm[:, 1], ivp.load_torque_nm, rtol=1e-6)
    assert ivp.energy_balance_residual()[1] < 1e-7
    assert fixed.run(1)["engine_speed_rpm"].iloc[-1] == fixed.engine_speed_rpm[-1, 1]


def test_travel_speed_event_reaches_that_speed_at_rest(train):
    prog = LoadProgram(2300.0, 0.3, events=(Event("travel_speed", 0.1, value=0.4),)).resolved(train)
    x = prog.events[0].value
    n = train.max_travel_speed_m_per_s * x / train.reference_engine_speed_rpm
    res = simulate_transient(train, prog, 8.0, 0.02, record_step_s=1.0)
    assert float(res.engine_speed_rpm[-1] * n) == pytest.approx(0.4, rel=1e-6)


def test_a_travel_speed_event_resolves_to_the_fixed_point_of_droop_and_eq5_and_stops_there(train, monkeypatch):
    """The displacement of a travel-speed event is where the steady speed on the droop, at that displacement, gives
    the speed (Eq. 5); the iteration stops once it holds to 1e-12, in far fewer than its 40 steps."""
    from collector_model.model import dynamics, transient_inputs

    calls = []
    steady = transient_inputs.steady_engine_speed
    monkeypatch.setattr(transient_inputs, "steady_engine_speed", lambda *a, **k: calls.append(1) or steady(*a, **k))
    v = np.array([[0.2], [0.45], [0.7]])
    n_set = np.array([1900.0, 2300.0, 2600.0])
    x = LoadProgram(n_set, 0.3, events=(Event("travel_speed", 0.1, value=v),)).resolved(train).events[0].value
    n = np.clip(dynamics.steady_engine_speed(n_set, train.pump_pressure_bar, train.sprocket_torque_nm,
                                             np.minimum(x, 1.0), train), 1.0, n_set)
    np.testing.assert_allclose(x * train.max_travel_speed_m_per_s * n / train.reference_engine_speed_rpm,
                               np.broadcast_to(v, x.shape), rtol=1e-11)
    assert x.shape == (3, 3) and 4 <= len(calls) <= 15
    # a rest point found from a first guess nearby is the one found from the lever setting
    near = dynamics.steady_engine_speed(n_set, train.pump_pressure_bar, train.sprocket_torque_nm, np.minimum(x, 1.0),
                                        train, start_rpm=0.97 * n)
    np.testing.assert_allclose(near, n, rtol=1e-11)


def test_logged_series_replays_like_its_base_values(train):
    t = np.arange(0, 2.0001, 0.01)
    series = LoggedSeries(t, pump_pressure_bar=np.full(t.size, 180.0), sprocket_torque_nm=np.full((t.size, 2), 900.0))
    replayed = simulate_transient(train, LoadProgram(np.array([2000.0, 2400.0]), 0.3, series=series,
                                                     events=(Event("jam", 1.0, 0.5),)), 2.0, 0.01)
    based = simulate_transient(train, LoadProgram(np.array([2000.0, 2400.0]), 0.3, pump_pressure_bar=180.0,
                                                  sprocket_torque_nm=900.0, events=(Event("jam", 1.0, 0.5),)), 2.0, 0.01)
    np.testing.assert_allclose(replayed.engine_speed_rpm, based.engine_speed_rpm, rtol=1e-12)
    assert np.ptp(based.engine_speed_rpm) > 10


def test_segmented_replay_joins_the_serial_run(train):
    t = np.arange(0, 14.0, 0.05)
    p = 146 + 5 * np.sin(t) + np.where((t % 7) < 0.5, 60, 0)
    series = LoggedSeries(t, pump_pressure_bar=p, sprocket_torque_nm=700 + 50 * np.sin(0.3 * t))
    serial = simulate_transient(train, LoadProgram(2300.0, 0.3, series=series), t[-1], 0.05)
    joined = replay_series(train, LoggedSeries(t, pump_pressure_bar=p, sprocket_torque_nm=700 + 50 * np.sin(0.3 * t),
                                               displacement_ratio=np.full(t.size, 0.3)), 2300.0, segment_s=5, warmup_s=4)
    np.testing.assert_allclose(joined.engine_speed_rpm, serial.engine_speed_rpm, atol=1e-6)
    np.testing.assert_allclose(joined.fuel_kg, serial.fuel_kg, rtol=1e-9, atol=1e-12)


def test_dynamics_defaults_are_labelled_assumptions(cal):
    d = engine_dynamics(cal)
    assert d.min_stable_speed_rpm == 1000.0 and d.rotating_inertia_kg_m2 == pytest.approx(0.12 * 1.647)
    assert any(a.startswith("governor_time_constant_s") for a in d.assumptions)
    given = engine_dynamics(cal, rotating_inertia_kg_m2=0.3, governor_time_constant_s=0.05, min_stable_speed_rpm=900)
    assert [a.split(" = ")[0] for a in given.assumptions] == []
    no_machine = engine_dynamics(replace(cal, machine=None))
    assert no_machine.min_stable_speed_rpm == cal.full_load.engine_speed_rpm[0]


@pytest.mark.parametrize("bad", [
    lambda t: Event("flood", 0.0),
    lambda t: Event("jam", -1.0),
    lambda t: Event("jam", 0.0, 0.0),
    lambda t: Event("lever", 0.0, value=np.nan),
    lambda t: Event("jam", 0.0, ramp_s=-1),
    lambda t: LoadProgram(2000.0, 0.3, events=("jam",)),
    lambda t: LoggedSeries(np.array([0.0, 0.0])),
    lambda t: LoggedSeries(np.array([0.0, 1.0]), pump_pressure_bar=np.array([1.0])),
    lambda t: LoggedSeries(np.array([0.0, 1.0]), pump_pressure_bar=np.array([1.0, np.nan])),
    lambda t: simulate_transient(t, LoadProgram(2000.0, 0.3), 1.0, 0.0),
    lambda t: simulate_transient(t, LoadProgram(2000.0, 0.3), 1.0, 2.0),
    lambda t: simulate_transient(t, LoadProgram(np.zeros((5000, 5000)), 0.3), 1.0, 0.001),
    lambda t: simulate_transient_ivp(t, LoadProgram(np.zeros(2) + 2000, 0.3), 1.0),
    lambda t: EngineDynamics(0.0, 0.1, 1000.0),
])
def test_bad_inputs_are_refused_with_an_input_error(train, bad):
    with pytest.raises(InputError):
        bad(train)


def test_relief_below_working_pressure_is_refused(cal, droop):
    from collector_model.model.simulation import Scenario
    with pytest.raises(InputError, match="relief"):
        powertrain(cal, droop, Scenario(pump_pressure_bar=200.0, relief_pressure_bar=150.0))
    assert math.isfinite(powertrain(cal, droop, Scenario(driving_only=True)).relief_pressure_bar)


@pytest.mark.parametrize("scenario", [{"pump": "variable", "variable_flow_l_per_min": 20.0}, {"driving_only": True}],
                         ids=["variable pump", "driving only"])
def test_other_pumps_settle_on_the_steady_model_too(cal, droop, scenario):
    from collector_model.model.simulation import Scenario
    sc = Scenario(**scenario)
    sets, x = np.array([2000.0, 2500.0]), 0.4
    steady = governor.simulate_at_set_speed(sets, x, cal, droop, sc)
    res = simulate_transient(powertrain(cal, droop, sc), LoadProgram(sets, x), 8.0, 0.02, record_step_s=1.0,
                             engine_speed_rpm=steady.engine_speed_rpm - 100.0, rack=0.9)
    np.testing.assert_allclose(res.engine_speed_rpm[-1], steady.engine_speed_rpm, rtol=1e-6)
    np.testing.assert_allclose(res.fuel_rate_kg_per_h[-1], steady.fuel_rate_kg_per_h, rtol=1e-6)

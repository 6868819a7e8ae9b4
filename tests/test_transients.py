"""Answers of the dynamic model: event response, longest jam survived, stall map."""

import numpy as np
import pytest

from collector_model.errors import InputError
from collector_model.model import governor
from collector_model.model.dynamics import powertrain
from collector_model.model.integration import simulate_transient
from collector_model.model.simulation import Scenario
from collector_model.model.transient_inputs import Event, LoadProgram
from collector_model.studies.transients import (
    JAM_START_S,
    event_response,
    jam_program,
    longest_jam_survived,
    stall_map,
)

HEAVY = Scenario(sprocket_torque_nm=2000.0)  # a soil that loads the drive enough for jams to stall at low levers


@pytest.fixture(scope="module")
def droop(report):
    return governor.fit_droop_to_tests(report.hydraulic_tests)


@pytest.fixture(scope="module")
def heavy(cal, droop):
    return powertrain(cal, droop, HEAVY)


def test_a_jam_just_shorter_than_the_longest_survives_and_just_longer_stalls(heavy):
    longest = float(longest_jam_survived(heavy, 1500.0, 0.3, max_jam_s=3.0, step_s=0.01, tolerance_s=0.02))
    assert 0.05 < longest < 3.0
    durations = np.array([longest - 0.01, longest + 0.03])
    res = simulate_transient(heavy, jam_program(1500.0, 0.3, durations), JAM_START_S + longest + 2.1, 0.01,
                             record_step_s=0.05)
    assert res.stalled.tolist() == [False, True]


def test_event_response_of_a_jam(train_default):
    prog = LoadProgram(2300.0, 0.3, events=(Event("jam", 0.5, 0.5),))
    res = simulate_transient(train_default, prog, 3.0, 0.005, record_step_s=0.005)
    r = event_response(res, 0.5)
    n = res.engine_speed_rpm
    assert float(r.sag_rpm) == pytest.approx(n[100] - n.min())
    assert 0.5 < float(r.recovery_time_s) < 2.5 and not r.stalled
    rate = res.fuel_rate_kg_per_h[100:]
    by_trapezoid = 1000 * np.sum((rate[1:] + rate[:-1]) / 2 - rate[0]) * 0.005 / 3600
    assert float(r.extra_fuel_g) == pytest.approx(by_trapezoid, rel=1e-3) and r.extra_fuel_g > 0
    assert float(r.time_at_full_rack_s) == 0.0  # the study's engine has reserve for a jam at 2300 rpm
    quiet = event_response(simulate_transient(train_default, LoadProgram(2300.0, 0.3), 1.0, 0.01), 0.2)
    assert float(quiet.sag_rpm) == pytest.approx(0.0, abs=1e-9) and float(quiet.recovery_time_s) == 0.0
    assert abs(float(quiet.extra_fuel_g)) < 1e-9
    assert list(r.to_frame().columns)[:2] == ["sag_rpm", "recovery_time_s"]
    with pytest.raises(InputError):
        event_response(res, 5.0)


def test_stall_map_with_the_fuel_optimal_levers(cal, droop):
    m = stall_map(cal, droop, np.linspace(1200, 2600, 6), np.array([0.1, 0.3, 2.0]), HEAVY, max_jam_s=1.5,
                  step_s=0.02, tolerance_s=0.1)
    assert m.longest_jam_s.shape == (6, 3)
    assert np.isnan(m.longest_jam_s[:, 2]).all()  # 2 m/s is out of reach
    col = m.longest_jam_s[:, 1]
    assert np.isinf(col[-1]) and col[0] < 2.0  # high levers survive, low ones stall
    assert np.all(np.diff(np.where(np.isinf(col), 99, col)) >= 0)  # more lever, more margin
    margin = m.optimal_margin_s()
    assert margin.shape == (3,) and np.isnan(margin[2])
    assert len(m.to_frame()) == 18
    assert any("governor_time_constant_s" in a for a in m.assumptions)
    with pytest.raises(InputError):
        longest_jam_survived(powertrain(cal, droop), 2000.0, 0.3, max_jam_s=0.0)


@pytest.fixture(scope="module")
def train_default(cal, droop):
    return powertrain(cal, droop)

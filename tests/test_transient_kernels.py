"""The step loop's fused kernels compute the same formulas as the model's public functions."""

from dataclasses import replace

import numpy as np
import pytest

from collector_model.model import dynamics as dyn
from collector_model.model import engine, governor, integration
from collector_model.model.engine import FullLoadCurve
from collector_model.model.integration import (
    _RK4_WEIGHTS,
    _input_terms,
    _stage_energies,
    _Stepper,
    _torque_kernel,
    rates,
    simulate_transient,
    simulate_transient_ivp,
)
from collector_model.model.transient_inputs import Event, LoadProgram

#: Break points with no common grid of a few thousand cells: the kernel searches the pieces instead.
IRREGULAR = FullLoadCurve((1000.0, 1234.567, 1777.77, 2350.1, 2800.0), (92.0, 99.0, 105.0, 101.0, 93.0),
                          (260.0, 245.0, 235.0, 240.0, 255.0))


@pytest.fixture(scope="module")
def train(cal, report):
    return dyn.powertrain(cal, governor.fit_droop_to_tests(report.hydraulic_tests))


def _speeds(curve):
    nodes = np.asarray(curve.engine_speed_rpm)
    # beyond both ends, every break point and its neighbouring floats, and a dense sweep
    return np.concatenate([np.linspace(-500.0, 5000.0, 20001), nodes, np.nextafter(nodes, 0.0),
                           np.nextafter(nodes, np.inf)])


def test_fast_full_load_torque_equals_the_curve(cal):
    table = dyn._torque_table(cal.full_load)
    assert table is not None  # the study's curve lies on a 100 rpm grid
    n = _speeds(cal.full_load)
    np.testing.assert_allclose(dyn._full_load_torque_fast(n, table), dyn.full_load_torque(n, cal.full_load),
                               rtol=1e-12, atol=0.0)
    assert dyn._torque_table(IRREGULAR) is None


def test_a_step_of_the_stepper_is_an_rk4_step_of_the_rates(train):
    rng = np.random.default_rng(3)
    size, h = 500, 1e-3
    n = rng.uniform(900.0, 3000.0, size)
    r = rng.uniform(0.0, 1.0, size)
    prog = LoadProgram(rng.uniform(1800.0, 2600.0, size), 0.3, events=(Event("jam", 0.0, 1.0),)).resolved(train)
    n_set, k, _, t_pump, t_hst = _input_terms(train, *prog.inputs(0.5))
    d = train.dynamics
    stepper = _Stepper(1, size, h, _torque_kernel(train.full_load, size),
                       np.full(size, 1.0 / (d.rotating_inertia_kg_m2 * dyn.RAD_PER_S_PER_RPM)),
                       np.full(size, 1.0 / d.governor_time_constant_s))
    stepper.load_rows(1, (np.broadcast_to(n_set, (3, size)), np.broadcast_to(k, (3, size)), None, None, None),
                      np.broadcast_to(t_pump + t_hst, (3, size)))
    stepper.ys[0, 0, 1:] = n, r
    stepper.step(0)
    # the classical RK4 step by the public right-hand side, with the full-load torque at each stage
    ks, stage, t_full = [], (n, r), []
    for a in (0.5, 0.5, 1.0, None):
        dn, dr = rates(train, prog, 0.5, *stage)[:2]
        t_full.append(dyn.full_load_torque(stage[0], train.full_load))
        ks.append((dn, dr))
        if a is not None:
            stage = (n + a * h * dn, r + a * h * dr)
    w = _RK4_WEIGHTS * h
    expected = [y + sum(wi * kk[q] for wi, kk in zip(w, ks, strict=True)) for q, y in enumerate((n, r))]
    np.testing.assert_allclose(stepper.ys[1, 0, 1], expected[0], rtol=1e-12)
    np.testing.assert_allclose(stepper.ys[1, 0, 2], expected[1], rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(stepper.t_full[0], np.array(t_full), rtol=1e-12)


def test_stage_energies_are_the_rk4_sums_of_the_rates_powers_and_fuel(train):
    rng = np.random.default_rng(4)
    n, r = rng.uniform(900.0, 3000.0, (3, 4, 50)), rng.uniform(0.0, 1.0, (3, 4, 50))
    t_full, t_load = dyn.full_load_torque(n, train.full_load), rng.uniform(0.0, 300.0, (3, 4, 50))
    live = np.ones((3, 50), dtype=bool)
    live[1:, :10] = False
    before = rng.uniform(0.0, 1.0, (3, 50))
    work = (*np.empty((4, 5, 4, 50)), np.empty((5, 3, 50)))
    got = _stage_energies(train, n, r, t_full, t_load, live, 0.01, before, work)
    p_e = r * dyn.shaft_power(t_full, n)
    rates = np.stack([p_e, dyn.shaft_power(t_load, n), engine.fuel_rate(n, p_e, train.willans) / 3600.0], axis=1)
    steps = np.einsum("mqsn,s->mqn", rates * live[:, None, None, :], _RK4_WEIGHTS * 0.01)
    np.testing.assert_allclose(got, before + np.cumsum(steps, axis=0), rtol=1e-13)


def test_the_torque_kernel_without_a_table_uses_the_curve():
    n = np.linspace(900.0, 2900.0, 300)
    out = np.empty(300)
    _torque_kernel(IRREGULAR, 300)(n, out)
    np.testing.assert_array_equal(out, dyn.full_load_torque(n, IRREGULAR))


def test_a_curve_off_any_grid_integrates_like_solve_ivp(cal, report):
    train = dyn.powertrain(replace(cal, full_load=IRREGULAR), governor.fit_droop_to_tests(report.hydraulic_tests))
    events = (Event("jam", 0.3, 0.4),)
    fixed = simulate_transient(train, LoadProgram(np.array([2100.0, 2500.0]), 0.3, events=events), 1.5, 0.002,
                               record_step_s=0.02)
    ivp = simulate_transient_ivp(train, LoadProgram(2500.0, 0.3, events=events), 1.5, 0.02, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fixed.engine_speed_rpm[:, 1], ivp.engine_speed_rpm, atol=2e-3)
    np.testing.assert_allclose(fixed.fuel_kg[:, 1], ivp.fuel_kg, rtol=1e-6)


def test_the_runs_are_the_classical_rk4_of_the_rates_step_by_step(train, monkeypatch):
    # small chunks, so that chunks whose inputs repeat the chunk before are integrated too; the runs settle to the
    # bit before the jam, so that steps repeating the step before are too
    monkeypatch.setattr(integration, "_CHUNK_POINTS", 8 * 100)
    levers, h, n_steps = np.linspace(1800.0, 2600.0, 8), 1e-3, 1000
    prog = LoadProgram(levers, 0.3, events=(Event("jam", 0.6, 0.2),))
    got = simulate_transient(train, prog, n_steps * h, h)
    resolved = prog.resolved(train)
    n, r = got.engine_speed_rpm[0].copy(), got.rack[0].copy()
    energies = np.zeros((3, levers.size))
    speeds, racks, sums = [n], [r], [energies]
    for k in range(n_steps):
        ks, stage = [], (n, r)
        for a, f in zip((0.5, 0.5, 1.0, None), (1e-9, 0.5, 0.5, 1.0 - 1e-9), strict=True):
            dn, dr, p_e, p_load, fuel = rates(train, resolved, (k + f) * h, *stage)[:5]
            ks.append(np.stack([dn, dr, p_e, p_load, fuel / 3600.0]))
            if a is not None:
                stage = (n + a * h * dn, r + a * h * dr)
        step = np.tensordot(_RK4_WEIGHTS * h, np.stack(ks), axes=1)
        n, r, energies = n + step[0], r + step[1], energies + step[2:]
        speeds.append(n)
        racks.append(r)
        sums.append(energies)
    assert not got.stalled.any()
    np.testing.assert_allclose(got.engine_speed_rpm, np.array(speeds), rtol=1e-12)
    np.testing.assert_allclose(got.rack, np.array(racks), rtol=1e-12, atol=1e-13)
    sums = np.array(sums)
    for q, name in enumerate(("engine_energy_kj", "load_energy_kj", "fuel_kg")):
        np.testing.assert_allclose(getattr(got, name), sums[:, q], rtol=1e-12, atol=1e-15)


def test_a_table_off_whole_cells_below_keeps_its_offset():
    # break points on a 100 rpm grid that does not reach 0 rpm in whole cells: the index needs its offset
    curve = FullLoadCurve((1050.0, 1450.0, 1850.0, 2250.0, 2650.0), (92.0, 99.0, 105.0, 101.0, 93.0),
                          (260.0, 245.0, 235.0, 240.0, 255.0))
    table = dyn._torque_table(curve)
    assert table is not None and table[2] != 0.0
    n = _speeds(curve)
    np.testing.assert_allclose(dyn._full_load_torque_fast(n, table), dyn.full_load_torque(n, curve), rtol=1e-12,
                               atol=0.0)

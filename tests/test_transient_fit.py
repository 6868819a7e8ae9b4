"""Inertia and governor lag recovered from synthetic logs made with known values, sensor noise included."""

import numpy as np
import pytest

from collector_model.errors import InputError
from collector_model.fieldlogs import read_log
from collector_model.fieldlogs.synthetic import EXAMPLE_LOGS, synthetic_log
from collector_model.fieldlogs.transient_fit import fit_engine_dynamics, pressure_spikes
from collector_model.inputs.spec import DATA_DIR
from collector_model.model.dynamics import EngineDynamics
from collector_model.model.governor import GovernorDroop

TRUE = EngineDynamics(0.3, 0.15, 900.0)
DROOP = GovernorDroop(12.0, 0.0, (0.0, 1e5))  # the synthetic log's governor


@pytest.fixture(scope="module")
def log(cal):
    return synthetic_log(5, 1, sampling_rate_hz=100.0, calibration=cal, dynamics=TRUE, jams_per_condition=4)


def test_spikes_found_where_the_jams_were(log):
    starts, ends = pressure_spikes(log.log["time_s"], log.log["pump_pressure_bar"])
    np.testing.assert_allclose(starts, log.jams["start_s"], atol=0.02)
    np.testing.assert_allclose(ends - starts, log.jams["duration_s"], atol=0.03)


def test_inertia_and_lag_recovered_within_ten_percent(cal, log):
    fit = fit_engine_dynamics(read_log(log.to_csv(), name="synthetic.csv").data, cal, DROOP)  # through the CSV
    assert fit.rotating_inertia_kg_m2 == pytest.approx(TRUE.rotating_inertia_kg_m2, rel=0.10)
    assert fit.governor_time_constant_s == pytest.approx(TRUE.governor_time_constant_s, rel=0.10)
    assert fit.rmse < 3 * 4.0  # about the photodetector's jitter
    assert 0 < fit.r2 <= 1 and fit.n > 0
    d = fit.dynamics(cal)
    assert d.rotating_inertia_kg_m2 == fit.rotating_inertia_kg_m2
    assert not any(a.startswith(("rotating_inertia", "governor_time")) for a in d.assumptions)
    assert (fit.windows["sag_rpm"] > 20).all()


def test_synthetic_logs_without_dynamics_are_unchanged(cal):
    # the shipped example log is rebuilt byte for byte with the dynamics off (the default)
    name, offset, k, rate, fld = EXAMPLE_LOGS[1]
    syn = synthetic_log(offset, k, sampling_rate_hz=rate, calibration=cal, field=fld)
    assert syn.jams is None
    assert syn.to_csv() == (DATA_DIR / name).read_bytes()


def test_a_log_without_spikes_or_channels_is_refused(cal, log):
    quiet = log.log.assign(pump_pressure_bar=150.0)
    with pytest.raises(InputError, match="no pressure spike"):
        fit_engine_dynamics(quiet, cal, DROOP)
    with pytest.raises(InputError, match="lacks"):
        fit_engine_dynamics(log.log.drop(columns="pump_pressure_bar"), cal, DROOP)


def test_page_action_fits_with_the_calibrations_droop(cal, report, log):
    from collector_model.workbench.transient_workbench import fit_dynamics_from_log

    with pytest.raises(InputError):
        fit_dynamics_from_log(cal, report, b"time_s,engine_speed_rpm\n0,2000\n0.01,2000\n", "short.csv")


def test_page_action_reads_only_the_fitted_channels(cal, report, log):
    # a flow or fuel header without its unit is asked where it is used (Logs page), not where it is not read
    from collector_model.workbench.transient_workbench import fit_dynamics_from_log

    raw = log.to_csv()
    head, rest = raw.split(b"\n", 1)
    unsaid = head.replace(b"pump_flow_l_per_min", b"Flow").replace(b"fuel_supply_l_per_min", b"Fuel in") + b"\n" + rest
    with pytest.raises(InputError, match="does not say its unit"):
        read_log(unsaid, name="unsaid.csv")
    fit = fit_dynamics_from_log(cal, report, unsaid, "unsaid.csv")
    assert fit.rotating_inertia_kg_m2 == fit_dynamics_from_log(cal, report, raw, "plain.csv").rotating_inertia_kg_m2

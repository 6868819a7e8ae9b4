"""Engine scaling through the normalised Willans line, and sizing over a work profile and a stone jam."""

import numpy as np
import pandas as pd
import pytest

from collector_model.errors import InputError
from collector_model.inputs.spec import DATA_DIR
from collector_model.inputs.work_profile import work_profile
from collector_model.model import engine, governor
from collector_model.model.scaling import (
    brake_mean_effective_pressure,
    fuel_mean_effective_pressure,
    scaled_engine,
)
from collector_model.studies.engine_sizing import (
    SizingLimits,
    calibrated_candidate,
    candidate_from_files,
    scaled_candidates,
    size_engines,
)


def test_mean_effective_pressures_by_hand():
    # 105 N m from 1.647 L: 4 pi 105 / 1.647e-3 m3 = 8.01 bar
    assert brake_mean_effective_pressure(105.0, 1647.0) == pytest.approx(4 * np.pi * 105 / 1.647e-3 / 1e5)
    # 1 kg/h at 1200 rpm (10 cycles/s) from 1 L: 42.7 MJ/kg / 3600 / 10 per cycle over 1e-3 m3
    assert fuel_mean_effective_pressure(1.0, 1200.0, 1000.0) == pytest.approx(42.7e6 / 3600 / 10 / 1e-3 / 1e5)


@pytest.mark.parametrize("stroke_ratio", [1.0, 0.9])
def test_scaled_engine_has_the_same_normalised_willans_line(cal, stroke_ratio):
    w, fl = cal.willans, cal.full_load
    line, curve = scaled_engine(w, fl, 1647.0, 92.4, 1000.0, 92.4 * stroke_ratio)
    n = np.array([1200.0, 1800.0, 2500.0])
    n_new = n / stroke_ratio  # same mean piston speed
    np.testing.assert_allclose(brake_mean_effective_pressure(curve.torque(n_new), 1000.0),
                               brake_mean_effective_pressure(fl.torque(n), 1647.0), rtol=1e-9)
    np.testing.assert_allclose(fuel_mean_effective_pressure(engine.no_load_fuel_rate(n_new, line.no_load), n_new, 1000.0),
                               fuel_mean_effective_pressure(engine.no_load_fuel_rate(n, w.no_load), n, 1647.0), rtol=1e-9)
    np.testing.assert_allclose(engine.willans_slope(n_new, line), engine.willans_slope(n, w), rtol=1e-9)
    same, same_curve = scaled_engine(w, fl, 1647.0, 92.4, 1647.0)
    np.testing.assert_allclose(same_curve.torque_nm, fl.torque_nm, rtol=1e-12)
    np.testing.assert_allclose(same.slope_coeffs_kg_per_kwh, np.ravel(w.slope_coeffs_kg_per_kwh), rtol=1e-9, atol=1e-12)
    with pytest.raises(InputError):
        scaled_engine(w, fl, 1647.0, 92.4, -5.0)


def test_sizing_ranks_engines_and_finds_the_smallest_meeting_the_limits(cal, report):
    droop = governor.fit_droop_to_tests(report.hydraulic_tests)
    profile = work_profile(pd.DataFrame({"travel_speed_m_per_s": [0.25], "time_share": [1.0]}))
    files = candidate_from_files(DATA_DIR / "engine_full_load_reconstructed.csv", DATA_DIR / "no_load_fuel_reconstructed.csv",
                                 "study engine", 1647.0)
    assert calibrated_candidate(cal).rated_power_kw == pytest.approx(files.rated_power_kw)
    candidates = [*scaled_candidates(cal, [800.0]), files]
    result = size_engines(cal, droop, candidates, profile, limits=SizingLimits(0.15, 0.5, 300.0), step_s=0.02,
                          max_jam_s=0.6)
    t = result.table
    assert t["engine"].iloc[0] == "800 cm3 (scaled)" and t["scaled"].iloc[0]
    assert list(t["rated_power_kw"]) == sorted(t["rated_power_kw"])
    assert not t["meets_limits"].iloc[0] and "torque_reserve" in t["failing"].iloc[0]
    assert result.smallest == "study engine"
    calib = t[t["engine"] == "study engine"].iloc[0]
    assert calib["fuel_l_per_ha"] > 0 and calib["torque_reserve"] > 0.15 and calib["max_sag_rpm"] > 0
    assert set(result.per_speed) == {c.name for c in candidates}
    assert any(a.startswith("rotating_inertia_kg_m2") for a in result.assumptions)
    with pytest.raises(InputError):
        size_engines(cal, droop, [], profile)
    with pytest.raises(InputError):
        SizingLimits(max_sag_rpm=-1.0)


def test_scaling_needs_the_engines_displacement_and_stroke(cal):
    from dataclasses import replace
    with pytest.raises(InputError, match="displacement and stroke"):
        scaled_candidates(replace(cal, machine=replace(cal.machine, stroke_mm=None)), [1000.0])

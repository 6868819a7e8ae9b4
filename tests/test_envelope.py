"""The calibrated envelope: points outside the field data's ranges are marked extrapolated, in the CLI and maps."""

from __future__ import annotations

import io
import json

import numpy as np
import pandas as pd
import pytest

from collector_model.cli.main import main
from collector_model.plots import map_figure
from collector_model.studies.envelope import Envelope, calibrated_envelope, extrapolated
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import state as W


@pytest.fixture(scope="module")
def wb():
    return W.initial_workbench()


def test_envelope_of_the_study_field_table(wb):
    env = calibrated_envelope(wb.datasets.field, wb.calibration)
    f = wb.datasets.field
    assert env.engine_speed_rpm == (f["engine_speed_rpm"].min(), f["engine_speed_rpm"].max())
    # displacement = v / (v_max n / n_ref), by hand for the slowest condition
    x = f["travel_speed_m_per_s"] / (wb.calibration.max_travel_speed_m_per_s * f["engine_speed_rpm"]
                                     / wb.calibration.reference_engine_speed_rpm)
    assert env.displacement_ratio == pytest.approx((x.min(), x.max()))
    assert 0.1 < env.displacement_ratio[0] < 0.15 and 0.5 < env.displacement_ratio[1] < 0.6  # field data: 12-54 %


def test_extrapolated_by_hand():
    env = Envelope((1800.0, 2600.0), (0.1, 0.5), (140.0, 150.0), (600.0, 800.0))
    got = extrapolated([1700.0, 2000.0, 2000.0, 2000.0], [0.3, 0.3, 0.8, np.nan], env)
    assert got.tolist() == [True, False, True, True]
    assert extrapolated(2000.0, 0.3, env, pump_pressure_bar=200.0)
    assert not extrapolated(2000.0, 0.3, env, pump_pressure_bar=145.0, sprocket_torque_nm=700.0)


def test_map_and_optimum_csv_carry_extrapolated(capsys, wb):
    assert main(["map", "--engine-speed", "1700:2600:300", "--displacement", "0:100:25"]) == 0
    frame = pd.read_csv(io.StringIO(capsys.readouterr().out))
    env = calibrated_envelope(wb.datasets.field, wb.calibration)
    expect = extrapolated(frame["engine_speed_rpm"], frame["displacement_pct"] / 100, env)
    assert frame["extrapolated"].tolist() == expect.tolist() and frame["extrapolated"].any() and not frame["extrapolated"].all()
    assert main(["optimum", "--travel-speed", "0.1:0.5:0.2", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert all("extrapolated" in r and "at_search_limit" in r for r in records)


def test_maps_shade_the_extrapolated_region(wb):
    request = AW.MapRequest(resolution=21)
    bundle = AW.compute_maps(wb.calibration, request, AW.field_envelope(wb))
    assert bundle.extrapolated_full.shape == bundle.full.engine_speed_rpm.shape and bundle.extrapolated_full.any()
    assert "extrapolated" in bundle.optimal_driving
    names = {t.name for t in map_figure(bundle).data}
    assert any(n and n.startswith("Extrapolated") for n in names)
    plain = AW.compute_maps(wb.calibration, request)
    assert plain.extrapolated_full is None
    assert not any(n and n.startswith("Extrapolated") for n in {t.name for t in map_figure(plain).data})

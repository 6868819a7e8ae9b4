"""Validation with each condition's measured pressure and torque, beside the article's representative load."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.identify.crossval import cross_validate_by_field
from collector_model.identify.validation import validate
from collector_model.inputs.spec import DATA_DIR
from collector_model.model.simulation import Scenario

# (R2, MAPE %) on the study's 36 conditions, as computed by this model (docs/model.md)
REPRESENTATIVE = {"hydraulic_power": (0.9358, 2.444), "driving_power": (0.9806, 4.151),
                  "engine_power": (0.9610, 2.082), "fuel_rate": (0.9778, 1.355)}
MEASURED = {"hydraulic_power": (0.9622, 2.043), "driving_power": (1.0000, 0.153),
            "engine_power": (0.9731, 1.801), "fuel_rate": (0.9852, 1.205)}
EXAMPLE = DATA_DIR / "examples" / "second_machine"


@pytest.mark.parametrize("load,expected", [("representative", REPRESENTATIVE), ("measured", MEASURED)])
def test_both_loads_on_the_study_data(cal, ds, load, expected):
    metrics = validate(cal, ds.field, load=load).metrics
    for q, (r2, mape) in expected.items():
        assert metrics[q]["r2"] == pytest.approx(r2, abs=6e-4), q
        assert metrics[q]["mape_pct"] == pytest.approx(mape, abs=6e-3), q


def test_measured_load_simulates_each_row_with_its_own_pressure_and_torque(cal, ds):
    pairs = validate(cal, ds.field, load="measured").pairs
    row = ds.field.iloc[0]  # Table A1 row 1: 1831 rpm, 0.116 m/s, 145 bar, 711 N m
    sprocket_rpm = 60 * 0.116 / (math.pi * 0.191)
    assert pairs["simulated_driving_power_kw"].iloc[0] == pytest.approx(2 * math.pi * 711 * sprocket_rpm / 60000)
    flow = 14 * 1831 * cal.pump_speed_ratio * cal.pump_volumetric_efficiency / 1000
    assert pairs["simulated_hydraulic_power_kw"].iloc[0] == pytest.approx(row["pump_pressure_bar"] * flow / 600)
    # the representative load puts the field means in every row instead
    rep = validate(cal, ds.field).pairs
    assert rep["simulated_hydraulic_power_kw"].iloc[0] == pytest.approx(cal.pump_pressure_bar * flow / 600)


def test_measured_load_refuses_contradictions(cal, ds):
    with pytest.raises(InputError, match="replaces the scenario's pump_pressure_bar"):
        validate(cal, ds.field, Scenario(pump_pressure_bar=150.0), load="measured")
    with pytest.raises(InputError, match="each condition's sprocket_torque_nm"):
        validate(cal, ds.field.assign(sprocket_torque_nm=float("nan")), load="measured")
    with pytest.raises(InputError, match="unknown load"):
        validate(cal, ds.field, load="mean")


def test_cross_validation_with_the_measured_load(ds):
    per_field, pooled, _pairs = cross_validate_by_field(ds, load="measured")
    assert pooled["driving_power"]["mape_pct"] < 0.5  # torque measured: only the sprocket speed's rounding is left
    # held out, the measured load still beats the in-sample representative-load fuel MAPE (1.355 %)
    assert pooled["fuel_rate"]["mape_pct"] < REPRESENTATIVE["fuel_rate"][1]


def test_cli_second_machine_gives_both_sets(capsys):
    args = ["validate", "--machine", EXAMPLE / "machine_spec.toml", "--field", EXAMPLE / "field_tests.csv",
            "--hydraulic", EXAMPLE / "hydraulic_tests.csv", "--no-load", EXAMPLE / "no_load_fuel.csv",
            "--engine-full-load", EXAMPLE / "engine_full_load.csv", "--hst-reference",
            EXAMPLE / "hst_reference_efficiency.csv", "--load", "measured"]
    assert main([str(a) for a in [*args, "--json"]]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["load"] == "measured"
    for q in ("hydraulic_power", "fuel_rate"):
        # this machine's fields run at different pressures: the measured load removes most of the scatter
        assert doc[q]["mape_pct"] < doc["representative_load"][q]["mape_pct"]
        assert doc[q]["r2"] > doc["representative_load"][q]["r2"]
    assert main([str(a) for a in args]) == 0
    out = capsys.readouterr().out
    assert "measured pump pressure" in out and "representative pressure" in out


def test_cli_asabe_baseline_honours_the_measured_load(ds, tmp_path, capsys):
    # ASABE D497.7 takes engine speed and power alone: it is given the engine power the validation shown simulated
    pairs = tmp_path / "pairs.csv"
    assert main(["validate", "--load", "measured", "--baseline", "asabe", "--json", "--pairs", str(pairs)]) == 0
    doc = json.loads(capsys.readouterr().out)
    base = doc["asabe_baseline"]
    assert base["calibrated"] == doc["fuel_rate"] != doc["representative_load"]["fuel_rate"]
    p = pd.read_csv(pairs)
    n, power = p["engine_speed_rpm"].to_numpy(), p["simulated_engine_power_kw"].to_numpy()
    rated_kw, rated_rpm = ds.machine.rated_power_kw, ds.machine.rated_speed_rpm
    x = power / rated_kw  # docs/model.md: Q = (0.22 X + 0.096) P_rated [1 - (N / N_rated - 1)(0.45 X - 0.877)] [L/h]
    asabe_l_per_h = (0.22 * x + 0.096) * rated_kw * (1 - (n / rated_rpm - 1) * (0.45 * x - 0.877))
    asabe_kg_per_h = asabe_l_per_h * Scenario().fuel_density_kg_per_l
    measured = p["measured_fuel_rate_kg_per_h"].to_numpy()
    assert base["asabe"]["mape_pct"] == pytest.approx(100 * np.mean(np.abs(asabe_kg_per_h - measured) / measured), rel=1e-9)
    assert main(["validate", "--load", "measured", "--baseline", "asabe"]) == 0
    assert "same simulated engine power, each condition at its measured pressure and torque" in capsys.readouterr().out


@pytest.fixture(scope="module")
def synthetic_filtered(cal):
    from collector_model import fieldlogs

    # the synthetic log's conditions draw pressures of 140-152 bar and torques of 641-788 N m
    synth = fieldlogs.synthetic_log(seed=5, n_conditions=3, sampling_rate_hz=50.0, calibration=cal)
    return fieldlogs.filter_log(fieldlogs.read_log(synth.log))


def test_log_duty_cycle_with_either_load(cal, synthetic_filtered):
    from collector_model.studies.duty_cycle import evaluate_log_duty_cycle

    measured = evaluate_log_duty_cycle(synthetic_filtered, cal, load="measured")
    representative = evaluate_log_duty_cycle(synthetic_filtered, cal, load="representative")
    rep = representative.samples
    # representative: every step at the calibration's pressure (P_h = p Q / 600) and torque
    assert rep["hydraulic_power_kw"].to_numpy() == pytest.approx(
        cal.pump_pressure_bar * rep["pump_flow_l_per_min"].to_numpy() / 600)
    n_d = rep["sprocket_speed_rpm"].to_numpy()
    assert rep["driving_power_kw"].to_numpy() == pytest.approx(2 * math.pi * cal.sprocket_torque_nm * n_d / 60000)
    # the log was generated by the model at its own loads: the measured load follows the logged fuel closer
    assert abs(measured.fuel_error_pct) < abs(representative.fuel_error_pct)
    with pytest.raises(InputError, match="unknown load"):
        evaluate_log_duty_cycle(synthetic_filtered, cal, load="mean")


def test_cli_duty_cycle_load_option(capsys):
    log = str(DATA_DIR / "example_log_synthetic_1.csv")
    assert main(["duty-cycle", "--log", log, "--load", "representative", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["fuel_kg"] > 0 and rep["measured_fuel_kg"] > 0

"""The SYNTHETIC second example machine (data/examples/second_machine): the command line recovers the parameters
it was generated with, and every range follows it rather than the study's machine."""

import json
from pathlib import Path

import numpy as np
import pytest

from collector_model.cli.main import main
from collector_model.identify.calibration import Calibration
from collector_model.model import engine

EXAMPLE = Path(__file__).resolve().parent.parent / "data" / "examples" / "second_machine"
TRUE = json.loads((EXAMPLE / "true_parameters.json").read_text(encoding="utf-8"))
FILES = ["--machine", EXAMPLE / "machine_spec.toml", "--field", EXAMPLE / "field_tests.csv",
         "--hydraulic", EXAMPLE / "hydraulic_tests.csv", "--no-load", EXAMPLE / "no_load_fuel.csv",
         "--engine-full-load", EXAMPLE / "engine_full_load.csv", "--hst-reference", EXAMPLE / "hst_reference_efficiency.csv"]
FILES = [str(a) for a in FILES]


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    path = tmp_path_factory.mktemp("second") / "c.json"
    assert main(["calibrate", *FILES, "--out", str(path)]) == 0
    return Calibration.load(path)


def test_cli_round_trip_recovers_the_true_parameters(calibration, capsys):
    cal = calibration
    assert cal.pump_volumetric_efficiency == pytest.approx(TRUE["pump_volumetric_efficiency"], rel=0.005)  # 0.4 % flow noise
    assert cal.hydraulic_efficiency == pytest.approx(TRUE["hydraulic_efficiency"], rel=0.01)
    assert cal.hst.correction_factor == pytest.approx(TRUE["hst_correction_factor"], rel=0.02)
    n = np.array([2200.0, 2500.0, 2800.0])
    true_b = np.polyval(TRUE["willans_slope_coeffs_kg_per_kwh"][::-1], n / 1000)
    assert engine.willans_slope(n, cal.willans) == pytest.approx(true_b, rel=0.005)
    assert cal.willans.no_load.slope_kg_per_h_per_krpm == pytest.approx(TRUE["no_load_slope_kg_per_h_per_krpm"], rel=0.05)
    assert cal.machine.rated_power_kw == 36.0 and cal.sprocket_pitch_diameter_mm == 220.0
    assert "borrowed" not in cal.provenance  # every table is the machine's own


def test_ranges_and_feasibility_follow_the_machine(calibration, tmp_path, capsys):
    path = tmp_path / "c.json"
    calibration.save(path)
    capsys.readouterr()
    assert main(["optimum", "--calibration", str(path), "--travel-speed", "1.2:1.2:0.1", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    # 1.2 m/s needs 2800 rpm at full displacement: reachable in this machine's 1900-2800 rpm search
    assert row["feasible"] and row["engine_speed_rpm"] == pytest.approx(2800.0)
    assert main(["validate", "--calibration", str(path), "--field", str(EXAMPLE / "field_tests.csv"), "--json"]) == 0
    own = json.loads(capsys.readouterr().out)
    # the same field table read with the study's 191 mm sprocket: sprocket speeds 15 % too high
    assert main(["validate", "--calibration", str(path), "--field", str(EXAMPLE / "field_tests.csv"), "--json",
                 "--machine", str(EXAMPLE.parent.parent / "machine_spec.toml")]) == 0
    study = json.loads(capsys.readouterr().out)
    assert own["driving_power"]["mape_pct"] < 6.0 < study["driving_power"]["mape_pct"]
    assert own["fuel_rate"]["mape_pct"] < 3.0 and own["fuel_rate"]["r2"] > 0.9


def test_a_calibration_file_reads_the_tables_against_its_own_machine(calibration, tmp_path, capsys):
    """The Monte Carlo band of ``map`` recalibrates the tables given; with a calibration of this machine they are read
    against its machine (its sprocket, its ranges), as if ``--machine`` were given too. They were read against the
    study's machine, which moved the band by up to 0.4 kg/h."""
    import pandas as pd

    path = tmp_path / "c.json"
    calibration.save(path)
    tables = FILES[2:]  # every table of this machine, its specification left to the calibration
    grid = ["--engine-speed", "1900:2800:300", "--displacement", "0:100:50", "--monte-carlo", "20", "--seed", "3"]
    bands = []
    for extra in ([], FILES[:2]):
        out = tmp_path / f"map{len(bands)}.csv"
        assert main(["map", "--calibration", str(path), *tables, *extra, *grid, "--out", str(out)]) == 0
        bands.append(pd.read_csv(out))
    capsys.readouterr()
    columns = ["fuel_rate_p5_kg_per_h", "fuel_rate_p50_kg_per_h", "fuel_rate_p95_kg_per_h", "extrapolated"]
    pd.testing.assert_frame_equal(bands[0][columns], bands[1][columns])


def test_study_data_with_this_machine_is_flagged(capsys, tmp_path):
    rc = main(["calibrate", "--machine", str(EXAMPLE / "machine_spec.toml"), "--field", str(EXAMPLE / "field_tests.csv"),
               "--hydraulic", str(EXAMPLE / "hydraulic_tests.csv"), "--out", str(tmp_path / "c.json")])
    err = capsys.readouterr().err
    # the study's engine curves cannot explain this machine's fuel: refused, naming the study's table still in use
    # and this machine's file it was checked against
    err_names = err.replace(str(EXAMPLE) + "/", "")
    assert rc == 2 and "error: file 'default: data/no_load_fuel_reconstructed.csv'" in err_names
    assert "checked against 'field_tests.csv'" in err_names
    assert "the study's no-load fuel samples, engine full-load curve, HST reference efficiency curve are in use" in err
    assert "rated power 36 kW at 2800 rpm, but the full-load curve gives" in err


def test_the_governor_droop_is_fitted_to_the_tables_read_against_the_calibrations_machine(calibration, tmp_path,
                                                                                              capsys):
    """``transient`` and ``map --set-speed`` fit the governor droop to the hydraulic tests given beside a calibration
    file. They read the tables against the study's machine, whose pump refused this machine's flows (a volumetric
    efficiency of 1.8), so both failed unless ``--machine`` was given too; now both match the run with it."""
    import io

    import pandas as pd

    path = tmp_path / "c.json"
    calibration.save(path)
    tables = FILES[2:]
    runs = {"transient": ["--lever-rpm", "2500", "--travel-speed", "0.8", "--duration-s", "3", "--json"],
            "map": ["--set-speed", "--engine-speed", "2200:2800:300", "--displacement", "50:100:50"]}
    for command, options in runs.items():
        outs = []
        for extra in ([], FILES[:2]):
            capsys.readouterr()
            assert main([command, "--calibration", str(path), *tables, *extra, *options]) == 0, command
            outs.append(capsys.readouterr().out)
        assert outs[0] == outs[1], command
    # the drooped speed under load is below the lever setting, by this machine's droop
    assert main(["map", "--calibration", str(path), *tables, *runs["map"]]) == 0
    frame = pd.read_csv(io.StringIO(capsys.readouterr().out))
    assert (frame["engine_speed_rpm"] < frame["set_engine_speed_rpm"]).all()


def test_the_report_reads_the_tables_against_the_calibrations_machine(calibration, tmp_path, capsys):
    """``report --calibration`` with this machine's tables and no ``--machine``: the tables are read against the
    calibration's machine, as the other commands read them. They were read against the study's machine, which
    refused the field table (its travel speeds looked like mph with the study's 191 mm sprocket)."""
    path, out = tmp_path / "c.json", tmp_path / "r.html"
    calibration.save(path)
    assert main(["report", "--calibration", str(path), *FILES[2:], "--monte-carlo", "0", "--out", str(out)]) == 0
    capsys.readouterr()
    text = out.read_text(encoding="utf-8")
    assert "Machine specification: machine of c.json." in text

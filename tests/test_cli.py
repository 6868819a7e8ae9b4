"""Tests of the command line, ``python -m collector_model``: every command, its outputs and its error contract.

Commands run in-process through ``collector_model.cli.main.main`` (output captured with capsys); two runs go through
a real ``python -m collector_model`` subprocess to prove the module entry point works.
"""

import io
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from collector_model.cli.main import build_parser, main
from collector_model.cli.study_commands import PNG_QUANTITIES

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
SCENARIOS = TESTS / "data" / "scenarios"
COMMANDS = ["calibrate", "validate", "map", "optimum", "compare", "duty-cycle", "regression", "optimise-design", "report"]
QUANTITY_KEYS = ["hydraulic_power", "driving_power", "engine_power", "fuel_rate"]
METRIC_KEYS = ["n", "r2", "r2_cod", "mape_pct", "rmse", "bias"]
PUBLISHED_R2 = {"hydraulic_power": 0.935, "driving_power": 0.981, "engine_power": 0.961, "fuel_rate": 0.975}
README_MAPE = {"hydraulic_power": 2.44, "driving_power": 4.15, "engine_power": 2.08, "fuel_rate": 1.35}  # "MAPE here"
# the map columns exactly as README "Command line" lists them
README_MAP_COLUMNS = ["engine_speed_rpm", "displacement_pct", "travel_speed_m_per_s", "pump_flow_l_per_min",
                      "hydraulic_power_kw", "driving_power_kw", "engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh",
                      "load_factor", "feasible", "extrapolated"]
SCENARIO_COLUMNS = ["load_reserve_kw", "relief_engine_power_kw", "stall_risk", "field_capacity_ha_per_h", "fuel_l_per_ha",
                    "co2_kg_per_ha"]


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def run_json(capsys, *argv):
    rc, out, err = run(capsys, *argv)
    assert rc == 0, err
    return json.loads(out)


def read_csv(text):
    return pd.read_csv(io.StringIO(text))


# --------------------------------------------------------------------------------------------------------------
# Help and the module entry point
# --------------------------------------------------------------------------------------------------------------

def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return list(action.choices)


def test_parser_offers_every_documented_command():
    assert set(COMMANDS) <= set(subcommands())


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(capsys, command):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: python -m collector_model {command}")
    assert "--help" in out


def test_top_level_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in COMMANDS:
        assert command in out


def module_run(*argv):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "collector_model", *argv], cwd=REPO, env=env, capture_output=True,
                          text=True, timeout=120)


def test_module_entry_help():
    proc = module_run("--help")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: python -m collector_model")
    assert "validate" in proc.stdout


def test_module_entry_validate():
    proc = module_run("validate")
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    for label in ("Hydraulic power [kW]", "Driving power [kW]", "Engine power [kW]", "Fuel rate [kg/h]", "MAPE [%]"):
        assert label in proc.stdout


# --------------------------------------------------------------------------------------------------------------
# validate and calibrate
# --------------------------------------------------------------------------------------------------------------

def test_validate_json_reproduces_published_metrics(capsys):
    doc = run_json(capsys, "validate", "--json")
    assert list(doc) == [*QUANTITY_KEYS, "warnings"] and doc["warnings"] == []
    for key in QUANTITY_KEYS:
        m = doc[key]
        assert list(m) == METRIC_KEYS
        assert m["n"] == 36
        assert abs(m["r2"] - PUBLISHED_R2[key]) <= 0.03, key
        assert m["mape_pct"] == pytest.approx(README_MAPE[key], abs=0.01), key
        # corr^2 is the R2 of the best line through the pairs; the identity line cannot do better
        assert m["r2_cod"] <= m["r2"] + 1e-12
        assert m["rmse"] > abs(m["bias"]) >= 0


def test_calibrate_then_validate_with_calibration_gives_same_metrics(capsys, tmp_path):
    path = tmp_path / "calibration.json"
    rc, out, err = run(capsys, "calibrate", "--out", path)
    assert rc == 0, err
    assert out.startswith("eta_h = 0.7194") and out.rstrip().endswith(f"-> {path}")
    saved = json.loads(path.read_text(encoding="utf-8"))
    assert saved["schema_version"] == 3 and saved["machine"]["sprocket_pitch_diameter_mm"] == 191.0
    assert saved["hydraulic_efficiency"] == pytest.approx(0.719, abs=0.0005)
    assert saved["hst"]["correction_factor"] == pytest.approx(0.923, abs=0.0005)
    assert run_json(capsys, "validate", "--calibration", path, "--json") == run_json(capsys, "validate", "--json")


def test_validate_pairs_file(capsys, tmp_path):
    pairs = tmp_path / "pairs.csv"
    rc, out, _ = run(capsys, "validate", "--pairs", pairs)
    assert rc == 0 and "Fuel rate [kg/h]" in out
    frame = pd.read_csv(pairs)
    assert len(frame) == 36
    assert {"measured_fuel_rate_kg_per_h", "simulated_fuel_rate_kg_per_h"} <= set(frame.columns)


def test_validate_override_moves_only_hydraulic_metrics(capsys):
    base = run_json(capsys, "validate", "--json")
    less = run_json(capsys, "validate", "--json", "--pump-flow-scale", "0.9")
    assert less["driving_power"] == base["driving_power"]
    # 10 % less simulated flow: the bias (mean sim - meas) drops by 10 % of the mean simulated hydraulic power,
    # which is the mean measured power plus the baseline bias
    measured = pd.read_csv(REPO / "data" / "field_tests.csv")["hydraulic_power_kw"].mean()
    mean_sim = measured + base["hydraulic_power"]["bias"]
    assert less["hydraulic_power"]["bias"] == pytest.approx(base["hydraulic_power"]["bias"] - 0.1 * mean_sim, rel=1e-9)


def test_validate_extra_sections(capsys):
    doc = run_json(capsys, "validate", "--baseline", "asabe", "--cross-validate", "field", "--monte-carlo", "50", "--json")
    assert list(doc) == [*QUANTITY_KEYS, "warnings", "asabe_baseline", "cross_validation", "monte_carlo"]
    asabe = doc["asabe_baseline"]
    assert set(asabe) == {"calibrated", "asabe"}
    assert asabe["calibrated"] == doc["fuel_rate"]  # same Willans line, same simulated power, same measured fuel
    assert asabe["asabe"]["n"] == 36 and asabe["asabe"]["mape_pct"] > asabe["calibrated"]["mape_pct"]

    cv = doc["cross_validation"]
    assert list(cv["pooled"]) == QUANTITY_KEYS
    for key in QUANTITY_KEYS:
        assert cv["pooled"][key]["n"] == 36
        assert list(cv["pooled"][key]) == METRIC_KEYS
    assert len(cv["per_field"]) == 16
    assert sorted({r["held_out_field"] for r in cv["per_field"]}) == ["A", "B", "C", "D"]
    assert sum(r["n"] for r in cv["per_field"] if r["quantity"] == "Fuel rate [kg/h]") == 36

    mc = doc["monte_carlo"]
    assert mc["n_draws"] == 50 and mc["seed"] == 0
    # draws whose pump would deliver more than its displacement are left out, and counted
    assert set(mc["left_out"]) <= {"pump_volumetric_efficiency"}
    assert mc["n_kept"] + sum(mc["left_out"].values()) == 50
    assert [r["quantity"] for r in mc["metrics"]] == ["Hydraulic power [kW]", "Driving power [kW]", "Engine power [kW]",
                                                       "Fuel rate [kg/h]"]
    for r in mc["metrics"]:
        assert r["r2_p5"] <= r["r2_p50"] <= r["r2_p95"] <= 1
    params = {r["parameter"]: r for r in mc["parameters"]}
    assert len(params) == 10
    eta = params["hydraulic_efficiency"]
    assert eta["deterministic"] == pytest.approx(0.7194, abs=1e-4)
    assert eta["p5"] <= eta["p50"] <= eta["p95"]


def test_cross_validation_names_the_folds_it_refused(capsys, tmp_path):
    # field B's fuel 20 % higher: the fold trained on A, B and C identifies negative no-load fuel
    f = pd.read_csv(REPO / "data" / "field_tests.csv")
    f.loc[f["field"] == "B", "fuel_rate_kg_per_h"] *= 1.2
    path = tmp_path / "b_high.csv"
    f.to_csv(path, index=False)
    doc = run_json(capsys, "validate", "--field", path, "--cross-validate", "field", "--json")
    refused = {r["held_out_field"]: r["calibration_refused"] for r in doc["cross_validation"]["per_field"]}
    assert [k for k in "ABCD" if refused[k]] == ["D"] and "not physically plausible" in refused["D"]
    assert doc["cross_validation"]["pooled"]["fuel_rate"]["n"] == 27
    rc, out, err = run(capsys, "validate", "--field", path, "--cross-validate", "field")
    assert rc == 0, err
    assert [line.split(":")[0] for line in out.splitlines() if "left out of the pooled" in line] == [
        "Fold without D left out of the pooled metrics"]


def test_validate_text_output_with_sections(capsys):
    rc, out, err = run(capsys, "validate", "--baseline", "asabe", "--monte-carlo", "20", "--seed", "3")
    assert rc == 0, err
    assert "ASABE D497.7" in out and "(0.22 X + 0.096) P_rated" in out
    assert "Monte Carlo, 20 draws (seed 3)" in out


def test_validate_driving_only_does_not_crash(capsys):
    rc, out, err = run(capsys, "validate", "--driving-only", "--json")
    assert "Traceback" not in err
    if rc == 2:
        assert len(err.splitlines()) == 1 and err.startswith("error:")
    else:
        assert rc == 0
        assert json.loads(out)["driving_power"]["n"] == 36


# --------------------------------------------------------------------------------------------------------------
# map
# --------------------------------------------------------------------------------------------------------------

def test_map_csv_columns_and_rows(capsys, tmp_path, cal):
    out_path = tmp_path / "map.csv"
    rc, out, err = run(capsys, "map", "--engine-speed", "1700:2600:450", "--displacement", "0:100:50", "--out", out_path)
    assert rc == 0 and out == "" and err == ""
    m = pd.read_csv(out_path)
    assert list(m.columns) == README_MAP_COLUMNS
    assert len(m) == 3 * 3
    assert list(m["engine_speed_rpm"]) == [1700.0] * 3 + [2150.0] * 3 + [2600.0] * 3
    assert list(m["displacement_pct"]) == [0.0, 50.0, 100.0] * 3
    # Eq. 5: V = 0.9 (N / 2600) x
    assert_allclose(m["travel_speed_m_per_s"], 0.9 * m["engine_speed_rpm"] / 2600 * m["displacement_pct"] / 100, rtol=1e-12)
    # Q = 14 x N x 0.7 x eta_v / 1000 and P_h = p Q / 600 at the calibrated pressure
    assert_allclose(m["pump_flow_l_per_min"], 14 * m["engine_speed_rpm"] * 0.7 * cal.pump_volumetric_efficiency / 1000,
                    rtol=1e-12)
    assert_allclose(m["hydraulic_power_kw"], cal.pump_pressure_bar * m["pump_flow_l_per_min"] / 600, rtol=1e-12)
    ok = m["engine_power_kw"] > 0
    assert_allclose(m.loc[ok, "sfc_g_per_kwh"], 1000 * m.loc[ok, "fuel_rate_kg_per_h"] / m.loc[ok, "engine_power_kw"],
                    rtol=1e-12)
    assert m["feasible"].dtype == bool
    # standard output carries the same table
    rc, out, _ = run(capsys, "map", "--engine-speed", "1700:2600:450", "--displacement", "0:100:50")
    pd.testing.assert_frame_equal(read_csv(out), m)


def test_map_with_scenario_adds_field_columns(capsys, tmp_path):
    priced = tmp_path / "priced.toml"
    priced.write_text('name = "priced"\n[field]\nworking_width_m = 1.5\nfuel_price_per_l = 1.6\n', encoding="utf-8")
    rc, out, err = run(capsys, "map", "--engine-speed", "1700:2600:450", "--displacement", "0:100:50",
                       "--scenario", SCENARIOS / "baseline.toml")
    assert rc == 0, err
    m = read_csv(out)
    assert list(m.columns) == README_MAP_COLUMNS + SCENARIO_COLUMNS
    moving = m["travel_speed_m_per_s"] > 0
    cap = m["travel_speed_m_per_s"] * 1.24 * 0.75 * 0.36
    assert_allclose(m["field_capacity_ha_per_h"], cap, rtol=1e-12)
    assert_allclose(m.loc[moving, "fuel_l_per_ha"], m.loc[moving, "fuel_rate_kg_per_h"] / (0.835 * cap[moving]), rtol=1e-12)
    assert m.loc[~moving, "fuel_l_per_ha"].isna().all()  # standing still covers no hectares
    assert_allclose(m["co2_kg_per_ha"][moving], 2.68 * m["fuel_l_per_ha"][moving], rtol=1e-12)
    assert_allclose(m["load_reserve_kw"], m["engine_power_kw"] / m["load_factor"] - m["engine_power_kw"], rtol=1e-9)

    m2 = read_csv(run(capsys, "map", "--engine-speed", "1700:2600:450", "--displacement", "0:100:50",
                      "--scenario", priced)[1])
    assert list(m2.columns) == README_MAP_COLUMNS + SCENARIO_COLUMNS + ["cost_per_ha"]
    assert_allclose(m2["field_capacity_ha_per_h"], m["travel_speed_m_per_s"] * 1.5 * 0.75 * 0.36, rtol=1e-12)
    assert_allclose(m2["cost_per_ha"][moving], 1.6 * m2["fuel_l_per_ha"][moving], rtol=1e-12)


def test_map_flow_scale_option(capsys):
    args = ["map", "--engine-speed", "2600:2600:1", "--displacement", "50:50:1"]
    base = read_csv(run(capsys, *args)[1])
    less = read_csv(run(capsys, *args, "--pump-flow-scale", "0.9")[1])
    assert less["pump_flow_l_per_min"][0] == pytest.approx(0.9 * base["pump_flow_l_per_min"][0], rel=1e-12)


def test_map_scenario_flow_scale_is_applied(capsys):
    args = ["map", "--engine-speed", "2600:2600:1", "--displacement", "50:50:1"]
    base = read_csv(run(capsys, *args)[1])
    less = read_csv(run(capsys, *args, "--scenario", SCENARIOS / "less_flow.toml")[1])
    assert less["pump_flow_l_per_min"][0] == pytest.approx(0.9 * base["pump_flow_l_per_min"][0], rel=1e-12)


def test_map_monte_carlo_bands(capsys):
    rc, out, err = run(capsys, "map", "--engine-speed", "1700:2600:450", "--displacement", "20:80:30", "--monte-carlo", "40")
    assert rc == 0, err
    m = read_csv(out)
    bands = ["fuel_rate_p5_kg_per_h", "fuel_rate_p50_kg_per_h", "fuel_rate_p95_kg_per_h"]
    assert list(m.columns) == README_MAP_COLUMNS + bands
    assert (m[bands[0]] <= m[bands[1]]).all() and (m[bands[1]] <= m[bands[2]]).all()


def test_map_set_speed(capsys):
    rc, out, err = run(capsys, "map", "--engine-speed", "2000:2600:300", "--displacement", "20:80:30", "--set-speed")
    assert rc == 0, err
    m = read_csv(out)
    assert list(m.columns) == ["set_engine_speed_rpm", *README_MAP_COLUMNS]
    assert list(m["set_engine_speed_rpm"]) == [2000.0] * 3 + [2300.0] * 3 + [2600.0] * 3
    assert (m["engine_speed_rpm"] < m["set_engine_speed_rpm"]).all()  # the governor droops under load


# --------------------------------------------------------------------------------------------------------------
# optimum, regression, compare, duty-cycle
# --------------------------------------------------------------------------------------------------------------

def test_optimum_json(capsys):
    rows = run_json(capsys, "optimum", "--travel-speed", "0.2:0.6:0.2", "--engine-speed", "1700:2600:10", "--json")
    assert [r["travel_speed_m_per_s"] for r in rows] == [0.2, 0.4, 0.6]
    assert list(rows[0]) == ["travel_speed_m_per_s", "engine_speed_rpm", "displacement_pct", "fuel_rate_kg_per_h",
                             "engine_power_kw", "sfc_g_per_kwh", "load_factor", "feasible", "at_search_limit", "extrapolated"]
    for r in rows:
        assert r["feasible"] is True
        assert 1700 <= r["engine_speed_rpm"] <= 2600 and r["engine_speed_rpm"] % 10 == 0
        # the optimum reaches the requested speed: V = 0.9 (N / 2600) x
        assert 0.9 * r["engine_speed_rpm"] / 2600 * r["displacement_pct"] / 100 == pytest.approx(r["travel_speed_m_per_s"],
                                                                                                 rel=1e-8)
        assert r["sfc_g_per_kwh"] == pytest.approx(1000 * r["fuel_rate_kg_per_h"] / r["engine_power_kw"], rel=1e-8)
    assert rows[0]["fuel_rate_kg_per_h"] < rows[1]["fuel_rate_kg_per_h"] < rows[2]["fuel_rate_kg_per_h"]


def test_optimum_is_the_lowest_fuel_point_of_the_map(capsys):
    rows = run_json(capsys, "optimum", "--travel-speed", "0.3:0.3:0.1", "--engine-speed", "1700:2600:100", "--json",
                    "--min-flow-l-per-min", "0")
    best = rows[0]
    # the same travel speed at every other engine speed of the search burns more
    for n in range(1700, 2601, 100):
        x_pct = 100 * 0.3 / (0.9 * n / 2600)
        m = read_csv(run(capsys, "map", "--engine-speed", f"{n}:{n}:1", "--displacement", f"{x_pct}:{x_pct}:1")[1])
        assert m["fuel_rate_kg_per_h"][0] >= best["fuel_rate_kg_per_h"] - 1e-8


def test_optimum_reads_each_file_once(tmp_path, capsys):
    """The minimum flow, the calibration and the envelope take the same tables: each file given is opened once,
    with or without a calibration file (of the same machine), and the optimum is the embedded data's."""
    field, machine, cal = tmp_path / "field.csv", tmp_path / "machine.toml", tmp_path / "cal.json"
    field.write_bytes((REPO / "data" / "field_tests.csv").read_bytes())
    machine.write_bytes((REPO / "data" / "machine_spec.toml").read_bytes())
    given = ["--field", field, "--machine", machine]
    assert run(capsys, "calibrate", *given, "--out", cal)[0] == 0
    watched, opened = {str(field), str(machine)}, []
    # an audit hook cannot be removed: emptied after the test, it matches nothing in the tests after it
    sys.addaudithook(lambda event, args: event == "open" and str(args[0]) in watched and opened.append(Path(args[0]).name))
    args = ["optimum", "--travel-speed", "0.2:0.4:0.2", "--json"]
    try:
        expected = run_json(capsys, *args)
        for calibration in ([], ["--calibration", cal]):
            opened.clear()
            assert run_json(capsys, *args, *given, *calibration) == expected
            assert sorted(opened) == ["field.csv", "machine.toml"], calibration
    finally:
        watched.clear()


def test_optimum_unreachable_speed_warns(capsys):
    rc, out, err = run(capsys, "optimum", "--travel-speed", "2.0:2.0:0.1", "--json")
    assert rc == 0
    assert json.loads(out)[0]["feasible"] is False
    assert err.strip() == "warning: no feasible operating point for travel speed(s) 2 m/s"


def test_optimum_set_speed_json(capsys):
    rows = run_json(capsys, "optimum", "--travel-speed", "0.3:0.3:0.1", "--engine-speed", "1700:2600:50", "--set-speed",
                    "--json")
    r = rows[0]
    assert 1700 <= r["set_engine_speed_rpm"] <= 2600
    assert r["engine_speed_rpm"] <= r["set_engine_speed_rpm"]


def test_regression_json(capsys):
    doc = run_json(capsys, "regression", "--engine-speed", "1700:2600:100", "--displacement", "10:90:10", "--json")
    assert set(doc) == {"coefficients", "models"}
    responses = ["engine_power_kw", "fuel_rate_kg_per_h", "sfc_g_per_kwh"]
    assert [m["response"] for m in doc["models"]] == responses
    for m in doc["models"]:
        assert m["n"] <= 10 * 9 and m["n"] > 3
        assert 0 < m["r2"] <= 1
        assert m["r"] == pytest.approx(math.sqrt(m["r2"]), rel=1e-8)
        assert m["adjusted_r2"] <= m["r2"]
    terms = [(c["response"], c["term"]) for c in doc["coefficients"]]
    assert terms == [(r, t) for r in responses for t in ("intercept", "engine_speed_rpm", "travel_speed_m_per_s")]
    coef = {(c["response"], c["term"]): c for c in doc["coefficients"]}
    assert coef[("fuel_rate_kg_per_h", "travel_speed_m_per_s")]["coefficient"] > 0  # faster burns more
    assert coef[("fuel_rate_kg_per_h", "engine_speed_rpm")]["coefficient"] > 0


def test_regression_text(capsys):
    rc, out, _ = run(capsys, "regression", "--engine-speed", "1700:2600:300", "--displacement", "10:90:40")
    assert rc == 0 and "adjusted_r2" in out and "standardised_beta" in out


def test_compare_two_scenario_files(capsys, tmp_path):
    rows = run_json(capsys, "compare", SCENARIOS / "baseline.toml", SCENARIOS / "less_flow.toml", "--travel-speed",
                    "0.2:0.4:0.2", "--engine-speed", "1700:2600:10", "--json")
    assert [(r["travel_speed_m_per_s"], r["scenario"]) for r in rows] == [
        (0.2, "baseline"), (0.2, "10 % less flow"), (0.4, "baseline"), (0.4, "10 % less flow")]
    for ref, less in (rows[0:2], rows[2:4]):
        assert ref["saving_l_per_ha"] == 0 and ref["saving_pct"] == 0
        assert less["saving_l_per_ha"] > 0
        assert less["saving_l_per_ha"] == pytest.approx(ref["fuel_l_per_ha"] - less["fuel_l_per_ha"], rel=1e-6)
        assert less["fuel_l_per_ha"] == pytest.approx(
            less["fuel_rate_kg_per_h"] / (0.835 * less["travel_speed_m_per_s"] * 1.24 * 0.75 * 0.36), rel=1e-8)
    out_path = tmp_path / "compare.csv"
    rc, out, _ = run(capsys, "compare", SCENARIOS / "baseline.toml", SCENARIOS / "less_flow.toml", "--travel-speed",
                     "0.2:0.4:0.2", "--engine-speed", "1700:2600:10", "--out", out_path)
    assert rc == 0 and out == ""
    table = pd.read_csv(out_path)
    assert len(table) == 4 and "displacement_pct" in table and "saving_pct" in table


def test_duty_cycle(capsys, tmp_path, cal):
    from collector_model.model.simulation import simulate_at_travel_speed

    seg = tmp_path / "segments.csv"
    seg.write_text("engine_speed_rpm,travel_speed_m_per_s,duration_s\n2000,0.3,600\n2600,0.45,1200\n", encoding="utf-8")
    doc = run_json(capsys, "duty-cycle", seg, "--json")
    assert doc["duration_s"] == 1800.0
    assert doc["distance_m"] == pytest.approx(0.3 * 600 + 0.45 * 1200)  # 720 m
    rates = simulate_at_travel_speed(np.array([2000.0, 2600.0]), np.array([0.3, 0.45]), cal).fuel_rate_kg_per_h
    assert doc["fuel_kg"] == pytest.approx(rates[0] * 600 / 3600 + rates[1] * 1200 / 3600, rel=1e-12)
    assert doc["fuel_l"] == pytest.approx(doc["fuel_kg"] / 0.835, rel=1e-12)
    assert doc["infeasible_time_s"] == 0.0
    rc, out, _ = run(capsys, "duty-cycle", seg)
    assert rc == 0 and "fuel_kg = " in out and "duration_s = 1800" in out


def test_duty_cycle_semicolon_decimal_comma(capsys, tmp_path):
    seg = tmp_path / "segments.csv"
    seg.write_text("engine_speed_rpm;travel_speed_m_per_s;duration_s\n2000;0,3;600\n", encoding="utf-8")
    doc = run_json(capsys, "duty-cycle", seg, "--json")
    assert doc["distance_m"] == pytest.approx(180.0)


# --------------------------------------------------------------------------------------------------------------
# Errors: one line on stderr, no traceback, exit status 2
# --------------------------------------------------------------------------------------------------------------

def _bad_field_csv(tmp):
    text = (REPO / "data" / "field_tests.csv").read_text(encoding="utf-8").replace("fuel_rate_kg_per_h", "fuel_flow_x", 1)
    path = tmp / "bad_field.csv"
    path.write_text(text, encoding="utf-8")
    return path


def _future_calibration(tmp, cal):
    doc = cal.to_dict()
    doc["schema_version"] = 99
    path = tmp / "future.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


def _bad_segments(tmp):
    path = tmp / "segments.csv"
    path.write_text("engine_speed_rpm,travel_speed_m_per_s,duration_s\n2000,0.3,600\n2600,0.45,-5\n", encoding="utf-8")
    return path


ERROR_CASES = {
    "missing field file": (lambda t, cal: ["validate", "--field", t / "nope.csv"],
                           r"error: file '[^']*nope\.csv': cannot read the file: No such file"),
    "missing calibration file": (lambda t, cal: ["validate", "--calibration", t / "nope.json"],
                                 r"error: file 'nope\.json': cannot read the file"),
    "missing segments file": (lambda t, cal: ["duty-cycle", t / "nope.csv"],
                              r"error: file '[^']*nope\.csv': cannot read the file"),
    "malformed range": (lambda t, cal: ["map", "--engine-speed", "1700:2600", "--displacement", "0:100:50"],
                        r"error: --engine-speed '1700:2600' is not START:STOP:STEP"),
    "reversed range": (lambda t, cal: ["optimum", "--travel-speed", "0.5:0.1:0.1"],
                       r"error: --travel-speed '0\.5:0\.1:0\.1' needs STOP >= START and STEP > 0"),
    "bad CSV column": (lambda t, cal: ["validate", "--field", _bad_field_csv(t)],
                       r"error: file 'bad_field\.csv': missing required column\(s\) fuel_rate_kg_per_h"),
    "scenario unknown key": (lambda t, cal: ["map", "--engine-speed", "1700:2600:450", "--displacement", "0:100:50",
                                        "--scenario", SCENARIOS / "unknown_key.toml"],
                             r"error: file 'unknown_key\.toml', column 'hydraulics\.flow_scal': unknown key"),
    "compare unknown key": (lambda t, cal: ["compare", SCENARIOS / "baseline.toml", SCENARIOS / "unknown_key.toml",
                                       "--travel-speed", "0.3:0.3:0.1"],
                            r"error: file 'unknown_key\.toml', column 'hydraulics\.flow_scal'"),
    "future calibration": (lambda t, cal: ["validate", "--calibration", _future_calibration(t, cal)],
                           r"error: file 'future\.json', column 'schema_version': schema version 99 is newer"),
    "negative segment duration": (lambda t, cal: ["duty-cycle", _bad_segments(t)],
                                  r"error: column 'duration_s', row 2: segment value is not a positive number"),
}


@pytest.mark.parametrize("case", list(ERROR_CASES))
def test_errors_print_one_line_and_exit_2(capsys, tmp_path, cal, case):
    build, pattern = ERROR_CASES[case]
    rc, out, err = run(capsys, *build(tmp_path, cal))
    assert rc == 2
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert re.match(pattern, lines[0]), lines[0]


def test_module_entry_error_exit_status(tmp_path):
    proc = module_run("validate", "--field", str(tmp_path / "nope.csv"))
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and re.match(r"error: file '[^']*nope\.csv': cannot read the file", lines[0]), proc.stderr


def test_map_png(tmp_path, capsys):
    import shutil

    if not (shutil.which("chromium") or os.path.exists("/usr/bin/chromium")):
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is needed for PNG export in CI")
        pytest.skip("no Chromium for PNG export")
    png = tmp_path / "map.png"
    code = main(["map", "--engine-speed", "1700:2700:100", "--displacement", "0:100:10", "--out",
                     str(tmp_path / "map.csv"), "--png", str(png), "--quantity", "sfc_g_per_kwh"])
    assert code == 0, capsys.readouterr().err
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_png_quantities_are_map_quantities():
    from collector_model import plots

    attributes = {spec[0] for spec in plots.MAP_QUANTITIES.values()}
    assert set(PNG_QUANTITIES) <= attributes


def test_csv_outputs_neutralise_formula_cells(tmp_path, capsys):
    field = pd.read_csv(REPO / "data" / "field_tests.csv")
    field["field"] = field["field"].replace({"A": "=cmd|' /C calc'!A0"})
    path = tmp_path / "inject.csv"
    field.to_csv(path, index=False)
    pairs = tmp_path / "pairs.csv"
    assert main(["validate", "--field", str(path), "--pairs", str(pairs)]) == 0
    capsys.readouterr()
    text = pairs.read_text()
    assert "'=cmd" in text and ",=cmd" not in text
    assert pd.read_csv(pairs)["measured_fuel_rate_kg_per_h"].dtype.kind == "f"


def test_map_png_figure_has_a_readable_title_and_provenance():
    from collector_model.cli.study_commands import map_png_figure
    from collector_model.identify.calibration import calibrate
    from collector_model.inputs import datasets
    from collector_model.model.simulation import Scenario
    from collector_model.studies import analysis
    from collector_model.workbench import reporting

    ds = datasets.default_datasets()
    cal = calibrate(ds).calibration
    result = analysis.simulate_map(np.linspace(1700, 2600, 5), np.linspace(0.1, 1.0, 4), cal)
    fig = map_png_figure(result, "sfc_g_per_kwh", Scenario(name="heavy soil"), None, ds.sources, cal)
    title = fig.layout.title.text
    assert title.startswith("Specific fuel consumption [g/kWh], scenario heavy soil")
    assert "sfc_g_per_kwh" not in title
    assert f"calibration {reporting.calibration_digest(cal)}" in title and "embedded default dataset" in title
    from_file = map_png_figure(result, "sfc_g_per_kwh", Scenario(), None, {}, cal, "saved/cal.json")
    assert "tables not given" in from_file.layout.title.text and "(from cal.json)" in from_file.layout.title.text


def test_a_command_reads_its_files_and_calibrates_once(monkeypatch, tmp_path, capsys):
    # optimum with a stall margin asks for the datasets and their calibration from several places (the minimum flow,
    # the droop of the jam runs, the envelope): the field file is read once, the calibration of its machine taking
    # the tables already read
    from collector_model.identify import calibration
    from collector_model.inputs import datasets

    field = tmp_path / "field.csv"
    field.write_bytes((Path(__file__).resolve().parent.parent / "data" / "field_tests.csv").read_bytes())
    reads, calibrations = [], []
    real_load, real_calibrate = datasets.LOADERS["field"], calibration.calibrate
    monkeypatch.setitem(datasets.LOADERS, "field", lambda src, *a, **k: reads.append(src) or real_load(src, *a, **k))
    monkeypatch.setattr(calibration, "calibrate", lambda *a, **k: calibrations.append(1) or real_calibrate(*a, **k))
    assert main(["optimum", "--field", str(field), "--travel-speed", "0.3:0.4:0.1", "--min-stall-margin-s", "0.5",
                 "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)) == 2
    assert calibrations == [1] and [str(r) for r in reads].count(str(field)) == 1

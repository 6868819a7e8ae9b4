"""Studies relative to the machine in use: example scenarios, design bounds, the Maps page's minimum conveyor flow
and the optimum's, on the SYNTHETIC second example machine (36 kW at 2800 rpm, 1.2 m/s, 1.5 m)."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from collector_model.cli.main import main
from collector_model.identify.calibration import calibrate
from collector_model.inputs.work_profile import read_work_profile
from collector_model.model.hydraulics import pump_flow
from collector_model.model.simulation import Scenario, simulate
from collector_model.studies import analysis
from collector_model.studies.design import DesignProblem, design_variable
from collector_model.studies.limits import OperatingLimits, allowed_points
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import reporting as R
from collector_model.workbench import study_workbench as SW
from collector_model.workbench.staging import Upload, read_set

EXAMPLE = Path(__file__).resolve().parent.parent / "data" / "examples" / "second_machine"
FILES = {"machine": "machine_spec.toml", "field": "field_tests.csv", "hydraulic": "hydraulic_tests.csv",
         "no_load": "no_load_fuel.csv", "full_load": "engine_full_load.csv", "hst_reference": "hst_reference_efficiency.csv"}


@pytest.fixture(scope="module")
def second():
    ds = read_set({k: Upload(k, name, (EXAMPLE / name).read_bytes()) for k, name in FILES.items()})
    return ds, calibrate(ds).calibration


def scenario(name):
    return next(s for s in SW.example_scenarios() if s.name.startswith(name))


def test_example_scenarios_are_relative_to_the_machine(second):
    ds, cal = second
    assert cal.max_travel_speed_m_per_s == pytest.approx(1.2) and cal.sprocket_torque_nm > 850
    faster, heavy, variable = scenario("faster final ratio"), scenario("heavy soil"), scenario("variable pump")
    assert faster.max_travel_speed(cal) == pytest.approx(1.1 * 1.2, rel=1e-12)
    assert heavy.sprocket_torque(cal) == pytest.approx(1.2 * cal.sprocket_torque_nm, rel=1e-12)
    # 80 % of the fixed pump at 2800 rpm: displacement x pump speed x volumetric efficiency
    fixed = 19.0 * 1.0 * 2800.0 * cal.pump_volumetric_efficiency / 1000
    assert variable.for_machine(cal).variable_flow_l_per_min == pytest.approx(0.8 * fixed, rel=1e-12)
    assert variable.for_machine(cal).variable_flow_l_per_min > DW.default_min_flow(ds)  # the conveyors' flow met
    # the same files on the study's machine: the study's own values
    study = calibrate().calibration
    assert faster.max_travel_speed(study) == pytest.approx(0.99) and heavy.sprocket_torque(study) == pytest.approx(
        1.2 * study.sprocket_torque_nm)
    # the scale acts on the simulation: twice the torque, twice the driving power
    one, two = (simulate(2500.0, 0.5, cal, Scenario(sprocket_torque_scale=k)).driving_power_kw for k in (1.0, 2.0))
    assert two == pytest.approx(2 * one, rel=1e-12)
    # a variable pump without a share takes the specification's flow, then the default share
    spec = replace(cal, machine=replace(cal.machine, variable_pump_flow_l_per_min=40.0))
    assert Scenario(pump="variable").for_machine(spec).variable_flow_l_per_min == 40.0
    assert Scenario(pump="variable", variable_flow_share=0.5).for_machine(spec).variable_flow_l_per_min == pytest.approx(
        0.5 * fixed)


def test_design_bounds_are_around_the_machine_and_within_its_limits(second):
    ds, cal = second
    min_flow = DW.default_min_flow(ds)
    assert min_flow == pytest.approx(float(ds.field["pump_flow_l_per_min"].min())) and min_flow > 30
    lo, hi = DW.default_bounds("driving.max_travel_speed_m_per_s", cal, min_flow, 0.5)
    assert lo < 1.2 < hi and (lo, hi) == pytest.approx((0.84, 1.56))
    # a profile faster than 0.7 x the machine's top speed raises the lower bound so that it stays reachable
    lo, _ = DW.default_bounds("driving.max_travel_speed_m_per_s", cal, min_flow, 1.0)
    assert lo == pytest.approx(1.0)
    lo, hi = DW.default_bounds("hydraulics.flow_l_per_min", cal, min_flow)
    assert lo == pytest.approx(min_flow) and hi == pytest.approx(19 * 2800 * cal.pump_volumetric_efficiency / 1000)
    lo, hi = DW.default_bounds("hydraulics.flow_scale", cal, min_flow)
    assert lo == pytest.approx(min_flow / (19 * 2800 * cal.pump_volumetric_efficiency / 1000)) and hi == 1.2
    # the study's machine keeps its own (a lower bound of 0.6 of its flow, below its 17.6 L/min fields)
    study = calibrate().calibration
    assert DW.default_bounds("hydraulics.flow_scale", study) == (0.6, 1.2)
    # the study's field tests with another machine give no minimum flow
    borrowed = read_set({"machine": Upload("machine", "m.toml", (EXAMPLE / "machine_spec.toml").read_bytes())})
    assert DW.default_min_flow(borrowed) == 0.0


def test_a_baseline_that_breaks_the_limits_states_no_saving(second):
    ds, cal = second
    profile = read_work_profile()
    # the conveyors need 60 L/min: a fixed pump reaching it only near 1.2 x its flow; the baseline (1 x) fails
    problem = DesignProblem(Scenario(), (design_variable("hydraulics.flow_scale", 1.0, 1.5),), profile, cal,
                            OperatingLimits(55.0, 1.0))
    from collector_model.studies.design import optimise_design
    result = optimise_design(problem, popsize=4, maxiter=4)
    assert not result.baseline.feasible and result.best.feasible
    assert result.saving_pct is None and DW.saving_delta(result) is None
    text = result.to_toml("profile.csv")
    assert "nan" not in text.lower() and "the baseline breaks the limits" in text
    assert result.to_dict()["baseline_fuel_l_per_ha"] is None


def test_maps_minimum_conveyor_flow_is_applied_to_the_optima(second):
    ds, cal = second
    min_flow = DW.default_min_flow(ds)
    free = AW.compute_maps(cal, AW.MapRequest(resolution=21))
    held = AW.compute_maps(cal, AW.MapRequest(resolution=21, min_flow_l_per_min=min_flow))

    def flow(table):  # the fixed pump's flow at the optimum's engine speed [L/min]
        return pump_flow(table["engine_speed_rpm"].to_numpy(float), cal.pump_displacement_cc_per_rev,
                         cal.pump_speed_ratio, cal.pump_volumetric_efficiency)

    ok = held.optimal_full["feasible"].to_numpy()
    assert np.nanmin(flow(free.optimal_full)) < min_flow  # 33.6 L/min at 1900 rpm
    assert ok.any() and (flow(held.optimal_full)[ok] >= min_flow * (1 - 1e-9)).all()
    named = R.optimal_at_speeds(cal, held.request.resolved(cal), [0.3, 0.6])
    full = named[named["system"] == "full system"]
    assert (flow(full) >= min_flow * (1 - 1e-9)).all()
    driving = named[named["system"] == "driving only"]
    assert driving["feasible"].all()  # the driving unit alone has no conveyors to feed
    with pytest.raises(Exception, match="minimum working flow"):
        AW.MapRequest(min_flow_l_per_min=-1.0)


def test_optimum_command_keeps_the_field_flow_by_default(second, tmp_path, capsys):
    ds, cal = second
    cal.save(tmp_path / "c.json")
    args = ["optimum", "--travel-speed", "0.3:0.3:0.1", "--json", "--calibration", str(tmp_path / "c.json"),
            "--field", str(EXAMPLE / FILES["field"])]
    assert main(args) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert main([*args, "--min-flow-l-per-min", "0"]) == 0
    (free,) = json.loads(capsys.readouterr().out)
    q = lambda r: r["engine_speed_rpm"] * 19 * cal.pump_volumetric_efficiency / 1000  # noqa: E731
    assert q(row) >= DW.default_min_flow(ds) - 1e-9 > q(free)
    # a calibration of this machine with the study's field tests: no minimum flow, and a note says why
    assert main(args[:-2]) == 0
    assert "no minimum conveyor flow" in capsys.readouterr().err


def test_the_minimum_flow_alone_leaves_the_machines_top_speed_reachable(second):
    ds, cal = second
    request = AW.MapRequest(resolution=11, min_flow_l_per_min=DW.default_min_flow(ds))
    held = analysis.fuel_optimal_operation([1.0, 1.2], cal, None, limits=request.limits())
    free = analysis.fuel_optimal_operation([1.0, 1.2], cal)
    # 1.2 m/s is full displacement at the rated 2800 rpm, 19 cm3/rev x 2800 rpm x eta_v = 49.4 L/min > 38.3 L/min; a
    # relief event there would stall the engine, a risk the design optimiser's limits refuse but the flow alone does not
    assert held["feasible"].all() and held["engine_speed_rpm"].tolist() == free["engine_speed_rpm"].tolist()
    assert held["engine_speed_rpm"].iloc[1] == pytest.approx(2800.0)
    sim = simulate(2800.0, 1.0, cal)
    assert bool(sim.stall_risk) and allowed_points(sim, request.limits())
    assert not allowed_points(sim, OperatingLimits(DW.default_min_flow(ds)))  # relief events counted: refused


def test_named_travel_speeds_are_relative_to_the_machine(second, cal):
    # 2/9 to 6/9 of the top speed at the reference engine speed: 1.2 m/s here, 0.9 m/s on the study's machine
    assert AW.slider_ranges(second[1]).named_travel_speeds == (0.27, 0.4, 0.53, 0.67, 0.8)
    assert AW.slider_ranges(cal).named_travel_speeds == R.STUDY_TRAVEL_SPEEDS_M_PER_S

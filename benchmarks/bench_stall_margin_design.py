"""The design optimiser with a stall margin: a generation of designs whose jam runs are integrated together, against
the same designs one at a time, and a solve with the margin against one without.

Run: ``PYTHONPATH=. python benchmarks/bench_stall_margin_design.py``. Medians of repeats on the example work profile
with a heavy soil (1500 N m) and a 1 s margin; the baselines are measured in the same run.
"""


from timing import median_time  # noqa: E402  (benchmarks/timing.py)

from collector_model.identify.calibration import calibrate
from collector_model.inputs import datasets
from collector_model.inputs.work_profile import default_min_flow_l_per_min, read_work_profile
from collector_model.model import governor
from collector_model.model.simulation import Scenario
from collector_model.studies.design import DesignProblem, optimise_design, parse_vary
from collector_model.studies.limits import OperatingLimits

MARGIN_S = 1.0
VARY = "hydraulics.flow_scale=0.7:1.2"
POPULATION = 10  # designs of one generation (the optimiser's population with one variable)



if __name__ == "__main__":
    ds = datasets.default_datasets()
    report = calibrate(ds)
    droop = governor.fit_droop_to_tests(report.hydraulic_tests)
    profile = read_work_profile()
    base = Scenario(sprocket_torque_nm=1500.0)
    flow = default_min_flow_l_per_min(ds.field)
    margin = OperatingLimits(flow, 0.85, min_stall_margin_s=MARGIN_S)
    problem = DesignProblem(base, (parse_vary(VARY),), profile, report.calibration, margin, droop=droop)
    designs = [[0.7 + 0.5 * i / (POPULATION - 1)] for i in range(POPULATION)]
    t_many, _ = median_time(lambda: problem.fuel_per_hectare_many(designs), 3)
    t_one, _ = median_time(lambda: [problem.fuel_per_hectare(d) for d in designs], 3)
    print(f"{POPULATION} designs with a {MARGIN_S:g} s stall margin ({profile.travel_speed_m_per_s.size} profile speeds): "
          f"together {t_many:.2f} s, one at a time {t_one:.2f} s ({t_one / t_many:.1f} x)")
    plain = DesignProblem(base, (parse_vary(VARY),), profile, report.calibration, OperatingLimits(flow, 0.85))
    t_plain, r_plain = median_time(lambda: optimise_design(plain), 1)
    t_margin, r_margin = median_time(lambda: optimise_design(problem), 1)
    print(f"one-variable solve: without a margin {t_plain:.2f} s ({r_plain.n_evaluations} designs), with it "
          f"{t_margin:.2f} s ({r_margin.n_evaluations} designs, {r_margin.n_failed_stall_margin} failing it; "
          f"{r_margin.best.fuel_l_per_ha:.3f} against {r_plain.best.fuel_l_per_ha:.3f} L/ha)")

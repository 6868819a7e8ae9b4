"""Solve time of the design optimiser (target: a two-variable solve under 5 s).

Run: ``PYTHONPATH=. python benchmarks/bench_design.py``. Medians of repeats on the example work profile with the
default limits. Baselines measured in the same run: one design evaluated over the whole profile at once
(the optimiser's inner step), against the same profile evaluated one travel speed at a time.
"""


import numpy as np
from timing import median_time  # noqa: E402  (benchmarks/timing.py)

from collector_model.identify.calibration import calibrate
from collector_model.inputs import datasets
from collector_model.inputs.work_profile import default_min_flow_l_per_min, read_work_profile
from collector_model.model.simulation import Scenario
from collector_model.studies.analysis import fuel_optimal_operation
from collector_model.studies.design import DesignProblem, optimise_design, parse_vary
from collector_model.studies.limits import OperatingLimits

TARGET_S = 5.0
CASES = {
    1: ["driving.max_travel_speed_m_per_s=0.4:1.4"],
    2: ["driving.max_travel_speed_m_per_s=0.4:1.4", "hydraulics.flow_scale=0.6:1.2"],
    3: ["driving.max_travel_speed_m_per_s=0.4:1.4", "hydraulics.flow_scale=0.6:1.2", "driving.sprocket_torque_nm=600:800"],
}



if __name__ == "__main__":
    ds = datasets.default_datasets()
    cal = calibrate(ds).calibration
    profile = read_work_profile()
    limits = OperatingLimits(default_min_flow_l_per_min(ds.field), 0.85)
    problem = DesignProblem(Scenario(), tuple(parse_vary(v) for v in CASES[2]), profile, cal, limits)
    values = problem.base_values()
    t_eval, _ = median_time(lambda: problem.objective(values), 50)
    loop = lambda: [fuel_optimal_operation(np.array([v]), cal, Scenario(), limits=limits)  # noqa: E731
                    for v in profile.travel_speed_m_per_s]
    t_loop, _ = median_time(loop, 20)
    print(f"one design over the profile ({profile.travel_speed_m_per_s.size} speeds x 901 engine speeds): "
          f"{t_eval * 1e3:.2f} ms; one speed at a time: {t_loop * 1e3:.2f} ms ({t_loop / t_eval:.1f} x)")
    for k, vary in CASES.items():
        p = DesignProblem(Scenario(), tuple(parse_vary(v) for v in vary), profile, cal, limits)
        t, result = median_time(lambda p=p: optimise_design(p), 3)
        verdict = "" if k != 2 else f"  target < {TARGET_S:.0f} s  {'PASS' if t < TARGET_S else 'FAIL'}"
        print(f"{k} variable(s): solve median {t:.2f} s, {result.n_evaluations} designs evaluated "
              f"({t / result.n_evaluations * 1e3:.2f} ms each, {t / t_eval:.0f} x one evaluation), "
              f"{result.best.fuel_l_per_ha:.3f} L/ha, saving {result.saving_pct:.2f} %{verdict}")

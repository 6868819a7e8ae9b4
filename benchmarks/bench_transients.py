"""Dynamic model: 1,000 five-second stone-jam runs at 1 ms steps, and a one-hour 300 Hz log replay (target: the
vectorised scheme at least 100 times faster per run than solve_ivp one run at a time).

Run: ``PYTHONPATH=. python benchmarks/bench_transients.py [--runs N] [--repeats R] [--ivp-runs K] [--replay-s S]``.

* jam runs: ``N`` lever settings (1,000 by default) with a 1 s jam, integrated at once by the fixed-step RK4
  scheme at 1 ms (median of ``R`` repeats); baseline in the same run: ``K`` of them with ``solve_ivp`` (RK45) one
  at a time at rtol = atol = 1e-8, the tolerance at which the tests hold both to agree (median per run); the ratio
  is per run. For information, solve_ivp at rtol 1e-6 too, with both errors against the rtol 1e-8 runs (at 1e-6
  it is less accurate than the 1 ms scheme).
* log replay: an hour of 300 Hz pressure and torque replayed by segments side by side; baseline: ``solve_ivp`` at
  the same tolerance on its first ``S`` seconds, scaled to the hour (it runs at a rate proportional to the
  replayed time).
Both agree: the largest engine-speed difference over the baseline runs is printed. CPU times of this process
(``time.process_time``), so that other processes on a shared machine weigh less.
"""

import argparse
import statistics
import time

import numpy as np

from collector_model.identify.calibration import calibrate
from collector_model.model import governor
from collector_model.model.dynamics import powertrain
from collector_model.model.integration import replay_series, simulate_transient, simulate_transient_ivp
from collector_model.model.transient_inputs import Event, LoadProgram, LoggedSeries

TARGET_RATIO = 100.0
#: solve_ivp's tolerance (relative and absolute) in the test that holds both integrations to agree.
BASELINE_RTOL = 1e-8


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3, help="repeats of the vectorised runs (median)")
    ap.add_argument("--ivp-runs", type=int, default=5)
    ap.add_argument("--replay-s", type=float, default=10.0, help="seconds of the log solve_ivp replays")
    args = ap.parse_args()

    report = calibrate()
    train = powertrain(report.calibration, governor.fit_droop_to_tests(report.hydraulic_tests))
    levers = np.linspace(1800.0, 2600.0, args.runs)
    jam = (Event("jam", 1.0, 1.0),)

    vec = []
    for _ in range(args.repeats):
        t0 = time.process_time()
        many = simulate_transient(train, LoadProgram(levers, 0.3, events=jam), 5.0, 1e-3, record_step_s=0.01)
        vec.append(time.process_time() - t0)
    vec_s = statistics.median(vec)
    per_vec = vec_s / args.runs

    times = {BASELINE_RTOL: [], 1e-6: []}
    err_vec, err_ivp = [], []
    for i in np.linspace(0, args.runs - 1, args.ivp_runs).astype(int):
        runs = {}
        for rtol in times:
            t0 = time.process_time()
            runs[rtol] = simulate_transient_ivp(train, LoadProgram(float(levers[i]), 0.3, events=jam), 5.0, 0.01,
                                                rtol=rtol, atol=rtol)
            times[rtol].append(time.process_time() - t0)
        ref = runs[BASELINE_RTOL].engine_speed_rpm
        err_vec.append(float(np.max(np.abs(many.engine_speed_rpm[:, i] - ref))))
        err_ivp.append(float(np.max(np.abs(runs[1e-6].engine_speed_rpm - ref))))
    per = {rtol: statistics.median(v) for rtol, v in times.items()}
    ratio = per[BASELINE_RTOL] / per_vec
    print(f"jam runs: {args.runs} x 5 s at 1 ms, vectorised {vec_s:.2f} s (median of {args.repeats}; "
          f"{per_vec * 1e3:.2f} ms/run, largest speed difference to solve_ivp {max(err_vec):.1e} rpm); solve_ivp "
          f"rtol {BASELINE_RTOL:g} {per[BASELINE_RTOL] * 1e3:.1f} ms/run (median of {args.ivp_runs}); ratio per run "
          f"{ratio:.0f}x (target >= {TARGET_RATIO:.0f}x: {'met' if ratio >= TARGET_RATIO else 'NOT met'})")
    print(f"  for information: solve_ivp rtol 1e-6 {per[1e-6] * 1e3:.1f} ms/run, speed error {max(err_ivp):.1e} rpm "
          f"against rtol {BASELINE_RTOL:g}; ratio {per[1e-6] / per_vec:.0f}x")

    fs, hour = 300.0, 3600.0
    t = np.arange(0.0, hour, 1.0 / fs)
    rng = np.random.default_rng(0)
    p = 146.0 + 3.0 * np.sin(0.7 * t) + rng.normal(0.0, 1.25, t.size) + np.where((t % 37.0) < 0.6, 74.0, 0.0)
    tq = 709.0 + 40.0 * np.sin(0.2 * t) + rng.normal(0.0, 8.0, t.size)
    series = LoggedSeries(t, pump_pressure_bar=p, sprocket_torque_nm=tq, displacement_ratio=np.full(t.size, 0.3))
    t0 = time.process_time()
    replayed = replay_series(train, series, 2300.0, record_step_s=0.1)
    replay_s = time.process_time() - t0
    n = int(args.replay_s * fs)
    short = LoggedSeries(t[:n], pump_pressure_bar=p[:n], sprocket_torque_nm=tq[:n])
    t0 = time.process_time()
    base = simulate_transient_ivp(train, LoadProgram(2300.0, 0.3, series=short), t[n - 1], 0.1, rtol=BASELINE_RTOL,
                                  atol=BASELINE_RTOL)
    ivp_s = (time.process_time() - t0) * hour / args.replay_s
    diff = float(np.max(np.abs(base.engine_speed_rpm - replayed.engine_speed_rpm[:base.time_s.size])))
    print(f"log replay: 1 h at 300 Hz in {replay_s:.1f} s; solve_ivp {ivp_s:.0f} s for the hour (scaled from "
          f"{args.replay_s:g} s); ratio {ivp_s / replay_s:.0f}x; largest speed difference {diff:.2e} rpm")


if __name__ == "__main__":
    main()

"""Benchmark: the vectorised engine-speed x displacement map against a scalar per-point loop.

Run with ``PYTHONPATH=. python benchmarks/bench_map.py``. Prints the median time of
``collector_model.studies.analysis.simulate_map`` on 1001 x 1001 and 201 x 201 grids, of ``calibrate()`` on
the embedded default dataset (from its files, against reading the same files with ``pandas.read_csv`` and
fitting the tables already read, measured in the same run), and two plain Python baselines of the same model (``math`` only, built
from the calibration's parameters), each checked against the vectorised result first:

* the naive scalar loop, every quantity evaluated afresh at each point (both interpolated curves
  included), on a random sample of the grid's points;
* the best plain-Python loop, with the terms that depend on one axis only computed once per row or
  column (``hoisted_map``), over the whole grid: the fair baseline.

Targets: 1001 x 1001 map <= 30 ms, >= 300 x faster per point than the naive scalar loop, calibrate from files <= 20 ms.
"""

from __future__ import annotations

import bisect
import math
import random
import resource
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from collector_model.identify.calibration import calibrate  # noqa: E402
from collector_model.inputs import columns, datasets, units  # noqa: E402
from collector_model.inputs.datasets import DATASET_TYPES, default_datasets  # noqa: E402
from collector_model.inputs.spec import DATA_DIR  # noqa: E402
from collector_model.model import simulation  # noqa: E402
from collector_model.studies.analysis import simulate_map  # noqa: E402

MAP_TARGET_S = 0.030
SPEED_RATIO_TARGET = 300.0
CALIBRATE_TARGET_S = 0.020


class ScalarPchip:
    """Monotone piecewise cubic Hermite interpolation (Fritsch-Carlson, as scipy's PchipInterpolator), NaN outside."""

    def __init__(self, xs, ys):
        self.xs, self.ys = [float(v) for v in xs], [float(v) for v in ys]
        h = [b - a for a, b in zip(self.xs, self.xs[1:], strict=False)]
        m = [(y1 - y0) / hk for y0, y1, hk in zip(self.ys, self.ys[1:], h, strict=False)]
        if len(self.xs) == 2:
            d = [m[0], m[0]]
        else:
            d = [0.0] * len(self.xs)
            for k in range(1, len(self.xs) - 1):
                if m[k - 1] == 0 or m[k] == 0 or math.copysign(1, m[k - 1]) != math.copysign(1, m[k]):
                    continue
                w1, w2 = 2 * h[k] + h[k - 1], h[k] + 2 * h[k - 1]
                d[k] = 1.0 / ((w1 / m[k - 1] + w2 / m[k]) / (w1 + w2))
            d[0] = self._edge(h[0], h[1], m[0], m[1])
            d[-1] = self._edge(h[-1], h[-2], m[-1], m[-2])
        # power-basis coefficients of each interval, t = x - x_k: ((c0 t + c1) t + c2) t + c3
        self.coeffs = [((d[k] + d[k + 1] - 2 * m[k]) / h[k] ** 2, (3 * m[k] - 2 * d[k] - d[k + 1]) / h[k], d[k], self.ys[k])
                       for k in range(len(h))]

    @staticmethod
    def _edge(h0, h1, m0, m1):
        d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        sign = lambda v: (v > 0) - (v < 0)  # noqa: E731
        if sign(d) != sign(m0):
            return 0.0
        if sign(m0) != sign(m1) and abs(d) > 3 * abs(m0):
            return 3 * m0
        return d

    def __call__(self, x):
        if not self.xs[0] <= x <= self.xs[-1]:
            return math.nan
        k = min(max(bisect.bisect_right(self.xs, x) - 1, 0), len(self.coeffs) - 1)
        c0, c1, c2, c3 = self.coeffs[k]
        t = x - self.xs[k]
        return ((c0 * t + c1) * t + c2) * t + c3


class ScalarModel:
    """The collector model at one operating point, in plain Python, from a calibration's parameters."""

    #: The quantities :meth:`point` returns, in order (fields of SimulationResult).
    NAMES = ("travel_speed_m_per_s", "sprocket_speed_rpm", "pump_flow_l_per_min", "hydraulic_power_kw", "driving_power_kw",
             "hydraulic_input_power_kw", "driving_input_power_kw", "engine_power_kw", "full_load_power_kw",
             "fuel_rate_kg_per_h", "sfc_g_per_kwh", "load_factor", "hydraulic_share", "hst_efficiency", "load_reserve_kw",
             "relief_engine_power_kw", "stall_risk", "infeasible_reason")

    def __init__(self, cal):
        w = cal.willans
        self.a0, self.a1 = w.no_load.intercept_kg_per_h, w.no_load.slope_kg_per_h_per_krpm
        self.b = list(w.slope_coeffs_kg_per_kwh)
        self.torque_curve = ScalarPchip(cal.full_load.engine_speed_rpm, cal.full_load.torque_nm)
        self.n_lo, self.n_hi = cal.full_load.engine_speed_rpm[0], cal.full_load.engine_speed_rpm[-1]
        self.hst_curve = ScalarPchip(cal.hst.displacement_ratio, cal.hst.reference_efficiency)
        self.hst_factor = cal.hst.correction_factor
        self.x_lo, self.x_hi = cal.hst.displacement_ratio[0], cal.hst.displacement_ratio[-1]
        self.pump_cc, self.pump_ratio, self.eta_v = cal.pump_displacement_cc_per_rev, cal.pump_speed_ratio, \
            cal.pump_volumetric_efficiency
        self.eta_h, self.pressure, self.torque = cal.hydraulic_efficiency, cal.pump_pressure_bar, cal.sprocket_torque_nm
        self.v_max, self.n_ref = cal.max_travel_speed_m_per_s, cal.reference_engine_speed_rpm
        self.sprocket_d_m = cal.sprocket_pitch_diameter_mm / 1000
        self.relief_bar = simulation.Scenario().for_machine(cal).relief_pressure_bar

    def point(self, n, x):
        """Every quantity of :class:`SimulationResult` (baseline scenario) at engine speed n [rpm], displacement x."""
        v = x * (self.v_max * n / self.n_ref)
        n_d = 60.0 * v / (math.pi * self.sprocket_d_m)
        p_d = 2 * math.pi * self.torque * n_d / 60000.0
        eta_d = self.hst_factor * self.hst_curve(min(max(x, self.x_lo), self.x_hi))
        p_d_in = p_d / eta_d
        q = self.eta_v * (self.pump_cc * n * self.pump_ratio / 1000.0)
        p_h = self.pressure * q / 600.0
        p_h_in = p_h / self.eta_h
        p_e = p_h_in + p_d_in
        k = n / 1000.0
        fuel = self.a0 + self.a1 * k + (self.b[0] + k * (self.b[1] + k * self.b[2])) * p_e
        p_full = 2 * math.pi * self.torque_curve(n) * n / 60000.0
        sfc = 1000.0 * fuel / p_e if p_e > simulation.MIN_OUTPUT_POWER_KW else math.nan
        share = p_h_in / p_e if p_e > simulation.MIN_OUTPUT_POWER_KW else math.nan
        lf = p_e / p_full
        p_relief = self.relief_bar * q / 600.0 / self.eta_h + p_d_in
        reason = self.reason(n, x, p_e, lf)
        return (v, n_d, q, p_h, p_d, p_h_in, p_d_in, p_e, p_full, fuel, sfc, lf, share, eta_d, p_full - p_e, p_relief,
                p_relief > p_full, reason)

    def reason(self, n, x, p_e, lf):
        """Infeasibility code, later checks of simulate taking precedence."""
        if not self.n_lo <= n <= self.n_hi:
            return simulation.OUTSIDE_SPEED_RANGE
        if x < max(0.0, self.x_lo) or x > min(1.0, self.x_hi):
            return simulation.OUTSIDE_DISPLACEMENT_RANGE
        if lf > 1:
            return simulation.OVER_FULL_LOAD
        if not p_e > simulation.MIN_OUTPUT_POWER_KW:
            return simulation.NO_OUTPUT_POWER
        return simulation.FEASIBLE

    def core(self, n, x):
        """What a map shows, as :func:`simulate_map` computes it eagerly: engine power, fuel, load factor, reason."""
        eta_d = self.hst_factor * self.hst_curve(min(max(x, self.x_lo), self.x_hi))
        p_d_in = 2 * math.pi * self.torque * (60.0 * x * (self.v_max * n / self.n_ref) / (math.pi * self.sprocket_d_m)) \
            / 60000.0 / eta_d
        p_e = self.pressure * self.eta_v * (self.pump_cc * n * self.pump_ratio / 1000.0) / 600.0 / self.eta_h + p_d_in
        k = n / 1000.0
        fuel = self.a0 + self.a1 * k + (self.b[0] + k * (self.b[1] + k * self.b[2])) * p_e
        lf = p_e / (2 * math.pi * self.torque_curve(n) * n / 60000.0)
        reason = self.reason(n, x, p_e, lf)
        return p_e, fuel, lf, reason


def hoisted_map(model, speeds, ratios):
    """Fuel rate and feasibility over the grid in plain Python, written as carefully as a scalar loop can be.

    Everything that depends on one axis only is computed once per engine speed (pump flow and
    hydraulic input power, Willans intercept and slope, full-load power, speed range) or once per
    displacement (HST efficiency and its range); the inner loop does only what depends on both.
    """
    m = model
    per_x = [(x, m.hst_factor * m.hst_curve(min(max(x, m.x_lo), m.x_hi)), max(0.0, m.x_lo) <= x <= min(1.0, m.x_hi))
             for x in ratios]
    drive_per_rpm = 2 * math.pi * m.torque * 60.0 * (m.v_max / m.n_ref) / (math.pi * m.sprocket_d_m) / 60000.0
    p_min = simulation.MIN_OUTPUT_POWER_KW
    fuel, feasible = [], []
    for n in speeds:
        k = n / 1000.0
        p_h_in = m.pressure * m.eta_v * (m.pump_cc * n * m.pump_ratio / 1000.0) / 600.0 / m.eta_h
        q_a, slope = m.a0 + m.a1 * k, m.b[0] + k * (m.b[1] + k * m.b[2])
        p_full = 2 * math.pi * m.torque_curve(n) * n / 60000.0
        drive, n_ok = drive_per_rpm * n, m.n_lo <= n <= m.n_hi
        row_fuel, row_ok = [], []
        for x, eta_d, x_ok in per_x:
            p_e = p_h_in + drive * x / eta_d
            row_fuel.append(q_a + slope * p_e)
            row_ok.append(n_ok and x_ok and p_e / p_full <= 1 and p_e > p_min)
        fuel.append(row_fuel)
        feasible.append(row_ok)
    return fuel, feasible


def check_hoisted(fuel, feasible, result):
    """The hoisted loop's output against the vectorised map on the whole grid; largest relative difference."""
    fuel, feasible = np.array(fuel), np.array(feasible)
    if not np.array_equal(feasible, result.feasible):
        raise AssertionError(f"hoisted loop feasibility differs at {np.count_nonzero(feasible != result.feasible)} points")
    ref = result.fuel_rate_kg_per_h[feasible]
    worst = float(np.max(np.abs(fuel[feasible] - ref) / np.abs(ref)))
    if worst > 1e-12:
        raise AssertionError(f"hoisted loop and vectorised fuel rate differ by {worst:.2e} (relative)")
    return worst


def cpu_split(fn, repeats):
    """Per-call user and system CPU time [s] and minor page faults (system time is mostly first-touch of new memory)."""
    fn()
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    for _ in range(repeats):
        fn()
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    return ((r1.ru_utime - r0.ru_utime) / repeats, (r1.ru_stime - r0.ru_stime) / repeats,
            (r1.ru_minflt - r0.ru_minflt) / repeats)


def output_memory_floor(shape, count):
    """Time to produce ``count`` fresh float64 arrays of ``shape`` with one multiply each: a lower bound for any
    vectorised implementation returning that many full-size outputs."""
    a = np.ones(shape)
    return lambda: [a * 1.5 for _ in range(count)]


def median_time(fn, repeats):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times)


def check_agreement(model, result, rows, cols, speeds, ratios):
    """Largest relative difference between the scalar and vectorised results over the sampled points."""
    worst = 0.0
    for i, j in zip(rows, cols, strict=True):
        ref = model.point(float(speeds[i]), float(ratios[j]))
        for name, value in zip(model.NAMES, ref, strict=True):
            got = getattr(result, name)[i, j]
            if name in ("infeasible_reason", "stall_risk"):
                if got != value:
                    raise AssertionError(f"{name} differs at N={speeds[i]}, x={ratios[j]}: {got} vs {value}")
                continue
            if math.isnan(value) or math.isnan(got):
                if not (math.isnan(value) and math.isnan(got)):
                    raise AssertionError(f"{name} NaN mismatch at N={speeds[i]}, x={ratios[j]}: {got} vs {value}")
                continue
            worst = max(worst, abs(got - value) / max(abs(value), 1e-300))
    if worst > 1e-9:
        raise AssertionError(f"scalar and vectorised results differ by {worst:.2e} (relative)")
    return worst


def clear_header_caches():
    """Forget every memoised header key, unit and quantity, as a fresh process starts."""
    for module in (columns, units, datasets):
        for value in vars(module).values():
            if hasattr(value, "cache_clear"):
                value.cache_clear()


def calibrate_from_files():
    """``calibrate()`` from the embedded files against its baseline: the same files read by pandas and the tables
    already read fitted (what calibration from files cannot go below)."""
    paths = [DATA_DIR / t.default_file for t in DATASET_TYPES.values()]
    tables = default_datasets()
    read_median, _ = median_time(lambda: [pd.read_csv(p) for p in paths], 31)
    fit_median, _ = median_time(lambda: calibrate(tables), 31)
    cal_median, cal_min = median_time(calibrate, 31)
    cold_median, _ = median_time(lambda: (clear_header_caches(), calibrate()), 11)
    floor = read_median + fit_median
    print(f"calibrate() from the embedded files median {cal_median * 1e3:7.2f} ms  (min {cal_min * 1e3:.2f})  "
          f"target <= {CALIBRATE_TARGET_S * 1e3:.0f} ms  {'PASS' if cal_median <= CALIBRATE_TARGET_S else 'FAIL'}")
    print(f"  baseline: pandas.read_csv of the {len(paths)} files {read_median * 1e3:.2f} ms + fit of the tables read "
          f"{fit_median * 1e3:.2f} ms = {floor * 1e3:.2f} ms; ratio {cal_median / floor:.2f} x")
    print(f"  header caches cleared before each call (a fresh process) median {cold_median * 1e3:.2f} ms  "
          f"ratio {cold_median / floor:.2f} x the baseline")


def main(sample_size=20_000):
    print(f"numpy {np.__version__}, Python {sys.version.split()[0]}")
    calibrate_from_files()
    cal = calibrate().calibration

    speeds = np.linspace(1700.0, 2700.0, 1001)
    ratios = np.linspace(0.0, 1.0, 1001)

    def map_as_shown():
        r = simulate_map(speeds, ratios, cal)
        return r.fuel_rate_kg_per_h, r.feasible

    def map_everything():
        r = simulate_map(speeds, ratios, cal)
        return [getattr(r, name) for name in simulation.QUANTITIES]

    big_median, big_min = median_time(map_as_shown, 15)
    all_median, all_min = median_time(map_everything, 7)
    small_speeds, small_ratios = np.linspace(1700.0, 2700.0, 201), np.linspace(0.0, 1.0, 201)
    small_median, small_min = median_time(lambda: simulate_map(small_speeds, small_ratios, cal).feasible, 51)

    big_user, big_sys, big_faults = cpu_split(map_as_shown, 10)
    result = simulate_map(speeds, ratios, cal)
    # outputs that are full-size float arrays once read (not broadcast views of one axis: those have a zero stride)
    full = [name for name in simulation.QUANTITIES
            if getattr(result, name).dtype == float and 0 not in getattr(result, name).strides]
    floor_median, _ = median_time(output_memory_floor(result.engine_power_kw.shape, len(full)), 15)
    rng = random.Random(0)
    rows = [rng.randrange(speeds.size) for _ in range(sample_size)]
    cols = [rng.randrange(ratios.size) for _ in range(sample_size)]
    model = ScalarModel(cal)
    worst = check_agreement(model, result, rows, cols, speeds, ratios)
    pairs = [(float(speeds[i]), float(ratios[j])) for i, j in zip(rows, cols, strict=True)]
    point, core = model.point, model.core

    def scalar_loop():
        for n, x in pairs:
            point(n, x)

    def scalar_core_loop():
        for n, x in pairs:
            core(n, x)

    loop_median, _ = median_time(scalar_loop, 5)
    core_median, _ = median_time(scalar_core_loop, 5)
    speed_list, ratio_list = [float(v) for v in speeds], [float(v) for v in ratios]
    hoisted_worst = check_hoisted(*hoisted_map(model, speed_list, ratio_list), result)
    hoisted_median, _ = median_time(lambda: hoisted_map(model, speed_list, ratio_list), 5)

    points = speeds.size * ratios.size
    vec_per_point, all_per_point = big_median / points, all_median / points
    core_per_point, scalar_per_point = core_median / sample_size, loop_median / sample_size
    ratio, ratio_all = core_per_point / vec_per_point, scalar_per_point / all_per_point
    hoisted_per_point = hoisted_median / points
    verdict = lambda ok: "PASS" if ok else "FAIL"  # noqa: E731
    print(f"simulate_map 201 x 201          median {small_median * 1e3:8.2f} ms  (min {small_min * 1e3:.2f})  "
          f"{small_median / small_speeds.size / small_ratios.size * 1e9:.1f} ns/point")
    print("simulate_map 1001 x 1001, fuel rate and feasibility (what a map shows)")
    print(f"                                median {big_median * 1e3:8.2f} ms  (min {big_min * 1e3:.2f})  "
          f"target <= {MAP_TARGET_S * 1e3:.0f} ms  {verdict(big_median <= MAP_TARGET_S)}")
    print(f"  CPU per call: user {big_user * 1e3:.1f} ms, system {big_sys * 1e3:.1f} ms, {big_faults:.0f} minor page faults")
    print(f"simulate_map 1001 x 1001, all {len(simulation.QUANTITIES)} quantities read")
    print(f"                                median {all_median * 1e3:8.2f} ms  (min {all_min * 1e3:.2f})")
    print(f"  floor: {len(full)} fresh float64 1001 x 1001 outputs (one multiply each) median {floor_median * 1e3:.2f} ms")
    print(f"scalar loop ({sample_size} sampled points; agree to {worst:.1e} relative, reasons identical)")
    print(f"  same quantities as the map    {core_per_point * 1e9:8.1f} ns/point vs vectorised {vec_per_point * 1e9:.1f} ns  "
          f"ratio {ratio:6.0f} x  target >= {SPEED_RATIO_TARGET:.0f} x  {verdict(ratio >= SPEED_RATIO_TARGET)}")
    print(f"  all quantities                {scalar_per_point * 1e9:8.1f} ns/point vs vectorised {all_per_point * 1e9:.1f} ns  "
          f"ratio {ratio_all:6.0f} x")
    print(f"best plain-Python loop, per-axis terms hoisted (whole 1001 x 1001 grid; fuel agrees to {hoisted_worst:.1e} "
          "relative, feasibility identical)")
    print(f"  fuel rate and feasibility     {hoisted_per_point * 1e9:8.1f} ns/point vs vectorised {vec_per_point * 1e9:.1f} ns  "
          f"ratio {hoisted_per_point / vec_per_point:6.0f} x")


if __name__ == "__main__":
    if sys.argv[1:] == ["--calibrate"]:
        calibrate_from_files()
    else:
        main()

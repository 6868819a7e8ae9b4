"""Mutation check: put plausible bugs into the code one at a time and see whether the tests notice.

Run from the checkout: ``python tools/mutate.py`` (all mutants, about 6 minutes on a busy 2-core machine) or
``python tools/mutate.py engine-tol-half guard-ignored`` (some). Not collected by pytest and not
part of CI: it edits source files in place, runs the tests that cover the mutated code
(``pytest -x -q``), and restores the original text afterwards (also on Ctrl-C). A mutant is
*killed* when one of those tests fails, *survived* when they pass (the unmutated code must pass
them first); the script exits 1 if any survived, could not run its tests, or its text was not
found (the code moved: update the mutant).

Every mutant is a single textual replacement that must match exactly once.

Result of the last run (all killed)::

    mutant                    file                    result
    engine-tol-half           fieldlogs/windows.py    killed
    engine-tol-double         fieldlogs/windows.py    killed
    travel-tol-x10            fieldlogs/windows.py    killed
    min-travel-ignored        fieldlogs/windows.py    killed
    guard-ignored             fieldlogs/windows.py    killed
    guard-end-off-by-one      fieldlogs/windows.py    killed
    settle-8-sigma            fieldlogs/windows.py    killed
    settle-start-off-by-one   fieldlogs/windows.py    killed
    settle-end-off-by-one     fieldlogs/windows.py    killed
    settle-mid-whole-window   fieldlogs/windows.py    killed
    run-end-off-by-one        fieldlogs/windows.py    killed
    run-start-off-by-one      fieldlogs/windows.py    killed
    persistence-strict        fieldlogs/windows.py    killed
    persistence-edge-runs     fieldlogs/windows.py    killed
    min-duration-half         fieldlogs/windows.py    killed
    min-duration-no-slack     fieldlogs/windows.py    killed
    short-log-boundary        fieldlogs/windows.py    killed
    gap-ignored               fieldlogs/windows.py    killed
    gap-guard-zero            fieldlogs/filters.py    killed
    window-std-ddof0          fieldlogs/summary.py    killed
    hydraulic-power-60        model/hydraulics.py     killed
    shaft-power-no-2pi        model/shaft.py          killed
    volumetric-eff-dropped    model/hydraulics.py     killed
    willans-sign              model/engine.py         killed
    fuel-density-litre        fieldlogs/filters.py    killed
    hampel-mean               fieldlogs/filters.py    killed
    load-factor-inverted      model/engine.py         killed
    sprocket-travel-no-pi     model/driving.py        killed
    fuel-per-ha-no-density    model/fieldwork.py      killed
    design-reach-at-reference studies/design.py       killed
    bootstrap-misses-last     identify/uncertainty.py killed
    hyd-test-flow-error-lost  identify/uncertainty.py killed

The model equations are mutated where the running code computes them (simulate's fuel through
``engine.fuel_rate``, a log's fuel rate through ``fuel_mass_rate``), so a surviving mutant is a test gap.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "collector_model"
WINDOW_TESTS = ("tests/test_steady_windows.py",)


@dataclass(frozen=True)
class Mutant:
    name: str
    file: str  # under collector_model/
    old: str
    new: str
    tests: tuple = WINDOW_TESTS


MUTANTS = (
    Mutant("engine-tol-half", "fieldlogs/windows.py", "<= 2 * s.engine_speed_tolerance_rpm",
           "<= s.engine_speed_tolerance_rpm"),
    Mutant("engine-tol-double", "fieldlogs/windows.py", "<= 2 * s.engine_speed_tolerance_rpm",
           "<= 4 * s.engine_speed_tolerance_rpm"),
    Mutant("travel-tol-x10", "fieldlogs/windows.py", "<= 2 * s.travel_speed_tolerance_m_per_s",
           "<= 20 * s.travel_speed_tolerance_m_per_s"),
    Mutant("min-travel-ignored", "fieldlogs/windows.py", ">= s.min_travel_speed_m_per_s", ">= 0"),
    Mutant("guard-ignored", "fieldlogs/windows.py", "a2, b2 = a2 + guard, b2 - guard", "a2, b2 = a2, b2"),
    Mutant("guard-end-off-by-one", "fieldlogs/windows.py", "a2, b2 = a2 + guard, b2 - guard",
           "a2, b2 = a2 + guard, b2 - guard + 1"),
    Mutant("settle-8-sigma", "fieldlogs/windows.py", "4.0 * float(np.std(x[mid]))", "8.0 * float(np.std(x[mid]))"),
    Mutant("settle-start-off-by-one", "fieldlogs/windows.py", "int(np.flatnonzero(first_half)[-1]) + 1",
           "int(np.flatnonzero(first_half)[-1])"),
    Mutant("settle-end-off-by-one", "fieldlogs/windows.py", "centre + int(np.argmax(second_half))",
           "centre + int(np.argmax(second_half)) + 1"),
    Mutant("settle-mid-whole-window", "fieldlogs/windows.py", "mid = slice(a + q, b - q) if b - a >= 8",
           "mid = slice(a, b) if b - a >= 8"),
    Mutant("run-end-off-by-one", "fieldlogs/windows.py", "np.add.at(marks, centres + h + 1, -1)",
           "np.add.at(marks, centres + h, -1)"),
    Mutant("run-start-off-by-one", "fieldlogs/windows.py", "np.add.at(marks, centres - h, 1)",
           "np.add.at(marks, centres - h + 1, 1)"),
    Mutant("persistence-strict", "fieldlogs/windows.py", "keep = (ends - starts >= min_len)",
           "keep = (ends - starts > min_len)"),
    Mutant("persistence-edge-runs", "fieldlogs/windows.py", "| (starts == 0) | (ends == mask.size)", ""),
    Mutant("min-duration-half", "fieldlogs/windows.py", "if span < s.min_duration_s - 0.5 / rate:",
           "if span < s.min_duration_s / 2 - 0.5 / rate:"),
    Mutant("min-duration-no-slack", "fieldlogs/windows.py", "if span < s.min_duration_s - 0.5 / rate:",
           "if span < s.min_duration_s + 0.5 / rate:"),
    Mutant("short-log-boundary", "fieldlogs/windows.py", "if n < size:", "if n <= size:"),
    Mutant("gap-ignored", "fieldlogs/windows.py", "ok &= (bad[hi] - bad[lo]) == 0", "pass"),
    Mutant("gap-guard-zero", "fieldlogs/filters.py", "guard = max(max(w_speed, w_travel, w_hampel) // 2, 1)",
           "guard = max(w_speed, w_travel, w_hampel) // 2"),
    Mutant("window-std-ddof0", "fieldlogs/summary.py", "x[i:j].std(ddof=1)", "x[i:j].std(ddof=0)"),
    Mutant("hydraulic-power-60", "model/hydraulics.py",
           "np.asarray(pump_flow_l_per_min, dtype=float) / 600.0", "np.asarray(pump_flow_l_per_min, dtype=float) / 60.0",
           ("tests/test_hydraulics.py",)),
    Mutant("shaft-power-no-2pi", "model/shaft.py", "return np.asarray(torque_nm, dtype=float) * RAD_PER_S_PER_RPM *",
           "return np.asarray(torque_nm, dtype=float) / 60.0 *", ("tests/test_driving.py",)),
    Mutant("volumetric-eff-dropped", "model/hydraulics.py",
           "return volumetric_efficiency * theoretical_pump_flow(", "return 1.0 * theoretical_pump_flow(",
           ("tests/test_hydraulics.py",)),
    Mutant("willans-sign", "model/engine.py",
           "+ willans_slope(engine_speed_rpm, line) * engine_power_kw",
           "- willans_slope(engine_speed_rpm, line) * engine_power_kw",
           ("tests/test_simulation.py",)),
    Mutant("fuel-density-litre", "fieldlogs/filters.py", "return net * 60.0 * fuel_density_kg_per_l", "return net * 60.0",
           ("tests/test_logs.py",)),
    Mutant("load-factor-inverted", "model/engine.py",
           "return np.asarray(engine_power_kw, dtype=float) / full_load_power_kw",
           "return full_load_power_kw / np.asarray(engine_power_kw, dtype=float)", ("tests/test_design_optimiser.py",)),
    Mutant("sprocket-travel-no-pi", "model/driving.py",
           "np.asarray(sprocket_speed_rpm, dtype=float) * np.pi * np.asarray(sprocket_pitch_diameter_mm)",
           "np.asarray(sprocket_speed_rpm, dtype=float) * np.asarray(sprocket_pitch_diameter_mm)", ("tests/test_logs.py",)),
    Mutant("fuel-per-ha-no-density", "model/fieldwork.py", "/ (fuel_density_kg_per_l * cap)", "/ cap",
           ("tests/test_design_optimiser.py",)),
    Mutant("design-reach-at-reference", "studies/design.py", "max_travel_speed(self.engine_speed_range_rpm[1], v_max",
           "max_travel_speed(self.calibration.reference_engine_speed_rpm, v_max", ("tests/test_design_optimiser.py",)),
    Mutant("bootstrap-misses-last", "identify/uncertainty.py", "rng.integers(0, nf, (d, nf))",
           "rng.integers(0, nf - 1, (d, nf))", ("tests/test_reproduction_independent.py",)),
    Mutant("hyd-test-flow-error-lost", "identify/uncertainty.py",
           "sensors.pressure_pct) * _uniform(\n        rng, (d, nh), sensors.hydraulic_flow_pct)", "sensors.pressure_pct)",
           ("tests/test_reproduction_independent.py",)),
    Mutant("hampel-mean", "fieldlogs/filters.py", "out = ndimage.median_filter(x, size=2 * h + 1, mode=\"nearest\")",
           "out = ndimage.uniform_filter1d(x, size=2 * h + 1, mode=\"nearest\")", ("tests/test_logs.py",)),
)


def run_tests(tests):
    """pytest's exit status: 0 all passed, 1 some failed, anything else an error (collection, usage)."""
    return subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "--no-cov", *tests],
                          cwd=ROOT, capture_output=True, text=True).returncode


def run_mutant(m):
    """'killed' (a test failed), 'survived', 'error' (the tests could not run) or 'not found' (text not there once)."""
    path = PKG / m.file
    original = path.read_text()
    if original.count(m.old) != 1:
        return "not found"
    try:
        path.write_text(original.replace(m.old, m.new))
        code = run_tests(m.tests)
    finally:
        path.write_text(original)
    return {0: "survived", 1: "killed"}.get(code, "error")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", help="mutants to run (default: all)")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTANTS if not args.names or m.name in args.names]
    if not chosen:
        ap.error(f"no such mutant; known: {', '.join(m.name for m in MUTANTS)}")
    suites = sorted({t for m in chosen for t in m.tests})
    if run_tests(suites) != 0:  # a mutant only counts as killed when the unmutated code passes
        sys.exit(f"the unmutated code fails {' '.join(suites)}; fix that first")
    print(f"{'mutant':<26}{'file':<24}result")
    results = []
    for m in chosen:
        results.append(run_mutant(m))
        print(f"{m.name:<26}{m.file:<24}{results[-1]}", flush=True)
    bad = [r for r in results if r != "killed"]
    print(f"{len(results) - len(bad)} of {len(results)} killed")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

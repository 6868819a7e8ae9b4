"""Wall time of ``python -m collector_model validate`` as the engineer waits for it (plain script; asserts nothing).

Each figure is a fresh interpreter, start to exit, median of a few repeats, against two baselines run in the same
loop (so that a busy machine slows all three alike):

* the floor: an interpreter importing only the libraries validate computes with (numpy, pandas and scipy's
  interpolate, which brings scipy.special, the regression line's t quantile, with it) and doing nothing else;
* every command's modules imported first (the projects database stack, the log readers, the design optimiser,
  the dynamic model's actions), then the same validate: what each command paid before commands imported only
  what they use.

The package's modules are compiled first (``compileall``), as a wheel install, the Docker image and any second run
of a checkout have them; an environment with ``PYTHONDONTWRITEBYTECODE`` set (this machine's) would otherwise
compile them from source on every run. What a run without them costs is printed too: validate on a copy of the
package with no compiled modules, which is what the very first run of a fresh checkout waits for.

Target: validate at most 1.5 s on an idle 2-core machine. The processor time each run used is printed beside its
wall time: on a loaded machine it is close to what the run would take on an idle one.

Run: ``PYTHONPATH=. python benchmarks/bench_cli.py [--repeats N]``
"""

from __future__ import annotations

import argparse
import compileall
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TARGET_S = 1.5

RUNS = {
    "floor (numpy, pandas, scipy imported)": ["-c", "import numpy, pandas, scipy.interpolate, scipy.special"],
    "validate": ["-m", "collector_model", "validate"],
    "validate, every command's modules imported first": [
        "-c", "import sys, collector_model.projects, collector_model.fieldlogs, collector_model.studies.design, "
              "collector_model.workbench.transient_workbench; from collector_model.cli.main import main; "
              "sys.exit(main(['validate']))"],
}


FIRST_RUN = "validate, modules compiled from source (a fresh checkout's first run)"


def wall(args, root=REPO):
    """``(wall, cpu)`` seconds of one run from ``root``: start to exit, and the processor time it used (user +
    system)."""
    env = {**os.environ, "PYTHONPATH": str(root) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if root != REPO:  # the copy stays without compiled modules from one repeat to the next
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, *args], cwd=root, env=env, capture_output=True, text=True)
    t = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    return t, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPU(s); load average {os.getloadavg()[0]:.1f} at start")
    compileall.compile_dir(REPO / "collector_model", quiet=1)
    labels = [*RUNS, FIRST_RUN]
    times, cpu = {label: [] for label in labels}, {label: [] for label in labels}
    with tempfile.TemporaryDirectory() as fresh:  # the package without compiled modules, writing none
        shutil.copytree(REPO / "collector_model", Path(fresh) / "collector_model",
                        ignore=shutil.ignore_patterns("__pycache__"))
        os.symlink(REPO / "data", Path(fresh) / "data")
        for _ in range(args.repeats):  # interleaved: a change of load falls on every figure
            for label in labels:
                t, c = (wall(RUNS["validate"], Path(fresh)) if label == FIRST_RUN else wall(RUNS[label]))
                times[label].append(t)
                cpu[label].append(c)
    med = {label: statistics.median(t) for label, t in times.items()}
    floor, validate, eager, first = med.values()
    for label, t in med.items():
        print(f"{label:70s} median {t:6.2f} s  ({', '.join(f'{v:.2f}' for v in times[label])}); "
              f"processor time median {statistics.median(cpu[label]):.2f} s")
    print(f"validate: {validate / floor:.2f} x the floor, {validate / eager:.2f} x with every command's modules "
          f"({eager - validate:.2f} s saved), {first - validate:.2f} s more with its modules compiled from source; "
          f"target <= {TARGET_S:g} s idle: "
          f"{'met' if validate <= TARGET_S else 'NOT met'} here (load average {os.getloadavg()[0]:.1f} now)")


if __name__ == "__main__":
    main()

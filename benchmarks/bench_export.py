"""Server-side PNG export of a map figure: the first (cold) export and the next ones (warm Chromium).

Run: ``PYTHONPATH=. python benchmarks/bench_export.py``. The cold export starts kaleido's Chromium, the warm
ones reuse it (target < 0.5 s each, median of repeats); the cold time is the baseline of the ratio.
"""

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from collector_model import export, plots  # noqa: E402
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting  # noqa: E402
from collector_model.workbench import state as workbench

TARGET_S = 0.5


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    if export.png_export_problem():
        sys.exit(export.png_export_problem())
    wb = workbench.initial_workbench()
    bundle = AW.compute_maps(wb.calibration, AW.MapRequest(resolution=101))
    caption = reporting.workbench_provenance(wb).caption
    figures = {"fuel-optimal operation chart": plots.optimal_operation_figure(bundle),
               "101 x 101 SFC map, two panels": plots.map_figure(bundle, "sfc")}
    for name, fig in figures.items():
        fig = plots.captioned(fig, caption)
        export.stop_png_server()
        cold = timed(lambda fig=fig: export.figure_png_bytes(fig))
        warm = statistics.median(timed(lambda fig=fig: export.figure_png_bytes(fig)) for _ in range(7))
        print(f"PNG export (3x) of the {name}: cold {cold:.2f} s, warm median {warm:.2f} s  target < {TARGET_S:.1f} s  "
              f"{'PASS' if warm < TARGET_S else 'FAIL'}  (warm / cold {warm / cold:.2f})")
    export.stop_png_server()

"""Server-side time of a Maps page rerun on a 201 x 201 grid (target < 0.5 s).

Run: ``PYTHONPATH=. python benchmarks/bench_app.py``. Drives the app headlessly with Streamlit's AppTest and
times reruns (median of repeats):

* uncached: each rerun changes the sprocket torque by 10 N m, so the maps and their figure are
  computed afresh (the calibration stays cached, as it does for a user changing a setting); this
  is the figure the target is for;
* cached: the same page rerun with nothing changed (the maps come from ``st.cache_data``);
* baseline in the same run: a rerun of the Data page, which draws no map.
"""

import statistics
import sys
import time
from pathlib import Path

from streamlit.testing.v1 import AppTest

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 0.5


def page(name):
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=120)
    at.run()
    at.switch_page(f"pages/{name}.py").run()
    return at


def median_rerun(at, change=lambda at, i: None, repeats=9):
    """Median time of ``at.run()`` after ``change(at, i)`` sets the widgets of rerun ``i``."""
    at.run()  # warm
    times = []
    for i in range(repeats):
        change(at, i)
        t0 = time.perf_counter()
        at.run()
        times.append(time.perf_counter() - t0)
        if at.exception:
            sys.exit(f"the page raised: {at.exception[0].value}")
    return statistics.median(times)


def new_torque(at, i):
    """A sprocket torque not used before in this run: the map is not in the cache."""
    at.number_input(key="map_torque").set_value(500.0 + 10.0 * i)


if __name__ == "__main__":
    maps = page("maps")
    maps.select_slider(key="map_resolution").set_value(201)
    next(b for b in maps.button if b.label == "Apply ranges").click().run()
    t_fresh = median_rerun(maps, new_torque)
    t_cached = median_rerun(maps)
    t_data = median_rerun(page("data"))
    print(f"Maps page rerun, 201 x 201 grid, map computed afresh: median {t_fresh * 1e3:.0f} ms  "
          f"target < {TARGET_S * 1e3:.0f} ms  {'PASS' if t_fresh < TARGET_S else 'FAIL'}")
    print(f"Maps page rerun, map from the cache: median {t_cached * 1e3:.0f} ms")
    print(f"Data page rerun (no map), same run: median {t_data * 1e3:.0f} ms  ratios: fresh map {t_fresh / t_data:.1f} x, "
          f"cached {t_cached / t_data:.1f} x")

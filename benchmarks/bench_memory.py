"""Peak memory of a 1 M-row field CSV upload: read from bytes, validated, calibrated; and through the dashboard.

Run: ``PYTHONPATH=. python benchmarks/bench_memory.py``. Each measurement runs in a fresh process so peaks do
not mix; the baseline is the same process with the imports done and the bytes in memory.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

APP_CHILD = r"""
import resource, sys
sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
from bad_inputs import million_row_field_csv
from streamlit.testing.v1 import AppTest
data = million_row_field_csv()
at = AppTest.from_file({app!r}, default_timeout=600)
at.run()
at.switch_page("pages/data.py").run()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
at.file_uploader(key="upload_field").set_value(("big.csv", data, "text/csv"))
at.run()
assert not at.exception, at.exception
assert at.session_state["workbench"].datasets.sources["field"] == "big.csv", [e.value for e in at.error]
print(len(data), base, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""

CHILD = r"""
import resource, sys
sys.path.insert(0, {root!r}); sys.path.insert(0, {tests!r})
from bad_inputs import million_row_field_csv
from collector_model.identify.calibration import calibrate
from collector_model.inputs.datasets import LOADERS, default_datasets
data = million_row_field_csv()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if {work}:
    frame = LOADERS["field"](data, name="big.csv")
    calibrate(default_datasets().with_table("field", frame, "big.csv"))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(len(data), base, peak)
"""


def measure(work, child=None):
    code = (child or CHILD).format(root=str(ROOT), tests=str(ROOT / "tests"), work=work, app=str(ROOT / "app.py"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    return [int(v) for v in out]


if __name__ == "__main__":
    size, _, idle_peak = measure(False)
    _, _, work_peak = measure(True)
    print(f"1 M-row field CSV: {size / 1e6:.0f} MB of text")
    print(f"peak RSS, imports + bytes only: {idle_peak / 1024:.0f} MiB")
    print(f"peak RSS, loaded, validated and calibrated: {work_peak / 1024:.0f} MiB "
          f"({(work_peak - idle_peak) / 1024:.0f} MiB for the upload; limit 2048 MiB)")
    _, app_idle, app_peak = measure(True, APP_CHILD)
    print(f"dashboard (AppTest, Data page upload of the same file): peak RSS {app_peak / 1024:.0f} MiB, "
          f"{(app_peak - app_idle) / 1024:.0f} MiB above the app before the upload; limit 2048 MiB "
          f"{'PASS' if app_peak < 2048 * 1024 else 'FAIL'}")

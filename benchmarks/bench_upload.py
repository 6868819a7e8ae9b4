"""Upload of a large field table on the Data page until it is in use (target: 300,000 rows within 2 s).

Run: ``PYTHONPATH=. python benchmarks/bench_upload.py [--rows N] [--repeats R] [--against CHECKOUT]``. Drives the
app headlessly with Streamlit's AppTest, as a user's upload runs on the server: the file is handed to the Data page's uploader and
the clock stops when the run that follows is over and the page says the file is in use (parsed, validated,
recalibrated, saved in the session's project and shown). Then the Data page is rerun with the table in use.

Baselines in the same run, on the same bytes:

* the parse alone (``pandas.read_csv`` of the bytes): the floor any upload pays;
* the old path kept here: the table parsed through ``io.StringIO`` of its decoded text, as the reader did, and
  the CSV every Data-page run rendered for the table's download button before downloads were rendered on click;
* with ``--against CHECKOUT`` (another checkout of the repository, e.g. a worktree of an earlier commit): the
  same upload and rerun of that code, in a child process of this run.
"""

import argparse
import io
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
from streamlit.testing.v1 import AppTest

#: The checkout measured: this one, or the one a baseline child process is started for (see ``--against``).
ROOT = Path(os.environ.get("BENCH_CHECKOUT") or Path(__file__).resolve().parent.parent)
sys.path.insert(0, str(ROOT / "tests"))
from bad_inputs import million_row_field_csv  # noqa: E402

from collector_model import export  # noqa: E402

TARGET_S = 2.0


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def upload_until_in_use(data):
    """Seconds from handing ``data`` to the uploader until the run is over with the file in use; and the app."""
    at = AppTest.from_file(str(ROOT / "app.py"), default_timeout=600)
    at.run()
    at.switch_page("pages/data.py").run()
    at.file_uploader(key="upload_field").set_value(("big.csv", data, "text/csv"))
    seconds, _ = timed(at.run)
    if at.exception or at.session_state["workbench"].datasets.sources.get("field") != "big.csv":
        sys.exit(f"the upload was not put in use: {[e.value for e in at.exception] or [e.value for e in at.error]}")
    if not any("big.csv is in use" in s.value for s in at.success):
        sys.exit("the Data page does not say the upload is in use")
    return seconds, at


def measured(rows, repeats):
    """Median seconds of an upload until in use, and of a Data-page rerun after it; the table in use."""
    data = million_row_field_csv(rows)
    runs = [upload_until_in_use(data) for _ in range(repeats)]
    at = runs[-1][1]
    rerun = statistics.median(timed(at.run)[0] for _ in range(3))
    return statistics.median(t for t, _ in runs), rerun, at.session_state["workbench"].datasets.field


def measured_in(checkout, rows, repeats):
    """:func:`measured` of the code of another checkout, in a child process running this script on it."""
    out = subprocess.run([sys.executable, __file__, "--rows", str(rows), "--repeats", str(repeats), "--child"],
                         cwd=checkout, capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONPATH": str(checkout), "BENCH_CHECKOUT": str(checkout)}).stdout
    t, r = next(line for line in out.splitlines() if line.startswith("RESULT")).split()[1:]
    return float(t), float(r)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=1, help="uploads, each in a fresh session (median)")
    ap.add_argument("--against", type=Path, help="another checkout whose upload is measured as a baseline")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        t_upload, t_rerun, _ = measured(args.rows, args.repeats)
        print("RESULT", t_upload, t_rerun)
        return
    data = million_row_field_csv(args.rows)
    print(f"field table of {args.rows:,} rows, {len(data) / 2**20:.1f} MiB")
    t_upload, t_rerun, frame = measured(args.rows, args.repeats)
    t_parse, _ = timed(lambda: pd.read_csv(io.BytesIO(data)))
    t_text_parse, _ = timed(lambda: pd.read_csv(io.StringIO(data.decode("utf-8"))))
    t_csv, _ = timed(lambda: export.csv_bytes(frame, metadata={"data": "big.csv"}))
    print(f"upload -> in use (Data page, AppTest)      {t_upload:7.2f} s  target < {TARGET_S:.0f} s  "
          f"{'PASS' if t_upload < TARGET_S else 'FAIL'}  {t_upload / t_parse:5.1f} x the parse alone")
    print(f"Data page rerun with the table in use      {t_rerun:7.2f} s")
    print(f"baseline: parse alone (read_csv of bytes)  {t_parse:7.2f} s")
    print(f"old path: parse through io.StringIO(text)  {t_text_parse:7.2f} s  {t_text_parse / t_parse:5.2f} x the bytes")
    print(f"old path: CSV rendered on every Data run   {t_csv:7.2f} s  (now on click only: the rerun above "
          f"is {t_rerun / (t_rerun + t_csv):.2f} x the old rerun)")
    if args.against:
        old_upload, old_rerun = measured_in(args.against.resolve(), args.rows, args.repeats)
        print(f"baseline: {args.against} upload -> in use {old_upload:7.2f} s  (this code: {t_upload / old_upload:.2f} x)")
        print(f"baseline: {args.against} Data rerun      {old_rerun:7.2f} s  (this code: {t_rerun / old_rerun:.2f} x)")


if __name__ == "__main__":
    main()

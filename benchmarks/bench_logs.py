"""Benchmark of raw field-log processing (plain script; prints figures, asserts nothing).

1. A 1-hour SYNTHETIC log at 300 Hz (1 080 000 rows x 11 channels + field/label) is written to a
   temporary CSV, then loaded, filtered and summarised with ``collector_model.fieldlogs.summarize_log``;
   the median of a few repeats is compared with the 3 s target. The control-character check of the
   whole file (one pass over the bytes) is timed against the read it is part of.
2. The vectorised Hampel filter is timed, in the same run and on slices of the same fuel signal,
   against the naive pandas ``rolling(...).apply(...)`` version and against the straightforward
   numpy version (``np.median`` over a ``sliding_window_view``), the fair baseline; both are checked
   to give identical output.

Run: ``PYTHONPATH=. python benchmarks/bench_logs.py [--repeats N] [--slice N]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from collector_model import fieldlogs  # noqa: E402
from collector_model.identify.calibration import default_calibration  # noqa: E402
from collector_model.inputs.text import check_characters  # noqa: E402

ROWS = 1_080_000  # 1 h at 300 Hz
TARGET_S = 3.0
HAMPEL_TARGET_RATIO = 50.0


def timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return time.perf_counter() - t0, out


def hampel_sliding_window(values, window_samples, n_sigmas=3.0, scale=1.4826):
    """Hampel filter written directly with numpy: ``np.median`` over a ``sliding_window_view``.

    The straightforward vectorised version (the fair baseline): the median and the MAD of every
    full window by ``np.median`` along the window axis, the truncated windows at the ends by
    ``np.nanmedian`` over NaN-padded rows. Same definition as ``fieldlogs.hampel_filter``.
    """
    x = np.asarray(values, dtype=float)
    h = window_samples // 2
    padded = np.concatenate((np.full(h, np.nan), x, np.full(h, np.nan)))
    view = sliding_window_view(padded, 2 * h + 1)
    inner, edges = slice(h, x.size - h), np.r_[0:h, x.size - h:x.size]
    med, mad = np.empty(x.size), np.empty(x.size)
    med[inner] = np.median(view[inner], axis=1)
    mad[inner] = np.median(np.abs(view[inner] - med[inner, None]), axis=1)
    med[edges] = np.nanmedian(view[edges], axis=1)
    mad[edges] = np.nanmedian(np.abs(view[edges] - med[edges, None]), axis=1)
    return np.where(np.abs(x - med) > n_sigmas * scale * mad, med, x)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the end-to-end run (median reported)")
    ap.add_argument("--slice", type=int, default=20_000, help="samples for the naive Hampel timing")
    ap.add_argument("--numpy-slice", type=int, default=200_000, help="samples for the numpy sliding-window Hampel timing")
    args = ap.parse_args(argv)

    print(f"machine: {os.cpu_count()} CPU(s), numpy {np.__version__}")
    t_cal, cal = timed(default_calibration)
    print(f"default calibration (once, not in the timings): {t_cal:.2f} s")

    t_gen, syn = timed(fieldlogs.synthetic_log, 2024, 80, sampling_rate_hz=300.0, calibration=cal, field="bench")
    frame = syn.log.iloc[:ROWS].reset_index(drop=True)
    n_windows_true = int((syn.truth["load_off_s"] <= frame["time_s"].iloc[-1]).sum())
    print(f"synthetic log: {len(frame):,} rows x {frame.shape[1] - 2} columns (time_s + 10 channels) + field/label, "
          f"{frame['time_s'].iloc[-1] / 3600:.3f} h, {n_windows_true} complete conditions (generated in {t_gen:.2f} s)")

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_log_synthetic.csv"
        t_write, _ = timed(fieldlogs.write_log_csv, frame, path)
        size_mb = path.stat().st_size / 1e6
        print(f"temporary CSV: {size_mb:.1f} MB (written in {t_write:.2f} s)")

        # Stage breakdown of one run.
        s = fieldlogs.LogSettings()
        t_read, log = timed(fieldlogs.read_log, path, settings=s)
        t_filter, filt = timed(fieldlogs.filter_log, log, s, sprocket_pitch_diameter_mm=cal.sprocket_pitch_diameter_mm)
        t_win, windows = timed(fieldlogs.find_steady_windows, filt, s)
        t_sum, table = timed(fieldlogs.summarize_windows, filt, windows, cal)
        print(f"stages: read {t_read:.3f} s, filter {t_filter:.3f} s, windows {t_win:.3f} s, summary {t_sum:.3f} s "
              f"-> {len(table)} windows")
        data = path.read_bytes()
        t_chars = statistics.median(timed(check_characters, data, path.name)[0] for _ in range(5))
        t_reads = statistics.median(timed(fieldlogs.read_log, data, name=path.name)[0] for _ in range(3))
        print(f"control-character check of the whole file (part of the read): {1e3 * t_chars:.0f} ms, "
              f"{100 * t_chars / t_reads:.0f} % of read_log on the same bytes ({t_reads:.3f} s)")

        runs = []
        calls = []
        for _ in range(args.repeats):
            t, summary = timed(fieldlogs.summarize_log, path, calibration=cal,
                               progress=lambda f, m: calls.append(f))  # noqa: B023
            runs.append(t)
        med = statistics.median(runs)
        print(f"end-to-end load + filter + summarise, {args.repeats} repeats: median {med:.3f} s "
              f"(min {min(runs):.3f}, max {max(runs):.3f}); target <= {TARGET_S:g} s: "
              f"{'met' if med <= TARGET_S else 'NOT met'}")
        print(f"  {len(summary.table)} steady windows found for {n_windows_true} complete conditions; "
              f"{len(calls) // args.repeats} progress calls per run")

    # Hampel: vectorised vs naive pandas rolling.apply on the same fuel supply signal.
    fuel = frame["fuel_supply_l_per_min"].to_numpy()
    w = fieldlogs.window_samples(s.hampel_window_s, 300.0)
    full = []
    for _ in range(3):
        t, filtered_full = timed(fieldlogs.hampel_filter, fuel, w)
        full.append(t)
    t_full = statistics.median(full)
    part = fuel[:args.slice]
    t_naive, ref = timed(fieldlogs.hampel_filter_reference, part, w)
    t_vec_slice, vec = timed(fieldlogs.hampel_filter, part, w)
    same = np.array_equal(ref, vec)
    per_naive = t_naive / part.size
    per_vec = t_full / fuel.size
    print(f"Hampel filter, window {w} samples ({s.hampel_window_s:g} s at 300 Hz):")
    print(f"  vectorised, full signal ({fuel.size:,} samples): {t_full:.3f} s = {1e9 * per_vec:.0f} ns/sample")
    print(f"  naive pandas rolling.apply, slice of {part.size:,}: {t_naive:.3f} s = {1e9 * per_naive:.0f} ns/sample "
          f"(~{per_naive * fuel.size:.0f} s for the full signal)")
    print(f"  vectorised on the same slice: {t_vec_slice:.4f} s; identical output: {same}")
    ratio = per_naive / per_vec
    print(f"  speed-up per sample: {ratio:.0f}x (same slice: {t_naive / t_vec_slice:.0f}x); "
          f"target >= {HAMPEL_TARGET_RATIO:g}x: {'met' if ratio >= HAMPEL_TARGET_RATIO else 'NOT met'}")
    part = fuel[:args.numpy_slice]
    if not np.array_equal(hampel_sliding_window(part, w), fieldlogs.hampel_filter(part, w)):
        raise AssertionError("numpy sliding-window Hampel and fieldlogs.hampel_filter differ")
    t_np = statistics.median(timed(hampel_sliding_window, part, w)[0] for _ in range(3))
    t_vec_np = statistics.median(timed(fieldlogs.hampel_filter, part, w)[0] for _ in range(3))
    print(f"  numpy np.median over sliding_window_view, slice of {part.size:,} (identical output): {t_np:.3f} s = "
          f"{1e9 * t_np / part.size:.0f} ns/sample; vectorised on the same slice {t_vec_np:.3f} s: "
          f"ratio {t_np / t_vec_np:.1f}x (per sample against the full signal: {t_np / part.size / per_vec:.1f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

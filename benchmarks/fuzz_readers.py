"""Fuzzing of the column-format readers (plain script, not part of the tests; prints counts, asserts nothing).

Valid seed files are written first: a SYNTHETIC log as Parquet (plain, dictionary, zstd, several row
groups), as Feather (uncompressed, lz4, zstd) and as MDF4 (asammdf), and the embedded field table
as Parquet. Each case is a random mutation of one seed: bit flips, bytes overwritten with edge
values (0, 0xff, 0x7f, 0x80, int32 extremes), truncation, inserted or deleted bytes, a duplicated
range, and metadata edits (the same mutations aimed at a Parquet footer, a Feather schema or an
MDF4 header block). Every case is read the way the archive reads it
(``read_log_table`` then ``read_log``; the field table through the field-table loader) in a child
process that reads a batch of cases (``--per-child``, so the imports are paid once per batch), with
standard error of each case captured, under a per-case timeout and an address-space limit.

A case ends as one of:

* ``ok`` (read) or ``refused`` (an ``InputError``: the one-line error) with nothing on standard error;
* ``traceback``: another exception (an internal error), or anything written to standard error;
* ``crash``: the child died from a signal; ``hang``: no answer within ``--timeout`` seconds.

Findings are copied to ``--keep`` (default ``fuzz-findings/``) with their reason, so each can be
replayed: ``python benchmarks/fuzz_readers.py --replay FILE``.

Run: ``nice -n 10 python benchmarks/fuzz_readers.py [--cases 10000] [--per-child 500] [--jobs 2] [--seed 1]``.
Results (2-core machine under load from other jobs, about 0.03 s per case, 10,000 cases in 37 min):

* seed 1, first 250 cases: 4 tracebacks, fixed since: a schema's pandas metadata that is not UTF-8 or
  not JSON raised from ``to_pandas`` although told to ignore it (the metadata is now dropped unread);
  asammdf printed block dumps on standard output and logged errors on a bad MDF4 file (dropped now).
* seed 1, 10,000 cases: feather 768 ok / 2982 refused, mf4 121 / 1129, parquet 429 / 4570; no
  traceback, no hang, 1 crash, fixed since: SIGABRT opening the metadata of a column chunk whose level
  histogram was edited (pyarrow's Python accessor lets the C++ exception escape; the size estimate
  now uses row-group fields only, and the reader refuses the chunk).
* seed 2, 10,000 cases, with those fixes (9.5 min, 0.008 s median per case): feather 775 ok / 2975
  refused, mf4 129 / 1116, parquet 432 / 4568; no traceback, no hang; 5 crashes, all SIGSEGV in
  asammdf's C extraction of a text channel's variable-length samples (``extract``,
  ``get_vlsd_max_sample_size``), which trusts the offsets and lengths the file records: an offset
  that wraps the buffer pointer, a sample length with its top bit set (read as a negative size,
  then copied), fixed since: the MDF4 reader extracts only the channels the log uses and cuts text
  samples itself from offsets and lengths checked against the signal data
  (:mod:`collector_model.fieldlogs.mdf`; the crafted cases are in ``tests/bad_inputs.py``).
* seed 2, 10,000 cases, with that fix (6.2 min, 0.007 s median per case): feather 775 ok / 2975
  refused, mf4 127 / 1123, parquet 433 / 4567; no traceback, no crash, no hang. The MDF4 cases
  alone (1,250 per seed) of seeds 3, 4 and 5: none either (seeds 3 and 4 had 5 and 4 crashes before).
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import json
import os
import random
import resource
import select
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EDGE = [b"\x00", b"\xff", b"\x7f", b"\x80", b"\xff\xff\xff\x7f", b"\x00\x00\x00\x80", b"\xff" * 8, b"\x00" * 8]


def write_seeds(directory):
    """Valid files to mutate: {file name: bytes}."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.feather as feather
    import pyarrow.parquet as pq
    from asammdf import MDF, Signal

    from collector_model import fieldlogs
    from collector_model.inputs.spec import DATA_DIR

    log = fieldlogs.synthetic_log(3, 2, sampling_rate_hz=5.0, field="F1").log
    table = pa.Table.from_pandas(log, preserve_index=False)
    out = Path(directory)
    pq.write_table(table, out / "plain.parquet", use_dictionary=False, compression="none")
    pq.write_table(table, out / "dict.parquet", compression="snappy")
    pq.write_table(table, out / "zstd.parquet", compression="zstd", row_group_size=200)
    for codec in ("uncompressed", "lz4", "zstd"):
        feather.write_feather(table, out / f"{codec}.feather", compression=codec)
    t = log["time_s"].to_numpy()
    mdf = MDF(version="4.10")
    mdf.append([Signal(log["engine_speed_rpm"].to_numpy(), t, name="Engine speed", unit="rpm"),
                Signal(log["fuel_supply_l_per_min"].to_numpy(), t, name="Fuel in", unit="L/min"),
                Signal(np.array([b"F1"] * len(t)), t, name="field", encoding="utf-8")])
    mdf.save(out / "log.mf4", overwrite=True)
    mdf.close()
    pq.write_table(pa.Table.from_pandas(
        __import__("pandas").read_csv(DATA_DIR / "field_tests.csv"), preserve_index=False), out / "field.parquet")
    return {p.name: p.read_bytes() for p in sorted(out.iterdir())}


def _metadata_region(name, data):
    """(start, end) of the bytes describing the file: a Parquet footer, a Feather schema, an MDF4 header."""
    if name.endswith(".parquet") and len(data) > 12:
        n = struct.unpack("<i", data[-8:-4])[0]
        return max(0, len(data) - 8 - n), len(data)
    if name.endswith(".feather"):
        return 0, min(len(data), 1024)
    return 0, min(len(data), 2048)


def mutate(name, data, rng):
    """A random mutation of ``data`` (one to three edits); returns (bytes, description)."""
    data, done = bytearray(data), []
    for _ in range(rng.choice((1, 1, 2, 3))):
        kind = rng.choice(("flip", "flip", "edge", "truncate", "insert", "delete", "duplicate", "meta", "meta"))
        lo, hi = (0, len(data)) if kind != "meta" else _metadata_region(name, bytes(data))
        if not data or hi <= lo:
            continue
        at = rng.randrange(lo, hi)
        if kind in ("flip", "meta") and rng.random() < 0.6:
            for _ in range(rng.randint(1, 8)):
                k = rng.randrange(lo, hi)
                data[k] ^= 1 << rng.randrange(8)
            done.append(f"{kind}-bits@{at}")
        elif kind in ("edge", "meta"):
            value = rng.choice(EDGE)
            data[at:at + len(value)] = value
            done.append(f"{kind}-edge@{at}")
        elif kind == "truncate":
            del data[rng.randrange(0, len(data)):]
            done.append(f"truncate@{len(data)}")
        elif kind == "insert":
            data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
            done.append(f"insert@{at}")
        elif kind == "delete":
            del data[at:at + rng.randint(1, 64)]
            done.append(f"delete@{at}")
        else:
            n = rng.randint(1, 256)
            data[at:at] = data[at:at + n]
            done.append(f"duplicate@{at}")
    return bytes(data), "+".join(done) or "none"


# ----------------------------------------------------------------------------------------------
# The child: reads the cases named on standard input, one JSON line per case on standard output
# ----------------------------------------------------------------------------------------------

def read_case(path):
    """Read one file as the archive (a log) or the field-table loader (``*field.parquet``) does: 'ok' or
    'refused' and the reason."""
    from collector_model.errors import InputError
    from collector_model.fieldlogs import read_log
    from collector_model.fieldlogs.formats import read_log_table
    from collector_model.inputs.datasets import LOADERS

    try:
        if Path(path).name.endswith("field.parquet"):
            LOADERS["field"](Path(path).read_bytes(), name=Path(path).name)
        else:
            read_log(read_log_table(path, limit_bytes=200_000_000), name=Path(path).name)
    except InputError as exc:
        return "refused", str(exc)
    return "ok", ""


def child(memory_bytes):
    resource.setrlimit(resource.RLIMIT_AS, (memory_bytes, memory_bytes))
    import warnings

    warnings.simplefilter("default")  # a warning printed is a finding too
    from collector_model.fieldlogs import formats  # noqa: F401
    from collector_model.inputs import datasets  # noqa: F401

    proto = os.fdopen(os.dup(1), "w")  # the answers; what the reader prints (fd 1 and 2) is captured per case
    saved = {fd: os.dup(fd) for fd in (1, 2)}

    def say(msg):
        proto.write(json.dumps(msg) + "\n")
        proto.flush()

    for line in sys.stdin:
        case_id, path = json.loads(line)
        say({"start": case_id})
        t0 = time.perf_counter()
        with tempfile.TemporaryFile() as err:
            for fd in saved:
                os.dup2(err.fileno(), fd)
            try:
                status, reason = read_case(path)
            except BaseException as exc:  # noqa: BLE001 - every other exception is a finding
                status, reason = "traceback", "".join(traceback.format_exception_only(type(exc), exc)).strip()
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, copy in saved.items():
                os.dup2(copy, fd)
            err.seek(0)
            printed = err.read().decode("utf-8", "replace")
        if printed.strip():
            status, reason = "traceback", (reason + "\nprinted: " + printed)[:2000]
        say({"case": case_id, "status": status, "reason": reason[:2000], "seconds": time.perf_counter() - t0})


# ----------------------------------------------------------------------------------------------
# The parent
# ----------------------------------------------------------------------------------------------

slow = {}


def run_batch(cases, timeout, memory_bytes):
    """Read ``cases`` [(id, path)] in child processes; {id: (status, reason)}. A crash or hang ends the
    child; the rest of the batch goes to a new one."""
    results, todo = {}, list(cases)
    while todo:
        proc = subprocess.Popen([sys.executable, __file__, "--child", str(memory_bytes)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
        proc.stdin.write("".join(json.dumps(c) + "\n" for c in todo).encode())
        proc.stdin.close()
        current, buffer, deadline = None, b"", time.monotonic() + timeout + 30  # imports before the first case
        while True:
            ready, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                proc.kill()
                proc.wait()
                if current is not None:
                    results[current] = ("hang", f"no answer within {timeout} s")
                break
            chunk = os.read(proc.stdout.fileno(), 65536)
            if not chunk:
                code = proc.wait()
                if current is not None:
                    why = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit status {code}"
                    results[current] = ("crash", why + ": " + proc.stderr.read().decode("utf-8", "replace")[-500:])
                break
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                msg = json.loads(line)
                slow[msg.get("case")] = msg.get("seconds", 0.0)
                if "start" in msg:
                    current, deadline = msg["start"], time.monotonic() + timeout
                else:
                    results[msg["case"]] = (msg["status"], msg["reason"])
                    current = None
        proc.stdout.close()
        proc.stderr.close()
        todo = [c for c in todo if c[0] not in results]
    return results


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=10_000)
    ap.add_argument("--per-child", type=int, default=500)
    ap.add_argument("--timeout", type=float, default=30.0, help="seconds a case may take")
    ap.add_argument("--memory", type=float, default=3.0, help="address-space limit of a child [GB]")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2, help="child processes at a time")
    ap.add_argument("--keep", default="fuzz-findings", help="directory the findings are copied to")
    ap.add_argument("--replay", metavar="FILE", help="read one file as a case and print what happens")
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.child)
    if args.replay:
        print(read_case(args.replay))
        return 0
    memory = int(args.memory * 1e9)
    counts, examples = collections.Counter(), collections.defaultdict(list)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "seeds").mkdir()
        seeds = write_seeds(Path(tmp) / "seeds")
        names = sorted(seeds)
        baseline = run_batch([(f"seed-{n}", str(Path(tmp) / "seeds" / n)) for n in names], args.timeout, memory)
        print("seeds:", {k: v[0] for k, v in baseline.items()}, flush=True)
        done = 0

        def prepare(start):
            batch, paths = [], {}
            for k in range(start, min(start + args.per_child, args.cases)):
                seed = names[k % len(names)]
                data, how = mutate(seed, seeds[seed], random.Random(args.seed * 1_000_003 + k))  # case k is fixed
                path = Path(tmp) / f"case{k:06d}-{seed}"
                path.write_bytes(data)
                batch.append((k, str(path)))
                paths[k] = (path, seed, how)
            return batch, paths

        pool = concurrent.futures.ThreadPoolExecutor(args.jobs)
        starts = list(range(0, args.cases, args.per_child))
        def prepare_and_run(start):
            batch, paths = prepare(start)
            return batch, paths, run_batch(batch, args.timeout, memory)

        running = [pool.submit(prepare_and_run, start) for start in starts]
        for future in running:
            batch, paths, results = future.result()
            for k, (status, reason) in results.items():
                path, seed, how = paths[k]
                fmt = seed.rsplit(".", 1)[1]
                counts[(fmt, status)] += 1
                if status not in ("ok", "refused"):
                    keep = Path(args.keep)
                    keep.mkdir(exist_ok=True)
                    shutil.copy(path, keep / path.name)
                    (keep / (path.name + ".txt")).write_text(f"{status} ({how})\n{reason}\n")
                    examples[status].append(f"{path.name} ({how}): {reason.splitlines()[0] if reason else ''}")
                path.unlink()
            done += len(batch)
            findings = sum(v for (f, s), v in counts.items() if s not in ("ok", "refused"))
            print(f"{done} cases, {findings} finding(s), {time.perf_counter() - t0:.0f} s", flush=True)
    print("\nformat    ok  refused  traceback  crash  hang")
    for fmt in sorted({f for f, _ in counts}):
        print(f"{fmt:8s} " + "  ".join(f"{counts[(fmt, s)]:>{len(s)}}" for s in
                                         ("ok", "refused", "traceback", "crash", "hang")))
    times = sorted(slow.values())
    if times:
        print(f"\nseconds per case: median {times[len(times) // 2]:.3f}, slowest {times[-1]:.2f}")
    for status, items in examples.items():
        print(f"\n{status}: {len(items)}")
        for item in items[:10]:
            print("  " + item[:300])
    return 0


if __name__ == "__main__":
    sys.exit(main())

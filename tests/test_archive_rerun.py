"""A rerun of an archive answered from the cache imports only what it uses: no scipy, no dask, no calibration."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from collector_model import fieldlogs
from collector_model.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent

_RERUN = """
import json, sys
from collector_model.cli.main import main
code = main(sys.argv[1:])
heavy = ("scipy", "dask", "distributed", "collector_model.identify.calibration", "collector_model.model",
         "collector_model.fieldlogs.summary", "collector_model.cli.common", "collector_model.cli.study_commands")
print(json.dumps([code, [m for m in heavy if m in sys.modules]]))
"""


def test_an_unchanged_rerun_from_the_cache_fits_no_calibration_and_imports_no_scipy_or_dask(tmp_path, capsys):
    log = tmp_path / "logs" / "day.csv"
    log.parent.mkdir()
    fieldlogs.write_log_csv(fieldlogs.synthetic_log(11, 2, sampling_rate_hz=50.0, field="F1").log, log)
    argv = ["logs", "summarize", str(log.parent), "--cache", str(tmp_path / "cache"), "--out", str(tmp_path / "a.csv")]
    assert cli.main(argv) == 0
    assert "(1 ok, 0 unchanged, 0 refused)" in capsys.readouterr().err
    rerun = subprocess.run([sys.executable, "-c", _RERUN, *argv[:-1], str(tmp_path / "b.csv")], capture_output=True,
                           text=True, cwd=ROOT, timeout=120)
    code, imported = json.loads(rerun.stdout.splitlines()[-1])
    assert code == 0 and "(0 ok, 1 unchanged, 0 refused)" in rerun.stderr, rerun.stderr
    assert imported == []
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    # a bad request is one line, exit status 2
    assert cli.main(["logs", "summarize", str(tmp_path / "missing")]) == 2
    assert capsys.readouterr().err.count("\n") == 1

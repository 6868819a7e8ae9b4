"""Every function docs/model.md's equation table names runs on the command line's production paths.

The commands run in process under a profiler that records every function called; a function the table
names but no command calls would be documentation of code that does not run.
"""

import re
import sys
import threading
from pathlib import Path

import pandas as pd
import pytest

from collector_model.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
SECOND = DATA / "examples" / "second_machine"
SECOND_MACHINE = (("--field", "field_tests.csv"), ("--hydraulic", "hydraulic_tests.csv"), ("--no-load", "no_load_fuel.csv"),
                  ("--engine-full-load", "engine_full_load.csv"), ("--hst-reference", "hst_reference_efficiency.csv"),
                  ("--machine", "machine_spec.toml"))


def table_functions():
    """(module path, function name) of every entry in the code column of docs/model.md's equation table."""
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    table = text.split("## Equations", 1)[1].split("\n\n")[1]
    entries, module = [], None
    for row in table.splitlines()[2:]:
        for name in re.findall(r"`([\w.]+)`", row.split("|")[-2]):
            parts = name.split(".")
            if len(parts) > 1 and parts[0] in ("model", "fieldlogs", "identify", "studies"):
                module, name = ".".join(parts[:-1]), parts[-1]
            elif len(parts) == 2:  # Class.attribute
                module, name = None, name
            entries.append((module, name))
    return entries


@pytest.fixture(scope="module")
def called(tmp_path_factory):
    """``(co_filename, co_qualname)`` of every Python function the commands call."""
    out = tmp_path_factory.mktemp("equations")
    seen = set()

    def profile(frame, event, _arg):
        if event == "call":
            seen.add((frame.f_code.co_filename, frame.f_code.co_qualname))

    # a logger without a travel-speed channel: travel speed from the sprocket speed
    log = pd.read_csv(DATA / "example_log_synthetic_1.csv")
    no_travel_speed = out / "no_travel_speed.csv"
    log.drop(columns=[c for c in log if c.startswith("travel_speed")]).to_csv(no_travel_speed, index=False)
    commands = [
        ["validate"],
        ["calibrate", "--willans-source", "engine-curves", "--out", str(out / "cal.json")],
        # a machine whose hydraulic tests carry fuel, not engine power: engine power from fuel
        ["validate", *(arg for key, name in SECOND_MACHINE for arg in (key, str(SECOND / name)))],
        ["map", "--engine-speed", "1700:2600:100", "--displacement", "0.1:1:0.1", "--quantity", "sfc_g_per_kwh",
         "--out", str(out / "map.csv")],
        ["reproduce", "--json"],  # the article's Table 5 torque, mu m g r
        ["logs", "summarize", str(no_travel_speed),
         "--out", str(out / "windows.csv")],
    ]
    sys.setprofile(profile)
    threading.setprofile(profile)
    try:
        for argv in commands:
            assert main(argv) == 0, argv
    finally:
        sys.setprofile(None)
        threading.setprofile(None)
    return seen


def test_the_table_names_functions(called):
    assert len(table_functions()) >= 15


@pytest.mark.parametrize("module, name", table_functions(), ids=lambda v: v or "")
def test_table_function_runs_on_the_production_path(called, module, name):
    if module is None:  # SimulationResult.sfc_g_per_kwh and the like: a qualified name
        hits = [q for f, q in called if q == name]
    else:
        path = str(ROOT / "collector_model" / Path(*module.split("."))) + ".py"
        hits = [q for f, q in called if f == path and q == name]
    assert hits, f"docs/model.md names {module}.{name}, but no command calls it: the running code has another copy"

"""Each command imports what it uses: the parser lists the commands without importing any command's module,
``validate`` runs without the database stack, the log readers, the design optimiser, plotly, streamlit or
scipy.stats (their imports were most of its start-up time), and a rerun of ``logs summarize`` that takes every log
from the cache imports no scipy and no asyncio and starts no dask cluster; no command's ``--help`` imports the
tables' readers, the model, the studies, plotly, the database stack or dask."""

import inspect
import os
import re
import subprocess
import sys
from dataclasses import astuple
from pathlib import Path

import pandas as pd
import pytest

from collector_model import fieldlogs
from collector_model.cli.main import COMMANDS, build_parser, main

REPO = Path(__file__).resolve().parents[1]
#: Imported by commands that store projects, read raw logs, optimise designs, run studies or build figures (and by
#: the dashboard); never by validate, whose regression line and t quantile need numpy and scipy.special alone.
NOT_FOR_VALIDATE = ("sqlalchemy", "alembic", "dask", "distributed", "plotly", "streamlit", "scipy.stats",
                    "scipy.integrate", "collector_model.projects", "collector_model.fieldlogs", "collector_model.studies",
                    "collector_model.workbench", "collector_model.plots", "collector_model.report",
                    "collector_model.cli.design_commands", "collector_model.cli.log_commands",
                    "collector_model.cli.transient_commands", "collector_model.cli.report_commands")
#: The commands' modules and the science under them: listing the commands (``--help``) imports none of them.
COMMAND_MODULES = ("pandas", "scipy", "collector_model.cli.common", "collector_model.cli.study_commands",
                   "collector_model.cli.design_commands", "collector_model.cli.log_commands",
                   "collector_model.cli.project_commands", "collector_model.cli.reproduce_commands",
                   "collector_model.cli.transient_commands", "collector_model.cli.report_commands",
                   "collector_model.inputs", "collector_model.model", "collector_model.identify")


#: ``python -m collector_model`` (as ``-m`` runs it) printing, as the process exits, every module it imported: ``-X
#: importtime`` lists none that ``importlib.import_module`` imports, as the command line imports its commands' modules.
RUN_AND_LIST_MODULES = ("import atexit, runpy, sys\n"
                        "atexit.register(lambda: sys.__stderr__.write('\\nimported: ' + ' '.join(sys.modules) + '\\n'))\n"
                        "runpy.run_module('collector_model', run_name='__main__', alter_sys=True)")


def imported_by(*argv):
    """Every module a real ``python -m collector_model ...`` imported, and what it printed."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-c", RUN_AND_LIST_MODULES, *argv], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return set(re.findall(r"^imported: (.*)$", done.stderr, re.M)[-1].split()), done.stdout


def test_validate_imports_no_database_logs_or_design():
    modules, out = imported_by("validate")
    assert "R2" in out and "collector_model.identify.validation" in modules  # it ran, and the listing is read
    loaded = sorted(m for m in modules if m.startswith(NOT_FOR_VALIDATE))
    assert not loaded, f"validate imported {loaded}"


def test_regression_summary_imports_no_scipy_stats():
    """The map commands' regression summary takes its p-values from scipy.special, as scipy.stats computes them
    (tests/test_analysis.py checks them against scipy.stats.linregress), without scipy.stats' import."""
    modules, out = imported_by("regression", "--engine-speed", "1700:2600:300", "--displacement", "0.2:1:0.4")
    assert "collector_model.studies.analysis" in modules and "p_F" in out
    loaded = sorted(m for m in modules if m.startswith(("scipy.stats", "sqlalchemy", "plotly", "collector_model.fieldlogs")))
    assert not loaded, f"regression imported {loaded}"


def test_listing_the_commands_imports_no_command_module():
    modules, out = imported_by("--help")
    assert "optimise-design" in out and "collector_model.cli.main" in modules
    loaded = sorted(m for m in modules if m.startswith(COMMAND_MODULES))
    assert not loaded, f"--help imported {loaded}"


def test_a_rerun_from_the_cache_starts_no_cluster(tmp_path):
    log, cache, status = tmp_path / "day1.csv", tmp_path / "cache", tmp_path / "status.csv"
    log.write_bytes(fieldlogs.write_log_csv(fieldlogs.synthetic_log(3, 2, sampling_rate_hz=50.0, field="A").log))
    argv = ["logs", "summarize", str(log), "--cache", str(cache), "--status", str(status), "--out", str(tmp_path / "s.csv")]
    assert main(argv) == 0
    assert pd.read_csv(status)["status"].tolist() == ["ok"]
    modules, _ = imported_by(*argv)
    assert pd.read_csv(status)["status"].tolist() == ["unchanged"]
    started = sorted(m for m in modules if m.startswith(("distributed", "dask", "scipy", "asyncio",
                                                         "collector_model.cli.common")))
    assert not started, f"the rerun imported {started[:5]}"


def test_the_design_names_of_studies_are_there_when_asked_for():
    from collector_model import studies
    from collector_model.studies import design

    assert studies.optimise_design is design.optimise_design and "DesignProblem" in studies.__all__
    with pytest.raises(AttributeError, match="no attribute 'optimise'"):
        studies.optimise  # noqa: B018


def test_a_command_parser_adds_its_options_when_its_usage_or_help_is_asked_for():
    from collector_model.cli.main import build_parser

    commands = next(a for a in build_parser()._actions if a.dest == "command")
    assert "--markdown" in commands.choices["reproduce"].format_usage()
    assert "--baseline" in commands.choices["validate"].format_help()
    assert commands.choices["validate"].parse_args(["--load", "measured"]).load == "measured"  # built once, parses


#: The tables' readers, the model and the workspace under them: listing, renaming, copying or deleting stored
#: projects touches the database alone.
NOT_FOR_THE_STORE = ("pandas", "scipy", "pyarrow", "plotly", "dask", "collector_model.inputs", "collector_model.model",
                     "collector_model.identify", "collector_model.workbench", "collector_model.studies",
                     "collector_model.projects.workspace", "collector_model.projects.session")


@pytest.mark.parametrize("action", [["list", "--help"], ["list", "--json"], ["rename", "Field A", "Field B"],
                                    ["duplicate", "Field A", "--name", "Field C"], ["delete", "Field A", "--yes"]])
def test_store_actions_import_neither_the_tables_nor_the_model(action, tmp_path, monkeypatch):
    from collector_model.projects import Store, session

    url = f"sqlite:///{tmp_path / 'projects.sqlite'}"
    monkeypatch.setenv("COLLECTOR_DB_URL", url)
    store = Store(url)
    made = session.create(store, "Field A", session.workspace_from_files({}, None)).id
    modules, out = imported_by("projects", *action)
    names = {i.name for i in store.list()}
    done = {"list": made in out if "--json" in action else "--json" in out, "rename": names == {"Field B"},
            "duplicate": names == {"Field A", "Field C"}, "delete": not names}
    assert done[action[0]] and ("sqlalchemy" in modules) != ("--help" in action)  # it ran, and the listing is read
    loaded = sorted(m for m in modules if m.startswith(NOT_FOR_THE_STORE))
    assert not loaded, f"projects {action[0]} imported {loaded[:5]}"


def test_optimum_imports_no_design_optimiser():
    """Its default minimum flow comes from the Design page's actions, which import the optimiser (scipy.stats) only
    when they run it."""
    modules, out = imported_by("optimum", "--travel-speed", "0.3:0.3:0.1", "--json")
    assert "collector_model.studies.analysis" in modules and '"fuel_rate_kg_per_h"' in out
    loaded = sorted(m for m in modules if m.startswith(("collector_model.studies.design", "scipy.stats", "sqlalchemy",
                                                        "plotly", "collector_model.fieldlogs")))
    assert not loaded, f"optimum imported {loaded}"


#: Imported by no command's ``--help``: the tables' readers, the model, the studies, the figures, the database stack,
#: the log readers and the cluster; a command's options and their defaults come from light modules.
NOT_FOR_HELP = (*NOT_FOR_THE_STORE, "sqlalchemy", "alembic", "distributed", "streamlit", "collector_model.fieldlogs",
                "collector_model.plots", "collector_model.projects", "collector_model.report")
#: The tables' types, whose titles the help of ``projects create`` shows: numpy and the units alone under them.
TABLE_TYPES = ("collector_model.inputs", "collector_model.inputs.dataset_types", "collector_model.inputs.columns",
               "collector_model.inputs.units")
HELPS = [[name] for name in COMMANDS] + [["logs", action] for action in ("summarize", "synth")] + [
    ["projects", action] for action in ("create", "list", "show", "export", "import", "rename", "duplicate", "delete")]


@pytest.mark.parametrize("argv", HELPS, ids=" ".join)
def test_a_commands_help_imports_neither_the_tables_nor_the_model(argv):
    """Its options are added from the command's module, which imports the science where its handler runs it."""
    modules, out = imported_by(*argv, "--help")
    module = COMMANDS[argv[0]][1].partition(":")[0]
    assert f"usage: python -m collector_model {' '.join(argv)}" in out and f"collector_model.cli.{module}" in modules
    allowed = TABLE_TYPES if argv == ["projects", "create"] else ()
    loaded = sorted(m for m in modules if m.startswith(NOT_FOR_HELP) and m not in allowed)
    assert not loaded, f"{' '.join(argv)} --help imported {loaded[:5]}"


def _command(*argv):
    """The parser of ``argv`` (a command, then its action), its options added."""
    parser = build_parser()
    for name in argv:
        parser = next(a for a in parser._actions if a.dest.endswith("command")).choices[name].built()
    return parser


def test_the_defaults_a_commands_help_shows_are_the_sciences():
    """The defaults come from defaults.py and data_dir.py, which the science reads too: equal to what the science
    falls back on without the option."""
    from collector_model.inputs.dataset_types import DATASET_TYPES
    from collector_model.inputs.work_profile import read_work_profile
    from collector_model.studies.engine_sizing import SizingLimits
    from collector_model.studies.limits import DEFAULT_MAX_LOAD_FACTOR, OperatingLimits

    example = inspect.signature(read_work_profile).parameters["source"].default
    design = _command("optimise-design")
    args = design.parse_args(["--vary", "driving.max_travel_speed_m_per_s=0.6:1.4"])
    assert args.max_load_factor == DEFAULT_MAX_LOAD_FACTOR and args.min_stall_margin_s == OperatingLimits().min_stall_margin_s
    assert f"(default {DEFAULT_MAX_LOAD_FACTOR})" in " ".join(design.format_help().split())
    sizing = _command("size-engine").parse_args([])
    assert (sizing.min_torque_reserve, sizing.min_stall_margin_s, sizing.max_sag_rpm) == astuple(SizingLimits())
    assert args.profile == sizing.profile == str(example) and read_work_profile(args.profile).time_share.sum() == pytest.approx(1)
    create = " ".join(_command("projects", "create").format_help().split())
    assert all(f"{dest} F.csv {DATASET_TYPES[key].title.lower()}" in create
               for dest, key in (("--field", "field"), ("--no-load", "no_load"), ("--hst", "hst_reference")))


def test_the_names_of_inputs_are_there_when_asked_for():
    from collector_model import inputs
    from collector_model.inputs import datasets, work_profile

    assert inputs.default_datasets is datasets.default_datasets and "read_csv_text" in dir(inputs)
    assert inputs.read_work_profile is work_profile.read_work_profile and "EXAMPLE_PROFILE" in inputs.__all__
    with pytest.raises(AttributeError, match="no attribute 'read_tables'"):
        inputs.read_tables  # noqa: B018

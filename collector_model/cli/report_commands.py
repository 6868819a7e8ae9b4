"""Command line of the report: ``python -m collector_model report --out report.html [--pdf] ...``.

The report and the tables' readers are imported by the handler: ``report --help`` imports neither.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

from collector_model.cli import common
from collector_model.cli.project_commands import _read, project_workspace
from collector_model.errors import InputError


def report_workspace(args):
    """``(workspace, project name or None)``: ``--project``'s or the defaults', with the files given read as uploads
    against ``--machine``, or else against the machine of the ``--calibration`` file (as the other commands read
    them)."""
    from collector_model.inputs.datasets import DATASET_TYPES
    from collector_model.inputs.spec import MachineSpec
    from collector_model.projects import session
    from collector_model.workbench import state as workbench

    tables = {key: (Path(getattr(args, key)).name, _read(getattr(args, key))) for key in DATASET_TYPES
              if getattr(args, key, None)}
    machine = (Path(args.machine).name, _read(args.machine)) if args.machine else None
    opened = project_workspace(args)
    cal = common.calibration_file(args)
    in_use = opened[1].workbench.datasets.machine if opened else MachineSpec.from_toml()  # the study's
    if machine is None and cal is not None and cal.machine is not None and cal.machine != in_use:
        machine = (f"machine of {Path(args.calibration).name}", cal.machine.to_toml().encode())
    if opened is None:
        ws, name = session.workspace_from_files(tables, machine), None
    else:
        ws, name = opened[1], opened[0].info.name
        wb = ws.workbench
        if machine is not None:
            wb = workbench.apply_machine_spec(wb, machine[1], machine[0])
        for key, (file_name, data) in tables.items():
            wb = workbench.apply_upload(wb, key, data, file_name)
        ws = replace(ws, workbench=wb)
    if ws.workbench.pending:
        raise InputError(f"the files given are not in use together: {ws.workbench.pending}",
                         expected="tables that calibrate with the machine given")
    if args.calibration:
        ws = replace(ws, workbench=workbench.restore_calibration(ws.workbench, _read(args.calibration),
                                                                 Path(args.calibration).name))
    return ws, name


def cmd_report(args):
    from collector_model import report
    from collector_model.inputs.datasets import read_csv_text
    from collector_model.inputs.scenarios import load_scenario
    from collector_model.workbench import reporting

    ws, name = report_workspace(args)
    scenarios = (*ws.scenarios, *(load_scenario(p) for p in args.scenario or ()))
    speeds = None if args.travel_speeds is None else reporting.parse_travel_speeds(args.travel_speeds, "--travel-speeds")
    claims = read_csv_text(args.claims)[0] if args.claims else None
    built = report.build_report(ws.workbench, scenarios, claims=claims, title=args.title or name, travel_speeds=speeds,
                                monte_carlo_draws=args.monte_carlo)
    text = report.render_html(built)
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"report ({len(built.sections)} sections, {len(built.figures)} figures, {len(text) / 2**20:.1f} MiB) -> {args.out}")
    if args.pdf is not None:
        pdf = Path(args.pdf) if args.pdf else Path(args.out).with_suffix(".pdf")
        try:
            pdf.write_bytes(report.html_to_pdf(text))
        except report.PdfUnavailable as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(f"PDF -> {pdf}")
    return 0


def add_report(p):
    """Add the options and handler of ``report`` to its parser (the main command line's)."""
    common.add_dataset_options(p)
    p.add_argument("--calibration", metavar="C.json", help="calibration file to report (default: identified from the data)")
    p.add_argument("--scenario", action="append", metavar="S.toml",
                   help="a scenario to compare (repeatable; after the project's scenarios)")
    p.add_argument("--travel-speeds", metavar="V1,V2,...",
                   help="named travel speeds of the optimum tables [m/s] (default: 2/9 to 6/9 of the machine's top "
                        "speed at its reference engine speed, 0.2, 0.3, 0.4, 0.5, 0.6 on the study's)")
    p.add_argument("--monte-carlo", type=int, default=200, metavar="N",
                   help="draws of the parameters' uncertainty bands (default 200; 0 for none)")
    p.add_argument("--claims", metavar="CLAIMS.csv",
                   help="the article's findings as reproduced (columns key, section, statement, published, computed, "
                        "tolerance, unit, verdict, reason), reported for the study's machine")
    p.add_argument("--title", help="title of the report (default: the project's name)")
    p.add_argument("--out", required=True, metavar="report.html", help="write the HTML report here")
    p.add_argument("--pdf", nargs="?", const="", metavar="report.pdf",
                   help="also print it to PDF with headless Chromium (default name: --out with .pdf)")
    p.set_defaults(func=cmd_report)

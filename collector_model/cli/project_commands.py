"""Command line of stored projects: ``python -m collector_model projects ...`` and ``--project`` on the studies.

The database is the dashboard's (``COLLECTOR_DB_URL``, else the SQLite file in the user's data
directory), so a project made here opens in the dashboard by its id and the other way round. The database stack
(SQLAlchemy, Alembic) is imported by the commands that open the store, not by every command that offers ``--project``;
the tables' readers (pandas, the model, scipy) by the commands that read tables or a project's workspace, not by
``projects list``, ``rename``, ``duplicate`` or ``delete``.
"""

from __future__ import annotations

import functools
import json
import os
import shlex
import stat
import sys
from dataclasses import replace
from pathlib import Path

from collector_model.errors import InputError
from collector_model.files import read_regular_bytes, write_file

#: ``projects create`` option -> dataset key.
TABLE_OPTIONS = {"field": "field", "hydraulic": "hydraulic", "no_load": "no_load", "full_load": "full_load",
                 "hst": "hst_reference"}
#: Dataset key -> the studies' option naming its table (``--no-load``).
TABLE_OPTION_NAMES = {"field": "field", "hydraulic": "hydraulic", "no_load": "no-load", "full_load": "engine-full-load",
                      "hst_reference": "hst-reference"}


def _read(path, max_bytes=None):
    """A regular file's bytes; a FIFO, a device or a folder is refused before anything is read (it could block or
    never end), as is a file above ``max_bytes``."""
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise InputError("not a regular file (a folder, pipe or device)", file=str(path), expected="a file")
        if max_bytes is not None and info.st_size > max_bytes:
            raise InputError(f"the file has {info.st_size:,} bytes", file=str(path), expected=f"at most {max_bytes:,}")
        return read_regular_bytes(path, str(path))
    except OSError as exc:
        raise InputError(f"cannot read the file ({exc.strerror})", file=str(path), expected="a readable file") from None


def open_store(url=None):
    """The projects' store (:func:`collector_model.projects.store.open_store`), imported when a command needs it."""
    from collector_model.projects.store import open_store

    return open_store(url)


@functools.lru_cache(maxsize=4)
def _opened(url, name_or_id):
    from collector_model.projects import session

    store = open_store(url)
    return session.open_project(store, store.find(name_or_id).id)


def project_workspace(args):
    """``(OpenProject, Workspace)`` of ``--project``, or None without it (read once per command)."""
    name = getattr(args, "project", None)
    if not name:
        return None
    from collector_model.projects.store import default_url

    return _opened(default_url(), name)


def tables_given(args):
    from collector_model.inputs.datasets import DATASET_TYPES

    return any(getattr(args, key, None) for key in (*DATASET_TYPES, "machine"))


def project_calibration(args):
    """The calibration in use in ``--project``, unless tables given on the command line replace the project's."""
    opened = project_workspace(args)
    if opened is None or tables_given(args):
        return None
    return opened[1].workbench.calibration


def save_calibration(args, ds):
    """``calibrate --project``: recalibrate the project on ``ds`` with the options given, as the dashboard's
    Recalibrate does (manual overrides kept), and save it as the project's next version."""
    from collector_model.inputs.datasets import DATASET_TYPES, settled_units
    from collector_model.projects import Upload, session
    from collector_model.workbench import state as workbench

    current, ws = project_workspace(args)
    wb = workbench.build(ds, args.willans_source, args.hydraulic_engine_power,
                         workbench.active_overrides(ws.workbench.calibration))
    uploads = {key: Upload(key, ds.sources[key], _read(getattr(args, key)),
                           unit_overrides=settled_units(getattr(ds, key)))  # --unit, as the Data page records it
               for key in DATASET_TYPES if getattr(args, key, None)}
    # the options and the calibration are what the command sets: changed elsewhere meanwhile, they conflict
    saved = session.save(open_store(), current, replace(ws, workbench=wb, uploads={**ws.uploads, **uploads}),
                         asserted=("options", "calibration"))
    _opened.cache_clear()
    merged = f" (merged with what was saved meanwhile: {saved.merged})" if saved.merged else ""
    if saved.unchanged:
        print(f"project '{saved.info.name}' ({saved.id}) unchanged: version {saved.version} holds this calibration{merged}")
    else:
        print(f"saved in project '{saved.info.name}' ({saved.id}) as version {saved.version}{merged}")


def _print_info(info, extra=""):
    print(f"{info.id}  v{info.version:<4d} {info.updated_at:%Y-%m-%d %H:%M}  {info.name}{extra}")


def _info_doc(info):
    return {"id": info.id, "name": info.name, "version": info.version, "created_at": info.created_at.isoformat(),
            "updated_at": info.updated_at.isoformat()}


def cmd_create(args):
    from collector_model.inputs.datasets import DATASET_TYPES, check_unit_given, match_columns, read_csv_text
    from collector_model.projects import session

    tables = {key: (Path(getattr(args, opt)).name, _read(getattr(args, opt)))
              for opt, key in TABLE_OPTIONS.items() if getattr(args, opt)}
    for key, (name, data) in tables.items():  # a unit the header leaves open is asked, never assumed
        for column, header in match_columns(read_csv_text(data, name)[0].columns, DATASET_TYPES[key]).items():
            check_unit_given(column, header, name, f"the project created without the table, then `calibrate --project "
                             f"{shlex.quote(args.name)} --{TABLE_OPTION_NAMES[key]} FILE --unit {{column}}=UNIT`")
    machine = (Path(args.machine).name, _read(args.machine)) if args.machine else None
    opened = session.create(open_store(), args.name, session.workspace_from_files(tables, machine))
    print(opened.id)
    return 0


def cmd_list(args):
    items = open_store().list()
    if args.json:
        print(json.dumps([_info_doc(i) for i in items], indent=2))
    elif not items:
        print("no projects (create one with `projects create NAME`)", file=sys.stderr)
    for info in [] if args.json else items:
        _print_info(info)
    return 0


def cmd_show(args):
    from collector_model.projects import session

    store = open_store()
    current, ws = session.open_project(store, store.find(args.project).id)
    wb, history = ws.workbench, store.history(current.id)
    doc = {**_info_doc(current.info), "sources": dict(wb.datasets.sources),
           "willans_source": wb.willans_source, "hydraulic_engine_power": wb.hydraulic_engine_power,
           "calibration_restored_from": wb.restored_from, "overridden": list(wb.calibration.overridden),
           "scenarios": [s.name for s in ws.scenarios],
           "history": [{"version": h.version, "saved_at": h.saved_at.isoformat(), "change": h.change} for h in history]}
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    _print_info(current.info)
    for key, source in doc["sources"].items():
        print(f"  {key}: {source}")
    cal = wb.calibration
    print(f"  calibration: eta_h = {cal.hydraulic_efficiency:.4f}, HST factor = {cal.hst.correction_factor:.4f}"
          + (f", overridden: {', '.join(cal.overridden)}" if cal.overridden else "")
          + (f", restored from {wb.restored_from}" if wb.restored_from else ""))
    print(f"  scenarios: {', '.join(doc['scenarios'])}")
    print("  calibration history:")
    for h in history:
        print(f"    v{h.version} {h.saved_at:%Y-%m-%d %H:%M:%S}  {h.change}")
    return 0


def cmd_export(args):
    from collector_model.projects import project_zip

    store = open_store()
    info = store.find(args.project)
    write_file(args.out, project_zip.export_zip(store.load(info.id), store.history(info.id)))
    print(f"{info.name} ({info.id}, version {info.version}) -> {args.out}")
    return 0


def cmd_import(args):
    from collector_model.projects import project_zip
    from collector_model.projects.store import AlreadyImported

    try:
        info = project_zip.import_zip(open_store(), _read(args.zip, project_zip.MAX_ZIP_BYTES), Path(args.zip).name, args.name)
    except AlreadyImported as exc:  # importing is idempotent: the project the zip made before
        print(f"note: {exc}", file=sys.stderr)
        info = exc.earlier
    print(info.id)
    return 0


def cmd_rename(args):
    store = open_store()
    _print_info(store.rename(store.find(args.project).id, args.name))
    return 0


def cmd_duplicate(args):
    store = open_store()
    print(store.duplicate(store.find(args.project).id, args.name).id)
    return 0


def cmd_delete(args):
    store = open_store()
    info = store.find(args.project)
    if not args.yes:
        if not sys.stdin.isatty():
            raise InputError(f"deleting project '{info.name}' needs confirmation", expected="--yes")
        if input(f"Delete project '{info.name}' ({info.id}) and its history? [y/N] ").strip().lower() not in ("y", "yes"):
            print("not deleted")
            return 1
    store.delete(info.id)
    print(f"deleted {info.name} ({info.id})")
    return 0


def add_project_option(parser):
    """``--project NAME_OR_ID`` on a study command: the project's tables and calibration in use."""
    parser.add_argument("--project", metavar="NAME_OR_ID",
                        help="use a stored project's tables and calibration (tables given here replace its tables)")


def _add_create(c):
    """The options of ``projects create``, added when it is parsed: their help names the tables' types (their
    module imports numpy and the units alone; the tables' readers, pandas and the model are the handler's)."""
    from collector_model.inputs.dataset_types import DATASET_TYPES

    c.add_argument("name")
    for opt, key in TABLE_OPTIONS.items():
        c.add_argument(f"--{opt.replace('_', '-')}", dest=opt, metavar="F.csv", help=DATASET_TYPES[key].title.lower())
    c.add_argument("--machine", metavar="M.toml", help="machine specification (layout of data/machine_spec.toml)")
    c.set_defaults(func=cmd_create)


def add_projects(p):
    """Add the actions of ``projects`` (create, list, show, ...) to its parser (the main command line's)."""
    psub = p.add_subparsers(dest="projects_command", required=True, metavar="ACTION")

    psub.add_parser("create", help="a new project from the defaults and the files given; prints its id",
                    build=_add_create)

    c = psub.add_parser("list", help="every project, the most recently saved first")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_list)

    c = psub.add_parser("show", help="a project's tables, calibration, scenarios and calibration history")
    c.add_argument("project", metavar="NAME_OR_ID")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_show)

    c = psub.add_parser("export", help="a project as a zip (tables, machine, calibration, scenarios, manifest)")
    c.add_argument("project", metavar="NAME_OR_ID")
    c.add_argument("--out", required=True, metavar="P.zip")
    c.set_defaults(func=cmd_export)

    c = psub.add_parser("import", help="a project zip as a new project; prints its id")
    c.add_argument("zip", metavar="P.zip")
    c.add_argument("--name", help="name of the new project (default: the exported name)")
    c.set_defaults(func=cmd_import)

    c = psub.add_parser("rename", help="rename a project")
    c.add_argument("project", metavar="NAME_OR_ID")
    c.add_argument("name")
    c.set_defaults(func=cmd_rename)

    c = psub.add_parser("duplicate", help="a copy of a project under a new id; prints it")
    c.add_argument("project", metavar="NAME_OR_ID")
    c.add_argument("--name", help="name of the copy (default: NAME (copy))")
    c.set_defaults(func=cmd_duplicate)

    c = psub.add_parser("delete", help="delete a project and its history")
    c.add_argument("project", metavar="NAME_OR_ID")
    c.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    c.set_defaults(func=cmd_delete)

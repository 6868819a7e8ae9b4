"""Streamlit helpers shared by the pages (not a page itself: its name starts with an underscore)."""

from __future__ import annotations

import contextlib
import functools
import gc
import json
import logging
import runpy
import threading
from pathlib import Path

import streamlit as st

from collector_model import export, plots
from collector_model.errors import USER_ERRORS, InputError
from collector_model.identify.calibration import Calibration
from collector_model.identify.machine import machine_mismatch
from collector_model.inputs.datasets import DATASET_TYPES
from collector_model.model.simulation import Scenario
from collector_model.safe_text import markdown_text as safe
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting, staging
from collector_model.workbench import reproduction_workbench as RW
from collector_model.workbench import state as workbench
from collector_model.workbench import study_workbench as SW
from collector_model.workbench import validation_workbench as VW

STATE_KEY = "workbench"
#: How many workspaces this session has put on screen (pages._projects counts them); part of the key of every
#: widget that shows a stored value, so that a widget the browser still holds never shows an older one.
SHOWN_KEY = "workspaces_shown"
FLASH_KEY = "flash_messages"
APP_PATH = Path(__file__).resolve().parent.parent / "app.py"
_ROUTER = threading.local()  # each session's script runs in its own thread
_LOG = logging.getLogger(__name__)


#: Page runs in progress in this process (every session's), and the condition the warm-up waits on between steps.
_PAGE_RUNS = threading.Condition()
_RUNNING = []


@contextlib.contextmanager
def routed():
    """Mark the page run that ``app.py`` starts through ``st.navigation`` (counted while it runs: :func:`warm_up`)."""
    _ROUTER.active = True
    with _PAGE_RUNS:
        _RUNNING.append(threading.get_ident())
    try:
        yield
    finally:
        _ROUTER.active = False
        with _PAGE_RUNS:
            _RUNNING.remove(threading.get_ident())
            _PAGE_RUNS.notify_all()


@contextlib.contextmanager
def error_boundary(where):
    """Show whatever ``where`` (the sidebar or a page) raises as one message, with the way back.

    Streamlit's own stop and rerun signals are BaseExceptions and pass through. The state is kept;
    the reset button puts the default data and calibration in use, so no file can lock a session.
    """
    try:
        yield
    except Exception as exc:  # the dashboard's boundary: a message, never a traceback
        detail = str(exc) if isinstance(exc, USER_ERRORS) else f"{type(exc).__name__}: {exc}"
        st.error(safe(f"The {where} could not be shown: {detail}"))
        if st.button("Reset to the default data and calibration", key=f"reset_after_error_{where}",
                     icon=":material/restart_alt:"):
            st.session_state[STATE_KEY] = default_workbench()
            flash("The default data and calibration are in use.")
            st.rerun()


def require_router():
    """Make sure a page runs through ``app.py`` (page config, session state, sidebar, navigation).

    Until the entry script has called ``st.navigation`` once in a server process, Streamlit treats
    a ``pages/`` folder the legacy way and runs a page file requested by URL directly. Such a run
    executes the entry script in its place, which routes to the same page through
    ``st.navigation`` (in the same run, so widget clicks of this run are kept), then stops.
    """
    if getattr(_ROUTER, "active", False):
        return
    runpy.run_path(str(APP_PATH), run_name="__main__")
    st.stop()


@st.cache_data(show_spinner=False)
def default_workbench():
    """The embedded datasets and their calibration, computed once per server process (shared by every session)."""
    return workbench.initial_workbench()


def ensure_state():
    """Put the default datasets and their calibration into the session on first use."""
    if STATE_KEY not in st.session_state:
        st.session_state[STATE_KEY] = default_workbench()


def shown_generation():
    """The count of workspaces put on screen so far (:data:`SHOWN_KEY`), for widget keys."""
    return st.session_state.get(SHOWN_KEY, 0)


def get_workbench() -> workbench.Workbench:
    ensure_state()
    return st.session_state[STATE_KEY]


STAGED_RECORDS_KEY = "staged_upload_records"
#: ``persist_hook(wb, staged, record)`` saves a new state in the session's project; pages._projects, which
#: imports this module, sets it (a callback keeps the two modules out of an import cycle). app.py imports
#: pages._projects before any page runs.
persist_hook = None


def set_workbench(wb, save=True, **record):
    """Put a new state in use and, with ``save``, save it in the session's project (``record``: the upload or
    log summary it came from, see :func:`pages._projects.persist`).

    A state with staged uploads not in use yet (``wb.pending``) is not saved: its upload is kept aside and
    recorded with the version saved once the staged set is consistent with its machine.
    """
    st.session_state[STATE_KEY] = wb
    staged = st.session_state.setdefault(STAGED_RECORDS_KEY, {})
    if wb.pending:
        if record.get("upload") is not None:
            staged[record["upload"].key] = record["upload"]
        return
    if save and persist_hook is not None:
        persist_hook(wb, staged, record)
    staged.clear()


def apply_action(action, working, success, unchanged="The data and calibration in use are unchanged.", **record):
    """Run ``action()`` (returning a new Workbench) under a spinner; on InputError show it and keep the state,
    else put the new state in use (saved, with ``record``), queue ``success`` (text, or a function of the new
    state) and rerun."""
    try:
        with st.spinner(working):
            new = action()
    except USER_ERRORS as exc:
        show_error(exc)
        st.caption(unchanged)
        return
    set_workbench(new, **record)
    flash(success(new) if callable(success) else success)
    st.rerun()


def upload_bytes(uploaded, slot):
    """The bytes of a file uploaded into ``slot``, once the size the browser reported is within the slot's budget
    (:func:`~collector_model.workbench.staging.check_upload_size`; raises InputError before reading otherwise)."""
    staging.check_upload_size(slot, uploaded.name, uploaded.size)
    return uploaded.getvalue()


#: The MIME type of an uploader's first extension. Listed beside the extensions (the browser then offers files of
#: either), it also makes Streamlit's server hand over a file of another name, which it would otherwise refuse with
#: an exception box before the page runs, so that :func:`file_uploader` refuses it with a message instead.
UPLOAD_MIME_TYPES = {"csv": "text/csv", "toml": "application/toml", "json": "application/json", "zip": "application/zip"}


def file_uploader(label, type, **kwargs):
    """``st.file_uploader`` for files ending in one of ``type`` (extensions, no dot), the browser filtering on them.

    A file of another name (sent without the browser's filter) is not read: one message names it and the
    extensions expected, and the uploader returns as if it had not been given (the data in use are kept).
    """
    got = st.file_uploader(label, type=[*type, UPLOAD_MIME_TYPES[type[0]]], **kwargs)
    files = got if isinstance(got, list) else [] if got is None else [got]
    endings = tuple(f".{t}" for t in type)
    wrong = [f for f in files if not f.name.lower().endswith(endings)]
    shown = ", ".join(endings[:-1]) + (" or " if len(endings) > 1 else "") + endings[-1]
    for f in wrong:
        show_error(InputError(f"not read: this field takes files ending in {shown}; the data in use are unchanged",
                              file=f.name))
    if isinstance(got, list):
        return [f for f in got if f not in wrong]
    return None if wrong else got


def show_error(error):
    """An error message (an exception or text, user content included) shown as plain text."""
    st.error(safe(str(error)))


def flash(message, kind="success"):
    """Queue a message shown at the top of the next page run (survives ``st.rerun``)."""
    st.session_state.setdefault(FLASH_KEY, []).append((kind, message))


def show_flash():
    # Messages go in a container that is always there, so that they never move the widgets below: a widget
    # that moves is made anew in the browser, and a file being uploaded into it meanwhile would be lost.
    box = st.container()
    for kind, message in st.session_state.pop(FLASH_KEY, []):
        getattr(box, kind)(message)


def page_header(title, intro=None):
    """Title, intro and queued messages; call first on every page (it also routes the page through app.py)."""
    require_router()
    st.title(title)
    if intro:
        st.caption(intro)
    show_flash()


def data_warnings():
    """Unit cross-checks the data in use trips, each naming its column (on the pages that use the data)."""
    box = st.container()  # always there, as for show_flash
    for w in get_workbench().warnings:
        box.warning(safe(w["message"]).replace(safe(w["column"]), f"`{w['column']}`", 1), icon=":material/straighten:")


def sidebar_status():
    """Data sources and calibration status in the sidebar, on every page."""
    wb = get_workbench()
    with st.sidebar:
        st.subheader("Data in use")
        for key, dtype in DATASET_TYPES.items():
            source = str(wb.datasets.sources.get(key, ""))
            tag = " (reconstructed)" if "reconstructed" in source.lower() else ""
            st.caption(f"**{dtype.title}**{tag}: {safe(source.removeprefix('default: '))}")
        st.caption(f"**Machine specification**: {safe(str(wb.datasets.sources.get('machine', '')).removeprefix('default: '))}")
        staged = [up.name for key, up in wb.uploads.items() if wb.uploads_in_use.get(key) is not up]
        if wb.pending and staged:
            st.caption(f"**Staged, not in use yet**: {safe(', '.join(staged))}")
        st.subheader("Calibration")
        if wb.restored_from:
            st.caption(f"restored from file {safe(wb.restored_from)}")
        else:
            st.caption(f"identified from the data (Willans source: {wb.willans_source}, "
                       f"hydraulic engine power: {wb.hydraulic_engine_power})")
        if wb.calibration.overridden:
            st.warning("Overridden by hand: " + safe(", ".join(wb.calibration.overridden)))
        if wb.pending:
            st.warning("Staged uploads are not in use yet (see the Data page).")
        borrowed = wb.datasets.borrowed_tables()
        if borrowed:
            st.caption("Still the study's defaults with this machine: " + safe(", ".join(borrowed)))
        mismatch = machine_mismatch(wb.calibration, wb.datasets.machine)
        if mismatch:
            st.warning(safe(mismatch.split(" (")[0]) + ": see the Calibration page.")
        st.caption(f"Calibration digest `{reporting.calibration_digest(wb.calibration)}`: downloads carry it in "
                   "their file names, figures in their captions.")


def scenario_number(container, name, value=None, **kwargs):
    """A number input for a Scenario field: label, bounds, step and format from its metadata and widget format;
    ``value`` defaults to the baseline scenario's."""
    label, lo, hi, step, fmt, _help = SW.SCENARIO_NUMBERS[name]
    return container.number_input(label, min_value=lo, max_value=hi, value=scenario_value(name, value), step=step,
                                  format=fmt, **kwargs)


def scenario_value(name, value=None):
    """The initial value of :func:`scenario_number` ``name``: ``value`` (default: the baseline scenario's) within the
    field's bounds."""
    _label, lo, hi, *_ = SW.SCENARIO_NUMBERS[name]
    value = getattr(Scenario(), name) if value is None else value
    return min(max(float(value), lo), hi)


# ---------------------------------------------------------------------------------------------
# Downloads
# ---------------------------------------------------------------------------------------------


def provenance():
    """Provenance (datasets, calibration digest, today) of everything the page shows."""
    return reporting.workbench_provenance(get_workbench())


@functools.lru_cache(maxsize=32)
def _png_from_json(fig_json, scale):
    return export.figure_png_bytes(json.loads(fig_json), scale=scale)


def png_button(fig, key, full=None):
    """Server-side "Download PNG" (kaleido) of ``fig``, or of the figure ``full()`` builds on click (at full
    resolution, where ``fig`` is thinned for display); the install hint in its place when no browser is available."""
    problem = export.png_export_problem()
    if problem:
        st.info(f"Download PNG is unavailable on this server. {problem}", icon=":material/image_not_supported:")
        return
    name = export.safe_filename(plots.export_name(fig)) + ".png"
    full = full or (lambda: fig)
    st.download_button("Download PNG", data=lambda: _png_from_json(full().to_json(), export.PNG_SCALE), file_name=name,
                       mime="image/png", key=f"png_{key}", on_click="ignore", icon=":material/image:",
                       help=f"High-resolution PNG ({export.PNG_SCALE}x) rendered on the server, captioned with "
                            "the data, the calibration and the date")


KEPT_FIGURES_KEY = "kept_figures"


def figure_inputs(*values):
    """What a figure of the data and calibration in use depends on, with ``values`` (plain values: widget settings),
    for :func:`show_figure`'s ``inputs``."""
    return workbench_figure_inputs(get_workbench(), *values)


def workbench_figure_inputs(wb, *values):
    """:func:`figure_inputs` of the workbench ``wb`` (the warm-up's, outside any session)."""
    return (wb.token, wb.calibration_json, wb.willans_source, wb.hydraulic_engine_power, *values)


#: Figures the server's warm-up built for the default workspace's first visits, by ``(key, inputs, caption)``:
#: every session showing that figure with those inputs and caption starts from it (a figure is never changed once
#: kept, so sessions can share it).
_WARMED_FIGURES = {}


def warm_figure(build, key, inputs, wb):
    """Build the figure :func:`kept_figure` keeps under ``key`` for ``inputs`` in a session of the workbench ``wb``
    (captioned and thinned the same way), for every session's first visit (the warm-up's, outside any session)."""
    caption = reporting.workbench_provenance(wb).caption
    _WARMED_FIGURES[(key, inputs, caption)] = plots.thinned(plots.add_caption(build(), caption))


def kept_figure(build, key, inputs):
    """The figure ``build()`` makes, captioned (:func:`~collector_model.plots.add_caption`) and with its heat maps
    thinned to what the screen shows (:func:`~collector_model.plots.thinned`), kept in the session under ``key``:
    built again only when ``inputs`` (plain values it depends on, such as :func:`figure_inputs`) or the caption
    change, and not at all when the server's warm-up built it (:func:`warm_figure`)."""
    caption = provenance().caption
    kept = st.session_state.setdefault(KEPT_FIGURES_KEY, {})
    token = (inputs, caption)
    if key not in kept or kept[key][0] != token:
        warmed = _WARMED_FIGURES.get((key, *token))
        kept[key] = (token, warmed if warmed is not None else plots.thinned(plots.add_caption(build(), caption)))
    return kept[key][1]


def show_figure(fig, key, inputs=None, on_demand=None):
    """A figure captioned with its provenance, with modebar PNG export and a server-side PNG download button.

    The caption is part of the figure (added in place, :func:`~collector_model.plots.add_caption`), so a PNG saved
    either way says where it came from. ``fig`` is a figure the page owns, or a function building one, kept
    (:func:`kept_figure` with ``inputs``); the PNG download of a figure thinned for display builds it again at
    full resolution, on click. With ``on_demand`` (a label), the figure is drawn only while an expander of that
    label is open (:func:`on_demand_box`).
    """
    if on_demand is not None:
        with on_demand_box(on_demand, key) as box:
            if box.open:
                show_figure(fig, key, inputs)
        return
    caption = provenance().caption
    full = None
    if callable(fig):
        build, fig = fig, kept_figure(fig, key, inputs)
        if (fig.layout.meta or {}).get("thinned"):
            full = lambda: plots.add_caption(build(), caption)  # noqa: E731
    else:
        plots.add_caption(fig, caption)
    st.plotly_chart(fig, config=plots.plotly_config(fig), key=f"fig_{key}", width="stretch")
    png_button(fig, key, full)


def on_demand_box(label, key, icon=":material/insert_chart:"):
    """A collapsed expander whose content the page draws only while it is open (its ``open``; opening it reruns the
    page): for secondary figures, each of which costs the browser a few tenths of a second on every page switch,
    and for tables of analyses that take long to compute.
    Its state is ``st.session_state[on_demand_key(key)]``."""
    return st.expander(label, key=on_demand_key(key), on_change="rerun", icon=icon)


def on_demand_key(key):
    """The session-state key of the :func:`on_demand_box` of the figure ``key`` (True while it is open)."""
    return f"open_fig_{key}"



_WARM_UP_LOCK = threading.Lock()
_WARM_UP_STARTED = []


def start_warm_up(*steps):
    """Once per server process, in a background thread (:func:`warm_up` of ``steps``): called after the first run of a
    page, while the browser draws it, so that the first page with a figure does not wait for plotly's set-up, nor the
    first visit of a page for the analyses of the default workspace."""
    with _WARM_UP_LOCK:
        if _WARM_UP_STARTED:
            return
        _WARM_UP_STARTED.append(threading.Thread(target=warm_up, args=steps, name="server-warm-up", daemon=True))
    _WARM_UP_STARTED[0].start()


def warm_up(*steps):
    """Build a small figure of every kind (:func:`~collector_model.plots.warm_up`), then run ``steps`` (app.py gives
    :func:`pages._studies.warm_up_first_visits`, which fills the caches of the default workspace's first visits). A
    failure is logged at debug level and ends the warm-up: the page then computes what is missing when it is visited,
    as without one. Each step waits until no page runs (a step in the server's one interpreter would slow it down),
    and what it leaves alive is then frozen (:func:`freeze_survivors`)."""
    for step in (plots.warm_up, *steps):
        _wait_for_no_page_run()
        try:
            step()
        except Exception:  # the warm-up only saves time; it never stops a page
            _LOG.debug("Warm-up stopped at %s", step.__name__, exc_info=True)
            return
        _wait_for_no_page_run()
        freeze_survivors()


def _wait_for_no_page_run():
    with _PAGE_RUNS:
        _PAGE_RUNS.wait_for(lambda: not _RUNNING)


def freeze_survivors():
    """Collect the garbage, then hide every object still alive from the garbage collector (:func:`gc.freeze`).

    Streamlit collects garbage after every run of a page (``runner.postScriptGC``), holding the interpreter while it
    walks every object alive: the libraries' modules, and the warm-up's figures and caches, about 170,000 objects and
    0.15-0.26 s on this server, during which the browser gets nothing. Those objects live as long as the server, so
    they need not be walked again; a run's collection then walks what was made since. An object frozen is still freed
    when its last reference goes; only a reference cycle among frozen objects would outlive its use (the caches and
    sessions alive at the warm-up, once)."""
    gc.collect()
    gc.freeze()


def csv_bytes_on_click(df, metadata):
    """A callable rendering ``df`` (a table, or a callable returning one) as CSV with ``metadata`` when called.

    Download buttons take it as their data: the CSV is rendered when the user clicks, not on every run of
    the page (a 300,000-row table takes seconds). It captures plain values only, since Streamlit calls it
    outside the page's run.
    """
    return lambda: export.csv_bytes(df() if callable(df) else df, metadata=metadata)


def csv_button(df, file_name, key, label="Download CSV"):
    """Download a table as CSV (formula injection neutralised), rendered on click; ``df`` may be a callable.

    The file starts with its provenance as ``# key: value`` lines (read back with ``pandas.read_csv(f,
    comment="#")``); its name carries the calibration digest and the date too.
    """
    prov = provenance()
    st.download_button(label, data=csv_bytes_on_click(df, prov.metadata()),
                       file_name=export.safe_filename(prov.file_name(file_name)), mime="text/csv",
                       key=f"csv_{key}", on_click="ignore", icon=":material/download:", help=f"CSV: {safe(prov.caption)}")


def table(df, file_name, key, label="Download CSV", na_rep=None, **kwargs):
    """A table with its CSV download below; ``na_rep`` shows missing numbers as that text (the CSV keeps them blank)."""
    st.dataframe(df if na_rep is None else reporting.display_frame(df, na_rep), hide_index=True, **kwargs)
    csv_button(df, file_name, key, label)


# ---------------------------------------------------------------------------------------------
# Cached analyses (keyed on plain values: calibration JSON text, dataset fingerprint, grid numbers)
# ---------------------------------------------------------------------------------------------


@st.cache_data(show_spinner="Simulating the field conditions...", max_entries=32)
def cached_validation(cal_json, token, _field, load="representative"):
    """Validation of a calibration (JSON) on the field table identified by ``token``, each condition ``load``-ed."""
    return AW.validation_result(Calibration.from_json(cal_json), _field, load)


@st.cache_data(show_spinner=False, max_entries=16)
def cached_load_comparison(cal_json, token, _field):
    """Metrics with the representative and with the measured load of the field table identified by ``token``."""
    return RW.load_comparison(Calibration.from_json(cal_json), _field)


@st.cache_data(show_spinner="Simulating the maps...", max_entries=12)
def cached_maps(cal_json, axis, engine_speed_range_rpm, second_range, resolution, optimal_speed_range_rpm,
                pump_pressure_bar, sprocket_torque_nm, envelope=None, min_flow_l_per_min=0.0, min_stall_margin_s=0.0,
                droop_key=None):
    """Both maps and their optimal curves for a calibration (JSON) and grid parameters (a stall margin with the
    governor droop's :func:`~collector_model.workbench.validation_workbench.droop_key`)."""
    request = AW.MapRequest(axis, tuple(engine_speed_range_rpm), tuple(second_range), int(resolution),
                                   tuple(optimal_speed_range_rpm), pump_pressure_bar, sprocket_torque_nm,
                                   float(min_flow_l_per_min), float(min_stall_margin_s),
                                   None if droop_key is None else VW.droop_from_key(droop_key))
    return AW.compute_maps(Calibration.from_json(cal_json), request, envelope)


"""Data: upload, map, convert and validate the five input tables; templates and defaults."""

import functools

import pandas as pd
import streamlit as st

from collector_model.errors import InputError
from collector_model.inputs.datasets import DATASET_TYPES, DEFAULT_FUEL_DENSITY_KG_PER_L, template_csv
from collector_model.workbench import state as workbench
from collector_model.workbench.upload_report import upload_report
from pages import _shared as S
from pages._projects import Upload

NOT_IN_FILE = "(not in the file)"
#: Rows of a table in use shown on the page: each run sends them to the browser (300,000 rows take a second).
SHOWN_ROWS = 1000

S.page_header(
    "Data",
    "Each table is read from CSV (comma, semicolon or tab separated; decimal comma accepted), its columns matched "
    "to the model's names and converted to canonical units. Uploads are staged: the machine specification and "
    "the tables are read together, against the machine, and the model is recalibrated as soon as the set is "
    "consistent, whatever the order of the uploads. A file with a problem is refused with the file, column and "
    "row named, and the data in use stays as it was.",
)
S.data_warnings()


def schema_frame(dtype):
    return pd.DataFrame([{
        "column": c.name, "required": "yes" if c.required else "no", "description": c.description,
        "also matched": ", ".join(c.synonyms),
    } for c in dtype.columns])


def restore_default(key):
    try:
        S.set_workbench(workbench.restore_default(S.get_workbench(), key))
    except InputError as exc:
        S.flash(f"Default table not restored: {S.safe(exc)}", "error")
    else:
        S.flash(f"Default {DATASET_TYPES[key].title.lower()} restored and the model recalibrated.")


def show_report(report):
    """What the upload did: columns and units, rows, calibration changes and their sources."""
    with st.expander("What this upload did", expanded=True):
        st.markdown("**Columns read** (header -> column, unit -> factor to the canonical unit)")
        st.dataframe(report.columns, hide_index=True)
        st.caption(f"Rows: {report.rows_read} read, {report.rows_kept} kept, {report.rows_read - report.rows_kept} "
                   "dropped" + (f" ({S.safe('; '.join(report.dropped))})" if report.dropped else ""))
        st.markdown("**Calibration parameters** (old -> new, and the source behind each)")
        st.dataframe(report.parameters, hide_index=True)
        for text in report.warnings:
            st.warning(S.safe(text), icon=":material/swap_horiz:")


PREVIEWS_KEY = "upload_previews"


def read_preview(uploaded, key):
    """``(bytes, preview)`` of the file in the uploader of table ``key``, read once per file: the uploader keeps it
    over the page's reruns, and a large table takes seconds to parse (raises InputError, once per file too)."""
    previews = st.session_state.setdefault(PREVIEWS_KEY, {})
    if previews.get(key, (None,))[0] != uploaded.file_id:
        try:
            data = S.upload_bytes(uploaded, key)
            previews[key] = (uploaded.file_id, data, workbench.preview_upload(data, uploaded.name, key))
        except InputError as exc:
            previews[key] = (uploaded.file_id, exc)
    if isinstance(previews[key][1], InputError):
        raise previews[key][1]
    return previews[key][1:]


def upload_section(key, dtype):
    uploaded = S.file_uploader(f"Upload {dtype.title.lower()} (CSV or Parquet)", type=["csv", "txt", "tsv", "parquet"],
                                key=f"upload_{key}", help="One header row, one row per record (a Parquet table: one "
                                "column per quantity, as `logs summarize` writes). Use the template for the layout.")
    if uploaded is None:
        st.session_state.get(PREVIEWS_KEY, {}).pop(key, None)
        return
    name = uploaded.name
    attempt_key = f"attempt_{key}"
    try:
        data, preview = read_preview(uploaded, key)
    except InputError as exc:
        S.show_error(exc)
        st.caption("The data and calibration in use are unchanged.")
        return
    st.markdown(f"**Preview of {S.safe(preview.name)}** ({len(preview.raw)} rows, {preview.raw.shape[1]} columns)")
    st.dataframe(preview.raw.head(50), hide_index=True, height=220)

    headers = [str(h) for h in preview.raw.columns]
    options = [NOT_IN_FILE, *headers]
    mapping = {}
    st.markdown("**Column mapping** (matched automatically; correct it here)")
    cols = st.columns(3)
    for i, col in enumerate(dtype.columns):
        auto = preview.mapping.get(col.name)
        index = options.index(auto) if auto in options else 0
        with cols[i % 3]:
            choice = st.selectbox(f"{col.name}{' (required)' if col.required else ''}", options, index=index,
                                  key=f"map_{key}_{col.name}_{uploaded.file_id}", help=col.description)
        mapping[col.name] = "" if choice == NOT_IN_FILE else choice

    units = {}
    density = DEFAULT_FUEL_DENSITY_KG_PER_L
    choices = workbench.unit_options(key, mapping)
    if choices:
        st.markdown("**Units in the file** (a unit written in a header is preset; a contradicting choice is refused)")
        ucols = st.columns(4)
        for i, (canonical, labels, written) in enumerate(choices):
            with ucols[i % 4]:
                # a header's unit is part of the key, so that remapping to another header presets its unit
                options, index = workbench.unit_choice_options(canonical, mapping.get(canonical), labels)
                units[canonical] = st.selectbox(canonical, options, index=index,
                                                key=f"unit_{key}_{canonical}_{written or ''}_{uploaded.file_id}",
                                                help=f"unit written in the header: {written}" if written else
                                                "the header does not say: choose" if index == 0 and len(options)
                                                > len(labels) else None)
        if any(workbench.is_volumetric(c, u) for c, u in units.items()):
            density = st.number_input("Fuel density [kg/L]", min_value=0.5, max_value=1.2,
                                      value=DEFAULT_FUEL_DENSITY_KG_PER_L, step=0.005, format="%.3f",
                                      key=f"density_{key}_{uploaded.file_id}")

    open_units = [c for c, u in units.items() if u == workbench.UNIT_TO_CHOOSE]
    if open_units:
        st.info(S.safe(f"The header does not say the unit of {', '.join(open_units)} (by mass or volume, per minute or "
                       "per hour): choose it above under Units in the file. Nothing is read until then."))
        return
    signature = (uploaded.file_id, tuple(sorted(mapping.items())), tuple(sorted(units.items())), float(density))
    attempt = st.session_state.get(attempt_key)
    if attempt is None or attempt["signature"] != signature:
        try:
            with st.spinner("Validating the file and recalibrating the model..."):
                new = workbench.apply_upload(S.get_workbench(), key, data, name, column_map=mapping, units=units,
                                             fuel_density_kg_per_l=density, cells=preview.cells)
        except InputError as exc:
            st.session_state[attempt_key] = {"signature": signature, "error": str(exc)}
        else:
            st.session_state[attempt_key] = {"signature": signature, "error": None}
            st.session_state[f"report_{key}"] = (name, upload_report(S.get_workbench(), new, key))
            S.set_workbench(new, upload=Upload(key, new.datasets.sources[key], data, mapping, units, density))
            kept = new.calibration.overridden
            if not new.pending:
                S.flash(f"{S.safe(name)} is now the {dtype.title.lower()}; the model was recalibrated"
                        + (f" (manual overrides kept: {S.safe(', '.join(kept))})." if kept else "."))
            st.rerun()
    attempt = st.session_state[attempt_key]
    if attempt["error"]:
        S.show_error(attempt["error"])
        st.caption("The data and calibration in use are unchanged.")
    elif S.get_workbench().datasets.sources.get(key) == preview.name:
        st.success(f"{S.safe(preview.name)} is in use.")
        report = st.session_state.get(f"report_{key}")
        if report and report[0] == preview.name:
            show_report(report[1])
    elif getattr(S.get_workbench().uploads.get(key), "name", None) == preview.name:
        st.info(f"{S.safe(preview.name)} is staged: it is used once the set of uploads is consistent (see above).")
    else:
        st.info(f"{S.safe(preview.name)} is not in use any more (another table was put in its place). "
                "Remove it and upload it again to use it.")


MACHINE_APPLIED_KEY = "machine_upload_applied"


def machine_form(wb):
    current = wb.datasets.machine
    with st.form("machine_form"):
        st.caption("Every constant the model reads, with its unit and bounds; optional ones may stay empty (the "
                   "study's default or the full-load curve is used, and labelled so).")
        cols = st.columns(3)
        values = {}
        for i, (name, label, lo, hi, required, help_text) in enumerate(workbench.machine_fields()):
            value = getattr(current, name)
            values[name] = cols[i % 3].number_input(label + ("" if required else " (optional)"), min_value=lo,
                                                    max_value=hi, value=value, format="%.4g", help=help_text,
                                                    key=f"machine_{name}_{S.shown_generation()}")
        submitted = st.form_submit_button("Use this specification", type="primary", icon=":material/check:")
    if submitted:
        S.apply_action(lambda: workbench.apply_machine_values(S.get_workbench(), values),
                       "Reading the specification against the tables...",
                       lambda new: "The edited specification is staged: see above." if new.pending
                       else "The edited specification is in use; the model was recalibrated.",
                       "The machine and calibration in use are unchanged.")


def machine_section(wb):
    source = str(wb.datasets.sources.get("machine", ""))
    st.markdown(f"**In use:** {S.safe(source)}")
    staged = wb.uploads.get("machine")
    if staged is not None and wb.uploads_in_use.get("machine") is not staged:
        st.markdown(f"**Staged, not in use yet:** {S.safe(staged.name)} (see above)")
    st.caption("The constants the model takes from the machine: pump displacement and pulley, HST travel speed at "
               "full displacement, sprocket, engine rating. A file in the layout of `data/machine_spec.toml` "
               "(other keys are ignored) replaces them and recalibrates.")
    left, right = st.columns([3, 1])
    with right:
        st.download_button("Machine specification (TOML)", data=wb.datasets.machine.to_toml,
                           file_name="machine_spec.toml", mime="application/toml", key="machine_download",
                           on_click="ignore", icon=":material/download:")
        st.button("Restore default machine", key="restore_machine", on_click=restore_default, args=("machine",),
                  disabled=source.startswith("default:"), icon=":material/restore:")
    with left:
        S.table(workbench.machine_table(wb.datasets.machine), "machine_in_use.csv", "machine_table")
    # drawn only while open: its inputs cost the browser on every visit of the page (see S.on_demand_box)
    with st.expander("Edit the specification", key="open_machine_form", on_change="rerun") as box:
        if box.open:
            machine_form(wb)
    uploaded = S.file_uploader("Upload a machine specification (TOML)", type=["toml", "txt"], key="upload_machine")
    # the uploader keeps its file over reruns: each upload (not each name, an edited file may keep its name) once
    if uploaded is None or st.session_state.get(MACHINE_APPLIED_KEY) == uploaded.file_id:
        return
    unchanged = "The machine and calibration in use are unchanged."
    try:
        data = S.upload_bytes(uploaded, "machine")
    except InputError as exc:
        S.show_error(exc)
        st.caption(unchanged)
        return
    def apply():
        new = workbench.apply_machine_spec(S.get_workbench(), data, uploaded.name)
        st.session_state[MACHINE_APPLIED_KEY] = uploaded.file_id
        return new

    S.apply_action(apply,
                   "Reading the specification and recalibrating the model...",
                   lambda new: f"{S.safe(uploaded.name)} is staged, not in use yet: see above." if new.pending
                   else f"{S.safe(uploaded.name)} is now the machine specification; the model was recalibrated.",
                   unchanged, upload=Upload("machine", uploaded.name, data))


def settle(key, column, unit, undo=False):
    """Read a column of a staged upload in ``unit`` whatever its header says (or, with ``undo``, by its header)."""
    try:
        wb = S.get_workbench()
        new = workbench.unsettle_unit(wb, key, column) if undo else workbench.settle_unit(wb, key, column, unit)
    except InputError as exc:
        S.flash(f"Unit not changed: {S.safe(exc)}", "error")
        return
    up = new.uploads[key]
    S.set_workbench(new, upload=Upload(key, up.name, up.data, dict(up.column_map), dict(up.units),
                                       up.fuel_density_kg_per_l, dict(up.unit_overrides)))
    S.flash(f"{column} of {S.safe(up.name)} " + ("is read by its header again." if undo else f"is read in {unit}.")
            + (" The uploads are still staged: see above." if new.pending else " The model was recalibrated."))


wb = S.get_workbench()
notes = st.container()  # always there, so that a note coming or going never moves the uploaders (see S.show_flash)
for i, suspect in enumerate(wb.suspects):
    notes.warning(S.safe(f"A unit to settle before the upload is used: {suspect['message']}"), icon=":material/straighten:")
    quantity = workbench.quantity_words(suspect["column"])
    c1, c2, _ = notes.columns([1, 1, 2])
    c1.button(f"Read {quantity} as {suspect['unit']}", key=f"settle_{i}_{suspect['column']}", type="primary",
              on_click=settle, args=(suspect["key"], suspect["column"], suspect["unit"]))
    c2.button(f"Keep {suspect['read']}", key=f"keep_{i}_{suspect['column']}", on_click=settle,
              args=(suspect["key"], suspect["column"], suspect["read"]))
for key, up in wb.uploads.items():
    for column, unit in getattr(up, "unit_overrides", {}).items():
        u1, u2 = notes.columns([3, 1])
        u1.caption(S.safe(f"{column} of {up.name} is read in {unit} by your choice (its header is set aside)."))
        u2.button("Undo", key=f"unsettle_{key}_{column}", icon=":material/undo:", on_click=settle,
                  args=(key, column, unit, True))
if wb.pending and not wb.suspects:
    notes.error(S.safe(f"Staged uploads not in use yet: {wb.pending}"))
    notes.caption("The data and calibration in use are unchanged. Upload the rest of this machine's files (or correct "
               "the one named); the model is recalibrated as soon as the set is consistent.")
    if notes.button("Discard the staged uploads", key="discard_staged", icon=":material/undo:"):
        S.set_workbench(workbench.discard_pending(wb), save=False)
        st.rerun()
borrowed = wb.datasets.borrowed_tables()
if borrowed:
    notes.warning("The machine specification is not the study's, but these tables are still the study's defaults: "
               + S.safe(", ".join(borrowed)) + ". Upload this machine's to replace them.", icon=":material/warning:")
tabs = st.tabs([*(t.title for t in DATASET_TYPES.values()), "Machine specification"])
with tabs[-1]:
    machine_section(wb)
for tab, (key, dtype) in zip(tabs[:-1], DATASET_TYPES.items(), strict=True):
    with tab:
        source = str(wb.datasets.sources.get(key, ""))
        st.markdown(f"**In use:** {S.safe(source)}")
        note = st.container()  # always there, so that the uploader below never moves (see S.show_flash)
        if "reconstructed" in source.lower():
            note.warning("This default table is reconstructed from the article (its figure is an image), "
                         "not measured. Upload measurements to replace it.", icon=":material/warning:")
        left, right = st.columns([3, 1])
        with right:
            st.download_button("CSV template", data=functools.partial(template_csv, key), file_name=f"template_{key}.csv",
                               mime="text/csv", key=f"template_{key}", on_click="ignore", icon=":material/download:")
            st.button("Restore default dataset", key=f"restore_{key}", on_click=restore_default, args=(key,),
                      disabled=source.startswith("default:"), icon=":material/restore:")
        with left:
            with st.expander("Expected columns", key=f"open_schema_{key}", on_change="rerun") as box:
                if box.open:  # drawn only while open, as the specification's form
                    st.table(schema_frame(dtype).set_index("column"))  # a static table wraps long synonym lists
        in_use = getattr(wb.datasets, key)
        st.dataframe(in_use.head(SHOWN_ROWS), hide_index=True, height=260)
        if len(in_use) > SHOWN_ROWS:
            st.caption(f"The first {SHOWN_ROWS:,} of {len(in_use):,} rows; the CSV below holds them all.")
        S.csv_button(in_use, f"{key}_in_use.csv", f"current_{key}", label="Download table in use (CSV)")
        upload_section(key, dtype)

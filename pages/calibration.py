"""Calibration: options, download and restore of the calibration JSON, the report, every identified parameter."""

import functools

import streamlit as st

from collector_model import export, report
from collector_model.errors import InputError
from collector_model.identify.machine import machine_mismatch
from collector_model.workbench import state as workbench
from pages import _projects as P
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Calibration",
    "The calibration holds every identified parameter with its provenance. Download it as JSON to keep it; "
    "uploading that file restores exactly the same calibration.",
)
S.data_warnings()

wb = S.get_workbench()
cal = wb.calibration

if wb.restored_from:
    st.info(f"The calibration in use was restored from {S.safe(wb.restored_from)}; the data tables are unchanged.",
            icon=":material/upload_file:")
else:
    st.caption(f"Identified from the data in use (Willans source: {wb.willans_source}; hydraulic engine power: "
               f"{wb.hydraulic_engine_power}).")
notes = st.container()  # always there, so that a note coming with a restore never moves the uploader (S.show_flash)
if cal.overridden:
    notes.warning("Overridden by hand: " + S.safe(", ".join(cal.overridden)), icon=":material/edit:")
mismatch = machine_mismatch(cal, wb.datasets.machine)
if mismatch:
    notes.warning(S.safe(mismatch[0].upper() + mismatch[1:]) + ".", icon=":material/warning:")
if "borrowed" in cal.provenance:
    notes.warning(f"Borrowed: {S.safe(cal.provenance['borrowed'])}.", icon=":material/warning:")

st.header("Options")
with st.form("calibration_options"):
    o1, o2 = st.columns(2)
    sources = list(workbench.WILLANS_SOURCES)
    power = list(workbench.HYDRAULIC_ENGINE_POWER)
    source = o1.selectbox("Willans line from", sources, index=sources.index(wb.willans_source),
                          format_func=lambda k: f"{k}: {workbench.WILLANS_SOURCES[k]}")
    hyd = o2.selectbox("Engine power of the hydraulic-only tests", power, index=power.index(wb.hydraulic_engine_power),
                       format_func=lambda k: f"{k}: {workbench.HYDRAULIC_ENGINE_POWER[k]}")
    recalibrate = st.form_submit_button("Recalibrate", type="primary")
if recalibrate:
    S.apply_action(lambda: workbench.set_options(S.get_workbench(), source, hyd), "Recalibrating...",
                   f"Recalibrated (Willans source: {source}; hydraulic engine power: {hyd}).",
                   "The calibration in use is unchanged.")

st.header("Save and restore")
d1, d2 = st.columns(2)
with d1:
    st.download_button("Download calibration (JSON)", data=lambda: wb.calibration_json, file_name="collector_calibration.json",
                       mime="application/json", key="download_calibration", on_click="ignore", type="primary",
                       icon=":material/download:")
    if st.button("Back to the calibration identified from the data", disabled=not (wb.restored_from or cal.overridden),
                 icon=":material/undo:"):
        S.set_workbench(workbench.reset_overrides(S.get_workbench()))
        S.flash("The calibration identified from the data is in use.")
        st.rerun()
with d2:
    uploaded = S.file_uploader("Restore a calibration (JSON)", type=["json"], key="upload_calibration")
    if uploaded is not None:
        attempt = st.session_state.get("calibration_attempt")
        if attempt is None or attempt["file_id"] != uploaded.file_id:
            try:
                new = workbench.restore_calibration(S.get_workbench(), S.upload_bytes(uploaded, "calibration"),
                                                   uploaded.name)
            except InputError as exc:
                st.session_state["calibration_attempt"] = {"file_id": uploaded.file_id, "error": str(exc)}
            else:
                st.session_state["calibration_attempt"] = {"file_id": uploaded.file_id, "error": None}
                S.set_workbench(new)
                S.flash(f"Calibration restored from {S.safe(uploaded.name)}.")
                st.rerun()
        attempt = st.session_state["calibration_attempt"]
        if attempt["error"]:
            S.show_error(attempt["error"])
            st.caption("The calibration in use is unchanged.")

st.header("Report")
st.caption("One self-contained HTML file to hand over: the machine and the files (with SHA-256 digests), the "
           "parameters and their uncertainty, validation, curves, maps and fuel-optimal curves, the scenarios, the design "
           "set up on the Design page, the warnings and assumptions, and the provenance. Its figures stay interactive "
           "offline. The PDF is the same report printed by the server's Chromium. Both are made when you click.")
opened = P.current()
title = opened.info.name if opened else None
# Bound now: the file is made on another thread after this run, where session state is not read.
make_report = functools.partial(report.build_report, wb, T.scenarios(), design=st.session_state.get("design_request"),
                                title=title)
report_name = S.provenance().file_name(export.safe_filename(f"report_{title or 'collector'}"))
pdf_problem = export.png_export_problem()
page_html = lambda: report.render_html(make_report())
r1, r2 = st.columns(2)
r1.download_button("Download report (HTML)", data=page_html, file_name=f"{report_name}.html", mime="text/html",
                   key="download_report", on_click="ignore", icon=":material/description:")
r2.download_button("Download report (PDF)", data=lambda: report.html_to_pdf(page_html()), file_name=f"{report_name}.pdf",
                   mime="application/pdf", key="download_report_pdf", on_click="ignore", icon=":material/picture_as_pdf:",
                   disabled=pdf_problem is not None,
                   help=pdf_problem or "Printed by headless Chromium on the server (takes a few seconds).")

st.header("Parameters")
S.table(workbench.parameter_table(wb), "calibration_parameters.csv", "parameters",
        column_config={"overridden": st.column_config.CheckboxColumn("overridden")})
st.subheader("All scalars")
S.table(workbench.calibration_summary(cal), "calibration_summary.csv", "summary")
st.subheader("Provenance")
S.table(workbench.provenance_table(cal), "calibration_provenance.csv", "provenance")
with st.expander("Calibration JSON", key="open_calibration_json", on_change="rerun") as box:
    if box.open:  # drawn only while open: the browser highlights the whole text on every visit otherwise
        st.code(wb.calibration_json, language="json")

"""Efficiencies: hydraulic efficiency from stationary tests, HST efficiency from field points; overrides."""

import streamlit as st

from collector_model.errors import InputError
from collector_model.identify import OVERRIDABLE
from collector_model.workbench import reproduction_workbench as RW
from collector_model.workbench import state as workbench
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Efficiencies",
    "eta_h = P_h / P_e of each hydraulic-only test (its mean is the model's value); the HST efficiency of each field "
    "condition, P_d / (P_e - P_h / eta_h), against displacement, with the reference curve scaled by one "
    "least-squares factor. Identified parameters can be overridden by hand below.",
)

VERSION_KEY = "override_form_version"
wb = S.get_workbench()
cal, report = wb.calibration, wb.report

if cal.overridden:
    st.warning("Overridden by hand (not identified from the data): " + S.safe(", ".join(cal.overridden))
               + ". The figures' fitted points are those of the identified calibration.", icon=":material/edit:")

st.header("Hydraulic working system")
c1, c2, c3 = st.columns(3)
c1.metric("Mean eta_h [-]" + (" (overridden)" if "hydraulic_efficiency" in cal.overridden else ""),
          f"{cal.hydraulic_efficiency:.4f}")
c2.metric("Spread (1 std) [-]", f"{cal.hydraulic_efficiency_std:.4f}")
c3.metric("Tests", len(report.hydraulic_tests))
st.caption(f"eta_h: {S.safe(cal.provenance.get('hydraulic_efficiency', 'n/a'))}")
figures = T.efficiency_figures(wb)
S.show_figure(figures["hydraulic"], "hydraulic", S.figure_inputs())
S.table(report.hydraulic_tests, "hydraulic_tests_efficiency.csv", "hydraulic")

st.header("Hydrostatic transmission (HST)")
c1, c2, c3 = st.columns(3)
c1.metric("Correction factor [-]" + (" (overridden)" if "hst_correction_factor" in cal.overridden else ""),
          f"{cal.hst.correction_factor:.4f}")
c2.metric("Scaled curve R² [-]", workbench.number_text(cal.hst_fit_r2, ".3f"))
c3.metric("RMSE [-]", workbench.number_text(cal.hst_fit_rmse, ".4f"))
S.show_figure(figures["hst"], "hst", S.figure_inputs())
study_curve = "reconstructed" in str(wb.datasets.sources.get("hst_reference", "")).lower()
if study_curve:
    st.caption("The embedded reference curve is reconstructed, not the manufacturer's: a cubic fitted to the study's "
               "field points and divided by the article's published correction factor, so the factor identified on "
               "the study's data reads that input back and the scaled curve is in-sample for driving, engine and fuel "
               "validation. Cross-validation by field rebuilds the curve from the training fields only (Validation page).")
else:
    st.caption(f"Reference curve: {S.safe(wb.datasets.sources.get('hst_reference', ''))}; the correction factor scales "
               "it to the field points by least squares.")
S.table(report.hst_points, "hst_field_points.csv", "hst")

low, high = workbench.hst_field_span_pct(report)
st.subheader("Above 80 % displacement: identified from the published driving-only optima" if study_curve
             else "Above 80 % displacement: an assumption")
st.caption(f"The field data cover {low:.0f}-{high:.0f} % displacement. "
           + ("Up to 80 % the reference curve follows the article (section 3.3: peak at 70 %, about 2.5 % less at "
              "80 %). Above 80 % nothing is measured; the default tail is the gentlest that puts the driving-only "
              "optima at the article's 80-82 % displacement wherever the engine-speed search can reach it "
              "(docs/model.md). The band below spans every tail of the identification that meets that statement. "
              if study_curve else "Above that the reference curve is not checked against them, and above 80 % the "
              "fall of the curve is an assumption that decides where the driving-only optimum lies. ")
           + "The scenario key [driving] hst_tail_drop_pct_per_10pct replaces the tail by another straight fall for a "
             "study; the table gives the driving-only optimum for several.")
T.tail_band_section(wb, "hst_tail_band")
tail = st.number_input("HST efficiency fall above 80 % [% of the peak per 10 % displacement]", min_value=0.0,
                       max_value=40.0, value=RW.DEFAULT_TAIL_PCT_PER_10PCT, step=0.5, key="hst_tail_drop")
try:
    sensitivity = T.cached_hst_tail_sensitivity(wb.calibration_json, float(tail))
except InputError as exc:
    S.show_error(exc)
else:
    S.table(sensitivity, "hst_tail_sensitivity.csv", "hst_tail",
            column_config={"feasible": st.column_config.CheckboxColumn("feasible"),
                           "at_search_limit": st.column_config.CheckboxColumn("at_search_limit")})

st.header("Manual overrides")
st.caption("Set any identified parameter by hand. Overridden values are marked everywhere and stored in the "
           "calibration JSON; the reset puts the values identified from the data back.")
version = st.session_state.setdefault(VERSION_KEY, 0)
with st.form("overrides"):
    cols = st.columns(4)
    values = {}
    for i, name in enumerate(OVERRIDABLE):
        label, unit = workbench.PARAMETER_LABELS[name]
        marker = " ✎ overridden" if name in cal.overridden else ""
        upper = 1.0 if name in ("hydraulic_efficiency", "pump_volumetric_efficiency") else None
        with cols[i % 4]:
            values[name] = st.number_input(f"{label} [{unit}]{marker}", min_value=0.0, max_value=upper,
                                           value=workbench.parameter_value(cal, name), format="%.6g",
                                           key=f"override_{name}_{S.shown_generation()}_{version}", help=name)
    submitted = st.form_submit_button("Apply overrides", type="primary")
if submitted:
    try:
        new = workbench.set_overrides(S.get_workbench(), values)
    except InputError as exc:
        S.show_error(exc)
    else:
        if new is not wb:
            S.set_workbench(new)
            st.session_state[VERSION_KEY] = version + 1
            S.flash("Overrides applied: " + S.safe(", ".join(new.calibration.overridden)))
            st.rerun()
        st.info("No value changed.")

if st.button("Reset to identified values", disabled=not cal.overridden and not wb.restored_from, icon=":material/undo:"):
    S.set_workbench(workbench.reset_overrides(S.get_workbench()))
    st.session_state[VERSION_KEY] = version + 1
    S.flash("Overrides removed: the calibration identified from the data is in use.")
    st.rerun()

S.table(workbench.parameter_table(wb), "identified_parameters.csv", "parameters",
        column_config={"overridden": st.column_config.CheckboxColumn("overridden")})

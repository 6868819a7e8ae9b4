"""Validation: simulated against measured hydraulic, driving and engine power and fuel rate."""

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.identify.machine import machine_mismatch
from collector_model.model.asabe import ASABE_EQUATIONS, ASABE_SOURCE
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting as R
from collector_model.workbench import validation_workbench as VW
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Validation",
    "Each field condition is simulated at its measured engine and travel speed with one representative pump "
    "pressure and sprocket torque (the field means), as in the article. R² is the squared correlation of measured "
    "and simulated; the dark band is the 95 % confidence band of the regression line's mean, the light dotted one "
    "the 95 % prediction band: where a new measurement would fall.",
)
S.data_warnings()

wb = S.get_workbench()
load = st.radio("Load of each field condition", VW.LOAD_OPTIONS, format_func=VW.LOAD_OPTIONS.get, horizontal=True,
                key="validation_load", help="The article simulates every condition at one representative pressure and "
                "torque; the measured load uses each condition's own, which separates the model's error from that "
                "simplification. Both sets of metrics are compared below the figure.")
try:
    result = S.cached_validation(wb.calibration_json, wb.token, wb.datasets.field, load)
except InputError as exc:
    S.show_error(exc)
    st.stop()

# Plain text: the source is a user's file name (never read as markdown).
st.text(f"Field conditions: {wb.datasets.sources.get('field', 'n/a')} ({len(result.pairs)} conditions). "
        f"Calibration {R.calibration_digest(wb.calibration)}: "
        + (f"restored from {wb.restored_from}" if wb.restored_from else
           f"identified from the data in use (Willans source {wb.willans_source}, hydraulic engine power "
           f"{wb.hydraulic_engine_power})")
        + (f", overridden by hand: {', '.join(wb.calibration.overridden)}" if wb.calibration.overridden else "") + ".")
study = AW.is_study_machine(wb.datasets.machine)
metrics = AW.metrics_table(result, study)
mismatch = machine_mismatch(wb.calibration, wb.datasets.machine)
if mismatch:
    st.warning(S.safe(mismatch[0].upper() + mismatch[1:]) + ".", icon=":material/warning:")
cols = st.columns(len(metrics))
for col, row in zip(cols, metrics.itertuples(), strict=True):
    name = row.quantity.split(" [")[0]  # the unit would cut the label off at the default width
    col.metric(f"{name}: R²", f"{row.r2:.3f}", help=f"{row.quantity}" + (f"; article: R² {row.article_r2:.3f}" if study
                                                                             else ""))
    col.metric(f"{name}: MAPE", f"{row.mape_pct:.2f} %",
               help=f"{row.quantity}" + (f"; article: MAPE {row.article_mape_pct:.2f} %" if study else ""))

infeasible = int((~result.pairs["feasible"]).sum())
if infeasible:
    st.warning(f"{infeasible} field condition(s) are infeasible for the model (see the `feasible` column).")

S.show_figure(T.validation_figure(result), "validation", S.figure_inputs(load))

st.subheader("Metrics")
st.caption("n, R² (squared correlation) and R² as coefficient of determination, MAPE [%], RMSE and bias "
           "(simulated - measured, in the quantity's unit), regression slope and intercept; the article's published "
           "R² and MAPE beside them for the study's machine.")
S.table(metrics, "validation_metrics.csv", "metrics")

# The tables in expanders are drawn only while open: each costs the browser on every visit of the page.
with st.expander(f"Measured and simulated pairs ({len(result.pairs)} field conditions)", key="open_pairs",
                 on_change="rerun") as box:
    if box.open:
        S.table(result.pairs, "validation_pairs.csv", "pairs", label="Download pairs (CSV)")

st.subheader("Representative and measured load side by side")
st.caption("R² and MAPE [%] with every condition at the representative pressure and torque (the article's "
           "validation) and with each condition at its own measured pressure and torque.")
try:
    loads, load_note = S.cached_load_comparison(wb.calibration_json, wb.token, wb.datasets.field)
except InputError as exc:
    S.show_error(exc)
else:
    if load_note:
        st.info(S.safe(f"The measured load cannot be used on these data: {load_note}"))
    S.table(loads, "validation_representative_and_measured_load.csv", "loads")

# ---------------------------------------------------------------------------------------------
st.header("Reproduction of the article")
st.caption("Every number and statement of the article's method, data and validation sections the tool recomputes, on "
           "the embedded study data with the default calibration: published value, the tool's value, tolerance, "
           "verdict and, where it differs or cannot be recomputed, the reason (docs/reproduction.md; "
           "python -m collector_model reproduce).")
claims, counts = T.cached_reproduction()
st.text(", ".join(f"{n} {verdict}" for verdict, n in counts.items()) + f" ({len(claims)} claims).")
# the claims one by one behind a box, as the tables below: each table costs the browser on every visit of the page
with S.on_demand_box("Every claim: published value, the tool's value, tolerance and verdict", "reproduction",
                     icon=":material/table_view:") as box:
    if box.open:
        S.table(claims, "reproduction_of_the_article.csv", "reproduction")

# ---------------------------------------------------------------------------------------------
st.header("ASABE D497.7 baseline")
st.caption("The standard's general tractor fuel model, given the same simulated engine power as the calibrated "
           "Willans line (at the load chosen above), so the difference is the fuel model alone. The standard is "
           "written for a tractor's rated PTO power; the collector's rated engine power stands in for it.")
# preformatted text, not st.code: the code element loads the browser's 1.5 MB syntax highlighter on a first visit
st.text("\n".join(ASABE_EQUATIONS))
st.caption(f"Source: {ASABE_SOURCE}")
# the calibration's machine when it carries one
rated_power, rated_speed, density = T.asabe_inputs("asabe", wb.calibration.machine or wb.datasets.machine)
try:
    asabe_table, asabe_metrics = T.cached_asabe(wb.calibration_json, wb.token, rated_power, rated_speed, density,
                                                wb.datasets.field, load)
except InputError as exc:
    S.show_error(exc)
else:
    S.show_figure(lambda: plots.asabe_figure(asabe_table, asabe_metrics), "asabe",
                  S.figure_inputs(rated_power, rated_speed, density, load),
                  on_demand="Figure: measured fuel against the ASABE and the calibrated model")
    st.caption("Metrics of measured fuel against each model: R² (squared correlation), R² as coefficient of "
               "determination, MAPE [%], RMSE and bias (predicted - measured) [kg/h].")
    S.table(asabe_metrics, "asabe_baseline_metrics.csv", "asabe_metrics")
    with st.expander("Per field condition", key="open_asabe_conditions", on_change="rerun") as box:
        if box.open:
            S.table(asabe_table, "asabe_baseline_conditions.csv", "asabe_conditions")

# ---------------------------------------------------------------------------------------------
st.header("Leave-one-field-out cross-validation")
st.caption("For each field, the model is calibrated on the other fields (with the calibration options of the "
           "Calibration page; manual overrides are not used) and predicts the held-out field. Pooled metrics are "
           "over all held-out predictions, beside the in-sample R2 and MAPE of the calibration on every field; "
           "RMSE and bias are in the unit of the `unit` column. A reconstructed HST reference curve is rebuilt "
           "from the training fields of each fold, so the held-out field shapes nothing it is predicted with.")
try:
    cv_fields, cv_pooled, cv_pairs = T.cached_cross_validation(wb.token, wb.willans_source,
                                                               wb.hydraulic_engine_power, wb.datasets, load)
except InputError as exc:
    st.info(f"Cross-validation is not available on these data: {S.safe(exc)}")
else:
    for held_out, reason in VW.refused_folds(cv_fields).items():
        st.warning(S.safe(f"The fold holding out field {held_out} predicts nothing and is left out of the pooled "
                          f"metrics: {reason}"))
    S.show_figure(lambda: plots.crossval_figure(cv_pairs, cv_pooled), "crossval",
                  S.figure_inputs(wb.willans_source, wb.hydraulic_engine_power, load),
                  on_demand="Figure: held-out predictions against measured")
    st.subheader("Pooled over the held-out fields")
    S.table(cv_pooled, "cross_validation_pooled.csv", "cv_pooled")
    with S.on_demand_box("Per held-out field", "cv_fields", icon=":material/table_view:") as box:
        if box.open:
            S.table(cv_fields, "cross_validation_per_field.csv", "cv_fields")
    with st.expander("Held-out pairs", key="open_cv_pairs", on_change="rerun") as box:
        if box.open:
            S.table(cv_pairs, "cross_validation_pairs.csv", "cv_pairs")

# ---------------------------------------------------------------------------------------------
st.header("Monte Carlo uncertainty")
st.caption("Each draw perturbs every measurement by its sensor accuracy (article Table 3: fuel 0.75 %, hydraulic flow "
           "0.4 %, pressure 0.5 %, torque 1 %, as the half-width of a uniform error) and resamples the test conditions "
           "(bootstrap) for the fit uncertainty; the calibration is identified again for every draw. Bands are 5-95 % "
           "of the draws.")
if wb.calibration.overridden or wb.restored_from:
    st.info("The draws are identified from the data, around the calibration identified from the data; the "
            "calibration in use (overridden or restored) is not what is perturbed.")
mc_request, mc_run = T.monte_carlo_form("validation_mc")
mc = T.stored_monte_carlo(wb, mc_request)
if mc_run and mc is None:
    try:
        mc = T.monte_carlo(wb, mc_request)
    except InputError as exc:
        S.show_error(exc)
if mc is None:
    st.caption("Set the number of draws and the seed, then run.")
else:
    if mc.left_out:
        st.info(S.safe(f"Monte Carlo: {mc.left_out_text()}."))
    mc_params = VW.monte_carlo_parameter_table(mc)
    mc_metrics = VW.monte_carlo_metric_table(mc, wb.datasets.field)
    S.show_figure(lambda: plots.monte_carlo_figure(mc_params, mc_metrics, mc.n_draws), "monte_carlo",
                  S.figure_inputs(mc_request))
    st.subheader("Validation metrics")
    st.caption("Deterministic R², MAPE [%] and RMSE (in `unit`) beside their 5, 50 and 95 % values over the draws.")
    S.table(mc_metrics, "monte_carlo_metric_bands.csv", "mc_metrics")
    st.subheader("Identified parameters")
    st.caption("Deterministic value, 5, 50 and 95 % of the draws (in `unit`), and the band width in % of the "
               "deterministic value.")
    S.table(mc_params, "monte_carlo_parameter_bands.csv", "mc_params")
    S.csv_button(lambda: VW.monte_carlo_parameter_draws(mc), f"monte_carlo_draws_{mc.n_draws}_seed{mc.seed}.csv",
                 "mc_draws", "Download every draw's parameters (CSV)")

"""Design: the scenario values that minimise fuel per hectare over a work profile, under operating limits."""

import functools

import streamlit as st

from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration
from collector_model.plots import design_figures
from collector_model.studies.limits import DEFAULT_MAX_LOAD_FACTOR
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import validation_workbench as VW
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Design",
    "Which final ratio, pump flow or other scenario value gives the least fuel per hectare over the work the machine "
    "does? Choose the decision variables and their bounds, the share of working time at each travel speed and the "
    "limits. At each travel speed the operating point is the lowest-fuel engine speed whose pump flow meets the "
    "conveyors' minimum, whose load factor (relief events included) stays within the margin and where a relief event "
    "would not stall the engine. The search is a seeded differential evolution with a local polish.",
)

RESULT_KEY = "design_request"
wb = S.get_workbench()
cal = wb.calibration


@st.cache_data(show_spinner=False, max_entries=8)
def cached_design(cal_json, request):
    return DW.run_design(Calibration.from_json(cal_json), request)


# ---------------------------------------------------------------------------------------------
st.header("Problem")
c1, c2 = st.columns(2)
name = c1.selectbox("Base scenario", [s.name for s in T.scenarios()], key="design_scenario",
                    help="The baseline design; scenarios are built on the Scenarios page.")
scenario = T.scenario_by_name(name)
pump_choice = c2.selectbox("Pump of the designs", ["as in the scenario", "fixed", "variable"], key="design_pump",
                           help="A variable pump holds hydraulics.flow_l_per_min whatever the engine speed.")
pump = None if pump_choice == "as in the scenario" else pump_choice

choices = DW.variable_choices()
keys = st.multiselect("Decision variables", list(choices), default=["driving.max_travel_speed_m_per_s", "hydraulics.flow_scale"],
                      format_func=lambda k: f"{k}: {choices[k]}", key="design_variables")

st.subheader("Work profile")
uploaded = S.file_uploader("Upload a profile (CSV: travel_speed_m_per_s, time_share; or a duty cycle or log summary "
                            "with duration_s)", type=["csv", "txt"], key="design_profile_upload")
try:
    if uploaded is not None:
        profile = DW.profile_from_upload(S.upload_bytes(uploaded, "profile"), uploaded.name)
        st.caption(f"Profile from {S.safe(uploaded.name)}: " + S.safe("; ".join(profile.notes or ("shares normalised to 1",))))
        st.dataframe(profile.to_frame(), hide_index=True)
    else:
        st.caption("The example profile (data/work_profile_example.csv, an example, not measured); edit it here. "
                   "Shares are normalised to sum to 1.")
        edited = st.data_editor(DW.example_profile_table(), num_rows="dynamic", hide_index=True, key="design_profile",
                                column_config={
                                    "travel_speed_m_per_s": st.column_config.NumberColumn(
                                        "travel_speed_m_per_s [m/s]", min_value=0.0, format="%.3f", required=True),
                                    "time_share": st.column_config.NumberColumn("time_share [-]", min_value=0.0,
                                                                                format="%.3f", required=True)})
        profile = DW.profile_from_table(edited)
except InputError as exc:
    S.show_error(exc)
    st.stop()

conditions = DW.working_conditions(scenario, cal)
w1, w2 = st.columns(2)
pressure = w1.number_input("Working pressure [bar]", min_value=0.0, max_value=400.0,
                           value=conditions["pump_pressure_bar"], step=1.0, format="%.1f", key=f"design_pressure_{name}",
                           help="Default: the base scenario's (the field mean of the data unless it sets one).")
torque = w2.number_input("Soil and crop load: total sprocket torque [N m]", min_value=0.0, max_value=10000.0,
                         value=conditions["sprocket_torque_nm"], step=10.0, format="%.1f", key=f"design_torque_{name}",
                         help="Default: the base scenario's (the field mean of the data unless it sets one).")

st.subheader("Limits")
l1, l2, l3 = st.columns(3)
min_flow = l1.number_input("Minimum working flow [L/min]", min_value=0.0, max_value=200.0,
                           value=float(DW.default_min_flow(wb.datasets)), step=0.5, format="%.2f", key="design_min_flow",
                           help="Default: the lowest pump flow of the field tests in use.")
margin = l2.number_input("Largest load factor, relief events included [-]", min_value=0.05, max_value=1.0,
                         value=DEFAULT_MAX_LOAD_FACTOR, step=0.01, format="%.2f", key="design_margin")
seed = l3.number_input("Seed [-]", min_value=0, max_value=2**31 - 1, value=0, step=1, key="design_seed")
stall_margin = l1.number_input("Minimum stall margin [s]", min_value=0.0, max_value=10.0, value=0.0, step=0.1,
                               key="design_stall_margin",
                               help="Every operating point survives a stone jam (pump at relief) this long without "
                                    "stalling, by jam runs of the dynamic model with the governor droop fitted to the "
                                    "hydraulic tests, for every design searched (0 for none: slower when set).")

st.subheader("Bounds")
st.caption("Proposed around the machine's own values, within the minimum working flow and reaching the profile's "
           "fastest travel speed.")
variables = {}
for key in keys:
    low, high = DW.default_bounds(key, cal, DW.default_min_flow(wb.datasets), float(profile.travel_speed_m_per_s.max()))
    b1, b2 = st.columns(2)
    lo = b1.number_input(f"{key}: lower bound", value=float(low), format="%.4g", key=f"design_lo_{key}")
    hi = b2.number_input(f"{key}: upper bound", value=float(high), format="%.4g", key=f"design_hi_{key}")
    variables[key] = (lo, hi)

if st.button("Optimise", type="primary", icon=":material/auto_fix_high:", key="design_run"):
    try:
        base = DW.with_working_conditions(scenario, cal, pump_pressure_bar=pressure, sprocket_torque_nm=torque)
        st.session_state[RESULT_KEY] = DW.design_request(base, variables, profile, min_flow, margin, pump, seed,
                                                         **VW.stall_margin_options(wb, stall_margin))
    except InputError as exc:
        S.show_error(exc)
        st.session_state.pop(RESULT_KEY, None)

request = st.session_state.get(RESULT_KEY)
if request is None:
    st.info("Set the problem and press Optimise.")
    st.stop()
try:
    with st.spinner("Optimising..."):
        bundle = cached_design(cal.to_json(), request)
except InputError as exc:
    S.show_error(exc)
    st.stop()

# ---------------------------------------------------------------------------------------------
result = bundle.result
st.header("Best design")
m1, m2, m3, m4 = st.columns(4)
m1.metric("Fuel per hectare [L/ha]", f"{result.best.fuel_l_per_ha:.3f}", delta=DW.saving_delta(result),
          delta_color="inverse")
m2.metric("Baseline [L/ha]", f"{result.baseline.fuel_l_per_ha:.3f}" if result.baseline.feasible else "breaks the limits")
m3.metric("Fuel, collecting [L/h]", f"{result.best.fuel_l_per_h:.3f}")
m4.metric("CO2 [kg/ha]", f"{result.best.co2_kg_per_ha:.2f}")
if not result.baseline.feasible:
    st.warning("The baseline breaks the limits: " + result.baseline.failure_text())
st.caption("Binding: " + (", ".join(result.binding_constraints) or "none"))
if result.stall_margin_text():
    st.info(S.safe(result.stall_margin_text() + "."))
S.table(DW.best_values_table(result), "design_best_values.csv", "design_values")
S.table(result.summary(), "design_summary.csv", "design_summary", na_rep="n/a")
d1, d2 = st.columns(2)
d1.download_button("Download the best design (TOML)", data=functools.partial(result.to_toml, profile.source),
                   file_name="best_design.toml", mime="application/toml", key="design_toml", on_click="ignore",
                   icon=":material/download:")
if d2.button("Add the best design to the scenarios", key="design_add", icon=":material/library_add:"):
    T.set_scenarios(DW.add_best_design(T.scenarios(), result))
    S.flash(f"'{S.safe(T.scenarios()[-1].name)}' added to the scenarios.")
    st.rerun()

inputs = S.figure_inputs(request)  # the figures are kept for the request, not built again on every run
st.subheader("Schedule per travel speed")
S.show_figure(lambda: design_figures.design_schedule_figure(result), "design_schedule", inputs)
S.table(DW.schedule_table(result), "design_schedule.csv", "design_schedule")

st.subheader("Sensitivity")
S.show_figure(lambda: design_figures.design_sensitivity_figure(bundle.lines, result), "design_sensitivity", inputs)
S.csv_button(bundle.lines, "design_sensitivity.csv", "design_lines", "Download sensitivity lines (CSV)")
if bundle.map is not None:
    S.show_figure(lambda: design_figures.design_map_figure(bundle.map, result), "design_map", inputs)
    S.csv_button(DW.map_table(bundle.map), "design_map.csv", "design_map", "Download sensitivity map (CSV)")

"""Transients: engine speed, governor and loads in time; stall under stone jams; the smallest engine that does the work."""

import streamlit as st

from collector_model.errors import InputError
from collector_model.inputs.work_profile import read_work_profile
from collector_model.plots import transient_figures as figures
from collector_model.studies.analysis import parse_range
from collector_model.studies.engine_sizing import SizingLimits
from collector_model.workbench import transient_workbench as TW
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Transients",
    "What a stone jam, a soil-torque step or a lever change does to the engine: the crankshaft's rotating inertia, "
    "the mechanical governor (the fitted droop with a first-order lag) and the pump and HST loads in time. Engine "
    "torque and fuel come from the same full-load curve and Willans line as the steady model, so with constant loads "
    "a run rests on the steady operating point. Values not specified or identified from logs are assumptions, "
    "listed under every result.",
)

wb = S.get_workbench()
cal = wb.calibration
try:
    droop = TW.droop_of(wb.report)
except InputError as exc:
    S.show_error(exc)
    st.stop()
scenario = T.scenario_by_name(st.selectbox("Scenario", [s.name for s in T.scenarios()], key="tr_scenario"))

with st.expander("Engine dynamics"):
    uploaded = S.file_uploader("Identify inertia and governor lag from a raw log with pressure spikes (stone jams)",
                                type=["csv", "txt"], key="tr_log")
    if uploaded is not None and st.button("Fit from the log", key="tr_fit_go"):
        try:
            st.session_state["tr_fit"] = TW.fit_dynamics_from_log(cal, wb.report, S.upload_bytes(uploaded, "log"),
                                                                  uploaded.name)
        except InputError as exc:
            S.show_error(exc)
    fit = st.session_state.get("tr_fit")
    if fit is not None:
        st.caption(f"Identified from {len(fit.windows)} spikes: inertia {fit.rotating_inertia_kg_m2:.4g} kg m2, "
                   f"governor lag {fit.governor_time_constant_s:.3g} s (speed residual {fit.rmse:.1f} rpm rms).")
    d1, d2, d3 = st.columns(3)
    base = TW.dynamics_for(cal) if fit is None else fit.dynamics(cal)
    inertia = d1.number_input("Rotating inertia [kg m2]", min_value=0.001, max_value=100.0,
                              value=float(base.rotating_inertia_kg_m2), format="%.4f", key="tr_inertia")
    lag = d2.number_input("Governor time constant [s]", min_value=0.001, max_value=5.0,
                          value=float(base.governor_time_constant_s), format="%.3f", key="tr_lag")
    stable = d3.number_input("Lowest stable speed [rpm]", min_value=100.0, max_value=5000.0,
                             value=float(base.min_stable_speed_rpm), format="%.0f", key="tr_stable")
    given = {k: v for k, v, b in (("inertia_kg_m2", inertia, base.rotating_inertia_kg_m2),
                                  ("governor_lag_s", lag, base.governor_time_constant_s),
                                  ("min_stable_speed_rpm", stable, base.min_stable_speed_rpm)) if v != b}
    dynamics = TW.dynamics_for(cal, **given)

# ---------------------------------------------------------------------------------------------
st.header("One run")
defaults = TW.page_defaults(cal)
c1, c2, c3, c4 = st.columns(4)
lever = c1.number_input("Lever setting [rpm]", min_value=500.0, max_value=5000.0, value=defaults["lever_rpm"], step=50.0,
                        key="tr_lever")
travel = c2.number_input("Travel speed [m/s]", min_value=0.01, max_value=5.0, value=defaults["travel_speed_m_per_s"],
                         step=0.05, key="tr_travel")
duration = c3.number_input("Duration [s]", min_value=0.5, max_value=TW.MAX_DURATION_S, value=defaults["duration_s"],
                           key="tr_duration")
step = c4.number_input("Step [s]", min_value=TW.STEP_RANGE_S[0], max_value=TW.STEP_RANGE_S[1],
                       value=defaults["step_s"], format="%.4f", key="tr_step")
st.caption("Events: " + "; ".join(f"{k}: {v}" for k, v in TW.EVENT_KINDS.items())
           + ". Empty duration: the change is kept.")
events_table = st.data_editor(TW.DEFAULT_EVENTS, num_rows="dynamic", hide_index=True, key="tr_events", width="stretch",
                              column_config={"kind": st.column_config.SelectboxColumn("kind", options=list(TW.EVENT_KINDS),
                                                                                      required=True)})
try:
    events = TW.events_from_table(events_table)
    (result, response, table), build, figure_inputs = T.transient_run(wb, droop, lever, travel, events, duration,
                                                                      step, scenario, dynamics)
except InputError as exc:
    S.show_error(exc)
    st.stop()
m1, m2, m3, m4, m5 = st.columns(5)
row = table.iloc[0]
m1.metric("Speed sag [rpm]", f"{row['sag_rpm']:.0f}")
m2.metric("Recovery [s]", "stalled" if row["stalled"] else f"{row['recovery_time_s']:.2f}")
m3.metric("Time at full rack [s]", f"{row['time_at_full_rack_s']:.2f}")
m4.metric("Extra fuel [g]", "-" if row["stalled"] else f"{row['extra_fuel_g']:.2f}")
m5.metric("Stall", f"at {row['stall_time_s']:.2f} s" if row["stalled"] else "no")
S.show_figure(build, "transient_run", figure_inputs)
S.table(table, "transient_response.csv", "tr_response")
S.csv_button(result.run, "transient_run.csv", "tr_run", "Download the run over time (CSV)")

# ---------------------------------------------------------------------------------------------
st.header("Stall map")
s1, s2, s3 = st.columns(3)
levers_text = s1.text_input("Lever settings [rpm] START:STOP:STEP", defaults["levers"], key="tr_map_levers")
speeds_text = s2.text_input("Travel speeds [m/s] START:STOP:STEP", defaults["travel_speeds"], key="tr_map_speeds")
max_jam = s3.number_input("Longest jam tried [s]", min_value=0.1, max_value=TW.MAX_DURATION_S, value=5.0, key="tr_max_jam")
if st.button("Compute the stall map", key="tr_map_go"):
    try:
        st.session_state["tr_map"] = TW.transient_stall_map(cal, droop, parse_range(levers_text, "lever settings"),
                                                            parse_range(speeds_text, "travel speeds"), scenario,
                                                            dynamics, max_jam)
        # what the map was computed from: its figure is kept for them, not built again on every run
        st.session_state["tr_map_inputs"] = S.figure_inputs(levers_text, speeds_text, max_jam, scenario, dynamics)
    except InputError as exc:
        S.show_error(exc)
if st.session_state.get("tr_map") is not None:
    smap = st.session_state["tr_map"]
    S.show_figure(lambda: figures.stall_map_figure(smap), "stall_map", st.session_state["tr_map_inputs"])
    S.table(smap.to_frame(), "stall_map.csv", "tr_map_table", na_rep="out of reach")

# ---------------------------------------------------------------------------------------------
st.header("Engine sizing")
z1, z2, z3, z4 = st.columns(4)
displacements_text = z1.text_input("Scaled engines [cm3], comma separated", defaults["displacements"], key="tr_sizes")
reserve = z2.number_input("Least torque reserve [-]", 0.0, 0.9, SizingLimits.min_torque_reserve, key="tr_reserve")
margin = z3.number_input("Least stall margin [s]", 0.0, 60.0, SizingLimits.min_stall_margin_s, key="tr_margin")
sag = z4.number_input("Largest sag [rpm]", 0.0, 3000.0, SizingLimits.max_sag_rpm, key="tr_sag")
if st.button("Size the engine", key="tr_size_go"):
    try:
        sizes = TW.parse_displacements(displacements_text)
        st.session_state["tr_sizing"] = TW.engine_sizing(cal, droop, read_work_profile(), sizes, (), True, scenario,
                                                         SizingLimits(reserve, margin, sag))
        st.session_state["tr_sizing_inputs"] = S.figure_inputs(sizes, reserve, margin, sag, scenario)
    except InputError as exc:
        S.show_error(exc)
if st.session_state.get("tr_sizing") is not None:
    sizing = st.session_state["tr_sizing"]
    st.caption("Engines marked scaled are scaled from the calibrated one by displacement (normalised Willans line), "
               "not measured. Work profile: the example profile in data/.")
    S.show_figure(lambda: figures.sizing_figure(sizing), "engine_sizing", st.session_state["tr_sizing_inputs"])
    S.table(sizing.table, "engine_sizing.csv", "tr_sizing_table")

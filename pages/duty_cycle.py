"""Duty cycle: fuel over a sequence of steady operating segments, for a scenario of the Scenarios page."""

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.workbench import duty_workbench as DW
from pages import _projects as P
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Duty cycle",
    "A pass described as steady segments (engine speed, travel speed, duration and, optionally, pump pressure). "
    "Each segment is simulated with the quasi-static model and its fuel summed. Blank pressure cells take the "
    "scenario's working pressure (the calibrated field mean unless the scenario sets one).",
)

wb = S.get_workbench()
cal = wb.calibration
names = [s.name for s in T.scenarios()]
name = st.selectbox("Scenario", names, index=0, key="duty_scenario",
                    help="Scenarios are built on the Scenarios page; the baseline is always there.")
scenario = T.scenario_by_name(name)

st.subheader("Segments")
DEFAULT_SEGMENTS = DW.default_segments(wb.calibration)
edited = st.data_editor(
    P.duty_segments(DEFAULT_SEGMENTS), num_rows="dynamic", hide_index=True, key=f"duty_segments_{S.shown_generation()}",
    width="stretch",
    column_config={
        "segment": st.column_config.TextColumn("segment", help="A label for the segment (optional)"),
        "engine_speed_rpm": st.column_config.NumberColumn("engine_speed_rpm [rpm]", min_value=0.0, format="%.0f",
                                                          required=True),
        "travel_speed_m_per_s": st.column_config.NumberColumn("travel_speed_m_per_s [m/s]", min_value=0.0,
                                                              format="%.3f", required=True),
        "duration_s": st.column_config.NumberColumn("duration_s [s]", min_value=0.0, format="%.1f", required=True),
        "pump_pressure_bar": st.column_config.NumberColumn("pump_pressure_bar [bar]", min_value=0.0, format="%.1f",
                                                           help="Blank: the scenario's working pressure"),
    },
)
S.csv_button(edited, "duty_cycle_segments.csv", "duty_segments", "Download segments (CSV)")
P.keep_duty_segments(edited, DEFAULT_SEGMENTS)

try:
    result = DW.evaluate_segment_table(edited, cal, scenario)
except InputError as exc:
    S.show_error(exc)
    st.stop()

c1, c2, c3, c4 = st.columns(4)
c1.metric("Fuel [kg]", f"{result.simulated_fuel_kg:.3f}")
c2.metric("Fuel [L]", f"{result.simulated_fuel_kg / scenario.fuel_density_kg_per_l:.3f}")
c3.metric("Distance [m]", f"{result.distance_m:.1f}")
c4.metric("Infeasible time [s]", f"{result.infeasible_time_s:.0f}",
          help="Over full load or outside the model's ranges; their fuel is still counted at the model's value.")
if result.infeasible_time_s:
    st.warning(f"{result.infeasible_time_s:.0f} s of the cycle are at infeasible operating points "
               "(see `feasible` and `infeasible_reason` below); read their fuel with care.")

S.show_figure(lambda: plots.duty_cycle_figure(result), "duty_cycle", S.figure_inputs(edited.to_json(), scenario))

st.subheader("Totals")
S.table(DW.duty_cycle_summary(result, cal, scenario), "duty_cycle_totals.csv", "duty_totals")
st.subheader("Per segment")
st.caption("Every simulated quantity per segment, units in the column names; `fuel_kg` is the segment's fuel.")
S.table(result.samples, "duty_cycle_results.csv", "duty_results", label="Download per-segment results (CSV)")

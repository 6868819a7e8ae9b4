"""Maps: simulated quantities over engine speed x displacement or travel speed, with fuel-optimal operation."""

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.studies.comparison import asabe_fuel_map
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import design_workbench as DW
from collector_model.workbench import reporting as R
from collector_model.workbench import validation_workbench as VW
from pages import _maps_figures as M
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Maps",
    "The model simulated over a grid of engine speed and HST displacement (or travel speed), for the full system "
    "and for the driving unit alone. Grey: infeasible operating points, with the reason. Magenta with a black outline and "
    "markers: the engine speed of lowest fuel rate at each travel speed (hover a marker for its values); where the "
    "fuel rate is nearly flat in engine speed the curve takes the lowest speed within 0.1 % of the least fuel, the "
    "tables give the exact minimum.",
)

wb = S.get_workbench()
cal = wb.calibration
limits = AW.slider_ranges(cal)
labels = {k: f"{v[1]} [{v[2]}]" for k, v in plots.MAP_QUANTITIES.items()}

c1, c2 = st.columns([2, 1])
with c1:
    quantity = st.selectbox("Quantity", list(labels), format_func=labels.get, key="map_quantity")
    axis = st.radio("Second axis", list(AW.MAP_AXES), format_func=AW.MAP_AXES.get, horizontal=True,
                    key="map_axis")
    set_speed = st.toggle("Lever setting (set speed) instead of actual engine speed", key="map_set_speed",
                          help="Rows become governor lever settings (no-load engine speed); the actual speed drops "
                               "with load by the droop fitted to the hydraulic tests.")
droop = None
if set_speed:
    try:
        droop = VW.fit_droop(wb.report)
    except InputError as exc:
        st.warning(f"No governor droop: {S.safe(exc)}. The maps use the actual engine speed.")
speed_word = "Lever setting" if droop is not None else "Engine speed"
with c2:
    style = st.radio("Style", M.STYLES, horizontal=True, key="map_style")
    shared_scale = st.toggle("Shared colour scale", key="map_shared_scale",
                             help="Off: each panel spans its own values (more contrast). On: equal colours mean "
                                  "equal values across the panels.")

speed_range, second_range, optimal_range, resolution = T.range_form(
    "map", axis, limits, limits.travel_span, limits.travel_default, speed_word, M.RESOLUTIONS,
    travel_help="Up to the HST's full displacement at the maximum engine speed.")

with st.expander("Operating conditions"):
    o1, o2, o3 = st.columns(3)
    pressure = S.scenario_number(o1, "pump_pressure_bar", float(cal.pump_pressure_bar), key="map_pressure",
                                 help="Calibration value: field mean")
    torque = o2.number_input("Total sprocket torque [N m]", min_value=0.0, max_value=5000.0,
                             value=float(cal.sprocket_torque_nm), step=10.0, key="map_torque",
                             help="Calibration value: field mean")
    min_flow = o3.number_input("Minimum conveyor flow [L/min]", min_value=0.0, max_value=200.0,
                               value=float(DW.default_min_flow(wb.datasets)), step=0.5, format="%.2f", key="map_min_flow",
                               help="Full-system optima keep at least this pump flow (default: the lowest of the field "
                                    "tests in use; 0 for none), at the actual engine speed on lever-setting maps too.")
    stall_margin = o1.number_input("Minimum stall margin [s]", min_value=0.0, max_value=10.0, value=0.0, step=0.1,
                                   key="map_stall_margin",
                                   help="Full-system optima survive a stone jam (pump at relief) this long without "
                                        "stalling, by the dynamic model with the governor droop fitted to the "
                                        "hydraulic tests (0 for none), on lever-setting maps at each lever setting.")

if speed_range[0] >= speed_range[1] or second_range[0] >= second_range[1]:
    st.error("Each range needs a start below its end.")
    st.stop()

args = M.map_args(wb, axis, speed_range, second_range, resolution, optimal_range, pressure, torque)
try:
    bundle, map_inputs = M.maps(wb, args, min_flow, stall_margin, droop)
except InputError as exc:
    S.show_error(exc)
    st.stop()

if droop is not None:
    with st.expander("Governor droop fitted to the hydraulic tests", expanded=True):
        st.caption("N = N_set - P_e (k0 + k1 N_set / 1000), least squares on the hydraulic-only tests (their initial "
                   "engine speed is the no-load lever setting); outside the fitted settings the nearest slope is used. "
                   "The map's rows are lever settings; hover values and the grid CSV hold the actual speeds too.")
        d1, d2 = st.columns([3, 2])
        with d1:
            S.show_figure(lambda: plots.droop_figure(wb.report.hydraulic_tests, droop), "droop", S.figure_inputs())
        with d2:
            S.table(VW.droop_table(droop), "governor_droop.csv", "droop")

build, inputs = M.map_figure(bundle, map_inputs, quantity, style, shared_scale)
S.show_figure(build, "map", inputs)
if droop is None:
    S.csv_button(lambda: AW.map_table(bundle), f"map_grid_{axis}_{resolution}x{resolution}.csv", "map_grid",
                 "Download map grid, both systems (CSV)")
else:
    S.csv_button(lambda: VW.set_speed_map_table(bundle), f"map_grid_set_speed_{axis}_{resolution}x{resolution}.csv",
                 "map_grid", "Download map grid, both systems (CSV)")

left, right = st.columns([3, 2])
with left:
    build, inputs = M.optimal_figure(bundle, map_inputs)
    S.show_figure(build, "optimal", inputs)
with right:
    st.subheader("Fuel-optimal operation")
    speeds_text = st.text_input("At travel speeds [m/s]", R.format_travel_speeds(limits.named_travel_speeds),
                                key="map_answer_speeds", help="Comma-separated; the optimum is searched at each.")
    try:
        named = R.optimal_at_speeds(cal, bundle.request, R.parse_travel_speeds(speeds_text), droop)
    except InputError as exc:
        S.show_error(exc)
    else:
        S.table(named, "fuel_optimal_operation_at_named_speeds.csv", "optimal_named")
    if st.toggle("Full table", key="map_full_optimal", help="Every travel speed of the map's optimum curve."):
        S.table(AW.optimal_table(bundle), "fuel_optimal_operation.csv", "optimal", height=420)

st.subheader("Fuel-optimal operation across the plausible HST tails")
if "reconstructed" in str(wb.datasets.sources.get("hst_reference", "")).lower():  # the study's curve, as Efficiencies
    st.caption("Above 80 % displacement the HST curve is not measured: the default tail is identified from the "
               "article's driving-only optima at 80-82 %. The band spans every tail that meets that statement, so where "
               "it is wide the optimum depends on the unmeasured part of the curve (Efficiencies page).")
else:
    st.caption("Above 80 % displacement the fall of the HST curve is an assumption: the band spans the tails the "
               "study's driving-only optima allow, so where it is wide the optimum depends on that part of the curve "
               "(Efficiencies page).")
T.tail_band_section(wb, "map_tail_band")

st.subheader("Regression summary")
st.caption("Multiple linear regression of engine power, fuel rate and SFC on engine speed and travel speed over "
           "the feasible points of each map (article section 3.3).")
# computed only when shown: it takes twice the time of the maps themselves
if st.toggle("Show the regression summary", key="map_regression"):
    coefficients, models = AW.regression_tables(bundle)
    if models.empty:
        st.info("Too few feasible points for a regression.")
    else:
        S.table(models, "map_regression_models.csv", "reg_models")
        S.table(coefficients, "map_regression_coefficients.csv", "reg_coefficients", na_rep="n/a")
        st.caption("n/a: not defined (an intercept has no standardised beta).")

st.subheader("ASABE D497.7 baseline")
st.caption("The agricultural standard's general fuel model given the same engine power at every point of the "
           "full-system map, beside the calibrated Willans line (equations and source on the Validation page).")
asabe = T.asabe_inputs("map_asabe", cal.machine or wb.datasets.machine)  # the calibration's machine when it has one
S.show_figure(lambda: plots.asabe_map_figure(bundle, asabe_fuel_map(bundle.full, *asabe)), "asabe_map", (map_inputs, asabe),
              on_demand="Map: ASABE fuel rate and calibrated minus ASABE")

st.subheader("Uncertainty of the fuel map (Monte Carlo)")
st.caption("The fuel rate of the full-system map over Monte Carlo draws of the calibration (sensor accuracy and fit "
           "uncertainty, as on the Validation page): the width of the 5-95 % band at every point. Draws are of the "
           "calibration identified from the data; a pressure or torque set above replaces the drawn one."
           + (" With lever settings, every draw is evaluated at the actual speeds of the deterministic map." if droop
              is not None else ""))
band_request, band_run = T.monte_carlo_form("map_mc", default_draws=200, submit_label="Run Monte Carlo band")
key = T.band_key(wb, band_request, (*args, None if droop is None else VW.droop_key(droop)))
band = T.stored_band(key)
if band_run and band is None:
    try:
        band = T.fuel_band(wb, band_request, key, bundle.full,
                           VW.band_scenario(wb.identified, float(pressure), float(torque)))
    except InputError as exc:
        S.show_error(exc)
if band is None:
    st.caption("Set the number of draws and the seed, then run (draws x grid points up to "
               f"{VW.MAX_BAND_VALUES:,}).")
else:
    band_mc = T.stored_monte_carlo(wb, band_request)
    if band_mc is not None and band_mc.left_out:
        st.info(S.safe(f"Monte Carlo: {band_mc.left_out_text()}."))
    S.show_figure(lambda: plots.fuel_band_figure(bundle, band), "fuel_band", (map_inputs, key))
    S.table(VW.band_summary(band), "fuel_band_summary.csv", "band_summary")
    S.csv_button(lambda: VW.fuel_band_table(bundle.full, band, getattr(bundle, "set_engine_speed_rpm", None)),
                 f"fuel_band_{axis}_{resolution}x{resolution}.csv", "band_grid", "Download the band at every point (CSV)")

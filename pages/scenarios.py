"""Scenarios: named changes to the baseline machine, side-by-side maps with relief events, comparison per hectare."""

import functools

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting as R
from collector_model.workbench import study_workbench as SW
from pages import _scenario_figures as F
from pages import _shared as S
from pages import _studies as T

S.page_header(
    "Scenarios",
    "A scenario changes the baseline machine (pump, pressure, efficiencies, relief events, soil load, final ratio) "
    "and the field it works in. Build scenarios from the baseline, keep them as TOML files, compare two of them "
    "map against map, and compare all at their fuel-optimal operating points per hectare. Values left at the "
    "calibrated value follow the calibration.",
)

VERSION_KEY = "scenario_form_version"
ATTEMPT_KEY = "scenario_upload_attempt"
wb = S.get_workbench()
cal = wb.calibration
edits = st.session_state.setdefault(VERSION_KEY, 0)
# Widget keys carry the count of workspaces shown too: the browser keeps a widget's value under its key, so
# after a merge or an import the editors start again from the scenarios now in use.
version = f"{S.shown_generation()}_{edits}"


def changed(items, message):
    T.set_scenarios(items)
    st.session_state[VERSION_KEY] = edits + 1
    S.flash(message)
    st.rerun()


items = T.scenarios()
names = SW.scenario_names(items)

# ---------------------------------------------------------------------------------------------
st.header("Scenario list")
# the table behind a box, as the editor below: a table costs the browser on every visit (the names are on the
# download buttons)
with S.on_demand_box(f"Values of each scenario ({len(items)} scenario{'s' if len(items) > 1 else ''})", "scenario_list",
                     icon=":material/table_view:") as box:
    if box.open:
        S.table(SW.scenario_table(items, cal), "scenarios.csv", "scenario_list", label="Download scenario list (CSV)")
        st.caption("Columns carry their units in their names ([-] for ratios and shares); `as_calibrated` lists the "
                   "values that follow the calibration.")

st.markdown("**Download a scenario as TOML**")
cols = st.columns(min(len(items), 4))
for i, sc in enumerate(items):
    with cols[i % len(cols)]:
        st.download_button(S.safe(sc.name), data=functools.partial(SW.scenario_key, sc), file_name=SW.scenario_file_name(sc),
                           mime="application/toml", key=f"toml_{version}_{i}", on_click="ignore",
                           icon=":material/download:", help="Scenario TOML file (README, Design studies)")

u1, u2 = st.columns([3, 2])
with u1:
    uploaded = S.file_uploader("Add a scenario from a TOML file", type=["toml", "txt"], key="upload_scenario",
                                help="Layout of data/scenarios/*.toml; every key is optional.")
    if uploaded is not None:
        attempt = st.session_state.get(ATTEMPT_KEY)
        if attempt is None or attempt["file_id"] != uploaded.file_id:
            try:
                sc, renamed = SW.scenario_from_upload(S.upload_bytes(uploaded, "scenario"), uploaded.name, T.scenarios(), cal)
            except InputError as exc:
                st.session_state[ATTEMPT_KEY] = {"file_id": uploaded.file_id, "error": str(exc)}
            else:
                st.session_state[ATTEMPT_KEY] = {"file_id": uploaded.file_id, "error": None}
                note = " (renamed: the name was taken)" if renamed else ""
                changed(SW.add_scenario(T.scenarios(), sc),
                        f"Scenario '{S.safe(sc.name)}' added from {S.safe(uploaded.name)}{note}.")
        attempt = st.session_state[ATTEMPT_KEY]
        if attempt["error"]:
            S.show_error(attempt["error"])
            st.caption("The scenario list is unchanged.")
    with S.on_demand_box("Keys of a scenario file", "scenario_keys", icon=":material/table_view:") as box:
        if box.open:  # a static table the browser would otherwise draw on every visit
            S.table(SW.scenario_key_table(), "scenario_file_keys.csv", "scenario_keys")
with u2:
    st.write("")
    if st.button("Add the example scenarios (data/scenarios)", icon=":material/library_add:", key="add_examples"):
        new = [s for s in SW.example_scenarios() if s.name not in names]
        current = T.scenarios()
        for s in new:
            current = SW.add_scenario(current, s)
        if new:
            changed(current, "Added " + ", ".join(f"'{S.safe(s.name)}'" for s in new) + ".")
        st.info("The example scenarios are in the list already.")

# ---------------------------------------------------------------------------------------------
def number(name, base, key_suffix):
    """The number input of scenario field ``name``, starting from scenario ``base``'s value."""
    label, lo, hi, step, fmt, extra = SW.SCENARIO_NUMBERS[name]
    ref = SW.baseline_value(name, cal)
    source = "calibrated" if name in SW.CALIBRATED_FIELDS else "machine" if name in SW.MACHINE_FIELDS else "baseline"
    help_text = f"{source}: {ref:.6g}" + (f". {extra}" if extra else "")
    shown = float(SW.shown_value(base, name, cal))
    return st.number_input(label, min_value=float(lo), max_value=float(hi), value=min(max(shown, lo), hi),
                           step=float(step), format=fmt, key=f"sc_{name}_{key_suffix}", help=help_text)


def scenario_editor():
    """Choose a scenario, change its values in a form, save them to it or add them as a new one; or remove it."""
    target = st.selectbox("Scenario to start from", list(range(len(items))), format_func=lambda i: items[i].name,
                          key=f"scenario_target_{version}",
                          help="Change its values, then save them to it or add them as a new scenario under a new name.")
    base = items[target]
    suffix = f"{version}_{target}"
    with st.form(f"scenario_form_{suffix}"):
        values = {"name": st.text_input("Name", value=base.name, key=f"sc_name_{suffix}", max_chars=80)}
        h, d, f = st.columns(3)
        with h:
            st.markdown("**Hydraulic working system**")
            values["hydraulics_enabled"] = st.checkbox("Hydraulics on (off: driving unit only)", value=not base.driving_only,
                                                       key=f"sc_enabled_{suffix}")
            values["pump"] = st.radio("Pump", list(SW.PUMPS), index=list(SW.PUMPS).index(base.pump), format_func=SW.PUMPS.get,
                                      key=f"sc_pump_{suffix}")
            for name in ("pump_flow_scale", "variable_flow_l_per_min", "pump_pressure_bar", "hydraulic_efficiency",
                         "relief_time_fraction", "relief_pressure_bar"):
                values[name] = number(name, base, suffix)
        with d:
            st.markdown("**Driving unit**")
            for name in ("sprocket_torque_nm", "sprocket_torque_scale", "max_travel_speed_m_per_s", "max_travel_speed_scale"):
                values[name] = number(name, base, suffix)
        with f:
            st.markdown("**Field work**")
            for name in ("working_width_m", "field_efficiency", "fuel_density_kg_per_l", "co2_kg_per_l", "fuel_price_per_l"):
                values[name] = number(name, base, suffix)
        b1, b2 = st.columns(2)
        save = b1.form_submit_button(f"Save changes to '{S.safe(base.name)}'", icon=":material/save:", key=f"sc_save_{version}")
        add = b2.form_submit_button("Add as a new scenario", type="primary", icon=":material/add:", key=f"sc_add_{version}")

    if save or add:
        try:
            sc = SW.scenario_from_values(values, cal)
            if add:  # a new scenario under the name of an existing one gets a number
                sc = SW.with_unique_name(sc, T.scenarios())
            new = SW.add_scenario(T.scenarios(), sc) if add else SW.update_scenario(T.scenarios(), target, sc)
        except InputError as exc:
            S.show_error(exc)
            st.caption("The scenario list is unchanged.")
        else:
            changed(new, f"Scenario '{S.safe(sc.name)}' {'added' if add else 'saved'}.")

    if st.button(f"Remove '{S.safe(base.name)}'", disabled=len(items) <= 1, icon=":material/delete:", key=f"sc_remove_{version}"):
        changed(SW.remove_scenario(T.scenarios(), target), f"Scenario '{S.safe(base.name)}' removed.")


st.header("Build or edit a scenario")
# drawn while its box is open: the form's twenty inputs cost the browser more than the rest of the page together
with S.on_demand_box("Values of a scenario: change them, then save them or add them as a new scenario",
                     "scenario_editor", icon=":material/edit:") as editor:
    if editor.open:
        scenario_editor()

# ---------------------------------------------------------------------------------------------
st.header("Two scenarios, map against map")
st.caption("Scenario B beside scenario A (each on its own colour scale unless shared), and B - A (diverging colours "
           "centred on 0). Magenta (A and B maps) and yellow / magenta (difference): fuel-optimal operation (the lowest "
           "engine speed within 0.1 % of the least fuel, so a nearly flat optimum, as with a variable pump, does not "
           "zig-zag between near-equal minima). "
           "Red, dashed and shaded: operating points where a relief event (pump at the relief pressure) would demand "
           "more than full-load power, so the governor could not hold the speed (stall risk). Choose *Engine load "
           "reserve* or *Engine power during a relief event* as the quantity to see the margins themselves.")
limits = AW.slider_ranges(cal)
(n_lo, n_hi), search_default = limits.speed_span, limits.search
v_top = limits.scenario_travel_top
labels = {k: f"{v[1]} [{v[2]}]" for k, v in plots.MAP_QUANTITIES.items()}
m1, m2, m3 = st.columns([2, 2, 1])
with m1:
    offered = T.pair_names()
    first_a, first_b = F.first_pair(offered)
    name_a = st.selectbox("Scenario A", offered, index=offered.index(first_a), key=f"pair_a_{version}")
    name_b = st.selectbox("Scenario B", offered, index=offered.index(first_b), key=f"pair_b_{version}",
                          help="The scenario list, then the example scenarios (data/scenarios) not in it.")
    quantity = st.selectbox("Quantity", list(labels), format_func=labels.get, key="pair_quantity")
with m2:
    axis = st.radio("Second axis", list(AW.MAP_AXES), format_func=AW.MAP_AXES.get, horizontal=True,
                    key="pair_axis")
    drawn = (st.session_state.get("pair_style", F.STYLES[0]), st.session_state.get("pair_resolution", T.DEFAULT_RESOLUTION),
             "shown" if st.session_state.get("pair_stall", True) else "hidden")
    # in a popover, as the ranges below: the browser draws a slider and its neighbours once opened, not every visit
    with st.popover(f"Display: {drawn[0]}, {drawn[1]} x {drawn[1]}, stall risk {drawn[2]}",
                    icon=":material/palette:"):
        resolution = st.select_slider("Resolution [points per axis]", [21, 51, 101, 151], value=T.DEFAULT_RESOLUTION,
                                      key="pair_resolution")
        style = st.radio("Style", F.STYLES, horizontal=True, key="pair_style")
        show_stall = st.toggle("Show stall risk", value=True, key="pair_stall",
                               help="Operating points where a relief event would stall the engine (red, dashed, "
                                    "shaded).")
with m3:
    shared_scale = st.toggle("Shared colour scale", key="pair_shared_scale",
                             help="Off: each map spans its own values. On: equal colours mean equal values.")
speed_range, second_range, optimal_range, _ = T.range_form("pair", axis, limits, (0.0, v_top), limits.travel_span)

if speed_range[0] >= speed_range[1] or second_range[0] >= second_range[1]:
    st.error("Each range needs a start below its end.")
else:
    try:
        maps, args = F.pair_maps(wb, T.scenario_by_name(name_a), T.scenario_by_name(name_b), axis, speed_range,
                                 second_range, resolution, optimal_range)
        build, inputs = F.pair_figure(maps, args, quantity, style, show_stall, shared_scale)
        S.show_figure(build, "scenario_pair", inputs)
        S.show_figure(lambda: plots.scenario_difference_figure(maps, quantity, bool(show_stall)),
                      "scenario_difference", inputs, on_demand="Map: difference B - A")
    except InputError as exc:
        S.show_error(exc)
    else:
        st.subheader("Relief events")
        st.caption("Share of the feasible map points where a relief event would overload the engine, the smallest "
                   "load reserve along the fuel-optimal curve [kW] and how many of its travel speeds carry a stall risk.")
        S.table(SW.relief_summary(maps), "scenario_relief_events.csv", "relief_summary")
        c1, c2 = st.columns(2)
        with c1:
            S.csv_button(lambda: SW.scenario_map_table(maps), f"scenario_maps_{axis}_{resolution}x{resolution}.csv",
                         "pair_grid", "Download both grids (CSV)")
        with c2:
            S.csv_button(SW.scenario_optimal_table(maps), "scenario_fuel_optimal_operation.csv", "pair_optimal",
                         "Download both fuel-optimal curves (CSV)")

# ---------------------------------------------------------------------------------------------
st.header("Comparison at the fuel-optimal point")
st.caption("Per travel speed, each scenario's fuel-optimal engine speed and displacement, fuel rate, fuel and CO2 per "
           "hectare (cost when every scenario compared has a fuel price), how its fuel compares with the first "
           "scenario chosen, and the load reserve and stall risk of a relief event at that optimum.")
# by default the scenario list and the pair mapped above, so that the comparison is never the baseline alone
chosen = st.multiselect("Scenarios (the first is the reference)", offered, default=list(dict.fromkeys([*names, name_b])),
                        key=f"compare_{version}", help="The scenario list, then the example scenarios not in it.")
answer_text = st.text_input("Fuel per hectare at travel speeds [m/s]",
                            R.format_travel_speeds(limits.named_travel_speeds), key="compare_answer_speeds",
                            help="Comma-separated travel speeds: the answer table lists each scenario at each.")
shown = {k: st.session_state.get(k, d) for k, d in (("compare_travel", limits.travel_chart),
                                                     ("compare_step", F.TRAVEL_STEP_M_PER_S),
                                                     ("compare_search", search_default),
                                                     ("compare_search_step", F.SEARCH_STEPS_RPM[0]))}
# in a popover, as the maps' ranges (pages._studies.range_form): drawn by the browser once opened
settings = st.popover(f"Chart and search: travel speeds {shown['compare_travel'][0]:g}-{shown['compare_travel'][1]:g} m/s "
                      f"in steps of {shown['compare_step']:g} m/s, engine speeds {shown['compare_search'][0]:g}-"
                      f"{shown['compare_search'][1]:g} rpm in steps of {shown['compare_search_step']:g} rpm",
                      icon=":material/tune:")
k1, k2, k3 = settings.columns(3)
with k1:
    v_lo, v_hi = st.slider("Travel speeds of the chart [m/s]", 0.01, v_top, limits.travel_chart, step=0.01,
                           key="compare_travel", help="Default: from about 0.2 of the HST's top speed at the reference "
                           "engine speed (below it the fuel per hectare climbs steeply and dwarfs the rest) to that speed.")
with k2:
    v_step = st.number_input("Travel speed step [m/s]", min_value=0.01, max_value=1.0, value=F.TRAVEL_STEP_M_PER_S, step=0.01,
                             format="%.2f", key="compare_step")
with k3:
    search = st.slider("Engine speeds searched [rpm]", n_lo, n_hi, search_default, step=10.0,
                       key="compare_search")
    n_step = st.select_slider("Search step [rpm]", F.SEARCH_STEPS_RPM, value=F.SEARCH_STEPS_RPM[0], key="compare_search_step")
at_speed = st.radio("Compare", ["at each scenario's optimum", "at a chosen engine speed"], horizontal=True,
                    key="compare_mode")
fixed_speed = None
if at_speed != "at each scenario's optimum":
    fixed_speed = float(st.number_input("Engine speed [rpm]", min_value=float(n_lo), max_value=float(n_hi),
                                        value=float(search_default[0] + search_default[1]) / 2, step=10.0,
                                        key="compare_engine_speed"))

if not chosen:
    st.info("Choose one or more scenarios to compare.")
else:
    keys = tuple(SW.scenario_key(T.scenario_by_name(n)) for n in chosen)
    try:
        named = tuple(float(v) for v in R.parse_travel_speeds(answer_text))
        answer, comparison, build, inputs = F.comparisons(wb, keys, named, search, n_step, fixed_speed, (v_lo, v_hi),
                                                          v_step)
    except InputError as exc:
        S.show_error(exc)
    else:
        st.subheader("Fuel per hectare at the travel speeds named")
        S.table(R.answer_table(answer, named), "scenario_fuel_per_hectare.csv", "answer")
        if "cost_per_ha" not in comparison and any(T.scenario_by_name(n).fuel_price_per_l > 0 for n in chosen):
            st.caption("No cost per hectare: not every scenario compared has a fuel price.")
        S.show_figure(build, "scenario_comparison", inputs)
        on_limit = comparison[comparison["at_search_limit"]]
        if len(on_limit):
            st.warning(f"{len(on_limit)} of {len(comparison)} points lie on a limit of the search (an end of the engine "
                       "speed range, or full displacement): the true optimum may lie outside it, so savings there "
                       "compare search limits. Widen the range or compare at a chosen engine speed.",
                       icon=":material/border_outer:")
        for flow_note in dict.fromkeys(n for n in comparison["note"] if n):
            st.warning(S.safe(flow_note) + ": the variable pump then delivers more flow than the fixed one, so the comparison "
                       "is not of the same hydraulic work.", icon=":material/water_drop:")
        if st.toggle("Show the full table (every travel speed of the chart)", key="compare_full_table"):
            st.caption("Columns: travel speed [m/s], optimum engine speed [rpm] and displacement [%], fuel rate [kg/h], "
                       "SFC [g/kWh], load factor [-], field capacity [ha/h], fuel [L/ha], CO2 [kg/ha], cost [per ha], "
                       "saving [L/ha and %; positive: uses less than the reference], load reserve and relief-event "
                       "engine power [kW].")
            S.table(comparison, "scenario_comparison.csv", "comparison",
                    column_config={"feasible": st.column_config.CheckboxColumn("feasible"),
                                   "stall_risk": st.column_config.CheckboxColumn("stall_risk")})

"""Logs: raw field logs in, one row per steady window out (the field dataset); duty cycle along a log."""

import contextlib

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.workbench import log_workbench as LW
from pages import _log_steps as L
from pages import _shared as S
from pages._log_steps import AS_HEADER, NOT_IN_FILE
from pages._projects import log_summary_record

MAPPING_KEY = "logs_column_choices"  # per log: the column and unit chosen for each channel
SETTINGS_KEY = "logs_settings_applied"  # the detection settings and fuel density last applied
SOURCES = {"examples": f"{LW.SYNTHETIC} example logs (shipped)", "upload": "Upload raw logs"}

S.page_header(
    "Logs",
    "Raw logs (one sample per row, any sampling rate) are read, their speeds smoothed with a moving average and the "
    "fuel supply flow cleaned of cavitation spikes with a Hampel filter; stretches of steady engine and travel speed "
    "become operating conditions (settling after the load-induced speed dip removed), averaged into the layout of the "
    "field dataset. Engine power comes from fuel through the Willans line of the calibration in use. A log with a "
    "problem is refused with the file, column and row named; nothing changes in the data in use until you press "
    "the button below the summary.",
)


def number_formats(df):
    """Column display formats of a log table (engine speeds without decimals and so on)."""
    return {c: st.column_config.NumberColumn(c, format=f) for c, f in LW.column_formats(df.columns).items()}


@contextlib.contextmanager
def transient():
    """A place for progress bars, cleared once the work inside is done."""
    slot = st.empty()
    with slot.container():
        yield
    slot.empty()


# ---------------------------------------------------------------------------------------------
# Widgets
# ---------------------------------------------------------------------------------------------


def settings_form():
    """Every LogSettings field and the fuel density, applied together; returns (settings values, density).

    The form is drawn only while its expander is open (its inputs slow down every page switch); the values applied
    are kept in the session and used while it is closed.
    """
    kept = st.session_state.setdefault(SETTINGS_KEY, L.default_settings())
    values = {}
    with st.expander("Detection settings (filters, thresholds, tolerances)", key="logset_open",
                     on_change="rerun") as box:
        if not box.open:
            return {k: v for k, v in kept.items() if k != "density"}, kept["density"]
        with st.form("log_settings"):
            cols = st.columns(len(LW.SETTING_GROUPS))
            for col, (group, title) in zip(cols, LW.SETTING_GROUPS.items(), strict=True):
                with col:
                    st.markdown(f"**{title}**")
                    if group == "read":
                        for name, choices in LW.SETTING_CHOICES.items():
                            options = list(choices)
                            values[name] = st.radio(LW.SETTING_LABELS[name], options,
                                                    index=options.index(kept[name]), format_func=choices.get,
                                                    key=f"logset_{name}")
                    for f in LW.SETTING_FIELDS:
                        if f.group == group:
                            values[f.name] = st.number_input(f"{f.label} [{f.unit}]", min_value=f.min_value,
                                                             value=kept[f.name], step=f.step, format=f.fmt,
                                                             key=f"logset_{f.name}", help=f.help)
                    if group == "filter":
                        density = st.number_input("Fuel density [kg/L]", min_value=0.501, max_value=1.199,
                                                  value=kept["density"], step=0.005, format="%.3f",
                                                  key="logset_density", help="Net fuel [L/min] to fuel rate [kg/h].")
            st.form_submit_button("Apply settings", icon=":material/tune:")
    st.session_state[SETTINGS_KEY] = {**values, "density": density}
    return values, density


def mapping_widgets(tag, options, channels, chosen):
    """Column and unit selectboxes of one log, starting from ``chosen``; returns the choices made."""
    made = {}
    cols = st.columns(3)
    for k, (channel, (description, required, unit_labels)) in enumerate(channels.items()):
        with cols[k % 3]:
            choice = chosen.get(channel, NOT_IN_FILE)
            made[channel] = st.selectbox(f"{channel}{' (required)' if required else ''}", options,
                                         index=options.index(choice) if choice in options else 0,
                                         key=f"logmap_{tag}_{channel}", help=description)
            if len(unit_labels) > 1 and made[channel] != NOT_IN_FILE:
                unit_options = [AS_HEADER, *unit_labels]
                unit = chosen.get(f"{channel} unit", AS_HEADER)
                made[f"{channel} unit"] = st.selectbox(
                    f"{channel} unit", unit_options, index=unit_options.index(unit) if unit in unit_options else 0,
                    key=f"logunit_{tag}_{channel}",
                    help=f"'{AS_HEADER}': the unit written in the header (for example 'Fuel in (L/h)'), "
                         f"else {unit_labels[0]}.")
    return made


def column_mapping(i, file):
    """Column and unit choices of one log; ``(column_map, units)``, or None when its header is unreadable.

    The selectboxes are drawn only while their expander is open (dozens per log slow down every page
    switch); the choices made are kept in the session and used while it is closed.
    """
    try:
        headers = LW.header(file)
    except InputError as exc:
        S.show_error(exc)
        return None
    auto_map, auto_units = LW.auto_mapping(headers)
    channels = LW.channels()
    missing = [c for c, (_d, required, _u) in channels.items() if required and c not in auto_map]
    tag = f"{i}_{file.digest[:12]}"
    kept = st.session_state.setdefault(MAPPING_KEY, {})
    chosen = kept.get(tag) or L.automatic_choices(headers)
    title = f"Columns of {S.safe(file.name)}" + (": required columns not found, choose them here" if missing else
                                            " (matched automatically; correct them here)")
    with st.expander(title, expanded=bool(missing), key=f"logmap_open_{tag}", on_change="rerun") as box:
        if box.open:
            chosen = kept[tag] = mapping_widgets(tag, [NOT_IN_FILE, *headers], channels, chosen)
            found = ", ".join(f"{c}: {u}" for c, u in auto_units.items() if u)
            st.caption(f"Units found in the headers: {S.safe(found or 'none')}. Columns left out are not read.")
    return L.mapping_of(chosen)


def duty_cycle_section(loaded, names, wb):
    """The model evaluated along one of the ``loaded`` logs: fuel totals against the logged fuel, the power and fuel
    figure, the totals table and the samples' download."""
    st.caption("The model (calibration in use) evaluated along the log at block means of engine speed, travel speed "
               "and the logged pump pressure (sprocket torque: the calibration's representative value), fuel "
               "integrated over the whole log and compared with the logged net fuel.")
    left, right = st.columns([3, 1])
    duty_index = left.selectbox("Log", range(len(loaded)), format_func=lambda k: names[k], key="logs_duty_log")
    step_s = right.number_input("Averaging step [s]", min_value=0.05, max_value=600.0, value=L.DEFAULT_STEP_S,
                                step=0.5, format="%.2f", key="logs_duty_step")
    file, key, _summary = loaded[duty_index]
    with transient():
        duty = L.cached_duty_cycle(key, wb.calibration_json, float(step_s), _data=file.data,
                                   _calibration=wb.calibration)
    if duty.error:
        S.show_error(duty.error)
        return
    res = duty.value
    cols = st.columns(4)
    cols[0].metric("Simulated fuel", f"{res.simulated_fuel_kg:.4f} kg")
    cols[1].metric("Logged fuel", "n/a" if res.measured_fuel_kg is None else f"{res.measured_fuel_kg:.4f} kg")
    cols[2].metric("Simulated - logged", "n/a" if res.fuel_error_pct is None else f"{res.fuel_error_pct:+.2f} %")
    cols[3].metric("Duration", f"{res.duration_s:.0f} s", help=f"distance {res.distance_m:.0f} m")
    if res.infeasible_time_s:
        st.warning(f"{res.infeasible_time_s:.0f} s of the log are at points the model finds infeasible; their fuel "
                   "is integrated at the model's value.")
    S.show_figure(lambda: plots.log_duty_cycle_figure(res, file.name, file.synthetic), "log_duty_cycle",
                  (key, file.name, file.synthetic, wb.calibration_json, float(step_s)))
    S.table(LW.duty_cycle_totals(res), "log_duty_cycle_totals.csv", "log_duty_totals", label="Download totals (CSV)")
    S.csv_button(lambda: res.samples, "log_duty_cycle_samples.csv", "log_duty_samples", label="Download samples (CSV)")


# ---------------------------------------------------------------------------------------------
# Page
# ---------------------------------------------------------------------------------------------

wb = S.get_workbench()
source = st.radio("Logs", list(SOURCES), format_func=SOURCES.get, horizontal=True, key="logs_source")
if source == "examples":
    files = list(LW.example_log_files())
    st.warning(f"**{LW.SYNTHETIC} logs**, made by the model itself (default calibration, sensor noise of article "
               "Table 3, governor droop, cavitation spikes); they show how the page works and are not measurements. "
               + " ".join(f"`{line}`." for line in LW.example_log_description()), icon=":material/science:")
else:
    uploads = S.file_uploader("Raw logs (CSV)", type=["csv", "txt", "tsv"], accept_multiple_files=True,
                               key="logs_upload", help="One header row naming the columns (time and engine speed "
                               "at least), one sample per row; comma, semicolon or tab separated.")
    if not uploads:
        st.info("Upload one or more raw logs, or choose the example logs above.")
        st.stop()
    files = []
    for u in uploads:  # a file over the budget is refused unread; the others are read
        try:
            files.append(LW.log_file(u.name, S.upload_bytes(u, "logs")))
        except InputError as exc:
            S.show_error(exc)
    if not files:
        st.stop()

values, density = settings_form()
try:
    settings = LW.settings_from_values(values)
except InputError as exc:
    S.show_error(f"Settings not applied: {exc}")
    st.stop()
window_items = LW.settings_items(settings, "windows")
pitch = float(wb.calibration.sprocket_pitch_diameter_mm)

st.subheader("Files")
outcomes, loaded = [], []
for i, file in enumerate(files):
    mapping = column_mapping(i, file)
    if mapping is None:
        outcomes.append(None)
        continue
    column_map, units = mapping
    key = L.log_key(file, column_map, units, settings, density, pitch)
    with transient():
        info = L.cached_info(key, _data=file.data)
        summary = info if info.error else L.cached_summary(key, window_items, wb.calibration_json, _data=file.data,
                                                           _calibration=wb.calibration)
    outcomes.append(info)
    if summary.error:
        S.show_error(summary.error)
        continue
    loaded.append((file, key, summary.value))

overview = LW.overview_table(files, outcomes, [next((s for f, _k, s in loaded if f is file), None) for file in files])
S.table(overview, "logs_overview.csv", "logs_overview", label="Download overview (CSV)")
if not loaded:
    st.warning("No log could be used; the data and calibration in use are unchanged.")
    st.stop()

names = [file.name for file, *_ in loaded]
summaries = [s for *_, s in loaded]

st.subheader("Signals")
left, right = st.columns([3, 1])
plot_index = left.selectbox("Log to plot", range(len(loaded)), format_func=lambda k: names[k], key="logs_plot")
max_points = right.select_slider("Points per trace", L.POINTS_CHOICES, value=L.DEFAULT_POINTS, key="logs_points",
                                 help="Every trace is min/max-decimated to this many points for display; the "
                                      "analysis always uses every sample.")
figure_box = st.container()

st.subheader("Steady windows")
choices = LW.window_choices(names, summaries)
removed = st.multiselect("Leave windows out of the summary", list(choices), format_func=choices.get,
                         key=f"logs_removed_{LW.choices_signature(choices)}",
                         help="A window left out is shaded grey in the plot and dropped from the summary.")
windows = LW.windows_table(summaries, removed)
S.table(windows, "log_windows.csv", "log_windows", label="Download windows (CSV)", column_config=number_formats(windows))

with figure_box:
    file, key, _summary = loaded[plot_index]
    inputs = L.figure_inputs(key, window_items, LW.windows_of(removed, plot_index), max_points, file.synthetic,
                             wb.calibration_json)
    with transient():  # its progress bars go once the figure is built
        fig = S.kept_figure(lambda: L.log_figure(inputs, file.data, wb.calibration), "log_channels", inputs)
    S.show_figure(fig, "log_channels")

st.subheader("Summary")
result = LW.leave_out(summaries, removed)
table = result.table
st.caption(f"{len(table)} condition(s) from {len(loaded)} log(s): the field dataset's columns, then the source, "
           "label, window position, spikes removed and the standard deviation of each signal over the window.")
S.table(table, "log_summary.csv", "log_summary", label="Download summary (CSV)", column_config=number_formats(table))
if result.unavailable:
    st.warning("Results these logs cannot give (their cells are empty; the summary cannot be the field dataset):\n"
               + "\n".join(f"- **{k}**: {S.safe(reason)}" for k, reason in result.unavailable.items()))
with st.expander(f"Notes ({len(result.notes)})"):
    st.markdown("\n".join(f"- {S.safe(note)}" for note in result.notes) or "No notes.")

summary_source = LW.summary_source([file for file, *_ in loaded])
if LW.in_use(wb, result, summary_source):
    st.success("This summary is the field dataset in use.", icon=":material/check_circle:")
if st.button("Use this summary as the field dataset", type="primary", icon=":material/input:", key="logs_use",
             disabled=table.empty, help="Checks the table like an uploaded field CSV and recalibrates the model; "
                                        "manual overrides in force are kept."):
    S.apply_action(lambda: LW.use_as_field_dataset(S.get_workbench(), result, summary_source),
                   "Checking the summary and recalibrating the model...",
                   f"The summary of {len(table)} steady window(s) is now the field dataset ({S.safe(summary_source)}); "
                   "the model was recalibrated.",
                   log_summary=log_summary_record(summary_source, [file for file, *_ in loaded],
                                                  LW.settings_items(settings), density, removed))

st.subheader("Duty cycle along a log")
# drawn only while open (its inputs, metrics, table and figure cost the browser on every visit; see S.on_demand_box)
with S.on_demand_box("Simulated against logged fuel along a log: totals, figure and samples", "log_duty_cycle",
                     icon=":material/timeline:") as duty_box:
    if duty_box.open:
        duty_cycle_section(loaded, names, wb)

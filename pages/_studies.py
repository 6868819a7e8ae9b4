"""Session state, cached analyses and Monte Carlo runs of the design-study sections (not a page: underscore).

Cached functions are keyed on plain values: calibration JSON text, scenario TOML text, dataset
fingerprints and grid numbers. Monte Carlo runs report progress, so they are kept in the session
(keyed on the data, the calibration options, the draws and the seed) instead of ``st.cache_data``.
"""

from __future__ import annotations

import streamlit as st

from collector_model import plots
from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration
from collector_model.model.simulation import Scenario
from collector_model.plots import transient_figures
from collector_model.studies import analysis
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reproduction_workbench as RW
from collector_model.workbench import study_workbench as SW
from collector_model.workbench import transient_workbench as TW
from collector_model.workbench import validation_workbench as VW
from pages import _shared as S

SCENARIOS_KEY = "study_scenarios"
MONTE_CARLO_KEY = "monte_carlo_runs"
BAND_KEY = "fuel_band_runs"
#: Monte Carlo runs and fuel bands kept per session (oldest dropped first).
KEEP_RUNS = 4


# ---------------------------------------------------------------------------------------------
# Scenario list in the session
# ---------------------------------------------------------------------------------------------


#: The scenario list a session starts with.
FIRST_SCENARIOS = (Scenario(),)


def scenarios():
    """The session's named scenarios (a tuple; the baseline until the user adds more)."""
    return st.session_state.setdefault(SCENARIOS_KEY, FIRST_SCENARIOS)


def set_scenarios(items):
    from pages import _projects  # imports this module's helpers

    st.session_state[SCENARIOS_KEY] = tuple(items)
    _projects.persist()


def scenario_by_name(name):
    """The session's scenario of that name, else the example scenario of that name, else the first."""
    return SW.scenario_by_name(scenarios(), name)


def pair_names():
    """Names offered for a map-against-map pair (:func:`SW.pair_names` of the session's scenarios)."""
    return SW.pair_names(scenarios())


# ---------------------------------------------------------------------------------------------
# Cached analyses
# ---------------------------------------------------------------------------------------------


@st.cache_data(show_spinner="Finding the fuel-optimal points...", max_entries=16)
def cached_comparison(cal_json, scenario_keys, travel, engine_speed_range_rpm, engine_speed_step_rpm,
                      engine_speed_rpm=None):
    """Comparison table of scenarios (TOML texts) at the travel speeds ``travel`` (a tuple) [m/s]."""
    items = [SW.scenario_from_key(k) for k in scenario_keys]
    return SW.comparison_table(Calibration.from_json(cal_json), items, list(travel),
                               tuple(engine_speed_range_rpm), float(engine_speed_step_rpm), engine_speed_rpm)


@st.cache_data(show_spinner=False, max_entries=1)
def cached_reproduction():
    """The article's claims recomputed on the embedded study data (:func:`RW.reproduction_frame`)."""
    return RW.reproduction_frame()


@st.cache_data(show_spinner="Optimising across the plausible HST tails...", max_entries=4)
def cached_tail_band(cal_json, travel):
    """Fuel-optimal operation across the plausible HST tails at the travel speeds ``travel`` (a tuple) [m/s]."""
    return RW.tail_band(Calibration.from_json(cal_json), list(travel))


def tail_band_section(wb, key):
    """The band of fuel-optimal operation across the plausible HST tails: its figure, and its tables, each in an
    expander whose content is computed and drawn only while it is open (the band takes seconds to optimise)."""

    def band():
        return cached_tail_band(wb.calibration_json, RW.TAIL_BAND_SPEEDS_M_PER_S)

    try:
        S.show_figure(lambda: plots.tail_band_figure(*band()), key, S.figure_inputs(),
                      on_demand="Figure: the optimum band across the tails")
        with S.on_demand_box("The tails spanned, and the band as a table", f"{key}_tables",
                             icon=":material/table_view:") as box:
            if box.open:
                shown, tails = band()
                st.caption(f"{len(tails)} tails span the band.")
                S.table(tails, "hst_tails_plausible.csv", f"{key}_tails")
                S.table(shown, "hst_tail_optimum_band.csv", f"{key}_band")
    except InputError as exc:
        S.show_error(exc)


@st.cache_data(show_spinner=False, max_entries=8)
def cached_hst_tail_sensitivity(cal_json, drop_pct_per_10pct):
    """Driving-only optima at 0.2-0.8 m/s for the usual HST tails and the one chosen [% of peak per 10 %]."""
    drops = sorted({0.0, 2.5, 5.0, 10.0, 20.0, float(drop_pct_per_10pct)})
    return analysis.hst_tail_sensitivity(Calibration.from_json(cal_json), [0.2, 0.4, 0.6, 0.8], drops)


@st.cache_data(show_spinner="Simulating both scenarios...", max_entries=8)
def cached_scenario_maps(cal_json, key_a, key_b, axis, engine_speed_range_rpm, second_range, resolution,
                         optimal_speed_range_rpm):
    request = AW.MapRequest(axis, tuple(engine_speed_range_rpm), tuple(second_range), int(resolution),
                                   tuple(optimal_speed_range_rpm))
    return SW.compute_scenario_maps(Calibration.from_json(cal_json), SW.scenario_from_key(key_a),
                                    SW.scenario_from_key(key_b), request)


@st.cache_data(show_spinner="Computing the ASABE baseline...", max_entries=8)
def cached_asabe(cal_json, token, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l, _field, load="representative"):
    """ASABE baseline of a calibration (JSON) on the field table identified by ``token``, at validation's ``load``."""
    return VW.asabe_study(Calibration.from_json(cal_json), _field, rated_power_kw, rated_speed_rpm, fuel_density_kg_per_l,
                          load)


def asabe_inputs(prefix, machine):
    """The ASABE baseline's rated power [kW], rated engine speed [rpm] and fuel density [kg/L] (the machine's and
    the baseline scenario's by default): the same inputs and bounds on every page, in a popover whose label says the
    values in use (the browser draws its inputs only once it is opened; the script runs them, so they hold)."""
    keys = (f"{prefix}_rated_power", f"{prefix}_rated_speed", f"{prefix}_density")
    defaults = (float(machine.rated_power_kw), float(machine.rated_speed_rpm), S.scenario_value("fuel_density_kg_per_l"))
    power, speed, density = (st.session_state.get(k, d) for k, d in zip(keys, defaults, strict=True))
    with st.popover(f"Baseline inputs: rated {power:g} kW at {speed:g} rpm, fuel {density:g} kg/L", icon=":material/tune:"):
        a1, a2, a3 = st.columns(3)
        rated_power = a1.number_input("Rated power P_rated [kW]", min_value=0.1, max_value=500.0, value=defaults[0],
                                      step=0.1, key=keys[0], help="Stands in for the standard's rated PTO power. "
                                      f"Machine specification: {machine.rated_power_kw:g} kW")
        rated_speed = a2.number_input("Rated engine speed N_rated [rpm]", min_value=100.0, max_value=6000.0,
                                      value=defaults[1], step=10.0, key=keys[1],
                                      help=f"Machine specification: {machine.rated_speed_rpm:g} rpm")
        density = S.scenario_number(a3, "fuel_density_kg_per_l", key=keys[2], help="Converts the standard's L/h to kg/h")
    return float(rated_power), float(rated_speed), float(density)


@st.cache_data(show_spinner="Calibrating once per held-out field...", max_entries=8)
def cached_cross_validation(token, willans_source, hydraulic_engine_power, _datasets, load="representative"):
    """Leave-one-field-out cross-validation of the tables identified by ``token``."""
    return VW.cross_validation_study(_datasets, willans_source, hydraulic_engine_power, load)


def efficiency_figures(wb):
    """``{key: build}`` of the Efficiencies page's hydraulic and HST figures of the workbench ``wb`` (``build()`` makes
    the figure; each depends on the data and calibration only: :func:`pages._shared.figure_inputs`)."""
    cal, report = wb.calibration, wb.report
    return {"hydraulic": lambda: plots.hydraulic_tests_figure(report.hydraulic_tests, cal.hydraulic_efficiency,
                                                              cal.hydraulic_efficiency_std),
            "hst": lambda: plots.hst_figure(report.hst_points, cal, wb.datasets.sources.get("hst_reference", ""))}


def validation_figure(result):
    """The build of the Validation page's "validation" figure of a validation ``result`` (its inputs: the data and
    calibration with the load choice, :func:`pages._shared.figure_inputs`)."""
    return lambda: plots.validation_figure(result)


def warm_up_first_visits():
    """Fill the caches that the first visits of the Efficiencies and Validation pages compute on the default
    workspace, by the very calls those pages make with their widgets' initial values (the same function and arguments,
    so each page finds its entry), and build the figures those visits draw (:func:`pages._shared.warm_figure`). Runs
    outside any script run: every function it calls draws nothing."""
    wb = S.default_workbench()
    machine = wb.calibration.machine or wb.datasets.machine
    load = next(iter(VW.LOAD_OPTIONS))  # the Validation page's first choice
    cached_hst_tail_sensitivity(wb.calibration_json, float(RW.DEFAULT_TAIL_PCT_PER_10PCT))
    for key, build in efficiency_figures(wb).items():
        S.warm_figure(build, key, S.workbench_figure_inputs(wb), wb)
    result = S.cached_validation(wb.calibration_json, wb.token, wb.datasets.field, load)
    S.warm_figure(validation_figure(result), "validation", S.workbench_figure_inputs(wb, load), wb)
    S.cached_load_comparison(wb.calibration_json, wb.token, wb.datasets.field)
    cached_reproduction()
    cached_asabe(wb.calibration_json, wb.token, float(machine.rated_power_kw), float(machine.rated_speed_rpm),
                 float(Scenario().fuel_density_kg_per_l), wb.datasets.field, load)
    cached_cross_validation(wb.token, wb.willans_source, wb.hydraulic_engine_power, wb.datasets, load)


@st.cache_data(show_spinner="Integrating the run...", max_entries=16)
def cached_transient_run(cal_json, droop_key, lever_rpm, travel_speed_m_per_s, events, duration_s, step_s, scenario,
                         dynamics):
    """:func:`~collector_model.workbench.transient_workbench.transient_run` of a calibration (JSON) and the governor
    droop of :func:`~collector_model.workbench.validation_workbench.droop_key`: a visit with the same inputs (every
    page switch back to Transients) reuses it instead of integrating again."""
    return TW.transient_run(Calibration.from_json(cal_json), VW.droop_from_key(droop_key), lever_rpm,
                            travel_speed_m_per_s, events, duration_s, step_s, scenario, dynamics)


def transient_run(wb, droop, lever_rpm, travel_speed_m_per_s, events, duration_s, step_s, scenario, dynamics):
    """``(run, build, inputs)`` of the Transients page's run on the workbench ``wb`` with the governor ``droop``: the
    cached :func:`~collector_model.workbench.transient_workbench.transient_run` (lever [rpm], travel speed [m/s],
    events, duration [s], step [s], scenario, engine dynamics), and the build and inputs of its figure."""
    run = cached_transient_run(wb.calibration_json, VW.droop_key(droop), lever_rpm, travel_speed_m_per_s, events,
                               duration_s, step_s, scenario, dynamics)
    inputs = S.workbench_figure_inputs(wb, lever_rpm, travel_speed_m_per_s, TW.events_key(events), duration_s, step_s,
                                       scenario, dynamics)
    return run, (lambda: transient_figures.transient_figure(run[0])), inputs


def warm_up_transients_first_visit():
    """Integrate the run of the Transients page's first visit on the default workspace, with its widgets' initial
    values, and build its figure, for every session (:func:`pages._shared.warm_figure`). Runs outside any script
    run."""
    wb = S.default_workbench()
    cal = wb.calibration
    defaults = TW.page_defaults(cal)
    _run, build, inputs = transient_run(wb, TW.droop_of(wb.report), defaults["lever_rpm"],
                                        defaults["travel_speed_m_per_s"], TW.events_from_table(TW.DEFAULT_EVENTS),
                                        defaults["duration_s"], defaults["step_s"], FIRST_SCENARIOS[0],
                                        TW.dynamics_for(cal))
    S.warm_figure(build, "transient_run", inputs, wb)


@st.cache_data(show_spinner="Simulating the maps...", max_entries=12)
def cached_set_speed_maps(cal_json, droop_key, axis, engine_speed_range_rpm, second_range, resolution,
                          optimal_speed_range_rpm, pump_pressure_bar, sprocket_torque_nm, min_flow_l_per_min=0.0,
                          min_stall_margin_s=0.0):
    """Both maps over lever settings (governor droop ``droop_key``), their optima surviving a stall margin [s]."""
    request = AW.MapRequest(axis, tuple(engine_speed_range_rpm), tuple(second_range), int(resolution),
                                   tuple(optimal_speed_range_rpm), pump_pressure_bar, sprocket_torque_nm,
                                   float(min_flow_l_per_min), float(min_stall_margin_s))
    return VW.compute_set_speed_maps(Calibration.from_json(cal_json), request, VW.droop_from_key(droop_key))


# ---------------------------------------------------------------------------------------------
# Monte Carlo runs (with progress) kept in the session
# ---------------------------------------------------------------------------------------------


def _remember(store_key, key, value):
    runs = dict(st.session_state.get(store_key, {}))
    runs.pop(key, None)
    runs[key] = value
    while len(runs) > KEEP_RUNS:
        runs.pop(next(iter(runs)))
    st.session_state[store_key] = runs


def monte_carlo_key(wb, request):
    """What a Monte Carlo run depends on: the data, the calibration options, the draws and the seed."""
    return (wb.token, wb.willans_source, wb.hydraulic_engine_power, request.n_draws, request.seed)


def stored_monte_carlo(wb, request):
    return st.session_state.get(MONTE_CARLO_KEY, {}).get(monte_carlo_key(wb, request))


def _progress_callback(bar, prefix, start=0.0, share=1.0):
    def report(fraction, message):
        value = min(max(start + share * float(fraction), 0.0), 1.0)
        bar.progress(value, text=f"{prefix}: {message}")
    return report


def monte_carlo(wb, request, bar=None, start=0.0, share=1.0):
    """The Monte Carlo run of ``request`` on the identified calibration: from the session, or run with progress."""
    mc = stored_monte_carlo(wb, request)
    if mc is not None:
        return mc
    own = bar is None
    bar = bar or st.progress(0.0, text="Monte Carlo: starting")
    mc = VW.monte_carlo_study(wb.datasets, wb.identified, request, wb.hydraulic_engine_power,
                              progress=_progress_callback(bar, f"Monte Carlo, {request.n_draws} draws", start, share))
    if own:
        bar.empty()
    _remember(MONTE_CARLO_KEY, monte_carlo_key(wb, request), mc)
    return mc


def monte_carlo_form(form_key, default_draws=500, submit_label="Run Monte Carlo"):
    """Draws and seed inputs with a Run button in a form; returns ``(MonteCarloRequest, run_clicked)``."""
    with st.form(form_key):
        c1, c2, c3 = st.columns([1, 1, 1])
        draws = c1.number_input("Number of draws [-]", min_value=2, max_value=100_000, value=default_draws, step=50,
                                key=f"{form_key}_draws", help="Each draw perturbs every measurement by its sensor "
                                "accuracy and resamples the test conditions (bootstrap).")
        seed = c2.number_input("Random seed [-]", min_value=0, max_value=2**31 - 1, value=0, step=1,
                               key=f"{form_key}_seed", help="The same seed gives the same draws.")
        with c3:
            st.write("")
            run = st.form_submit_button(submit_label, type="primary", icon=":material/casino:")
    return VW.MonteCarloRequest(int(draws), int(seed)), run


#: Initial resolution of :func:`range_form` [points per axis].
DEFAULT_RESOLUTION = 101


def range_defaults(axis, limits, travel_default):
    """Initial ``(speed range, second-axis range, optimum search range)`` of :func:`range_form` (the server's warm-up
    computes a first visit's maps with them)."""
    return limits.search, (0.0, 100.0) if axis == "displacement" else travel_default, limits.search


def range_form(prefix, axis, limits, travel_bounds, travel_default, speed_word="Engine speed", resolutions=None,
               travel_help=None):
    """Range sliders of a map (and its resolution) in a form, applied together by its button, in a popover whose
    label says the ranges in use.

    A page rerun for every arrow-key step on a slider would drop the steps pressed while the maps
    recompute; in a form the sliders take effect together when applied. Returns ``(speed range,
    second-axis range, optimum search range, resolution)`` (resolution None without ``resolutions``).

    Parameters
    ----------
    prefix : str
        Form and widget key prefix (``f"{prefix}_speed_range"`` and so on).
    axis : str
        Second axis, a key of ``MAP_AXES``.
    limits : SliderRanges
        From :func:`collector_model.workbench.analysis_workbench.slider_ranges`.
    travel_bounds, travel_default : tuple of float
        Bounds and default of the travel speed range [m/s].
    speed_word : str
        "Engine speed", or "Lever setting" for maps over governor settings.
    resolutions : sequence of int, optional
        Points per axis offered; the default is :data:`DEFAULT_RESOLUTION`.
    travel_help : str, optional
        Tooltip of the travel speed range.
    """
    n_lo, n_hi = limits.speed_span
    speed_default, second_default, optimal_default = range_defaults(axis, limits, travel_default)
    second_key = f"{prefix}_disp_range" if axis == "displacement" else f"{prefix}_travel_range"
    shown = [st.session_state.get(k, default) for k, default in ((f"{prefix}_speed_range", speed_default),
                                                                  (second_key, second_default),
                                                                  (f"{prefix}_optimal_range", optimal_default))]
    second_unit = "%" if axis == "displacement" else "m/s"
    label = (f"Ranges: {shown[0][0]:g}-{shown[0][1]:g} rpm, {shown[1][0]:g}-{shown[1][1]:g} {second_unit}, optimum "
             f"searched {shown[2][0]:g}-{shown[2][1]:g} rpm"
             + (f", {st.session_state.get(f'{prefix}_resolution', DEFAULT_RESOLUTION)} points per axis"
                if resolutions else ""))
    # in a popover: the browser draws its sliders only once it is opened (they cost it more than a map's panel on
    # every visit of the page); the script runs them on every run, so their values are kept
    with st.popover(label, icon=":material/tune:"), st.form(f"{prefix}_ranges", border=False):
        cols = st.columns(4 if resolutions else 3)
        speed_range = cols[0].slider(f"{speed_word} range [rpm]", n_lo, n_hi, speed_default, step=10.0,
                                     key=f"{prefix}_speed_range",
                                     help=f"Bounds: {limits.speed_reason}. Default: {limits.search_reason}.")
        if axis == "displacement":
            second_range = cols[1].slider("HST displacement range [%]", 0.0, 100.0, second_default, step=1.0,
                                          key=f"{prefix}_disp_range")
        else:
            second_range = cols[1].slider("Travel speed range [m/s]", *travel_bounds, second_default, step=0.01,
                                          key=f"{prefix}_travel_range", help=travel_help)
        optimal_range = cols[2].slider("Optimum search [rpm]", n_lo, n_hi, optimal_default, step=10.0,
                                       key=f"{prefix}_optimal_range",
                                       help=f"{speed_word}s searched for the fuel-optimal operation. "
                                            f"Default: {limits.search_reason}.")
        resolution = None
        if resolutions:
            resolution = cols[3].select_slider("Resolution [points per axis]", resolutions, value=DEFAULT_RESOLUTION,
                                               key=f"{prefix}_resolution")
        st.form_submit_button("Apply ranges", icon=":material/tune:",
                              help="Sliders (mouse or arrow keys) take effect together when applied.")
    return speed_range, second_range, optimal_range, resolution


def band_key(wb, request, args):
    return (*monte_carlo_key(wb, request), *args)


def stored_band(key):
    return st.session_state.get(BAND_KEY, {}).get(key)


def fuel_band(wb, request, key, result, scenario):
    """Monte Carlo fuel band over a map (MC run and band with one progress bar), kept in the session."""
    band = stored_band(key)
    if band is not None:
        return band
    bar = st.progress(0.0, text="Monte Carlo: starting")
    have_mc = stored_monte_carlo(wb, request) is not None
    mc = monte_carlo(wb, request, bar=bar, start=0.0, share=0.3)
    band = VW.fuel_band(mc, result, scenario, progress=_progress_callback(
        bar, f"Fuel band over {request.n_draws} draws", 0.0 if have_mc else 0.3, 1.0 if have_mc else 0.7))
    bar.empty()
    _remember(BAND_KEY, key, band)
    return band

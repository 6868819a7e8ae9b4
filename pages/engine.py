"""Engine: no-load fuel line, full-load curve, Willans slope and intercept, family of Willans lines."""

import streamlit as st

from collector_model.workbench import state as workbench
from pages import _engine_figures as E
from pages import _shared as S

S.page_header(
    "Engine",
    "Willans line fuel = Q_a(N) + B(N) P_e (article Eq. 3): the installed no-load fuel rate Q_a is linear in engine "
    "speed, the slope B follows from the full-load curve, B = (Q_full - Q_a) / P_full (section 2.6), or is fitted "
    "to field samples of speed, engine power and fuel.",
)

wb = S.get_workbench()
cal, ds = wb.calibration, wb.datasets
w = cal.willans

flags = workbench.engine_flags(cal)
if flags:
    for flag in flags:
        st.warning(f"Implausible Willans slope: {S.safe(flag)}", icon=":material/warning:")
else:
    table = workbench.engine_table(cal)
    eff = table["implied_efficiency"]
    st.success(f"Willans slope plausible over {table['engine_speed_rpm'].iloc[0]:.0f}-"
               f"{table['engine_speed_rpm'].iloc[-1]:.0f} rpm (implied marginal efficiency "
               f"{eff.min():.3f}-{eff.max():.3f}).", icon=":material/check_circle:")

c1, c2, c3, c4, c5 = st.columns(5)
c1.metric("Willans from", workbench.willans_source_words(w), help=w.source or None)
c2.metric("Fuel fit R²", workbench.number_text(w.r2, ".4f"))
c3.metric("Fuel fit RMS [kg/h]", workbench.number_text(w.rmse, ".4f"))
# Intercept and slope of Q_a(N) = a + b N/1000 apart: one metric holding the whole line is cut off.
c4.metric("Q_a intercept a [kg/h]", f"{w.no_load.intercept_kg_per_h:.3f}", help="Q_a(N) = a + b N/1000")
c5.metric("Q_a slope b [kg/h/krpm]", f"{w.no_load.slope_kg_per_h_per_krpm:.3f}", help="Q_a(N) = a + b N/1000")
st.caption(f"Willans line: {S.safe(cal.provenance.get('willans', 'n/a'))}")

figures = E.figures(wb)
left, right = st.columns(2)
with left:
    S.show_figure(figures["no_load"], "no_load", S.figure_inputs())
    S.csv_button(ds.no_load, "no_load_fuel_samples.csv", "no_load", "Download no-load samples (CSV)")
with right:
    S.show_figure(figures["full_load"], "full_load", S.figure_inputs())
    S.csv_button(ds.full_load, "engine_full_load_curve.csv", "full_load", "Download full-load table (CSV)")

left, right = st.columns(2)
with left:
    S.show_figure(figures["willans_slope"], "willans_slope", S.figure_inputs(), on_demand=E.ON_DEMAND["willans_slope"])
with right:
    S.show_figure(figures["willans_family"], "willans_family", S.figure_inputs())

st.subheader("Engine model at the full-load table speeds")
S.table(workbench.engine_table(cal), "engine_model_table.csv", "engine_table")

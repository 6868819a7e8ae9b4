"""Streamlit workbench of the crop collector model: entry point and page router.

Run with ``streamlit run app.py``. Every ``pages/*.py`` file whose name does not start with an
underscore is a page; the known ones come first in workflow order, any others follow by name.
"""

from pathlib import Path

import streamlit as st

from pages._chart_scripts import preload_chart_bundle

# A local favicon: a material-icon one would be fetched from a font server, which offline sites cannot reach.
FAVICON = Path(__file__).resolve().parent / ".streamlit" / "favicon.png"
st.set_page_config(page_title="Crop collector model workbench", page_icon=str(FAVICON), layout="wide")
with st.sidebar:  # before the imports below (1.3 s of the first run), which the browser spends on the charts' code
    preload_chart_bundle()

from pages import _engine_figures, _log_steps, _maps_figures, _scenario_figures  # noqa: E402  (see above)
from pages._projects import project_sidebar, require_password, sync_with_url  # noqa: E402
from pages._shared import ensure_state, error_boundary, routed, sidebar_status, start_warm_up  # noqa: E402
from pages._studies import warm_up_first_visits, warm_up_transients_first_visit  # noqa: E402

PAGES_DIR = Path(__file__).resolve().parent / "pages"
#: Workflow order, title and icon of the known pages (by file stem).
KNOWN_PAGES = {
    "data": ("Data", ":material/table_view:"),
    "logs": ("Logs", ":material/monitoring:"),
    "engine": ("Engine", ":material/speed:"),
    "efficiencies": ("Efficiencies", ":material/percent:"),
    "validation": ("Validation", ":material/fact_check:"),
    "maps": ("Maps", ":material/grid_on:"),
    "scenarios": ("Scenarios", ":material/compare_arrows:"),
    "duty_cycle": ("Duty cycle", ":material/timeline:"),
    "design": ("Design", ":material/architecture:"),
    "transients": ("Transients", ":material/ssid_chart:"),
    "calibration": ("Calibration", ":material/tune:"),
}


def discover_pages():
    """``st.Page`` for every page file, known pages first in workflow order."""
    order = list(KNOWN_PAGES)
    files = sorted((p for p in PAGES_DIR.glob("*.py") if not p.name.startswith("_")),
                   key=lambda p: (order.index(p.stem) if p.stem in order else len(order), p.stem))
    pages = []
    for path in files:
        title, icon = KNOWN_PAGES.get(path.stem, (path.stem.replace("_", " ").title(), ":material/description:"))
        pages.append(st.Page(path, title=title, icon=icon, url_path=path.stem, default=path.stem == order[0]))
    return pages


require_password()
sync_with_url()
ensure_state()
navigation = st.navigation(discover_pages())
with st.sidebar, error_boundary("sidebar"):
    sidebar_status()
with st.sidebar, error_boundary("projects"):
    project_sidebar()
with routed(), error_boundary("page"):
    navigation.run()
# the Engine page's figures first (a few tenths of a second, ready by the time a user reaches it from Logs), then the
# Maps page's maps and figures (a Maps visit is often early), the Logs page's example logs (longer), Efficiencies and
# Validation, then Scenarios (its two maps and its comparisons, the longest), then the Transients page's run
start_warm_up(_engine_figures.warm_up_first_visit, _maps_figures.warm_up_first_visit, _log_steps.warm_up_first_visit,
              warm_up_first_visits, _scenario_figures.warm_up_first_visit, warm_up_transients_first_visit)

"""The Engine page's figures, built by the page and, for the default workspace's first visit, by the server's
warm-up (not a page: underscore)."""

from __future__ import annotations

from collector_model import plots
from pages import _shared as S

#: Label of the expander of each figure the page draws only on demand (:func:`pages._shared.show_figure`).
ON_DEMAND = {"willans_slope": "Figure: Willans slope and implied efficiency over engine speed"}


def figures(wb):
    """``{key: build}`` of the Engine page's figures of the workbench ``wb``, in the page's order (``build()`` makes
    the figure; each depends on the data and calibration only: :func:`pages._shared.figure_inputs`)."""
    cal, ds = wb.calibration, wb.datasets
    return {
        "no_load": lambda: plots.no_load_figure(ds.no_load, cal, ds.sources.get("no_load", "")),
        "full_load": lambda: plots.full_load_figure(cal, source=ds.sources.get("full_load", "")),
        "willans_slope": lambda: plots.willans_slope_figure(cal),
        "willans_family": lambda: plots.willans_family_figure(cal, field=ds.field),
    }


def warm_up_first_visit():
    """Build the figures the Engine page's first visit draws on the default workspace (those not on demand), for
    every session (:func:`pages._shared.warm_figure`). Runs outside any script run."""
    wb = S.default_workbench()
    for key, build in figures(wb).items():
        if key not in ON_DEMAND:
            S.warm_figure(build, key, S.workbench_figure_inputs(wb), wb)

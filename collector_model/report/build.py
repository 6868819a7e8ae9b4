"""Building a report from the dashboard's workbench, the scenarios and, where run, a design and the reproduction."""

from __future__ import annotations

import datetime as dt

import numpy as np

from collector_model.model.simulation import Scenario
from collector_model.report import sections as S
from collector_model.report.content import Report
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import reporting

#: Map resolution of a report (points per axis): enough to read the optimum curves, a few hundred kB of figure.
REPORT_MAP_RESOLUTION = 51
#: Monte Carlo draws of the parameter bands of a report.
REPORT_MONTE_CARLO_DRAWS = 200


def build_report(wb, scenarios=(), design=None, claims=None, title=None, travel_speeds=None,
                 resolution=REPORT_MAP_RESOLUTION, monte_carlo_draws=REPORT_MONTE_CARLO_DRAWS, now=None):
    """The :class:`~collector_model.report.content.Report` of a workbench.

    Parameters
    ----------
    wb : collector_model.workbench.state.Workbench
        Data, calibration options and the calibration in use.
    scenarios : sequence of Scenario
        Compared in the report (the baseline alone when empty).
    design : DesignResult, DesignBundle or DesignRequest, optional
        A design optimisation to report (a request is run).
    claims : pandas.DataFrame, optional
        The article's findings reproduced (``ReproductionReport.to_frame()``: key, section, statement, published,
        computed, tolerance, unit, verdict, reason); shown for the study's machine only.
    title : str, optional
        The project's name (text: escaped when rendered).
    travel_speeds : array_like, optional
        Named travel speeds [m/s] of the optimum tables (default: the machine's ``SliderRanges.named_travel_speeds``).
    resolution : int
        Map points per axis.
    monte_carlo_draws : int
        Draws of the parameter bands (0: none).
    now : datetime.datetime, optional
        The date written (now, UTC, when omitted).
    """
    now = now or dt.datetime.now(dt.UTC)
    named = AW.slider_ranges(wb.calibration).named_travel_speeds  # the study's 0.2-0.6 m/s on its machine
    speeds = np.asarray(named if travel_speeds is None else travel_speeds, dtype=float)
    scenarios = tuple(scenarios) or (Scenario(),)
    study = AW.is_study_machine(wb.datasets.machine)
    validation, result = S.validation_section(wb)
    maps, bundle = S.maps_section(wb, resolution)
    parts = [S.machine_section(wb), S.parameters_section(wb, monte_carlo_draws), validation, S.curves_section(wb), maps,
             S.named_speeds_section(wb, bundle, speeds), S.scenarios_section(wb, scenarios, speeds), S.design_section(wb, design)]
    if claims is not None and study:
        parts.append(S.reproduction_section(claims))
    parts += [S.warnings_section(wb, result, bundle, speeds), S.provenance_section(wb, now)]
    machine = "the study's machine" if study else f"machine {wb.datasets.sources.get('machine', '')}"
    subtitle = (f"{machine} · data: {reporting.dataset_names(wb.datasets.sources, wb.datasets.unit_choices())} · calibration "
                f"{reporting.calibration_digest(wb.calibration)} · {now.date().isoformat()}")
    return Report(str(title) if title else "Crop collector power and fuel report", subtitle, tuple(parts))

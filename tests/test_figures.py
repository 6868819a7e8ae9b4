"""Figures: units on every axis, export names, content of the validation and map figures."""

from __future__ import annotations

import numpy as np
import pytest

from collector_model import plots
from collector_model.dashboard import workbench
from collector_model.errors import InputError
from collector_model.identify import validation


@pytest.fixture(scope="module")
def wb():
    return workbench.initial_workbench()


@pytest.fixture(scope="module")
def maps(wb):
    return {
        "displacement": workbench.compute_maps(wb.calibration, workbench.MapRequest(resolution=41)),
        "travel_speed": workbench.compute_maps(wb.calibration, workbench.MapRequest(
            axis="travel_speed", engine_speed_range_rpm=(1000.0, 2800.0), second_range=(0.0, 0.97), resolution=41)),
    }


def all_figures(wb, maps):
    cal, ds, rep = wb.calibration, wb.datasets, wb.report
    result = workbench.validation_result(cal, ds.field)
    figs = {
        "no_load": plots.no_load_figure(ds.no_load, cal, ds.sources["no_load"]),
        "full_load": plots.full_load_figure(cal, source=ds.sources["full_load"]),
        "willans_slope": plots.willans_slope_figure(cal),
        "willans_family": plots.willans_family_figure(cal, field=ds.field),
        "hydraulic": plots.hydraulic_tests_figure(rep.hydraulic_tests, cal.hydraulic_efficiency,
                                                    cal.hydraulic_efficiency_std),
        "hst": plots.hst_figure(rep.hst_points, cal, ds.sources["hst_reference"]),
        "validation": plots.validation_figure(result),
        "optimal": plots.optimal_operation_figure(maps["displacement"]),
    }
    for axis, bundle in maps.items():
        for q in plots.MAP_QUANTITIES:
            figs[f"map_{axis}_{q}"] = plots.map_figure(bundle, q)
    figs["map_contour"] = plots.map_figure(maps["displacement"], "fuel_rate", style="contour")
    return figs


def _axis_name(ref):
    """Trace axis reference ('x', 'x2', 'y3') to layout key ('xaxis', 'xaxis2', 'yaxis3')."""
    return ref[0] + "axis" + ref[1:]


def test_every_axis_in_use_has_a_title_with_a_unit(wb, maps):
    for name, fig in all_figures(wb, maps).items():
        layout = fig.layout
        used = set()
        for trace in fig.data:
            used.add(_axis_name(trace.xaxis or "x"))
            used.add(_axis_name(trace.yaxis or "y"))
        for key in used:
            axis = layout[key]
            title = axis.title.text
            if not title and axis.matches:  # shared axis: the matched one carries the title
                title = layout[_axis_name(axis.matches)].title.text
            assert title and "[" in title and "]" in title, f"{name}: {key} has no unit title ({title!r})"


def test_every_figure_has_a_title_and_an_export_name(wb, maps):
    names = set()
    for name, fig in all_figures(wb, maps).items():
        assert fig.layout.title.text, name
        export = plots.export_name(fig)
        assert export != "figure" and " " not in export, name
        names.add(export)
        config = plots.plotly_config(fig)
        opts = config["toImageButtonOptions"]
        assert opts["format"] == "png" and opts["filename"] == export and opts["scale"] >= 2
    assert len(names) >= 12  # distinct names: one per figure kind and map quantity/axis


def test_reconstructed_defaults_are_labelled(wb):
    ds, cal = wb.datasets, wb.calibration
    no_load = plots.no_load_figure(ds.no_load, cal, ds.sources["no_load"])
    assert any("reconstructed" in (t.name or "") for t in no_load.data)
    measured = plots.no_load_figure(ds.no_load, cal, "my_measurements.csv")
    assert not any("reconstructed" in (t.name or "") for t in measured.data)
    assert "reconstructed" in plots.full_load_figure(cal, source=ds.sources["full_load"]).layout.title.text
    assert any("reconstructed" in (t.name or "") for t in plots.hst_figure(wb.report.hst_points, cal,
                                                                              ds.sources["hst_reference"]).data)


def test_no_load_figure_reports_fit_r2(wb):
    fig = plots.no_load_figure(wb.datasets.no_load, wb.calibration, "")
    assert any(a.text.startswith("R² = ") for a in fig.layout.annotations)


def test_validation_figure_has_band_lines_and_metrics(wb):
    result = workbench.validation_result(wb.calibration, wb.datasets.field)
    fig = plots.validation_figure(result)
    metric_notes = [a.text for a in fig.layout.annotations if a.text.startswith("R² =")]
    assert len(metric_notes) == 4 and all("MAPE" in t and "RMSE" in t for t in metric_notes)
    assert sum(t.fill == "toself" for t in fig.data) == 8  # confidence and prediction band per panel
    assert sum(t.name == "1:1 line" for t in fig.data) == 4
    assert sum(t.name == "Regression line" for t in fig.data) == 4
    fields = sorted(set(wb.datasets.field["field"]))
    legend = [t.name for t in fig.data if t.showlegend is not False and (t.name or "").startswith("Field ")]
    assert legend == [f"Field {f}" for f in fields]
    points = [t for t in fig.data if (t.name or "").startswith("Field ")]
    assert sum(len(t.x) for t in points) == 4 * len(wb.datasets.field)
    assert all("measured" in t.hovertemplate and "N =" in t.hovertemplate for t in points)


def test_map_masks_infeasible_points_and_labels_them(maps):
    bundle = maps["travel_speed"]
    fig = plots.map_figure(bundle, "fuel_rate")
    main = [t for t in fig.data if t.type == "heatmap" and t.coloraxis == "coloraxis"]
    assert len(main) == 2
    z = np.asarray(main[0].z, dtype=float)
    feasible = np.asarray(bundle.full.feasible).T
    assert np.isnan(z[~feasible]).all() and np.isfinite(z[feasible]).all()
    masks = [t for t in fig.data if (t.name or "").startswith("Infeasible")]
    assert masks and all("infeasible" in t.hovertemplate for t in masks)
    assert any("infeasible" in a.text for a in fig.layout.annotations)
    assert fig.layout.coloraxis.colorbar.title.text == "Fuel rate [kg/h]"


def test_map_has_iso_lines_and_optimal_curve(maps):
    fig = plots.map_figure(maps["displacement"], "sfc")
    iso = [t for t in fig.data if t.type == "contour" and t.name == "Iso travel speed [m/s]"]
    assert len(iso) == 2
    optimal = [t for t in fig.data if t.name == "Fuel-optimal operation"]
    assert len(optimal) == 2 and len(optimal[0].x) > 10
    assert [a.text for a in fig.layout.annotations][:2] == ["Full system (hydraulics + driving)",
                                                            "Driving unit only (hydraulics off)"]
    travel = plots.map_figure(maps["travel_speed"], "sfc")
    assert any(t.name == "Iso HST displacement [%]" for t in travel.data)


def test_map_colour_scale_is_shared_and_scaled(maps):
    fig = plots.map_figure(maps["displacement"], "load_factor")
    values = np.concatenate([np.ravel(np.asarray(t.z, dtype=float)) for t in fig.data
                             if t.type == "heatmap" and t.coloraxis == "coloraxis"])
    values = values[np.isfinite(values)]
    assert fig.layout.coloraxis.cmin == pytest.approx(values.min(), rel=1e-5)
    assert fig.layout.coloraxis.cmax == pytest.approx(values.max(), rel=1e-5)
    assert values.max() > 1.5  # percent, not a fraction


def test_unknown_map_quantity_is_an_input_error(maps):
    with pytest.raises(InputError, match="unknown map quantity"):
        plots.map_figure(maps["displacement"], "torque")


def test_hydraulic_and_hst_figures_show_identified_values(wb):
    cal, rep = wb.calibration, wb.report
    hyd = plots.hydraulic_tests_figure(rep.hydraulic_tests, cal.hydraulic_efficiency, cal.hydraulic_efficiency_std)
    assert any(f"{cal.hydraulic_efficiency:.3f}" in a.text for a in hyd.layout.annotations)
    assert len(hyd.data[0].y) == len(rep.hydraulic_tests)
    hst = plots.hst_figure(rep.hst_points, cal, "")
    assert any(f"{cal.hst.correction_factor:.3f}" in a.text for a in hst.layout.annotations)


def test_figures_do_not_import_streamlit():
    import collector_model.dashboard.workbench
    import collector_model.export
    import collector_model.plots

    for module in (collector_model.plots, collector_model.export, collector_model.dashboard.workbench):
        assert "streamlit" not in open(module.__file__).read()


def test_sfc_colour_scale_is_clipped_but_values_are_kept(maps):
    fig = plots.map_figure(maps["displacement"], "sfc")
    main = [t for t in fig.data if t.type == "heatmap" and t.coloraxis == "coloraxis"]
    top = max(np.nanmax(np.asarray(t.z, dtype=float)) for t in main)
    assert fig.layout.coloraxis.cmax < top
    assert "clipped" in fig.layout.coloraxis.colorbar.title.text


def test_validation_figure_with_a_constant_quantity(wb):
    from collector_model.identify.validation import validate
    from collector_model.model.simulation import Scenario

    result = validate(wb.calibration, wb.datasets.field, Scenario(driving_only=True))
    fig = plots.validation_figure(result)
    notes = [a.text for a in fig.layout.annotations if a.text.startswith("R² =")]
    assert sum("no regression line" in t for t in notes) == len(validation.QUANTITIES) - len(result.lines)
    assert sum(t.fill == "toself" for t in fig.data) == 2 * len(result.lines)  # two bands per fitted panel

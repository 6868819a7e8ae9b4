"""Figures: units on every axis, export names, content of the validation and map figures."""

from __future__ import annotations

import numpy as np
import pytest
from plotly.subplots import make_subplots

from collector_model import plots
from collector_model.errors import InputError
from collector_model.identify import validation
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import state as workbench


@pytest.fixture(scope="module")
def wb():
    return workbench.initial_workbench()


@pytest.fixture(scope="module")
def maps(wb):
    return {
        "displacement": AW.compute_maps(wb.calibration, AW.MapRequest(resolution=41)),
        "travel_speed": AW.compute_maps(wb.calibration, AW.MapRequest(
            axis="travel_speed", engine_speed_range_rpm=(1000.0, 2800.0), second_range=(0.0, 0.97), resolution=41)),
    }


def all_figures(wb, maps):
    cal, ds, rep = wb.calibration, wb.datasets, wb.report
    result = AW.validation_result(cal, ds.field)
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
    result = AW.validation_result(wb.calibration, wb.datasets.field)
    fig = plots.validation_figure(result)
    metric_notes = [a.text for a in fig.layout.annotations if a.text.startswith("R² =")]
    assert len(metric_notes) == 4 and all("MAPE" in t and "RMSE" in t for t in metric_notes)
    bands = [s for s in fig.layout.shapes if s.type == "path"]  # confidence and prediction band per panel (shapes)
    assert len(bands) == 8 and [s.showlegend for s in bands].count(True) == 2
    assert sum(s.name == "1:1 line" for s in fig.layout.shapes) == 4
    # the prediction band encloses the confidence band: compare their upper edges at the first x
    upper = [float(s.path[1:].split("L")[0].split(",")[1]) for s in bands[:2]]
    line = next(t for t in fig.data if t.name == "Regression line")
    assert upper[0] > upper[1] > float(line.y[0])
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
    main = [t for t in fig.data if t.type == "heatmap" and t.coloraxis]
    assert [t.coloraxis for t in main] == ["coloraxis", "coloraxis2"]
    z = np.asarray(main[0].z, dtype=float)
    feasible = np.asarray(bundle.full.feasible).T
    assert np.isnan(z[~feasible]).all() and np.isfinite(z[feasible]).all()
    masks = [t for t in fig.data if (t.name or "").startswith("Infeasible")]
    assert masks and all("infeasible" in t.hovertemplate for t in masks)
    assert any("infeasible" in a.text for a in fig.layout.annotations)
    assert fig.layout.coloraxis.colorbar.title.text == "[kg/h]" and "Fuel rate [kg/h]" in fig.layout.title.text


def test_map_has_iso_lines_and_optimal_curve(maps):
    fig = plots.map_figure(maps["displacement"], "sfc")
    iso = [t for t in fig.data if t.name == "Iso travel speed [m/s]"]
    assert len(iso) == 2 and all(t.type == "scatter" and t.mode == "lines" for t in iso)  # lines, not contour traces
    # each point of an iso line lies at the travel speed of its level: interpolated on the map's own grid
    bundle = maps["displacement"]
    speed, disp = bundle.full.engine_speed_rpm[:, 0], 100.0 * bundle.full.displacement_ratio[0, :]
    from scipy.interpolate import RegularGridInterpolator
    travel = RegularGridInterpolator((speed, disp), bundle.full.travel_speed_m_per_s)
    ok = np.isfinite(np.asarray(iso[0].x, dtype=float))
    points = np.column_stack([np.asarray(iso[0].x, dtype=float)[ok], np.asarray(iso[0].y, dtype=float)[ok]])
    assert travel(points) == pytest.approx(np.asarray(iso[0].customdata, dtype=float)[ok], abs=2e-3)
    labels = [t for t in fig.data if t.name == "Iso travel speed [m/s] (labels)"]
    assert len(labels) == 2 and len(labels[0].text) == len(set(np.asarray(iso[0].customdata)[ok]))
    optimal = [t for t in fig.data if t.name == "Fuel-optimal operation"]
    assert len(optimal) == 2 and len(optimal[0].x) > 10
    assert [t.showlegend for t in optimal] == [True, False]  # one legend entry for both panels
    assert [a.text for a in fig.layout.annotations][:2] == ["Full system (hydraulics + driving)",
                                                            "Driving unit only (hydraulics off)"]
    travel = plots.map_figure(maps["travel_speed"], "sfc")
    assert any(t.name == "Iso HST displacement [%]" for t in travel.data)


def _finite(trace):
    z = np.asarray(trace.z, dtype=float)
    return z[np.isfinite(z)]


def test_map_colour_scale_is_per_panel_by_default_and_shared_on_request(maps):
    fig = plots.map_figure(maps["displacement"], "load_factor")
    panels = [t for t in fig.data if t.type == "heatmap" and t.coloraxis]
    for trace in panels:
        axis = fig.layout[trace.coloraxis]
        values = _finite(trace)
        assert axis.cmin == pytest.approx(values.min(), rel=1e-5) and axis.cmax == pytest.approx(values.max(), rel=1e-5)
        assert axis.colorscale[0][1] == fig.layout.coloraxis.colorscale[0][1]  # sequential (Viridis) for both
    assert fig.layout.coloraxis.cmax != fig.layout.coloraxis2.cmax  # full system and driving only differ
    # each colour bar sits right of its own panel, left of the next one
    assert fig.layout.xaxis.domain[1] < fig.layout.coloraxis.colorbar.x < fig.layout.xaxis2.domain[0]
    shared = plots.map_figure(maps["displacement"], "load_factor", shared_scale=True)
    values = np.concatenate([_finite(t) for t in shared.data if t.type == "heatmap" and t.coloraxis])
    assert {t.coloraxis for t in shared.data if t.type == "heatmap" and t.coloraxis} == {"coloraxis"}
    assert shared.layout.coloraxis.cmin == pytest.approx(values.min(), rel=1e-5)
    assert shared.layout.coloraxis.cmax == pytest.approx(values.max(), rel=1e-5)
    assert values.max() > 1.5  # percent, not a fraction


def test_full_system_sfc_panel_gets_its_own_colour_range(maps):
    fig = plots.map_figure(maps["displacement"], "sfc")
    full, driving = fig.layout.coloraxis, fig.layout.coloraxis2
    assert full.cmax - full.cmin < driving.cmax - driving.cmin  # not squeezed into the driving-only range


def test_signed_quantities_get_a_diverging_scale_centred_on_zero():
    axis = plots.colour_axis([np.array([-1.0, 0.5, 3.0])], title="[kW]")
    assert (axis["cmin"], axis["cmax"], axis["cmid"]) == (-3.0, 3.0, 0.0)
    assert axis["colorscale"] == plots.DIVERGING_SCALE
    one_signed = plots.colour_axis([np.array([1.0, 2.0, np.nan])], title="[kW]")
    assert (one_signed["cmin"], one_signed["cmax"], one_signed["colorscale"]) == (1.0, 2.0, plots.SEQUENTIAL_SCALE)


def test_optimal_curve_stands_out_with_outline_markers_and_hover(maps):
    fig = plots.map_figure(maps["displacement"], "fuel_rate")
    curve = next(t for t in fig.data if t.name == "Fuel-optimal operation")
    outline = next(t for t in fig.data if t.name == "Fuel-optimal operation (outline)")
    assert "markers" in curve.mode and curve.line.color == plots.OPTIMAL_COLOUR
    assert outline.line.color == plots.OPTIMAL_OUTLINE and outline.line.width > curve.line.width
    assert list(fig.data).index(outline) < list(fig.data).index(curve)  # outline drawn underneath
    assert all(word in curve.hovertemplate for word in ("V =", "N =", "fuel ="))
    opt = maps["displacement"].optimal_full
    ok = opt[opt["feasible"]]
    np.testing.assert_allclose(curve.customdata[:, 1], ok["fuel_rate_kg_per_h"])
    # drawn inside the frame even where it follows the lowest engine speed or full displacement
    assert fig.layout.xaxis.range[0] < min(curve.x) and fig.layout.yaxis.range[1] > max(curve.y)


def test_full_system_optimum_is_not_hidden_under_driving_only(maps):
    fig = plots.optimal_operation_figure(maps["displacement"])
    full = next(t for t in fig.data if t.name == "Full system")
    driving = next(t for t in fig.data if t.name == "Driving unit only")
    assert list(fig.data).index(full) < list(fig.data).index(driving)
    assert full.line.width > driving.line.width and driving.line.dash == "dash"


def test_asabe_colour_bar_titles_do_not_reach_the_next_panel(wb, maps):
    from collector_model.studies.comparison import asabe_fuel_map

    bundle = maps["displacement"]
    fig = plots.asabe_map_figure(bundle, asabe_fuel_map(bundle.full, 40.0, 2600.0, 0.835))
    bar = fig.layout.coloraxis.colorbar
    assert bar.title.side == "top" and fig.layout.xaxis.domain[1] < bar.x < fig.layout.xaxis2.domain[0]
    assert fig.layout.coloraxis2.cmid == 0.0 and fig.layout.coloraxis2.cmin == -fig.layout.coloraxis2.cmax


def test_band_colour_scale_is_sequential_from_zero(maps):
    bundle = maps["displacement"]
    width = np.where(bundle.full.feasible, np.linspace(0.01, 0.3, bundle.full.feasible.size).reshape(
        bundle.full.feasible.shape), np.nan)
    band = {"p5": width, "p50": width, "p95": width, "width": width, "relative_width_pct": width}
    fig = plots.fuel_band_figure(bundle, band)
    heat = next(t for t in fig.data if t.type == "heatmap")
    assert heat.zmin == 0.0 and heat.zmax == pytest.approx(np.nanmax(width))
    assert heat.colorscale[0][1] != heat.colorscale[-1][1]
    assert any(t.name == "Fuel-optimal operation" for t in fig.data)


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
    import collector_model.export
    import collector_model.plots
    import collector_model.workbench.state

    for module in (collector_model.plots, collector_model.export, collector_model.workbench.state):
        assert "streamlit" not in open(module.__file__).read()


def test_sfc_colour_scale_is_clipped_but_values_are_kept(maps):
    fig = plots.map_figure(maps["displacement"], "sfc")
    main = next(t for t in fig.data if t.type == "heatmap" and t.coloraxis == "coloraxis")
    assert fig.layout.coloraxis.cmax < np.nanmax(np.asarray(main.z, dtype=float))
    assert "clipped" in fig.layout.coloraxis.colorbar.title.text


def test_validation_figure_with_a_constant_quantity(wb):
    from collector_model.identify.validation import validate
    from collector_model.model.simulation import Scenario

    result = validate(wb.calibration, wb.datasets.field, Scenario(driving_only=True))
    fig = plots.validation_figure(result)
    notes = [a.text for a in fig.layout.annotations if a.text.startswith("R² =")]
    assert sum("no regression line" in t for t in notes) == len(validation.QUANTITIES) - len(result.lines)
    assert sum(s.type == "path" for s in fig.layout.shapes) == 2 * len(result.lines)  # two bands per fitted panel


def test_full_load_power_axis_has_round_ticks(wb):
    axis = plots.full_load_figure(wb.calibration).layout.yaxis2
    assert axis.tickmode == "linear" and axis.tick0 == 0.0
    mantissa = axis.dtick / 10 ** np.floor(np.log10(axis.dtick))
    assert mantissa in (1.0, 2.0, 2.5, 5.0)
    from collector_model.model import engine

    fl = wb.calibration.full_load
    top = float(np.max(engine.full_load_power(np.asarray(fl.engine_speed_rpm), fl)))
    assert axis.range[0] == 0.0 and top <= axis.range[1] < top + 2 * axis.dtick


def test_monte_carlo_chart_leaves_out_percentages_of_near_zero_values():
    import pandas as pd

    parameters = pd.DataFrame({"parameter": ["intercept", "efficiency"], "deterministic": [0.4, 0.9],
                               "p5": [0.0, 0.89], "p50": [0.4, 0.9], "p95": [0.8, 0.91]})
    metrics = pd.DataFrame({"quantity": ["fuel rate"], "mape_pct_p5": [1.0], "mape_pct_p50": [1.5], "mape_pct_p95": [2.0]})
    fig = plots.monte_carlo_figure(parameters, metrics, 100)
    shown = next(t for t in fig.data if t.name == "parameter: median, 5-95 % band")
    assert list(shown.y) == ["efficiency"]
    np.testing.assert_allclose(shown.error_x.array, [100 * 0.01 / 0.9])
    assert "intercept: 0 to 0.8 (deterministic 0.4)" in fig.layout.title.text


def test_caption_is_added_as_text_not_markup(wb, maps):
    fig = plots.optimal_operation_figure(maps["displacement"])
    out = plots.captioned(fig, "Data: <b>my</b> file · calibration abc")
    assert "&lt;b&gt;my&lt;/b&gt; file · calibration abc" in out.layout.title.text
    assert out.layout.height == fig.layout.height + 24 and fig.layout.title.text in out.layout.title.text
    assert plots.captioned(fig, "").layout.title.text == fig.layout.title.text


def test_a_long_provenance_caption_wraps_whole_instead_of_being_cut():
    import plotly.graph_objects as go

    from collector_model.workbench import reporting

    sources = {"field": "field_tests.csv", "hydraulic": "hydraulic_tests.csv", "no_load": "no_load_fuel.csv",
               "full_load": "engine_full_load.csv", "hst_reference": "hst_reference_efficiency.csv",
               "machine": "machine_spec.toml"}
    cal = workbench.initial_workbench().calibration
    caption = reporting.provenance(sources, cal).caption
    assert len(caption) > 200
    out = plots.captioned(go.Figure(layout={"title": {"text": "Map"}, "height": 500}), caption)
    lines = plots.figure_style.caption_lines(caption)
    assert len(lines) >= 3 and all(len(line) <= plots.figure_style.CAPTION_LINE_CHARS for line in lines)
    assert " ".join(lines) == caption  # nothing cut: the digest and the date are there
    title = out.layout.title.text
    assert title.count("<br>") == len(lines) and reporting.calibration_digest(cal) in title
    assert out.layout.height == 500 + 16 * len(lines) + 8


def test_level_lines_follow_their_level_leave_room_for_labels_and_skip_undefined_points():
    x, y = np.linspace(0.0, 1.0, 21), np.linspace(0.0, 2.0, 41)
    z = np.add.outer(y, x)  # z = x + y: each level's line is x + y = level
    z[y > 1.5, :] = np.nan
    xs, ys, at, labels = plots.level_lines(x, y, z, [0.5, 1.0, 2.2])
    drawn = np.isfinite(xs)
    assert xs[drawn] + ys[drawn] == pytest.approx(at[drawn])
    assert sorted({lv for *_, lv in labels}) == [0.5, 1.0, 2.2]
    assert np.all(ys[drawn] <= 1.5 + 1e-9)  # no line through undefined points
    for lx, ly, level in labels:  # a label on its line, halfway along it, with a gap around it
        assert lx + ly == pytest.approx(level)
        mine = drawn & (at == level)
        gap = np.hypot(xs[mine] - lx, (ys[mine] - ly) / 2.0).min()
        assert plots.LABEL_GAP - 1e-12 <= gap < 3 * plots.LABEL_GAP  # the grid spacing beyond the gap at most
    line = at == 1.0
    assert abs(xs[line & drawn].min() - 0.0) < 1e-9 and abs(xs[line & drawn].max() - 1.0) < 1e-9  # corner to corner
    assert plots.level_lines(x, y, z, [10.0])[3] == []
    fig = make_subplots(rows=1, cols=1)
    assert not plots.add_level_lines(fig, x, y, z, [10.0], "none", "red") and not fig.data  # no level crossed: no trace
    assert plots.add_level_lines(fig, x, y, z, [0.5, 1.0], "iso", "red", label_format=".1f", row=1, col=1)
    assert [t.mode for t in fig.data] == ["lines", "text"] and list(fig.data[1].text) == ["0.5", "1.0"]


def test_level_lines_without_labels_are_drawn_whole():
    """An outline (a level drawn without labels, as the stall-risk outlines) keeps no gap for a label it never gets:
    each line is one run of points, the same points as the labelled line's less the gap's removal."""
    x, y = np.linspace(-1.0, 1.0, 81), np.linspace(-1.0, 1.0, 81)
    z = np.hypot.outer(y, x)  # circles: the level 0.5 is one closed line, long enough for a label
    gapped = plots.level_lines(x, y, z, [0.5])[0]
    whole = plots.level_lines(x, y, z, [0.5], label_gaps=False)[0]
    assert np.isnan(gapped).sum() == 1 and not np.isnan(whole).any()
    assert len(whole) > len(gapped)
    fig = make_subplots(rows=1, cols=1)
    assert plots.add_level_lines(fig, x, y, z, [0.5], "outline", "red")
    assert [t.mode for t in fig.data] == ["lines"] and not np.isnan(np.asarray(fig.data[0].x, dtype=float)).any()

"""The HST curve above 80 % displacement: identified from the published driving-only optimum, and the scenario key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_app import new_app, open_page

from collector_model.identify import reconstruction as R
from collector_model.inputs.scenarios import load_scenario
from collector_model.inputs.spec import DATA_DIR
from collector_model.model.driving import hst_curve_with_tail
from collector_model.model.simulation import Scenario
from collector_model.studies import hst_tail as H
from collector_model.studies.analysis import fuel_optimal_operation, hst_tail_sensitivity
from collector_model.workbench import state as W

DOCS = Path(__file__).resolve().parents[1] / "docs" / "model.md"


@pytest.fixture(scope="module")
def cal():
    return W.initial_workbench().calibration


@pytest.fixture(scope="module")
def identified(cal):
    return H.identify_default_tail(cal)


def test_tail_keeps_the_published_part_and_falls_linearly(cal):
    curve = hst_curve_with_tail(cal.hst, 10.0)
    x = np.array(cal.hst.displacement_ratio)
    kept = x <= 0.8
    assert np.array(curve.reference_efficiency)[kept] == pytest.approx(np.array(cal.hst.reference_efficiency)[kept])
    peak = max(cal.hst.reference_efficiency)
    # by hand: at 100 % the reference is 2 x 10 % of the peak below its value at 80 %
    assert curve.reference(1.0) == pytest.approx(cal.hst.reference(0.8) - 0.2 * peak)
    # the published constraint: peak at 70 %, about 2.5 % less at 80 %
    assert cal.hst.reference(0.8) / cal.hst.reference(0.7) == pytest.approx(0.975, abs=0.005)


def test_tail_family_by_hand():
    # knee 0.8, peak 0.84, fall 0.3 of the peak at full displacement
    x = np.array([0.8, 0.9, 1.0])
    assert R.hst_tail_efficiency(x, 0.8, 0.84, 0.3, 1.0) == pytest.approx([0.8, 0.8 - 0.126, 0.8 - 0.252])
    assert R.hst_tail_efficiency(x, 0.8, 0.84, 0.3, 2.0) == pytest.approx([0.8, 0.8 - 0.252 / 4, 0.8 - 0.252])


def test_band_excess_counts_only_what_the_search_does_not_force():
    v = np.array([0.2, 0.6, 0.8])
    # 0.2 m/s: at most 0.2 / (0.9 x 1700 / 2600) = 34.0 % reachable -> 46.0 pp forced; the optimum at 34.0 % adds 0
    # 0.6 m/s: the band is reachable; 85 % is 3 pp above it. 0.8 m/s: at least 88.9 % (2600 rpm); 90 % adds 1.1 pp
    x = np.array([0.2 / (0.9 * 1700 / 2600), 0.85, 0.90])
    got = R.band_excess_pp(x, v, (1700.0, 2600.0), 0.9, 2600.0)
    assert got == pytest.approx([0.0, 3.0, 100 * (0.90 - 0.8 / 0.9)], abs=1e-9)
    assert R.band_excess_pp([np.nan], [0.5], (1700.0, 2600.0), 0.9, 2600.0) == pytest.approx([100.0])


def test_identification_gives_the_default_tail(identified, cal):
    assert (identified.drop_at_full, identified.shape) == (R.DEFAULT_TAIL_DROP, R.DEFAULT_TAIL_SHAPE)
    assert identified.violation_pp <= R.VIOLATION_TOLERANCE_PP
    # the band bounds the steepness from both sides: a gentler straight tail and a much steeper one both fail
    for drop in (R.DEFAULT_TAIL_DROP - 0.02, 0.5):
        x = H.driving_only_displacement(cal, R.with_hst_tail(cal.hst, drop, 1.0))
        assert R.band_excess_pp(x, H.DRIVING_ONLY_SPEEDS_M_PER_S, (1700.0, 2600.0), 0.9, 2600.0).max() > 0.05
    # the docs quote the scan as computed
    text = DOCS.read_text(encoding="utf-8")
    block = text.split("<!-- tail-candidates -->\n")[1].split("<!-- /tail-candidates -->")[0]
    assert block == H.candidates_markdown(identified), "docs/model.md's tail table is stale"


def test_shipped_curve_is_the_reconstruction_with_the_identified_tail(report):
    shipped = pd.read_csv(DATA_DIR / "hst_reference_efficiency_reconstructed.csv")
    pts = report.hst_points
    rebuilt = R.reconstruct_hst_reference(pts["displacement_ratio"], pts["field_efficiency"],
                                          R.published_correction_factor())
    pd.testing.assert_frame_equal(rebuilt, shipped, check_exact=False, atol=1e-4)


def test_default_driving_only_optima_at_80_82_between_the_search_limits(cal):
    opt = fuel_optimal_operation(H.DRIVING_ONLY_SPEEDS_M_PER_S, cal, Scenario(driving_only=True),
                                 engine_speed_step_rpm=1.0)
    inside = ~opt["at_search_limit"]
    pct = 100 * opt["displacement_ratio"]
    # every speed where Eq. 5 reaches 80-82 % within 1700-2600 rpm (0.471-0.738 m/s) has its optimum inside
    reachable = opt["travel_speed_m_per_s"].between(0.8 * 0.9 * 1700 / 2600, 0.82 * 0.9)
    assert (inside == reachable).all()
    assert pct[inside].between(80.0, 82.0).all()
    assert f"{pct[inside].min():.1f}-{pct[inside].max():.1f} %" in DOCS.read_text(encoding="utf-8")
    # the former gentle tail (2.5 % of the peak per 10 %) runs them to full displacement
    gentle = fuel_optimal_operation([0.6], cal, Scenario(driving_only=True, hst_tail_drop_pct_per_10pct=2.5),
                                    engine_speed_step_rpm=10.0)
    assert gentle["displacement_ratio"].iloc[0] > 0.95
    table = hst_tail_sensitivity(cal, [0.6], (0.0, 10.0))
    assert table["hst_tail_drop_pct_per_10pct"].tolist() == [0.0, 10.0]


def test_optima_band_across_the_plausible_tails(identified, cal):
    tails = H.plausible_tails(identified)
    assert (R.DEFAULT_TAIL_DROP, R.DEFAULT_TAIL_SHAPE) in tails and len(tails) >= 2
    table = H.optima_across_tails(cal, tails, [0.3, 0.6])
    assert set(table["system"]) == {"full system", "driving only"} and len(table) == 4 * len(tails)
    band = H.optimum_band(table)
    assert (band["displacement_max_pct"] >= band["displacement_min_pct"]).all()
    slow = band[band["travel_speed_m_per_s"] == 0.3]
    # at 0.3 m/s the optimum sits at 1700 rpm, below 80 %, whatever the tail: the band has no width
    assert (slow["displacement_max_pct"] - slow["displacement_min_pct"]).max() < 1e-9


def test_scenario_key_round_trip(tmp_path):
    path = tmp_path / "tail.toml"
    path.write_text("[driving]\nhst_tail_drop_pct_per_10pct = 12.5\n", encoding="utf-8")
    assert load_scenario(path).hst_tail_drop_pct_per_10pct == 12.5


def test_efficiencies_page_shows_the_sensitivity():
    at = open_page(new_app(), "efficiencies")
    at.number_input(key="hst_tail_drop").set_value(12.0).run()
    assert not at.exception
    [table] = [d.value for d in at.dataframe if "hst_tail_drop_pct_per_10pct" in d.value.columns]
    assert 12.0 in set(table["hst_tail_drop_pct_per_10pct"])


def test_without_a_meeting_tail_the_least_violating_one_is_chosen_and_reported(cal):
    # a search of gentle tails only: none meets the band, the least violating (the steepest) is chosen
    result = R.identify_hst_tail(cal.hst, lambda c: H.driving_only_displacement(cal, c), H.DRIVING_ONLY_SPEEDS_M_PER_S,
                                 (1700.0, 2600.0), 0.9, 2600.0, shapes=(1.0,), drop_search=(0.0, 0.1), scan_step=0.05)
    assert not result.candidates["meets_band"].any()
    assert result.drop_at_full == 0.1 and result.violation_pp > 1.0
    assert H.plausible_tails(result) == [(0.1, 1.0)]

"""The reproduction report: every published claim with the tool's value, a verdict and, where it differs, a reason."""

import json
from pathlib import Path

import numpy as np
import pytest

from collector_model.cli.main import main
from collector_model.errors import InputError
from collector_model.studies.reproduction import CLAIM_COLUMNS, VERDICTS, reproduce, verdict

DOC = Path(__file__).resolve().parents[1] / "docs" / "reproduction.md"


@pytest.fixture(scope="module")
def rep(ds, report):
    return reproduce(ds, report)


@pytest.fixture(scope="module")
def claims(rep):
    return {c.key: c for c in rep.claims}


def test_at_least_25_claims_each_with_a_verdict_and_every_difference_a_reason(rep):
    assert len(rep.claims) >= 25
    assert len({c.key for c in rep.claims}) == len(rep.claims)
    for c in rep.claims:
        assert c.verdict in VERDICTS
        if c.verdict != "holds":
            assert c.reason and "{" not in c.reason, c.key


def test_docs_page_is_generated_from_the_report(rep):
    # regenerate with: python -m collector_model reproduce --markdown > docs/reproduction.md
    assert DOC.read_text(encoding="utf-8") == rep.to_markdown(), "docs/reproduction.md is stale"


def test_frame_and_json(rep):
    frame = rep.to_frame()
    assert tuple(frame.columns) == CLAIM_COLUMNS and len(frame) == len(rep.claims)
    doc = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert sum(doc["counts"].values()) == len(rep.claims)
    assert doc["claims"][0].keys() == set(CLAIM_COLUMNS)
    ranges = [c for c in doc["claims"] if isinstance(c["published"], list)]
    assert ranges and all(len(c["published"]) == 2 for c in ranges)


def test_figure_9_regressions(claims, ds):
    f = ds.field
    # by hand: squared correlation of the two columns
    r2 = np.corrcoef(f["hydraulic_power_kw"] + f["driving_power_kw"], f["fuel_rate_kg_per_h"])[0, 1] ** 2
    assert claims["fig9.fuel_vs_total_power"].computed == pytest.approx(r2, abs=1e-5)
    assert claims["fig9.fuel_vs_total_power"].computed == pytest.approx(0.830, abs=5e-4)
    assert claims["fig9.fuel_vs_total_power"].verdict == "differs"
    assert "engine speed" in claims["fig9.fuel_vs_total_power"].reason
    assert claims["fig9.hydraulic_vs_engine_speed"].verdict == claims["fig9.driving_vs_travel_speed"].verdict == "holds"


def test_published_validation_metrics_hold(claims):
    for q in ("hydraulic_power", "driving_power", "engine_power", "fuel_rate"):
        for m in ("r2", "mape"):
            assert claims[f"validation.{q}.{m}"].verdict == "holds"
    assert claims["hst.correction_factor"].verdict == "holds"
    assert claims["noload.r2"].verdict == "cannot be recomputed" and claims["noload.r2"].computed is None


def test_text_against_table_inconsistencies_differ_with_their_reason(claims):
    torque = claims["tablea1.torque_range"]
    assert torque.computed == (620.0, 788.0) and torque.verdict == "differs" and "620" in torque.reason
    assert claims["tablea1.fuel_range"].computed == (3.37, 5.24)
    assert claims["tablea1.total_power_range"].verdict == "holds"
    # ideal HST pressure of the mean torque: 2 pi (709.4 / 28.7) / 45e-6 Pa = 34.5 bar
    low, high = claims["hst.operating_pressure"].computed
    assert low < 2 * np.pi * (709.4 / 28.7) / 45e-6 / 1e5 < high


@pytest.mark.parametrize("published,computed,tol,compare,expected", [
    (14, 14.0, 0, "value", "holds"),
    (0.938, 0.830, 0.002, "value", "differs"),
    ((640, 790), (620.0, 788.0), 0, "value", "differs"),
    ((80, 82), (80.1, 81.9), 0, "within", "holds"),
    ((80, 82), (80.1, 83.3), 0.05, "within", "differs"),
    (True, True, None, "value", "holds"),
    (True, False, None, "value", "differs"),
    (0.985, None, None, "value", "cannot be recomputed"),
])
def test_verdict(published, computed, tol, compare, expected):
    assert verdict(published, computed, tol, compare) == expected


def test_bad_findings_files_are_refused(tmp_path, ds, report):
    bad = tmp_path / "f.toml"
    bad.write_text('[[claim]]\nkey = "x"\n', encoding="utf-8")
    with pytest.raises(InputError, match="claim 1 lacks"):
        reproduce(ds, report, findings_path=bad)
    bad.write_text('[[claim]]\nkey = "nope"\nsection = "1"\nstatement = "s"\npublished = 1\nunit = "-"\n',
                   encoding="utf-8")
    with pytest.raises(InputError, match="'nope' is not one the tool computes"):
        reproduce(ds, report, findings_path=bad)


def test_cli_reproduce(capsys):
    assert main(["reproduce", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["claims"]) >= 25
    assert main(["reproduce"]) == 0
    out = capsys.readouterr().out
    assert "fig9.fuel_vs_total_power" in out and "holds" in out


def test_dashboard_load_comparison_and_tail_figure(cal, ds):
    from collector_model import plots
    from collector_model.studies import hst_tail
    from collector_model.workbench import reproduction_workbench as RW

    table, note = RW.load_comparison(cal, ds.field)
    assert note == "" and list(table["quantity"])[0].startswith("Hydraulic")
    # a field table without torque cannot be loaded as measured: the note says why, the columns stay empty
    table, note = RW.load_comparison(cal, ds.field.assign(sprocket_torque_nm=float("nan")))
    assert "sprocket_torque_nm" in note and table["r2_measured"].isna().all()
    assert not table["r2_representative"].isna().any()
    frame, counts = RW.reproduction_frame(ds)
    assert sum(counts.values()) == len(frame) and all(isinstance(v, str) for v in frame["published"])
    band = hst_tail.optimum_band(hst_tail.optima_across_tails(cal, [(0.244, 1.0), (0.3, 1.0)], [0.4, 0.6]))
    fig = plots.tail_band_figure(band)
    assert len(fig.data) == 8  # two systems x two panels x (lower, upper)
    assert fig.layout.meta["export_name"] == "hst_tail_band"

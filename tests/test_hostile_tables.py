"""Encoding and structure of uploaded tables: mixed encodings, NUL and line separators, blank leading lines,
oversized headers, header-only and boolean segment tables, and regressions on terms without spread."""

from __future__ import annotations

import re

import numpy as np
import pytest
from bad_inputs import FIELD, HEADER

from collector_model.cli import main as cli
from collector_model.errors import InputError
from collector_model.fieldlogs import read_log
from collector_model.inputs import datasets
from collector_model.studies import analysis

BODY = FIELD.split("\n", 1)[1]

#: (name, bytes of a field table, pattern of the refusal)
BAD_TABLES = [
    ("utf8-with-one-latin1-byte", FIELD.replace("\nB,", "\nB\u00e9,", 1).encode().replace(b"\nA,", b"\nA\xe9,", 1),
     r"mixes text encodings: it is UTF-8 but byte \d+ \(0xe9\)"),
    ("nul-after-64-kib", (FIELD + "\n" * 70_000 + "A\x00,1\n").encode(), r"NUL character \(text offset \d+\)"),
    ("blank-line-then-duplicated-header", ("\n\n" + HEADER + ",field\n" + BODY).encode(), r"duplicated column.*field"),
    ("blank-line-then-600-columns", ("\n" + ",".join(f"c{i}" for i in range(600)) + "\n1\n").encode(), r"600 columns"),
    ("blank-line-then-long-name", ("\n" + HEADER + "," + "x" * 300 + "\n" + BODY).encode(), r"300 characters"),
    ("blank-lines-then-long-header", ("\n\n" + "x" * 150_000 + "\n1\n").encode(), r"header line is too long"),
    ("header-only", (HEADER + "\n").encode(), r"0 data row"),
]


@pytest.mark.parametrize("name,content,pattern", BAD_TABLES, ids=[c[0] for c in BAD_TABLES])
def test_bad_table_is_refused(name, content, pattern, tmp_path, capsys):
    with pytest.raises(InputError, match=pattern):
        datasets.LOADERS["field"](content, name=f"{name}.csv")
    path = tmp_path / f"{name}.csv"
    path.write_bytes(content)
    assert cli.main(["calibrate", "--field", str(path), "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{name}.csv" in err[0], err


def test_line_separator_in_the_header_is_refused_like_one_in_a_cell():
    # some readers end a line there and some do not: refused wherever it is, never a row or column lost
    with pytest.raises(InputError, match=r"column 'engine_power_kw\{U\+2028\}', row 0: a line separator U\+2028 in the header"):
        datasets.LOADERS["field"](FIELD.replace(HEADER, HEADER + "\u2028", 1).encode(), name="f.csv")
    with pytest.raises(InputError, match=r"column 'time_s\{U\+2028\}', row 0: a line separator"):
        read_log("time_s\u2028,engine_speed_rpm\n0,2000\n0.1,2000\n".encode(), name="log.csv")


def test_blank_leading_lines_in_a_log_are_skipped():
    rows = "".join(f"{i / 100:.2f},{2000 + i % 3}\n" for i in range(200))
    plain = read_log(("time_s,engine_speed_rpm\n" + rows).encode(), name="log.csv")
    padded = read_log(("\n\n  \ntime_s,engine_speed_rpm\n" + rows).encode(), name="log.csv")
    assert len(padded.data) == len(plain.data) == 200
    assert padded.sampling_rate_hz == pytest.approx(100.0)


@pytest.mark.parametrize("content,pattern", [
    ("engine_speed_rpm,travel_speed_m_per_s,duration_s\n", r"segment table has no rows"),
    ("engine_speed_rpm,travel_speed_m_per_s,duration_s\nTrue,0.5,10\nTrue,0.4,10\n", r"true/false cell"),
    ("engine_speed_rpm,travel_speed_m_per_s,duration_s\n2000,0.5,10\n2000,0.5,False\n", r"duration_s"),
])
def test_bad_segment_table_is_refused(content, pattern, tmp_path, capsys):
    path = tmp_path / "seg.csv"
    path.write_text(content)
    assert cli.main(["duty-cycle", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(pattern, err[0]), err


def test_regression_without_spread_reports_the_term_as_not_estimable(cal):
    # one displacement: travel speed is proportional to engine speed, so only one of them can be estimated
    one_displacement = analysis.map_regression_summary(analysis.simulate_map(np.arange(1000, 2601, 100.0), [0.5], cal))
    coefs = one_displacement.coefficients.set_index(["response", "term"])
    row = coefs.loc[("fuel_rate_kg_per_h", "travel_speed_m_per_s")]
    assert not row["estimable"] and np.isnan(row["t"]) and np.isnan(row["p"])
    assert coefs.loc[("fuel_rate_kg_per_h", "engine_speed_rpm"), "estimable"]
    one_speed = analysis.map_regression_summary(analysis.simulate_map([2000.0], np.linspace(0, 1, 11), cal))
    coefs = one_speed.coefficients.set_index(["response", "term"])
    assert not coefs.loc[("fuel_rate_kg_per_h", "engine_speed_rpm"), "estimable"]
    assert np.isnan(coefs.loc[("fuel_rate_kg_per_h", "engine_speed_rpm"), "t"])
    # the full map estimates both, with the same coefficients as numpy's least squares
    full = analysis.simulate_map(np.arange(1000, 2601, 200.0), np.linspace(0.1, 1, 10), cal)
    summary = analysis.map_regression_summary(full).coefficients
    fuel = summary[summary["response"] == "fuel_rate_kg_per_h"]
    ok = np.ravel(full.feasible)
    design = np.column_stack([np.ones(ok.sum()), np.ravel(full.engine_speed_rpm)[ok], np.ravel(full.travel_speed_m_per_s)[ok]])
    expected = np.linalg.lstsq(design, np.ravel(full.fuel_rate_kg_per_h)[ok], rcond=None)[0]
    assert fuel["estimable"].all()
    np.testing.assert_allclose(fuel["coefficient"], expected, rtol=1e-8)


WRONG_SLOTS = [  # (file in data/, slot it is uploaded into, the title the refusal names)
    ("field_tests.csv", "no_load", "field condition summaries"),
    ("field_tests.csv", "hydraulic", "field condition summaries"),
    ("hydraulic_tests.csv", "no_load", "hydraulic-only stationary tests"),
    ("engine_full_load_reconstructed.csv", "no_load", "engine full-load curve"),
    ("hst_reference_efficiency_reconstructed.csv", "field", "hst reference efficiency curve"),
    ("no_load_fuel_reconstructed.csv", "hst_reference", "no-load fuel samples"),
    ("hydraulic_tests.csv", "field", "hydraulic-only stationary tests"),
    ("no_load_fuel_reconstructed.csv", "field", "no-load fuel samples"),
    ("no_load_fuel_reconstructed.csv", "hydraulic", "no-load fuel samples"),
]


@pytest.mark.parametrize("file,slot,title", WRONG_SLOTS, ids=[f"{f}-as-{s}" for f, s, _ in WRONG_SLOTS])
def test_table_in_the_wrong_slot_is_recognised(file, slot, title):
    from collector_model.inputs.spec import DATA_DIR

    with pytest.raises(InputError, match=f"^file 'mine_{file}': this looks like a table of {title}"):
        datasets.LOADERS[slot]((DATA_DIR / file).read_bytes(), name=f"mine_{file}")


def test_every_default_table_is_taken_in_its_own_slot():
    from collector_model.inputs.spec import DATA_DIR

    for key, dtype in datasets.DATASET_TYPES.items():
        assert len(datasets.LOADERS[key]((DATA_DIR / dtype.default_file).read_bytes(), name="x.csv")) > 0


def test_time_in_milliseconds_labelled_seconds_is_flagged():
    rows = "".join(f"{i * 3.333:.3f},{2000 + i % 3}\n" for i in range(300))  # 300 Hz written in ms
    log = read_log(("time_s,engine_speed_rpm\n" + rows).encode(), name="ms.csv")
    assert any("in milliseconds" in n and "time_s" in n for n in log.notes), log.notes
    seconds = read_log(("time_s,engine_speed_rpm\n" + "".join(f"{i / 300:.6f},2000\n" for i in range(300))).encode(),
                       name="s.csv")
    assert not any("milliseconds" in n for n in seconds.notes)


NO_LOAD = "engine_speed_rpm,fuel_rate_kg_per_h\n1000,0.9095\n1090,0.9538\n1200,1.01\n"
SEGMENTS = "engine_speed_rpm,travel_speed_m_per_s,duration_s\n2000,0.5,10\n2200,0.4,20\n"

CONTROL_IN_OTHER_TABLES = [  # (name, command line with {path}, file text, pattern of the refusal)
    ("no-load-bel", ["validate", "--no-load", "{path}"], NO_LOAD.replace("0.9538", "0.95\x0738"),
     r"file 'no-load-bel\.csv', column 'fuel_rate_kg_per_h', row 2: a control character U\+0007 in a cell"),
    ("no-load-nel-header", ["validate", "--no-load", "{path}"], NO_LOAD.replace("rpm,", "rpm\x85,", 1),
     r"column 'engine_speed_rpm\{U\+0085\}', row 0: a control character U\+0085 in the header"),
    ("segments-line-separator", ["duty-cycle", "{path}"], SEGMENTS.replace("2200", "22\u202800"),
     r"file 'segments-line-separator\.csv', column 'engine_speed_rpm', row 2: a line separator U\+2028"),
    ("segments-esc-last-cell", ["duty-cycle", "{path}"], SEGMENTS.replace(",20\n", ",20\x1b\n"),
     r"column 'duration_s', row 2: a control character U\+001B"),
    ("log-paragraph-separator", ["logs", "summarize", "{path}"],
     "time_s,engine_speed_rpm,label\n"
     + "".join(f"{i / 10},2000,a\n" for i in range(20)).replace("0.7,2000,a", "0.7,2000,a\u2029b"),
     r"column 'label', row 8: a paragraph separator U\+2029 in a cell"),
]


@pytest.mark.parametrize("name,args,text,pattern", CONTROL_IN_OTHER_TABLES, ids=[c[0] for c in CONTROL_IN_OTHER_TABLES])
def test_control_character_in_any_table_is_refused_where_it_is(name, args, text, pattern, tmp_path, capsys):
    path = tmp_path / f"{name}.csv"
    path.write_bytes(text.encode("utf-8"))
    assert cli.main([a.replace("{path}", str(path)) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and re.search(pattern, err[0]), err
    if args[0] == "validate":
        with pytest.raises(InputError, match=pattern):
            datasets.LOADERS["no_load"](text.encode(), name=f"{name}.csv")


def test_a_tab_inside_a_cell_and_crlf_line_ends_are_no_control_characters():
    text = NO_LOAD.replace("1000,", "1000,\t").replace("\n", "\r\n")
    frame = datasets.LOADERS["no_load"](text.encode(), name="n.csv")
    assert frame["fuel_rate_kg_per_h"].tolist() == [0.9095, 0.9538, 1.01]


#: Hydraulic tests of a low efficiency: read alone they are plausible, with the study's field table they leave
#: its conditions no power for the drive.
LOW_EFFICIENCY = b"engine_speed_rpm,hydraulic_power_kw,engine_power_kw\n1900,1.0,4.30\n2260,1.2,5.07\n2570,1.1,5.88\n"
BLAMES_THE_UPLOAD = (r"^file 'low_eta\.csv': with it, the study's default data/field_tests\.csv \(field condition summaries\) "
                     r"fails at column 'engine_power_kw', rows 1, 2, .*: field engine power leaves no plausible power")


def test_an_error_on_the_default_tables_names_the_file_the_user_gave(ds, tmp_path, capsys):
    from collector_model.identify.calibration import calibrate

    given = ds.with_table("hydraulic", datasets.LOADERS["hydraulic"](LOW_EFFICIENCY, name="low_eta.csv"), "low_eta.csv")
    with pytest.raises(InputError, match=BLAMES_THE_UPLOAD) as info:
        calibrate(given)
    assert info.value.file == "low_eta.csv" and info.value.row is None  # the rows are the default table's, in the text
    path = tmp_path / "low_eta.csv"
    path.write_bytes(LOW_EFFICIENCY)
    assert cli.main(["calibrate", "--hydraulic", str(path), "--out", str(tmp_path / "c.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert re.search(BLAMES_THE_UPLOAD.replace("^file", "^error: file"), err[-1]), err
    # an error on the given file itself, or on the defaults alone, is left as it was
    own = InputError("x", file="low_eta.csv", column="c", row=[2])
    assert given.blamed(own) is own
    default = InputError("x", file="default: data/field_tests.csv")
    assert datasets.default_datasets().blamed(default) is default
    assert str(given.blamed(InputError("y", column="c"))) == "file 'low_eta.csv', column 'c': y"


def test_a_one_row_field_upload_is_named_when_the_willans_fit_fails(ds):
    from bad_inputs import CALIBRATION_CASES

    from collector_model.identify.calibration import calibrate

    case = next(c for c in CALIBRATION_CASES if c.name == "one row")
    with pytest.raises(InputError, match=r"^file 'one\.csv', column 'engine_speed_rpm': cannot fit a Willans line"):
        calibrate(ds.with_table("field", datasets.LOADERS["field"](case.content, name=case.filename), case.filename))

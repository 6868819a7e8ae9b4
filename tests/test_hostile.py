"""Hostile inputs through the library and the command line: every one is refused with exit status 2 and one line."""

from __future__ import annotations

import re

import pytest
from hostile_inputs import (
    ARGUMENT_REFUSALS,
    HOSTILE_STRINGS,
    IMPOSSIBLE_CALIBRATIONS,
    IMPOSSIBLE_MACHINES,
    OVER_BUDGET,
    REFUSED_REQUESTS,
    calibration_text,
    machine_text,
)
from markdown_it import MarkdownIt

from collector_model.budget import MAX_VALUES, check_budget
from collector_model.cli import main as cli
from collector_model.cli import study_commands
from collector_model.errors import InputError
from collector_model.identify.calibration import Calibration, with_overrides
from collector_model.inputs.spec import MachineSpec
from collector_model.safe_text import markdown_text, plotly_text

#: CommonMark with tables, strike-through and bare-URL links, as Streamlit's renderer (GFM) has them.
MARKDOWN = MarkdownIt("commonmark", {"linkify": True}).enable(["table", "strikethrough", "linkify"])


def run_cli(args, capsys):
    status = cli.main(args)
    err = capsys.readouterr().err.strip().splitlines()
    return status, err


def test_the_default_calibration_and_machine_pass(cal):
    assert Calibration.from_json(cal.to_json()) == cal
    assert MachineSpec.from_toml() == MachineSpec.from_toml(machine_text(("rated_power_kw", "rated_power_kw")).encode())


@pytest.mark.parametrize("name,change,key", IMPOSSIBLE_CALIBRATIONS, ids=[c[0] for c in IMPOSSIBLE_CALIBRATIONS])
def test_impossible_calibration_is_refused_naming_the_key(name, change, key):
    with pytest.raises(InputError) as info:
        Calibration.from_json(calibration_text(change), "bad.json")
    assert info.value.file == "bad.json"
    assert key in str(info.value), str(info.value)


@pytest.mark.parametrize("name,change,key", IMPOSSIBLE_CALIBRATIONS[:6], ids=[c[0] for c in IMPOSSIBLE_CALIBRATIONS[:6]])
def test_impossible_calibration_on_the_command_line(name, change, key, tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(calibration_text(change))
    status, err = run_cli(["optimum", "--calibration", str(path), "--travel-speed", "0.5:0.5:1"], capsys)
    assert status == 2 and len(err) == 1 and key in err[0], err


def test_overrides_pass_the_same_plausibility_check(cal):
    # each value is positive and each efficiency at most 1, but the scaled HST curve passes 1
    with pytest.raises(InputError, match=r"hst.correction_factor.*reaches 1\.[0-9]"):
        with_overrides(cal, hst_correction_factor=1.5)
    assert with_overrides(cal, hst_correction_factor=1.1).hst.correction_factor == 1.1


@pytest.mark.parametrize("name,replacement,key", IMPOSSIBLE_MACHINES, ids=[c[0] for c in IMPOSSIBLE_MACHINES])
def test_impossible_machine_is_refused_naming_the_key(name, replacement, key, tmp_path, capsys):
    text = machine_text(replacement)
    with pytest.raises(InputError, match=re.escape(key)):
        MachineSpec.from_toml(text.encode(), "m.toml")
    path = tmp_path / "m.toml"
    path.write_text(text)
    status, err = run_cli(["map", "--machine", str(path), "--engine-speed", "1000:2600:800", "--displacement",
                           "0:100:50"], capsys)
    assert status == 2 and len(err) == 1 and key in err[0], err


def test_budget_by_hand():
    assert check_budget("x", "--n", 1000, 20, 3) == 60_000
    assert check_budget("x", "--n", MAX_VALUES) == MAX_VALUES
    with pytest.raises(InputError, match=r"x needs 20,000,001 points, more than the budget.*change --n"):
        check_budget("x", "--n", MAX_VALUES + 1)
    with pytest.raises(InputError, match=r"1,000 points x 20,001 draws"):
        check_budget("x", "--n", 1000, 20_001)
    for bad in (float("inf"), float("nan"), -1):
        with pytest.raises(InputError):
            check_budget("x", "--n", steps=bad)


@pytest.mark.parametrize("name,args,pattern", OVER_BUDGET, ids=[c[0] for c in OVER_BUDGET])
def test_over_budget_requests_are_refused_before_allocating(name, args, pattern, tmp_path, capsys):
    (tmp_path / "a.toml").write_text('name = "a"\n')
    status, err = run_cli([a.replace("{tmp}", str(tmp_path)) for a in args], capsys)
    assert status == 2 and len(err) == 1 and re.search(pattern, err[0]), err


@pytest.mark.parametrize("name,args,files,pattern", REFUSED_REQUESTS, ids=[c[0] for c in REFUSED_REQUESTS])
def test_refused_requests_exit_2_with_one_line(name, args, files, pattern, tmp_path, capsys):
    for file, text in files.items():
        (tmp_path / file).write_text(text)
    status, err = run_cli([a.replace("{tmp}", str(tmp_path)) for a in args], capsys)
    assert status == 2 and len(err) == 1 and re.search(pattern, err[0]), err


@pytest.mark.parametrize("name,args,pattern", ARGUMENT_REFUSALS, ids=[c[0] for c in ARGUMENT_REFUSALS])
def test_argument_refusals_are_one_line_and_exit_2(name, args, pattern, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(args)
    out, err = capsys.readouterr()
    assert info.value.code == 2 and out == ""
    assert err.endswith("\n") and len(err.splitlines()) == 1 and err.strip(), err
    assert "Traceback" not in err and "usage:" not in err
    assert re.search(pattern, err.strip()), err


def test_help_is_still_the_full_help(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["logs", "summarize", "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: python -m collector_model logs summarize") and len(out.splitlines()) > 10


def test_an_unexpected_exception_is_one_line_and_exit_1(monkeypatch, capsys):
    def broken(args):
        raise KeyError("a defect")
    monkeypatch.setattr(study_commands, "cmd_optimum", broken)
    status, err = run_cli(["optimum", "--travel-speed", "0.5:0.5:1"], capsys)
    assert status == 1 and len(err) == 1 and err[0].startswith("error: internal error (KeyError"), err


def _rendered_markup(markdown):
    html = MARKDOWN.render(markdown)
    return re.findall(r"<(?!/?p>|br />)[a-z/][^>]*>", html)


@pytest.mark.parametrize("text", HOSTILE_STRINGS)
def test_hostile_text_renders_as_plain_text(text):
    # markup to CommonMark, or to Streamlit alone (KaTeX, directives), or control characters
    assert _rendered_markup(text) or re.search(r"[$\x00]|(?<!\w):[a-z]", text), "the corpus string should be markup"
    shown = markdown_text(text)
    assert _rendered_markup(shown) == [], MARKDOWN.render(shown)
    assert not re.search(r"(?<!\\)\$|(?<![\\\w]):[a-z]", shown), shown  # no KaTeX delimiter nor directive left
    assert not re.search(r"[\x00\u2028\u202e]", shown)
    assert "<" not in plotly_text(text) and ">" not in plotly_text(text)


#: What Streamlit's renderer (GFM, mdast-util-gfm-autolink-literal) links in a text node once escapes are
#: resolved: a bare URL, a www. address, an e-mail address (a backslash before ':', '.' or '@' does not stop it).
GFM_AUTOLINK = re.compile(r"https?://|www\.|[-.\w+]@[-\w]+\.", re.IGNORECASE)


@pytest.mark.parametrize("text", ["http://evil.example/x", "see HTTPS://evil.example.", "(www.evil.example)",
                                  "mail me: a.b+c@evil.example", "WWW.evil.example and x@y.example"])
def test_bare_urls_and_addresses_are_not_linked_once_escapes_are_resolved(text):
    assert GFM_AUTOLINK.search(text)
    shown = markdown_text(text)
    unescaped = re.sub(r"\\(.)", r"\1", shown)
    assert not GFM_AUTOLINK.search(unescaped), unescaped
    assert unescaped.replace("\u2060", "") == text  # shown as written (the word joiner is invisible)


def test_ordinary_messages_read_unchanged():
    message = ("file 'field_tests.csv', column 'engine_speed_rpm', rows 2, 3: value -5 must be > 0 and <= 1 "
               "(expected 0:100:5)")
    assert markdown_text(message) == message
    assert markdown_text("x" * 600).endswith("x...") and len(markdown_text("x" * 600)) == 503


def _figure_tags(fig):
    """Plotly's HTML-like tags in every shown text of a figure, other than those the tool writes itself
    (legend groups are identifiers, never shown)."""
    import json

    def texts(node, key=""):
        if isinstance(node, dict):
            for k, v in node.items():
                yield from texts(v, k)
        elif isinstance(node, list):
            for v in node:
                yield from texts(v, key)
        elif isinstance(node, str) and key != "legendgroup":
            yield node
    return [t for s in texts(json.loads(fig.to_json())) for t in re.findall(r"<(?!br>|/?extra>|/?sub>|/?sup>)[a-z/][^>]*>", s)]


HOSTILE_LABEL = "<a href='http://evil.example'>x</a><img src=x><b>b</b><span style='color:red'>s</span>"


def test_user_text_in_figures_is_plain_text(cal, ds):
    import pandas as pd

    from collector_model import plots
    from collector_model.workbench import analysis_workbench as AW

    field = ds.field.assign(field=HOSTILE_LABEL)
    figures = [plots.validation_figure(AW.validation_result(cal, field))]
    table = pd.DataFrame({"scenario": [HOSTILE_LABEL, HOSTILE_LABEL + "2"], "feasible": True, "engine_speed_rpm": 2000.0,
                          "fuel_rate_kg_per_h": 3.0, "co2_kg_per_ha": 20.0, "travel_speed_m_per_s": 0.5,
                          "fuel_l_per_ha": 7.0, "saving_pct": 0.0, "stall_risk": False})
    figures.append(plots.scenario_comparison_figure(table))
    for fig in figures:
        assert "evil.example" in fig.to_json() or "evil" in fig.to_json()
        assert _figure_tags(fig) == []

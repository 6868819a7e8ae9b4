"""LogSettings: bounds, labels, units and help declared once in the field metadata, used by validation and widgets."""

from __future__ import annotations

import math
from dataclasses import fields

import pytest

from collector_model.errors import InputError
from collector_model.fieldlogs import LogSettings
from collector_model.fieldlogs.settings import STAGES
from collector_model.workbench import log_workbench as LW

NUMERIC = [f for f in fields(LogSettings) if "choices" not in f.metadata]


def test_every_field_has_its_metadata():
    for f in fields(LogSettings):
        m = f.metadata
        assert m["label"] and m["help"] and m["stage"] in STAGES, f.name
        assert ("choices" in m) != (f.type.startswith("float")), f.name


@pytest.mark.parametrize("f", NUMERIC, ids=lambda f: f.name)
def test_validation_follows_the_declared_lower_bound(f):
    low = f.metadata["low"]
    above = low + 1e-9 * max(1.0, abs(low))
    assert getattr(LogSettings(**{f.name: above}), f.name) == above
    for bad in (low - 1e-9 * max(1.0, abs(low)), math.inf, math.nan, "1"):
        with pytest.raises(InputError, match=f"column '{f.name}'"):
            LogSettings(**{f.name: bad})
    if f.metadata["low_inclusive"]:
        assert getattr(LogSettings(**{f.name: low}), f.name) == low
    else:
        with pytest.raises(InputError, match=f"log setting {f.name} = {low!r} is not allowed"):
            LogSettings(**{f.name: low})
    if f.metadata["optional"]:
        assert getattr(LogSettings(**{f.name: None}), f.name) is None
    else:
        with pytest.raises(InputError):
            LogSettings(**{f.name: None})


def test_choices_are_validated():
    for f in fields(LogSettings):
        if "choices" in f.metadata:
            for value in f.metadata["choices"]:
                assert getattr(LogSettings(**{f.name: value}), f.name) == value
            with pytest.raises(InputError, match=f"{f.name} = 'other'"):
                LogSettings(**{f.name: "other"})


def test_widgets_are_derived_from_the_metadata():
    by_name = {f.name: f for f in LW.SETTING_FIELDS}
    assert list(by_name) == [f.name for f in NUMERIC]
    assert set(LW.SETTING_CHOICES) == {"time_order", "on_gap"}
    for f in NUMERIC:
        w, m = by_name[f.name], f.metadata
        assert (w.label, w.unit, w.help, w.group) == (m["label"], m["unit"], m["help"], m["stage"])
        LogSettings(**{f.name: w.min_value})  # the smallest value a widget offers is allowed
        decimals = int(w.fmt[2:-1])
        assert w.min_value == pytest.approx(m["low"] + (0 if m["low_inclusive"] else 10.0 ** -decimals))
    # the hand-tuned minima the page offered before they were derived
    assert by_name["gap_factor"].min_value == pytest.approx(1.01)
    assert by_name["settle_travel_speed_m_per_s"].min_value == pytest.approx(0.0001)
    assert by_name["edge_guard_s"].min_value == 0.0


def test_docstring_lists_every_field_with_default_and_unit():
    doc = LogSettings.__doc__
    for f in NUMERIC:
        assert f"{f.name} : float" in doc and f"default {f.default!r}" in doc and f"[{f.metadata['unit']}]" in doc
    assert "time_order : {'strict', 'sort'}, default 'strict'" in doc

"""Tests of collector_model.metrics: the one goodness-of-fit function, its NaN convention and NaN-aware equality."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from collector_model.identify.calibration import Calibration
from collector_model.metrics import METRIC_NAMES, fit_metrics, undefined_to_null


def test_squared_correlation_matches_numpy_digit_for_digit():
    rng = np.random.default_rng(5)
    for n in (3, 36, 1001):
        m = rng.random(n)
        s = m + 0.2 * rng.random(n)
        assert fit_metrics(m, s)["r2"] == np.corrcoef(m, s)[0, 1] ** 2


def test_draws_along_leading_axes_equal_one_call_per_draw():
    rng = np.random.default_rng(6)
    m = 1 + rng.random((4, 3, 20))
    s = m * (1 + 0.05 * rng.standard_normal(m.shape))
    batch = fit_metrics(m, s)
    assert batch["n"] == 20
    for i in range(4):
        for j in range(3):
            one = fit_metrics(m[i, j], s[i, j])
            for name in METRIC_NAMES[1:]:
                assert batch[name][i, j] == pytest.approx(one[name], rel=1e-13, abs=1e-15), name


def test_undefined_metrics_are_nan():
    flat = fit_metrics([2.0, 2.0, 2.0], [1.0, 2.0, 3.0])
    assert math.isnan(flat["r2"]) and math.isnan(flat["r2_cod"])
    assert flat["rmse"] == pytest.approx(math.sqrt(2 / 3))
    const_sim = fit_metrics([1.0, 2.0, 3.0], [2.0, 2.0, 2.0])
    assert math.isnan(const_sim["r2"]) and const_sim["r2_cod"] == pytest.approx(1 - 2 / 2)
    zero = fit_metrics([0.0, 1.0, 2.0], [0.1, 1.0, 2.0])
    assert math.isnan(zero["mape_pct"]) and zero["r2"] < 1
    batch = fit_metrics(np.array([[2.0, 2.0, 2.0], [1.0, 2.0, 3.0]]), np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]))
    assert math.isnan(batch["r2"][0]) and batch["r2"][1] == 1.0
    one = fit_metrics([4.0], [5.0])
    assert math.isnan(one["r2"]) and one["bias"] == 1.0


def test_undefined_is_null_in_json():
    doc = undefined_to_null({"a": math.nan, "b": [1.0, np.float64("inf")], "c": (np.nan, "x"), "d": 2})
    assert json.dumps(doc) == '{"a": null, "b": [1.0, null], "c": [null, "x"], "d": 2}'


def test_calibration_with_undefined_fits_round_trips_through_json(cal):
    odd = replace(cal, hst_fit_r2=float("nan"),
                  willans=replace(cal.willans, r2=float("nan"), no_load=replace(cal.willans.no_load, r2=float("nan"))))
    doc = json.loads(odd.to_json())
    assert doc["hst_fit_r2"] is None and doc["willans"]["r2"] is None and doc["willans"]["no_load"]["r2"] is None
    back = Calibration.from_json(odd.to_json())
    assert math.isnan(back.hst_fit_r2) and math.isnan(back.willans.no_load.r2)
    assert back == odd and hash(back.willans) == hash(odd.willans)
    assert back != replace(odd, hst_fit_r2=0.5)

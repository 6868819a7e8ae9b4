"""Filters of raw field logs: the centred moving average, the rolling median and MAD, the Hampel filter (against
pandas and naive references, on injected spikes and on any signal), and the fuel mass rate."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collector_model import fieldlogs
from collector_model.errors import InputError


def test_moving_average_hand_checked():
    x = np.array([1.0, 2.0, 3.0, 4.0, 10.0])
    np.testing.assert_allclose(fieldlogs.moving_average(x, 3), [1.5, 2.0, 3.0, 17 / 3, 7.0])
    np.testing.assert_allclose(fieldlogs.moving_average(x, 5), [2.0, 2.5, 4.0, 4.75, 17 / 3])
    np.testing.assert_allclose(fieldlogs.moving_average(x, 4), fieldlogs.moving_average(x, 5))  # even -> widened
    np.testing.assert_array_equal(fieldlogs.moving_average(x, 1), x)
    # window in seconds: 0.02 s at 100 Hz is 3 samples
    np.testing.assert_allclose(fieldlogs.moving_average(x, window_s=0.02, sampling_rate_hz=100.0), [1.5, 2.0, 3.0, 17 / 3, 7.0])
    assert fieldlogs.window_samples(0.5, 300.0) == 151
    with pytest.raises(InputError):
        fieldlogs.moving_average(x)


def test_moving_average_equals_pandas_centred_rolling_mean():
    x = np.random.default_rng(1).normal(2000, 30, 5000)
    ref = pd.Series(x).rolling(151, center=True, min_periods=1).mean().to_numpy()
    np.testing.assert_allclose(fieldlogs.moving_average(x, 151), ref, rtol=1e-12)


def test_hampel_removes_injected_spikes():
    rng = np.random.default_rng(2)
    t = np.arange(9000) / 300.0
    clean = 0.25 + 0.02 * np.sin(2 * np.pi * 0.3 * t) + rng.uniform(-0.005, 0.005, t.size)
    spiky = clean.copy()
    starts = rng.choice(np.arange(20, t.size - 20), 60, replace=False)
    idx = np.unique(np.concatenate([s + np.arange(rng.integers(1, 5)) for s in starts]))
    spiky[idx] += rng.uniform(0.3, 1.5, idx.size)
    out, mask = fieldlogs.hampel_filter(spiky, window_s=0.1, sampling_rate_hz=300.0, return_outliers=True)
    assert mask[idx].all()
    assert np.abs(out[idx] - clean[idx]).max() < 0.02  # replaced by the local median, near the clean signal
    assert np.abs(out - clean).max() < 0.02
    assert abs(out.mean() - clean.mean()) < 1e-3 < spiky.mean() - clean.mean()


def test_hampel_leaves_a_clean_signal_unchanged():
    t = np.arange(6000) / 300.0
    smooth = 2000 + 50 * np.sin(2 * np.pi * 0.2 * t) + 3 * t + np.where(t > 10, 40.0, 0.0)  # with a step
    np.testing.assert_array_equal(fieldlogs.hampel_filter(smooth, 31), smooth)
    bounded = smooth + np.random.default_rng(3).uniform(-2, 2, t.size)  # noise inside the threshold
    out, mask = fieldlogs.hampel_filter(bounded, 31, return_outliers=True)
    assert not mask.any()
    np.testing.assert_array_equal(out, bounded)


def test_hampel_on_gaussian_noise_changes_few_samples_and_not_the_mean():
    x = np.random.default_rng(4).normal(0.25, 0.03, 30000)
    out, mask = fieldlogs.hampel_filter(x, 31, return_outliers=True)
    assert mask.mean() < 0.03
    assert abs(out.mean() - x.mean()) < 1e-4


def test_hampel_matches_the_naive_pandas_reference_exactly():
    rng = np.random.default_rng(5)
    x = rng.normal(0, 1, 3000)
    x[rng.choice(3000, 50, replace=False)] += 8
    for w in (1, 3, 11, 31):
        np.testing.assert_array_equal(fieldlogs.hampel_filter(x, w), fieldlogs.hampel_filter_reference(x, w))


def test_rolling_mad_is_the_same_whatever_its_blocks():
    from collector_model.fieldlogs.filters import _rolling_mad

    rng = np.random.default_rng(6)
    x = rng.normal(0, 1, 3000)
    h = 15
    med = fieldlogs.rolling_median(x, 2 * h + 1)
    padded = np.concatenate((np.full(h, np.nan), x, np.full(h, np.nan)))
    naive = np.array([np.nanmedian(np.abs(padded[i:i + 2 * h + 1] - med[i])) for i in range(x.size)])
    for block_bytes in (1, 8 * 31 * 100, 1 << 20):  # 64 windows a block (the least), 100, all in one
        np.testing.assert_array_equal(_rolling_mad(x, med, h, block_bytes), naive)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=1, max_size=80),
       st.integers(0, 10), st.floats(0.5, 5.0))
def test_hampel_and_rolling_median_equal_reference_on_any_signal(values, h, n_sigmas):
    x = np.asarray(values)
    w = 2 * h + 1
    np.testing.assert_array_equal(fieldlogs.rolling_median(x, w),
                                  pd.Series(x).rolling(w, center=True, min_periods=1).median().to_numpy())
    np.testing.assert_array_equal(fieldlogs.hampel_filter(x, w, n_sigmas=n_sigmas),
                                  fieldlogs.hampel_filter_reference(x, w, n_sigmas=n_sigmas))


def test_fuel_mass_rate_and_density():
    assert fieldlogs.fuel_mass_rate(0.25, 0.18) == pytest.approx(0.07 * 60 * 0.835)
    assert fieldlogs.fuel_mass_rate(0.25, 0.18, 0.85) == pytest.approx(0.07 * 60 * 0.85)
    with pytest.raises(InputError, match="fuel density"):
        fieldlogs.fuel_mass_rate(0.25, 0.18, 2.0)

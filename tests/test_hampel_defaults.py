"""The default Hampel settings measured against the synthetic logs' injected cavitation spikes (sensor noise of
article Table 3): precision and recall of at least 0.9, and no sample flagged in a log without spikes."""

from __future__ import annotations

from dataclasses import replace

import pytest

from collector_model import fieldlogs


def flagged(seed, rate_hz, spike_rate_per_s, settings):
    syn = fieldlogs.synthetic_log(seed, 6, sampling_rate_hz=rate_hz, spike_rate_per_s=spike_rate_per_s)
    log = fieldlogs.read_log(syn.to_csv(), name=f"synthetic_{seed}.csv")  # through the CSV, as a user reads it
    return fieldlogs.filter_log(log, settings).spikes, syn.spikes


@pytest.mark.parametrize(("seed", "rate_hz"), [(1, 100.0), (2, 300.0)])
def test_default_hampel_finds_the_injected_spikes_and_only_them(seed, rate_hz):
    found, true = flagged(seed, rate_hz, 2.0, fieldlogs.LogSettings())
    assert true.sum() > 50, "the synthetic log carries spikes to find"
    hits = (found & true).sum()
    assert hits / found.sum() >= 0.9, "precision"
    assert hits / true.sum() >= 0.9, "recall"
    clean, none = flagged(seed, rate_hz, 0.0, fieldlogs.LogSettings())
    assert not none.any() and clean.sum() == 0, "no spike flagged in a clean channel at the sensor noise"


def test_a_three_mad_threshold_would_flag_the_noise():
    # the old default: the measurement above can fail
    found, true = flagged(1, 100.0, 2.0, replace(fieldlogs.LogSettings(), hampel_window_s=0.1, hampel_n_sigmas=3.0))
    assert (found & true).sum() / found.sum() < 0.9

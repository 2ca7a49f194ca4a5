"""Steps of a held input on its own samples (ingest.signals.steps): a doublet's and a 3211's edges,
each placed at the middle of the sample interval it happened in; nothing for a sweep or a spike."""

import numpy as np
import pytest
from indicial.ingest.signals.steps import find_steps


def held(t, edges, levels, trim=0.01):
    """A servo output held at ``levels`` between ``edges`` [s], sampled at ``t`` (the value at each
    sample: the output of the last tick at or before it)."""
    out = np.full(t.shape, trim)
    for (a, b), level in zip(zip(edges[:-1], edges[1:]), levels):
        out[(t >= a) & (t < b)] = trim + level
    return out


def test_a_doublet_logged_at_25_hz_has_three_steps_each_within_its_interval():
    t = np.arange(0, 8, 0.04)
    edges = [2.013, 2.611, 3.2099, 10.0]
    v = held(t, edges, [0.03, -0.03, 0.0])
    steps = find_steps(t, v)
    assert [round(s.height, 6) for s in steps] == [0.03, -0.06, 0.03]
    for s, e in zip(steps, edges[:3]):
        assert s.half_width_s == pytest.approx(0.02)
        assert abs(e - s.time_s) <= s.half_width_s + 1e-12  # the step lies within the interval said


def test_a_3211_has_five_steps():
    t = np.arange(0, 10, 0.01)
    u = 0.35
    edges = np.array([1.0, 1 + 3 * u, 1 + 5 * u, 1 + 6 * u, 1 + 7 * u, 20.0]) + 0.003
    steps = find_steps(t, held(t, list(edges), [0.02, -0.02, 0.02, -0.02, 0.0]))
    assert len(steps) == 5
    np.testing.assert_allclose([s.time_s for s in steps], edges[:5], atol=0.005 + 1e-12)


def test_no_steps_in_a_sweep_a_spike_or_across_a_gap():
    t = np.arange(0, 16, 0.04)
    f = 0.2 + (2.7 - 0.2) * t / 16 / 2  # a sweep to 2.7 Hz, coarsely sampled: large jumps, all alike
    assert find_steps(t, 0.02 * np.sin(2 * np.pi * f * t)) == ()
    spike = np.zeros(t.size)
    spike[100] = 0.05  # one sample out: two jumps back to back, no held level
    assert find_steps(t, spike) == ()
    gap_t = np.concatenate([t[:100], t[150:]])  # the level changed somewhere in 2 s with no samples
    gap_v = np.where(gap_t < 5.0, 0.0, 0.03)
    assert find_steps(gap_t, gap_v) == ()
    assert find_steps(t, np.full(t.size, 0.01)) == ()  # trim only

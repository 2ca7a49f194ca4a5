"""Resampling onto a common grid: accuracy against analytic signals, no time shift, gaps."""

from __future__ import annotations

import numpy as np
import pytest
from indicial.ingest.flightlog import Channel
from indicial.ingest.signals.resample import Gap, Resampled, resample

F_SINE = 0.5  # [Hz] well inside every band used below
RATE = 50.0  # [Hz] target grid


def sine(t: np.ndarray, f: float = F_SINE, phase: float = 0.3) -> np.ndarray:
    return np.sin(2 * np.pi * f * t + phase)


def channel(name: str, t: np.ndarray, v: np.ndarray) -> Channel:
    return Channel(name=name, time_s=t, values=v, unit="rad", source=f"test.{name}")


def jittered(rate_hz: float, t0: float, t1: float, jitter: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(t0, t1, 1.0 / rate_hz)
    return t + rng.uniform(-jitter, jitter, t.size) / rate_hz


@pytest.fixture(scope="module")
def two_rates() -> Resampled:
    """A sine at 200 Hz (with an out-of-band 60 Hz tone) and at 10 Hz, onto 50 Hz."""
    t_fast = np.arange(0.0, 20.0, 1 / 200.0)
    t_slow = np.arange(0.05, 20.0, 0.1)
    fast = sine(t_fast) + 0.2 * np.sin(2 * np.pi * 60.0 * t_fast)  # 60 Hz would alias to 10 Hz
    return resample({"fast": channel("fast", t_fast, fast), "slow": channel("slow", t_slow, sine(t_slow))}, RATE)


def test_grid_is_uniform_over_the_overlap(two_rates: Resampled) -> None:
    t = two_rates.time_s
    assert t[0] == pytest.approx(0.05) and t[-1] <= 19.95 + 1e-9 and t[-1] > 19.95 - 1 / RATE
    np.testing.assert_allclose(np.diff(t), 1 / RATE, rtol=1e-9)
    assert two_rates.sources == {"fast": "test.fast", "slow": "test.slow"}
    assert not t.flags.writeable and not two_rates["fast"].flags.writeable


def test_fast_channel_is_antialiased_and_accurate(two_rates: Resampled) -> None:
    # Tolerance: the 60 Hz tone (which plain interpolation would fold to 10 Hz at full
    # amplitude 0.2) is attenuated by more than 100 dB and the 0.5 Hz sine passes unchanged:
    # 1e-6 of the amplitude, away from the filter's start-up at the ends of the record
    # (0.5 s, > 4 / cut-off); within 0.06 of the tone's amplitude at the very ends.
    t = two_rates.time_s
    err = two_rates["fast"] - sine(t)
    inner = (t > t[0] + 0.5) & (t < t[-1] - 0.5)
    assert np.max(np.abs(err[inner])) < 1e-6
    assert np.max(np.abs(err)) < 0.06 * 0.2


def test_jittered_fast_clock_is_accurate() -> None:
    # Tolerance: stamps jittered by +-20 % of the sample interval; 1e-4 of the amplitude.
    t_fast = jittered(200.0, 0.0, 20.0, 0.2, 1)
    r = resample({"x": channel("x", t_fast, sine(t_fast))}, RATE)
    assert np.max(np.abs(r["x"] - sine(r.time_s))) < 1e-4


def test_slow_channel_is_interpolated_accurately(two_rates: Resampled) -> None:
    # Tolerance: makima on 20 samples per period is good to about 5e-3 of the amplitude
    # (linear interpolation would be 1.2e-2).
    err = two_rates["slow"] - sine(two_rates.time_s)
    assert np.max(np.abs(err)) < 5e-3


def test_no_time_shift() -> None:
    """A Gaussian pulse keeps its centroid; a causal filter would delay it by ~10 ms."""
    t_fast = jittered(400.0, 0.0, 10.0, 0.3, 2)
    pulse = np.exp(-0.5 * ((t_fast - 5.0) / 0.15) ** 2)
    r = resample({"x": channel("q", t_fast, pulse)}, RATE)
    x = r["x"]
    centroid = np.sum(r.time_s * x) / np.sum(x)
    assert abs(centroid - 5.0) < 1e-4
    # and a sine's phase, by projection onto sin/cos
    t_fast = jittered(400.0, 0.0, 20.0, 0.3, 3)
    r = resample({"x": channel("q", t_fast, np.sin(2 * np.pi * 3.0 * t_fast))}, RATE)
    c = r["x"] @ np.cos(2 * np.pi * 3.0 * r.time_s)
    s = r["x"] @ np.sin(2 * np.pi * 3.0 * r.time_s)
    delay_s = np.arctan2(-c, s) / (2 * np.pi * 3.0)
    assert abs(delay_s) < 1e-4


def test_gaps_are_reported_and_filled() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    t = t[(t < 4.0) | (t > 5.0)]  # one second missing
    v = sine(t)
    t_y = np.arange(0.0, 10.0, 0.02)
    r = resample({"x": channel("x", t, v), "y": channel("y", t_y, sine(t_y))}, RATE)
    assert len(r.gaps) == 1
    g = r.gaps[0]
    assert isinstance(g, Gap) and g.channel == "x"
    assert g.t0_s == pytest.approx(3.99) and g.t1_s == pytest.approx(5.0, abs=0.011)
    assert np.all(np.isfinite(r["x"]))
    outside = (r.time_s < 3.9) | (r.time_s > 5.1)
    assert np.max(np.abs(r["x"][outside] - sine(r.time_s[outside]))) < 2e-3
    r = resample({"x": channel("q", t, v)}, RATE, gap_fill="nan")
    assert np.all(np.isnan(r["x"][(r.time_s > 4.0) & (r.time_s < 4.99)]))
    assert np.all(np.isfinite(r["x"][outside]))


def test_requested_span_and_errors() -> None:
    t = np.arange(0.0, 10.0, 0.01)
    chans = {"x": channel("q", t, sine(t))}
    r = resample(chans, 20.0, t_start=2.0, t_end=4.0)
    assert r.time_s[0] == 2.0 and r.time_s[-1] == pytest.approx(4.0) and r.time_s.size == 41
    with pytest.raises(ValueError, match="outside the channels' overlap"):
        resample(chans, 20.0, t_start=-1.0)
    with pytest.raises(ValueError, match="rate_hz"):
        resample(chans, 0.0)
    with pytest.raises(ValueError, match="Valid options are"):
        resample(chans, 20.0, interpolation="nearest")  # type: ignore[arg-type]
    with pytest.raises(KeyError, match="resampled channels: x"):
        r["alpha"]


def test_unsorted_duplicate_and_nan_samples_are_cleaned() -> None:
    t = np.arange(0.0, 5.0, 0.02)
    v = sine(t)
    t2 = np.concatenate([t, t[:10]])[::-1]
    v2 = np.concatenate([v, v[:10]])[::-1]
    v2[50] = np.nan
    r = resample({"x": channel("q", t2, v2)}, RATE)
    assert np.max(np.abs(r["x"] - sine(r.time_s))) < 5e-3

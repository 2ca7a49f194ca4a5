"""The numpy stand-ins on every command's path against the scipy functions they replace (issue 27 item 1).

Resampling's anti-alias filter (``butterworth``) and interpolant (``akima``), and the chi-square
functions of the fit-quality tests, are written without importing ``scipy.signal``,
``scipy.interpolate`` or ``scipy.stats`` (0.35 s of start-up together); scipy stays the reference.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from indicial.ingest.signals.akima import makima
from indicial.ingest.signals.butterworth import _ROWS, BLOCK, butter_sos, sosfiltfilt
from scipy import interpolate, signal, special, stats


@pytest.mark.parametrize("order", [2, 4, 6, 8, 10])
def test_butter_sos_is_scipys_bit_for_bit(order):
    rng = np.random.default_rng(order)
    for _ in range(200):
        fs = float(rng.uniform(5.0, 2000.0))
        cutoff = float(10 ** rng.uniform(-3.5, np.log10(0.999))) * fs / 2
        ours, theirs = butter_sos(order, cutoff, fs), signal.butter(order, cutoff, fs=fs, output="sos")
        assert np.array_equal(ours, theirs), (order, cutoff, fs)


@pytest.mark.parametrize("bad", [(5, 10.0, 100.0), (0, 10.0, 100.0), (6, 50.0, 100.0), (6, 0.0, 100.0)])
def test_butter_sos_refuses_what_it_does_not_design(bad):
    with pytest.raises(ValueError):
        butter_sos(*bad)


def _signal(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random walk with noise and an offset, sometimes falling quiet half-way (tiny states)."""
    x = np.cumsum(rng.normal(size=n)) + rng.normal(size=n) + 1e3 * rng.normal()
    if rng.random() < 0.3:
        x[n // 2:] *= 1e-9
    return x


@pytest.mark.parametrize("order", [2, 4, 6, 8])
def test_sosfiltfilt_is_scipys_to_rounding(order):
    """To 5e-12 of the signal's scale, cut-offs down to 0.003 of Nyquist (poles next to the unit circle)."""
    rng = np.random.default_rng(10 + order)
    for _ in range(60):
        fs = float(rng.uniform(20.0, 1000.0))
        sos = signal.butter(order, float(10 ** rng.uniform(-2.5, np.log10(0.98))) * fs / 2, fs=fs, output="sos")
        n = int(rng.integers(4, 6000))
        x = _signal(rng, n)
        padlen = int(rng.integers(0, n))
        ours, theirs = sosfiltfilt(sos, x, padlen), signal.sosfiltfilt(sos, x, padlen=padlen)
        assert ours.shape == x.shape
        assert np.max(np.abs(ours - theirs)) <= 5e-12 * np.max(np.abs(x))


def test_sosfiltfilt_long_signal_in_pieces():
    """Longer than one matrix product's rows (``_ROWS`` blocks), as resampling an hour of 200 Hz gyro is."""
    rng = np.random.default_rng(3)
    x = _signal(rng, 3 * _ROWS * BLOCK + 17)
    sos = signal.butter(6, 20.0, fs=200.0, output="sos")
    assert np.max(np.abs(sosfiltfilt(sos, x, 60) - signal.sosfiltfilt(sos, x, padlen=60))) <= 5e-12 * np.max(np.abs(x))


@settings(max_examples=60, deadline=None)
@given(n=st.integers(4, 400), pad=st.floats(0.0, 0.999), wn=st.floats(0.01, 0.95), seed=st.integers(0, 2**32 - 1))
def test_sosfiltfilt_any_length_and_padding(n, pad, wn, seed):
    x = np.random.default_rng(seed).normal(size=n)
    sos = signal.butter(6, wn, output="sos")
    padlen = int(pad * (n - 1))
    # to 5e-12 of the signal's scale, the module's claim (as the long signal's test): an absolute 1e-12 failed at
    # rounding level on a 4-sample record at wn 0.012 (1.004e-12 on values of 3; 5.8e-13 of the scale)
    assert np.allclose(sosfiltfilt(sos, x, padlen), signal.sosfiltfilt(sos, x, padlen=padlen), rtol=0,
                       atol=5e-12 * np.max(np.abs(x)))


def test_sosfiltfilt_refuses_a_padding_it_cannot_make():
    sos = butter_sos(6, 10.0, 100.0)
    with pytest.raises(ValueError):
        sosfiltfilt(sos, np.ones(10), 10)


def _makima_cases() -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(400):
        n = int(rng.integers(2, 200))
        t = np.cumsum(rng.uniform(0.001, 1.0, size=n)) + 1e3 * rng.normal()
        v = [rng.normal(size=n), np.round(rng.normal(size=n)),  # steps and flats: the break-point rule
             np.repeat(rng.normal(size=n // 5 + 1), 5)[:n], 5 + 1e-8 * np.sin(t)][i % 4]
        out.append((t, v))
    return out


def test_makima_is_scipys_bit_for_bit():
    rng = np.random.default_rng(1)
    for t, v in _makima_cases():
        tq = np.concatenate([rng.uniform(t[0] - 1, t[-1] + 1, size=300), t, [np.nan]])
        ours = makima(t, v)(tq)
        theirs = interpolate.Akima1DInterpolator(t, v, method="makima", extrapolate=False)(tq)
        assert np.array_equal(ours, theirs, equal_nan=True)


def test_makima_refuses_what_scipy_refuses():
    for t, v in (([0.0, 1.0, 1.0], [0.0, 1.0, 2.0]), ([0.0], [1.0]), ([0.0, 1.0], [0.0, np.nan])):
        with pytest.raises(ValueError):
            interpolate.Akima1DInterpolator(t, v, method="makima")
        with pytest.raises(ValueError):
            makima(np.array(t), np.array(v))


def test_chi_square_without_scipy_stats():
    """fit_quality's whiteness p (chdtrc) and noise's median correction (gammaincinv) are chi2's, bit for bit."""
    rng = np.random.default_rng(2)
    for lags in range(1, 60):
        q = np.concatenate([rng.gamma(2.0, lags, size=100), [0.0, 1e-300, 1e5, np.nan, np.inf]])
        assert np.array_equal(special.chdtrc(2 * lags, q), stats.chi2.sf(q, 2 * lags), equal_nan=True)
    for dof in range(1, 80):
        assert 2.0 * special.gammaincinv(dof / 2, 0.5) == stats.chi2.median(dof)

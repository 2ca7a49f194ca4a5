"""Fourier transforms, maneuver spectra, frequency responses and input bands, against truth."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.fft
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from indicial.ingest.signals.spectra import (
    FrequencyResponse,
    ManeuverSpectra,
    auto_band,
    fourier_transform,
    frequency_response,
    maneuver_spectra,
)
from indicial.ingest.signals.windows import _WINDOWS, remove_trim, window_values
from scipy import signal

PROPS = settings(max_examples=100, deadline=None)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
records = st.integers(2, 64).flatmap(lambda n: arrays(np.float64, n, elements=finite))
intervals = st.floats(1e-3, 1.0)
grids = st.one_of(
    # equally spaced (the chirp z-transform path) ...
    st.tuples(st.floats(-5.0, 5.0), st.floats(0.01, 1.0), st.integers(2, 40)).map(
        lambda a: a[0] + a[1] * np.arange(a[2])),
    # ... and arbitrary (direct summation)
    arrays(np.float64, st.integers(1, 40), elements=st.floats(-20.0, 20.0)),
)


def close(a: np.ndarray, b: np.ndarray, scale: float) -> bool:
    return bool(np.max(np.abs(a - b), initial=0.0) <= 1e-9 * (1.0 + scale))


# ---- property tests of the transform -------------------------------------------------------


@PROPS
@given(records, records, finite, finite, intervals, grids, st.booleans())
def test_linearity(x: np.ndarray, y: np.ndarray, a: float, b: float, dt: float, f: np.ndarray, end: bool) -> None:
    n = min(x.size, y.size)
    x, y = x[:n], y[:n]
    lhs = fourier_transform(a * x + b * y, dt, f, end_correction=end)
    rhs = a * fourier_transform(x, dt, f, end_correction=end) + b * fourier_transform(y, dt, f, end_correction=end)
    assert close(lhs, rhs, (abs(a) + abs(b)) * n * dt * 10.0)


@PROPS
@given(records, intervals)
def test_parseval_on_the_fft_grid(x: np.ndarray, dt: float) -> None:
    n = x.size
    f = np.arange(n) / (n * dt)
    X = fourier_transform(x, dt, f, end_correction=False)
    assert np.sum(np.abs(X) ** 2) / (n * dt) == pytest.approx(np.sum(x**2) * dt, rel=1e-9, abs=1e-12)


@PROPS
@given(records, intervals, st.integers(1, 20), grids)
def test_time_shift_is_a_phase_ramp(x: np.ndarray, dt: float, m: int, f: np.ndarray) -> None:
    ramp = np.exp(-2j * np.pi * f * m * dt)
    shifted = np.concatenate([np.zeros(m), x])
    X = fourier_transform(x, dt, f, end_correction=False)
    assert close(fourier_transform(shifted, dt, f, end_correction=False), X * ramp, x.size * dt * 10.0)
    # The end-corrected transform integrates the interpolant, which a shift changes unless
    # the record is a transient from zero to zero (the case it is made for).
    z = np.concatenate([[0.0], x, [0.0]])
    shifted = np.concatenate([np.zeros(m), z])
    Z = fourier_transform(z, dt, f)
    assert close(fourier_transform(shifted, dt, f), Z * ramp, z.size * dt * 10.0)


@PROPS
@given(arrays(np.float64, st.tuples(st.integers(1, 3), st.integers(2, 64)), elements=finite), intervals)
def test_plain_transform_is_rfft_times_dt(x: np.ndarray, dt: float) -> None:
    f = scipy.fft.rfftfreq(x.shape[-1], dt)
    ref = scipy.fft.rfft(x, axis=-1) * dt
    scale = float(np.abs(x).sum()) * dt
    for method in ("auto", "direct"):
        assert close(fourier_transform(x, dt, f, end_correction=False, method=method), ref, scale)


def test_czt_agrees_with_direct_summation_on_long_records() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(2, 6000))
    f = np.linspace(0.05, 12.0, 600)
    czt = fourier_transform(x, 0.01, f, method="czt")
    direct = fourier_transform(x, 0.01, f, method="direct")
    assert np.max(np.abs(czt - direct)) < 1e-9 * np.max(np.abs(direct))


# ---- end corrections against analytic continuous transforms ---------------------------------

DT = 0.02
FREQ = np.linspace(0.05, 0.4 / DT, 200)  # up to 80 % of Nyquist
OMEGA = 2 * np.pi * FREQ


def test_triangle_pulse_is_exact_with_end_corrections() -> None:
    t = np.arange(0.0, 4.0, DT)
    c, h = 1.5, 0.5  # centre and half-width [s], knots on samples
    exact = h * np.sinc(FREQ * h) ** 2 * np.exp(-1j * OMEGA * c)
    x = np.clip(1 - np.abs(t - c) / h, 0.0, None)
    corrected = np.max(np.abs(fourier_transform(x, DT, FREQ) - exact))
    plain = np.max(np.abs(fourier_transform(x, DT, FREQ, end_correction=False) - exact))
    assert corrected < 1e-12 and plain > 1e-4  # plain: the exact value over W(theta)


def test_ramps_at_both_ends_are_exact_with_end_corrections() -> None:
    t = np.arange(0.0, 1.0 + DT / 2, DT)
    T = t[-1]
    a = -1j * OMEGA
    # x = 1 - t/T falling from the first sample, then x = t/T rising to the last
    falling = (np.exp(a * T) - 1 - a * T) / (a * a * T)  # int_0^T (1 - t/T) e^{at} dt
    rising = np.exp(a * T) / a - (np.exp(a * T) - 1) / (a * a * T)
    for x, exact in ((1 - t / T, falling), (t / T, rising)):
        assert np.max(np.abs(fourier_transform(x, DT, FREQ) - exact)) < 1e-12
        assert np.max(np.abs(fourier_transform(x, DT, FREQ, end_correction=False) - exact)) > 1e-3


def test_exponential_decay_matches_its_continuous_transform_far_better() -> None:
    lam = 2.0  # [1/s]
    t = np.arange(0.0, 5.0, DT)
    T = t[-1]
    exact = (1 - np.exp(-(lam + 1j * OMEGA) * T)) / (lam + 1j * OMEGA)
    x = np.exp(-lam * t)
    corrected = np.max(np.abs(fourier_transform(x, DT, FREQ) - exact))
    plain = np.max(np.abs(fourier_transform(x, DT, FREQ, end_correction=False) - exact))
    # plain: the rectangle rule's first-order error DT/2 * x(0); corrected: second order
    assert plain == pytest.approx(DT / 2, rel=0.2)
    assert corrected < plain / 50


def test_zero_frequency_is_the_trapezoid_rule() -> None:
    x = np.exp(-np.arange(50) * 0.1)
    X = fourier_transform(x, 0.1, [0.0, 1e-7])
    assert X[0].real == pytest.approx(np.trapezoid(x, dx=0.1), rel=1e-14)
    assert X[1] == pytest.approx(X[0], rel=1e-6)


def test_transform_argument_errors() -> None:
    with pytest.raises(ValueError, match="dt="):
        fourier_transform(np.ones(4), 0.0, [1.0])
    with pytest.raises(ValueError, match="two samples"):
        fourier_transform(np.ones(1), 0.1, [1.0])
    with pytest.raises(ValueError, match="equally spaced"):
        fourier_transform(np.ones(4), 0.1, [1.0, 2.0, 4.0], method="czt")


# ---- maneuver spectra -----------------------------------------------------------------------


def test_maneuver_spectra_remove_trim_and_index_by_name() -> None:
    t = np.arange(0.0, 6.0 + DT / 2, DT)
    tri = np.clip(1 - np.abs(t - 3.0) / 0.5, 0.0, None)
    f = np.linspace(0.1, 5.0, 50)
    sp = maneuver_spectra(t, {"de": -0.03 + 0.01 * tri, "q": 0.2 * tri}, f)
    assert isinstance(sp, ManeuverSpectra) and sp.names == ("de", "q") and sp.X.shape == (2, 50)
    assert sp.n_samples == t.size and sp.dt_s == pytest.approx(DT) and sp.duration_s == pytest.approx(6.0)
    exact = 0.5 * np.sinc(f * 0.5) ** 2 * np.exp(-2j * np.pi * f * 3.0)
    np.testing.assert_allclose(sp["de"], 0.01 * exact, atol=1e-12)  # the trim is gone
    np.testing.assert_allclose(sp["q"], 0.2 * exact, atol=1e-12)
    assert not sp.X.flags.writeable
    with pytest.raises(KeyError, match="channels: de, q"):
        sp["alpha"]
    tapered = maneuver_spectra(t, {"q": tri}, f, window="tukey")
    np.testing.assert_allclose(tapered["q"], exact, atol=1e-12)  # the taper is 1 mid-record
    with pytest.raises(ValueError, match="not a uniform"):
        maneuver_spectra(t**2, {"q": tri}, f)


# ---- frequency responses --------------------------------------------------------------------

FS = 100.0  # [Hz]
WN, ZETA = 2 * np.pi * 1.2, 0.35  # second-order system [rad/s], [-]


def second_order(f: np.ndarray) -> np.ndarray:
    s = 2j * np.pi * f
    return WN**2 / (s * s + 2 * ZETA * WN * s + WN**2)


@pytest.fixture(scope="module")
def driven() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """White noise through the continuous second-order system (exact for a linear input)."""
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 200.0, 1 / FS)
    u = rng.normal(size=t.size)
    _, y, _ = signal.lsim(signal.lti([WN**2], [1.0, 2 * ZETA * WN, WN**2]), u, t)
    return t, u, y


def test_matches_scipy_welch_on_the_fft_grid(driven: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, u, y = driven
    nper = 1000
    f, pxy = signal.csd(u, y, fs=FS, nperseg=nper)
    _, pxx = signal.welch(u, fs=FS, nperseg=nper)
    _, coh = signal.coherence(u, y, fs=FS, nperseg=nper)
    fr = frequency_response(t, u, {"q": y}, segment_s=nper / FS, freq_hz=f[1:])
    np.testing.assert_allclose(fr.H[0, 0], (pxy / pxx)[1:], rtol=1e-9)
    np.testing.assert_allclose(fr.coherence[0, 0], coh[1:], atol=1e-9)


def test_recovers_a_second_order_system(driven: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, u, y = driven
    fr = frequency_response(t, u, {"q": y, "twice": 2 * y}, segment_s=10.0)
    assert isinstance(fr, FrequencyResponse)
    assert fr.H.shape == (2, 1, fr.freq_hz.size) and fr.outputs == ("q", "twice") and fr.inputs == ("de",)
    band = fr.freq_hz <= 5.0
    truth = second_order(fr.freq_hz[band])
    est = fr.H[0, 0, band]
    # Tolerance: no noise, so what remains is the leakage of each 10 s segment (the response
    # to input from before it) and the sampling of a continuous system: 4 % and 3 deg.
    assert np.max(np.abs(np.abs(est) / np.abs(truth) - 1)) < 0.04
    assert np.max(np.abs(np.angle(est / truth, deg=True))) < 3.0
    np.testing.assert_allclose(fr.H[1], 2 * fr.H[0], rtol=1e-12)
    assert np.min(fr.coherence[:, 0, band]) > 0.97  # ~1 without noise
    assert np.all(fr.n_segments == 39) and np.all(fr.segment_s == 10.0)


def test_coherence_falls_with_output_noise_as_theory_predicts(
        driven: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, u, y = driven
    sigma_n = 0.5
    noisy = y + np.random.default_rng(8).normal(0.0, sigma_n, t.size)
    fr = frequency_response(t, u, {"q": noisy}, segment_s=10.0)
    f = fr.freq_hz
    signal_psd = np.abs(second_order(f)) ** 2  # S_uu = 1: unit white noise, same scaling as S_nn
    theory = signal_psd / (signal_psd + sigma_n**2)
    # The estimator's small-sample bias, (1 - g2)^2 / n_segments (Bendat & Piersol)
    expected = theory + (1 - theory) ** 2 / fr.n_segments
    est = fr.coherence[0, 0]
    # Tolerance: averaged over 1 Hz bands (10 bins of 39 segments) the estimate is within
    # 0.03 of theory, from 0.85 near DC down to 0.02 at 5 Hz.
    for lo in range(5):
        band = (f > max(lo, 0.1)) & (f <= lo + 1)
        assert np.mean(est[band]) == pytest.approx(np.mean(expected[band]), abs=0.03)
    good = est > 0.8
    # |H| error within 4 normalised random errors (plus leakage bias) where coherent
    err = np.abs(fr.H[0, 0, good] / second_order(f[good]) - 1)
    assert np.all(err < 4 * fr.random_error[0, 0, good] + 0.03)


def test_composite_uses_long_segments_for_low_frequencies(
        driven: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, u, y = driven
    noisy = y + np.random.default_rng(9).normal(0.0, 0.3, t.size)
    fr = frequency_response(t, u, {"q": noisy}, segment_s=(5.0, 40.0), freq_hz=np.arange(0.05, 5.0, 0.025))
    low = fr.freq_hz < 2.0 / 5.0
    assert np.all(fr.segment_s[low] == 40.0) and np.all(fr.n_segments[low] == 9)
    assert np.mean(fr.segment_s[~low] == 5.0) > 0.5  # more averages win where both resolve
    assert set(fr.n_segments[~low].tolist()) <= {9, 79}
    good = fr.coherence[0, 0] > 0.8
    err = np.abs(fr.H[0, 0, good] / second_order(fr.freq_hz[good]) - 1)
    assert np.all(err < 4 * fr.random_error[0, 0, good] + 0.03)


def test_frequency_response_argument_errors(driven: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    t, u, y = driven
    with pytest.raises(ValueError, match="segment_s=500"):
        frequency_response(t, u, {"q": y}, segment_s=500.0)
    with pytest.raises(ValueError, match=r"overlap=1\.0"):
        frequency_response(t, u, {"q": y}, segment_s=5.0, overlap=1.0)
    with pytest.raises(ValueError, match="Valid options are"):
        frequency_response(t, u, {"q": y}, segment_s=5.0, window="flattop")  # type: ignore[arg-type]


# ---- input bands ----------------------------------------------------------------------------

BAND_F = np.arange(0.02, 6.0, 0.02)


def test_band_of_a_doublet_ends_before_its_first_null() -> None:
    t = np.arange(0.0, 12.0, DT)
    w = 0.5  # pulse width [s]; the spectrum's first null is at 1/w = 2 Hz
    de = ((t >= 2) & (t < 2 + w)).astype(float) - ((t >= 2 + w) & (t < 2 + 2 * w))
    sp = maneuver_spectra(t, {"de": de}, BAND_F)
    lo, hi = auto_band(sp.freq_hz, sp["de"], duration_s=sp.duration_s)
    peak = BAND_F[np.argmax(np.abs(sp["de"]))]  # 0.37 / w
    assert 2.0 / sp.duration_s <= lo < peak < hi
    assert 0.7 / w < hi < 1.0 / w and lo < 0.4


@pytest.mark.parametrize("sweep", ["linear", "exponential"])
def test_band_of_a_chirp_is_its_sweep(sweep: str) -> None:
    f0, f1, T, fade = 0.3, 2.5, 30.0, 2.0
    t = np.arange(0.0, T + 6.0, DT)
    tc = t - 3.0
    if sweep == "linear":
        phase = 2 * np.pi * (f0 * tc + 0.5 * (f1 - f0) / T * tc**2)
    else:
        k = f1 / f0
        phase = 2 * np.pi * f0 * T / np.log(k) * (k ** (tc / T) - 1)
    envelope = np.clip(np.minimum(tc, T - tc) / fade, 0.0, 1.0)  # ArduPilot-style fades
    sp = maneuver_spectra(t, {"de": envelope * np.sin(phase)}, BAND_F)
    lo, hi = auto_band(sp.freq_hz, sp["de"], duration_s=sp.duration_s)
    # Tolerance: the faded ends of the sweep weaken its edges by a few tenths of a hertz
    assert lo == pytest.approx(f0, abs=0.1) and hi == pytest.approx(f1, abs=0.25)


def test_band_is_limited_by_coherence_and_bridges_multisine_lines() -> None:
    power = np.zeros_like(BAND_F)
    lines = np.arange(5, 150, 2)  # every other bin excited, like a sparse multisine
    power[lines] = 1.0
    lo, hi = auto_band(BAND_F, power)
    assert (lo, hi) == (BAND_F[5], BAND_F[149])
    coherence = np.where(BAND_F < 2.0, 0.95, 0.3)
    lo, hi = auto_band(BAND_F, power, coherence=coherence[None, None, :])
    assert lo == BAND_F[5] and hi < 2.0 and hi > 1.9
    with pytest.raises(ValueError, match="no frequency"):
        auto_band(BAND_F, power, coherence=np.zeros_like(BAND_F))


# ---- trim removal and windows (ingest.signals.windows) ------------------------------------------------


def test_remove_trim_makes_a_transient_from_zero_to_zero() -> None:
    t = np.arange(0.0, 10.0, DT)
    pulse = np.clip(1 - np.abs(t - 5.0) / 1.0, 0.0, None)
    x = np.stack([0.3 + 0.02 * t + pulse, -2.0 + pulse])  # trim with and without a drift
    out = remove_trim(x, t)
    np.testing.assert_allclose(out, np.stack([pulse, pulse]), atol=1e-12)
    assert np.allclose(remove_trim(x, t, mode="mean").mean(axis=-1), 0.0)
    ramp = 1.0 + 0.5 * t
    np.testing.assert_allclose(remove_trim(ramp, t, mode="linear"), 0.0, atol=1e-12)
    np.testing.assert_allclose(remove_trim(ramp, t, mode="endpoints"), 0.0, atol=1e-12)
    assert x[0, 0] == pytest.approx(0.3)  # the input is not modified
    with pytest.raises(ValueError, match="Valid options are endpoints, mean, linear"):
        remove_trim(x, t, mode="median")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="last axis must match"):
        remove_trim(x, t[:-1])


def test_window_table() -> None:
    assert set(_WINDOWS) == {"rectangular", "hann", "tukey"}
    for name in _WINDOWS:
        w = window_values(name, 64)  # type: ignore[arg-type]
        assert w.shape == (64,) and np.max(w) <= 1.0 and w[32] == pytest.approx(1.0, abs=2e-3)
    np.testing.assert_allclose(window_values("hann", 16, sym=False), signal.get_window("hann", 16))
    assert window_values("tukey", 101)[[0, 50, 100]].tolist() == [0.0, 1.0, 0.0]
    with pytest.raises(ValueError, match="Valid options are rectangular, hann, tukey"):
        window_values("hamming", 8)  # type: ignore[arg-type]

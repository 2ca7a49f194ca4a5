r"""Finite Fourier transforms of maneuver records, and frequency responses from them.

Conventions
-----------
Time is on the last axis of every signal array, frequency on the last axis of every
spectrum; frequencies are in Hz (``freq_hz``). A record of ``n`` samples ``x_k`` spaced
``dt`` is placed at ``t_k = k dt``: its first sample is the phase reference. Frequency-
response arrays are ordered (output, input, frequency).

The finite Fourier transform itself, with its end corrections, is in ``fourier.py``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Final, NamedTuple

import numpy as np
import numpy.typing as npt

from .fourier import Complex, Float1D, fourier_transform
from .runs import true_runs
from .windows import TrimMode, WindowName, remove_trim, window_values


def _frozen(a: npt.ArrayLike, dtype: type) -> npt.NDArray[Any]:
    arr: npt.NDArray[Any] = np.array(a, dtype=dtype)  # a copy, so the caller's array stays theirs
    arr.setflags(write=False)
    return arr


def _uniform_dt(time_s: npt.ArrayLike) -> tuple[Float1D, float]:
    """The time vector and its sample interval; ValueError unless it is uniform."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"time_s must be one-dimensional with at least two samples, got shape {t.shape}")
    dt = float(t[-1] - t[0]) / (t.size - 1)
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("time_s is not a uniform increasing grid; resample the channels first "
                         "(ingest.signals.resample)")
    return t, dt


@dataclass(frozen=True, kw_only=True)
class ManeuverSpectra:
    """Finite Fourier transforms of the channels of one maneuver.

    Parameters
    ----------
    freq_hz : (n_freq,) array
        Frequencies [Hz].
    X : (n_channels, n_freq) complex array
        End-corrected finite Fourier transform of each channel, less its trim, in the
        channel's unit times seconds; phase referred to the first sample.
    names : tuple of str
        Channel of each row of ``X``.
    duration_s : float
        Record length ``(n_samples - 1) * dt_s`` [s]; ``1 / duration_s`` is the resolution.
    dt_s : float
        Sample interval [s].
    n_samples : int
        Samples in the record.
    """

    freq_hz: Float1D
    X: Complex
    names: tuple[str, ...]
    duration_s: float
    dt_s: float
    n_samples: int

    def __repr__(self) -> str:
        f = self.freq_hz
        band = f"{f.min():.3g}-{f.max():.3g} Hz" if f.size else "no frequencies"
        return (f"ManeuverSpectra({', '.join(self.names)}; {f.size} frequencies {band}, "
                f"record {self.duration_s:.2f} s at {1 / self.dt_s:g} Hz)")

    def __post_init__(self) -> None:
        f = _frozen(self.freq_hz, np.float64)
        x = _frozen(self.X, np.complex128)
        names = tuple(self.names)
        if f.ndim != 1 or x.shape != (len(names), f.size):
            raise ValueError(f"X has shape {x.shape}; expected (len(names), n_freq) = {(len(names), f.size)}")
        if len(set(names)) != len(names):
            raise ValueError(f"channel names repeat: {names}")
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "X", x)
        object.__setattr__(self, "names", names)

    def __getitem__(self, name: str) -> Complex:
        """The transform of channel ``name``, shape (n_freq,)."""
        try:
            row: Complex = self.X[self.names.index(name)]
        except ValueError:
            raise KeyError(f"no channel {name!r}; channels: {', '.join(self.names)}") from None
        return row


def maneuver_spectra(time_s: npt.ArrayLike, values: Mapping[str, npt.ArrayLike], freq_hz: npt.ArrayLike, *,
                     detrend: TrimMode | None = "endpoints", window: WindowName | None = None,
                     trim_end_s: float = 0.5) -> ManeuverSpectra:
    """Transform every channel of a maneuver record onto one frequency grid.

    Parameters
    ----------
    time_s : (n,) array
        Uniform time grid of the record [s] (``ingest.signals.resample``).
    values : mapping of str to (n,) arrays
        Channels in SI units.
    freq_hz : (n_freq,) array
        Frequencies [Hz]; equally spaced grids are fastest.
    detrend : {"endpoints", "mean", "linear"} or None
        Trim removal before the transform (``ingest.signals.windows.remove_trim``); None keeps the
        record as it is.
    window : {"rectangular", "hann", "tukey"} or None
        Taper applied after trim removal; None (the default) applies none, since a record
        from trim to trim is already a transient and a taper would weight its ends down.
    trim_end_s : float
        Length of each end that the ``"endpoints"`` trim removal averages [s]; default 0.5.

    Returns
    -------
    ManeuverSpectra
    """
    t, dt = _uniform_dt(time_s)
    names = tuple(values)
    if not names:
        raise ValueError("no channels to transform")
    shapes = {k: np.shape(values[k]) for k in names}
    if any(shape != t.shape for shape in shapes.values()):
        raise ValueError(f"every channel must have the shape of time_s {t.shape}; got {shapes}")
    x = np.stack([np.asarray(values[k], dtype=np.float64) for k in names])
    if detrend is not None:
        x = remove_trim(x, t, mode=detrend, end_s=trim_end_s)
    if window is not None:
        x = x * window_values(window, t.size, sym=True)
    X = fourier_transform(x, dt, freq_hz, end_correction=True)
    return ManeuverSpectra(freq_hz=np.atleast_1d(np.asarray(freq_hz, dtype=np.float64)), X=X, names=names,
                           duration_s=(t.size - 1) * dt, dt_s=dt, n_samples=int(t.size))


@dataclass(frozen=True, kw_only=True)
class FrequencyResponse:
    r"""A frequency response estimated from spectra, with its coherence.

    ``H[i, j, k]`` is output ``i`` over input ``j`` at ``freq_hz[k]`` (axis order output,
    input, frequency), estimated as :math:`H_1 = \hat G_{uy} / \hat G_{uu}`; the ordinary
    coherence is :math:`\gamma^2 = |\hat G_{uy}|^2 / (\hat G_{uu} \hat G_{yy})`.

    Parameters
    ----------
    freq_hz : (n_freq,) array
        Frequencies [Hz].
    H : (n_outputs, n_inputs, n_freq) complex array
        Frequency response [output unit / input unit].
    coherence : (n_outputs, n_inputs, n_freq) array or None
        Ordinary coherence [-], in [0, 1]; None for a response that was not estimated from
        data (computed from a model, or tabulated), which the estimators then weight evenly.
    outputs, inputs : tuple of str
        Channel names along the first two axes.
    n_segments : (n_freq,) int array
        Number of segments averaged at each frequency (it varies across the band of a
        composite estimate). An int is broadcast; default 1.
    segment_s : (n_freq,) array
        Segment length used at each frequency [s]. A float is broadcast; default NaN (not
        estimated from segments).

    This is the one frequency-response type of the project: ``model``'s estimators fit it
    directly (``model.measurements.FrequencyResponseLike`` states the part they read).
    """

    freq_hz: Float1D
    H: Complex
    coherence: Float1D | None = None
    outputs: tuple[str, ...]
    inputs: tuple[str, ...] = ("de",)
    n_segments: npt.NDArray[np.int64] | int = 1
    segment_s: Float1D | float = float("nan")

    def __repr__(self) -> str:
        f = self.freq_hz
        band = f"{f.min():.3g}-{f.max():.3g} Hz" if f.size else "no frequencies"
        coh = "no coherence" if self.coherence is None else f"coherence {np.median(self.coherence):.2f} median"
        return (f"FrequencyResponse({', '.join(self.outputs)} / {', '.join(self.inputs)}; "
                f"{f.size} frequencies {band}, {coh})")

    def __post_init__(self) -> None:
        f = _frozen(self.freq_hz, np.float64)
        h = _frozen(self.H, np.complex128)
        shape = (len(self.outputs), len(self.inputs), f.size)
        c = None if self.coherence is None else _frozen(self.coherence, np.float64)
        if h.shape != shape or (c is not None and c.shape != shape):
            got = "none" if c is None else c.shape
            raise ValueError(f"H {h.shape} and coherence {got} must both be (output, input, frequency) = {shape}")
        if c is not None and np.any((c < 0) | (c > 1)):
            raise ValueError("coherence must lie in [0, 1]")
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "H", h)
        object.__setattr__(self, "coherence", c)
        object.__setattr__(self, "outputs", tuple(self.outputs))
        object.__setattr__(self, "inputs", tuple(self.inputs))
        object.__setattr__(self, "n_segments", _frozen(np.broadcast_to(self.n_segments, f.shape), np.int64))
        object.__setattr__(self, "segment_s", _frozen(np.broadcast_to(self.segment_s, f.shape), np.float64))

    @cached_property
    def random_error(self) -> Float1D:
        r"""Normalised random error of :math:`|H|`, shape like ``H`` [-].

        :math:`\varepsilon_r = \sqrt{1-\gamma^2} / (|\gamma| \sqrt{2 n_d})` (Bendat & Piersol),
        infinite where the coherence is zero.
        """
        if self.coherence is None:
            raise ValueError("this frequency response has no coherence (it was not estimated from data)")
        g2 = self.coherence
        with np.errstate(divide="ignore"):
            err = np.sqrt(1.0 - g2) / np.sqrt(g2 * 2.0 * self.n_segments)
        err.setflags(write=False)
        return err


class _Welch(NamedTuple):
    """Averaged auto- and cross-spectra of one segment length (unscaled)."""

    guu: Float1D  # (n_freq,)
    gyy: Float1D  # (n_outputs, n_freq)
    guy: Complex  # (n_outputs, n_freq)
    n_segments: int
    segment_s: float


def _segments(x: Float1D, nseg: int, step: int) -> Float1D:
    """Overlapping segments along the last axis, each less its mean: (..., n_seg, nseg)."""
    segs = np.lib.stride_tricks.sliding_window_view(x, nseg, axis=-1)[..., ::step, :]
    out: Float1D = segs - segs.mean(axis=-1, keepdims=True)
    return out


def _segment_length(segment_s: float, dt: float, n: int) -> int:
    """Samples per segment; ValueError when it does not fit the record."""
    nseg = round(segment_s / dt)
    if nseg < 4 or nseg > n:
        raise ValueError(f"{segment_s=} s gives {nseg} samples per segment; the record has {n} "
                         f"samples ({(n - 1) * dt:.2f} s) and a segment needs at least 4")
    return nseg


def _welch(u: Float1D, y: Float1D, dt: float, segment_s: float, overlap: float, window: WindowName,
           freq: Float1D) -> _Welch:
    """Welch averages of one segment length at the frequencies ``freq``."""
    nseg = _segment_length(segment_s, dt, u.size)
    step = max(1, nseg - round(overlap * nseg))
    w = window_values(window, nseg, sym=False)  # periodic, as scipy.signal.welch
    U = fourier_transform(_segments(u, nseg, step) * w, dt, freq, end_correction=False)  # (K, m)
    Y = fourier_transform(_segments(y, nseg, step) * w, dt, freq, end_correction=False)  # (n_out, K, m)
    return _Welch(guu=np.mean(np.abs(U) ** 2, axis=0), gyy=np.mean(np.abs(Y) ** 2, axis=-2),
                  guy=np.mean(np.conj(U) * Y, axis=-2), n_segments=int(U.shape[0]), segment_s=nseg * dt)


def _coherence(e: _Welch) -> Float1D:
    """Ordinary coherence (n_outputs, n_freq), zero where either spectrum vanishes."""
    denom = e.guu * e.gyy
    safe = np.where(denom > 0, denom, 1.0)
    return np.where(denom > 0, np.clip(np.abs(e.guy) ** 2 / safe, 0.0, 1.0), 0.0)


def _pick(estimates: Sequence[_Welch], freq: Float1D) -> npt.NDArray[np.intp]:
    """Index of the segment length used at each frequency of a composite estimate.

    A segment of length T resolves frequencies above 2/T (the half-width of the Hann main
    lobe); among those that resolve a frequency, the one with the smallest random error
    (averaged over outputs) wins. The longest segment is always admissible. The error uses
    the coherence less its small-sample bias, (n g2 - 1) / (n - 1), because the raw
    estimate tends to 1 as the number of segments n falls and would favour long segments.
    """
    errors = []
    for i, e in enumerate(estimates):
        n = e.n_segments
        g2 = np.clip((n * _coherence(e) - 1.0) / (n - 1.0), 0.0, 1.0) if n > 1 else np.zeros_like(e.gyy)
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.mean((1.0 - g2) / (2.0 * n * g2), axis=0)
        err = np.nan_to_num(err, nan=1e300, posinf=1e300)  # incoherent, yet better than unresolved
        resolvable = (freq >= 2.0 / e.segment_s) | (i == 0)
        errors.append(np.where(resolvable, err, np.inf))
    return np.asarray(np.argmin(np.array(errors), axis=0))


def _default_freq(segment_s: float, dt: float) -> Float1D:
    """The FFT grid of the longest segment without its DC bin [Hz]."""
    nseg = round(segment_s / dt)
    return np.arange(1, nseg // 2 + 1) / (nseg * dt)


def frequency_response(time_s: npt.ArrayLike, u: npt.ArrayLike, y: Mapping[str, npt.ArrayLike], *,
                       segment_s: float | Sequence[float], overlap: float = 0.5, window: WindowName = "hann",
                       freq_hz: npt.ArrayLike | None = None, input_name: str = "de") -> FrequencyResponse:
    r"""Welch-averaged :math:`H_1` frequency response and coherence of outputs to one input.

    The record is cut into segments of ``segment_s`` overlapping by ``overlap``; each is
    made zero-mean and windowed, transformed at ``freq_hz``, and the auto- and cross-
    spectra are averaged over segments. Several segment lengths make a composite estimate
    in the manner of CIFER: at each frequency the segment length is used that resolves it
    (f >= 2/T) with the smallest random error, so long segments serve low frequencies and
    short ones, with more averages, the rest.

    Parameters
    ----------
    time_s : (n,) array
        Uniform time grid [s].
    u : (n,) array
        Input, e.g. elevator deflection [rad].
    y : mapping of str to (n,) arrays
        Outputs in SI units.
    segment_s : float or sequence of float
        Segment length(s) [s]; each must fit the record.
    overlap : float
        Fraction of a segment shared with the next, in [0, 1).
    window : {"hann", "rectangular", "tukey"}
        Segment window (periodic form).
    freq_hz : (n_freq,) array, optional
        Frequencies [Hz]; default the FFT grid of the longest segment without DC.
    input_name : str
        Name of the input channel, for ``FrequencyResponse.inputs``.

    Returns
    -------
    FrequencyResponse
        ``H`` and ``coherence`` of shape (n_outputs, 1, n_freq).
    """
    t, dt = _uniform_dt(time_s)
    ua = np.asarray(u, dtype=np.float64)
    outputs = tuple(y)
    ya = np.stack([np.asarray(y[k], dtype=np.float64) for k in outputs]) if outputs else np.empty((0, t.size))
    if not outputs or ua.shape != t.shape or ya.shape[1:] != t.shape:
        raise ValueError(f"need at least one output, and u and every output of shape {t.shape}")
    if not 0.0 <= overlap < 1.0:
        raise ValueError(f"{overlap=} must lie in [0, 1)")
    lengths = sorted(np.atleast_1d(np.asarray(segment_s, dtype=np.float64)).tolist(), reverse=True)
    freq = _default_freq(lengths[0], dt) if freq_hz is None else np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
    estimates = [_welch(ua, ya, dt, length, overlap, window, freq) for length in lengths]
    best = _pick(estimates, freq)
    cols = np.arange(freq.size)
    guu = np.array([e.guu for e in estimates])[best, cols]
    guy = np.array([e.guy for e in estimates])[best, :, cols].T  # (n_out, n_freq)
    coh = np.array([_coherence(e) for e in estimates])[best, :, cols].T
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(guu > 0, guy / np.where(guu > 0, guu, 1.0), np.nan)
    return FrequencyResponse(freq_hz=freq, H=h[:, None, :], coherence=coh[:, None, :], outputs=outputs,
                             inputs=(input_name,), n_segments=np.array([e.n_segments for e in estimates])[best],
                             segment_s=np.array([e.segment_s for e in estimates])[best])


#: auto_band defaults: power floor relative to the input's peak [-], coherence floor [-].
BAND_MIN_POWER_FRACTION: Final = 0.05
BAND_MIN_COHERENCE: Final = 0.6


def _bridge(runs: list[tuple[int, int]], f: Float1D, max_gap_hz: float) -> list[tuple[int, int]]:
    """Join runs whose gap in frequency is at most ``max_gap_hz``."""
    joined = [runs[0]]
    for first, last in runs[1:]:
        if f[first] - f[joined[-1][1]] <= max_gap_hz * (1 + 1e-9):
            joined[-1] = (joined[-1][0], last)
        else:
            joined.append((first, last))
    return joined


def auto_band(freq_hz: npt.ArrayLike, input_spectrum: npt.ArrayLike, *, coherence: npt.ArrayLike | None = None,
              min_power_fraction: float = BAND_MIN_POWER_FRACTION, min_coherence: float = BAND_MIN_COHERENCE,
              duration_s: float | None = None, min_cycles: float = 2.0,
              bridge_cells: float = 2.0) -> tuple[float, float]:
    """The frequency band in which a maneuver's input excites the aircraft.

    A frequency is usable when the input power there is at least ``min_power_fraction`` of
    its peak, when it lies at or above ``2 / duration_s`` (two resolution cells: below it a
    finite record says little), and, when ``coherence`` is given, when the coherence is at
    least ``min_coherence``. The band is the contiguous stretch of usable frequencies with
    the most input power; dips narrower than two resolution cells (``2 / duration_s``, or
    two grid steps when the duration is not given) are bridged, since they are the gaps
    between the lines of a multisine rather than nulls of the input. A doublet's band thus
    ends short of its first spectral null, a chirp's at about its start and stop frequency.

    Parameters
    ----------
    freq_hz : (n_freq,) array
        Frequencies [Hz], increasing.
    input_spectrum : (n_freq,) array
        The input's Fourier transform (complex; its squared magnitude is used) or its
        auto-spectrum (real, non-negative, used as it is).
    coherence : (..., n_freq) array, optional
        Coherence [-]; with several outputs every one must reach ``min_coherence``.
    min_power_fraction : float
        Power floor relative to the peak [-]; default 0.05 (5 %, a magnitude of 22 %).
    min_coherence : float
        Coherence floor [-]; default 0.6.
    duration_s : float, optional
        Record length [s], for the 2/T floor and the bridging width.
    min_cycles : float
        The floor in cycles per record [-]: usable frequencies lie at or above
        ``min_cycles / duration_s``; default 2.
    bridge_cells : float
        Width of the dips bridged, in resolution cells ``1 / duration_s`` (or grid steps
        when the duration is not given) [-]; default 2.

    Returns
    -------
    (f_low, f_high) : tuple of float
        Band edges [Hz], both on the grid.
    """
    f = np.asarray(freq_hz, dtype=np.float64)
    s = np.asarray(input_spectrum)
    if f.ndim != 1 or s.shape != f.shape or f.size < 2 or np.any(np.diff(f) <= 0):
        raise ValueError(f"freq_hz must be increasing and input_spectrum match it; got {f.shape} and {s.shape}")
    if not 0 < min_power_fraction < 1:
        raise ValueError(f"{min_power_fraction=} must lie in (0, 1)")
    power = np.abs(s) ** 2 if np.iscomplexobj(s) else s.astype(np.float64)
    if np.any(power < 0) or not np.max(power) > 0:
        raise ValueError("input_spectrum must be a transform or a non-negative, non-zero auto-spectrum")
    resolvable = f >= min_cycles / duration_s if duration_s is not None else np.ones(f.size, bool)
    # The peak is taken where the record resolves frequencies: an unequal doublet's net area
    # puts its largest power near zero frequency, which says nothing about the band.
    peak = np.max(power[resolvable]) if resolvable.any() else np.max(power)
    usable = (power >= min_power_fraction * peak) & resolvable
    if coherence is not None:
        coh = np.asarray(coherence, dtype=np.float64).reshape(-1, f.size)
        usable &= np.all(coh >= min_coherence, axis=0)
    if not usable.any():
        raise ValueError(f"no frequency has {min_power_fraction:.0%} of the peak input power"
                         + (f" and coherence >= {min_coherence}" if coherence is not None else ""))
    bridge = bridge_cells / duration_s if duration_s is not None else bridge_cells * float(np.median(np.diff(f)))
    runs = _bridge(true_runs(usable), f, bridge)
    first, last = max(runs, key=lambda r: float(np.sum(power[r[0]:r[1] + 1] * usable[r[0]:r[1] + 1])))
    return float(f[first]), float(f[last])

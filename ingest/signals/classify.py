"""Classifying an elevator input: doublet, 3-2-1-1, chirp, multisine or other.

The input is ``de - trim``. Its type is decided in three steps (``classify_input``):

1. **Pulses.** Excursions beyond a quarter of the peak are pulses (lobes). Two or four alternating
   pulses of the right widths are a doublet or a 3-2-1-1.
2. **Lines.** A multisine of one or more whole periods has its power on harmonics of a base
   frequency: over a window of exactly its length, the discrete Fourier transform is nonzero only on
   its lines, which a designed multisine gives equal amplitudes (a Schroeder-phased one a flat
   spectrum, as does one of random phases), and a multisine of several periods leaves every other
   bin (or more) empty. The window is searched for near the input's ends (within
   ``WINDOW_OUTSIDE_S`` of its outer pulses, in the trim given around it). Repeated periods are
   also found by autocorrelation, which holds where the input is faded in and out. A single
   period faded in and out, or cut short, is no whole period: it is typed by step 3.
3. **Sweep.** A chirp's instantaneous frequency (from the spacing of its half cycles) trends
   monotonically, up or down, linear or exponential. A one-period Schroeder multisine also
   sweeps its band (its phases are a discrete chirp's); step 2 comes first and tells it by its lines.

Anything else (one frequency, a random pilot input) is "other".
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from .runs import true_runs

Float1D = npt.NDArray[np.float64]
InputKind = Literal["doublet", "3211", "chirp", "multisine", "other"]

#: classify_input: pulse threshold as a fraction of the input's peak |de - trim| [-].
PULSE_LEVEL: Final = 0.25
#: classify_input: a pulse's width is measured at this fraction of its own level [-].
WIDTH_LEVEL: Final = 0.5
#: classify_input: largest width ratio of the two pulses of a doublet [-].
DOUBLET_WIDTH_RATIO: Final = 1.6
#: classify_input: nominal 3-2-1-1 widths and the relative tolerance on each [-].
RATIOS_3211: Final = (3.0, 2.0, 1.0, 1.0)
TOLERANCE_3211: Final = 0.35
#: classify_input: fewest lobes (half cycles) of a chirp or a multisine.
MIN_HALF_CYCLES: Final = 6
#: classify_input: a chirp's half-cycle durations trend (|Spearman rho| at least this) ...
CHIRP_MIN_TREND: Final = 0.8
#: ... over at least this ratio from longest to shortest [-].
CHIRP_MIN_SPAN: Final = 1.5
#: Spectra are taken at about this rate [Hz] (block means of the grid): inputs lie below 5 Hz.
SPECTRUM_RATE_HZ: Final = 20.0
#: A spectral line holds at least this fraction of the strongest line's power [-].
LINE_LEVEL: Final = 0.1
#: Fewest lines of a multisine.
MIN_LINES: Final = 3
#: Over its whole periods a multisine has at least this fraction of its power (up to 1.25 times its
#: top line) on its lines, and either equal line amplitudes (coefficient of variation at most
#: ``FLAT_LINES_CV``) or sparse lines (at most ``SPARSE_FILL`` of the bins between its first and last
#: line), with at least ``SPARSE_CONCENTRATION`` on them. A chirp's spectrum, continuous, has
#: Fresnel ripple (CV 0.2 to 0.35) and leaks past its band edges.
FLAT_CONCENTRATION: Final = 0.995
FLAT_LINES_CV: Final = 0.12
SPARSE_CONCENTRATION: Final = 0.99
SPARSE_FILL: Final = 0.7
#: The window of whole periods is looked for from this long before the input's first pulse to
#: ``WINDOW_INSIDE_S`` after it (and alike at the end) [s]: a period may start below the pulse level.
WINDOW_OUTSIDE_S: Final = 1.0
WINDOW_INSIDE_S: Final = 0.3
#: The input's pulses span at least this fraction of that window (a short pulse in a window of
#: trim has a smooth spectrum, flat at low frequency, that is no line spectrum) [-].
MIN_FILLED: Final = 0.75
#: Repeated periods: autocorrelation at least this at a lag of 1/1.7 to 1/6.5 of the input [-].
PERIODIC_MIN_CORR: Final = 0.8
MAX_PERIODS: Final = 6.5
MIN_PERIODS: Final = 1.7


def _lobes(x: Float1D, threshold: float) -> list[tuple[int, int, int]]:
    """(sign, first, last) of each excursion beyond +-threshold, noise flicker merged.

    Neighbouring excursions of one sign are one lobe when the dip between them is shorter
    than half the narrower of them (or three samples): a pilot's wobble, not a new pulse.
    """
    lobes: list[tuple[int, int, int]] = []
    for sign in (1, -1):
        lobes += [(sign, a, b) for a, b in true_runs(sign * x > threshold)]
    lobes.sort(key=lambda lobe: lobe[1])
    merged: list[tuple[int, int, int]] = []
    for sign, a, b in lobes:
        if merged and merged[-1][0] == sign:
            _, pa, pb = merged[-1]
            if a - pb - 1 <= max(3, 0.5 * min(pb - pa + 1, b - a + 1)):
                merged[-1] = (sign, pa, b)
                continue
        merged.append((sign, a, b))
    return [lobe for lobe in merged if lobe[2] - lobe[1] >= 2]  # isolated 1-2 sample spikes go


def _width(x: Float1D, lobe: tuple[int, int, int], dt: float) -> float:
    """Width of a pulse at ``WIDTH_LEVEL`` of its own level (its 95th percentile) [s]."""
    sign, a, b = lobe
    part = sign * x[a:b + 1]
    return float(np.count_nonzero(part >= WIDTH_LEVEL * np.percentile(part, 95))) * dt


def _alternate(lobes: Sequence[tuple[int, int, int]]) -> bool:
    return all(p[0] != q[0] for p, q in itertools.pairwise(lobes))


def _pulse_kind(widths: Sequence[float]) -> InputKind:
    """doublet, 3211 or other, from the widths of alternating pulses."""
    w = np.asarray(widths)
    if w.size == 2 and w.max() <= DOUBLET_WIDTH_RATIO * w.min():
        return "doublet"
    if w.size == 4:
        unit = w.sum() / sum(RATIOS_3211)
        if np.all(np.abs(w / unit / np.asarray(RATIOS_3211) - 1.0) <= TOLERANCE_3211):
            return "3211"
    return "other"


def _ranks(x: Float1D) -> Float1D:
    """Ranks from 1, ties given their average rank (``scipy.stats.rankdata``'s default, exactly)."""
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    new = np.r_[True, xs[1:] != xs[:-1]]
    dense = np.cumsum(new)[np.argsort(order, kind="mergesort")]
    edges = np.r_[np.nonzero(new)[0], new.size]
    return 0.5 * (edges[dense] + edges[dense - 1] + 1)


def spearman_rho(a: Float1D, b: Float1D) -> float:
    """Spearman's rank correlation of two finite, non-constant series: ``scipy.stats.spearmanr``'s
    statistic computed as it computes it (Pearson's r of the ranks by ``np.corrcoef``), without
    importing scipy.stats (0.5 s of every command's start-up, for this one number)."""
    r = np.asarray(np.corrcoef(np.column_stack((_ranks(a), _ranks(b))), rowvar=False))
    return float(r[1, 0])


def _sweeps(lobes: Sequence[tuple[int, int, int]], dt: float) -> bool:
    """Whether the half-cycle durations (the instantaneous frequency) trend monotonically."""
    centres = np.array([(a + b) / 2.0 for _, a, b in lobes]) * dt
    half = np.diff(centres)
    if half.size < MIN_HALF_CYCLES - 1 or not np.ptp(half) > 0:
        return False
    rho = spearman_rho(np.arange(half.size, dtype=np.float64), half)
    return abs(rho) >= CHIRP_MIN_TREND and half.max() >= CHIRP_MIN_SPAN * half.min()


def _decimated(x: Float1D, dt: float) -> tuple[Float1D, float]:
    """``x`` as block means at about ``SPECTRUM_RATE_HZ`` (never faster than it was) and its step."""
    q = max(1, int(1.0 / (dt * SPECTRUM_RATE_HZ)))
    n = x.size // q
    return x[:n * q].reshape(n, q).mean(axis=1), dt * q


class _Lines:
    """Line statistics of the rows of ``p`` (power spectra without DC): concentration, count, fill, CV."""

    def __init__(self, p: npt.NDArray[np.float64]) -> None:
        lines = p >= LINE_LEVEL * p.max(axis=1, keepdims=True)
        k = np.arange(p.shape[1])
        top = np.max(np.where(lines, k, 0), axis=1)
        bottom = np.min(np.where(lines, k, p.shape[1]), axis=1)
        band = k <= np.ceil(1.25 * (top + 1))[:, None] + 1  # noise above the lines is left out
        total = np.sum(np.where(band, p, 0.0), axis=1)
        self.concentration = np.sum(np.where(lines, p, 0.0), axis=1) / np.where(total > 0, total, 1.0)
        self.count = lines.sum(axis=1)
        self.fill = self.count / (top - bottom + 1)
        amp = np.sqrt(p)
        mean = np.sum(np.where(lines, amp, 0.0), axis=1) / self.count
        var = np.sum(np.where(lines, (amp - mean[:, None]) ** 2, 0.0), axis=1) / self.count
        self.cv = np.sqrt(var) / mean


def _concentration(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """``_Lines(p).concentration``, lean: it is evaluated for every window tried."""
    lines = p >= LINE_LEVEL * p.max(axis=1, keepdims=True)
    top = p.shape[1] - 1 - np.argmax(lines[:, ::-1], axis=1)
    edge = np.minimum(p.shape[1] - 1, np.ceil(1.25 * (top + 1)).astype(int) + 1)  # as _Lines' band
    total = np.cumsum(p, axis=1)[np.arange(p.shape[0]), edge]
    return np.sum(p * lines, axis=1) / np.where(total > 0, total, 1.0)


def _spectra(x: Float1D, starts: npt.NDArray[np.intp], length: int) -> npt.NDArray[np.float64]:
    """Power spectra (DC dropped) of the windows of ``x`` of ``length`` from each of ``starts``."""
    rows = x[starts[:, None] + np.arange(length)]  # sliding_window_view(x, length)[starts]: 15 us less a call
    return np.abs(np.fft.rfft(rows, axis=1)[:, 1:]) ** 2


def _best_window(x: Float1D, i0: int, i1: int, dt: float) -> tuple[_Lines, int, int] | None:
    """The window near [i0, i1] whose spectrum is most concentrated on lines: (stats, start, length).

    The concentration is sharp in the window's length (a sample off leaks the top lines) and blunt in
    its start (trim either side of the input): every length is tried, starts every 0.2 s, then every
    sample about the best.
    """
    out, inside = round(WINDOW_OUTSIDE_S / dt), round(WINDOW_INSIDE_S / dt)
    s_lo, s_hi = max(0, i0 - out), i0 + inside
    e_lo, e_hi = i1 + 1 - inside, min(x.size, i1 + 1 + out)  # window ends (exclusive)
    best: tuple[float, int, int] | None = None

    def search(starts: npt.NDArray[np.intp], lengths: range) -> None:
        nonlocal best
        for length in lengths:
            st = starts[(starts + length >= e_lo) & (starts + length <= e_hi)]
            if length < 8 or st.size == 0:
                continue
            c = _concentration(_spectra(x, st, length))
            j = int(np.argmax(c))
            if best is None or c[j] > best[0]:
                best = (float(c[j]), int(st[j]), length)

    step = max(1, round(0.2 / dt))
    search(np.arange(s_lo, s_hi + 1, step), range(max(8, e_lo - s_hi), e_hi - s_lo + 1))
    if best is None:
        return None
    _, s0, n0 = best
    search(np.arange(max(s_lo, s0 - step), min(s_hi, s0 + step) + 1), range(n0 - 2, n0 + 3))
    _, s, n = best
    return _Lines(_spectra(x, np.array([s]), n)), s, n


def _periodic_lines(y: Float1D, dt: float) -> bool:
    """Whether ``y`` repeats (autocorrelation at a lag of whole periods) with several lines per period."""
    y = y - y.mean()
    n = y.size
    lo, hi = max(2, int(n / MAX_PERIODS)), int(n / MIN_PERIODS)
    if hi <= lo:
        return False
    f = np.fft.rfft(y, 2 * n)
    acf = np.fft.irfft(np.abs(f) ** 2)[:n]
    e = np.concatenate(([0.0], np.cumsum(y ** 2)))
    lags = np.arange(lo, hi + 1)
    norm = np.sqrt((e[n - lags] - e[0]) * (e[n] - e[lags]))
    r = acf[lags] / np.where(norm > 0, norm, np.inf)
    j = int(np.argmax(r))
    if r[j] < PERIODIC_MIN_CORR:
        return False
    period = int(lags[j])
    mid = (n - period) // 2  # the middle period: clear of any fade at the ends
    p = np.abs(np.fft.rfft(y[mid:mid + period])[1:]) ** 2
    return int(np.count_nonzero(p >= 2 * LINE_LEVEL * p.max())) >= MIN_LINES


def _is_multisine(x: Float1D, first: int, last: int, dt: float) -> bool:
    """Whether the input from ``first`` to ``last`` (indices of ``x``) is whole periods of a multisine."""
    xd, dd = _decimated(x, dt)
    i0, i1 = first * xd.size // x.size, min(xd.size - 1, last * xd.size // x.size)
    if i1 - i0 < 8:
        return False
    found = _best_window(xd, i0, i1, dd)
    if found is not None and i1 - i0 + 1 >= MIN_FILLED * found[2]:
        lines = found[0]
        c, n, fill, cv = lines.concentration[0], lines.count[0], lines.fill[0], lines.cv[0]
        if n >= MIN_LINES and ((c >= FLAT_CONCENTRATION and cv <= FLAT_LINES_CV)
                               or (c >= SPARSE_CONCENTRATION and fill <= SPARSE_FILL)):
            return True
    return _periodic_lines(xd[i0:i1 + 1], dd)


def classify_input(de_segment: npt.ArrayLike, dt: float, *, threshold_rad: float | None = None,
                   span: tuple[int, int] | None = None) -> InputKind:
    """The type of an elevator input (see the module notes).

    Parameters
    ----------
    de_segment : (n,) array
        Elevator deflection relative to trim over the input [rad], possibly with trim around it.
    dt : float
        Sample interval [s].
    threshold_rad : float, optional
        Pulse threshold [rad]; default ``PULSE_LEVEL`` times the peak |de_segment|.
    span : (int, int), optional
        First and last index of the input within ``de_segment`` (the rest is trim, where a
        multisine's period may begin or end below the pulse level); default all of it.

    Returns
    -------
    {"doublet", "3211", "chirp", "multisine", "other"}
    """
    x = np.asarray(de_segment, dtype=np.float64)
    if x.ndim != 1 or not dt > 0:
        raise ValueError(f"de_segment must be one-dimensional and dt positive; got shape {x.shape}, {dt=}")
    first, last = (0, x.size - 1) if span is None else (max(0, span[0]), min(x.size - 1, span[1]))
    part = x[first:last + 1]
    peak = float(np.max(np.abs(part), initial=0.0))
    if peak == 0.0:
        return "other"
    lobes = _lobes(part, PULSE_LEVEL * peak if threshold_rad is None else threshold_rad)
    if len(lobes) in (2, 4) and _alternate(lobes):
        kind = _pulse_kind([_width(part, lobe, dt) for lobe in lobes])
        if kind != "other":
            return kind
    if len(lobes) >= MIN_HALF_CYCLES and _is_multisine(x, first + lobes[0][1], first + lobes[-1][2], dt):
        return "multisine"
    return "chirp" if _sweeps(lobes, dt) else "other"

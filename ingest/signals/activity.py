"""The flight as maneuver detection sees it: trims, noise levels, the activity threshold, the elevator's
active stretches, and each input's onset and analysis window (steps 1 to 3 of ``ingest.signals.maneuvers``).

Apart from ``maneuvers`` (which types and vets each input and builds the ``Maneuver``) and ``vetting``
(the reasons) as the signal processing both of them stand on: numbers in, ``FlightSignals`` and index
spans out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from .detection_options import DetectionOptions
from .runs import true_runs

Float1D = npt.NDArray[np.float64]

#: The pitch-rate band is estimated in blocks of this length [s], the quietest quarter of them.
_NOISE_BLOCK_S: Final = 2.0
_MAD_TO_SIGMA: Final = 1.4826
#: Running median taken of de - trim before looking for rests at trim [s]: one noise spike
#: must not cut a rest short.
_REST_SMOOTH_S: Final = 0.1


def _trim(x: Float1D, dt: float, window_s: float) -> Float1D:
    """Running-median trim [unit of x]."""
    stride = max(1, round(0.1 / dt))  # the trim moves slowly: a 10 Hz median suffices
    coarse = x[::stride]
    size = max(1, round(window_s / (stride * dt))) | 1
    trim_coarse = ndimage.median_filter(coarse, size=size, mode="nearest")
    return np.interp(np.arange(x.size), np.arange(coarse.size) * stride, trim_coarse)


def _hf_sigma(x: Float1D) -> float:
    """Robust noise standard deviation from the second difference (white noise: var 6 sigma^2)."""
    d2 = np.diff(x, 2)
    return _MAD_TO_SIGMA * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0) if d2.size else 0.0


def _background_sigma(resid: Float1D, free: npt.NDArray[np.bool_], dt: float) -> float | None:
    """Robust standard deviation of ``resid`` in the quietest quarter of the 2 s blocks that lie
    wholly where ``free`` holds (the elevator left alone); None when there is no such block."""
    block = max(8, round(_NOISE_BLOCK_S / dt))
    n_blocks = resid.size // block
    if n_blocks == 0:
        return None
    blocks = resid[:n_blocks * block].reshape(n_blocks, -1)
    ok = free[:n_blocks * block].reshape(n_blocks, -1).all(axis=1)
    if not ok.any():
        return None
    kept = blocks[ok]
    mads = np.median(np.abs(kept - np.median(kept, axis=1, keepdims=True)), axis=1)
    return _MAD_TO_SIGMA * float(np.percentile(mads, 25))


def _rests(x: Float1D, threshold: float, dt: float, opts: DetectionOptions) -> npt.NDArray[np.bool_]:
    """Samples in a rest at trim: ``rest_s`` or longer with the smoothed |de - trim| near zero."""
    size = max(1, round(_REST_SMOOTH_S / dt)) | 1
    near = np.abs(ndimage.median_filter(x, size=size, mode="nearest")) <= opts.rest_fraction * threshold
    out = np.zeros(x.size, dtype=bool)
    for a, b in true_runs(near):
        if (b - a + 1) * dt >= opts.rest_s:
            out[a:b + 1] = True
    return out


def _activity(active: npt.NDArray[np.bool_], rest: npt.NDArray[np.bool_], dt: float,
              opts: DetectionOptions) -> list[tuple[int, int]]:
    """Active stretches (first, last index), merged across short gaps without a rest, long enough."""
    spans: list[tuple[int, int]] = []
    for a, b in true_runs(active):
        if spans and (a - spans[-1][1]) * dt <= opts.merge_gap_s and not rest[spans[-1][1] + 1:a].any():
            spans[-1] = (spans[-1][0], b)
        else:
            spans.append((a, b))
    return [(a, b) for a, b in spans if (b - a) * dt >= opts.min_input_s]


def with_sysid(spans: list[tuple[int, int]], t: Float1D, sysid_windows: Sequence[tuple[float, float]],
                merge_gap_s: float) -> list[tuple[int, int, bool]]:
    """Spans and sysid windows as (first, last, is_sysid), activity inside a window dropped."""
    windows = []
    for start, stop in sysid_windows:
        if not stop > start:
            raise ValueError(f"sysid window ({start}, {stop}) must have stop > start [s]")
        a, b = np.searchsorted(t, [start, stop])
        windows.append((int(min(a, t.size - 1)), int(min(max(b - 1, a), t.size - 1)), True))
    kept = [(a, b, False) for a, b in spans
            if not any(t[a] <= t[wb] + merge_gap_s and t[b] >= t[wa] - merge_gap_s for wa, wb, _ in windows)]
    return sorted(kept + windows)


def _settled_index(q_dev: Float1D, q_band: float, start: int, hold: int) -> int:
    """First index from ``start`` after which |q_dev| stays in the band for ``hold`` samples."""
    outside = np.concatenate(([0], np.cumsum(np.abs(q_dev) > q_band)))
    j = np.arange(start, max(start, q_dev.size - hold + 1))
    ok = outside[j + hold] - outside[j] == 0
    return int(j[np.argmax(ok)]) if ok.any() else q_dev.size - 1


class FlightSignals(NamedTuple):
    """The flight's signals as detection sees them."""

    t: Float1D
    dt: float
    de: Float1D
    x: Float1D  # de - trim [rad]
    threshold: float  # activity threshold on |x| [rad]
    q_dev: Float1D  # q - trim [rad/s]
    q_band: float  # half-width of the pitch-rate trim band [rad/s]
    airspeed: Float1D | None
    phi: Float1D | None
    mode_changes: tuple[tuple[float, str], ...]
    spans: tuple[tuple[int, int], ...]  # the active stretches of de (first, last index)


def _as_column(name: str, v: npt.ArrayLike, n: int) -> Float1D:
    """``v`` as a float array of shape (n,); ValueError naming it otherwise."""
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} has shape {a.shape}; time_s has {(n,)}")
    return a


def _column(name: str, v: npt.ArrayLike | None, n: int) -> Float1D | None:
    """An optional channel (NaN allowed: its gaps are skipped)."""
    return None if v is None else _as_column(name, v, n)


def _required(name: str, v: npt.ArrayLike, n: int) -> Float1D:
    """A channel detection cannot do without: the right shape and finite throughout."""
    a = _as_column(name, v, n)
    bad = int(np.count_nonzero(~np.isfinite(a)))
    if bad:
        raise ValueError(f"{name} has {bad} non-finite samples; resample with gap_fill='linear'")
    return a


def flight_signals(time_s: npt.ArrayLike, de: npt.ArrayLike, q: npt.ArrayLike, airspeed: npt.ArrayLike | None,
                   phi: npt.ArrayLike | None, mode_changes: Sequence[tuple[float, str]],
                   opts: DetectionOptions) -> FlightSignals:
    """Validate the inputs, find trims, noise levels and thresholds, and the elevator's activity."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.ndim != 1 or t.size < 8:
        raise ValueError(f"time_s must be one-dimensional with at least 8 samples, got shape {t.shape}")
    dt = float(t[-1] - t[0]) / (t.size - 1)
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("time_s is not a uniform increasing grid; resample first (ingest.signals.resample)")
    de_a, q_a = _required("de", de, t.size), _required("q", q, t.size)
    x = de_a - _trim(de_a, dt, opts.trim_window_s)
    threshold = max(opts.activity_k * _hf_sigma(de_a), opts.min_amplitude_rad)
    spans = _activity(np.abs(x) > threshold, _rests(x, threshold, dt, opts), dt, opts)
    # q's band is measured where the elevator is left alone: no input now or settle_max_s before
    free = np.ones(t.size, dtype=bool)
    for a, b in spans:
        free[a:b + 1 + round(opts.settle_max_s / dt)] = False
    q_dev = q_a - _trim(q_a, dt, opts.trim_window_s)
    q_sigma = _background_sigma(q_dev, free, dt)
    return FlightSignals(t=t, dt=dt, de=de_a, x=x, threshold=threshold, q_dev=q_dev,
                   q_band=max(opts.activity_k * (_hf_sigma(q_a) if q_sigma is None else q_sigma), opts.q_floor_rad_s),
                   airspeed=_column("airspeed", airspeed, t.size), phi=_column("phi", phi, t.size),
                   mode_changes=tuple((float(tm), str(m)) for tm, m in mode_changes), spans=tuple(spans))


def window(fl: FlightSignals, a: int, b: int, next_start: int | None, opts: DetectionOptions) -> tuple[int, int]:
    """Analysis window (first, last index) of the input from ``a`` to ``b``."""
    lead = round(opts.lead_s / fl.dt)
    hold = max(1, round(opts.settle_hold_s / fl.dt))
    settled = _settled_index(fl.q_dev, fl.q_band, b + 1, hold)
    last = min(max(settled, b + round(opts.settle_min_s / fl.dt)), b + round(opts.settle_max_s / fl.dt))
    if next_start is not None:
        last = min(last, next_start - lead - 1)  # the next maneuver's window starts there
    return max(0, a - lead), max(b, min(last, fl.t.size - 1))


def onset(fl: FlightSignals, a: int) -> int:
    """Where the elevator actually left trim before crossing the activity threshold at ``a``.

    A faded-in chirp or a slow pilot input moves the elevator (and the aircraft) for a while
    below the threshold; the input starts where |de - trim| last fell under a tenth of it.
    """
    level = 0.1 * fl.threshold
    quiet = np.flatnonzero(np.abs(fl.x[:a]) <= level)
    return int(quiet[-1]) + 1 if quiet.size else a

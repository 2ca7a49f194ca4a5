"""Finding the elevator maneuvers of a flight, classifying them, and vetting them.

``detect_maneuvers`` works on canonical channels already on one uniform grid
(``ingest.signals.resample``). It knows nothing about aerodynamics; it looks at the elevator and
at the pitch rate only as signals, and it does not assume that the flight is mostly quiet: a
log may be one long chirp, or maneuvers flown back to back.

1. **Trim and noise.** The trim of ``de`` is its running median over ``trim_window_s`` (so a
   slowly drifting trim is followed, and a chirp or multisine about trim leaves it in place).
   Its noise is the robust standard deviation of the high-frequency residual, 1.4826 x MAD of
   the second difference / sqrt(6): an input band-limited to a few hertz adds little to a
   second difference at the grid rate, and a pulse's edges are too few to move a median, so
   the estimate holds however much of the flight is maneuver. (Where ``de`` was logged
   slower than the grid, interpolation smooths it and the estimate is low; the
   ``min_amplitude_rad`` floor then sets the threshold.) The half-width of the pitch-rate trim
   band is ``activity_k`` robust standard deviations of ``q`` about its trim, in the quietest
   quarter of the 2 s blocks the elevator leaves alone (no input in the block or the
   ``settle_max_s`` before it), so turbulence widens the band; with no such block, the
   second-difference estimate of ``q``.
2. **Activity.** A sample is active when ``|de - trim|`` exceeds both ``activity_k``
   noise levels and ``min_amplitude_rad``: a deflection must be distinguishable from
   noise *and* large enough to matter. Active stretches closer than ``merge_gap_s`` are
   one maneuver (the hangover: the pilot passes through trim between the pulses of a
   doublet, a chirp every half cycle), unless the elevator *rests* at trim between them for
   ``rest_s`` (its 0.1 s running median within ``rest_fraction`` of the threshold): then
   they are maneuvers flown back to back. Stretches shorter than ``min_input_s`` are ignored.
3. **Windows.** The *input* runs from the first to the last active sample
   (``input_start_s``, ``input_end_s``). The *analysis window* (``t_start_s``,
   ``t_end_s``) starts ``lead_s`` earlier and ends when ``q`` has returned to its trim
   band for ``settle_hold_s`` (the short-period response has decayed), but no sooner than
   ``settle_min_s`` and no later than ``settle_max_s`` after the input, nor after the
   next maneuver begins. Sysid windows given from log markers are used directly as chirp
   inputs and replace the activity found inside them.
4. **Classification** of the input (``classify_input``: pulse widths, spectral lines, sweep),
   given up to ``_CLASSIFY_MARGIN_S`` of the trim either side of it (not past halfway to the
   neighbouring inputs). A sysid window is typed a chirp (ArduPilot's system-ID mode flies chirps;
   a hand window's caller types it itself), or "other" when it holds no input.
5. **Vetting.** A maneuver is rejected, with every reason stated, when there was less than
   ``min_quiet_before_s`` of quiet trim before it, too little time to settle after it, a bank
   beyond ``max_bank_rad``, an airspeed change beyond ``max_airspeed_change``, the elevator on
   a limit for more than ``max_saturated_fraction`` of the input, or a flight-mode change
   during the input. A sysid (or hand) window whose ``|de - trim|`` never exceeds the activity
   threshold holds no input and is rejected saying so (the reason gives no times: the caller's
   clock may not be the grid's, and it prints the window's own). Quiet trim between
   ``min_quiet_before_s`` and the normal ``quiet_before_s`` (a log that starts just before the
   input) is used as it is, with a warning on the maneuver saying how much there was.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Final, NamedTuple

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from ..channels import RAD_PER_DEG
from .classify import InputKind, classify_input
from .runs import true_runs

Float1D = npt.NDArray[np.float64]

#: The pitch-rate band is estimated in blocks of this length [s], the quietest quarter of them.
_NOISE_BLOCK_S: Final = 2.0
_MAD_TO_SIGMA: Final = 1.4826
#: Running median taken of de - trim before looking for rests at trim [s]: one noise spike
#: must not cut a rest short.
_REST_SMOOTH_S: Final = 0.1
#: classify_input is given this much of the trim either side of an input [s] (within
#: ``classify.WINDOW_OUTSIDE_S`` of its pulses a multisine's period may begin or end).
_CLASSIFY_MARGIN_S: Final = 1.5


@dataclass(frozen=True, kw_only=True)
class DetectionOptions:
    """Thresholds of maneuver detection; every default is documented in its unit.

    Parameters
    ----------
    activity_k : float
        Activity threshold in robust noise standard deviations of ``de`` (and of ``q`` for
        the trim band) [-]; default 5.
    min_amplitude_rad : float
        Smallest deflection from trim that counts as an input [rad]; default 0.5 deg.
    q_floor_rad_s : float
        Smallest half-width of the pitch-rate trim band [rad/s]; default 0.5 deg/s.
    q_trim_fraction : float
        Before an input with no other input in the ``settle_max_s + quiet_before_s`` before it,
        pitch motion within this fraction of the maneuver's own peak |q - trim| (input and
        settling) counts as trim [-]; default 0.2. That motion is the air's (turbulence), not a
        transient of an input, and that small it is noise to the fit; a fixed band alone rejects
        every maneuver of a lightly damped transport in light turbulence (its response is a few
        deg/s). After a recent input its ringing is what the check is for: the flight's band holds.
    trim_window_s : float
        Length of the running median that follows the trim [s]; default 10.
    merge_gap_s : float
        Active stretches closer than this are one maneuver [s]; default 1.5.
    min_input_s : float
        Shorter active stretches are ignored [s]; default 0.3.
    lead_s : float
        Analysis window starts this long before the input [s]; default 0.25.
    settle_min_s, settle_max_s : float
        Bounds on the time after the input for the response to settle [s]; default 1.5, 4.
    settle_hold_s : float
        ``q`` must stay in its trim band this long to count as settled [s]; default 0.5.
    quiet_before_s : float
        Quiet trim normally wanted before the input [s]; default 2. Less is used, with a
        warning on the maneuver, down to ``min_quiet_before_s``.
    min_quiet_before_s : float
        Least quiet trim before the input [s]; default 1. Less rejects the maneuver.
    rest_s : float
        A rest at trim this long ends a maneuver even within ``merge_gap_s`` [s]; default 0.4.
    rest_fraction : float
        At rest, the 0.1 s running median of ``|de - trim|`` stays within this fraction of the
        activity threshold [-]; default 0.4.
    max_bank_rad : float
        Largest |phi| in the analysis window [rad]; default 15 deg.
    max_airspeed_change : float
        Largest (max - min) / median airspeed in the analysis window [-]; default 0.10.
    de_limits : (float, float), optional
        Elevator travel limits (low, high) [rad]; saturation is checked only when given.
    saturation_tol_rad : float
        ``de`` this close to a limit is on it [rad]; default 0.2 deg.
    max_saturated_fraction : float
        Largest fraction of the input spent on a limit [-]; default 0.05.
    scale_to_aircraft : bool
        Whether the pipeline stretches the durations above for an aircraft whose short period
        is slower than the one they were set on (``slowed``); default True.
    """

    activity_k: float = 5.0
    min_amplitude_rad: float = 0.5 * RAD_PER_DEG
    q_floor_rad_s: float = 0.5 * RAD_PER_DEG
    q_trim_fraction: float = 0.2
    trim_window_s: float = 10.0
    merge_gap_s: float = 1.5
    min_input_s: float = 0.3
    lead_s: float = 0.25
    settle_min_s: float = 1.5
    settle_max_s: float = 4.0
    settle_hold_s: float = 0.5
    quiet_before_s: float = 2.0
    min_quiet_before_s: float = 1.0
    rest_s: float = 0.4
    rest_fraction: float = 0.4
    max_bank_rad: float = 15.0 * RAD_PER_DEG
    max_airspeed_change: float = 0.10
    de_limits: tuple[float, float] | None = None
    saturation_tol_rad: float = 0.2 * RAD_PER_DEG
    max_saturated_fraction: float = 0.05
    scale_to_aircraft: bool = True

    def __post_init__(self) -> None:
        for name in ("activity_k", "trim_window_s", "merge_gap_s", "settle_max_s", "settle_hold_s",
                     "max_bank_rad", "max_airspeed_change", "max_saturated_fraction", "rest_s", "rest_fraction"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be positive")
        for name in ("min_amplitude_rad", "q_floor_rad_s", "min_input_s", "lead_s", "settle_min_s",
                     "quiet_before_s", "min_quiet_before_s", "saturation_tol_rad"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be non-negative")
        if self.settle_min_s > self.settle_max_s:
            raise ValueError(f"{self.settle_min_s=} must not exceed {self.settle_max_s=}")
        if self.min_quiet_before_s > self.quiet_before_s:
            raise ValueError(f"{self.min_quiet_before_s=} must not exceed {self.quiet_before_s=}")
        if not 0 <= self.q_trim_fraction < 1:
            raise ValueError(f"{self.q_trim_fraction=} must be in [0, 1) (a fraction of the maneuver's response)")
        if self.rest_fraction >= 1:
            raise ValueError(f"{self.rest_fraction=} must be below 1 (a rest lies inside the threshold)")
        if self.de_limits is not None and not self.de_limits[0] < self.de_limits[1]:
            raise ValueError(f"{self.de_limits=} must be (low, high) with low < high [rad]")

    def slowed(self, factor: float) -> DetectionOptions:
        """These options for an aircraft whose dynamics are ``factor`` times slower: every duration
        (``DURATIONS``) stretched by it, thresholds on amplitude, bank and speed unchanged. A 3-2-1-1
        flown with 2 s units, a chirp down to 0.04 Hz or a response that settles in 20 s must not be
        split by a 10 s running median trim, a 0.4 s rest at a slow zero crossing or a 4 s settle."""
        if not factor > 0:
            raise ValueError(f"{factor=} must be positive")
        return replace(self, **{name: getattr(self, name) * factor for name in DURATIONS})


#: DetectionOptions' durations [s]: what ``DetectionOptions.slowed`` stretches.
DURATIONS: Final = ("trim_window_s", "merge_gap_s", "min_input_s", "lead_s", "settle_min_s", "settle_max_s",
                    "settle_hold_s", "quiet_before_s", "min_quiet_before_s", "rest_s")


@dataclass(frozen=True, kw_only=True)
class Maneuver:
    """One maneuver found in a flight.

    Parameters
    ----------
    t_start_s, t_end_s : float
        Analysis window [s]: from ``lead_s`` before the input until the response settled.
    input : {"doublet", "3211", "chirp", "multisine", "other"}
        Input type.
    amplitude_rad : float
        Largest |de - trim| during the input [rad].
    accepted : bool
        Whether it is fit for identification.
    reason : str
        Why it was rejected (reasons joined by "; "); empty when accepted.
    input_start_s, input_end_s : float, optional
        The elevator input itself [s]; default the analysis window.
    warnings : tuple of str
        What is short of the normal but was accepted (less quiet trim before the input than
        ``quiet_before_s``); empty when nothing is.
    """

    t_start_s: float
    t_end_s: float
    input: InputKind
    amplitude_rad: float
    accepted: bool
    reason: str
    input_start_s: float | None = None
    input_end_s: float | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(self.warnings))
        if self.input_start_s is None:
            object.__setattr__(self, "input_start_s", self.t_start_s)
        if self.input_end_s is None:
            object.__setattr__(self, "input_end_s", self.t_end_s)
        if not self.t_start_s <= self.input_start_s <= self.input_end_s <= self.t_end_s:  # type: ignore[operator]
            raise ValueError(f"need t_start_s <= input_start_s <= input_end_s <= t_end_s; got {self.t_start_s}, "
                             f"{self.input_start_s}, {self.input_end_s}, {self.t_end_s}")
        if self.input not in ("doublet", "3211", "chirp", "multisine", "other"):
            raise ValueError(f"Bad value of `input`: {self.input!r}. "
                             "Valid options are doublet, 3211, chirp, multisine, other")

    @property
    def duration_s(self) -> float:
        """Length of the analysis window [s]."""
        return self.t_end_s - self.t_start_s


# ---- detection -----------------------------------------------------------------------------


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


def _with_sysid(spans: list[tuple[int, int]], t: Float1D, sysid_windows: Sequence[tuple[float, float]],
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


class _Flight(NamedTuple):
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


def _flight(time_s: npt.ArrayLike, de: npt.ArrayLike, q: npt.ArrayLike, airspeed: npt.ArrayLike | None,
            phi: npt.ArrayLike | None, mode_changes: Sequence[tuple[float, str]], opts: DetectionOptions) -> _Flight:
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
    return _Flight(t=t, dt=dt, de=de_a, x=x, threshold=threshold, q_dev=q_dev,
                   q_band=max(opts.activity_k * (_hf_sigma(q_a) if q_sigma is None else q_sigma), opts.q_floor_rad_s),
                   airspeed=_column("airspeed", airspeed, t.size), phi=_column("phi", phi, t.size),
                   mode_changes=tuple((float(tm), str(m)) for tm, m in mode_changes), spans=tuple(spans))


def _window(fl: _Flight, a: int, b: int, next_start: int | None, opts: DetectionOptions) -> tuple[int, int]:
    """Analysis window (first, last index) of the input from ``a`` to ``b``."""
    lead = round(opts.lead_s / fl.dt)
    hold = max(1, round(opts.settle_hold_s / fl.dt))
    settled = _settled_index(fl.q_dev, fl.q_band, b + 1, hold)
    last = min(max(settled, b + round(opts.settle_min_s / fl.dt)), b + round(opts.settle_max_s / fl.dt))
    if next_start is not None:
        last = min(last, next_start - lead - 1)  # the next maneuver's window starts there
    return max(0, a - lead), max(b, min(last, fl.t.size - 1))


def split_reasons(text: str) -> list[str]:
    """The reasons of a ``Maneuver.reason`` (joined by "; "), split only outside parentheses, so that a
    reason with a "; " in its parenthesis stays one reason."""
    out, depth, start = [], 0, 0
    for i, c in enumerate(text):
        depth += (c == "(") - (c == ")")
        if depth <= 0 and text.startswith("; ", i):
            out.append(text[start:i])
            start = i + 2
    out.append(text[start:])
    return [r for r in out if r]


def seconds_short_of(x: float, need: float) -> str:
    """``x`` [s] to one decimal, or to as many as it takes to read below ``need`` (1.96 of 2 s is "1.96",
    never "2.0")."""
    for digits in (1, 2, 3):
        text = f"{x:.{digits}f}"
        if float(text) < need:
            return text
    return f"{x:.3f}"


def _quiet_before(fl: _Flight, a: int, last: int, opts: DetectionOptions) -> tuple[list[str], list[str]]:
    """(reasons, warnings) from the quiet trim before the input starting at ``a`` (its window ends
    at ``last``).

    The quiet trim is the stretch just before ``a`` with the elevator and the pitch rate both
    in their trim bands, looked for back to ``quiet_before_s``; less than that but at least
    ``min_quiet_before_s`` is used with a warning, less still rejects. The pitch rate's band is the
    flight's (its noise), or with no input shortly before, ``q_trim_fraction`` of this maneuver's own
    peak response where that is wider.
    """
    need, least = round(opts.quiet_before_s / fl.dt), round(opts.min_quiet_before_s / fl.dt)
    look = min(a, need)
    before = slice(a - look, a)
    earlier = [b for _, b in fl.spans if b < a]
    after_input = bool(earlier) and a - earlier[-1] <= round((opts.settle_max_s + opts.quiet_before_s) / fl.dt)
    response = float(np.max(np.abs(fl.q_dev[a:last + 1])))
    q_band = fl.q_band if after_input else max(fl.q_band, opts.q_trim_fraction * response)
    de_off = np.abs(fl.x[before]) > fl.threshold
    q_off = np.abs(fl.q_dev[before]) > q_band
    off = np.flatnonzero(de_off | q_off)
    quiet = look - (int(off[-1]) + 1 if off.size else 0)  # samples of quiet trim just before a
    if quiet >= need:
        return [], []
    if quiet >= least:
        short = "record" if quiet == a else "quiet trim"
        return [], [f"only {seconds_short_of(quiet * fl.dt, opts.quiet_before_s)} s of {short} before the input, "
                    f"used as trim (normally {opts.quiet_before_s:g} s)"]
    if a < least:
        return [f"only {seconds_short_of(a * fl.dt, opts.min_quiet_before_s)} s of record before the input "
                f"(need {opts.min_quiet_before_s:g} s of quiet trim)"], []
    recent = slice(a - least, a)
    if np.any(np.abs(fl.x[recent]) > fl.threshold):
        return [f"elevator not at trim in the {opts.min_quiet_before_s:g} s before the input "
                f"(quiet trim only the last {seconds_short_of(quiet * fl.dt, opts.min_quiet_before_s)} s)"], []
    worst = float(np.max(np.abs(fl.q_dev[recent])))
    return [f"pitch rate not at trim before the input (|q - trim| up to {worst / RAD_PER_DEG:.1f} deg/s, "
            f"band {q_band / RAD_PER_DEG:.2g} deg/s; "
            f"quiet trim only the last {seconds_short_of(quiet * fl.dt, opts.min_quiet_before_s)} s)"], []


def _conditions(fl: _Flight, first: int, last: int, opts: DetectionOptions) -> list[str]:
    """Reasons from bank angle and airspeed over the analysis window."""
    reasons = []
    window = slice(first, last + 1)
    phi = fl.phi[window] if fl.phi is not None else np.empty(0)
    phi = phi[np.isfinite(phi)]  # a gap in an optional channel is not a reason to reject
    if phi.size:
        bank = float(np.max(np.abs(phi)))
        if bank > opts.max_bank_rad:
            reasons.append(f"in a turn: bank up to {bank / RAD_PER_DEG:.0f} deg "
                           f"(limit {opts.max_bank_rad / RAD_PER_DEG:.0f} deg)")
    v = fl.airspeed[window] if fl.airspeed is not None else np.empty(0)
    v = v[np.isfinite(v)]
    if v.size:
        change = float(np.ptp(v) / np.median(v))
        if change > opts.max_airspeed_change:
            reasons.append(f"airspeed changed by {change:.0%} (limit {opts.max_airspeed_change:.0%})")
    return reasons


def _input_faults(fl: _Flight, a: int, b: int, opts: DetectionOptions) -> list[str]:
    """Reasons from the input itself: surface saturation, mode changes."""
    reasons = []
    if opts.de_limits is not None:
        lo, hi = opts.de_limits
        de = fl.de[a:b + 1]
        frac = float(np.mean((de >= hi - opts.saturation_tol_rad) | (de <= lo + opts.saturation_tol_rad)))
        if frac > opts.max_saturated_fraction:
            reasons.append(f"elevator saturated at a travel limit for {frac:.0%} of the input "
                           f"(limit {opts.max_saturated_fraction:.0%})")
    for tm, mode in fl.mode_changes:
        if fl.t[a] < tm < fl.t[b]:
            reasons.append(f"flight mode changed to {mode!r} at {tm:.1f} s during the input")
    return reasons


def _onset(fl: _Flight, a: int) -> int:
    """Where the elevator actually left trim before crossing the activity threshold at ``a``.

    A faded-in chirp or a slow pilot input moves the elevator (and the aircraft) for a while
    below the threshold; the input starts where |de - trim| last fell under a tenth of it.
    """
    level = 0.1 * fl.threshold
    quiet = np.flatnonzero(np.abs(fl.x[:a]) <= level)
    return int(quiet[-1]) + 1 if quiet.size else a


def _classified(fl: _Flight, a: int, b: int, bounds: tuple[int, int]) -> InputKind:
    """``classify_input`` of the input from ``a`` to ``b`` with the trim around it, up to
    ``_CLASSIFY_MARGIN_S`` on each side within ``bounds`` (a multisine's period may begin or end
    below the pulse level)."""
    pad = round(_CLASSIFY_MARGIN_S / fl.dt)
    lo, hi = min(a, max(bounds[0], a - pad)), max(b, min(bounds[1], b + pad))
    return classify_input(fl.x[lo:hi + 1], fl.dt, span=(a - lo, b - lo))


def _maneuver(fl: _Flight, a: int, b: int, sysid: bool, bounds: tuple[int, int],
              next_start: int | None, opts: DetectionOptions) -> Maneuver:
    """Classify and vet the input from index ``a`` to ``b``; ``bounds`` are the samples between the
    neighbouring maneuvers' inputs (halfway to each)."""
    a = a if sysid else _onset(fl, a)  # a system-ID marker gives the start itself
    first, last = _window(fl, a, b, next_start, opts)
    settle = (last - b) * fl.dt
    segment = fl.x[a:b + 1]
    amplitude = float(np.max(np.abs(segment)))
    quiet = sysid and not amplitude > fl.threshold
    # a marked window over quiet trim holds no input to type or fit; the caller prints its times
    reasons = [f"no elevator input above the noise in the marked window (largest |de - trim| "
               f"{amplitude / RAD_PER_DEG:.2f} deg, threshold {fl.threshold / RAD_PER_DEG:.2f} deg)"] if quiet else []
    quiet_reasons, warnings = _quiet_before(fl, a, last, opts)
    reasons += quiet_reasons
    if settle < opts.settle_min_s - fl.dt / 2:
        reasons.append(f"only {settle:.1f} s after the input to settle (need {opts.settle_min_s:g} s)")
    reasons += _conditions(fl, first, last, opts) + _input_faults(fl, a, b, opts)
    kind: InputKind = ("other" if quiet else "chirp") if sysid else _classified(fl, a, b, bounds)
    return Maneuver(t_start_s=float(fl.t[first]), t_end_s=float(fl.t[last]), input=kind,
                    amplitude_rad=amplitude, accepted=not reasons, reason="; ".join(reasons),
                    input_start_s=float(fl.t[a]), input_end_s=float(fl.t[b]), warnings=tuple(warnings))


def detect_maneuvers(time_s: npt.ArrayLike, de: npt.ArrayLike, q: npt.ArrayLike, *,
                     airspeed: npt.ArrayLike | None = None, phi: npt.ArrayLike | None = None,
                     sysid_windows: Sequence[tuple[float, float]] = (),
                     mode_changes: Sequence[tuple[float, str]] = (),
                     options: DetectionOptions | None = None) -> tuple[Maneuver, ...]:
    """Every elevator maneuver of a flight, classified and vetted (see the module notes).

    Parameters
    ----------
    time_s : (n,) array
        Uniform time grid [s].
    de : (n,) array
        Elevator deflection [rad, trailing edge down positive].
    q : (n,) array
        Pitch rate [rad/s].
    airspeed : (n,) array, optional
        True airspeed [m/s]; when given, maneuvers with a large speed change are rejected.
    phi : (n,) array, optional
        Bank angle [rad]; when given, maneuvers flown in a turn are rejected.
    sysid_windows : sequence of (start, stop)
        Times [s] of system-identification chirps from log markers; used as chirp inputs.
    mode_changes : sequence of (time_s, mode name)
        Flight-mode changes; one during an input rejects the maneuver.
    options : DetectionOptions, optional
        Thresholds; default ``DetectionOptions()``.

    Returns
    -------
    tuple of Maneuver
        In time order, rejected ones included with their reasons.
    """
    opts = DetectionOptions() if options is None else options
    fl = _flight(time_s, de, q, airspeed, phi, mode_changes, opts)
    candidates = _with_sysid(list(fl.spans), fl.t, sysid_windows, opts.merge_gap_s)
    nexts = [c[0] if c[2] else _onset(fl, c[0]) for c in candidates[1:]]  # where the next window starts
    ends = [(p[1] + 1 + c[0]) // 2 for p, c in zip(candidates, candidates[1:])]  # halfway between inputs
    lows, highs = [0, *ends], [e - 1 for e in ends] + [fl.t.size - 1]
    return tuple(_maneuver(fl, a, b, sysid, (lows[k], highs[k]), nexts[k] if k < len(nexts) else None, opts)
                 for k, (a, b, sysid) in enumerate(candidates))

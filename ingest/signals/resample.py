"""Resampling canonical channels onto one uniform time grid.

Every topic of a log has its own clock and rate (an IMU at 400 Hz with jitter, an airspeed
sensor at 10 Hz, a servo output at 50 Hz). Identification needs all of them on one uniform
grid. ``resample`` builds that grid over the time the channels overlap and brings each
channel onto it without shifting it in time:

* a channel sampled faster than the target is first put on a uniform grid at its own rate,
  then low-pass filtered forwards and backwards (``scipy.signal.sosfiltfilt``'s filter, in numpy:
  ``butterworth``; zero phase,
  so no delay is introduced between channels), cut off at ``ANTI_ALIAS_FRACTION`` of the
  target rate, i.e. 80 % of the new Nyquist frequency, and only then interpolated;
* a channel sampled at or below the target is interpolated, by default with the modified
  Akima interpolant (``"makima"``, scipy's, in numpy: ``akima``): third order in smooth regions, yet without the
  overshoot a cubic spline puts next to the steps of a doublet.

Samples further apart than a threshold are a gap: they are reported in ``Resampled.gaps``,
filtered and interpolated separately on each side, and bridged on the grid either by a
straight line or with NaN (``gap_fill``).

Known limits, by design: the anti-alias filter is sharp, so a step in a fast channel rings
by about 5 % at the cut-off frequency (far above any band identification uses), and the
first and last ``4 / cut-off`` seconds of each stretch carry the filter's edge effects.
Content above the new Nyquist frequency on a *jittered* clock is partly folded in band by
the first, uniform-grid step; nothing after it can remove that.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final, Literal, NamedTuple

import numpy as np

from ..flightlog import Channel, Float1D
from .akima import makima
from .butterworth import butter_sos, sosfiltfilt

Interpolation = Literal["linear", "pchip", "makima", "cubic"]
GapFill = Literal["linear", "nan"]

#: Anti-alias cut-off as a fraction of the target rate (0.4 fs = 80 % of Nyquist) [-].
ANTI_ALIAS_FRACTION: Final = 0.4
#: Butterworth order of the anti-alias filter; run twice by sosfiltfilt, so 2x in effect.
ANTI_ALIAS_ORDER: Final = 6
#: A channel counts as faster than the target when its rate exceeds it by this factor; a
#: clock a few per cent fast folds only the top few per cent of the band, not worth a filter.
_FASTER: Final = 1.05


class Gap(NamedTuple):
    """Samples of ``channel`` missing between ``t0_s`` and ``t1_s`` [s]."""

    t0_s: float
    t1_s: float
    channel: str


def _scipy_interpolate() -> Any:
    """``scipy.interpolate``, imported for the interpolants asked for by name only: it imports
    ``scipy.optimize``, 0.1 s of start-up that the default (``makima``, in numpy) does not need."""
    from scipy import interpolate

    return interpolate


_INTERPOLATORS: Final[Mapping[str, Callable[[Float1D, Float1D], Callable[[Float1D], Float1D]]]] = MappingProxyType(
    {
        "linear": lambda t, v: (lambda tq: np.interp(tq, t, v)),
        "pchip": lambda t, v: _scipy_interpolate().PchipInterpolator(t, v, extrapolate=False),
        "makima": makima,  # scipy's Akima1DInterpolator(t, v, method="makima", extrapolate=False), bit for bit
        "cubic": lambda t, v: _scipy_interpolate().CubicSpline(t, v, extrapolate=False),
    }
)


@dataclass(frozen=True, kw_only=True)
class Resampled:
    """Channels on one uniform time grid.

    Parameters
    ----------
    time_s : (n,) array
        Uniform grid [s]: ``t_start + k / rate_hz``.
    values : mapping of str to (n,) arrays
        Each channel on the grid, in its canonical SI unit; NaN inside gaps when
        ``gap_fill="nan"``.
    sources : mapping of str to str
        Provenance of each channel (``Channel.source``).
    rate_hz : float
        Grid rate [Hz].
    gaps : tuple of Gap
        ``(t0_s, t1_s, channel)`` for every stretch longer than the gap threshold without
        a sample, within the grid's span, in time order.
    """

    time_s: Float1D
    values: Mapping[str, Float1D]
    sources: Mapping[str, str]
    rate_hz: float
    gaps: tuple[Gap, ...] = field(default=())

    def __repr__(self) -> str:  # arrays would fill a notebook cell; say what is held
        span = f"{self.time_s[0]:.2f}-{self.time_s[-1]:.2f} s" if self.time_s.size else "empty"
        return (f"Resampled({', '.join(self.values)}; {self.time_s.size} samples at {self.rate_hz:g} Hz, "
                f"{span}, {len(self.gaps)} gaps)")

    def __post_init__(self) -> None:
        t = np.array(self.time_s, dtype=np.float64)
        vals = {k: np.array(v, dtype=np.float64) for k, v in self.values.items()}
        for k, v in vals.items():
            if v.shape != t.shape:
                raise ValueError(f"channel {k!r} has shape {v.shape}, time_s has {t.shape}")
            v.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "values", MappingProxyType(vals))
        object.__setattr__(self, "sources", MappingProxyType(dict(self.sources)))
        object.__setattr__(self, "gaps", tuple(Gap(*g) for g in self.gaps))

    def __getitem__(self, name: str) -> Float1D:
        """The values of channel ``name`` on the grid; KeyError lists the channels."""
        try:
            return self.values[name]
        except KeyError:
            raise KeyError(f"no channel {name!r}; resampled channels: {', '.join(self.values)}") from None


def usable_samples(ch: Channel) -> tuple[Float1D, Float1D]:
    """The samples ``resample`` uses: finite, in time order, one per time stamp (maybe fewer than 2); the
    channel's own (read-only) arrays where they are all of that already, as a log's streams nearly always are."""
    t, v = ch.time_s, ch.values
    ok = np.isfinite(t) & np.isfinite(v)
    if ok.all():
        if t.size < 2 or bool(np.all(t[1:] > t[:-1])):  # no sort or copy: a third of resampling's time
            return t, v
    else:
        t, v = t[ok], v[ok]
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.concatenate(([True], np.diff(t) > 0)) if t.size else np.zeros(0, bool)  # a repeated stamp keeps its first
    return t[keep], v[keep]


def _clean(ch: Channel) -> tuple[Float1D, Float1D]:
    """``usable_samples``, at least two of them."""
    t, v = usable_samples(ch)
    if t.size < 2:
        raise ValueError(f"channel {ch.name!r} has {t.size} usable samples; need at least 2")
    return t, v


def _native_rate(t: Float1D) -> float:
    """Median sample rate [Hz] of increasing times."""
    return float(1.0 / np.median(np.diff(t)))


def _split(t: Float1D, max_gap_s: float) -> list[slice]:
    """Contiguous stretches of samples: breaks where the spacing exceeds ``max_gap_s``."""
    breaks = np.flatnonzero(np.diff(t) > max_gap_s) + 1
    edges = np.concatenate(([0], breaks, [t.size]))
    return [slice(int(a), int(b)) for a, b in itertools.pairwise(edges)]


def _antialias(t: Float1D, v: Float1D, native_hz: float, rate_hz: float,
               interpolation: str) -> tuple[Float1D, Float1D]:
    """Zero-phase low-pass of one contiguous stretch, on a uniform grid at its own rate."""
    n = round((t[-1] - t[0]) * native_hz) + 1
    if n < 4:
        return t, v
    tu = np.linspace(t[0], t[-1], n)  # jittered stamps onto a uniform grid spanning the stretch
    fs = (n - 1) / (t[-1] - t[0])
    vu = _interpolant(t, v, interpolation)(tu)
    cutoff = ANTI_ALIAS_FRACTION * rate_hz
    sos = butter_sos(ANTI_ALIAS_ORDER, cutoff, fs)  # scipy.signal.butter's sections, without importing it
    # Pad by several time constants of the filter so that its start-up transient dies out
    # in the padding rather than in the data.
    padlen = min(max(3 * (2 * len(sos) + 1), int(4 * fs / cutoff)), n - 1)
    return tu, sosfiltfilt(sos, vu, padlen)


def _interpolant(t: Float1D, v: Float1D, method: str) -> Callable[[Float1D], Float1D]:
    """The interpolating function of one contiguous stretch of samples."""
    if t.size < 3:  # too few points for a cubic: a straight line is all there is
        return _INTERPOLATORS["linear"](t, v)
    return _INTERPOLATORS[method](t, v)


def _gap_threshold(max_gap_s: float | None, native_hz: float, rate_hz: float) -> float:
    """Default: three native sample intervals (jitter stays below), at least two grid steps."""
    if max_gap_s is not None:
        return max_gap_s
    return max(3.0 / native_hz, 2.0 / rate_hz)


def _onto_grid(name: str, t: Float1D, v: Float1D, grid: Float1D, rate_hz: float, *,
               max_gap_s: float | None, interpolation: str, gap_fill: str) -> tuple[Float1D, list[Gap]]:
    """One channel's clean samples on the grid, and the gaps found within the grid's span."""
    native = _native_rate(t)
    threshold = _gap_threshold(max_gap_s, native, rate_hz)
    pieces = [(t[s], v[s]) for s in _split(t, threshold)]
    if native > rate_hz * _FASTER:
        pieces = [_antialias(tp, vp, native, rate_hz, interpolation) for tp, vp in pieces]
    # Bridge everything with a straight line first, then overwrite each stretch with its
    # own interpolant, so that no interpolant ever reaches across a gap.
    out = np.interp(grid, np.concatenate([p[0] for p in pieces]), np.concatenate([p[1] for p in pieces]))
    for tp, vp in pieces:
        inside = (grid >= tp[0]) & (grid <= tp[-1])
        out[inside] = _interpolant(tp, vp, interpolation)(grid[inside])
    gaps = []
    for (ta, _), (tb, _) in itertools.pairwise(pieces):
        t0, t1 = float(ta[-1]), float(tb[0])
        if t1 > grid[0] and t0 < grid[-1]:
            gaps.append(Gap(t0, t1, name))
            if gap_fill == "nan":
                out[(grid > t0) & (grid < t1)] = np.nan
    return out, gaps


def _grid(samples: Mapping[str, tuple[Float1D, Float1D]], rate_hz: float, t_start: float | None,
          t_end: float | None) -> Float1D:
    """The uniform grid over the channels' common span, or the requested part of it."""
    first = max(float(t[0]) for t, _ in samples.values())
    last = min(float(t[-1]) for t, _ in samples.values())
    t0 = first if t_start is None else float(t_start)
    t1 = last if t_end is None else float(t_end)
    if t0 < first or t1 > last:
        raise ValueError(f"requested span {t0=:.3f} s to {t1=:.3f} s lies outside the channels' "
                         f"overlap {first:.3f} s to {last:.3f} s")
    if not t1 > t0:
        raise ValueError(f"the span from {t0:.3f} s to {t1:.3f} s is empty")
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    return t0 + np.arange(n) / rate_hz


def resample(channels: Mapping[str, Channel], rate_hz: float, *, t_start: float | None = None,
             t_end: float | None = None, max_gap_s: float | None = None,
             interpolation: Interpolation = "makima", gap_fill: GapFill = "linear") -> Resampled:
    """Bring channels onto one uniform grid without shifting them in time.

    Parameters
    ----------
    channels : mapping of str to Channel
        The channels, keyed by the name they get in the result; each on its own clock.
    rate_hz : float
        Rate of the common grid [Hz], > 0.
    t_start, t_end : float, optional
        Span of the grid [s]; default the span where all channels have data. A requested
        span outside that overlap is an error.
    max_gap_s : float, optional
        Sample spacing above which a channel has a gap [s]; default three of the channel's
        own median sample intervals or two grid steps, whichever is longer.
    interpolation : {"makima", "pchip", "linear", "cubic"}
        Interpolant between (anti-aliased) samples; ``"makima"`` by default (see module).
    gap_fill : {"linear", "nan"}
        What the grid holds inside a gap: a straight line between the samples on either
        side (the default, so that transforms stay finite; the gap is still reported), or NaN.

    Returns
    -------
    Resampled
        Grid, values, provenance and gaps.
    """
    if not (rate_hz > 0 and np.isfinite(rate_hz)):
        raise ValueError(f"{rate_hz=} must be a positive finite rate [Hz]")
    if not channels:
        raise ValueError("no channels to resample")
    if interpolation not in _INTERPOLATORS:
        raise ValueError(f"Bad value of `interpolation`: {interpolation!r}. "
                         f"Valid options are {', '.join(_INTERPOLATORS)}")
    if max_gap_s is not None and not max_gap_s > 0:
        raise ValueError(f"{max_gap_s=} must be positive [s]")
    if gap_fill not in ("linear", "nan"):
        raise ValueError(f"Bad value of `gap_fill`: {gap_fill!r}. Valid options are linear, nan")
    samples = {name: _clean(ch) for name, ch in channels.items()}
    grid = _grid(samples, rate_hz, t_start, t_end)
    values, gaps = {}, []
    for name, (t, v) in samples.items():
        values[name], found = _onto_grid(name, t, v, grid, rate_hz, max_gap_s=max_gap_s,
                                         interpolation=interpolation, gap_fill=gap_fill)
        gaps.extend(found)
    return Resampled(time_s=grid, values=values, sources={k: c.source for k, c in channels.items()},
                     rate_hz=float(rate_hz), gaps=tuple(sorted(gaps)))

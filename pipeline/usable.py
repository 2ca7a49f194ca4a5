"""What part of a log can be used: channels and SYSID windows checked before the grid is built.

Logs written by other code (real firmware, other simulators, damaged files) hold things the
resampler and the detector refuse: a channel with one sample, time going backwards, a clock
that jumps by hours, a channel that stops mid-flight, a SYSID start with no end. Each is
turned here into a warning and a smaller usable part, so that a command reports what it
found instead of failing:

* samples are taken finite and in time order (``resample``'s own rule), and a channel with
  fewer than two is left out;
* a pause longer than ``CLOCK_JUMP_S`` in every core channel is a clock jump, not a gap:
  only the stretch holding most samples is used;
* the grid spans the time the core channels (alpha, q, de: those present) share; another
  channel that covers less than ``MIN_COVER`` of it is left out, so that it cannot shorten
  the record (the aircraft file's flight condition stands in for it);
* SYSID windows of no length are dropped, and those reaching past the grid are cut to it;
* alpha, q or de sampled too slowly for the short period (``slow_streams``: under
  ``RATE_PER_BAND_TOP`` times the top of the identification band, as 4 Hz telemetry is)
  is a reason the log cannot be identified; an optional output (``OPTIONAL_OUTPUTS``: nz)
  that slow is left out with a note (``drop_slow_outputs``), and alpha and q are fitted alone.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from indicial.ingest import REQUIRED, Channel
from indicial.ingest.signals.resample import usable_samples

from .settings_tables import BandOptions

#: A pause [s] longer than this in every core channel is taken as a clock jump (a reset or a
#: corrupted stamp), not as a gap in the flight: no aircraft log pauses all its sensors a minute.
CLOCK_JUMP_S = 60.0
#: A non-core channel must cover this share of the core channels' common span to be used [-].
MIN_COVER = 0.9
#: Outputs a fit adds where the log has them fast enough (the accelerometer's nz).
OPTIONAL_OUTPUTS = ("nz",)
#: Samples per second a core channel needs per hertz of the identification band's top [-]:
#: Nyquist at twice the band's top keeps aliased content out of the band, and the linear
#: interpolation onto the grid (a sinc^2 response) keeps >= 81 % of the amplitude at its top.
RATE_PER_BAND_TOP = 4.0
#: Share of that rate a stream may fall short by [-]: the median rate of a nominal 10 Hz stream
#: scheduled by an autopilot's loop drifts by a few per cent (e.g. 9.8 Hz), a 4 Hz one does not reach it.
RATE_SLACK = 0.05



def _times(n: int) -> str:
    return {1: "once", 2: "twice"}.get(n, f"{n} times")

@dataclass(frozen=True, kw_only=True)
class UsableChannels:
    """The channels to put on the grid, the span they share [s] (None: none) and what was done."""

    channels: Mapping[str, Channel]
    span_s: tuple[float, float] | None
    warnings: tuple[str, ...]


def _clip(ch: Channel, t: np.ndarray, v: np.ndarray, lo: float, hi: float) -> Channel:
    sel = (t >= lo) & (t <= hi)
    return dataclasses.replace(ch, time_s=t[sel], values=v[sel])


def usable_channels(channels: Mapping[str, Channel], t0_s: float) -> UsableChannels:
    """The usable part of ``channels`` (module notes); times in warnings are [s] from ``t0_s``."""
    warnings: list[str] = []
    kept: dict[str, Channel] = {}
    for k, ch in channels.items():
        t, v = usable_samples(ch)
        raw = ch.time_s[np.isfinite(ch.time_s)]
        back = int(np.count_nonzero(np.diff(raw) < 0))
        if back:
            warnings.append(f"time goes backwards {_times(back)} in {k} ({ch.source}); its samples are taken "
                            "in time order")
        if t.size < 2:
            warnings.append(f"{k} ({ch.source}) has {t.size} usable samples; not used")
            continue
        kept[k] = dataclasses.replace(ch, time_s=t, values=v)
    core: list[str] = [k for k in REQUIRED if k in kept] or list(kept)  # the grid is built around alpha, q, de
    if not core:
        return UsableChannels(channels={}, span_s=None, warnings=tuple(warnings))
    stamps = np.sort(np.concatenate([kept[k].time_s for k in core]))
    jumps = np.flatnonzero(np.diff(stamps) > CLOCK_JUMP_S)
    if jumps.size:
        edges = np.concatenate(([0], jumps + 1, [stamps.size]))
        best = int(np.argmax(np.diff(edges)))
        lo, hi = float(stamps[edges[best]]), float(stamps[edges[best + 1] - 1])
        share = 100.0 * (edges[best + 1] - edges[best]) / stamps.size
        warnings.append(f"the clock jumps {_times(jumps.size)} (first from {stamps[jumps[0]] - t0_s:.2f} s to "
                        f"{stamps[jumps[0] + 1] - t0_s:.2f} s); only {lo - t0_s:.2f}-{hi - t0_s:.2f} s is used "
                        f"({share:.0f} % of the samples)")
        for k in list(kept):
            clipped = _clip(kept[k], kept[k].time_s, kept[k].values, lo, hi)
            if clipped.time_s.size < 2:
                warnings.append(f"{k} ({clipped.source}) has no samples in {lo - t0_s:.2f}-{hi - t0_s:.2f} s; "
                                "not used")
                del kept[k]
            else:
                kept[k] = clipped
        core = [k for k in core if k in kept]
    first = max(float(kept[k].time_s[0]) for k in core)
    last = min(float(kept[k].time_s[-1]) for k in core)
    if not last > first:
        spans = ", ".join(f"{k} {kept[k].time_s[0] - t0_s:.2f}-{kept[k].time_s[-1] - t0_s:.2f} s" for k in core)
        warnings.append(f"{', '.join(core)} share no time span ({spans})")
        return UsableChannels(channels={k: kept[k] for k in core}, span_s=None, warnings=tuple(warnings))
    for k in [k for k in kept if k not in core]:
        t = kept[k].time_s
        cover = (min(float(t[-1]), last) - max(float(t[0]), first)) / (last - first)
        if cover < MIN_COVER:
            warnings.append(f"{k} ({kept[k].source}) covers only {t[0] - t0_s:.2f}-{t[-1] - t0_s:.2f} s of the "
                            f"{first - t0_s:.2f}-{last - t0_s:.2f} s that {', '.join(core)} share; not used")
            del kept[k]
    return UsableChannels(channels=kept, span_s=(first, last), warnings=tuple(warnings))


def usable_windows(windows: Sequence[tuple[float, float]], span_s: tuple[float, float],
                   t0_s: float) -> tuple[list[tuple[float, float]], list[str]]:
    """SYSID windows [s] with a length, cut to ``span_s``; and a warning for each one changed."""
    lo, hi = span_s
    out, warnings = [], []
    for a, b in windows:
        if not (np.isfinite(a) and np.isfinite(b) and b > a):
            warnings.append(f"a SYSID window at {a - t0_s:.2f} s has no length (a start with no end, as when a "
                            "log is cut); the elevator's activity is used there instead")
            continue
        a2, b2 = max(a, lo), min(b, hi)
        if not b2 > a2:
            warnings.append(f"the SYSID window {a - t0_s:.2f}-{b - t0_s:.2f} s lies outside the usable record "
                            f"{lo - t0_s:.2f}-{hi - t0_s:.2f} s; not used")
            continue
        if (a2, b2) != (a, b):
            warnings.append(f"the SYSID window {a - t0_s:.2f}-{b - t0_s:.2f} s is cut to the usable record, "
                            f"{a2 - t0_s:.2f}-{b2 - t0_s:.2f} s")
        out.append((float(a2), float(b2)))
    return out, warnings


def band_top_hz(band: BandOptions) -> float:
    """The highest frequency the identification may use [Hz]: the fixed band's top, else ``max_hz``."""
    return float(band.fixed_hz[1]) if band.fixed_hz is not None else float(band.max_hz)


def slow_streams(channels: Mapping[str, Channel], band: BandOptions) -> str | None:
    """Why the core channels are too slow for the band (see ``RATE_PER_BAND_TOP``), or None."""
    top = band_top_hz(band)
    need = RATE_PER_BAND_TOP * top
    slow = [(k, channels[k].rate_hz) for k in REQUIRED if k in channels and channels[k].time_s.size >= 2]
    slow = [(k, r) for k, r in slow if r < need * (1.0 - RATE_SLACK)]
    if not slow:
        return None
    found = ", ".join(f"{k} at {r:.3g} Hz" for k, r in slow)
    return (f"{found}: too slow for the short period; identification needs >= {need:.3g} Hz, "
            f"{RATE_PER_BAND_TOP:g} x the {top:.3g} Hz top of the identification band (the Nyquist frequency, "
            f"half the rate, must lie well above the band)")


def drop_slow_outputs(usable: UsableChannels, band: BandOptions) -> tuple[UsableChannels, list[str]]:
    """``usable`` without the optional outputs (nz) sampled under the core channels' rate rule
    (``RATE_PER_BAND_TOP`` x the band's top), and a note for each one left out."""
    need = RATE_PER_BAND_TOP * band_top_hz(band)
    slow = [k for k in OPTIONAL_OUTPUTS if k in usable.channels
            and usable.channels[k].rate_hz < need * (1.0 - RATE_SLACK)]
    if not slow:
        return usable, []
    notes = [f"{k} ({usable.channels[k].source}) at {usable.channels[k].rate_hz:.3g} Hz is too slow for the "
             f"{band_top_hz(band):.3g} Hz top of the band (>= {need:.3g} Hz needed); alpha and q are fitted without it"
             for k in slow]
    kept = {k: v for k, v in usable.channels.items() if k not in slow}
    return dataclasses.replace(usable, channels=kept), notes

"""tlog messages without a time field, put on the vehicle clock.

A tlog record's time is when the ground station read the packet, on the ground station's
clock. Messages that carry the autopilot's own clock (``time_boot_ms``, ``time_usec``:
``layout.CLOCKS``) are timed by it. The others (VFR_HUD, WIND, HEARTBEAT, STATUSTEXT) have
only the receive time, and receive times come in bursts: a telemetry radio collects what the
autopilot's stream scheduler wrote and sends it as one air packet, and the ground station
stamps each packet as it parses the burst, all within a millisecond or so. VFR_HUD sent at
a steady 4 Hz then arrives in bursts 100-250 ms apart; "receive time less the smallest
delay" puts it up to a burst interval late, with intervals from a millisecond to twice the
nominal: rates of 100 Hz and more, and a gap warning at every other burst.

The model. The vehicle's packets reach the file in the order they were sent (one link is a
FIFO), so a packet was sent no earlier than the timestamped packet that precedes it in the
file and no later than the one that follows it. Its receive time is ``send time + clock
offset + delay``, the delay is never less than the link's smallest, and the clock offset
drifts slowly (crystal and NTP: tens of ppm, 36 ms an hour at 10 ppm). Every timestamped
packet (an *anchor*: ``layout.CLOCKS``, including types read only for their clock) gives its
own ``receive time - vehicle time``, the offset plus its delay.

The lower envelope ``env(r)`` of those is the offset plus the smallest delay: their minimum
in bins of ``BIN_S`` of receive time, the running minimum over a bin and its two neighbours
(so it follows drift over half a minute), the nearest occupied bin where one is empty; only
occupied bins are kept, so a receive clock that jumps by days costs nothing. Where the
envelope stays within ``ENVELOPE_TOL_S`` (1 ms, the ms clock's count) of its minimum over
the whole log, that minimum is used throughout: the scatter of bin minima below the clocks'
resolution is sampling noise, not drift.

Two estimates of a packet's send time, received at ``r`` between anchors ``p`` (before it
in the file) and ``n`` (after it)::

    smooth     t = r - env(r)
    bracketed  t = clip(r - max(r_p - t_p, env(r)), t_p, t_n)

``smooth`` errs by the packet's own excess delay (its delay less the smallest): right when
each packet is stamped as it arrives (a millisecond or two), up to a whole burst interval
(100-250 ms) when a radio delivers in bursts. ``bracketed`` carries the delay of the packet
sent just before it, never less than the smallest, and stays in the FIFO bracket: in a burst
``r`` is within a millisecond of ``r_p`` and ``t`` is ``t_p``, the time of the packet the
scheduler wrote just before it, so it errs by at most the spacing of the anchors (a few ms
to a few tens of ms with ATTITUDE at 10-50 Hz), whatever the bursts. Each bin of receive
time uses the one whose typical error is smaller: ``bracketed`` where the anchors' mean
excess delay exceeds their mean spacing (a bursty or a badly jittered link), ``smooth``
elsewhere. ``smooth`` is kept where it holds so that logs from a clean link read as before:
``bracketed`` would be somewhat closer there too (on the synthetic writer's link, errors of
1.1 ms rms against 3.1 ms), but moving the sample log's VFR_HUD by milliseconds moves its
fits by up to 0.09 sigma and flips a verdict of the demo's ensemble.

Fitting a stream's nominal rate instead was rejected: ArduPilot's scheduler slips and skips
streams when the link is full, so the interval is not constant, and a fit would hide real
gaps. What no estimate recovers is where inside its bracket a packet of a burst was written.

Everything is numpy over the anchors and the queries; the Python loops run over message
types, not packets.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

#: receive-time bins of the lower envelope and of the burst test [s]; the running minimum spans three
BIN_S: Final = 10.0
#: an envelope that stays within this of its minimum over the whole log is that minimum [s]
ENVELOPE_TOL_S: Final = 1e-3
#: how a message without a time field was put on the vehicle clock (for provenance notes)
PLACED: Final = "time placed from the receive time and the timestamped packets around it"

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


@dataclass(frozen=True, kw_only=True)
class _Stream:
    """One timestamped type: file order, receive time [s], vehicle time [s]."""

    order: I64
    rx: F64
    t: F64


def _runs(b: I64) -> I64:
    """Where each run of equal bin numbers starts (one run per bin unless the receive clock steps back)."""
    return np.concatenate([[0], np.flatnonzero(np.diff(b)) + 1]).astype(np.int64)


@dataclass(frozen=True, kw_only=True)
class Anchors:
    """The timestamped packets of one system, per type, and per receive-time bin their lower
    envelope and whether the link is bursty there."""

    streams: tuple[_Stream, ...]
    rx0: float
    bins: I64  # occupied bin numbers, increasing
    env: F64  # the envelope at each occupied bin [s]
    bursty: npt.NDArray[np.bool_]  # excess delay larger than the spacing of the anchors

    @classmethod
    def of(cls, stamped: Sequence[tuple[Any, Any, Any]]) -> Anchors | None:
        """From (file order, receive time [s], vehicle time [s]) of each timestamped type;
        None when there is none."""
        streams = tuple(_Stream(order=np.asarray(o, np.int64), rx=np.asarray(r, np.float64),
                                t=np.asarray(t, np.float64)) for o, r, t in stamped if len(o))
        if not streams:
            return None
        rx0 = min(float(s.rx.min()) for s in streams)
        parts: list[tuple[I64, ...]] = []
        for s in streams:  # per run: bin, count, min/sum of receive-minus-vehicle time, first/last rx
            b = np.floor((s.rx - rx0) / BIN_S).astype(np.int64)
            first = _runs(b)
            d = s.rx - s.t
            parts.append((b[first], np.diff(np.append(first, b.size)), np.minimum.reduceat(d, first),
                          np.add.reduceat(d, first), np.minimum.reduceat(s.rx, first),
                          np.maximum.reduceat(s.rx, first)))
        run_bin, count, low, total, rx_lo, rx_hi = (np.concatenate(c) for c in zip(*parts))
        bins, where = np.unique(run_bin, return_inverse=True)
        per_bin = [np.full(bins.size, fill) for fill in (np.inf, 0.0, 0.0, np.inf, -np.inf)]
        for ufunc, acc, values in zip((np.minimum, np.add, np.add, np.minimum, np.maximum), per_bin,
                                      (low, total, count, rx_lo, rx_hi)):
            ufunc.at(acc, where, values)
        lowest, total_b, count_b, lo_b, hi_b = per_bin
        env = lowest.copy()  # a bin and its neighbours, where those are occupied
        adjacent = np.diff(bins) == 1
        env[1:] = np.where(adjacent, np.minimum(env[1:], lowest[:-1]), env[1:])
        env[:-1] = np.where(adjacent, np.minimum(env[:-1], lowest[1:]), env[:-1])
        if env.max() - env.min() <= ENVELOPE_TOL_S:  # no drift the clocks resolve: one offset
            env = np.full(bins.size, lowest.min())
        with np.errstate(divide="ignore", invalid="ignore"):
            spacing = np.where(count_b > 1, (hi_b - lo_b) / (count_b - 1), np.inf)
        bursty = total_b / count_b - env > spacing  # mean excess delay against the anchors' spacing
        return cls(streams=streams, rx0=rx0, bins=bins, env=env, bursty=bursty)

    def _bin(self, rx: F64) -> npt.NDArray[np.intp]:
        """The nearest occupied bin of each receive time ``rx`` [s]."""
        b = np.floor((rx - self.rx0) / BIN_S)
        i = np.clip(np.searchsorted(self.bins, b), 1, max(self.bins.size - 1, 1))
        lo = np.maximum(i - 1, 0)
        hi = np.minimum(i, self.bins.size - 1)
        return np.where(np.abs(self.bins[lo] - b) <= np.abs(self.bins[hi] - b), lo, hi)

    def envelope(self, rx: Any) -> F64:
        """The smallest receive-minus-vehicle time near each receive time ``rx`` [s]."""
        return self.env[self._bin(np.asarray(rx, np.float64))]

    def place(self, order: Any, rx: Any) -> F64:
        """Vehicle time [s] of packets with no time field, from their file order and receive
        time [s] (the module docstring's placement)."""
        order, rx = np.asarray(order, np.int64), np.asarray(rx, np.float64)
        where = self._bin(rx)
        smooth = rx - self.env[where]
        bursty = self.bursty[where]
        if not bursty.any():
            return smooth
        n = order.size
        prev_order, prev_t, prev_d = np.full(n, -1, np.int64), np.full(n, -np.inf), np.full(n, -np.inf)
        next_order, next_t = np.full(n, np.iinfo(np.int64).max), np.full(n, np.inf)
        for s in self.streams:  # the nearest anchor before and after each packet in the file
            k = np.searchsorted(s.order, order)
            p = np.maximum(k - 1, 0)
            better = (k > 0) & (s.order[p] > prev_order)
            prev_order = np.where(better, s.order[p], prev_order)
            prev_t = np.where(better, s.t[p], prev_t)
            prev_d = np.where(better, s.rx[p] - s.t[p], prev_d)
            q = np.minimum(k, s.order.size - 1)
            better = (k < s.order.size) & (s.order[q] < next_order)
            next_order = np.where(better, s.order[q], next_order)
            next_t = np.where(better, s.t[q], next_t)
        carried = np.minimum(rx - prev_d, smooth)  # the previous anchor's delay, at least the smallest
        bracketed = np.maximum(np.minimum(carried, next_t), prev_t)  # the earlier neighbour wins a crossed bracket
        return np.where(bursty, bracketed, smooth)

"""What ``live`` keeps of the stream: the whole of it in a tlog, the last minutes in a bounded ring.

The tlog is the flight: every packet received, as received, in pymavlink's tlog format (an 8-byte
big-endian receive time [us], then the raw packet), flushed at least every ``FLUSH_S`` and closed on
any exit, so that ``identify`` reads afterwards what ``live`` saw. The ring is what identification
reads during the flight: the last ``span_s`` seconds of the vehicle's clock and at most
``max_packets``, so that memory does not grow with flight time. The parameters (``PARAM_VALUE``)
are kept apart, the latest of each name: they arrive once, at the start, and every snapshot needs
them (the elevator's PWM mapping).
"""

from __future__ import annotations

import struct
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Final

#: the recorder flushes at least this often [s of wall time]: a crash loses no more
FLUSH_S: Final = 0.1
#: a vehicle clock that steps back by more than this is a reboot or a looped replay [s]
CLOCK_STEP_S: Final = 5.0


class TlogRecorder:
    """Appends packets to a tlog (``write``), writing them out at least every ``FLUSH_S``; ``close`` on every exit.

    The file is unbuffered and the records are gathered here and written whole, with one ``write`` call per
    flush: a buffered writer would cut a record where its buffer fills, and a process killed then would leave
    half a record at the end of the flight.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.packets = 0
        self.bytes = 0
        self._fh: IO[bytes] | None = path.open("xb", buffering=0)  # never over a flight already recorded
        self._pending = bytearray()
        self._flushed = time.monotonic()
        self._lock = threading.Lock()

    def write(self, stamp_us: int, raw: bytes) -> None:
        with self._lock:
            if self._fh is None:
                return
            self._pending += struct.pack(">Q", stamp_us) + raw
            self.packets += 1
            self.bytes += 8 + len(raw)
            if (now := time.monotonic()) - self._flushed >= FLUSH_S:
                self._write_out()
                self._flushed = now

    def _write_out(self) -> None:
        if self._fh is not None and self._pending:
            data, done = bytes(self._pending), 0
            self._pending.clear()
            while done < len(data):  # a regular file takes it in one call; a short write is finished, not dropped
                done += self._fh.write(data[done:]) or 0

    def flush(self) -> None:
        with self._lock:
            self._write_out()

    def close(self) -> None:
        with self._lock:
            if self._fh is not None:
                self._write_out()
                self._fh.close()
                self._fh = None


def recording_path(out_dir: Path, stamp: float | None = None) -> Path:
    """``out_dir/live-YYYYmmdd-HHMMSS.tlog`` (UTC), with a suffix when that name is taken."""
    name = time.strftime("live-%Y%m%d-%H%M%S", time.gmtime(time.time() if stamp is None else stamp))
    path = out_dir / f"{name}.tlog"
    k = 1
    while path.exists():
        path = out_dir / f"{name}-{k}.tlog"
        k += 1
    return path


@dataclass(frozen=True, kw_only=True)
class RingStats:
    packets: int
    span_s: float
    max_packets_seen: int
    pruned: int
    resets: int


class Ring:
    """The last ``span_s`` seconds of the stream on the vehicle's clock, at most ``max_packets`` packets.

    Each packet is kept with the vehicle time last seen when it arrived (packets without a clock of
    their own, VFR_HUD, HEARTBEAT, are aged with their neighbours) and its receive time.
    """

    def __init__(self, span_s: float, max_packets: int) -> None:
        self.span_s = span_s
        self._items: deque[tuple[float, int, bytes]] = deque(maxlen=max_packets)
        self._params: dict[str, tuple[int, bytes]] = {}
        self._lock = threading.Lock()
        self._latest = float("-inf")
        self.pruned = 0
        self.resets = 0
        self.max_seen = 0
        #: bumped on every reset: a snapshot's records from before it are of another clock
        self.epoch = 0

    def add(self, vehicle_s: float | None, stamp_us: int, raw: bytes, param: str | None = None) -> None:
        with self._lock:
            if param is not None:
                self._params[param] = (stamp_us, raw)
                return
            if vehicle_s is not None:
                if self._latest == float("-inf") and self._items:  # packets before the first clock: aged from it
                    self._items = deque(((vehicle_s, s, r) for _, s, r in self._items), maxlen=self._items.maxlen)
                if vehicle_s < self._latest - CLOCK_STEP_S:  # reboot or loop: the old clock's data are another flight
                    self._items.clear()
                    self.resets += 1
                    self.epoch += 1
                    self._latest = vehicle_s
                self._latest = max(self._latest, vehicle_s)
            if len(self._items) == self._items.maxlen:
                self.pruned += 1
            self._items.append((self._latest, stamp_us, raw))
            while self._items and self._items[0][0] < self._latest - self.span_s:
                self._items.popleft()
                self.pruned += 1
            self.max_seen = max(self.max_seen, len(self._items))

    @property
    def latest_s(self) -> float:
        return self._latest

    def __len__(self) -> int:
        return len(self._items)

    def stats(self) -> RingStats:
        with self._lock:
            span = self._items[-1][0] - self._items[0][0] if self._items else 0.0
            return RingStats(packets=len(self._items), span_s=span, max_packets_seen=self.max_seen,
                             pruned=self.pruned, resets=self.resets)

    def snapshot(self) -> tuple[bytes, bool, int]:
        """The ring as a tlog (the parameters first, at the first packet's receive time), whether anything
        has left it (a pruned ring is a later stretch of the flight), and its epoch."""
        with self._lock:
            items = list(self._items)
            params = list(self._params.values())
            pruned, epoch = self.pruned > 0 or self.resets > 0, self.epoch
        if not items:
            return b"", pruned, epoch
        first = items[0][1]
        head = b"".join(struct.pack(">Q", min(first, s)) + raw for s, raw in params)
        return head + b"".join(struct.pack(">Q", s) + raw for _, s, raw in items), pruned, epoch


__all__ = ["Ring", "RingStats", "TlogRecorder", "recording_path"]

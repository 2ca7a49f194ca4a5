"""Finding every record of a tlog: with numpy for a clean file, else a sequential walk
that resynchronises after damage and reports it."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ...errors import DamagedLog
from ...flightlog import LogIssue
from ..records import follow_chain
from .layout import MIN_HEAD, RESYNC_SCAN, RESYNC_WINDOW_US, V1, V2, sniff


def _record_end(buf: bytes, pos: int) -> int:
    """End of the record at ``pos`` from its header, or -1 when no MAVLink packet starts there."""
    n = len(buf)
    if pos + MIN_HEAD > n:
        return -1
    magic = buf[pos + 8]
    if magic == V2:
        return pos + 8 + 12 + buf[pos + 9] + (13 if buf[pos + 10] & 1 else 0)
    if magic == V1:
        return pos + 8 + 8 + buf[pos + 9]
    return -1


def _run(buf: bytes, pos: int, starts: list[int]) -> int:
    """Walk records while each one starts a MAVLink packet and fits in the file
    (``_record_end`` inlined: this loop runs once per record)."""
    n, app = len(buf), starts.append
    while pos + MIN_HEAD <= n:
        magic = buf[pos + 8]
        if magic == V2:
            end = pos + 20 + buf[pos + 9] + (13 if buf[pos + 10] & 1 else 0)
        elif magic == V1:
            end = pos + 16 + buf[pos + 9]
        else:
            return pos
        if end > n:
            return pos
        app(pos)
        pos = end
    return pos


def _stamp(buf: bytes, pos: int) -> int:
    return int.from_bytes(buf[pos:pos + 8], "big")


def _resync(buf: bytes, pos: int, last_us: int) -> int | None:
    """The next record start after ``pos``: a packet magic, a receive time within 3 days of
    ``last_us``, and a following record (or the end of the file).

    The magic bytes are searched window by window, so that a file damaged in many places
    costs time in proportion to its size, not to its size times the number of places.
    """
    n = len(buf)
    data = np.frombuffer(buf, np.uint8)
    for first in range(pos + 9, n, RESYNC_SCAN):  # byte 8 of a record at pos + 1 onwards
        window = data[first:first + RESYNC_SCAN]
        for cand in (np.flatnonzero((window == V2) | (window == V1)) + first - 8).tolist():
            end = _record_end(buf, cand)
            if 0 < end <= n and abs(_stamp(buf, cand) - last_us) <= RESYNC_WINDOW_US:
                if end == n or (0 < _record_end(buf, end) and abs(_stamp(buf, end) - last_us) <= RESYNC_WINDOW_US):
                    return cand
    return None


def tile_records(buf: bytes) -> npt.NDArray[np.int64] | None:
    """Record starts found with numpy when the records chain cleanly from byte 0 to the end.

    Every byte 8 after which a packet magic stands is a candidate; ``follow_chain`` keeps
    the chain from byte 0. None when it does not end exactly at the end of the file.
    """
    data = np.frombuffer(buf, np.uint8)
    magic = data[8:data.size - 1]
    cand = np.flatnonzero((magic == V2) | (magic == V1)).astype(np.int64)
    cand = cand[cand + MIN_HEAD <= data.size]
    plen = data[cand + 9].astype(np.int64)
    ends = np.where(data[cand + 8] == V2, cand + 20 + plen + 13 * (data[cand + 10] & 1), cand + 16 + plen)
    chain = follow_chain(cand, ends, data.size)
    return None if chain is None else cand[chain]


def index_records(buf: bytes, path: str) -> tuple[npt.NDArray[np.int64], list[LogIssue]]:
    """Start of every record, and what went wrong on the way."""
    if not sniff(buf[:9]):
        raise DamagedLog(path, f"not a tlog: it starts {buf[:9].hex(' ') or 'empty'}, not a Unix time [us] "
                         "and a MAVLink packet", offset=0)
    tiled = tile_records(buf)
    return (tiled, []) if tiled is not None else walk_records(buf)


def walk_records(buf: bytes) -> tuple[npt.NDArray[np.int64], list[LogIssue]]:
    """The sequential walk: resynchronises after damage and reports it."""
    starts: list[int] = []
    issues: list[LogIssue] = []
    n, pos = len(buf), 0
    while (pos := _run(buf, pos, starts)) < n:
        end = _record_end(buf, pos)
        if pos + MIN_HEAD > n or end > n:
            issues.append(LogIssue(kind="truncated", offset=pos, message=f"last record cut after {n - pos} bytes"))
            break
        nxt = _resync(buf, pos, _stamp(buf, starts[-1]) if starts else _stamp(buf, 0))
        issues.append(LogIssue(kind="corrupt", offset=pos, message=(
            f"{(nxt or n) - pos} bytes that are not records skipped")))
        if nxt is None:
            break
        pos = nxt
    return np.asarray(starts, dtype=np.int64), issues

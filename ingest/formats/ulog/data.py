"""The numpy reader of a ULog data section: one walk over the records, one gather per topic.

The walk is the only per-record Python: it follows the 3-byte headers from record to record
and keeps each record's offset. Everything else works on the array of offsets: the type and
msg_id of every record are read with one fancy index each, the data records ('D') of each
requested subscription are copied out with one fancy index of a structured view of the file
(a view with a stride of one byte, so that any offset starts a record), and the other records
(subscriptions, logged strings, parameters, dropouts; a few hundred in a log) are decoded
one at a time (``messages``).

It reads what pyulog reads, as pyulog reads it, and no more: appended-data segments, a
subscription replaced by a later one to the same msg_id, dropouts stamped with the newest
timestamp of a subscribed topic. Where pyulog would find corruption or stop early it raises
``NotClean`` and ``read.py`` hands the file to the guarded pyulog reader instead.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from .definitions import SYNC
from .messages import Definitions, Layout, NotClean, info, layout, resolvable, text

_D, _S, _A, _L, _C, _O, _P, _I, _M, _Q = (ord(c) for c in "DSALCOPIMQ")
#: hostile-input bounds of the walk, far above any log (which has a data record per 13 bytes at
#: the most, a 'D' in a payload every few hundred bytes, and a few thousand other records an hour);
#: past them the file goes to the guarded pyulog reader, which walks it in constant memory
_MAX_DENSITY: Final = 4  # at most one byte 'D' in this many
_MAX_STEPPED: Final = 200_000


@dataclass(frozen=True, kw_only=True)
class TopicData:
    """One subscription's records: pyulog's ``ULog.Data`` as arrays."""

    name: str
    multi_id: int
    msg_id: int
    records: np.ndarray  # structured, one row per record


@dataclass(frozen=True, kw_only=True)
class Dropout:
    timestamp: int  # [us], the newest timestamp of a subscribed topic before it, as pyulog stamps it
    duration: int  # [ms]


@dataclass(frozen=True, kw_only=True)
class LoggedText:
    timestamp: int  # [us]
    level: int
    message: str
    tag: int | None = None  # tagged logging ('C')


@dataclass(frozen=True, kw_only=True)
class ParsedULog:
    """What pyulog's ``ULog`` holds after a parse, for the parts a FlightLog and its checks use."""

    data: list[TopicData]  # sorted by (name, multi_id), as pyulog's data_list
    logged: list[LoggedText]  # 'L', in file order
    tagged: dict[int, list[LoggedText]]  # 'C' by tag, tags in order of first appearance
    dropouts: list[Dropout]
    changed_parameters: list[tuple[int, str, Any]]
    initial_parameters: Mapping[str, Any]
    complete_end: int  # end of the last complete read (pyulog's file position when it stopped)
    subscribed_fields: int = field(default=0)  # fields pyulog expands over all subscriptions


def walk_fast(buf: bytes, u8: np.ndarray, pos: int, until: int) -> tuple[np.ndarray, int, int]:
    """``walk``, with the runs of data records followed in numpy.

    Every byte 'D' of the range whose header points at another such byte is a candidate
    start (a 'D' inside a payload rarely does); a candidate whose
    header points at the next candidate links to it. From a record the walk has reached, a
    run of links is taken whole: each link is exactly the step ``walk`` would make. Between
    runs (other record types, the last data record before one, a run broken by a candidate
    inside a payload) ``walk`` steps one record in Python. The result is what ``walk``
    gives, with a few Python steps per run instead of one per record.
    """
    size = len(buf)
    until = min(until, size)
    if until - pos < 3:
        starts, stop, complete = walk(buf, pos, until)
        return np.array(starts, np.int64), stop, complete
    start = pos
    is_cand = u8[pos + 2:until] == _D  # is_cand[p - start]: a 'D' record could start at p
    if np.count_nonzero(is_cand) > (until - pos) // _MAX_DENSITY + 1000:
        raise NotClean("more bytes 'D' than a log holds")  # keeps the candidate arrays within 4x the file
    cand = np.flatnonzero(is_cand)
    nxt = cand + 3 + _u16(buf, cand + pos)
    keep = np.take(is_cand, nxt, mode="clip") & (nxt + 3 <= until - pos)  # offsets relative to pos
    cand, nxt = cand[keep] + pos, nxt[keep] + pos
    # runs: candidates linked each to the next, ending where the next record is not the next candidate
    ends = np.flatnonzero(np.append(nxt[:-1] != cand[1:], True)) if cand.size else np.zeros(0, np.int64)
    firsts = np.append(0, ends[:-1] + 1) if cand.size else ends
    runs = dict(zip(cand[firsts].tolist(), zip(firsts.tolist(), (ends + 1).tolist(), nxt[ends].tolist())))
    parts: list[np.ndarray] = []  # the walk in order: runs of candidates, other records one by one
    stepped = 0
    while True:
        run = runs.get(pos)
        if run is None and pos + 3 <= until and is_cand[pos - start]:
            # rare: a run entered past its first candidate (one inside a payload before it)
            i = int(cand.searchsorted(pos))
            if i < cand.size and cand[i] == pos:
                e = int(ends[ends.searchsorted(i)])
                run = (i, e + 1, int(nxt[e]))
        if run is not None:
            parts.append(cand[run[0]:run[1]])
            pos = run[2]
            continue
        if pos + 3 > size:
            return _joined(parts), pos, pos
        step = pos + 3 + (buf[pos] | buf[pos + 1] << 8)
        if step > size:
            return _joined(parts), pos, pos + 3
        if step > until:
            return _joined(parts), pos, step
        parts.append(np.array([pos], np.int64))
        stepped += 1
        if stepped > _MAX_STEPPED:
            raise NotClean("too many records outside runs of data")  # each costs ~100 bytes here
        pos = step


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0, np.int64)


def walk(buf: bytes, pos: int, until: int) -> tuple[list[int], int, int]:
    """Offsets of the records from ``pos`` that end at or before ``until``.

    Returns (offsets, where the walk stopped, end of the furthest complete read), the last as
    pyulog's reads leave it: a record that crosses ``until`` is read whole, then dropped; a
    record cut by the end of the file leaves its header read.
    """
    size = len(buf)
    starts: list[int] = []
    append = starts.append
    while pos + 3 <= size:
        nxt = pos + 3 + (buf[pos] | buf[pos + 1] << 8)
        if nxt > size:
            return starts, pos, pos + 3
        if nxt > until:
            return starts, pos, nxt
        append(pos)
        pos = nxt
    return starts, pos, pos


@dataclass(frozen=True)
class _Subscription:
    name: str
    multi_id: int
    msg_id: int
    layout: Layout


def _u16(buf: bytes, at: np.ndarray) -> np.ndarray:
    """The little-endian uint16 at each offset ``at`` of ``buf`` (a view with a one-byte stride)."""
    if at.size == 0 or len(buf) < 2:
        return np.zeros(0, np.uint16)
    return np.ndarray((len(buf) - 1,), dtype="<u2", buffer=buf, strides=(1,))[at]


def _sizes(buf: bytes, seg: np.ndarray) -> np.ndarray:
    """Payload size of each record of a walk: the gap to the next record less its header
    (each record of a walk starts where the one before it ends), and the last one's."""
    if seg.size == 0:
        return np.zeros(0, np.int64)
    last = int(seg[-1])
    return np.append(np.diff(seg) - 3, buf[last] | buf[last + 1] << 8)


def _gather(buf: bytes, dtype: np.dtype, at: np.ndarray) -> np.ndarray:
    """Rows of ``dtype`` starting at the byte offsets ``at`` of ``buf``, copied in one fancy index.

    The view has a stride of one byte, so that every offset starts a row; its items are
    opaque (void) so that numpy copies each row whole rather than field by field (12x faster).
    """
    n = len(buf) - dtype.itemsize + 1
    if at.size == 0 or n <= 0:
        return np.zeros(0, dtype)
    view = np.ndarray((n,), dtype=np.dtype((np.void, dtype.itemsize)), buffer=buf, strides=(1,))
    return view[at].view(dtype)


def _segments(buf: bytes, u8: np.ndarray, defs: Definitions) -> tuple[list[np.ndarray], int]:
    """The record starts of the segments pyulog reads (to each appended-data offset, then from the last
    to the end), and the end of the last complete record."""
    size = len(buf)
    segments: list[np.ndarray] = []
    pos, complete = defs.data_start, 0
    if pos + 3 <= size and pos + 3 + (buf[pos] | buf[pos + 1] << 8) > size:
        raise NotClean("the first data message is cut")  # pyulog then seeks to before it
    for off in defs.appended_offsets:
        if not defs.data_start <= off <= size:
            raise NotClean(f"appended-data offset {off} outside the file")
        starts, _, done = walk_fast(buf, u8, pos, off)
        segments.append(starts)
        complete, pos = max(complete, done), off
    starts, pos, done = walk_fast(buf, u8, pos, size)
    segments.append(starts)
    return segments, max(complete, done)


@dataclass
class _Other:
    """What the records other than data and subscriptions hold (a few hundred in a log, decoded one at a time)."""

    logged: list[LoggedText] = field(default_factory=list)
    tagged: dict[int, list[LoggedText]] = field(default_factory=dict)
    dropouts_at: list[tuple[int, int]] = field(default_factory=list)  # (record index in the whole walk, duration)
    params_at: list[tuple[int, str, Any]] = field(default_factory=list)  # (record index, key, value)

    def read(self, kind: int, at: int, n: int, payload: bytes, index: int) -> None:
        """Decode the record of type ``kind`` at offset ``at`` (``n`` bytes of ``payload`` declared), the
        ``index``-th of the whole walk."""
        if kind == _L:
            if n < 9:
                raise NotClean("short logging message")
            self.logged.append(LoggedText(timestamp=int.from_bytes(payload[1:9], "little"), level=payload[0],
                                          message=text(payload[9:])))
        elif kind == _C:
            if n < 11:
                raise NotClean("short tagged logging message")
            tag = payload[1] | payload[2] << 8
            self.tagged.setdefault(tag, []).append(LoggedText(
                timestamp=int.from_bytes(payload[3:11], "little"), level=payload[0], message=text(payload[11:]),
                tag=tag))
        elif kind == _O:
            if n != 2:
                raise NotClean("dropout message of the wrong size")
            self.dropouts_at.append((index, payload[0] | payload[1] << 8))
        elif kind == _P:
            _, key, value = info(payload)
            self.params_at.append((index, key, value))
        elif kind == _I:
            info(payload)
        elif kind == _M:
            info(payload, multiple=True)
        elif kind == _Q:
            if n < 1:
                raise NotClean("empty default-parameter message")
            info(payload[1:])
        elif kind == 0 or n == 0 or n > 10000:
            raise NotClean(f"corrupt message header (type {kind}) at offset {at}")
        elif n >= len(SYNC) and SYNC in payload:
            raise NotClean(f"sync bytes inside an unknown message at offset {at}")  # pyulog resyncs there


def parse_data(buf: bytes, defs: Definitions, topics: Collection[str] | None,
               field_costs: Mapping[str, int]) -> ParsedULog:
    """Read the data section of ``buf`` (a whole ULog file) as pyulog does, for ``topics`` (None: all)."""
    u8 = np.frombuffer(buf, np.uint8)
    wanted = None if topics is None else set(topics)
    segments, complete = _segments(buf, u8, defs)
    resolved: dict[str, bool] = {}
    layouts: dict[str, Layout] = {}
    filtered_at: dict[int, int] = {}  # msg_id -> index (in the whole walk) of its first filtered 'A'
    found: list[tuple[int, _Subscription, np.ndarray]] = []
    other = _Other()
    ts_parts: list[np.ndarray] = []  # per segment: the uint64 timestamp of each subscribed data record, else 0
    expanded = 0
    if segments[0].size and buf[int(segments[0][0]) + 2] == _A:  # pyulog's definitions loop reads it too
        at = int(segments[0][0])
        expanded += field_costs.get(text(buf[at + 6:at + 3 + _size(buf, at)]), 1)
    # pyulog stamps dropouts and parameter changes with the newest data timestamp before them
    seg_types = [u8[seg + 2] for seg in segments]
    stamps = any(bool(np.any((t == _O) | (t == _P))) for t in seg_types)
    base = 0
    for seg, types in zip(segments, seg_types):
        sizes = _sizes(buf, seg)
        events: dict[int, list[tuple[int, _Subscription]]] = {}  # msg_id -> its subscriptions in this segment
        for k in np.flatnonzero((types != _D) & (types != _S)).tolist():
            at, kind, n = int(seg[k]), int(types[k]), int(sizes[k])
            payload = buf[at + 3:at + 3 + n]
            if kind == _A:
                if n < 3:
                    raise NotClean("short subscription message")
                multi_id, msg_id, name = payload[0], payload[1] | payload[2] << 8, text(payload[3:])
                expanded += field_costs.get(name, 1)
                if expanded > _MAX_EXPANDED:
                    _over_budget(buf, u8, defs, seg, types, sizes, k)
                if not resolvable(name, defs.formats, resolved):
                    raise NotClean(f"subscription to {name!r} of unknown format")
                if wanted is None or name in wanted:
                    if name not in layouts:
                        layouts[name] = layout(name, defs.formats)
                    events.setdefault(msg_id, []).append((k, _Subscription(name, multi_id, msg_id, layouts[name])))
                else:
                    filtered_at.setdefault(msg_id, base + k)
            else:
                other.read(kind, at, n, payload, base + k)
        seg_data, seg_ts = _data_records(buf, u8, seg, types, sizes, events, filtered_at, base, stamps)
        ts_parts.append(seg_ts)
        # pyulog empties its subscriptions at the end of each segment, last key (by first subscription) first
        first = {msg_id: subs[0][0] for msg_id, subs in events.items()}
        found += sorted(((first[sub.msg_id], sub, rows) for sub, rows in seg_data), key=lambda fsr: -fsr[0])
        base += seg.size
    data = sorted((TopicData(name=sub.name, multi_id=sub.multi_id, msg_id=sub.msg_id, records=rows)
                   for _, sub, rows in found), key=lambda d: (d.name, d.multi_id))
    ts = np.concatenate(ts_parts) if ts_parts else np.zeros(0, np.uint64)
    last = np.maximum.accumulate(np.maximum(ts, np.uint64(defs.start_timestamp))) if stamps and ts.size else ts

    def stamp(k: int) -> int:
        return int(last[k - 1]) if k > 0 else defs.start_timestamp

    return ParsedULog(data=data, logged=other.logged, tagged=other.tagged,
                      dropouts=[Dropout(timestamp=stamp(k), duration=d) for k, d in other.dropouts_at],
                      changed_parameters=[(stamp(k), key, v) for k, key, v in other.params_at],
                      initial_parameters=defs.initial_parameters, complete_end=complete, subscribed_fields=expanded)


_MAX_EXPANDED: Final = 1 << 18  # read._MAX_SUBSCRIBED_FIELDS (kept equal by a test)


class Expanded(Exception):
    """The subscriptions expand into more fields than the guarded reader lets pyulog expand:
    it would stop pyulog at the end of this message (``offset``)."""

    def __init__(self, offset: int) -> None:
        super().__init__(offset)
        self.offset = offset


def _over_budget(buf: bytes, u8: np.ndarray, defs: Definitions, seg: np.ndarray, types: np.ndarray,
                 sizes: np.ndarray, k: int) -> None:
    """Raise ``Expanded`` where the guarded reader would stop pyulog (at record ``k``), when it
    is sure to: pyulog read everything before it as the walk did (no appended segments, no
    data message too short for its msg_id, at which pyulog stops), and the guard counted only
    subscriptions (it also counts after any 3-byte read whose last byte is 'A'). Else NotClean."""
    before = slice(0, k)
    if (defs.appended_offsets or defs.odd_reads or np.any((types[before] == _D) & (sizes[before] < 2))
            or np.any((sizes[before] == 3) & (u8[seg[before] + 5] == _A))):
        raise NotClean("many subscribed fields")
    raise Expanded(int(seg[k]) + 3 + int(sizes[k]))


def _size(buf: bytes, at: int) -> int:
    return int(buf[at] | buf[at + 1] << 8)


def _data_records(buf: bytes, u8: np.ndarray, seg: np.ndarray, types: np.ndarray, sizes: np.ndarray,
                  events: Mapping[int, list[tuple[int, _Subscription]]], filtered_at: Mapping[int, int],
                  base: int, stamps: bool) -> tuple[list[tuple[_Subscription, np.ndarray]], np.ndarray]:
    """The data records of one segment, by subscription, and the timestamp pyulog reads from each
    record of the segment (0 for records that are not subscribed data; all 0 unless ``stamps``).

    A record belongs to the last subscription to its msg_id before it; only the last
    subscription of a segment keeps its records (pyulog's dict replaces the earlier ones).
    Records with no subscription are skipped where the msg_id was filtered before them.
    """
    ts = np.zeros(seg.size, np.uint64)
    is_d = types == _D
    if np.any(is_d & (sizes < 2)):
        raise NotClean("data message without a msg_id")
    d_idx = np.flatnonzero(is_d)
    msg_ids = _u16(buf, seg[d_idx] + 3)
    out: list[tuple[_Subscription, np.ndarray]] = []
    order = np.argsort(msg_ids, kind="stable")  # radix sort (uint16): each msg_id's records together, in order
    counts = np.bincount(msg_ids) if msg_ids.size else np.zeros(0, np.int64)
    bounds = np.append(0, np.cumsum(counts))
    for msg_id in np.flatnonzero(counts).tolist():
        rows = d_idx[order[bounds[msg_id]:bounds[msg_id + 1]]]  # indices into seg, increasing
        subs = events.get(msg_id, [])
        simple = len(subs) == 1 and subs[0][0] < rows[0]  # the usual case: one subscription, before its data
        if simple:
            which = np.zeros(rows.size, np.int64)
        else:
            which = np.searchsorted(np.array([k for k, _ in subs], dtype=np.int64), rows, side="right") - 1
        orphans = rows[which < 0]
        if orphans.size and not (msg_id in filtered_at and filtered_at[msg_id] < base + int(orphans[0])):
            raise NotClean(f"data for msg_id {msg_id} without a subscription")  # pyulog warns of corruption
        for e, (_, sub) in enumerate(subs):
            mine = rows if simple else rows[which == e]
            if not mine.size:
                continue
            if np.any(sizes[mine] - 2 != sub.layout.dtype.itemsize):
                raise NotClean(f"data of {sub.name!r} of the wrong size")  # pyulog skips and flags them
            at = seg[mine] + 5
            if stamps:
                ts[mine] = _gather(buf, np.dtype("<u8"), at + sub.layout.timestamp_offset)
            if e == len(subs) - 1:
                out.append((sub, _gather(buf, sub.layout.dtype, at)))
    return out, ts

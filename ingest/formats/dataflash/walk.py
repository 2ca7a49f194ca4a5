"""Finding every record of a DataFlash log: with numpy for a clean file, else a sequential
walk that checks every header, resynchronises after damage and flags a truncated tail.
Every FMT is validated either way."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ...errors import DamagedLog
from ...flightlog import LogIssue
from ..records import follow_chain
from .layout import FMT_FMT, FMT_HEAD, FMT_LENGTH, FMT_TYPE, MAGIC, Format, parse_fmt


@dataclass(frozen=True, kw_only=True)
class Walk:
    """Where every record starts, its type, the formats, and what went wrong."""

    starts: npt.NDArray[np.int64]
    types: npt.NDArray[np.uint8]
    formats: Mapping[int, Format]
    issues: tuple[LogIssue, ...]
    partial: bool

    def offsets(self, mtype: int) -> npt.NDArray[np.int64]:
        return self.starts[self.types == mtype]


def _run(buf: bytes, pos: int, lengths: list[int], starts: list[int]) -> int:
    """Walk well-formed records of known, non-FMT types; stop at anything else."""
    n, app = len(buf), starts.append
    while pos + 3 <= n:
        if buf[pos] != 0xA3 or buf[pos + 1] != 0x95:
            return pos
        mtype = buf[pos + 2]
        length = lengths[mtype]
        if length == 0 or mtype == FMT_TYPE or pos + length > n:
            return pos
        app(pos)
        pos += length
    return pos


def _resync(buf: bytes, pos: int, lengths: list[int]) -> int | None:
    """The next offset after ``pos`` where a known record starts and is followed by another
    record or the end of the file; None when there is none."""
    n = len(buf)
    while (pos := buf.find(MAGIC, pos + 1)) != -1 and pos + 3 <= n:
        length = lengths[buf[pos + 2]]
        end = pos + length
        if length and (end == n or (end + 3 <= n and buf[end:end + 2] == MAGIC and lengths[buf[end + 2]])):
            return pos
    return None


def index_records(buf: bytes, path: str) -> Walk:
    """Index every record of a DataFlash log, validating FMTs and noting damage."""
    if not buf:
        raise DamagedLog(path, "empty file", offset=0)
    if buf[:3] != FMT_HEAD:
        raise DamagedLog(path, f"not a DataFlash log: it starts {buf[:4].hex(' ')}, not a FMT record (a3 95 80)",
                         offset=0)
    if len(buf) < FMT_LENGTH:
        raise DamagedLog(path, f"truncated: {len(buf)} bytes, less than its first FMT record", offset=0)
    return _tile(buf, path) or walk_records(buf, path)


def _candidate_formats(buf: bytes, data: npt.NDArray[np.uint8], at: npt.NDArray[np.int64],
                       path: str) -> dict[int, tuple[int, Format]] | None:
    """{type: (offset, format)} from every FMT-looking header, or None if any is unusable
    or two disagree (then only the sequential walk can tell which ones are records)."""
    found: dict[int, tuple[int, Format]] = {FMT_TYPE: (0, FMT_FMT)}
    for pos in at.tolist():
        if pos + FMT_LENGTH > data.size:
            return None
        try:
            fmt = parse_fmt(buf, pos, path)
        except DamagedLog:
            return None
        old = found.get(fmt.type)
        if old is not None and old[1] != fmt:
            return None
        found.setdefault(fmt.type, (pos, fmt))
    return found


def _tile(buf: bytes, path: str) -> Walk | None:
    """The record walk done with numpy, for a file that is one clean chain of records.

    Every ``A3 95`` of a known type is a candidate (some are bytes inside payloads); the
    records are the chain of candidates from byte 0 (``follow_chain``). It is accepted only
    if it ends exactly at the end of the file, every FMT-looking header is on it and each
    type follows its FMT: then it is the chain the sequential walk would find. Otherwise
    None, and the sequential walk runs.
    """
    data = np.frombuffer(buf, np.uint8)
    a3 = np.flatnonzero(data[:-2] == 0xA3)
    cand = a3[data[a3 + 1] == 0x95]
    types = data[cand + 2]
    fmt_at = cand[types == FMT_TYPE]
    formats = _candidate_formats(buf, data, fmt_at, path)
    if formats is None:
        return None
    lengths = np.zeros(256, np.int64)
    for mtype, (_, fmt) in formats.items():
        lengths[mtype] = fmt.length
    known = lengths[types] > 0
    cand, types = cand[known], types[known]
    chain = follow_chain(cand, cand + lengths[types], data.size)
    if chain is None or np.count_nonzero(types[chain] == FMT_TYPE) != fmt_at.size:
        return None
    starts, types = cand[chain], types[chain]
    present, first = np.unique(types, return_index=True)
    if any(starts[i] < formats[int(t)][0] for t, i in zip(present, first) if t != FMT_TYPE):
        return None
    return Walk(starts=starts, types=types, formats={t: f for t, (_, f) in formats.items()}, issues=(), partial=False)


def walk_records(buf: bytes, path: str) -> Walk:
    """The sequential walk: resynchronises after damage and reports it."""
    lengths = [0] * 256
    lengths[FMT_TYPE] = FMT_LENGTH
    formats: dict[int, Format] = {FMT_TYPE: FMT_FMT}
    starts: list[int] = []
    issues: list[LogIssue] = []
    n, pos = len(buf), 0
    while (pos := _run(buf, pos, lengths, starts)) < n:
        if buf[pos:pos + 2] == MAGIC and pos + 3 <= n and lengths[buf[pos + 2]] and pos + lengths[buf[pos + 2]] > n:
            issues.append(LogIssue(kind="truncated", message=f"last record cut after {n - pos} bytes", offset=pos))
            break
        if buf[pos:pos + 3] == FMT_HEAD and pos + FMT_LENGTH <= n:
            fmt = parse_fmt(buf, pos, path)
            old = formats.get(fmt.type)
            if old is not None and (old.name, old.format, old.columns) != (fmt.name, fmt.format, fmt.columns):
                issues.append(LogIssue(kind="corrupt", offset=pos, message=(
                    f"FMT redefines type {fmt.type} ({old.name} {old.format} -> {fmt.name} {fmt.format}); "
                    "reading stopped there")))
                break
            formats[fmt.type], lengths[fmt.type] = fmt, fmt.length
            starts.append(pos)
            pos += FMT_LENGTH
            continue
        nxt = _resync(buf, pos, lengths)
        skipped = (nxt if nxt is not None else n) - pos
        if nxt is None and MAGIC.startswith(buf[pos:pos + 2]):  # a header cut short
            issues.append(LogIssue(kind="truncated", offset=pos, message=f"last record cut after {skipped} bytes"))
        else:
            issues.append(LogIssue(kind="corrupt", offset=pos, message=f"{skipped} bytes that are not records skipped"))
        if nxt is None:
            break
        pos = nxt
    arr = np.asarray(starts, dtype=np.int64)
    types = np.frombuffer(buf, np.uint8)[arr + 2] if arr.size else np.zeros(0, np.uint8)
    return Walk(starts=arr, types=types, formats=formats, issues=tuple(issues), partial=bool(issues))

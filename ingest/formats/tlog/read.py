"""MAVLink telemetry logs (``.tlog``): the fast reader.

Reading
    ``read`` walks the records once (``walk``), then for each wanted message id checks the
    CRC of all its packets and decodes them together with numpy, using the struct layouts
    of pymavlink's ardupilotmega (MAVLink 2) message classes; MAVLink 2's truncated trailing
    zeros are restored as pymavlink restores them. Packets with a bad CRC are dropped and
    reported (pymavlink turns them into ``BAD_DATA``); a cut-off last record is reported
    as truncation. ``read_reference`` (``reference.py``) builds the same ``FlightLog`` with
    pymavlink's ``mavlogfile.recv_match`` loop, the baseline the fast path is tested against.

Topics
    One per message type, from the vehicle only (the system/component of the first
    autopilot HEARTBEAT), named as MAVLink names them, columns in MAVLink's units plus
    ``rx_unix_time_s`` (the record's receive time [s since the epoch]). ``time_s`` is the
    payload clock (uint32 counters unwrapped: ``SERVO_OUTPUT_RAW.time_usec`` wraps after
    71.6 min); types without one (VFR_HUD, WIND, HEARTBEAT, and STATUSTEXT's ``messages``)
    are placed on that clock from their receive time and the timestamped packets around them
    in the file (``clock``: robust to the bursts a telemetry radio delivers). The types of
    ``layout.CLOCK_ONLY`` (SYSTEM_TIME, RAW_IMU, ...) are read only as such time anchors.
    PARAM_VALUE gives ``params`` (first value of each name), STATUSTEXT ``messages``.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, cast

import numpy as np
import numpy.typing as npt
from numpy.lib.stride_tricks import sliding_window_view

from ...errors import DamagedLog
from ...flightlog import FlightLog, LogIssue, Topic
from ..records import issues_summary, read_bytes
from .clock import Anchors
from .layout import (
    CLOCKS,
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    TOPIC_TYPES,
    V2,
    WANTED,
    Layout,
    char_field,
    message_layout,
)
from .walk import index_records

# --- decoding --------------------------------------------------------------------------------


def _x25_table() -> npt.NDArray[np.uint16]:
    """The byte table of MAVLink's X.25 CRC (CRC-16/MCRF4XX, reflected polynomial 0x8408)."""
    crc = np.arange(256, dtype=np.uint32)
    for _ in range(8):
        crc = np.where(crc & 1, (crc >> 1) ^ 0x8408, crc >> 1)
    return crc.astype(np.uint16)


_X25: Final = _x25_table()


#: rows whose CRCs are computed together: the transposed block (and the running CRCs) stay in
#: the CPU's cache, and no transposed copy of all the packets is ever alive (memory bound)
X25_BLOCK: Final = 1 << 15


def x25(rows: npt.NDArray[np.uint8], extra: int) -> npt.NDArray[np.uint16]:
    """MAVLink's X.25 CRC of each row followed by the byte ``extra`` (CRC_EXTRA), a block of
    rows at once: one table look-up per column."""
    out = np.empty(rows.shape[0], dtype=np.uint16)
    for a in range(0, rows.shape[0], X25_BLOCK):
        block = np.ascontiguousarray(rows[a:a + X25_BLOCK].T)
        crc = np.full(block.shape[1], 0xFFFF, dtype=np.uint16)
        for column in block:
            crc = (crc >> 8) ^ _X25[(crc ^ column) & 0xFF]
        out[a:a + X25_BLOCK] = (crc >> 8) ^ _X25[(crc ^ extra) & 0xFF]
    return out


@dataclass(frozen=True, kw_only=True)
class _Packets:
    """Where each record's packet is: start, header length, payload length, ids."""

    rec: npt.NDArray[np.int64]
    hdr: npt.NDArray[np.int64]
    plen: npt.NDArray[np.int64]
    msgid: npt.NDArray[np.int64]

    @classmethod
    def of(cls, data: npt.NDArray[np.uint8], rec: npt.NDArray[np.int64]) -> _Packets:
        v2 = data[rec + 8] == V2
        rec_v2 = np.where(v2, rec, 0)  # only index v2-only bytes where they exist
        msgid = np.where(v2, data[rec_v2 + 15].astype(np.int64) | (data[rec_v2 + 16].astype(np.int64) << 8)
                         | (data[rec_v2 + 17].astype(np.int64) << 16), data[rec + 13].astype(np.int64))
        return cls(rec=rec, hdr=np.where(v2, 10, 6), plen=data[rec + 9].astype(np.int64), msgid=msgid)

    def take(self, mask: npt.NDArray[np.bool_]) -> _Packets:
        return _Packets(rec=self.rec[mask], hdr=self.hdr[mask], plen=self.plen[mask], msgid=self.msgid[mask])

    def pick(self, index: npt.NDArray[np.intp]) -> _Packets:
        return _Packets(rec=self.rec[index], hdr=self.hdr[index], plen=self.plen[index], msgid=self.msgid[index])


def _gather(data: npt.NDArray[np.uint8], start: npt.NDArray[np.int64], width: int) -> npt.NDArray[np.uint8]:
    """(n, width) bytes starting at each ``start`` (a copy of just those bytes)."""
    if width == 0 or start.size == 0:
        return np.zeros((start.size, width), np.uint8)
    return sliding_window_view(data, width)[start]


def _decode_group(data: npt.NDArray[np.uint8], pk: _Packets,
                  layout: Layout) -> tuple[npt.NDArray, npt.NDArray[np.bool_]]:
    """Payloads of packets that share header and payload length; and which CRCs were good."""
    hdr, plen = int(pk.hdr[0]), int(pk.plen[0])
    pkt = pk.rec + 8
    body = _gather(data, pkt + 1, hdr - 1 + plen)
    crc = x25(body, layout.crc_extra)
    stored = _gather(data, pkt + hdr + plen, 2).astype(np.uint16)
    good = crc == (stored[:, 0] | (stored[:, 1] << 8))
    payload = np.zeros((pk.rec.size, layout.dtype.itemsize), np.uint8)  # MAVLink 2 drops trailing zeros
    keep = min(plen, layout.dtype.itemsize)
    payload[:, :keep] = body[:, hdr - 1:hdr - 1 + keep]
    return payload.view(layout.dtype).reshape(-1), good


def _decode(data: npt.NDArray[np.uint8], pk: _Packets, layout: Layout) -> tuple[dict[str, Any], int]:
    """All packets of one message id: columns in file order, and how many had a bad CRC."""
    shape = pk.hdr * 256 + pk.plen
    if shape.size and np.all(shape == shape[0]):
        recs, good = _decode_group(data, pk, layout)
    else:  # MAVLink 1 and 2 mixed, or payloads truncated to different lengths
        recs, good = np.zeros(pk.rec.size, layout.dtype), np.zeros(pk.rec.size, bool)
        for key in np.unique(shape).tolist():
            sel = shape == key
            recs[sel], good[sel] = _decode_group(data, pk.take(sel), layout)
    recs, rec = recs[good], pk.rec[good]
    v2 = data[rec + 8] == V2
    cols: dict[str, Any] = {
        name: (list(map(char_field, recs[name].tolist())) if name in layout.text_fields else recs[name])
        for name in layout.dtype.names or ()}
    stamps = _gather(data, rec, 8).view(">u8").reshape(-1)
    cols["_rx_s"] = stamps.astype(np.float64) * 1.0e-6
    cols["_order"] = rec  # file order, across types (``clock`` brackets packets by it)
    cols["_sysid"] = np.where(v2, data[rec + 13], data[rec + 11]).astype(np.int64)
    cols["_compid"] = np.where(v2, data[rec + 14], data[rec + 12]).astype(np.int64)
    return cols, int((~good).sum())


def _fast_columns(buf: bytes, starts: npt.NDArray[np.int64]) -> tuple[dict[str, dict[str, Any]], list[LogIssue]]:
    data = np.frombuffer(buf, np.uint8)
    pk = _Packets.of(data, starts)
    raw: dict[str, dict[str, Any]] = {}
    issues: list[LogIssue] = []
    # one stable sort by message id, then a slice per wanted id (file order kept within it),
    # instead of a mask over every packet for each of the wanted ids
    order = np.argsort(pk.msgid, kind="stable")
    ids = pk.msgid[order]
    for name in WANTED:
        layout = message_layout(name)
        a, b = np.searchsorted(ids, [layout.msgid, layout.msgid + 1])
        mine = pk.pick(order[a:b])
        raw[name], bad = _decode(data, mine, layout)
        if bad:
            packets = f"{bad} {name} packet{'s' * (bad != 1)}"
            issues.append(LogIssue(kind="corrupt", offset=None, message=f"{packets} with a bad CRC dropped"))
    return raw, issues


# --- assembling a FlightLog -------------------------------------------------------------------


def unwrap_counter(raw: npt.ArrayLike, bits: int) -> npt.NDArray[np.int64]:
    """An unsigned ``bits``-wide counter with its wrap-arounds undone (a drop of more
    than half the range is taken as one wrap)."""
    r = np.asarray(raw, dtype=np.int64)
    if r.size < 2 or bits >= 63:  # a 64-bit clock does not wrap in a flight
        return r
    span = np.int64(1) << bits
    wraps = np.concatenate([[0], np.cumsum(np.diff(r) < -(span // 2))])
    return cast(npt.NDArray[np.int64], r + wraps * span)  # int64 throughout; the stubs widen it


def _vehicle(raw: Mapping[str, Mapping[str, Any]]) -> tuple[int, int] | None:
    """(sysid, compid) of the first autopilot HEARTBEAT (not a GCS, not MAV_AUTOPILOT_INVALID)."""
    hb = raw.get("HEARTBEAT", {})
    for s, c, kind, autopilot in zip(hb.get("_sysid", []), hb.get("_compid", []), hb.get("type", []),
                                     hb.get("autopilot", [])):
        if kind != MAV_TYPE_GCS and autopilot != MAV_AUTOPILOT_INVALID:
            return int(s), int(c)
    return None


def _select(cols: Mapping[str, Any], who: tuple[int, int] | None) -> dict[str, Any]:
    """Only the vehicle's packets (all when no vehicle HEARTBEAT was seen)."""
    if who is None or "_sysid" not in cols:
        return dict(cols)
    keep = (np.asarray(cols["_sysid"]) == who[0]) & (np.asarray(cols["_compid"]) == who[1])
    return {k: ([x for x, k2 in zip(v, keep) if k2] if isinstance(v, list) else np.asarray(v)[keep])
            for k, v in cols.items()}


def _vehicle_time(name: str, cols: Mapping[str, Any]) -> npt.NDArray[np.float64]:
    """The payload clock of a ``CLOCKS`` type [s]."""
    fname, bits, scale = CLOCKS[name]
    return np.asarray(unwrap_counter(cols[fname], bits) * scale, dtype=np.float64)


@np.errstate(invalid="ignore")  # copying a float32 signalling NaN from the file to float64 warns
def _topic(name: str, cols: Mapping[str, Any], clock: Mapping[str, npt.NDArray[np.float64]],
           anchors: Anchors | None) -> Topic | None:
    rx = np.asarray(cols["_rx_s"], dtype=np.float64)
    if name in clock:
        time_s = clock[name]
    elif anchors is not None:
        time_s = anchors.place(cols["_order"], rx)
    else:
        return None  # no vehicle clock to put it on
    columns = {k: v for k, v in cols.items() if not k.startswith("_") and isinstance(v, np.ndarray) and v.ndim == 1}
    return Topic(time_s=time_s, columns={**columns, "rx_unix_time_s": rx})


def assemble(path: str, raw: Mapping[str, Mapping[str, Any]], issues: Sequence[LogIssue]) -> FlightLog:
    """The FlightLog from decoded columns; shared by the fast and the reference reader."""
    who = _vehicle(raw)
    mine = {name: _select(cols, who) for name, cols in raw.items()}
    clock = {name: _vehicle_time(name, mine[name]) for name in CLOCKS if len(mine.get(name, {}).get("_rx_s", []))}
    anchors = Anchors.of([(mine[name]["_order"], mine[name]["_rx_s"], t) for name, t in clock.items()])
    params: dict[str, float] = {}
    pv = mine.get("PARAM_VALUE", {})
    for pid, value in zip(pv.get("param_id", []), pv.get("param_value", [])):
        params.setdefault(str(pid), float(value))
    st = mine.get("STATUSTEXT", {})
    when = np.asarray(st.get("_rx_s", []), dtype=float)  # the receive time when there is no vehicle clock
    if anchors is not None and when.size:
        when = anchors.place(st["_order"], when)
    messages = tuple((float(t), str(s)) for t, s in zip(when, st.get("text", [])))
    topics = {name: topic for name in TOPIC_TYPES if len(mine.get(name, {}).get("_rx_s", []))
              and (topic := _topic(name, mine[name], clock, anchors)) is not None}
    if issues and not (topics or params or messages):
        raise DamagedLog(path, f"nothing readable: {issues[0].message}", offset=issues[0].offset)
    if issues:
        warnings.warn(issues_summary(path, issues), stacklevel=3)
    return FlightLog(format="tlog", source=path, topics=topics, params=params, messages=messages,
                     issues=tuple(issues), partial=bool(issues))


def read(path: str | Path) -> FlightLog:
    """Read a tlog with the fast path (one record walk, CRC check and numpy decoding per id).

    Parameters
    ----------
    path : str or Path
        The ``.tlog`` file.

    Returns
    -------
    FlightLog
        Topics as described in the module docstring. Damage gives what could be read,
        ``partial=True``, one ``LogIssue`` per problem and one UserWarning.

    Raises
    ------
    DamagedLog
        The file does not start with a tlog record.
    IngestError
        The file cannot be read.
    """
    path = str(path)
    buf = read_bytes(path)
    starts, issues = index_records(buf, path)
    raw, crc_issues = _fast_columns(buf, starts)
    # the columns are copies, not views of the file: its bytes go before the topics copy them
    # (the peak was file + columns + topics; memory bound, issue 15.3)
    del buf, starts
    return assemble(path, raw, [*issues, *crc_issues])

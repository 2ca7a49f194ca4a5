"""MAVLink telemetry logs (``.tlog``): sniff, write, read (fast and reference), canonical channels.

A tlog is what a ground station recorded: each record is an 8-byte big-endian Unix time
[us] (the receive time) followed by one raw MAVLink 1 or 2 packet. Vehicle time lives in
the payload (``time_boot_ms``, ``time_usec``).

Reading
    ``read`` walks the records once, then for each wanted message id checks the CRC of all
    its packets and decodes them together with numpy, using the struct layouts of
    pymavlink's ardupilotmega (MAVLink 2) message classes; MAVLink 2's truncated trailing
    zeros are restored as pymavlink restores them. Packets with a bad CRC are dropped and
    reported (pymavlink turns them into ``BAD_DATA``); a cut-off last record is reported
    as truncation. ``read_reference`` builds the same ``FlightLog`` with pymavlink's
    ``mavlogfile.recv_match`` loop, the baseline the fast path is tested against.

Topics
    One per message type, from the vehicle only (the system/component of the first
    autopilot HEARTBEAT), named as MAVLink names them, columns in MAVLink's units plus
    ``rx_unix_time_s`` (the record's receive time [s since the epoch]). ``time_s`` is the
    payload clock (uint32 counters unwrapped: ``SERVO_OUTPUT_RAW.time_usec`` wraps after
    71.6 min); types without one (VFR_HUD, HEARTBEAT) get the receive time less the
    smallest receive delay seen on the timestamped types. PARAM_VALUE gives ``params``
    (first value of each name), STATUSTEXT ``messages``.

Writing
    ``write`` produces an ArduPlane telemetry stream as a ground station records it,
    vehicle ``t = 0`` at boot: HEARTBEAT 1 Hz, the SERVOn_* and SID_* PARAM_VALUEs at the
    start, ATTITUDE 25 Hz, SERVO_OUTPUT_RAW 25 Hz, HIGHRES_IMU 50 Hz, AOA_SSA, VFR_HUD and
    SCALED_PRESSURE 10 Hz, STATUSTEXT at start-up and at each system-ID run; one MAVLink 2
    sequence over all packets. Receive time is ``utc_start_us`` + send time + a
    reproducible delay (3 ms plus an exponential tail, in order, low two bits cleared as
    MAVProxy writes link 0). Servo PWM, airspeed (EAS) and pressure follow the DataFlash
    writer's conventions (``ingest.dataflash``).
"""

from __future__ import annotations

import re
import struct
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from numpy.lib.stride_tricks import sliding_window_view

from . import mavlink_common as ap
from .channels import DEG, REQUIRED
from .errors import DamagedLog, IngestError
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .truth import ElevatorSetup, SimulatedFlight

_UNIX_MIN_US: Final = 946_684_800_000_000  # 2000-01-01: earlier is not a plausible tlog time
_UNIX_MAX_US: Final = 4_102_444_800_000_000  # 2100-01-01
_RESYNC_WINDOW_US: Final = 3 * 24 * 3600 * 1_000_000  # as mavlogfile: a jump beyond 3 days is not a time
_RESYNC_SCAN: Final = 4096  # bytes searched for a packet magic at a time while resynchronising
_V1, _V2 = 0xFE, 0xFD
_MAV_TYPE_GCS, _MAV_AUTOPILOT_INVALID = 6, 8  # HEARTBEATs that are not the vehicle's
_MIN_HEAD: Final = 11  # receive time, magic, length and (MAVLink 2) flags: what sizes a record

TOPIC_TYPES: Final = ("ATTITUDE", "AOA_SSA", "SERVO_OUTPUT_RAW", "VFR_HUD", "HIGHRES_IMU", "SCALED_PRESSURE",
                      "HEARTBEAT")
WANTED: Final = (*TOPIC_TYPES, "PARAM_VALUE", "STATUSTEXT")
#: the payload clock of each type: (field, counter bits, seconds per count)
_CLOCKS: Final = {
    "ATTITUDE": ("time_boot_ms", 32, 1e-3), "SCALED_PRESSURE": ("time_boot_ms", 32, 1e-3),
    "AOA_SSA": ("time_usec", 64, 1e-6), "HIGHRES_IMU": ("time_usec", 64, 1e-6),
    "SERVO_OUTPUT_RAW": ("time_usec", 32, 1e-6),
}
_STRUCT_DTYPE: Final = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8",
                        "q": "<i8", "f": "<f4", "d": "<f8", "c": "S1"}


def _dialect() -> Any:
    ap.import_mavutil()
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


@dataclass(frozen=True, kw_only=True)
class _Layout:
    """A message's payload as pymavlink's class defines it."""

    name: str
    msgid: int
    crc_extra: int
    dtype: np.dtype  # wire order, full (untruncated) length
    text_fields: tuple[str, ...]


@cache
def _layout(name: str) -> _Layout:
    """The layout of message ``name`` from the ardupilotmega MAVLink 2 dialect."""
    cls = _dialect().mavlink_map[getattr(_dialect(), f"MAVLINK_MSG_ID_{name}")]
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<"))
    if len(tokens) != len(cls.ordered_fieldnames):
        raise ValueError(f"{name}: cannot map struct format {cls.unpacker.format!r} to {cls.ordered_fieldnames}")
    fields, text = [], []
    for (count, ch), fname in zip(tokens, cls.ordered_fieldnames):
        if ch == "s":
            fields.append((fname, f"S{count or 1}"))
            text.append(fname)
        else:
            fields.append((fname, _STRUCT_DTYPE[ch], (int(count),)) if count and int(count) > 1
                          else (fname, _STRUCT_DTYPE[ch]))
    dtype = np.dtype(fields)
    if dtype.itemsize != cls.unpacker.size:
        raise ValueError(f"{name}: numpy layout of {dtype.itemsize} bytes, pymavlink's of {cls.unpacker.size}")
    return _Layout(name=name, msgid=cls.id, crc_extra=cls.crc_extra, dtype=dtype, text_fields=tuple(text))


def _text(raw: bytes) -> str:
    """A char[] field as pymavlink decodes it: cut at the first NUL, ASCII with replacement."""
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


# --- the record walk ----------------------------------------------------------------------


def _record_end(buf: bytes, pos: int) -> int:
    """End of the record at ``pos`` from its header, or -1 when no MAVLink packet starts there."""
    n = len(buf)
    if pos + _MIN_HEAD > n:
        return -1
    magic = buf[pos + 8]
    if magic == _V2:
        return pos + 8 + 12 + buf[pos + 9] + (13 if buf[pos + 10] & 1 else 0)
    if magic == _V1:
        return pos + 8 + 8 + buf[pos + 9]
    return -1


def _run(buf: bytes, pos: int, starts: list[int]) -> int:
    """Walk records while each one starts a MAVLink packet and fits in the file
    (``_record_end`` inlined: this loop runs once per record)."""
    n, app = len(buf), starts.append
    while pos + _MIN_HEAD <= n:
        magic = buf[pos + 8]
        if magic == _V2:
            end = pos + 20 + buf[pos + 9] + (13 if buf[pos + 10] & 1 else 0)
        elif magic == _V1:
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
    for first in range(pos + 9, n, _RESYNC_SCAN):  # byte 8 of a record at pos + 1 onwards
        window = data[first:first + _RESYNC_SCAN]
        for cand in (np.flatnonzero((window == _V2) | (window == _V1)) + first - 8).tolist():
            end = _record_end(buf, cand)
            if 0 < end <= n and abs(_stamp(buf, cand) - last_us) <= _RESYNC_WINDOW_US:
                if end == n or (0 < _record_end(buf, end) and abs(_stamp(buf, end) - last_us) <= _RESYNC_WINDOW_US):
                    return cand
    return None


def _tile(buf: bytes) -> npt.NDArray[np.int64] | None:
    """Record starts found with numpy when the records chain cleanly from byte 0 to the end.

    Every byte 8 after which a packet magic stands is a candidate; ``follow_chain`` keeps
    the chain from byte 0. None when it does not end exactly at the end of the file.
    """
    data = np.frombuffer(buf, np.uint8)
    magic = data[8:data.size - 1]
    cand = np.flatnonzero((magic == _V2) | (magic == _V1)).astype(np.int64)
    cand = cand[cand + _MIN_HEAD <= data.size]
    plen = data[cand + 9].astype(np.int64)
    ends = np.where(data[cand + 8] == _V2, cand + 20 + plen + 13 * (data[cand + 10] & 1), cand + 16 + plen)
    chain = ap.follow_chain(cand, ends, data.size)
    return None if chain is None else cand[chain]


def _walk(buf: bytes, path: str) -> tuple[npt.NDArray[np.int64], list[LogIssue]]:
    """Start of every record, and what went wrong on the way."""
    if not sniff(buf[:9]):
        raise DamagedLog(path, f"not a tlog: it starts {buf[:9].hex(' ') or 'empty'}, not a Unix time [us] "
                         "and a MAVLink packet", offset=0)
    tiled = _tile(buf)
    return (tiled, []) if tiled is not None else _walk_records(buf)


def _walk_records(buf: bytes) -> tuple[npt.NDArray[np.int64], list[LogIssue]]:
    """The sequential walk: resynchronises after damage and reports it."""
    starts: list[int] = []
    issues: list[LogIssue] = []
    n, pos = len(buf), 0
    while (pos := _run(buf, pos, starts)) < n:
        end = _record_end(buf, pos)
        if pos + _MIN_HEAD > n or end > n:
            issues.append(LogIssue(kind="truncated", offset=pos, message=f"last record cut after {n - pos} bytes"))
            break
        nxt = _resync(buf, pos, _stamp(buf, starts[-1]) if starts else _stamp(buf, 0))
        issues.append(LogIssue(kind="corrupt", offset=pos, message=(
            f"{(nxt or n) - pos} bytes that are not records skipped")))
        if nxt is None:
            break
        pos = nxt
    return np.asarray(starts, dtype=np.int64), issues


# --- decoding --------------------------------------------------------------------------------


def _x25_table() -> npt.NDArray[np.uint16]:
    """The byte table of MAVLink's X.25 CRC (CRC-16/MCRF4XX, reflected polynomial 0x8408)."""
    crc = np.arange(256, dtype=np.uint32)
    for _ in range(8):
        crc = np.where(crc & 1, (crc >> 1) ^ 0x8408, crc >> 1)
    return crc.astype(np.uint16)


_X25: Final = _x25_table()


def _x25(rows: npt.NDArray[np.uint8], extra: int) -> npt.NDArray[np.uint16]:
    """MAVLink's X.25 CRC of each row followed by the byte ``extra`` (CRC_EXTRA), all rows
    at once: one table look-up per column."""
    crc = np.full(rows.shape[0], 0xFFFF, dtype=np.uint16)
    for column in np.ascontiguousarray(rows.T):
        crc = (crc >> 8) ^ _X25[(crc ^ column) & 0xFF]
    return (crc >> 8) ^ _X25[(crc ^ extra) & 0xFF]


@dataclass(frozen=True, kw_only=True)
class _Packets:
    """Where each record's packet is: start, header length, payload length, ids."""

    rec: npt.NDArray[np.int64]
    hdr: npt.NDArray[np.int64]
    plen: npt.NDArray[np.int64]
    msgid: npt.NDArray[np.int64]

    @classmethod
    def of(cls, data: npt.NDArray[np.uint8], rec: npt.NDArray[np.int64]) -> _Packets:
        v2 = data[rec + 8] == _V2
        rec_v2 = np.where(v2, rec, 0)  # only index v2-only bytes where they exist
        msgid = np.where(v2, data[rec_v2 + 15].astype(np.int64) | (data[rec_v2 + 16].astype(np.int64) << 8)
                         | (data[rec_v2 + 17].astype(np.int64) << 16), data[rec + 13].astype(np.int64))
        return cls(rec=rec, hdr=np.where(v2, 10, 6), plen=data[rec + 9].astype(np.int64), msgid=msgid)

    def take(self, mask: npt.NDArray[np.bool_]) -> _Packets:
        return _Packets(rec=self.rec[mask], hdr=self.hdr[mask], plen=self.plen[mask], msgid=self.msgid[mask])


def _gather(data: npt.NDArray[np.uint8], start: npt.NDArray[np.int64], width: int) -> npt.NDArray[np.uint8]:
    """(n, width) bytes starting at each ``start`` (a copy of just those bytes)."""
    if width == 0 or start.size == 0:
        return np.zeros((start.size, width), np.uint8)
    return sliding_window_view(data, width)[start]


def _decode_group(data: npt.NDArray[np.uint8], pk: _Packets,
                  layout: _Layout) -> tuple[npt.NDArray, npt.NDArray[np.bool_]]:
    """Payloads of packets that share header and payload length; and which CRCs were good."""
    hdr, plen = int(pk.hdr[0]), int(pk.plen[0])
    pkt = pk.rec + 8
    body = _gather(data, pkt + 1, hdr - 1 + plen)
    crc = _x25(body, layout.crc_extra)
    stored = _gather(data, pkt + hdr + plen, 2).astype(np.uint16)
    good = crc == (stored[:, 0] | (stored[:, 1] << 8))
    payload = np.zeros((pk.rec.size, layout.dtype.itemsize), np.uint8)  # MAVLink 2 drops trailing zeros
    keep = min(plen, layout.dtype.itemsize)
    payload[:, :keep] = body[:, hdr - 1:hdr - 1 + keep]
    return payload.view(layout.dtype).reshape(-1), good


def _decode(data: npt.NDArray[np.uint8], pk: _Packets, layout: _Layout) -> tuple[dict[str, Any], int]:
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
    v2 = data[rec + 8] == _V2
    cols: dict[str, Any] = {name: (list(map(_text, recs[name].tolist())) if name in layout.text_fields else recs[name])
                            for name in layout.dtype.names or ()}
    stamps = _gather(data, rec, 8).view(">u8").reshape(-1)
    cols["_rx_s"] = stamps.astype(np.float64) * 1.0e-6
    cols["_sysid"] = np.where(v2, data[rec + 13], data[rec + 11]).astype(np.int64)
    cols["_compid"] = np.where(v2, data[rec + 14], data[rec + 12]).astype(np.int64)
    return cols, int((~good).sum())


def _fast_columns(buf: bytes, starts: npt.NDArray[np.int64]) -> tuple[dict[str, dict[str, Any]], list[LogIssue]]:
    data = np.frombuffer(buf, np.uint8)
    pk = _Packets.of(data, starts)
    raw: dict[str, dict[str, Any]] = {}
    issues: list[LogIssue] = []
    for name in WANTED:
        layout = _layout(name)
        mine = pk.take(pk.msgid == layout.msgid)
        raw[name], bad = _decode(data, mine, layout)
        if bad:
            issues.append(LogIssue(kind="corrupt", offset=None, message=f"{bad} {name} packets with a bad CRC dropped"))
    return raw, issues


# --- assembling a FlightLog -------------------------------------------------------------------


def _vehicle(raw: Mapping[str, Mapping[str, Any]]) -> tuple[int, int] | None:
    """(sysid, compid) of the first autopilot HEARTBEAT (not a GCS, not MAV_AUTOPILOT_INVALID)."""
    hb = raw.get("HEARTBEAT", {})
    for s, c, kind, autopilot in zip(hb.get("_sysid", []), hb.get("_compid", []), hb.get("type", []),
                                     hb.get("autopilot", [])):
        if kind != _MAV_TYPE_GCS and autopilot != _MAV_AUTOPILOT_INVALID:
            return int(s), int(c)
    return None


def _select(cols: Mapping[str, Any], who: tuple[int, int] | None) -> dict[str, Any]:
    """Only the vehicle's packets (all when no vehicle HEARTBEAT was seen)."""
    if who is None or "_sysid" not in cols:
        return dict(cols)
    keep = (np.asarray(cols["_sysid"]) == who[0]) & (np.asarray(cols["_compid"]) == who[1])
    return {k: ([x for x, k2 in zip(v, keep) if k2] if isinstance(v, list) else np.asarray(v)[keep])
            for k, v in cols.items()}


def _clock_offset(raw: Mapping[str, Mapping[str, Any]]) -> float | None:
    """Receive time minus vehicle time [s], the smallest over the timestamped types."""
    best = None
    for name, (fname, bits, scale) in _CLOCKS.items():
        cols = raw.get(name, {})
        if len(cols.get(fname, [])):
            d = float(np.min(cols["_rx_s"] - ap.unwrap_counter(cols[fname], bits) * scale))
            best = d if best is None else min(best, d)
    return best


@np.errstate(invalid="ignore")  # copying a float32 signalling NaN from the file to float64 warns
def _topic(name: str, cols: Mapping[str, Any], offset: float | None) -> Topic | None:
    rx = np.asarray(cols["_rx_s"], dtype=np.float64)
    if name in _CLOCKS:
        fname, bits, scale = _CLOCKS[name]
        time_s = ap.unwrap_counter(cols[fname], bits) * scale
    elif offset is not None:
        time_s = rx - offset
    else:
        return None  # no vehicle clock to put it on
    columns = {k: v for k, v in cols.items() if not k.startswith("_") and isinstance(v, np.ndarray) and v.ndim == 1}
    return Topic(time_s=time_s, columns={**columns, "rx_unix_time_s": rx})


def _assemble(path: str, raw: Mapping[str, Mapping[str, Any]], issues: Sequence[LogIssue]) -> FlightLog:
    """The FlightLog from decoded columns; shared by the fast and the reference reader."""
    who = _vehicle(raw)
    mine = {name: _select(cols, who) for name, cols in raw.items()}
    offset = _clock_offset(mine)
    params: dict[str, float] = {}
    pv = mine.get("PARAM_VALUE", {})
    for pid, value in zip(pv.get("param_id", []), pv.get("param_value", [])):
        params.setdefault(str(pid), float(value))
    st = mine.get("STATUSTEXT", {})
    when = np.asarray(st.get("_rx_s", []), dtype=float) - (offset or 0.0)
    messages = tuple((float(t), str(s)) for t, s in zip(when, st.get("text", [])))
    topics = {name: topic for name in TOPIC_TYPES if len(mine.get(name, {}).get("_rx_s", []))
              and (topic := _topic(name, mine[name], offset)) is not None}
    if issues and not (topics or params or messages):
        raise DamagedLog(path, f"nothing readable: {issues[0].message}", offset=issues[0].offset)
    if issues:
        warnings.warn(ap.issues_summary(path, issues), stacklevel=3)
    return FlightLog(format="tlog", source=path, topics=topics, params=params, messages=messages,
                     issues=tuple(issues), partial=bool(issues))


def _read_bytes(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as err:
        raise IngestError(path, f"cannot read: {err.strerror or err}") from None


# --- public interface: sniff, read, read_reference ---------------------------------------------


def sniff(head: bytes) -> bool:
    """True when ``head`` starts like a tlog: a big-endian Unix time [us] between 2000 and
    2100, then a MAVLink 1 (``FE``) or 2 (``FD``) packet start."""
    if len(head) < 9:
        return False
    return _UNIX_MIN_US <= int.from_bytes(head[:8], "big") < _UNIX_MAX_US and head[8] in (_V1, _V2)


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
    buf = _read_bytes(path)
    starts, issues = _walk(buf, path)
    raw, crc_issues = _fast_columns(buf, starts)
    return _assemble(path, raw, [*issues, *crc_issues])


def _reference_columns(log: Any) -> dict[str, dict[str, Any]]:
    """Drain ``mavlogfile.recv_match`` over the wanted types into numpy columns."""
    rows: dict[str, list[Any]] = {name: [] for name in WANTED}
    while (m := log.recv_match(type=list(WANTED))) is not None:
        rows[m.get_type()].append(m)
    raw: dict[str, dict[str, Any]] = {}
    for name, msgs in rows.items():
        layout = _layout(name)
        cols: dict[str, Any] = {}
        for fname in layout.dtype.names or ():
            values = [getattr(m, fname) for m in msgs]
            cols[fname] = [str(v) for v in values] if fname in layout.text_fields else np.array(
                values, dtype=layout.dtype[fname]).reshape(len(msgs), *layout.dtype[fname].shape)
        cols["_rx_s"] = np.array([m._timestamp for m in msgs], dtype=np.float64)
        cols["_sysid"] = np.array([m.get_srcSystem() for m in msgs], dtype=np.int64)
        cols["_compid"] = np.array([m.get_srcComponent() for m in msgs], dtype=np.int64)
        raw[name] = cols
    return raw


def read_reference(path: str | Path) -> FlightLog:
    """Read a tlog with pymavlink's plain ``mavlogfile.recv_match`` loop (the baseline for ``read``).

    Same parameters, returns and errors as ``read``. The records are walked once first,
    for the same structural issues ``read`` reports; packets pymavlink rejects (bad CRC)
    are dropped without an issue, as pymavlink drops them.
    """
    path = str(path)
    _, issues = _walk(_read_bytes(path), path)  # the same structural check as ``read``; values from pymavlink
    mavutil = ap.import_mavutil()
    log = mavutil.mavlogfile(path, robust_parsing=True)
    try:
        raw = _reference_columns(log)
    except (struct.error, IndexError, ValueError) as err:  # truncation crashes some pymavlink versions
        raise DamagedLog(path, f"pymavlink could not parse it: {err}") from None
    finally:
        log.close()
    return _assemble(path, raw, issues)


# --- canonical channels -------------------------------------------------------------------------

_SOURCES: Final = {
    "q": (ap.Source(name="q", topic="HIGHRES_IMU", column="ygyro", unit="rad/s"),
          ap.Source(name="q", topic="ATTITUDE", column="pitchspeed", unit="rad/s",
                    note="(fallback: no HIGHRES_IMU; the AHRS body rate)")),
    "theta": (ap.Source(name="theta", topic="ATTITUDE", column="pitch", unit="rad"),),
    "phi": (ap.Source(name="phi", topic="ATTITUDE", column="roll", unit="rad"),),
    "alpha": (ap.Source(name="alpha", topic="AOA_SSA", column="AOA", scale=DEG, unit="rad", estimated=True,
                        note="(autopilot estimate from EKF velocity and wind)"),),
    "altitude": (ap.Source(name="altitude", topic="VFR_HUD", column="alt", unit="m",
                           note="(above mean sea level; time from receive time)"),),
    "nz": (ap.Source(name="nz", topic="HIGHRES_IMU", column="zacc", unit="m/s^2"),),
}


def _pressure(log: FlightLog) -> tuple[npt.NDArray, npt.NDArray, npt.NDArray, str] | None:
    sp = log.topics.get("SCALED_PRESSURE")
    if sp is None:
        return None
    p = np.asarray(sp.columns["press_abs"], float) * 100.0  # hPa -> Pa
    temp = np.asarray(sp.columns["temperature"], float) / 100.0 + ap.KELVIN  # cdegC -> K
    return sp.time_s, p, temp, "SCALED_PRESSURE.press_abs and SCALED_PRESSURE.temperature"


def _elevator(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    servo = ap.elevator_servo(log, elevator)
    column = f"servo{servo.channel}_raw"
    sor = log.topics.get("SERVO_OUTPUT_RAW")
    if sor is None or column not in sor.columns:
        return None
    return ap.de_channel(sor.time_s, sor.columns[column], servo, f"SERVO_OUTPUT_RAW.{column}")


def canonical(log: FlightLog, elevator: ElevatorSetup) -> dict[str, Channel]:
    """Canonical channels in SI, with provenance, from a tlog ``FlightLog``.

    Parameters
    ----------
    log : FlightLog
        From ``read`` or ``read_reference``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator; the log only knows PWM.

    Returns
    -------
    dict of str to Channel
        ``q`` (HIGHRES_IMU.ygyro, else ATTITUDE.pitchspeed), ``theta``/``phi`` (ATTITUDE),
        ``alpha`` (AOA_SSA.AOA, estimated), ``de`` (SERVO_OUTPUT_RAW.servo<n>_raw of the
        SERVOn_FUNCTION=19 output through the SERVOn_* PARAM_VALUEs), ``altitude``
        (VFR_HUD.alt), ``rho`` (SCALED_PRESSURE, else ISA, estimated), ``airspeed``
        (VFR_HUD.airspeed, an EAS, made true with rho), ``nz`` (HIGHRES_IMU.zacc), each when
        the log has it.

    Raises
    ------
    MissingChannel
        When ``alpha``, ``q`` or ``de`` cannot be resolved (also when no servo output is
        the elevator); the message lists what the log holds.
    """
    out = ap.resolve(log, _SOURCES)
    rho = ap.rho_channel(_pressure(log), out.get("altitude"))
    hud = log.topics.get("VFR_HUD")
    extra = {"rho": rho, "de": _elevator(log, elevator), "airspeed": None if hud is None else ap.tas_channel(
        hud.time_s, np.asarray(hud.columns["airspeed"], float), rho, "VFR_HUD.airspeed")}
    out.update({k: v for k, v in extra.items() if v is not None})
    ap.require(log, out, REQUIRED)
    return out


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-ID runs: telemetry carries no SIDS/SIDD, so always ``[]``."""
    return []


# --- writing -------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Stream:
    """Packets of one type: send times [us, vehicle clock] and a builder for packet ``i``."""

    send_us: npt.NDArray[np.int64]
    build: Any  # Callable[[int], MAVLink_message]


def _times(flight: SimulatedFlight, rate_hz: float, stream: int,
           *, ms: bool) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Send times quantised to the payload clock: (us, s); ``ms`` for time_boot_ms types."""
    t = flight.sample_times(rate_hz, jitter_s=500e-6, stream=100 + stream)
    if ms:
        counts = np.round(t * 1e3).astype(np.int64)
        return counts * 1000, counts * 1e-3
    counts = np.round(t * 1e6).astype(np.int64)
    return counts, counts * 1e-6


def _attitude(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 25.0, 1, ms=True)
    phi, theta, q = ap.optional(flight, "phi", t), flight.sample("theta", t), flight.sample("q", t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_attitude_message(
        int(us[i] // 1000), phi[i], theta[i], np.pi / 2, 0.0, q[i], 0.0))


def _aoa(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 10.0, 2, ms=False)
    aoa = np.rad2deg(flight.sample("alpha", t))
    return _Stream(send_us=us, build=lambda i: m.MAVLink_aoa_ssa_message(int(us[i]), aoa[i], 0.0))


def _servo(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 25.0, 3, ms=False)
    functions = ap.servo_functions(flight.servo.channel)
    pwm = np.zeros((16, us.size), dtype=np.int64)
    for n, function in functions.items():
        pwm[n - 1] = ap.elevator_pwm(flight, t) if function == ap.ELEVATOR_FUNCTION else (1500 if function else 0)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_servo_output_raw_message(
        int(us[i]) & 0xFFFFFFFF, 0, *(int(v) for v in pwm[:, i])))


def _air(flight: SimulatedFlight, t: npt.NDArray[np.float64]) -> tuple[npt.NDArray, ...]:
    """(EAS [m/s], diff pressure [hPa], temperature [cdegC], static pressure [hPa]) at ``t``."""
    eas = ap.airspeed_eas(flight, t)
    temp_cdeg = np.round((ap.isa_temperature(flight.sample("altitude", t)) - ap.KELVIN) * 100.0)
    press = flight.sample("rho", t) * ap.R_AIR * (temp_cdeg / 100.0 + ap.KELVIN)
    return eas, eas**2 / 1.9936 / 100.0, temp_cdeg, press / 100.0


def _imu(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 50.0, 4, ms=False)
    f, q = ap.specific_force(flight, t), flight.sample("q", t)
    _, dp, temp, press = _air(flight, t)
    alt = flight.sample("altitude", t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_highres_imu_message(
        int(us[i]), f[0, i], f[1, i], f[2, i], 0.0, q[i], 0.0, 0.2, 0.0, 0.4, press[i], dp[i], alt[i],
        temp[i] / 100.0, 0x1FFF, 0))


def _pressure_stream(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 10.0, 5, ms=True)
    _, dp, temp, press = _air(flight, t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_scaled_pressure_message(
        int(us[i] // 1000), press[i], dp[i], int(temp[i]), 0))


def _hud(flight: SimulatedFlight, m: Any) -> _Stream:
    us, t = _times(flight, 10.0, 6, ms=False)
    eas, tas, alt = ap.airspeed_eas(flight, t), flight.sample("airspeed", t), flight.sample("altitude", t)
    climb = np.gradient(alt, t) if t.size > 1 else np.zeros_like(t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_vfr_hud_message(eas[i], tas[i], 90, 50, alt[i], climb[i]))


def _heartbeat(flight: SimulatedFlight, m: Any) -> _Stream:
    us = np.round(np.arange(flight.time_s[0], flight.time_s[-1], 1.0) * 1e6).astype(np.int64)
    changes = ap.plane_mode_changes(flight)
    starts = np.array([t for t, _, _ in changes])
    number = [n for _, _, n in changes]
    mode = [number[max(int(np.searchsorted(starts, u * 1e-6, side="right")) - 1, 0)] for u in us]
    armed = m.MAV_MODE_FLAG_SAFETY_ARMED | m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED
    return _Stream(send_us=us, build=lambda i: m.MAVLink_heartbeat_message(
        m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA, armed, mode[i], m.MAV_STATE_ACTIVE, 3))


def _params(flight: SimulatedFlight, m: Any) -> _Stream:
    params = list(ap.autopilot_params(flight).items())
    us = 50_000 + 2_000 * np.arange(len(params), dtype=np.int64)  # sent just after boot
    kinds = {"FUNCTION": m.MAV_PARAM_TYPE_INT16, "MIN": m.MAV_PARAM_TYPE_INT16, "MAX": m.MAV_PARAM_TYPE_INT16,
             "TRIM": m.MAV_PARAM_TYPE_INT16, "REVERSED": m.MAV_PARAM_TYPE_INT8, "AXIS": m.MAV_PARAM_TYPE_INT8}
    return _Stream(send_us=us, build=lambda i: m.MAVLink_param_value_message(
        params[i][0].encode(), float(params[i][1]), kinds.get(params[i][0].rsplit("_", 1)[-1], m.MAV_PARAM_TYPE_REAL32),
        len(params), i))


def _texts(flight: SimulatedFlight, m: Any) -> _Stream:
    items = [(1_000, "ArduPlane V4.5.7 (indicial synthetic log)")]
    for run in flight.sysid:
        items += [(int(round(run.t_start_s * 1e6)), f"SystemID Starting: axis={run.axis}"),
                  (int(round(run.t_stop_s * 1e6)), "SystemID stopped")]
    us = np.array([u for u, _ in items], dtype=np.int64)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_statustext_message(
        m.MAV_SEVERITY_INFO, items[i][1].encode()[:50], 0, 0))


def _receive_us(flight: SimulatedFlight, send_us: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Ground-station receive times [us since the epoch]: in order, 3 ms + exponential delay."""
    delay = 3_000 + np.round(np.random.default_rng([flight.seed, 99]).exponential(1_500.0, send_us.size))
    rx = np.maximum.accumulate(flight.utc_start_us + send_us + delay.astype(np.int64))
    return rx & ~np.int64(3)  # MAVProxy keeps the link number in the low two bits


def _packets(flight: SimulatedFlight) -> Iterator[tuple[int, Any]]:
    """(receive time [us], message) in file order."""
    m = _dialect()
    streams = [f(flight, m) for f in (_heartbeat, _params, _texts, _attitude, _servo, _imu, _aoa, _hud,
                                       _pressure_stream)]
    send = np.concatenate([s.send_us for s in streams])
    which = np.concatenate([np.full(s.send_us.size, k) for k, s in enumerate(streams)])
    index = np.concatenate([np.arange(s.send_us.size) for s in streams])
    order = np.lexsort((index, which, send))
    rx = _receive_us(flight, send[order])
    for r, k, i in zip(rx.tolist(), which[order].tolist(), index[order].tolist()):
        yield r, streams[k].build(i)


def write(flight: SimulatedFlight, path: str | Path) -> None:
    """Write ``flight`` as the tlog a ground station records from ArduPlane (see the module docstring).

    The same flight (including its ``seed``) always gives the same bytes.

    Parameters
    ----------
    flight : SimulatedFlight
        The flight; its ``t = 0`` is the vehicle's boot, ``utc_start_us`` its wall-clock time.
    path : str or Path
        Where to write the ``.tlog`` file.
    """
    ap.check_boot_time(flight)
    m = _dialect()
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for seq, (rx, msg) in enumerate(_packets(flight)):
        mav.seq = seq % 256
        out += struct.pack(">Q", rx) + msg.pack(mav)
    Path(path).write_bytes(bytes(out))


__all__ = ["canonical", "read", "read_reference", "sniff", "sysid_windows", "write"]

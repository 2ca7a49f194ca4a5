"""ArduPilot DataFlash ``.bin`` logs: sniff, write, read (fast and reference), canonical channels.

A DataFlash log is a sequence of records ``A3 95 <type> <payload>``. The payload layout
of each type is given by FMT records in the file itself (FMT-for-FMT: type 128, length
89, format ``BBnNZ``), so readers trust the file's FMT, never a built-in table.

Reading
    ``read`` finds every record first: with numpy when the file is one clean chain of
    records from byte 0 to the end (verified exactly), else by a sequential walk that checks
    every header, resynchronises after damage and flags a truncated tail; every FMT is
    validated either way. Then it decodes each wanted message type in one step with numpy:
    a structured dtype built from the FMT format string, scaled exactly as pymavlink
    scales (``c C e E`` divided by 100, ``L`` by 1e7).
    ``read_reference`` builds the same ``FlightLog`` with pymavlink's own
    ``DFReader_binary.recv_match`` loop; it is the baseline the fast path is tested and
    benchmarked against.

Topics
    One per message type, named as the log names it; a multi-instance type (the field
    FMTU marks ``#``, else an integer column ``I``) becomes ``NAME[i]``, e.g. ``IMU[0]``.
    ``time_s = TimeUS * 1e-6`` (vehicle boot time). Columns keep the log's units
    (``ATT.Pitch`` [deg], ``IMU.GyrY`` [rad/s], ``RCOU.C2`` [us]); string and array columns
    are left out. ``PARM`` becomes ``params`` (first value of each name) and ``MSG`` becomes
    ``messages``.

Writing
    ``write`` produces what ArduPlane logs, from a ``SimulatedFlight`` whose ``t = 0`` is
    the vehicle's boot: FMT, UNIT, MULT, FMTU and PARM records, then time-ordered IMU
    (two instances, 200 Hz), ATT (25 Hz), AOA, ARSP, BARO (10 Hz), RCOU, AETR (25 Hz),
    MODE, MSG, and SIDS/SIDD (50 Hz) for each system-ID run, with ArduPlane's field names
    and format characters. Timestamps carry reproducible jitter from ``flight.seed``; each
    value is the flight sampled at its record's (microsecond) timestamp. Choices where
    ArduPlane offers none, or where the simulation lacks a signal:

    * ``SYSTEMID`` is not an ArduPlane mode (system ID is an auxiliary function inside the
      current mode), so it writes no MODE record; each run writes SIDS, SIDD and the
      ``SystemID Starting``/``SystemID stopped`` messages ArduPlane sends.
    * ``SIDD.Targ`` is a linear sweep from ``f_start_hz`` to ``f_stop_hz`` over the run with
      raised-cosine fades (ArduPilot's own sweep is exponential with a constant-frequency
      lead-in); ``SIDS.TC`` is therefore 0.
    * RCOU PWM is truncated towards trim, as ``SRV_Channel::pwm_from_angle`` does; outputs
      with function 0 log 0 us, other functions their trim.
    * ARSP.Airspeed is the equivalent airspeed (ArduPilot's convention); DiffPress =
      EAS^2 / ARSPD_RATIO.
    * BARO.Alt is the flight altitude (ArduPilot logs it above the arming point), BARO.Temp
      the ISA temperature at that altitude (a real board reads warmer), and BARO.Press
      ``rho * R * T`` with the logged (0.01 K) temperature, so that ``p / (R T)`` gives back
      the flight's density.
    * IMU.AccX/AccY are gravity only; AccZ is ``nz`` when the flight has it.
"""

from __future__ import annotations

import struct
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from numpy.lib.stride_tricks import sliding_window_view

from . import mavlink_common as ap
from .channels import DEG, REQUIRED
from .errors import DamagedLog, IngestError
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .truth import ElevatorSetup, SimulatedFlight, SysIdRun

MAGIC: Final = b"\xa3\x95"
_FMT_TYPE: Final = 128
_FMT_LENGTH: Final = 89
_FMT_HEAD: Final = MAGIC + bytes([_FMT_TYPE])

#: format character -> numpy dtype (DataFlash is little-endian and packed)
_CHAR_DTYPE: Final = {
    "a": ("<i2", (32,)), "b": "i1", "B": "u1", "g": "<f2", "h": "<i2", "H": "<u2", "i": "<i4",
    "I": "<u4", "f": "<f4", "d": "<f8", "n": "S4", "N": "S16", "Z": "S64", "c": "<i2",
    "C": "<u2", "e": "<i4", "E": "<u4", "L": "<i4", "M": "u1", "q": "<i8", "Q": "<u8",
}  # fmt: skip
_INTEGER_CHARS: Final = "bBhHiIMqQ"  # format characters of integer fields (unscaled)
_STRING_CHARS: Final = "nNZ"
#: format character -> pymavlink's multiplier; it divides by 1/multiplier, and so do we
_CHAR_MULT: Final = {"c": 0.01, "C": 0.01, "e": 0.01, "E": 0.01, "L": 1.0e-7}

_Columns = dict[str, npt.NDArray[Any] | list[str]]  # one message type: {column: values (str list for strings)}
_Times = tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]  # record times: (TimeUS [us], the same [s])

#: the message types read into topics; PARM and MSG go to params and messages
TOPIC_TYPES: Final = ("IMU", "ATT", "AOA", "RCOU", "ARSP", "BARO", "AETR", "MODE", "SIDS", "SIDD", "CTUN", "POS")
WANTED: Final = (*TOPIC_TYPES, "PARM", "MSG")


# --- formats -----------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Format:
    """One FMT record: a message type's layout."""

    type: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]

    @cached_property
    def dtype(self) -> np.dtype:
        """The payload (without the 3 header bytes) as a packed structured dtype."""
        return np.dtype([(c, _CHAR_DTYPE[ch]) for c, ch in zip(self.columns, self.format)])

    def char(self, column: str) -> str:
        return self.format[self.columns.index(column)]


_FMT_FMT: Final = _Format(type=_FMT_TYPE, name="FMT", length=_FMT_LENGTH, format="BBnNZ",
                          columns=("Type", "Length", "Name", "Format", "Columns"))


def _text(raw: bytes) -> str:
    """A fixed-width string field as pymavlink decodes it (UTF-8, else Latin-1, cut at NUL)."""
    try:
        s = raw.decode("utf-8")
    except UnicodeDecodeError:
        s = raw.decode("ISO-8859-1")
    return s.split("\0", 1)[0]


def _parse_fmt(buf: bytes, pos: int, path: str) -> _Format:
    """The FMT record at ``pos``, validated so that walking by its length cannot go wrong."""
    mtype, length, name, fmt, cols = struct.unpack_from("<BB4s16s64s", buf, pos + 3)
    name, fmt, columns = _text(name), _text(fmt), tuple(c for c in _text(cols).split(",") if c)
    where = f"FMT at byte {pos} for type {mtype} ({name!r})"
    if length < 3:
        raise DamagedLog(path, f"{where} declares {length=}; a record is at least 3 bytes", offset=pos)
    bad = sorted(set(fmt) - set(_CHAR_DTYPE))
    if bad:
        raise DamagedLog(path, f"{where} has unknown format characters {bad} in {fmt!r}", offset=pos)
    if len(columns) != len(fmt) or len(set(columns)) != len(columns):
        raise DamagedLog(path, f"{where}: {len(fmt)} format characters {fmt!r} but columns {columns}", offset=pos)
    found = _Format(type=mtype, name=name, length=length, format=fmt, columns=columns)
    if 3 + found.dtype.itemsize != length:
        raise DamagedLog(path, f"{where} declares {length=} but format {fmt!r} needs {3 + found.dtype.itemsize}",
                         offset=pos)
    if mtype == _FMT_TYPE and (length, fmt) != (_FMT_LENGTH, _FMT_FMT.format):
        raise DamagedLog(path, f"{where} redefines FMT itself as {length=} {fmt=}", offset=pos)
    return found


# --- the record walk ----------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Walk:
    """Where every record starts, its type, the formats, and what went wrong."""

    starts: npt.NDArray[np.int64]
    types: npt.NDArray[np.uint8]
    formats: Mapping[int, _Format]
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
        if length == 0 or mtype == _FMT_TYPE or pos + length > n:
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


def _walk(buf: bytes, path: str) -> _Walk:
    """Index every record of a DataFlash log, validating FMTs and noting damage."""
    if not buf:
        raise DamagedLog(path, "empty file", offset=0)
    if buf[:3] != _FMT_HEAD:
        raise DamagedLog(path, f"not a DataFlash log: it starts {buf[:4].hex(' ')}, not a FMT record (a3 95 80)",
                         offset=0)
    if len(buf) < _FMT_LENGTH:
        raise DamagedLog(path, f"truncated: {len(buf)} bytes, less than its first FMT record", offset=0)
    return _tile(buf, path) or _walk_records(buf, path)


def _candidate_formats(buf: bytes, data: npt.NDArray[np.uint8], at: npt.NDArray[np.int64],
                       path: str) -> dict[int, tuple[int, _Format]] | None:
    """{type: (offset, format)} from every FMT-looking header, or None if any is unusable
    or two disagree (then only the sequential walk can tell which ones are records)."""
    found: dict[int, tuple[int, _Format]] = {_FMT_TYPE: (0, _FMT_FMT)}
    for pos in at.tolist():
        if pos + _FMT_LENGTH > data.size:
            return None
        try:
            fmt = _parse_fmt(buf, pos, path)
        except DamagedLog:
            return None
        old = found.get(fmt.type)
        if old is not None and old[1] != fmt:
            return None
        found.setdefault(fmt.type, (pos, fmt))
    return found


def _tile(buf: bytes, path: str) -> _Walk | None:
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
    fmt_at = cand[types == _FMT_TYPE]
    formats = _candidate_formats(buf, data, fmt_at, path)
    if formats is None:
        return None
    lengths = np.zeros(256, np.int64)
    for mtype, (_, fmt) in formats.items():
        lengths[mtype] = fmt.length
    known = lengths[types] > 0
    cand, types = cand[known], types[known]
    chain = ap.follow_chain(cand, cand + lengths[types], data.size)
    if chain is None or np.count_nonzero(types[chain] == _FMT_TYPE) != fmt_at.size:
        return None
    starts, types = cand[chain], types[chain]
    present, first = np.unique(types, return_index=True)
    if any(starts[i] < formats[int(t)][0] for t, i in zip(present, first) if t != _FMT_TYPE):
        return None
    return _Walk(starts=starts, types=types, formats={t: f for t, (_, f) in formats.items()}, issues=(), partial=False)


def _walk_records(buf: bytes, path: str) -> _Walk:
    """The sequential walk: resynchronises after damage and reports it."""
    lengths = [0] * 256
    lengths[_FMT_TYPE] = _FMT_LENGTH
    formats: dict[int, _Format] = {_FMT_TYPE: _FMT_FMT}
    starts: list[int] = []
    issues: list[LogIssue] = []
    n, pos = len(buf), 0
    while (pos := _run(buf, pos, lengths, starts)) < n:
        if buf[pos:pos + 2] == MAGIC and pos + 3 <= n and lengths[buf[pos + 2]] and pos + lengths[buf[pos + 2]] > n:
            issues.append(LogIssue(kind="truncated", message=f"last record cut after {n - pos} bytes", offset=pos))
            break
        if buf[pos:pos + 3] == _FMT_HEAD and pos + _FMT_LENGTH <= n:
            fmt = _parse_fmt(buf, pos, path)
            old = formats.get(fmt.type)
            if old is not None and (old.name, old.format, old.columns) != (fmt.name, fmt.format, fmt.columns):
                issues.append(LogIssue(kind="corrupt", offset=pos, message=(
                    f"FMT redefines type {fmt.type} ({old.name} {old.format} -> {fmt.name} {fmt.format}); "
                    "reading stopped there")))
                break
            formats[fmt.type], lengths[fmt.type] = fmt, fmt.length
            starts.append(pos)
            pos += _FMT_LENGTH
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
    return _Walk(starts=arr, types=types, formats=formats, issues=tuple(issues), partial=bool(issues))


# --- decoding -------------------------------------------------------------------------


def _scaled(values: npt.NDArray, char: str) -> npt.NDArray:
    """Apply pymavlink's multiplier for ``char`` (division by 1/multiplier, bit-identical)."""
    mult = _CHAR_MULT.get(char)
    return values if mult is None else values.astype(np.float64) / (1.0 / mult)


def _decode(data: npt.NDArray[np.uint8], fmt: _Format, offsets: npt.NDArray[np.int64]) -> dict[str, npt.NDArray]:
    """Every record of one type at once: {column: values as pymavlink reports them}."""
    size = fmt.length - 3
    rows = sliding_window_view(data, size)[offsets + 3] if offsets.size else np.zeros((0, size), np.uint8)
    rec = np.ascontiguousarray(rows).view(fmt.dtype).reshape(-1)
    return {col: _scaled(rec[col], ch) for col, ch in zip(fmt.columns, fmt.format)}


def _fmtu_instances(data: npt.NDArray[np.uint8], walk: _Walk) -> dict[int, str]:
    """{type: instance column} from FMTU records whose UnitIds mark a field with '#'."""
    fmtu = next((f for f in walk.formats.values() if f.name == "FMTU"), None)
    if (fmtu is None or not {"FmtType", "UnitIds"} <= set(fmtu.columns)
            or fmtu.char("FmtType") not in _INTEGER_CHARS or fmtu.char("UnitIds") not in _STRING_CHARS):
        return {}  # no FMTU, or one laid out unlike ArduPilot's: the default instance columns
    cols = _decode(data, fmtu, walk.offsets(fmtu.type))
    found: dict[int, str] = {}
    for mtype, units in zip(cols["FmtType"], cols["UnitIds"]):
        fmt, ids = walk.formats.get(int(mtype)), _text(bytes(units))
        if fmt is not None and "#" in ids and ids.index("#") < len(fmt.columns):
            found[fmt.type] = fmt.columns[ids.index("#")]
    return found


def _usable_layouts(raw: Mapping[str, _Columns]) -> tuple[dict[str, _Columns], list[LogIssue]]:
    """``raw`` without PARM and MSG when their FMT gives the fields ``_assemble`` reads another
    kind (a string where a number belongs, an array): those are reported, not read."""
    usable, issues = dict(raw), []
    for name, column in (("PARM", "Value"), ("MSG", "TimeUS")):
        values = raw.get(name, {}).get(column)
        if values is not None and not (isinstance(values, np.ndarray) and values.ndim == 1):
            del usable[name]
            issues.append(LogIssue(kind="corrupt", message=f"{name} records ignored: their FMT makes {column} "
                                   "something other than a number"))
    return usable, issues


def _default_instance(fmt: _Format) -> str | None:
    """Without FMTU: an integer column named ``I`` is the instance (IMU, BARO, ARSP ...)."""
    return "I" if "I" in fmt.columns and fmt.char("I") in "bBhH" else None


def _fast_columns(buf: bytes, walk: _Walk) -> tuple[dict[str, _Columns], dict[str, str | None]]:
    """The wanted types decoded with numpy, and their instance columns."""
    data = np.frombuffer(buf, np.uint8)
    marked = _fmtu_instances(data, walk)
    raw: dict[str, _Columns] = {}
    instances: dict[str, str | None] = {}
    for fmt in walk.formats.values():
        if fmt.name not in WANTED:
            continue
        cols: _Columns = dict(_decode(data, fmt, walk.offsets(fmt.type)))
        for col, ch in zip(fmt.columns, fmt.format):
            if ch in "nNZ":
                cols[col] = [_text(bytes(v)) for v in cols[col]]
        raw[fmt.name] = cols
        instances[fmt.name] = marked.get(fmt.type, _default_instance(fmt))
    return raw, instances


# --- assembling a FlightLog -----------------------------------------------------------


@np.errstate(invalid="ignore")  # copying a float32 signalling NaN from the file to float64 warns
def _topics(name: str, cols: Mapping[str, npt.NDArray | list[str]], instance: str | None) -> dict[str, Topic]:
    """One message type's columns as topics, split by instance when it has one."""
    numeric = {k: v for k, v in cols.items() if isinstance(v, np.ndarray) and v.ndim == 1}
    if "TimeUS" not in numeric or numeric["TimeUS"].size == 0:
        return {}  # a FMT without records is no topic
    time_s = numeric["TimeUS"].astype(np.float64) * 1e-6
    if instance is None or instance not in numeric or numeric[instance].dtype.kind not in "iub":
        return {name: Topic(time_s=time_s, columns=numeric)}
    inst = numeric[instance]
    topics = {}
    for i in np.unique(inst):
        sel = inst == i
        topics[f"{name}[{int(i)}]"] = Topic(time_s=time_s[sel], columns={k: v[sel] for k, v in numeric.items()})
    return topics


def _assemble(path: str, raw: Mapping[str, Mapping[str, npt.NDArray | list[str]]],
              instances: Mapping[str, str | None], issues: Sequence[LogIssue], partial: bool) -> FlightLog:
    """The FlightLog from decoded columns; shared by the fast and the reference reader."""
    raw, unusable = _usable_layouts(raw)
    issues = [*issues, *unusable]
    params: dict[str, float] = {}
    parm = raw.get("PARM", {})
    for name, value in zip(parm.get("Name", []), parm.get("Value", [])):
        params.setdefault(str(name), float(value))  # the first value is the one in force at the start
    msg = raw.get("MSG", {})
    times = np.asarray(msg.get("TimeUS", []), dtype=np.float64) * 1e-6
    messages = tuple((float(t), str(text)) for t, text in zip(times, msg.get("Message", [])))
    topics: dict[str, Topic] = {}
    for name in TOPIC_TYPES:
        if name in raw:
            topics.update(_topics(name, raw[name], instances.get(name)))
    if issues and not (topics or params or messages):
        raise DamagedLog(path, f"nothing readable: {issues[0].message}", offset=issues[0].offset)
    if issues:
        warnings.warn(ap.issues_summary(path, issues), stacklevel=3)
    return FlightLog(format="dataflash", source=path, topics=dict(sorted(topics.items())), params=params,
                     messages=messages, issues=tuple(issues), partial=partial)


def _read_bytes(path: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as err:
        raise IngestError(path, f"cannot read: {err.strerror or err}") from None


# --- public interface: sniff, read, read_reference --------------------------------------


def sniff(head: bytes) -> bool:
    """True when ``head`` (the first bytes of a file) starts like a DataFlash log (``A3 95``)."""
    return head[:2] == MAGIC


def read(path: str | Path) -> FlightLog:
    """Read a DataFlash log with the fast path (one record walk, numpy decoding per type).

    Parameters
    ----------
    path : str or Path
        The ``.bin`` file.

    Returns
    -------
    FlightLog
        Topics as described in the module docstring. A damaged file gives what could be
        read, ``partial=True`` and one ``LogIssue`` per problem (and one UserWarning).

    Raises
    ------
    DamagedLog
        The file is empty, does not start with a FMT record, or has an FMT whose length is
        under 3 bytes or disagrees with its format string.
    IngestError
        The file cannot be read.
    """
    path = str(path)
    buf = _read_bytes(path)
    walk = _walk(buf, path)
    raw, instances = _fast_columns(buf, walk)
    return _assemble(path, raw, instances, walk.issues, walk.partial)


def _reference_columns(reader: Any) -> tuple[dict[str, _Columns], dict[str, str | None]]:
    """Drain ``reader.recv_match`` over the wanted types into numpy columns."""
    rows: dict[str, list[list[object]]] = {}
    formats: dict[str, object] = {}
    while (m := reader.recv_match(type=list(WANTED))) is not None:
        name = m.get_type()
        formats.setdefault(name, m.fmt)
        rows.setdefault(name, []).append([getattr(m, c) for c in m.fmt.columns])
    raw: dict[str, _Columns] = {}
    instances: dict[str, str | None] = {}
    for name, table in rows.items():
        pfmt = formats[name]
        fmt = _Format(type=pfmt.type, name=name, length=pfmt.len, format=pfmt.format, columns=tuple(pfmt.columns))
        cols: _Columns = {}
        for i, (col, ch) in enumerate(zip(fmt.columns, fmt.format)):
            values = [row[i] for row in table]
            if ch in "nNZ":
                cols[col] = [str(v) for v in values]
            elif ch != "a":
                cols[col] = np.array(values, dtype=np.float64 if ch in _CHAR_MULT else fmt.dtype[col])
        raw[name] = cols
        instances[name] = pfmt.instance_field or _default_instance(fmt)
    return raw, instances


def read_reference(path: str | Path) -> FlightLog:
    """Read a DataFlash log with pymavlink's plain ``DFReader_binary.recv_match`` loop.

    The baseline for ``read``: same parameters, returns and errors. The file is walked
    once first, only to reject the FMT records that make pymavlink's indexers loop or
    stop silently; the values all come from pymavlink.
    """
    path = str(path)
    walk = _walk(_read_bytes(path), path)
    ap.import_mavutil()
    from pymavlink import DFReader

    try:
        reader = DFReader.DFReader_binary(path, zero_time_base=True)
    except (struct.error, ValueError, IndexError, KeyError) as err:
        raise DamagedLog(path, f"pymavlink cannot open it: {err}") from None
    try:
        raw, instances = _reference_columns(reader)
    except (struct.error, ValueError, IndexError, KeyError) as err:
        raise DamagedLog(path, f"pymavlink cannot parse it: {err}") from None
    finally:
        reader.close()
    return _assemble(path, raw, instances, walk.issues, walk.partial)


# --- canonical channels and system-ID windows --------------------------------------------

_SOURCES: Final = {
    "q": (ap.Source(name="q", topic="IMU", column="GyrY", unit="rad/s"),),
    "theta": (ap.Source(name="theta", topic="ATT", column="Pitch", scale=DEG, unit="rad"),),
    "phi": (ap.Source(name="phi", topic="ATT", column="Roll", scale=DEG, unit="rad"),),
    "alpha": (ap.Source(name="alpha", topic="AOA", column="AOA", scale=DEG, unit="rad", estimated=True,
                        note="(autopilot estimate from EKF velocity and wind)"),),
    "altitude": (ap.Source(name="altitude", topic="BARO", column="Alt", unit="m"),
                 ap.Source(name="altitude", topic="POS", column="Alt", unit="m", note="(EKF, above mean sea level)")),
    "nz": (ap.Source(name="nz", topic="IMU", column="AccZ", unit="m/s^2"),),
}


def _pressure(log: FlightLog) -> tuple[npt.NDArray, npt.NDArray, npt.NDArray, str] | None:
    found = ap.field(log, "BARO", "Press")
    if found is None or "Temp" not in found[1].columns:
        return None
    name, baro = found
    temp_k = np.asarray(baro.columns["Temp"], dtype=float) + ap.KELVIN
    return baro.time_s, np.asarray(baro.columns["Press"], dtype=float), temp_k, (
        f"{name}.Press and {name}.Temp (the sensor's temperature, which may read warm)")


def _airspeed(log: FlightLog, rho: Channel | None) -> Channel | None:
    for base, column in (("ARSP", "Airspeed"), ("CTUN", "As")):
        found = ap.field(log, base, column)
        if found is not None:
            name, topic = found
            return ap.tas_channel(topic.time_s, np.asarray(topic.columns[column], float), rho, f"{name}.{column}")
    return None


def _elevator(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    servo = ap.elevator_servo(log, elevator)
    found = ap.field(log, "RCOU", f"C{servo.channel}")
    if found is None:
        return None
    name, rcou = found
    return ap.de_channel(rcou.time_s, rcou.columns[f"C{servo.channel}"], servo, f"{name}.C{servo.channel}")


def canonical(log: FlightLog, elevator: ElevatorSetup) -> dict[str, Channel]:
    """Canonical channels in SI, with provenance, from a DataFlash ``FlightLog``.

    Parameters
    ----------
    log : FlightLog
        From ``read`` or ``read_reference``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator; the log only knows PWM.

    Returns
    -------
    dict of str to Channel
        ``q`` (IMU.GyrY [rad/s]), ``theta``/``phi`` (ATT [deg] -> rad), ``alpha`` (AOA.AOA,
        estimated), ``de`` (RCOU.C<n> of the SERVOn_FUNCTION=19 output through the log's
        SERVOn_MIN/TRIM/MAX/REVERSED), ``altitude`` (BARO.Alt, else POS.Alt), ``rho``
        (BARO Press/Temp, else ISA, estimated), ``airspeed`` (ARSP.Airspeed, an EAS, made
        true with rho), ``nz`` (IMU.AccZ), each when the log has it.

    Raises
    ------
    MissingChannel
        When ``alpha``, ``q`` or ``de`` cannot be resolved (also when no servo output is
        the elevator); the message lists what the log holds.
    """
    out = ap.resolve(log, _SOURCES)
    rho = ap.rho_channel(_pressure(log), out.get("altitude"))
    extra = {"rho": rho, "airspeed": _airspeed(log, rho), "de": _elevator(log, elevator)}
    out.update({k: v for k, v in extra.items() if v is not None})
    ap.require(log, out, REQUIRED)
    return out


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """The system-ID runs in the log, as ``(t_start_s, t_end_s)`` [s] vehicle time.

    Each run is the span of its SIDD records; SIDD restarts its ``Time`` at every run and a
    SIDS record opens each run. A SIDS without SIDD records gives ``(t, t + TR)``.
    """
    sids = ap.first_instance(log, "SIDS")
    starts = sids[1].time_s if sids is not None else np.zeros(0)
    sidd = ap.field(log, "SIDD", "Time")
    if sidd is None:
        rec = sids[1].columns.get("TR") if sids is not None else None
        return [(float(t), float(t + r)) for t, r in zip(starts, rec)] if rec is not None else []
    t, wave = sidd[1].time_s, np.asarray(sidd[1].columns["Time"], float)
    if t.size == 0:
        return []
    run = np.searchsorted(starts, t, side="right")  # how many SIDS precede each SIDD
    breaks = (np.diff(wave) < 0) | (np.diff(run) > 0)
    edges = np.concatenate([[0], np.flatnonzero(breaks) + 1, [t.size]])
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[:-1], edges[1:])]


# --- writing --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Spec:
    """A message type as ArduPlane defines it (LogStructure): id, format, labels, units."""

    type: int
    name: str
    format: str
    columns: str
    units: str
    mults: str

    @cached_property
    def fmt(self) -> _Format:
        cols = tuple(self.columns.split(","))
        return _Format(type=self.type, name=self.name, length=3 + np.dtype(
            [(c, _CHAR_DTYPE[ch]) for c, ch in zip(cols, self.format)]).itemsize, format=self.format, columns=cols)


_RC = ",".join(f"C{n}" for n in range(1, 15))
#: ArduPlane's definitions (AP_Logger, AP_InertialSensor, AP_AHRS, AP_Baro, ArduPlane/Log.cpp,
#: systemid.cpp); type ids differ between firmwares and are ours.
_SPECS: Final = {s.name: s for s in (
    _Spec(type=64, name="UNIT", format="QbZ", columns="TimeUS,Id,Label", units="s--", mults="F--"),
    _Spec(type=65, name="MULT", format="Qbd", columns="TimeUS,Id,Mult", units="s--", mults="F--"),
    _Spec(type=66, name="FMTU", format="QBNN", columns="TimeUS,FmtType,UnitIds,MultIds", units="s---", mults="F---"),
    _Spec(type=67, name="PARM", format="QNff", columns="TimeUS,Name,Value,Default", units="s---", mults="F---"),
    _Spec(type=68, name="MSG", format="QZ", columns="TimeUS,Message", units="s-", mults="F-"),
    _Spec(type=69, name="MODE", format="QMBB", columns="TimeUS,Mode,ModeNum,Rsn", units="s---", mults="F---"),
    _Spec(type=70, name="IMU", format="QBffffffIIfBBHH",
          columns="TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
          units="s#EEEooo--O--zz", mults="F-000000-----00"),
    _Spec(type=71, name="ATT", format="QccccCCCCB",
          columns="TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF",
          units="sddddhhdh-", mults="FBBBBBBBB-"),
    _Spec(type=72, name="AOA", format="Qff", columns="TimeUS,AOA,SSA", units="sdd", mults="F00"),
    _Spec(type=73, name="RCOU", format="Q" + "H" * 14, columns="TimeUS," + _RC, units="s" + "Y" * 14,
          mults="F" + "-" * 14),
    _Spec(type=74, name="ARSP", format="QBffcffBBffB",
          columns="TimeUS,I,Airspeed,DiffPress,Temp,RawPress,Offset,U,H,Hp,TR,Pri",
          units="s#nPOPP-----", mults="F-00B00-----"),
    _Spec(type=75, name="BARO", format="QBffcfIffB",
          columns="TimeUS,I,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health",
          units="s#mPOnsmO-", mults="F-00B0C?0-"),
    _Spec(type=76, name="AETR", format="Qfffffff", columns="TimeUS,Ail,Elev,Thr,Rudd,Flap,Steer,SS",
          units="s-------", mults="F-------"),
    _Spec(type=77, name="SIDS", format="QBfffffff", columns="TimeUS,Ax,Mag,FSt,FSp,TFin,TC,TR,TFout",
          units="s--ssssss", mults="F--------"),
    _Spec(type=78, name="SIDD", format="Qfffffffff", columns="TimeUS,Time,Targ,F,Gx,Gy,Gz,Ax,Ay,Az",
          units="ss-zkkkooo", mults="F---------"),
)}  # fmt: skip
_UNITS: Final = {"-": "", "s": "s", "#": "instance", "E": "rad/s", "o": "m/s/s", "O": "degC", "z": "Hz",
                 "d": "deg", "h": "degheading", "Y": "us", "n": "m/s", "P": "Pa", "m": "m", "k": "deg/s"}
_MULTS: Final = {"-": 0.0, "?": 1.0, "0": 1.0, "B": 1e-2, "C": 1e-3, "F": 1e-6}


@dataclass(frozen=True, kw_only=True)
class _Batch:
    """Records of one type to be written: TimeUS [us] and the other columns (raw values)."""

    spec: _Spec
    time_us: npt.NDArray[np.int64]
    values: Mapping[str, npt.ArrayLike] = field(default_factory=dict)

    def matrix(self) -> npt.NDArray[np.uint8]:
        """(n, length) bytes, header included."""
        fmt = self.spec.fmt
        rec = np.zeros(self.time_us.size, dtype=[("head", "u1", (3,)), *[(c, fmt.dtype[c]) for c in fmt.columns]])
        rec["head"] = (0xA3, 0x95, fmt.type)
        rec["TimeUS"] = self.time_us
        for col, v in self.values.items():
            rec[col] = v
        return rec.view(np.uint8).reshape(self.time_us.size, fmt.length)


def _clock(flight: SimulatedFlight, rate_hz: float, stream: int, jitter_s: float = 200e-6) -> _Times:
    """Jittered record times: TimeUS [us] and the same instants in seconds."""
    us = np.round(flight.sample_times(rate_hz, jitter_s=jitter_s, stream=stream) * 1e6).astype(np.int64)
    return us, us * 1e-6


def _centi(x: npt.ArrayLike) -> npt.NDArray:
    """A value logged with format c/C (hundredths, rounded)."""
    return np.round(np.asarray(x) * 100.0)


def _imu(flight: SimulatedFlight, instance: int) -> _Batch:
    us, t = _clock(flight, 200.0, stream=1 + instance, jitter_s=20e-6)
    f = ap.specific_force(flight, t)
    return _Batch(spec=_SPECS["IMU"], time_us=us, values=dict(
        I=instance, GyrY=flight.sample("q", t), AccX=f[0], AccY=f[1], AccZ=f[2], T=45.0, GH=1, AH=1,
        GHz=1000, AHz=1000))


def _att(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 25.0, stream=3)
    roll, pitch = _centi(np.rad2deg(ap.optional(flight, "phi", t))), _centi(np.rad2deg(flight.sample("theta", t)))
    return _Batch(spec=_SPECS["ATT"], time_us=us, values=dict(
        DesRoll=roll, Roll=roll, DesPitch=pitch, Pitch=pitch, DesYaw=9000, Yaw=9000, ErrRP=2, ErrYaw=2, AEKF=3))


def _aoa(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 10.0, stream=4)
    return _Batch(spec=_SPECS["AOA"], time_us=us, values=dict(AOA=np.rad2deg(flight.sample("alpha", t))))


def _rcou(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 25.0, stream=5)
    values: dict[str, npt.ArrayLike] = {}
    for n, function in ap.servo_functions(flight.servo.channel).items():
        values[f"C{n}"] = ap.elevator_pwm(flight, t) if function == ap.ELEVATOR_FUNCTION else (1500 if function else 0)
    return _Batch(spec=_SPECS["RCOU"], time_us=us, values=values)


def _aetr(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 25.0, stream=8)
    cmd = flight.servo.command_from_de(flight.sample("de", t))
    scaler = 15.0 / np.maximum(ap.airspeed_eas(flight, t), 1.0)  # SCALING_SPEED / EAS
    return _Batch(spec=_SPECS["AETR"], time_us=us, values=dict(Elev=cmd * 4500.0, Thr=50.0, SS=scaler))


def _arsp(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 10.0, stream=6)
    eas = ap.airspeed_eas(flight, t)
    dp = eas**2 / 1.9936  # ARSPD_RATIO: airspeed = sqrt(ratio * dp)
    temp = _centi(ap.isa_temperature(flight.sample("altitude", t)) - ap.KELVIN)
    return _Batch(spec=_SPECS["ARSP"], time_us=us, values=dict(
        Airspeed=eas, DiffPress=dp, Temp=temp, RawPress=dp, U=1, H=1, Hp=1.0))


def _baro(flight: SimulatedFlight) -> _Batch:
    us, t = _clock(flight, 10.0, stream=7)
    alt = flight.sample("altitude", t)
    temp = _centi(ap.isa_temperature(alt) - ap.KELVIN)
    press = flight.sample("rho", t) * ap.R_AIR * (temp / 100.0 + ap.KELVIN)  # with the temperature as logged
    climb = np.gradient(alt, t) if t.size > 1 else np.zeros_like(t)
    return _Batch(spec=_SPECS["BARO"], time_us=us, values=dict(
        Alt=alt, Press=press, Temp=temp, CRt=climb, SMS=us // 1000, GndTemp=15.0, Health=1))


def _chirp(run: SysIdRun, tau: npt.NDArray[np.float64]) -> tuple[npt.NDArray, npt.NDArray]:
    """Linear sweep ``(sample, frequency [Hz])`` at run time ``tau`` [s], raised-cosine fades."""
    span = run.t_stop_s - run.t_start_s
    freq = run.f_start_hz + (run.f_stop_hz - run.f_start_hz) * tau / span
    phase = 2 * np.pi * (run.f_start_hz * tau + 0.5 * (run.f_stop_hz - run.f_start_hz) * tau**2 / span)
    fade_in = np.clip(tau / max(run.fade_in_s, 1e-9), 0, 1)
    fade_out = np.clip((span - tau) / max(run.fade_out_s, 1e-9), 0, 1)
    window = (0.5 - 0.5 * np.cos(np.pi * fade_in)) * (0.5 - 0.5 * np.cos(np.pi * fade_out))
    return run.magnitude * window * np.sin(phase), freq


def _sysid(flight: SimulatedFlight) -> list[_Batch]:
    us, t = _clock(flight, 50.0, stream=9)
    batches = []
    for run in flight.sysid:
        t0 = int(round(run.t_start_s * 1e6))
        on = (t >= run.t_start_s) & (t <= run.t_stop_s)
        targ, freq = _chirp(run, t[on] - run.t_start_s)
        f = ap.specific_force(flight, t[on])
        batches += [
            _Batch(spec=_SPECS["SIDS"], time_us=np.array([t0]), values=dict(
                Ax=run.axis, Mag=run.magnitude, FSt=run.f_start_hz, FSp=run.f_stop_hz, TFin=run.fade_in_s, TC=0.0,
                TR=run.t_stop_s - run.t_start_s, TFout=run.fade_out_s)),
            _Batch(spec=_SPECS["SIDD"], time_us=us[on], values=dict(
                Time=t[on] - run.t_start_s, Targ=targ, F=freq, Gy=np.rad2deg(flight.sample("q", t[on])),
                Ax=f[0], Ay=f[1], Az=f[2])),
            _text_batch([(t0, f"SystemID Starting: axis={run.axis}"),
                         (int(round(run.t_stop_s * 1e6)), "SystemID stopped")]),
        ]
    return batches


def _text_batch(items: Sequence[tuple[int, str]]) -> _Batch:
    return _Batch(spec=_SPECS["MSG"], time_us=np.array([u for u, _ in items], dtype=np.int64),
                  values=dict(Message=[s.encode("ascii")[:64] for _, s in items]))


def _modes(flight: SimulatedFlight) -> _Batch:
    changes = ap.plane_mode_changes(flight)
    number = [n for _, _, n in changes]
    reason = [0] + [1] * (len(changes) - 1)  # ModeReason: UNKNOWN at boot, then RC_COMMAND
    us = np.array([int(round(t * 1e6)) for t, _, _ in changes], dtype=np.int64)
    return _Batch(spec=_SPECS["MODE"], time_us=us, values=dict(Mode=number, ModeNum=number, Rsn=reason))


def _preamble(flight: SimulatedFlight) -> list[_Batch]:
    """UNIT, MULT, FMTU, PARM and the firmware banner, all at TimeUS 0."""
    at_zero = partial(np.zeros, dtype=np.int64)
    specs = [s for s in _SPECS.values() if s.name not in ("UNIT", "MULT")]
    params = ap.autopilot_params(flight)
    default = {k: float(v) for k, v in params.items()}
    for n, f in ap.servo_functions(2).items():  # ArduPlane's defaults: elevator on 2
        default.update({f"SERVO{n}_FUNCTION": f, f"SERVO{n}_MIN": 1100, f"SERVO{n}_MAX": 1900,
                        f"SERVO{n}_TRIM": 1500, f"SERVO{n}_REVERSED": 0})
    return [
        _Batch(spec=_SPECS["UNIT"], time_us=at_zero(len(_UNITS)), values=dict(
            Id=[ord(k) for k in _UNITS], Label=[v.encode() for v in _UNITS.values()])),
        _Batch(spec=_SPECS["MULT"], time_us=at_zero(len(_MULTS)), values=dict(
            Id=[ord(k) for k in _MULTS], Mult=list(_MULTS.values()))),
        _Batch(spec=_SPECS["FMTU"], time_us=at_zero(len(specs)), values=dict(
            FmtType=[s.type for s in specs], UnitIds=[s.units.encode() for s in specs],
            MultIds=[s.mults.encode() for s in specs])),
        _Batch(spec=_SPECS["PARM"], time_us=at_zero(len(params)), values=dict(
            Name=[k.encode() for k in params], Value=list(params.values()), Default=[default[k] for k in params])),
        _text_batch([(0, "ArduPlane V4.5.7 (indicial synthetic log)")]),
    ]


def _fmt_record(spec: _Spec) -> bytes:
    fmt = spec.fmt
    return _FMT_HEAD + struct.pack("<BB4s16s64s", fmt.type, fmt.length, fmt.name.encode(), fmt.format.encode(),
                                   spec.columns.encode())


def _interleave(batches: Sequence[_Batch]) -> bytes:
    """All records in TimeUS order (ties: batch order, then record order)."""
    mats = [b.matrix() for b in batches]
    times = np.concatenate([b.time_us for b in batches])
    rank = np.concatenate([np.full(b.time_us.size, i) for i, b in enumerate(batches)])
    lengths = np.concatenate([np.full(m.shape[0], m.shape[1]) for m in mats]).astype(np.int64)
    order = np.lexsort((np.arange(times.size), rank, times))
    starts = np.empty_like(lengths)
    starts[order] = np.cumsum(lengths[order]) - lengths[order]
    out = np.empty(int(lengths.sum()), dtype=np.uint8)
    first = 0
    for m in mats:
        pos = starts[first:first + m.shape[0]]
        out[pos[:, None] + np.arange(m.shape[1])] = m
        first += m.shape[0]
    return out.tobytes()


def write(flight: SimulatedFlight, path: str | Path) -> None:
    """Write ``flight`` as the DataFlash log ArduPlane would record (see the module docstring).

    The same flight (including its ``seed``) always gives the same bytes.

    Parameters
    ----------
    flight : SimulatedFlight
        The flight; its ``t = 0`` is taken as the vehicle's boot.
    path : str or Path
        Where to write the ``.bin`` file.
    """
    ap.check_boot_time(flight)
    fmt_fmt = _Spec(type=_FMT_TYPE, name="FMT", format="BBnNZ", columns="Type,Length,Name,Format,Columns",
                    units="-b---", mults="-----")
    head = b"".join(_fmt_record(s) for s in (fmt_fmt, *_SPECS.values()))
    data = [_imu(flight, 0), _imu(flight, 1), _att(flight), _aoa(flight), _rcou(flight), _aetr(flight),
            _arsp(flight), _baro(flight), _modes(flight), *_sysid(flight)]
    Path(path).write_bytes(head + _interleave(_preamble(flight)) + _interleave(data))


__all__ = ["canonical", "read", "read_reference", "sniff", "sysid_windows", "write"]

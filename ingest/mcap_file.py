"""MCAP (``.mcap``): sniffing, a writer (ROS 2 CDR or JSON), a fast reader and the plain
library loop it is tested against, and canonical channels for the common topic layouts.

Topic layouts understood (presets):

* PX4 ROS 2 bridge: ``/fmu/out/<topic>`` with an optional ``_v<N>`` version suffix
  (PX4 >= 1.16), ``px4_msgs`` types, CDR or JSON encoded. Such topics are keyed in the
  FlightLog by the bare uORB name (``/fmu/out/airspeed_validated_v1`` ->
  ``airspeed_validated``), with columns flattened as pyulog names them (``xyz[1]``,
  ``control[0]``), so the PX4 resolution table of ``ingest.ulog`` serves both formats.
* MAVROS: ``/mavros/imu/data`` (``sensor_msgs/Imu``, FLU body axes: q = -angular_velocity.y,
  pitch = -pitch of the ENU/FLU orientation) and ``/mavros/rc/out`` (``mavros_msgs/RCOut``
  PWM channels [us], mapped through ArduPilot's ``SERVOn_*`` parameters when the log has them).
* A user mapping ``{canonical name: {"topic": ..., "field": ..., "scale": ...}}`` (as read
  from a TOML table): ``value = field * scale`` in the canonical SI unit.

Other topics keep their full name. ``time_s`` is the payload's own clock: ``timestamp``
[us] (PX4), else ``header.stamp`` [s], else the recording time ``log_time`` [ns].

Parameters travel on ``/indicial/params`` (``PARAMS_TOPIC``): one ``std_msgs/String``
(or JSON ``{"data": ...}``) message whose ``data`` is a JSON object ``{name: value}``,
written at the start of the recording. PX4's bridge publishes no parameters; this is the
writer's own convention, documented so that other tools can produce it.

Reading. ``read_reference`` is the plain ``iter_decoded_messages`` loop. ``read`` uses the
summary's chunk and message indexes to decompress only chunks holding wanted channels, and
decodes flat CDR messages (primitive fields and fixed arrays, as every ``px4_msgs`` type
used here) for a whole channel at once with numpy; everything else goes through the
library decoders (ROS 2, protobuf, JSON). A file without a usable summary (truncated,
unindexed) is streamed record by record up to the damage and flagged ``partial``.

mcap and its support packages are imported lazily, inside the functions that need them.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import struct
import warnings
import zlib
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np

from . import ros2_msgs, ulog
from .channels import CANONICAL, REQUIRED
from .errors import DamagedLog, IngestError, UnknownFormat
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .ros2_msgs import PRIMITIVES, MsgField
from .truth import ElevatorSetup, ServoSetup, SimulatedFlight

MAGIC: Final = b"\x89MCAP0\r\n"
PARAMS_TOPIC: Final = "/indicial/params"
MAVROS_IMU: Final = "/mavros/imu/data"
MAVROS_RC_OUT: Final = "/mavros/rc/out"
_PX4_TOPIC: Final = re.compile(r"^/fmu/out/(?P<name>[a-z0-9_]+?)(?:_v(?P<version>[0-9]+))?$")
_MAX_CHUNK_BYTES: Final = 1 << 30
_INFLATION_RATIO: Final = 64  # all chunks together may hold this many times the file size ...
_INFLATION_FLOOR: Final = 8 << 20  # ... or this many bytes [bytes], whichever is more
_MESSAGE_HEADER: Final = 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log_time 8 + publish_time 8
Encoding = Literal["ros2", "json"]


def sniff(head: bytes) -> bool:
    """True when ``head`` (the first bytes of a file, >= 8) is the MCAP magic."""
    return head[:8] == MAGIC


def topic_key(topic: str) -> str:
    """FlightLog key of an MCAP topic: the bare uORB name for PX4-bridge topics, else as is."""
    m = _PX4_TOPIC.match(topic)
    return m["name"] if m else topic


def _topic_version(topic: str) -> int:
    m = _PX4_TOPIC.match(topic)
    return int(m["version"]) if m and m["version"] else 0


# --------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------


def bridge_topic(name: str) -> str:
    """The PX4 ROS 2 bridge topic of a uORB topic (``_v<N>`` for a versioned message)."""
    version = ros2_msgs.px4_version(name)
    return f"/fmu/out/{name}" + (f"_v{version}" if version else "")


def _json_type(f: MsgField) -> dict[str, Any]:
    base = {"type": "boolean"} if f.type == "bool" else {"type": "number" if f.type.startswith("float") else "integer"}
    if not f.length:
        return base
    return {"type": "array", "items": base, "minItems": f.length, "maxItems": f.length}


def json_schema(type_name: str, fields: Sequence[MsgField]) -> bytes:
    """A JSON Schema (draft 2020-12) for a flat message, as MCAP's ``jsonschema`` encoding wants."""
    schema = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": type_name, "type": "object",
              "properties": {f.name: _json_type(f) for f in fields}, "required": [f.name for f in fields]}
    return json.dumps(schema, sort_keys=True).encode()


#: JSON Schema of the parameter message (``std_msgs/String``: one string member ``data``)
_STRING_SCHEMA: Final = json.dumps({"$schema": "https://json-schema.org/draft/2020-12/schema",
                                    "title": "std_msgs/msg/String", "type": "object",
                                    "properties": {"data": {"type": "string"}}, "required": ["data"]},
                                   sort_keys=True).encode()


@dataclass(frozen=True, kw_only=True)
class _Outgoing:
    """Messages of one topic ready to write: payload dicts and their clocks [ns]."""

    topic: str
    type_name: str
    msgdef: str
    fields: tuple[MsgField, ...]
    messages: list[dict[str, Any]]
    publish_ns: np.ndarray
    log_ns: np.ndarray


def _outgoing(flight: SimulatedFlight, topics: Collection[str] | None, latency_s: float) -> list[_Outgoing]:
    """Every topic's messages; log time = vehicle time + latency + UTC of the flight start."""
    utc_ns = flight.utc_start_us * 1000
    out = []
    for i, (name, s) in enumerate(ulog.px4_samples(flight, topics).items()):
        rng = np.random.default_rng([flight.seed, 1000 + i])
        publish = s.timestamp_us.astype(np.int64) * 1000 + utc_ns
        latency = np.round(latency_s * 1e9 * (0.5 + rng.random(publish.size))).astype(np.int64)
        columns = {k: v.tolist() for k, v in s.fields.items()}
        rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
        type_name, text = ros2_msgs.PX4_TOPICS[name]
        out.append(_Outgoing(topic=bridge_topic(name), type_name=f"px4_msgs/msg/{type_name}", msgdef=text,
                             fields=ros2_msgs.px4_fields(name), messages=rows, publish_ns=publish,
                             log_ns=publish + latency))
    params = json.dumps(ulog.px4_params(flight), sort_keys=True)
    start = np.array([utc_ns], dtype=np.int64)
    out.insert(0, _Outgoing(topic=PARAMS_TOPIC, type_name="std_msgs/msg/String", msgdef=ros2_msgs.STD_STRING,
                            fields=(), messages=[{"data": params}], publish_ns=start, log_ns=start))
    return out


def _in_log_order(streams: Sequence[_Outgoing]) -> Iterable[tuple[int, int]]:
    """(stream, message) pairs in recording order; ties by stream then message."""
    log = np.concatenate([s.log_ns for s in streams])
    which = np.concatenate([np.full(s.log_ns.size, i) for i, s in enumerate(streams)])
    row = np.concatenate([np.arange(s.log_ns.size) for s in streams])
    order = np.lexsort((row, which, log))
    return zip(which[order].tolist(), row[order].tolist())


def _compression(name: str) -> Any:
    from mcap.writer import CompressionType

    table = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
    if name not in table:
        raise ValueError(f"{name=!r} is not a compression; choose one of {', '.join(table)}")
    return table[name]


def _write_ros2(streams: Sequence[_Outgoing], f: io.BufferedWriter, compression: str, chunk_size: int) -> None:
    from mcap_ros2.writer import Writer

    writer = Writer(f, chunk_size=chunk_size, compression=_compression(compression))
    schemas = [writer.register_msgdef(s.type_name, s.msgdef) for s in streams]
    for i, j in _in_log_order(streams):
        s = streams[i]
        writer.write_message(s.topic, schemas[i], s.messages[j], log_time=int(s.log_ns[j]),
                             publish_time=int(s.publish_ns[j]), sequence=j)
    writer.finish()


def _write_json(streams: Sequence[_Outgoing], f: io.BufferedWriter, compression: str, chunk_size: int) -> None:
    from mcap.writer import Writer

    writer = Writer(f, chunk_size=chunk_size, compression=_compression(compression))
    writer.start(profile="", library="indicial")
    channels = []
    for s in streams:
        schema = json_schema(s.type_name, s.fields) if s.fields else _STRING_SCHEMA
        sid = writer.register_schema(name=s.type_name, encoding="jsonschema", data=schema)
        channels.append(writer.register_channel(topic=s.topic, message_encoding="json", schema_id=sid))
    for i, j in _in_log_order(streams):
        s = streams[i]
        writer.add_message(channels[i], log_time=int(s.log_ns[j]), publish_time=int(s.publish_ns[j]),
                           sequence=j, data=json.dumps(s.messages[j], allow_nan=False).encode())
    writer.finish()


def write(flight: SimulatedFlight, path: str | Path, *, encoding: Encoding = "ros2",
          topics: Collection[str] | None = None, compression: str = "zstd", chunk_size: int = 1 << 20,
          latency_s: float = 2e-3) -> None:
    """Write ``flight`` as an MCAP recording of the PX4 ROS 2 bridge, reproducible byte for byte.

    Parameters
    ----------
    flight : SimulatedFlight
        What to write; its seed fixes timestamp jitter and recording latency.
    path : str or Path
        The ``.mcap`` file to create (overwritten).
    encoding : {"ros2", "json"}
        CDR messages with ``px4_msgs`` ``ros2msg`` schemas (through ``mcap_ros2``), or JSON
        messages with JSON Schemas.
    topics : collection of str, optional
        uORB topics to publish (default ``ulog.DEFAULT_WRITE``), each on ``bridge_topic(name)``.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    chunk_size : int
        Target uncompressed chunk size [bytes].
    latency_s : float
        Mean recording latency [s]: ``log_time = timestamp + U(0.5, 1.5) * latency_s + UTC of
        the flight start`` [ns]; ``publish_time`` has no latency.
    """
    if encoding not in ("ros2", "json"):
        raise ValueError(f"{encoding=!r} must be 'ros2' or 'json'")
    streams = _outgoing(flight, topics, latency_s)
    with open(path, "wb") as f:
        (_write_ros2 if encoding == "ros2" else _write_json)(streams, f, compression, chunk_size)


# --------------------------------------------------------------------------------------
# Decoding helpers shared by read and read_reference
# --------------------------------------------------------------------------------------


class JsonDecoderFactory:
    """An mcap decoder factory (the ``mcap.decoder.DecoderFactory`` interface) for JSON messages."""

    def decoder_for(self, message_encoding: str, schema: Any) -> Callable[[bytes], Any] | None:
        """``json.loads`` for message encoding ``json`` whatever the schema, else None."""
        return json.loads if message_encoding == "json" else None


def decoder_factories() -> list[Any]:
    """ROS 2, protobuf and JSON decoder factories for ``mcap.reader``."""
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    return [Ros2DecoderFactory(), ProtobufDecoderFactory(), JsonDecoderFactory()]


def flatten(value: Any, prefix: str, out: dict[str, Any]) -> None:
    """Flatten a decoded message into ``out``: ``a.b`` for members, ``a[i]`` for elements.

    Handles dicts (JSON), ROS 2 dynamic messages (``__slots__``), protobuf messages and
    sequences; numbers and booleans are leaves; strings are dropped (no numeric column).
    """
    if isinstance(value, (bool, int, float)):
        out[prefix] = value
    elif isinstance(value, np.generic):
        out[prefix] = value.item()
    elif value is None or isinstance(value, str):
        return
    elif isinstance(value, dict):
        for k, v in value.items():
            flatten(v, f"{prefix}.{k}" if prefix else str(k), out)
    elif hasattr(value, "DESCRIPTOR") and hasattr(value, "ListFields"):  # protobuf message
        for fd in value.DESCRIPTOR.fields:
            flatten(getattr(value, fd.name), f"{prefix}.{fd.name}" if prefix else fd.name, out)
    elif hasattr(value, "__slots__") and not hasattr(value, "__len__"):  # mcap_ros2 dynamic message
        for name in value.__slots__:
            flatten(getattr(value, name), f"{prefix}.{name}" if prefix else name, out)
    elif hasattr(value, "__len__") and hasattr(value, "__getitem__"):
        for i in range(len(value)):
            flatten(value[i], f"{prefix}[{i}]", out)


def columns_from_rows(rows: Sequence[Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Columns from flattened messages; a key missing from some rows is NaN there."""
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    cols = {}
    for k in keys:
        if all(k in r for r in rows):
            cols[k] = np.asarray([r[k] for r in rows])
        else:
            cols[k] = np.array([r.get(k, np.nan) for r in rows], dtype=float)
    return cols


def time_base(columns: Mapping[str, np.ndarray], log_time_ns: np.ndarray) -> np.ndarray:
    """Vehicle time [s]: ``timestamp`` [us], else ``header.stamp`` [s], else ``log_time`` [ns]."""
    if "timestamp" in columns:
        return np.asarray(columns["timestamp"], dtype=float) * 1e-6
    if "header.stamp.sec" in columns and "header.stamp.nanosec" in columns:
        return np.asarray(columns["header.stamp.sec"], dtype=float) + np.asarray(columns["header.stamp.nanosec"]) * 1e-9
    return np.asarray(log_time_ns, dtype=float) * 1e-9


def _params(decoded: Any) -> dict[str, float]:
    text = decoded.get("data") if isinstance(decoded, dict) else getattr(decoded, "data", None)
    values = json.loads(text) if isinstance(text, str) else None
    if not isinstance(values, dict):
        raise ValueError("parameter message is not a JSON object")
    return {str(k): float(v) for k, v in values.items()}


@dataclass(frozen=True, kw_only=True)
class FieldMap:
    """Where a canonical channel lives in a log: ``value = topic.field * scale``.

    Parameters
    ----------
    topic : str
        MCAP topic name as recorded (or its FlightLog key).
    field : str
        Flattened column name (``data``, ``vector.y``, ``control[1]``).
    scale : float
        Factor to the canonical SI unit (e.g. 0.017453292519943295 for degrees).
    """

    topic: str
    field: str
    scale: float = 1.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.scale) or self.scale == 0:
            raise ValueError(f"{self.scale=} must be finite and non-zero")


def parse_mapping(mapping: Mapping[str, Mapping[str, Any]] | None) -> dict[str, FieldMap]:
    """Validate a user mapping (canonical name -> {topic, field, scale}) as read from TOML."""
    out: dict[str, FieldMap] = {}
    for name, spec in (mapping or {}).items():
        if name not in CANONICAL:
            raise ValueError(f"mapping names channel {name!r}; canonical channels are {', '.join(CANONICAL)}")
        extra = set(spec) - {"topic", "field", "scale"}
        if extra or not {"topic", "field"} <= set(spec):
            raise ValueError(f"mapping for {name!r} has keys {sorted(spec)}; it needs topic, field and optional scale")
        out[name] = FieldMap(topic=str(spec["topic"]), field=str(spec["field"]), scale=float(spec.get("scale", 1.0)))
    return out


def _selector(mapping: Mapping[str, FieldMap], topics: Collection[str] | Literal["all"] | None) -> Callable[[str], bool]:
    """Which MCAP topics to decode: the presets' and the mapping's, or those asked for."""
    if topics == "all":
        return lambda topic: True
    mapped = {m.topic for m in mapping.values()}
    if topics is not None:
        chosen = set(topics) | mapped | {PARAMS_TOPIC}
        return lambda topic: topic in chosen or topic_key(topic) in chosen
    preset = set(ulog.WANTED)
    return lambda topic: (topic_key(topic) in preset or topic in (MAVROS_IMU, MAVROS_RC_OUT, PARAMS_TOPIC)
                          or topic in mapped or topic_key(topic) in mapped)


# --------------------------------------------------------------------------------------
# Reference reader: the plain library loop
# --------------------------------------------------------------------------------------


@dataclass(kw_only=True)
class _Assembly:
    """What a reader gathered: per-topic flattened columns, parameters, issues."""

    path: Path
    topics: dict[str, Topic] = field(default_factory=dict)
    versions: dict[str, int] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)
    issues: list[LogIssue] = field(default_factory=list)
    partial: bool = False

    @np.errstate(invalid="ignore")  # copying a float32 signalling NaN from the file to float64 warns
    def add(self, topic: str, columns: Mapping[str, np.ndarray], log_time_ns: np.ndarray) -> None:
        """Add a decoded channel; of two versions of one PX4 topic the newer wins."""
        key, version = topic_key(topic), _topic_version(topic)
        if key in self.topics and self.versions[key] >= version:
            self.issues.append(LogIssue(kind="duplicate", message=f"{topic} ignored: {key} already read"))
            return
        self.topics[key] = Topic(time_s=time_base(columns, log_time_ns), columns=columns)
        self.versions[key] = version

    def flightlog(self) -> FlightLog:
        return FlightLog(format="mcap", source=str(self.path), topics=dict(sorted(self.topics.items())),
                         params=self.params, issues=tuple(self.issues), partial=self.partial)


def read_reference(path: str | Path, *, mapping: Mapping[str, Mapping[str, Any]] | None = None,
                   topics: Collection[str] | Literal["all"] | None = None) -> FlightLog:
    """The plain ``iter_decoded_messages`` loop, building the FlightLog message by message.

    The baseline ``read`` is tested and benchmarked against; no damage handling: library
    exceptions propagate.
    """
    from mcap.reader import make_reader

    wanted = _selector(parse_mapping(mapping), topics)
    rows: dict[str, list[dict[str, Any]]] = {}
    times: dict[str, list[int]] = {}
    out = _Assembly(path=Path(path))
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=decoder_factories())
        summary = reader.get_summary()
        names = None if summary is None else sorted({c.topic for c in summary.channels.values() if wanted(c.topic)})
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=names):
            if channel.topic == PARAMS_TOPIC:
                out.params = out.params or _params(decoded)
            elif wanted(channel.topic):
                flat: dict[str, Any] = {}
                flatten(decoded, "", flat)
                rows.setdefault(channel.topic, []).append(flat)
                times.setdefault(channel.topic, []).append(message.log_time)
    for topic in sorted(rows):
        out.add(topic, columns_from_rows(rows[topic]), np.asarray(times[topic]))
    return out.flightlog()


# --------------------------------------------------------------------------------------
# Fast reader
# --------------------------------------------------------------------------------------


class _Damage(Exception):
    """Internal: a damaged part of the file, converted to a LogIssue or DamagedLog."""

    def __init__(self, kind: str, message: str, offset: int | None = None) -> None:
        super().__init__(message)
        self.kind, self.offset = kind, offset


def cdr_layout(fields: Sequence[MsgField]) -> tuple[np.dtype, int]:
    """numpy dtype of a flat little-endian CDR body (after the 4-byte encapsulation header).

    CDR aligns each primitive to its own size, counted from the end of the header.
    """
    names, formats, offsets, pos = [], [], [], 0
    for f in fields:
        pos += -pos % f.size
        names.append(f.name)
        formats.append((PRIMITIVES[f.type][0], (f.length,)) if f.length else PRIMITIVES[f.type][0])
        offsets.append(pos)
        pos += f.size * f.count
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": max(pos, 1)}), pos


def _cdr_columns(fields: Sequence[MsgField], rows: np.ndarray) -> dict[str, np.ndarray] | None:
    """Decode (n, size) payload rows of a flat CDR type at once; None if they do not fit."""
    dtype, size = cdr_layout(fields)
    if rows.shape[1] < 4 + size or not (np.all(rows[:, 0] == 0) and np.all(rows[:, 1] == 1)):
        return None  # not CDR_LE (big-endian or parameter lists): the library decodes it
    body = np.ascontiguousarray(rows[:, 4:4 + dtype.itemsize]).view(dtype).reshape(-1)
    cols: dict[str, np.ndarray] = {}
    for f in fields:
        values = body[f.name]
        # the same dtypes as the library's Python values give: bool, int64, float64
        kind = bool if f.type == "bool" else float if f.type.startswith("float") else np.int64
        if f.length:
            for i in range(f.length):
                cols[f"{f.name}[{i}]"] = values[:, i].astype(kind)
        else:
            cols[f.name] = values.astype(kind)
    return cols


@dataclass(kw_only=True)
class _Gathered:
    """Messages of one channel: sort keys, log times and payloads (rows or bytes)."""

    keys: list[np.ndarray] = field(default_factory=list)  # (position in file) per batch
    log_ns: list[np.ndarray] = field(default_factory=list)
    payloads: list[np.ndarray | list[bytes]] = field(default_factory=list)

    def ordered(self) -> tuple[np.ndarray, np.ndarray | list[bytes]]:
        """Log times and payloads in recording order (log time, then file position)."""
        log = np.concatenate(self.log_ns) if self.log_ns else np.zeros(0, np.int64)
        order = np.lexsort((np.concatenate(self.keys), log)) if self.keys else np.zeros(0, int)
        sizes = {p.shape[1] for p in self.payloads if isinstance(p, np.ndarray)}
        if len(sizes) == 1 and all(isinstance(p, np.ndarray) for p in self.payloads):
            return log[order], np.concatenate(self.payloads)[order]  # type: ignore[arg-type]
        flat = [bytes(r) if isinstance(p, np.ndarray) else r for p in self.payloads for r in p]
        return log[order], [flat[i] for i in order]


@dataclass(kw_only=True)
class _Inflation:
    """What chunk decompression may still produce [bytes]: ``per_chunk`` for any one chunk
    (memory), ``left`` for all of them together. The second bounds the time: the library walks
    a chunk record by record (about 7 MB/s of empty records), and a few kilobytes of zstd can
    declare a gigabyte of them.
    """

    per_chunk: int
    left: int

    @classmethod
    def for_file(cls, size: int, per_chunk: int) -> _Inflation:
        return cls(per_chunk=per_chunk, left=max(_INFLATION_FLOOR, _INFLATION_RATIO * size))

    def take(self, n: int) -> None:
        """Account for a chunk of ``n`` uncompressed bytes, or refuse it."""
        if n > self.per_chunk:
            raise _Damage("corrupt", f"chunk declares {n} uncompressed bytes, more than the limit {self.per_chunk}")
        if n > self.left:
            raise _Damage("corrupt", f"chunk declares {n} uncompressed bytes, more than the limit of "
                          f"{_INFLATION_RATIO} times the file size on all chunks ({self.left} left)")
        self.left -= n


def _decompress(chunk: Any, limit: _Inflation, validate_crc: bool) -> bytes:
    """Uncompressed chunk records, refusing declared sizes that would exhaust memory or time."""
    n = chunk.uncompressed_size
    limit.take(n)
    if chunk.compression == "zstd":
        import zstandard

        if zstandard.frame_content_size(chunk.data) > n:  # zstd trusts the frame's size over max_output_size
            raise _Damage("corrupt", "zstd frame larger than its chunk declares")
        raw = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=n)
    elif chunk.compression == "lz4":
        import lz4.frame

        raw = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=n)
    elif chunk.compression == "":
        raw = chunk.data
    else:
        raise _Damage("corrupt", f"unsupported chunk compression {chunk.compression!r}")
    if len(raw) != n:
        raise _Damage("corrupt", f"chunk holds {len(raw)} bytes, declares {n}")
    if validate_crc and chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc:
        raise _Damage("corrupt", "chunk CRC mismatch")
    return raw


def _read_chunk(f: Any, index: Any, size: int, limit: _Inflation, validate_crc: bool) -> bytes:
    """The decompressed records of the chunk an index entry points to."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk

    start, length = index.chunk_start_offset, index.chunk_length
    if start + length > size or length < 9:
        raise _Damage("corrupt", "chunk index points outside the file", start)
    f.seek(start)
    record = f.read(length)
    if record[0] != 0x06:
        raise _Damage("corrupt", "chunk index does not point at a chunk", start)
    chunk = Chunk.read(ReadDataStream(io.BytesIO(record[9:])))  # bounded: reads cannot exceed the record
    return _decompress(chunk, limit, validate_crc)


def _message_index(f: Any, offset: int, channel_id: int, size: int) -> np.ndarray:
    """Offsets of a channel's messages inside its chunk, from the MessageIndex record."""
    f.seek(offset)
    head = f.read(15)
    if len(head) < 15:
        raise _Damage("truncated", "message index cut off", offset)
    opcode, length, cid, nbytes = struct.unpack("<BQHI", head)
    if opcode != 0x07 or cid != channel_id or nbytes != length - 6 or nbytes % 16 or offset + 9 + length > size:
        raise _Damage("corrupt", "bad message index record", offset)
    entries = np.frombuffer(f.read(nbytes), dtype=[("log_time", "<u8"), ("offset", "<u8")])
    return np.sort(entries["offset"].astype(np.int64))


def _gather(raw: bytes, offsets: np.ndarray, channel_id: int) -> tuple[np.ndarray, np.ndarray | list[bytes]]:
    """Log times [ns] and payloads of the messages at ``offsets`` in a chunk, vectorised."""
    buf = np.frombuffer(raw, np.uint8)
    if offsets.size and (offsets.min() < 0 or offsets.max() + _MESSAGE_HEADER > buf.size):
        raise _Damage("corrupt", "message index points outside its chunk")

    def u(at: int, dtype: str, width: int) -> np.ndarray:
        return buf[(offsets + at)[:, None] + np.arange(width)].copy().view(dtype).reshape(-1)

    lengths = u(1, "<u8", 8).astype(np.int64)
    ok = (buf[offsets] == 0x05) & (u(9, "<u2", 2) == channel_id) & (lengths >= 22)
    if not (ok.all() and np.all(offsets + 9 + lengths <= buf.size)):
        raise _Damage("corrupt", "message index entries do not point at this channel's messages")
    log_ns = u(15, "<u8", 8).astype(np.int64)
    sizes = lengths - 22
    if offsets.size and np.all(sizes == sizes[0]):
        return log_ns, buf[(offsets + _MESSAGE_HEADER)[:, None] + np.arange(sizes[0])]
    return log_ns, [raw[o + _MESSAGE_HEADER:o + _MESSAGE_HEADER + s] for o, s in zip(offsets.tolist(), sizes.tolist())]


def _scan_chunk(raw: bytes, order: int, gathered: Mapping[int, _Gathered]) -> None:
    """Wanted messages of a chunk without message indexes, parsed by the library."""
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    chunk = Chunk(compression="", data=raw, message_start_time=0, message_end_time=0, uncompressed_crc=0,
                  uncompressed_size=len(raw))
    found: dict[int, tuple[list[int], list[int], list[bytes]]] = {}
    for i, record in enumerate(breakup_chunk(chunk)):
        if isinstance(record, Message) and record.channel_id in gathered:
            keys, logs, payloads = found.setdefault(record.channel_id, ([], [], []))
            keys.append((order << 40) + i)
            logs.append(record.log_time)
            payloads.append(record.data)
    for cid, (keys, logs, payloads) in found.items():
        gathered[cid].keys.append(np.asarray(keys, np.int64))
        gathered[cid].log_ns.append(np.asarray(logs, np.int64))
        gathered[cid].payloads.append(payloads)


def _gather_indexed(f: Any, summary: Any, wanted_ids: Collection[int], size: int, limit: _Inflation,
                    validate_crc: bool, issues: list[LogIssue]) -> dict[int, _Gathered]:
    """Wanted channels' messages via the summary: only chunks that hold them are read."""
    gathered = {cid: _Gathered() for cid in wanted_ids}
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    for order, index in enumerate(chunks):
        here = [cid for cid in index.message_index_offsets if cid in gathered]
        if index.message_index_offsets and not here:
            continue  # the index says this chunk holds nothing we want
        try:
            raw = _read_chunk(f, index, size, limit, validate_crc)
            if not index.message_index_offsets:
                _scan_chunk(raw, order, gathered)
            batch = []
            for cid in here:
                offsets = _message_index(f, index.message_index_offsets[cid], cid, size)
                batch.append((cid, offsets, *_gather(raw, offsets, cid)))
            for cid, offsets, log_ns, payloads in batch:  # all of the chunk or none of it
                gathered[cid].keys.append((order << 40) + offsets)
                gathered[cid].log_ns.append(log_ns)
                gathered[cid].payloads.append(payloads)
        except Exception as e:  # one damaged chunk loses its messages, not the file
            kind = e.kind if isinstance(e, _Damage) else "corrupt"
            offset = e.offset if isinstance(e, _Damage) and e.offset is not None else index.chunk_start_offset
            issues.append(LogIssue(kind=kind, offset=offset,
                                   message=f"chunk at byte {index.chunk_start_offset} skipped: {_one_line(e)}"))
    return gathered


@dataclass(kw_only=True)
class _Stream:
    """What a sequential pass over the records found."""

    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    found: dict[int, tuple[list[int], list[int], list[bytes]]] = field(default_factory=dict)
    records: int = 0
    data_end: bool = False

    def take(self, record: Any, wanted: Callable[[str], bool]) -> None:
        self.records += 1
        kind = type(record).__name__  # mcap.records classes, compared by name: mcap loads lazily
        if kind == "Message":
            if record.channel_id in self.channels:
                keys, logs, payloads = self.found.setdefault(record.channel_id, ([], [], []))
                keys.append(self.records)
                logs.append(record.log_time)
                payloads.append(record.data)
        elif kind == "Schema":
            self.schemas[record.id] = record
        elif kind == "Channel" and wanted(record.topic):
            self.channels[record.id] = record
        elif kind == "DataEnd":
            self.data_end = True


def _damage_kind(e: Exception) -> str:
    """'truncated' for the ways the library says the file ended early, else 'corrupt'."""
    from mcap.exceptions import EndOfFile, InvalidMagic, RecordLengthLimitExceeded

    return "truncated" if isinstance(e, (EndOfFile, struct.error, InvalidMagic, RecordLengthLimitExceeded)) else "corrupt"


def _gather_streaming(f: Any, wanted: Callable[[str], bool], size: int, limit: _Inflation, validate_crc: bool,
                      issues: list[LogIssue]) -> tuple[_Stream, bool]:
    """Read the records in file order up to the first damage; returns (found, partial)."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader, breakup_chunk

    f.seek(0)
    stream = _Stream()
    reader = StreamReader(f, emit_chunks=True, record_size_limit=size)  # no record can be larger than the file
    try:
        for record in reader.records:
            if isinstance(record, Chunk):
                raw = _decompress(record, limit, validate_crc)
                plain = Chunk(compression="", data=raw, message_start_time=0, message_end_time=0,
                              uncompressed_crc=0, uncompressed_size=len(raw))
                for inner in breakup_chunk(plain):
                    stream.take(inner, wanted)
            else:
                stream.take(record, wanted)
    except Exception as e:  # the library raises many types at a cut or damaged record
        kind = e.kind if isinstance(e, _Damage) else _damage_kind(e)
        lost = "" if stream.data_end else f"; messages after record {stream.records} lost"
        issues.append(LogIssue(kind=kind, message=f"{kind} at or near byte {f.tell()}: {_one_line(e)}{lost}"))
        return stream, not stream.data_end
    return stream, False


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def _json_columns(payloads: np.ndarray | list[bytes]) -> dict[str, np.ndarray] | None:
    """Columns of flat JSON objects (numbers, booleans, arrays of them) parsed in one call.

    None when the objects differ in keys or hold anything else: the general path decodes those.
    """
    texts = [bytes(p) for p in payloads]
    rows = json.loads(b"[" + b",".join(texts) + b"]")
    if not rows or not all(isinstance(r, dict) for r in rows):
        return None
    keys = list(rows[0])
    if any(list(r) != keys for r in rows):
        return None
    cols: dict[str, np.ndarray] = {}
    for k in keys:
        first = rows[0][k]
        if isinstance(first, list):
            if any(not isinstance(r[k], list) or len(r[k]) != len(first) for r in rows):
                return None  # ragged: flatten() pads with NaN
            for i in range(len(first)):
                cols[f"{k}[{i}]"] = np.asarray([r[k][i] for r in rows])  # per element, as flatten() does
        else:
            cols[k] = np.asarray([r[k] for r in rows])
    if any(c.dtype.kind not in "biuf" or c.ndim != 1 for c in cols.values()):
        return None
    return cols


def _decode(channel: Any, schema: Any, payloads: np.ndarray | list[bytes], factories: Sequence[Any]) -> dict[str, np.ndarray]:
    """Columns of one channel: numpy for flat CDR and flat JSON, the library decoders otherwise."""
    if (isinstance(payloads, np.ndarray) and channel.message_encoding == "cdr" and schema is not None
            and schema.encoding == "ros2msg"):
        fields = ros2_msgs.parse_flat(schema.data.decode("utf-8", "replace"))
        cols = _cdr_columns(fields, payloads) if fields else None
        if cols is not None:
            return cols
    if channel.message_encoding == "json":
        try:
            cols = _json_columns(payloads)
        except (IndexError, TypeError, ValueError):  # ragged arrays, bad JSON: decode one by one
            cols = None
        if cols is not None:
            return cols
    decoder = _decoder(channel, schema, factories)
    rows = []
    for p in payloads:
        flat: dict[str, Any] = {}
        flatten(decoder(bytes(p)), "", flat)
        rows.append(flat)
    return columns_from_rows(rows)


def _decoder(channel: Any, schema: Any, factories: Sequence[Any]) -> Callable[[bytes], Any]:
    """The first factory's decoder for a channel; the ROS 2 schema parser's stderr is kept quiet."""
    with contextlib.redirect_stderr(io.StringIO()):  # it prints each bad line of a damaged schema
        for factory in factories:
            decoder = factory.decoder_for(channel.message_encoding, schema)
            if decoder is not None:
                return decoder
    raise _Damage("undecodable", f"{channel.topic}: no decoder for message encoding {channel.message_encoding!r}")


def _summary(f: Any, size: int) -> Any:
    """The file's summary, or None when it has none or it cannot be read (e.g. truncated)."""
    from mcap.reader import SeekingReader

    try:
        f.seek(0)
        # SeekingReader is what make_reader picks for a file; built directly for its size limit
        return SeekingReader(f, record_size_limit=size).get_summary()
    except Exception:  # no valid footer: the streaming pass reports what is wrong
        return None


def _assemble(out: _Assembly, channels: Mapping[int, Any], schemas: Mapping[int, Any],
              messages: Mapping[int, tuple[np.ndarray, np.ndarray | list[bytes]]]) -> None:
    factories = decoder_factories()
    for cid in sorted(messages, key=lambda c: channels[c].topic):
        channel, (log_ns, payloads) = channels[cid], messages[cid]
        if len(log_ns) == 0:
            continue
        schema = schemas.get(channel.schema_id)
        try:
            if channel.topic == PARAMS_TOPIC:
                out.params = _params(_decoder(channel, schema, factories)(bytes(payloads[0])))
            else:
                out.add(channel.topic, _decode(channel, schema, payloads, factories), log_ns)
        except Exception as e:  # a decoder failing on one topic loses that topic only
            kind = e.kind if isinstance(e, _Damage) else "undecodable"
            out.issues.append(LogIssue(kind=kind, message=f"{channel.topic} not read: {_one_line(e)}"))


def _read_open(f: Any, out: _Assembly, size: int, wanted: Callable[[str], bool], validate_crcs: bool,
               max_chunk_bytes: int) -> None:
    limit = _Inflation.for_file(size, max_chunk_bytes)
    summary = _summary(f, size)
    if summary is not None and summary.chunk_indexes:
        ids = [cid for cid, ch in summary.channels.items() if wanted(ch.topic)]
        gathered = _gather_indexed(f, summary, ids, size, limit, validate_crcs, out.issues)
        out.partial = bool(out.issues)
        _assemble(out, summary.channels, summary.schemas, {cid: g.ordered() for cid, g in gathered.items()})
        return
    stream, out.partial = _gather_streaming(f, wanted, size, limit, validate_crcs, out.issues)
    messages = {}
    for cid, (keys, logs, payloads) in stream.found.items():
        g = _Gathered(keys=[np.asarray(keys)], log_ns=[np.asarray(logs, np.int64)], payloads=[payloads])
        log_ns, ordered = g.ordered()
        sizes = {len(p) for p in ordered}
        if len(sizes) == 1:  # equal sizes: rows for the vectorised CDR decoder
            ordered = np.frombuffer(b"".join(ordered), np.uint8).reshape(len(ordered), -1)  # type: ignore[arg-type]
        messages[cid] = (log_ns, ordered)
    _assemble(out, stream.channels, stream.schemas, messages)


def read(path: str | Path, *, mapping: Mapping[str, Mapping[str, Any]] | None = None,
         topics: Collection[str] | Literal["all"] | None = None, validate_crcs: bool = True,
         strict: bool = False, max_chunk_bytes: int = _MAX_CHUNK_BYTES) -> FlightLog:
    """Read the wanted topics of an MCAP file into a FlightLog.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file.
    mapping : mapping, optional
        User mapping ``{canonical: {"topic", "field", "scale"}}``; its topics are read too.
    topics : collection of str or "all", optional
        Topics to read (names or FlightLog keys) instead of the presets'; the mapping's
        topics and ``PARAMS_TOPIC`` are read in any case.
    validate_crcs : bool
        Check chunk CRCs; a chunk that fails is skipped and reported.
    strict : bool
        Raise DamagedLog on any damage instead of reading what can be read.
    max_chunk_bytes : int
        Largest uncompressed chunk accepted [bytes]; guards against declared sizes that
        would exhaust memory. All chunks read together may hold at most 64 times the file
        size (at least 8 MiB): more is a compression bomb, refused chunk by chunk.

    Returns
    -------
    FlightLog
        Topics keyed by ``topic_key`` (module docstring), ``time_s`` from the payload's
        clock, ``params`` from ``PARAMS_TOPIC``; ``partial`` when damage lost messages.
        Damage is also reported with one ``warnings.warn``.

    Raises
    ------
    UnknownFormat, DamagedLog, IngestError
        One line naming the file; never a raw library exception.
    """
    p = Path(path)
    wanted = _selector(parse_mapping(mapping), topics)
    out = _Assembly(path=p)
    try:
        size = p.stat().st_size
        with open(p, "rb") as f:
            if not sniff(f.read(8)):
                raise UnknownFormat(p, "not an MCAP file (no MCAP magic)")
            _read_open(f, out, size, wanted, validate_crcs, max_chunk_bytes)
    except IngestError:
        raise
    except OSError as e:
        raise IngestError(p, f"cannot read: {e.strerror or e}") from e
    except Exception as e:  # anything else the libraries raise
        raise DamagedLog(p, f"mcap cannot read it: {_one_line(e)}") from e
    if out.issues and (strict or (out.partial and not out.topics)):
        first = out.issues[0]
        raise DamagedLog(p, first.message, offset=first.offset)
    if out.issues:
        warnings.warn(f"{p}: " + "; ".join(i.message for i in out.issues), stacklevel=2)
    return out.flightlog()


# --------------------------------------------------------------------------------------
# Canonical channels
# --------------------------------------------------------------------------------------


def _mapped(name: str, fm: FieldMap) -> ulog.Finder:
    def find(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
        t = log.topics.get(topic_key(fm.topic))
        if t is None or fm.field not in t.columns:
            return None
        return Channel(name=name, time_s=t.time_s, values=np.asarray(t.columns[fm.field], float) * fm.scale,
                       unit=CANONICAL[name][0], source=f"{fm.topic}.{fm.field} * {fm.scale:g} (user mapping)")
    return find


def _mavros_q(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    t = log.topics.get(MAVROS_IMU)
    if t is None or "angular_velocity.y" not in t.columns:
        return None
    # MAVROS publishes body rates in FLU (y to the left): nose-up pitch rate is -y
    return Channel(name="q", time_s=t.time_s, values=-np.asarray(t.columns["angular_velocity.y"], float),
                   unit="rad/s", source=f"{MAVROS_IMU} angular_velocity.y (FLU; q = -y)")


def _mavros_attitude(log: FlightLog, which: Literal["phi", "theta"]) -> Channel | None:
    t = log.topics.get(MAVROS_IMU)
    names = [f"orientation.{c}" for c in "wxyz"]
    if t is None or not all(n in t.columns for n in names):
        return None
    roll, pitch = ulog.euler_from_quaternion(*(np.asarray(t.columns[n], float) for n in names))
    # FLU body in ENU: roll keeps its sign, a nose-up attitude is a negative FLU pitch
    values, what = (roll, "roll") if which == "phi" else (-pitch, "-pitch")
    return Channel(name=which, time_s=t.time_s, values=values, unit="rad",
                   source=f"{MAVROS_IMU} orientation (ENU/FLU quaternion -> {what})")


def _mavros_de(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    t = log.topics.get(MAVROS_RC_OUT)
    n = next((i for i in range(1, 33) if log.params.get(f"SERVO{i}_FUNCTION") == 19), None)
    if t is None or n is None or f"channels[{n - 1}]" not in t.columns:
        return None
    p = log.params
    servo = ServoSetup(channel=n, pwm_min=int(p.get(f"SERVO{n}_MIN", 1100)), pwm_trim=int(p.get(f"SERVO{n}_TRIM", 1500)),
                       pwm_max=int(p.get(f"SERVO{n}_MAX", 1900)), reversed=bool(p.get(f"SERVO{n}_REVERSED", 0)),
                       elevator=elevator)
    de = servo.de_from_command(servo.command_from_pwm(np.asarray(t.columns[f"channels[{n - 1}]"], float)))
    return Channel(name="de", time_s=t.time_s, values=de, unit="rad",
                   source=f"{MAVROS_RC_OUT} channels[{n - 1}] (SERVO{n}_FUNCTION=19, PWM -> command -> deflection)")


_MAVROS_FINDERS: Final[Mapping[str, tuple[ulog.Finder, ...]]] = MappingProxyType({
    "q": (_mavros_q,),
    "theta": (lambda log, e: _mavros_attitude(log, "theta"),),
    "phi": (lambda log, e: _mavros_attitude(log, "phi"),),
    "de": (_mavros_de,),
})


def canonical(log: FlightLog, elevator: ElevatorSetup, *, mapping: Mapping[str, Mapping[str, Any]] | None = None,
              required: Collection[str] = REQUIRED) -> dict[str, Channel]:
    """Canonical channels in SI with provenance from an MCAP log.

    Parameters
    ----------
    log : FlightLog
        From ``read``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator (PX4: ``de = -sign * control * throw``, see
        ``ingest.ulog``; MAVROS: ArduPilot's PWM map, ``de = sign * command * throw``).
    mapping : mapping, optional
        User mapping ``{canonical: {"topic", "field", "scale"}}``, tried first.
    required : collection of str
        Channels that must resolve (default ``alpha, q, de``).

    Returns
    -------
    dict of str to Channel
        From the user mapping, else the PX4-bridge topics (the ULog table), else MAVROS.

    Raises
    ------
    MissingChannel
        A required channel has no source; the message lists the log's topics.
    """
    fmap = parse_mapping(mapping)
    finders = {name: tuple([_mapped(name, fmap[name])] if name in fmap else [])
               + ulog.PX4_FINDERS.get(name, ()) + _MAVROS_FINDERS.get(name, ()) for name in CANONICAL}
    return ulog.resolve(log, elevator, {k: v for k, v in finders.items() if v}, required)


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification windows marked in the log [s]; MCAP logs carry none."""
    return []

"""MCAP recordings of the PX4 ROS 2 bridge from a ``SimulatedFlight``: ROS 2 CDR (through
``mcap_ros2``) or JSON messages, with the parameters on ``PARAMS_TOPIC``.

mcap and its support packages are imported lazily, inside the functions that need them.
"""

from __future__ import annotations

import io
import json
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
from indicial.ingest import ros2_msgs
from indicial.ingest.formats.mcap.topics import PARAMS_TOPIC, bridge_topic
from indicial.ingest.ros2_msgs import MsgField

from ..px4 import px4_params, px4_samples
from ..truth import SimulatedFlight

Encoding = Literal["ros2", "json"]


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
    for i, (name, s) in enumerate(px4_samples(flight, topics).items()):
        rng = np.random.default_rng([flight.seed, 1000 + i])
        publish = s.timestamp_us.astype(np.int64) * 1000 + utc_ns
        latency = np.round(latency_s * 1e9 * (0.5 + rng.random(publish.size))).astype(np.int64)
        columns = {k: v.tolist() for k, v in s.fields.items()}
        rows = [dict(zip(columns, values)) for values in zip(*columns.values())]
        type_name, text = ros2_msgs.PX4_TOPICS[name]
        out.append(_Outgoing(topic=bridge_topic(name), type_name=f"px4_msgs/msg/{type_name}", msgdef=text,
                             fields=ros2_msgs.px4_fields(name), messages=rows, publish_ns=publish,
                             log_ns=publish + latency))
    params = json.dumps(px4_params(flight), sort_keys=True)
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
        uORB topics to publish (default ``synth.px4.DEFAULT_WRITE``), each on ``bridge_topic(name)``.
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

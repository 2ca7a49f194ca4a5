"""PX4 ULog (``.ulg``) files from a ``SimulatedFlight``, written from scratch.

pyulog can only re-write a parsed log; this writer produces definitions (formats as PX4
lays them out, info messages, initial parameters, subscriptions), then time-ordered data
with sync markers and the mode changes as logged strings. See ``indicial.ingest.px4`` for
the sign of ``actuator_servos.control``.
"""

from __future__ import annotations

import struct
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Final

import numpy as np
from indicial.ingest.formats.ulog.definitions import MAGIC, SYNC
from indicial.ingest.ros2_msgs import MsgField, px4_fields

from ..px4 import NP_TYPE, PX4Samples, px4_params, px4_samples
from ..truth import SimulatedFlight

#: ROS / .msg primitive -> ULog type name
_ULOG_TYPE: Final = MappingProxyType(
    {"bool": "bool", "char": "char", "byte": "uint8_t", "int8": "int8_t", "uint8": "uint8_t",
     "int16": "int16_t", "uint16": "uint16_t", "int32": "int32_t", "uint32": "uint32_t",
     "int64": "int64_t", "uint64": "uint64_t", "float32": "float", "float64": "double"}
)


def _ulog_layout(topic: str) -> tuple[str, list[MsgField], int]:
    """ULog format text, fields in logged order, and trailing padding [bytes] of a topic.

    PX4 sorts fields by element size (largest first, stable) and pads the struct to 8
    bytes; the logger writes the padding field in the format but drops it from data.
    """
    fields = sorted(px4_fields(topic), key=lambda f: f.size, reverse=True)
    size = sum(f.size * f.count for f in fields)
    pad = -size % 8
    decl = [f"{_ULOG_TYPE[f.type]}[{f.length}] {f.name}" if f.length else f"{_ULOG_TYPE[f.type]} {f.name}"
            for f in fields]
    if pad:
        decl.append(f"uint8_t[{pad}] _padding0")
    return f"{topic}:" + "".join(d + ";" for d in decl), fields, pad


def _message(msg_type: str, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), ord(msg_type)) + payload


def _info(key_type: str, key: str, value: bytes) -> bytes:
    k = f"{key_type} {key}".encode()
    return bytes([len(k)]) + k + value


def _definitions(flight: SimulatedFlight, layouts: Mapping[str, tuple[str, list[MsgField], int]]) -> bytes:
    """Header, flag bits, formats, info messages and initial parameters."""
    out = [MAGIC, b"\x01", struct.pack("<Q", 0), _message("B", bytes(40))]
    out += [_message("F", fmt.encode()) for fmt, _, _ in layouts.values()]
    infos = {"sys_name": "PX4", "ver_hw": "PX4_FMU_V6X", "ver_sw": "indicial0simulated0flight0log0000000000",
             "ver_sw_branch": "release/1.16", "sys_os_name": "NuttX", "sys_toolchain": "GNU GCC"}
    for key, text in infos.items():
        out.append(_message("I", _info(f"char[{len(text)}]", key, text.encode())))
    out.append(_message("I", _info("uint32_t", "ver_sw_release", struct.pack("<I", 0x011000FF))))
    out.append(_message("I", _info("int32_t", "time_ref_utc", struct.pack("<i", 0))))
    for name, value in px4_params(flight).items():
        if isinstance(value, int):
            out.append(_message("P", _info("int32_t", name, struct.pack("<i", value))))
        else:
            out.append(_message("P", _info("float", name, struct.pack("<f", value))))
    for msg_id, topic in enumerate(layouts):
        out.append(_message("A", struct.pack("<BH", 0, msg_id) + topic.encode()))
    return b"".join(out)


@dataclass(frozen=True, kw_only=True)
class _Stream:
    """Records of one kind, as one byte buffer cut at ``offsets``, with their times [us]."""

    timestamp_us: np.ndarray
    data: np.ndarray  # uint8
    offsets: np.ndarray  # (n + 1,) record boundaries in ``data``


def _data_stream(msg_id: int, samples: PX4Samples, fields: list[MsgField]) -> _Stream:
    """'D' messages of one topic, packed without trailing padding."""
    dtype = np.dtype([("size", "<u2"), ("type", "u1"), ("msg_id", "<u2")]
                     + [(f.name, NP_TYPE[f.type], (f.length,)) if f.length else (f.name, NP_TYPE[f.type])
                        for f in fields])
    rec = np.zeros(samples.timestamp_us.size, dtype)
    rec["size"], rec["type"], rec["msg_id"] = dtype.itemsize - 3, ord("D"), msg_id
    for f in fields:
        rec[f.name] = samples.fields[f.name]
    n = rec.size
    return _Stream(timestamp_us=samples.timestamp_us, data=rec.view(np.uint8).ravel(),
                   offsets=np.arange(n + 1) * dtype.itemsize)


def _variable_stream(timestamp_us: np.ndarray, records: Sequence[bytes]) -> _Stream:
    sizes = np.array([len(r) for r in records], dtype=np.int64)
    return _Stream(timestamp_us=np.asarray(timestamp_us, dtype=np.uint64),
                   data=np.frombuffer(b"".join(records), np.uint8),
                   offsets=np.concatenate([[0], np.cumsum(sizes)]))


def _interleave(streams: Sequence[_Stream]) -> bytes:
    """All records in time order (ties: stream order, then record order), in one gather."""
    ts = np.concatenate([s.timestamp_us for s in streams])
    which = np.concatenate([np.full(s.timestamp_us.size, i) for i, s in enumerate(streams)])
    row = np.concatenate([np.arange(s.timestamp_us.size) for s in streams])
    base = np.cumsum([0] + [s.data.size for s in streams])[:-1]
    starts = np.concatenate([s.offsets[:-1] + b for s, b in zip(streams, base)])
    sizes = np.concatenate([np.diff(s.offsets) for s in streams])
    order = np.lexsort((row, which, ts))
    starts, sizes = starts[order], sizes[order]
    first = np.cumsum(sizes) - sizes
    idx = np.repeat(starts - first, sizes) + np.arange(int(sizes.sum()))
    return np.concatenate([s.data for s in streams])[idx].tobytes()


def write(flight: SimulatedFlight, path: str | Path, *, topics: Collection[str] | None = None,
          sync_interval_s: float = 1.0) -> None:
    """Write ``flight`` as a PX4 ULog file, reproducible byte for byte.

    Parameters
    ----------
    flight : SimulatedFlight
        What to write; its seed fixes the timestamp jitter.
    path : str or Path
        The ``.ulg`` file to create (overwritten).
    topics : collection of str, optional
        uORB topics to log (default ``DEFAULT_WRITE``; ``vehicle_odometry`` and
        ``sensor_combined`` are available too).
    sync_interval_s : float
        Period of the sync markers [s].

    Notes
    -----
    Vehicle time equals flight time (``timestamp = round(t * 1e6)`` [us]). Mode changes are
    logged as INFO strings ``"[commander] mode: NAME"``. See the module docstring for the
    sign of ``actuator_servos.control`` (``indicial.ingest.px4``).
    """
    samples = px4_samples(flight, topics)
    layouts = {topic: _ulog_layout(topic) for topic in samples}
    streams = [_data_stream(i, samples[topic], layouts[topic][1]) for i, topic in enumerate(samples)]
    mode_t = np.round(np.array([t for t, _ in flight.modes], dtype=float) * 1e6).astype(np.uint64)
    streams.append(_variable_stream(mode_t, [
        _message("L", struct.pack("<BQ", ord("6"), int(t)) + f"[commander] mode: {name}".encode())
        for t, (_, name) in zip(mode_t, flight.modes)]))
    sync_t = np.round(np.arange(sync_interval_s, flight.duration_s, sync_interval_s) * 1e6).astype(np.uint64)
    streams.append(_variable_stream(sync_t, [_message("S", SYNC)] * sync_t.size))
    Path(path).write_bytes(_definitions(flight, layouts) + _interleave(streams))

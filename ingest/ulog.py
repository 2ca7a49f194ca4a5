"""PX4 ULog (``.ulg``): sniffing, a from-scratch writer, a guarded pyulog reader, and the
PX4 conventions (topics, parameters, canonical channels) shared with ``mcap_file``.

Reading goes through pyulog, which is the reference; ``read`` adds what pyulog lacks:
a pre-check of the definitions section (declared sizes, field counts, self-referencing
types, headers that run past the end of the file, all of which make pyulog allocate
gigabytes, recurse or loop), a limit on the fields repeated subscriptions make it expand,
truncation detection (pyulog stops silently at a cut message), pyulog's
``print`` output turned into ``LogIssue`` records, and every library exception turned into
an ``IngestError`` naming the file.

Sign of the elevator. PX4 normalises horizontal control surfaces so that a positive
``actuator_servos.control[i]`` moves the trailing edge **up**, the opposite of the
aerodynamic convention. With ``ElevatorSetup(throw_rad, sign)``::

    de = -sign * control[i] * throw_rad          (reader, ``canonical``)
    control[i] = -ServoSetup.command_from_de(de) (writer) = -sign * de / throw_rad

so ``sign = +1`` is a surface rigged the PX4 way and ``sign = -1`` one whose positive
output moves the trailing edge down. ``i`` is the control surface whose
``CA_SV_CS{i}_TYPE == 3`` (elevator); ``CA_SV_CS{i}_TRIM`` is already contained in the
output and is not added again.

pyulog is imported lazily, inside the functions that need it.
"""

from __future__ import annotations

import contextlib
import io
import mmap
import struct
import warnings
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt

from .channels import REQUIRED, unit_of
from .errors import DamagedLog, IngestError, MissingChannel, UnknownFormat
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .ros2_msgs import MsgField, px4_fields
from .truth import ElevatorSetup, SimulatedFlight

MAGIC: Final = b"ULog\x01\x12\x35"
SYNC: Final = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
_HEADER_SIZE: Final = 16
_MAX_NESTING: Final = 16  # deeper nesting than any PX4 message; guards pyulog's recursion
#: most fields (and nested-type visits) pyulog may expand for one format; its loop runs once for each
_MAX_FIELDS: Final = 1 << 16
#: most fields expanded over all subscriptions of a file (pyulog re-expands the format at each one,
#: about 3 us per field); a large PX4 log needs a few ten thousand
_MAX_SUBSCRIBED_FIELDS: Final = 1 << 18

#: ULog basic type -> size [bytes]
_ULOG_SIZES: Final = MappingProxyType(
    {"int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4,
     "int64_t": 8, "uint64_t": 8, "float": 4, "double": 8, "bool": 1, "char": 1}
)
#: ROS / .msg primitive -> ULog type name
_ULOG_TYPE: Final = MappingProxyType(
    {"bool": "bool", "char": "char", "byte": "uint8_t", "int8": "int8_t", "uint8": "uint8_t",
     "int16": "int16_t", "uint16": "uint16_t", "int32": "int32_t", "uint32": "uint32_t",
     "int64": "int64_t", "uint64": "uint64_t", "float32": "float", "float64": "double"}
)
#: .msg primitive -> numpy dtype of the packed little-endian ULog data
_NP_TYPE: Final = MappingProxyType(
    {"bool": "u1", "char": "i1", "byte": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
     "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
     "float32": "<f4", "float64": "<f8"}
)

#: The topics canonical channels come from; ``read`` loads only these by default.
WANTED: Final = (
    "vehicle_angular_velocity", "vehicle_attitude", "airspeed_validated", "airflow_aoa",
    "actuator_servos", "vehicle_air_data", "vehicle_odometry", "sensor_combined",
    "vehicle_local_position", "wind",
)
#: The topics the writers produce unless told otherwise.
DEFAULT_WRITE: Final = WANTED[:6]

#: topic -> (rate [Hz], timestamp jitter [s], jitter stream) of the simulated autopilot
_RATES: Final = MappingProxyType(
    {"vehicle_angular_velocity": (200.0, 2e-4, 1), "vehicle_attitude": (50.0, 1e-3, 2),
     "airspeed_validated": (20.0, 2e-3, 3), "airflow_aoa": (50.0, 1e-3, 4),
     "actuator_servos": (50.0, 1e-3, 5), "vehicle_air_data": (20.0, 2e-3, 6),
     "vehicle_odometry": (100.0, 1e-3, 7), "sensor_combined": (200.0, 2e-4, 8)}
)

ELEVATOR_TYPE: Final = 3  # CA_SV_CS{i}_TYPE of an elevator
_OTHER_SURFACES: Final = (1, 2, 4, 9, 10, 12)  # left/right aileron, rudder, flaps, custom
_R_AIR: Final = 287.053  # specific gas constant of dry air [J/(kg K)]


def sniff(head: bytes) -> bool:
    """True when ``head`` (the first bytes of a file, >= 7) starts like a ULog file."""
    return head[:7] == MAGIC


# --------------------------------------------------------------------------------------
# PX4 conventions: what the simulated autopilot publishes (shared with mcap_file)
# --------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class PX4Samples:
    """One topic sampled from a flight: timestamps and field arrays in ``.msg`` order.

    Parameters
    ----------
    timestamp_us : (n,) uint64 array
        Vehicle time of each sample [us]; the values are the flight's at exactly this time.
    fields : mapping of str to (n,) or (n, k) arrays
        Every field of the topic's ``.msg`` definition, in the field's numpy type.
    """

    timestamp_us: npt.NDArray[np.uint64]
    fields: Mapping[str, npt.NDArray[Any]]


def _quaternion(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Hamilton quaternion (w, x, y, z), FRD body to NED, for roll phi, pitch theta, yaw 0 [rad]."""
    cr, sr, cp, sp = np.cos(phi / 2), np.sin(phi / 2), np.cos(theta / 2), np.sin(theta / 2)
    return np.stack([cr * cp, sr * cp, cr * sp, -sr * sp], axis=-1)


def euler_from_quaternion(w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch [rad] of a Hamilton quaternion (w, x, y, z), ZYX Euler angles."""
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return phi, theta


def isa_temperature_k(altitude_m: np.ndarray) -> np.ndarray:
    """ISA troposphere temperature [K] at a geopotential altitude [m]."""
    return 288.15 - 0.0065 * np.asarray(altitude_m, dtype=float)


def isa_density(altitude_m: np.ndarray) -> np.ndarray:
    """ISA troposphere density [kg/m^3] at a geopotential altitude [m]."""
    return 1.225 * (isa_temperature_k(altitude_m) / 288.15) ** 4.2559


def _body_rates(flight: SimulatedFlight, t: np.ndarray) -> np.ndarray:
    """(n, 3) body rates p, q, r [rad/s]; only q is simulated."""
    q = flight.sample("q", t)
    return np.stack([np.zeros_like(q), q, np.zeros_like(q)], axis=-1)


def _velocity_ned(flight: SimulatedFlight, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 3) ground velocity in NED [m/s] in calm air: the body velocity (u, 0, w) rotated by q.

    The body velocity is the flight's inertial ``u``, ``w`` when it has them (so that gusts,
    which the vane sees, are not in it), else airspeed and alpha.
    """
    if "u" in flight.channels and "w" in flight.channels:
        u, w = flight.sample("u", t), flight.sample("w", t)
    else:
        v, a = flight.sample("airspeed", t), flight.sample("alpha", t)
        u, w = v * np.cos(a), v * np.sin(a)
    body = np.stack([u, np.zeros_like(u), w], axis=-1)
    from .derived import rotate_to_body

    # R v_b: the transpose of rotate_to_body, obtained by rotating with the conjugate quaternion.
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return rotate_to_body(conj, body)


def _phi(flight: SimulatedFlight, t: np.ndarray) -> np.ndarray:
    return flight.sample("phi", t) if "phi" in flight.channels else np.zeros_like(t)


def _topic_values(topic: str, flight: SimulatedFlight, t: np.ndarray) -> dict[str, np.ndarray]:
    """The simulated fields of ``topic`` at times ``t`` [s]; unlisted fields are zero."""
    n = t.size
    if topic in ("vehicle_angular_velocity", "sensor_combined"):
        rates = _body_rates(flight, t)
        if topic == "vehicle_angular_velocity":
            deriv = np.gradient(rates, t, axis=0) if n > 1 else np.zeros_like(rates)
            return {"xyz": rates, "xyz_derivative": deriv}
        acc = np.zeros((n, 3))
        acc[:, 2] = flight.sample("nz", t) if "nz" in flight.channels else -9.80665
        return {"gyro_rad": rates, "gyro_integral_dt": np.full(n, 5000), "accelerometer_m_s2": acc,
                "accelerometer_integral_dt": np.full(n, 5000)}
    if topic in ("vehicle_attitude", "vehicle_odometry"):
        q = _quaternion(_phi(flight, t), flight.sample("theta", t))
        if topic == "vehicle_attitude":
            return {"q": q}
        return {"q": q, "angular_velocity": _body_rates(flight, t), "pose_frame": np.ones(n),
                "velocity_frame": np.ones(n), "velocity": _velocity_ned(flight, t, q)}
    if topic == "airspeed_validated":
        tas, rho = flight.sample("airspeed", t), flight.sample("rho", t)
        cas = tas * np.sqrt(rho / 1.225)
        return {"indicated_airspeed_m_s": cas, "calibrated_airspeed_m_s": cas, "true_airspeed_m_s": tas,
                "airspeed_source": np.ones(n), "calibrated_ground_minus_wind_m_s": cas,
                "calibraded_airspeed_synth_m_s": cas, "throttle_filtered": np.full(n, 0.5),
                "pitch_filtered": flight.sample("theta", t)}
    if topic == "airflow_aoa":
        return {"aoa_rad": flight.sample("alpha", t), "valid": np.ones(n)}
    if topic == "actuator_servos":
        control = np.zeros((n, 8))
        # PX4: positive output = trailing edge up, hence the minus (module docstring)
        control[:, flight.servo.channel - 1] = -flight.servo.command_from_de(flight.sample("de", t))
        return {"control": control}
    if topic == "vehicle_air_data":
        h, rho = flight.sample("altitude", t), flight.sample("rho", t)
        temp = isa_temperature_k(h)
        return {"baro_device_id": np.full(n, 4_325_645), "baro_alt_meter": h, "baro_temp_celcius": temp - 273.15,
                "baro_pressure_pa": rho * _R_AIR * temp, "rho": rho, "eas2tas": np.sqrt(1.225 / rho)}
    raise ValueError(f"unknown topic {topic!r}; the writers know {', '.join(_RATES)}")


def px4_samples(flight: SimulatedFlight, topics: Collection[str] | None = None) -> dict[str, PX4Samples]:
    """Sample ``flight`` as the PX4 topics would carry it, reproducibly.

    Parameters
    ----------
    flight : SimulatedFlight
        The flight; its seed drives the timestamp jitter.
    topics : collection of str, optional
        uORB topic names (default ``DEFAULT_WRITE``); any of ``WANTED``.

    Returns
    -------
    dict of str to PX4Samples
        In the order of ``topics``.
    """
    chosen = DEFAULT_WRITE if topics is None else tuple(topics)
    unknown = sorted(set(chosen) - set(_RATES))
    if unknown:
        raise ValueError(f"unknown topics {unknown}; allowed: {', '.join(_RATES)}")
    if flight.servo.channel > 8:
        raise ValueError(f"{flight.servo.channel=} exceeds actuator_servos' 8 controls")
    out: dict[str, PX4Samples] = {}
    for topic in chosen:
        rate, jitter, stream = _RATES[topic]
        ts = np.round(flight.sample_times(rate, jitter_s=jitter, stream=stream) * 1e6).astype(np.uint64)
        t = ts * 1e-6
        values = _topic_values(topic, flight, t)
        fields: dict[str, np.ndarray] = {}
        for f in px4_fields(topic):
            shape = (ts.size, f.length) if f.length else (ts.size,)
            if f.name in ("timestamp", "timestamp_sample"):
                v: np.ndarray = ts  # the simulated sensors have no latency
            else:
                v = np.broadcast_to(values.get(f.name, 0), shape)
            fields[f.name] = np.asarray(v).astype(_NP_TYPE[f.type])
        out[topic] = PX4Samples(timestamp_us=ts, fields=MappingProxyType(fields))
    return out


def px4_params(flight: SimulatedFlight) -> dict[str, int | float]:
    """PX4 parameters describing the airframe of ``flight`` (control allocation, outputs).

    The elevator is control surface ``flight.servo.channel - 1`` (``CA_SV_CS{i}_TYPE = 3``);
    the other surfaces get aileron, rudder and flap types so that the type, not the
    index, must identify it. Servo ``i`` drives output ``i + 1`` (``PWM_MAIN_FUNC{i+1} =
    201 + i``) and the motor the next output (101).
    """
    n_cs = max(4, flight.servo.channel)
    elevator = flight.servo.channel - 1
    others = iter(_OTHER_SURFACES * 2)
    params: dict[str, int | float] = {"SYS_AUTOSTART": 2100, "CA_AIRFRAME": 1, "CA_SV_CS_COUNT": n_cs}
    for i in range(n_cs):
        params[f"CA_SV_CS{i}_TYPE"] = ELEVATOR_TYPE if i == elevator else next(others)
        params[f"CA_SV_CS{i}_TRIM"] = 0.0
        params[f"PWM_MAIN_FUNC{i + 1}"] = 201 + i
    params[f"PWM_MAIN_FUNC{n_cs + 1}"] = 101
    params["FW_AIRSPD_TRIM"] = float(np.round(np.mean(flight.channels["airspeed"]), 1))
    return params


# --------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------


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
                     + [(f.name, _NP_TYPE[f.type], (f.length,)) if f.length else (f.name, _NP_TYPE[f.type])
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
    sign of ``actuator_servos.control``.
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


# --------------------------------------------------------------------------------------
# Reader
# --------------------------------------------------------------------------------------


def _parse_format(text: str) -> tuple[str, list[tuple[str, int]]] | None:
    """(name, [(type, count)]) of a format message as pyulog's ``MessageFormat`` reads it
    (count 1 for a scalar), None where pyulog rejects it.

    It must read what pyulog reads: pyulog takes ``int()`` of the text between the brackets
    (``a[6_5535]`` is 65535) of the UTF-8 text with bad bytes dropped, and a stricter parse
    here would let such a format past the size checks unseen.
    """
    parts = text.split(":")
    if len(parts) < 2:
        return None
    fields = []
    for decl in filter(None, parts[1].split(";")):
        words = decl.split(" ")
        if len(words) < 2:
            return None
        type_str = words[0]
        open_at = type_str.find("[")
        if open_at == -1:
            fields.append((type_str, 1))
            continue
        try:
            count = int(type_str[open_at + 1:type_str.find("]")])
        except ValueError:
            return None
        # pyulog reads [0] as a scalar; its newer versions reject counts over 65535, older
        # ones allocate them: either way a count the size check must see
        fields.append((type_str[:open_at], max(count, 1)))
    return parts[0], fields


def _check_formats(path: Path, formats: Mapping[str, list[tuple[str, int]]]) -> dict[str, int]:
    """Reject formats whose flattened size exceeds a ULog message, that expand into more
    than ``_MAX_FIELDS`` fields (types of no size nest for free), cycles and deep nesting.

    Returns the number of fields pyulog expands for each format (its work per subscription).
    """
    costs: dict[str, tuple[int, int]] = {}  # name -> (bytes, fields and nested visits)

    def cost(name: str, chain: tuple[str, ...]) -> tuple[int, int]:
        if name in _ULOG_SIZES:
            return _ULOG_SIZES[name], 1
        if name not in formats:
            return 0, 1  # unknown types: pyulog flags them as corruption and stops there
        if name in costs:
            return costs[name]
        if name in chain or len(chain) > _MAX_NESTING:
            raise DamagedLog(path, f"format {chain[0]!r} nests types too deeply or refers to itself ({name!r})")
        size, fields = 0, 1
        for type_name, count in formats[name]:
            s, f = cost(type_name, chain + (name,))
            size, fields = size + count * s, fields + count * f
            if size > 0xFFFF:
                raise DamagedLog(path, f"format {name!r} declares more than 65535 bytes, more than a ULog message holds")
            if fields > _MAX_FIELDS:
                raise DamagedLog(path, f"format {name!r} expands into more than {_MAX_FIELDS} fields")
        costs[name] = (size, fields)
        return size, fields

    return {name: cost(name, ())[1] for name in formats}


def _check_definitions(path: Path, buf: mmap.mmap | bytes) -> dict[str, int]:
    """Walk the definitions section as pyulog will, rejecting what would trap pyulog.

    pyulog's definitions loop seeks backwards on a corrupt header and can loop forever near
    the end of the file; declared array sizes are trusted. Both are checked here first.
    Returns the fields each format expands into (``_check_formats``).
    """
    size = len(buf)
    if size <= _HEADER_SIZE:
        raise DamagedLog(path, f"nothing but a ULog header ({size} bytes)")
    pos, formats = _HEADER_SIZE, {}
    while pos + 3 <= size:
        msg_size, msg_type = struct.unpack_from("<HB", buf, pos)
        if chr(msg_type) in "ALC":
            break  # start of the data section
        if pos + 3 + msg_size > size:
            raise DamagedLog(path, "definitions section cut off by the end of the file", offset=pos)
        if chr(msg_type) not in "FIMPQB" and (msg_type == 0 or msg_size == 0 or msg_size > 10000):
            raise DamagedLog(path, f"corrupt message header in the definitions section (type {msg_type})", offset=pos)
        if chr(msg_type) == "F":
            parsed = _parse_format(bytes(buf[pos + 3:pos + 3 + msg_size]).decode("utf-8", "ignore"))  # as pyulog
            if parsed is not None:
                formats[parsed[0]] = parsed[1]
        pos += 3 + msg_size
    if pos < size < pos + 3:
        raise DamagedLog(path, "definitions section cut off by the end of the file", offset=pos)
    return _check_formats(path, formats)


class _Expansion(Exception):
    """Internal: raised through pyulog (which catches only its own few types) to stop it."""

    def __init__(self, message: str, offset: int) -> None:
        super().__init__(message)
        self.offset = offset


class _TrackedFile:
    """A read-only file handed to pyulog that records where its last complete read ended.

    pyulog stops without a word when a message is cut; a file is truncated when the
    furthest complete read ends before the end of the file. pyulog also expands a format's
    fields anew at every subscription ('A' message) to it, so the wrapper counts those fields
    and stops pyulog past ``_MAX_SUBSCRIBED_FIELDS``. (pyulog reads two pieces per message, so
    this wrapper costs about a fifth of its time; ``__slots__`` keeps it so.)
    """

    __slots__ = ("_f", "_read", "_pos", "complete_end", "_fields", "_subscribing", "expanded")

    def __init__(self, path: Path, fields: Mapping[str, int]) -> None:
        self._f = open(path, "rb")  # noqa: SIM115 - closed by pyulog or by read()
        self._read = self._f.read
        self._pos = 0
        self.complete_end = 0
        self._fields = fields  # format name -> fields pyulog expands at each subscription to it
        self._subscribing = False  # the last read was the header of a subscription ('A')
        self.expanded = 0

    def read(self, n: int) -> bytes:
        data = self._read(n)
        self._pos += len(data)
        if len(data) == n and self._pos > self.complete_end:
            self.complete_end = self._pos
        if self._subscribing:
            self._charge(data)
        self._subscribing = n == 3 and len(data) == 3 and data[2] == 0x41  # pyulog reads each header alone
        return data

    def _charge(self, payload: bytes) -> None:
        """Count the fields pyulog is about to expand for a subscription; stop it past the budget."""
        self.expanded += self._fields.get(payload[3:].decode("utf-8", "ignore"), 1)
        if self.expanded > _MAX_SUBSCRIBED_FIELDS:
            raise _Expansion(f"subscriptions expand into more than {_MAX_SUBSCRIBED_FIELDS} fields in all "
                             "(pyulog expands the format again at each)", self._pos)

    def seek(self, offset: int, whence: int = 0) -> int:
        self._pos = self._f.seek(offset, whence)
        return self._pos

    def tell(self) -> int:
        return self._pos

    def close(self) -> None:
        self._f.close()


def _wanted(topics: Collection[str] | Literal["all"] | None) -> list[str] | None:
    if topics == "all":
        return None
    return list(WANTED if topics is None else topics)


def _parse(source: Any, topics: Collection[str] | Literal["all"] | None) -> tuple[Any, str]:
    """Run pyulog on ``source`` (path or file object), returning it and what it printed."""
    from pyulog import ULog

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):  # pyulog reports damage with print()
        ulog = ULog(source, message_name_filter_list=_wanted(topics))
    return ulog, printed.getvalue()


@np.errstate(invalid="ignore")  # copying a float32 signalling NaN from the file to float64 warns
def _flightlog(ulog: Any, path: Path, issues: Sequence[LogIssue], partial: bool) -> FlightLog:
    """FlightLog from a parsed pyulog object: topics, initial parameters, logged strings."""
    topics: dict[str, Topic] = {}
    for d in ulog.data_list:
        if "timestamp" not in d.data:
            continue
        name = d.name if d.multi_id == 0 else f"{d.name}[{d.multi_id}]"
        topics[name] = Topic(time_s=d.data["timestamp"] * 1e-6, columns=d.data)
    texts = [(m.timestamp * 1e-6, m.message) for m in ulog.logged_messages]
    texts += [(m.timestamp * 1e-6, m.message) for ms in ulog.logged_messages_tagged.values() for m in ms]
    texts.sort(key=lambda tm: tm[0])
    # a damaged parameter of unknown type comes back as raw bytes: not a number, left out
    params = {k: v for k, v in ulog.initial_parameters.items() if isinstance(v, (int, float))}
    return FlightLog(format="ulog", source=str(path), topics=topics, params=params,
                     messages=tuple(texts), issues=tuple(issues), partial=partial)


def _issues(ulog: Any, printed: str, tracked: _TrackedFile, size: int) -> list[LogIssue]:
    issues = []
    left = size - tracked.complete_end
    if left > 3 + 0xFFFF:  # more than one message could hold: pyulog gave up on damage, not the end
        issues.append(LogIssue(kind="truncated", offset=tracked.complete_end, message=(
            f"pyulog stopped at a damaged message: the {left} bytes after it ignored")))
    elif left > 0:
        issues.append(LogIssue(kind="truncated", offset=tracked.complete_end, message=(
            f"file ends inside a message: {left} trailing bytes ignored")))
    if ulog.file_corruption:
        said = "; ".join(line.strip() for line in printed.splitlines() if line.strip())
        issues.append(LogIssue(kind="corrupt", message=f"pyulog found corrupt data{': ' + said if said else ''}"))
    return issues


def _open_checked(path: Path) -> dict[str, int]:
    """Sniff and pre-check ``path``; raise UnknownFormat or DamagedLog. Returns the fields
    each format expands into."""
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            if size < 7 or not sniff(f.read(7)):
                raise UnknownFormat(path, "not a ULog file (no 'ULog' magic)")
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
                return _check_definitions(path, buf)
    except OSError as e:
        raise IngestError(path, f"cannot read: {e.strerror or e}") from e


def read(path: str | Path, *, topics: Collection[str] | Literal["all"] | None = None,
         strict: bool = False) -> FlightLog:
    """Read a PX4 ULog file through pyulog, with pre-checks and damage reporting.

    Parameters
    ----------
    path : str or Path
        The ``.ulg`` file.
    topics : collection of str or "all", optional
        uORB topic names to load (default ``WANTED``, the canonical sources).
    strict : bool
        Raise DamagedLog on any damage instead of reading what can be read.

    Returns
    -------
    FlightLog
        Topics keyed ``name`` (multi_id 0) or ``name[i]``, columns as pyulog names them,
        ``time_s = timestamp * 1e-6``; ``partial`` when the file is truncated. Damage is
        also reported with one ``warnings.warn``.

    Raises
    ------
    UnknownFormat, DamagedLog, IngestError
        One line naming the file; never a raw pyulog exception.
    """
    p = Path(path)
    tracked = _TrackedFile(p, _open_checked(p))
    try:
        ulog, printed = _parse(tracked, topics)
        issues = _issues(ulog, printed, tracked, p.stat().st_size)
        log = _flightlog(ulog, p, issues, partial=any(i.kind == "truncated" for i in issues))
    except _Expansion as e:
        raise DamagedLog(p, str(e), offset=e.offset) from None
    except Exception as e:  # pyulog raises many unrelated types on damaged input
        reason = " ".join(str(e).split()) or type(e).__name__
        raise DamagedLog(p, f"pyulog cannot read it: {reason}") from e
    finally:
        tracked.close()
    if issues and strict:
        raise DamagedLog(p, issues[0].message, offset=issues[0].offset)
    if issues:
        warnings.warn(f"{p}: " + "; ".join(i.message for i in issues), stacklevel=2)
    return log


def read_reference(path: str | Path, *, topics: Collection[str] | Literal["all"] | None = None) -> FlightLog:
    """pyulog as it is, without pre-checks or truncation detection: the reference for ``read``."""
    ulog, _ = _parse(str(path), topics)
    issues = [LogIssue(kind="corrupt", message="pyulog found corrupt data")] if ulog.file_corruption else []
    return _flightlog(ulog, Path(path), issues, partial=False)


# --------------------------------------------------------------------------------------
# Canonical channels (the resolution table is shared with PX4-bridge MCAP logs)
# --------------------------------------------------------------------------------------

#: finds one canonical channel in a log, or None
Finder = Callable[[FlightLog, ElevatorSetup], Channel | None]


def _column(log: FlightLog, topic: str, field: str) -> tuple[np.ndarray, np.ndarray] | None:
    t = log.topics.get(topic)
    if t is None or field not in t.columns:
        return None
    return t.time_s, np.asarray(t.columns[field], dtype=float)


def _channel(name: str, found: tuple[np.ndarray, np.ndarray] | None, source: str, *, scale: float = 1.0,
             estimated: bool = False) -> Channel | None:
    if found is None:
        return None
    return Channel(name=name, time_s=found[0], values=found[1] * scale, unit=unit_of(name), source=source,
                   estimated=estimated)


def _first_column(name: str, log: FlightLog, sources: Sequence[tuple[str, str]]) -> Channel | None:
    for topic, field in sources:
        ch = _channel(name, _column(log, topic, field), f"{topic}.{field}")
        if ch is not None:
            return ch
    return None


def _attitude(log: FlightLog, which: Literal["phi", "theta"]) -> Channel | None:
    for topic in ("vehicle_attitude", "vehicle_odometry"):
        cols = [_column(log, topic, f"q[{i}]") for i in range(4)]
        if all(c is not None for c in cols):
            t = cols[0][0]  # type: ignore[index]
            phi, theta = euler_from_quaternion(*(c[1] for c in cols))  # type: ignore[index]
            values = phi if which == "phi" else theta
            return Channel(name=which, time_s=t, values=values, unit="rad",
                           source=f"{topic}.q[0..3] (quaternion -> {'roll' if which == 'phi' else 'pitch'})")
    return None


def _q(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    return _first_column("q", log, [("vehicle_angular_velocity", "xyz[1]"), ("vehicle_odometry", "angular_velocity[1]"),
                                    ("sensor_combined", "gyro_rad[1]")])


def _alpha(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    found = _column(log, "airflow_aoa", "aoa_rad")
    valid = _column(log, "airflow_aoa", "valid")
    if found is None:
        return None
    keep = valid[1] != 0 if valid is not None else np.ones(found[0].size, bool)
    return _channel("alpha", (found[0][keep], found[1][keep]), "airflow_aoa.aoa_rad (vane)")


def _alpha_derived(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    """Alpha from the estimator's velocity and the attitude (and the wind estimate, if logged)."""
    from .derived import alpha_from_velocity, interpolate_quaternions

    vel, src = None, ""
    odo = [_column(log, "vehicle_odometry", f"velocity[{i}]") for i in range(3)]
    frame = _column(log, "vehicle_odometry", "velocity_frame")
    if all(c is not None for c in odo) and (frame is None or np.all(frame[1] == 1)):  # 1 = NED
        vel, src = (odo[0][0], np.stack([c[1] for c in odo], -1)), "vehicle_odometry.velocity"  # type: ignore[index]
    else:
        lp = [_column(log, "vehicle_local_position", k) for k in ("vx", "vy", "vz")]
        if all(c is not None for c in lp):
            vel, src = (lp[0][0], np.stack([c[1] for c in lp], -1)), "vehicle_local_position.v[xyz]"  # type: ignore[index]
    att = [_column(log, "vehicle_attitude", f"q[{i}]") for i in range(4)]
    if vel is None or not all(c is not None for c in att):
        return None
    t, v = vel
    ok = np.all(np.isfinite(v), axis=1)
    t, v = t[ok], v[ok]
    q = interpolate_quaternions(att[0][0], np.stack([c[1] for c in att], -1), t)  # type: ignore[index]
    wn, we = _column(log, "wind", "windspeed_north"), _column(log, "wind", "windspeed_east")
    wind, wsrc = None, "no wind estimate: calm air assumed"
    if wn is not None and we is not None:
        wind = np.stack([np.interp(t, *wn), np.interp(t, *we), np.zeros_like(t)], -1)
        wsrc = "wind.windspeed_north/east"
    return Channel(name="alpha", time_s=t, values=alpha_from_velocity(q, v, wind), unit="rad", estimated=True,
                   source=f"derived from {src} and vehicle_attitude.q ({wsrc}; vertical gusts not seen)")


def elevator_index(params: Mapping[str, float]) -> int | None:
    """Index i of the first control surface with ``CA_SV_CS{i}_TYPE == 3``, or None."""
    count = int(params.get("CA_SV_CS_COUNT", 8))
    for i in range(count):
        if params.get(f"CA_SV_CS{i}_TYPE") == ELEVATOR_TYPE:
            return i
    return None


def _de(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    i = elevator_index(log.params)
    if i is None:
        return None
    source = (f"actuator_servos.control[{i}] (CA_SV_CS{i}_TYPE=3; de = {-elevator.sign:+d} * control * "
              f"{np.rad2deg(elevator.throw_rad):.3g} deg)")
    return _channel("de", _column(log, "actuator_servos", f"control[{i}]"), source,
                    scale=-elevator.sign * elevator.throw_rad)


def _airspeed(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    return _first_column("airspeed", log, [("airspeed_validated", "true_airspeed_m_s")])


def _altitude(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    return _first_column("altitude", log, [("vehicle_air_data", "baro_alt_meter")])


def _rho(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    ch = _first_column("rho", log, [("vehicle_air_data", "rho")])
    if ch is not None:
        return ch
    p = _column(log, "vehicle_air_data", "baro_pressure_pa")
    for temp_field in ("baro_temp_celcius", "ambient_temperature"):
        temp = _column(log, "vehicle_air_data", temp_field)
        if p is not None and temp is not None:
            rho = p[1] / (_R_AIR * (temp[1] + 273.15))
            return _channel("rho", (p[0], rho), f"vehicle_air_data.baro_pressure_pa / (R * {temp_field})")
    alt = _altitude(log, elevator)
    if alt is None:
        return None
    return Channel(name="rho", time_s=alt.time_s, values=isa_density(alt.values), unit="kg/m^3",
                   source=f"ISA density at {alt.source}", estimated=True)


#: canonical name -> finders tried in order (shared with mcap_file for PX4-bridge logs)
PX4_FINDERS: Final[Mapping[str, tuple[Finder, ...]]] = MappingProxyType({
    "alpha": (_alpha, _alpha_derived),
    "q": (_q,),
    "de": (_de,),
    "theta": (lambda log, e: _attitude(log, "theta"),),
    "phi": (lambda log, e: _attitude(log, "phi"),),
    "airspeed": (_airspeed,),
    "altitude": (_altitude,),
    "rho": (_rho,),
})


def resolve(log: FlightLog, elevator: ElevatorSetup, finders: Mapping[str, Sequence[Finder]],
            required: Collection[str]) -> dict[str, Channel]:
    """Canonical channels found by the first finder that succeeds for each name.

    Raises MissingChannel for the first name of ``required`` that none finds, listing
    the log's topics.
    """
    found: dict[str, Channel] = {}
    for name, candidates in finders.items():
        for finder in candidates:
            channel = finder(log, elevator)
            if channel is not None:
                found[name] = channel
                break
    for name in required:
        if name not in found:
            raise MissingChannel(log.source, name, log.topics)
    return found


def canonical(log: FlightLog, elevator: ElevatorSetup, *, required: Collection[str] = REQUIRED) -> dict[str, Channel]:
    """Canonical channels in SI with provenance from a PX4 log.

    Parameters
    ----------
    log : FlightLog
        From ``read``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator (module docstring: ``de = -sign * control * throw``).
    required : collection of str
        Channels that must resolve (default ``alpha, q, de``); the others are returned
        when the log has them.

    Returns
    -------
    dict of str to Channel
        ``q`` from ``vehicle_angular_velocity.xyz[1]`` (else ``vehicle_odometry`` or
        ``sensor_combined``), ``theta``/``phi`` from the attitude quaternion, ``alpha``
        from the ``airflow_aoa`` vane (valid samples) or derived (estimated), ``de`` from ``actuator_servos``,
        ``airspeed`` (true), ``altitude`` (baro), ``rho`` (logged, else from pressure and
        temperature, else ISA and ``estimated``).

    Raises
    ------
    MissingChannel
        A required channel has no source. Without a vane, alpha is derived from the
        estimator's velocity (``vehicle_odometry`` or ``vehicle_local_position``), the
        attitude and the wind estimate, and flagged as estimated.
    """
    return resolve(log, elevator, PX4_FINDERS, required)


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification windows marked in the log [s]; PX4 logs carry none."""
    return []

"""MAVLink telemetry logs (``.tlog``): what a record is, and the message layouts.

A tlog is what a ground station recorded: each record is an 8-byte big-endian Unix time
[us] (the receive time) followed by one raw MAVLink 1 or 2 packet. Vehicle time lives in
the payload (``time_boot_ms``, ``time_usec``). The struct layouts of the messages come from
pymavlink's ardupilotmega (MAVLink 2) classes, loaded lazily.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from typing import Any, Final

import numpy as np

from ...ardupilot import import_mavutil

UNIX_MIN_US: Final = 946_684_800_000_000  # 2000-01-01: earlier is not a plausible tlog time
UNIX_MAX_US: Final = 4_102_444_800_000_000  # 2100-01-01
RESYNC_WINDOW_US: Final = 3 * 24 * 3600 * 1_000_000  # as mavlogfile: a jump beyond 3 days is not a time
RESYNC_SCAN: Final = 4096  # bytes searched for a packet magic at a time while resynchronising
V1, V2 = 0xFE, 0xFD
MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID = 6, 8  # HEARTBEATs that are not the vehicle's
MIN_HEAD: Final = 11  # receive time, magic, length and (MAVLink 2) flags: what sizes a record

#: the accelerometers ArduPilot's RAW_SENSORS stream sends (zacc in mG): topics for ``nz`` as well
#: as time anchors (``CLOCK_ONLY``)
IMU_TYPES: Final = ("RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
TOPIC_TYPES: Final = ("ATTITUDE", "AOA_SSA", "SERVO_OUTPUT_RAW", "VFR_HUD", "HIGHRES_IMU", "SCALED_PRESSURE",
                      "HEARTBEAT", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "WIND", *IMU_TYPES)
#: types read only for their clock: anchors that put the types without one on the vehicle clock
#: (``clock``). Each field is the autopilot's time since boot when it sent the packet (ArduPilot:
#: ``AP_HAL::millis``/``micros64``). Not GPS_RAW_INT/GPS2_RAW: their ``time_usec`` is the fix's
#: Unix time; not SYSTEM_TIME.time_unix_usec (the GPS clock), only its time_boot_ms.
CLOCK_ONLY: Final = ("SYSTEM_TIME", "RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE2",
                     "SCALED_PRESSURE3", "ATTITUDE_QUATERNION", "RC_CHANNELS", "RC_CHANNELS_RAW", "VIBRATION")
WANTED: Final = tuple(dict.fromkeys((*TOPIC_TYPES, *CLOCK_ONLY, "PARAM_VALUE", "STATUSTEXT")))
_MS, _US, _US32 = ("time_boot_ms", 32, 1e-3), ("time_usec", 64, 1e-6), ("time_usec", 32, 1e-6)
#: the payload clock of each type: (field, counter bits, seconds per count); the topics' types
#: without one (VFR_HUD, WIND, HEARTBEAT) are placed on it by ``clock``
#: ArduPlane fills AOA_SSA's uint64 time_usec from the 32-bit ``micros()``: it wraps after 71.6 min
#: like SERVO_OUTPUT_RAW's (a 64-bit clock past 2**32 us never drops, so the unwrap leaves it alone)
CLOCKS: Final = {
    "ATTITUDE": _MS, "SCALED_PRESSURE": _MS, "AOA_SSA": _US32, "HIGHRES_IMU": _US, "SERVO_OUTPUT_RAW": _US32,
    "LOCAL_POSITION_NED": _MS, "GLOBAL_POSITION_INT": _MS,
    **{name: _US if name in ("RAW_IMU", "VIBRATION") else _MS for name in CLOCK_ONLY},
}
_STRUCT_DTYPE: Final = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8",
                        "q": "<i8", "f": "<f4", "d": "<f8", "c": "S1"}


def dialect() -> Any:
    """pymavlink's ardupilotmega MAVLink 2 dialect (imported on first use, with MAVLINK20 set)."""
    import_mavutil()
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


@dataclass(frozen=True, kw_only=True)
class Layout:
    """A message's payload as pymavlink's class defines it."""

    name: str
    msgid: int
    crc_extra: int
    dtype: np.dtype  # wire order, full (untruncated) length
    text_fields: tuple[str, ...]


@cache
def message_layout(name: str) -> Layout:
    """The layout of message ``name`` from the ardupilotmega MAVLink 2 dialect."""
    cls = dialect().mavlink_map[getattr(dialect(), f"MAVLINK_MSG_ID_{name}")]
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<"))
    if len(tokens) != len(cls.ordered_fieldnames):
        raise ValueError(f"{name}: cannot map struct format {cls.unpacker.format!r} to {cls.ordered_fieldnames}")
    fields: list[tuple[Any, ...]] = []
    text: list[str] = []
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
    return Layout(name=name, msgid=cls.id, crc_extra=cls.crc_extra, dtype=dtype, text_fields=tuple(text))


def char_field(raw: bytes) -> str:
    """A char[] field as pymavlink decodes it: cut at the first NUL, ASCII with replacement."""
    return raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")


def sniff(head: bytes) -> bool:
    """True when ``head`` starts like a tlog: a big-endian Unix time [us] between 2000 and
    2100, then a MAVLink 1 (``FE``) or 2 (``FD``) packet start."""
    if len(head) < 9:
        return False
    return UNIX_MIN_US <= int.from_bytes(head[:8], "big") < UNIX_MAX_US and head[8] in (V1, V2)

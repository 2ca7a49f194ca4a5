"""The packets a replay sends: a tlog's own, or any other log's canonical channels as MAVLink.

A tlog is sent byte for byte (its receive times pace it), so that ``live`` sees the flight that
was recorded. A DataFlash, ULog or MCAP log is read the way ``identify`` reads it (the registry's
adapter and canonical channels) and each channel goes out at its own sample times in the message
ArduPlane would send it in: ``HIGHRES_IMU`` (q, nz; without nz, q goes in ``ATTITUDE.pitchspeed``:
an accelerometer made up would be fitted), ``ATTITUDE`` (theta, phi), ``AOA_SSA``
(alpha), ``SERVO_OUTPUT_RAW`` (de as PWM on servo 2 through the parameters sent with it),
``VFR_HUD`` (airspeed as EAS, altitude), ``SCALED_PRESSURE`` (rho at 15 degC), and a ``HEARTBEAT``
a second. The vehicle clock is the log's, from one second after boot.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
from indicial.ingest.formats.tlog.layout import dialect

#: the PWM mapping the canonical replay writes de with (ArduPilot's defaults for an elevator on servo 2)
SERVO_MIN, SERVO_TRIM, SERVO_MAX = 1100, 1500, 1900
#: the gas constant and the temperature rho is sent at (SCALED_PRESSURE) [J/(kg K)], [K]
R_AIR, T_SENT = 287.05, 288.15
#: the vehicle clock of the canonical replay starts here after boot [s]
BOOT_S: Final = 1.0
#: payload clock fields the loop moves on: (field, seconds per count, counter bits)
_CLOCK_FIELDS: Final = {"time_boot_ms": (1e-3, 32), "time_usec": (1e-6, 64)}
#: types whose ``time_usec`` is 32-bit on the wire or in ArduPlane's filling (wraps after 71.6 min)
_US32: Final = ("SERVO_OUTPUT_RAW", "AOA_SSA")


@dataclass(frozen=True, kw_only=True)
class Param:
    name: str
    value: float
    type: int
    index: int


@dataclass(frozen=True, kw_only=True, eq=False)
class Recording:
    """A log as packets: when each is sent [s from the first], its bytes, and the log's parameters."""

    path: str
    format: str
    times_s: tuple[float, ...]
    packets: tuple[bytes, ...]
    params: Mapping[str, Param]

    @property
    def duration_s(self) -> float:
        return self.times_s[-1] - self.times_s[0] if self.times_s else 0.0

    def shifted(self, raw: bytes, shift_s: float) -> bytes:
        """The packet with its payload clock moved on by ``shift_s`` (a looped replay: one long flight).

        Decoded and re-encoded with its own sequence number and source, so the CRC is right."""
        mav = _parser()
        try:
            msg = mav.decode(bytearray(raw))
        except Exception:  # noqa: BLE001 - pymavlink raises its own MAVError or struct errors on odd bytes
            return raw
        moved = False
        for name, (unit, bits) in _CLOCK_FIELDS.items():
            if hasattr(msg, name):
                bits = 32 if msg.get_type() in _US32 else bits
                setattr(msg, name, (int(getattr(msg, name)) + int(round(shift_s / unit))) % (1 << bits))
                moved = True
        if not moved:
            return raw
        packer = dialect().MAVLink(None, srcSystem=msg.get_srcSystem(), srcComponent=msg.get_srcComponent())
        packer.seq = msg.get_seq()
        return bytes(msg.pack(packer, force_mavlink1=raw[:1] == b"\xfe"))


_PARSER: list[Any] = []


def _parser() -> Any:
    if not _PARSER:
        p = dialect().MAVLink(None)
        p.robust_parsing = True
        _PARSER.append(p)
    return _PARSER[0]


def load_recording(path: str | Path, aircraft: Any = None) -> Recording:
    """The packets of any log indicial reads (``aircraft``: the elevator's throw and sign for a non-tlog)."""
    from indicial.ingest.registry import sniff

    fmt = sniff(path)
    if fmt == "tlog":
        return _tlog(str(path))
    return _canonical(str(path), fmt, aircraft)


def _tlog(path: str) -> Recording:
    from indicial.ingest.formats.records import read_bytes
    from indicial.ingest.formats.tlog.walk import _record_end, index_records

    buf = read_bytes(path)
    starts, _ = index_records(buf, path)
    if not starts.size:
        from indicial.ingest.errors import IngestError

        raise IngestError(path, "no MAVLink packets in it")
    stamps = np.array([int.from_bytes(buf[s:s + 8], "big") for s in starts.tolist()], dtype=np.int64)
    # receive times that go back (a reordering link, a clock step) are sent in file order, not earlier
    stamps = np.maximum.accumulate(stamps)
    times = tuple(((stamps - stamps[0]) / 1e6).tolist())
    packets = tuple(buf[s + 8:_record_end(buf, s)] for s in starts.tolist())
    params: dict[str, Param] = {}
    mav = _parser()
    for raw in packets:
        if raw[0] == 0xFD and len(raw) > 9 and int.from_bytes(raw[7:10], "little") != 22:
            continue  # quick skip: only PARAM_VALUE (id 22) is decoded
        if raw[0] == 0xFE and (len(raw) < 6 or raw[5] != 22):
            continue
        try:
            m = mav.decode(bytearray(raw))
        except Exception:  # noqa: BLE001 - a damaged packet is not a parameter
            continue
        name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
        name = name.rstrip("\x00")
        params[name] = Param(name=name, value=float(m.param_value), type=int(m.param_type), index=len(params))
    return Recording(path=path, format="tlog", times_s=times, packets=packets, params=params)


def _canonical(path: str, fmt: str, aircraft: Any) -> Recording:
    from indicial.ingest import ElevatorSetup, ReadOptions
    from indicial.ingest.registry import canonical_channels, open_log

    if aircraft is None:
        from indicial.model import Aircraft

        aircraft = Aircraft.load("paper-table3")
    log = open_log(path)
    chans = canonical_channels(log, ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign),
                               options=ReadOptions(required=()))
    firsts = [float(c.time_s[0]) for c in chans.values() if c.time_s.size]
    if not firsts:
        from indicial.ingest.errors import IngestError

        raise IngestError(path, "no canonical channel to send")
    t0 = min(firsts) - BOOT_S
    throw = aircraft.elevator_throw_rad * aircraft.elevator_sign
    msgs = _encoded(chans, t0, throw)
    msgs.sort(key=lambda m: m[0])
    params = {f"SERVO2_{k}": Param(name=f"SERVO2_{k}", value=float(v), type=4, index=i) for i, (k, v) in enumerate(
        (("FUNCTION", 19), ("MIN", SERVO_MIN), ("MAX", SERVO_MAX), ("TRIM", SERVO_TRIM), ("REVERSED", 0)))}
    mav = dialect().MAVLink(None, srcSystem=1, srcComponent=1)
    head = [(msgs[0][0] if msgs else 0.0, mav.param_value_encode(p.name.encode(), p.value, p.type, len(params),
                                                                 p.index)) for p in params.values()]
    times, packets = [], []
    for t, m in head + msgs:
        packets.append(bytes(m.pack(mav)))
        mav.seq = (mav.seq + 1) % 256
        times.append(t)
    return Recording(path=path, format=fmt, times_s=tuple(np.asarray(times) - times[0]), packets=tuple(packets),
                     params=params)


def _on(chans: Mapping[str, Any], name: str, t: np.ndarray, default: float = 0.0) -> np.ndarray:
    """Channel ``name`` at times ``t`` (linear; ``default`` without it)."""
    c = chans.get(name)
    if c is None or not c.time_s.size:
        return np.full(t.size, default)
    v = np.asarray(c.values, float)
    ok = np.isfinite(v)
    return np.interp(t, np.asarray(c.time_s, float)[ok], v[ok]) if ok.any() else np.full(t.size, default)


def _encoded(chans: Mapping[str, Any], t0: float, throw: float) -> list[tuple[float, Any]]:
    """(vehicle time [s], message) of every channel's samples, in the message ArduPlane sends it in."""
    mav = dialect().MAVLink(None, srcSystem=1, srcComponent=1)
    out: list[tuple[float, Any]] = []

    def times(name: str) -> np.ndarray:
        c = chans.get(name)
        return np.asarray(c.time_s, float) if c is not None else np.zeros(0)

    tq = times("q")
    if "nz" in chans:  # q and nz in HIGHRES_IMU (the tlog reader's first source of both), the attitude apart
        for t, q, nz in zip(tq, _on(chans, "q", tq), _on(chans, "nz", tq)):
            out.append((t - t0, mav.highres_imu_encode(int((t - t0) * 1e6), 0, 0, nz, 0, float(q), 0, 0, 0, 0,
                                                       0, 0, 0, 0, 0)))
        tt = times("theta") if "theta" in chans else tq
    else:  # no accelerometer to send: q in ATTITUDE.pitchspeed at q's own times (a made-up zacc would be fitted)
        tt = tq
    for t, th, ph, q in zip(tt, _on(chans, "theta", tt), _on(chans, "phi", tt), _on(chans, "q", tt)):
        out.append((t - t0, mav.attitude_encode(int((t - t0) * 1e3), float(ph), float(th), 0, 0, float(q), 0)))
    ta = times("alpha")
    for t, a in zip(ta, _on(chans, "alpha", ta)):
        out.append((t - t0, mav.aoa_ssa_encode(int((t - t0) * 1e6) % (1 << 32), math.degrees(a), 0.0)))
    td = times("de")
    for t, de in zip(td, _on(chans, "de", td)):
        x = max(-1.0, min(1.0, de / throw))
        pwm = SERVO_TRIM + (SERVO_MAX - SERVO_TRIM if x >= 0 else SERVO_TRIM - SERVO_MIN) * x
        out.append((t - t0, mav.servo_output_raw_encode(int((t - t0) * 1e6) % (1 << 32), 0, 1500, int(round(pwm)),
                                                        1500, 1500, 0, 0, 0, 0)))
    tv = times("airspeed")
    rho_v = _on(chans, "rho", tv, 1.225)
    for t, v, alt, rho in zip(tv, _on(chans, "airspeed", tv), _on(chans, "altitude", tv), rho_v):
        out.append((t - t0, mav.vfr_hud_encode(float(v * math.sqrt(rho / 1.225)), float(v), 0, 50, float(alt), 0)))
    tr = times("rho")
    for t, rho in zip(tr, _on(chans, "rho", tr, 1.225)):
        out.append((t - t0, mav.scaled_pressure_encode(int((t - t0) * 1e3), float(rho * R_AIR * T_SENT / 100.0),
                                                       0.0, int(round((T_SENT - 273.15) * 100)))))
    span = max((t for t, _ in out), default=0.0)
    for k in range(int(span) + 1):
        out.append((float(k), mav.heartbeat_encode(1, 3, 0, 0, 4)))  # fixed wing, ArduPilot, active
    return out


__all__ = ["Param", "Recording", "load_recording"]

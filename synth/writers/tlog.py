"""MAVLink telemetry logs (``.tlog``) as a ground station records them from ArduPlane.

``write`` produces, vehicle ``t = 0`` at boot: HEARTBEAT 1 Hz, the SERVOn_* and SID_*
PARAM_VALUEs at the start, ATTITUDE 25 Hz, SERVO_OUTPUT_RAW 25 Hz, HIGHRES_IMU 50 Hz,
AOA_SSA, VFR_HUD and SCALED_PRESSURE 10 Hz, STATUSTEXT at start-up and at each system-ID
run; one MAVLink 2 sequence over all packets. Receive time is ``utc_start_us`` + send time
+ a reproducible delay (3 ms plus an exponential tail, in order, low two bits cleared as
MAVProxy writes link 0). Servo PWM, airspeed (EAS) and pressure follow the DataFlash
writer's conventions (``synth.writers.dataflash``).

Options (off by default, so that the sample logs stay byte for byte): ``aoa=False`` leaves
out AOA_SSA; ``position=True`` adds LOCAL_POSITION_NED and GLOBAL_POSITION_INT (the ground
velocity of ``synth.ardupilot.ground_velocity_ned``) and WIND (ArduPilot's convention: the
direction the wind comes FROM, ``degrees(atan2(-wind_E, -wind_N))``, and its speed) at 10 Hz;
``wind_ned`` is that steady wind [m/s] (north, east: where the air moves to); ``stream_hz``
sends every periodic stream but HEARTBEAT at one rate, as a slow telemetry link does;
``highres_imu=False`` leaves out HIGHRES_IMU (q then comes from ATTITUDE.pitchspeed).
``raw_imu=True`` (off by default, so that the sample logs keep their bytes) adds RAW_IMU at 50 Hz
as ArduPilot sends it: accelerations in mG (``accel * 1000 / GRAVITY_MSS``, int16), rates in mrad/s.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import numpy.typing as npt
from indicial.ingest.ardupilot import MILLI_G
from indicial.ingest.atmosphere import KELVIN, R_AIR, isa_temperature
from indicial.ingest.formats.tlog.layout import dialect

from .. import ardupilot as ap
from ..truth import SimulatedFlight


@dataclass(frozen=True, kw_only=True)
class _Stream:
    """Packets of one type: send times [us, vehicle clock] and a builder for packet ``i``."""

    send_us: npt.NDArray[np.int64]
    build: Any  # Callable[[int], MAVLink_message]


@dataclass(frozen=True, kw_only=True)
class _Options:
    """The writer's options (see the module docstring)."""

    aoa: bool = True
    position: bool = False
    wind_ned: tuple[float, float] = (0.0, 0.0)
    stream_hz: float | None = None
    highres_imu: bool = True
    raw_imu: bool = False


_OPTIONS = _Options()


def _times(flight: SimulatedFlight, rate_hz: float, stream: int,
           *, ms: bool, options: _Options = _OPTIONS) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Send times quantised to the payload clock: (us, s); ``ms`` for time_boot_ms types."""
    rate_hz = options.stream_hz or rate_hz
    t = flight.sample_times(rate_hz, jitter_s=500e-6, stream=100 + stream)
    if ms:
        counts = np.round(t * 1e3).astype(np.int64)
        return counts * 1000, cast(npt.NDArray[np.float64], counts * 1e-3)  # float64; the stubs widen it
    counts = np.round(t * 1e6).astype(np.int64)
    return counts, cast(npt.NDArray[np.float64], counts * 1e-6)


def _attitude(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 25.0, 1, ms=True, options=o)
    phi, theta, q = ap.optional(flight, "phi", t), flight.sample("theta", t), flight.sample("q", t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_attitude_message(
        int(us[i] // 1000), phi[i], theta[i], np.pi / 2, 0.0, q[i], 0.0))


def _aoa(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 10.0, 2, ms=False, options=o)
    aoa = np.rad2deg(flight.sample("alpha", t))
    return _Stream(send_us=us, build=lambda i: m.MAVLink_aoa_ssa_message(int(us[i]), aoa[i], 0.0))


def _servo(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 25.0, 3, ms=False, options=o)
    functions = ap.servo_functions(flight.servo.channel)
    pwm = np.zeros((16, us.size), dtype=np.int64)
    for n, function in functions.items():
        pwm[n - 1] = ap.elevator_pwm(flight, t) if function == ap.ELEVATOR_FUNCTION else (1500 if function else 0)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_servo_output_raw_message(
        int(us[i]) & 0xFFFFFFFF, 0, *(int(v) for v in pwm[:, i])))


def _air(flight: SimulatedFlight, t: npt.NDArray[np.float64]) -> tuple[npt.NDArray, ...]:
    """(EAS [m/s], diff pressure [hPa], temperature [cdegC], static pressure [hPa]) at ``t``."""
    eas = ap.airspeed_eas(flight, t)
    temp_cdeg = np.round((isa_temperature(flight.sample("altitude", t)) - KELVIN) * 100.0)
    press = flight.sample("rho", t) * R_AIR * (temp_cdeg / 100.0 + KELVIN)
    return eas, eas**2 / 1.9936 / 100.0, temp_cdeg, press / 100.0


def _imu(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 50.0, 4, ms=False, options=o)
    f, q = ap.specific_force(flight, t), flight.sample("q", t)
    _, dp, temp, press = _air(flight, t)
    alt = flight.sample("altitude", t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_highres_imu_message(
        int(us[i]), f[0, i], f[1, i], f[2, i], 0.0, q[i], 0.0, 0.2, 0.0, 0.4, press[i], dp[i], alt[i],
        temp[i] / 100.0, 0x1FFF, 0))


def _raw_imu(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 50.0, 7, ms=False, options=o)
    f, q = ap.specific_force(flight, t), flight.sample("q", t)
    acc = np.clip(np.round(f / MILLI_G), -32768, 32767).astype(np.int64)
    gyr = np.clip(np.round(q * 1000.0), -32768, 32767).astype(np.int64)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_raw_imu_message(
        int(us[i]), int(acc[0, i]), int(acc[1, i]), int(acc[2, i]), 0, int(gyr[i]), 0, 0, 0, 0))


def _pressure_stream(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 10.0, 5, ms=True, options=o)
    _, dp, temp, press = _air(flight, t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_scaled_pressure_message(
        int(us[i] // 1000), press[i], dp[i], int(temp[i]), 0))


def _hud(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 10.0, 6, ms=False, options=o)
    eas, tas, alt = ap.airspeed_eas(flight, t), flight.sample("airspeed", t), flight.sample("altitude", t)
    climb = np.gradient(alt, t) if t.size > 1 else np.zeros_like(t)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_vfr_hud_message(eas[i], tas[i], 90, 50, alt[i], climb[i]))


def _position(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 10.0, 7, ms=True, options=o)
    v = ap.ground_velocity_ned(flight, t, (*o.wind_ned, 0.0))
    pos = np.cumsum(v * np.gradient(t)[:, None], axis=0) if t.size > 1 else np.zeros_like(v)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_local_position_ned_message(
        int(us[i] // 1000), pos[i, 0], pos[i, 1], pos[i, 2], v[i, 0], v[i, 1], v[i, 2]))


def _global_position(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, t = _times(flight, 10.0, 8, ms=True, options=o)
    v = ap.ground_velocity_ned(flight, t, (*o.wind_ned, 0.0))
    cm = np.round(v * 100.0).astype(np.int64)  # int16 cm/s
    alt_mm = np.round(flight.sample("altitude", t) * 1000.0).astype(np.int64)
    lat0, lon0 = 47.0, 8.0  # [deg] where the flight starts
    pos = np.cumsum(v * np.gradient(t)[:, None], axis=0) if t.size > 1 else np.zeros_like(v)
    lat = np.round((lat0 + np.rad2deg(pos[:, 0] / 6_371_000.0)) * 1e7).astype(np.int64)
    lon = np.round((lon0 + np.rad2deg(pos[:, 1] / (6_371_000.0 * np.cos(np.deg2rad(lat0))))) * 1e7).astype(np.int64)
    return _Stream(send_us=us, build=lambda i: m.MAVLink_global_position_int_message(
        int(us[i] // 1000), int(lat[i]), int(lon[i]), int(alt_mm[i]), int(alt_mm[i] - alt_mm[0]),
        int(cm[i, 0]), int(cm[i, 1]), int(cm[i, 2]), 9000))


def _wind(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us, _ = _times(flight, 10.0, 9, ms=False, options=o)
    wn, we = o.wind_ned
    # GCS_MAVLINK_Plane::send_wind: the direction the wind comes from, |wind| and wind.z
    direction, speed = float(np.degrees(np.arctan2(-we, -wn))), float(np.hypot(wn, we))
    return _Stream(send_us=us, build=lambda i: m.MAVLink_wind_message(direction, speed, 0.0))


def _heartbeat(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    us = np.round(np.arange(flight.time_s[0], flight.time_s[-1], 1.0) * 1e6).astype(np.int64)
    changes = ap.plane_mode_changes(flight)
    starts = np.array([t for t, _, _ in changes])
    number = [n for _, _, n in changes]
    mode = [number[max(int(np.searchsorted(starts, u * 1e-6, side="right")) - 1, 0)] for u in us]
    armed = m.MAV_MODE_FLAG_SAFETY_ARMED | m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_STABILIZE_ENABLED
    return _Stream(send_us=us, build=lambda i: m.MAVLink_heartbeat_message(
        m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA, armed, mode[i], m.MAV_STATE_ACTIVE, 3))


def _params(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
    params = list(ap.autopilot_params(flight).items())
    us = 50_000 + 2_000 * np.arange(len(params), dtype=np.int64)  # sent just after boot
    kinds = {"FUNCTION": m.MAV_PARAM_TYPE_INT16, "MIN": m.MAV_PARAM_TYPE_INT16, "MAX": m.MAV_PARAM_TYPE_INT16,
             "TRIM": m.MAV_PARAM_TYPE_INT16, "REVERSED": m.MAV_PARAM_TYPE_INT8, "AXIS": m.MAV_PARAM_TYPE_INT8}
    return _Stream(send_us=us, build=lambda i: m.MAVLink_param_value_message(
        params[i][0].encode(), float(params[i][1]), kinds.get(params[i][0].rsplit("_", 1)[-1], m.MAV_PARAM_TYPE_REAL32),
        len(params), i))


def _texts(flight: SimulatedFlight, m: Any, o: _Options = _OPTIONS) -> _Stream:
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


def _packets(flight: SimulatedFlight, o: _Options = _OPTIONS) -> Iterator[tuple[int, Any]]:
    """(receive time [us], message) in file order."""
    m = dialect()
    kinds = [_heartbeat, _params, _texts, _attitude, _servo, *([_imu] if o.highres_imu else []),
             *([_raw_imu] if o.raw_imu else []),
             *([_aoa] if o.aoa else []), _hud, _pressure_stream,
             *([_position, _global_position, _wind] if o.position else [])]
    streams = [f(flight, m, o) for f in kinds]
    send = np.concatenate([s.send_us for s in streams])
    which = np.concatenate([np.full(s.send_us.size, k) for k, s in enumerate(streams)])
    index = np.concatenate([np.arange(s.send_us.size) for s in streams])
    order = np.lexsort((index, which, send))
    rx = _receive_us(flight, send[order])
    for r, k, i in zip(rx.tolist(), which[order].tolist(), index[order].tolist()):
        yield r, streams[k].build(i)


def write(flight: SimulatedFlight, path: str | Path, *, aoa: bool = True, position: bool = False,
          wind_ned: tuple[float, float] = (0.0, 0.0), stream_hz: float | None = None,
          highres_imu: bool = True, raw_imu: bool = False) -> None:
    """Write ``flight`` as the tlog a ground station records from ArduPlane (see the module docstring).

    The same flight (including its ``seed``) and options always give the same bytes.

    Parameters
    ----------
    flight : SimulatedFlight
        The flight; its ``t = 0`` is the vehicle's boot, ``utc_start_us`` its wall-clock time.
    path : str or Path
        Where to write the ``.tlog`` file.
    aoa : bool
        Send AOA_SSA (ArduPilot's own alpha estimate); False for a log without it.
    position : bool
        Send LOCAL_POSITION_NED, GLOBAL_POSITION_INT and WIND.
    wind_ned : (float, float)
        Steady wind [m/s], north and east components of where the air moves to; only with ``position``.
    stream_hz : float, optional
        One rate [Hz] for every periodic stream but HEARTBEAT (a slow telemetry link).
    highres_imu : bool
        Send HIGHRES_IMU.
    raw_imu : bool
        Send RAW_IMU (accelerations in mG), which ArduPilot's RAW_SENSORS stream carries.
    """
    ap.check_boot_time(flight)
    if not position and any(wind_ned):
        raise ValueError(f"{wind_ned=} needs position=True: without WIND and the velocities the log carries no wind")
    if stream_hz is not None and not (np.isfinite(stream_hz) and stream_hz > 0):
        raise ValueError(f"{stream_hz=} must be a positive rate [Hz]")
    o = _Options(aoa=aoa, position=position, wind_ned=(float(wind_ned[0]), float(wind_ned[1])),
                 stream_hz=stream_hz, highres_imu=highres_imu, raw_imu=raw_imu)
    m = dialect()
    mav = m.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for seq, (rx, msg) in enumerate(_packets(flight, o)):
        mav.seq = seq % 256
        out += struct.pack(">Q", rx) + msg.pack(mav)
    Path(path).write_bytes(bytes(out))

"""tlogs written without indicial's writers: pymavlink's own encoder, a linear model for the response.

Detection is tested on these because the project's own writers (``synth.writers``) share
its conventions and its flights (quiet trim, gaps of several seconds between inputs). Here
the elevator programme is built by hand, the aircraft's alpha and q come from
``model.timesim.time_response`` (the frequency-response route, which detection never
sees), and every packet is encoded by ``pymavlink.dialects.v20.ardupilotmega.MAVLink``
writing to the file, each record behind the 8-byte big-endian receive time as a ground
station writes it. Noise: white on the gyro, attitude and AOA, +-1 us jitter on the servo
PWM (which is integer, so de is quantised at 25 deg / 400 us = 0.0625 deg).

Streams (ArduPlane's usual telemetry): HEARTBEAT 1 Hz, PARAM_VALUE for SERVO1..4_FUNCTION
and the elevator's SERVO2_MIN/TRIM/MAX/REVERSED once at the start, ATTITUDE 25 Hz,
SERVO_OUTPUT_RAW 25 Hz, AOA_SSA 10 Hz, VFR_HUD 10 Hz, SCALED_PRESSURE 10 Hz. The vehicle
clock starts 600 s after boot so that nothing leans on t = 0.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from indicial.model import Aircraft
from indicial.model.response import full_parameters
from indicial.model.timesim import time_response

DEG = np.pi / 180
FINE_HZ = 200.0  # the programme and the response are computed on this grid, then sampled
AIRCRAFT = "paper-table3"  # the CLI's default aircraft: its throw (25 deg) and sign read the PWM back
TRIM_DE = -1.5 * DEG  # [rad]
TRIM_ALPHA = 3.0 * DEG  # [rad]
BOOT_OFFSET_S = 600.0  # vehicle time of the first sample [s since boot]
UNIX_START_US = 1_767_225_600_000_000  # 2026-01-01, the receive clock's origin
PWM_MIN, PWM_TRIM, PWM_MAX = 1100, 1500, 1900
ELEVATOR_SERVO = 2
RHO, T_K = 1.076, 279.5  # [kg/m^3], [K]: ISA near 1330 m
ALT_M = 1330.0


@dataclass(frozen=True)
class Truth:
    """One input as built: its span [s from the first sample] and type."""

    start_s: float
    end_s: float
    kind: str


# ---- elevator programmes (deviation from trim [rad] on the fine grid) -----------------------


def pulses(t: np.ndarray, t0: float, widths: Sequence[float], amps: Sequence[float],
           ramp: float = 0.06) -> np.ndarray:
    """Alternating pulses with ramped edges."""
    x = np.zeros_like(t)
    for w, a in zip(widths, amps, strict=True):
        x += a * np.minimum(np.clip((t - t0) / ramp, 0, 1), np.clip((t0 + w - t) / ramp, 0, 1))
        t0 += w
    return x


def linear_chirp(t: np.ndarray, t0: float, T: float, f0: float, f1: float, amp: float) -> np.ndarray:
    """A linear sweep from f0 to f1 [Hz] over T [s], faded in and out over 0.5 s."""
    tc = t - t0
    on = (tc >= 0) & (tc <= T)
    fade = np.clip(np.minimum(tc, T - tc) / 0.5, 0, 1)
    return amp * fade * np.sin(2 * np.pi * (f0 * tc + 0.5 * (f1 - f0) / T * tc**2)) * on


def schroeder(t: np.ndarray, t0: float, period: float, n_periods: int, harmonics: np.ndarray,
              amp: float) -> np.ndarray:
    """Schroeder-phased multisine of ``n_periods`` periods, peak ``amp``."""
    tc = t - t0
    on = (tc >= 0) & (tc <= period * n_periods)
    k = harmonics
    x = np.sum(np.cos(2 * np.pi * k[:, None] / period * tc[on] - np.pi * k[:, None] * (k[:, None] - 1) / k.size),
               axis=0)
    out = np.zeros_like(t)
    out[on] = amp * x / np.max(np.abs(x))
    return out


# ---- the log ---------------------------------------------------------------------------------


def _sample(t_fine: np.ndarray, x: np.ndarray, rate_hz: float, span_s: float,
            phase_s: float) -> tuple[np.ndarray, np.ndarray]:
    ts = np.arange(phase_s, span_s, 1.0 / rate_hz)
    return ts, np.interp(ts, t_fine, x)


def write_tlog(path: Path, span_s: float, de_dev: np.ndarray, *, seed: int,
               gaps: Sequence[tuple[float, float, frozenset[str] | None]] = (),
               boot_offset_s: float = BOOT_OFFSET_S) -> Path:
    """A tlog of ``span_s`` seconds flying the elevator programme ``de_dev`` (on ``fine_grid``).

    ``boot_offset_s``: vehicle time of the first sample [s since boot]; past 4294.967 s the 32-bit
    ``time_usec`` of SERVO_OUTPUT_RAW wraps (a vehicle up 72 minutes), past 49.7 days ``time_boot_ms``.

    ``gaps``: (from, to, kinds) [s from the first sample] in which the vehicle sent nothing of
    ``kinds`` ("AOA", "ATT", "SRV", "HUD", "BARO"; None: nothing at all, a link or logging outage).
    """
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    rng = np.random.default_rng(seed)
    aircraft = Aircraft.preset(AIRCRAFT)
    t = fine_grid(span_s)
    resp = time_response(aircraft, full_parameters(aircraft, "unsteady"), de_dev, 1.0 / FINE_HZ)
    alpha = TRIM_ALPHA + resp.alpha
    q = resp.q
    theta = TRIM_ALPHA + np.cumsum(q) / FINE_HZ  # level flight: pitch follows the integrated rate
    de = TRIM_DE + de_dev
    eas = aircraft.flight.airspeed * np.sqrt(RHO / 1.225)

    records: list[tuple[float, object]] = []  # (vehicle time [s since the first sample], message)
    for k in range(int(span_s) + 1):
        records.append((k + 0.001, mavlink.MAVLink_heartbeat_message(1, 3, 129, 0, 4, 3)))  # FIXED_WING, ARDUPILOT
    params = {f"SERVO{n}_FUNCTION": float(f) for n, f in ((1, 4), (2, 19), (3, 70), (4, 21))}
    params |= {"SERVO2_MIN": PWM_MIN, "SERVO2_TRIM": PWM_TRIM, "SERVO2_MAX": PWM_MAX, "SERVO2_REVERSED": 0}
    for i, (name, value) in enumerate(params.items()):
        records.append((0.0005 * i, mavlink.MAVLink_param_value_message(name.encode(), float(value), 9,
                                                                        len(params), i)))
    ts, a_s = _sample(t, alpha, 10.0, span_s, 0.013)
    a_s = a_s + rng.normal(0, 0.1 * DEG, ts.size)
    records += [(tk, ("AOA", np.rad2deg(v))) for tk, v in zip(ts, a_s)]
    ts, q_s = _sample(t, q, 25.0, span_s, 0.004)
    th_s = np.interp(ts, t, theta) + rng.normal(0, 0.05 * DEG, ts.size)
    q_s = q_s + rng.normal(0, 0.15 * DEG, ts.size)
    phi_s = 1.0 * DEG + rng.normal(0, 0.2 * DEG, ts.size)
    records += [(tk, ("ATT", ph, th, qq)) for tk, ph, th, qq in zip(ts, phi_s, th_s, q_s)]
    ts, de_s = _sample(t, de, 25.0, span_s, 0.009)
    pwm = np.round(PWM_TRIM + de_s / aircraft.elevator_throw_rad * (PWM_MAX - PWM_TRIM) + rng.normal(0, 0.7, ts.size))
    records += [(tk, ("SRV", int(p))) for tk, p in zip(ts, pwm)]
    ts = np.arange(0.02, span_s, 0.1)
    records += [(tk, ("HUD", eas + rng.normal(0, 0.1), ALT_M + rng.normal(0, 0.2))) for tk in ts]
    records += [(tk + 0.03, ("BARO",)) for tk in ts]

    def message(tk: float, rec: object) -> object:
        boot_ms = int(round((boot_offset_s + tk) * 1e3)) & 0xFFFFFFFF  # 32-bit fields wrap, as the vehicle's do
        boot_us = int(round((boot_offset_s + tk) * 1e6))
        if not isinstance(rec, tuple):
            return rec
        kind = rec[0]
        if kind == "AOA":
            return mavlink.MAVLink_aoa_ssa_message(boot_us, float(rec[1]), 0.0)
        if kind == "ATT":
            return mavlink.MAVLink_attitude_message(boot_ms, float(rec[1]), float(rec[2]), 1.2, 0.0, float(rec[3]), 0.0)
        if kind == "SRV":
            servos = [1500, int(rec[1]), 1200, 1500] + [0] * 12
            return mavlink.MAVLink_servo_output_raw_message(boot_us & 0xFFFFFFFF, 0, *servos)
        if kind == "HUD":
            return mavlink.MAVLink_vfr_hud_message(float(rec[1]), 47.0, 70, 55, float(rec[2]), 0.0)
        return mavlink.MAVLink_scaled_pressure_message(boot_ms, RHO * 287.05 * T_K / 100.0, 0.0,
                                                       int(round((T_K - 273.15) * 100)))

    def lost(tk: float, rec: object) -> bool:
        kind = rec[0] if isinstance(rec, tuple) else None
        return any(a <= tk < b and (kinds is None or kind in kinds) for a, b, kinds in gaps)

    records = [r for r in records if not lost(*r)]
    records.sort(key=lambda r: r[0])
    with path.open("wb") as fh:
        mav = mavlink.MAVLink(fh, srcSystem=1, srcComponent=1)
        for tk, rec in records:
            fh.write(struct.pack(">Q", UNIX_START_US + int(round((boot_offset_s + tk + 0.004) * 1e6))))
            mav.send(message(tk, rec))  # the encoder writes the packet to the file itself
    return path


def fine_grid(span_s: float) -> np.ndarray:
    """The grid every programme is built on [s from the first sample]."""
    return np.arange(0.0, span_s, 1.0 / FINE_HZ)


# ---- the four flights of the tests -------------------------------------------------------------


@dataclass(frozen=True)
class ForeignFlight:
    name: str
    span_s: float
    de_dev: np.ndarray
    truth: tuple[Truth, ...]


def late_start() -> ForeignFlight:
    """(a) A 3-2-1-1 starting 1.5 s after the first sample, then quiet trim."""
    span = 12.0
    t = fine_grid(span)
    widths = [0.9, 0.6, 0.3, 0.3]
    de = pulses(t, 1.5, widths, [2.5 * DEG, -2.5 * DEG, 2.5 * DEG, -2.5 * DEG])
    return ForeignFlight("late_3211", span, de, (Truth(1.5, 1.5 + sum(widths), "3211"),))


def long_chirp() -> ForeignFlight:
    """(b) One 30 s linear chirp, 0.1 to 2 Hz, in a 35 s log."""
    span = 35.0
    t = fine_grid(span)
    return ForeignFlight("long_chirp", span, linear_chirp(t, 2.0, 30.0, 0.1, 2.0, 3.0 * DEG),
                         (Truth(2.0, 32.0, "chirp"),))


def long_multisine() -> ForeignFlight:
    """(c) A 20 s Schroeder multisine (two 10 s periods, 0.2-2 Hz) in a 25 s log."""
    span = 25.0
    t = fine_grid(span)
    return ForeignFlight("long_multisine", span, schroeder(t, 2.0, 10.0, 2, np.arange(2, 21), 3.0 * DEG),
                         (Truth(2.0, 22.0, "multisine"),))


def back_to_back() -> ForeignFlight:
    """(d) A doublet, a 3-2-1-1 and a doublet with 0.6 s and 0.9 s of trim between them."""
    span = 16.0
    t = fine_grid(span)
    parts = [(2.5, [0.5, 0.5], "doublet", 3.0), (3.5 + 0.6, [0.9, 0.6, 0.3, 0.3], "3211", 2.5),
             (6.2 + 0.9, [0.4, 0.4], "doublet", 3.5)]
    de = np.zeros_like(t)
    truth = []
    for t0, widths, kind, amp in parts:
        de += pulses(t, t0, widths, [amp * DEG * (-1) ** i for i in range(len(widths))])
        truth.append(Truth(t0, t0 + sum(widths), kind))
    return ForeignFlight("back_to_back", span, de, tuple(truth))


FLIGHTS = {f.name: f for f in (late_start(), long_chirp(), long_multisine(), back_to_back())}


# ---- a JSON MCAP written by the mcap library's own writer ----------------------------------------

#: The topic map (TOML) for ``write_json_mcap``'s topics.
JSON_MCAP_TOPIC_MAP = ('[q]\ntopic = "/imu"\nfield = "q"\n[alpha]\ntopic = "/vane"\nfield = "aoa"\n'
                       '[de]\ntopic = "/servo"\nfield = "de"\n[airspeed]\ntopic = "/air"\nfield = "v"\n')


def write_json_mcap(path: Path, span_s: float, de_dev: np.ndarray, *, seed: int, start_ns: int) -> Path:
    """A JSON MCAP of ``span_s`` seconds flying ``de_dev`` (on ``fine_grid``), written by ``mcap.writer``.

    Topics (no ``timestamp`` in the payload, so the recording time ``log_time`` [ns] is the clock,
    starting at ``start_ns``): ``/imu`` q 50 Hz, ``/vane`` aoa 20 Hz, ``/servo`` de [rad] 50 Hz,
    ``/air`` v 10 Hz, each with its own phase; ``JSON_MCAP_TOPIC_MAP`` maps them.
    """
    import json

    from mcap.writer import Writer

    rng = np.random.default_rng(seed)
    aircraft = Aircraft.preset(AIRCRAFT)
    t = fine_grid(span_s)
    resp = time_response(aircraft, full_parameters(aircraft, "unsteady"), de_dev, 1.0 / FINE_HZ)
    streams = {"/imu": (50.0, 0.004, "q", resp.q, 0.15 * DEG), "/vane": (20.0, 0.013, "aoa", TRIM_ALPHA + resp.alpha,
                                                                         0.1 * DEG),
               "/servo": (50.0, 0.009, "de", TRIM_DE + de_dev, 0.0),
               "/air": (10.0, 0.02, "v", np.full(t.size, aircraft.flight.airspeed), 0.1)}
    records = []
    for topic, (hz, phase, field, x, sigma) in streams.items():
        ts, v = _sample(t, x, hz, span_s, phase)
        v = v + rng.normal(0, sigma, ts.size) if sigma else v
        records += [(int(round(tk * 1e9)), topic, field, float(vk)) for tk, vk in zip(ts, v)]
    records.sort(key=lambda r: r[0])
    with path.open("wb") as fh:
        writer = Writer(fh)
        writer.start()
        schema = writer.register_schema(name="sample", encoding="jsonschema", data=b"{}")
        ids = {topic: writer.register_channel(topic=topic, message_encoding="json", schema_id=schema)
               for topic in streams}
        for ns, topic, field, value in records:
            writer.add_message(ids[topic], log_time=start_ns + ns, publish_time=start_ns + ns,
                               data=json.dumps({field: value}).encode())
        writer.finish()
    return path

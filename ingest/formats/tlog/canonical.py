"""Canonical channels from a tlog ``FlightLog``."""

from __future__ import annotations

from collections.abc import Collection
from typing import Final

import numpy as np
import numpy.typing as npt

from ... import ardupilot as ap
from ...atmosphere import KELVIN
from ...channels import RAD_PER_DEG, REQUIRED
from ...derived import quaternion_from_euler
from ...elevator import ElevatorSetup
from ...flightlog import Channel, FlightLog
from .clock import PLACED

_SOURCES: Final = {
    "q": (ap.Source(name="q", topic="HIGHRES_IMU", column="ygyro", unit="rad/s"),
          ap.Source(name="q", topic="ATTITUDE", column="pitchspeed", unit="rad/s",
                    note="(fallback: no HIGHRES_IMU; the AHRS body rate)")),
    "theta": (ap.Source(name="theta", topic="ATTITUDE", column="pitch", unit="rad"),),
    "phi": (ap.Source(name="phi", topic="ATTITUDE", column="roll", unit="rad"),),
    "alpha": (ap.Source(name="alpha", topic="AOA_SSA", column="AOA", scale=RAD_PER_DEG, unit="rad", estimated=True,
                        note="(autopilot estimate from EKF velocity and wind)"),),
    "altitude": (ap.Source(name="altitude", topic="VFR_HUD", column="alt", unit="m",
                           note=f"(above mean sea level; {PLACED})"),),
    "nz": (ap.Source(name="nz", topic="HIGHRES_IMU", column="zacc", unit="m/s^2"),
           *(ap.Source(name="nz", topic=imu, column="zacc", scale=ap.MILLI_G, unit="m/s^2",
                       note="[mG] (ArduPilot's accel * 1000 / 9.80665)")
             for imu in ("RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3"))),
}


_LOOKED_FOR: Final = {
    "alpha": "AOA_SSA.AOA, or alpha derived from ATTITUDE roll/pitch/yaw with LOCAL_POSITION_NED (else "
             "GLOBAL_POSITION_INT) vx/vy/vz and the WIND estimate",
}


def _velocity(log: FlightLog) -> ap.Stamped | None:
    """NED ground velocity [m/s]: LOCAL_POSITION_NED (float m/s), else GLOBAL_POSITION_INT (int16 cm/s)."""
    for name, scale, unit in (("LOCAL_POSITION_NED", 1.0, "m/s"), ("GLOBAL_POSITION_INT", 0.01, "cm/s")):
        topic = log.topics.get(name)
        if topic is not None and {"vx", "vy", "vz"} <= set(topic.columns):
            v = np.stack([np.asarray(topic.columns[k], dtype=float) * scale for k in ("vx", "vy", "vz")], -1)
            return ap.Stamped(time_s=topic.time_s, values=v, source=f"{name}.vx/vy/vz [{unit}]")
    return None


def _alpha_derived(log: FlightLog) -> Channel | None:
    """Alpha from ATTITUDE, the ground velocity and WIND (``ardupilot.derived_alpha``)."""
    att, velocity = log.topics.get("ATTITUDE"), _velocity(log)
    if att is None or velocity is None or not {"roll", "pitch", "yaw"} <= set(att.columns):
        return None
    q = quaternion_from_euler(*(np.asarray(att.columns[k], dtype=float) for k in ("roll", "pitch", "yaw")))
    attitude = ap.Stamped(time_s=att.time_s, values=q, source="ATTITUDE.roll/pitch/yaw")
    w = log.topics.get("WIND")
    wind = None
    if w is not None and {"direction", "speed"} <= set(w.columns):
        wind = ap.Stamped(time_s=w.time_s, values=ap.wind_from_direction(
            w.columns["direction"], w.columns["speed"], w.columns.get("speed_z")),
            source=f"WIND.direction/speed/speed_z (from-direction; {PLACED})")
    return ap.derived_alpha(velocity, attitude, wind)


def _pressure(log: FlightLog) -> tuple[npt.NDArray, npt.NDArray, npt.NDArray, str] | None:
    sp = log.topics.get("SCALED_PRESSURE")
    if sp is None:
        return None
    p = np.asarray(sp.columns["press_abs"], float) * 100.0  # hPa -> Pa
    temp = np.asarray(sp.columns["temperature"], float) / 100.0 + KELVIN  # cdegC -> K
    return sp.time_s, p, temp, "SCALED_PRESSURE.press_abs and SCALED_PRESSURE.temperature"


def _elevator(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    servo = ap.elevator_servo(log, elevator)
    column = f"servo{servo.channel}_raw"
    sor = log.topics.get("SERVO_OUTPUT_RAW")
    if sor is None or column not in sor.columns:
        return None
    return ap.de_channel(sor.time_s, sor.columns[column], servo, f"SERVO_OUTPUT_RAW.{column}")


def canonical(log: FlightLog, elevator: ElevatorSetup, *, required: Collection[str] = REQUIRED) -> dict[str, Channel]:
    """Canonical channels in SI, with provenance, from a tlog ``FlightLog``.

    Parameters
    ----------
    log : FlightLog
        From ``read`` or ``read_reference``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator; the log only knows PWM.
    required : collection of str
        Channels that must resolve (default ``alpha, q, de``).

    Returns
    -------
    dict of str to Channel
        ``q`` (HIGHRES_IMU.ygyro, else ATTITUDE.pitchspeed), ``theta``/``phi`` (ATTITUDE),
        ``alpha`` (AOA_SSA.AOA, estimated; without it derived from ATTITUDE,
        LOCAL_POSITION_NED or GLOBAL_POSITION_INT and WIND, estimated), ``de`` (SERVO_OUTPUT_RAW.servo<n>_raw of the
        SERVOn_FUNCTION=19 output through the SERVOn_* PARAM_VALUEs), ``altitude``
        (VFR_HUD.alt), ``rho`` (SCALED_PRESSURE, else ISA, estimated), ``airspeed``
        (VFR_HUD.airspeed, an EAS, made true with rho), ``nz`` (HIGHRES_IMU.zacc [m/s^2], else
        RAW_IMU, SCALED_IMU, SCALED_IMU2, SCALED_IMU3 .zacc [mG]; body FRD specific force, -9.81
        m/s^2 in level flight), each when the log has it.

    Raises
    ------
    MissingChannel
        When a required channel (``alpha``, ``q``, ``de``) cannot be resolved (also when no servo output is
        the elevator); the message lists what the log holds.
    """
    out = ap.resolve(log, _SOURCES)
    rho = ap.rho_channel(_pressure(log), out.get("altitude"))
    hud = log.topics.get("VFR_HUD")
    extra = {"rho": rho, "de": _elevator(log, elevator), "airspeed": None if hud is None else ap.tas_channel(
        hud.time_s, np.asarray(hud.columns["airspeed"], float), rho, f"VFR_HUD.airspeed ({PLACED})"),
        "alpha": out.get("alpha") or _alpha_derived(log)}
    out.update({k: v for k, v in extra.items() if v is not None})
    ap.require(log, out, tuple(required), _LOOKED_FOR)
    return out


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-ID runs: telemetry carries no SIDS/SIDD, so always ``[]``."""
    return []

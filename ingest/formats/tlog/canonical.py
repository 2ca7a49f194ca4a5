"""Canonical channels from a tlog ``FlightLog``."""

from __future__ import annotations

from collections.abc import Collection
from typing import Final

import numpy as np
import numpy.typing as npt

from ... import ardupilot as ap
from ...atmosphere import KELVIN
from ...channels import DEG, REQUIRED
from ...elevator import ElevatorSetup
from ...flightlog import Channel, FlightLog

_SOURCES: Final = {
    "q": (ap.Source(name="q", topic="HIGHRES_IMU", column="ygyro", unit="rad/s"),
          ap.Source(name="q", topic="ATTITUDE", column="pitchspeed", unit="rad/s",
                    note="(fallback: no HIGHRES_IMU; the AHRS body rate)")),
    "theta": (ap.Source(name="theta", topic="ATTITUDE", column="pitch", unit="rad"),),
    "phi": (ap.Source(name="phi", topic="ATTITUDE", column="roll", unit="rad"),),
    "alpha": (ap.Source(name="alpha", topic="AOA_SSA", column="AOA", scale=DEG, unit="rad", estimated=True,
                        note="(autopilot estimate from EKF velocity and wind)"),),
    "altitude": (ap.Source(name="altitude", topic="VFR_HUD", column="alt", unit="m",
                           note="(above mean sea level; time from receive time)"),),
    "nz": (ap.Source(name="nz", topic="HIGHRES_IMU", column="zacc", unit="m/s^2"),),
}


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
        ``alpha`` (AOA_SSA.AOA, estimated), ``de`` (SERVO_OUTPUT_RAW.servo<n>_raw of the
        SERVOn_FUNCTION=19 output through the SERVOn_* PARAM_VALUEs), ``altitude``
        (VFR_HUD.alt), ``rho`` (SCALED_PRESSURE, else ISA, estimated), ``airspeed``
        (VFR_HUD.airspeed, an EAS, made true with rho), ``nz`` (HIGHRES_IMU.zacc), each when
        the log has it.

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
        hud.time_s, np.asarray(hud.columns["airspeed"], float), rho, "VFR_HUD.airspeed")}
    out.update({k: v for k, v in extra.items() if v is not None})
    ap.require(log, out, tuple(required))
    return out


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-ID runs: telemetry carries no SIDS/SIDD, so always ``[]``."""
    return []

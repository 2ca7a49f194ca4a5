"""Canonical channels from an MCAP ``FlightLog``: the user's topic map, then PX4's table
(``ingest.px4``), then MAVROS."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np

from ...ardupilot import ELEVATOR_FUNCTION
from ...channels import CANONICAL, REQUIRED
from ...elevator import ElevatorSetup, ServoSetup
from ...flightlog import Channel, FlightLog
from ...px4 import PX4_FINDERS, Finder, euler_from_quaternion, resolve
from .topics import MAVROS_IMU, MAVROS_RC_OUT, FieldMap, parse_mapping, topic_key


def _mapped(name: str, fm: FieldMap) -> Finder:
    def find(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
        t = log.topics.get(topic_key(fm.topic))
        if t is None or fm.field not in t.columns:
            return None
        return Channel(name=name, time_s=t.time_s, values=fm.apply(t.columns[fm.field]),
                       unit=CANONICAL[name][0], source=f"{fm.describe()} (user mapping)")
    return find


def _mavros_flu(name: str, field: str, unit: str) -> Finder:
    """A body-axis channel of MAVROS's imu/data, published in FLU (y left, z up): the canonical FRD
    value is its negative (nose-up pitch rate is -y; the specific force in level flight, -9.81 m/s^2
    FRD, reads +9.81 as z)."""
    def find(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
        t = log.topics.get(MAVROS_IMU)
        if t is None or field not in t.columns:
            return None
        return Channel(name=name, time_s=t.time_s, values=-np.asarray(t.columns[field], float), unit=unit,
                       source=f"{MAVROS_IMU} {field} (FLU; {name} = -{field[-1]})")
    return find


def _mavros_attitude(log: FlightLog, which: Literal["phi", "theta"]) -> Channel | None:
    t = log.topics.get(MAVROS_IMU)
    names = [f"orientation.{c}" for c in "wxyz"]
    if t is None or not all(n in t.columns for n in names):
        return None
    roll, pitch = euler_from_quaternion(*(np.asarray(t.columns[n], float) for n in names))
    # FLU body in ENU: roll keeps its sign, a nose-up attitude is a negative FLU pitch
    values, what = (roll, "roll") if which == "phi" else (-pitch, "-pitch")
    return Channel(name=which, time_s=t.time_s, values=values, unit="rad",
                   source=f"{MAVROS_IMU} orientation (ENU/FLU quaternion -> {what})")


def _mavros_de(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    t = log.topics.get(MAVROS_RC_OUT)
    n = next((i for i in range(1, 33) if log.params.get(f"SERVO{i}_FUNCTION") == ELEVATOR_FUNCTION), None)
    if t is None or n is None or f"channels[{n - 1}]" not in t.columns:
        return None
    p = log.params
    servo = ServoSetup(channel=n, pwm_min=int(p.get(f"SERVO{n}_MIN", 1100)),
                       pwm_trim=int(p.get(f"SERVO{n}_TRIM", 1500)), pwm_max=int(p.get(f"SERVO{n}_MAX", 1900)),
                       reversed=bool(p.get(f"SERVO{n}_REVERSED", 0)), elevator=elevator)
    de = servo.de_from_command(servo.command_from_pwm(np.asarray(t.columns[f"channels[{n - 1}]"], float)))
    return Channel(name="de", time_s=t.time_s, values=de, unit="rad",
                   source=f"{MAVROS_RC_OUT} channels[{n - 1}] (SERVO{n}_FUNCTION=19, PWM -> command -> deflection)")


_MAVROS_FINDERS: Final[Mapping[str, tuple[Finder, ...]]] = MappingProxyType({
    "q": (_mavros_flu("q", "angular_velocity.y", "rad/s"),),
    "theta": (lambda log, e: _mavros_attitude(log, "theta"),),
    "phi": (lambda log, e: _mavros_attitude(log, "phi"),),
    "de": (_mavros_de,),
    "nz": (_mavros_flu("nz", "linear_acceleration.z", "m/s^2"),),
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
        ``ingest.px4``; MAVROS: ArduPilot's PWM map, ``de = sign * command * throw``).
    mapping : mapping, optional
        User mapping ``{canonical: {"topic", "field", "scale", "offset"}}``
        (``value = (field - offset) * scale``), tried first.
    required : collection of str
        Channels that must resolve (default ``alpha, q, de``).

    Returns
    -------
    dict of str to Channel
        From the user mapping, else the PX4-bridge topics (PX4's table), else MAVROS.

    Raises
    ------
    MissingChannel
        A required channel has no source; the message lists the log's topics.
    """
    fmap = parse_mapping(mapping)
    finders = {name: tuple([_mapped(name, fmap[name])] if name in fmap else [])
               + PX4_FINDERS.get(name, ()) + _MAVROS_FINDERS.get(name, ()) for name in CANONICAL}
    return resolve(log, elevator, {k: v for k, v in finders.items() if v}, required)


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification windows marked in the log [s]; MCAP logs carry none."""
    return []

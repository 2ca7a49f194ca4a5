"""PX4's conventions, shared by its two log formats (ULog ``.ulg``, MCAP from the ROS 2 bridge).

The bridge publishes the same uORB topics ULog records (``ingest.ros2_msgs`` holds their
``.msg`` definitions), so both formats resolve canonical channels through one table,
``PX4_FINDERS``, over topics keyed by the bare uORB name with columns flattened as pyulog
names them (``xyz[1]``, ``q[0]``, ``control[2]``).

Sign of the elevator. PX4 normalises horizontal control surfaces so that a positive
``actuator_servos.control[i]`` moves the trailing edge **up**, the opposite of the
aerodynamic convention. With ``ElevatorSetup(throw_rad, sign)``::

    de = -sign * control[i] * throw_rad          (reader, ``canonical``)
    control[i] = -ServoSetup.command_from_de(de) (writer) = -sign * de / throw_rad

so ``sign = +1`` is a surface rigged the PX4 way and ``sign = -1`` one whose positive
output moves the trailing edge down. ``i`` is the control surface whose
``CA_SV_CS{i}_TYPE == 3`` (elevator); ``CA_SV_CS{i}_TRIM`` is already contained in the
output and is not added again.

Without a vane (``airflow_aoa``), alpha is derived from the estimator's velocity, the
attitude and the wind estimate (``ingest.derived``), and flagged as estimated.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from types import MappingProxyType
from typing import Final, Literal

import numpy as np

from .atmosphere import KELVIN, density, isa_density
from .channels import unit_of
from .derived import alpha_from_velocity, interpolate_quaternions
from .elevator import ElevatorSetup
from .errors import MissingChannel
from .flightlog import Channel, FlightLog

#: The topics canonical channels come from; readers load only these by default.
WANTED: Final = (
    "vehicle_angular_velocity", "vehicle_attitude", "airspeed_validated", "airflow_aoa",
    "actuator_servos", "vehicle_air_data", "vehicle_odometry", "sensor_combined",
    "vehicle_local_position", "wind", "vehicle_acceleration",
)

ELEVATOR_TYPE: Final = 3  # CA_SV_CS{i}_TYPE of an elevator


def euler_from_quaternion(w: np.ndarray, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch [rad] of a Hamilton quaternion (w, x, y, z), ZYX Euler angles."""
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    return phi, theta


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


def _nz(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    """Body-z specific force [m/s^2]: FRD, gravity included (-9.81 in level flight), as canonical ``nz``."""
    return _first_column("nz", log, [("sensor_combined", "accelerometer_m_s2[2]"), ("vehicle_acceleration", "xyz[2]")])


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
            rho = density(p[1], temp[1] + KELVIN)
            return _channel("rho", (p[0], rho), f"vehicle_air_data.baro_pressure_pa / (R * {temp_field})")
    alt = _altitude(log, elevator)
    if alt is None:
        return None
    return Channel(name="rho", time_s=alt.time_s, values=isa_density(alt.values), unit="kg/m^3",
                   source=f"ISA density at {alt.source}", estimated=True)


#: canonical name -> finders tried in order (shared with the mcap adapter for PX4-bridge logs)
PX4_FINDERS: Final[Mapping[str, tuple[Finder, ...]]] = MappingProxyType({
    "alpha": (_alpha, _alpha_derived),
    "q": (_q,),
    "de": (_de,),
    "theta": (lambda log, e: _attitude(log, "theta"),),
    "phi": (lambda log, e: _attitude(log, "phi"),),
    "airspeed": (_airspeed,),
    "altitude": (_altitude,),
    "rho": (_rho,),
    "nz": (_nz,),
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
            raise MissingChannel(log.source, name, log.topics, LOOKED_FOR.get(name, lambda log: None)(log))
    return found


#: MAV_TYPE values of vehicles without an elevator (MAVLink's MAV_TYPE enum).
ROTORCRAFT: Final = MappingProxyType({2: "quadrotor", 3: "coaxial helicopter", 4: "helicopter", 13: "hexarotor",
                                      14: "octorotor", 15: "tricopter"})


def _de_looked_for(log: FlightLog) -> str:
    """Where PX4's elevator would be, and why this log has none (firmware, vehicle)."""
    text = f"actuator_servos.control[i] of the surface with CA_SV_CS{{i}}_TYPE={ELEVATOR_TYPE} (elevator)"
    if not any(k.startswith("CA_SV_CS") for k in log.params):
        # Before PX4 1.14 the mixer file maps actuator_controls to outputs, and the log does not hold it.
        text += ("; this log has no CA_SV_CS*_TYPE parameter (PX4 before 1.14, or no servos): its mixer file, "
                 "which maps actuator_controls to actuator_outputs, is not in the log, so no output can be "
                 "named the elevator")
    mav = log.params.get("MAV_TYPE")
    if mav is not None and int(mav) in ROTORCRAFT:
        text += f"; MAV_TYPE={int(mav)} is a {ROTORCRAFT[int(mav)]}, which has no elevator"
    return text


#: canonical name -> what the finders look for, said when none finds it
LOOKED_FOR: Final[Mapping[str, Callable[[FlightLog], str | None]]] = MappingProxyType({"de": _de_looked_for})

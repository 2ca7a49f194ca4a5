"""ArduPilot's conventions, shared by its two log formats (DataFlash ``.bin``, MAVLink ``.tlog``).

Both formats come from the same autopilot, so they share its parameters (``SERVOn_*``,
``SID_*``), its flight-mode numbers, its servo mapping and its air-data conventions. This
module holds those facts and the canonical-channel helpers built on them; the writers in
``indicial.synth`` use the same facts the other way round. It imports no pymavlink at module
level; ``import_mavutil`` loads it, lazily, the one right way.

Air-data conventions (``ingest.atmosphere`` holds the numbers):

* ArduPilot's airspeed (``ARSP.Airspeed``, ``VFR_HUD.airspeed``) is the equivalent
  airspeed (EAS); true airspeed is ``EAS * sqrt(RHO_SL / rho)`` (ArduPilot's ``EAS2TAS``).
* Density from a static pressure and temperature is the ideal-gas law
  ``rho = p / (R_AIR * T)``; without them it is the ISA troposphere at the altitude.

Alpha without an AOA stream (``derived_alpha``): from the estimator's attitude, its NED
ground velocity and its wind estimate, as ArduPilot computes AOA itself
(``AP_AHRS::update_AOA_SSA``: the air-relative velocity ``v_NED - wind`` in body axes).
ArduPilot's wind vector is where the air moves TO (``XKF2.VWN``: "moving-to-North
component"); MAVLink's ``WIND.direction`` is where it comes FROM, sent as
``degrees(atan2(-wind.y, -wind.x))`` (``GCS_MAVLINK_Plane::send_wind``), so
``wind_N = -speed cos(direction)``, ``wind_E = -speed sin(direction)``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from types import ModuleType
from typing import Final

import numpy as np
import numpy.typing as npt

from .atmosphere import RHO_SL, density, isa_density
from .derived import alpha_from_velocity, interpolate_quaternions
from .elevator import ElevatorSetup, ServoSetup
from .errors import IngestError, MissingChannel
from .flightlog import Channel, FlightLog, Topic

ELEVATOR_FUNCTION: Final = 19  # ArduPilot SERVOn_FUNCTION for the elevator
#: [m/s^2] ArduPilot's GRAVITY_MSS. The accelerometers' specific force is body FRD, so level flight
#: reads z = -GRAVITY_MSS (the canonical ``nz``, down positive, is that value as it is): IMU.AccZ and
#: HIGHRES_IMU.zacc in m/s^2, RAW_IMU / SCALED_IMU(2,3).zacc in mG (``accel * 1000 / GRAVITY_MSS``,
#: ``GCS_MAVLINK::send_raw_imu`` / ``send_scaled_imu``), so ``MILLI_G`` converts them.
GRAVITY_MSS: Final = 9.80665
MILLI_G: Final = GRAVITY_MSS / 1000.0
N_SERVOS: Final = 14  # servo outputs the writers describe (RCOU logs C1..C14)

#: ArduPlane flight-mode numbers (ArduPlane/mode.h ``Mode::Number``; pymavlink's names).
PLANE_MODES: Final = {
    "MANUAL": 0, "CIRCLE": 1, "STABILIZE": 2, "TRAINING": 3, "ACRO": 4, "FBWA": 5,
    "FBWB": 6, "CRUISE": 7, "AUTOTUNE": 8, "AUTO": 10, "RTL": 11, "LOITER": 12,
    "TAKEOFF": 13, "AVOID_ADSB": 14, "GUIDED": 15, "INITIALISING": 16, "QSTABILIZE": 17, "QHOVER": 18,
    "QLOITER": 19, "QLAND": 20, "QRTL": 21, "QAUTOTUNE": 22, "QACRO": 23, "THERMAL": 24,
    "LOITERALTQLAND": 25, "AUTOLAND": 26,
}  # fmt: skip

#: Flight-mode names that are not ArduPlane modes. ArduPlane runs system identification
#: as an auxiliary function inside the current mode, so "SYSTEMID" changes no mode.
NOT_A_MODE: Final = frozenset({"SYSTEMID"})

#: ArduPlane's default output functions (aileron, elevator, throttle, rudder).
DEFAULT_FUNCTIONS: Final = {1: 4, 2: ELEVATOR_FUNCTION, 3: 70, 4: 21}


def import_mavutil() -> ModuleType:
    """pymavlink's ``mavutil`` with the MAVLink 2 dialect selected.

    ``mavutil`` picks its dialect from ``MAVLINK20`` when it is first imported (and
    ``DFReader`` imports it too); without it, logs that start with a MAVLink 1 packet
    decode ``AOA_SSA`` as ``UNKNOWN_11020``. If someone imported it earlier without the
    variable, the dialect is re-selected once here.
    """
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    if getattr(mavutil.mavlink, "WIRE_PROTOCOL_VERSION", "2.0") != "2.0":
        mavutil.set_dialect(mavutil.current_dialect)
    return mavutil


# --- canonical channels -------------------------------------------------------------


class NoElevatorServo(MissingChannel):
    """No servo output has SERVOn_FUNCTION == 19 (elevator); lists the functions found."""

    def __init__(self, path: str, functions: Mapping[int, int]) -> None:
        listed = ", ".join(f"SERVO{n}_FUNCTION={f}" for n, f in sorted(functions.items())) or "no SERVOn_FUNCTION"
        IngestError.__init__(
            self, path, f"no source for channel 'de': no servo has SERVOn_FUNCTION={ELEVATOR_FUNCTION} "
            f"(elevator; elevons 77/78 and V-tail 79/80 are not resolved); the log has {listed}")
        self.channel = "de"
        self.available = [f"SERVO{n}_FUNCTION={f}" for n, f in sorted(functions.items())]


def elevator_servo(log: FlightLog, elevator: ElevatorSetup) -> ServoSetup:
    """The elevator servo from the log's own SERVOn_* parameters."""
    functions = {int(k[5:-9]): int(v) for k, v in log.params.items()
                 if k.startswith("SERVO") and k.endswith("_FUNCTION") and k[5:-9].isdigit()}
    channels = sorted(n for n, f in functions.items() if f == ELEVATOR_FUNCTION)
    if not channels:
        raise NoElevatorServo(log.source, functions)
    n = channels[0]
    try:
        return ServoSetup(channel=n, pwm_min=int(log.params.get(f"SERVO{n}_MIN", 1100)),
                          pwm_trim=int(log.params.get(f"SERVO{n}_TRIM", 1500)),
                          pwm_max=int(log.params.get(f"SERVO{n}_MAX", 1900)),
                          reversed=bool(log.params.get(f"SERVO{n}_REVERSED", 0)), elevator=elevator)
    except ValueError as err:
        raise IngestError(log.source, f"SERVO{n}_* parameters are unusable: {err}") from None


def de_channel(time_s: npt.NDArray, pwm: npt.NDArray, servo: ServoSetup, source: str) -> Channel:
    """Elevator deflection [rad] from servo PWM [us], dropping samples with no output (0 us)."""
    live = np.asarray(pwm) > 0
    de = servo.de_from_command(servo.command_from_pwm(np.asarray(pwm, dtype=float)[live]))
    where = (f"{source} [us] via SERVO{servo.channel}_MIN/TRIM/MAX={servo.pwm_min}/{servo.pwm_trim}/"
             f"{servo.pwm_max}, REVERSED={int(servo.reversed)}, throw {np.rad2deg(servo.elevator.throw_rad):.3g} deg, "
             f"sign {servo.elevator.sign:+d}")
    return Channel(name="de", time_s=np.asarray(time_s)[live], values=de, unit="rad", source=where)


def first_instance(log: FlightLog, base: str) -> tuple[str, Topic] | None:
    """The topic ``base`` or, for multi-instance messages, its lowest instance ``base[i]``."""
    if base in log.topics:
        return base, log.topics[base]
    instances = sorted((k for k in log.topics if k.startswith(base + "[") and k.endswith("]")),
                       key=lambda k: int(k[len(base) + 1:-1]) if k[len(base) + 1:-1].lstrip("-").isdigit() else 1 << 30)
    return (instances[0], log.topics[instances[0]]) if instances else None


def field(log: FlightLog, base: str, column: str) -> tuple[str, Topic] | None:
    """``(name, topic)`` for the first instance of ``base`` holding ``column``, else None."""
    found = first_instance(log, base)
    return found if found is not None and column in found[1].columns else None


def available_fields(log: FlightLog) -> list[str]:
    """Every ``topic.column`` in the log, for MissingChannel messages."""
    return [f"{name}.{col}" for name, topic in log.topics.items() for col in topic.columns]


def rho_channel(pressure: tuple[npt.NDArray, npt.NDArray, npt.NDArray, str] | None,
                altitude: Channel | None) -> Channel | None:
    """Density from ``(time_s, p [Pa], T [K], source)``, else ISA at the altitude, else None."""
    if pressure is not None:
        t, p, temp, source = pressure
        return Channel(name="rho", time_s=t, values=density(p, temp), unit="kg/m^3",
                       source=f"p/(R T) from {source}")
    if altitude is not None:
        return Channel(name="rho", time_s=altitude.time_s, values=isa_density(altitude.values), unit="kg/m^3",
                       source=f"ISA troposphere at {altitude.source}", estimated=True)
    return None


def tas_channel(time_s: npt.NDArray, eas: npt.NDArray, rho: Channel | None, source: str) -> Channel:
    """True airspeed [m/s] from ArduPilot's equivalent airspeed and the density channel."""
    if rho is None:
        return Channel(name="airspeed", time_s=time_s, values=eas, unit="m/s",
                       source=f"{source} (EAS; no density to convert to TAS)", estimated=True)
    r = np.interp(time_s, rho.time_s, rho.values)
    return Channel(name="airspeed", time_s=time_s, values=np.asarray(eas) * np.sqrt(RHO_SL / r), unit="m/s",
                   source=f"{source} (EAS) x sqrt({RHO_SL}/rho)" + (" with ISA rho" if rho.estimated else ""),
                   estimated=rho.estimated)


class NoSource(MissingChannel):
    """A canonical channel has none of the sources the adapter looks for; says which it tried."""

    def __init__(self, path: str, channel: str, looked_for: str, available: list[str]) -> None:
        self.channel = channel
        self.available = sorted(available)
        shown = ", ".join(self.available[:40]) or "nothing"
        more = f" (+{len(self.available) - 40} more)" if len(self.available) > 40 else ""
        IngestError.__init__(self, path, f"no source for channel {channel!r} (looked for {looked_for}); "
                             f"the log contains: {shown}{more}")


def require(log: FlightLog, channels: Mapping[str, Channel], names: tuple[str, ...],
            looked_for: Mapping[str, str] | None = None) -> None:
    """Raise MissingChannel for the first of ``names`` that was not resolved (NoSource when
    ``looked_for`` says where the adapter looked for it)."""
    for name in names:
        if name not in channels:
            if looked_for and name in looked_for:
                raise NoSource(log.source, name, looked_for[name], available_fields(log))
            raise MissingChannel(log.source, name, available_fields(log))


def wind_from_direction(direction_deg: npt.ArrayLike, speed: npt.ArrayLike,
                        speed_z: npt.ArrayLike | None = None) -> np.ndarray:
    """MAVLink ``WIND`` (direction the wind comes FROM [deg], speed [m/s], speed_z [m/s]) as the
    NED vector the air moves along (n, 3) [m/s].

    ArduPilot sends ``speed = |wind|`` (the 3-D length) and ``speed_z = wind.z`` (down
    positive); the horizontal part is what remains of the speed beside the vertical one.
    """
    d = np.deg2rad(np.asarray(direction_deg, dtype=float))
    s = np.asarray(speed, dtype=float)
    z = np.zeros_like(s) if speed_z is None else np.asarray(speed_z, dtype=float)
    h = np.sqrt(np.maximum(s * s - z * z, 0.0))
    return np.stack([-h * np.cos(d), -h * np.sin(d), z], axis=-1)


@dataclass(frozen=True, kw_only=True)
class Stamped:
    """Samples of a vector (n, k) at times (n,) [s], with where they came from."""

    time_s: npt.NDArray
    values: npt.NDArray
    source: str


def derived_alpha(velocity: Stamped, attitude: Stamped, wind: Stamped | None) -> Channel | None:
    """Alpha [rad] at the velocity's samples from NED ground velocity, attitude quaternions
    (w, x, y, z) and the wind (NED, where the air moves to; None: calm air), flagged estimated.

    The attitude is interpolated to the velocity's times (not extrapolated: samples outside
    the attitude's span are dropped), the wind likewise but held at its ends (it is slow).
    """
    t, v = np.asarray(velocity.time_s, float), np.asarray(velocity.values, float)
    ta, qa = np.asarray(attitude.time_s, float), np.asarray(attitude.values, float)
    good = np.isfinite(ta) & np.all(np.isfinite(qa), axis=1)
    ta, qa = ta[good], qa[good]
    if ta.size < 2:
        return None
    order = np.argsort(ta, kind="stable")
    ta, qa = ta[order], qa[order]
    ok = np.isfinite(t) & np.all(np.isfinite(v), axis=1) & (t >= ta[0]) & (t <= ta[-1])
    t, v = t[ok], v[ok]
    if t.size < 2:
        return None
    same = ta.shape == t.shape and np.array_equal(ta, t)
    q = qa if same else interpolate_quaternions(ta, qa, t)
    wind_ned, wsrc = None, "no wind estimate: calm air assumed"
    if wind is not None:
        tw, wv = np.asarray(wind.time_s, float), np.asarray(wind.values, float)
        keep = np.isfinite(tw) & np.all(np.isfinite(wv), axis=1)
        if np.count_nonzero(keep):
            tw, wv = tw[keep], wv[keep]
            o = np.argsort(tw, kind="stable")
            wind_ned = np.stack([np.interp(t, tw[o], wv[o, i]) for i in range(3)], axis=-1)
            wsrc = f"wind from {wind.source}"
    steps = np.diff(t)
    steps = steps[steps > 0]
    rate = float(1.0 / np.median(steps)) if steps.size else 0.0
    return Channel(name="alpha", time_s=t, values=alpha_from_velocity(q, v, wind_ned), unit="rad", estimated=True,
                   source=f"derived at {rate:.3g} Hz from {velocity.source} and {attitude.source} ({wsrc}; "
                   "an estimate: vertical gusts not seen)")


@dataclass(frozen=True, kw_only=True)
class Source:
    """One way to get a canonical channel from a topic column: ``value = column * scale``."""

    name: str
    topic: str
    column: str
    scale: float = 1.0
    unit: str = ""
    note: str = ""
    estimated: bool = False

    def channel(self, log: FlightLog) -> Channel | None:
        """The channel from ``log``, or None when the topic or column is absent."""
        found = field(log, self.topic, self.column)
        if found is None:
            return None
        topic_name, topic = found
        values = np.asarray(topic.columns[self.column], dtype=float) * self.scale
        source = f"{topic_name}.{self.column}" + (f" {self.note}" if self.note else "")
        return Channel(name=self.name, time_s=topic.time_s, values=values, unit=self.unit, source=source,
                       estimated=self.estimated)


def resolve(log: FlightLog, table: Mapping[str, tuple[Source, ...]]) -> dict[str, Channel]:
    """The first available source for each canonical name in ``table``."""
    out: dict[str, Channel] = {}
    for name, sources in table.items():
        for src in sources:
            ch = src.channel(log)
            if ch is not None:
                out[name] = ch
                break
    return out

"""What the two ArduPilot adapters (DataFlash ``.bin`` and MAVLink ``.tlog``) share.

Both formats come from the same autopilot, so they share its parameters (``SERVOn_*``,
``SID_*``), its flight-mode numbers, its servo mapping and its air-data conventions. This
module holds those facts and the small numerical helpers built on them. It imports no
pymavlink at module level; ``import_mavutil`` loads it, lazily, the one right way.

Air-data conventions used by both writers and both readers:

* ArduPilot's airspeed (``ARSP.Airspeed``, ``VFR_HUD.airspeed``) is the equivalent
  airspeed (EAS); true airspeed is ``EAS * sqrt(RHO_SL / rho)`` (ArduPilot's ``EAS2TAS``).
* Density from a static pressure and temperature is the ideal-gas law
  ``rho = p / (R_AIR * T)``; without them it is the ISA troposphere at the altitude.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Final

import numpy as np
import numpy.typing as npt

from .errors import IngestError, MissingChannel
from .flightlog import Channel, FlightLog, LogIssue, Topic
from .truth import ElevatorSetup, ServoSetup, SimulatedFlight

R_AIR: Final = 287.05287  # specific gas constant of dry air, ISA [J/(kg K)]
RHO_SL: Final = 1.225  # ISA sea-level density, ArduPilot's SSL_AIR_DENSITY [kg/m^3]
T_SL: Final = 288.15  # ISA sea-level temperature [K]
P_SL: Final = 101325.0  # ISA sea-level pressure [Pa]
LAPSE: Final = 0.0065  # ISA troposphere lapse rate [K/m]
G0: Final = 9.80665  # standard gravity [m/s^2]
KELVIN: Final = 273.15  # [K] at 0 degC
ELEVATOR_FUNCTION: Final = 19  # ArduPilot SERVOn_FUNCTION for the elevator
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
_DEFAULT_FUNCTIONS: Final = {1: 4, 2: ELEVATOR_FUNCTION, 3: 70, 4: 21}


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


# --- the autopilot as the writers describe it ---------------------------------------


def check_boot_time(flight: SimulatedFlight) -> None:
    """The writers take the flight's ``t = 0`` as the vehicle's boot: no earlier samples."""
    if flight.time_s[0] < 0:
        raise ValueError(f"flight starts at {flight.time_s[0]=} s; the autopilot clock starts at 0 (boot)")


def plane_mode_changes(flight: SimulatedFlight) -> list[tuple[float, str, int]]:
    """The flight's mode changes as ArduPlane would make them: ``(time_s, name, number)``.

    Names in ``NOT_A_MODE`` keep the current mode, and a change to the mode already in
    force is no change (ArduPlane logs nothing then).
    """
    changes: list[tuple[float, str, int]] = []
    for t, name in flight.modes:
        key = name.upper()
        if key in NOT_A_MODE:
            continue
        if key not in PLANE_MODES:
            raise ValueError(f"mode {name!r} is not an ArduPlane mode; known: {', '.join(PLANE_MODES)}")
        if not changes or changes[-1][2] != PLANE_MODES[key]:
            changes.append((float(t), key, PLANE_MODES[key]))
    return changes


def servo_functions(channel: int) -> dict[int, int]:
    """SERVOn_FUNCTION for n = 1..N_SERVOS with the elevator on ``channel``."""
    if not 1 <= channel <= N_SERVOS:
        raise ValueError(f"elevator {channel=} must be in 1..{N_SERVOS}")
    functions = {n: _DEFAULT_FUNCTIONS.get(n, 0) for n in range(1, N_SERVOS + 1)}
    displaced = functions[channel]
    for n, f in functions.items():
        if f == ELEVATOR_FUNCTION:
            functions[n] = displaced  # the channel the elevator leaves takes its old job
    functions[channel] = ELEVATOR_FUNCTION
    return functions


def autopilot_params(flight: SimulatedFlight) -> dict[str, float]:
    """The parameters the writers log: SERVOn_*, SID_* and a few others (ArduPlane names)."""
    servo = flight.servo
    params: dict[str, float] = {}
    for n, function in servo_functions(servo.channel).items():
        own = n == servo.channel
        params[f"SERVO{n}_FUNCTION"] = function
        params[f"SERVO{n}_MIN"] = servo.pwm_min if own else 1100
        params[f"SERVO{n}_MAX"] = servo.pwm_max if own else 1900
        params[f"SERVO{n}_TRIM"] = servo.pwm_trim if own else 1500
        params[f"SERVO{n}_REVERSED"] = int(servo.reversed) if own else 0
    run = flight.sysid[0] if flight.sysid else None
    params["SID_AXIS"] = run.axis if run else 0
    if run:
        params.update(SID_MAGNITUDE=run.magnitude, SID_F_START_HZ=run.f_start_hz,
                      SID_F_STOP_HZ=run.f_stop_hz, SID_T_FADE_IN=run.fade_in_s,
                      SID_T_REC=run.t_stop_s - run.t_start_s, SID_T_FADE_OUT=run.fade_out_s)
    params.update(ARSPD_USE=1, ARSPD_RATIO=1.9936, SCALING_SPEED=15.0, SCHED_LOOP_RATE=50)
    return params


def airspeed_eas(flight: SimulatedFlight, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Equivalent airspeed [m/s] at times ``t`` [s], what ArduPilot logs as airspeed."""
    return flight.sample("airspeed", t) * np.sqrt(flight.sample("rho", t) / RHO_SL)


def elevator_pwm(flight: SimulatedFlight, t: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Elevator PWM [us] at ``t`` [s], truncated towards trim as ``SRV_Channel::pwm_from_angle`` does."""
    servo = flight.servo
    pwm = servo.pwm_from_command(servo.command_from_de(flight.sample("de", t)))
    return servo.pwm_trim + np.trunc(pwm - servo.pwm_trim).astype(np.int64)


def optional(flight: SimulatedFlight, name: str, t: npt.NDArray[np.float64],
             default: float = 0.0) -> npt.NDArray[np.float64]:
    """Channel ``name`` at ``t`` when the flight has it, else ``default``."""
    return flight.sample(name, t) if name in flight.channels else np.full(np.shape(t), default)


def specific_force(flight: SimulatedFlight, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Body-axis specific force (3, n) [m/s^2, FRD]: gravity only, ``nz`` replacing z if given."""
    theta, phi = flight.sample("theta", t), optional(flight, "phi", t)
    fx = G0 * np.sin(theta)
    fy = -G0 * np.cos(theta) * np.sin(phi)
    fz = flight.sample("nz", t) if "nz" in flight.channels else -G0 * np.cos(theta) * np.cos(phi)
    return np.vstack([fx, fy, fz])


def isa_temperature(altitude_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """ISA troposphere temperature [K] at a geopotential altitude [m] (clipped to 0..11 km)."""
    return T_SL - LAPSE * np.clip(np.asarray(altitude_m, dtype=float), 0.0, 11000.0)


def isa_density(altitude_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """ISA troposphere density [kg/m^3] at a geopotential altitude [m]."""
    t = isa_temperature(altitude_m)
    p = P_SL * (t / T_SL) ** (G0 / (R_AIR * LAPSE))
    return p / (R_AIR * t)


def unwrap_counter(raw: npt.ArrayLike, bits: int) -> npt.NDArray[np.int64]:
    """An unsigned ``bits``-wide counter with its wrap-arounds undone (a drop of more
    than half the range is taken as one wrap)."""
    r = np.asarray(raw, dtype=np.int64)
    if r.size < 2 or bits >= 63:  # a 64-bit clock does not wrap in a flight
        return r
    span = np.int64(1) << bits
    wraps = np.concatenate([[0], np.cumsum(np.diff(r) < -(span // 2))])
    return r + wraps * span


def follow_chain(starts: npt.NDArray[np.int64], ends: npt.NDArray[np.int64], size: int) -> npt.NDArray[np.int64] | None:
    """Indices of the records reached from byte 0 by following record lengths, all at once.

    ``starts`` (sorted) are the offsets where a record header could begin and ``ends`` where
    each such record would end. Successors are found by pointer doubling (a jump table per
    power of two), so the chain costs O(n log n) numpy work instead of a Python loop per
    record. Returns None unless the chain starts at 0 and ends exactly at ``size`` (a
    clean file); then it is exactly the chain a sequential walk would follow.
    """
    n = starts.size
    if n == 0 or starts[0] != 0:
        return None
    at = np.searchsorted(starts, ends)
    hit = (at < n) & (starts[np.minimum(at, n - 1)] == ends) & (ends > starts)
    jump = np.append(np.where(hit, at, n), n)  # n is the sink: the chain stops there
    reached = np.zeros(1, dtype=np.int64)
    while reached[-1] != n:  # reached holds the first 2**k steps, in order
        reached = np.concatenate([reached, jump[reached]])
        jump = jump[jump]
    chain = reached[:int(np.argmax(reached == n))]
    return chain if ends[chain[-1]] == size else None


def issues_summary(path: str, issues: Sequence[LogIssue]) -> str:
    """One line naming the file and its first few problems, for ``warnings.warn``."""
    shown = "; ".join(i.message + (f" at byte {i.offset}" if i.offset is not None else "") for i in issues[:3])
    return f"{path}: {shown}" + (f" (+{len(issues) - 3} more)" if len(issues) > 3 else "")


# --- reading back: canonical channels -----------------------------------------------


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
        return Channel(name="rho", time_s=t, values=np.asarray(p) / (R_AIR * np.asarray(temp)), unit="kg/m^3",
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


def require(log: FlightLog, channels: Mapping[str, Channel], names: tuple[str, ...]) -> None:
    """Raise MissingChannel for the first of ``names`` that was not resolved."""
    for name in names:
        if name not in channels:
            raise MissingChannel(log.source, name, available_fields(log))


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

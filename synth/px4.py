"""PX4 as the ULog and MCAP writers describe it: the uORB topics it publishes and its
parameters, sampled from a ``SimulatedFlight``.

Field layouts come from ``indicial.ingest.ros2_msgs`` (the ``.msg`` texts both formats are
generated from) and the conventions (elevator sign, ``CA_SV_CS{i}_TYPE``) from
``indicial.ingest.px4``, the same the readers resolve channels with.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from indicial.ingest.atmosphere import G0, KELVIN, RHO_SL, isa_temperature
from indicial.ingest.derived import rotate_to_body
from indicial.ingest.px4 import ELEVATOR_TYPE, WANTED
from indicial.ingest.ros2_msgs import px4_fields

from .truth import SimulatedFlight

#: .msg primitive -> numpy dtype of the packed little-endian ULog data
NP_TYPE: Final = MappingProxyType(
    {"bool": "u1", "char": "i1", "byte": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2",
     "uint16": "<u2", "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8",
     "float32": "<f4", "float64": "<f8"}
)

#: The gas constant [J/(kg K)] the PX4 writers have always logged ``baro_pressure_pa`` with,
#: rounded from the ISA's ``R_AIR`` (287.05287): kept so that the sample logs regenerate byte
#: for byte. Readers take the logged ``rho``; the pressure only backs it up (4.5e-7 apart).
_LOGGED_R_AIR: Final = 287.053
#: The topics the writers produce unless told otherwise.
DEFAULT_WRITE: Final = WANTED[:6]

#: topic -> (rate [Hz], timestamp jitter [s], jitter stream) of the simulated autopilot
_RATES: Final = MappingProxyType(
    {"vehicle_angular_velocity": (200.0, 2e-4, 1), "vehicle_attitude": (50.0, 1e-3, 2),
     "airspeed_validated": (20.0, 2e-3, 3), "airflow_aoa": (50.0, 1e-3, 4),
     "actuator_servos": (50.0, 1e-3, 5), "vehicle_air_data": (20.0, 2e-3, 6),
     "vehicle_odometry": (100.0, 1e-3, 7), "sensor_combined": (200.0, 2e-4, 8)}
)

_OTHER_SURFACES: Final = (1, 2, 4, 9, 10, 12)  # left/right aileron, rudder, flaps, custom


@dataclass(frozen=True, kw_only=True)
class PX4Samples:
    """One topic sampled from a flight: timestamps and field arrays in ``.msg`` order.

    Parameters
    ----------
    timestamp_us : (n,) uint64 array
        Vehicle time of each sample [us]; the values are the flight's at exactly this time.
    fields : mapping of str to (n,) or (n, k) arrays
        Every field of the topic's ``.msg`` definition, in the field's numpy type.
    """

    timestamp_us: npt.NDArray[np.uint64]
    fields: Mapping[str, npt.NDArray[Any]]


def _quaternion(phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Hamilton quaternion (w, x, y, z), FRD body to NED, for roll phi, pitch theta, yaw 0 [rad]."""
    cr, sr, cp, sp = np.cos(phi / 2), np.sin(phi / 2), np.cos(theta / 2), np.sin(theta / 2)
    return np.stack([cr * cp, sr * cp, cr * sp, -sr * sp], axis=-1)


def _body_rates(flight: SimulatedFlight, t: np.ndarray) -> np.ndarray:
    """(n, 3) body rates p, q, r [rad/s]; only q is simulated."""
    q = flight.sample("q", t)
    return np.stack([np.zeros_like(q), q, np.zeros_like(q)], axis=-1)


def _velocity_ned(flight: SimulatedFlight, t: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, 3) ground velocity in NED [m/s] in calm air: the body velocity (u, 0, w) rotated by q.

    The body velocity is the flight's inertial ``u``, ``w`` when it has them (so that gusts,
    which the vane sees, are not in it), else airspeed and alpha.
    """
    if "u" in flight.channels and "w" in flight.channels:
        u, w = flight.sample("u", t), flight.sample("w", t)
    else:
        v, a = flight.sample("airspeed", t), flight.sample("alpha", t)
        u, w = v * np.cos(a), v * np.sin(a)
    body = np.stack([u, np.zeros_like(u), w], axis=-1)
    # R v_b: the transpose of rotate_to_body, obtained by rotating with the conjugate quaternion.
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return rotate_to_body(conj, body)


def _phi(flight: SimulatedFlight, t: np.ndarray) -> np.ndarray:
    return flight.sample("phi", t) if "phi" in flight.channels else np.zeros_like(t)


def _topic_values(topic: str, flight: SimulatedFlight, t: np.ndarray) -> dict[str, np.ndarray]:
    """The simulated fields of ``topic`` at times ``t`` [s]; unlisted fields are zero."""
    n = t.size
    if topic in ("vehicle_angular_velocity", "sensor_combined"):
        rates = _body_rates(flight, t)
        if topic == "vehicle_angular_velocity":
            deriv = np.gradient(rates, t, axis=0) if n > 1 else np.zeros_like(rates)
            return {"xyz": rates, "xyz_derivative": deriv}
        acc = np.zeros((n, 3))
        acc[:, 2] = flight.sample("nz", t) if "nz" in flight.channels else -G0
        return {"gyro_rad": rates, "gyro_integral_dt": np.full(n, 5000), "accelerometer_m_s2": acc,
                "accelerometer_integral_dt": np.full(n, 5000)}
    if topic in ("vehicle_attitude", "vehicle_odometry"):
        q = _quaternion(_phi(flight, t), flight.sample("theta", t))
        if topic == "vehicle_attitude":
            return {"q": q}
        return {"q": q, "angular_velocity": _body_rates(flight, t), "pose_frame": np.ones(n),
                "velocity_frame": np.ones(n), "velocity": _velocity_ned(flight, t, q)}
    if topic == "airspeed_validated":
        tas, rho = flight.sample("airspeed", t), flight.sample("rho", t)
        cas = tas * np.sqrt(rho / RHO_SL)
        return {"indicated_airspeed_m_s": cas, "calibrated_airspeed_m_s": cas, "true_airspeed_m_s": tas,
                "airspeed_source": np.ones(n), "calibrated_ground_minus_wind_m_s": cas,
                "calibraded_airspeed_synth_m_s": cas, "throttle_filtered": np.full(n, 0.5),
                "pitch_filtered": flight.sample("theta", t)}
    if topic == "airflow_aoa":
        return {"aoa_rad": flight.sample("alpha", t), "valid": np.ones(n)}
    if topic == "actuator_servos":
        control = np.zeros((n, 8))
        # PX4: positive output = trailing edge up, hence the minus (module docstring)
        control[:, flight.servo.channel - 1] = -flight.servo.command_from_de(flight.sample("de", t))
        return {"control": control}
    if topic == "vehicle_air_data":
        h, rho = flight.sample("altitude", t), flight.sample("rho", t)
        temp = isa_temperature(h)
        return {"baro_device_id": np.full(n, 4_325_645), "baro_alt_meter": h, "baro_temp_celcius": temp - KELVIN,
                "baro_pressure_pa": rho * _LOGGED_R_AIR * temp, "rho": rho, "eas2tas": np.sqrt(RHO_SL / rho)}
    raise ValueError(f"unknown topic {topic!r}; the writers know {', '.join(_RATES)}")


def px4_samples(flight: SimulatedFlight, topics: Collection[str] | None = None) -> dict[str, PX4Samples]:
    """Sample ``flight`` as the PX4 topics would carry it, reproducibly.

    Parameters
    ----------
    flight : SimulatedFlight
        The flight; its seed drives the timestamp jitter.
    topics : collection of str, optional
        uORB topic names (default ``DEFAULT_WRITE``); any of ``WANTED``.

    Returns
    -------
    dict of str to PX4Samples
        In the order of ``topics``.
    """
    chosen = DEFAULT_WRITE if topics is None else tuple(topics)
    unknown = sorted(set(chosen) - set(_RATES))
    if unknown:
        raise ValueError(f"unknown topics {unknown}; allowed: {', '.join(_RATES)}")
    if flight.servo.channel > 8:
        raise ValueError(f"{flight.servo.channel=} exceeds actuator_servos' 8 controls")
    out: dict[str, PX4Samples] = {}
    for topic in chosen:
        rate, jitter, stream = _RATES[topic]
        ts = np.round(flight.sample_times(rate, jitter_s=jitter, stream=stream) * 1e6).astype(np.uint64)
        t = ts * 1e-6
        values = _topic_values(topic, flight, t)
        fields: dict[str, np.ndarray] = {}
        for f in px4_fields(topic):
            shape = (ts.size, f.length) if f.length else (ts.size,)
            if f.name in ("timestamp", "timestamp_sample"):
                v: np.ndarray = ts  # the simulated sensors have no latency
            else:
                v = np.broadcast_to(values.get(f.name, 0), shape)
            fields[f.name] = np.asarray(v).astype(NP_TYPE[f.type])
        out[topic] = PX4Samples(timestamp_us=ts, fields=MappingProxyType(fields))
    return out


def px4_params(flight: SimulatedFlight) -> dict[str, int | float]:
    """PX4 parameters describing the airframe of ``flight`` (control allocation, outputs).

    The elevator is control surface ``flight.servo.channel - 1`` (``CA_SV_CS{i}_TYPE = 3``);
    the other surfaces get aileron, rudder and flap types so that the type, not the
    index, must identify it. Servo ``i`` drives output ``i + 1`` (``PWM_MAIN_FUNC{i+1} =
    201 + i``) and the motor the next output (101).
    """
    n_cs = max(4, flight.servo.channel)
    elevator = flight.servo.channel - 1
    others = iter(_OTHER_SURFACES * 2)
    params: dict[str, int | float] = {"SYS_AUTOSTART": 2100, "CA_AIRFRAME": 1, "CA_SV_CS_COUNT": n_cs}
    for i in range(n_cs):
        params[f"CA_SV_CS{i}_TYPE"] = ELEVATOR_TYPE if i == elevator else next(others)
        params[f"CA_SV_CS{i}_TRIM"] = 0.0
        params[f"PWM_MAIN_FUNC{i + 1}"] = 201 + i
    params[f"PWM_MAIN_FUNC{n_cs + 1}"] = 101
    params["FW_AIRSPD_TRIM"] = float(np.round(np.mean(flight.channels["airspeed"]), 1))
    return params

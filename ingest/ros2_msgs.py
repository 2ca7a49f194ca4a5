"""PX4 message definitions (``.msg`` texts) and a parser for their flat form.

PX4 declares every uORB topic once, in ``msg/*.msg``; the same text generates the ULog
format definitions (fields sorted by size, padded to 8 bytes) and the ``px4_msgs`` ROS 2
types published by the uXRCE-DDS bridge. This module holds those texts for the topics
``indicial`` writes and reads, as close to upstream as known (PX4 1.16 /
``px4_msgs`` main), so that both writers derive their layouts from one source.

``airflow_aoa`` is not an upstream PX4 topic: it comes from vane drivers in research
forks (ETH ASL's). Its definition here is the minimal one those forks log.

The parser reads only flat messages: primitive fields and fixed-size arrays of them.
Anything else (strings, sequences, nested types) makes ``parse_flat`` return None, which
callers treat as "use the general decoder".
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final

#: ROS 2 primitive type -> (numpy little-endian dtype, size [bytes])
PRIMITIVES: Final = MappingProxyType(
    {
        "bool": ("?", 1),
        "byte": ("u1", 1),
        "char": ("i1", 1),  # mcap_ros2 decodes char as int8
        "int8": ("i1", 1),
        "uint8": ("u1", 1),
        "int16": ("<i2", 2),
        "uint16": ("<u2", 2),
        "int32": ("<i4", 4),
        "uint32": ("<u4", 4),
        "int64": ("<i8", 8),
        "uint64": ("<u8", 8),
        "float32": ("<f4", 4),
        "float64": ("<f8", 8),
    }
)


@dataclass(frozen=True, kw_only=True)
class MsgField:
    """One field of a flat message: a primitive scalar (``length`` 0) or fixed array."""

    type: str
    name: str
    length: int = 0

    @property
    def count(self) -> int:
        """Number of elements (1 for a scalar)."""
        return max(self.length, 1)

    @property
    def size(self) -> int:
        """Size of one element [bytes]."""
        return PRIMITIVES[self.type][1]


_CONSTANT = re.compile(r"^\S+\s+[A-Z][A-Z0-9_]*\s*=")
_FIELD = re.compile(r"^(?P<type>[A-Za-z0-9_/]+)(?:\[(?P<len>[^\]]*)\])?\s+(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?:\s+.*)?$")


def parse_flat(text: str) -> tuple[MsgField, ...] | None:
    """Fields of the first message in a ``.msg`` text, or None if it is not flat.

    Constants (``TYPE NAME = value``), comments and default values are skipped. Only
    the text before the first ``====`` separator (the top-level message) is read.
    """
    fields: list[MsgField] = []
    for raw in re.split(r"^={3,}\s*$", text, maxsplit=1, flags=re.MULTILINE)[0].splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if _CONSTANT.match(line):
            continue
        m = _FIELD.match(line)
        if m is None or m["type"] not in PRIMITIVES:
            return None  # strings, bounded strings, nested types: not flat
        length = m["len"]
        if length is not None and not length.isdigit():
            return None  # sequences (T[]) and bounded sequences (T[<=N])
        fields.append(MsgField(type=m["type"], name=m["name"], length=int(length) if length else 0))
    return tuple(fields) if fields else None


def constant(text: str, name: str) -> int | None:
    """The integer value of constant ``name`` in a ``.msg`` text, or None."""
    m = re.search(rf"^\s*\w+\s+{re.escape(name)}\s*=\s*(-?\d+)", text, flags=re.MULTILINE)
    return int(m.group(1)) if m else None


VEHICLE_ANGULAR_VELOCITY: Final = """\
uint32 MESSAGE_VERSION = 0

uint64 timestamp          # time since system start (microseconds)
uint64 timestamp_sample   # timestamp of the data sample on which this message is based (microseconds)

float32[3] xyz            # Bias corrected angular velocity about the FRD body frame XYZ-axis in rad/s

float32[3] xyz_derivative # angular acceleration about the FRD body frame XYZ-axis in rad/s^2

# TOPICS vehicle_angular_velocity vehicle_angular_velocity_groundtruth
"""

VEHICLE_ATTITUDE: Final = """\
# This is similar to the mavlink message ATTITUDE_QUATERNION, but for onboard use
# The quaternion uses the Hamilton convention, and the order is q(w, x, y, z)

uint32 MESSAGE_VERSION = 0

uint64 timestamp                # time since system start (microseconds)

uint64 timestamp_sample         # the timestamp of the raw data (microseconds)

float32[4] q                    # Quaternion rotation from the FRD body frame to the NED earth frame
float32[4] delta_q_reset        # Amount by which quaternion has changed during last reset
uint8 quat_reset_counter        # Quaternion reset counter

# TOPICS vehicle_attitude vehicle_attitude_groundtruth external_ins_attitude
# TOPICS estimator_attitude
"""

AIRSPEED_VALIDATED: Final = """\
# Validated airspeed
#
# Provides information about airspeed (indicated, true, calibrated) and the source of the data.
# Used by controllers, estimators and for airspeed reporting to operator.

uint32 MESSAGE_VERSION = 1

uint64 timestamp # [us] Time since system start

float32 indicated_airspeed_m_s # [m/s] [@invalid NaN] Indicated airspeed (IAS)
float32 calibrated_airspeed_m_s # [m/s] [@invalid NaN] Calibrated airspeed (CAS)
float32 true_airspeed_m_s # [m/s] [@invalid NaN] True airspeed (TAS)

int8 airspeed_source # [@enum SOURCE] Source of currently published airspeed values
int8 SOURCE_DISABLED = -1 # Disabled
int8 SOURCE_GROUND_MINUS_WIND = 0 # Ground speed minus wind
int8 SOURCE_SENSOR_1 = 1 # Sensor 1
int8 SOURCE_SENSOR_2 = 2 # Sensor 2
int8 SOURCE_SENSOR_3 = 3 # Sensor 3
int8 SOURCE_SYNTHETIC = 4 # Synthetic airspeed

float32 calibrated_ground_minus_wind_m_s # [m/s] [@invalid NaN] CAS calculated from groundspeed - windspeed, where windspeed is estimated based on a zero-sideslip assumption
float32 calibraded_airspeed_synth_m_s # [m/s] [@invalid NaN] Synthetic airspeed
float32 airspeed_derivative_filtered # [m/s^2] Filtered indicated airspeed derivative
float32 throttle_filtered # [-] Filtered fixed-wing throttle
float32 pitch_filtered # [rad] Filtered pitch
"""

AIRFLOW_AOA: Final = """\
# Angle of attack from an airflow vane (vane driver of research forks; not upstream PX4)

uint64 timestamp # [us] Time since system start
float32 aoa_rad  # [rad] Angle of attack
bool valid       # True if the measurement is valid

# TOPICS airflow_aoa
"""

ACTUATOR_SERVOS: Final = """\
# Servo control message
#
# Normalised output setpoint for up to 8 servos.
# Published by the vehicle's allocation and consumed by the actuator output drivers.

uint32 MESSAGE_VERSION = 0

uint64 timestamp # [us] Time since system start
uint64 timestamp_sample # [us] Sampling timestamp of the data this control response is based on

uint8 NUM_CONTROLS = 8
float32[8] control # [@range -1, 1] Normalized output. 1 means maximum positive position. -1 maximum negative position (if not supported by the output, <0 maps to NaN). NaN maps to disarmed.
"""

VEHICLE_AIR_DATA: Final = """\
uint64 timestamp            # time since system start (microseconds)

uint64 timestamp_sample     # the timestamp of the raw data (microseconds)

uint32 baro_device_id       # unique device ID for the selected barometer

float32 baro_alt_meter      # Altitude above MSL calculated from temperature compensated baro sensor data using an ISA corrected for sea level pressure SENS_BARO_QNH.
float32 baro_temp_celcius   # Temperature in degrees Celsius
float32 baro_pressure_pa    # Absolute pressure in Pascals

float32 rho                 # air density
float32 eas2tas             # equivalent airspeed to true airspeed conversion factor

uint8 calibration_count     # Calibration changed counter. Monotonically increases whenever calibration changes.
"""

VEHICLE_ODOMETRY: Final = """\
# Vehicle odometry data
#
# Fits ROS REP 147 for aerial vehicles

uint32 MESSAGE_VERSION = 0

uint64 timestamp         # [us] Time since system start
uint64 timestamp_sample  # [us] Timestamp sample

uint8 pose_frame              # [@enum POSE_FRAME] Position and orientation frame of reference
uint8 POSE_FRAME_UNKNOWN = 0
uint8 POSE_FRAME_NED     = 1  # North-East-Down (NED) navigation frame. Aligned with True North.
uint8 POSE_FRAME_FRD     = 2  # FRD world-fixed frame. Arbitrary origin and heading reference. Z is down.

float32[3] position  # [m] Position
float32[4] q         # [-] Quaternion rotation from FRD body frame to reference frame (w, x, y, z)

uint8 velocity_frame               # [@enum VELOCITY_FRAME] Reference frame of the velocity data
uint8 VELOCITY_FRAME_UNKNOWN  = 0  # Unknown frame
uint8 VELOCITY_FRAME_NED      = 1  # NED earth-fixed frame
uint8 VELOCITY_FRAME_FRD      = 2  # FRD world-fixed frame. Arbitrary heading reference. Z is down.
uint8 VELOCITY_FRAME_BODY_FRD = 3  # FRD body-fixed frame

float32[3] velocity          # [m/s] Velocity.
float32[3] angular_velocity  # [rad/s] Angular velocity in body-fixed frame

float32[3] position_variance     # [m^2] Variance of position error
float32[3] orientation_variance  # [rad^2] Variance of orientation/attitude error (expressed in body frame)
float32[3] velocity_variance     # [m^2/s^2] Variance of velocity error

uint8 reset_counter  # [-] Reset counter. Counts reset events on attitude, velocity and position.
int8 quality         # [-] Quality. Unused.

# TOPICS vehicle_odometry vehicle_mocap_odometry vehicle_visual_odometry
# TOPICS estimator_odometry
"""

SENSOR_COMBINED: Final = """\
# Sensor readings in SI-unit form.
# These fields are scaled and offset-compensated where possible and do not
# change with board revisions and sensor updates.

uint64 timestamp                     # time since system start (microseconds)

int32 RELATIVE_TIMESTAMP_INVALID = 2147483647 # (0x7fffffff) If one of the relative timestamps is set to this value, it means the associated sensor values are invalid

# gyro timstamp is equal to the timestamp of the message
float32[3] gyro_rad                  # average angular rate measured in the FRD body frame XYZ-axis in rad/s over the last gyro sampling period
uint32 gyro_integral_dt              # gyro measurement sampling period in microseconds

int32 accelerometer_timestamp_relative  # timestamp + accelerometer_timestamp_relative = Accelerometer timestamp
float32[3] accelerometer_m_s2        # average value acceleration measured in the FRD body frame XYZ-axis in m/s^2 over the last accelerometer sampling period
uint32 accelerometer_integral_dt     # accelerometer measurement sampling period in microseconds

uint8 CLIPPING_X = 1
uint8 CLIPPING_Y = 2
uint8 CLIPPING_Z = 4

uint8 accelerometer_clipping  # bitfield indicating if there was any accelerometer clipping (per axis) during the integration time frame
uint8 gyro_clipping           # bitfield indicating if there was any gyro clipping (per axis) during the integration time frame

uint8 accel_calibration_count # Calibration changed counter. Monotonically increases whenever accelermeter calibration changes.
uint8 gyro_calibration_count  # Calibration changed counter. Monotonically increases whenever rate gyro calibration changes.
"""

STD_STRING: Final = "string data\n"

#: uORB topic name -> (px4_msgs type name, .msg text)
PX4_TOPICS: Final = MappingProxyType(
    {
        "vehicle_angular_velocity": ("VehicleAngularVelocity", VEHICLE_ANGULAR_VELOCITY),
        "vehicle_attitude": ("VehicleAttitude", VEHICLE_ATTITUDE),
        "airspeed_validated": ("AirspeedValidated", AIRSPEED_VALIDATED),
        "airflow_aoa": ("AirflowAoa", AIRFLOW_AOA),
        "actuator_servos": ("ActuatorServos", ACTUATOR_SERVOS),
        "vehicle_air_data": ("VehicleAirData", VEHICLE_AIR_DATA),
        "vehicle_odometry": ("VehicleOdometry", VEHICLE_ODOMETRY),
        "sensor_combined": ("SensorCombined", SENSOR_COMBINED),
    }
)


def px4_fields(topic: str) -> tuple[MsgField, ...]:
    """Fields of a PX4 topic in ``.msg`` order (the ROS 2 / CDR order)."""
    fields = parse_flat(PX4_TOPICS[topic][1])
    if fields is None:  # pragma: no cover - the texts above are all flat
        raise ValueError(f"{topic}: not a flat message")
    return fields


def px4_version(topic: str) -> int:
    """``MESSAGE_VERSION`` of a PX4 topic (0 when undeclared); the bridge suffixes ``_v<N>`` for N > 0."""
    return constant(PX4_TOPICS[topic][1], "MESSAGE_VERSION") or 0

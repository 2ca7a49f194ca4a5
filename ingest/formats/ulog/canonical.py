"""Canonical channels from a ULog ``FlightLog``, through PX4's table (``ingest.px4``)."""

from __future__ import annotations

from collections.abc import Collection

from ...channels import REQUIRED
from ...elevator import ElevatorSetup
from ...flightlog import Channel, FlightLog
from ...px4 import PX4_FINDERS, resolve


def canonical(log: FlightLog, elevator: ElevatorSetup, *, required: Collection[str] = REQUIRED) -> dict[str, Channel]:
    """Canonical channels in SI with provenance from a PX4 log.

    Parameters
    ----------
    log : FlightLog
        From ``read``.
    elevator : ElevatorSetup
        Throw [rad] and sign of the elevator (``ingest.px4``: ``de = -sign * control * throw``).
    required : collection of str
        Channels that must resolve (default ``alpha, q, de``); the others are returned
        when the log has them.

    Returns
    -------
    dict of str to Channel
        ``q`` from ``vehicle_angular_velocity.xyz[1]`` (else ``vehicle_odometry`` or
        ``sensor_combined``), ``theta``/``phi`` from the attitude quaternion, ``alpha``
        from the ``airflow_aoa`` vane (valid samples) or derived (estimated), ``de`` from ``actuator_servos``,
        ``airspeed`` (true), ``altitude`` (baro), ``rho`` (logged, else from pressure and
        temperature, else ISA and ``estimated``), ``nz`` (``sensor_combined.accelerometer_m_s2[2]``,
        else ``vehicle_acceleration.xyz[2]``: FRD specific force, -9.81 m/s^2 in level flight).

    Raises
    ------
    MissingChannel
        A required channel has no source. Without a vane, alpha is derived from the
        estimator's velocity (``vehicle_odometry`` or ``vehicle_local_position``), the
        attitude and the wind estimate, and flagged as estimated.
    """
    return resolve(log, elevator, PX4_FINDERS, required)


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification windows marked in the log [s]; PX4 logs carry none."""
    return []

"""Canonical channels and system-ID windows from a DataFlash ``FlightLog``."""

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
from ...flightlog import Channel, FlightLog, Topic

_SOURCES: Final = {
    "q": (ap.Source(name="q", topic="IMU", column="GyrY", unit="rad/s"),),
    "theta": (ap.Source(name="theta", topic="ATT", column="Pitch", scale=RAD_PER_DEG, unit="rad"),),
    "phi": (ap.Source(name="phi", topic="ATT", column="Roll", scale=RAD_PER_DEG, unit="rad"),),
    "alpha": (ap.Source(name="alpha", topic="AOA", column="AOA", scale=RAD_PER_DEG, unit="rad", estimated=True,
                        note="(autopilot estimate from EKF velocity and wind)"),),
    "altitude": (ap.Source(name="altitude", topic="BARO", column="Alt", unit="m"),
                 ap.Source(name="altitude", topic="POS", column="Alt", unit="m", note="(EKF, above mean sea level)")),
    "nz": (ap.Source(name="nz", topic="IMU", column="AccZ", unit="m/s^2"),),
}


#: The EKF's (attitude and velocity, wind) message pairs, EKF3 first: each pair from one filter.
_EKF: Final = (("XKF1", "XKF2"), ("NKF1", "NKF2"))
_LOOKED_FOR: Final = {
    "alpha": "AOA.AOA, or alpha derived from XKF1 (else NKF1) VN/VE/VD and Roll/Pitch/Yaw with the "
             "XKF2 (NKF2) VWN/VWE wind",
}


def _core(log: FlightLog, base: str, columns: tuple[str, ...]) -> tuple[str, Topic] | None:
    """The first EKF core of ``base`` holding ``columns``: ``base[i]`` where FMTU marks the core,
    else the rows of the first core in column ``C``."""
    found = ap.first_instance(log, base)
    if found is None or not all(c in found[1].columns for c in columns):
        return None
    name, topic = found
    core = topic.columns.get("C")
    if name != base or core is None or core.size == 0:
        return found
    sel = np.asarray(core) == core[0]
    return (f"{name}(C={int(core[0])})",
            Topic(time_s=topic.time_s[sel], columns={k: np.asarray(v)[sel] for k, v in topic.columns.items()}))


def _alpha_derived(log: FlightLog) -> Channel | None:
    """Alpha from the EKF's velocity and attitude (XKF1/NKF1) and its wind (XKF2/NKF2)."""
    for nav, air in _EKF:
        found = _core(log, nav, ("VN", "VE", "VD", "Roll", "Pitch", "Yaw"))
        if found is None:
            continue
        name, k1 = found
        c = {k: np.asarray(k1.columns[k], dtype=float) for k in ("VN", "VE", "VD", "Roll", "Pitch", "Yaw")}
        q = quaternion_from_euler(c["Roll"] * RAD_PER_DEG, c["Pitch"] * RAD_PER_DEG, c["Yaw"] * RAD_PER_DEG)
        velocity = ap.Stamped(time_s=k1.time_s, values=np.stack([c["VN"], c["VE"], c["VD"]], -1),
                              source=f"{name}.VN/VE/VD")
        attitude = ap.Stamped(time_s=k1.time_s, values=q, source=f"{name}.Roll/Pitch/Yaw")
        wind = None
        w = _core(log, air, ("VWN", "VWE"))
        if w is not None:
            wn, we = (np.asarray(w[1].columns[k], dtype=float) for k in ("VWN", "VWE"))
            wind = ap.Stamped(time_s=w[1].time_s, values=np.stack([wn, we, np.zeros_like(wn)], -1),
                              source=f"{w[0]}.VWN/VWE")
        return ap.derived_alpha(velocity, attitude, wind)
    return None


def _pressure(log: FlightLog) -> tuple[npt.NDArray, npt.NDArray, npt.NDArray, str] | None:
    found = ap.field(log, "BARO", "Press")
    if found is None or "Temp" not in found[1].columns:
        return None
    name, baro = found
    temp_k = np.asarray(baro.columns["Temp"], dtype=float) + KELVIN
    return baro.time_s, np.asarray(baro.columns["Press"], dtype=float), temp_k, (
        f"{name}.Press and {name}.Temp (the sensor's temperature, which may read warm)")


def _airspeed(log: FlightLog, rho: Channel | None) -> Channel | None:
    for base, column in (("ARSP", "Airspeed"), ("CTUN", "As")):
        found = ap.field(log, base, column)
        if found is not None:
            name, topic = found
            return ap.tas_channel(topic.time_s, np.asarray(topic.columns[column], float), rho, f"{name}.{column}")
    return None


def _elevator(log: FlightLog, elevator: ElevatorSetup) -> Channel | None:
    servo = ap.elevator_servo(log, elevator)
    found = ap.field(log, "RCOU", f"C{servo.channel}")
    if found is None:
        return None
    name, rcou = found
    return ap.de_channel(rcou.time_s, rcou.columns[f"C{servo.channel}"], servo, f"{name}.C{servo.channel}")


def canonical(log: FlightLog, elevator: ElevatorSetup, *, required: Collection[str] = REQUIRED) -> dict[str, Channel]:
    """Canonical channels in SI, with provenance, from a DataFlash ``FlightLog``.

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
        ``q`` (IMU.GyrY [rad/s]), ``theta``/``phi`` (ATT [deg] -> rad), ``alpha`` (AOA.AOA,
        estimated; without it derived from the EKF's XKF1/NKF1 velocity and attitude and
        XKF2/NKF2 wind, estimated, ``ardupilot.derived_alpha``), ``de`` (RCOU.C<n> of the
        SERVOn_FUNCTION=19 output through the log's SERVOn_MIN/TRIM/MAX/REVERSED), ``altitude``
        (BARO.Alt, else POS.Alt), ``rho``
        (BARO Press/Temp, else ISA, estimated), ``airspeed`` (ARSP.Airspeed, an EAS, made
        true with rho), ``nz`` (IMU.AccZ [m/s^2], body FRD specific force: -9.81 in level
        flight), each when the log has it.

    Raises
    ------
    MissingChannel
        When a required channel (``alpha``, ``q``, ``de``) cannot be resolved (also when no servo output is
        the elevator); the message lists what the log holds.
    """
    out = ap.resolve(log, _SOURCES)
    rho = ap.rho_channel(_pressure(log), out.get("altitude"))
    extra = {"rho": rho, "airspeed": _airspeed(log, rho), "de": _elevator(log, elevator),
             "alpha": out.get("alpha") or _alpha_derived(log)}
    out.update({k: v for k, v in extra.items() if v is not None})
    ap.require(log, out, tuple(required), _LOOKED_FOR)
    return out


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """The system-ID runs in the log, as ``(t_start_s, t_end_s)`` [s] vehicle time.

    Each run is the span of its SIDD records; SIDD restarts its ``Time`` at every run and a
    SIDS record opens each run. A SIDS without SIDD records gives ``(t, t + TR)``.
    """
    sids = ap.first_instance(log, "SIDS")
    starts = sids[1].time_s if sids is not None else np.zeros(0)
    sidd = ap.field(log, "SIDD", "Time")
    if sidd is None:
        rec = sids[1].columns.get("TR") if sids is not None else None
        return [(float(t), float(t + r)) for t, r in zip(starts, rec)] if rec is not None else []
    t, wave = sidd[1].time_s, np.asarray(sidd[1].columns["Time"], float)
    if t.size == 0:
        return []
    run = np.searchsorted(starts, t, side="right")  # how many SIDS precede each SIDD
    breaks = (np.diff(wave) < 0) | (np.diff(run) > 0)
    edges = np.concatenate([[0], np.flatnonzero(breaks) + 1, [t.size]])
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[:-1], edges[1:])]

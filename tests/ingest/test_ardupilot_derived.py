"""Alpha derived for ArduPilot logs without an AOA stream: DataFlash (XKF1 + XKF2) and tlog
(ATTITUDE + LOCAL_POSITION_NED / GLOBAL_POSITION_INT + WIND), against the flight's truth."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import ElevatorSetup, FlightLog, MissingChannel
from indicial.ingest.ardupilot import wind_from_direction
from indicial.ingest.derived import alpha_from_velocity, quaternion_from_euler
from indicial.ingest.formats.dataflash import ADAPTER as dataflash
from indicial.ingest.formats.tlog import ADAPTER as tlog
from indicial.synth import SimulatedFlight
from indicial.synth.writers import dataflash as write_bin
from indicial.synth.writers import tlog as write_tlog
from scipy.spatial.transform import Rotation

from testbed.flights import small_flight

ELEVATOR = ElevatorSetup(throw_rad=np.deg2rad(20.0))
#: Steady wind [m/s] (north, east: where the air moves to): mostly a headwind, the writers fly east.
WIND = (4.0, -9.0)
#: Derived against true alpha [rad]: the logs' centidegree attitude (DataFlash) and cm/s
#: velocities (GLOBAL_POSITION_INT) quantise it by under 1e-4 rad; the rest is float32.
TOL = 3e-4


def climbing(flight: SimulatedFlight, gamma_deg: float = 6.0) -> SimulatedFlight:
    """The flight climbing at ``gamma_deg``: theta = alpha + gamma, so that a headwind changes
    the angle between the ground and the air velocity (in level flight it would not)."""
    ch = dict(flight.channels)
    ch["theta"] = ch["alpha"] + np.deg2rad(gamma_deg)
    return dataclasses.replace(flight, channels=ch)


def write(fmt: str, flight: SimulatedFlight, path: Path, **options: object) -> Path:
    if fmt == "dataflash":
        write_bin.write(flight, path, **options)  # type: ignore[arg-type]
    else:
        write_tlog.write(flight, path, **options)  # type: ignore[arg-type]
    return path


def no_aoa(fmt: str, flight: SimulatedFlight, tmp_path: Path, wind: tuple[float, float] = WIND) -> Path:
    if fmt == "dataflash":
        return write(fmt, flight, tmp_path / "noaoa.bin", aoa=False, ekf=True, wind_ned=wind)
    return write(fmt, flight, tmp_path / "noaoa.tlog", aoa=False, position=True, wind_ned=wind)


ADAPTERS = {"dataflash": dataflash, "tlog": tlog}


@pytest.mark.parametrize("fmt", ["dataflash", "tlog"])
def test_derived_alpha_matches_truth_in_a_steady_wind(fmt: str, tmp_path: Path) -> None:
    flight = climbing(small_flight(duration_s=16.0))
    adapter = ADAPTERS[fmt]
    path = no_aoa(fmt, flight, tmp_path)
    fast, ref = adapter.read(path), adapter.read_reference(path)
    a = adapter.canonical(fast, ELEVATOR)["alpha"]
    b = adapter.canonical(ref, ELEVATOR)["alpha"]
    np.testing.assert_array_equal(a.time_s, b.time_s)  # fast path and pymavlink agree
    np.testing.assert_array_equal(a.values, b.values)
    assert a.estimated
    rate = "25 Hz" if fmt == "dataflash" else "10 Hz"
    wanted = (("XKF1[0].VN/VE/VD", "XKF1[0].Roll/Pitch/Yaw", "XKF2[0].VWN/VWE") if fmt == "dataflash"
              else ("LOCAL_POSITION_NED.vx/vy/vz", "ATTITUDE.roll/pitch/yaw", "WIND.direction"))
    assert a.source.startswith(f"derived at {rate} from ") and all(w in a.source for w in wanted), a.source
    assert a.rate_hz == pytest.approx(float(rate.split()[0]), rel=0.02)
    np.testing.assert_allclose(a.values, flight.sample("alpha", a.time_s), atol=TOL)


@pytest.mark.parametrize("fmt", ["dataflash", "tlog"])
def test_the_wind_sign_matters_here(fmt: str, tmp_path: Path) -> None:
    """The flight and wind above are such that the wind's sign is seen: the log's own velocity and
    attitude with the wind reversed (or left out) miss the truth by many times TOL."""
    flight = climbing(small_flight(duration_s=16.0))
    log = ADAPTERS[fmt].read(no_aoa(fmt, flight, tmp_path))
    if fmt == "dataflash":
        k1, k2 = log.topics["XKF1[0]"], log.topics["XKF2[0]"]
        t = k1.time_s
        v = np.stack([k1.columns[k] for k in ("VN", "VE", "VD")], -1)
        q = quaternion_from_euler(*(np.deg2rad(np.asarray(k1.columns[k], float)) for k in ("Roll", "Pitch", "Yaw")))
        wind = np.array([k2.columns["VWN"][0], k2.columns["VWE"][0], 0.0])
    else:
        lp, att, w = log.topics["LOCAL_POSITION_NED"], log.topics["ATTITUDE"], log.topics["WIND"]
        t = lp.time_s
        v = np.stack([lp.columns[k] for k in ("vx", "vy", "vz")], -1)
        q = quaternion_from_euler(*(np.interp(t, att.time_s, att.columns[k]) for k in ("roll", "pitch", "yaw")))
        wind = wind_from_direction(w.columns["direction"][:1], w.columns["speed"][:1], w.columns["speed_z"][:1])[0]
    np.testing.assert_allclose(wind, [*WIND, 0.0], atol=0.01)  # the log carries the wind it was given
    truth = flight.sample("alpha", t)
    for wrong in (-wind, np.zeros(3)):
        err = np.abs(alpha_from_velocity(q, v, np.broadcast_to(wrong, v.shape)) - truth).max()
        assert err > 30 * TOL


def test_wind_direction_is_where_it_comes_from() -> None:
    # ArduPilot: direction = degrees(atan2(-wind_E, -wind_N)); a wind from the west (270 deg) blows east.
    np.testing.assert_allclose(wind_from_direction([270.0], [5.0])[0], [0.0, 5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wind_from_direction([0.0], [5.0], [0.0])[0], [-5.0, 0.0, 0.0], atol=1e-12)
    wn, we = WIND
    d = np.degrees(np.arctan2(-we, -wn))
    np.testing.assert_allclose(wind_from_direction([d], [np.hypot(wn, we)])[0], [wn, we, 0.0], atol=1e-12)


def test_euler_to_quaternion_matches_scipy() -> None:
    rng = np.random.default_rng(3)
    r, p, y = rng.uniform(-1.5, 1.5, (3, 30))
    xyzw = Rotation.from_euler("ZYX", np.column_stack([y, p, r])).as_quat()
    np.testing.assert_allclose(quaternion_from_euler(r, p, y), np.column_stack([xyzw[:, 3], xyzw[:, :3]]), atol=1e-12)


@pytest.mark.parametrize("fmt", ["dataflash", "tlog"])
def test_derived_alpha_misses_gusts_by_the_gust(fmt: str, tmp_path: Path) -> None:
    """With vertical gusts the vane sees them and the estimator does not: derived alpha is the
    inertial angle atan2(w, u) (to TOL) and differs from the vane by the gust."""
    base = small_flight(duration_s=16.0)
    t = base.time_s
    rng = np.random.default_rng(7)
    gust = np.convolve(rng.standard_normal(t.size), np.ones(100) / 100, mode="same") * np.deg2rad(4.0)
    inertial = np.asarray(base.channels["alpha"])
    V = np.asarray(base.channels["airspeed"])
    ch = {**base.channels, "alpha": inertial + gust, "u": V * np.cos(inertial), "w": V * np.sin(inertial),
          "theta": inertial + np.deg2rad(6.0)}
    flight = dataclasses.replace(base, channels=ch)
    a = ADAPTERS[fmt].canonical(ADAPTERS[fmt].read(no_aoa(fmt, flight, tmp_path)), ELEVATOR)["alpha"]
    np.testing.assert_allclose(a.values, np.interp(a.time_s, t, inertial), atol=TOL)
    miss = a.values - flight.sample("alpha", a.time_s)
    rms_gust = np.sqrt(np.mean(np.interp(a.time_s, t, gust) ** 2))
    assert rms_gust > 5 * TOL
    assert np.sqrt(np.mean(miss**2)) == pytest.approx(rms_gust, rel=0.05)


def _without(log: FlightLog, topic: str) -> FlightLog:
    return dataclasses.replace(log, topics={k: v for k, v in log.topics.items() if k != topic})


def test_tlog_falls_back_to_global_position_int(tmp_path: Path) -> None:
    flight = climbing(small_flight(duration_s=12.0))
    log = _without(tlog.read(no_aoa("tlog", flight, tmp_path)), "LOCAL_POSITION_NED")
    a = tlog.canonical(log, ELEVATOR)["alpha"]
    assert "GLOBAL_POSITION_INT.vx/vy/vz [cm/s]" in a.source
    np.testing.assert_allclose(a.values, flight.sample("alpha", a.time_s), atol=TOL)


def test_tlog_without_wind_assumes_calm_air_and_says_so(tmp_path: Path) -> None:
    flight = small_flight(duration_s=12.0)
    log = _without(tlog.read(no_aoa("tlog", flight, tmp_path, wind=(0.0, 0.0))), "WIND")
    a = tlog.canonical(log, ELEVATOR)["alpha"]
    assert "calm air assumed" in a.source
    np.testing.assert_allclose(a.values, flight.sample("alpha", a.time_s), atol=TOL)


def test_an_aoa_stream_is_preferred(tmp_path: Path) -> None:
    flight = small_flight(duration_s=12.0)
    path = write("dataflash", flight, tmp_path / "both.bin", ekf=True, wind_ned=WIND)
    assert dataflash.canonical(dataflash.read(path), ELEVATOR)["alpha"].source.startswith("AOA.AOA")


@pytest.mark.parametrize(("fmt", "looked"), [
    ("dataflash", ("AOA.AOA", "XKF1", "NKF1", "VN/VE/VD", "XKF2", "VWN/VWE")),
    ("tlog", ("AOA_SSA.AOA", "ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "WIND")),
])
def test_no_aoa_and_no_velocity_says_what_it_looked_for(fmt: str, looked: tuple[str, ...], tmp_path: Path) -> None:
    flight = small_flight(duration_s=8.0)
    path = write(fmt, flight, tmp_path / ("bare.bin" if fmt == "dataflash" else "bare.tlog"), aoa=False)
    with pytest.raises(MissingChannel) as info:
        ADAPTERS[fmt].canonical(ADAPTERS[fmt].read(path), ELEVATOR)
    reason = info.value.reason
    assert info.value.channel == "alpha" and reason.startswith("no source for channel 'alpha' (looked for ")
    assert all(w in reason for w in looked) and "the log contains: " in reason


def test_wind_without_its_messages_is_refused(tmp_path: Path) -> None:
    flight = small_flight(duration_s=4.0)
    with pytest.raises(ValueError, match="ekf=True"):
        write_bin.write(flight, tmp_path / "x.bin", wind_ned=WIND)
    with pytest.raises(ValueError, match="position=True"):
        write_tlog.write(flight, tmp_path / "x.tlog", wind_ned=WIND)

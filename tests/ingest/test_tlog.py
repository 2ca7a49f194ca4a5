"""tlog adapter against independent truth: pymavlink, the simulated flight, damage."""

from __future__ import annotations

import dataclasses
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from indicial.ingest import DamagedLog, ElevatorSetup, MissingChannel, ServoSetup
from indicial.ingest.formats.tlog import ADAPTER as tlog
from indicial.synth import SimulatedFlight
from indicial.synth.writers.tlog import write as write_tlog

from testbed.contained import with_timeout
from testbed.flights import minimal_flight, small_flight
from testbed.reference import TLOG_MESSAGES, tlog_records

from ..conftest import assert_same_topics


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def path(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("tlog") / "small.tlog"
    write_tlog(flight, p)
    return p


@pytest.fixture(scope="module")
def fast(path: Path) -> Any:
    return tlog.read(path)


# --- (1) the upstream library reads what we write -----------------------------------------------


# --- (2) fast path equals the reference ----------------------------------------------------------


def test_fast_read_equals_reference(path: Path, fast: Any) -> None:
    ref = tlog.read_reference(path)
    assert sorted(fast.topics) == sorted(ref.topics) == sorted(TLOG_MESSAGES)
    assert_same_topics(fast, ref)
    assert dict(fast.params) == dict(ref.params) and fast.params["SERVO2_FUNCTION"] == 19
    assert fast.messages == ref.messages
    assert fast.issues == ref.issues == () and not fast.partial


def test_rates_and_clocks(fast: Any, flight: SimulatedFlight) -> None:
    for name, rate in (("ATTITUDE", 25), ("SERVO_OUTPUT_RAW", 25), ("HIGHRES_IMU", 50), ("AOA_SSA", 10),
                       ("VFR_HUD", 10), ("HEARTBEAT", 1)):
        assert fast.topics[name].rate_hz == pytest.approx(rate, rel=0.02), name
    hb = fast.topics["HEARTBEAT"]
    assert set(hb.columns["custom_mode"].tolist()) == {5}  # FBWA throughout; SYSTEMID is no ArduPlane mode
    att = fast.topics["ATTITUDE"]
    delay = att.columns["rx_unix_time_s"] - att.time_s - flight.utc_start_us * 1e-6
    assert 0.002 < delay.min() and np.median(delay) < 0.01  # 3 ms plus a tail


# --- (3) canonical channels against the flight's truth ------------------------------------------


def tolerances(throw_rad: float) -> dict[str, float]:
    """float32 quantisation, 1 us of PWM, and (VFR_HUD) the receive-delay spread times the slope."""
    return {"q": 1e-7, "theta": 1e-7, "phi": 1e-7, "alpha": 1e-7, "de": throw_rad / 400 * (1 + 1e-9),
            "airspeed": 2e-3, "altitude": 3e-3, "rho": 1e-6, "nz": 2e-6}


def check_truth(channels: dict[str, Any], flight: SimulatedFlight) -> None:
    tol = tolerances(flight.servo.elevator.throw_rad)
    assert set(tol) <= set(channels)
    for name, limit in tol.items():
        ch = channels[name]
        err = np.max(np.abs(ch.values - flight.sample(name, ch.time_s)))
        assert err <= limit, f"{name}: max error {err:.3g} > {limit:.3g} ({ch.source})"


def test_canonical_matches_truth(fast: Any, flight: SimulatedFlight) -> None:
    channels = tlog.canonical(fast, flight.servo.elevator)
    check_truth(channels, flight)
    assert channels["alpha"].estimated
    assert channels["alpha"].source == "AOA_SSA.AOA (autopilot estimate from EKF velocity and wind)"
    assert channels["q"].source == "HIGHRES_IMU.ygyro"
    assert channels["de"].source.startswith("SERVO_OUTPUT_RAW.servo2_raw ")


def test_q_falls_back_to_attitude_rate(fast: Any, flight: SimulatedFlight) -> None:
    no_imu = dataclasses.replace(fast, topics={k: v for k, v in fast.topics.items() if k != "HIGHRES_IMU"})
    q = tlog.canonical(no_imu, flight.servo.elevator)["q"]
    assert q.source.startswith("ATTITUDE.pitchspeed (fallback")
    np.testing.assert_allclose(q.values, flight.sample("q", q.time_s), atol=1e-7)


@pytest.mark.parametrize(("channel", "reverse", "sign"), [(2, True, 1), (4, True, -1), (12, False, -1)])
def test_reversed_servo_and_negative_sign(flight: SimulatedFlight, tmp_path: Path, channel: int, reverse: bool,
                                          sign: int) -> None:
    elevator = ElevatorSetup(throw_rad=np.deg2rad(30.0), sign=sign)
    other = dataclasses.replace(flight, servo=ServoSetup(channel=channel, reversed=reverse, elevator=elevator))
    write_tlog(other, tmp_path / "rev.tlog")
    log = tlog.read(tmp_path / "rev.tlog")
    de = tlog.canonical(log, elevator)["de"]
    assert de.source.startswith(f"SERVO_OUTPUT_RAW.servo{channel}_raw ")
    assert np.abs(de.values - other.sample("de", de.time_s)).max() <= elevator.throw_rad / 400 * (1 + 1e-9)


def test_uint32_servo_clock_wraps(flight: SimulatedFlight, tmp_path: Path) -> None:
    late = dataclasses.replace(flight, time_s=flight.time_s + 4280.0)  # crosses 2**32 us = 4294.967 s
    write_tlog(late, tmp_path / "late.tlog")
    log = tlog.read(tmp_path / "late.tlog")
    raw = log.topics["SERVO_OUTPUT_RAW"].columns["time_usec"]
    assert np.any(np.diff(raw.astype(np.int64)) < 0)  # the payload wrapped ...
    de = tlog.canonical(log, late.servo.elevator)["de"]
    assert np.all(np.diff(de.time_s) > 0) and de.time_s[-1] > 2**32 * 1e-6  # ... the time did not
    assert np.abs(de.values - late.sample("de", de.time_s)).max() <= late.servo.elevator.throw_rad / 400 * (1 + 1e-9)


def test_missing_channels(fast: Any) -> None:
    no_elevator = dataclasses.replace(fast, params={k: v for k, v in fast.params.items() if k != "SERVO2_FUNCTION"})
    with pytest.raises(MissingChannel, match="no servo has SERVOn_FUNCTION=19"):
        tlog.canonical(no_elevator, ElevatorSetup(throw_rad=0.3))
    no_aoa = dataclasses.replace(fast, topics={k: v for k, v in fast.topics.items() if k != "AOA_SSA"})
    with pytest.raises(MissingChannel, match=r"'alpha'.*ATTITUDE\.pitch"):
        tlog.canonical(no_aoa, ElevatorSetup(throw_rad=0.3))
    assert tlog.sysid_windows(fast) == []


# --- (4) reproducible bytes, (5) sniffing ---------------------------------------------------------


def test_sniff(path: Path) -> None:
    assert tlog.sniff(path.read_bytes()[:16])
    v1 = (1_500_000_000_000_000).to_bytes(8, "big") + b"\xfe\x09"
    assert tlog.sniff(v1)
    for head in (b"\xa3\x95\x80\x80\x59", b"ULog\x01\x12\x35\x01\x00\x00", b"\x89MCAP0\r\n\x00\x00", b"",
                 (5).to_bytes(8, "big") + b"\xfd", path.read_bytes()[:8] + b"\x00"):
        assert not tlog.sniff(head), head


# --- (6) damaged input -----------------------------------------------------------------------------


def test_truncated_file_gives_what_was_read(path: Path, fast: Any, tmp_path: Path) -> None:
    buf = path.read_bytes()
    pos, length = tlog_records(buf)[len(tlog_records(buf)) // 2]
    (tmp_path / "cut.tlog").write_bytes(buf[:pos + length // 2])
    with pytest.warns(UserWarning, match="cut after"):
        log = tlog.read(tmp_path / "cut.tlog")
    assert log.partial and [(i.kind, i.offset) for i in log.issues] == [("truncated", pos)]
    att = log.topics["ATTITUDE"]
    assert 0 < len(att) < len(fast.topics["ATTITUDE"])
    np.testing.assert_array_equal(att.columns["pitch"], fast.topics["ATTITUDE"].columns["pitch"][:len(att)])


def test_bad_crc_drops_only_that_packet(path: Path, fast: Any, tmp_path: Path) -> None:
    buf = bytearray(path.read_bytes())
    att = [p for p, _ in tlog_records(bytes(buf)) if buf[p + 8] == 0xFD and buf[p + 15] == 30]  # ATTITUDE
    buf[att[10] + 8 + 10 + 6] ^= 0x40  # a payload byte of the 11th ATTITUDE
    (tmp_path / "crc.tlog").write_bytes(bytes(buf))
    with pytest.warns(UserWarning, match="bad CRC"):
        log = tlog.read(tmp_path / "crc.tlog")
    assert len(log.topics["ATTITUDE"]) == len(fast.topics["ATTITUDE"]) - 1
    assert len(log.topics["HIGHRES_IMU"]) == len(fast.topics["HIGHRES_IMU"])


def test_garbage_in_the_middle_is_skipped(path: Path, fast: Any, tmp_path: Path) -> None:
    buf = path.read_bytes()
    pos, _ = tlog_records(buf)[len(tlog_records(buf)) // 2]
    (tmp_path / "hole.tlog").write_bytes(buf[:pos] + bytes(range(256)) * 2 + buf[pos:])
    with pytest.warns(UserWarning, match="not records"):
        log = tlog.read(tmp_path / "hole.tlog")
    assert [i.kind for i in log.issues] == ["corrupt"] and log.issues[0].offset == pos
    for name in TLOG_MESSAGES:
        assert len(log.topics[name]) == len(fast.topics[name]), name


@pytest.mark.parametrize("content", [b"", b"\xfd" * 7, bytes(range(256)) * 4, b"\xa3\x95\x80" + bytes(100),
                                     struct.pack(">Q", 1_780_000_000_000_000) + b"\x00" * 30,
                                     struct.pack(">Q", 1_780_000_000_000_000) + b"\xfd\x02" + bytes(range(256)) * 3])
@pytest.mark.parametrize("reader", [tlog.read, tlog.read_reference])
def test_garbage_is_a_damaged_log(tmp_path: Path, content: bytes, reader: Callable[[Path], Any]) -> None:
    p = tmp_path / "garbage.tlog"
    p.write_bytes(content)
    err = with_timeout(reader, p)
    assert isinstance(err, DamagedLog) and str(err).startswith(str(p)) and "\n" not in str(err), err


def test_wrong_length_byte_is_resynchronised(path: Path, fast: Any, tmp_path: Path) -> None:
    buf = bytearray(path.read_bytes())
    pos, _ = tlog_records(bytes(buf))[len(tlog_records(bytes(buf))) // 3]
    buf[pos + 9] = 255  # the walk now lands inside later packets
    (tmp_path / "len.tlog").write_bytes(bytes(buf))
    with pytest.warns(UserWarning):
        log = tlog.read(tmp_path / "len.tlog")
    assert log.partial and "corrupt" in {i.kind for i in log.issues}
    for name in ("ATTITUDE", "HIGHRES_IMU", "SERVO_OUTPUT_RAW"):
        lost = len(fast.topics[name]) - len(log.topics[name])
        assert 0 <= lost <= 3, (name, lost)
        assert log.topics[name].time_s[-1] == fast.topics[name].time_s[-1]


def test_minimal_flight(tmp_path: Path) -> None:
    flight = minimal_flight()
    write_tlog(flight, tmp_path / "min.tlog")
    log = tlog.read(tmp_path / "min.tlog")
    assert set(log.topics["HEARTBEAT"].columns["custom_mode"].tolist()) == {0}  # MANUAL
    channels = tlog.canonical(log, flight.servo.elevator)
    for name, limit in tolerances(flight.servo.elevator.throw_rad).items():
        if name in flight.channels:  # no phi, no nz
            ch = channels[name]
            limit = 0.015 if name == "altitude" else limit  # 1 m/s climb x receive-delay spread (VFR_HUD)
            np.testing.assert_allclose(ch.values, flight.sample(name, ch.time_s), atol=limit, err_msg=name)
    nz = channels["nz"]
    np.testing.assert_allclose(nz.values, -9.80665 * np.cos(flight.sample("theta", nz.time_s)), rtol=1e-6)

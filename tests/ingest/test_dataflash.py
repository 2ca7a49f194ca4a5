"""DataFlash adapter against independent truth: pymavlink, the simulated flight, damage."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from indicial.ingest import DamagedLog, ElevatorSetup, IngestError, MissingChannel, ServoSetup
from indicial.ingest.formats.dataflash import ADAPTER as dataflash
from indicial.ingest.formats.dataflash.walk import index_records, walk_records
from indicial.synth import SimulatedFlight, SysIdRun
from indicial.synth.writers.dataflash import write as write_bin

from testbed.contained import with_timeout
from testbed.flights import minimal_flight, small_flight

from ..conftest import assert_same_topics

DEG = np.pi / 180.0
FMT_LENGTH = 89


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def path(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    p = tmp_path_factory.mktemp("dataflash") / "small.bin"
    write_bin(flight, p)
    return p


@pytest.fixture(scope="module")
def fast(path: Path) -> Any:
    return dataflash.read(path)


def fmt_offset(buf: bytes, name: str) -> int:
    """Byte offset of the FMT record defining ``name`` (the writer puts every FMT first)."""
    for off in range(0, len(buf), FMT_LENGTH):
        if buf[off + 2] != 0x80:
            break
        if buf[off + 5:off + 9].rstrip(b"\0").decode() == name:
            return off
    raise AssertionError(f"no FMT for {name}")


# --- (1) the upstream library reads what we write ------------------------------------------


# --- (2) fast path equals the reference, field by field -----------------------------------------


def test_fast_read_equals_reference(path: Path, fast: Any) -> None:
    ref = dataflash.read_reference(path)
    assert sorted(fast.topics) == sorted(ref.topics)
    expected = {"IMU[0]", "IMU[1]", "ATT", "AOA", "RCOU", "ARSP[0]", "BARO[0]", "AETR", "MODE", "SIDS", "SIDD"}
    assert expected <= set(fast.topics)
    assert_same_topics(fast, ref)
    assert dict(fast.params) == dict(ref.params)
    assert fast.messages == ref.messages
    assert fast.issues == ref.issues == () and not fast.partial and not ref.partial


def imu_offsets(buf: bytes) -> list[int]:
    """Offsets of IMU records, walking by the writer's known lengths (FMTs first)."""
    lengths, pos, out = {}, 0, []
    while pos < len(buf):
        mtype = buf[pos + 2]
        if mtype == 0x80:
            lengths[buf[pos + 3]] = buf[pos + 4]
            if buf[pos + 5:pos + 8] == b"IMU":
                imu = buf[pos + 3]
        elif mtype == imu:
            out.append(pos)
        pos += lengths[mtype] if mtype != 0x80 else FMT_LENGTH
    return out


@pytest.mark.parametrize("fake", [b"\xa3\x95\x47\x00", b"\xa3\x95\x80\x00", b"\x00\xa3\x95\x46"])
def test_record_headers_inside_payloads_are_not_records(path: Path, tmp_path: Path, fake: bytes) -> None:
    buf = bytearray(path.read_bytes())
    imus = imu_offsets(bytes(buf))
    at = imus[100]
    instance = buf[at + 11]  # after the header and TimeUS
    index = sum(buf[p + 11] == instance for p in imus[:100])
    buf[at + 12:at + 16] = fake  # IMU.GyrX now holds header-looking bytes
    (tmp_path / "fake.bin").write_bytes(bytes(buf))
    log = dataflash.read(tmp_path / "fake.bin")
    assert log.issues == () and not log.partial
    assert log.topics[f"IMU[{instance}]"].columns["GyrX"][index] == np.frombuffer(fake, "<f4")[0]
    ref = dataflash.read_reference(tmp_path / "fake.bin")
    np.testing.assert_array_equal(log.topics["IMU[0]"].columns["GyrX"], ref.topics["IMU[0]"].columns["GyrX"])
    walked = walk_records(bytes(buf), "fake.bin")  # the sequential walk agrees with the numpy one
    np.testing.assert_array_equal(index_records(bytes(buf), "fake.bin").starts, walked.starts)


def test_units_as_stored(fast: Any, flight: SimulatedFlight) -> None:
    att = fast.topics["ATT"]
    np.testing.assert_allclose(att.columns["Pitch"], np.rad2deg(flight.sample("theta", att.time_s)), atol=0.0051)
    assert fast.topics["RCOU"].columns["C2"].dtype == np.uint16
    assert fast.topics["IMU[0]"].rate_hz == pytest.approx(200.0, rel=1e-3)
    assert fast.topics["ATT"].rate_hz == pytest.approx(25.0, rel=1e-3)
    assert fast.topics["AOA"].rate_hz == pytest.approx(10.0, rel=1e-3)
    assert fast.topics["SIDD"].rate_hz >= 25.0
    assert fast.params["SERVO2_FUNCTION"] == 19 and fast.params["SERVO1_FUNCTION"] == 4
    assert [m for _, m in fast.messages][1:] == ["SystemID Starting: axis=11", "SystemID stopped"]
    assert list(fast.topics["MODE"].columns["ModeNum"]) == [5]  # SYSTEMID is no ArduPlane mode


# --- (3) canonical channels against the flight's truth --------------------------------------------


def tolerances(throw_rad: float) -> dict[str, float]:
    """What the log's quantisation allows: float32, centidegrees, 1 us of PWM."""
    return {"q": 1e-7, "theta": 0.005 * DEG * 1.001, "phi": 0.005 * DEG * 1.001, "alpha": 1e-7,
            "de": throw_rad / 400 * (1 + 1e-9), "airspeed": 1e-5, "altitude": 1.3e-4, "rho": 1e-6, "nz": 2e-6}


def check_truth(channels: dict[str, Any], flight: SimulatedFlight) -> None:
    tol = tolerances(flight.servo.elevator.throw_rad)
    assert set(tol) <= set(channels)
    for name, limit in tol.items():
        ch = channels[name]
        err = np.max(np.abs(ch.values - flight.sample(name, ch.time_s)))
        assert err <= limit, f"{name}: max error {err:.3g} > {limit:.3g} ({ch.source})"


def test_canonical_matches_truth(fast: Any, flight: SimulatedFlight) -> None:
    channels = dataflash.canonical(fast, flight.servo.elevator)
    check_truth(channels, flight)
    assert channels["alpha"].estimated
    assert channels["alpha"].source == "AOA.AOA (autopilot estimate from EKF velocity and wind)"
    assert channels["q"].source == "IMU[0].GyrY" and not channels["q"].estimated
    assert channels["de"].source.startswith("RCOU.C2 ")
    assert not channels["rho"].estimated and channels["rho"].source.startswith("p/(R T) from BARO[0].Press")
    assert {ch.unit for ch in channels.values()} <= {"rad", "rad/s", "m/s", "m", "kg/m^3", "m/s^2"}


@pytest.mark.parametrize(("channel", "reverse", "sign"), [(2, True, 1), (3, False, -1), (5, True, -1)])
def test_reversed_servo_and_negative_sign(flight: SimulatedFlight, tmp_path: Path, channel: int, reverse: bool,
                                          sign: int) -> None:
    elevator = ElevatorSetup(throw_rad=np.deg2rad(15.0), sign=sign)
    servo = ServoSetup(channel=channel, pwm_min=1000, pwm_trim=1450, pwm_max=2000, reversed=reverse, elevator=elevator)
    other = dataclasses.replace(flight, servo=servo)
    write_bin(other, tmp_path / "rev.bin")
    log = dataflash.read(tmp_path / "rev.bin")
    assert log.params[f"SERVO{channel}_FUNCTION"] == 19 and log.params[f"SERVO{channel}_REVERSED"] == int(reverse)
    de = dataflash.canonical(log, elevator)["de"]
    assert de.source.startswith(f"RCOU.C{channel} ")
    err = np.abs(de.values - other.sample("de", de.time_s))
    assert err.max() <= elevator.throw_rad / 450 * (1 + 1e-9)  # 1 us of the larger (550 us) half
    wrong = dataflash.canonical(log, ElevatorSetup(throw_rad=elevator.throw_rad, sign=-sign))["de"]
    assert np.abs(wrong.values - other.sample("de", wrong.time_s)).max() > 10 * err.max()


def test_missing_channels_say_what_exists(fast: Any) -> None:
    no_elevator = dataclasses.replace(fast, params={**fast.params, "SERVO2_FUNCTION": 4.0})
    with pytest.raises(MissingChannel, match=r"no servo has SERVOn_FUNCTION=19.*SERVO2_FUNCTION=4") as err:
        dataflash.canonical(no_elevator, ElevatorSetup(throw_rad=0.3))
    assert err.value.channel == "de" and str(err.value).startswith(fast.source)
    no_aoa = dataclasses.replace(fast, topics={k: v for k, v in fast.topics.items() if k != "AOA"})
    with pytest.raises(MissingChannel, match=r"'alpha'.*ATT\.Pitch"):
        dataflash.canonical(no_aoa, ElevatorSetup(throw_rad=0.3))


def test_density_falls_back_to_isa(fast: Any, flight: SimulatedFlight) -> None:
    no_baro = dataclasses.replace(fast, topics={k: v for k, v in fast.topics.items() if not k.startswith("BARO")})
    channels = dataflash.canonical(no_baro, flight.servo.elevator)
    assert "altitude" not in channels and "rho" not in channels  # nothing to base ISA on
    assert channels["airspeed"].estimated
    with_pos = dataclasses.replace(no_baro, topics={**no_baro.topics, "POS": dataclasses.replace(
        fast.topics["BARO[0]"], columns={"Alt": fast.topics["BARO[0]"].columns["Alt"]})})
    rho = dataflash.canonical(with_pos, flight.servo.elevator)["rho"]
    assert rho.estimated and rho.source.startswith("ISA troposphere at POS.Alt")
    np.testing.assert_allclose(rho.values, 1.0918, rtol=2e-3)  # ISA at 1200 m


def test_sysid_windows(fast: Any, flight: SimulatedFlight) -> None:
    (run,) = flight.sysid
    (window,) = dataflash.sysid_windows(fast)
    assert window == pytest.approx((run.t_start_s, run.t_stop_s), abs=0.03)
    assert dataflash.sysid_windows(dataclasses.replace(fast, topics={})) == []
    sids_only = dataclasses.replace(fast, topics={k: v for k, v in fast.topics.items() if k != "SIDD"})
    assert dataflash.sysid_windows(sids_only) == [pytest.approx((run.t_start_s, run.t_stop_s), abs=1e-5)]


def test_two_sysid_runs(flight: SimulatedFlight, tmp_path: Path) -> None:
    runs = (SysIdRun(t_start_s=2.0, t_stop_s=8.0, f_start_hz=0.5, f_stop_hz=3.0, magnitude=0.05),
            SysIdRun(t_start_s=8.5, t_stop_s=12.0, f_start_hz=0.5, f_stop_hz=3.0, magnitude=0.05, axis=8))
    write_bin(dataclasses.replace(flight, sysid=runs), tmp_path / "two.bin")
    log = dataflash.read(tmp_path / "two.bin")
    windows = dataflash.sysid_windows(log)
    assert windows == [pytest.approx((r.t_start_s, r.t_stop_s), abs=0.03) for r in runs]
    assert list(log.topics["SIDS"].columns["Ax"]) == [11, 8]


# --- (4) reproducible bytes, (5) sniffing ----------------------------------------------------------


def test_sniff(path: Path) -> None:
    assert dataflash.sniff(path.read_bytes()[:16])
    tlog_head = (1_780_000_000_000_000).to_bytes(8, "big") + b"\xfd\x09\x00"
    for head in (b"ULog\x01\x12\x35\x01", b"\x89MCAP0\r\n", tlog_head, b"", b"\xa3"):
        assert not dataflash.sniff(head), head


# --- (6) damaged input ----------------------------------------------------------------------------


@pytest.mark.parametrize("into", [1, 2, 3, 30])
def test_truncated_file_gives_what_was_read(path: Path, fast: Any, tmp_path: Path, into: int) -> None:
    buf = path.read_bytes()
    record = imu_offsets(buf)[2000]
    (tmp_path / "cut.bin").write_bytes(buf[:record + into])  # ``into`` bytes of an IMU record left
    with pytest.warns(UserWarning, match="cut after"):
        log = dataflash.read(tmp_path / "cut.bin")
    assert log.partial
    (issue,) = log.issues
    assert issue.kind == "truncated" and issue.offset == record
    imu = log.topics["IMU[0]"]
    assert 0 < len(imu) < len(fast.topics["IMU[0]"])
    np.testing.assert_array_equal(imu.columns["GyrY"], fast.topics["IMU[0]"].columns["GyrY"][:len(imu)])


def test_corrupt_middle_is_skipped_and_reading_goes_on(path: Path, fast: Any, tmp_path: Path) -> None:
    buf = bytearray(path.read_bytes())
    mid = len(buf) // 2
    buf[mid:mid + 300] = bytes(range(256)) + bytes(44)
    (tmp_path / "hole.bin").write_bytes(bytes(buf))
    with pytest.warns(UserWarning, match="not records"):
        log = dataflash.read(tmp_path / "hole.bin")
    assert log.partial and {i.kind for i in log.issues} == {"corrupt"}
    assert log.topics["IMU[0]"].time_s[-1] == fast.topics["IMU[0]"].time_s[-1]  # the tail was read
    assert 0 < len(fast.topics["IMU[0]"]) - len(log.topics["IMU[0]"]) < 10


@pytest.mark.parametrize("content", [b"", b"\xa3\x95", b"\x00" * 16, bytes(range(256)) * 4, b"\xa3\x95\x80" + bytes(40),
                                     b"\xa3\x95\x80\x80\x59FMT\0BBnNZ" + bytes(73) + bytes(range(1, 256)) * 3])
@pytest.mark.parametrize("reader", [dataflash.read, dataflash.read_reference])
def test_garbage_is_a_damaged_log(tmp_path: Path, content: bytes, reader: Callable[[Path], Any]) -> None:
    p = tmp_path / "garbage.bin"
    p.write_bytes(content)
    with pytest.raises(DamagedLog, match=r"garbage\.bin: ") as err:
        reader(p)
    assert "\n" not in str(err.value)


def test_missing_file_is_an_ingest_error(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="cannot read"):
        dataflash.read(tmp_path / "nope.bin")


@pytest.mark.parametrize(("length", "match"), [(2, "at least 3 bytes"), (0, "at least 3 bytes"), (20, "needs 19")])
@pytest.mark.parametrize("reader", [dataflash.read, dataflash.read_reference])
def test_bad_fmt_length_is_rejected_not_a_hang(path: Path, tmp_path: Path, length: int, match: str,
                                               reader: Callable[[Path], Any]) -> None:
    buf = bytearray(path.read_bytes())
    buf[fmt_offset(bytes(buf), "AOA") + 4] = length  # AOA is "Qff": 19 bytes with the header
    (tmp_path / "fmt.bin").write_bytes(bytes(buf))
    err = with_timeout(reader, tmp_path / "fmt.bin")
    assert isinstance(err, DamagedLog), err
    assert match in str(err) and err.offset == fmt_offset(bytes(buf), "AOA")


def test_unknown_format_character_is_rejected(path: Path, tmp_path: Path) -> None:
    buf = bytearray(path.read_bytes())
    buf[fmt_offset(bytes(buf), "AOA") + 9] = ord("X")  # first format character
    (tmp_path / "char.bin").write_bytes(bytes(buf))
    with pytest.raises(DamagedLog, match="unknown format characters"):
        dataflash.read(tmp_path / "char.bin")


# --- layering -------------------------------------------------------------------------------------


def test_import_ingest_does_not_load_pymavlink() -> None:
    code = ("import sys, indicial.ingest, indicial.ingest.formats.dataflash, indicial.ingest.formats.tlog; "
            "sys.exit('pymavlink' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).parents[2]).returncode == 0


def test_minimal_flight(tmp_path: Path) -> None:
    flight = minimal_flight()
    write_bin(flight, tmp_path / "min.bin")
    log = dataflash.read(tmp_path / "min.bin")
    assert "SIDS" not in log.topics and dataflash.sysid_windows(log) == []
    assert list(log.topics["MODE"].columns["Mode"]) == [0]
    channels = dataflash.canonical(log, flight.servo.elevator)
    for name in ("alpha", "q", "theta", "airspeed", "altitude", "rho"):
        ch = channels[name]
        np.testing.assert_allclose(ch.values, flight.sample(name, ch.time_s), atol=tolerances(0.4)[name], err_msg=name)
    nz = channels["nz"]
    np.testing.assert_allclose(nz.values, -9.80665 * np.cos(flight.sample("theta", nz.time_s)), rtol=1e-6)

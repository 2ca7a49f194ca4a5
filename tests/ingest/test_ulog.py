"""PX4 ULog adapter, tested against independent truth: pyulog itself and the simulated flight."""

from __future__ import annotations

import struct
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import (
    DamagedLog,
    ElevatorSetup,
    FlightLog,
    IngestError,
    MissingChannel,
    ReadOptions,
    Topic,
    UnknownFormat,
)
from indicial.ingest.formats.ulog import ADAPTER as ulog
from indicial.ingest.formats.ulog.definitions import MAGIC
from indicial.synth import SimulatedFlight
from indicial.synth.px4 import DEFAULT_WRITE
from indicial.synth.writers.ulog import write as write_ulg

from testbed.flights import small_flight
from testbed.hostile import damaged_copies
from testbed.reference import TOL, assert_same_log

pytest.importorskip("pyulog")


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module")
def ulg(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ulog") / "flight.ulg"
    write_ulg(flight, path)
    return path


def test_read_equals_reference(ulg: Path) -> None:
    log = ulog.read(ulg)
    assert not log.issues and not log.partial
    assert_same_log(log, ulog.read_reference(ulg))
    assert log.topics["vehicle_angular_velocity"].columns["xyz[1]"].dtype == np.float64


@pytest.mark.parametrize("name", sorted(TOL))
def test_canonical_matches_truth(ulg: Path, flight: SimulatedFlight, name: str) -> None:
    channels = ulog.canonical(ulog.read(ulg), flight.servo.elevator)
    ch = channels[name]
    np.testing.assert_allclose(ch.values, flight.sample(name, ch.time_s), rtol=0, atol=TOL[name])
    assert ch.time_s[0] >= 0 and ch.time_s[-1] <= flight.duration_s
    assert not ch.estimated


def test_canonical_sources_and_elevator_sign(ulg: Path, flight: SimulatedFlight) -> None:
    log = ulog.read(ulg)
    channels = ulog.canonical(log, flight.servo.elevator)
    assert channels["alpha"].source == "airflow_aoa.aoa_rad (vane)"
    assert channels["q"].source == "vehicle_angular_velocity.xyz[1]"
    assert channels["de"].source.startswith("actuator_servos.control[1]")
    # PX4 convention: the logged output is trailing edge up, the opposite sign of de
    control = log.topics["actuator_servos"].columns["control[1]"]
    assert np.corrcoef(control, flight.sample("de", log.topics["actuator_servos"].time_s))[0, 1] < -0.999
    flipped = ulog.canonical(log, ElevatorSetup(throw_rad=flight.servo.elevator.throw_rad, sign=-1))
    np.testing.assert_allclose(flipped["de"].values, -channels["de"].values)


def test_sniff(ulg: Path) -> None:
    assert ulog.sniff(ulg.read_bytes()[:16])
    assert not ulog.sniff(b"\x89MCAP0\r\n")
    assert not ulog.sniff(b"")


def test_truncated_file_is_flagged(ulg: Path, tmp_path: Path) -> None:
    data = ulg.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[: len(data) // 2 + 1])
    with pytest.warns(UserWarning, match="truncated|trailing bytes"):
        log = ulog.read(cut)
    assert log.partial and [i.kind for i in log.issues] == ["truncated"]
    full = ulog.read(ulg)
    n = len(log.topics["vehicle_angular_velocity"])
    assert 0.4 < n / len(full.topics["vehicle_angular_velocity"]) < 0.6
    assert not ulog.read_reference(cut).partial  # the trap: pyulog alone does not notice
    with pytest.raises(DamagedLog, match="cut.ulg"):
        ulog.read(cut, options=ReadOptions(strict=True))


@pytest.mark.parametrize("size", [100, 16])
def test_cut_in_the_definitions_is_damaged(ulg: Path, tmp_path: Path, size: int) -> None:
    cut = tmp_path / "defs.ulg"
    cut.write_bytes(ulg.read_bytes()[:size])
    with pytest.raises(DamagedLog, match="defs.ulg"):
        ulog.read(cut)


@pytest.mark.parametrize("content", [b"", b"hello world, not a log", bytes(range(256)) * 4])
def test_garbage_is_an_ingest_error(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "garbage.ulg"
    path.write_bytes(content)
    with pytest.raises(UnknownFormat, match="garbage.ulg"):
        ulog.read(path)


def _crafted(formats: list[bytes], subscribe: bytes) -> bytes:
    """A minimal ULog: header, flag bits, the given format messages and one subscription."""
    msgs = [struct.pack("<HB", 40, ord("B")) + bytes(40)]
    msgs += [struct.pack("<HB", len(f), ord("F")) + f for f in formats]
    msgs.append(struct.pack("<HB", 3 + len(subscribe), ord("A")) + struct.pack("<BH", 0, 0) + subscribe)
    return MAGIC + b"\x01" + bytes(8) + b"".join(msgs)


@pytest.mark.parametrize("formats, name", [
    ([b"big:uint64_t timestamp;float[3000000] x;"], b"big"),
    ([b"self:uint64_t timestamp;self[2] again;"], b"self"),
    ([b"a:float[65535] x;", b"b:uint64_t timestamp;a[65535] y;"], b"b"),
])
def test_crafted_definitions_are_rejected_without_allocating_rows(tmp_path: Path, formats: list[bytes],
                                                                  name: bytes) -> None:
    path = tmp_path / "crafted.ulg"
    path.write_bytes(_crafted(formats, name))
    tracemalloc.start()
    try:
        with pytest.raises(DamagedLog, match="crafted.ulg"):
            ulog.read(path, options=ReadOptions(topics="all"))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # work counted, not timed: one row of float[3000000] alone would be 12 MB
    assert peak < 1 << 20, peak


def test_corrupt_header_near_end_of_definitions(ulg: Path, tmp_path: Path) -> None:
    data = bytearray(ulg.read_bytes()[:300])
    data[16 + 43:16 + 46] = struct.pack("<HB", 60000, 0)  # the first format's header, now corrupt
    path = tmp_path / "loop.ulg"
    path.write_bytes(bytes(data))
    with pytest.raises(DamagedLog, match="loop.ulg"):
        ulog.read(path)


def test_missing_vane_raises_missing_channel(flight: SimulatedFlight, tmp_path: Path) -> None:
    path = tmp_path / "novane.ulg"
    write_ulg(flight, path, topics=[t for t in DEFAULT_WRITE if t != "airflow_aoa"])
    log = ulog.read(path)
    with pytest.raises(MissingChannel, match="'alpha'.*vehicle_attitude") as err:
        ulog.canonical(log, flight.servo.elevator)
    assert err.value.channel == "alpha" and "airflow_aoa" not in err.value.available
    rest = ulog.canonical(log, flight.servo.elevator, options=ReadOptions(required=("q", "de")))
    assert "alpha" not in rest and {"q", "de", "theta"} <= set(rest)


def test_q_falls_back_to_odometry(flight: SimulatedFlight, tmp_path: Path) -> None:
    path = tmp_path / "odom.ulg"
    write_ulg(flight, path, topics=["vehicle_odometry", "airflow_aoa", "actuator_servos"])
    channels = ulog.canonical(ulog.read(path), flight.servo.elevator)
    assert channels["q"].source == "vehicle_odometry.angular_velocity[1]"
    assert channels["theta"].source.startswith("vehicle_odometry.q")
    np.testing.assert_allclose(channels["q"].values, flight.sample("q", channels["q"].time_s), atol=TOL["q"])


def _air_data_log(**columns: np.ndarray) -> FlightLog:
    t = np.linspace(0.0, 1.0, 11)
    return FlightLog(format="ulog", source="hand.ulg", topics={
        "vehicle_air_data": Topic(time_s=t, columns={"timestamp": t * 1e6, **columns})})


def test_rho_falls_back_to_pressure_then_isa() -> None:
    e = ElevatorSetup(throw_rad=0.3)
    air = _air_data_log(baro_pressure_pa=np.full(11, 89874.6), baro_temp_celcius=np.full(11, 8.5))
    from_pt = ulog.canonical(air, e, options=ReadOptions(required=()))["rho"]
    np.testing.assert_allclose(from_pt.values, 89874.6 / (287.05287 * 281.65))  # the ISA gas constant [J/(kg K)]
    assert not from_pt.estimated
    isa = ulog.canonical(_air_data_log(baro_alt_meter=np.full(11, 1000.0)), e, options=ReadOptions(required=()))["rho"]
    np.testing.assert_allclose(isa.values, 1.1117, atol=2e-4)  # ISA at 1000 m
    assert isa.estimated and "ISA" in isa.source


def test_sysid_windows_empty(ulg: Path) -> None:
    assert ulog.sysid_windows(ulog.read(ulg)) == []


def test_import_ingest_loads_no_format_library() -> None:
    code = ("import sys, indicial.ingest, indicial.ingest.formats.ulog, indicial.ingest.formats.mcap; "
            "print(sorted(m for m in ('pyulog', 'mcap', 'mcap_ros2', 'mcap_protobuf') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).parents[2])
    assert out.stdout.strip() == "[]"


def test_unreadable_path_is_an_ingest_error(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="missing.ulg"):
        ulog.read(tmp_path / "missing.ulg")


def test_damage_never_escapes_as_a_library_exception(tmp_path: Path) -> None:
    import warnings

    flight = small_flight(duration_s=8.0)
    good = tmp_path / "good.ulg"
    write_ulg(flight, good)
    path = tmp_path / "damaged.ulg"
    for data in damaged_copies(good.read_bytes(), 40, seed=3):
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                ulog.canonical(ulog.read(path), flight.servo.elevator, options=ReadOptions(required=()))
            except IngestError as err:
                assert str(err).startswith(str(path)) and "\n" not in str(err)

"""MCAP adapter, tested against independent truth: the mcap libraries and the simulated flight."""

from __future__ import annotations

import json
import struct
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import (
    DamagedLog,
    ElevatorSetup,
    IngestError,
    MissingChannel,
    ReadOptions,
    ServoSetup,
    UnknownFormat,
)
from indicial.ingest.channels import RAD_PER_DEG
from indicial.ingest.formats.mcap import ADAPTER as mcap_file
from indicial.ingest.formats.mcap import read as mcap_read
from indicial.ingest.formats.mcap.topics import (
    MAGIC,
    MAVROS_IMU,
    MAVROS_RC_OUT,
    PARAMS_TOPIC,
    parse_mapping,
)
from indicial.ingest.formats.ulog import ADAPTER as ulog
from indicial.ingest.formats.ulog.definitions import MAGIC as ULOG_MAGIC
from indicial.synth import SimulatedFlight
from indicial.synth.px4 import DEFAULT_WRITE, px4_samples
from indicial.synth.writers.mcap import write as write_mcap
from indicial.synth.writers.ulog import write as write_ulg

from testbed.flights import small_flight
from testbed.reference import MCAP_ENCODINGS, TOL, assert_same_log

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")


IMU_MSGDEF = """\
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""
RCOUT_MSGDEF = """\
std_msgs/Header header
uint16[] channels
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
"""


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module", params=MCAP_ENCODINGS)
def written(request: pytest.FixtureRequest, flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mcap") / f"flight_{request.param}.mcap"
    write_mcap(flight, path, encoding=request.param)
    return path


@pytest.fixture(scope="module")
def chunked(flight: SimulatedFlight, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Small chunks, so that damage can hit one chunk among many."""
    path = tmp_path_factory.mktemp("mcap") / "chunked.mcap"
    write_mcap(flight, path, chunk_size=1 << 16)
    return path


def test_read_equals_reference(written: Path) -> None:
    log = mcap_file.read(written)
    assert not log.issues and not log.partial
    assert set(log.topics) == set(DEFAULT_WRITE)  # keyed without /fmu/out/ and _v1
    assert "xyz[1]" in log.topics["vehicle_angular_velocity"].columns  # named as pyulog names them
    assert log.params["CA_SV_CS1_TYPE"] == 3
    assert_same_log(log, mcap_file.read_reference(written))


def test_read_equals_ulog(written: Path, flight: SimulatedFlight, tmp_path: Path) -> None:
    ulg = tmp_path / "f.ulg"
    write_ulg(flight, ulg)
    a, b = mcap_file.read(written), ulog.read(ulg)
    for name, topic in b.topics.items():
        for col, values in topic.columns.items():
            np.testing.assert_array_equal(a.topics[name].columns[col], values, err_msg=f"{name}.{col}")


def test_canonical_matches_truth(written: Path, flight: SimulatedFlight) -> None:
    log = mcap_file.read(written)
    channels = mcap_file.canonical(log, flight.servo.elevator)
    assert set(TOL) <= set(channels)
    for name, ch in channels.items():
        np.testing.assert_allclose(ch.values, flight.sample(name, ch.time_s), rtol=0, atol=TOL[name], err_msg=name)
        assert ch.source == ulog.canonical(log, flight.servo.elevator)[name].source  # one table for both formats


def test_clean_file_is_read_through_the_index(written: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a clean indexed file must not need the streaming pass")

    monkeypatch.setattr(mcap_read, "gather_streaming", refuse)
    assert len(mcap_file.read(written).topics) == len(DEFAULT_WRITE)


def test_lz4_and_uncompressed_chunks(flight: SimulatedFlight, tmp_path: Path) -> None:
    reference = mcap_file.read_reference(_written_as(flight, tmp_path, "zstd"))
    for compression in ("lz4", "none"):
        assert_same_log(mcap_file.read(_written_as(flight, tmp_path, compression)), reference)


def _written_as(flight: SimulatedFlight, tmp_path: Path, compression: str) -> Path:
    path = tmp_path / f"{compression}.mcap"
    write_mcap(flight, path, compression=compression, topics=["vehicle_attitude", "actuator_servos"])
    return path


def test_sniff(written: Path) -> None:
    assert mcap_file.sniff(written.read_bytes()[:8])
    assert not mcap_file.sniff(ULOG_MAGIC + b"\x01")
    assert not mcap_file.sniff(b"\x89MCAP")


def test_truncated_file_is_partial(chunked: Path, tmp_path: Path) -> None:
    data = chunked.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(UserWarning, match="truncated"):
        log = mcap_file.read(cut)
    assert log.partial and log.issues[0].kind == "truncated"
    n = len(log.topics["vehicle_angular_velocity"])
    full = len(mcap_file.read(chunked).topics["vehicle_angular_velocity"])
    assert 0.3 < n / full < 0.7
    with pytest.raises(DamagedLog, match="cut.mcap"):
        mcap_file.read(cut, options=ReadOptions(strict=True))


def test_cut_summary_loses_nothing(chunked: Path, tmp_path: Path) -> None:
    cut = tmp_path / "nosummary.mcap"
    cut.write_bytes(chunked.read_bytes()[:-200])  # footer and part of the summary gone
    with pytest.warns(UserWarning, match="truncated"):
        log = mcap_file.read(cut)
    assert not log.partial
    reference = mcap_file.read(chunked)
    assert list(log.topics) == list(reference.topics)
    for name, topic in reference.topics.items():
        np.testing.assert_array_equal(log.topics[name].time_s, topic.time_s)


def test_cut_before_any_message_is_damaged(chunked: Path, tmp_path: Path) -> None:
    cut = tmp_path / "early.mcap"
    cut.write_bytes(chunked.read_bytes()[:120])
    with pytest.raises(DamagedLog, match="early.mcap"):
        mcap_file.read(cut)


def _chunk_offsets(path: Path) -> list[int]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return sorted(c.chunk_start_offset for c in make_reader(f).get_summary().chunk_indexes)


def test_corrupt_chunk_is_skipped(chunked: Path, tmp_path: Path) -> None:
    data = bytearray(chunked.read_bytes())
    start = _chunk_offsets(chunked)[3]
    data[start + 200] ^= 0xFF  # inside the compressed records
    bad = tmp_path / "flip.mcap"
    bad.write_bytes(bytes(data))
    with pytest.warns(UserWarning, match="skipped"):
        log = mcap_file.read(bad)
    assert log.partial and log.issues[0].kind == "corrupt" and log.issues[0].offset == start
    assert 0.8 < len(log.topics["vehicle_attitude"]) / len(mcap_file.read(chunked).topics["vehicle_attitude"]) < 1


def test_huge_declared_chunk_is_refused_without_allocating_it(chunked: Path, tmp_path: Path) -> None:
    data = bytearray(chunked.read_bytes())
    start = _chunk_offsets(chunked)[1]
    data[start + 9 + 16:start + 9 + 24] = struct.pack("<Q", 1 << 62)  # uncompressed_size
    bad = tmp_path / "bomb.mcap"
    bad.write_bytes(bytes(data))
    tracemalloc.start()
    try:
        mcap_file.read(chunked)
        clean_peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.reset_peak()
        with pytest.warns(UserWarning, match="limit"):
            log = mcap_file.read(bad)
        bomb_peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # work counted, not timed: refusing the chunk allocates no more than reading the whole file
    assert log.partial and bomb_peak <= clean_peak + (1 << 20), (bomb_peak, clean_peak)


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", ULOG_MAGIC + bytes(100)])
def test_garbage_is_unknown_format(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "garbage.mcap"
    path.write_bytes(content)
    with pytest.raises(UnknownFormat, match="garbage.mcap"):
        mcap_file.read(path)


def test_magic_then_garbage_is_damaged(tmp_path: Path) -> None:
    path = tmp_path / "junk.mcap"
    path.write_bytes(MAGIC + bytes(range(256)) * 8)
    with pytest.raises(IngestError, match="junk.mcap"):
        mcap_file.read(path)


def _quaternion_zyx(roll: np.ndarray, pitch: np.ndarray, yaw: float) -> np.ndarray:
    """(x, y, z, w) of ZYX Euler angles, as ROS orders quaternion members."""
    cr, sr, cp, sp = np.cos(roll / 2), np.sin(roll / 2), np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy], axis=-1)


def _write_mavros(flight: SimulatedFlight, path: Path) -> None:
    """A MAVROS recording: FLU/ENU IMU at 100 Hz, RC out PWM at 50 Hz, ArduPilot parameters."""
    from mcap_ros2.writer import Writer

    utc_ns = flight.utc_start_us * 1000
    servo = ServoSetup(channel=2, pwm_min=1000, pwm_trim=1520, pwm_max=2000, elevator=flight.servo.elevator)
    with open(path, "wb") as f:
        w = Writer(f)
        imu = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        rc = w.register_msgdef("mavros_msgs/msg/RCOut", RCOUT_MSGDEF)
        params = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.write_message(PARAMS_TOPIC, params, {"data": json.dumps(
            {"SERVO2_FUNCTION": 19, "SERVO2_MIN": 1000, "SERVO2_TRIM": 1520, "SERVO2_MAX": 2000})}, log_time=utc_ns)
        t = np.arange(0.0, flight.duration_s, 0.01)
        # FRD/NED (phi, theta, yaw 0) is FLU/ENU (phi, -theta, yaw 90 deg); rates: y_FLU = -q
        quat = _quaternion_zyx(flight.sample("phi", t), -flight.sample("theta", t), np.pi / 2)
        pwm = np.round(servo.pwm_from_command(servo.command_from_de(flight.sample("de", t))))
        for i, ti in enumerate(t):
            ns = utc_ns + int(round(ti * 1e9))
            header = {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": "base_link"}
            x, y, z, qw = quat[i].tolist()
            w.write_message(MAVROS_IMU, imu, {
                "header": header, "orientation": {"x": x, "y": y, "z": z, "w": qw},
                "angular_velocity": {"x": 0.0, "y": -float(flight.sample("q", ti)), "z": 0.0}}, log_time=ns + 10**6)
            if i % 2 == 0:
                w.write_message(MAVROS_RC_OUT, rc, {"header": header, "channels": [1500, int(pwm[i]), 1500, 1000]},
                                log_time=ns + 10**6)
        w.finish()


def test_mavros_preset(flight: SimulatedFlight, tmp_path: Path) -> None:
    path = tmp_path / "mavros.mcap"
    _write_mavros(flight, path)
    log = mcap_file.read(path)
    assert_same_log(log, mcap_file.read_reference(path))
    with pytest.raises(MissingChannel, match="alpha"):
        mcap_file.canonical(log, flight.servo.elevator)  # MAVROS has no vane
    channels = mcap_file.canonical(log, flight.servo.elevator, options=ReadOptions(required=("q", "theta", "de")))
    t0 = flight.utc_start_us * 1e-6
    q, theta, de = channels["q"], channels["theta"], channels["de"]
    assert q.source.endswith("(FLU; q = -y)")
    np.testing.assert_allclose(q.values, flight.sample("q", q.time_s - t0), atol=1e-6)
    np.testing.assert_allclose(theta.values, flight.sample("theta", theta.time_s - t0), atol=1e-6)
    np.testing.assert_allclose(channels["phi"].values, flight.sample("phi", channels["phi"].time_s - t0), atol=1e-6)
    half_us = 0.5 / 480 * flight.servo.elevator.throw_rad  # PWM is whole microseconds
    np.testing.assert_allclose(de.values, flight.sample("de", de.time_s - t0), atol=half_us * 1.01)


def test_user_mapping_json(flight: SimulatedFlight, tmp_path: Path) -> None:
    from mcap.writer import Writer

    path = tmp_path / "custom.mcap"
    t = np.arange(0.0, flight.duration_s, 0.02)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        cid = w.register_channel(topic="/sensors/vane", message_encoding="json",
                                 schema_id=w.register_schema(name="Vane", encoding="jsonschema", data=b"{}"))
        for ti in t:
            us = int(round(ti * 1e6))
            w.add_message(cid, log_time=us * 1000, publish_time=us * 1000,
                          data=json.dumps({"timestamp": us,
                                           "aoa_deg": float(np.rad2deg(flight.sample("alpha", ti)))}).encode())
        w.finish()
    mapping = {"alpha": {"topic": "/sensors/vane", "field": "aoa_deg", "scale": RAD_PER_DEG}}
    assert "/sensors/vane" not in mcap_file.read(path).topics  # only read when mapped
    log = mcap_file.read(path, options=ReadOptions(topic_map=mapping))
    options = ReadOptions(topic_map=mapping, required=("alpha",))
    alpha = mcap_file.canonical(log, flight.servo.elevator, options=options)["alpha"]
    np.testing.assert_allclose(alpha.values, flight.sample("alpha", alpha.time_s), atol=1e-12)
    assert "user mapping" in alpha.source
    with pytest.raises(ValueError, match="canonical channels are"):
        parse_mapping({"aoa": {"topic": "/x", "field": "y"}})
    with pytest.raises(ValueError, match="needs topic, field"):
        parse_mapping({"alpha": {"topic": "/x", "column": "y"}})


def test_user_mapping_protobuf(flight: SimulatedFlight, tmp_path: Path) -> None:
    pytest.importorskip("mcap_protobuf")
    from google.protobuf.wrappers_pb2 import DoubleValue
    from mcap_protobuf.writer import Writer

    path = tmp_path / "proto.mcap"
    t = np.arange(0.0, flight.duration_s, 0.1)
    with open(path, "wb") as f, Writer(f) as w:
        for ti in t:
            ns = flight.utc_start_us * 1000 + int(round(ti * 1e9))
            w.write_message("/baro/alt", DoubleValue(value=float(flight.sample("altitude", ti))), log_time=ns,
                            publish_time=ns)
    mapping = {"altitude": {"topic": "/baro/alt", "field": "value"}}
    log = mcap_file.read(path, options=ReadOptions(topic_map=mapping))
    assert_same_log(log, mcap_file.read_reference(path, options=ReadOptions(topic_map=mapping)))
    options = ReadOptions(topic_map=mapping, required=("altitude",))
    alt = mcap_file.canonical(log, flight.servo.elevator, options=options)["altitude"]
    truth = flight.sample("altitude", alt.time_s - flight.utc_start_us * 1e-6)
    np.testing.assert_allclose(alt.values, truth, atol=1e-9)


def test_q_from_odometry_when_angular_velocity_is_not_bridged(flight: SimulatedFlight, tmp_path: Path) -> None:
    path = tmp_path / "odom.mcap"
    write_mcap(flight, path, topics=["vehicle_odometry", "airflow_aoa", "actuator_servos"])
    channels = mcap_file.canonical(mcap_file.read(path), flight.servo.elevator)
    assert channels["q"].source == "vehicle_odometry.angular_velocity[1]"


def test_missing_elevator_parameter(flight: SimulatedFlight, tmp_path: Path) -> None:
    path = tmp_path / "noparams.mcap"
    write_mcap(flight, path)
    log = mcap_file.read(path, options=ReadOptions(topics=list(DEFAULT_WRITE) + ["nothing"]))
    assert log.params  # the parameter topic is always read
    bare = type(log)(format="mcap", source=log.source, topics=log.topics)
    with pytest.raises(MissingChannel, match="'de'"):
        mcap_file.canonical(bare, ElevatorSetup(throw_rad=0.3))


def test_sysid_windows_empty(written: Path) -> None:
    assert mcap_file.sysid_windows(mcap_file.read(written)) == []


@pytest.mark.parametrize("encoding", MCAP_ENCODINGS)
def test_damage_never_escapes_as_a_library_exception(tmp_path: Path, encoding: str,
                                                     capfd: pytest.CaptureFixture[str]) -> None:
    import warnings

    from testbed.hostile import damaged_copies

    flight = small_flight(duration_s=8.0)
    good = tmp_path / "good.mcap"
    write_mcap(flight, good, encoding=encoding, chunk_size=1 << 14)  # type: ignore[arg-type]
    path = tmp_path / "damaged.mcap"
    for data in damaged_copies(good.read_bytes(), 40, seed=4):
        path.write_bytes(data)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                mcap_file.canonical(mcap_file.read(path), flight.servo.elevator, options=ReadOptions(required=()))
            except IngestError as err:
                assert str(err).startswith(str(path)) and "\n" not in str(err)
    assert capfd.readouterr() == ("", "")  # the libraries' prints are kept out of the user's terminal


@pytest.mark.parametrize("layout", ["chunks without message indexes", "no chunks"])
def test_files_without_message_indexes(flight: SimulatedFlight, tmp_path: Path, layout: str) -> None:
    from mcap.writer import IndexType, Writer

    path = tmp_path / "plain.mcap"
    samples = px4_samples(flight, ["vehicle_attitude"])["vehicle_attitude"]
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 12, index_types=IndexType.CHUNK, use_chunking=layout != "no chunks")
        w.start()
        cid = w.register_channel(topic="/fmu/out/vehicle_attitude", message_encoding="json",
                                 schema_id=w.register_schema(name="px4_msgs/msg/VehicleAttitude",
                                                             encoding="jsonschema", data=b"{}"))
        columns = {k: v.tolist() for k, v in samples.fields.items()}
        for i, values in enumerate(zip(*columns.values())):
            ns = int(samples.timestamp_us[i]) * 1000
            w.add_message(cid, log_time=ns, publish_time=ns, data=json.dumps(dict(zip(columns, values))).encode())
        w.finish()
    log = mcap_file.read(path)
    assert not log.issues and len(log.topics["vehicle_attitude"]) == samples.timestamp_us.size
    assert_same_log(log, mcap_file.read_reference(path))

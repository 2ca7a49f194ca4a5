"""The MCAP writer: the mcap libraries read what it writes (CRCs checked), JSON messages match
their schemas, both clocks are as documented, and the bytes are reproducible."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pytest
from indicial.ingest.formats.mcap.topics import PARAMS_TOPIC
from indicial.synth import SimulatedFlight
from indicial.synth.writers.mcap import write

from testbed.flights import small_flight
from testbed.reference import MCAP_BRIDGE, MCAP_ENCODINGS, mcap_messages

pytest.importorskip("mcap")
pytest.importorskip("mcap_ros2")


@pytest.fixture(scope="module")
def flight() -> SimulatedFlight:
    return small_flight()


@pytest.fixture(scope="module", params=MCAP_ENCODINGS)
def written(request: pytest.FixtureRequest, flight: SimulatedFlight,
            tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("mcap") / f"flight_{request.param}.mcap"
    write(flight, path, encoding=request.param)
    return path


def test_library_reads_it_with_crcs(written: Path, flight: SimulatedFlight) -> None:
    from mcap.reader import NonSeekingReader

    messages = mcap_messages(written)
    counts = Counter(channel.topic for _, channel, _, _ in messages)
    assert set(counts) == MCAP_BRIDGE | {PARAMS_TOPIC}
    assert "/fmu/out/airspeed_validated_v1" in counts  # a versioned message
    assert counts["/fmu/out/vehicle_angular_velocity"] / flight.duration_s == pytest.approx(200, rel=0.01)
    schemas = {channel.topic: schema for schema, channel, _, _ in messages}
    assert schemas["/fmu/out/vehicle_attitude"].name == "px4_msgs/msg/VehicleAttitude"
    with open(written, "rb") as f:  # the streaming reader also checks the data-section CRC
        streamed = NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False)
        assert sum(1 for _ in streamed) == len(messages)


def test_json_messages_match_their_schema(tmp_path: Path, flight: SimulatedFlight) -> None:
    path = tmp_path / "f.mcap"
    write(flight, path, encoding="json")
    for schema, channel, _, decoded in mcap_messages(path)[:200]:
        assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
        spec = json.loads(schema.data)
        assert set(spec["required"]) == set(decoded)
        for name, prop in spec["properties"].items():
            if prop["type"] == "array":
                assert len(decoded[name]) == prop["maxItems"]


def test_payload_clock_and_recording_clock(written: Path, flight: SimulatedFlight) -> None:
    for _, channel, message, decoded in mcap_messages(written):
        if channel.topic == PARAMS_TOPIC:
            continue
        ts = decoded["timestamp"] if isinstance(decoded, dict) else decoded.timestamp
        latency = message.log_time - (ts * 1000 + flight.utc_start_us * 1000)
        assert 1e6 <= latency <= 3e6  # U(0.5, 1.5) * 2 ms [ns]
        assert message.publish_time == ts * 1000 + flight.utc_start_us * 1000


@pytest.mark.parametrize("encoding", MCAP_ENCODINGS)
def test_write_is_reproducible(flight: SimulatedFlight, tmp_path: Path, encoding: str) -> None:
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    write(flight, a, encoding=encoding)  # type: ignore[arg-type]
    write(flight, b, encoding=encoding)  # type: ignore[arg-type]
    assert a.read_bytes() == b.read_bytes()

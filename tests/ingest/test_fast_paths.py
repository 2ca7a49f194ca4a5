"""Every adapter's ``read`` equals its ``read_reference`` field by field (``testbed.reference.assert_identical``,
``assert_same_channels``), on logs whose topics come in several instances or from several sources.

The adapter tests compare the two readers on small analytic flights, and ``test_adapters`` on
the bundled sample logs (all five) with these helpers; these add the multi-instance layouts the
writers do not produce by themselves: a DataFlash log without FMTU (instances from the ``I`` column alone), a
tlog with a ground station and a second vehicle on the link, and MCAP files with two versions
of one PX4 topic, one topic on two channels, and a schema that changes mid-file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import registry

from testbed.reference import SAMPLES, assert_identical, assert_same_channels, both

ROOT = Path(__file__).resolve().parents[2]


def test_every_format_is_sampled() -> None:
    assert sorted({registry.sniff(p) for p in SAMPLES}) == sorted(registry.ADAPTERS)
    assert len(SAMPLES) == 5


# --- DataFlash: instances without FMTU --------------------------------------------------------


def _dataflash_records(buf: bytes) -> list[tuple[int, int, int]]:
    """(offset, length, type) of every record, walked by the FMT lengths (independent of the adapter)."""
    lengths, out, pos = {0x80: 89}, [], 0
    while pos < len(buf):
        assert buf[pos:pos + 2] == b"\xa3\x95", pos
        mtype = buf[pos + 2]
        if mtype == 0x80:
            lengths[buf[pos + 3]] = buf[pos + 4]
        out.append((pos, lengths[mtype], mtype))
        pos += lengths[mtype]
    return out


def test_dataflash_instances_from_the_i_column_when_there_is_no_fmtu(tmp_path: Path) -> None:
    buf = (ROOT / "sample_logs" / "cruise_a.bin").read_bytes()
    records = _dataflash_records(buf)
    fmtu = next(buf[p + 3] for p, _, t in records if t == 0x80 and buf[p + 5:p + 9].rstrip(b"\0") == b"FMTU")
    kept = [buf[p:p + n] for p, n, t in records if t != fmtu and not (t == 0x80 and buf[p + 3] == fmtu)]
    path = tmp_path / "no_fmtu.bin"
    path.write_bytes(b"".join(kept))
    fast, ref = both(path)
    assert {"IMU[0]", "IMU[1]", "ARSP[0]", "BARO[0]"} <= set(fast.topics) and "IMU" not in fast.topics
    assert_identical(fast, ref)
    assert_same_channels(fast, ref)


# --- tlog: a ground station and a second vehicle on the link ------------------------------------


def _tlog_records(buf: bytes) -> list[bytes]:
    out, pos = [], 0
    while pos < len(buf):
        n = 8 + (12 + buf[pos + 9] + (13 if buf[pos + 10] & 1 else 0) if buf[pos + 8] == 0xFD else 8 + buf[pos + 9])
        out.append(buf[pos:pos + n])
        pos += n
    return out


def test_tlog_keeps_only_the_vehicle_with_other_systems_on_the_link(tmp_path: Path) -> None:
    from indicial.ingest.ardupilot import import_mavutil

    import_mavutil()
    from pymavlink.dialects.v20 import ardupilotmega as m

    gcs = m.MAVLink(None, srcSystem=255, srcComponent=190)
    other = m.MAVLink(None, srcSystem=2, srcComponent=1)
    records = _tlog_records((ROOT / "sample_logs" / "cruise_b.tlog").read_bytes())
    out = []
    for i, rec in enumerate(records):
        out.append(rec)
        stamp = rec[:8]
        if i % 50 == 0:
            beat = m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)
            out.append(stamp + beat.pack(gcs))
        if i % 7 == 0 and i > 100:  # after the vehicle's first HEARTBEAT: it stays the vehicle
            t_ms = i * 10
            out.append(stamp + m.MAVLink_attitude_message(t_ms, 0.1, 0.2, 0.3, 0.0, 9.0, 0.0).pack(other))
            out.append(stamp + m.MAVLink_aoa_ssa_message(t_ms * 1000, 45.0, 0.0).pack(other))
            if i % 70 == 0:
                out.append(stamp + m.MAVLink_heartbeat_message(m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                               0, 0, 0, 3).pack(other))
    path = tmp_path / "three_systems.tlog"
    path.write_bytes(b"".join(out))
    fast, ref = both(path)
    plain = registry.adapter("tlog").read(ROOT / "sample_logs" / "cruise_b.tlog")
    assert {k: len(v) for k, v in fast.topics.items()} == {k: len(v) for k, v in plain.topics.items()}
    assert np.all(fast.topics["ATTITUDE"].columns["pitchspeed"] != 9.0)
    assert_identical(fast, ref)
    assert_same_channels(fast, ref)


# --- MCAP: two versions of one PX4 topic ------------------------------------------------------------


def _mcap_with_twin(dst: Path, twin_topic: str, *, move: bool) -> Path:
    """cruise_d.mcap with a second channel for ``/fmu/out/vehicle_attitude`` named ``twin_topic``,
    carrying every other message: copied there (``move=False``) or moved there (``move=True``)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(ROOT / "sample_logs" / "cruise_d.mcap", "rb") as f, open(dst, "wb") as g:
        reader = make_reader(f)
        summary = reader.get_summary()
        writer = Writer(g)
        writer.start(profile="ros2", library="indicial tests")
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        channel_ids, twin = {}, {}
        for cid, ch in sorted(summary.channels.items()):
            channel_ids[cid] = writer.register_channel(ch.topic, ch.message_encoding, schema_ids[ch.schema_id])
            if ch.topic == "/fmu/out/vehicle_attitude":
                twin[cid] = writer.register_channel(twin_topic, ch.message_encoding, schema_ids[ch.schema_id])
        for _, ch, msg in reader.iter_messages():
            to_twin = ch.id in twin and msg.sequence % 2 == 0
            if not (to_twin and move):
                writer.add_message(channel_ids[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
            if to_twin:
                writer.add_message(twin[ch.id], msg.log_time, msg.data, msg.publish_time, msg.sequence)
        writer.finish()
    return dst


def test_mcap_two_versions_of_a_topic(tmp_path: Path) -> None:
    """``vehicle_attitude`` and ``vehicle_attitude_v1`` in one recording: both readers keep the newer."""
    path = _mcap_with_twin(tmp_path / "versions.mcap", "/fmu/out/vehicle_attitude_v1", move=False)
    fast, ref = both(path)
    plain = registry.adapter("mcap").read(ROOT / "sample_logs" / "cruise_d.mcap")
    assert len(fast.topics["vehicle_attitude"]) == (len(plain.topics["vehicle_attitude"]) + 1) // 2
    assert_identical(fast, ref)
    assert_same_channels(fast, ref)


def test_mcap_one_topic_on_two_channels(tmp_path: Path) -> None:
    """Half of ``/fmu/out/vehicle_attitude``'s messages on a second channel of the same topic
    (merging two recordings of one topic can give it): nothing may be lost."""
    path = _mcap_with_twin(tmp_path / "two_channels.mcap", "/fmu/out/vehicle_attitude", move=True)
    fast, ref = both(path)
    plain = registry.adapter("mcap").read(ROOT / "sample_logs" / "cruise_d.mcap")
    assert len(ref.topics["vehicle_attitude"]) == len(plain.topics["vehicle_attitude"])
    assert_identical(fast, ref)


def test_dataflash_records_walk_matches_the_file() -> None:
    """The helper above walks the sample log to its last byte (so the surgery keeps whole records)."""
    buf = (ROOT / "sample_logs" / "cruise_a.bin").read_bytes()
    p, n, _ = _dataflash_records(buf)[-1]
    assert p + n == len(buf)


_ATTITUDE_V1 = "uint64 timestamp\nfloat32[4] q\n"
_ATTITUDE_V2 = "uint64 timestamp\nuint8 quat_reset_counter\nfloat32[4] q\n"  # a field added mid-file: new layout


@pytest.mark.parametrize("chunked", [True, False], ids=["indexed", "streamed"])
def test_mcap_schema_changing_mid_file(tmp_path: Path, chunked: bool) -> None:
    """``vehicle_attitude`` re-advertised with a new schema (a field inserted, so every offset after
    it moves) while the old channel still publishes: both readers give every message, in time order,
    with the new field NaN where the old schema lacks it. Unchunked, the fast path streams the records."""
    from mcap.writer import Writer
    from mcap_ros2._dynamic import serialize_dynamic

    path = tmp_path / "schema_change.mcap"
    n = 120
    q = np.random.default_rng(3).normal(size=(n, 4)).astype(np.float32)
    old = [i < 60 or (i < 90 and i % 2 == 0) for i in range(n)]  # overlap: the two channels interleave
    with open(path, "wb") as g:
        w = Writer(g, use_chunking=chunked)
        w.start(profile="ros2", library="indicial tests")
        channels = {}
        for version, text in ((1, _ATTITUDE_V1), (2, _ATTITUDE_V2)):
            sid = w.register_schema("px4_msgs/msg/VehicleAttitude", "ros2msg", text.encode())
            encode = serialize_dynamic("px4_msgs/msg/VehicleAttitude", text)["px4_msgs/msg/VehicleAttitude"]
            channels[version] = (w.register_channel("/fmu/out/vehicle_attitude", "cdr", sid), encode)
        for i in range(n):
            cid, encode = channels[1 if old[i] else 2]
            msg = {"timestamp": 1_000_000 + 10_000 * i, "q": q[i].tolist()}
            if not old[i]:
                msg["quat_reset_counter"] = i % 7
            w.add_message(cid, log_time=10_000_000 * i, data=encode(msg), publish_time=10_000_000 * i, sequence=i)
        w.finish()
    fast, ref = both(path)
    assert_identical(fast, ref)
    att = fast.topics["vehicle_attitude"]
    np.testing.assert_array_equal(att.columns["timestamp"], 1_000_000 + 10_000 * np.arange(n))
    for k in range(4):
        np.testing.assert_array_equal(att.columns[f"q[{k}]"], q[:, k].astype(float))
    counter = att.columns["quat_reset_counter"]
    assert np.isnan(counter[old]).all()
    np.testing.assert_array_equal(counter[~np.asarray(old)], [i % 7 for i in range(n) if not old[i]])
    assert not fast.issues


# --- MCAP JSON: the msgspec batch decoder against json.loads + flatten -------------------------

_JSON_TOPIC = "/fmu/out/airflow_aoa"  # a preset topic: read by default


def _clean_rows(n: int) -> list[str]:
    rng = np.random.default_rng(11)
    return [f'{{"timestamp": {1000 * i}, "aoa_rad": {rng.normal()!r}, "valid": {i % 2}, '
            f'"xyz": [{rng.normal()!r}, {i}, {rng.normal()!r}], "flag": {"true" if i % 3 else "false"}}}'
            for i in range(n)]


def _json_mcap(path: Path, payloads: list[str], *, chunked: bool = True) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as g:
        w = Writer(g, use_chunking=chunked)
        w.start(profile="", library="indicial tests")
        sid = w.register_schema("px4_msgs/msg/AirflowAoa", "jsonschema", b"{}")
        cid = w.register_channel(_JSON_TOPIC, "json", sid)
        for i, text in enumerate(payloads):
            w.add_message(cid, log_time=1_000_000 * i, data=text.encode(), publish_time=1_000_000 * i, sequence=i)
        w.finish()
    return path


def _hostile_rows() -> dict[str, list[str]]:
    clean = _clean_rows(40)

    def at(i: int, text: str) -> list[str]:
        return clean[:i] + [text] + clean[i + 1:]

    return {
        "missing field": at(7, '{"timestamp": 7000, "valid": 1, "xyz": [0.5, 7, 0.25], "flag": true}'),
        "extra field": at(9, clean[9][:-1] + ', "extra": 3.5}'),
        "string for a number": at(5, clean[5].replace('"valid": 1', '"valid": "1"')),
        "string array element": at(5, clean[5].replace('"xyz": [', '"xyz": ["a", ')),
        "null": at(3, clean[3].replace('"valid": 1', '"valid": null')),
        "nested object": at(12, clean[12].replace('"valid": 0', '"valid": {"a": 1, "b": [2.5]}')),
        "nested first row": at(0, '{"timestamp": 0, "aoa_rad": {"value": 0.1}, "valid": 1, "xyz": [1, 2, 3], '
                                  '"flag": true}'),
        "NaN token": at(4, clean[4].replace('"valid": 0', '"valid": NaN')),
        "Infinity tokens": at(6, clean[6].replace('"valid": 0', '"valid": -Infinity')
                              .replace('"timestamp": 6000', '"timestamp": Infinity')),
        "unicode escapes": [r.replace('"timestamp"', '"\\u0074imestamp"').replace('"flag"', '"fl\\u00e4g"')
                            for r in clean],
        "ragged array": at(8, clean[8].replace('"xyz": [', '"xyz": [9.5, ')),
        "array for a number": at(8, clean[8].replace('"valid": 0', '"valid": [0]')),
        "number for an array": at(8, clean[8].split('"xyz"')[0] + '"xyz": 4, "flag": true}'),
        "duplicate key": at(10, clean[10][:-1] + ', "valid": 2.5}'),
        "keys reordered": at(11, '{"flag": false, "xyz": [1.5, 2, 3.5], "valid": 1, "aoa_rad": 0.5, '
                                 '"timestamp": 11000}'),
        "integer beyond int64": at(13, clean[13].replace('"valid": 1', f'"valid": {2 ** 70}')),
        "integer beyond int63": at(13, clean[13].replace('"valid": 1', f'"valid": {2 ** 63}')),
        "huge exponent": at(14, clean[14].replace('"valid": 0', '"valid": 1e400')),
        "ints then a float": at(39, clean[39].replace('"valid": 1', '"valid": 1.5')),
        "bool then an int": [r.replace('"flag": false', '"flag": 2') for r in clean],
        "empty objects": ["{}"] * 5,
        "not an object": at(2, "[1, 2, 3]"),
    }


@pytest.mark.parametrize("case", list(_hostile_rows()))
def test_mcap_json_hostile_payloads_equal_the_reference(tmp_path: Path, case: str) -> None:
    """Every departure from flat numeric JSON gives what ``json.loads`` + ``flatten`` give
    (NaN where a row lacks a key, no column for strings, ``a.b`` for nested objects)."""
    path = _json_mcap(tmp_path / "hostile.mcap", _hostile_rows()[case])
    fast, ref = both(path)
    assert_identical(fast, ref)


@pytest.mark.parametrize("batch", [1, 7, 1 << 15])
@pytest.mark.parametrize("chunked", [True, False], ids=["indexed", "streamed"])
def test_mcap_json_batches_equal_the_reference(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, batch: int,
                                               chunked: bool) -> None:
    """Batches joined by concatenation promote as one ``np.asarray`` of the column would (an
    integer column that turns float in the last batch, booleans that turn integer)."""
    from indicial.ingest.formats.mcap import decode

    monkeypatch.setattr(decode, "JSON_BATCH", batch)
    rows = _clean_rows(40)
    rows[39] = rows[39].replace('"valid": 1', '"valid": 1.5').replace('"flag": false', '"flag": 3')
    path = _json_mcap(tmp_path / f"batches-{chunked}.mcap", rows, chunked=chunked)
    fast, ref = both(path)
    assert_identical(fast, ref)
    cols = fast.topics["airflow_aoa"].columns
    assert cols["valid"].dtype == np.float64 and cols["xyz[1]"].dtype == np.int64 and cols["flag"].dtype == np.int64


def test_mcap_json_decoder_answers_for_flat_numeric_rows() -> None:
    """The fast decoder itself (not the general fallback) reads the clean rows and the sample log's
    channels, and gives up on the hostile ones."""
    from indicial.ingest.formats.mcap.decode import _json_columns

    rows = [r.encode() for r in _clean_rows(40)]
    cols = _json_columns(rows)
    assert cols is not None and list(cols) == ["timestamp", "aoa_rad", "valid", "xyz[0]", "xyz[1]", "xyz[2]", "flag"]
    assert cols["flag"].dtype == np.bool_ and cols["xyz[1]"].tolist() == list(range(40))
    for case in ("missing field", "extra field", "string for a number", "NaN token", "ragged array", "nested object"):
        assert _json_columns([r.encode() for r in _hostile_rows()[case]]) is None, case


@pytest.mark.parametrize("drop", [5, -1])
def test_dataflash_instances_interleaved_or_not(tmp_path: Path, drop: int) -> None:
    """Instances in a fixed pattern (IMU records made to alternate IMU0, IMU1, ...: strided
    views) and out of it (every fifth IMU record dropped: one stable sort): both equal
    pymavlink's messages grouped by instance."""
    import struct

    buf = (ROOT / "sample_logs" / "cruise_a.bin").read_bytes()
    records = _dataflash_records(buf)
    fmt_at = next(p for p, _, t in records if t == 0x80 and buf[p + 5:p + 9].rstrip(b"\0") == b"IMU")
    imu = buf[fmt_at + 3]
    assert buf[fmt_at + 9:fmt_at + 11] == b"QB"  # TimeUS then I: the sort key below
    if drop < 0:  # the IMU records alternating IMU0, IMU1, ... in the places IMU records hold
        at = [i for i, (_, _, t) in enumerate(records) if t == imu]
        by_instance = [[records[i] for i in at if struct.unpack_from("<QB", buf, records[i][0] + 3)[1] == k]
                       for k in (0, 1)]
        assert len(by_instance[0]) == len(by_instance[1])
        records = list(records)
        for i, rec in zip(at, [r for pair in zip(*by_instance) for r in pair]):
            records[i] = rec
        drop = 0
    kept, k = [], 0
    for p, n, t in records:
        if t == imu:
            k += 1
            if drop and k % drop == 0:
                continue
        kept.append(buf[p:p + n])
    path = tmp_path / "instances.bin"
    path.write_bytes(b"".join(kept))
    fast, ref = both(path)
    counts = [len(fast.topics["IMU[0]"]), len(fast.topics["IMU[1]"])]
    assert sum(counts) == k - (k // drop if drop else 0)
    assert_identical(fast, ref)
    # both readers split instances in the shared assemble(): the split is checked against
    # pymavlink's own messages grouped by I
    from indicial.ingest.ardupilot import import_mavutil

    import_mavutil()
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    truth: dict[int, list[tuple[int, float]]] = {0: [], 1: []}
    try:
        while (m := reader.recv_match(type="IMU")) is not None:
            truth[m.I].append((m.TimeUS, m.GyrY))
    finally:
        reader.close()
    for i, rows in truth.items():
        topic = fast.topics[f"IMU[{i}]"]
        assert (topic.columns["I"] == i).all()
        np.testing.assert_array_equal(topic.columns["TimeUS"], [t for t, _ in rows])
        np.testing.assert_array_equal(topic.columns["GyrY"], [g for _, g in rows])
    assert_same_channels(fast, ref)


@pytest.mark.parametrize("block", [1, 7, 1 << 15])
def test_tlog_x25_in_blocks_equals_pymavlink(monkeypatch: pytest.MonkeyPatch, block: int) -> None:
    """The block-wise CRC (rows split into X25_BLOCK blocks) against pymavlink's own x25crc."""
    from indicial.ingest.formats.tlog import read as tlog_read
    from pymavlink.generator.mavcrc import x25crc

    monkeypatch.setattr(tlog_read, "X25_BLOCK", block)
    rows = np.random.default_rng(5).integers(0, 256, size=(40, 23), dtype=np.uint8)
    truth = []
    for r in rows:
        crc = x25crc(r.tobytes())
        crc.accumulate(bytes([0x9C]))
        truth.append(crc.crc)
    np.testing.assert_array_equal(tlog_read.x25(rows, 0x9C), truth)

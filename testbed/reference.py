"""What a reader is checked against: the upstream libraries' own reads, record walks done
independently of the adapters, and the field-by-field comparisons of two reads of one log.

Shared by the format tests (tests/ingest/) and the writer tests (tests/synth/): each was a
test module importing another test module's helpers before (issue 26).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from indicial.ingest import ElevatorSetup, FlightLog, registry
from indicial.ingest.formats.mcap.topics import bridge_topic
from indicial.synth.px4 import DEFAULT_WRITE

ROOT = Path(__file__).resolve().parents[1]
#: the bundled sample logs, one or more of every format
SAMPLES = sorted(p for p in (ROOT / "sample_logs").iterdir() if p.suffix in (".bin", ".tlog", ".ulg", ".mcap"))
ELEVATOR = ElevatorSetup(throw_rad=float(np.deg2rad(25.0)), sign=1)

#: channel -> absolute tolerance of float32 storage (ULog, MCAP): half an ulp of the largest value,
#: or for angles from a float32 quaternion a few ulp of its unit components
TOL = {"q": 1e-7, "alpha": 1e-7, "de": 1e-7, "theta": 1e-6, "phi": 1e-6, "airspeed": 4e-6,
       "altitude": 1.3e-4, "rho": 1e-7}

#: the MAVLink messages the tlog writer writes for ``testbed.flights.small_flight``
TLOG_MESSAGES = ("ATTITUDE", "AOA_SSA", "SERVO_OUTPUT_RAW", "VFR_HUD", "HIGHRES_IMU", "SCALED_PRESSURE", "HEARTBEAT")
#: the MCAP writer's message encodings, and the topics it writes (PX4's uORB topics as the ROS 2 bridge names them)
MCAP_ENCODINGS = ("ros2", "json")
MCAP_BRIDGE = {bridge_topic(t) for t in DEFAULT_WRITE}


def assert_identical(fast: FlightLog, ref: FlightLog) -> None:
    """Same topics in the same order, same columns in the same order, equal values and dtypes."""
    assert (fast.format, fast.source) == (ref.format, ref.source)
    assert list(fast.topics) == list(ref.topics)
    for name, a in fast.topics.items():
        b = ref.topics[name]
        assert list(a.columns) == list(b.columns), name
        for col, x, y in [("time_s", a.time_s, b.time_s)] + [(c, a.columns[c], b.columns[c]) for c in a.columns]:
            assert x.dtype == y.dtype, f"{name}.{col}: {x.dtype} != {y.dtype}"
            np.testing.assert_array_equal(x, y, err_msg=f"{name}.{col}")
    assert dict(fast.params) == dict(ref.params)
    assert fast.messages == ref.messages
    assert (fast.issues, fast.partial) == (ref.issues, ref.partial)


def assert_same_channels(fast: FlightLog, ref: FlightLog, **kw: Any) -> None:
    ad = registry.adapter(fast.format)
    a, b = ad.canonical(fast, ELEVATOR, **kw), ad.canonical(ref, ELEVATOR, **kw)
    assert list(a) == list(b)
    for name in a:
        assert (a[name].unit, a[name].source, a[name].estimated) == (b[name].unit, b[name].source, b[name].estimated)
        np.testing.assert_array_equal(a[name].time_s, b[name].time_s, err_msg=name)
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def both(path: Path) -> tuple[FlightLog, FlightLog]:
    """The fast read and the reference read of ``path``."""
    ad = registry.adapter(registry.sniff(path))
    return ad.read(path), ad.read_reference(path)


def assert_same_log(a: FlightLog, b: FlightLog) -> None:
    """Same topics, columns, times and values (the dtypes may differ: ``assert_identical`` holds them)."""
    assert list(a.topics) == list(b.topics)
    for name in a.topics:
        ta, tb = a.topics[name], b.topics[name]
        assert list(ta.columns) == list(tb.columns), name
        np.testing.assert_array_equal(ta.time_s, tb.time_s)
        for col in ta.columns:
            np.testing.assert_array_equal(ta.columns[col], tb.columns[col], err_msg=f"{name}.{col}")
    assert dict(a.params) == dict(b.params)
    assert a.messages == b.messages
    assert (a.issues, a.partial) == (b.issues, b.partial)


def pyulog(path: Path):  # noqa: ANN201 - pyulog has no types
    """pyulog's own read of a ULog."""
    from pyulog import ULog

    return ULog(str(path))


def mcap_messages(path: Path) -> list[tuple[Any, Any, Any, Any]]:
    """The mcap library's decoded messages of a file (CRCs checked): (schema, channel, message, decoded)."""
    from indicial.ingest.formats.mcap.decode import JsonDecoderFactory
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory(), JsonDecoderFactory()])
        return list(reader.iter_decoded_messages())


def tlog_records(buf: bytes) -> list[tuple[int, int]]:
    """(offset, length) of each record of a clean tlog, walked independently of the adapter."""
    out, pos = [], 0
    while pos < len(buf):
        length = 8 + (12 + buf[pos + 9] if buf[pos + 8] == 0xFD else 8 + buf[pos + 9])
        out.append((pos, length))
        pos += length
    return out



"""The numpy ULog reader against pyulog, field by field, on every sample and real ULog.

``read.parse_numpy`` must give what ``pyulog.ULog`` gives for the same topics: the same
subscriptions in the same order, every field with the same dtype and the same bytes (NaN
payloads included), the same dropouts (and the timestamps pyulog stamps them with), logged
and tagged strings, parameters and parameter changes. The record walk is checked against
the plain one-record-at-a-time walk, also on cut files and appended-data segments; files
the numpy reader declines (damage) must read exactly as the guarded pyulog reader reads them.
"""

from __future__ import annotations

import random
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest.formats.ulog import read as ulog_read
from indicial.ingest.formats.ulog.data import _MAX_EXPANDED, walk, walk_fast
from indicial.ingest.formats.ulog.messages import NotClean, definitions

from testbed.reference import assert_identical

pytest.importorskip("pyulog")

ROOT = Path(__file__).resolve().parents[2]
REAL = ROOT.parent / "shared" / "real_logs" / "px4"
LOGS = sorted((ROOT / "sample_logs").glob("*.ulg")) + (sorted(REAL.glob("*.ulg")) if REAL.is_dir() else [])
TOPIC_SETS = {"wanted": None, "all": "all"}


def _pyulog(path: Path, topics: object):  # noqa: ANN202 - pyulog has no types
    from pyulog import ULog

    return ULog(str(path), message_name_filter_list=ulog_read._wanted(topics))  # type: ignore[arg-type]


def _parsed(path: Path, topics: object):  # noqa: ANN202
    buf, fields = ulog_read._load_checked(path)
    return ulog_read.parse_numpy(buf, topics, fields)  # type: ignore[arg-type]


def assert_same_as_pyulog(path: Path, topics: object) -> None:
    ours, ref = _parsed(path, topics), _pyulog(path, topics)
    key = [(d.name, d.multi_id, d.msg_id) for d in ours.data]
    assert key == [(d.name, d.multi_id, d.msg_id) for d in ref.data_list]
    for a, b in zip(ours.data, ref.data_list):
        assert list(a.records.dtype.names) == list(b.data), a.name
        for field, y in b.data.items():
            x = a.records[field]
            assert x.dtype == y.dtype, f"{a.name}.{field}: {x.dtype} != {y.dtype}"
            assert x.tobytes() == y.tobytes(), f"{a.name}[{a.multi_id}].{field} differs"
    assert [(d.timestamp, d.duration) for d in ours.dropouts] == [(d.timestamp, d.duration) for d in ref.dropouts]
    assert ([(m.timestamp, m.level, m.message) for m in ours.logged]
            == [(m.timestamp, m.log_level, m.message) for m in ref.logged_messages])
    assert ({k: [(m.timestamp, m.level, m.tag, m.message) for m in ms] for k, ms in ours.tagged.items()}
            == {k: [(m.timestamp, m.log_level, m.tag, m.message) for m in ms]
                for k, ms in ref.logged_messages_tagged.items()})
    assert list(ours.tagged) == list(ref.logged_messages_tagged)
    assert ours.changed_parameters == ref.changed_parameters
    assert dict(ours.initial_parameters) == ref.initial_parameters
    assert not ref.file_corruption


def test_every_log_is_here() -> None:
    names = {p.name for p in LOGS}
    assert "cruise_c.ulg" in names
    if REAL.is_dir():  # one with appended data, one with tagged logging, dropouts in others
        assert {"sample_appended_multiple.ulg", "sample_logging_tagged_and_default_params.ulg"} <= names
        assert len(names) == 6


@pytest.mark.parametrize("topics", TOPIC_SETS.values(), ids=TOPIC_SETS)
@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.name)
def test_numpy_reader_equals_pyulog_field_by_field(path: Path, topics: object) -> None:
    assert_same_as_pyulog(path, topics)


@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.name)
def test_read_equals_reference_on_every_topic(path: Path) -> None:
    """The FlightLog of every topic, through the adapter, equals pyulog's (read_reference)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean log: no issue to warn of
        fast = ulog_read.read(path, topics="all")
    from indicial.ingest.formats.ulog.reference import read_reference

    assert_identical(fast, read_reference(path, topics="all"))


def test_the_real_logs_hold_what_the_reader_must_handle() -> None:
    if not REAL.is_dir():
        pytest.skip("no real logs")
    appended = _pyulog(REAL / "sample_appended_multiple.ulg", "all")
    assert appended.has_data_appended and len(appended._appended_offsets) == 3
    assert _parsed(REAL / "sample_logging_tagged_and_default_params.ulg", "all").tagged
    assert _parsed(REAL / "sample.ulg", "all").dropouts and _parsed(REAL / "sample.ulg", None).changed_parameters


def test_sample_log_small_is_a_short_log_read_to_its_last_byte() -> None:
    """Its streams cover about 6.5 s because the log does: the file header starts at 20.3 s,
    every topic logged more than once lies within 19.4-26.9 s, and reading ends at the last
    byte without corruption (a few topics latched once carry other stamps, mission 1194 s)."""
    path = REAL / "sample_log_small.ulg"
    if not path.exists():
        pytest.skip("no real logs")
    parsed = _parsed(path, "all")
    assert parsed.complete_end == path.stat().st_size
    assert struct.unpack_from("<Q", path.read_bytes(), 8)[0] == 20_309_082
    periodic = [d.records["timestamp"] for d in parsed.data if d.records.size > 1]
    assert len(periodic) > 50
    assert 19.4e6 < min(int(t[0]) for t in periodic) and max(int(t[-1]) for t in periodic) < 26.9e6


@pytest.mark.parametrize("path", LOGS, ids=lambda p: p.name)
def test_fast_walk_equals_the_plain_walk(path: Path) -> None:
    buf = path.read_bytes()
    start = definitions(buf).data_start
    rng = random.Random(path.name)
    cuts = [len(buf), len(buf) - 1, len(buf) - 4, start + 3, start + 1] + [rng.randrange(start, len(buf))
                                                                            for _ in range(4)]
    for cut in cuts:
        b = buf[:cut]
        for until in (cut, rng.randrange(start, cut + 1), start + 2):
            slow = walk(b, start, until)
            fast = walk_fast(b, np.frombuffer(b, np.uint8), start, until)
            assert fast[0].tolist() == slow[0] and fast[1:] == slow[1:], (cut, until)


def test_expansion_limit_is_the_guarded_readers() -> None:
    assert _MAX_EXPANDED == ulog_read._MAX_SUBSCRIBED_FIELDS


# --- edits of a clean log: what the numpy reader keeps, what it leaves to pyulog -------------------


def _records(buf: bytes, start: int) -> list[tuple[int, int, int]]:
    """(offset, size, type) of each data-section message (an independent walk)."""
    out, pos = [], start
    while pos + 3 <= len(buf):
        size, kind = struct.unpack_from("<HB", buf, pos)
        out.append((pos, size, kind))
        pos += 3 + size
    return out


def _edit(tmp_path: Path, name: str, edit) -> Path:  # noqa: ANN001
    buf = (ROOT / "sample_logs" / "cruise_c.ulg").read_bytes()
    start = definitions(buf).data_start
    recs = [buf[p:p + 3 + n] for p, n, _ in _records(buf, start)]
    path = tmp_path / name
    path.write_bytes(buf[:start] + b"".join(edit(recs)))
    return path


def _subscription(rec: bytes) -> tuple[int, int, str] | None:
    if rec[2] != ord("A"):
        return None
    return rec[3], struct.unpack_from("<H", rec, 4)[0], rec[6:].decode()


def _resubscribe(recs: list[bytes]) -> list[bytes]:
    """vehicle_attitude subscribed again (same msg_id) half way: pyulog keeps only what follows."""
    sub = next(r for r in recs if (s := _subscription(r)) and s[2] == "vehicle_attitude")
    half = len(recs) // 2
    return recs[:half] + [sub] + recs[half:]


def _second_instance(recs: list[bytes]) -> list[bytes]:
    """A multi_id 1 instance of vehicle_attitude under a new msg_id, each record repeated there."""
    sub = next(r for r in recs if (s := _subscription(r)) and s[2] == "vehicle_attitude")
    msg_id = struct.unpack_from("<H", sub, 4)[0]
    out = []
    for r in recs:
        out.append(r)
        if r is sub:
            out.append(r[:3] + bytes([1]) + struct.pack("<H", 77) + r[6:])
        elif r[2] == ord("D") and struct.unpack_from("<H", r, 3)[0] == msg_id:
            out.append(r[:3] + struct.pack("<H", 77) + r[5:])
    return out


def _dropouts(recs: list[bytes]) -> list[bytes]:
    """Dropouts ('O') and an unknown message type every 500 records."""
    out = []
    for i, r in enumerate(recs):
        out.append(r)
        if i % 500 == 250:
            out += [struct.pack("<HBH", 2, ord("O"), 40 + i % 7), struct.pack("<HB", 4, ord("X")) + b"abcd"]
    return out


@pytest.mark.parametrize("edit", [_resubscribe, _second_instance, _dropouts], ids=lambda f: f.__name__[1:])
def test_edited_logs_read_by_numpy_equal_pyulog(tmp_path: Path, edit) -> None:  # noqa: ANN001
    path = _edit(tmp_path, "edited.ulg", edit)
    for topics in TOPIC_SETS.values():
        assert_same_as_pyulog(path, topics)
    assert_identical(ulog_read.read(path), ulog_read.read_pyulog(path))


def test_numpy_reader_declines_what_pyulog_calls_corrupt(tmp_path: Path) -> None:
    """Data before its subscription, a data message of the wrong size, sync bytes inside an
    unknown message: pyulog flags corruption (and resyncs), so the numpy reader declines."""
    def orphan(recs: list[bytes]) -> list[bytes]:
        first_id = _subscription(recs[0])[1]  # type: ignore[index]
        other = next(r for r in recs if r[2] == ord("D") and struct.unpack_from("<H", r, 3)[0] != first_id)
        return recs[:1] + [other] + recs[1:]

    def short(recs: list[bytes]) -> list[bytes]:
        i = next(i for i, r in enumerate(recs) if r[2] == ord("D") and i > 100)
        r = recs[i]
        recs[i] = struct.pack("<HB", len(r) - 4, ord("D")) + r[3:-1]
        return recs

    def sync_inside(recs: list[bytes]) -> list[bytes]:
        return recs[:300] + [struct.pack("<HB", 12, ord("X")) + b"ab" + bytes.fromhex("2f73132025 0cbb12") + b"cd"] \
            + recs[300:]

    for edit in (orphan, short, sync_inside):
        path = _edit(tmp_path, f"{edit.__name__}.ulg", edit)
        with pytest.raises(NotClean):
            _parsed(path, None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert_identical(ulog_read.read(path), ulog_read.read_pyulog(path))


def test_damaged_mutants_read_as_the_guarded_pyulog_reader(tmp_path: Path) -> None:
    """Random byte edits of the head of a log: whichever reader ``read`` takes, it gives what
    the guarded pyulog reader gives (issues included), or the same error."""
    from indicial.ingest import IngestError

    clean = (ROOT / "sample_logs" / "cruise_c.ulg").read_bytes()[:60_000]
    start = definitions(clean).data_start
    rng = random.Random(15)
    took_numpy = 0
    for i in range(40):
        d = bytearray(clean)
        for _ in range(rng.randint(1, 3)):
            at = rng.randrange(start, len(d))
            d[at] = rng.choice([0, 0x44, 0x41, 0x4F, 0xFF, rng.randrange(256)])
        path = tmp_path / f"m{i}.ulg"
        path.write_bytes(bytes(d[:rng.randrange(len(d) - 500, len(d) + 1)]))
        outcomes = []
        for reader in (ulog_read.read, ulog_read.read_pyulog):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    outcomes.append(reader(path))
                except IngestError as e:
                    outcomes.append(str(e))
        if isinstance(outcomes[0], str):
            assert outcomes[0] == outcomes[1]
        else:
            assert_identical(*outcomes)
        try:
            _parsed(path, None)
            took_numpy += 1
        except NotClean:
            pass
    assert 0 < took_numpy < 40  # both paths were exercised


def test_walk_declines_files_that_would_cost_it_memory(tmp_path: Path) -> None:
    """A tail of bytes 'D', or of 210,000 empty sync messages: the walk would hold arrays many
    times the file (pyulog walks them in constant memory), so such files go to pyulog."""
    head = (ROOT / "sample_logs" / "cruise_c.ulg").read_bytes()[:20_000]
    recs = _records(head, definitions(head).data_start)
    head = head[:recs[-2][0]]  # whole messages only
    for name, tail in (("dense", b"D" * 200_000), ("syncs", struct.pack("<HB", 0, ord("S")) * 210_000)):
        path = tmp_path / f"{name}.ulg"
        path.write_bytes(head + tail)
        with pytest.raises(NotClean):
            _parsed(path, None)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            assert_identical(ulog_read.read(path), ulog_read.read_pyulog(path))


@pytest.mark.parametrize("repeat", [3, 4, 200])
@pytest.mark.parametrize("topics", TOPIC_SETS.values(), ids=TOPIC_SETS)
def test_subscription_budget_gives_the_guarded_readers_error(tmp_path: Path, repeat: int, topics: object) -> None:
    """Repeated subscriptions to a 65528-field format: the numpy reader stops where the guarded
    reader would stop pyulog (same message, same offset), without running pyulog to it."""
    from indicial.ingest import DamagedLog

    from testbed.hostile import ulog_crafted

    path = tmp_path / "subs.ulg"
    path.write_bytes(ulog_crafted([b"b:uint64_t timestamp;uint8_t[65527] y;"], b"b", repeat=repeat))
    outcomes = []
    for reader in (ulog_read.read, ulog_read.read_pyulog):
        try:
            reader(path, topics=topics)  # type: ignore[arg-type]
            outcomes.append(None)
        except DamagedLog as e:
            outcomes.append((str(e), e.offset))
    assert outcomes[0] == outcomes[1]
    assert (outcomes[0] is None) == (repeat == 3)  # 4 expansions fit the budget, 5 do not

"""Hostile logs: every known attack vector ends as a named error or a flagged partial log, within
the child's time and memory limits (``bounded``);
``open_log_bounded`` contains what the readers cannot; nothing read from a file reaches ``eval``."""

from __future__ import annotations

import ast
import os
import signal
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import DamagedLog, FlightLog, IngestError, ReadOptions, open_log
from indicial.ingest.bounded import open_log_bounded
from indicial.ingest.formats.mcap import ADAPTER as mcap_file

from testbed.hostile import (
    SEEDS,
    SUFFIX,
    VECTORS,
    Vector,
    df_unknown_type_mid_file,
    record_starts,
    seed,
    tlog_swallowing_length,
)
from testbed.reference import assert_same_log

HANG_S = 30.0  # only a reader that was not stopped gets near this: no speed is asserted
INGEST = Path(__file__).parents[2] / "ingest"


def address_space_now() -> int:
    """This process's mapped address space [bytes] (what a forked child starts with)."""
    return int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")


def bounded(path: Path, **options: object) -> FlightLog:
    """``open_log`` in a child with 20 s and 1.5 GiB to spare: a regression fails, not hangs."""
    limits = {"timeout_s": 20.0, "max_memory_bytes": address_space_now() + 3 * 2**29, **options}
    return open_log_bounded(path, **limits)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def clean(tmp_path_factory: pytest.TempPathFactory) -> dict[str, FlightLog]:
    """Each seed as read when undamaged."""
    folder = tmp_path_factory.mktemp("seeds")
    out = {}
    for name in SEEDS:
        path = folder / f"{name}{SUFFIX[name]}"
        path.write_bytes(seed(name))
        out[name] = open_log(path)
    return out


# --- every vector: a named error, a flagged partial log, or a log read by its content ------------


@pytest.mark.parametrize("vector", VECTORS, ids=lambda v: v.name)
def test_vector_gives_its_outcome(vector: Vector, tmp_path: Path) -> None:
    """Read in a child with 20 s and 1.5 GiB to spare: a vector that hangs or hogs fails as "took
    longer" or "needed more memory", which matches no expected outcome."""
    path = vector.make(tmp_path)
    if vector.outcome == "error":
        with pytest.raises(vector.error, match=vector.match) as err:
            bounded(path)
        assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
    elif vector.outcome == "partial":
        with pytest.warns(UserWarning, match=vector.match) as caught:
            log = bounded(path)
        assert log.partial and log.issues and len(caught) == 1
    else:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log = bounded(path)
        assert not log.partial
        said = "; ".join(i.message for i in log.issues) or log.format
        assert vector.match in said, said
        assert len(caught) == (1 if log.issues else 0)


def test_every_vector_of_log_formats_md_has_a_fixture() -> None:
    names = {v.name for v in VECTORS}
    listed = {"df-fmt-length-2", "df-fmt-length-mismatch", "df-unknown-type", "df-truncated", "df-flipped-bit",
              "tlog-length-swallows-next", "tlog-garbage", "tlog-truncated", "ulog-float-3000000",
              "ulog-self-reference", "ulog-nested-huge-arrays", "ulog-bad-header-near-end", "ulog-truncated",
              "mcap-truncated", "mcap-huge-chunk", "mcap-bad-crc", "mcap-wrong-magic", "directory", "nonexistent",
              *(f"empty{s}" for s in (".bin", ".tlog", ".ulg", ".mcap")),
              *(f"16-bytes-of-{n}" for n in ("dataflash", "tlog", "ulog", "mcap-ros2"))}
    assert listed <= names, listed - names
    assert len(names) == len(VECTORS)


# --- what the partial logs still hold ---------------------------------------------------------------


def _read(path: Path) -> FlightLog:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return open_log(path)


def test_unknown_type_mid_file_loses_no_later_message(tmp_path: Path, clean: dict[str, FlightLog]) -> None:
    path = tmp_path / "unknown.bin"
    path.write_bytes(df_unknown_type_mid_file())
    log, full = _read(path), clean["dataflash"]
    assert [i.kind for i in log.issues] == ["corrupt"] and log.issues[0].offset == record_starts("dataflash")[
        len(record_starts("dataflash")) // 2]
    assert list(log.topics) == list(full.topics)
    for name, topic in full.topics.items():
        assert len(log.topics[name]) == len(topic), name  # the walk resynchronised on the very next record
        np.testing.assert_array_equal(log.topics[name].time_s, topic.time_s)


def test_lying_length_is_caught_by_the_crc(tmp_path: Path, clean: dict[str, FlightLog]) -> None:
    path = tmp_path / "swallow.tlog"
    path.write_bytes(tlog_swallowing_length())
    log, full = _read(path), clean["tlog"]
    (issue,) = log.issues
    assert "bad CRC" in issue.message and log.partial
    lost = sum(len(t) for t in full.topics.values()) - sum(len(t) for t in log.topics.values())
    assert 1 <= lost <= 2  # the lying packet and (when it is a wanted type) the one it swallowed


def test_bad_crc_is_what_catches_the_flip(tmp_path: Path) -> None:
    vector = next(v for v in VECTORS if v.name == "mcap-bad-crc")
    path = vector.make(tmp_path)
    log = _read(path)
    unchecked = mcap_file.read(path, options=ReadOptions(validate_crcs=False))  # the flip is invisible without the CRC
    assert log.partial and not unchecked.issues
    n, m = len(log.topics["vehicle_angular_velocity"]), len(unchecked.topics["vehicle_angular_velocity"])
    assert 0.8 < n / m < 1


@pytest.mark.parametrize("name", ["dataflash", "tlog", "ulog", "mcap-ros2"])
def test_truncation_keeps_the_first_half(name: str, tmp_path: Path, clean: dict[str, FlightLog]) -> None:
    path = tmp_path / f"half{SUFFIX[name]}"
    path.write_bytes(seed(name)[:len(seed(name)) // 2 + 1])
    log = _read(path)
    assert log.partial and log.issues
    kept = sum(len(t) for t in log.topics.values()) / sum(len(t) for t in clean[name].topics.values())
    assert 0.3 < kept < 0.7, kept


def test_a_misnamed_log_is_read_by_its_content(tmp_path: Path, clean: dict[str, FlightLog]) -> None:
    path = tmp_path / "really_ulog.bin"
    path.write_bytes(seed("ulog"))
    log = open_log(path)
    assert log.format == "ulog"
    assert_same_log(log, clean["ulog"])


# --- open_log_bounded ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", SEEDS)
def test_bounded_returns_what_open_log_returns(name: str, tmp_path: Path) -> None:
    path = tmp_path / f"seed{SUFFIX[name]}"
    path.write_bytes(seed(name))
    log = open_log_bounded(path)
    assert_same_log(log, open_log(path))
    assert (log.format, log.source) == (open_log(path).format, str(path))
    assert not log.topics[next(iter(log.topics))].time_s.flags.writeable


def test_bounded_passes_on_the_damage_warning(tmp_path: Path) -> None:
    path = tmp_path / "cut.tlog"
    path.write_bytes(seed("tlog")[:len(seed("tlog")) // 2])
    with pytest.warns(UserWarning, match="cut after"):
        log = open_log_bounded(path)
    with pytest.warns(UserWarning, match="cut after"):
        assert_same_log(log, open_log(path))


def test_bounded_raises_the_readers_error_unchanged(tmp_path: Path) -> None:
    path = tmp_path / "fmt.bin"
    path.write_bytes(next(v for v in VECTORS if v.name == "df-fmt-length-2").make(tmp_path).read_bytes())
    with pytest.raises(DamagedLog) as inside:
        open_log(path)
    with pytest.raises(DamagedLog) as outside:
        open_log_bounded(path)
    assert (str(outside.value), outside.value.offset, outside.value.path) == (
        str(inside.value), inside.value.offset, inside.value.path)


def _sleep(path: Path) -> FlightLog:
    time.sleep(60)
    raise AssertionError("not killed")


def test_bounded_kills_a_reader_that_hangs(tmp_path: Path) -> None:
    start = time.perf_counter()
    with pytest.raises(DamagedLog, match=r"took longer than 0\.5 s \(killed\)"):
        open_log_bounded(tmp_path / "any.bin", timeout_s=0.5, reader=_sleep)
    assert time.perf_counter() - start < HANG_S  # killed, not waited for: the reader sleeps 60 s


def _hog(path: Path) -> FlightLog:
    blocks = []
    while True:
        blocks.append(bytearray(32 << 20))


def test_bounded_stops_a_reader_that_hogs_memory(tmp_path: Path) -> None:
    start = time.perf_counter()
    with pytest.raises(DamagedLog, match="needed more than .* of memory"):
        open_log_bounded(tmp_path / "any.bin", max_memory_bytes=address_space_now() + 2**28, reader=_hog)
    assert time.perf_counter() - start < HANG_S  # stopped at its limit, not left to run


def test_bounded_reports_memory_an_adapter_wrapped(tmp_path: Path) -> None:
    def wrapped(path: Path) -> FlightLog:
        try:
            np.ones(2**40)
        except MemoryError as err:
            raise DamagedLog(path, "pyulog cannot read it: Unable to allocate") from err
        raise AssertionError("allocated a TiB")

    with pytest.raises(DamagedLog, match=r"needed more than [0-9.]+ GiB of memory"):
        open_log_bounded(tmp_path / "any.ulg", max_memory_bytes=max(2**30, address_space_now() + 2**28),
                         reader=wrapped)


def _crash(signum: int) -> None:
    import faulthandler

    faulthandler.disable()  # pytest's handler would print the child's stack: the crash is the point here
    os.kill(os.getpid(), signum)


@pytest.mark.parametrize(("end", "match"), [
    (lambda: _crash(signal.SIGSEGV), "killed by SIGSEGV"),
    (lambda: os.kill(os.getpid(), signal.SIGKILL), "killed by SIGKILL"),
    (lambda: os._exit(3), "exited with status 3 without a result"),
])
def test_bounded_names_how_the_reader_died(tmp_path: Path, end: object, match: str) -> None:
    with pytest.raises(DamagedLog, match=match):
        open_log_bounded(tmp_path / "any.bin", reader=lambda path: end())  # type: ignore[operator]


def test_bounded_passes_on_a_bug_as_itself(tmp_path: Path) -> None:
    with pytest.raises(ZeroDivisionError) as err:
        open_log_bounded(tmp_path / "any.bin", reader=lambda path: 1 // 0)
    assert "raised in the reading process" in err.value.__notes__[0]


@pytest.mark.parametrize(("options", "match"), [
    ({"timeout_s": 0}, "timeout_s=0"), ({"timeout_s": float("nan")}, "timeout_s=nan"),
    ({"max_memory_bytes": 0}, "max_memory_bytes=0"), ({"max_memory_bytes": 1.5e9}, "max_memory_bytes=1500000000.0"),
])
def test_bounded_rejects_bad_limits(tmp_path: Path, options: dict[str, float], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        open_log_bounded(tmp_path / "any.bin", **options)  # type: ignore[arg-type]


def test_bounded_errors_for_missing_paths_and_directories(tmp_path: Path) -> None:
    with pytest.raises(IngestError, match="no such file"):
        open_log_bounded(tmp_path / "missing.mcap")
    with pytest.raises(IngestError, match="is a directory"):
        open_log_bounded(tmp_path)


# --- nothing read from a file reaches eval -----------------------------------------------------------


def _calls(tree: ast.AST) -> list[ast.Call]:
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)]


def _name(call: ast.Call) -> str:
    func = call.func
    return func.id if isinstance(func, ast.Name) else func.attr if isinstance(func, ast.Attribute) else ""


def _evaluates(call: ast.Call) -> bool:
    """A call of the builtins that run code: eval, exec, compile (bare or as ``builtins.x``)."""
    if isinstance(call.func, ast.Name):
        return call.func.id in ("eval", "exec", "compile", "__import__")
    return (isinstance(call.func, ast.Attribute) and call.func.attr in ("eval", "exec")) or (
        _name(call) == "compile" and isinstance(call.func, ast.Attribute)
        and isinstance(call.func.value, ast.Name) and call.func.value.id == "builtins")


@pytest.mark.parametrize("module", sorted(INGEST.rglob("*.py")), ids=lambda p: str(p.relative_to(INGEST)))
def test_ingest_never_evaluates_file_contents(module: Path) -> None:
    calls = _calls(ast.parse(module.read_text(), filename=str(module)))
    assert not [c.lineno for c in calls if _evaluates(c)]
    for call in (c for c in calls if _name(c) == "recv_match"):
        # recv_match(condition, ...) evaluates ``condition`` with eval: only type= may be given
        assert not call.args and {k.arg for k in call.keywords} <= {"type", "blocking", "timeout"}, call.lineno


def test_the_checks_see_what_they_look_for() -> None:
    calls = _calls(ast.parse("log.recv_match('ATTITUDE.pitch > 0')\nlog.recv_match(condition=c)\n"))
    assert all(c.args or any(k.arg == "condition" for k in c.keywords) for c in calls) and len(calls) == 2
    found = [_evaluates(c) for c in _calls(ast.parse("eval(s)\nexec(s)\nbuiltins.eval(s)\nre.compile(s)\n"))]
    assert found == [True, True, True, False]

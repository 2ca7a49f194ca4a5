"""Hostile logs: every known attack vector ends as a named error or a flagged partial log, within a
time and a memory limit (``testbed.contained``); nothing read from a file reaches ``eval``. What the
readers cannot contain, the batch's workers do (their time and memory limits: test_worker_pool.py)."""

from __future__ import annotations

import ast
import warnings
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import FlightLog, ReadOptions, open_log
from indicial.ingest.formats.mcap import ADAPTER as mcap_file

from testbed.contained import capped_memory, with_timeout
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

INGEST = Path(__file__).parents[2] / "ingest"


def read_contained(path: Path) -> FlightLog:
    """``open_log`` with 20 s and 1.5 GiB to spare: a regression fails, not hangs or swaps the machine."""
    read: list[FlightLog] = []
    with capped_memory(3 * 2**29):
        raised = with_timeout(lambda: read.append(open_log(path)), timeout=20.0)
    if raised is not None:
        raise raised
    return read[0]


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
    """Read with 20 s and 1.5 GiB to spare: a vector that hangs or hogs fails as "still running" or a
    MemoryError, which matches no expected outcome."""
    path = vector.make(tmp_path)
    if vector.outcome == "error":
        with pytest.raises(vector.error, match=vector.match) as err:
            read_contained(path)
        assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
    elif vector.outcome == "partial":
        with pytest.warns(UserWarning, match=vector.match) as caught:
            log = read_contained(path)
        assert log.partial and log.issues and len(caught) == 1
    else:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log = read_contained(path)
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

"""Local workers are long-lived: one forked process serves many logs in turn (one fork and one
import of the format libraries per worker, not per log), and a log that kills or hangs its
worker costs only itself: the next logs go to a fresh worker and give the rows they give alone."""

from __future__ import annotations

import os
from pathlib import Path

import pandas as pd
import pytest
from indicial.ingest.registry import find_logs
from indicial.model import Aircraft
from indicial.pipeline import batch, isolation, store
from indicial.pipeline.settings import Settings

from testbed import kill_points as kp

N_LOGS = 6


@pytest.fixture(scope="module")
def logs(tmp_path_factory) -> list[Path]:
    return find_logs([kp.write_campaign(tmp_path_factory.mktemp("pool"), N_LOGS, seed=700)])


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft.preset("paper-table3")


def _record_pids(monkeypatch, record: Path, *, crash: str = "", hang: str = "") -> None:
    """Each worker notes its pid and the log it takes; ``crash`` dies as a segfault would, ``hang`` hangs."""
    from indicial.pipeline.identify import identify_log as real

    def recorded(path, *a, **k):
        name = Path(path).name
        with record.open("a") as fh:
            fh.write(f"{os.getpid()} {name}\n")
        if name == crash:
            os._exit(9)
        if name == hang:
            import time
            time.sleep(60)
        return real(path, *a, **k)

    monkeypatch.setattr(batch, "identify_log", recorded)  # the fork copies the patch into the workers


def _pids(record: Path) -> dict[str, int]:
    return {name: int(pid) for pid, name in (line.split() for line in record.read_text().splitlines())}


def _alone(path: str, aircraft: Aircraft, digest: str) -> pd.DataFrame:
    """The rows of one log identified in this process, with no worker involved."""
    from indicial.pipeline.identify import identify_log

    return pd.DataFrame(list(identify_log(path, aircraft, Settings()).rows(digest)))


def test_one_worker_serves_many_logs_and_is_recycled(logs, aircraft, tmp_path, monkeypatch):
    record = tmp_path / "pids"
    _record_pids(monkeypatch, record)
    res = batch.run_batch(logs, aircraft, tmp_path / "one", jobs=1)
    assert all(o.ok for o in res.outcomes)
    served = _pids(record)
    assert len(served) == N_LOGS and len(set(served.values())) == 1  # one fork for all six logs
    assert os.getpid() not in served.values()

    record.unlink()
    monkeypatch.setattr(isolation, "RECYCLE_AFTER", 2)
    res = batch.run_batch(logs, aircraft, tmp_path / "recycled", jobs=1)
    assert all(o.ok for o in res.outcomes)
    served = _pids(record)
    by_order = [served[Path(p).name] for p in logs]
    assert len(set(by_order)) == N_LOGS // 2  # a fresh worker every two logs
    assert all(by_order[i] == by_order[i + 1] for i in range(0, N_LOGS, 2))

    record.unlink()
    monkeypatch.setattr(isolation, "RECYCLE_AFTER", 200)
    res = batch.run_batch(logs, aircraft, tmp_path / "two", jobs=2)
    assert all(o.ok for o in res.outcomes) and len(set(_pids(record).values())) == 2


def test_a_crash_or_hang_costs_only_its_log_and_a_fresh_worker_goes_on(logs, aircraft, tmp_path, monkeypatch):
    names = [p.name for p in logs]
    record = tmp_path / "pids"
    _record_pids(monkeypatch, record, crash=names[1])
    res = batch.run_batch(logs, aircraft, tmp_path / "crash", jobs=1)
    reasons = {Path(o.path).name: o.reason for o in res.outcomes}
    assert reasons[names[1]] == "worker died (exit code 9)"
    assert all(o.ok for o in res.outcomes if Path(o.path).name != names[1])
    served = _pids(record)
    assert served[names[0]] != served[names[2]] == served[names[-1]]  # replaced once, then kept
    for o in res.outcomes:
        if o.ok:  # the logs after the crash give what they give identified alone
            got = pd.read_parquet(store.part_path(res, o, ".parquet"))
            pd.testing.assert_frame_equal(got, _alone(o.path, aircraft, res.settings_sha))

    record.unlink()
    _record_pids(monkeypatch, record, hang=names[2])
    res = batch.run_batch(logs, aircraft, tmp_path / "hang", jobs=1, timeout_s=3)
    reasons = {Path(o.path).name: o.reason for o in res.outcomes}
    assert reasons[names[2]] == "timed out after 3 s"
    assert [Path(o.path).name for o in res.outcomes] == names  # in the order given, as before
    assert sum(o.ok for o in res.outcomes) == N_LOGS - 1, reasons
    served = _pids(record)
    assert served[names[0]] == served[names[2]] != served[names[3]] == served[names[-1]]


def test_the_time_limit_is_per_log_not_per_worker(logs, aircraft, tmp_path, monkeypatch):
    """Four logs of 0.8 s each on one worker: 3.2 s in all, past the 2 s limit, but none past it alone."""
    import time

    from indicial.pipeline.identify import identify_log as real
    record = tmp_path / "pids"

    def slow(path, *a, **k):
        with record.open("a") as fh:
            fh.write(f"{os.getpid()} {Path(path).name}\n")
        time.sleep(0.8)
        return real(path, *a, **k)

    monkeypatch.setattr(batch, "identify_log", slow)
    res = batch.run_batch(logs[:4], aircraft, tmp_path / "slow", jobs=1, timeout_s=2)
    assert [o.reason for o in res.outcomes] == [""] * 4
    assert len(set(_pids(record).values())) == 1


def test_a_log_past_the_memory_limit_fails_alone_and_a_fresh_worker_goes_on(logs, aircraft, tmp_path, monkeypatch):
    """The workers' address space is capped (RLIMIT_AS, 1 GiB here beyond a worker's start): the log whose
    reading asks for 8 GiB fails in one line naming the limit, its worker is replaced, and the next log is
    identified. Without the cap the 8 GiB, never touched, would be granted and the log identified."""
    import numpy as np
    from indicial.pipeline.identify import identify_log as real

    names = [p.name for p in logs[:3]]
    record = tmp_path / "pids"

    def hog(path, *a, **k):
        with record.open("a") as fh:
            fh.write(f"{os.getpid()} {Path(path).name}\n")
        if Path(path).name == names[1]:
            held = np.empty(2**33, dtype=np.uint8)  # address space only: no page of it is written
            assert held.size
        return real(path, *a, **k)

    monkeypatch.setattr(batch, "identify_log", hog)
    res = batch.run_batch(logs[:3], aircraft, tmp_path / "memory", jobs=1, memory_limit_gib=1.0)
    reasons = {Path(o.path).name: o.reason for o in res.outcomes}
    assert reasons[names[1]].startswith("exceeded the memory limit of 1 GiB: Unable to allocate 8.00 GiB")
    assert "\n" not in reasons[names[1]]
    assert reasons[names[0]] == reasons[names[2]] == ""
    served = _pids(record)
    assert served[names[0]] == served[names[1]] != served[names[2]]  # the spent worker replaced


def test_the_memory_limit_is_checked(logs, aircraft, tmp_path, capsys):
    from indicial.pipeline.cli import ensemble as command

    from ..conftest import one_line_exit_2

    assert command.MEMORY_LIMIT_GIB == batch.DEFAULT_MEMORY_LIMIT_GIB  # the parser's copy, kept free of imports

    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="memory_limit_gib=.* must be a positive number of GiB"):
            batch.run_batch(logs[:1], aircraft, tmp_path / "bad", memory_limit_gib=bad)
    one_line_exit_2(["ensemble", logs[0], "--out", tmp_path / "cli", "--memory-limit", "0"], capsys,
                    "--memory-limit 0: allowed a positive number of GiB")


def test_a_memory_error_an_adapter_wrapped_is_the_memory_limit_too(logs, aircraft, tmp_path, monkeypatch):
    """An adapter that catches the MemoryError and raises its own DamagedLog from it: still the limit's line."""
    import numpy as np
    from indicial.ingest import DamagedLog

    def wrapped(path, *a, **k):
        try:
            np.ones(2**40)
        except MemoryError as err:
            raise DamagedLog(path, "pyulog cannot read it: Unable to allocate") from err
        raise AssertionError("allocated a TiB")

    monkeypatch.setattr(batch, "identify_log", wrapped)
    res = batch.run_batch(logs[:1], aircraft, tmp_path / "wrapped", jobs=1, memory_limit_gib=4.0)
    assert [o.reason for o in res.outcomes] == ["exceeded the memory limit of 4 GiB: pyulog cannot read it: "
                                                "Unable to allocate"]


def test_two_workers_are_both_kept_busy(monkeypatch):
    """A worker gets its next log as soon as its result is collected, not when the other one finishes too:
    8 tasks of 0.4 s (asleep: the machine's load does not matter) on 2 workers take about 4 x 0.4 s. Collected
    and then waited on, the freed worker stood idle and the batch took about 7 x 0.4 s (--jobs 2 ran as --jobs 1)."""
    import time

    def asleep(path, sha, aircraft, settings, digest, memory_limit_gib=None):
        time.sleep(0.4)
        return store.TaskOutcome(path=path, sha256=sha, ok=False, reason="asleep")

    monkeypatch.setattr(batch, "_run_task", asleep)  # the fork copies the patch into the workers
    done = []
    t0 = time.perf_counter()
    isolation.run_local([(f"log{i}", "", None, None, "", 0) for i in range(8)], 2, 60.0, 8.0,
                        lambda o, e: done.append(o), batch._in_worker)
    wall = time.perf_counter() - t0
    assert len(done) == 8 and wall < 0.7 * 8 * 0.4, f"8 tasks of 0.4 s on 2 workers took {wall:.2f} s"

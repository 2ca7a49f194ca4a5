"""Every command that reads several logs reads them through the one isolation (``pipeline.isolation``): a log
that crashes, hangs or overruns the memory limit in its worker is one failed log, the others go on; one log
is read in the command's own process, as before."""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest
from indicial.ingest import IngestError
from indicial.model import Aircraft
from indicial.pipeline.cli import main
from indicial.pipeline.identify import identify_log
from indicial.pipeline.isolation import Reader
from indicial.pipeline.settings import Settings, SettingsLogError

from ..conftest import SAMPLES

LOGS = [SAMPLES / "cruise_b.tlog", SAMPLES / "cruise_d.mcap", SAMPLES / "cruise_c.ulg"]


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft.preset("paper-table3")


def _where(path, *args):
    """The process a log is read in, and its path as given."""
    return os.getpid(), path


def test_one_worker_reads_the_logs_in_turn_and_one_log_is_read_here():
    with Reader(_where) as read:
        got = [read(p) for p in LOGS]
    assert [p for _, p in got] == LOGS  # the path as given, in the order asked
    assert len({pid for pid, _ in got}) == 1 and got[0][0] != os.getpid()
    with Reader(_where, isolated=False) as read:
        assert read(LOGS[0]) == (os.getpid(), LOGS[0])


def test_a_result_comes_back_whole_and_read_only(aircraft):
    with Reader(identify_log, aircraft, Settings()) as read:
        res = read(LOGS[0])
    here = identify_log(LOGS[0], aircraft, Settings())
    assert res.rows("d") == here.rows("d")
    e, e_here = res.maneuvers[0].estimates["unsteady"], here.maneuvers[0].estimates["unsteady"]
    assert isinstance(e.params, MappingProxyType) and dict(e.params) == dict(e_here.params)


def _crash_hang_or_hog(path, *args):
    name = Path(path).name
    if name == "crash":
        os._exit(9)
    if name == "hang":
        import time
        time.sleep(60)
    if name == "hog":
        held = np.empty(2**33, dtype=np.uint8)  # address space only: no page of it is written
        assert held.size
    if name == "bug":
        raise ZeroDivisionError("a bug")
    if name == "window":
        raise SettingsLogError(f"{path}: --window 5:9 lies outside the log")
    return name


def test_a_crash_a_hang_the_memory_limit_or_a_bug_is_one_failed_log():
    with Reader(_crash_hang_or_hog, timeout_s=2, memory_limit_gib=1.0) as read:
        reasons = {}
        for name in ("crash", "a", "hang", "b", "hog", "c", "bug", "d"):
            try:
                assert read(name) == name
            except IngestError as exc:
                assert str(exc) == f"{name}: {exc.reason}" and "\n" not in str(exc)
                reasons[name] = exc.reason
        with pytest.raises(SettingsLogError, match="^window: --window 5:9 lies outside the log$"):
            read("window")
        assert read("e") == "e"
    assert reasons["crash"] == "worker died (exit code 9)"
    assert reasons["hang"] == "timed out after 2 s"
    assert reasons["hog"].startswith("exceeded the memory limit of 1 GiB: Unable to allocate 8.00 GiB")
    assert reasons["bug"].startswith("internal error ZeroDivisionError: a bug (test_isolation.py:")
    assert set(reasons) == {"crash", "hang", "hog", "bug"}


def test_identify_and_inspect_of_several_logs_lose_only_the_log_that_crashed(monkeypatch, capsys):
    from indicial.pipeline.cli import identify as identify_cli
    from indicial.pipeline.inspection import inspect_log as real_inspect

    real_identify = identify_cli.identify_log

    def crash_on_mcap(real):
        def stand_in(path, *args):
            if Path(path).suffix == ".mcap":
                os._exit(11)
            return real(path, *args)
        return stand_in

    monkeypatch.setattr(identify_cli, "identify_log", crash_on_mcap(real_identify))
    assert main(["identify", *map(str, LOGS), "--json", "--model", "steady"]) == 3
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["failed"] == [{"log": str(LOGS[1]), "reason": "worker died (exit code 11)"}]
    assert [d["log"] for d in doc["logs"]] == [str(LOGS[0]), str(LOGS[2])]
    assert f"indicial identify: {LOGS[1]}: worker died (exit code 11)" in captured.err

    from indicial.pipeline import inspection
    monkeypatch.setattr(inspection, "inspect_log", crash_on_mcap(real_inspect))
    assert main(["inspect", *map(str, LOGS), "--json"]) == 3
    doc = json.loads(capsys.readouterr().out)
    assert doc["failed"] == [{"log": str(LOGS[1]), "reason": "worker died (exit code 11)"}]
    assert [d["file"] for d in doc["logs"]] == [str(LOGS[0]), str(LOGS[2])]


def test_diagnose_of_several_logs_reads_them_in_a_worker(monkeypatch, capsys):
    """A log whose reading kills its worker stops the diagnosis as one line naming it (exit 2)."""
    from indicial.pipeline import diagnose
    from indicial.pipeline.extract import extract_log as real

    def crash_on_mcap(path, *args, **kwargs):
        if Path(path).suffix == ".mcap":
            os._exit(11)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(diagnose, "extract_log", crash_on_mcap)
    assert main(["diagnose", *map(str, LOGS[:2])]) == 2
    assert capsys.readouterr().err.strip() == f"indicial diagnose: {LOGS[1]}: worker died (exit code 11)"

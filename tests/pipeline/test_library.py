"""The pipeline as a library: one front end for every command, frozen results, short reprs, no second identification."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pytest
from indicial.model import Aircraft
from indicial.pipeline import extract as extract_module
from indicial.pipeline.extract import extract_log
from indicial.pipeline.identify import identify_log
from indicial.pipeline.inspection import inspect_log
from indicial.pipeline.results import Rejected
from indicial.pipeline.settings import Settings

from ..conftest import SAMPLES

LIMIT = 200  # characters: one line of a notebook cell


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft.preset("paper-table3")


def test_inspect_and_identify_share_one_extraction(aircraft):
    log = SAMPLES / "cruise_b.tlog"
    ext = extract_log(log, aircraft)
    found = inspect_log(log, aircraft)
    res = identify_log(log, aircraft)
    assert [m.input for m in found.maneuvers] == [r.input for r in ext.records]
    assert [m.index for m in res.maneuvers] == [r.index for r in ext.records if r.accepted]
    for m in res.maneuvers:  # identify analyses the extraction's records, widened into the quiet trim
        r = ext.records[m.index]
        assert (m.t_start_s, m.t_end_s) == (r.t_start_s, r.t_end_s) and r.t_start_s <= r.detected.t_start_s
    assert res.sha256 == ext.sha256 and res.warnings == ext.warnings


def test_inspect_does_not_hash_the_file(aircraft, monkeypatch):
    """inspect shows no hash: it does not read the file a second time for one (10-25 ms of a 20 MB log)."""
    log = SAMPLES / "cruise_c.ulg"
    expected = extract_module.file_sha256(log)

    def refuse(path):
        raise AssertionError(f"{path} hashed")

    monkeypatch.setattr(extract_module, "file_sha256", refuse)
    assert inspect_log(log, aircraft).maneuvers
    assert extract_log(log, aircraft, require=False, digest=False).sha256 == ""
    monkeypatch.undo()
    assert extract_log(log, aircraft).sha256 == expected  # identify, ensemble and diagnose still key by it


def test_results_are_frozen_and_print_short(aircraft):
    log = SAMPLES / "cruise_b.tlog"
    res = identify_log(log, aircraft)
    ext = extract_log(log, aircraft)
    objects = [Settings(), ext, ext.records[0], inspect_log(log, aircraft), res, res.maneuvers[0],
               res.maneuvers[0].trace()]
    for obj in objects:
        text = repr(obj)
        assert len(text) < LIMIT and "\n" not in text, text
        assert dataclasses.is_dataclass(obj)
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.__setattr__(dataclasses.fields(obj)[0].name, None)


def test_rejections_are_typed(aircraft):
    res = identify_log(SAMPLES / "cruise_b.tlog", aircraft, Settings(records=dataclasses.replace(
        Settings().records, min_samples=100_000)))
    assert res.maneuvers == () and res.rejected
    assert all(isinstance(r, Rejected) and r.reason == "too short to identify" for r in res.rejected)
    assert set(res.rejected[0].to_dict()) == {"index", "t_start_s", "t_end_s", "input", "reason"}


def test_a_resumed_ensemble_draws_its_report_without_reading_a_log(tmp_path, aircraft, monkeypatch):
    from indicial.pipeline.ensemble import run_ensemble

    logs = tmp_path / "logs"
    logs.mkdir()
    shutil.copy(SAMPLES / "cruise_b.tlog", logs)
    first = run_ensemble([logs], aircraft, tmp_path / "out")
    report = (tmp_path / "out" / "report.html").read_text()

    def no_second_look(*a, **k):
        raise AssertionError("a log was read again")

    monkeypatch.setattr(extract_module, "open_log", no_second_look)
    again = run_ensemble([logs], aircraft, tmp_path / "out")
    assert all(o.skipped for o in again.batch.outcomes)
    assert json.dumps(again.to_dict(), default=float) == json.dumps(first.to_dict(), default=float)
    assert (tmp_path / "out" / "report.html").read_text() == report
    assert report.count("data:image/png;base64,") == 4 + first.n_maneuvers  # summary figures, one per maneuver

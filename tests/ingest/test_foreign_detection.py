"""Maneuver detection on tlogs written by pymavlink's own encoder (``foreign_logs``), through the CLI.

Truth is each input as built. ``inspect --json`` gives the input span and the analysis window;
the input must lie within 0.3 s of the truth and the window must start ``lead_s`` before it.
The logs are what a quiet-flight detector misses: a 3-2-1-1 1.5 s after the first sample
(accepted, with a warning saying how much trim it had), a 30 s chirp and a 20 s multisine that
fill the log, and three maneuvers flown back to back with 0.6 s and 0.9 s of trim between
them (each found and typed, and rejected with the reasons: the pitch rate has not settled
in the gaps, so it is not quiet trim, whatever the ``[detection]`` limits).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path
from typing import Any

import pytest
from indicial.ingest.signals import DetectionOptions
from indicial.pipeline.cli import main
from indicial.pipeline.identify import LIFT_HELD

from testbed.foreign_logs import FLIGHTS, ForeignFlight, write_tlog

LEAD_S = DetectionOptions().lead_s
TOL_S = 0.3


def run_json(*argv: str) -> tuple[int, dict[str, Any]]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(list(argv))
    return rc, json.loads(out.getvalue())


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("foreign")
    return {name: write_tlog(root / f"{name}.tlog", f.span_s, f.de_dev, seed=i)
            for i, (name, f) in enumerate(FLIGHTS.items())}


def check_found(doc: dict[str, Any], flight: ForeignFlight) -> list[dict[str, Any]]:
    found = doc["maneuvers"]
    assert [m["input"] for m in found] == [tr.kind for tr in flight.truth], found
    for m, tr in zip(found, flight.truth, strict=True):
        assert abs(m["input_start_s"] - tr.start_s) < TOL_S and abs(m["input_end_s"] - tr.end_s) < TOL_S, (m, tr)
        assert m["t_start_s"] == pytest.approx(m["input_start_s"] - LEAD_S, abs=0.03)
        assert abs(m["t_start_s"] - (tr.start_s - LEAD_S)) < TOL_S
        assert m["input_end_s"] < m["t_end_s"]
    return found


@pytest.mark.parametrize("name", ["late_3211", "long_chirp", "long_multisine"])
def test_found_typed_and_identified(logs: dict[str, Path], name: str) -> None:
    rc, doc = run_json("inspect", "--json", str(logs[name]))
    assert rc == 0
    found = check_found(doc, FLIGHTS[name])
    assert all(m["accepted"] for m in found), found
    rc, res = run_json("identify", "--json", str(logs[name]))
    assert rc == 0 and not res["failed"], res
    assert [m["input"] for m in res["maneuvers"]] == [m["input"] for m in found]
    # carried through, in order, before what the fit itself adds (these logs have no accelerometer: the
    # note that CLq is held at 0, pipeline.identify.LIFT_HELD)
    for got, want in zip(res["maneuvers"], found):
        assert got["warnings"][:len(want["warnings"])] == want["warnings"], (got["warnings"], want["warnings"])
        assert set(got["warnings"][len(want["warnings"]):]) <= {LIFT_HELD}, got["warnings"]
    assert all(m["models"] for m in res["maneuvers"])


def test_late_start_uses_the_trim_there_is(logs: dict[str, Path]) -> None:
    _, doc = run_json("inspect", "--json", str(logs["late_3211"]))
    [m] = doc["maneuvers"]
    [warning] = m["warnings"]
    # the record before the input, to one decimal: the grid starts on the pitch rate's samples, within one
    # grid step (0.02 s) of the log's first sample, from which input_start_s counts
    found = re.search(r"only ([0-9.]+) s of record before the input", warning)
    assert found and abs(float(found.group(1)) - m["input_start_s"]) <= 0.05 + 0.02 + 1e-9, warning
    assert "normally 2 s" in warning


def test_back_to_back_found_and_vetted(logs: dict[str, Path], tmp_path: Path) -> None:
    path = str(logs["back_to_back"])
    _, doc = run_json("inspect", "--json", path)
    found = check_found(doc, FLIGHTS["back_to_back"])
    for prev, m in zip(found, found[1:]):
        assert prev["t_end_s"] <= m["t_start_s"]  # each window stops where the next begins
    # gaps of 0.6 and 0.9 s: too little to settle after the first two, too little trim before the last two
    assert "after the input to settle" in found[0]["reason"]
    assert all("not at trim" in m["reason"] for m in found[1:])
    # the pitch rate has not settled in either gap: no limit in [detection] makes that quiet trim
    assert all("pitch rate not at trim" in m["reason"] for m in _relaxed_inspect(path, tmp_path)[1:])


def _relaxed_inspect(path: str, tmp_path: Path) -> list[dict[str, Any]]:
    relaxed = tmp_path / "relaxed.toml"
    relaxed.write_text("[detection]\nsettle_min_s = 0.4\nquiet_before_s = 0.4\nmin_quiet_before_s = 0.4\n")
    rc, doc = run_json("inspect", "--json", "--settings", str(relaxed), path)
    assert rc == 0
    return check_found(doc, FLIGHTS["back_to_back"])


def test_identify_and_inspect_share_one_clock(logs: dict[str, Path]) -> None:
    """The log's clock starts 600 s after boot: identify's records hold inspect's inputs, both on the clock
    that starts at the log's first sample (identify printed 606 s where inspect printed 6 s)."""
    path = str(logs["late_3211"])
    rc, seen = run_json("inspect", "--json", path)
    assert rc == 0
    rc, fitted = run_json("identify", "--json", path)
    assert rc == 0 and fitted["maneuvers"]
    for m in fitted["maneuvers"]:
        found = seen["maneuvers"][m["index"]]
        assert m["t_start_s"] <= found["input_start_s"] < found["input_end_s"] <= m["t_end_s"], (m, found)
        assert m["t_end_s"] < FLIGHTS["late_3211"].span_s

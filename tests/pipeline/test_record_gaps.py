"""Records and gaps: a record never spans a gap, and what it bridges is said wherever its numbers appear.

The logs are tlogs written by pymavlink's own encoder (testbed/foreign_logs.py) with
outages cut into them, as a small UAV's DataFlash log holds maneuver segments with tens of
seconds of no records between them. Before this rule, ``identify --force`` drew 10 s records
straight across such outages (19-47 % of each a line drawn by the resampler) and nothing said so.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from indicial.pipeline.cli import main

from testbed.foreign_logs import DEG, fine_grid, pulses, write_tlog

#: Segments of data [s from the first sample]: 8 s each, 30 s of nothing between them.
SEGMENTS = ((0.0, 8.0), (38.0, 46.0), (76.0, 84.0))
#: Where each segment's input starts [s]: 2.5 s into it, 3.5 s before it ends (a 3-2-1-1 of 2.1 s).
WIDTHS = (0.9, 0.6, 0.3, 0.3)


def _programme(span: float, starts: list[float]) -> np.ndarray:
    t = fine_grid(span)
    de = np.zeros_like(t)
    for t0 in starts:
        de += pulses(t, t0, WIDTHS, [2.5 * DEG * (-1) ** i for i in range(4)])
    return de


def _identify(path: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> tuple[int, dict]:
    rc = main(["identify", str(path), "--json", "--model", "steady", *extra])
    out = capsys.readouterr().out
    return rc, json.loads(out) if out.strip() else {}


@pytest.fixture(scope="module")
def outage_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    span = SEGMENTS[-1][1]
    starts = [a + 2.5 for a, _ in SEGMENTS]
    outages = [(b, a2, None) for (_, b), (a2, _) in zip(SEGMENTS, SEGMENTS[1:])]
    return write_tlog(tmp_path_factory.mktemp("gaps") / "outages.tlog", span, _programme(span, starts), seed=5,
                      gaps=outages)


def test_no_record_spans_an_outage(outage_log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc, doc = _identify(outage_log, capsys, "--force")
    assert rc == 0
    assert len(doc["maneuvers"]) == len(SEGMENTS)
    for m in doc["maneuvers"]:
        seg = next(s for s in SEGMENTS if s[0] - 0.1 <= m["t_start_s"] <= s[1])
        assert m["t_end_s"] <= seg[1] + 0.1, (m["t_start_s"], m["t_end_s"], seg)  # cut at the outage
        assert not any("bridged" in w for w in m["warnings"]), m["warnings"]
        assert m["filled_fraction"] == 0.0


def test_a_short_dropout_is_bridged_and_said(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """0.2 s without ATTITUDE (q) after the input: within three alpha intervals (10 Hz), so bridged,
    and the record says how much of it is a straight line."""
    span = 16.0
    path = write_tlog(tmp_path / "dropout.tlog", span, _programme(span, [3.0]), seed=6,
                      gaps=[(7.0, 7.2, frozenset({"ATT"}))])
    rc, doc = _identify(path, capsys)
    assert rc == 0
    (m,) = doc["maneuvers"]
    said = [w for w in m["warnings"] if "bridged" in w]
    assert said and "q" in said[0], m["warnings"]
    share = float(said[0].split(" %")[0]) / 100
    length = m["t_end_s"] - m["t_start_s"]
    assert share == pytest.approx(0.2 / length, rel=0.35)
    assert m["filled_fraction"] == pytest.approx(share, abs=0.001)


def test_an_outage_during_the_input_rejects_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    span = 16.0
    path = write_tlog(tmp_path / "during.tlog", span, _programme(span, [3.0]), seed=7,
                      gaps=[(3.8, 4.6, frozenset({"SRV"}))])
    assert main(["inspect", str(path), "--json"]) == 0
    (m,) = json.loads(capsys.readouterr().out)["maneuvers"]
    assert not m["accepted"]
    assert "gap in de from" in m["reason"] and "during the input" in m["reason"], m["reason"]


def test_mean_airspeed_leaves_out_the_bridged_samples(tmp_path: Path) -> None:
    """The flight condition is the mean of what was measured, not of a line drawn across a gap."""
    from indicial.ingest.flightlog import Channel
    from indicial.ingest.signals import Maneuver, resample
    from indicial.pipeline.extract import ManeuverRecord
    from indicial.pipeline.record_spans import filled_masks

    t = np.arange(0, 20, 0.1)
    keep = (t < 3) | (t > 15)
    v = np.where(t < 10, 40.0, 60.0)  # measured: 3 s at 40, 5 s at 60; the line across 3-15 s averages 50
    chans = {"airspeed": Channel(name="airspeed", time_s=t[keep], values=v[keep], unit="m/s", source="test"),
             "q": Channel(name="q", time_s=t, values=np.zeros_like(t), unit="rad/s", source="test")}
    grid = resample(chans, 10.0)
    filled = filled_masks(grid)
    assert filled["airspeed"].sum() == pytest.approx(120, abs=2)  # 3.0-15.1 s, exclusive
    m = Maneuver(t_start_s=0.0, t_end_s=19.9, input="other", amplitude_rad=0.0, accepted=True, reason="")
    rec = ManeuverRecord(index=0, detected=m, t_start_s=0.0, t_end_s=19.9, time_s=grid.time_s,
                         values=grid.values, filled=filled)
    on_grid = np.isin(np.round(t * 10), np.round(grid.time_s * 10))
    measured = np.mean(v[keep & on_grid])
    assert rec.mean("airspeed") == pytest.approx(measured, rel=1e-3)
    assert float(np.mean(grid["airspeed"])) != pytest.approx(measured, rel=1e-3)  # the fill would move it


def test_inspect_text_of_a_log_without_a_barometer(capsys: pytest.CaptureFixture[str]) -> None:
    """A log with an airspeed but no density (a DataFlash log without a barometer): inspect lists the
    maneuvers with what there is (it exited 1 formatting None)."""
    from dataclasses import replace

    from indicial.model import Aircraft
    from indicial.pipeline.cli.inspect import print_listing
    from indicial.pipeline.inspection import inspect_log

    found = inspect_log("sample_logs/cruise_a.bin", Aircraft.preset("paper-table3"))
    no_rho = replace(found, maneuvers=tuple(replace(m, flight={**m.flight, "rho_kgm3": None})
                                            for m in found.maneuvers))
    print_listing(no_rho)
    lines = [x for x in capsys.readouterr().out.splitlines() if " deg  U " in x]
    assert len(lines) == len(found.maneuvers) and not any("rho" in x for x in lines), lines


def test_gap_fill_is_no_longer_a_setting(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``gap_fill = "nan"`` crashed inspect and identify; records now never span a gap, so the key is gone
    and naming it is a one-line error like any unknown key."""
    settings = tmp_path / "s.toml"
    settings.write_text('[records]\ngap_fill = "nan"\n')
    assert main(["inspect", "sample_logs/cruise_a.bin", "--settings", str(settings)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "gap_fill" in err[0] and str(settings) in err[0], err

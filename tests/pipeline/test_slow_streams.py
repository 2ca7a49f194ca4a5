"""Streams too slow for the short period (4 Hz telemetry): a stated reason, with the rates."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest import Channel
from indicial.pipeline.cli import main
from indicial.pipeline.settings import BandOptions
from indicial.pipeline.usable import slow_streams
from indicial.synth.writers.tlog import write

from testbed.flights import small_flight


@pytest.fixture(scope="module")
def slow_tlog(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An ArduPlane tlog as a 4 Hz telemetry link gives it: no AOA_SSA, no HIGHRES_IMU."""
    path = tmp_path_factory.mktemp("slow") / "telemetry_4hz.tlog"
    write(small_flight(duration_s=40.0), path, aoa=False, position=True, wind_ned=(2.0, -3.0), stream_hz=4.0,
          highres_imu=False)
    return path


def test_identify_says_the_streams_are_too_slow(slow_tlog: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["identify", "--json", str(slow_tlog)]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc["maneuvers"] == [] and len(doc["failed"]) == 1
    reason = doc["failed"][0]["reason"]
    for needle in ("alpha at 4 Hz", "q at 4 Hz", "de at 4 Hz", "too slow for the short period",
                   "needs >= 10 Hz", "4 x the 2.5 Hz top of the identification band", "Nyquist"):
        assert needle in reason, reason


def test_inspect_lists_the_rates_and_the_reason(slow_tlog: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", "--json", str(slow_tlog)]) == 0
    doc = json.loads(capsys.readouterr().out)
    for name in ("alpha", "q", "de"):
        assert doc["channels"][name]["rate_hz"] == pytest.approx(4.0, rel=0.02)
    alpha = doc["channels"]["alpha"]
    assert alpha["estimated"] and alpha["source"].startswith("derived at 4 Hz from LOCAL_POSITION_NED")
    assert doc["streams"]["ATTITUDE"]["rate_hz"] == pytest.approx(4.0, rel=0.02)
    assert any("too slow for the short period" in w for w in doc["warnings"]), doc["warnings"]


def _channel(rate_hz: float, name: str = "alpha") -> Channel:
    t = np.arange(0.0, 20.0, 1.0 / rate_hz)
    return Channel(name=name, time_s=t, values=np.zeros_like(t), unit="rad", source="test")


@pytest.mark.parametrize(("rate", "band", "slow"), [
    (10.0, BandOptions(), False),  # 4 x 2.5 Hz
    (9.6, BandOptions(), False),  # a nominal 10 Hz stream a few per cent short
    (9.0, BandOptions(), True),
    (4.0, BandOptions(), True),
    (4.0, BandOptions(fixed_hz=(0.1, 1.0)), False),  # a band that ends at 1 Hz needs 4 Hz
    (20.0, BandOptions(fixed_hz=(0.1, 6.0)), True),  # and one to 6 Hz needs 24 Hz
])
def test_the_rate_needed_follows_the_band(rate: float, band: BandOptions, slow: bool) -> None:
    said = slow_streams({"alpha": _channel(rate), "q": _channel(200.0, "q")}, band)
    assert (said is not None) == slow
    if slow:
        assert said is not None and said.startswith(f"alpha at {rate:.3g} Hz:") and "q at" not in said

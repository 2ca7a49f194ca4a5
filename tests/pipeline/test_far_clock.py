"""Logs whose clock starts far from zero (issue 27, item 3).

A JSON MCAP written by the ``mcap`` library's own writer, 300 s long, its only clock the
recording time ``log_time`` [ns] from a realistic epoch (2023-11, 1.7e18 ns) or from 2^63 ns.
Stamps that large, in float seconds, leave ~0.2-2 us between neighbouring floats: a grid at
50 Hz built on that clock cannot be uniform to 1e-6 of its step, and ``inspect --topic-map``
exited 1 (``time_s is not a uniform increasing grid``) before the grid was built on a clock
counted from the log's own start.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from indicial.pipeline.cli import main

from testbed.foreign_logs import DEG, JSON_MCAP_TOPIC_MAP, fine_grid, pulses, write_json_mcap

SPAN_S = 300.0
PULSES_AT = (20.0, 80.0, 140.0, 200.0, 260.0)  # a doublet every minute [s from the first sample]


def _log(tmp_path: Path, start_ns: int) -> tuple[Path, Path]:
    t = fine_grid(SPAN_S)
    de = sum(pulses(t, t0, (0.5, 0.5), (3.0 * DEG, -3.0 * DEG)) for t0 in PULSES_AT)
    path = write_json_mcap(tmp_path / f"far_{start_ns}.mcap", SPAN_S, np.asarray(de), seed=3, start_ns=start_ns)
    tm = tmp_path / "map.toml"
    tm.write_text(JSON_MCAP_TOPIC_MAP)
    return path, tm


def _identify(tmp_path: Path, start_ns: int, capsys: pytest.CaptureFixture[str]) -> list[dict[str, Any]]:
    path, tm = _log(tmp_path, start_ns)
    assert main(["identify", str(path), "--topic-map", str(tm), "--json"]) == 0
    return list(json.loads(capsys.readouterr().out)["maneuvers"])


@pytest.mark.parametrize("start_ns", [1_700_000_000_000_000_000, 2**63], ids=["epoch", "2^63"])
def test_inspect_and_identify_a_json_mcap_far_from_zero(start_ns: int, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    path, tm = _log(tmp_path, start_ns)
    assert main(["inspect", str(path), "--topic-map", str(tm), "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    starts = [m["input_start_s"] for m in found["maneuvers"] if m["accepted"]]
    assert len(starts) == len(PULSES_AT)  # every doublet, on the clock from the first sample
    np.testing.assert_allclose(starts, PULSES_AT, atol=0.1)
    # the same flight on a clock from zero: the same records and estimates (the stamps differ by the
    # float rounding of the far clock, <= 1 us, which moves an estimate by a few hundredths of its std)
    far, near = _identify(tmp_path, start_ns, capsys), _identify(tmp_path, 0, capsys)
    assert len(far) == len(near) == len(PULSES_AT)
    for a, b in zip(far, near):
        assert abs(a["t_start_s"] - b["t_start_s"]) < 1e-5
        for model, fit in b["models"].items():
            for name, p in fit["params"].items():
                assert abs(a["models"][model]["params"][name]["value"] - p["value"]) <= 0.1 * p["std"] + 1e-9, name


def test_hand_windows_on_either_clock_of_a_far_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--window in seconds from the first sample and on the log's own (epoch) clock: both reach the grid."""
    start_ns = 1_700_000_000_000_000_000
    path, tm = _log(tmp_path, start_ns)
    first_s = start_ns / 1e9 + 0.004  # the first message (/imu, phase 4 ms)
    for window in (["--window", "78:86"], ["--window", f"{first_s + 78:.3f}:{first_s + 86:.3f}", "--clock", "log"]):
        assert main(["identify", str(path), "--topic-map", str(tm), "--json", *window]) == 0
        (m,) = json.loads(capsys.readouterr().out)["maneuvers"]
        assert m["by_hand"] and 70.0 < m["t_start_s"] < 80.0, m["t_start_s"]

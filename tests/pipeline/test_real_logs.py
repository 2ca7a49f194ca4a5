"""Logs the project did not write: the PX4 firmware ULogs in ../shared/real_logs/px4/ (see its README).

None has an elevator maneuver and most are multicopters, so the property is the CLI
contract: inspect exits 0 and states the channels each holds (resolved, with provenance, and
those not, with why); identify exits 2 with a one-line reason. Skipped when the folder is absent.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from indicial.ingest import CANONICAL

from testbed.command_fuzz import run_cli

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real_logs" / "px4"
LOGS = sorted(REAL.glob("*.ulg")) if REAL.is_dir() else []


def _need_logs() -> None:
    if not LOGS:
        pytest.skip(f"no real logs at {REAL} (the shared folder is not checked out here)")


@pytest.mark.parametrize("log", LOGS or [None], ids=lambda p: p.name if p else "absent")
def test_inspect_states_what_a_real_log_holds(log: Path | None) -> None:
    _need_logs()
    assert log is not None
    rc, out, err = run_cli(["inspect", "--json", str(log)])
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["format"] == "ulog" and doc["streams"], doc.keys()
    # every canonical channel is either resolved (with a source) or stated missing (with a reason)
    assert set(doc["channels"]) | set(doc["missing"]) == set(CANONICAL)
    assert not set(doc["channels"]) & set(doc["missing"])
    assert all(c["source"] and c["rate_hz"] > 0 for c in doc["channels"].values()), doc["channels"]
    assert all(why for why in doc["missing"].values())
    assert {"q", "phi", "theta"} <= set(doc["channels"]), doc["channels"]  # every PX4 log has attitude and rates
    assert "vehicle_attitude" in doc["streams"] and doc["streams"]["vehicle_attitude"]["rate_hz"] > 1


@pytest.mark.parametrize("log", LOGS or [None], ids=lambda p: p.name if p else "absent")
def test_identify_refuses_a_real_log_with_a_reason(log: Path | None) -> None:
    _need_logs()
    assert log is not None
    rc, out, err = run_cli(["identify", "--json", str(log)])
    assert rc in (0, 2), err
    if rc == 2:
        doc = json.loads(out)
        assert doc["failed"] and doc["failed"][0]["reason"], doc
        assert any(line.startswith(f"indicial identify: {log}: ") for line in err.splitlines()), err
    else:  # read and detected nothing usable: no maneuver identified
        assert json.loads(out)["maneuvers"] == []


def test_inspect_a_real_log_as_a_process() -> None:
    _need_logs()
    proc = subprocess.run([sys.executable, "-m", "indicial.pipeline.cli", "inspect", str(LOGS[0])],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "channels:" in proc.stdout and "Traceback" not in proc.stderr


@pytest.mark.parametrize("log", LOGS or [None], ids=lambda p: p.name if p else "absent")
def test_a_real_log_without_an_elevator_says_why(log: Path | None) -> None:
    """None of pyulog's logs has PX4 1.14's control allocation; the quadrotors say they have no elevator."""
    _need_logs()
    assert log is not None
    rc, out, err = run_cli(["inspect", "--json", str(log)])
    assert rc == 0, err
    why = json.loads(out)["missing"]["de"]
    assert "CA_SV_CS{i}_TYPE=3" in why and "no CA_SV_CS*_TYPE parameter" in why, why
    from pyulog import ULog

    mav = int(ULog(str(log), message_name_filter_list=[]).initial_parameters.get("MAV_TYPE", 0))
    assert ("is a quadrotor, which has no elevator" in why) == (mav == 2), (mav, why)


def test_the_elevator_reason_follows_the_parameters() -> None:
    """Without the shared logs too: the reason is built from the log's own parameters."""
    from indicial.ingest.flightlog import FlightLog
    from indicial.ingest.px4 import _de_looked_for

    quad = FlightLog(format="ulog", source="q.ulg", topics={}, params={"MAV_TYPE": 2.0})
    assert "quadrotor" in _de_looked_for(quad) and "PX4 before 1.14" in _de_looked_for(quad)
    plane = FlightLog(format="ulog", source="p.ulg", topics={}, params={"MAV_TYPE": 1.0, "CA_SV_CS0_TYPE": 1.0})
    assert "quadrotor" not in _de_looked_for(plane) and "PX4 before 1.14" not in _de_looked_for(plane)

"""diagnose on logs of an independent simulator: JSBSim's c172p flown as an autopilot logs it (issue 24 item 1).

testbed/jsbsim_fleet.py holds the elevator servo's output (integer PWM) and moves the
surface ``plane.lag_s`` (15 ms) behind it; the aerodynamics are JSBSim's, with the tail's CL_q
(truth.CLq, 5.5). So the model's true missing terms are the lag (an input delay: the held output
adds some of a logging period to it) and CL_q. Three maneuvers of different inputs (3211,
doublet, chirp), noisy variant (sensor noise and light turbulence), tlogs.

What diagnose must say: the delay named (input_delay, or an equivalent the headline states);
CL_q named, or the conclusion saying exactly why not (on these logs: "not detectable with these
data (smallest detectable ...)", the lag's residual done, the misfit at the noise); and the
verdict adequate.
"""

from __future__ import annotations

import re

import pytest

from testbed import jsbsim_fleet as fleet
from testbed.jsbsim_flights import cli_json

# One xdist worker for the file (make test: --dist loadgroup): its module fixtures are the expensive part,
# and split over two workers each built them.
pytestmark = pytest.mark.xdist_group("diagnose_jsbsim")

DELAYS = ("input_delay", "q_sensor_delay")


@pytest.fixture(scope="module")
def diagnosis(tmp_path_factory: pytest.TempPathFactory) -> tuple[fleet.Flights, dict]:
    folder = tmp_path_factory.mktemp("fleet_c172p")
    flights = fleet.make_flights(folder, fleet.BY_NAME["c172p"], kinds=("3211", "doublet", "chirp"),
                                 variants=("noisy",), formats=("tlog",))
    rc, doc = cli_json(["diagnose", "--json", "--aircraft", str(flights.aircraft),
                        *(str(p) for p in flights.logs.values())])
    assert rc == 0
    return flights, doc


def test_the_delay_is_named_with_the_lag_behind_it(diagnosis: tuple[fleet.Flights, dict]) -> None:
    flights, doc = diagnosis
    named = [e for e in doc["named"] if e in DELAYS]
    assert named, doc["conclusion"]
    if named[0] != "input_delay":  # an equivalent: the headline must state it
        assert "input_delay" in doc["conclusion"].split(" Not seen:")[0], doc["conclusion"]
    (step,) = [s for s in doc["steps"] if s["effect"] == named[0]]
    (tau,) = step["params"].values()
    # the surface's lag plus at most a logging period of the held servo output (50 Hz)
    assert flights.plane.lag_s <= tau["value"] <= flights.plane.lag_s + 1.5 / flights.plane.log_hz, tau


def test_clq_is_named_or_the_conclusion_says_why_not(diagnosis: tuple[fleet.Flights, dict]) -> None:
    flights, doc = diagnosis
    if "CLq" in doc["named"]:
        (step,) = [s for s in doc["steps"] if s["effect"] == "CLq"]
        assert abs(step["params"]["CLq"]["value"] / flights.truth.CLq - 1.0) < 0.5, step
        return
    det = doc["detectability"]["CLq"]
    assert det["detectable"] is False and det["min_detectable"] > flights.truth.CLq, det
    m = re.search(r"CL_q .*?predicted \(CLq = ([0-9.]+)\), not detectable with these data \(smallest detectable "
                  r"([0-9.]+)\)", doc["conclusion"])
    assert m, doc["conclusion"]
    assert float(m.group(2)) > float(m.group(1))


def test_the_verdict_is_adequate(diagnosis: tuple[fleet.Flights, dict]) -> None:
    _, doc = diagnosis
    assert doc["adequate"], doc["verdict"]
    assert doc["misfit_final"] < 1.2
    assert " is adequate: " in doc["conclusion"] and doc["conclusion"].endswith(doc["verdict"] + ".")

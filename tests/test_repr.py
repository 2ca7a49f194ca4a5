"""Big objects print as one short line that says what they hold, not as their arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from indicial.ingest.flightlog import Channel
from indicial.ingest.signals import FrequencyResponse, maneuver_spectra, resample
from indicial.model import Aircraft, ManeuverData, OutputErrorEstimator, ResponseBasis, evaluate, full_parameters

LIMIT = 200  # characters: one line of a notebook cell


@pytest.fixture(scope="module")
def estimate():
    ac = Aircraft.preset("paper-table1")
    w = np.linspace(0.5, 15, 400)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), full_parameters(ac, "unsteady")).H
    return OutputErrorEstimator(ac, model="steady").fit(ManeuverData(omega=w, de=np.ones(w.size), Y=H))


def test_estimate_repr_shows_values_with_their_std(estimate):
    text = repr(estimate)
    assert len(text) < LIMIT and "\n" not in text
    assert text.startswith("Estimate(steady: CLa_t=") and "±" in text and "400 frequencies" in text


def test_signal_objects_repr_short():
    t = np.arange(0, 200.0, 0.01)
    x = np.sin(t)
    spec = maneuver_spectra(t, {"de": x, "q": 2 * x}, np.linspace(0.05, 2, 5000))
    grid = resample({"q": Channel(name="q", time_s=t, values=x, unit="rad/s", source="test")}, 50.0)
    fr = FrequencyResponse(freq_hz=np.linspace(0.1, 2, 3000), H=np.ones((2, 1, 3000)), outputs=("alpha", "q"))
    data = ManeuverData(omega=np.linspace(1, 10, 3000), de=np.ones(3000), Y=np.ones((2, 3000)))
    for obj, start in ((spec, "ManeuverSpectra(de, q; 5000 frequencies"), (grid, "Resampled(q; 10000 samples"),
                       (fr, "FrequencyResponse(alpha, q / de; 3000 frequencies"),
                       (data, "ManeuverData(3000 frequencies")):
        text = repr(obj)
        assert len(text) < LIMIT and "\n" not in text and text.startswith(start), text


def test_log_and_aircraft_repr_short():
    from indicial.ingest import canonical_channels, open_log
    from indicial.ingest.elevator import ElevatorSetup

    log = open_log(Path(__file__).parents[1] / "sample_logs" / "cruise_a.bin")
    chans = canonical_channels(log, ElevatorSetup(throw_rad=0.4, sign=1))
    for obj, start in ((log, "FlightLog(dataflash '"), (chans["q"], "Channel(q [rad/s], "),
                       (next(iter(log.topics.values())), "Topic("),
                       (Aircraft.preset("paper-table3"), "Aircraft('paper-table3': wing A=7.35")):
        text = repr(obj)
        assert len(text) < LIMIT and "\n" not in text and text.startswith(start), text

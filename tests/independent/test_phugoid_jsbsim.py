"""The phugoid on aircraft nobody here designed: JSBSim flies a 3211 and a long elevator pulse (issue 29).

testbed/jsbsim_phugoid.py trims a JSBSim aircraft, takes its full longitudinal
linearisation at trim (FGLinearization: u, alpha, theta, q), flies the fleet's 3211 followed by a
step held half a Lanchester phugoid period (10-20 s) that changes the speed by some 8 % in the
steady state, and logs it as the fleet does (a tlog, sensor noise, the servo held and lagged).
Both models are fitted over the same record and band, down to the phugoid: the short-period
derivatives of ``--with phugoid`` must stay within 5 % of the linearisation's, the 2-state fit's
must not (it puts the phugoid into them).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from testbed import jsbsim_fleet as fleet
from testbed import jsbsim_phugoid as jp

# One xdist worker for the file (make test: --dist loadgroup): its module fixtures are the expensive part,
# and split over two workers each built them.
pytestmark = pytest.mark.xdist_group("phugoid_jsbsim")

pytest.importorskip("jsbsim")

#: How far the 2-state fit is off at least, somewhere among M_alpha, M_q, M_de (measured: c172p M_q
#: +41 %, global5000 M_de +7.5 %); and the 4-state fit's tolerance (the issue's 5 %).
TWO_STATE_OFF = {"c172p": 0.20, "global5000": 0.05}
TOLERANCE = 0.05


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, jp.PulseFlight]:
    root = tmp_path_factory.mktemp("phugoid_jsbsim")
    return {name: jp.make_pulse_flight(root / name, name) for name in jp.PLANES}


@pytest.mark.parametrize("name", jp.PLANES)
def test_the_linearisation_has_the_models_speed_terms(flights: dict[str, jp.PulseFlight], name: str) -> None:
    """JSBSim's own u-alpha coupling is lift = weight's -2 g / U^2, gravity is -g in the u row, and its
    slow pair is Lanchester's within reason (the model's choices, checked on the independent simulator)."""
    fl = flights[name]
    U = fl.trim.airspeed
    assert fl.lon.Z_u == pytest.approx(-2 * fleet.G0 / U**2, rel=0.03)
    assert fl.lon.X_theta == pytest.approx(-fleet.G0, rel=0.01)
    assert fl.lon.omega_ph == pytest.approx(math.sqrt(2) * fleet.G0 / U, rel=0.25)
    assert fl.lon.X_u < 0 and 0 < fl.lon.zeta_ph < 0.5
    assert 10.0 <= fl.pulse.pulse_s <= 20.0


@pytest.mark.parametrize("name", jp.PLANES)
def test_with_phugoid_keeps_the_short_period_within_5_percent(flights: dict[str, jp.PulseFlight], name: str) -> None:
    fl = flights[name]
    two, four = jp.identify(fl), jp.identify(fl, "--with", "phugoid")
    assert two.identified and four.identified, f"{name}: {two.reason} {four.reason}"
    e2, e4 = jp.errors(fl, two), jp.errors(fl, four)
    shown = (f"{name}: 2-state " + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in e2.items())
             + "; --with phugoid " + ", ".join(f"{k} {100 * v:+.1f} %" for k, v in e4.items()))
    assert all(abs(v) < TOLERANCE for v in e4.values()), shown
    assert max(abs(v) for v in e2.values()) > TWO_STATE_OFF[name], shown
    model = four.doc["maneuvers"][0]["models"]["steady"]
    assert model["outputs"][-2:] == ["airspeed", "theta"]
    # The coupling is found; its size and X_u are not the linearisation's on a record shorter than a
    # phugoid period (measured: c172p k 1.02, X_u -0.049 for -0.061; global5000, 55 s of a 75 s period,
    # k 1.21, X_u -0.013 for -0.041): the short period's derivatives are what this maneuver measures.
    assert 0.5 < model["params"]["k_phugoid"]["value"] < 1.5
    assert np.isfinite(model["params"]["X_u"]["value"]) and model["params"]["X_u"]["value"] < 0


def test_diagnose_names_the_phugoid(flights: dict[str, jp.PulseFlight], tmp_path) -> None:
    """Two c172p flights, the 2-state base over their records and band: the phugoid is among what it names
    (measured: q_sensor_delay (the servo's hold and lag), then phugoid, then vane_offset; 12.5 -> 1.03 x noise)."""
    from indicial.model import Aircraft
    from indicial.pipeline.diagnose import run_diagnose
    from indicial.pipeline.diagnose_text import conclusion
    from indicial.pipeline.settings import Settings

    fls = [flights["c172p"], jp.make_pulse_flight(tmp_path / "second", "c172p", seed=1)]
    hand = tuple((str(f.log), f.window_s[0], f.window_s[1], "", "test") for f in fls)
    settings = Settings().with_band(fls[0].band_hz).with_hand(windows=hand, force=True)
    dg = run_diagnose([f.log for f in fls], Aircraft.load(fls[0].aircraft), settings=settings).diagnosis
    assert "phugoid" in dg.named, conclusion(dg)
    assert dg.misfit_base > 3.0 and dg.misfit_final < 1.2

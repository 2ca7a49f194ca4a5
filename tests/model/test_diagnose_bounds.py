"""The diagnosis with CLq in the library, and its physical bounds: synthetic maneuvers with known truth."""

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, full_parameters, time_response
from indicial.model.diagnose import diagnose
from indicial.model.effects import CANDIDATES, EFFECTS
from indicial.model.inputs import InputDesign, render
from indicial.pipeline.diagnose_text import document

KINDS = ("3211", "doublet", "chirp", "3211", "doublet", "chirp")


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table3")


def maneuvers(ac, truth, seed):
    """Six maneuvers flown with ``truth``, sensor noise 0.05 deg (alpha), 0.1 deg/s (q), 0.1-2 Hz."""
    rng = np.random.default_rng(seed)
    dt, items = 0.02, []
    for kind in KINDS:
        d = InputDesign(kind=kind, amplitude=np.deg2rad(2.0), pulse_s=0.4, duration_s=14.0, band_hz=(0.1, 2.0))
        t = np.arange(0, d.length_s + 10, dt)
        de, _ = render(d, t, 1.0)
        r = time_response(ac, truth, de, dt)
        noise = np.deg2rad([0.05, 0.1])[:, None] * rng.standard_normal((2, t.size))
        f = np.fft.rfftfreq(t.size, dt)
        band = (f >= 0.1) & (f <= 2.0)
        X = np.fft.rfft(np.vstack([de, np.stack([r.alpha, r.q]) + noise]), axis=-1)[:, band] * dt
        items.append((ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:]), ac))
    return items


def _inside_bounds(dg):
    for step in dg.steps:
        lo, hi = EFFECTS[step.effect].bounds
        for p in step.params.values():
            assert lo < p["value"] < hi, (step.effect, p)


def test_a_hidden_CLq_is_named_with_its_value(ac):
    truth = full_parameters(ac, "steady", {"CLq": ac.predicted_CLq})
    dg = diagnose(maneuvers(ac, truth, seed=3))
    assert dg.named[:1] == ("CLq",), dg.to_dict()["candidates"][:3]
    est = dg.steps[0].params["CLq"]
    assert abs(est["value"] - truth["CLq"]) < max(3 * est["std"], 0.1 * truth["CLq"]), est
    assert dg.gap_shrink >= 0.7
    assert not dg.unphysical
    _inside_bounds(dg)


def test_a_surrogate_that_needs_an_unphysical_value_is_not_named(ac):
    # A negative indicial lift (no wing has one) and a library without CLq and CLadot, the
    # terms that would explain it physically: the nearest surrogate, unsteady_lift, fits only
    # at k_lift < 0 (issue 13's tlogs gave -0.68).
    truth = full_parameters(ac, "steady", {"k_lift": -0.7})
    library = tuple(c for c in CANDIDATES if c not in ("CLq", "CLadot"))
    dg = diagnose(maneuvers(ac, truth, seed=3), candidates=library)
    doc = document(dg)  # the numbers with their words (pipeline.diagnose_text)
    assert "unsteady_lift" not in dg.named
    wanted = {u["effect"]: u for u in doc["unphysical"]}
    assert wanted["unsteady_lift"]["params"]["k_lift"] == pytest.approx(-0.7, abs=0.1)
    assert wanted["unsteady_lift"]["bounds"] == [0.0, 2.0]
    _inside_bounds(dg)
    assert "unsteady_lift fits only with an unphysical value" in doc["conclusion"]
    assert "unexplained by the effects library" in doc["conclusion"]
    assert "rad/s" in doc["conclusion"]  # the bands where the misfit sits

"""Each band's residual as a fraction of the model's response, beside its misfit against the noise.

A clean, high-SNR q record can show a tiny input error (0.5 % of the response, from sampling the
elevator at 25 Hz) at 2-3 x noise with p < 1e-10; the size tells the reader how small it is.
The size is reported, not used to decide adequacy: the paper's unsteady effect at full strength
is only 1.6 % of the alpha response, at 8 x noise.
"""

from __future__ import annotations

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, full_parameters, time_response
from indicial.model.diagnose import diagnose, model_response
from indicial.model.inputs import InputDesign, render
from indicial.pipeline.diagnose_text import conclusion, verdict

#: The relative size of the error put into q below, per line (a random phase: no parameter absorbs it).
EPS = 0.01


@pytest.fixture(scope="module")
def ac() -> Aircraft:
    return Aircraft.preset("paper-table3")


def items(ac: Aircraft, eps: float, seed: int = 5) -> list:
    """Four maneuvers of the steady truth with sensor noise; q carries eps x |H U| at a random phase."""
    truth = full_parameters(ac, "steady", {})
    rng = np.random.default_rng(seed)
    dt, out = 0.02, []
    for kind in ("3211", "doublet", "chirp", "3211"):
        d = InputDesign(kind=kind, amplitude=np.deg2rad(2.0), pulse_s=0.4, duration_s=14.0, band_hz=(0.1, 2.0))
        t = np.arange(0, d.length_s + 10, dt)
        de, _ = render(d, t, 1.0)
        r = time_response(ac, truth, de, dt)
        noise = np.deg2rad([0.05, 0.1])[:, None] * rng.standard_normal((2, t.size))
        f = np.fft.rfftfreq(t.size, dt)
        band = (f >= 0.1) & (f <= 2.0)
        X = np.fft.rfft(np.vstack([de, np.stack([r.alpha, r.q]) + noise]), axis=-1)[:, band] * dt
        data = ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:])
        P = model_response((data, ac), "steady", {})
        Y = X[1:].copy()
        Y[1] += eps * np.abs(P[1]) * np.exp(2j * np.pi * rng.uniform(size=P.shape[1]))
        out.append((ManeuverData(omega=data.omega, de=X[0], Y=Y), ac))
    return out


@pytest.fixture(scope="module")
def runs(ac: Aircraft) -> dict:
    return {eps: (its := items(ac, eps), diagnose(its, candidates=())) for eps in (0.0, EPS)}


def test_relative_residual_is_the_rms_residual_over_the_rms_response_of_the_fit(runs: dict) -> None:
    its, dg = runs[EPS]
    for j, out in enumerate(("alpha", "q")):
        for (lo, hi), label in zip(dg.bands_rad_s, dg.band_misfit[out]):
            v2 = p2 = 0.0
            for d, ac in its:  # recomputed from the fit's parameters through the public response
                P = model_response((d, ac), "steady", dg.final_estimate.params)[j]
                sel = (d.omega >= lo) & (d.omega < hi)
                v2 += float(np.sum(np.abs(d.Y[j, sel] - P[sel]) ** 2))
                p2 += float(np.sum(np.abs(P[sel]) ** 2))
            assert dg.band_relative_after[out][label] == pytest.approx(np.sqrt(v2 / p2), rel=1e-9)
            assert dg.to_dict()["band_misfit"][out][label]["relative_after"] == dg.band_relative_after[out][label]


def test_an_error_of_one_per_cent_of_q_reads_as_one_per_cent(runs: dict) -> None:
    _, clean = runs[0.0]
    _, dirty = runs[EPS]
    for label, rel in dirty.band_relative_after["q"].items():
        added = np.sqrt(rel**2 - clean.band_relative_after["q"][label] ** 2)  # the noise's share taken out
        assert added == pytest.approx(EPS, rel=0.25), (label, rel)
        # An error that changes from line to line is noise to the local polynomial: the misfit against
        # the noise does not see it (the data's noise estimate grows with it); the relative size does.
        assert dirty.band_misfit["q"][label][1] < 1.5


def test_the_verdict_says_how_large_the_worst_band_is(runs: dict) -> None:
    _, dg = runs[EPS]
    out, band, _ = dg.worst_band
    rel = dg.band_relative_after[out][band]
    said = verdict(dg)  # the words are pipeline.diagnose_text's
    assert f"residual {100 * rel:.2g} % of the response" in said
    assert conclusion(dg).endswith(said + ".")
    assert f"{out} {band} rad/s (" in said and " Hz) at " in said  # the band, in both units
    # Reported, not decided on: adequacy is still the misfit and its significance alone.
    assert dg.adequate == (not dg.inadequate_bands)

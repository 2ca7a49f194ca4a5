"""Fit quality: CIFER's cost against its definition, the whiteness test's level and power, the sign rule."""

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, OutputErrorEstimator, full_parameters, time_response
from indicial.model.fit_quality import (
    cifer_cost,
    coherence_weight,
    maneuver_cifer_cost,
    sign_problems,
    whiteness,
)
from indicial.model.inputs import InputDesign, render


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table1")


def test_cifer_cost_is_the_textbook_sum():
    # 1 dB and 10 deg off on every line at coherence 1: J = 20 W_gamma(1) (1 + 0.01745 * 100).
    H = np.exp(1j * np.linspace(0, 3, 20))[None, :] * np.array([[1.0], [2.0]])
    off = H * 10 ** (1 / 20) * np.exp(1j * np.deg2rad(10))
    J = cifer_cost(off, H, None)
    w1 = (1.58 * (1 - np.exp(-1.0))) ** 2
    assert w1 == pytest.approx(0.9975, abs=1e-4)  # 1.58 makes it about 1 at coherence 1
    assert J == pytest.approx([20 * w1 * (1 + 0.01745 * 100)] * 2, rel=1e-9)
    # The phase error is wrapped: 350 deg off is 10 deg off.
    assert cifer_cost(H * 10 ** (1 / 20) * np.exp(1j * np.deg2rad(-350)), H, None) == pytest.approx(J)
    # Lines below coherence 0.6 are outside the range fitted; fewer than 3 left: NaN.
    g2 = np.full(H.shape, 0.9)
    g2[:, :10] = 0.3
    assert cifer_cost(off, H, g2) == pytest.approx([20 * coherence_weight(0.9) * 2.745] * 2, rel=1e-3)
    assert np.all(np.isnan(cifer_cost(off, H, np.full(H.shape, 0.5))))


def simulated(ac, kind, *, truth, seed, snr=1.0, dt=0.02, T=24.0):
    designs = {"3211": InputDesign(kind="3211", amplitude=np.deg2rad(2.0), pulse_s=0.35),
               "doublet": InputDesign(kind="doublet", amplitude=np.deg2rad(2.0), pulse_s=0.6),
               "chirp": InputDesign(kind="chirp", amplitude=np.deg2rad(2.0), duration_s=16, band_hz=(0.1, 2.0),
                                    chirp_law="exponential", fade_s=1.5)}
    t = np.arange(0, T, dt)
    de, _ = render(designs[kind], t, 1.0)
    r = time_response(ac, truth, de, dt)
    sigma = np.array([np.deg2rad(0.1), np.deg2rad(0.3)]) / snr
    y = np.stack([r.alpha, r.q]) + sigma[:, None] * np.random.default_rng(seed).standard_normal((2, t.size))
    f = np.fft.rfftfreq(t.size, dt)
    band = (f >= 0.1) & (f <= 2.0)
    X = np.fft.rfft(np.vstack([de, y]), axis=-1)[:, band] * dt
    return ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:])


def test_an_exact_model_on_clean_data_costs_nothing(ac):
    truth = full_parameters(ac, "unsteady")
    d = simulated(ac, "doublet", truth=truth, seed=0, snr=1e6)
    e = OutputErrorEstimator(ac, model="unsteady").fit(d)
    assert max(e.cifer_cost_outputs.values()) < 1e-3
    assert e.cifer_cost == pytest.approx(np.mean(list(e.cifer_cost_outputs.values())))
    H = (d.Y - e.residuals) / d.de
    assert maneuver_cifer_cost(d.Y, d.de, H) == pytest.approx(dict(e.cifer_cost_outputs))


def test_whiteness_holds_its_level_for_independent_noise_of_any_spectrum():
    rng = np.random.default_rng(5)
    n = 60
    sd = 1 + 3 * np.exp(-((np.arange(n) - 20) / 6) ** 2)  # a turbulence-like bump in the noise spectrum
    U = np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    p = np.array([[w["p"] for w in whiteness(sd * (rng.standard_normal((2, n)) + 1j * rng.standard_normal((2, n))),
                                              U).values()] for _ in range(400)]).ravel()
    assert 0.03 <= np.mean(p < 0.05) <= 0.075  # 800 tests: binomial 99 % band about 0.05
    assert np.mean(p < 0.001) <= 0.005


def test_whiteness_is_calibrated_on_fits_of_the_exact_model(ac):
    """200 seeds, unsteady truth fitted with the unsteady model, white noise: per output flag
    rate at the nominal 0.001 (0 or 1 of 400 expected; README gives 1000-seed figures)."""
    truth = full_parameters(ac, "unsteady")
    est = OutputErrorEstimator(ac, model="unsteady")
    p = np.array([[w["p"] for w in est.fit(simulated(ac, "3211", truth=truth, seed=s)).whiteness.values()]
                  for s in range(200)])
    assert np.sum(p < 0.001) <= 2
    assert 0.02 <= np.mean(p < 0.05) <= 0.09


@pytest.mark.parametrize("kind", ["3211", "doublet"])
def test_whiteness_finds_a_wrong_model(ac, kind):
    """Unsteady truth fitted with the steady model at high signal to noise; and an input delay
    of 50 ms that the model lacks: flagged every time."""
    truth = full_parameters(ac, "unsteady")
    delayed = full_parameters(ac, "unsteady", {"tau_de": 0.05})
    for s in range(5):
        steady = OutputErrorEstimator(ac, model="steady").fit(simulated(ac, kind, truth=truth, seed=s, snr=10))
        assert min(w["p"] for w in steady.whiteness.values()) < 0.001
        late = OutputErrorEstimator(ac, model="unsteady").fit(simulated(ac, kind, truth=delayed, seed=s, snr=10))
        assert min(w["p"] for w in late.whiteness.values()) < 0.001


def test_a_fit_to_a_measured_response_has_no_whiteness_test(ac):
    from indicial.ingest.signals import FrequencyResponse
    from indicial.model import OUTPUTS, ResponseBasis, evaluate
    w = np.linspace(0.5, 15, 60)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), full_parameters(ac, "unsteady")).H
    e = OutputErrorEstimator(ac, model="unsteady").fit(
        FrequencyResponse(freq_hz=w / (2 * np.pi), H=H[:, None, :], outputs=OUTPUTS))
    assert e.whiteness == {} and max(e.cifer_cost_outputs.values()) < 1e-6


def test_the_sign_rule():
    nominal = {"Cmq": -18.0, "Cmde": -2.9, "CLa_t": 3.0}
    assert sign_problems({"Cmq": 3.6, "Cmde": -2.0, "CLa_t": 3.0}, nominal) == (
        "Cmq +3.6 has the wrong sign (pitch damping is negative)",)
    assert sign_problems({"Cmde": 0.4}, nominal) == (
        "Cmde +0.4 has the wrong sign (the aircraft file's nominal Cmde is -2.9)",)
    assert sign_problems({"Cmde": -0.4}, {"Cmde": 2.0})  # a file with the other convention
    assert sign_problems({"CLa_t": -0.1}, nominal)
    assert sign_problems({"Cmq": -20.0, "Cmde": -3.0, "CLa_t": 2.9, "CLde": -5.0}, nominal) == ()


def test_adequacy_holds_its_level_on_fits_of_the_exact_model(ac):
    """200 seeds, unsteady truth fitted with the unsteady model, white noise: the residual sits at the
    noise (misfit about 1) and the rule (a band above 1.5 x the noise at p < 0.01 / 6) flags about 1 %
    of the fits (2 expected; 6 or more has probability 0.5 % at 1 %). Seen: 4 of these 200. A
    chi-square matched to the reference's mean and variance (the diagnosis's band p-value) flagged 7
    of 100: |v|^2 / S_hat has a heavier tail than any chi-square."""
    truth = full_parameters(ac, "unsteady")
    est = OutputErrorEstimator(ac, model="unsteady")
    fits = [est.fit(simulated(ac, "3211", truth=truth, seed=s)) for s in range(200)]
    misfit = np.array([[a["misfit"] for a in e.adequacy.values()] for e in fits])
    assert 0.9 <= np.median(misfit) <= 1.1
    assert sum(bool(e.inadequate) for e in fits) <= 5


@pytest.mark.parametrize("kind", ["3211", "chirp"])
def test_adequacy_finds_what_the_model_misses(ac, kind):
    """Unsteady truth at high signal to noise: the steady model misses it by many times the noise
    (inadequate on every seed), the unsteady model does not; a 50 ms input delay the unsteady model
    lacks is found as well. The measure is the residual against the noise the data hold, not against
    the residual's own level: a fit's noise estimate from its own residual (the estimator's weights)
    would call every fit adequate."""
    truth = full_parameters(ac, "unsteady")
    delayed = full_parameters(ac, "unsteady", {"tau_de": 0.05})
    for s in range(3):
        d = simulated(ac, kind, truth=truth, seed=s, snr=10)
        steady = OutputErrorEstimator(ac, model="steady").fit(d)
        assert steady.inadequate and max(a["band_misfit"] for a in steady.adequacy.values()) > 3
        unsteady = OutputErrorEstimator(ac, model="unsteady").fit(d)
        assert not unsteady.inadequate
        late = OutputErrorEstimator(ac, model="unsteady").fit(simulated(ac, kind, truth=delayed, seed=s, snr=10))
        assert late.inadequate


def test_adequacy_is_left_out_where_the_fit_quality_tests_are(ac):
    """A search's refits (whiteness=False) carry neither test; the flag reads the estimate's own numbers."""
    from indicial.pipeline.results import fit_flags

    d = simulated(ac, "3211", truth=full_parameters(ac, "unsteady"), seed=1, snr=10)
    assert OutputErrorEstimator(ac, model="steady", whiteness=False).fit(d).adequacy == {}
    e = OutputErrorEstimator(ac, model="steady").fit(d)
    (flag,) = [f for f in fit_flags(e, 50.0) if f.startswith("model inadequate")]
    assert "x the noise" in flag and "Hz" in flag
    assert not [f for f in fit_flags(e, 50.0, adequacy_alpha=0.0) if f.startswith("model inadequate")]


def test_adequacy_p_counts_each_bands_own_draws():
    """One output far above the noise draws up to 2400 references; the other, pure noise, keeps the p of
    its own 200 draws (a p over every draw made would read its exceedances as 12 times rarer, and could
    flag a band its own draws call ordinary)."""
    from indicial.model.fit_quality import ADEQUACY_FIRST, adequacy

    rng = np.random.default_rng(3)
    n = 60
    w = np.linspace(0.5, 12.0, n)
    U = np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    noise = (rng.standard_normal((2, n)) + 1j * rng.standard_normal((2, n))) / np.sqrt(2)
    v = noise.copy()
    v[0, n // 2:] += 4.0 * U[n // 2:]  # a smooth model error in alpha's upper half, 4 x the noise
    a = adequacy(v, U, w)
    assert not a["alpha"]["adequate"] and a["alpha"]["p"] < 0.01 / 6
    k = a["q"]["p"] * (1 + ADEQUACY_FIRST) - 1  # its exceedances, a whole number of its own 200 draws
    assert a["q"]["adequate"] and abs(k - round(k)) < 1e-6, a["q"]

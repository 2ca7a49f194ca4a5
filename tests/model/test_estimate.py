"""The output-error estimator: exact recovery, the paper's shifts, honest uncertainty."""

import numpy as np
import pytest
from indicial.ingest.signals import FrequencyResponse
from indicial.model import (
    OUTPUTS,
    Aircraft,
    ManeuverData,
    OutputErrorEstimator,
    ResponseBasis,
    evaluate,
    full_parameters,
    time_response,
)
from indicial.model.inputs import InputDesign, render

TRUTH_KEYS = ("CLa_t", "Cmq", "Cmde", "CLde")


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table1")


def as_frf(w, H):
    """A model's (2, n) response on w [rad/s] as the project's one frequency-response type."""
    return FrequencyResponse(freq_hz=w / (2 * np.pi), H=H[:, None, :], outputs=OUTPUTS)


def frf_data(ac, model="unsteady", w=None):
    w = np.linspace(0.5, 15, 60) if w is None else w
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), full_parameters(ac, model)).H
    return as_frf(w, H)


def test_unsteady_fit_returns_the_truth(ac):
    est = OutputErrorEstimator(ac, model="unsteady").fit(frf_data(ac))
    assert est.converged
    for k in TRUTH_KEYS:
        assert est.params[k] == pytest.approx(ac.nominal()[k], rel=1e-6)


def test_steady_fit_shifts_the_way_the_paper_says(ac):
    est = OutputErrorEstimator(ac, model="steady").fit(frf_data(ac))
    n = ac.nominal()
    assert est.converged
    assert est.params["CLa_t"] < n["CLa_t"]  # 3.588 < 3.883
    assert est.params["Cmq"] < n["Cmq"]  # -21.4 more negative than -18.1
    assert est.params["CLde"] > n["CLde"]  # 0.611 > 0.511


def test_the_start_needs_no_guess(ac):
    # Far-off nominal values: the equation-error start still reaches the truth.
    from dataclasses import replace
    off = replace(ac, Cmq=-60.0, Cmde=-0.3, CLde=2.0, tail=replace(ac.tail, CLa=1.0))
    est = OutputErrorEstimator(off, model="unsteady").fit(frf_data(ac))
    for k in TRUTH_KEYS:
        assert est.params[k] == pytest.approx(ac.nominal()[k], rel=1e-6)


def test_other_parameters_can_be_freed(ac):
    truth = full_parameters(ac, "steady", {"tau_de": 0.04})
    w = np.linspace(0.5, 15, 60)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), truth).H
    est = OutputErrorEstimator(ac, model="steady", free=(*TRUTH_KEYS, "tau_de")).fit(
        as_frf(w, H))
    assert est.params["tau_de"] == pytest.approx(0.04, rel=1e-6)


def test_bad_settings_name_the_value(ac):
    with pytest.raises(ValueError, match="unknown"):
        OutputErrorEstimator(ac, free=("CLa_t", "nonsense"))
    with pytest.raises(ValueError, match="model"):
        OutputErrorEstimator(ac, model="quasi")


def one_maneuver(ac, rng, *, truth, sigma=None, dt=0.02, T=24.0):
    sigma = (np.deg2rad(0.1), np.deg2rad(0.3)) if sigma is None else sigma
    t = np.arange(0, T, dt)
    de, _ = render(InputDesign(kind="3211", amplitude=np.deg2rad(2.0), pulse_s=0.35), t, 1.0)
    r = time_response(ac, truth, de, dt)
    y = np.stack([r.alpha, r.q]) + np.array(sigma)[:, None] * rng.standard_normal((2, t.size))
    f = np.fft.rfftfreq(t.size, dt)
    band = (f >= 0.1) & (f <= 2.0)
    X = np.fft.rfft(np.vstack([de, y]), axis=-1)[:, band] * dt
    return ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:])


def test_monte_carlo_uncertainty_is_honest_with_the_right_model(ac):
    """100 noisy realisations, unsteady truth: unbiased, and corrected CRB matches the scatter."""
    rng = np.random.default_rng(2024)
    truth = full_parameters(ac, "unsteady")
    est = OutputErrorEstimator(ac, model="unsteady")
    fits = [est.fit(one_maneuver(ac, rng, truth=truth)) for _ in range(100)]
    assert all(f.converged for f in fits)
    for k in TRUTH_KEYS:
        vals = np.array([f.params[k] for f in fits])
        sd_c = np.mean([f.std_corrected[k] for f in fits])
        sd = np.mean([f.std[k] for f in fits])
        assert abs(vals.mean() - truth[k]) < 3 * vals.std(ddof=1) / np.sqrt(vals.size), k
        assert 0.8 <= vals.std(ddof=1) / sd_c <= 1.25, (k, vals.std(ddof=1), sd_c)
        assert 0.8 <= vals.std(ddof=1) / sd <= 1.25, (k, vals.std(ddof=1), sd)

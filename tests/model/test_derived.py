"""The derived quantities against independent truth: the model's own frequency and time
responses, a Monte Carlo of the covariance, the poles of the model's frequency response."""

from __future__ import annotations

import json

import numpy as np
import pytest
from indicial.model import (
    Aircraft,
    ManeuverData,
    OutputErrorEstimator,
    ResponseBasis,
    evaluate,
    full_parameters,
    static_gain,
    steady_state_space,
    time_response,
)
from indicial.model.derived import QUANTITIES, QUASI_STEADY_NOTE, derive
from indicial.model.inputs import InputDesign, render
from scipy import signal

#: Every term that folds into A and B switched on, at values of either sign.
TERMS = {"Cmadot": -7.0, "CLq": 6.0, "CLadot": 1.5}


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table3")


def _derive(ac, model, params, free=(), cov=None):
    cov = np.zeros((len(free), len(free))) if cov is None else cov
    return derive(ac, model, params, free, cov, cov)


def _H_ss(d, omega):
    """C (sI - A)^-1 B with C = I: the two-state system's frequency response."""
    s = 1j * np.asarray(omega)
    return np.stack([np.linalg.solve(si * np.eye(2) - d.A, d.B.astype(complex)) for si in s], axis=1)


def test_state_space_is_the_steady_models_frequency_response(ac):
    """Exact at every frequency: the steady model is the two-state system (tau_de delays B)."""
    w = np.geomspace(0.01, 40.0, 200)
    p = full_parameters(ac, "steady", {**TERMS, "tau_de": 0.04})
    d = _derive(ac, "steady", p)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H
    np.testing.assert_allclose(_H_ss(d, w) * np.exp(-1j * w * 0.04), H, rtol=1e-10, atol=0)
    assert any("tau_de" in n for n in d.notes)


def test_state_space_matches_the_time_simulation(ac):
    """lsim of the derived A, B against model.timesim's route through the frequency response."""
    dt = 0.005
    t = np.arange(0.0, 12.0, dt)
    de, _ = render(InputDesign(kind="3211", amplitude=0.02, pulse_s=0.3), t, 1.0)
    de = np.convolve(de, np.ones(9) / 9.0, mode="same")  # smooth edges: the two routes interpolate alike
    p = full_parameters(ac, "steady", TERMS)
    d = _derive(ac, "steady", p)
    sim = time_response(ac, p, de, dt)
    _, y, _ = signal.lsim(signal.StateSpace(d.A, d.B[:, None], np.eye(2), np.zeros((2, 1))), de, t)
    for j, ref in enumerate((sim.alpha, sim.q)):
        assert np.abs(y[:, j] - ref).max() < 2e-3 * np.abs(ref).max()


def test_unsteady_low_frequency_limit_is_the_quasi_steady_system(ac):
    """The unsteady model's own response tends to the derived system's as omega -> 0."""
    p = full_parameters(ac, "unsteady", TERMS)
    d = _derive(ac, "unsteady", p)
    assert QUASI_STEADY_NOTE in d.notes
    np.testing.assert_allclose(-np.linalg.solve(d.A, d.B), static_gain(ac, p), rtol=1e-12)  # x_vane = 0
    w = np.array([1e-1, 1e-2, 1e-3, 1e-4])
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H
    err = np.abs(H - _H_ss(d, w)).max(axis=0) / np.abs(static_gain(ac, p)).max()
    assert err[-1] < 1e-3 and np.all(np.diff(err) < 0)
    # ... and it is a limit, not an identity: at the short period the lags matter.
    w_sp = np.array([d.values["omega_sp_rad_s"]])
    H_sp = evaluate(ResponseBasis(omega=w_sp, aircraft=ac), p).H
    assert np.abs(H_sp - _H_ss(d, w_sp)).max() / np.abs(H_sp).max() > 0.02


def _poles_of_response(ac, p):
    """The short-period poles of the steady model's q/de, from a rational fit of its frequency
    response: q/de = (b1 s + b0) / (s^2 + a1 s + a0), linear in (a1, a0, b1, b0)."""
    w = np.linspace(0.2, 20.0, 80)
    s = 1j * w
    Hq = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H[1]
    M = np.stack([s * Hq, Hq, -s, -np.ones_like(s)], axis=1)
    rhs = -(s**2) * Hq
    x, *_ = np.linalg.lstsq(np.vstack([M.real, M.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)
    return np.roots([1.0, x[0], x[1]])


@pytest.mark.parametrize("preset", ["paper-table1", "paper-table3"])
@pytest.mark.parametrize("terms", [{}, TERMS])
def test_short_period_is_the_responses_poles(preset, terms):
    ac = Aircraft.preset(preset)
    p = full_parameters(ac, "steady", terms)
    d = _derive(ac, "steady", p)
    lam = _poles_of_response(ac, p)
    lam = lam[np.argmax(lam.imag)]
    assert d.values["omega_sp_rad_s"] == pytest.approx(abs(lam), rel=1e-8)
    assert d.values["zeta_sp"] == pytest.approx(-lam.real / abs(lam), rel=1e-8)
    # and the eigenvalues of timesim's own state matrix
    ev = np.linalg.eigvals(steady_state_space(ac, p).A)
    np.testing.assert_allclose(sorted(ev, key=lambda r: r.imag), sorted(d.roots, key=lambda r: r.imag), rtol=1e-12)


def test_unstable_and_non_oscillatory_are_said_not_crashed(ac):
    base = full_parameters(ac, "steady")
    unstable = _derive(ac, "steady", {**base, "Cmq": 20.0})  # pitch rate amplifies: a divergent oscillation
    assert unstable.values["zeta_sp"] < 0 and unstable.values["omega_sp_rad_s"] > 0
    assert any("UNSTABLE" in a for a in unstable.alerts)
    heavy = _derive(ac, "steady", {**base, "Cmq": -200.0})  # overdamped: two real roots
    static = _derive(ac, "steady", {**base, "CLa_t": -3.0})  # the tail destabilises: Cma > 0
    for d, words in ((heavy, "non-oscillatory"), (static, "statically unstable")):
        assert np.isnan(d.values["omega_sp_rad_s"]) and np.isnan(d.values["zeta_sp"])
        assert all(abs(r.imag) == 0 for r in d.roots) and any(words in a for a in d.alerts)
        doc = json.loads(json.dumps(d.to_dict(), allow_nan=False))  # strict JSON: null, not NaN
        assert doc["omega_sp_rad_s"] == {"value": None, "std": None, "std_corrected": None}
        assert any(words in n for n in doc["notes"])
    assert static.values["Cma"] > 0 and max(r.real for r in static.roots) > 0


def _noisy_fit(ac, free):
    """A steady fit to noisy unsteady data: model error makes the corrected covariance differ."""
    w = np.linspace(0.6, 14.0, 90)
    rng = np.random.default_rng(7)
    de = np.exp(1j * rng.uniform(0, 2 * np.pi, w.size))
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), full_parameters(ac, "unsteady", {"Cmadot": -4.0})).H
    size = 0.003 * np.abs(H).mean(axis=1, keepdims=True)
    noise = size * (rng.standard_normal(H.shape) + 1j * rng.standard_normal(H.shape))
    return OutputErrorEstimator(ac, model="steady", free=free).fit(ManeuverData(omega=w, de=de, Y=H * de + noise))


def _independent_quantities(ac, p):
    """Z's, M's, omega_sp, zeta_sp from timesim's state matrix (no code of model.derived)."""
    A = steady_state_space(ac, p).A
    B = steady_state_space(ac, p).B[:, 0]
    lam = np.linalg.eigvals(A)
    lam = lam[np.argmax(lam.imag)]
    return np.array([A[0, 0], A[0, 1] - 1.0, B[0], A[1, 0], A[1, 1], B[1], abs(lam), -lam.real / abs(lam)])


def test_delta_method_matches_a_monte_carlo_of_the_covariance(ac):
    free = ("CLa_t", "Cmq", "Cmde", "CLde", "Cmadot")
    est = OutputErrorEstimator(ac, model="steady", free=free)
    e = _noisy_fit(ac, free)
    d = e.derived
    assert d is not None and e.to_dict()["derived"]["M_q"]["std_corrected"] == d.std_corrected["M_q"]
    assert not np.allclose(e.covariance, e.covariance_corrected, rtol=0.05)
    theta = np.array([e.params[f] for f in free])
    rng = np.random.default_rng(11)
    keys = ("Z_alpha", "Z_q", "Z_de", "M_alpha", "M_q", "M_de", "omega_sp_rad_s", "zeta_sp")
    for cov, std in ((e.covariance_corrected, d.std_corrected), (e.covariance, d.std)):
        draws = rng.multivariate_normal(theta, cov, size=20000)
        vals = np.array([_independent_quantities(ac, {**est.base, **dict(zip(free, th))}) for th in draws])
        mc = vals.std(axis=0)
        for k, s in zip(keys, mc):
            if k == "Z_q":  # CLq and CLadot are not free: Z_q has no spread
                assert std[k] == 0.0 and s < 1e-12
                continue
            assert std[k] == pytest.approx(s, rel=0.03), k
    # the values too, at the estimate
    p_hat = {**est.base, **e.params}
    np.testing.assert_allclose([d.values[k] for k in keys], _independent_quantities(ac, p_hat), rtol=1e-12,
                               atol=1e-15)


def test_quantities_and_json_shape(ac):
    e = _noisy_fit(ac, ("CLa_t", "Cmq", "Cmde", "CLde"))
    doc = e.to_dict()["derived"]
    assert set(doc) == {*QUANTITIES, "roots", "units", "notes"}
    assert doc["units"]["M_alpha"] == "1/s^2" and doc["units"]["Z_alpha"] == "1/s"
    p = {**full_parameters(ac, "steady"), **e.params}
    sigma = ac.tail.area / ac.wing.area
    assert doc["CLa"]["value"] == pytest.approx(p["CLa_w"] + sigma * p["CLa_t"] * (1 - p["deps_dalpha"]))
    assert doc["Cma"]["value"] == pytest.approx(-ac.l_t / ac.mean_chord * sigma * p["CLa_t"] * (1 - p["deps_dalpha"]))
    # CLa_w is not free here: CLa's spread is the tail's alone
    assert doc["CLa"]["std_corrected"] == pytest.approx(sigma * (1 - p["deps_dalpha"]) * e.std_corrected["CLa_t"])
    json.dumps(doc, allow_nan=False)

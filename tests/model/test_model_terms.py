"""CLq and CLadot (docs/model_terms.md) against references built by hand, and the geometric prior."""

import numpy as np
import pytest
from indicial.model import (
    OUTPUTS,
    Aircraft,
    OutputErrorEstimator,
    ResponseBasis,
    evaluate,
    full_parameters,
    static_gain,
)
from indicial.model.estimate import BOUNDS, PAPER_FOUR
from indicial.model.timesim import steady_state_space

TERMS = {"CLq": 3.9, "CLadot": 2.2, "Cmadot": -4.0, "x_vane": 0.6, "tau_de": 0.02}


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table3")


def _constants(ac):
    U, rho = ac.flight.airspeed, ac.flight.rho
    k1 = rho * U * ac.wing.area / (2 * ac.mass)
    k2 = rho * U**2 * ac.wing.area * ac.mean_chord / (2 * ac.Iy)
    return U, k1, k2, ac.tail.area / ac.wing.area, ac.l_t / ac.mean_chord, ac.mean_chord / (2 * U)


def hand_state_space(ac, p):
    """The short-period equations in dimensional derivatives, alpha-dot eliminated by hand.

    (1 - Z_ad) alpha' = Z_a alpha + (1 + Z_q) q + Z_de de;  q' = M_a alpha + M_q q + M_ad alpha' + M_de de.
    """
    U, k1, k2, sig, lt_c, c2U = _constants(ac)
    CLa = p["CLa_w"] + sig * p["CLa_t"] * (1 - p["deps_dalpha"])
    Cma = -lt_c * sig * p["CLa_t"] * (1 - p["deps_dalpha"])
    Za, Zq, Zad, Zde = -k1 * CLa, -k1 * p["CLq"] * c2U, -k1 * p["CLadot"] * c2U, -k1 * p["CLde"]
    Ma, Mq, Mad, Mde = k2 * Cma, k2 * p["Cmq"] * c2U, k2 * p["Cmadot"] * c2U, k2 * p["Cmde"]
    row1 = np.array([Za, 1 + Zq, Zde]) / (1 - Zad)
    row2 = np.array([Ma, Mq, Mde]) + Mad * row1
    A = np.array([row1[:2], row2[:2]])
    B = np.array([row1[2], row2[2]])
    C = np.array([[1.0, p["x_vane"] / U], [0.0, 1.0]])  # the vane reads alpha + x q / U
    return A, B, C


def test_steady_response_equals_a_hand_built_state_space(ac):
    p = full_parameters(ac, "steady", TERMS)
    w = np.geomspace(0.05, 40, 80)
    A, B, C = hand_state_space(ac, p)
    ref = np.stack([C @ np.linalg.solve(1j * wk * np.eye(2) - A, B) * np.exp(-1j * wk * p["tau_de"]) for wk in w],
                   axis=1)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H
    np.testing.assert_allclose(H, ref, rtol=1e-10)
    # timesim's state space (the lsim route) is the same system
    ss = steady_state_space(ac, p)
    np.testing.assert_allclose(ss.A, A, rtol=1e-12)
    np.testing.assert_allclose(ss.B[:, 0], B, rtol=1e-12)


@pytest.mark.parametrize("model", ["steady", "unsteady"])
def test_response_solves_the_force_and_moment_balance(ac, model):
    """Per frequency, the 2x2 balance assembled term by term from Eqs. (18)-(21) plus the two terms."""
    p = full_parameters(ac, model, TERMS)
    w = np.linspace(0.1, 25, 40)
    b = ResponseBasis(omega=w, aircraft=ac)
    U, k1, k2, sig, lt_c, c2U = _constants(ac)
    H = evaluate(b, p).H
    for k, s in enumerate(b.s):
        CLw = p["CLa_w"] * (1 - p["k_lift"] * b.P_w[k])
        CLt = p["CLa_t"] * (1 - p["k_lift"] * b.P_t[k]) * (1 - p["deps_dalpha"] * (1 - p["k_downwash"] * b.Q[k]))
        # lift [per q S] on (alpha, q, de) and pitching moment [per q S c] on (alpha, q, de)
        lift = np.array([CLw + sig * CLt + p["CLadot"] * c2U * s, p["CLq"] * c2U, p["CLde"]])
        moment = np.array([-lt_c * sig * CLt + p["Cmadot"] * c2U * s, p["Cmq"] * c2U, p["Cmde"]])
        # s alpha = q - k1 lift;  s q = k2 moment
        M = np.array([[s + k1 * lift[0], -1 + k1 * lift[1]], [-k2 * moment[0], s - k2 * moment[1]]])
        rhs = np.array([-k1 * lift[2], k2 * moment[2]]) * np.exp(-s * p["tau_de"])
        alpha, q = np.linalg.solve(M, rhs)
        np.testing.assert_allclose(H[:, k], [alpha + p["x_vane"] / U * q, q], rtol=1e-10)


def test_zero_terms_are_the_papers_equations(ac):
    """With CLq = CLadot = 0 the response is Eq. (22)'s closed form, to the last rounding."""
    for model in ("steady", "unsteady"):
        p = full_parameters(ac, model)
        assert p["CLq"] == 0.0 and p["CLadot"] == 0.0
        w = np.linspace(0.2, 15, 30)
        b = ResponseBasis(omega=w, aircraft=ac)
        c, s = b.constants, b.s
        CLt = p["CLa_t"] * (1 - p["k_lift"] * b.P_t) * (1 - p["deps_dalpha"] * (1 - p["k_downwash"] * b.Q))
        A11 = s + c["k1"] * (p["CLa_w"] * (1 - p["k_lift"] * b.P_w) + c["sigma"] * CLt)
        A21 = c["k2"] * c["lt_c"] * c["sigma"] * CLt - c["k2"] * p["Cmadot"] * c["c_2U"] * s
        A22 = s - c["k2"] * p["Cmq"] * c["c_2U"]
        b1, b2 = -c["k1"] * p["CLde"] * np.exp(-s * 0.0), c["k2"] * p["Cmde"] * np.exp(-s * 0.0)
        det = A11 * A22 + A21
        ref = np.stack([(A22 * b1 + b2) / det, (A11 * b2 - A21 * b1) / det])
        np.testing.assert_allclose(evaluate(b, p).H, ref, rtol=4e-15, atol=0)


@pytest.mark.parametrize("model", ["steady", "unsteady"])
def test_jacobian_with_the_terms_matches_central_differences(ac, model):
    w = np.linspace(0.2, 15, 25)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, model, {**TERMS, "tau_alpha": 0.01, "tau_q": 0.015, "T_alpha": 0.03})
    free = [*PAPER_FOUR, "CLq", "CLadot", "Cmadot", "CLa_w", "k_lift", "k_downwash", "tau_de", "x_vane"]
    J = evaluate(b, p, free).jacobian
    for j, name in enumerate(free):
        h = 1e-6 * max(1.0, abs(p[name]))
        up, dn = dict(p), dict(p)
        up[name] += h
        dn[name] -= h
        fd = (evaluate(b, up).H - evaluate(b, dn).H) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-8 * np.abs(fd).max(), err_msg=name)


def test_static_gain_with_CLq(ac):
    p = full_parameters(ac, "steady", {"CLq": 5.0, "CLadot": 3.0})
    H0 = evaluate(ResponseBasis(omega=np.array([1e-7]), aircraft=ac), p).H[:, 0]
    np.testing.assert_allclose(H0.real, static_gain(ac, p), rtol=1e-5)
    # CLq changes the static q per de (the lift it adds must be balanced), CLadot does not
    p0 = full_parameters(ac, "steady", {"CLadot": 3.0})
    assert abs(static_gain(ac, p)[1] / static_gain(ac, p0)[1] - 1) > 1e-3


def test_predicted_CLq_is_the_tail_formula(ac):
    # paper-table3: S_t 2.51, S_w 13.56 m^2, c-bar = c_r 1.34 m, CLa_t from the preset
    expected = 2 * (2.51 / 13.56) * (ac.l_t / 1.34) * ac.tail.CLa
    assert ac.predicted_CLq == pytest.approx(expected, rel=1e-12)
    assert 2.0 < ac.predicted_CLq < 8.0  # a light aircraft's range (issue 13)
    # From the physics, not the formula: a pitch rate q turns the tail's flow by q l_t / U, the tail
    # lift that adds, over the wing's dynamic pressure and area, per unit of q c-bar / (2 U)
    U, q = ac.flight.airspeed, 0.05
    qbar = 0.5 * ac.flight.rho * U**2
    d_lift = qbar * ac.tail.area * ac.tail.CLa * (q * ac.l_t / U)
    assert ac.predicted_CLq == pytest.approx(d_lift / (qbar * ac.wing.area) / (q * ac.mean_chord / (2 * U)), rel=1e-12)


def _frf(ac, p, w):
    from indicial.ingest.signals import FrequencyResponse
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H
    return FrequencyResponse(freq_hz=w / (2 * np.pi), H=H[:, None, :], outputs=OUTPUTS)


def test_a_fit_that_frees_CLq_recovers_CLde_where_the_paper_model_cannot(ac):
    truth = full_parameters(ac, "steady", {"CLq": ac.predicted_CLq})
    data = _frf(ac, truth, np.linspace(0.3, 15, 60))
    with_q = OutputErrorEstimator(ac, free=(*PAPER_FOUR, "CLq")).fit(data)
    assert with_q.converged
    for k in (*PAPER_FOUR, "CLq"):
        assert with_q.params[k] == pytest.approx(truth[k], rel=1e-6), k
    # Without the term, CLde absorbs the missing q lift (q and de correlate at low frequency)
    without = OutputErrorEstimator(ac, free=PAPER_FOUR).fit(data)
    assert abs(without.params["CLde"] / truth["CLde"] - 1) > 0.1


def test_the_fit_holds_CLq_at_its_physical_bound(ac):
    assert BOUNDS["CLq"][0] == 0.0 and BOUNDS["CLadot"][0] == 0.0
    truth = full_parameters(ac, "steady", {"CLq": -6.0})  # unphysical: lift that follows a nose-up rate down
    est = OutputErrorEstimator(ac, free=(*PAPER_FOUR, "CLq")).fit(_frf(ac, truth, np.linspace(0.3, 15, 60)))
    assert est.params["CLq"] == 0.0 and "CLq" in est.at_limit and "CLq" not in est.on_bound  # an answer, not a flag

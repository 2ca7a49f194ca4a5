"""Eqs. (18)-(22) against independent mathematics."""

import numpy as np
import pytest
from indicial.model import PARAMETERS, Aircraft, ResponseBasis, downwash_ei_term, evaluate, full_parameters, static_gain
from indicial.model.response import MODEL_SWITCHES
from scipy import integrate


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table1")


@pytest.mark.parametrize("omega", [0.3, 1.0, 4.0, 12.0])
def test_ei_term_is_the_principal_value_integral(omega):
    T0 = 0.043
    # PV int_0^{2T0} e^{-iwt}/(T0 - t) dt by QAWC, then the tail int_{2T0}^inf by QAWF.
    def f(t, part):
        return np.cos(omega * t) if part == 0 else -np.sin(omega * t)

    pv = [-integrate.quad(f, 0, 2 * T0, args=(k,), weight="cauchy", wvar=T0)[0] for k in (0, 1)]
    # tail: int_{2T0}^inf e^{-iwt}/(T0-t) dt = -int_0^inf e^{-iw(u+2T0)}/(u+T0) du
    re = -integrate.quad(lambda u: 1 / (u + T0), 0, np.inf, weight="cos", wvar=omega)[0]
    im = integrate.quad(lambda u: 1 / (u + T0), 0, np.inf, weight="sin", wvar=omega)[0]
    tail = np.exp(-1j * omega * 2 * T0) * (re + 1j * im)
    ref = pv[0] + 1j * pv[1] + tail
    assert downwash_ei_term(omega, T0) == pytest.approx(ref, rel=1e-6)
    assert downwash_ei_term(-omega, T0) == pytest.approx(np.conj(ref), rel=1e-6)


def test_unsteady_with_zero_constants_equals_steady(ac):
    from dataclasses import replace
    w = np.linspace(0.1, 20, 50)
    flat = replace(ac, F=0.0, G=0.0, wing=replace(ac.wing, y=0.0), tail=replace(ac.tail, y=0.0))
    Hu = evaluate(ResponseBasis(omega=w, aircraft=flat), full_parameters(flat, "unsteady")).H
    Hs = evaluate(ResponseBasis(omega=w, aircraft=ac), full_parameters(ac, "steady")).H
    np.testing.assert_allclose(Hu, Hs, rtol=1e-12)


@pytest.mark.parametrize("model", ["steady", "unsteady"])
def test_zero_frequency_is_the_static_solution(ac, model):
    p = full_parameters(ac, model, {"x_vane": 0.7, "Cmadot": -4.0})
    H0 = evaluate(ResponseBasis(omega=np.array([1e-7]), aircraft=ac), p).H[:, 0]
    np.testing.assert_allclose(H0.real, static_gain(ac, p), rtol=1e-5)
    assert np.all(np.abs(H0.imag) < 1e-4)


def test_conjugate_symmetry(ac):
    w = np.linspace(0.2, 15, 30)
    p = full_parameters(ac, "unsteady", {"tau_de": 0.03, "T_alpha": 0.05})
    Hp = evaluate(ResponseBasis(omega=w, aircraft=ac), p).H
    Hn = evaluate(ResponseBasis(omega=-w, aircraft=ac), p).H
    np.testing.assert_allclose(Hn, np.conj(Hp), rtol=1e-12)


@pytest.mark.parametrize("model", ["steady", "unsteady"])
def test_jacobian_matches_central_differences(ac, model):
    w = np.linspace(0.2, 15, 25)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, model, {"tau_de": 0.02, "tau_alpha": 0.01, "tau_q": 0.015, "x_vane": 0.4,
                                    "T_alpha": 0.03, "Cmadot": -3.0})
    free = list(PARAMETERS)
    J = evaluate(b, p, free).jacobian
    for j, name in enumerate(free):
        h = 1e-6 * max(1.0, abs(p[name]))
        up, dn = dict(p), dict(p)
        up[name] += h
        dn[name] -= h
        fd = (evaluate(b, up).H - evaluate(b, dn).H) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd, rtol=1e-5, atol=1e-8 * np.abs(fd).max(), err_msg=name)


def test_unsteady_changes_the_response_where_the_paper_says(ac):
    # Fig. 2: the responses coincide at low frequency and differ near the short period.
    w = np.array([0.05, 6.0])
    b = ResponseBasis(omega=w, aircraft=ac)
    Hs, Hu = (evaluate(b, full_parameters(ac, m)).H for m in MODEL_SWITCHES)
    assert abs(Hs[1, 0] - Hu[1, 0]) / abs(Hs[1, 0]) < 0.01
    assert abs(Hs[1, 1] - Hu[1, 1]) / abs(Hs[1, 1]) > 0.03

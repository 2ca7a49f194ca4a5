"""Time responses: frequency-domain route against lsim and against the direct convolution."""

import indicial.model.response_basis as response_basis
import numpy as np
import pytest
from indicial.model import Aircraft, convolution_response, full_parameters, steady_state_space, time_response
from indicial.model.inputs import InputDesign, chirp, render
from scipy import signal


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table1")


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_steady_matches_lsim(ac):
    dt = 0.005
    t = np.arange(0, 14, dt)
    de = chirp(t, 1.0, 10, 0.1, 2.0, 0.02)
    p = full_parameters(ac, "steady", {"Cmadot": -6.0})
    r = time_response(ac, p, de, dt)
    _, y, _ = signal.lsim(steady_state_space(ac, p), de, t)
    assert _rel(r.alpha, y[:, 0]) < 5e-4 and _rel(r.q, y[:, 1]) < 5e-4


def test_unsteady_matches_direct_convolution(ac, monkeypatch):
    dt = 0.0025
    t = np.arange(0, 12, dt)
    de = chirp(t, 1.0, 9, 0.1, 2.0, 0.02)
    p = full_parameters(ac, "unsteady")
    c = convolution_response(ac, p, de, dt)
    r = time_response(ac, p, de, dt)
    assert _rel(r.alpha, c.alpha) < 1e-3 and _rel(r.q, c.q) < 1e-3
    # The check has teeth: the Ei branch without the i pi/2 misses by two orders more.
    from scipy import special
    def wrong(w, T0):
        x = np.abs(w) * T0
        val = np.exp(-1j * x) * (special.expi(1j * np.where(x > 0, x, 1.0)) - 1j * np.pi / 2)
        return np.where(x > 0, val, 0)

    monkeypatch.setattr(response_basis, "downwash_ei_term", wrong)
    bad = time_response(ac, p, de, dt)
    assert _rel(bad.q, c.q) > 0.05


def test_delay_shifts_the_response(ac):
    dt = 0.005
    t = np.arange(0, 10, dt)
    de, _ = render(InputDesign(kind="doublet", amplitude=0.02, pulse_s=0.5), t, 1.0)
    base = time_response(ac, full_parameters(ac, "steady"), de, dt)
    late = time_response(ac, full_parameters(ac, "steady", {"tau_de": 0.1}), de, dt)
    np.testing.assert_allclose(late.q[20:], base.q[:-20], atol=2e-3 * np.abs(base.q).max())

"""The accelerometer's nz as a third output: the lift equation, its Jacobian, time-domain checks."""

from dataclasses import replace

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, OutputErrorEstimator, full_parameters
from indicial.model.inputs import chirp
from indicial.model.response import OUTPUTS, ResponseBasis, evaluate, static_gain
from indicial.model.timesim import convolution_response, steady_state_space
from scipy import fft, signal

# The three outputs of the nz issue (``model.response.ALL_OUTPUTS`` adds the phugoid's airspeed and theta).
ALL_OUTPUTS = (*OUTPUTS, "nz")


@pytest.fixture(scope="module")
def ac():
    return replace(Aircraft.preset("paper-table3"), x_acc=0.4)


def _nz_time(ac, p, de, dt, pad_s=30.0):
    """nz(t) through the frequency response (the route of ``timesim.time_response``)."""
    n = de.size
    N = fft.next_fast_len(n + int(pad_s / dt), real=True)
    w = 2 * np.pi * fft.rfftfreq(N, dt)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p, outputs=("nz",)).H[0]
    X = H * fft.rfft(de, N)
    if N % 2 == 0:
        X[-1] = X[-1].real
    return fft.irfft(X, N)[:n]


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_nz_matches_lsim_of_the_same_equations(ac):
    """Quasi-steady with CLq, CLadot, Cmadot and x_acc: nz = U (alpha_dot - q) - x_acc q_dot from
    the two-state system's own derivatives, integrated by lsim, within 0.5 %."""
    dt = 0.002
    t = np.arange(0, 16, dt)
    de = chirp(t, 1.0, 12, 0.1, 2.5, 0.02)
    p = full_parameters(ac, "steady", {"CLq": 4.0, "CLadot": 1.5, "Cmadot": -6.0})
    ss = steady_state_space(ac, p)
    U = ac.flight.airspeed
    C = U * (ss.A[0] - np.array([0.0, 1.0])) - ac.x_acc * ss.A[1]
    D = U * ss.B[0] - ac.x_acc * ss.B[1]
    _, y, _ = signal.lsim(signal.StateSpace(ss.A, ss.B, C[None, :], D[None, :]), de, t)
    err = _rel(_nz_time(ac, p, de, dt), y)
    print(f"nz against lsim: {100 * err:.3f} % of its peak")
    assert err < 5e-3


def test_nz_of_the_unsteady_model_matches_the_direct_convolution(ac):
    """The paper's Eqs. (10)-(17) stepped in time (no CLq/CLadot there): nz = U (alpha_dot - q) - x_acc q_dot
    with the derivatives taken from the convolution's own alpha and q, within 0.5 %."""
    dt = 0.0025
    t = np.arange(0, 12, dt)
    de = chirp(t, 1.0, 9, 0.1, 2.0, 0.02)
    p = full_parameters(ac, "unsteady")
    c = convolution_response(ac, p, de, dt)
    U = ac.flight.airspeed
    nz_c = U * (np.gradient(c.alpha, dt) - c.q) - ac.x_acc * np.gradient(c.q, dt)
    err = _rel(_nz_time(ac, p, de, dt), nz_c)
    print(f"unsteady nz against the convolution: {100 * err:.3f} % of its peak")
    assert err < 5e-3


def test_nz_is_the_lift_equation(ac):
    """nz = -(rho U^2 S / 2m) (CL's terms with their lags) - x_acc s q, written out independently."""
    w = np.linspace(0.05, 30, 300)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, "unsteady", {"CLq": 3.0, "CLadot": 1.0, "Cmadot": -4.0, "tau_de": 0.03})
    H = evaluate(b, p, outputs=ALL_OUTPUTS).H
    a, q = H[0], H[1]  # no sensor effects: these are the airframe's
    s, c = b.s, b.constants
    CLw = p["CLa_w"] * (1 - p["k_lift"] * b.P_w)
    CLt = p["CLa_t"] * (1 - p["k_lift"] * b.P_t) * (1 - p["deps_dalpha"] * (1 - p["k_downwash"] * b.Q))
    U = ac.flight.airspeed
    qS_m = ac.flight.rho * U**2 * ac.wing.area / (2 * ac.mass)
    CL = ((CLw + c["sigma"] * CLt) * a + p["CLq"] * c["c_2U"] * q + p["CLadot"] * c["c_2U"] * s * a
          + p["CLde"] * np.exp(-s * p["tau_de"]))
    np.testing.assert_allclose(H[2], -qS_m * CL - ac.x_acc * s * q, rtol=1e-10, atol=1e-12 * np.abs(H[2]).max())
    # Trailing edge down: at first the elevator's own lift, nz < 0 (up is -z); then the nose goes down and in
    # the steady state (alpha constant, a_z = -U q) the load falls, nz = -U q_static > 0.
    # (At high frequency s q -> k2 Cmde de: the offset accelerometer adds -x_acc k2 Cmde.)
    ps = {**p, "tau_de": 0.0, "CLadot": 0.0, "Cmadot": 0.0}
    hi = evaluate(ResponseBasis(omega=np.array([1e5]), aircraft=ac), ps, outputs=("nz",)).H[0, 0]
    assert hi.real == pytest.approx(-qS_m * p["CLde"] - ac.x_acc * c["k2"] * p["Cmde"], abs=1e-3 * qS_m * p["CLde"])
    lo = evaluate(ResponseBasis(omega=np.array([1e-7]), aircraft=ac), ps, outputs=("nz",)).H[0, 0]
    assert lo.real == pytest.approx(-U * static_gain(ac, ps)[1], rel=1e-5) and lo.real > 0


def test_rows_and_the_gust(ac):
    w = np.linspace(0.1, 20, 50)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, "unsteady", {"x_vane": 0.8, "tau_alpha": 0.02, "tau_q": 0.01, "T_alpha": 0.03})
    two = evaluate(b, p, gust=True)
    three = evaluate(b, p, gust=True, outputs=("alpha", "q", "nz"))
    np.testing.assert_array_equal(two.H, three.H[:2])
    np.testing.assert_array_equal(two.gust, three.gust[:2])
    np.testing.assert_array_equal(evaluate(b, p, outputs=("nz", "q")).H, three.H[[2, 1]])
    # A gust moves the aerodynamic angle, not the flight path: nz = U (s (alpha - alpha_g) - q) - x_acc s q.
    pa = {**p, "x_vane": 0.0, "tau_alpha": 0.0, "T_alpha": 0.0, "tau_q": 0.0}
    G = evaluate(b, pa, gust=True, outputs=ALL_OUTPUTS).gust
    U = ac.flight.airspeed
    np.testing.assert_allclose(G[2], U * (b.s * G[0] - b.s - G[1]) - ac.x_acc * b.s * G[1], rtol=1e-12)
    with pytest.raises(ValueError, match="outputs"):
        evaluate(b, p, outputs=("alpha", "az"))


@pytest.mark.parametrize("model", ["steady", "unsteady"])
def test_nz_jacobian_matches_finite_differences(ac, model):
    w = np.linspace(0.2, 25, 80)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, model, {"CLq": 3.0, "CLadot": 1.0, "Cmadot": -4.0, "tau_de": 0.02,
                                    "x_vane": 0.5, "tau_alpha": 0.01, "tau_q": 0.005, "T_alpha": 0.02,
                                    "k_lift": 0.7 if model == "unsteady" else 0.0})
    free = ["CLa_w", "CLa_t", "deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot", "CLq", "CLadot", "k_lift",
            "k_downwash", "tau_de", "tau_alpha", "tau_q", "x_vane", "T_alpha"]
    J = evaluate(b, p, free, outputs=ALL_OUTPUTS).jacobian
    for j, name in enumerate(free):
        h = 1e-6 * max(abs(p[name]), 1e-2)
        up = evaluate(b, {**p, name: p[name] + h}, outputs=ALL_OUTPUTS).H
        dn = evaluate(b, {**p, name: p[name] - h}, outputs=ALL_OUTPUTS).H
        fd = (up - dn) / (2 * h)
        scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        assert np.abs(J[:, j] - fd).max(axis=1).max() / scale.max() < 1e-6, name
        np.testing.assert_allclose(J[2, j], fd[2], atol=1e-6 * (np.abs(fd[2]).max() + 1e-9), err_msg=name)


def _data(ac, p, seed, nz=True):
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.arange(1, 60) / 20.0
    de = 0.02 * np.exp(2j * np.pi * rng.random(w.size)) * 20
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p, outputs=ALL_OUTPUTS).H
    Y = H * de
    sig = np.array([3e-4, 6e-4, 0.05]) * 20
    Y = Y + sig[:, None] * (rng.standard_normal(Y.shape) + 1j * rng.standard_normal(Y.shape))
    return ManeuverData(omega=w, de=de, Y=Y[:2], nz=Y[2] if nz else None)


def test_alpha_q_only_is_unchanged_by_nz_in_the_data(ac):
    p = full_parameters(ac, "steady")
    with_nz, without = _data(ac, p, 1), _data(ac, p, 1, nz=False)
    assert with_nz.outputs == ALL_OUTPUTS and without.outputs == OUTPUTS
    a = OutputErrorEstimator(ac, model="steady").fit(with_nz)
    b = OutputErrorEstimator(ac, model="steady").fit(without)
    assert a.params == b.params and a.std_corrected == b.std_corrected and a.outputs == OUTPUTS
    assert a.nz_residuals is None and len(a.noise_psd) == 2
    c = OutputErrorEstimator(ac, model="steady", outputs=ALL_OUTPUTS).fit(with_nz)
    assert c.outputs == ALL_OUTPUTS and set(c.fit_percent) == set(ALL_OUTPUTS) and len(c.noise_psd) == 3
    assert c.residuals.shape == (2, with_nz.omega.size) and c.nz_residuals.shape == (with_nz.omega.size,)
    assert c.to_dict()["outputs"] == list(ALL_OUTPUTS) and set(c.to_dict()["noise_psd"]) == set(ALL_OUTPUTS)
    # nz's noise density is estimated as its own (the data's 0.05 x 20 per real part: S = 2 sigma^2)
    assert c.noise_psd[2] == pytest.approx(2 * 1.0**2, rel=0.3)
    # asked for nz, given data without it: alpha and q, said so
    d = OutputErrorEstimator(ac, model="steady", outputs=ALL_OUTPUTS).fit(without)
    assert d.outputs == OUTPUTS and d.params == b.params
    with pytest.raises(ValueError, match="alpha and q"):
        OutputErrorEstimator(ac, outputs=("alpha", "nz"))


def test_nz_shrinks_the_lift_terms_error_bars(ac):
    p = full_parameters(ac, "steady")
    free = ("CLa_t", "Cmq", "Cmde", "CLde", "CLq")
    two = OutputErrorEstimator(ac, model="steady", free=free).fit(_data(ac, p, 3))
    three = OutputErrorEstimator(ac, model="steady", free=free, outputs=ALL_OUTPUTS).fit(_data(ac, p, 3))
    for k in ("CLa_t", "CLde", "CLq"):
        assert three.std[k] < two.std[k], k


def test_fit_many_with_nz(ac):
    p = full_parameters(ac, "steady")
    items = [(_data(ac, p, s), ac) for s in (4, 5)]
    est = OutputErrorEstimator(ac, model="steady", outputs=ALL_OUTPUTS)
    e = est.fit_many(items)
    assert e.outputs == ALL_OUTPUTS and e.settings["n_maneuvers"] == 2
    fixed = est.fit_many(items, weights=[np.array([1e4, 1e3, 1.0])] * 2)
    assert fixed.converged
    mixed = est.fit_many([items[0], (_data(ac, p, 6, nz=False), ac)])
    assert mixed.outputs == OUTPUTS  # what every maneuver carries


def test_x_acc_from_the_aircraft_file(tmp_path):
    from importlib import resources

    src = resources.files("indicial.model.presets").joinpath("paper-table3.toml").read_text(encoding="utf-8")
    f = tmp_path / "a.toml"
    f.write_text(src.replace("[geometry]\n", "[geometry]\nx_acc = 0.35\n"), encoding="utf-8")
    a = Aircraft.from_toml(f)
    assert a.x_acc == 0.35 and a.to_dict()["x_acc"] == 0.35
    assert Aircraft.preset("paper-table3").x_acc == 0.0 and "x_acc" not in Aircraft.preset("paper-table3").to_dict()

"""The 4-state longitudinal model (effect ``phugoid``) against independent mathematics."""

import numpy as np
import pytest
from indicial.model import EFFECTS, Aircraft, ResponseBasis, evaluate, full_parameters, time_response
from indicial.model.effects import PARAM_BOUNDS
from indicial.model.estimate import BOUNDS
from indicial.model.response import ALL_OUTPUTS, PHUGOID_PARAMETERS, phugoid_nominal
from indicial.model.timesim import longitudinal_state_space, steady_state_space
from scipy import signal

G = 9.80665


@pytest.fixture(scope="module", params=["paper-table1", "paper-table3"])
def ac(request):
    return Aircraft.preset(request.param)


def _coupled(ac, **extra):
    return full_parameters(ac, "steady", {"k_phugoid": 1.0, **extra})


def test_switch_off_is_the_two_state_model_bit_for_bit(ac):
    """k_phugoid = 0 (the default) takes the 2-state path: the paper's tables cannot move."""
    w = np.linspace(0.2, 20.0, 40)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = full_parameters(ac, "unsteady")
    assert p["k_phugoid"] == 0.0
    r = evaluate(b, p, ["CLa_t", "Cmq", "Cmde", "CLde"], outputs=("alpha", "q", "nz"))
    # the same through the 4-state solve with the coupling off agrees to rounding
    r4 = evaluate(b, p, ["CLa_t", "Cmq", "Cmde", "CLde", "k_phugoid"], outputs=("alpha", "q", "nz"))
    np.testing.assert_allclose(r4.H, r.H, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(r4.jacobian[:, :4], r.jacobian, rtol=1e-9, atol=1e-14)
    # off, the speed follows the motion without feeding back (as the 4-state path gives it), attitude q / s
    r2 = evaluate(b, p, outputs=("q", "airspeed", "theta"))
    r4 = evaluate(b, p, ["k_phugoid"], outputs=("q", "airspeed", "theta"))
    np.testing.assert_allclose(r2.H, r4.H, rtol=1e-11)
    np.testing.assert_allclose(r2.H[2], r2.H[0] / b.s, rtol=1e-12)
    # and the switch is first order there: alpha and q move with k at k = 0 (detectability's derivative)
    assert np.max(np.abs(evaluate(b, p, ["k_phugoid"]).jacobian)) > 1e-3 * np.max(np.abs(r.H[:2]))


def test_jacobian_matches_finite_differences(ac):
    w = np.geomspace(0.02, 30.0, 60)
    b = ResponseBasis(omega=w, aircraft=ac)
    p = _coupled(ac, M_u=0.01, tau_de=0.02, k_lift=0.8, k_downwash=0.6, CLq=3.0, CLadot=1.0, Cmadot=-4.0,
                 x_vane=0.4, tau_alpha=0.01, T_alpha=0.02, tau_q=0.01)
    free = ["CLa_w", "CLa_t", "deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot", "CLq", "CLadot", "k_lift",
            "k_downwash", "tau_de", "tau_alpha", "tau_q", "x_vane", "T_alpha", *PHUGOID_PARAMETERS]
    r = evaluate(b, p, free, outputs=ALL_OUTPUTS, gust=True)
    for j, name in enumerate(free):
        h = 1e-6 * max(1.0, abs(p[name]))
        hi = evaluate(b, {**p, name: p[name] + h}, outputs=ALL_OUTPUTS).H
        lo = evaluate(b, {**p, name: p[name] - h}, outputs=ALL_OUTPUTS).H
        fd = (hi - lo) / (2 * h)
        scale = np.max(np.abs(fd), axis=1, keepdims=True) + 1e-12
        np.testing.assert_allclose(r.jacobian[:, j] / scale, fd / scale, atol=2e-6, err_msg=name)


def test_same_response_as_the_state_space(ac):
    """The per-frequency solve against (i w I - A)^{-1} B of the 4-state state space (built apart)."""
    p = _coupled(ac, M_u=-0.005, Cmadot=-3.0, CLadot=1.5, CLq=2.0)
    w = np.geomspace(0.01, 40.0, 80)
    ss = longitudinal_state_space(ac, p)
    # rows u, alpha, theta, q
    Hss = np.stack([np.linalg.solve(1j * wk * np.eye(4) - ss.A, ss.B[:, 0]) for wk in w], axis=1)
    H = evaluate(ResponseBasis(omega=w, aircraft=ac), p, outputs=("airspeed", "alpha", "theta", "q")).H
    np.testing.assert_allclose(H, Hss, rtol=1e-9)


def test_high_frequency_limit_is_the_two_state_model(ac):
    """Above the short period the speed cannot follow: the 4-state alpha and q tend to the 2-state ones."""
    p0, p1 = full_parameters(ac, "unsteady"), {**full_parameters(ac, "unsteady"), "k_phugoid": 1.0}
    w_sp = np.sqrt(abs(np.linalg.det(steady_state_space(ac, full_parameters(ac, "steady")).A)))
    gaps = []
    for w in (w_sp, 10 * w_sp, 100 * w_sp):
        b = ResponseBasis(omega=np.array([w]), aircraft=ac)
        H0, H1 = evaluate(b, p0).H, evaluate(b, p1).H
        gaps.append(float(np.max(np.abs(H1 - H0) / np.abs(H0))))
    assert gaps[0] < 0.05 and gaps[1] < 2e-3 and gaps[2] < 2e-5
    assert gaps[0] > gaps[1] > gaps[2]
    # ... and at the phugoid they differ: there the coupling is the response
    b = ResponseBasis(omega=np.array([np.sqrt(2) * G / ac.flight.airspeed]), aircraft=ac)
    assert np.max(np.abs(evaluate(b, p1).H - evaluate(b, p0).H) / np.abs(evaluate(b, p0).H)) > 0.5


def test_static_gain_in_closed_form(ac):
    """omega -> 0 with M_u = 0: the pitch row trims alpha, lift = weight sets u, the u row sets theta."""
    p = _coupled(ac)
    H = evaluate(ResponseBasis(omega=np.array([0.0]), aircraft=ac), p,
                 outputs=("airspeed", "alpha", "theta", "q")).H[:, 0]
    U, rho, S, m = ac.flight.airspeed, ac.flight.rho, ac.wing.area, ac.mass
    c, Iy, sig = ac.mean_chord, ac.Iy, ac.tail.area / ac.wing.area
    CLt = p["CLa_t"] * (1 - p["deps_dalpha"])
    CL_a, Cm_a = p["CLa_w"] + sig * CLt, -ac.l_t / c * sig * CLt
    alpha = -p["Cmde"] / Cm_a  # Cm_a alpha + Cmde de = 0
    dCL = CL_a * alpha + p["CLde"]  # lift coefficient change per unit de
    u = -U * dCL / (2 * ac.trim_CL)  # (CL0 + dCL)(U + u)^2 = CL0 U^2, linearised
    theta = (p["X_u"] * u + p["X_alpha"] * alpha) / G  # 0 = X_u u + X_alpha alpha - g theta
    np.testing.assert_allclose(H.real, [u, alpha, theta, 0.0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(H.imag, 0.0, atol=1e-12)
    assert rho > 0 and m > 0 and Iy > 0 and S > 0


def test_phugoid_roots_near_lanchester(ac):
    """The 4-state A's slow pair against Lanchester: omega = sqrt(2) g / U, zeta = 1 / (sqrt(2) L/D).

    Lanchester holds alpha constant; the short period's own alpha and pitch-damping response lowers
    the frequency some 15 % on these aircraft (measured 0.84 and 0.83 of it), so 25 % is the reason allowed.
    """
    lam = np.linalg.eigvals(longitudinal_state_space(ac, _coupled(ac)).A)
    slow = lam[np.argmin(np.abs(lam))]
    wn, zeta = abs(slow), -slow.real / abs(slow)
    U, LD = ac.flight.airspeed, ac.trim_lift_to_drag
    assert wn == pytest.approx(np.sqrt(2) * G / U, rel=0.25)
    assert zeta == pytest.approx(1 / (np.sqrt(2) * LD), rel=0.25)
    assert slow.imag != 0.0 and np.all(lam.real < 0)


def test_nominal_values_scale_with_the_aircraft(ac):
    n = phugoid_nominal(ac)
    assert n["k_phugoid"] == 0.0 and n["M_u"] == 0.0
    assert n["X_u"] == pytest.approx(-2 * G / (ac.flight.airspeed * ac.trim_lift_to_drag))
    assert 0 < n["X_alpha"] < G
    assert 4.0 < ac.trim_lift_to_drag < 20.0
    from dataclasses import replace
    given = replace(ac, lift_to_drag=12.0)
    assert given.trim_lift_to_drag == 12.0 and given.to_dict()["lift_to_drag"] == 12.0
    assert "lift_to_drag" not in ac.to_dict()  # a file without the key hashes as before


def test_effect_bounds_per_parameter():
    e = EFFECTS["phugoid"]
    assert e.limits == {"k_phugoid": (0.0, 2.0), "X_u": (-1.0, 0.1), "M_u": (-0.1, 0.1)}
    for p, b in e.limits.items():
        assert PARAM_BOUNDS[p] == b and BOUNDS[p] == b
    # every other effect keeps its one range for all its parameters
    assert EFFECTS["unsteady"].limits == {"k_lift": (0.0, 2.0), "k_downwash": (0.0, 2.0)}
    assert e.truth(1.0) == {"k_phugoid": 1.0}
    truth = full_parameters(Aircraft.preset("paper-table3"), "steady", e.truth(1.0))
    assert truth["X_u"] == phugoid_nominal(Aircraft.preset("paper-table3"))["X_u"] and truth["M_u"] == 0.0
    from indicial.model.effects import Effect
    with pytest.raises(ValueError, match="X_u"):
        Effect(name="x", params=("k", "X_u"), unit="-", start=(1.0, 2.0), bounds=(0.0, 2.0),
               param_bounds=(("X_u", -1.0, 0.5),), description="")


def test_time_simulation_matches_the_frequency_response():
    """A sine through the time simulation (its phugoid settled) has the frequency response's gain and phase."""
    ac = Aircraft.preset("paper-table3")
    p = _coupled(ac)
    dt, w = 0.02, 0.3  # near the phugoid
    t = np.arange(0.0, 800.0, dt)
    de = 0.005 * np.sin(w * t)
    r = time_response(ac, p, de, dt)
    assert r.airspeed is not None and r.theta is not None
    H = evaluate(ResponseBasis(omega=np.array([w]), aircraft=ac), p, outputs=("airspeed", "theta", "q")).H[:, 0]
    late = t > 600.0  # ten phugoid time constants in: the transient has gone
    for y, h in zip((r.airspeed, r.theta, r.q), H):
        fit = np.linalg.lstsq(np.column_stack([np.sin(w * t[late]), np.cos(w * t[late])]), y[late], rcond=None)[0]
        got = (fit[0] + 1j * fit[1]) / 0.005  # a sin(wt) in gives a (Re H sin(wt) + Im H cos(wt)) out
        np.testing.assert_allclose(got, h, rtol=2e-3)
    # and a pulse: the state-space integration (scipy's lsim) is the independent route
    de = np.where((t > 5) & (t < 15), 0.003, 0.0)
    r = time_response(ac, p, de, dt)
    ss = longitudinal_state_space(ac, p)
    _, y, _ = signal.lsim(ss, de, t)
    np.testing.assert_allclose(r.airspeed[: 5000], y[: 5000, 0], atol=2e-3 * np.max(np.abs(y[:, 0])))
    np.testing.assert_allclose(r.theta[: 5000], y[: 5000, 2], atol=2e-3 * np.max(np.abs(y[:, 2])))
    # the 2-state truth flies no speed change
    assert time_response(ac, full_parameters(ac, "steady"), de, dt).airspeed is None


def test_unstable_truth_is_refused():
    ac = Aircraft.preset("paper-table3")
    with pytest.raises(ValueError, match="unstable"):
        time_response(ac, _coupled(ac, X_u=0.4), np.zeros(100), 0.02)


def test_transient_jacobian_matches_finite_differences():
    """The record transient's derivative (the estimator's Kaufman step) against central differences."""
    from dataclasses import replace

    ac = replace(Aircraft.preset("paper-table3"), x_acc=0.3)
    p = _coupled(ac, CLadot=1.0, Cmadot=-3.0, M_u=0.01, tau_alpha=0.01, x_vane=0.2, T_alpha=0.03, tau_q=0.01)
    w = np.geomspace(0.05, 20.0, 30)
    b = ResponseBasis(omega=w, aircraft=ac)
    dx = np.array([2.0, 0.01, 0.02, 0.005])[:, None] * np.ones(w.size)
    ends = np.where(np.arange(w.size) < 15, 1.03, 0.0)  # two records: the ends' line trimmed, the mean
    free = ["CLa_t", "Cmq", "CLadot", "Cmadot", "k_phugoid", "X_u", "M_u", "X_alpha", "tau_alpha", "x_vane",
            "T_alpha", "tau_q", "tau_de"]
    r = evaluate(b, p, free, outputs=ALL_OUTPUTS, transient=dx, transient_ends=ends)
    np.testing.assert_allclose(np.einsum("ojn,jn->on", r.transient_basis, dx), r.transient, atol=1e-12)
    for j, name in enumerate(free):
        h = 1e-6 * max(1.0, abs(p[name]))
        hi = evaluate(b, {**p, name: p[name] + h}, outputs=ALL_OUTPUTS, transient=dx, transient_ends=ends).transient
        lo = evaluate(b, {**p, name: p[name] - h}, outputs=ALL_OUTPUTS, transient=dx, transient_ends=ends).transient
        fd = (hi - lo) / (2 * h)
        np.testing.assert_allclose(r.transient_jacobian[:, j], fd, atol=2e-6 * (np.abs(fd).max() + 1e-9), err_msg=name)

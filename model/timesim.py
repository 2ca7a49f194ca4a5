"""Time responses of alpha and q to an arbitrary de(t).

Three routes, each the check of the others:

- ``time_response``: through the frequency response (``model.response``) with enough zero
  padding for the transients to settle: exact for the linear system driven by the
  band-limited interpolation of the samples, for either model and every effect.
- ``steady_state_space``: the quasi-steady model (plus Cmadot and input delay 0) as a
  two-state linear system, integrated by scipy.signal.lsim.
- ``convolution_response``: the paper's Eqs. (10)-(17) stepped in time with the Duhamel
  integrals evaluated directly over the whole history (O(n^2), as the paper warns). The
  indicial functions are integrated exactly over each sample interval for a piecewise-linear
  alpha, which also gives the principal value of the 1/(L - 1 - tau) downwash term.

Inputs and outputs are deviations from trim.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import fft, signal

from .aircraft import Aircraft
from .response import evaluate
from .response_basis import ResponseBasis


@dataclass(frozen=True, kw_only=True, eq=False)
class TimeResponse:
    """alpha [rad] and q [rad/s] as the sensors measure them, on the input's time grid; with the
    phugoid coupling on (k_phugoid != 0) also the airspeed change u [m/s] and the pitch attitude
    theta [rad] of the 4-state model (None for the 2-state model, which holds the speed)."""

    alpha: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    airspeed: npt.NDArray[np.float64] | None = None
    theta: npt.NDArray[np.float64] | None = None


def settle_time(aircraft: Aircraft) -> float:
    """Padding long enough for every transient of the model to decay [s].

    The slowest lag is the downwash's exp(-2 H U t / c_rw); ten of its time constants, and
    never less than 20 s (the short period of these aircraft lasts about a second).
    """
    a = aircraft
    tc = a.wing.root_chord / (2.0 * max(a.H, 1e-3) * a.flight.airspeed)
    return float(max(20.0, 10.0 * tc, 4.0 * a.l / a.flight.airspeed))


class UnstableModelError(ValueError):
    """A model with an unstable mode: it has no settled response to fly (``time_response``)."""


def phugoid_settle_time(aircraft: Aircraft, params: Mapping[str, float]) -> float:
    """Ten time constants of the 4-state model's slowest mode [s] (its phugoid, some 50-200 s).

    The modes are those of the quasi-steady state space (``longitudinal_state_space``); the
    indicial lags are an order of magnitude faster. An unstable mode has no settled response,
    so the frequency-domain route cannot fly it: that is an error that says so.
    """
    lam = np.linalg.eigvals(longitudinal_state_space(aircraft, params).A)
    if np.max(lam.real) >= 0.0:
        raise UnstableModelError(f"the 4-state model has an unstable mode (eigenvalues {np.round(lam, 4)}); "
                         "time_response flies stable models only (check X_u and M_u)")
    return float(10.0 / np.min(-lam.real))


def time_response(aircraft: Aircraft, params: Mapping[str, float], de: npt.ArrayLike, dt: float, *,
                  gust_alpha: npt.ArrayLike | None = None, pad_s: float | None = None) -> TimeResponse:
    """Responses to de(t) [rad] (and optionally a gust angle of attack [rad]) sampled every dt [s].

    With ``k_phugoid`` != 0 the 4-state model's airspeed and pitch attitude come too, and the
    padding covers its phugoid (``phugoid_settle_time``).
    """
    de = np.asarray(de, dtype=float)
    n = de.size
    four = params.get("k_phugoid", 0.0) != 0.0
    settle = settle_time(aircraft)
    if four:
        settle = max(settle, phugoid_settle_time(aircraft, params))
    pad = int(np.ceil((pad_s if pad_s is not None else settle) / dt))
    N = fft.next_fast_len(n + pad, real=True)
    omega = 2.0 * np.pi * fft.rfftfreq(N, dt)
    outputs = ("alpha", "q", "airspeed", "theta") if four else ("alpha", "q")
    resp = evaluate(ResponseBasis(omega=omega, aircraft=aircraft), params, gust=gust_alpha is not None,
                    outputs=outputs)
    X = resp.H * fft.rfft(de, N)[None, :]
    if gust_alpha is not None:
        assert resp.gust is not None
        X = X + resp.gust * fft.rfft(np.asarray(gust_alpha, dtype=float), N)[None, :]
    if N % 2 == 0:
        X[:, -1] = X[:, -1].real  # the Nyquist bin of a real signal is real
    y = fft.irfft(X, N, axis=-1)[:, :n]
    if four:
        return TimeResponse(alpha=y[0], q=y[1], airspeed=y[2], theta=y[3])
    return TimeResponse(alpha=y[0], q=y[1])


def steady_state_space(aircraft: Aircraft, params: Mapping[str, float]) -> signal.StateSpace:
    """The quasi-steady model as x' = A x + B de, x = (alpha, q), y = x.

    Cmadot enters through alpha-dot, which is eliminated with the alpha equation; CLadot
    divides that equation by 1 - Z_alphadot = 1 + k1 CLadot c/(2U), and CLq scales its q.
    """
    b = ResponseBasis(omega=np.array([0.0]), aircraft=aircraft)
    c, p = b.constants, params
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    CL_a = p["CLa_w"] + sig * p["CLa_t"] * (1.0 - p["deps_dalpha"])
    Cm_a = -lt_c * sig * p["CLa_t"] * (1.0 - p["deps_dalpha"])
    f = 1.0 + k1 * p.get("CLadot", 0.0) * c2U  # 1 - Z_alphadot
    a11, a12, b1 = -k1 * CL_a / f, (1.0 - k1 * p.get("CLq", 0.0) * c2U) / f, -k1 * p["CLde"] / f
    ad = k2 * p["Cmadot"] * c2U  # q' gets ad * alpha'
    A = np.array([[a11, a12], [k2 * Cm_a + ad * a11, k2 * p["Cmq"] * c2U + ad * a12]])
    B = np.array([[b1], [k2 * p["Cmde"] + ad * b1]])
    return signal.StateSpace(A, B, np.eye(2), np.zeros((2, 1)))


def longitudinal_state_space(aircraft: Aircraft, params: Mapping[str, float]) -> signal.StateSpace:
    """The quasi-steady 4-state model as x' = A x + B de, x = (u, alpha, theta, q), y = x.

    The alpha and q rows are ``steady_state_space``'s with the speed terms k Z_u u (divided by
    1 - Z_alphadot as the rest of the alpha row) and k M_u u (plus Cmadot's share of alpha-dot's);
    u' = X_u u + X_alpha alpha - g theta; theta' = q. k = k_phugoid scales the speed's feedback
    (0: alpha and q are the 2-state model's; u follows them).
    """
    two = steady_state_space(aircraft, params)
    c = ResponseBasis(omega=np.array([0.0]), aircraft=aircraft).constants
    p = params
    k = p.get("k_phugoid", 0.0)
    f = 1.0 + c["k1"] * p.get("CLadot", 0.0) * c["c_2U"]
    ad = c["k2"] * p["Cmadot"] * c["c_2U"]
    zu = k * c["Z_u"] / f  # alpha' per u
    A = np.zeros((4, 4))
    A[0, 0], A[0, 1], A[0, 2] = p["X_u"], p["X_alpha"], -c["g"]
    A[1, 0], A[1, 1], A[1, 3] = zu, two.A[0, 0], two.A[0, 1]
    A[2, 3] = 1.0
    A[3, 0], A[3, 1], A[3, 3] = k * p["M_u"] + ad * zu, two.A[1, 0], two.A[1, 1]
    B = np.array([[0.0], [two.B[0, 0]], [0.0], [two.B[1, 0]]])
    return signal.StateSpace(A, B, np.eye(4), np.zeros((4, 1)))


def _interval_weights(kernel_integral, n: int, dt: float) -> np.ndarray:
    """w_j = (1/dt) * int_{j dt}^{(j+1) dt} A(u) du from an antiderivative of A."""
    u = np.arange(n + 1) * dt
    I = kernel_integral(u)
    return np.diff(I) / dt


def convolution_response(aircraft: Aircraft, params: Mapping[str, float], de: npt.ArrayLike, dt: float) -> TimeResponse:
    """Eqs. (10)-(17) integrated in time with the convolution integrals summed directly.

    Each Duhamel integral x(t_n) = int A(t_n - t') d alpha(t') becomes sum_j w_j (alpha_{n-j} -
    alpha_{n-j-1}), with w_j the mean of the indicial function A over lag interval j (exact for
    alpha linear between samples). The alpha and q equations are stepped with the trapezoidal
    rule; the current sample enters through w_0, so each step solves a 2 x 2 linear system.
    Sensor effects, Cmadot, CLq, CLadot and delays are not part of the paper's equations and must be zero.
    """
    for k in ("tau_de", "tau_alpha", "tau_q", "x_vane", "T_alpha", "Cmadot", "CLq", "CLadot"):
        if params.get(k, 0.0) != 0.0:
            raise ValueError(f"convolution_response implements Eqs. (10)-(17) only; {k} must be 0")
    de = np.asarray(de, dtype=float)
    n = de.size
    a, p = aircraft, params
    U, crw, crt = a.flight.airspeed, a.wing.root_chord, a.tail.root_chord
    c = ResponseBasis(omega=np.array([0.0]), aircraft=a).constants
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    kl, kd = p["k_lift"], p["k_downwash"]
    aw, at, ah = 2 * a.wing.z * U / crw, 2 * a.tail.z * U / crt, 2 * a.H * U / crw
    T0 = (a.l - crw) / U
    frac = T0 / dt - np.floor(T0 / dt)
    if min(frac, 1.0 - frac) < 0.05:
        # A sample exactly at the singularity makes the PV of a step-wise alpha-dot diverge;
        # moving it by a twentieth of a sample changes the answer by O(dt).
        T0 += (0.05 - frac if frac < 0.5 else 1.05 - frac) * dt

    def lift_w(u):  # int (1 - kl y e^{-a u}) du
        return u + kl * a.wing.y / aw * np.exp(-aw * u)

    def lift_t(u):
        return u + kl * a.tail.y / at * np.exp(-at * u)

    def down(u):  # int (1 - kd F (c/U) / (T0 - u) - kd G e^{-h u}) du; log|.| gives the PV
        return u + kd * a.F * (crw / U) * np.log(np.abs(T0 - u)) + kd * a.G / ah * np.exp(-ah * u)

    ww, wt, we = (_interval_weights(f, n, dt) for f in (lift_w, lift_t, down))
    ww, wt, we = p["CLa_w"] * ww, p["CLa_t"] * wt, p["deps_dalpha"] * we
    alpha, q = np.zeros(n), np.zeros(n)
    da, dtail = np.zeros(n), np.zeros(n)  # increments of alpha and of alpha - eps
    f_prev = np.array([-k1 * p["CLde"] * de[0], k2 * p["Cmde"] * de[0]])
    for i in range(1, n):
        # History sums with the current increment left out (it is the unknown).
        hist_w = ww[1:i + 1] @ da[i - 1::-1][:i] if i > 0 else 0.0
        hist_e = we[1:i + 1] @ da[i - 1::-1][:i]
        eps_prev = we[:i] @ da[i - 1::-1][:i] if i > 1 else 0.0
        hist_t = wt[1:i + 1] @ dtail[i - 1::-1][:i]
        # With dA = alpha_i - alpha_{i-1}: CLw = hist_w + ww0 dA; eps = hist_e + we0 dA;
        # d(alpha - eps) = dA - (eps - eps_prev); CLt = hist_t + wt0 d(alpha - eps).
        e0 = hist_e - eps_prev
        cw, ce = ww[0], we[0]
        # CLt = hist_t + wt0 (dA (1 - ce) - e0)
        CL_const = hist_w + sig * (hist_t - wt[0] * e0) + p["CLde"] * de[i]
        CL_dA = cw + sig * wt[0] * (1.0 - ce)
        CLt_const, CLt_dA = hist_t - wt[0] * e0, wt[0] * (1.0 - ce)
        # f1 = q - k1 CL, f2 = k2 (-lt_c sig CLt + Cmq c2U q + Cmde de); unknowns alpha_i, q_i.
        ap = alpha[i - 1]
        M = np.array([[1.0 + 0.5 * dt * k1 * CL_dA, -0.5 * dt],
                      [0.5 * dt * k2 * lt_c * sig * CLt_dA, 1.0 - 0.5 * dt * k2 * p["Cmq"] * c2U]])
        rhs = np.array([
            ap + 0.5 * dt * (f_prev[0] - k1 * (CL_const - CL_dA * ap)),
            q[i - 1] + 0.5 * dt * (f_prev[1] + k2 * (-lt_c * sig * (CLt_const - CLt_dA * ap) + p["Cmde"] * de[i])),
        ])
        alpha[i], q[i] = np.linalg.solve(M, rhs)
        da[i] = alpha[i] - ap
        eps_i = hist_e + ce * da[i]
        dtail[i] = da[i] - (eps_i - eps_prev)
        CL = CL_const + CL_dA * da[i]
        CLt = CLt_const + CLt_dA * da[i]
        f_prev = np.array([q[i] - k1 * CL, k2 * (-lt_c * sig * CLt + p["Cmq"] * c2U * q[i] + p["Cmde"] * de[i])])
    return TimeResponse(alpha=alpha, q=q)

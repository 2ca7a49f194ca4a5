"""Frequency responses alpha/de and q/de of Eqs. (18)-(22), with their analytic Jacobian.

With s = i omega, k1 = rho U S_w / (2 m), k2 = rho U^2 S_w c / (2 I_y), sigma = S_t / S_w::

    s alpha = q - k1 { [CLw(s) + sigma CLt(s)] alpha + CLq (c/2U) q + CLadot (c/2U) s alpha + CLde de }
    s q     = k2 [ -(l_t/c) sigma CLt(s) alpha + Cmq (c/2U) q + Cmadot (c/2U) s alpha + Cmde de ]
    CLw(s)  = CLa_w (1 - k_lift P_w(s)),          P_w = s y_w / (s + 2 z_w U / c_rw)
    CLt(s)  = CLa_t (1 - k_lift P_t(s)) (1 - deps_dalpha D(s))
    D(s)    = 1 - k_downwash Q(s),  Q = s F (c_rw/U) e^{-s T0} Ei(s T0) + s G / (s + 2 H U / c_rw)

with T0 = (l - c_rw) / U and de delayed by ``tau_de``. CLq and CLadot are not in the paper
(docs/model_terms.md); both default to 0, which is the paper's Eq. (18) exactly. The quasi-steady model is
``k_lift = k_downwash = 0``; the paper's unsteady model is ``k_lift = k_downwash = 1``.
The measured outputs add the sensor effects of the discrepancy workflow::

    alpha_m = e^{-s tau_alpha} / (1 + s T_alpha) (alpha + x_vane q / U),    q_m = e^{-s tau_q} q

The third output, the accelerometer's normal specific force (``nz``, body z, down positive,
trim's 1 g removed), is the lift equation's own term: the alpha equation is s alpha = q + a_z / U
with a_z the normal acceleration, so with the lags of the unsteady model in the CL terms::

    nz = a_z - x_acc s q = U (s alpha - q) - x_acc s q
       = -(rho U^2 S_w / 2m) { [CLw(s) + sigma CLt(s)] alpha + CLq (c/2U) q + CLadot (c/2U) s alpha + CLde de }
         - x_acc s q

[m/s^2 per rad], with x_acc the accelerometer ahead of the centre of gravity (``Aircraft.x_acc``;
q_dot x r adds -x_acc q_dot along z) and alpha, q the airframe's (no vane or gyro effects).
A gust alpha_g moves the aerodynamic angle and not the flight path: its nz is U (s alpha - s
alpha_g - q) - x_acc s q. Gravity's share of a pitch change, g sin(theta_0) theta, is left out
as the equations leave it out.

Everything that depends on geometry and flight condition alone (P_w, P_t, Q, k1, k2 ...)
lives in a ``ResponseBasis`` computed once per frequency grid; the parameters then enter
algebraically, so one evaluation with its Jacobian costs a few vector operations.

Arrays are (output, frequency) with outputs ordered ``("alpha", "q")`` (``OUTPUTS``), or as
``evaluate``'s ``outputs`` asks among ``ALL_OUTPUTS``; the Jacobian is (output, parameter, frequency).

This module holds the parameters, their nominal values and ``evaluate``, the one entry; the pieces it
stands on are split by what they hold, each small enough to read at once: ``response_basis`` (the
parameter-free factors and the ``Response`` type), ``response_two`` (the 2-state terms, shared by both
models, and the closed-form solve) and ``response_four`` (the 4-state phugoid model solved per
frequency, with the record transient).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

from .aircraft import G0, OSWALD_E, Aircraft
from .response_basis import Response, ResponseBasis
from .response_four import solve_four
from .response_two import solve_two, two_state

ModelName = Literal["steady", "unsteady"]
OUTPUTS: Final = ("alpha", "q")
#: Every output the response can give: the two of the paper, the accelerometer's nz [m/s^2], and
#: the phugoid's airspeed change u [m/s] and pitch attitude theta [rad] (``phugoid``).
ALL_OUTPUTS: Final = ("alpha", "q", "nz", "airspeed", "theta")
#: The outputs only the 4-state (phugoid) model fits: the 2-state model assumes the speed constant.
PHUGOID_OUTPUTS: Final = ("airspeed", "theta")

#: Every parameter the response knows, with its unit and meaning.
PARAMETERS: Final = MappingProxyType({
    "CLa_w": ("per rad", "wing steady lift slope"),
    "CLa_t": ("per rad", "tail steady lift slope"),
    "deps_dalpha": ("-", "steady downwash gradient at the tail"),
    "Cmq": ("per rad", "pitch damping, with q c/(2U)"),
    "Cmde": ("per rad", "elevator pitching-moment effectiveness"),
    "CLde": ("per rad", "elevator lift effectiveness"),
    "Cmadot": ("per rad", "alpha-dot pitching moment, with alpha_dot c/(2U)"),
    "CLq": ("per rad", "lift due to pitch rate, with q c/(2U) (not in the paper)"),
    "CLadot": ("per rad", "alpha-dot lift, with alpha_dot c/(2U) (not in the paper)"),
    "k_lift": ("-", "fraction of the indicial lift lag of wing and tail (1 = Eq. 1)"),
    "k_downwash": ("-", "fraction of the indicial downwash lag at the tail (1 = Eq. 9)"),
    "tau_de": ("s", "delay of the elevator input"),
    "tau_alpha": ("s", "delay of the alpha sensor"),
    "tau_q": ("s", "delay of the pitch-rate sensor"),
    "x_vane": ("m", "alpha vane ahead of the centre of gravity"),
    "T_alpha": ("s", "first-order lag of the alpha sensor"),
    "k_phugoid": ("-", "speed and attitude coupling: 0 the 2-state short period, 1 the 4-state longitudinal model"),
    "X_u": ("1/s", "speed damping of the u equation (drag's speed derivative; -2 g / (U L/D) at trim)"),
    "M_u": ("1/(m s)", "pitching moment per airspeed change"),
    "X_alpha": ("m/s^2", "u equation's alpha term qbar S (CL0 - CD_alpha) / m"),
})

#: The parameters that only the 4-state model has (the others keep their 2-state meaning).
PHUGOID_PARAMETERS: Final = ("k_phugoid", "X_u", "M_u", "X_alpha")

#: What distinguishes the two models of the paper.
MODEL_SWITCHES: Final = MappingProxyType({
    "steady": {"k_lift": 0.0, "k_downwash": 0.0},
    "unsteady": {"k_lift": 1.0, "k_downwash": 1.0},
})


def phugoid_nominal(aircraft: Aircraft) -> dict[str, float]:
    """The 4-state model's parameters at the aircraft's trim, switched off (k_phugoid = 0).

    X_u = -2 g / (U L/D): the drag's speed derivative, -2 qbar S CD0 / (m U), with thrust taken
    as independent of speed and lift = weight (L/D from the aircraft, ``trim_lift_to_drag``).
    X_alpha = qbar S (CL0 - CD_alpha) / m = g (1 - CD_alpha / CL0), with CD_alpha the induced
    drag's 2 CL0 CLa_w / (pi e A): g (1 - 2 CLa_w / (pi e A)) [m/s^2]. M_u = 0: a speed change
    moves no pitching moment of a low-speed airframe with its thrust line through the c.g.
    """
    a, U = aircraft, aircraft.flight.airspeed
    return {"k_phugoid": 0.0, "X_u": -2.0 * G0 / (U * a.trim_lift_to_drag), "M_u": 0.0,
            "X_alpha": G0 * (1.0 - 2.0 * a.wing.CLa / (np.pi * OSWALD_E * a.wing.aspect_ratio))}


def full_parameters(aircraft: Aircraft, model: ModelName,
                    overrides: Mapping[str, float] | None = None) -> dict[str, float]:
    """Every response parameter: the aircraft's nominal values, the model's switches, overrides."""
    if model not in MODEL_SWITCHES:
        raise ValueError(f"model={model!r}; allowed: {', '.join(MODEL_SWITCHES)}")
    p = {name: 0.0 for name in PARAMETERS}
    p.update(aircraft.nominal())
    p.update(phugoid_nominal(aircraft))
    p.update(MODEL_SWITCHES[model])
    for k, v in (overrides or {}).items():
        if k not in PARAMETERS:
            raise KeyError(f"unknown parameter {k!r}; parameters are {', '.join(PARAMETERS)}")
        p[k] = float(v)
    return p


def evaluate(basis: ResponseBasis, params: Mapping[str, float], free: Sequence[str] = (), *,
             gust: bool = False, outputs: Sequence[str] = OUTPUTS,
             transient: npt.ArrayLike | None = None, transient_ends: npt.ArrayLike | None = None) -> Response:
    """Frequency responses of the measured alpha and q (and nz) to de, and their Jacobian.

    Parameters
    ----------
    basis : ResponseBasis
        Parameter-free factors on the frequency grid.
    params : mapping
        A value for every name in ``PARAMETERS`` (see ``full_parameters``).
    free : sequence of str
        Parameters to differentiate with respect to, in the order of the Jacobian's axis 1.
    gust : bool
        Also return the response to a vertical gust angle of attack alpha_g (the vane sees
        alpha + alpha_g; the equations are written in the aerodynamic angle, so alpha_g
        enters as the input [s alpha_g, 0]).
    outputs : sequence of str
        The rows of H, the Jacobian and the gust response, in this order, among ``ALL_OUTPUTS``
        (default ``OUTPUTS``, alpha and q).
    transient : (4, n) real array, optional
        The 4-state model's state changes over the record, x(0) - x(T) of (u [m/s], alpha [rad],
        theta [rad], q [rad/s]) per frequency (constant within a maneuver). A record's finite
        Fourier transform on the multiples of 1/T is X = A(s)^{-1} (b de + M (x(0) - x(T))), with
        M the coefficients of s in A: a phugoid still swinging when the record ends (tens of seconds
        against its 50-200 s decay) leaves this term, which a fit must carry (``model.estimate``).
        nz adds -U dalpha + x_acc dq (its alpha-dot and q-dot are derivatives of the record).
        Given, the 4-state model is solved (whatever k_phugoid) and ``Response.transient*`` filled.
    transient_ends : (n,) real array, optional
        Where the record's outputs had the line through their end means removed (the pipeline's
        ``endpoints`` trim), T / T' (T' the time between the ends' mean times), else 0: that line's
        transform, (y(T) - y(0)) T / (T' s) on the 1/T grid, comes off the transient too, with the
        output's change between the ends taken as its states' (alpha + x_vane q / U, q, u, theta;
        nz's -U q: its alpha-dot and q-dot have settled at the ends).
    """
    bad = [o for o in outputs if o not in ALL_OUTPUTS]
    if bad or not outputs:
        raise ValueError(f"outputs={list(outputs)!r}; allowed: {', '.join(ALL_OUTPUTS)}")
    unknown = [f for f in free if f not in PARAMETERS]
    if unknown:
        raise KeyError(f"cannot differentiate with respect to {unknown[0]!r}; parameters are {', '.join(PARAMETERS)}")
    terms = two_state(basis, params, outputs)
    s = basis.s
    four = params["k_phugoid"] != 0.0 or any(f in PHUGOID_PARAMETERS for f in free) or transient is not None
    if not four:
        return solve_two(terms, free, gust)
    # The 4-state model: solved per frequency, with its own Jacobian (``response_four``).
    dx = None if transient is None else np.asarray(transient, dtype=float)
    if dx is not None and dx.shape != (4, s.size):
        raise ValueError(f"transient must be (4, {s.size}) state changes; got {dx.shape}")
    ends = None if transient_ends is None else np.broadcast_to(np.asarray(transient_ends, dtype=float), s.shape)
    return solve_four(terms, free, gust, dx, ends)


def static_gain(aircraft: Aircraft, params: Mapping[str, float]) -> npt.NDArray[np.float64]:
    """The omega -> 0 limit solved directly from the static equations (a test reference).

    With s = 0: (1 - k1 CLq c/2U) q = k1 (CLa_w + sigma CLa_t (1 - deps)) alpha + k1 CLde de and
    0 = -(l_t/c) sigma CLa_t (1 - deps) alpha + Cmq (c/2U) q + Cmde de (CLadot drops out).
    """
    b = ResponseBasis(omega=np.array([0.0]), aircraft=aircraft)
    c = b.constants
    p = params
    CLt0 = p["CLa_t"] * (1.0 - p["deps_dalpha"])
    M = np.array([[c["k1"] * (p["CLa_w"] + c["sigma"] * CLt0), -(1.0 - c["k1"] * p["CLq"] * c["c_2U"])],
                  [c["lt_c"] * c["sigma"] * CLt0, -p["Cmq"] * c["c_2U"]]])
    rhs = np.array([-c["k1"] * p["CLde"], p["Cmde"]])
    alpha, q = np.linalg.solve(M, rhs)
    return np.array([alpha + p["x_vane"] / c["U"] * q, q])

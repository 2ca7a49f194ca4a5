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
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType
from typing import Any, Final, Literal

import numpy as np
import numpy.typing as npt
from scipy import special

from .aircraft import G0, OSWALD_E, Aircraft

Complex2D = npt.NDArray[np.complex128]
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


def downwash_ei_term(omega: npt.ArrayLike, T0: float) -> npt.NDArray[np.complex128]:
    """e^{-s T0} Ei(s T0) at s = i omega: the principal-value Laplace transform of 1/(T0 - t).

    scipy's ``expi(1j x)`` = Ci(x) + i (Si(x) + pi/2) for x > 0 is the branch that equals
    PV int_0^inf e^{-i w t} / (T0 - t) dt; negative frequencies take the complex conjugate.
    """
    w = np.asarray(omega, dtype=float)
    x = np.abs(w) * T0
    with np.errstate(invalid="ignore"):
        val = np.exp(-1j * x) * special.expi(1j * np.where(x > 0, x, 1.0))
    val = np.where(w < 0, np.conj(val), val)
    return np.where(x > 0, val, 0.0 + 0.0j)  # the omega -> 0 value is multiplied by s = 0


@dataclass(frozen=True, kw_only=True, eq=False)
class ResponseBasis:
    """What Eqs. (20)-(22) need that no free parameter changes, on one frequency grid.

    Parameters
    ----------
    omega : (n,) array
        Angular frequencies [rad/s].
    aircraft : Aircraft
        Geometry, mass, indicial constants and flight condition.
    """

    omega: npt.NDArray[np.float64]
    aircraft: Aircraft

    def __post_init__(self) -> None:
        w = np.array(self.omega, dtype=float)
        if w.ndim != 1 or not np.all(np.isfinite(w)):
            raise ValueError("omega must be a 1-D array of finite frequencies [rad/s]")
        w.setflags(write=False)
        object.__setattr__(self, "omega", w)

    @cached_property
    def s(self) -> npt.NDArray[np.complex128]:
        # numpy's stubs type 1j * float64 as complexfloating[Any, Any]; at run time it is complex128
        return (1j * self.omega).astype(np.complex128, copy=False)

    @cached_property
    def constants(self) -> Mapping[str, float]:
        """k1 [1/s], k2 [1/s^2], sigma, l_t/c, c/(2U) [s], U [m/s], x_acc [m], g [m/s^2] and the
        lift's speed term Z_u = -2 g / U^2 [1/m] (lift = weight at trim, ``phugoid_nominal``)."""
        a = self.aircraft
        U, rho = a.flight.airspeed, a.flight.rho
        return MappingProxyType({
            "k1": rho * U * a.wing.area / (2.0 * a.mass),
            "k2": rho * U**2 * a.wing.area * a.mean_chord / (2.0 * a.Iy),
            "sigma": a.tail.area / a.wing.area,
            "lt_c": a.l_t / a.mean_chord,
            "c_2U": a.mean_chord / (2.0 * U),
            "U": U,
            "x_acc": a.x_acc,
            "g": G0,
            "Z_u": -2.0 * G0 / U**2,
        })

    @cached_property
    def P_w(self) -> npt.NDArray[np.complex128]:
        """Wing indicial lift lag s y_w / (s + 2 z_w U / c_rw) (Eq. 20)."""
        w, U = self.aircraft.wing, self.aircraft.flight.airspeed
        return self.s * w.y / (self.s + 2.0 * w.z * U / w.root_chord)

    @cached_property
    def P_t(self) -> npt.NDArray[np.complex128]:
        """Tail indicial lift lag (Eq. 21)."""
        t, U = self.aircraft.tail, self.aircraft.flight.airspeed
        return self.s * t.y / (self.s + 2.0 * t.z * U / t.root_chord)

    @cached_property
    def Q(self) -> npt.NDArray[np.complex128]:
        """Downwash lag s F (c_rw/U) e^{-s T0} Ei(s T0) + s G / (s + 2 H U / c_rw) (Eq. 21)."""
        a = self.aircraft
        U, cr = a.flight.airspeed, a.wing.root_chord
        T0 = (a.l - cr) / U
        ei = self.s * a.F * (cr / U) * downwash_ei_term(self.omega, T0)
        return ei + self.s * a.G / (self.s + 2.0 * a.H * U / cr)


@dataclass(frozen=True, kw_only=True, eq=False)
class StackedBasis:
    """Several maneuvers' bases end to end: the constants become per-frequency arrays.

    ``evaluate`` works on it unchanged (every operation is elementwise in frequency), so one
    parameter set can be fitted to maneuvers flown at different flight conditions.
    """

    omega: npt.NDArray[np.float64]
    s: npt.NDArray[np.complex128]
    constants: Mapping[str, npt.NDArray[np.float64]]
    P_w: npt.NDArray[np.complex128]
    P_t: npt.NDArray[np.complex128]
    Q: npt.NDArray[np.complex128]

    @classmethod
    def of(cls, bases: Sequence[ResponseBasis]) -> StackedBasis:
        cat = np.concatenate
        keys = bases[0].constants.keys()
        return cls(omega=cat([b.omega for b in bases]), s=cat([b.s for b in bases]),
                   constants=MappingProxyType({k: cat([np.full(b.omega.size, b.constants[k]) for b in bases])
                                               for k in keys}),
                   P_w=cat([b.P_w for b in bases]), P_t=cat([b.P_t for b in bases]), Q=cat([b.Q for b in bases]))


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


@dataclass(frozen=True, kw_only=True, eq=False)
class Response:
    """H (output, frequency) and, when asked, dH/dtheta (output, parameter, frequency)."""

    H: Complex2D
    jacobian: npt.NDArray[np.complex128] | None
    free: tuple[str, ...]
    gust: Complex2D | None = None  # response to a gust angle of attack, (output, frequency)
    #: The 4-state model's record transient (``evaluate(..., transient=)``): its outputs (output,
    #: frequency), their derivative at the given state changes (output, parameter, frequency) and the
    #: outputs per unit change of each state (output, state, frequency; states u, alpha, theta, q).
    transient: Complex2D | None = None
    transient_jacobian: npt.NDArray[np.complex128] | None = None
    transient_basis: npt.NDArray[np.complex128] | None = None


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
    c, s = basis.constants, basis.s
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    p = params
    Lw, Lt = 1.0 - p["k_lift"] * basis.P_w, 1.0 - p["k_lift"] * basis.P_t
    D = 1.0 - p["k_downwash"] * basis.Q
    Ct1 = Lt * (1.0 - p["deps_dalpha"] * D)  # CLt per unit CLa_t
    CLw, CLt = p["CLa_w"] * Lw, p["CLa_t"] * Ct1
    # [[A11, -A12], [A21, A22]] (alpha, q) = (b1, b2) de. A11's s (1 + k1 CLadot c/2U) is the
    # 1 / (1 - Z_alphadot) factor written implicitly; A12 = 1 - Z_q with Z_q = k1 CLq c/2U.
    A11 = s * (1.0 + k1 * p["CLadot"] * c2U) + k1 * (CLw + sig * CLt)
    A12 = 1.0 - k1 * p["CLq"] * c2U
    A21 = k2 * lt_c * sig * CLt - k2 * p["Cmadot"] * c2U * s
    A22 = s - k2 * p["Cmq"] * c2U
    delay: npt.NDArray[np.complex128] = np.exp(-s * p["tau_de"])  # numpy's stubs leave exp's dtype open
    b1, b2 = -k1 * p["CLde"] * delay, k2 * p["Cmde"] * delay
    det = A11 * A22 + A12 * A21
    Ha, Hq = (A22 * b1 + A12 * b2) / det, (A11 * b2 - A21 * b1) / det
    Ma = np.exp(-s * p["tau_alpha"]) / (1.0 + s * p["T_alpha"])
    Mq = np.exp(-s * p["tau_q"])
    xU = p["x_vane"] / c["U"]
    U, xa = c["U"], c["x_acc"]

    def rows(a: np.ndarray, q: np.ndarray, gust_nz: bool = False, u: np.ndarray | None = None,
             th: np.ndarray | None = None) -> np.ndarray:
        """The outputs asked for from the airframe's alpha and q (and u, theta): nz = U (s alpha - q)
        - x_acc s q, less U s alpha_g for the gust input (the flight path does not see the gust);
        for the 2-state model (u, th None) theta = q / s and u is the speed the motion drives,
        (X_alpha alpha - g theta) / (s - X_u), which it does not feed back (k_phugoid = 0)."""
        out = []
        for o in outputs:
            if o == "alpha":
                out.append(Ma * (a + xU * q))
            elif o == "q":
                out.append(Mq * q)
            elif o == "nz":
                out.append(U * (s * a - q) - xa * s * q - (U * s if gust_nz else 0.0))
            elif o == "airspeed":
                theta = np.divide(q, s, out=np.zeros_like(s), where=s != 0)
                out.append((p["X_alpha"] * a - c["g"] * theta) / (s - p["X_u"]) if u is None else u)
            else:
                out.append(np.divide(q, s, out=np.zeros_like(s), where=s != 0) if th is None else th)
        return np.stack(out)

    four = p["k_phugoid"] != 0.0 or any(f in PHUGOID_PARAMETERS for f in free) or transient is not None
    if four:
        # The 4-state model: solved per frequency, with its own Jacobian (``_evaluate_four``).
        dx = None if transient is None else np.asarray(transient, dtype=float)
        if dx is not None and dx.shape != (4, s.size):
            raise ValueError(f"transient must be (4, {s.size}) state changes; got {dx.shape}")
        ends = None if transient_ends is None else np.broadcast_to(np.asarray(transient_ends, dtype=float), s.shape)
        return _evaluate_four(basis, p, free, (A11, A12, A21, A22, b1, b2, delay), rows, gust,
                              (Lw, Lt, D, Ct1, Ma), outputs, dx, ends)
    H = rows(Ha, Hq)
    G = None
    if gust:  # input vector [s, 0]: alpha_a = (A22 s)/det, q = -A21 s / det
        Ga, Gq = A22 * s / det, -A21 * s / det
        G = rows(Ga, Gq, gust_nz=True)
    if not free:
        return Response(H=H, jacobian=None, free=(), gust=G)
    zero = np.zeros_like(s)
    dCt = _dCt(basis, p, Lw, Lt, D, Ct1)
    J = np.empty((len(outputs), len(free), s.size), dtype=complex)

    for j, name in enumerate(free):
        sensor = _sensor_row(name, outputs, H, Hq, Ma, p, s, c["U"])
        if sensor is not None:
            J[:, j] = sensor
            continue
        dA11 = dA12 = dA21 = dA22 = db1 = db2 = zero
        if name in dCt:
            dw, dt = dCt[name]
            dA11, dA21 = k1 * (dw + sig * dt), k2 * lt_c * sig * dt
        elif name == "Cmq":
            dA22 = np.full_like(s, -k2 * c2U)
        elif name == "Cmadot":
            dA21 = -k2 * c2U * s
        elif name == "CLq":
            dA12 = np.full_like(s, -k1 * c2U)
        elif name == "CLadot":
            dA11 = k1 * c2U * s
        elif name == "Cmde":
            db2 = k2 * delay
        elif name == "CLde":
            db1 = -k1 * delay
        elif name == "tau_de":
            db1, db2 = -s * b1, -s * b2
        else:
            raise KeyError(f"cannot differentiate with respect to {name!r}; parameters are {', '.join(PARAMETERS)}")
        ddet = dA11 * A22 + A11 * dA22 + dA12 * A21 + A12 * dA21
        dHa = (dA22 * b1 + A22 * db1 + dA12 * b2 + A12 * db2 - Ha * ddet) / det
        dHq = (dA11 * b2 + A11 * db2 - dA21 * b1 - A21 * db1 - Hq * ddet) / det
        J[:, j] = rows(dHa, dHq)
    return Response(H=H, jacobian=J, free=tuple(free), gust=G)


def _dCt(basis: ResponseBasis | StackedBasis, p: Mapping[str, float], Lw: np.ndarray, Lt: np.ndarray,
         D: np.ndarray, Ct1: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """d(CLw, CLt) for the parameters that move the lift curves."""
    zero = np.zeros_like(basis.s)
    return {
        "CLa_w": (Lw, zero), "CLa_t": (zero, Ct1), "deps_dalpha": (zero, -p["CLa_t"] * Lt * D),
        "k_lift": (-p["CLa_w"] * basis.P_w, -p["CLa_t"] * basis.P_t * (1.0 - p["deps_dalpha"] * D)),
        "k_downwash": (zero, p["CLa_t"] * Lt * p["deps_dalpha"] * basis.Q),
    }


def _sensor_row(name: str, outputs: Sequence[str], H: np.ndarray, Hq: np.ndarray, Ma: np.ndarray,
                p: Mapping[str, float], s: np.ndarray, U: np.ndarray | float) -> np.ndarray | None:
    """A sensor parameter's derivative: it moves its own sensor's output only; None for any other."""
    zero = np.zeros_like(s)
    ia = outputs.index("alpha") if "alpha" in outputs else -1
    iq = outputs.index("q") if "q" in outputs else -1
    if name == "tau_alpha":
        d = {"alpha": -s * H[ia] if ia >= 0 else zero}
    elif name == "T_alpha":
        d = {"alpha": -s / (1.0 + s * p["T_alpha"]) * H[ia] if ia >= 0 else zero}
    elif name == "x_vane":
        d = {"alpha": Ma * Hq / U}
    elif name == "tau_q":
        d = {"q": -s * H[iq] if iq >= 0 else zero}
    else:
        return None
    return np.stack([d.get(o, zero) for o in outputs])


#: State order of the 4-state model: airspeed change, alpha, pitch attitude, pitch rate.
_U, _A, _TH, _Q = range(4)


def _evaluate_four(basis: ResponseBasis | StackedBasis, p: Mapping[str, float], free: Sequence[str],
                   two: tuple[Any, ...], rows: Callable[..., np.ndarray], gust: bool,
                   lifts: tuple[np.ndarray, ...], outputs: Sequence[str],
                   transient: np.ndarray | None = None, ends: np.ndarray | None = None) -> Response:
    """The 4-state longitudinal model (u, alpha, theta, q) solved per frequency: A(s) x = b de.

    Rows (stability axes, level flight, gamma0 = 0)::

        (s - X_u) u - X_alpha alpha + g theta                 = 0
        -k Z_u u + A11 alpha - A12 q                          = b1      (the 2-state alpha row)
        s theta - q                                           = 0
        -k M_u u + A21 alpha + A22 q                          = b2      (the 2-state pitch row)

    with k = k_phugoid scaling the speed's feedback into lift and moment: k = 0 leaves alpha and q
    the 2-state model's (the speed still follows them), and their derivative with respect to k is
    first order there (a switch on the u row's driving terms too would enter alpha and q as k^2, and
    no test at k = 0 could see it). The Jacobian is dx = A^{-1} (db - dA x), all frequencies and
    parameters in one batched solve.
    """
    A11, A12, A21, A22, b1, b2, delay = two
    Lw, Lt, D, Ct1, Ma = lifts
    c, s = basis.constants, basis.s
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    k, g, Zu = p["k_phugoid"], c["g"], c["Z_u"]
    n = s.size
    zero = np.zeros_like(s)
    A = np.zeros((n, 4, 4), dtype=complex)
    A[:, _U, _U], A[:, _U, _A], A[:, _U, _TH] = s - p["X_u"], -p["X_alpha"] + zero, g + zero
    A[:, _A, _U], A[:, _A, _A], A[:, _A, _Q] = -k * Zu + zero, A11, -A12 + zero
    A[:, _TH, _TH], A[:, _TH, _Q] = s, -1.0
    A[:, _Q, _U], A[:, _Q, _A], A[:, _Q, _Q] = -k * p["M_u"] + zero, A21, A22
    b = np.zeros((n, 4), dtype=complex)
    b[:, _A], b[:, _Q] = b1, b2
    rhs = [b]
    if gust:  # the gust angle enters the alpha row as s alpha_g (the states are the air's alpha)
        bg = np.zeros((n, 4), dtype=complex)
        bg[:, _A] = s
        rhs.append(bg)
    # M, the coefficients of s in A (the record transient's input M (x(0) - x(T))).
    Mm = np.zeros((n, 4, 4), dtype=complex)
    Mm[:, _U, _U] = Mm[:, _TH, _TH] = Mm[:, _Q, _Q] = 1.0
    Mm[:, _A, _A], Mm[:, _Q, _A] = 1.0 + k1 * p["CLadot"] * c2U, -k2 * p["Cmadot"] * c2U
    if transient is not None:
        rhs += [Mm[:, :, j] for j in range(4)]
    X = np.linalg.solve(A, np.stack(rhs, axis=-1))  # (n, 4, n_rhs)
    x = X[:, :, 0]

    def out(xx: np.ndarray, gust_nz: bool = False) -> np.ndarray:
        return rows(xx[:, _A], xx[:, _Q], gust_nz=gust_nz, u=xx[:, _U], th=xx[:, _TH])

    nz_row = list(outputs).index("nz") if "nz" in outputs else -1
    # Each output's change over the record per unit state change x(0) - x(T) (``transient_ends``).
    xU = p["x_vane"] / c["U"]
    ends_of = {"alpha": (_A, 1.0), "q": (_Q, 1.0), "airspeed": (_U, 1.0), "theta": (_TH, 1.0), "nz": (_Q, -c["U"])}
    inv_s = np.divide(1.0, s, out=np.zeros_like(s), where=s != 0)

    def out_transient(xx: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """The outputs of a transient; nz's alpha-dot and q-dot are the record's derivatives, which
        carry alpha(T) - alpha(0) and q(T) - q(0) beside s X (the finite Fourier transform of a derivative)."""
        y = out(xx)
        if nz_row >= 0:
            y[nz_row] = y[nz_row] - c["U"] * dx[_A] + c["x_acc"] * dx[_Q]
        if ends is not None:
            for i, o in enumerate(outputs):
                k, g = ends_of[o]
                change = g * dx[k] + (xU * dx[_Q] if o == "alpha" else 0.0)
                y[i] = y[i] - ends * change * inv_s
        return y

    H = out(x)
    G = out(X[:, :, 1], gust_nz=True) if gust else None
    tr = tr_basis = xz = None
    if transient is not None:
        first = 1 + int(gust)
        unit = np.eye(4)[:, :, None] * np.ones(n)  # (state j, state, n)
        tr_basis = np.stack([out_transient(X[:, :, first + j], unit[j]) for j in range(4)], axis=1)
        xz = np.einsum("nij,jn->ni", X[:, :, first:first + 4], transient)
        tr = out_transient(xz, transient)
    if not free:
        return Response(H=H, jacobian=None, free=(), gust=G, transient=tr, transient_basis=tr_basis)
    dCt = _dCt(basis, p, Lw, Lt, D, Ct1)
    J = np.empty((len(outputs), len(free), n), dtype=complex)
    TJ = None if tr is None else np.empty_like(J)
    cols: list[np.ndarray] = []
    tr_cols: list[np.ndarray] = []
    where = []
    for j, name in enumerate(free):
        sensor = _sensor_row(name, outputs, H, x[:, _Q], Ma, p, s, c["U"])
        if sensor is not None:
            J[:, j] = sensor
            if TJ is not None and tr is not None and xz is not None:
                # the sensors filter the transient as the response; the record terms (nz's, the ends')
                # are the record's own and pass unfiltered
                TJ[:, j] = _sensor_row(name, outputs, out(xz), xz[:, _Q], Ma, p, s, c["U"])
                if name == "x_vane" and ends is not None and transient is not None and "alpha" in outputs:
                    TJ[list(outputs).index("alpha"), j] -= ends * transient[_Q] / c["U"] * inv_s
            continue
        dA = np.zeros((n, 4, 4), dtype=complex)
        db = np.zeros((n, 4), dtype=complex)
        if name in dCt:
            dw, dt = dCt[name]
            dA[:, _A, _A], dA[:, _Q, _A] = k1 * (dw + sig * dt), k2 * lt_c * sig * dt
        elif name == "Cmq":
            dA[:, _Q, _Q] = -k2 * c2U
        elif name == "Cmadot":
            dA[:, _Q, _A] = -k2 * c2U * s
        elif name == "CLq":
            dA[:, _A, _Q] = k1 * c2U  # A's entry is -A12 = -(1 - k1 CLq c/2U)
        elif name == "CLadot":
            dA[:, _A, _A] = k1 * c2U * s
        elif name == "Cmde":
            db[:, _Q] = k2 * delay
        elif name == "CLde":
            db[:, _A] = -k1 * delay
        elif name == "tau_de":
            db = -s[:, None] * b
        elif name == "k_phugoid":
            dA[:, _A, _U], dA[:, _Q, _U] = -Zu, -p["M_u"]
        elif name == "X_u":
            dA[:, _U, _U] = -1.0
        elif name == "X_alpha":
            dA[:, _U, _A] = -1.0
        elif name == "M_u":
            dA[:, _Q, _U] = -k
        else:
            raise KeyError(f"cannot differentiate with respect to {name!r}; parameters are {', '.join(PARAMETERS)}")
        cols.append(db - np.einsum("nij,nj->ni", dA, x))
        if xz is not None and transient is not None:
            dM = np.zeros((n, 4), dtype=complex)  # d(M) (x(0) - x(T)): only the alpha-dot terms move M
            if name == "CLadot":
                dM[:, _A] = k1 * c2U * transient[_A]
            elif name == "Cmadot":
                dM[:, _Q] = -k2 * c2U * transient[_A]
            tr_cols.append(dM - np.einsum("nij,nj->ni", dA, xz))
        where.append(j)
    if cols:
        dX = np.linalg.solve(A, np.stack(cols + tr_cols, axis=-1))  # (n, 4, n_structural (x 2))
        for i, j in enumerate(where):
            J[:, j] = out(dX[:, :, i])
            if TJ is not None:
                TJ[:, j] = out(dX[:, :, len(cols) + i])
    return Response(H=H, jacobian=J, free=tuple(free), gust=G, transient=tr, transient_jacobian=TJ,
                    transient_basis=tr_basis)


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

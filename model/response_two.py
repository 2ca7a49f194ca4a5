"""The 2-state short-period model (alpha, q) at one parameter set: its terms, its outputs, its solve.

The equations are ``model.response``'s docstring, written implicitly as
[[A11, -A12], [A21, A22]] (alpha, q) = (b1, b2) de. ``two_state`` computes those terms once per
evaluation; they are also the alpha and q rows of the 4-state model (``response_four``), which is
why they live here, apart from the closed-form solve ``solve_two``: both solves share them, the
outputs built from alpha and q (``TwoState.rows``: the sensors, nz, and the 2-state model's theta and
the speed the motion drives) and the derivatives of the lift curves and the sensors
(``lift_derivatives``, ``sensor_row``). ``model.response.evaluate`` picks the solve.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .response_basis import Response, ResponseBasis, StackedBasis


@dataclass(frozen=True, kw_only=True, eq=False)
class TwoState:
    """The 2-state model's terms on one grid at one parameter set (``two_state``), for these outputs.

    ``A11 .. b2`` the implicit matrix and input, ``delay`` the elevator's e^{-s tau_de}, ``Lw, Lt, D``
    the wing's and tail's lift lags and the downwash lag's factor, ``Ct1`` the tail's lift per unit
    CLa_t, ``det, Ha, Hq`` the closed-form solve, ``Ma, Mq`` the alpha and q sensors' filters.
    """

    basis: ResponseBasis | StackedBasis
    p: Mapping[str, float]
    outputs: Sequence[str]
    A11: Any
    A12: Any
    A21: Any
    A22: Any
    b1: Any
    b2: Any
    delay: npt.NDArray[np.complex128]
    Lw: Any
    Lt: Any
    D: Any
    Ct1: Any
    det: Any
    Ha: Any
    Hq: Any
    Ma: Any
    Mq: Any

    def rows(self, a: np.ndarray, q: np.ndarray, gust_nz: bool = False, u: np.ndarray | None = None,
             th: np.ndarray | None = None) -> np.ndarray:
        """The outputs asked for from the airframe's alpha and q (and u, theta): nz = U (s alpha - q)
        - x_acc s q, less U s alpha_g for the gust input (the flight path does not see the gust);
        for the 2-state model (u, th None) theta = q / s and u is the speed the motion drives,
        (X_alpha alpha - g theta) / (s - X_u), which it does not feed back (k_phugoid = 0)."""
        c, s, p = self.basis.constants, self.basis.s, self.p
        xU = p["x_vane"] / c["U"]
        U, xa = c["U"], c["x_acc"]
        out = []
        for o in self.outputs:
            if o == "alpha":
                out.append(self.Ma * (a + xU * q))
            elif o == "q":
                out.append(self.Mq * q)
            elif o == "nz":
                out.append(U * (s * a - q) - xa * s * q - (U * s if gust_nz else 0.0))
            elif o == "airspeed":
                theta = np.divide(q, s, out=np.zeros_like(s), where=s != 0)
                out.append((p["X_alpha"] * a - c["g"] * theta) / (s - p["X_u"]) if u is None else u)
            else:
                out.append(np.divide(q, s, out=np.zeros_like(s), where=s != 0) if th is None else th)
        return np.stack(out)


def two_state(basis: ResponseBasis | StackedBasis, p: Mapping[str, float], outputs: Sequence[str]) -> TwoState:
    """The 2-state model's terms at parameters ``p`` (a value for every ``model.response.PARAMETERS``)."""
    c, s = basis.constants, basis.s
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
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
    return TwoState(basis=basis, p=p, outputs=outputs, A11=A11, A12=A12, A21=A21, A22=A22, b1=b1, b2=b2,
                    delay=delay, Lw=Lw, Lt=Lt, D=D, Ct1=Ct1, det=det, Ha=Ha, Hq=Hq, Ma=Ma, Mq=Mq)


def solve_two(t: TwoState, free: Sequence[str], gust: bool) -> Response:
    """The 2-state model's response in closed form, with its Jacobian by the same closed form."""
    c, s = t.basis.constants, t.basis.s
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    A11, A12, A21, A22, b1, b2, det, Ha, Hq = t.A11, t.A12, t.A21, t.A22, t.b1, t.b2, t.det, t.Ha, t.Hq
    H = t.rows(Ha, Hq)
    G = None
    if gust:  # input vector [s, 0]: alpha_a = (A22 s)/det, q = -A21 s / det
        Ga, Gq = A22 * s / det, -A21 * s / det
        G = t.rows(Ga, Gq, gust_nz=True)
    if not free:
        return Response(H=H, jacobian=None, free=(), gust=G)
    zero = np.zeros_like(s)
    dCt = lift_derivatives(t)
    J = np.empty((len(t.outputs), len(free), s.size), dtype=complex)

    for j, name in enumerate(free):
        sensor = sensor_row(name, t, H, Hq)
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
            db2 = k2 * t.delay
        elif name == "CLde":
            db1 = -k1 * t.delay
        elif name == "tau_de":
            db1, db2 = -s * b1, -s * b2
        else:  # ``evaluate`` has checked the names; the 4-state model's own go to ``response_four``
            raise KeyError(f"the 2-state model cannot differentiate with respect to {name!r}")
        ddet = dA11 * A22 + A11 * dA22 + dA12 * A21 + A12 * dA21
        dHa = (dA22 * b1 + A22 * db1 + dA12 * b2 + A12 * db2 - Ha * ddet) / det
        dHq = (dA11 * b2 + A11 * db2 - dA21 * b1 - A21 * db1 - Hq * ddet) / det
        J[:, j] = t.rows(dHa, dHq)
    return Response(H=H, jacobian=J, free=tuple(free), gust=G)


def lift_derivatives(t: TwoState) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """d(CLw, CLt) for the parameters that move the lift curves."""
    basis, p = t.basis, t.p
    zero = np.zeros_like(basis.s)
    return {
        "CLa_w": (t.Lw, zero), "CLa_t": (zero, t.Ct1), "deps_dalpha": (zero, -p["CLa_t"] * t.Lt * t.D),
        "k_lift": (-p["CLa_w"] * basis.P_w, -p["CLa_t"] * basis.P_t * (1.0 - p["deps_dalpha"] * t.D)),
        "k_downwash": (zero, p["CLa_t"] * t.Lt * p["deps_dalpha"] * basis.Q),
    }


def sensor_row(name: str, t: TwoState, H: np.ndarray, Hq: np.ndarray) -> np.ndarray | None:
    """A sensor parameter's derivative: it moves its own sensor's output only; None for any other.
    ``H`` the outputs and ``Hq`` the airframe's q they were built from."""
    outputs, s, p, U = t.outputs, t.basis.s, t.p, t.basis.constants["U"]
    zero = np.zeros_like(s)
    ia = outputs.index("alpha") if "alpha" in outputs else -1
    iq = outputs.index("q") if "q" in outputs else -1
    if name == "tau_alpha":
        d = {"alpha": -s * H[ia] if ia >= 0 else zero}
    elif name == "T_alpha":
        d = {"alpha": -s / (1.0 + s * p["T_alpha"]) * H[ia] if ia >= 0 else zero}
    elif name == "x_vane":
        d = {"alpha": t.Ma * Hq / U}
    elif name == "tau_q":
        d = {"q": -s * H[iq] if iq >= 0 else zero}
    else:
        return None
    return np.stack([d.get(o, zero) for o in outputs])

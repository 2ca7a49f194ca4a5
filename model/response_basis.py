"""What the response's solves take and give: the parameter-free factors on a frequency grid and the result.

``ResponseBasis`` holds everything of Eqs. (20)-(22) that no free parameter changes (the indicial lags
P_w, P_t, the downwash lag Q, and k1, k2, sigma, l_t/c, c/2U, U, x_acc, g, Z_u), computed once per grid;
``StackedBasis`` lays several maneuvers' bases end to end; ``Response`` is what ``evaluate`` returns.
The equations are ``model.response``'s docstring. These types live apart from ``response.py`` (the
parameters and ``evaluate``) so that the two solves, ``response_two`` and ``response_four``, which
``evaluate`` calls, can build a ``Response`` without importing ``evaluate`` back.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType

import numpy as np
import numpy.typing as npt
from scipy import special

from .aircraft import G0, Aircraft

Complex2D = npt.NDArray[np.complex128]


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


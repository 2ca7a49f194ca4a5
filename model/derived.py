"""What a flight-test engineer reads off a fit: dimensional derivatives and the short period.

The equations of ``model.response`` with s alpha = alpha' and the lags at s -> 0 are the
two-state system::

    alpha' = Z_alpha alpha + (1 + Z_q) q + Z_de de
    q'     = M_alpha alpha + M_q q + M_de de

With k1 = rho U S_w / (2 m), k2 = rho U^2 S_w c / (2 I_y), sigma = S_t / S_w, c/2U, the total
lift slope CLa = CLa_w + sigma CLa_t (1 - deps_dalpha) and Cma = -(l_t/c) sigma CLa_t (1 - deps_dalpha).
The alpha equation of ``response.evaluate`` is s alpha (1 + k1 CLadot c/2U) + k1 CLa alpha -
(1 - k1 CLq c/2U) q = -k1 CLde de, so with d = 1 + k1 CLadot c/2U (= 1 - Z_alphadot)::

    Z_alpha = -k1 CLa / d,   1 + Z_q = (1 - k1 CLq c/2U) / d,   Z_de = -k1 CLde / d

and the q equation s q = k2 [Cma alpha + Cmq (c/2U) q + Cmadot (c/2U) s alpha + Cmde de] takes
M_alphadot = k2 Cmadot c/2U times the alpha equation::

    M_alpha = k2 Cma + M_alphadot Z_alpha,   M_q = k2 Cmq c/2U + M_alphadot (1 + Z_q),
    M_de = k2 Cmde + M_alphadot Z_de

The elevator delay tau_de multiplies B by e^{-s tau_de} and the sensor terms act on the outputs:
neither changes A or B. For the unsteady model the lags P_w, P_t and Q all vanish as s -> 0 (each
carries a factor s), so these are its quasi-steady equivalents: the indicial lags themselves
have no constant-derivative form (the downwash's s e^{-s T0} Ei(s T0) is not even
differentiable at s = 0).

The short period is the eigenvalue pair of A: omega_sp = sqrt(det A), zeta_sp = -tr A / (2
omega_sp) when the pair is complex; real roots (no oscillation, or a static divergence) give NaN
with a note, and the roots themselves are always given.

Standard deviations are the delta method, g^T C g with g the gradient of each quantity in the
free parameters (by complex step, exact to rounding: every quantity is an analytic expression),
C the conventional covariance (``std``) or the corrected one (``std_corrected``, the one to quote).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from .aircraft import Aircraft

#: Every derived quantity with its unit and meaning, in the order the outputs list them.
QUANTITIES: Final = MappingProxyType({
    "Z_alpha": ("1/s", "alpha' per alpha"),
    "Z_q": ("-", "alpha' per q, less the kinematic 1"),
    "Z_de": ("1/s", "alpha' per elevator"),
    "M_alpha": ("1/s^2", "q' per alpha (alpha-dot moment folded in)"),
    "M_q": ("1/s", "q' per q (alpha-dot moment folded in)"),
    "M_de": ("1/s^2", "q' per elevator (alpha-dot moment folded in)"),
    "M_alphadot": ("1/s", "q' per alpha' (k2 Cmadot c/2U), already folded into M_alpha, M_q, M_de"),
    "Cma": ("per rad", "static pitch stiffness -(l_t/c) sigma CLa_t (1 - deps_dalpha)"),
    "CLa": ("per rad", "total lift slope CLa_w + sigma CLa_t (1 - deps_dalpha)"),
    "omega_sp_rad_s": ("rad/s", "short-period natural frequency"),
    "zeta_sp": ("-", "short-period damping ratio"),
})

#: The parameters the quantities depend on; the rest (delays, sensors, indicial factors) do not.
DEPENDS_ON: Final = ("CLa_w", "CLa_t", "deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot", "CLq", "CLadot")

QUASI_STEADY_NOTE: Final = ("unsteady model: quasi-steady equivalents (the s -> 0 limits, where the indicial lift "
                            "and downwash lags vanish); the lags themselves are not representable as constant "
                            "derivatives, so the short period is that of the quasi-steady system with these parameters")


def _quantities(p: Mapping[str, Any], c: Mapping[str, float]) -> dict[str, Any]:
    """The quantities from a full parameter set (values may be complex: the complex-step gradient)."""
    k1, k2, sig, lt_c, c2U = c["k1"], c["k2"], c["sigma"], c["lt_c"], c["c_2U"]
    CLt0 = p["CLa_t"] * (1.0 - p["deps_dalpha"])
    CLa = p["CLa_w"] + sig * CLt0
    Cma = -lt_c * sig * CLt0
    d = 1.0 + k1 * p["CLadot"] * c2U
    Za, one_Zq, Zde = -k1 * CLa / d, (1.0 - k1 * p["CLq"] * c2U) / d, -k1 * p["CLde"] / d
    Mad = k2 * p["Cmadot"] * c2U
    Ma, Mq, Mde = k2 * Cma + Mad * Za, k2 * p["Cmq"] * c2U + Mad * one_Zq, k2 * p["Cmde"] + Mad * Zde
    tr, det = Za + Mq, Za * Mq - one_Zq * Ma
    disc = (tr / 2.0) ** 2 - det
    if disc.real < 0:  # a complex pair: the short-period oscillation
        w = complex(np.sqrt(det + 0j))
        z = -tr / (2.0 * w)
    else:
        w = z = math.nan
    return {"Z_alpha": Za, "Z_q": one_Zq - 1.0, "Z_de": Zde, "M_alpha": Ma, "M_q": Mq, "M_de": Mde,
            "M_alphadot": Mad, "Cma": Cma, "CLa": CLa, "omega_sp_rad_s": w, "zeta_sp": z}


def _real(x: Any) -> float:
    return float(x.real) if isinstance(x, complex) else float(x)


@dataclass(frozen=True, kw_only=True, eq=False)
class Derived:
    """The derived quantities of one fit, at the flight condition of its aircraft.

    ``values``, ``std`` (conventional covariance) and ``std_corrected`` (corrected for coloured
    residuals: the one to quote) are keyed by ``QUANTITIES``; ``A`` (2, 2) and ``B`` (2,) the
    system x' = A x + B de with x = (alpha [rad], q [rad/s]); ``roots`` the eigenvalues of A
    [1/s]; ``notes`` what holds for every fit of the model, ``alerts`` what is particular to this
    one (an unstable or non-oscillatory short period).
    """

    model: str
    values: Mapping[str, float]
    std: Mapping[str, float]
    std_corrected: Mapping[str, float]
    A: npt.NDArray[np.float64] = field(repr=False)
    B: npt.NDArray[np.float64] = field(repr=False)
    roots: tuple[complex, complex]
    airspeed_mps: float
    rho_kgm3: float
    notes: tuple[str, ...] = ()
    alerts: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("values", "std", "std_corrected"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))
        for name in ("A", "B"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __repr__(self) -> str:
        w, z = self.values["omega_sp_rad_s"], self.values["zeta_sp"]
        return (f"Derived({self.model}: Z_alpha={self.values['Z_alpha']:.4g} 1/s, M_alpha={self.values['M_alpha']:.4g} "
                f"1/s^2, M_q={self.values['M_q']:.4g} 1/s, omega_sp={w:.4g} rad/s, zeta_sp={z:.3g})")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: each quantity {value, std, std_corrected} (null where undefined), roots, units, notes."""
        out: dict[str, Any] = {k: {"value": _json(self.values[k]), "std": _json(self.std[k]),
                                   "std_corrected": _json(self.std_corrected[k])} for k in QUANTITIES}
        out["roots"] = [{"re": float(r.real), "im": float(r.imag)} for r in self.roots]
        out["units"] = {k: u for k, (u, _) in QUANTITIES.items()}
        out["notes"] = [*self.notes, *self.alerts]
        return out



def _json(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _std(grad: npt.NDArray[np.float64], cov: npt.NDArray[np.float64]) -> float:
    if not np.all(np.isfinite(grad)):
        return math.nan
    return float(np.sqrt(max(float(grad @ cov @ grad), 0.0)))


def derive(aircraft: Aircraft, model: str, params: Mapping[str, float], free: Sequence[str],
           covariance: npt.ArrayLike, covariance_corrected: npt.ArrayLike, *, pooled: int = 1) -> Derived:
    """The derived quantities of one fit.

    Parameters
    ----------
    aircraft : Aircraft
        The aircraft at the fit's flight condition (k1, k2, c/2U come from it).
    model : str
        "steady" or "unsteady" (the latter gets the quasi-steady note).
    params : mapping
        Every parameter of ``model.response.PARAMETERS`` as the fit used it: the estimator's base
        (nominal and fixed values) with the estimates in place.
    free : sequence of str
        The free parameters, in the covariance's order.
    covariance, covariance_corrected : (n, n) arrays
        The fit's conventional and corrected covariances.
    pooled : int
        Maneuvers the fit pooled (``fit_many``); more than one gets a note on the flight condition.
    """
    from .response_basis import ResponseBasis

    c = dict(ResponseBasis(omega=np.array([0.0]), aircraft=aircraft).constants)
    p = {k: float(params[k]) for k in DEPENDS_ON}
    vals = {k: _real(v) for k, v in _quantities(p, c).items()}
    free = tuple(free)
    grads = {k: np.zeros(len(free)) for k in QUANTITIES}
    h = 1e-30  # complex step: d f / d x = Im f(x + i h) / h, no cancellation
    for j, name in enumerate(free):
        if name not in DEPENDS_ON:
            continue
        q = _quantities({**p, name: complex(p[name], h)}, c)
        for k in QUANTITIES:
            v = q[k]
            grads[k][j] = (v.imag / h) if isinstance(v, complex) else (0.0 if math.isfinite(v) else math.nan)
    cov, cov_c = np.asarray(covariance, float), np.asarray(covariance_corrected, float)
    Za, Zq, Zde = vals["Z_alpha"], vals["Z_q"], vals["Z_de"]
    A = np.array([[Za, 1.0 + Zq], [vals["M_alpha"], vals["M_q"]]])
    B = np.array([Zde, vals["M_de"]])
    roots = tuple(sorted((complex(r) for r in np.linalg.eigvals(A)), key=lambda r: (-r.imag, r.real)))
    notes = []
    if model == "unsteady":
        notes.append(QUASI_STEADY_NOTE)
    if params.get("tau_de", 0.0):
        notes.append(f"the elevator delay tau_de = {params['tau_de']:.3g} s is not in A, B (it delays de)")
    if pooled > 1:
        notes.append(f"{pooled} maneuvers pooled in one fit: dimensional values at U = "
                     f"{aircraft.flight.airspeed:.4g} m/s, rho = {aircraft.flight.rho:.4g} kg/m^3")
    alerts = []
    r1, r2 = roots
    if not math.isfinite(vals["omega_sp_rad_s"]):
        kind = ("statically unstable (a positive real root)" if max(r1.real, r2.real) > 0
                else "non-oscillatory (overdamped)")
        alerts.append(f"short period {kind}: real roots {r1.real:.4g} and {r2.real:.4g} 1/s; "
                      "omega_sp and zeta_sp undefined")
    elif vals["zeta_sp"] < 0:
        alerts.append(f"short period UNSTABLE: zeta_sp = {vals['zeta_sp']:.3g} < 0, roots "
                      f"{r1.real:.4g} ± {abs(r1.imag):.4g}i 1/s (a divergent oscillation)")
    def spread(c: npt.NDArray[np.float64]) -> dict[str, float]:  # an undefined value has no spread
        return {k: _std(g, c) if math.isfinite(vals[k]) else math.nan for k, g in grads.items()}

    return Derived(model=model, values=vals, std=spread(cov), std_corrected=spread(cov_c), A=A, B=B, roots=(r1, r2),
                   airspeed_mps=aircraft.flight.airspeed, rho_kgm3=aircraft.flight.rho,
                   notes=tuple(notes), alerts=tuple(alerts))


def summary_lines(d: Derived) -> list[str]:
    """Two compact lines for a text listing: values ± corrected std with units, then the alerts."""
    v, s = d.values, d.std_corrected

    def f(k: str, unit: str = "") -> str:
        if not math.isfinite(v[k]):
            return f"{k} -"
        err = f"±{s[k]:.2g}" if math.isfinite(s[k]) and s[k] > 0 else ""  # 0: nothing it depends on is free
        return f"{k} {v[k]:.4g}{err}{' ' + unit if unit else ''}"

    line1 = "  ".join([f("Z_alpha", "1/s"), f("Z_q"), f("Z_de", "1/s"), f("M_alpha", "1/s^2"), f("M_q", "1/s"),
                       f("M_de", "1/s^2")])
    sp = (f"short period {v['omega_sp_rad_s']:.3g}±{s['omega_sp_rad_s']:.2g} rad/s, zeta "
          f"{v['zeta_sp']:.3g}±{s['zeta_sp']:.2g}" if math.isfinite(v["omega_sp_rad_s"]) else "short period -")
    line2 = "  ".join([f("Cma", "/rad"), f("CLa", "/rad"), sp])
    return [line1, line2, *d.alerts]

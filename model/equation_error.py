"""The equation-error start of the output-error fit: no hand-tuned initial guess.

The alpha and q equations (18)-(19) with the measured alpha, q and de in them are affine in the
parameters that enter the equations of motion linearly, so those come from one complex linear least
squares (each equation scaled by its own size, so alpha and q rows count alike); the others start at
their base values. Apart from ``model.estimate`` as the one piece of it that needs no iteration.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

#: Parameters that enter the equations of motion linearly.
LINEAR: Final = ("CLa_w", "CLa_t", "CLde", "Cmq", "Cmde", "Cmadot", "CLq", "CLadot")


def segment_mean(x: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Mean of x (output, frequency) over each segment's frequencies, spread back to (output, frequency)."""
    out = np.empty_like(x, dtype=float)
    for i in np.unique(seg):
        sel = seg == i
        out[:, sel] = np.mean(x[:, sel], axis=1, keepdims=True)
    return out


def equation_error(basis: Any, p: Mapping[str, float], Y: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Residuals of Eqs. (18)-(19) with measured alpha, q, de (affine in the linear parameters)."""
    c, s = basis.constants, basis.s
    a, q = Y
    Lw, Lt = 1.0 - p["k_lift"] * basis.P_w, 1.0 - p["k_lift"] * basis.P_t
    CLt = p["CLa_t"] * Lt * (1.0 - p["deps_dalpha"] * (1.0 - p["k_downwash"] * basis.Q))
    d = U * np.exp(-s * p["tau_de"])
    e1 = s * a - q + c["k1"] * ((p["CLa_w"] * Lw + c["sigma"] * CLt) * a + p["CLq"] * c["c_2U"] * q
                                + p["CLadot"] * c["c_2U"] * s * a + p["CLde"] * d)
    e2 = s * q - c["k2"] * (-c["lt_c"] * c["sigma"] * CLt * a + p["Cmq"] * c["c_2U"] * q
                            + p["Cmadot"] * c["c_2U"] * s * a + p["Cmde"] * d)
    return np.stack([e1, e2])


def equation_error_start(basis: Any, Y: np.ndarray, U: np.ndarray, seg: np.ndarray, free: Sequence[str],
                         base: Mapping[str, float], bounds: Mapping[str, tuple[float, float]]) -> np.ndarray:
    """The free parameters' start (in ``free``'s order): the linear ones by least squares, within bounds."""
    theta0 = np.array([base[f] for f in free])
    if "k_phugoid" in free and base["k_phugoid"] == 0.0:
        # Freed from the 2-state model, the coupling starts at the physics' value 1 (lift = weight,
        # gravity): at 0, on its bound, M_u has no gradient and the active set could hold k there.
        theta0[list(free).index("k_phugoid")] = 1.0
    lin = [i for i, f in enumerate(free) if f in LINEAR]
    if not lin:
        return theta0
    p0 = dict(base)
    p0.update(zip(free, map(float, theta0)))
    for i in lin:
        p0[free[i]] = 0.0
    e0 = equation_error(basis, p0, Y, U)
    cols = []
    for i in lin:
        pi = dict(p0)
        pi[free[i]] = 1.0
        cols.append((equation_error(basis, pi, Y, U) - e0).ravel())
    A = np.array(cols).T
    w = (1.0 / np.maximum(np.sqrt(segment_mean(np.abs(e0) ** 2, seg)), 1e-300)).ravel()
    Aw, bw = A * w[:, None], e0.ravel() * w
    Ar, br = np.vstack([Aw.real, Aw.imag]), -np.concatenate([bw.real, bw.imag])
    sol, *_ = np.linalg.lstsq(Ar, br, rcond=None)
    theta = theta0.copy()
    for j, i in enumerate(lin):
        lo, hi = bounds[free[i]]
        theta[i] = np.clip(sol[j], lo, hi) if np.isfinite(sol[j]) else theta0[i]
    return theta
